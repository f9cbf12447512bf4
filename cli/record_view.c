/*
 * record_view.c - `fes record`'s live view and figure (cli/record_view.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "record_view.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "plot.h"

const char record_view_help[] =
    "  --view ADDR:PORT  watch the session live in a browser and stop it from there\n"
    "                    (docs/view.md): a loopback address only (localhost,\n"
    "                    127.x.y.z, [::1]), port 0 a free one; the URL with its\n"
    "                    token goes to stderr as 'view: http://...'; the Stop\n"
    "                    button ends the session as SIGINT does (exit 130)\n"
    "  --view-file F     also write that URL to F (mode 600)\n"
    "  --plot FILE       draw the session at its end (force and current of each\n"
    "                    pulse, on the session's time) as FILE.png or FILE.svg,\n"
    "                    with gnuplot (FILE.gp too)\n";

int record_view_open(record_view *rv, const char *cmd, const view_addr *a,
                     const char *view_file, size_t pulses, double period_ms, void *settings,
                     const char *plot)
{
    memset(rv, 0, sizeof *rv);
    rv->plot = plot;
    if (plot && pulses) {
        rv->t_ms = malloc(pulses * sizeof *rv->t_ms);
        rv->force_n = malloc(pulses * sizeof *rv->force_n);
        rv->current_ma = malloc(pulses * sizeof *rv->current_ma);
        if (!rv->t_ms || !rv->force_n || !rv->current_ma) {
            json_decref(settings);
            rv->plot = NULL; /* nothing to draw: only freed */
            record_view_end(rv, cmd, 0, NULL);
            cli_msg(cmd, "out of memory");
            return FES_EXIT_FAIL;
        }
        rv->cap = pulses;
    }
    if (!a) {
        json_decref(settings);
        return 0;
    }
    int rc;
    /* every pulse, and two states a train and the last one: room for all */
    rv->v = view_open(cmd, a, view_file, 2 * pulses + 64, period_ms, settings, &rc);
    if (!rv->v) {
        rv->plot = NULL;
        record_view_end(rv, cmd, 0, NULL);
        return rc;
    }
    return 0;
}

void record_view_pulse(record_view *rv, double t_ms, double force_n, double current_ma,
                       double width_us)
{
    if (rv->n < rv->cap) {
        rv->t_ms[rv->n] = t_ms;
        rv->force_n[rv->n] = force_n;
        rv->current_ma[rv->n] = current_ma;
        rv->n++;
    }
    view_event e;
    memset(&e, 0, sizeof e);
    e.kind = VIEW_EV_PULSE;
    e.k = rv->k++;
    e.t_ms = t_ms;
    e.force_n = force_n;
    e.ref_n = NAN; /* open loop: no reference */
    e.current_ma = current_ma;
    e.width_us = width_us;
    e.age_ms = NAN;
    view_push(rv->v, &e);
}

/* The figure: force and current of each pulse against the session's time. */
static int draw(const record_view *rv, const char *cmd)
{
    char *d = NULL;
    size_t len = 0;
    FILE *fp = open_memstream(&d, &len);
    if (!fp) {
        cli_msg(cmd, "--plot: out of memory");
        return 1;
    }
    fputs("$p << EOD\n", fp);
    for (size_t i = 0; i < rv->n; i++)
        fprintf(fp, "%.10g %.10g %.10g\n", rv->t_ms[i] / 1e3,
                isfinite(rv->force_n[i]) ? rv->force_n[i] : 0.0, rv->current_ma[i]);
    fputs("EOD\n", fp);
    int bad = ferror(fp);
    if (fclose(fp) != 0 || bad) {
        free(d);
        cli_msg(cmd, "--plot: out of memory");
        return 1;
    }
    static const char body[] =
        "set multiplot layout 2,1\n"
        "set title 'fes record: the force at each pulse'\n"
        "set xlabel 'time since the session start [s]'\nset ylabel 'force [N]'\n"
        "set key top left\nset grid\n"
        "plot $p using 1:2 with linespoints pt 7 ps 0.4 title 'force'\n"
        "set title 'current of each pulse'\nset ylabel 'current [mA]'\n"
        "plot $p using 1:3 with impulses lw 1.5 title 'current'\n"
        "unset multiplot\n";
    int rc = plot_file_report(cmd, "--plot", rv->plot, 900, 700, d, body);
    free(d);
    return rc;
}

int record_view_end(record_view *rv, const char *cmd, int rc, const char *reason)
{
    if (rv->v) {
        view_state s = rc == FES_EXIT_OK ? VIEW_DONE : rc > 128 ? VIEW_STOPPED : VIEW_FAULT;
        view_push_state(rv->v, s, "%s",
                        reason && reason[0]  ? reason
                        : s == VIEW_DONE     ? "every train recorded"
                        : s == VIEW_STOPPED ? "stopped"
                                             : "the session did not open");
    }
    if (rv->plot && rv->cap && !rv->n)
        cli_msg(cmd, "--plot %s: no pulse was delivered: nothing drawn", rv->plot);
    else if (rv->plot && rv->cap && draw(rv, cmd) != 0 && rc == FES_EXIT_OK)
        rc = FES_EXIT_FAIL;
    view_close(rv->v);
    free(rv->t_ms), free(rv->force_n), free(rv->current_ma);
    memset(rv, 0, sizeof *rv);
    return rc;
}
