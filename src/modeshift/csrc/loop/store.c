/* store.c - how a large batch keeps its trajectories (modeshift.simulate.store): the samples where a chunk's
 * recorded rows depart, bit for bit, from their predictions, with their values (ms_loop.h). */
#include <stdint.h>
#include <string.h>

#include "ms_loop.h"

static inline uint64_t bits_of(const double *x)
{
    uint64_t u;
    memcpy(&u, x, sizeof u); /* the value's bits: NaN payloads and -0.0 compared as they are */
    return u;
}

int64_t ms_store_departures(int64_t b, int32_t n_tab, int64_t n, const double *tab, int32_t n_code,
                            const int32_t *row, const int32_t *how, const double *ext, int32_t n_ext, int32_t k_size,
                            void *k, int32_t val32, void *val, int64_t *counts)
{
    int64_t m = 0;
    for (int64_t j = 0; j < b; j++) {
        for (int32_t i = 0; i < n_code; i++) {
            const double *x = tab + (j * n_tab + row[i]) * n;
            const double *p = NULL; /* the prediction, NULL: the sample before */
            if (how[i] >= 0)
                p = tab + (j * n_tab + how[i]) * n;
            else if (how[i] <= -2)
                p = ext + (j * n_ext + (-2 - how[i])) * n;
            const int64_t m0 = m;
            for (int64_t t = 0; t < n; t++) {
                const uint64_t u = bits_of(x + t);
                const int miss = p ? u != bits_of(p + t) : (t == 0 || u != bits_of(x + t - 1));
                if (!miss) continue;
                if (k_size == 1)
                    ((uint8_t *)k)[m] = (uint8_t)t;
                else if (k_size == 2)
                    ((uint16_t *)k)[m] = (uint16_t)t;
                else
                    ((int64_t *)k)[m] = t;
                if (val32)
                    ((float *)val)[m] = (float)x[t]; /* a value already rounded to float32 by the caller */
                else
                    ((double *)val)[m] = x[t];
                m++;
            }
            counts[j * n_code + i] = m - m0;
        }
    }
    return m;
}
