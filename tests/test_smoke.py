"""End-to-end smoke: both strategies run on the paper's scenario and lock up."""

import math

import modeshift


def test_both_strategies_lock_up_and_mpc_is_smoother():
    sc = modeshift.load_scenario("paper-2014")
    base = modeshift.simulate(sc, "baseline")
    mpc = modeshift.simulate(sc, "paper-mpc")
    assert base.status == "ok" and mpc.status == "ok"
    assert math.isfinite(base.metrics.lock_time_s) and math.isfinite(mpc.metrics.lock_time_s)
    # the paper's qualitative claims
    assert mpc.metrics.max_abs_jerk_m_s3 < base.metrics.max_abs_jerk_m_s3 / 10
    assert mpc.metrics.clutch_friction_work_J < base.metrics.clutch_friction_work_J / 10
    assert (mpc.metrics.accel_max_m_s2 - mpc.metrics.accel_min_m_s2) < (
        base.metrics.accel_max_m_s2 - base.metrics.accel_min_m_s2
    )


def test_compliant_shaft_vehicle_speed_is_the_wheel_speed():
    sc = modeshift.load_scenario("realistic-compliant")
    swing = {}
    for controller in ("baseline", "offset-free-mpc"):
        res = modeshift.simulate(sc, controller)
        tr = res.trajectory
        rigid_v = tr.omega_m_rad_s * sc.vehicle.wheel_radius_m / sc.driveline.gear_ratio
        swing[controller] = (tr.v_m_s - rigid_v).abs().max()
        # the jerk is the vehicle's, not the light motor shaft's oscillation
        assert res.metrics.max_abs_jerk_m_s3 < 100
    # the shaft twists: the wheel is not the motor divided by i ...
    assert swing["baseline"] > 1e-3
    # ... and the baseline's harsh lock-up excites the shuffle mode far more than the MPC
    assert swing["offset-free-mpc"] < swing["baseline"] / 2


def test_without_the_armed_hand_over_the_paper_mpc_cannot_hold_the_lock():
    # the MPC's clutch torque at synchronisation (a few N m) is far below the torque needed to
    # hold the lock (the engine's surplus), so the physical clutch lets the slip reverse
    sc = modeshift.load_scenario("paper-2014", {"supervisor.arm_lockup": False})
    res = modeshift.simulate(sc, "paper-mpc")
    assert res.status == "no_lockup"
    slip = (res.trajectory.omega_e_rad_s - res.trajectory.omega_m_rad_s).to_numpy()
    assert slip.min() < 0 < slip.max()  # the engine overtook the motor
    # the baseline does not use it and is unchanged
    base = modeshift.load_scenario("paper-2014")
    assert modeshift.simulate(sc, "baseline").metrics == modeshift.simulate(base, "baseline").metrics


def test_armed_lock_up_fires_with_an_open_clutch():
    # a mode-3 command with zero clutch torque (e.g. the constrained MPC at its T_c <= 0 bound) leaves the
    # clutch open; the armed synchronisation trigger must still lock it when the speeds meet
    import numpy as np

    from modeshift.plant import Plant
    from modeshift.scenario import ScenarioBatch
    from modeshift.signals import ClutchPhase

    OPEN, LOCKED = ClutchPhase.OPEN, ClutchPhase.LOCKED

    sc = modeshift.load_scenario("paper-2014")
    cap = sc.clutch.mu_s * sc.clutch.F_c_max_N * sc.clutch.R_c_m
    phases = {}
    for armed in (False, True):
        p = Plant(ScenarioBatch.from_scenarios([sc]))
        p.reset()
        p.state["omega_e_rad_s"] = p.state["omega_m_rad_s"] - 0.5  # engine 0.5 rad/s below the motor
        one = np.ones(1)
        lockup = (40.0 * one, -cap * one, 30.0 * one) if armed else None
        t_lock = np.nan
        for _ in range(5):
            info = p.hold(60.0 * one, 0.0 * one, 30.0 * one, np.array([True]), lockup)
            if np.isfinite(info.t_lock_s[0]):
                t_lock = info.t_lock_s[0]
                break  # (the supervisor clamps the clutch from the next sample on)
        truth = p.true
        phases[armed] = (int(truth.phase[0]), t_lock, truth.omega_e_rad_s[0] - truth.omega_m_rad_s[0])
    assert phases[True][0] == LOCKED and 0.0 < phases[True][1] < 0.01 and phases[True][2] == 0.0
    assert phases[False][0] == OPEN and phases[False][2] > 0.0  # unarmed, the engine overtakes
    # and the closed loop: the constrained MPC locks up with a small trigger, like the paper MPC
    tight = modeshift.load_scenario("paper-2014", {"supervisor.epsilon_rad_s": 2.0})
    assert modeshift.simulate(tight, "constrained-mpc").status == "ok"
