"""A batch of scenarios as arrays: one array of shape ``(B,)`` per numeric value."""

from __future__ import annotations

import dataclasses
import functools
import operator
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from ..errors import ScenarioError
from ..validate import check_array
from .fields import SPECS, known_keys_hint, show_value
from .model import CROSS_CHECKS, Scenario, _structural_checks, derived_constants

__all__ = ["ScenarioBatch"]


_F8 = np.dtype(np.float64)
_DTYPE, _NDIM = operator.attrgetter("dtype"), operator.attrgetter("ndim")
_SCENARIO_FIELDS = frozenset(f.name for f in dataclasses.fields(Scenario)) | frozenset(vars(Scenario))
"""Names a Scenario resolves without its ``__getattr__`` (its fields, its class's attributes)."""


@functools.cache
def _key_kinds_of(n_specs: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    other = tuple(k for k, sp in SPECS.items() if sp.structural or sp.choices is not None or sp.boolean)
    return tuple(k for k in SPECS if k not in other), other


def _key_kinds() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The dotted names of the numeric values (arrays of a batch) and of the others (structural), in SPECS order
    (made again once a law's section has entered SPECS: sections are only ever added)."""
    return _key_kinds_of(len(SPECS))


def _tuple_getter(getter: Callable[[Any], Any], n: int) -> Callable[[Any], tuple]:
    """``getter`` (an ``attrgetter`` / ``itemgetter`` of ``n`` names) returning a tuple even for one name."""
    return getter if n != 1 else lambda obj: (getter(obj),)


@functools.cache
def _readers_of(n_specs: int) -> tuple[tuple[tuple[str, Callable[[Any], tuple]], ...], Callable[[tuple], tuple],
                                       Callable[[tuple], tuple]]:
    """How :meth:`ScenarioBatch.from_scenarios` reads a scenario: per section, its fields' values at once
    (``attrgetter``), and from their concatenation the numeric values and the others, each in SPECS order."""
    numeric, other = _key_kinds_of(n_specs)
    by_section: dict[str, list[str]] = {}
    for k in SPECS:
        by_section.setdefault(k.split(".", 1)[0], []).append(k)
    sections, order = [], []
    for sec, keys in by_section.items():
        names = [k.split(".", 1)[1] for k in keys]
        sections.append((sec, _tuple_getter(operator.attrgetter(*names), len(names))))
        order += keys
    pos = {k: i for i, k in enumerate(order)}
    return (tuple(sections), _tuple_getter(operator.itemgetter(*[pos[k] for k in numeric]), len(numeric)),
            _tuple_getter(operator.itemgetter(*[pos[k] for k in other]), len(other)))


def _scenario_values(scenario: Scenario, sections: tuple[tuple[str, Callable[[Any], tuple]], ...]) -> tuple:
    """Every value of ``scenario`` (:meth:`~.model.Scenario.to_flat`'s), section after section."""
    out: tuple = ()
    laws = scenario.__dict__.get("law_sections") or {}
    for sec, get in sections:
        # a law's section read where Scenario.__getattr__ finds it, without the call
        out += get(laws[sec] if sec in laws and sec not in _SCENARIO_FIELDS else getattr(scenario, sec))
    return out


class ScenarioBatch:
    """A batch of scenarios as arrays: one array of shape ``(B,)`` per numeric value.

    Structural values (horizons, choices) must be equal across the batch.

    Parameters
    ----------
    values : dict of str to ndarray
        Dotted name to array of shape ``(B,)``.
    structural : dict
        Dotted name to the common value of each structural field.
    names : list of str
        Scenario names, one per element.

    Raises
    ------
    ScenarioError
        One line naming the value: a key missing or unknown, an array not of shape
        ``(len(names),)`` or not of real numbers, a value outside its allowed range, a
        rule between two values broken (the same checks as a single scenario's).

    Notes
    -----
    :meth:`from_scenarios` and :meth:`broadcast` build batches of values they have
    already checked; a batch built directly is checked in full, and every run
    (:class:`~modeshift.plant.Plant`, :func:`~modeshift.simulate.simulate_batch`) checks its
    shapes again (:meth:`check`) before compiled code reads them.
    """

    def __init__(self, values: Mapping[str, np.ndarray], structural: Mapping[str, Any], names: list[str]):
        self._setup(values, structural, names, True)

    @classmethod
    def _of_checked(cls, values: Mapping[str, np.ndarray], structural: Mapping[str, Any],
                    names: list[str]) -> ScenarioBatch:
        """A batch of values already checked (by :meth:`from_scenarios`, :meth:`broadcast`): shapes only."""
        batch = cls.__new__(cls)
        batch._setup(values, structural, names, False)
        return batch

    def _setup(self, values: Mapping[str, np.ndarray], structural: Mapping[str, Any], names: list[str],
               full: bool, rows: bool = False, table: np.ndarray | None = None) -> None:
        if not isinstance(values, Mapping) or not isinstance(structural, Mapping):
            raise ScenarioError("values, structural: allowed: mappings of dotted names to values", field="values")
        if isinstance(names, (str, bytes)) or not all(isinstance(n, str) for n in names):
            raise ScenarioError("names: allowed: a list of scenario names (str), one per scenario", field="names")
        self.names = list(names)
        self.size = len(self.names)
        if self.size == 0:
            raise ScenarioError("names: got an empty list; allowed: at least one scenario", field="names")
        shape = (self.size,)
        # the internal builders' arrays (full False) are float64 of that shape already: kept as they are; the rows
        # of from_scenarios' own C-contiguous float64 table (rows True) without looking at each
        self.values = dict(values) if rows else {
            k: v if (not full and type(v) is np.ndarray and v.dtype == np.float64 and v.shape == shape
                     and v.flags.c_contiguous)
            else check_array(v, k, shape=shape, what="one entry per scenario (len(names))")
            for k, v in values.items()}
        self.structural = dict(structural)
        self._derived: dict[str, np.ndarray] | None = None
        # the arrays last found of shape (size,) and float64 by check() (or made so here): the next check looks
        # again only at what can change in place; and from_scenarios' table, whose bytes are those of its rows
        self._checked: tuple[int, tuple[np.ndarray, ...]] | None = None
        self._table: tuple[np.ndarray, tuple[np.ndarray, ...]] | None = None
        if rows:
            arrays = tuple(self.values.values())
            self._checked = (self.size, arrays)
            self._table = (table, arrays) if table is not None else None
        if full:
            self._check_values()
        # no check() here: every array was just made (or found) a C-contiguous float64 array of shape (size,)

    def _check_values(self) -> None:
        numeric = {k for k, sp in SPECS.items() if not (sp.structural or sp.choices is not None or sp.boolean)}
        for k in list(self.values) + list(self.structural):
            if k not in SPECS:
                raise ScenarioError(f"{k}: unknown value; allowed: {known_keys_hint(k)}", field=k)
        for k in self.values:
            if k not in numeric:
                raise ScenarioError(f"{k}: a structural value, given as an array; allowed: in structural, one "
                                    "value for the whole batch", field=k)
        for k in SPECS:
            where = self.values if k in numeric else self.structural
            if k not in where:
                raise ScenarioError(f"{k}: missing; allowed: every value of a scenario, the numeric ones in "
                                    "values, the others in structural", field=k)
        for k, v in self.structural.items():
            self.structural[k] = SPECS[k].check(v)
        _structural_checks(self.structural)
        for k, v in self.values.items():
            bad = SPECS[k].bad_mask(v)
            if bad.any():
                j = int(np.flatnonzero(bad)[0])
                raise ScenarioError(f"{k}: got {show_value(float(v[j]))} at [{j}]; allowed: "
                                    f"{SPECS[k].allowed_text()}", field=k)
        for cc in CROSS_CHECKS:
            bad = np.asarray(cc.bad(self.values), dtype=bool)
            if bad.any():
                j = int(np.flatnonzero(bad)[0])
                raise ScenarioError(cc.message({k: float(self.values[k][j]) for k in (cc.key, cc.other)}),
                                    field=cc.key)

    def check(self) -> None:
        """Check the batch's shapes again (cheap): every array of shape ``(size,)`` and ``float64``.

        Raises
        ------
        ScenarioError
            One line naming the array (a batch whose arrays were replaced after it was made).
        """
        if self.size != len(self.names):
            raise ScenarioError(f"names: got {len(self.names)} names for a batch of {self.size}; allowed: one "
                                "per scenario", field="names")
        arrays = tuple(self.values.values())
        checked = getattr(self, "_checked", None)
        n = len(arrays)
        if (checked is not None and checked[0] == self.size and len(checked[1]) == n
                and all(map(operator.is_, arrays, checked[1]))
                and list(map(_DTYPE, arrays)).count(_F8) == n and list(map(_NDIM, arrays)).count(1) == n):
            # the same arrays as last time, still float64 and 1-D: what an array may change in place (its shape,
            # dtype, strides) keeps its number of bytes, so a float64 one keeps its size, a 1-D one its shape
            return
        self._checked = None  # set again below once every array has passed
        shape = (self.size,)
        exact = True
        for k, v in self.values.items():
            if type(v) is np.ndarray and v.shape == shape and v.dtype is _F8:
                continue  # the common case, decided without comparing dtypes
            exact = False
            if not isinstance(v, np.ndarray) or v.shape != shape or v.dtype != np.float64:
                raise ScenarioError(f"{k}: got {show_value(v) if not isinstance(v, np.ndarray) else v.shape}; "
                                    f"allowed: a float64 array of shape ({self.size},), one entry per scenario",
                                    field=k)
        self._checked = (self.size, arrays) if exact else None

    def _content(self) -> bytes:
        """The bytes of every array, in order (``b"".join(a.tobytes() for a in values.values())``), for a batch
        :meth:`check` has just passed; one copy of from_scenarios' table while a batch of one holds its rows."""
        table = getattr(self, "_table", None)
        if table is not None and self.size == 1 and self._checked is not None and self._checked[1] is table[1]:
            return table[0].tobytes()  # check() has just found the table's rows themselves
        arrays = tuple(self.values.values())
        if (table is not None and self.size == 1 and len(table[1]) == len(arrays)
                and all(map(operator.is_, arrays, table[1]))):
            return table[0].tobytes()  # each row one float64 where the table has it (a row's data does not move)
        return b"".join([a.tobytes() for a in arrays])

    def __getstate__(self) -> dict[str, Any]:
        # a copy (pickle, deepcopy) rebuilds each array apart from the table: it keeps neither the table nor the memo
        return dict(self.__dict__, _checked=None, _table=None)

    def __getitem__(self, key: str) -> Any:
        if key in self.values:
            return self.values[key]
        return self.structural[key]

    @property
    def derived(self) -> dict[str, np.ndarray]:
        """Derived constants as arrays (see :func:`derived_constants`), computed once per batch.

        A batch's arrays are not changed after it is made (every function here builds a new batch).
        """
        if self._derived is None:
            self._derived = derived_constants(self.values)
        return self._derived

    @classmethod
    def from_scenarios(cls, scenarios: Iterable[Scenario]) -> ScenarioBatch:
        """Stack validated scenarios into a batch.

        Parameters
        ----------
        scenarios : iterable of Scenario
            Structural values must be equal across them.

        Returns
        -------
        ScenarioBatch
        """
        scs = list(scenarios)
        if not scs:
            raise ValueError("a batch needs at least one scenario")
        numeric, other = _key_kinds()
        if all(type(s) is Scenario for s in scs):  # each section's values read at once
            sections, numeric_of, other_of = _readers_of(len(SPECS))
            alls = [_scenario_values(s, sections) for s in scs]
            others, rows = [other_of(a) for a in alls], [numeric_of(a) for a in alls]
        else:
            flats = [s.to_flat() for s in scs]
            others = [tuple(f[key] for key in other) for f in flats]
            rows = [tuple(f[key] for key in numeric) for f in flats]
        first = others[0]
        if any(any(map(operator.ne, o, first)) for o in others):  # the first value that differs, named
            for i, key in enumerate(other):
                col = [o[i] for o in others]
                if any(c != col[0] for c in col):
                    raise ValueError(f"{key}: must be equal across a batch (got {sorted(set(map(str, col)))})")
        structural: dict[str, Any] = dict(zip(other, first, strict=True))
        # one (values, B) table: each value's row a C-contiguous float64 array of shape (B,)
        table = np.ascontiguousarray(np.array(rows, dtype=float).T)
        values = dict(zip(numeric, table, strict=True))
        batch = cls.__new__(cls)
        batch._setup(values, structural, [s.name for s in scs], False, rows=True, table=table)
        return batch

    @classmethod
    def broadcast(cls, base: Scenario, columns: Mapping[str, np.ndarray]) -> tuple[ScenarioBatch, list[str | None]]:
        """Batch from a base scenario and varied numeric columns, validated per row.

        Parameters
        ----------
        base : Scenario
            Values of every field not varied.
        columns : mapping of str to ndarray
            Dotted names of numeric values to 1-D arrays of equal length.

        Returns
        -------
        tuple of (ScenarioBatch, list of str or None)
            The batch and, per row, ``None`` or the one-line error of an
            invalid row (invalid rows keep the base value in the batch so that the
            arrays stay finite; the caller must mark them failed).
        """
        n = None
        for k, v in columns.items():
            if k not in SPECS:
                raise ScenarioError(f"{k}: unknown value; allowed: {known_keys_hint(k)}")
            spec = SPECS[k]
            if spec.structural or spec.choices is not None or spec.boolean:
                raise ScenarioError(f"{k}: cannot vary inside one batch (structural value)")
            try:
                arr = np.asarray(v, dtype=float)
            except (OverflowError, ValueError, TypeError):
                raise ScenarioError(f"{k}: allowed: a 1-D array of finite numbers") from None
            if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
                raise ScenarioError(f"{k}: got shape {arr.shape}; allowed: a 1-D array"
                                    + (f" of {n} entries, as long as the other columns" if n is not None else ""),
                                    field=k)
            n = arr.shape[0]
        if n is None:
            n = 1
        flat = base.to_flat()
        numeric, fixed = _key_kinds()
        structural: dict[str, Any] = {key: flat[key] for key in fixed}
        # every numeric value's base in one (values, n) table: its rows are the batch's arrays
        table = np.empty((len(numeric), n))
        table[...] = np.array([float(flat[key]) for key in numeric])[:, None]
        values: dict[str, np.ndarray] = dict(zip(numeric, table, strict=True))
        errors: list[str | None] = [None] * n
        bad_any = np.zeros(n, dtype=bool)
        for key, col in columns.items():
            arr = np.asarray(col, dtype=float)
            bad = SPECS[key].bad_mask(arr)
            for j in np.flatnonzero(bad & ~bad_any):
                errors[j] = f"{key}: got {float(arr[j])!r}; allowed: {SPECS[key].allowed_text()}"
            bad_any |= bad
            values[key] = np.where(bad, values[key], arr)
        # cross-field checks, vectorised (the same rules as a single scenario's)
        for cc in CROSS_CHECKS:
            bad = np.asarray(cc.bad(values), dtype=bool)
            for j in np.flatnonzero(bad & ~bad_any):
                errors[j] = cc.message({k: float(values[k][j]) for k in (cc.key, cc.other)})
            bad_any |= bad
        if bad_any.any():
            for key in values:
                values[key] = np.where(bad_any, float(flat[key]) if key in flat else values[key], values[key])
        return cls._of_checked(values, structural, [base.name] * n), errors
