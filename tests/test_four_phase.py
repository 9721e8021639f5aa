"""The four-phase compound robust control (``four-phase-lqr``, :mod:`modeshift.control.four_phase`).

(a) the LQR gain solves its discrete Riccati equation (residual), equals python-control's ``dlqr`` and is set in
    physical time (the same gain at half the sample time);
(b) one sample of the compiled step against the law's equations written out from the scenario's values;
(c) the robust compensator, in the law alone on the nominal model (7): a constant load step is cancelled (the
    speed error returns to zero), while without it the LQR alone keeps an offset;
(d) the closed loop on ``paper-2014`` and ``realistic``, the armed hand-over on and off: it locks up with an honest
    status and, on ``paper-2014``, its energy balance closes.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

import modeshift
from modeshift.control import layout as C
from modeshift.control import make_strategy
from modeshift.control import registry as R
from modeshift.control.claw import c_law_commit, c_law_step
from modeshift.control.coordination import CROSSING_MARGIN_RAD_S
from modeshift.native import lib
from modeshift.scenario import ScenarioBatch
from modeshift.signals import Mode
from modeshift.simulate import simulate_batch

NAME = "four-phase-lqr"
LAW = R.LAW_IDS["four_phase"]
SLIP = int(Mode.SLIP)


@pytest.fixture(scope="module")
def paper():
    return modeshift.load_scenario("paper-2014")


def _strategy(sc):
    return make_strategy(NAME, ScenarioBatch.from_scenarios([sc]))


# ---- (a) the LQR -----------------------------------------------------------------------------------------

def test_lqr_gain_solves_its_riccati_equation(paper):
    law = _strategy(paper).law
    d = law.design[0]
    A, B, Q, R_, P, K = (d[k] for k in ("A", "B", "Q", "R", "P", "K"))
    BPB = R_ + B.T @ P @ B
    residual = A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(BPB, B.T @ P @ A) + Q - P
    assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(P))
    np.testing.assert_allclose(K, np.linalg.solve(BPB, B.T @ P @ A), rtol=1e-12)
    assert np.all(np.abs(np.linalg.eigvals(A - B @ K)) < 1.0)  # stabilising
    K_ct, _, _ = ct.dlqr(A, B, Q, R_)
    np.testing.assert_allclose(K, K_ct, rtol=1e-8)
    # the packed row holds it (the C's K)
    lp = law.params[0]
    np.testing.assert_allclose(lp[[lib.FPK11, lib.FPK12, lib.FPK21, lib.FPK22]], K.ravel(), rtol=0)
    # the weights from the scenario by Bryson's rule, per second
    Ts, fp = paper.sim.sample_time_s, paper.fourphase
    np.testing.assert_allclose(np.diag(Q), Ts / np.array([fp.motor_error_rad_s, fp.engine_error_rad_s]) ** 2)
    np.testing.assert_allclose(np.diag(R_), Ts / fp.torque_Nm**2)


def test_lqr_gain_is_set_in_physical_time(paper):
    """The weights are per second: as the sample time shrinks the gain tends to the continuous-time LQR's of the
    same cost (``J' w' = u``, ``Q``, ``R`` per second), in N m per rad/s whatever the sample time."""
    from scipy.linalg import solve_continuous_are

    fp, d = paper.fourphase, paper.derived
    Jm, Je = d["J_m_eq_kg_m2"], paper.engine.J_e_kg_m2
    Bc = np.diag([1 / Jm, 1 / Je])
    Ac = np.diag([-(paper.driveline.b_m_Nms_rad + paper.driveline.a1_Nms_rad / paper.driveline.gear_ratio**2) / Jm,
                  -paper.engine.b_e_Nms_rad / Je])
    Qc = np.diag([1 / fp.motor_error_rad_s**2, 1 / fp.engine_error_rad_s**2])
    Rc = np.eye(2) / fp.torque_Nm**2
    Kc = np.diag(Rc) ** -1 * np.diag(Bc.T @ solve_continuous_are(Ac, Bc, Qc, Rc))
    gaps = []
    for f in (1.0, 0.5, 0.25):
        sc = paper.replace({"sim.sample_time_s": paper.sim.sample_time_s * f})
        K = np.diag(_strategy(sc).law.design[0]["K"])
        gaps.append(np.max(np.abs(K / Kc - 1)))
    assert gaps[0] < 0.25 and gaps[2] < gaps[1] < gaps[0] and gaps[2] < 0.06


# ---- (b) one sample against the equations -------------------------------------------------------------------

def test_one_sample_against_the_equations(paper):
    strat = _strategy(paper)
    lp, sp = strat.law.params[0].copy(), strat.params[0]
    ls = np.zeros(strat.law.n_state)
    d = paper.derived
    Jm, Je, i, Ts = d["J_m_eq_kg_m2"], paper.engine.J_e_kg_m2, paper.driveline.gear_ratio, paper.sim.sample_time_s
    am = 1 - paper.driveline.b_m_Nms_rad * Ts / Jm - paper.driveline.a1_Nms_rad * Ts / (Jm * i**2)
    ae = 1 - paper.engine.b_e_Nms_rad * Ts / Je
    gm, ge, dm = Ts / Jm, Ts / Je, -d["T_wh0_Nm"] * Ts / (Jm * i)
    K = strat.law.design[0]["K"]
    wm, we, wref, Td = 140.0, 135.0, 139.9, 70.0
    wk = np.zeros(C.N_WORK)
    wk[C.W_X + 2: C.W_X + 4] = (wm, we)
    wk[C.W_R: C.W_R + 2] = wref
    ls[3] = 10.0  # ten samples into mode 3
    c_law_step(LAW, sp, lp, ls, wk, Td=Td, mode=SLIP)
    Tc = -paper.fourphase.clutch_rate_Nm_s * Ts * 10  # engine slower: eq. (5) sign; no clutch lag: T̂_c = T_c
    J = Jm + Je
    wr1 = (1 - Ts * (paper.engine.b_e_Nms_rad + paper.driveline.b_m_Nms_rad) / J
           - Ts * paper.driveline.a1_Nms_rad / (J * i**2)) * wref + Ts / J * Td - Ts * d["T_wh0_Nm"] / (J * i)
    off = CROSSING_MARGIN_RAD_S
    e = np.array([wm - wref, we - wref - off])
    v = -K @ e
    T_m = (wr1 - am * wref - dm) / gm + v[0] - Tc
    T_e = (wr1 + off - ae * (wref + off)) / ge + v[1] + Tc
    np.testing.assert_allclose(wk[C.W_U: C.W_U + 3], [T_m, Tc, T_e], rtol=1e-9)
    # the nominal model one sample on: the errors move by the LQR's closed loop A - B K
    wm1 = am * wm + gm * (T_m + Tc) + dm
    we1 = ae * we + ge * (T_e - Tc)
    A, B = strat.law.design[0]["A"], strat.law.design[0]["B"]
    np.testing.assert_allclose([wm1 - wr1, we1 - wr1 - off], (A - B @ K) @ e, rtol=1e-7, atol=1e-9)


# ---- (c) the robust compensator, the law alone --------------------------------------------------------------

def _run_nominal_with_load_step(sc, compensator: bool, load_Nm: float = 40.0, n: int = 400):
    """The law alone (its C) on the nominal model (7); from sample 50 a constant load of ``load_Nm`` brakes
    the motor shaft.  Returns the motor speed errors."""
    strat = _strategy(sc)
    lp, sp = strat.law.params[0].copy(), strat.params[0]
    lp[lib.FPRATE] = 0.0  # clutch open: the load step alone
    if not compensator:
        lp[lib.FPBETA] = 1.0  # the filter never moves: d̂ = 0
    ls = np.zeros(strat.law.n_state)
    d = sc.derived
    Jm, Je, Ts = d["J_m_eq_kg_m2"], sc.engine.J_e_kg_m2, sc.sim.sample_time_s
    am, ae = lp[lib.FPAM], lp[lib.FPAE]
    gm, ge, dm = Ts / Jm, Ts / Je, lp[lib.FPDM]
    wm, we, wr, Td = 140.0, 120.0, 140.0, 70.0
    errors = []
    for k in range(n):
        wk = np.zeros(C.N_WORK)
        wk[C.W_X + 2: C.W_X + 4] = (wm, we)
        wk[C.W_R: C.W_R + 2] = wr
        c_law_step(LAW, sp, lp, ls, wk, Td=Td, mode=SLIP)
        T_m, T_c, T_e = wk[C.W_U: C.W_U + 3]
        cmd = np.zeros(C.N_CMD)
        cmd[C.C_TM], cmd[C.C_TC], cmd[C.C_TE] = T_m, T_c, T_e
        c_law_commit(LAW, lp, ls, cmd, wk)
        load = load_Nm if k >= 50 else 0.0
        wm = am * wm + gm * (T_m + T_c - load) + dm
        we = ae * we + ge * (T_e - T_c)
        wr = sp[C.SP_REF_A] * wr + sp[C.SP_REF_B] * Td - sp[C.SP_REF_C]  # (27)
        errors.append(wm - wr)
    return np.array(errors)


def test_robust_compensator_rejects_a_constant_load_step(paper):
    with_rc = _run_nominal_with_load_step(paper, compensator=True)
    without = _run_nominal_with_load_step(paper, compensator=False)
    assert np.max(np.abs(with_rc[:50])) < 1e-9 and np.max(np.abs(without[:50])) < 1e-9  # the nominal model
    # without the compensator the LQR keeps the static offset -load / K_11 (no integrator)
    K11 = _strategy(paper).law.design[0]["K"][0, 0]
    assert without[-1] == pytest.approx(-40.0 / K11, rel=0.05) and abs(without[-1]) > 0.1
    # with it the equivalent disturbance is cancelled: the error returns to zero
    assert abs(with_rc[-1]) < 1e-3 * abs(without[-1])
    assert np.max(np.abs(with_rc)) < np.max(np.abs(without))


# ---- (d) the closed loop ---------------------------------------------------------------------------------

@pytest.mark.parametrize("scenario", ["paper-2014", "realistic"])
@pytest.mark.parametrize("arm", [True, False])
def test_locks_up_with_the_armed_hand_over_on_and_off(scenario, arm, energy_balance):
    sc = modeshift.load_scenario(scenario, {"supervisor.arm_lockup": arm})
    br = simulate_batch(ScenarioBatch.from_scenarios([sc]), NAME, energies=True)
    mt = {k: float(v[0]) for k, v in br.metrics.items()}
    ex = {k: float(v[0]) for k, v in br.extended.items()}
    assert br.status[0] == "ok"
    assert math.isfinite(mt["lock_time_s"]) and mt["lock_time_s"] < sc.sim.duration_s
    assert ex["clutch_against_slip"] == 0.0 and ex["bound_violations"] == 0.0 and ex["engine_stalled"] == 0.0
    assert np.all(br.omega_m_rad_s[-5:, 0] == br.omega_e_rad_s[-5:, 0])  # locked to the end
    assert int(Mode.SLIP) in set(br.mode[:, 0].astype(int))  # the law commanded mode 3
    if scenario == "paper-2014":
        assert mt["max_abs_jerk_m_s3"] < 10.0
        # energy: work of motor and engine = kinetic energy + viscous, road and friction losses, within 0.5 %
        work, stored_and_lost = energy_balance(sc, br)
        assert work > 100.0
        assert abs(work - stored_and_lost) <= 0.005 * work


def test_strategy_is_registered_with_its_gains():
    from modeshift.scenario.fields import SPECS
    spec = R.STRATEGY_SPECS[NAME]
    assert spec.law_name == "four_phase" and spec.limiter and NAME in R.LITERATURE_STRATEGIES
    for key in spec.tunable:
        assert key in SPECS and SPECS[key].unit and SPECS[key].why and SPECS[key].lo < SPECS[key].hi
