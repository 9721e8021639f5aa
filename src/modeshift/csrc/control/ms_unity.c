/* ms_unity.c - the whole controller as one translation unit: the controller's files and its law's (MS_LAW_SOURCE,
 * from ms_config.h), so that the compiler inlines across them (the law into the supervisor's sample).
 * Compile this file, or each of the files it includes, not both.  The package's own source, shipped unchanged. */
#define MS_UNITY 1  /* the shared functions internal: ms_internal.h */
#include "ms_controller.c"
#include "ms_supervisor.c"
#include "ms_limiter.c"
#include "ms_estimator.c"
#include MS_LAW_SOURCE
