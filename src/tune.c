/*
 * tune.c - PSO tuning of the per-pulse PID gains on closed-loop scenarios,
 * and the FOPDT + SIMC / Ziegler-Nichols baseline (see fes/tune.h).
 *
 * Ben Hmed et al., section 3.3 and Fig. 1 (PSO on the MSE of Eq. 10);
 * Skogestad (2003) for SIMC; Ziegler & Nichols (1942) for the reaction-curve
 * rules; Smith's two-point FOPDT fit as in Seborg, Edgar & Mellichamp.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_multimin.h>

#ifdef FES_HAVE_OPENMP
#include <omp.h>
#endif

#include "fes/sim.h"
#include "fes/tune.h"
#include "fes_internal.h"

/* One evaluating thread's workspace: a session per reference. */
typedef struct worker {
    const fes_tune *t;
    fes_control **ctl; /* n_refs sessions */
} worker;

struct fes_tune {
    int ready;
    size_t n_refs;
    fes_tune_options o;
    size_t n_workers;
    worker *workers;
    void **wctx;      /* n_workers pointers to workers, for fes_pso */
    fes_pso *pso;
    double *x_runs;   /* runs x FES_TUNE_DIM */
    double *f_runs;   /* runs */
    fes_tune_score *scores; /* runs */
    int have_runs;
    fes_params p;              /* the muscle and the loop, for the baseline */
    fes_control_options ctl;
    double f_op_n;             /* [N] mean reference level (0: no baseline) */
    gsl_multimin_fminimizer *nm; /* the refinement's simplex */
    size_t nm_evals;
    double nm_best_cost;       /* the lowest cost the simplex has seen, */
    double nm_best[FES_TUNE_DIM]; /* at these gains */
};

void fes_tune_options_set_variant(fes_tune_options *o, fes_pso_variant v)
{
    size_t iters = o->pso.max_iter, threads = o->pso.n_threads;
    unsigned long seed = o->pso.seed;
    const fes_cancel *cancel = o->pso.cancel;
    fes_pso_options_init_variant(&o->pso, v);
    o->pso.cancel = cancel;
    o->pso.max_iter = iters;
    o->pso.seed = seed;
    o->pso.n_threads = threads;
    o->refine = v == FES_PSO_PAPER ? FES_TUNE_REFINE_NONE : FES_TUNE_REFINE_NM;
}

void fes_tune_options_init(fes_tune_options *o)
{
    memset(o, 0, sizeof *o);
    o->ub[0] = FES_TUNE_KP_MAX_DEFAULT;
    o->ub[1] = FES_TUNE_KI_MAX_DEFAULT;
    o->ub[2] = FES_TUNE_KD_MAX_DEFAULT;
    o->effort_weight = 0.0;
    o->refine = FES_TUNE_REFINE_NM;
    o->refine_evals = 300;
    o->swarm = 10;
    o->runs = 1;
    /* LDIW: at the paper's budget (10 x 100) it was the most reliable
     * variant on the paper's scenarios (docs/control.md: worst of 20 seeds
     * 463.7 N^2 against 480 for constriction). */
    fes_pso_options_init_variant(&o->pso, FES_PSO_LDIW);
    /* Serial: one swarm iteration is about a millisecond of work, so on a
     * shared machine an OpenMP barrier per iteration costs more than a
     * second core saves (docs/control.md); parallel is opt-in. */
    o->pso.n_threads = 1;
}

fes_tune *fes_tune_alloc(void) { return fes_calloc(1, sizeof(fes_tune)); }

static void free_workspace(fes_tune *t)
{
    for (size_t w = 0; t->workers && w < t->n_workers; w++) {
        for (size_t r = 0; t->workers[w].ctl && r < t->n_refs; r++)
            fes_control_free(t->workers[w].ctl[r]);
        fes_free(t->workers[w].ctl);
    }
    fes_free(t->workers);
    fes_free(t->wctx);
    fes_pso_free(t->pso);
    fes_free(t->x_runs);
    fes_free(t->f_runs);
    fes_free(t->scores);
    if (t->nm)
        gsl_multimin_fminimizer_free(t->nm);
    t->nm = NULL;
    t->workers = NULL;
    t->wctx = NULL;
    t->pso = NULL;
    t->x_runs = t->f_runs = NULL;
    t->scores = NULL;
    t->n_workers = 0;
    t->ready = 0;
}

void fes_tune_free(fes_tune *t)
{
    if (!t)
        return;
    free_workspace(t);
    fes_free(t);
}

/* Play every scenario with gains g; the mean MSE, effort and cost. */
static int score(const worker *w, const fes_pid_gains *g, fes_tune_score *s, double *mse_ref)
{
    const fes_tune *t = w->t;
    double sum_mse = 0.0, sum_eff = 0.0;
    for (size_t r = 0; r < t->n_refs; r++) {
        fes_control *c = w->ctl[r];
        int rc = fes_control_set_gains(c, g, NULL);
        if (rc < 0)
            return rc;
        if ((rc = fes_control_run(c)) < 0)
            return rc;
        fes_control_metrics m;
        fes_control_get_metrics(c, &m);
        if (mse_ref)
            mse_ref[r] = m.mse;
        sum_mse += m.mse;
        sum_eff += m.alpha2_mean;
    }
    double inv = 1.0 / (double)t->n_refs;
    s->mse = sum_mse * inv;
    s->effort = sum_eff * inv;
    s->cost = s->mse + t->o.effort_weight * s->effort;
    return FES_OK;
}

/* The PSO cost: a failed simulation is a bad point, not an abort. */
static int cost(const double *x, void *ctx, double *f)
{
    fes_pid_gains g = {x[0], x[1], x[2]};
    fes_tune_score s;
    *f = score(ctx, &g, &s, NULL) < 0 ? FES_INF : s.cost;
    return 0;
}

static size_t resolve_threads(size_t n_threads, size_t swarm)
{
    size_t n = n_threads;
#ifdef FES_HAVE_OPENMP
    if (n == 0)
        n = (size_t)omp_get_max_threads();
#else
    n = 1;
#endif
    if (n > swarm)
        n = swarm;
    return n < 1 ? 1 : n;
}

static int check_bounds(const fes_tune_options *o, fes_error *err)
{
    static const char *const names[FES_TUNE_DIM] = {"Kp", "Ki", "Kd"};
    for (int d = 0; d < FES_TUNE_DIM; d++) {
        if (!(isfinite(o->lb[d]) && o->lb[d] >= 0 && isfinite(o->ub[d]) && o->ub[d] > o->lb[d]))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "bounds of %s [%.9g, %.9g]: need 0 <= lo < hi, finite",
                                 names[d], o->lb[d], o->ub[d]);
    }
    if (!(isfinite(o->effort_weight) && o->effort_weight >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "effort weight %.9g N^2: must be finite and >= 0",
                             o->effort_weight);
    if (o->swarm < 1 || o->runs < 1)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "swarm (%zu) and runs (%zu) must be >= 1", o->swarm, o->runs);
    if (!fes_tune_refine_name(o->refine) || o->refine_evals < 1)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "refinement %d with %zu evaluations: need none or nm, and >= 1",
                             o->refine, o->refine_evals);
    return FES_OK;
}

static int oom(fes_error *err) { return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory"); }

int fes_tune_set(fes_tune *t, const fes_params *p, const fes_ref *const *refs, size_t n_refs,
                 const fes_control_options *ctl, const fes_tune_options *o, fes_error *err)
{
    fes_tune_options defaults;
    if (!o) {
        fes_tune_options_init(&defaults);
        o = &defaults;
    }
    free_workspace(t);
    if (n_refs == 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "no reference to tune on");
    int rc = check_bounds(o, err);
    if (rc < 0)
        return rc;
    t->n_refs = n_refs;
    t->o = *o;
    t->p = *p;
    t->ctl = *ctl;
    t->f_op_n = 0.0;
    for (size_t r = 0; r < n_refs; r++)
        t->f_op_n += fes_ref_mean(refs[r]) / (double)n_refs;
    t->n_workers = resolve_threads(o->pso.n_threads, o->swarm);
    if (!(t->workers = fes_calloc(t->n_workers, sizeof(worker))) ||
        !(t->wctx = fes_calloc(t->n_workers, sizeof(void *))))
        goto nomem;
    for (size_t w = 0; w < t->n_workers; w++) {
        worker *wk = &t->workers[w];
        wk->t = t;
        t->wctx[w] = wk;
        if (!(wk->ctl = fes_calloc(n_refs, sizeof(fes_control *))))
            goto nomem;
        for (size_t r = 0; r < n_refs; r++) {
            if (!(wk->ctl[r] = fes_control_alloc()))
                goto nomem;
            fes_error sub;
            fes_error_clear(&sub);
            if ((rc = fes_control_set(wk->ctl[r], p, refs[r], ctl, &sub)) < 0) {
                free_workspace(t);
                return fes_error_set(err, rc, sub.source[0] ? sub.source : NULL, sub.line,
                                     "reference %zu: %s", r + 1, sub.msg);
            }
        }
    }
    if (!(t->pso = fes_pso_alloc(o->swarm, FES_TUNE_DIM)) ||
        !(t->x_runs = fes_malloc(o->runs * FES_TUNE_DIM * sizeof(double))) ||
        !(t->f_runs = fes_malloc(o->runs * sizeof(double))) ||
        !(t->scores = fes_malloc(o->runs * sizeof(fes_tune_score))) ||
        (o->refine == FES_TUNE_REFINE_NM &&
         !(t->nm = gsl_multimin_fminimizer_alloc(gsl_multimin_fminimizer_nmsimplex2,
                                                 FES_TUNE_DIM))))
        goto nomem;
    fes_pso_options po = o->pso;
    po.n_threads = t->n_workers;
    if ((rc = fes_pso_set(t->pso, cost, t->wctx[0], o->lb, o->ub, &po)) < 0) {
        free_workspace(t);
        return fes_error_set(err, rc, NULL, 0, "PSO options out of range");
    }
    if (fes_pso_set_thread_contexts(t->pso, t->wctx, t->n_workers) < 0)
        goto nomem;
    t->have_runs = 0;
    t->ready = 1;
    return FES_OK;
nomem:
    free_workspace(t);
    return oom(err);
}

int fes_tune_eval(fes_tune *t, const fes_pid_gains *g, fes_tune_score *s, double *mse_ref)
{
    if (!t->ready)
        return FES_FAIL(FES_ESTATE);
    fes_tune_score tmp;
    return score(&t->workers[0], g, s ? s : &tmp, mse_ref);
}

static void mean_sd(const double *x, size_t stride, size_t n, double *mean, double *sd)
{
    double m = 0.0;
    for (size_t i = 0; i < n; i++)
        m += x[i * stride];
    m /= (double)n;
    double v = 0.0;
    for (size_t i = 0; i < n; i++)
        v += (x[i * stride] - m) * (x[i * stride] - m);
    *mean = m;
    *sd = n > 1 ? sqrt(v / (double)(n - 1)) : FES_NAN;
}

const char *fes_tune_refine_name(int refine)
{
    return refine == FES_TUNE_REFINE_NONE ? "none" : refine == FES_TUNE_REFINE_NM ? "nm" : NULL;
}

const char *fes_tune_from_name(int from)
{
    static const char *const names[] = {"pso", "simc", "zn", "grid"};
    return from >= 0 && from < 4 ? names[from] : NULL;
}

/* The simplex works on u in [0, 1]^3 (u = (g - lb) / (ub - lb)); outside
 * it, the cost of the nearest point inside plus the squared distance, so
 * the simplex comes back instead of sliding along a bound's plateau. */
static double nm_cost(const gsl_vector *u, void *ctx)
{
    fes_tune *t = ctx;
    const fes_tune_options *o = &t->o;
    double g[FES_TUNE_DIM], out = 0.0;
    for (int d = 0; d < FES_TUNE_DIM; d++) {
        double ud = gsl_vector_get(u, (size_t)d), uc = fmin(fmax(ud, 0.0), 1.0);
        out += (ud - uc) * (ud - uc);
        g[d] = o->lb[d] + (o->ub[d] - o->lb[d]) * uc;
    }
    fes_pid_gains pg = {g[0], g[1], g[2]};
    fes_tune_score sc;
    t->nm_evals++;
    if (score(&t->workers[0], &pg, &sc, NULL) < 0 || !isfinite(sc.cost))
        return 1e300;
    if (sc.cost < t->nm_best_cost) {
        t->nm_best_cost = sc.cost;
        memcpy(t->nm_best, g, sizeof g);
    }
    return sc.cost * (1.0 + out) + out;
}

/* One Nelder-Mead descent from g0 of at most `budget` more evaluations;
 * the best point seen so far stays in t->nm_best. */
static void descend(fes_tune *t, const fes_pid_gains *g0, size_t budget)
{
    const fes_tune_options *o = &t->o;
    double u[FES_TUNE_DIM], step[FES_TUNE_DIM];
    const double *g = &g0->Kp;
    for (int d = 0; d < FES_TUNE_DIM; d++) {
        u[d] = (g[d] - o->lb[d]) / (o->ub[d] - o->lb[d]);
        /* half of each gain, so a gain near 0 is explored on its own scale */
        step[d] = fmax(0.5 * u[d], 0.01);
    }
    size_t stop = t->nm_evals + budget;
    gsl_vector_view uv = gsl_vector_view_array(u, FES_TUNE_DIM),
                    sv = gsl_vector_view_array(step, FES_TUNE_DIM);
    gsl_multimin_function fn = {nm_cost, FES_TUNE_DIM, t};
    if (gsl_multimin_fminimizer_set(t->nm, &fn, &uv.vector, &sv.vector) == GSL_SUCCESS)
        while (t->nm_evals < stop && !fes_canceled(o->pso.cancel) &&
               gsl_multimin_fminimizer_iterate(t->nm) == GSL_SUCCESS &&
               gsl_multimin_fminimizer_size(t->nm) > 1e-6)
            ;
}

/* Polish res->best from it and from the classical baseline's gains: one
 * descent from each start, the budget shared, the best point kept. The
 * landscape has several valleys (a width loop's best Ki can be five times
 * the one next to SIMC's), so every start gets its own descent. */
static void refine(fes_tune *t, fes_tune_result *res)
{
    const fes_tune_options *o = &t->o;
    fes_pid_gains start[4] = {res->best};
    fes_tune_score s_start[4] = {res->score};
    int from[4] = {FES_TUNE_FROM_PSO};
    size_t n = 1;
    t->nm_evals = 0;
    /* A PI grid, log-spaced over three decades below each upper bound: the
     * scale of the useful gains, which the swarm's uniform draws miss (36
     * evaluations, when the budget has room for it). */
    if (o->refine_evals >= 100) {
        fes_pid_gains gb = {0};
        fes_tune_score sb = {FES_INF, FES_INF, FES_INF};
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6 && !fes_canceled(o->pso.cancel); j++) {
                fes_pid_gains g = {fmax(o->lb[0], o->ub[0] * pow(10.0, -3.0 + 0.6 * i)),
                                   fmax(o->lb[1], o->ub[1] * pow(10.0, -3.0 + 0.6 * j)),
                                   o->lb[2]};
                fes_tune_score sc;
                t->nm_evals++;
                if (score(&t->workers[0], &g, &sc, NULL) >= 0 && sc.cost < sb.cost) {
                    gb = g;
                    sb = sc;
                }
            }
        if (isfinite(sb.cost)) {
            start[n] = gb;
            s_start[n] = sb;
            from[n++] = FES_TUNE_FROM_GRID;
        }
    }
    fes_tune_fopdt fit;
    fes_pid_gains cand[2];
    fes_error err;
    fes_error_clear(&err);
    if (t->f_op_n > 0 &&
        fes_tune_baseline(&t->p, &t->ctl, t->f_op_n, &fit, &cand[0], &cand[1], &err) >= 0) {
        for (int c = 0; c < 2; c++) {
            double *g = &cand[c].Kp;
            for (int d = 0; d < FES_TUNE_DIM; d++)
                g[d] = fmin(fmax(g[d], o->lb[d]), o->ub[d]);
            t->nm_evals++;
            if (score(&t->workers[0], &cand[c], &s_start[n], NULL) >= 0 &&
                isfinite(s_start[n].cost)) {
                start[n] = cand[c];
                from[n++] = c == 0 ? FES_TUNE_FROM_SIMC : FES_TUNE_FROM_ZN;
            }
        }
    }
    res->refine_from = FES_TUNE_FROM_PSO;
    fes_pid_gains best = res->best;
    fes_tune_score s_best = res->score;
    size_t budget = o->refine_evals > t->nm_evals ? o->refine_evals - t->nm_evals : 1;
    for (size_t i = 0; i < n; i++) {
        t->nm_best_cost = s_start[i].cost;
        memcpy(t->nm_best, &start[i].Kp, sizeof t->nm_best);
        size_t share = budget / n + (i < budget % n);
        descend(t, &start[i], share > 0 ? share : 1);
        fes_pid_gains g = {t->nm_best[0], t->nm_best[1], t->nm_best[2]};
        fes_tune_score sc = s_start[i];
        if (t->nm_best_cost < s_start[i].cost) {
            t->nm_evals++;
            if (score(&t->workers[0], &g, &sc, NULL) < 0)
                continue;
        }
        if (sc.cost < s_best.cost) {
            best = g;
            s_best = sc;
            res->refine_from = from[i];
        }
    }
    res->best = best;
    res->score = s_best;
    res->refine_evals = t->nm_evals;
    res->evals += t->nm_evals;
}

int fes_tune_run(fes_tune *t, fes_tune_result *res)
{
    if (!t->ready)
        return FES_FAIL(FES_ESTATE);
    const fes_tune_options *o = &t->o;
    size_t n = o->runs;
    int rc = fes_pso_multi(t->pso, n, o->pso.seed, t->x_runs, t->f_runs, NULL, NULL);
    if (rc < 0)
        return rc; /* FES_ECANCELED: the cost never aborts */
    memset(res, 0, sizeof *res);
    res->n_runs = n;
    res->evals = n * o->swarm * o->pso.max_iter;
    size_t best = 0;
    for (size_t i = 0; i < n; i++) {
        const double *x = t->x_runs + i * FES_TUNE_DIM;
        fes_pid_gains g = {x[0], x[1], x[2]};
        fes_tune_score *s = &t->scores[i];
        if (score(&t->workers[0], &g, s, NULL) < 0)
            s->cost = s->mse = s->effort = FES_INF;
        if (s->cost < t->scores[best].cost)
            best = i;
    }
    t->have_runs = 1;
    const double *xr = t->x_runs + best * FES_TUNE_DIM;
    res->best = (fes_pid_gains){xr[0], xr[1], xr[2]};
    res->score = t->scores[best];
    res->pso_score = res->score;
    res->best_run = best;
    res->refine = o->refine;
    if (o->refine == FES_TUNE_REFINE_NM)
        refine(t, res);
    if (fes_canceled(o->pso.cancel))
        return FES_FAIL(FES_ECANCELED);
    const double *xb = &res->best.Kp;
    double m[FES_TUNE_DIM], sd[FES_TUNE_DIM];
    for (int d = 0; d < FES_TUNE_DIM; d++) {
        mean_sd(t->x_runs + d, FES_TUNE_DIM, n, &m[d], &sd[d]);
        double w = o->ub[d] - o->lb[d];
        res->on_bound[d] = xb[d] - o->lb[d] <= 1e-9 * w || o->ub[d] - xb[d] <= 1e-9 * w;
    }
    res->mean = (fes_pid_gains){m[0], m[1], m[2]};
    res->sd = (fes_pid_gains){sd[0], sd[1], sd[2]};
    size_t stride = sizeof(fes_tune_score) / sizeof(double);
    mean_sd(&t->scores[0].mse, stride, n, &res->mse_mean, &res->mse_sd);
    mean_sd(&t->scores[0].cost, stride, n, &res->cost_mean, &res->cost_sd);
    return FES_OK;
}

size_t fes_tune_ref_count(const fes_tune *t) { return t->ready ? t->n_refs : 0; }

double fes_tune_mean_ref(const fes_tune *t) { return t->ready ? t->f_op_n : FES_NAN; }

int fes_tune_get_run(const fes_tune *t, size_t i, fes_pid_gains *g, fes_tune_score *s)
{
    if (!t->ready || !t->have_runs)
        return FES_FAIL(FES_ESTATE);
    if (i >= t->o.runs)
        return FES_FAIL(FES_EINVAL);
    const double *x = t->x_runs + i * FES_TUNE_DIM;
    if (g)
        *g = (fes_pid_gains){x[0], x[1], x[2]};
    if (s)
        *s = t->scores[i];
    return FES_OK;
}

/* ---- The classical baseline ---- */

/* The longest open-loop step [ms], and its settling test. */
#define STEP_MAX_MS 20000.0
#define STEP_SETTLE_PULSES 10
#define STEP_SETTLE_RTOL 1e-9

/* The steady force at the pulse times for amplitude alpha, by simulating
 * until the value at the pulses stops changing; NaN on failure. Also the
 * samples (y, up to cap) and their count. */
static double steady_force(const fes_params *p, const fes_control_options *ctl, double alpha,
                           double *y, size_t cap, size_t *n)
{
    const double period = ctl->period_ms, dt = ctl->dt_max_ms;
    /* the pulse the loop would deliver for alpha: by width, the width of
     * fraction alpha (not rounded: the fit wants a smooth response) at the
     * fixed current; by current, alpha at the pulse width */
    const fes_ctl_actuation *act = &ctl->actuation;
    double scale = alpha, width = ctl->pulse_width_us;
    if (act->actuate == FES_ACTUATE_WIDTH) {
        width = fmin(fmax(fes_width_inverse(&p->width, alpha), act->width_min_us),
                     act->width_max_us);
        scale = fes_ctl_scale_for(p, ctl->i_ident_ma, act->current_ma);
    }
    fes_sim s;
    if (fes_sim_init(&s, p, dt, NULL) < 0)
        return FES_NAN;
    double hist[STEP_SETTLE_PULSES] = {0};
    size_t k = 0;
    double f = 0.0;
    for (;; k++) {
        double t = (double)k * period;
        if (fes_sim_advance(&s, t) < 0)
            return FES_NAN;
        f = fes_sim_force(&s);
        if (y && k < cap)
            y[k] = f;
        double old = hist[k % STEP_SETTLE_PULSES];
        hist[k % STEP_SETTLE_PULSES] = f;
        if (k >= STEP_SETTLE_PULSES && fabs(f - old) <= STEP_SETTLE_RTOL * fabs(f))
            break;
        if (t >= STEP_MAX_MS)
            break;
        if (fes_sim_pulse_w(&s, scale, width) < 0)
            return FES_NAN;
    }
    if (n)
        *n = k + 1 < cap ? k + 1 : cap;
    return f;
}

/* The first time the sampled response y (at k period) reaches level,
 * linearly interpolated. */
static double crossing(const double *y, size_t n, double period, double level)
{
    for (size_t k = 1; k < n; k++)
        if (y[k] >= level) {
            double f = (level - y[k - 1]) / (y[k] - y[k - 1]);
            return ((double)(k - 1) + f) * period;
        }
    return FES_NAN;
}

int fes_tune_baseline(const fes_params *p, const fes_control_options *ctl, double f_op_n,
                      fes_tune_fopdt *fit, fes_pid_gains *simc, fes_pid_gains *zn,
                      fes_error *err)
{
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    double T = ctl->period_ms;
    if (!(isfinite(T) && T > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "period %.9g ms: must be finite and > 0", T);
    if (!(isfinite(f_op_n) && f_op_n > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "operating force %.9g N: must be finite and > 0", f_op_n);
    /* The amplitude whose steady force is f_op_n: the steady force grows
     * with alpha, so bisect. */
    double hi = fmin(ctl->pid.alpha_max, 1e3), lo = 0.0;
    double f_hi = steady_force(p, ctl, hi, NULL, 0, NULL);
    if (!isfinite(f_hi))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the open-loop step at alpha %.9g did not stay finite", hi);
    double a = hi;
    if (f_hi > f_op_n) {
        for (int i = 0; i < 60 && hi - lo > 1e-9 * hi; i++) {
            double mid = 0.5 * (lo + hi);
            double f = steady_force(p, ctl, mid, NULL, 0, NULL);
            if (f < f_op_n)
                lo = mid;
            else
                hi = mid;
        }
        a = 0.5 * (lo + hi);
    }
    /* The step response at the pulse times (what the controller sees). */
    enum { CAP = 4096 };
    double y[CAP];
    size_t n = 0;
    double f_ss = steady_force(p, ctl, a, y, CAP, &n);
    double t28 = crossing(y, n, T, 0.283 * f_ss), t63 = crossing(y, n, T, 0.632 * f_ss);
    double tau = 1.5 * (t63 - t28);
    if (!(f_ss > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the open-loop step at alpha %.9g cannot be fitted: its steady "
                             "force at the pulse times is %.9g N",
                             a, f_ss);
    if (!(tau > 0)) /* a crossing not found is NaN: say so, never print it */
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the open-loop step at alpha %.9g cannot be fitted: its rise to "
                             "%.9g N is not resolved by pulses %.9g ms apart",
                             a, f_ss, T);
    double theta = fmax(t63 - tau, 0.0);
    double K = f_ss / a;
    if (fit) {
        fit->alpha_step = a;
        fit->gain = K;
        fit->tau_ms = tau;
        fit->theta_ms = theta;
        fit->f_ss_n = f_ss;
    }
    double th = theta + 0.5 * T; /* the hold between pulses */
    if (simc) {
        double kc = tau / (K * 2.0 * th), ti = fmin(tau, 8.0 * th);
        *simc = (fes_pid_gains){kc, kc * T / ti, 0.0};
    }
    if (zn) {
        double kc = 1.2 * tau / (K * th), ti = 2.0 * th, td = 0.5 * th;
        *zn = (fes_pid_gains){kc, kc * T / ti, kc * td / T};
    }
    return FES_OK;
}

/* ---- text ---- */

static const char *const gain_names[FES_TUNE_DIM] = {"Kp", "Ki", "Kd"};

const char *fes_tune_gain_name(int d) { return d >= 0 && d < FES_TUNE_DIM ? gain_names[d] : "?"; }

void fes_tune_options_angle(fes_tune_options *o)
{
    o->lb[0] = o->lb[1] = o->lb[2] = 0.0;
    o->ub[0] = FES_TUNE_ANGLE_KP_MAX_DEFAULT;
    o->ub[1] = FES_TUNE_ANGLE_KI_MAX_DEFAULT;
    o->ub[2] = FES_TUNE_ANGLE_KD_MAX_DEFAULT;
}

int fes_tune_bounds_parse(const char *text, double *lb, double *ub, fes_error *err)
{
    const char *s = text;
    int seen[FES_TUNE_DIM] = {0};
    double l[FES_TUNE_DIM], u[FES_TUNE_DIM];
    memcpy(l, lb, sizeof l);
    memcpy(u, ub, sizeof u);
    if (!*s)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "empty value");
    while (*s) {
        const char *comma = strchr(s, ',');
        const char *e = comma ? comma : s + strlen(s);
        const char *eq = memchr(s, '=', (size_t)(e - s));
        const char *colon = eq ? memchr(eq, ':', (size_t)(e - eq)) : NULL;
        int d = -1;
        for (int i = 0; eq && i < FES_TUNE_DIM; i++)
            if ((size_t)(eq - s) == 2 && strncmp(s, gain_names[i], 2) == 0)
                d = i;
        double lo, hi;
        if (d < 0 || !colon || fes_parse_number(eq + 1, colon, &lo) < 0 ||
            fes_parse_number(colon + 1, e, &hi) < 0)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "'%.*s' is not Kp=LO:HI, Ki=LO:HI or Kd=LO:HI", (int)(e - s), s);
        if (seen[d]++)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "%s given twice in '%s'",
                                 gain_names[d], text);
        if (!(lo >= 0 && hi > lo))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s=%g:%g needs 0 <= LO < HI",
                                 gain_names[d], lo, hi);
        l[d] = lo;
        u[d] = hi;
        if (!comma)
            break;
        s = comma + 1;
        if (!*s)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'%s' ends with a comma",
                                 text);
    }
    memcpy(lb, l, sizeof l);
    memcpy(ub, u, sizeof u);
    return FES_OK;
}
