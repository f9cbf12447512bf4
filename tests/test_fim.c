/*
 * test_fim.c - the force's sensitivities against central finite
 * differences of the simulator, the predicted standard errors against
 * the spread of fits on simulated noisy recordings (a small Monte Carlo),
 * and the optimum the LM polish reaches with them as its Jacobian.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/design.h"
#include "fes/identify.h"
#include "fes/noise.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "test_util.h"

static fes_train *parse_ok(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    if (fes_train_parse(tr, spec, NULL, NULL, &err) != FES_OK)
        fail_msg("%s: %s", spec, err.msg);
    return tr;
}

/* dF/dq_i by the sensitivities and by central differences of fes_sim_eval
 * (relative step 1e-5, the step's own dt held), compared over the grid:
 * the largest difference within rtol of the largest sensitivity. */
static void check_fd(const char *preset, const char *spec, const int *which, size_t nq,
                     double rtol)
{
    fes_params p;
    assert_int_equal(fes_params_preset(preset, &p), FES_OK);
    fes_train *tr = parse_ok(spec);
    const size_t n = fes_fim_grid_count(tr);
    double *t = fes_malloc(n * sizeof *t), *f0 = fes_malloc(n * sizeof *f0);
    double *S = fes_malloc(n * nq * sizeof *S), *fp = fes_malloc(n * sizeof *fp),
           *fm = fes_malloc(n * sizeof *fm);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    double dir[FES_IP_COUNT * FES_IP_COUNT];
    memset(dir, 0, sizeof dir);
    for (size_t d = 0; d < nq; d++)
        dir[d * FES_IP_COUNT + (size_t)which[d]] = 1.0;
    const double dt = fes_sim_default_dt(&p);
    fes_error err;
    if (fes_sens_eval(&p, tr, dt, t, n, nq, dir, f0, S, &err) != FES_OK)
        fail_msg("%s", err.msg);
    /* the force itself is the simulator's */
    assert_int_equal(fes_sim_eval(&p, tr, dt, t, n, fp, NULL, &err), FES_OK);
    double fmax = 0.0;
    for (size_t k = 0; k < n; k++) {
        fes_assert_abs(f0[k], fp[k], 1e-9 * (1.0 + fabs(fp[k])));
        fmax = fabs(fp[k]) > fmax ? fabs(fp[k]) : fmax;
    }
    assert_true(fmax > 1.0);
    for (size_t d = 0; d < nq; d++) {
        const int i = which[d];
        const double v = fes_iparam_value(&p, i), h = 1e-5 * fabs(v);
        fes_params q = p;
        fes_iparam_set(&q, i, v + h, NULL);
        assert_int_equal(fes_sim_eval(&q, tr, dt, t, n, fp, NULL, &err), FES_OK);
        q = p;
        fes_iparam_set(&q, i, v - h, NULL);
        assert_int_equal(fes_sim_eval(&q, tr, dt, t, n, fm, NULL, &err), FES_OK);
        double smax = 0.0, dmax = 0.0;
        for (size_t k = 0; k < n; k++) {
            double fd = (fp[k] - fm[k]) / (2.0 * h), s = S[k * nq + d];
            smax = fabs(s) > smax ? fabs(s) : smax;
            dmax = fabs(fd - s) > dmax ? fabs(fd - s) : dmax;
        }
        if (!(smax > 0) || dmax > rtol * smax)
            fail_msg("%s %s: sensitivity max %.6g, finite differences differ by %.3g", preset,
                     fes_iparam_name(&p, i), smax, dmax);
    }
    fes_free(t);
    fes_free(f0);
    fes_free(S);
    fes_free(fp);
    fes_free(fm);
    fes_train_free(tr);
}

static void base_parameters_match_finite_differences(void **state)
{
    (void)state;
    const int six[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0, FES_IP_TAU_C};
    check_fd("paper", "cft80:1000,rest:500,cft30:1000,rest:500", six, 6, 1e-6);
    /* ding2003's small Km refines the steps after every pulse */
    check_fd("ding2003", "vft12:600,rest:300", six, 6, 1e-6);
}

static void fatigue_and_width_match_finite_differences(void **state)
{
    (void)state;
    const int fat[] = {FES_IP_A,          FES_IP_TAU1,      FES_IP_KM,    FES_IP_R0,
                       FES_IP_ALPHA_A,    FES_IP_ALPHA_TAU1, FES_IP_ALPHA_KM, FES_IP_TAU_FAT};
    check_fd("ding2003-fatigue", "cft20:3000,rest:500", fat, 8, 1e-6);
    const int wid[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_PD0, FES_IP_PDT};
    check_fd("ding2007", "cft25:400:w200,vft20:600:w350,rest:300", wid, 6, 1e-6);
    check_fd("ding2007-fatigue", "cft25:2000:w300,rest:300", wid, 6, 1e-6);
}

/* The R0 tie and the log coordinates: the setup's column for Km is
 * Km (dF/dKm + dF/dR0). */
static void tie_and_log_coordinates(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = parse_ok("cft50:800,rest:400");
    const int w4[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_fim_setup s;
    fes_error err;
    assert_int_equal(fes_fim_setup_init(&s, &p, w4, 4, 1, 0.0, &err), FES_OK);
    double M[16] = {0};
    double peak;
    assert_int_equal(fes_fim_add_train(&s, tr, M, &peak, &err), FES_OK);
    assert_true(peak > 10.0);
    /* by central differences of the tied model in log Km */
    const size_t n = fes_fim_grid_count(tr);
    double *t = fes_malloc(n * sizeof *t), *fp = fes_malloc(n * sizeof *fp),
           *fm = fes_malloc(n * sizeof *fm);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    const double e = 1e-5;
    fes_params q = p;
    q.Km = p.Km * exp(e);
    q.R0 = q.Km + FES_R0_KM_OFFSET;
    fes_sim_eval(&q, tr, 0.0, t, n, fp, NULL, &err);
    q.Km = p.Km * exp(-e);
    q.R0 = q.Km + FES_R0_KM_OFFSET;
    fes_sim_eval(&q, tr, 0.0, t, n, fm, NULL, &err);
    double mkk = 0.0;
    for (size_t k = 0; k < n; k++) {
        double d = (fp[k] - fm[k]) / (2 * e);
        mkk += d * d;
    }
    fes_assert_rel(M[15], mkk, 1e-6);
    fes_fim_stats st;
    assert_int_equal(fes_fim_stats_compute(&s, M, 2.0, &st, &err), FES_OK);
    assert_false(st.singular);
    assert_true(isfinite(st.d_criterion) && st.cond >= 1.0);
    for (size_t k = 0; k < 4; k++) {
        fes_assert_rel(st.se[k], st.rel_se[k] * s.value[k], 1e-12);
        fes_assert_abs(st.corr[k][k], 1.0, 0.0);
    }
    /* the information scales as 1/sd^2: se as sd, D by -2 log 2 */
    fes_fim_stats st1;
    fes_fim_stats_compute(&s, M, 1.0, &st1, &err);
    fes_assert_rel(st.se[2], 2.0 * st1.se[2], 1e-9);
    fes_assert_rel(st.d_criterion, st1.d_criterion - 2.0 * log(2.0), 1e-9);
    /* refusals: an offset, a parameter at 0, a fatigue rate */
    const int off[] = {FES_IP_A, FES_IP_OFFSET};
    assert_int_equal(fes_fim_setup_init(&s, &p, off, 2, 1, 0.0, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "offset may be negative"));
    q = p;
    q.tau2_ms = 0.0;
    assert_int_equal(fes_fim_setup_init(&s, &q, w4, 4, 1, 0.0, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "tau2 = 0"));
    /* one parameter too many for one short train: A and tau1 alone on a
     * single pulse carry little, R0 none (no pulse pair) */
    fes_train *one = parse_ok("cft1000:10,rest:300");
    const int w5[] = {FES_IP_A, FES_IP_R0};
    assert_int_equal(fes_fim_setup_init(&s, &p, w5, 2, 0, 0.0, &err), FES_OK);
    double M2[4] = {0};
    assert_int_equal(fes_fim_add_train(&s, one, M2, NULL, &err), FES_OK);
    fes_fim_stats_compute(&s, M2, 2.0, &st, &err);
    assert_true(st.singular);
    assert_true(isnan(st.d_criterion) && isnan(st.se[0]));
    fes_train_free(one);
    fes_free(t);
    fes_free(fp);
    fes_free(fm);
    fes_train_free(tr);
}

/* The se predicted from the information against the spread of 30 fits of
 * noisy recordings (2 N white noise) of the paper's protocol. */
static void predicted_se_matches_monte_carlo(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = parse_ok("cft80:1000,rest:500,cft30:1000,rest:500");
    const int w4[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_fim_setup s;
    fes_error err;
    assert_int_equal(fes_fim_setup_init(&s, &p, w4, 4, 1, 0.0, &err), FES_OK);
    double M[16] = {0};
    assert_int_equal(fes_fim_add_train(&s, tr, M, NULL, &err), FES_OK);
    fes_fim_stats st;
    fes_fim_stats_compute(&s, M, 2.0, &st, &err);
    const size_t n = fes_fim_grid_count(tr), nmc = 30;
    double *t = fes_malloc(n * sizeof *t), *f = fes_malloc(n * sizeof *f),
           *y = fes_malloc(n * sizeof *y);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    fes_sim_eval(&p, tr, 0.0, t, n, f, NULL, &err);
    fes_noise *nz = fes_noise_alloc(2025, 2.0);
    double sum[4] = {0}, sum2[4] = {0};
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.runs = 2;
    o.n_threads = 1;
    for (size_t m = 0; m < nmc; m++) {
        for (size_t k = 0; k < n; k++)
            y[k] = f[k] + fes_noise_draw(nz);
        fes_ident *id = fes_ident_alloc();
        assert_int_equal(fes_ident_add_record(id, "mc", tr, t, y, n, &err), FES_OK);
        fes_ident_set_model(id, &p, &err);
        fes_fit_result res;
        o.seed = 1 + m;
        assert_int_equal(fes_fit(id, &o, &res, &err), FES_OK);
        for (size_t k = 0; k < 4; k++) {
            double l = log(res.x[k]);
            sum[k] += l;
            sum2[k] += l * l;
        }
        fes_fit_result_release(&res);
        fes_ident_free(id);
    }
    for (size_t k = 0; k < 4; k++) {
        double mean = sum[k] / (double)nmc;
        double sd = sqrt((sum2[k] - (double)nmc * mean * mean) / (double)(nmc - 1));
        if (fabs(sd / st.rel_se[k] - 1.0) > 0.25)
            fail_msg("%s: predicted relative se %.4g, Monte Carlo %.4g", fes_iparam_names[w4[k]],
                     st.rel_se[k], sd);
    }
    fes_noise_free(nz);
    fes_free(t);
    fes_free(f);
    fes_free(y);
    fes_train_free(tr);
}

/* The fit's LM polish, with the exact Jacobian, ends on the optimum: no
 * step of 1e-5 relative in any free value lowers G, on
 * the base parameters and on a fit with R0 and tau_c free too. */
static void lm_reaches_the_optimum(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    fes_train *tr = parse_ok("cft80:1000,rest:500,cft30:1000,rest:500");
    const size_t n = fes_fim_grid_count(tr);
    double *t = fes_malloc(n * sizeof *t), *y = fes_malloc(n * sizeof *y);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    fes_error err;
    fes_sim_eval(&p, tr, 0.0, t, n, y, NULL, &err);
    fes_noise *nz = fes_noise_alloc(7, 2.0);
    for (size_t k = 0; k < n; k++)
        y[k] += fes_noise_draw(nz);
    fes_noise_free(nz);
    const int six[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_R0, FES_IP_TAU_C};
    for (size_t nf = 4; nf <= 6; nf += 2) {
        fes_ident *id = fes_ident_alloc();
        fes_ident_add_record(id, "lm", tr, t, y, n, &err);
        fes_ident_set_model(id, &p, &err);
        fes_ident_set_free(id, six, nf, &err);
        fes_fit_options o;
        fes_fit_options_init(&o);
        o.n_threads = 1;
        fes_fit_result res;
        assert_int_equal(fes_fit(id, &o, &res, &err), FES_OK);
        fes_ident_ws *ws = fes_ident_ws_alloc(id);
        double g0, g, x[FES_IP_COUNT];
        fes_ident_cost(res.x, ws, &g0);
        fes_assert_rel(g0, res.G, 1e-12);
        for (size_t a = 0; a < nf; a++)
            for (int sa = -1; sa <= 1; sa += 2) {
                memcpy(x, res.x, sizeof x);
                x[a] *= 1.0 + sa * 1e-5;
                fes_ident_cost(x, ws, &g);
                if (g < g0 * (1.0 - 1e-12))
                    fail_msg("%zu free: G %.12g below the fit's %.12g at %s %+g", nf, g, g0,
                             fes_iparam_names[six[a]], sa * 1e-5);
            }
        fes_ident_ws_free(ws);
        fes_fit_result_release(&res);
        fes_ident_free(id);
    }
    fes_free(t);
    fes_free(y);
    fes_train_free(tr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(base_parameters_match_finite_differences),
        cmocka_unit_test(fatigue_and_width_match_finite_differences),
        cmocka_unit_test(tie_and_log_coordinates),
        cmocka_unit_test(predicted_se_matches_monte_carlo),
        cmocka_unit_test(lm_reaches_the_optimum),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
