/*
 * refsim.c - an independent reference for the CLI tests: the force of a
 * model (preset or JSON) for a SPEC on the 1 ms grid, from GSL's rk8pd at
 * 1e-12 (tests/ref_ding.c), as CSV t_ms,force_n.
 *
 * usage: fes_refsim MODEL SPEC [END_MS]
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <stdlib.h>

#include "fes/io.h"
#include "ref_ding.h"

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: fes_refsim MODEL SPEC [END_MS]\n");
        return 2;
    }
    fes_params p;
    fes_error err;
    if (fes_model_load(argv[1], &p, &err) < 0) {
        fprintf(stderr, "refsim: %s\n", err.msg);
        return 2;
    }
    fes_train *tr = fes_train_alloc();
    if (fes_train_from_spec(tr, argv[2], "spec", &err) < 0) {
        fprintf(stderr, "refsim: %s\n", err.msg);
        return 2;
    }
    double end = argc > 3 ? atof(argv[3]) : tr->end_ms;
    size_t n = (size_t)end + 1;
    double *t = malloc(n * sizeof *t), *f = malloc(n * sizeof *f);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    if (ref_ding_eval(&p, tr, t, n, f, NULL, 1e-12) != 0) {
        fprintf(stderr, "refsim: integration failed\n");
        return 1;
    }
    printf("t_ms,force_n\n");
    for (size_t k = 0; k < n; k++)
        printf("%.17g,%.17g\n", t[k], f[k]);
    free(t);
    free(f);
    fes_train_free(tr);
    return 0;
}
