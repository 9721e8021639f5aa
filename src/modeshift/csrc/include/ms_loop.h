/* The closed loop of a transition batch (csrc/loop): plant, strategy and metrics stepped together for each
 * scenario, the scenarios j0..j1 of a batch run one after the other by the caller's thread.
 * modeshift.simulate calls it for a built-in strategy; the order of every operation is the one
 * docs/design.md ("One sample, walked through") describes. */
#ifndef MS_LOOP_H
#define MS_LOOP_H

#include <stdint.h>
#include "ms_plant.h"
#include "ms_metrics.h"

/* outcome codes per scenario (every code from MS_ST_BAD_COMMAND on is a failure, reported with its time) */
#define MS_ST_OK 0
#define MS_ST_NO_LOCKUP 1
#define MS_ST_ROLLED_BACK 2
#define MS_ST_STALLED 3
#define MS_ST_EVENT_BUDGET 4
#define MS_ST_BAD_COMMAND 5
#define MS_ST_BAD_STATE 6
#define MS_ST_ABSURD_COMMAND 7
#define MS_ST_OVERFLOW 8

/* per-scenario run info: status, failure time, rolled back, stalled, smallest vehicle speed */
#define MS_I_STATUS 0
#define MS_I_FAIL_T 1
#define MS_I_ROLLED 2
#define MS_I_STALLED 3
#define MS_I_MIN_V 4
#define MS_N_INFO 5

/* the per-scenario constants DRV: the driver's demand (T_dem0, rate, T_dem_max), then the physical limits
 * (largest torque command, shaft speed, vehicle speed) */
#define MS_D_T0 0
#define MS_D_RATE 1
#define MS_D_MAX 2
#define MS_D_T_MAX 3
#define MS_D_OMEGA_MAX 4
#define MS_D_V_MAX 5
#define MS_N_DRV 6

/* recorded rows per sample (N columns): mode, phase, w_ref, T_dem, T_m, T_c command, T_c, T_e, t_lock, W_fric,
 * the command the plant held (T_m, T_e, engine on, armed lock-up torques), then with energies E_motor, E_engine,
 * E_viscous, E_road, E_isg; per sample instant (N + 1 columns): w_m, w_e, v */
#define MS_N_REC 16
#define MS_N_REC_ENERGY 21
#define MS_N_REC1 3

/* One batch's arrays, every one C-contiguous with one row per scenario. */
typedef struct ms_loop_batch {
    int32_t law;                  /* the strategy: law number (ms_sim.h), estimator and limiter kinds */
    int32_t est_kind;
    int32_t lim_kind;
    int32_t n_lp;                 /* row lengths of LP, LS, LI */
    int32_t n_ls;
    int32_t n_li;
    const double *SP;             /* strategy parameters, N_SP per row */
    double *SS;                   /* strategy state, N_SS per row */
    const double *LP;             /* law parameters */
    double *LS;                   /* law memory */
    const int64_t *LI;            /* law integer memory (a QP law's solvers) */
    const ms_plant_params *PP;
    ms_plant_state *PS;
    ms_plant_out *OUT;            /* the plant's sample outputs per scenario, or NULL: the loop's own scratch */
    const double *DRV;            /* MS_N_DRV per row */
    int64_t seed;                 /* the speed sensors' seed */
    int64_t N;                    /* samples */
    double Ts;                    /* sample time, s */
    int32_t energies;             /* 1: integrate (and record) the energies */
    int32_t record;               /* 1: keep the trajectories in REC, REC1 */
    double post;                  /* metrics windows after lock-up (ms_metrics_add) */
    double post_x;
    const double *sos;            /* comfort filters, (7, 6): the W_d sections, then the cabin accelerometer's */
    double *REC;                  /* (B, n_rec, N) with record, else unused */
    double *REC1;                 /* (B, MS_N_REC1, N + 1) with record, else unused */
    int32_t n_rec;                /* MS_N_REC, or MS_N_REC_ENERGY with energies */
    ms_metrics_state *MS;
    double *INFO;                 /* MS_N_INFO per row */
    ms_metrics_result *RES;
    int64_t B;                    /* scenarios (read by the sample functions of a strategy written in Python) */
} ms_loop_batch;

/* the magnitude bounds of [T_m, T_c, T_e] at the speeds wm, we into lo[0..2], hi[0..2] (sp: N_SP entries): the
 * clutch capacity always, the motor's torque/power limit and the engine's full-load curve and minimum where
 * limits, the clutch torque's side of zero where slipping (modeshift.control.limiter) */
void ms_envelope_bounds(const double *sp, double wm, double we, int32_t limits, int32_t slipping, double *lo,
                        double *hi);

/* ms_sim_strategy_reset for every row of a batch of n scenarios (rows of N_SP, N_SS, n_lp and n_ls entries) */
void ms_loop_strategy_reset(int32_t law, int32_t est_kind, int64_t n, const double *SP, double *SS, const double *LP,
                            int32_t n_lp, double *LS, int32_t n_ls);

/* ms_sim_strategy_step for every row of a batch of n scenarios at the sample starting at t, from the measurements YM,
 * YE and demands TD (n entries each), the commands into CMD (N_CMD per row), each row's scratch WK (N_WORK per row),
 * the rows of LI (n_li entries) the scenarios' QP solvers */
void ms_loop_strategy_step(int32_t law, int32_t est_kind, int32_t lim_kind, int64_t n, const double *SP, double *SS,
                           const double *LP, int32_t n_lp, double *LS, int32_t n_ls, const int64_t *LI, int32_t n_li,
                           double t, const double *YM, const double *YE, const double *TD, double *CMD, double *WK);

/* the compute cost of a strategy's step (timed_step.c, outside any loop): one scenario's rows (as for
 * ms_sim_strategy_step, qp its QP solvers) called on n recorded samples (T, YM, YE, TD), the commands into CMD (N_CMD
 * per sample), wk its scratch (N_WORK), ns[k] the wall time of call k in nanoseconds (CLOCK_MONOTONIC) */
void ms_loop_timed_replay(int32_t law, int32_t est_kind, int32_t lim_kind, const double *sp, double *ss,
                          const double *lp, double *ls, int32_t n_ls, const int64_t *qp, int64_t n, const double *T,
                          const double *YM, const double *YE, const double *TD, double *CMD, double *wk, int64_t *ns);

/* n pairs of consecutive clock readings: ns[k] the time between the two, nanoseconds (the timing's own cost) */
void ms_loop_clock_pairs(int64_t n, int64_t *ns);

/* scenarios j0 <= j < j1 of the batch over their whole horizon */
void ms_loop_run(const ms_loop_batch *b, int64_t j0, int64_t j1);

/* ---- one closed-loop sample's shared pieces (step.c), for a transition's loop and a drive cycle's */

/* what the speed sensors read at the start of a sample: the motor's into ym, the engine's into ye */
void ms_loop_sense(const ms_plant_params *p, const ms_plant_state *s, int64_t seed, double *ym, double *ye);

/* the plant over one sample under the command cmd (C_* entries of ms_layout.h); MS_ST_OK, or MS_ST_EVENT_BUDGET
 * where the sample's event budget ran out, MS_ST_BAD_STATE where a shaft speed is not finite after it */
int32_t ms_loop_plant_sample(const ms_plant_params *p, ms_plant_state *s, const double *cmd, double Ts,
                             int32_t energies, ms_plant_out *out);

/* ---- how a large batch keeps its trajectories (store.c, modeshift.simulate.store) */

/* For the scenarios 0 <= j < b of a chunk's recorded table tab (b, n_tab, n), the samples where each coded row
 * row[i] (0 <= i < n_code) departs, bit for bit, from its prediction how[i]: -1 the sample before (sample 0 always
 * departs), a row how[i] >= 0 of the same table, or -2 - how[i] a row of ext (b, n_ext, n), computed by the caller.
 * Scenario by scenario, row by row, each departure's sample index goes into k (k_size bytes: 1, 2 or 8) and its value
 * into val (double, or float with val32: values the caller rounded to float already), the departures of (j, i)
 * counted into counts[j * n_code + i]; returns how many were written (k and val hold room for b * n_code * n). */
int64_t ms_store_departures(int64_t b, int32_t n_tab, int64_t n, const double *tab, int32_t n_code,
                            const int32_t *row, const int32_t *how, const double *ext, int32_t n_ext, int32_t k_size,
                            void *k, int32_t val32, void *val, int64_t *counts);

/* ---- the loop of a strategy written in Python (transition.c): the batch sample by sample, the strategy's
 * command computed by the caller between ms_loop_sample_sense and ms_loop_sample_advance */

/* every scenario's plant and accumulator at the start of its run */
void ms_loop_sample_start(const ms_loop_batch *b);
/* sample k's driver demand and speed readings of every scenario into TD, YM, YE (B entries each) */
void ms_loop_sample_sense(const ms_loop_batch *b, int64_t k, double *TD, double *YM, double *YE);
/* sample k of every scenario still alive (ALIVE[j] != 0) under its command row CMD[j] (N_CMD entries): the command
 * checks, the plant, the failure checks, the metrics and the recorded rows; a scenario whose run cannot go on gets
 * ALIVE[j] = 0 */
void ms_loop_sample_advance(const ms_loop_batch *b, int64_t k, const double *TD, const double *YM, const double *YE,
                            const double *CMD, uint8_t *ALIVE);
/* every scenario's metrics and outcome at the end of its run */
void ms_loop_sample_finish(const ms_loop_batch *b);

#endif
