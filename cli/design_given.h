/*
 * design_given.h - the recordings of `fes design --given DIR`: loaded from
 * the manifest, fitted, and their information (design_given.c).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_DESIGN_GIVEN_H
#define FES_CLI_DESIGN_GIVEN_H

#include <stddef.h>

#include "fes/design.h"
#include "fes/io.h"

#define DESIGN_GIVEN_MAX 64

typedef struct design_given {
    size_t n;
    fes_series *data[DESIGN_GIVEN_MAX];
    fes_train *train[DESIGN_GIVEN_MAX];
    double rms_n; /* [N] the fit's residual RMS */
} design_given;

/* Read DIR/manifest.json's identification recordings (data and train,
 * relative to DIR; a pulse file's current_ma as alpha = current /
 * i_ident_ma, default 50). Returns 0 or an exit code after a message. */
int design_given_load(const char *cmd, const char *dir, design_given *g);

/* Fit the free parameters which[0..n-1] of base to them (fes_fit's default
 * method) into *fitted. Returns 0 or an exit code after a message. */
int design_given_fit(const char *cmd, design_given *g, const fes_params *base, const int *which,
                     size_t n, int r0_tie, fes_params *fitted);

/* Add their J^T J at s's model to M. Returns 0 or an exit code. */
int design_given_info(const char *cmd, const design_given *g, const fes_fim_setup *s, double *M);

void design_given_release(design_given *g);

#endif
