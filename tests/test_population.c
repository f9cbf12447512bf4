/*
 * test_population.c - virtual subjects (fes/population.h): the draw's log
 * sd and median match the CV over many subjects and R0 follows Km; subject
 * i is the same for N = 50 and N = 500, for any chunking and thread count;
 * correlated logarithms correlate as asked (and non-positive-definite
 * correlations are refused); resampling from fitted subjects;
 * the percentiles against a direct computation (and numpy's values); a
 * failed subject counted, listed and left out; bad spreads refused; the
 * knee: each subject's angle loop the same as fes_control's on the drawn
 * muscle with the joint, the names in degrees, a knee needed.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/joint.h"
#include "fes/model.h"
#include "fes/study_protocol.h"
#include "fes/tune.h"
#include "fes/population.h"
#include "test_util.h"

/* A population of n around the paper's muscle on a short reference. */
static fes_population *make(const char *spread, size_t n, int pid, int tuned, int nmpc,
                            const char *ref_text)
{
    fes_params p;
    fes_params_preset("paper", &p);
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = n;
    o.seed = 7;
    o.run[FES_POP_PID] = pid;
    o.run[FES_POP_PID_TUNED] = tuned;
    o.run[FES_POP_NMPC] = nmpc;
    fes_error err;
    assert_int_equal(fes_pop_spread_parse(&o, &p, spread, &err), FES_OK);
    fes_ref *ref = fes_ref_alloc();
    assert_non_null(ref);
    assert_int_equal(fes_ref_parse(ref, ref_text, NULL, NULL, &err), FES_OK);
    fes_population *pop = fes_population_alloc();
    assert_non_null(pop);
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_OK);
    fes_ref_free(ref);
    return pop;
}

static void draw_log_sd_matches_cv(void **state)
{
    (void)state;
    const size_t n = 4000;
    fes_population *pop = make("A=0.3,tau1=0.15", n, 1, 0, 0, "80@100");
    const fes_params *m = fes_population_model(pop);
    double s1[2] = {0, 0}, s2[2] = {0, 0};
    for (size_t i = 0; i < n; i++) {
        fes_params p;
        double x[2];
        assert_int_equal(fes_population_draw(pop, i, &p, x, NULL), FES_OK);
        fes_assert_abs(p.A, x[0], 0);
        fes_assert_abs(p.tau1_ms, x[1], 0);
        fes_assert_rel(p.R0 - p.Km, m->R0 - m->Km, 1e-12); /* R0 follows Km... */
        fes_assert_abs(p.Km, m->Km, 0);                    /* ...here unchanged */
        fes_assert_abs(p.tau2_ms, m->tau2_ms, 0);
        double l[2] = {log(p.A / m->A), log(p.tau1_ms / m->tau1_ms)};
        for (int k = 0; k < 2; k++) {
            s1[k] += l[k];
            s2[k] += l[k] * l[k];
        }
    }
    const double cv[2] = {0.3, 0.15};
    for (int k = 0; k < 2; k++) {
        double mean = s1[k] / (double)n;
        double sd = sqrt((s2[k] - (double)n * mean * mean) / (double)(n - 1));
        double want = sqrt(log1p(cv[k] * cv[k]));
        /* the median at the model's value: the mean log within 4 standard errors */
        assert_true(fabs(mean) < 4 * want / sqrt((double)n));
        /* the sd of an sd estimate is sd / sqrt(2 n): 1.1 % here; allow 4 of them */
        fes_assert_rel(sd, want, 4.0 / sqrt(2.0 * (double)n));
    }
    fes_population_free(pop);
}

static void r0_follows_km_unless_named(void **state)
{
    (void)state;
    fes_population *pop = make("Km=0.4", 20, 1, 0, 0, "80@100");
    for (size_t i = 0; i < 20; i++) {
        fes_params p;
        assert_int_equal(fes_population_draw(pop, i, &p, NULL, NULL), FES_OK);
        fes_assert_rel(p.R0, p.Km + FES_R0_KM_OFFSET, 1e-12);
    }
    fes_population_free(pop);
    pop = make("Km=0.4,R0=0.1", 20, 1, 0, 0, "80@100");
    int differ = 0;
    for (size_t i = 0; i < 20; i++) {
        fes_params p;
        assert_int_equal(fes_population_draw(pop, i, &p, NULL, NULL), FES_OK);
        differ |= fabs(p.R0 - (p.Km + FES_R0_KM_OFFSET)) > 1e-6;
    }
    assert_true(differ); /* named: drawn on its own */
    fes_population_free(pop);
}

static int same_subject(const fes_pop_subject *a, const fes_pop_subject *b)
{
    return a->index == b->index && memcmp(a->x, b->x, sizeof a->x) == 0 &&
           memcmp(a->m, b->m, sizeof a->m) == 0 &&
           memcmp(a->status, b->status, sizeof a->status) == 0;
}

static void subject_same_for_any_n_and_chunking(void **state)
{
    (void)state;
    const char *spread = "A=0.3,tau1=0.2,Km=0.3";
    fes_population *small = make(spread, 50, 1, 0, 1, "80@300,130@300");
    fes_population *big = make(spread, 500, 1, 0, 1, "80@300,130@300");
    fes_pop_subject *a = calloc(50, sizeof *a), *b = calloc(50, sizeof *b);
    assert_non_null(a);
    assert_non_null(b);
    fes_error err;
    assert_int_equal(fes_population_run(small, 0, 50, 2, a, &err), FES_OK);
    /* the first 50 of 500, in uneven chunks, backwards, one thread */
    size_t cuts[] = {50, 43, 21, 20, 3, 0};
    for (size_t k = 0; k + 1 < sizeof cuts / sizeof cuts[0]; k++)
        assert_int_equal(
            fes_population_run(big, cuts[k + 1], cuts[k], 1, b + cuts[k + 1], &err), FES_OK);
    for (size_t i = 0; i < 50; i++) {
        assert_int_equal(a[i].index, i);
        assert_true(same_subject(&a[i], &b[i]));
        assert_int_equal(a[i].status[FES_POP_PID], FES_POP_OK);
        assert_true(isfinite(a[i].m[FES_POP_NMPC][FES_POP_MSE]));
        assert_true(isnan(a[i].m[FES_POP_PID_TUNED][FES_POP_MSE])); /* not run */
    }
    /* subjects differ from one another */
    assert_true(a[0].x[0] != a[1].x[0]);
    /* a range beyond the population is refused */
    assert_int_equal(fes_population_run(small, 40, 51, 1, b, &err), FES_EINVAL);
    free(a);
    free(b);
    fes_population_free(small);
    fes_population_free(big);
}

/* A cancel flag set: no subject starts, FES_ECANCELED, out untouched; the
 * same population without it runs (fes_pop_options.cancel is borrowed). */
static void canceled_run_starts_no_subject(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = 8;
    o.run[FES_POP_PID] = 1;
    fes_cancel cancel = 0;
    o.cancel = &cancel;
    fes_error err;
    assert_int_equal(fes_pop_spread_parse(&o, &p, "A=0.2", &err), FES_OK);
    fes_ref *ref = fes_ref_alloc();
    assert_non_null(ref);
    assert_int_equal(fes_ref_parse(ref, "80@200", NULL, NULL, &err), FES_OK);
    fes_population *pop = fes_population_alloc();
    assert_non_null(pop);
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_OK);
    fes_pop_subject out[8], before[8];
    memset(out, 0xab, sizeof out);
    memcpy(before, out, sizeof out);
    atomic_store(&cancel, 1);
    assert_int_equal(fes_population_run(pop, 0, 8, 2, out, &err), FES_ECANCELED);
    assert_memory_equal(out, before, sizeof out);
    atomic_store(&cancel, 0);
    assert_int_equal(fes_population_run(pop, 0, 8, 2, out, &err), FES_OK);
    for (size_t i = 0; i < 8; i++) {
        assert_int_equal(out[i].index, i);
        assert_int_equal(out[i].status[FES_POP_PID], FES_POP_OK);
    }
    fes_population_free(pop);
    fes_ref_free(ref);
}

static void tuned_subject_same_however_split(void **state)
{
    (void)state;
    fes_population *pop = make("A=0.3", 3, 0, 1, 0, "100@200");
    fes_pop_subject a[3], b[3];
    fes_error err;
    assert_int_equal(fes_population_run(pop, 0, 3, 2, a, &err), FES_OK);
    assert_int_equal(fes_population_run(pop, 2, 3, 1, b + 2, &err), FES_OK);
    assert_int_equal(fes_population_run(pop, 0, 2, 1, b, &err), FES_OK);
    for (int i = 0; i < 3; i++) {
        assert_true(same_subject(&a[i], &b[i]));
        assert_true(memcmp(&a[i].tuned, &b[i].tuned, sizeof a[i].tuned) == 0);
        assert_int_equal(a[i].status[FES_POP_PID_TUNED], FES_POP_OK);
        assert_true(a[i].tuned.Kp >= 0 && isfinite(a[i].tuned.Kp));
    }
    /* each subject its own tuning */
    assert_true(a[0].tuned.Kp != a[1].tuned.Kp || a[0].tuned.Ki != a[1].tuned.Ki);
    fes_population_free(pop);
}

/* The knee: subjects drive the preset knee and the pid scenario controls
 * its angle; subject 1's metrics are fes_control's angle loop on its drawn
 * muscle (the same doubles), the tuned gains lie in the angle loop's box,
 * the names are in degrees; without a joint the angle is refused. */
static void knee_subjects_control_the_angle(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2003", &p);
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = 2;
    o.seed = 5;
    o.run[FES_POP_PID] = 1;
    o.run[FES_POP_PID_TUNED] = 1;
    o.gains = (fes_pid_gains){0.0126, 0.0011, 0.24};
    o.angle = 1;
    fes_error err;
    assert_int_equal(fes_pop_spread_parse(&o, &p, "A=0.2,tau1=0.2", &err), FES_OK);
    fes_ref *ref = fes_ref_alloc();
    assert_int_equal(fes_ref_parse(ref, "60@400,45@400", NULL, NULL, &err), FES_OK);
    fes_population *pop = fes_population_alloc();
    /* no joint: refused, naming the knee */
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "knee"));
    assert_int_equal(fes_joint_preset("knee", &o.joint), FES_OK);
    o.has_joint = 1;
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_OK);
    assert_true(fes_population_model(pop)->has_joint);
    fes_pop_subject s[2];
    assert_int_equal(fes_population_run(pop, 0, 2, 1, s, &err), FES_OK);
    fes_params sub;
    assert_int_equal(fes_population_draw(pop, 1, &sub, NULL, NULL), FES_OK);
    assert_true(sub.has_joint);
    fes_control_options co;
    fes_study_loop_safe(&sub, o.period_ms, o.pulse_width_us, &co);
    co.angle = 1;
    co.gains = o.gains;
    fes_control *c = fes_control_alloc();
    assert_int_equal(fes_control_set(c, &sub, ref, &co, &err), FES_OK);
    assert_int_equal(fes_control_run(c), FES_OK);
    fes_control_metrics cm;
    fes_control_get_metrics(c, &cm);
    fes_control_free(c);
    assert_int_equal(s[1].status[FES_POP_PID], FES_POP_OK);
    fes_assert_abs(s[1].m[FES_POP_PID][FES_POP_MSE], cm.mse, 0);
    fes_assert_abs(s[1].m[FES_POP_PID][FES_POP_IAE], cm.iae, 0);
    assert_true(cm.mse > 1 && cm.mse < 1e4); /* deg^2: a knee swung, not newtons */
    fes_tune_options box;
    fes_tune_options_init(&box);
    fes_tune_options_angle(&box);
    for (int i = 0; i < 2; i++) {
        assert_int_equal(s[i].status[FES_POP_PID_TUNED], FES_POP_OK);
        assert_true(s[i].tuned.Kp >= 0 && s[i].tuned.Kp <= box.ub[0]);
        assert_true(s[i].tuned.Kd >= 0 && s[i].tuned.Kd <= box.ub[2]);
        /* the tuned gains beat the given ones on their own subject */
        assert_true(s[i].m[FES_POP_PID_TUNED][FES_POP_MSE] < s[i].m[FES_POP_PID][FES_POP_MSE]);
    }
    assert_string_equal(fes_population_metric_name(pop, FES_POP_MSE), "mse_deg2");
    assert_string_equal(fes_population_metric_name(pop, FES_POP_IAE), "iae_deg_ms");
    char name[96];
    fes_population_column_name(pop, 3, name, sizeof name);
    assert_string_equal(name, "pid_mse_deg2");
    json_t *j = fes_population_json(pop, s, 2, "60@400,45@400");
    assert_non_null(json_object_get(json_object_get(json_object_get(j, "scenarios"), "pid"),
                                    "rmse_deg"));
    assert_true(json_is_true(json_object_get(j, "ref_angle")));
    assert_non_null(json_object_get(json_object_get(j, "model"), "joint"));
    json_decref(j);
    fes_population_free(pop);
    fes_ref_free(ref);
}

/* numpy.percentile's default written out the slow way */
static double direct(const double *v, size_t n, double q)
{
    double *s = malloc(n * sizeof *s);
    memcpy(s, v, n * sizeof *s);
    for (size_t i = 0; i < n; i++) /* selection sort: plain */
        for (size_t j = i + 1; j < n; j++)
            if (s[j] < s[i]) {
                double t = s[i];
                s[i] = s[j];
                s[j] = t;
            }
    double h = q * (double)(n - 1);
    size_t lo = (size_t)h, hi = lo + 1 < n ? lo + 1 : lo;
    double r = s[lo] + (h - (double)lo) * (s[hi] - s[lo]);
    free(s);
    return r;
}

static void percentiles_against_direct(void **state)
{
    (void)state;
    const double four[4] = {1, 2, 3, 4};
    fes_assert_rel(fes_percentile(four, 4, 0.05), 1.15, 1e-14); /* numpy: 1.15 */
    fes_assert_rel(fes_percentile(four, 4, 0.5), 2.5, 1e-14);
    fes_assert_rel(fes_percentile(four, 4, 0.95), 3.85, 1e-14);
    fes_assert_abs(fes_percentile(four, 1, 0.95), 1.0, 0);
    assert_true(isnan(fes_percentile(four, 0, 0.5)));
    const size_t n = 37;
    fes_pop_subject *s = calloc(n, sizeof *s);
    double v[37];
    for (size_t i = 0; i < n; i++) {
        s[i].index = i;
        v[i] = s[i].m[FES_POP_NMPC][FES_POP_IAE] = 100.0 + 37.3 * sin(2.385 * (double)i);
    }
    fes_pop_stat st;
    size_t nf = 99;
    assert_int_equal(fes_population_stats(s, n, FES_POP_NMPC, FES_POP_IAE, &st, &nf), FES_OK);
    assert_int_equal(nf, 0);
    assert_int_equal(st.n, n);
    fes_assert_rel(st.median, direct(v, n, 0.5), 1e-14);
    fes_assert_rel(st.p5, direct(v, n, 0.05), 1e-14);
    fes_assert_rel(st.p95, direct(v, n, 0.95), 1e-14);
    size_t w = 0;
    for (size_t i = 1; i < n; i++)
        if (v[i] > v[w])
            w = i;
    assert_int_equal(st.worst_subject, w);
    fes_assert_abs(st.worst, v[w], 0);
    free(s);
}

static void failed_subject_counted_listed_left_out(void **state)
{
    (void)state;
    /* R0 log-normal around 1.603 with CV 0.6: about one in five below 1,
     * outside the model's range, so those subjects fail */
    const size_t n = 30;
    fes_population *pop = make("R0=0.6", n, 1, 0, 0, "80@200");
    fes_pop_subject *s = calloc(n, sizeof *s);
    fes_error err;
    assert_int_equal(fes_population_run(pop, 0, n, 1, s, &err), FES_OK);
    size_t bad = 0, first_ok = SIZE_MAX;
    double ok_vals[30];
    size_t n_ok = 0;
    for (size_t i = 0; i < n; i++) {
        int fails = s[i].x[0] < 1.0;
        assert_int_equal(s[i].status[FES_POP_PID], fails ? FES_POP_ERROR : FES_POP_OK);
        bad += (size_t)fails;
        if (!fails) {
            ok_vals[n_ok++] = s[i].m[FES_POP_PID][FES_POP_MSE];
            if (first_ok == SIZE_MAX)
                first_ok = i;
        }
    }
    assert_true(bad > 0 && bad < n);
    fes_pop_stat st;
    size_t nf;
    assert_int_equal(fes_population_stats(s, n, FES_POP_PID, FES_POP_MSE, &st, &nf), FES_OK);
    assert_int_equal(nf, bad);
    assert_int_equal(st.n, n - bad);
    fes_assert_rel(st.p95, direct(ok_vals, n_ok, 0.95), 1e-14);
    /* a fault counts as a failure too, its metric left out */
    s[first_ok].status[FES_POP_PID] = FES_POP_FAULT;
    assert_int_equal(fes_population_stats(s, n, FES_POP_PID, FES_POP_MSE, &st, &nf), FES_OK);
    assert_int_equal(nf, bad + 1);
    /* the JSON lists them, ascending */
    json_t *j = fes_population_json(pop, s, n, "80@200");
    assert_non_null(j);
    json_t *sc = json_object_get(json_object_get(j, "scenarios"), "pid");
    json_t *f = json_object_get(sc, "failed");
    assert_int_equal(json_array_size(f), bad + 1);
    assert_int_equal(json_integer_value(json_object_get(sc, "n_failed")), (json_int_t)bad + 1);
    json_int_t prev = -1;
    for (size_t k = 0; k < json_array_size(f); k++) {
        json_int_t i = json_integer_value(json_array_get(f, k));
        assert_true(i > prev);
        assert_true(s[i].status[FES_POP_PID] != FES_POP_OK);
        prev = i;
    }
    assert_int_equal(json_integer_value(json_object_get(j, "subjects")), (json_int_t)n);
    json_decref(j);
    free(s);
    fes_population_free(pop);
}

static void bad_spreads_refused(void **state)
{
    (void)state;
    fes_params p, fat;
    fes_params_preset("paper", &p);
    fes_params_preset("ding2003-fatigue", &fat);
    fes_pop_options o;
    fes_error err;
    static const char *const bad[] = {"alpha_A=0.2", "foo=0.2", "A=0",  "A=-0.1",
                                      "A=nan",       "A=0.1,A=0.2", "A",    "=0.3",
                                      "A=0.1,",      "offset=0.1", "tau_fat=0.1", "A=11"};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        fes_pop_options_init(&o);
        int rc = fes_pop_spread_parse(&o, strstr(bad[k], "alpha") ? &fat : &p, bad[k], &err);
        assert_true(rc < 0);
        assert_true(strlen(err.msg) > 0);
    }
    fes_pop_options_init(&o);
    assert_int_equal(fes_pop_spread_parse(&o, &fat, "alpha_A=0.2", &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "only positive parameters"));
    assert_int_equal(fes_pop_spread_parse(&o, &fat, "tau_fat=0.2,alpha_tau1=0.3", &err), FES_OK);
    /* no scenario; fatigue quantities on subjects without fatigue */
    fes_ref *ref = fes_ref_alloc();
    assert_int_equal(fes_ref_add_hold(ref, 50, 100, &err), FES_OK);
    fes_population *pop = fes_population_alloc();
    o.n_subjects = 3;
    assert_int_equal(fes_population_set(pop, &fat, ref, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "no scenario"));
    o.run[FES_POP_NMPC] = 1;
    o.fatigue = 0;
    assert_int_equal(fes_population_set(pop, &fat, ref, &o, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "no fatigue"));
    o.fatigue = 1;
    o.n_subjects = 0;
    assert_int_equal(fes_population_set(pop, &fat, ref, &o, &err), FES_EINVAL);
    o.n_subjects = 3;
    assert_int_equal(fes_population_set(pop, &fat, ref, &o, &err), FES_OK);
    fes_params d;
    assert_int_equal(fes_population_draw(pop, 2, &d, NULL, NULL), FES_OK);
    assert_true(d.has_fatigue);
    fes_population_free(pop);
    fes_ref_free(ref);
}

static void correlated_logs_match_r(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = 1;
    o.seed = 7;
    o.run[FES_POP_PID] = 1;
    fes_error err;
    assert_int_equal(fes_pop_spread_parse(&o, &p, "A=0.3,tau1=0.15", &err), FES_OK);
    fes_pop_options ind = o; /* the same spread, independent */
    assert_int_equal(fes_pop_corr_parse(&o, "tau1:A=-0.6", &err), FES_OK);
    fes_ref *ref = fes_ref_alloc();
    assert_int_equal(fes_ref_add_hold(ref, 50, 100, &err), FES_OK);
    fes_population *pc = fes_population_alloc(), *pi = fes_population_alloc();
    assert_int_equal(fes_population_set(pc, &p, ref, &o, &err), FES_OK);
    assert_int_equal(fes_population_set(pi, &p, ref, &ind, &err), FES_OK);
    const size_t n = 4000;
    double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
    for (size_t i = 0; i < n; i++) {
        fes_params c, d;
        double xc[2], xi[2];
        assert_int_equal(fes_population_draw(pc, i, &c, xc, NULL), FES_OK);
        assert_int_equal(fes_population_draw(pi, i, &d, xi, NULL), FES_OK);
        /* z = L u: the first deviate is the independent draw's, the second mixes */
        fes_assert_rel(xc[0], xi[0], 1e-15);
        double a = log(xc[0] / p.A), b = log(xc[1] / p.tau1_ms);
        sa += a, sb += b, saa += a * a, sbb += b * b, sab += a * b;
    }
    double dn = (double)n, ma = sa / dn, mb = sb / dn;
    double r = (sab / dn - ma * mb) / sqrt((saa / dn - ma * ma) * (sbb / dn - mb * mb));
    /* the sd of r is (1 - r^2) / sqrt(n), 0.01 here: allow 4 of them */
    fes_assert_abs(r, -0.6, 4 * 0.64 / sqrt(dn));
    fes_assert_rel(sqrt(sbb / dn - mb * mb), sqrt(log1p(0.15 * 0.15)), 4.0 / sqrt(2.0 * dn));
    /* refused: not spread, itself, |r| >= 1, twice, not positive definite */
    static const char *const bad[] = {"A:Km=0.2", "A:A=0.2", "A:tau1=1", "A:tau1=-1.5",
                                      "A:tau1=0.1,tau1:A=0.2", "A:tau1", "A=0.2", ":A=0.1"};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        fes_pop_options b2 = ind;
        assert_true(fes_pop_corr_parse(&b2, bad[k], &err) < 0);
    }
    assert_int_equal(fes_pop_spread_parse(&ind, &p, "Km=0.2", &err), FES_OK);
    assert_int_equal(fes_pop_corr_parse(&ind, "A:tau1=0.9,A:Km=0.9,tau1:Km=-0.9", &err), FES_OK);
    assert_int_equal(fes_population_set(pi, &p, ref, &ind, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "positive definite"));
    fes_population_free(pc);
    fes_population_free(pi);
    fes_ref_free(ref);
}

static void resampled_from_fitted_subjects(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    const char *const names[2] = {"A", "tau1"};
    const double fits[3 * 2] = {1.2, 60.0, 2.4, 80.0, 1.9, 71.5};
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = 600;
    o.run[FES_POP_PID] = 1;
    fes_error err;
    assert_int_equal(fes_pop_options_pool(&o, &p, names, 2, fits, 3, &err), FES_OK);
    fes_ref *ref = fes_ref_alloc();
    assert_int_equal(fes_ref_add_hold(ref, 50, 100, &err), FES_OK);
    fes_population *pop = fes_population_alloc();
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_OK);
    /* without a spread: every subject is one of the rows, each row drawn */
    size_t count[3] = {0, 0, 0};
    for (size_t i = 0; i < 600; i++) {
        fes_params d;
        double x[2];
        size_t row;
        assert_int_equal(fes_population_draw(pop, i, &d, x, &row), FES_OK);
        assert_true(row < 3);
        count[row]++;
        fes_assert_abs(d.A, fits[2 * row], 0);
        fes_assert_abs(d.tau1_ms, fits[2 * row + 1], 0);
        fes_assert_abs(x[0], d.A, 0);
        fes_assert_abs(d.Km, p.Km, 0);
    }
    for (int r = 0; r < 3; r++) /* 200 expected each; sd 11.5 */
        assert_true(count[r] > 150 && count[r] < 250);
    char name[32];
    assert_int_equal(fes_population_column_name(pop, 1, name, sizeof name), 7);
    assert_string_equal(name, "pool_row");
    fes_population_column_name(pop, 3, name, sizeof name);
    assert_string_equal(name, "tau1");
    /* with a spread: Km around the model, tau1 around the row */
    assert_int_equal(fes_pop_spread_parse(&o, &p, "tau1=0.1,Km=0.2", &err), FES_OK);
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_OK);
    assert_int_equal(fes_population_n_drawn(pop), 3); /* A, tau1, Km */
    assert_int_equal(fes_population_drawn(pop, 2), FES_IP_KM);
    fes_params d;
    size_t row;
    double x[3];
    assert_int_equal(fes_population_draw(pop, 5, &d, x, &row), FES_OK);
    fes_assert_abs(d.A, fits[2 * row], 0);
    assert_true(d.tau1_ms != fits[2 * row + 1] && fabs(log(d.tau1_ms / fits[2 * row + 1])) < 0.5);
    fes_assert_rel(d.R0, d.Km + FES_R0_KM_OFFSET, 1e-12);
    /* refused: a bad name, a row that is not a muscle */
    const char *const bad_names[2] = {"A", "offset"};
    assert_int_equal(fes_pop_options_pool(&o, &p, bad_names, 2, fits, 3, &err), FES_EINVAL);
    const double bad[2 * 2] = {1.2, 60.0, -1.0, 80.0};
    fes_pop_options_init(&o);
    o.n_subjects = 2;
    o.run[FES_POP_PID] = 1;
    assert_int_equal(fes_pop_options_pool(&o, &p, names, 2, bad, 2, &err), FES_OK);
    assert_int_equal(fes_population_set(pop, &p, ref, &o, &err), FES_EINVAL);
    assert_string_equal(err.source, "pool");
    assert_int_equal(err.line, 2);
    fes_population_free(pop);
    fes_ref_free(ref);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(draw_log_sd_matches_cv),
        cmocka_unit_test(r0_follows_km_unless_named),
        cmocka_unit_test(correlated_logs_match_r),
        cmocka_unit_test(resampled_from_fitted_subjects),
        cmocka_unit_test(subject_same_for_any_n_and_chunking),
        cmocka_unit_test(tuned_subject_same_however_split),
        cmocka_unit_test(canceled_run_starts_no_subject),
        cmocka_unit_test(percentiles_against_direct),
        cmocka_unit_test(failed_subject_counted_listed_left_out),
        cmocka_unit_test(bad_spreads_refused),
        cmocka_unit_test(knee_subjects_control_the_angle),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
