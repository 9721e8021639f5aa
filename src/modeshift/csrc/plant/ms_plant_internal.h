/* Helpers shared by the plant's C files (not part of the binding). */
#ifndef MS_PLANT_INTERNAL_H
#define MS_PLANT_INTERNAL_H

#include <math.h>
#include "ms_common.h"
#include "ms_plant.h"

/* 5-point Gauss-Legendre nodes and weights on [0, 1] */
static const double MS_GL_X[5] = {0.04691007703066800, 0.23076534494715845, 0.5, 0.76923465505284155,
                                  0.95308992296933200};
static const double MS_GL_W[5] = {0.11846344252809454, 0.23931433524968324, 0.28444444444444444,
                                  0.23931433524968324, 0.11846344252809454};

static inline double ms_clip(double x, double lo, double hi) { return ms_min(ms_max(x, lo), hi); }

/* (e^z - 1) / z, accurate near 0 */
static inline double ms_phi1(double z) {
    if (fabs(z) < 1e-5) return 1.0 + z * (0.5 + z / 6.0);
    return expm1(z) / z;
}

/* (e^z - 1 - z) / z^2, accurate near 0 */
static inline double ms_phi2(double z) {
    if (fabs(z) < 1e-3) return 0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z / 120.0));
    return (expm1(z) - z) / (z * z);
}

/* ms_phi1(z) and ms_phi2(z) with one expm1 for both (the same values) */
static inline void ms_phi12(double z, double *phi1, double *phi2) {
    double em = fabs(z) < 1e-5 ? 0.0 : expm1(z); /* ms_phi2 needs it only where ms_phi1 does (|z| >= 1e-3) */
    *phi1 = fabs(z) < 1e-5 ? 1.0 + z * (0.5 + z / 6.0) : em / z;
    *phi2 = fabs(z) < 1e-3 ? 0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z / 120.0)) : (em - z) / (z * z);
}

/* the armed lock-up commands, which take over at synchronisation inside a sample (both plants) */
static inline void ms_armed_commands(const ms_plant_params *p, double T_m_lk, double T_c_lk, double T_e_lk,
                                     int eng_on, double *Tm, double *Te, double *cap_k, double *cap_s) {
    double ck = ms_min(fabs(T_c_lk), p->cap_max_Nm);
    *Tm = T_m_lk;
    *Te = eng_on ? T_e_lk : 0.0;
    *cap_k = ck;
    *cap_s = ck * p->mu_ratio;
}

/* the clutch phase when the slip reaches zero at t_done (the stick rule, both plants) */
static inline void ms_after_synchronisation(double Tn, double cap_s, double cap_k, int *ph, int *sd, double *t_lock,
                                            double t_done) {
    if (fabs(Tn) <= cap_s) {
        *ph = MS_LOCKED;
        if (isnan(*t_lock)) *t_lock = t_done;
    } else {
        *sd = Tn > 0.0 ? 1 : -1;
        if (cap_k > 0.0) *ph = MS_SLIP;
    }
}

/* the outputs of one sample: sample means from the integrals over it */
static inline void ms_write_outputs(ms_plant_out *out, double h, double IntTm, double IntTe, double IntTc, double Wf,
                                    double t_lock, double t_break, double Em, double Ee, double Ev, double Er,
                                    double E_isg, int budget, double cap_int) {
    out->T_m_Nm = IntTm / h;
    out->T_e_Nm = IntTe / h;
    out->T_c_Nm = IntTc / h;
    out->W_fric_J = Wf;
    out->t_lock_s = t_lock;
    out->t_break_s = t_break;
    out->E_motor_J = Em;
    out->E_engine_J = Ee;
    out->E_viscous_J = Ev;
    out->E_road_J = Er;
    out->E_isg_J = E_isg;
    out->event_budget = budget;
    out->cap_Nm = cap_int / h;
}

/* the accelerometer instants inside one sample: (j0 + q) dt - t0 from its start, q < n; q written so far */
typedef struct ms_acc_grid {
    int64_t j0;
    double t0;
    double dt;
    int32_t n;
    int32_t q;
    double *buf;
} ms_acc_grid;

/* offset of the next accelerometer instant from the start of the sample (>= 0) */
static inline double ms_acc_next_offset(const ms_acc_grid *g) {
    return ms_max((double)(g->j0 + g->q) * g->dt - g->t0, 0.0);
}

void ms_rigid_step(const ms_plant_params *p, ms_plant_state *s, double Tm, double Te_cmd, double T_c_cmd,
                   int eng_cmd, double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies,
                   ms_plant_out *out, ms_acc_grid *g);
void ms_compliant_step(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_e, double T_c_cmd,
                       int eng_cmd, double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies,
                       ms_plant_out *out, ms_acc_grid *g);
void ms_substep_step(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_e, double T_c, int eng_cmd,
                     double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies, ms_plant_out *out,
                     ms_acc_grid *g);
void ms_actuators_apply(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_c, double T_e,
                        int engine_on, double h, double *Tm_mean, double *cap_mean, double *Te_mean);
void ms_actuators_after_step(const ms_plant_params *p, ms_plant_state *s);

#endif
