/* ms_cabin_inline.h - the cabin accelerometer's filter over one sample's instants (ms_metrics_cabin) on a state of
 * its own, for stream.c and for the closed loop's run of a logged run's samples (cabin_log.c).  Not part of the
 * binding.
 *
 * The filter, exact for an input linear between its samples, in the modal form of
 * modeshift.metrics.cabin.cabin_filter_modal: y_{q+1} = Phi y_q + G u_q with Phi three blocks [[a, b], [-b, a]], the
 * jerk of the filtered acceleration j_q = y_q[0] + y_q[2] + y_q[4] + d u_q; its largest magnitude from t_0 and up to
 * the comfort window's end; the filter starts at rest for its first sample (y_ss u).  filt: [a, b] x 3, G, y_ss, d
 * (MS_CAB_LEN doubles). */
#ifndef MS_CABIN_INLINE_H
#define MS_CABIN_INLINE_H

#include <math.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include "ms_common.h"
#include "ms_metrics.h"

/* the filter's state and the maxima (the cab_* fields of ms_metrics_state) */
typedef struct {
    double y[MS_CAB_N];
    double u_prev;
    double all, pre, tail;
    int32_t started;
} ms_cab_state;

static inline void ms_cab_load(ms_cab_state *c, const ms_metrics_state *ms) {
    for (int i = 0; i < MS_CAB_N; i++) c->y[i] = ms->cab_x[i];
    c->u_prev = ms->cab_u_prev;
    c->all = ms->cab_all;
    c->pre = ms->cab_pre;
    c->tail = ms->cab_tail;
    c->started = ms->cab_started;
}

static inline void ms_cab_store(const ms_cab_state *c, ms_metrics_state *ms) {
    for (int i = 0; i < MS_CAB_N; i++) ms->cab_x[i] = c->y[i];
    ms->cab_u_prev = c->u_prev;
    ms->cab_all = c->all;
    ms->cab_pre = c->pre;
    ms->cab_tail = c->tail;
    ms->cab_started = c->started;
}

/* the cabin jerk of one accelerometer instant t with the filter's state y0, y2, y4 and input u: its largest magnitude
   from t_0 and up to the comfort window's end */
static inline void ms_cab_jerk(double t, double t0, double t_end, double y0, double y2, double y4, double d, double u,
                               double *cab_all, double *cab_tail) {
    if (t >= t0) { /* the jerk is needed only from the transition start on */
        double j = ((y0 + y2) + y4) + d * u;
        double jabs = fabs(j);
        /* a jerk that is not finite counts as -inf, which leaves both maxima as they are */
        if (jabs < INFINITY) {
            *cab_all = ms_max(*cab_all, jabs);
            if (t <= t_end) *cab_tail = ms_max(*cab_tail, jabs);
        }
    }
}

/* the filter's first instant ever: at rest (y_ss u) */
static inline void ms_cab_first(ms_cab_state *c, const double *filt, double u, double t, double t0, double t_end) {
    const double *ys = filt + 2 * MS_CAB_N;
    for (int i = 0; i < MS_CAB_N; i++) c->y[i] = ys[i] * u;
    c->u_prev = u;
    c->started = 1;
    ms_cab_jerk(t, t0, t_end, c->y[0], c->y[2], c->y[4], ys[MS_CAB_N], u, &c->all, &c->tail);
}

#if defined(__SSE2__)
/* one instant of one block two lanes at a time: the block's state [y_2i, y_2i+1] times [a, a] plus its swap
   [y_2i+1, y_2i] times [b, -b] (x + (-b) y is x - b y exactly), plus [G_2i, G_2i+1] u_prev */
static inline __m128d ms_cab_block(__m128d Y, __m128d A, __m128d B, __m128d G, __m128d U) {
    return _mm_add_pd(_mm_add_pd(_mm_mul_pd(A, Y), _mm_mul_pd(B, _mm_shuffle_pd(Y, Y, 1))), _mm_mul_pd(G, U));
}
#endif

/* the instants 0 <= q < n of a sample (acc[q] at ta + q dt) with the window t0, t_end */
static inline void ms_cab_sample(ms_cab_state *c, const double *filt, const double *acc, int32_t n, double ta,
                                 double dt, double t0, double t_end) {
    const double *R = filt, *G = filt + MS_CAB_N;
    const double d = filt[3 * MS_CAB_N];
    int32_t q = 0;
    if (!c->started && n > 0) {
        ms_cab_first(c, filt, acc[0], ta + 0 * dt, t0, t_end);
        q = 1;
    }
    double up = c->u_prev, all = c->all, tail = c->tail;
#if defined(__SSE2__)
    const __m128d A0 = _mm_set1_pd(R[0]), B0 = _mm_set_pd(-R[1], R[1]);
    const __m128d A1 = _mm_set1_pd(R[2]), B1 = _mm_set_pd(-R[3], R[3]);
    const __m128d A2 = _mm_set1_pd(R[4]), B2 = _mm_set_pd(-R[5], R[5]);
    const __m128d G0 = _mm_loadu_pd(G), G1 = _mm_loadu_pd(G + 2), G2 = _mm_loadu_pd(G + 4);
    __m128d Y0 = _mm_loadu_pd(c->y), Y1 = _mm_loadu_pd(c->y + 2), Y2 = _mm_loadu_pd(c->y + 4);
    for (; q < n; q++) {
        double u = acc[q];
        double t = ta + q * dt;
        const __m128d U = _mm_set1_pd(up);
        Y0 = ms_cab_block(Y0, A0, B0, G0, U);
        Y1 = ms_cab_block(Y1, A1, B1, G1, U);
        Y2 = ms_cab_block(Y2, A2, B2, G2, U);
        up = u;
        ms_cab_jerk(t, t0, t_end, _mm_cvtsd_f64(Y0), _mm_cvtsd_f64(Y1), _mm_cvtsd_f64(Y2), d, u, &all, &tail);
    }
    _mm_storeu_pd(c->y, Y0);
    _mm_storeu_pd(c->y + 2, Y1);
    _mm_storeu_pd(c->y + 4, Y2);
#else
    double y0 = c->y[0], y1 = c->y[1], y2 = c->y[2], y3 = c->y[3], y4 = c->y[4], y5 = c->y[5];
    for (; q < n; q++) {
        double u = acc[q];
        double t = ta + q * dt;
        double n0 = (R[0] * y0 + R[1] * y1) + G[0] * up;
        double n1 = (R[0] * y1 - R[1] * y0) + G[1] * up;
        double n2 = (R[2] * y2 + R[3] * y3) + G[2] * up;
        double n3 = (R[2] * y3 - R[3] * y2) + G[3] * up;
        double n4 = (R[4] * y4 + R[5] * y5) + G[4] * up;
        double n5 = (R[4] * y5 - R[5] * y4) + G[5] * up;
        y0 = n0;
        y1 = n1;
        y2 = n2;
        y3 = n3;
        y4 = n4;
        y5 = n5;
        up = u;
        ms_cab_jerk(t, t0, t_end, y0, y2, y4, d, u, &all, &tail);
    }
    c->y[0] = y0;
    c->y[1] = y1;
    c->y[2] = y2;
    c->y[3] = y3;
    c->y[4] = y4;
    c->y[5] = y5;
#endif
    c->u_prev = up;
    c->all = all;
    c->tail = tail;
}

#endif
