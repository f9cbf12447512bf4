/*
 * paper.h - what the parts of `fes paper` share: the recordings of the
 * manifest, the staging directory the outputs are written into, and the
 * typed results (paper_results.h) that every step fills and the report,
 * the figures and summary.json are written from, so that each number of
 * report.md is one of summary.json.
 *
 * cmd_paper.c       options, the data directory and its manifest, staging;
 *                   runs the steps, then the writers
 * paper_run.c       the steps: identification, validation, tuning, control,
 *                   side by side on the cores
 * paper_figures.c   the figures, from the results and the CSVs
 * paper_report.c    report.md, from the results (its tables: paper_tables.c)
 * paper_summary.c   summary.json, from the results
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_PAPER_H
#define FES_CLI_PAPER_H

#include <stddef.h>

#include "fes/io.h"
#include "fes/manifest.h"
#include "fes/model.h"
#include "fes/train.h"
#include "paper_results.h"
#include "plot.h"

/* One recording of the manifest (the manifest's fes_manifest_record, which
 * owns them) and the name of its outputs. */
typedef struct paper_rec {
    const char *label;       /* "10 Hz (CFT100)"; the file name if the manifest has none */
    const char *data;        /* the path as the manifest gives it */
    const char *path;        /* resolved against the data directory */
    const char *train_spec;  /* its SPEC */
    char stem[64];           /* a file-name-safe short name ("val1_val_cft100") */
    const fes_series *series;
    const fes_train *train;
} paper_rec;

typedef struct paper {
    const char *cmd;
    const char *data_dir;       /* --data, or the embedded data's directory */
    char default_dir[4096];     /* the embedded data's, when found */
    char stage[4200];           /* the private directory the outputs go to */
    unsigned long long seed;    /* identification runs seed, seed+1, ...; tuning seed */
    size_t runs;                /* identification runs (default 10, the paper's) */
    size_t iters;               /* PSO iterations, identification and tuning (100) */
    int verbose;                /* progress on stderr */
    paper_rec ident[PAPER_MAX_RECORDS], val[PAPER_MAX_RECORDS];
    size_t n_ident, n_val;
    fes_manifest *manifest;     /* the manifest as read (fes/manifest.h) */
    paper_results R;            /* every number of the report */
    fes_params table2;          /* the paper's Table 2 (the `paper` preset) */
    fes_params model;           /* identified: default method, 4 free */
    fes_params model_paper;     /* identified: the paper's method, mean of runs, 4 free */
    fes_params model5;          /* identified: default method, 5 free */
    double t_start;             /* [s] monotonic clock at the start */
    /* figures being drawn by gnuplot processes while the steps go on */
    plot_pool *pool;
    int plots;                  /* 1 gnuplot is there, 0 not, -1 not asked yet */
    char fig_names[PAPER_MAX_FIGURES][32]; /* each figure's slot ("" if not drawn):
                                              the order of the report and summary */
    double t_figures;           /* [s] when the first figure started */
} paper;


/* Progress line on stderr ("fes paper: ..."), unless quiet. */
void paper_progress(const paper *P, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Open STAGE/name for writing (fes_ofile); 0, or prints and returns -1. */
int paper_open(const paper *P, const char *name, fes_ofile *of);
/* Commit it; 0, or prints and returns -1. */
int paper_commit(const paper *P, fes_ofile *of);

/* The steps (paper_run.c): identification, validation, tuning and the
 * closed loop, side by side on the cores (OpenMP threads; a job each: a
 * fit, a loop case), each job as it would run alone, so that the results
 * do not depend on the threads. They fill P->R, write the CSV traces into
 * the stage and start each figure once its data are written. Returns 0, or
 * an exit code after printing. */
int paper_steps(paper *P);

/* The figures (paper_figures.c), from P->R and the CSVs, drawn by a pool
 * of gnuplot processes (plot.h) beside the steps. paper_figures_open
 * starts the processes (at the start of the run: their start-up overlaps
 * the identification); paper_figures_fits draws the fits and Fig. 4 once
 * the validation is written, paper_figures_case Fig. 5 (and Fig. 6) of a
 * loop case once its closed loop is (both thread-safe); paper_figures_wait
 * waits for all and lists them in P->R; paper_figures_reap stops any left
 * (after a failure). Each returns 0 or an exit code after printing. */
int paper_figures_open(paper *P);
int paper_figures_fits(paper *P);
int paper_figures_case(paper *P, size_t c);
int paper_figures_wait(paper *P);
void paper_figures_reap(paper *P);

/* The warnings of the run (paper_warnings.c), from P->R, into P->R.warnings. */
void paper_warnings(paper *P);

/* The last step (paper_run.c): what no step stores (the recordings' names,
 * the data, the provenance, the timing) into P->R. */
void paper_finish_results(paper *P);

/* report.md (paper_report.c) and summary.json (paper_summary.c), from
 * P->R. Each returns 0, or an exit code after
 * printing one line (a number the report needs that is not finite is such
 * an error: nothing is printed in its place). */
int paper_report(paper *P);
int paper_summary(paper *P);

#endif
