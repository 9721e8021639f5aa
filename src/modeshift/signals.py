"""What passes between the plant and a controller: modes, clutch phases, measurements, commands.

A controller (strategy) follows the Gymnasium-like contract ``reset(seed=None)``
then ``step(measurement) -> Command``, sample by sample, and sees only what a
control unit would: time, the two speed sensors and the driver's demand.  The
plant follows ``reset(seed=None) -> Observation`` and ``step(command) ->
Observation``.  Arrays have shape ``(B,)``, one entry per scenario of a batch.

Sign conventions: speeds positive forward; ``T_m`` and ``T_e`` positive when they
accelerate their shaft; ``T_c`` is the clutch torque on the motor side, ``-T_c``
acts on the engine side (paper eq. (5)), negative while the engine is slower.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np

from .errors import InputError
from .validate import check_array, check_type

__all__ = ["Mode", "ClutchPhase", "Measurement", "Command", "Observation", "StepInfo", "check_command",
           "check_measurement"]


class Mode(IntEnum):
    """Supervisor mode of the transition (paper section 2.3)."""

    EV = 1
    """Mode 1: pure electric, clutch open, engine off."""
    SPEEDUP = 2
    """Mode 2: engine started and sped up, clutch open."""
    SLIP = 3
    """Mode 3: clutch slipping, torques coordinated."""
    LOCKED = 4
    """Mode 4: clutch locked, energy management in charge (in a drive cycle: hybrid drive)."""
    CRANK = 5
    """Drive cycles: the slipping clutch cranks the unfired engine (``engine.start_through_clutch``)."""
    HANDBACK = 6
    """Drive cycles, hybrid -> electric: clutch locked, the engine's share of the demand moves to the motor."""
    RELEASE = 7
    """Drive cycles, hybrid -> electric: the clutch capacity is released; then the engine is shut down."""


class ClutchPhase(IntEnum):
    """Phase of the dry clutch (paper section 2.2)."""

    OPEN = 0
    """No contact, no torque."""
    SLIP = 1
    """Slipping: ``T_c = mu_s F_c R_c sign(w_e - w_m)``."""
    LOCKED = 2
    """Stuck: both sides at one speed, torque within ``+-mu_l F_c R_c``."""


@dataclass(frozen=True)
class Measurement:
    """What the control unit sees at the start of a sample."""

    t_s: float
    """Time of the sample, s."""
    omega_m_rad_s: np.ndarray
    """Measured motor speed (clutch secondary), rad/s."""
    omega_e_rad_s: np.ndarray
    """Measured engine speed (clutch primary), rad/s."""
    T_dem_Nm: np.ndarray
    """Driver's demand torque at the gearbox input, N m."""


@dataclass(frozen=True)
class Command:
    """Torque commands held over the next sample."""

    T_m_Nm: np.ndarray
    """Motor torque, positive accelerating, N m."""
    T_c_Nm: np.ndarray
    """Clutch torque on the motor side as the strategy intends it (eq. (5) sign);
    the actuator realises its magnitude as the capacity, the slip sets the sign."""
    T_e_Nm: np.ndarray
    """Engine plus ISG torque, positive accelerating, N m."""
    engine_on: np.ndarray
    """Request to run the engine (bool)."""
    mode: np.ndarray
    """Supervisor mode 1-4 (:class:`Mode`), for logging."""
    omega_ref_rad_s: np.ndarray
    """Set-point of the reference model (26)-(27), NaN where the strategy has none."""
    lockup: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    """Armed lock-up commands ``(T_m, T_c, T_e)`` that the actuators apply from a
    synchronisation inside the sample on (NaN ``T_c``: not armed); None: none."""


@dataclass(frozen=True)
class StepInfo:
    """What happened inside one held sample (arrays of shape (B,))."""

    T_m_Nm: np.ndarray
    """Mean motor torque applied over the sample, N m."""
    T_e_Nm: np.ndarray
    """Mean engine torque applied over the sample (0 while the engine is off), N m."""
    T_c_Nm: np.ndarray
    """Mean clutch torque transmitted to the motor side over the sample, N m."""
    W_fric_J: np.ndarray
    """Clutch friction work over the sample (eq. (31)), J."""
    t_lock_s: np.ndarray
    """Time of a lock-up inside the sample, measured from its start (NaN: none)."""
    t_break_s: np.ndarray
    """Time of a break-away inside the sample (NaN: none)."""
    E_motor_J: np.ndarray
    """Work of the motor torque over the sample, J."""
    E_engine_J: np.ndarray
    """Work of the engine torque over the sample, J."""
    E_viscous_J: np.ndarray
    """Energy dissipated by ``b_m`` and ``b_e`` over the sample, J."""
    E_road_J: np.ndarray
    """Work against the road load over the sample, J."""
    E_isg_J: np.ndarray
    """Energy the instantaneous engine start put into the engine side over the sample, J
    (``J'_e (w_idle^2 - w_e^2) / 2`` at a start to idle; 0 otherwise)."""
    event_budget: np.ndarray
    """True where the sample's event budget ran out (its state is then NaN)."""


@dataclass(frozen=True)
class Observation:
    """What the plant returns from ``reset`` and ``step``."""

    t_s: float
    """Time at which the observation is taken, s."""
    omega_m_rad_s: np.ndarray
    """Motor speed as the sensor reads it, rad/s."""
    omega_e_rad_s: np.ndarray
    """Engine speed as the sensor reads it, rad/s."""
    terminated: np.ndarray
    """True where the run cannot go on: the state became non-finite or the event budget of a sample ran out."""
    info: StepInfo | None = None
    """What happened inside the sample just integrated (None after ``reset``)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """True state for logging and tests (``omega_m_rad_s``, ``omega_e_rad_s``, ``v_m_s``, ``phase``)."""


_PER_SCENARIO = "one entry per scenario of the batch"


def check_command(command: Any, n: int, name: str = "command") -> Command:
    """``command`` checked for a batch of ``n``, with every array as the compiled code reads it.

    Every field must have shape ``(n,)`` exactly (no broadcasting): ``T_m_Nm``, ``T_c_Nm``,
    ``T_e_Nm`` and ``omega_ref_rad_s`` of real numbers, ``engine_on`` of booleans, ``mode``
    of whole numbers 1 to 7 (:class:`Mode`); ``lockup`` is None or exactly three such
    real arrays.  Non-finite torques pass: the plant ends the scenarios they reach
    (``terminated``; the closed loop reports ``failed: ...``).

    Parameters
    ----------
    command : Command
        What a strategy returned, or what is given to :meth:`~modeshift.plant.Plant.step`.
    n : int
        The batch size.
    name : str
        How the message names the command (``strategy.step(...)``, ``command``).

    Returns
    -------
    Command
        The same values as C-contiguous ``float64``/``bool``/``int64`` arrays.

    Raises
    ------
    InputError
        One line naming the field, what it got and what is allowed.
    """
    check_type(command, name, Command, "a modeshift.signals.Command")
    f = {k: check_array(getattr(command, k), f"{name}.{k}", shape=(n,), what=_PER_SCENARIO)
         for k in ("T_m_Nm", "T_c_Nm", "T_e_Nm", "omega_ref_rad_s")}
    on = check_array(command.engine_on, f"{name}.engine_on", shape=(n,), kind="bool", what=_PER_SCENARIO)
    mode = check_array(command.mode, f"{name}.mode", shape=(n,), kind="int", lo=min(Mode), hi=max(Mode),
                       what=_PER_SCENARIO)
    lk = command.lockup
    if lk is not None:
        if not isinstance(lk, (tuple, list)) or len(lk) != 3:
            got = f"a {type(lk).__name__}" + (f" of {len(lk)} entries" if isinstance(lk, (tuple, list)) else "")
            raise InputError(f"{name}.lockup: got {got}; allowed: None or a tuple of 3 arrays (T_m, T_c, T_e) "
                             f"of shape ({n},)", field=f"{name}.lockup")
        lk = tuple(check_array(a, f"{name}.lockup[{i}]", shape=(n,), what=_PER_SCENARIO) for i, a in enumerate(lk))
    return Command(f["T_m_Nm"], f["T_c_Nm"], f["T_e_Nm"], on, mode, f["omega_ref_rad_s"], lockup=lk)


def check_measurement(meas: Any, n: int, name: str = "measurement") -> Measurement:
    """``meas`` checked for a batch of ``n``: a finite time and arrays of real numbers of shape ``(n,)``.

    A non-finite reading is not refused (the closed loop still reads the sensors of a
    scenario that has failed); a strategy gives NaN commands for it (and for a reading beyond
    the vehicle's physical limits), which the plant and the closed loop report as such.

    Parameters
    ----------
    meas : Measurement
        What is given to a strategy's ``step``.
    n : int
        The batch size.
    name : str
        How the message names it.

    Returns
    -------
    Measurement
        The same values as C-contiguous ``float64`` arrays.

    Raises
    ------
    InputError
        One line naming the field, what it got and what is allowed.
    """
    check_type(meas, name, Measurement, "a modeshift.signals.Measurement")
    t = check_array(meas.t_s, f"{name}.t_s", shape=(), finite=True)
    a = [check_array(getattr(meas, k), f"{name}.{k}", shape=(n,), what=_PER_SCENARIO)
         for k in ("omega_m_rad_s", "omega_e_rad_s", "T_dem_Nm")]
    return Measurement(float(t), *a)
