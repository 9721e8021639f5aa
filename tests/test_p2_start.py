"""``p2-start``: the coordinated engine start of a single-motor P2 hybrid (``control/p2_start.py``).

The closed loop locks up on ``paper-2014`` and ``realistic`` with the armed hand-over on and off, the energy
balance closes, the phases follow the law's rules (the clutch's torque rate in cranking and in the slipping
phase is the chosen rate, the soft start keeps the motor's compensation within its reserve, the dynamic start
runs from the demand threshold and synchronises sooner), and the generated C and the FMU reproduce it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import modeshift
from modeshift.control import make_strategy
from modeshift.control import registry as R
from modeshift.export.cbuild import CController, build_shared, find_compiler
from modeshift.export.codegen import generate_controller
from modeshift.export.verify import lockstep
from modeshift.scenario import ScenarioBatch
from modeshift.signals import Mode
from modeshift.simulate import simulate_batch, simulate_metrics

NAME = "p2-start"
SLIP, CRANK = int(Mode.SLIP), int(Mode.CRANK)
DYNAMIC = {"p2start.dynamic_demand_Nm": 0.0}  # every start is the dynamic start
# a start through the clutch from standstill; the engine then runs up on the supervisor's ramp: a longer horizon
CRANKING = {"engine.start_through_clutch": True, "sim.engine_idle_at_start": False, "sim.duration_s": 4.0}
needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler (cc/gcc) on this machine")


def _run(scenario: str, sets: dict | None = None, energies: bool = False):
    sc = modeshift.load_scenario(scenario, sets or {})
    return sc, simulate_batch(ScenarioBatch.from_scenarios([sc]), NAME, energies=energies)


def test_registered_with_its_section_and_gains():
    spec = R.STRATEGY_SPECS[NAME]
    assert spec.limiter and NAME in R.LITERATURE_STRATEGIES
    assert R.LAW_SPECS["p2_start"].section == "p2start"
    from modeshift.scenario.fields import SPECS
    for key in R.LAW_SPECS["p2_start"].field_keys():
        fs = SPECS[key]
        assert fs.unit and fs.why and fs.provenance and fs.lo is not None and fs.hi is not None
    assert set(spec.tunable) <= set(R.LAW_SPECS["p2_start"].field_keys())


@pytest.mark.parametrize("scenario", ["paper-2014", "realistic"])
@pytest.mark.parametrize("arm", [True, False])
@pytest.mark.parametrize("sets", [{}, DYNAMIC], ids=["soft", "dynamic"])
def test_locks_up_with_the_hand_over_armed_or_not(scenario, arm, sets):
    sc, br = _run(scenario, {"supervisor.arm_lockup": arm, **sets})
    mt = {k: float(v[0]) for k, v in br.metrics.items()}
    ex = {k: float(v[0]) for k, v in br.extended.items()}
    assert br.status[0] == "ok"
    assert math.isfinite(mt["lock_time_s"]) and mt["lock_time_s"] < sc.sim.duration_s
    assert ex["bound_violations"] == 0.0 and ex["clutch_against_slip"] == 0.0 and ex["engine_stalled"] == 0.0
    assert np.all(br.omega_m_rad_s[-5:, 0] == br.omega_e_rad_s[-5:, 0])  # locked to the end


@pytest.mark.parametrize("sets", [{}, DYNAMIC, CRANKING], ids=["soft", "dynamic", "cranking"])
def test_energy_balance_closes(sets, energy_balance):
    """Work of motor, engine and ISG = kinetic energy + viscous, road and friction losses, within 0.5 %."""
    sc, br = _run("paper-2014", sets, energies=True)
    assert br.status[0] == "ok"
    work, stored_and_lost = energy_balance(sc, br)
    assert work > 100.0
    assert abs(work - stored_and_lost) <= 0.005 * work


def _ramp_steps(T_c_cmd, mask):
    """The increments of the clutch command's magnitude over the samples of ``mask`` (from the first)."""
    c = np.abs(T_c_cmd[mask])
    return c, np.diff(np.concatenate([[0.0], c]))


def test_cranking_clutch_rises_at_the_chosen_rate_to_its_capacity():
    rate = 1500.0
    sc, br = _run("paper-2014", {**CRANKING, "p2start.crank_rate_Nm_s": rate, "p2start.motor_reserve_Nm": 50.0})
    assert br.status[0] == "ok"
    mode = br.mode[:, 0].astype(int)
    crank = mode == CRANK
    assert crank.sum() >= 3 and np.all(np.flatnonzero(crank) == np.arange(crank.sum()) + np.argmax(crank))
    c, steps = _ramp_steps(br.T_c_cmd_Nm[:, 0], crank)
    cap = min(sc.supervisor.crank_capacity_Nm, sc.p2start.motor_reserve_Nm)  # the soft start's reserve
    Ts = sc.sim.sample_time_s
    rising = c < cap - 1e-9
    np.testing.assert_allclose(steps[1:][rising[1:]], rate * Ts, rtol=1e-9)
    assert c[0] == 0.0 and c.max() == pytest.approx(cap, rel=1e-12)
    # the motor adds the clutch's torque to the demand (no clutch lag in paper-2014: the estimate is the command)
    np.testing.assert_allclose(br.T_m_Nm[crank, 0] - br.T_dem_Nm[crank, 0], c, rtol=1e-9, atol=1e-9)
    assert np.all(br.T_e_Nm[crank, 0] <= 0.0)  # the unfired engine: no torque of its own, its drag only
    # the dynamic start cranks up to the supervisor's cranking capacity, beyond the reserve
    _, br2 = _run("paper-2014", {**CRANKING, **DYNAMIC, "p2start.crank_rate_Nm_s": rate,
                                 "p2start.motor_reserve_Nm": 50.0})
    c2, _ = _ramp_steps(br2.T_c_cmd_Nm[:, 0], br2.mode[:, 0].astype(int) == CRANK)
    assert c2.max() > cap + 1.0


@pytest.mark.parametrize("sets", [{}, DYNAMIC], ids=["soft", "dynamic"])
def test_slipping_clutch_rises_at_the_starts_rate(sets):
    sc, br = _run("paper-2014", {**sets, "supervisor.arm_lockup": False})
    dyn = bool(sets)
    rate = sc.p2start.dynamic_clutch_rate_Nm_s if dyn else sc.p2start.soft_clutch_rate_Nm_s
    cap = sc.clutch.mu_s * sc.clutch.F_c_max_N * sc.clutch.R_c_m if dyn else sc.p2start.motor_reserve_Nm
    slip = br.mode[:, 0].astype(int) == SLIP
    c, steps = _ramp_steps(br.T_c_cmd_Nm[:, 0], slip)
    rising = c < min(cap, c.max()) - 1e-9
    rising[0] = False
    np.testing.assert_allclose(steps[rising], rate * sc.sim.sample_time_s, rtol=1e-9)
    assert c[0] == 0.0


def test_soft_start_keeps_the_motors_compensation_within_its_reserve():
    """In modes 3 and 5, T_m - T_dem (the motor's share for the start) stays within p2start.motor_reserve_Nm in the
    soft start; the dynamic start, with the same reserve, goes beyond it (so the check can fail)."""
    for base, reserve in (({}, 12.0), (CRANKING, 60.0)):  # cranking: a reserve above engine.crank_drag_Nm
        for sets, within in (({}, True), (DYNAMIC, False)):
            _, br = _run("paper-2014", {**base, **sets, "p2start.motor_reserve_Nm": reserve,
                                        "p2start.dynamic_clutch_rate_Nm_s": 400.0})
            m = br.mode[:, 0].astype(int)
            start = (m == SLIP) | (m == CRANK)
            extra = br.T_m_Nm[start, 0] - br.T_dem_Nm[start, 0]
            if within:
                assert br.status[0] == "ok" and extra.max() <= reserve + 1e-9
            else:
                assert extra.max() > reserve + 1.0


def test_the_demand_chooses_the_start_and_the_dynamic_start_synchronises_sooner():
    """At paper-2014's demand (50 N m at the start) the default threshold (100 N m) gives the soft start; a
    threshold below it the dynamic start, which synchronises sooner after the mode-3 entry and lands with a larger
    slip rate (its linear path) than the soft start's quadratic one."""
    out = {}
    for label, sets in (("soft", {}), ("dynamic", {"p2start.dynamic_demand_Nm": 40.0})):
        sc, br = _run("paper-2014", {**sets, "supervisor.arm_lockup": False})
        m = br.mode[:, 0].astype(int)
        k3, k4 = int(np.argmax(m == SLIP)), int(np.argmax(m == int(Mode.LOCKED)))
        eps = br.omega_m_rad_s[:, 0] - br.omega_e_rad_s[:, 0]
        out[label] = (k4 - k3, abs(eps[k4 - 1] - eps[k4 - 2]))
    Ts = sc.sim.sample_time_s
    assert out["soft"][0] * Ts == pytest.approx(sc.p2start.soft_sync_time_s, abs=3 * Ts)
    assert out["dynamic"][0] * Ts == pytest.approx(sc.p2start.dynamic_sync_time_s, abs=3 * Ts)
    assert out["dynamic"][0] < out["soft"][0]
    assert out["dynamic"][1] > 2 * out["soft"][1]  # the soft path lands with (nearly) zero slip rate


def test_no_lock_up_is_armed_through_lagging_actuators():
    real = make_strategy(NAME, ScenarioBatch.from_scenarios([modeshift.load_scenario("realistic")]))
    ideal = make_strategy(NAME, ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014")]))
    assert real.law.models_actuators and not ideal.law.models_actuators


@needs_cc
@pytest.mark.parametrize("scenario,sets", [("paper-2014", {}), ("realistic", {}), ("paper-2014", DYNAMIC)])
def test_generated_c_closes_the_loop_like_the_simulation(tmp_path, scenario, sets):
    sc = modeshift.load_scenario(scenario, sets)
    code = generate_controller(sc, NAME, "double", False)
    code.write(tmp_path)
    res = lockstep(sc, NAME, CController(code, build_shared(code, tmp_path)))
    assert res.max_relative_error() <= 1e-9
    np.testing.assert_array_equal(res.mode_deployed, res.mode_python)
    assert Mode.LOCKED in res.mode_deployed and Mode.SLIP in res.mode_deployed


@needs_cc
def test_fmu_reproduces_the_closed_loop(tmp_path):
    pytest.importorskip("fmpy")
    import importlib.util
    import sys
    from pathlib import Path

    from modeshift.export.fmu import build_fmu

    spec = importlib.util.spec_from_file_location("fmu_runner", Path(__file__).with_name("test_fmu.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("fmu_runner", mod)
    spec.loader.exec_module(mod)  # the fmpy runner of test_fmu.py
    FmuController = mod.FmuController

    sc = modeshift.load_scenario("realistic")
    b = build_fmu(sc, NAME, tmp_path)
    ctrl = FmuController(b.path)
    try:
        res = lockstep(sc, NAME, ctrl)
        assert res.max_relative_error() <= 1e-9
        batch = ScenarioBatch.from_scenarios([sc])
        ref = simulate_metrics(batch, NAME)
        got = simulate_metrics(batch, strategy=ctrl)
    finally:
        ctrl.close()
    assert got.status == ref.status == ["ok"]
    for k, v in ref.metrics.items():
        np.testing.assert_allclose(got.metrics[k], v, rtol=1e-9, atol=1e-12, err_msg=k)
