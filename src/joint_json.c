/*
 * joint_json.c - the model file's joint and angle blocks, read and written,
 * and the joint a command line names (see fes/joint_json.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include <jansson.h>

#include "fes/joint_json.h"
#include "fes_internal.h"

static int number(json_t *v, const char *block, const char *key, double *out, fes_error *err)
{
    if (!json_is_number(v))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "%s: '%s' must be a number",
                             block, key);
    double x = json_number_value(v);
    if (!isfinite(x))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "%s: '%s' must be finite",
                             block, key);
    *out = x;
    return FES_OK;
}

static int read_cubic(json_t *v, fes_joint *j, fes_error *err)
{
    if (!json_is_array(v) || json_array_size(v) != 4)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "joint: 'moment_arm_cubic_m' must be an array of 4 numbers "
                             "[c0, c1, c2, c3] (m, theta in rad)");
    for (size_t i = 0; i < 4; i++) {
        int rc = number(json_array_get(v, i), "joint", "moment_arm_cubic_m", &j->arm_cubic[i],
                        err);
        if (rc < 0)
            return rc;
    }
    j->cubic = 1;
    return FES_OK;
}

int fes_joint_from_json(const json_t *co, fes_joint *j, fes_error *err)
{
    json_t *o = (json_t *)co; /* jansson iterates through non-const pointers */
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'joint' must be an object");
    fes_joint_preset("knee", j);
    static const char *const keys[] = {"mass_kg",       "com_m",     "inertia_kgm2",
                                       "damping_nms_per_rad", "hip_deg", "ankle_deg",
                                       "passive_scale", "moment_arm_m", "theta0_deg",
                                       "omega0_deg_s"};
    double *dst[] = {&j->mass_kg,       &j->com_m,        &j->inertia_kgm2,
                     &j->damping_nms_per_rad, &j->hip_deg, &j->ankle_deg,
                     &j->passive_scale, &j->moment_arm_m, &j->theta0_deg,
                     &j->omega0_deg_s};
    const size_t nk = sizeof keys / sizeof keys[0];
    int have_theta0 = 0, have_const = 0;
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        if (strcmp(key, "type") == 0) {
            if (!json_is_string(v) || strcmp(json_string_value(v), "knee") != 0)
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "joint: 'type' must be \"knee\" (the only joint)");
            continue;
        }
        if (strcmp(key, "moment_arm_cubic_m") == 0) {
            int rc = read_cubic(v, j, err);
            if (rc < 0)
                return rc;
            continue;
        }
        size_t i = 0;
        while (i < nk && strcmp(key, keys[i]) != 0)
            i++;
        if (i == nk)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "joint: unknown key '%s' (known: type, mass_kg, com_m, "
                                 "inertia_kgm2, damping_nms_per_rad, hip_deg, ankle_deg, "
                                 "passive_scale, moment_arm_m, moment_arm_cubic_m, theta0_deg, "
                                 "omega0_deg_s)",
                                 key);
        int rc = number(v, "joint", key, dst[i], err);
        if (rc < 0)
            return rc;
        have_theta0 |= dst[i] == &j->theta0_deg;
        have_const |= dst[i] == &j->moment_arm_m;
    }
    if (have_const && j->cubic)
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "joint: 'moment_arm_m' and 'moment_arm_cubic_m': give one of them");
    if (!have_theta0) {
        /* the rest angle of a valid joint only (the preset's start meanwhile) */
        int rc = fes_joint_validate(j, err);
        if (rc < 0)
            return rc;
        j->theta0_deg = fes_joint_equilibrium_deg(j);
        if (isnan(j->theta0_deg))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "joint: no passive rest angle in -60..180 deg to start from: "
                                 "give 'theta0_deg'");
    }
    return fes_joint_validate(j, err);
}

json_t *fes_joint_to_json(const fes_joint *j)
{
    fes_io_init();
    json_t *o = json_pack("{s:s,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f,s:f}", "type", "knee", "mass_kg",
                          j->mass_kg, "com_m", j->com_m, "inertia_kgm2", j->inertia_kgm2,
                          "damping_nms_per_rad", j->damping_nms_per_rad, "hip_deg", j->hip_deg,
                          "ankle_deg", j->ankle_deg, "passive_scale", j->passive_scale,
                          "theta0_deg", j->theta0_deg, "omega0_deg_s", j->omega0_deg_s);
    if (!o)
        return NULL;
    json_t *arm = j->cubic ? json_pack("[f,f,f,f]", j->arm_cubic[0], j->arm_cubic[1],
                                       j->arm_cubic[2], j->arm_cubic[3])
                           : json_real(j->moment_arm_m);
    if (!arm ||
        json_object_set_new(o, j->cubic ? "moment_arm_cubic_m" : "moment_arm_m", arm) < 0) {
        json_decref(o);
        return NULL;
    }
    return o;
}

json_t *fes_angle_to_json(const fes_angle *g)
{
    fes_io_init();
    return json_pack("{s:f,s:f,s:f}", "a", g->a, "b", g->b, "theta_ref_deg", g->theta_ref_deg);
}

int fes_joint_resolve(const char *arg, fes_joint *j, fes_error *err)
{
    fes_error_clear(err);
    if (!arg || !*arg)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "empty joint name");
    if (fes_joint_preset(arg, j) == FES_OK)
        return FES_OK;
    if (access(arg, F_OK) != 0 && !strchr(arg, '/') && !strchr(arg, '.'))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "'%.200s' is neither a joint preset (knee) nor a file", arg);
    json_t *root;
    int rc = fes_json_load_file(arg, &root, err);
    if (rc < 0)
        return rc;
    json_t *blk = json_is_object(root) ? json_object_get(root, "joint") : NULL;
    rc = fes_joint_from_json(blk ? blk : root, j, err);
    json_decref(root);
    if (rc < 0 && err && err->source[0] == '\0')
        snprintf(err->source, sizeof err->source, "%s", arg);
    return rc;
}
