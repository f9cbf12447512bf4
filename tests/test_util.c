/*
 * test_util.c - see test_util.h.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"

#include "fes/base.h"
#include "fes_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifdef _OPENMP
#include <omp.h>
#endif

void fes_assert_rel_impl(double actual, double expected, double rtol, const char *expr,
                         const char *file, int line)
{
    double diff = fabs(actual - expected);
    if (!(diff <= rtol * fabs(expected)) && !(actual == expected)) {
        fail_msg("%s:%d: %s = %.17g, expected %.17g (rel err %.3g > %.3g)", file, line, expr,
                 actual, expected, expected != 0 ? diff / fabs(expected) : diff, rtol);
    }
}

void fes_assert_abs_impl(double actual, double expected, double atol, const char *expr,
                         const char *file, int line)
{
    double diff = fabs(actual - expected);
    if (!(diff <= atol)) {
        fail_msg("%s:%d: %s = %.17g, expected %.17g (abs err %.3g > %.3g)", file, line, expr,
                 actual, expected, diff, atol);
    }
}

const char *fes_fixture(const char *name)
{
    static char buf[4096];
    snprintf(buf, sizeof buf, "%s/%s", FES_FIXTURES, name);
    return buf;
}

static char scratch_dir[256];

static void remove_scratch(void)
{
    if (scratch_dir[0]) {
        char cmd[512];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", scratch_dir);
        if (system(cmd) != 0) {
            /* nothing more to do at exit */
        }
    }
}

const char *fes_scratch_file(const char *name, const char *text)
{
    static char bufs[8][4096];
    static int slot;
    if (!scratch_dir[0]) {
        const char *tmp = getenv("TMPDIR");
        snprintf(scratch_dir, sizeof scratch_dir, "%s/fes-test-XXXXXX", tmp ? tmp : "/tmp");
        if (!mkdtemp(scratch_dir)) {
            fail_msg("mkdtemp failed");
        }
        atexit(remove_scratch);
    }
    char *buf = bufs[slot];
    slot = (slot + 1) % 8;
    snprintf(buf, 4096, "%s/%s", scratch_dir, name);
    if (text) {
        FILE *f = fopen(buf, "wb");
        if (!f)
            fail_msg("cannot write %s", buf);
        fputs(text, f);
        fclose(f);
    }
    return buf;
}

double fes_test_scale(void)
{
    const char *s = getenv("FES_TEST_SCALE");
    double v = s ? atof(s) : 1.0;
    return v > 0 ? v : 1.0;
}

int fes_test_threads(void)
{
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
}

/* ---- fault injection ---- */

void fes_fault_nothing(void *ctx) { (void)ctx; }

size_t fes_inject(const fes_fault_case *c, void *ctx)
{
    size_t k;
    for (k = 1; k < 100000; k++) {
        size_t live0 = fes_alloc_live();
        c->setup(ctx);
        fes_alloc_reset();
        fes_alloc_fail_at(k);
        int rc = c->call(ctx);
        size_t failed = fes_alloc_failures();
        fes_alloc_fail_at(0);
        if (failed == 0) {
            /* the k-th allocation was never made: the call ran to the end */
            if (rc < 0)
                fail_msg("%s: failed with %d (%s) without an injected failure", c->name, rc,
                         fes_strerror(rc));
            c->teardown(ctx);
            assert_int_equal(fes_alloc_live(), live0);
            break;
        }
        if (rc != FES_ENOMEM)
            fail_msg("%s: allocation %zu failed, the call returned %d (%s), not FES_ENOMEM",
                     c->name, k, rc, fes_strerror(rc));
        c->teardown(ctx);
        if (fes_alloc_live() != live0)
            fail_msg("%s: allocation %zu failed: %zu blocks left, %zu before", c->name, k,
                     fes_alloc_live(), live0);
    }
    print_message("fault: %-34s %3zu allocations failed in turn\n", c->name, k - 1);
    assert_true(k > 1); /* every case allocates */
    return k - 1;
}

int fes_nomem(int rc, const fes_error *err)
{
    if (rc == FES_ENOMEM && err->code != FES_ENOMEM)
        fail_msg("status FES_ENOMEM but err->code %d ('%s')", err->code, err->msg);
    return rc;
}

const char *fes_scratch_keep(const char *name, const char *text)
{
    static char paths[32][4096];
    static size_t used;
    assert_true(used < 32);
    snprintf(paths[used], sizeof paths[used], "%s", fes_scratch_file(name, text));
    return paths[used++];
}
