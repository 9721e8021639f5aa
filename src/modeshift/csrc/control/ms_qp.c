/* ms_qp.c - the constrained MPC's QPs solved by OSQP's generated code (osqp/, written by OSQP's code generator).
 * Mirrors modeshift.control.qp.OsqpBackend: set-up at the first QP of a run, then update(q, l, u) and solve.
 * The package's own source, shipped unchanged; the QPs' sizes and unscaled matrices from ms_config.h. */
#include "ms_qp.h"

#include "osqp.h"
#include "msq_workspace.h"
#if MS_QP_N_WORKSPACES > 1
#include "msp_workspace.h"
#endif
/* OSQP internals that osqp_setup uses (the set-up at the first QP of a run) */
#include "types.h"
#include "auxil.h"
#include "scaling.h"
#include "algebra_matrix.h"
#include "algebra_vector.h"

/* P = triu(H) and A = [I; A_c] of each QP as the Python controller passes them to osqp_setup (csc values,
 * unscaled) */
static const OSQPFloat MS_QP_MSQ_PX[] = MS_QP_MSQ_PX_INIT;
static const OSQPFloat MS_QP_MSQ_AX[] = MS_QP_MSQ_AX_INIT;
#if MS_QP_N_WORKSPACES > 1
static const OSQPFloat MS_QP_MSP_PX[] = MS_QP_MSP_PX_INIT;
static const OSQPFloat MS_QP_MSP_AX[] = MS_QP_MSP_AX_INIT;
#endif

typedef struct {
    OSQPSolver *solver;
    int n;                /* variables */
    int m;                /* constraint rows [I; A] */
    OSQPInt nnz_p;        /* entries of P */
    OSQPInt nnz_a;        /* entries of A */
    const OSQPFloat *px;
    const OSQPFloat *ax;
    OSQPFloat rho0;       /* the settings' initial ADMM step */
} ms_qp_workspace;

static const ms_qp_workspace MS_QP_WS[MS_QP_N_WORKSPACES] = {
    {&msq_solver, MS_QP_MSQ_N, MS_QP_MSQ_M, MS_QP_MSQ_NNZ_P, MS_QP_MSQ_NNZ_A, MS_QP_MSQ_PX, MS_QP_MSQ_AX,
     MS_QP_MSQ_RHO0}
#if MS_QP_N_WORKSPACES > 1
    , {&msp_solver, MS_QP_MSP_N, MS_QP_MSP_M, MS_QP_MSP_NNZ_P, MS_QP_MSP_NNZ_A, MS_QP_MSP_PX, MS_QP_MSP_AX,
       MS_QP_MSP_RHO0}
#endif
};

static long ms_qp_iterations = 0;
static long ms_qp_count[MS_QP_N_WORKSPACES];

static OSQPFloat ms_qp_l[MS_QP_M_MAX];
static OSQPFloat ms_qp_u[MS_QP_M_MAX];

/* osqp_setup's work on a generated workspace, with this run's first QP of it (q, l, u) */
static int ms_qp_setup(const ms_qp_workspace *ws, const OSQPFloat *q, const OSQPFloat *l, const OSQPFloat *u)
{
    OSQPSolver *s = ws->solver;
    OSQPWorkspace *w = s->work;
    OSQPInt flag;
    s->settings->rho = ws->rho0;
    OSQPMatrix_update_values(w->data->P, ws->px, OSQP_NULL, ws->nnz_p);
    OSQPMatrix_update_values(w->data->A, ws->ax, OSQP_NULL, ws->nnz_a);
    OSQPVectorf_from_raw(w->data->q, q);
    OSQPVectorf_from_raw(w->data->l, l);
    OSQPVectorf_from_raw(w->data->u, u);
    scale_data(s);
    set_rho_vec(s);
    flag = w->linsys_solver->update_rho_vec(w->linsys_solver, w->rho_vec, s->settings->rho);
    if (flag) return -1;
    flag = w->linsys_solver->update_matrices(w->linsys_solver, w->data->P, OSQP_NULL, ws->nnz_p, w->data->A,
                                             OSQP_NULL, ws->nnz_a);
    if (flag) return -1;
    osqp_cold_start(s);
    s->info->status_polish = OSQP_POLISH_NOT_PERFORMED;
    update_status(s->info, OSQP_UNSOLVED);
    s->info->rho_updates = 0;
    s->info->rho_estimate = s->settings->rho;
    s->info->obj_val = OSQP_INFTY;
    s->info->prim_res = OSQP_INFTY;
    s->info->dual_res = OSQP_INFTY;
    s->info->rel_kkt_error = OSQP_INFTY;
    w->last_rel_kkt = OSQP_INFTY;
    w->rho_updated = 0;
    return 0;
}

int ms_qp_solve(int k, int fresh, const ms_real *f, const ms_real *low, const ms_real *up, ms_real *z)
{
    const ms_qp_workspace *ws;
    OSQPSolver *s;
    int i, ok;
    if (k < 0 || k >= MS_QP_N_WORKSPACES) return -1;
    ws = &MS_QP_WS[k];
    s = ws->solver;
    ms_qp_count[k] += 1;
    /* modeshift.control.qp.osqp_bounds: an absent bound (modeshift's 1e20) as OSQP's infinity, so that OSQP
     * treats its row as unbounded (rho_min for it, and no 1e20 times its multiplier's rounding noise in the
     * duality gap) */
    for (i = 0; i < ws->m; ++i) {
        ms_qp_l[i] = low[i] <= -MS_QP_INF ? -OSQP_INFTY : low[i];
        ms_qp_u[i] = up[i] >= MS_QP_INF ? OSQP_INFTY : up[i];
    }
    low = ms_qp_l;
    up = ms_qp_u;
    if (fresh && ms_qp_setup(ws, f, low, up) != 0) return -1;
    if (osqp_update_data_vec(s, f, low, up) != 0) return -1;  /* OsqpBackend.solve_stacked: update(q, l, u) */
    osqp_solve(s);
    ms_qp_iterations = (long)s->info->iter;
    ok = s->info->status_val == OSQP_SOLVED || s->info->status_val == OSQP_SOLVED_INACCURATE;
    for (i = 0; i < ws->n; ++i) {
        z[i] = s->solution->x[i];
        if (!(z[i] == z[i] && z[i] - z[i] == 0)) ok = 0;
    }
    return ok ? 1 : -1;
}

long ms_qp_last_iterations(void)
{
    return ms_qp_iterations;
}

long ms_qp_solves(int k)
{
    return k >= 0 && k < MS_QP_N_WORKSPACES ? ms_qp_count[k] : 0;
}
