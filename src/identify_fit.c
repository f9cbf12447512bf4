/*
 * identify_fit.c - the fit drivers: the options, the staged fatigue fit
 * (stage 1 on the fresh window, stage 2 LM from its estimates) and fes_fit,
 * which checks the problem and picks the plain or the staged fit (see
 * fes/identify.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#ifdef FES_HAVE_OPENMP
#include <omp.h>
#endif

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "identify_internal.h"

void fes_fit_options_init(fes_fit_options *o)
{
    o->variant = FES_PSO_CONSTRICTION;
    o->swarm = 10;
    o->iters = 100;
    o->runs = 10;
    o->seed = 1;
    o->refine_lm = 1;
    o->space = FES_FIT_SPACE_LOG;
    o->lm_max_iter = 200;
    o->n_threads = 0;
    o->fresh_ms = FES_FIT_FRESH_MS_DEFAULT;
    o->agree = FES_FIT_AGREE_DEFAULT;
    o->project = 1;
    o->stall = FES_FIT_STALL_DEFAULT;
    o->cancel = NULL;
}

void fes_fit_options_paper(fes_fit_options *o)
{
    fes_fit_options_init(o);
    o->variant = FES_PSO_PAPER;
    o->refine_lm = 0;
    o->space = FES_FIT_SPACE_LINEAR;
    o->agree = 0;
    o->project = 0;
    o->stall = 0;
}

const char *fes_fit_stop_name(int stop) { return stop == FES_FIT_STOP_AGREE ? "agree" : "all"; }

void fes_fit_result_release(fes_fit_result *res)
{
    if (!res)
        return;
    fes_free(res->runs);
    res->runs = NULL;
    res->nruns = 0;
}

/* A staged fatigue fit applies: fatigue and other quantities free, LM on. */
static int is_staged(const fes_ident *id, const fes_fit_options *o)
{
    int fat = 0, other = 0;
    for (size_t k = 0; k < id->nfree; k++) {
        if (is_fatigue(id->which[k]))
            fat = 1;
        else
            other = 1;
    }
    return fat && other && o->refine_lm && o->fresh_ms > 0;
}

/* Stage 1's problem: the fresh window of every recording, the non-fatigue
 * free quantities with their bounds, the same model, tie and step. */
static int fresh_problem(const fes_ident *id, double fresh_ms, fes_ident **out,
                         fes_error *err)
{
    fes_ident *f = *out = fes_ident_alloc();
    if (!f)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    f->model = id->model;
    f->r0_tie = id->r0_tie;
    f->dt_ms = id->dt_ms;
    f->observe = id->observe;
    f->nfree = 0;
    for (size_t k = 0; k < id->nfree; k++)
        if (!is_fatigue(id->which[k])) {
            f->which[f->nfree] = id->which[k];
            f->lb[f->nfree] = id->lb[k];
            f->ub[f->nfree] = id->ub[k];
            f->nfree++;
        }
    for (size_t r = 0; r < id->nrec; r++) {
        const record *rec = &id->rec[r];
        double t_end = (rec->tr->n ? rec->tr->t_ms[0] : rec->t_ms[0]) + fresh_ms;
        size_t n = 0;
        while (n < rec->n && rec->t_ms[n] < t_end)
            n++;
        if (n < 2)
            n = 2; /* n >= 2 holds for every record */
        int rc = fes_ident_add_record(f, rec->name, rec->tr, rec->t_ms, rec->force_n, n, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

/* Two stage-1 results closer than this fraction of every bound's width
 * start stage 2 at the same point. */
#define SAME_START 1e-6

static int fit_staged(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                      fes_error *err)
{
    const size_t p = id->nfree;
    fes_fit_options o1 = *o;
    o1.fresh_ms = 0.0;
    fes_fit_result r1;
    memset(&r1, 0, sizeof r1);
    fes_ident *f = NULL;
    int rc = fresh_problem(id, o->fresh_ms, &f, err);
    if (rc < 0) {
        fes_ident_free(f);
        return rc;
    }
    if (f->n_samples <= f->nfree) {
        rc = fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                           "%zu samples in the fresh window (%.9g ms) cannot determine %zu "
                           "parameters",
                           f->n_samples, o->fresh_ms, f->nfree);
        fes_ident_free(f);
        return rc;
    }
    rc = fes_ident_fit_plain(f, &o1, &r1, err);
    size_t nth = fes_ident_team_size(o->n_threads);
    fes_ident_ws **ws = NULL;
    size_t *lead = NULL, *todo = NULL, ntodo = 0;
    if (rc < 0)
        goto out;
    const size_t nruns = r1.nruns; /* stage 1 may have stopped early */
    res->nruns = nruns;
    res->stop = r1.stop;
    res->nfree = p;
    res->n_samples = id->n_samples;
    res->runs = fes_calloc(nruns, sizeof *res->runs);
    lead = fes_calloc(nruns, sizeof *lead);
    todo = fes_calloc(nruns, sizeof *todo);
    if (!res->runs || !lead || !todo) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    /* Stage 2 starts: stage 1's values, the model's fatigue values. */
    for (size_t r = 0; r < nruns; r++) {
        fes_fit_run *run = &res->runs[r];
        size_t j = 0;
        for (size_t k = 0; k < p; k++) {
            double v;
            if (is_fatigue(id->which[k])) {
                switch (id->which[k]) {
                case FES_IP_ALPHA_A: v = id->model.fatigue.alpha_A; break;
                case FES_IP_ALPHA_TAU1: v = id->model.fatigue.alpha_tau1; break;
                case FES_IP_ALPHA_KM: v = id->model.fatigue.alpha_Km; break;
                default: v = id->model.fatigue.tau_fat_ms; break;
                }
                v = v < id->lb[k] ? id->lb[k] : (v > id->ub[k] ? id->ub[k] : v);
            } else {
                v = r1.runs[r].x[j++];
            }
            run->x[k] = v;
        }
        run->G_pso = r1.runs[r].G_pso;
        run->evals = r1.runs[r].evals;
        run->lm_iters = r1.runs[r].lm_iters;
        lead[r] = r;
        for (size_t s = 0; s < r && lead[r] == r; s++) {
            if (lead[s] != s)
                continue;
            int same = 1;
            for (size_t k = 0; k < p && same; k++)
                same = fabs(run->x[k] - res->runs[s].x[k]) <= SAME_START * (id->ub[k] - id->lb[k]);
            if (same)
                lead[r] = s;
        }
        if (lead[r] == r)
            todo[ntodo++] = r;
    }
    if (nth > ntodo)
        nth = ntodo;
    ws = fes_calloc(nth, sizeof *ws);
    if (!ws) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    for (size_t t = 0; t < nth; t++)
        if (!(ws[t] = fes_ident_ws_alloc(id))) {
            rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
            goto out;
        }
    space sp;
    space_init(&sp, id, o->space);
    int oom = 0;
#ifdef FES_HAVE_OPENMP
#pragma omp parallel for num_threads((int)nth) schedule(dynamic, 1) reduction(| : oom)
#endif
    for (size_t i = 0; i < ntodo; i++) {
#ifdef FES_HAVE_OPENMP
        fes_ident_ws *w = ws[omp_get_thread_num()];
#else
        fes_ident_ws *w = ws[0];
#endif
        if (fes_canceled(o->cancel))
            continue; /* an OpenMP loop cannot break: the rest are skipped */
        fes_fit_run *run = &res->runs[todo[i]];
        double g;
        fes_ident_cost(run->x, w, &g);
        run->evals++;
        run->G = isfinite(g) ? g : FES_INF;
        int o_oom = 0;
        run->lm_iters +=
            fes_ident_lm_polish(w, &sp, o->lm_max_iter, o->cancel, run->x, &run->G, &run->evals,
                                &o_oom);
        oom |= o_oom;
    }
    if (oom) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    if (fes_canceled(o->cancel)) {
        rc = fes_ident_canceled(err);
        goto out;
    }
    for (size_t r = 0; r < nruns; r++)
        if (lead[r] != r) {
            const fes_fit_run *l = &res->runs[lead[r]];
            memcpy(res->runs[r].x, l->x, sizeof l->x);
            res->runs[r].G = l->G;
        }
    rc = fes_ident_finish(id, o, res, ws[0], err);
out:
    if (ws)
        for (size_t t = 0; t < nth; t++)
            fes_ident_ws_free(ws[t]);
    fes_free(ws);
    fes_free(lead);
    fes_free(todo);
    fes_fit_result_release(&r1);
    fes_ident_free(f);
    return rc;
}

int fes_fit(fes_ident *id, const fes_fit_options *o, fes_fit_result *res, fes_error *err)
{
    memset(res, 0, sizeof *res);
    fes_gsl_quiet();
    if (id->nrec == 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "no recording to fit");
    int mrc = fes_ident_check_motion(id, err);
    if (mrc < 0)
        return mrc;
    if (o->swarm < 1 || o->iters < 1 || o->runs < 1)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "swarm, iterations and runs must be >= 1");
    if (!(isfinite(o->fresh_ms) && o->fresh_ms >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "fresh window %.9g ms: must be finite and >= 0", o->fresh_ms);
    if (id->n_samples <= id->nfree)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%zu samples cannot determine %zu parameters", id->n_samples,
                             id->nfree);
    /* A pulse given as a current needs the model's recruitment curve: without
     * one every evaluation fails, and the fit would spend its whole budget
     * to end on "no finite simulation". */
    for (size_t r = 0; r < id->nrec; r++) {
        fes_error sub;
        fes_error_clear(&sub);
        int crc = fes_sim_check_train(&id->model, id->rec[r].tr, &sub);
        if (crc < 0)
            return fes_error_set(err, crc, id->rec[r].name, 0, "%s", sub.msg);
    }
    if (is_staged(id, o)) {
        int rc = fit_staged(id, o, res, err);
        res->staged = 1;
        return rc;
    }
    return fes_ident_fit_plain(id, o, res, err);
}
