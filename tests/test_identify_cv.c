/*
 * test_identify_cv.c - cross-validation of a fit (fes_fit_cv): folds in
 * recording order, round robin; each fold's held-out score is the score of
 * its own model on its own recordings (recomputed here independently); a
 * recording from another muscle shows up as a poor held-out score; bad
 * fold counts are refused.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/sim.h"
#include "test_util.h"

#define NMAX 1601

static const char *const specs[] = {"cft30:1000", "cft50:1200", "cft20:800", "cft40:1500"};

static fes_train *train_of(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    assert_int_equal(fes_train_parse(tr, spec, NULL, NULL, NULL), FES_OK);
    return tr;
}

/* A problem of n noise-free recordings of the paper's muscle, recording
 * `odd` (if < n) from a muscle twice as strong. */
static fes_ident *problem(size_t n, size_t odd)
{
    static double t[NMAX], f[NMAX];
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    for (size_t r = 0; r < n; r++) {
        fes_params p;
        fes_params_preset("paper", &p);
        if (r == odd)
            p.A *= 2;
        fes_train *tr = train_of(specs[r]);
        size_t m = (size_t)tr->end_ms + 101;
        assert_true(m <= NMAX);
        for (size_t k = 0; k < m; k++)
            t[k] = (double)k;
        assert_int_equal(fes_sim_eval(&p, tr, 0, t, m, f, NULL, NULL), FES_OK);
        assert_int_equal(fes_ident_add_record(id, specs[r], tr, t, f, m, NULL), FES_OK);
        fes_train_free(tr);
    }
    return id;
}

static void options(fes_fit_options *o)
{
    fes_fit_options_init(o);
    o->n_threads = 1;
    o->runs = 3;
    o->iters = 60;
}

/* The score of fold f's model on its held-out recordings, pooled. */
static void rescore(size_t n, size_t odd, const fes_cv_result *cv, size_t f, fes_fit_score *s)
{
    static double t[4 * NMAX], d[4 * NMAX], m[4 * NMAX];
    size_t len = 0;
    for (size_t r = 0; r < n; r++) {
        if (cv->fold_of[r] != f)
            continue;
        fes_params p;
        fes_params_preset("paper", &p);
        if (r == odd)
            p.A *= 2;
        fes_train *tr = train_of(specs[r]);
        size_t k = (size_t)tr->end_ms + 101;
        for (size_t i = 0; i < k; i++)
            t[len + i] = (double)i;
        assert_int_equal(fes_sim_eval(&p, tr, 0, t + len, k, d + len, NULL, NULL), FES_OK);
        assert_int_equal(fes_sim_eval(&cv->folds[f].params, tr, 0, t + len, k, m + len, NULL,
                                      NULL),
                         FES_OK);
        fes_train_free(tr);
        len += k;
    }
    fes_fit_score_compute(d, m, len, s);
}

static void folds_round_robin_and_scores_are_the_held_out_ones(void **state)
{
    (void)state;
    fes_ident *id = problem(3, 99);
    fes_fit_options o;
    options(&o);
    fes_cv_result cv;
    fes_error err;
    assert_int_equal(fes_fit_cv(id, 2, &o, &cv, &err), FES_OK);
    assert_int_equal(cv.k, 2);
    assert_int_equal(cv.nrec, 3);
    assert_int_equal(cv.fold_of[0], 0);
    assert_int_equal(cv.fold_of[1], 1);
    assert_int_equal(cv.fold_of[2], 0);
    assert_int_equal(cv.folds[0].n_held, 2);
    assert_int_equal(cv.folds[1].n_held, 1);
    assert_int_equal(cv.nfree, 4);
    for (size_t f = 0; f < cv.k; f++) {
        fes_fit_score s;
        rescore(3, 99, &cv, f, &s);
        fes_assert_rel(cv.folds[f].score.mse, s.mse, 1e-9);
        fes_assert_rel(cv.folds[f].score.r2, s.r2, 1e-9);
        /* noise-free data of one muscle: every fold finds it */
        assert_true(cv.folds[f].score.r2 > 0.9999);
        fes_assert_rel(cv.folds[f].params.A, 1.755, 1e-3);
    }
    /* the spread is over the folds' values */
    double m = (cv.folds[0].x[0] + cv.folds[1].x[0]) / 2;
    fes_assert_rel(cv.mean[0], m, 1e-12);
    fes_assert_abs(cv.sd[0], fabs(cv.folds[0].x[0] - cv.folds[1].x[0]) / sqrt(2.0), 1e-12);
    fes_cv_result_release(&cv);
    fes_cv_result_release(&cv);
    fes_ident_free(id);
}

static void a_recording_of_another_muscle_scores_poorly(void **state)
{
    (void)state;
    fes_ident *id = problem(4, 2);
    fes_fit_options o;
    options(&o);
    fes_cv_result cv;
    assert_int_equal(fes_fit_cv(id, 4, &o, &cv, NULL), FES_OK);
    for (size_t f = 0; f < 4; f++)
        assert_int_equal(cv.folds[f].n_held, 1);
    /* fold 2 learns the paper's muscle alone and misses the stronger one */
    fes_assert_rel(cv.folds[2].params.A, 1.755, 1e-3);
    assert_true(cv.folds[2].score.r2 < 0.9);
    /* the others learn a compromise that misses a recording of their own */
    for (size_t f = 0; f < 4; f++)
        if (f != 2)
            assert_true(cv.folds[f].score.r2 < 0.99);
    assert_true(cv.sd[0] > 0);
    fes_cv_result_release(&cv);
    fes_ident_free(id);
}

static void bad_fold_counts_are_refused(void **state)
{
    (void)state;
    fes_ident *id = problem(3, 99);
    fes_fit_options o;
    options(&o);
    fes_cv_result cv;
    fes_error err;
    assert_int_equal(fes_fit_cv(id, 1, &o, &cv, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "2 to 3"));
    fes_cv_result_release(&cv);
    assert_int_equal(fes_fit_cv(id, 4, &o, &cv, &err), FES_EINVAL);
    fes_cv_result_release(&cv);
    fes_ident_free(id);
    id = problem(1, 99);
    assert_int_equal(fes_fit_cv(id, 2, &o, &cv, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "at least 2 recordings"));
    fes_cv_result_release(&cv);
    fes_ident_free(id);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(folds_round_robin_and_scores_are_the_held_out_ones),
        cmocka_unit_test(a_recording_of_another_muscle_scores_poorly),
        cmocka_unit_test(bad_fold_counts_are_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
