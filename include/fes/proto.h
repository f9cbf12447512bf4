/*
 * fes/proto.h - the line protocol between a real-time controller (`fes run`)
 * and a muscle or the device that drives one (`fes plant`, a DAQ bridge):
 * messages, their text form, parsing with every error named, encoding, line
 * framing, the ordering rules for force samples and pulse commands, and the
 * session token.
 *
 * docs/protocol.md is the specification (version FES_PROTO_VERSION); this
 * header is its reference implementation. In short, one message per line,
 * fields separated by one space:
 *
 *     hello VERSION ROLE TOKEN                       both, first line
 *     config PERIOD_MS I_MAX_MA VOLTS_PER_MA SPEED [W_MIN_US W_MAX_US] [angle]
 *                                                    controller -> plant
 *     ready RATE_HZ I_MAX_MA [W_MIN_US W_MAX_US] [angle]
 *                                                    plant -> controller
 *     start                                          controller -> plant
 *     force T_MS FORCE_N SEQ                         plant -> controller
 *     angle T_MS THETA_DEG SEQ                       plant -> controller
 *     pulse K T_MS CURRENT_MA VOLTAGE_V TRIGGER [WIDTH_US]
 *                                                    controller -> plant
 *     stop REASON                                    both: zero current, end
 *     error CODE [TEXT]                              both: a fault, end
 *
 * The bracketed fields are the width extension (docs/protocol.md section
 * 3a): a controller that sets each pulse's width names its width limits in
 * the config, the plant answers with its own in the ready, and every pulse
 * of that session carries its width; without them, the session is the
 * original one, byte for byte. The trailing word `angle` is the angle
 * extension (section 3b): a controller that controls a knee's angle asks
 * for it in the config, the plant agrees in the ready, and only then do
 * `angle` lines come, beside the force lines, with their own numbers.
 *
 * No I/O and no allocation anywhere in this module: a parser takes a buffer
 * and fills a caller's struct, so it can run on a bridge's microcontroller
 * and be fuzzed in isolation. Numbers are read with strtod, so the process
 * must use the "C" numeric locale (the fes command never calls setlocale).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PROTO_H
#define FES_PROTO_H

#include "fes/limits.h"
#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The protocol version this library speaks (the second field of hello). */
#define FES_PROTO_VERSION 1u
/** Longest line [bytes], the newline included. */
#define FES_PROTO_LINE_MAX 256u
/** Session token length [chars]: at least MIN, at most MAX. */
#define FES_PROTO_TOKEN_MIN 8u
#define FES_PROTO_TOKEN_MAX 128u
/** Longest word of a stop reason or an error code [chars]. */
#define FES_PROTO_WORD_MAX 32u
/** Longest field holding a number [chars] (longer is "too long", not parsed). */
#define FES_PROTO_NUMBER_MAX 32u

/* Ranges of the fields (docs/protocol.md section 3). A value outside is an
 * error, never clamped: a number that far off is a broken peer. */
#define FES_PROTO_T_MAX_MS FES_LIMIT_PROTO_T_MAX_MS               /* plant time: 0 <= t <= 1e9 ms (11.6 days) */
#define FES_PROTO_FORCE_MAX_N FES_LIMIT_PROTO_FORCE_MAX_N            /* |force| <= 1e6 N */
#define FES_PROTO_CURRENT_MAX_MA FES_LIMIT_PROTO_CURRENT_MAX_MA         /* 0 <= current <= 1e4 mA */
#define FES_PROTO_VOLTAGE_MAX_V FES_LIMIT_PROTO_VOLTAGE_MAX_V          /* 0 <= voltage <= 1e4 V */
#define FES_PROTO_PERIOD_MAX_MS FES_LIMIT_PERIOD_MAX_MS          /* 0 < period <= 1e6 ms */
#define FES_PROTO_VPM_MAX FES_LIMIT_PROTO_VPM_MAX                /* 0 < volts per mA <= 1e3 */
#define FES_PROTO_SPEED_MAX FES_LIMIT_PROTO_SPEED_MAX              /* 0 < speed <= 1e3 */
#define FES_PROTO_RATE_MAX_HZ FES_LIMIT_PROTO_RATE_MAX_HZ            /* 0 < sample rate <= 1e6 Hz */
#define FES_PROTO_SEQ_MAX 9007199254740992ull /* 2^53: exact in a double */
#define FES_PROTO_WIDTH_MAX_US FES_LIMIT_PROTO_WIDTH_MAX_US        /* widths: whole us, <= 1e4 us */
#define FES_PROTO_ANGLE_MAX_DEG FES_LIMIT_PROTO_ANGLE_MAX_DEG      /* |knee angle| <= 360 deg */

/** fes_proto_kind - the message types. */
typedef enum fes_proto_kind {
    FES_PROTO_HELLO = 1,
    FES_PROTO_CONFIG = 2,
    FES_PROTO_READY = 3,
    FES_PROTO_START = 4,
    FES_PROTO_FORCE = 5,
    FES_PROTO_PULSE = 6,
    FES_PROTO_STOP = 7,
    FES_PROTO_ERROR = 8,
    FES_PROTO_ANGLE = 9 /* the angle extension (docs/protocol.md section 3b) */
} fes_proto_kind;

/** fes_proto_role - who speaks (the third field of hello). */
typedef enum fes_proto_role { FES_PROTO_CONTROLLER = 1, FES_PROTO_PLANT = 2 } fes_proto_role;

/**
 * fes_proto_msg - one message. `kind` says which member of `u` is valid.
 * Optional numbers (VOLTS_PER_MA, VOLTAGE_V written `-`) are NaN when
 * absent. The widths of the width extension are whole numbers of us >= 1,
 * carried as doubles like the session's widths, and 0 when absent (the
 * fields left out of the line), so a zero-initialised message is one
 * without widths, as before the extension (and likewise without the angle).
 * Text fields are NUL-terminated and zero-padded to their size (so
 * tokens compare in constant time, fes_proto_token_equal).
 */
typedef struct fes_proto_msg {
    fes_proto_kind kind;
    union {
        struct {
            unsigned long version; /* any value parses; the handshake checks it */
            fes_proto_role role;
            char token[FES_PROTO_TOKEN_MAX + 1]; /* "" for `-` (no token) */
        } hello;
        struct {
            double period_ms;    /* [ms] pulse period T */
            double i_max_ma;     /* [mA] the controller's current limit */
            double volts_per_ma; /* [V/mA] analogue output; NaN: none */
            double speed;        /* [-] plant ms per wall ms (1: real time) */
            double width_min_us; /* [us] the controller's width limits: every
                                    pulse that fires carries a width in */
            double width_max_us; /* [min, max]; both 0: pulses carry none */
            int angle;           /* 1: the controller asks for the angle lines
                                    (the trailing word `angle`); 0: none */
        } config;
        struct {
            double rate_hz;      /* [Hz] force samples per second of plant time */
            double i_max_ma;     /* [mA] the device's own current limit */
            double width_min_us; /* [us] the device's own width limits, in */
            double width_max_us; /* answer to a config with widths (else 0) */
            int angle;           /* 1: the plant streams the angle (only in
                                    answer to a config that asked); 0: none */
        } ready;
        struct {
            double t_ms;    /* [ms] plant time of acquisition */
            double force_n; /* [N] */
            uint64_t seq;   /* sample number: +1 per sample, gaps are losses */
        } force;
        struct {
            double t_ms;      /* [ms] plant time of acquisition */
            double theta_deg; /* [deg] knee flexion, |theta| <= 360 */
            uint64_t seq;     /* the angle's own sample number, as force's */
        } angle;
        struct {
            uint64_t k;        /* pulse number, increasing */
            double t_ms;       /* [ms] plant time at which it fires */
            double current_ma; /* [mA] */
            double voltage_v;  /* [V] the analogue control voltage; NaN: none */
            int trigger;       /* 1: fire; 0: set zero current, do not fire */
            double width_us;   /* [us] the width of each phase, whole us >= 1;
                                  0: none (the plant's own; always for
                                  trigger 0); the encoder takes NaN as 0 */
        } pulse;
        struct {
            char reason[FES_PROTO_WORD_MAX + 1];
        } stop;
        struct {
            char code[FES_PROTO_WORD_MAX + 1];
            char text[FES_PROTO_LINE_MAX]; /* may be "" */
        } error;
    } u;
} fes_proto_msg;

/** fes_proto_why - what is wrong with a line (fes_proto_error.why). */
typedef enum fes_proto_why {
    FES_PROTO_OK = 0,
    FES_PROTO_EMPTY = 1,     /* an empty line */
    FES_PROTO_TOO_LONG = 2,  /* over FES_PROTO_LINE_MAX bytes, or a field over its limit */
    FES_PROTO_BAD_BYTE = 3,  /* a control character, a tab, DEL or a non-ASCII byte */
    FES_PROTO_SPACING = 4,   /* a leading, trailing or double space (an empty field) */
    FES_PROTO_UNKNOWN = 5,   /* not a message type of this version */
    FES_PROTO_MISSING = 6,   /* too few fields */
    FES_PROTO_EXTRA = 7,     /* too many fields */
    FES_PROTO_NUMBER = 8,    /* not a number (text, hex, a sign alone, "1.") */
    FES_PROTO_NONFINITE = 9, /* nan, inf or infinity, in any case */
    FES_PROTO_RANGE = 10,    /* a number outside its field's range, or overflowing */
    FES_PROTO_VALUE = 11,    /* not one of the words allowed (role, trigger, "-") */
    FES_PROTO_TOKEN = 12     /* a token of the wrong length or characters */
} fes_proto_why;

/** fes_proto_error - why a line was refused: the reason, the 1-based field
 *  (0: the line as a whole; 1: the message type) and a message naming the
 *  field and the value, in git style. */
typedef struct fes_proto_error {
    fes_proto_why why;
    unsigned field;
    char msg[160];
} fes_proto_error;

/* ---- Messages ---- */

/**
 * fes_proto_parse - parse one line (len bytes at line, without its newline;
 * a '\r' before the newline must already be stripped, as the framer does)
 * into *m. The whole grammar and every range is checked (docs/protocol.md):
 * a message that parses is valid to act on, but for its place in the
 * session (order, phase), which the caller checks.
 *
 * Returns FES_OK with *m filled, or FES_EPARSE with *err set (err may be
 * NULL) and *m unspecified. Does not allocate; O(len).
 */
FES_API int fes_proto_parse(const char *line, size_t len, fes_proto_msg *m, fes_proto_error *err);

/**
 * fes_proto_format - the text of *m, with its newline, into buf (cap bytes,
 * NUL-terminated). Numbers are written with 17 significant digits, so the
 * receiver parses back the same doubles. The encoder applies the parser's
 * rules: a field the parser would refuse (NaN where a number is due, a
 * value out of range, a bad token or word) is not written.
 *
 * Returns the length written (newline included, NUL excluded), FES_EINVAL
 * (a field is invalid; err says which, may be NULL) or FES_ERANGE (cap too
 * small; cap >= FES_PROTO_LINE_MAX + 1 always suffices). Does not allocate.
 */
FES_API int fes_proto_format(const fes_proto_msg *m, char *buf, size_t cap, fes_proto_error *err);

/** fes_proto_kind_name - the first word of a message kind ("force"), or "?". */
FES_API const char *fes_proto_kind_name(int kind);

/** fes_proto_role_name - "controller", "plant", or "?". */
FES_API const char *fes_proto_role_name(int role);

/* ---- Framing ---- */

/**
 * fes_proto_framer - splits a byte stream into lines of at most
 * FES_PROTO_LINE_MAX bytes (newline included). A value struct in caller
 * storage; fields read-only outside fes_proto_framer_*.
 */
typedef struct fes_proto_framer {
    char buf[FES_PROTO_LINE_MAX]; /* the line being assembled */
    size_t len;                   /* bytes in buf */
    int skipping;                 /* dropping the rest of an overlong line */
} fes_proto_framer;

/** fes_proto_framer_init - an empty framer. Does not allocate. */
FES_API void fes_proto_framer_init(fes_proto_framer *f);

/**
 * fes_proto_framer_feed - consume bytes of data[0..n) up to the end of the
 * next line. Sets *used to the bytes consumed; call again with the rest.
 *
 * Returns 1 when a line is complete: *line points to it (inside the framer;
 * valid until the next call) and *len is its length without the newline and
 * without one '\r' before it. Returns 0 when every byte was consumed and no
 * line is complete yet. Returns FES_EPARSE (err: FES_PROTO_TOO_LONG) when
 * the line in progress exceeds FES_PROTO_LINE_MAX bytes: it is refused at
 * once (the error does not wait for its newline), and the framer then drops
 * the bytes up to and including the next newline, so a caller that goes on
 * resumes at the following line. Does not allocate.
 */
FES_API int fes_proto_framer_feed(fes_proto_framer *f, const char *data, size_t n, size_t *used,
                                  const char **line, size_t *len, fes_proto_error *err);

/** fes_proto_framer_pending - bytes of an unfinished line (nonzero at the end
 *  of a stream means the peer stopped in the middle of a line). */
static inline size_t fes_proto_framer_pending(const fes_proto_framer *f)
{
    return f->skipping ? 1 : f->len;
}

/* ---- Order of samples and pulses ---- */

/** What fes_proto_order_check says about a numbered line. */
typedef enum fes_proto_order_result {
    FES_PROTO_FRESH = 0,     /* newer than any before: use it */
    FES_PROTO_DUPLICATE = 1, /* the same number as the newest: ignore it */
    FES_PROTO_OLD = 2        /* an older number (out of order): ignore it */
} fes_proto_order_result;

/**
 * fes_proto_order - the newest sequence number and time seen on one
 * stream (force samples by SEQ, pulse commands by K). Zero-initialise it
 * (or fes_proto_order_init) before the first line.
 */
typedef struct fes_proto_order {
    int any;          /* a line has been accepted */
    uint64_t last;    /* its number */
    double last_t_ms; /* [ms] its time */
} fes_proto_order;

/** fes_proto_order_init - nothing seen yet. */
FES_API void fes_proto_order_init(fes_proto_order *o);

/**
 * fes_proto_order_check - classify the line numbered seq with time t_ms.
 * A number above the newest is FES_PROTO_FRESH (and becomes the newest) if
 * its time is not earlier than the newest's (strictly later when
 * strict_time is nonzero); equal is FES_PROTO_DUPLICATE, lower
 * FES_PROTO_OLD: the state is then unchanged, whatever the line's other
 * fields say. A higher number with an earlier (or, strictly, equal) time
 * is a contradiction: returns FES_EPARSE with err set (FES_PROTO_RANGE,
 * field 2), the state unchanged. Does not allocate.
 */
FES_API int fes_proto_order_check(fes_proto_order *o, uint64_t seq, double t_ms, int strict_time,
                                  fes_proto_error *err);

/* ---- Session token ---- */

/**
 * fes_proto_token_set - validate src as a token (FES_PROTO_TOKEN_MIN to
 * FES_PROTO_TOKEN_MAX characters of A-Z a-z 0-9 . _ ~ + / = : -) and copy
 * it into dst, zero-padded to the whole buffer. Returns FES_OK, or
 * FES_EINVAL (dst then all zero: no token). Does not allocate.
 */
FES_API int fes_proto_token_set(char dst[FES_PROTO_TOKEN_MAX + 1], const char *src);

/**
 * fes_proto_token_equal - nonzero if the two zero-padded token buffers hold
 * the same token. Reads every byte of both whatever they hold, so the time
 * taken says nothing about where they differ. Two empty buffers (no token
 * on either side) are equal.
 */
FES_API int fes_proto_token_equal(const char a[FES_PROTO_TOKEN_MAX + 1],
                                  const char b[FES_PROTO_TOKEN_MAX + 1]);

/**
 * fes_proto_check_hello - may a session go on after the peer's hello m?
 * It must be a hello of version FES_PROTO_VERSION from the role `peer` with
 * the token `token` (zero-padded; all zero: no token expected). Returns
 * FES_OK, or FES_EINVAL with err->msg saying which (the version, the role,
 * or "wrong token" without echoing either token) and err->why
 * FES_PROTO_VALUE (kind, version, role) or FES_PROTO_TOKEN. Does not
 * allocate.
 */
FES_API int fes_proto_check_hello(const fes_proto_msg *m, fes_proto_role peer,
                                  const char token[FES_PROTO_TOKEN_MAX + 1], fes_proto_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_PROTO_H */
