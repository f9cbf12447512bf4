/*
 * identify_problem.c - the identification problem: the quantities a fit may
 * free and their default bounds, the recordings, the free set and its
 * bounds, and the objective G (Eq. 6) with its workspace (see
 * fes/identify.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "identify_internal.h"

const char *const fes_iparam_names[FES_IP_COUNT] = {
    "A",       "tau1",      "tau2",    "Km", "R0", "tau_c", "alpha_A", "alpha_tau1",
    "alpha_Km", "tau_fat", "ar",       "bs", "Is", "cr",    "offset", "pd0", "pdt",
    "damping", "passive_scale", "theta0"};
const char *const fes_iparam_units[FES_IP_COUNT] = {
    "N/ms", "ms", "ms", "", "", "ms", "ms^-2", "N^-1", "ms^-1 N^-1", "ms", "", "mA^-1", "mA", "",
    "N", "us", "us", "N m s/rad", "", "deg"};

static const double default_lb[FES_IP_COUNT] = {0.05, 1.0,   0.0,   0.005, 1.0,   1.0,  -1e-5, -1e-4,
                                                -1e-6, 1e3, 0.01, 1e-4,  0.0,  -1.0, -100.0,
                                                0.0,   5.0,   1e-3, 0.01, -180.0};
static const double default_ub[FES_IP_COUNT] = {20.0, 500.0, 1000.0, 5.0, 5.0,  200.0, 1e-6, 1e-3,
                                                1e-6, 1e7,   5.0,    1.0, 200.0, 3.0,  100.0,
                                                400.0, 2000.0, 20.0, 10.0, 180.0};

const int fes_iparam_free_order[6] = {FES_IP_A,  FES_IP_TAU1, FES_IP_TAU2,
                                      FES_IP_KM, FES_IP_R0,   FES_IP_TAU_C};

int fes_iparam_index(const char *name)
{
    int i = fes_param_index(name);
    if (i >= 0)
        return i;
    static const struct {
        const char *alias;
        int index;
    } aliases[] = {{"tau_fat_ms", FES_IP_TAU_FAT}, {"Is_ma", FES_IP_IS}, {"bs_per_ma", FES_IP_BS},
                   {"offset_n", FES_IP_OFFSET}, {"a_scale", FES_IP_A},
                   {"pd0_us", FES_IP_PD0}, {"pdt_us", FES_IP_PDT},
                   {"damping_nms_per_rad", FES_IP_DAMPING}, {"theta0_deg", FES_IP_THETA0}};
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

const char *fes_iparam_name(const fes_params *p, int i)
{
    if (i < 0 || i >= FES_IP_COUNT)
        return "?";
    return i == FES_IP_A && p && p->has_width ? "a_scale" : fes_iparam_names[i];
}

void fes_iparam_default_bounds(int i, double *lb, double *ub)
{
    *lb = default_lb[i];
    *ub = default_ub[i];
}

/* ---- the problem ---- */

fes_ident *fes_ident_alloc(void)
{
    fes_ident *id = fes_calloc(1, sizeof *id);
    if (!id)
        return NULL;
    fes_params_preset("paper", &id->model);
    id->r0_tie = 1;
    fes_ident_set_free(id, fes_iparam_free_order, 4, NULL); /* the paper's four */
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

/* The angle observable's checks of a recording: every angle within the
 * joint's range, no pulse before the release (the first sample). */
static int check_angles(const char *nm, const fes_train *tr, const double *t_ms,
                        const double *theta_deg, size_t n, fes_error *err)
{
    for (size_t k = 0; k < n; k++)
        if (fabs(theta_deg[k]) > FES_IDENT_ANGLE_MAX_DEG)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 "sample %zu (t = %.9g ms): angle %.9g deg is beyond +-%.9g deg",
                                 k + 1, t_ms[k], theta_deg[k], FES_IDENT_ANGLE_MAX_DEG);
    if (tr->n && tr->t_ms[0] < t_ms[0])
        return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                             "its train's first pulse (%.9g ms) comes before its first sample "
                             "(%.9g ms): the knee is taken at rest at the first sample",
                             tr->t_ms[0], t_ms[0]);
    return FES_OK;
}

int fes_ident_add_record(fes_ident *id, const char *name, const fes_train *tr,
                         const double *t_ms, const double *force_n, size_t n, fes_error *err)
{
    const char *nm = name ? name : "recording";
    const int angle = id->observe == FES_IDENT_ANGLE;
    if (n < 2)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                             "a recording needs at least 2 samples, got %zu", n);
    for (size_t k = 0; k < n; k++) {
        if (!isfinite(t_ms[k]) || !isfinite(force_n[k]))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 angle ? "sample %zu (t = %.9g ms, angle %.9g deg) is not finite"
                                       : "sample %zu (t = %.9g ms, F = %.9g N) is not finite",
                                 k + 1, t_ms[k], force_n[k]);
        if (fabs(t_ms[k]) > FES_LIMIT_RECORD_TIME_MAX_MS)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 "sample %zu: time %.9g ms is beyond +-%.9g ms", k + 1, t_ms[k],
                                 FES_LIMIT_RECORD_TIME_MAX_MS);
        if (k > 0 && !(t_ms[k] > t_ms[k - 1]))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                                 "sample %zu: time %.9g ms does not increase", k + 1, t_ms[k]);
    }
    /* the fit simulates the whole span at every evaluation: bound its work
     * by the limit of every simulation */
    if (t_ms[n - 1] - t_ms[0] > FES_LIMIT_TIME_MAX_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), nm, 0,
                             "the recording spans %.9g ms (%.9g to %.9g ms): the limit is %.9g ms",
                             t_ms[n - 1] - t_ms[0], t_ms[0], t_ms[n - 1], FES_LIMIT_TIME_MAX_MS);
    int rc;
    if (angle && (rc = check_angles(nm, tr, t_ms, force_n, n, err)) < 0)
        return rc;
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
    r.theta0_deg = angle ? fes_ident_release_angle(tr, t_ms, force_n, n) : FES_NAN;
    if (!(r.name = fes_strdup(nm)) || !(r.tr = fes_train_alloc()) ||
        !(r.t_ms = fes_malloc(n * sizeof *r.t_ms)) ||
        !(r.force_n = fes_malloc(n * sizeof *r.force_n))) {
        record_release(&r);
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), nm, 0, "out of memory");
    }
    /* an angle recording on the release's clock: the knee at rest at its
     * first sample, whatever the recording's time origin */
    const double t0 = angle ? t_ms[0] : 0.0;
    rc = t0 != 0.0 ? fes_ident_release_train(r.tr, tr, t0, err) : fes_train_append(r.tr, tr, err);
    if (rc < 0) {
        record_release(&r);
        return rc;
    }
    for (size_t k = 0; k < n; k++)
        r.t_ms[k] = t_ms[k] - t0;
    memcpy(r.force_n, force_n, n * sizeof *force_n);
    id->rec[id->nrec++] = r;
    id->n_samples += n;
    if (n > id->max_n)
        id->max_n = n;
    return FES_OK;
}

size_t fes_ident_record_count(const fes_ident *id) { return id->nrec; }
size_t fes_ident_sample_count(const fes_ident *id) { return id->n_samples; }

static int is_recruitment(int i) { return i >= FES_IP_AR && i <= FES_IP_CR; }
static int is_width(int i) { return i == FES_IP_PD0 || i == FES_IP_PDT; }

static int check_structure(const fes_ident *id, const int *which, size_t n, fes_error *err)
{
    for (size_t k = 0; k < n; k++) {
        if (is_fatigue(which[k]) && !id->model.has_fatigue)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the model has no fatigue block",
                                 fes_iparam_names[which[k]]);
        if (is_width(which[k]) && !id->model.has_width)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the model has no width block",
                                 fes_iparam_names[which[k]]);
        if (is_recruitment(which[k]) && !id->model.has_recruitment)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the model has no recruitment block",
                                 fes_iparam_names[which[k]]);
        if (fes_iparam_in_joint_block(which[k]) && !id->model.has_joint)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the model has no joint block (a joint "
                                 "is fitted from the knee's angle)",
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
                   i == FES_IP_TAU_FAT || i == FES_IP_BS || i == FES_IP_AR || i == FES_IP_PDT;
    if (positive && !(lb > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds %s = %.9g:%.9g: %s must stay > 0", nm, lb, ub, nm);
    if (i == FES_IP_TAU2 && !(lb >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds tau2 = %.9g:%.9g: tau2 must stay >= 0", lb, ub);
    if (i == FES_IP_PD0 && !(lb >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds pd0 = %.9g:%.9g us: pd0 must stay >= 0", lb, ub);
    if (fes_iparam_is_joint(i) && !(lb >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds %s = %.9g:%.9g: %s must stay >= 0", nm, lb, ub, nm);
    if (i == FES_IP_THETA0 && !(lb >= -FES_IDENT_ANGLE_MAX_DEG && ub <= FES_IDENT_ANGLE_MAX_DEG))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "bounds theta0 = %.9g:%.9g deg: theta0 must stay within +-%.9g deg",
                             lb, ub, FES_IDENT_ANGLE_MAX_DEG);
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
    case FES_IP_PD0: p->width.pd0_us = v; break;
    case FES_IP_PDT: p->width.pdt_us = v; break;
    case FES_IP_DAMPING: p->joint.damping_nms_per_rad = v; break;
    case FES_IP_PASSIVE_SCALE: p->joint.passive_scale = v; break;
    case FES_IP_THETA0: p->joint.theta0_deg = v; break;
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
        p->R0 = p->Km + fes_params_r0_offset(p);
    if (offset_n)
        *offset_n = off;
}

/* ---- evaluation ---- */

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
    for (size_t r = 0; r < id->nrec; r++)
        for (size_t k = 0; k < id->rec[r].n; k++) {
            ws->sum_y += id->rec[r].force_n[k];
            ws->sum_yy += id->rec[r].force_n[k] * id->rec[r].force_n[k];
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
    if (id->observe == FES_IDENT_ANGLE)
        return fes_ident_angle_eval(id, &p, rec, out, 0.0, NULL);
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

int fes_ident_cost_bounded(const double *x, fes_ident_ws *ws, double limit_g, double *f_out)
{
    const fes_ident *id = ws->id;
    if (!(limit_g < FES_INF))
        return fes_ident_cost(x, ws, f_out);
    fes_params p;
    double off;
    fes_ident_params(id, x, &p, &off);
    /* Above this sum, sse / N > limit_g whatever the rounding of the division. */
    const double limit = limit_g * (double)id->n_samples * (1.0 + 1e-9);
    double sse = 0.0;
    ws->evals++;
    for (size_t r = 0; r < id->nrec && !(sse > limit); r++) {
        const record *rec = &id->rec[r];
        if (id->observe == FES_IDENT_ANGLE) {
            if (fes_ident_angle_eval(id, &p, rec, NULL, limit, &sse) < 0) {
                *f_out = FES_NAN;
                return 0;
            }
            continue;
        }
        if (fes_sim_sse_sorted(&p, rec->tr, id->dt_ms, rec->t_ms, rec->n, rec->force_n, off, limit,
                               &sse) < 0) {
            *f_out = FES_NAN;
            return 0;
        }
    }
    *f_out = sse / (double)id->n_samples;
    return 0;
}

/* ---- variable projection ---- */

int fes_ident_projectable(const fes_ident *id, fes_ident_vp *vp)
{
    /* With fatigue A changes with F itself (Ding 2003's dA/dt): not linear;
     * nor is the angle in anything. */
    if (id->model.has_fatigue || id->observe == FES_IDENT_ANGLE)
        return 0;
    vp->ka = vp->kc = id->nfree;
    for (size_t k = 0; k < id->nfree; k++) {
        if (id->which[k] == FES_IP_A)
            vp->ka = k;
        if (id->which[k] == FES_IP_OFFSET)
            vp->kc = k;
    }
    size_t nlin = (size_t)(vp->ka < id->nfree) + (size_t)(vp->kc < id->nfree);
    /* the swarm needs something left to search */
    return vp->ka < id->nfree && id->nfree > nlin;
}

/* sum (a f + c - y)^2 from the sums of f, f^2, y, f y, y^2 over n samples */
typedef struct lsums {
    double n, f, ff, y, fy, yy;
} lsums;

static double lsq(const lsums *m, double a, double c)
{
    return m->yy + a * a * m->ff + c * c * m->n + 2.0 * a * c * m->f - 2.0 * a * m->fy -
           2.0 * c * m->y;
}

static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* The best a in [alo, ahi] for c held (the parabola's clipped vertex). */
static double best_a(const lsums *m, double c, double alo, double ahi)
{
    return m->ff > 0 ? clip((m->fy - c * m->f) / m->ff, alo, ahi) : alo;
}

int fes_ident_cost_projected(double *x, fes_ident_ws *ws, const fes_ident_vp *vp, double *f_out)
{
    const fes_ident *id = ws->id;
    const int has_c = vp->kc < id->nfree;
    /* F(t; A) = A F(t; 1) exactly, also after the integrator (docs/identify.md):
     * one simulation at A = 1 gives the force of every A, and the least-squares
     * A (and offset) over every sample of every recording has a closed form. */
    x[vp->ka] = 1.0;
    if (has_c)
        x[vp->kc] = 0.0;
    lsums m = {(double)id->n_samples, 0, 0, ws->sum_y, 0, ws->sum_yy};
    ws->evals++;
    for (size_t r = 0; r < id->nrec; r++) {
        if (fes_ident_predict(ws, x, r, ws->pred) < 0) {
            *f_out = FES_NAN;
            return 0;
        }
        const double *F = id->rec[r].force_n, *P = ws->pred;
        double sf = 0.0, sff = 0.0, sfy = 0.0;
        for (size_t k = 0; k < id->rec[r].n; k++) {
            sf += P[k];
            sff += P[k] * P[k];
            sfy += P[k] * F[k];
        }
        m.f += sf;
        m.ff += sff;
        m.fy += sfy;
    }
    const double alo = id->lb[vp->ka], ahi = id->ub[vp->ka];
    double a, c = 0.0;
    if (!has_c) {
        a = best_a(&m, 0.0, alo, ahi);
    } else {
        /* A convex quadratic on a box: the free minimum if it lies inside,
         * else the best of the four edges' minima. */
        const double clo = id->lb[vp->kc], chi = id->ub[vp->kc];
        double det = m.ff * m.n - m.f * m.f;
        a = det > 0 ? (m.fy * m.n - m.f * m.y) / det : FES_NAN;
        c = det > 0 ? (m.ff * m.y - m.f * m.fy) / det : FES_NAN;
        if (!(a >= alo && a <= ahi && c >= clo && c <= chi)) {
            double best = FES_INF;
            const double cs[2] = {clo, chi}, as[2] = {alo, ahi};
            for (int e = 0; e < 2; e++) {
                double ae = best_a(&m, cs[e], alo, ahi);
                double q = lsq(&m, ae, cs[e]);
                if (q < best) {
                    best = q;
                    a = ae;
                    c = cs[e];
                }
                double ce = clip((m.y - as[e] * m.f) / m.n, clo, chi);
                q = lsq(&m, as[e], ce);
                if (q < best) {
                    best = q;
                    a = as[e];
                    c = ce;
                }
            }
        }
        x[vp->kc] = c;
    }
    x[vp->ka] = a;
    double sse = lsq(&m, a, c);
    *f_out = isfinite(sse) ? (sse > 0 ? sse : 0.0) / (double)id->n_samples : FES_NAN;
    return 0;
}

/* ---- identifiability of the width curve ---- */

void fes_ident_flag_width_curve(const fes_ident *id, fes_fit_result *res)
{
    if (!id->model.has_width)
        return;
    size_t nw = 0, ncurve = 0;
    for (size_t k = 0; k < id->nfree; k++)
        ncurve += id->which[k] == FES_IP_A || is_width(id->which[k]);
    double seen[FES_IP_COUNT];
    for (size_t r = 0; r < id->nrec && nw < ncurve; r++) {
        const fes_train *tr = id->rec[r].tr;
        for (size_t i = 0; i < tr->n && nw < ncurve; i++) {
            double w = fes_train_pulse_width(tr, i);
            size_t j = 0;
            while (j < nw && seen[j] != w)
                j++;
            if (j == nw && isfinite(w))
                seen[nw++] = w;
        }
    }
    if (ncurve < 2 || nw >= ncurve)
        return;
    for (size_t k = 0; k < id->nfree; k++)
        if (id->which[k] == FES_IP_A || is_width(id->which[k])) {
            res->flags[k] |= FES_FIT_UNDETERMINED;
            res->se[k] = FES_INF;
        }
}
