/*
 * paper_tables.h - the tables of report.md (paper_tables.c), each from the
 * typed results: the identification of one reading (Table 2), the closed
 * loop of one setting (Fig. 5, Fig. 6) and one row of the tuning in one
 * setting (Table 1). Numbers go through paper_text (%.4g; a missing one is
 * recorded in T and fails the report).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_PAPER_TABLES_H
#define FES_CLI_PAPER_TABLES_H

#include <stdio.h>

#include "paper_results.h"
#include "paper_text.h"

/* "the paper's loop" or "default safety limits". */
const char *paper_loop_words(int paper_loop);

/* "alpha in [.., ..], anti-windup .., derivative on the .., integral: ..". */
void paper_settings_words(FILE *f, paper_text *T, const paper_settings *s);

/* Table 2 beside the paper's method and the default method, one reading. */
void paper_ident_table(FILE *f, paper_text *T, const paper_ident_results *I,
                       const paper_reading *rd);

/* The closed loop of one setting: the four runs, then the staircase step by
 * step. */
void paper_control_table(FILE *f, paper_text *T, const paper_control_results *C,
                         const paper_control_case *cc);

/* One row of a tuning comparison: period, settings, the MSEs, the gains. */
void paper_tune_row(FILE *f, paper_text *T, const paper_tune_case *c);

/* The report's parts both reports share (paper_sections.c): a figure if
 * it was drawn, the Warnings section, the files and the provenance. */
struct paper;
void paper_report_figure(FILE *f, const paper_results *R, const char *name,
                         const char *caption);
void paper_report_warnings(FILE *f, const paper_results *R);
void paper_report_tail(FILE *f, paper_text *T, const paper_results *R);

/* The report on a user's subject (paper_report_user.c): what it used, the
 * warnings, the fit, the tuning and the closed loop, with no comparison
 * with the paper's tables. */
void paper_user_report(const struct paper *P, FILE *f, paper_text *T);

/* A standard error as the tables print it: "not meaningful (at its bound)"
 * for a value on its search bound, "undetermined" when not finite. */
const char *paper_se_text(paper_text *T, double se, int flags);

#endif
