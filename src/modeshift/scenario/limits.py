"""Physical limits of a scenario's vehicle: beyond them a command is absurd, a state has overflowed.

No actuator of a road vehicle delivers, and no driveline survives, a torque of 1e300 N m;
yet floating point lets a strategy command it and the plant integrate it, to speeds of
1e298 rad/s and energies of inf.  The closed loop (:mod:`modeshift.simulate`) therefore
ends a run with ``failed: absurd command`` or ``failed: state overflow`` (and the plant
marks the scenario ``terminated``) once it leaves these limits, which are far outside
anything a vehicle does and depend on the scenario's own values:

* **torque** (each of ``T_m``, ``T_c``, ``T_e`` and the armed lock-up commands):
  :data:`ABSURD_TORQUE_FACTOR` (100) times the largest of the vehicle's rated torques
  (``actuators.motor_T_max_Nm``, ``actuators.engine_T_peak_Nm + actuators.isg_T_max_Nm``,
  ``-actuators.engine_T_min_Nm``, the clutch's static capacity ``clutch.mu_l
  clutch.F_c_max_N clutch.R_c_m``), the driver's demand (``driver.T_dem0_Nm``,
  ``driver.T_dem_max_Nm``) and the torque at the motor shaft that accelerates the whole
  vehicle at 1 g (``m g R / i``): a command past it would accelerate the car at
  more than 100 g.  On the paper's car that is 139,000 N m (100 x 1,390 N m).
* **vehicle speed**: :data:`V_MAX_M_S` (300 m/s, 1,080 km/h, near the speed of sound).
* **shaft speeds** (motor and engine): the larger of :data:`OMEGA_MAX_RAD_S` (10,000 rad/s,
  95,000 r/min, about five times the fastest traction motors) and the motor speed at
  :data:`V_MAX_M_S` (``V_MAX_M_S i / R``), so that no allowed start is beyond it.

Every allowed scenario starts well inside these limits (``sim.v0_kmh`` <= 200 km/h, idle
<= 2000 r/min), and the built-in strategies on the shipped scenarios stay orders of
magnitude below them.
"""

from __future__ import annotations

import numpy as np

from .batch import ScenarioBatch

__all__ = ["ABSURD_TORQUE_FACTOR", "V_MAX_M_S", "OMEGA_MAX_RAD_S", "N_LIMITS", "LIM_T_NM", "LIM_OMEGA_RAD_S",
           "LIM_V_M_S", "physical_limits", "torque_scale_Nm"]

ABSURD_TORQUE_FACTOR = 100.0
"""A torque command beyond this many times the vehicle's torque scale (:func:`torque_scale_Nm`) is absurd."""
V_MAX_M_S = 300.0
"""A vehicle faster than this (1,080 km/h) has overflowed, m/s."""
OMEGA_MAX_RAD_S = 1.0e4
"""A shaft faster than this (95,000 r/min) and than the motor speed at :data:`V_MAX_M_S` has overflowed, rad/s."""

LIM_T_NM, LIM_OMEGA_RAD_S, LIM_V_M_S = range(3)
N_LIMITS = 3
"""Columns of :func:`physical_limits`: largest torque, shaft speed, vehicle speed."""


def torque_scale_Nm(batch: ScenarioBatch) -> np.ndarray:
    """The largest torque the vehicle is rated for or asked for, per scenario (module docstring), N m.

    Parameters
    ----------
    batch : ScenarioBatch
        The scenarios.

    Returns
    -------
    ndarray, shape (B,)
    """
    v = batch.values
    clutch = v["clutch.mu_l"] * v["clutch.F_c_max_N"] * v["clutch.R_c_m"]
    weight = v["vehicle.mass_kg"] * v["road.g_m_s2"] * v["vehicle.wheel_radius_m"] / v["driveline.gear_ratio"]
    parts = (v["actuators.motor_T_max_Nm"], v["actuators.engine_T_peak_Nm"] + v["actuators.isg_T_max_Nm"],
             -v["actuators.engine_T_min_Nm"], clutch, np.abs(v["driver.T_dem0_Nm"]), np.abs(v["driver.T_dem_max_Nm"]),
             weight)
    return np.max(np.stack(parts), axis=0)


def physical_limits(batch: ScenarioBatch) -> np.ndarray:
    """The limits of each scenario (module docstring) as rows ``(B, N_LIMITS)``.

    Parameters
    ----------
    batch : ScenarioBatch
        The scenarios.

    Returns
    -------
    ndarray, shape (B, N_LIMITS)
        Columns :data:`LIM_T_NM` (N m), :data:`LIM_OMEGA_RAD_S` (rad/s), :data:`LIM_V_M_S` (m/s).

    Examples
    --------
    >>> import modeshift
    >>> lim = physical_limits(ScenarioBatch.from_scenarios([modeshift.load_scenario("paper-2014")]))
    >>> [round(float(x)) for x in lim[0]]
    [138988, 10000, 300]
    """
    v = batch.values
    out = np.empty((batch.size, N_LIMITS))
    out[:, LIM_T_NM] = ABSURD_TORQUE_FACTOR * torque_scale_Nm(batch)
    out[:, LIM_OMEGA_RAD_S] = np.maximum(OMEGA_MAX_RAD_S,
                                         V_MAX_M_S * v["driveline.gear_ratio"] / v["vehicle.wheel_radius_m"])
    out[:, LIM_V_M_S] = V_MAX_M_S
    return out
