/*
 * population.c - virtual subjects and the scenarios run on them
 * (fes/population.h): the log-normal draw of each subject from its own
 * seeded stream, the closed loops, the distribution of the metrics.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_errno.h>
#include <gsl/gsl_linalg.h>

#ifdef FES_HAVE_OPENMP
#include <omp.h>
#endif

#include "fes/control.h"
#include "fes/noise.h"
#include "fes/population.h"
#include "fes/study_protocol.h"
#include "fes/subject.h"
#include "fes/tune.h"
#include "fes_internal.h"

struct fes_population {
    int ready;
    fes_params model;
    fes_ref *ref;
    fes_pop_options o;
    double log_sd[FES_IP_COUNT]; /* sqrt(ln(1 + CV^2)) of each spread quantity */
    size_t n_drawn;              /* the quantities a subject's x holds: */
    int drawn[FES_IP_COUNT];     /* the pool's, then the spread's not in the pool */
    double *pool;                /* the pool's copy (n_pool x pool_cols), or NULL */
    int correlated;              /* chol holds the factor (else the deviates are independent) */
    double chol[FES_IP_COUNT * FES_IP_COUNT]; /* lower Cholesky factor of the deviates'
                                                 correlations, row-major, n_spread wide */
};

static const char *const scen_names[FES_POP_NSCEN] = {"pid", "pid_tuned", "nmpc"};
static const char *const metric_names[FES_POP_NMETRIC] = {"mse", "rmse", "iae"};
static const char *const status_names[] = {"ok", "fault", "error", "nonfinite"};

const char *fes_pop_scenario_name(int s)
{
    return s >= 0 && s < FES_POP_NSCEN ? scen_names[s] : NULL;
}

const char *fes_pop_metric_name(int m)
{
    return m >= 0 && m < FES_POP_NMETRIC ? metric_names[m] : NULL;
}

const char *fes_population_metric_name(const fes_population *pop, int m)
{
    static const char *const deg[FES_POP_NMETRIC] = {"mse_deg2", "rmse_deg", "iae_deg_ms"};
    if (m < 0 || m >= FES_POP_NMETRIC)
        return NULL;
    return pop && pop->ready && pop->o.angle ? deg[m] : metric_names[m];
}

const char *fes_pop_status_name(int st)
{
    return st >= 0 && st <= FES_POP_NONFINITE ? status_names[st] : NULL;
}

void fes_pop_options_init(fes_pop_options *o)
{
    memset(o, 0, sizeof *o);
    o->seed = 1;
    fes_pid_gains_table1(&o->gains);
    o->fatigue = 1;
    o->period_ms = FES_POP_PERIOD_MS_DEFAULT;
    o->pulse_width_us = 500.0;
}

/* ---- the quantities that can be spread ---- */

/* Quantity i (FES_IP_*, not the offset) of p. */
static double iparam_get(const fes_params *p, int i)
{
    switch (i) {
    case FES_IP_AR: return p->recruitment.ar;
    case FES_IP_BS: return p->recruitment.bs_per_ma;
    case FES_IP_IS: return p->recruitment.Is_ma;
    case FES_IP_CR: return p->recruitment.cr;
    case FES_IP_PD0: return p->width.pd0_us;
    case FES_IP_PDT: return p->width.pdt_us;
    default: return fes_subject_value(p, i);
    }
}

/* The block quantity i needs in p: NULL if p has it, else its name. */
static const char *missing_block(const fes_params *p, int i)
{
    if (i >= FES_IP_ALPHA_A && i <= FES_IP_TAU_FAT)
        return p->has_fatigue ? NULL : "fatigue";
    if (i >= FES_IP_AR && i <= FES_IP_CR)
        return p->has_recruitment ? NULL : "recruitment";
    if (i == FES_IP_PD0 || i == FES_IP_PDT)
        return p->has_width ? NULL : "width";
    return NULL;
}

int fes_pop_options_spread(fes_pop_options *o, const fes_params *model, const char *name,
                           double cv, fes_error *err)
{
    int i = fes_iparam_index(name);
    if (i < 0 || i == FES_IP_OFFSET || fes_iparam_in_joint_block(i))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "'%s' is not a parameter a subject can differ in", name);
    for (size_t k = 0; k < o->n_spread; k++)
        if (o->spread_which[k] == i)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "'%s' is given twice",
                                 name);
    if (!(cv > 0 && cv <= FES_POP_CV_MAX))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s: the coefficient of variation %.9g must be in (0, %g]", name,
                             cv, FES_POP_CV_MAX);
    const char *block = missing_block(model, i);
    if (block)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s: the model has no %s block", name, block);
    double v = iparam_get(model, i);
    if (!(v > 0 && isfinite(v)))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s = %.9g in the model: only positive parameters can be spread",
                             name, v);
    if (o->n_spread >= FES_IP_COUNT)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "too many parameters");
    o->spread_which[o->n_spread] = i;
    o->spread_cv[o->n_spread] = cv;
    o->n_spread++;
    return FES_OK;
}

int fes_pop_spread_parse(fes_pop_options *o, const fes_params *model, const char *text,
                         fes_error *err)
{
    const char *s = text;
    if (!*s)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "the spread is empty");
    for (;;) {
        const char *comma = strchr(s, ',');
        size_t len = comma ? (size_t)(comma - s) : strlen(s);
        const char *eq = memchr(s, '=', len);
        char name[64];
        if (!eq || eq == s || (size_t)(eq - s) >= sizeof name)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "'%.*s' is not NAME=CV", (int)(len > 80 ? 80 : len), s);
        memcpy(name, s, (size_t)(eq - s));
        name[eq - s] = '\0';
        const char *end = s + len;
        double cv;
        if (fes_parse_number(eq + 1, end, &cv) < 0)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "%s: the CV '%.*s' is not a number", name,
                                 (int)(end - eq - 1 > 80 ? 80 : end - eq - 1), eq + 1);
        int rc = fes_pop_options_spread(o, model, name, cv, err);
        if (rc < 0)
            return rc;
        if (!comma)
            return FES_OK;
        s = comma + 1;
    }
}

/* The position of quantity `name` in o's spread, or -1. */
static int spread_pos(const fes_pop_options *o, const char *name)
{
    int i = fes_iparam_index(name);
    for (size_t k = 0; i >= 0 && k < o->n_spread; k++)
        if (o->spread_which[k] == i)
            return (int)k;
    return -1;
}

int fes_pop_options_correlate(fes_pop_options *o, const char *a, const char *b, double r,
                              fes_error *err)
{
    int ka = spread_pos(o, a), kb = spread_pos(o, b);
    if (ka < 0 || kb < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s:%s: '%s' is not a spread parameter", a, b, ka < 0 ? a : b);
    int ia = o->spread_which[ka], ib = o->spread_which[kb];
    if (ia == ib)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s:%s: a parameter with itself", a, b);
    if (!(r > -1 && r < 1))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s:%s: the correlation %.9g must be in (-1, 1)", a, b, r);
    for (size_t k = 0; k < o->n_corr; k++)
        if ((o->corr_a[k] == ia && o->corr_b[k] == ib) ||
            (o->corr_a[k] == ib && o->corr_b[k] == ia))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "%s:%s: the pair is given twice", a, b);
    if (o->n_corr >= FES_POP_MAX_CORR)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "too many correlations");
    o->corr_a[o->n_corr] = ia;
    o->corr_b[o->n_corr] = ib;
    o->corr_r[o->n_corr] = r;
    o->n_corr++;
    return FES_OK;
}

int fes_pop_corr_parse(fes_pop_options *o, const char *text, fes_error *err)
{
    const char *s = text;
    if (!*s)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "the correlations are empty");
    for (;;) {
        const char *comma = strchr(s, ',');
        size_t len = comma ? (size_t)(comma - s) : strlen(s);
        const char *colon = memchr(s, ':', len), *eq = memchr(s, '=', len);
        char a[64], b[64];
        double r;
        if (!colon || !eq || colon > eq || colon == s || eq == colon + 1 ||
            (size_t)(colon - s) >= sizeof a || (size_t)(eq - colon - 1) >= sizeof b)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'%.*s' is not A:B=R",
                                 (int)(len > 80 ? 80 : len), s);
        memcpy(a, s, (size_t)(colon - s));
        a[colon - s] = '\0';
        memcpy(b, colon + 1, (size_t)(eq - colon - 1));
        b[eq - colon - 1] = '\0';
        if (fes_parse_number(eq + 1, s + len, &r) < 0)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "%s:%s: the correlation '%.*s' is not a number", a, b,
                                 (int)(s + len - eq - 1 > 80 ? 80 : s + len - eq - 1), eq + 1);
        int rc = fes_pop_options_correlate(o, a, b, r, err);
        if (rc < 0)
            return rc;
        if (!comma)
            return FES_OK;
        s = comma + 1;
    }
}

/* The Cholesky factor of o's correlations into pop->chol; FES_OK, or
 * FES_EINVAL when the matrix is not positive definite. */
static int factor(fes_population *pop, const fes_pop_options *o, fes_error *err)
{
    size_t n = o->n_spread;
    pop->correlated = o->n_corr > 0;
    if (!pop->correlated)
        return FES_OK;
    for (size_t r = 0; r < n; r++)
        for (size_t c = 0; c < n; c++)
            pop->chol[r * n + c] = r == c ? 1.0 : 0.0;
    for (size_t k = 0; k < o->n_corr; k++) {
        size_t a = (size_t)spread_pos(o, fes_iparam_names[o->corr_a[k]]);
        size_t b = (size_t)spread_pos(o, fes_iparam_names[o->corr_b[k]]);
        pop->chol[a * n + b] = pop->chol[b * n + a] = o->corr_r[k];
    }
    fes_gsl_quiet();
    gsl_matrix_view m = gsl_matrix_view_array(pop->chol, n, n);
    if (gsl_linalg_cholesky_decomp1(&m.matrix) != GSL_SUCCESS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), "correlation", 0,
                             "the correlations do not make a positive definite matrix");
    for (size_t r = 0; r < n; r++) /* the upper triangle holds L^T: clear it */
        for (size_t c = r + 1; c < n; c++)
            pop->chol[r * n + c] = 0.0;
    return FES_OK;
}

int fes_pop_options_pool(fes_pop_options *o, const fes_params *model,
                         const char *const *names, size_t ncols, const double *values,
                         size_t n, fes_error *err)
{
    if (n == 0 || ncols == 0 || ncols > FES_IP_COUNT)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu fitted subjects of %zu quantities: want at least one of "
                             "1 to %d", n, ncols, FES_IP_COUNT);
    int which[FES_IP_COUNT];
    for (size_t c = 0; c < ncols; c++) {
        int i = fes_iparam_index(names[c]);
        if (i < 0 || i == FES_IP_OFFSET || fes_iparam_in_joint_block(i))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is not a parameter a subject can differ in", names[c]);
        for (size_t k = 0; k < c; k++)
            if (which[k] == i)
                return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                     "'%s' is given twice", names[c]);
        const char *block = missing_block(model, i);
        if (block)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "%s: the model has no %s block", names[c], block);
        which[c] = i;
    }
    memcpy(o->pool_which, which, ncols * sizeof *which);
    o->pool_cols = ncols;
    o->n_pool = n;
    o->pool = values;
    return FES_OK;
}

/* Row j of the pool into p. */
static void pool_apply(const fes_population *pop, size_t j, fes_params *p)
{
    for (size_t c = 0; c < pop->o.pool_cols; c++)
        fes_iparam_set(p, pop->o.pool_which[c], pop->pool[j * pop->o.pool_cols + c], NULL);
}

/* The pool checked (every row a valid muscle, a spread quantity positive in
 * every row) and copied into pop, the drawn list set. */
static int take_pool(fes_population *pop, const fes_params *model, const fes_pop_options *o,
                     fes_error *err)
{
    fes_free(pop->pool);
    pop->pool = NULL;
    pop->n_drawn = 0;
    size_t nc = o->n_pool ? o->pool_cols : 0;
    if (o->n_pool) {
        fes_pop_options chk;
        const char *names[FES_IP_COUNT];
        for (size_t c = 0; c < nc && c < FES_IP_COUNT; c++)
            names[c] = o->pool_which[c] >= 0 && o->pool_which[c] < FES_IP_COUNT
                           ? fes_iparam_names[o->pool_which[c]]
                           : "?";
        int rc = fes_pop_options_pool(&chk, model, names, nc, o->pool, o->n_pool, err);
        if (rc < 0 || !o->pool)
            return rc < 0 ? rc : fes_error_set(err, FES_FAIL(FES_EINVAL), "pool", 0, "no values");
        if (o->n_pool > SIZE_MAX / sizeof(double) / nc ||
            !(pop->pool = fes_malloc(o->n_pool * nc * sizeof(double))))
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        memcpy(pop->pool, o->pool, o->n_pool * nc * sizeof(double));
        pop->o.pool_cols = nc;
        memcpy(pop->o.pool_which, o->pool_which, nc * sizeof(int));
        for (size_t j = 0; j < o->n_pool; j++) {
            fes_params p = *model;
            pool_apply(pop, j, &p);
            rc = fes_params_validate(&p, err);
            for (size_t k = 0; rc >= 0 && k < o->n_spread; k++) {
                double v = iparam_get(&p, o->spread_which[k]);
                if (!(v > 0))
                    rc = fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                       "%s = %.9g: only positive parameters can be spread",
                                       fes_iparam_names[o->spread_which[k]], v);
            }
            if (rc < 0) {
                char msg[sizeof err->msg];
                snprintf(msg, sizeof msg, "%s", err->msg);
                /* line: the row (1-based), for a front end to map to its file */
                return fes_error_set(err, FES_FAIL(FES_EINVAL), "pool", j + 1,
                                     "fitted subject %zu: %s", j + 1, msg);
            }
        }
        for (size_t c = 0; c < nc; c++)
            pop->drawn[pop->n_drawn++] = o->pool_which[c];
    }
    for (size_t k = 0; k < o->n_spread; k++) {
        int in_pool = 0;
        for (size_t c = 0; c < nc; c++)
            in_pool |= o->pool_which[c] == o->spread_which[k];
        if (!in_pool)
            pop->drawn[pop->n_drawn++] = o->spread_which[k];
    }
    return FES_OK;
}

/* ---- life cycle ---- */

fes_population *fes_population_alloc(void)
{
    fes_population *pop = fes_calloc(1, sizeof *pop);
    if (pop && !(pop->ref = fes_ref_alloc())) {
        fes_free(pop);
        return NULL;
    }
    return pop;
}

void fes_population_free(fes_population *pop)
{
    if (!pop)
        return;
    fes_ref_free(pop->ref);
    fes_free(pop->pool);
    fes_free(pop);
}

const fes_pop_options *fes_population_options(const fes_population *pop)
{
    return pop->ready ? &pop->o : NULL;
}

const fes_params *fes_population_model(const fes_population *pop)
{
    return pop->ready ? &pop->model : NULL;
}

/* ref into the population's own copy: its knots, re-added. */
static int copy_ref(fes_ref *dst, const fes_ref *src, fes_error *err)
{
    fes_ref_clear(dst);
    for (size_t k = 0; k < src->n; k++) {
        int rc = fes_ref_add_knot(dst, src->t_ms[k], src->v_n[k], err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

int fes_population_set(fes_population *pop, const fes_params *model, const fes_ref *ref,
                       const fes_pop_options *o, fes_error *err)
{
    pop->ready = 0;
    /* the subjects' muscle: the model, with the options' joint if given */
    fes_params withj = *model;
    int rc;
    if (o->has_joint) {
        if ((rc = fes_joint_validate(&o->joint, err)) < 0)
            return rc;
        withj.joint = o->joint;
        withj.has_joint = 1;
    }
    model = &withj;
    if ((rc = fes_params_validate(model, err)) < 0)
        return rc;
    if (o->angle && !model->has_joint)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the angle loop needs a knee: give a joint (knee) or a model "
                             "with a joint block");
    if (o->angle && !isfinite(o->angle_min_deg))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "angle_min %.9g deg: must be finite", o->angle_min_deg);
    if (o->n_subjects < 1 || o->n_subjects > FES_POP_MAX_SUBJECTS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu subjects: must be 1 to %u", o->n_subjects,
                             FES_POP_MAX_SUBJECTS);
    if (!(o->period_ms > 0 && isfinite(o->period_ms)))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "period %.9g ms: must be finite and > 0", o->period_ms);
    if (!o->run[FES_POP_PID] && !o->run[FES_POP_PID_TUNED] && !o->run[FES_POP_NMPC])
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "no scenario: give the gains (pid), the tuning (pid_tuned) or "
                             "the NMPC (nmpc)");
    if (o->run[FES_POP_PID]) {
        fes_pid pid;
        fes_pid_options po;
        fes_pid_options_init(&po);
        const char *why = NULL;
        if (fes_pid_init(&pid, &o->gains, &po, &why) < 0)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "gains: %s",
                                 why ? why : "not valid");
    }
    if (o->n_spread > FES_IP_COUNT)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "too many spread parameters");
    fes_pop_options chk = *o;
    chk.n_spread = 0;
    chk.n_corr = 0;
    for (size_t k = 0; k < o->n_spread; k++) {
        int i = o->spread_which[k];
        const char *nm = i >= 0 && i < FES_IP_COUNT ? fes_iparam_names[i] : "?";
        /* err->source "spread" tells a front end which of its options to name */
        if ((rc = fes_pop_options_spread(&chk, model, nm, o->spread_cv[k], err)) < 0) {
            if (err)
                snprintf(err->source, sizeof err->source, "spread");
            return rc;
        }
        if (!o->fatigue && i >= FES_IP_ALPHA_A && i <= FES_IP_TAU_FAT)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), "spread", 0,
                                 "%s: the subjects have no fatigue", nm);
    }
    /* the pairs again, against this spread */
    for (size_t k = 0; k < o->n_corr; k++) {
        int a = o->corr_a[k], b = o->corr_b[k];
        if (k >= FES_POP_MAX_CORR || a < 0 || a >= FES_IP_COUNT || b < 0 || b >= FES_IP_COUNT)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), "correlation", 0,
                                 "correlation %zu: not a pair of quantities", k);
        if ((rc = fes_pop_options_correlate(&chk, fes_iparam_names[a], fes_iparam_names[b],
                                            o->corr_r[k], err)) < 0) {
            if (err)
                snprintf(err->source, sizeof err->source, "correlation");
            return rc;
        }
    }
    if ((rc = factor(pop, o, err)) < 0 || (rc = take_pool(pop, model, o, err)) < 0)
        return rc;
    if ((rc = copy_ref(pop->ref, ref, err)) < 0)
        return rc;
    pop->model = *model;
    pop->o = *o;
    pop->o.pool = NULL; /* the copy, pop->pool, holds the values */
    if (!o->fatigue)
        pop->model.has_fatigue = 0;
    for (size_t k = 0; k < o->n_spread; k++)
        pop->log_sd[k] = sqrt(log1p(o->spread_cv[k] * o->spread_cv[k]));
    pop->ready = 1;
    return FES_OK;
}

size_t fes_population_n_drawn(const fes_population *pop)
{
    return pop->ready ? pop->n_drawn : 0;
}

int fes_population_drawn(const fes_population *pop, size_t k)
{
    return pop->ready && k < pop->n_drawn ? pop->drawn[k] : -1;
}

/* ---- the draw ---- */

/* SplitMix64's finaliser (Steele, Lea & Flood, OOPSLA 2014): a seed per
 * (seed, subject, stream) with every input bit spread over the output. */
static uint64_t mix64(uint64_t z)
{
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/* The stream's seed for subject i: stream 0 the draw, 1 the tuning.
 * MT19937 takes 32 bits of its seed: fold the halves. */
static uint64_t subject_seed(uint64_t seed, size_t i, unsigned stream)
{
    uint64_t h = mix64(mix64(seed + 0x9e3779b97f4a7c15ULL) ^ ((uint64_t)i * 4 + stream));
    return (h ^ (h >> 32)) & 0xffffffffULL;
}

int fes_population_draw(const fes_population *pop, size_t i, fes_params *subject, double *x,
                        size_t *row)
{
    if (!pop->ready)
        return FES_FAIL(FES_ESTATE);
    *subject = pop->model;
    if (row)
        *row = SIZE_MAX;
    if (pop->o.n_spread == 0 && !pop->pool)
        return FES_OK;
    fes_noise *nz = fes_noise_alloc(subject_seed(pop->o.seed, i, 0), 1.0);
    if (!nz)
        return FES_FAIL(FES_ENOMEM);
    int r0_named = 0;
    if (pop->pool) { /* the fitted subject first: its values are the medians */
        size_t j = (size_t)(fes_noise_uniform(nz) * (double)pop->o.n_pool);
        if (j >= pop->o.n_pool)
            j = pop->o.n_pool - 1;
        pool_apply(pop, j, subject);
        for (size_t c = 0; c < pop->o.pool_cols; c++)
            r0_named |= pop->o.pool_which[c] == FES_IP_R0;
        if (row)
            *row = j;
    }
    const fes_params base = *subject;
    size_t n = pop->o.n_spread;
    double u[FES_IP_COUNT], z[FES_IP_COUNT];
    for (size_t k = 0; k < n; k++)
        u[k] = fes_noise_draw(nz);
    for (size_t k = 0; k < n; k++) {
        z[k] = u[k];
        if (pop->correlated) { /* z = L u */
            z[k] = 0.0;
            for (size_t j = 0; j <= k; j++)
                z[k] += pop->chol[k * n + j] * u[j];
        }
    }
    for (size_t k = 0; k < n; k++) {
        int q = pop->o.spread_which[k];
        fes_iparam_set(subject, q, iparam_get(&base, q) * exp(pop->log_sd[k] * z[k]), NULL);
        r0_named |= q == FES_IP_R0;
    }
    fes_noise_free(nz);
    if (!r0_named)
        subject->R0 = pop->model.R0 + (subject->Km - pop->model.Km);
    for (size_t k = 0; x && k < pop->n_drawn; k++)
        x[k] = iparam_get(subject, pop->drawn[k]);
    return FES_OK;
}

/* ---- the scenarios ---- */

/* One loop of subject p (with options o) on the population's reference:
 * its metrics into m, its status returned. */
static int play(const fes_population *pop, const fes_params *p, const fes_control_options *o,
                double m[FES_POP_NMETRIC])
{
    fes_error err;
    fes_control *c = fes_control_alloc();
    if (!c)
        return -1;
    int st = FES_POP_ERROR;
    if (fes_control_set(c, p, pop->ref, o, &err) >= 0 && fes_control_run(c) >= 0) {
        fes_control_metrics cm;
        fes_control_get_metrics(c, &cm);
        m[FES_POP_MSE] = cm.mse;
        m[FES_POP_RMSE] = cm.rmse;
        m[FES_POP_IAE] = cm.iae;
        st = cm.fault != FES_PID_FAULT_NONE ? FES_POP_FAULT : FES_POP_OK;
        for (int k = 0; k < FES_POP_NMETRIC && st == FES_POP_OK; k++)
            if (!isfinite(m[k]))
                st = FES_POP_NONFINITE;
    }
    fes_control_free(c);
    return st;
}

/* The knee's pid_tuned: loop's gains tuned on fresh (without fatigue) over
 * the population's own reference in degrees, in the angle loop's box, with
 * fes_tune's defaults, seed seed, on one thread; into *g. */
static int tune_angle(const fes_population *pop, const fes_params *fresh,
                      const fes_control_options *loop, unsigned long seed, fes_pid_gains *g,
                      fes_error *err)
{
    fes_tune *t = fes_tune_alloc();
    if (!t)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    fes_tune_options to;
    fes_tune_options_init(&to);
    to.pso.seed = seed;
    to.pso.n_threads = 1;
    fes_tune_options_angle(&to);
    const fes_ref *const refs[1] = {pop->ref};
    int rc = fes_tune_set(t, fresh, refs, 1, loop, &to, err);
    fes_tune_result r;
    if (rc >= 0 && (rc = fes_tune_run(t, &r)) < 0)
        fes_error_set(err, rc, NULL, 0, "tuning failed");
    if (rc >= 0)
        *g = r.best;
    fes_tune_free(t);
    return rc < 0 ? rc : FES_OK;
}

/* Subject i into *s; 0, or -1 when out of memory. */
static int run_subject(const fes_population *pop, size_t i, fes_pop_subject *s)
{
    memset(s, 0, sizeof *s);
    s->index = i;
    for (size_t k = 0; k < FES_IP_COUNT; k++)
        s->x[k] = (double)NAN;
    for (int sc = 0; sc < FES_POP_NSCEN; sc++)
        for (int m = 0; m < FES_POP_NMETRIC; m++)
            s->m[sc][m] = (double)NAN;
    s->tuned.Kp = s->tuned.Ki = s->tuned.Kd = (double)NAN;
    fes_params p;
    int rc = fes_population_draw(pop, i, &p, s->x, &s->pool_row);
    if (rc < 0)
        return -1;
    fes_error err;
    int valid = fes_params_validate(&p, &err) >= 0;
    fes_control_options loop;
    fes_study_loop_safe(&p, pop->o.period_ms, pop->o.pulse_width_us, &loop);
    if (pop->o.angle) { /* the knee's angle loop, the NMPC's defaults the angle's */
        loop.angle = 1;
        loop.angle_min_deg = pop->o.angle_min_deg;
        fes_control_nmpc_defaults(&loop, &loop.horizon, &loop.w_rate);
    }
    for (int sc = 0; sc < FES_POP_NSCEN; sc++) {
        if (!pop->o.run[sc])
            continue;
        if (!valid) {
            s->status[sc] = FES_POP_ERROR;
            continue;
        }
        fes_control_options o = loop;
        if (sc == FES_POP_PID)
            o.gains = pop->o.gains;
        else if (sc == FES_POP_PID_TUNED) {
            /* tuned as `fes tune` would, on the fresh subject */
            fes_params fresh = p;
            fresh.has_fatigue = 0;
            fes_study_tuned tu;
            unsigned long ts = (unsigned long)subject_seed(pop->o.seed, i, 1);
            int trc = pop->o.angle ? tune_angle(pop, &fresh, &loop, ts, &tu.gains, &err)
                                   : fes_study_tune(&fresh, &loop, ts, 1.0, 1, &tu, &err);
            if (trc < 0) {
                if (err.code == FES_ENOMEM)
                    return -1;
                s->status[sc] = FES_POP_ERROR;
                continue;
            }
            s->tuned = tu.gains;
            o.gains = tu.gains;
        } else
            o.controller = FES_CONTROL_LAW_NMPC;
        int st = play(pop, &p, &o, s->m[sc]);
        if (st < 0)
            return -1;
        s->status[sc] = st;
    }
    return 0;
}

int fes_population_run(const fes_population *pop, size_t i0, size_t i1, size_t n_threads,
                       fes_pop_subject *out, fes_error *err)
{
    if (!pop->ready)
        return fes_error_set(err, FES_FAIL(FES_ESTATE), NULL, 0, "no population set");
    if (i0 > i1 || i1 > pop->o.n_subjects)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "subjects %zu to %zu: the population has %zu", i0, i1,
                             pop->o.n_subjects);
    long n = (long)(i1 - i0);
    int oom = 0;
#ifdef FES_HAVE_OPENMP
    int nt = n_threads ? (int)n_threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt) reduction(| : oom)
#else
    (void)n_threads;
#endif
    for (long k = 0; k < n; k++) {
        /* an OpenMP loop cannot break: the subjects left are skipped */
        if (pop->o.cancel && atomic_load(pop->o.cancel))
            continue;
        if (run_subject(pop, i0 + (size_t)k, &out[k]) < 0)
            oom |= 1;
    }
    if (pop->o.cancel && atomic_load(pop->o.cancel))
        return fes_error_set(err, FES_FAIL(FES_ECANCELED), NULL, 0, "canceled");
    if (oom)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    return FES_OK;
}

/* ---- the statistics ---- */

double fes_percentile(const double *sorted, size_t n, double q)
{
    if (n == 0)
        return (double)NAN;
    double h = q * (double)(n - 1);
    double lo = floor(h);
    size_t k = (size_t)lo;
    if (k + 1 >= n)
        return sorted[n - 1];
    return sorted[k] + (h - lo) * (sorted[k + 1] - sorted[k]);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int fes_population_stats(const fes_pop_subject *subjects, size_t n, int s, int m,
                         fes_pop_stat *st, size_t *n_failed)
{
    st->n = 0;
    st->median = st->p5 = st->p95 = st->worst = (double)NAN;
    st->worst_subject = SIZE_MAX;
    double *v = fes_malloc((n ? n : 1) * sizeof *v);
    if (!v)
        return FES_FAIL(FES_ENOMEM);
    size_t bad = 0;
    for (size_t k = 0; k < n; k++) {
        const fes_pop_subject *x = &subjects[k];
        if (x->status[s] != FES_POP_OK) {
            bad++;
            continue;
        }
        double y = x->m[s][m];
        if (st->n == 0 || y > st->worst ||
            (y == st->worst && x->index < st->worst_subject)) {
            st->worst = y;
            st->worst_subject = x->index;
        }
        v[st->n++] = y;
    }
    qsort(v, st->n, sizeof *v, cmp_double);
    st->median = fes_percentile(v, st->n, 0.5);
    st->p5 = fes_percentile(v, st->n, 0.05);
    st->p95 = fes_percentile(v, st->n, 0.95);
    fes_free(v);
    if (n_failed)
        *n_failed = bad;
    return FES_OK;
}

/* ---- the per-subject table ---- */

size_t fes_population_column_name(const fes_population *pop, size_t k, char *buf, size_t cap)
{
    size_t nrun = 0;
    int runs[FES_POP_NSCEN];
    for (int sc = 0; sc < FES_POP_NSCEN; sc++)
        if (pop->o.run[sc])
            runs[nrun++] = sc;
    size_t lead = pop->pool ? 2 : 1; /* subject, pool_row */
    size_t ncol = lead + pop->n_drawn + FES_POP_NMETRIC * nrun;
    if (cap)
        buf[0] = '\0';
    if (k >= ncol || !cap)
        return k == SIZE_MAX || k < ncol ? ncol : 0;
    if (k < lead)
        snprintf(buf, cap, "%s", k == 0 ? "subject" : "pool_row");
    else if (k < lead + pop->n_drawn)
        snprintf(buf, cap, "%s", fes_iparam_name(&pop->model, pop->drawn[k - lead]));
    else {
        size_t j = k - lead - pop->n_drawn;
        snprintf(buf, cap, "%s_%s", scen_names[runs[j / FES_POP_NMETRIC]],
                 fes_population_metric_name(pop, (int)(j % FES_POP_NMETRIC)));
    }
    return ncol;
}

double fes_population_column_value(const fes_population *pop, const fes_pop_subject *s,
                                   size_t k)
{
    size_t lead = pop->pool ? 2 : 1;
    if (k == 0)
        return (double)s->index;
    if (k < lead)
        return s->pool_row == SIZE_MAX ? (double)NAN : (double)s->pool_row;
    if (k < lead + pop->n_drawn)
        return s->x[k - lead];
    size_t j = k - lead - pop->n_drawn, nrun = 0;
    for (int sc = 0; sc < FES_POP_NSCEN; sc++)
        if (pop->o.run[sc] && nrun++ == j / FES_POP_NMETRIC)
            return s->m[sc][j % FES_POP_NMETRIC];
    return (double)NAN;
}
