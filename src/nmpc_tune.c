/*
 * nmpc_tune.c - the NMPC's weights by PSO (fes/tune.h, fes_tune_nmpc):
 * the particle is (log10 w_rate, log10 w_effort), its cost the PID
 * tuning's objective on the same closed loops.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/nmpc.h"
#include "fes/tune.h"
#include "fes_internal.h"

typedef struct nmpc_problem {
    const fes_params *p;
    const fes_ref *const *refs;
    size_t n_refs;
    fes_control_options ctl;
    double effort_weight;
    fes_control **c; /* one session per reference */
    size_t evals;
} nmpc_problem;

/* The loops with weights 10^x; their mean MSE, effort and cost. */
static int score_weights(nmpc_problem *q, const double *x, fes_tune_score *s, fes_error *err)
{
    q->ctl.w_rate = pow(10.0, x[0]);
    q->ctl.w_effort = pow(10.0, x[1]);
    double sum_mse = 0.0, sum_eff = 0.0;
    for (size_t r = 0; r < q->n_refs; r++) {
        fes_error sub;
        int rc = fes_control_set(q->c[r], q->p, q->refs[r], &q->ctl, &sub);
        if (rc < 0)
            return err ? fes_error_set(err, rc, NULL, 0, "reference %zu: %s", r + 1, sub.msg)
                       : rc;
        if ((rc = fes_control_run(q->c[r])) < 0)
            return rc;
        q->evals++;
        fes_control_metrics m;
        fes_control_get_metrics(q->c[r], &m);
        sum_mse += m.mse;
        sum_eff += m.alpha2_mean;
    }
    double inv = 1.0 / (double)q->n_refs;
    s->mse = sum_mse * inv;
    s->effort = sum_eff * inv;
    s->cost = s->mse + q->effort_weight * s->effort;
    return FES_OK;
}

/* A failed loop is a bad point, not an abort (as the PID's tuning). */
static int nmpc_cost(const double *x, void *ctx, double *f)
{
    fes_tune_score s;
    *f = score_weights(ctx, x, &s, NULL) < 0 || !isfinite(s.cost) ? FES_INF : s.cost;
    return FES_OK;
}

int fes_tune_nmpc(const fes_params *p, const fes_ref *const *refs, size_t n_refs,
                  const fes_control_options *ctl, const fes_tune_options *o, const double *lb,
                  const double *ub, fes_tune_nmpc_result *res, fes_error *err)
{
    static const double lb0[FES_TUNE_NMPC_DIM] = {FES_TUNE_NMPC_LOG_RATE_LO,
                                                  FES_TUNE_NMPC_LOG_EFFORT_LO};
    static const double ub0[FES_TUNE_NMPC_DIM] = {FES_TUNE_NMPC_LOG_RATE_HI,
                                                  FES_TUNE_NMPC_LOG_EFFORT_HI};
    fes_tune_options od;
    if (!o) {
        fes_tune_options_init(&od);
        o = &od;
    }
    lb = lb ? lb : lb0;
    ub = ub ? ub : ub0;
    memset(res, 0, sizeof *res);
    if (!p || !refs || n_refs == 0 || !ctl)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "tuning needs a muscle, references and a loop");
    for (int d = 0; d < FES_TUNE_NMPC_DIM; d++)
        if (!(isfinite(lb[d]) && isfinite(ub[d]) && lb[d] < ub[d] && ub[d] < 300))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "bounds of log10 %s: [%.9g, %.9g] must be finite, lo < hi",
                                 d ? "w_effort" : "w_rate", lb[d], ub[d]);
    if (!(isfinite(o->effort_weight) && o->effort_weight >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "effort weight %.9g N^2: must be finite and >= 0",
                             o->effort_weight);
    if (o->runs < 1 || o->swarm < 1)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "runs %zu, swarm %zu: must be >= 1", o->runs, o->swarm);
    nmpc_problem q;
    memset(&q, 0, sizeof q);
    q.p = p;
    q.refs = refs;
    q.n_refs = n_refs;
    q.ctl = *ctl;
    q.ctl.controller = FES_CONTROL_LAW_NMPC;
    q.effort_weight = o->effort_weight;
    fes_pso *pso = NULL;
    int rc = FES_OK;
    if (!(q.c = fes_calloc(n_refs, sizeof *q.c))) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto done;
    }
    for (size_t r = 0; r < n_refs; r++)
        if (!(q.c[r] = fes_control_alloc())) {
            rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
            goto done;
        }
    /* the loops as given (default weights) must be valid: errors name them */
    double x0[FES_TUNE_NMPC_DIM] = {log10(fmax(ctl->w_rate, 1e-300)),
                                    log10(fmax(ctl->w_effort, 1e-300))};
    fes_tune_score s0;
    if ((rc = score_weights(&q, x0, &s0, err)) < 0)
        goto done;
    fes_pso_options po = o->pso;
    po.n_threads = 1; /* one set of sessions */
    if (!(pso = fes_pso_alloc(o->swarm, FES_TUNE_NMPC_DIM))) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto done;
    }
    if ((rc = fes_pso_set(pso, nmpc_cost, &q, lb, ub, &po)) < 0) {
        rc = fes_error_set(err, rc, NULL, 0, "PSO options out of range");
        goto done;
    }
    q.evals = 0;
    double best_f = FES_INF, best_x[FES_TUNE_NMPC_DIM] = {lb[0], lb[1]};
    for (size_t i = 0; i < o->runs; i++) {
        double x[FES_TUNE_NMPC_DIM], f;
        if ((rc = fes_pso_reset(pso, (unsigned long)(o->pso.seed + i))) < 0)
            goto done;
        if (fes_pso_run(pso) == FES_ECANCELED) {
            rc = fes_error_set(err, FES_ECANCELED, NULL, 0, "the tuning was canceled");
            goto done;
        }
        fes_pso_get_best(pso, x, &f);
        if (f < best_f) {
            best_f = f;
            memcpy(best_x, x, sizeof x);
            res->best_run = i;
        }
    }
    res->n_runs = o->runs;
    size_t evals = q.evals;
    if ((rc = score_weights(&q, best_x, &res->score, err)) < 0)
        goto done;
    res->evals = evals;
    res->w_rate = pow(10.0, best_x[0]);
    res->w_effort = pow(10.0, best_x[1]);
    for (int d = 0; d < FES_TUNE_NMPC_DIM; d++) {
        double tol = 1e-9 * (ub[d] - lb[d]);
        res->on_bound[d] = best_x[d] - lb[d] <= tol || ub[d] - best_x[d] <= tol;
    }
    rc = FES_OK;
done:
    fes_pso_free(pso);
    if (q.c)
        for (size_t r = 0; r < n_refs; r++)
            fes_control_free(q.c[r]);
    fes_free(q.c);
    return rc;
}
