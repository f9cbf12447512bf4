/*
 * cli.h - what the subcommands of fes share: exit codes, the command table
 * entry, option-value parsing with messages that name the option.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_H
#define FES_CLI_H

#include <stdio.h>

#include "fes/base.h"

/* Exit codes (DESIGN.md section 4). */
enum { FES_EXIT_OK = 0, FES_EXIT_FAIL = 1, FES_EXIT_USAGE = 2 };

struct fes_cmd {
    const char *name;
    int (*run)(int argc, char **argv); /* returns the process exit code */
    const char *summary;               /* one line for `fes help` */
};

#endif
