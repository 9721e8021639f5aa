/* ms_controller.c - modeshift's controller for a control unit: parameters, init, reset, step (ms_controller.h).
 *
 * The package's own source, shipped unchanged.  The tunable values present in a controller, their defaults and
 * their allowed ranges come from ms_config.h (MS_P_<NAME>: the parameter's 1-based number, _DEFAULT, _OK(v));
 * ms_init writes each into the packed constants exactly as the Python packing does. */
#include "ms_internal.h"

/* the strategy's constants (Strategy.params) and the law's (law.params) of this scenario */
static const ms_real MS_SP0[MS_N_SP] = MS_SP0_INIT;
static const ms_real MS_LP0[] = MS_LP0_INIT;

#if MS_LAW_TUNABLE_LP
#define MS_LP(c) ((c)->lp)
#else
#define MS_LP(c) (MS_LP0)
#endif

void ms_default_params(ms_params *p)
{
#ifdef MS_P_V_SWITCH_KMH
    p->v_switch_kmh = MS_P_V_SWITCH_KMH_DEFAULT;
#endif
#ifdef MS_P_EPSILON_RAD_S
    p->epsilon_rad_s = MS_P_EPSILON_RAD_S_DEFAULT;
#endif
#ifdef MS_P_LOCK_TOL_RAD_S
    p->lock_tol_rad_s = MS_P_LOCK_TOL_RAD_S_DEFAULT;
#endif
#ifdef MS_P_MODE2_T_E0_NM
    p->mode2_T_e0_Nm = MS_P_MODE2_T_E0_NM_DEFAULT;
#endif
#ifdef MS_P_MODE2_ENGINE_RATE_NM_S
    p->mode2_engine_rate_Nm_s = MS_P_MODE2_ENGINE_RATE_NM_S_DEFAULT;
#endif
#ifdef MS_P_ARM_LOCKUP
    p->arm_lockup = MS_P_ARM_LOCKUP_DEFAULT;
#endif
#ifdef MS_P_EMS_HANDOVER_S
    p->ems_handover_s = MS_P_EMS_HANDOVER_S_DEFAULT;
#endif
#ifdef MS_P_EMS_ENGINE_SHARE
    p->ems_engine_share = MS_P_EMS_ENGINE_SHARE_DEFAULT;
#endif
#ifdef MS_P_EMS_ENGINE_RATE_NM_S
    p->ems_engine_rate_Nm_s = MS_P_EMS_ENGINE_RATE_NM_S_DEFAULT;
#endif
#ifdef MS_P_BASELINE_CLUTCH_RATE_NM_S
    p->baseline_clutch_rate_Nm_s = MS_P_BASELINE_CLUTCH_RATE_NM_S_DEFAULT;
#endif
#ifdef MS_P_BASELINE_ENGINE_RATE_NM_S
    p->baseline_engine_rate_Nm_s = MS_P_BASELINE_ENGINE_RATE_NM_S_DEFAULT;
#endif
#ifdef MS_P_BASELINE_T_E0_NM
    p->baseline_T_e0_Nm = MS_P_BASELINE_T_E0_NM_DEFAULT;
#endif
    p->transition_by_speed = MS_P_TRANSITION_BY_SPEED_DEFAULT;
}

/* the number of the first parameter out of its range, or 0 */
static int check_params(const ms_params *p)
{
#ifdef MS_P_V_SWITCH_KMH
    if (!MS_P_V_SWITCH_KMH_OK(p->v_switch_kmh)) return MS_P_V_SWITCH_KMH;
#endif
#ifdef MS_P_EPSILON_RAD_S
    if (!MS_P_EPSILON_RAD_S_OK(p->epsilon_rad_s)) return MS_P_EPSILON_RAD_S;
#endif
#ifdef MS_P_LOCK_TOL_RAD_S
    if (!MS_P_LOCK_TOL_RAD_S_OK(p->lock_tol_rad_s)) return MS_P_LOCK_TOL_RAD_S;
#endif
#ifdef MS_P_MODE2_T_E0_NM
    if (!MS_P_MODE2_T_E0_NM_OK(p->mode2_T_e0_Nm)) return MS_P_MODE2_T_E0_NM;
#endif
#ifdef MS_P_MODE2_ENGINE_RATE_NM_S
    if (!MS_P_MODE2_ENGINE_RATE_NM_S_OK(p->mode2_engine_rate_Nm_s)) return MS_P_MODE2_ENGINE_RATE_NM_S;
#endif
#ifdef MS_P_EMS_HANDOVER_S
    if (!MS_P_EMS_HANDOVER_S_OK(p->ems_handover_s)) return MS_P_EMS_HANDOVER_S;
#endif
#ifdef MS_P_EMS_ENGINE_SHARE
    if (!MS_P_EMS_ENGINE_SHARE_OK(p->ems_engine_share)) return MS_P_EMS_ENGINE_SHARE;
#endif
#ifdef MS_P_EMS_ENGINE_RATE_NM_S
    if (!MS_P_EMS_ENGINE_RATE_NM_S_OK(p->ems_engine_rate_Nm_s)) return MS_P_EMS_ENGINE_RATE_NM_S;
#endif
#ifdef MS_P_BASELINE_CLUTCH_RATE_NM_S
    if (!MS_P_BASELINE_CLUTCH_RATE_NM_S_OK(p->baseline_clutch_rate_Nm_s)) return MS_P_BASELINE_CLUTCH_RATE_NM_S;
#endif
#ifdef MS_P_BASELINE_ENGINE_RATE_NM_S
    if (!MS_P_BASELINE_ENGINE_RATE_NM_S_OK(p->baseline_engine_rate_Nm_s)) return MS_P_BASELINE_ENGINE_RATE_NM_S;
#endif
#ifdef MS_P_BASELINE_T_E0_NM
    if (!MS_P_BASELINE_T_E0_NM_OK(p->baseline_T_e0_Nm)) return MS_P_BASELINE_T_E0_NM;
#endif
#ifdef MS_P_EPSILON_RAD_S
    /* supervisor.lock_tol_rad_s < supervisor.epsilon_rad_s */
    if (!(p->lock_tol_rad_s < p->epsilon_rad_s)) return MS_N_PARAMS + 1;
#endif
    return 0;
}

/* the tunable values into the packed constants, as the Python packing derives them */
static void apply_params(ms_controller *c, const ms_params *p)
{
#ifdef MS_P_V_SWITCH_KMH
    c->sp[SP_VSWITCH] = (ms_real)(p->v_switch_kmh / 3.6 * (1.0 - 1e-12));
#endif
#ifdef MS_P_EPSILON_RAD_S
    c->sp[SP_EPS] = p->epsilon_rad_s;
#endif
#ifdef MS_P_LOCK_TOL_RAD_S
    c->sp[SP_LOCKTOL] = p->lock_tol_rad_s;
    c->sp[SP_DEADBAND] = p->lock_tol_rad_s;
#endif
#ifdef MS_P_MODE2_T_E0_NM
    c->sp[SP_TE0] = p->mode2_T_e0_Nm;
#endif
#ifdef MS_P_MODE2_ENGINE_RATE_NM_S
    c->sp[SP_TERATE] = p->mode2_engine_rate_Nm_s;
#endif
#ifdef MS_P_ARM_LOCKUP
    c->sp[SP_ARM] = p->arm_lockup ? 1 : 0;
#endif
#ifdef MS_P_EMS_HANDOVER_S
    c->sp[SP_EMS_FADING] = p->ems_handover_s > 0 ? 1 : 0;
    c->sp[SP_EMS_HANDOVER] = p->ems_handover_s > 0 ? p->ems_handover_s : 1;
#endif
#ifdef MS_P_EMS_ENGINE_SHARE
    c->sp[SP_EMS_SHARE] = p->ems_engine_share;
#endif
#ifdef MS_P_EMS_ENGINE_RATE_NM_S
    c->sp[SP_EMS_STEP] = p->ems_engine_rate_Nm_s * MS_SAMPLE_TIME_S;
#endif
#ifdef MS_P_BASELINE_CLUTCH_RATE_NM_S
    c->lp[BL_K_C] = p->baseline_clutch_rate_Nm_s;
#endif
#ifdef MS_P_BASELINE_ENGINE_RATE_NM_S
    c->lp[BL_K_E] = p->baseline_engine_rate_Nm_s;
#endif
#ifdef MS_P_BASELINE_T_E0_NM
    c->lp[BL_T_E0] = p->baseline_T_e0_Nm;
#endif
    c->by_speed = p->transition_by_speed ? 1 : 0;
}

int ms_init(ms_controller *c, const ms_params *p)
{
    int i;
    int bad = check_params(p);
    if (bad != 0) return bad;
    for (i = 0; i < MS_N_SP; ++i) c->sp[i] = MS_SP0[i];
#if MS_LAW_TUNABLE_LP
    for (i = 0; i < MS_N_LP; ++i) c->lp[i] = MS_LP0[i];
#endif
    apply_params(c, p);
    ms_reset(c);
    return 0;
}

void ms_reset(ms_controller *c)
{
    c->k = 0;
    ms_strategy_reset(c, c->sp, MS_LP(c));
    /* the command before the first sample (what a refused first sample leaves): mode 1, no torque, nothing
     * armed; every sample writes all of it */
    c->cmd[C_MODE] = MODE_EV;
    c->cmd[C_WREF] = MS_NAN;
    c->cmd[C_LKM] = MS_NAN;
    c->cmd[C_LKC] = MS_NAN;
    c->cmd[C_LKE] = MS_NAN;
}

/* a measurement the controller can act on: finite, and speeds and demand of plausible magnitude */
static int input_ok(const ms_input *in)
{
    return ms_isfinite(in->omega_m_rad_s) && ms_abs(in->omega_m_rad_s) <= MS_INPUT_SPEED_MAX_RAD_S
           && ms_isfinite(in->omega_e_rad_s) && ms_abs(in->omega_e_rad_s) <= MS_INPUT_SPEED_MAX_RAD_S
           && ms_isfinite(in->T_dem_Nm) && ms_abs(in->T_dem_Nm) <= MS_INPUT_TORQUE_MAX_NM;
}

int ms_step(ms_controller *c, const ms_input *in, ms_output *out)
{
    const ms_real *cmd = c->cmd;
    ms_real t = (ms_real)c->k * MS_SAMPLE_TIME_S;
    int rc = MS_STEP_OK;
    if (input_ok(in)) {
        ms_strategy_step(c, c->sp, MS_LP(c), t, in->omega_m_rad_s, in->omega_e_rad_s, in->T_dem_Nm,
                         in->transition_request != 0);
        c->k += 1;
    } else {
        rc = MS_STEP_REJECTED;  /* nothing changes: the previous command stands */
    }
    out->T_m_Nm = cmd[C_TM];
    out->T_c_Nm = cmd[C_TC];
    out->T_e_Nm = cmd[C_TE];
    out->engine_on = cmd[C_ENG] != 0;
    out->mode = (int)cmd[C_MODE];
    out->omega_ref_rad_s = cmd[C_WREF];
    out->lock_armed = !ms_isnan(cmd[C_LKC]);
    out->T_m_lock_Nm = cmd[C_LKM];
    out->T_c_lock_Nm = cmd[C_LKC];
    out->T_e_lock_Nm = cmd[C_LKE];
    return rc;
}

unsigned long ms_sizeof_controller(void)
{
    return (unsigned long)sizeof(ms_controller);
}
