/*
 * pso.c - particle swarm optimization (see fes/pso.h): the inertia-weight
 * update of Kennedy & Eberhart 1995 / Shi & Eberhart 1998 (the paper's
 * Eqs. 4-5, Algorithm 1), synchronous, global best, with Clerc & Kennedy
 * 2002's constriction coefficients as the default.
 *
 * Reproducibility rests on three rules: every random number is drawn by
 * this file's serial code from the object's own gsl_rng, in a fixed order
 * (init: all positions particle by particle, dimension by dimension, then
 * all velocities; move: r1 then r2 per particle and dimension, then any
 * boundary redraw); only the cost calls run in parallel, each writing its
 * own slot; and the reductions (personal bests, global best) are serial
 * loops in index order.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes/pso.h"

#include <assert.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include <gsl/gsl_rng.h>
#include <gsl/gsl_statistics_double.h>

#ifdef FES_HAVE_OPENMP
#include <omp.h>
#endif

#include "fes_internal.h"

/* Run states besides the codes fes_pso_iterate returns. */
enum { STATE_UNSET = -100, STATE_RUNNING = FES_CONTINUE };

struct fes_pso {
    size_t n;            /* particles */
    size_t dim;          /* dimensions */
    double *block;       /* one allocation holding all the arrays below */
    double *x;           /* [n * dim] positions to evaluate next */
    double *v;           /* [n * dim] velocities */
    double *pbest_x;     /* [n * dim] personal best positions */
    double *f;           /* [n] values of x (+Inf for non-finite) */
    double *pbest_f;     /* [n] personal best values */
    double *lb, *ub;     /* [dim] bounds */
    double *range;       /* [dim] ub - lb */
    double *vmax;        /* [dim] velocity clamp, 0 for none */
    int *rc;             /* [n] cost return codes of the last evaluation */
    gsl_rng *rng;        /* mt19937, seeded from opt.seed */
    fes_cost_fn cost;    /* borrowed */
    void *ctx;           /* borrowed */
    void **tctx;         /* owned array of borrowed per-thread contexts */
    size_t n_tctx;       /* entries in tctx, 0 for none */
    fes_pso_options opt; /* validated copy */
    int state;           /* STATE_UNSET, STATE_RUNNING or the final code */
    size_t iter;         /* completed iterations */
    size_t evals;        /* cost calls */
    size_t gbest;        /* index of the global best in pbest_* */
    double f_ref;        /* stall test: best value at the last real gain */
    size_t iter_ref;     /* stall test: iteration of that gain */
};

void fes_pso_options_init(fes_pso_options *o)
{
    assert(o);
    o->max_iter = 100;
    o->seed = 1;
    o->w = 0.7298;
    o->w_end = 0.7298;
    o->c1 = 1.49618;
    o->c2 = 1.49618;
    o->v_init_frac = 0.0;
    o->v_max_frac = 1.0;
    o->boundary = FES_PSO_BOUNDARY_CLIP;
    o->stall_iters = 0;
    o->ftol_rel = 1e-6;
    o->ftol_abs = 0.0;
    o->f_stop = -FES_INF;
    o->n_threads = 1;
    o->cancel = NULL;
}

int fes_pso_options_init_variant(fes_pso_options *o, fes_pso_variant v)
{
    assert(o);
    if (!fes_pso_variant_name(v))
        return FES_FAIL(FES_EINVAL);
    fes_pso_options_init(o);
    switch (v) {
    case FES_PSO_CONSTRICTION:
        break;
    case FES_PSO_PAPER:
        o->w = o->w_end = 0.9;
        o->c1 = o->c2 = 1.2;
        o->v_max_frac = 0.0;
        break;
    case FES_PSO_LDIW:
        o->w = 0.9;
        o->w_end = 0.4;
        o->c1 = o->c2 = 2.0;
        o->v_max_frac = 0.5;
        break;
    }
    return FES_OK;
}

static const char *const variant_names[FES_PSO_VARIANT_COUNT] = {
    [FES_PSO_CONSTRICTION] = "constriction",
    [FES_PSO_PAPER] = "paper",
    [FES_PSO_LDIW] = "ldiw",
};

const char *fes_pso_variant_name(fes_pso_variant v)
{
    size_t i = (size_t)v;
    return i < FES_PSO_VARIANT_COUNT ? variant_names[i] : NULL;
}

int fes_pso_variant_parse(const char *name, fes_pso_variant *v)
{
    assert(v);
    if (!name)
        return FES_FAIL(FES_EINVAL);
    if (strcmp(name, "default") == 0) {
        *v = FES_PSO_CONSTRICTION;
        return FES_OK;
    }
    for (size_t i = 0; i < FES_PSO_VARIANT_COUNT; i++) {
        if (strcmp(name, variant_names[i]) == 0) {
            *v = (fes_pso_variant)i;
            return FES_OK;
        }
    }
    return FES_FAIL(FES_EINVAL);
}

/* ---- life cycle ---- */

/* *out = a * b, or 0 if that overflows size_t. */
static int mul_ok(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > SIZE_MAX / a)
        return 0;
    *out = a * b;
    return 1;
}

static int add_ok(size_t a, size_t b, size_t *out)
{
    if (b > SIZE_MAX - a)
        return 0;
    *out = a + b;
    return 1;
}

fes_pso *fes_pso_alloc(size_t n_particles, size_t dim)
{
    size_t nd, n_doubles, d4, bytes;
    if (!mul_ok(n_particles, dim, &nd) || !mul_ok(nd, 3, &n_doubles) ||
        !mul_ok(dim, 4, &d4) || !add_ok(n_doubles, d4, &n_doubles) ||
        !add_ok(n_doubles, n_particles, &n_doubles) ||
        !add_ok(n_doubles, n_particles, &n_doubles) ||
        !mul_ok(n_doubles, sizeof(double), &bytes))
        return NULL;

    fes_pso *p = fes_calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->n = n_particles;
    p->dim = dim;
    p->state = STATE_UNSET;
    fes_gsl_quiet();
    if (!(p->block = fes_malloc(bytes)) || !(p->rc = fes_calloc(n_particles, sizeof *p->rc)) ||
        !(p->rng = gsl_rng_alloc(gsl_rng_mt19937))) {
        fes_pso_free(p);
        return NULL;
    }
    p->x = p->block;
    p->v = p->x + nd;
    p->pbest_x = p->v + nd;
    p->f = p->pbest_x + nd;
    p->pbest_f = p->f + n_particles;
    p->lb = p->pbest_f + n_particles;
    p->ub = p->lb + dim;
    p->range = p->ub + dim;
    p->vmax = p->range + dim;
    fes_pso_options_init(&p->opt);
    return p;
}

void fes_pso_free(fes_pso *p)
{
    if (!p)
        return;
    if (p->rng)
        gsl_rng_free(p->rng);
    fes_free(p->tctx);
    fes_free(p->rc);
    fes_free(p->block);
    fes_free(p);
}

static int valid_inertia(double w)
{
    return isfinite(w) && w >= -1.0 && w <= 1.0;
}

static int valid_nonneg(double c)
{
    return isfinite(c) && c >= 0.0;
}

static int valid_options(const fes_pso_options *o)
{
    if (o->max_iter < 1 || !valid_inertia(o->w) || !valid_inertia(o->w_end))
        return 0;
    if (!valid_nonneg(o->c1) || !valid_nonneg(o->c2) || !(o->c1 + o->c2 > 0.0))
        return 0;
    if (!valid_nonneg(o->v_init_frac) || !valid_nonneg(o->v_max_frac))
        return 0;
    if (!valid_nonneg(o->ftol_rel) || !valid_nonneg(o->ftol_abs) || isnan(o->f_stop))
        return 0;
    switch (o->boundary) {
    case FES_PSO_BOUNDARY_CLIP:
    case FES_PSO_BOUNDARY_REFLECT:
    case FES_PSO_BOUNDARY_RANDOM:
        break;
    default:
        return 0;
    }
    return o->n_threads <= (size_t)INT_MAX;
}

static int valid_bounds(size_t dim, const double *lb, const double *ub)
{
    for (size_t d = 0; d < dim; d++) {
        if (!isfinite(lb[d]) || !isfinite(ub[d]) || !(lb[d] < ub[d]) ||
            !isfinite(ub[d] - lb[d]))
            return 0;
    }
    return 1;
}

/* Keep x in [lb, ub] whatever rounding did: the invariant the cost relies on. */
static double clamp(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

static double uniform_in(gsl_rng *rng, double lo, double range)
{
    return lo + range * gsl_rng_uniform(rng);
}

static void init_swarm(fes_pso *p)
{
    const size_t n = p->n, dim = p->dim;
    gsl_rng_set(p->rng, p->opt.seed);
    for (size_t i = 0; i < n; i++) {
        double *x = p->x + i * dim;
        for (size_t d = 0; d < dim; d++)
            x[d] = clamp(uniform_in(p->rng, p->lb[d], p->range[d]), p->lb[d], p->ub[d]);
    }
    const double vf = p->opt.v_init_frac;
    for (size_t i = 0; i < n; i++) {
        double *v = p->v + i * dim;
        for (size_t d = 0; d < dim; d++)
            v[d] = vf > 0.0 ? vf * p->range[d] * (2.0 * gsl_rng_uniform(p->rng) - 1.0) : 0.0;
    }
    /* Until a finite value is seen, a particle's best is where it started. */
    memcpy(p->pbest_x, p->x, n * dim * sizeof *p->x);
    for (size_t i = 0; i < n; i++)
        p->pbest_f[i] = FES_INF;
    p->gbest = 0;
    p->iter = 0;
    p->evals = 0;
    p->f_ref = FES_INF;
    p->iter_ref = 0;
    p->state = STATE_RUNNING;
}

int fes_pso_set(fes_pso *p, fes_cost_fn cost, void *ctx, const double *lb, const double *ub,
                const fes_pso_options *opt)
{
    assert(p && cost && lb && ub);
    fes_pso_options defaults;
    if (!opt) {
        fes_pso_options_init(&defaults);
        opt = &defaults;
    }
    if (p->n == 0 || p->dim == 0 || !valid_bounds(p->dim, lb, ub) || !valid_options(opt))
        return FES_FAIL(FES_EINVAL);

    p->cost = cost;
    p->ctx = ctx;
    p->opt = *opt;
    for (size_t d = 0; d < p->dim; d++) {
        p->lb[d] = lb[d];
        p->ub[d] = ub[d];
        p->range[d] = ub[d] - lb[d];
        p->vmax[d] = opt->v_max_frac * p->range[d];
    }
    init_swarm(p);
    return FES_OK;
}

int fes_pso_set_thread_contexts(fes_pso *p, void *const *ctxs, size_t n)
{
    assert(p && (n == 0 || ctxs));
    void **copy = NULL;
    if (n > 0) {
        size_t bytes;
        if (!mul_ok(n, sizeof *copy, &bytes))
            return FES_FAIL(FES_ENOMEM);
        copy = fes_malloc(bytes);
        if (!copy)
            return FES_FAIL(FES_ENOMEM);
        memcpy(copy, ctxs, bytes);
    }
    fes_free(p->tctx);
    p->tctx = copy;
    p->n_tctx = n;
    return FES_OK;
}

int fes_pso_reset(fes_pso *p, unsigned long seed)
{
    assert(p);
    if (p->state == STATE_UNSET)
        return FES_FAIL(FES_ESTATE);
    p->opt.seed = seed;
    init_swarm(p);
    return FES_OK;
}

/* ---- iteration ---- */

static void eval_one(fes_pso *p, size_t i, void *ctx)
{
    double f = FES_INF;
    int rc = p->cost(p->x + i * p->dim, ctx, &f);
    p->rc[i] = rc;
    p->f[i] = isfinite(f) ? f : FES_INF;
}

/* The number of threads to evaluate with: never more than there are
 * particles or per-thread contexts. */
static size_t team_size(const fes_pso *p)
{
    size_t t = p->opt.n_threads;
#ifdef FES_HAVE_OPENMP
    if (t == 0)
        t = (size_t)omp_get_max_threads();
#else
    t = 1;
#endif
    if (t > p->n)
        t = p->n;
    if (p->n_tctx > 0 && t > p->n_tctx)
        t = p->n_tctx;
    return t < 1 ? 1 : t;
}

/* Fills f[] and rc[]; each call writes only its own slot, so the values do
 * not depend on the schedule. Returns 0, or the lowest failing index + 1. */
static size_t eval_swarm(fes_pso *p)
{
    const size_t n = p->n;
    size_t team = team_size(p);
#ifdef FES_HAVE_OPENMP
    if (team > 1) {
#pragma omp parallel num_threads((int)team)
        {
            void *ctx = p->n_tctx ? p->tctx[omp_get_thread_num()] : p->ctx;
            /* dynamic: particles cost unequal times (a muscle with short
             * time constants takes smaller steps), and the results do not
             * depend on which thread evaluates which particle */
#pragma omp for schedule(dynamic, 1)
            for (size_t i = 0; i < n; i++)
                eval_one(p, i, ctx);
        }
    } else
#endif
    {
        (void)team;
        void *ctx = p->n_tctx ? p->tctx[0] : p->ctx;
        for (size_t i = 0; i < n; i++)
            eval_one(p, i, ctx);
    }
    p->evals += n;
    for (size_t i = 0; i < n; i++) {
        if (p->rc[i] < 0)
            return i + 1;
    }
    return 0;
}

static void update_bests(fes_pso *p)
{
    const size_t n = p->n, dim = p->dim;
    for (size_t i = 0; i < n; i++) {
        if (p->f[i] < p->pbest_f[i]) {
            p->pbest_f[i] = p->f[i];
            memcpy(p->pbest_x + i * dim, p->x + i * dim, dim * sizeof *p->x);
        }
    }
    size_t g = 0;
    for (size_t i = 1; i < n; i++) {
        if (p->pbest_f[i] < p->pbest_f[g])
            g = i;
    }
    p->gbest = g;
}

/* The stop tests after iteration p->iter; FES_CONTINUE if none holds. */
static int stop_test(fes_pso *p)
{
    const fes_pso_options *o = &p->opt;
    double best = p->pbest_f[p->gbest];
    if (best <= o->f_stop)
        return FES_OK;
    if (o->stall_iters > 0) {
        /* Compare with the value at the last real gain, not the previous
         * iteration, so a slow creep of tiny gains still counts as stall. */
        if (!isfinite(p->f_ref) ||
            (isfinite(best) && p->f_ref - best > o->ftol_rel * fabs(p->f_ref) + o->ftol_abs)) {
            p->f_ref = best;
            p->iter_ref = p->iter;
        } else if (p->iter - p->iter_ref >= o->stall_iters) {
            return FES_OK;
        }
    }
    return p->iter >= o->max_iter ? FES_MAXITER : FES_CONTINUE;
}

/* Inertia of the k-th move (k = 1 .. max_iter - 1): w at the first, w_end
 * at the last, linear in between. */
static double inertia(const fes_pso_options *o, size_t k)
{
    if (o->max_iter <= 2)
        return o->w;
    double s = (double)(k - 1) / (double)(o->max_iter - 2);
    return o->w + (o->w_end - o->w) * s;
}

/* Bring coordinate d of a moved particle back into the box; updates *x, *v. */
static void confine(fes_pso *p, size_t d, double *x, double *v)
{
    const double lo = p->lb[d], hi = p->ub[d], r = p->range[d];
    if (*x >= lo && *x <= hi)
        return;
    fes_pso_boundary mode = p->opt.boundary;
    if (!isfinite(*x)) /* only a wild user inertia gets here: absorb it */
        mode = FES_PSO_BOUNDARY_CLIP;
    switch (mode) {
    case FES_PSO_BOUNDARY_CLIP:
        *x = *x < lo ? lo : hi;
        *v = 0.0;
        break;
    case FES_PSO_BOUNDARY_REFLECT: {
        /* Unfold: x = lo + (k + s) r with s in [0, 1); an odd k means the
         * mirror image runs the other way. */
        double t = (*x - lo) / r;
        double k = floor(t);
        double s = t - k;
        if (fmod(k, 2.0) != 0.0) {
            *x = hi - s * r;
            *v = -*v;
        } else {
            *x = lo + s * r;
        }
        break;
    }
    case FES_PSO_BOUNDARY_RANDOM:
        *x = uniform_in(p->rng, lo, r);
        *v = 0.0;
        break;
    }
    *x = clamp(*x, lo, hi);
}

static void move_swarm(fes_pso *p)
{
    const size_t n = p->n, dim = p->dim;
    const double w = inertia(&p->opt, p->iter);
    const double c1 = p->opt.c1, c2 = p->opt.c2;
    const double *g = p->pbest_x + p->gbest * dim;
    for (size_t i = 0; i < n; i++) {
        double *x = p->x + i * dim;
        double *v = p->v + i * dim;
        const double *pb = p->pbest_x + i * dim;
        for (size_t d = 0; d < dim; d++) {
            double r1 = gsl_rng_uniform(p->rng);
            double r2 = gsl_rng_uniform(p->rng);
            double vd = w * v[d] + c1 * r1 * (pb[d] - x[d]) + c2 * r2 * (g[d] - x[d]);
            double vm = p->vmax[d];
            if (vm > 0.0)
                vd = clamp(vd, -vm, vm);
            double xd = x[d] + vd;
            confine(p, d, &xd, &vd);
            x[d] = xd;
            v[d] = vd;
        }
    }
}

int fes_pso_iterate(fes_pso *p)
{
    assert(p);
    if (p->state == STATE_UNSET)
        return FES_FAIL(FES_ESTATE);
    if (p->state != STATE_RUNNING)
        return p->state;
    if (fes_canceled(p->opt.cancel)) {
        p->state = FES_ECANCELED;
        return FES_FAIL(FES_ECANCELED);
    }
    if (eval_swarm(p) != 0) {
        p->state = FES_EBADFUNC;
        return FES_FAIL(FES_EBADFUNC);
    }
    update_bests(p);
    p->iter++;
    int rc = stop_test(p);
    if (rc == FES_CONTINUE)
        move_swarm(p);
    else
        p->state = rc;
    return rc;
}

int fes_pso_run(fes_pso *p)
{
    int rc;
    while ((rc = fes_pso_iterate(p)) == FES_CONTINUE)
        continue;
    return rc;
}

int fes_pso_multi(fes_pso *p, size_t n_runs, unsigned long seed0, double *x_runs_out,
                  double *f_runs_out, double *x_mean, double *x_sd)
{
    assert(p && x_runs_out && f_runs_out);
    if (p->state == STATE_UNSET)
        return FES_FAIL(FES_ESTATE);
    if (n_runs == 0)
        return FES_FAIL(FES_EINVAL);
    const size_t dim = p->dim;
    for (size_t k = 0; k < n_runs; k++) {
        fes_pso_reset(p, seed0 + (unsigned long)k);
        int rc = fes_pso_run(p);
        if (rc < 0)
            return rc;
        fes_pso_get_best(p, x_runs_out + k * dim, f_runs_out + k);
    }
    for (size_t d = 0; d < dim; d++) {
        const double *col = x_runs_out + d;
        if (x_mean)
            x_mean[d] = gsl_stats_mean(col, dim, n_runs);
        if (x_sd)
            x_sd[d] = n_runs > 1 ? gsl_stats_sd(col, dim, n_runs) : FES_NAN;
    }
    return FES_OK;
}

/* ---- results ---- */

int fes_pso_get_best(const fes_pso *p, double *x_out, double *f_out)
{
    assert(p);
    if (p->state == STATE_UNSET || p->iter == 0)
        return FES_FAIL(FES_ESTATE);
    if (x_out)
        memcpy(x_out, p->pbest_x + p->gbest * p->dim, p->dim * sizeof *x_out);
    if (f_out)
        *f_out = p->pbest_f[p->gbest];
    return FES_OK;
}

size_t fes_pso_get_evals(const fes_pso *p)
{
    assert(p);
    return p->evals;
}

size_t fes_pso_get_iter(const fes_pso *p)
{
    assert(p);
    return p->iter;
}

size_t fes_pso_get_dim(const fes_pso *p)
{
    assert(p);
    return p->dim;
}

size_t fes_pso_get_n_particles(const fes_pso *p)
{
    assert(p);
    return p->n;
}
