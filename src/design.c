/*
 * design.c - D-optimal experiment design: the set of identification trains
 * whose Fisher information (fim.c) has the largest determinant within a
 * budget of train time (see fes/design.h, docs/design.md).
 *
 * Each candidate train is its own recording, so a plan's information is
 * the sum of its trains' and a candidate's is computed once: the search
 * itself is arithmetic on p x p matrices. Greedy addition is the classical
 * start for D-optimal designs (its log det is submodular in the trains);
 * Fedorov's exchange then swaps a chosen train for a candidate while that
 * raises the determinant, and the refinement moves each train's interval
 * and duration off the grid in 1 ms steps (a simulation each).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/design.h"
#include "fes/sim.h"
#include "fes_internal.h"

#define P_MAX FES_IP_COUNT

void fes_design_options_init(fes_design_options *o)
{
    memset(o, 0, sizeof *o);
    o->budget_ms = 0.0;
    o->noise_sd_n = FES_FIM_SD_DEFAULT_N;
    o->rest_ms = 2000.0;
    o->tail_ms = 500.0;
    o->ipi_min_ms = FES_DESIGN_IPI_LO_MS;
    o->doublets = 1;
    o->force_max_n = FES_INF;
    o->fatigue_max = 0.1;
    o->refine = 1;
}

int fes_spec_train_ms(const char *spec, fes_train_loader_fn load, void *ctx, double *train_ms,
                      fes_error *err)
{
    fes_train_lazy *lz = fes_train_lazy_alloc();
    if (!lz)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    int rc = fes_train_lazy_parse(lz, spec, load, ctx, err);
    if (rc < 0) {
        fes_train_lazy_free(lz);
        return rc;
    }
    double lo = FES_INF, hi = -FES_INF;
    for (size_t j = 0; j < lz->nparts; j++) {
        const fes_train_part *pt = &lz->part[j];
        double a, b;
        if (pt->periodic) {
            a = pt->t0_ms;
            b = pt->t0_ms + pt->lim_ms;
        } else {
            if (pt->n == 0)
                continue;
            a = lz->pulses->t_ms[pt->i0];
            b = pt->last_ms;
        }
        lo = a < lo ? a : lo;
        hi = b > hi ? b : hi;
    }
    *train_ms = hi > lo ? hi - lo : 0.0;
    fes_train_lazy_free(lz);
    return FES_OK;
}

/* ---- small dense algebra ---- */

/* log det of the p x p symmetric a + ridge I by Cholesky; -inf when it is
 * not positive definite. */
static double logdet(const double *a, size_t p, double ridge)
{
    double l[P_MAX * P_MAX];
    double ld = 0.0;
    for (size_t i = 0; i < p; i++) {
        for (size_t j = 0; j <= i; j++) {
            double s = a[i * p + j] + (i == j ? ridge : 0.0);
            for (size_t k = 0; k < j; k++)
                s -= l[i * p + k] * l[j * p + k];
            if (i == j) {
                if (!(s > 0))
                    return -FES_INF;
                l[i * p + i] = sqrt(s);
                ld += log(s);
            } else {
                l[i * p + j] = s / l[j * p + j];
            }
        }
    }
    return ld;
}

/* out = a + sign b */
static void madd(double *out, const double *a, const double *b, double sign, size_t p)
{
    for (size_t k = 0; k < p * p; k++)
        out[k] = a[k] + sign * b[k];
}

/* ---- candidates ---- */

typedef struct cand {
    double ipi, dur, width;
    int doublet;
    int out; /* left out of the search (it breaks the fatigue limit) */
    double peak;
    double loss; /* predicted loss of A of the train alone (fatigue models) */
    double *M;
} cand;

static void cand_spec(const cand *c, double tail_ms, char *out, size_t n)
{
    char w[32] = "";
    if (isfinite(c->width))
        snprintf(w, sizeof w, ":w%.10g", c->width);
    snprintf(out, n, "%s%.10g:%.10g%s,rest:%.10g", c->doublet ? "vft" : "cft", c->ipi, c->dur, w,
             tail_ms);
}

typedef struct search {
    const fes_fim_setup *s;
    const fes_design_options *o;
    size_t p;
    double ridge;
    double base[P_MAX * P_MAX]; /* the given information */
    cand *c;
    size_t nc;
    size_t evals;
    /* the plan: indices into c, or extra candidates of the refinement */
    cand plan[FES_DESIGN_MAX_TRAINS];
    size_t n;
    double used; /* [ms] */
    double M[P_MAX * P_MAX];
} search;

static int cand_eval(search *S, cand *c, fes_error *err)
{
    char spec[96];
    cand_spec(c, S->o->tail_ms, spec, sizeof spec);
    fes_train *tr = fes_train_alloc();
    if (!tr)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    int rc = fes_train_parse(tr, spec, NULL, NULL, err);
    if (rc >= 0) {
        memset(c->M, 0, S->p * S->p * sizeof *c->M);
        rc = fes_fim_add_train(S->s, tr, c->M, &c->peak, err);
    }
    S->evals++;
    fes_train_free(tr);
    return rc;
}

static int plan_fatigue(search *S, const cand *const *tr, size_t n, double *loss, fes_error *err);

/* The candidates within the limits, on the grid: intervals every 5 ms,
 * durations every 100 ms (200 on a width model, whose widths multiply the
 * count by 5), widths every 100 us. */
static int make_candidates(search *S, fes_error *err)
{
    const fes_design_options *o = S->o;
    const int width = S->s->model.has_width;
    const double dstep = width ? 200.0 : 100.0;
    size_t cap = 19 * 19 * 2 * (width ? 5 : 1), k = 0;
    S->c = fes_calloc(cap, sizeof *S->c);
    if (!S->c)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    for (double ipi = FES_DESIGN_IPI_LO_MS; ipi <= FES_DESIGN_IPI_HI_MS; ipi += 5.0) {
        /* the least interval itself is a candidate when it is off the grid */
        double iv = ipi;
        if (iv < o->ipi_min_ms) {
            if (ipi + 5.0 <= o->ipi_min_ms || o->ipi_min_ms > FES_DESIGN_IPI_HI_MS)
                continue;
            iv = o->ipi_min_ms;
        }
        for (double dur = FES_DESIGN_DUR_LO_MS; dur <= FES_DESIGN_DUR_HI_MS; dur += dstep) {
            if (dur > o->budget_ms)
                continue;
            for (int db = 0; db <= (o->doublets ? 1 : 0); db++)
                for (double w = FES_DESIGN_WIDTH_LO_US; w <= FES_DESIGN_WIDTH_HI_US; w += 100.0) {
                    if (k == cap)
                        break;
                    cand *c = &S->c[k];
                    c->ipi = iv;
                    c->dur = dur;
                    c->doublet = db;
                    c->width = width ? w : FES_NAN;
                    if (!(c->M = fes_malloc(S->p * S->p * sizeof *c->M)))
                        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0,
                                             "out of memory");
                    int rc = cand_eval(S, c, err);
                    if (rc < 0)
                        return rc;
                    const cand *one = c;
                    if (S->s->model.has_fatigue &&
                        (rc = plan_fatigue(S, &one, 1, &c->loss, err)) < 0)
                        return rc;
                    k++;
                    if (!(c->peak <= o->force_max_n)) {
                        fes_free(c->M);
                        c->M = NULL;
                        k--;
                    }
                    if (!width)
                        break;
                }
        }
    }
    S->nc = k;
    return FES_OK;
}

/* ---- fatigue over the plan ---- */

/* The predicted loss of A (fraction of its rest value) over the trains
 * played one after another, o->rest_ms apart; 0 without a fatigue model. */
static int plan_fatigue(search *S, const cand *const *tr, size_t n, double *loss, fes_error *err)
{
    *loss = 0.0;
    if (!S->s->model.has_fatigue || n == 0)
        return FES_OK;
    char spec[96];
    fes_train *all = fes_train_alloc();
    if (!all)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    int rc = FES_OK;
    for (size_t i = 0; i < n && rc >= 0; i++) {
        cand_spec(tr[i], S->o->tail_ms, spec, sizeof spec);
        rc = fes_train_parse(all, spec, NULL, NULL, err);
        if (rc >= 0 && i + 1 < n && S->o->rest_ms > 0)
            rc = fes_train_add_rest(all, S->o->rest_ms, err);
    }
    fes_run r;
    if (rc >= 0)
        rc = fes_run_init(&r, &S->s->model, all, S->s->dt_max_ms, 10.0, FES_NAN, err);
    double amin = S->s->model.A;
    fes_sample smp;
    while (rc >= 0 && (rc = fes_run_next(&r, &smp)) == FES_CONTINUE)
        amin = smp.A < amin ? smp.A : amin;
    if (rc < 0 && err->msg[0] == '\0')
        fes_error_set(err, rc, NULL, 0, "the plan's fatigue could not be simulated");
    S->evals++;
    fes_train_free(all);
    *loss = 1.0 - amin / S->s->model.A;
    return rc < 0 ? rc : FES_OK;
}

/* The plan with train k (of S->plan, or k = n for none) replaced by c (or
 * c = NULL for none) keeps the fatigue limit. */
static int fatigue_ok(search *S, size_t k, const cand *c, int *ok, fes_error *err)
{
    *ok = 1;
    if (!S->s->model.has_fatigue)
        return FES_OK;
    const cand *tr[FES_DESIGN_MAX_TRAINS + 1];
    size_t n = 0;
    /* in the plan's order, c in train k's place (the order changes the
     * recovery between trains) */
    for (size_t i = 0; i < S->n; i++)
        if (i != k)
            tr[n++] = &S->plan[i];
        else if (c)
            tr[n++] = c;
    if (c && k >= S->n)
        tr[n++] = c;
    double loss;
    int rc = plan_fatigue(S, tr, n, &loss, err);
    *ok = rc >= 0 && loss <= S->o->fatigue_max;
    return rc;
}

/* ---- the plan ---- */

static void plan_sum(search *S)
{
    memcpy(S->M, S->base, S->p * S->p * sizeof *S->M);
    S->used = 0.0;
    for (size_t i = 0; i < S->n; i++) {
        madd(S->M, S->M, S->plan[i].M, 1.0, S->p);
        S->used += S->plan[i].dur;
    }
}

static double plan_value(const search *S) { return logdet(S->M, S->p, S->ridge); }

/* Greedy additions while a candidate fits the budget and raises log det:
 * by the gain itself (per = 0), the gain per ms of train time (1) or, on a
 * fatigue model, per unit of the fatigue the train causes alone (2). */
static int greedy(search *S, int per, fes_error *err)
{
    double tmp[P_MAX * P_MAX];
    while (S->n < FES_DESIGN_MAX_TRAINS) {
        const double now = plan_value(S);
        size_t best = S->nc;
        double bscore = 0.0;
        int rc, ok;
        /* with fatigue, the best few are tried in turn */
        for (int tries = 0; tries < 8; tries++) {
            best = S->nc;
            bscore = 0.0;
            for (size_t j = 0; j < S->nc; j++) {
                const cand *c = &S->c[j];
                if (c->out || S->used + c->dur > S->o->budget_ms + 1e-9)
                    continue;
                madd(tmp, S->M, c->M, 1.0, S->p);
                double g = logdet(tmp, S->p, S->ridge) - now;
                if (!(g > 1e-9))
                    continue;
                double sc = per == 1 ? g / c->dur : per == 2 ? g / (c->loss + 1e-4) : g;
                if (sc > bscore) {
                    bscore = sc;
                    best = j;
                }
            }
            if (best == S->nc)
                return FES_OK;
            if ((rc = fatigue_ok(S, S->n, &S->c[best], &ok, err)) < 0)
                return rc;
            if (ok)
                break;
            /* never again in this search: the plan only grows more tired */
            S->c[best].out = 1;
            best = S->nc;
        }
        if (best == S->nc)
            return FES_OK;
        S->plan[S->n] = S->c[best];
        S->n++;
        plan_sum(S);
    }
    return FES_OK;
}

/* Fedorov's exchange: swap a chosen train for the candidate that raises
 * log det most, while one does (then fill the budget again). */
static int exchange(search *S, fes_error *err)
{
    double without[P_MAX * P_MAX], tmp[P_MAX * P_MAX];
    for (int round = 0; round < 64; round++) {
        const double now = plan_value(S);
        size_t bi = 0, bj = S->nc;
        double bval = now + 1e-9;
        for (size_t i = 0; i < S->n; i++) {
            madd(without, S->M, S->plan[i].M, -1.0, S->p);
            for (size_t j = 0; j < S->nc; j++) {
                const cand *c = &S->c[j];
                if (c->out || S->used - S->plan[i].dur + c->dur > S->o->budget_ms + 1e-9)
                    continue;
                madd(tmp, without, c->M, 1.0, S->p);
                double v = logdet(tmp, S->p, S->ridge);
                if (v > bval) {
                    bval = v;
                    bi = i;
                    bj = j;
                }
            }
        }
        if (bj == S->nc)
            break;
        int ok, rc;
        if ((rc = fatigue_ok(S, bi, &S->c[bj], &ok, err)) < 0)
            return rc;
        if (!ok) {
            S->c[bj].out = 1;
            continue;
        }
        S->plan[bi] = S->c[bj];
        plan_sum(S);
        int rc2 = greedy(S, 0, err);
        if (rc2 < 0)
            return rc2;
    }
    return FES_OK;
}

/* Refinement: each train's interval, duration (and width) in shrinking
 * steps, a step kept while log det grows. The plan's trains then own
 * their matrices (S->own). */
static int refine(search *S, double *own, fes_error *err)
{
    const fes_design_options *o = S->o;
    for (size_t i = 0; i < S->n; i++) {
        memcpy(own + i * S->p * S->p, S->plan[i].M, S->p * S->p * sizeof *own);
        S->plan[i].M = own + i * S->p * S->p;
    }
    double Mtry[P_MAX * P_MAX];
    cand t;
    t.M = Mtry;
    const double ipi_lo =
        o->ipi_min_ms > FES_DESIGN_IPI_LO_MS ? o->ipi_min_ms : FES_DESIGN_IPI_LO_MS;
    static const double steps[] = {4.0, 1.0};
    for (int pass = 0; pass < 3; pass++) {
        int moved = 0;
        for (size_t i = 0; i < S->n; i++)
            for (size_t si = 0; si < sizeof steps / sizeof steps[0]; si++)
                for (int what = 0; what < 3; what++) {
                    if (what == 2 && !S->s->model.has_width)
                        continue;
                    const double st = what == 0 ? steps[si] : what == 1 ? 10.0 * steps[si]
                                                                        : 5.0 * steps[si];
                    for (int sign = -1; sign <= 1; sign += 2) {
                        for (int go = 0; go < 50; go++) {
                            t = S->plan[i];
                            t.M = Mtry;
                            double *x = what == 0 ? &t.ipi : what == 1 ? &t.dur : &t.width;
                            *x += sign * st;
                            if (t.ipi < ipi_lo - 1e-9 || t.ipi > FES_DESIGN_IPI_HI_MS + 1e-9 ||
                                t.dur < FES_DESIGN_DUR_LO_MS - 1e-9 ||
                                t.dur > FES_DESIGN_DUR_HI_MS + 1e-9 ||
                                S->used - S->plan[i].dur + t.dur > o->budget_ms + 1e-9)
                                break;
                            if (what == 2 && (t.width < FES_DESIGN_WIDTH_LO_US - 1e-9 ||
                                              t.width > FES_DESIGN_WIDTH_HI_US + 1e-9))
                                break;
                            int rc = cand_eval(S, &t, err);
                            if (rc < 0)
                                return rc;
                            if (!(t.peak <= o->force_max_n))
                                break;
                            double tmp[P_MAX * P_MAX];
                            madd(tmp, S->M, S->plan[i].M, -1.0, S->p);
                            madd(tmp, tmp, t.M, 1.0, S->p);
                            if (!(logdet(tmp, S->p, S->ridge) > plan_value(S) + 1e-9))
                                break;
                            int ok;
                            if ((rc = fatigue_ok(S, i, &t, &ok, err)) < 0)
                                return rc;
                            if (!ok)
                                break;
                            double *keep = S->plan[i].M;
                            memcpy(keep, Mtry, S->p * S->p * sizeof *keep);
                            t.M = keep;
                            S->plan[i] = t;
                            plan_sum(S);
                            moved = 1;
                        }
                    }
                }
        if (!moved)
            break;
    }
    return FES_OK;
}

/* The plan's order for the table: longer trains first, then by interval,
 * doublet and width (a fatigue plan keeps the order its limit was checked
 * in). */
static int cand_order(const void *pa, const void *pb)
{
    const cand *a = pa, *b = pb;
    if (a->dur != b->dur)
        return a->dur > b->dur ? -1 : 1;
    if (a->ipi != b->ipi)
        return a->ipi < b->ipi ? -1 : 1;
    if (a->doublet != b->doublet)
        return a->doublet > b->doublet ? -1 : 1;
    if (isfinite(a->width) && a->width != b->width)
        return a->width < b->width ? -1 : 1;
    return 0;
}

static void search_release(search *S)
{
    for (size_t j = 0; S->c && j < S->nc; j++)
        fes_free(S->c[j].M);
    fes_free(S->c);
    S->c = NULL;
}

static int check_options(const fes_design_options *o, fes_error *err)
{
    if (!(o->budget_ms >= FES_DESIGN_DUR_LO_MS) || !isfinite(o->budget_ms))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "budget %.9g ms: must be finite and at least the shortest train "
                             "(%g ms)",
                             o->budget_ms, FES_DESIGN_DUR_LO_MS);
    if (!(o->noise_sd_n > 0) || !isfinite(o->noise_sd_n))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "noise %.9g N: must be finite and > 0", o->noise_sd_n);
    if (!(o->rest_ms >= 0) || !isfinite(o->rest_ms))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "rest %.9g ms: must be finite and >= 0", o->rest_ms);
    if (!(o->tail_ms > 0) || !isfinite(o->tail_ms))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "relaxation %.9g ms: must be finite and > 0", o->tail_ms);
    if (!(o->ipi_min_ms > 0) || !(o->ipi_min_ms <= FES_DESIGN_IPI_HI_MS))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "least interval %.9g ms: must be > 0 and at most %g ms (the "
                             "candidates' longest)",
                             o->ipi_min_ms, FES_DESIGN_IPI_HI_MS);
    if (!(o->force_max_n > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "force limit %.9g N: must be > 0", o->force_max_n);
    if (!(o->fatigue_max > 0 && o->fatigue_max < 1))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "fatigue limit %.9g: must be a fraction between 0 and 1 "
                             "(exclusive)",
                             o->fatigue_max);
    return FES_OK;
}

int fes_design_run(const fes_fim_setup *s, const fes_design_options *o, const double *M_given,
                   fes_design_result *res, fes_error *err)
{
    memset(res, 0, sizeof *res);
    int rc = check_options(o, err);
    if (rc < 0)
        return rc;
    search S;
    memset(&S, 0, sizeof S);
    S.s = s;
    S.o = o;
    S.p = s->nfree;
    const size_t pp = S.p * S.p;
    if (M_given)
        memcpy(S.base, M_given, pp * sizeof *S.base);
    double *own = fes_malloc(FES_DESIGN_MAX_TRAINS * pp * sizeof *own);
    res->M = fes_malloc(pp * sizeof *res->M);
    if (!own || !res->M) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    if ((rc = make_candidates(&S, err)) < 0)
        goto out;
    if (S.nc == 0) {
        rc = fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                           "no candidate train within the limits (the force limit %.9g N is "
                           "below every candidate's peak?)",
                           o->force_max_n);
        goto out;
    }
    /* a ridge far below any information a train carries, so that the
     * first additions compare finite numbers */
    double tr = 0.0;
    for (size_t j = 0; j < S.nc; j++)
        for (size_t a = 0; a < S.p; a++)
            tr += S.c[j].M[a * S.p + a];
    S.ridge = 1e-9 * tr / (double)(S.nc * S.p);
    /* both greedy orders, then exchanges from each; the better plan wins */
    cand best[FES_DESIGN_MAX_TRAINS];
    size_t nbest = 0;
    double vbest = -FES_INF;
    for (int per = 0; per <= (s->model.has_fatigue ? 2 : 1); per++) {
        for (size_t j = 0; j < S.nc; j++)
            S.c[j].out = 0;
        S.n = 0;
        plan_sum(&S);
        if ((rc = greedy(&S, per, err)) < 0 || (rc = exchange(&S, err)) < 0)
            goto out;
        double v = plan_value(&S);
        if (S.n > 0 && v > vbest) {
            vbest = v;
            nbest = S.n;
            memcpy(best, S.plan, S.n * sizeof *best);
        }
    }
    if (nbest == 0) {
        rc = fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                           "no train fits the limits (fatigue limit %.9g, budget %.9g ms)",
                           o->fatigue_max, o->budget_ms);
        goto out;
    }
    S.n = nbest;
    memcpy(S.plan, best, nbest * sizeof *best);
    plan_sum(&S);
    if (o->refine && (rc = refine(&S, own, err)) < 0)
        goto out;
    if (!s->model.has_fatigue)
        qsort(S.plan, S.n, sizeof *S.plan, cand_order);
    memcpy(res->M, S.M, pp * sizeof *res->M);
    if ((rc = fes_fim_stats_compute(s, res->M, o->noise_sd_n, &res->stats, err)) < 0)
        goto out;
    res->ntrains = S.n;
    res->train_ms = S.used;
    const cand *tr_list[FES_DESIGN_MAX_TRAINS];
    for (size_t i = 0; i < S.n; i++) {
        fes_design_train *t = &res->train[i];
        const cand *c = &S.plan[i];
        tr_list[i] = c;
        cand_spec(c, o->tail_ms, t->spec, sizeof t->spec);
        t->ipi_ms = c->ipi;
        t->dur_ms = c->dur;
        t->width_us = c->width;
        t->doublet = c->doublet;
        t->peak_n = c->peak;
        /* what the train adds: the plan against the plan without it */
        double tmp[P_MAX * P_MAX];
        madd(tmp, S.M, c->M, -1.0, S.p);
        t->info_gain = (logdet(S.M, S.p, 0.0) - logdet(tmp, S.p, 0.0)) / (double)S.p;
    }
    if ((rc = plan_fatigue(&S, tr_list, S.n, &res->fatigue_loss, err)) < 0)
        goto out;
    res->candidates = S.nc;
    res->evaluations = S.evals;
out:
    search_release(&S);
    fes_free(own);
    if (rc < 0) {
        fes_free(res->M);
        res->M = NULL;
    }
    return rc;
}

void fes_design_result_release(fes_design_result *res)
{
    if (!res)
        return;
    fes_free(res->M);
    res->M = NULL;
    res->ntrains = 0;
}

int fes_design_specs_info(const fes_fim_setup *s, const char *const *specs, size_t n,
                          fes_train_loader_fn load, void *ctx, double *M, double *peak_n,
                          double *train_ms, size_t *failed, fes_error *err)
{
    const size_t p = s->nfree;
    memset(M, 0, p * p * sizeof *M);
    double peak = 0.0, total = 0.0;
    for (size_t i = 0; i < n; i++) {
        fes_train *tr = fes_train_alloc();
        if (!tr)
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        double pk = 0.0, ms = 0.0;
        int rc = fes_train_parse(tr, specs[i], load, ctx, err);
        if (rc >= 0)
            rc = fes_fim_add_train(s, tr, M, &pk, err);
        if (rc >= 0)
            rc = fes_spec_train_ms(specs[i], load, ctx, &ms, err);
        fes_train_free(tr);
        if (rc < 0) {
            if (failed)
                *failed = i;
            return rc;
        }
        peak = pk > peak ? pk : peak;
        total += ms;
    }
    if (peak_n)
        *peak_n = peak;
    if (train_ms)
        *train_ms = total;
    return FES_OK;
}
