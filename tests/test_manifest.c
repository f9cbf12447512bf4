/*
 * test_manifest.c - the manifest of a data folder (src/manifest.c): what
 * it reads, its defaults, every bound and the field each message names,
 * paths confined to the folder (.., absolute, symbolic links, non-regular
 * files), and a clean failure at every allocation.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <jansson.h>

#include "fes/json.h"
#include "fes/manifest.h"
#include "fes_internal.h"
#include "test_util.h"

static char dir[64];

static void put(const char *name, const char *text)
{
    char p[256];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    FILE *f = fopen(p, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "/tmp/fes_test_manifest.XXXXXX");
    if (!mkdtemp(dir))
        return -1;
    char rec[4096] = "t_ms,force_n\n";
    for (int k = 0; k <= 200; k += 10)
        snprintf(rec + strlen(rec), sizeof rec - strlen(rec), "%d,%.3f\n", k, 0.05 * k);
    put("rec.csv", rec);
    put("pulses.csv", "t_ms\n0\n30\n60\n");
    put("rec_s.csv", "time_s;F\n0;0\n0.1;1\n0.2;2\n");
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    return system(cmd) == 0 ? 0 : -1;
}

/* Read dir's manifest (text); the status, with *out. */
static int read_manifest(const char *text, fes_manifest **out, fes_error *err)
{
    put("manifest.json", text);
    return fes_manifest_read(dir, out, err);
}

#define IDENT "\"identification\": [{\"data\": \"rec.csv\", \"train\": \"cft30:100\"}]"

static void a_manifest_is_read_whole(void **state)
{
    (void)state;
    fes_manifest *m;
    fes_error err;
    assert_int_equal(
        read_manifest(
            "{\"description\": \"d\", \"noise_sd_n\": 0.5, \"period_ms\": 25, \"i_ident_ma\": 20,"
            " \"i_max_ma\": 40, \"refs\": [\"10@500\", \"5@300,12@400\"], \"truth\": {\"A\": 2,"
            " \"tau1\": 40.5},"
            " \"identification\": [{\"data\": \"rec.csv\", \"train\": \"file:pulses.csv\","
            " \"label\": \"it's `x`\"}],"
            " \"validation\": [{\"data\": \"rec_s.csv\", \"train\": \"cft30:100\","
            " \"time_col\": \"time_s\", \"force_col\": \"F\", \"time_unit\": \"s\"}]}",
            &m, &err),
        FES_OK);
    assert_string_equal(m->description, "d");
    assert_true(m->has_noise && m->noise_sd_n == 0.5);
    assert_true(m->has_period && m->period_ms == 25 && m->i_ident_ma == 20 && m->i_max_ma == 40);
    assert_int_equal(m->n_refs, 2);
    assert_string_equal(m->refs[1], "5@300,12@400");
    assert_true(m->ref_max_n[1] == 12 && m->ref_ms[1] == 700);
    assert_true(m->has_truth);
    assert_int_equal(m->n_truth, 2);
    assert_string_equal(m->truth_key[1], "tau1");
    assert_true(m->truth_value[1] == 40.5 && m->truth_is_int[0] && !m->truth_is_int[1]);
    assert_int_equal(m->n_ident, 1);
    assert_string_equal(m->ident[0].label, "it's `x`");
    assert_int_equal(m->ident[0].train->n, 3);
    assert_int_equal(m->ident[0].series->n, 21);
    assert_int_equal(m->n_val, 1);
    assert_string_equal(m->val[0].label, "rec_s.csv"); /* the file name without one */
    assert_true(m->val[0].series->t_ms[2] == 200);  /* seconds read as ms */
    fes_manifest_free(m);
    /* the defaults: the paper's CFT20, 50 mA, 130 mA; no refs */
    assert_int_equal(read_manifest("{" IDENT "}", &m, &err), FES_OK);
    assert_true(!m->has_period && m->period_ms == FES_MANIFEST_PERIOD_DEFAULT_MS);
    assert_true(m->i_ident_ma == 50 && m->i_max_ma == 130 && m->n_refs == 0);
    assert_true(!m->has_truth && !m->has_noise && m->description == NULL && m->n_val == 0);
    fes_manifest_free(m);
    fes_manifest_free(NULL);
}

/* The manifest text is refused with code and a message holding want;
 * the source is the manifest (or, with source, that file). */
static void refused(const char *text, int code, const char *want, const char *source)
{
    fes_manifest *m = (fes_manifest *)&m;
    fes_error err;
    int rc = read_manifest(text, &m, &err);
    if (rc != code || !strstr(err.msg, want))
        fail_msg("%s: rc %d (%d expected), '%s' lacks '%s'", text, rc, code, err.msg, want);
    assert_null(m);
    char path[128];
    snprintf(path, sizeof path, "%s/%s", dir, source ? source : "manifest.json");
    assert_string_equal(err.source, path);
}

static void every_field_is_bounded_and_named(void **state)
{
    (void)state;
    const int E = FES_EINVAL;
    refused("[1]", FES_EPARSE, "not a JSON object", NULL);
    refused("{" IDENT ", \"refz\": 1}", E, "unknown key 'refz'", NULL);
    refused("{}", E, "no \"identification\" list", NULL);
    refused("{\"identification\": []}", E, "\"identification\" is empty", NULL);
    refused("{\"identification\": [{\"data\": \"rec.csv\"}]}", E, "identification[0] needs \"train\"",
            NULL);
    refused("{\"identification\": [{\"data\": \"rec.csv\", \"train\": 3}]}", E,
            "identification[0].train must be a string", NULL);
    refused("{\"identification\": [{\"data\": \"rec.csv\", \"train\": \"cft30:100\", \"time_unit\":"
            " \"h\"}]}",
            E, "identification[0].time_unit 'h' is not s or ms", NULL);
    refused("{\"identification\": [{\"data\": \"rec.csv\", \"train\": \"cft0:100\"}]}", E,
            "identification[0].train 'cft0:100'", NULL);
    refused("{\"identification\": [{\"data\": \"rec.csv\", \"train\": \"rest:5000,cft30:10\"}]}", E,
            "share one clock", NULL);
    refused("{" IDENT ", \"period_ms\": 1e-9}", E, "\"period_ms\" 1e-09 ms: must be at least 1 ms",
            NULL);
    refused("{" IDENT ", \"period_ms\": 5e8}", E, "\"period_ms\" 500000000 ms: must be at most 1000",
            NULL);
    refused("{" IDENT ", \"period_ms\": 0}", E, "\"period_ms\" must be a number > 0 (ms)", NULL);
    refused("{" IDENT ", \"period_ms\": 600, \"refs\": [\"10@500\", \"10@900\"]}", E,
            "\"period_ms\" 600 ms is longer than refs[0] '10@500' (500 ms)", NULL);
    refused("{" IDENT ", \"i_max_ma\": 1e308}", E, "\"i_max_ma\" 1e+308 mA: must be at most 10000",
            NULL);
    refused("{" IDENT ", \"i_ident_ma\": 60, \"i_max_ma\": 40}", E,
            "\"i_ident_ma\" (60 mA) is above \"i_max_ma\" (40 mA)", NULL);
    refused("{" IDENT ", \"noise_sd_n\": 1e200}", E, "\"noise_sd_n\" 1e+200 N", NULL);
    refused("{" IDENT ", \"refs\": [\"0@1000\", \"0@1000\"]}", E,
            "refs[0] '0@1000' is 0 N throughout", NULL);
    refused("{" IDENT ", \"refs\": [\"10@1000\", \"1e300@10\"]}", E,
            "refs[1] '1e300@10' asks for 1e+300 N", NULL);
    refused("{" IDENT ", \"refs\": [\"10@1000\", \"10@61000\"]}", E,
            "refs[1] '10@61000' lasts 61000 ms: at most 60000", NULL);
    refused("{" IDENT ", \"refs\": [\"10@1000\"]}", E, "\"refs\" must be a list of 2 to 7", NULL);
    refused("{" IDENT ", \"truth\": {\"B\": 1}}", E, "truth: unknown parameter 'B'", NULL);
    /* a recording's own error names the recording and its line */
    put("bad.csv", "t_ms,force_n\n0,1\n10,abc\n");
    refused("{\"identification\": [{\"data\": \"bad.csv\", \"train\": \"cft30:100\"}]}", FES_EPARSE,
            "'abc'", "bad.csv");
}

static void paths_stay_inside_the_folder(void **state)
{
    (void)state;
    const int E = FES_EINVAL;
    const char *outside = "is outside the manifest's folder";
    char text[512], link[256];
    static const char *const names[] = {"../../etc/passwd", "/etc/passwd", "sub/../../x.csv",
                                        "..", "link.csv", "etc/passwd"};
    snprintf(link, sizeof link, "%s/link.csv", dir);
    assert_int_equal(symlink("/etc/passwd", link), 0);
    snprintf(link, sizeof link, "%s/etc", dir);
    assert_int_equal(symlink("/etc", link), 0);
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        snprintf(text, sizeof text,
                 "{\"identification\": [{\"data\": \"%s\", \"train\": \"cft30:100\"}]}", names[i]);
        refused(text, E, outside, NULL);
        snprintf(text, sizeof text,
                 "{\"identification\": [{\"data\": \"rec.csv\", \"train\": \"file:%s\"}]}",
                 names[i]);
        refused(text, E, "identification[0].train: pulse file", NULL);
    }
    /* a link inside the folder is a file like any other */
    snprintf(link, sizeof link, "%s/same.csv", dir);
    assert_int_equal(symlink("rec.csv", link), 0);
    fes_manifest *m;
    fes_error err;
    assert_int_equal(
        read_manifest("{\"identification\": [{\"data\": \"same.csv\", \"train\": \"cft30:100\"}]}",
                      &m, &err),
        FES_OK);
    fes_manifest_free(m);
    /* not a regular file: a FIFO would block for ever */
    snprintf(link, sizeof link, "%s/fifo.csv", dir);
    assert_int_equal(mkfifo(link, 0600), 0);
    refused("{\"identification\": [{\"data\": \"fifo.csv\", \"train\": \"cft30:100\"}]}", E,
            "identification[0].data 'fifo.csv' is not a regular file", NULL);
    refused("{\"identification\": [{\"data\": \".\", \"train\": \"cft30:100\"}]}", E,
            "is not a regular file", NULL);
    /* a missing file is the reader's to name */
    refused("{\"identification\": [{\"data\": \"nothere.csv\", \"train\": \"cft30:100\"}]}", FES_EIO,
            "cannot open", "nothere.csv");
}

static void every_allocation_may_fail(void **state)
{
    (void)state;
    const char *text = "{\"description\": \"d\", \"refs\": [\"10@500\", \"5@300\"],"
                       " \"identification\": [{\"data\": \"rec.csv\", \"train\": \"file:pulses.csv\","
                       " \"label\": \"l\"}]}";
    put("manifest.json", text);
    /* jansson 2.14 writes past a buffer when its own allocation fails
     * while lexing (valgrind shows it): its allocations are left alone,
     * the manifest's three before it and every one after it fail */
    char path[128];
    snprintf(path, sizeof path, "%s/manifest.json", dir);
    void *root;
    fes_alloc_reset();
    assert_int_equal(fes_json_read_file(path, &root, NULL), FES_OK);
    size_t n_json = fes_alloc_count();
    json_decref(root);
    size_t live = fes_alloc_live();
    int ok = 0;
    for (size_t k = 1; k < 400 && !ok; k++) {
        if (k > 3 && k <= 3 + n_json)
            continue;
        fes_manifest *m;
        fes_error err;
        fes_alloc_reset();
        fes_alloc_fail_at(k);
        int rc = fes_manifest_read(dir, &m, &err);
        fes_alloc_fail_at(0);
        if (rc == FES_OK) {
            ok = fes_alloc_failures() == 0;
            fes_manifest_free(m);
        } else {
            assert_true(rc == FES_ENOMEM || rc == FES_EPARSE || rc == FES_EIO);
            assert_null(m);
        }
        assert_int_equal(fes_alloc_live(), live);
    }
    assert_true(ok);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(a_manifest_is_read_whole),
        cmocka_unit_test(every_field_is_bounded_and_named),
        cmocka_unit_test(paths_stay_inside_the_folder),
        cmocka_unit_test(every_allocation_may_fail),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
