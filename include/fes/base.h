/*
 * fes/base.h - status codes, error details and symbol visibility shared by
 * every fes module.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_BASE_H
#define FES_BASE_H

#include <stdatomic.h>
#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__) || defined(__clang__)
#define FES_API __attribute__((visibility("default")))
#define FES_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define FES_API
#define FES_PRINTF(fmt, args)
#endif

#define FES_VERSION "0.1.0"

/**
 * fes_status - result of every fes function that can fail.
 *
 * One test for failure: rc < 0. Positive values only say why an iteration
 * stopped (they are not errors).
 */
typedef enum fes_status {
    FES_OK = 0,        /* success; for iterators: converged or finished */
    FES_CONTINUE = 1,  /* iterator not finished: call again (not an error) */
    FES_MAXITER = 2,   /* iterator stopped on budget: result valid */
    FES_EINVAL = -1,   /* bad argument value (lb > ub, tau <= 0, ...) */
    FES_ENOMEM = -2,   /* an allocation failed */
    FES_EIO = -3,      /* read or write failed; errno is meaningful */
    FES_EPARSE = -4,   /* malformed input text (CSV, JSON, SPEC) */
    FES_EBADFUNC = -5, /* a callback failed or returned NaN/Inf */
    FES_ESTEP = -6,    /* integrator: step too small or too many steps */
    FES_ERANGE = -7,   /* a result overflowed or left its valid range */
    FES_ESTATE = -8,   /* called in the wrong state (e.g. after a fault) */
    FES_ECANCELED = -9 /* the caller's cancel flag was set (fes_cancel) */
} fes_status;

/**
 * fes_cancel - a flag the caller of a long call (fes_fit, fes_fit_cv,
 * fes_tune_run, fes_pso_run, fes_population_run) may set from another thread or a signal
 * handler to stop it: the call looks at it between PSO iterations, runs,
 * LM and Nelder-Mead iterations, and then returns FES_ECANCELED with
 * everything it allocated freed. Set with atomic_store; 0 = go on.
 */
typedef atomic_int fes_cancel;

/**
 * fes_strerror - a static description of a status code, never NULL.
 */
FES_API const char *fes_strerror(int status);

/**
 * fes_error - details of a failure for the user, filled by the library.
 *
 * The library never prints: when a function that takes an fes_error fails,
 * it writes a one-line message in git style (lowercase, no final period),
 * and where known the source (a file name, or a string such as "--train")
 * and a 1-based line number (0 when there is none). Fixed buffers, no
 * allocation. A NULL fes_error pointer is accepted everywhere: the details
 * are then dropped.
 */
typedef struct fes_error {
    int code;          /* the fes_status returned */
    size_t line;       /* 1-based line in `source`, 0 if not applicable */
    char source[256];  /* file name or option the message refers to: a
                          bounded copy, cut when longer (see source_len) */
    char msg[512];     /* what is wrong, naming the offending value */
    size_t source_len; /* the length [bytes] of the source as given: more
                          than strlen(source) when it was cut, so that a
                          front end prints the whole path it passed */
} fes_error;

/** fes_error_clear - reset an error struct to "no error". NULL-safe. */
FES_API void fes_error_clear(fes_error *err);

/**
 * fes_error_set - record a failure: code, source (may be NULL to keep the
 * current one), line (0 for none) and a printf-style message. Returns code,
 * so a caller can write `return fes_error_set(err, FES_EINVAL, ...)`.
 * NULL-safe on err.
 */
FES_API int fes_error_set(fes_error *err, int code, const char *source,
                          size_t line, const char *fmt, ...) FES_PRINTF(5, 6);

/**
 * fes_error_format - write "source:line: msg" (parts omitted when empty)
 * into buf of size n. Returns buf.
 */
FES_API char *fes_error_format(const fes_error *err, char *buf, size_t n);

/**
 * fes_parse_number - parse the whole field [s, e) as a finite decimal
 * number (digits, '.', exponent, sign; no spaces, hex, inf or nan): the
 * numbers of the SPEC and REF grammars, for callers that read the same
 * grammar. Returns 0 and sets *out, or -1. Does not allocate.
 */
FES_API int fes_parse_number(const char *s, const char *e, double *out);

#ifdef __cplusplus
}
#endif

#endif /* FES_BASE_H */
