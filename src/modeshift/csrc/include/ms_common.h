/* Helpers every concept's C shares (not part of the binding). */
#ifndef MS_COMMON_H
#define MS_COMMON_H

/* Python's min(a, b) and max(a, b), which the numbers were first computed with: the first argument unless the
   second compares below (above) it */
static inline double ms_min(double a, double b) { return (b < a) ? b : a; }
static inline double ms_max(double a, double b) { return (b > a) ? b : a; }

#endif
