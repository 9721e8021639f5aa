/* ms_qp.h - the constrained MPC's QPs (OSQP's generated code in osqp/).  The package's own source, shipped
 * unchanged; MS_QP_N_WORKSPACES from ms_config.h. */
#ifndef MS_QP_H
#define MS_QP_H

#include "ms_controller.h"

#define MS_QP_FULL 0   /* the full QP */
#define MS_QP_PAPER 1  /* the paper's QP without the engine-error variables (MS_QP_N_WORKSPACES = 2) */

/* Solve QP k: min 1/2 z'Hz + f'z, low <= [I; A] z <= up (H, A fixed); z: the solution (its n entries).
 * fresh: set the solver up on this QP first (QP k's first QP of a run).  Returns 1 solved, -1 failed. */
int ms_qp_solve(int k, int fresh, const ms_real *f, const ms_real *low, const ms_real *up, ms_real *z);

/* ADMM iterations of the last solve */
long ms_qp_last_iterations(void);

/* calls of ms_qp_solve for QP k since the program started */
long ms_qp_solves(int k);

#endif
