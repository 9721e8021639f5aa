/* The plant over one sample in pieces: clutch friction that depends on the slip speed and on the plate
 * temperature, and the backlash of a compliant half-shaft (one scenario, one sample).
 *
 * The friction coefficient of a slipping clutch is
 *     mu(|s|, T) = [mu_s + (mu_l - mu_s) exp(-(|s| / s_St)^delta)] g(T),   g(T) = max(1 + k_T (T - T_ref), 0.1),
 * a Stribeck-like curve from the static coefficient mu_l at zero slip to the kinetic mu_s at fast slip, times a
 * linear temperature factor (floored at a tenth); the static capacity of a locked clutch is mu_l g(T) F R.  The
 * command T_c is the capacity at mu_s (the paper's T_c = mu_s F_c R_c), so the plant realises T_c mu / mu_s.
 *
 * mu varies with the state, so the exact ZOH solution of rigid.c / compliant.c no longer holds over a sample.
 * The sample is cut at the instants j h_sub of a fixed physical grid (global time, independent of the sample
 * time): in each piece mu is frozen at the piece's start and the piece is integrated exactly, with its events
 * located, by the driveline's own integrator.  The trajectory converges as h_sub shrinks, and two sample times
 * whose samples both lie on the grid give the same plant for the same held commands.  The friction work of each
 * piece is exact for its frozen capacity, so the energy balance closes to rounding.  The plate temperature
 * advances piece by piece through the lumped thermal model (thermal.c) with the piece's friction work.
 *
 * Backlash: the half-shaft's twist th has a dead zone of total width b (its play at the wheel); the shaft
 * torque is k (th - b/2) + d th' in contact on the drive side (th >= b/2), k (th + b/2) + d th' on the coast side
 * (th <= -b/2) and 0 inside the gap.  Each region is linear, integrated exactly by compliant.c (the twist shifted
 * by -+b/2; k = d = 0 in the gap); the instants the twist enters or leaves the gap are located by bisection on the
 * piece's length (to 1e-13 of a sample), and the integration goes on from there in the new region.
 */
#include <math.h>
#include "ms_plant_internal.h"

double ms_friction_factor(const ms_plant_params *p, double slip_rad_s, double T_plate_C, double *static_ratio) {
    /* mu(|slip|, T) / mu_s; *static_ratio: mu_l / mu(|slip|) (the locked clutch's static over kinetic) */
    double e = 0.0;
    if (p->stribeck_slip_rad_s > 0.0) e = exp(-pow(fabs(slip_rad_s) / p->stribeck_slip_rad_s, p->stribeck_exponent));
    double f_slip = 1.0 + (p->mu_ratio - 1.0) * e;
    double g = ms_max(1.0 + p->mu_temp_coeff_per_K * (T_plate_C - p->mu_temp_ref_C), 0.1);
    *static_ratio = p->mu_ratio / f_slip;
    return f_slip * g;
}

/* the accelerometer instants of the piece [a, b) of the sample (the last piece takes all that remain) */
static ms_acc_grid piece_grid(const ms_acc_grid *g, double a, double b, int last) {
    ms_acc_grid sg;
    sg.j0 = g->j0 + g->q;
    sg.t0 = g->t0 + a;
    sg.dt = g->dt;
    sg.q = 0;
    sg.buf = g->buf + g->q;
    int32_t n = 0;
    if (last) {
        n = g->n - g->q;
    } else {
        while (g->q + n < g->n && (double)(sg.j0 + n) * g->dt - g->t0 < b) n++;
    }
    sg.n = n;
    return sg;
}

/* the backlash region of a twist: +1 drive-side contact, -1 coast-side contact, 0 inside the gap */
static int bl_region(double twist, double half) {
    if (twist >= half) return 1;
    if (twist <= -half) return -1;
    return 0;
}

/* one piece of length dt from the state *s0 in backlash region r (r = 0 and half = 0 without backlash):
   the state after it into *s1, the outputs into *o */
static void run_piece(const ms_plant_params *q, const ms_plant_state *s0, ms_plant_state *s1, int r, double half,
                      int compliant, double Tm, double Te, double Tc, int eng_cmd, double T_m_lk, double T_c_lk,
                      double T_e_lk, double dt, int energies, ms_plant_out *o, ms_acc_grid *sg) {
    *s1 = *s0;
    if (!compliant) {
        ms_rigid_step(q, s1, Tm, Te, Tc, eng_cmd, T_m_lk, T_c_lk, T_e_lk, dt, energies, o, sg);
        return;
    }
    if (half > 0.0) {
        ms_plant_params qb = *q;
        if (r == 0) {
            qb.k_s_Nm_rad = 0.0; /* inside the gap the shaft carries nothing */
            qb.d_s_Nms_rad = 0.0;
        }
        s1->twist_rad -= r * half;
        ms_compliant_step(&qb, s1, Tm, Te, Tc, eng_cmd, T_m_lk, T_c_lk, T_e_lk, dt, energies, o, sg);
        s1->twist_rad += r * half;
    } else {
        ms_compliant_step(q, s1, Tm, Te, Tc, eng_cmd, T_m_lk, T_c_lk, T_e_lk, dt, energies, o, sg);
    }
}

/* the sample in pieces of the grid hs (INFINITY: one piece, cut only at contact events); locked_floor: mu of the
   locked clutch at the lower of its values at the sample's two ends (see ms_substep_step) */
static void span(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_e, double T_c, int eng_cmd,
                 double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies, ms_plant_out *out,
                 ms_acc_grid *g, double hs, int locked_floor) {
    ms_plant_params q = *p;
    const int compliant = p->k_s_Nm_rad > 0.0;
    const double half = compliant ? 0.5 * p->backlash_rad : 0.0;
    const double t0 = (double)s->sample * h;
    double IntTm = 0.0, IntTe = 0.0, IntTc = 0.0, Wf = 0.0, Em = 0.0, Ee = 0.0, Ev = 0.0, Er = 0.0, Eb = 0.0;
    double Es = 0.0, E_isg = 0.0, cap_int = 0.0, t_lock = NAN, t_break = NAN;
    int budget = 0, taken = 0, contacts = 0;
    double Tm = T_m, Te = T_e, Tc = T_c, lk_c = T_c_lk;
    /* the first grid instant after the sample's start */
    int64_t j = 0;
    if (isfinite(hs)) {
        j = (int64_t)floor(t0 / hs) + 1;
        while ((double)j * hs - t0 <= 1e-9 * hs) j++;
    }
    double a = 0.0;
    ms_plant_out o; /* one piece's outputs (its accelerometer samples go straight into the sample's buffer) */
    ms_plant_state s1;
    while (a < h && !budget) {
        double b = isfinite(hs) ? (double)j * hs - t0 : h;
        int last = !(b < h - 1e-9 * (isfinite(hs) ? hs : h));
        if (last) b = h;
        j++;
        /* the grid piece [a, b), cut further at the backlash's contact events */
        while (a < b) {
            double dt = b - a;
            /* mu frozen at the piece's start */
            double ratio;
            double f = ms_friction_factor(p, s->omega_e_rad_s - s->omega_m_rad_s, s->T_plate_C, &ratio);
            if (locked_floor) {
                /* locked, no friction work: the plates only cool, exactly, to T1 at the sample's end */
                double heat, r1;
                double T1 = ms_clutch_thermal_step(s->T_plate_C, 0.0, h, p->heat_capacity_J_K, p->cooling_W_K,
                                                   p->housing_temp_C,
                                                   ms_thermal_decay(p->heat_capacity_J_K, p->cooling_W_K, h), &heat);
                f = ms_min(ms_friction_factor(p, 0.0, s->T_plate_C, &ratio), ms_friction_factor(p, 0.0, T1, &r1));
                ratio = 1.0;
            }
            q.mu_ratio = ratio;
            q.cap_max_Nm = p->cap_max_Nm * f;
            double Tc_p = ms_min(fabs(Tc), p->cap_max_Nm) * f;
            double lk_p = isnan(lk_c) ? NAN : ms_min(fabs(lk_c), p->cap_max_Nm) * f;
            if (!compliant) {
                /* the whole-piece phi of each shaft (rigid.c uses them for a segment that is the whole step) */
                double zm = -(p->b_m_Nms_rad + p->c_lin_Nms_rad) * dt / p->J_m_eq_kg_m2;
                double ze = -p->b_e_Nms_rad * dt / p->J_e_kg_m2;
                double zt = -(p->b_m_Nms_rad + p->b_e_Nms_rad + p->c_lin_Nms_rad) * dt /
                            (p->J_m_eq_kg_m2 + p->J_e_kg_m2);
                ms_phi12(zm, &q.phi1_m, &q.phi2_m); /* ms_phi1(zm), ms_phi2(zm) */
                ms_phi12(ze, &q.phi1_e, &q.phi2_e);
                ms_phi12(zt, &q.phi1_t, &q.phi2_t);
            }
            int r = half > 0.0 ? bl_region(s->twist_rad, half) : 0;
            int piece_last = last && b == h;
            ms_acc_grid sg = piece_grid(g, a, b, piece_last);
            run_piece(&q, s, &s1, r, half, compliant, Tm, Te, Tc_p, eng_cmd, T_m_lk, lk_p, T_e_lk, dt, energies, &o,
                      &sg);
            if (half > 0.0 && !o.event_budget && bl_region(s1.twist_rad, half) != r && contacts < 64) {
                /* the twist left its region inside the piece: locate the first instant it is outside */
                double lo = 0.0, hi = dt;
                for (int it = 0; it < 80 && hi - lo > 1e-13 * h; it++) {
                    double mid = 0.5 * (lo + hi);
                    ms_acc_grid tg = piece_grid(g, a, a + mid, 0);
                    run_piece(&q, s, &s1, r, half, compliant, Tm, Te, Tc_p, eng_cmd, T_m_lk, lk_p, T_e_lk, mid,
                              0, &o, &tg);
                    if (bl_region(s1.twist_rad, half) == r) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                dt = hi;
                sg = piece_grid(g, a, a + dt, 0);
                run_piece(&q, s, &s1, r, half, compliant, Tm, Te, Tc_p, eng_cmd, T_m_lk, lk_p, T_e_lk, dt, energies,
                          &o, &sg);
                /* the new region starts exactly on the contact face */
                int r1 = bl_region(s1.twist_rad, half);
                if (r1 != r) s1.twist_rad = r1 != 0 ? r1 * half : ms_clip(s1.twist_rad, -half, half);
                contacts++;
            }
            *s = s1;
            g->q += sg.q;
            IntTm += o.T_m_Nm * dt;
            IntTe += o.T_e_Nm * dt;
            IntTc += o.T_c_Nm * dt;
            cap_int += o.cap_Nm * dt;
            Wf += o.W_fric_J;
            Em += o.E_motor_J;
            Ee += o.E_engine_J;
            Ev += o.E_viscous_J;
            Er += o.E_road_J;
            Es += o.E_shaft_J;
            E_isg += o.E_isg_J;
            if (!compliant) Eb += o.E_brake_J;
            if (isnan(t_lock) && !isnan(o.t_lock_s)) t_lock = a + o.t_lock_s;
            if (isnan(t_break) && !isnan(o.t_break_s)) t_break = a + o.t_break_s;
            if (p->friction_model != 0) {
                double heat;
                double decay = ms_thermal_decay(p->heat_capacity_J_K, p->cooling_W_K, dt);
                s->T_plate_C = ms_clutch_thermal_step(s->T_plate_C, o.W_fric_J, dt, p->heat_capacity_J_K,
                                                      p->cooling_W_K, p->housing_temp_C, decay, &heat);
            }
            if (o.event_budget || contacts >= 64) {
                budget = 1;
                break;
            }
            if (o.armed_taken) {
                /* the armed lock-up commands hold for the rest of the sample */
                Tm = T_m_lk;
                Te = T_e_lk;
                Tc = T_c_lk;
                lk_c = NAN;
                taken = 1;
            }
            a += dt;
            if (b - a <= 1e-13 * h) a = b;
        }
    }
    if (budget) {
        /* never a truncated sample as a number: the closed loop reports the run as stopped by its event budget */
        s->omega_m_rad_s = NAN;
        s->omega_e_rad_s = NAN;
    }
    ms_write_outputs(out, h, IntTm, IntTe, IntTc, Wf, t_lock, t_break, Em, Ee, Ev, Er, E_isg, budget, cap_int);
    out->E_brake_J = Eb;
    out->E_shaft_J = Es;
    out->armed_taken = taken;
}

void ms_substep_step(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_e, double T_c, int eng_cmd,
                     double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies, ms_plant_out *out,
                     ms_acc_grid *g) {
    /* the friction model's grid of sub-steps; without it the sample is one piece (cut only at contact events) */
    const double hs = p->friction_model != 0 ? p->substep_s : INFINITY;
    if (p->friction_model != 0 && isnan(T_c_lk)) {
        /* Where mu cannot act, the grid is not needed: a clutch commanded open transmits nothing whatever mu is,
           and a locked clutch moves with the driveline whatever its capacity, which only bounds the torque it
           may carry.  Such a sample is integrated as one piece (the plates only cool, exactly); a locked one
           with the static capacity at the lower of its values at the sample's two ends.  If the clutch stays
           open, or stays locked under that lower bound (so under every value in between), the result is that
           of the grid; else the sample is integrated again on the grid. */
        int open_cmd = T_c == 0.0;
        int locked = s->phase == MS_LOCKED && T_c != 0.0;
        if (open_cmd || locked) {
            ms_plant_state s0 = *s;
            int32_t q0 = g->q;
            span(p, s, T_m, T_e, T_c, eng_cmd, T_m_lk, T_c_lk, T_e_lk, h, energies, out, g, INFINITY, locked);
            int held = open_cmd || (s->phase == MS_LOCKED && isnan(out->t_break_s));
            if (held && !out->event_budget) return;
            *s = s0;
            g->q = q0;
        }
    }
    span(p, s, T_m, T_e, T_c, eng_cmd, T_m_lk, T_c_lk, T_e_lk, h, energies, out, g, hs, 0);
}
