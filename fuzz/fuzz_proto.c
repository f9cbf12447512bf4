/*
 * fuzz_proto.c - libFuzzer target for the real-time line protocol
 * (docs/protocol.md): the framer (fes_proto_framer_feed) cuts the input
 * into lines, each line goes to fes_proto_parse, and every message that
 * parses is written back by fes_proto_format and parsed again.
 *
 * Invariants: the framer consumes the whole input in bounded pieces and
 * never yields a line longer than FES_PROTO_LINE_MAX; a refused line has a
 * reason and a message of printable text; a parsed message formats (its
 * fields are all within the parser's ranges) to a line that parses to the
 * same message, numbers bit for bit (17 significant digits); the formatted
 * line is again refused by nothing (the angle extension's lines and words
 * included: an angle within +-360 deg). Feeding the same input one byte at a
 * time yields the same lines. No allocation at all.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/proto.h"
#include "fes_internal.h"
#include "fuzz.h"

static int same_double(double a, double b)
{
    return (isnan(a) && isnan(b)) || memcmp(&a, &b, sizeof a) == 0;
}

static void check_same(const fes_proto_msg *a, const fes_proto_msg *b)
{
    FUZZ_CHECK(a->kind == b->kind);
    switch (a->kind) {
    case FES_PROTO_HELLO:
        FUZZ_CHECK(a->u.hello.version == b->u.hello.version && a->u.hello.role == b->u.hello.role &&
                   strcmp(a->u.hello.token, b->u.hello.token) == 0);
        break;
    case FES_PROTO_CONFIG:
        FUZZ_CHECK(same_double(a->u.config.period_ms, b->u.config.period_ms) &&
                   same_double(a->u.config.i_max_ma, b->u.config.i_max_ma) &&
                   same_double(a->u.config.volts_per_ma, b->u.config.volts_per_ma) &&
                   same_double(a->u.config.speed, b->u.config.speed) &&
                   same_double(a->u.config.width_min_us, b->u.config.width_min_us) &&
                   same_double(a->u.config.width_max_us, b->u.config.width_max_us) &&
                   a->u.config.angle == b->u.config.angle);
        break;
    case FES_PROTO_READY:
        FUZZ_CHECK(same_double(a->u.ready.rate_hz, b->u.ready.rate_hz) &&
                   same_double(a->u.ready.i_max_ma, b->u.ready.i_max_ma) &&
                   same_double(a->u.ready.width_min_us, b->u.ready.width_min_us) &&
                   same_double(a->u.ready.width_max_us, b->u.ready.width_max_us) &&
                   a->u.ready.angle == b->u.ready.angle);
        break;
    case FES_PROTO_FORCE:
        FUZZ_CHECK(same_double(a->u.force.t_ms, b->u.force.t_ms) &&
                   same_double(a->u.force.force_n, b->u.force.force_n) &&
                   a->u.force.seq == b->u.force.seq);
        break;
    case FES_PROTO_ANGLE:
        FUZZ_CHECK(same_double(a->u.angle.t_ms, b->u.angle.t_ms) &&
                   same_double(a->u.angle.theta_deg, b->u.angle.theta_deg) &&
                   a->u.angle.seq == b->u.angle.seq && fabs(a->u.angle.theta_deg) <= 360);
        break;
    case FES_PROTO_PULSE:
        FUZZ_CHECK(a->u.pulse.k == b->u.pulse.k && same_double(a->u.pulse.t_ms, b->u.pulse.t_ms) &&
                   same_double(a->u.pulse.current_ma, b->u.pulse.current_ma) &&
                   same_double(a->u.pulse.voltage_v, b->u.pulse.voltage_v) &&
                   a->u.pulse.trigger == b->u.pulse.trigger &&
                   same_double(a->u.pulse.width_us, b->u.pulse.width_us));
        break;
    case FES_PROTO_STOP:
        FUZZ_CHECK(strcmp(a->u.stop.reason, b->u.stop.reason) == 0);
        break;
    case FES_PROTO_ERROR:
        FUZZ_CHECK(strcmp(a->u.error.code, b->u.error.code) == 0 &&
                   strcmp(a->u.error.text, b->u.error.text) == 0);
        break;
    default:
        break;
    }
}

static void check_printable(const char *s)
{
    for (; *s; s++)
        FUZZ_CHECK((unsigned char)*s >= 0x20 && (unsigned char)*s != 0x7f);
}

/* One line as the framer delivers it (without its newline). */
static void one_line(const char *line, size_t len)
{
    FUZZ_CHECK(len <= FES_PROTO_LINE_MAX);
    fes_proto_msg m;
    fes_proto_error e;
    memset(&e, 0, sizeof e);
    int rc = fes_proto_parse(line, len, &m, &e);
    if (rc < 0) {
        FUZZ_CHECK(rc == FES_EPARSE && e.why != FES_PROTO_OK && e.msg[0]);
        check_printable(e.msg);
        return;
    }
    FUZZ_CHECK(rc == FES_OK);
    char buf[FES_PROTO_LINE_MAX + 1];
    int n = fes_proto_format(&m, buf, sizeof buf, &e);
    FUZZ_CHECK(n > 0 && (size_t)n <= FES_PROTO_LINE_MAX && buf[n - 1] == '\n');
    fes_proto_msg m2;
    FUZZ_CHECK(fes_proto_parse(buf, (size_t)n - 1, &m2, &e) == FES_OK);
    check_same(&m, &m2);
}

/* Feed data in pieces of `chunk` bytes; checks each complete line if
 * `check`, and records what the framer yielded (a line's length, or -1 for
 * a refused overlong line) to compare two chunkings. */
static size_t feed(const uint8_t *data, size_t size, size_t chunk, int check, long *ev,
                   size_t max_ev)
{
    fes_proto_framer f;
    fes_proto_framer_init(&f);
    size_t pos = 0, nev = 0;
    while (pos < size) {
        size_t piece = size - pos < chunk ? size - pos : chunk, used = 0;
        const char *line = NULL;
        size_t len = 0;
        fes_proto_error e;
        memset(&e, 0, sizeof e);
        int rc = fes_proto_framer_feed(&f, (const char *)data + pos, piece, &used, &line, &len, &e);
        FUZZ_CHECK(used <= piece);
        FUZZ_CHECK(rc == 0 || rc == 1 || rc == FES_EPARSE);
        FUZZ_CHECK(used > 0 || rc != 0); /* progress, or something to report */
        if (rc == 0)
            FUZZ_CHECK(used == piece);
        pos += used;
        long what = 0;
        if (rc == 1) {
            FUZZ_CHECK(line != NULL);
            if (check)
                one_line(line, len);
            what = (long)len;
        } else if (rc == FES_EPARSE) {
            FUZZ_CHECK(e.why == FES_PROTO_TOO_LONG);
            what = -1;
        } else {
            continue;
        }
        if (nev < max_ev)
            ev[nev] = what;
        nev++;
        FUZZ_CHECK(nev <= size + 1);
    }
    return nev;
}

int fes_fuzz_proto(const uint8_t *data, size_t size)
{
    size_t count = fes_alloc_count();
    long a[64], b[64];
    size_t na = feed(data, size, size ? size : 1, 1, a, 64);
    size_t nb = feed(data, size, 1, 0, b, 64);
    FUZZ_CHECK(na == nb);
    for (size_t i = 0; i < na && i < 64; i++)
        FUZZ_CHECK(a[i] == b[i]);
    FUZZ_CHECK(fes_alloc_count() == count);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_proto)
