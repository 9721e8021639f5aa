/* Physics rules the plant and the controllers share (ms_physics.h). */
#include <math.h>
#include "ms_physics.h"
#include "ms_physics_inline.h"

_Static_assert(MS_FULL_LOAD_POINTS == 7, "the full-load table has 7 points");

const double ms_full_load_rpm[7] = MS_FULL_LOAD_RPM_VALUES;
const double ms_full_load_shape[7] = MS_FULL_LOAD_SHAPE_VALUES;

double ms_full_load_slope[MS_FULL_LOAD_POINTS - 1];

/* the stretches' slopes, once when the module is loaded (the expression each interpolation computed) */
__attribute__((constructor)) static void full_load_slopes(void) {
    const double *xp = ms_full_load_rpm, *fp = ms_full_load_shape;
    for (int j = 0; j < MS_FULL_LOAD_POINTS - 1; j++) ms_full_load_slope[j] = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
}

double ms_engine_full_load_Nm(double T_peak_Nm, double omega_e_rad_s) {
    return ms_full_load_inline(T_peak_Nm, omega_e_rad_s);
}

double ms_motor_torque_limit_Nm(double T_max_Nm, double P_max_W, double omega_m_rad_s) {
    return ms_motor_limit_inline(T_max_Nm, P_max_W, omega_m_rad_s);
}

double ms_lag_zoh(double y0, double u, double tau_s, double h_s, double *y_end) {
    /* ybar = u + (y0 - u) (tau/h)(1 - e^{-h/tau}), y(h) = u + (y0 - u) e^{-h/tau}; tau = 0: (u, u) */
    if (tau_s <= 0.0) {
        *y_end = u;
        return u;
    }
    double r = h_s / tau_s;
    double frac = -expm1(-r) / r;
    *y_end = u + (y0 - u) * exp(-r);
    return u + (y0 - u) * frac;
}
