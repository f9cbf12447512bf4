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

