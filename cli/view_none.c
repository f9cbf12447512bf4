/*
 * view_none.c - the live view in a build without libmicrohttpd (CMake
 * compiles this instead of view.c): --view is refused with a message that
 * says why, before any session starts.
 *
 * SPDX-License-Identifier: MIT
 */
#include <jansson.h>

#include "cli.h"
#include "view.h"

int view_available(void) { return 0; }

view *view_open(const char *cmd, const view_addr *a, const char *view_file, size_t events,
                double period_ms, void *settings, int *rc)
{
    (void)a;
    (void)view_file;
    (void)events;
    (void)period_ms;
    json_decref(settings);
    cli_msg(cmd, "--view: this fes was built without libmicrohttpd (scripts/deps.sh installs "
                 "libmicrohttpd-dev; then rebuild)");
    *rc = FES_EXIT_USAGE;
    return NULL;
}

int view_push(view *v, const view_event *e)
{
    (void)v;
    (void)e;
    return 1;
}

void view_push_state(view *v, view_state s, const char *fmt, ...)
{
    (void)v;
    (void)s;
    (void)fmt;
}

int view_stop_requested(const view *v)
{
    (void)v;
    return 0;
}

void view_close(view *v) { (void)v; }
