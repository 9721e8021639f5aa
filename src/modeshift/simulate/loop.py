"""The compiled closed loop: plant, strategy and metrics stepped together for each scenario.

One loop source steps any batch.  For a built-in (compiled) strategy each scenario runs
its whole horizon in compiled code -- sensors, strategy (:func:`~modeshift.control.pipeline.strategy_step`),
plant (:func:`~modeshift.plant.step.plant_step`), metrics (:mod:`modeshift.metrics.stream`)
-- and the scenarios of a batch are spread over the cores (``numba.prange``).  A
strategy written in Python (an object with ``reset``/``step``) is stepped by the same
per-sample functions, sample by sample for the whole batch, with one call into Python
per sample (numba's object mode).

Per sample ``k`` of scenario ``j`` (``t = k T_s``):

1. :func:`sense`: the driver's demand ``T_dem = min(T_dem0 + rate t, T_dem_max)`` and
   what the speed sensors read;
2. the strategy's command (compiled, or from Python);
3. :func:`advance`: the command checks (non-finite: ``failed: non-finite command``;
   beyond the physical limits of :mod:`modeshift.scenario.limits`: ``failed: absurd
   command``), the plant over the sample (exact ZOH), the failure checks (event budget;
   non-finite state or energies: ``failed: non-finite state``; a shaft or the vehicle
   beyond the limits: ``failed: state overflow``), the acceleration ``(v_{k+1} - v_k)/T_s`` and the metrics
   accumulator, and the trajectory row if one is recorded.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..control import layout as C
from ..control.limiter import magnitude_bounds, rated_bounds
from ..control.pipeline import strategy_reset, strategy_step
from ..control.pycall import dispatch
from ..metrics.extended import COMMAND_TOL_NM
from ..metrics.stream import (
    N_MRESULT,
    N_MSTATE,
    metrics_add,
    metrics_command,
    metrics_envelope,
    metrics_reset,
    metrics_result,
)
from ..plant import layout as L
from ..plant.kernels import sensor_reading, vehicle_speed
from ..plant.step import plant_reset, plant_step
from ..signals import Mode

__all__ = ["run_compiled", "run_python", "STATUS_NAMES", "N_REC", "N_REC1"]

# outcome codes per scenario (every code from ST_BAD_COMMAND on is a failure, reported with its time)
(ST_OK, ST_NO_LOCKUP, ST_ROLLED_BACK, ST_STALLED, ST_EVENT_BUDGET, ST_BAD_COMMAND, ST_BAD_STATE, ST_ABSURD_COMMAND,
 ST_OVERFLOW) = range(9)
STATUS_NAMES = ("ok", "no_lockup", "rolled_back", "stalled", "event_budget", "failed: non-finite command",
                "failed: non-finite state", "failed: absurd command", "failed: state overflow")
# per-scenario run info
I_STATUS, I_FAIL_T, I_ROLLED, I_STALLED, I_MIN_V = range(5)
N_INFO = 5

# recorded rows per sample (N columns); the energies only with ``energies`` ...
R_MODE, R_PHASE, R_WREF, R_TDEM, R_TM, R_TCCMD, R_TC, R_TE, R_TLOCK, R_WF = range(10)
N_REC = 10
R_EM, R_EE, R_EV, R_ER, R_EISG = range(10, 15)
N_REC_ENERGY = 15
# ... and per sample instant (N + 1 columns)
R1_WM, R1_WE, R1_V = range(3)
N_REC1 = 3

# the loop's per-scenario constants DRV: the driver's demand, then the physical limits
# (modeshift.scenario.limits: largest torque command, shaft speed, vehicle speed)
_DEMAND_T0, _DEMAND_RATE, _DEMAND_MAX = 0, 1, 2
D_T_MAX, D_OMEGA_MAX, D_V_MAX = 3, 4, 5
N_DRV = 6
_SLIP = int(Mode.SLIP)


@nb.njit(cache=True, inline="always")
def demand(drv, t: float) -> float:
    """The driver's demand at the gearbox input, ``min(T_dem0 + rate t, T_dem_max)``, N m."""
    return min(drv[_DEMAND_T0] + drv[_DEMAND_RATE] * t, drv[_DEMAND_MAX])


@nb.njit(cache=True, _nrt=False)
def sense(p, s, drv, seed, t):
    """``(T_dem, measured w_m, measured w_e)`` at the start of a sample."""
    return demand(drv, t), sensor_reading(p, s, 0, seed), sensor_reading(p, s, 1, seed)


@nb.njit(cache=True, _nrt=False)
def start(p, s, ms, info, rec1, record) -> None:
    """Initial state of one scenario's plant and accumulator (the plant's reset)."""
    plant_reset(p, s)
    metrics_reset(ms)
    info[:] = 0.0
    info[I_FAIL_T] = np.nan
    info[I_MIN_V] = vehicle_speed(p, s)
    if record:
        rec1[R1_WM, 0] = s[L.S_WM]
        rec1[R1_WE, 0] = s[L.S_WE]
        rec1[R1_V, 0] = info[I_MIN_V]


@nb.njit(cache=True, _nrt=False)
def absurd_command(cmd, T_max) -> bool:
    """True if a torque of the command or an armed lock-up torque exceeds ``T_max`` in magnitude (NaN: unarmed)."""
    for c in (C.C_TM, C.C_TC, C.C_TE, C.C_LKM, C.C_LKC, C.C_LKE):
        if abs(cmd[c]) > T_max:  # False for NaN
            return True
    return False


@nb.njit(cache=True, _nrt=False)
def overflowed(p, s, omega_max, v_max) -> bool:
    """True if a shaft or the vehicle is beyond the physical limits (:mod:`modeshift.scenario.limits`)."""
    return abs(s[L.S_WM]) > omega_max or abs(s[L.S_WE]) > omega_max or abs(vehicle_speed(p, s)) > v_max


@nb.njit(cache=True, _nrt=False)
def advance(p, s, sp, drv, ms, info, k, t, Ts, ym, ye, Td, cmd, energies, record, rec, rec1, post, post_x, sos,
            out, wk, pw) -> bool:  # noqa: C901
    """Apply the command over sample ``k`` and book everything; False once the run cannot go on."""
    if not (math.isfinite(cmd[C.C_TM]) and math.isfinite(cmd[C.C_TC]) and math.isfinite(cmd[C.C_TE])
            and math.isfinite(cmd[C.C_MODE])):
        info[I_STATUS] = ST_BAD_COMMAND
        info[I_FAIL_T] = t
        return False
    if absurd_command(cmd, drv[D_T_MAX]):
        info[I_STATUS] = ST_ABSURD_COMMAND
        info[I_FAIL_T] = t
        return False
    mode = int(cmd[C.C_MODE])
    magnitude_bounds(sp, ym, ye, mode == _SLIP, wk, C.W_CLO, C.W_CHI)
    metrics_command(ms, wk, C.W_CLO, C.W_CHI, cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE], sp, C.SP_DU, mode, ye - ym,
                    sp[C.SP_DEADBAND], COMMAND_TOL_NM)
    rated_bounds(sp, ym, ye, wk, C.W_CLO, C.W_CHI)
    metrics_envelope(ms, wk, C.W_CLO, C.W_CHI, cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE], COMMAND_TOL_NM)
    v0 = vehicle_speed(p, s)
    plant_step(p, s, cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE], cmd[C.C_ENG] != 0.0, cmd[C.C_LKM], cmd[C.C_LKC],
               cmd[C.C_LKE], Ts, energies, out, pw)
    if out[L.O_BUDGET] != 0.0:
        info[I_STATUS] = ST_EVENT_BUDGET
        info[I_FAIL_T] = t + Ts
        return False
    if not (math.isfinite(s[L.S_WM]) and math.isfinite(s[L.S_WE])):
        info[I_STATUS] = ST_BAD_STATE
        info[I_FAIL_T] = t + Ts
        return False
    if overflowed(p, s, drv[D_OMEGA_MAX], drv[D_V_MAX]):
        info[I_STATUS] = ST_OVERFLOW
        info[I_FAIL_T] = t + Ts
        return False
    if energies and not (math.isfinite(out[L.O_EM]) and math.isfinite(out[L.O_EE]) and math.isfinite(out[L.O_EV])
                         and math.isfinite(out[L.O_ER]) and math.isfinite(out[L.O_EISG])):
        info[I_STATUS] = ST_BAD_STATE
        info[I_FAIL_T] = t + Ts
        return False
    v1 = vehicle_speed(p, s)
    info[I_MIN_V] = min(info[I_MIN_V], v1)
    a = (v1 - v0) / Ts
    metrics_add(ms, t, Ts, mode, int(s[L.S_PH]), out[L.O_TLOCK], a, out[L.O_WF], Td, out[L.O_TM] + out[L.O_TC],
                post, post_x, sos)
    if record:
        rec[R_MODE, k] = mode
        rec[R_PHASE, k] = s[L.S_PH]
        rec[R_WREF, k] = cmd[C.C_WREF]
        rec[R_TDEM, k] = Td
        rec[R_TM, k] = out[L.O_TM]
        rec[R_TCCMD, k] = cmd[C.C_TC]
        rec[R_TC, k] = out[L.O_TC]
        rec[R_TE, k] = out[L.O_TE]
        rec[R_TLOCK, k] = out[L.O_TLOCK]
        rec[R_WF, k] = out[L.O_WF]
        if energies:
            rec[R_EM, k] = out[L.O_EM]
            rec[R_EE, k] = out[L.O_EE]
            rec[R_EV, k] = out[L.O_EV]
            rec[R_ER, k] = out[L.O_ER]
            rec[R_EISG, k] = out[L.O_EISG]
        rec1[R1_WM, k + 1] = s[L.S_WM]
        rec1[R1_WE, k + 1] = s[L.S_WE]
        rec1[R1_V, k + 1] = v1
    return True


@nb.njit(cache=True, _nrt=False)
def finish(p, s, ms, info, Ts, res) -> None:
    """Metrics and outcome of one scenario at the end of its run."""
    if info[I_STATUS] >= ST_EVENT_BUDGET:
        res[:] = np.nan
        return
    metrics_result(ms, 0.0, Ts, res)
    info[I_STALLED] = s[L.S_STALL]
    info[I_ROLLED] = 1.0 if info[I_MIN_V] < 0.0 else 0.0
    if info[I_ROLLED] != 0.0:
        info[I_STATUS] = ST_ROLLED_BACK
    elif info[I_STALLED] != 0.0:
        info[I_STATUS] = ST_STALLED
    elif not math.isfinite(res[2]):
        info[I_STATUS] = ST_NO_LOCKUP
    else:
        info[I_STATUS] = ST_OK


@nb.njit(cache=True, _nrt=False)
def _run_one(j, law_kind, est_kind, lim_kind, SP, SS, LP, LS, LI, PP, PS, DRV, seed, N, Ts, energies, record, post,
             post_x, sos, REC, REC1, MS, INFO, RES, cmd, out, wk, pw) -> None:  # pragma: no cover - compiled
    """Scenario ``j`` of a batch over its whole horizon; ``cmd``, ``out``, ``wk``, ``pw`` are the caller's scratch."""
    # compiled without the reference-counting runtime: no sample allocates, so none is needed
    sp, ss, lp, ls, p, s, drv, ms, info = SP[j], SS[j], LP[j], LS[j], PP[j], PS[j], DRV[j], MS[j], INFO[j]
    rec = REC[j] if record else REC[0]
    rec1 = REC1[j] if record else REC1[0]
    wk[:] = 0.0  # the scratch starts clean for every scenario
    pw[:] = 0.0
    start(p, s, ms, info, rec1, record)
    strategy_reset(law_kind, est_kind, sp, ss, lp, ls)
    for k in range(N):
        t = k * Ts
        Td, ym, ye = sense(p, s, drv, seed, t)
        strategy_step(law_kind, est_kind, lim_kind, sp, ss, lp, ls, LI, j, t, ym, ye, Td, cmd, wk)
        if not advance(p, s, sp, drv, ms, info, k, t, Ts, ym, ye, Td, cmd, energies, record, rec, rec1, post, post_x,
                       sos, out, wk, pw):
            break
    finish(p, s, ms, info, Ts, RES[j])


# Two drivers over the same scenario function.  They must be two Python functions: numba's
# cache keys a compiled function by its source and signature, not by ``parallel=``, so one
# function compiled twice would load the serial machine code for the parallel driver.
@nb.njit(cache=True)
def run_compiled_serial(law_kind, est_kind, lim_kind, SP, SS, LP, LS, LI, PP, PS, DRV, seed, N, Ts, energies, record,
                        post, post_x, sos, REC, REC1, MS, INFO, RES) -> None:  # pragma: no cover - compiled
    """The loop over a batch, one scenario after the other (a batch of one, or a Python solver inside)."""
    # the scratch, allocated once for the whole batch
    cmd = np.empty(C.N_CMD)
    out = np.empty(L.N_OUT)
    wk = np.empty(C.N_WORK)
    pw = np.empty(L.N_WORK)
    for j in range(PP.shape[0]):
        _run_one(j, law_kind, est_kind, lim_kind, SP, SS, LP, LS, LI, PP, PS, DRV, seed, N, Ts, energies, record,
                 post, post_x, sos, REC, REC1, MS, INFO, RES, cmd, out, wk, pw)


@nb.njit(cache=True, parallel=True)
def run_compiled(law_kind, est_kind, lim_kind, SP, SS, LP, LS, LI, PP, PS, DRV, seed, N, Ts, energies, record,
                 post, post_x, sos, REC, REC1, MS, INFO, RES) -> None:  # pragma: no cover - compiled
    """The loop over a batch, the scenarios spread over the cores (``numba.prange``)."""
    for j in nb.prange(PP.shape[0]):
        # the scenario's scratch (a per-thread row would need the thread id, which cannot be cached)
        cmd = np.empty(C.N_CMD)
        out = np.empty(L.N_OUT)
        wk = np.empty(C.N_WORK)
        pw = np.empty(L.N_WORK)
        _run_one(j, law_kind, est_kind, lim_kind, SP, SS, LP, LS, LI, PP, PS, DRV, seed, N, Ts, energies, record,
                 post, post_x, sos, REC, REC1, MS, INFO, RES, cmd, out, wk, pw)


@nb.njit(cache=True)
def run_python(handle, SP, PP, PS, DRV, seed, N, Ts, energies, record, post, post_x, sos, REC, REC1, MS, INFO,
               RES) -> None:  # pragma: no cover - compiled
    """The loop for a strategy written in Python: the same per-sample functions, the batch sample by sample.

    ``handle`` names the strategy in :mod:`modeshift.control.pycall`'s table.  ``SP`` holds
    the bounds used by the command checks (the strategy's own constants stay in Python).
    """
    B = PP.shape[0]
    cmd = np.empty((B, C.N_CMD))
    out = np.empty(L.N_OUT)
    wk = np.zeros(C.N_WORK)
    pw = np.zeros(L.N_WORK)
    alive = np.ones(B, dtype=np.bool_)
    for j in range(B):
        start(PP[j], PS[j], MS[j], INFO[j], REC1[j] if record else REC1[0], record)
    ym = np.empty(B)
    ye = np.empty(B)
    Td = np.empty(B)
    for k in range(N):
        t = k * Ts
        for j in range(B):
            Td[j], ym[j], ye[j] = sense(PP[j], PS[j], DRV[j], seed, t)
        with nb.objmode():
            dispatch(handle, t, ym, ye, Td, cmd)
        for j in range(B):
            if alive[j]:
                alive[j] = advance(PP[j], PS[j], SP[j], DRV[j], MS[j], INFO[j], k, t, Ts, ym[j], ye[j], Td[j], cmd[j],
                                   energies, record, REC[j] if record else REC[0], REC1[j] if record else REC1[0],
                                   post, post_x, sos, out, wk, pw)
    for j in range(B):
        finish(PP[j], PS[j], MS[j], INFO[j], Ts, RES[j])


__all__ += ["run_compiled_serial", "N_MSTATE", "N_MRESULT", "N_INFO", "N_REC_ENERGY", "demand", "sense", "advance",
            "start", "finish", "absurd_command", "overflowed", "N_DRV", "D_T_MAX", "D_OMEGA_MAX", "D_V_MAX"]
