"""``two-mpc-constrained``: two-mpc's two per-shaft MPCs as one OSQP QP of the constrained MPC's law.

The clutch is prescribed (two-mpc's ramp), so the shafts' predictions decouple, the QP is block-diagonal and its
solution is the pair of the two shafts' own constrained MPCs: checked against those QPs built here from the
equations (each shaft's model (7) in the form (16)-(18), prediction (24), cost (28)) and solved by DAQP; with no
bound active the first moves are two-mpc's closed form (30); in the closed loop without bounds the commands are
``two-mpc-estimated``'s at every sample, with bounds the law's own commands keep them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import modeshift
from modeshift.control import layout as C
from modeshift.control import make_strategy
from modeshift.control.constrained_mpc import H_SLZ, TWO_SHAFTS, ConstrainedMPCLaw
from modeshift.control.limiter import actuator_bounds
from modeshift.control.model import ControlModel
from modeshift.control.mpc import discrete_model, prediction_matrices
from modeshift.control.qp import INF, DenseQP, make_backend
from modeshift.control.registry import STRATEGY_SPECS
from modeshift.control.two_mpc import TwoMPCLaw
from modeshift.scenario import ScenarioBatch
from modeshift.simulate import simulate_batch

# wide bounds: no actuator limit, rate bounds no move reaches
WIDE = {"actuators.limits": False, "controller.dT_m_max_Nm": 1e6, "controller.dT_c_max_Nm": 1e6,
        "controller.dT_e_max_Nm": 1e6}


def _batch(name: str = "paper-2014", **sets) -> ScenarioBatch:
    return ScenarioBatch.from_scenarios([modeshift.load_scenario(name, {"controller.qp_solver": "osqp", **sets})])


def _shaft_qp(a: float, g: float, e_sign: float, r: float, x_j: np.ndarray, target: float, dTc: float, N_p: int,
              N_c: int) -> tuple[np.ndarray, np.ndarray]:
    """One shaft's MPC from the equations: ``x_j = [dw_j, w_j]``, ``A_j = [[a, 0], [a, 1]]``, ``B_j = [g, g]``, the
    clutch increment ``dT_c`` entering with ``e_sign`` and held over ``N_p``: ``H``, ``f`` of
    ``0.5 dU' H dU + f' dU``."""
    A = np.array([[[a, 0.0], [a, 1.0]]])
    B = np.array([[[g], [g]]])
    Cy = np.array([[0.0, 1.0]])
    F, Phi = prediction_matrices(A, B, Cy, N_p, N_c)
    _, Phi_d = prediction_matrices(A, e_sign * B, Cy, N_p, N_p)
    F, Phi, Psi = F[0], Phi[0], Phi_d[0].sum(axis=1)
    return Phi.T @ Phi + r * np.eye(N_c), Phi.T @ (F @ x_j + Psi * dTc - target)


def _shaft_solution(H: np.ndarray, f: np.ndarray, du_max: float, lo: float, hi: float, u_prev: float) -> np.ndarray:
    """The shaft's constrained MPC: rate bounds on the moves, magnitude bounds on ``u(k-1) + cumsum``, by DAQP."""
    n = H.shape[0]
    S = np.tril(np.ones((n, n)))
    qp = DenseQP(H, f, np.full(n, -du_max), np.full(n, du_max), S, np.full(n, lo - u_prev), np.full(n, hi - u_prev))
    be = make_backend("daqp")
    be.setup(qp)
    res = be.solve(qp.f, qp.lb, qp.ub, qp.bl, qp.bu)
    assert res.ok
    return res.z


def _design(batch: ScenarioBatch) -> tuple[np.ndarray, np.ndarray]:
    A_d, B_d, _ = discrete_model(ControlModel.from_batch(batch))
    return A_d[0], B_d[0]


@pytest.mark.parametrize("sets,n_active_min", [(WIDE, 0), ({"controller.dT_m_max_Nm": 1.5,
                                                             "controller.dT_e_max_Nm": 2.0}, 5)])
def test_the_joint_qp_is_the_two_shafts_constrained_mpcs(sets, n_active_min):
    """The law's first moves (OSQP, every sample solved) against each shaft's own QP (DAQP) and, where no bound
    acts, against two-mpc's closed-form gains (30)."""
    b = _batch("realistic", **sets)
    v = b.values
    law = ConstrainedMPCLaw(b, precheck=False, option=TWO_SHAFTS)
    gains = TwoMPCLaw(b).gains
    A_d, B_d = _design(b)
    N_p, N_c = law.N_p, law.N_c
    r_e, r_m = float(v["twompc.r_engine"][0]), float(v["twompc.r_motor"][0])
    ramp = float(v["twompc.clutch_rate_Nm_s"][0]) * float(np.ravel(b["sim.sample_time_s"])[0])
    cap = float(ControlModel.from_batch(b).clutch_capacity_Nm[0])
    du_max = {0: float(v["controller.dT_m_max_Nm"][0]), 2: float(v["controller.dT_e_max_Nm"][0])}
    rng = np.random.default_rng(3)
    law.reset()
    n_active = 0
    for k in range(20):
        wm, we = 120.0 + rng.normal(0, 5), 100.0 + rng.normal(0, 5)
        x = np.array([[rng.normal(0, 0.3), rng.normal(0, 0.5), wm, we]])
        r = np.array([[wm + rng.normal(0, 3)] * 2])
        u_prev = np.array([[rng.uniform(10, 60), -rng.uniform(0, 40), rng.uniform(20, 90)]])
        lo, hi = actuator_bounds(b, wm, we)
        u_prev = np.clip(u_prev, lo, hi)
        u = law.step(x, r, u_prev, np.array([wm]), np.array([we]))[0]
        T_c = -min(ramp * k, cap) if wm >= we else min(ramp * k, cap)  # the prescribed ramp, against the slip
        assert u[1] == T_c
        dTc = T_c - u_prev[0, 1]
        shafts = {0: (A_d[0, 0], B_d[0, 0], 1.0, r_m, x[0, [0, 2]], r[0, 0], gains["motor"]),
                  2: (A_d[1, 1], B_d[1, 2], -1.0, r_e, x[0, [1, 3]], wm, gains["engine"])}
        for i, (a, g, sign, w, x_j, target, (Kx, Kr, Kd)) in shafts.items():
            H, f = _shaft_qp(a, g, sign, w, x_j, target, dTc, N_p, N_c)
            z = _shaft_solution(H, f, du_max[i], lo[i], hi[i], u_prev[0, i])
            scale = max(1.0, abs(z[0]))
            assert abs((u[i] - u_prev[0, i]) - z[0]) <= 1e-5 * scale, (k, i)  # OSQP's tolerance
            free = -np.linalg.solve(H, f)[0]
            closed = -Kx[0] @ x_j + Kr[0] * target - Kd[0] * dTc  # two-mpc's (30)
            assert free == pytest.approx(closed, rel=1e-9, abs=1e-9)
            if abs(free - z[0]) > 1e-4:
                n_active += 1
            else:
                assert abs((u[i] - u_prev[0, i]) - closed) <= 1e-6 * max(1.0, abs(closed))
            assert abs(u[i] - u_prev[0, i]) <= du_max[i] + 1e-5
            assert lo[i] - 1e-5 <= u[i] <= hi[i] + 1e-5
    assert n_active >= n_active_min
    assert law.solves[0] == 20 and law.fallbacks[0] == 0


def test_its_qp_is_block_diagonal_with_the_clutch_pinned():
    law = ConstrainedMPCLaw(_batch("realistic"), option=TWO_SHAFTS)
    H, nzu = law.H[0], law.nz_u
    m, c, e = np.arange(0, nzu, 3), np.arange(1, nzu, 3), np.arange(2, nzu, 3)
    assert law.nz == nzu and not law.soft and not law.sync and law.design is None
    assert np.all(H[np.ix_(m, e)] == 0.0) and np.all(H[np.ix_(m, c)] == 0.0) and np.all(H[np.ix_(e, c)] == 0.0)
    assert np.all(law.lb_z[0, c] == 0.0) and np.all(law.ub_z[0, c] == 0.0)  # no clutch move beyond the ramp
    assert np.all(np.isfinite(law.lb_z[0, m])) and np.all(law.lb_z[0, m] > -INF)
    # the option changes nothing of the paper's design
    plain = ConstrainedMPCLaw(_batch("realistic"))
    assert np.any(plain.H[0][np.ix_(m, c)] != 0.0)
    with pytest.raises(ValueError, match="option"):
        ConstrainedMPCLaw(_batch(), option="three-shafts")


def test_without_bounds_the_closed_loop_is_two_mpc_estimateds_at_every_sample(recording_strategy):
    """paper-2014 (no limits, no rate bounds): every sample's QP solved by OSQP (no shortcut), the commands those of
    two-mpc-estimated's closed form to OSQP's tolerance; with the shortcut (the unconstrained minimiser where
    feasible) to rounding."""
    b = _batch()
    runs = {}
    for key, name, pre in (("closed", "two-mpc-estimated", None), ("qp", "two-mpc-constrained", False),
                           ("shortcut", "two-mpc-constrained", True)):
        s = make_strategy(name, b)
        if pre is not None:
            s.law.precheck = pre
        rec = recording_strategy(s)
        res = simulate_batch(b, strategy=rec)
        assert res.status[0] == "ok"
        runs[key] = rec.arrays()[0][:, 0, :]
        if key == "qp":
            cnt = s.law.counters(s.law_state)
            assert cnt["solves"][0] > 0 and cnt["shortcuts"][0] == 0 and cnt["fallbacks"][0] == 0
    ref = runs["closed"]
    scale = np.max(np.abs(ref))
    assert runs["qp"].shape == ref.shape
    assert np.max(np.abs(runs["qp"] - ref)) <= 1e-6 * scale
    assert np.max(np.abs(runs["shortcut"] - ref)) <= 1e-10 * scale
    assert np.max(np.abs(runs["qp"] - ref)) > 0.0  # OSQP solved them, not the closed form


def test_with_bounds_active_the_laws_commands_keep_them_at_every_sample(recording_strategy):
    """bench-v2 with tight rate bounds: the law's own command (before the output limiter) within the rate window
    and the magnitude bounds at every mode-3 sample, read from the strategy's scratch after each step."""
    du_max = {0: 0.5, 2: 0.8}
    b = _batch("bench-v2", **{"controller.dT_m_max_Nm": du_max[0], "controller.dT_e_max_Nm": du_max[2]})
    s = make_strategy("two-mpc-constrained", b)
    o_lz = s.law._soff[H_SLZ]
    seen = {"mode3": 0, "limited": 0}

    class Checked(recording_strategy):
        def step(self, meas):  # noqa: ANN001, ANN202
            cmd = super().step(meas)
            if int(cmd.mode[0]) == 3:
                wk, ls = s.work[0], s.law_state[0]
                u, up = wk[C.W_U: C.W_U + 3], wk[C.W_UPREV: C.W_UPREV + 3]
                lo, hi = ls[o_lz: o_lz + 3], ls[o_lz + 3: o_lz + 6]
                for i, dm in du_max.items():
                    assert abs(u[i] - up[i]) <= dm + 1e-5 and lo[i] - 1e-5 <= u[i] <= hi[i] + 1e-5
                    seen["limited"] += abs(u[i] - up[i]) > dm - 1e-4
                seen["mode3"] += 1
            return cmd

    res = simulate_batch(b, strategy=Checked(s))
    cnt = s.law.counters(s.law_state)
    assert res.status[0] == "ok" and math.isfinite(float(res.metrics["lock_time_s"][0]))
    assert seen["mode3"] > 10 and seen["limited"] > 5 and cnt["solves"][0] > 5 and cnt["fallbacks"][0] == 0


@pytest.mark.parametrize("scenario", ["paper-2014", "realistic"])
def test_the_energy_balance_closes(scenario, energy_balance):
    """Work of motor, engine and ISG = kinetic energy + viscous, road and friction losses, within 0.5 %
    (tests/test_energy.py); on realistic the bounds act, so the run is not two-mpc-estimated's."""
    sc = modeshift.load_scenario(scenario)
    br = simulate_batch(ScenarioBatch.from_scenarios([sc]), "two-mpc-constrained", energies=True)
    assert br.status[0] == "ok"
    work, stored_and_lost = energy_balance(sc, br)
    assert work > 100.0 and abs(work - stored_and_lost) <= 0.005 * work


@pytest.mark.parametrize("sets", [{}, {"twompc.r_engine": 16.6832, "twompc.r_motor": 348684000.0,
                                       "twompc.clutch_rate_Nm_s": 27.6808}])
def test_it_locks_up_on_bench_v2(sets):
    """The benchmark's plant, with the scenario's gains and with two-mpc's bench-v2 gains (tuned-v2.toml)."""
    sc = modeshift.load_scenario("bench-v2", sets)
    br = simulate_batch(ScenarioBatch.from_scenarios([sc]), "two-mpc-constrained")
    mt = {k: float(x[0]) for k, x in br.metrics.items()}
    ex = {k: float(x[0]) for k, x in br.extended.items()}
    assert br.status[0] == "ok" and math.isfinite(mt["lock_time_s"]) and mt["lock_time_s"] < sc.sim.duration_s
    assert ex["bound_violations"] == 0.0 and ex["clutch_against_slip"] == 0.0 and ex["qp_fallbacks"] == 0.0
    assert np.all(br.omega_m_rad_s[-5:, 0] == br.omega_e_rad_s[-5:, 0])  # locked to the end


def test_the_strategy_is_composed_with_the_estimator_and_two_mpcs_gains():
    spec = STRATEGY_SPECS["two-mpc-constrained"]
    assert spec.estimator and spec.limiter and spec.literature and spec.option == TWO_SHAFTS
    assert spec.tunable == STRATEGY_SPECS["two-mpc"].tunable
    assert STRATEGY_SPECS["offset-free-mpc"].option == "" and STRATEGY_SPECS["constrained-mpc"].option == ""


def test_the_inspection_helper_rebuilds_the_qp_the_step_solved():
    b = _batch("realistic", **{"controller.dT_m_max_Nm": 1.5, "controller.dT_e_max_Nm": 2.0})
    law = ConstrainedMPCLaw(b, precheck=False, option=TWO_SHAFTS)
    law.reset()
    x = np.array([[0.1, -0.2, 125.0, 105.0]])
    r = np.array([[126.0, 126.0]])
    u_prev = np.array([[30.0, -20.0, 50.0]])
    lo, hi = actuator_bounds(b, 125.0, 105.0)
    for k in range(3):
        law.step(x, r, u_prev, np.array([125.0]), np.array([105.0]))
        got, want = law.solved_qp(0), law.qp(0, x[0], r[0], u_prev[0], lo, hi, k3=k, estimator=True)
        for name in ("f", "lb", "ub", "bl", "bu"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-12, atol=1e-9, err_msg=name)
        np.testing.assert_array_equal(got.H, want.H)
