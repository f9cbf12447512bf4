/*
 * test_io.c - CSV reading of real-world layouts and hostile inputs, force
 * recordings, pulse files, JSON parameter files, atomic output files, and
 * clean failure when an allocation fails.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

#include "fes/io.h"
#include "fes/names.h"
#include "fes_internal.h"
#include "test_util.h"

static fes_table *parse_ok(const char *text, fes_csv_header h)
{
    fes_table *t;
    fes_error err;
    if (fes_csv_parse(text, strlen(text), "mem.csv", h, &t, &err) != FES_OK)
        fail_msg("parse failed: %s (line %zu)", err.msg, err.line);
    return t;
}

static void parse_fails(const char *text, size_t line, const char *needle)
{
    fes_table *t = NULL;
    fes_error err;
    fes_error_clear(&err);
    int rc = fes_csv_parse(text, strlen(text), "mem.csv", FES_CSV_HEADER_REQUIRED, &t, &err);
    if (rc >= 0)
        fail_msg("accepted: %.60s", text);
    assert_null(t);
    if (!strstr(err.msg, needle))
        fail_msg("message '%s' lacks '%s'", err.msg, needle);
    if (line && err.line != line)
        fail_msg("'%s': line %zu, expected %zu", err.msg, err.line, line);
    assert_string_equal(err.source, "mem.csv");
}

static void csv_layouts(void **state)
{
    (void)state;
    fes_table *t = parse_ok("t_ms,force_n\n0,1.5\n1,2.5\n", FES_CSV_HEADER_REQUIRED);
    assert_int_equal(t->nrows, 2);
    assert_int_equal(t->ncols, 2);
    assert_string_equal(t->names[1], "force_n");
    fes_assert_abs(t->cols[1][1], 2.5, 0);
    fes_table_free(t);
    /* CRLF, BOM, comments, blank lines, quotes, spaces */
    t = parse_ok("\xEF\xBB\xBF# exported by X\r\n\"t_ms\" , \"force_n\"\r\n\r\n 0 , 1e-3\r\n# mid\r\n"
                 "1,-2.25E+1\r\n",
                 FES_CSV_HEADER_REQUIRED);
    assert_int_equal(t->nrows, 2);
    assert_string_equal(t->names[0], "t_ms");
    fes_assert_abs(t->cols[1][1], -22.5, 0);
    assert_int_equal(t->lines[1], 6);
    fes_table_free(t);
    /* semicolons with decimal commas */
    t = parse_ok("t_ms;force_n\n0;1,5\n1;2,75\n", FES_CSV_HEADER_REQUIRED);
    fes_assert_abs(t->cols[1][1], 2.75, 0);
    assert_int_equal(t->delim, ';');
    fes_table_free(t);
    /* tabs */
    t = parse_ok("t_ms\tforce_n\n0\t1\n2\t3\n", FES_CSV_HEADER_REQUIRED);
    fes_assert_abs(t->cols[0][1], 2, 0);
    fes_table_free(t);
    /* lone CR line ends, no final newline */
    t = parse_ok("a,b\r1,2\r3,4", FES_CSV_HEADER_REQUIRED);
    assert_int_equal(t->nrows, 2);
    fes_table_free(t);
    /* header auto-detection */
    t = parse_ok("0,1\n5,1\n", FES_CSV_HEADER_AUTO);
    assert_false(t->has_header);
    assert_int_equal(t->nrows, 2);
    fes_table_free(t);
}

static void csv_hostile_inputs(void **state)
{
    (void)state;
    parse_fails("", 0, "empty");
    parse_fails("# only a comment\n\n", 0, "empty");
    parse_fails("t_ms,force_n\n", 0, "no data");
    parse_fails("t_ms,force_n\n0,1\n1,abc\n", 3, "abc");
    parse_fails("t_ms,force_n\n0,1\n1,2,3\n", 3, "expected 2 fields, found 3");
    parse_fails("t_ms,force_n\n0,1\n1\n", 3, "found 1");
    parse_fails("t_ms,force_n\n0,nan\n", 2, "not a finite number");
    parse_fails("t_ms,force_n\n0,inf\n", 2, "not a finite number");
    parse_fails("t_ms,force_n\n0,1e999\n", 2, "out of range");
    parse_fails("t_ms,force_n\n0,\n", 2, "empty field");
    parse_fails("t_ms,force_n\n0,0x1p3\n", 2, "not a finite number");
    parse_fails("t_ms,force_n\n0,1.2.3\n", 2, "not a finite number");
    const char bin[] = "t_ms,force_n\n0,1\n\0\x01\x02";
    fes_table *t;
    fes_error err;
    assert_int_equal(fes_csv_parse(bin, sizeof bin - 1, "bin", FES_CSV_HEADER_REQUIRED, &t, &err),
                     FES_EPARSE);
    assert_non_null(strstr(err.msg, "binary"));
    assert_int_equal(err.line, 3);
    /* a 10 MB line */
    size_t big = 10u << 20;
    char *s = malloc(big + 32);
    strcpy(s, "t_ms,force_n\n");
    memset(s + 13, '1', big);
    strcpy(s + 13 + big, ",2\n");
    assert_int_equal(fes_csv_parse(s, strlen(s), "big", FES_CSV_HEADER_REQUIRED, &t, &err),
                     FES_EPARSE);
    assert_non_null(strstr(err.msg, "longer"));
    assert_int_equal(err.line, 2);
    free(s);
}

static void series_reading(void **state)
{
    (void)state;
    const char *path =
        fes_scratch_file("rec.csv", "time_s;F;other\n1,000;0,5;9\n1,001;0,75;9\n1,0025;1;9\n");
    fes_series_options o;
    fes_series_options_init(&o);
    fes_series *s;
    fes_error err;
    assert_int_equal(fes_series_read(path, &o, &s, &err), FES_EPARSE);
    assert_non_null(strstr(err.msg, "no column 't_ms'"));
    assert_non_null(strstr(err.msg, "time_s"));
    o.time_col = "time_s";
    o.force_col = "F";
    o.time_scale = 1000.0;
    assert_int_equal(fes_series_read(path, &o, &s, &err), FES_OK);
    assert_int_equal(s->n, 3);
    fes_assert_rel(s->t_ms[0], 1000.0, 1e-15);
    fes_assert_rel(s->t_ms[2], 1002.5, 1e-15);
    fes_assert_abs(s->force_n[1], 0.75, 0);
    fes_series_free(s);

    path = fes_scratch_file("dup.csv", "t_ms,force_n\n0,1\n1,2\n1,3\n");
    assert_int_equal(fes_series_read(path, NULL, &s, &err), FES_EPARSE);
    assert_int_equal(err.line, 4);
    assert_non_null(strstr(err.msg, "equal"));
    path = fes_scratch_file("dec.csv", "t_ms,force_n\n0,1\n2,2\n1,3\n");
    assert_int_equal(fes_series_read(path, NULL, &s, &err), FES_EPARSE);
    assert_non_null(strstr(err.msg, "before"));
    path = fes_scratch_file("one.csv", "t_ms,force_n\n0,1\n");
    assert_int_equal(fes_series_read(path, NULL, &s, &err), FES_EPARSE);
    assert_non_null(strstr(err.msg, "one data row"));
    assert_int_equal(fes_series_read("/nonexistent/x.csv", NULL, &s, &err), FES_EIO);
    assert_non_null(strstr(err.msg, "No such file"));
    assert_int_equal(fes_series_read("/", NULL, &s, &err), FES_EIO);
}

static void pulse_files(void **state)
{
    (void)state;
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_int_equal(fes_pulses_read(fes_scratch_file("p1.csv", "t_ms\n0\n32.1\n63.9\n"), tr, NULL,
                                     &err),
                     FES_OK);
    assert_int_equal(tr->n, 3);
    fes_assert_abs(tr->alpha[2], 1.0, 0);
    fes_assert_abs(tr->end_ms, 63.9, 0);
    fes_train_clear(tr);
    assert_int_equal(fes_pulses_read(fes_scratch_file("p2.csv", "0,0.5\n30,0.75\n"), tr, NULL,
                                     &err),
                     FES_OK);
    fes_assert_abs(tr->alpha[1], 0.75, 0);
    fes_train_clear(tr);
    assert_int_equal(fes_pulses_read(fes_scratch_file("p3.csv", "t_ms,current_ma\n0,40\n30,55\n"),
                                     tr, NULL, &err),
                     FES_OK);
    fes_assert_abs(tr->current_ma[1], 55, 0);
    fes_train_clear(tr);
    assert_true(fes_pulses_read(fes_scratch_file("p4.csv", "t_ms\n0\n30\n20\n"), tr, NULL, &err) <
                0);
    assert_int_equal(err.line, 4);
    fes_train_clear(tr);
    assert_true(fes_pulses_read(fes_scratch_file("p5.csv", "t_ms,alpha\n0,1\n30,-1\n"), tr, NULL,
                                &err) < 0);
    assert_non_null(strstr(err.msg, "alpha"));
    fes_train_clear(tr);
    assert_true(fes_pulses_read(fes_scratch_file("p6.csv", "t_ms,alpha,current_ma\n0,1,3\n"), tr,
                                NULL, &err) < 0);
    assert_non_null(strstr(err.msg, "both"));
    fes_train_clear(tr);
    /* via a SPEC, errors name the file */
    const char *bad = fes_scratch_file("p7.csv", "t_ms\n0\nx\n");
    char spec[4200];
    snprintf(spec, sizeof spec, "file:%s", bad);
    assert_true(fes_train_from_spec(tr, spec, "--train", &err) < 0);
    assert_string_equal(err.source, bad);
    assert_int_equal(err.line, 3);
    fes_train_free(tr);
}

static void params_json(void **state)
{
    (void)state;
    fes_params p;
    fes_error err;
    assert_int_equal(fes_params_from_json_text(
                         "{\"params\": {\"A\": 2.5, \"tau1\": 40, \"tau2\": 90.5, \"Km\": 0.25}}",
                         "m.json", &p, &err),
                     FES_OK);
    fes_assert_rel(p.R0, 1.29, 1e-15);
    fes_assert_abs(p.tau_c_ms, 20, 0);
    assert_false(p.has_fatigue);
    /* an identify result with extra top-level keys reads back */
    assert_int_equal(fes_params_from_json_text("{\"G\": 3, \"runs\": [1,2], \"params\": {\"A\": 1, "
                                               "\"tau1\": 40, \"tau2\": 9, \"Km\": 0.2, \"R0\": "
                                               "1.5, \"tau_c\": 15}}",
                                               "m.json", &p, &err),
                     FES_OK);
    fes_assert_abs(p.tau_c_ms, 15, 0);
    static const struct {
        const char *text;
        const char *needle;
    } bad[] = {
        {"{\"params\": {\"A\": 1, \"tau1\": 40, \"tau2\": 9}}", "missing 'Km'"},
        {"{\"params\": {\"A\": 1, \"tua1\": 40, \"tau2\": 9, \"Km\": 1}}", "unknown key 'tua1'"},
        {"{\"params\": {\"A\": \"1\", \"tau1\": 40, \"tau2\": 9, \"Km\": 1}}", "must be a number"},
        {"{\"params\": {\"A\": 1, \"tau1\": -40, \"tau2\": 9, \"Km\": 1}}", "tau1"},
        {"{\"params\": {\"A\": 1e999, \"tau1\": 40, \"tau2\": 9, \"Km\": 1}}", "overflow"},
        {"{\"params\": [1,2]}", "must be an object"},
        {"[1,2]", "expected a JSON object"},
        {"{\"A\": 1, \"tau1\": 40, \"tau2\": 9, \"Km\": 1, \"zz\": 2}", "unknown key 'zz'"},
        {"{\"nothing\": 1}", "no 'params'"},
        {"{\"params\": {\"A\": 1, \"A\": 2}}", "duplicate"},
        {"{\"params\": {\"A\": 1, \"tau1\": 40, \"tau2\": 9, \"Km\": 1}, \"fatigue\": {\"alpha_a\": "
         "1}}",
         "unknown key 'alpha_a'"},
        {"{\"params\": {\"A\": 1, \"tau1\": 40, \"tau2\": 9, \"Km\": 1}, \"fatigue\": "
         "{\"r0_follows_km\": 1}}",
         "true or false"},
        {"{\"params\": {\"A\": 1, \"tau1\": 40, \"tau2\": 9, \"Km\": 1}, \"recruitment\": {\"bs\": "
         "-1}}",
         "bs"},
        {"{\"params\": {\"A\": 1, \"tau1\": 40, \"tau2\": 9, \"Km\": 1, \"fatigue\": {}}, "
         "\"fatigue\": {}}",
         "both"},
        {"{\"params\": ", "end of file"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        fes_error_clear(&err);
        if (fes_params_from_json_text(bad[i].text, "m.json", &p, &err) >= 0)
            fail_msg("accepted: %s", bad[i].text);
        if (!strstr(err.msg, bad[i].needle))
            fail_msg("'%s': message '%s' lacks '%s'", bad[i].text, err.msg, bad[i].needle);
        assert_string_equal(err.source, "m.json");
    }
    /* fatigue and recruitment blocks, defaults for missing keys */
    assert_int_equal(fes_params_from_json_text(
                         "{\"params\": {\"A\": 3, \"tau1\": 50, \"tau2\": 100, \"Km\": 0.1}, "
                         "\"fatigue\": {\"tau_fat\": 90000, \"r0_follows_km\": false}, "
                         "\"recruitment\": {\"Is\": 50}}",
                         "m.json", &p, &err),
                     FES_OK);
    assert_true(p.has_fatigue && p.has_recruitment);
    fes_assert_abs(p.fatigue.tau_fat_ms, 90000, 0);
    fes_assert_abs(p.fatigue.alpha_A, -4.0e-7, 0);
    assert_false(p.fatigue.r0_follows_km);
    fes_assert_abs(p.recruitment.Is_ma, 50, 0);
    fes_assert_abs(p.recruitment.ar, 0.586, 0);
}

static void params_json_round_trip(void **state)
{
    (void)state;
    fes_params p, q;
    fes_error err;
    fes_params_preset("ding2003-fatigue", &p);
    p.has_recruitment = 1;
    fes_recruitment_default(&p.recruitment);
    p.A = 2.0 / 3.0;
    json_t *root = json_object();
    json_object_set_new(root, "params", fes_params_to_json(&p));
    assert_int_equal(fes_params_extensions_to_json(&p, root), FES_OK);
    const char *path = fes_scratch_file("rt.json", NULL);
    assert_int_equal(fes_json_write_file(root, path, &err), FES_OK);
    json_decref(root);
    assert_int_equal(fes_params_from_json_file(path, &q, &err), FES_OK);
    assert_true(memcmp(&p.A, &q.A, sizeof p.A) == 0); /* bit for bit */
    fes_assert_abs(q.fatigue.alpha_Km, p.fatigue.alpha_Km, 0);
    assert_true(q.fatigue.r0_follows_km);
    fes_assert_abs(q.recruitment.cr, p.recruitment.cr, 0);
    assert_int_equal(fes_model_load("paper", &q, &err), FES_OK);
    assert_int_equal(fes_model_load("papr", &q, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "neither a preset"));
    assert_int_equal(fes_model_load("/nonexistent.json", &q, &err), FES_EIO);
}

/* The one model-file reader: the offset a fit carries, a preset's none,
 * the nested form identify writes for its runs, and names that are not
 * models (whose messages name no option: the command adds its flag). */
static void model_file_schema(void **state)
{
    (void)state;
    fes_model_file m;
    fes_error err;
    const char *path = fes_scratch_file(
        "fit.json", "{\"G\": 1, \"params\": {\"A\": 3, \"tau1\": 40, \"tau2\": 60, \"Km\": 0.3},"
                    " \"offset_n\": -1.25}");
    assert_int_equal(fes_model_read_file(path, &m, &err), FES_OK);
    assert_int_equal(m.has_offset, 1);
    fes_assert_abs(m.offset_n, -1.25, 0);
    fes_assert_abs(m.params.A, 3.0, 0);
    assert_int_equal(fes_model_resolve(path, &m, &err), FES_OK);
    fes_assert_abs(m.offset_n, -1.25, 0);
    assert_int_equal(fes_model_resolve("paper", &m, &err), FES_OK);
    assert_int_equal(m.has_offset, 0);
    fes_assert_abs(m.offset_n, 0.0, 0);
    /* null (a fit whose offset was not finite) is no offset */
    assert_int_equal(fes_model_read_text("{\"params\": {\"A\": 3, \"tau1\": 40, \"tau2\": 60, "
                                         "\"Km\": 0.3}, \"offset_n\": null}",
                                         "n.json", &m, &err),
                     FES_OK);
    assert_int_equal(m.has_offset, 0);
    assert_int_equal(fes_model_resolve("papr", &m, &err), FES_EINVAL);
    assert_string_equal(err.source, "");
    assert_null(strstr(err.msg, "--"));
    assert_int_equal(fes_model_resolve("", &m, &err), FES_EINVAL);
    assert_string_equal(err.source, "");

    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    p.has_recruitment = 1;
    fes_recruitment_default(&p.recruitment);
    json_t *nested = fes_model_params_json(&p);
    assert_non_null(json_object_get(nested, "fatigue"));
    json_t *wrap = json_object();
    json_object_set_new(wrap, "params", nested);
    assert_int_equal(fes_model_from_json(wrap, "w", &m, &err), FES_OK);
    assert_int_equal(m.params.has_fatigue, 1);
    assert_int_equal(m.params.has_recruitment, 1);
    assert_true(memcmp(&m.params.fatigue, &p.fatigue, sizeof p.fatigue) == 0);
    json_decref(wrap);
    json_t *top = fes_model_json(&p);
    assert_non_null(json_object_get(top, "params"));
    assert_non_null(json_object_get(top, "recruitment"));
    assert_int_equal(fes_model_from_json(top, "t", &m, &err), FES_OK);
    assert_true(memcmp(&m.params.recruitment, &p.recruitment, sizeof p.recruitment) == 0);
    json_decref(top);
}

static void gain_files(void **state)
{
    (void)state;
    fes_pid_gains g = {0, 0, 0}, in = {0.25, 0.5, 0.125};
    fes_error err;
    json_t *j = fes_gains_json(&in);
    const char *path = fes_scratch_file("gains.json", NULL);
    assert_int_equal(fes_json_write_file(j, path, &err), FES_OK);
    json_decref(j);
    assert_int_equal(fes_gains_read_file(path, &g, &err), FES_OK);
    assert_true(memcmp(&g, &in, sizeof g) == 0);
    static const struct {
        const char *text, *msg;
    } bad[] = {{"{\"Kp\": 1, \"Ki\": 2}", "'Kd' is missing"},
               {"{\"Kp\": 1, \"Ki\": \"x\", \"Kd\": 3}", "'Ki' is not a number"},
               {"{\"Kp\": -1, \"Ki\": 2, \"Kd\": 3}", "Kp = -1 must be finite and >= 0"},
               {"[1, 2, 3]", "'Kp' is missing"}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        const char *p = fes_scratch_file("bad_gains.json", bad[i].text);
        assert_int_equal(fes_gains_read_file(p, &g, &err), FES_EINVAL);
        if (!strstr(err.msg, bad[i].msg))
            fail_msg("%s: got '%s', expected '%s'", bad[i].text, err.msg, bad[i].msg);
        assert_string_equal(err.source, p);
    }
    assert_int_equal(fes_gains_read_file(fes_scratch_file("g.json", "{"), &g, &err), FES_EPARSE);
}

/* A missing column's message offers the caller's hint, and none by default. */
static void series_column_hints(void **state)
{
    (void)state;
    const char *path = fes_scratch_file("rec.csv", "t_ms,F\n0,1\n1,2\n");
    fes_series_options o;
    fes_series_options_init(&o);
    fes_series *s = NULL;
    fes_error err;
    assert_int_equal(fes_series_read(path, &o, &s, &err), FES_EPARSE);
    assert_non_null(strstr(err.msg, "no column 'force_n' (columns: 't_ms', 'F')"));
    assert_null(strstr(err.msg, "choose"));
    o.force_col_hint = "the force option";
    assert_int_equal(fes_series_read(path, &o, &s, &err), FES_EPARSE);
    assert_non_null(strstr(err.msg, "; choose one with the force option"));
    o.force_col = "F";
    assert_int_equal(fes_series_read(path, &o, &s, &err), FES_OK);
    double mean;
    assert_int_equal(fes_series_mean_before(s, 1.0, &mean, &err), FES_OK);
    fes_assert_abs(mean, 1.0, 0);
    assert_int_equal(fes_series_mean_before(s, 0.0, &mean, &err), FES_EINVAL);
    fes_series_free(s);
}

/* Every name table reads back what it writes, and refuses other names. */
static void name_tables(void **state)
{
    (void)state;
    const char *nm;
    for (int v = 0; (nm = fes_fit_space_name(v)) != NULL; v++) {
        fes_fit_space x = (fes_fit_space)-1;
        assert_int_equal(fes_fit_space_parse(nm, &x), FES_OK);
        assert_int_equal((int)x, v);
    }
    int r = -1;
    assert_int_equal(fes_fit_refine_parse("lm", &r), FES_OK);
    assert_int_equal(r, 1);
    assert_string_equal(fes_fit_refine_name(0), "none");
    for (int v = 0; (nm = fes_baseline_name(v)) != NULL; v++) {
        fes_baseline b = (fes_baseline)-1;
        assert_int_equal(fes_baseline_parse(nm, &b), FES_OK);
        assert_int_equal((int)b, v);
    }
    for (int v = 0; (nm = fes_pid_anti_windup_name(v)) != NULL; v++) {
        fes_pid_anti_windup a = (fes_pid_anti_windup)-1;
        assert_int_equal(fes_pid_anti_windup_parse(nm, &a), FES_OK);
        assert_int_equal((int)a, v);
    }
    fes_pid_derivative d;
    fes_pid_integral in;
    assert_int_equal(fes_pid_derivative_parse("error", &d), FES_OK);
    assert_int_equal(d, FES_PID_D_ERROR);
    assert_int_equal(fes_pid_integral_parse("trapezoid", &in), FES_OK);
    assert_int_equal(in, FES_PID_I_TRAPEZOID);
    assert_string_equal(fes_pid_fault_name(FES_PID_FAULT_OVERFLOW), "overflow");
    assert_null(fes_pid_fault_name(4));
    double scale = 0;
    assert_int_equal(fes_time_unit_parse("s", &scale), FES_OK);
    fes_assert_abs(scale, 1000.0, 0);
    fes_fit_space sp = FES_FIT_SPACE_LOG;
    assert_int_equal(fes_fit_space_parse("Log", &sp), FES_EINVAL);
    assert_int_equal(fes_fit_space_parse(NULL, &sp), FES_EINVAL);
    assert_int_equal(sp, FES_FIT_SPACE_LOG);
    assert_int_equal(fes_time_unit_parse("min", &scale), FES_EINVAL);
    assert_null(fes_fit_flag_name(4));
    char buf[64];
    assert_string_equal(fes_fit_flags_format(FES_FIT_AT_BOUND | FES_FIT_UNDETERMINED, ",", buf,
                                             sizeof buf),
                        "at_bound,undetermined");
    assert_string_equal(fes_names_join(fes_pso_variant_name_of, ", ", buf, sizeof buf),
                        "constriction, paper, ldiw");
    assert_string_equal(fes_names_join(fes_pid_anti_windup_name, "|", buf, 8), "none|cl");
}

static int file_exists(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0;
}

static void output_files_appear_only_when_complete(void **state)
{
    (void)state;
    const char *path = fes_scratch_file("out.csv", "old contents\n");
    fes_ofile o;
    fes_error err;
    assert_int_equal(fes_ofile_open(&o, path, &err), FES_OK);
    fputs("partial", o.fp);
    fes_ofile_abort(&o);
    FILE *f = fopen(path, "r");
    char buf[64] = "";
    assert_non_null(fgets(buf, sizeof buf, f));
    fclose(f);
    assert_string_equal(buf, "old contents\n"); /* not truncated */
    assert_int_equal(fes_ofile_open(&o, path, &err), FES_OK);
    fputs("new\n", o.fp);
    assert_int_equal(fes_ofile_commit(&o, &err), FES_OK);
    f = fopen(path, "r");
    assert_non_null(fgets(buf, sizeof buf, f));
    fclose(f);
    assert_string_equal(buf, "new\n");
    const char *fresh = fes_scratch_file("fresh.csv", NULL);
    assert_int_equal(fes_ofile_open(&o, fresh, &err), FES_OK);
    fes_ofile_abort(&o);
    assert_false(file_exists(fresh));
    assert_int_equal(fes_ofile_open(&o, "/nonexistent-dir/x.csv", &err), FES_EIO);
    assert_int_equal(fes_ofile_open(&o, "/", &err), FES_EIO);
    fes_ofile_abort(&o); /* safe after a failed open */
}

static void out_of_memory_is_clean(void **state)
{
    (void)state;
    const char *text = "t_ms,force_n,x\n0,1,2\n1,2,3\n2,3,4\n";
    size_t live = fes_alloc_live();
    size_t k, failed = 0;
    for (k = 1; k < 200; k++) {
        fes_table *t = NULL;
        fes_alloc_fail_at(k);
        int rc = fes_csv_parse(text, strlen(text), "m", FES_CSV_HEADER_REQUIRED, &t, NULL);
        fes_alloc_fail_at(0);
        if (rc == FES_OK) {
            fes_table_free(t);
            break;
        }
        assert_int_equal(rc, FES_ENOMEM);
        assert_null(t);
        assert_int_equal(fes_alloc_live(), live);
        failed++;
    }
    assert_true(failed > 5);
    /* JSON parameters through jansson's hooks */
    fes_io_init();
    failed = 0;
    for (k = 1; k < 200; k++) {
        fes_params p;
        fes_alloc_fail_at(k);
        int rc = fes_params_from_json_text(
            "{\"params\": {\"A\": 2.5, \"tau1\": 40, \"tau2\": 90.5, \"Km\": 0.25}}", "m", &p, NULL);
        fes_alloc_fail_at(0);
        assert_int_equal(fes_alloc_live(), live);
        if (rc == FES_OK)
            break;
        failed++;
    }
    assert_true(failed > 3);
}

int main(void)
{
    fes_io_init();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(csv_layouts),
        cmocka_unit_test(csv_hostile_inputs),
        cmocka_unit_test(series_reading),
        cmocka_unit_test(pulse_files),
        cmocka_unit_test(params_json),
        cmocka_unit_test(params_json_round_trip),
        cmocka_unit_test(model_file_schema),
        cmocka_unit_test(gain_files),
        cmocka_unit_test(series_column_hints),
        cmocka_unit_test(name_tables),
        cmocka_unit_test(output_files_appear_only_when_complete),
        cmocka_unit_test(out_of_memory_is_clean),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
