/*
 * fes/motion.h - identification from the knee's motion: recordings of the
 * knee angle, and what a fit of them writes (docs/knee.md, "Identification
 * from motion"). The fit itself is fes_fit on a problem whose observable
 * is the angle (fes_ident_set_observable in fes/identify.h).
 *
 * Units: time ms, angle deg (knee flexion, 0 = full extension).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_MOTION_H
#define FES_MOTION_H

#include "fes/base.h"
#include "fes/identify.h"
#include "fes/io.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The default name of a recording's angle column. */
#define FES_ANGLE_COL_DEFAULT "theta_deg"

/**
 * fes_angle_series_read - a knee-angle recording: fes_series_read with
 * o->force_col naming the angle column (NULL or the default "force_n":
 * FES_ANGLE_COL_DEFAULT), every angle also within
 * +-FES_IDENT_ANGLE_MAX_DEG (err names the file, its line and the value).
 * The series' force_n[] holds the angle [deg]. Free with fes_series_free.
 */
FES_API int fes_angle_series_read(const char *path, const fes_series_options *o,
                                  fes_series **out, fes_error *err);

/** The knee angle records before any fit: a recording and its train (on
 *  one clock) as fes_ident_add_record takes them with the angle
 *  observable; for a train with pulses also fes_record_prepare's overlap
 *  rule. FES_OK or FES_EINVAL naming the recording. */
FES_API int fes_angle_record_check(const char *name, const fes_train *tr, const double *t_ms,
                                   const double *theta_deg, size_t n, fes_error *err);

struct json_t;

/**
 * fes_fit_motion_json - fes_fit_result_json for a fit of the knee's angle
 * into root: the fit's mean squared error as "mse_deg2" (and "rmse_deg",
 * "mse_deg2_mean", "mse_deg2_sd", each run's "mse_deg2" and
 * "mse_deg2_pso") instead of the force's G, "observable": "theta_deg",
 * "theta0_deg" (each recording's release angle; the joint block's
 * theta0_deg is the first's and its omega0_deg_s 0, so that the model
 * replays that recording), the joint's free values in each run and in
 * "mean", and, with LM, "identifiability": the
 * information of the angle residuals' Jacobian in log coordinates
 * (central differences) under noise of the fit's RMSE (1 deg when it is
 * 0): noise_sd_deg, parameters, d_criterion, predicted_se, correlation,
 * condition_number ("design" null: fes design plans force protocols).
 * FES_OK or FES_ENOMEM.
 */
FES_API int fes_fit_motion_json(const fes_ident *id, const fes_fit_options *o,
                                const fes_fit_result *res, double seconds, struct json_t *root);

#ifdef __cplusplus
}
#endif

#endif /* FES_MOTION_H */
