/*
 * proto.c - the line protocol of fes run and fes plant (see fes/proto.h and
 * docs/protocol.md): a strict parser, the matching encoder, the framer, the
 * ordering rule and the token.
 *
 * Strict on purpose: a controller that stimulates a person must not guess
 * what a damaged line meant, so everything the specification does not allow
 * is an error with a reason, and the caller fails safe on it.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L /* strnlen */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/proto.h"
#include "fes_internal.h"

/* Most fields of any message (config with widths and the angle: the type
 * and seven). */
#define MAX_FIELDS 8

/* The last kind (the angle extension's). */
#define KIND_LAST FES_PROTO_ANGLE

/* The word of the angle extension, the last field of config and ready. */
#define ANGLE_WORD "angle"

static const char *const kind_names[] = {NULL,    "hello", "config", "ready", "start",
                                         "force", "pulse", "stop",   "error", "angle"};

const char *fes_proto_kind_name(int kind)
{
    return kind >= FES_PROTO_HELLO && kind <= KIND_LAST ? kind_names[kind] : "?";
}

const char *fes_proto_role_name(int role)
{
    return role == FES_PROTO_CONTROLLER ? "controller" : role == FES_PROTO_PLANT ? "plant" : "?";
}

static void vnote(fes_proto_error *err, fes_proto_why why, unsigned idx, const char *fmt,
                  va_list ap)
{
    if (err) {
        err->why = why;
        err->field = idx;
        vsnprintf(err->msg, sizeof err->msg, fmt, ap);
    }
}

/* A line refused by the parser. */
static int fail(fes_proto_error *err, fes_proto_why why, unsigned idx, const char *fmt, ...)
    FES_PRINTF(4, 5);

static int fail(fes_proto_error *err, fes_proto_why why, unsigned idx, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vnote(err, why, idx, fmt, ap);
    va_end(ap);
    return FES_FAIL(FES_EPARSE);
}

/* One field of a line: a view, not a copy. */
typedef struct field {
    const char *s;
    size_t n;
} field;

/* Quote at most 40 bytes of a field in messages (the bytes are printable:
 * the line was checked before it was split). */
#define Q(f) (int)((f).n > 40 ? 40 : (f).n), (f).s

/* ---- numbers ---- */

static int is_digit(char c) { return c >= '0' && c <= '9'; }

/* Case-insensitive equality of a field with a lowercase word. */
static int field_is(field f, const char *w)
{
    size_t n = strlen(w);
    if (f.n != n)
        return 0;
    for (size_t i = 0; i < n; i++) {
        char c = f.s[i];
        if (c >= 'A' && c <= 'Z')
            c = (char)(c - 'A' + 'a');
        if (c != w[i])
            return 0;
    }
    return 1;
}

/* The non-finite spellings strtod and printf use, with an optional sign:
 * named separately so the message says "non-finite", not "not a number". */
static int is_nonfinite_text(field f)
{
    if (f.n > 0 && (f.s[0] == '-' || f.s[0] == '+')) {
        f.s++;
        f.n--;
    }
    return field_is(f, "nan") || field_is(f, "inf") || field_is(f, "infinity");
}

/* The grammar -?D+(.D+)?([eE][+-]?D+)? : what %.17g (and Python's repr)
 * writes for a finite double, and nothing strtod would read differently. */
static int number_grammar(field f)
{
    size_t i = 0, n = f.n;
    const char *s = f.s;
    if (i < n && s[i] == '-')
        i++;
    size_t d0 = i;
    while (i < n && is_digit(s[i]))
        i++;
    if (i == d0)
        return 0;
    if (i < n && s[i] == '.') {
        i++;
        size_t d1 = i;
        while (i < n && is_digit(s[i]))
            i++;
        if (i == d1)
            return 0;
    }
    if (i < n && (s[i] == 'e' || s[i] == 'E')) {
        i++;
        if (i < n && (s[i] == '+' || s[i] == '-'))
            i++;
        size_t d2 = i;
        while (i < n && is_digit(s[i]))
            i++;
        if (i == d2)
            return 0;
    }
    return i == n;
}

/* A numeric field: its name in messages and its range, written once for
 * the parser and the encoder. */
typedef struct num_field {
    const char *name;
    double lo, hi; /* the range: [lo, hi], or (lo, hi] when lo_open */
    int lo_open;
    int optional; /* `-` (NaN) allowed */
} num_field;

static const num_field F_PERIOD = {"period", 0, FES_PROTO_PERIOD_MAX_MS, 1, 0};
static const num_field F_LIMIT = {"current limit", 0, FES_PROTO_CURRENT_MAX_MA, 1, 0};
static const num_field F_VPM = {"volts per mA", 0, FES_PROTO_VPM_MAX, 1, 1};
static const num_field F_SPEED = {"speed", 0, FES_PROTO_SPEED_MAX, 1, 0};
static const num_field F_RATE = {"sample rate", 0, FES_PROTO_RATE_MAX_HZ, 1, 0};
static const num_field F_TIME = {"time", 0, FES_PROTO_T_MAX_MS, 0, 0};
static const num_field F_FORCE = {"force", -FES_PROTO_FORCE_MAX_N, FES_PROTO_FORCE_MAX_N, 0, 0};
static const num_field F_ANGLE = {"angle", -FES_PROTO_ANGLE_MAX_DEG, FES_PROTO_ANGLE_MAX_DEG, 0,
                                  0};
static const num_field F_CURRENT = {"current", 0, FES_PROTO_CURRENT_MAX_MA, 0, 0};
static const num_field F_VOLTAGE = {"voltage", 0, FES_PROTO_VOLTAGE_MAX_V, 0, 1};

static int in_range(const num_field *d, double v)
{
    if (isnan(v))
        return d->optional;
    return isfinite(v) && (d->lo_open ? v > d->lo : v >= d->lo) && v <= d->hi;
}

/* Field idx as the number d describes (NaN for an optional `-`). */
static int get_num(field f, unsigned idx, const num_field *d, double *out, fes_proto_error *err)
{
    if (d->optional && f.n == 1 && f.s[0] == '-') {
        *out = FES_NAN;
        return FES_OK;
    }
    if (is_nonfinite_text(f))
        return fail(err, FES_PROTO_NONFINITE, idx, "%s '%.*s' is not finite", d->name, Q(f));
    if (f.n > FES_PROTO_NUMBER_MAX)
        return fail(err, FES_PROTO_TOO_LONG, idx, "%s '%.*s...' is longer than %u characters",
                    d->name, Q(f), FES_PROTO_NUMBER_MAX);
    if (!number_grammar(f))
        return fail(err, FES_PROTO_NUMBER, idx, "%s '%.*s' is not a number", d->name, Q(f));
    char buf[FES_PROTO_NUMBER_MAX + 1];
    memcpy(buf, f.s, f.n);
    buf[f.n] = '\0';
    double v = strtod(buf, NULL);
    /* Underflow (1e-400) reads as a tiny or zero value, which is what it
     * means; overflow reads as inf and is refused. */
    if (!isfinite(v))
        return fail(err, FES_PROTO_RANGE, idx, "%s '%.*s' overflows a double", d->name, Q(f));
    if (!in_range(d, v))
        return fail(err, FES_PROTO_RANGE, idx, "%s %.*s is outside %s%g, %g]", d->name, Q(f),
                    d->lo_open ? "(" : "[", d->lo, d->hi);
    *out = v;
    return FES_OK;
}

/* An unsigned integer in [0, hi]: decimal digits only. */
static int get_uint(field f, unsigned idx, const char *name, uint64_t hi, uint64_t *out,
                    fes_proto_error *err)
{
    if (f.n > 20)
        return fail(err, FES_PROTO_TOO_LONG, idx, "%s '%.*s...' is longer than 20 digits", name,
                    Q(f));
    uint64_t v = 0;
    for (size_t i = 0; i < f.n; i++) {
        if (!is_digit(f.s[i]))
            return fail(err, FES_PROTO_NUMBER, idx, "%s '%.*s' is not a non-negative integer", name,
                        Q(f));
        unsigned d = (unsigned)(f.s[i] - '0');
        if (v > (UINT64_MAX - d) / 10)
            return fail(err, FES_PROTO_RANGE, idx, "%s %.*s overflows", name, Q(f));
        v = v * 10 + d;
    }
    if (v > hi)
        return fail(err, FES_PROTO_RANGE, idx, "%s %.*s is above %llu", name, Q(f),
                    (unsigned long long)hi);
    *out = v;
    return FES_OK;
}

/* A width [us] of the width extension: a whole number, decimal digits only
 * (what a stimulator takes), in [0, FES_PROTO_WIDTH_MAX_US]. */
static int get_width(field f, unsigned idx, const char *name, double *out, fes_proto_error *err)
{
    for (size_t i = 0; i < f.n; i++)
        if (!is_digit(f.s[i]))
            return fail(err, is_nonfinite_text(f) ? FES_PROTO_NONFINITE : FES_PROTO_NUMBER, idx,
                        "%s '%.*s' is not a whole number of us (digits only)", name, Q(f));
    uint64_t v;
    int rc = get_uint(f, idx, name, FES_PROTO_WIDTH_MAX_US, &v, err);
    if (rc < 0)
        return rc;
    *out = (double)v;
    return FES_OK;
}

/* The width limits of config and ready (fields idx, idx + 1): 0 < min <= max. */
static int get_width_limits(const field *f, unsigned idx, double *lo, double *hi,
                            fes_proto_error *err)
{
    int rc;
    if ((rc = get_width(f[0], idx, "width limit", lo, err)) < 0 ||
        (rc = get_width(f[1], idx + 1, "width limit", hi, err)) < 0)
        return rc;
    if (!(*lo >= 1))
        return fail(err, FES_PROTO_RANGE, idx,
                    "width limit 0 us: a pulse that fires has a width of at least 1 us");
    if (!(*lo <= *hi))
        return fail(err, FES_PROTO_RANGE, idx + 1, "width limits %.0f to %.0f us: min above max",
                    *lo, *hi);
    return FES_OK;
}

/* ---- words ---- */

static int token_char(char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || is_digit(c) || c == '.' ||
           c == '_' || c == '~' || c == '+' || c == '/' || c == '=' || c == ':' || c == '-';
}

static int word_char(char c)
{
    return (c >= 'a' && c <= 'z') || is_digit(c) || c == '_' || c == '-';
}

/* A stop reason or an error code: 1..FES_PROTO_WORD_MAX of [a-z0-9_-]. */
static int get_word(field f, unsigned idx, const char *name, char *dst, fes_proto_error *err)
{
    if (f.n > FES_PROTO_WORD_MAX)
        return fail(err, FES_PROTO_TOO_LONG, idx, "%s '%.*s...' is longer than %u characters", name,
                    Q(f), FES_PROTO_WORD_MAX);
    for (size_t i = 0; i < f.n; i++)
        if (!word_char(f.s[i]))
            return fail(err, FES_PROTO_VALUE, idx, "%s '%.*s' has a character outside a-z 0-9 _ -",
                        name, Q(f));
    memset(dst, 0, FES_PROTO_WORD_MAX + 1);
    memcpy(dst, f.s, f.n);
    return FES_OK;
}

static int token_valid(const char *s, size_t n)
{
    if (n < FES_PROTO_TOKEN_MIN || n > FES_PROTO_TOKEN_MAX)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (!token_char(s[i]))
            return 0;
    return 1;
}

int fes_proto_token_set(char dst[FES_PROTO_TOKEN_MAX + 1], const char *src)
{
    memset(dst, 0, FES_PROTO_TOKEN_MAX + 1);
    size_t n = strnlen(src, FES_PROTO_TOKEN_MAX + 1);
    if (!token_valid(src, n))
        return FES_FAIL(FES_EINVAL);
    memcpy(dst, src, n);
    return FES_OK;
}

int fes_proto_token_equal(const char a[FES_PROTO_TOKEN_MAX + 1],
                          const char b[FES_PROTO_TOKEN_MAX + 1])
{
    /* Every byte of both buffers, no early exit: the time does not depend
     * on the first difference (the buffers are zero-padded, so the padding
     * compares equal and a shorter token differs at its end). */
    unsigned char diff = 0;
    for (size_t i = 0; i < FES_PROTO_TOKEN_MAX + 1; i++)
        diff |= (unsigned char)(a[i] ^ b[i]);
    return diff == 0;
}

/* ---- the line ---- */

/* Split into fields at single spaces; check the bytes on the way. */
static int split(const char *line, size_t len, field *f, size_t *nf, fes_proto_error *err)
{
    if (len == 0)
        return fail(err, FES_PROTO_EMPTY, 0, "empty line");
    if (len >= FES_PROTO_LINE_MAX)
        return fail(err, FES_PROTO_TOO_LONG, 0,
                    "line of %zu bytes: the limit is %u with its "
                    "newline",
                    len, FES_PROTO_LINE_MAX);
    size_t n = 0, start = 0;
    for (size_t i = 0; i <= len; i++) {
        unsigned char c = i < len ? (unsigned char)line[i] : ' ';
        if (c == ' ') {
            if (i == start)
                return fail(err, FES_PROTO_SPACING, (unsigned)n + 1,
                            i == 0     ? "line starts with a space"
                            : i == len ? "line ends with a space"
                                       : "two spaces in a row (an empty field)");
            /* Past MAX_FIELDS only the count matters: keep counting. */
            if (n < MAX_FIELDS + 1) {
                f[n].s = line + start;
                f[n].n = i - start;
            }
            n++;
            start = i + 1;
        } else if (c < 0x21 || c > 0x7e) {
            return fail(err, FES_PROTO_BAD_BYTE, (unsigned)n + 1,
                        "byte 0x%02x at column %zu is not printable ASCII", c, i + 1);
        }
    }
    *nf = n;
    return FES_OK;
}

/* The field count of each kind, the type included (error: at least 2),
 * and the count with the width extension (0: none). */
static const size_t n_fields[] = {0, 4, 5, 3, 1, 4, 6, 2, 2, 4};
static const size_t n_fields_w[] = {0, 0, 7, 5, 0, 0, 7, 0, 0, 0};

/* config and ready may end in the angle extension's word: one field more
 * than without it (widths add two, so the counts never collide). */
static int angle_count(int kind, size_t nf)
{
    return (kind == FES_PROTO_CONFIG || kind == FES_PROTO_READY) &&
           (nf == n_fields[kind] + 1 || nf == n_fields_w[kind] + 1);
}

int fes_proto_parse(const char *line, size_t len, fes_proto_msg *m, fes_proto_error *err)
{
    field f[MAX_FIELDS + 1];
    size_t nf = 0;
    int rc = split(line, len, f, &nf, err);
    if (rc < 0)
        return rc;
    int kind = 0;
    for (int k = FES_PROTO_HELLO; k <= KIND_LAST; k++)
        if (f[0].n == strlen(kind_names[k]) && memcmp(f[0].s, kind_names[k], f[0].n) == 0)
            kind = k;
    if (!kind)
        return fail(err, FES_PROTO_UNKNOWN, 1, "unknown message '%.*s'", Q(f[0]));
    /* The angle extension's word may end config and ready; a last field
     * that is not the word leaves the count to say what is wrong. */
    int angle = 0;
    if (angle_count(kind, nf) && f[nf - 1].n == strlen(ANGLE_WORD) &&
        memcmp(f[nf - 1].s, ANGLE_WORD, f[nf - 1].n) == 0) {
        angle = 1;
        nf--;
    }
    size_t want = n_fields[kind], want_w = n_fields_w[kind];
    int widths = want_w && nf == want_w;
    if (nf < want)
        return fail(err, FES_PROTO_MISSING, (unsigned)nf + 1, "%s needs %zu fields, got %zu",
                    kind_names[kind], want - 1, nf - 1);
    if (want_w && nf != want && !widths)
        return fail(err, nf < want_w ? FES_PROTO_MISSING : FES_PROTO_EXTRA,
                    (unsigned)(nf < want_w ? nf : want_w) + 1,
                    "%s has %zu fields, expected %zu (or %zu with widths; one more with "
                    "'" ANGLE_WORD "')",
                    kind_names[kind], nf - 1, want - 1, want_w - 1);
    if (nf > want && kind != FES_PROTO_ERROR && !widths)
        return fail(err, FES_PROTO_EXTRA, (unsigned)want + 1, "%s has %zu fields, expected %zu",
                    kind_names[kind], nf - 1, want - 1);
    memset(m, 0, sizeof *m);
    m->kind = (fes_proto_kind)kind;
    switch (kind) {
    case FES_PROTO_HELLO: {
        uint64_t v;
        if ((rc = get_uint(f[1], 2, "version", 999999, &v, err)) < 0)
            return rc;
        m->u.hello.version = (unsigned long)v;
        if (f[2].n == 10 && memcmp(f[2].s, "controller", 10) == 0)
            m->u.hello.role = FES_PROTO_CONTROLLER;
        else if (f[2].n == 5 && memcmp(f[2].s, "plant", 5) == 0)
            m->u.hello.role = FES_PROTO_PLANT;
        else
            return fail(err, FES_PROTO_VALUE, 3, "role '%.*s' is not controller or plant", Q(f[2]));
        if (f[3].n == 1 && f[3].s[0] == '-')
            break; /* no token: the buffer stays zero */
        if (!token_valid(f[3].s, f[3].n))
            return fail(err, FES_PROTO_TOKEN, 4,
                        "token of %zu characters: it must have %u to %u of A-Z a-z 0-9 . _ ~ "
                        "+ / = : - (or be '-')",
                        f[3].n, FES_PROTO_TOKEN_MIN, FES_PROTO_TOKEN_MAX);
        memcpy(m->u.hello.token, f[3].s, f[3].n);
        break;
    }
    case FES_PROTO_CONFIG:
        if ((rc = get_num(f[1], 2, &F_PERIOD, &m->u.config.period_ms, err)) < 0 ||
            (rc = get_num(f[2], 3, &F_LIMIT, &m->u.config.i_max_ma, err)) < 0 ||
            (rc = get_num(f[3], 4, &F_VPM, &m->u.config.volts_per_ma, err)) < 0 ||
            (rc = get_num(f[4], 5, &F_SPEED, &m->u.config.speed, err)) < 0 ||
            (widths && (rc = get_width_limits(f + 5, 6, &m->u.config.width_min_us,
                                              &m->u.config.width_max_us, err)) < 0))
            return rc;
        m->u.config.angle = angle;
        break;
    case FES_PROTO_READY:
        if ((rc = get_num(f[1], 2, &F_RATE, &m->u.ready.rate_hz, err)) < 0 ||
            (rc = get_num(f[2], 3, &F_LIMIT, &m->u.ready.i_max_ma, err)) < 0 ||
            (widths && (rc = get_width_limits(f + 3, 4, &m->u.ready.width_min_us,
                                              &m->u.ready.width_max_us, err)) < 0))
            return rc;
        m->u.ready.angle = angle;
        break;
    case FES_PROTO_START: break;
    case FES_PROTO_FORCE:
        if ((rc = get_num(f[1], 2, &F_TIME, &m->u.force.t_ms, err)) < 0 ||
            (rc = get_num(f[2], 3, &F_FORCE, &m->u.force.force_n, err)) < 0 ||
            (rc = get_uint(f[3], 4, "sequence number", FES_PROTO_SEQ_MAX, &m->u.force.seq, err)) <
                0)
            return rc;
        break;
    case FES_PROTO_ANGLE:
        if ((rc = get_num(f[1], 2, &F_TIME, &m->u.angle.t_ms, err)) < 0 ||
            (rc = get_num(f[2], 3, &F_ANGLE, &m->u.angle.theta_deg, err)) < 0 ||
            (rc = get_uint(f[3], 4, "sequence number", FES_PROTO_SEQ_MAX, &m->u.angle.seq, err)) <
                0)
            return rc;
        break;
    case FES_PROTO_PULSE: {
        if ((rc = get_uint(f[1], 2, "pulse number", FES_PROTO_SEQ_MAX, &m->u.pulse.k, err)) < 0 ||
            (rc = get_num(f[2], 3, &F_TIME, &m->u.pulse.t_ms, err)) < 0 ||
            (rc = get_num(f[3], 4, &F_CURRENT, &m->u.pulse.current_ma, err)) < 0 ||
            (rc = get_num(f[4], 5, &F_VOLTAGE, &m->u.pulse.voltage_v, err)) < 0)
            return rc;
        if (f[5].n != 1 || (f[5].s[0] != '0' && f[5].s[0] != '1'))
            return fail(err, FES_PROTO_VALUE, 6, "trigger '%.*s' is not 0 or 1", Q(f[5]));
        m->u.pulse.trigger = f[5].s[0] == '1';
        /* A command that does not fire exists to set zero current: one that
         * names a current would mean something the device cannot do. */
        if (!m->u.pulse.trigger && (m->u.pulse.current_ma != 0 ||
                                    !(isnan(m->u.pulse.voltage_v) || m->u.pulse.voltage_v == 0)))
            return fail(err, FES_PROTO_VALUE, 4,
                        "a command with trigger 0 must have zero current and voltage");
        if (widths) {
            double w = 0;
            if ((rc = get_width(f[6], 7, "width", &w, err)) < 0)
                return rc;
            /* Width 0 is the zero command's, and only its: a pulse of no
             * width that fires is a broken controller or a damaged line. */
            if (!m->u.pulse.trigger && w != 0)
                return fail(err, FES_PROTO_VALUE, 7, "a command with trigger 0 must have width 0");
            if (m->u.pulse.trigger && w == 0)
                return fail(err, FES_PROTO_RANGE, 7,
                            "width 0 us: a pulse that fires has a width of at least 1 us");
            m->u.pulse.width_us = w; /* the zero command's 0: no width */
        }
        break;
    }
    case FES_PROTO_STOP:
        if ((rc = get_word(f[1], 2, "reason", m->u.stop.reason, err)) < 0)
            return rc;
        break;
    case FES_PROTO_ERROR: {
        if ((rc = get_word(f[1], 2, "error code", m->u.error.code, err)) < 0)
            return rc;
        /* The text is the rest of the line: free words, already checked to
         * be printable and singly spaced. */
        size_t off = (size_t)(f[1].s + f[1].n - line);
        if (off < len)
            memcpy(m->u.error.text, line + off + 1, len - off - 1);
        break;
    }
    default: break;
    }
    return FES_OK;
}

/* ---- encoding ---- */

/* A message the encoder will not write. */
static int bad(fes_proto_error *err, unsigned idx, const char *fmt, ...) FES_PRINTF(3, 4);

static int bad(fes_proto_error *err, unsigned idx, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vnote(err, FES_PROTO_VALUE, idx, fmt, ap);
    va_end(ap);
    return FES_FAIL(FES_EINVAL);
}

/* Append field idx, the number v that d describes, as "%.17g" (or "-" for
 * an optional NaN) to the line being built in tmp[0..*n); refuse a value
 * the parser would refuse. */
static int put_num(char *tmp, size_t cap, size_t *n, unsigned idx, const num_field *d, double v,
                   fes_proto_error *err)
{
    if (!in_range(d, v))
        return bad(err, idx, "%s %g is outside %s%g, %g]%s", d->name, v, d->lo_open ? "(" : "[",
                   d->lo, d->hi, d->optional ? " (NaN for none)" : "");
    int w =
        isnan(v) ? snprintf(tmp + *n, cap - *n, " -") : snprintf(tmp + *n, cap - *n, " %.17g", v);
    if (w > 0)
        *n += (size_t)w;
    return FES_OK;
}

/* Append the width v [us] (field idx) as digits; refuse what get_width
 * would. */
static int put_width(char *tmp, size_t cap, size_t *n, unsigned idx, double v,
                     fes_proto_error *err)
{
    if (!(v >= 0 && v <= FES_PROTO_WIDTH_MAX_US && v == floor(v)))
        return bad(err, idx, "width %g us is not a whole number in [0, %u]", v,
                   FES_PROTO_WIDTH_MAX_US);
    int w = snprintf(tmp + *n, cap - *n, " %.0f", v);
    if (w > 0)
        *n += (size_t)w;
    return FES_OK;
}

/* The width limits of config and ready: both 0 (left out) or both whole,
 * 0 < lo <= hi. */
static int put_width_limits(char *tmp, size_t cap, size_t *n, unsigned idx, double lo, double hi,
                            fes_proto_error *err)
{
    if ((lo == 0 || isnan(lo)) && (hi == 0 || isnan(hi)))
        return FES_OK;
    if (!(lo >= 1 && lo <= hi))
        return bad(err, idx, "width limits %g to %g us: need both, 0 < min <= max (0, 0: none)",
                   lo, hi);
    int rc = put_width(tmp, cap, n, idx, lo, err);
    return rc < 0 ? rc : put_width(tmp, cap, n, idx + 1, hi, err);
}

/* The angle extension's word at the end of config and ready: 0 none, 1
 * the word; any other value is refused. */
static int put_angle_word(char *tmp, size_t cap, size_t *n, int angle, fes_proto_error *err)
{
    if (angle != 0 && angle != 1)
        return bad(err, 0, "angle %d is not 0 or 1", angle);
    if (angle) {
        int w = snprintf(tmp + *n, cap - *n, " " ANGLE_WORD);
        if (w > 0)
            *n += (size_t)w;
    }
    return FES_OK;
}

int fes_proto_format(const fes_proto_msg *m, char *buf, size_t cap, fes_proto_error *err)
{
    /* Built in a local buffer, so buf is untouched on error; every field is
     * bounded, so a line of any valid message fits. */
    char tmp[2 * FES_PROTO_LINE_MAX];
    size_t n = 0;
    const size_t tc = sizeof tmp;
    int rc;
    if (!(m->kind >= FES_PROTO_HELLO && m->kind <= KIND_LAST))
        return bad(err, 1, "unknown message kind %d", (int)m->kind);
    n = (size_t)snprintf(tmp, tc, "%s", kind_names[m->kind]);
    switch (m->kind) {
    case FES_PROTO_HELLO: {
        const char *tok = m->u.hello.token;
        size_t tl = strnlen(tok, FES_PROTO_TOKEN_MAX + 1);
        if (m->u.hello.role != FES_PROTO_CONTROLLER && m->u.hello.role != FES_PROTO_PLANT)
            return bad(err, 3, "role %d is not controller or plant", (int)m->u.hello.role);
        if (m->u.hello.version > 999999)
            return bad(err, 2, "version %lu is above 999999", m->u.hello.version);
        if (tl != 0 && !token_valid(tok, tl))
            return bad(err, 4, "the token is not 8 to 128 allowed characters");
        n += (size_t)snprintf(tmp + n, tc - n, " %lu %s %s", m->u.hello.version,
                              fes_proto_role_name((int)m->u.hello.role), tl ? tok : "-");
        break;
    }
    case FES_PROTO_CONFIG:
        if ((rc = put_num(tmp, tc, &n, 2, &F_PERIOD, m->u.config.period_ms, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 3, &F_LIMIT, m->u.config.i_max_ma, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 4, &F_VPM, m->u.config.volts_per_ma, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 5, &F_SPEED, m->u.config.speed, err)) < 0 ||
            (rc = put_width_limits(tmp, tc, &n, 6, m->u.config.width_min_us,
                                   m->u.config.width_max_us, err)) < 0 ||
            (rc = put_angle_word(tmp, tc, &n, m->u.config.angle, err)) < 0)
            return rc;
        break;
    case FES_PROTO_READY:
        if ((rc = put_num(tmp, tc, &n, 2, &F_RATE, m->u.ready.rate_hz, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 3, &F_LIMIT, m->u.ready.i_max_ma, err)) < 0 ||
            (rc = put_width_limits(tmp, tc, &n, 4, m->u.ready.width_min_us,
                                   m->u.ready.width_max_us, err)) < 0 ||
            (rc = put_angle_word(tmp, tc, &n, m->u.ready.angle, err)) < 0)
            return rc;
        break;
    case FES_PROTO_START: break;
    case FES_PROTO_FORCE:
        if (m->u.force.seq > FES_PROTO_SEQ_MAX)
            return bad(err, 4, "sequence number above 2^53");
        if ((rc = put_num(tmp, tc, &n, 2, &F_TIME, m->u.force.t_ms, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 3, &F_FORCE, m->u.force.force_n, err)) < 0)
            return rc;
        n += (size_t)snprintf(tmp + n, tc - n, " %llu", (unsigned long long)m->u.force.seq);
        break;
    case FES_PROTO_ANGLE:
        if (m->u.angle.seq > FES_PROTO_SEQ_MAX)
            return bad(err, 4, "sequence number above 2^53");
        if ((rc = put_num(tmp, tc, &n, 2, &F_TIME, m->u.angle.t_ms, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 3, &F_ANGLE, m->u.angle.theta_deg, err)) < 0)
            return rc;
        n += (size_t)snprintf(tmp + n, tc - n, " %llu", (unsigned long long)m->u.angle.seq);
        break;
    case FES_PROTO_PULSE: {
        const double i = m->u.pulse.current_ma, v = m->u.pulse.voltage_v;
        /* 0 or NaN: no width (the zero command never carries one) */
        const double w = isnan(m->u.pulse.width_us) ? 0.0 : m->u.pulse.width_us;
        if (m->u.pulse.k > FES_PROTO_SEQ_MAX)
            return bad(err, 2, "pulse number above 2^53");
        if (m->u.pulse.trigger != 0 && m->u.pulse.trigger != 1)
            return bad(err, 6, "trigger %d is not 0 or 1", m->u.pulse.trigger);
        if (!m->u.pulse.trigger && (i != 0 || !(isnan(v) || v == 0)))
            return bad(err, 4, "a command with trigger 0 must have zero current and voltage");
        if (!m->u.pulse.trigger && w != 0)
            return bad(err, 7, "a command with trigger 0 has no width (0), not %g us", w);
        n += (size_t)snprintf(tmp + n, tc - n, " %llu", (unsigned long long)m->u.pulse.k);
        if ((rc = put_num(tmp, tc, &n, 3, &F_TIME, m->u.pulse.t_ms, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 4, &F_CURRENT, i, err)) < 0 ||
            (rc = put_num(tmp, tc, &n, 5, &F_VOLTAGE, v, err)) < 0)
            return rc;
        n += (size_t)snprintf(tmp + n, tc - n, " %d", m->u.pulse.trigger);
        if (w != 0 && (rc = put_width(tmp, tc, &n, 7, w, err)) < 0)
            return rc;
        break;
    }
    case FES_PROTO_STOP:
    case FES_PROTO_ERROR: {
        const char *w = m->kind == FES_PROTO_STOP ? m->u.stop.reason : m->u.error.code;
        size_t wl = strnlen(w, FES_PROTO_WORD_MAX + 1);
        if (wl == 0 || wl > FES_PROTO_WORD_MAX)
            return bad(err, 2, "the word must have 1 to %u characters", FES_PROTO_WORD_MAX);
        for (size_t i = 0; i < wl; i++)
            if (!word_char(w[i]))
                return bad(err, 2, "'%s' has a character outside a-z 0-9 _ -", w);
        n += (size_t)snprintf(tmp + n, tc - n, " %s", w);
        if (m->kind == FES_PROTO_ERROR) {
            /* Free text: made printable and singly spaced here, so that an
             * error message built from anything is still one valid line. */
            const char *t = m->u.error.text;
            size_t tl = strnlen(t, sizeof m->u.error.text);
            int space = 1; /* a space is due before the next word */
            /* A line holds FES_PROTO_LINE_MAX bytes with its newline, as
             * the parser reads it: at most FES_PROTO_LINE_MAX - 1 before it. */
            for (size_t i = 0; i < tl; i++) {
                unsigned char c = (unsigned char)t[i];
                if (c == ' ' || c < 0x21 || c > 0x7e) {
                    space = 1;
                    continue;
                }
                if (n + (space ? 2u : 1u) > FES_PROTO_LINE_MAX - 1)
                    break;
                if (space)
                    tmp[n++] = ' ';
                tmp[n++] = (char)c;
                space = 0;
            }
            tmp[n] = '\0';
        }
        break;
    }
    default: break;
    }
    if (n + 1 > FES_PROTO_LINE_MAX)
        return bad(err, 0, "the line would be %zu bytes: the limit is %u", n + 1,
                   FES_PROTO_LINE_MAX);
    if (n + 2 > cap)
        return FES_FAIL(FES_ERANGE);
    memcpy(buf, tmp, n);
    buf[n] = '\n';
    buf[n + 1] = '\0';
    return (int)(n + 1);
}

/* ---- framing ---- */

void fes_proto_framer_init(fes_proto_framer *f)
{
    f->len = 0;
    f->skipping = 0;
}

int fes_proto_framer_feed(fes_proto_framer *f, const char *data, size_t n, size_t *used,
                          const char **line, size_t *len, fes_proto_error *err)
{
    size_t i = 0;
    while (i < n) {
        char c = data[i++];
        if (f->skipping) {
            if (c == '\n')
                f->skipping = 0;
            continue;
        }
        if (c == '\n') {
            size_t l = f->len;
            if (l > 0 && f->buf[l - 1] == '\r')
                l--;
            f->len = 0;
            *used = i;
            *line = f->buf;
            *len = l;
            return 1;
        }
        /* LINE_MAX counts the newline, so a line may hold LINE_MAX - 1
         * bytes before it. */
        if (f->len + 1 >= FES_PROTO_LINE_MAX) {
            f->len = 0;
            f->skipping = 1;
            *used = i;
            return fail(err, FES_PROTO_TOO_LONG, 0, "line longer than %u bytes (with its newline)",
                        FES_PROTO_LINE_MAX);
        }
        f->buf[f->len++] = c;
    }
    *used = i;
    return 0;
}

/* ---- order ---- */

void fes_proto_order_init(fes_proto_order *o)
{
    o->any = 0;
    o->last = 0;
    o->last_t_ms = 0.0;
}

int fes_proto_order_check(fes_proto_order *o, uint64_t seq, double t_ms, int strict_time,
                          fes_proto_error *err)
{
    if (o->any && seq == o->last)
        return FES_PROTO_DUPLICATE;
    if (o->any && seq < o->last)
        return FES_PROTO_OLD;
    if (o->any && (strict_time ? !(t_ms > o->last_t_ms) : !(t_ms >= o->last_t_ms)))
        return fail(err, FES_PROTO_RANGE, 2,
                    "number %llu at %.17g ms is newer than %llu but its time is %s %.17g ms",
                    (unsigned long long)seq, t_ms, (unsigned long long)o->last,
                    strict_time ? "not after" : "before", o->last_t_ms);
    o->any = 1;
    o->last = seq;
    o->last_t_ms = t_ms;
    return FES_PROTO_FRESH;
}

/* ---- hello ---- */

int fes_proto_check_hello(const fes_proto_msg *m, fes_proto_role peer,
                          const char token[FES_PROTO_TOKEN_MAX + 1], fes_proto_error *err)
{
    const char *why = NULL;
    fes_proto_why code = FES_PROTO_VALUE;
    if (m->kind != FES_PROTO_HELLO)
        why = "the first line must be hello";
    else if (m->u.hello.version != FES_PROTO_VERSION)
        why = "unsupported protocol version";
    else if (m->u.hello.role != peer)
        why = peer == FES_PROTO_CONTROLLER ? "expected a controller" : "expected a plant";
    /* Last, so a refusal for the version or role does not depend on the
     * token; the comparison itself takes the same time whatever it finds. */
    else if (!fes_proto_token_equal(m->u.hello.token, token)) {
        why = "wrong token";
        code = FES_PROTO_TOKEN;
    }
    if (!why)
        return FES_OK;
    if (err) {
        err->why = code;
        err->field = code == FES_PROTO_TOKEN                   ? 4
                     : m->kind != FES_PROTO_HELLO              ? 1
                     : m->u.hello.version != FES_PROTO_VERSION ? 2
                                                               : 3;
        if (m->kind == FES_PROTO_HELLO && m->u.hello.version != FES_PROTO_VERSION)
            snprintf(err->msg, sizeof err->msg, "%s %lu (this side speaks %u)", why,
                     m->u.hello.version, FES_PROTO_VERSION);
        else
            snprintf(err->msg, sizeof err->msg, "%s", why);
    }
    return FES_FAIL(FES_EINVAL);
}
