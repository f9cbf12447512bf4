/*
 * record_view.h - what `fes record` adds around its session for the live
 * view (--view, --view-file: cli/view.h, docs/view.md) and the figure at
 * its end (--plot, cli/plot.h): each pulse as it is delivered, on one time
 * base for the whole session (ms since the session's start), the states
 * (running at each train, resting between trains, then done, stopped or
 * fault with the reason), and the session drawn at its end.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_RECORD_VIEW_H
#define FES_CLI_RECORD_VIEW_H

#include <stddef.h>

#include "view.h"

/* The view and the figure of one recording session (both optional). */
typedef struct record_view {
    view *v;              /* NULL without --view */
    const char *plot;     /* --plot FILE or NULL */
    double *t_ms, *force_n, *current_ma; /* every pulse, for the figure */
    size_t n, cap;        /* pulses kept so far, room for */
    size_t k;             /* pulses delivered so far (the events' k) */
} record_view;

/* Help lines of --view, --view-file and --plot for fes record. */
extern const char record_view_help[];

/*
 * Start: the view at a (NULL: none) with view_file (NULL: none), for a
 * session of `pulses` pulses at least period_ms [ms] apart, with settings
 * (a jansson object, stolen); room for the figure's pulses when plot is
 * not NULL. 0, or the exit code after a message "fes CMD: ...".
 */
int record_view_open(record_view *rv, const char *cmd, const view_addr *a,
                     const char *view_file, size_t pulses, double period_ms, void *settings,
                     const char *plot);

/* One pulse delivered at t_ms [ms since the session's start], the latest
 * force force_n [N] (NAN: no sample yet), its current [mA] and width [us].
 * Never blocks, allocates nothing. */
void record_view_pulse(record_view *rv, double t_ms, double force_n, double current_ma,
                       double width_us);

/*
 * End with the command's exit code rc (0 done, above 128 stopped, else
 * fault) and reason (NULL or "": none): the final state to the browsers,
 * the figure drawn (--plot), the view closed, everything freed. Returns
 * rc, or 1 if rc was 0 and the figure failed (after a message).
 */
int record_view_end(record_view *rv, const char *cmd, int rc, const char *reason);

#endif
