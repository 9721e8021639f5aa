"""Robust tuning (``modeshift calibrate --cost bench-v2``): a strategy's free gains minimise the mean ``bench-v2``
cost (:mod:`modeshift.bench.cost_v2`) over a training set of randomised cases, within a stated budget.

The budget is a number of cost EVALUATIONS, the same for every entry: one evaluation is one point of the
gains run on every training case (one batch per case: each case has its own noise seed, a structural
value).  The search, deterministic for a given seed:

1. the scenario's own values and ``starts`` scrambled Sobol points (``seed``) of the gains' box, on the
   search scales of :func:`~modeshift.calibrate.tuning.search_scale`: ``1 + starts`` evaluations, run as
   one batch per training case;
2. Nelder-Mead in the box mapped to ``[0, 1]`` from the ``refine`` best distinct start points, one after
   the other, each with an equal share of the evaluations left (a point already evaluated is not
   counted again);
3. the best point seen, rounded to :data:`~modeshift.calibrate.tuning.TUNED_DIGITS` digits, evaluated
   once more: one evaluation, reserved from the start.

So a tuning uses at most ``budget`` evaluations (:attr:`RobustResult.evaluations` says how many).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize

from ..bench.cost import CostValue
from ..bench.cost_v2 import WEIGHTS, MeanCost, case_cost_v2, check_v2_case, mean_cost
from ..bench.suite import Case
from ..scenario import ScenarioBatch, ScenarioError, load_scenario
from ..simulate import simulate_metrics
from .fit import CalibrationError
from .free import FreeParameter
from .tuning import (
    _initial_simplex,
    _refine_starts,
    _rounded_tuned,
    _start_batch,
    _to_x,
    _TunedValues,
    check_tunable,
    free_rows,
    search_scale,
    tunable_free,
)
from .tuning import bound_flags as _bound_flags

__all__ = ["BOUND_TOL", "RobustSettings", "ROBUST_TUNING", "RobustResult", "TrainingSet", "robust_tune", "bound_flags"]


BOUND_TOL = 0.01
"""A tuned value within this distance of a bound, in its box coordinate ``z`` in ``[0, 1]`` (1 % of its range on
its search scale), is flagged as at that bound: on a logarithmic scale over 1e-9..1e9 that is a factor of 1.5, on
a 1..1e5 N m/s clutch rate up to 1.12 N m/s."""


@dataclass(frozen=True)
class RobustSettings:
    """The robust tuning's procedure (module docstring).

    Attributes
    ----------
    budget : int
        Largest number of cost evaluations (points x every training case).
    starts : int
        Sobol points of the start batch.
    seed : int
        Seed of the Sobol points.
    refine : int
        Start points from which Nelder-Mead runs.
    xatol, fatol, simplex_step : float
        Nelder-Mead's tolerances and initial simplex edge, in the mapped box.
    """

    budget: int = 80
    starts: int = 16
    seed: int = 0
    refine: int = 2
    xatol: float = 1e-3
    fatol: float = 1e-4
    simplex_step: float = 0.1


ROBUST_TUNING = RobustSettings()
"""The settings of the shipped ``bench-v2`` tuning (the same budget for every entry)."""


class _BudgetSpent(Exception):
    pass


class TrainingSet:
    """The training cases, each loaded once: base scenario with the case's overrides.

    Parameters
    ----------
    cases : sequence of Case
        The suite's training cases (``bench-v2``: every one with the physical lock-up rule).

    Raises
    ------
    InputError
        A case without the physical lock-up rule or with the armed hand-over (:func:`check_v2_case`).
    """

    def __init__(self, cases: Sequence[Case]) -> None:
        if not cases:
            raise ScenarioError("training set: no case; allowed: a suite with a train split", field="--suite")
        self.cases = tuple(cases)
        self.scenarios = [load_scenario(c.scenario, dict(c.overrides)) for c in self.cases]
        for c, sc in zip(self.cases, self.scenarios, strict=True):
            check_v2_case(c.name, {k: sc.get(k) for k in ("actuators.lockup_rule", "supervisor.arm_lockup")})
        self.durations_s = [float(sc.get("sim.duration_s")) for sc in self.scenarios]

    def evaluate(self, free: Sequence[FreeParameter], X: np.ndarray, controller: str,
                 weights: Any = WEIGHTS) -> list[tuple[MeanCost, list[CostValue]]]:
        """The mean cost at each of ``n`` points (one batch per case).

        Parameters
        ----------
        free : sequence of FreeParameter
        X : ndarray, shape (n, p)
        controller : str
        weights : mapping, optional

        Returns
        -------
        list of (MeanCost, per-case CostValue), length n
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        per_point: list[list[CostValue]] = [[] for _ in range(X.shape[0])]
        for sc, dur in zip(self.scenarios, self.durations_s, strict=True):
            batch, errors = ScenarioBatch.broadcast(sc, {f.key: X[:, i] for i, f in enumerate(free)})
            res = simulate_metrics(batch, controller)
            for j in range(X.shape[0]):
                m = {**{k: float(v[j]) for k, v in res.metrics.items()},
                     **{k: float(v[j]) for k, v in res.extended.items()}}
                status = res.status[j] if errors[j] is None else f"invalid: {errors[j]}"
                per_point[j].append(case_cost_v2(m, status, dur, weights))
        return [(mean_cost(c, weights), c) for c in per_point]


def bound_flags(free: Sequence[FreeParameter], scales: Sequence[str], x: np.ndarray,
                tol: float = BOUND_TOL) -> list[str | None]:
    """:func:`.tuning.bound_flags` with the robust tuning's tolerance :data:`BOUND_TOL` by default.

    Parameters
    ----------
    free, scales : sequences
        The free values and their search scales.
    x : ndarray
        The values.
    tol : float
        Tolerance in the box coordinate ``z`` in ``[0, 1]``.
    """
    return _bound_flags(free, scales, x, tol)


@dataclass
class RobustResult(_TunedValues):
    """Outcome of :func:`robust_tune`."""

    controller: str
    free: list[FreeParameter]
    scales: list[str]
    x_start: np.ndarray
    x_tuned: np.ndarray
    cost_start: MeanCost
    cost: MeanCost
    case_costs: list[CostValue]
    evaluations: int
    settings: RobustSettings
    n_cases: int

    @property
    def at_bound(self) -> list[str | None]:
        """Per value, the range bound it stopped at or near (:func:`bound_flags`), or None."""
        return bound_flags(self.free, self.scales, self.x_tuned)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the cost with its decomposition)."""
        return {
            "controller": self.controller,
            "free": free_rows(self.free, self.scales, self.x_start, self.x_tuned, self.at_bound),
            "cost_start": self.cost_start.to_dict(),
            "cost": self.cost.to_dict(),
            "feasible": self.cost.feasible,
            "evaluations": self.evaluations,
            "budget": self.settings.budget,
            "training_cases": self.n_cases,
            "bound_tolerance": BOUND_TOL,
        }


def robust_tune(training: TrainingSet, controller: str, free: Sequence[FreeParameter] | None = None,
                settings: RobustSettings = ROBUST_TUNING) -> RobustResult:
    """Tune a strategy's free values by the mean ``bench-v2`` cost over ``training`` (module docstring).

    Parameters
    ----------
    training : TrainingSet
    controller : str
        A built-in strategy with tunable gains.
    free : sequence of FreeParameter, optional
        Default :func:`~modeshift.calibrate.tuning.tunable_free`.
    settings : RobustSettings

    Returns
    -------
    RobustResult

    Raises
    ------
    ScenarioError
        A budget too small for the start batch and the final evaluation.
    CalibrationError
        The best point misses a condition of the cost on some training case.
    """
    free = list(free) if free is not None else tunable_free(controller)
    check_tunable(controller, free)
    if settings.starts < 1:
        raise ScenarioError(f"--starts: got {settings.starts}; allowed: an integer >= 1")
    if settings.budget < settings.starts + 2:
        raise ScenarioError(f"--budget: got {settings.budget}; allowed: at least --starts + 2 = "
                            f"{settings.starts + 2} (the start batch, the scenario's values and the final run)")
    scales = [search_scale(f) for f in free]
    p = len(free)
    base = training.scenarios[0]
    x_own, Z0 = _start_batch(base, free, scales, settings.starts, settings.seed)
    X0 = _to_x(free, scales, Z0)
    first = training.evaluate(free, X0, controller)
    used = X0.shape[0]
    seen: dict[bytes, float] = {}
    points: dict[bytes, np.ndarray] = {}
    for x, (mc, _) in zip(X0, first, strict=True):
        seen.setdefault(x.tobytes(), mc.value)
        points.setdefault(x.tobytes(), x)
    limit = settings.budget - 1  # the final evaluation is reserved

    def fun(z: np.ndarray) -> float:
        nonlocal used
        x = _to_x(free, scales, np.clip(z, 0.0, 1.0)[None, :])[0]
        key = x.tobytes()
        if key not in seen:
            if used >= share_end:
                raise _BudgetSpent
            seen[key] = training.evaluate(free, x[None, :], controller)[0][0].value
            points[key] = x
            used += 1
        return seen[key]

    starts = _refine_starts([mc.value for mc, _ in first], Z0, settings.refine)
    for i, z0 in enumerate(starts):
        share_end = used + (limit - used) // (len(starts) - i)
        try:
            minimize(fun, z0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * p,
                     options={"maxfev": 100 * settings.budget, "xatol": settings.xatol, "fatol": settings.fatol,
                              "initial_simplex": _initial_simplex(z0, settings.simplex_step)})
        except _BudgetSpent:
            pass
    best_key = min(seen, key=lambda k: seen[k])  # dicts keep insertion order: first among equals
    best = points[best_key]
    x_tuned = _rounded_tuned(free, best)
    final, case_costs = training.evaluate(free, x_tuned[None, :], controller)[0]
    used += 1
    if not final.feasible:
        bad = next(c for c in case_costs if not c.feasible)
        raise CalibrationError(f"{controller}: the best point found misses the cost's conditions on "
                               f"{final.n_infeasible} of {final.n_cases} training cases (e.g. "
                               f"{'; '.join(bad.reasons)}); widen or move the --free ranges")
    return RobustResult(controller=controller, free=free, scales=scales, x_start=x_own, x_tuned=x_tuned,
                        cost_start=first[0][0], cost=final, case_costs=case_costs, evaluations=used,
                        settings=settings, n_cases=len(training.cases))

