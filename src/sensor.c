/*
 * sensor.c - the force sensor's line parser (fes/sensor.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes/sensor.h"

#include "fes_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int fes_sensor_init(fes_sensor_parser *p, double delay_ms, fes_error *err)
{
    if (!(isfinite(delay_ms) && delay_ms >= 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "sensor delay %g ms: must be finite and >= 0", delay_ms);
    memset(p, 0, sizeof *p);
    p->delay_ms = delay_ms;
    p->last_ms = -FES_INF;
    return FES_OK;
}

static int digits(const char *s, size_t n, size_t *i)
{
    size_t i0 = *i;
    while (*i < n && s[*i] >= '0' && s[*i] <= '9')
        (*i)++;
    return *i > i0;
}

int fes_sensor_line(const char *s, size_t n, double *value)
{
    if (n > 0 && s[n - 1] == '\r')
        n--;
    size_t i = 0;
    while (i < n && s[i] == ' ')
        i++;
    size_t start = i;
    if (i < n && (s[i] == '+' || s[i] == '-')) {
        i++;
        if (s[start] == '+')
            start = i; /* strtod reads "+1" too, but "+-1" must not pass */
    }
    if (!digits(s, n, &i))
        return 0;
    if (i < n && s[i] == '.') {
        i++;
        if (!digits(s, n, &i))
            return 0;
    }
    if (i < n && (s[i] == 'e' || s[i] == 'E')) {
        i++;
        if (i < n && (s[i] == '+' || s[i] == '-'))
            i++;
        if (!digits(s, n, &i))
            return 0;
    }
    if (i != n || n - start > FES_SENSOR_LINE_MAX)
        return 0;
    char buf[FES_SENSOR_LINE_MAX + 1];
    memcpy(buf, s + start, n - start);
    buf[n - start] = '\0';
    double v = strtod(buf, NULL);
    if (!isfinite(v))
        return 0; /* 1e999 */
    *value = v;
    return 1;
}

size_t fes_sensor_feed(fes_sensor_parser *p, const char *data, size_t n, double now_ms,
                       fes_sensor_fn fn, void *ctx)
{
    size_t given = 0;
    for (size_t i = 0; i < n; i++) {
        char c = data[i];
        if (c != '\n') {
            if (p->len < FES_SENSOR_LINE_MAX + 1)
                p->line[p->len++] = c;
            else
                p->overlong = 1;
            continue;
        }
        double v;
        /* the '\r' of "\r\n" may take the last byte of the buffer */
        size_t len = p->len;
        int ok = !p->overlong && (len <= FES_SENSOR_LINE_MAX ||
                                  (len == FES_SENSOR_LINE_MAX + 1 && p->line[len - 1] == '\r'));
        ok = ok && fes_sensor_line(p->line, len, &v);
        p->len = 0;
        p->overlong = 0;
        if (!ok) {
            p->bad_lines++;
            continue;
        }
        double t = now_ms - p->delay_ms;
        if (!(t >= p->last_ms + FES_SENSOR_STAMP_STEP_MS))
            t = p->last_ms + FES_SENSOR_STAMP_STEP_MS;
        p->last_ms = t;
        p->readings++;
        given++;
        if (fn)
            fn(ctx, t, v);
    }
    return given;
}
