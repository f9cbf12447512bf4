/*
 * identify_motion_json.c - what a fit of the knee's angle writes: the
 * force fit's JSON with the objective named in deg^2, the recordings'
 * release angles, the joint's free values in the runs, and the
 * identifiability of the angle residuals (fim.c's information on their
 * Jacobian). See fes/motion.h.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <jansson.h>

#include "fes/design.h"
#include "fes/motion.h"
#include "fes/result_json.h"
#include "fes_internal.h"
#include "identify_internal.h"

/* JSON has no NaN or infinity: a number that is not finite is unknown. */
static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static void set(json_t *o, const char *key, json_t *v, int *bad)
{
    if (!v || json_object_set_new(o, key, v) < 0)
        *bad = 1;
}

/* Move o's key `from` to `to` (if present). */
static void rename_key(json_t *o, const char *from, const char *to, int *bad)
{
    json_t *v = json_object_get(o, from);
    if (!v)
        return;
    if (json_object_set(o, to, v) < 0)
        *bad = 1;
    json_object_del(o, from);
}

/* The joint's free values of x, under the joint block's keys, into o. */
static void joint_values(const fes_ident *id, const double *x, json_t *o, int *bad)
{
    for (size_t k = 0; k < id->nfree; k++)
        if (fes_iparam_in_joint_block(id->which[k]))
            set(o,
                id->which[k] == FES_IP_DAMPING   ? "damping_nms_per_rad"
                : id->which[k] == FES_IP_THETA0 ? "theta0_deg"
                                                : "passive_scale",
                num(x[k]), bad);
}

/* The angle at every sample of every recording for the identifiability's
 * free values (a subset of the fit's, the others at the fit's values). */
typedef struct angle_model {
    fes_ident_ws *ws;
    const double *x;       /* the fit's free values */
    const size_t *idx;     /* the information's k-th is the fit's idx[k]-th */
    size_t p;
} angle_model;

static int angle_values(void *ctx, const double *v, double *out)
{
    const angle_model *m = ctx;
    const fes_ident *id = m->ws->id;
    double x[FES_IP_COUNT];
    memcpy(x, m->x, id->nfree * sizeof *x);
    for (size_t k = 0; k < m->p; k++)
        x[m->idx[k]] = v[k];
    for (size_t r = 0, off = 0; r < id->nrec; off += id->rec[r].n, r++) {
        int rc = fes_ident_predict(m->ws, x, r, out + off);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

/* The identifiability object, or an error text in *why (and NULL). */
static json_t *identifiability(const fes_ident *id, const fes_fit_result *res, int *oom,
                               char *why, size_t why_len)
{
    fes_fim_setup s;
    memset(&s, 0, sizeof s);
    s.model = res->params;
    s.r0_tie = id->r0_tie;
    s.dt_max_ms = id->dt_ms;
    size_t idx[FES_IP_COUNT];
    for (size_t k = 0; k < res->nfree; k++) {
        /* log coordinates: positive values only (not a fatigue rate) */
        const int i = res->which[k];
        if (i == FES_IP_ALPHA_A || i == FES_IP_ALPHA_TAU1 || i == FES_IP_ALPHA_KM ||
            i == FES_IP_IS || i == FES_IP_CR || !(res->x[k] > 0))
            continue;
        idx[s.nfree] = k;
        s.which[s.nfree] = i;
        s.value[s.nfree++] = res->x[k];
    }
    if (s.nfree == 0) {
        snprintf(why, why_len, "no free parameter with a positive value (log coordinates)");
        return NULL;
    }
    const size_t n = id->n_samples, p = s.nfree;
    fes_ident_ws *ws = fes_ident_ws_alloc(id);
    double *work = fes_malloc(n * (p + 2) * sizeof *work);
    double M[FES_IP_COUNT * FES_IP_COUNT];
    memset(M, 0, sizeof M);
    json_t *obj = NULL;
    if (!ws || !work) {
        *oom = 1;
        goto out;
    }
    angle_model am = {ws, res->x, idx, p};
    fes_error err;
    fes_error_clear(&err);
    if (fes_fim_add_fd(&s, angle_values, &am, n, work, M, &err) < 0) {
        snprintf(why, why_len, "%s", err.msg);
        goto out;
    }
    /* the fit's residual as the noise; a noise-free recording's 0 as 1 deg */
    const double sd = res->G > 0 && isfinite(res->G) ? sqrt(res->G) : 1.0;
    fes_fim_stats st;
    if (fes_fim_stats_compute(&s, M, sd, &st, &err) < 0) {
        *oom = err.code == FES_ENOMEM;
        snprintf(why, why_len, "%s", err.msg);
        goto out;
    }
    int bad = 0;
    json_t *params = json_array();
    obj = json_object();
    for (size_t k = 0; params && k < p; k++)
        if (json_array_append_new(params, json_string(fes_fim_name(&s, k))) < 0)
            bad = 1;
    set(obj, "noise_sd_deg", num(sd), &bad);
    set(obj, "parameters", params, &bad);
    if (!obj || fes_fim_stats_json(&s, &st, obj) < 0)
        bad = 1;
    set(obj, "design", json_null(), &bad);
    if (bad) {
        json_decref(obj);
        obj = NULL;
        *oom = 1;
    }
out:
    fes_free(work);
    fes_ident_ws_free(ws);
    return obj;
}

int fes_fit_motion_json(const fes_ident *id, const fes_fit_options *o, const fes_fit_result *res,
                        double seconds, json_t *root)
{
    if (!root)
        return FES_FAIL(FES_ENOMEM);
    int rc = fes_fit_result_json(id, o, res, seconds, root);
    if (rc < 0)
        return rc;
    int bad = 0;
    /* the objective is the angle's: no newton in its name */
    rename_key(root, "G", "mse_deg2", &bad);
    rename_key(root, "rmse", "rmse_deg", &bad);
    rename_key(root, "G_mean", "mse_deg2_mean", &bad);
    rename_key(root, "G_sd", "mse_deg2_sd", &bad);
    set(root, "observable", json_string("theta_deg"), &bad);
    const int th_free = fes_ident_theta0_free(id);
    json_t *th = json_array();
    for (size_t r = 0; th && r < id->nrec; r++)
        if (json_array_append_new(th, num(th_free ? res->params.joint.theta0_deg
                                                  : id->rec[r].theta0_deg)) < 0)
            bad = 1;
    set(root, "theta0_deg", th, &bad);
    /* the model starts where the first recording did, so that it replays it
     * (a free theta0 is the block's already) */
    json_t *jb = json_object_get(root, "joint");
    if (jb && id->nrec > 0) {
        if (!th_free)
            set(jb, "theta0_deg", num(id->rec[0].theta0_deg), &bad);
        set(jb, "omega0_deg_s", json_real(0.0), &bad);
    }
    json_t *runs = json_object_get(root, "runs");
    for (size_t r = 0; r < json_array_size(runs) && r < res->nruns; r++) {
        json_t *jr = json_array_get(runs, r);
        rename_key(jr, "G", "mse_deg2", &bad);
        rename_key(jr, "G_pso", "mse_deg2_pso", &bad);
        joint_values(id, res->runs[r].x, json_object_get(jr, "params"), &bad);
    }
    json_t *mean = json_object_get(root, "mean");
    if (mean)
        joint_values(id, res->mean, mean, &bad);
    if (o->refine_lm && !bad) {
        char why[sizeof ((fes_error *)0)->msg];
        int oom = 0;
        json_t *ij = identifiability(id, res, &oom, why, sizeof why);
        if (oom)
            return FES_FAIL(FES_ENOMEM);
        set(root, "identifiability", ij ? ij : json_null(), &bad);
        if (!ij)
            set(root, "identifiability_error", json_string(why), &bad);
    }
    return bad ? FES_FAIL(FES_ENOMEM) : FES_OK;
}
