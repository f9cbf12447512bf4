/*
 * fes/fit_json.h - an identification result as JSON: the one schema of
 * `fes identify --json` and of the Python module's identify(), built here
 * so that both say the same thing in the same words (docs/identify.md).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_FIT_JSON_H
#define FES_FIT_JSON_H

#include "fes/identify.h"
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

#ifdef __cplusplus
}
#endif

#endif /* FES_FIT_JSON_H */
