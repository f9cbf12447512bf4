/*
 * sensor_line.c - a force sensor's serial line (cli/sensor_line.h): the
 * spec, the opening and the reads, shared by `fes record` and `fes run`.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "fes/serial.h"
#include "sensor_line.h"

int sensor_line_parse(sensor_line *s, const char *cmd, const char *arg)
{
    s->fd = -1;
    if (strncmp(arg, "serial:", 7) != 0 || !arg[7]) {
        cli_msg(cmd, "--sensor: '%s' is not serial:PATH[@BAUD]", arg);
        return -1;
    }
    snprintf(s->path, sizeof s->path, "%s", arg + 7);
    char *at = strrchr(s->path, '@');
    s->baud = SENSOR_LINE_BAUD;
    if (at) {
        char *end;
        errno = 0;
        unsigned long b = strtoul(at + 1, &end, 10);
        if (!at[1] || *end || errno || b > 100000000ul || !fes_serial_baud_ok((unsigned)b)) {
            cli_msg(cmd, "--sensor: baud rate '%s' is not one this system can set", at + 1);
            return -1;
        }
        s->baud = (unsigned)b;
        *at = '\0';
    }
    if (!s->path[0]) {
        cli_msg(cmd, "--sensor: '%s' has no path", arg);
        return -1;
    }
    return 0;
}

int sensor_line_open(sensor_line *s, const char *cmd, fes_error *err)
{
    fes_serial_settings ss = {s->baud, 'N', 1u, 0};
    char warn[256];
    if (fes_serial_open_line(s->path, &ss, &s->fd, warn, sizeof warn, err) < 0)
        return -1;
    if (warn[0])
        cli_msg(cmd, "warning: %s: %s", s->path, warn);
    return 0;
}

int sensor_line_read(sensor_line *s, double now_ms, fes_sensor_fn fn, void *ctx, char *why,
                     size_t n)
{
    char buf[4096];
    for (;;) {
        ssize_t k = read(s->fd, buf, sizeof buf);
        if (k > 0) {
            fes_sensor_feed(&s->p, buf, (size_t)k, now_ms, fn, ctx);
            continue;
        }
        if (k < 0 && (errno == EAGAIN || errno == EINTR))
            return 0;
        if (k == 0) {
            struct pollfd p = {s->fd, POLLIN, 0};
            if (poll(&p, 1, 0) <= 0 || !(p.revents & (POLLHUP | POLLERR)))
                return 0;
        }
        snprintf(why, n, "force sensor lost on %s: %s", s->path,
                 k < 0 ? strerror(errno) : "hang-up");
        return -1;
    }
}

void sensor_line_close(sensor_line *s)
{
    if (s->fd >= 0)
        close(s->fd);
    s->fd = -1;
}
