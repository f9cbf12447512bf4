/*
 * study.h - what the parts of `fes study` share: the options, the plant,
 * study.json and study.md being built, and the helpers that write into the
 * output directory. The numerics are the library's (fes/study.h,
 * fes/study_protocol.h, fes/subject.h, fes/stats.h); each part runs them
 * and shows what they return:
 *
 * cmd_study.c        options, the plant, the order of the parts, the files
 * study_session.c    1. the long session, burst by burst
 * study_endurance.c  2. the tunings and how each strategy holds a target
 * study_robust.c     3. the tuned loop on plants that are not its model
 * study_ident.c      4. the fatigue model identified from a recording
 * study_nmpc.c       5. the NMPC against the tuned PID, and under fatigue
 * study_knee.c       6. the PID and the NMPC holding the knee's angle under
 *                    fatigue (also `fes study knee` alone)
 * study_width.c      `fes study width`: control by width against control by
 *                    current under fatigue (a command of its own)
 * study_out.c        the report, the JSON values, the output files, figures
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_STUDY_H
#define FES_CLI_STUDY_H

#include <stdio.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/io.h"
#include "fes/model.h"
#include "fes/study.h"
#include "fes/study_protocol.h"

#define STUDY_MAX_NOISE 8

typedef struct study_opts {
    const char *out;
    unsigned long long seed;
    const char *model;
    double target_n, duration_s, band_pct, window_ms, period_ms, width_us, error_pct;
    double noise[STUDY_MAX_NOISE];
    size_t n_noise, delay, threads;
    double scale;
} study_opts;


typedef struct study {
    const char *cmd;
    study_opts o;
    fes_params plant; /* with fatigue (unless --model has none) */
    fes_params fresh; /* the plant without its fatigue block */
    json_t *root;     /* study.json */
    char *md;         /* study.md, grown with study_md() */
    size_t md_len, md_cap;
    int md_oom;       /* the report could not grow */
    int plots;        /* gnuplot found */
    int plot_failed;
    char readme[4][1024]; /* one sentence per table */
    /* part 6 (`fes study knee` sets them; 0: the part's defaults) */
    double knee_period_ms, knee_step_ms, knee_reach;
    size_t knee_cycles;
} study;

/* ---- study_out.c ---- */

/* Append printf-style text to study.md. */
void study_md(study *s, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* DIR/name (one of four rotating buffers). */
const char *study_path(const study *s, const char *name);
/* An output file of DIR that appears only when complete: its stream, or
 * NULL after printing why. */
FILE *study_open(study *s, fes_ofile *of, const char *name);
/* Commit it; 0, or -1 after printing why. */
int study_close(study *s, fes_ofile *of);
/* Whether gnuplot is there (a warning if not), and study.json begun with
 * its provenance and seed. */
void study_begin(study *s);
/* Write DIR/study.md and DIR/study.json; 0, or FES_EXIT_FAIL after
 * printing why. */
int study_write(study *s);
/* DIR/name.gp, and .svg/.png when gnuplot is there (a warning if it fails). */
void study_figure(study *s, const char *name, int w, int h, const char *body);
/* The loops of the study: the safe one and the paper's, T and pulse width
 * from the options. */
void study_loop_safe(const study *s, fes_control_options *o);
void study_loop_paper(const study *s, fes_control_options *o);
/* The hold test of the endurance parts (--target, --band, --window) into
 * *ho; returns the length of each session [ms] (--duration x --scale, at
 * least two windows). */
double study_hold(const study *s, fes_hold_options *ho);
/* JSON values: a loop (numbers: cli_num; gains and models:
 * fes_gains_json, fes_model_json of fes/model_json.h). */
json_t *study_loop_json(const fes_control_options *o);

/* ---- the parts: 0, or an exit code after printing one line ---- */

int study_session(study *s);
int study_tune(study *s, fes_study_tuned *paper_loop, fes_study_tuned *safe_loop);
int study_endurance(study *s, const fes_study_tuned *tp, const fes_study_tuned *ts);
int study_robust(study *s, const fes_study_tuned *ts);
int study_identify(study *s);
int study_nmpc(study *s, const fes_study_tuned *ts);
int study_knee(study *s);

/* `fes study width` (study_width.c): argv[0] is "width". */
int cmd_study_width(int argc, char **argv);
/* `fes study knee` (study_knee.c): argv[0] is "knee". */
int cmd_study_knee(int argc, char **argv);
/* `fes study population` (study_population.c): argv[0] is "population". */
int cmd_study_population(int argc, char **argv);

#endif
