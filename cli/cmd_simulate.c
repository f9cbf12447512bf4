/*
 * cmd_simulate.c - `fes simulate`: the force of a muscle model driven by a
 * pulse train, sampled on a uniform grid, as CSV.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/noise.h"
#include "fes/sim.h"

static const char usage[] =
    "usage: fes simulate --model MODEL --train SPEC [--dt MS] [--sample MS]\n"
    "                    [--until MS] [--noise N --seed S] [-o OUT.csv]\n"
    "\n"
    "Integrate Ding's muscle model for a stimulation train and write the\n"
    "force as CSV: t_ms,cn,force_n (plus a_n_per_ms,tau1_ms,km with fatigue),\n"
    "one row every --sample ms from 0 to the end of the train.\n"
    "\n"
    "  --model MODEL  preset (paper, ding2003, ding2003-fatigue, hmed2018) or\n"
    "                 a JSON file {\"params\": {A, tau1, tau2, Km, R0, tau_c}}\n"
    "  --train SPEC   segments joined by commas: cftN:D (a pulse every N ms\n"
    "                 for D ms), vftN:D, dftN:D, rest:D, file:PATH (CSV\n"
    "                 t_ms[,alpha|current_ma], absolute times)\n"
    "  --dt MS        largest internal step (default: 1 ms, smaller for fast\n"
    "                 muscles; error below 1e-4 N); output times never depend on it\n"
    "  --sample MS    output interval (default 1)\n"
    "  --until MS     end time instead of the end of the train\n"
    "  --noise N      add white Gaussian noise of N newtons (sd) to force_n, to\n"
    "                 make a synthetic recording (cn stays exact)\n"
    "  --seed S       seed of the noise (default 1): same seed, same bytes\n"
    "  -o FILE        output file (default: standard output); written only\n"
    "                 when the simulation succeeded\n"
    "\n"
    "example: fes simulate --model paper --train cft80:1000,rest:500,cft30:1000,rest:500 -o f.csv\n";

int cmd_simulate(int argc, char **argv)
{
    const char *cmd = "simulate";
    static const struct option longopts[] = {
        {"model", required_argument, NULL, 'm'}, {"train", required_argument, NULL, 't'},
        {"dt", required_argument, NULL, 'd'},    {"sample", required_argument, NULL, 's'},
        {"until", required_argument, NULL, 'u'}, {"output", required_argument, NULL, 'o'},
        {"noise", required_argument, NULL, 'n'}, {"seed", required_argument, NULL, 'S'},
        {"help", no_argument, NULL, 'h'},        {NULL, 0, NULL, 0}};
    cli_opts o = {.cmd = cmd, .shortopts = ":o:h", .longopts = longopts};
    const char *model = NULL, *spec = NULL, *out = "-";
    double dt = 0.0, sample = 1.0, until = (double)NAN, sigma = 0.0;
    unsigned long long seed = 1;
    fes_noise *noise = NULL;
    int c, rc = FES_EXIT_USAGE;
    fes_train *tr = NULL;
    fes_ofile of = {0};
    fes_error err;
    fes_error_clear(&err);
    optind = 1;
    while ((c = cli_getopt(&o, argc, argv)) != -1) {
        switch (c) {
        case 'm': model = optarg; break;
        case 't': spec = optarg; break;
        case 'd':
            if (cli_double_min(cmd, "--dt", optarg, 0, 0, "ms", &dt) < 0)
                goto cleanup;
            break;
        case 's':
            if (cli_double_min(cmd, "--sample", optarg, 0, 0, "ms", &sample) < 0)
                goto cleanup;
            break;
        case 'u':
            if (cli_double_min(cmd, "--until", optarg, 0, 1, "ms", &until) < 0)
                goto cleanup;
            break;
        case 'n':
            if (cli_double_min(cmd, "--noise", optarg, 0, 1, "N", &sigma) < 0)
                goto cleanup;
            if (sigma > FES_NOISE_SIGMA_MAX) {
                /* force + noise would overflow to inf in the CSV */
                cli_msg(cmd, "--noise: %s must be <= %g N", optarg, FES_NOISE_SIGMA_MAX);
                goto cleanup;
            }
            break;
        case 'S':
            if (cli_u64(cmd, "--seed", optarg, &seed) < 0)
                goto cleanup;
            break;
        case 'o': out = optarg; break;
        case 'h': fputs(usage, stdout); return FES_EXIT_OK;
        default: goto cleanup;
        }
    }
    if (!model || !spec) {
        cli_msg(cmd, "%s is required; see 'fes simulate --help'", !model ? "--model" : "--train");
        goto cleanup;
    }
    {
        cli_files in, outs;
        cli_files_init(&in);
        cli_files_init(&outs);
        cli_files_add_model(&in, "--model", model);
        cli_files_add_spec(&in, "--train", spec);
        cli_files_add(&outs, "-o", out);
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
    }
    fes_params p;
    if ((rc = cli_load_model(cmd, model, &p)) != 0)
        goto cleanup;
    if (!(tr = fes_train_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_train_from_spec(tr, spec, "--train", &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    fes_run run;
    if ((rc = fes_run_init(&run, &p, tr, dt, sample, until, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    if (sigma > 0 && !(noise = fes_noise_alloc(seed, sigma))) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_ofile_open(&of, out, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    fputs(p.has_fatigue ? "t_ms,cn,force_n,a_n_per_ms,tau1_ms,km\n" : "t_ms,cn,force_n\n", of.fp);
    fes_sample row;
    while ((rc = fes_run_next(&run, &row)) == FES_CONTINUE) {
        double force = row.force_n + (noise ? fes_noise_draw(noise) : 0.0);
        fprintf(of.fp, "%.10g,%.10g,%.10g", row.t_ms, row.cn, force);
        if (p.has_fatigue)
            fprintf(of.fp, ",%.10g,%.10g,%.10g", row.A, row.tau1_ms, row.Km);
        fputc('\n', of.fp);
    }
    if (rc < 0) {
        /* The failed sample is run.k (row is unset if the first one failed).
         * A step too long for the muscle is refused by fes_run_init, so the
         * cause is an overflow of the model itself. */
        cli_msg(cmd, "the simulation became non-finite at %.9g ms: the parameters are too "
                     "extreme (the force or the calcium overflows)",
                (double)run.k * sample);
        fes_ofile_abort(&of);
        rc = FES_EXIT_USAGE;
        goto cleanup;
    }
    if ((rc = fes_ofile_commit(&of, &err)) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    rc = FES_EXIT_OK;
cleanup:
    fes_ofile_abort(&of);
    fes_noise_free(noise);
    fes_train_free(tr);
    return rc;
}
