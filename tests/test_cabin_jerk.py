"""The cabin jerk ``cabin_jerk_max_m_s3``: the plant's exact acceleration at a fixed accelerometer rate, W_d
filtered, differentiated from the filter's state; independent of the accelerometer rate and converging as the
controller's sample time shrinks (:mod:`modeshift.metrics.cabin`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modeshift
from modeshift.errors import InputError, ScenarioError
from modeshift.metrics.cabin import cabin_filter, wd_state_space
from modeshift.metrics.iso2631 import wd_analog
from modeshift.native import ffi, lib
from modeshift.plant import layout as PL
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import simulate_metrics
from modeshift.simulate.cabin import cabin_jerk_recomputed

RATES_HZ = (1000.0, 2000.0, 5000.0, 10000.0)
SAMPLE_TIMES_S = (0.01, 0.005, 0.002, 0.001)


def _ptr(a, ctype):
    return ffi.cast(ctype, a.ctypes.data)


def _plant(scenario, rate_hz):
    b = ScenarioBatch.from_scenarios([scenario])
    P = PL.plant_parameters(b)
    P["acc_period_s"] = 1.0 / rate_hz
    S = np.zeros(1, PL.STATE_DTYPE)
    OUT = np.zeros(1, PL.OUT_DTYPE)
    lib.ms_plant_reset(_ptr(P, "ms_plant_params *"), _ptr(S, "ms_plant_state *"))
    return b, P, S, OUT


def _step(P, S, OUT, T_m, T_c, T_e, eng, h):
    lib.ms_plant_step(_ptr(P, "ms_plant_params *"), _ptr(S, "ms_plant_state *"), T_m, T_c, T_e, eng, math.nan,
                      math.nan, math.nan, h, 0, _ptr(OUT, "ms_plant_out *"))
    n = int(OUT["n_acc"][0])
    t = OUT["acc_t0_s"][0] + np.arange(n) * OUT["acc_dt_s"][0]
    return t, OUT["acc_m_s2"][0, :n].copy()


def test_rigid_plant_acceleration_is_the_closed_form_solution():
    """Clutch open, constant motor torque: J w' = T_m - L0 - c w, so a(t) = (R/i) g exp(-c t / J),
    g = (T_m - L0 - c w0) / J, at every accelerometer instant of several samples (and no instant twice)."""
    sc = modeshift.load_scenario("paper-2014")
    b, P, S, OUT = _plant(sc, 3000.0)
    J, c, L0 = P["J_m_eq_kg_m2"][0], P["c_lin_Nms_rad"][0] + P["b_m_Nms_rad"][0], P["L0_Nm"][0]
    assert P["k2_Nms2_rad2"][0] == 0.0  # the paper's linear road load: the solution is exact
    w0 = S["omega_m_rad_s"][0]
    T_m, h = 60.0, 0.01
    ts, accs = [], []
    for _ in range(7):
        t, a = _step(P, S, OUT, T_m, 0.0, 0.0, 0, h)
        ts.append(t)
        accs.append(a)
    t = np.concatenate(ts)
    a = np.concatenate(accs)
    np.testing.assert_allclose(np.diff(t), 1 / 3000.0, rtol=1e-9)
    assert t[0] == 0.0 and t.size == 210  # 7 samples of 10 ms at 3 kHz: 0 .. 69.67 ms, each instant once
    g = (T_m - L0 - c * w0) / J
    exact = P["wheel_radius_m"][0] / P["gear_ratio"][0] * g * np.exp(-c * t / J)
    np.testing.assert_allclose(a, exact, rtol=1e-12, atol=0)


def test_compliant_plant_acceleration_integrates_to_the_speed_change():
    """Compliant half-shaft (a shuffle oscillation): Simpson's rule over the 10 kHz accelerometer samples of
    the exact solution gives the wheel speed change of each 10 ms sample to 1e-9 of the oscillation."""
    sc = modeshift.load_scenario("realistic-compliant", {"sim.accelerometer_rate_Hz": 10000.0})
    b, P, S, OUT = _plant(sc, 10000.0)
    R = P["wheel_radius_m"][0]
    h = 0.01
    swing = 0.0
    for k in range(30):
        v0 = S["omega_wheel_rad_s"][0] * R
        T_m = 80.0 if k < 10 else 20.0  # a torque step excites the shuffle mode
        t, a = _step(P, S, OUT, T_m, 0.0, 0.0, 0, h)
        # the end of the sample from the next sample's first instant (the solution is continuous in a)
        v1 = S["omega_wheel_rad_s"][0] * R
        assert t.size == 100
        state = S.copy()
        out = OUT.copy()
        _, a_next = _step(P, state, out, T_m, 0.0, 0.0, 0, h)
        y = np.append(a, a_next[0])
        dv = (h / 300.0) * (y[0] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum() + y[-1])
        swing = max(swing, float(np.ptp(a)))
        assert dv == pytest.approx(v1 - v0, abs=1e-9 * max(swing, 1.0) * h)
    assert swing > 0.1  # the oscillation is there


def test_filter_is_iso_2631_wd_and_its_jerk_of_a_step():
    """The 6-state realisation has the transfer function of iso2631's W_d, and the filter's jerk response
    to an acceleration step at 10 kHz is W_d's impulse response (scipy), peak within 0.2 %."""
    from scipy import signal

    A, B, C, D = wd_state_space()
    bn, an = signal.ss2tf(A, B, C, D)
    bw, aw = wd_analog()
    f = np.logspace(-1, 2.5, 40)
    _, h1 = signal.freqs(bn[0], an, worN=2 * np.pi * f)
    _, h2 = signal.freqs(bw, aw, worN=2 * np.pi * f)
    np.testing.assert_allclose(np.abs(h1), np.abs(h2), rtol=1e-8)
    t_imp = np.linspace(0, 0.5, 200001)
    _, y_imp = signal.impulse((bw, aw), T=t_imp)
    peak = np.abs(y_imp).max()
    for rate in (1000.0, 10000.0):
        flt = cabin_filter(rate)
        Phi, B0, B1, CA = flt[:36].reshape(6, 6), flt[36:42], flt[42:48], flt[48:54]
        x = np.zeros(6)
        u_prev, js = 0.0, []
        for q in range(int(0.5 * rate)):
            u = 1.0 if q > 0 else 0.0
            x = Phi @ x + B0 * u_prev + B1 * u
            u_prev = u
            js.append(CA @ x)
        assert max(np.abs(js)) == pytest.approx(peak, rel=2e-3 if rate == 1000.0 else 2e-4)


@pytest.mark.parametrize("name", ["paper-2014", "realistic-compliant"])
@pytest.mark.parametrize("controller", ["baseline", "paper-mpc"])
def test_recomputed_from_one_trajectory_at_1_to_10_kHz_agrees_within_1_percent(name, controller):
    b = ScenarioBatch.from_scenarios([modeshift.load_scenario(name)])
    r = modeshift.simulate_batch(b, controller)
    assert r.status == ["ok"]
    streamed = float(r.extended["cabin_jerk_max_m_s3"][0])
    assert cabin_jerk_recomputed(b, r, 1000.0) == streamed  # the run's own rate: the same number, bit for bit
    values = [cabin_jerk_recomputed(b, r, f) for f in RATES_HZ]
    assert max(values) <= 1.01 * min(values), values
    assert min(values) > 0.1


def test_recompute_refuses_a_rate_outside_1_to_10_kHz_and_a_foreign_record():
    b = ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014")])
    r = modeshift.simulate_batch(b, "baseline")
    with pytest.raises(InputError, match="sim.accelerometer_rate_Hz"):
        cabin_jerk_recomputed(b, r, 500.0)
    other = ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014", {"vehicle.mass_kg": 1800.0})])
    with pytest.raises(modeshift.SimulationError, match="departs"):
        cabin_jerk_recomputed(other, r, 1000.0)
    with pytest.raises(ScenarioError, match="sim.accelerometer_rate_Hz"):
        modeshift.load_scenario("paper-2014", {"sim.accelerometer_rate_Hz": 20000.0})


def _at_sample_time(name, Ts, controller, physical_mpc=False):
    """The scenario at T_s with every design value stated per sample rescaled to the same physical time."""
    base = modeshift.load_scenario(name)
    g = 0.01 / Ts
    ov = {"sim.sample_time_s": Ts, "controller.N_p": int(round(base.get("controller.N_p") * g)),
          "controller.N_c": int(round(base.get("controller.N_c") * g))}
    if ov["controller.N_p"] > 200 and "mpc" not in controller:  # a strategy without a horizon: any N_p
        ov["controller.N_p"], ov["controller.N_c"] = 200, min(ov["controller.N_c"], 200)
    d = int(base.get("actuators.engine_delay_samples"))
    if d:
        ov["actuators.engine_delay_samples"] = int(round(d * g))
    for k in ("dT_m_max_Nm", "dT_c_max_Nm", "dT_e_max_Nm"):  # the limiter's rate window, per sample
        if base.get(f"controller.{k}") < 1e6:
            ov[f"controller.{k}"] = base.get(f"controller.{k}") / g
    if physical_mpc:
        # sum_k (Delta u_k)^2 ~ T_s int (du/dt)^2 dt against sum_k e_k^2 ~ int e^2 dt / T_s: r_w ~ 1 / T_s^2
        for k in ("r_w1", "r_w2", "r_w3"):
            ov[f"controller.{k}"] = base.get(f"controller.{k}") * g * g
    return modeshift.load_scenario(name, ov)


def _cabin_and_fd(name, controller, physical_mpc=False):
    cab, fd = [], []
    for Ts in SAMPLE_TIMES_S:
        r = modeshift.simulate(_at_sample_time(name, Ts, controller, physical_mpc), controller)
        assert r.status == "ok", (Ts, r.status)
        cab.append(float(r.batch.extended["cabin_jerk_max_m_s3"][0]))
        fd.append(r.metrics.max_abs_jerk_m_s3)
    return cab, fd


@pytest.mark.parametrize("name,controller", [
    ("paper-2014", "baseline"), ("paper-2014", "sync-compensation"), ("paper-2014", "mrc"),
    ("paper-2014", "lurch-free"), ("realistic-compliant", "baseline"), ("realistic-compliant", "sync-compensation"),
])
def test_cabin_jerk_agrees_within_5_percent_between_sample_times(name, controller):
    """Strategies designed in physical time (rates in N m/s, times in s): the cabin jerk agrees within 5 %
    between T_s = 10, 5, 2 and 1 ms, where the paper's finite difference grows several-fold."""
    cab, fd = _cabin_and_fd(name, controller)
    assert max(cab) <= 1.05 * min(cab), cab
    if name == "paper-2014":
        assert max(fd) >= 2.0 * min(fd), fd  # on the rigid plant the finite difference measures T_s


def test_paper_mpc_in_physical_time_converges_as_the_sample_time_shrinks():
    """paper-mpc with its horizons (N_p, N_c) in seconds and its move weights in physical time
    (r_w ~ 1 / T_s^2): the cabin jerk converges (2 ms and 1 ms within 5 %, the differences shrinking)."""
    cab, _ = _cabin_and_fd("paper-2014", "paper-mpc", physical_mpc=True)
    d = np.abs(np.diff(cab))
    assert d[2] < d[0] and abs(cab[3] - cab[2]) <= 0.05 * cab[3], cab


@pytest.mark.parametrize("duration_s", [1.5, 120.0])
def test_scenarios_run_in_pairs_give_the_metrics_of_a_scenario_run_alone(duration_s):
    # a batch of two runs its scenarios as a pair, their cabin filters after both runs (csrc/loop/transition.c);
    # a batch of one runs it sample by sample.  At 120 s and 10 kHz the run's 1.2 million accelerometer samples
    # are more than a log keeps (MS_CABIN_LOG_MAX_VALUES, 2**20): its filter goes on sample by sample from there
    sc = modeshift.load_scenario("paper-2014", overrides={"sim.duration_s": duration_s,
                                                          "sim.accelerometer_rate_Hz": 10000.0})
    alone = simulate_metrics(ScenarioBatch.from_scenarios([sc]), "paper-mpc")
    pair = simulate_metrics(ScenarioBatch.from_scenarios([sc, sc]), "paper-mpc")
    assert duration_s < 100 or duration_s / sc.sim.sample_time_s * 100 > 2**20
    assert list(alone.status) == ["ok"] and list(pair.status) == ["ok", "ok"]
    for key, value in {**alone.metrics, **alone.extended}.items():
        a = np.asarray(value, dtype=float)
        for j in range(2):
            b = np.asarray({**pair.metrics, **pair.extended}[key], dtype=float)[j : j + 1]
            assert np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b)), key
    assert np.isfinite(alone.extended["cabin_jerk_max_m_s3"]).all()
