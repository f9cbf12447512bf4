/*
 * refsim.c - an independent reference for the CLI tests: the force of a
 * model (preset or JSON) for a SPEC on the 1 ms grid, from GSL's rk8pd at
 * 1e-12 (tests/ref_ding.c), as CSV t_ms,force_n.
 *
 * usage: fes_refsim MODEL SPEC [END_MS]
 *        fes_refsim control MODEL KP,KI,KD PERIOD_MS ALPHA_MAX V@D[,V@D...]
 * The second form is the paper's closed loop (literal Eq. 8 PID on a
 * staircase, tests/ref_ding.c), independent of fes_sim, fes_pid and the
 * REF parser.
 *        fes_refsim knee MODEL SPEC JOINT|- ANGLE_DEG|- [END_MS]
 * The third form is the knee (tests/ref_knee.c): MODEL driving the joint
 * JOINT (a preset or a file, - for the model's own or none), or held at
 * ANGLE_DEG, as CSV t_ms,force_n,theta_deg.
 *        fes_refsim veltink MODEL SPEC JOINT|- I_IDENT_MA [END_MS]
 * The fourth is Veltink's family: the SPEC's cft/vft/dft segments read here
 * (independently of the SPEC parser) as I_IDENT_MA over each segment's
 * whole duration, 0 in rests, as CSV t_ms,force_n,theta_deg,a.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/io.h"
#include "fes/joint_json.h"
#include "ref_ding.h"
#include "ref_knee.h"

static int load_model(const char *name, fes_params *p)
{
    fes_error err;
    if (fes_model_load(name, p, &err) < 0) {
        fprintf(stderr, "refsim: %s\n", err.msg);
        return -1;
    }
    return 0;
}

static int closed_loop(int argc, char **argv)
{
    if (argc != 7) {
        fprintf(stderr, "usage: fes_refsim control MODEL KP,KI,KD PERIOD_MS ALPHA_MAX V@D,...\n");
        return 2;
    }
    fes_params p;
    if (load_model(argv[2], &p) < 0)
        return 2;
    double g[3], levels[64], dur[64], D = 0;
    if (sscanf(argv[3], "%lf,%lf,%lf", &g[0], &g[1], &g[2]) != 3) {
        fprintf(stderr, "refsim: bad gains\n");
        return 2;
    }
    size_t nl = 0;
    for (const char *s = argv[6]; s && *s && nl < 64; nl++) {
        if (sscanf(s, "%lf@%lf", &levels[nl], &dur[nl]) != 2) {
            fprintf(stderr, "refsim: bad staircase\n");
            return 2;
        }
        D += dur[nl];
        s = strchr(s, ',');
        s = s ? s + 1 : NULL;
    }
    size_t n = (size_t)D + 1, np, maxp = (size_t)(D / atof(argv[4])) + 2;
    double *f = malloc(n * sizeof *f), *a = malloc(maxp * sizeof *a);
    if (!f || !a ||
        ref_ding_closed_loop(&p, g, atof(argv[5]), atof(argv[4]), levels, dur, nl, f, n, a, maxp,
                             &np, 1e-12) != 0) {
        fprintf(stderr, "refsim: integration failed\n");
        return 1;
    }
    printf("t_ms,force_n\n");
    for (size_t k = 0; k < n; k++)
        printf("%zu,%.17g\n", k, f[k]);
    free(f);
    free(a);
    return 0;
}

/* The model MODEL with the joint JOINT (a preset or a file; "-" for none
 * beyond the model's own). */
static int load_with_joint(const char *model, const char *joint, fes_params *p)
{
    fes_error err;
    if (load_model(model, p) < 0)
        return -1;
    if (strcmp(joint, "-") != 0) {
        if (fes_joint_resolve(joint, &p->joint, &err) < 0) {
            fprintf(stderr, "refsim: %s\n", err.msg);
            return -1;
        }
        p->has_joint = 1;
    }
    return 0;
}

static int knee(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: fes_refsim knee MODEL SPEC JOINT|- ANGLE|- [END_MS]\n");
        return 2;
    }
    fes_params p;
    fes_error err;
    if (load_with_joint(argv[2], argv[4], &p) < 0)
        return 2;
    double hold = strcmp(argv[5], "-") == 0 ? (double)NAN : atof(argv[5]);
    fes_train *tr = fes_train_alloc();
    if (fes_train_from_spec(tr, argv[3], "spec", &err) < 0) {
        fprintf(stderr, "refsim: %s\n", err.msg);
        return 2;
    }
    double end = argc > 6 ? atof(argv[6]) : tr->end_ms;
    size_t n = (size_t)end + 1;
    double *t = malloc(n * sizeof *t), *f = malloc(n * sizeof *f), *th = malloc(n * sizeof *th);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    if (ref_knee_eval(&p, tr, hold, t, n, f, th, 1e-12) != 0) {
        fprintf(stderr, "refsim: integration failed\n");
        return 1;
    }
    printf("t_ms,force_n,theta_deg\n");
    for (size_t k = 0; k < n; k++)
        printf("%.17g,%.17g,%.17g\n", t[k], f[k], th[k]);
    free(t);
    free(f);
    free(th);
    fes_train_free(tr);
    return 0;
}

static int veltink(int argc, char **argv)
{
    if (argc < 6) {
        fprintf(stderr, "usage: fes_refsim veltink MODEL SPEC JOINT|- I_IDENT_MA [END_MS]\n");
        return 2;
    }
    fes_params p;
    fes_error err;
    if (load_with_joint(argv[2], argv[4], &p) < 0)
        return 2;
    double t0[256], t1[256], cur[256], T = 0.0;
    size_t ns = 0;
    for (const char *q = argv[3]; q && *q && ns < 256;) {
        char kind[8];
        double per, dur;
        if (sscanf(q, "rest:%lf", &dur) == 1) {
            T += dur;
        } else if (sscanf(q, "%3[a-z]%lf:%lf", kind, &per, &dur) == 3) {
            t0[ns] = T;
            t1[ns] = T + dur;
            cur[ns++] = atof(argv[5]);
            T += dur;
        } else {
            fprintf(stderr, "refsim: bad segment %s\n", q);
            return 2;
        }
        q = strchr(q, ',');
        q = q ? q + 1 : NULL;
    }
    double end = argc > 6 ? atof(argv[6]) : T;
    size_t n = (size_t)end + 1;
    double *t = malloc(n * sizeof *t), *f = malloc(n * sizeof *f), *th = malloc(n * sizeof *th),
           *a = malloc(n * sizeof *a);
    for (size_t k = 0; k < n; k++)
        t[k] = (double)k;
    if (ref_knee_veltink(&p, ns, t0, t1, cur, t, n, f, th, a, 1e-12) != 0) {
        fprintf(stderr, "refsim: integration failed\n");
        return 1;
    }
    printf("t_ms,force_n,theta_deg,a\n");
    for (size_t k = 0; k < n; k++)
        printf("%.17g,%.17g,%.17g,%.17g\n", t[k], f[k], th[k], a[k]);
    free(t);
    free(f);
    free(th);
    free(a);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "veltink") == 0)
        return veltink(argc, argv);
    if (argc > 1 && strcmp(argv[1], "knee") == 0)
        return knee(argc, argv);
    if (argc > 1 && strcmp(argv[1], "control") == 0)
        return closed_loop(argc, argv);
    if (argc < 3) {
        fprintf(stderr, "usage: fes_refsim MODEL SPEC [END_MS]\n");
        return 2;
    }
    fes_params p;
    fes_error err;
    if (load_model(argv[1], &p) < 0)
        return 2;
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
