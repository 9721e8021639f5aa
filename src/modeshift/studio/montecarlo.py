"""Robustness on demand: a small Monte Carlo about the current point, through the batch engine.

The draws are those of the sweep file the studio hands out
(:func:`~modeshift.studio.takeaway.sweep_document` without its grid), read by the
sweep's own parser, and run as :class:`~modeshift.scenario.ScenarioBatch` chunks
through :func:`modeshift.simulate.simulate_metrics`.  Running chunk by chunk
lets the page stay responsive and show progress.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["MonteCarloPlan", "plan_monte_carlo", "run_chunk", "iter_monte_carlo", "MonteCarloSummary", "summarize",
           "MC_DRAWS", "MC_CHUNK"]

MC_DRAWS = 200
"""Draws of the robustness button."""
MC_CHUNK = 25
"""Draws per batch run (the page updates its progress between chunks)."""


@dataclass(frozen=True)
class MonteCarloPlan:
    """The draws of one Monte Carlo: the base (current) scenario, the strategy and the varied columns."""

    controller: str
    base: Any
    columns: dict[str, np.ndarray]
    document: dict[str, Any]
    """The sweep document the draws come from."""

    @property
    def size(self) -> int:
        """Number of draws."""
        return len(next(iter(self.columns.values())))


def plan_monte_carlo(setup_scenario: str, scenario: Any, overrides: Mapping[str, Any], controller: str,
                     n: int = MC_DRAWS, seed: int = 1) -> MonteCarloPlan:
    """The draws about the current point, as the handed-out sweep file (without its grid) makes them.

    Parameters
    ----------
    setup_scenario : str
        The ``--scenario`` the studio was started with.
    scenario : Scenario
        The validated current scenario.
    overrides : mapping
        The names set on the page.
    controller : str
        The strategy.
    n, seed : int
        Number of draws and their seed.
    """
    from ..sweep.spec import parse_spec
    from .takeaway import sweep_document

    doc = sweep_document(setup_scenario, scenario, overrides, controller, n=n, seed=seed, grid=False)
    spec = parse_spec(doc)
    return MonteCarloPlan(controller, spec.base, spec.columns(0, spec.size), doc)


def run_chunk(plan: MonteCarloPlan, start: int, stop: int) -> dict[str, Any]:
    """Run draws ``start..stop-1``.

    Parameters
    ----------
    plan : MonteCarloPlan
        The draws.
    start, stop : int
        Draw range.

    Returns
    -------
    dict
        ``jerk`` (max |jerk|, m/s^3), ``W_sl`` (friction work, J) and ``status`` per draw;
        a drawn value outside its allowed range has status ``invalid: <message>`` and NaN metrics.
    """
    from ..scenario import ScenarioBatch
    from ..simulate import simulate_metrics

    cols = {k: v[start:stop] for k, v in plan.columns.items()}
    batch, errors = ScenarioBatch.broadcast(plan.base, cols)
    res = simulate_metrics(batch, plan.controller)
    jerk = res.metrics["max_abs_jerk_m_s3"].astype(float).copy()
    wsl = res.metrics["clutch_friction_work_J"].astype(float).copy()
    status = list(res.status)
    for j, e in enumerate(errors):
        if e is not None:
            status[j], jerk[j], wsl[j] = f"invalid: {e}", np.nan, np.nan
    return {"jerk": jerk, "W_sl": wsl, "status": status}


def iter_monte_carlo(plan: MonteCarloPlan, chunk: int = MC_CHUNK) -> Iterator[tuple[int, dict[str, Any]]]:
    """Run the plan chunk by chunk, yielding ``(draws done, chunk result)``.

    Parameters
    ----------
    plan : MonteCarloPlan
        The draws.
    chunk : int
        Draws per batch run.
    """
    for start in range(0, plan.size, chunk):
        stop = min(start + chunk, plan.size)
        yield stop, run_chunk(plan, start, stop)


@dataclass
class MonteCarloSummary:
    """What the robustness panel shows: the draws' metrics and the share under each limit."""

    controller: str
    jerk: np.ndarray
    W_sl: np.ndarray
    status: list[str]
    shares: dict[str, float] = field(default_factory=dict)
    """``'<where> <limit> m/s^3'`` -> share of all draws that completed (``ok``) with max |jerk| at most the limit."""

    @property
    def n(self) -> int:
        """Number of draws."""
        return len(self.status)

    @property
    def counts(self) -> dict[str, int]:
        """Draws per status (``invalid`` for a drawn value outside its range)."""
        out: dict[str, int] = {}
        for s in self.status:
            k = s.split(":", 1)[0]
            out[k] = out.get(k, 0) + 1
        return out

    def lines(self) -> list[str]:
        """The summary in words, one line each."""
        out = [f"{self.controller}: {self.n} draws; " + ", ".join(f"{k} {v}" for k, v in self.counts.items())]
        out += [f"max |jerk| <= {k}: {100 * v:.1f} % of the draws" for k, v in self.shares.items()]
        ok = np.isfinite(self.W_sl)
        if ok.any():
            q = np.percentile(self.W_sl[ok], [50, 95])
            out.append(f"W_sl: median {q[0]:.3f} J, 95th percentile {q[1]:.3f} J")
        return out


def summarize(controller: str, parts: list[dict[str, Any]]) -> MonteCarloSummary:
    """Join chunk results and count the share under each comfort limit.

    Parameters
    ----------
    controller : str
        The strategy.
    parts : list of dict
        From :func:`run_chunk`, in order.
    """
    from ..metrics.comfort import JERK_LIMITS_M_S3

    jerk = np.concatenate([p["jerk"] for p in parts]) if parts else np.zeros(0)
    wsl = np.concatenate([p["W_sl"] for p in parts]) if parts else np.zeros(0)
    status = [s for p in parts for s in p["status"]]
    ok = np.array([s == "ok" for s in status], dtype=bool)
    n = max(len(status), 1)
    shares = {}
    for where, lim in JERK_LIMITS_M_S3.items():
        with np.errstate(invalid="ignore"):
            under = ok & (jerk <= lim)
        shares[f"{lim:g} m/s^3 ({where})"] = float(under.sum()) / n
    return MonteCarloSummary(controller, jerk, wsl, status, shares)
