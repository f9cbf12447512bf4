/*
 * rt.c - clocks, signals, waiting, line I/O on the connection and the
 * timing report, for `fes run` and `fes plant` (see rt.h; the protocol is
 * docs/protocol.md, the timing design docs/realtime.md). The link's options
 * and the session's opening are in rt_link.c.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include <jansson.h>

#include "fes/io.h"
#include "fes/stats.h"
#include "loop.h"
#include "rt.h"

/* ppoll is POSIX 2024, not 2008: declare it where the headers hide it. */
int ppoll(struct pollfd *fds, nfds_t nfds, const struct timespec *tmo, const sigset_t *mask);
/* ====================================================================== */
/* Clocks                                                                 */
/* ====================================================================== */

int64_t rt_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

void rt_put_num(FILE *f, double v, const char *sep)
{
    if (isnan(v))
        fputs(sep, f);
    else
        fprintf(f, "%.17g%s", v, sep);
}

int64_t rt_clock_ns(void *ctx)
{
    (void)ctx;
    return rt_now_ns();
}

double rt_unix_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static struct timespec to_ts(int64_t ns)
{
    struct timespec ts;
    ts.tv_sec = (time_t)(ns / 1000000000LL);
    ts.tv_nsec = (long)(ns % 1000000000LL);
    return ts;
}

int rt_sleep_until(int64_t t_ns)
{
    struct timespec ts = to_ts(t_ns);
    int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
    return rc == 0 ? 0 : -1;
}

void rt_tune(const char *cmd, int realtime)
{
#ifdef __linux__
    /* The default 50 us of timer slack would be most of our jitter. */
    prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
#endif
    if (!realtime)
        return;
    struct sched_param sp;
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = 50;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        cli_msg(cmd, "warning: --realtime: SCHED_FIFO refused (%s): normal priority",
                strerror(errno));
    if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        cli_msg(cmd, "warning: --realtime: memory not locked (%s)", strerror(errno));
}

/* ====================================================================== */
/* Signals                                                                */
/* ====================================================================== */

static volatile sig_atomic_t caught;
static int sigpipe_fd[2] = {-1, -1};

static void on_signal(int sig)
{
    int saved = errno;
    if (!caught)
        caught = sig;
    if (sigpipe_fd[1] >= 0) {
        char b = 1;
        ssize_t w = write(sigpipe_fd[1], &b, 1);
        (void)w; /* a full pipe already says "wake up" */
    }
    errno = saved;
}

int rt_signals_install(void)
{
    if (sigpipe_fd[0] < 0) {
        if (pipe(sigpipe_fd) != 0)
            return -1;
        for (int i = 0; i < 2; i++) {
            fcntl(sigpipe_fd[i], F_SETFL, fcntl(sigpipe_fd[i], F_GETFL) | O_NONBLOCK);
            fcntl(sigpipe_fd[i], F_SETFD, FD_CLOEXEC);
        }
    }
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: a sleep or poll returns at once */
    if (sigaction(SIGINT, &sa, NULL) != 0 || sigaction(SIGTERM, &sa, NULL) != 0)
        return -1;
    sa.sa_handler = SIG_IGN;
    return sigaction(SIGPIPE, &sa, NULL);
}

int rt_signal_caught(void) { return (int)caught; }

/* ====================================================================== */
/* Waiting                                                                */
/* ====================================================================== */

int rt_wait(int fd, int lfd, int64_t until_ns)
{
    return rt_wait_serial(fd, lfd, -1, until_ns);
}

int rt_wait_serial(int fd, int lfd, int sfd, int64_t until_ns)
{
    return rt_wait_lines(fd, lfd, sfd, -1, until_ns);
}

int rt_wait_lines(int fd, int lfd, int sfd, int sfd2, int64_t until_ns)
{
    for (;;) {
        if (caught)
            return RT_SIGNAL;
        struct pollfd p[5];
        nfds_t n = 0;
        int ifd = -1, il = -1, is = -1, is2 = -1;
        if (sfd >= 0) {
            is = (int)n;
            p[n].fd = sfd;
            p[n++].events = POLLIN;
        }
        if (sfd2 >= 0) {
            is2 = (int)n;
            p[n].fd = sfd2;
            p[n++].events = POLLIN;
        }
        if (fd >= 0) {
            ifd = (int)n;
            p[n].fd = fd;
            p[n++].events = POLLIN;
        }
        if (lfd >= 0) {
            il = (int)n;
            p[n].fd = lfd;
            p[n++].events = POLLIN;
        }
        p[n].fd = sigpipe_fd[0];
        p[n++].events = POLLIN;
        int64_t now = rt_now_ns();
        if (now >= until_ns)
            return 0;
        struct timespec ts = to_ts(until_ns - now);
        int r = ppoll(p, n, until_ns == INT64_MAX ? NULL : &ts, NULL);
        if (r < 0) {
            if (errno == EINTR)
                continue;
            return RT_INPUT; /* let the read report the error */
        }
        if (r == 0) {
            /* ppoll may wake a hair early (rounding, slack): land exactly. */
            if (rt_now_ns() < until_ns && rt_sleep_until(until_ns) != 0 && caught)
                return RT_SIGNAL;
            return caught ? RT_SIGNAL : 0;
        }
        int flags = 0;
        if (ifd >= 0 && p[ifd].revents)
            flags |= RT_INPUT; /* POLLHUP and POLLERR too: the read says which */
        if (il >= 0 && p[il].revents)
            flags |= RT_INTRUDER;
        if ((is >= 0 && p[is].revents) || (is2 >= 0 && p[is2].revents))
            flags |= RT_SERIAL; /* a hang-up too: the read says so */
        if (p[n - 1].revents) {
            char drain[16];
            while (read(sigpipe_fd[0], drain, sizeof drain) > 0) {
            }
            if (caught)
                flags |= RT_SIGNAL;
        }
        if (flags)
            return flags;
    }
}

/* ====================================================================== */
/* Connection                                                             */
/* ====================================================================== */

void rt_conn_init(rt_conn *c, int rfd, int wfd, int owned)
{
    memset(c, 0, sizeof *c);
    c->rfd = rfd;
    c->wfd = wfd;
    c->owned = owned;
    fes_proto_framer_init(&c->fr);
}

void rt_conn_close(rt_conn *c)
{
    if (c->owned && c->rfd >= 0)
        close(c->rfd);
    if (c->owned && c->wfd >= 0 && c->wfd != c->rfd)
        close(c->wfd);
    c->rfd = c->wfd = -1;
}

int rt_conn_next(rt_conn *c, fes_proto_msg *m, fes_proto_error *e)
{
    while (c->pos < c->len) {
        size_t used = 0, len = 0;
        const char *line = NULL;
        int rc =
            fes_proto_framer_feed(&c->fr, c->buf + c->pos, c->len - c->pos, &used, &line, &len, e);
        c->pos += used;
        if (rc < 0) {
            snprintf(c->last, sizeof c->last, "(a line over %u bytes)", FES_PROTO_LINE_MAX);
            return rc;
        }
        if (rc == 1) {
            /* Kept for messages (stderr, JSON): printable ASCII only. */
            for (size_t i = 0; i < len; i++)
                c->last[i] = line[i] >= 0x20 && line[i] < 0x7f ? line[i] : '?';
            c->last[len] = '\0';
            return fes_proto_parse(line, len, m, e) < 0 ? FES_EPARSE : 1;
        }
    }
    return 0;
}

int rt_conn_pump(rt_conn *c)
{
    if (c->pos < c->len)
        return 1;
    if (c->eof || c->read_errno)
        return -1;
    struct pollfd p = {.fd = c->rfd, .events = POLLIN};
    if (poll(&p, 1, 0) <= 0)
        return 0;
    ssize_t n = read(c->rfd, c->buf, sizeof c->buf);
    if (n > 0) {
        c->t_read_ns = rt_now_ns();
        c->pos = 0;
        c->len = (size_t)n;
        return 1;
    }
    if (n == 0) {
        c->eof = 1;
        return -1;
    }
    if (errno == EINTR || errno == EAGAIN)
        return 0;
    c->read_errno = errno;
    return -1;
}

int rt_conn_send(rt_conn *c, const fes_proto_msg *m, int timeout_ms)
{
    char line[FES_PROTO_LINE_MAX + 1];
    int n = fes_proto_format(m, line, sizeof line, NULL);
    if (n < 0) {
        errno = EINVAL;
        return -1;
    }
    if (c->wfd < 0) {
        errno = EPIPE;
        return -1;
    }
    int64_t until = rt_now_ns() + (int64_t)timeout_ms * 1000000LL;
    size_t off = 0;
    while (off < (size_t)n) {
        struct pollfd p = {.fd = c->wfd, .events = POLLOUT};
        int64_t left = until - rt_now_ns();
        int r = poll(&p, 1, left > 0 ? (int)((left + 999999) / 1000000) : 0);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0) {
            errno = r == 0 ? ETIMEDOUT : errno;
            return -1;
        }
        if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
            errno = EPIPE;
            return -1;
        }
        ssize_t w = write(c->wfd, line + off, (size_t)n - off);
        if (w < 0) {
            if (errno == EINTR || errno == EAGAIN)
                continue;
            return -1;
        }
        off += (size_t)w;
    }
    return 0;
}

int rt_conn_recv(rt_conn *c, fes_proto_msg *m, int64_t until_ns, fes_proto_error *e)
{
    for (;;) {
        int rc = rt_conn_next(c, m, e);
        if (rc != 0)
            return rc;
        rc = rt_conn_pump(c);
        if (rc < 0)
            return -1;
        if (rc > 0)
            continue;
        int f = rt_wait(c->rfd, -1, until_ns);
        if (f & RT_SIGNAL)
            return -1;
        if (!f)
            return 0;
    }
}

const char *rt_conn_lost(const rt_conn *c, char *buf, size_t n)
{
    if (c->read_errno)
        snprintf(buf, n, "read error (%s)", strerror(c->read_errno));
    else if (fes_proto_framer_pending(&c->fr))
        snprintf(buf, n, "end of stream in the middle of a line");
    else
        snprintf(buf, n, "end of stream");
    return buf;
}

void rt_conn_error(rt_conn *c, const char *code, const char *text)
{
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_ERROR;
    snprintf(m.u.error.code, sizeof m.u.error.code, "%s", code);
    /* Truncated to fit one line: the encoder bounds it again anyway. */
    size_t n = strnlen(text, sizeof m.u.error.text - 1);
    memcpy(m.u.error.text, text, n);
    rt_conn_send(c, &m, 100);
}

/* ====================================================================== */
/* Timing report                                                          */
/* ====================================================================== */

rt_pct rt_percentiles(double *v, size_t n)
{
    rt_pct p;
    p.n = n;
    if (n == 0) {
        p.p50 = p.p90 = p.p99 = p.max = p.mean = (double)NAN;
        return p;
    }
    fes_sort(v, n);
    p.p50 = fes_percentile_sorted(v, n, 50);
    p.p90 = fes_percentile_sorted(v, n, 90);
    p.p99 = fes_percentile_sorted(v, n, 99);
    p.max = v[n - 1];
    double s = 0;
    for (size_t i = 0; i < n; i++)
        s += v[i];
    p.mean = s / (double)n;
    return p;
}

void *rt_pct_json(const rt_pct *p)
{
    return json_pack("{s:I,s:o,s:o,s:o,s:o,s:o}", "n", (json_int_t)p->n, "p50",
                     cli_num(p->p50), "p90", cli_num(p->p90), "p99", cli_num(p->p99),
                     "max", cli_num(p->max), "mean", cli_num(p->mean));
}
