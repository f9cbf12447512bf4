/*
 * fes/paper.h - the experiments of Ben Hmed et al. as `fes paper` runs
 * them (docs/paper.md): the paper's scenarios and Fig. 6's staircase, the
 * loop settings of each reading of the paper ("cases"), what a subject's
 * manifest sets (references, period, currents), the force the fitted
 * muscle can reach and the references drawn from it, the two controllers
 * run side by side on one reference, and the order of the run's jobs.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_PAPER_H
#define FES_PAPER_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/control.h"
#include "fes/manifest.h"
#include "fes/model.h"
#include "fes/pid.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- the paper's scenarios (section 4.3, Fig. 5) and Fig. 6 ---- */

#define FES_PAPER_N_SCENARIOS 3
/** "80@1000", "120@1000", "150@1000". */
FES_API extern const char *const fes_paper_scenario_refs[FES_PAPER_N_SCENARIOS];
/** [N] 80, 120, 150. */
FES_API extern const double fes_paper_scenario_n[FES_PAPER_N_SCENARIOS];
#define FES_PAPER_SCENARIO_MS 1000.0 /* [ms] each */
#define FES_PAPER_STAIRCASE "80@1000,130@1000,180@1000"
/** The closed-loop runs of a case: the scenarios, then the staircase. */
#define FES_PAPER_N_RUNS 4
FES_API extern const char *const fes_paper_run_names[FES_PAPER_N_RUNS]; /* "80", ..., "staircase" */

/** Tuning references (a manifest's refs but the last) and runs. */
#define FES_PAPER_MAX_SCENARIOS (FES_MANIFEST_MAX_REFS - 1)
#define FES_PAPER_MAX_RUNS FES_MANIFEST_MAX_REFS
#define FES_PAPER_REF_LEN (FES_MANIFEST_REF_MAX_LEN + 1)

/* ---- the cases: the loop settings of each reading ---- */

/** The paper's literal loop or the default safety limits; the pulse period
 *  of the text (CFT20: the subject's own period) or of Fig. 5's caption
 *  (MCFT30); Eq. 8's sum as printed or the text's trapezoid. */
typedef struct fes_paper_case {
    const char *key;           /* "paper", "default_T30", ... */
    int paper_loop;
    double period_ms;          /* [ms] 20: the subject's period; else this one */
    fes_pid_integral integral;
    int control;               /* also run the closed-loop figures */
} fes_paper_case;

enum {
    FES_PAPER_CASE_PAPER = 0,
    FES_PAPER_CASE_DEFAULT,
    FES_PAPER_CASE_PAPER_T30,
    FES_PAPER_CASE_DEFAULT_T30,
    FES_PAPER_CASE_PAPER_TRAPEZOID,
    FES_PAPER_CASE_DEFAULT_TRAPEZOID,
    FES_PAPER_N_CASES
};
FES_API extern const fes_paper_case fes_paper_cases[FES_PAPER_N_CASES];

/* ---- what a run tunes and controls ---- */

/** The paper's scenarios and currents for a known subject, the manifest's
 *  (or references drawn from the fitted muscle) for a user's. */
typedef struct fes_paper_setup {
    int user;                 /* a user's subject: no truth block in the manifest */
    int refs_from_data;       /* the references are drawn from the fitted muscle */
    const char *refs_from;    /* "paper", "manifest" or "fitted muscle" */
    double period_ms;         /* [ms] the pulse period of the main loops */
    double i_ident_ma;        /* [mA] the current alpha = 1 stands for */
    double i_max_ma;          /* [mA] the current limit */
    double reach_n;           /* [N] the largest force the fitted muscle makes at
                                 i_max (a CFT at period_ms); fes_paper_reach */
    size_t n_scen;            /* tuning references */
    char scen_ref[FES_PAPER_MAX_SCENARIOS][FES_PAPER_REF_LEN];
    double scen_max_n[FES_PAPER_MAX_SCENARIOS]; /* [N] their largest value */
    double scen_ms[FES_PAPER_MAX_SCENARIOS];    /* [ms] their duration */
    char staircase[FES_PAPER_REF_LEN]; /* the last reference: Fig. 6 */
    double staircase_max_n;   /* [N] its largest value */
    double staircase_ms;      /* [ms] its duration */
    size_t n_runs;            /* n_scen + 1 */
    char run_ref[FES_PAPER_MAX_RUNS][FES_PAPER_REF_LEN];
    char run_name[FES_PAPER_MAX_RUNS][16]; /* "80"..., or "ref1"...; "staircase" */
} fes_paper_setup;

/**
 * fes_paper_setup_init - the setup of a run on manifest m: its period and
 * currents; its refs (the tuning's, then the staircase), or for a known
 * subject without refs the paper's scenarios, or for a user's subject
 * without refs none yet (refs_from_data: fes_paper_reach draws them).
 * Does not allocate.
 */
FES_API void fes_paper_setup_init(fes_paper_setup *su, const fes_manifest *m);

/**
 * fes_paper_case_options - the closed-loop options of case c on the
 * identified model: the setup's currents, the case's period (the
 * subject's for the text's CFT20), the paper's PID limits or the default
 * ones with alpha_max from the current limit (fes_ctl_alpha_max_for).
 */
FES_API void fes_paper_case_options(const fes_paper_case *c, const fes_paper_setup *su,
                                    const fes_params *model, fes_control_options *ctl);

/**
 * fes_paper_reach - the plateau force [N] of model under a CFT at the
 * setup's period and the largest alpha of the default limits (the default
 * case), over 3 s, into su->reach_n; then, if su->refs_from_data, the
 * references drawn from it: a third, a half and two thirds of it (two
 * significant digits), 1 s each, and the staircase through them.
 * FES_OK, or the simulator's error in err (FES_ENOMEM, FES_EINVAL).
 */
FES_API fes_status fes_paper_reach(fes_paper_setup *su, const fes_params *model, fes_error *err);

/** fes_paper_pct - 100 (ours - theirs) / theirs [%]. */
FES_API double fes_paper_pct(double ours, double theirs);

/** fes_paper_near_bound - 1 if x is within 0.1 % of the width of [lb, ub]
 *  from either bound (a swarm pressing on a bound stops a hair short of
 *  it), else 0. */
FES_API int fes_paper_near_bound(double x, double lb, double ub);

/* ---- two controllers side by side ---- */

/**
 * fes_paper_pair_next - the next events of two closed-loop sessions set on
 * the same model, reference and pulse times (the tuned gains and Table
 * 1's): they yield their events in the same order, so one row of a trace
 * holds both. Returns FES_CONTINUE with both events, FES_OK when both
 * ended together, FES_EBADFUNC when a simulation became non-finite,
 * FES_EINVAL when they went out of step (err says which).
 */
FES_API int fes_paper_pair_next(fes_control *a, fes_control *b, fes_control_event *ea,
                                fes_control_event *eb, fes_error *err);

/* ---- the jobs of a run ---- */

/*
 * The work of a run is a set of jobs, independent given their seeds but for
 * what they read: the four fits; the outputs of the fits (identification
 * CSVs, validation, their figures) after the default and the paper's 4-free
 * fits and the default 5-free one; per loop case its tuning, closed loop and
 * figures, after the default 4-free fit (the tuned model). fes_paper_jobs_run
 * takes them in the order below as each becomes ready: every job with
 * figures before those without (the paper's 5-free fit, the trapezoid's
 * tunings), so that figures are drawn while the rest runs.
 */
enum {
    FES_PAPER_JOB_FIT_DEFAULT4,
    FES_PAPER_JOB_FIT_PAPER4,
    FES_PAPER_JOB_FIT_DEFAULT5,
    FES_PAPER_JOB_FIT_PAPER5,
    FES_PAPER_JOB_FIT_OUTPUTS,
    FES_PAPER_JOB_CASE, /* + the case: FES_PAPER_JOB_CASE .. + FES_PAPER_N_CASES - 1 */
    FES_PAPER_N_JOBS = FES_PAPER_JOB_CASE + FES_PAPER_N_CASES
};

/** A job: 0 for done, else the caller's failure code (any nonzero). */
typedef int (*fes_paper_job_fn)(void *ctx, int job);

/**
 * fes_paper_jobs_run - run every job on the threads of an OpenMP team (one
 * thread without OpenMP), each once its needs are done, in the order above;
 * after a failure no other job starts. rc[j] gets job j's result (0 for a
 * job not started). run must be safe to call from several threads at once
 * for different jobs. Returns the first nonzero rc in job order, or 0;
 * FES_ENOMEM is never returned (nothing is allocated).
 */
FES_API int fes_paper_jobs_run(fes_paper_job_fn run, void *ctx, int rc[FES_PAPER_N_JOBS]);

#ifdef __cplusplus
}
#endif

#endif
