/*
 * test_fuzz_regress.c - replay every kept fuzz input (fuzz/corpus/<target>
 * and fuzz/regress/<target>) through the harnesses' own entry points in
 * the normal build, so the inputs that once broke a parser, and the seeds,
 * run in `make test`, under ASan/UBSan and under valgrind.
 *
 * The invariants are the harnesses' (see fuzz/fuzz_*.c); a broken one
 * fails the test naming the input file.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "test_util.h"

/* The input being replayed, for the failure message. */
static char current[4096];

void fes_fuzz_violation(const char *file, int line, const char *what)
{
    fail_msg("%s: invariant violated at %s:%d: %s", current, file, line, what);
    abort(); /* fail_msg does not return; this tells the compiler so */
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Replay the files of FES_FUZZ_DIR/<kind>/<target> in name order; returns
 * how many there were (0 if the directory does not exist). */
static size_t replay_dir(const char *kind, const char *target,
                         int (*entry)(const uint8_t *, size_t))
{
    char dir[2048];
    snprintf(dir, sizeof dir, "%s/%s/%s", FES_FUZZ_DIR, kind, target);
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    char **names = NULL;
    size_t n = 0, cap = 0;
    for (struct dirent *e; (e = readdir(d)) != NULL;) {
        if (e->d_name[0] == '.')
            continue;
        if (n == cap) {
            cap = cap ? 2 * cap : 256;
            names = realloc(names, cap * sizeof *names);
            assert_non_null(names);
        }
        names[n] = strdup(e->d_name);
        assert_non_null(names[n]);
        n++;
    }
    closedir(d);
    qsort(names, n, sizeof *names, by_name);
    for (size_t i = 0; i < n; i++) {
        snprintf(current, sizeof current, "%s/%s", dir, names[i]);
        FILE *f = fopen(current, "rb");
        if (!f)
            fail_msg("cannot open %s", current);
        fseek(f, 0, SEEK_END);
        long len = ftell(f);
        rewind(f);
        assert_true(len >= 0);
        /* One spare byte: an empty input still gets a valid pointer. */
        uint8_t *buf = malloc((size_t)len + 1);
        assert_non_null(buf);
        if (fread(buf, 1, (size_t)len, f) != (size_t)len)
            fail_msg("cannot read %s", current);
        fclose(f);
        entry(buf, (size_t)len);
        free(buf);
        free(names[i]);
    }
    free(names);
    return n;
}

static void replay(const char *target, int (*entry)(const uint8_t *, size_t))
{
    size_t seeds = replay_dir("corpus", target, entry);
    size_t found = replay_dir("regress", target, entry);
    /* A seed corpus that went missing must not pass as "nothing failed". */
    if (seeds == 0)
        fail_msg("no seed inputs in %s/corpus/%s", FES_FUZZ_DIR, target);
    print_message("%s: %zu corpus and %zu regression inputs replayed\n", target, seeds, found);
}

static void spec_inputs_replay_clean(void **state)
{
    (void)state;
    replay("spec", fes_fuzz_spec);
}

static void csv_inputs_replay_clean(void **state)
{
    (void)state;
    replay("csv", fes_fuzz_csv);
}

static void json_inputs_replay_clean(void **state)
{
    (void)state;
    replay("json", fes_fuzz_json);
}

static void ref_inputs_replay_clean(void **state)
{
    (void)state;
    replay("ref", fes_fuzz_ref);
}

static void proto_inputs_replay_clean(void **state)
{
    (void)state;
    replay("proto", fes_fuzz_proto);
}

static void sm2_inputs_replay_clean(void **state)
{
    (void)state;
    replay("sm2", fes_fuzz_sm2);
}

static void sm4_inputs_replay_clean(void **state)
{
    (void)state;
    replay("sm4", fes_fuzz_sm4);
}

static void gptext_inputs_replay_clean(void **state)
{
    (void)state;
    replay("gptext", fes_fuzz_gptext);
}

static void view_inputs_replay_clean(void **state)
{
    (void)state;
    replay("view", fes_fuzz_view);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(spec_inputs_replay_clean),
        cmocka_unit_test(csv_inputs_replay_clean),
        cmocka_unit_test(json_inputs_replay_clean),
        cmocka_unit_test(ref_inputs_replay_clean),
        cmocka_unit_test(proto_inputs_replay_clean),
        cmocka_unit_test(sm2_inputs_replay_clean),
        cmocka_unit_test(sm4_inputs_replay_clean),
        cmocka_unit_test(gptext_inputs_replay_clean),
        cmocka_unit_test(view_inputs_replay_clean),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
