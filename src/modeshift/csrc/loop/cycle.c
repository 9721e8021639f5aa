/* cycle.c - the closed loop of a whole drive cycle (ms_cycle.h): per sample of each scenario the sensors and the
 * plant sample of a transition's loop (step.c, ms_loop.h), with the driver (csrc/cycle/driver.c) and the energy
 * manager and cycle supervisor (csrc/cycle/supervisor.c, which runs the strategy's C while an engagement lasts)
 * between them; then the standstill rule, the clutch's heat and wear, the battery, the fuel, the speed-trace
 * error and the transition records (modeshift.cycle.loop documents every rule).  Every operation happens in the
 * order that module's description gives.  Nothing is shared between threads: the caller's threads run disjoint
 * ranges of scenarios, each with its own scratch on the stack. */
#include <math.h>
#include <string.h>

#include "ms_cycle.h"
#include "ms_loop.h"
#include "ms_sim_config.h"

#define POST_S 0.5 /* the comfort window after a transition's end, s */

static inline double py_max(double a, double b) { return b > a ? b : a; }

/* ms_vehicle_speed with its rigid factor R / i given */
static inline double speed(const ms_plant_params *p, const ms_plant_state *s, double R_over_i)
{
    return p->k_s_Nm_rad > 0.0 ? s->omega_wheel_rad_s * p->wheel_radius_m : s->omega_m_rad_s * R_over_i;
}
static inline double py_min(double a, double b) { return b < a ? b : a; }

/* the running numbers of one scenario's run that are not its results row */
typedef struct {
    double *res, *tr;
    int64_t ntr, rows, open_row;
    double post_end;
} records;

static double *row_of(const records *q, int64_t i) { return q->tr + i * MS_N_TR; }

static void new_row(records *q, const double *cs, double t, double Tcl, double v0, int outcome)
{
    double *row = row_of(q, q->ntr);
    for (int i = 0; i < MS_N_TR; i++) row[i] = 0.0;
    row[MS_T_KIND] = cs[MS_CS_EVENT_KIND];
    row[MS_T_START] = t;
    row[MS_T_END] = outcome == MS_OUT_REFUSED ? t : NAN;
    row[MS_T_OUT] = outcome;
    if (outcome == MS_OUT_REFUSED) row[MS_T_WHY] = cs[MS_CS_EVENT_WHY];
    row[MS_T_TPEAK] = Tcl;
    row[MS_T_V] = v0;
    if (outcome == MS_OUT_REFUSED) row[MS_T_JERK] = NAN;
}

/* the transition records of one sample (one row per transition; every transition is counted) */
static void book_transition(records *q, const double *cs, int64_t k, double t, double Ts, double Tcl, double v0,
                            double jerk, double W, double Treq, const ms_plant_out *out)
{
    int ev = (int)cs[MS_CS_EVENT];
    if (ev == MS_EV_STARTED) {
        if (q->ntr < q->rows) {
            new_row(q, cs, t, Tcl, v0, MS_OUT_RUNNING);
            q->open_row = q->ntr;
        } else {
            q->open_row = -1;
        }
        q->ntr++;
        q->post_end = INFINITY;
    } else if (ev == MS_EV_REFUSED) {
        if (q->ntr < q->rows) new_row(q, cs, t, Tcl, v0, MS_OUT_REFUSED);
        q->ntr++;
    }
    if (q->open_row < 0) return;
    double *row = row_of(q, q->open_row);
    if (k > 0 && isfinite(jerk)) row[MS_T_JERK] = py_max(row[MS_T_JERK], fabs(jerk));
    if (isfinite(q->post_end)) {
        if (t + Ts > q->post_end + 1e-9 * Ts) q->open_row = -1;
        return;
    }
    row[MS_T_WSL] += W;
    row[MS_T_TPEAK] = py_max(row[MS_T_TPEAK], Tcl);
    double shortfall = Treq - (out->T_m_Nm + out->T_c_Nm);
    row[MS_T_SHORT] = py_max(row[MS_T_SHORT], shortfall);
    row[MS_T_HOLE] += py_max(shortfall, 0.0) * Ts;
    if (ev == MS_EV_COMPLETED || ev == MS_EV_ABORTED) {
        row[MS_T_END] = t + Ts;
        row[MS_T_OUT] = ev == MS_EV_COMPLETED ? MS_OUT_COMPLETED : MS_OUT_ABORTED;
        row[MS_T_WHY] = cs[MS_CS_EVENT_WHY];
        q->post_end = t + Ts + POST_S;
    }
}

static void cycle_one(const ms_cycle_batch *b, int64_t j, double *cmd, double *wk)
{
    const double *sp = b->SP + j * N_SP, *lp = b->LP + j * b->n_lp, *cp = b->CP + j * MS_N_CP;
    const double *dp = b->DP + j * MS_N_DP, *xp = b->XP + j * MS_N_XP;
    const int64_t *qp = b->LI + j * b->n_li;
    double *ss = b->SS + j * N_SS, *ls = b->LS + j * b->n_ls, *cs = b->CS + j * MS_N_CS, *ds = b->DS + j * MS_N_DS;
    double *res = b->RES + j * MS_N_RES;
    double *rec = b->record ? b->REC + j * MS_N_CYCLE_REC * b->N : b->REC;
    const ms_plant_params *p = b->PP + j;
    ms_plant_state *s = b->PS + j;
    ms_plant_out *out = b->OUT + j;
    const double Ts = b->Ts;
    const int64_t N = b->N;
    records q = {res, b->TR + j * b->n_tr * MS_N_TR, 0, b->n_tr, -1, INFINITY};
    memset(wk, 0, sizeof(double) * N_WORK);
    for (int i = 0; i < MS_N_RES; i++) res[i] = 0.0;
    ms_plant_reset(p, s);
    ms_cycle_reset(cp, cs);
    ms_driver_reset(ds);
    const double Jm = xp[MS_XP_JM], Je = xp[MS_XP_JE];
    const double R_over_i = p->wheel_radius_m / p->gear_ratio;
    res[MS_R_KE0] = 0.5 * Jm * (s->omega_m_rad_s * s->omega_m_rad_s) + 0.5 * Je * (s->omega_e_rad_s * s->omega_e_rad_s);
    double Tcl = xp[MS_XP_T0], soc = xp[MS_XP_SOC0];
    res[MS_R_TPEAK] = Tcl;
    res[MS_R_SOCMIN] = soc;
    res[MS_R_SOCMAX] = soc;
    res[MS_R_FAILT] = NAN;
    res[MS_R_JMAX] = 0.0;
    double a_prev = NAN, err2 = 0.0;
    for (int64_t k = 0; k < N; k++) {
        const double t = k * Ts;
        double ym, ye;
        ms_loop_sense(p, s, b->seed, &ym, &ye); /* step.c */
        ms_cycle_bounds(cp, cs, ym, ye, soc);
        double Treq = ms_driver_step(dp, ds, b->VREF[k], b->AREF[k], ym * R_over_i, cs[MS_CS_LO], cs[MS_CS_HI], Ts);
        ms_cycle_step(cp, cs, b->law, b->est_kind, b->lim_kind, sp, ss, lp, ls, b->n_ls, qp, t, ym, ye, Treq, soc,
                      Tcl, cmd, wk);
        if (!(isfinite(cmd[C_TM]) && isfinite(cmd[C_TC]) && isfinite(cmd[C_TE]))) {
            res[MS_R_STATUS] = MS_CY_BAD_COMMAND;
            res[MS_R_FAILT] = t;
            break;
        }
        s->T_brake_Nm = cs[MS_CS_BRAKE];
        if (s->omega_m_rad_s == 0.0 && s->phase != 2 && cmd[C_TM] <= p->L0_Nm + cs[MS_CS_BRAKE])
            /* at rest the brakes and the rolling resistance hold the car statically (no backward creep): the
             * motor shaft's net torque over the sample is zero */
            s->T_brake_Nm = cmd[C_TM] - p->L0_Nm;
        const double wm0 = s->omega_m_rad_s, we0 = s->omega_e_rad_s;
        const double v0 = speed(p, s, R_over_i);
        int32_t st = ms_loop_plant_sample(p, s, cmd, Ts, b->energies, out); /* step.c */
        if (st != MS_ST_OK) {
            res[MS_R_STATUS] = st == MS_ST_EVENT_BUDGET ? MS_CY_BUDGET : MS_CY_BAD_STATE;
            res[MS_R_FAILT] = t + Ts;
            break;
        }
        double E_still = 0.0;
        if (s->omega_m_rad_s < 0.0) {
            /* standstill: the brakes hold the car; the little reverse motion's energy goes to the brakes */
            int locked = s->phase == 2;
            E_still = 0.5 * (Jm + (locked ? Je : 0.0)) * (s->omega_m_rad_s * s->omega_m_rad_s);
            s->omega_m_rad_s = 0.0;
            s->omega_wheel_rad_s = 0.0;
            if (locked) s->omega_e_rad_s = 0.0;
        }
        const double wm1 = s->omega_m_rad_s, we1 = s->omega_e_rad_s;
        const double v1 = speed(p, s, R_over_i);
        const double a = (v1 - v0) / Ts;
        const double jerk = k > 0 ? (a - a_prev) / Ts : 0.0;
        a_prev = a;
        const double W = out->W_fric_J;
        double heat;
        double T1 = ms_clutch_thermal_step(Tcl, W, Ts, xp[MS_XP_C], xp[MS_XP_G], xp[MS_XP_TH], xp[MS_XP_DECAY], &heat);
        res[MS_R_WEAR] += ms_wear_step(W, Tcl, T1, xp[MS_XP_KW], xp[MS_XP_TREF], xp[MS_XP_BETA]);
        res[MS_R_QCONV] += heat;
        res[MS_R_WSL] += W;
        Tcl = T1;
        res[MS_R_TPEAK] = py_max(res[MS_R_TPEAK], Tcl);
        /* powers: mean torque times the mean of the speeds at the ends of the sample */
        const double Pm = out->T_m_Nm * 0.5 * (wm0 + wm1);
        const double Pe = out->T_e_Nm * 0.5 * (we0 + we1);
        double Pb;
        if (Pm >= 0.0) {
            res[MS_R_EMD] += Pm * Ts;
            Pb = Pm / (xp[MS_XP_ETAM] * xp[MS_XP_ETAB]);
            res[MS_R_BOUT] += Pb * Ts;
        } else {
            res[MS_R_EMR] -= Pm * Ts;
            Pb = Pm * xp[MS_XP_ETAM] * xp[MS_XP_ETAB];
            res[MS_R_BIN] -= Pb * Ts;
        }
        soc -= Pb * Ts / xp[MS_XP_ECAP];
        res[MS_R_SOCMIN] = py_min(res[MS_R_SOCMIN], soc);
        res[MS_R_SOCMAX] = py_max(res[MS_R_SOCMAX], soc);
        if (s->engine_on != 0) res[MS_R_WEMAX] = py_max(res[MS_R_WEMAX], fabs(we1));
        double fuel = 0.0;
        if (s->engine_on != 0 && out->T_e_Nm > 0.0) {
            res[MS_R_EENG] += Pe * Ts;
            fuel = (out->T_e_Nm + xp[MS_XP_TFRIC]) * 0.5 * (we0 + we1) / (xp[MS_XP_EIND] * xp[MS_XP_LHV]);
            res[MS_R_FUEL] += fuel * Ts;
        }
        const double Tb = cs[MS_CS_BRAKE];
        res[MS_R_BRAKE] += Tb * 0.5 * (wm0 + wm1) * Ts + E_still;
        if (cs[MS_CS_PHASE] == MS_PH_HYBRID) res[MS_R_THYB] += Ts;
        const double e = v1 - b->VTR[k + 1];
        err2 += e * e;
        res[MS_R_EMAX] = py_max(res[MS_R_EMAX], fabs(e));
        res[MS_R_DIST] += 0.5 * (v0 + v1) * Ts;
        if (k > 0) res[MS_R_JMAX] = py_max(res[MS_R_JMAX], fabs(jerk));
        if (b->energies) {
            res[MS_R_XEM] += out->E_motor_J;
            res[MS_R_XEE] += out->E_engine_J;
            res[MS_R_XEV] += out->E_viscous_J;
            res[MS_R_XER] += out->E_road_J;
            res[MS_R_XEB] += out->E_brake_J;
            res[MS_R_XEISG] += out->E_isg_J;
            res[MS_R_XESTILL] += E_still;
        }
        book_transition(&q, cs, k, t, Ts, Tcl, v0, jerk, W, Treq, out);
        if (b->record) {
            double row[MS_N_CYCLE_REC] = {
                v1, b->VTR[k + 1], b->VREF[k + 1], cmd[C_MODE], Treq, out->T_m_Nm, out->T_c_Nm, out->T_e_Nm, Tb,
                wm1, we1, Tcl, soc, a, jerk, W, (double)s->phase, fuel * 1000.0,
                out->E_motor_J, out->E_engine_J, out->E_viscous_J, out->E_road_J, out->E_brake_J + E_still,
                out->E_isg_J};
            for (int i = 0; i < (b->energies ? MS_N_CYCLE_REC : 18); i++) rec[i * N + k] = row[i];
        }
    }
    res[MS_R_ERMS] = sqrt(err2 / N);
    res[MS_R_TEND] = Tcl;
    res[MS_R_SOCEND] = soc;
    res[MS_R_NTR] = (double)q.ntr;
    res[MS_R_STALL] = s->stalled;
    res[MS_R_KE1] = 0.5 * Jm * (s->omega_m_rad_s * s->omega_m_rad_s) + 0.5 * Je * (s->omega_e_rad_s * s->omega_e_rad_s);
}

void ms_cycle_run(const ms_cycle_batch *b, int64_t j0, int64_t j1)
{
    double cmd[N_CMD], wk[N_WORK];
    for (int64_t j = j0; j < j1; j++) cycle_one(b, j, cmd, wk);
}
