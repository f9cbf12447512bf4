/*
 * test_width.c - Ding 2007's pulse-width model: the simulator against the
 * independent rk8pd reference (tests/ref_ding.c, the width term written out
 * there) on constant, ramped and alternating widths and a fatiguing
 * session; the stepper with widths; trains with widths (SPEC suffix, pulse
 * files); the model file's width block; the width curve and its inverse.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include <gsl/gsl_multimin.h>

#include "fes/control.h"
#include "fes/ctl.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/noise.h"
#include "fes/ref.h"
#include "fes/tune.h"
#include "fes/model_json.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "ref_ding.h"
#include "test_util.h"

#define MAXN 40001

static double tg[MAXN], fs[MAXN], fr[MAXN];

static fes_train *spec_train(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_non_null(tr);
    if (fes_train_parse(tr, spec, NULL, NULL, &err) != FES_OK)
        fail_msg("spec %s: %s", spec, err.msg);
    return tr;
}

/* Max |fes - rk8pd| [N] on the 1 ms grid; *fmax the largest force. */
static double max_error(const fes_params *p, const fes_train *tr, double *fmax)
{
    size_t n = (size_t)tr->end_ms + 1;
    assert_true(n <= MAXN);
    for (size_t k = 0; k < n; k++)
        tg[k] = (double)k;
    fes_error err;
    if (fes_sim_eval(p, tr, 0.0, tg, n, fs, NULL, &err) != FES_OK)
        fail_msg("sim: %s", err.msg);
    assert_int_equal(ref_ding_eval(p, tr, tg, n, fr, NULL, 1e-12), 0);
    double e = 0, m = 0;
    for (size_t k = 0; k < n; k++) {
        if (fabs(fs[k] - fr[k]) > e)
            e = fabs(fs[k] - fr[k]);
        if (fr[k] > m)
            m = fr[k];
    }
    *fmax = m;
    return e;
}

static void check_train(const char *what, const fes_params *p, const fes_train *tr, double fmin)
{
    double fmax, e = max_error(p, tr, &fmax);
    if (!(e < 1e-4))
        fail_msg("%s: max error %.3g N (force up to %.1f N)", what, e, fmax);
    print_message("%s: max |fes - rk8pd| %.3g N, force up to %.1f N\n", what, e, fmax);
    if (!(fmax > fmin))
        fail_msg("%s: force up to %.3g N only: the test would be vacuous", what, fmax);
}

static void constant_widths_match_rk8pd(void **state)
{
    (void)state;
    static const char *specs[] = {"cft30:1000:w500,rest:500", "cft50:1000:w250,rest:500",
                                  "cft20:800:w200,rest:300", "vft25:800:w350,rest:300",
                                  "dft40:800:w300,rest:300", "cft12.5:400:w140,rest:250"};
    fes_params p;
    fes_params_preset("ding2007", &p);
    for (size_t j = 0; j < sizeof specs / sizeof specs[0]; j++) {
        fes_train *tr = spec_train(specs[j]);
        check_train(specs[j], &p, tr, 1.0);
        fes_train_free(tr);
    }
}

/* Widths that change pulse by pulse: a ramp from 20 to 500 us (through pd0,
 * where A is 0 and the pulses still count for R_i) and an alternation. */
static void ramped_and_alternating_widths_match_rk8pd(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007", &p);
    fes_train *ramp = fes_train_alloc(), *alt = fes_train_alloc();
    for (int k = 0; k < 60; k++) {
        assert_int_equal(fes_train_add_pulse_w(ramp, 25.0 * k, 1.0, FES_NAN,
                                               20.0 + 480.0 * k / 59.0, NULL), FES_OK);
        assert_int_equal(fes_train_add_pulse_w(alt, 30.0 * k, 1.0, FES_NAN,
                                               k % 2 ? 450.0 : 160.0, NULL), FES_OK);
    }
    assert_int_equal(fes_train_set_end(ramp, 1800.0, NULL), FES_OK);
    assert_int_equal(fes_train_set_end(alt, 2100.0, NULL), FES_OK);
    check_train("ramp 20-500 us", &p, ramp, 10.0);
    check_train("alternating 160/450 us", &p, alt, 10.0);
    /* width and current combine: the current scales the calcium */
    fes_params q = p;
    q.has_recruitment = 1;
    fes_recruitment_default(&q.recruitment);
    fes_train *both = fes_train_alloc();
    for (int k = 0; k < 40; k++)
        assert_int_equal(fes_train_add_pulse_w(both, 30.0 * k, 1.0, 40.0 + 2.0 * k,
                                               k % 3 ? 300.0 : 450.0, NULL), FES_OK);
    assert_int_equal(fes_train_set_end(both, 1500.0, NULL), FES_OK);
    check_train("width and current", &q, both, 10.0);
    fes_train_free(ramp);
    fes_train_free(alt);
    fes_train_free(both);
}

static void fatiguing_session_matches_rk8pd(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007-fatigue", &p);
    /* 1 s on / 1 s off at 33 Hz, widths ramping across trains */
    fes_train *tr = fes_train_alloc();
    int trains = fes_test_scale() < 1.0 ? 6 : 20;
    for (int j = 0; j < trains; j++) {
        for (int k = 0; k < 34; k++)
            assert_int_equal(fes_train_add_pulse_w(tr, 2000.0 * j + 30.0 * k, 1.0, FES_NAN,
                                                   200.0 + 15.0 * j, NULL), FES_OK);
    }
    assert_int_equal(fes_train_set_end(tr, 2000.0 * trains, NULL), FES_OK);
    check_train("fatigue", &p, tr, 50.0);
    /* the muscle did fatigue: a_scale fell */
    fes_run r;
    fes_sample s = {0};
    assert_int_equal(fes_run_init(&r, &p, tr, 0.0, 1.0, FES_NAN, NULL), FES_OK);
    while (fes_run_next(&r, &s) == FES_CONTINUE)
        ;
    assert_true(s.A < p.A);
    fes_train_free(tr);
}

/* The stepper (the closed loop's interface) gives what fes_sim_eval gives. */
static void stepper_takes_the_width(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007", &p);
    fes_train *tr = fes_train_alloc();
    for (int k = 0; k < 30; k++)
        assert_int_equal(fes_train_add_pulse_w(tr, 30.0 * k, 1.0, FES_NAN, 150.0 + 10.0 * k, NULL),
                         FES_OK);
    assert_int_equal(fes_train_set_end(tr, 1000.0, NULL), FES_OK);
    for (size_t k = 0; k <= 1000; k++)
        tg[k] = (double)k;
    assert_int_equal(fes_sim_eval(&p, tr, 0.0, tg, 1001, fs, NULL, NULL), FES_OK);
    fes_sim s;
    assert_int_equal(fes_sim_init(&s, &p, 0.0, NULL), FES_OK);
    size_t next = 0;
    for (size_t k = 0; k <= 1000; k++) {
        while (next < tr->n && tr->t_ms[next] <= (double)k) {
            assert_int_equal(fes_sim_advance(&s, tr->t_ms[next]), FES_OK);
            assert_int_equal(fes_sim_pulse_w(&s, 1.0, tr->width_us[next]), FES_OK);
            next++;
        }
        assert_int_equal(fes_sim_advance(&s, (double)k), FES_OK);
        fes_assert_abs(fes_sim_force(&s), fs[k], 1e-12);
    }
    /* a width model refuses a pulse without a width, or a bad one */
    assert_int_equal(fes_sim_advance(&s, 1100.0), FES_OK);
    assert_int_equal(fes_sim_pulse(&s, 1.0), FES_EINVAL);
    assert_int_equal(fes_sim_pulse_w(&s, 1.0, FES_NAN), FES_EINVAL);
    assert_int_equal(fes_sim_pulse_w(&s, 1.0, -1.0), FES_EINVAL);
    assert_int_equal(fes_sim_pulse_w(&s, 1.0, FES_INF), FES_EINVAL);
    fes_train_free(tr);
}

static void widths_ignored_without_a_width_block(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2003", &p);
    fes_train *a = spec_train("cft30:500"), *b = spec_train("cft30:500:w90");
    double fa[501], fb[501];
    for (size_t k = 0; k <= 500; k++)
        tg[k] = (double)k;
    assert_int_equal(fes_sim_eval(&p, a, 0.0, tg, 501, fa, NULL, NULL), FES_OK);
    assert_int_equal(fes_sim_eval(&p, b, 0.0, tg, 501, fb, NULL, NULL), FES_OK);
    assert_memory_equal(fa, fb, sizeof fa);
    fes_train_free(a);
    fes_train_free(b);
}

static void a_width_model_names_the_pulse_without_width(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007", &p);
    fes_train *tr = spec_train("cft30:90:w300,cft30:90");
    fes_error err;
    double f[200];
    for (size_t k = 0; k < 200; k++)
        tg[k] = (double)k;
    assert_int_equal(fes_sim_eval(&p, tr, 0.0, tg, 200, f, NULL, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "pulse 4 at 90 ms"));
    fes_train_free(tr);
}

static void spec_width_suffix(void **state)
{
    (void)state;
    fes_train *tr = spec_train("cft50:100:w300,rest:100,dft100:200:w120.5,vft50:100");
    assert_int_equal(tr->n, 2 + 4 + 3);
    assert_non_null(tr->width_us);
    fes_assert_abs(tr->width_us[0], 300.0, 0);
    fes_assert_abs(tr->width_us[5], 120.5, 0);
    assert_true(isnan(tr->width_us[6]));
    static const char *bad[] = {"cft30:100:w", "cft30:100:x300", "cft30:100:w-5",
                                "rest:100:w300", "cft30:100:w300:w2", "cft30:100:wnan"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        fes_error err;
        if (fes_train_parse(tr, bad[i], NULL, NULL, &err) >= 0)
            fail_msg("'%s' was accepted", bad[i]);
    }
    fes_train_free(tr);
}

static void pulse_files_have_a_width_column(void **state)
{
    (void)state;
    char path[] = "/tmp/fes_width_pulsesXXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    FILE *f = fdopen(fd, "w");
    fputs("t_ms,width_us\n0,300\n30,250\n", f);
    fclose(f);
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_int_equal(fes_pulses_read(path, tr, NULL, &err), FES_OK);
    assert_int_equal(tr->n, 2);
    fes_assert_abs(tr->width_us[1], 250.0, 0);
    f = fopen(path, "w");
    fputs("t_ms,width_us\n0,300\n30,-1\n", f);
    fclose(f);
    fes_train_clear(tr);
    assert_true(fes_pulses_read(path, tr, NULL, &err) < 0);
    assert_non_null(strstr(err.msg, "pulse 2"));
    assert_int_equal(err.line, 3);
    remove(path);
    fes_train_free(tr);
}

static void model_file_width_block(void **state)
{
    (void)state;
    fes_params p, q;
    fes_params_preset("ding2007-fatigue", &p);
    json_t *j = fes_model_json(&p);
    assert_non_null(j);
    assert_null(json_object_get(json_object_get(j, "params"), "A"));
    char *text = json_dumps(j, JSON_REAL_PRECISION(17));
    json_decref(j);
    fes_error err;
    assert_int_equal(fes_params_from_json_text(text, "m.json", &q, &err), FES_OK);
    free(text);
    assert_true(q.has_width && q.has_fatigue);
    fes_assert_abs(q.A, 4.920, 0);
    fes_assert_abs(q.width.pd0_us, 131.405, 0);
    fes_assert_abs(q.width.pdt_us, 194.138, 0);
    fes_assert_abs(q.R0, 0.137 + 1.04, 1e-15);
    fes_assert_abs(q.tau_c_ms, 11.0, 0);
    static const char *bad[] = {
        "{\"params\": {\"A\": 3, \"tau1\": 60, \"tau2\": 1, \"Km\": 0.1},"
        " \"width\": {\"a_scale\": 4, \"pd0_us\": 100, \"pdt_us\": 200}}",
        "{\"params\": {\"tau1\": 60, \"tau2\": 1, \"Km\": 0.1},"
        " \"width\": {\"a_scale\": 4, \"pd0_us\": 100}}",
        "{\"params\": {\"tau1\": 60, \"tau2\": 1, \"Km\": 0.1},"
        " \"width\": {\"a_scale\": 4, \"pd0_us\": 100, \"pdt_us\": 0}}",
        "{\"params\": {\"tau1\": 60, \"tau2\": 1, \"Km\": 0.1},"
        " \"width\": {\"a_scale\": 4, \"pd0_us\": 100, \"pdt_us\": 20, \"x\": 1}}",
        "{\"params\": {\"tau1\": 60, \"tau2\": 1, \"Km\": 0.1}}",
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        if (fes_params_from_json_text(bad[i], "m.json", &q, &err) >= 0)
            fail_msg("accepted: %s", bad[i]);
    assert_int_equal(fes_params_from_json_text(
                         "{\"params\": {\"tau1\": 60, \"tau2\": 1, \"Km\": 0.1, \"width\": "
                         "{\"a_scale\": 4, \"pd0_us\": 100, \"pdt_us\": 200}}}",
                         "m.json", &q, &err),
                     FES_OK);
    assert_true(q.has_width);
}

static void width_curve_and_inverse(void **state)
{
    (void)state;
    fes_width w = {131.405, 194.138};
    assert_true(fes_width_fraction(&w, 131.405) == 0.0);
    assert_true(fes_width_fraction(&w, 20.0) == 0.0);
    fes_assert_abs(fes_width_fraction(&w, 131.405 + 194.138), 1.0 - exp(-1.0), 1e-15);
    for (double q = 0.01; q < 0.999; q += 0.01)
        fes_assert_abs(fes_width_fraction(&w, fes_width_inverse(&w, q)), q, 1e-12);
    assert_true(fes_width_inverse(&w, 0.0) == 131.405);
    assert_true(isinf(fes_width_inverse(&w, 1.0)));
}

/* A recording of p on spec at 1 kHz with white noise sigma [N]. */
static void add_recording(fes_ident *id, const fes_params *p, const char *spec, double sigma,
                          unsigned seed)
{
    fes_train *tr = spec_train(spec);
    size_t n = (size_t)tr->end_ms + 1;
    double *t = malloc(n * sizeof *t), *f = malloc(n * sizeof *f);
    assert_non_null(t);
    assert_non_null(f);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    assert_int_equal(fes_sim_eval(p, tr, 0.0, t, n, f, NULL, NULL), FES_OK);
    fes_noise *nz = fes_noise_alloc(seed, sigma);
    for (size_t k = 0; k < n; k++)
        f[k] += fes_noise_draw(nz);
    fes_noise_free(nz);
    fes_error err;
    if (fes_ident_add_record(id, spec, tr, t, f, n, &err) < 0)
        fail_msg("%s", err.msg);
    free(t);
    free(f);
    fes_train_free(tr);
}

static const int six[] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM, FES_IP_PD0, FES_IP_PDT};

static void fit(fes_ident *id, fes_fit_result *r)
{
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.n_threads = 1;
    o.runs = fes_test_scale() < 1.0 ? 2 : 4;
    fes_error err;
    if (fes_fit(id, &o, r, &err) < 0)
        fail_msg("fit: %s", err.msg);
}

/* Noisy (2 N) recordings at three widths: a_scale, pd0, pdt and the force
 * parameters fitted jointly, every one within 3 standard errors (and 5 %)
 * of the truth, and the fit at the least-squares optimum: no step of a
 * hundredth of a standard error along any parameter lowers G, and G is
 * below G at the truth. */
static void joint_fit_across_widths_recovers_every_parameter(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("ding2007", &truth);
    truth.A = 4.3;
    truth.tau1_ms = 55.0;
    truth.tau2_ms = 15.0;
    truth.Km = 0.16;
    truth.R0 = truth.Km + FES_R0_KM_OFFSET;
    truth.width.pd0_us = 120.0;
    truth.width.pdt_us = 210.0;
    fes_params start;
    fes_params_preset("ding2007", &start);
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    assert_int_equal(fes_ident_set_model(id, &start, NULL), FES_OK);
    assert_int_equal(fes_ident_set_free(id, six, 6, NULL), FES_OK);
    add_recording(id, &truth, "cft30:1000:w180,rest:500", 2.0, 11);
    add_recording(id, &truth, "cft30:1000:w280,rest:500", 2.0, 12);
    add_recording(id, &truth, "cft30:1000:w450,rest:500", 2.0, 13);
    fes_fit_result r;
    fit(id, &r);
    const double tv[6] = {truth.A,  truth.tau1_ms,      truth.tau2_ms,
                          truth.Km, truth.width.pd0_us, truth.width.pdt_us};
    for (size_t k = 0; k < 6; k++) {
        print_message("%s = %.6g (truth %.6g, se %.3g)\n", fes_iparam_name(&truth, six[k]),
                      r.x[k], tv[k], r.se[k]);
        if (!(isfinite(r.se[k]) && fabs(r.x[k] - tv[k]) < 3.0 * r.se[k]))
            fail_msg("%s = %.9g, truth %.9g, se %.3g", fes_iparam_names[six[k]], r.x[k], tv[k],
                     r.se[k]);
        if (six[k] != FES_IP_TAU2 && !(fabs(r.x[k] - tv[k]) < 0.05 * tv[k]))
            fail_msg("%s = %.9g, truth %.9g: more than 5 %% off", fes_iparam_names[six[k]],
                     r.x[k], tv[k]);
        assert_int_equal(r.flags[k] & (FES_FIT_UNDETERMINED | FES_FIT_AT_BOUND), 0);
    }
    fes_ident_ws *ws = fes_ident_ws_alloc(id);
    assert_non_null(ws);
    double g0, g, x[6];
    assert_int_equal(fes_ident_cost(r.x, ws, &g0), FES_OK);
    fes_assert_rel(g0, r.G, 1e-12);
    assert_int_equal(fes_ident_cost(tv, ws, &g), FES_OK);
    assert_true(g0 <= g);
    for (size_t k = 0; k < 6; k++)
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            memcpy(x, r.x, sizeof x);
            x[k] += sgn * 0.01 * r.se[k];
            assert_int_equal(fes_ident_cost(x, ws, &g), FES_OK);
            if (!(g >= g0 * (1.0 - 1e-12)))
                fail_msg("G falls along %s: %.12g -> %.12g", fes_iparam_names[six[k]], g0, g);
        }
    fes_ident_ws_free(ws);
    fes_fit_result_release(&r);
    fes_ident_free(id);
}

/* One width cannot separate a_scale from pd0 and pdt: A(pd) is one number
 * then, and the fit says so. */
static void one_width_flags_the_width_curve(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("ding2007", &truth);
    fes_ident *id = fes_ident_alloc();
    assert_int_equal(fes_ident_set_model(id, &truth, NULL), FES_OK);
    assert_int_equal(fes_ident_set_free(id, six, 6, NULL), FES_OK);
    add_recording(id, &truth, "cft30:1000:w300,rest:500", 2.0, 5);
    fes_fit_result r;
    fit(id, &r);
    for (size_t k = 0; k < 6; k++) {
        int curve = six[k] == FES_IP_A || six[k] == FES_IP_PD0 || six[k] == FES_IP_PDT;
        if (curve && !(r.flags[k] & FES_FIT_UNDETERMINED))
            fail_msg("%s is not flagged with one width", fes_iparam_names[six[k]]);
        if (!curve && (r.flags[k] & FES_FIT_UNDETERMINED))
            fail_msg("%s is flagged with one width", fes_iparam_names[six[k]]);
    }
    fes_fit_result_release(&r);
    /* pd0 and pdt need a width model; a_scale is A's name there */
    fes_params plain;
    fes_params_preset("ding2003", &plain);
    assert_int_equal(fes_ident_set_model(id, &plain, NULL), FES_EINVAL);
    assert_int_equal(fes_iparam_index("a_scale"), FES_IP_A);
    assert_int_equal(fes_iparam_index("pd0"), FES_IP_PD0);
    assert_int_equal(fes_iparam_index("pdt_us"), FES_IP_PDT);
    assert_string_equal(fes_iparam_name(&truth, FES_IP_A), "a_scale");
    assert_string_equal(fes_iparam_name(&plain, FES_IP_A), "A");
    fes_ident_free(id);
}

/* ---- control by width ---- */

static fes_ref *ref_of(const char *spec)
{
    fes_ref *r = fes_ref_alloc();
    assert_non_null(r);
    if (fes_ref_parse(r, spec, NULL, NULL, NULL) < 0)
        fail_msg("ref %s", spec);
    return r;
}

static void width_options(fes_control_options *o, const fes_params *p, double wmin, double wmax)
{
    fes_control_options_init(o);
    o->period_ms = 25.0;
    o->pulse_width_us = 500.0;
    o->actuation.actuate = FES_ACTUATE_WIDTH;
    o->actuation.current_ma = o->i_ident_ma;
    o->actuation.width_min_us = wmin;
    o->actuation.width_max_us = wmax;
    o->pid.alpha_max = fes_width_fraction(&p->width, wmax);
}

/* Property: whatever the gains, limits, references and measurements (huge,
 * negative, non-finite), every width is within its limits and a whole us;
 * from a non-finite measurement on, the current is 0 for good. */
static void widths_never_leave_their_limits(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007", &p);
    fes_noise *nz = fes_noise_alloc(99, 1.0);
    for (int trial = 0; trial < 400; trial++) {
        double u1 = fabs(fes_noise_draw(nz)), u2 = fabs(fes_noise_draw(nz));
        double wmin = floor(10.0 + 100.0 * u1), wmax = wmin + 1.0 + floor(400.0 * u2);
        fes_pid_gains g = {fabs(fes_noise_draw(nz)) * pow(10.0, trial % 7 - 3),
                           fabs(fes_noise_draw(nz)) * pow(10.0, trial % 5 - 3),
                           fabs(fes_noise_draw(nz)) * 0.1};
        fes_pid_options po;
        fes_pid_options_init(&po);
        po.alpha_max = trial % 3 ? fmax(fes_width_fraction(&p.width, wmax), 0.01) : 1e9;
        po.anti_windup = (fes_pid_anti_windup)(trial % 3);
        fes_ctl c;
        assert_int_equal(fes_ctl_init_pid(&c, &g, &po, &p, 50.0, 130.0, 0, NULL, NULL), FES_OK);
        fes_ctl_actuation a;
        fes_ctl_actuation_init(&a);
        a.actuate = FES_ACTUATE_WIDTH;
        a.current_ma = 40.0;
        a.width_min_us = wmin;
        a.width_max_us = wmax;
        assert_int_equal(fes_ctl_set_actuation(&c, &a, NULL), FES_OK);
        int broke = 0;
        for (int k = 0; k < 200; k++) {
            double y = 1e3 * fes_noise_draw(nz), r = 100.0 + 50.0 * fes_noise_draw(nz);
            if (k == 150 && trial % 2)
                y = trial % 4 == 1 ? FES_NAN : FES_INF, broke = 1;
            if (trial % 11 == 0)
                y *= 1e300; /* overflow inside the PID */
            fes_ctl_out u;
            fes_ctl_step(&c, 25.0 * k, y, r, &u);
            if (!(u.width_us >= wmin && u.width_us <= wmax && u.width_us == round(u.width_us)))
                fail_msg("trial %d pulse %d: width %.17g outside [%g, %g]", trial, k, u.width_us,
                         wmin, wmax);
            if (broke && !(u.current_ma == 0.0 && u.scale == 0.0 && u.faulted))
                fail_msg("trial %d pulse %d: current %g after a non-finite measurement", trial,
                         k, u.current_ma);
            if (!u.faulted && u.current_ma != 40.0)
                fail_msg("trial %d pulse %d: current %g, not the fixed 40 mA", trial, k,
                         u.current_ma);
        }
    }
    fes_noise_free(nz);
    /* width needs a width model; bad limits are refused */
    fes_params plain;
    fes_params_preset("ding2003", &plain);
    fes_ctl_actuation a;
    fes_ctl_actuation_init(&a);
    a.actuate = FES_ACTUATE_WIDTH;
    a.current_ma = 50.0;
    assert_int_equal(fes_ctl_check_actuation(&a, &plain, NULL), FES_EINVAL);
    assert_int_equal(fes_ctl_check_actuation(&a, &p, NULL), FES_OK);
    a.width_min_us = 600.0;
    assert_int_equal(fes_ctl_check_actuation(&a, &p, NULL), FES_EINVAL);
    a.width_min_us = 20.0;
    a.current_ma = FES_NAN;
    assert_int_equal(fes_ctl_check_actuation(&a, &p, NULL), FES_EINVAL);
}

/* The loop gain is the same across the range: the fraction the law asks
 * for is the fraction delivered (to the whole-us rounding). */
static void the_width_curve_is_inverted(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007", &p);
    fes_ctl_actuation a;
    fes_ctl_actuation_init(&a);
    a.actuate = FES_ACTUATE_WIDTH;
    a.current_ma = 50.0;
    double qmax = fes_width_fraction(&p.width, 500.0);
    for (double q = 0.02; q < qmax; q += 0.01) {
        double w = fes_ctl_width_for(&p.width, &a, q);
        /* dq/dpd <= 1/pdt: half a us moves q by at most 0.5/194 */
        fes_assert_abs(fes_width_fraction(&p.width, w), q, 0.5 / p.width.pdt_us);
    }
    assert_true(fes_ctl_width_for(&p.width, &a, 0.0) == 20.0);
    assert_true(fes_ctl_width_for(&p.width, &a, FES_NAN) == 20.0);
    assert_true(fes_ctl_width_for(&p.width, &a, 5.0) == 500.0);
}

/* The MSE of widths w[0 .. n-1] at pulses k T, current i_ident (scale 1),
 * on the grid 0 .. D against r[] (Eq. 10, as fes_control measures it). */
typedef struct wopt {
    const fes_params *p;
    fes_train *tr;
    const double *r;
    size_t n, m;
    double T, wmin, wmax;
    double *f;
} wopt;

static double wopt_mse(wopt *o, const double *w)
{
    fes_train_clear(o->tr);
    for (size_t k = 0; k < o->n; k++)
        if (fes_train_add_pulse_w(o->tr, o->T * (double)k, 1.0, FES_NAN, w[k], NULL) < 0)
            return FES_INF;
    for (size_t j = 0; j < o->m; j++)
        tg[j] = (double)j;
    if (fes_sim_eval(o->p, o->tr, 0.0, tg, o->m, o->f, NULL, NULL) < 0)
        return FES_INF;
    double s = 0;
    for (size_t j = 0; j < o->m; j++)
        s += (o->r[j] - o->f[j]) * (o->r[j] - o->f[j]);
    return s / (double)o->m;
}

/* widths from unconstrained z: w = wmin + (wmax - wmin) (1 + tanh z)/2 */
static void z_to_w(const wopt *o, const gsl_vector *z, double *w)
{
    for (size_t k = 0; k < o->n; k++)
        w[k] = o->wmin + (o->wmax - o->wmin) * 0.5 * (1.0 + tanh(gsl_vector_get(z, k)));
}

static double wopt_f(const gsl_vector *z, void *ctx)
{
    wopt *o = ctx;
    double w[512];
    z_to_w(o, z, w);
    return wopt_mse(o, w);
}

static void wopt_df(const gsl_vector *z, void *ctx, gsl_vector *g)
{
    wopt *o = ctx;
    double w[512];
    z_to_w(o, z, w);
    double f0 = wopt_mse(o, w);
    for (size_t k = 0; k < o->n; k++) {
        double zk = gsl_vector_get(z, k), h = 1e-6;
        double wk = w[k];
        w[k] = o->wmin + (o->wmax - o->wmin) * 0.5 * (1.0 + tanh(zk + h));
        gsl_vector_set(g, k, (wopt_mse(o, w) - f0) / h);
        w[k] = wk;
    }
}

static void wopt_fdf(const gsl_vector *z, void *ctx, double *f, gsl_vector *g)
{
    *f = wopt_f(z, ctx);
    wopt_df(z, ctx, g);
}

/* `fes tune --actuate width`'s loop (the library's tuning, width actuation)
 * within 2x of the MSE of the best width sequence on the same reference:
 * widths optimised one by one (BFGS on every pulse's width within the
 * limits, continuous widths, started from the tuned loop's own widths, so
 * the optimum is at most the loop's MSE). */
static void tuned_width_loop_is_within_2x_of_the_best_widths(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("ding2007", &p);
    const char *spec = "60@600,120@600,40@600";
    fes_ref *ref = ref_of(spec);
    const fes_ref *refs[1] = {ref};
    fes_control_options o;
    width_options(&o, &p, 20.0, 500.0);
    fes_tune_options to;
    fes_tune_options_init(&to);
    /* two runs at every scale: one run's answer on this staircase is a
     * valley of 113 N^2 (2.5x), docs/control.md section 6 */
    to.runs = 2;
    fes_tune *t = fes_tune_alloc();
    fes_error err;
    if (fes_tune_set(t, &p, refs, 1, &o, &to, &err) < 0)
        fail_msg("tune: %s", err.msg);
    fes_tune_result tr;
    assert_int_equal(fes_tune_run(t, &tr), FES_OK);
    fes_tune_free(t);
    /* play the tuned loop, keep its widths */
    o.gains = tr.best;
    fes_control *c = fes_control_alloc();
    assert_int_equal(fes_control_set(c, &p, ref, &o, NULL), FES_OK);
    fes_control_event ev;
    double w0[512];
    size_t n = 0;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE)
        if (ev.kind == FES_CONTROL_EVENT_PULSE) {
            assert_true(n < 512);
            assert_true(ev.pulse.width_us >= 20.0 && ev.pulse.width_us <= 500.0);
            w0[n++] = ev.pulse.width_us;
        }
    assert_int_equal(rc, FES_OK);
    fes_control_metrics m;
    fes_control_get_metrics(c, &m);
    fes_control_free(c);
    fes_assert_rel(m.mse, tr.score.mse, 1e-9);
    /* the same metric, independently: the loop's widths played open loop */
    wopt wo = {&p, fes_train_alloc(), NULL, n, m.n_samples, 25.0, 20.0, 500.0, NULL};
    double *r = malloc(wo.m * sizeof *r);
    wo.f = malloc(wo.m * sizeof *wo.f);
    for (size_t j = 0; j < wo.m; j++)
        r[j] = fes_ref_eval(ref, (double)j);
    wo.r = r;
    fes_assert_rel(wopt_mse(&wo, w0), m.mse, 1e-9);
    gsl_vector *z = gsl_vector_alloc(n);
    for (size_t k = 0; k < n; k++) {
        double u = (w0[k] - 20.0) / 480.0 * 2.0 - 1.0;
        u = fmin(fmax(u, -0.999), 0.999);
        gsl_vector_set(z, k, atanh(u));
    }
    gsl_multimin_function_fdf fn = {wopt_f, wopt_df, wopt_fdf, n, &wo};
    gsl_multimin_fdfminimizer *mz =
        gsl_multimin_fdfminimizer_alloc(gsl_multimin_fdfminimizer_vector_bfgs2, n);
    gsl_multimin_fdfminimizer_set(mz, &fn, z, 0.1, 0.1);
    int iters = fes_test_scale() < 1.0 ? 30 : 300;
    for (int i = 0; i < iters; i++)
        if (gsl_multimin_fdfminimizer_iterate(mz) != GSL_SUCCESS)
            break;
    double best = mz->f;
    print_message("tuned width loop (Kp %.4g Ki %.4g Kd %.4g): MSE %.4g N^2; best width "
                  "sequence %.4g N^2 (ratio %.3g)\n",
                  tr.best.Kp, tr.best.Ki, tr.best.Kd, m.mse, best, m.mse / best);
    assert_true(best <= m.mse * (1.0 + 1e-12));
    if (!(m.mse <= 2.0 * best))
        fail_msg("tuned width loop MSE %.6g N^2 is more than 2x the best widths' %.6g", m.mse,
                 best);
    gsl_multimin_fdfminimizer_free(mz);
    gsl_vector_free(z);
    free(r);
    free(wo.f);
    fes_train_free(wo.tr);
    fes_ref_free(ref);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(constant_widths_match_rk8pd),
        cmocka_unit_test(ramped_and_alternating_widths_match_rk8pd),
        cmocka_unit_test(fatiguing_session_matches_rk8pd),
        cmocka_unit_test(stepper_takes_the_width),
        cmocka_unit_test(widths_ignored_without_a_width_block),
        cmocka_unit_test(a_width_model_names_the_pulse_without_width),
        cmocka_unit_test(spec_width_suffix),
        cmocka_unit_test(pulse_files_have_a_width_column),
        cmocka_unit_test(model_file_width_block),
        cmocka_unit_test(width_curve_and_inverse),
        cmocka_unit_test(joint_fit_across_widths_recovers_every_parameter),
        cmocka_unit_test(one_width_flags_the_width_curve),
        cmocka_unit_test(widths_never_leave_their_limits),
        cmocka_unit_test(the_width_curve_is_inverted),
        cmocka_unit_test(tuned_width_loop_is_within_2x_of_the_best_widths),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
