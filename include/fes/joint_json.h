/*
 * fes/joint_json.h - the model file's `joint` and `angle` blocks, and the
 * joint named on the command line (a preset or a file).
 *
 *   "joint": {"type": "knee", "mass_kg", "com_m", "inertia_kgm2",
 *             "damping_nms_per_rad", "hip_deg", "ankle_deg", "passive_scale",
 *             "moment_arm_m" | "moment_arm_cubic_m": [c0, c1, c2, c3],
 *             "theta0_deg", "omega0_deg_s"}
 *   "angle": {"a", "b", "theta_ref_deg"}
 *
 * In the joint block every key is optional: a missing one takes the `knee`
 * preset's value, a missing theta0_deg the block's own passive rest angle
 * (fes_joint_equilibrium_deg). In the angle block a and b are required and
 * theta_ref_deg is 90 deg unless given. Unknown keys, non-numbers and
 * non-finite values are errors, and the values are validated
 * (fes_joint_validate, fes_angle_validate).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_JOINT_JSON_H
#define FES_JOINT_JSON_H

#include "fes/base.h"
#include "fes/joint.h"
#include "fes/json.h"

#ifdef __cplusplus
extern "C" {
#endif

/** fes_joint_from_json - read a joint block `o` into *j; messages begin
 *  with "joint:". FES_EPARSE or FES_EINVAL with err set. */
FES_API int fes_joint_from_json(const struct json_t *o, fes_joint *j, fes_error *err);

/** fes_angle_from_json - read an angle block `o` into *g. */
FES_API int fes_angle_from_json(const struct json_t *o, fes_angle *g, fes_error *err);

/** fes_joint_to_json - the joint block of *j (a new reference, NULL when
 *  out of memory). */
FES_API struct json_t *fes_joint_to_json(const fes_joint *j);

/** fes_angle_to_json - the angle block of *g. */
FES_API struct json_t *fes_angle_to_json(const fes_angle *g);

/**
 * fes_joint_resolve - the joint a command line names: a preset ("knee") or
 * a JSON file holding the block alone or {"joint": {...}} (other top-level
 * keys then ignored). Messages name the file.
 */
FES_API int fes_joint_resolve(const char *arg, fes_joint *j, fes_error *err);

#ifdef __cplusplus
}
#endif

#endif /* FES_JOINT_JSON_H */
