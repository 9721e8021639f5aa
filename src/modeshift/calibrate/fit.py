"""Calibration by bounded least squares: fit chosen scenario values to target metrics.

:func:`calibrate` minimises ``sum_i r_i^2`` of the normalised residuals over the free values inside their bounds
with :func:`scipy.optimize.least_squares` (trust-region reflective).  The free values are mapped to ``[0, 1]`` and
the Jacobian is taken by forward differences, with all perturbed scenarios of one Jacobian run as ONE batch
through :func:`modeshift.simulate_batch`.  A point that does not lock up gets the residual
:data:`UNDEFINED_RESIDUAL` for each undefined target; a fit that ends at such a point is a failure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import qmc

from ..scenario import Scenario, ScenarioBatch, ScenarioError
from ..simulate import SimulationError, simulate_batch
from .free import FreeParameter, bound_reached
from .targets import Target

__all__ = ["UNDEFINED_RESIDUAL", "CalibrationError", "CalibrationResult", "evaluate", "calibrate", "fitted_scenario",
           "finite_or_none"]

UNDEFINED_RESIDUAL = 10.0
"""Normalised residual given to a target whose metric is undefined (no lock-up) during the search."""


class CalibrationError(SimulationError):
    """The fit could not produce a defined result (exit code 1 in the CLI)."""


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
                    "ours_start": finite_or_none(o0),
                    "ours_fit": finite_or_none(o1),
                    "residual_start": finite_or_none(r0),
                    "residual_fit": finite_or_none(r1),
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


def finite_or_none(x: float) -> float | None:
    """``x`` as a float, or None where it is not finite (for JSON).

    Parameters
    ----------
    x : float
    """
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

