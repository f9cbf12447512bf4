/*
 * cli.c - option parsing and messages shared by the subcommands.
 *
 * SPDX-License-Identifier: MIT
 */
#define _XOPEN_SOURCE 700 /* realpath */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "fes/model_json.h"
#include "fes/names.h"
#include "fes/options.h"
#include "fes/model.h"

/* Print "fes CMD: TEXT" as one line: a message quotes what the user gave
 * (a SPEC, a file name, an option), which may hold a newline or other
 * control bytes, so those are shown as \n, \r, \t or \xHH. */
static void put_line(const char *cmd, const char *text)
{
    if (cmd)
        fprintf(stderr, "fes %s: ", cmd);
    else
        fputs("fes: ", stderr);
    for (const unsigned char *p = (const unsigned char *)text; *p; p++) {
        if (*p == '\n')
            fputs("\\n", stderr);
        else if (*p == '\r')
            fputs("\\r", stderr);
        else if (*p == '\t')
            fputs("\\t", stderr);
        else if (*p < 32 || *p == 127)
            fprintf(stderr, "\\x%02x", *p);
        else
            fputc(*p, stderr);
    }
    fputc('\n', stderr);
}

void cli_msg(const char *cmd, const char *fmt, ...)
{
    /* sized to the text: a message quotes paths and values whole, whatever
     * their length */
    char small[1024];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(small, sizeof small, fmt, ap);
    va_end(ap);
    if (n < 0)
        return;
    if ((size_t)n < sizeof small) {
        put_line(cmd, small);
        return;
    }
    char *big = malloc((size_t)n + 1);
    if (!big) {
        put_line(cmd, small); /* out of memory: the message cut, not lost */
        return;
    }
    va_start(ap, fmt);
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    va_end(ap);
    put_line(cmd, big);
    free(big);
}

static int g_argc;
static char **g_argv;

/* 1 if cand, escaped as put_line shows it, starts with src: src is the
 * library's bounded (escaped) copy of cand. */
static int escapes_to_prefix(const char *cand, const char *src)
{
    char esc[8];
    for (const unsigned char *p = (const unsigned char *)cand; *src; p++) {
        if (!*p)
            return 0;
        if (*p == '\n')
            snprintf(esc, sizeof esc, "\\n");
        else if (*p == '\r')
            snprintf(esc, sizeof esc, "\\r");
        else if (*p == '\t')
            snprintf(esc, sizeof esc, "\\t");
        else if (*p < 32 || *p == 127)
            snprintf(esc, sizeof esc, "\\x%02x", *p);
        else
            esc[0] = (char)*p, esc[1] = '\0';
        for (const char *e = esc; *e && *src; e++, src++)
            if (*e != *src)
                return 0;
    }
    return 1;
}

/* The argument (or its part after "file:" or "OPT=") of the command line
 * whose bounded copy is err->source, when the library had to cut it:
 * NULL if the source is whole or is no argument. */
static const char *whole_source(const fes_error *err)
{
    size_t have = strlen(err->source);
    if (have + 4 < sizeof err->source)
        return NULL; /* not cut (an escape takes at most 4 bytes) */
    for (int i = 1; i < g_argc; i++) {
        const char *a = g_argv[i], *eq = strchr(a, '=');
        const char *cands[3] = {a, strncmp(a, "file:", 5) == 0 ? a + 5 : NULL,
                                eq && a[0] == '-' ? eq + 1 : NULL};
        for (int k = 0; k < 3; k++)
            if (cands[k] && strlen(cands[k]) == err->source_len &&
                escapes_to_prefix(cands[k], err->source))
                return cands[k];
    }
    return NULL;
}

void cli_error(const char *cmd, const fes_error *err)
{
    const char *src = whole_source(err);
    if (src) {
        if (err->line)
            cli_msg(cmd, "%s:%zu: %s", src, err->line, err->msg[0] ? err->msg : fes_strerror(err->code));
        else
            cli_msg(cmd, "%s: %s", src, err->msg[0] ? err->msg : fes_strerror(err->code));
        return;
    }
    char buf[1024];
    fes_error_format(err, buf, sizeof buf);
    put_line(cmd, buf);
}

int cli_exit_code(int status)
{
    switch (status) {
    case FES_EINVAL:
    case FES_EPARSE:
    case FES_EIO:
    case FES_ERANGE:
        return FES_EXIT_USAGE;
    default:
        return status < 0 ? FES_EXIT_FAIL : FES_EXIT_OK;
    }
}

int cli_double(const char *cmd, const char *opt, const char *s, double *out)
{
    fes_error err;
    if (fes_option_number(opt, s, NULL, out, &err) < 0) {
        cli_msg(cmd, "%s", err.msg);
        return -1;
    }
    return 0;
}

int cli_double_min(const char *cmd, const char *opt, const char *s, double lo, int inclusive,
                   const char *unit, double *out)
{
    double v;
    if (cli_double(cmd, opt, s, &v) < 0)
        return -1;
    if (inclusive ? !(v >= lo) : !(v > lo)) {
        cli_msg(cmd, "%s: %s must be %s %g%s%s", opt, s, inclusive ? ">=" : ">", lo,
                unit[0] ? " " : "", unit);
        return -1;
    }
    *out = v;
    return 0;
}

int cli_fraction(const char *cmd, const char *opt, const char *s, double *out)
{
    double v;
    if (cli_double_min(cmd, opt, s, 0, 0, "", &v) < 0)
        return -1;
    if (v > 1) {
        cli_msg(cmd, "%s: %s must be in (0, 1]", opt, s);
        return -1;
    }
    *out = v;
    return 0;
}

int cli_u64(const char *cmd, const char *opt, const char *s, unsigned long long *out)
{
    const char *p = s;
    if (!*p) {
        cli_msg(cmd, "%s: empty value", opt);
        return -1;
    }
    for (; *p; p++)
        if (*p < '0' || *p > '9') {
            cli_msg(cmd, "%s: '%s' is not a non-negative integer", opt, s);
            return -1;
        }
    errno = 0;
    unsigned long long v = strtoull(s, NULL, 10);
    if (errno == ERANGE) {
        cli_msg(cmd, "%s: '%s' is out of range", opt, s);
        return -1;
    }
    *out = v;
    return 0;
}

int cli_size(const char *cmd, const char *opt, const char *s, size_t lo, size_t hi, size_t *out)
{
    unsigned long long v;
    if (cli_u64(cmd, opt, s, &v) < 0)
        return -1;
    if (v < lo || v > hi) {
        cli_msg(cmd, "%s: %s is out of range [%zu, %zu]", opt, s, lo, hi);
        return -1;
    }
    *out = (size_t)v;
    return 0;
}

/* Two long options with one value would silently act as each other (shared
 * option tables make that easy): refuse to run such a command at all. */
static int duplicate_values(const cli_opts *o)
{
    for (const struct option *a = o->longopts; a && a->name; a++)
        for (const struct option *b = a + 1; b->name; b++)
            if (a->val == b->val && a->flag == NULL && b->flag == NULL) {
                cli_msg(o->cmd, "internal error: options --%s and --%s share a value", a->name,
                        b->name);
                return 1;
            }
    return 0;
}

int cli_split(const char *cmd, const char *opt, const char *arg, char *buf, size_t n,
              char **items, size_t max)
{
    size_t len = strlen(arg);
    if (len >= n) {
        cli_msg(cmd, "%s: the value is longer than %zu bytes", opt, n - 1);
        return -1;
    }
    memcpy(buf, arg, len + 1);
    size_t k = 0;
    for (char *s = buf;; k++) {
        char *comma = strchr(s, ',');
        if (comma)
            *comma = '\0';
        if (!*s) {
            cli_msg(cmd, "%s: empty item in '%s'", opt, arg);
            return -1;
        }
        if (k == max) {
            cli_msg(cmd, "%s: more than %zu items in '%s'", opt, max, arg);
            return -1;
        }
        items[k] = s;
        if (!comma)
            break;
        s = comma + 1;
    }
    return (int)k + 1;
}

int cli_getopt(cli_opts *o, int argc, char **argv)
{
    if (!o->checked) {
        o->checked = 1;
        if (duplicate_values(o))
            return '?';
    }
    opterr = 0;
    int idx = -1;
    int c = getopt_long(argc, argv, o->shortopts, o->longopts, &idx);
    if (c == -1) {
        if (optind < argc) {
            cli_msg(o->cmd, "unexpected argument '%s'; see 'fes %s --help'", argv[optind],
                    o->cmd);
            return '?';
        }
        return -1;
    }
    if (c == '?') {
        const char *bad = argv[optind - 1];
        const char *eq = strncmp(bad, "--", 2) == 0 ? strchr(bad, '=') : NULL;
        /* "--quiet=yes": getopt reports the option's own val in optopt, which
         * would read as an unknown short option. */
        for (const struct option *lo = o->longopts; eq && lo && lo->name; lo++)
            if (lo->has_arg == no_argument && strlen(lo->name) == (size_t)(eq - bad - 2) &&
                strncmp(lo->name, bad + 2, (size_t)(eq - bad - 2)) == 0) {
                cli_msg(o->cmd, "option '--%s' takes no value", lo->name);
                return '?';
            }
        if (strncmp(bad, "--", 2) == 0)
            cli_msg(o->cmd, "unknown option '%s'; see 'fes %s --help'", bad, o->cmd);
        else if (optopt && optopt != '?')
            cli_msg(o->cmd, "unknown option '-%c'; see 'fes %s --help'", optopt, o->cmd);
        else
            cli_msg(o->cmd, "unknown option '%s'; see 'fes %s --help'", bad, o->cmd);
        return '?';
    }
    if (c == ':') {
        cli_msg(o->cmd, "option '%s' needs a value", argv[optind - 1]);
        return '?';
    }
    if (idx >= 0) {
        /* getopt_long takes any unambiguous prefix (--mod for --model). A
         * command that sets currents must not guess: a typo, or an option
         * added later that shares the prefix, would silently change what a
         * script means. The token is argv[optind - 1], or the one before
         * when the value came as a separate argument. */
        const char *tok = argv[optind - 1];
        if (optarg && optarg == argv[optind - 1] && optind >= 2)
            tok = argv[optind - 2];
        size_t len = strlen(o->longopts[idx].name);
        if (!(strncmp(tok, "--", 2) == 0 && strncmp(tok + 2, o->longopts[idx].name, len) == 0 &&
              (tok[2 + len] == '\0' || tok[2 + len] == '='))) {
            cli_msg(o->cmd, "unknown option '%.*s' (did you mean '--%s'?)",
                    (int)strcspn(tok, "="), tok, o->longopts[idx].name);
            return '?';
        }
    }
    int rep = c > 0 && c < 256 && o->repeatable && strchr(o->repeatable, c);
    for (const int *v = o->repeatable_vals; v && *v && !rep; v++)
        rep = *v == c;
    size_t slot = (size_t)(unsigned char)c;
    if (c >= 256) {
        slot = 256;
        for (const struct option *lo = o->longopts; lo && lo->name && lo->val != c; lo++)
            slot++;
        if (slot >= sizeof o->seen)
            slot = sizeof o->seen - 1;
    }
    if (o->seen[slot] && !rep) {
        const char *name = NULL;
        for (const struct option *lo = o->longopts; lo && lo->name; lo++)
            if (lo->val == c)
                name = lo->name;
        if (name)
            cli_msg(o->cmd, "option '--%s' given twice", name);
        else
            cli_msg(o->cmd, "option '-%c' given twice", c);
        return '?';
    }
    o->seen[slot] = 1;
    return c;
}

void cli_put_num(FILE *f, double v)
{
    fprintf(f, "%.10g", v);
}

void cli_put_exact(FILE *f, double v, const char *sep)
{
    if (isnan(v))
        fputs(sep, f);
    else
        fprintf(f, "%.17g%s", v, sep);
}

double cli_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

json_t *cli_num(double v) { return isfinite(v) ? json_real(v) : json_null(); }

int cli_pick(const char *cmd, const char *opt, const char *arg, const char *(*name_of)(int),
             int *out)
{
    const char *nm;
    for (int v = 0; (nm = name_of(v)) != NULL; v++)
        if (strcmp(arg, nm) == 0) {
            *out = v;
            return 0;
        }
    char names[256];
    cli_msg(cmd, "%s: '%s' is not one of %s", opt, arg,
            fes_names_join(name_of, ", ", names, sizeof names));
    return -1;
}

int cli_resolve_model(const char *cmd, const char *model, fes_model_file *m)
{
    fes_error err;
    int rc = fes_model_resolve(model, m, &err);
    if (rc < 0) {
        /* The library names the file; a bad name came from --model. */
        if (err.source[0] == '\0')
            snprintf(err.source, sizeof err.source, "--model");
        cli_error(cmd, &err);
        return cli_exit_code(rc);
    }
    return 0;
}

int cli_load_model(const char *cmd, const char *model, fes_params *p)
{
    fes_model_file m;
    int rc = cli_resolve_model(cmd, model, &m);
    if (rc == 0)
        *p = m.params;
    return rc;
}

static char *command_line;

void cli_set_argv(int argc, char **argv)
{
    g_argc = argc;
    g_argv = argv;
    /* the whole command line, however long: it goes into provenance */
    size_t n = 1;
    for (int i = 0; i < argc; i++)
        n += strlen(argv[i]) + 1;
    free(command_line);
    command_line = malloc(n);
    if (!command_line)
        return;
    size_t used = 0;
    command_line[0] = '\0';
    for (int i = 0; i < argc; i++) {
        size_t len = strlen(argv[i]);
        if (i)
            command_line[used++] = ' ';
        memcpy(command_line + used, argv[i], len + 1);
        used += len;
    }
}

const char *cli_command_line(void) { return command_line ? command_line : ""; }

json_t *cli_provenance(void)
{
    char when[32] = "";
    time_t now = time(NULL);
    struct tm tm;
    if (gmtime_r(&now, &tm))
        strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
    return json_pack("{s:s,s:s,s:s}", "fes_version", FES_VERSION, "command", cli_command_line(),
                     "utc", when);
}

int cli_probe_output(const char *cmd, const char *path)
{
    fes_ofile probe;
    fes_error err;
    if (fes_ofile_open(&probe, path, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_USAGE;
    }
    fes_ofile_abort(&probe);
    return 0;
}

/* ---- the files a command reads and writes ---- */

void cli_files_init(cli_files *f) { f->n = 0; }

static void files_push(cli_files *f, const char *opt, const char *path, size_t len)
{
    if (f->n < CLI_MAX_FILES && len > 0) {
        f->opt[f->n] = opt;
        f->path[f->n] = path;
        f->len[f->n] = len;
        f->n++;
    }
}

void cli_files_add(cli_files *f, const char *opt, const char *path)
{
    if (path)
        files_push(f, opt, path, strlen(path));
}

void cli_files_add_spec(cli_files *f, const char *opt, const char *spec)
{
    /* The SPEC grammar: segments split at commas, `file:PATH` among them. */
    for (const char *s = spec; s && *s;) {
        const char *comma = strchr(s, ',');
        size_t len = comma ? (size_t)(comma - s) : strlen(s);
        if (len > 5 && strncmp(s, "file:", 5) == 0)
            files_push(f, opt, s + 5, len - 5);
        if (!comma)
            break;
        s = comma + 1;
    }
}

void cli_files_add_ref(cli_files *f, const char *opt, const char *ref)
{
    /* A file REF is the whole text (its path may hold commas). */
    if (ref && strncmp(ref, "file:", 5) == 0)
        cli_files_add(f, opt, ref + 5);
}

void cli_files_add_model(cli_files *f, const char *opt, const char *model)
{
    fes_params p;
    if (model && fes_params_preset(model, &p) != FES_OK)
        cli_files_add(f, opt, model);
}

/* Entry i of f as a C string in buf (PATH_MAX bytes); NULL if too long. */
static const char *files_path(const cli_files *f, size_t i, char *buf, size_t n)
{
    if (f->len[i] >= n)
        return NULL;
    memcpy(buf, f->path[i], f->len[i]);
    buf[f->len[i]] = '\0';
    return buf;
}

/* The directory of path made absolute, then its last component: two
 * spellings of one file that does not exist yet compare equal. */
static int canonical(const char *path, char *out, size_t n)
{
    char dir[4096];
    const char *slash = strrchr(path, '/');
    const char *base = slash ? slash + 1 : path;
    size_t dl = slash ? (size_t)(slash - path) : 1;
    if (dl >= sizeof dir)
        return -1;
    if (slash)
        memcpy(dir, path, dl ? dl : 1); /* "/x": the root */
    else
        dir[0] = '.';
    dir[dl ? dl : 1] = '\0';
    char real[4096];
    if (!realpath(dir, real))
        return -1;
    int w = snprintf(out, n, "%s/%s", real, base);
    return w < 0 || (size_t)w >= n ? -1 : 0;
}

int cli_check_outputs(const char *cmd, const cli_files *out, const cli_files *in)
{
    char a[4096], b[4096];
    struct stat sa, sb;
    for (size_t i = 0; i < out->n; i++) {
        const char *pa = files_path(out, i, a, sizeof a);
        if (!pa)
            continue; /* fes_ofile_open reports a path that long */
        int a_reg = strcmp(pa, "-") != 0 && stat(pa, &sa) == 0 && S_ISREG(sa.st_mode);
        /* Replacing an input with the result would destroy the data it came
         * from (the output is renamed into place after the input was read). */
        for (size_t j = 0; a_reg && j < in->n; j++) {
            const char *pb = files_path(in, j, b, sizeof b);
            if (pb && strcmp(pb, "-") != 0 && stat(pb, &sb) == 0 && sa.st_dev == sb.st_dev &&
                sa.st_ino == sb.st_ino) {
                cli_msg(cmd, "%s '%s' is also an input (%s '%s'): refusing to overwrite it",
                        out->opt[i], pa, in->opt[j], pb);
                return FES_EXIT_USAGE;
            }
        }
        /* Two outputs in one file: one would be lost. A device (/dev/null)
         * may take both. */
        for (size_t j = i + 1; j < out->n; j++) {
            const char *pb = files_path(out, j, b, sizeof b);
            if (!pb)
                continue;
            int same;
            if (strcmp(pa, "-") == 0 || strcmp(pb, "-") == 0) {
                same = strcmp(pa, pb) == 0;
            } else if (stat(pa, &sa) == 0 && stat(pb, &sb) == 0) {
                same = S_ISREG(sa.st_mode) && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
            } else {
                char ca[4200], cb[4200];
                same = strcmp(pa, pb) == 0 || (canonical(pa, ca, sizeof ca) == 0 &&
                                               canonical(pb, cb, sizeof cb) == 0 &&
                                               strcmp(ca, cb) == 0);
            }
            if (same) {
                cli_msg(cmd, "%s and %s both write to '%s'", out->opt[i], out->opt[j], pa);
                return FES_EXIT_USAGE;
            }
        }
    }
    return 0;
}

int cli_make_dirs(const char *cmd, const char *path, int whole)
{
    char buf[4096];
    if (snprintf(buf, sizeof buf, "%s", path) >= (int)sizeof buf) {
        cli_msg(cmd, "path too long: '%.64s...'", path);
        return -1;
    }
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
            cli_msg(cmd, "cannot create '%s': %s", buf, strerror(errno));
            return -1;
        }
        *p = '/';
    }
    if (!whole)
        return 0;
    if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
        cli_msg(cmd, "cannot create '%s': %s", buf, strerror(errno));
        return -1;
    }
    struct stat st;
    if (stat(buf, &st) != 0 || !S_ISDIR(st.st_mode)) {
        cli_msg(cmd, "'%s' is not a directory", buf);
        return -1;
    }
    return 0;
}
