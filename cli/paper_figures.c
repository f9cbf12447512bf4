/*
 * paper_figures.c - the figures of `fes paper` (gnuplot, through plot.c),
 * from the typed results and the CSVs the steps wrote: the fits of the
 * identification and Fig. 4, then Fig. 5 and Fig. 6 of each loop. Each is
 * started as soon as its data are written and drawn beside the steps that
 * follow.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "fes/text.h"
#include "paper.h"
#include "paper_text.h"
#include "plot.h"

static const char colour_data[] = "#8c8c8c", colour_ours[] = "#1f77b4",
                  colour_paper[] = "#d62728", colour_ref[] = "#000000";

/* Every figure's settings: the manifest's labels are shown as written
 * (no enhanced-text markup), and every user string reaches the script
 * through fes_text_gp_write (fes/text.h). */
static const char gp_common[] = "set termoption noenhanced\n"
                                "set grid lc rgb '#e0e0e0'\n"
                                "set border lc rgb '#404040'\n";

/* "set title T\n" with T formatted (it may hold a manifest's REF). */
static void gp_title(FILE *f, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void gp_title(FILE *f, const char *fmt, ...)
{
    char t[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(t, sizeof t, fmt, ap);
    va_end(ap);
    fputs("set title ", f);
    fes_text_gp_write(f, t);
    fputc('\n', f);
}

/* "plot 'FILE'": the CSV a panel reads. */
static void gp_plot(FILE *f, const char *csv)
{
    fputs("plot ", f);
    fes_text_gp_write(f, csv);
}

/* The figures' slots: the order of the report and summary.json, whatever
 * the order they are drawn in. */
enum { SLOT_IDENT, SLOT_FIG4, SLOT_FIG5, SLOT_FIG6 = SLOT_FIG5 + 4, N_SLOTS = SLOT_FIG6 + 2 };

/* Whether figures can be drawn at all (asked once). */
static int plots_on(paper *P)
{
    if (P->plots < 0) {
        P->plots = plot_pool_available(P->pool);
        if (!P->plots)
            cli_msg(P->cmd, "warning: no gnuplot with the svg and png terminals: no figures "
                            "(scripts/deps.sh installs gnuplot-nox)");
    }
    return P->plots;
}

/* Queue one figure from a body built in memory (freed here); cost: its
 * work, in panels; 0 or -1 (message printed). Called from the steps'
 * threads: the pool is used under one lock. */
static int draw(paper *P, size_t slot, const char *name, int w, int h, double cost, char *body)
{
    char why[512];
    int rc = 0;
#ifdef _OPENMP
#pragma omp critical(paper_figures)
#endif
    {
        if (plots_on(P)) {
            if (P->t_figures == 0)
                P->t_figures = cli_now_s();
            rc = plot_pool_draw(P->pool, name, w, h, body, cost + 1, why, sizeof why);
            if (rc == 0)
                snprintf(P->fig_names[slot], sizeof P->fig_names[0], "%s", name);
        }
    }
    free(body);
    if (rc < 0) {
        cli_msg(P->cmd, "figure %s: %s", name, why);
        return -1;
    }
    return 0;
}

/* A figure whose script lacks a number: an error, nothing drawn. */
static int missing(paper *P, const char *name, const char *what, char *body)
{
    cli_msg(P->cmd, "figure %s: %s is not a number", name, what);
    free(body);
    return -1;
}

static void layout(size_t n, size_t *rows, size_t *cols)
{
    *cols = n <= 1 ? 1 : n <= 4 ? 2 : 3;
    *rows = (n + *cols - 1) / *cols;
}

/* Data against the models, one panel per recording (the identification fit
 * and Fig. 4). */
static int fig_fit(paper *P, size_t slot, const char *name, const char *title,
                   const paper_rec *recs, size_t n, int with_free5)
{
    char *body = NULL;
    size_t len = 0, rows, cols;
    FILE *f = open_memstream(&body, &len);
    if (!f)
        return -1;
    layout(n, &rows, &cols);
    fputs(gp_common, f);
    fprintf(f, "set multiplot layout %zu,%zu title ", rows, cols);
    fes_text_gp_write(f, title);
    /* head room above the data for the key */
    fputs("\nset xlabel 'time (ms)'\nset ylabel 'force (N)'\nset key top right\n"
          "set autoscale xfix\nset offsets 0, 0, graph 0.45, 0\n",
          f);
    for (size_t i = 0; i < n; i++) {
        fputs("set title ", f);
        fes_text_gp_write(f, recs[i].label);
        char csv[96];
        snprintf(csv, sizeof csv, "%s.csv", recs[i].stem);
        fputs("\nplot ", f);
        fes_text_gp_write(f, csv);
        fprintf(f,
                " using 1:2 with lines lc rgb '%s' lw 1 title 'data', \\\n"
                "     '' using 1:3 with lines lc rgb '%s' lw 2.5 title 'model: default method "
                "(PSO + LM), 4 free', \\\n"
                "     '' using 1:4 with lines lc rgb '%s' lw 2 dt 2 title \"model: paper's "
                "method (mean of %zu runs)\"%s\n",
                colour_data, colour_ours, colour_paper, P->runs,
                with_free5 ? ", \\\n     '' using 1:5 with lines lc rgb '#2ca02c' lw 1.5 dt 3 "
                             "title 'model: default method, 5 free'"
                           : "");
    }
    fputs("unset multiplot\n", f);
    fclose(f);
    return draw(P, slot, name, cols == 1 ? 1000 : (int)(cols * 560), (int)(rows * 400 + 40),
                (double)n, body);
}

/* Fig. 5: for each scenario (columns A, B, C) the force against the
 * reference, the amplitude alpha and the stimulus output u* (rows 1-3). */
static int fig5(paper *P, size_t slot, int ci, const char *what)
{
    const paper_control_case *cc = &P->R.control.cases[ci];
    const char *key = fes_paper_cases[ci].key;
    int log_alpha = cc->settings.paper_loop;
    paper_text T = {0};
    char *body = NULL, name[64];
    size_t len = 0;
    FILE *f = open_memstream(&body, &len);
    if (!f)
        return -1;
    snprintf(name, sizeof name, "fig5_%s", key);
    fputs(gp_common, f);
    const paper_setup *su = &P->R.setup;
    int ncol = (int)su->n_scen;
    fprintf(f, "set multiplot layout 3,%d rowsfirst title ", ncol);
    char title[256];
    snprintf(title, sizeof title, "Fig. 5: %s; a pulse every %s ms", what,
             TNUM(&T, cc->settings.period_ms));
    fes_text_gp_write(f, title);
    fputs("\nset xlabel 'time (ms)'\n", f);
    static const char letter[FES_PAPER_MAX_SCENARIOS] = {'A', 'B', 'C', 'D', 'E', 'F'};
    char amp[64];
    snprintf(amp, sizeof amp, "1 = %s mA", TNUM(&T, cc->settings.i_ident_ma));
    for (int row = 0; row < 3; row++)
        for (int r = 0; r < ncol; r++) {
            const char *csv = cc->runs[r].trace;
            const char *ref = su->scen_ref[r];
            fprintf(f, "set xrange [0:%s]\n", TNUM(&T, su->scen_ms[r]));
            fprintf(f, "set key %s\n", row == 0 ? "bottom right" : "top right");
            if (row == 0) {
                gp_title(f, "%c-1: force, F_ref %s", letter[r], ref);
                fputs("set ylabel 'force (N)'\nset yrange [0:*]\n", f);
                gp_plot(f, csv);
                fprintf(f,
                        " using 1:2 with lines lc rgb '%s' lw 1.5 dt 2 title "
                        "'reference', \\\n"
                        "     '' using 1:3 with lines lc rgb '%s' lw 2.5 title 'tuned gains', "
                        "\\\n     '' using 1:7 with lines lc rgb '%s' lw 1.5 title "
                        "'Table 1 gains'\n",
                        colour_ref, colour_ours, colour_paper);
            } else if (row == 1 && log_alpha) {
                /* The paper's first pulse carries the derivative kick, tens of
                 * times the amplitude that follows: a log axis shows both
                 * (alpha = 0, a pulse at zero amplitude, is drawn at 0.01). */
                gp_title(f, "%c-2: pulse amplitude alpha (%s)", letter[r], amp);
                fputs("set ylabel 'alpha (-), log scale'\nset logscale y\n"
                      "set yrange [0.01:100]\n",
                      f);
                gp_plot(f, csv);
                fprintf(f,
                        " using 1:($4 > 0.01 ? $4 : 0.01) with steps lc rgb '%s' lw 2 "
                        "title 'tuned gains', \\\n     '' using 1:($8 > 0.01 ? $8 : 0.01) with "
                        "steps lc rgb '%s' lw 1.5 dt 2 title 'Table 1 gains'\nunset logscale y\n",
                        colour_ours, colour_paper);
            } else if (row == 1) {
                gp_title(f, "%c-2: pulse amplitude alpha (%s)", letter[r], amp);
                fputs("set ylabel 'alpha (-)'\nset yrange [0:*]\n", f);
                gp_plot(f, csv);
                fprintf(f,
                        " using 1:4 with steps lc rgb '%s' lw 2 title 'tuned gains', "
                        "\\\n     '' using 1:8 with steps lc rgb '%s' lw 1.5 dt 2 title "
                        "'Table 1 gains'\n",
                        colour_ours, colour_paper);
            } else {
                gp_title(f, "%c-3: stimulus output u*(t), Eq. 11", letter[r]);
                fputs("set ylabel 'u* (1/ms)'\nset yrange [0:*]\n", f);
                gp_plot(f, csv);
                fprintf(f, " using 1:6 with lines lc rgb '%s' lw 1.5 title 'tuned gains'\n",
                        colour_ours);
            }
        }
    fputs("unset multiplot\n", f);
    fclose(f);
    if (T.missing)
        return missing(P, name, T.missing, body);
    return draw(P, slot, name, 500 * ncol, 1050, 3.0 * ncol, body);
}

/* Fig. 6: the staircase, (a) force against the reference, (b) the pulses
 * with their controlled amplitude. */
static int fig6(paper *P, size_t slot, int ci, const char *what)
{
    const paper_control_case *cc = &P->R.control.cases[ci];
    const char *key = fes_paper_cases[ci].key;
    paper_text T = {0};
    char *body = NULL, name[64], title[256];
    size_t len = 0;
    FILE *f = open_memstream(&body, &len);
    if (!f)
        return -1;
    snprintf(name, sizeof name, "fig6_%s", key);
    const char *trace = cc->runs[P->R.setup.n_scen].trace;
    const char *pulses = cc->runs[P->R.setup.n_scen].pulses;
    fputs(gp_common, f);
    snprintf(title, sizeof title, "Fig. 6: the staircase, %s; a pulse every %s ms", what,
             TNUM(&T, cc->settings.period_ms));
    fputs("set multiplot layout 2,1 title ", f);
    fes_text_gp_write(f, title);
    fprintf(f,
            "\nset xlabel 'time (ms)'\nset xrange [0:%s]\n"
            "set title '(a) force against the reference'\nset ylabel 'force (N)'\n"
            "set yrange [0:*]\nset key bottom right\n",
            TNUM(&T, P->R.setup.staircase_ms));
    gp_plot(f, trace);
    fprintf(f,
            " using 1:2 with lines lc rgb '%s' lw 1.5 dt 2 title 'reference', \\\n"
            "     '' using 1:3 with lines lc rgb '%s' lw 2.5 title 'tuned gains', \\\n"
            "     '' using 1:7 with lines lc rgb '%s' lw 1.5 title 'Table 1 gains'\n"
            "set title '(b) stimulation pulses with the controlled amplitude'\n"
            "set ylabel 'pulse amplitude (mA)'\nset key top right\n",
            colour_ref, colour_ours, colour_paper);
    gp_plot(f, pulses);
    fprintf(f,
            " using 2:6 with impulses lc rgb '%s' lw 2 title 'tuned gains', \\\n"
            "     '' using 2:9 with points pt 7 ps 0.5 lc rgb '%s' title 'Table 1 gains'\n"
            "unset multiplot\n",
            colour_ours, colour_paper);
    fclose(f);
    if (T.missing)
        return missing(P, name, T.missing, body);
    return draw(P, slot, name, 1100, 800, 2, body);
}

int paper_figures_open(paper *P)
{
    /* a process per core: each draws its figures one after another */
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    size_t n = ncpu < 1 ? 1 : ncpu > 4 ? 4 : (size_t)ncpu;
    if (!(P->pool = plot_pool_open(P->stage, n))) {
        cli_msg(P->cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    return 0;
}

int paper_figures_fits(paper *P)
{
    char title[256];
    snprintf(title, sizeof title, "The identification recording%s and the identified models",
             P->n_ident > 1 ? "s" : "");
    if (fig_fit(P, SLOT_IDENT, "fig_ident", title, P->ident, P->n_ident, 1) < 0)
        return FES_EXIT_FAIL;
    if (P->n_val > 0 && fig_fit(P, SLOT_FIG4, "fig4",
                                "Fig. 4: validation, recorded against predicted force", P->val,
                                P->n_val, 0) < 0)
        return FES_EXIT_FAIL;
    return 0;
}

int paper_figures_case(paper *P, size_t c)
{
    static const size_t keys[4] = {FES_PAPER_CASE_PAPER, FES_PAPER_CASE_DEFAULT, FES_PAPER_CASE_PAPER_T30,
                                   FES_PAPER_CASE_DEFAULT_T30};
    size_t k = 0;
    while (k < 4 && keys[k] != c)
        k++;
    if (k == 4)
        return 0; /* no closed loop of its own */
    paper_text T = {0};
    char def[160];
    snprintf(def, sizeof def, "default safety limits, alpha <= %s, clamping, D on the measurement",
             TNUM(&T, P->R.control.cases[FES_PAPER_CASE_DEFAULT].settings.alpha_max));
    const char *const what[4] = {"the paper's loop, unbounded, no anti-windup, D on the error",
                                 def, "the paper's loop at MCFT30",
                                 "default safety limits at MCFT30"};
    if (fig5(P, SLOT_FIG5 + k, (int)c, what[k]) < 0)
        return FES_EXIT_FAIL;
    if (k < 2 && fig6(P, SLOT_FIG6 + k, (int)c, what[k]) < 0)
        return FES_EXIT_FAIL;
    return 0;
}

int paper_figures_wait(paper *P)
{
    paper_results *R = &P->R;
    R->n_figures = 0;
    int rc = 0;
    char why[512];
    if (P->pool)
        plot_pool_finish(P->pool);
    for (size_t i = 0; i < N_SLOTS; i++) {
        const char *name = P->fig_names[i];
        if (!name[0])
            continue;
        if (plot_pool_figure(P->pool, name, why, sizeof why) < 0) {
            if (rc == 0)
                cli_msg(P->cmd, "figure %s: %s", name, why);
            rc = FES_EXIT_FAIL;
        } else {
            snprintf(R->figures[R->n_figures++], sizeof R->figures[0], "%s", name);
        }
    }
    double s = P->t_figures > 0 ? cli_now_s() - P->t_figures : 0.0;
    R->figures_seconds = s;
    if (rc == 0)
        paper_progress(P, "figures: %zu, drawn alongside in %.2f s", R->n_figures, s);
    return rc;
}

void paper_figures_reap(paper *P)
{
    plot_pool_free(P->pool);
    P->pool = NULL;
}
