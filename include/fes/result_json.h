/*
 * fes/result_json.h - results as JSON, built here so that the command's
 * --json and the Python module's dicts say the same thing in the same
 * words: an identification result (`fes identify --json`, fes.identify;
 * docs/identify.md) and a closed loop's settings (the "settings" of `fes
 * control`, `fes tune` and their Python twins; docs/control.md).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_RESULT_JSON_H
#define FES_RESULT_JSON_H

#include "fes/control.h"
#include "fes/identify.h"
#include "fes/tune.h"
#include "fes/json.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * fes_fit_result_json - set on root what a fit found: "method" (the PSO
 * variant, swarm, iterations, runs asked and run, why it stopped, seed,
 * refinement, space, evaluations, `seconds` of wall time [s], staging),
 * "free", "bounds" (per free name, [lb, ub] in the parameter's units),
 * the model ("params", and "fatigue", "recruitment", "width" when it has
 * them: the model file's schema, so the result reads back as a model),
 * "offset_n" [N] when the offset is free, "G" [N^2], "rmse" [N],
 * "n_samples", with LM refinement "se" (null where not meaningful, the
 * reason in "se_note"), "correlation" and "condition_number", "flags",
 * "runs" (each run's params, G, G_pso, seed, evals, lm_iters, offset_n),
 * "mean", "sd", "G_mean" and "G_sd". Parameters are named for the model
 * (a_scale for a width model). Non-finite numbers are written as null.
 * Returns FES_OK, or FES_ENOMEM (root then holds part of it).
 */
FES_API int fes_fit_result_json(const fes_ident *id, const fes_fit_options *o,
                                const fes_fit_result *res, double seconds, struct json_t *root);

/**
 * fes_control_settings_json - a new object with the loop's settings:
 * period_ms [ms], alpha_min, alpha_max, anti_windup, kb, derivative,
 * integral, rate_max, soft_start_pulses, i_ident_ma and i_max_ma [mA],
 * recruitment (whether p has a recruitment curve), delay_pulses,
 * noise_sd_n [N], noise_seed, actuate ("current" or "width"), and by width
 * current_ma [mA], width_min_us and width_max_us [us] (null by current).
 * NULL if out of memory.
 */
FES_API struct json_t *fes_control_settings_json(const fes_params *p,
                                                 const fes_control_options *o);

/**
 * fes_control_metrics_json - a new object with a finished session's
 * metrics (fes_control_get_metrics): mse [N^2], rmse [N], iae [N ms],
 * alpha_min, alpha_max, alpha_mean, alpha2_mean, dalpha2_mean,
 * current_min_ma, current_max_ma, current_mean_ma [mA], voltage_max_v [V],
 * pulse_width_us [us] (o's), charge_per_pulse_uc, charge_per_pulse_max_uc,
 * charge_total_uc [uC], n_pulses, n_samples, duration_ms [ms], steps (each
 * reference step's t_ms, end_ms, ref_n, step_n, overshoot_pct, settle_ms,
 * mse), fault (null, or kind, pulse and t_ms) and o's gains Kp, Ki, Kd
 * (null with the NMPC, which has none). Non-finite numbers are null. NULL
 * if out of memory.
 */
FES_API struct json_t *fes_control_metrics_json(const fes_control *c,
                                                const fes_control_options *o);

/**
 * fes_tune_result_json - a new object with what fes_tune_run found on t
 * (set with muscle p, loop ctl and search o; PSO variant v, first seed
 * seed, `seconds` [s] of wall time): Kp, Ki, Kd, mse [N^2], cost, effort,
 * mse_per_ref, on_bound, runs, mean, sd, table1 and baseline (Table 1's and
 * the FOPDT/SIMC/Ziegler-Nichols gains scored on the same problem; baseline
 * null when it cannot be fitted, the reason in *baseline_err unless NULL),
 * refs (ref_names[i], NULL entries as null; the array may be NULL),
 * bounds, effort_weight, pso, settings, model and refine: the schema of
 * `fes tune --json`, which reads back as gains. Scores gains on t (so not
 * concurrently with another use of t). NULL if out of memory.
 */
FES_API struct json_t *fes_tune_result_json(fes_tune *t, const fes_tune_result *res,
                                            const fes_params *p, const fes_control_options *ctl,
                                            const fes_tune_options *o, fes_pso_variant v,
                                            unsigned long long seed, double seconds,
                                            const char *const *ref_names,
                                            fes_error *baseline_err);

/**
 * fes_cv_result_json - a new object for cross-validation cv (`fes
 * identify --cv`'s "cv"): k, the assignment, each fold's held-out
 * recordings (by names[r], the recordings' names in order), parameters
 * (named for model base: a_scale for a width model), MSE, R^2, training
 * cost and flags; the folds' mean and sd of each free value; the MSE and
 * R^2 summaries. Non-finite numbers are null. NULL when out of memory.
 */
FES_API struct json_t *fes_cv_result_json(const fes_cv_result *cv, const char *const *names,
                                          const fes_params *base);

/**
 * fes_angle_result_keys - how a result's keys read in the knee's angle loop
 * (fes_control_options.angle): pairs {force loop's name, angle loop's
 * name}, e.g. {"mse", "mse_deg2"}, ended by {NULL, NULL}. The one table of
 * the command's JSON and of Python's dicts.
 */
FES_API extern const char *const fes_angle_result_keys[][2];

/**
 * fes_angle_result_json - rename, in place and at any depth, every key of r
 * that fes_angle_result_keys names, except inside "settings" and "model"
 * (their names are the inputs'). NULL is a no-op.
 */
FES_API void fes_angle_result_json(struct json_t *r);

#ifdef __cplusplus
}
#endif

#endif /* FES_RESULT_JSON_H */
