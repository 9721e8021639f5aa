"""Actuators and sensors of the plant: exactness, limits, delay, start, governor, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import modeshift
from modeshift import _core
from modeshift.physics import engine_full_load_Nm
from modeshift.plant import Plant, actuators_active
from modeshift.scenario import ScenarioBatch
from modeshift.signals import Command

H = 0.01


def _plant(**sets) -> tuple[Plant, ScenarioBatch]:
    sc = modeshift.load_scenario("paper-2014", sets)
    b = ScenarioBatch.from_scenarios([sc])
    p = Plant(b)
    p.reset()
    return p, b


def _a(x: float) -> np.ndarray:
    return np.array([x])


def _step(p: Plant, T_m: float, T_c: float, T_e: float, on: bool = True):
    """Hold one command; returns what happened inside the sample (StepInfo)."""
    obs = p.step(Command(_a(T_m), _a(T_c), _a(T_e), np.array([on]), _a(3), _a(np.nan)))
    return obs.info


def _x(p: Plant, field: str) -> float:
    """A true state of the first scenario (a field of the plant's state, :mod:`modeshift.plant.layout`)."""
    return float(p.state[field][0])


def test_paper_case_has_ideal_actuators_and_sensors():
    p, b = _plant()
    assert not actuators_active(b) and p.params["actuators"][0] == 0
    obs = p.reset()
    assert obs.omega_m_rad_s[0] == _x(p, "omega_m_rad_s") and obs.omega_e_rad_s[0] == _x(p, "omega_e_rad_s")


def test_engine_lag_held_mean_matches_continuous_integration():
    """Engine side alone (clutch open): J_e w' = y - b_e w, tau y' = u - y, u held per sample."""
    tau = 0.1
    p, b = _plant(**{"actuators.engine_lag_s": tau})
    Je, be = b.values["engine.J_e_kg_m2"][0], b.values["engine.b_e_Nms_rad"][0]
    w0 = _x(p, "omega_e_rad_s")
    cmds = [40.0] * 20 + [10.0] * 20
    w = [w0]
    for u in cmds:
        _step(p, 0.0, 0.0, u)
        w.append(_x(p, "omega_e_rad_s"))

    def rhs(t, s):
        u = cmds[min(int(t / H), len(cmds) - 1)]
        return [(s[1] - be * s[0]) / Je, (u - s[1]) / tau]

    ts = np.arange(len(cmds) + 1) * H
    sol = solve_ivp(rhs, (0, ts[-1]), [w0, 0.0], t_eval=ts, rtol=1e-10, atol=1e-10, max_step=H / 4)
    err = np.max(np.abs(np.array(w) - sol.y[0]))
    rise = np.max(sol.y[0]) - w0
    # holding the exact mean is exact up to O(b_e h / J_e) of the torque change within a sample
    assert err < 1e-4 * rise
    assert err > 0  # it is an approximation, and the test would see a wrong lag formula
    # the same commands without the lag miss the continuous solution by far more
    q, _ = _plant()
    ideal = [w0]
    for u in cmds:
        _step(q, 0.0, 0.0, u)
        ideal.append(_x(q, "omega_e_rad_s"))
    assert np.max(np.abs(np.array(ideal) - sol.y[0])) > 50 * err


def test_engine_delay_is_whole_samples():
    d = 3
    p, _ = _plant(**{"actuators.engine_delay_samples": d})
    applied = []
    for k in range(8):
        info = _step(p, 0.0, 0.0, 30.0 if k >= 2 else 0.0)
        applied.append(info.T_e_Nm[0])
    assert applied[: 2 + d] == [0.0] * (2 + d)
    assert applied[2 + d] == pytest.approx(30.0)


def test_motor_limit_with_constant_power_region():
    p, b = _plant(**{"actuators.limits": True, "actuators.motor_T_max_Nm": 100.0, "actuators.motor_P_max_W": 10000.0})
    w = _x(p, "omega_m_rad_s")  # 135 rad/s: above the base speed 100 rad/s
    info = _step(p, 500.0, 0.0, 0.0)
    assert info.T_m_Nm[0] == pytest.approx(10000.0 / w)
    info = _step(p, -500.0, 0.0, 0.0)
    assert info.T_m_Nm[0] < 0 and abs(info.T_m_Nm[0]) < 100.0


def test_engine_full_load_curve_caps_engine_torque():
    p, b = _plant(**{"actuators.limits": True})
    we = _x(p, "omega_e_rad_s")
    info = _step(p, 0.0, 0.0, 1000.0)
    cap = engine_full_load_Nm(b.values["actuators.engine_T_peak_Nm"][0], we) + b.values["actuators.isg_T_max_Nm"][0]
    assert info.T_e_Nm[0] == pytest.approx(cap)
    assert engine_full_load_Nm(140.0, 4000 * 2 * math.pi / 60) == pytest.approx(140.0)


def test_isg_start_from_standstill_is_torque_limited():
    T = 100.0
    p, b = _plant(**{"actuators.isg_start": True, "actuators.isg_T_max_Nm": T, "sim.engine_idle_at_start": False})
    assert _x(p, "omega_e_rad_s") == 0.0
    Je, be = b.values["engine.J_e_kg_m2"][0], b.values["engine.b_e_Nms_rad"][0]
    w_idle = b.derived["omega_idle_rad_s"][0]
    t = 0.0
    while _x(p, "omega_e_rad_s") < w_idle and t < 2.0:
        _step(p, 0.0, 0.0, 0.0)  # no engine torque asked: the ISG cranks
        t += H
    t_exact = -(Je / be) * math.log(1 - be * w_idle / T)  # J w' = T - b w from rest
    assert abs(t - t_exact) <= H + 1e-12
    # without the option the paper's start is instantaneous
    p2, _ = _plant(**{"sim.engine_idle_at_start": False})
    info = _step(p2, 0.0, 0.0, 0.0)
    assert _x(p2, "omega_e_rad_s") >= w_idle * 0.99
    # the energy of that start is booked (J'_e w_idle^2 / 2 from standstill)
    assert info.E_isg_J[0] == pytest.approx(0.5 * Je * w_idle**2)


@pytest.mark.parametrize("gain, stalls", [(0.0, True), (5.0, False)])
def test_idle_governor_keeps_the_engine_running(gain, stalls):
    p, _ = _plant(**{"actuators.idle_governor_Nms_rad": gain, "actuators.limits": True})
    for _ in range(200):  # the engine asked for its most negative torque, clutch open
        obs = p.step(Command(_a(0.0), _a(0.0), _a(-40.0), np.array([True]), _a(2), _a(np.nan)))
    assert bool(obs.extra["stalled"][0]) is stalls


def test_clutch_actuator_rate_limit_and_lag():
    rate = 50000.0
    p, b = _plant(**{"actuators.clutch_force_rate_N_s": rate, "actuators.clutch_lag_s": 0.05})
    k_F = b.values["clutch.mu_s"][0] * b.values["clutch.R_c_m"][0]
    caps = []
    for _ in range(5):
        _step(p, 0.0, -300.0, 0.0)
        caps.append(_x(p, "F_c_N") * k_F)
    steps = np.diff([0.0, *caps])
    assert np.all(steps <= k_F * rate * H + 1e-9) and np.all(steps > 0)


def test_sensors_noise_quantisation_reproducible():
    sets = {"sensors.noise_std_rad_s": 0.5, "sensors.resolution_rad_s": 0.1}
    p, b = _plant(**sets)

    def readings(seed):
        obs = p.reset(seed)
        out = []
        for _ in range(400):
            out.append(obs.omega_m_rad_s[0] - _x(p, "omega_m_rad_s"))
            obs = p.step(Command(_a(0.0), _a(0.0), _a(0.0), np.array([False]), _a(1), _a(np.nan)))
        return np.array(out)

    a, a2, c = readings(1), readings(1), readings(2)
    np.testing.assert_array_equal(a, a2)
    assert not np.array_equal(a, c)
    y = p.reset(1).omega_m_rad_s[0]
    assert abs(y / 0.1 - round(y / 0.1)) < 1e-9  # on the quantisation grid
    assert 0.4 < np.std(a) < 0.6


def test_counter_normal_is_standard_normal():
    x = np.array([_core.lib.ms_counter_normal(11, 0, k, 0) for k in range(4000)])
    assert abs(np.mean(x)) < 0.06 and abs(np.std(x) - 1) < 0.05


def _compliant_reference(b, w0, T_m, cap, T_e, t_end):
    """solve_ivp of the compliant driveline: slipping (engine slower) until the slip closes, then locked."""
    v, d = b.values, b.derived
    J1 = v["driveline.J_m_kg_m2"][0] + v["driveline.J_c_kg_m2"][0] + v["driveline.J_gb_kg_m2"][0]
    Je, Jw = v["engine.J_e_kg_m2"][0], v["vehicle.mass_kg"][0] * v["vehicle.wheel_radius_m"][0] ** 2
    bm, be, i = v["driveline.b_m_Nms_rad"][0], v["engine.b_e_Nms_rad"][0], v["driveline.gear_ratio"][0]
    k, dd = v["driveline.shaft_stiffness_Nm_rad"][0], v["driveline.shaft_damping_Nms_rad"][0]
    L0, a1 = d["T_wh0_Nm"][0], v["driveline.a1_Nms_rad"][0]

    def slip(t, s):
        wm, we, th, ww = s
        Ts = k * th + dd * (wm / i - ww)
        Tc = -cap  # engine slower: the clutch drags the motor side
        return [(T_m + Tc - bm * wm - Ts / i) / J1, (T_e - be * we - Tc) / Je, wm / i - ww, (Ts - L0 - a1 * ww) / Jw]

    def locked(t, s):
        w, th, ww = s
        Ts = k * th + dd * (w / i - ww)
        return [(T_m + T_e - (bm + be) * w - Ts / i) / (J1 + Je), w / i - ww, (Ts - L0 - a1 * ww) / Jw]

    def ev(t, s):
        return s[1] - s[0]

    ev.terminal = True
    s1 = solve_ivp(slip, (0, t_end), w0, events=ev, rtol=1e-11, atol=1e-11, max_step=1e-3)
    t_lock = s1.t_events[0][0]
    wm, _, th, ww = s1.y_events[0][0]
    s2 = solve_ivp(locked, (t_lock, t_end), [wm, th, ww], rtol=1e-11, atol=1e-11, max_step=1e-3)
    return t_lock, s2.y[:, -1]


def test_compliant_shaft_matches_solve_ivp_through_lock_up():
    sets = {"driveline.shaft_stiffness_Nm_rad": 12000.0, "driveline.shaft_damping_Nms_rad": 50.0}
    p, b = _plant(**sets)
    w0 = [_x(p, "omega_m_rad_s"), _x(p, "omega_e_rad_s"), _x(p, "twist_rad"), _x(p, "omega_wheel_rad_s")]
    T_m, cap, T_e, n = 60.0, 30.0, 40.0, 38  # locks at 0.349 s; the shuffle breaks it away at 0.43 s
    t_lock = np.nan
    for k in range(n):
        info = _step(p, T_m, -cap, T_e)
        if np.isfinite(info.t_lock_s[0]):
            t_lock = k * H + info.t_lock_s[0]
    ref_lock, ref_end = _compliant_reference(b, w0, T_m, cap, T_e, n * H)
    assert _x(p, "phase") == 2
    assert abs(t_lock - ref_lock) < 1e-8
    np.testing.assert_allclose([_x(p, "omega_m_rad_s"), _x(p, "twist_rad"), _x(p, "omega_wheel_rad_s")], ref_end,
                               rtol=1e-8, atol=1e-9)
    # the shaft oscillates: the motor speed is not the wheel speed times the gear ratio
    assert abs(_x(p, "omega_m_rad_s") - 5.0 * _x(p, "omega_wheel_rad_s")) > 1e-3


def test_compliant_batch_must_be_all_compliant_or_all_rigid():
    sc = modeshift.load_scenario("paper-2014")
    b = ScenarioBatch.from_scenarios([sc, sc.replace({"driveline.shaft_stiffness_Nm_rad": 1e4})])
    with pytest.raises(ValueError, match="shaft_stiffness"):
        Plant(b)
