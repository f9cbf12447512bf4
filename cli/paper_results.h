/*
 * paper_results.h - the typed results of `fes paper`: what each step
 * (paper_run.c) produces, as C structs, and what the report
 * (paper_report.c, paper_tables.c), the figures (paper_figures.c) and
 * summary.json (paper_summary.c) are written from. Data flows one way:
 * run -> results -> report, figures, summary.
 *
 * The paper's scenarios, its cases and the setup of a run are the
 * library's (fes/paper.h).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_PAPER_RESULTS_H
#define FES_CLI_PAPER_RESULTS_H

#include <stddef.h>

#include "fes/control.h"
#include "fes/identify.h"
#include "fes/model.h"
#include "fes/paper.h"
#include "fes/pid.h"
#include "fes/tune.h"

#define PAPER_MAX_RECORDS FES_MANIFEST_MAX_RECORDS
#define PAPER_MAX_FIGURES 16
#define PAPER_MAX_STEPS 8   /* constant pieces of one reference */
#define PAPER_MAX_FREE 5
#define PAPER_MAX_TRUTH FES_P_COUNT /* entries of the manifest's "truth" */
#define PAPER_MAX_WARNINGS 48

/* What the run tunes and controls (the library's: fes/paper.h). */
typedef fes_paper_setup paper_setup;

/* One warning of the run: a kind ("param_at_bound", ...) and a sentence. */
typedef struct paper_warning {
    char kind[32];
    char message[480];
} paper_warning;

/* The R^2 below which a validation recording is flagged (docs/paper.md). */
#define PAPER_POOR_R2 0.8

/* ---- the results ---- */

/* One recording of the manifest, as the results name it. */
typedef struct paper_rec_info {
    const char *label, *data, *train_spec, *stem;
    size_t n; /* samples */
} paper_rec_info;

/* How one fit was run. */
typedef struct paper_fit_method {
    int paper;                /* the paper's method (else the default) */
    const char *pso;          /* variant name */
    double w, c1, c2;
    size_t swarm, iters, runs; /* runs: the upper bound (the paper's method runs all) */
    size_t runs_ran;          /* the runs that ran: the default stops once two agree */
    unsigned long long seed;
    int refine_lm;
    int log_space;
} paper_fit_method;

/* One identification: a method and a reading of the free parameters. */
typedef struct paper_fit {
    size_t n_free;
    int which[PAPER_MAX_FREE];            /* FES_IP_* */
    paper_fit_method method;
    fes_params params;                    /* the best run */
    double diff_pct[FES_P_COUNT];         /* [%] from Table 2 */
    double G, rmse;                       /* [N^2], [N] */
    double se[PAPER_MAX_FREE];            /* standard errors (refine_lm only) */
    int flags[PAPER_MAX_FREE];            /* FES_FIT_* */
    fes_params mean;                      /* mean of the runs */
    double mean_diff_pct[FES_P_COUNT];
    double sd[PAPER_MAX_FREE];
    double G_mean, G_sd;
    size_t evals;
    double seconds;
} paper_fit;

/* The fits of one reading: the default and the paper's method. */
typedef struct paper_reading {
    paper_fit def, paper;
} paper_reading;

typedef struct paper_ident_results {
    fes_params table2;
    size_t n_samples;
    paper_reading free4, free5;
    double max_abs_diff_pct;  /* [%] the default 4-free fit's largest |diff_pct| of the
                                 four free parameters */
    double r0_km_offset;      /* R0 = Km + this */
    /* per identification recording: default, paper_mean, default_free5, table2 */
    fes_fit_score records[PAPER_MAX_RECORDS][4];
    double seconds;
} paper_ident_results;

typedef struct paper_validation_results {
    /* per validation recording: default, paper_mean, table2 */
    fes_fit_score records[PAPER_MAX_RECORDS][3];
    double mse_diff[PAPER_MAX_RECORDS]; /* [N^2] default - table2 */
    double seconds;
} paper_validation_results;

/* A loop's settings as the report and the summary state them. */
typedef struct paper_settings {
    int paper_loop;
    double period_ms, alpha_min, alpha_max, i_ident_ma, i_max_ma;
    fes_pid_anti_windup anti_windup;
    fes_pid_derivative derivative;
    fes_pid_integral integral;
} paper_settings;

typedef struct paper_tune_case {
    int done;
    paper_settings settings;
    fes_pid_gains gains;
    double gains_diff_pct[3];       /* [%] Kp, Ki, Kd from Table 1 */
    double mse_tuned, mse_paper_gains, mse_diff, mse_diff_pct;
    double mse_per_ref_tuned[FES_PAPER_MAX_SCENARIOS], mse_per_ref_paper_gains[FES_PAPER_MAX_SCENARIOS];
    int on_bound[3];
    int near_bound[3];              /* within 0.1 % of the bounds' width of one */
    double lb[3], ub[3];            /* the search bounds */
    size_t evals;
    double seconds;
} paper_tune_case;

typedef struct paper_tune_results {
    const char *pso;             /* variant name */
    const char *refine;          /* fes_tune_refine_name: what followed the PSO */
    double w, w_end, c1, c2;
    size_t swarm, iters, runs;
    unsigned long long seed;
    fes_pid_gains table1;
    paper_tune_case cases[FES_PAPER_N_CASES];
    double seconds;
} paper_tune_results;

/* The metrics of one closed-loop session. */
typedef struct paper_metrics {
    fes_control_metrics m;
    double first_alpha;
    size_t n_steps;
    fes_control_step steps[PAPER_MAX_STEPS];
} paper_metrics;

typedef struct paper_control_run {
    const char *ref, *name;
    char pulses[128], trace[128]; /* the CSV files */
    paper_metrics tuned, table1;
    double mse_diff, mse_diff_pct;
} paper_control_run;

typedef struct paper_control_case {
    int done;
    paper_settings settings;
    fes_pid_gains gains_tuned, gains_table1;
    size_t n_runs;                        /* the tuning references, then the staircase */
    paper_control_run runs[FES_PAPER_MAX_RUNS];
    double seconds;                       /* [s] its closed loops */
} paper_control_case;

typedef struct paper_control_results {
    paper_control_case cases[FES_PAPER_N_CASES];
    double grid_ms, settle_band_pct;
    double seconds;
} paper_control_results;

/* What the run was given and where it ran. */
typedef struct paper_data_info {
    const char *dir;
    const char *description;  /* NULL if the manifest has none */
    int has_noise;
    double noise_sd_n;        /* [N] */
    size_t n_truth;
    const char *truth_key[PAPER_MAX_TRUTH];
    double truth_value[PAPER_MAX_TRUTH];
    int truth_is_int[PAPER_MAX_TRUTH]; /* written as the manifest wrote it */
} paper_data_info;

typedef struct paper_provenance {
    const char *fes_version, *command;
    char utc[32];
    unsigned long long seed;
} paper_provenance;

typedef struct paper_timing {
    double identify_s, validate_s, tune_s, control_s, figures_s, total_s;
} paper_timing;

typedef struct paper_results {
    paper_setup setup;
    size_t n_warnings;
    paper_warning warnings[PAPER_MAX_WARNINGS];
    size_t n_ident, n_val;
    paper_rec_info ident[PAPER_MAX_RECORDS], val[PAPER_MAX_RECORDS];
    paper_ident_results identify;
    paper_validation_results validation;
    paper_tune_results tune;
    paper_control_results control;
    size_t n_figures;                           /* drawn */
    char figures[PAPER_MAX_FIGURES][32];
    double figures_seconds;
    paper_data_info data;
    paper_provenance provenance;
    paper_timing timing;
} paper_results;

/* Fill the settings of case c from its loop options. */
void paper_settings_of(const fes_paper_case *c, const fes_control_options *ctl,
                       paper_settings *s);

#endif
