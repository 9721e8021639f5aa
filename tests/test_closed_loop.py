"""The compiled closed loop: one loop for every strategy, compiled or written in Python, metrics streamed.

* every built-in strategy gives identical trajectories run in the C loop and stepped from Python (the C
  loop's sample functions, the strategy called once per sample);
* the metrics accumulated sample by sample inside the loop are bit-identical to the reference computation
  from whole trajectories (Table 1 metrics and the comfort metrics), for every built-in strategy on
  ``paper-2014`` and ``realistic``;
* batch composition does not change a scenario's result.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import modeshift
from modeshift.control import make_strategy
from modeshift.control.registry import LITERATURE_STRATEGIES
from modeshift.metrics import METRIC_KEYS, compute_metrics, extended_metrics
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import simulate_batch, simulate_metrics

PAPER_STRATEGIES = ("baseline", "paper-mpc", "constrained-mpc", "offset-free-mpc")
LITERATURE = LITERATURE_STRATEGIES  # every literature law the registry holds
STRATEGIES = PAPER_STRATEGIES + LITERATURE
ARRAYS = ("mode", "phase", "omega_m_rad_s", "omega_e_rad_s", "omega_ref_rad_s", "T_dem_Nm", "T_m_Nm", "T_c_cmd_Nm",
          "T_c_Nm", "T_e_Nm", "t_lock_in_sample_s", "W_fric_J", "v_m_s")


def _batch(name: str) -> ScenarioBatch:
    sc = modeshift.load_scenario(name)
    m = sc.vehicle.mass_kg
    return ScenarioBatch.broadcast(sc, {"vehicle.mass_kg": np.array([m, 1.15 * m]),
                                        "road.grade_deg": np.array([0.0, 2.0])})[0]


@pytest.fixture(scope="module", params=["paper-2014", "realistic"])
def scenario_batch(request):
    return _batch(request.param)


@pytest.mark.parametrize("name", STRATEGIES)
def test_compiled_and_python_stepped_strategies_give_identical_trajectories(scenario_batch, name,
                                                                            recording_strategy):
    b = scenario_batch
    compiled = simulate_batch(b, name)
    stepped = simulate_batch(b, name, strategy=recording_strategy(make_strategy(name, b)))
    assert stepped.status == compiled.status
    for key in ARRAYS:
        np.testing.assert_array_equal(getattr(stepped, key), getattr(compiled, key), err_msg=key)
    for k in METRIC_KEYS:
        np.testing.assert_array_equal(stepped.metrics[k], compiled.metrics[k], err_msg=k)


@pytest.mark.parametrize("name", STRATEGIES)
def test_streamed_metrics_are_bit_identical_to_the_reference(scenario_batch, name):
    b = scenario_batch
    br = simulate_batch(b, name)
    a = br.a_m_s2
    Ts = float(br.t_s[1] - br.t_s[0])
    ref = compute_metrics(t_s=br.t_s, Ts=Ts, mode=br.mode, phase=br.phase, t_lock_in_sample=br.t_lock_in_sample_s,
                          a=a, jerk=br.jerk_m_s3, W_fric=br.W_fric_J)
    for k in METRIC_KEYS:
        np.testing.assert_array_equal(br.metrics[k], ref[k], err_msg=k)
    ext = extended_metrics(t_s=br.t_s, Ts=Ts, mode=br.mode, a=a, T_dem=br.T_dem_Nm, T_m=br.T_m_Nm, T_c=br.T_c_Nm,
                           lock_time_s=br.metrics["lock_time_s"])
    for k, v in ext.items():
        np.testing.assert_array_equal(br.extended[k], v, err_msg=k)
    # the metrics-only run (no trajectories, no energy quadrature) streams the very same numbers
    mr = simulate_metrics(b, name)
    assert mr.status == br.status
    for k in METRIC_KEYS:
        np.testing.assert_array_equal(mr.metrics[k], br.metrics[k], err_msg=k)
    for k in br.extended:
        np.testing.assert_array_equal(mr.extended[k], br.extended[k], err_msg=k)


def test_a_scenario_does_not_depend_on_its_batch():
    b = _batch("realistic")
    both = simulate_metrics(b, "offset-free-mpc")
    for j in range(b.size):
        one = ScenarioBatch({k: v[j: j + 1] for k, v in b.values.items()}, b.structural, b.names[j: j + 1])
        alone = simulate_metrics(one, "offset-free-mpc")
        for k in METRIC_KEYS:
            np.testing.assert_array_equal(alone.metrics[k][0], both.metrics[k][j])


@pytest.mark.parametrize("name", ["paper-mpc", "baseline", "offset-free-mpc"])
def test_a_planned_run_is_the_run_of_its_strategy_bit_for_bit(name):
    """A small batch of a kept design runs from its planned block (``native_loop.RunPlan``): every recorded row,
    energy, metric and status is that of the same strategy passed in (run from its own arrays), run after run,
    and two runs' results share no memory."""
    sc = modeshift.load_scenario("paper-2014").replace({"sensors.noise_std_rad_s": 0.5})  # the seed shows
    b = ScenarioBatch.broadcast(sc, {"vehicle.mass_kg": np.array([1.0, 1.15]) * sc.vehicle.mass_kg})[0]
    for energies, seed in ((False, None), (True, 7)):
        runs = [simulate_batch(b, name, energies=energies, seed=seed) for _ in range(2)]
        ref = simulate_batch(b, strategy=make_strategy(name, b), energies=energies, seed=seed)
        for r in runs:
            assert r.status == ref.status
            np.testing.assert_array_equal(r._rec, ref._rec)
            np.testing.assert_array_equal(r._rec1, ref._rec1)
            for k in METRIC_KEYS:
                np.testing.assert_array_equal(r.metrics[k], ref.metrics[k], err_msg=k)
            for k in ref.extended:
                np.testing.assert_array_equal(r.extended[k], ref.extended[k], err_msg=k)
        assert not np.shares_memory(runs[0]._rec, runs[1]._rec)
        runs[0]._rec[:] = 0.0  # a result written to leaves the next run's start as it was
        np.testing.assert_array_equal(simulate_batch(b, name, energies=energies, seed=seed)._rec, ref._rec)
    m, ref_m = simulate_metrics(b, name), simulate_metrics(b, strategy=make_strategy(name, b))
    assert m.status == ref_m.status
    for k in METRIC_KEYS:
        np.testing.assert_array_equal(m.metrics[k], ref_m.metrics[k], err_msg=k)


def test_parallel_and_serial_loops_agree():
    """A batch large enough to be spread over the cores gives what one core gives."""
    import sys

    sim = sys.modules["modeshift.simulate"]
    sc = modeshift.load_scenario("paper-2014")
    b = ScenarioBatch.broadcast(sc, {"vehicle.mass_kg": np.linspace(1800, 2800, 2 * sim.PARALLEL_MIN_BATCH)})[0]
    par = simulate_metrics(b, "paper-mpc")
    old = sim.PARALLEL_MIN_BATCH
    try:
        sim.PARALLEL_MIN_BATCH = 10**9
        ser = simulate_metrics(b, "paper-mpc")
    finally:
        sim.PARALLEL_MIN_BATCH = old
    for k in METRIC_KEYS:
        np.testing.assert_array_equal(par.metrics[k], ser.metrics[k])


def test_plant_follows_the_reset_step_contract():
    from modeshift.plant import Plant
    from modeshift.signals import Command

    b = ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014")] * 2)
    p = Plant(b)
    obs = p.reset(seed=3)
    assert obs.t_s == 0.0 and obs.info is None and not obs.terminated.any()
    one = np.ones(2)
    obs1 = p.step(Command(60 * one, -10 * one, 30 * one, one > 0, 3 * one, np.nan * one))
    assert obs1.t_s == pytest.approx(0.01) and obs1.info is not None and not obs1.terminated.any()
    assert np.all(obs1.omega_m_rad_s > obs.omega_m_rad_s)
    # a non-finite state ends the scenario it concerns, not the other
    bad = Command(np.array([np.inf, 60.0]), -10 * one, 30 * one, one > 0, 3 * one, np.nan * one)
    obs2 = p.step(bad)
    assert obs2.terminated.tolist() == [True, False]


def test_simulate_takes_a_seed():
    sc = modeshift.load_scenario("paper-2014", {"sensors.noise_std_rad_s": 0.2, "supervisor.lock_tol_rad_s": 1.0})
    a = modeshift.simulate(sc, "paper-mpc", seed=1).trajectory
    b = modeshift.simulate(sc, "paper-mpc", seed=1).trajectory
    c = modeshift.simulate(sc, "paper-mpc", seed=2).trajectory
    assert a.equals(b)
    assert not a["T_m_Nm"].equals(c["T_m_Nm"])


def test_runs_and_cycles_import_no_numba():
    """The closed loops are the core's C, compiled at install: ``import modeshift``, a built-in strategy's batch
    (split over the threads, and of one), a strategy written in Python, ``modeshift run`` and ``modeshift cycle``
    import neither numba nor llvmlite."""
    code = """
import sys
import numpy as np
import modeshift
assert 'numba' not in sys.modules and 'llvmlite' not in sys.modules, 'import modeshift'
from modeshift.control import make_strategy
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import simulate_batch, simulate_metrics
sc = modeshift.load_scenario('paper-2014')
b, _ = ScenarioBatch.broadcast(sc, {'vehicle.mass_kg': np.linspace(2000, 2600, 80)})
m = simulate_metrics(b, 'paper-mpc')
assert set(m.status) == {'ok'}, m.status
one = ScenarioBatch.from_scenarios([sc])

class Written:  # a strategy written in Python, wrapping a built-in one
    def __init__(self, inner):
        self.inner = inner
    def reset(self, seed=None):
        self.inner.reset(seed)
    def step(self, meas):
        return self.inner.step(meas)

r = simulate_batch(one, 'two-mpc', strategy=Written(make_strategy('two-mpc', one)))
assert r.status == ['ok'], r.status
from modeshift.cli import app
app(['run', '--format', 'json'], standalone_mode=False)
app(['cycle', '--cycle', 'synthetic', '--format', 'json'], standalone_mode=False)
print(sorted(n for n in sys.modules if n.split('.')[0] in ('numba', 'llvmlite')))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout + out.stderr


def test_a_constrained_mpc_run_and_its_qp_inspection_import_no_numba():
    """The constrained MPC's run solves its QPs from the C (its OSQP binding through cffi), for a batch split over
    the threads and a batch of one, and a sample's QP rebuilt for inspection is plain Python: neither imports numba
    or llvmlite."""
    code = ("import sys, numpy as np, modeshift; from modeshift.scenario import ScenarioBatch; "
            "from modeshift.simulate import simulate_metrics, simulate_batch; "
            "from modeshift.control import qp_native, make_strategy; "
            "sc = modeshift.load_scenario('paper-2014'); "
            "b, _ = ScenarioBatch.broadcast(sc, {'vehicle.mass_kg': np.linspace(2000, 2600, 64)}); "
            "m = simulate_metrics(b, 'constrained-mpc'); assert set(m.status) == {'ok'}, m.status; "
            "one = ScenarioBatch.from_scenarios([sc]); "
            "r = simulate_batch(one, 'constrained-mpc', energies=True); "
            "assert r.status == ['ok'], r.status; "
            "s = make_strategy('constrained-mpc', one); s.reset(); "
            "s.law.qp_state(0, np.array([1.0, 0.5, 200.0, 100.0])); "
            "print(sorted(n for n in sys.modules if n.split('.')[0] in ('numba', 'llvmlite')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_the_c_loop_checks_the_arrays_it_is_given():
    """The C loop indexes the batch's arrays by rows: an array it cannot index so is refused before any C runs."""
    from modeshift.simulate import loop, native_loop

    good = np.zeros((2, loop.N_INFO))
    for bad in (np.zeros((loop.N_INFO, 2)).T, np.zeros((2, loop.N_INFO), dtype=np.float32),
                np.zeros((2, loop.N_INFO + 1))):
        with pytest.raises(ValueError, match="C-contiguous"):
            native_loop._ptr("double", bad, np.float64, loop.N_INFO)
    ptr = native_loop._ptr("double", good, np.float64, loop.N_INFO)
    assert int(native_loop.ffi.cast("intptr_t", native_loop.ffi.cast("double *", ptr))) == good.ctypes.data


# gains of sync-compensation that synchronise on several times the engine's rated torque on paper-2014
OUTSIDE_ENVELOPE = {"sync.speed_bandwidth_rad_s": 26.7814, "sync.capacity_Nm": 0.0391811,
                    "sync.slip_band_rad_s": 4.28448}


@pytest.mark.parametrize(("case", "name", "values"), [
    ("paper-2014", "sync-compensation", OUTSIDE_ENVELOPE),
    ("paper-2014", "baseline", {}),
    ("realistic", "mrc", {}),
])
def test_envelope_violations_count_the_commands_outside_the_rated_envelope(recording_strategy, case, name, values):
    """The streamed count equals the count of the recorded commands outside the rated bounds at the speeds the
    strategy was given, whatever actuators.limits says."""
    from modeshift.control.limiter import actuator_bounds
    from modeshift.metrics.extended import samples_outside

    b = ScenarioBatch.from_scenarios([modeshift.load_scenario(case, values)])
    rec = recording_strategy(make_strategy(name, b))
    stepped = simulate_batch(b, name, strategy=rec)
    compiled = simulate_metrics(b, name)
    u, w, _ = rec.arrays()
    lo, hi = actuator_bounds(b, w[..., 0], w[..., 1], rated=True)
    ref = samples_outside(u, lo, hi)
    np.testing.assert_array_equal(stepped.extended["envelope_violations"], ref)
    np.testing.assert_array_equal(compiled.extended["envelope_violations"], ref)
    if case == "paper-2014" and values:
        assert not b["actuators.limits"] and ref[0] > 10 and stepped.extended["bound_violations"][0] == 0
        assert u[..., 2].max() > 2 * b["actuators.engine_T_peak_Nm"][0]  # the engine torque it asks for


def test_the_rated_envelope_is_the_enforced_bounds_with_the_limits_on():
    sc = modeshift.load_scenario("paper-2014")
    ideal = ScenarioBatch.from_scenarios([sc])
    limited = ScenarioBatch.from_scenarios([sc.replace({"actuators.limits": True})])
    wm, we = np.array([[50.0], [120.0], [300.0]]), np.array([[0.0], [90.0], [400.0]])
    from modeshift.control.limiter import actuator_bounds

    lo_r, hi_r = actuator_bounds(ideal, wm, we, rated=True)
    lo_l, hi_l = actuator_bounds(limited, wm, we, slipping=False)
    np.testing.assert_array_equal(lo_r, lo_l)
    np.testing.assert_array_equal(hi_r, hi_l)
    lo_i, hi_i = actuator_bounds(ideal, wm, we, slipping=False)
    assert np.all(hi_i[..., 2] > hi_r[..., 2]) and np.all(lo_i[..., 0] < lo_r[..., 0])  # ideal: unbounded
    assert hi_r[2, 0, 0] == pytest.approx(15000.0 / 300.0)  # the motor's power limit above its base speed


def _bounds_by_the_rules(sp, wm, we, limits, slipping):
    """The limiter's bounds written from its documented rules with :mod:`modeshift.physics` (Python)."""
    from modeshift import physics
    from modeshift.control import layout as C

    lo, hi = list(sp[C.SP_LO0:C.SP_LO0 + 3]), list(sp[C.SP_HI0:C.SP_HI0 + 3])
    if limits:
        lim = physics.motor_torque_limit_Nm(sp[C.SP_TM_MAX], sp[C.SP_PM_MAX], wm)
        lo[0], hi[0] = -lim, lim
        lo[2], hi[2] = sp[C.SP_TE_MIN], physics.engine_full_load_Nm(sp[C.SP_TE_PEAK], we) + sp[C.SP_T_ISG]
    if slipping and abs(we - wm) > sp[C.SP_DEADBAND]:
        if we - wm > 0.0:
            lo[1] = 0.0
        elif we - wm < 0.0:
            hi[1] = 0.0
    return [float(x) for x in lo], [float(x) for x in hi]


@pytest.mark.parametrize("case", ["paper-2014", "realistic"])
def test_the_c_loops_command_bounds_are_the_limiters_rules_bit_for_bit(case):
    """``ms_envelope_bounds`` (the C loop's command checks, and :func:`~modeshift.control.limiter.actuator_bounds`)
    gives the limiter's rules written in Python with :mod:`modeshift.physics` exactly -- the magnitude bounds (with
    the side-of-zero rule or without) and the rated envelope, at speeds across the map."""
    from modeshift.control import layout as C
    from modeshift.control.limiter import actuator_bounds, pack_bounds

    rng = np.random.default_rng(7)
    batch = ScenarioBatch.from_scenarios([modeshift.load_scenario(case)])
    sp = np.zeros((1, C.N_SP))
    pack_bounds(batch, sp)
    wm = np.concatenate([rng.uniform(-700.0, 700.0, 300), [0.0, 1e-12, -1e-12, 400.0]])
    we = np.concatenate([rng.uniform(-700.0, 700.0, 300), [0.0, 0.0, 1e-12, 400.0 + 1e-9]])
    for rated in (False, True):
        for slipping in ((False,) if rated else (False, True)):
            got_lo, got_hi = actuator_bounds(batch, wm[:, None], we[:, None], slipping, rated=rated)
            for i in range(wm.size):
                limits = rated or sp[0, C.SP_LIMITS] != 0.0
                want = _bounds_by_the_rules(sp[0], wm[i], we[i], limits, slipping and not rated)
                assert (got_lo[i, 0].tolist(), got_hi[i, 0].tolist()) == want, (i, rated)
