/*
 * knee.h - the knee's options of `fes control` and `fes tune` (--joint,
 * --ref-angle, --angle-min); the angle loop's metric names are the
 * library's (fes_angle_result_json).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_KNEE_H
#define FES_CLI_KNEE_H

#include "fes/result_json.h"
#include "loop.h"

/* The options' codes, beyond any character the shared option tables use. */
enum { OPT_JOINT = 0x4b01, OPT_REF_ANGLE, OPT_ANGLE_MIN };

/* The joint named by --joint (knee or a file) on the loop's model and its
 * plant. 0, or the exit code with the message printed. */
int cli_knee_joint(const char *cmd, const char *joint, cli_loop *l);

/* The loop's reference and knee options of `fes control` and `fes run`:
 * --ref (c 'r') or --ref-angle (one of them, into *ref and *angle),
 * --joint, --angle-min (and whether it was given, unless angle_min_given
 * is NULL). 1 when c was one of them, 0 when not, -1 after a message. */
int cli_knee_ref_option(const char *cmd, int c, const char *arg, const char **ref, int *angle,
                        const char **joint, double *angle_min, int *angle_min_given);

#endif
