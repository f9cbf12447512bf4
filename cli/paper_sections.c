/*
 * paper_sections.c - the parts of report.md that the paper's report
 * (paper_report.c) and a user's subject's (paper_report_user.c) share: a
 * figure if it was drawn, the Warnings section, the files and the
 * provenance. Both reports call them; they call neither.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>

#include "paper_tables.h"
#include "paper_text.h"

static int has_fig(const paper_results *R, const char *name)
{
    for (size_t i = 0; i < R->n_figures; i++)
        if (strcmp(R->figures[i], name) == 0)
            return 1;
    return 0;
}

void paper_report_figure(FILE *f, const paper_results *R, const char *name,
                         const char *caption)
{
    if (has_fig(R, name))
        fprintf(f, "\n![%s](%s.png)\n\n*%s* (`%s.svg`, `%s.gp`)\n", caption, name, caption,
                name, name);
}

void paper_report_warnings(FILE *f, const paper_results *R)
{
    fputs("## Warnings\n\n", f);
    if (R->n_warnings == 0)
        fputs("None: no parameter ended on a bound, every reference is within reach at the "
              "current limit, and no check below failed.\n\n",
              f);
    for (size_t i = 0; i < R->n_warnings; i++) {
        fputs("- ", f);
        paper_text_code(f, R->warnings[i].kind);
        fprintf(f, ": %s\n", R->warnings[i].message);
    }
    if (R->n_warnings > 0)
        fputc('\n', f);
}

void paper_report_tail(FILE *f, paper_text *T, const paper_results *R)
{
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
    const paper_provenance *pv = &R->provenance;
    const paper_timing *tm = &R->timing;
    fputs("Made by ", f);
    paper_text_code(f, pv->command);
    fputs(" (fes ", f);
    paper_text_code(f, pv->fes_version);
    fputs(", ", f);
    paper_text_code(f, pv->utc);
    fprintf(f, "), seed %s. It took %s s, its steps side by side on the cores (each step's "
               "time is the sum of its parts', so together they exceed it): identification %s s, "
               "validation %s s, tuning %s s, closed loop %s s; the figures took %s s, drawn by "
               "gnuplot alongside the steps.\n",
            TNUM(T, (double)pv->seed), TNUM(T, tm->total_s), TNUM(T, tm->identify_s),
            TNUM(T, tm->validate_s), TNUM(T, tm->tune_s), TNUM(T, tm->control_s),
            TNUM(T, tm->figures_s));
}

