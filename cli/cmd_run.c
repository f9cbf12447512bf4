/*
 * cmd_run.c - `fes run`: the closed loop of `fes control` in real time,
 * against a muscle or device in another process (fes plant, a DAQ bridge)
 * that speaks docs/protocol.md.
 *
 * Pulse k is due at plant time t_k = k T (k T < D, as offline). The plant's
 * clock starts when it reads `start` and it sends the sample stamped 0 at
 * once; the controller places plant time t at t0 + t / speed on its
 * monotonic clock, with t0 the earliest (arrival - stamp / speed) of the
 * samples so far: the first sample's arrival, moved earlier if a later one
 * comes sooner than that. Every instant below is absolute on that clock, so
 * a late wake-up never shifts the schedule. The command of pulse k leaves
 * as soon as the sample acquired at t_k is in (the PID sees F(t_k), as
 * Eq. 12 says), but not before t_k + guard (default 0) and not after
 * t_k + hold (default three quarters of a sample period: the plant must
 * have the command before it takes its next sample), with the newest
 * sample then. The sample goes through the same fes_pid as fes control,
 * the current through the same
 * fes_control_current_for.
 *
 * Fail safe: a watchdog (no fresh sample for --watchdog ms, or a pulse's
 * newest sample older than that), a malformed or non-finite line, a lost
 * peer, an error or stop from it, a PID fault, SIGINT or SIGTERM: at once a
 * zero-current command and a stop, then exit non-zero. docs/realtime.md
 * has the timing design and the measured figures.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes_internal.h"
#include "loop.h"
#include "rt.h"

static const char usage[] =
    "usage: fes run --model MODEL --gains KP,KI,KD|GAINS.json --period MS --ref REF\n"
    "               (--connect ADDR:PORT|unix:PATH | --listen ADDR:PORT | --stdio)\n"
    "               [--token-file F | --token T] [-o RUN.csv] [--json OUT.json]\n"
    "               [--watchdog MS] [--hold MS] [--speed N] [more options below]\n"
    "\n"
    "The closed loop of 'fes control' in real time: force samples come from a\n"
    "plant (fes plant, or a device bridge speaking docs/protocol.md); at every\n"
    "pulse (k*T < the reference's end) the PID sets the pulse's current from the\n"
    "newest sample, and the command goes out at an absolute deadline on the\n"
    "monotonic clock. The controller options are those of 'fes control' but\n"
    "--delay, --noise and --dt (they are fes plant's); a current above --i-max\n"
    "is never commanded. Stimulation goes to zero at once (a zero-current\n"
    "command, then stop) on any doubt: no fresh sample within --watchdog ms, a\n"
    "malformed or non-finite line, a lost peer, SIGINT or SIGTERM. Exit 0 after\n"
    "the whole reference, 3 after a fault, 128+N on signal N, 2 on bad usage or a\n"
    "refused session.\n"
    "\n"
    "  --gains G         KP,KI,KD or a JSON file with Kp, Ki, Kd\n"
    "  --ref REF         reference force (V@D,... or file:PATH), as fes control\n"
    "%s"
    "  --volts-per-ma V  analogue control voltage = current x V in each command\n"
    "                    (DS8R-style); no default: without it the field is '-'\n"
    "  --watchdog MS     longest time without a fresh force sample, and largest age\n"
    "                    of the sample a pulse uses (plant ms; default 50)\n"
    "  --hold MS         pulse k waits for the sample taken at t_k until t_k + MS at\n"
    "                    most, then goes with the newest (plant ms; default 3/4 of the\n"
    "                    plant's sample period, at most half the pulse period)\n"
    "  --guard MS        and never leaves before t_k + MS (default 0): the deadline\n"
    "                    the jitter is measured from\n"
    "  -o FILE           one row per command: k,t_ms,force_n,error_n,alpha,current_ma,\n"
    "                    voltage_v (as fes control --pulses), then sample_seq,\n"
    "                    sample_t_ms,age_ms,deadline_ms,sent_ms,jitter_us,latency_us,\n"
    "                    unix_ms,event (pulse or zero); default standard output\n"
    "  --json FILE       summary: timing percentiles (latency from the sample's\n"
    "                    receipt to the command, jitter of the send time against the\n"
    "                    deadline), counts, how it ended, settings, provenance\n"
    "%s"
    "\n"
    "example: fes run --model paper --gains 0.0935,0.0012,0.1511 --period 20 \\\n"
    "             --ref 80@1000,130@1000,180@1000 --connect 127.0.0.1:5000 \\\n"
    "             --token-file tok -o run.csv --json run.json\n";

#define DEFAULT_WATCHDOG_MS 50.0

/* The usage, with the loop options but the three that are the plant's (an
 * option's help is its line and the deeper-indented lines after it). */
static void print_usage(void)
{
    static const char *const plants[] = {"  --delay ", "  --noise ", "  --dt "};
    char loop[4096];
    size_t n = 0;
    int skip = 0;
    if (strlen(cli_loop_help) >= sizeof loop) {
        printf(usage, cli_loop_help, rt_link_help);
        return;
    }
    for (const char *p = cli_loop_help; *p;) {
        const char *e = strchr(p, '\n');
        size_t len = e ? (size_t)(e - p) + 1 : strlen(p);
        if (strncmp(p, "  --", 4) == 0) {
            skip = 0;
            for (size_t i = 0; i < sizeof plants / sizeof plants[0]; i++)
                skip |= strncmp(p, plants[i], strlen(plants[i])) == 0;
        }
        if (!skip) {
            memcpy(loop + n, p, len);
            n += len;
        }
        p += len;
    }
    loop[n] = '\0';
    printf(usage, loop, rt_link_help);
}

/* The newest force sample. */
typedef struct sample {
    int have;
    double t_ms, force_n;
    uint64_t seq;
    int64_t recv_ns; /* when it was read */
} sample;

/* One command, as logged. */
typedef struct row {
    size_t k;
    double t_ms, force_n, error_n, alpha, current_ma, voltage_v;
    sample s;            /* the sample it used (s.have 0: none) */
    int64_t deadline_ns; /* 0 for a zero command */
    int64_t sent_ns;
    double unix_ms;
    int zero;
} row;

typedef struct ctl {
    const char *cmd;
    const cli_loop *l;
    const fes_ref *ref;
    fes_pid pid;
    rt_link *link;
    rt_conn *c;
    double speed, watchdog_ms, guard_ms, hold_ms, ts_ms, volts_per_ma;
    int64_t start_ns;     /* when start was sent */
    int64_t t0;           /* plant time 0 on our clock (INT64_MAX before a sample) */
    int64_t last_sent_ns; /* the previous pulse left then */
    int64_t wd_ns;
    sample s;
    int64_t fresh_ns; /* receipt of the newest fresh sample (start before any) */
    fes_proto_order order;
    size_t received, dups, olds, stale_pulses;
    double max_age_ms;
    row *rows;
    size_t nrows, cap;
    size_t k_next;    /* the next command's number */
    double last_t_ms; /* stated time of the last command */
    /* how it ended */
    int stopped, code;
    char kind[32], msg[400];
    double fault_t_ms;
} ctl;

static double plant_now_ms(const ctl *x)
{
    return x->t0 == INT64_MAX ? 0.0 : (double)(rt_now_ns() - x->t0) * 1e-6 * x->speed;
}

static row *new_row(ctl *x)
{
    /* Sized for every pulse and one zero command: never reached, but a
     * log that cannot grow must not write past its end. */
    if (x->nrows >= x->cap)
        return NULL;
    row *r = &x->rows[x->nrows++];
    memset(r, 0, sizeof *r);
    return r;
}

/* Zero current now, then stop: the one way every fault ends. */
static int safe_stop(ctl *x, int code, const char *kind, const char *fmt, ...) FES_PRINTF(4, 5);

static int safe_stop(ctl *x, int code, const char *kind, const char *fmt, ...)
{
    if (x->stopped)
        return -1;
    x->stopped = 1;
    x->code = code;
    snprintf(x->kind, sizeof x->kind, "%s", kind);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(x->msg, sizeof x->msg, fmt, ap);
    va_end(ap);
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = x->k_next;
    m.u.pulse.t_ms = fmin(FES_PROTO_T_MAX_MS, fmax(x->last_t_ms, plant_now_ms(x)));
    m.u.pulse.current_ma = 0.0;
    m.u.pulse.voltage_v = isnan(x->volts_per_ma) ? FES_NAN : 0.0;
    m.u.pulse.trigger = 0;
    int sent = rt_conn_send(x->c, &m, 50) == 0;
    int why = errno;
    int64_t at = rt_now_ns();
    fes_proto_msg st;
    memset(&st, 0, sizeof st);
    st.kind = FES_PROTO_STOP;
    snprintf(st.u.stop.reason, sizeof st.u.stop.reason, "%s", kind);
    rt_conn_send(x->c, &st, 50);
    x->fault_t_ms = m.u.pulse.t_ms;
    row *r = new_row(x);
    if (r) {
        r->k = x->k_next;
        r->t_ms = m.u.pulse.t_ms;
        r->force_n = r->error_n = FES_NAN;
        r->alpha = r->current_ma = 0.0;
        r->voltage_v = m.u.pulse.voltage_v;
        r->s = x->s;
        r->sent_ns = at;
        r->unix_ms = rt_unix_ms();
        r->zero = 1;
    }
    cli_msg(x->cmd, "stopped after %zu pulses (plant time %.1f ms): %s; zero current %s", x->k_next,
            m.u.pulse.t_ms, x->msg,
            sent                                ? "commanded"
            : why == EPIPE || why == ECONNRESET ? "commanded, not delivered: the plant is gone"
                                                : "commanded, not delivered");
    return -1;
}

static int lost(ctl *x)
{
    char why[128];
    return safe_stop(x, FES_EXIT_STOPPED, "plant_lost", "plant lost: %s",
                     rt_conn_lost(x->c, why, sizeof why));
}

/* Plant time 0 on our clock, from a fresh sample stamped t_ms that was
 * just read. The first sample is stamped 0 and sets it; a sample can come
 * late, never early, so one that comes sooner than the estimate says moves
 * it earlier (the first may have been delayed). But never before `start`
 * was sent: the plant's clock cannot have started sooner, so a sample that
 * says otherwise (by more than CLOCK_SLACK_NS of rounding) comes from a
 * clock running ahead of real time, which would drag the schedule, and the
 * pulses, faster. */
#define CLOCK_SLACK_NS 1000000LL

static int clock_from(ctl *x, double t_ms)
{
    int64_t t0 = x->c->t_read_ns - (int64_t)llround(t_ms * 1e6 / x->speed);
    if (x->t0 == INT64_MAX && t_ms != 0)
        return safe_stop(x, FES_EXIT_STOPPED, "protocol",
                         "the first force sample is stamped %.9g ms: a plant's clock starts at "
                         "0 with start",
                         t_ms);
    if (t0 < x->start_ns - CLOCK_SLACK_NS)
        return safe_stop(x, FES_EXIT_STOPPED, "protocol",
                         "the plant's clock runs ahead of real time (sample %.9g ms came %.1f ms "
                         "before it could)",
                         t_ms, (double)(x->start_ns - t0) * 1e-6);
    if (t0 < x->t0)
        x->t0 = t0 < x->start_ns ? x->start_ns : t0;
    return 0;
}

/* Handle every message already read. */
static int take(ctl *x)
{
    fes_proto_msg m;
    fes_proto_error e;
    int rc;
    while ((rc = rt_conn_next(x->c, &m, &e)) != 0) {
        if (rc < 0)
            return safe_stop(x, FES_EXIT_STOPPED, "protocol",
                             "malformed line from the plant: %s: '%.60s'", e.msg, x->c->last);
        switch (m.kind) {
        case FES_PROTO_FORCE: {
            int o = fes_proto_order_check(&x->order, m.u.force.seq, m.u.force.t_ms, 1, &e);
            if (o < 0)
                return safe_stop(x, FES_EXIT_STOPPED, "protocol", "force sample %s", e.msg);
            if (o == FES_PROTO_DUPLICATE) {
                x->dups++;
            } else if (o == FES_PROTO_OLD) {
                x->olds++;
            } else {
                x->s.have = 1;
                x->s.t_ms = m.u.force.t_ms;
                x->s.force_n = m.u.force.force_n;
                x->s.seq = m.u.force.seq;
                x->s.recv_ns = x->c->t_read_ns;
                x->fresh_ns = x->c->t_read_ns;
                x->received++;
                if (clock_from(x, m.u.force.t_ms) < 0)
                    return -1;
            }
            break;
        }
        case FES_PROTO_STOP:
            return safe_stop(x, FES_EXIT_STOPPED, "plant_stop",
                             "the plant stopped the session (%s)", m.u.stop.reason);
        case FES_PROTO_ERROR:
            return safe_stop(x, FES_EXIT_STOPPED, "plant_error",
                             "the plant reported an error: %s %s", m.u.error.code, m.u.error.text);
        default:
            return safe_stop(x, FES_EXIT_STOPPED, "protocol", "unexpected '%s' from the plant",
                             fes_proto_kind_name((int)m.kind));
        }
    }
    return 0;
}

/* Until the absolute instant `until`, or until a sample acquired at or
 * after due_ms is in: read and check what comes, watch the watchdog, refuse
 * intruders. 0 then, -1 after a safe stop. */
static int watch(ctl *x, int64_t until, double due_ms)
{
    for (;;) {
        if (take(x) < 0)
            return -1;
        if (x->s.have && x->s.t_ms >= due_ms)
            return 0;
        int64_t now = rt_now_ns();
        if (now - x->fresh_ns > x->wd_ns) {
            /* Samples may wait unread (this process was not running):
             * read them before blaming the plant. */
            int p = rt_conn_pump(x->c);
            if (p > 0)
                continue;
            if (p < 0)
                return lost(x);
            return safe_stop(x, FES_EXIT_STOPPED, "watchdog",
                             "watchdog: no fresh force sample for %.1f ms (limit %.9g ms)",
                             (double)(now - x->fresh_ns) * 1e-6 * x->speed, x->watchdog_ms);
        }
        if (now >= until)
            return 0;
        int64_t next = x->fresh_ns + x->wd_ns + 1;
        int f = rt_wait(x->c->rfd, x->link->lfd, next < until ? next : until);
        if (f & RT_SIGNAL)
            return safe_stop(x, 128 + rt_signal_caught(), "signal", "signal %d",
                             rt_signal_caught());
        if (f & RT_INTRUDER)
            rt_link_refuse(x->link, x->cmd);
        if ((f & RT_INPUT) && rt_conn_pump(x->c) < 0)
            return lost(x);
    }
}

/* Pulse k: wait for its sample within its window, compute, send, log. */
static int pulse(ctl *x, size_t k)
{
    const cli_loop *l = x->l;
    double t = (double)k * l->ctl.period_ms;
    /* The first pulse waits for the first sample, which sets the clock
     * (the watchdog bounds the wait). */
    while (!x->s.have)
        if (watch(x, INT64_MAX, -FES_INF) < 0)
            return -1;
    int64_t deadline = x->t0 + (int64_t)llround((t + x->guard_ms) * 1e6 / x->speed);
    int64_t hold = x->t0 + (int64_t)llround((t + x->hold_ms) * 1e6 / x->speed);
    /* The sample taken at t_k: the last one at or before t_k on the plant's
     * grid (a hair of slack for the rounding of t_k / Ts). */
    double due = floor(t / x->ts_ms + 1e-9) * x->ts_ms - 1e-9 * (1.0 + t);
    if (watch(x, deadline, FES_INF) < 0 || watch(x, hold, due) < 0)
        return -1;
    /* Never two pulses closer than half a period on our own clock, whatever
     * the plant's clock says. */
    int64_t spacing = x->last_sent_ns + (int64_t)llround(0.5 * l->ctl.period_ms * 1e6 / x->speed);
    if (k > 0 && rt_now_ns() < spacing && watch(x, spacing, FES_INF) < 0)
        return -1;
    double age = t - x->s.t_ms;
    if (age > x->watchdog_ms)
        return safe_stop(x, FES_EXIT_STOPPED, "stale",
                         "the newest force sample (%.9g ms) is %.9g ms older than pulse %zu "
                         "(limit %.9g ms)",
                         x->s.t_ms, age, k, x->watchdog_ms);
    double ref = fes_ref_eval(x->ref, t);
    double alpha = fes_pid_update(&x->pid, ref, x->s.force_n);
    if (fes_pid_faulted(&x->pid))
        return safe_stop(x, FES_EXIT_STOPPED, "controller", "the PID faulted (%s) at pulse %zu",
                         cli_fault_name((int)fes_pid_get_fault(&x->pid)), k);
    double i = fes_control_current_for(&l->p, l->i_ident_ma, l->i_max_ma, alpha, NULL);
    /* Belt and braces: the PID's limit already keeps it there. */
    if (!(i <= l->i_max_ma))
        i = l->i_max_ma;
    if (!(i >= 0))
        i = 0.0;
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_PULSE;
    m.u.pulse.k = k;
    m.u.pulse.t_ms = t;
    m.u.pulse.current_ma = i;
    m.u.pulse.voltage_v = i * x->volts_per_ma; /* NaN without the factor */
    m.u.pulse.trigger = 1;
    if (rt_conn_send(x->c, &m, 50) < 0) {
        int e = errno;
        return safe_stop(x, FES_EXIT_STOPPED, "plant_lost",
                         "plant lost: cannot send pulse %zu (%s)", k,
                         e == ETIMEDOUT ? "it does not read" : strerror(e));
    }
    int64_t sent = rt_now_ns();
    x->last_sent_ns = sent;
    x->k_next = k + 1;
    x->last_t_ms = t;
    row *r = new_row(x);
    if (r) {
        r->k = k;
        r->t_ms = t;
        r->force_n = x->s.force_n;
        r->error_n = ref - x->s.force_n;
        r->alpha = alpha;
        r->current_ma = i;
        r->voltage_v = m.u.pulse.voltage_v;
        r->s = x->s;
        r->deadline_ns = deadline;
        r->sent_ns = sent;
        r->unix_ms = rt_unix_ms();
    }
    if (age > 0)
        x->stale_pulses++;
    x->max_age_ms = fmax(x->max_age_ms, age);
    return 0;
}

/* The opening after hello: config, ready, start. */
static int open_session(ctl *x, double *rate_hz, double *plant_i_max)
{
    const cli_loop *l = x->l;
    fes_proto_msg m;
    fes_proto_error e;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_CONFIG;
    m.u.config.period_ms = l->ctl.period_ms;
    m.u.config.i_max_ma = l->i_max_ma;
    m.u.config.volts_per_ma = x->volts_per_ma;
    m.u.config.speed = x->speed;
    if (rt_conn_send(x->c, &m, 1000) < 0) {
        cli_msg(x->cmd, "cannot send the configuration: %s", strerror(errno));
        return FES_EXIT_STOPPED;
    }
    int rc = rt_conn_recv(x->c, &m, rt_now_ns() + 5000000000LL, &e);
    if (rc == 1 && m.kind == FES_PROTO_ERROR) {
        cli_msg(x->cmd, "the plant refused the configuration: %s %s", m.u.error.code,
                m.u.error.text);
        return FES_EXIT_USAGE;
    }
    if (rc != 1 || m.kind != FES_PROTO_READY) {
        char why[128];
        cli_msg(x->cmd, "no ready from the plant: %s",
                rc == FES_EPARSE ? e.msg
                : rc == 1        ? "another message came"
                : rc == 0        ? "nothing within 5 s"
                                 : rt_conn_lost(x->c, why, sizeof why));
        return FES_EXIT_STOPPED;
    }
    *rate_hz = m.u.ready.rate_hz;
    *plant_i_max = m.u.ready.i_max_ma;
    x->ts_ms = 1000.0 / m.u.ready.rate_hz;
    if (isnan(x->hold_ms))
        x->hold_ms = fmax(x->guard_ms, fmin(0.75 * x->ts_ms, 0.5 * l->ctl.period_ms));
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_START;
    /* Taken before the write: the plant cannot start its clock sooner, even
     * if this process is preempted right after the write. */
    x->start_ns = rt_now_ns();
    if (rt_conn_send(x->c, &m, 1000) < 0) {
        cli_msg(x->cmd, "cannot start the session: %s", strerror(errno));
        return FES_EXIT_STOPPED;
    }
    x->t0 = INT64_MAX;
    x->fresh_ns = x->start_ns;
    return 0;
}

/* After the last pulse, at the reference's end: stop, and let the plant
 * close (its last lines are read and dropped). */
static int finish(ctl *x)
{
    int64_t end = x->t0 + (int64_t)llround(x->ref->end_ms * 1e6 / x->speed);
    if (watch(x, end, FES_INF) < 0)
        return -1;
    fes_proto_msg m;
    memset(&m, 0, sizeof m);
    m.kind = FES_PROTO_STOP;
    snprintf(m.u.stop.reason, sizeof m.u.stop.reason, "end");
    x->stopped = 1;
    x->code = FES_EXIT_OK;
    snprintf(x->kind, sizeof x->kind, "complete");
    if (rt_conn_send(x->c, &m, 100) < 0)
        return 0; /* every pulse went out: the end message is a courtesy */
    int64_t until = rt_now_ns() + 1000000000LL;
    while (!x->c->eof && rt_now_ns() < until) {
        int f = rt_wait(x->c->rfd, -1, until);
        if (!(f & RT_INPUT) || rt_conn_pump(x->c) < 0)
            break;
        x->c->pos = x->c->len; /* dropped */
    }
    return 0;
}

static void put_g(FILE *f, double v, const char *sep)
{
    if (isnan(v))
        fputs(sep, f);
    else
        fprintf(f, "%.17g%s", v, sep);
}

static void write_rows(const ctl *x, FILE *f)
{
    fputs("k,t_ms,force_n,error_n,alpha,current_ma,voltage_v,sample_seq,sample_t_ms,age_ms,"
          "deadline_ms,sent_ms,jitter_us,latency_us,unix_ms,event\n",
          f);
    for (size_t i = 0; i < x->nrows; i++) {
        const row *r = &x->rows[i];
        fprintf(f, "%zu,", r->k);
        put_g(f, r->t_ms, ",");
        put_g(f, r->force_n, ",");
        put_g(f, r->error_n, ",");
        put_g(f, r->alpha, ",");
        put_g(f, r->current_ma, ",");
        put_g(f, r->voltage_v, ",");
        if (r->s.have) {
            fprintf(f, "%llu,", (unsigned long long)r->s.seq);
            put_g(f, r->s.t_ms, ",");
        } else {
            fputs(",,", f);
        }
        put_g(f, r->zero || !r->s.have ? FES_NAN : r->t_ms - r->s.t_ms, ",");
        put_g(f, r->zero ? FES_NAN : (double)(r->deadline_ns - x->t0) * 1e-6, ",");
        put_g(f, (double)(r->sent_ns - x->t0) * 1e-6, ",");
        put_g(f, r->zero ? FES_NAN : (double)(r->sent_ns - r->deadline_ns) * 1e-3, ",");
        put_g(f, r->zero ? FES_NAN : (double)(r->sent_ns - r->s.recv_ns) * 1e-3, ",");
        fprintf(f, "%.3f,%s\n", r->unix_ms, r->zero ? "zero" : "pulse");
    }
}

/* Latency and jitter of the pulses [us], as percentiles. */
static void timing(const ctl *x, rt_pct *lat, rt_pct *jit)
{
    size_t n = 0;
    double *a = fes_malloc((x->nrows + 1) * sizeof(double));
    double *b = fes_malloc((x->nrows + 1) * sizeof(double));
    if (a && b)
        for (size_t i = 0; i < x->nrows; i++)
            if (!x->rows[i].zero) {
                a[n] = (double)(x->rows[i].sent_ns - x->rows[i].s.recv_ns) * 1e-3;
                b[n] = (double)(x->rows[i].sent_ns - x->rows[i].deadline_ns) * 1e-3;
                n++;
            }
    *lat = rt_percentiles(a, n);
    *jit = rt_percentiles(b, n);
    fes_free(a);
    fes_free(b);
}

static void *summary_json(const ctl *x, const rt_pct *lat, const rt_pct *jit, double rate,
                          double plant_i_max, const char *ref_arg, size_t planned)
{
    const cli_loop *l = x->l;
    json_t *fault = x->code == FES_EXIT_OK
                        ? json_null()
                        : json_pack("{s:s,s:s,s:I,s:f}", "kind", x->kind, "message", x->msg,
                                    "pulses_sent", (json_int_t)x->k_next, "t_ms", x->fault_t_ms);
    json_t *t =
        json_pack("{s:o,s:o,s:f,s:o,s:f,s:f}", "latency_us", rt_pct_json(lat), "jitter_us",
                  rt_pct_json(jit), "guard_ms", x->guard_ms, "hold_ms", cli_json_num(x->hold_ms),
                  "watchdog_ms", x->watchdog_ms, "speed", x->speed);
    json_t *s = json_pack("{s:I,s:I,s:I,s:I,s:o}", "received", (json_int_t)x->received,
                          "duplicates", (json_int_t)x->dups, "out_of_order", (json_int_t)x->olds,
                          "stale_pulses", (json_int_t)x->stale_pulses, "max_age_ms",
                          cli_json_num(x->k_next ? x->max_age_ms : FES_NAN));
    json_t *r =
        json_pack("{s:s,s:o,s:I,s:I,s:o,s:o,s:{s:o,s:o,s:s},s:I,s:f,s:f,s:f}", "end",
                  x->code == FES_EXIT_OK ? "complete" : x->kind, "fault", fault, "pulses_planned",
                  (json_int_t)planned, "pulses_sent", (json_int_t)x->k_next, "timing", t, "samples",
                  s, "plant", "rate_hz", cli_json_num(rate), "i_max_ma", cli_json_num(plant_i_max),
                  "link", x->link->where, "refused", (json_int_t)x->link->refused, "Kp",
                  l->ctl.gains.Kp, "Ki", l->ctl.gains.Ki, "Kd", l->ctl.gains.Kd);
    if (!r)
        return NULL;
    json_t *set = cli_loop_json(l);
    json_object_set_new(set, "ref", json_string(ref_arg));
    json_object_set_new(set, "volts_per_ma", cli_json_num(x->volts_per_ma));
    json_object_set_new(r, "settings", set);
    json_object_set_new(r, "model", cli_loop_model_json(l));
    json_object_set_new(r, "provenance", cli_loop_provenance(l, l->noise_seed));
    return r;
}

int cmd_run(int argc, char **argv)
{
    const char *cmd = "run";
    static const struct option longopts[] = {CLI_LOOP_LONGOPTS,
                                             RT_LINK_LONGOPTS,
                                             {"gains", required_argument, NULL, 'g'},
                                             {"ref", required_argument, NULL, 'r'},
                                             {"volts-per-ma", required_argument, NULL, 'v'},
                                             {"watchdog", required_argument, NULL, 'w'},
                                             {"guard", required_argument, NULL, 'G'},
                                             {"hold", required_argument, NULL, 'H'},
                                             {"output", required_argument, NULL, 'o'},
                                             {"json", required_argument, NULL, 'j'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    cli_loop l;
    cli_loop_init(&l);
    rt_link link;
    rt_link_init(&link);
    rt_conn c;
    rt_conn_init(&c, -1, -1, 0);
    ctl x;
    memset(&x, 0, sizeof x);
    x.cmd = cmd;
    x.volts_per_ma = FES_NAN;
    x.watchdog_ms = DEFAULT_WATCHDOG_MS;
    x.guard_ms = 0.0;
    x.hold_ms = FES_NAN;
    const char *gains_arg = NULL, *ref_arg = NULL, *out = NULL, *json = NULL;
    fes_ref *ref = NULL;
    fes_control *check = NULL;
    json_t *summary = NULL;
    fes_ofile of_out = {0}, of_json = {0};
    fes_error err;
    fes_error_clear(&err);
    int ch, rc = FES_EXIT_USAGE, taken;
    double rate = FES_NAN, plant_i_max = FES_NAN;
    size_t planned = 0;
    optind = 1;
    while ((ch = cli_getopt(&opts, argc, argv)) != -1) {
        if (ch == 'n' || ch == 'd' || ch == 't') {
            cli_msg(cmd, "--%s belongs to the plant (fes plant --%s): a real loop has its own",
                    ch == 'n'   ? "noise"
                    : ch == 'd' ? "delay"
                                : "dt",
                    ch == 'n'   ? "noise"
                    : ch == 'd' ? "delay"
                                : "dt");
            goto cleanup;
        }
        if ((taken = cli_loop_option(&l, cmd, ch, optarg)) != 0 ||
            (taken = rt_link_option(&link, cmd, ch, optarg)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        switch (ch) {
        case 'g': gains_arg = optarg; break;
        case 'r': ref_arg = optarg; break;
        case 'v':
            if (cli_double_min(cmd, "--volts-per-ma", optarg, 0, 0, "V/mA", &x.volts_per_ma) < 0)
                goto cleanup;
            break;
        case 'w':
            if (cli_double_min(cmd, "--watchdog", optarg, 0, 0, "ms", &x.watchdog_ms) < 0)
                goto cleanup;
            break;
        case 'G':
            if (cli_double_min(cmd, "--guard", optarg, 0, 1, "ms", &x.guard_ms) < 0)
                goto cleanup;
            break;
        case 'H':
            if (cli_double_min(cmd, "--hold", optarg, 0, 1, "ms", &x.hold_ms) < 0)
                goto cleanup;
            break;
        case 'o': out = optarg; break;
        case 'j': json = optarg; break;
        case 'h': print_usage(); return FES_EXIT_OK;
        default: goto cleanup;
        }
    }
    if (!gains_arg || !ref_arg) {
        cli_msg(cmd, "%s is required; see 'fes run --help'", !gains_arg ? "--gains" : "--ref");
        goto cleanup;
    }
    if (!out)
        out = "-";
    {
        cli_files in, outs;
        cli_loop_inputs(&in, &l, gains_arg, ref_arg);
        cli_files_init(&outs);
        cli_files_add(&in, "--token-file", link.token_file);
        cli_files_add(&outs, "-o", out);
        cli_files_add(&outs, "--json", json);
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
    }
    if ((rc = cli_loop_finish(&l, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    if (cli_parse_gains(cmd, gains_arg, &l.ctl.gains) < 0)
        goto cleanup;
    l.ctl.volts_per_ma = x.volts_per_ma;
    /* The current limit is absolute here: an alpha limit above it would
     * hide the saturation from the PID's anti-windup. */
    double amax = fes_control_alpha_max_for(&l.p, l.i_ident_ma, l.i_max_ma);
    if (l.ctl.pid.alpha_max > amax * (1 + 1e-12)) {
        cli_msg(cmd,
                "--alpha-max %.9g is above %.9g, the alpha of --i-max %.9g mA: fes run "
                "never commands more than --i-max",
                l.ctl.pid.alpha_max, amax, l.i_max_ma);
        goto cleanup;
    }
    if (l.i_max_ma > FES_PROTO_CURRENT_MAX_MA) {
        cli_msg(cmd, "--i-max %.9g mA is above the protocol's %g mA", l.i_max_ma,
                FES_PROTO_CURRENT_MAX_MA);
        goto cleanup;
    }
    if (!(x.guard_ms < l.ctl.period_ms) || !(isnan(x.hold_ms) || x.hold_ms < l.ctl.period_ms)) {
        cli_msg(cmd, "%s %.9g ms must be below the period (%.9g ms)",
                x.guard_ms < l.ctl.period_ms ? "--hold" : "--guard",
                x.guard_ms < l.ctl.period_ms ? x.hold_ms : x.guard_ms, l.ctl.period_ms);
        goto cleanup;
    }
    if (!isnan(x.hold_ms) && x.hold_ms < x.guard_ms) {
        cli_msg(cmd, "--hold %.9g ms is below --guard %.9g ms", x.hold_ms, x.guard_ms);
        goto cleanup;
    }
    if (!(ref = fes_ref_alloc()) || !(check = fes_control_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    /* fes control's own validation and pulse count: the same session. */
    if ((rc = fes_ref_from_spec(ref, ref_arg, "--ref", &err)) < 0 ||
        (rc = fes_control_set(check, &l.p, ref, &l.ctl, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    rc = FES_EXIT_USAGE;
    planned = fes_control_n_pulses(check);
    if (ref->end_ms > FES_PROTO_T_MAX_MS) {
        cli_msg(cmd, "--ref lasts %.9g ms: the protocol's clock ends at %g ms", ref->end_ms,
                FES_PROTO_T_MAX_MS);
        goto cleanup;
    }
    if ((rc = rt_link_finish(&link, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    if (link.kind == RT_STDIO && (strcmp(out, "-") == 0 || (json && strcmp(json, "-") == 0))) {
        cli_msg(cmd, "with --stdio, standard output is the protocol: write -o and --json to "
                     "files");
        goto cleanup;
    }
    if (cli_probe_output(cmd, out) || (json && cli_probe_output(cmd, json)))
        goto cleanup;
    x.speed = link.speed;
    x.wd_ns = (int64_t)llround(x.watchdog_ms * 1e6 / x.speed);
    x.l = &l;
    x.ref = ref;
    x.link = &link;
    x.c = &c;
    x.cap = planned + 1;
    x.rows = fes_malloc(x.cap * sizeof(row));
    if (!x.rows) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    fes_pid_init(&x.pid, &l.ctl.gains, &l.ctl.pid, NULL); /* checked by fes_control_set */
    fes_proto_order_init(&x.order);
    if (rt_signals_install() < 0) {
        cli_msg(cmd, "cannot install the signal handlers");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    rt_tune(cmd, link.realtime);

    if ((rc = rt_link_open(&link, cmd, FES_PROTO_CONTROLLER, &c)) != 0 ||
        (rc = open_session(&x, &rate, &plant_i_max)) != 0)
        goto cleanup;
    for (size_t k = 0; k < planned; k++)
        if (pulse(&x, k) < 0)
            break;
    if (!x.stopped)
        finish(&x);
    rc = x.code;

    rt_pct lat, jit;
    timing(&x, &lat, &jit);
    if (lat.n > 0)
        cli_msg(cmd,
                "%zu pulses; latency p50 %.0f us, p90 %.0f us, p99 %.0f us, max %.0f us; "
                "jitter p50 %.0f us, p90 %.0f us, p99 %.0f us, max %.0f us",
                lat.n, lat.p50, lat.p90, lat.p99, lat.max, jit.p50, jit.p90, jit.p99, jit.max);
    cli_msg(cmd,
            "%zu samples, %zu duplicate, %zu out of order; %zu pulses on an older sample "
            "(largest age %.3g ms); %zu connections refused",
            x.received, x.dups, x.olds, x.stale_pulses, x.k_next ? x.max_age_ms : 0.0,
            link.refused);
    /* The log is written whatever the end, a fault's above all. */
    if (fes_ofile_open(&of_out, out, &err) < 0 ||
        (json && fes_ofile_open(&of_json, json, &err) < 0)) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    write_rows(&x, of_out.fp);
    if (json) {
        summary = summary_json(&x, &lat, &jit, rate, plant_i_max, ref_arg, planned);
        if (!summary || cli_json_put(&of_json, summary) < 0) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
    }
    if (fes_ofile_commit(&of_out, &err) < 0 || (json && fes_ofile_commit(&of_json, &err) < 0)) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
    }
cleanup:
    rt_conn_close(&c);
    rt_link_close(&link);
    fes_ofile_abort(&of_out);
    fes_ofile_abort(&of_json);
    json_decref(summary);
    fes_free(x.rows);
    fes_control_free(check);
    fes_ref_free(ref);
    return rc;
}
