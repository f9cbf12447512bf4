/*
 * view.h - the live view of a session (`--view ADDR:PORT`, docs/view.md):
 * an HTTP server on a loopback address, in threads of its own (through
 * libmicrohttpd), serving one page (embedded in the binary: the page, its
 * script and style, uPlot), the session's events as Server-Sent Events
 * (/events), its settings and counters (/state) and a Stop (/stop).
 *
 * The session's side is one call per event, view_push: it copies the event
 * into a bounded lock-free queue (cli/view_queue.h) and returns; it never
 * blocks, waits, locks or allocates, and when the queue is full the event
 * is dropped and counted. The view's own thread takes the events every
 * 10 ms into the session's history (a ring of at least the last 10
 * minutes), from which every browser is served at its own pace: a late one
 * gets the history first, a slow, stuck or closed one loses events, never
 * a pulse or a deadline of the loop.
 *
 * Every session command uses it the same way (`fes run`, `fes record`):
 * view_open before the session (prints the URL, writes
 * --view-file), view_push for each pulse and each change of state
 * (waiting, running, resting, then done, stopped or fault), view_close at
 * the end (the final state reaches the browsers, ~0.5 s at most, then the
 * server closes). A Stop from the page sends SIGINT to the process, so the
 * session ends exactly as on Ctrl-C.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_VIEW_H
#define FES_CLI_VIEW_H

#include <stddef.h>

#include "view_queue.h"
#include "view_req.h"

typedef struct view view;

/* 1 if this fes was built with the view (libmicrohttpd found). */
int view_available(void);

/*
 * Start the view on address a (view_parse_addr), for a session of about
 * `events` events (the history keeps them all, or the last 10 minutes'
 * worth at period_ms [ms] when that is fewer, never fewer than that), with
 * `settings` (a jansson object, stolen: /state shows it). Prints
 * "view: http://HOST:PORT/?token=T" on stderr and, with view_file, writes
 * that line to it (mode 600, whole or not at all). The state is `waiting`.
 * Returns the view, or NULL after one message "fes CMD: ..." (*rc: 2 for
 * a bad file or address in use, 1 otherwise).
 */
view *view_open(const char *cmd, const view_addr *a, const char *view_file, size_t events,
                double period_ms, void *settings, int *rc);

/* The session's side: hand one event to the view. Never blocks; NULL v is
 * a no-op. Returns 1 taken, 0 dropped (the queue was full). */
int view_push(view *v, const view_event *e);

/* view_push of a state change with its reason (a printf format). */
void view_push_state(view *v, view_state s, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Nonzero once a Stop came from the page. */
int view_stop_requested(const view *v);

/* End: the events pushed so far (the final state among them) go out to
 * every browser that reads, for 0.5 s at most, then the server stops and
 * everything is freed. NULL is a no-op. */
void view_close(view *v);

#endif
