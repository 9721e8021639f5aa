"""Tuning by a cost (``modeshift calibrate --cost bench-v1``): a strategy's free gains minimise the benchmark's
cost on its nominal case (the procedure: :mod:`modeshift.calibrate`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from ..bench.cost import TUNING, CostValue, TuningSettings, bench_costs
from ..scenario import Scenario, ScenarioBatch, ScenarioError
from ..scenario.fields import SPECS
from ..simulate import simulate_metrics
from .fit import CalibrationError, finite_or_none
from .free import AT_BOUND_TOL, FreeParameter

__all__ = ["TUNED_DIGITS", "search_scale", "tunable_free", "check_tunable", "bound_flags", "free_rows", "TuningResult",
           "evaluate_cost", "tune"]

_SPECS = SPECS  # the live table: the laws' sections are entered when modeshift.control is imported

TUNED_DIGITS = 6
"""Significant digits of a tuned value (as the tuned file holds it)."""


def search_scale(free: FreeParameter) -> str:
    """How :func:`tune` maps a free value's range to its box coordinate ``z`` in ``[0, 1]``.

    Parameters
    ----------
    free : FreeParameter

    Returns
    -------
    str
        ``"log"`` (``x = lo (hi/lo)^z``) for ``lo > 0`` and ``hi >= 100 lo``; ``"log1p"``
        (``x = (1 + hi)^z - 1``) for ``lo == 0`` and ``hi >= 100``; ``"linear"`` otherwise.

    Examples
    --------
    >>> [search_scale(FreeParameter(k, lo, hi)) for k, lo, hi in
    ...  [("controller.r_w2", 1e-9, 1e9), ("smc.capacity_Nm", 0.0, 2000.0), ("driver.T_dem0_Nm", 45.0, 60.0)]]
    ['log', 'log1p', 'linear']
    """
    if free.lo > 0 and free.hi >= 100 * free.lo:
        return "log"
    if free.lo == 0 and free.hi >= 100:
        return "log1p"
    return "linear"


def _to_x(free: Sequence[FreeParameter], scales: Sequence[str], Z: np.ndarray) -> np.ndarray:
    X = np.empty_like(Z, dtype=float)
    for i, (f, s) in enumerate(zip(free, scales, strict=True)):
        z = Z[..., i]
        if s == "log":
            x = f.lo * np.exp(z * math.log(f.hi / f.lo))
        elif s == "log1p":
            x = np.expm1(z * math.log1p(f.hi))
        else:
            x = f.lo + z * (f.hi - f.lo)
        X[..., i] = np.clip(x, f.lo, f.hi)
    return X


def _to_z(free: Sequence[FreeParameter], scales: Sequence[str], x: np.ndarray) -> np.ndarray:
    z = np.empty(len(free))
    for i, (f, s) in enumerate(zip(free, scales, strict=True)):
        xi = min(max(float(x[i]), f.lo), f.hi)
        if s == "log":
            z[i] = math.log(xi / f.lo) / math.log(f.hi / f.lo)
        elif s == "log1p":
            z[i] = math.log1p(xi) / math.log1p(f.hi)
        else:
            z[i] = (xi - f.lo) / (f.hi - f.lo)
    return np.clip(z, 0.0, 1.0)


def check_tunable(controller: str, free: Sequence[FreeParameter]) -> None:
    """Refuse a free value of the benchmark's fair tuning that is not one of the strategy's ``tunable`` fields.

    A fair entry tunes its controller's gains, never the car or the case (``vehicle.*``, ``road.*``,
    ``driver.*``) nor another strategy's gains.

    Parameters
    ----------
    controller : str
        A built-in strategy.
    free : sequence of FreeParameter
        The free values.

    Raises
    ------
    ScenarioError
        A value that is not a tunable gain of ``controller`` (one line naming ``--free`` and the allowed ones).
    """
    from ..control.registry import STRATEGY_SPECS

    tunable = STRATEGY_SPECS[controller].tunable
    for f in free:
        if f.key not in tunable:
            allowed = ", ".join(tunable) if tunable else f"none ({controller} has no tunable gains)"
            raise ScenarioError(f"--free {f.key}: not a tunable gain of {controller} (fair tuning tunes only the "
                                f"strategy's gains, never the car or the case); allowed: {allowed}", field="--free")


def tunable_free(controller: str) -> list[FreeParameter]:
    """The free values of a strategy's fair tuning: its ``tunable`` fields over their allowed ranges.

    Parameters
    ----------
    controller : str
        A built-in strategy (``STRATEGY_SPECS``).

    Raises
    ------
    ScenarioError
        Unknown strategy, or one without tunable gains (one line).
    """
    from ..control.registry import STRATEGY_SPECS

    if controller not in STRATEGY_SPECS:
        raise ScenarioError(f"--controller: got {controller!r}; allowed: {', '.join(STRATEGY_SPECS)} or all")
    keys = STRATEGY_SPECS[controller].tunable
    if not keys:
        with_gains = [n for n, s in STRATEGY_SPECS.items() if s.tunable]
        raise ScenarioError(f"--controller {controller}: has no tunable gains; allowed: {', '.join(with_gains)} or all")
    out = []
    for k in keys:
        spec = _SPECS[k]
        if spec.lo is None or spec.hi is None or spec.lo_open or spec.hi_open:
            raise ScenarioError(f"{k}: its allowed range is not a closed interval; give --free {k}=lo:hi")
        out.append(FreeParameter(k, float(spec.lo), float(spec.hi)))
    return out


def bound_flags(free: Sequence[FreeParameter], scales: Sequence[str], x: np.ndarray,
                tol: float) -> list[str | None]:
    """For each value, ``"lower"`` or ``"upper"`` when it lies within ``tol`` of that bound on its search scale.

    Parameters
    ----------
    free, scales : sequences
        The free values and their search scales.
    x : ndarray
        The values.
    tol : float
        Tolerance in the box coordinate ``z`` in ``[0, 1]``.
    """
    z = _to_z(free, scales, x)
    return ["lower" if zi <= tol else "upper" if zi >= 1.0 - tol else None for zi in z]


def free_rows(free: Sequence[FreeParameter], scales: Sequence[str], x_start: np.ndarray, x_tuned: np.ndarray,
              at_bound: Sequence[str | None]) -> list[dict[str, Any]]:
    """A tuning's free values as JSON rows: key, range, scale, start, tuned value and the bound it stopped at.

    Parameters
    ----------
    free, scales : sequences
        The free values and their search scales.
    x_start, x_tuned : ndarray
        The start and the tuned values.
    at_bound : sequence
        Per value, the bound it stopped at, or None.
    """
    return [{"key": f.key, "lo": f.lo, "hi": f.hi, "scale": s, "start": float(x0), "tuned": float(x), "at_bound": b}
            for f, s, x0, x, b in zip(free, scales, x_start, x_tuned, at_bound, strict=True)]


def _start_batch(base: Scenario, free: Sequence[FreeParameter], scales: Sequence[str], starts: int,
                 seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The search's start batch: the scenario's own values (clipped into the ranges) and ``starts`` scrambled
    Sobol points of the box.

    Parameters
    ----------
    base : Scenario
        The scenario whose own values come first.
    free, scales : sequences
        The free values and their search scales.
    starts : int
        Sobol points after the scenario's values (at least 1).
    seed : int
        Seed of the Sobol points.

    Returns
    -------
    x_own : ndarray, shape (p,)
        The scenario's values, clipped (the free values' units).
    Z0 : ndarray, shape (starts + 1, p)
        The batch in the box coordinates ``z``, ``x_own`` first.
    """
    x_own = np.array([min(max(float(base.get(f.key)), f.lo), f.hi) for f in free])
    z_own = _to_z(free, scales, x_own)
    m = int(math.ceil(math.log2(starts)))
    Zs = qmc.Sobol(d=len(free), scramble=True, seed=seed).random_base2(m)[:starts]
    return x_own, np.vstack([z_own[None, :], Zs])


def _refine_starts(values: Sequence[float], Z0: np.ndarray, refine: int) -> list[np.ndarray]:
    """The distinct points of the start batch from which Nelder-Mead runs: the ``refine`` cheapest, first among
    equals in batch order.

    Parameters
    ----------
    values : sequence of float
        The cost of each point of the batch.
    Z0 : ndarray, shape (n, p)
        The batch in the box coordinates.
    refine : int
        How many start points at the most.
    """
    order = np.argsort(values, kind="stable")
    starts: list[np.ndarray] = []
    for j in order:
        if len(starts) >= refine:
            break
        if all(not np.array_equal(Z0[j], z) for z in starts):
            starts.append(Z0[j])
    return starts


def _initial_simplex(z0: np.ndarray, step: float) -> np.ndarray:
    """Nelder-Mead's initial simplex at ``z0``: one vertex per coordinate, ``step`` along it (inwards where the
    box would end first).

    Parameters
    ----------
    z0 : ndarray, shape (p,)
        The start point in the box coordinates.
    step : float
        Edge of the simplex, in the box coordinates.
    """
    p = z0.shape[0]
    simplex = np.repeat(z0[None, :], p + 1, axis=0)
    for i in range(p):
        simplex[i + 1, i] += step if z0[i] + step <= 1.0 else -step
    return simplex


def _rounded_tuned(free: Sequence[FreeParameter], best: np.ndarray) -> np.ndarray:
    """The best point with :data:`TUNED_DIGITS` significant digits (as the tuned file holds it), in the ranges.

    Parameters
    ----------
    free : sequence of FreeParameter
        The free values.
    best : ndarray, shape (p,)
        The best point found (the free values' units).
    """
    return np.array([min(max(float(f"{x:.{TUNED_DIGITS}g}"), f.lo), f.hi) for f, x in zip(free, best, strict=True)])


class _TunedValues:
    """The ``values`` of a tuning's result (a dataclass with ``free`` and ``x_tuned``)."""

    free: list[FreeParameter]
    x_tuned: np.ndarray

    @property
    def values(self) -> dict[str, float]:
        """Tuned values by dotted name."""
        return {f.key: float(x) for f, x in zip(self.free, self.x_tuned, strict=True)}


@dataclass
class TuningResult(_TunedValues):
    """Outcome of :func:`tune` (values in the free values' units)."""

    controller: str
    free: list[FreeParameter]
    scales: list[str]
    """Search scale of each free value (:func:`search_scale`)."""
    x_start: np.ndarray
    """The scenario's own values (clipped into the ranges)."""
    x_tuned: np.ndarray
    cost_start: CostValue
    cost: CostValue
    metrics: dict[str, float]
    """METRIC_KEYS and EXTENDED_KEYS at the tuned values (NaN: undefined)."""
    status: str
    n_runs: int
    """Runs the tuning used (start batch, local refinements, the final run)."""
    settings: TuningSettings

    @property
    def at_bound(self) -> list[str | None]:
        """For each free value, the bound of its range it stopped on (within :data:`AT_BOUND_TOL` of the box
        coordinate ``z``, so on its search scale), or None."""
        return bound_flags(self.free, self.scales, self.x_tuned, AT_BOUND_TOL)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "controller": self.controller,
            "free": free_rows(self.free, self.scales, self.x_start, self.x_tuned, self.at_bound),
            "cost_start": self.cost_start.value,
            "cost": self.cost.value,
            "terms": {k: finite_or_none(v) for k, v in self.cost.terms.items()},
            "feasible": self.cost.feasible,
            "metrics": {k: finite_or_none(v) for k, v in self.metrics.items()},
            "status": self.status,
            "n_runs": self.n_runs,
        }


def evaluate_cost(base: Scenario, free: Sequence[FreeParameter], X: np.ndarray,
                  controller: str) -> tuple[list[CostValue], list[dict[str, float]], list[str]]:
    """The benchmark cost at several points of the free values, as ONE batch.

    Parameters
    ----------
    base : Scenario
    free : sequence of FreeParameter
    X : ndarray, shape (n, p)
        Values of the free parameters (their units) at ``n`` points.
    controller : str

    Returns
    -------
    costs : list of CostValue
    metrics : list of dict
        METRIC_KEYS and EXTENDED_KEYS of each run.
    status : list of str
        Each run's status (``invalid: ...`` for a point the scenario's rules refuse).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    batch, errors = ScenarioBatch.broadcast(base, {f.key: X[:, i] for i, f in enumerate(free)})
    res = simulate_metrics(batch, controller)
    status = [s if e is None else f"invalid: {e}" for s, e in zip(res.status, errors, strict=True)]
    costs = bench_costs(res.metrics, res.extended, status)
    mets = [{**{k: float(v[j]) for k, v in res.metrics.items()}, **{k: float(v[j]) for k, v in res.extended.items()}}
            for j in range(X.shape[0])]
    return costs, mets, status


def tune(base: Scenario, controller: str, free: Sequence[FreeParameter] | None = None,
         settings: TuningSettings = TUNING) -> TuningResult:
    """Tune a strategy's free values by the benchmark cost (module docstring).

    Parameters
    ----------
    base : Scenario
        The case (the cost's nominal case); its values of the free parameters, clipped
        into their ranges, are one of the start points.
    controller : str
        A built-in strategy.
    free : sequence of FreeParameter, optional
        The free values (default: :func:`tunable_free`).
    settings : TuningSettings
        Start-set size, seed, refinements, run budget and tolerances.

    Returns
    -------
    TuningResult

    Raises
    ------
    CalibrationError
        The best point found misses a condition of the cost (no lock-up in time, a stall,
        bound violations): no defined result.
    """
    free = list(free) if free is not None else tunable_free(controller)
    check_tunable(controller, free)
    if settings.starts < 1:
        raise ScenarioError(f"--starts: got {settings.starts}; allowed: an integer >= 1")
    scales = [search_scale(f) for f in free]
    p = len(free)
    x_own, Z0 = _start_batch(base, free, scales, settings.starts, settings.seed)
    X0 = _to_x(free, scales, Z0)
    costs0, mets0, stat0 = evaluate_cost(base, free, X0, controller)
    n_runs = X0.shape[0]
    # every run so far, in the order made: the cheapest (first among equals) is the result
    seen: dict[bytes, tuple[float, np.ndarray]] = {}
    for x, c in zip(X0, costs0, strict=True):
        seen.setdefault(x.tobytes(), (c.value, x))

    def fun(z: np.ndarray) -> float:
        nonlocal n_runs
        x = _to_x(free, scales, np.clip(z, 0.0, 1.0)[None, :])[0]
        key = x.tobytes()
        if key not in seen:
            c, _, _ = evaluate_cost(base, free, x[None, :], controller)
            n_runs += 1
            seen[key] = (c[0].value, x)
        return seen[key][0]

    for z0 in _refine_starts([c.value for c in costs0], Z0, settings.refine):
        minimize(fun, z0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * p,
                 options={"maxfev": settings.maxfev, "xatol": settings.xatol, "fatol": settings.fatol,
                          "initial_simplex": _initial_simplex(z0, settings.simplex_step)})
    best = min(seen.values(), key=lambda cv: cv[0])[1]
    x_tuned = _rounded_tuned(free, best)
    costs, mets, stat = evaluate_cost(base, free, x_tuned[None, :], controller)
    n_runs += 1
    if not costs[0].feasible:
        raise CalibrationError(f"{controller}: the best point found misses the cost's conditions "
                               f"({'; '.join(costs[0].reasons)}); widen or move the --free ranges")
    return TuningResult(controller=controller, free=free, scales=scales, x_start=x_own, x_tuned=x_tuned,
                        cost_start=costs0[0], cost=costs[0], metrics=mets[0], status=stat[0], n_runs=n_runs,
                        settings=settings)
