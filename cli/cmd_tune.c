/*
 * cmd_tune.c - `fes tune`: PSO tuning of the PID gains on closed-loop
 * scenarios, beside Table 1's gains and a classical baseline under the same
 * settings; JSON that `fes control --gains` reads back.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <string.h>
#include <time.h>

#include <jansson.h>

#include "fes/result_json.h"
#include "fes/tune.h"
#include "knee.h"
#include "loop.h"

#define MAX_REFS 64

static const char usage[] =
    "usage: fes tune --model MODEL --period MS --ref REF [--ref REF ...] [--alpha-max X]\n"
    "                [--anti-windup ...] [--derivative ...] [--runs N] [--swarm N]\n"
    "                [--iters N] [--seed N] [--json OUT.json] [more options below]\n"
    "\n"
    "Tune the PID gains (Kp, Ki, Kd) with PSO: minimize the mean over the references\n"
    "of the tracking MSE (Eq. 10, 1 ms grid) of the closed loop, run exactly as\n"
    "'fes control' runs it with the same options. Reports the tuned gains beside\n"
    "Table 1's (0.0935, 0.0012, 0.1511) and a classical baseline (FOPDT fit of an\n"
    "open-loop step at the mean reference level; SIMC PI and Ziegler-Nichols PID)\n"
    "under the same settings. The JSON (default: standard output) has top-level Kp,\n"
    "Ki, Kd, mse: 'fes control --gains OUT.json' reads it.\n"
    "With --controller nmpc [--horizon N]: tune the NMPC's --w-rate and --w-effort\n"
    "instead, by the same PSO on log10 of each (1e-3..1e3 and 1e-4..1e2 N^2), on\n"
    "the same objective; the JSON has w_rate, w_effort, mse, ... (docs/nmpc.md).\n"
    "\n"
    "  --ref REF         a reference (V@D,... or file:PATH); repeat for several\n"
    "  --joint J         the muscle drives a seated knee (knee or a JSON file)\n"
    "  --ref-angle REF   tune the knee's angle loop on REF (degrees; needs --joint\n"
    "                    or a model with a joint; with --controller nmpc the\n"
    "                    NMPC's weights); the JSON's mse_deg2 in deg^2\n"
    "  --angle-min DEG   the angle loop's hard stop (fes control --angle-min)\n"
    "%s"
    "  --seed S          the seed of the PSO (runs use S, S+1, ...) and of the\n"
    "                    measurement noise, as fes control's --seed (default 1)\n"
    "  --noise-seed S    another seed for the noise alone (default: --seed's); the\n"
    "                    same noise for every candidate\n"
    "  --bounds B        search bounds, e.g. Kp=0:0.5,Ki=0:0.05,Kd=0:0.5 (those are\n"
    "                    the defaults; with --ref-angle Kp=0:0.02,Ki=0:0.01,Kd=0:0.3,\n"
    "                    per degree; name any subset)\n"
    "  --effort W        add W x mean(alpha^2) to each reference's MSE (W in N^2;\n"
    "                    default 0): prices the delivered amplitude\n"
    "  --pso NAME        ldiw (default: the most reliable at this budget, where the\n"
    "                    PSO's answer is the result; fes identify defaults to\n"
    "                    constriction, which converges faster, because LM polishes\n"
    "                    its runs), paper (w 0.9, c1 = c2 = 1.2: the paper's method)\n"
    "                    or constriction; docs/control.md compares them\n"
    "  --refine M        nm (default): polish the best of the PSO's answer and the\n"
    "                    SIMC and Ziegler-Nichols gains by Nelder-Mead on the same\n"
    "                    cost, within the bounds (at most --refine-evals N closed\n"
    "                    loops, default 300); none: the PSO's answer as it is (the\n"
    "                    default with --pso paper: the paper's method)\n"
    "  --swarm N         particles (default 10)\n"
    "  --iters N         iterations, the initial evaluation included (default 100)\n"
    "  --runs N          independent runs, seeds S, S+1, ... (default 1); the best is\n"
    "                    reported, with the mean and sd over the runs\n"
    "  --threads N       evaluate the swarm on N threads (default 1; 0: all cores);\n"
    "                    the result does not depend on it. One swarm iteration here\n"
    "                    is about a millisecond of work, too little to share out\n"
    "                    (fes identify, whose threads run whole independent fits,\n"
    "                    defaults to all cores); docs/control.md has the timings\n"
    "  --pulse-width US  the width of each phase of every pulse whose current the\n"
    "                    controller sets (default 500 us): a width model plays it\n"
    "  --json FILE       the result (default: standard output)\n"
    "\n"
    "example: fes tune --model paper --period 20 --ref 80@1000 --ref 120@1000 \\\n"
    "             --ref 150@1000 --json gains.json\n"
    "         fes control --model paper --gains gains.json --period 20 --ref 120@1000\n";

/* --bounds NAME=LO:HI[,...] into lb/ub (the library's grammar, the flag's
 * name added to its message). */
static int parse_bounds(const char *cmd, const char *arg, double *lb, double *ub)
{
    fes_error err;
    if (fes_tune_bounds_parse(arg, lb, ub, &err) < 0) {
        cli_msg(cmd, "--bounds: %s", err.msg);
        return -1;
    }
    return 0;
}

/* a scored entry's mse [N^2] (NaN where there is none) */
/* The "mse" of o for the summary line: "%.6g", or "none" where there is
 * no such result (no baseline), never "nan". */
static const char *json_mse(const json_t *o, char *buf, size_t n)
{
    const json_t *m = json_object_get(o, "mse");
    if (!m) /* the angle loop's */
        m = json_object_get(o, "mse_deg2");
    if (!json_is_number(m) || !isfinite(json_number_value(m)))
        return "none";
    snprintf(buf, n, "%.6g", json_number_value(m));
    return buf;
}

int cmd_tune(int argc, char **argv)
{
    const char *cmd = "tune";
    static const struct option longopts[] = {
        CLI_LOOP_LONGOPTS,
        CLI_NMPC_LONGOPTS,
        {"ref", required_argument, NULL, 'r'},
        {"runs", required_argument, NULL, 'u'},
        {"swarm", required_argument, NULL, 'w'},
        {"iters", required_argument, NULL, 'i'},
        {"seed", required_argument, NULL, 's'},
        {"pso", required_argument, NULL, 'p'},
        {"bounds", required_argument, NULL, 'b'},
        {"effort", required_argument, NULL, 'e'},
        {"threads", required_argument, NULL, 'T'},
        {"noise-seed", required_argument, NULL, 'N'},
        {"json", required_argument, NULL, 'j'},
        {"pulse-width", required_argument, NULL, 'W' + 256},
        {"refine", required_argument, NULL, 'R' + 256},
        {"refine-evals", required_argument, NULL, 'E' + 256},
        {"joint", required_argument, NULL, OPT_JOINT},
        {"ref-angle", required_argument, NULL, OPT_REF_ANGLE},
        {"angle-min", required_argument, NULL, OPT_ANGLE_MIN},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    static const int more[] = {OPT_REF_ANGLE, 0};
    cli_opts opts = {.cmd = cmd,
                     .shortopts = ":h",
                     .longopts = longopts,
                     .repeatable = "r",
                     .repeatable_vals = more};
    const char *joint = NULL;
    int angle = 0, plain_ref = 0;
    const char *bounds_arg = NULL;
    double angle_min = 0.0;
    cli_loop l;
    cli_loop_init(&l);
    double pulse_width = CLI_PULSE_WIDTH_DEFAULT_US;
    fes_tune_options to;
    fes_tune_options_init(&to);
    cli_nmpc nm;
    cli_nmpc_init(&nm);
    const char *ref_args[MAX_REFS];
    size_t n_refs = 0, threads = 1;
    const char *json = "-", *variant = fes_pso_variant_name(FES_PSO_LDIW), *refine = NULL;
    unsigned long long seed = 1;
    int noise_seed_given = 0;
    int c, rc = FES_EXIT_USAGE, taken;
    fes_ref *refs[MAX_REFS] = {0};
    fes_tune *tune = NULL;
    json_t *result = NULL;
    fes_ofile of = {0};
    fes_error err;
    fes_error_clear(&err);
    optind = 1;
    while ((c = cli_getopt(&opts, argc, argv)) != -1) {
        if ((taken = cli_loop_option(&l, cmd, c, optarg)) != 0 ||
            (taken = cli_nmpc_option(&nm, cmd, c, optarg)) != 0) {
            if (taken < 0)
                goto cleanup;
            continue;
        }
        switch (c) {
        case 'r':
        case OPT_REF_ANGLE:
            if (n_refs == MAX_REFS) {
                cli_msg(cmd, "%s: at most %d references", c == 'r' ? "--ref" : "--ref-angle",
                        MAX_REFS);
                goto cleanup;
            }
            *(c == 'r' ? &plain_ref : &angle) = 1;
            if (angle && plain_ref) {
                cli_msg(cmd, "--ref and --ref-angle: give one kind of reference");
                goto cleanup;
            }
            ref_args[n_refs++] = optarg;
            break;
        case OPT_JOINT: joint = optarg; break;
        case OPT_ANGLE_MIN:
            if (cli_double(cmd, "--angle-min", optarg, &angle_min) < 0)
                goto cleanup;
            break;
        case 'u':
            if (cli_size(cmd, "--runs", optarg, 1, FES_LIMIT_RUNS_MAX, &to.runs) < 0)
                goto cleanup;
            break;
        case 'w':
            if (cli_size(cmd, "--swarm", optarg, 1, FES_LIMIT_SWARM_MAX, &to.swarm) < 0)
                goto cleanup;
            break;
        case 'i':
            if (cli_size(cmd, "--iters", optarg, 1, FES_LIMIT_ITERS_MAX, &to.pso.max_iter) < 0)
                goto cleanup;
            break;
        case 's':
            if (cli_u64(cmd, "--seed", optarg, &seed) < 0)
                goto cleanup;
            break;
        case 'p': variant = optarg; break;
        case 'b': bounds_arg = optarg; break;
        case 'e':
            if (cli_double_min(cmd, "--effort", optarg, 0, 1, "N^2", &to.effort_weight) < 0)
                goto cleanup;
            break;
        case 'T':
            if (cli_size(cmd, "--threads", optarg, 0, FES_LIMIT_THREADS_MAX, &threads) < 0)
                goto cleanup;
            break;
        case 'N':
            if (cli_u64(cmd, "--noise-seed", optarg, &l.noise_seed) < 0)
                goto cleanup;
            noise_seed_given = 1;
            break;
        case 'j': json = optarg; break;
        case 'W' + 256:
            if (cli_double_min(cmd, "--pulse-width", optarg, 0, 0, "us", &pulse_width) < 0)
                goto cleanup;
            break;
        case 'R' + 256: refine = optarg; break;
        case 'E' + 256:
            if (cli_size(cmd, "--refine-evals", optarg, 1, FES_LIMIT_ITERS_MAX, &to.refine_evals) < 0)
                goto cleanup;
            break;
        case 'h':
            printf(usage, cli_loop_help);
            return FES_EXIT_OK;
        default: goto cleanup;
        }
    }
    if (!noise_seed_given)
        l.noise_seed = seed;
    if (n_refs == 0) {
        cli_msg(cmd, "--ref is required; see 'fes tune --help'");
        goto cleanup;
    }
    fes_pso_variant v;
    if (fes_pso_variant_parse(variant, &v) < 0) {
        cli_msg(cmd, "--pso: '%s' is not one of ldiw, paper, constriction", variant);
        goto cleanup;
    }
    to.pso.seed = (unsigned long)seed;
    to.pso.n_threads = threads;
    fes_tune_options_set_variant(&to, v);
    if (refine && cli_pick(cmd, "--refine", refine, fes_tune_refine_name, &to.refine) < 0)
        goto cleanup;
    {
        cli_files in, outs;
        cli_files_init(&in);
        cli_files_init(&outs);
        cli_files_add_model(&in, "--model", l.model);
        for (size_t r = 0; r < n_refs; r++)
            cli_files_add_ref(&in, "--ref", ref_args[r]);
        cli_files_add(&outs, "--json", json);
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
    }
    if ((rc = cli_loop_finish(&l, cmd)) != 0)
        goto cleanup;
    if (joint && (rc = cli_knee_joint(cmd, joint, &l)) != 0)
        goto cleanup;
    l.ctl.angle = angle;
    l.ctl.angle_min_deg = angle_min;
    l.ctl.pulse_width_us = pulse_width;
    rc = FES_EXIT_USAGE;
    /* the angle loop's own box, then what --bounds names of it */
    if (angle)
        fes_tune_options_angle(&to);
    if (bounds_arg && parse_bounds(cmd, bounds_arg, to.lb, to.ub) < 0)
        goto cleanup;
    if (nm.weight) {
        cli_msg(cmd, "%s: fes tune --controller nmpc tunes the weights", nm.weight);
        goto cleanup;
    }
    cli_nmpc_finish(&nm, cmd, &l.ctl);
    for (size_t r = 0; r < n_refs; r++) {
        if (!(refs[r] = fes_ref_alloc())) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
        if ((rc = fes_ref_from_spec(refs[r], ref_args[r], angle ? "--ref-angle" : "--ref",
                                    &err)) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto cleanup;
        }
    }
    if (nm.nmpc) {
        rc = cli_tune_nmpc(cmd, &l, (const fes_ref *const *)refs, ref_args, n_refs, &to,
                           variant, seed, json);
        goto cleanup;
    }
    if (!(tune = fes_tune_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_tune_set(tune, &l.p, (const fes_ref *const *)refs, n_refs, &l.ctl, &to,
                           &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }
    if ((rc = fes_ofile_open(&of, json, &err)) < 0) {
        cli_error(cmd, &err);
        rc = cli_exit_code(rc);
        goto cleanup;
    }

    double t0 = cli_now_s();
    fes_tune_result res;
    fes_tune_run(tune, &res);
    double elapsed = cli_now_s() - t0;

    fes_error berr;
    result = fes_tune_result_json(tune, &res, &l.p, &l.ctl, &to, v, seed, elapsed, ref_args,
                                  &berr);
    if (result) {
        json_t *base = json_object_get(result, "baseline");
        if (json_is_null(base))
            cli_msg(cmd, "warning: no classical baseline: %s", berr.msg);
        json_t *prov = cli_loop_provenance(&l, seed);
        json_object_set_new(result, "provenance", prov ? prov : json_null());
        if (angle)
            fes_angle_result_json(result);
    }
    if (!result || cli_json_put(&of, result) < 0) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    if ((rc = fes_ofile_commit(&of, &err)) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    char m1[32], m2[32], m3[32];
    fprintf(stderr,
            angle ? "fes tune: Kp %.6g Ki %.6g Kd %.6g: mean MSE %.6g deg^2 (Table 1 %s, SIMC %s, "
                    "Ziegler-Nichols %s) in %.3f s, %zu evaluations\n"
                  : "fes tune: Kp %.6g Ki %.6g Kd %.6g: mean MSE %.6g N^2 (Table 1 %s, SIMC %s, "
            "Ziegler-Nichols %s) in %.3f s, %zu evaluations\n",
            res.best.Kp, res.best.Ki, res.best.Kd, res.score.mse,
            json_mse(json_object_get(result, "table1"), m1, sizeof m1),
            json_mse(json_object_get(json_object_get(result, "baseline"), "simc"), m2, sizeof m2),
            json_mse(json_object_get(json_object_get(result, "baseline"), "zn"), m3, sizeof m3),
            elapsed, res.evals);
    if (res.refine != FES_TUNE_REFINE_NONE)
        fprintf(stderr, "fes tune: refined by Nelder-Mead from the %s gains in %zu evaluations "
                        "(the PSO alone: MSE %.6g %s)\n",
                fes_tune_from_name(res.refine_from), res.refine_evals, res.pso_score.mse,
                angle ? "deg^2" : "N^2");
    for (int d = 0; d < FES_TUNE_DIM; d++)
        if (res.on_bound[d])
            cli_msg(cmd, "warning: %s = %.6g sits on a bound of its search range: widen it "
                         "with --bounds",
                    fes_tune_gain_name(d),
                    d == 0   ? res.best.Kp
                    : d == 1 ? res.best.Ki
                             : res.best.Kd);
    rc = FES_EXIT_OK;
cleanup:
    fes_ofile_abort(&of);
    json_decref(result);
    fes_tune_free(tune);
    for (size_t r = 0; r < n_refs; r++)
        fes_ref_free(refs[r]);
    return rc;
}
