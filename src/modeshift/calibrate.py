"""Calibration: fit chosen scenario values to target metrics by bounded least squares.

The residual of target ``i`` is the normalised error ``(ours_i - target_i) / scale_i``
(``scale_i`` defaults to ``|target_i|``; for a zero target, one sample time
(0.01 s) for a time and 1 otherwise).  :func:`calibrate` minimises
``sum_i r_i^2`` over the free values inside their bounds with
:func:`scipy.optimize.least_squares` (trust-region reflective).  The free values
are mapped to ``[0, 1]`` and the Jacobian is taken by forward differences, with
all perturbed scenarios of one Jacobian run as ONE batch through
:func:`modeshift.simulate_batch` (the package's single engine).

Targets are Table 1 of the paper (``"table1"``) or a TOML file of a user's own
measured transition::

    # metric key = value, per controller (see modeshift.metrics.METRIC_KEYS)
    [paper-mpc]
    lock_time_s = 0.91
    clutch_friction_work_J = 7.47

    [scale]            # optional: normalisation per metric key
    lock_time_s = 0.05

A run that does not lock up has undefined metrics; during the search such a
point gets the residual :data:`UNDEFINED_RESIDUAL` for each undefined target so
that the optimiser moves away from it, and a fit that ends at such a point is
reported as a failure, never as a number.

A fitted value that ends on a bound of its range (within :data:`AT_BOUND_TOL` of
the range) is flagged (:attr:`CalibrationResult.at_bound`, ``at_bound`` in
:meth:`CalibrationResult.to_dict`): the best value may lie outside the range, and
:func:`widened_range` proposes a wider one.

Tuning by a cost (:func:`tune`, ``modeshift calibrate --cost bench-v1``): instead of
targets, a strategy's free gains minimise the benchmark's cost
(:mod:`modeshift.bench.cost`) on its nominal case.  The free values default to the
strategy's ``StrategySpec.tunable`` fields over their whole allowed ranges
(:func:`tunable_free`).  Each value is searched in a box coordinate ``z`` in ``[0, 1]``
(:func:`search_scale`): logarithmic for a positive range spanning at least a factor
100, ``log(1 + x)`` for a range from 0 to at least 100 (in the value's unit), linear
otherwise, so that a weight from 1e-9 to 1e9 or a capacity from 0 to 2000 N m gets as
many trial points per factor of 10 as per step of its useful region.  The procedure
(settings :data:`modeshift.bench.cost.TUNING`):

1. the scenario's own values and ``starts`` scrambled Sobol points (seeded) of the box,
   run as ONE batch;
2. from each of the ``refine`` cheapest distinct start points, Nelder-Mead in the box
   with bounds (:func:`scipy.optimize.minimize`, fixed tolerances and run budget);
3. the cheapest point of all runs, rounded to 6 significant digits (what the tuned file
   holds) and run once more: its cost and metrics are the result.

Every run is deterministic (the nominal case has no sensor noise and the batch engine
gives each scenario bit for bit the metrics of a single run), so the same command
gives the same values.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares, minimize
from scipy.stats import qmc

from .bench.cost import TUNING, CostValue, TuningSettings, bench_costs
from .metrics import METRIC_KEYS
from .paper import TABLE1
from .scenario import Scenario, ScenarioBatch, ScenarioError, field_specs
from .simulate import SimulationError, simulate_batch, simulate_metrics

__all__ = [
    "FreeParameter",
    "Target",
    "CalibrationResult",
    "CalibrationError",
    "UNDEFINED_RESIDUAL",
    "AT_BOUND_TOL",
    "TABLE1_TARGET_KEYS",
    "parse_free",
    "load_targets",
    "evaluate",
    "calibrate",
    "fitted_scenario",
    "bound_reached",
    "widened_range",
    "TUNED_DIGITS",
    "search_scale",
    "tunable_free",
    "check_tunable",
    "TuningResult",
    "evaluate_cost",
    "tune",
]

UNDEFINED_RESIDUAL = 10.0
"""Normalised residual given to a target whose metric is undefined (no lock-up) during the search."""

AT_BOUND_TOL = 1e-3
"""A fitted value within this fraction of its ``--free`` range from a bound counts as stopped on that bound."""

TABLE1_TARGET_KEYS = (
    "transition_duration_s",
    "slip_start_s",
    "slip_duration_s",
    "max_abs_jerk_m_s3",
    "accel_min_m_s2",
    "accel_max_m_s2",
    "clutch_friction_work_J",
)
"""Table 1's entries used as targets: its five rows (the acceleration range as
min and max, the slipping interval as start and duration).  ``lock_time_s`` is
left out: the transition starts at t = 0, so it equals the transition duration
and would count twice."""

_SPECS = field_specs()


class CalibrationError(SimulationError):
    """The fit could not produce a defined result (exit code 1 in the CLI)."""


@dataclass(frozen=True)
class FreeParameter:
    """A scenario value the fit may change, within ``[lo, hi]`` (its unit)."""

    key: str
    lo: float
    hi: float


@dataclass(frozen=True)
class Target:
    """One target: a metric of one controller, its value and its normalisation."""

    controller: str
    metric: str
    value: float
    scale: float


def bound_reached(free: FreeParameter, x: float, tol: float = AT_BOUND_TOL) -> str | None:
    """Whether a fitted value stopped on a bound of its range.

    Parameters
    ----------
    free : FreeParameter
        The value's range.
    x : float
        The fitted value (its unit).
    tol : float
        Distance from a bound, as a fraction of the range ``hi - lo``, that still counts as on it.

    Returns
    -------
    str or None
        ``"lower"``, ``"upper"`` or ``None`` (inside the range).

    Examples
    --------
    >>> f = FreeParameter("driver.T_dem0_Nm", 45.0, 60.0)
    >>> bound_reached(f, 45.00000001), bound_reached(f, 52.0), bound_reached(f, 60.0)
    ('lower', None, 'upper')
    """
    width = free.hi - free.lo
    if x <= free.lo + tol * width:
        return "lower"
    if x >= free.hi - tol * width:
        return "upper"
    return None


def widened_range(free: FreeParameter, side: str) -> tuple[float, float] | None:
    """A range that leaves the fit room past the bound it stopped on.

    The bound on ``side`` moves out by the range's width, no further than the values
    the scenario allows (halfway to an open limit).

    Parameters
    ----------
    free : FreeParameter
        The range the fit used.
    side : str
        ``"lower"`` or ``"upper"``: the bound the fit stopped on.

    Returns
    -------
    (lo, hi) or None
        ``None`` when that bound already is the limit of the allowed values.

    Examples
    --------
    >>> widened_range(FreeParameter("driver.T_dem0_Nm", 45.0, 60.0), "lower")
    (30.0, 60.0)
    >>> widened_range(FreeParameter("road.f_r", 0.0, 0.05), "lower") is None
    True
    """
    spec = _SPECS[free.key]
    width = free.hi - free.lo
    if side == "lower":
        new = free.lo - width
        if spec.lo is not None and (new < spec.lo or (spec.lo_open and new <= spec.lo)):
            new = (spec.lo + free.lo) / 2 if spec.lo_open else spec.lo
        return None if new >= free.lo else (new, free.hi)
    new = free.hi + width
    if spec.hi is not None and (new > spec.hi or (spec.hi_open and new >= spec.hi)):
        new = (spec.hi + free.hi) / 2 if spec.hi_open else spec.hi
    return None if new <= free.hi else (free.lo, new)


def _default_scale(metric: str, value: float) -> float:
    if value != 0:
        return abs(value)
    return 0.01 if metric.endswith("_s") else 1.0


def parse_free(items: Iterable[str]) -> list[FreeParameter]:
    """Parse ``--free name=lo:hi`` strings.

    Parameters
    ----------
    items : iterable of str
        Strings ``section.key=lo:hi`` (bounds in the value's unit).

    Returns
    -------
    list of FreeParameter

    Raises
    ------
    ScenarioError
        Unknown or non-numeric name, malformed or empty range, range outside
        the value's allowed bounds, a name given twice (one line each).
    """
    out: list[FreeParameter] = []
    for item in items:
        if "=" not in item or ":" not in item.split("=", 1)[1]:
            raise ScenarioError(f"--free {item!r}: expected section.key=lo:hi, e.g. supervisor.epsilon_rad_s=10:30")
        key, rng = (s.strip() for s in item.split("=", 1))
        if key not in _SPECS:
            sec = key.split(".", 1)[0]
            names = [k for k in _SPECS if k.startswith(sec + ".")] or [
                f"sections {', '.join({k.split('.')[0] for k in _SPECS})}"
            ]
            raise ScenarioError(f"--free {key}: unknown value; allowed: {', '.join(names)}")
        spec = _SPECS[key]
        if spec.structural or spec.choices is not None or spec.boolean or spec.integer:
            raise ScenarioError(f"--free {key}: not a continuous value; allowed: a real-valued, non-structural value")
        lo_s, hi_s = (s.strip() for s in rng.split(":", 1))
        try:
            lo, hi = float(lo_s), float(hi_s)
        except ValueError:
            raise ScenarioError(f"--free {key}: range {rng!r} is not lo:hi with two numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
            raise ScenarioError(f"--free {key}: range {rng!r}; allowed: finite numbers with lo < hi")
        for v in (lo, hi):
            if spec.bad_mask(np.array([v]))[0]:
                raise ScenarioError(
                    f"--free {key}: bound {v:g} outside the allowed values ({spec.allowed()} [{spec.unit}])"
                )
        if any(f.key == key for f in out):
            raise ScenarioError(f"--free {key}: given twice")
        out.append(FreeParameter(key, lo, hi))
    if not out:
        raise ScenarioError("--free: give at least one section.key=lo:hi")
    return out


def load_targets(
    source: str | Path, controllers: Sequence[str] | None = None, ignore: Iterable[str] = ()
) -> list[Target]:
    """Targets from ``"table1"`` or a TOML file (see the module docstring).

    Parameters
    ----------
    source : str or Path
        ``"table1"`` or the path of a targets file.
    controllers : sequence of str, optional
        Keep only the targets of these controllers.
    ignore : iterable of str
        Targets to leave out, as ``controller.metric`` (e.g. ``baseline.accel_max_m_s2``).

    Raises
    ------
    ScenarioError
        Bad file, unknown controller or metric, non-numeric value (one line).
    """
    from .control import STRATEGIES

    if str(source) == "table1":
        data: dict[str, Any] = {c: {k: v for k, v in m.items() if k in TABLE1_TARGET_KEYS} for c, m in TABLE1.items()}
        scales: dict[str, Any] = {}
        origin = "table1"
    else:
        p = Path(source)
        if not p.exists():
            raise ScenarioError(f"--targets: got {str(source)!r}; allowed: table1 or an existing TOML file")
        from .fileio import MAX_TEXT_INPUT_BYTES, read_input_bytes

        blob = read_input_bytes(p, "--targets", max_bytes=MAX_TEXT_INPUT_BYTES, what="table1 or a TOML file")
        try:
            data = tomllib.loads(blob.decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise ScenarioError(f"--targets {p}: not UTF-8 text (byte {blob[exc.start]:#04x} at offset {exc.start})"
                                ) from None
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"--targets {p}: not valid TOML: {str(exc).splitlines()[0]}") from None
        scales = data.pop("scale", {})
        origin = str(p)
        if not isinstance(scales, dict):
            raise ScenarioError(f"--targets {origin}: scale: must be a table of metric = positive number")
    for k, v in scales.items():
        if k not in METRIC_KEYS:
            raise ScenarioError(f"--targets {origin}: scale.{k}: unknown metric; allowed: {', '.join(METRIC_KEYS)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or not math.isfinite(v):
            raise ScenarioError(f"--targets {origin}: scale.{k}: got {v!r}; allowed: a positive number")
    ign = set(ignore)
    for s in ign:
        c, _, m = s.partition(".")
        if c not in data or m not in METRIC_KEYS:
            raise ScenarioError(
                f"--ignore {s!r}: allowed: controller.metric with a controller of the targets "
                f"({', '.join(data)}) and a metric key"
            )
    if controllers:
        for c in controllers:
            if c not in data:
                raise ScenarioError(f"--controller {c!r}: the targets have none for it; allowed: {', '.join(data)}")
    out: list[Target] = []
    for c, metrics in data.items():
        if c not in STRATEGIES:
            raise ScenarioError(
                f"--targets {origin}: {c!r}: unknown controller; allowed: {', '.join(STRATEGIES)}, scale"
            )
        if not isinstance(metrics, dict):
            raise ScenarioError(f"--targets {origin}: {c}: must be a table of metric = value")
        if controllers and c not in controllers:
            continue
        for k, v in metrics.items():
            if k not in METRIC_KEYS:
                raise ScenarioError(f"--targets {origin}: {c}.{k}: unknown metric; allowed: {', '.join(METRIC_KEYS)}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"--targets {origin}: {c}.{k}: got {v!r}; allowed: a finite number")
            if f"{c}.{k}" in ign:
                continue
            out.append(Target(c, k, float(v), float(scales.get(k, _default_scale(k, float(v))))))
    if not out:
        raise ScenarioError(f"--targets {origin}: no targets left")
    return out


def evaluate(
    base: Scenario, free: Sequence[FreeParameter], X: np.ndarray, controllers: Sequence[str]
) -> dict[str, dict[str, np.ndarray]]:
    """Metrics at several points of the free values, as one batch per controller.

    Parameters
    ----------
    base : Scenario
    free : sequence of FreeParameter
    X : ndarray, shape (n, p)
        Values of the ``p`` free parameters (their units) at ``n`` points.
    controllers : sequence of str

    Returns
    -------
    dict
        Controller -> metric key -> array of shape (n,) (NaN where undefined).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    cols = {f.key: X[:, i] for i, f in enumerate(free)}
    batch, errors = ScenarioBatch.broadcast(base, cols)
    bad = [e for e in errors if e is not None]
    if bad:
        raise ScenarioError(bad[0])
    out = {}
    for c in controllers:
        br = simulate_batch(batch, c)
        out[c] = {k: np.asarray(v, dtype=float) for k, v in br.metrics.items()}
    return out


def _residuals(metrics: Mapping[str, Mapping[str, np.ndarray]], targets: Sequence[Target]) -> np.ndarray:
    """Normalised residuals, shape (n, m); undefined metrics give NaN."""
    cols = [(metrics[t.controller][t.metric] - t.value) / t.scale for t in targets]
    return np.stack(cols, axis=1)


@dataclass
class CalibrationResult:
    """Outcome of :func:`calibrate` (values in the free parameters' units)."""

    free: list[FreeParameter]
    targets: list[Target]
    x_start: np.ndarray
    x_fit: np.ndarray
    ours_start: np.ndarray
    """Our metric for each target at the start (NaN: undefined)."""
    ours_fit: np.ndarray
    residual_start: np.ndarray
    residual_fit: np.ndarray
    success: bool
    message: str
    n_evaluations: int
    """Scenario runs (per controller) the fit used."""

    @property
    def at_bound(self) -> list[str | None]:
        """For each free value, the bound of its range it stopped on (``"lower"``, ``"upper"``) or ``None``."""
        return [bound_reached(f, float(x)) for f, x in zip(self.free, self.x_fit, strict=True)]

    @property
    def cost_start(self) -> float:
        """Sum of squared normalised residuals at the start."""
        return float(np.sum(self.residual_start**2))

    @property
    def cost_fit(self) -> float:
        """Sum of squared normalised residuals at the fit."""
        return float(np.sum(self.residual_fit**2))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "free": [
                {"key": f.key, "lo": f.lo, "hi": f.hi, "start": float(s), "fitted": float(x), "at_bound": b}
                for f, s, x, b in zip(self.free, self.x_start, self.x_fit, self.at_bound, strict=True)
            ],
            "targets": [
                {
                    "controller": t.controller,
                    "metric": t.metric,
                    "target": t.value,
                    "scale": t.scale,
                    "ours_start": _f(o0),
                    "ours_fit": _f(o1),
                    "residual_start": _f(r0),
                    "residual_fit": _f(r1),
                }
                for t, o0, o1, r0, r1 in zip(
                    self.targets, self.ours_start, self.ours_fit, self.residual_start, self.residual_fit, strict=True
                )
            ],
            "cost_start": self.cost_start,
            "cost_fit": self.cost_fit,
            "success": self.success,
            "message": self.message,
            "n_evaluations": self.n_evaluations,
        }


def _f(x: float) -> float | None:
    return None if not math.isfinite(float(x)) else float(x)


def calibrate(
    base: Scenario,
    free: Sequence[FreeParameter],
    targets: Sequence[Target],
    *,
    starts: int = 1,
    max_nfev: int = 60,
    seed: int = 0,
    diff_step: float = 1e-3,
) -> CalibrationResult:
    """Fit the free values of ``base`` to the targets by bounded least squares.

    Parameters
    ----------
    base : Scenario
        The scenario whose other values stay fixed; its values of the free
        parameters (clipped into their ranges) are the start.
    free : sequence of FreeParameter
    targets : sequence of Target
    starts : int
        Number of starting points: the scenario's own values plus ``starts - 1``
        scrambled Sobol points of the box, all run as one batch; the best of
        them starts the fit.
    max_nfev : int
        Largest number of residual evaluations of the local fit.
    seed : int
        Seed of the Sobol points.
    diff_step : float
        Finite-difference step of the Jacobian as a fraction of each range.  The
        metrics of a sampled hybrid system are piecewise smooth (a mode switch or a
        lock-up moves by one sample at a time), so a step that spans several such
        jumps (e.g. 0.05) gives a secant that sees through the sawtooth where the
        default local slope points the wrong way.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    CalibrationError
        A target is undefined at the fitted point (for example no lock-up).
    """
    free = list(free)
    targets = list(targets)
    if starts < 1:
        raise ScenarioError(f"--starts: got {starts}; allowed: an integer >= 1")
    if not (0.0 < diff_step <= 0.5):
        raise ScenarioError(f"--diff-step: got {diff_step}; allowed: a number > 0 and <= 0.5")
    controllers = list(dict.fromkeys(t.controller for t in targets))
    lo = np.array([f.lo for f in free])
    hi = np.array([f.hi for f in free])
    width = hi - lo
    x_own = np.clip(np.array([float(base.get(f.key)) for f in free]), lo, hi)
    n_eval = 0

    def resid(X: np.ndarray) -> np.ndarray:
        nonlocal n_eval
        n_eval += X.shape[0]
        return _residuals(evaluate(base, free, X, controllers), targets)

    def penalised(R: np.ndarray) -> np.ndarray:
        return np.where(np.isfinite(R), R, UNDEFINED_RESIDUAL)

    Z0 = [np.clip((x_own - lo) / width, 0.0, 1.0)]
    if starts > 1:
        m = int(math.ceil(math.log2(starts - 1))) if starts > 2 else 0
        Z0 += list(qmc.Sobol(d=len(free), scramble=True, seed=seed).random_base2(m)[: starts - 1])
    Z0a = np.array(Z0)
    R0 = resid(lo + Z0a * width)
    costs = np.sum(penalised(R0) ** 2, axis=1)
    z_start = Z0a[int(np.argmin(costs))]
    r_own = R0[0]

    cache: dict[bytes, np.ndarray] = {}
    h = float(diff_step)

    def fun(z: np.ndarray) -> np.ndarray:
        key = z.tobytes()
        if key not in cache:
            cache[key] = penalised(resid((lo + z * width)[None, :])[0])
        return cache[key]

    def jac(z: np.ndarray) -> np.ndarray:
        f0 = fun(z)
        steps = np.where(z + h <= 1.0, h, -h)
        Zp = np.repeat(z[None, :], len(free), axis=0) + np.diag(steps)
        Rp = penalised(resid(lo + Zp * width))
        return ((Rp - f0[None, :]) / steps[:, None]).T

    sol = least_squares(
        fun,
        z_start,
        jac=jac,
        bounds=(np.zeros(len(free)), np.ones(len(free))),
        method="trf",
        max_nfev=max_nfev,
        xtol=1e-6,
        ftol=1e-8,
        gtol=1e-8,
    )
    z_fit = np.clip(sol.x, 0.0, 1.0)
    x_fit = lo + z_fit * width
    met = evaluate(base, free, x_fit[None, :], controllers)
    ours_fit = np.array([met[t.controller][t.metric][0] for t in targets])
    r_fit = _residuals(met, targets)[0]
    undefined = [f"{t.controller}.{t.metric}" for t, r in zip(targets, r_fit, strict=True) if not np.isfinite(r)]
    if undefined:
        raise CalibrationError(
            f"the fit ends where {', '.join(undefined)} is undefined (no lock-up?); narrow the --free ranges"
        )
    met0 = evaluate(base, free, x_own[None, :], controllers)
    ours_start = np.array([met0[t.controller][t.metric][0] for t in targets])
    return CalibrationResult(
        free=free,
        targets=targets,
        x_start=x_own,
        x_fit=x_fit,
        ours_start=ours_start,
        ours_fit=ours_fit,
        residual_start=r_own,
        residual_fit=r_fit,
        success=bool(sol.success),
        message=str(sol.message),
        n_evaluations=n_eval,
    )


def fitted_scenario(
    base: Scenario, result: CalibrationResult, command: str, targets_name: str, name: str | None = None
) -> Scenario:
    """``base`` with the fitted values and their provenance.

    Each fitted value gets the provenance entry
    ``"fitted: to <targets> by `<command>` (range lo:hi, start s)"``.

    Parameters
    ----------
    base : Scenario
        The scenario the fit started from.
    result : CalibrationResult
    command : str
        The command line that reproduces the fit.
    targets_name : str
        What the values were fitted to (``table1`` or the targets file).
    name : str, optional
        Name of the new scenario (default: the base's).

    Returns
    -------
    Scenario
    """
    fitted = {f.key: float(x) for f, x in zip(result.free, result.x_fit, strict=True)}
    sc = base.replace(fitted)
    prov = dict(sc.provenance)
    for f, s in zip(result.free, result.x_start, strict=True):
        prov[f.key] = (
            f"fitted: to {targets_name} by `{command}` (range {f.lo:g}:{f.hi:g}, start {s:g}, "
            f"cost {result.cost_start:.4g} -> {result.cost_fit:.4g})"
        )
    return replace(sc, name=name or sc.name, provenance=prov)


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
    from .control.registry import STRATEGY_SPECS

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
    from .control.registry import STRATEGY_SPECS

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


@dataclass
class TuningResult:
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
    def values(self) -> dict[str, float]:
        """Tuned values by dotted name."""
        return {f.key: float(x) for f, x in zip(self.free, self.x_tuned, strict=True)}

    @property
    def at_bound(self) -> list[str | None]:
        """For each free value, the bound of its range it stopped on (within :data:`AT_BOUND_TOL` of the box
        coordinate ``z``, so on its search scale), or None."""
        z = _to_z(self.free, self.scales, self.x_tuned)
        return ["lower" if zi <= AT_BOUND_TOL else "upper" if zi >= 1.0 - AT_BOUND_TOL else None for zi in z]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "controller": self.controller,
            "free": [{"key": f.key, "lo": f.lo, "hi": f.hi, "scale": s, "start": float(x0), "tuned": float(x),
                      "at_bound": b}
                     for f, s, x0, x, b in zip(self.free, self.scales, self.x_start, self.x_tuned, self.at_bound,
                                               strict=True)],
            "cost_start": self.cost_start.value,
            "cost": self.cost.value,
            "terms": {k: _f(v) for k, v in self.cost.terms.items()},
            "feasible": self.cost.feasible,
            "metrics": {k: _f(v) for k, v in self.metrics.items()},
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
    x_own = np.array([min(max(float(base.get(f.key)), f.lo), f.hi) for f in free])
    z_own = _to_z(free, scales, x_own)
    m = int(math.ceil(math.log2(settings.starts)))
    Zs = qmc.Sobol(d=p, scramble=True, seed=settings.seed).random_base2(m)[: settings.starts]
    Z0 = np.vstack([z_own[None, :], Zs])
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

    order = np.argsort([c.value for c in costs0], kind="stable")
    starts: list[np.ndarray] = []
    for j in order:
        if len(starts) >= settings.refine:
            break
        if all(not np.array_equal(Z0[j], z) for z in starts):
            starts.append(Z0[j])
    for z0 in starts:
        simplex = np.repeat(z0[None, :], p + 1, axis=0)
        for i in range(p):
            step = settings.simplex_step if z0[i] + settings.simplex_step <= 1.0 else -settings.simplex_step
            simplex[i + 1, i] += step
        minimize(fun, z0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * p,
                 options={"maxfev": settings.maxfev, "xatol": settings.xatol, "fatol": settings.fatol,
                          "initial_simplex": simplex})
    best = min(seen.values(), key=lambda cv: cv[0])[1]
    x_tuned = np.array([min(max(float(f"{x:.{TUNED_DIGITS}g}"), f.lo), f.hi) for f, x in zip(free, best,
                                                                                           strict=True)])
    costs, mets, stat = evaluate_cost(base, free, x_tuned[None, :], controller)
    n_runs += 1
    if not costs[0].feasible:
        raise CalibrationError(f"{controller}: the best point found misses the cost's conditions "
                               f"({'; '.join(costs[0].reasons)}); widen or move the --free ranges")
    return TuningResult(controller=controller, free=free, scales=scales, x_start=x_own, x_tuned=x_tuned,
                        cost_start=costs0[0], cost=costs[0], metrics=mets[0], status=stat[0], n_runs=n_runs,
                        settings=settings)
