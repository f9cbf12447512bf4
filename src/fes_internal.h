/*
 * fes_internal.h - what the library's sources share but users do not see:
 * the one allocation choke point (so tests can count allocations and fail
 * the Nth) and the one error choke point (a place for a breakpoint).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_INTERNAL_H
#define FES_INTERNAL_H

#include <math.h>
#include <stddef.h>

#include "fes/base.h"

/* Every allocation of libfes goes through these. */
FES_API void *fes_malloc(size_t n);
FES_API void *fes_calloc(size_t count, size_t size);
FES_API void *fes_realloc(void *p, size_t n);
/* fes_realloc to N elements of SZ bytes: NULL (P untouched, still the
 * caller's) when N * SZ overflows size_t or memory runs out. */
FES_API void *fes_realloc_array(void *p, size_t n, size_t sz);
FES_API void fes_free(void *p);
FES_API char *fes_strdup(const char *s);

/*
 * Test hooks (not for applications). fes_alloc_count() is the number of
 * successful fes_malloc/calloc/realloc calls since the last reset;
 * fes_alloc_fail_at(k) makes the k-th call from now on fail (k = 0 turns
 * failure injection off); fes_alloc_failures() is the number of calls made
 * to fail since the last reset (so a test knows its k-th call was reached
 * even when the caller survived it). Not thread-safe: tests call them from
 * one thread.
 */
FES_API void fes_alloc_reset(void);
FES_API size_t fes_alloc_count(void);
FES_API size_t fes_alloc_live(void);
FES_API void fes_alloc_fail_at(size_t k);
FES_API size_t fes_alloc_failures(void);

/* The one place every library error passes through. Returns code. */
FES_API int fes_fail(int code, const char *file, int line);
#define FES_FAIL(code) fes_fail((code), __FILE__, __LINE__)

/* The caller's cancel flag c (NULL for none) is set. */
static inline int fes_canceled(const fes_cancel *c)
{
    return c && atomic_load_explicit(c, memory_order_relaxed) != 0;
}

/* NAN and INFINITY are floats; these avoid -Wdouble-promotion noise. */
#define FES_NAN ((double)NAN)
#define FES_INF ((double)INFINITY)

struct fes_params;
struct fes_train;
/* fes_sim_eval without the check of the sample times (the caller has
 * checked them once: identification evaluates the same times thousands of
 * times). */
FES_API int fes_sim_eval_sorted(const struct fes_params *p, const struct fes_train *tr,
                                double dt_max_ms, const double *t_ms, size_t n, double *force_n,
                                double *cn, fes_error *err);

/* Turn off GSL's aborting error handler, once per process (pthread_once:
 * any thread may call it, at the same time as others). */
FES_API void fes_gsl_quiet(void);

#endif /* FES_INTERNAL_H */
