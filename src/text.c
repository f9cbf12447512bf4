/*
 * text.c - a user's text made inert in a gnuplot script or a CSV cell
 * (fes/text.h). UTF-8 as RFC 3629 defines it (section 4's table of
 * well-formed sequences).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes/text.h"

#include <string.h>

#include "fes_internal.h"

/* Where the text goes: a buffer of n bytes (cut, NUL-terminated) or a
 * stream; len counts every byte, written or not. */
typedef struct sink {
    char *out;
    size_t n, len;
    FILE *f;
    int failed;
} sink;

static void put(sink *k, char c)
{
    if (k->f) {
        if (fputc(c, k->f) == EOF)
            k->failed = 1;
    } else if (k->len + 1 < k->n) {
        k->out[k->len] = c;
    }
    k->len++;
}

static void put_str(sink *k, const char *s)
{
    for (; *s; s++)
        put(k, *s);
}

static void sink_end(sink *k)
{
    if (!k->f && k->n > 0)
        k->out[k->len < k->n ? k->len : k->n - 1] = '\0';
}

/* The length of the well-formed UTF-8 sequence at s (1 to 4), 0 if the
 * bytes there are not one; *cp its code point. */
static size_t utf8_seq(const unsigned char *s, unsigned long *cp)
{
    unsigned char c = s[0];
    size_t len;
    unsigned char lo = 0x80, hi = 0xbf; /* the second byte's range */
    if (c < 0x80) {
        *cp = c;
        return 1;
    }
    if (c >= 0xc2 && c <= 0xdf) {
        len = 2;
        *cp = c & 0x1fu;
    } else if (c >= 0xe0 && c <= 0xef) {
        len = 3;
        *cp = c & 0x0fu;
        if (c == 0xe0)
            lo = 0xa0; /* no overlong form */
        else if (c == 0xed)
            hi = 0x9f; /* no surrogate */
    } else if (c >= 0xf0 && c <= 0xf4) {
        len = 4;
        *cp = c & 0x07u;
        if (c == 0xf0)
            lo = 0x90;
        else if (c == 0xf4)
            hi = 0x8f; /* nothing above U+10FFFF */
    } else {
        return 0;
    }
    for (size_t i = 1; i < len; i++) {
        unsigned char b = s[i];
        if (i == 1 ? b < lo || b > hi : b < 0x80 || b > 0xbf)
            return 0; /* also a NUL: the text ends inside the sequence */
        *cp = *cp << 6 | (b & 0x3fu);
    }
    return len;
}

/*
 * The characters of s one by one, each as the printout may show it: a
 * control (C0, DEL, C1) as a space, a byte outside valid UTF-8 as '?', any
 * other character as its bytes. emit gets each character (1 to 4 bytes).
 */
typedef void (*char_fn)(sink *k, const char *c, size_t len);

static void each_char(sink *k, const char *s, char_fn emit)
{
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        unsigned long cp;
        size_t len = utf8_seq(p, &cp);
        if (len == 0) {
            emit(k, "?", 1);
            p++;
        } else if (cp < 0x20 || (cp >= 0x7f && cp <= 0x9f)) {
            emit(k, " ", 1);
            p += len;
        } else {
            emit(k, (const char *)p, len);
            p += len;
        }
    }
}

/* ---- gnuplot ---- */

int fes_text_gp_exact(const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        unsigned long cp;
        size_t len = utf8_seq(p, &cp);
        if (len == 0 || cp < 0x20 || (cp >= 0x7f && cp <= 0x9f))
            return 0;
        p += len;
    }
    return 1;
}

static void gp_char(sink *k, const char *c, size_t len)
{
    if (len == 1 && c[0] == '\'') {
        /* close, the quote as an octal escape between double quotes,
         * reopen: gnuplot misreads '' next to another quote, and a quote
         * between double quotes throws its macro scanner out of step (it
         * then expands @name inside the next single quotes) */
        put_str(k, "'.\"\\047\".'");
        return;
    }
    for (size_t i = 0; i < len; i++)
        put(k, c[i]);
}

static void gp_quote(sink *k, const char *s)
{
    put(k, '\'');
    each_char(k, s, gp_char);
    put(k, '\'');
}

size_t fes_text_gp_quote(char *out, size_t n, const char *s)
{
    sink k = {.out = out, .n = n};
    gp_quote(&k, s);
    sink_end(&k);
    return k.len;
}

int fes_text_gp_write(FILE *f, const char *s)
{
    sink k = {.f = f};
    gp_quote(&k, s);
    return k.failed ? FES_FAIL(FES_EIO) : FES_OK;
}

/* ---- UTF-8 ---- */

size_t fes_text_utf8(char *out, size_t n, const char *s)
{
    sink k = {.out = out, .n = n};
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        unsigned long cp;
        size_t len = utf8_seq(p, &cp);
        if (len == 0) {
            put_str(&k, "\xef\xbf\xbd"); /* U+FFFD */
            p++;
            continue;
        }
        for (size_t i = 0; i < len; i++)
            put(&k, (char)p[i]);
        p += len;
    }
    sink_end(&k);
    return k.len;
}

/* ---- CSV ---- */

static void csv_char(sink *k, const char *c, size_t len)
{
    if (len == 1 && c[0] == '"')
        put(k, '"');
    for (size_t i = 0; i < len; i++)
        put(k, c[i]);
}

static void csv_cell(sink *k, const char *s)
{
    size_t n = strlen(s);
    int formula = n > 0 && strchr("=+-@\t\r", s[0]) != NULL;
    /* a reader trims the spaces (and what becomes one) around a field */
    int quoted = strpbrk(s, ",;\"") != NULL ||
                 (n > 0 && ((unsigned char)s[0] <= ' ' || (unsigned char)s[n - 1] <= ' '));
    if (quoted)
        put(k, '"');
    if (formula)
        put(k, '\'');
    each_char(k, s, csv_char);
    if (quoted)
        put(k, '"');
}

size_t fes_text_csv_cell(char *out, size_t n, const char *s)
{
    sink k = {.out = out, .n = n};
    csv_cell(&k, s);
    sink_end(&k);
    return k.len;
}

int fes_text_csv_write(FILE *f, const char *s)
{
    sink k = {.f = f};
    csv_cell(&k, s);
    return k.failed ? FES_FAIL(FES_EIO) : FES_OK;
}
