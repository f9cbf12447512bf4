/*
 * study_population.c - `fes study population`: the study's scenarios on N
 * virtual subjects drawn around a model (fes/population.h), spread over the
 * machine's cores in chunks with a progress line; the distribution of each
 * metric as a table, the per-subject CSV, the JSON, a figure of the
 * distributions.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/joint_json.h"
#include "fes/json.h"
#include "fes/population.h"
#include "loop.h"
#include "plot.h"
#include "study.h"

static const char usage[] =
    "usage: fes study population --model MODEL --spread NAME=CV[,NAME=CV...]\n"
    "                            [--resample FITS.csv]\n"
    "                            --subjects N [--seed S] [--ref REF] [--period MS]\n"
    "                            [--gains G] [--tune] [--nmpc] [--no-fatigue]\n"
    "                            [--subjects-csv FILE] [--json FILE] [--plot FILE]\n"
    "                            [--corr A:B=R,...] [--threads N]\n"
    "                            [--joint J --ref-angle REF [--angle-min DEG]]\n"
    "\n"
    "A controller judged on N virtual subjects: each parameter named in --spread\n"
    "is log-normal with its median at MODEL's value and the coefficient of\n"
    "variation CV (R0 follows Km unless named). Subject i is seeded from (S, i):\n"
    "the same whatever N, --threads or chunking. On each subject, in the study's\n"
    "safe loop (130 mA, anti-windup), on the reference:\n"
    "  --gains G    scenario pid: these gains (KP,KI,KD or a gain file)\n"
    "  --tune       scenario pid_tuned: gains tuned on the subject's own model as\n"
    "               'fes tune' would (80, 120, 150 N for 1 s; seeded from (S, i))\n"
    "  --nmpc       scenario nmpc: the NMPC with the subject's own model\n"
    "(at least one). The distribution of mse, rmse and iae of each scenario:\n"
    "median, 5th and 95th percentiles (numpy's linear interpolation), the worst\n"
    "subject; subjects whose loop faulted or gave a non-finite metric are failed\n"
    "(counted, listed, left out).\n"
    "\n"
    "  --model MODEL       the model the subjects are drawn around (preset or JSON)\n"
    "  --spread LIST       NAME=CV,...: positive parameters only (A, tau1, tau2, Km,\n"
    "                      R0, tau_c, alpha_tau1, alpha_Km, tau_fat, ...)\n"
    "  --corr A:B=R,...    correlate the logarithms of spread parameters A and B\n"
    "                      by R in (-1, 1) (default: independent)\n"
    "  --resample FILE     fitted subjects to resample from: a CSV with a column per\n"
    "                      parameter (A, tau1, ...; a 'subject' column is ignored);\n"
    "                      subject i is a row drawn from its stream, with --spread\n"
    "                      (optional then) around the row's values\n"
    "  --subjects N        number of subjects (1 to 100000000)\n"
    "  --seed S            seed of the draws and the tunings (default 1)\n"
    "  --ref REF           the reference (default 80@1000,130@1000,180@1000)\n"
    "  --period MS         pulse period (default 20 ms)\n"
    "  --no-fatigue        drop the model's fatigue block (default: the subjects\n"
    "                      tire as the model does)\n"
    "  --subjects-csv FILE one row per subject: subject, the drawn parameters, then\n"
    "                      SCENARIO_mse, SCENARIO_rmse, SCENARIO_iae\n"
    "  --json FILE         the distribution (and the settings) as JSON\n"
    "  --plot FILE         the distributions of the MSE (FILE.png or FILE.svg)\n"
    "  --joint J           every subject drives a seated knee (knee or a joint\n"
    "                      JSON file; its parameters are not spread)\n"
    "  --ref-angle REF     control the knee's angle on REF (degrees) instead of the\n"
    "                      force: --gains per degree, --tune on REF itself in the\n"
    "                      angle loop's box, the NMPC's angle defaults; the metrics\n"
    "                      mse_deg2, rmse_deg, iae_deg_ms\n"
    "  --angle-min DEG     the angle loop's hard stop (default 0)\n"
    "  --threads N         threads (default 0: one per core; the numbers do not\n"
    "                      depend on it)\n"
    "\n"
    "example: fes study population --model paper --spread A=0.3,tau1=0.2,Km=0.3 \\\n"
    "             --subjects 1000 --gains 0.0935,0.0012,0.1511 --nmpc --json pop.json\n";

enum {
    OPT_TUNE = 256,
    OPT_NMPC,
    OPT_NOFAT,
    OPT_CSV,
    OPT_PLOT,
    OPT_CORR,
    OPT_POOL,
    OPT_JOINT,
    OPT_REF_ANGLE,
    OPT_ANGLE_MIN
};

/* The scenarios run, in order. */
static size_t runs(const fes_pop_options *o, int *sc)
{
    size_t n = 0;
    for (int s = 0; s < FES_POP_NSCEN; s++)
        if (o->run[s])
            sc[n++] = s;
    return n;
}

static int write_csv(const char *cmd, const char *path, const fes_population *pop,
                     const fes_pop_subject *sub, size_t n)
{
    fes_ofile of = {0};
    fes_error err;
    if (fes_ofile_open(&of, path, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_USAGE;
    }
    char name[96];
    size_t ncol = fes_population_column_name(pop, SIZE_MAX, name, sizeof name);
    for (size_t k = 0; k < ncol; k++) {
        fes_population_column_name(pop, k, name, sizeof name);
        fprintf(of.fp, "%s%s", name, k + 1 < ncol ? "," : "\n");
    }
    for (size_t i = 0; i < n; i++) {
        fprintf(of.fp, "%zu,", sub[i].index);
        for (size_t k = 1; k < ncol; k++)
            cli_put_exact(of.fp, fes_population_column_value(pop, &sub[i], k),
                          k + 1 < ncol ? "," : "\n");
    }
    if (fes_ofile_commit(&of, &err) < 0) {
        cli_error(cmd, &err);
        fes_ofile_abort(&of);
        return FES_EXIT_FAIL;
    }
    return 0;
}

/* The table of the distribution on stdout. */
static int print_table(const char *cmd, const fes_population *pop, const fes_pop_subject *sub,
                       size_t n)
{
    int sc[FES_POP_NSCEN];
    size_t nrun = runs(fes_population_options(pop), sc);
    /* the metric's column as wide as its names (iae_deg_ms for the knee) */
    const int mw = fes_population_options(pop)->angle ? 10 : 5;
    printf("%-10s %-*s %12s %12s %12s %12s %8s %7s\n", "scenario", mw, "metric", "median", "p5",
           "p95", "worst", "subject", "failed");
    for (size_t r = 0; r < nrun; r++)
        for (int m = 0; m < FES_POP_NMETRIC; m++) {
            fes_pop_stat st;
            size_t nf;
            if (fes_population_stats(sub, n, sc[r], m, &st, &nf) < 0) {
                cli_msg(cmd, "out of memory");
                return FES_EXIT_FAIL;
            }
            char subj[24] = "-";
            if (st.n)
                snprintf(subj, sizeof subj, "%zu", st.worst_subject);
            printf("%-10s %-*s %12.6g %12.6g %12.6g %12.6g %8s %7zu\n",
                   fes_pop_scenario_name(sc[r]), mw, fes_population_metric_name(pop, m),
                   st.median, st.p5,
                   st.p95, st.worst, subj, nf);
        }
    return 0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Cumulative distributions of the MSE, one line per scenario, log x. */
static int draw(const char *cmd, const char *path, const fes_population *pop,
                const fes_pop_subject *sub, size_t n)
{
    int sc[FES_POP_NSCEN];
    size_t nrun = runs(fes_population_options(pop), sc);
    char *data = NULL, *body = NULL;
    size_t dlen = 0, blen = 0;
    FILE *d = open_memstream(&data, &dlen);
    FILE *b = d ? open_memstream(&body, &blen) : NULL;
    double *v = malloc((n ? n : 1) * sizeof *v);
    if (!d || !b || !v) {
        if (d)
            fclose(d);
        if (b)
            fclose(b);
        free(data);
        free(body);
        free(v);
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    fprintf(b,
            "set title 'fes study population: the distribution of the MSE over the subjects'\n"
            "set xlabel 'MSE (%s)'\nset ylabel 'fraction of the subjects'\nset logscale x\n"
            "set key bottom right\nset yrange [0:1]\nplot ",
            fes_population_options(pop)->angle ? "deg^2" : "N^2");
    for (size_t r = 0; r < nrun; r++) {
        size_t k = 0;
        for (size_t i = 0; i < n; i++)
            if (sub[i].status[sc[r]] == FES_POP_OK && sub[i].m[sc[r]][FES_POP_MSE] > 0)
                v[k++] = sub[i].m[sc[r]][FES_POP_MSE];
        qsort(v, k, sizeof *v, cmp_double);
        fprintf(d, "$%s << EOD\n", fes_pop_scenario_name(sc[r]));
        for (size_t j = 0; j < k; j++)
            fprintf(d, "%.10g %.10g\n", v[j], (double)(j + 1) / (double)k);
        fputs("EOD\n", d);
        fprintf(b, "%s$%s using 1:2 with steps lw 2 title '%s (%zu subjects)'",
                r ? ", " : "", fes_pop_scenario_name(sc[r]), fes_pop_scenario_name(sc[r]), k);
    }
    fputs("\n", b);
    fclose(d);
    fclose(b);
    free(v);
    int prc = plot_file_report(cmd, "--plot", path, 900, 600, data, body);
    free(data);
    free(body);
    return prc;
}

/* --resample FILE: the fitted subjects' table into o (its values in *values,
 * row-major; the table kept for its line numbers). 0, or the exit code. */
static int read_pool(const char *cmd, const char *path, const fes_params *p, fes_pop_options *o,
                     fes_table **t, double **values)
{
    fes_error err;
    if (fes_csv_read(path, FES_CSV_HEADER_REQUIRED, t, &err) < 0) {
        cli_msg(cmd, "--resample: %s", fes_error_format(&err, (char[1100]){0}, 1100));
        return FES_EXIT_USAGE;
    }
    const fes_table *tb = *t;
    const char *names[FES_IP_COUNT];
    size_t cols[FES_IP_COUNT], nc = 0;
    for (size_t c = 0; c < tb->ncols; c++) {
        if (strcmp(tb->names[c], "subject") == 0)
            continue;
        if (nc == FES_IP_COUNT) {
            cli_msg(cmd, "--resample: %s: more than %d parameter columns", path, FES_IP_COUNT);
            return FES_EXIT_USAGE;
        }
        names[nc] = tb->names[c];
        cols[nc++] = c;
    }
    if (tb->nrows && nc && !(*values = malloc(tb->nrows * nc * sizeof **values))) {
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    for (size_t r = 0; r < tb->nrows && nc; r++)
        for (size_t c = 0; c < nc; c++)
            (*values)[r * nc + c] = tb->cols[cols[c]][r];
    if (fes_pop_options_pool(o, p, names, nc, *values, tb->nrows, &err) < 0) {
        cli_msg(cmd, "--resample: %s: %s", path, err.msg);
        return FES_EXIT_USAGE;
    }
    return 0;
}

int cmd_study_population(int argc, char **argv)
{
    const char *cmd = "study population";
    static const struct option longopts[] = {
        {"model", required_argument, NULL, 'm'},   {"spread", required_argument, NULL, 'S'},
        {"subjects", required_argument, NULL, 'N'}, {"seed", required_argument, NULL, 's'},
        {"ref", required_argument, NULL, 'r'},     {"period", required_argument, NULL, 'P'},
        {"gains", required_argument, NULL, 'g'},   {"tune", no_argument, NULL, OPT_TUNE},
        {"nmpc", no_argument, NULL, OPT_NMPC},     {"no-fatigue", no_argument, NULL, OPT_NOFAT},
        {"subjects-csv", required_argument, NULL, OPT_CSV},
        {"json", required_argument, NULL, 'j'},    {"plot", required_argument, NULL, OPT_PLOT},
        {"threads", required_argument, NULL, 't'}, {"corr", required_argument, NULL, OPT_CORR},
        {"resample", required_argument, NULL, OPT_POOL},
        {"joint", required_argument, NULL, OPT_JOINT},
        {"ref-angle", required_argument, NULL, OPT_REF_ANGLE},
        {"angle-min", required_argument, NULL, OPT_ANGLE_MIN},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    cli_opts opts = {.cmd = cmd, .shortopts = ":h", .longopts = longopts};
    const char *model = NULL, *spread = NULL, *ref_arg = FES_POP_REF_DEFAULT, *gains = NULL;
    const char *csv = NULL, *json = NULL, *plot = NULL, *corr = NULL, *pool = NULL;
    size_t n_subjects = 0, threads = 0;
    unsigned long long seed = 1;
    double period = FES_POP_PERIOD_MS_DEFAULT;
    int tune = 0, nmpc = 0, nofat = 0, c, plain_ref = 0, angle = 0;
    const char *joint = NULL;
    double angle_min = 0.0;
    optind = 1;
    while ((c = cli_getopt(&opts, argc, argv)) != -1) {
        int bad = 0;
        switch (c) {
        case 'm': model = optarg; break;
        case 'S': spread = optarg; break;
        case 'N':
            bad = cli_size(cmd, "--subjects", optarg, 1, FES_POP_MAX_SUBJECTS, &n_subjects);
            break;
        case 's': bad = cli_u64(cmd, "--seed", optarg, &seed); break;
        case 'r':
        case OPT_REF_ANGLE:
            ref_arg = optarg;
            *(c == 'r' ? &plain_ref : &angle) = 1;
            if (angle && plain_ref) {
                cli_msg(cmd, "--ref and --ref-angle: give one kind of reference");
                bad = 1;
            }
            break;
        case OPT_JOINT: joint = optarg; break;
        case OPT_ANGLE_MIN: bad = cli_double(cmd, "--angle-min", optarg, &angle_min) < 0; break;
        case 'P': bad = cli_double_min(cmd, "--period", optarg, 0, 0, "ms", &period); break;
        case 'g': gains = optarg; break;
        case OPT_TUNE: tune = 1; break;
        case OPT_NMPC: nmpc = 1; break;
        case OPT_NOFAT: nofat = 1; break;
        case OPT_CSV: csv = optarg; break;
        case 'j': json = optarg; break;
        case OPT_PLOT: plot = optarg; break;
        case OPT_CORR: corr = optarg; break;
        case OPT_POOL: pool = optarg; break;
        case 't': bad = cli_size(cmd, "--threads", optarg, 0, 1024, &threads); break;
        case 'h': fputs(usage, stdout); return FES_EXIT_OK;
        default: return FES_EXIT_USAGE;
        }
        if (bad)
            return FES_EXIT_USAGE;
    }
    if (optind < argc) {
        cli_msg(cmd, "unexpected argument '%s'; see 'fes study population --help'",
                argv[optind]);
        return FES_EXIT_USAGE;
    }
    if (!model || (!spread && !pool) || !n_subjects) {
        cli_msg(cmd, "%s is required; see 'fes study population --help'",
                !model ? "--model" : !n_subjects ? "--subjects" : "--spread (or --resample)");
        return FES_EXIT_USAGE;
    }
    if (!gains && !tune && !nmpc) {
        cli_msg(cmd, "no scenario: give --gains, --tune or --nmpc (or several)");
        return FES_EXIT_USAGE;
    }
    char plot_gp[4200] = "";
    {
        cli_files in, outs;
        cli_files_init(&in);
        cli_files_add_model(&in, "--model", model);
        cli_files_add_ref(&in, angle ? "--ref-angle" : "--ref", ref_arg);
        if (joint && strcmp(joint, "knee") != 0)
            cli_files_add(&in, "--joint", joint);
        cli_files_add(&in, "--resample", pool);
        if (gains && strchr(gains, ',') == NULL)
            cli_files_add(&in, "--gains", gains);
        cli_files_init(&outs);
        cli_files_add(&outs, "--subjects-csv", csv);
        cli_files_add(&outs, "--json", json);
        if (plot) {
            if (!plot_kind(plot)) {
                cli_msg(cmd, "--plot: '%s' must end in .png or .svg", plot);
                return FES_EXIT_USAGE;
            }
            plot_script_path(plot, plot_gp, sizeof plot_gp);
            cli_files_add(&outs, "--plot", plot);
            cli_files_add(&outs, "--plot's script", plot_gp);
        }
        if (cli_check_outputs(cmd, &outs, &in) != 0)
            return FES_EXIT_USAGE;
    }
    fes_params p;
    int rc = cli_load_model(cmd, model, &p);
    if (rc != 0)
        return rc;
    fes_pop_options o;
    fes_pop_options_init(&o);
    o.n_subjects = n_subjects;
    o.seed = seed;
    o.period_ms = period;
    o.fatigue = !nofat;
    o.run[FES_POP_PID] = gains != NULL;
    o.run[FES_POP_PID_TUNED] = tune;
    o.run[FES_POP_NMPC] = nmpc;
    o.angle = angle;
    o.angle_min_deg = angle_min;
    fes_error err;
    if (joint) {
        if (fes_joint_resolve(joint, &o.joint, &err) < 0) {
            cli_error(cmd, &err);
            return cli_exit_code(err.code);
        }
        o.has_joint = 1;
    }
    if (gains && cli_parse_gains(cmd, gains, &o.gains) < 0)
        return FES_EXIT_USAGE;
    fes_table *fits = NULL;
    double *pool_v = NULL;
    if (pool && (rc = read_pool(cmd, pool, &p, &o, &fits, &pool_v)) != 0)
        goto pool_out; /* the table and the values read so far are freed there */
    rc = FES_EXIT_USAGE;
    if (spread && fes_pop_spread_parse(&o, &p, spread, &err) < 0) {
        cli_msg(cmd, "--spread: %s", err.msg);
        goto pool_out;
    }
    if (corr && fes_pop_corr_parse(&o, corr, &err) < 0) {
        cli_msg(cmd, "--corr: %s", err.msg);
        goto pool_out;
    }
    fes_ref *ref = fes_ref_alloc();
    fes_population *pop = fes_population_alloc();
    fes_pop_subject *sub = NULL;
    json_t *root = NULL;
    rc = FES_EXIT_FAIL;
    if (!ref || !pop) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (fes_ref_from_spec(ref, ref_arg, angle ? "--ref-angle" : "--ref", &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_USAGE;
        goto out;
    }
    if (fes_population_set(pop, &p, ref, &o, &err) < 0) {
        rc = cli_exit_code(err.code);
        if (!strcmp(err.source, "pool") && fits) {
            /* err.line is the fitted subject's row: name the file's line */
            size_t line = err.line >= 1 && err.line <= fits->nrows ? fits->lines[err.line - 1] : 0;
            cli_msg(cmd, "--resample: %s:%zu: %s", pool, line, err.msg);
        } else
            cli_msg(cmd, "%s%s",
                    !strcmp(err.source, "spread")        ? "--spread: "
                    : !strcmp(err.source, "correlation") ? "--corr: "
                                                         : "",
                    err.msg);
        goto out;
    }
    if ((csv && cli_probe_output(cmd, csv)) || (json && cli_probe_output(cmd, json)) ||
        (plot && (cli_probe_output(cmd, plot) || cli_probe_output(cmd, plot_gp)))) {
        rc = FES_EXIT_USAGE;
        goto out;
    }
    if (!(sub = calloc(n_subjects, sizeof *sub))) {
        cli_msg(cmd, "out of memory for %zu subjects", n_subjects);
        goto out;
    }
    /* chunks: a progress line between them, each long enough to keep every
     * thread busy */
    int tty = isatty(2);
    size_t chunk = 64, shown = 0;
    double t0 = cli_now_s();
    for (size_t i0 = 0; i0 < n_subjects; i0 += chunk) {
        size_t i1 = i0 + chunk < n_subjects ? i0 + chunk : n_subjects;
        if (fes_population_run(pop, i0, i1, threads, sub + i0, &err) < 0) {
            if (tty)
                fputc('\n', stderr);
            cli_error(cmd, &err);
            goto out;
        }
        /* on a terminal every chunk; in a log every tenth of the way */
        if (tty || i1 == n_subjects || 10 * i1 / n_subjects > shown) {
            shown = 10 * i1 / n_subjects;
            double dt = cli_now_s() - t0;
            fprintf(stderr, "%sfes %s: %zu/%zu subjects, %.1f s (%.3g subjects/s)%s",
                    tty ? "\r" : "", cmd, i1, n_subjects, dt, dt > 0 ? (double)i1 / dt : 0.0,
                    tty && i1 < n_subjects ? "" : "\n");
        }
    }
    if (!(root = fes_population_json(pop, sub, n_subjects, ref_arg))) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (csv && (rc = write_csv(cmd, csv, pop, sub, n_subjects)) != 0)
        goto out;
    rc = FES_EXIT_FAIL;
    if (json) {
        json_object_set_new(root, "provenance", cli_provenance());
        if (fes_json_write_file(root, json, &err) < 0) {
            cli_error(cmd, &err);
            goto out;
        }
    }
    if (plot && (rc = draw(cmd, plot, pop, sub, n_subjects)) != 0)
        goto out;
    rc = print_table(cmd, pop, sub, n_subjects);
out:
    json_decref(root);
    free(sub);
    fes_population_free(pop);
    fes_ref_free(ref);
pool_out:
    fes_table_free(fits);
    free(pool_v);
    return rc;
}
