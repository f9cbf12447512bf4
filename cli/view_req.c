/*
 * view_req.c - the live view's pure checks: the loopback address, the
 * token, and the verdict on a request (cli/view_req.h). Fuzzed by
 * fuzz/fuzz_view.c.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "view_req.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

/* A decimal port, 0-65535, the whole of s[0..len). */
static int parse_port(const char *s, size_t len, unsigned *port)
{
    if (len == 0 || len > 5)
        return -1;
    unsigned v = 0;
    for (size_t i = 0; i < len; i++) {
        if (s[i] < '0' || s[i] > '9')
            return -1;
        v = v * 10 + (unsigned)(s[i] - '0');
    }
    if (v > 65535)
        return -1;
    *port = v;
    return 0;
}

/* The host part h[0..len) names a loopback address: *family 4 or 6 and the
 * numeric form in bind (size n). 1 loopback, 0 another address, -1 not an
 * address at all. */
static int loopback_host(const char *h, size_t len, int *family, char *bind, size_t n)
{
    char buf[64];
    if (len == 0 || len >= sizeof buf)
        return -1;
    memcpy(buf, h, len);
    buf[len] = '\0';
    if (strcasecmp(buf, "localhost") == 0) {
        *family = 4;
        snprintf(bind, n, "127.0.0.1");
        return 1;
    }
    if (buf[0] == '[') {
        if (len < 3 || buf[len - 1] != ']')
            return -1;
        buf[len - 1] = '\0';
        struct in6_addr a6;
        if (inet_pton(AF_INET6, buf + 1, &a6) != 1)
            return -1;
        *family = 6;
        snprintf(bind, n, "%s", buf + 1);
        return memcmp(&a6, &in6addr_loopback, sizeof a6) == 0;
    }
    struct in_addr a4;
    if (inet_pton(AF_INET, buf, &a4) != 1)
        return -1;
    *family = 4;
    snprintf(bind, n, "%s", buf);
    return ((const unsigned char *)&a4.s_addr)[0] == 127;
}

int view_parse_addr(const char *arg, view_addr *a, char *why, size_t n)
{
    memset(a, 0, sizeof *a);
    /* the port's colon: after the bracket of an IPv6 address, else the last */
    const char *colon = strrchr(arg, ':');
    if (arg[0] == '[') {
        const char *close = strchr(arg, ']');
        colon = close && close[1] == ':' ? close + 1 : NULL;
    }
    if (!colon || colon == arg) {
        snprintf(why, n, "'%.80s' is not ADDR:PORT", arg);
        return -1;
    }
    size_t hlen = (size_t)(colon - arg);
    if (parse_port(colon + 1, strlen(colon + 1), &a->port) < 0) {
        snprintf(why, n, "'%.80s': the port '%.20s' is not a number 0-65535", arg, colon + 1);
        return -1;
    }
    int lb = loopback_host(arg, hlen, &a->family, a->bind, sizeof a->bind);
    if (lb < 0) {
        snprintf(why, n,
                 "'%.80s' is not ADDR:PORT with a loopback ADDR (localhost, 127.x.y.z, [::1])",
                 arg);
        return -1;
    }
    if (lb == 0) {
        snprintf(why, n,
                 "'%.*s' is not a loopback address: the view serves this machine only "
                 "(localhost, 127.0.0.0/8, [::1])",
                 (int)(hlen < 80 ? hlen : 80), arg);
        return -1;
    }
    memcpy(a->host, arg, hlen);
    a->host[hlen] = '\0';
    return 0;
}

int view_token_equal(const char *t, const char *s, size_t len)
{
    /* The length is no secret (always VIEW_TOKEN_HEX); the bytes are: no
     * early exit on the first difference. */
    unsigned char d = len == VIEW_TOKEN_HEX ? 0 : 1;
    for (size_t i = 0; i < VIEW_TOKEN_HEX; i++)
        d |= (unsigned char)(t[i] ^ (i < len ? s[i] : 0));
    return d == 0;
}

/* A Host header naming a loopback host with the view's port. */
static int host_ok(const view_keys *k, const char *host)
{
    size_t len = strlen(host);
    const char *colon = NULL;
    /* the port's colon: the last one, after a bracketed address */
    for (size_t i = len; i-- > 0;) {
        if (host[i] == ':') {
            colon = host + i;
            break;
        }
        if (host[i] == ']')
            break;
    }
    unsigned port = 80;
    size_t hlen = len;
    if (colon) {
        hlen = (size_t)(colon - host);
        if (parse_port(colon + 1, len - hlen - 1, &port) < 0)
            return 0;
    }
    int family;
    char bind[64];
    return port == k->port && loopback_host(host, hlen, &family, bind, sizeof bind) == 1;
}

static const struct {
    const char *path;
    const char *method;
    view_route route;
} routes[] = {
    {"/", "GET", VIEW_PAGE},
    {"/view.js", "GET", VIEW_SCRIPT},
    {"/view.css", "GET", VIEW_STYLE},
    {"/uplot.min.js", "GET", VIEW_UPLOT_JS},
    {"/uplot.min.css", "GET", VIEW_UPLOT_CSS},
    {"/events", "GET", VIEW_EVENTS},
    {"/state", "GET", VIEW_STATE},
    {"/stop", "POST", VIEW_STOP},
};

view_route view_check(const view_keys *k, const char *method, const char *target,
                      const char *origin, const char *host)
{
    if (!method || !target || target[0] != '/')
        return VIEW_FORBIDDEN;
    for (const char *p = target; *p; p++)
        if ((unsigned char)*p <= 0x20 || (unsigned char)*p >= 0x7f || *p == '#')
            return VIEW_FORBIDDEN;
    /* Who asks: a loopback Host with our port, an Origin that is that Host. */
    if (host && !host_ok(k, host))
        return VIEW_FORBIDDEN;
    if (origin) {
        if (!host || strncmp(origin, "http://", 7) != 0 || strcmp(origin + 7, host) != 0)
            return VIEW_FORBIDDEN;
    }
    /* The token: one `token` parameter, exactly ours. */
    const char *q = strchr(target, '?');
    size_t plen = q ? (size_t)(q - target) : strlen(target);
    int tokens = 0, good = 0;
    if (q) {
        for (const char *p = q + 1; *p;) {
            const char *amp = strchr(p, '&');
            size_t len = amp ? (size_t)(amp - p) : strlen(p);
            if (len >= 5 && strncmp(p, "token", 5) == 0 && (len == 5 || p[5] == '=')) {
                tokens++;
                good = len > 6 && view_token_equal(k->token, p + 6, len - 6);
            }
            p += len;
            if (*p == '&')
                p++;
        }
    }
    if (tokens != 1 || !good)
        return VIEW_FORBIDDEN;
    for (size_t i = 0; i < sizeof routes / sizeof routes[0]; i++) {
        if (strlen(routes[i].path) == plen && strncmp(routes[i].path, target, plen) == 0)
            return strcmp(routes[i].method, method) == 0 ? routes[i].route : VIEW_BAD_METHOD;
    }
    return VIEW_NOT_FOUND;
}

const char *view_route_name(view_route r)
{
    static const char *const names[] = {"forbidden", "not_found", "bad_method", "page",
                                        "script",    "style",     "uplot_js",   "uplot_css",
                                        "events",    "state",     "stop"};
    return (unsigned)r < sizeof names / sizeof names[0] ? names[r] : "?";
}
