/*
 * knee.c - see knee.h.
 *
 * SPDX-License-Identifier: MIT
 */
#include "knee.h"

#include <string.h>

#include "cli.h"
#include "fes/joint_json.h"
#include "fes/result_json.h"

int cli_knee_ref_option(const char *cmd, int c, const char *arg, const char **ref, int *angle,
                        const char **joint, double *angle_min, int *angle_min_given)
{
    switch (c) {
    case 'r':
    case OPT_REF_ANGLE:
        if (*ref) {
            cli_msg(cmd, "--ref and --ref-angle: give one of them");
            return -1;
        }
        *ref = arg;
        *angle = c == OPT_REF_ANGLE;
        return 1;
    case OPT_JOINT: *joint = arg; return 1;
    case OPT_ANGLE_MIN:
        if (cli_double(cmd, "--angle-min", arg, angle_min) < 0)
            return -1;
        if (angle_min_given)
            *angle_min_given = 1;
        return 1;
    default: return 0;
    }
}

int cli_knee_joint(const char *cmd, const char *joint, cli_loop *l)
{
    fes_error err;
    int rc = fes_joint_resolve(joint, &l->p.joint, &err);
    if (rc < 0) {
        cli_error(cmd, &err);
        return cli_exit_code(rc);
    }
    l->p.has_joint = 1;
    l->ctl.plant.joint = l->p.joint;
    l->ctl.plant.has_joint = 1;
    return 0;
}

