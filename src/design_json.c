/*
 * design_json.c - the information's figures, a plan and a fit's
 * identifiability as JSON (see fes/design.h): fes design --json and fes
 * identify --json's "identifiability" both come from here.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <jansson.h>

#include "fes/design.h"
#include "fes_internal.h"
#include "identify_internal.h"

/* JSON has no NaN or infinity: a number that is not finite is unknown. */
static json_t *num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

static void set(json_t *o, const char *key, json_t *v, int *bad)
{
    if (!v || json_object_set_new(o, key, v) < 0)
        *bad = 1;
}

int fes_fim_stats_json(const fes_fim_setup *s, const fes_fim_stats *st, json_t *obj)
{
    int bad = !obj;
    json_t *se = json_object(), *corr = json_object();
    for (size_t a = 0; se && corr && a < s->nfree; a++) {
        set(se, fes_fim_name(s, a), num(st->se[a]), &bad);
        json_t *row = json_object();
        for (size_t b = 0; row && b < s->nfree; b++)
            set(row, fes_fim_name(s, b), num(st->corr[a][b]), &bad);
        set(corr, fes_fim_name(s, a), row, &bad);
    }
    if (bad) {
        json_decref(se);
        json_decref(corr);
        return FES_FAIL(FES_ENOMEM);
    }
    set(obj, "d_criterion", num(st->d_criterion), &bad);
    set(obj, "predicted_se", se, &bad);
    set(obj, "correlation", corr, &bad);
    set(obj, "condition_number", num(st->cond), &bad);
    return bad ? FES_FAIL(FES_ENOMEM) : FES_OK;
}

json_t *fes_design_json(const fes_fim_setup *s, const fes_design_options *o,
                        const fes_design_result *res, json_t *compare)
{
    json_t *root = json_object(), *trains = json_array(), *freej = json_array(),
           *peak = json_array();
    int bad = !root || !trains || !freej || !peak;
    for (size_t i = 0; !bad && i < res->ntrains; i++) {
        if (json_array_append_new(trains, json_string(res->train[i].spec)) < 0 ||
            json_array_append_new(peak, num(res->train[i].peak_n)) < 0)
            bad = 1;
    }
    for (size_t k = 0; !bad && k < s->nfree; k++)
        if (json_array_append_new(freej, json_string(fes_fim_name(s, k))) < 0)
            bad = 1;
    if (bad) {
        json_decref(root);
        json_decref(trains);
        json_decref(freej);
        json_decref(peak);
        json_decref(compare);
        return NULL;
    }
    set(root, "trains", trains, &bad);
    set(root, "free", freej, &bad);
    if (fes_fim_stats_json(s, &res->stats, root) < 0)
        bad = 1;
    set(root, "train_ms", num(res->train_ms), &bad);
    set(root, "noise_sd_n", num(o->noise_sd_n), &bad);
    set(root, "peak_force_n", peak, &bad);
    if (s->model.has_fatigue)
        set(root, "fatigue_loss", num(res->fatigue_loss), &bad);
    if (compare)
        set(root, "compare", compare, &bad);
    if (bad) {
        json_decref(root);
        return NULL;
    }
    return root;
}

/* ---- identifiability of a fit ---- */

/* A free value whose information the fit can give: positive, with a
 * propagated sensitivity. */
static int covered(const fes_fit_result *res, size_t k)
{
    int i = res->which[k];
    if (i == FES_IP_OFFSET || i == FES_IP_ALPHA_A || i == FES_IP_ALPHA_TAU1 ||
        i == FES_IP_ALPHA_KM)
        return 0;
    return fes_sens_supported(&res->params, i) && res->x[k] > 0;
}

/* The recordings' train time and least pulse interval (a doublet's 5 ms
 * excepted). */
static void record_times(const fes_ident *id, double *train_ms, double *ipi_min)
{
    double total = 0.0, least = FES_INF;
    for (size_t r = 0; r < id->nrec; r++) {
        const fes_train *tr = id->rec[r].tr;
        if (tr->n == 0)
            continue;
        double span = tr->t_ms[tr->n - 1] - tr->t_ms[0];
        if (tr->n >= 2)
            span += tr->t_ms[tr->n - 1] - tr->t_ms[tr->n - 2];
        total += span;
        for (size_t i = 1; i < tr->n; i++) {
            double d = tr->t_ms[i] - tr->t_ms[i - 1];
            if (d > FES_DOUBLET_MS + 1e-9 && d < least)
                least = d;
        }
    }
    *train_ms = total;
    *ipi_min = least < FES_DESIGN_IPI_LO_MS ? FES_DESIGN_IPI_LO_MS
               : least > FES_DESIGN_IPI_HI_MS ? FES_DESIGN_IPI_HI_MS
                                               : least;
}

static int fail_json(json_t *root, const char *msg)
{
    int bad = 0;
    set(root, "identifiability", json_null(), &bad);
    set(root, "identifiability_error", json_string(msg), &bad);
    return bad ? FES_FAIL(FES_ENOMEM) : FES_OK;
}

static json_t *warnings_of(json_t *root)
{
    json_t *w = json_object_get(root, "warnings");
    if (json_is_array(w))
        return w;
    w = json_array();
    if (w && json_object_set_new(root, "warnings", w) < 0)
        return NULL;
    return w;
}

int fes_identifiability_json(const fes_ident *id, const fes_fit_result *res, json_t *root)
{
    if (!root)
        return FES_FAIL(FES_ENOMEM);
    int which[FES_IP_COUNT];
    size_t idx[FES_IP_COUNT], p = 0;
    for (size_t k = 0; k < res->nfree; k++)
        if (covered(res, k)) {
            idx[p] = k;
            which[p++] = res->which[k];
        }
    if (p == 0)
        return fail_json(root, "no free parameter with a sensitivity in log coordinates");
    fes_fim_setup s;
    fes_error err;
    fes_error_clear(&err);
    if (fes_fim_setup_init(&s, &res->params, which, p, id->r0_tie, id->dt_ms, &err) < 0)
        return fail_json(root, err.msg);
    double M[FES_IP_COUNT * FES_IP_COUNT];
    memset(M, 0, sizeof M);
    double *work = fes_malloc(id->max_n * (p + 1) * sizeof *work);
    if (!work)
        return FES_FAIL(FES_ENOMEM);
    int rc = FES_OK;
    for (size_t r = 0; r < id->nrec && rc >= 0; r++)
        rc = fes_fim_add(&s, id->rec[r].tr, id->rec[r].t_ms, id->rec[r].n, work, M, NULL, &err);
    fes_free(work);
    if (rc < 0)
        return rc == FES_ENOMEM ? rc : fail_json(root, err.msg);
    const double sd = res->G > 0 && isfinite(res->G) ? sqrt(res->G) : FES_FIM_SD_DEFAULT_N;
    fes_fim_stats now, des;
    memset(&des, 0, sizeof des);
    if ((rc = fes_fim_stats_compute(&s, M, sd, &now, &err)) < 0)
        return rc;
    double train_ms, ipi_min;
    record_times(id, &train_ms, &ipi_min);
    fes_design_options o;
    fes_design_options_init(&o);
    o.budget_ms = train_ms;
    o.noise_sd_n = sd;
    o.ipi_min_ms = ipi_min;
    o.refine = 0;
    fes_design_result dr;
    int have_design = train_ms >= FES_DESIGN_DUR_LO_MS &&
                      fes_design_run(&s, &o, NULL, &dr, &err) == FES_OK;
    if (have_design)
        des = dr.stats;
    int bad = 0;
    json_t *obj = json_object(), *params = json_array(), *design = NULL;
    if (!obj || !params) {
        json_decref(obj);
        json_decref(params);
        if (have_design)
            fes_design_result_release(&dr);
        return FES_FAIL(FES_ENOMEM);
    }
    for (size_t k = 0; k < p; k++)
        if (json_array_append_new(params, json_string(fes_fim_name(&s, k))) < 0)
            bad = 1;
    set(obj, "noise_sd_n", num(sd), &bad);
    set(obj, "parameters", params, &bad);
    if (fes_fim_stats_json(&s, &now, obj) < 0)
        bad = 1;
    json_object_del(obj, "correlation");
    set(obj, "train_ms", num(train_ms), &bad);
    if (have_design) {
        design = json_object();
        json_t *tr = json_array(), *se = json_object(), *shrink = json_object();
        bad |= !design || !tr || !se || !shrink;
        for (size_t i = 0; !bad && i < dr.ntrains; i++)
            bad |= json_array_append_new(tr, json_string(dr.train[i].spec)) < 0;
        for (size_t k = 0; !bad && k < p; k++) {
            set(se, fes_fim_name(&s, k), num(des.se[k]), &bad);
            set(shrink, fes_fim_name(&s, k), num(des.se[k] / now.se[k]), &bad);
        }
        set(design, "trains", tr, &bad);
        set(design, "ipi_min_ms", num(ipi_min), &bad);
        set(design, "train_ms", num(dr.train_ms), &bad);
        set(design, "predicted_se", se, &bad);
        set(design, "shrink", shrink, &bad);
        set(obj, "design", design, &bad);
        fes_design_result_release(&dr);
    } else {
        set(obj, "design", json_null(), &bad);
    }
    set(root, "identifiability", obj, &bad);
    json_t *warn = bad ? NULL : warnings_of(root);
    bad |= !warn;
    for (size_t k = 0; !bad && k < p; k++) {
        const int fl = res->flags[idx[k]];
        const double rel = now.rel_se[k];
        if (!now.singular && rel <= 0.5 &&
            !(fl & (FES_FIT_AT_BOUND | FES_FIT_UNDETERMINED | FES_FIT_CORRELATED)))
            continue;
        char why[160], gain[200], line[512];
        if (now.singular)
            snprintf(why, sizeof why, "the information of the recordings is singular");
        else
            snprintf(why, sizeof why, "predicted se %.3g, %.0f %% of its value%s", now.se[k],
                     100.0 * rel,
                     fl & FES_FIT_AT_BOUND     ? ", on its search bound"
                     : fl & FES_FIT_CORRELATED ? ", correlated beyond 0.99 with another"
                                               : "");
        if (have_design && isfinite(des.se[k]) && isfinite(now.se[k]))
            snprintf(gain, sizeof gain,
                     "a designed protocol of the same train time (%.0f ms) would shrink its se "
                     "%.3g-fold",
                     train_ms, now.se[k] / des.se[k]);
        else if (have_design && isfinite(des.se[k]))
            snprintf(gain, sizeof gain,
                     "a designed protocol of the same train time (%.0f ms) would determine it "
                     "(se %.3g)",
                     train_ms, des.se[k]);
        else
            snprintf(gain, sizeof gain, "a designed protocol may determine it");
        snprintf(line, sizeof line,
                 "%s: the data do not determine it (%s); %s: run fes design with this JSON as "
                 "--model and --budget %.0f to get its trains",
                 fes_fim_name(&s, k), why, gain, train_ms > 200 ? train_ms : 200.0);
        bad |= json_array_append_new(warn, json_string(line)) < 0;
    }
    return bad ? FES_FAIL(FES_ENOMEM) : FES_OK;
}
