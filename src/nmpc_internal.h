/*
 * nmpc_internal.h - what the NMPC's files share (nmpc.c the controller,
 * nmpc_window.c the model over a window with its exact sensitivities,
 * nmpc_solve.c the bounded Levenberg-Marquardt, nmpc_open_loop.c the
 * prediction and the open-loop optimum). Internal: not installed.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_NMPC_INTERNAL_H
#define FES_NMPC_INTERNAL_H

#include <stddef.h>

#include "fes/nmpc.h"
#include "fes/sim.h"

/* Two event times closer than this are one instant [ms]. */
#define T_EPS 1e-9
/* A pulse whose influence is below these leaves the active set of the
 * derivatives (its sensitivity is then exactly 0 in the normal equations:
 * an error far below the solver's tolerance). */
#define S_NEGLIGIBLE 1e-10
#define C_NEGLIGIBLE 1e-14

/* The state a window starts from. */
typedef struct fes_nmpc_start {
    double t, E, c, F, A, tau1, Km, t_prev, d;
    double wf; /* width fraction of the last pulse (1 without a width block) */
    size_t npulses;
} fes_nmpc_start;

/* Workspace of one window: sizes fixed at allocation. */
typedef struct fes_nmpc_work {
    size_t cap_n, cap_m;
    size_t n, m;        /* pulses and grid points of the window */
    size_t n_pin;       /* the first n_pin scales are fixed (already committed) */
    double *tp;         /* [cap_n] pulse times */
    double *tg, *rg;    /* [cap_m] grid times and reference values */
    double u_prev;      /* scale before the window's first pulse (rate term) */
    double *u, *ut, *dl;                /* [cap_n] plan, trial, step */
    double *H, *Ht, *B;                 /* [cap_n^2] */
    double *g, *gt, *bf, *xf, *lo, *hi; /* [cap_n] */
    double *Ei, *ci, *S;                /* [cap_n] per-pulse sensitivities */
    size_t *fidx;                       /* [cap_n] free variables */
    int *state;                         /* [cap_n] -1 at lo, 0 free, +1 at hi */
    double *force;                      /* [cap_m] predicted force, or NULL */
    double *dfdu;                       /* [cap_m * n], or NULL (fes_nmpc_predict) */
    double hc, dec, dech;               /* cached decay factors of step hc */
    int by_width;       /* u are width fractions (else calcium scales) */
    double qfix;        /* by current: every pulse's width fraction */
    double sfix;        /* by width: every pulse's calcium scale */
    struct fes_nmpc_knee *knee; /* angle mode: the knee's window (nmpc_knee.c),
                                   played by fes_nmpc_solve instead of
                                   fes_nmpc_forward; NULL for the force */
} fes_nmpc_work;

/* How the scales become pulses (fes_nmpc_options.act on the model). */
typedef struct fes_nmpc_act {
    int by_width;
    double qfix, sfix;
    double lo, hi; /* the bounds of u, by width narrowed to the width limits */
} fes_nmpc_act;

/* ---- nmpc.c: options and actuation ---- */

/* "nmpc NAME = V: WHY", FES_EINVAL. */
int fes_nmpc_bad(fes_error *err, const char *name, double v, const char *why);
/* The options' checks; need_horizon: the controller's (horizon, delay). */
int fes_nmpc_check_options(const fes_nmpc_options *o, int need_horizon, fes_error *err);
/* The actuation of o on p: by width the fixed current's scale and the
 * fractions of the width limits; by current the pulse width's fraction. */
int fes_nmpc_setup_actuation(const fes_params *p, const fes_nmpc_options *o, fes_nmpc_act *a,
                             fes_error *err);
/* The window plays the actuation a. */
void fes_nmpc_work_actuation(fes_nmpc_work *w, const fes_nmpc_act *a);
/* The prediction step [ms]: dt_max_ms if > 0, else the simulator's default. */
double fes_nmpc_dt_for(const fes_params *p, double dt_max_ms);

/* ---- nmpc_window.c: the workspace and the model over a window ---- */

/* The workspace for cap_n pulses and cap_m grid points (with_force: a
 * predicted force array too); FES_OK or FES_ENOMEM (nothing left allocated). */
int fes_nmpc_work_alloc(fes_nmpc_work *w, size_t cap_n, size_t cap_m, int with_force);
void fes_nmpc_work_free(fes_nmpc_work *w);
/* Play the window from st with scales u (dt_max the largest step, ms).
 * Returns the cost J (N^2 summed over the grid, plus the effort and rate
 * penalties), or NaN if the state went non-finite. With H and g non-NULL,
 * fills the (half) normal equations: g = J'/2, H = the Gauss-Newton
 * Hessian / 2, full symmetric. */
double fes_nmpc_forward(fes_nmpc_work *w, const fes_params *p, const fes_nmpc_start *st,
                        double dt_max, double w_effort, double w_rate, const double *u, double *H,
                        double *g);

/* The penalties of plan u on the cost, and with H and g non-NULL on the
 * (half) normal equations, which are then made full symmetric: what every
 * window adds after its tracking term. Returns the cost with them. */
double fes_nmpc_penalties(const fes_nmpc_work *w, double w_effort, double w_rate,
                          const double *u, double cost, double *H, double *g);

/* ---- nmpc_knee.c: the knee's window (angle mode) ---- */

/* The knee's window: the model's fes_sim played over the window's pulses,
 * the angle on its grid and, by forward differences restarted at each
 * pulse, its derivatives in the scales. */
typedef struct fes_nmpc_knee {
    size_t cap_n, cap_m;
    fes_sim start;  /* the state at the window's start (the estimate) */
    double d;       /* [deg] the output disturbance added to the angle */
    fes_sim *snap;  /* [cap_n] the base run just before each pulse */
    double *th;     /* [cap_m] the base run's angle [deg] on the grid */
    double *tp;     /* [cap_m] a perturbed run's angle */
    double *S;      /* [cap_m * cap_n] d theta(t_j) / du_i [deg] */
    double *up;     /* [cap_n] a perturbed plan */
    double width_us; /* by current: every pulse's width (NaN without) */
    const fes_ctl_actuation *act; /* by width: the widths of the fractions */
    const fes_width *wc;          /* by width: the model's width curve */
    double u_hi;    /* the box's top: the differences step back from it */
} fes_nmpc_knee;

/* The knee's window for cap_n pulses and cap_m grid points; FES_OK or
 * FES_ENOMEM (nothing left allocated). */
int fes_nmpc_knee_alloc(fes_nmpc_knee *k, size_t cap_n, size_t cap_m);
void fes_nmpc_knee_free(fes_nmpc_knee *k);
/* Play the window from k->start with scales u: the cost J [deg^2] (the
 * angle plus k->d against the grid's reference, and the penalties), NaN if
 * the state went non-finite; with H and g non-NULL, the (half) normal
 * equations from the derivatives. Angles into w->force and derivatives
 * into w->dfdu when these are set (fes_nmpc_predict_opts). */
double fes_nmpc_knee_forward(fes_nmpc_work *w, double w_effort, double w_rate, const double *u,
                             double *H, double *g);
/* The pulse of scale (or by width fraction) u on s at its current time. */
int fes_nmpc_knee_pulse(const fes_nmpc_knee *k, const fes_nmpc_work *w, fes_sim *s, double u);

/* ---- nmpc_solve.c: the bounded Levenberg-Marquardt ---- */

/* Optimise w->u (warm start, inside the bounds) for at most max_eval
 * evaluations of fes_nmpc_forward; *lambda the damping carried in and out.
 * Returns FES_OK (converged), FES_MAXITER or FES_ERANGE. */
int fes_nmpc_solve(fes_nmpc_work *w, const fes_params *p, const fes_nmpc_start *st,
                   const fes_nmpc_options *o, double dt, size_t max_eval, double *lambda,
                   size_t *evals, double *cost_out);

/* u within the options' bounds. */
static inline double fes_nmpc_clampu(const fes_nmpc_options *o, double u)
{
    return u < o->u_min ? o->u_min : u > o->u_max ? o->u_max : u;
}

#endif
