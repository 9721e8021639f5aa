"""Running the view: each strategy once on the scenario, its curves and the metrics the table shows.

The metrics are those of ``modeshift run --format json`` (the same call,
:func:`modeshift.simulate.simulate`), and the table prints them with the
digits of ``modeshift run``'s table.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["StrategyRun", "run_strategy", "run_view", "metric_doc", "METRIC_ROWS", "metrics_table",
           "table1_rows", "format_metric", "mode_segments"]

METRIC_ROWS: tuple[tuple[str, str], ...] = (
    ("transition_duration_s", "s"),
    ("slip_start_s", "s"),
    ("lock_time_s", "s"),
    ("slip_duration_s", "s"),
    ("max_abs_jerk_m_s3", "m/s^3"),
    ("accel_min_m_s2", "m/s^2"),
    ("accel_max_m_s2", "m/s^2"),
    ("clutch_friction_work_J", "J"),
    ("vdv_m_s175", "m/s^1.75"),
    ("vdv_wd_m_s175", "m/s^1.75"),
    ("torque_hole_Nms", "N m s"),
)
"""The metrics the table shows, with units: Table 1's, the VDV (plain and W_d weighted), the torque hole."""


def format_metric(v: Any) -> str:
    """A metric with the digits ``modeshift run`` prints (3 decimals, ``-`` where undefined).

    Parameters
    ----------
    v : float or None
        The value.
    """
    from ..cli.common import fmt_value

    return fmt_value(v)


def metric_doc(res: Any) -> dict[str, Any]:
    """The document ``modeshift run --format json`` prints for a run: status, metrics, extended metrics.

    Parameters
    ----------
    res : Result
        From :func:`modeshift.simulate.simulate`.
    """
    ext = res.batch.extended
    return {"status": res.status, **res.metrics.to_dict(),
            **{k: (None if np.isnan(v[0]) else float(v[0])) for k, v in ext.items()}}


@dataclass
class StrategyRun:
    """One strategy's run of the view.

    Attributes
    ----------
    controller : str
        The strategy.
    columns : dict of str to ndarray
        The curves, one row per sample: ``t_s``, ``omega_m``, ``omega_e``, ``omega_ref`` (rad/s),
        ``T_m``, ``T_c``, ``T_e``, ``T_dem`` (N m), ``a`` (m/s^2), ``jerk`` (m/s^3), ``slip``
        (rad/s, ``omega_e - omega_m``), ``W_sl`` (J, the friction work so far), ``mode``.
    doc : dict
        The metrics as ``modeshift run --format json`` prints them.
    """

    controller: str
    columns: dict[str, np.ndarray]
    doc: dict[str, Any]

    @property
    def status(self) -> str:
        """The run's status (``ok``, ``no_lockup``, ...)."""
        return str(self.doc["status"])


def run_strategy(scenario: Any, controller: str) -> StrategyRun:
    """Run one strategy on the scenario, as ``modeshift run`` does, and keep its curves.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    controller : str
        Strategy name.

    Returns
    -------
    StrategyRun
        A run that fails numerically has its ``failed: ...`` status and the curves up to the failure.
    """
    from ..simulate import simulate

    res = simulate(scenario, controller, raise_on_failure=False)
    br = res.batch
    tr = br.trajectory_columns(0)  # the trajectory's arrays: no DataFrame (pandas' import is a second)
    w_fric = np.nancumsum(br.W_fric_J[: len(tr["t_s"]), 0])  # the friction work per sample, summed
    f = np.asarray
    cols = {
        "t_s": f(tr["t_s"], float),
        "omega_m": f(tr["omega_m_rad_s"], float),
        "omega_e": f(tr["omega_e_rad_s"], float),
        "omega_ref": f(tr["omega_ref_rad_s"], float),
        "T_m": f(tr["T_m_Nm"], float),
        "T_c": f(tr["T_c_Nm"], float),
        "T_e": f(tr["T_e_Nm"], float),
        "T_dem": f(tr["T_dem_Nm"], float),
        "a": f(tr["a_m_s2"], float),
        "jerk": f(tr["jerk_m_s3"], float),
        "slip": f(tr["omega_e_rad_s"] - tr["omega_m_rad_s"], float),
        "W_sl": f(w_fric, float),
        "mode": f(tr["mode"], float),
    }
    return StrategyRun(controller, cols, metric_doc(res))


def run_view(scenario: Any, controllers: Sequence[str]) -> list[StrategyRun]:
    """Run every strategy of the view.

    Parameters
    ----------
    scenario : Scenario
        The validated scenario.
    controllers : sequence of str
        The strategies (1 to 3).
    """
    return [run_strategy(scenario, c) for c in controllers]


def metrics_table(runs: Sequence[StrategyRun]) -> list[list[str]]:
    """The metrics table: a header row, then one row per metric (status first), one column per strategy.

    Parameters
    ----------
    runs : sequence of StrategyRun
        The view's runs.
    """
    rows = [["metric", "unit", *[r.controller for r in runs]], ["status", "", *[r.status for r in runs]]]
    for key, unit in METRIC_ROWS:
        rows.append([key, unit, *[format_metric(r.doc.get(key)) for r in runs]])
    return rows


def table1_rows() -> list[list[str]]:
    """The paper's Table 1 (Sun et al. 2015) in the metric keys: header, then one row per metric.

    Returns
    -------
    list of list of str
        Columns: metric, then the paper's value for each strategy it reports.
    """
    from ..paper import TABLE1

    names = list(TABLE1)
    keys = list(TABLE1[names[0]])
    return [["metric", *[f"paper: {n}" for n in names]],
            *[[k, *[f"{TABLE1[n][k]:g}" for n in names]] for k in keys]]


def mode_segments(t_s: np.ndarray, mode: np.ndarray, Ts: float) -> dict[str, list[float]]:
    """Runs of equal mode as segments ``[left, right)``: the mode bands.

    Parameters
    ----------
    t_s : ndarray
        Sample times, s.
    mode : ndarray
        Mode of each sample (1 to 4).
    Ts : float
        Sample time, s.

    Returns
    -------
    dict
        ``left``, ``right`` (s) and ``mode`` of each segment.

    Examples
    --------
    >>> mode_segments(np.array([0.0, 0.1, 0.2]), np.array([1, 1, 2]), 0.1)
    {'left': [0.0, 0.2], 'right': [0.2, 0.30000000000000004], 'mode': [1.0, 2.0]}
    """
    out: dict[str, list[float]] = {"left": [], "right": [], "mode": []}
    if len(mode) == 0:
        return out
    m = np.asarray(mode, dtype=float)
    edges = np.flatnonzero(np.diff(m) != 0) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(m)]])
    for a, b in zip(starts, stops, strict=True):
        out["left"].append(float(t_s[a]))
        out["right"].append(float(t_s[b - 1] + Ts))
        out["mode"].append(float(m[a]))
    return out
