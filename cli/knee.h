/*
 * knee.h - the knee's options of `fes control` and `fes tune` (--joint,
 * --ref-angle, --angle-min) and the names of the angle loop's metrics.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_KNEE_H
#define FES_CLI_KNEE_H

#include <jansson.h>

#include "loop.h"

/* The options' codes, beyond any character the shared option tables use. */
enum { OPT_JOINT = 0x4b01, OPT_REF_ANGLE, OPT_ANGLE_MIN };

/* The joint named by --joint (knee or a file) on the loop's model and its
 * plant. 0, or the exit code with the message printed. */
int cli_knee_joint(const char *cmd, const char *joint, cli_loop *l);

/* Every "mse" [deg^2 in the angle loop] of a result, at any depth, as
 * "mse_deg2"; "rmse" as "rmse_deg", "iae" as "iae_deg_ms" and each step's
 * "ref_n" as "ref_deg". */
void cli_knee_mse_names(json_t *r);

#endif
