/*
 * stimlink.c - serial I/O around the stimulator machines (stimlink.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "fes/serial.h"
#include "rt.h"
#include "stimlink.h"

int stim_proto_parse(const char *cmd, const char *opt, const char *word, fes_stim_proto *proto)
{
    if (strcmp(word, "sm2") == 0)
        *proto = FES_STIM_SM2;
    else if (strcmp(word, "sm4") == 0)
        *proto = FES_STIM_SM4;
    else {
        cli_msg(cmd, "%s: '%s' is not a stimulator protocol (sm2 or sm4)", opt, word);
        return -1;
    }
    return 0;
}

/* ---------------- the PC side ---------------- */

int stim_pc_parse(stim_pc *s, const char *cmd, const char *arg)
{
    memset(s, 0, sizeof *s);
    s->fd = -1;
    char word[8];
    const char *colon = strchr(arg, ':');
    size_t n = colon ? (size_t)(colon - arg) : 0;
    if (!colon || n >= sizeof word || !colon[1]) {
        cli_msg(cmd, "--stim: '%s' is not sm2:PATH or sm4:PATH", arg);
        return -1;
    }
    memcpy(word, arg, n);
    word[n] = '\0';
    if (stim_proto_parse(cmd, "--stim", word, &s->proto) < 0)
        return -1;
    s->path = colon + 1;
    return 0;
}

double stim_pc_now_ms(const stim_pc *s)
{
    return (double)(rt_now_ns() - s->t0_ns) * 1e-6;
}

static void pc_lost(stim_pc *s, const char *what, int e)
{
    char why[200];
    snprintf(why, sizeof why, "stimulator link lost on %s: %s", s->path,
             e ? strerror(e) : "hang-up (device unplugged)");
    fes_stim_driver_fault(&s->drv, stim_pc_now_ms(s), "link lost", why);
    (void)what;
    if (s->fd >= 0)
        close(s->fd);
    s->fd = -1;
    fes_stim_driver_consume(&s->drv, (size_t)-1); /* the stop cannot go out */
}

static void pc_flush(stim_pc *s)
{
    const uint8_t *b;
    size_t n;
    while (s->fd >= 0 && (n = fes_stim_driver_output(&s->drv, &b)) > 0) {
        ssize_t w = write(s->fd, b, n);
        if (w > 0) {
            fes_stim_driver_consume(&s->drv, (size_t)w);
            continue;
        }
        if (w < 0 && (errno == EAGAIN || errno == EINTR))
            return;
        pc_lost(s, "write", w < 0 ? errno : 0);
    }
    if (s->fd < 0)
        fes_stim_driver_consume(&s->drv, (size_t)-1);
}

void stim_pc_service(stim_pc *s)
{
    uint8_t buf[512];
    while (s->fd >= 0) {
        ssize_t r = read(s->fd, buf, sizeof buf);
        if (r > 0) {
            fes_stim_driver_rx(&s->drv, stim_pc_now_ms(s), buf, (size_t)r);
            continue;
        }
        if (r < 0 && (errno == EAGAIN || errno == EINTR))
            break;
        if (r == 0) {
            /* A raw line may read 0 for "nothing yet": a hang-up says so. */
            struct pollfd p = {s->fd, POLLIN, 0};
            if (poll(&p, 1, 0) <= 0 || !(p.revents & (POLLHUP | POLLERR)))
                break;
        }
        pc_lost(s, "read", r < 0 ? errno : 0);
    }
    fes_stim_driver_poll(&s->drv, stim_pc_now_ms(s));
    pc_flush(s);
}

int64_t stim_pc_next_ns(const stim_pc *s)
{
    return s->t0_ns + (int64_t)(fes_stim_driver_next_ms(&s->drv) * 1e6);
}

int stim_pc_open(stim_pc *s, const char *cmd, unsigned channel, double i_max_ma, double wait_s)
{
    char warn[256];
    fes_error err;
    if (fes_serial_open(s->path, s->proto, &s->fd, warn, sizeof warn, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_STOPPED;
    }
    if (warn[0])
        cli_msg(cmd, "warning: %s: %s (a pseudo-terminal has no parity)", s->path,
                warn);
    fes_stim_limits lim;
    fes_stim_limits_default(&lim);
    if (i_max_ma < lim.current_max_ma)
        lim.current_max_ma = i_max_ma;
    s->t0_ns = rt_now_ns();
    if (fes_stim_driver_init(&s->drv, s->proto, channel, &lim, 0.0, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_USAGE;
    }
    int64_t until = rt_now_ns() + (int64_t)(wait_s * 1e9);
    for (;;) {
        stim_pc_service(s);
        if (s->drv.state == FES_STIM_READY)
            return 0;
        if (s->drv.state == FES_STIM_FAULT) {
            cli_msg(cmd, "the stimulator on %s failed the handshake: %s", s->path, s->drv.reason);
            stim_pc_end(s, 0, NULL, NULL);
            return FES_EXIT_STOPPED;
        }
        if (rt_now_ns() >= until) {
            char why[160];
            snprintf(why, sizeof why, "no handshake from the stimulator on %s within %g s",
                     s->path, wait_s);
            cli_msg(cmd, "%s", why);
            stim_pc_end(s, 0, "no handshake", why);
            return FES_EXIT_STOPPED;
        }
        int64_t next = stim_pc_next_ns(s);
        int f = rt_wait_serial(-1, -1, s->fd, next < until ? next : until);
        if (f & RT_SIGNAL) {
            stim_pc_end(s, 0, "signal", "interrupted before the handshake");
            cli_msg(cmd, "interrupted before the stimulator's handshake");
            return 128 + rt_signal_caught();
        }
    }
}

void stim_pc_end(stim_pc *s, int complete, const char *status, const char *reason)
{
    double now = stim_pc_now_ms(s);
    if (complete)
        fes_stim_driver_finish(&s->drv, now);
    else
        fes_stim_driver_fault(&s->drv, now, status, reason);
    int64_t until = rt_now_ns() + 300000000LL;
    for (;;) {
        stim_pc_service(s);
        if (fes_stim_driver_done(&s->drv, stim_pc_now_ms(s)) || s->fd < 0 ||
            rt_now_ns() >= until)
            return;
        int64_t next = stim_pc_next_ns(s);
        rt_wait_serial(-1, -1, s->fd, next < until ? next : until);
    }
}

void stim_pc_close(stim_pc *s)
{
    if (s->fd >= 0)
        close(s->fd);
    s->fd = -1;
}

/* ---------------- the simulated device ---------------- */

/* Under the lock: the fired pulses into the queue, in plant ms. */
static void dev_collect(stim_dev *d)
{
    fes_stim_fired f[16];
    size_t k;
    while ((k = fes_stim_device_take_fired(&d->dev, f, 16)) > 0)
        for (size_t i = 0; i < k; i++) {
            d->fired++;
            if (d->plant_t0_ns == 0) {
                d->fired_before_start++;
                continue;
            }
            if (d->qn == STIM_DEV_QUEUE) {
                d->overflow++;
                continue;
            }
            f[i].t_ms = ((double)d->dev_t0_ns + f[i].t_ms * 1e6 - (double)d->plant_t0_ns) * 1e-6;
            d->q[d->qn++] = f[i];
        }
}

/* Under the lock: write what the device holds. */
static void dev_flush(stim_dev *d)
{
    const uint8_t *b;
    size_t n;
    while (d->master >= 0 && (n = fes_stim_device_output(&d->dev, &b)) > 0) {
        ssize_t w = write(d->master, b, n);
        if (w > 0) {
            fes_stim_device_consume(&d->dev, (size_t)w);
            continue;
        }
        if (w < 0 && (errno == EAGAIN || errno == EINTR))
            return;
        fes_stim_device_consume(&d->dev, n); /* nobody to hear it */
    }
}

static double dev_now_ms(const stim_dev *d)
{
    return (double)(rt_now_ns() - d->dev_t0_ns) * 1e-6;
}

static void *dev_main(void *arg)
{
    stim_dev *d = arg;
    uint8_t buf[512];
    for (;;) {
        pthread_mutex_lock(&d->mu);
        if (d->stop) {
            pthread_mutex_unlock(&d->mu);
            return NULL;
        }
        if (d->fault_armed && d->plant_t0_ns != 0) {
            (void)fes_stim_device_inject(&d->dev, d->fault,
                                         (double)(d->plant_t0_ns - d->dev_t0_ns) * 1e-6 +
                                             d->fault_ms);
            d->fault_armed = 0;
        }
        fes_stim_device_poll(&d->dev, dev_now_ms(d));
        dev_collect(d);
        dev_flush(d);
        if (d->dev.unplugged && !d->gone) {
            /* The cable comes out: the PC reads a hang-up. */
            fes_serial_pty_close(d->link, d->master, d->keep);
            d->master = d->keep = -1;
            d->gone = 1;
        }
        int fd = d->master;
        pthread_mutex_unlock(&d->mu);
        struct pollfd p = {fd, POLLIN, 0};
        int r = poll(&p, 1, 2);
        if (fd < 0 || r <= 0 || !(p.revents & POLLIN))
            continue;
        ssize_t k = read(fd, buf, sizeof buf);
        if (k <= 0)
            continue;
        pthread_mutex_lock(&d->mu);
        fes_stim_device_rx(&d->dev, dev_now_ms(d), buf, (size_t)k);
        dev_collect(d);
        dev_flush(d);
        pthread_mutex_unlock(&d->mu);
    }
}

int stim_dev_start(stim_dev *d, const char *cmd, fes_stim_proto proto, const char *link,
                   fes_stim_fault_kind fault, double fault_ms)
{
    memset(d, 0, sizeof *d);
    d->proto = proto;
    d->link = link;
    d->master = d->keep = -1;
    fes_error err;
    if (fes_serial_pty_open(link, proto, &d->master, &d->keep, d->warn, sizeof d->warn, &err) <
        0) {
        cli_error(cmd, &err);
        return FES_EXIT_USAGE;
    }
    d->dev_t0_ns = rt_now_ns();
    fes_stim_device_init(&d->dev, proto, 0.0);
    d->fault = fault;
    d->fault_ms = fault_ms;
    d->fault_armed = fault != FES_STIM_FAULT_NONE;
    if (d->fault_armed && fault_ms == 0) {
        /* At 0: from the start, before any session (a device that never
         * answers, never connected). */
        (void)fes_stim_device_inject(&d->dev, fault, 0.0);
        d->fault_armed = 0;
    }
    if (pthread_mutex_init(&d->mu, NULL) != 0 ||
        pthread_create(&d->th, NULL, dev_main, d) != 0) {
        cli_msg(cmd, "cannot start the simulated stimulator");
        fes_serial_pty_close(link, d->master, d->keep);
        return FES_EXIT_FAIL;
    }
    d->running = 1;
    return 0;
}

void stim_dev_session_start(stim_dev *d, int64_t t0_ns)
{
    pthread_mutex_lock(&d->mu);
    d->plant_t0_ns = t0_ns ? t0_ns : 1;
    pthread_mutex_unlock(&d->mu);
}

size_t stim_dev_take(stim_dev *d, fes_stim_fired *out, size_t cap)
{
    pthread_mutex_lock(&d->mu);
    size_t k = d->qn < cap ? d->qn : cap;
    if (k) {
        memcpy(out, d->q, k * sizeof *out);
        memmove(d->q, d->q + k, (d->qn - k) * sizeof *out);
        d->qn -= k;
    }
    pthread_mutex_unlock(&d->mu);
    return k;
}

void stim_dev_stop(stim_dev *d)
{
    if (!d->running)
        return;
    pthread_mutex_lock(&d->mu);
    d->stop = 1;
    pthread_mutex_unlock(&d->mu);
    pthread_join(d->th, NULL);
    pthread_mutex_destroy(&d->mu);
    d->running = 0;
    if (!d->gone)
        fes_serial_pty_close(d->link, d->master, d->keep);
    d->master = d->keep = -1;
}
