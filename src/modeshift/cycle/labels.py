"""Readable labels of a drive cycle's results, for the terminal table and the HTML report."""

from __future__ import annotations

__all__ = ["CYCLE_LABELS"]

CYCLE_LABELS: dict[str, str] = {
    "status": "run status",
    "n_ev_to_hybrid": "electric -> hybrid, ISG start",
    "n_clutch_start": "electric -> hybrid, clutch start",
    "n_hybrid_to_ev": "hybrid -> electric",
    "n_aborted": "transitions aborted",
    "n_refused": "transitions refused (clutch temperature)",
    "jerk_p50_m_s3": "max |jerk| of a transition, median (m/s³)",
    "jerk_max_m_s3": "max |jerk| of a transition, worst (m/s³)",
    "n_jerk_over_10": "transitions over 10 m/s³",
    "n_jerk_over_17_64": "transitions over 17.64 m/s³",
    "friction_work_total_J": "clutch friction work W_sl, total (J)",
    "friction_work_worst_J": "clutch friction work W_sl, worst transition (J)",
    "clutch_temp_peak_C": "clutch temperature, peak (°C)",
    "wear_mm3": "facing wear (mm³)",
    "wear_depth_um": "facing wear depth (µm)",
    "trace_error_rms_m_s": "speed-trace error, RMS (m/s)",
    "trace_error_max_m_s": "speed-trace error, max (m/s)",
    "torque_shortfall_max_Nm": "torque shortfall T_req - T_m - T_c in a transition, max (N m)",
    "motor_drive_kWh": "motor, driving (kWh)",
    "motor_regen_kWh": "motor, recuperating (kWh)",
    "engine_kWh": "engine work (kWh)",
    "battery_out_kWh": "battery, discharged (kWh)",
    "battery_in_kWh": "battery, charged (kWh)",
    "soc_end": "state of charge at the end",
    "soc_min": "state of charge, lowest",
    "soc_max": "state of charge, highest",
    "delta_soc": "state of charge, end minus start",
    "fuel_kg": "fuel (kg)",
    "fuel_l_100km": "fuel (l/100 km)",
    "fuel_kg_soc_corrected": "fuel corrected for ΔSOC, equivalent fuel (kg)",
    "fuel_l_100km_soc_corrected": "fuel corrected for ΔSOC, equivalent fuel (l/100 km)",
    "engine_eta_mean": "engine brake efficiency, mean (ΔSOC correction)",
    "brake_kWh": "friction brakes (kWh)",
    "time_hybrid_s": "time in hybrid drive (s)",
    "distance_km": "distance driven (km)",
}
