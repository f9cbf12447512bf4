/*
 * ref_ding.h - an independent reference solution of Ding's model for the
 * tests: GSL's rk8pd at tight tolerance on Eq. 1 written as in the paper
 * (the explicit sum over past pulses, not fes's closed form), Eq. 2 and,
 * with fatigue, Ding 2003's A, tau1 and Km equations. Integration restarts
 * at every pulse (the right-hand side has a kink there).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_REF_DING_H
#define FES_REF_DING_H

#include <stddef.h>

#include "fes/model.h"
#include "fes/train.h"

/* Force [N] (and C_N) at times t[0..n-1] (non-decreasing, >= 0) for train tr
 * (pulse scales: alpha, or lambda(current) with recruitment). tol is the
 * absolute and relative tolerance. Returns 0 on success. */
int ref_ding_eval(const fes_params *p, const fes_train *tr, const double *t, size_t n,
                  double *force, double *cn, double tol);

#endif
