/*
 * cmd_identify.c - `fes identify`: fit Ding model parameters to recorded
 * force (Eq. 6) with PSO, then Levenberg-Marquardt.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <jansson.h>

#include "cli.h"
#include "fes/result_json.h"
#include "fes/design.h"
#include "fes/identify.h"
#include "fes/options.h"
#include "fes/io.h"
#include "fes/joint_json.h"
#include "fes/motion.h"
#include "fes/names.h"
#include "records.h"
#include "trace.h"

static const char usage[] =
    "usage: fes identify --data IN.csv --train SPEC [--data IN2.csv --train SPEC2 ...]\n"
    "                    [--free 4|5|6|NAMES] [--fix NAME=V,...] [--bounds NAME=LO:HI,...]\n"
    "                    [--pso constriction|paper|ldiw] [--runs N] [--swarm N] [--iters N]\n"
    "                    [--seed N] [--refine none|lm] [--cv loo|K] [--json OUT.json]\n"
    "                    [--plot FILE.png|FILE.svg] [--trace FILE.csv]\n"
    "                    [--joint knee|FILE [--angle-col NAME]]\n"
    "\n"
    "Identify the muscle model of a subject from recorded force: minimise the mean\n"
    "squared error G (Eq. 6) over every sample of every recording (fitted jointly);\n"
    "with --joint, from the knee's angle.\n"
    "Default method: up to 10 independent PSO runs (constriction coefficients, 10\n"
    "particles x 100 iterations, log-scaled search), each polished by Levenberg-\n"
    "Marquardt, stopping once two runs agree on the best point; the best is reported\n"
    "with standard errors. The paper's method, --pso paper --refine none, always\n"
    "runs all of them.\n"
    "\n"
    CLI_RECORDS_HELP
    "  --model MODEL   structure and held values (default paper: tau_c 20 ms); a\n"
    "                  model with a fatigue or recruitment block lets their\n"
    "                  parameters be free\n"
    "  --free SET      4: A,tau1,tau2,Km with R0 = Km + 1.04 (default); 5: and R0;\n"
    "                  6: and tau_c; or names, e.g. A,tau1,tau2,Km,alpha_A,tau_fat;\n"
    "                  a width model (ding2007) has a_scale for A, and pd0, pdt (us)\n"
    "  --fix NAME=V    hold parameters at values (e.g. tau_c=25,R0=1.5)\n"
    "  --bounds NAME=LO:HI   search bounds of free parameters (defaults: A 0.05:20 N/ms,\n"
    "                  tau1 1:500 ms, tau2 0:1000 ms, Km 0.005:5, R0 1:5, tau_c 1:200 ms,\n"
    "                  offset -100:100 N, pd0 0:400 us, pdt 5:2000 us; see\n"
    "                  docs/identify.md)\n"
    "  --pso NAME      constriction (default: the fastest to converge, and LM then\n"
    "                  polishes each run; fes tune defaults to ldiw, the steadiest\n"
    "                  when the PSO's answer is the result), paper (w 0.9, c1 = c2 =\n"
    "                  1.2) or ldiw\n"
    "  --runs N        at most N independent runs, seeds S, S+1, ... (default 10)\n"
    "  --swarm N       particles (default 10)    --iters N  iterations (default 100)\n"
    "  --seed S        seed of the first run (default 1)\n"
    "  --refine lm|none   polish each run with Levenberg-Marquardt (default lm)\n"
    "  --space log|linear  PSO search space (default log; linear with --pso paper)\n"
    "  --threads N     threads running the independent runs (default 0: all cores;\n"
    "                  each runs a whole fit, so sharing pays, unlike fes tune's\n"
    "                  millisecond swarm iterations); results do not depend on it\n"
    "  --dt MS         largest simulation step (default: as fes simulate)\n"
    "  --fresh-ms MS   with fatigue rates free beside other parameters: fit the\n"
    "                  others on the first MS ms first (default 2000; 0 searches\n"
    "                  every parameter at once on every sample)\n"
    ;

/* The rest of the help (one string would pass C11's 4095-character limit). */
static const char usage_flags[] =
    "  --joint J       identification from motion: the muscle drives a seated knee\n"
    "                  (knee or a JSON file with a joint block; a model with a joint\n"
    "                  block too), each --data holds t_ms,theta_deg, and the fit\n"
    "                  minimises the angle's MSE [deg^2], the knee at rest from each\n"
    "                  recording's first sample (at the mean angle before the first\n"
    "                  pulse): the muscle's parameters from a stimulated swing (the\n"
    "                  joint's held), or with --free\n"
    "                  damping,passive_scale and a train without pulses (rest:D) the\n"
    "                  joint's from a pendulum (leg-drop) test; theta0 frees the\n"
    "                  release angle too (docs/knee.md)\n"
    "  --angle-col NAME   the angle column (default theta_deg)\n"
    "  --cv loo|K      cross-validate: K folds (loo: one per recording), recording\n"
    "                  i in fold i mod K; each fold is fitted on the others with the\n"
    "                  same method and scored on its own: per-fold parameters, their\n"
    "                  spread, held-out MSE and R^2 (needs 2 or more recordings)\n"
    "  --json FILE     write every result (reads back as --model)\n"
    "  --plot FILE     a figure (.png or .svg, by gnuplot) of each recording against\n"
    "                  the fitted model, and the residuals; FILE.gp beside it redraws\n"
    "                  it (without gnuplot only the script is written, with a warning)\n"
    "  --trace FILE    the data behind the figure: CSV record,t_ms,data_n,model_n\n"
    "                  (record 1 is the first --data; model_n with the fitted offset)\n"
    "  -q, --quiet     no summary on standard output\n"
    "\n"
    "Flags: at_bound (the data pushed the value to a bound: widen it or fix the\n"
    "parameter), large_se (standard error above half the value), correlated (|r| >\n"
    "0.99 with another parameter), undetermined (the data do not constrain it).\n";

/* The options of identification from motion, beyond any character. */
enum { OPT_ID_JOINT = 0x4901, OPT_ID_ANGLE_COL };

/* The recordings fold f holds out, by their short labels. */
static void print_held(const fes_cv_result *cv, size_t f, const cli_records *rec, int width)
{
    char buf[256];
    size_t at = 0;
    buf[0] = '\0';
    for (size_t r = 0; r < cv->nrec && at < sizeof buf; r++)
        if (cv->fold_of[r] == f)
            at += (size_t)snprintf(buf + at, sizeof buf - at, "%s%s", at ? "," : "",
                                   trace_label(rec->data_path[r]));
    printf("%-*.*s", width, width, buf);
}

/* base: the model whose names the free quantities take (a_scale for a width
 * model, A otherwise). */
static void print_cv(const fes_cv_result *cv, const cli_records *rec, const fes_params *base)
{
    printf("\ncross-validation: %zu folds%s, each fitted on the other recordings and scored "
           "on its own\n",
           cv->k, cv->k == cv->nrec ? " (leave one out)" : "");
    printf("%-5s %-20s", "fold", "held out");
    for (size_t j = 0; j < cv->nfree; j++)
        printf(" %11s", fes_iparam_name(base, cv->which[j]));
    printf(" %12s %9s\n", "MSE (N^2)", "R^2");
    for (size_t f = 0; f < cv->k; f++) {
        const fes_cv_fold *fd = &cv->folds[f];
        printf("%-5zu ", f + 1);
        print_held(cv, f, rec, 20);
        for (size_t j = 0; j < cv->nfree; j++)
            printf(" %11.5g", fd->x[j]);
        printf(" %12.5g %9.5f\n", fd->score.mse, fd->score.r2);
    }
    printf("%-26s", "mean");
    for (size_t j = 0; j < cv->nfree; j++)
        printf(" %11.5g", cv->mean[j]);
    printf(" %12.5g %9.5f\n", cv->mse_mean, cv->r2_mean);
    printf("%-26s", "sd");
    for (size_t j = 0; j < cv->nfree; j++)
        printf(" %11.3g", cv->sd[j]);
    printf(" %12.3g %9.3g\n", cv->mse_sd, cv->r2_sd);
    printf("held-out MSE over every sample: %.5g N^2\n", cv->mse_pooled);
}

/* Without a joint a train must stimulate: name the pendulum test's way. */
static int refuse_rest_only(const cli_records *rec, const char *cmd)
{
    for (size_t i = 0; i < rec->nspec; i++) {
        fes_train *tr = fes_train_alloc();
        fes_error err;
        int rest = tr && fes_train_from_spec(tr, rec->spec[i], "--train", &err) == FES_OK &&
                   tr->n == 0;
        fes_train_free(tr);
        if (rest) {
            cli_msg(cmd, "--train '%s' (for %s) has no pulse: a train without pulses "
                    "(rest:D) is a pendulum test of a joint, fitted with --joint and --free "
                    "damping,passive_scale",
                    rec->spec[i], i < rec->ndata ? rec->data_path[i] : "no --data");
            return FES_EXIT_USAGE;
        }
    }
    return 0;
}

int cmd_identify(int argc, char **argv)
{
    const char *cmd = "identify";
    static const struct option longopts[] = {
        CLI_RECORDS_LONGOPTS,
        {"model", required_argument, NULL, 'm'},
        {"free", required_argument, NULL, 'F'},
        {"fix", required_argument, NULL, 'X'},
        {"bounds", required_argument, NULL, 'b'},
        {"pso", required_argument, NULL, 'p'},
        {"runs", required_argument, NULL, 'r'},
        {"swarm", required_argument, NULL, 'w'},
        {"iters", required_argument, NULL, 'i'},
        {"seed", required_argument, NULL, 'S'},
        {"refine", required_argument, NULL, 'R'},
        {"space", required_argument, NULL, 'x'},
        {"threads", required_argument, NULL, 'j'},
        {"fresh-ms", required_argument, NULL, 'E'},
        {"dt", required_argument, NULL, 'd'},
        {"json", required_argument, NULL, 'J'},
        {"cv", required_argument, NULL, 'K'},
        {"plot", required_argument, NULL, 'P'},
        {"trace", required_argument, NULL, 'W'},
        {"joint", required_argument, NULL, OPT_ID_JOINT},
        {"angle-col", required_argument, NULL, OPT_ID_ANGLE_COL},
        {"quiet", no_argument, NULL, 'q'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    cli_opts o = {.cmd = cmd, .shortopts = ":qh", .longopts = longopts, .repeatable = "DT"};
    cli_records rec;
    cli_records_init(&rec);
    const char *model = NULL, *free_arg = "4", *fix_arg = NULL, *bounds_arg = NULL;
    const char *json_path = NULL, *pso_name = NULL, *space_name = NULL, *cv_arg = NULL;
    const char *plot_path = NULL, *trace_path = NULL, *joint = NULL, *angle_col = NULL;
    fes_ofile of_trace = {0};
    double *pred[CLI_MAX_RECORDS] = {NULL};
    fes_ident_ws *ws = NULL;
    fes_cv_result cv;
    memset(&cv, 0, sizeof cv);
    size_t cv_k = 0;
    fes_fit_options fo;
    fes_fit_options_init(&fo);
    int refine = -1, quiet = 0, c, rc = FES_EXIT_USAGE;
    double dt = 0.0;
    fes_ident *id = NULL;
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    json_t *root = NULL;
    fes_error err;
    fes_error_clear(&err);
    size_t sz;
    unsigned long long u;
    optind = 1;
    while ((c = cli_getopt(&o, argc, argv)) != -1) {
        int h = cli_records_option(&rec, cmd, c, optarg, 1);
        if (h < 0)
            goto cleanup;
        if (h > 0)
            continue;
        switch (c) {
        case 'm': model = optarg; break;
        case 'F': free_arg = optarg; break;
        case 'X': fix_arg = optarg; break;
        case 'b': bounds_arg = optarg; break;
        case 'p': pso_name = optarg; break;
        case 'x': space_name = optarg; break;
        case 'r':
            if (cli_size(cmd, "--runs", optarg, 1, FES_LIMIT_RUNS_MAX, &sz) < 0)
                goto cleanup;
            fo.runs = sz;
            break;
        case 'w':
            if (cli_size(cmd, "--swarm", optarg, 1, FES_LIMIT_SWARM_MAX, &sz) < 0)
                goto cleanup;
            fo.swarm = sz;
            break;
        case 'i':
            if (cli_size(cmd, "--iters", optarg, 1, FES_LIMIT_ITERS_MAX, &sz) < 0)
                goto cleanup;
            fo.iters = sz;
            break;
        case 'S':
            if (cli_u64(cmd, "--seed", optarg, &u) < 0)
                goto cleanup;
            fo.seed = (unsigned long)u;
            break;
        case 'R':
            if (fes_fit_refine_parse(optarg, &refine) < 0) {
                cli_msg(cmd, "--refine: '%s' is not lm or none", optarg);
                goto cleanup;
            }
            break;
        case 'E':
            if (cli_double_min(cmd, "--fresh-ms", optarg, 0, 1, "ms", &fo.fresh_ms) < 0)
                goto cleanup;
            break;
        case 'j':
            if (cli_size(cmd, "--threads", optarg, 0, FES_LIMIT_THREADS_MAX, &sz) < 0)
                goto cleanup;
            fo.n_threads = sz;
            break;
        case 'd':
            if (cli_double_min(cmd, "--dt", optarg, 0, 0, "ms", &dt) < 0)
                goto cleanup;
            break;
        case 'J': json_path = optarg; break;
        case 'K': cv_arg = optarg; break;
        case 'P': plot_path = optarg; break;
        case 'W': trace_path = optarg; break;
        case OPT_ID_JOINT: joint = optarg; break;
        case OPT_ID_ANGLE_COL: angle_col = optarg; break;
        case 'q': quiet = 1; break;
        case 'h':
            fputs(usage, stdout);
            fputs(usage_flags, stdout);
            rc = FES_EXIT_OK;
            goto cleanup;
        default: goto cleanup;
        }
    }
    if (trace_check(cmd, &rec, model, json_path, plot_path, trace_path) != 0)
        goto cleanup;
    fes_joint jpreset;
    if (joint && fes_joint_preset(joint, &jpreset) != FES_OK) {
        cli_files in, outs;
        cli_files_init(&in);
        cli_files_init(&outs);
        cli_files_add(&in, "--joint", joint);
        cli_files_add(&outs, "--json", json_path);
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            goto cleanup;
    }
    if (cv_arg) {
        if (rec.ndata < 2) {
            cli_msg(cmd, "--cv needs at least 2 recordings (--data), got %zu", rec.ndata);
            goto cleanup;
        }
        if (strcmp(cv_arg, "loo") == 0)
            cv_k = rec.ndata;
        else if (cli_size(cmd, "--cv", cv_arg, 2, rec.ndata, &cv_k) < 0)
            goto cleanup;
    }
    if (pso_name) {
        fes_pso_variant v;
        if (fes_pso_variant_parse(pso_name, &v) < 0) {
            char names[128];
            cli_msg(cmd, "--pso: unknown variant '%s' (%s)", pso_name,
                    fes_names_join(fes_pso_variant_name_of, ", ", names, sizeof names));
            goto cleanup;
        }
        fes_fit_options_set_variant(&fo, v);
    }
    if (space_name) {
        if (fes_fit_space_parse(space_name, &fo.space) < 0) {
            cli_msg(cmd, "--space: '%s' is not log or linear", space_name);
            goto cleanup;
        }
    }
    if (refine >= 0)
        fo.refine_lm = refine;

    /* the model: structure, held values */
    fes_params base;
    if (model) {
        if ((rc = cli_load_model(cmd, model, &base)) != 0)
            goto cleanup;
    } else {
        fes_params_preset("paper", &base);
    }
    rc = FES_EXIT_USAGE;
    if (joint) {
        if (fes_joint_resolve(joint, &base.joint, &err) < 0) {
            cli_error(cmd, &err);
            goto cleanup;
        }
        base.has_joint = 1;
    }
    /* a model with a joint moves the knee: the recordings hold its angle */
    const int motion = base.has_joint;
    if (motion) {
        const char *bad_opt = plot_path ? "--plot" : trace_path ? "--trace" : cv_arg ? "--cv"
                              : rec.baseline != FES_BASELINE_NONE ? "--baseline"
                              : rec.opt.force_col != NULL && strcmp(rec.opt.force_col, "force_n")
                                  ? "--force-col"
                                  : NULL;
        if (bad_opt) {
            cli_msg(cmd, "%s is for force recordings; with a joint the recordings hold the "
                    "knee's angle (--angle-col names its column)", bad_opt);
            goto cleanup;
        }
        rec.opt.force_col = angle_col ? angle_col : FES_ANGLE_COL_DEFAULT;
        rec.opt.force_col_hint = "--angle-col";
    } else if (angle_col) {
        cli_msg(cmd, "--angle-col: the recordings hold force unless the model has a joint "
                "(--joint knee|FILE)");
        goto cleanup;
    }
    fes_fit_spec spec;
    fes_fit_spec_init(&spec, &base, fes_option_cli_name);
    if ((fix_arg && fes_fit_spec_parse_fix(&spec, fix_arg, &err) < 0) ||
        fes_fit_spec_parse_free(&spec, free_arg, &err) < 0) {
        cli_msg(cmd, "%s", err.msg);
        goto cleanup;
    }
    if (spec.n_free == 0 && rec.baseline != FES_BASELINE_FIT) {
        cli_msg(cmd, "no free parameter left (every one is held by --fix)");
        goto cleanup;
    }
    rec.keep_currents = base.has_recruitment;
    rec.angle = motion;
    if ((!motion && (rc = refuse_rest_only(&rec, cmd)) != 0) ||
        (rc = cli_records_load(&rec, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    if (!(id = fes_ident_alloc())) {
        cli_msg(cmd, "out of memory");
        rc = FES_EXIT_FAIL;
        goto cleanup;
    }
    fes_error_clear(&err);
    if ((motion && fes_ident_set_observable(id, FES_IDENT_ANGLE, &err) < 0) ||
        (bounds_arg && fes_fit_spec_parse_bounds(&spec, bounds_arg, &err) < 0) ||
        fes_fit_spec_apply(&spec, rec.baseline == FES_BASELINE_FIT, id, &err) < 0 ||
        fes_ident_set_dt(id, dt, &err) < 0) {
        cli_msg(cmd, "%s", err.msg);
        goto cleanup;
    }
    for (size_t i = 0; i < rec.n; i++) {
        const fes_series *s = rec.data[i];
        if (fes_ident_add_record(id, rec.data_path[i], rec.train[i], s->t_ms, s->force_n, s->n,
                                 &err) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(err.code);
            goto cleanup;
        }
    }

    double t0 = cli_now_s();
    fes_error_clear(&err);
    int frc = fes_fit(id, &fo, &res, &err);
    double seconds = cli_now_s() - t0;
    if (frc < 0) {
        cli_error(cmd, &err);
        rc = frc == FES_EBADFUNC ? FES_EXIT_USAGE : cli_exit_code(frc);
        goto cleanup;
    }
    if (cv_k) {
        double t1 = cli_now_s();
        fes_error_clear(&err);
        int crc = fes_fit_cv(id, cv_k, &fo, &cv, &err);
        seconds += cli_now_s() - t1;
        if (crc < 0) {
            cli_error(cmd, &err);
            rc = crc == FES_EBADFUNC ? FES_EXIT_USAGE : cli_exit_code(crc);
            goto cleanup;
        }
    }
    if (plot_path || trace_path) {
        if (!(ws = fes_ident_ws_alloc(id))) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
        for (size_t i = 0; i < rec.n; i++) {
            if (!(pred[i] = malloc(rec.data[i]->n * sizeof *pred[i]))) {
                cli_msg(cmd, "out of memory");
                rc = FES_EXIT_FAIL;
                goto cleanup;
            }
            int prc = fes_ident_predict(ws, res.x, i, pred[i]);
            if (prc < 0) {
                cli_msg(cmd, "%s: the fitted model cannot play this recording (%s)",
                        rec.data_path[i], fes_strerror(prc));
                rc = cli_exit_code(prc);
                goto cleanup;
            }
        }
        if (plot_path && (rc = trace_plot(cmd, plot_path,
                                          "fes identify: recordings against the fitted model",
                                          &rec, pred)) != 0)
            goto cleanup;
        if (trace_path && (rc = trace_put(cmd, &of_trace, trace_path, &rec, pred)) != 0)
            goto cleanup;
        rc = FES_EXIT_USAGE;
    }
    if (!quiet) {
        printf("fes identify: %zu recording%s, %zu samples, %zu free parameters; %s PSO, %zu "
               "run%s x %zu particles x %zu iterations%s\n",
               rec.n, rec.n > 1 ? "s" : "", res.n_samples, res.nfree,
               fes_pso_variant_name(fo.variant), fo.runs, fo.runs > 1 ? "s" : "", fo.swarm,
               fo.iters, fo.refine_lm ? ", then Levenberg-Marquardt" : "");
        /* passive_scale is the longest name */
        const int nw = motion ? 13 : 10;
        printf("%-*s %14s %12s %14s %12s  %-6s %s\n", nw, "parameter", "value", "std error",
               "mean of runs", "sd of runs", "unit", "flags");
        for (size_t k = 0; k < res.nfree; k++) {
            int i = res.which[k];
            char flags[96];
            fes_fit_flags_format(res.flags[k], ",", flags, sizeof flags);
            char se[32];
            snprintf(se, sizeof se, fes_fit_se_note(&res, k) ? "n/a" : "%.3g", res.se[k]);
            printf("%-*s %14.7g %12s %14.7g %12.3g  %-6s %s\n", nw, fes_iparam_name(&base, i), res.x[k],
                   se, res.mean[k], res.sd[k], fes_iparam_units[i], flags);
        }
        for (int i = 0; i < FES_P_COUNT; i++) {
            int free_i = 0;
            for (size_t k = 0; k < res.nfree; k++)
                free_i |= res.which[k] == i;
            if (free_i)
                continue;
            const char *why = i == FES_IP_R0 && !spec.fixed[FES_IP_R0] ? "(= Km + 1.04)" : "(held)";
            printf("%-*s %14.7g %12s %14s %12s  %-6s %s\n", nw, fes_iparam_name(&base, i),
                   fes_params_get(&res.params, i), "", "", "", fes_param_units[i], why);
        }
        for (size_t k = 0; k < res.nfree; k++) {
            double lo, hi, v = res.x[k];
            if (fes_fit_se_note(&res, k))
                printf("note: %s is %s\n", fes_iparam_names[res.which[k]],
                       fes_fit_se_note(&res, k));
            if (fes_iparam_published_range(res.which[k], &lo, &hi) == FES_OK && (v < lo || v > hi))
                printf("note: %s = %.4g lies outside the published values (%.4g to %.4g, "
                       "docs/identify.md)\n",
                       fes_iparam_names[res.which[k]], v, lo, hi);
        }
        double r0_lb, r0_ub;
        if (!spec.fixed[FES_IP_R0] && fes_fit_r0_out_of_bounds(&res, &r0_lb, &r0_ub))
            printf("note: R0 = Km + 1.04 = %.4g lies outside R0's own bounds (%.4g:%.4g)\n",
                   res.params.R0, r0_lb, r0_ub);
        if (res.staged)
            printf("staged fatigue fit: the force parameters first on the first %.9g ms of "
                   "each recording, then every parameter on every sample\n",
                   fo.fresh_ms);
        if (motion) {
            int th_free = 0;
            for (size_t k = 0; k < res.nfree; k++)
                th_free |= res.which[k] == FES_IP_THETA0;
            for (size_t i = 0; i < rec.n; i++) {
                const fes_train *tr = rec.train[i];
                int pre = tr->n > 0 && tr->t_ms[0] > rec.data[i]->t_ms[0];
                printf("%s: the knee released at rest at %.6g deg (%s)\n",
                       trace_label(rec.data_path[i]),
                       th_free ? res.params.joint.theta0_deg : fes_ident_theta0_deg(id, i),
                       th_free ? "theta0, fitted"
                       : pre   ? "the mean angle before the first pulse"
                               : "its first sample");
            }
            printf("angle MSE = %.7g deg^2 (RMSE %.4g deg); runs: MSE mean %.4g, sd %.3g; %zu "
                   "evaluations in %.3f s\n",
                   res.G, sqrt(res.G), res.G_mean, res.G_sd, res.evals, seconds);
        } else {
            printf("G = %.7g N^2 (RMSE %.4g N); runs: G mean %.4g, sd %.3g; %zu evaluations "
                   "in %.3f s\n",
                   res.G, sqrt(res.G), res.G_mean, res.G_sd, res.evals, seconds);
        }
        if (isfinite(res.cond))
            printf("condition number of the Jacobian: %.3g\n", res.cond);
        if (cv_k)
            print_cv(&cv, &rec, &base);
    }

    if (json_path) {
        root = json_object();
        json_t *prov = cli_provenance();
        json_object_set_new(root, "provenance", prov ? prov : json_null());
        json_t *data = json_array();
        for (size_t i = 0; i < rec.n; i++)
            json_array_append_new(data, json_pack("{s:s,s:s,s:I,s:o}", "file", rec.data_path[i],
                                                  "train", rec.spec[i], "n",
                                                  (json_int_t)rec.data[i]->n,
                                                  motion ? "angle_col" : "baseline_n",
                                                  motion ? json_string(rec.opt.force_col)
                                                         : cli_num(rec.baseline_n[i])));
        json_object_set_new(root, "data", data);
        if (motion ? fes_fit_motion_json(id, &fo, &res, seconds, root) < 0
                   : (fes_fit_result_json(id, &fo, &res, seconds, root) < 0 ||
                      (fo.refine_lm && fes_identifiability_json(id, &res, root) < 0))) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
        if (cv_k)
            json_object_set_new(root, "cv", fes_cv_result_json(&cv, (const char *const *)rec.data_path, &base));
    }
    /* the trace and the JSON appear together or not at all */
    if ((rc = trace_commit(cmd, &of_trace, json_path, root)) != 0)
        goto cleanup;
    rc = FES_EXIT_OK;
cleanup:
    fes_ofile_abort(&of_trace);
    json_decref(root);
    fes_cv_result_release(&cv);
    fes_ident_ws_free(ws);
    for (size_t i = 0; i < CLI_MAX_RECORDS; i++)
        free(pred[i]);
    fes_fit_result_release(&res);
    fes_ident_free(id);
    cli_records_release(&rec);
    return rc;
}
