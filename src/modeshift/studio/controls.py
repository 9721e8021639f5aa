"""The studio's controls: which scenario values it offers, in which groups, over which slider span.

Every control is built from the same field specs and rows as ``modeshift params``
(:func:`modeshift.cli.params.params_rows`): its unit, its allowed range (in the
words of the error messages), the scenario's value and its provenance.  The
slider only spans a useful neighbourhood of the scenario's value; the text box
beside it takes any value, and a value outside the allowed range is refused
with the command line's message.

The controls are plain data (:class:`ControlSpec`); the page draws them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["MAIN_GROUPS", "ControlSpec", "control_specs", "groups_of", "slider_to_value", "value_to_slider",
           "format_value", "MAX_STRATEGIES"]

MAX_STRATEGIES = 3
"""Most strategies drawn side by side."""

MAIN_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Vehicle and road", ("vehicle.mass_kg", "road.grade_deg", "road.f_r")),
    ("Driver", ("driver.demand_rate_Nm_s",)),
    ("Supervisor", ("supervisor.epsilon_rad_s", "supervisor.v_switch_kmh")),
    ("Sensors and actuators", ("sensors.noise_std_rad_s", "actuators.engine_lag_s", "actuators.motor_lag_s",
                               "actuators.clutch_lag_s")),
)
"""The main scenario values, by group: they act on every strategy."""

# slider spans of the main values: (low, high) as functions of the scenario's value
_SPANS: dict[str, Any] = {
    "vehicle.mass_kg": lambda v: (0.5 * v, 1.5 * v),
    "road.grade_deg": lambda v: (min(v, 0.0) - 10.0, max(v, 0.0) + 10.0),
    "road.f_r": lambda v: (0.0, max(0.05, 2.0 * v)),
    "driver.demand_rate_Nm_s": lambda v: (0.0, max(100.0, 3.0 * v)),
    "supervisor.epsilon_rad_s": lambda v: (0.2 * v, 3.0 * v),
    "supervisor.v_switch_kmh": lambda v: (0.5 * v, 2.0 * v),
    "sensors.noise_std_rad_s": lambda v: (0.0, max(1.0, 2.0 * v)),
    "actuators.engine_lag_s": lambda v: (0.0, max(0.3, 2.0 * v)),
    "actuators.motor_lag_s": lambda v: (0.0, max(0.3, 2.0 * v)),
    "actuators.clutch_lag_s": lambda v: (0.0, max(0.3, 2.0 * v)),
}
_SLIDER_STEPS = 200
_LOG_DECADES = 2.0  # a weight's slider spans its value / 100 to its value * 100


@dataclass(frozen=True)
class ControlSpec:
    """One control: a scenario value with its unit, allowed range, value, provenance and slider span.

    Attributes
    ----------
    key : str
        Dotted ``--set`` name, e.g. ``controller.r_w2``.
    group : str
        Title of the group the control sits in.
    strategies : tuple of str
        The strategies whose tunable gain it is; empty for a main value (it acts on all).
    unit, allowed, doc, provenance, source : str
        As ``modeshift params`` lists them (``allowed`` in the words of the error messages).
    value : float
        The scenario's value (the control's default).
    lo, hi : float
        The slider's span (within the allowed range).
    log : bool
        The slider moves the value's base-10 logarithm (weights spanning decades).
    integer : bool
        The value is a whole number.
    """

    key: str
    group: str
    strategies: tuple[str, ...]
    unit: str
    allowed: str
    doc: str
    provenance: str
    source: str
    value: float
    lo: float
    hi: float
    log: bool
    integer: bool

    @property
    def label(self) -> str:
        """``key [unit]``, the control's title."""
        return self.key if self.unit in ("", "-") else f"{self.key} [{self.unit}]"

    @property
    def tooltip(self) -> str:
        """Unit, allowed range, default and provenance: the control's tooltip."""
        return (f"{self.doc}. Unit: {self.unit}. Allowed: {self.allowed}. Default: {format_value(self.value)} "
                f"(from {self.source}). Provenance: {self.provenance}")

    @property
    def step(self) -> float:
        """The slider's step (in the logarithm for a log slider)."""
        if self.log:
            return 0.01
        if self.integer:
            return 1.0
        return (self.hi - self.lo) / _SLIDER_STEPS

    @property
    def slider_start(self) -> float:
        """The slider's low end (the logarithm for a log slider)."""
        return math.log10(self.lo) if self.log else self.lo

    @property
    def slider_end(self) -> float:
        """The slider's high end (the logarithm for a log slider)."""
        return math.log10(self.hi) if self.log else self.hi


def format_value(v: Any) -> str:
    """A value as the text box shows it: the shortest text that reads back to the same number.

    Parameters
    ----------
    v : object
        A number (or a bool or string).

    Examples
    --------
    >>> format_value(10.0), format_value(0.02), format_value(2300.0), format_value(3)
    ('10', '0.02', '2300', '3')
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v.is_integer() and abs(v) < 1e15:
            return str(int(v))
        return repr(v)
    return str(v)


def slider_to_value(spec: ControlSpec, position: float) -> float:
    """The value a slider position stands for, rounded to a readable number.

    Parameters
    ----------
    spec : ControlSpec
        The control.
    position : float
        The slider's value (the logarithm for a log slider).

    Returns
    -------
    float
        ``10**position`` to 4 significant digits for a log slider; the position rounded to
        the step's resolution otherwise.
    """
    if spec.log:
        return float(f"{10.0 ** float(position):.4g}")
    if spec.integer:
        return float(round(position))
    return float(f"{float(position):.6g}")


def value_to_slider(spec: ControlSpec, value: float) -> float:
    """The slider position of a value, clipped to the slider's span.

    Parameters
    ----------
    spec : ControlSpec
        The control.
    value : float
        A valid value of the field.
    """
    if spec.log:
        pos = math.log10(value) if value > 0 else spec.slider_start
    else:
        pos = float(value)
    return min(max(pos, spec.slider_start), spec.slider_end)


def _span(key: str, value: float, field: Any, log: bool) -> tuple[float, float]:
    lo_ok = -math.inf if field.lo is None else field.lo
    hi_ok = math.inf if field.hi is None else field.hi
    if log:
        lo, hi = value / 10 ** _LOG_DECADES, value * 10 ** _LOG_DECADES
    elif key in _SPANS:
        lo, hi = _SPANS[key](value)
    elif value != 0:
        lo, hi = sorted((value / 4.0, value * 4.0))
    else:
        lo, hi = lo_ok if math.isfinite(lo_ok) else -1.0, hi_ok if math.isfinite(hi_ok) else 1.0
    lo, hi = max(lo, lo_ok), min(hi, hi_ok)
    if field.lo_open and lo <= field.lo:
        lo = field.lo + (hi - field.lo) / _SLIDER_STEPS
    if field.hi_open and hi >= field.hi:
        hi = field.hi - (field.hi - lo) / _SLIDER_STEPS
    if not hi > lo:  # a value at the edge of a narrow range
        lo, hi = (lo_ok, hi_ok) if math.isfinite(lo_ok) and math.isfinite(hi_ok) else (value - 1.0, value + 1.0)
    return float(lo), float(hi)


def control_specs(scenario: str, strategies: list[str] | tuple[str, ...] | None = None) -> list[ControlSpec]:
    """The controls for a scenario: the main values and the tunable gains of the strategies.

    Parameters
    ----------
    scenario : str
        Shipped scenario name or TOML path (as ``--scenario``).
    strategies : sequence of str, optional
        Strategies whose tunable gains are offered (default: every registered one;
        the page shows the gains of the strategies drawn).

    Returns
    -------
    list of ControlSpec
        Main values first (in :data:`MAIN_GROUPS` order), then one group per set of
        gains, in the registry's order.  A gain shared by several strategies (the MPC
        weights) is one control listing them all.
    """
    from ..cli.params import params_rows
    from ..control.registry import STRATEGY_SPECS
    from ..scenario.fields import SPECS

    names = list(STRATEGY_SPECS) if strategies is None else list(strategies)
    _, rows = params_rows(scenario)
    by_key = {r["name"]: r for r in rows}
    owners: dict[str, list[str]] = {}
    for name in names:
        for key in STRATEGY_SPECS[name].tunable:
            owners.setdefault(key, []).append(name)
    ordered: list[tuple[str, str, tuple[str, ...]]] = []
    for group, keys in MAIN_GROUPS:
        ordered += [(k, group, ()) for k in keys]
    seen_groups: dict[tuple[str, ...], str] = {}
    for key, who in owners.items():
        group = seen_groups.setdefault(tuple(who), "Gains: " + ", ".join(who))
        ordered.append((key, group, tuple(who)))
    out = []
    for key, group, who in ordered:
        row, field = by_key[key], SPECS[key]
        value = float(row["value"])
        log = (field.lo is not None and field.hi is not None and field.lo > 0 and field.hi / field.lo >= 1e6
               and value > 0)
        lo, hi = _span(key, value, field, log)
        out.append(ControlSpec(
            key=key, group=group, strategies=who, unit=row["unit"], allowed=row["allowed"], doc=row["doc"],
            provenance=row["provenance"], source=row["source"], value=value, lo=lo, hi=hi, log=log,
            integer=field.integer))
    return out


def groups_of(specs: list[ControlSpec]) -> list[tuple[str, tuple[str, ...], list[ControlSpec]]]:
    """The controls by group, in order: ``(title, strategies, controls)``.

    Parameters
    ----------
    specs : list of ControlSpec
        From :func:`control_specs`.
    """
    out: dict[str, tuple[str, tuple[str, ...], list[ControlSpec]]] = {}
    for s in specs:
        out.setdefault(s.group, (s.group, s.strategies, []))[2].append(s)
    return list(out.values())
