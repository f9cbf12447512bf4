/*
 * fes/model_json.h - the model file, the one schema every command reads
 * and writes:
 *
 *   {"params": {"A", "tau1", "tau2", "Km", ["R0"], ["tau_c"]},
 *    ["fatigue": {"alpha_A", "alpha_tau1", "alpha_Km", "tau_fat",
 *                 ["r0_follows_km"]}],
 *    ["recruitment": {"ar", "bs", "Is", "cr"}],
 *    ["width": {"a_scale", "pd0_us", "pdt_us"}],
 *    ["offset_n": N]}
 *
 * With a width block (Ding 2007: A set by each pulse's width, fes/model.h)
 * "params" has no "A": a_scale [N/ms] takes its place (both is an error),
 * and its three keys are required.
 * The fatigue, recruitment and width blocks may also sit inside "params"; other
 * top-level keys are ignored (so the --json of fes identify reads back as
 * a model). A missing R0 is Km + 1.04, a missing tau_c 20 ms; missing
 * fatigue or recruitment keys take the typical values (fes_fatigue_default,
 * fes_recruitment_default). Inside the blocks an unknown key, a non-number
 * or a non-finite value is an error. The result is validated
 * (fes_params_validate). "offset_n" [N] is the constant a fit with a free
 * offset adds to the predicted force.
 *
 * Gain files are the top-level numbers {"Kp", "Ki", "Kd"} [alpha/N, per
 * pulse] (the --json of fes tune is one).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_MODEL_JSON_H
#define FES_MODEL_JSON_H

#include "fes/base.h"
#include "fes/json.h"
#include "fes/model.h"
#include "fes/pid.h"

#ifdef __cplusplus
extern "C" {
#endif

/** fes_model_file - what a model file holds. */
typedef struct fes_model_file {
    fes_params params; /* validated */
    double offset_n;   /* [N] "offset_n" if the file has a finite one, else 0 */
    int has_offset;    /* 1 if the file gave "offset_n" */
} fes_model_file;

/**
 * fes_model_from_json - read the schema above from the value root; name
 * (a file name) is the source of the messages.
 */
FES_API int fes_model_from_json(const struct json_t *root, const char *name,
                                fes_model_file *m, fes_error *err);

/** fes_model_read_file - fes_model_from_json on the file at path. */
FES_API int fes_model_read_file(const char *path, fes_model_file *m, fes_error *err);

/** fes_model_read_text - fes_model_from_json on a NUL-terminated text. */
FES_API int fes_model_read_text(const char *text, const char *name, fes_model_file *m,
                                fes_error *err);

/**
 * fes_model_resolve - a model by preset name or file: a name of
 * fes_preset_names is a preset (offset 0), anything else is read as a file.
 * An empty name, or a name that is no preset, no existing file and has no
 * '/' or '.', is FES_EINVAL with an empty err->source (the caller names
 * where the name came from).
 */
FES_API int fes_model_resolve(const char *model, fes_model_file *m, fes_error *err);

/**
 * fes_model_to_json - set "params" (and "fatigue", "recruitment" when p has
 * them) in the object root, replacing what was there. FES_ENOMEM if a value
 * could not be built.
 */
FES_API int fes_model_to_json(const fes_params *p, struct json_t *root);

/** fes_model_json - a new object holding only p's model (fes_model_to_json
 *  on an empty object), or NULL on OOM. */
FES_API struct json_t *fes_model_json(const fes_params *p);

/** fes_model_params_json - a new "params" object of p with the fatigue and
 *  recruitment blocks nested in it (the schema's second form: one value
 *  that reads back as a model), or NULL on OOM. */
FES_API struct json_t *fes_model_params_json(const fes_params *p);

/**
 * fes_gains_from_json - read a gain file's value: Kp, Ki and Kd top-level
 * numbers, finite and >= 0. A missing, non-numeric or out-of-range gain is
 * FES_EINVAL naming it, with name as the source.
 */
FES_API int fes_gains_from_json(const struct json_t *root, const char *name,
                                fes_pid_gains *g, fes_error *err);

/** fes_gains_check - FES_OK if every gain of g is finite and >= 0, else
 *  FES_EINVAL with err (source `name`, may be NULL) naming the gain and
 *  its value. What fes_gains_from_json checks, for gains given otherwise. */
FES_API int fes_gains_check(const fes_pid_gains *g, const char *name, fes_error *err);

/** fes_gains_read_file - fes_gains_from_json on the file at path; errors of
 *  the file itself (cannot open, malformed JSON) keep their own codes. */
FES_API int fes_gains_read_file(const char *path, fes_pid_gains *g, fes_error *err);

/** fes_gains_json - a new object {"Kp", "Ki", "Kd"}, or NULL on OOM. */
FES_API struct json_t *fes_gains_json(const fes_pid_gains *g);

/* ---- the names used before the model file had a module of its own ---- */

/** fes_params_from_json_file - fes_model_read_file, keeping the params. */
FES_API int fes_params_from_json_file(const char *path, fes_params *p, fes_error *err);

/** fes_params_from_json_text - fes_model_read_text, keeping the params. */
FES_API int fes_params_from_json_text(const char *text, const char *name, fes_params *p,
                                      fes_error *err);

/** fes_model_load - fes_model_resolve, keeping the params. */
FES_API int fes_model_load(const char *model, fes_params *p, fes_error *err);

/**
 * fes_params_to_json - a new object {"A": ..., ...} of p's base parameters
 * (the value of "params"), or NULL on OOM. fes_params_extensions_to_json
 * adds the "fatigue" and "recruitment" blocks to the top-level object root
 * when p has them. fes_model_to_json does both.
 */
FES_API struct json_t *fes_params_to_json(const fes_params *p);
FES_API int fes_params_extensions_to_json(const fes_params *p, struct json_t *root);

#ifdef __cplusplus
}
#endif

#endif /* FES_MODEL_JSON_H */
