"""The scenario section of drive cycles (``modeshift cycle``): driver, energy manager, battery, fuel."""

from __future__ import annotations

from dataclasses import dataclass

from .fieldspec import _f

__all__ = ["Cycle"]


@dataclass(frozen=True)
class Cycle:
    """Drive cycles (``modeshift cycle``): driver model, rule-based energy manager, battery, fuel.

    Unused by a single transition.  ``docs/cycles.md`` gives the equations and each value's provenance.
    """

    driver_tau_s: float = _f(
        "s", "time constant of the driver's critically damped look-ahead filter of the speed trace (the driver looks "
        "2 tau ahead)", default=0.4, lo=0.05, hi=5, why="0.05 s (a robot driver) to 5 s (a very lazy one)")
    driver_kp_Nm_s_m: float = _f("N m s/m", "driver's proportional gain: demand at the gearbox input per m/s of "
                                 "speed error", default=300.0, lo=0, hi=1e5, why="0 (feedforward only) to 1e5")
    driver_ki_Nm_m: float = _f("N m/m", "driver's integral gain: demand per metre of accumulated distance error",
                               default=150.0, lo=0, hi=1e5, why="0 (no integral action) to 1e5")
    hybrid_on_kmh: float = _f("km/h", "energy manager: speed above which the engine is wanted", default=50.0,
                              lo=5, hi=250, why="5 km/h to 250 km/h")
    hybrid_off_kmh: float = _f("km/h", "energy manager: speed below which electric drive is wanted again (below "
                               "cycle.hybrid_on_kmh: the hysteresis)", default=40.0, lo=5, hi=250,
                               why="5 km/h to 250 km/h, below cycle.hybrid_on_kmh")
    hybrid_on_Nm: float = _f("N m", "energy manager: demand at the gearbox input above which the engine is wanted "
                             "(above cycle.hybrid_min_kmh)", default=150.0, lo=0, hi=2000,
                             why="0 to 2000 N m; below the motor's limit minus supervisor.crank_capacity_Nm keeps "
                                 "the cranking compensated")
    hybrid_off_Nm: float = _f("N m", "energy manager: demand below which electric drive is wanted again (below "
                              "cycle.hybrid_on_Nm)", default=80.0, lo=-2000, hi=2000, why="-2000 to 2000 N m")
    hybrid_min_kmh: float = _f(
        "km/h", "lowest speed at which the engine may drive (the locked engine turns at the motor speed); below it "
        "electric drive is forced", default=25.0, lo=1, hi=200,
        why="1 km/h to 200 km/h; with the engine locked it must keep the engine above its idle speed")
    min_dwell_s: float = _f("s", "energy manager: least time in a mode before it orders the other one "
                            "(forced changes excepted)", default=4.0, lo=0, hi=600, why="0 to 600 s")
    battery_kWh: float = _f("kWh", "usable battery energy (state of charge 0 to 1)", default=1.5, lo=0.05, hi=500,
                            why="0.05 kWh (a mild hybrid's pack) to 500 kWh (an electric truck's)")
    soc0: float = _f("-", "state of charge at the start of the cycle", default=0.6, lo=0, hi=1, why="a fraction")
    soc_min: float = _f("-", "lowest state of charge: below it the engine is wanted (charging) wherever it may run",
                        default=0.4, lo=0, hi=1, why="a fraction, below cycle.soc_max")
    soc_max: float = _f("-", "highest state of charge: above it the motor does not recuperate (friction brakes)",
                        default=0.8, lo=0, hi=1, why="a fraction, above cycle.soc_min")
    soc_target: float = _f("-", "charge-sustaining target of the state of charge: below it the engine's load point "
                           "is raised to charge, above it lowered", default=0.6, lo=0, hi=1,
                           why="a fraction, between cycle.soc_min and cycle.soc_max")
    charge_Nm: float = _f("N m", "largest load-point shift of the engine in hybrid drive (charge-sustaining): at "
                          "cycle.soc_min and below it charges with this much extra torque, in proportion to the "
                          "distance from cycle.soc_target in between, and gives as much less at cycle.soc_max",
                          default=80.0, lo=0, hi=500, why="0 to 500 N m")
    crank_min_Nm: float = _f("N m", "least clutch capacity while the clutch cranks the engine in a drive cycle: the "
                             "capacity is cut to the motor's headroom above the driver's demand, but not below this",
                             default=40.0, lo=1, hi=2000,
                             why="1 N m to 2000 N m, above engine.crank_drag_Nm to be of use; the smaller of it and "
                                 "supervisor.crank_capacity_Nm applies")
    motor_eff: float = _f("-", "traction motor and inverter efficiency (both directions)", default=0.9, lo=0.5,
                          hi=1, why="0.5 to 1; permanent-magnet drives reach 0.85-0.95 over a cycle")
    battery_eff: float = _f("-", "battery efficiency, charge and discharge alike (coulombic times voltage)",
                            default=0.95, lo=0.5, hi=1, why="0.5 to 1; lithium-ion packs 0.92-0.98")
    regen_max_Nm: float = _f("N m", "largest recuperation torque of the motor (magnitude)", default=150.0, lo=0,
                             hi=2000, why="0 (no recuperation) to 2000 N m")
    regen_min_kmh: float = _f("km/h", "below this speed the friction brakes take over the braking", default=5.0,
                              lo=0, hi=50, why="0 to 50 km/h")
    engine_eta_ind: float = _f("-", "engine indicated efficiency e of the Willans line (fuel power = (T_e + "
                               "T_fric + b_e w) w / e)", default=0.36, lo=0.1, hi=0.6,
                               why="0.1 to 0.6; gasoline engines 0.33-0.40, diesels 0.40-0.45")
    engine_friction_Nm: float = _f("N m", "engine friction and pumping torque T_fric of the Willans line "
                                   "(besides b_e w)", default=12.0, lo=0, hi=500, why="0 to 500 N m")
    fuel_lhv_MJ_kg: float = _f("MJ/kg", "lower heating value of the fuel", default=43.0, lo=10, hi=130,
                               why="10 MJ/kg (methanol 20) to 130 MJ/kg (hydrogen 120)")
    fuel_density_kg_l: float = _f("kg/l", "fuel density (litres in the results)", default=0.745, lo=0.05, hi=1.2,
                                  why="0.05 to 1.2 kg/l; gasoline 0.72-0.77, diesel 0.82-0.85")
