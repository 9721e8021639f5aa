"""The cabin jerk of a recorded run recomputed at any accelerometer rate, from the plant's exact solution.

:func:`cabin_jerk_recomputed` replays the plant of one scenario from its reset with the commands the run
recorded (each sample's held command, and the armed lock-up commands if any): the start state of every
sample is reproduced exactly (the replay checks it against the recorded speeds, bit for bit), and the exact
solution inside each sample is evaluated again at the instants of the chosen rate.  The samples go through
the same compiled accumulator as in the closed loop (``ms_metrics_add`` for the windows,
``ms_metrics_cabin`` for the filter and the maximum; :mod:`modeshift.metrics.cabin` defines the metric), so
at the run's own rate the result is the streamed ``cabin_jerk_max_m_s3`` bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, SimulationError
from ..metrics import stream as MS
from ..metrics.cabin import cabin_filter_modal, comfort_filters
from ..metrics.extended import COMFORT_POST_LOCK_S
from ..native import ffi, lib
from ..plant import layout as PL
from ..scenario import ScenarioBatch
from . import loop
from .results import BatchResult

__all__ = ["cabin_jerk_recomputed"]


def _ptr(arr: np.ndarray, ctype: str):
    return ffi.cast(ctype, arr.ctypes.data)


def cabin_jerk_recomputed(batch: ScenarioBatch, result: BatchResult, rate_hz: float, j: int = 0) -> float:
    """``cabin_jerk_max_m_s3`` of scenario ``j`` of a recorded run, with the accelerometer at ``rate_hz``.

    Parameters
    ----------
    batch : ScenarioBatch
        The scenarios the run simulated.
    result : BatchResult
        The run (:func:`modeshift.simulate_batch`, or ``simulate(...).batch``).
    rate_hz : float
        Accelerometer rate, 1,000 to 10,000 Hz.
    j : int
        Scenario index.

    Returns
    -------
    float
        m/s^3 (NaN if the run failed).

    Raises
    ------
    SimulationError
        If the replayed plant departs from the recorded speeds (the record is not of this batch).
    """
    filt = cabin_filter_modal(rate_hz)
    if not (0 <= int(j) < batch.size) or batch.size != result.size:
        raise InputError(f"j: got {j!r}; allowed: 0 to {batch.size - 1} (a batch of the run's {result.size} scenarios)",
                         field="j")
    if result._store.n_rec < loop.N_REC:
        raise InputError("result: the run recorded no held commands; allowed: a run of this version", field="result")
    j = int(j)
    Ts = float(batch["sim.sample_time_s"])
    P = PL.plant_parameters(batch)[j:j + 1].copy()
    P["acc_period_s"] = 1.0 / float(rate_hz)
    S = np.zeros(1, PL.STATE_DTYPE)
    OUT = np.zeros(1, PL.OUT_DTYPE)
    M = np.zeros(1, MS.STATE_DTYPE)
    R = np.zeros(1, MS.RESULT_DTYPE)
    sos = comfort_filters(Ts, float(rate_hz))
    assert np.array_equal(sos[3:].ravel(), filt)
    p, s, out, ms = (_ptr(P, "ms_plant_params *"), _ptr(S, "ms_plant_state *"), _ptr(OUT, "ms_plant_out *"),
                     _ptr(M, "ms_metrics_state *"))
    sos_p = _ptr(sos, "double *")
    cab_p = ffi.cast("double *", sos.ctypes.data + 18 * 8)
    lib.ms_plant_reset(p, s)
    lib.ms_metrics_reset(ms)
    rec, rec1 = result._store.scenario(j)
    post, post_x = 5 * Ts, COMFORT_POST_LOCK_S
    for k in range(rec.shape[1]):
        mode = rec[loop.R_MODE, k]
        if not math.isfinite(mode):
            return math.nan  # the run stopped here: a failed run has no metrics
        t = k * Ts
        v0 = lib.ms_vehicle_speed(p, s)
        lib.ms_plant_step(p, s, rec[loop.R_CTM, k], rec[loop.R_TCCMD, k], rec[loop.R_CTE, k],
                          1 if rec[loop.R_CENG, k] != 0.0 else 0, rec[loop.R_LKM, k], rec[loop.R_LKC, k],
                          rec[loop.R_LKE, k], Ts, 0, out)
        if S["omega_m_rad_s"][0] != rec1[loop.R1_WM, k + 1] or S["omega_e_rad_s"][0] != rec1[loop.R1_WE, k + 1]:
            raise SimulationError(f"result: the replayed plant departs from the recorded speeds at sample {k}; "
                                  "allowed: the run of this batch")
        v1 = lib.ms_vehicle_speed(p, s)
        a = (v1 - v0) / Ts
        lib.ms_metrics_add(ms, t, Ts, int(mode), int(S["phase"][0]), OUT["t_lock_s"][0], a, OUT["W_fric_J"][0],
                           rec[loop.R_TDEM, k], OUT["T_m_Nm"][0] + OUT["T_c_Nm"][0], post, post_x, sos_p)
        lib.ms_metrics_cabin(ms, out, cab_p)
    lib.ms_metrics_result_of(ms, 0.0, Ts, _ptr(R, "ms_metrics_result *"))
    return float(R["cabin_jerk_max_m_s3"][0])
