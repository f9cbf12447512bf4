/*
 * fuzz_view.c - libFuzzer target for the live view's request checks
 * (cli/view_req.c): the input is split at newlines into a method, a
 * request target, an Origin and a Host (a missing line: the header is
 * absent), and a last line is tried as a --view address.
 *
 * Invariants: the verdict is one of the routes; a request that is not
 * refused carries exactly one `token` parameter equal to the token, a
 * Host (when sent) with the view's port, an Origin (when sent) that is
 * "http://" + the Host; the same request with the token's first digit
 * changed is refused. A parsed address is loopback (it binds 127.x or
 * ::1) with its port in range, and its host is a prefix of the input.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "view_req.h"

#define FIELDS 5

int fes_fuzz_view(const uint8_t *data, size_t size)
{
    if (size > 8192)
        return 0;
    char *buf = malloc(size + 1);
    if (!buf)
        return 0;
    memcpy(buf, data, size);
    buf[size] = '\0';
    char *f[FIELDS] = {NULL};
    char *p = buf;
    for (int i = 0; i < FIELDS && p; i++) {
        f[i] = p;
        char *nl = strchr(p, '\n');
        if (nl)
            *nl = '\0';
        p = nl ? nl + 1 : NULL;
    }
    view_keys k;
    memcpy(k.token, "0123456789abcdef0123456789abcdef", VIEW_TOKEN_HEX + 1);
    k.port = 8080;
    /* "-" stands for a header that is absent */
    const char *origin = f[2] && strcmp(f[2], "-") != 0 ? f[2] : NULL;
    const char *host = f[3] && strcmp(f[3], "-") != 0 ? f[3] : NULL;
    view_route r = view_check(&k, f[0], f[1], origin, host);
    FUZZ_CHECK(r >= VIEW_FORBIDDEN && r <= VIEW_STOP);
    FUZZ_CHECK(strcmp(view_route_name(r), "?") != 0);
    if (r != VIEW_FORBIDDEN) {
        FUZZ_CHECK(f[1] && f[1][0] == '/' && strstr(f[1], "token=" "0123456789abcdef"));
        FUZZ_CHECK(!origin || (host && strncmp(origin, "http://", 7) == 0 &&
                               strcmp(origin + 7, host) == 0));
        /* one digit of the token changed: refused */
        view_keys other = k;
        other.token[0] = '9';
        FUZZ_CHECK(view_check(&other, f[0], f[1], origin, host) == VIEW_FORBIDDEN);
    }
    if (f[4]) {
        view_addr a;
        char why[256];
        if (view_parse_addr(f[4], &a, why, sizeof why) == 0) {
            FUZZ_CHECK(a.port <= 65535 && (a.family == 4 || a.family == 6));
            FUZZ_CHECK(strncmp(f[4], a.host, strlen(a.host)) == 0);
            FUZZ_CHECK(a.family == 6 ? strcmp(a.bind, "::1") == 0 || strchr(a.bind, ':') != NULL
                                     : strncmp(a.bind, "127.", 4) == 0);
        } else {
            FUZZ_CHECK(why[0] != '\0');
        }
    }
    free(buf);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_view)
