/*
 * test_options.c - the option layer of fes/options.h and the library's own
 * refusals (fes_control_set, fes_ctl_set_actuation): a current in use above
 * the limit, inverted, negative or non-finite widths, a charge above the
 * limit, a period above it; the fit's free, fix and bounds grammar.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/json.h"
#include "fes/model_json.h"
#include "fes/options.h"
#include "test_util.h"

static fes_params model(const char *name)
{
    fes_params p;
    assert_int_equal(fes_params_preset(name, &p), FES_OK);
    return p;
}

/* Build spec s on model name; returns rc and leaves the message in err. */
static int build(const fes_loop_spec *s, const char *name, fes_control_options *o, fes_error *err)
{
    fes_params p = model(name);
    return fes_loop_options(s, &p, fes_option_cli_name, o, err);
}

static void expect_msg(const fes_error *err, const char *part)
{
    if (!strstr(err->msg, part))
        fail_msg("message '%s' lacks '%s'", err->msg, part);
}

static void a_defaulted_current_above_the_limit_is_refused(void **state)
{
    (void)state;
    fes_loop_spec s;
    fes_loop_spec_init(&s);
    s.period_ms = 25;
    s.actuate = FES_ACTUATE_WIDTH;
    s.i_ident_ma = 1000;
    s.i_max_ma = 60;
    fes_control_options o;
    fes_error err;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--current 1000 mA (the default: --i-ident) is above --i-max 60 mA");
    assert_string_equal(err.source, "i_ident");
    /* given: named as given */
    s.i_ident_ma = 50;
    s.current_ma = 400;
    s.i_max_ma = 130;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--current 400 mA is above --i-max 130 mA");
    /* the charge at the widest pulse */
    s.current_ma = 130;
    s.width_max_us = 600;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "78 uC a phase: above the limit of 65 uC");
    /* within: built, the current the one given */
    s.width_max_us = 500;
    assert_int_equal(build(&s, "ding2007", &o, &err), FES_OK);
    assert_true(o.actuation.current_ma == 130.0);
}

static void widths_may_be_equal_never_inverted_negative_or_not_finite(void **state)
{
    (void)state;
    fes_loop_spec s;
    fes_loop_spec_init(&s);
    s.period_ms = 25;
    s.actuate = FES_ACTUATE_WIDTH;
    fes_control_options o;
    fes_error err;
    s.width_min_us = s.width_max_us = 300;
    assert_int_equal(build(&s, "ding2007", &o, &err), FES_OK);
    s.width_min_us = 301;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--width-min 301 us must be below --width-max 300 us");
    s.width_min_us = -1;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--width-min: -1 must be >= 0 us");
    s.width_min_us = 20;
    s.width_max_us = (double)INFINITY;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--width-max: inf must be > 0 us");
    /* a model without a width block */
    s.width_max_us = 500;
    assert_true(build(&s, "paper", &o, &err) < 0);
    expect_msg(&err, "--actuate width: the model has no width block");
}

static void the_library_refuses_what_no_caller_may_pass(void **state)
{
    (void)state;
    /* fes_control_set itself, without the option layer (Python's old path) */
    fes_params p = model("ding2007");
    fes_ref *ref = fes_ref_alloc();
    fes_error err;
    assert_int_equal(fes_ref_parse(ref, "50@200", NULL, NULL, &err), FES_OK);
    fes_control *c = fes_control_alloc();
    fes_control_options o;
    fes_control_options_init(&o);
    o.period_ms = 25;
    o.actuation.actuate = FES_ACTUATE_WIDTH;
    o.actuation.current_ma = 400;
    o.pid.alpha_max = 0.9;
    assert_true(fes_control_set(c, &p, ref, &o, &err) < 0);
    expect_msg(&err, "current 400 mA is above i_max 130 mA");
    o.actuation.current_ma = 130;
    o.actuation.width_max_us = 501;
    assert_true(fes_control_set(c, &p, ref, &o, &err) < 0);
    expect_msg(&err, "uC a phase");
    o.actuation.width_max_us = o.actuation.width_min_us = 200; /* one width */
    assert_int_equal(fes_control_set(c, &p, ref, &o, &err), FES_OK);
    o.actuation.width_min_us = 201;
    assert_true(fes_control_set(c, &p, ref, &o, &err) < 0);
    /* a period past the limit: refused, not run */
    fes_control_options_init(&o);
    o.period_ms = 1e300;
    fes_params q = model("paper");
    assert_true(fes_control_set(c, &q, ref, &o, &err) < 0);
    expect_msg(&err, "above the limit");
    /* gains that are not finite */
    fes_control_options_init(&o);
    o.gains.Kp = (double)NAN;
    assert_true(fes_control_set(c, &q, ref, &o, &err) < 0);
    fes_pid_gains g = {1, (double)INFINITY, 0};
    assert_true(fes_gains_check(&g, "x.json", &err) < 0);
    expect_msg(&err, "Ki = inf must be finite and >= 0");
    /* a gain is a JSON number: "1" is text, refused */
    json_t *j = NULL;
    assert_int_equal(fes_json_parse("{\"Kp\": \"1\", \"Ki\": 0, \"Kd\": 0}", "g.json", &j, &err),
                     FES_OK);
    assert_true(fes_gains_from_json(j, "g.json", &g, &err) < 0);
    expect_msg(&err, "'Kp' is not a number");
    json_decref(j);
    fes_control_free(c);
    fes_ref_free(ref);
}

static void a_derived_alpha_max_is_named_by_what_the_user_gave(void **state)
{
    (void)state;
    fes_loop_spec s;
    fes_loop_spec_init(&s);
    s.period_ms = 25;
    s.alpha_min = 0.9;
    s.actuate = FES_ACTUATE_WIDTH;
    s.width_max_us = 300;
    fes_control_options o;
    fes_error err;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "(the width fraction at --width-max 300 us) must be above --alpha-min 0.9");
    assert_null(strstr(err.msg, "--alpha-max"));
    s.period_ms = 1e300;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--period: 1e+300 is above the limit of 1e+06 ms");
    s.period_ms = (double)NAN;
    assert_true(build(&s, "ding2007", &o, &err) < 0);
    expect_msg(&err, "--period is required");
}

static void the_fit_grammar_is_one(void **state)
{
    (void)state;
    fes_params p = model("paper");
    fes_fit_spec s;
    fes_error err;
    fes_fit_spec_init(&s, &p, fes_option_cli_name);
    assert_int_equal(fes_fit_spec_parse_fix(&s, "tau1=50", &err), FES_OK);
    assert_int_equal(fes_fit_spec_parse_free(&s, "5", &err), FES_OK);
    /* the order table, tau1 held */
    assert_int_equal(s.n_free, 4);
    assert_int_equal(s.which[0], FES_IP_A);
    assert_int_equal(s.which[1], FES_IP_TAU2);
    assert_int_equal(s.which[3], FES_IP_R0);
    assert_true(s.base.tau1_ms == 50.0);
    static const struct {
        int kind; /* 0 fix, 1 free, 2 bounds */
        const char *text, *msg;
    } bad[] = {
        {0, "tau1", "--fix: 'tau1' is not NAME=VALUE"},
        {0, "nosuch=1", "--fix: unknown parameter 'nosuch'"},
        {0, "A=abc", "--fix: 'abc' is not a number"},
        {0, "A=1e999", "--fix: '1e999' is out of range"},
        {0, "A=1,A=2", "--fix: 'A' given twice"},
        {0, "alpha_A=1", "--fix alpha_A: the model has no fatigue block (give --model with one)"},
        {0, "offset=1", "--fix offset: use --baseline N"},
        {0, "A=1,,tau2=3", "--fix: empty item in 'A=1,,tau2=3'"},
        {1, "A,tua1", "--free: unknown parameter 'tua1' (4, 5, 6 or names such as A,tau1)"},
        {1, "A,A", "--free: 'A' given twice"},
        {1, "tau1", "--free: 'tau1' is also held by --fix"},
        {1, "", "--free: empty item in ''"},
        {2, "A", "--bounds: 'A' is not NAME=LO:HI"},
        {2, "nosuch=1:2", "--bounds: unknown parameter 'nosuch'"},
        {2, "A=0:nan", "--bounds: 'nan' is not a number"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        fes_fit_spec t;
        fes_fit_spec_init(&t, &p, fes_option_cli_name);
        assert_int_equal(fes_fit_spec_parse_fix(&t, "tau1=50", &err), FES_OK);
        int rc = bad[i].kind == 0   ? fes_fit_spec_parse_fix(&t, bad[i].text, &err)
                 : bad[i].kind == 1 ? fes_fit_spec_parse_free(&t, bad[i].text, &err)
                                    : fes_fit_spec_parse_bounds(&t, bad[i].text, &err);
        if (rc >= 0)
            fail_msg("'%s' accepted", bad[i].text);
        expect_msg(&err, bad[i].msg);
    }
    char longtext[1100];
    memset(longtext, 'A', sizeof longtext - 1);
    longtext[sizeof longtext - 1] = '\0';
    assert_true(fes_fit_spec_parse_free(&s, longtext, &err) < 0);
    expect_msg(&err, "--free: the value is longer than 1023 bytes");
    /* without a namer, the keys */
    fes_fit_spec_init(&s, &p, NULL);
    assert_true(fes_fit_spec_free_count(&s, 7, &err) < 0);
    expect_msg(&err, "free: 7 is not 4, 5, 6 or parameter names");
    /* apply: the bounds checked against the free set */
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    fes_fit_spec_init(&s, &p, fes_option_cli_name);
    assert_int_equal(fes_fit_spec_parse_free(&s, "4", &err), FES_OK);
    assert_int_equal(fes_fit_spec_parse_bounds(&s, "R0=1:2", &err), FES_OK);
    assert_true(fes_fit_spec_apply(&s, 0, id, &err) < 0);
    expect_msg(&err, "--bounds: ");
    fes_ident_free(id);
    /* the paper's variant brings its linear space */
    fes_fit_options fo;
    fes_fit_options_init(&fo);
    fes_fit_options_set_variant(&fo, FES_PSO_PAPER);
    assert_int_equal(fo.space, FES_FIT_SPACE_LINEAR);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(a_defaulted_current_above_the_limit_is_refused),
        cmocka_unit_test(widths_may_be_equal_never_inverted_negative_or_not_finite),
        cmocka_unit_test(the_library_refuses_what_no_caller_may_pass),
        cmocka_unit_test(a_derived_alpha_max_is_named_by_what_the_user_gave),
        cmocka_unit_test(the_fit_grammar_is_one),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
