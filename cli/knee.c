/*
 * knee.c - see knee.h.
 *
 * SPDX-License-Identifier: MIT
 */
#include "knee.h"

#include <string.h>

#include "cli.h"
#include "fes/joint_json.h"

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

/* Rename key `from` of object o to `to`, if there. */
static void rename_key(json_t *o, const char *from, const char *to)
{
    json_t *v = json_object_get(o, from);
    if (v) {
        json_object_set(o, to, v);
        json_object_del(o, from);
    }
}

void cli_knee_mse_names(json_t *r)
{
    if (json_is_array(r)) {
        size_t i;
        json_t *v;
        json_array_foreach(r, i, v)
            cli_knee_mse_names(v);
        return;
    }
    if (!json_is_object(r))
        return;
    rename_key(r, "mse", "mse_deg2");
    rename_key(r, "rmse", "rmse_deg");
    rename_key(r, "iae", "iae_deg_ms");
    rename_key(r, "ref_n", "ref_deg");
    rename_key(r, "max_abs_err_last500_n", "max_abs_err_last500_deg");
    const char *key;
    json_t *v;
    void *tmp;
    json_object_foreach_safe(r, tmp, key, v)
    {
        if (strcmp(key, "settings") != 0 && strcmp(key, "model") != 0)
            cli_knee_mse_names(v);
    }
}
