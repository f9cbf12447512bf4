/*
 * train.c - pulse trains and the SPEC grammar (fes/train.h; the user's
 * side in docs/fes.1, COMMON ARGUMENTS).
 *
 * CFT/VFT/DFT after Ding et al. 2000 (J Appl Physiol 88:917).
 *
 * SPDX-License-Identifier: MIT
 */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fes/train.h"
#include "fes_internal.h"

/* A pulse whose offset is within this relative distance of D counts as at
 * D, so it is not kept: k*N < D must not flip on the last bit of rounding. */
#define OFFSET_RTOL 1e-12

fes_train *fes_train_alloc(void)
{
    fes_train *tr = fes_calloc(1, sizeof *tr);
    return tr;
}

void fes_train_free(fes_train *tr)
{
    if (!tr)
        return;
    fes_free(tr->t_ms);
    fes_free(tr->alpha);
    fes_free(tr->current_ma);
    fes_free(tr->width_us);
    fes_free(tr);
}

void fes_train_clear(fes_train *tr)
{
    tr->n = 0;
    tr->end_ms = 0.0;
}

static int grow(fes_train *tr, size_t need)
{
    if (need <= tr->cap)
        return FES_OK;
    size_t cap = tr->cap ? tr->cap : 64;
    while (cap < need)
        cap *= 2;
    double *t = fes_realloc_array(tr->t_ms, cap, sizeof *t);
    if (!t)
        return FES_FAIL(FES_ENOMEM);
    tr->t_ms = t;
    double *a = fes_realloc_array(tr->alpha, cap, sizeof *a);
    if (!a)
        return FES_FAIL(FES_ENOMEM);
    tr->alpha = a;
    if (tr->current_ma) {
        double *c = fes_realloc_array(tr->current_ma, cap, sizeof *c);
        if (!c)
            return FES_FAIL(FES_ENOMEM);
        tr->current_ma = c;
    }
    if (tr->width_us) {
        double *w = fes_realloc_array(tr->width_us, cap, sizeof *w);
        if (!w)
            return FES_FAIL(FES_ENOMEM);
        tr->width_us = w;
    }
    tr->cap = cap;
    return FES_OK;
}

int fes_train_add_pulse(fes_train *tr, double t_ms, double alpha, double current_ma,
                        fes_error *err)
{
    return fes_train_add_pulse_w(tr, t_ms, alpha, current_ma, FES_NAN, err);
}

/* A per-pulse column that is NULL until some pulse gives a value: make it,
 * NaN for the pulses before. */
static int column_start(double **col, const fes_train *tr)
{
    if (*col)
        return FES_OK;
    *col = fes_malloc(tr->cap * sizeof **col);
    if (!*col)
        return FES_FAIL(FES_ENOMEM);
    for (size_t i = 0; i < tr->n; i++)
        (*col)[i] = FES_NAN;
    return FES_OK;
}

int fes_train_add_pulse_w(fes_train *tr, double t_ms, double alpha, double current_ma,
                          double width_us, fes_error *err)
{
    if (!isfinite(t_ms) || t_ms < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse time %.9g ms: must be finite and >= 0", t_ms);
    if (t_ms > FES_TRAIN_MAX_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse time %.9g ms: trains are limited to %.0f ms", t_ms,
                             FES_TRAIN_MAX_MS);
    if (tr->n > 0 && !(t_ms > tr->t_ms[tr->n - 1]))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse time %.9g ms: not after the previous pulse (%.9g ms)", t_ms,
                             tr->t_ms[tr->n - 1]);
    if (!isfinite(alpha) || alpha < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse amplitude scale %.9g at %.9g ms: must be finite and >= 0",
                             alpha, t_ms);
    if (!isnan(current_ma) && !(isfinite(current_ma) && current_ma >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse current %.9g mA at %.9g ms: must be finite and >= 0",
                             current_ma, t_ms);
    if (!isnan(width_us) && !(isfinite(width_us) && width_us >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse width %.9g us at %.9g ms: must be finite and >= 0",
                             width_us, t_ms);
    if (tr->n >= FES_TRAIN_MAX_PULSES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "train has more than %u pulses", FES_TRAIN_MAX_PULSES);
    int rc = grow(tr, tr->n + 1);
    if (rc < 0)
        return fes_error_set(err, rc, NULL, 0, "out of memory");
    if ((!isnan(current_ma) && column_start(&tr->current_ma, tr) < 0) ||
        (!isnan(width_us) && column_start(&tr->width_us, tr) < 0))
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    tr->t_ms[tr->n] = t_ms;
    tr->alpha[tr->n] = alpha;
    if (tr->current_ma)
        tr->current_ma[tr->n] = current_ma;
    if (tr->width_us)
        tr->width_us[tr->n] = width_us;
    tr->n++;
    if (tr->end_ms < t_ms)
        tr->end_ms = t_ms;
    return FES_OK;
}

static int check_nd(const char *what, double period_ms, double dur_ms, fes_error *err)
{
    if (!(isfinite(period_ms) && period_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s period %.9g ms: must be finite and > 0", what, period_ms);
    if (!(isfinite(dur_ms) && dur_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s duration %.9g ms: must be finite and > 0", what, dur_ms);
    return FES_OK;
}

static int check_end(const fes_train *tr, double dur_ms, fes_error *err)
{
    if (tr->end_ms + dur_ms > FES_TRAIN_MAX_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "train would last %.9g ms: the limit is %.0f ms",
                             tr->end_ms + dur_ms, FES_TRAIN_MAX_MS);
    return FES_OK;
}

/* Pulses of one periodic segment: offsets first + k*period (k = 0, 1, ...)
 * below dur; with doublet != 0, each also gets a partner `doublet` ms later
 * (if its offset is also below dur). `lead` adds a single pulse at offset 0
 * before the series (VFT's initial doublet partner). */
static int add_periodic(fes_train *tr, double first, double period_ms, double dur_ms,
                        double doublet, int lead, fes_error *err)
{
    double t0 = tr->end_ms;
    size_t n0 = tr->n;
    double lim = dur_ms * (1.0 - OFFSET_RTOL);
    double count = floor((dur_ms - first) / period_ms) + 2.0;
    if (count * (doublet > 0 ? 2.0 : 1.0) > (double)FES_TRAIN_MAX_PULSES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "segment would have more than %u pulses", FES_TRAIN_MAX_PULSES);
    int rc = FES_OK;
    if (lead && 0.0 < lim && (rc = fes_train_add_pulse(tr, t0, 1.0, FES_NAN, err)) < 0)
        goto undo;
    for (size_t k = 0;; k++) {
        double off = first + (double)k * period_ms;
        if (!(off < lim))
            break;
        if ((rc = fes_train_add_pulse(tr, t0 + off, 1.0, FES_NAN, err)) < 0)
            goto undo;
        if (doublet > 0 && off + doublet < lim &&
            (rc = fes_train_add_pulse(tr, t0 + off + doublet, 1.0, FES_NAN, err)) < 0)
            goto undo;
    }
    tr->end_ms = t0 + dur_ms;
    return FES_OK;
undo:
    /* A failed segment (out of memory, too many pulses in all) leaves the
     * train as it was, not with part of the segment and its end moved to
     * the last pulse added (the next segment would then start there). */
    tr->n = n0;
    tr->end_ms = t0;
    return rc;
}

/* The layout of a periodic segment of kind 'c', 'v' or 'd' (cft, vft,
 * dft) of period_ms for dur_ms from the end of tr, for add_periodic;
 * checks the values and the train's length. */
static int periodic_layout(const fes_train *tr, char kind, double period_ms, double dur_ms,
                           double *first, double *doublet, int *lead, fes_error *err)
{
    const char *what = kind == 'c' ? "cft" : kind == 'v' ? "vft" : "dft";
    int rc = check_nd(what, period_ms, dur_ms, err);
    if (rc < 0 || (rc = check_end(tr, dur_ms, err)) < 0)
        return rc;
    if (kind == 'd' && !(period_ms > FES_DOUBLET_MS))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "dft period %.9g ms: must exceed the doublet interval (5 ms)",
                             period_ms);
    *first = kind == 'v' ? FES_DOUBLET_MS : 0.0;
    *doublet = kind == 'd' ? FES_DOUBLET_MS : 0.0;
    *lead = kind == 'v';
    return FES_OK;
}

static int add_kind(fes_train *tr, char kind, double period_ms, double dur_ms, fes_error *err)
{
    double first, doublet;
    int lead;
    int rc = periodic_layout(tr, kind, period_ms, dur_ms, &first, &doublet, &lead, err);
    if (rc < 0)
        return rc;
    return add_periodic(tr, first, period_ms, dur_ms, doublet, lead, err);
}

int fes_train_add_cft(fes_train *tr, double period_ms, double dur_ms, fes_error *err)
{
    return add_kind(tr, 'c', period_ms, dur_ms, err);
}

int fes_train_add_vft(fes_train *tr, double period_ms, double dur_ms, fes_error *err)
{
    return add_kind(tr, 'v', period_ms, dur_ms, err);
}

int fes_train_add_dft(fes_train *tr, double period_ms, double dur_ms, fes_error *err)
{
    return add_kind(tr, 'd', period_ms, dur_ms, err);
}

int fes_train_add_rest(fes_train *tr, double dur_ms, fes_error *err)
{
    if (!(isfinite(dur_ms) && dur_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "rest duration %.9g ms: must be finite and > 0", dur_ms);
    int rc = check_end(tr, dur_ms, err);
    if (rc < 0)
        return rc;
    tr->end_ms += dur_ms;
    return FES_OK;
}

int fes_train_append(fes_train *tr, const fes_train *src, fes_error *err)
{
    if (src->n > 0 && src->t_ms[0] < tr->end_ms)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse at %.9g ms comes before the end of the previous "
                             "segment (%.9g ms); file pulse times are absolute",
                             src->t_ms[0], tr->end_ms);
    size_t n0 = tr->n;
    double end0 = tr->end_ms;
    for (size_t i = 0; i < src->n; i++) {
        double c = src->current_ma ? src->current_ma[i] : FES_NAN;
        double w = src->width_us ? src->width_us[i] : FES_NAN;
        int rc = fes_train_add_pulse_w(tr, src->t_ms[i], src->alpha[i], c, w, err);
        if (rc < 0) {
            tr->n = n0; /* all or nothing, as add_periodic */
            tr->end_ms = end0;
            return rc;
        }
    }
    if (src->end_ms > tr->end_ms)
        tr->end_ms = src->end_ms;
    return FES_OK;
}

int fes_train_set_width(fes_train *tr, size_t from, double width_us, fes_error *err)
{
    if (!(isfinite(width_us) && width_us >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse width %.9g us: must be finite and >= 0", width_us);
    if (from >= tr->n)
        return FES_OK;
    if (column_start(&tr->width_us, tr) < 0)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    for (size_t i = from; i < tr->n; i++)
        tr->width_us[i] = width_us;
    return FES_OK;
}

int fes_train_set_end(fes_train *tr, double end_ms, fes_error *err)
{
    if (!isfinite(end_ms) || end_ms < 0 || end_ms > FES_TRAIN_MAX_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "end %.9g ms: must be finite, >= 0 and <= %.0f", end_ms,
                             FES_TRAIN_MAX_MS);
    if (tr->n > 0 && end_ms < tr->t_ms[tr->n - 1])
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "end %.9g ms is before the last pulse (%.9g ms)", end_ms,
                             tr->t_ms[tr->n - 1]);
    tr->end_ms = end_ms;
    return FES_OK;
}

/* ---- Lazy trains ---- */

fes_train_lazy *fes_train_lazy_alloc(void)
{
    fes_train_lazy *lz = fes_calloc(1, sizeof *lz);
    if (!lz)
        return NULL;
    if (!(lz->pulses = fes_train_alloc())) {
        fes_free(lz);
        return NULL;
    }
    lz->last_ms = -FES_INF;
    return lz;
}

void fes_train_lazy_free(fes_train_lazy *lz)
{
    if (!lz)
        return;
    fes_train_free(lz->pulses);
    fes_free(lz->part);
    fes_free(lz);
}

static int lazy_add_part(fes_train_lazy *lz, const fes_train_part *pt, fes_error *err)
{
    if (lz->nparts == lz->cap) {
        size_t cap = lz->cap ? 2 * lz->cap : 8;
        fes_train_part *np = fes_realloc_array(lz->part, cap, sizeof *np);
        if (!np)
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        lz->part = np;
        lz->cap = cap;
    }
    lz->part[lz->nparts++] = *pt;
    lz->n += pt->n;
    lz->last_ms = pt->last_ms;
    return FES_OK;
}

/* The error fes_train_add_pulse_w gives for a pulse at t_ms not after the
 * last one. */
static int not_after(fes_error *err, double t_ms, double last_ms)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                         "pulse time %.9g ms: not after the previous pulse (%.9g ms)", t_ms,
                         last_ms);
}

static int too_many(fes_error *err)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "train has more than %u pulses",
                         FES_TRAIN_MAX_PULSES);
}

/* Offset k of a periodic part, as add_periodic computes it. */
static double part_off(const fes_train_part *pt, size_t k)
{
    return pt->first_ms + (double)k * pt->period_ms;
}

/* Record a periodic segment of lz as add_periodic would build it: the same
 * checks, the same count of pulses, the same times (the cursor computes
 * them with add_periodic's arithmetic). */
static int lazy_periodic(fes_train_lazy *lz, char kind, double period_ms, double dur_ms,
                         double width_us, fes_error *err)
{
    fes_train *tr = lz->pulses;
    fes_train_part pt = {.periodic = 1, .period_ms = period_ms, .width_us = width_us};
    int rc = periodic_layout(tr, kind, period_ms, dur_ms, &pt.first_ms, &pt.doublet_ms, &pt.lead,
                             err);
    if (rc < 0)
        return rc;
    pt.t0_ms = tr->end_ms;
    pt.lim_ms = dur_ms * (1.0 - OFFSET_RTOL);
    double count = floor((dur_ms - pt.first_ms) / period_ms) + 2.0;
    if (count * (pt.doublet_ms > 0 ? 2.0 : 1.0) > (double)FES_TRAIN_MAX_PULSES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "segment would have more than %u pulses", FES_TRAIN_MAX_PULSES);
    /* ks: the series' length, the first k whose offset is not below lim
     * (offsets grow with k, rounding included) */
    double est = ceil((pt.lim_ms - pt.first_ms) / period_ms);
    size_t ks = est > 0 ? (size_t)est : 0;
    while (ks > 0 && !(part_off(&pt, ks - 1) < pt.lim_ms))
        ks--;
    while (part_off(&pt, ks) < pt.lim_ms)
        ks++;
    /* kd: the series pulses that have a partner */
    size_t kd = 0;
    if (pt.doublet_ms > 0) {
        kd = ks;
        while (kd > 0 && !(part_off(&pt, kd - 1) + pt.doublet_ms < pt.lim_ms))
            kd--;
    }
    pt.n = (size_t)pt.lead + ks + kd;
    if (pt.n == 0) {
        tr->end_ms = pt.t0_ms + dur_ms;
        return FES_OK;
    }
    double t_first = pt.lead || ks == 0 ? pt.t0_ms : pt.t0_ms + part_off(&pt, 0);
    if (ks == 0)
        pt.last_ms = pt.t0_ms;
    else if (kd == ks)
        pt.last_ms = pt.t0_ms + part_off(&pt, ks - 1) + pt.doublet_ms;
    else
        pt.last_ms = pt.t0_ms + part_off(&pt, ks - 1);
    if (!(t_first > lz->last_ms))
        return not_after(err, t_first, lz->last_ms);
    if (lz->n + pt.n > FES_TRAIN_MAX_PULSES)
        return too_many(err);
    /* Rounding moves each time by at most 2 eps of the segment's end, so
     * pulses whose exact gap is 16 eps of it come out strictly increasing,
     * as fes_train_add_pulse requires. */
    double gap = period_ms;
    if (pt.lead && pt.first_ms < gap)
        gap = pt.first_ms;
    if (pt.doublet_ms > 0 && pt.doublet_ms < gap)
        gap = pt.doublet_ms;
    if (pt.doublet_ms > 0 && period_ms - pt.doublet_ms < gap)
        gap = period_ms - pt.doublet_ms;
    if (pt.n > 1 && !(gap > 16.0 * DBL_EPSILON * (pt.t0_ms + dur_ms) && gap > 1e-300))
        return fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0,
                             "pulses %.9g ms apart at %.9g ms: too close to generate lazily",
                             gap, pt.t0_ms);
    if ((rc = lazy_add_part(lz, &pt, err)) < 0)
        return rc;
    tr->end_ms = pt.t0_ms + dur_ms;
    return FES_OK;
}

/* Append the pulses of a file segment to lz, as fes_train_append would. */
static int lazy_append(fes_train_lazy *lz, const fes_train *src, fes_error *err)
{
    fes_train *tr = lz->pulses;
    if (src->n > 0 && src->t_ms[0] >= tr->end_ms) {
        /* fes_train_append's own check refuses the rest; these are the
         * periodic pulses it does not see */
        if (!(src->t_ms[0] > lz->last_ms))
            return not_after(err, src->t_ms[0], lz->last_ms);
        if (lz->n + src->n > FES_TRAIN_MAX_PULSES)
            return too_many(err);
    }
    fes_train_part pt = {.periodic = 0, .i0 = tr->n, .n = src->n, .width_us = FES_NAN};
    int rc = fes_train_append(tr, src, err);
    if (rc < 0 || src->n == 0)
        return rc;
    pt.last_ms = tr->t_ms[tr->n - 1];
    if ((rc = lazy_add_part(lz, &pt, err)) < 0) {
        tr->n = pt.i0;
        return rc;
    }
    return FES_OK;
}

/* ---- SPEC parser ---- */

/* Parse a whole field [s, e) as a finite double (see fes_internal.h). */
int fes_parse_number(const char *s, const char *e, double *out)
{
    char buf[64];
    size_t n = (size_t)(e - s);
    if (n == 0 || n >= sizeof buf)
        return -1;
    memcpy(buf, s, n);
    buf[n] = '\0';
    /* strtod accepts leading spaces, hex floats, "inf" and "nan": refuse the
     * forms a user would not mean. */
    for (size_t i = 0; i < n; i++) {
        char c = buf[i];
        if (!((c >= '0' && c <= '9') || c == '.' || c == 'e' || c == 'E' || c == '+' ||
              c == '-'))
            return -1;
    }
    errno = 0;
    char *end;
    double v = strtod(buf, &end);
    if (*end != '\0' || errno == ERANGE || !isfinite(v))
        return -1;
    *out = v;
    return 0;
}

static int spec_error(fes_error *err, int code, size_t pos, const char *seg, size_t seglen,
                      const char *why)
{
    return fes_error_set(err, FES_FAIL(code), NULL, 0, "train segment %zu '%.*s': %s", pos,
                         (int)(seglen > 200 ? 200 : seglen), seg, why);
}

/* Append one segment to tr, or, with lz, to the lazy train (tr is then
 * lz->pulses). */
static int parse_segment(fes_train *tr, fes_train_lazy *lz, const char *s, size_t len, size_t pos,
                         fes_train_loader_fn load, void *ctx, fes_error *err)
{
    const char *e = s + len;
    if (len == 0)
        return spec_error(err, FES_EPARSE, pos, s, len, "empty segment");
    if (len > 5 && strncmp(s, "file:", 5) == 0) {
        char path[4096];
        if (len - 5 >= sizeof path)
            return spec_error(err, FES_EPARSE, pos, s, len, "path too long");
        memcpy(path, s + 5, len - 5);
        path[len - 5] = '\0';
        if (!load)
            return spec_error(err, FES_EINVAL, pos, s, len, "file segments are not allowed here");
        fes_train *f = fes_train_alloc();
        if (!f)
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        int rc = load(path, f, ctx, err);
        if (rc >= 0) {
            fes_error sub;
            fes_error_clear(&sub);
            rc = lz ? lazy_append(lz, f, &sub) : fes_train_append(tr, f, &sub);
            if (rc < 0)
                fes_error_set(err, rc, path, 0, "%s", sub.msg);
        }
        fes_train_free(f);
        return rc;
    }
    const char *colon = memchr(s, ':', len);
    if (!colon)
        return spec_error(err, FES_EPARSE, pos, s, len,
                          "expected cftN:D, vftN:D, dftN:D, rest:D or file:PATH");
    /* an optional width suffix, cftN:D:wUS */
    double width = FES_NAN;
    const char *wcolon = memchr(colon + 1, ':', (size_t)(e - colon - 1));
    if (wcolon) {
        if (wcolon + 1 >= e || wcolon[1] != 'w' ||
            fes_parse_number(wcolon + 2, e, &width) < 0)
            return spec_error(err, FES_EPARSE, pos, s, len,
                              "expected a width suffix :wUS (a finite number of us)");
        if (!(width >= 0))
            return spec_error(err, FES_EINVAL, pos, s, len, "width must be >= 0 us");
        if (strncmp(s, "rest", 4) == 0)
            return spec_error(err, FES_EINVAL, pos, s, len, "a rest has no pulse to give a width");
        e = wcolon;
    }
    size_t n_before = tr->n;
    double d;
    if (fes_parse_number(colon + 1, e, &d) < 0)
        return spec_error(err, FES_EPARSE, pos, s, len,
                          "duration is not a finite number (ms)");
    if (!(d > 0))
        return spec_error(err, FES_EINVAL, pos, s, len, "duration must be > 0 ms");
    size_t kl = (size_t)(colon - s);
    fes_error sub;
    fes_error_clear(&sub);
    int rc;
    if (kl == 4 && strncmp(s, "rest", 4) == 0) {
        rc = fes_train_add_rest(tr, d, &sub);
    } else if (kl > 3 && (strncmp(s, "cft", 3) == 0 || strncmp(s, "vft", 3) == 0 ||
                          strncmp(s, "dft", 3) == 0)) {
        double n;
        if (fes_parse_number(s + 3, colon, &n) < 0)
            return spec_error(err, FES_EPARSE, pos, s, len,
                              "period is not a finite number (ms)");
        if (!(n > 0))
            return spec_error(err, FES_EINVAL, pos, s, len, "period must be > 0 ms");
        rc = lz ? lazy_periodic(lz, s[0], n, d, width, &sub) : add_kind(tr, s[0], n, d, &sub);
    } else {
        return spec_error(err, FES_EPARSE, pos, s, len,
                          "expected cftN:D, vftN:D, dftN:D, rest:D or file:PATH");
    }
    if (rc >= 0 && !isnan(width) && !lz)
        rc = fes_train_set_width(tr, n_before, width, &sub);
    if (rc < 0)
        return spec_error(err, rc, pos, s, len, sub.msg);
    return FES_OK;
}

static void lazy_clear(fes_train_lazy *lz)
{
    fes_train_clear(lz->pulses);
    lz->nparts = 0;
    lz->n = 0;
    lz->last_ms = -FES_INF;
}

/* The segments of spec into tr, or, with lz, into the lazy train. */
static int parse_spec(fes_train *tr, fes_train_lazy *lz, const char *spec,
                      fes_train_loader_fn load, void *ctx, fes_error *err)
{
    if (!spec || !*spec) {
        /* Like every other failure: the caller gets an empty train, not
         * the pulses of an earlier call. */
        fes_train_clear(tr);
        if (lz)
            lazy_clear(lz);
        fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "empty train spec");
        return FES_EPARSE;
    }
    const char *s = spec;
    size_t pos = 1;
    for (;;) {
        const char *comma = strchr(s, ',');
        size_t len = comma ? (size_t)(comma - s) : strlen(s);
        int rc = parse_segment(tr, lz, s, len, pos, load, ctx, err);
        if (rc < 0) {
            fes_train_clear(tr);
            if (lz)
                lazy_clear(lz);
            return rc;
        }
        if (!comma)
            break;
        s = comma + 1;
        pos++;
    }
    return FES_OK;
}

int fes_train_parse(fes_train *tr, const char *spec, fes_train_loader_fn load, void *ctx,
                    fes_error *err)
{
    return parse_spec(tr, NULL, spec, load, ctx, err);
}

int fes_train_lazy_parse(fes_train_lazy *lz, const char *spec, fes_train_loader_fn load,
                         void *ctx, fes_error *err)
{
    return parse_spec(lz->pulses, lz, spec, load, ctx, err);
}

/* ---- Cursor ---- */

/* Settle c on a pulse: the one its (part, k, phase) names if that exists,
 * else the first of the following parts. */
static void cursor_settle(fes_train_cursor *c)
{
    const fes_train_lazy *lz = c->lz;
    for (;;) {
        if (c->part >= lz->nparts) {
            c->t_ms = FES_INF;
            return;
        }
        const fes_train_part *pt = &lz->part[c->part];
        if (!pt->periodic) {
            if (c->k < pt->i0 + pt->n) {
                const fes_train *tr = lz->pulses;
                c->t_ms = tr->t_ms[c->k];
                c->alpha = tr->alpha[c->k];
                c->current_ma = tr->current_ma ? tr->current_ma[c->k] : FES_NAN;
                c->width_us = fes_train_pulse_width(tr, c->k);
                return;
            }
        } else {
            c->alpha = 1.0;
            c->current_ma = FES_NAN;
            c->width_us = pt->width_us;
            if (c->phase == 0) {
                c->t_ms = pt->t0_ms;
                return;
            }
            /* the arithmetic of add_periodic, so the times are the same bits */
            double off = pt->first_ms + (double)c->k * pt->period_ms;
            if (off < pt->lim_ms) {
                c->t_ms = c->phase == 1 ? pt->t0_ms + off : pt->t0_ms + off + pt->doublet_ms;
                return;
            }
        }
        c->part++;
        if (c->part < lz->nparts) {
            pt = &lz->part[c->part];
            c->k = pt->periodic ? 0 : pt->i0;
            c->phase = pt->periodic && pt->lead ? 0 : 1;
        }
    }
}

void fes_train_cursor_init(fes_train_cursor *c, const fes_train_lazy *lz)
{
    c->lz = lz;
    c->part = 0;
    c->k = 0;
    c->phase = 1;
    if (lz->nparts > 0) {
        const fes_train_part *pt = &lz->part[0];
        c->k = pt->periodic ? 0 : pt->i0;
        c->phase = pt->periodic && pt->lead ? 0 : 1;
    }
    cursor_settle(c);
}

void fes_train_cursor_next(fes_train_cursor *c)
{
    if (c->part >= c->lz->nparts)
        return;
    const fes_train_part *pt = &c->lz->part[c->part];
    if (!pt->periodic) {
        c->k++;
    } else if (c->phase == 0) {
        c->phase = 1;
        c->k = 0;
    } else if (c->phase == 1 && pt->doublet_ms > 0 &&
               pt->first_ms + (double)c->k * pt->period_ms + pt->doublet_ms < pt->lim_ms) {
        c->phase = 2;
    } else {
        c->phase = 1;
        c->k++;
    }
    cursor_settle(c);
}
