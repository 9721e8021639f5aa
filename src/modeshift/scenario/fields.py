"""Scenario fields: every value a run needs, with its unit, allowed range and meaning.

A scenario holds its values in sections (``vehicle``, ``road``, ``driveline``,
``engine``, ``clutch``, ``driver``, ``controller``, ``supervisor``,
``baseline``, ``ems``, ``sim``, ``actuators``, ``sensors``, ``cycle`` for drive cycles, and the sections
the laws own, declared in their modules' specs (:class:`modeshift.control.lawspec.LawSpec`: ``sync``, ``mrc``,
``twompc``, ``smc``, ``lurchfree``, ...) and entered by :func:`.law_sections.register_section`); every
value is addressed by its dotted name, e.g. ``controller.r_w2`` or ``vehicle.mass_kg``, and the unit is part of the
name.  The metadata on each dataclass field drives validation, documentation (``modeshift params``) and the
``--set`` names.

Every numeric value has a closed allowed range that is physically sensible for
a road vehicle (from a light city car to a heavy truck) and keeps the design
computations well conditioned: an inertia, radius or gear ratio near zero makes
the controller's design matrices singular, a weight of 1e-300 underflows.  Each
field's ``why`` says why its range is what it is; ``modeshift params`` lists
every field with its range in the same words as the error messages.

The number of samples of one run, ``sim.duration_s / sim.sample_time_s``, is at
most :data:`MAX_SAMPLES`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .fields_controller import Controller
from .fields_cycle import Cycle
from .fieldspec import (
    _CLUTCH_RATE_S,
    _FR,
    _GRADE,
    _INERTIA_SIDE,
    _LAG,
    _MASS,
    _RATE,
    _SENSOR,
    _TORQUE,
    MAX_SAMPLES,
    FieldSpec,
    _f,
    show_value,
)

__all__ = ["FieldSpec", "SECTIONS", "SPECS", "DEFAULTS", "MAX_SAMPLES", "field_specs", "known_keys_hint",
           "show_value"] + [
    "Vehicle", "Road", "Driveline", "Engine", "Clutch", "Driver", "Controller", "Supervisor", "Baseline", "Ems",
    "Actuators", "Sensors", "Sim", "Cycle",
]


@dataclass(frozen=True)
class Vehicle:
    """Vehicle body (paper section 4's nominal car)."""

    mass_kg: float = _f("kg", "vehicle mass m", **_MASS)
    wheel_radius_m: float = _f("m", "tyre dynamic rolling radius R", lo=0.15, hi=0.8,
                               why="from a 15 cm city-car wheel to a 0.8 m truck tyre")
    frontal_area_m2: float = _f("m^2", "frontal area A_V (air drag, eq. (1))", lo=0, hi=15,
                                why="0 (no drag) to 15 m^2, beyond a truck's 10 m^2")
    drag_coefficient: float = _f("-", "aerodynamic drag coefficient c_D (eq. (1))", lo=0, hi=1.5,
                                 why="0 (no drag) to 1.5, beyond a flat plate's 1.2")


@dataclass(frozen=True)
class Road:
    """Road and air (eq. (1))."""

    grade_deg: float = _f("deg", "road inclination alpha, uphill positive", **_GRADE)
    f_r: float = _f("-", "tyre rolling resistance coefficient", **_FR)
    air_density_kg_m3: float = _f("kg/m^3", "air density rho", lo=0, hi=1.5,
                                  why="0 (no drag) to 1.5 kg/m^3, beyond cold air at sea level (1.4)")
    g_m_s2: float = _f("m/s^2", "gravitational acceleration g", lo=9.7, hi=9.9,
                       why="on earth: 9.78 at the equator to 9.83 at the poles")


@dataclass(frozen=True)
class Driveline:
    """Motor-side driveline: inertias, gear, losses (eqs. (1), (3)-(6))."""

    gear_ratio: float = _f("-", "gear ratio i (differential ratio 1)", lo=0.5, hi=50,
                           why="total ratio motor to wheel: 0.5 (overdrive) to 50 (crawler gear of a truck); "
                               "near 0 the vehicle's reflected inertia m R^2 / i^2 explodes")
    J_m_kg_m2: float = _f("kg m^2", "motor inertia J_m", lo=0.005, hi=10,
                          why="0.005 kg m^2 (a small motor's rotor) to 10 kg m^2; with a compliant half-shaft the "
                              "motor side has no vehicle inertia, so a rotor without inertia is no model")
    J_c_kg_m2: float = _f("kg m^2", "clutch inertia J_c (motor side)", **_INERTIA_SIDE)
    J_gb_kg_m2: float = _f("kg m^2", "gearbox inertia J_gb", **_INERTIA_SIDE)
    b_m_Nms_rad: float = _f("N m s/rad", "motor viscous friction b_m", lo=0, hi=1,
                            why="0 to 1 N m s/rad (100 N m of drag at 100 rad/s), 200 times the paper's motor")
    a0_Nm: float = _f("N m", "transmission loss fit a0 (at the wheel)", lo=0, hi=500,
                      why="0 to 500 N m at the wheel, beyond a loaded truck axle's drag")
    a1_Nms_rad: float = _f("N m s/rad", "transmission loss fit a1 (at the wheel)", lo=0, hi=50,
                           why="0 to 50 N m s/rad at the wheel, 100 times the paper's 0.4")
    a2_Nms2_rad2: float = _f("N m s^2/rad^2", "transmission loss fit a2 (at the wheel)", lo=0, hi=1,
                             why="0 to 1 N m s^2/rad^2 at the wheel, about 100 times a car's air drag seen there")
    shaft_stiffness_Nm_rad: float = _f(
        "N m/rad", "half-shaft torsional stiffness at the wheel, both shafts (0: rigid, the paper's model)",
        default=0.0, lo=100, hi=1e7, zero_off=True,
        why="0 (rigid) or 100 N m/rad (a soft rubber coupling) to 1e7 N m/rad (beyond a truck's shafts); "
            "between 0 and 100 the shuffle mode is slower than the transition itself")
    shaft_damping_Nms_rad: float = _f("N m s/rad", "half-shaft damping at the wheel (with a compliant shaft)",
                                      default=0.0, lo=0, hi=1e4, why="0 to 1e4 N m s/rad, beyond critical damping "
                                                                         "of a truck's shuffle mode")
    backlash_rad: float = _f(
        "rad", "backlash of the compliant driveline: total play of the half-shaft's twist at the wheel, inside "
        "which the shaft transmits no torque (0: none; needs driveline.shaft_stiffness_Nm_rad > 0)",
        default=0.0, lo=1e-4, hi=0.5, zero_off=True,
        why="0 (none) or 1e-4 rad to 0.5 rad (29 degrees at the wheel, beyond a worn driveline's play)")


@dataclass(frozen=True)
class Engine:
    """Engine plus ISG (eq. (4))."""

    J_e_kg_m2: float = _f("kg m^2", "engine + ISG inertia J'_e", lo=0.01, hi=10,
                          why="from a 0.01 kg m^2 motorcycle engine to a 10 kg m^2 truck flywheel; below, the "
                              "engine shaft is too light for the controller's design model (singular matrices)")
    b_e_Nms_rad: float = _f("N m s/rad", "engine viscous friction b_e", lo=0, hi=1,
                            why="0 to 1 N m s/rad (100 N m of drag at 100 rad/s), 10 times the paper's engine")
    idle_rpm: float = _f("r/min", "idle speed reached by the ISG start in mode 2", lo=400, hi=2000,
                         why="from a 400 r/min truck diesel to a 2000 r/min motorcycle engine")
    start_through_clutch: bool = _f(
        "-", "the engine has no starter of its own: it is started from standstill by the slipping clutch (cranking, "
        "then firing at engine.firing_rpm); false: the ISG start (instantaneous, or actuators.isg_start)",
        default=False, boolean=True, structural=True)
    crank_drag_Nm: float = _f(
        "N m", "mean resisting torque of the unfired engine while it turns (friction plus the mean of the "
        "compression ripple; b_e w acts besides); it holds the engine at standstill up to this torque",
        default=25.0, lo=0, hi=500, why="0 (no drag) to 500 N m, beyond a cold truck diesel's motoring torque")
    firing_rpm: float = _f("r/min", "engine speed at which the cranked engine fires (first combustion)",
                           default=500.0, lo=100, hi=2000,
                           why="100 r/min (a starter's cranking speed) to 2000 r/min; at most engine.idle_rpm")
    first_combustion_Nm: float = _f(
        "N m", "torque of the first combustion events, delivered for engine.first_combustion_s after firing "
        "whatever is requested (the engine unit's start calibration)", default=40.0, lo=0, hi=1000,
        why="0 to 1000 N m, beyond any car engine's full load")
    first_combustion_s: float = _f("s", "duration of the first-combustion torque after firing", default=0.1,
                                   lo=0, hi=2, why="0 (none) to 2 s, a long start flare")


@dataclass(frozen=True)
class Clutch:
    """Dry friction clutch (section 2.2)."""

    mu_s: float = _f("-", "slipping (kinetic) friction coefficient", lo=0.05, hi=0.8,
                     why="0.05 (wet clutch) to 0.8 (sintered facing); dry organic facings 0.25-0.5")
    mu_l: float = _f("-", "static friction coefficient (>= mu_s)", lo=0.05, hi=1,
                     why="0.05 to 1, and at least clutch.mu_s")
    R_c_m: float = _f("m", "equivalent friction radius R_c", lo=0.03, hi=0.4,
                      why="3 cm (a motorcycle clutch) to 0.4 m (a truck's); passenger cars 0.1-0.15 m")
    F_c_max_N: float = _f("N", "largest normal force of the actuator", lo=10, hi=1e8,
                          why="10 N to 1e8 N (1e8: effectively unlimited, to study a controller without the "
                              "capacity limit); passenger cars 3-10 kN")
    heat_capacity_J_K: float = _f(
        "J/K", "heat capacity of the plates that take the friction heat (lumped thermal model)", default=2000.0,
        lo=50, hi=1e5, why="50 J/K (a motorcycle clutch's plates) to 1e5 J/K (a truck's flywheel and pressure plate)")
    cooling_W_K: float = _f("W/K", "heat conductance from the plates to the clutch housing (convection)",
                            default=15.0, lo=0, hi=1e4, why="0 (adiabatic) to 1e4 W/K, beyond an oil-cooled clutch")
    housing_temp_C: float = _f("degC", "clutch housing (air) temperature", default=60.0, lo=-40, hi=200,
                               why="-40 degC (winter start) to 200 degC, beyond a hot engine bay")
    temp0_C: float = _f("degC", "plate temperature at the start of a run", default=60.0, lo=-40, hi=600,
                        why="-40 degC to 600 degC, beyond the fade of any facing")
    wear_mm3_J: float = _f("mm^3/J", "specific wear of the facings: volume worn per joule of friction work",
                           default=2e-4, lo=0, hi=1, why="0 (no wear) to 1 mm^3/J, beyond a facing near its fade")
    wear_temp_ref_C: float = _f("degC", "temperature above which the specific wear grows linearly",
                                default=200.0, lo=0, hi=600, why="0 to 600 degC")
    wear_temp_gain_per_K: float = _f(
        "1/K", "relative growth of the specific wear per kelvin above clutch.wear_temp_ref_C", default=0.01, lo=0,
        hi=1, why="0 (no temperature effect) to 1 per kelvin")
    facing_area_m2: float = _f("m^2", "total friction facing area (both faces), for the worn depth",
                               default=0.06, lo=1e-3, hi=2,
                               why="1e-3 m^2 (a small motorcycle plate) to 2 m^2 (a multi-plate truck clutch)")
    stribeck_slip_rad_s: float = _f(
        "rad/s", "slip-dependent friction: characteristic slip speed s_St of the Stribeck-like curve mu(|s|) = mu_s + "
        "(mu_l - mu_s) exp(-(|s| / s_St)^delta) from the static coefficient at zero slip to the kinetic one at fast "
        "slip (0: the constant mu_s and mu_l of the paper)", default=0.0, lo=0.1, hi=1000, zero_off=True,
        why="0 (off) or 0.1 rad/s (a curve that is mu_s almost at once) to 1000 rad/s (about 9500 r/min, beyond "
            "any engagement's slip)")
    stribeck_exponent: float = _f("-", "exponent delta of the Stribeck-like curve (1: exponential, 2: Gaussian)",
                                  default=1.0, lo=0.5, hi=4,
                                  why="0.5 to 4, the range of the Stribeck exponents in the friction literature")
    mu_temp_coeff_per_K: float = _f(
        "1/K", "relative change of the friction coefficient per kelvin of plate temperature above "
        "clutch.mu_temp_ref_C (negative: fade); the factor is floored at 0.1 (0: no temperature effect)",
        default=0.0, lo=-0.01, hi=0.01,
        why="-0.01 to 0.01 per kelvin: a 100 K rise at most halves or doubles mu, beyond measured organic facings")
    mu_temp_ref_C: float = _f("degC", "plate temperature at which the friction coefficients are mu_s and mu_l",
                              default=60.0, lo=-40, hi=600, why="-40 degC to 600 degC, the plate temperature range")
    friction_substep_s: float = _f(
        "s", "with slip- or temperature-dependent friction: the plant's fixed physical sub-step; mu is frozen at the "
        "start of each and the sub-step is integrated exactly (a grid in time, independent of sim.sample_time_s)",
        default=1e-4, lo=1e-6, hi=1e-2,
        why="1 us to 10 ms; at 0.1 ms an engagement's speeds are within 1e-3 rad/s of the converged solution")
    touch_point_error_Nm: float = _f(
        "N m", "touch-point error: an engaging clutch realises its commanded capacity less this (clipped at 0; "
        "negative: more than commanded, the real kiss point earlier than the controller's); an open command stays "
        "open", default=0.0, lo=-500, hi=500,
        why="-500 to 500 N m, beyond a passenger car clutch's whole capacity error")


@dataclass(frozen=True)
class Driver:
    """Driver demand T_dem at the gearbox input (Figure 3).

    ``T_dem(t) = min(T_dem0_Nm + demand_rate_Nm_s * t, T_dem_max_Nm)``; ``T_dem0_Nm`` may not exceed
    ``T_dem_max_Nm`` (the demand would be capped from the start).
    """

    T_dem0_Nm: float = _f("N m", "demand torque at t = 0 (at most driver.T_dem_max_Nm)", **_TORQUE)
    demand_rate_Nm_s: float = _f("N m/s", "pedal torque rate (section 4.3.2)", **_RATE)
    T_dem_max_Nm: float = _f("N m", "demand torque saturation", **_TORQUE)


@dataclass(frozen=True)
class Supervisor:
    """Mode logic (section 3) and the mode-2 engine speed-up."""

    epsilon_rad_s: float = _f("rad/s", "switch trigger: mode 3 once |omega_m - omega_e| < epsilon", lo=0.1, hi=500,
                              why="0.1 to 500 rad/s (about 4800 r/min); above supervisor.lock_tol_rad_s")
    v_switch_kmh: float = _f("km/h", "vehicle speed that starts the transition (mode 1 -> 2)", lo=1, hi=200,
                             why="1 to 200 km/h")
    lock_tol_rad_s: float = _f("rad/s", "|slip| below which the clutch is taken as locked", lo=0, hi=50,
                               why="0 to 50 rad/s, and below supervisor.epsilon_rad_s (else the clutch counts as "
                                   "locked as soon as mode 3 starts)")
    mode2_T_e0_Nm: float = _f("N m", "engine torque at transition start in mode 2 (T_e0)", **_TORQUE)
    mode2_engine_rate_Nm_s: float = _f("N m/s", "engine torque ramp in mode 2", **_RATE)
    arm_lockup: bool = _f(
        "-", "in mode 3, arm the hand-over for a synchronisation inside the sample (clutch clamps, motor gives way "
        "to T_dem - T_e at that instant); false: mode 4 only from the sample after a lock-up the MPC's own clutch "
        "torque achieved", default=True, boolean=True, structural=True,
    )
    crank_capacity_Nm: float = _f(
        "N m", "clutch capacity while the clutch cranks the engine (engine.start_through_clutch); the motor adds "
        "it to the demand", default=80.0, lo=1, hi=2000,
        why="1 N m to 2000 N m; it must exceed engine.crank_drag_Nm for the engine to turn")
    handback_rate_Nm_s: float = _f(
        "N m/s", "hybrid -> electric: rate at which the engine torque moves to the torque that carries the engine "
        "itself (the motor takes the rest of the demand)", default=300.0, **_CLUTCH_RATE_S)
    release_rate_Nm_s: float = _f("N m/s", "hybrid -> electric: rate at which the clutch capacity is released",
                                  default=3000.0, **_CLUTCH_RATE_S)
    transition_timeout_s: float = _f(
        "s", "drive cycles: an electric -> hybrid transition not complete after this long is aborted (clutch "
        "opened, engine off)", default=5.0, lo=0.1, hi=60, why="0.1 s to 60 s")
    clutch_temp_max_C: float = _f(
        "degC", "drive cycles: plate temperature limit; a transition whose predicted friction heat would exceed it "
        "is refused (recorded), and an engagement that reaches it is aborted", default=250.0, lo=50, hi=600,
        why="50 degC to 600 degC; organic facings fade at 250-300 degC, sintered ones at 400-500")


@dataclass(frozen=True)
class Baseline:
    """Conventional method, eq. (32): T_m = T_dem, T_c = -k_c t, T_e = T_e0 + k_e t."""

    clutch_rate_Nm_s: float = _f("N m/s", "k_c (300 in eq. (32))", lo=0.1, hi=1e5,
                                 why="0.1 to 1e5 N m/s; 0 would never close the clutch")
    T_e0_Nm: float = _f("N m", "T_e0 in eq. (32)", **_TORQUE)
    engine_rate_Nm_s: float = _f("N m/s", "k_e (30 in eq. (32))", **_RATE)


@dataclass(frozen=True)
class Ems:
    """Energy-management rule after lock-up (mode 4)."""

    handover_s: float = _f("s", "time over which T_m + T_e is blended to T_dem after lock-up", lo=0, hi=10,
                           why="0 (at once) to 10 s")
    engine_share: float = _f("-", "share of T_dem the engine takes in mode 4", lo=0, hi=1,
                             why="a share: 0 (motor only) to 1 (engine only)")
    engine_rate_Nm_s: float = _f("N m/s", "engine torque rate towards its share", lo=0.1, hi=1e5,
                                 why="0.1 to 1e5 N m/s; 0 would never hand the demand over")


@dataclass(frozen=True)
class Actuators:
    """Actuator dynamics and limits.  Every default is "off" (the paper's ideal actuators).

    See :mod:`modeshift.plant.actuators` for the equations.
    """

    limits: bool = _f("-", "torque limits on: engine full-load curve, motor torque/power, ISG",
                      default=False, boolean=True, structural=True)
    engine_T_peak_Nm: float = _f("N m", "peak of the engine full-load curve (the curve's shape is fixed)",
                                 default=140.0, lo=1, hi=1e5,
                                 why="1 N m to 1e5 N m (1e5: effectively unlimited)")
    engine_T_min_Nm: float = _f("N m", "most negative engine + ISG torque (drag and ISG generating)",
                                default=-40.0, lo=-1e5, hi=0, why="-1e5 N m (effectively unlimited) to 0")
    isg_T_max_Nm: float = _f("N m", "ISG torque limit (start torque; added to the engine's full load)",
                             default=50.0, lo=1, hi=1e5, why="1 N m to 1e5 N m")
    motor_T_max_Nm: float = _f("N m", "traction motor torque limit below base speed", default=100.0,
                               lo=1, hi=1e5, why="1 N m to 1e5 N m (1e5: effectively unlimited)")
    motor_P_max_W: float = _f("W", "traction motor power limit (constant-power region above base speed)",
                              default=15000.0, lo=100, hi=1e9, why="100 W to 1e9 W (1e9: effectively unlimited)")
    engine_lag_s: float = _f("s", "engine torque first-order time constant (0: none)", default=0.0, **_LAG)
    engine_delay_samples: int = _f("samples", "engine torque transport delay, whole samples (0: none)",
                                   default=0, lo=0, hi=50, integer=True, structural=True,
                                   why="0 to 50 samples; each sample of delay is a state of the prediction model")
    motor_lag_s: float = _f("s", "motor torque first-order time constant (0: none)", default=0.0, **_LAG)
    clutch_lag_s: float = _f("s", "clutch normal-force first-order time constant (0: none)", default=0.0, **_LAG)
    clutch_force_rate_N_s: float = _f("N/s", "clutch normal-force rate limit (0: none)", default=0.0,
                                      lo=1, hi=1e9, zero_off=True, why="0 (none) or 1 N/s to 1e9 N/s")
    idle_governor_Nms_rad: float = _f("N m s/rad", "idle governor gain: torque added per rad/s below idle (0: none)",
                                      default=0.0, lo=0, hi=100, why="0 (none) to 100 N m per rad/s")
    isg_start: bool = _f("-", "the ISG cranks the engine from standstill to idle at isg_T_max_Nm "
                         "(false: the start is instantaneous, as the paper)", default=False, boolean=True,
                         structural=True)
    stall_rpm: float = _f(
        "r/min", "a running engine below this speed has stalled (Plant.stalled; compare: engine_stalled)",
        default=400.0, lo=1, hi=2000, why="1 to 2000 r/min, and below engine.idle_rpm (else an idling engine "
                                          "counts as stalled)",
    )
    lockup_rule: bool = _f(
        "-", "the clutch actuator's lock-up rule: once |w_e - w_m| has stayed under actuators.lockup_slip_rad_s for "
        "actuators.lockup_dwell_s, an engaging clutch is closed at its largest capacity (any strategy)",
        default=False, boolean=True, structural=True,
        why="off: the paper's plant; on: static friction holds at synchronisation whatever the strategy commands "
            "(modelling choice, docs/benchmark.md)")
    lockup_slip_rad_s: float = _f(
        "rad/s", "slip band delta of the lock-up rule (true shaft speeds at the sample instants)", default=2.0,
        lo=0.01, hi=50, why="0.01 to 50 rad/s (0.1 to 480 r/min); default 2 rad/s (19 r/min): a modelling choice, "
                            "twenty times the 0.1 rad/s speed noise of the realistic scenarios and well under the "
                            "100-200 rad/s slip of a mode transition")
    lockup_dwell_s: float = _f(
        "s", "how long |slip| must stay under the band before the rule closes the clutch (0: at once)",
        default=0.02, lo=0, hi=1, why="0 to 1 s; default 20 ms: a modelling choice, two samples of the paper's "
                                      "10 ms controller, long enough not to act on a slip passing through zero")


@dataclass(frozen=True)
class Sensors:
    """Speed sensors (both shafts).  Defaults are ideal sensors."""

    noise_std_rad_s: float = _f("rad/s", "white noise std of each speed reading (0: none)", default=0.0, **_SENSOR)
    resolution_rad_s: float = _f("rad/s", "quantisation step of each speed reading (0: none)", default=0.0,
                                 **_SENSOR)
    seed: int = _f("-", "seed of the sensor noise (Plant.reset(seed) overrides it)", default=0, lo=0,
                   hi=2**31 - 1, integer=True, structural=True, why="a 31-bit seed")


@dataclass(frozen=True)
class Sim:
    """Simulation horizon and the controller sample time.

    ``sim.duration_s`` is a whole number of samples, at least 2 and at most
    :data:`MAX_SAMPLES` (1,000,000).
    """

    sample_time_s: float = _f("s", "controller sample time T_s", lo=1e-4, hi=0.1, structural=True,
                              why="0.1 ms (a 10 kHz control task) to 100 ms: a transition lasts 0.2-0.5 s, a "
                                  "slower controller sees it in a sample or two; with sim.duration_s at most "
                                  f"{MAX_SAMPLES:,} samples per run (about 45 us each)")
    duration_s: float = _f("s", f"simulated horizon: a whole number of samples, 2 to {MAX_SAMPLES:,} of them",
                           lo=0, lo_open=True, hi=3600, structural=True,
                           why="up to an hour, a whole number of samples of sim.sample_time_s, at least 2 and at "
                               f"most {MAX_SAMPLES:,} of them")
    v0_kmh: float = _f("km/h", "vehicle speed at t = 0", lo=0.1, hi=200, why="0.1 to 200 km/h")
    engine_idle_at_start: bool = _f(
        "-", "engine already started and idling at t = 0 (else off until the transition starts)",
        boolean=True, structural=True,
    )
    start: str = _f(
        "-", "the state at t = 0: rest (the actuators at rest, the controller's previous command zero) or "
        "steady-ev (driving electrically at the initial demand: the motor and its lag state deliver "
        "driver.T_dem0_Nm, the half-shaft wound up to carry it, the controller's previous command that torque)",
        default="rest", choices=("rest", "steady-ev"), structural=True,
        why="rest: the actuators at rest at t = 0; steady-ev: the car was driving in electric mode before the "
            "transition (a transition that starts at t = 0 then starts from that drive)",
        provenance="assumed: rest, the paper states no state before the transition")
    accelerometer_rate_Hz: float = _f(
        "Hz", "measurement rate of the cabin accelerometer (metric cabin_jerk_max_m_s3), independent of T_s",
        default=1000.0, lo=1000, hi=10000, structural=True,
        why="1 to 10 kHz: at least ten times the 100 Hz band limit of ISO 2631-1's W_d weighting, so that the "
            "metric agrees within 1 % over the range")


SECTIONS: dict[str, type] = {
    "vehicle": Vehicle,
    "road": Road,
    "driveline": Driveline,
    "engine": Engine,
    "clutch": Clutch,
    "driver": Driver,
    "controller": Controller,
    "supervisor": Supervisor,
    "baseline": Baseline,
    "ems": Ems,
    "sim": Sim,
    "actuators": Actuators,
    "sensors": Sensors,
    "cycle": Cycle,
}
"""Sections by name: the scenario's own, and (before ``cycle``) the laws' (:func:`.law_sections.register_section`)."""

def specs_of_sections() -> dict[str, FieldSpec]:
    """Every value of :data:`SECTIONS` by dotted name, made from the sections' fields (what :data:`SPECS` holds)."""
    out: dict[str, FieldSpec] = {}
    for sec, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            md = dict(f.metadata)
            out[f"{sec}.{f.name}"] = FieldSpec(section=sec, name=f.name, **md)
    return out


def field_specs() -> dict[str, FieldSpec]:
    """All scenario values by dotted name: a new dict of :data:`SPECS`' (frozen) specs.

    Examples
    --------
    >>> from modeshift.scenario import field_specs
    >>> field_specs()["vehicle.mass_kg"].unit
    'kg'
    """
    return dict(SPECS)


def _defaults() -> dict[str, Any]:
    return {f"{sec}.{f.name}": f.default for sec, cls in SECTIONS.items() for f in dataclasses.fields(cls)
            if f.default is not dataclasses.MISSING}


SPECS = specs_of_sections()
"""All scenario values by dotted name (the laws' sections' too, once registered)."""

DEFAULTS: dict[str, Any] = _defaults()
"""Values that may be left out of a scenario file (optional features, off by default; every law field)."""

def known_keys_hint(key: str) -> str:
    """The dotted names of ``key``'s section (or the sections), for an "allowed:" message.

    Parameters
    ----------
    key : str
        A dotted name that is not known.
    """
    sec = key.split(".", 1)[0]
    names = [k for k in SPECS if k.startswith(sec + ".")]
    if names:
        return ", ".join(names) + " (modeshift params lists them)"
    return "sections " + ", ".join(SECTIONS) + " (modeshift params lists every value)"
