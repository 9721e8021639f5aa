/* supervisor.c - the rule-based energy manager and the supervisor of every transition of a drive cycle
 * (ms_cycle.h; modeshift.control.cycle_supervisor documents the phases and rules).  While an engagement lasts it
 * runs the strategy's own C (ms_sim_strategy_step) unchanged.  Every operation is written in the order of the
 * rules' Python statement (min and max as Python's: the first argument unless the second compares past it). */
#include <math.h>

#include "ms_cycle.h"
#include "ms_physics.h"
#include "ms_physics_inline.h"
#include "ms_sim.h"
#include "ms_sim_config.h"

#define MODE_EV 1
#define MODE_LOCKED 4
#define MODE_CRANK 5
#define MODE_HANDBACK 6
#define MODE_RELEASE 7
#define CRANK_WAIT_S 4.0 /* longest time a wanted clutch start waits for the motor's headroom, s */

static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double clip(double x, double lo, double hi) { return py_min(py_max(x, lo), hi); }

void ms_cycle_reset(const double *cp, double *cs)
{
    for (int i = 0; i < MS_N_CS; i++) cs[i] = 0.0;
    cs[MS_CS_PHASE] = MS_PH_EV;
    cs[MS_CS_T_START] = NAN;
    cs[MS_CS_T_MODE] = 0.0;
    cs[MS_CS_LO] = -1e9;
    cs[MS_CS_HI] = cp[MS_CP_TM_MAX];
    cs[MS_CS_WAIT] = NAN;
}

/* the motor's rating, the one rule of the plant's actuators and the limiter */
static inline double motor_limit(const double *cp, double wm)
{
    return ms_motor_limit_inline(cp[MS_CP_TM_MAX], cp[MS_CP_PM_MAX], wm); /* ms_motor_torque_limit_Nm */
}

/* an empty battery cannot drive the motor */
static inline double drive_limit(const double *cp, double wm, double soc)
{
    return soc > 0.0 ? motor_limit(cp, wm) : 0.0;
}

/* the engine's full-load curve (ms_full_load_rpm's table, interpolated as the energy manager writes it) */
static double full_load(const double *cp, double we)
{
    static const double xs[7] = MS_FULL_LOAD_RPM_VALUES;
    static const double fs[7] = MS_FULL_LOAD_SHAPE_VALUES;
    double n = fabs(we) * (60.0 / (2.0 * M_PI));
    if (n >= xs[6]) return cp[MS_CP_TE_PEAK] * fs[6];
    int j = 0;
    while (xs[j + 1] <= n) j++;
    return cp[MS_CP_TE_PEAK] * (fs[j] + (fs[j + 1] - fs[j]) * (n - xs[j]) / (xs[j + 1] - xs[j]));
}

static inline double regen_limit(const double *cp, double wm, double soc)
{
    double v = wm * cp[MS_CP_R_OVER_I];
    if (soc >= cp[MS_CP_SOC_MAX] || v < cp[MS_CP_V_REGEN]) return 0.0;
    return py_min(cp[MS_CP_REGEN], motor_limit(cp, wm));
}

void ms_cycle_bounds(const double *cp, double *cs, double wm, double we, double soc)
{
    double hi = drive_limit(cp, wm, soc);
    if (cs[MS_CS_PHASE] == MS_PH_HYBRID) hi += full_load(cp, we);
    cs[MS_CS_HI] = hi;
    cs[MS_CS_LO] = -1e9;
}

static void event(double *cs, int ev, int kind, int why)
{
    cs[MS_CS_EVENT] = ev;
    cs[MS_CS_EVENT_KIND] = kind;
    cs[MS_CS_EVENT_WHY] = why;
}

/* electric drive: the motor alone, the friction brakes for what recuperation cannot take */
static void ev_command(const double *cp, double *cs, double wm, double soc, double Treq, double *cmd)
{
    double lim = drive_limit(cp, wm, soc);
    double T_m = py_min(py_max(Treq, -regen_limit(cp, wm, soc)), lim);
    cs[MS_CS_BRAKE] = py_max(T_m - Treq, 0.0);
    cmd[C_TM] = T_m;
    cmd[C_TC] = 0.0;
    cmd[C_TE] = 0.0;
    cmd[C_ENG] = 0.0;
    cmd[C_MODE] = MODE_EV;
}

static void no_lockup(double *cmd)
{
    cmd[C_LKM] = NAN;
    cmd[C_LKC] = NAN;
    cmd[C_LKE] = NAN;
    cmd[C_WREF] = NAN;
}

/* the charge-sustaining load-point shift, N m */
static double charge_torque(const double *cp, double soc)
{
    double tgt = cp[MS_CP_SOC_TARGET], x;
    if (soc < tgt)
        x = py_min((tgt - soc) / py_max(tgt - cp[MS_CP_SOC_MIN], 1e-9), 1.0);
    else
        x = -py_min((soc - tgt) / py_max(cp[MS_CP_SOC_MAX] - tgt, 1e-9), 1.0);
    return cp[MS_CP_CHARGE] * x;
}

/* the motor's command of an engagement within its rating (and the strategy's memory of its last command) */
static void motor_within_rating(const double *cp, double *ss, int est_on, double ym, double soc, double Treq,
                                double *cmd)
{
    double lim = drive_limit(cp, ym, soc);
    double low = -motor_limit(cp, ym);
    double T_m = cmd[C_TM], T_c = cmd[C_TC];
    if ((int)cmd[C_MODE] == MODE_CRANK) {
        double head = lim - Treq, cap;
        if (head >= cp[MS_CP_CRANK_MIN])
            cap = py_min(head, cp[MS_CP_CRANK_CAP]);
        else if (Treq >= lim - 1e-6 * py_max(lim, 1.0))
            cap = cp[MS_CP_CRANK_MIN]; /* the driver asks the motor's whole torque: the engine is needed */
        else
            cap = 0.0;
        T_c = -cap;
        T_m = Treq + cap;
    }
    T_m = clip(T_m, low, lim);
    if (T_m != cmd[C_TM] || T_c != cmd[C_TC]) {
        cmd[C_TM] = T_m;
        cmd[C_TC] = T_c;
        ss[SS_UPREV + 0] = T_m;
        ss[SS_UPREV + 1] = T_c;
        ss[SS_LIMPREV + 0] = T_m;
        ss[SS_LIMPREV + 1] = T_c;
        if (est_on) {
            ss[SS_CMDPREV + 0] = T_m;
            ss[SS_CMDPREV + 1] = T_c;
        }
        ss[SS_UHIST + 0] = T_m; /* the command in flight (the actuator-delay compensation's history) */
        ss[SS_UHIST + 1] = T_c;
    }
}

static void to_hybrid(double *cs, const double *cmd, double t)
{
    cs[MS_CS_TE] = cmd[C_TE];
    cs[MS_CS_COMP] = 0.0;
    cs[MS_CS_T_MODE] = t;
    event(cs, MS_EV_COMPLETED, (int)cs[MS_CS_KIND], 0);
}

/* electric drive: is a change to hybrid wanted and may it start?  Returns the new phase. */
static int from_ev(const double *cp, double *cs, int32_t law, int32_t est_kind, const double *sp, double *ss,
                   const double *lp, double *ls, int32_t n_ls, double t, double ym, double Treq, double soc,
                   double T_clutch, double v, int dwell_ok)
{
    int want = Treq > 0.0 && v >= cp[MS_CP_V_MIN]
               && (v >= cp[MS_CP_V_ON] || Treq >= cp[MS_CP_T_ON] || soc < cp[MS_CP_SOC_ON]);
    if (!(want && dwell_ok)) {
        cs[MS_CS_REFUSING] = 0.0;
        cs[MS_CS_WAIT] = NAN;
        return MS_PH_EV;
    }
    int cstart = cp[MS_CP_CSTART] != 0.0;
    double heat = cstart ? cp[MS_CP_JE] * ym * ym : cp[MS_CP_JE] * cp[MS_CP_EPS] * ym;
    int kind = cstart ? MS_KIND_CLUTCH_START : MS_KIND_EV_TO_HYBRID;
    /* a clutch start waits while the motor has no room above the demand to crank (no event), at most
     * CRANK_WAIT_S */
    int room = !cstart || drive_limit(cp, ym, soc) - Treq >= cp[MS_CP_CRANK_MIN];
    if (!room) {
        if (isnan(cs[MS_CS_WAIT])) cs[MS_CS_WAIT] = t;
        room = t - cs[MS_CS_WAIT] >= CRANK_WAIT_S;
    }
    if (T_clutch + heat / cp[MS_CP_HEATCAP] > cp[MS_CP_TEMP_MAX]) {
        if (cs[MS_CS_REFUSING] == 0.0) event(cs, MS_EV_REFUSED, kind, MS_WHY_TEMPERATURE);
        cs[MS_CS_REFUSING] = 1.0;
    } else if (room) {
        cs[MS_CS_WAIT] = NAN;
        cs[MS_CS_REFUSING] = 0.0;
        cs[MS_CS_T_START] = t;
        cs[MS_CS_KIND] = kind;
        event(cs, MS_EV_STARTED, kind, 0);
        ms_sim_strategy_reset(law, est_kind, sp, ss, lp, ls, n_ls);
        return MS_PH_ENGAGE;
    }
    return MS_PH_EV;
}

/* hybrid drive: the engine towards its share (rate limited), the motor the rest */
static void hybrid_command(const double *cp, double *cs, double ym, double ye, double Treq, double soc,
                           double *cmd)
{
    double Ts = cp[MS_CP_TS];
    double full = full_load(cp, ye);
    double step = cp[MS_CP_EMS_STEP];
    /* the locked engine's own drag and inertia are compensated, faded in at the EMS rate */
    double T_hold = cp[MS_CP_BE] * ye + cp[MS_CP_JE] * (ye - cs[MS_CS_WE_PREV]) / Ts;
    double comp = cs[MS_CS_COMP] + clip(T_hold - cs[MS_CS_COMP], -step, step);
    cs[MS_CS_COMP] = comp;
    double target = Treq > 0.0 ? cp[MS_CP_SHARE] * (Treq + comp) + charge_torque(cp, soc)
                               : 0.0; /* overrun: fuel cut, the motor recuperates */
    target = clip(target, 0.0, full);
    double T_e = cs[MS_CS_TE] + clip(target - cs[MS_CS_TE], -step, step);
    double lim = drive_limit(cp, ym, soc);
    double T_m = clip(Treq + comp - T_e, -regen_limit(cp, ym, soc), lim);
    cs[MS_CS_BRAKE] = py_max(T_m - (Treq + comp - T_e), 0.0);
    cs[MS_CS_TE] = T_e;
    cmd[C_TM] = T_m;
    cmd[C_TC] = -cp[MS_CP_CAPMAX];
    cmd[C_TE] = T_e;
    cmd[C_ENG] = 1.0;
    cmd[C_MODE] = MODE_LOCKED;
    no_lockup(cmd);
    cs[MS_CS_CAP] = cp[MS_CP_CAPMAX];
}

/* hybrid -> electric: the hand-back of the engine torque, then the release of the clutch; returns the phase */
static int handback_command(const double *cp, double *cs, int ph, double t, double ym, double ye, double Treq,
                            double soc, double *cmd)
{
    double Ts = cp[MS_CP_TS];
    /* the torque that makes the engine carry itself: its viscous drag and its own inertia */
    double T_hold = cp[MS_CP_BE] * ye + cp[MS_CP_JE] * (ye - cs[MS_CS_WE_PREV]) / Ts;
    double step_c = cp[MS_CP_EMS_STEP];
    double comp = cs[MS_CS_COMP] + clip(T_hold - cs[MS_CS_COMP], -step_c, step_c);
    cs[MS_CS_COMP] = comp;
    double T_e, cap;
    if (ph == MS_PH_HANDBACK) {
        double step = cp[MS_CP_HANDBACK_STEP];
        T_e = cs[MS_CS_TE] + clip(comp - cs[MS_CS_TE], -step, step);
        if (T_e == comp && fabs(comp - T_hold) <= step_c) ph = MS_PH_RELEASE;
        cap = cp[MS_CP_CAPMAX];
    } else {
        T_e = comp;
        cap = py_max(cs[MS_CS_CAP] - cp[MS_CP_RELEASE_STEP], 0.0);
    }
    cs[MS_CS_TE] = T_e;
    cs[MS_CS_CAP] = cap;
    double T_m = clip(Treq + comp - T_e, -motor_limit(cp, ym), drive_limit(cp, ym, soc));
    cmd[C_TM] = T_m;
    cmd[C_TC] = -cap;
    cmd[C_TE] = T_e;
    cmd[C_ENG] = 1.0;
    cmd[C_MODE] = ph == MS_PH_HANDBACK ? MODE_HANDBACK : MODE_RELEASE;
    no_lockup(cmd);
    if (ph == MS_PH_RELEASE && cap == 0.0) {
        /* clutch open: the engine is shut down, the drive is electric from this sample on */
        cs[MS_CS_T_MODE] = t;
        event(cs, MS_EV_COMPLETED, MS_KIND_HYBRID_TO_EV, 0);
        return MS_PH_EV;
    }
    return ph;
}

void ms_cycle_step(const double *cp, double *cs, int32_t law, int32_t est_kind, int32_t lim_kind, const double *sp,
                   double *ss, const double *lp, double *ls, int32_t n_ls, const int64_t *qp, double t, double ym,
                   double ye, double Treq, double soc, double T_clutch, double *cmd, double *wk)
{
    event(cs, MS_EV_NONE, 0, 0);
    cs[MS_CS_BRAKE] = 0.0;
    if (cs[MS_CS_HAVE_WE] == 0.0) {
        cs[MS_CS_WE_PREV] = ye;
        cs[MS_CS_HAVE_WE] = 1.0;
    }
    int ph = (int)cs[MS_CS_PHASE];
    double v = ym * cp[MS_CP_R_OVER_I];
    int dwell_ok = t - cs[MS_CS_T_MODE] >= cp[MS_CP_DWELL];
    double Ts = cp[MS_CP_TS];
    if (ph == MS_PH_EV) {
        ph = from_ev(cp, cs, law, est_kind, sp, ss, lp, ls, n_ls, t, ym, Treq, soc, T_clutch, v, dwell_ok);
    } else if (ph == MS_PH_HYBRID) {
        int forced = v < cp[MS_CP_V_MIN] || ym < 1.05 * cp[MS_CP_W_IDLE];
        int want = v < cp[MS_CP_V_OFF] && Treq < cp[MS_CP_T_OFF] && soc >= cp[MS_CP_SOC_ON];
        if (forced || (want && dwell_ok)) {
            ph = MS_PH_HANDBACK;
            cs[MS_CS_T_START] = t;
            cs[MS_CS_KIND] = MS_KIND_HYBRID_TO_EV;
            event(cs, MS_EV_STARTED, MS_KIND_HYBRID_TO_EV, 0);
        }
    }
    if (ph == MS_PH_ENGAGE) {
        /* synchronisation and after-synchronisation: the strategy's own supervisor and law */
        ms_sim_strategy_step(law, est_kind, lim_kind, sp, ss, lp, ls, t, ym, ye, Treq, cmd, wk, qp, n_ls);
        motor_within_rating(cp, ss, est_kind == EST_KALMAN && sp[SP_EST_ON] != 0, ym, soc, Treq, cmd);
        int mode = (int)cmd[C_MODE];
        double tl = ss[SS_TLOCK];
        /* the limit is kept: aborted before a sample whose friction heat would reach it */
        int hot = T_clutch + fabs(cmd[C_TC]) * fabs(ym - ye) * Ts / cp[MS_CP_HEATCAP] >= cp[MS_CP_TEMP_MAX];
        int late = t - cs[MS_CS_T_START] > cp[MS_CP_TIMEOUT];
        int slow = ym < cp[MS_CP_W_IDLE];
        if (mode == MODE_LOCKED && isfinite(tl) && t - tl >= cp[MS_CP_HANDOVER]) {
            ph = MS_PH_HYBRID;
            to_hybrid(cs, cmd, t);
        } else if ((hot || late || slow) && mode != MODE_LOCKED) {
            int why = hot ? MS_WHY_TEMPERATURE : (late ? MS_WHY_TIMEOUT : MS_WHY_LOW_SPEED);
            event(cs, MS_EV_ABORTED, (int)cs[MS_CS_KIND], why);
            ph = MS_PH_EV;
            cs[MS_CS_T_MODE] = t;
        } else if (late && mode == MODE_LOCKED) {
            ph = MS_PH_HYBRID; /* locked but the hand-over outlasts the timeout: hybrid drive takes over as it is */
            to_hybrid(cs, cmd, t);
        }
    }
    if (ph == MS_PH_HYBRID) {
        hybrid_command(cp, cs, ym, ye, Treq, soc, cmd);
    } else if (ph == MS_PH_HANDBACK || ph == MS_PH_RELEASE) {
        ph = handback_command(cp, cs, ph, t, ym, ye, Treq, soc, cmd);
    }
    if (ph == MS_PH_EV) {
        ev_command(cp, cs, ym, soc, Treq, cmd);
        no_lockup(cmd);
    }
    cs[MS_CS_PHASE] = ph;
    cs[MS_CS_WE_PREV] = ye;
}
