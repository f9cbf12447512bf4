/*
 * study_session.c - part 1 of `fes study`: a long session of the on/off
 * train on the fatiguing plant, burst by burst (fes_burst_run): the
 * trace, the peak force of each burst and the fatigue states at its start,
 * as CSVs, study.json's "session", a table and a figure.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/study.h"
#include "study.h"

typedef struct every_ctx {
    FILE *f;
    double every_ms;
} every_ctx;

static int session_row(const fes_sample *x, void *vctx)
{
    every_ctx *c = vctx;
    if (fmod(x->t_ms, c->every_ms) != 0.0)
        return 0;
    fprintf(c->f, "%.10g,%.10g,%.10g,%.10g,%.10g\n", 1e-3 * x->t_ms, x->force_n, x->A,
            x->tau1_ms, x->Km);
    return 0;
}

int study_session(study *s)
{
    const char *cmd = s->cmd;
    size_t nb = fes_study_scaled(FES_STUDY_SESSION_BURSTS, s->o.scale, 3);
    fes_train *tr = fes_train_alloc();
    fes_burst *b = calloc(nb, sizeof *b);
    fes_ofile of = {0}, ob = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!tr || !b) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (fes_protocol_on_off(tr, nb, 1.0, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    size_t n;
    /* the time of the simulation alone, then again writing the trace */
    double t0 = cli_now_s();
    if (fes_burst_run(&s->plant, tr, FES_ON_OFF_GAP_MS, 0, 1.0, b, nb, &n, NULL, NULL, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_USAGE;
        goto out;
    }
    double sim_s = cli_now_s() - t0;
    FILE *f = study_open(s, &of, "session.csv");
    if (!f)
        goto out;
    fputs("t_s,force_n,a_n_per_ms,tau1_ms,km\n", f);
    every_ctx ec = {f, 10.0};
    if (fes_burst_run(&s->plant, tr, FES_ON_OFF_GAP_MS, 0, 1.0, b, nb, &n, session_row, &ec,
                      &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    FILE *g = study_open(s, &ob, "session_bursts.csv");
    if (!g)
        goto out;
    fputs("train,t_s,peak_n,mean_n,a_n_per_ms,tau1_ms,km\n", g);
    json_t *jb = json_array();
    for (size_t i = 0; i < n; i++) {
        fprintf(g, "%zu,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", i + 1, 1e-3 * b[i].t_start_ms,
                b[i].peak_n, b[i].mean_n, b[i].A, b[i].tau1_ms, b[i].Km);
        json_array_append_new(
            jb, json_pack("{s:I,s:f,s:o,s:o,s:o,s:o,s:o}", "train", (json_int_t)(i + 1), "t_ms",
                          b[i].t_start_ms, "peak_n", cli_num(b[i].peak_n), "mean_n",
                          cli_num(b[i].mean_n), "A", cli_num(b[i].A), "tau1_ms",
                          cli_num(b[i].tau1_ms), "Km", cli_num(b[i].Km)));
    }
    if (study_close(s, &of) < 0 || study_close(s, &ob) < 0)
        goto out;
    const fes_params *p = &s->plant;
    json_object_set_new(
        s->root, "session",
        json_pack("{s:s,s:f,s:f,s:f,s:I,s:I,s:f,s:o}", "protocol",
                  "1 s on / 1 s off CFT30 (34 pulses per train), alpha 1", "current_ma",
                  FES_CONTROL_I_IDENT_DEFAULT_MA, "duration_ms", tr->end_ms, "simulate_s", sim_s,
                  "n_pulses", (json_int_t)tr->n, "n_trains", (json_int_t)n, "samples_per_s",
                  1000.0, "trains", jb));

    /* the report: a row every minute or so */
    study_md(s, "## 1. A long session: force capacity under fatigue\n\n");
    study_md(s,
       "1 s on / 1 s off CFT30 (34 pulses a train) at alpha 1 (%.0f mA) for %.0f s on the "
       "plant: %zu pulses, %.0f samples at 1 ms, simulated in %.1f ms (the fatigue states "
       "integrated with the force by RK4 on the exact calcium). `session.csv` holds the "
       "trace every 10 ms with A, tau1 and Km; `session_bursts.csv` the peak and mean force "
       "of each train and the states at its start.\n\n",
       FES_CONTROL_I_IDENT_DEFAULT_MA, 1e-3 * tr->end_ms, tr->n, tr->end_ms + 1, 1e3 * sim_s);
    study_md(
        s, "| train | t (s) | peak force (N) | mean force (N) | A (N/ms) | tau1 (ms) | Km |\n");
    study_md(s, "| --- | --- | --- | --- | --- | --- | --- |\n");
    study_md(s, "| rest | | | | %.4f | %.3f | %.4f |\n", p->A, p->tau1_ms, p->Km);
    size_t step = n > 10 ? n / 10 : 1;
    for (size_t i = 0; i < n; i++) {
        if (i % step != 0 && i + 1 != n)
            continue;
        study_md(s, "| %zu | %.0f | %.2f | %.2f | %.4f | %.3f | %.4f |\n", i + 1,
           1e-3 * b[i].t_start_ms, b[i].peak_n, b[i].mean_n, b[i].A, b[i].tau1_ms, b[i].Km);
    }
    study_md(s, "\n![session](session.png)\n\n");
    snprintf(s->readme[0], sizeof s->readme[0],
             "Over %.3g minutes of 1 s on / 1 s off CFT30 at 50 mA, the peak force of each "
             "train falls from %.1f N to %.1f N (A from %.3f to %.3f N/ms, tau1 from %.1f to "
             "%.1f ms, Km from %.3f to %.3f), and the %.3g-minute session simulates in %.0f ms.",
             tr->end_ms / 60000.0, b[0].peak_n, b[n - 1].peak_n, p->A, b[n - 1].A, p->tau1_ms,
             b[n - 1].tau1_ms, p->Km, b[n - 1].Km, tr->end_ms / 60000.0, 1e3 * sim_s);

    char body[2048];
    snprintf(body, sizeof body,
             "  set multiplot layout 2,1 title 'Force capacity over %.0f s of 1 s on / 1 s off "
             "CFT30 at 50 mA'\n"
             "  set grid\n  set key top right\n  set xrange [0:%.0f]\n"
             "  set ylabel 'force (N)'\n  set yrange [0:*]\n"
             "  plot 'session.csv' every ::1 using 1:2 with lines lc rgb '#b0b0b0' title "
             "'force', \\\n"
             "       'session_bursts.csv' every ::1 using 2:3 with linespoints pt 7 ps 0.4 lw 2 "
             "lc rgb '#c0392b' title 'peak force of each train'\n"
             "  set xlabel 'time (s)'\n  set ylabel 'state / rest value'\n"
             "  set yrange [0:*]\n  set key bottom left\n"
             "  plot 'session.csv' every ::1 using 1:($3/%.10g) with lines lw 2 title 'A / "
             "A_{rest}', \\\n"
             "       '' every ::1 using 1:($4/%.10g) with lines lw 2 title 'tau1 / "
             "tau1_{rest}', \\\n"
             "       '' every ::1 using 1:($5/%.10g) with lines lw 2 title 'Km / Km_{rest}'\n"
             "  unset multiplot",
             1e-3 * tr->end_ms, 1e-3 * tr->end_ms, p->A, p->tau1_ms, p->Km);
    study_figure(s, "session", 1000, 760, body);
    rc = 0;
out:
    fes_ofile_abort(&of);
    fes_ofile_abort(&ob);
    free(b);
    fes_train_free(tr);
    return rc;
}
