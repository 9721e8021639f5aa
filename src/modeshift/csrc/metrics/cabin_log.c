/* cabin_log.c - a run's accelerometer samples kept and run through the cabin filter after the run (ms_cabin_log.h):
 * the same operations in the same order as ms_metrics_cabin after each sample, with the window each sample saw, and
 * ms_metrics_add's reset of the candidate's maxima (cab_pre = cab_all, cab_tail = -inf) at the samples that started
 * a locked-stretch candidate.  Two runs' filters are stepped side by side where their samples have as many instants
 * (with AVX: the same block of both in one register of four lanes), so that the processor waits on two recursions
 * at once instead of one. */
#include <stdlib.h>
#include <string.h>

#include "ms_cabin_inline.h"
#include "ms_cabin_log.h"

void ms_cabin_log_start(ms_cabin_log *L, const ms_metrics_state *ms) {
    L->ns = 0;
    L->nu = 0;
    L->pre0 = ms->cab_pre;
    L->tail0 = ms->cab_tail;
}

int ms_cabin_log_add(ms_cabin_log *L, const ms_metrics_state *ms, int64_t k, const ms_plant_out *out) {
    int32_t n = out->n_acc;
    if (L->ns >= MS_CABIN_LOG_MAX_SAMPLES || L->nu + n > MS_CABIN_LOG_MAX_VALUES) return 0;
    if (L->ns == L->cap_s) {
        int64_t cap = L->cap_s ? 2 * L->cap_s : 256;
        ms_cabin_sample *p = realloc(L->smp, (size_t)cap * sizeof(*p));
        if (!p) return 0;
        L->smp = p;
        L->cap_s = cap;
    }
    if (L->nu + n > L->cap_u) {
        int64_t cap = L->cap_u ? 2 * L->cap_u : 4096;
        while (cap < L->nu + n) cap *= 2;
        double *p = realloc(L->u, (size_t)cap * sizeof(*p));
        if (!p) return 0;
        L->u = p;
        L->cap_u = cap;
    }
    ms_cabin_sample *s = &L->smp[L->ns++];
    s->ta = out->acc_t0_s;
    s->dt = out->acc_dt_s;
    s->t0 = ms->t0_s;
    s->t_end = ms->cand_end_comfort_s;
    s->off = L->nu;
    s->n = n;
    s->reset = ms->cand == k; /* ms_metrics_add sets cand to the sample that starts a candidate */
    if (n > 0) memcpy(L->u + L->nu, out->acc_m_s2, (size_t)n * sizeof(double));
    L->nu += n;
    return 1;
}

void ms_cabin_log_free(ms_cabin_log *L) {
    free(L->smp);
    free(L->u);
    memset(L, 0, sizeof(*L));
}

/* the filter as the log started: the accumulator's (the run's ms_metrics_add calls do not change it), with the
   candidate's maxima of that moment */
static void state_at_start(ms_cab_state *c, const ms_metrics_state *ms, const ms_cabin_log *L) {
    ms_cab_load(c, ms);
    c->pre = L->pre0;
    c->tail = L->tail0;
}

/* ms_metrics_add's reset of the candidate's maxima, at a sample that started a candidate */
static inline void candidate(ms_cab_state *c, const ms_cabin_sample *s) {
    if (s->reset) {
        c->pre = c->all;
        c->tail = -INFINITY;
    }
}

static inline void one(ms_cab_state *c, const ms_cabin_log *L, const ms_cabin_sample *s, const double *filt) {
    candidate(c, s);
    ms_cab_sample(c, filt, L->u + s->off, s->n, s->ta, s->dt, s->t0, s->t_end);
}

/* a jerk j at the instant t into the maxima (ms_cab_jerk with j computed) */
static inline void cab_max(double t, double t0, double t_end, double j, double *all, double *tail) {
    if (t >= t0) {
        double jabs = fabs(j);
        if (jabs < INFINITY) {
            *all = ms_max(*all, jabs);
            if (t <= t_end) *tail = ms_max(*tail, jabs);
        }
    }
}

#if defined(__GNUC__) && defined(__x86_64__)
#define MS_CABIN_AVX 1
#include <immintrin.h>

static int have_avx = -1; /* the processor has AVX (found at the first run; every thread finds the same) */

/* two started filters over their samples i0 <= i < i1 (as many instants in each sample of both): block k of both in
   one register, [ya_2k, ya_2k+1, yb_2k, yb_2k+1] times [a, a, a, a] plus its pairwise swap times [b, -b, b, -b], plus
   [G_2k, G_2k+1, G_2k, G_2k+1] times [ua, ua, ub, ub] (the previous inputs); the jerk of both from
   ((y_0 + y_2) + y_4) + d u, lane 0 and lane 2: ms_cab_sample's operations, lane by lane */
__attribute__((target("avx"))) static void pair_avx(ms_cab_state *a, const ms_cabin_log *La, ms_cab_state *b,
                                                    const ms_cabin_log *Lb, int64_t i0, int64_t i1,
                                                    const double *filt) {
    const double *R = filt, *G = filt + MS_CAB_N;
    const double d = filt[3 * MS_CAB_N];
    const __m256d A0 = _mm256_set1_pd(R[0]), B0 = _mm256_set_pd(-R[1], R[1], -R[1], R[1]);
    const __m256d A1 = _mm256_set1_pd(R[2]), B1 = _mm256_set_pd(-R[3], R[3], -R[3], R[3]);
    const __m256d A2 = _mm256_set1_pd(R[4]), B2 = _mm256_set_pd(-R[5], R[5], -R[5], R[5]);
    const __m256d G0 = _mm256_set_pd(G[1], G[0], G[1], G[0]), G1 = _mm256_set_pd(G[3], G[2], G[3], G[2]);
    const __m256d G2 = _mm256_set_pd(G[5], G[4], G[5], G[4]);
    const __m256d D = _mm256_set1_pd(d);
    __m256d V0 = _mm256_set_pd(b->y[1], b->y[0], a->y[1], a->y[0]);
    __m256d V1 = _mm256_set_pd(b->y[3], b->y[2], a->y[3], a->y[2]);
    __m256d V2 = _mm256_set_pd(b->y[5], b->y[4], a->y[5], a->y[4]);
    __m256d U = _mm256_set_pd(b->u_prev, b->u_prev, a->u_prev, a->u_prev);
    double all_a = a->all, tail_a = a->tail, all_b = b->all, tail_b = b->tail;
    for (int64_t i = i0; i < i1; i++) {
        const ms_cabin_sample *sa = &La->smp[i], *sb = &Lb->smp[i];
        if (sa->reset) {
            a->pre = all_a;
            tail_a = -INFINITY;
        }
        if (sb->reset) {
            b->pre = all_b;
            tail_b = -INFINITY;
        }
        const double *ua = La->u + sa->off, *ub = Lb->u + sb->off;
        const double ta = sa->ta, dta = sa->dt, t0a = sa->t0, tea = sa->t_end;
        const double tb = sb->ta, dtb = sb->dt, t0b = sb->t0, teb = sb->t_end;
        for (int32_t q = 0; q < sa->n; q++) {
            const __m256d Uq = _mm256_set_pd(ub[q], ub[q], ua[q], ua[q]);
            V0 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(A0, V0), _mm256_mul_pd(B0, _mm256_permute_pd(V0, 0x5))),
                               _mm256_mul_pd(G0, U));
            V1 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(A1, V1), _mm256_mul_pd(B1, _mm256_permute_pd(V1, 0x5))),
                               _mm256_mul_pd(G1, U));
            V2 = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(A2, V2), _mm256_mul_pd(B2, _mm256_permute_pd(V2, 0x5))),
                               _mm256_mul_pd(G2, U));
            U = Uq;
            const __m256d J = _mm256_add_pd(_mm256_add_pd(_mm256_add_pd(V0, V1), V2), _mm256_mul_pd(D, Uq));
            cab_max(ta + q * dta, t0a, tea, _mm256_cvtsd_f64(J), &all_a, &tail_a);
            cab_max(tb + q * dtb, t0b, teb, _mm_cvtsd_f64(_mm256_extractf128_pd(J, 1)), &all_b, &tail_b);
        }
    }
    double v[4];
    _mm256_storeu_pd(v, V0);
    a->y[0] = v[0], a->y[1] = v[1], b->y[0] = v[2], b->y[1] = v[3];
    _mm256_storeu_pd(v, V1);
    a->y[2] = v[0], a->y[3] = v[1], b->y[2] = v[2], b->y[3] = v[3];
    _mm256_storeu_pd(v, V2);
    a->y[4] = v[0], a->y[5] = v[1], b->y[4] = v[2], b->y[5] = v[3];
    _mm256_storeu_pd(v, U);
    a->u_prev = v[0];
    b->u_prev = v[2];
    a->all = all_a;
    a->tail = tail_a;
    b->all = all_b;
    b->tail = tail_b;
}
#endif

void ms_cabin_log_run(ms_metrics_state *ms_a, const ms_cabin_log *L_a, ms_metrics_state *ms_b,
                      const ms_cabin_log *L_b, const double *filt) {
    ms_cab_state a, b;
    state_at_start(&a, ms_a, L_a);
    int64_t i = 0;
    if (ms_b) {
        state_at_start(&b, ms_b, L_b);
        const int64_t n = L_a->ns < L_b->ns ? L_a->ns : L_b->ns;
#ifdef MS_CABIN_AVX
        if (have_avx < 0) have_avx = __builtin_cpu_supports("avx") ? 1 : 0;
#endif
        while (i < n) {
#ifdef MS_CABIN_AVX
            /* a stretch of samples of as many instants in both, both filters started */
            int64_t i1 = i;
            if (have_avx && a.started && b.started)
                while (i1 < n && L_a->smp[i1].n == L_b->smp[i1].n) i1++;
            if (i1 > i) {
                pair_avx(&a, L_a, &b, L_b, i, i1, filt);
                i = i1;
                continue;
            }
#endif
            one(&a, L_a, &L_a->smp[i], filt);
            one(&b, L_b, &L_b->smp[i], filt);
            i++;
        }
        for (int64_t m = i; m < L_b->ns; m++) one(&b, L_b, &L_b->smp[m], filt);
        ms_cab_store(&b, ms_b);
    }
    for (; i < L_a->ns; i++) one(&a, L_a, &L_a->smp[i], filt);
    ms_cab_store(&a, ms_a);
}
