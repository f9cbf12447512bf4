/*
 * test_view.c - the live view's library-free parts (cli/view_queue.c,
 * cli/view_req.c): the lock-free queue (order, full -> dropped and counted,
 * wrap-around, and a producer thread against a consumer thread with every
 * event either delivered in order or counted as dropped), the --view
 * address (loopback only), and the request checks (token, Origin, Host,
 * paths and methods).
 *
 * SPDX-License-Identifier: MIT
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_util.h"
#include "view_queue.h"
#include "view_req.h"

static view_event ev(size_t k)
{
    view_event e;
    memset(&e, 0, sizeof e);
    e.kind = VIEW_EV_PULSE;
    e.k = k;
    e.t_ms = (double)k * 20.0;
    return e;
}

static void queue_keeps_order_and_counts_drops(void **state)
{
    (void)state;
    view_queue *q = malloc(sizeof *q);
    assert_non_null(q);
    view_queue_init(q);
    view_event e;
    assert_int_equal(view_queue_pop(q, &e), 0);
    for (size_t i = 0; i < VIEW_QUEUE_CAP; i++) {
        view_event in = ev(i);
        assert_int_equal(view_queue_push(q, &in), 1);
    }
    /* full: refused, counted, nothing overwritten */
    view_event extra = ev(99999);
    assert_int_equal(view_queue_push(q, &extra), 0);
    assert_int_equal(view_queue_push(q, &extra), 0);
    assert_int_equal(view_queue_dropped(q), 2);
    for (size_t i = 0; i < VIEW_QUEUE_CAP; i++) {
        assert_int_equal(view_queue_pop(q, &e), 1);
        assert_int_equal(e.k, i);
    }
    assert_int_equal(view_queue_pop(q, &e), 0);
    /* around the ring several times */
    for (size_t i = 0; i < 3 * VIEW_QUEUE_CAP + 7; i++) {
        view_event in = ev(i);
        assert_int_equal(view_queue_push(q, &in), 1);
        assert_int_equal(view_queue_pop(q, &e), 1);
        assert_int_equal(e.k, i);
    }
    assert_int_equal(view_queue_dropped(q), 2);
    free(q);
}

#define N_THREADED 200000u

static void *consume(void *arg)
{
    view_queue *q = arg;
    size_t *seen = calloc(1, sizeof *seen);
    size_t next = 0, got = 0;
    view_event e;
    for (;;) {
        if (!view_queue_pop(q, &e))
            continue;
        if (e.kind == VIEW_EV_STATE)
            break;
        /* in order, none twice (drops leave gaps) */
        if (e.k < next)
            abort();
        next = e.k + 1;
        got++;
    }
    *seen = got;
    return seen;
}

static void queue_two_threads(void **state)
{
    (void)state;
    view_queue *q = malloc(sizeof *q);
    assert_non_null(q);
    view_queue_init(q);
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, consume, q), 0);
    size_t taken = 0;
    for (size_t i = 0; i < N_THREADED; i++) {
        view_event in = ev(i);
        taken += (size_t)view_queue_push(q, &in);
    }
    view_event end = ev(0);
    end.kind = VIEW_EV_STATE;
    while (!view_queue_push(q, &end)) {
    }
    void *res;
    assert_int_equal(pthread_join(t, &res), 0);
    size_t seen = *(size_t *)res;
    free(res);
    assert_int_equal(seen, taken);
    /* every event delivered or counted: the end marker's retries count too */
    assert_true(view_queue_dropped(q) >= N_THREADED - taken);
    free(q);
}

static void addresses_loopback_only(void **state)
{
    (void)state;
    view_addr a;
    char why[256];
    assert_int_equal(view_parse_addr("127.0.0.1:0", &a, why, sizeof why), 0);
    assert_string_equal(a.host, "127.0.0.1");
    assert_int_equal(a.port, 0);
    assert_int_equal(a.family, 4);
    assert_int_equal(view_parse_addr("127.4.5.6:8080", &a, why, sizeof why), 0);
    assert_int_equal(a.port, 8080);
    assert_int_equal(view_parse_addr("localhost:65535", &a, why, sizeof why), 0);
    assert_string_equal(a.bind, "127.0.0.1");
    assert_int_equal(view_parse_addr("[::1]:9", &a, why, sizeof why), 0);
    assert_int_equal(a.family, 6);
    assert_string_equal(a.host, "[::1]");
    const char *bad[] = {"0.0.0.0:80", "192.168.1.2:80", "[::]:80", "[::ffff:127.0.0.1]:1",
                         "example.com:80", "127.0.0.1", "127.0.0.1:65536", "127.0.0.1:-1",
                         "127.0.0.1:x", ":80", "127.1:80", "[::1:80", ""};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        why[0] = '\0';
        if (view_parse_addr(bad[i], &a, why, sizeof why) == 0)
            fail_msg("'%s' accepted", bad[i]);
        assert_true(why[0] != '\0');
    }
    assert_int_equal(view_parse_addr("0.0.0.0:80", &a, why, sizeof why), -1);
    assert_non_null(strstr(why, "not a loopback address"));
}

static void requests_checked(void **state)
{
    (void)state;
    view_keys k;
    memcpy(k.token, "00112233445566778899aabbccddeeff", VIEW_TOKEN_HEX + 1);
    k.port = 5555;
    const char *h = "127.0.0.1:5555";
    assert_int_equal(view_check(&k, "GET", "/?token=00112233445566778899aabbccddeeff", NULL, h),
                     VIEW_PAGE);
    assert_int_equal(view_check(&k, "GET", "/events?token=00112233445566778899aabbccddeeff",
                                NULL, "localhost:5555"),
                     VIEW_EVENTS);
    assert_int_equal(view_check(&k, "POST", "/stop?token=00112233445566778899aabbccddeeff",
                                "http://127.0.0.1:5555", h),
                     VIEW_STOP);
    assert_int_equal(view_check(&k, "GET", "/state?a=1&token=00112233445566778899aabbccddeeff",
                                NULL, "[::1]:5555"),
                     VIEW_STATE);
    assert_int_equal(view_check(&k, "GET", "/stop?token=00112233445566778899aabbccddeeff", NULL,
                                h),
                     VIEW_BAD_METHOD);
    assert_int_equal(view_check(&k, "GET", "/x?token=00112233445566778899aabbccddeeff", NULL, h),
                     VIEW_NOT_FOUND);
    /* refused, whatever the path */
    const char *forbidden[][4] = {
        {"GET", "/", NULL, NULL},
        {"GET", "/?token=", NULL, NULL},
        {"GET", "/?token", NULL, NULL},
        {"GET", "/?token=00112233445566778899aabbccddeefe", NULL, NULL},
        {"GET", "/?token=00112233445566778899aabbccddeeff0", NULL, NULL},
        {"GET", "/?token=00112233445566778899aabbccddeef", NULL, NULL},
        {"GET", "/?token=00112233445566778899AABBCCDDEEFF", NULL, NULL},
        {"GET", "/?token=00112233445566778899aabbccddeeff&token=00112233445566778899aabbccddeeff",
         NULL, NULL},
        {"GET", "/?token=%3000112233445566778899aabbccddeeff", NULL, NULL},
        {"POST", "/stop?token=00112233445566778899aabbccddeeff", "http://evil.example",
         "127.0.0.1:5555"},
        {"POST", "/stop?token=00112233445566778899aabbccddeeff", "null", "127.0.0.1:5555"},
        {"POST", "/stop?token=00112233445566778899aabbccddeeff", "http://127.0.0.1:5555", NULL},
        {"GET", "/?token=00112233445566778899aabbccddeeff", NULL, "evil.example:5555"},
        {"GET", "/?token=00112233445566778899aabbccddeeff", NULL, "127.0.0.1:5556"},
        {"GET", "/?token=00112233445566778899aabbccddeeff", NULL, "10.0.0.1:5555"},
        {"GET", "http://127.0.0.1:5555/?token=00112233445566778899aabbccddeeff", NULL, NULL},
        {"GET", "/ ?token=00112233445566778899aabbccddeeff", NULL, NULL},
    };
    for (size_t i = 0; i < sizeof forbidden / sizeof forbidden[0]; i++)
        if (view_check(&k, forbidden[i][0], forbidden[i][1], forbidden[i][2],
                       forbidden[i][3]) != VIEW_FORBIDDEN)
            fail_msg("row %zu (%s %s) not refused", i, forbidden[i][0], forbidden[i][1]);
    assert_true(view_token_equal(k.token, k.token, VIEW_TOKEN_HEX));
    assert_false(view_token_equal(k.token, "0011", 4));
    assert_string_equal(view_route_name(VIEW_EVENTS), "events");
    assert_string_equal(view_state_name(VIEW_STOPPED), "stopped");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(queue_keeps_order_and_counts_drops),
        cmocka_unit_test(queue_two_threads),
        cmocka_unit_test(addresses_loopback_only),
        cmocka_unit_test(requests_checked),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
