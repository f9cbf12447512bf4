/*
 * fuzz_ref.c - libFuzzer target for the reference (REF) grammar,
 * fes_ref_parse, and for reference files, fes_ref_read.
 *
 * The input is the REF text (a NUL byte ends it, as on a command line); a
 * `file:` REF goes to a loader that reads the path text as knots
 * `T@V;T@V;...` (strtod, so inf, nan and hex floats reach
 * fes_ref_add_knot's checks) or refuses it (`!`). The same bytes are also
 * served as a reference CSV file to fes_ref_read.
 *
 * Invariants: on success the reference is valid: knot times start at 0,
 * never decrease, no three share a time, values are finite and >= 0, the
 * end is the last knot's time and at most FES_TRAIN_MAX_MS, and
 * fes_ref_eval is finite and >= 0 at the knots, between them and beyond
 * the end; on failure the message is one printable line and the reference
 * is empty. Nothing leaks.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes_internal.h"
#include "fuzz.h"

static int load_knots(const char *path, fes_ref *dst, void *ctx, fes_error *err)
{
    (void)ctx;
    if (path[0] == '!')
        return fes_error_set(err, FES_FAIL(FES_EIO), path, 0, "cannot open: refused by the fuzz loader");
    for (const char *s = path; *s;) {
        const char *e = strchr(s, ';');
        if (!e)
            e = s + strlen(s);
        const char *at = memchr(s, '@', (size_t)(e - s));
        char *end;
        double t = strtod(s, &end), v;
        if (!at || end != at)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), path, 0, "bad knot");
        v = strtod(at + 1, &end);
        if (end != e)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), path, 0, "bad knot");
        int rc = fes_ref_add_knot(dst, t, v, err);
        if (rc < 0)
            return rc;
        s = *e ? e + 1 : e;
    }
    return FES_OK;
}

static void check_ref(const fes_ref *r)
{
    FUZZ_CHECK(r->n >= 1);
    FUZZ_CHECK(r->t_ms[0] == 0.0);
    for (size_t i = 0; i < r->n; i++) {
        FUZZ_CHECK(isfinite(r->t_ms[i]) && isfinite(r->v_n[i]) && r->v_n[i] >= 0);
        if (i > 0)
            FUZZ_CHECK(r->t_ms[i] >= r->t_ms[i - 1]);
        if (i > 1)
            FUZZ_CHECK(!(r->t_ms[i] == r->t_ms[i - 1] && r->t_ms[i - 1] == r->t_ms[i - 2]));
    }
    FUZZ_CHECK(r->end_ms == r->t_ms[r->n - 1] && r->end_ms <= FES_TRAIN_MAX_MS);
    for (size_t i = 0; i < r->n; i++) {
        double t = r->t_ms[i];
        double next = i + 1 < r->n ? r->t_ms[i + 1] : t + 1.0;
        double probes[3] = {t, 0.5 * (t + next), -1.0};
        for (int k = 0; k < 3; k++) {
            double v = fes_ref_eval(r, probes[k]);
            FUZZ_CHECK(isfinite(v) && v >= 0);
        }
    }
    FUZZ_CHECK(isfinite(fes_ref_eval(r, r->end_ms + 1e6)));
    double m = fes_ref_mean(r);
    FUZZ_CHECK(isfinite(m) && m >= 0);
}

int fes_fuzz_ref(const uint8_t *data, size_t size)
{
    size_t live = fes_alloc_live();
    char *text = fes_fuzz_cstring(data, size);
    fes_ref *r = fes_ref_alloc();
    FUZZ_CHECK(r != NULL);
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_ref_parse(r, text, load_knots, NULL, &err);
    if (rc < 0) {
        fes_fuzz_check_error(rc, &err);
        FUZZ_CHECK(r->n == 0);
    } else {
        check_ref(r);
    }
    fes_ref_free(r);
    FUZZ_CHECK(fes_alloc_live() == live);

    /* the same bytes as a reference file t_ms,ref_n */
    const char *path = fes_fuzz_memfile(data, size);
    r = fes_ref_alloc();
    FUZZ_CHECK(r != NULL);
    fes_error_clear(&err);
    rc = fes_ref_read(path, r, NULL, &err);
    if (rc < 0) {
        fes_fuzz_check_error(rc, &err);
    } else {
        check_ref(r);
    }
    fes_ref_free(r);
    FUZZ_CHECK(fes_alloc_live() == live);
    free(text);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_ref)
