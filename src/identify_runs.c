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
    int vp;         /* variable projection: the swarm searches the nonlinear values */
    fes_ident_vp lin; /* the linear ones (A, a free offset) */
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

static int is_linear(const fes_ident_vp *lin, size_t k) { return k == lin->ka || k == lin->kc; }

/* The full s of a projected swarm's point (the linear coordinates left at
 * their lower bounds: fes_ident_cost_projected replaces them). */
static void s_expand(const pso_ctx *c, const double *sr, double *s)
{
    for (size_t k = 0, j = 0; k < c->sp->n; k++)
        s[k] = is_linear(&c->lin, k) ? c->sp->lo[k] : sr[j++];
}

static int pso_cost(const double *s, void *vctx, double *f)
{
    pso_ctx *c = vctx;
    double x[FES_IP_COUNT];
    if (c->vp) {
        /* No early stop here: the best A needs every sample. */
        double sf[FES_IP_COUNT];
        s_expand(c, s, sf);
        s_to_x(c->sp, c->ws->id, sf, x);
        return fes_ident_cost_projected(x, c->ws, &c->lin, f);
    }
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
    size_t stall; /* fes_fit_options.stall, at most iters; 0 unless projected */
    double *hist; /* [stall + 1] the swarm's best G of the last iterations */
} worker;

/* Run r lies beyond where the runs stopped (*stop_m is 0 until then). */
static int dropped(const size_t *stop_m, size_t r)
{
    size_t m;
#ifdef FES_HAVE_OPENMP
#pragma omp atomic read
#endif
    m = *stop_m;
    return m != 0 && r >= m;
}

/* One independent run r: PSO with seed + r, then LM. Returns < 0 if the
 * objective aborted, FES_ENOMEM if LM could not allocate, FES_ECANCELED
 * once o->cancel is set. */
static int one_run(worker *w, const fes_ident *id, const space *sp, const fes_fit_options *o,
                   size_t r, fes_fit_run *run, const size_t *stop_m)
{
    fes_pso_reset(w->pso, o->seed + r);
    pso_ctx_reset(&w->ctx);
    int rc;
    /* A projected swarm lands every evaluation on its best A, and once its
     * best stalls LM does the rest faster than more iterations would. */
    const size_t K = w->stall;
    size_t it = 0;
    while ((rc = fes_pso_iterate(w->pso)) == FES_CONTINUE) {
        if (dropped(stop_m, r))
            return FES_OK; /* its result will not be read */
        if (K) {
            double bs[FES_IP_COUNT], bg;
            fes_pso_get_best(w->pso, bs, &bg);
            w->hist[it % (K + 1)] = bg;
            if (it >= K && isfinite(bg) &&
                !(w->hist[(it - K) % (K + 1)] - bg > FES_FIT_STALL_TOL * bg))
                break;
            it++;
        }
    }
    if (rc == FES_CONTINUE)
        rc = FES_OK;
    if (rc < 0)
        return rc;
    double s[FES_IP_COUNT], g;
    fes_pso_get_best(w->pso, s, &g);
    run->evals = fes_pso_get_evals(w->pso);
    if (w->ctx.vp) {
        double sf[FES_IP_COUNT];
        s_expand(&w->ctx, s, sf);
        s_to_x(sp, id, sf, run->x);
        double g2;
        fes_ident_cost_projected(run->x, w->ws, &w->ctx.lin, &g2); /* the best's A */
        run->evals++;
    } else {
        s_to_x(sp, id, s, run->x);
    }
    run->G_pso = g;
    run->G = g;
    int oom = 0;
    if (o->refine_lm && isfinite(g))
        run->lm_iters =
            fes_ident_lm_polish(w->ws, sp, o->lm_max_iter, o->cancel, run->x, &run->G,
                                &run->evals, &oom);
    if (fes_canceled(o->cancel))
        return FES_FAIL(FES_ECANCELED);
    return oom ? FES_FAIL(FES_ENOMEM) : FES_OK;
}

/* Two runs end on the same point: G within 1e-9 relative, every free
 * value within 1e-6 of its bounds' width. */
static int same_point(const fes_ident *id, const fes_fit_run *a, const fes_fit_run *b)
{
    if (!(fabs(a->G - b->G) <= 1e-9 * fabs(b->G)))
        return 0;
    for (size_t k = 0; k < id->nfree; k++)
        if (!(fabs(a->x[k] - b->x[k]) <= 1e-6 * (id->ub[k] - id->lb[k])))
            return 0;
    return 1;
}

/* Among runs 0 .. m-1, at least `agree` end on the best of them. */
static int runs_agree(const fes_ident *id, const fes_fit_run *runs, size_t m, size_t agree)
{
    size_t best = 0;
    for (size_t r = 1; r < m; r++)
        if (runs[r].G < runs[best].G)
            best = r;
    if (!isfinite(runs[best].G))
        return 0;
    size_t n = 0;
    for (size_t r = 0; r < m; r++)
        if (same_point(id, &runs[r], &runs[best]))
            n++;
    return n >= agree;
}

int fes_ident_canceled(fes_error *err)
{
    return fes_error_set(err, FES_FAIL(FES_ECANCELED), NULL, 0, "the fit was canceled");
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
    /* Variable projection, with LM only: without it a run is the swarm's
     * literal search over every free value (the paper's method). */
    fes_ident_vp lin = {p, p};
    const int vp = o->project && o->refine_lm && fes_ident_projectable(id, &lin);
    if (!vp)
        lin.ka = lin.kc = p;
    size_t dim = 0;
    double plo[FES_IP_COUNT], phi[FES_IP_COUNT];
    for (size_t k = 0, j = 0; k < p; k++)
        if (!is_linear(&lin, k)) {
            dim++;
            plo[j] = sp.lo[k];
            phi[j++] = sp.hi[k];
        }
    int rc = FES_OK;
    int *failed = NULL; /* per run: 0 not done, -1 done, 1 objective failed, 2 no memory,
                           4 canceled */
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
    po.cancel = o->cancel;
    for (size_t t = 0; t < nth; t++) {
        wk[t].pso = fes_pso_alloc(o->swarm, dim);
        wk[t].ws = fes_ident_ws_alloc(id);
        if (!wk[t].pso || !wk[t].ws) {
            rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
            goto out;
        }
        wk[t].ctx.ws = wk[t].ws;
        wk[t].ctx.sp = &sp;
        wk[t].ctx.swarm = o->swarm;
        wk[t].ctx.dim = dim;
        wk[t].ctx.vp = vp;
        wk[t].ctx.lin = lin;
        wk[t].stall = vp ? (o->stall < o->iters ? o->stall : o->iters) : 0;
        if (!(wk[t].ctx.best = fes_calloc(o->swarm, sizeof *wk[t].ctx.best)) ||
            !(wk[t].hist = fes_calloc(wk[t].stall + 1, sizeof *wk[t].hist))) {
            rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
            goto out;
        }
        if ((rc = fes_pso_set(wk[t].pso, pso_cost, &wk[t].ctx, plo, phi, &po)) < 0) {
            fes_error_set(err, rc, NULL, 0, "invalid PSO settings");
            goto out;
        }
    }
    res->nfree = p;
    res->n_samples = id->n_samples;
    /* Runs start in index order and finish in any; the stop test looks at
     * the completed prefix 0 .. m-1 only, so where it stops and what it
     * keeps do not depend on the number of threads. */
    const size_t agree = o->refine_lm ? o->agree : 0;
    size_t next = 0, prefix = 0, stop_m = 0;
    if (!(failed = fes_calloc(o->runs, sizeof *failed))) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
#ifdef FES_HAVE_OPENMP
#pragma omp parallel num_threads((int)nth)
#endif
    {
#ifdef FES_HAVE_OPENMP
        worker *w = &wk[omp_get_thread_num()];
#else
        worker *w = &wk[0];
#endif
        for (;;) {
            size_t r = 0;
            int go;
#ifdef FES_HAVE_OPENMP
#pragma omp critical(fes_fit_runs)
#endif
            {
                go = next < o->runs && stop_m == 0 && !fes_canceled(o->cancel);
                if (go)
                    r = next++;
            }
            if (!go)
                break;
            int orc = one_run(w, id, &sp, o, r, &res->runs[r], &stop_m);
#ifdef FES_HAVE_OPENMP
#pragma omp critical(fes_fit_runs)
#endif
            {
                failed[r] = orc >= 0 ? -1 : orc == FES_ENOMEM ? 2 : orc == FES_ECANCELED ? 4 : 1;
                while (prefix < o->runs && failed[prefix] != 0) {
                    prefix++;
                    if (stop_m == 0 && agree > 0 && runs_agree(id, res->runs, prefix, agree)) {
#ifdef FES_HAVE_OPENMP
#pragma omp atomic write
#endif
                        stop_m = prefix;
                    }
                }
            }
        }
    }
    /* A run not started when the flag was set is left 0 in failed: the
     * flag, not the runs, says the fit was canceled. */
    if (fes_canceled(o->cancel)) {
        rc = fes_ident_canceled(err);
        goto out;
    }
    res->nruns = stop_m ? stop_m : o->runs;
    res->stop = stop_m ? FES_FIT_STOP_AGREE : FES_FIT_STOP_ALL;
    int fail = 0;
    for (size_t r = 0; r < res->nruns; r++)
        fail |= failed[r] > 0 ? failed[r] : 0;
    if (fail & 2) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    if (fail) {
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
            fes_free(wk[t].hist);
        }
    fes_free(wk);
    fes_free(failed);
    return rc;
}
