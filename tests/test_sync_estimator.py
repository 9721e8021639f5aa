"""``sync-compensation``'s engine-torque observer (``sync.torque_observer_rad_s``, (S1)-(S5) of its module).

(a) the observer's poles are where its design puts them (a double pole at ``exp(-w_o T_s)``);
(b) on a noise-free engine shaft integrated here exactly (its own solution of ``J'_e w' = T - b_e w``, not the
    law's model), with the clutch open, the estimate converges to the engine's TRUE torque for a torque-scale
    error and for an offset of the engine;
(c) in mode 3 with a clutch that transmits less than commanded (a touch-point error), the observed clutch
    torque converges to the true one and the motor's command makes ``T_m + T_c = T_dem`` at the wheels' side,
    while the engine's deviation stays at its mode-2 estimate;
(d) in the closed loop: off by default, bit for bit; on, the run locks up and the energy balance closes; with a
    touch-point error the wheels' torque follows the demand closer at the end of the slip than without the observer;
    the estimator replayed on a closed-loop run with a lagging and delayed engine gives its true torque.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import modeshift
from modeshift.control import layout as C
from modeshift.control import make_strategy
from modeshift.control import registry as R
from modeshift.control.claw import c_law_commit, c_law_step
from modeshift.native import lib
from modeshift.scenario import ScenarioBatch
from modeshift.signals import Mode
from modeshift.simulate import simulate_batch

SLIP, SPEEDUP = int(Mode.SLIP), int(Mode.SPEEDUP)
W_O = 20.0  # rad/s


def _rows(sets):
    sc = modeshift.load_scenario("paper-2014", sets)
    strat = make_strategy("sync-compensation", ScenarioBatch.from_scenarios([sc]))
    return sc, strat.law.params[0].copy(), np.zeros(strat.law.n_state)


def _shaft(sc, w, T_net):
    """The engine shaft over one held sample, exact: ``w -> w_inf + (w - w_inf) exp(-b T_s / J)``."""
    J, b, Ts = sc.engine.J_e_kg_m2, sc.engine.b_e_Nms_rad, sc.sim.sample_time_s
    if b == 0:
        return w + T_net * Ts / J
    w_inf = T_net / b
    return w_inf + (w - w_inf) * math.exp(-b * Ts / J)


def _sample(lp, ls, wm, we, mode, u_e, Td=70.0):
    """One law call and its commit with the final engine command ``u_e`` (the clutch command the law's)."""
    wk = np.zeros(C.N_WORK)
    wk[C.W_X + 2], wk[C.W_X + 3] = wm, we
    c_law_step(R.LAW_SYNC, np.zeros(C.N_SP), lp, ls, wk, Td=Td, mode=mode)
    cmd = np.zeros(C.N_CMD)
    cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE] = wk[C.W_U], wk[C.W_U + 1], u_e
    c_law_commit(R.LAW_SYNC, lp, ls, cmd, np.zeros(C.N_WORK))
    return wk[C.W_U: C.W_U + 3].copy()


def test_the_observer_poles_are_a_double_pole_at_the_bandwidth():
    sc, lp, _ = _rows({"sync.torque_observer_rad_s": W_O})
    a, g, l1, l2 = lp[lib.SYOA], lp[lib.SYOG], lp[lib.SYOL1], lp[lib.SYOL2]
    J, b, Ts = sc.engine.J_e_kg_m2, sc.engine.b_e_Nms_rad, sc.sim.sample_time_s
    assert lp[lib.SYOON] == 1.0 and a == pytest.approx(math.exp(-b * Ts / J), rel=1e-15)
    np.testing.assert_allclose(g, (1 - a) / b if b > 0 else Ts / J, rtol=1e-12)
    poles = np.linalg.eigvals(np.array([[a - l1, g], [-l2, 1.0]]))
    np.testing.assert_allclose(poles, [math.exp(-W_O * Ts)] * 2, atol=1e-6)  # a double root: sqrt(eps) apart


@pytest.mark.parametrize("error", ["scale", "offset"])
def test_the_estimate_converges_to_the_true_engine_torque_with_the_clutch_open(error):
    sc, lp, ls = _rows({"sync.torque_observer_rad_s": W_O})
    we, u_e = 90.0, 60.0
    true = 1.08 * u_e if error == "scale" else u_e - 6.5  # the engine gives 8 % more, or 6.5 N m less
    for _ in range(200):  # 2 s, 40 observer time constants
        _sample(lp, ls, 140.0, we, SPEEDUP, u_e)
        we = _shaft(sc, we, true)  # clutch open: T_c = 0
    _sample(lp, ls, 140.0, we, SPEEDUP, u_e)
    assert u_e + ls[lib.SYODE] == pytest.approx(true, rel=1e-9)  # no actuator model in paper-2014: T_e,model = u_e
    assert ls[lib.SYOTE] == pytest.approx(true, rel=1e-9)
    assert ls[lib.SYOW] == pytest.approx(_shaft(sc, we, true), rel=1e-12)  # and it predicts the next speed


def test_the_estimate_converges_at_the_rate_of_its_poles():
    sc, lp, ls = _rows({"sync.torque_observer_rad_s": W_O})
    we, u_e, d = 90.0, 60.0, 10.0
    err = []
    for _ in range(60):
        _sample(lp, ls, 140.0, we, SPEEDUP, u_e)
        err.append(abs(ls[lib.SYOD] - d))
        we = _shaft(sc, we, u_e + d)
    r = math.exp(-W_O * sc.sim.sample_time_s)
    n = np.arange(1, 61)
    # a critically damped pair: the error decays as (c0 + c1 n) r^n, never faster than r^n, so slower than the
    # observer at twice the bandwidth and faster than at half of it
    assert err[0] > 0.5 * d and err[-1] < 1e-3 * d
    assert np.all(np.array(err[20:]) < d * 5 * n[20:] * r ** n[20:])
    assert err[30] > d * r**60


def test_in_slip_the_motor_compensates_the_true_clutch_torque():
    sc, lp, ls = _rows({"sync.torque_observer_rad_s": W_O})
    we, u_e, d_e, tp = 90.0, 60.0, -4.0, 8.0
    for _ in range(150):  # mode 2: the engine's deviation learnt with the clutch open
        _sample(lp, ls, we + 50.0, we, SPEEDUP, u_e)
        we = _shaft(sc, we, u_e + d_e)
    Td, eps = 70.0, 3.0  # engine slower: the clutch's eq. (5) torque is negative on the motor side
    for _ in range(150):
        u = _sample(lp, ls, we + eps, we, SLIP, u_e, Td=Td)
        T_c_true = -max(abs(u[1]) - tp, 0.0)  # the clutch realises 8 N m less than commanded
        we = _shaft(sc, we, u_e + d_e - T_c_true)
    u = _sample(lp, ls, we + eps, we, SLIP, u_e, Td=Td)
    T_c_true = -max(abs(u[1]) - tp, 0.0)
    assert abs(u[1]) > tp  # a slipping clutch with its command on the physical side
    assert ls[lib.SYODE] == pytest.approx(d_e, rel=1e-9)  # the engine's deviation, held
    assert ls[lib.SYOTC] == pytest.approx(T_c_true, rel=1e-9)  # (S4)
    assert u[0] + T_c_true == pytest.approx(Td, rel=1e-9)  # (S5): the motor side gets the demand
    # without the observer the motor compensates the command: 8 N m too much at the wheels
    _, lp0, ls0 = _rows({})
    u0 = _sample(lp0, ls0, we + eps, we, SLIP, u_e, Td=Td)
    assert u0[0] + T_c_true == pytest.approx(Td + tp, rel=1e-9)


def test_the_option_is_off_by_default_and_leaves_the_law_alone():
    _, lp, ls = _rows({})
    assert np.all(lp[lib.SYOON: lib.SYOL2 + 1] == 0.0)
    _, lp1, ls1 = _rows({"sync.torque_observer_rad_s": 0.0})
    np.testing.assert_array_equal(lp, lp1)
    for mode in (SPEEDUP, SLIP, SLIP):
        u = _sample(lp, ls, 140.0, 135.0, mode, 50.0)
        assert np.all(ls[lib.SYOW:] == 0.0)  # the observer's memory untouched
    assert u[0] == 70.0 - u[1]  # T_m = T_dem - T̂_c (no clutch lag in paper-2014)


def _run(sets, energies=False):
    sc = modeshift.load_scenario("paper-2014", sets)
    return sc, simulate_batch(ScenarioBatch.from_scenarios([sc]), "sync-compensation", energies=energies)


def test_default_runs_are_bit_identical_to_an_explicit_zero():
    _, off = _run({})
    _, zero = _run({"sync.torque_observer_rad_s": 0.0})
    for name in ("omega_m_rad_s", "omega_e_rad_s", "T_m_cmd_Nm", "T_c_cmd_Nm", "T_e_cmd_Nm", "jerk_m_s3"):
        np.testing.assert_array_equal(getattr(off, name), getattr(zero, name), err_msg=name)


def test_on_it_locks_up_and_the_energy_balance_closes(energy_balance):
    sc, br = _run({"sync.torque_observer_rad_s": W_O}, energies=True)
    assert br.status[0] == "ok" and math.isfinite(float(br.metrics["lock_time_s"][0]))
    assert float(br.extended["clutch_against_slip"][0]) == 0.0
    work, stored_and_lost = energy_balance(sc, br)
    assert work > 100.0 and abs(work - stored_and_lost) <= 0.005 * work


def test_with_a_touch_point_error_the_wheels_follow_the_demand_closer():
    def slip_error(w_o):
        _, br = _run({"sync.torque_observer_rad_s": w_o, "clutch.touch_point_error_Nm": 8.0})
        assert br.status[0] == "ok"
        # the clutch carries torque from 0.1 s before the lock-up; the last slip sample holds the lock itself
        k = np.flatnonzero(br.mode[:, 0] == SLIP)[-5:-1]
        return np.abs(br.T_m_Nm[k, 0] + br.T_c_Nm[k, 0] - br.T_dem_Nm[k, 0]).mean()

    off, on = slip_error(0.0), slip_error(40.0)
    assert off > 6.0 and on < 0.25 * off, (off, on)


def _replay_mode2(sets):
    """The law's C on the speeds and final commands of a noise-free closed-loop run: the estimated and the plant's
    engine torque of each mode-2 sample, and the command."""
    _, br = _run(sets)
    _, lp, ls = _rows(sets)
    k2 = np.flatnonzero(br.mode[:, 0] == SPEEDUP)
    est = []
    for k in k2:
        wk = np.zeros(C.N_WORK)
        wk[C.W_X + 2], wk[C.W_X + 3] = br.omega_m_rad_s[k, 0], br.omega_e_rad_s[k, 0]
        c_law_step(R.LAW_SYNC, np.zeros(C.N_SP), lp, ls, wk, Td=float(br.T_dem_Nm[k, 0]), mode=SPEEDUP)
        np.testing.assert_allclose(wk[C.W_U + 2], br.T_e_cmd_Nm[k, 0], rtol=1e-9)  # the run's own command
        cmd = np.zeros(C.N_CMD)
        cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE] = br.T_m_cmd_Nm[k, 0], br.T_c_cmd_Nm[k, 0], br.T_e_cmd_Nm[k, 0]
        c_law_commit(R.LAW_SYNC, lp, ls, cmd, np.zeros(C.N_WORK))
        est.append(ls[lib.SYOTE])  # T̂_e of the sample just committed
    return np.array(est), br.T_e_Nm[k2, 0], br.T_e_cmd_Nm[k2, 0]


@pytest.mark.parametrize("delay", [0, 3])
def test_replayed_on_a_lagging_engine_it_gives_the_true_engine_torque(delay):
    """The engine lags 0.1 s (and is delayed 3 samples): the command is far from the engine's torque (it starts
    90 N m short of it), the estimate (S0)-(S3) is on it."""
    sets = {"sync.torque_observer_rad_s": 20.0, "actuators.engine_lag_s": 0.1,
            "actuators.engine_delay_samples": delay}
    est, true, cmd = _replay_mode2(sets)
    assert np.abs(cmd - true).mean() > 10.0  # the lag makes a real engine torque error
    np.testing.assert_allclose(est, true, atol=0.05)
