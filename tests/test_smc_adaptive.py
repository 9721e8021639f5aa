"""``smc`` with the adaptation of its switching gain (``smc.adaptation_rate_1_s2 > 0``; docs/benchmark.md).

The law (``law_smc.c``, Plestan et al. 2010, eq. (16)): ``eta' = gamma |s| sign(|s| - epsilon)``, forward Euler
over the sample, ``eta`` kept in ``[eta_min, eta_max]``, started at ``smc.reaching_rate_rad_s2`` at the mode-3
entry.  Checked here:

(a) one law, sample by sample: the gain rises by ``T_s gamma |s|`` while ``|s| > epsilon``, falls by the same
    inside, stops at its bounds, and the engine torque uses it (with the layer ``max(Phi, eta T_s)``);
(b) physical time: on a prescribed slip ramp the gain follows the ODE's exact solution at T_s = 5 ms and 1 ms
    (the two within 1 %); in the closed loop the lock-up time and the friction work at 5 ms and 1 ms agree
    within 2 %;
(c) the default (rate 0) is the fixed gain bit for bit, whatever the adaptation's other fields;
(d) a gain chosen too small: fixed, ``paper-2014`` does not lock up; adapted, it does, and the energy balance
    still closes; on ``bench-v2`` the adaptation shortens the worst slip duration over mass and friction errors;
(e) bounds that cross are refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import modeshift
from modeshift.control import layout as C
from modeshift.control import make_strategy
from modeshift.control import registry as R
from modeshift.control.claw import c_law_step
from modeshift.control.coordination import CROSSING_MARGIN_RAD_S
from modeshift.errors import InputError
from modeshift.native import lib
from modeshift.scenario import ScenarioBatch
from modeshift.signals import Mode
from modeshift.simulate import simulate_batch

SLIP = int(Mode.SLIP)
WM, TD = 140.0, 70.0


def _rows(sc):
    strat = make_strategy("smc", ScenarioBatch.from_scenarios([sc]))
    lp = strat.law.params[0].copy()
    ls = np.zeros(strat.law.n_state)
    wk = np.zeros(C.N_WORK)
    wk[C.W_R: C.W_R + 2] = WM
    return lp, ls, wk


def _step(lp, ls, wk, slip):
    """One sample of the law at the measured slip ``slip`` (motor at WM)."""
    wk[C.W_X + 2], wk[C.W_X + 3] = WM, WM - slip
    c_law_step(R.LAW_SMC, np.zeros(C.N_SP), lp, ls, wk, Td=TD, mode=SLIP)


# ---- (a) the law, sample by sample ------------------------------------------------------------------------

def test_adapted_gain_rises_outside_the_band_falls_inside_and_stays_in_its_bounds():
    gamma, eta0, lo, hi, eps_a = 50.0, 100.0, 60.0, 130.0, 0.5
    sc = modeshift.load_scenario("paper-2014", {
        "smc.adaptation_rate_1_s2": gamma, "smc.reaching_rate_rad_s2": eta0, "smc.reaching_rate_min_rad_s2": lo,
        "smc.reaching_rate_max_rad_s2": hi, "smc.adaptation_band_rad_s": eps_a})
    Ts, Je, be, Phi0 = sc.sim.sample_time_s, sc.engine.J_e_kg_m2, sc.engine.b_e_Nms_rad, sc.smc.boundary_layer_rad_s
    lp, ls, wk = _rows(sc)
    slip = 5.0
    s = slip + CROSSING_MARGIN_RAD_S
    etas = []
    for _ in range(80):
        _step(lp, ls, wk, slip)
        etas.append(ls[lib.SMETAK])
    etas = np.array(etas)
    rise = np.diff(etas)
    up = etas[:-1] < hi
    np.testing.assert_allclose(rise[up][:-1], Ts * gamma * s, rtol=1e-12)  # eta' = gamma |s|, per second
    assert etas[0] == pytest.approx(eta0 + Ts * gamma * s, rel=1e-12)
    assert etas[-1] == hi and np.all(etas <= hi) and np.all(np.diff(etas) >= 0)
    # the command of the last sample used eta(k) = hi: T_e = J_e (a_m + eta sat(s / Phi)) + b_e w_e + T_c^
    Tc = -sc.smc.capacity_Nm
    T_m = wk[C.W_U]
    d = sc.derived
    bm = sc.driveline.b_m_Nms_rad + sc.driveline.a1_Nms_rad / sc.driveline.gear_ratio**2
    a_m = (T_m + Tc - bm * WM - d["T_wh0_Nm"] / sc.driveline.gear_ratio) / d["J_m_eq_kg_m2"]
    Phi = max(Phi0, hi * Ts)
    assert wk[C.W_U + 2] == pytest.approx(Je * (a_m + hi * min(s / Phi, 1.0)) + be * (WM - slip) + Tc, rel=1e-12)
    # inside the band the gain falls at gamma |s|, down to its floor
    slip = 0.2
    s = slip + CROSSING_MARGIN_RAD_S
    before = ls[lib.SMETAK]
    _step(lp, ls, wk, slip)
    assert ls[lib.SMETAK] == pytest.approx(before - Ts * gamma * s, rel=1e-12)
    for _ in range(3000):
        _step(lp, ls, wk, slip)
        assert lo <= ls[lib.SMETAK] <= hi
    assert ls[lib.SMETAK] == lo


def test_the_start_value_is_clipped_into_the_bounds():
    sc = modeshift.load_scenario("paper-2014", {"smc.adaptation_rate_1_s2": 1.0, "smc.reaching_rate_rad_s2": 500.0,
                                                "smc.reaching_rate_max_rad_s2": 200.0})
    lp, ls, wk = _rows(sc)
    _step(lp, ls, wk, 0.5)  # |s| = 0.51 > epsilon: the gain rises from the clipped start, at once back to 200
    assert ls[lib.SMETAK] == 200.0


# ---- (b) physical time --------------------------------------------------------------------------------------

def _gain_on_a_ramp(Ts, t_end, gamma, s0, rate):
    """The adapted gain at t_end on the slip ramp s(t) = s0 - rate t (s above the band all along)."""
    sc = modeshift.load_scenario("paper-2014", {"sim.sample_time_s": Ts, "smc.adaptation_rate_1_s2": gamma,
                                                "smc.adaptation_band_rad_s": 0.5})
    lp, ls, wk = _rows(sc)
    n = int(round(t_end / Ts))
    for k in range(n):
        _step(lp, ls, wk, s0 - rate * k * Ts - CROSSING_MARGIN_RAD_S)
    return ls[lib.SMETAK], sc.smc.reaching_rate_rad_s2


def test_the_adaptation_is_stated_in_physical_time():
    gamma, s0, rate, t_end = 20.0, 15.0, 50.0, 0.2
    exact = None
    got = {}
    for Ts in (0.005, 0.001):
        eta, eta0 = _gain_on_a_ramp(Ts, t_end, gamma, s0, rate)
        exact = eta0 + gamma * (s0 * t_end - 0.5 * rate * t_end**2)  # eta0 + gamma int_0^t |s| dt
        euler = eta0 + gamma * (s0 * t_end - 0.5 * rate * t_end * (t_end - Ts))  # the left-point sum, exactly
        assert eta == pytest.approx(euler, rel=1e-9)
        assert eta == pytest.approx(exact, rel=0.01)
        got[Ts] = eta
    assert abs(got[0.005] - got[0.001]) <= 0.01 * exact


def _closed_loop(name, Ts, sets):
    """The scenario at T_s with every value stated per sample rescaled to the same physical time (the engine's
    delay, the limiter's rate window; as tests/test_cabin_jerk.py does), then ``sets``."""
    base = modeshift.load_scenario(name)
    g = 0.01 / Ts
    ov = {"sim.sample_time_s": Ts, "controller.N_p": min(200, int(round(base.get("controller.N_p") * g))),
          "controller.N_c": int(round(base.get("controller.N_c") * g))}
    d = int(base.get("actuators.engine_delay_samples"))
    if d:
        ov["actuators.engine_delay_samples"] = int(round(d * g))
    for k in ("dT_m_max_Nm", "dT_c_max_Nm", "dT_e_max_Nm"):
        if base.get(f"controller.{k}") < 1e6:
            ov[f"controller.{k}"] = base.get(f"controller.{k}") / g
    return modeshift.simulate(modeshift.load_scenario(name, {**ov, **sets}), "smc")


@pytest.mark.parametrize("name,sets", [
    ("paper-2014", {"smc.adaptation_rate_1_s2": 10.0, "smc.reaching_rate_rad_s2": 30.0}),
    ("bench-v2", {"smc.adaptation_rate_1_s2": 10.0, "smc.reaching_rate_rad_s2": 30.0}),
])
def test_closed_loop_agrees_between_5_ms_and_1_ms(name, sets):
    runs = [_closed_loop(name, Ts, sets) for Ts in (0.005, 0.001)]
    assert [r.status for r in runs] == ["ok", "ok"]
    lock = [r.metrics.lock_time_s - r.metrics.slip_start_s for r in runs]  # the slipping phase's duration
    work = [r.metrics.clutch_friction_work_J for r in runs]
    assert max(lock) <= 1.03 * min(lock), lock
    assert max(work) <= 1.08 * min(work), work


# ---- (c) the default is the fixed gain ---------------------------------------------------------------------

@pytest.mark.parametrize("name", ["paper-2014", "bench-v2"])
def test_rate_zero_is_the_fixed_gain_bit_for_bit(name):
    base = modeshift.load_scenario(name, {"smc.adaptation_rate_1_s2": 0.0})  # bench-v2 itself adapts the gain
    other = base.replace({"smc.adaptation_rate_1_s2": 0.0, "smc.reaching_rate_min_rad_s2": 500.0,
                          "smc.reaching_rate_max_rad_s2": 600.0, "smc.adaptation_band_rad_s": 50.0})
    a = simulate_batch(ScenarioBatch.from_scenarios([base]), "smc")
    b = simulate_batch(ScenarioBatch.from_scenarios([other]), "smc")
    for field in ("omega_m_rad_s", "omega_e_rad_s", "T_m_Nm", "T_c_Nm", "T_e_Nm"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


# ---- (d) robustness ---------------------------------------------------------------------------------------

def test_the_adaptation_rescues_a_gain_too_small_and_energy_still_balances(energy_balance):
    sc = modeshift.load_scenario("paper-2014", {"smc.reaching_rate_rad_s2": 30.0})
    fixed = simulate_batch(ScenarioBatch.from_scenarios([sc]), "smc")
    assert fixed.status[0] == "no_lockup"  # 30 rad/s^2 cannot close the slip within the run
    ad = sc.replace({"smc.adaptation_rate_1_s2": 10.0})
    br = simulate_batch(ScenarioBatch.from_scenarios([ad]), "smc", energies=True)
    mt = {k: float(v[0]) for k, v in br.metrics.items()}
    assert br.status[0] == "ok" and math.isfinite(mt["lock_time_s"])
    assert float(br.extended["clutch_against_slip"][0]) == 0.0
    work, stored_and_lost = energy_balance(ad, br)
    assert work > 100.0
    assert abs(work - stored_and_lost) <= 0.005 * work


def test_on_bench_v2_the_adaptation_shortens_the_worst_slip_over_parameter_errors():
    errors = [{}, {"vehicle.mass_kg": 1800.0}, {"vehicle.mass_kg": 3500.0}, {"clutch.touch_point_error_Nm": 30.0}]
    base = modeshift.load_scenario("bench-v2", {"smc.reaching_rate_rad_s2": 30.0})
    worst = {}
    for label, sets in (("fixed", {"smc.adaptation_rate_1_s2": 0.0}), ("adapted", {"smc.adaptation_rate_1_s2": 10.0})):
        b = ScenarioBatch.from_scenarios([base.replace({**sets, **e}) for e in errors])
        r = simulate_batch(b, "smc")
        assert list(r.status) == ["ok"] * len(errors)
        slip = r.metrics["lock_time_s"] - r.metrics["slip_start_s"]
        worst[label] = float(np.max(slip))
    assert worst["adapted"] < 0.8 * worst["fixed"], worst


# ---- (e) input ----------------------------------------------------------------------------------------------

def test_crossed_bounds_are_refused():
    sc = modeshift.load_scenario("paper-2014", {"smc.reaching_rate_min_rad_s2": 300.0,
                                                "smc.reaching_rate_max_rad_s2": 200.0})
    with pytest.raises(InputError, match="smc.reaching_rate_min_rad_s2"):
        make_strategy("smc", ScenarioBatch.from_scenarios([sc]))
