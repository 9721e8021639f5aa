"""Results of a closed-loop run: trajectories (optional), metrics and the outcome of each scenario."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..metrics import Metrics
from ..scenario import Scenario
from .store import CompactStore, DenseStore

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["BatchResult", "MetricsResult", "Result", "TRAJECTORY_COLUMNS", "STATUSES", "STATUS_MEANING",
           "INCOMPLETE_STATUSES", "status_meaning", "trajectory_frame"]

TRAJECTORY_COLUMNS = [
    "t_s", "mode", "omega_m_rad_s", "omega_e_rad_s", "omega_ref_rad_s", "T_dem_Nm", "T_m_Nm",
    "T_c_Nm", "T_e_Nm", "v_m_s", "a_m_s2", "jerk_m_s3", "T_c_cmd_Nm", "clutch_phase", "t_lock_in_sample_s",
]
"""Columns of :meth:`BatchResult.trajectory` (one row per sample)."""

STATUS_MEANING = {
    "ok": "the clutch locked up and stayed locked",
    "no_lockup": "the clutch did not lock up within the horizon (sim.duration_s)",
    "rolled_back": "the vehicle rolled backwards",
    "stalled": "a running engine fell below actuators.stall_rpm",
    "event_budget": "a sample needed more clutch events than its budget (the clutch chattered); the run stopped",
    "failed": "the command or the state became non-finite, or left the vehicle's physical limits (absurd command, "
              "state overflow: modeshift.scenario.limits); the run stopped",
}
"""What each run status says (``failed`` is followed by ``: <reason> at t = ... s``)."""

STATUSES = tuple(STATUS_MEANING)
"""The run statuses, from the best outcome to the worst."""

INCOMPLETE_STATUSES = ("no_lockup", "rolled_back", "stalled")
"""Statuses of a run that ran to its end without completing the transition."""


def status_meaning(status: str) -> str:
    """One line on what ``status`` says.

    Parameters
    ----------
    status : str
        A run status.
    """
    return STATUS_MEANING.get(status.split(":", 1)[0], status)


def _acceleration_and_jerk(v: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """The mean acceleration over each sample, ``(v_{k+1} - v_k) / T_s``, and the jerk ``(a_k - a_{k-1}) / T_s``
    (NaN at ``k = 0``), from the speeds ``v`` at the sample instants (along the first axis)."""
    a = np.diff(v, axis=0) / Ts
    jerk = np.full_like(a, np.nan)
    jerk[1:] = np.diff(a, axis=0) / Ts
    return a, jerk


@functools.cache
def _columns_index() -> pd.Index:
    import pandas as pd

    return pd.Index(TRAJECTORY_COLUMNS)


def trajectory_frame(columns: dict[str, np.ndarray]) -> pd.DataFrame:
    """The trajectory DataFrame of ``columns`` (1-D arrays of one length, in the order of
    :data:`TRAJECTORY_COLUMNS`): the frame ``pandas.DataFrame(columns)`` builds (its own copy of the columns,
    a ``RangeIndex``), through pandas' constructor from arrays where pandas has it (a quarter of the time:
    no per-column conversion of arrays that are numpy columns already).

    Parameters
    ----------
    columns : dict of str to ndarray
        Column name to values.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd  # imported on first use: metrics-only work does not need it

    if list(columns) != TRAJECTORY_COLUMNS:
        raise ValueError(f"trajectory columns: got {list(columns)}; allowed: {TRAJECTORY_COLUMNS}")
    n = len(next(iter(columns.values())))
    if all(type(a) is np.ndarray and a.ndim == 1 and a.shape[0] == n for a in columns.values()):
        make = getattr(pd.DataFrame, "_from_arrays", None)
        if make is not None:
            try:
                return make(list(columns.values()), columns=_columns_index(), index=pd.RangeIndex(n),
                            verify_integrity=False)
            except TypeError:  # another pandas' signature: the public constructor below
                pass
    return pd.DataFrame(columns)


class BatchResult:
    """Arrays of a batched run.  Time along axis 0, scenario along axis 1.

    Sample ``k`` starts at ``t_s[k] = k T_s``; torques are the means applied over sample
    ``k`` (they differ from the held command only in a sample where an armed lock-up
    switched them, or through the actuators); speeds are sampled at ``t_s[k]``
    (``omega_*`` and ``v_m_s`` have one more row: the state at the end of the last
    sample).  The energies (``E_*``) are recorded only by a run with ``energies=True``.
    After a failure the remaining samples of that scenario are NaN.  A large batch keeps its rows
    compactly (:mod:`modeshift.simulate.store`): each array is decoded when read (a new array each time),
    bit for bit the loop's values, or their float32 roundings with ``trajectory_precision="float32"``.

    Attributes
    ----------
    controller : str
        Strategy name.
    t_s : ndarray, shape (N,)
    metrics : dict of str to ndarray, shape (B,)
        :data:`~modeshift.metrics.METRIC_KEYS` (NaN where undefined or failed).
    extended : dict of str to ndarray, shape (B,)
        :data:`~modeshift.metrics.EXTENDED_KEYS`.
    status : list of str
        Per scenario, one of :data:`STATUSES`.

    Parameters
    ----------
    controller : str
        Strategy name.
    t_s : ndarray, shape (N,)
        Sample start times, s.
    rec : ndarray, shape (B, n_rows, N), or DenseStore or CompactStore
        Recorded rows per sample (the loop's ``R_*`` rows of :mod:`modeshift.simulate.loop`), or the store that
        keeps them and ``rec1`` (:mod:`modeshift.simulate.store`).
    rec1 : ndarray, shape (B, 3, N + 1), or None
        Speeds and vehicle speed at the sample instants (None with a store).
    metrics, extended : dict of str to ndarray
        Metrics per scenario.
    status : list of str
        Outcome per scenario.
    fail_time_s : ndarray, shape (B,)
        Instant of a failure (NaN: none), s.
    extra : dict, optional
        Anything else about the run.
    """

    _ROWS = ("mode", "phase", "omega_ref_rad_s", "T_dem_Nm", "T_m_Nm", "T_c_cmd_Nm", "T_c_Nm", "T_e_Nm",
             "t_lock_in_sample_s", "W_fric_J", "T_m_cmd_Nm", "T_e_cmd_Nm", "engine_on_cmd", "T_m_lockup_Nm",
             "T_c_lockup_Nm", "T_e_lockup_Nm", "E_motor_J", "E_engine_J", "E_viscous_J", "E_road_J", "E_isg_J")

    def __init__(self, controller: str, t_s: np.ndarray, rec: np.ndarray | DenseStore | CompactStore,
                 rec1: np.ndarray | None,
                 metrics: dict[str, np.ndarray], extended: dict[str, np.ndarray], status: list[str],
                 fail_time_s: np.ndarray, extra: dict[str, Any] | None = None):
        self.controller = controller
        self.t_s = t_s
        self._store = rec if rec1 is None else DenseStore(rec, rec1)
        self.metrics = metrics
        self.extended = extended
        self.status = status
        self.fail_time_s = fail_time_s
        """Instant of a failure per scenario (NaN: none), s."""
        self.extra = extra or {}

    def _row(self, r: int) -> np.ndarray:
        if r >= self._store.n_rec:
            raise AttributeError(f"{self._ROWS[r]}: not recorded; run with energies=True")
        return self._store.row(r).T

    @property
    def _rec(self) -> np.ndarray:
        """The loop's per-sample rows, (B, n_rows, N)."""
        return self._store.table()[0]

    @property
    def _rec1(self) -> np.ndarray:
        """The loop's per-instant rows, (B, 3, N + 1)."""
        return self._store.table()[1]

    @property
    def trajectory_precision(self) -> str:
        """How the recorded values were kept (``"float64"``: exactly; ``"float32"``: rounded to float32)."""
        return self._store.precision

    @property
    def size(self) -> int:
        """Number of scenarios."""
        return self._store.B

    @property
    def mode(self) -> np.ndarray:
        """Strategy mode held over each sample (:class:`~modeshift.signals.Mode`), (N, B)."""
        return self._row(0).astype(np.int64)

    @property
    def phase(self) -> np.ndarray:
        """Clutch phase at the end of each sample (:class:`~modeshift.signals.ClutchPhase`), (N, B)."""
        return self._row(1).astype(np.int64)

    @property
    def omega_ref_rad_s(self) -> np.ndarray:
        """Set-point of the reference model (27), NaN where the strategy has none, rad/s."""
        return self._row(2)

    @property
    def T_dem_Nm(self) -> np.ndarray:
        """Driver demand, N m."""
        return self._row(3)

    @property
    def T_m_Nm(self) -> np.ndarray:
        """Mean motor torque applied over each sample, N m."""
        return self._row(4)

    @property
    def T_c_cmd_Nm(self) -> np.ndarray:
        """Clutch torque the strategy commanded (its magnitude is the capacity request), N m."""
        return self._row(5)

    @property
    def T_c_Nm(self) -> np.ndarray:
        """Mean clutch torque transmitted to the motor side, N m."""
        return self._row(6)

    @property
    def T_e_Nm(self) -> np.ndarray:
        """Mean engine torque applied, N m."""
        return self._row(7)

    @property
    def t_lock_in_sample_s(self) -> np.ndarray:
        """Lock-up instant inside each sample from its start (NaN: none), s."""
        return self._row(8)

    @property
    def W_fric_J(self) -> np.ndarray:
        """Clutch friction work per sample (31), J."""
        return self._row(9)

    @property
    def T_m_cmd_Nm(self) -> np.ndarray:
        """Motor torque the strategy commanded, held by the plant over each sample, N m."""
        return self._row(10)

    @property
    def T_e_cmd_Nm(self) -> np.ndarray:
        """Engine torque the strategy commanded, N m."""
        return self._row(11)

    @property
    def engine_on_cmd(self) -> np.ndarray:
        """Engine-on command (1 on, 0 off)."""
        return self._row(12)

    @property
    def lockup_cmd_Nm(self) -> np.ndarray:
        """Armed lock-up commands (motor, clutch, engine) that take over at synchronisation inside a sample,
        (3, N, B), N m; NaN where the strategy armed none (every command then held over the whole sample)."""
        return np.stack([self._row(13), self._row(14), self._row(15)])

    @property
    def E_motor_J(self) -> np.ndarray:
        """Motor work per sample, J (``energies=True``)."""
        return self._row(16)

    @property
    def E_engine_J(self) -> np.ndarray:
        """Engine work per sample, J (``energies=True``)."""
        return self._row(17)

    @property
    def E_viscous_J(self) -> np.ndarray:
        """Viscous losses per sample, J (``energies=True``)."""
        return self._row(18)

    @property
    def E_road_J(self) -> np.ndarray:
        """Work against the road load per sample, J (``energies=True``)."""
        return self._row(19)

    @property
    def E_isg_J(self) -> np.ndarray:
        """Energy of instantaneous engine starts per sample, J (``energies=True``)."""
        return self._row(20)

    @property
    def omega_m_rad_s(self) -> np.ndarray:
        """True motor speed at the sample instants, (N + 1, B), rad/s."""
        return self._store.row1(0).T

    @property
    def omega_e_rad_s(self) -> np.ndarray:
        """True engine speed at the sample instants, (N + 1, B), rad/s."""
        return self._store.row1(1).T

    @property
    def v_m_s(self) -> np.ndarray:
        """Vehicle speed at the sample instants, (N + 1, B), m/s."""
        return self._store.row1(2).T

    @property
    def a_m_s2(self) -> np.ndarray:
        """Mean acceleration over each sample, ``(v_{k+1} - v_k) / T_s``, (N, B), m/s^2."""
        return _acceleration_and_jerk(self.v_m_s, self._Ts)[0]

    @property
    def jerk_m_s3(self) -> np.ndarray:
        """Jerk ``(a_k - a_{k-1}) / T_s`` (NaN at ``k = 0``), (N, B), m/s^3."""
        return _acceleration_and_jerk(self.v_m_s, self._Ts)[1]

    @property
    def _Ts(self) -> float:
        return float(self.t_s[1] - self.t_s[0]) if self.t_s.shape[0] > 1 else float(self.extra.get("Ts", 1.0))

    def trajectory(self, j: int = 0) -> pd.DataFrame:
        """Trajectory of scenario ``j`` with the columns of :data:`TRAJECTORY_COLUMNS`.

        Parameters
        ----------
        j : int
            Index of the scenario in the batch.

        Returns
        -------
        pandas.DataFrame
        """
        return trajectory_frame(self._columns(j))

    def trajectory_columns(self, j: int = 0) -> dict[str, np.ndarray]:
        """The columns of :meth:`trajectory` as numpy arrays (no DataFrame, so no pandas import).

        Parameters
        ----------
        j : int
            Index of the scenario in the batch.

        Returns
        -------
        dict of str to ndarray
            The :data:`TRAJECTORY_COLUMNS`, in their order, one row per sample: the values
            :meth:`trajectory` holds (it is made of these arrays).
        """
        return self._columns(j)

    def _columns(self, j: int) -> dict[str, np.ndarray]:
        """The trajectory of scenario ``j`` as arrays, in the order of :data:`TRAJECTORY_COLUMNS`."""
        n = self.t_s.shape[0]
        rec, rec1 = self._store.scenario(j)
        v = rec1[2]
        a, jerk = _acceleration_and_jerk(v, self._Ts)
        return {
            "t_s": self.t_s,
            "mode": rec[0].astype(np.int64),
            "omega_m_rad_s": rec1[0, :n],
            "omega_e_rad_s": rec1[1, :n],
            "omega_ref_rad_s": rec[2],
            "T_dem_Nm": rec[3],
            "T_m_Nm": rec[4],
            "T_c_Nm": rec[6],
            "T_e_Nm": rec[7],
            "v_m_s": v[:n],
            "a_m_s2": a,
            "jerk_m_s3": jerk,
            "T_c_cmd_Nm": rec[5],
            "clutch_phase": rec[1].astype(np.int64),
            "t_lock_in_sample_s": rec[8],
        }

    def trajectory_csv(self, j: int = 0, float_format: str = "%.10g") -> str:
        """The text ``self.trajectory(j).to_csv(index=False, float_format=float_format)`` writes, without pandas.

        Floats as ``float_format % x`` (NaN as an empty field), the integer columns (``mode``,
        ``clutch_phase``) as integers, a header of :data:`TRAJECTORY_COLUMNS`, one line per sample.

        Parameters
        ----------
        j : int
            Index of the scenario in the batch.
        float_format : str
            The ``%`` format of a float.

        Returns
        -------
        str
        """
        cols = self._columns(j)
        fields = []
        for a in cols.values():
            if a.dtype.kind == "f":
                fields.append(["" if x != x else float_format % x for x in a.tolist()])
            else:
                fields.append([str(x) for x in a.tolist()])
        nl = os.linesep
        return nl.join([",".join(TRAJECTORY_COLUMNS), *(",".join(row) for row in zip(*fields, strict=True))]) + nl

    def metrics_of(self, j: int = 0) -> Metrics:
        """Metrics of scenario ``j``.

        Parameters
        ----------
        j : int
            Index of the scenario in the batch.

        Returns
        -------
        Metrics
        """
        return Metrics(**{k: float(v[j]) for k, v in self.metrics.items()})


@dataclass
class MetricsResult:
    """Metrics and status of a batched run without its trajectories."""

    controller: str
    metrics: dict[str, np.ndarray]
    """:data:`~modeshift.metrics.METRIC_KEYS` to arrays of shape ``(B,)``."""
    status: list[str]
    """Per scenario, one of :data:`STATUSES` (see :data:`STATUS_MEANING`)."""
    extended: dict[str, np.ndarray] = field(default_factory=dict)
    """:data:`~modeshift.metrics.EXTENDED_KEYS` to arrays of shape ``(B,)``."""

    @property
    def size(self) -> int:
        """Number of scenarios."""
        return len(self.status)


class Result:
    """One run: the scenario, the controller name, its trajectory, metrics and status.

    The trajectory's DataFrame is built when first read (a run whose caller reads only the metrics and the
    status, or writes the trajectory with :meth:`BatchResult.trajectory_csv`, never builds it) and kept.

    Parameters
    ----------
    scenario : Scenario
    controller : str
    trajectory : pandas.DataFrame or None
        The trajectory, or None: ``batch.trajectory(0)`` when first read.
    metrics : Metrics
    status : str
    batch : BatchResult
        The run as a batch of one.
    """

    def __init__(self, scenario: Scenario, controller: str, trajectory: pd.DataFrame | None, metrics: Metrics,
                 status: str, batch: BatchResult):
        self.scenario = scenario
        self.controller = controller
        self._trajectory = trajectory
        self.metrics = metrics
        self.status = status
        self.batch = batch

    @property
    def trajectory(self) -> pd.DataFrame:
        """The trajectory (:data:`TRAJECTORY_COLUMNS`, one row per sample)."""
        if self._trajectory is None:
            self._trajectory = self.batch.trajectory(0)
        return self._trajectory

    @trajectory.setter
    def trajectory(self, value: pd.DataFrame) -> None:
        self._trajectory = value

    def __repr__(self) -> str:
        return (f"Result(scenario={self.scenario.name!r}, controller={self.controller!r}, status={self.status!r}, "
                f"metrics={self.metrics!r})")
