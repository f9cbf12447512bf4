/*
 * ref_knee.h - an independent reference for the knee and the angle factor:
 * GSL's rk8pd at tight tolerance on the muscle and the knee as one ODE,
 * y = (C_N, F, A, tau1, Km, theta, omega), with Eq. 1 written with its
 * explicit sum over past pulses (not fes's closed form), the torque balance
 * J theta'' = m g l_c cos(theta) + s_p M_pass - B theta' - r(theta) F in SI
 * units and seconds, Riener & Edrich's moment and Marion's factor written
 * out here. Integration restarts at every pulse and every output time.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_REF_KNEE_H
#define FES_REF_KNEE_H

#include <stddef.h>

#include "fes/model.h"
#include "fes/train.h"

/* Force [N], knee angle [deg] (theta_deg may be NULL) at times t[0..n-1]
 * (non-decreasing, >= 0) for the train tr on p (p->has_joint: the knee;
 * otherwise a model with an angle factor held at hold_deg, NaN for its
 * theta_ref). tol is the absolute and relative tolerance. Returns 0 on
 * success. */
int ref_knee_eval(const fes_params *p, const fes_train *tr, double hold_deg, const double *t,
                  size_t n, double *force, double *theta_deg, double tol);

/* Veltink's family (p->family == FES_FAMILY_VELTINK, with Riener's fitness
 * if p->has_riener, driving p's knee if p->has_joint): the current
 * cur_ma[i] over [t0[i], t1[i]) (disjoint, in order; 0 elsewhere),
 * normalised and clamped to [0, 1]. Force [N], angle [deg] (or NULL) and
 * the activation a (or NULL) at t[0..n-1]. Returns 0 on success. */
int ref_knee_veltink(const fes_params *p, size_t nseg, const double *t0, const double *t1,
                     const double *cur_ma, const double *t, size_t n, double *force,
                     double *theta_deg, double *act, double tol);

#endif
