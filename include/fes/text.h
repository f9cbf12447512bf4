/*
 * fes/text.h - a user's text (a label, a file name, a title) written into
 * text that another program interprets, through one escaping function per
 * language: gnuplot scripts and CSV cells. Whatever bytes the text holds,
 * the result is inert (no command, no formula, no new line or field) and
 * shows the text as it was, but for the bytes no printout can show.
 *
 * JSON: jansson (fes/json.h) escapes every string it writes, but refuses a
 * string that is not valid UTF-8 (json_string returns NULL: the member
 * would be lost); fes_text_utf8 makes any bytes valid first.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_TEXT_H
#define FES_TEXT_H

#include <stddef.h>
#include <stdio.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/**
 * fes_text_gp_quote - s as a gnuplot string expression that evaluates to s.
 *
 * gnuplot runs backquoted text as a shell command inside double quotes and
 * on a line of its own, and expands escapes there; inside single quotes it
 * does neither. So the text is written between single quotes. A single
 * quote inside cannot be doubled reliably (gnuplot 5.4 misreads `''''` and
 * `'''a'`), nor written as "'" (gnuplot's macro scanner then loses track
 * of the quotes and expands `@name` inside the text), so each one is
 * concatenated as an octal escape in double quotes: "it's" becomes
 * 'it'."\047".'s'. gnuplot accepts such an expression wherever these
 * scripts write a string (titles, labels, keys, the multiplot title, file
 * names of plot and set output).
 *
 * Bytes that would end the line or that no terminal shows are replaced: a
 * control byte (below 0x20, 0x7f) and a C1 control (U+0080 to U+009F) by a
 * space, a byte that is not part of valid UTF-8 (RFC 3629: no overlong
 * form, no surrogate, nothing above U+10FFFF) by '?'. Valid UTF-8 beyond
 * ASCII is kept. Backquotes, backslashes, double quotes, `$`, `@`, `#` and
 * `;` are plain characters between single quotes and are kept.
 *
 * Writes at most n bytes into out, always NUL-terminated when n > 0 (cut
 * where it does not fit, like snprintf). Returns the length of the whole
 * expression (without the NUL), so out is complete when the result is
 * below n. Does not allocate.
 */
FES_API size_t fes_text_gp_quote(char *out, size_t n, const char *s);

/**
 * fes_text_gp_exact - 1 if fes_text_gp_quote keeps every character of s
 * (valid UTF-8 without control characters), else 0. A file name must be
 * kept exactly: the script would otherwise name another file.
 */
FES_API int fes_text_gp_exact(const char *s);

/**
 * fes_text_gp_write - fes_text_gp_quote's expression written to f.
 *
 * Returns 0, or FES_EIO when f reports a write error.
 */
FES_API int fes_text_gp_write(FILE *f, const char *s);

/**
 * fes_text_csv_cell - s as one CSV cell (RFC 4180) that no spreadsheet
 * takes for a formula.
 *
 * A cell starting with `=`, `+`, `-`, `@` (a formula to a spreadsheet), a
 * tab or a carriage return gets a single quote in front (OWASP's advice:
 * the spreadsheet then shows the text). Control bytes become spaces and
 * bytes outside valid UTF-8 '?', as for gnuplot, so a cell is on one line.
 * A cell holding a comma, a semicolon or a double quote (the separators
 * fes's own CSV reader accepts), or starting or ending with a space or a
 * control byte (padding a reader trims), is enclosed in double quotes,
 * each double quote doubled.
 *
 * Writes and returns as fes_text_gp_quote. Does not allocate.
 */
FES_API size_t fes_text_csv_cell(char *out, size_t n, const char *s);

/**
 * fes_text_csv_write - fes_text_csv_cell's cell written to f; 0 or
 * FES_EIO.
 */
FES_API int fes_text_csv_write(FILE *f, const char *s);

/**
 * fes_text_utf8 - s as valid UTF-8 (RFC 3629): each byte that is not part
 * of a well-formed sequence replaced by U+FFFD, everything else kept (a
 * control character too: JSON escapes it). For a path or a command line
 * that reaches a JSON document. Writes and returns as fes_text_gp_quote.
 * Does not allocate.
 */
FES_API size_t fes_text_utf8(char *out, size_t n, const char *s);

#ifdef __cplusplus
}
#endif

#endif
