/* Driveline with a compliant half-shaft, integrated exactly between samples (one scenario, one sample).
 *
 * States, in motor-shaft and wheel coordinates: w_m (motor side, J_1 = J_m + J_c + J_gb), w_e (engine side,
 * J'_e), th (half-shaft twist at the wheel, th' = w_m / i - w_w), w_w (wheel, J_w = m R^2).  With the shaft
 * torque at the wheel T_s = k th + d (w_m / i - w_w):
 *   J_1 w_m' = T_m + T_c - b_m w_m - T_s / i,  J'_e w_e' = T_e - b_e w_e - T_c,  J_w w_w' = T_s - T_load(w_w);
 * locked: w_m = w_e with inertia J_1 + J'_e.  Between events the system is linear with held inputs,
 * z' = G z for z = [w_m, w_e, th, w_w, int w_m, int w_e, int th, int w_w, 1], so z(t) = expm(G t) z(0)
 * exactly; expm by scaling and squaring of a degree-18 Taylor polynomial.  Events -- the slip reaching
 * zero, the needed clutch torque of the locked driveline leaving +-mu_l F_c R_c -- are bracketed on 16
 * substeps per sample and located by bisection to 1e-13 of a sample.  k_2 is linearised about the speed at
 * the start of each segment.
 */
#include <math.h>
#include <string.h>
#include "ms_plant_internal.h"

#define NZ 9
#define N_SUB 16
#define NM (NZ * NZ)

typedef struct {
    double G[NM], X[NM], E[NM], T[NM], TMP[NM], EDT[NM];
} work;

/* c = a @ b, 9 x 9 row-major (c aliases neither) */
static void matmul(const double *a, const double *b, double *c) {
    for (int r = 0; r < NZ; r++) {
        for (int q = 0; q < NZ; q++) {
            double acc = 0.0;
            for (int k = 0; k < NZ; k++) acc += a[NZ * r + k] * b[NZ * k + q];
            c[NZ * r + q] = acc;
        }
    }
}

/* y = a @ x (y aliases neither) */
static void matvec(const double *a, const double *x, double *y) {
    for (int r = 0; r < NZ; r++) {
        double acc = 0.0;
        for (int k = 0; k < NZ; k++) acc += a[NZ * r + k] * x[k];
        y[r] = acc;
    }
}

/* expm(X) in w->E with X = G t / 2^sq already in w->X, E = T = I: the degree-18 Taylor polynomial, then sq
   squarings, every matrix product summed over k = 0..8 in order (the reference; any input) */
static void expm_dense(work *w, int sq) {
    for (int k = 1; k < 19; k++) {
        matmul(w->T, w->X, w->TMP);
        for (int q = 0; q < NM; q++) {
            w->T[q] = w->TMP[q] / k;
            w->E[q] += w->T[q];
        }
    }
    for (int i = 0; i < sq; i++) {
        matmul(w->E, w->E, w->TMP);
        for (int q = 0; q < NM; q++) w->E[q] = w->TMP[q];
    }
}

/* the same as expm_dense bit for bit, without the products whose factor is an exact zero of the generator's
   structure: G (so X and its powers) is zero in row 8 and in columns 4-7, and expm(X) is zero where I + the
   powers are.  A product with an exact-zero factor and a finite other factor is +-0; a sum starts at +0, is
   then never -0 (round to nearest), and x + (+-0) = x: leaving those products out changes no bit.  Returns 0
   (nothing is left in w->E that counts) when a matrix holds a non-finite number, where 0 * inf would have
   made a NaN: the caller then runs expm_dense.
   Columns 0-3 of a row are two pairs of doubles (GCC's and Clang's vector extension, SSE2 on x86-64): each
   lane is the scalar sum of expm_dense, the same products added in the same order, with the same roundings.
   A term or a squaring is non-finite where x * 0 summed over its new entries is NaN (a finite x gives +-0). */
typedef double v2d __attribute__((vector_size(16)));
static inline v2d ld2(const double *p) { v2d v; memcpy(&v, p, sizeof v); return v; }
static inline void st2(double *p, v2d v) { memcpy(p, &v, sizeof v); }
static inline v2d splat(double x) { v2d v = {x, x}; return v; }

/* rows 0-7 of M = A B over the structural non-zeros of B: M[r][c] = +0 + A[r][0] B[0][c] + ... + A[r][3] B[3][c]
   (then + A[r][r] B[r][c] for r >= 4 where squaring, + A[r][8] B[8][8] in column 8), c in {0, 1, 2, 3, 8} */
static void product_rows(const double *A, const double *B, double *M, int squaring) {
    const v2d zero = splat(0.0);
    const v2d b00 = ld2(B), b02 = ld2(B + 2), b10 = ld2(B + NZ), b12 = ld2(B + NZ + 2);
    const v2d b20 = ld2(B + 2 * NZ), b22 = ld2(B + 2 * NZ + 2), b30 = ld2(B + 3 * NZ), b32 = ld2(B + 3 * NZ + 2);
    const double b08 = B[8], b18 = B[NZ + 8], b28 = B[2 * NZ + 8], b38 = B[3 * NZ + 8], b88 = B[NZ * 8 + 8];
    for (int r = 0; r < 8; r++) {
        const double *a = A + NZ * r;
        const v2d a0 = splat(a[0]), a1 = splat(a[1]), a2 = splat(a[2]), a3 = splat(a[3]);
        v2d lo = zero, hi = zero;
        double c8 = 0.0;
        lo += a0 * b00; hi += a0 * b02; c8 += a[0] * b08;
        lo += a1 * b10; hi += a1 * b12; c8 += a[1] * b18;
        lo += a2 * b20; hi += a2 * b22; c8 += a[2] * b28;
        lo += a3 * b30; hi += a3 * b32; c8 += a[3] * b38;
        if (squaring) {
            if (r >= 4) {
                const v2d ar = splat(a[r]);
                lo += ar * ld2(B + NZ * r);
                hi += ar * ld2(B + NZ * r + 2);
                c8 += a[r] * B[NZ * r + 8];
            }
            c8 += a[8] * b88;
        }
        st2(M + NZ * r, lo);
        st2(M + NZ * r + 2, hi);
        M[NZ * r + 8] = c8;
    }
}

static int expm_structured(work *w, int sq) {
    double *X = w->X, *T = w->T, *E = w->E, *M = w->TMP;
    const v2d zero = splat(0.0);
    int ok = 1;
    for (int q = 0; q < NM; q++) ok &= isfinite(X[q]) != 0;
    for (int r = 0; r < NZ; r++) {
        ok &= X[NZ * 8 + r] == 0.0;
        for (int c = 4; c < 8; c++) ok &= X[NZ * r + c] == 0.0;
    }
    if (!ok) return 0;
    for (int k = 1; k < 19; k++) {
        if (k == 1) {
            /* T = I: the one term I[r][r] X[r][c], 1 * x = x */
            for (int r = 0; r < 8; r++) {
                st2(M + NZ * r, zero + ld2(X + NZ * r));
                st2(M + NZ * r + 2, zero + ld2(X + NZ * r + 2));
                M[NZ * r + 8] = 0.0 + X[NZ * r + 8];
            }
            for (int r = 0; r < NZ; r++) T[NZ * r + r] = 0.0; /* the rest of T = I X / 1: zeros */
        } else {
            product_rows(T, X, M, 0);
        }
        const double kd = (double)k;
        const v2d kv = splat(kd);
        v2d bad = zero;
        double bad8 = 0.0;
        for (int r = 0; r < 8; r++) {
            const v2d tlo = ld2(M + NZ * r) / kv, thi = ld2(M + NZ * r + 2) / kv;
            const double t8 = M[NZ * r + 8] / kd;
            const v2d elo = ld2(E + NZ * r) + tlo, ehi = ld2(E + NZ * r + 2) + thi;
            const double e8 = E[NZ * r + 8] + t8;
            st2(T + NZ * r, tlo);
            st2(T + NZ * r + 2, thi);
            T[NZ * r + 8] = t8;
            st2(E + NZ * r, elo);
            st2(E + NZ * r + 2, ehi);
            E[NZ * r + 8] = e8;
            bad += (tlo * zero + thi * zero) + (elo * zero + ehi * zero);
            bad8 += t8 * 0.0 + e8 * 0.0;
        }
        if (!(bad[0] == 0.0 && bad[1] == 0.0 && bad8 == 0.0)) return 0;
    }
    for (int i = 0; i < sq; i++) {
        product_rows(E, E, M, 1);
        for (int r = 4; r < NZ; r++) M[NZ * r + r] = 0.0 + E[NZ * r + r] * E[NZ * r + r];
        v2d bad = zero;
        double bad8 = 0.0;
        for (int r = 0; r < 8; r++) {
            const v2d lo = ld2(M + NZ * r), hi = ld2(M + NZ * r + 2);
            st2(E + NZ * r, lo);
            st2(E + NZ * r + 2, hi);
            E[NZ * r + 8] = M[NZ * r + 8];
            bad += lo * zero + hi * zero;
            bad8 += M[NZ * r + 8] * 0.0;
        }
        for (int r = 4; r < NZ; r++) {
            E[NZ * r + r] = M[NZ * r + r];
            bad8 += E[NZ * r + r] * 0.0;
        }
        if (!(bad[0] == 0.0 && bad[1] == 0.0 && bad8 == 0.0)) return 0;
    }
    return 1;
}

/* dst = expm(G t): scaling and squaring of a degree-18 Taylor polynomial (the result is also left in w->E);
   returns 1 where expm_structured made it (its structural zeros are exact zeros: matvec_exp), 0 for expm_dense */
static int expm_t(work *w, double t, double *dst) {
    double norm = 0.0;
    for (int r = 0; r < NZ; r++) {
        double acc = 0.0;
        for (int c = 0; c < NZ; c++) acc += fabs(w->G[NZ * r + c] * t);
        norm = ms_max(norm, acc);
    }
    int sq = 0;
    if (norm > 0.5) sq = (int)ceil(log2(norm / 0.5));
    double scale = t / pow(2.0, (double)sq);
    int pass = 0;
    for (; pass < 2; pass++) {
        for (int q = 0; q < NM; q++) {
            w->X[q] = w->G[q] * scale;
            w->E[q] = 0.0;
            w->T[q] = 0.0;
        }
        for (int r = 0; r < NZ; r++) {
            w->E[NZ * r + r] = 1.0;
            w->T[NZ * r + r] = 1.0;
        }
        if (pass == 1) {
            expm_dense(w, sq);
        } else if (expm_structured(w, sq)) {
            break;
        }
    }
    if (dst != w->E) {
        for (int q = 0; q < NM; q++) dst[q] = w->E[q];
    }
    return pass == 0;
}

/* y = a @ x, bit for bit matvec, for a an exponential of expm_structured (structured != 0): its entries outside
   rows 0-7 x columns {0-3, 8}, the diagonal and (8, 8) are exact zeros, whose products with a finite x[k] are +-0
   and leave every sum as it was (expm_structured's reasoning); an x with a non-finite entry takes matvec */
static void matvec_exp(const double *a, const double *x, double *y, int structured) {
    int finite = structured;
    for (int k = 0; k < NZ && finite; k++) finite = isfinite(x[k]) != 0;
    if (!finite) {
        matvec(a, x, y);
        return;
    }
    for (int r = 0; r < 8; r++) {
        const double *ar = a + NZ * r;
        double acc = 0.0;
        acc += ar[0] * x[0];
        acc += ar[1] * x[1];
        acc += ar[2] * x[2];
        acc += ar[3] * x[3];
        if (r >= 4) acc += ar[r] * x[r];
        acc += ar[8] * x[8];
        y[r] = acc;
    }
    y[8] = 0.0 + a[NZ * 8 + 8] * x[8];
}

static void generator(work *w, int ph, double Tm, double Tc, double Te, const ms_plant_params *p, double ww0) {
    const double J1 = p->J_1_kg_m2, Je = p->J_e_kg_m2, Jw = p->J_w_kg_m2;
    const double bm = p->b_m_Nms_rad, be = p->b_e_Nms_rad, i = p->gear_ratio, k = p->k_s_Nm_rad, d = p->d_s_Nms_rad;
    const double Lc = p->L0_wheel_Nm - p->k2_wheel_Nms2_rad2 * ww0 * fabs(ww0); /* linearised road load about ww0 */
    const double c = p->a1_Nms_rad + 2.0 * p->k2_wheel_Nms2_rad2 * fabs(ww0);
    double *G = w->G;
    for (int q = 0; q < NM; q++) G[q] = 0.0;
#define GG(r, q) G[NZ * (r) + (q)]
    if (ph == MS_LOCKED) {
        double Jt = J1 + Je;
        GG(0, 0) = -(bm + be) / Jt - d / (i * i * Jt);
        GG(0, 2) = -k / (i * Jt);
        GG(0, 3) = d / (i * Jt);
        GG(0, 8) = (Tm + Te) / Jt;
        for (int cc = 0; cc < NZ; cc++) GG(1, cc) = GG(0, cc);
    } else {
        GG(0, 0) = -bm / J1 - d / (i * i * J1);
        GG(0, 2) = -k / (i * J1);
        GG(0, 3) = d / (i * J1);
        GG(0, 8) = (Tm + Tc) / J1;
        GG(1, 1) = -be / Je;
        GG(1, 8) = (Te - Tc) / Je;
    }
    GG(2, 0) = 1.0 / i;
    GG(2, 3) = -1.0;
    GG(3, 0) = d / (i * Jw);
    GG(3, 2) = k / Jw;
    GG(3, 3) = -d / Jw - c / Jw;
    GG(3, 8) = -Lc / Jw;
    for (int q = 0; q < 4; q++) GG(4 + q, q) = 1.0;
#undef GG
}

/* clutch torque (motor side) the locked driveline needs: T_e - b_e w - J_e w', state z */
static double needed(const double *z, double Tm, double Te, const ms_plant_params *p) {
    const double J1 = p->J_1_kg_m2, Je = p->J_e_kg_m2;
    const double bm = p->b_m_Nms_rad, be = p->b_e_Nms_rad, i = p->gear_ratio, k = p->k_s_Nm_rad, d = p->d_s_Nms_rad;
    double wm = z[0];
    double Ts = k * z[2] + d * (wm / i - z[3]);
    double wdot = (Tm + Te - (bm + be) * wm - Ts / i) / (J1 + Je);
    return Te - be * wm - Je * wdot;
}

/* the vehicle's acceleration R w_w'(t) = R (G z(t))_3 at the accelerometer instants in the segment
   [t0, t0 + tau) (all remaining ones if last), z(t) = expm(G (t - t0)) z0 from the segment's start state */
static void emit_acc(work *w, ms_acc_grid *g, double t0, double tau, int last, const double *z0, double R) {
    double Ea[NM], zq[NZ], zn[NZ];
    int have = 0, sa = 0;
    while (g->q < g->n) {
        double tq = ms_acc_next_offset(g);
        if (!last && tq >= t0 + tau) break;
        if (!have) {
            double lag = ms_max(tq - t0, 0.0);
            if (lag > 0.0) {
                sa = expm_t(w, lag, Ea);
                matvec_exp(Ea, z0, zq, sa);
            } else {
                for (int r = 0; r < NZ; r++) zq[r] = z0[r]; /* expm(0) z0 = z0 */
            }
            if (g->q + 1 < g->n) sa = expm_t(w, g->dt, Ea); /* from one instant to the next, if another follows */
            have = 1;
        } else {
            matvec_exp(Ea, zq, zn, sa);
            for (int r = 0; r < NZ; r++) zq[r] = zn[r];
        }
        double acc = 0.0;
        for (int c = 0; c < NZ; c++) acc += w->G[NZ * 3 + c] * zq[c];
        g->buf[g->q] = R * acc;
        g->q += 1;
    }
}

void ms_compliant_step(const ms_plant_params *p, ms_plant_state *s, double T_m, double T_e, double T_c_cmd,
                       int eng_cmd, double T_m_lk, double T_c_lk, double T_e_lk, double h, int energies,
                       ms_plant_out *out, ms_acc_grid *g) {
    work wk;
    work *w = &wk;
    double z[NZ], zs[NZ], zn[NZ], zm[NZ], z1[NZ], zq[NZ];
    double cap_k = ms_min(fabs(T_c_cmd), p->cap_max_Nm);
    double cap_s = cap_k * p->mu_ratio;
    double Tm = T_m;
    double E_isg = 0.0;
    if (eng_cmd && s->engine_on == 0) {
        s->engine_on = 1;
        if (s->omega_e_rad_s < p->omega_idle_rad_s) {
            E_isg = 0.5 * p->J_e_kg_m2 * (p->omega_idle_rad_s * p->omega_idle_rad_s - s->omega_e_rad_s * s->omega_e_rad_s);
            s->omega_e_rad_s = p->omega_idle_rad_s;
        }
    }
    if (!eng_cmd) s->engine_on = 0;
    int eng_on = s->engine_on != 0;
    double Te = eng_on ? T_e : 0.0;
    for (int q = 0; q < NZ; q++) z[q] = 0.0;
    z[0] = s->omega_m_rad_s;
    z[1] = s->omega_e_rad_s;
    z[2] = s->twist_rad;
    z[3] = s->omega_wheel_rad_s;
    z[8] = 1.0;
    int ph = s->phase;
    int sd = s->slip_sign;
    if (cap_k == 0.0) {
        ph = MS_OPEN;
    } else if (ph == MS_OPEN) {
        double s0 = z[1] - z[0];
        if (s0 != 0.0) {
            ph = MS_SLIP;
            sd = s0 > 0.0 ? 1 : -1;
        } else {
            ph = MS_LOCKED;
        }
    }
    if (ph == MS_LOCKED) z[1] = z[0];
    double t_lock = NAN, t_break = NAN;
    double Wf = 0.0, IntTc = 0.0, IntTm = 0.0, IntTe = 0.0;
    double Em = 0.0, Ee = 0.0, Ev = 0.0, Er = 0.0, Es = 0.0;
    int armed = !isnan(T_c_lk);
    const int armed0 = armed;
    double t_done = 0.0, cap_int = 0.0;
    for (int seg = 0; seg < 12; seg++) {
        double rem = h - t_done;
        if (rem <= 1e-15 * h) break;
        double Tc = ph == MS_SLIP ? sd * cap_k : 0.0;
        generator(w, ph, Tm, Tc, Te, p, z[3]);
        double dt = rem / N_SUB;
        const int s_edt = expm_t(w, dt, w->EDT);
        for (int q = 0; q < NZ; q++) zs[q] = z[q];
        double t_ev = rem;
        int event = 0; /* 1: slip zero, 2: break-away */
        double tb = 0.0;
        for (int sub = 0; sub < N_SUB; sub++) {
            matvec_exp(w->EDT, zs, zn, s_edt);
            int hit = 0;
            if (ph == MS_SLIP) {
                double s1 = zn[1] - zn[0];
                hit = s1 == 0.0 || (s1 > 0.0) != (sd > 0);
            } else if (ph == MS_OPEN && armed && zs[1] != zs[0]) {
                /* open clutch with an armed lock-up: the synchronisation trigger fires */
                double s1 = zn[1] - zn[0];
                hit = s1 == 0.0 || (s1 > 0.0) != (zs[1] > zs[0]);
            } else if (ph == MS_LOCKED) {
                hit = fabs(needed(zn, Tm, Te, p)) > cap_s;
            }
            if (hit) {
                double a = 0.0, b = dt;
                for (int it = 0; it < 60; it++) {
                    double mid = 0.5 * (a + b);
                    int inside;
                    const int se = expm_t(w, mid, w->E);
                    matvec_exp(w->E, zs, zm, se);
                    if (ph == MS_SLIP) {
                        double sm = zm[1] - zm[0];
                        inside = sm != 0.0 && (sm > 0.0) == (sd > 0);
                    } else if (ph == MS_OPEN) {
                        double sm = zm[1] - zm[0];
                        inside = sm != 0.0 && (sm > 0.0) == (zs[1] > zs[0]);
                    } else {
                        inside = fabs(needed(zm, Tm, Te, p)) <= cap_s;
                    }
                    if (inside) {
                        a = mid;
                    } else {
                        b = mid;
                    }
                    if (b - a <= 1e-13 * h) break;
                }
                t_ev = tb + b;
                event = ph == MS_LOCKED ? 2 : 1;
                break;
            }
            for (int q = 0; q < NZ; q++) zs[q] = zn[q];
            tb += dt;
        }
        if (event) {
            const int se = expm_t(w, t_ev, w->E);
            matvec_exp(w->E, z, z1, se);
        } else {
            for (int q = 0; q < NZ; q++) z1[q] = zs[q];
        }
        emit_acc(w, g, t_done, t_ev, !event, z, p->wheel_radius_m);
        /* integrals over the segment */
        double dI0 = z1[4] - z[4], dI1 = z1[5] - z[5], dI2 = z1[6] - z[6], dI3 = z1[7] - z[7];
        IntTm += Tm * t_ev;
        IntTe += Te * t_ev;
        cap_int += cap_k * t_ev;
        Em += Tm * dI0;
        Ee += Te * dI1;
        if (ph == MS_SLIP) {
            Wf += cap_k * fabs(dI1 - dI0);
            IntTc += Tc * t_ev;
        } else if (ph == MS_LOCKED) {
            /* int T_n dt, T_n affine in the state */
            const double J1 = p->J_1_kg_m2, Je = p->J_e_kg_m2;
            const double bm = p->b_m_Nms_rad, be = p->b_e_Nms_rad, ii = p->gear_ratio, k = p->k_s_Nm_rad;
            const double d = p->d_s_Nms_rad;
            double Jt = J1 + Je;
            double cw = -be - Je * (-(bm + be) - d / (ii * ii)) / Jt;
            double cth = Je * k / (ii * Jt);
            double cww = -Je * d / (ii * Jt);
            double c0 = Te - Je * (Tm + Te) / Jt;
            IntTc += c0 * t_ev + cw * dI0 + cth * dI2 + cww * dI3;
        }
        if (energies) {
            for (int q = 0; q < 5; q++) {
                const int se = expm_t(w, MS_GL_X[q] * t_ev, w->E);
                matvec_exp(w->E, z, zq, se);
                double wt = MS_GL_W[q] * t_ev;
                Ev += wt * (p->b_m_Nms_rad * zq[0] * zq[0] + p->b_e_Nms_rad * zq[1] * zq[1]);
                double tw = zq[0] / p->gear_ratio - zq[3];
                Es += wt * p->d_s_Nms_rad * tw * tw;
                Er += wt * (p->L0_wheel_Nm + p->a1_Nms_rad * zq[3] + p->k2_wheel_Nms2_rad2 * zq[3] * fabs(zq[3])) * zq[3];
            }
        }
        for (int q = 0; q < NZ; q++) z[q] = z1[q];
        t_done += t_ev;
        if (event == 1) {
            double w_c = 0.5 * (z[0] + z[1]);
            z[0] = w_c;
            z[1] = w_c;
            if (armed) {
                ms_armed_commands(p, T_m_lk, T_c_lk, T_e_lk, eng_on, &Tm, &Te, &cap_k, &cap_s);
                armed = 0;
            }
            double Tn = needed(z, Tm, Te, p);
            ms_after_synchronisation(Tn, cap_s, cap_k, &ph, &sd, &t_lock, t_done);
        } else if (event == 2) {
            double Tn = needed(z, Tm, Te, p);
            ph = MS_SLIP;
            sd = Tn > 0.0 ? 1 : -1;
            t_break = t_done;
        }
    }
    int budget = 0;
    if (h - t_done > 1e-9 * h) {
        /* event budget exhausted: the run is reported as stopped by it, never a truncated sample */
        z[0] = NAN;
        z[1] = NAN;
        budget = 1;
    }
    s->omega_m_rad_s = z[0];
    s->omega_e_rad_s = ph != MS_LOCKED ? z[1] : z[0];
    s->twist_rad = z[2];
    s->omega_wheel_rad_s = z[3];
    s->phase = ph;
    s->slip_sign = sd;
    ms_write_outputs(out, h, IntTm, IntTe, IntTc, Wf, t_lock, t_break, Em, Ee, Ev, Er, E_isg, budget, cap_int);
    out->armed_taken = armed0 && !armed;
    out->E_shaft_J = Es;
}
