/*
 * view_req.h - the live view's pure checks (cli/view.c serves them): the
 * --view address (loopback only), the token's comparison, and the verdict
 * on one HTTP request from its method, its raw request target (path and
 * query string), its Origin and its Host. No I/O, no allocation: the fuzz
 * target fuzz/fuzz_view.c and tests/test_view.c drive these directly.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_VIEW_REQ_H
#define FES_CLI_VIEW_REQ_H

#include <stddef.h>

/* The token: 128 random bits as 32 lowercase hex digits. */
#define VIEW_TOKEN_HEX 32

/* A --view address, parsed: host as written in the URL ("127.0.0.1",
 * "localhost", "[::1]"), the literal to bind ("127.0.0.1", "::1"), the
 * family (4 or 6), the port (0: a free one). */
typedef struct view_addr {
    char host[64];  /* as in the URL and the Origin */
    char bind[64];  /* numeric address to bind */
    int family;     /* 4 or 6 */
    unsigned port;  /* 0-65535 */
} view_addr;

/* Parse ADDR:PORT (localhost, 127.0.0.0/8 in dotted quads, [::1]). Returns
 * 0, or -1 with a message in why (size n) naming the value: not loopback,
 * no port, a port out of range, malformed. */
int view_parse_addr(const char *arg, view_addr *a, char *why, size_t n);

/* What a request gets. */
typedef enum view_route {
    VIEW_FORBIDDEN = 0, /* 403, empty body: no token, a wrong one, a foreign Origin or Host */
    VIEW_NOT_FOUND,     /* 404: a good token, no such resource */
    VIEW_BAD_METHOD,    /* 405: a good token, the wrong method */
    VIEW_PAGE,          /* GET /               the page */
    VIEW_SCRIPT,        /* GET /view.js        the page's script */
    VIEW_STYLE,         /* GET /view.css       the page's style */
    VIEW_UPLOT_JS,      /* GET /uplot.min.js   the chart library */
    VIEW_UPLOT_CSS,     /* GET /uplot.min.css  its style */
    VIEW_EVENTS,        /* GET /events         the SSE stream */
    VIEW_STATE,         /* GET /state          settings and counters */
    VIEW_STOP           /* POST /stop          end the session as SIGINT does */
} view_route;

/* The view's own identity for the checks: its token (VIEW_TOKEN_HEX
 * characters, NUL-terminated) and its port. */
typedef struct view_keys {
    char token[VIEW_TOKEN_HEX + 1];
    unsigned port;
} view_keys;

/*
 * The verdict on one request: method ("GET", "POST", ...), target (the raw
 * request target: "/path?query", origin-form only), origin and host (the
 * headers' values, NULL when absent). The token must be the query's one
 * `token` parameter, exactly (no percent-encoding), compared in constant
 * time; a Host must name a loopback host with the view's port (a page of
 * another site rebinding its name to 127.0.0.1 is refused before the token
 * is even looked at); an Origin, when sent, must be "http://" + that Host.
 * Any failure of these is VIEW_FORBIDDEN, whatever the path.
 */
view_route view_check(const view_keys *k, const char *method, const char *target,
                      const char *origin, const char *host);

/* The token's comparison: 1 if s (NUL-terminated, any length) equals the
 * VIEW_TOKEN_HEX-character token t; the time taken does not depend on
 * where they differ. */
int view_token_equal(const char *t, const char *s, size_t len);

/* The route's name ("page", "events", ...), for messages and tests. */
const char *view_route_name(view_route r);

#endif
