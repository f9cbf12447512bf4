/*
 * paper_report.c - the figures (gnuplot, through plot.c) and report.md of
 * `fes paper`, written from the summary alone: every number the report
 * prints is fetched from the summary by its path and printed with %.4g, so
 * it is also in summary.json (tests/cli/paper.sh checks this).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "loop.h"
#include "paper.h"
#include "plot.h"

/* ---- the summary by path ---- */

static json_t *lookup(const paper *P, const char *path)
{
    char buf[512];
    snprintf(buf, sizeof buf, "%s", path);
    json_t *cur = P->summary;
    char *save = NULL;
    for (char *tok = strtok_r(buf, ".", &save); tok && cur; tok = strtok_r(NULL, ".", &save))
        cur = json_is_array(cur) ? json_array_get(cur, strtoul(tok, NULL, 10))
                                 : json_object_get(cur, tok);
    return cur;
}

static json_t *vlookup(const paper *P, const char *fmt, va_list ap)
{
    char path[512];
    vsnprintf(path, sizeof path, fmt, ap);
    return lookup(P, path);
}

double paper_get(const paper *P, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    json_t *v = vlookup(P, fmt, ap);
    va_end(ap);
    return json_is_number(v) ? json_number_value(v) : (double)NAN;
}

/* A string of the summary ("" if absent). */
static const char *S(const paper *P, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static const char *S(const paper *P, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    json_t *v = vlookup(P, fmt, ap);
    va_end(ap);
    return json_is_string(v) ? json_string_value(v) : "";
}

/* The report's number format: %.4g (signed when `sign`), "n/a" for null. A
 * ring of buffers, so that one printf may hold many. */
#define RING 96
static const char *fmt_num(double v, int sign)
{
    static char ring[RING][40];
    static size_t next;
    char *b = ring[next++ % RING];
    if (!isfinite(v))
        snprintf(b, 40, "n/a");
    else
        snprintf(b, 40, sign ? "%+.4g" : "%.4g", v);
    return b;
}

static const char *vnum(const paper *P, int sign, const char *fmt, va_list ap)
{
    json_t *v = vlookup(P, fmt, ap);
    return fmt_num(json_is_number(v) ? json_number_value(v) : (double)NAN, sign);
}

/* A number of the summary as the report prints it. */
static const char *N(const paper *P, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static const char *N(const paper *P, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const char *s = vnum(P, 0, fmt, ap);
    va_end(ap);
    return s;
}

/* A difference, with its sign. */
static const char *D(const paper *P, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static const char *D(const paper *P, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const char *s = vnum(P, 1, fmt, ap);
    va_end(ap);
    return s;
}

static void put(json_t *o, const char *key, double v)
{
    json_object_set_new(o, key, cli_json_num(v));
}

/* ---- figures ---- */

static const char colour_data[] = "#8c8c8c", colour_ours[] = "#1f77b4",
                  colour_paper[] = "#d62728", colour_ref[] = "#000000";

/* A gnuplot double-quoted string of s (labels come from the manifest). */
static void gp_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        if (*s == '"' || *s == '\\')
            fputc('\\', f);
        fputc(*s == '\n' ? ' ' : *s, f);
    }
    fputc('"', f);
}

static const char gp_common[] = "set termoption noenhanced\n"
                                "set grid lc rgb '#e0e0e0'\n"
                                "set border lc rgb '#404040'\n";

/* Start drawing one figure from a body built in memory (freed here); 0 or
 * -1 (message printed). */
static int draw(paper *P, const char *name, int w, int h, char *body)
{
    char why[512];
    if (P->n_jobs == PAPER_MAX_FIGURES) {
        cli_msg(P->cmd, "figure %s: too many figures", name);
        free(body);
        return -1;
    }
    if (P->n_jobs == 0)
        P->t_figures = paper_now();
    plot_job *job = &P->jobs[P->n_jobs];
    int rc = plot_start(P->stage, name, w, h, body, job, why, sizeof why);
    free(body);
    if (rc < 0) {
        cli_msg(P->cmd, "figure %s: %s", name, why);
        return -1;
    }
    snprintf(P->job_names[P->n_jobs++], sizeof P->job_names[0], "%s", name);
    return 0;
}

static void layout(size_t n, size_t *rows, size_t *cols)
{
    *cols = n <= 1 ? 1 : n <= 4 ? 2 : 3;
    *rows = (n + *cols - 1) / *cols;
}

/* Data against the models, one panel per recording (the identification fit
 * and Fig. 4). */
static int fig_fit(paper *P, const char *name, const char *title, const paper_rec *recs,
                   size_t n, int with_free5)
{
    char *body = NULL;
    size_t len = 0, rows, cols;
    FILE *f = open_memstream(&body, &len);
    if (!f)
        return -1;
    layout(n, &rows, &cols);
    fputs(gp_common, f);
    fprintf(f, "set multiplot layout %zu,%zu title ", rows, cols);
    gp_str(f, title);
    /* head room above the data for the key */
    fputs("\nset xlabel 'time (ms)'\nset ylabel 'force (N)'\nset key top right\n"
          "set autoscale xfix\nset offsets 0, 0, graph 0.45, 0\n",
          f);
    for (size_t i = 0; i < n; i++) {
        fputs("set title ", f);
        gp_str(f, recs[i].label);
        fprintf(f,
                "\nplot '%s.csv' using 1:2 with lines lc rgb '%s' lw 1 title 'data', \\\n"
                "     '' using 1:3 with lines lc rgb '%s' lw 2.5 title 'model: default method "
                "(PSO + LM), 4 free', \\\n"
                "     '' using 1:4 with lines lc rgb '%s' lw 2 dt 2 title \"model: paper's "
                "method (mean of %zu runs)\"%s\n",
                recs[i].stem, colour_data, colour_ours, colour_paper, P->runs,
                with_free5 ? ", \\\n     '' using 1:5 with lines lc rgb '#2ca02c' lw 1.5 dt 3 "
                             "title 'model: default method, 5 free'"
                           : "");
    }
    fputs("unset multiplot\n", f);
    fclose(f);
    return draw(P, name, cols == 1 ? 1000 : (int)(cols * 560), (int)(rows * 400 + 40), body);
}

/* Fig. 5: for each scenario (columns A, B, C) the force against the
 * reference, the amplitude alpha and the stimulus output u* (rows 1-3). */
static int fig5(paper *P, const char *key, const char *what)
{
    int log_alpha = strcmp(S(P, "control.cases.%s.settings.loop", key), "paper") == 0;
    char *body = NULL, name[64];
    size_t len = 0;
    FILE *f = open_memstream(&body, &len);
    if (!f)
        return -1;
    snprintf(name, sizeof name, "fig5_%s", key);
    fputs(gp_common, f);
    fputs("set multiplot layout 3,3 rowsfirst title ", f);
    char title[256];
    snprintf(title, sizeof title, "Fig. 5: %s (pulse every %s ms)", what,
             N(P, "control.cases.%s.settings.period_ms", key));
    gp_str(f, title);
    fputs("\nset xlabel 'time (ms)'\nset xrange [0:1000]\n", f);
    static const char letter[3] = {'A', 'B', 'C'};
    for (int row = 0; row < 3; row++)
        for (int r = 0; r < 3; r++) {
            const char *csv = S(P, "control.cases.%s.runs.%d.trace", key, r);
            const char *ref = N(P, "tune.ref_n.%d", r);
            fprintf(f, "set key %s\n", row == 0 ? "bottom right" : "top right");
            if (row == 0) {
                fprintf(f,
                        "set title '%c-1: force, F_ref = %s N'\nset ylabel 'force (N)'\n"
                        "set yrange [0:*]\n"
                        "plot '%s' using 1:2 with lines lc rgb '%s' lw 1.5 dt 2 title "
                        "'reference', \\\n"
                        "     '' using 1:3 with lines lc rgb '%s' lw 2.5 title 'tuned gains', "
                        "\\\n     '' using 1:7 with lines lc rgb '%s' lw 1.5 title "
                        "'Table 1 gains'\n",
                        letter[r], ref, csv, colour_ref, colour_ours, colour_paper);
            } else if (row == 1 && log_alpha) {
                /* The paper's first pulse carries the derivative kick, tens of
                 * times the amplitude that follows: a log axis shows both
                 * (alpha = 0, a pulse at zero amplitude, is drawn at 0.01). */
                fprintf(f,
                        "set title '%c-2: pulse amplitude alpha (1 = 50 mA)'\n"
                        "set ylabel 'alpha (-), log scale'\nset logscale y\n"
                        "set yrange [0.01:100]\n"
                        "plot '%s' using 1:($4 > 0.01 ? $4 : 0.01) with steps lc rgb '%s' lw 2 "
                        "title 'tuned gains', \\\n     '' using 1:($8 > 0.01 ? $8 : 0.01) with "
                        "steps lc rgb '%s' lw 1.5 dt 2 title 'Table 1 gains'\nunset logscale y\n",
                        letter[r], csv, colour_ours, colour_paper);
            } else if (row == 1) {
                fprintf(f,
                        "set title '%c-2: pulse amplitude alpha (1 = 50 mA)'\n"
                        "set ylabel 'alpha (-)'\nset yrange [0:*]\n"
                        "plot '%s' using 1:4 with steps lc rgb '%s' lw 2 title 'tuned gains', "
                        "\\\n     '' using 1:8 with steps lc rgb '%s' lw 1.5 dt 2 title "
                        "'Table 1 gains'\n",
                        letter[r], csv, colour_ours, colour_paper);
            } else {
                fprintf(f,
                        "set title '%c-3: stimulus output u*(t), Eq. 11'\n"
                        "set ylabel 'u* (1/ms)'\nset yrange [0:*]\n"
                        "plot '%s' using 1:6 with lines lc rgb '%s' lw 1.5 title 'tuned gains'\n",
                        letter[r], csv, colour_ours);
            }
        }
    fputs("unset multiplot\n", f);
    fclose(f);
    return draw(P, name, 1500, 1050, body);
}

/* Fig. 6: the staircase, (a) force against the reference, (b) the pulses
 * with their controlled amplitude. */
static int fig6(paper *P, const char *key, const char *what)
{
    char *body = NULL, name[64], title[256];
    size_t len = 0;
    FILE *f = open_memstream(&body, &len);
    if (!f)
        return -1;
    snprintf(name, sizeof name, "fig6_%s", key);
    const char *trace = S(P, "control.cases.%s.runs.3.trace", key);
    const char *pulses = S(P, "control.cases.%s.runs.3.pulses", key);
    fputs(gp_common, f);
    snprintf(title, sizeof title, "Fig. 6: the staircase, %s (pulse every %s ms)", what,
             N(P, "control.cases.%s.settings.period_ms", key));
    fputs("set multiplot layout 2,1 title ", f);
    gp_str(f, title);
    fprintf(f,
            "\nset xlabel 'time (ms)'\nset xrange [0:3000]\n"
            "set title '(a) force against the reference'\nset ylabel 'force (N)'\n"
            "set yrange [0:*]\nset key bottom right\n"
            "plot '%s' using 1:2 with lines lc rgb '%s' lw 1.5 dt 2 title 'reference', \\\n"
            "     '' using 1:3 with lines lc rgb '%s' lw 2.5 title 'tuned gains', \\\n"
            "     '' using 1:7 with lines lc rgb '%s' lw 1.5 title 'Table 1 gains'\n"
            "set title '(b) stimulation pulses with the controlled amplitude'\n"
            "set ylabel 'pulse amplitude (mA)'\nset key top right\n"
            "plot '%s' using 2:6 with impulses lc rgb '%s' lw 2 title 'tuned gains', \\\n"
            "     '' using 2:9 with points pt 7 ps 0.5 lc rgb '%s' title 'Table 1 gains'\n"
            "unset multiplot\n",
            trace, colour_ref, colour_ours, colour_paper, pulses, colour_ours, colour_paper);
    fclose(f);
    return draw(P, name, 1100, 800, body);
}

/* Whether figures can be drawn at all (asked once). */
static int plots_on(paper *P)
{
    if (P->plots < 0) {
        P->plots = plot_available();
        if (!P->plots)
            cli_msg(P->cmd, "warning: no gnuplot with the svg and png terminals: no figures "
                            "(scripts/deps.sh installs gnuplot-nox)");
    }
    return P->plots;
}

int paper_figures_fits(paper *P)
{
    if (!plots_on(P))
        return 0;
    char title[256];
    snprintf(title, sizeof title, "The identification recording%s and the identified models",
             P->n_ident > 1 ? "s" : "");
    if (fig_fit(P, "fig_ident", title, P->ident, P->n_ident, 1) < 0)
        return FES_EXIT_FAIL;
    if (P->n_val > 0 && fig_fit(P, "fig4", "Fig. 4: validation, recorded against predicted force",
                                P->val, P->n_val, 0) < 0)
        return FES_EXIT_FAIL;
    return 0;
}

int paper_figures_control(paper *P)
{
    if (!plots_on(P))
        return 0;
    static const char *const keys[4] = {"paper", "default", "paper_T30", "default_T30"};
    static const char *const what[4] = {
        "the paper's loop (unbounded, no anti-windup, D on the error)",
        "default safety limits (alpha <= 2.6, clamping, D on the measurement)",
        "the paper's loop at MCFT30", "default safety limits at MCFT30"};
    for (int k = 0; k < 4; k++)
        if (fig5(P, keys[k], what[k]) < 0)
            return FES_EXIT_FAIL;
    for (int k = 0; k < 2; k++)
        if (fig6(P, keys[k], what[k]) < 0)
            return FES_EXIT_FAIL;
    return 0;
}

int paper_figures_wait(paper *P)
{
    json_t *figs = json_array();
    json_object_set_new(P->summary, "figures", figs);
    int rc = 0;
    char why[512];
    for (size_t i = 0; i < P->n_jobs; i++) {
        if (plot_finish(P->stage, &P->jobs[i], why, sizeof why) < 0) {
            if (rc == 0)
                cli_msg(P->cmd, "figure %s: %s", P->job_names[i], why);
            rc = FES_EXIT_FAIL;
        } else {
            json_array_append_new(figs, json_string(P->job_names[i]));
        }
    }
    double s = P->n_jobs ? paper_now() - P->t_figures : 0.0;
    P->n_jobs = 0;
    json_object_set_new(P->summary, "figures_seconds", cli_json_num(s));
    if (rc == 0)
        paper_progress(P, "figures: %zu, drawn alongside in %.2f s", json_array_size(figs), s);
    return rc;
}

void paper_figures_reap(paper *P)
{
    char why[512];
    for (size_t i = 0; i < P->n_jobs; i++)
        if (P->jobs[i].pid >= 0)
            plot_finish(P->stage, &P->jobs[i], why, sizeof why);
    P->n_jobs = 0;
}

/* ---- report.md ---- */

/* A markdown code span of s (no backticks inside). */
static void code(FILE *f, const char *s)
{
    fputc('`', f);
    for (; *s; s++)
        fputc(*s == '`' ? '\'' : *s == '\n' ? ' ' : *s, f);
    fputc('`', f);
}

static int has_fig(const paper *P, const char *name)
{
    json_t *a = json_object_get(P->summary, "figures");
    for (size_t i = 0; i < json_array_size(a); i++)
        if (strcmp(json_string_value(json_array_get(a, i)), name) == 0)
            return 1;
    return 0;
}

static void figure(FILE *f, const paper *P, const char *name, const char *caption)
{
    if (has_fig(P, name))
        fprintf(f, "\n![%s](%s.png)\n\n*%s* (`%s.svg`, `%s.gp`)\n", caption, name, caption,
                name, name);
}

/* The identification table of one reading: Table 2, the paper's method
 * (mean +- sd, best run), the default method, and the differences. */
static void ident_table(FILE *f, const paper *P, const char *base, int nfree)
{
    static const char *const units[6] = {"N/ms", "ms", "ms", "", "", "ms"};
    fprintf(f, "| parameter | unit | Table 2 (paper) | paper's method: mean ± sd of the runs "
               "| difference | paper's method: best run | difference | default method "
               "(PSO + LM) ± se | difference |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (int i = 0; i < FES_P_COUNT; i++) {
        const char *nm = fes_param_names[i];
        int is_free = i < nfree;
        char held[64] = "";
        if (!is_free)
            snprintf(held, sizeof held, " (%s)",
                     i == FES_P_R0 ? "= Km + 1.04" : "held");
        fprintf(f, "| %s | %s | %s%s |", nm, units[i], N(P, "identify.table2.%s", nm),
                i == FES_P_R0 ? " (= Km + 1.04)" : i == FES_P_TAU_C ? " (fixed)" : "");
        if (is_free)
            fprintf(f, " %s ± %s | %s %% | %s | %s %% | %s ± %s | %s %% |\n",
                    N(P, "%s.paper.mean.%s", base, nm), N(P, "%s.paper.sd.%s", base, nm),
                    D(P, "%s.paper.mean_diff_pct.%s", base, nm),
                    N(P, "%s.paper.params.%s", base, nm),
                    D(P, "%s.paper.diff_pct.%s", base, nm),
                    N(P, "%s.default.params.%s", base, nm), N(P, "%s.default.se.%s", base, nm),
                    D(P, "%s.default.diff_pct.%s", base, nm));
        else
            fprintf(f, " %s%s | %s %% | %s%s | %s %% | %s%s | %s %% |\n",
                    N(P, "%s.paper.mean.%s", base, nm), held,
                    D(P, "%s.paper.mean_diff_pct.%s", base, nm),
                    N(P, "%s.paper.params.%s", base, nm), held,
                    D(P, "%s.paper.diff_pct.%s", base, nm),
                    N(P, "%s.default.params.%s", base, nm), held,
                    D(P, "%s.default.diff_pct.%s", base, nm));
    }
    fprintf(f, "| G (Eq. 6) | N² | not reported | %s ± %s | | %s | | %s | |\n\n",
            N(P, "%s.paper.G_mean", base), N(P, "%s.paper.G_sd", base),
            N(P, "%s.paper.G", base), N(P, "%s.default.G", base));
}

static const char *loop_words(const char *loop)
{
    return strcmp(loop, "paper") == 0 ? "the paper's loop" : "default safety limits";
}

static void settings_words(FILE *f, const paper *P, const char *path)
{
    fprintf(f, "alpha in [%s, %s], anti-windup %s, derivative on the %s, integral: %s",
            N(P, "%s.alpha_min", path), N(P, "%s.alpha_max", path),
            S(P, "%s.anti_windup", path), S(P, "%s.derivative", path),
            S(P, "%s.integral", path));
}

/* " T1 / tuned |": one quantity of a closed-loop run with both gains. */
static void pair(FILE *f, const paper *P, const char *run, const char *field)
{
    fprintf(f, " %s / %s |", N(P, "%s.table1.%s", run, field), N(P, "%s.tuned.%s", run, field));
}

/* The closed-loop table of one setting. */
static void control_table(FILE *f, const paper *P, const char *key)
{
    fprintf(f, "| reference | MSE, Table 1's gains (N²) | MSE, tuned gains (N²) | difference "
               "(N²) | difference | first pulse alpha, Table 1 / tuned | largest current "
               "(mA), Table 1 / tuned | overshoot of the first step (%%), Table 1 / tuned | "
               "settling, %s %% band (ms), Table 1 / tuned |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
            N(P, "control.settle_band_pct"));
    char run[128];
    for (int r = 0; r < 4; r++) {
        snprintf(run, sizeof run, "control.cases.%s.runs.%d", key, r);
        fputs("| ", f);
        code(f, S(P, "%s.ref", run));
        fprintf(f, " | %s | %s | %s | %s %% |", N(P, "%s.table1.mse", run),
                N(P, "%s.tuned.mse", run), D(P, "%s.mse_diff", run),
                D(P, "%s.mse_diff_pct", run));
        pair(f, P, run, "first_alpha");
        pair(f, P, run, "current_max_ma");
        pair(f, P, run, "steps.0.overshoot_pct");
        pair(f, P, run, "steps.0.settle_ms");
        fputc('\n', f);
    }
    fprintf(f, "\nThe staircase, step by step:\n\n"
               "| step to (N) | overshoot (%%), Table 1 / tuned | settling (ms), Table 1 / "
               "tuned | MSE over the step (N²), Table 1 / tuned |\n"
               "| --- | --- | --- | --- |\n");
    snprintf(run, sizeof run, "control.cases.%s.runs.3", key);
    json_t *steps = json_object_get(json_object_get(lookup(P, run), "tuned"), "steps");
    for (size_t i = 0; i < json_array_size(steps); i++) {
        char field[64];
        fprintf(f, "| %s |", N(P, "%s.tuned.steps.%zu.ref_n", run, i));
        static const char *const q[3] = {"overshoot_pct", "settle_ms", "mse"};
        for (int k = 0; k < 3; k++) {
            snprintf(field, sizeof field, "steps.%zu.%s", i, q[k]);
            pair(f, P, run, field);
        }
        fputc('\n', f);
    }
    fputc('\n', f);
}

static void tune_row(FILE *f, const paper *P, const char *key, const char *label)
{
    char path[128];
    snprintf(path, sizeof path, "tune.cases.%s.settings", key);
    fprintf(f, "| %s | %s ms | ", label, N(P, "%s.period_ms", path));
    settings_words(f, P, path);
    fprintf(f, " | %s | %s | %s | %s %% | %s / %s / %s |\n",
            N(P, "tune.cases.%s.mse_paper_gains", key), N(P, "tune.cases.%s.mse_tuned", key),
            D(P, "tune.cases.%s.mse_diff", key), D(P, "tune.cases.%s.mse_diff_pct", key),
            N(P, "tune.cases.%s.gains.Kp", key), N(P, "tune.cases.%s.gains.Ki", key),
            N(P, "tune.cases.%s.gains.Kd", key));
}

static int write_report(paper *P, FILE *f)
{
    const double runs = paper_get(P, "identify.paper.method.runs");
    fprintf(f, "# Ben Hmed et al., reproduced by fes\n\n"
               "The paper: *A Novel Strategy for Adjusting Current Pulse Amplitude of "
               "FES-Systems with PID based on PSO Algorithm Method to Control the Muscle "
               "Force*. This report was written by ");
    code(f, "fes paper");
    fputs(" from the recordings in ", f);
    code(f, S(P, "data.dir"));
    const char *desc = S(P, "data.description");
    if (desc[0]) {
        fputs(": ", f);
        code(f, desc);
    }
    fprintf(f, ".\n\n**How to read it.** Every table puts the paper's value beside ours and "
               "the difference (ours − paper, and in %% of the paper's value where it "
               "helps). Numbers are printed with `%%.4g`; each one is in "
               "`summary.json`, at the path named above each table. "
               "Where the paper gives no number (its figures only), the column compares with "
               "the paper's own choice run on our model (Table 2's parameters, Table 1's "
               "gains). `docs/paper.md` explains the readings and the defaults.\n\n");

    /* ---- in short ---- */
    fprintf(f, "**In short.** The default method (%s free, PSO + LM) lands within %s %% of "
               "Table 2 on every parameter; the paper's method (mean of %s runs) is %s %% off "
               "on A. The gains tuned on the identified model give a mean MSE of %s N² against "
               "%s N² for Table 1's gains in the paper's loop, and %s N² against %s N² under "
               "the default safety limits.\n\n",
            N(P, "identify.default.n_free"), N(P, "identify.default.max_abs_diff_pct"),
            N(P, "identify.paper.method.runs"), D(P, "identify.paper.mean_diff_pct.A"),
            N(P, "tune.mse_tuned"), N(P, "tune.mse_paper_gains"),
            N(P, "tune.cases.default.mse_tuned"), N(P, "tune.cases.default.mse_paper_gains"));

    /* ---- identification ---- */
    fprintf(f, "## Identification (Table 2)\n\n"
               "The model is fitted to the identification recording%s (G, Eq. 6, over %s "
               "samples). Two methods:\n\n"
               "- **the paper's method**: the paper's PSO (w %s, c1 %s, c2 %s, %s particles "
               "× %s iterations), %s independent runs, no refinement; Table 2 is the mean of "
               "the runs' best parameters, so the mean ± sd is what compares with it;\n"
               "- **the default method** (ours): %s runs of the constriction PSO in log "
               "space, each polished by Levenberg-Marquardt; the best run, with its standard "
               "errors.\n\n",
            P->n_ident > 1 ? "s" : "", N(P, "identify.n_samples"),
            N(P, "identify.paper.method.w"), N(P, "identify.paper.method.c1"),
            N(P, "identify.paper.method.c2"), N(P, "identify.paper.method.swarm"), N(P, "identify.paper.method.iters"),
            fmt_num(runs, 0), N(P, "identify.default.method.runs"));
    fprintf(f, "Two readings of the paper: **section 3.2** frees %s parameters (A, tau1, "
               "tau2, Km; tau_c = %s ms, R0 = Km + %s), **section 4.2** frees %s (R0 too). "
               "**Our default is %s free with the default method**: that model is the one "
               "validated, tuned and controlled below. Its largest difference from Table 2 "
               "is %s %%.\n\n",
            N(P, "identify.default.n_free"), N(P, "identify.table2.tau_c"),
            N(P, "identify.r0_km_offset"), N(P, "identify.free5.default.n_free"),
            N(P, "identify.default.n_free"), N(P, "identify.default.max_abs_diff_pct"));
    fprintf(f, "**Reading of section 3.2: %s free (the default).** `identify.default`, "
               "`identify.paper`:\n\n",
            N(P, "identify.default.n_free"));
    ident_table(f, P, "identify", 4);
    fprintf(f, "**Reading of section 4.2: %s free.** `identify.free5`:\n\n",
            N(P, "identify.free5.default.n_free"));
    ident_table(f, P, "identify.free5", 5);
    if (isfinite(paper_get(P, "data.noise_var_n2")))
        fprintf(f, "The recordings carry white noise of %s N sd, so G cannot go below about "
                   "%s N² (the noise floor).\n\n",
                N(P, "data.noise_sd_n"), N(P, "data.noise_var_n2"));
    figure(f, P, "fig_ident", "The identification recording, data against the models");

    /* ---- validation ---- */
    if (P->n_val > 0) {
        fprintf(f, "## Validation (Fig. 4)\n\n"
                   "The default model (%s free, PSO + LM) predicts the other recordings. "
                   "The paper computed an MSE per train but printed none: the paper's column "
                   "is Table 2's parameters played on the same recordings. "
                   "`validation.records`:\n\n"
                   "| recording | samples | MSE, Table 2's model (N²) | MSE, ours (N²) | "
                   "difference (N²) | RMSE, ours (N) | R², ours | peak force error, ours | "
                   "MSE, paper's method (mean of runs) (N²) |\n"
                   "| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
                N(P, "identify.default.n_free"));
        for (size_t i = 0; i < P->n_val; i++) {
            fputs("| ", f);
            code(f, P->val[i].label); /* text of the manifest, not a number of ours */
            fprintf(f, " | %s | %s | %s | %s | %s | %s | %s %% | %s |\n",
                    N(P, "validation.records.%zu.n", i),
                    N(P, "validation.records.%zu.table2.mse", i),
                    N(P, "validation.records.%zu.default.mse", i),
                    D(P, "validation.records.%zu.mse_diff", i),
                    N(P, "validation.records.%zu.default.rmse", i),
                    N(P, "validation.records.%zu.default.r2", i),
                    D(P, "validation.records.%zu.default.peak_err_pct", i),
                    N(P, "validation.records.%zu.paper_mean.mse", i));
        }
        figure(f, P, "fig4", "Fig. 4: recorded against predicted force");
    }

    /* ---- tuning ---- */
    fprintf(f, "## PID tuning (Table 1)\n\n"
               "The gains are tuned by PSO (%s, %s particles × %s iterations, one run, seed "
               "%s: the paper's budget) on the identified model, minimising the mean MSE "
               "(Eq. 10, on a grid of %s ms) over the three scenarios of Fig. 5 (%s, %s and "
               "%s N for %s ms each), with a pulse every %s ms (CFT20), in two loops:\n\n"
               "- **the paper's loop** (Eq. 8 as printed): ",
            S(P, "tune.pso.variant"), N(P, "tune.pso.swarm"), N(P, "tune.pso.iters"),
            N(P, "tune.pso.seed"), N(P, "control.grid_ms"), N(P, "tune.ref_n.0"),
            N(P, "tune.ref_n.1"), N(P, "tune.ref_n.2"), N(P, "tune.duration_ms"),
            N(P, "tune.cases.paper.settings.period_ms"));
    settings_words(f, P, "tune.cases.paper.settings");
    fputs(";\n- **default safety limits** (ours): ", f);
    settings_words(f, P, "tune.cases.default.settings");
    fprintf(f, " (%s mA / %s mA).\n\nTable 1's gains are scored in the same loops. "
               "`tune.cases.paper`, `tune.cases.default`:\n\n",
            N(P, "tune.cases.default.settings.i_max_ma"),
            N(P, "tune.cases.default.settings.i_ident_ma"));
    fprintf(f, "| gain (per pulse, alpha per N) | Table 1 (paper) | tuned, paper's loop | "
               "difference | tuned, default limits | difference |\n"
               "| --- | --- | --- | --- | --- | --- |\n");
    static const char *const gains[3] = {"Kp", "Ki", "Kd"};
    for (int g = 0; g < 3; g++)
        fprintf(f, "| %s | %s | %s | %s %% | %s | %s %% |\n", gains[g],
                N(P, "tune.table1.%s", gains[g]), N(P, "tune.cases.paper.gains.%s", gains[g]),
                D(P, "tune.cases.paper.gains_diff_pct.%s", gains[g]),
                N(P, "tune.cases.default.gains.%s", gains[g]),
                D(P, "tune.cases.default.gains_diff_pct.%s", gains[g]));
    fprintf(f, "\nThe mean MSE of the three scenarios (`tune.mse_tuned` and "
               "`tune.mse_paper_gains` are the paper's loop):\n\n"
               "| loop | MSE, Table 1's gains (N²) | MSE, tuned gains (N²) | difference (N²) "
               "| difference |\n| --- | --- | --- | --- | --- |\n");
    static const char *const lk[2] = {"paper", "default"};
    for (int l = 0; l < 2; l++)
        fprintf(f, "| %s | %s | %s | %s | %s %% |\n", loop_words(lk[l]),
                N(P, "tune.cases.%s.mse_paper_gains", lk[l]),
                N(P, "tune.cases.%s.mse_tuned", lk[l]), D(P, "tune.cases.%s.mse_diff", lk[l]),
                D(P, "tune.cases.%s.mse_diff_pct", lk[l]));
    fprintf(f, "\nPer scenario (N²):\n\n| loop | reference (N) | Table 1's gains | tuned gains "
               "|\n| --- | --- | --- | --- |\n");
    for (int l = 0; l < 2; l++)
        for (int r = 0; r < 3; r++)
            fprintf(f, "| %s | %s | %s | %s |\n", loop_words(lk[l]), N(P, "tune.ref_n.%d", r),
                    N(P, "tune.cases.%s.mse_per_ref_paper_gains.%d", lk[l], r),
                    N(P, "tune.cases.%s.mse_per_ref_tuned.%d", lk[l], r));

    /* ---- control ---- */
    fprintf(f, "\n## Control (Fig. 5 and Fig. 6)\n\n"
               "The closed loop on the identified model with the tuned gains of each loop "
               "beside Table 1's: Fig. 5's three scenarios and Fig. 6's staircase (%s, %s "
               "and %s N, %s N more every %s ms). The paper shows these as figures only, so "
               "the paper's column is Table 1's gains. Overshoot is in %% of the step, "
               "settling is into a band of %s %% of the step (n/a: never settles within the "
               "step).\n\n",
            N(P, "control.cases.paper.runs.3.tuned.steps.0.ref_n"),
            N(P, "control.cases.paper.runs.3.tuned.steps.1.ref_n"),
            N(P, "control.cases.paper.runs.3.tuned.steps.2.ref_n"),
            N(P, "control.cases.paper.runs.3.tuned.steps.1.step_n"), N(P, "tune.duration_ms"),
            N(P, "control.settle_band_pct"));
    for (int l = 0; l < 2; l++) {
        fprintf(f, "### %s%s\n\n`control.cases.%s`: ",
                l == 0 ? "As the paper ran them: " : "With the ", loop_words(lk[l]), lk[l]);
        settings_words(f, P, l == 0 ? "control.cases.paper.settings"
                                    : "control.cases.default.settings");
        fputs(".\n\n", f);
        control_table(f, P, lk[l]);
        char cap[160];
        snprintf(cap, sizeof cap, "Fig. 5 A/B/C, %s", loop_words(lk[l]));
        char nm[32];
        snprintf(nm, sizeof nm, "fig5_%s", lk[l]);
        figure(f, P, nm, cap);
        snprintf(cap, sizeof cap, "Fig. 6, the staircase, %s", loop_words(lk[l]));
        snprintf(nm, sizeof nm, "fig6_%s", lk[l]);
        figure(f, P, nm, cap);
        fputc('\n', f);
    }

    /* ---- readings ---- */
    fprintf(f, "## Where the paper disagrees with itself\n\n"
               "| question | one reading | the other | our default |\n"
               "| --- | --- | --- | --- |\n"
               "| free parameters | section 3.2: %s (A, tau1, tau2, Km; R0 = Km + %s, tau_c = "
               "%s ms) | section 4.2: %s (R0 too) | %s |\n"
               "| pulse period of the control runs | section 4.3: CFT20, %s ms | Fig. 5's "
               "caption: MCFT30, %s ms | %s ms |\n"
               "| the integral of Eq. 8 | as printed: a plain sum | the text: a "
               "\"trapezoidal approximation\" | the plain sum |\n\n",
            N(P, "identify.default.n_free"), N(P, "identify.r0_km_offset"),
            N(P, "identify.table2.tau_c"), N(P, "identify.free5.default.n_free"),
            N(P, "identify.default.n_free"), N(P, "tune.cases.paper.settings.period_ms"),
            N(P, "tune.cases.paper_T30.settings.period_ms"),
            N(P, "tune.cases.paper.settings.period_ms"));
    fprintf(f, "**%s or %s free parameters.** The two tables of the identification give "
               "both. With the default method, G is %s N² (%s free) against %s N² (%s free); "
               "the paper's method's runs have G %s ± %s N² against %s ± %s N².\n\n",
            N(P, "identify.default.n_free"), N(P, "identify.free5.default.n_free"),
            N(P, "identify.default.G"), N(P, "identify.default.n_free"),
            N(P, "identify.free5.default.G"), N(P, "identify.free5.default.n_free"),
            N(P, "identify.paper.G_mean"), N(P, "identify.paper.G_sd"),
            N(P, "identify.free5.paper.G_mean"), N(P, "identify.free5.paper.G_sd"));
    fprintf(f, "**CFT20 or MCFT30.** The same tuning and closed loop at a pulse every %s ms "
               "(`tune.cases.*_T30`, `control.cases.*_T30`). The gains are per pulse (Eq. 8 "
               "has no period), so Table 1's gains act differently at the two periods:\n\n"
               "| loop | period | settings | MSE, Table 1's gains (N²) | MSE, tuned (N²) | "
               "difference (N²) | difference | tuned Kp / Ki / Kd |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- |\n",
            N(P, "tune.cases.paper_T30.settings.period_ms"));
    tune_row(f, P, "paper", loop_words("paper"));
    tune_row(f, P, "paper_T30", loop_words("paper"));
    tune_row(f, P, "default", loop_words("default"));
    tune_row(f, P, "default_T30", loop_words("default"));
    fputc('\n', f);
    figure(f, P, "fig5_paper_T30", "Fig. 5 at MCFT30, the paper's loop");
    figure(f, P, "fig5_default_T30", "Fig. 5 at MCFT30, default safety limits");
    fprintf(f, "\n**A plain sum or a trapezoid.** Eq. 8 as printed sums the errors; with the "
               "trapezoid the text names, the integral adds `Ki (e(k) + e(k-1))/2`. With "
               "`e(-1) = 0` that is the sum less `e(k)/2`, i.e. Kp lowered by `Ki/2`, so the "
               "readings barely differ (`tune.cases.*_trapezoid`):\n\n"
               "| loop | period | settings | MSE, Table 1's gains (N²) | MSE, tuned (N²) | "
               "difference (N²) | difference | tuned Kp / Ki / Kd |\n"
               "| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    tune_row(f, P, "paper", loop_words("paper"));
    tune_row(f, P, "paper_trapezoid", loop_words("paper"));
    tune_row(f, P, "default", loop_words("default"));
    tune_row(f, P, "default_trapezoid", loop_words("default"));

    /* ---- files and provenance ---- */
    fprintf(f, "\n## Files\n\n"
               "- `summary.json`: every number of this report, and more;\n"
               "- `ident*.csv`, `val*.csv`: each recording (`data_n`) with the models' force "
               "on its time stamps;\n"
               "- `ctl_<setting>_<reference>.csv`: the closed loop on the 1 ms grid, tuned "
               "gains and Table 1's side by side (force, alpha, current, u*); "
               "`pulses_<setting>_<reference>.csv`: one row per pulse, the program a "
               "stimulator would play;\n"
               "- each figure as `.png`, `.svg` and the gnuplot script `.gp` that draws both "
               "(`gnuplot fig4.gp` in this directory remakes them).\n\n"
               "## Provenance\n\n");
    fputs("Made by ", f);
    code(f, S(P, "provenance.command"));
    fputs(" (fes ", f);
    code(f, S(P, "provenance.fes_version"));
    fputs(", ", f);
    code(f, S(P, "provenance.utc"));
    fprintf(f, "), seed %s. It took %s s: identification %s s, validation %s s, tuning %s s, "
               "closed loop %s s; the figures took %s s, drawn by gnuplot alongside the tuning "
               "and the closed loop.\n",
            N(P, "provenance.seed"), N(P, "timing.total_s"), N(P, "timing.identify_s"),
            N(P, "timing.validate_s"), N(P, "timing.tune_s"), N(P, "timing.control_s"),
            N(P, "timing.figures_s"));
    return ferror(f) ? -1 : 0;
}

int paper_report(paper *P)
{
    json_t *S0 = P->summary;
    /* What the report states that no step stored yet. */
    json_t *data = json_object();
    json_object_set_new(data, "dir", json_string(P->data_dir));
    json_t *m = P->manifest;
    json_t *desc = json_object_get(m, "description"), *noise = json_object_get(m, "noise_sd_n");
    if (desc)
        json_object_set_new(data, "description", json_deep_copy(desc));
    if (noise) {
        put(data, "noise_sd_n", json_number_value(noise));
        put(data, "noise_var_n2", json_number_value(noise) * json_number_value(noise));
    }
    if (json_object_get(m, "truth"))
        json_object_set_new(data, "truth", json_deep_copy(json_object_get(m, "truth")));
    json_object_set_new(S0, "data", data);
    json_t *ident = json_object_get(S0, "identify");
    put(ident, "r0_km_offset", FES_R0_KM_OFFSET);
    double worst = 0;
    for (int i = 0; i < 4; i++)
        worst = fmax(worst, fabs(paper_get(P, "identify.default.diff_pct.%s", fes_param_names[i])));
    put(json_object_get(ident, "default"), "max_abs_diff_pct", worst);
    json_t *prov = cli_provenance();
    if (prov)
        json_object_set_new(prov, "seed", json_integer((json_int_t)P->seed));
    json_object_set_new(S0, "provenance", prov ? prov : json_null());
    json_t *timing = json_object();
    put(timing, "identify_s", paper_get(P, "identify.seconds"));
    put(timing, "validate_s", paper_get(P, "validation.seconds"));
    put(timing, "tune_s", paper_get(P, "tune.seconds"));
    put(timing, "control_s", paper_get(P, "control.seconds"));
    put(timing, "figures_s", paper_get(P, "figures_seconds"));
    put(timing, "total_s", paper_now() - P->t_start);
    json_object_set_new(S0, "timing", timing);

    fes_ofile of = {0};
    if (paper_open(P, "report.md", &of) < 0)
        return FES_EXIT_FAIL;
    if (write_report(P, of.fp) < 0 || paper_commit(P, &of) < 0) {
        fes_ofile_abort(&of);
        return FES_EXIT_FAIL;
    }
    fes_ofile oj = {0};
    if (paper_open(P, "summary.json", &oj) < 0)
        return FES_EXIT_FAIL;
    if (cli_json_put(&oj, S0) < 0 || paper_commit(P, &oj) < 0) {
        fes_ofile_abort(&oj);
        return FES_EXIT_FAIL;
    }
    paper_progress(P, "report.md and summary.json");
    return 0;
}
