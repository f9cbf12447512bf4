/*
 * cmd_validate.c - `fes validate`: score a model on recordings it was not
 * fitted to (Fig. 4 of the paper): MSE, RMSE, R^2 and the peak-force error.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/sim.h"
#include "records.h"
#include "trace.h"

static const char usage[] =
    "usage: fes validate --model MODEL --data IN.csv --train SPEC [--data ... --train ...]\n"
    "                    [--json OUT.json] [--plot FILE.png|FILE.svg] [--trace FILE.csv]\n"
    "\n"
    "Predict each recording with the model and print, one line per recording:\n"
    "samples, MSE (N^2), RMSE (N), R^2 (1 - SSE/SST about the data's mean), the\n"
    "largest recorded and predicted forces and their difference (N and %); then\n"
    "a summary row over every sample of every recording. Recordings are\n"
    "labelled by their file's base name (the JSON keeps the paths).\n"
    "\n"
    "  --model MODEL   preset or JSON (e.g. the --json of fes identify; its\n"
    "                  offset_n, if fitted, is added to the prediction)\n"
    CLI_RECORDS_HELP
    "  --json FILE     the scores as JSON\n"
    "  --plot FILE     a figure (.png or .svg, by gnuplot) of each recording against\n"
    "                  the model, and the residuals; FILE.gp beside it redraws it\n"
    "                  (without gnuplot only the script is written, with a warning)\n"
    "  --trace FILE    the data behind the figure: CSV record,t_ms,data_n,model_n\n"
    "                  (record 1 is the first --data; model_n with any offset_n)\n";

int cmd_validate(int argc, char **argv)
{
    const char *cmd = "validate";
    static const struct option longopts[] = {CLI_RECORDS_LONGOPTS,
                                             {"model", required_argument, NULL, 'm'},
                                             {"json", required_argument, NULL, 'J'},
                                             {"plot", required_argument, NULL, 'P'},
                                             {"trace", required_argument, NULL, 'W'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    cli_opts o = {.cmd = cmd, .shortopts = ":h", .longopts = longopts, .repeatable = "DT"};
    cli_records rec;
    cli_records_init(&rec);
    const char *model = NULL, *json_path = NULL, *plot_path = NULL, *trace_path = NULL;
    fes_ofile of_trace = {0};
    int c, rc = FES_EXIT_USAGE;
    double *pred[CLI_MAX_RECORDS] = {NULL};
    json_t *root = NULL;
    fes_error err;
    optind = 1;
    while ((c = cli_getopt(&o, argc, argv)) != -1) {
        int h = cli_records_option(&rec, cmd, c, optarg, 0);
        if (h < 0)
            goto cleanup;
        if (h > 0)
            continue;
        switch (c) {
        case 'm': model = optarg; break;
        case 'J': json_path = optarg; break;
        case 'P': plot_path = optarg; break;
        case 'W': trace_path = optarg; break;
        case 'h': fputs(usage, stdout); rc = FES_EXIT_OK; goto cleanup;
        default: goto cleanup;
        }
    }
    if (!model) {
        cli_msg(cmd, "--model is required; see 'fes validate --help'");
        goto cleanup;
    }
    if (trace_check(cmd, &rec, model, json_path, plot_path, trace_path) != 0)
        goto cleanup;
    fes_model_file mf;
    if ((rc = cli_resolve_model(cmd, model, &mf)) != 0)
        goto cleanup;
    const fes_params p = mf.params;
    const double offset = mf.offset_n;
    rec.keep_currents = p.has_recruitment;
    if ((rc = cli_records_load(&rec, cmd)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    root = json_object();
    json_t *prov = cli_provenance();
    json_object_set_new(root, "provenance", prov ? prov : json_null());
    json_object_set_new(root, "model", json_string(model));
    json_object_set_new(root, "params", fes_params_to_json(&p));
    /* Score every recording before printing anything: a rejected one (a
     * train the model cannot play) must not leave the lines of the others
     * on standard output. */
    fes_fit_score sc[CLI_MAX_RECORDS];
    double sse_all = 0;
    size_t n_all = 0;
    for (size_t i = 0; i < rec.n; i++) {
        const fes_series *s = rec.data[i];
        if (!(pred[i] = malloc(s->n * sizeof *pred[i]))) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
        fes_error_clear(&err);
        int src = fes_sim_eval(&p, rec.train[i], 0, s->t_ms, s->n, pred[i], NULL, &err);
        if (src < 0) {
            /* The details name the recording (the train is its --train). */
            snprintf(err.source, sizeof err.source, "%s", rec.data_path[i]);
            cli_error(cmd, &err);
            rc = cli_exit_code(src);
            goto cleanup;
        }
        for (size_t k = 0; k < s->n; k++)
            pred[i][k] += offset;
        fes_fit_score_compute(s->force_n, pred[i], s->n, &sc[i]);
        sse_all += sc[i].mse * (double)sc[i].n;
        n_all += sc[i].n;
    }
    /* every sample of every recording, pooled (R^2 about the pooled mean) */
    fes_fit_score all;
    {
        double *d = malloc((n_all ? n_all : 1) * sizeof *d), *m = malloc((n_all ? n_all : 1) * sizeof *m);
        if (!d || !m) {
            free(d);
            free(m);
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto cleanup;
        }
        size_t at = 0;
        for (size_t i = 0; i < rec.n; i++) {
            memcpy(d + at, rec.data[i]->force_n, rec.data[i]->n * sizeof *d);
            memcpy(m + at, pred[i], rec.data[i]->n * sizeof *m);
            at += rec.data[i]->n;
        }
        fes_fit_score_compute(d, m, n_all, &all);
        free(d);
        free(m);
    }
    if (plot_path && (rc = trace_plot(cmd, plot_path, "fes validate: recordings against the model",
                                      &rec, pred)) != 0)
        goto cleanup;
    if (trace_path && (rc = trace_put(cmd, &of_trace, trace_path, &rec, pred)) != 0)
        goto cleanup;
    rc = FES_EXIT_USAGE;
    json_t *arr = json_array();
    size_t wl = 9;
    for (size_t i = 0; i < rec.n; i++)
        if (strlen(trace_label(rec.data_path[i])) > wl)
            wl = strlen(trace_label(rec.data_path[i]));
    printf("%-*s %7s %12s %10s %8s %11s %11s %10s %8s\n", (int)wl, "recording", "n", "MSE (N^2)",
           "RMSE (N)", "R^2", "peak (N)", "model (N)", "diff (N)", "diff %");
    for (size_t i = 0; i < rec.n; i++) {
        const fes_fit_score *q = &sc[i];
        printf("%-*s %7zu %12.5g %10.5g %8.5f %11.5g %11.5g %10.4g %8.3g\n", (int)wl,
               trace_label(rec.data_path[i]),
               q->n, q->mse, q->rmse, q->r2, q->peak_data, q->peak_model, q->peak_err,
               q->peak_err_pct);
        json_array_append_new(
            arr, json_pack("{s:s,s:s,s:I,s:o,s:o,s:o,s:o,s:o,s:o,s:o,s:o}", "data",
                           rec.data_path[i], "train", rec.spec[i], "n", (json_int_t)q->n, "mse",
                           cli_num(q->mse), "rmse", cli_num(q->rmse), "r2", cli_num(q->r2),
                           "peak_data_n", cli_num(q->peak_data), "peak_model_n",
                           cli_num(q->peak_model), "peak_err_n", cli_num(q->peak_err),
                           "peak_err_pct", cli_num(q->peak_err_pct), "baseline_n",
                           cli_num(rec.baseline_n[i])));
    }
    printf("%-*s %7zu %12.5g %10.5g %8.5f %11.5g %11.5g %10.4g %8.3g\n", (int)wl, "all",
           all.n, all.mse, all.rmse, all.r2, all.peak_data, all.peak_model, all.peak_err,
           all.peak_err_pct);
    json_object_set_new(root, "recordings", arr);
    json_object_set_new(root, "mse_all", cli_num(sse_all / (double)n_all));

    /* the trace and the JSON appear together or not at all */
    if ((rc = trace_commit(cmd, &of_trace, json_path, root)) != 0)
        goto cleanup;
    rc = FES_EXIT_OK;
cleanup:
    fes_ofile_abort(&of_trace);
    json_decref(root);
    for (size_t i = 0; i < CLI_MAX_RECORDS; i++)
        free(pred[i]);
    cli_records_release(&rec);
    return rc;
}
