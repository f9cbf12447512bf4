/*
 * fuzz_spec.c - libFuzzer target for the SPEC parser, fes_train_parse.
 *
 * The input is the SPEC text; a NUL byte ends it early, as it would on a
 * command line. `file:PATH` segments go to a loader that builds a small
 * train from the path text itself, so the parser's handling of files
 * (absolute times, refusals, errors raised inside the loader) is exercised
 * without touching the disk. PATH is a ';'-separated list of
 *   T[@ALPHA[@CURRENT]]  a pulse (read with strtod, so inf, nan and hex
 *                        floats reach fes_train_add_pulse's checks)
 *   ~END                 fes_train_set_end
 *   !...                 refuse, as a missing file would
 * e.g. `cft30:1000,file:1000;1020.5@0.5;1041@1@40;~1200,rest:100`.
 *
 * Invariants: on success the train is valid (fes_fuzz_check_train); on
 * failure the code is a parse/argument/loader error, the message is one
 * printable line (fes_fuzz_check_error) and the train is empty. Nothing
 * leaks. Parsing "A,B" in one call gives the same outcome and train as
 * parsing A and then B into the same train (segments only see the train's
 * state, not the text); without a loader, the outcome is the same except
 * that a file segment is refused with FES_EINVAL.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/train.h"
#include "fes_internal.h"
#include "fuzz.h"

/* [s, e) is one number for strtod. No copy is needed: strtod stops at the
 * token's end, since neither ';' nor '@' can be part of a number. */
static int loader_number(const char *s, const char *e, double *v)
{
    char *end;
    *v = strtod(s, &end);
    return e > s && end == e ? 0 : -1;
}

static int load_from_path(const char *path, fes_train *dst, void *ctx, fes_error *err)
{
    (void)ctx;
    int rc = FES_OK;
    for (const char *s = path; *s && rc >= 0;) {
        const char *e = strchr(s, ';');
        if (!e)
            e = s + strlen(s);
        if (*s == '!') {
            return fes_error_set(err, FES_FAIL(FES_EIO), path, 0,
                                 "cannot open: refused by the fuzz loader");
        } else if (*s == '~') {
            double end;
            rc = loader_number(s + 1, e, &end) == 0 ? fes_train_set_end(dst, end, err)
                                                     : FES_EPARSE;
        } else if (e > s) {
            double v[3] = {0, 1.0, FES_NAN};
            const char *p = s;
            for (int k = 0; k < 3 && p <= e && rc >= 0; k++) {
                const char *q = memchr(p, '@', (size_t)(e - p));
                if (!q || k == 2)
                    q = e;
                if (loader_number(p, q, &v[k]) < 0)
                    rc = FES_EPARSE;
                p = q + 1;
            }
            if (rc >= 0)
                rc = fes_train_add_pulse(dst, v[0], v[1], v[2], err);
        }
        if (rc == FES_EPARSE)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), path, 0, "bad pulse '%.*s'",
                                 (int)(e - s), s);
        s = *e ? e + 1 : e;
    }
    if (rc < 0 && err) {
        /* The train's message, naming the file, through fes_error_set as
         * io's loader does (a copy: the message is also an argument). */
        char msg[sizeof err->msg];
        snprintf(msg, sizeof msg, "%s", err->msg);
        fes_error_set(err, rc, path, 0, "%s", msg);
    }
    return rc;
}

/* FNV-1a over the train's observable state, so that two parses can be
 * compared without keeping both trains (each may hold 10^7 pulses). */
static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++)
        h = (h ^ b[i]) * 1099511628211u;
    return h;
}

static uint64_t train_digest(const fes_train *tr)
{
    uint64_t h = fnv(1469598103934665603u, &tr->n, sizeof tr->n);
    h = fnv(h, &tr->end_ms, sizeof tr->end_ms);
    for (size_t i = 0; i < tr->n; i++) {
        double v[3] = {tr->t_ms[i], tr->alpha[i], tr->current_ma ? tr->current_ma[i] : FES_NAN};
        h = fnv(h, v, sizeof v);
    }
    return h;
}

/* Parse spec into a fresh train (then `more`, if not NULL, into the same
 * train) with loader `load`; check the outcome; return the status and the
 * digest. */
static int parse_checked(const char *spec, const char *more, fes_train_loader_fn load,
                         uint64_t *digest)
{
    fes_train *tr = fes_train_alloc();
    FUZZ_CHECK(tr != NULL);
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_train_parse(tr, spec, load, NULL, &err);
    if (rc >= 0 && more) {
        fes_error_clear(&err);
        rc = fes_train_parse(tr, more, load, NULL, &err);
    }
    if (rc >= 0) {
        FUZZ_CHECK(rc == FES_OK);
        fes_fuzz_check_train(tr);
    } else {
        FUZZ_CHECK(rc == FES_EPARSE || rc == FES_EINVAL || rc == FES_EIO);
        fes_fuzz_check_error(rc, &err);
        FUZZ_CHECK(tr->n == 0 && tr->end_ms == 0);
    }
    *digest = rc >= 0 ? train_digest(tr) : 0;
    fes_train_free(tr);
    return rc;
}

int fes_fuzz_spec(const uint8_t *data, size_t size)
{
    size_t live = fes_alloc_live();
    char *spec = fes_fuzz_cstring(data, size);

    uint64_t whole, split, bare;
    int rc = parse_checked(spec, NULL, load_from_path, &whole);
    FUZZ_CHECK(fes_alloc_live() == live);

    /* Without a loader a file: segment is refused (FES_EINVAL) and nothing
     * else changes. Only worth a parse when one may be there. */
    if (strstr(spec, "file:")) {
        int rc3 = parse_checked(spec, NULL, NULL, &bare);
        FUZZ_CHECK(rc3 < 0 || (rc >= 0 && bare == whole));
        FUZZ_CHECK(rc < 0 || rc3 >= 0 || rc3 == FES_EINVAL);
        FUZZ_CHECK(fes_alloc_live() == live);
    }

    char *comma = strchr(spec, ',');
    if (comma) {
        *comma = '\0';
        int rc2 = parse_checked(spec, comma + 1, load_from_path, &split);
        FUZZ_CHECK((rc >= 0) == (rc2 >= 0));
        FUZZ_CHECK(rc < 0 || whole == split);
        FUZZ_CHECK(fes_alloc_live() == live);
    }
    free(spec);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_spec)
