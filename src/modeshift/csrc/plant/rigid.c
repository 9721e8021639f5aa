/* Exact zero-order-hold integration of the rigid driveline of one scenario over one held sample.
 *
 * Between two controller samples the commanded torques are held.  Within each clutch phase the two shafts
 * obey scalar linear ODEs J w' = u - c w (paper eqs. (4)-(6) with the linearised road load of section 2.1),
 * whose exact solution is w(t) = w0 + g t phi1(-c t / J) with g = (u - c w0) / J.  A sample is cut into
 * segments at the events: slipping -> locked when the slip s = w_e - w_m reaches zero and the torque needed
 * to stay locked is within the static capacity (else the slip reverses); locked -> slipping (break-away)
 * when the needed torque leaves [-mu_l F_c R_c, +mu_l F_c R_c].  Event times are located to machine
 * precision (closed form for break-away, safeguarded Newton for the slip zero).  The quadratic road load
 * (k2 w |w|) is linearised about the speed at the start of each segment.  The friction work (31) is
 * integrated in closed form; the energies by 5-point Gauss-Legendre quadrature of the exact solution, only
 * when asked for.  Without the ISG start model the engine reaches idle at once when first requested; the
 * kinetic energy this puts into the engine side is booked as E_isg_J.
 *
 * Compiled with -ffp-contract=off and without -ffast-math: every operation in the order written.
 */
#include <math.h>
#include "ms_plant_internal.h"

/* exact solution of J w' = u - c w after time t */
static inline double lin(double w0, double u, double c, double J, double t) {
    double g = (u - c * w0) / J;
    double gt = g * t;
    /* a shaft at rest under no net torque (g t = 0): w0 + g t phi1 is w0 + g t for any finite phi1 >= 0, which
       phi1(z) is for every z <= 700 */
    if (gt == 0.0 && -c * t / J <= 700.0) return w0 + gt;
    return w0 + gt * ms_phi1(-c * t / J);
}

/* lin with phi1(-c t / J) given (a whole sample of a shaft whose c does not depend on the speed) */
static inline double lin_phi(double w0, double u, double c, double J, double t, double phi) {
    double g = (u - c * w0) / J;
    return w0 + g * t * phi;
}

/* integral of the exact solution over [0, t] */
static inline double lin_int(double w0, double u, double c, double J, double t) {
    double g = (u - c * w0) / J;
    return w0 * t + g * t * t * ms_phi2(-c * t / J);
}

/* lin_int with phi2(-c t / J) given */
static inline double lin_int_phi(double w0, double u, double c, double J, double t, double phi2) {
    double g = (u - c * w0) / J;
    return w0 * t + g * t * t * phi2;
}

/* derivative w'(t) of the exact solution */
static inline double lin_rate(double w0, double u, double c, double J, double t) {
    double g = (u - c * w0) / J;
    return g * exp(-c * t / J);
}

/* time in (0, h] at which w_e - w_m = 0 (a sign change is known to exist) */
static double slip_zero(double wm, double we, double um, double cm, double Jm, double ue, double ce, double Je,
                        double h) {
    double a = 0.0, b = h;
    double sa = we - wm;
    double sdot = lin_rate(we, ue, ce, Je, 0.0) - lin_rate(wm, um, cm, Jm, 0.0);
    double t = sdot != 0.0 ? -sa / sdot : 0.5 * h;
    if (!(a < t && t < b)) t = 0.5 * h;
    for (int it = 0; it < 60; it++) {
        double s = lin(we, ue, ce, Je, t) - lin(wm, um, cm, Jm, t);
        if (s == 0.0) return t;
        if ((s > 0.0) == (sa > 0.0)) {
            a = t;
        } else {
            b = t;
        }
        double ds = lin_rate(we, ue, ce, Je, t) - lin_rate(wm, um, cm, Jm, t);
        double tn = ds != 0.0 ? t - s / ds : 0.5 * (a + b);
        if (!(a < tn && tn < b)) tn = 0.5 * (a + b);
        if (fabs(tn - t) <= 1e-15 * h) return tn;
        t = tn;
    }
    return t;
}

/* the vehicle's acceleration (R / i) w_m'(t) at the accelerometer instants in the segment [t0, t0 + tau) from
   the exact solution of the motor-side shaft J w' = u - c w from w0 (all remaining instants if last) */
static inline __attribute__((always_inline)) void emit_acc(ms_acc_grid *g, double t0, double tau, int last,
                                                           double w0, double u, double c, double J, double scale) {
    /* w'(t) = g e^{-c t / J}: the exponential at the segment's first instant, then from instant to instant by
       the factor e^{-c dt / J} (the instants are dt apart), one product per instant instead of an exponential */
    const double gr = (u - c * w0) / J; /* the segment's g of lin(), computed once where both are inlined */
    double e = 0.0, r = 0.0;
    int have = 0;
    int32_t q = g->q;
    const int32_t n = g->n;
    double *buf = g->buf;
    while (q < n) {
        double tq = ms_max((double)(g->j0 + q) * g->dt - g->t0, 0.0); /* ms_acc_next_offset */
        if (!last && tq >= t0 + tau) break;
        if (!have) {
            double x = -c * ms_max(tq - t0, 0.0) / J;
            e = x == 0.0 ? 1.0 : exp(x); /* exp(+-0) = 1 exactly: the segment starts on an instant */
            r = exp(-c * g->dt / J);
            have = 1;
        } else {
            e *= r;
        }
        buf[q] = scale * (gr * e);
        q += 1;
    }
    g->q = q;
}

void ms_phi_fill(int64_t n, const double *z, double *phi1, double *phi2) {
    for (int64_t i = 0; i < n; i++) {
        phi1[i] = ms_phi1(z[i]);
        phi2[i] = ms_phi2(z[i]);
    }
}

void ms_rigid_step(const ms_plant_params *p, ms_plant_state *s, double Tm, double Te_cmd, double T_c_cmd,
                   int eng_cmd, double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies,
                   ms_plant_out *out, ms_acc_grid *g) {
    const double acc_scale = p->wheel_radius_m / p->gear_ratio; /* vehicle acceleration per motor-shaft rate */
    const double Jm = p->J_m_eq_kg_m2;
    const double Je = p->J_e_kg_m2;
    const double bm = p->b_m_Nms_rad;
    const double be = p->b_e_Nms_rad;
    const double clin = p->c_lin_Nms_rad;
    const double L0r = p->L0_Nm;
    const double Lb = s->T_brake_Nm; /* friction brake on the motor shaft (drive cycles; 0 otherwise) */
    const double L0 = L0r + Lb;
    const double k2 = p->k2_Nms2_rad2;
    double cap_k = ms_min(fabs(T_c_cmd), p->cap_max_Nm);
    double cap_s = cap_k * p->mu_ratio;
    double E_isg = 0.0;
    const int cstart = p->clutch_start != 0;
    int eng_on;
    double Te;
    if (cstart) {
        /* engine without a starter: it fires once the clutch has cranked it to the firing speed;
           unfired it resists with its mean drag (static up to the drag at standstill) */
        if (eng_cmd) {
            if (s->engine_on == 0 && s->omega_e_rad_s >= p->omega_fire_rad_s) {
                s->engine_on = 1;
                s->t_fired_s = 0.0;
            }
        } else {
            s->engine_on = 0;
        }
        eng_on = s->engine_on != 0;
        if (eng_on) {
            Te = s->t_fired_s >= p->t_first_s ? Te_cmd : p->T_first_Nm;
            s->t_fired_s += h;
        } else if (s->omega_e_rad_s > 0.0) {
            Te = -p->T_drag_Nm;
        } else {
            Te = s->omega_m_rad_s > 0.0 ? -ms_min(p->T_drag_Nm, cap_k) : 0.0;
        }
    } else {
        /* engine start (paper: the ISG brings the engine to idle; taken as instant) */
        if (eng_cmd && s->engine_on == 0) {
            s->engine_on = 1;
            if (s->omega_e_rad_s < p->omega_idle_rad_s) {
                E_isg = 0.5 * Je * (p->omega_idle_rad_s * p->omega_idle_rad_s - s->omega_e_rad_s * s->omega_e_rad_s);
                s->omega_e_rad_s = p->omega_idle_rad_s;
            }
        }
        if (!eng_cmd) s->engine_on = 0;
        eng_on = s->engine_on != 0;
        Te = eng_on ? Te_cmd : 0.0;
    }
    double wm = s->omega_m_rad_s;
    double we = s->omega_e_rad_s;
    int ph = s->phase;
    int sd = s->slip_sign;
    /* phase at the start of the sample */
    if (cap_k == 0.0) {
        ph = MS_OPEN;
    } else if (ph == MS_OPEN) {
        double s0 = we - wm;
        if (s0 != 0.0) {
            ph = MS_SLIP;
            sd = s0 > 0.0 ? 1 : -1;
        } else {
            ph = MS_LOCKED; /* checked for break-away below */
        }
    }
    double t_lock = NAN, t_break = NAN;
    double Wf = 0.0, IntTc = 0.0, Em = 0.0, Ee = 0.0, Ev = 0.0, Er = 0.0, Eb = 0.0;
    double t_done = 0.0, IntTm = 0.0, IntTe = 0.0, cap_int = 0.0;
    int armed = !isnan(T_c_lk);
    const int armed0 = armed;
    for (int seg = 0; seg < 8; seg++) {
        double rem = h - t_done;
        if (rem <= 0.0) break;
        int whole = t_done == 0.0; /* the segment is the whole sample: phi1 of each shaft is a constant (k2 = 0) */
        if (ph == MS_LOCKED) {
            double w0 = wm;
            double c = bm + be + clin + 2.0 * k2 * fabs(w0);
            double Lc = L0 - k2 * w0 * fabs(w0);
            double Jt = Jm + Je;
            double u = Tm + Te - Lc;
            /* needed clutch torque (motor side) = Te - be w - Je w'(w), affine in w */
            double alpha = Te - Je * u / Jt;
            double beta = -be + Je * c / Jt;
            double Tn0 = alpha + beta * w0;
            double w1, phi2_rem = 0.0; /* phi2 of the whole remaining segment, with its phi1 (one expm1 for both) */
            int have_phi2 = 0;
            if (whole && k2 == 0.0) {
                w1 = lin_phi(w0, u, c, Jt, rem, p->phi1_t);
            } else {
                double phi1_rem;
                ms_phi12(-c * rem / Jt, &phi1_rem, &phi2_rem);
                have_phi2 = 1;
                w1 = lin_phi(w0, u, c, Jt, rem, phi1_rem); /* lin(w0, u, c, Jt, rem) */
            }
            double Tn1 = alpha + beta * w1;
            double tau;
            int tgt_sign;
            if (fabs(Tn0) > cap_s) {
                tau = 0.0;
                tgt_sign = Tn0 > 0.0 ? 1 : -1;
            } else if (fabs(Tn1) > cap_s) {
                tgt_sign = Tn1 > 0.0 ? 1 : -1;
                /* beta != 0 here: with beta = 0 the needed torque is constant, Tn1 == Tn0, handled above */
                double w_star = (tgt_sign * cap_s - alpha) / beta;
                /* the instant the speed reaches w_star: a "slip" against a constant speed w_star */
                tau = slip_zero(w0, w_star, u, c, Jt, 0.0, 0.0, 1.0, rem);
            } else {
                tau = rem;
                tgt_sign = 0;
            }
            emit_acc(g, t_done, tau, tau >= rem, w0, u, c, Jt, acc_scale);
            IntTm += Tm * tau;
            IntTe += Te * tau;
            cap_int += cap_k * tau;
            if (tau > 0.0) {
                double wint;
                if (whole && k2 == 0.0 && tau == rem) {
                    wint = lin_int_phi(w0, u, c, Jt, tau, p->phi2_t);
                } else if (have_phi2 && tau == rem) {
                    wint = lin_int_phi(w0, u, c, Jt, tau, phi2_rem); /* lin_int(w0, u, c, Jt, tau) */
                } else {
                    wint = lin_int(w0, u, c, Jt, tau);
                }
                IntTc += alpha * tau + beta * wint;
                if (energies) {
                    for (int q = 0; q < 5; q++) {
                        double tq = MS_GL_X[q] * tau;
                        double wq = lin(w0, u, c, Jt, tq);
                        double wt = MS_GL_W[q] * tau;
                        Em += wt * Tm * wq;
                        Ee += wt * Te * wq;
                        Ev += wt * (bm + be) * wq * wq;
                        Er += wt * (clin * wq + L0r + k2 * wq * fabs(wq)) * wq;
                        Eb += wt * Lb * wq;
                    }
                }
                wm = tau < rem ? lin(w0, u, c, Jt, tau) : w1;
                we = wm;
            }
            t_done += tau;
            if (tgt_sign != 0) {
                ph = MS_SLIP;
                sd = tgt_sign;
                t_break = t_done;
            }
        } else {
            double Tc = ph == MS_SLIP ? sd * cap_k : 0.0;
            double cm = bm + clin + 2.0 * k2 * fabs(wm);
            double um = Tm + Tc - (L0 - k2 * wm * fabs(wm));
            double ce = be;
            double ue = Te - Tc;
            double wm1, we1;
            double phi2_m = 0.0, phi2_e = 0.0; /* slipping: phi2 of the whole remaining segment of each shaft */
            int have_phi2 = 0;
            if (whole && k2 == 0.0) {
                wm1 = lin_phi(wm, um, cm, Jm, rem, p->phi1_m);
                we1 = lin_phi(we, ue, ce, Je, rem, p->phi1_e);
            } else if (ph == MS_SLIP) {
                /* lin() of each shaft, with the phi2 the slip's integral takes (one expm1 for both) */
                double phi1_m, phi1_e;
                ms_phi12(-cm * rem / Jm, &phi1_m, &phi2_m);
                ms_phi12(-ce * rem / Je, &phi1_e, &phi2_e);
                have_phi2 = 1;
                wm1 = lin_phi(wm, um, cm, Jm, rem, phi1_m);
                we1 = lin_phi(we, ue, ce, Je, rem, phi1_e);
            } else {
                wm1 = lin(wm, um, cm, Jm, rem);
                we1 = lin(we, ue, ce, Je, rem);
            }
            double tau = rem;
            int lock = 0;
            if (ph == MS_SLIP) {
                double s1 = we1 - wm1;
                if (s1 == 0.0 || (s1 > 0.0) != (sd > 0)) {
                    tau = slip_zero(wm, we, um, cm, Jm, ue, ce, Je, rem);
                    lock = 1;
                }
            } else if (armed && we != wm) {
                /* open clutch (zero capacity) with an armed lock-up: the synchronisation trigger fires
                   when the speeds meet */
                double s1 = we1 - wm1;
                if (s1 == 0.0 || (s1 > 0.0) != (we > wm)) {
                    tau = slip_zero(wm, we, um, cm, Jm, ue, ce, Je, rem);
                    lock = 1;
                }
            }
            emit_acc(g, t_done, tau, tau >= rem, wm, um, cm, Jm, acc_scale);
            if (energies) {
                /* energies over [0, tau] */
                for (int q = 0; q < 5; q++) {
                    double tq = MS_GL_X[q] * tau;
                    double wmq = lin(wm, um, cm, Jm, tq);
                    double weq = lin(we, ue, ce, Je, tq);
                    double wt = MS_GL_W[q] * tau;
                    Em += wt * Tm * wmq;
                    Ee += wt * Te * weq;
                    Ev += wt * (bm * wmq * wmq + be * weq * weq);
                    Er += wt * (clin * wmq + L0r + k2 * wmq * fabs(wmq)) * wmq;
                    Eb += wt * Lb * wmq;
                }
            }
            IntTm += Tm * tau;
            IntTe += Te * tau;
            cap_int += cap_k * tau;
            if (ph == MS_SLIP) {
                double sint;
                if (whole && k2 == 0.0 && tau == rem) {
                    sint = (lin_int_phi(we, ue, ce, Je, tau, p->phi2_e) - lin_int_phi(wm, um, cm, Jm, tau, p->phi2_m));
                } else if (have_phi2 && tau == rem) {
                    sint = (lin_int_phi(we, ue, ce, Je, tau, phi2_e) - lin_int_phi(wm, um, cm, Jm, tau, phi2_m));
                } else {
                    sint = lin_int(we, ue, ce, Je, tau) - lin_int(wm, um, cm, Jm, tau);
                }
                Wf += cap_k * fabs(sint);
                IntTc += Tc * tau;
            }
            if (lock) {
                double w_c = lin(wm, um, cm, Jm, tau);
                wm = w_c;
                we = w_c;
                t_done += tau;
                if (armed) {
                    double Te_unfired = Te;
                    ms_armed_commands(p, T_m_lk, T_c_lk, T_e_lk, eng_on, &Tm, &Te, &cap_k, &cap_s);
                    if (cstart && !eng_on) Te = Te_unfired; /* an unfired engine keeps its drag */
                    armed = 0;
                }
                /* stay locked if the needed torque is within the static capacity */
                double c = bm + be + clin + 2.0 * k2 * fabs(w_c);
                double Lc = L0 - k2 * w_c * fabs(w_c);
                double u = Tm + Te - Lc;
                double Tn = Te - be * w_c - Je * (u - c * w_c) / (Jm + Je);
                ms_after_synchronisation(Tn, cap_s, cap_k, &ph, &sd, &t_lock, t_done);
            } else {
                wm = wm1;
                we = we1;
                t_done += tau;
            }
        }
    }
    int budget = 0;
    if (h - t_done > 1e-9 * h) {
        /* event budget exhausted (pathological chattering): never return a truncated sample as a number;
           the closed loop reports the run as stopped by its event budget */
        wm = NAN;
        we = NAN;
        budget = 1;
    }
    if (cstart && !eng_on && we < 0.0 && ph != MS_LOCKED) {
        we = 0.0; /* the unfired engine's drag holds it at standstill (it does not turn backwards) */
    }
    s->omega_m_rad_s = wm;
    s->omega_e_rad_s = we;
    s->omega_wheel_rad_s = wm / p->gear_ratio;
    s->phase = ph;
    s->slip_sign = sd;
    ms_write_outputs(out, h, IntTm, IntTe, IntTc, Wf, t_lock, t_break, Em, Ee, Ev, Er, E_isg, budget, cap_int);
    out->armed_taken = armed0 && !armed;
    out->E_shaft_J = 0.0;
    out->E_brake_J = Eb;
}
