/*
 * test_text.c - a user's text in a gnuplot script and a CSV cell
 * (src/text.c): backquotes, quotes, backslashes, new lines, `$`, `@`,
 * non-ASCII and broken UTF-8, truncation, write errors; and, with the
 * installed gnuplot, that the quoted text runs nothing and prints back as
 * written.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fes/text.h"
#include "test_util.h"

static void gp_is(const char *s, const char *want)
{
    char buf[512];
    size_t n = fes_text_gp_quote(buf, sizeof buf, s);
    assert_string_equal(buf, want);
    assert_int_equal(n, strlen(want));
}

static void gnuplot_quotes_between_single_quotes(void **state)
{
    (void)state;
    gp_is("", "''");
    gp_is("CFT80 protocol", "'CFT80 protocol'");
    /* what gnuplot would run or expand elsewhere is plain text here */
    gp_is("x`touch PWNED`y", "'x`touch PWNED`y'");
    gp_is("a \\ b \\n \"c\" $HOME @macro #no; comment",
          "'a \\ b \\n \"c\" $HOME @macro #no; comment'");
    /* each single quote concatenated in double quotes, also in a row and
     * at either end, where gnuplot misreads a doubled one */
    gp_is("it's", "'it'.\"\\047\".'s'");
    gp_is("''", "''.\"\\047\".''.\"\\047\".''");
    gp_is("'a", "''.\"\\047\".'a'");
}

static void gnuplot_replaces_what_cannot_be_shown(void **state)
{
    (void)state;
    /* control bytes end a line or show nothing: a space each */
    gp_is("a\nb\rc\td\x7f" "e\x1b[31m", "'a b c d e [31m'");
    gp_is("a\xc2\x85" "b", "'a b'"); /* C1 control NEL */
    /* valid UTF-8 is kept */
    gp_is("\xc3\xa9t\xc3\xa9 \xe2\x82\xac \xf0\x9d\x84\x9e \xe2\x80\x99",
          "'\xc3\xa9t\xc3\xa9 \xe2\x82\xac \xf0\x9d\x84\x9e \xe2\x80\x99'");
    /* bytes outside it are '?', one each */
    gp_is("a\xff" "b", "'a?b'");
    gp_is("\xc0\xaf", "'?" "?'");             /* overlong '/' */
    gp_is("\xed\xa0\x80", "'?" "?" "?'");        /* a surrogate */
    gp_is("\xf4\x90\x80\x80", "'?" "?" "?" "?'");   /* above U+10FFFF */
    gp_is("\xe2\x82", "'?" "?'");             /* cut short by the end */
    gp_is("\xe2\x82'", "'?" "?'.\"\\047\".''");   /* cut short by a quote */
    assert_int_equal(fes_text_gp_exact("caf\xc3\xa9 it's `x`.png"), 1);
    assert_int_equal(fes_text_gp_exact("a\nb.png"), 0);
    assert_int_equal(fes_text_gp_exact("caf\xe9.png"), 0);
    assert_int_equal(fes_text_gp_exact("a\xc2\x85.png"), 0);
}

static void quoting_cuts_like_snprintf(void **state)
{
    (void)state;
    char buf[6];
    memset(buf, 'Z', sizeof buf);
    assert_int_equal(fes_text_gp_quote(buf, sizeof buf, "abcdefgh"), 10);
    assert_string_equal(buf, "'abcd");
    assert_int_equal(fes_text_gp_quote(buf, 0, "abc"), 5); /* the length alone */
    assert_int_equal(buf[0], '\'');
    assert_int_equal(fes_text_csv_cell(buf, 1, "=1"), 3);
    assert_string_equal(buf, "");
}

static void csv_is(const char *s, const char *want)
{
    char buf[256];
    size_t n = fes_text_csv_cell(buf, sizeof buf, s);
    assert_string_equal(buf, want);
    assert_int_equal(n, strlen(want));
}

static void csv_cells_are_no_formula_and_one_field(void **state)
{
    (void)state;
    csv_is("CFT80", "CFT80");
    csv_is("", "");
    csv_is("=HYPERLINK(\"http://x\")", "\"'=HYPERLINK(\"\"http://x\"\")\"");
    csv_is("=1+1", "'=1+1");
    csv_is("+1", "'+1");
    csv_is("-5 N", "'-5 N");
    csv_is("@SUM(A1)", "'@SUM(A1)");
    csv_is("\tx", "\"' x\"");
    csv_is("a-b=c", "a-b=c"); /* only the first character makes a formula */
    csv_is("a,b", "\"a,b\"");
    csv_is("a;b", "\"a;b\"");
    csv_is("say \"hi\"", "\"say \"\"hi\"\"\"");
    csv_is(" padded ", "\" padded \"");
    csv_is("two\nlines\r", "\"two lines \"");
    csv_is("caf\xc3\xa9 \xff", "caf\xc3\xa9 ?");
}

static void utf8_replaces_broken_bytes_only(void **state)
{
    (void)state;
    char buf[64];
    assert_int_equal(fes_text_utf8(buf, sizeof buf, "caf\xc3\xa9\n`x`"), 9);
    assert_string_equal(buf, "caf\xc3\xa9\n`x`");
    assert_int_equal(fes_text_utf8(buf, sizeof buf, "/d\xff" "ir"), 7);
    assert_string_equal(buf, "/d\xef\xbf\xbd" "ir");
    assert_int_equal(fes_text_utf8(buf, sizeof buf, "\xed\xa0\x80"), 9); /* a surrogate */
}

static void write_errors_are_reported(void **state)
{
    (void)state;
    FILE *f = fopen("/dev/full", "w");
    assert_non_null(f);
    setvbuf(f, NULL, _IONBF, 0);
    assert_int_equal(fes_text_gp_write(f, "x"), FES_EIO);
    assert_int_equal(fes_text_csv_write(f, "x"), FES_EIO);
    fclose(f);
    char *buf = NULL;
    size_t len = 0;
    FILE *m = open_memstream(&buf, &len);
    assert_non_null(m);
    assert_int_equal(fes_text_gp_write(m, "it's"), FES_OK);
    fputc('|', m);
    assert_int_equal(fes_text_csv_write(m, "=x"), FES_OK);
    fclose(m);
    assert_string_equal(buf, "'it'.\"\\047\".'s'|'=x");
    free(buf);
}

/* The hostile texts, and what gnuplot must print for each. */
static const char *const hostile[][2] = {
    {"x`touch PWNED`y", "x`touch PWNED`y"},
    {"`touch PWNED`", "`touch PWNED`"},
    {"a'`touch PWNED`'b", "a'`touch PWNED`'b"},
    {"''''", "''''"},
    {"'; system('touch PWNED') #", "'; system('touch PWNED') #"},
    {"\"`touch PWNED`\"", "\"`touch PWNED`\""},
    {"a\\", "a\\"},
    {"back\\'slash\\n", "back\\'slash\\n"},
    {"x\n!touch PWNED\n", "x !touch PWNED "},
    {"$HOME @x $data", "$HOME @x $data"},
    /* a macro: gnuplot expands @name outside strings (and inside, if its
     * scanner loses track of the quotes) */
    {"it's @fmt @GPVAL_PWD '@x' ''@x''", "it's @fmt @GPVAL_PWD '@x' ''@x''"},
    {"\xc3\xa9\xe2\x82\xac \xff", "\xc3\xa9\xe2\x82\xac ?"},
};

/*
 * gnuplot itself: a script printing each quoted text (as `print`, and as a
 * title drawn to an SVG) must run nothing and print the text back. Skipped
 * without gnuplot.
 */
static void gnuplot_runs_nothing_and_prints_the_text(void **state)
{
    (void)state;
    if (system("gnuplot -e 'set terminal svg' >/dev/null 2>&1") != 0) {
        print_message("no gnuplot: skipped\n");
        return;
    }
    char dir[] = "/tmp/fes_test_text.XXXXXX";
    assert_non_null(mkdtemp(dir));
    char path[256];
    snprintf(path, sizeof path, "%s/t.gp", dir);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("set encoding utf8\nset print 'out.txt'\nset terminal svg\nset output 't.svg'\n"
          "set termoption noenhanced\nfmt = 'touch PWNED'\n",
          f);
    size_t n = sizeof hostile / sizeof hostile[0];
    for (size_t i = 0; i < n; i++) {
        fputs("print ", f);
        fes_text_gp_write(f, hostile[i][0]);
        fputs("\nset title ", f);
        fes_text_gp_write(f, hostile[i][0]);
        fputs("\nplot x title ", f);
        fes_text_gp_write(f, hostile[i][0]);
        fputc('\n', f);
    }
    fclose(f);
    char cmd[512];
    snprintf(cmd, sizeof cmd, "cd %s && gnuplot t.gp 2>err.txt", dir);
    assert_int_equal(system(cmd), 0);
    struct stat st;
    snprintf(path, sizeof path, "%s/PWNED", dir);
    assert_int_not_equal(stat(path, &st), 0);
    snprintf(path, sizeof path, "%s/out.txt", dir);
    f = fopen(path, "r");
    assert_non_null(f);
    char line[512];
    for (size_t i = 0; i < n; i++) {
        assert_non_null(fgets(line, sizeof line, f));
        line[strcspn(line, "\n")] = '\0';
        assert_string_equal(line, hostile[i][1]);
    }
    fclose(f);
    snprintf(cmd, sizeof cmd, "rm -rf %s", dir);
    assert_int_equal(system(cmd), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(gnuplot_quotes_between_single_quotes),
        cmocka_unit_test(gnuplot_replaces_what_cannot_be_shown),
        cmocka_unit_test(quoting_cuts_like_snprintf),
        cmocka_unit_test(csv_cells_are_no_formula_and_one_field),
        cmocka_unit_test(utf8_replaces_broken_bytes_only),
        cmocka_unit_test(write_errors_are_reported),
        cmocka_unit_test(gnuplot_runs_nothing_and_prints_the_text),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
