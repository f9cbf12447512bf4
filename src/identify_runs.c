/*
 * identify_runs.c - the independent runs of a fit on a team of threads: one
 * run is PSO with seed + r then LM; runs, not PSO iterations, are the unit
 * of parallel work.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#ifdef FES_HAVE_OPENMP
#include <omp.h>
#endif

#include "fes/identify.h"
#include "fes/pso.h"
#include "fes_internal.h"
#include "identify_internal.h"

/* PSO cost: s -> x -> G. The swarm evaluates its particles one after the
 * other, in index order, once per iteration (fes_pso with one thread), so
 * the k-th call of a run is particle k mod n, whose position lies at
 * base + (k mod n) dim. The context keeps each particle's best value as
 * fes_pso does (a strictly lower value replaces) and bounds the
 * evaluation there (fes_ident_cost_bounded): the run is the same, bit for
 * bit, for a fraction of the simulation. Should a call not be where that
 * order puts it, the bound is dropped for the rest of the run. */
typedef struct pso_ctx {
    fes_ident_ws *ws;
    const space *sp;
    size_t swarm, dim;
    double *best;      /* [swarm] each particle's best value so far */
    const double *base; /* position of particle 0 */
    size_t calls;
    int bounded;
} pso_ctx;

static void pso_ctx_reset(pso_ctx *c)
{
    for (size_t i = 0; i < c->swarm; i++)
        c->best[i] = FES_INF;
    c->base = NULL;
    c->calls = 0;
    c->bounded = 1;
}

static int pso_cost(const double *s, void *vctx, double *f)
{
    pso_ctx *c = vctx;
    double x[FES_IP_COUNT];
    s_to_x(c->sp, c->ws->id, s, x);
    const size_t i = c->calls++ % c->swarm;
    if (c->bounded) {
        if (!c->base)
            c->base = s;
        /* addresses, not pointer arithmetic: c->base + i dim might not
         * point into the swarm if the order were other */
        if ((uintptr_t)s != (uintptr_t)c->base + i * c->dim * sizeof *s)
            c->bounded = 0;
    }
    if (!c->bounded)
        return fes_ident_cost(x, c->ws, f);
    int rc = fes_ident_cost_bounded(x, c->ws, c->best[i], f);
    double v = isfinite(*f) ? *f : FES_INF;
    if (v < c->best[i])
        c->best[i] = v;
    return rc;
}

size_t fes_ident_team_size(size_t requested)
{
#ifdef FES_HAVE_OPENMP
    size_t n = requested ? requested : (size_t)omp_get_max_threads();
    return n ? n : 1;
#else
    (void)requested;
    return 1;
#endif
}

/* What one thread needs for whole runs: a swarm and a workspace. */
typedef struct worker {
    fes_pso *pso;
    fes_ident_ws *ws;
    pso_ctx ctx;
} worker;

/* One independent run r: PSO with seed + r, then LM. Returns < 0 if the
 * objective aborted, FES_ENOMEM if LM could not allocate. */
static int one_run(worker *w, const fes_ident *id, const space *sp, const fes_fit_options *o,
                   size_t r, fes_fit_run *run)
{
    fes_pso_reset(w->pso, o->seed + r);
    pso_ctx_reset(&w->ctx);
    int rc = fes_pso_run(w->pso);
    if (rc < 0)
        return rc;
    double s[FES_IP_COUNT], g;
    fes_pso_get_best(w->pso, s, &g);
    s_to_x(sp, id, s, run->x);
    run->G_pso = g;
    run->G = g;
    run->evals = fes_pso_get_evals(w->pso);
    int oom = 0;
    if (o->refine_lm && isfinite(g))
        run->lm_iters =
            fes_ident_lm_polish(w->ws, sp, o->lm_max_iter, run->x, &run->G, &run->evals, &oom);
    return oom ? FES_FAIL(FES_ENOMEM) : FES_OK;
}

int fes_ident_fit_plain(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                        fes_error *err)
{
    const size_t p = id->nfree;
    /* Independent runs are the unit of parallel work: no barrier inside a
     * run, so a busy core slows a fit down gracefully (a barrier per PSO
     * iteration made it ten times slower than serial on a loaded machine). */
    size_t nth = fes_ident_team_size(o->n_threads);
    if (nth > o->runs)
        nth = o->runs;
    space sp;
    space_init(&sp, id, o->space);
    int rc = FES_OK;
    worker *wk = fes_calloc(nth, sizeof *wk);
    res->runs = fes_calloc(o->runs, sizeof *res->runs);
    if (!wk || !res->runs) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    fes_pso_options po;
    fes_pso_options_init_variant(&po, o->variant);
    po.max_iter = o->iters;
    po.seed = o->seed;
    po.n_threads = 1;
    for (size_t t = 0; t < nth; t++) {
        wk[t].pso = fes_pso_alloc(o->swarm, p);
        wk[t].ws = fes_ident_ws_alloc(id);
        if (!wk[t].pso || !wk[t].ws) {
            rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
            goto out;
        }
        wk[t].ctx.ws = wk[t].ws;
        wk[t].ctx.sp = &sp;
        wk[t].ctx.swarm = o->swarm;
        wk[t].ctx.dim = p;
        if (!(wk[t].ctx.best = fes_calloc(o->swarm, sizeof *wk[t].ctx.best))) {
            rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
            goto out;
        }
        if ((rc = fes_pso_set(wk[t].pso, pso_cost, &wk[t].ctx, sp.lo, sp.hi, &po)) < 0) {
            fes_error_set(err, rc, NULL, 0, "invalid PSO settings");
            goto out;
        }
    }
    res->nruns = o->runs;
    res->nfree = p;
    res->n_samples = id->n_samples;
    int failed = 0;
#ifdef FES_HAVE_OPENMP
#pragma omp parallel for num_threads((int)nth) schedule(dynamic, 1) reduction(| : failed)
#endif
    for (size_t r = 0; r < o->runs; r++) {
#ifdef FES_HAVE_OPENMP
        worker *w = &wk[omp_get_thread_num()];
#else
        worker *w = &wk[0];
#endif
        int orc = one_run(w, id, &sp, o, r, &res->runs[r]);
        if (orc < 0)
            failed |= orc == FES_ENOMEM ? 2 : 1;
    }
    if (failed & 2) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    if (failed) {
        rc = fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0, "the objective failed");
        goto out;
    }
    rc = fes_ident_finish(id, o, res, wk[0].ws, err);
out:
    if (wk)
        for (size_t t = 0; t < nth; t++) {
            fes_ident_ws_free(wk[t].ws);
            fes_pso_free(wk[t].pso);
            fes_free(wk[t].ctx.best);
        }
    fes_free(wk);
    return rc;
}
