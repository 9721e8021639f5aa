/* transition.c - the closed loop of a transition batch: per sample of each scenario the sensors, the strategy's
 * command (ms_sim_strategy_step), the command checks and the metrics' bound counts, the plant over the sample, the
 * failure checks, the acceleration, the metrics accumulator and the recorded rows (ms_loop.h).
 *
 * A strategy written in Python runs through the same start, advance and finish (the ms_loop_sample_* functions at
 * the end, called sample by sample by modeshift.simulate.native_loop.run_python), so a built-in strategy's run and a
 * Python strategy's run give the same numbers; the sensors and the plant sample are step.c's, which a drive
 * cycle's loop (cycle.c) shares.  Nothing here is
 * shared between threads: the caller's threads run disjoint ranges of scenarios, each sample's scratch (and the
 * plant's sample outputs, unless the caller keeps them in OUT) is on the stack, and the constrained MPC's QP names
 * its scenario thread-locally (csrc/simctl/ms_sim_qp.h). */
#include <math.h>
#include <string.h>

#include "ms_cabin_log.h"
#include "ms_loop.h"
#include "ms_physics.h"
#include "ms_physics_inline.h"
#include "ms_sim.h"
#include "ms_sim_config.h"

#define MS_MODE_SLIP 3
#define MS_COMMAND_TOL_NM 1e-6 /* modeshift.metrics.extended.COMMAND_TOL_NM */

/* the bounds of ms_envelope_bounds with the motor's limit lim and the engine's full-load bound hi_e (full load plus
   the ISG's) at the speeds wm, we given */
static inline void bounds_at(const double *sp, double lim, double hi_e, double wm, double we, int32_t limits,
                             int32_t slipping, double *lo, double *hi)
{
    for (int i = 0; i < 3; i++) {
        lo[i] = sp[SP_LO0 + i];
        hi[i] = sp[SP_HI0 + i];
    }
    if (limits) {
        lo[0] = -lim;
        hi[0] = lim;
        lo[2] = sp[SP_TE_MIN];
        hi[2] = hi_e;
    }
    if (slipping) {
        double slip = we - wm;
        if (fabs(slip) > sp[SP_DEADBAND]) {
            if (slip > 0.0)
                lo[1] = 0.0; /* engine faster: T_c >= 0 (eq. (5)) */
            else if (slip < 0.0)
                hi[1] = 0.0; /* engine slower: T_c <= 0 */
        }
    }
}

void ms_envelope_bounds(const double *sp, double wm, double we, int32_t limits, int32_t slipping, double *lo,
                        double *hi)
{
    double lim = 0.0, hi_e = 0.0;
    if (limits) {
        lim = ms_motor_limit_inline(sp[SP_TM_MAX], sp[SP_PM_MAX], wm);
        hi_e = ms_full_load_inline(sp[SP_TE_PEAK], we) + sp[SP_T_ISG];
    }
    bounds_at(sp, lim, hi_e, wm, we, limits, slipping, lo, hi);
}

/* one scenario's rows and scratch */
typedef struct {
    const double *sp, *drv;
    const ms_plant_params *p;
    ms_plant_state *s;
    ms_plant_out *out;
    ms_metrics_state *ms;
    double *info, *rec, *rec1;
    int compliant;   /* a compliant half-shaft: the vehicle speed is w_wheel R */
    double v_per_w;  /* R (compliant) or R / i (rigid): the vehicle speed per shaft speed (ms_vehicle_speed) */
} scenario_rows;

/* ms_vehicle_speed of the scenario's state, with its factor computed once */
static inline double speed_of(const scenario_rows *r)
{
    return r->compliant ? r->s->omega_wheel_rad_s * r->v_per_w : r->s->omega_m_rad_s * r->v_per_w;
}

static void start(const ms_loop_batch *b, const scenario_rows *r)
{
    ms_plant_reset(r->p, r->s);
    ms_metrics_reset(r->ms);
    for (int i = 0; i < MS_N_INFO; i++) r->info[i] = 0.0;
    r->info[MS_I_FAIL_T] = NAN;
    r->info[MS_I_MIN_V] = ms_vehicle_speed(r->p, r->s);
    if (b->record) {
        r->rec1[0 * (b->N + 1)] = r->s->omega_m_rad_s;
        r->rec1[1 * (b->N + 1)] = r->s->omega_e_rad_s;
        r->rec1[2 * (b->N + 1)] = r->info[MS_I_MIN_V];
    }
}

static int absurd_command(const double *cmd, double T_max)
{
    static const int cols[6] = {C_TM, C_TC, C_TE, C_LKM, C_LKC, C_LKE};
    for (int i = 0; i < 6; i++)
        if (fabs(cmd[cols[i]]) > T_max) return 1; /* false for NaN: unarmed */
    return 0;
}

static int overflowed(const scenario_rows *r, double omega_max, double v, double v_max)
{
    return fabs(r->s->omega_m_rad_s) > omega_max || fabs(r->s->omega_e_rad_s) > omega_max || fabs(v) > v_max;
}

static int fail(double *info, int status, double t)
{
    info[MS_I_STATUS] = status;
    info[MS_I_FAIL_T] = t;
    return 0;
}

/* the command over sample k and everything booked; 0 once the run cannot go on */
static int advance(const ms_loop_batch *b, const scenario_rows *r, int64_t k, double t, double ym, double ye,
                   double Td, const double *cmd, double *wk, int cabin)
{
    const double *sp = r->sp;
    const double Ts = b->Ts;
    ms_plant_out *out = r->out;
    ms_plant_state *s = r->s;
    (void)wk;
    if (!(isfinite(cmd[C_TM]) && isfinite(cmd[C_TC]) && isfinite(cmd[C_TE]) && isfinite(cmd[C_MODE])))
        return fail(r->info, MS_ST_BAD_COMMAND, t);
    if (absurd_command(cmd, r->drv[MS_D_T_MAX])) return fail(r->info, MS_ST_ABSURD_COMMAND, t);
    int64_t mode = (int64_t)cmd[C_MODE];
    /* the motor's limit and the engine's full-load bound at the measured speeds, for both checks */
    double lim = ms_motor_limit_inline(sp[SP_TM_MAX], sp[SP_PM_MAX], ym);
    double hi_e = ms_full_load_inline(sp[SP_TE_PEAK], ye) + sp[SP_T_ISG];
    double lo[3], hi[3];
    bounds_at(sp, lim, hi_e, ym, ye, sp[SP_LIMITS] != 0.0, mode == MS_MODE_SLIP, lo, hi);
    ms_metrics_command(r->ms, lo, hi, cmd[C_TM], cmd[C_TC], cmd[C_TE], sp + SP_DU, (int32_t)mode, ye - ym,
                       sp[SP_DEADBAND], MS_COMMAND_TOL_NM);
    bounds_at(sp, lim, hi_e, ym, ye, 1, 0, lo, hi);
    ms_metrics_envelope(r->ms, lo, hi, cmd[C_TM], cmd[C_TC], cmd[C_TE], MS_COMMAND_TOL_NM);
    double v0 = speed_of(r);
    int32_t st = ms_loop_plant_sample(r->p, s, cmd, Ts, b->energies, out); /* step.c */
    if (st != MS_ST_OK) return fail(r->info, st, t + Ts);
    double v1 = speed_of(r);
    if (overflowed(r, r->drv[MS_D_OMEGA_MAX], v1, r->drv[MS_D_V_MAX])) return fail(r->info, MS_ST_OVERFLOW, t + Ts);
    if (b->energies && !(isfinite(out->E_motor_J) && isfinite(out->E_engine_J) && isfinite(out->E_viscous_J)
                         && isfinite(out->E_road_J) && isfinite(out->E_isg_J)))
        return fail(r->info, MS_ST_BAD_STATE, t + Ts);
    if (v1 < r->info[MS_I_MIN_V]) r->info[MS_I_MIN_V] = v1; /* Python's min(info, v1) */
    double a = (v1 - v0) / Ts;
    ms_metrics_add(r->ms, t, Ts, (int32_t)mode, s->phase, out->t_lock_s, a, out->W_fric_J, Td,
                   out->T_m_Nm + out->T_c_Nm, b->post, b->post_x, b->sos);
    if (cabin) ms_metrics_cabin(r->ms, out, b->sos + 3 * 6); /* else kept for after the run (ms_cabin_log.h) */
    if (b->record) {
        const int64_t N = b->N, N1 = b->N + 1;
        double *rec = r->rec + k, *rec1 = r->rec1 + k + 1;
        const double row[MS_N_REC_ENERGY] = {
            (double)mode, (double)s->phase, cmd[C_WREF], Td, out->T_m_Nm, cmd[C_TC], out->T_c_Nm, out->T_e_Nm,
            out->t_lock_s, out->W_fric_J, cmd[C_TM], cmd[C_TE], cmd[C_ENG], cmd[C_LKM], cmd[C_LKC], cmd[C_LKE],
            out->E_motor_J, out->E_engine_J, out->E_viscous_J, out->E_road_J, out->E_isg_J};
        for (int i = 0; i < (b->energies ? MS_N_REC_ENERGY : MS_N_REC); i++) rec[i * N] = row[i];
        rec1[0 * N1] = s->omega_m_rad_s;
        rec1[1 * N1] = s->omega_e_rad_s;
        rec1[2 * N1] = v1;
    }
    return 1;
}

static void finish(const ms_loop_batch *b, const scenario_rows *r, ms_metrics_result *res)
{
    double *info = r->info;
    if (info[MS_I_STATUS] >= MS_ST_EVENT_BUDGET) {
        ms_metrics_void(res);
        return;
    }
    ms_metrics_result_of(r->ms, 0.0, b->Ts, res);
    info[MS_I_STALLED] = r->s->stalled;
    info[MS_I_ROLLED] = info[MS_I_MIN_V] < 0.0 ? 1.0 : 0.0;
    if (info[MS_I_ROLLED] != 0.0)
        info[MS_I_STATUS] = MS_ST_ROLLED_BACK;
    else if (info[MS_I_STALLED] != 0.0)
        info[MS_I_STATUS] = MS_ST_STALLED;
    else if (!isfinite(res->lock_time_s))
        info[MS_I_STATUS] = MS_ST_NO_LOCKUP;
    else
        info[MS_I_STATUS] = MS_ST_OK;
}

static void rows_of(const ms_loop_batch *b, int64_t j, scenario_rows *rr, ms_plant_out *out_scratch)
{
    scenario_rows r;
    r.sp = b->SP + j * N_SP;
    r.drv = b->DRV + j * MS_N_DRV;
    r.p = b->PP + j;
    r.s = b->PS + j;
    r.out = b->OUT ? b->OUT + j : out_scratch; /* without OUT rows, the caller's own (nothing reads them after) */
    r.ms = b->MS + j;
    r.info = b->INFO + j * MS_N_INFO;
    r.rec = b->record ? b->REC + j * b->n_rec * b->N : b->REC;
    r.rec1 = b->record ? b->REC1 + j * MS_N_REC1 * (b->N + 1) : b->REC1;
    r.compliant = r.p->k_s_Nm_rad > 0.0;
    r.v_per_w = r.compliant ? r.p->wheel_radius_m : r.p->wheel_radius_m / r.p->gear_ratio;
    *rr = r;
}

/* one scenario of a run: its rows, its strategy's rows, its command and scratch */
typedef struct {
    scenario_rows r;
    double *ss, *ls;
    const double *lp;
    const int64_t *li;
    double *cmd, *wk;
} lane;

static void lane_start(const ms_loop_batch *b, int64_t j, lane *L, double *cmd, double *wk, ms_plant_out *out_scratch)
{
    L->ss = b->SS + j * N_SS;
    L->ls = b->LS + j * b->n_ls;
    L->lp = b->LP + j * b->n_lp;
    L->li = b->LI + j * b->n_li;
    L->cmd = cmd;
    L->wk = wk;
    rows_of(b, j, &L->r, out_scratch);
    memset(wk, 0, sizeof(double) * N_WORK); /* the scratch starts clean for every scenario */
    start(b, &L->r);
    ms_sim_strategy_reset(b->law, b->est_kind, L->r.sp, L->ss, L->lp, L->ls, b->n_ls);
}

/* sample k of a scenario (its cabin filter too where cabin); 0 once the run cannot go on */
static int lane_sample(const ms_loop_batch *b, const lane *L, int64_t k, int cabin)
{
    const scenario_rows *r = &L->r;
    double t = k * b->Ts;
    /* the sensors: the driver's demand min(T_dem0 + rate t, T_dem_max) and the speed readings */
    double d = r->drv[MS_D_T0] + r->drv[MS_D_RATE] * t, dmax = r->drv[MS_D_MAX];
    double Td = dmax < d ? dmax : d; /* Python's min(d, dmax) */
    double ym, ye;
    ms_loop_sense(r->p, r->s, b->seed, &ym, &ye);
    ms_sim_strategy_step(b->law, b->est_kind, b->lim_kind, r->sp, L->ss, L->lp, L->ls, t, ym, ye, Td, L->cmd, L->wk,
                         L->li, b->n_ls);
    return advance(b, r, k, t, ym, ye, Td, L->cmd, L->wk, cabin);
}

static void run_one(const ms_loop_batch *b, int64_t j, double *cmd, double *wk, ms_plant_out *out_scratch)
{
    lane L;
    lane_start(b, j, &L, cmd, wk, out_scratch);
    for (int64_t k = 0; k < b->N; k++)
        if (!lane_sample(b, &L, k, 1)) break;
    finish(b, &L.r, b->RES + j);
}

/* scenario j's whole run, its accelerometer samples kept in log for the cabin filter after the run; 1 if they all are,
   0 if the log could not grow (the filter then caught up and went on sample by sample) */
static int run_logged(const ms_loop_batch *b, int64_t j, lane *L, ms_cabin_log *log, double *cmd, double *wk,
                      ms_plant_out *out_scratch)
{
    const double *filt = b->sos + 3 * 6;
    int logged = 1;
    lane_start(b, j, L, cmd, wk, out_scratch);
    ms_cabin_log_start(log, L->r.ms);
    for (int64_t k = 0; k < b->N; k++) {
        if (!lane_sample(b, L, k, !logged)) break;
        if (logged && !ms_cabin_log_add(log, L->r.ms, k, L->r.out)) {
            ms_metrics_state *ms = L->r.ms;
            ms_cabin_log_run(ms, log, NULL, NULL, filt); /* the samples before k */
            if (ms->cand == k) { /* ms_metrics_add started a candidate at k, before the maxima were there */
                ms->cab_pre = ms->cab_all;
                ms->cab_tail = -INFINITY;
            }
            ms_metrics_cabin(ms, L->r.out, filt);
            logged = 0;
        }
    }
    return logged;
}

/* scenarios j and j + 1 one after the other as run_one runs them, their cabin filters after both runs, side by side
   (each one's operations those it has after each of its samples: ms_cabin_log.h) */
static void run_pair(const ms_loop_batch *b, int64_t j, double *cmd, double *wk, ms_plant_out *out_scratch,
                     ms_cabin_log log[2])
{
    const double *filt = b->sos + 3 * 6;
    lane L[2];
    int logged[2];
    for (int i = 0; i < 2; i++) logged[i] = run_logged(b, j + i, &L[i], &log[i], cmd, wk, out_scratch);
    if (logged[0] && logged[1])
        ms_cabin_log_run(L[0].r.ms, &log[0], L[1].r.ms, &log[1], filt);
    else
        for (int i = 0; i < 2; i++)
            if (logged[i]) ms_cabin_log_run(L[i].r.ms, &log[i], NULL, NULL, filt);
    for (int i = 0; i < 2; i++) finish(b, &L[i].r, b->RES + j + i);
}

void ms_loop_strategy_reset(int32_t law, int32_t est_kind, int64_t n, const double *SP, double *SS, const double *LP,
                            int32_t n_lp, double *LS, int32_t n_ls)
{
    for (int64_t j = 0; j < n; j++)
        ms_sim_strategy_reset(law, est_kind, SP + j * N_SP, SS + j * N_SS, LP + j * n_lp, LS + j * n_ls, n_ls);
}

void ms_loop_run(const ms_loop_batch *b, int64_t j0, int64_t j1)
{
    double cmd[N_CMD], wk[N_WORK];
    ms_plant_out out;
    ms_cabin_log log[2]; /* grown as needed, kept from pair to pair */
    memset(log, 0, sizeof(log));
    int64_t j = j0;
    for (; j + 1 < j1; j += 2) run_pair(b, j, cmd, wk, &out, log);
    for (; j < j1; j++) run_one(b, j, cmd, wk, &out);
    for (int i = 0; i < 2; i++) ms_cabin_log_free(&log[i]);
}

/* ---- the loop of a strategy written in Python (ms_loop.h): the same start, advance and finish, the batch sample
 * by sample, the command computed by the caller */

void ms_loop_sample_start(const ms_loop_batch *b)
{
    scenario_rows r;
    ms_plant_out out;
    for (int64_t j = 0; j < b->B; j++) {
        rows_of(b, j, &r, &out);
        start(b, &r);
    }
}

void ms_loop_sample_sense(const ms_loop_batch *b, int64_t k, double *TD, double *YM, double *YE)
{
    const double t = k * b->Ts;
    for (int64_t j = 0; j < b->B; j++) {
        const double *drv = b->DRV + j * MS_N_DRV;
        double d = drv[MS_D_T0] + drv[MS_D_RATE] * t, dmax = drv[MS_D_MAX];
        TD[j] = dmax < d ? dmax : d;
        ms_loop_sense(b->PP + j, b->PS + j, b->seed, YM + j, YE + j);
    }
}

void ms_loop_sample_advance(const ms_loop_batch *b, int64_t k, const double *TD, const double *YM, const double *YE,
                            const double *CMD, uint8_t *ALIVE)
{
    scenario_rows r;
    ms_plant_out out;
    double wk[N_WORK];
    const double t = k * b->Ts;
    for (int64_t j = 0; j < b->B; j++) {
        if (!ALIVE[j]) continue;
        rows_of(b, j, &r, &out);
        ALIVE[j] = (uint8_t)advance(b, &r, k, t, YM[j], YE[j], TD[j], CMD + j * N_CMD, wk, 1);
    }
}

void ms_loop_sample_finish(const ms_loop_batch *b)
{
    scenario_rows r;
    ms_plant_out out;
    for (int64_t j = 0; j < b->B; j++) {
        rows_of(b, j, &r, &out);
        finish(b, &r, b->RES + j);
    }
}
