/*
 * paper_text.c - the number and string formats of report.md and the
 * figures of `fes paper` (paper_text.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "paper_text.h"

#include <math.h>

static char *slot(paper_text *t)
{
    return t->ring[t->next++ % PAPER_TEXT_RING];
}

const char *paper_text_num(paper_text *t, double v, int sign, const char *what)
{
    char *b = slot(t);
    if (!isfinite(v)) {
        if (!t->missing)
            t->missing = what;
        b[0] = '\0';
    } else {
        snprintf(b, sizeof t->ring[0], sign ? "%+.4g" : "%.4g", v);
    }
    return b;
}

/* A defined absence, said in words (never "n/a"). */
static const char *absent(paper_text *t, const char *word)
{
    char *b = slot(t);
    snprintf(b, sizeof t->ring[0], "%s", word);
    return b;
}

const char *paper_text_sd(paper_text *t, double v, size_t runs, const char *what)
{
    return isnan(v) && runs < 2 ? absent(t, "one run") : paper_text_num(t, v, 0, what);
}

const char *paper_text_settle(paper_text *t, double v, const char *what)
{
    return isnan(v) ? absent(t, "never") : paper_text_num(t, v, 0, what);
}

void paper_text_code(FILE *f, const char *s)
{
    fputc('`', f);
    for (; *s; s++)
        fputc(*s == '`' ? '\'' : *s == '\n' ? ' ' : *s, f);
    fputc('`', f);
}
