/* ms_limiter.c - the output limiter and the actuator limits (modeshift.control.limiter, modeshift.physics).
 * The package's own source, shipped unchanged; constants from ms_config.h. */
#include "ms_internal.h"

/* full-load curve of the engine: modeshift.physics */
static const ms_real FULL_LOAD_RPM[FULL_LOAD_N] = MS_FULL_LOAD_RPM_INIT;
static const ms_real FULL_LOAD_SHAPE[FULL_LOAD_N] = MS_FULL_LOAD_SHAPE_INIT;

/* full-load torque T_peak s(n_e), s interpolated linearly in r/min (numpy.interp's arithmetic) */
static ms_real engine_full_load(ms_real T_peak, ms_real w_e)
{
    ms_real n = ms_abs(w_e) * RPM_PER_RAD_S;
    ms_real slope;
    int j = 0;
    if (n <= FULL_LOAD_RPM[0]) return T_peak * FULL_LOAD_SHAPE[0];
    if (n >= FULL_LOAD_RPM[FULL_LOAD_N - 1]) return T_peak * FULL_LOAD_SHAPE[FULL_LOAD_N - 1];
    while (FULL_LOAD_RPM[j + 1] <= n) ++j;
    slope = (FULL_LOAD_SHAPE[j + 1] - FULL_LOAD_SHAPE[j]) / (FULL_LOAD_RPM[j + 1] - FULL_LOAD_RPM[j]);
    return T_peak * (slope * (n - FULL_LOAD_RPM[j]) + FULL_LOAD_SHAPE[j]);
}

/* motor torque limit min(T_max, P_max / |w_m|): constant torque, then constant power */
static ms_real motor_torque_limit(ms_real T_max, ms_real P_max, ms_real w_m)
{
    ms_real a = ms_abs(w_m);
    ms_real lim;
    if (!(a >= (ms_real)1e-9)) a = (ms_real)1e-9;
    lim = P_max / a;
    return lim < T_max ? lim : T_max;
}

/* magnitude bounds of [T_m, T_c, T_e] at the measured speeds into out[o_lo:+3], out[o_hi:+3] */
MS_SHARED void ms_magnitude_bounds(const ms_real *sp, ms_real wm, ms_real we, int slipping, ms_real *out, int o_lo,
                                   int o_hi)
{
    int i;
    for (i = 0; i < 3; ++i) {
        out[o_lo + i] = sp[SP_LO0 + i];
        out[o_hi + i] = sp[SP_HI0 + i];
    }
    if (sp[SP_LIMITS] != 0) {
        ms_real lim = motor_torque_limit(sp[SP_TM_MAX], sp[SP_PM_MAX], wm);
        out[o_lo] = -lim;
        out[o_hi] = lim;
        out[o_lo + 2] = sp[SP_TE_MIN];
        out[o_hi + 2] = engine_full_load(sp[SP_TE_PEAK], we) + sp[SP_T_ISG];
    }
    if (slipping) {
        ms_real slip = we - wm;
        if (ms_abs(slip) > sp[SP_DEADBAND]) {
            if (slip > 0) {
                out[o_lo + 1] = 0;  /* engine faster: T_c >= 0 (eq. (5)) */
            } else if (slip < 0) {
                out[o_hi + 1] = 0;  /* engine slower: T_c <= 0 */
            }
        }
    }
}

/* w[o_u:+3] projected on the rate window around w[o_prev:+3] and the bounds, into w[o_out:+3] */
MS_SHARED void ms_project(const ms_real *sp, ms_real *w, int o_u, int o_prev, int o_lo, int o_hi, int o_out)
{
    int i;
    for (i = 0; i < 3; ++i) {
        ms_real du = sp[SP_DU + i];
        ms_real lo = w[o_lo + i];
        ms_real hi = w[o_hi + i];
        ms_real rlo = ms_max(lo, w[o_prev + i] - du);
        ms_real rhi = ms_min(hi, w[o_prev + i] + du);
        if (rlo > rhi) {
            rlo = lo;
            rhi = hi;
        }
        w[o_out + i] = ms_min(ms_max(w[o_u + i], rlo), rhi);
    }
}

/* the output limiter on one command; the mode-4 clamp is exempt from the clutch rate bound */
MS_SHARED void ms_limit_command(const ms_real *sp, ms_real *ss, ms_real wm, ms_real we, ms_real *cmd, ms_real *wk)
{
    int mode = (int)cmd[C_MODE];
    int i;
    for (i = 0; i < 3; ++i) wk[W_LUPREV + i] = ss[SS_LIMPREV + i];
    /* entering mode 4: the armed commands were in force since the synchronisation */
    if (mode != MODE_SLIP && (int)ss[SS_MODEPREV] == MODE_SLIP && !ms_isnan(ss[SS_ARMPREV + 1])) {
        for (i = 0; i < 3; ++i) wk[W_LUPREV + i] = ss[SS_ARMPREV + i];
    }
    ss[SS_MODEPREV] = mode;
    ms_magnitude_bounds(sp, wm, we, mode == MODE_SLIP, wk, W_LO, W_HI);
    wk[W_LU] = cmd[C_TM];
    wk[W_LU + 1] = cmd[C_TC];
    wk[W_LU + 2] = cmd[C_TE];
    if (mode > MODE_SLIP) wk[W_LUPREV + 1] = wk[W_LU + 1];
    ms_project(sp, wk, W_LU, W_LUPREV, W_LO, W_HI, W_LIM);
    for (i = 0; i < 3; ++i) {
        ss[SS_UPREV + i] = wk[W_LIM + i];
        ss[SS_LIMPREV + i] = wk[W_LIM + i];
    }
    if (sp[SP_LAW_DESIGN] != 0) {
        /* a controller that models its lagging actuators arms no lock-up inside a sample */
        for (i = 0; i < 3; ++i) ss[SS_ARMED + i] = MS_NAN;
        cmd[C_LKM] = MS_NAN;
        cmd[C_LKC] = MS_NAN;
        cmd[C_LKE] = MS_NAN;
    } else if (!ms_isnan(cmd[C_LKC])) {
        wk[W_LO + 1] = -sp[SP_CAP];
        wk[W_HI + 1] = sp[SP_CAP];
        for (i = 0; i < 3; ++i) {
            ms_real a = cmd[C_LKM + i];
            a = ms_isnan(a) ? 0 : a;
            a = ms_min(ms_max(a, wk[W_LO + i]), wk[W_HI + i]);
            ss[SS_ARMED + i] = a;
            cmd[C_LKM + i] = a;
        }
    }
    for (i = 0; i < 3; ++i) ss[SS_ARMPREV + i] = ss[SS_ARMED + i];
    cmd[C_TM] = wk[W_LIM];
    cmd[C_TC] = wk[W_LIM + 1];
    cmd[C_TE] = wk[W_LIM + 2];
}
