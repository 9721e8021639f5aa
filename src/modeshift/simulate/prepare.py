"""The constant inputs of a closed-loop run, built once per batch content and strategy.

A run needs, besides its memory rows, constants that depend only on the batch's values and the
strategy's name: the plant's parameters (``ms_plant_params`` records), the driver's demand and the
physical limits (``DRV``), the comfort filters, and the built-in strategy's design (its packed
constants: the MPC's gains of eq. (30), the supervisor's and limiter's rows, ...).  :func:`prepared`
builds them, and for a small batch (at most :data:`CACHE_MAX_BATCH` scenarios, as ``simulate`` and
interactive work run) keeps the last :data:`CACHE_ENTRIES` of them, keyed on the batch's values
themselves (every array's bytes and every structural value, so a batch of the same values built
anew finds them and a changed value never does).  The kept arrays are read-only; a run takes a
copy of the strategy with memory rows of its own (:meth:`~modeshift.control.Strategy.reset`), so
runs on several threads never share anything they write.  A strategy whose law holds resources
(the constrained MPC's QP solvers) is built for every run.
"""

from __future__ import annotations

import copy
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ..control import Strategy, make_strategy
from ..control.law import Law
from ..metrics.cabin import comfort_filters
from ..plant import layout as PL
from ..scenario import ScenarioBatch
from ..scenario.limits import physical_limits
from . import loop
from .native_loop import RunPlan

__all__ = ["Prepared", "prepared", "clear_cache", "CACHE_MAX_BATCH", "CACHE_ENTRIES"]

CACHE_MAX_BATCH = 64
"""Batches of at most this many scenarios keep their constants for the next run of the same values."""
CACHE_ENTRIES = 32
"""How many batches' constants are kept (the least recently used go first)."""

_cache: OrderedDict[tuple, Prepared] = OrderedDict()
_lock = threading.Lock()


@dataclass(frozen=True)
class Prepared:
    """The constants of a run of one batch (read-only arrays).

    Attributes
    ----------
    Ts : float
        Sample time, s.
    N : int
        Samples of the horizon.
    PP : ndarray
        The plant's parameters, one ``ms_plant_params`` record per scenario.
    DRV : ndarray, shape (B, N_DRV)
        The driver's demand and the physical limits per scenario.
    sos : ndarray, shape (7, 6)
        The comfort filters (:func:`modeshift.metrics.cabin.comfort_filters`).
    template : Strategy or None
        The built-in strategy, designed (None: built for every run, or a strategy passed in).
    """

    Ts: float
    N: int
    PP: np.ndarray
    DRV: np.ndarray
    sos: np.ndarray
    template: Strategy | None
    plans: dict = field(default_factory=dict, compare=False, repr=False)
    """The template's runs planned so far (:meth:`plan`)."""

    def strategy(self, controller: str, batch: ScenarioBatch) -> Strategy:
        """A strategy for one run: a copy of the template with fresh memory rows, or one built now.

        Parameters
        ----------
        controller : str
            The built-in strategy's name.
        batch : ScenarioBatch
            The run's batch (used when no template is kept).

        Returns
        -------
        Strategy
        """
        if self.template is None:
            return make_strategy(controller, batch)
        s = _copy(self.template)
        s.reset()  # memory rows of its own (state, work, the law's): nothing written is shared
        return s

    def plan(self, energies: bool, record: bool, post: float, post_x: float) -> RunPlan:
        """The template's run of this batch, planned once (:class:`~.native_loop.RunPlan`).

        Parameters
        ----------
        energies, record : bool
            Book the energies; keep the trajectories.
        post, post_x : float
            The comfort window after lock-up and its extension, s.

        Returns
        -------
        RunPlan
        """
        key = (energies, record, post, post_x)
        p = self.plans.get(key)
        if p is None:
            t = self.template
            if t is None:
                raise RuntimeError("closed loop: no designed strategy to plan a run of")
            # the template's rows are those of a strategy just reset (Strategy.reset, run by its constructor)
            p = RunPlan(t.kinds, t.params, t.law.params, t.state, t.law_state, t.law_int, self.PP, self.DRV,
                        self.sos, self.N, self.Ts, energies, record, post, post_x)
            self.plans[key] = p
        return p


def _copy(obj: Strategy) -> Strategy:
    """``copy.copy(obj)``: for a class that copies as a plain object does, its attributes into a new instance
    (what ``copy.copy`` does through ``__reduce_ex__``), else ``copy.copy``."""
    cls = type(obj)
    if (cls.__reduce_ex__ is object.__reduce_ex__ and cls.__reduce__ is object.__reduce__
            and cls.__getstate__ is object.__getstate__ and not hasattr(cls, "__copy__")
            and not hasattr(cls, "__setstate__") and type(getattr(obj, "__dict__", None)) is dict):
        new = cls.__new__(cls)
        new.__dict__.update(obj.__dict__)
        return new
    return copy.copy(obj)


def _frozen(a: np.ndarray, keep: bool = True) -> np.ndarray:
    if keep:
        a.flags.writeable = False
    return a


_NAMES_KEPT = 8
"""How many orders of value names :func:`_key` numbers (the others are keyed by their tuple)."""
_names_seen: list[tuple[str, ...]] = []


def _names_code(names: tuple[str, ...]) -> int | tuple[str, ...]:
    """The number of a tuple of value names among those seen (a tuple hashes anew each time, a number does not;
    equal tuples of the same strings compare at once), or the tuple itself once :data:`_NAMES_KEPT` are."""
    for i, seen in enumerate(_names_seen):
        if seen == names:
            return i
    with _lock:
        if len(_names_seen) < _NAMES_KEPT:
            if names not in _names_seen:
                _names_seen.append(names)
            return _names_seen.index(names)
    return names


def _key(batch: ScenarioBatch, controller: str | None) -> tuple:
    return (controller, batch.size, _names_code(tuple(batch.values)), batch._content(),
            tuple(batch.structural.items()))


def _build(batch: ScenarioBatch, controller: str | None, keep: bool) -> Prepared:
    Ts = float(batch["sim.sample_time_s"])
    N = int(round(float(batch["sim.duration_s"]) / Ts))
    v = batch.values
    DRV = np.ascontiguousarray(np.concatenate([np.stack([v["driver.T_dem0_Nm"], v["driver.demand_rate_Nm_s"],
                                                         v["driver.T_dem_max_Nm"]], axis=1),
                                               physical_limits(batch)], axis=1))
    if DRV.shape[1] != loop.N_DRV:
        raise RuntimeError(f"closed loop: {DRV.shape[1]} driver and limit columns, the loop reads {loop.N_DRV}")
    sos = comfort_filters(Ts, float(batch["sim.accelerometer_rate_Hz"]))
    template = None
    if keep and controller is not None:
        s = make_strategy(controller, batch)
        if type(s.law).close is Law.close:  # no resources held: the design can serve other runs
            template = s
            for a in (s.params, s.law.params):
                _frozen(a)
    return Prepared(Ts, N, _frozen(PL.plant_parameters(batch), keep), _frozen(DRV, keep), _frozen(sos.copy(), keep),
                    template)


def prepared(batch: ScenarioBatch, controller: str | None) -> Prepared:
    """The constants of a run of ``batch`` with the built-in strategy ``controller`` (None: a strategy passed in).

    Parameters
    ----------
    batch : ScenarioBatch
        The scenarios (checked by the caller).
    controller : str or None
        A built-in strategy's name, or None when the run has its own strategy object.

    Returns
    -------
    Prepared
    """
    if batch.size > CACHE_MAX_BATCH:
        return _build(batch, controller, False)
    key = _key(batch, controller)
    with _lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit
    p = _build(batch, controller, True)
    with _lock:
        _cache[key] = p
        while len(_cache) > CACHE_ENTRIES:
            _cache.popitem(last=False)
    return p


def clear_cache() -> None:
    """Forget every kept batch's constants."""
    with _lock:
        _cache.clear()
