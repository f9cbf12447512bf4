/*
 * ref_ding.h - an independent reference solution of Ding's model for the
 * tests: GSL's rk8pd at tight tolerance on Eq. 1 written as in the paper
 * (the explicit sum over past pulses, not fes's closed form), Eq. 2 and,
 * with fatigue, Ding 2003's A, tau1 and Km equations; with a width block,
 * Ding 2007's A = a_scale (1 - exp(-(pd - pd0)/pdt)) of the latest pulse. Integration restarts
 * at every pulse (the right-hand side has a kink there).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_REF_DING_H
#define FES_REF_DING_H

#include <stddef.h>

#include <gsl/gsl_odeiv2.h>

#include "fes/model.h"
#include "fes/train.h"

/* Integrate sys from *t to t1 (nothing if t1 <= *t) by rk8pd at absolute
 * and relative tolerance tol, restarted here: a pulse is a kink of the
 * right-hand side. 0, or -1 if GSL failed. */
int ref_integrate(gsl_odeiv2_system *sys, double *t, double t1, double y[], double tol);

/* R_i of Eq. 1 for pulse i of the pulse times t_ms (1 for the first): with
 * fatigue and R0 following Km, R0 moves with the current Km km_now. */
double ref_ding_r(const fes_params *p, double km_now, const double *t_ms, size_t i);

/* Force [N] (and C_N) at times t[0..n-1] (non-decreasing, >= 0) for train tr
 * (pulse scales: alpha, or lambda(current) with recruitment). tol is the
 * absolute and relative tolerance. Returns 0 on success. */
int ref_ding_eval(const fes_params *p, const fes_train *tr, const double *t, size_t n,
                  double *force, double *cn, double tol);

/* The paper's closed loop, independently of fes_sim and fes_pid: pulses at
 * k*T < D (D the sum of dur_ms), at each the literal PID of Eq. 8 on the
 * staircase reference levels[i] held dur_ms[i] each (right-continuous),
 *   u = Kp e + Ki sum(e) + Kd (e - e_prev), e(-1) = 0,
 *   alpha = min(max(u, 0), alpha_max)
 * (gains = {Kp, Ki, Kd}; no anti-windup), the pulse's calcium scaled by
 * alpha (Eq. 11), the model by rk8pd at tolerance tol between pulses. The
 * force at t = 0, 1, ..., n-1 ms goes to force[], the alphas to alpha[]
 * (max_pulses room) and their count to *n_pulses. Fatigue-free models only
 * (R_i uses the rest R0). Returns 0 on success. */
int ref_ding_closed_loop(const fes_params *p, const double gains[3], double alpha_max,
                         double period_ms, const double *levels, const double *dur_ms,
                         size_t n_levels, double *force, size_t n, double *alpha,
                         size_t max_pulses, size_t *n_pulses, double tol);

#endif
