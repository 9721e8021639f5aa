/* ms_cabin_log.h - a run's accelerometer samples kept for the cabin filter, which the closed loop then runs after the
 * run, two scenarios' filters side by side (cabin_log.c).  Not part of the binding. */
#ifndef MS_CABIN_LOG_H
#define MS_CABIN_LOG_H

#include <stdint.h>
#include "ms_metrics.h"

/* one sample as ms_metrics_cabin would have taken it right after ms_metrics_add: its instants ta + q dt, q < n (their
   inputs from off on), the window t0, t_end, and whether ms_metrics_add started a locked-stretch candidate at it */
typedef struct {
    double ta, dt, t0, t_end;
    int64_t off;
    int32_t n, reset;
} ms_cabin_sample;

typedef struct {
    ms_cabin_sample *smp;
    double *u;
    int64_t ns, nu, cap_s, cap_u;
    double pre0, tail0; /* the accumulator's cab_pre, cab_tail when the log started */
} ms_cabin_log;

/* the most a log keeps (about 8 MB of inputs, 12 MB of samples): a longer run's filter goes on sample by sample from
   there, as it does where the log cannot grow, so that a lane's memory stays bounded whatever the run's length */
#define MS_CABIN_LOG_MAX_VALUES ((int64_t)1 << 20)
#define MS_CABIN_LOG_MAX_SAMPLES ((int64_t)1 << 18)

/* an empty log of a run from the accumulator ms as it is now (before the run's first sample) */
void ms_cabin_log_start(ms_cabin_log *L, const ms_metrics_state *ms);
/* sample k, just added to ms (ms_metrics_add), with the plant's outputs out; 0 where the log could not grow or is
   full (MS_CABIN_LOG_MAX_*: the sample is not kept) */
int ms_cabin_log_add(ms_cabin_log *L, const ms_metrics_state *ms, int64_t k, const ms_plant_out *out);
/* the logged samples through the cabin filters of the accumulators they came from (ms_b and L_b may be NULL): each
   accumulator as ms_metrics_cabin after each of its samples would have left it */
void ms_cabin_log_run(ms_metrics_state *ms_a, const ms_cabin_log *L_a, ms_metrics_state *ms_b,
                      const ms_cabin_log *L_b, const double *filt);
void ms_cabin_log_free(ms_cabin_log *L);

#endif
