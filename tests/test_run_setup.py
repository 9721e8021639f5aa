"""A closed-loop run's set-up: constants kept per batch content, no numba in a run, the trajectory frame,
and the cabin filter's modal form (the same filter as its definition)."""

from __future__ import annotations

import subprocess
import sys
import threading

import numpy as np
import pandas as pd
import pytest

import modeshift
from modeshift.metrics.cabin import cabin_filter, cabin_filter_modal
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import TRAJECTORY_COLUMNS, prepare, simulate_batch, simulate_metrics
from modeshift.simulate.results import trajectory_frame


def _batch(mass_kg: float = 2300.0) -> ScenarioBatch:
    return ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014", {"vehicle.mass_kg": mass_kg})])


def _same(a: dict, b: dict) -> bool:
    return all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


@pytest.mark.parametrize("rate", [1000.0, 4000.0, 10000.0])
def test_the_modal_filter_is_the_dense_filter(rate):
    """The accumulator's modal form (three rotation blocks, the jerk a sum of three coordinates) gives the dense
    filter's jerk to 1e-12 of its largest value, for a step and a random input, from rest and from its rest
    state."""
    f = cabin_filter(rate)
    Phi, B0, B1, CA, xss = f[:36].reshape(6, 6), f[36:42], f[42:48], f[48:54], f[54:60]
    m = cabin_filter_modal(rate)
    assert m.shape == (24,) and not m.flags.writeable and not m[19:].any()
    Pm = np.zeros((6, 6))
    for k in range(3):
        a, b = m[2 * k: 2 * k + 2]
        Pm[2 * k: 2 * k + 2, 2 * k: 2 * k + 2] = [[a, b], [-b, a]]
    G, ys, d = m[6:12], m[12:18], m[18]
    rng = np.random.default_rng(3)
    n = int(0.5 * rate)
    for u in (np.where(np.arange(n) > 0, 1.0, 0.0), 0.3 + np.cumsum(rng.normal(size=n)) * 0.05):
        x, y = xss * u[0], ys * u[0]
        jd, jm = [CA @ x], [y[0] + y[2] + y[4] + d * u[0]]
        for q in range(1, n):
            x = Phi @ x + B0 * u[q - 1] + B1 * u[q]
            y = Pm @ y + G * u[q - 1]
            jd.append(CA @ x)
            jm.append(y[0] + y[2] + y[4] + d * u[q])
        jd, jm = np.array(jd), np.array(jm)
        assert np.abs(jd - jm).max() <= 1e-12 * np.abs(jd).max()


def test_a_small_batch_keeps_its_design_and_a_changed_value_does_not_find_it(monkeypatch):
    """Equal values built anew reuse the strategy's design (built once), with the same numbers; a changed
    value builds its own."""
    prepare.clear_cache()
    built = []
    real = prepare.make_strategy
    monkeypatch.setattr(prepare, "make_strategy", lambda name, b: built.append(name) or real(name, b))
    r1 = simulate_batch(_batch(), "paper-mpc")
    r2 = simulate_batch(_batch(), "paper-mpc")
    assert built == ["paper-mpc"]
    assert r1.status == r2.status == ["ok"]
    assert np.array_equal(r1._rec, r2._rec, equal_nan=True) and _same(r1.metrics, r2.metrics)
    r3 = simulate_batch(_batch(2400.0), "paper-mpc")
    assert built == ["paper-mpc", "paper-mpc"]
    assert not np.array_equal(r1._rec1, r3._rec1)
    prepare.clear_cache()
    r4 = simulate_batch(_batch(), "paper-mpc")  # built afresh: the same numbers as from the kept design
    assert np.array_equal(r1._rec, r4._rec, equal_nan=True) and np.array_equal(r1._rec1, r4._rec1)


def test_kept_constants_are_read_only_and_a_strategy_holding_solvers_is_built_each_run():
    prepare.clear_cache()
    b = _batch()
    p = prepare.prepared(b, "paper-mpc")
    assert prepare.prepared(_batch(), "paper-mpc") is p
    for a in (p.PP, p.DRV, p.sos, p.template.params, p.template.law.params):
        assert not a.flags.writeable
    s1, s2 = p.strategy("paper-mpc", b), p.strategy("paper-mpc", b)
    assert s1.state is not s2.state and s1.law_state is not s2.law_state and s1.params is s2.params
    assert prepare.prepared(b, "constrained-mpc").template is None


def test_runs_of_one_kept_design_on_several_threads_give_the_sequential_numbers():
    prepare.clear_cache()
    want = simulate_metrics(_batch(), "lurch-free")
    got: list = []
    threads = [threading.Thread(target=lambda: got.append(simulate_metrics(_batch(), "lurch-free")))
               for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 4
    for g in got:
        assert g.status == want.status and _same(g.metrics, want.metrics) and _same(g.extended, want.extended)


def test_simulate_imports_no_numba():
    """A small run of a built-in strategy (``simulate``, a batch of one) imports no numba: nothing of the package is
    compiled at run time."""
    code = ("import sys, modeshift; from modeshift.scenario import ScenarioBatch; "
            "from modeshift.simulate import simulate_batch; "
            "sc = modeshift.load_scenario('realistic'); r = modeshift.simulate(sc, 'paper-mpc'); "
            "simulate_batch(ScenarioBatch.from_scenarios([sc, sc]), 'baseline'); "
            "print(sorted(n for n in sys.modules if n.split('.')[0] in ('numba', 'llvmlite')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_the_trajectory_frame_is_the_public_constructors():
    r = modeshift.simulate(modeshift.load_scenario("paper-2014"), "paper-mpc")
    df = r.trajectory
    cols = {c: df[c].to_numpy().copy() for c in TRAJECTORY_COLUMNS}
    ref = pd.DataFrame(cols)
    assert list(df.columns) == TRAJECTORY_COLUMNS
    assert df.equals(ref) and df.columns.equals(ref.columns) and df.index.equals(ref.index)
    assert (df.dtypes == ref.dtypes).all() and df["mode"].dtype == np.int64
    fresh = trajectory_frame(cols)
    cols["T_m_Nm"][:] = 0.0  # the frame holds its own copy
    assert fresh.equals(ref)
    with pytest.raises(ValueError, match="trajectory columns"):
        trajectory_frame({"t_s": cols["t_s"]})


@pytest.mark.parametrize("name, controller, overrides", [
    ("paper-2014", "paper-mpc", {}), ("realistic", "baseline", {}), ("realistic-compliant", "smc", {}),
    ("paper-2014", "paper-mpc", {"sim.duration_s": 0.3}),  # no lock-up: NaN lock-up instants throughout
])
def test_the_trajectory_csv_is_pandas_to_csv(name, controller, overrides):
    r = modeshift.simulate(modeshift.load_scenario(name, overrides), controller, raise_on_failure=False)
    assert r._trajectory is None  # not built until read
    text = r.batch.trajectory_csv(0, float_format="%.10g")
    assert r._trajectory is None
    assert text == r.trajectory.to_csv(index=False, float_format="%.10g")
    assert r.trajectory is r.trajectory and r.trajectory.equals(r.batch.trajectory(0))


def test_modeshift_run_needs_neither_pandas_nor_scipy_linalg(tmp_path):
    """``modeshift run`` writes its trajectory without building a DataFrame and designs the cabin filter without a
    matrix exponential: neither pandas nor scipy.linalg is imported, and the files are as before."""
    code = ("import sys; from modeshift.cli import app; "
            f"sys.argv = ['modeshift', 'run', '--scenario', 'paper-2014', '--controller', 'paper-mpc', '--out', "
            f"{str(tmp_path)!r}, '--format', 'json']\n"
            "try:\n    app()\nexcept SystemExit as e:\n    assert e.code in (0, None), e.code\n"
            "print([m for m in ('pandas', 'scipy.linalg') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout + out.stderr
    r = modeshift.simulate(modeshift.load_scenario("paper-2014"), "paper-mpc")
    assert (tmp_path / "trajectory.csv").read_text() == r.trajectory.to_csv(index=False, float_format="%.10g")


def test_the_observers_riccati_solves_run_on_one_blas_thread(monkeypatch):
    """Each Riccati solve of the disturbance observer runs with its BLAS on one thread, and the libraries are
    found once, not at each observer (finding them read every loaded library: 1.4-3 ms an observer)."""
    import scipy.linalg
    from threadpoolctl import threadpool_info

    from modeshift.control import observer
    from modeshift.control.model import ControlModel

    seen = []
    solve = scipy.linalg.solve_discrete_are

    def recording(*args, **kwargs):
        seen.append({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})
        return solve(*args, **kwargs)

    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", recording)
    b = ScenarioBatch.from_scenarios([modeshift.load_scenario("realistic")] * 2)
    first = observer._blas_pools()
    obs = observer.DisturbanceObserver(b, ControlModel.from_batch(b))
    assert seen == [{1}, {1}] and observer._blas_pools() is first
    assert np.isfinite(obs.L).all()
