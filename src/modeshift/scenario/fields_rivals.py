"""Scenario sections of the literature's rival strategies (docs/benchmark.md): one section of free gains each."""

from __future__ import annotations

from dataclasses import dataclass

from .fieldspec import _WEIGHT, _f

__all__ = ["Sync", "Mrc", "TwoMpc", "Smc", "LurchFree"]

# ---- the literature's rival strategies (docs/benchmark.md); every value has a default, so that
# ---- a scenario file need not name them

_BANDWIDTH = dict(lo=0.5, hi=100, why="0.5 rad/s (a loop slower than the transition) to 100 rad/s: above about a "
                  "third of the 10 ms sample's Nyquist rate (314 rad/s) a sampled loop with actuator lags is unstable")
_CAPACITY = dict(lo=0, hi=2000, why="0 (clutch open until the clamp) to 2000 N m, beyond any car clutch; the law "
                 "clips it to the clutch's mu_s F_c,max R_c")
_CLUTCH_RATE = dict(lo=1, hi=1e5, why="1 N m/s (a clutch that barely closes in a transition) to 1e5 N m/s (a step "
                    "within one 10 ms sample)")


@dataclass(frozen=True)
class Sync:
    """``sync-compensation``: engine speed control to the motor speed, slip-scheduled clutch, motor compensation."""

    speed_bandwidth_rad_s: float = _f(
        "rad/s", "natural frequency w_n of the engine speed loop (PI gains K_p = 2 zeta w_n J'_e, K_i = w_n^2 J'_e, "
        "zeta = 0.7)", default=3.0, **_BANDWIDTH)
    capacity_Nm: float = _f("N m", "clutch capacity the slip-scheduled profile reaches at zero slip", default=40.0,
                            **_CAPACITY)
    slip_band_rad_s: float = _f("rad/s", "slip below which the clutch capacity starts to rise (linearly in the slip)",
                                default=10.0, lo=0.1, hi=500,
                                why="0.1 rad/s (closing only at synchronisation) to 500 rad/s (about 4800 r/min)")


@dataclass(frozen=True)
class Mrc:
    """``mrc``: model matching of both speeds to the reference model (26)-(27) by state feedback."""

    motor_bandwidth_rad_s: float = _f(
        "rad/s", "natural frequency of the motor speed's tracking-error poles (damping 0.7, with integral action)",
        default=4.0, **_BANDWIDTH)
    engine_bandwidth_rad_s: float = _f(
        "rad/s", "natural frequency of the engine speed's tracking-error poles (damping 0.7, with integral action)",
        default=12.0, **_BANDWIDTH)
    clutch_rate_Nm_s: float = _f("N m/s", "clutch capacity ramp from the mode-3 entry (known to both channels)",
                                 default=300.0, **_CLUTCH_RATE)


@dataclass(frozen=True)
class TwoMpc:
    """``two-mpc``: one single-input MPC per shaft (engine torque, motor torque), prescribed clutch ramp."""

    r_engine: float = _f("(rad/s)^2/(N m)^2", "weight on Delta T_e of the engine MPC (horizons controller.N_p, N_c)",
                         default=0.03, **_WEIGHT)
    r_motor: float = _f("(rad/s)^2/(N m)^2", "weight on Delta T_m of the motor MPC (horizons controller.N_p, N_c)",
                        default=0.01, **_WEIGHT)
    clutch_rate_Nm_s: float = _f("N m/s", "prescribed clutch capacity ramp from the mode-3 entry", default=300.0,
                                 **_CLUTCH_RATE)


@dataclass(frozen=True)
class Smc:
    """``smc``: sliding-mode control of the slip speed by the engine torque, with a boundary layer."""

    reaching_rate_rad_s2: float = _f(
        "rad/s^2", "switching gain eta: the slip acceleration outside the boundary layer (fixed, no fuzzy "
        "adaptation)", default=100.0, lo=1, hi=1e4,
        why="1 rad/s^2 (a reaching phase of seconds) to 1e4 rad/s^2 (4000 N m on a 0.4 kg m^2 engine)")
    boundary_layer_rad_s: float = _f(
        "rad/s", "boundary-layer width Phi of sat(s / Phi) (the law uses at least eta T_s, the discrete limit)",
        default=1.5, lo=1e-3, hi=100, why="1e-3 rad/s (below any speed sensor's resolution) to 100 rad/s")
    capacity_Nm: float = _f("N m", "clutch capacity held from the mode-3 entry to the lock-up", default=10.0,
                            **_CAPACITY)
    motor_bandwidth_rad_s: float = _f(
        "rad/s", "gain k_v of the motor's pull towards the reference-model speed (1/s)", default=5.0, **_BANDWIDTH)


@dataclass(frozen=True)
class LurchFree:
    """``lurch-free``: planned slip trajectory to zero slip with zero slip rate (no-lurch condition)."""

    sync_time_s: float = _f("s", "planned slip duration from the mode-3 entry to the synchronisation",
                            default=0.25, lo=0.02, hi=5,
                            why="2 samples of 10 ms to 5 s; the law shortens it where the planned slip would "
                                "overshoot zero")
    slip_bandwidth_rad_s: float = _f("rad/s", "gain of the slip's feedback about the plan (1/s)", default=20.0,
                                     **_BANDWIDTH)
    capacity_Nm: float = _f("N m", "clutch capacity at the planned synchronisation (ramped up over the plan)",
                            default=20.0, **_CAPACITY)
    motor_bandwidth_rad_s: float = _f(
        "rad/s", "gain k_v of the motor's pull towards the reference-model speed (1/s)", default=5.0, **_BANDWIDTH)
