/* law_two_mpc.c - the law two-mpc: one single-input MPC per shaft, prescribed clutch ramp (modeshift.control.two_mpc).
 * The package's own source, shipped unchanged; its offsets and constants from ms_config.h. */
#include "ms_coordination.h"

MS_SHARED void ms_law_step(ms_controller *c, const ms_real *sp, const ms_real *lp, ms_real wm_in, ms_real we_in,
                           ms_real t, ms_real tau_in, ms_real Td, int mode, int est_on)
{
    ms_real *ls = c->ls;
    ms_real *wk = c->wk;
    ms_real wm = wk[W_X + 2];
    ms_real we = wk[W_X + 3];
    ms_real eps = wm - we;
    (void)sp;
    (void)wm_in;
    (void)we_in;
    (void)t;
    (void)tau_in;
    (void)Td;
    (void)mode;
    (void)est_on;
    ms_real dwm = wk[W_X];
    ms_real dwe = wk[W_X + 1];
    ms_real cap = ms_min(lp[TMRATE] * lp[P_TS] * ls[TMCNT], lp[P_CAP]);  /* prescribed ramp from mode-3 entry */
    ms_real T_c, dTc, du_e, du_m;
    ls[TMCNT] += 1;
    ls[L_CAPCMD] = cap;
    T_c = k_clutch_signed(cap, eps);
    dTc = T_c - wk[W_UPREV + 1];  /* its increment, known to both MPCs */
    du_e = -lp[TMKE] * dwe - lp[TMKE + 1] * we + lp[TMKE + 2] * wm - lp[TMKE + 3] * dTc;         /* engine MPC */
    du_m = -lp[TMKM] * dwm - lp[TMKM + 1] * wm + lp[TMKM + 2] * wk[W_R] - lp[TMKM + 3] * dTc;    /* motor MPC */
    ls[L_CALLED] = 1;
    wk[W_U] = wk[W_UPREV] + du_m;  /* (14) */
    wk[W_U + 1] = T_c;
    wk[W_U + 2] = wk[W_UPREV + 2] + du_e;
}

MS_SHARED void ms_law_commit(ms_controller *c, const ms_real *lp)
{
    ms_real *ls = c->ls;
    const ms_real *cmd = c->cmd;
    ls[L_CALLED] = 0;
    k_clutch_commit(lp, ls, cmd[C_TC]);
}

MS_SHARED void ms_law_reset(ms_controller *c, const ms_real *lp)
{
    int i;
    (void)lp;
    for (i = 0; i < MS_N_LS; ++i) c->ls[i] = 0;
}

MS_SHARED int ms_law_design_means(ms_controller *c, const ms_real *lp)
{
    (void)c;
    (void)lp;
    return 0;
}
