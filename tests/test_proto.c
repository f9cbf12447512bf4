/*
 * test_proto.c - the line protocol of fes run / fes plant: every message
 * parsed and round-tripped, every error path of the parser provoked with
 * the reason and field it must report, the encoder's refusals, the framer
 * (partial reads, CRLF, overlong lines and resynchronisation), the order
 * rule, the token, the hello check, no allocation, and a seeded fuzz of
 * random and mutated lines.
 *
 * SPDX-License-Identifier: MIT
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fes/proto.h"
#include "fes_internal.h"
#include "test_util.h"

static int parse_str(const char *s, fes_proto_msg *m, fes_proto_error *e)
{
    memset(e, 0, sizeof *e);
    return fes_proto_parse(s, strlen(s), m, e);
}

/* The line must be refused for `why` at `field`. */
static void refused(const char *line, fes_proto_why why, unsigned field)
{
    fes_proto_msg m;
    fes_proto_error e;
    int rc = parse_str(line, &m, &e);
    if (rc != FES_EPARSE || e.why != why || e.field != field)
        fail_msg("'%s': rc %d why %d field %u (%s); expected why %d field %u", line, rc, (int)e.why,
                 e.field, e.msg, (int)why, field);
    assert_true(e.msg[0] != '\0');
}

static fes_proto_msg parsed(const char *line)
{
    fes_proto_msg m;
    fes_proto_error e;
    int rc = parse_str(line, &m, &e);
    if (rc != FES_OK)
        fail_msg("'%s' refused: %s", line, e.msg);
    return m;
}

/* format, then parse back: the same message. */
static void round_trip(const fes_proto_msg *m)
{
    char buf[FES_PROTO_LINE_MAX + 1];
    fes_proto_error e;
    int n = fes_proto_format(m, buf, sizeof buf, &e);
    if (n < 0)
        fail_msg("format refused kind %d: %s", (int)m->kind, e.msg);
    assert_int_equal((size_t)n, strlen(buf));
    assert_true(buf[n - 1] == '\n');
    fes_proto_msg b;
    assert_int_equal(fes_proto_parse(buf, (size_t)n - 1, &b, &e), FES_OK);
    assert_int_equal(b.kind, m->kind);
    char again[FES_PROTO_LINE_MAX + 1];
    assert_int_equal(fes_proto_format(&b, again, sizeof again, &e), n);
    assert_string_equal(again, buf);
}

/* ---- messages ---- */

static void every_message_parses_with_its_values(void **state)
{
    (void)state;
    fes_proto_msg m = parsed("hello 1 controller s3cret-Token_0.9~+/=:");
    assert_int_equal(m.kind, FES_PROTO_HELLO);
    assert_int_equal(m.u.hello.version, 1);
    assert_int_equal(m.u.hello.role, FES_PROTO_CONTROLLER);
    assert_string_equal(m.u.hello.token, "s3cret-Token_0.9~+/=:");
    m = parsed("hello 7 plant -");
    assert_int_equal(m.u.hello.version, 7);
    assert_int_equal(m.u.hello.role, FES_PROTO_PLANT);
    assert_string_equal(m.u.hello.token, "");
    m = parsed("config 20 130 0.0125 2.5");
    assert_int_equal(m.kind, FES_PROTO_CONFIG);
    assert_true(m.u.config.period_ms == 20 && m.u.config.i_max_ma == 130);
    assert_true(m.u.config.volts_per_ma == 0.0125 && m.u.config.speed == 2.5);
    m = parsed("config 33.3 99 - 1");
    assert_true(isnan(m.u.config.volts_per_ma));
    m = parsed("ready 1000 130");
    assert_true(m.u.ready.rate_hz == 1000 && m.u.ready.i_max_ma == 130);
    m = parsed("start");
    assert_int_equal(m.kind, FES_PROTO_START);
    m = parsed("force 1480 -2.3850000000000002 1480");
    assert_true(m.u.force.t_ms == 1480 && m.u.force.force_n == -2.3850000000000002);
    assert_true(m.u.force.seq == 1480);
    m = parsed("force 0 1e+02 9007199254740992");
    assert_true(m.u.force.force_n == 100 && m.u.force.seq == FES_PROTO_SEQ_MAX);
    m = parsed("pulse 74 1480 118.25 1.18 1");
    assert_true(m.u.pulse.k == 74 && m.u.pulse.t_ms == 1480 && m.u.pulse.current_ma == 118.25);
    assert_true(m.u.pulse.voltage_v == 1.18 && m.u.pulse.trigger == 1);
    m = parsed("pulse 75 1481.5 0 - 0");
    assert_true(isnan(m.u.pulse.voltage_v) && m.u.pulse.trigger == 0);
    m = parsed("pulse 76 1490 0 0 0");
    assert_true(m.u.pulse.voltage_v == 0 && m.u.pulse.trigger == 0);
    m = parsed("pulse 77 1500 0 - 1"); /* a pulse at zero amplitude still fires */
    assert_int_equal(m.u.pulse.trigger, 1);
    m = parsed("stop watchdog");
    assert_string_equal(m.u.stop.reason, "watchdog");
    m = parsed("error busy a session is running, try later");
    assert_string_equal(m.u.error.code, "busy");
    assert_string_equal(m.u.error.text, "a session is running, try later");
    m = parsed("error refused");
    assert_string_equal(m.u.error.text, "");
    /* underflow reads as the tiny value it is; exponents either case */
    m = parsed("force 1E-400 4.9406564584124654e-324 0");
    assert_true(m.u.force.t_ms == 0 && m.u.force.force_n == 4.9406564584124654e-324);
    /* the edges of the ranges are inside */
    m = parsed("pulse 0 1000000000 10000 10000 1");
    assert_true(m.u.pulse.t_ms == FES_PROTO_T_MAX_MS && m.u.pulse.current_ma == 1e4);
    m = parsed("force 0 -1000000 0");
    assert_true(m.u.force.force_n == -FES_PROTO_FORCE_MAX_N);
    /* exactly the longest line: 255 bytes before the newline */
    char line[FES_PROTO_LINE_MAX + 8];
    memset(line, 'x', sizeof line);
    memcpy(line, "error long ", 11);
    line[FES_PROTO_LINE_MAX - 1] = '\0';
    m = parsed(line);
    assert_int_equal(strlen(m.u.error.text), FES_PROTO_LINE_MAX - 1 - 11);
}

static void every_message_round_trips(void **state)
{
    (void)state;
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_HELLO;
    m.u.hello.version = FES_PROTO_VERSION;
    m.u.hello.role = FES_PROTO_PLANT;
    round_trip(&m); /* no token: "-" */
    assert_int_equal(fes_proto_token_set(m.u.hello.token, "abcdefgh"), FES_OK);
    round_trip(&m);
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_CONFIG;
    m.u.config.period_ms = 1.0 / 3.0;
    m.u.config.i_max_ma = 129.99999999999997;
    m.u.config.volts_per_ma = FES_NAN;
    m.u.config.speed = 1e3;
    round_trip(&m);
    m.u.config.volts_per_ma = 0.1;
    round_trip(&m);
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_READY;
    m.u.ready.rate_hz = 1e6;
    m.u.ready.i_max_ma = DBL_MIN;
    round_trip(&m);
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_START;
    round_trip(&m);
    m.kind = FES_PROTO_FORCE;
    const double forces[] = {0.0,
                             -0.0,
                             1e-300,
                             -123.456789012345678,
                             999999.99999999988,
                             2.385,
                             4.9406564584124654e-324};
    for (size_t i = 0; i < sizeof forces / sizeof forces[0]; i++) {
        m.u.force.t_ms = (double)i * 0.1;
        m.u.force.force_n = forces[i];
        m.u.force.seq = FES_PROTO_SEQ_MAX - i;
        round_trip(&m);
        /* the same bits come back */
        char buf[FES_PROTO_LINE_MAX + 1];
        int n = fes_proto_format(&m, buf, sizeof buf, NULL);
        fes_proto_msg b;
        assert_int_equal(fes_proto_parse(buf, (size_t)n - 1, &b, NULL), FES_OK);
        assert_memory_equal(&b.u.force.force_n, &forces[i], sizeof(double));
    }
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = 149;
    m.u.pulse.t_ms = 2980;
    m.u.pulse.current_ma = 130.0 * (1.0 / 3.0);
    m.u.pulse.voltage_v = FES_NAN;
    m.u.pulse.trigger = 1;
    round_trip(&m);
    m.u.pulse.current_ma = 0;
    m.u.pulse.voltage_v = 0;
    m.u.pulse.trigger = 0;
    round_trip(&m);
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_STOP;
    strcpy(m.u.stop.reason, "end");
    round_trip(&m);
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_ERROR;
    strcpy(m.u.error.code, "proto");
    strcpy(m.u.error.text, "force 'nan' is not finite");
    round_trip(&m);
}

/* ---- the parser's error paths ---- */

static void bad_lines_are_refused_with_reason_and_field(void **state)
{
    (void)state;
    /* the line as a whole */
    refused("", FES_PROTO_EMPTY, 0);
    char lng[FES_PROTO_LINE_MAX + 2];
    memset(lng, '1', sizeof lng);
    memcpy(lng, "force 1 ", 8);
    lng[FES_PROTO_LINE_MAX] = '\0'; /* 256 bytes: one too many with the newline */
    refused(lng, FES_PROTO_TOO_LONG, 0);
    /* bytes */
    refused("force\t1 2 3", FES_PROTO_BAD_BYTE, 1);
    refused("force 1 2\r 3", FES_PROTO_BAD_BYTE, 3);
    refused("force 1 2 3\x7f", FES_PROTO_BAD_BYTE, 4);
    refused("force 1 \xc3\xa9 3", FES_PROTO_BAD_BYTE, 3);
    {
        fes_proto_msg m;
        fes_proto_error e;
        const char nul[] = "force 1\0 2 3";
        assert_int_equal(fes_proto_parse(nul, sizeof nul - 1, &m, &e), FES_EPARSE);
        assert_int_equal(e.why, FES_PROTO_BAD_BYTE);
        assert_int_equal(e.field, 2);
    }
    /* spacing */
    refused(" force 1 2 3", FES_PROTO_SPACING, 1);
    refused("force 1 2 3 ", FES_PROTO_SPACING, 5);
    refused("force 1  2 3", FES_PROTO_SPACING, 3);
    refused(" ", FES_PROTO_SPACING, 1);
    /* the type */
    refused("Force 1 2 3", FES_PROTO_UNKNOWN, 1);
    refused("forces 1 2 3", FES_PROTO_UNKNOWN, 1);
    refused("forc 1 2 3", FES_PROTO_UNKNOWN, 1);
    refused("bye", FES_PROTO_UNKNOWN, 1);
    /* field counts */
    refused("force 1 2", FES_PROTO_MISSING, 4);
    refused("force", FES_PROTO_MISSING, 2);
    refused("force 1 2 3 4", FES_PROTO_EXTRA, 5);
    refused("start now", FES_PROTO_EXTRA, 2);
    refused("hello 1 plant", FES_PROTO_MISSING, 4);
    refused("pulse 1 2 3 4 1 1 1 1 1 1", FES_PROTO_EXTRA, 8); /* past the width form */
    refused("stop", FES_PROTO_MISSING, 2);
    refused("stop end now", FES_PROTO_EXTRA, 3);
    refused("error", FES_PROTO_MISSING, 2);
    refused("config 20 130 - ", FES_PROTO_SPACING, 5);
    /* text in a number */
    const char *not_numbers[] = {"abc", "1.",    ".5", "+1",  "0x10", "1e",   "--1", "1e+",
                                 "1,5", "1e5.5", "-",  "1-2", "1..2", "1ee2", "١"};
    for (size_t i = 0; i < sizeof not_numbers / sizeof not_numbers[0]; i++) {
        char line[64];
        snprintf(line, sizeof line, "force 1 %s 3", not_numbers[i]);
        refused(line,
                (unsigned char)not_numbers[i][0] >= 0x80 ? FES_PROTO_BAD_BYTE : FES_PROTO_NUMBER,
                3);
    }
    refused("force 12ms 1 3", FES_PROTO_NUMBER, 2);
    /* non-finite values, every spelling */
    const char *nonfinite[] = {"nan",  "NaN",      "-nan",      "inf", "-inf",
                               "+inf", "Infinity", "-INFINITY", "NAN"};
    for (size_t i = 0; i < sizeof nonfinite / sizeof nonfinite[0]; i++) {
        char line[64];
        snprintf(line, sizeof line, "force 1 %s 3", nonfinite[i]);
        refused(line, FES_PROTO_NONFINITE, 3);
    }
    refused("pulse 1 nan 0 - 1", FES_PROTO_NONFINITE, 3);
    refused("config inf 130 - 1", FES_PROTO_NONFINITE, 2);
    /* huge numbers and ranges */
    refused("force 1 1e999 3", FES_PROTO_RANGE, 3);
    refused("force 1 -1e309 3", FES_PROTO_RANGE, 3);
    refused("force 1 1000000.0000000001 3", FES_PROTO_RANGE, 3);
    refused("force 1 1e7 3", FES_PROTO_RANGE, 3);
    refused("force -1 1 3", FES_PROTO_RANGE, 2);
    refused("force 1e10 1 3", FES_PROTO_RANGE, 2);
    refused("force 1 1 9007199254740993", FES_PROTO_RANGE, 4);
    refused("force 1 1 18446744073709551616", FES_PROTO_RANGE, 4);
    refused("force 1 1 123456789012345678901", FES_PROTO_TOO_LONG, 4);
    refused("force 1 1 -3", FES_PROTO_NUMBER, 4);
    refused("force 1 1 3.0", FES_PROTO_NUMBER, 4);
    refused("force 1 1 1e3", FES_PROTO_NUMBER, 4);
    refused("force 1 0.000000000000000000000000000000001 1", FES_PROTO_TOO_LONG, 3);
    refused("pulse 1 2 -1 - 1", FES_PROTO_RANGE, 4);
    refused("pulse 1 2 10001 - 1", FES_PROTO_RANGE, 4);
    refused("pulse 1 2 1 -0.5 1", FES_PROTO_RANGE, 5);
    refused("config 0 130 - 1", FES_PROTO_RANGE, 2);
    refused("config 20 0 - 1", FES_PROTO_RANGE, 3);
    refused("config 20 130 0 1", FES_PROTO_RANGE, 4);
    refused("config 20 130 - 0", FES_PROTO_RANGE, 5);
    refused("config 20 130 - 1001", FES_PROTO_RANGE, 5);
    refused("ready 0 130", FES_PROTO_RANGE, 2);
    refused("ready 1000 -130", FES_PROTO_RANGE, 3);
    refused("hello 1000000 plant abcdefgh", FES_PROTO_RANGE, 2);
    /* words */
    refused("hello 1 Controller abcdefgh", FES_PROTO_VALUE, 3);
    refused("hello 1 stimulator abcdefgh", FES_PROTO_VALUE, 3);
    refused("hello one plant abcdefgh", FES_PROTO_NUMBER, 2);
    refused("pulse 1 2 3 - 2", FES_PROTO_VALUE, 6);
    refused("pulse 1 2 3 - 01", FES_PROTO_VALUE, 6);
    refused("pulse 1 2 3 - yes", FES_PROTO_VALUE, 6);
    refused("pulse 1 2 3 - 0", FES_PROTO_VALUE, 4); /* trigger 0 with a current */
    refused("pulse 1 2 0 0.5 0", FES_PROTO_VALUE, 4);
    refused("stop End", FES_PROTO_VALUE, 2);
    refused("stop a/b", FES_PROTO_VALUE, 2);
    refused("stop abcdefghijklmnopqrstuvwxyz0123456789", FES_PROTO_TOO_LONG, 2);
    refused("error Busy now", FES_PROTO_VALUE, 2);
    /* tokens */
    refused("hello 1 plant short7c", FES_PROTO_TOKEN, 4);
    refused("hello 1 plant abc*defgh", FES_PROTO_TOKEN, 4);
    refused("hello 1 plant --", FES_PROTO_TOKEN, 4);
    char tok[FES_PROTO_TOKEN_MAX + 32];
    memcpy(tok, "hello 1 plant ", 14);
    memset(tok + 14, 'a', FES_PROTO_TOKEN_MAX + 1);
    tok[14 + FES_PROTO_TOKEN_MAX + 1] = '\0';
    refused(tok, FES_PROTO_TOKEN, 4);
    tok[14 + FES_PROTO_TOKEN_MAX] = '\0';
    assert_int_equal(strlen(parsed(tok).u.hello.token), FES_PROTO_TOKEN_MAX);
}

static void a_refused_value_is_quoted_and_bounded(void **state)
{
    (void)state;
    fes_proto_msg m;
    fes_proto_error e;
    assert_int_equal(parse_str("force 1 12,5 3", &m, &e), FES_EPARSE);
    assert_non_null(strstr(e.msg, "'12,5'"));
    assert_non_null(strstr(e.msg, "force"));
    char line[FES_PROTO_LINE_MAX];
    memset(line, 'z', sizeof line);
    memcpy(line, "force 1 ", 8);
    memcpy(line + 198, " 3", 3);
    assert_int_equal(parse_str(line, &m, &e), FES_EPARSE);
    assert_int_equal(e.why, FES_PROTO_TOO_LONG);
    assert_int_equal(e.field, 3);
    assert_true(strlen(e.msg) < sizeof e.msg);
    /* a NULL error struct is accepted */
    assert_int_equal(fes_proto_parse("bogus", 5, &m, NULL), FES_EPARSE);
}

/* ---- the encoder refuses what the parser would ---- */

static void format_refuses_invalid_fields(void **state)
{
    (void)state;
    char buf[FES_PROTO_LINE_MAX + 1];
    fes_proto_msg m;
    fes_proto_error e;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_FORCE;
    m.u.force.t_ms = 1;
    m.u.force.force_n = FES_NAN;
    strcpy(buf, "untouched");
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    assert_int_equal(e.field, 3);
    assert_string_equal(buf, "untouched");
    m.u.force.force_n = FES_INF;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.force.force_n = 2e6;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.force.force_n = 1;
    m.u.force.t_ms = -1;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    assert_int_equal(e.field, 2);
    m.u.force.t_ms = 1;
    m.u.force.seq = FES_PROTO_SEQ_MAX + 1;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.force.seq = 1;
    assert_int_equal(fes_proto_format(&m, buf, 8, &e), FES_ERANGE);
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), 12);
    assert_string_equal(buf, "force 1 1 1\n");

    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.t_ms = 20;
    m.u.pulse.current_ma = 12;
    m.u.pulse.voltage_v = FES_NAN;
    m.u.pulse.trigger = 2;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    assert_int_equal(e.field, 6);
    m.u.pulse.trigger = 0;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.pulse.trigger = 1;
    m.u.pulse.current_ma = -0.5;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.pulse.current_ma = 12;
    m.u.pulse.voltage_v = FES_INF;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.pulse.voltage_v = 0.12;
    m.u.pulse.k = FES_PROTO_SEQ_MAX + 1;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);

    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_CONFIG;
    m.u.config.period_ms = 20;
    m.u.config.i_max_ma = 130;
    m.u.config.volts_per_ma = -1;
    m.u.config.speed = 1;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.config.volts_per_ma = FES_NAN;
    m.u.config.speed = 0;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.config.speed = 1;
    m.u.config.period_ms = FES_NAN;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.config.period_ms = 20;
    m.u.config.i_max_ma = 2e4;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);

    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_READY;
    m.u.ready.rate_hz = 0;
    m.u.ready.i_max_ma = 130;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.ready.rate_hz = 1000;
    m.u.ready.i_max_ma = FES_NAN;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);

    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_HELLO;
    m.u.hello.version = 1;
    m.u.hello.role = (fes_proto_role)3;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.hello.role = FES_PROTO_CONTROLLER;
    strcpy(m.u.hello.token, "short");
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.hello.token[0] = '\0';
    m.u.hello.version = 1000000;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);

    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_STOP;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL); /* empty */
    strcpy(m.u.stop.reason, "Bad");
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.kind = (fes_proto_kind)0;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.kind = (fes_proto_kind)10;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
}

static void error_text_is_made_one_valid_line(void **state)
{
    (void)state;
    char buf[FES_PROTO_LINE_MAX + 1];
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_ERROR;
    strcpy(m.u.error.code, "proto");
    strcpy(m.u.error.text, "  line 'a\tb'\r\nhas \x01 bytes  ");
    int n = fes_proto_format(&m, buf, sizeof buf, NULL);
    assert_true(n > 0);
    assert_string_equal(buf, "error proto line 'a b' has bytes\n");
    memset(m.u.error.text, 'w', sizeof m.u.error.text - 1);
    m.u.error.text[sizeof m.u.error.text - 1] = '\0';
    n = fes_proto_format(&m, buf, sizeof buf, NULL);
    assert_true(n > 0 && n <= (int)FES_PROTO_LINE_MAX);
    fes_proto_msg b;
    assert_int_equal(fes_proto_parse(buf, (size_t)n - 1, &b, NULL), FES_OK);
}

/* ---- framing ---- */

static void framer_splits_lines_fed_in_any_pieces(void **state)
{
    (void)state;
    const char text[] = "start\r\nforce 1 2 3\nstop end\n";
    /* whole, then byte by byte: the same three lines */
    for (size_t step = sizeof text; step >= 1; step = step == sizeof text ? 1 : 0) {
        fes_proto_framer f;
        fes_proto_framer_init(&f);
        const char *want[] = {"start", "force 1 2 3", "stop end"};
        size_t got = 0, off = 0, total = sizeof text - 1;
        while (off < total) {
            size_t n = total - off < step ? total - off : step, used;
            const char *data = text + off;
            while (n > 0) {
                const char *line;
                size_t len;
                int rc = fes_proto_framer_feed(&f, data, n, &used, &line, &len, NULL);
                assert_true(rc >= 0 && used <= n);
                if (rc == 1) {
                    assert_true(got < 3);
                    assert_int_equal(len, strlen(want[got]));
                    assert_memory_equal(line, want[got], len);
                    got++;
                }
                data += used;
                off += used;
                n -= used;
            }
        }
        assert_int_equal(got, 3);
        assert_int_equal(fes_proto_framer_pending(&f), 0);
    }
}

static void framer_refuses_an_overlong_line_then_resyncs(void **state)
{
    (void)state;
    fes_proto_framer f;
    fes_proto_framer_init(&f);
    char big[3 * FES_PROTO_LINE_MAX];
    memset(big, 'x', sizeof big);
    const char *line;
    size_t len, used;
    fes_proto_error e;
    /* refused as soon as the 256th byte arrives, without waiting for '\n' */
    int rc = fes_proto_framer_feed(&f, big, sizeof big, &used, &line, &len, &e);
    assert_int_equal(rc, FES_EPARSE);
    assert_int_equal(e.why, FES_PROTO_TOO_LONG);
    assert_int_equal(used, FES_PROTO_LINE_MAX);
    assert_true(fes_proto_framer_pending(&f) > 0);
    /* the rest of it is dropped, up to its newline */
    rc = fes_proto_framer_feed(&f, big, sizeof big, &used, &line, &len, &e);
    assert_int_equal(rc, 0);
    assert_int_equal(used, sizeof big);
    rc = fes_proto_framer_feed(&f, "xx\nstart\n", 9, &used, &line, &len, &e);
    assert_int_equal(rc, 1);
    assert_int_equal(used, 9);
    assert_int_equal(len, 5);
    assert_memory_equal(line, "start", 5);
    /* 255 bytes then a newline is the longest line */
    memset(big, 'y', FES_PROTO_LINE_MAX - 1);
    big[FES_PROTO_LINE_MAX - 1] = '\n';
    rc = fes_proto_framer_feed(&f, big, FES_PROTO_LINE_MAX, &used, &line, &len, &e);
    assert_int_equal(rc, 1);
    assert_int_equal(len, FES_PROTO_LINE_MAX - 1);
    /* 255 bytes, '\r', '\n': one too many */
    big[FES_PROTO_LINE_MAX - 1] = '\r';
    big[FES_PROTO_LINE_MAX] = '\n';
    rc = fes_proto_framer_feed(&f, big, FES_PROTO_LINE_MAX + 1, &used, &line, &len, &e);
    assert_int_equal(rc, FES_EPARSE);
    /* a partial line is pending; an empty line is a line */
    fes_proto_framer_init(&f);
    rc = fes_proto_framer_feed(&f, "for", 3, &used, &line, &len, &e);
    assert_int_equal(rc, 0);
    assert_int_equal(fes_proto_framer_pending(&f), 3);
    rc = fes_proto_framer_feed(&f, "\n", 1, &used, &line, &len, &e);
    assert_int_equal(rc, 1);
    rc = fes_proto_framer_feed(&f, "\r\n", 2, &used, &line, &len, &e);
    assert_int_equal(rc, 1);
    assert_int_equal(len, 0);
}

/* ---- order ---- */

static void order_keeps_fresh_and_names_duplicates_and_old(void **state)
{
    (void)state;
    fes_proto_order o;
    fes_proto_order_init(&o);
    fes_proto_error e;
    assert_int_equal(fes_proto_order_check(&o, 5, 5.0, 1, &e), FES_PROTO_FRESH);
    assert_int_equal(fes_proto_order_check(&o, 5, 5.0, 1, &e), FES_PROTO_DUPLICATE);
    assert_int_equal(fes_proto_order_check(&o, 5, 99.0, 1, &e), FES_PROTO_DUPLICATE);
    assert_int_equal(fes_proto_order_check(&o, 3, 3.0, 1, &e), FES_PROTO_OLD);
    assert_int_equal(fes_proto_order_check(&o, 0, 0.0, 1, &e), FES_PROTO_OLD);
    assert_true(o.last == 5 && o.last_t_ms == 5.0);
    /* a gap is a loss, not an error */
    assert_int_equal(fes_proto_order_check(&o, 9, 9.0, 1, &e), FES_PROTO_FRESH);
    /* newer number, time not later: a contradiction, state kept */
    assert_int_equal(fes_proto_order_check(&o, 10, 9.0, 1, &e), FES_EPARSE);
    assert_int_equal(e.why, FES_PROTO_RANGE);
    assert_int_equal(fes_proto_order_check(&o, 10, 8.5, 0, &e), FES_EPARSE);
    assert_true(o.last == 9 && o.last_t_ms == 9.0);
    /* non-strict: the same time is allowed (a zero command after a pulse) */
    assert_int_equal(fes_proto_order_check(&o, 10, 9.0, 0, &e), FES_PROTO_FRESH);
    assert_int_equal(fes_proto_order_check(&o, 11, 9.5, 1, &e), FES_PROTO_FRESH);
    /* the first line may have any number and time */
    fes_proto_order_init(&o);
    assert_int_equal(fes_proto_order_check(&o, 0, 0.0, 1, &e), FES_PROTO_FRESH);
    assert_int_equal(fes_proto_order_check(&o, 0, 0.0, 1, &e), FES_PROTO_DUPLICATE);
}

/* ---- token and hello ---- */

static void token_is_validated_and_compared_exactly(void **state)
{
    (void)state;
    char a[FES_PROTO_TOKEN_MAX + 1], b[FES_PROTO_TOKEN_MAX + 1], none[FES_PROTO_TOKEN_MAX + 1];
    memset(none, 0, sizeof none);
    assert_int_equal(fes_proto_token_set(a, "Tok-en.12"), FES_OK);
    assert_int_equal(fes_proto_token_set(b, "Tok-en.12"), FES_OK);
    assert_true(fes_proto_token_equal(a, b));
    assert_int_equal(fes_proto_token_set(b, "Tok-en.13"), FES_OK);
    assert_false(fes_proto_token_equal(a, b));
    assert_int_equal(fes_proto_token_set(b, "Tok-en.123"), FES_OK); /* a longer one */
    assert_false(fes_proto_token_equal(a, b));
    assert_int_equal(fes_proto_token_set(b, "tok-en.12"), FES_OK); /* case matters */
    assert_false(fes_proto_token_equal(a, b));
    assert_false(fes_proto_token_equal(a, none));
    assert_true(fes_proto_token_equal(none, none));
    /* invalid: too short, too long, a space, a character outside the set */
    const char *badtok[] = {"",           "1234567",      "has space",
                            "semi;colon", "quote\"token", "tab\tinside"};
    for (size_t i = 0; i < sizeof badtok / sizeof badtok[0]; i++) {
        assert_int_equal(fes_proto_token_set(b, badtok[i]), FES_EINVAL);
        assert_true(fes_proto_token_equal(b, none)); /* cleared */
    }
    char longtok[FES_PROTO_TOKEN_MAX + 2];
    memset(longtok, 'k', sizeof longtok);
    longtok[FES_PROTO_TOKEN_MAX + 1] = '\0';
    assert_int_equal(fes_proto_token_set(b, longtok), FES_EINVAL);
    longtok[FES_PROTO_TOKEN_MAX] = '\0';
    assert_int_equal(fes_proto_token_set(b, longtok), FES_OK);
}

static void hello_check_names_version_role_and_token(void **state)
{
    (void)state;
    char tok[FES_PROTO_TOKEN_MAX + 1], none[FES_PROTO_TOKEN_MAX + 1];
    memset(none, 0, sizeof none);
    fes_proto_token_set(tok, "s3cret-token");
    fes_proto_error e;
    fes_proto_msg m = parsed("hello 1 controller s3cret-token");
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, tok, &e), FES_OK);
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_PLANT, tok, &e), FES_EINVAL);
    assert_string_equal(e.msg, "expected a plant");
    assert_int_equal(e.field, 3);
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, none, &e), FES_EINVAL);
    assert_int_equal(e.why, FES_PROTO_TOKEN);
    assert_null(strstr(e.msg, "s3cret")); /* never echoed */
    m = parsed("hello 1 controller s3cret-tokeN");
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, tok, &e), FES_EINVAL);
    assert_string_equal(e.msg, "wrong token");
    m = parsed("hello 1 controller -");
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, tok, &e), FES_EINVAL);
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, none, &e), FES_OK);
    m = parsed("hello 2 controller s3cret-token");
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, tok, &e), FES_EINVAL);
    assert_string_equal(e.msg, "unsupported protocol version 2 (this side speaks 1)");
    m = parsed("start");
    assert_int_equal(fes_proto_check_hello(&m, FES_PROTO_CONTROLLER, tok, &e), FES_EINVAL);
    assert_int_equal(e.field, 1);
}

/* The angle extension: config and ready's trailing word, the angle lines,
 * their ranges, and the lines of before unchanged. */
static void angle_lines_parse_format_and_refuse(void **state)
{
    (void)state;
    fes_proto_msg m = parsed("config 25 130 - 1 angle");
    assert_true(m.u.config.angle == 1 && m.u.config.width_max_us == 0);
    round_trip(&m);
    m = parsed("config 25 130 - 1 20 500 angle");
    assert_true(m.u.config.angle == 1 && m.u.config.width_min_us == 20 &&
                m.u.config.width_max_us == 500);
    round_trip(&m);
    m = parsed("config 25 130 - 1");
    assert_true(m.u.config.angle == 0);
    m = parsed("ready 1000 130 angle");
    assert_true(m.u.ready.angle == 1 && m.u.ready.width_max_us == 0);
    round_trip(&m);
    m = parsed("ready 1000 130 20 500 angle");
    assert_true(m.u.ready.angle == 1 && m.u.ready.width_min_us == 20);
    round_trip(&m);
    m = parsed("ready 1000 130");
    assert_true(m.u.ready.angle == 0);
    m = parsed("angle 25 77.187893245215406 25");
    assert_true(m.kind == FES_PROTO_ANGLE && m.u.angle.t_ms == 25 &&
                m.u.angle.theta_deg == 77.187893245215406 && m.u.angle.seq == 25);
    round_trip(&m);
    m = parsed("angle 0 -360 0");
    assert_true(m.u.angle.theta_deg == -360);
    m = parsed("angle 1e9 360 9007199254740992");
    assert_true(m.u.angle.seq == FES_PROTO_SEQ_MAX);
    /* what a config without the word writes: the line of before, byte for byte */
    fes_proto_msg c;
    memset(&c, 0, sizeof c);
    c.kind = FES_PROTO_CONFIG;
    c.u.config.period_ms = 25;
    c.u.config.i_max_ma = 130;
    c.u.config.volts_per_ma = FES_NAN;
    c.u.config.speed = 1;
    char buf[FES_PROTO_LINE_MAX + 1];
    fes_proto_error e;
    assert_true(fes_proto_format(&c, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "config 25 130 - 1\n");
    c.u.config.angle = 1;
    assert_true(fes_proto_format(&c, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "config 25 130 - 1 angle\n");
    c.u.config.angle = 2;
    assert_int_equal(fes_proto_format(&c, buf, sizeof buf, &e), FES_EINVAL);
    memset(&c, 0, sizeof c);
    c.kind = FES_PROTO_ANGLE;
    c.u.angle.theta_deg = 361;
    assert_int_equal(fes_proto_format(&c, buf, sizeof buf, &e), FES_EINVAL);
    c.u.angle.theta_deg = FES_NAN;
    assert_int_equal(fes_proto_format(&c, buf, sizeof buf, &e), FES_EINVAL);
    c.u.angle.theta_deg = 10;
    c.u.angle.seq = FES_PROTO_SEQ_MAX + 1;
    assert_int_equal(fes_proto_format(&c, buf, sizeof buf, &e), FES_EINVAL);

    /* hostile angle lines */
    refused("angle 25 361 1", FES_PROTO_RANGE, 3);
    refused("angle 25 -360.5 1", FES_PROTO_RANGE, 3);
    refused("angle 25 nan 1", FES_PROTO_NONFINITE, 3);
    refused("angle 25 -inf 1", FES_PROTO_NONFINITE, 3);
    refused("angle 25 12deg 1", FES_PROTO_NUMBER, 3);
    refused("angle 25 1e999 1", FES_PROTO_RANGE, 3);
    refused("angle -1 10 1", FES_PROTO_RANGE, 2);
    refused("angle 25 10 -1", FES_PROTO_NUMBER, 4);
    refused("angle 25 10 1.5", FES_PROTO_NUMBER, 4);
    refused("angle 25 10", FES_PROTO_MISSING, 4);
    refused("angle 25 10 1 2", FES_PROTO_EXTRA, 5);
    refused("ANGLE 25 10 1", FES_PROTO_UNKNOWN, 1);
    /* the word is exact and last; anything else in its place is a count error */
    refused("config 25 130 - 1 Angle", FES_PROTO_MISSING, 7);
    refused("config 25 130 - 1 angle 20 500", FES_PROTO_EXTRA, 8);
    refused("config 25 130 - 1 20 500 angle angle", FES_PROTO_EXTRA, 8);
    refused("ready 1000 130 angles", FES_PROTO_MISSING, 5);
    refused("pulse 3 60 50 - 1 angle", FES_PROTO_NUMBER, 7);
    refused("force 25 10 1 angle", FES_PROTO_EXTRA, 5);
}

static void names_of_kinds_and_roles(void **state)
{
    (void)state;
    assert_string_equal(fes_proto_kind_name(FES_PROTO_FORCE), "force");
    assert_string_equal(fes_proto_kind_name(FES_PROTO_ERROR), "error");
    assert_string_equal(fes_proto_kind_name(FES_PROTO_ANGLE), "angle");
    assert_string_equal(fes_proto_kind_name(0), "?");
    assert_string_equal(fes_proto_kind_name(10), "?");
    assert_string_equal(fes_proto_role_name(FES_PROTO_PLANT), "plant");
    assert_string_equal(fes_proto_role_name(0), "?");
}

/* ---- no allocation ---- */

static void nothing_allocates(void **state)
{
    (void)state;
    fes_alloc_reset();
    size_t before = fes_alloc_count();
    fes_proto_msg m;
    char buf[FES_PROTO_LINE_MAX + 1];
    fes_proto_framer f;
    fes_proto_framer_init(&f);
    for (int i = 0; i < 1000; i++) {
        const char *line;
        size_t len, used;
        fes_proto_framer_feed(&f, "force 1 2 3\n", 12, &used, &line, &len, NULL);
        fes_proto_parse(line, len, &m, NULL);
        fes_proto_format(&m, buf, sizeof buf, NULL);
        fes_proto_parse("force 1 nan 3", 13, &m, NULL);
    }
    assert_int_equal(fes_alloc_count(), before);
}

/* ---- fuzz ---- */

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;

static uint32_t rnd(void)
{
    /* xorshift64*: a fixed seed, the same lines on every run */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (uint32_t)((rng_state * 0x2545f4914f6cdd1dull) >> 32);
}

/* Whatever parses formats back to a line that parses to the same text. */
static void check_consistent(const char *line, size_t len)
{
    fes_proto_msg m;
    fes_proto_error e;
    memset(&e, 0, sizeof e);
    int rc = fes_proto_parse(line, len, &m, &e);
    if (rc == FES_OK) {
        char buf[FES_PROTO_LINE_MAX + 1];
        int n = fes_proto_format(&m, buf, sizeof buf, &e);
        if (n < 0)
            fail_msg("parsed but not formattable (%s): '%.*s'", e.msg, (int)len, line);
        fes_proto_msg b;
        assert_int_equal(fes_proto_parse(buf, (size_t)n - 1, &b, &e), FES_OK);
        char again[FES_PROTO_LINE_MAX + 1];
        assert_int_equal(fes_proto_format(&b, again, sizeof again, &e), n);
        assert_string_equal(again, buf);
    } else {
        assert_int_equal(rc, FES_EPARSE);
        assert_true(e.why != FES_PROTO_OK && e.msg[0] != '\0');
        assert_true(memchr(e.msg, '\0', sizeof e.msg) != NULL);
    }
}

static void fuzzed_lines_parse_or_fail_cleanly(void **state)
{
    (void)state;
    const char *seeds[] = {
        "hello 1 controller abcdefgh1", "config 20 130 0.01 1", "ready 1000 130",   "start",
        "force 12.5 80.25 12",          "pulse 3 60 118.5 - 1", "pulse 4 61 0 0 0", "stop end",
        "error proto bad line"};
    const char alphabet[] = "0123456789.-+eE naifxNAIF\t\r\x7f\x80-abcdefghijklmnopqrstuvwxyz";
    const int rounds = (int)(200000 * fes_test_scale()) + 1000;
    char line[FES_PROTO_LINE_MAX + 64];
    for (int r = 0; r < rounds; r++) {
        size_t len;
        if (r % 3 == 0) {
            /* random bytes from a protocol-ish alphabet */
            len = rnd() % 40;
            for (size_t i = 0; i < len; i++)
                line[i] = alphabet[rnd() % (sizeof alphabet - 1)];
        } else {
            /* a valid line with a few mutations: replace, insert, delete */
            const char *s = seeds[rnd() % (sizeof seeds / sizeof seeds[0])];
            len = strlen(s);
            memcpy(line, s, len);
            int muts = 1 + (int)(rnd() % 3);
            for (int k = 0; k < muts; k++) {
                size_t at = len ? rnd() % len : 0;
                uint32_t op = rnd() % 3;
                char c =
                    rnd() % 4 == 0 ? (char)(rnd() & 0xff) : alphabet[rnd() % (sizeof alphabet - 1)];
                if (op == 0 && len > 0) {
                    line[at] = c;
                } else if (op == 1 && len + 1 < sizeof line) {
                    memmove(line + at + 1, line + at, len - at);
                    line[at] = c;
                    len++;
                } else if (len > 0) {
                    memmove(line + at, line + at + 1, len - at - 1);
                    len--;
                }
            }
        }
        check_consistent(line, len);
    }
}

/* The width extension (docs/protocol.md section 3a): the optional fields,
 * every refusal, the encoder's, and the lines without widths unchanged. */
static void widths_parse_format_and_refuse(void **state)
{
    (void)state;
    fes_proto_msg m = parsed("config 20 130 - 1 20 500");
    assert_true(m.u.config.width_min_us == 20 && m.u.config.width_max_us == 500);
    m = parsed("config 20 130 - 1");
    assert_true(m.u.config.width_min_us == 0 && m.u.config.width_max_us == 0);
    m = parsed("config 20 130 - 1 250 250"); /* one width only */
    assert_true(m.u.config.width_min_us == 250 && m.u.config.width_max_us == 250);
    m = parsed("ready 1000 130 1 10000");
    assert_true(m.u.ready.width_min_us == 1 && m.u.ready.width_max_us == FES_PROTO_WIDTH_MAX_US);
    m = parsed("ready 1000 130");
    assert_true(m.u.ready.width_min_us == 0 && m.u.ready.width_max_us == 0);
    m = parsed("pulse 3 60 50 - 1 237");
    assert_true(m.u.pulse.width_us == 237 && m.u.pulse.trigger == 1);
    m = parsed("pulse 3 60 50 - 1");
    assert_true(m.u.pulse.width_us == 0);
    m = parsed("pulse 4 60 0 - 0 0"); /* the zero command, with or without its 0 */
    assert_true(m.u.pulse.width_us == 0 && m.u.pulse.trigger == 0);
    m = parsed("pulse 4 60 0 - 1 1");
    assert_true(m.u.pulse.width_us == 1);

    /* counts: the two forms only */
    refused("config 20 130 - 1 20", FES_PROTO_MISSING, 7);
    refused("config 20 130 - 1 20 500 9", FES_PROTO_EXTRA, 8);
    refused("ready 1000 130 20", FES_PROTO_MISSING, 5);
    refused("ready 1000 130 20 500 1", FES_PROTO_EXTRA, 6);
    refused("pulse 3 60 50 - 1 237 1", FES_PROTO_EXTRA, 8);
    /* whole us, digits only, in range */
    const char *not_whole[] = {"237.5", "237.0", "2.4e2", "-1", "+5", "abc", "0x10", "1e3"};
    for (size_t i = 0; i < sizeof not_whole / sizeof not_whole[0]; i++) {
        char line[64];
        snprintf(line, sizeof line, "pulse 3 60 50 - 1 %s", not_whole[i]);
        refused(line, FES_PROTO_NUMBER, 7);
        snprintf(line, sizeof line, "config 20 130 - 1 %s 500", not_whole[i]);
        refused(line, FES_PROTO_NUMBER, 6);
        snprintf(line, sizeof line, "ready 1000 130 20 %s", not_whole[i]);
        refused(line, FES_PROTO_NUMBER, 5);
    }
    refused("pulse 3 60 50 - 1 nan", FES_PROTO_NONFINITE, 7);
    refused("pulse 3 60 50 - 1 inf", FES_PROTO_NONFINITE, 7);
    refused("pulse 3 60 50 - 1 10001", FES_PROTO_RANGE, 7);
    refused("pulse 3 60 50 - 1 99999999999999999999999", FES_PROTO_TOO_LONG, 7);
    /* 0 is the zero command's only; the zero command has no other width */
    refused("pulse 3 60 50 - 1 0", FES_PROTO_RANGE, 7);
    refused("pulse 3 60 0 - 0 200", FES_PROTO_VALUE, 7);
    refused("config 20 130 - 1 0 500", FES_PROTO_RANGE, 6);
    refused("config 20 130 - 1 500 20", FES_PROTO_RANGE, 7);
    refused("ready 1000 130 0 500", FES_PROTO_RANGE, 4);
    refused("ready 1000 130 30 20", FES_PROTO_RANGE, 5);
    refused("config 20 130 - 1 20 10001", FES_PROTO_RANGE, 7);

    /* the encoder: widths as digits, left out when 0 (or NaN), refused
     * where the parser would refuse them */
    char buf[FES_PROTO_LINE_MAX + 1];
    fes_proto_error e;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = 3;
    m.u.pulse.t_ms = 60;
    m.u.pulse.current_ma = 50;
    m.u.pulse.voltage_v = FES_NAN;
    m.u.pulse.trigger = 1;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), 18);
    assert_string_equal(buf, "pulse 3 60 50 - 1\n");
    m.u.pulse.width_us = FES_NAN;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "pulse 3 60 50 - 1\n");
    m.u.pulse.width_us = 237;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "pulse 3 60 50 - 1 237\n");
    round_trip(&m);
    const double bad_w[] = {237.5, -1, 10001, FES_INF, 0.5};
    for (size_t i = 0; i < sizeof bad_w / sizeof bad_w[0]; i++) {
        m.u.pulse.width_us = bad_w[i];
        assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
        assert_int_equal(e.field, 7);
    }
    m.u.pulse.trigger = 0;
    m.u.pulse.current_ma = 0;
    m.u.pulse.width_us = 20;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    m.u.pulse.width_us = 0;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "pulse 3 60 0 - 0\n");

    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_CONFIG;
    m.u.config.period_ms = 20;
    m.u.config.i_max_ma = 130;
    m.u.config.volts_per_ma = FES_NAN;
    m.u.config.speed = 1;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "config 20 130 - 1\n");
    m.u.config.width_min_us = 20;
    m.u.config.width_max_us = 500;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "config 20 130 - 1 20 500\n");
    round_trip(&m);
    const double bad_lim[][2] = {{20, 0}, {0, 500}, {500, 20}, {20.5, 500}, {20, 1e5}, {-1, 5}};
    for (size_t i = 0; i < sizeof bad_lim / sizeof bad_lim[0]; i++) {
        m.u.config.width_min_us = bad_lim[i][0];
        m.u.config.width_max_us = bad_lim[i][1];
        assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
    }
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_READY;
    m.u.ready.rate_hz = 1000;
    m.u.ready.i_max_ma = 130;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "ready 1000 130\n");
    m.u.ready.width_min_us = 20;
    m.u.ready.width_max_us = 500;
    assert_true(fes_proto_format(&m, buf, sizeof buf, &e) > 0);
    assert_string_equal(buf, "ready 1000 130 20 500\n");
    round_trip(&m);
    m.u.ready.width_max_us = 0;
    assert_int_equal(fes_proto_format(&m, buf, sizeof buf, &e), FES_EINVAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(every_message_parses_with_its_values),
        cmocka_unit_test(every_message_round_trips),
        cmocka_unit_test(bad_lines_are_refused_with_reason_and_field),
        cmocka_unit_test(a_refused_value_is_quoted_and_bounded),
        cmocka_unit_test(format_refuses_invalid_fields),
        cmocka_unit_test(widths_parse_format_and_refuse),
        cmocka_unit_test(angle_lines_parse_format_and_refuse),
        cmocka_unit_test(error_text_is_made_one_valid_line),
        cmocka_unit_test(framer_splits_lines_fed_in_any_pieces),
        cmocka_unit_test(framer_refuses_an_overlong_line_then_resyncs),
        cmocka_unit_test(order_keeps_fresh_and_names_duplicates_and_old),
        cmocka_unit_test(token_is_validated_and_compared_exactly),
        cmocka_unit_test(hello_check_names_version_role_and_token),
        cmocka_unit_test(names_of_kinds_and_roles),
        cmocka_unit_test(nothing_allocates),
        cmocka_unit_test(fuzzed_lines_parse_or_fail_cleanly),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
