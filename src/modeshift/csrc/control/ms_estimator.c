/* ms_estimator.c - the disturbance observer (modeshift.control.observer): a steady-state Kalman filter of
 * z = [w_m, w_e, d_m, d_e].  The package's own source, shipped unchanged; constants from ms_config.h. */
#include "ms_internal.h"

static void observer_update(const ms_real *sp, ms_real *ss, ms_real y0, ms_real y1, ms_real *wk)
{
    int r, q;
    ms_real i0, i1;
    if (ss[SS_ZINIT] == 0) {
        wk[W_ZP] = y0;
        wk[W_ZP + 1] = y1;
        wk[W_ZP + 2] = 0;
        wk[W_ZP + 3] = 0;
    } else {
        for (r = 0; r < 4; ++r) {  /* z^- = A zhat + B u + e */
            ms_real a = 0;
            ms_real b = 0;
            for (q = 0; q < 4; ++q) a += sp[SP_EA + 4 * r + q] * ss[SS_Z + q];
            for (q = 0; q < 3; ++q) b += sp[SP_EB + 3 * r + q] * wk[W_OU + q];
            wk[W_ZP + r] = a + b + sp[SP_EE + r];
        }
    }
    i0 = y0 - wk[W_ZP];
    i1 = y1 - wk[W_ZP + 1];
    for (r = 0; r < 4; ++r) {  /* zhat = z^- + L (y - C z^-) */
        ss[SS_Z + r] = wk[W_ZP + r] + (sp[SP_EL + 2 * r] * i0 + sp[SP_EL + 2 * r + 1] * i1);
    }
    ss[SS_ZINIT] = 1;
}

MS_SHARED void ms_estimator_pre(const ms_real *sp, ms_real *ss, int has_means, ms_real y0, ms_real y1, ms_real *wk,
                                ms_real *wm, ms_real *we)
{
    int mode = (int)ss[SS_MODE];
    int i;
    ms_real z0, z1, z2, z3;
    for (i = 0; i < 3; ++i) wk[W_OU + i] = ss[SS_CMDPREV + i];
    if (mode != MODE_SLIP) wk[W_OU + 1] = 0;     /* clutch open before mode 3 */
    if (mode < MODE_SPEEDUP) wk[W_OU + 2] = 0;   /* engine off in mode 1 */
    if (has_means) {
        for (i = 0; i < 3; ++i) {
            if (ms_isfinite(wk[W_MEANS + i])) wk[W_OU + i] = wk[W_MEANS + i];
        }
        if (mode != MODE_SLIP) wk[W_OU + 1] = 0;
    }
    observer_update(sp, ss, y0, y1, wk);
    z0 = ss[SS_Z];
    z1 = ss[SS_Z + 1];
    z2 = ss[SS_Z + 2];
    z3 = ss[SS_Z + 3];
    if (mode < MODE_SLIP) ss[SS_REF_C] = sp[SP_REF_CPN] * (sp[SP_TWH0] - sp[SP_GEAR] * z2);
    wk[W_WEST] = z0;
    wk[W_WEST + 1] = z1;
    wk[W_WEST + 2] = sp[SP_EA + 0 * 4 + 2] * z2;
    wk[W_WEST + 3] = sp[SP_EA + 1 * 4 + 3] * z3;
    if (sp[SP_FILTER] != 0) {
        *wm = z0;
        *we = z1;
    } else {
        *wm = y0;
        *we = y1;
    }
}
