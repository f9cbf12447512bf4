/*
 * base.c - status strings, error details, the allocation and error choke
 * points.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdarg.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_errno.h>
#include <pthread.h>

#include "fes_internal.h"

const char *fes_strerror(int status)
{
    switch (status) {
    case FES_OK: return "success";
    case FES_CONTINUE: return "iteration not finished";
    case FES_MAXITER: return "iteration budget spent";
    case FES_EINVAL: return "invalid argument";
    case FES_ENOMEM: return "out of memory";
    case FES_EIO: return "input/output error";
    case FES_EPARSE: return "malformed input";
    case FES_EBADFUNC: return "a callback failed";
    case FES_ESTEP: return "integration step failed";
    case FES_ERANGE: return "value out of range";
    case FES_ESTATE: return "operation not allowed in this state";
    case FES_ECANCELED: return "canceled by the caller";
    default: return "unknown status";
    }
}

void fes_error_clear(fes_error *err)
{
    if (!err)
        return;
    err->code = FES_OK;
    err->line = 0;
    err->source[0] = '\0';
    err->msg[0] = '\0';
    err->source_len = 0;
}

/* Messages quote the user's text (a SPEC segment, a CSV column name, a
 * JSON key), which may hold control bytes; a newline or an escape sequence
 * would break the one-line message the CLI prints. They are written as
 * \n, \r, \t or \xHH (as the CLI shows its own quotes), cut to fit dst.
 * UTF-8 passes. */
static void escape_into(char *dst, size_t n, const char *src)
{
    size_t k = 0;
    for (const unsigned char *p = (const unsigned char *)src; *p; p++) {
        char esc[5];
        const char *put = esc;
        size_t len = 1;
        if (*p == '\n')
            put = "\\n", len = 2;
        else if (*p == '\r')
            put = "\\r", len = 2;
        else if (*p == '\t')
            put = "\\t", len = 2;
        else if (*p < 0x20 || *p == 0x7f) {
            snprintf(esc, sizeof esc, "\\x%02x", *p);
            len = 4;
        } else
            esc[0] = (char)*p;
        if (k + len >= n)
            break;
        memcpy(dst + k, put, len);
        k += len;
    }
    dst[k] = '\0';
}

int fes_error_set(fes_error *err, int code, const char *source, size_t line,
                  const char *fmt, ...)
{
    if (err) {
        char raw[sizeof err->msg];
        err->code = code;
        if (source) {
            char src[sizeof err->source];
            size_t len = strlen(source);
            snprintf(src, sizeof src, "%s", source); /* source may be err->source */
            err->source_len = len;
            escape_into(err->source, sizeof err->source, src);
            err->line = line;
        } else if (line) {
            err->line = line;
        }
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(raw, sizeof raw, fmt, ap);
        va_end(ap);
        escape_into(err->msg, sizeof err->msg, raw);
    }
    return code;
}

char *fes_error_format(const fes_error *err, char *buf, size_t n)
{
    if (!buf || n == 0)
        return buf;
    buf[0] = '\0';
    if (!err)
        return buf;
    const char *msg = err->msg[0] ? err->msg : fes_strerror(err->code);
    if (err->source[0] && err->line)
        snprintf(buf, n, "%s:%zu: %s", err->source, err->line, msg);
    else if (err->source[0])
        snprintf(buf, n, "%s: %s", err->source, msg);
    else
        snprintf(buf, n, "%s", msg);
    return buf;
}

/* ---- allocation choke point ---- */

/* Atomic because PSO may evaluate a swarm on several OpenMP threads. */
static atomic_size_t alloc_calls;
static atomic_size_t alloc_live;
static atomic_size_t fail_at;
static atomic_size_t failures;

static int should_fail(void)
{
    size_t k = atomic_load(&fail_at);
    while (k != 0) {
        if (atomic_compare_exchange_weak(&fail_at, &k, k - 1)) {
            if (k != 1)
                return 0;
            failures++;
            return 1;
        }
    }
    return 0;
}

void *fes_malloc(size_t n)
{
    if (should_fail())
        return NULL;
    void *p = malloc(n ? n : 1);
    if (p) {
        alloc_calls++;
        alloc_live++;
    }
    return p;
}

void *fes_calloc(size_t count, size_t size)
{
    if (should_fail())
        return NULL;
    void *p = calloc(count ? count : 1, size ? size : 1);
    if (p) {
        alloc_calls++;
        alloc_live++;
    }
    return p;
}

void *fes_realloc(void *p, size_t n)
{
    if (should_fail())
        return NULL;
    void *q = realloc(p, n ? n : 1);
    if (q) {
        alloc_calls++;
        if (!p)
            alloc_live++;
    }
    return q;
}

void *fes_realloc_array(void *p, size_t n, size_t sz)
{
    if (sz != 0 && n > SIZE_MAX / sz)
        return NULL;
    return fes_realloc(p, n * sz);
}

void fes_free(void *p)
{
    if (p) {
        alloc_live--;
        free(p);
    }
}

char *fes_strdup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = fes_malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

void fes_alloc_reset(void)
{
    atomic_store(&alloc_calls, 0);
    atomic_store(&fail_at, 0);
    atomic_store(&failures, 0);
}

size_t fes_alloc_count(void) { return atomic_load(&alloc_calls); }
size_t fes_alloc_live(void) { return atomic_load(&alloc_live); }
void fes_alloc_fail_at(size_t k) { atomic_store(&fail_at, k); }
size_t fes_alloc_failures(void) { return atomic_load(&failures); }

int fes_fail(int code, const char *file, int line)
{
    /* Deliberately does nothing: a breakpoint here catches every error at
     * its origin. The arguments keep the origin visible in a debugger. */
    (void)file;
    (void)line;
    return code;
}

/* Once per process: fits run on several threads at once (fes paper's
 * jobs, the Python module's threads), and two unsynchronised stores of the
 * same handler are still a data race. */
static void gsl_quiet_once(void) { gsl_set_error_handler_off(); }

void fes_gsl_quiet(void)
{
    static pthread_once_t once = PTHREAD_ONCE_INIT;
    pthread_once(&once, gsl_quiet_once);
}
