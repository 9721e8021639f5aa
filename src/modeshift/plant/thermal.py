"""Lumped thermal model of the clutch plates and an energy-based wear estimate, one sample at a time.

Thermal model (one node: the plates that take the friction heat)::

    C dT/dt = P_f - G (T - T_h)

with ``C`` the plates' heat capacity (``clutch.heat_capacity_J_K``), ``G`` the conductance to the housing
(``clutch.cooling_W_K``, convection), ``T_h`` the housing temperature (``clutch.housing_temp_C``) and
``P_f`` the friction power.  The plant integrates the friction work ``W_sl`` of eq. (31) exactly over each
sample (:mod:`.native`); the heat enters as its mean power ``P_f = W_sl / h`` held over the sample, and the
node is integrated exactly for that held input (zero-order hold)::

    T(h) = T_inf + (T(0) - T_inf) exp(-G h / C),   T_inf = T_h + P_f / G

(``T(h) = T(0) + W_sl / C`` for ``G = 0``).  The heat given to the housing over the sample is
``Q = W_sl - C (T(h) - T(0))``, so that over a run ``C (T_end - T_0) + sum Q = W_sl`` exactly: all the
friction work becomes heat.

Wear (energy-based, Archard-like): the facing volume worn over a sample is
``dV = k_w (1 + beta max(0, T_bar - T_ref)) W_sl`` with the specific wear ``k_w`` (``clutch.wear_mm3_J``)
growing linearly by ``beta`` (``clutch.wear_temp_gain_per_K``) above ``T_ref`` (``clutch.wear_temp_ref_C``),
``T_bar`` the sample's mean of the start and end temperatures; the worn depth is ``V / A`` with the facing
area ``A`` (``clutch.facing_area_m2``).

The C is ``src/modeshift/csrc/plant/thermal.c``; the drive-cycle loop calls it from compiled code
(:mod:`.native`), the functions below from Python.
"""

from __future__ import annotations

from .. import native

__all__ = ["thermal_decay", "clutch_thermal_step", "wear_step"]


def thermal_decay(heat_capacity_J_K: float, cooling_W_K: float, h_s: float) -> float:
    """``exp(-G h / C)``: the share of the plates' excess temperature left after one sample.

    Parameters
    ----------
    heat_capacity_J_K : float
        Heat capacity ``C`` of the plates, J/K.
    cooling_W_K : float
        Conductance ``G`` to the housing, W/K.
    h_s : float
        Sample time, s.
    """
    return float(native.lib.ms_thermal_decay(heat_capacity_J_K, cooling_W_K, h_s))


def clutch_thermal_step(T_C: float, W_J: float, h_s: float, C_J_K: float, G_W_K: float, T_h_C: float,
                        decay: float) -> tuple[float, float]:
    """Plate temperature after a sample with friction work ``W_J``, and the heat given to the housing (J).

    Parameters
    ----------
    T_C : float
        Plate temperature at the start of the sample, degC.
    W_J : float
        Friction work of the sample (eq. (31)), J.
    h_s : float
        Sample time, s.
    C_J_K : float
        Heat capacity ``C`` of the plates, J/K.
    G_W_K : float
        Conductance ``G`` to the housing, W/K.
    T_h_C : float
        Housing temperature ``T_h``, degC.
    decay : float
        :func:`thermal_decay` of the same ``C``, ``G``, ``h``.
    """
    heat = native.ffi.new("double *")
    T1 = native.lib.ms_clutch_thermal_step(T_C, W_J, h_s, C_J_K, G_W_K, T_h_C, decay, heat)
    return float(T1), float(heat[0])


def wear_step(W_J: float, T0_C: float, T1_C: float, k_mm3_J: float, T_ref_C: float, beta_per_K: float) -> float:
    """Facing volume worn over a sample, mm^3 (module docstring).

    Parameters
    ----------
    W_J : float
        Friction work of the sample, J.
    T0_C, T1_C : float
        Plate temperature at the start and at the end of the sample, degC.
    k_mm3_J : float
        Specific wear ``k_w``, mm^3/J.
    T_ref_C : float
        Temperature ``T_ref`` above which the specific wear grows, degC.
    beta_per_K : float
        Growth ``beta`` of the specific wear per K above ``T_ref``, 1/K.
    """
    return float(native.lib.ms_wear_step(W_J, T0_C, T1_C, k_mm3_J, T_ref_C, beta_per_K))
