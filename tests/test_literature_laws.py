"""The literature's rival strategies (docs/benchmark.md): each law against its equations, and in the closed loop.

For every strategy of ``LITERATURE_STRATEGIES``:

(a) its compiled step on one sample against the law's equations written out here from the scenario's own
    values (design model (5)/(7), reference model (27), the gains' formulas), not from the law's packed rows;
(b) the closed loop on ``paper-2014``: it locks up, no clutch torque against the slip, max |jerk| under
    10 m/s^3, friction work bounded, the energy balance closes within 0.5 %, and its metrics equal the
    values this code produced when the test was written (a regression pin; the physics checks above are
    the ones that can fail on a wrong law);
(c) ``realistic`` (actuator lags, limits, noisy sensors, unknown load) with the output limiter: it runs,
    locks up and keeps every command inside the bounds.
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
from modeshift.control.coordination import CROSSING_MARGIN_RAD_S, L_CALLED
from modeshift.control.registry import LITERATURE_STRATEGIES, STRATEGY_SPECS
from modeshift.native import lib
from modeshift.scenario import ScenarioBatch
from modeshift.signals import Mode
from modeshift.simulate import simulate_batch

SLIP, SPEEDUP = int(Mode.SLIP), int(Mode.SPEEDUP)

# one sample: measured speeds, their increments (16), set-point, demand, previous command
WM, WE, DWM, DWE, WREF, TD = 140.0, 135.0, 0.04, 0.70, 139.9, 70.0
UPREV = (70.0, -5.0, 40.0)


# the laws' C (csrc/control/law_<name>.c, compiled into the core) called alone, on the rows of one scenario
def sync_step(lp, ls, wk, Td, mode):
    c_law_step(R.LAW_SYNC, np.zeros(C.N_SP), lp, ls, wk, Td=Td, mode=mode)


def sync_commit(lp, ls, cmd):
    c_law_commit(R.LAW_SYNC, lp, ls, cmd, np.zeros(C.N_WORK))


def mrc_step(lp, ls, sp, wk, Td):
    c_law_step(R.LAW_MRC, sp, lp, ls, wk, Td=Td, mode=SLIP)


def mrc_commit(lp, ls, cmd):
    c_law_commit(R.LAW_MRC, lp, ls, cmd, np.zeros(C.N_WORK))


def two_mpc_step(lp, ls, wk):
    c_law_step(R.LAW_TWO_MPC, np.zeros(C.N_SP), lp, ls, wk, Td=TD, mode=SLIP)


def smc_step(lp, ls, wk, Td):
    c_law_step(R.LAW_SMC, np.zeros(C.N_SP), lp, ls, wk, Td=Td, mode=SLIP)


def lurch_free_step(lp, ls, wk, t, Td):
    c_law_step(R.LAW_LURCH_FREE, np.zeros(C.N_SP), lp, ls, wk, Td=Td, mode=SLIP, t=t)


@pytest.fixture(scope="module")
def paper():
    return modeshift.load_scenario("paper-2014")


def _rows(sc, name):
    """The strategy's rows for one scenario and a scratch row holding the sample's inputs."""
    strat = make_strategy(name, ScenarioBatch.from_scenarios([sc]))
    lp = strat.law.params[0].copy()
    ls = np.zeros(strat.law.n_state)
    wk = np.zeros(C.N_WORK)
    wk[C.W_X: C.W_X + 4] = (DWM, DWE, WM, WE)
    wk[C.W_R: C.W_R + 2] = WREF
    wk[C.W_UPREV: C.W_UPREV + 3] = UPREV
    return strat, lp, ls, wk


def _model(sc):
    """The design model's constants, from the scenario values (eqs. (3), (5), (7), (27))."""
    d = sc.derived
    Jm, Je = d["J_m_eq_kg_m2"], sc.engine.J_e_kg_m2
    i, Ts = sc.driveline.gear_ratio, sc.sim.sample_time_s
    bm, be, a1 = sc.driveline.b_m_Nms_rad, sc.engine.b_e_Nms_rad, sc.driveline.a1_Nms_rad
    Twh0 = d["T_wh0_Nm"]
    J = Jm + Je
    return dict(Jm=Jm, Je=Je, i=i, Ts=Ts, bm=bm, be=be, a1=a1, Twh0=Twh0,
                am=1 - bm * Ts / Jm - a1 * Ts / (Jm * i**2), ae=1 - be * Ts / Je, gm=Ts / Jm, ge=Ts / Je,
                dm=-Twh0 * Ts / (Jm * i),
                ar=-(Ts * (be + bm) / J + Ts * a1 / (J * i**2) - 1), br=Ts / J, cr=Ts * Twh0 / (J * i))


def _motor_accel(m, T_motor_side, wm=WM):
    return (T_motor_side - (m["bm"] + m["a1"] / m["i"] ** 2) * wm - m["Twh0"] / m["i"]) / m["Jm"]


# ---- (a) one sample against the equations ----------------------------------------------------------------

def test_sync_compensation_sample(paper):
    m = _model(paper)
    _, lp, ls, wk = _rows(paper, "sync-compensation")
    sync_step(lp, ls, wk, TD, SLIP)
    eps = WM - WE
    cap = paper.sync.capacity_Nm * max(0.0, 1 - abs(eps) / paper.sync.slip_band_rad_s)  # rises near sync
    Tc = -cap  # engine slower: eq. (5) sign
    wn, zeta = paper.sync.speed_bandwidth_rad_s, 0.7
    Kp, Ki = 2 * zeta * wn * m["Je"], wn**2 * m["Je"]
    T_m = TD - Tc  # T_m = T_dem - T̂_c (no clutch lag in paper-2014: T̂_c is the command)
    a_m = _motor_accel(m, TD)
    T_e = m["Je"] * a_m + m["be"] * WE + Tc + Kp * eps  # integrator still 0
    np.testing.assert_allclose(wk[C.W_U: C.W_U + 3], [T_m, Tc, T_e], rtol=1e-12)
    # mode 2: the clutch stays open and the motor drives alone
    _, lp2, ls2, wk2 = _rows(paper, "sync-compensation")
    sync_step(lp2, ls2, wk2, TD, SPEEDUP)
    assert wk2[C.W_U + 1] == 0.0 and wk2[C.W_U] == TD
    # back-calculation: the limiter took 10 N m off the engine command
    cmd = np.zeros(C.N_CMD)
    cmd[C.C_TE] = T_e - 10.0
    cmd[C.C_TC] = Tc
    sync_commit(lp, ls, cmd)
    I = m["Ts"] * (Ki * eps + (Ki / Kp) * (-10.0))
    _, _, _, wk3 = _rows(paper, "sync-compensation")
    sync_step(lp, ls, wk3, TD, SLIP)
    np.testing.assert_allclose(wk3[C.W_U + 2], T_e + I, rtol=1e-12)


def test_mrc_sample(paper):
    m = _model(paper)
    strat, lp, ls, wk = _rows(paper, "mrc")
    ls[3 + 2] = 10.0  # ten samples into mode 3 (the ramp's sample count)
    mrc_step(lp, ls, strat.params[0], wk, TD)
    Ts = m["Ts"]
    cap = paper.mrc.clutch_rate_Nm_s * Ts * 10
    Tc = -cap
    wr1 = m["ar"] * WREF + m["br"] * TD - m["cr"]  # (27)
    gains = {}
    for ch, w, a, g in (("m", paper.mrc.motor_bandwidth_rad_s, m["am"], m["gm"]),
                        ("e", paper.mrc.engine_bandwidth_rad_s, m["ae"], m["ge"])):
        s = complex(-0.7 * w, w * math.sqrt(1 - 0.49))
        p1, p2 = np.exp(s * Ts), np.exp(s.conjugate() * Ts)
        k1 = (a + 1 - (p1 + p2).real) / g
        k2 = ((1 - p1) * (1 - p2)).real / g
        # the error dynamics [[a - g k1, -g k2], [1, 1]] have the poles placed
        ev = np.sort_complex(np.linalg.eigvals(np.array([[a - g * k1, -g * k2], [1.0, 1.0]])))
        np.testing.assert_allclose(ev, np.sort_complex(np.array([p1, p2])), atol=1e-12)
        gains[ch] = (k1, k2)
    e_m, e_e = WM - WREF, WE - WREF
    T_m = (wr1 - m["am"] * WREF - m["dm"]) / m["gm"] - gains["m"][0] * e_m - Tc  # integrals still 0
    T_e = (wr1 - m["ae"] * WREF) / m["ge"] - gains["e"][0] * e_e + Tc
    np.testing.assert_allclose(wk[C.W_U: C.W_U + 3], [T_m, Tc, T_e], rtol=1e-10)
    # the error model (7) one sample on: each error moves by its closed-loop dynamics
    wm1 = m["am"] * WM + m["gm"] * (T_m + Tc) + m["dm"]
    we1 = m["ae"] * WE + m["ge"] * (T_e - Tc)
    np.testing.assert_allclose(wm1 - wr1, (m["am"] - m["gm"] * gains["m"][0]) * e_m, rtol=1e-9)
    np.testing.assert_allclose(we1 - wr1, (m["ae"] - m["ge"] * gains["e"][0]) * e_e, rtol=1e-9)
    cmd = np.zeros(C.N_CMD)
    cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE] = T_m, Tc, T_e
    mrc_commit(lp, ls, cmd)
    assert ls[3] == pytest.approx(e_m) and ls[4] == pytest.approx(e_e)  # z(k+1) = z(k) + e(k)


def test_two_mpc_sample(paper):
    m = _model(paper)
    _, lp, ls, wk = _rows(paper, "two-mpc")
    ls[3] = 4.0  # four samples into mode 3
    two_mpc_step(lp, ls, wk)
    Ts, N_p = m["Ts"], paper.controller.N_p
    assert paper.controller.N_c == 1
    Tc = -paper.twompc.clutch_rate_Nm_s * Ts * 4
    dTc = Tc - UPREV[1]
    out = {}
    for ch, a, g, sgn, r, x, ref in (("e", m["ae"], m["ge"], -1.0, paper.twompc.r_engine, (DWE, WE), WM),
                                     ("m", m["am"], m["gm"], 1.0, paper.twompc.r_motor, (DWM, WM), WREF)):
        A = np.array([[a, 0.0], [a, 1.0]])
        B = np.array([g, g])
        Cy = np.array([0.0, 1.0])
        F = np.array([Cy @ np.linalg.matrix_power(A, j) for j in range(1, N_p + 1)])  # (25)
        Phi = np.array([Cy @ np.linalg.matrix_power(A, j) @ B for j in range(N_p)])  # N_c = 1
        Psi = np.array([sum(sgn * Cy @ np.linalg.matrix_power(A, q) @ B for q in range(j + 1)) for j in range(N_p)])
        R = np.full(N_p, ref)
        du = Phi @ (R - F @ np.array(x) - Psi * dTc) / (Phi @ Phi + r)  # (30) with one input
        out[ch] = du
    expected = [UPREV[0] + out["m"], Tc, UPREV[2] + out["e"]]
    np.testing.assert_allclose(wk[C.W_U: C.W_U + 3], expected, rtol=1e-10)


def test_smc_sample(paper):
    m = _model(paper)
    _, lp, ls, wk = _rows(paper, "smc")
    smc_step(lp, ls, wk, TD)
    Tc = -paper.smc.capacity_Nm
    kv, eta = paper.smc.motor_bandwidth_rad_s, paper.smc.reaching_rate_rad_s2
    Phi = max(paper.smc.boundary_layer_rad_s, eta * m["Ts"])
    T_m = TD - Tc + m["Jm"] * kv * (WREF - WM)
    a_m = _motor_accel(m, T_m + Tc)
    s = (WM - WE) + CROSSING_MARGIN_RAD_S
    T_e = m["Je"] * (a_m + eta * min(max(s / Phi, -1.0), 1.0)) + m["be"] * WE + Tc
    np.testing.assert_allclose(wk[C.W_U: C.W_U + 3], [T_m, Tc, T_e], rtol=1e-12)
    # inside the layer the reaching law is proportional: a small slip is cut by eta T_s / Phi per sample
    _, lp2, ls2, wk2 = _rows(paper, "smc")
    wk2[C.W_X + 3] = WM - 0.5
    smc_step(lp2, ls2, wk2, TD)
    a_e = (wk2[C.W_U + 2] - m["be"] * (WM - 0.5) - Tc) / m["Je"]
    a_m2 = _motor_accel(m, wk2[C.W_U] + Tc)
    assert a_e - a_m2 == pytest.approx(eta * (0.5 + CROSSING_MARGIN_RAD_S) / Phi, rel=1e-9)


def test_lurch_free_sample(paper):
    m = _model(paper)
    _, lp, ls, wk = _rows(paper, "lurch-free")
    t = 0.7
    lurch_free_step(lp, ls, wk, t, TD)
    Ts = m["Ts"]
    e0, ed0, T = WM - WE, (DWM - DWE) / Ts, paper.lurchfree.sync_time_s
    assert abs(ed0) * T > 3 * e0  # this start would overshoot zero: the plan is shortened to stay monotone
    T = 3 * e0 / abs(ed0)
    e_end = -CROSSING_MARGIN_RAD_S
    u = Ts / T
    plan1 = (2 * u**3 - 3 * u**2 + 1) * e0 + (u**3 - 2 * u**2 + u) * T * ed0 + (3 * u**2 - 2 * u**3) * e_end
    ed_des = (plan1 - e0) / Ts  # on the plan at its start: no feedback
    kv = paper.lurchfree.motor_bandwidth_rad_s
    T_m = TD + m["Jm"] * kv * (WREF - WM)  # capacity 0 at the plan's start
    a_m = _motor_accel(m, T_m)
    T_e = m["Je"] * (a_m - ed_des) + m["be"] * WE
    np.testing.assert_allclose(wk[C.W_U: C.W_U + 3], [T_m, 0.0, T_e], rtol=1e-12)
    # half-way through the plan: capacity half of C_s, feedback on the plan's error
    wk[C.W_X + 3] = WE + 1.0
    lurch_free_step(lp, ls, wk, t + T / 2, TD)
    assert wk[C.W_U + 1] == pytest.approx(-0.5 * paper.lurchfree.capacity_Nm)
    # the plan the law keeps: from the slip and slip rate at its start to the margin beyond zero, over the
    # shortened duration (a cubic with zero slip rate at its end: the no-lurch condition)
    assert ls[lib.LFPLANNED] == 1.0
    assert ls[lib.LFE0] == pytest.approx(e0, rel=1e-12) and ls[lib.LFED0] == pytest.approx(ed0, rel=1e-12)
    assert ls[lib.LFT] == pytest.approx(T, rel=1e-12) and ls[lib.LFEEND] == e_end


def test_every_literature_strategy_is_registered_with_its_gains():
    from modeshift.scenario.fields import SPECS
    for name in LITERATURE_STRATEGIES:
        spec = STRATEGY_SPECS[name]
        assert spec.limiter and 2 <= len(spec.tunable) <= 4
        for key in spec.tunable:
            assert key in SPECS and SPECS[key].unit and SPECS[key].why


# ---- (b) the closed loop on paper-2014 -------------------------------------------------------------------

# produced by this code (modeshift at the commit that added this test) on paper-2014 nominal: a regression
# pin, compared to 1e-6 relative
PINNED = {
    "sync-compensation": {"lock_time_s": 0.3638748976744538, "slip_start_s": 0.18, "max_abs_jerk_m_s3": 5.737482124050786, "accel_min_m_s2": 0.10709329907250265, "accel_max_m_s2": 0.2020589316657606, "clutch_friction_work_J": 6.309749052515021},  # noqa: E501
    "mrc": {"lock_time_s": 0.7680960856611818, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 9.846685833920787, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.26688829011245474, "clutch_friction_work_J": 4.611892199587061},  # noqa: E501
    "two-mpc": {"lock_time_s": 0.7352514615412763, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 2.080017004075785, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.26688829011245474, "clutch_friction_work_J": 2.2876945641292856},  # noqa: E501
    "two-mpc-estimated": {"lock_time_s": 0.7352551877981732, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 2.080017531618239, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.26688829011245474, "clutch_friction_work_J": 2.28799165013335},  # noqa: E501
    "two-mpc-constrained": {"lock_time_s": 0.7352551877981732, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 2.080017531618239, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.26688829011245474, "clutch_friction_work_J": 2.28799165013335},  # noqa: E501
    "four-phase-lqr": {"lock_time_s": 1.1631660965846176, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 9.846685833920787, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.26688829011245474, "clutch_friction_work_J": 2.155511670596304},  # noqa: E501
    "smc": {"lock_time_s": 0.9064827481366938, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 2.214041127128752, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.2689134360448264, "clutch_friction_work_J": 18.820497427178967},  # noqa: E501
    "lurch-free": {"lock_time_s": 0.9289170096548592, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 2.7691650847394556, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.2689134360448264, "clutch_friction_work_J": 10.947468142461254},  # noqa: E501
    "p2-start": {"lock_time_s": 0.9768378798105032, "slip_start_s": 0.68, "max_abs_jerk_m_s3": 7.106701126637915, "accel_min_m_s2": 0.13109696755471134, "accel_max_m_s2": 0.3255985470136835, "clutch_friction_work_J": 13.578750734945462},  # noqa: E501
}
PIN_RTOL = 1e-6


@pytest.fixture(scope="module")
def paper_runs(paper):
    b = ScenarioBatch.from_scenarios([paper])
    return {name: simulate_batch(b, name, energies=True) for name in LITERATURE_STRATEGIES}


@pytest.mark.parametrize("name", LITERATURE_STRATEGIES)
def test_closed_loop_on_paper_2014(paper, paper_runs, name, energy_balance):
    br = paper_runs[name]
    mt = {k: float(v[0]) for k, v in br.metrics.items()}
    ex = {k: float(v[0]) for k, v in br.extended.items()}
    assert br.status[0] == "ok"
    assert math.isfinite(mt["lock_time_s"]) and mt["lock_time_s"] < paper.sim.duration_s
    assert mt["max_abs_jerk_m_s3"] < 10.0  # the German comfort limit the paper quotes
    assert 0.0 < mt["clutch_friction_work_J"] < 50.0  # the baseline of eq. (32) dissipates 374 J
    assert ex["clutch_against_slip"] == 0.0 and ex["bound_violations"] == 0.0
    # locked after the lock-up: the engine runs with the motor to the end
    assert np.all(br.omega_m_rad_s[-5:, 0] == br.omega_e_rad_s[-5:, 0])
    # energy: work of motor and engine = kinetic energy + viscous, road and friction losses, within 0.5 %
    work, stored_and_lost = energy_balance(paper, br)
    assert work > 100.0
    assert abs(work - stored_and_lost) <= 0.005 * work
    for k, v in PINNED[name].items():
        assert mt[k] == pytest.approx(v, rel=PIN_RTOL), k


# ---- (c) realistic, with the output limiter -------------------------------------------------------------

@pytest.fixture(scope="module")
def realistic_runs():
    b = ScenarioBatch.from_scenarios([modeshift.load_scenario("realistic")])
    return {name: simulate_batch(b, name) for name in LITERATURE_STRATEGIES}


@pytest.mark.parametrize("name", LITERATURE_STRATEGIES)
def test_realistic_runs_with_an_honest_status(realistic_runs, name):
    br = realistic_runs[name]
    mt = {k: float(v[0]) for k, v in br.metrics.items()}
    ex = {k: float(v[0]) for k, v in br.extended.items()}
    assert br.status[0] == "ok"  # locks up, no stall, no roll-back, no numerical failure
    assert math.isfinite(mt["lock_time_s"]) and math.isfinite(mt["max_abs_jerk_m_s3"])
    # the output limiter keeps every command inside the bounds and the rate window, the clutch on its side; with the
    # estimated speeds two-mpc's engine overshoots the motor once before lock-up, and where the clutch's side flips
    # its rate window and its side do not meet (the side wins: tests/test_two_mpc_faithful.py)
    assert ex["bound_violations"] == 0.0 and ex["clutch_against_slip"] == 0.0
    assert ex["rate_violations"] == (1.0 if name == "two-mpc-estimated" else 0.0)
    assert ex["engine_stalled"] == 0.0


def true_limit_excess(sc, T_m, T_c, T_e, w_m, w_e, engine_on):
    """Samples whose held command asks more than the plant's actuators can give at the TRUE speeds.

    The limits are the vehicle's, computed here from the scenario's values (motor ``min(T_max, P_max/|w_m|)``,
    engine + ISG ``T_peak s(n_e) + T_isg,max`` and ``T_e,min`` while it runs, clutch ``mu_s F_c,max R_c``), not
    the bounds the strategy's limiter computes.  A strategy sees only the sensors, so each limit is taken at its
    most lenient within the sensors' error band (3 standard deviations of noise plus one quantisation step).
    """
    from modeshift.physics import engine_full_load_Nm, motor_torque_limit_Nm

    f = sc.to_flat()
    band = 3.0 * f["sensors.noise_std_rad_s"] + f["sensors.resolution_rad_s"]
    tol = 1e-6
    wm_low = np.maximum(np.abs(w_m) - band, 0.0)
    m_hi = motor_torque_limit_Nm(f["actuators.motor_T_max_Nm"], f["actuators.motor_P_max_W"], wm_low)
    e_hi = np.array([max(engine_full_load_Nm(f["actuators.engine_T_peak_Nm"], w + d) for d in (-band, 0.0, band))
                     for w in w_e]) + f["actuators.isg_T_max_Nm"]
    c_hi = f["clutch.mu_s"] * f["clutch.F_c_max_N"] * f["clutch.R_c_m"]
    return {
        "motor": int(np.sum(np.abs(T_m) > m_hi + tol)),
        "engine_max": int(np.sum(engine_on & (T_e > e_hi + tol))),
        "engine_min": int(np.sum(engine_on & (T_e < f["actuators.engine_T_min_Nm"] - tol))),
        "clutch": int(np.sum(np.abs(T_c) > c_hi + tol)),
    }


@pytest.mark.parametrize("name", LITERATURE_STRATEGIES)
def test_realistic_commands_stay_inside_the_plants_true_limits(recorder, name):
    """The output limiter's bounds are the strategy's own; the count here is against the plant's true limits."""
    sc = modeshift.load_scenario("realistic")
    rec = recorder(ScenarioBatch.from_scenarios([sc]), name)
    n = len(rec.T_m)
    w_m, w_e = rec.result.omega_m_rad_s[:n, 0], rec.result.omega_e_rad_s[:n, 0]  # the speeds each command met
    excess = true_limit_excess(sc, rec.T_m, rec.T_c, rec.T_e, w_m, w_e, rec.engine_on)
    assert excess == {"motor": 0, "engine_max": 0, "engine_min": 0, "clutch": 0}, excess


def test_the_true_limit_count_sees_commands_beyond_the_plant(recorder):
    """The count can fail: the paper's baseline, which has no output limiter, asks more clutch torque than the
    realistic clutch has."""
    sc = modeshift.load_scenario("realistic")
    rec = recorder(ScenarioBatch.from_scenarios([sc]), "baseline")
    n = len(rec.T_m)
    excess = true_limit_excess(sc, rec.T_m, rec.T_c, rec.T_e, rec.result.omega_m_rad_s[:n, 0],
                               rec.result.omega_e_rad_s[:n, 0], rec.engine_on)
    assert excess["clutch"] > 0, excess


@pytest.mark.parametrize("name", LITERATURE_STRATEGIES)
def test_no_lock_up_is_armed_through_lagging_actuators(paper, name):
    """The laws know the clutch lags (their T̂_c models it): with lags the supervisor arms no hand-over."""
    real = make_strategy(name, ScenarioBatch.from_scenarios([modeshift.load_scenario("realistic")]))
    ideal = make_strategy(name, ScenarioBatch.from_scenarios([paper]))
    assert real.law.models_actuators and real.params[0, C.SP_LAW_DESIGN] == 1.0
    assert not ideal.law.models_actuators and ideal.params[0, C.SP_LAW_DESIGN] == 0.0


def test_law_memory_starts_empty_and_commit_clears_the_call_flag(paper):
    _, lp, ls, wk = _rows(paper, "sync-compensation")
    sync_step(lp, ls, wk, TD, SLIP)
    assert ls[L_CALLED] == 1.0
    sync_commit(lp, ls, np.zeros(C.N_CMD))
    assert ls[L_CALLED] == 0.0
