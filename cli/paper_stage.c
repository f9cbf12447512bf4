/*
 * paper_stage.c - what every part of `fes paper` uses: the clock, the
 * progress lines on stderr, and the output files of the staging directory
 * (paper.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <time.h>

#include "cli.h"
#include "paper.h"

void paper_progress(const paper *P, const char *fmt, ...)
{
    if (!P->verbose)
        return;
    /* one write per line: the tuning cases report from their threads */
    char line[1024];
    int k = snprintf(line, sizeof line, "fes paper: [%5.2f s] ", cli_now_s() - P->t_start);
    va_list ap;
    va_start(ap, fmt);
    if (k > 0 && (size_t)k < sizeof line)
        vsnprintf(line + k, sizeof line - (size_t)k, fmt, ap);
    va_end(ap);
    fprintf(stderr, "%s\n", line);
}

int paper_open(const paper *P, const char *name, fes_ofile *of)
{
    char path[4400];
    fes_error err;
    snprintf(path, sizeof path, "%s/%s", P->stage, name);
    if (fes_ofile_open(of, path, &err) < 0) {
        cli_error(P->cmd, &err);
        return -1;
    }
    return 0;
}

int paper_commit(const paper *P, fes_ofile *of)
{
    fes_error err;
    if (fes_ofile_commit(of, &err) < 0) {
        cli_error(P->cmd, &err);
        return -1;
    }
    return 0;
}
