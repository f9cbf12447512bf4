/*
 * identify.c - parameter identification: the objective G (Eq. 6), the
 * multi-start PSO driver, Levenberg-Marquardt polish and the statistics of
 * the estimates (see fes/identify.h).
 *
 * LM: GSL's gsl_multifit_nlinear trust-region solver with the LM step and
 * More's scaling, central finite differences; each bounded coordinate is
 * s = lo + (hi - lo) / (1 + exp(-z)) of an unbounded z. Standard errors:
 * cov = s^2 (J^T J)^-1 with s^2 = SSE/(N - p), J the Jacobian of the
 * predicted force in parameter units, through its SVD.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <gsl/gsl_blas.h>
#include <gsl/gsl_linalg.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_statistics_double.h>
#include <gsl/gsl_vector.h>

#ifdef FES_HAVE_OPENMP
#include <omp.h>
#endif

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes_internal.h"

const char *const fes_iparam_names[FES_IP_COUNT] = {
    "A",       "tau1",      "tau2",    "Km", "R0", "tau_c", "alpha_A", "alpha_tau1",
    "alpha_Km", "tau_fat", "ar",       "bs", "Is", "cr",    "offset"};
const char *const fes_iparam_units[FES_IP_COUNT] = {
    "N/ms", "ms", "ms", "", "", "ms", "ms^-2", "N^-1", "ms^-1 N^-1", "ms", "", "mA^-1", "mA", "",
    "N"};

static const double default_lb[FES_IP_COUNT] = {0.05, 1.0,   0.0,   0.005, 1.0,   1.0,  -1e-5, -1e-4,
                                                -1e-6, 1e3, 0.01, 1e-4,  0.0,  -1.0, -100.0};
static const double default_ub[FES_IP_COUNT] = {20.0, 500.0, 1000.0, 5.0, 5.0,  200.0, 1e-6, 1e-3,
                                                1e-6, 1e7,   5.0,    1.0, 200.0, 3.0,  100.0};

int fes_iparam_index(const char *name)
{
    int i = fes_param_index(name);
    if (i >= 0)
        return i;
    static const struct {
        const char *alias;
        int index;
    } aliases[] = {{"tau_fat_ms", FES_IP_TAU_FAT}, {"Is_ma", FES_IP_IS}, {"bs_per_ma", FES_IP_BS},
                   {"offset_n", FES_IP_OFFSET}};
    if (!name)
        return -1;
    for (int k = FES_P_COUNT; k < FES_IP_COUNT; k++)
        if (strcmp(name, fes_iparam_names[k]) == 0)
            return k;
    for (size_t k = 0; k < sizeof aliases / sizeof aliases[0]; k++)
        if (strcmp(name, aliases[k].alias) == 0)
            return aliases[k].index;
    return -1;
}

void fes_iparam_default_bounds(int i, double *lb, double *ub)
{
    *lb = default_lb[i];
    *ub = default_ub[i];
}

/* ---- the problem ---- */

typedef struct record {
    char *name;
    fes_train *tr;
    double *t_ms;
    double *force_n;
    size_t n;
} record;

struct fes_ident {
    record *rec;
    size_t nrec, cap;
    size_t n_samples, max_n;
    fes_params model;
    int r0_tie;
    double dt_ms;
    size_t nfree;
    int which[FES_IP_COUNT];
    double lb[FES_IP_COUNT], ub[FES_IP_COUNT];
};

fes_ident *fes_ident_alloc(void)
{
    fes_ident *id = fes_calloc(1, sizeof *id);
    if (!id)
        return NULL;
    fes_params_preset("paper", &id->model);
    id->r0_tie = 1;
    static const int four[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_ident_set_free(id, four, 4, NULL);
    return id;
}

void fes_ident_free(fes_ident *id)
{
    if (!id)
        return;
    for (size_t r = 0; r < id->nrec; r++) {
        fes_free(id->rec[r].name);
        fes_train_free(id->rec[r].tr);
        fes_free(id->rec[r].t_ms);
        fes_free(id->rec[r].force_n);
    }
    fes_free(id->rec);
    fes_free(id);
}

static void record_release(record *r)
{
    fes_free(r->name);
    fes_train_free(r->tr);
    fes_free(r->t_ms);
    fes_free(r->force_n);
}

int fes_ident_add_record(fes_ident *id, const char *name, const fes_train *tr,
                         const double *t_ms, const double *force_n, size_t n, fes_error *err)
{
    const char *nm = name ? name : "recording";
    if (n < 2)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                             "a recording needs at least 2 samples, got %zu", n);
    for (size_t k = 0; k < n; k++) {
        if (!isfinite(t_ms[k]) || !isfinite(force_n[k]))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 "sample %zu (t = %.9g ms, F = %.9g N) is not finite", k + 1,
                                 t_ms[k], force_n[k]);
        if (k > 0 && !(t_ms[k] > t_ms[k - 1]))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 "sample %zu: time %.9g ms does not increase", k + 1, t_ms[k]);
    }
    if (id->nrec == id->cap) {
        size_t cap = id->cap ? 2 * id->cap : 4;
        record *nr = fes_realloc_array(id->rec, cap, sizeof *nr);
        if (!nr)
            return fes_error_set(err, FES_FAIL(FES_ENOMEM), nm, 0, "out of memory");
        id->rec = nr;
        id->cap = cap;
    }
    record r = {0};
    r.n = n;
    if (!(r.name = fes_strdup(nm)) || !(r.tr = fes_train_alloc()) ||
        !(r.t_ms = fes_malloc(n * sizeof *r.t_ms)) ||
        !(r.force_n = fes_malloc(n * sizeof *r.force_n))) {
        record_release(&r);
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), nm, 0, "out of memory");
    }
    int rc = fes_train_append(r.tr, tr, err);
    if (rc < 0) {
        record_release(&r);
        return rc;
    }
    memcpy(r.t_ms, t_ms, n * sizeof *t_ms);
    memcpy(r.force_n, force_n, n * sizeof *force_n);
    id->rec[id->nrec++] = r;
    id->n_samples += n;
    if (n > id->max_n)
        id->max_n = n;
    return FES_OK;
}

size_t fes_ident_record_count(const fes_ident *id) { return id->nrec; }
size_t fes_ident_sample_count(const fes_ident *id) { return id->n_samples; }

static int is_fatigue(int i) { return i >= FES_IP_ALPHA_A && i <= FES_IP_TAU_FAT; }
static int is_recruitment(int i) { return i >= FES_IP_AR && i <= FES_IP_CR; }

static int check_structure(const fes_ident *id, const int *which, size_t n, fes_error *err)
{
    for (size_t k = 0; k < n; k++) {
        if (is_fatigue(which[k]) && !id->model.has_fatigue)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the model has no fatigue block",
                                 fes_iparam_names[which[k]]);
        if (is_recruitment(which[k]) && !id->model.has_recruitment)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the model has no recruitment block",
                                 fes_iparam_names[which[k]]);
    }
    return FES_OK;
}

int fes_ident_set_model(fes_ident *id, const fes_params *p, fes_error *err)
{
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    fes_params old = id->model;
    id->model = *p;
    if ((rc = check_structure(id, id->which, id->nfree, err)) < 0)
        id->model = old;
    return rc;
}

int fes_ident_set_free(fes_ident *id, const int *which, size_t n, fes_error *err)
{
    if (n == 0 || n > FES_IP_COUNT)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "between 1 and %d free parameters, not %zu", FES_IP_COUNT, n);
    for (size_t k = 0; k < n; k++) {
        if (which[k] < 0 || which[k] >= FES_IP_COUNT)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "bad parameter index %d",
                                 which[k]);
        for (size_t j = 0; j < k; j++)
            if (which[j] == which[k])
                return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                     "'%s' is listed twice", fes_iparam_names[which[k]]);
    }
    int rc = check_structure(id, which, n, err);
    if (rc < 0)
        return rc;
    id->nfree = n;
    for (size_t k = 0; k < n; k++) {
        id->which[k] = which[k];
        fes_iparam_default_bounds(which[k], &id->lb[k], &id->ub[k]);
    }
    return FES_OK;
}

void fes_ident_set_r0_tie(fes_ident *id, int tie) { id->r0_tie = tie != 0; }

int fes_ident_set_bounds(fes_ident *id, int i, double lb, double ub, fes_error *err)
{
    size_t k;
    for (k = 0; k < id->nfree; k++)
        if (id->which[k] == i)
            break;
    const char *nm = (i >= 0 && i < FES_IP_COUNT) ? fes_iparam_names[i] : "?";
    if (k == id->nfree)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds for '%s', which is not a free parameter", nm);
    if (!isfinite(lb) || !isfinite(ub) || !(lb < ub))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds %s = %.9g:%.9g: need finite lower < upper", nm, lb, ub);
    int positive = i == FES_IP_A || i == FES_IP_TAU1 || i == FES_IP_KM || i == FES_IP_TAU_C ||
                   i == FES_IP_TAU_FAT || i == FES_IP_BS || i == FES_IP_AR;
    if (positive && !(lb > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds %s = %.9g:%.9g: %s must stay > 0", nm, lb, ub, nm);
    if (i == FES_IP_TAU2 && !(lb >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds tau2 = %.9g:%.9g: tau2 must stay >= 0", lb, ub);
    if (i == FES_IP_R0 && !(lb >= 1))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds R0 = %.9g:%.9g: R0 must stay >= 1", lb, ub);
    id->lb[k] = lb;
    id->ub[k] = ub;
    return FES_OK;
}

int fes_ident_set_dt(fes_ident *id, double dt_ms, fes_error *err)
{
    if (!(dt_ms >= 0) || !isfinite(dt_ms) || (dt_ms > 0 && dt_ms < FES_SIM_DT_MIN_MS))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "step %.9g ms: must be finite and >= %g ms (0 for the default)",
                             dt_ms, FES_SIM_DT_MIN_MS);
    id->dt_ms = dt_ms;
    return FES_OK;
}

size_t fes_ident_nfree(const fes_ident *id) { return id->nfree; }
int fes_ident_free_index(const fes_ident *id, size_t k) { return k < id->nfree ? id->which[k] : -1; }

void fes_ident_bounds(const fes_ident *id, double *lb, double *ub)
{
    memcpy(lb, id->lb, id->nfree * sizeof *lb);
    memcpy(ub, id->ub, id->nfree * sizeof *ub);
}

void fes_iparam_set(fes_params *p, int i, double v, double *offset)
{
    if (i < FES_P_COUNT) {
        fes_params_set(p, i, v);
        return;
    }
    switch (i) {
    case FES_IP_ALPHA_A: p->fatigue.alpha_A = v; break;
    case FES_IP_ALPHA_TAU1: p->fatigue.alpha_tau1 = v; break;
    case FES_IP_ALPHA_KM: p->fatigue.alpha_Km = v; break;
    case FES_IP_TAU_FAT: p->fatigue.tau_fat_ms = v; break;
    case FES_IP_AR: p->recruitment.ar = v; break;
    case FES_IP_BS: p->recruitment.bs_per_ma = v; break;
    case FES_IP_IS: p->recruitment.Is_ma = v; break;
    case FES_IP_CR: p->recruitment.cr = v; break;
    case FES_IP_OFFSET: *offset = v; break;
    default: break;
    }
}

void fes_ident_params(const fes_ident *id, const double *x, fes_params *p, double *offset_n)
{
    *p = id->model;
    double off = 0.0;
    int r0_free = 0;
    for (size_t k = 0; k < id->nfree; k++) {
        fes_iparam_set(p, id->which[k], x[k], &off);
        r0_free |= id->which[k] == FES_IP_R0;
    }
    if (!r0_free && id->r0_tie)
        p->R0 = p->Km + FES_R0_KM_OFFSET;
    if (offset_n)
        *offset_n = off;
}

/* ---- evaluation ---- */

struct fes_ident_ws {
    const fes_ident *id;
    double *pred; /* max_n */
    size_t evals;
};

fes_ident_ws *fes_ident_ws_alloc(const fes_ident *id)
{
    fes_ident_ws *ws = fes_calloc(1, sizeof *ws);
    if (!ws)
        return NULL;
    ws->id = id;
    ws->pred = fes_malloc((id->max_n ? id->max_n : 1) * sizeof *ws->pred);
    if (!ws->pred) {
        fes_free(ws);
        return NULL;
    }
    return ws;
}

void fes_ident_ws_free(fes_ident_ws *ws)
{
    if (!ws)
        return;
    fes_free(ws->pred);
    fes_free(ws);
}

int fes_ident_predict(fes_ident_ws *ws, const double *x, size_t r, double *out)
{
    const fes_ident *id = ws->id;
    fes_params p;
    double off;
    fes_ident_params(id, x, &p, &off);
    const record *rec = &id->rec[r];
    int rc = fes_sim_eval_sorted(&p, rec->tr, id->dt_ms, rec->t_ms, rec->n, out, NULL, NULL);
    if (rc < 0)
        return rc;
    if (off != 0.0)
        for (size_t k = 0; k < rec->n; k++)
            out[k] += off;
    return FES_OK;
}

int fes_ident_cost(const double *x, void *ctx, double *f_out)
{
    fes_ident_ws *ws = ctx;
    const fes_ident *id = ws->id;
    double sse = 0.0;
    ws->evals++;
    for (size_t r = 0; r < id->nrec; r++) {
        if (fes_ident_predict(ws, x, r, ws->pred) < 0) {
            *f_out = FES_NAN;
            return 0;
        }
        const double *F = id->rec[r].force_n;
        for (size_t k = 0; k < id->rec[r].n; k++) {
            double d = ws->pred[k] - F[k];
            sse += d * d;
        }
    }
    *f_out = sse / (double)id->n_samples;
    return 0;
}

/* ---- search-space transform ---- */

/* PSO and LM work on s: log(x) for coordinates whose positive bounds span
 * a factor of 20 or more (in log mode), x itself otherwise. */
typedef struct space {
    size_t n;
    int is_log[FES_IP_COUNT];
    double lo[FES_IP_COUNT], hi[FES_IP_COUNT]; /* bounds of s */
} space;

static void space_init(space *sp, const fes_ident *id, fes_fit_space mode)
{
    sp->n = id->nfree;
    for (size_t k = 0; k < sp->n; k++) {
        double lb = id->lb[k], ub = id->ub[k];
        sp->is_log[k] = mode == FES_FIT_SPACE_LOG && lb > 0 && ub / lb >= 20.0;
        sp->lo[k] = sp->is_log[k] ? log(lb) : lb;
        sp->hi[k] = sp->is_log[k] ? log(ub) : ub;
    }
}

static void s_to_x(const space *sp, const fes_ident *id, const double *s, double *x)
{
    for (size_t k = 0; k < sp->n; k++) {
        double v = sp->is_log[k] ? exp(s[k]) : s[k];
        /* exp(log(ub)) may round just past ub */
        x[k] = v < id->lb[k] ? id->lb[k] : (v > id->ub[k] ? id->ub[k] : v);
    }
}

static void x_to_s(const space *sp, const double *x, double *s)
{
    for (size_t k = 0; k < sp->n; k++)
        s[k] = sp->is_log[k] ? log(x[k]) : x[k];
}

/* PSO cost: s -> x -> G. */
typedef struct pso_ctx {
    fes_ident_ws *ws;
    const space *sp;
} pso_ctx;

static int pso_cost(const double *s, void *vctx, double *f)
{
    pso_ctx *c = vctx;
    double x[FES_IP_COUNT];
    s_to_x(c->sp, c->ws->id, s, x);
    return fes_ident_cost(x, c->ws, f);
}

/* ---- Levenberg-Marquardt ---- */

typedef struct lm_ctx {
    fes_ident_ws *ws;
    const space *sp;
    double scale; /* 1/sqrt(N): the residual norm squared is G */
    size_t evals;
} lm_ctx;

static void z_to_x(const lm_ctx *c, const gsl_vector *z, double *x)
{
    double s[FES_IP_COUNT];
    for (size_t k = 0; k < c->sp->n; k++) {
        double zk = gsl_vector_get(z, k);
        double sig = zk >= 0 ? 1.0 / (1.0 + exp(-zk)) : exp(zk) / (1.0 + exp(zk));
        s[k] = c->sp->lo[k] + (c->sp->hi[k] - c->sp->lo[k]) * sig;
    }
    s_to_x(c->sp, c->ws->id, s, x);
}

static int lm_resid(const gsl_vector *z, void *vctx, gsl_vector *f)
{
    lm_ctx *c = vctx;
    const fes_ident *id = c->ws->id;
    double x[FES_IP_COUNT];
    z_to_x(c, z, x);
    c->evals++;
    size_t off = 0;
    for (size_t r = 0; r < id->nrec; r++) {
        if (fes_ident_predict(c->ws, x, r, c->ws->pred) < 0)
            return GSL_EDOM;
        const double *F = id->rec[r].force_n;
        for (size_t k = 0; k < id->rec[r].n; k++) {
            double d = (c->ws->pred[k] - F[k]) * c->scale;
            if (!isfinite(d))
                return GSL_EDOM;
            gsl_vector_set(f, off + k, d);
        }
        off += id->rec[r].n;
    }
    return GSL_SUCCESS;
}

/* Polish x (in place) by LM; returns the iterations done. *G is updated
 * only if LM found a lower objective. *oom is set when GSL could not
 * allocate its workspace (a fit must say so, not skip the polish). */
static size_t lm_polish(fes_ident_ws *ws, const space *sp, size_t max_iter, double *x,
                        double *G, size_t *evals, int *oom)
{
    const fes_ident *id = ws->id;
    const size_t n = id->n_samples, p = id->nfree;
    if (n <= p)
        return 0;
    lm_ctx c = {ws, sp, 1.0 / sqrt((double)n), 0};
    gsl_multifit_nlinear_fdf fdf;
    memset(&fdf, 0, sizeof fdf);
    fdf.f = lm_resid;
    fdf.df = NULL; /* finite differences */
    fdf.fvv = NULL;
    fdf.n = n;
    fdf.p = p;
    fdf.params = &c;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    fp.trs = gsl_multifit_nlinear_trs_lm;
    fp.scale = gsl_multifit_nlinear_scale_more;
    fp.solver = gsl_multifit_nlinear_solver_qr;
    fp.fdtype = GSL_MULTIFIT_NLINEAR_CTRDIFF;
    fp.h_df = 1e-6;
    gsl_multifit_nlinear_workspace *w =
        gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, n, p);
    gsl_vector *z = gsl_vector_alloc(p);
    size_t iters = 0;
    if (!w || !z) {
        *oom = 1;
        goto out;
    }
    double s[FES_IP_COUNT];
    x_to_s(sp, x, s);
    for (size_t k = 0; k < p; k++) {
        double u = (s[k] - sp->lo[k]) / (sp->hi[k] - sp->lo[k]);
        /* a point on a bound maps to an infinite z: start just inside */
        if (u < 1e-9)
            u = 1e-9;
        if (u > 1 - 1e-9)
            u = 1 - 1e-9;
        gsl_vector_set(z, k, log(u / (1 - u)));
    }
    if (gsl_multifit_nlinear_init(z, &fdf, w) != GSL_SUCCESS)
        goto out;
    int info;
    gsl_multifit_nlinear_driver(max_iter, 1e-12, 1e-12, 1e-14, NULL, NULL, &info, w);
    iters = gsl_multifit_nlinear_niter(w);
    const gsl_vector *zf = gsl_multifit_nlinear_position(w);
    const gsl_vector *rf = gsl_multifit_nlinear_residual(w);
    double g;
    gsl_blas_ddot(rf, rf, &g);
    if (isfinite(g) && g < *G) {
        z_to_x(&c, zf, x);
        /* re-evaluate at the returned x (the clamps of s_to_x) for an exact G */
        double g2;
        fes_ident_cost(x, ws, &g2);
        c.evals++;
        if (isfinite(g2))
            *G = g2;
    }
out:
    *evals += c.evals;
    gsl_vector_free(z);
    gsl_multifit_nlinear_free(w);
    return iters;
}

/* ---- statistics of the estimate ---- */

/* Singular values of the equilibrated Jacobian below this fraction of the
 * largest are taken as 0: central differences of step 1e-6 leave errors of
 * about 1e-10 relative in its entries, so smaller values are noise. */
#define SINGULAR 1e-9

/* Returns FES_OK, or FES_ENOMEM when a buffer could not be allocated (a
 * singular or non-finite Jacobian is not an error: the errors stay NaN). */
static int estimate_errors(fes_ident_ws *ws, fes_fit_result *res)
{
    const fes_ident *id = ws->id;
    const size_t n = id->n_samples, p = id->nfree;
    for (size_t i = 0; i < p; i++) {
        res->se[i] = FES_NAN;
        for (size_t j = 0; j < p; j++)
            res->corr[i][j] = i == j ? 1.0 : FES_NAN;
    }
    res->cond = FES_NAN;
    if (n <= p)
        return FES_OK;
    int rc = FES_OK;
    gsl_matrix *J = gsl_matrix_alloc(n, p);
    gsl_matrix *V = gsl_matrix_alloc(p, p);
    gsl_vector *S = gsl_vector_alloc(p), *work = gsl_vector_alloc(p);
    double *base = fes_malloc(n * sizeof *base), *col = fes_malloc(n * sizeof *col);
    if (!J || !V || !S || !work || !base || !col) {
        rc = FES_FAIL(FES_ENOMEM);
        goto out;
    }
    double x[FES_IP_COUNT];
    memcpy(x, res->x, p * sizeof *x);
    /* base prediction */
    size_t off = 0;
    for (size_t r = 0; r < id->nrec; r++) {
        if (fes_ident_predict(ws, x, r, base + off) < 0)
            goto out;
        off += id->rec[r].n;
    }
    for (size_t j = 0; j < p; j++) {
        double range = id->ub[j] - id->lb[j];
        double h = 1e-6 * fmax(fabs(x[j]), 1e-3 * range);
        double xp = x[j] + h, xm = x[j] - h;
        if (xp > id->ub[j])
            xp = x[j];
        if (xm < id->lb[j])
            xm = x[j];
        double xs[FES_IP_COUNT];
        memcpy(xs, x, p * sizeof *xs);
        /* column = (F(xp) - F(xm)) / (xp - xm) */
        xs[j] = xp;
        off = 0;
        for (size_t r = 0; r < id->nrec; r++) {
            if (fes_ident_predict(ws, xs, r, col + off) < 0)
                goto out;
            off += id->rec[r].n;
        }
        if (xm != x[j]) {
            xs[j] = xm;
            off = 0;
            for (size_t r = 0; r < id->nrec; r++) {
                if (fes_ident_predict(ws, xs, r, ws->pred) < 0)
                    goto out;
                for (size_t k = 0; k < id->rec[r].n; k++)
                    col[off + k] -= ws->pred[k];
                off += id->rec[r].n;
            }
        } else {
            for (size_t k = 0; k < n; k++)
                col[k] -= base[k];
        }
        for (size_t k = 0; k < n; k++)
            gsl_matrix_set(J, k, j, col[k] / (xp - xm));
    }
    /* Equilibrate the columns before the SVD: the fatigue rates (1e-8 ms^-1
     * N^-1) and tau_fat (1e5 ms) differ by 13 orders of magnitude in their
     * units, which alone would make J look singular. With d_j the norm of
     * column j, J = Js D and cov = s^2 D^-1 (Js^T Js)^-1 D^-1. */
    double d[FES_IP_COUNT];
    for (size_t j = 0; j < p; j++) {
        gsl_vector_view cj = gsl_matrix_column(J, j);
        d[j] = gsl_blas_dnrm2(&cj.vector);
        if (d[j] > 0)
            gsl_vector_scale(&cj.vector, 1.0 / d[j]);
    }
    if (gsl_linalg_SV_decomp(J, V, S, work) != GSL_SUCCESS)
        goto out;
    double smax = gsl_vector_get(S, 0), smin = gsl_vector_get(S, p - 1);
    res->cond = smin > 0 ? smax / smin : FES_INF;
    double sigma2 = res->G * (double)n / (double)(n - p); /* SSE/(N - p) */
    double cov[FES_IP_COUNT][FES_IP_COUNT];
    for (size_t i = 0; i < p; i++)
        for (size_t j = 0; j < p; j++) {
            double c = 0;
            for (size_t k = 0; k < p; k++) {
                double sk = gsl_vector_get(S, k);
                if (sk > smax * SINGULAR)
                    c += gsl_matrix_get(V, i, k) * gsl_matrix_get(V, j, k) / (sk * sk);
            }
            cov[i][j] = d[i] > 0 && d[j] > 0 ? sigma2 * c / (d[i] * d[j]) : FES_INF;
        }
    for (size_t k = 0; k < p; k++) {
        double sk = gsl_vector_get(S, k);
        if (!(sk > smax * SINGULAR))
            for (size_t i = 0; i < p; i++)
                if (fabs(gsl_matrix_get(V, i, k)) > 0.1)
                    res->flags[i] |= FES_FIT_UNDETERMINED;
    }
    for (size_t i = 0; i < p; i++) {
        if (!(d[i] > 0))
            res->flags[i] |= FES_FIT_UNDETERMINED; /* the force does not depend on it */
        res->se[i] = (res->flags[i] & FES_FIT_UNDETERMINED) ? FES_INF : sqrt(cov[i][i]);
        for (size_t j = 0; j < p; j++)
            if (i != j)
                res->corr[i][j] = cov[i][j] / sqrt(cov[i][i] * cov[j][j]);
    }
out:
    fes_free(base);
    fes_free(col);
    gsl_matrix_free(J);
    gsl_matrix_free(V);
    gsl_vector_free(S);
    gsl_vector_free(work);
    return rc;
}

static void set_flags(const fes_ident *id, fes_fit_result *res)
{
    const size_t p = id->nfree;
    for (size_t i = 0; i < p; i++) {
        double range = id->ub[i] - id->lb[i];
        if (res->x[i] - id->lb[i] <= 1e-6 * range || id->ub[i] - res->x[i] <= 1e-6 * range)
            res->flags[i] |= FES_FIT_AT_BOUND;
        if (isfinite(res->se[i]) ? res->se[i] > 0.5 * fabs(res->x[i]) : !isnan(res->se[i]))
            res->flags[i] |= FES_FIT_LARGE_SE;
        for (size_t j = 0; j < p; j++)
            if (j != i && fabs(res->corr[i][j]) > 0.99)
                res->flags[i] |= FES_FIT_CORRELATED;
    }
}

/* ---- the driver ---- */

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
}

void fes_fit_options_paper(fes_fit_options *o)
{
    fes_fit_options_init(o);
    o->variant = FES_PSO_PAPER;
    o->refine_lm = 0;
    o->space = FES_FIT_SPACE_LINEAR;
}

void fes_fit_result_release(fes_fit_result *res)
{
    if (!res)
        return;
    fes_free(res->runs);
    res->runs = NULL;
    res->nruns = 0;
}

static size_t team_size(size_t requested)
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
            lm_polish(w->ws, sp, o->lm_max_iter, run->x, &run->G, &run->evals, &oom);
    return oom ? FES_FAIL(FES_ENOMEM) : FES_OK;
}

/* The best run, the statistics over the runs, the standard errors and the
 * flags, once res->runs holds every run of id. ws is a workspace of id. */
static int finish(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                  fes_ident_ws *ws, fes_error *err)
{
    const size_t p = id->nfree;
    size_t best = 0;
    res->evals = 0;
    for (size_t r = 0; r < o->runs; r++) {
        res->evals += res->runs[r].evals;
        if (res->runs[r].G < res->runs[best].G || !isfinite(res->runs[best].G))
            best = r;
    }
    if (!isfinite(res->runs[best].G))
        return fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0,
                             "no parameter set in the bounds gave a finite simulation");
    memcpy(res->which, id->which, p * sizeof *res->which);
    memcpy(res->x, res->runs[best].x, p * sizeof *res->x);
    res->G = res->runs[best].G;
    fes_ident_params(id, res->x, &res->params, &res->offset_n);
    /* statistics over the runs */
    double *col = fes_malloc(o->runs * sizeof *col);
    if (!col)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    for (size_t i = 0; i <= p; i++) {
        for (size_t r = 0; r < o->runs; r++)
            col[r] = i < p ? res->runs[r].x[i] : res->runs[r].G;
        double m = gsl_stats_mean(col, 1, o->runs);
        double sd = o->runs > 1 ? gsl_stats_sd(col, 1, o->runs) : FES_NAN;
        if (i < p) {
            res->mean[i] = m;
            res->sd[i] = sd;
        } else {
            res->G_mean = m;
            res->G_sd = sd;
        }
    }
    fes_free(col);
    if (o->refine_lm) {
        int erc = estimate_errors(ws, res);
        if (erc < 0)
            return fes_error_set(err, erc, NULL, 0, "out of memory");
    } else {
        for (size_t i = 0; i < p; i++) {
            res->se[i] = FES_NAN;
            for (size_t j = 0; j < p; j++)
                res->corr[i][j] = i == j ? 1.0 : FES_NAN;
        }
        res->cond = FES_NAN;
    }
    set_flags(id, res);
    return FES_OK;
}

/* Every quantity searched at once on every sample (the paper's way). */
static int fit_plain(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                     fes_error *err)
{
    const size_t p = id->nfree;
    /* Independent runs are the unit of parallel work: no barrier inside a
     * run, so a busy core slows a fit down gracefully (a barrier per PSO
     * iteration made it ten times slower than serial on a loaded machine). */
    size_t nth = team_size(o->n_threads);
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
    rc = finish(id, o, res, wk[0].ws, err);
out:
    if (wk)
        for (size_t t = 0; t < nth; t++) {
            fes_ident_ws_free(wk[t].ws);
            fes_pso_free(wk[t].pso);
        }
    fes_free(wk);
    return rc;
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
    rc = fit_plain(f, &o1, &r1, err);
    size_t nth = team_size(o->n_threads);
    fes_ident_ws **ws = NULL;
    size_t *lead = NULL, *todo = NULL, ntodo = 0;
    if (rc < 0)
        goto out;
    res->nruns = o->runs;
    res->nfree = p;
    res->n_samples = id->n_samples;
    res->runs = fes_calloc(o->runs, sizeof *res->runs);
    lead = fes_calloc(o->runs, sizeof *lead);
    todo = fes_calloc(o->runs, sizeof *todo);
    if (!res->runs || !lead || !todo) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    /* Stage 2 starts: stage 1's values, the model's fatigue values. */
    for (size_t r = 0; r < o->runs; r++) {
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
        fes_fit_run *run = &res->runs[todo[i]];
        double g;
        fes_ident_cost(run->x, w, &g);
        run->evals++;
        run->G = isfinite(g) ? g : FES_INF;
        int o_oom = 0;
        run->lm_iters += lm_polish(w, &sp, o->lm_max_iter, run->x, &run->G, &run->evals, &o_oom);
        oom |= o_oom;
    }
    if (oom) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    for (size_t r = 0; r < o->runs; r++)
        if (lead[r] != r) {
            const fes_fit_run *l = &res->runs[lead[r]];
            memcpy(res->runs[r].x, l->x, sizeof l->x);
            res->runs[r].G = l->G;
        }
    rc = finish(id, o, res, ws[0], err);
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
    return fit_plain(id, o, res, err);
}

void fes_fit_score_compute(const double *data, const double *model, size_t n, fes_fit_score *s)
{
    memset(s, 0, sizeof *s);
    s->n = n;
    if (n == 0)
        return;
    double mean = 0, sse = 0, sst = 0;
    s->peak_data = -FES_INF;
    s->peak_model = -FES_INF;
    for (size_t k = 0; k < n; k++)
        mean += data[k];
    mean /= (double)n;
    for (size_t k = 0; k < n; k++) {
        double d = model[k] - data[k];
        sse += d * d;
        sst += (data[k] - mean) * (data[k] - mean);
        if (data[k] > s->peak_data)
            s->peak_data = data[k];
        if (model[k] > s->peak_model)
            s->peak_model = model[k];
    }
    s->mse = sse / (double)n;
    s->rmse = sqrt(s->mse);
    s->r2 = sst > 0 ? 1.0 - sse / sst : FES_NAN;
    s->peak_err = s->peak_model - s->peak_data;
    s->peak_err_pct = s->peak_data != 0 ? 100.0 * s->peak_err / fabs(s->peak_data) : FES_NAN;
}
