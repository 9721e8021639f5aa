/* law_baseline.c - the law eq. (32): open-loop ramps from the transition start (modeshift.control.baseline).
 * The package's own source, shipped unchanged; its offsets and constants from ms_config.h. */
#include "ms_internal.h"

MS_SHARED void ms_law_step(ms_controller *c, const ms_real *sp, const ms_real *lp, ms_real wm, ms_real we, ms_real t,
                           ms_real tau, ms_real Td, int mode, int est_on)
{
    ms_real *wk = c->wk;
    (void)sp;
    (void)wm;
    (void)we;
    (void)t;
    (void)mode;
    (void)est_on;
    wk[W_U] = Td;                                  /* (32) T_m = T_dem */
    wk[W_U + 1] = -lp[BL_K_C] * tau;               /* (32) T_c = -300 t */
    wk[W_U + 2] = lp[BL_T_E0] + lp[BL_K_E] * tau;  /* (32) T_e = T_e0 + 30 t */
}

MS_LAW_NO_COMMIT

MS_LAW_ZERO_RESET_NO_MEANS
