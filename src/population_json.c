/*
 * population_json.c - a population's result as JSON (fes_population_json
 * of fes/population.h): one writer for `fes study population --json` and
 * fes.population.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>

#include <jansson.h>

#include "fes/model_json.h"
#include "fes/population.h"

/* JSON has no NaN: a number that is not finite is unknown (null). */
static json_t *jnum(double v) { return isfinite(v) ? json_real(v) : json_null(); }

/* Add v under key, remembering a failure (v NULL or no memory). */
static void put(json_t *o, const char *key, json_t *v, int *bad)
{
    if (!v || json_object_set_new(o, key, v) < 0)
        *bad = 1;
}

/* The drawn values of subject s by name. */
static json_t *params_json(const fes_population *pop, const fes_pop_subject *s, int *bad)
{
    json_t *j = json_object();
    if (!j) {
        *bad = 1;
        return NULL;
    }
    for (size_t k = 0; k < fes_population_n_drawn(pop); k++)
        put(j, fes_iparam_name(fes_population_model(pop), fes_population_drawn(pop, k)),
            jnum(s->x[k]), bad);
    if (s->pool_row != SIZE_MAX)
        put(j, "pool_row", json_integer((json_int_t)s->pool_row), bad);
    return j;
}

/* Scenario sc over the subjects. */
static json_t *scenario_json(const fes_population *pop, const fes_pop_subject *subjects,
                             size_t n, int sc, int *bad)
{
    json_t *j = json_object();
    if (!j) {
        *bad = 1;
        return NULL;
    }
    size_t n_failed = 0;
    for (int m = 0; m < FES_POP_NMETRIC; m++) {
        fes_pop_stat st;
        if (fes_population_stats(subjects, n, sc, m, &st, &n_failed) < 0) {
            *bad = 1;
            break;
        }
        json_t *jm = json_object(), *jw = json_object();
        if (!jm || !jw) {
            json_decref(jm);
            json_decref(jw);
            *bad = 1;
            break;
        }
        put(jm, "median", jnum(st.median), bad);
        put(jm, "p5", jnum(st.p5), bad);
        put(jm, "p95", jnum(st.p95), bad);
        put(jw, "subject", st.n ? json_integer((json_int_t)st.worst_subject) : json_null(), bad);
        put(jw, "value", jnum(st.worst), bad);
        /* the worst subject's parameters: subjects are 0 .. n-1 in order */
        put(jw, "params",
            st.n && st.worst_subject < n ? params_json(pop, &subjects[st.worst_subject], bad)
                                         : json_null(),
            bad);
        put(jm, "worst", jw, bad);
        put(jm, "n", json_integer((json_int_t)st.n), bad);
        put(j, fes_population_metric_name(pop, m), jm, bad);
    }
    json_t *jf = json_array();
    if (!jf)
        *bad = 1;
    for (size_t k = 0; jf && k < n; k++)
        if (subjects[k].status[sc] != FES_POP_OK &&
            json_array_append_new(jf, json_integer((json_int_t)subjects[k].index)) < 0)
            *bad = 1;
    put(j, "failed", jf, bad);
    put(j, "n_failed", json_integer((json_int_t)n_failed), bad);
    return j;
}

json_t *fes_population_json(const fes_population *pop, const fes_pop_subject *subjects,
                            size_t n, const char *ref_text)
{
    const fes_pop_options *o = fes_population_options(pop);
    if (!o)
        return NULL;
    int bad = 0;
    json_t *root = json_object(), *spread = json_object(), *scen = json_object();
    if (!root || !spread || !scen) {
        json_decref(root);
        json_decref(spread);
        json_decref(scen);
        return NULL;
    }
    put(root, "subjects", json_integer((json_int_t)n), &bad);
    /* a seed above 2^63 would wrap as a JSON integer: give it as text */
    put(root, "seed",
        o->seed <= INT64_MAX ? json_integer((json_int_t)o->seed)
                             : json_sprintf("%llu", (unsigned long long)o->seed),
        &bad);
    for (size_t k = 0; k < o->n_spread; k++)
        put(spread, fes_iparam_name(fes_population_model(pop), o->spread_which[k]),
            json_real(o->spread_cv[k]), &bad);
    put(root, "spread", spread, &bad);
    json_t *corr = json_object();
    for (size_t k = 0; corr && k < o->n_corr; k++) {
        const fes_params *m = fes_population_model(pop);
        json_t *key = json_sprintf("%s:%s", fes_iparam_name(m, o->corr_a[k]),
                                   fes_iparam_name(m, o->corr_b[k]));
        if (!key)
            bad = 1;
        else
            put(corr, json_string_value(key), json_real(o->corr_r[k]), &bad);
        json_decref(key);
    }
    put(root, "correlation", corr, &bad);
    if (o->n_pool) {
        json_t *cols = json_array();
        for (size_t c = 0; cols && c < o->pool_cols; c++)
            if (json_array_append_new(cols, json_string(fes_iparam_name(
                                                fes_population_model(pop), o->pool_which[c]))) < 0)
                bad = 1;
        put(root, "pool",
            cols ? json_pack("{s:I,s:o}", "subjects", (json_int_t)o->n_pool, "columns", cols)
                 : NULL,
            &bad);
    }
    put(root, "model", fes_model_json(fes_population_model(pop)), &bad);
    put(root, "ref", json_string(ref_text ? ref_text : ""), &bad);
    put(root, "period_ms", json_real(o->period_ms), &bad);
    put(root, "fatigue", json_boolean(fes_population_model(pop)->has_fatigue), &bad);
    if (o->angle) { /* the knee's angle loop: the reference and the metrics in degrees */
        put(root, "ref_angle", json_true(), &bad);
        put(root, "angle_min_deg", json_real(o->angle_min_deg), &bad);
    }
    if (o->run[FES_POP_PID])
        put(root, "gains", fes_gains_json(&o->gains), &bad);
    for (int sc = 0; sc < FES_POP_NSCEN; sc++)
        if (o->run[sc])
            put(scen, fes_pop_scenario_name(sc), scenario_json(pop, subjects, n, sc, &bad),
                &bad);
    put(root, "scenarios", scen, &bad);
    if (bad) {
        json_decref(root);
        return NULL;
    }
    return root;
}
