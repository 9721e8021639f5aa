"""Kalman-filter disturbance observer: the estimator of the offset-free MPC, and of any strategy on request.

``offset-free-mpc`` is composed with it; every other strategy runs with it where the scenario sets
``controller.estimator_on = 1`` (:mod:`.options`: the supervisor and the law then see what they see below, a
literature law the estimated load disturbance too).

Disturbance model
-----------------
The controller's Euler model of the two shafts (eqs. (7)-(11)) with two unknown
constant torques ``d_m`` (motor side) and ``d_e`` (engine side), as random walks:

.. math::

    w_m(k+1) &= a_m w_m(k) + \\tfrac{T_s}{J'_m}\\,(T_m + T_c - T_{wh0}^{model}/i + d_m), \\\\
    w_e(k+1) &= a_e w_e(k) + \\tfrac{T_s}{J'_e}\\,(T_e - T_c + d_e), \\\\
    d_m(k+1) &= d_m(k) + w_{d,m}, \\qquad d_e(k+1) = d_e(k) + w_{d,e},

with ``a_m, a_e`` of eq. (11), the inputs the previous command (``T_c = 0`` while the
clutch is open, ``T_e = 0`` while the engine is off), and both speeds measured,
``y = [w_m, w_e] + v``.  ``z = [w_m, w_e, d_m, d_e]``, ``z(k+1) = A z + B u + e``,
``y = C z``.  Two disturbances for two measured outputs: the usual condition for
offset-free tracking (Pannocchia & Rawlings, AIChE J. 49(2), 2003; Maeder, Borrelli &
Morari, Automatica 45(10), 2009).

``d_m`` lumps whatever the nominal model misses on the motor side: the road load of a
grade, a mass or an f_r the controller does not know (the true load is
``T_wh0 = T_wh0^model - i d_m`` when only the load is unknown), and the actuators' lags.
``d_e`` lumps the engine's torque error (lag, delay, ISG start).

Filter
------
Steady-state Kalman filter (the model is time-invariant), gain
``L = P C^T (C P C^T + R)^{-1}`` with ``P`` from the discrete algebraic Riccati
equation ``P = A P A^T - A P C^T (C P C^T + R)^{-1} C P A^T + Q``;
``Q = diag(q_w^2, q_w^2, q_d^2, q_d^2)`` (``controller.observer_q_speed_rad_s``,
``controller.observer_q_load_Nm``), ``R = (r_0^2 + sigma^2 + q^2/12) I`` (the floor
``controller.observer_r_rad_s`` plus the sensor noise and quantisation of the scenario).
Each sample: predict ``z^- = A zhat + B u(k-1) + e``, correct
``zhat = z^- + L (y(k) - C z^-)``.

Offset-free MPC
---------------
``offset-free-mpc`` is the constrained MPC (:mod:`.constrained_mpc`) composed with this
estimator, in which

* the MPC's state uses the filtered speeds ``what`` instead of the raw readings, and so
  does the supervisor's mode logic where the sensors are noisy (``sensors.noise_std_rad_s``
  or ``sensors.resolution_rad_s`` > 0; with ideal sensors it keeps the exact readings);
* the MPC's incremental state is the one the disturbance model implies,
  ``dx(k) = A_d^{-1} ((A_d - I) what(k) + B_d u(k-1) + B_xi xi + [T_s d_m / J'_m, T_s d_e / J'_e])``,
  so that the prediction ``dx(k+1) = A_d dx(k) + B_d du(k)`` (15) starts from the
  estimated drift of both shafts, disturbances included;
* with ``controller.model_actuators`` the observer is driven by the actuator model's
  sample-mean torques, and the drift above is that of the actuator-aware design model
  (solved with its pseudo-inverse, since the delay line makes ``A_d`` singular);
* the reference model (27) uses the estimated road load ``T_wh0^model - i d_m``,
  frozen at the mode-3 entry (the estimate from the clean EV phase, before the
  clutch torque and the engine's lag enter the motor side).

The estimator's step is C in the simulation (``csrc/control/ms_estimator.c``, ``ms_estimator_pre``);
:func:`pack_observer` packs its constants.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from ..scenario import ScenarioBatch
from ..signals import Mode
from . import layout as C
from .model import ControlModel
from .mpc import discrete_model

__all__ = ["DisturbanceObserver", "pack_observer"]

_SPEEDUP, _SLIP = int(Mode.SPEEDUP), int(Mode.SLIP)


@functools.lru_cache(maxsize=1)
def _blas_pools() -> Any:
    """threadpoolctl's controller of the BLAS libraries loaded (scipy.linalg's among them), found once: finding
    them reads every library the process has loaded (1.4-3 ms), limiting them afterwards takes 35 us."""
    import scipy.linalg  # noqa: F401  (its BLAS loaded before the libraries are listed)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


class DisturbanceObserver:
    """Steady-state Kalman filter for ``[w_m, w_e, d_m, d_e]`` (module docstring).

    Parameters
    ----------
    batch : ScenarioBatch
    model : ControlModel
        The controller's nominal model (it need not know the true load).
    """

    def __init__(self, batch: ScenarioBatch, model: ControlModel):
        v = batch.values
        n = batch.size
        A_d, B_d, B_xi = discrete_model(model)
        self.A_d, self.B_d, self.B_xi = A_d, B_d, B_xi
        A = np.zeros((n, 4, 4))
        A[:, :2, :2] = A_d
        A[:, 0, 2] = model.T_s_s / model.J_m_eq_kg_m2  # d_m enters as a torque on the motor side
        A[:, 1, 3] = model.T_s_s / model.J_e_kg_m2  # d_e on the engine side
        A[:, 2, 2] = 1.0
        A[:, 3, 3] = 1.0
        B = np.zeros((n, 4, 3))
        B[:, :2, :] = B_d
        self.A, self.B = A, B
        self.e = np.zeros((n, 4))
        self.e[:, :2] = B_xi
        self.C = np.zeros((2, 4))
        self.C[0, 0] = self.C[1, 1] = 1.0
        qw = v["controller.observer_q_speed_rad_s"]
        qd = v["controller.observer_q_load_Nm"]
        r2 = (v["controller.observer_r_rad_s"] ** 2 + v["sensors.noise_std_rad_s"] ** 2
              + v["sensors.resolution_rad_s"] ** 2 / 12.0)
        from scipy.linalg import solve_discrete_are  # imported here: only a strategy with an estimator needs it

        self.L = np.zeros((n, 4, 2))
        # one BLAS thread: on 4 x 4 matrices the threads only wait for each other (a Riccati solve took
        # 6-12 ms with OpenBLAS's threads on a loaded 2-core machine, 0.7-1.5 ms with one), and a batch
        # solves one per scenario
        with _blas_pools().limit(limits=1, user_api="blas"):
            for j in range(n):
                Q = np.diag([qw[j] ** 2, qw[j] ** 2, qd[j] ** 2, qd[j] ** 2])
                R = r2[j] * np.eye(2)
                P = solve_discrete_are(A[j].T, self.C.T, Q, R)
                self.L[j] = P @ self.C.T @ np.linalg.inv(self.C @ P @ self.C.T + R)



def pack_observer(batch: ScenarioBatch, sp: np.ndarray) -> DisturbanceObserver:
    """Write the observer's matrices of every scenario into the strategy rows ``sp``.

    Parameters
    ----------
    batch : ScenarioBatch
        Scenario values.
    sp : ndarray, shape (B, N_SP)
        Strategy parameter rows, written in place.

    Returns
    -------
    DisturbanceObserver
        The observer (its matrices, for inspection).
    """
    obs = DisturbanceObserver(batch, ControlModel.from_batch(batch))
    n = batch.size
    v = batch.values
    sp[:, C.SP_EA: C.SP_EA + 16] = obs.A.reshape(n, 16)
    sp[:, C.SP_EB: C.SP_EB + 12] = obs.B.reshape(n, 12)
    sp[:, C.SP_EE: C.SP_EE + 4] = obs.e
    sp[:, C.SP_EL: C.SP_EL + 8] = obs.L.reshape(n, 8)
    sp[:, C.SP_FILTER] = ((v["sensors.noise_std_rad_s"] > 0) | (v["sensors.resolution_rad_s"] > 0)).astype(float)
    return obs
