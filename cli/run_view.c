/*
 * run_view.c - `fes run`'s live view and figure (cli/run_view.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "run_view.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "plot.h"

const char run_view_help[] =
    "  --view ADDR:PORT  watch the session live in a browser and stop it from there\n"
    "                    (docs/view.md): a loopback address only (localhost,\n"
    "                    127.x.y.z, [::1]), port 0 a free one; the URL with its\n"
    "                    token goes to stderr as 'view: http://...'\n"
    "  --view-file F     also write that URL to F (mode 600)\n"
    "  --plot FILE       draw the session at its end (force, reference, current per\n"
    "                    pulse) as FILE.png or FILE.svg, with gnuplot (FILE.gp too)\n"
    "  (the --json summary also counts late_pulses: pulses sent after t_k + --hold)\n";


int run_view_open(run_view *rv, const run *x, const view_addr *a, const char *view_file,
                  const char *ref_arg, double end_ms, size_t planned, const char *stim, int nmpc)
{
    const cli_loop *l = x->l;
    json_t *set = json_pack("{s:s,s:s,s:f,s:f,s:I,s:f,s:f,s:s?,s:s,s:s}", "model",
                            l->model ? l->model : "", "ref", ref_arg, "period_ms",
                            l->ctl.period_ms, "end_ms", end_ms, "pulses_planned",
                            (json_int_t)planned, "i_max_ma", l->i_max_ma, "watchdog_ms",
                            x->watchdog_ms, "stimulator", stim, "controller",
                            nmpc ? "nmpc" : "pid", "force_from", x->link->where);
    int rc;
    if (!set) {
        cli_msg(x->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    /* every pulse, the zero command, the states */
    rv->v = view_open(x->cmd, a, view_file, planned + 2, l->ctl.period_ms, set, &rc);
    return rv->v ? 0 : rc;
}

void run_view_end(run_view *rv, const fes_session *s, int rc)
{
    fes_session_end end = fes_session_get_end(s);
    const char *msg = fes_session_message(s);
    view_push_state(rv->v,
                    rc == FES_EXIT_OK ? VIEW_DONE
                    : rc > 128        ? VIEW_STOPPED
                                      : VIEW_FAULT,
                    "%s%s%s", fes_session_end_name(end), msg[0] ? ": " : "", msg);
}

int run_late_json(const run *x, const run_view *rv, void *summary)
{
    size_t late = 0;
    for (size_t i = 0; i < x->nrows; i++)
        late += (size_t)run_row_late(&x->rows[i], rv->late_ms);
    return json_object_set_new(summary, "late_pulses", json_integer((json_int_t)late));
}

int run_row_late(const row *r, double late_ms)
{
    return !r->zero && (double)(r->sent_ns - r->c.deadline_ns) > late_ms * 1e6;
}

void run_view_rows(const run *x, run_view *rv)
{
    for (; rv->v && rv->shown < x->nrows; rv->shown++) {
        const row *r = &x->rows[rv->shown];
        if (rv->shown == 0 && !r->zero)
            view_push_state(rv->v, VIEW_RUNNING, "running");
        view_event e;
        memset(&e, 0, sizeof e);
        e.kind = r->zero ? VIEW_EV_ZERO : VIEW_EV_PULSE;
        e.k = r->c.k;
        e.t_ms = r->c.t_ms;
        e.force_n = r->c.force_n;
        e.ref_n = r->c.ref_n;
        e.current_ma = r->c.current_ma;
        e.width_us = r->width_us;
        e.age_ms = r->zero ? (double)NAN : r->c.t_ms - r->c.sample.t_ms;
        e.late = run_row_late(r, rv->late_ms);
        view_push(rv->v, &e);
    }
}

/* Append to a growing buffer (*b, *len, *cap); -1 when out of memory. */
static int put(char **b, size_t *len, size_t *cap, const char *fmt, double a, double c)
{
    char line[96];
    int n = snprintf(line, sizeof line, fmt, a, c);
    if (n < 0)
        return -1;
    if (*len + (size_t)n + 1 > *cap) {
        size_t nc = (*cap ? *cap * 2 : 4096) + (size_t)n;
        char *nb = realloc(*b, nc);
        if (!nb)
            return -1;
        *b = nb;
        *cap = nc;
    }
    memcpy(*b + *len, line, (size_t)n + 1);
    *len += (size_t)n;
    return 0;
}

int run_plot(const run *x, const char *path)
{
    char *d = NULL;
    size_t len = 0, cap = 0;
    int bad = put(&d, &len, &cap, "$force << EOD\n", 0, 0);
    for (size_t i = 0; i < x->nrows && !bad; i++)
        if (!x->rows[i].zero)
            bad = put(&d, &len, &cap, "%.10g %.10g", x->rows[i].c.t_ms / 1e3,
                      x->angle ? x->rows[i].c.theta_deg : x->rows[i].c.force_n) ||
                  put(&d, &len, &cap, " %.10g\n",
                      x->angle ? x->rows[i].c.ref_deg : x->rows[i].c.ref_n, 0);
    bad = bad || put(&d, &len, &cap, "EOD\n$current << EOD\n", 0, 0);
    for (size_t i = 0; i < x->nrows && !bad; i++)
        bad = put(&d, &len, &cap, "%.10g %.10g\n", x->rows[i].c.t_ms / 1e3,
                  x->rows[i].c.current_ma);
    bad = bad || put(&d, &len, &cap, "EOD\n", 0, 0);
    if (bad) {
        free(d);
        cli_msg(x->cmd, "--plot: out of memory");
        return 1;
    }
    /* the upper panel: the force, or in the angle loop the knee's flexion at
     * each pulse; the lower: the current */
    static const char top_force[] =
        "set title 'fes run: force and reference'\n"
        "set xlabel 'time [s]'\nset ylabel 'force [N]'\nset key top left\nset grid\n"
        "plot $force using 1:2 with lines lw 2 title 'force', ";
    static const char top_angle[] =
        "set title 'fes run: knee angle and reference'\n"
        "set xlabel 'time [s]'\nset ylabel 'knee flexion [deg]'\nset key top right\nset grid\n"
        "plot $force using 1:2 with lines lw 2 title 'angle', ";
    static const char rest[] =
        "$force using 1:3 with steps dt 2 lw 1.5 title 'reference'\n"
        "set title 'current of each pulse'\nset ylabel 'current [mA]'\n"
        "plot $current using 1:2 with impulses lw 1.5 title 'current'\n"
        "unset multiplot\n";
    char body[sizeof top_angle + sizeof rest + 32];
    snprintf(body, sizeof body, "set multiplot layout 2,1\n%s%s", x->angle ? top_angle : top_force,
             rest);
    char why[256];
    int rc = plot_file(path, 900, 700, d, body, why, sizeof why);
    free(d);
    if (rc != 0) {
        cli_msg(x->cmd, "--plot %s: %s", path, why);
        return 1;
    }
    return 0;
}
