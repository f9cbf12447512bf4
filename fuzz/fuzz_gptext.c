/*
 * fuzz_gptext.c - libFuzzer target for the quoting of a user's text in a
 * gnuplot script and a CSV cell (fes_text_gp_quote, fes_text_csv_cell,
 * fes/text.h).
 *
 * The input is the text (a NUL byte ends it, as in a C string).
 *
 * Invariants of the gnuplot expression: it is single-quoted pieces joined
 * by ."\047". (read back by a scanner of gnuplot's grammar written here), so
 * no byte of the text is outside single quotes and no piece holds a single
 * quote; it is one line of printable valid UTF-8 (no byte below 0x20, no
 * 0x7f); read back, it is the text with each control character a space and
 * each byte outside valid UTF-8 a '?', so it has as many characters as the
 * text and is the text itself when fes_text_gp_exact says so; the returned
 * length is the expression's, and a buffer too short holds its beginning.
 * Of the CSV cell: one line of printable UTF-8; no formula (it does not
 * start with =, +, - or @, even inside its double quotes); a double quote
 * inside quotes is doubled. Nothing is allocated.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdlib.h>
#include <string.h>

#include "fes/text.h"
#include "fes_internal.h"
#include "fuzz.h"

/* 1 if s (len bytes) is valid UTF-8 (RFC 3629). */
static int valid_utf8(const unsigned char *s, size_t len)
{
    size_t i = 0;
    while (i < len) {
        unsigned char c = s[i];
        size_t n = c < 0x80 ? 1 : c >= 0xc2 && c <= 0xdf ? 2 : c >= 0xe0 && c <= 0xef ? 3
                               : c >= 0xf0 && c <= 0xf4                   ? 4
                                                                           : 0;
        if (n == 0 || i + n > len)
            return 0;
        unsigned char lo = c == 0xe0 ? 0xa0 : c == 0xf0 ? 0x90 : 0x80;
        unsigned char hi = c == 0xed ? 0x9f : c == 0xf4 ? 0x8f : 0xbf;
        for (size_t k = 1; k < n; k++)
            if (k == 1 ? s[i + k] < lo || s[i + k] > hi : (s[i + k] & 0xc0) != 0x80)
                return 0;
        i += n;
    }
    return 1;
}

static int printable(const unsigned char *s, size_t len)
{
    for (size_t i = 0; i < len; i++)
        if (s[i] < 0x20 || s[i] == 0x7f)
            return 0;
    return 1;
}

/* The number of characters of valid UTF-8 text s. */
static size_t chars(const unsigned char *s, size_t len)
{
    size_t n = 0;
    for (size_t i = 0; i < len; i++)
        n += (s[i] & 0xc0) != 0x80;
    return n;
}

/* The text the expression e evaluates to in gnuplot, into out (at least
 * strlen(e) bytes); 0, or -1 if e is not 'piece'(."'".'piece')*. */
static int gp_value(const char *e, char *out)
{
    size_t k = 0;
    for (;;) {
        if (*e++ != '\'')
            return -1;
        while (*e && *e != '\'')
            out[k++] = *e++;
        if (*e++ != '\'')
            return -1;
        if (*e == '\0')
            break;
        if (strncmp(e, ".\"\\047\".", 8) != 0)
            return -1;
        out[k++] = '\'';
        e += 8;
    }
    out[k] = '\0';
    return 0;
}

static void check_gp(const char *text)
{
    size_t len = fes_text_gp_quote(NULL, 0, text);
    FUZZ_CHECK(len >= 2);
    char *e = malloc(len + 1), *v = malloc(len + 1);
    FUZZ_CHECK(e && v);
    FUZZ_CHECK(fes_text_gp_quote(e, len + 1, text) == len);
    FUZZ_CHECK(strlen(e) == len);
    FUZZ_CHECK(printable((const unsigned char *)e, len));
    FUZZ_CHECK(valid_utf8((const unsigned char *)e, len));
    FUZZ_CHECK(gp_value(e, v) == 0);
    /* the value: the text, but for what cannot be shown */
    size_t tn = strlen(text), vn = strlen(v);
    FUZZ_CHECK(valid_utf8((const unsigned char *)v, vn));
    if (fes_text_gp_exact(text))
        FUZZ_CHECK(strcmp(v, text) == 0);
    else
        FUZZ_CHECK(strcmp(v, text) != 0); /* a space or '?' for another byte */
    if (valid_utf8((const unsigned char *)text, tn))
        FUZZ_CHECK(chars((const unsigned char *)v, vn) == chars((const unsigned char *)text, tn));
    FUZZ_CHECK(vn <= tn);
    /* a short buffer holds the beginning, NUL-terminated */
    size_t cut = len / 2 + 1;
    char *c = malloc(cut);
    FUZZ_CHECK(c != NULL);
    FUZZ_CHECK(fes_text_gp_quote(c, cut, text) == len);
    FUZZ_CHECK(strlen(c) == cut - 1 && memcmp(c, e, cut - 1) == 0);
    free(c);
    free(e);
    free(v);
}

static void check_csv(const char *text)
{
    size_t len = fes_text_csv_cell(NULL, 0, text);
    char *cell = malloc(len + 1);
    FUZZ_CHECK(cell != NULL);
    FUZZ_CHECK(fes_text_csv_cell(cell, len + 1, text) == len && strlen(cell) == len);
    FUZZ_CHECK(printable((const unsigned char *)cell, len));
    FUZZ_CHECK(valid_utf8((const unsigned char *)cell, len));
    const char *body = cell;
    size_t bn = len;
    if (len >= 2 && cell[0] == '"' && cell[len - 1] == '"') {
        body = cell + 1;
        bn = len - 2;
        for (size_t i = 0; i < bn; i++)
            if (body[i] == '"')
                FUZZ_CHECK(i + 1 < bn && body[++i] == '"');
    } else {
        FUZZ_CHECK(strpbrk(cell, ",;\"") == NULL);
    }
    if (bn > 0)
        FUZZ_CHECK(strchr("=+-@", body[0]) == NULL);
    free(cell);
}

int fes_fuzz_gptext(const uint8_t *data, size_t size)
{
    size_t live = fes_alloc_live();
    char *text = fes_fuzz_cstring(data, size);
    check_gp(text);
    check_csv(text);
    free(text);
    FUZZ_CHECK(fes_alloc_live() == live);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_gptext)
