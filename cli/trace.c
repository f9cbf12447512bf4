/*
 * trace.c - see trace.h. The figure carries its data inline (decimated to
 * a few thousand points per recording; the trace has every sample), so
 * its .gp script alone remakes it.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include "trace.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/text.h"
#include "fes/json.h"
#include "plot.h"

/* Points per recording in a figure. */
#define TRACE_PLOT_POINTS 4000

const char *trace_label(const char *path)
{
    const char *s = strrchr(path, '/');
    return s && s[1] ? s + 1 : path;
}

int trace_check(const char *cmd, const cli_records *rec, const char *model, const char *json,
                const char *plot, const char *trace)
{
    char gp[4200];
    if (plot && !plot_kind(plot)) {
        cli_msg(cmd, "--plot: '%s' must end in .png or .svg", plot);
        return FES_EXIT_USAGE;
    }
    if (plot && strlen(plot) + 4 > sizeof gp) { /* its script's name would not fit */
        cli_msg(cmd, "--plot: the path is longer than %zu bytes", sizeof gp - 4);
        return FES_EXIT_USAGE;
    }
    cli_files in, outs;
    cli_files_init(&in);
    cli_files_init(&outs);
    cli_files_add_model(&in, "--model", model);
    for (size_t i = 0; i < rec->ndata; i++)
        cli_files_add(&in, "--data", rec->data_path[i]);
    for (size_t i = 0; i < rec->nspec; i++)
        cli_files_add_spec(&in, "--train", rec->spec[i]);
    cli_files_add(&outs, "--json", json);
    cli_files_add(&outs, "--plot", plot);
    if (plot) {
        plot_script_path(plot, gp, sizeof gp);
        cli_files_add(&outs, "--plot's script", gp);
    }
    cli_files_add(&outs, "--trace", trace);
    int rc = cli_check_outputs(cmd, &outs, &in);
    const char *probe[] = {json, plot, plot ? gp : NULL, trace};
    for (size_t i = 0; i < sizeof probe / sizeof *probe && rc == 0; i++)
        if (probe[i])
            rc = cli_probe_output(cmd, probe[i]);
    return rc;
}

int trace_put(const char *cmd, fes_ofile *o, const char *path, const cli_records *rec,
              double *const *pred)
{
    fes_error err;
    if (fes_ofile_open(o, path, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_FAIL;
    }
    fputs("record,t_ms,data_n,model_n\n", o->fp);
    for (size_t i = 0; i < rec->n; i++) {
        const fes_series *s = rec->data[i];
        for (size_t k = 0; k < s->n; k++) {
            fprintf(o->fp, "%zu,", i + 1);
            cli_put_exact(o->fp, s->t_ms[k], ",");
            cli_put_exact(o->fp, s->force_n[k], ",");
            cli_put_exact(o->fp, pred[i][k], "\n");
        }
    }
    return 0;
}

int trace_commit(const char *cmd, fes_ofile *trace, const char *json_path, const void *json)
{
    fes_ofile oj = {0};
    fes_error err;
    if (json_path) {
        if (fes_ofile_open(&oj, json_path, &err) < 0) {
            cli_error(cmd, &err);
            fes_ofile_abort(trace);
            return FES_EXIT_FAIL;
        }
        if (fes_json_write(json, oj.fp, NULL) < 0) {
            cli_msg(cmd, "out of memory");
            fes_ofile_abort(&oj);
            fes_ofile_abort(trace);
            return FES_EXIT_FAIL;
        }
    }
    fes_ofile *const all[] = {trace, &oj};
    if (fes_ofile_commit_all(all, 2, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_FAIL;
    }
    return 0;
}

/* A y range a little wider than [lo, hi] (a flat series gets +-1), with
 * `top` of the span free above the data for the key. */
static void yrange(FILE *f, double lo, double hi, double top)
{
    double span = hi > lo ? hi - lo : 1.0;
    fprintf(f, "set yrange [%.9g:%.9g]\n", lo - 0.08 * span, hi + top * span);
}

int trace_plot(const char *cmd, const char *path, const char *title, const cli_records *rec,
               double *const *pred)
{
    char *data = NULL, *body = NULL;
    size_t dlen = 0, blen = 0;
    FILE *d = open_memstream(&data, &dlen), *b = d ? open_memstream(&body, &blen) : NULL;
    if (!d || !b) {
        if (d)
            fclose(d);
        free(data);
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    size_t n = rec->n, cols = n <= 1 ? 1 : n <= 4 ? 2 : 3, rows = (n + cols - 1) / cols;
    for (size_t i = 0; i < n; i++) {
        const fes_series *s = rec->data[i];
        size_t step = s->n > TRACE_PLOT_POINTS ? (s->n + TRACE_PLOT_POINTS - 1) / TRACE_PLOT_POINTS
                                              : 1;
        fprintf(d, "$rec%zu << EOD\n", i + 1);
        for (size_t k = 0; k < s->n; k += step)
            fprintf(d, "%.9g,%.9g,%.9g,%.9g\n", s->t_ms[k], s->force_n[k], pred[i][k],
                    s->force_n[k] - pred[i][k]);
        fputs("EOD\n", d);
    }
    fprintf(b, "set multiplot layout %zu,%zu title ", 2 * rows, cols);
    fes_text_gp_write(b, title);
    fputs("\nset datafile separator ','\nset xlabel 'time (ms)'\nset key top right horizontal\n", b);
    for (size_t r = 0; r < rows; r++) {
        for (int resid = 0; resid < 2; resid++) {
            for (size_t c = 0; c < cols; c++) {
                size_t i = r * cols + c;
                if (i >= n) {
                    fputs("set multiplot next\n", b);
                    continue;
                }
                const fes_series *s = rec->data[i];
                double lo = INFINITY, hi = -INFINITY;
                for (size_t k = 0; k < s->n; k++) {
                    double v[2] = {s->force_n[k], pred[i][k]};
                    if (resid) {
                        v[0] = s->force_n[k] - pred[i][k];
                        v[1] = v[0];
                    }
                    for (int j = 0; j < 2; j++) {
                        lo = v[j] < lo ? v[j] : lo;
                        hi = v[j] > hi ? v[j] : hi;
                    }
                }
                fprintf(b, "set xrange [%.9g:%.9g]\n", s->t_ms[0], s->t_ms[s->n - 1]);
                yrange(b, lo, hi, resid ? 0.08 : 0.3);
                fputs("set title ", b);
                fes_text_gp_write(b, resid ? "residual, data - model" : trace_label(rec->data_path[i]));
                if (resid)
                    fprintf(b, "\nset ylabel 'residual (N)'\n"
                               "plot $rec%zu using 1:4 with lines lc rgb '#d62728' "
                               "notitle, 0 with lines lc rgb '#000000' dt 2 notitle\n",
                            i + 1);
                else
                    fprintf(b, "\nset ylabel 'force (N)'\n"
                               "plot $rec%zu using 1:2 with lines lw 1 lc rgb '#8c8c8c' title "
                               "'data', $rec%zu using 1:3 with lines lw 2 lc rgb '#1f77b4' "
                               "title 'model'\n",
                            i + 1, i + 1);
            }
        }
    }
    fputs("unset multiplot\n", b);
    fclose(d);
    fclose(b);
    int w = (int)(cols * 560), h = (int)(rows * 520 + 40);
    int prc = plot_file_report(cmd, "--plot", path, w, h, data, body);
    free(data);
    free(body);
    return prc;
}
