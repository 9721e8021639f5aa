/* ms_physics_inline.h - the bodies of the physics rules of ms_physics.h for the core's own loops (inlined where a
 * closed loop calls them every sample); physics.c defines the binding's functions with them, so each rule is
 * written once.  Not part of the binding. */
#ifndef MS_PHYSICS_INLINE_H
#define MS_PHYSICS_INLINE_H

#include <math.h>
#include "ms_physics.h"

#define MS_RPM_PER_RAD_S (60.0 / (2.0 * M_PI))

/* the slope of each stretch of the full-load table, (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]) (physics.c fills it
   when the module is loaded) */
extern double ms_full_load_slope[MS_FULL_LOAD_POINTS - 1];

static inline double ms_np_minimum(double a, double b) {
    if (isnan(a)) return a;
    if (isnan(b)) return b;
    return (a <= b) ? a : b;
}

static inline double ms_np_maximum(double a, double b) {
    if (isnan(a)) return a;
    if (isnan(b)) return b;
    return (a >= b) ? a : b;
}

/* engine full-load torque T_peak s(n_e), interpolated linearly in r/min as numpy.interp does; the speed's sign is
   ignored; below the first and above the last tabulated speed the end values hold */
static inline double ms_full_load_inline(double T_peak_Nm, double omega_e_rad_s) {
    double n = fabs(omega_e_rad_s) * MS_RPM_PER_RAD_S;
    const double *xp = ms_full_load_rpm, *fp = ms_full_load_shape;
    const int last = MS_FULL_LOAD_POINTS - 1;
    if (n <= xp[0]) return T_peak_Nm * fp[0];
    if (n >= xp[last]) return T_peak_Nm * fp[last];
    int j = 0;
    while (xp[j + 1] <= n) j++;
    double slope = ms_full_load_slope[j]; /* (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) */
    return T_peak_Nm * (slope * (n - xp[j]) + fp[j]);
}

/* traction motor torque limit min(T_max, P_max / |w_m|): constant torque below the base speed P_max / T_max,
   constant power above it (numpy's minimum and maximum: NaN propagates) */
static inline double ms_motor_limit_inline(double T_max_Nm, double P_max_W, double omega_m_rad_s) {
    return ms_np_minimum(T_max_Nm, P_max_W / ms_np_maximum(fabs(omega_m_rad_s), 1e-9));
}

#endif
