/*
 * identify_internal.h - what the identification sources share: the
 * problem's layout, the workspace, the search-space transform and the
 * steps one file hands another (see fes/identify.h for the public side).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_IDENTIFY_INTERNAL_H
#define FES_IDENTIFY_INTERNAL_H

#include <math.h>
#include <stddef.h>

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes_internal.h"

typedef struct record {
    char *name;
    fes_train *tr;
    double *t_ms;
    double *force_n; /* [N], or [deg] with the angle observable */
    size_t n;
    double theta0_deg; /* [deg] the angle observable's release angle (NaN for force) */
} record;

struct fes_ident {
    record *rec;
    size_t nrec, cap;
    size_t n_samples, max_n;
    fes_params model;
    int r0_tie;
    double dt_ms;
    size_t nfree;
    int which[FES_IP_COUNT];
    double lb[FES_IP_COUNT], ub[FES_IP_COUNT];
    fes_ident_observable observe;
};

struct fes_ident_ws {
    const fes_ident *id;
    double *pred; /* max_n */
    size_t evals;
    double sum_y, sum_yy; /* [N], [N^2] of the recorded force, every sample */
};

/* Flag the width curve's free quantities (a_scale, pd0, pdt) undetermined
 * when the recordings hold fewer distinct widths than there are of them:
 * each width gives the force one number, A(pd) (identify_problem.c). */
void fes_ident_flag_width_curve(const fes_ident *id, fes_fit_result *res);

static inline int is_fatigue(int i) { return i >= FES_IP_ALPHA_A && i <= FES_IP_TAU_FAT; }

/* ---- search-space transform ---- */

/* PSO and LM work on s: log(x) for coordinates whose positive bounds span
 * a factor of 20 or more (in log mode), x itself otherwise. */
typedef struct space {
    size_t n;
    int is_log[FES_IP_COUNT];
    double lo[FES_IP_COUNT], hi[FES_IP_COUNT]; /* bounds of s */
} space;

static inline void space_init(space *sp, const fes_ident *id, fes_fit_space mode)
{
    sp->n = id->nfree;
    for (size_t k = 0; k < sp->n; k++) {
        double lb = id->lb[k], ub = id->ub[k];
        sp->is_log[k] = mode == FES_FIT_SPACE_LOG && lb > 0 && ub / lb >= 20.0;
        sp->lo[k] = sp->is_log[k] ? log(lb) : lb;
        sp->hi[k] = sp->is_log[k] ? log(ub) : ub;
    }
}

static inline void s_to_x(const space *sp, const fes_ident *id, const double *s, double *x)
{
    for (size_t k = 0; k < sp->n; k++) {
        double v = sp->is_log[k] ? exp(s[k]) : s[k];
        /* exp(log(ub)) may round just past ub */
        x[k] = v < id->lb[k] ? id->lb[k] : (v > id->ub[k] ? id->ub[k] : v);
    }
}

static inline void x_to_s(const space *sp, const double *x, double *s)
{
    for (size_t k = 0; k < sp->n; k++)
        s[k] = sp->is_log[k] ? log(x[k]) : x[k];
}

/* fes_ident_cost's G at x, but once G is sure to exceed limit_g [N^2] the
 * simulation stops and *f_out is some value above limit_g (never below
 * it). PSO compares a particle's value with its own best only, so a
 * limit at that best changes nothing in the run and skips the rest of
 * most simulations. */
int fes_ident_cost_bounded(const double *x, fes_ident_ws *ws, double limit_g, double *f_out);

/* The knee's angle [deg] of recording rec at its samples under p (from
 * rest at the record's release angle): into out[], or, with out NULL,
 * the squared residuals against the record's data added to *sse, stopping
 * once it exceeds limit. No allocation; FES_OK or a simulation error
 * (identify_motion.c). */
int fes_ident_angle_eval(const fes_ident *id, const fes_params *p, const record *rec, double *out,
                         double limit, double *sse);

/* The angle [deg] a recording's knee is released at rest from: the mean
 * of the samples before the train's first pulse (the knee at rest before
 * the stimulation: the mean is the least noisy estimate), or the first
 * sample's angle when none lies before it (a pendulum test, or a swing
 * stimulated from its first sample) (identify_motion.c). */
double fes_ident_release_angle(const fes_train *tr, const double *t_ms, const double *theta_deg,
                               size_t n);

/* dst (empty) = src with every time minus t0_ms: a recording's train on
 * its release's clock (identify_motion.c). */
int fes_ident_release_train(fes_train *dst, const fes_train *src, double t0_ms, fes_error *err);

/* 1 when the release angle theta0 is among the free quantities. */
int fes_ident_theta0_free(const fes_ident *id);

/* The checks of a problem with the angle observable or the joint's
 * quantities free, before a fit (identify_motion.c). */
int fes_ident_check_motion(const fes_ident *id, fes_error *err);

/* Variable projection: the free values that enter the force linearly. */
typedef struct fes_ident_vp {
    size_t ka; /* A's index among the free values */
    size_t kc; /* the offset's, or nfree when it is not free */
} fes_ident_vp;

/* Variable projection applies: A is free, the model has no fatigue (so the
 * force is linear in A, affine with a free offset) and some other value is
 * free. Fills *vp. */
int fes_ident_projectable(const fes_ident *id, fes_ident_vp *vp);

/* G at x with A (and a free offset) replaced by their best values for the
 * other free values: least squares within their bounds, written to x. One
 * simulation, at A = 1. */
int fes_ident_cost_projected(double *x, fes_ident_ws *ws, const fes_ident_vp *vp, double *f_out);

/* FES_ECANCELED with err saying the fit was canceled. */
int fes_ident_canceled(fes_error *err);

/* Polish x (in place) by LM; returns the iterations done. *G is updated
 * only if LM found a lower objective. *oom is set when GSL could not
 * allocate its workspace (a fit must say so, not skip the polish). Once
 * *cancel (NULL for none) is set LM stops; the caller then drops x. */
size_t fes_ident_lm_polish(fes_ident_ws *ws, const space *sp, size_t max_iter,
                           const fes_cancel *cancel, double *x, double *G, size_t *evals,
                           int *oom);

/* The best run, the statistics over the runs, the standard errors and the
 * flags, once res->runs holds every run of id. ws is a workspace of id. */
int fes_ident_finish(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                     fes_ident_ws *ws, fes_error *err);

/* The number of threads a fit uses for REQUESTED (0: OpenMP's default; 1
 * without OpenMP). */
size_t fes_ident_team_size(size_t requested);

/* Every quantity searched at once on every sample (the paper's way). */
int fes_ident_fit_plain(fes_ident *id, const fes_fit_options *o, fes_fit_result *res,
                        fes_error *err);

#endif /* FES_IDENTIFY_INTERNAL_H */
