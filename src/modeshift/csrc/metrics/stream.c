/* The metrics of a run accumulated sample by sample for one scenario (modeshift.metrics.stream documents the
 * windows; modeshift.metrics.transition and modeshift.metrics.extended the definitions, which compute the same
 * numbers from whole trajectories).  Compiled with -ffp-contract=off: every operation in the order written. */
#include <math.h>
#include <string.h>
#include "ms_common.h"
#include "ms_metrics.h"
#include "ms_cabin_inline.h"

#define MODE_SPEEDUP 2
#define MODE_SLIP 3
#define PHASE_LOCKED 2

static void extrema_empty(ms_window_extrema *e) {
    e->jerk_max = -INFINITY;
    e->a_min = INFINITY;
    e->a_max = -INFINITY;
    e->any = 0.0;
}

static inline void extrema_add(ms_window_extrema *e, double jabs, double a) {
    e->jerk_max = ms_max(e->jerk_max, jabs);
    e->a_min = ms_min(e->a_min, a);
    e->a_max = ms_max(e->a_max, a);
    e->any = 1.0;
}

void ms_metrics_reset(ms_metrics_state *ms) {
    memset(ms, 0, sizeof(*ms));
    ms->t0_s = NAN;
    ms->t_slip_s = NAN;
    ms->cand_t_lock_s = NAN;
    ms->cand_end_s = INFINITY;
    ms->cand_end_comfort_s = INFINITY;
    ms->a_prev_m_s2 = NAN;
    ms->jerk_max_run = -INFINITY;
    extrema_empty(&ms->all);
    extrema_empty(&ms->pre);
    extrema_empty(&ms->tail);
    ms->a0_m_s2 = NAN;
    ms->cab_all = -INFINITY;
    ms->cab_pre = -INFINITY;
    ms->cab_tail = -INFINITY;
}

void ms_metrics_add(ms_metrics_state *ms, double t, double Ts, int32_t mode, int32_t phase, double t_lock_in_sample,
                    double a, double W_fric, double T_dem, double T_drive, double post, double post_x,
                    const double *sos) {
    /* the next sample: mode held over it, clutch phase at its end, lock-up instant in it (NaN: none),
       acceleration (v_{k+1} - v_k)/T_s, friction work, demand and drive torque T_m + T_c (sample means) */
    int64_t k = ms->k;
    if (isnan(ms->t0_s) && mode >= MODE_SPEEDUP) {
        ms->t0_s = t;
        ms->a0_m_s2 = a;
    }
    if (isnan(ms->t_slip_s) && mode >= MODE_SLIP) ms->t_slip_s = t;
    ms->W_fric_J = k ? ms->W_fric_J + W_fric : W_fric;
    double jerk = (a - ms->a_prev_m_s2) / Ts;
    ms->a_prev_m_s2 = a;
    double jabs = isfinite(jerk) ? fabs(jerk) : -INFINITY;
    ms->jerk_max_run = ms_max(ms->jerk_max_run, jabs);
    /* a new locked-stretch candidate starts here if the previous sample ended unlocked */
    if (k == 0 || ms->prev_locked == 0) {
        ms->pre = ms->all;
        extrema_empty(&ms->tail);
        /* each sum's pre and tail from its all: the three read before any is written (a copy that reads what it
           has just half written waits for the write) */
        const double vdv4 = ms->vdv4.all, wd4 = ms->wd4.all, hole = ms->hole.all;
        ms->vdv4.pre = vdv4;
        ms->vdv4.tail = vdv4;
        ms->wd4.pre = wd4;
        ms->wd4.tail = wd4;
        ms->hole.pre = hole;
        ms->hole.tail = hole;
        ms->cab_pre = ms->cab_all;
        ms->cab_tail = -INFINITY;
        ms->cand = k;
        ms->cand_t_lock_s = t_lock_in_sample;
        if (isfinite(t_lock_in_sample)) {
            ms->cand_end_s = (t + t_lock_in_sample) + post;
            ms->cand_end_comfort_s = (t + t_lock_in_sample) + post_x;
        } else if (k == 0) {
            ms->cand_end_s = t + post;
            ms->cand_end_comfort_s = t + post_x;
        } else {
            ms->cand_end_s = INFINITY;
            ms->cand_end_comfort_s = INFINITY;
        }
    }
    if (t >= ms->t0_s) {
        extrema_add(&ms->all, jabs, a);
        if (t <= ms->cand_end_s) extrema_add(&ms->tail, jabs, a);
        /* comfort metrics: the acceleration change caused by the transition, W_d weighted */
        double da = a - ms->a0_m_s2;
        double x = da;
        for (int s = 0; s < 3; s++) {
            const double *c = sos + 6 * s;
            double y = c[0] * x + ms->zi[2 * s];
            ms->zi[2 * s] = c[1] * x - c[4] * y + ms->zi[2 * s + 1];
            ms->zi[2 * s + 1] = c[2] * x - c[5] * y;
            x = y;
        }
        double d2 = da * da;
        double w2 = x * x;
        double d4 = d2 * d2; /* (a - a0)^4 as the reference computes it: squared twice */
        double w4 = w2 * w2;
        double hole = ms_max(T_dem - T_drive, 0.0);
        ms->vdv4.all += d4;
        ms->wd4.all += w4;
        ms->hole.all += hole;
        if (t <= ms->cand_end_comfort_s) {
            ms->vdv4.tail += d4;
            ms->wd4.tail += w4;
            ms->hole.tail += hole;
        }
    }
    ms->prev_locked = phase == PHASE_LOCKED ? 1 : 0;
    ms->k = k + 1;
}

void ms_metrics_cabin(ms_metrics_state *ms, const ms_plant_out *out, const double *filt) {
    /* the accelerometer samples of the sample just added (ms_metrics_add first) through the cabin filter
       (ms_cabin_inline.h) */
    ms_cab_state c;
    ms_cab_load(&c, ms);
    ms_cab_sample(&c, filt, out->acc_m_s2, out->n_acc, out->acc_t0_s, out->acc_dt_s, ms->t0_s,
                  ms->cand_end_comfort_s);
    ms_cab_store(&c, ms);
}

static int outside(const double *lo, const double *hi, double u0, double u1, double u2, double tol) {
    /* whether a command [u0, u1, u2] leaves the bounds lo, hi by more than tol N m */
    int bad = 0;
    for (int i = 0; i < 3; i++) {
        double ui = i == 0 ? u0 : (i == 1 ? u1 : u2);
        if (ui < lo[i] - tol || ui > hi[i] + tol) bad = 1;
    }
    return bad;
}

void ms_metrics_command(ms_metrics_state *ms, const double *lo, const double *hi, double u0, double u1, double u2,
                        const double *du_max, int32_t mode, double slip, double deadband, double tol) {
    /* a command outside its magnitude bounds (at the measured speeds) or rate bounds (the mode-4 clutch clamp
       is exempt from the rate bound), or in mode 3 against the slip */
    if (outside(lo, hi, u0, u1, u2, tol)) ms->n_mag += 1.0;
    if (ms->k > 0) {
        int fast = 0;
        for (int i = 0; i < 3; i++) {
            double ui = i == 0 ? u0 : (i == 1 ? u1 : u2);
            double du = fabs(ui - ms->u_prev[i]);
            if (i == 1 && mode > MODE_SLIP) du = 0.0;
            if (du > du_max[i] + tol) fast = 1;
        }
        if (fast) ms->n_rate += 1.0;
    }
    if (mode == MODE_SLIP && fabs(slip) > deadband && u1 * slip < -tol) ms->n_against += 1.0;
    ms->u_prev[0] = u0;
    ms->u_prev[1] = u1;
    ms->u_prev[2] = u2;
}

void ms_metrics_envelope(ms_metrics_state *ms, const double *lo, const double *hi, double u0, double u1, double u2,
                         double tol) {
    /* a command outside the vehicle's rated envelope (modeshift.control.limiter.rated_bounds) */
    if (outside(lo, hi, u0, u1, u2, tol)) ms->n_env += 1.0;
}

void ms_metrics_result_of(const ms_metrics_state *ms, double t_first, double Ts, ms_metrics_result *out) {
    int stays = ms->prev_locked != 0;
    double tl = ms->cand_t_lock_s;
    int64_t cand = ms->cand;
    double t_lock0 = t_first + cand * Ts;
    double lock_time = NAN;
    if (stays && isfinite(tl)) {
        lock_time = t_lock0 + tl;
    } else if (stays && cand == 0) {
        lock_time = t_first;
    }
    double jmax, amin, amax, vdv4, wd4, hole;
    int has_win;
    if (isfinite(lock_time)) {
        jmax = ms_max(ms->pre.jerk_max, ms->tail.jerk_max);
        amin = ms_min(ms->pre.a_min, ms->tail.a_min);
        amax = ms_max(ms->pre.a_max, ms->tail.a_max);
        has_win = ms->pre.any != 0.0 || ms->tail.any != 0.0;
        vdv4 = ms->vdv4.tail;
        wd4 = ms->wd4.tail;
        hole = ms->hole.tail;
    } else {
        jmax = ms->all.jerk_max;
        amin = ms->all.a_min;
        amax = ms->all.a_max;
        has_win = ms->all.any != 0.0;
        vdv4 = ms->vdv4.all;
        wd4 = ms->wd4.all;
        hole = ms->hole.all;
    }
    out->transition_duration_s = lock_time - ms->t0_s;
    out->slip_start_s = ms->t_slip_s;
    out->lock_time_s = lock_time;
    out->slip_duration_s = lock_time - ms->t_slip_s;
    out->max_abs_jerk_m_s3 = (has_win && isfinite(jmax)) ? jmax : NAN;
    out->max_abs_jerk_horizon_m_s3 = isfinite(ms->jerk_max_run) ? ms->jerk_max_run : NAN;
    out->accel_min_m_s2 = has_win ? amin : NAN;
    out->accel_max_m_s2 = has_win ? amax : NAN;
    out->clutch_friction_work_J = ms->W_fric_J;
    /* fourth root as two square roots (correctly rounded everywhere, so the reference agrees bit for bit) */
    out->vdv_m_s175 = sqrt(sqrt(vdv4 * Ts));
    out->vdv_wd_m_s175 = sqrt(sqrt(wd4 * Ts));
    out->torque_hole_Nms = hole * Ts;
    out->bound_violations = ms->n_mag;
    out->rate_violations = ms->n_rate;
    out->clutch_against_slip = ms->n_against;
    out->envelope_violations = ms->n_env;
    double cab = isfinite(lock_time) ? ms_max(ms->cab_pre, ms->cab_tail) : ms->cab_all;
    out->cabin_jerk_max_m_s3 = isfinite(cab) ? cab : NAN;
}

void ms_metrics_void(ms_metrics_result *out) {
    /* no metrics (a run stopped by a failure): every field NaN */
    double *f = (double *)out;
    for (size_t i = 0; i < sizeof(*out) / sizeof(double); i++) f[i] = NAN;
}
