/*
 * test_paper_text.c - how `fes paper` prints numbers (cli/paper_text.c,
 * built into this test): %.4g and signed differences, a number that is not
 * finite recorded by name instead of printed (the report then fails), the
 * two absences the report defines (a step that never settles, the sd of a
 * single run), and the escaping of code spans (gnuplot strings are
 * tests/test_text.c's).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../cli/paper_text.c"
#include "test_util.h"

static void numbers_print_with_4_digits(void **state)
{
    (void)state;
    paper_text T = {0};
    assert_string_equal(TNUM(&T, 0.09351), "0.09351");
    assert_string_equal(TNUM(&T, 19.664), "19.66");
    assert_string_equal(TNUM(&T, 60001.0), "6e+04");
    assert_string_equal(TDIF(&T, 4.2018), "+4.202");
    assert_string_equal(TDIF(&T, -7.0815), "-7.082");
    assert_null(T.missing);
    /* one printf may hold many: the ring keeps the last PAPER_TEXT_RING */
    const char *first = TNUM(&T, 1.0);
    for (int i = 0; i < PAPER_TEXT_RING - 1; i++)
        (void)TNUM(&T, 2.0);
    assert_string_equal(first, "1");
}

static void a_missing_number_is_recorded_not_printed(void **state)
{
    (void)state;
    paper_text T = {0};
    double mse = (double)NAN, g = (double)INFINITY;
    assert_string_equal(TNUM(&T, mse), "");
    assert_non_null(T.missing);
    assert_string_equal(T.missing, "mse");
    (void)TDIF(&T, g);
    assert_string_equal(T.missing, "mse"); /* the first one is named */
    paper_text U = {0};
    (void)TDIF(&U, g);
    assert_string_equal(U.missing, "g");
}

static void the_absences_the_report_defines(void **state)
{
    (void)state;
    paper_text T = {0};
    assert_string_equal(TSETTLE(&T, (double)NAN), "never"); /* never settles */
    assert_string_equal(TSETTLE(&T, 977.0), "977");
    assert_null(T.missing);
    double settle = (double)INFINITY;
    assert_string_equal(TSETTLE(&T, settle), "");
    assert_string_equal(T.missing, "settle");
    paper_text U = {0};
    assert_string_equal(TSD(&U, (double)NAN, 1), "one run"); /* one run has no sd */
    assert_null(U.missing);
    double sd = (double)NAN;
    assert_string_equal(TSD(&U, sd, 10), "");
    assert_string_equal(U.missing, "sd");
    assert_string_equal(TSD(&U, 0.0123456, 10), "0.01235");
}

static void code_spans(void **state)
{
    (void)state;
    char *buf = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&buf, &len);
    assert_non_null(f);
    paper_text_code(f, "a`b\nc");
    fclose(f);
    assert_string_equal(buf, "`a'b c`");
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(numbers_print_with_4_digits),
        cmocka_unit_test(a_missing_number_is_recorded_not_printed),
        cmocka_unit_test(the_absences_the_report_defines),
        cmocka_unit_test(code_spans),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
