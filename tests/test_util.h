/*
 * test_util.h - helpers shared by the cmocka tests: relative/absolute float
 * assertions (cmocka 1.1.5's assert_float_equal casts to float), fixture
 * paths, scratch files.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_TEST_UTIL_H
#define FES_TEST_UTIL_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include <cmocka.h>

/* Fail unless |actual - expected| <= rtol * |expected| (or both are 0). */
#define fes_assert_rel(actual, expected, rtol) \
    fes_assert_rel_impl((actual), (expected), (rtol), #actual, __FILE__, __LINE__)
/* Fail unless |actual - expected| <= atol. */
#define fes_assert_abs(actual, expected, atol) \
    fes_assert_abs_impl((actual), (expected), (atol), #actual, __FILE__, __LINE__)

void fes_assert_rel_impl(double actual, double expected, double rtol, const char *expr,
                         const char *file, int line);
void fes_assert_abs_impl(double actual, double expected, double atol, const char *expr,
                         const char *file, int line);

/* Path of a file under tests/fixtures (static buffer, valid until next call). */
const char *fes_fixture(const char *name);

/* Write text to a fresh scratch file and return its path (static buffer
 * per call slot: up to 8 live paths). The files live in a per-process
 * directory removed at exit. */
const char *fes_scratch_file(const char *name, const char *text);

/* Scale factor for heavy tests: FES_TEST_SCALE in the environment (default
 * 1.0; sanitizer and valgrind passes set it lower). */
double fes_test_scale(void);

/* ---- fault injection (tests/test_faults*.c) ---- */

/*
 * A case: `setup` builds what the call needs (not under injection),
 * `call` is the entry point (under injection; returns a status, FES_ENOMEM
 * for a NULL allocator result), `teardown` frees what setup and call made.
 */
typedef struct fes_fault_case {
    const char *name;
    void (*setup)(void *ctx);
    int (*call)(void *ctx);
    void (*teardown)(void *ctx);
} fes_fault_case;

/* A setup or teardown with nothing to do. */
void fes_fault_nothing(void *ctx);

/* Run c with its k-th allocation failing, for k = 1, 2, ... until the call
 * makes no k-th allocation; require FES_ENOMEM, every block given back and
 * a clean run at the end. Returns the number of failures injected. */
size_t fes_inject(const fes_fault_case *c, void *ctx);

/* Under injection, an error struct must carry FES_ENOMEM too: fails the
 * test otherwise; returns rc. */
struct fes_error;
int fes_nomem(int rc, const struct fes_error *err);

/* Write text to a scratch file (outside any injection); the path stays
 * valid for the whole test (fes_scratch_file reuses its 8 buffers). */
const char *fes_scratch_keep(const char *name, const char *text);

/* The most threads a test may ask of OpenMP: 1 in a build without OpenMP
 * or where the environment allows no team (the valgrind pass sets
 * OMP_NUM_THREADS=1). */
int fes_test_threads(void);

/* Skip the calling test, visibly (a line on stderr, cmocka's SKIPPED),
 * unless fes_test_threads() >= n: a test of thread independence that ran
 * on one thread would pass without testing anything. */
#define fes_skip_unless_threads(n)                                                       \
    do {                                                                                 \
        if (fes_test_threads() < (n)) {                                                  \
            fprintf(stderr, "%s: skipped: needs %d OpenMP threads, this build or "      \
                            "environment allows %d\n",                                  \
                    __func__, (n), fes_test_threads());                                  \
            skip();                                                                      \
        }                                                                                \
    } while (0)

#endif
