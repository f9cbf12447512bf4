/*
 * test_sensor.c - the force sensor's line parser (src/sensor.c): the
 * number grammar, line ends, bad lines counted and never used, lines cut
 * across reads, stamps strictly increasing (1 us apart within one read)
 * and the sensor delay.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/sensor.h"
#include "test_util.h"

typedef struct got {
    double t[64], v[64];
    size_t n;
} got;

static void take(void *ctx, double t_ms, double reading)
{
    got *g = ctx;
    g->t[g->n] = t_ms;
    g->v[g->n] = reading;
    g->n++;
}

static void grammar(void **state)
{
    (void)state;
    double v = 0;
    const char *good[] = {"12", "-3.5", "+7", "   42.25", "1e3", "2.5E-2", "0", "  +0.5"};
    const double want[] = {12, -3.5, 7, 42.25, 1000, 0.025, 0, 0.5};
    for (size_t i = 0; i < sizeof good / sizeof good[0]; i++) {
        assert_int_equal(fes_sensor_line(good[i], strlen(good[i]), &v), 1);
        assert_true(v == want[i]);
    }
    assert_int_equal(fes_sensor_line("5\r", 2, &v), 1);
    assert_true(v == 5);
    const char *bad[] = {"",    " ",   "abc", "1.",  ".5",   "1e",   "--1", "+-1",
                         "1 ",  "1,2", "nan", "inf", "0x10", "1e999", "- 1", "12 N"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++)
        assert_int_equal(fes_sensor_line(bad[i], strlen(bad[i]), &v), 0);
}

static void feed(void **state)
{
    (void)state;
    fes_sensor_parser p;
    fes_error err;
    assert_int_equal(fes_sensor_init(&p, 2.0, &err), FES_OK);
    got g = {.n = 0};
    const char *a = "10\r\nhello\n20\n3";
    assert_int_equal(fes_sensor_feed(&p, a, strlen(a), 100.0, take, &g), 2);
    assert_int_equal(g.n, 2);
    assert_true(g.v[0] == 10 && g.v[1] == 20);
    /* the delay is taken off; lines of one read are 1 us apart */
    assert_true(g.t[0] == 98.0);
    assert_true(fabs(g.t[1] - (98.0 + FES_SENSOR_STAMP_STEP_MS)) < 1e-12);
    assert_int_equal(p.bad_lines, 1);
    /* "3" waits for its line end, then is one reading: 30 */
    assert_int_equal(fes_sensor_feed(&p, "0\n", 2, 98.0005, take, &g), 1);
    assert_true(g.v[2] == 30);
    assert_true(g.t[2] > g.t[1]); /* never back in time, even for an earlier clock */
    /* an overlong line is bad, and the next one is read whole */
    char longl[200];
    memset(longl, '1', sizeof longl);
    longl[sizeof longl - 1] = '\n';
    assert_int_equal(fes_sensor_feed(&p, longl, sizeof longl, 200.0, take, &g), 0);
    assert_int_equal(p.bad_lines, 2);
    assert_int_equal(fes_sensor_feed(&p, "\n7\n", 3, 201.0, take, &g), 1);
    assert_int_equal(p.bad_lines, 3); /* the empty line */
    assert_true(g.v[3] == 7 && g.t[3] == 199.0);
    assert_int_equal(p.readings, 4);
    assert_int_equal(fes_sensor_init(&p, -1.0, &err), FES_EINVAL);
    assert_int_equal(fes_sensor_init(&p, NAN, &err), FES_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(grammar), cmocka_unit_test(feed)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
