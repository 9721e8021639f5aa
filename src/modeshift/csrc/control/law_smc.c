/* law_smc.c - the law smc: sliding-mode slip control with a boundary layer (modeshift.control.smc).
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
    ms_real cap = lp[SMCS];
    ms_real Tc_hat, T_m, a_m, s, a_e;
    ls[L_CAPCMD] = cap;
    Tc_hat = k_clutch_signed(k_clutch_mean(lp, ls, cap), eps);
    T_m = k_demand_tracking_motor(lp, Td, Tc_hat, wk[W_R], wm, lp[SMKV]);
    a_m = k_motor_accel(lp, wm, T_m + Tc_hat);
    if (ls[SMSIGN0] == 0) ls[SMSIGN0] = eps >= 0 ? 1 : -1;
    s = eps + CROSSING_MARGIN_RAD_S * ls[SMSIGN0];  /* sliding variable */
    a_e = a_m + lp[SMETA] * k_saturate(s / lp[SMPHI]);  /* reaching law s' = -eta sat(s / Phi) */
    ls[L_CALLED] = 1;
    wk[W_U] = T_m;
    wk[W_U + 1] = k_clutch_signed(cap, eps);
    wk[W_U + 2] = lp[P_JE] * a_e + lp[P_BE] * we + Tc_hat;  /* (5) engine side */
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
