"""The paper's model predictive controller, equations (7)-(30).

Design model: the mode-3 equations (5), Euler-discretised with the sample time
``T_s`` (7)-(11), made incremental (12)-(15) and augmented (16)-(20) so that the
constant road load ``B_xi xi`` drops out.  Predictions over ``N_p`` samples with
``N_c`` free increments (21)-(25); the cost (28)

``J = (R_s - Y)^T (R_s - Y) + dU^T Rbar dU``

is minimised in closed form (30):

``dU = (Phi^T Phi + Rbar)^{-1} (Phi^T Rbar_s r(k) - Phi^T F x(k))``.

Only the first increment is applied (receding horizon), which gives the linear
feedback ``du(k) = -Kx x(k) + Kr r(k)`` with ``x = [dw_m, dw_e, w_m, w_e]`` and
``r = [w_ref, w_ref]``; :func:`unconstrained_gains` returns ``Kx`` (3x4) and
``Kr`` (3x2), the matrices one copies into a control unit.

All functions are batched: a leading axis of size ``B`` runs over scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..scenario import Scenario, ScenarioBatch
from ..validate import check_type
from .model import ControlModel, check_euler_design

__all__ = [
    "discrete_model",
    "augmented_model",
    "prediction_matrices",
    "unconstrained_gains",
    "MPCMatrices",
    "mpc_matrices",
    "gains",
]


def discrete_model(m: ControlModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Euler-discretised mode-3 model, eqs. (7)-(11).

    Parameters
    ----------
    m : ControlModel
        The controller's design model (arrays of shape (B,)).

    Returns
    -------
    A_d : ndarray, shape (B, 2, 2)
    B_d : ndarray, shape (B, 2, 3)
        Inputs ordered ``[T_m, T_c, T_e]``.
    B_xi_xi : ndarray, shape (B, 2)
        Constant road-load term ``[-T_wh0 T_s / (J'_m i), 0]``.
    """
    Ts = m.T_s_s
    Jm, Je, i = m.J_m_eq_kg_m2, m.J_e_kg_m2, m.gear_ratio
    n = np.shape(Jm)[0]
    A_d = np.zeros((n, 2, 2))
    A_d[:, 0, 0] = 1.0 - m.b_m_Nms_rad * Ts / Jm - m.a1_Nms_rad * Ts / (Jm * i**2)  # (11)
    A_d[:, 1, 1] = 1.0 - m.b_e_Nms_rad * Ts / Je  # (11)
    B_d = np.zeros((n, 2, 3))
    B_d[:, 0, 0] = Ts / Jm  # T_m on the motor side
    B_d[:, 0, 1] = Ts / Jm  # +T_c on the motor side, eq. (5)
    B_d[:, 1, 1] = -Ts / Je  # -T_c on the engine side, eq. (5)
    B_d[:, 1, 2] = Ts / Je  # T_e
    B_xi = np.zeros((n, 2))
    B_xi[:, 0] = -m.T_wh0_Nm * Ts / (Jm * i)  # (11)
    return A_d, B_d, B_xi


def augmented_model(A_d: np.ndarray, B_d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Incremental augmented model, eqs. (16)-(20).

    Parameters
    ----------
    A_d : ndarray, shape (B, 2, 2)
    B_d : ndarray, shape (B, 2, 3)
        From :func:`discrete_model`.

    Returns
    -------
    A : ndarray, shape (B, 4, 4)
    B : ndarray, shape (B, 4, 3)
    C : ndarray, shape (2, 4)
        With ``x(k) = [dw_m(k), dw_e(k), w_m(k), w_e(k)]``.
    """
    n = A_d.shape[0]
    A = np.zeros((n, 4, 4))
    A[:, 0:2, 0:2] = A_d  # (18) upper-left
    A[:, 2:4, 0:2] = A_d  # (18) lower-left
    A[:, 2:4, 2:4] = np.eye(2)  # (18) lower-right
    B = np.concatenate([B_d, B_d], axis=1)  # (18)
    C = np.zeros((2, 4))
    C[:, 2:4] = np.eye(2)  # (18) y = x_d
    return A, B, C


def prediction_matrices(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, N_p: int, N_c: int
) -> tuple[np.ndarray, np.ndarray]:
    """Prediction ``Y = F x(k) + Phi dU``, eqs. (21)-(25), general ``N_p``, ``N_c``.

    Parameters
    ----------
    A : ndarray, shape (B, nx, nx)
    B : ndarray, shape (B, nx, nu)
    C : ndarray, shape (ny, nx)
        Augmented model of eq. (19).
    N_p, N_c : int
        Prediction and control horizons, ``1 <= N_c <= N_p``; the increments
        after ``N_c`` samples are zero.

    Returns
    -------
    F : ndarray, shape (B, 2 N_p, 4)
        Stacked ``C A^j``, j = 1..N_p.
    Phi : ndarray, shape (B, 2 N_p, 3 N_c)
        Block lower-triangular, block ``(j, l) = C A^(j-l) B`` for ``l <= j``
        (0-based block indices), zero for ``l > j``.
    """
    if not (1 <= N_c <= N_p):
        raise ValueError(f"N_c must satisfy 1 <= N_c <= N_p, got N_p={N_p}, N_c={N_c}")
    n, nx, nu = B.shape
    ny = C.shape[0]
    F = np.zeros((n, ny * N_p, nx))
    Phi = np.zeros((n, ny * N_p, nu * N_c))
    # CA^j B for j = 0..N_p-1 and CA^j for j = 1..N_p
    Apow = np.broadcast_to(np.eye(nx), (n, nx, nx)).copy()
    CAjB = []
    for j in range(N_p):
        CAjB.append(C @ Apow @ B)  # C A^j B
        Apow = Apow @ A
        F[:, ny * j : ny * (j + 1), :] = C @ Apow  # (25) C A^(j+1)
    for j in range(N_p):
        for l in range(min(j + 1, N_c)):
            Phi[:, ny * j : ny * (j + 1), nu * l : nu * (l + 1)] = CAjB[j - l]  # (25)
    return F, Phi


def unconstrained_gains(F: np.ndarray, Phi: np.ndarray, r_w: np.ndarray, N_c: int) -> tuple[np.ndarray, np.ndarray]:
    """Receding-horizon gains of the closed-form increment (30).

    Parameters
    ----------
    F, Phi : ndarray
        From :func:`prediction_matrices`.
    r_w : ndarray, shape (B, 3)
        Weights ``[r_w1, r_w2, r_w3]`` on ``dT_m``, ``dT_c``, ``dT_e`` (29).
    N_c : int

    Returns
    -------
    Kx : ndarray, shape (B, 3, 4)
    Kr : ndarray, shape (B, 3, 2)
        First increment ``du(k) = -Kx x(k) + Kr r(k)``.
    """
    n, nyp, _ = F.shape
    ny = 2
    N_p = nyp // ny
    Rbar = np.zeros((n, 3 * N_c, 3 * N_c))
    idx = np.arange(3 * N_c)
    Rbar[:, idx, idx] = np.tile(r_w, (1, N_c))  # (29) diag(r_w1, r_w2, r_w3) per step
    Rs_bar = np.tile(np.eye(ny), (N_p, 1))  # (29) R_s = Rbar_s r(k)
    PhiT = np.swapaxes(Phi, 1, 2)
    H = PhiT @ Phi + Rbar  # Phi^T Phi + Rbar
    try:
        Kx_full = np.linalg.solve(H, PhiT @ F)  # (30) (Phi^T Phi + Rbar)^-1 Phi^T F
        Kr_full = np.linalg.solve(H, PhiT @ Rs_bar)  # (30) (Phi^T Phi + Rbar)^-1 Phi^T Rbar_s
    except np.linalg.LinAlgError:
        raise InputError("controller.r_w1: the MPC's Hessian Phi^T Phi + Rbar of eq. (30) is singular for these "
                         "weights and horizons; allowed: weights and horizons that keep it invertible") from None
    return Kx_full[:, :3, :], Kr_full[:, :3, :]


@dataclass(frozen=True)
class MPCMatrices:
    """All matrices of the paper's MPC for a batch (see module docstring)."""

    A_d: np.ndarray
    B_d: np.ndarray
    B_xi: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    F: np.ndarray
    Phi: np.ndarray
    Kx: np.ndarray
    Kr: np.ndarray
    r_w: np.ndarray
    N_p: int
    N_c: int


def mpc_matrices(model: ControlModel, r_w: np.ndarray, N_p: int, N_c: int) -> MPCMatrices:
    """Build every matrix of eqs. (7)-(30) for a batch.

    Parameters
    ----------
    model : ControlModel
    r_w : ndarray, shape (B, 3)
    N_p, N_c : int
        Prediction and control horizons (the paper: 3 and 1).

    Examples
    --------
    >>> import modeshift
    >>> g = modeshift.gains(modeshift.load_scenario("paper-2014"))
    >>> g["Kx"].shape, g["Kr"].shape
    ((3, 4), (3, 2))
    """
    r_w = np.asarray(r_w, dtype=float)
    if r_w.ndim != 2 or r_w.shape[1] != 3:
        raise ValueError(f"r_w must have shape (B, 3), got {r_w.shape}")
    check_euler_design(model)
    A_d, B_d, B_xi = discrete_model(model)
    A, B, C = augmented_model(A_d, B_d)
    F, Phi = prediction_matrices(A, B, C, N_p, N_c)
    Kx, Kr = unconstrained_gains(F, Phi, r_w, N_c)
    return MPCMatrices(A_d, B_d, B_xi, A, B, C, F, Phi, Kx, Kr, r_w, N_p, N_c)


def gains(scenario: Scenario) -> dict[str, np.ndarray]:
    """The unconstrained MPC as matrices, eq. (30).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    dict
        ``Kx`` (3x4) and ``Kr`` (3x2) with ``dU = -Kx x(k) + Kr r(k)``, and the
        design matrices ``A`` (4x4), ``B`` (4x3), ``F`` (2N_p x 4), ``Phi``
        (2N_p x 3N_c), as nested lists are obtained with ``.tolist()``.

    Examples
    --------
    >>> import modeshift
    >>> g = modeshift.gains(modeshift.load_scenario("paper-2014"))
    >>> sorted(g)
    ['A', 'B', 'F', 'Kr', 'Kx', 'Phi']
    """
    check_type(scenario, "scenario", Scenario, "a modeshift.Scenario (modeshift.load_scenario)")
    batch = ScenarioBatch.from_scenarios([scenario])
    model = ControlModel.from_batch(batch)
    c = scenario.controller
    m = mpc_matrices(model, np.array([[c.r_w1, c.r_w2, c.r_w3]]), c.N_p, c.N_c)
    return {"Kx": m.Kx[0], "Kr": m.Kr[0], "A": m.A[0], "B": m.B[0], "F": m.F[0], "Phi": m.Phi[0]}
