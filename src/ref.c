/*
 * ref.c - reference force profiles (see fes/ref.h): the builders, the REF
 * grammar and the right-continuous evaluation.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/ref.h"
#include "fes/train.h"
#include "fes_internal.h"

/* ====================================================================== */
/* Reference profiles                                                     */
/* ====================================================================== */

fes_ref *fes_ref_alloc(void) { return fes_calloc(1, sizeof(fes_ref)); }

void fes_ref_free(fes_ref *ref)
{
    if (!ref)
        return;
    fes_free(ref->t_ms);
    fes_free(ref->v_n);
    fes_free(ref);
}

void fes_ref_clear(fes_ref *ref)
{
    ref->n = 0;
    ref->end_ms = 0.0;
}

static int ref_reserve(fes_ref *ref, size_t need)
{
    if (need <= ref->cap)
        return FES_OK;
    size_t cap = need < 16 ? 16 : 2 * need;
    /* Each array is stored as soon as it has grown: a failure of the second
     * leaves the first, larger one owned by ref (cap still names the
     * smaller size, which both hold). */
    double *t = fes_realloc_array(ref->t_ms, cap, sizeof *ref->t_ms);
    if (!t)
        return FES_FAIL(FES_ENOMEM);
    ref->t_ms = t;
    double *v = fes_realloc_array(ref->v_n, cap, sizeof *ref->v_n);
    if (!v)
        return FES_FAIL(FES_ENOMEM);
    ref->v_n = v;
    ref->cap = cap;
    return FES_OK;
}

/* Append a knot that is known to be valid. */
static int ref_push(fes_ref *ref, double t, double v, fes_error *err)
{
    if (ref_reserve(ref, ref->n + 1) < 0)
        return fes_error_set(err, FES_ENOMEM, NULL, 0, "out of memory");
    ref->t_ms[ref->n] = t;
    ref->v_n[ref->n] = v;
    ref->n++;
    ref->end_ms = t;
    return FES_OK;
}

static int check_force(double v_n, fes_error *err)
{
    if (!(isfinite(v_n) && v_n >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "reference %.9g N: must be finite and >= 0 (a muscle only pulls)",
                             v_n);
    return FES_OK;
}

int fes_ref_add_hold(fes_ref *ref, double v_n, double dur_ms, fes_error *err)
{
    int rc = check_force(v_n, err);
    if (rc < 0)
        return rc;
    if (!(isfinite(dur_ms) && dur_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "duration %.9g ms: must be finite and > 0", dur_ms);
    if (ref->end_ms + dur_ms > FES_TRAIN_MAX_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "reference would last %.9g ms: the limit is %.0f ms",
                             ref->end_ms + dur_ms, FES_TRAIN_MAX_MS);
    double t0 = ref->end_ms;
    /* A duration below the resolution of the time axis at t0 (18@1e-203
     * after 37 s) would put a third knot at t0, where two make a step. */
    if (!(t0 + dur_ms > t0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "duration %.9g ms: too short to follow %.9g ms", dur_ms, t0);
    if ((rc = ref_reserve(ref, ref->n + 2)) < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    /* The step knot at t0: the previous piece's last knot already sits there,
     * so the pair makes the right-continuous step. */
    ref_push(ref, t0, v_n, err);
    return ref_push(ref, t0 + dur_ms, v_n, err);
}

int fes_ref_add_knot(fes_ref *ref, double t_ms, double v_n, fes_error *err)
{
    int rc = check_force(v_n, err);
    if (rc < 0)
        return rc;
    if (!(isfinite(t_ms) && t_ms >= 0 && t_ms <= FES_TRAIN_MAX_MS))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "time %.9g ms: must be finite, >= 0 and <= %.0f", t_ms,
                             FES_TRAIN_MAX_MS);
    size_t n = ref->n;
    if (n > 0 && t_ms < ref->t_ms[n - 1])
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "time %.9g ms is before the previous one (%.9g ms): times must "
                             "not decrease",
                             t_ms, ref->t_ms[n - 1]);
    if (n > 1 && t_ms == ref->t_ms[n - 1] && t_ms == ref->t_ms[n - 2])
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "time %.9g ms appears three times: a step is two rows with the "
                             "same time",
                             t_ms);
    if (n == 0 && t_ms > 0 && (rc = ref_push(ref, 0.0, v_n, err)) < 0)
        return rc;
    return ref_push(ref, t_ms, v_n, err);
}

static int piece_error(fes_error *err, int code, size_t pos, const char *s, size_t len,
                       const char *why)
{
    return fes_error_set(err, FES_FAIL(code), NULL, 0, "reference piece %zu '%.*s': %s", pos,
                         (int)(len > 200 ? 200 : len), s, why);
}

static int parse_piece(fes_ref *ref, const char *s, size_t len, size_t pos, fes_error *err)
{
    if (len == 0)
        return piece_error(err, FES_EPARSE, pos, s, len, "empty piece");
    const char *at = memchr(s, '@', len);
    if (!at)
        return piece_error(err, FES_EPARSE, pos, s, len,
                           "expected V@D (V newtons for D ms) or file:PATH");
    double v, d;
    if (fes_parse_number(s, at, &v) < 0)
        return piece_error(err, FES_EPARSE, pos, s, len, "force is not a finite number (N)");
    if (fes_parse_number(at + 1, s + len, &d) < 0)
        return piece_error(err, FES_EPARSE, pos, s, len,
                           "duration is not a finite number (ms)");
    fes_error sub;
    fes_error_clear(&sub);
    int rc = fes_ref_add_hold(ref, v, d, &sub);
    if (rc < 0)
        return piece_error(err, rc, pos, s, len, sub.msg);
    return FES_OK;
}

static int parse_file(fes_ref *ref, const char *spec, fes_ref_loader_fn load, void *ctx,
                      fes_error *err)
{
    size_t len = strlen(spec);
    if (!load)
        return piece_error(err, FES_EINVAL, 1, spec, len, "file references are not allowed here");
    if (len == 5)
        return piece_error(err, FES_EPARSE, 1, spec, len, "empty path");
    int rc = load(spec + 5, ref, ctx, err);
    if (rc < 0)
        return rc;
    if (!(ref->n >= 2 && ref->end_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), spec + 5, 0,
                             "the reference must last more than 0 ms (a row after t = 0)");
    return FES_OK;
}

int fes_ref_parse(fes_ref *ref, const char *spec, fes_ref_loader_fn load, void *ctx,
                  fes_error *err)
{
    int rc;
    if (!spec || !*spec) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "empty reference");
    } else if (strncmp(spec, "file:", 5) == 0) {
        /* A path may contain commas, so a file REF is the whole text. */
        rc = ref->n > 0 ? piece_error(err, FES_EINVAL, 1, spec, strlen(spec),
                                      "a file reference must be the whole reference")
                        : parse_file(ref, spec, load, ctx, err);
    } else {
        const char *s = spec;
        size_t pos = 1;
        rc = FES_OK;
        for (;;) {
            const char *comma = strchr(s, ',');
            size_t len = comma ? (size_t)(comma - s) : strlen(s);
            if (len >= 5 && strncmp(s, "file:", 5) == 0) {
                rc = piece_error(err, FES_EINVAL, pos, s, len,
                                 "a file reference must be the whole reference");
                break;
            }
            if ((rc = parse_piece(ref, s, len, pos, err)) < 0 || !comma)
                break;
            s = comma + 1;
            pos++;
        }
    }
    if (rc < 0)
        fes_ref_clear(ref);
    return rc;
}

/* F_ref at t from the segment starting at knot i (the last knot at or
 * before t). A constant segment gives v_i exactly. */
static double ref_interp(const fes_ref *ref, size_t i, double t)
{
    if (i + 1 >= ref->n)
        return ref->v_n[ref->n - 1];
    double t0 = ref->t_ms[i], t1 = ref->t_ms[i + 1];
    double v0 = ref->v_n[i], v1 = ref->v_n[i + 1];
    if (v0 == v1)
        return v0;
    return v0 + (v1 - v0) * ((t - t0) / (t1 - t0));
}

double fes_ref_eval(const fes_ref *ref, double t_ms)
{
    if (ref->n == 0)
        return 0.0;
    if (!(t_ms >= ref->t_ms[0]))
        return ref->v_n[0];
    /* The largest i with t_i <= t: of two knots at a step, the later. */
    size_t lo = 0, hi = ref->n; /* t_lo <= t < t_hi (t_n = +inf) */
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (ref->t_ms[mid] <= t_ms)
            lo = mid;
        else
            hi = mid;
    }
    return ref_interp(ref, lo, t_ms);
}

double fes_ref_eval_at(const fes_ref *ref, size_t *cursor, double t_ms)
{
    if (ref->n == 0)
        return 0.0;
    if (!(t_ms >= ref->t_ms[0]))
        return ref->v_n[0];
    size_t i = *cursor < ref->n ? *cursor : 0;
    if (ref->t_ms[i] > t_ms)
        i = 0; /* time went back: start again */
    while (i + 1 < ref->n && ref->t_ms[i + 1] <= t_ms)
        i++;
    *cursor = i;
    return ref_interp(ref, i, t_ms);
}

double fes_ref_mean(const fes_ref *ref)
{
    if (ref->n < 2 || !(ref->end_ms > 0))
        return ref->n ? ref->v_n[0] : 0.0;
    double area = 0.0;
    for (size_t i = 0; i + 1 < ref->n; i++)
        area += 0.5 * (ref->v_n[i] + ref->v_n[i + 1]) * (ref->t_ms[i + 1] - ref->t_ms[i]);
    return area / ref->end_ms;
}
