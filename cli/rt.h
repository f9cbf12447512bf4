/*
 * rt.h - what `fes run` and `fes plant` share beneath the protocol: the
 * monotonic clock and absolute deadlines, signals, the link to the peer (a
 * TCP socket on loopback, a Unix socket, or stdin/stdout) with its options,
 * the session's opening (hello, token, refusing intruders), line I/O with
 * receipt times, and percentiles for the timing report.
 *
 * The protocol itself (messages, parsing, order, token comparison) is in
 * the library, fes/proto.h; this file does the I/O around it.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_RT_H
#define FES_CLI_RT_H

#include <stddef.h>
#include <stdint.h>
#include <sys/socket.h>

#include "cli.h"
#include "fes/proto.h"

/* ---- clocks and scheduling ---- */

/* CLOCK_MONOTONIC now [ns]: every deadline of both commands is on it. */
int64_t rt_now_ns(void);

/* rt_now_ns as a fes_clock's now_ns (fes/session.h); ctx unused. */
int64_t rt_clock_ns(void *ctx);

/* CLOCK_REALTIME now [ms since 1970], for logs read beside other logs. */
double rt_unix_ms(void);

/* Sleep until the absolute CLOCK_MONOTONIC instant t_ns (clock_nanosleep
 * with TIMER_ABSTIME, so a late wake-up never shifts later deadlines).
 * Returns 0 at the instant, -1 if a signal interrupted the sleep. */
int rt_sleep_until(int64_t t_ns);

/* Make wake-ups precise: a timer slack of 1 ns (Linux); with `realtime`,
 * also SCHED_FIFO and locked memory, with a warning when refused. */
void rt_tune(const char *cmd, int realtime);

/* ---- signals ---- */

/* SIGINT and SIGTERM set a flag and wake rt_wait (a self-pipe); SIGPIPE is
 * ignored so a lost peer is an error code, not a death. Returns 0 or -1. */
int rt_signals_install(void);

/* The number of the first SIGINT/SIGTERM caught, 0 if none. */
int rt_signal_caught(void);

/* ---- waiting for input ---- */

enum { RT_INPUT = 1, RT_INTRUDER = 2, RT_SIGNAL = 4, RT_SERIAL = 8 };

/* Wait until the absolute instant until_ns for input on fd, a connection on
 * lfd (-1: none) or a signal. A wait that times out ends exactly at until_ns
 * (ppoll, finished by rt_sleep_until). Returns the RT_* flags of what is
 * ready (0: the time came). */
int rt_wait(int fd, int lfd, int64_t until_ns);

/* rt_wait, and input (or a hang-up) on the stimulator's serial line sfd
 * (-1: none) as RT_SERIAL. */
int rt_wait_serial(int fd, int lfd, int sfd, int64_t until_ns);

/* rt_wait_serial with a second serial line sfd2 (-1: none; a force
 * sensor's), also RT_SERIAL. */
int rt_wait_lines(int fd, int lfd, int sfd, int sfd2, int64_t until_ns);

/* ---- the link: options ---- */

/* The long options of the link, to splice into a command's table. */
/* clang-format off */
#define RT_LINK_LONGOPTS                                                                     \
    {"listen", required_argument, NULL, 'L'}, {"connect", required_argument, NULL, 'C'},     \
    {"stdio", no_argument, NULL, 'O'}, {"token", required_argument, NULL, 'T'},              \
    {"token-file", required_argument, NULL, 'F'}, {"speed", required_argument, NULL, 'x'},   \
    {"ready-file", required_argument, NULL, 'Y'}, {"realtime", no_argument, NULL, 'Z'},     \
    {"wait", required_argument, NULL, 'B'}
/* clang-format on */

/* Help lines of the link options. */
extern const char rt_link_help[];

enum { RT_NONE = 0, RT_TCP = 1, RT_UNIX = 2, RT_STDIO = 3 };

typedef struct rt_link {
    const char *listen, *connect; /* ADDR:PORT or unix:PATH, as given */
    int stdio;
    const char *token_arg, *token_file;
    double speed;  /* plant ms per wall ms (default 1) */
    double wait_s; /* [s] give up opening a session after this; NaN: the default */
    const char *ready_file;
    int realtime;
    /* filled by rt_link_finish and rt_link_open */
    int kind;      /* RT_TCP, RT_UNIX or RT_STDIO */
    int listening; /* we listen (else we connect or use stdio) */
    struct sockaddr_storage addr;
    socklen_t addr_len;
    char where[160];                     /* the address in messages ("127.0.0.1:5000") */
    char token[FES_PROTO_TOKEN_MAX + 1]; /* zero-padded; all zero: none */
    int lfd;                             /* listening socket, or -1 */
    int unix_bound;                      /* remove the socket file at close */
    size_t refused;                      /* connections refused so far */
} rt_link;

void rt_link_init(rt_link *l);

/* Consume option c if it is a link option: 1 taken, -1 bad (message
 * printed), 0 not a link option. */
int rt_link_option(rt_link *l, const char *cmd, int c, const char *arg);

/* After the option loop: exactly one of --listen, --connect, --stdio; the
 * address parsed (loopback unless named otherwise, with a loud warning);
 * the token read (a socket needs one; a token file must be the user's own
 * and closed to group and others). Returns 0 or the exit code (2) after
 * one message. */
int rt_link_finish(rt_link *l, const char *cmd);

/* ---- the connection ---- */

typedef struct rt_conn {
    int rfd, wfd; /* one socket twice, or stdin and stdout; -1: closed */
    int owned;    /* close the fds at rt_conn_close */
    fes_proto_framer fr;
    char buf[4096]; /* bytes read, not yet framed: buf[pos..len) */
    size_t pos, len;
    int64_t t_read_ns;             /* when the bytes in buf arrived */
    int eof;                       /* the peer closed its side */
    int read_errno;                /* a failed read (ECONNRESET, ...), 0 if none */
    char last[FES_PROTO_LINE_MAX]; /* the last line framed, for messages */
} rt_conn;

void rt_conn_init(rt_conn *c, int rfd, int wfd, int owned);
void rt_conn_close(rt_conn *c);

/* The next buffered message: 1 (in *m), 0 (no whole line buffered; read
 * more), FES_EPARSE (a bad line; *e says why, c->last holds it). No I/O. */
int rt_conn_next(rt_conn *c, fes_proto_msg *m, fes_proto_error *e);

/* Read once from the peer if the buffer is used up and input is ready
 * (polled, never blocks). Returns 1 when bytes came, 0 when none, -1 at the
 * end of the stream or on a read error (c->eof / c->read_errno). */
int rt_conn_pump(rt_conn *c);

/* Send one message, waiting at most timeout_ms for room. 0, or -1 with
 * errno (EPIPE, ECONNRESET: the peer is gone; ETIMEDOUT: not reading). */
int rt_conn_send(rt_conn *c, const fes_proto_msg *m, int timeout_ms);

/* Receive the next message before the absolute instant until_ns (for the
 * handshake): 1, 0 (time out), -1 (end of stream, read error or signal),
 * FES_EPARSE (bad line; *e says why). */
int rt_conn_recv(rt_conn *c, fes_proto_msg *m, int64_t until_ns, fes_proto_error *e);

/* Describe why the peer's stream ended ("end of stream", a read error, or
 * "stopped in the middle of a line"), into buf. */
const char *rt_conn_lost(const rt_conn *c, char *buf, size_t n);

/* Send `error CODE TEXT`, ignoring failure (the session ends anyway). */
void rt_conn_error(rt_conn *c, const char *code, const char *text);

/* ---- opening a session ---- */

/* Open the link for role `me` and exchange hellos: listen and accept the
 * first peer with a valid hello (refusing, and counting in l->refused,
 * every connection with a wrong token, role or version: the session does
 * not start, nothing is changed), connect (retrying while nobody listens,
 * for 10 s or --wait), or use stdin/stdout. The connecting side, and on stdio the
 * controller, speaks first; the answering side checks before it answers,
 * so a stray connection learns nothing. Returns 0 with *c open, or the exit
 * code after one message. */
int rt_link_open(rt_link *l, const char *cmd, fes_proto_role me, rt_conn *c);

/* While a session runs: refuse every connection waiting on the listening
 * socket (`error busy`), without blocking. */
void rt_link_refuse(rt_link *l, const char *cmd);

/* Close the listening socket and remove a Unix socket file. */
void rt_link_close(rt_link *l);

/* ---- logs ---- */

/* v with 17 significant digits (the doubles of the protocol, exactly), or
 * nothing for NaN, then sep: a field of the run's and the plant's logs. */
void rt_put_num(FILE *f, double v, const char *sep);

/* ---- timing report ---- */

typedef struct rt_pct {
    size_t n;
    double p50, p90, p99, max, mean;
} rt_pct;

/* Nearest-rank percentiles of v[0..n) (sorted in place): the p-th is the
 * smallest value with at least p% of the values at or below it. All NaN
 * for n = 0. */
rt_pct rt_percentiles(double *v, size_t n);

/* The percentiles as a JSON object (json_t *). */
void *rt_pct_json(const rt_pct *p);

#endif
