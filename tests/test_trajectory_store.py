"""How a batched run keeps its trajectories (modeshift.simulate.store): a large batch's compact store reads back
bit for bit what the loop wrote, every column keeps its own derivation, and float32 is an explicit option."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import modeshift
from modeshift.control import make_strategy
from modeshift.errors import InputError
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import loop, simulate_batch, store
from modeshift.simulate.results import TRAJECTORY_COLUMNS

SIM = sys.modules["modeshift.simulate"]

PROPERTIES = ("mode", "phase", "omega_ref_rad_s", "T_dem_Nm", "T_m_Nm", "T_c_cmd_Nm", "T_c_Nm", "T_e_Nm",
              "t_lock_in_sample_s", "W_fric_J", "T_m_cmd_Nm", "T_e_cmd_Nm", "engine_on_cmd", "lockup_cmd_Nm",
              "omega_m_rad_s", "omega_e_rad_s", "v_m_s", "a_m_s2", "jerk_m_s3")


def _batch(name: str, n: int, overrides: dict | None = None) -> ScenarioBatch:
    sc = modeshift.load_scenario(name, overrides or {})
    return ScenarioBatch.broadcast(sc, {"vehicle.mass_kg": np.linspace(0.8, 1.3, n) * sc.vehicle.mass_kg})[0]


def _bits_equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.fixture(scope="module", params=[("paper-2014", "paper-mpc", False, None),
                                        ("realistic-compliant", "paper-mpc", True, None),
                                        ("paper-2014", "constrained-mpc", False, None),
                                        ("paper-2014", "constrained-mpc", False, {"controller.qp_solver": "daqp"})])
def runs(request):
    """A batch run with the compact store (in chunks of about 7 scenarios, each designed for itself; with DAQP the
    QPs solved in Python) and with the loop's table as it is (the whole batch designed at once)."""
    name, controller, energies, overrides = request.param
    if overrides:
        pytest.importorskip("daqp")
    b = _batch(name, store.COMPACT_MIN_BATCH + 6, overrides)
    mp = pytest.MonkeyPatch()
    mp.setattr(SIM, "CHUNK_SCENARIOS", 7)
    compact = simulate_batch(b, controller, energies=energies)
    mp.setattr(SIM, "COMPACT_MIN_BATCH", 10**9)
    dense = simulate_batch(b, controller, energies=energies)
    mp.undo()
    assert isinstance(compact._store, store.CompactStore) and isinstance(dense._store, store.DenseStore)
    return b, compact, dense, energies


def test_the_compact_store_reads_back_every_row_bit_for_bit(runs):
    _, compact, dense, energies = runs
    names = PROPERTIES + (("E_motor_J", "E_engine_J", "E_viscous_J", "E_road_J", "E_isg_J") if energies else ())
    for name in names:
        assert _bits_equal(getattr(compact, name), getattr(dense, name)), name
    assert _bits_equal(compact._rec, dense._rec) and _bits_equal(compact._rec1, dense._rec1)
    assert compact.status == dense.status and compact.controller == dense.controller
    assert all(_bits_equal(compact.metrics[k], dense.metrics[k]) for k in dense.metrics)
    assert all(_bits_equal(compact.extended[k], dense.extended[k]) for k in dense.extended)  # qp_fallbacks too
    for j in (0, 6, 7, compact.size - 1):  # chunk edges
        f, g = compact.trajectory(j), dense.trajectory(j)
        assert list(f.columns) == TRAJECTORY_COLUMNS and (f.dtypes == g.dtypes).all()
        assert all(_bits_equal(f[c].to_numpy(), g[c].to_numpy()) for c in TRAJECTORY_COLUMNS)
        assert compact.trajectory_csv(j) == dense.trajectory_csv(j)
    assert compact.trajectory_precision == dense.trajectory_precision == "float64"


def test_the_compact_store_holds_less_than_the_table(runs):
    _, compact, dense, energies = runs
    table = dense._store.rec.nbytes + dense._store.rec1.nbytes
    assert compact._store.nbytes < (0.65 if energies else 0.4) * table  # the energies are kept dense


def test_each_column_keeps_its_own_derivation(runs):
    """Columns the store predicts (time, demand, vehicle speed, lock-up instant) against their definitions."""
    b, compact, _, _ = runs
    Ts, N = float(b["sim.sample_time_s"]), compact.t_s.shape[0]
    t = np.arange(N) * Ts
    assert np.array_equal(compact.t_s, t)
    demand = np.minimum(b["driver.T_dem0_Nm"] + b["driver.demand_rate_Nm_s"] * t[:, None], b["driver.T_dem_max_Nm"])
    assert np.array_equal(compact.T_dem_Nm, demand)
    for j in (0, compact.size - 1):
        f = compact.trajectory(j)
        assert np.array_equal(f["t_s"].to_numpy(), t) and np.array_equal(f["T_dem_Nm"].to_numpy(), demand[:, j])
    v = compact.v_m_s
    if float(b["driveline.shaft_stiffness_Nm_rad"][0]) == 0.0:  # rigid: v = omega_m R / i
        ratio = b["vehicle.wheel_radius_m"] / b["driveline.gear_ratio"]
        assert np.array_equal(v, compact.omega_m_rad_s * ratio)
    assert np.array_equal(compact.a_m_s2, np.diff(v, axis=0) / Ts)
    # the lock-up instant: inside the sample, exactly where the clutch phase becomes locked
    tl, phase = compact.t_lock_in_sample_s, compact.phase
    locked = int(modeshift.signals.ClutchPhase.LOCKED)
    became = (phase == locked) & (np.vstack([np.full((1, phase.shape[1]), -1), phase[:-1]]) != locked)
    assert became.any() and np.array_equal(np.isfinite(tl), became)
    assert np.all((tl[became] >= 0.0) & (tl[became] <= Ts))
    # mode and clutch phase: integers of their enumerations, sample by sample
    assert compact.mode.dtype == np.int64 and set(np.unique(compact.mode)) <= {int(m) for m in modeshift.signals.Mode}


def test_a_chunk_whose_design_fails_raises_the_whole_batch_error(monkeypatch):
    sc = modeshift.load_scenario("paper-2014")
    delay = np.zeros(store.COMPACT_MIN_BATCH + 6)
    delay[40], delay[60] = 0.45, 0.5  # more than the 32 samples a controller keeps in flight
    b = ScenarioBatch.broadcast(sc, {"controller.delay_comp_s": delay})[0]
    with pytest.raises(InputError) as whole:
        simulate_batch(b, "paper-mpc")
    monkeypatch.setattr(SIM, "CHUNK_SCENARIOS", 7)
    with pytest.raises(InputError) as chunked:
        simulate_batch(b, "paper-mpc")
    assert str(chunked.value) == str(whole.value) and "got 0.45 s" in str(whole.value)
    assert chunked.value.field == whole.value.field == "controller.delay_comp_s"


def test_arbitrary_rows_round_trip_bit_for_bit():
    """Rows no prediction fits (random bits, NaN payloads, -0.0, NaN tails of a failed run), coded in uneven
    chunks, read back as written."""
    rng = np.random.default_rng(7)
    B, N, n_rec = 23, 40, loop.N_REC_ENERGY
    rec = rng.normal(size=(B, n_rec, N))
    rec1 = rng.normal(size=(B, loop.N_REC1, N + 1))
    rec[:, loop.R_MODE] = rng.integers(1, 5, size=(B, N))
    rec[3, :, 17:] = np.nan
    rec1[3, :, 18:] = np.nan
    rec[4, loop.R_TLOCK] = np.frombuffer(np.full(N, 0x7FF8_0000_DEAD_BEEF, np.uint64).tobytes())  # NaN payloads
    rec[5, loop.R_CTM] = rec[5, loop.R_TM]
    rec[6, loop.R_TC] = -0.0
    rec[6, loop.R_TCCMD] = 0.0
    drv = rng.normal(size=(B, loop.N_DRV))
    rec[7, loop.R_TDEM] = np.minimum(drv[7, 0] + drv[7, 1] * (np.arange(N) * 0.01), drv[7, 2])
    ratio = np.abs(rng.normal(size=B))
    ratio[8] = np.nan
    st = store.CompactStore(B, N, n_rec, 0.01)
    for j0, j1 in ((0, 1), (1, 9), (9, 23)):
        st.add(j0, rec[j0:j1].copy(), rec1[j0:j1].copy(), drv[j0:j1], ratio[j0:j1])
    st.finish()
    got, got1 = st.table()
    assert got.tobytes() == rec.tobytes() and got1.tobytes() == rec1.tobytes()
    for r in range(n_rec):
        assert st.row(r).tobytes() == np.ascontiguousarray(rec[:, r]).tobytes(), r
    for r in range(loop.N_REC1):
        assert st.row1(r).tobytes() == np.ascontiguousarray(rec1[:, r]).tobytes(), r
    for j in (0, 3, 22):
        a, a1 = st.scenario(j)
        assert a.tobytes() == rec[j].tobytes() and a1.tobytes() == rec1[j].tobytes()


def test_float32_is_an_option_that_rounds_each_value_and_keeps_the_rest():
    b = _batch("paper-2014", 5)
    exact = simulate_batch(b, "paper-mpc")
    f32 = simulate_batch(b, "paper-mpc", trajectory_precision="float32")
    assert exact.trajectory_precision == "float64" and f32.trajectory_precision == "float32"
    for name in PROPERTIES[:-2]:
        x, y = getattr(f32, name), getattr(exact, name)
        rounded = y.astype(np.float32).astype(y.dtype)
        assert x.dtype == y.dtype and np.array_equal(x, rounded, equal_nan=True), name
    assert np.array_equal(f32.mode, exact.mode) and np.array_equal(f32.phase, exact.phase)
    assert f32.status == exact.status
    assert all(np.array_equal(f32.metrics[k], exact.metrics[k], equal_nan=True) for k in exact.metrics)
    f, g = f32.trajectory(2), exact.trajectory(2)
    assert list(f.columns) == TRAJECTORY_COLUMNS and (f.dtypes == g.dtypes).all()
    assert np.allclose(f["T_m_Nm"], g["T_m_Nm"], rtol=1e-7, atol=0.0)
    assert not np.array_equal(f["omega_m_rad_s"], g["omega_m_rad_s"])  # really rounded


def test_float32_of_a_strategy_written_in_python_is_that_of_the_compiled_one(recording_strategy):
    # recording_strategy: the compiled strategy behind a plain Python object (stepped sample by sample from Python)
    b = _batch("paper-2014", 3)
    compiled = simulate_batch(b, "paper-mpc", trajectory_precision="float32")
    wrapped = recording_strategy(make_strategy("paper-mpc", b))
    python = simulate_batch(b, strategy=wrapped, trajectory_precision="float32")
    assert _bits_equal(python._rec, compiled._rec) and _bits_equal(python._rec1, compiled._rec1)


@pytest.mark.parametrize("bad", ["float16", "Float32", 32, None, np.float32])
def test_a_bad_trajectory_precision_is_refused(bad):
    b = _batch("paper-2014", 1)
    with pytest.raises(InputError, match=r"trajectory_precision: got .*allowed: one of 'float64', 'float32'"):
        simulate_batch(b, "paper-mpc", trajectory_precision=bad)
    assert issubclass(InputError, ValueError)
