/*
 * manifest.c - the manifest of a data folder (fes/manifest.h): its schema,
 * its recordings and trains, its paths confined to the folder.
 *
 * SPDX-License-Identifier: MIT
 */
#define _XOPEN_SOURCE 700 /* realpath */
#include "fes/manifest.h"
#include "fes/record.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <jansson.h>

#include "fes/ref.h"
#include "fes_internal.h"

/* What the readers of one manifest share. */
typedef struct reader {
    fes_manifest *m;
    char *real_dir;    /* the folder's resolved path (libc's malloc) */
    fes_error *err;
    /* the entry whose train is being parsed, for the pulse loader */
    const char *list;
    size_t index;
} reader;

/* A problem of the manifest itself: source the manifest, the message
 * naming the field. */
static int bad(reader *r, int code, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static int bad(reader *r, int code, const char *fmt, ...)
{
    char msg[sizeof r->err->msg];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    return fes_error_set(r->err, code, r->m->path, 0, "%s", msg);
}

static int oom(reader *r) { return fes_error_set(r->err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory"); }

/* dir/name, in memory that fits it (fes_malloc); NULL if out of memory. */
static char *join(const char *dir, const char *name)
{
    size_t a = strlen(dir), b = strlen(name);
    char *p = fes_malloc(a + b + 2);
    if (p) {
        memcpy(p, dir, a);
        p[a] = '/';
        memcpy(p + a + 1, name, b + 1);
    }
    return p;
}

/*
 * The file the manifest's field names (name, relative to the folder): 0
 * if it may be read (it is inside the folder; or it does not resolve, and
 * the reader will say it cannot be opened), else an error naming the
 * field. A path that resolves leads, links followed, to a regular file
 * inside the folder; one that does not resolve may not be absolute or
 * climb with "..".
 */
static int confined(reader *r, const char *field, const char *name, const char *full)
{
    char *real = realpath(full, NULL);
    if (!real) {
        int climbs = name[0] == '/' || strcmp(name, "..") == 0 || strncmp(name, "../", 3) == 0 ||
                     strstr(name, "/../") != NULL ||
                     (strlen(name) >= 3 && strcmp(name + strlen(name) - 3, "/..") == 0);
        if (climbs)
            return bad(r, FES_FAIL(FES_EINVAL), "%s '%s' is outside the manifest's folder",
                       field, name);
        return 0;
    }
    size_t n = strlen(r->real_dir);
    int inside = strncmp(real, r->real_dir, n) == 0 &&
                 (real[n] == '/' || real[n] == '\0' || n == 1);
    struct stat st;
    int regular = stat(real, &st) == 0 && S_ISREG(st.st_mode);
    free(real);
    if (!inside)
        return bad(r, FES_FAIL(FES_EINVAL), "%s '%s' is outside the manifest's folder", field,
                   name);
    if (!regular)
        return bad(r, FES_FAIL(FES_EINVAL), "%s '%s' is not a regular file", field, name);
    return 0;
}

/* A `file:` segment of an entry's train: a pulse file relative to the
 * folder, confined to it. */
static int load_pulses(const char *path, fes_train *dst, void *ctx, fes_error *err)
{
    reader *r = ctx;
    char field[64];
    snprintf(field, sizeof field, "%s[%zu].train: pulse file", r->list, r->index);
    char *full = path[0] == '/' ? fes_strdup(path) : join(r->m->dir, path);
    if (!full)
        return oom(r);
    int rc = confined(r, field, path, full);
    if (rc == 0)
        rc = fes_pulses_read(full, dst, NULL, err);
    fes_free(full);
    return rc;
}

/* The first key of object o that is not among keys[n], or NULL. */
static const char *unknown_key(json_t *o, const char *const *keys, size_t n)
{
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        int known = 0;
        for (size_t k = 0; k < n; k++)
            known |= strcmp(key, keys[k]) == 0;
        if (!known)
            return key;
    }
    return NULL;
}

/* One entry {"data", "train", ["label"], ["time_col"], ["force_col"],
 * ["time_unit"]}: read the recording and parse its train. */
static int read_entry(reader *r, json_t *e, const char *list, size_t i, fes_manifest_record *rec)
{
    static const char *const keys[] = {"data", "train", "label", "time_col", "force_col",
                                       "time_unit"};
    const int EINV = FES_EINVAL;
    if (!json_is_object(e))
        return bad(r, FES_FAIL(EINV), "%s[%zu] is not an object {\"data\": ..., \"train\": ...}",
                   list, i);
    const char *key = unknown_key(e, keys, sizeof keys / sizeof keys[0]);
    json_t *v;
    if (key)
        return bad(r, FES_FAIL(EINV),
                   "%s[%zu]: unknown key '%s' (data, train, label, time_col, force_col, "
                   "time_unit)",
                   list, i, key);
    json_object_foreach(e, key, v)
    {
        if (!json_is_string(v))
            return bad(r, FES_FAIL(EINV), "%s[%zu].%s must be a string", list, i, key);
    }
    const char *data = json_string_value(json_object_get(e, "data"));
    const char *spec = json_string_value(json_object_get(e, "train"));
    const char *label = json_string_value(json_object_get(e, "label"));
    if (!data || !spec)
        return bad(r, FES_FAIL(EINV), "%s[%zu] needs \"%s\"", list, i, !data ? "data" : "train");
    fes_series_options so;
    fes_series_options_init(&so);
    const char *tc = json_string_value(json_object_get(e, "time_col"));
    const char *fc = json_string_value(json_object_get(e, "force_col"));
    const char *tu = json_string_value(json_object_get(e, "time_unit"));
    if (tc)
        so.time_col = tc;
    if (fc)
        so.force_col = fc;
    if (tu) {
        if (strcmp(tu, "s") == 0)
            so.time_scale = 1000.0;
        else if (strcmp(tu, "ms") != 0)
            return bad(r, FES_FAIL(EINV), "%s[%zu].time_unit '%s' is not s or ms", list, i, tu);
    }
    rec->data = fes_strdup(data);
    rec->path = data[0] == '/' ? fes_strdup(data) : join(r->m->dir, data);
    rec->train_spec = fes_strdup(spec);
    rec->label = fes_strdup(label ? label : data);
    rec->train = fes_train_alloc();
    if (!rec->data || !rec->path || !rec->train_spec || !rec->label || !rec->train)
        return oom(r);
    char field[48];
    snprintf(field, sizeof field, "%s[%zu].data", list, i);
    int rc = confined(r, field, data, rec->path);
    if (rc < 0)
        return rc;
    fes_error_clear(r->err);
    if ((rc = fes_series_read(rec->path, &so, &rec->series, r->err)) < 0)
        return rc; /* names the recording and its line */
    fes_error_clear(r->err); /* fes_train_parse leaves the source to us */
    r->list = list;
    r->index = i;
    rc = fes_train_parse(rec->train, spec, load_pulses, r, r->err);
    if (rc < 0) {
        if (!r->err->source[0] || strcmp(r->err->source, "--train") == 0)
            return bad(r, rc, "%s[%zu].train '%s': %s", list, i, spec, r->err->msg);
        return rc; /* names the pulse file and line, or the manifest */
    }
    /* a recording's currents (fes record) play as alpha = I / i_ident_ma */
    fes_record_alpha_of_currents(rec->train, r->m->i_ident_ma);
    const fes_series *s = rec->series;
    const fes_train *tr = rec->train;
    if (tr->n == 0)
        return bad(r, FES_FAIL(EINV), "%s[%zu].train '%s' has no pulse", list, i, spec);
    if (tr->t_ms[0] > s->t_ms[s->n - 1])
        return bad(r, FES_FAIL(EINV),
                   "%s[%zu]: the recording %s ends at %.9g ms, before the train's first "
                   "pulse (%.9g ms): they must share one clock",
                   list, i, data, s->t_ms[s->n - 1], tr->t_ms[0]);
    return 0;
}

static int read_list(reader *r, json_t *root, const char *list, int required,
                     fes_manifest_record *recs, size_t *n)
{
    json_t *a = json_object_get(root, list);
    *n = 0;
    if (!a) {
        if (required)
            return bad(r, FES_FAIL(FES_EINVAL), "no \"%s\" list of recordings", list);
        return 0;
    }
    if (!json_is_array(a))
        return bad(r, FES_FAIL(FES_EINVAL), "\"%s\" must be a list of {\"data\": ..., \"train\": ...}",
                   list);
    if (required && json_array_size(a) == 0)
        return bad(r, FES_FAIL(FES_EINVAL), "\"%s\" is empty: give at least one recording", list);
    if (json_array_size(a) > FES_MANIFEST_MAX_RECORDS)
        return bad(r, FES_FAIL(FES_EINVAL), "\"%s\" has %zu recordings; at most %d", list,
                   json_array_size(a), FES_MANIFEST_MAX_RECORDS);
    for (size_t i = 0; i < json_array_size(a); i++) {
        *n = i + 1;
        int rc = read_entry(r, json_array_get(a, i), list, i, &recs[i]);
        if (rc < 0)
            return rc;
    }
    return 0;
}

/* A number of the manifest in [lo, hi] (lo excluded if open) into *out,
 * left alone if absent; *given says whether it was there. */
static int opt_number(reader *r, json_t *root, const char *key, const char *unit, double lo,
                      int open, double hi, const char *why_hi, double *out, int *given)
{
    json_t *v = json_object_get(root, key);
    *given = v != NULL;
    if (!v)
        return 0;
    double x = json_number_value(v);
    if (!json_is_number(v) || !(open ? x > lo : x >= lo) || !isfinite(x)) {
        if (open)
            return bad(r, FES_FAIL(FES_EINVAL), "\"%s\" must be a number > %.9g (%s)", key, lo,
                       unit);
        return bad(r, FES_FAIL(FES_EINVAL), "\"%s\" must be a number >= %.9g (%s)", key, lo, unit);
    }
    if (x > hi)
        return bad(r, FES_FAIL(FES_EINVAL), "\"%s\" %.9g %s: must be at most %.9g %s (%s)", key, x,
                   unit, hi, unit, why_hi);
    *out = x;
    return 0;
}

/* refs[i]: a REF of V@D pieces; its largest force and duration. */
static int read_ref(reader *r, size_t i, const char *spec, double *max_n, double *dur_ms)
{
    if (strlen(spec) > FES_MANIFEST_REF_MAX_LEN)
        return bad(r, FES_FAIL(FES_EINVAL), "refs[%zu] is longer than %d characters", i,
                   FES_MANIFEST_REF_MAX_LEN);
    fes_ref *ref = fes_ref_alloc();
    if (!ref)
        return oom(r);
    fes_error e;
    if (fes_ref_parse(ref, spec, NULL, NULL, &e) < 0) {
        fes_ref_free(ref);
        return bad(r, e.code, "refs[%zu] '%s': %s (V@D pieces; file: is not taken here)", i, spec,
                   e.msg);
    }
    double m = 0;
    for (size_t k = 0; k < ref->n; k++)
        m = fmax(m, ref->v_n[k]);
    *max_n = m;
    *dur_ms = ref->end_ms;
    fes_ref_free(ref);
    if (!(m > 0))
        return bad(r, FES_FAIL(FES_EINVAL),
                   "refs[%zu] '%s' is 0 N throughout: a loop needs a force to track", i, spec);
    if (m > FES_MANIFEST_FORCE_MAX_N)
        return bad(r, FES_FAIL(FES_EINVAL), "refs[%zu] '%s' asks for %.9g N: at most %.9g N", i,
                   spec, m, FES_MANIFEST_FORCE_MAX_N);
    if (*dur_ms > FES_MANIFEST_REF_MAX_MS)
        return bad(r, FES_FAIL(FES_EINVAL),
                   "refs[%zu] '%s' lasts %.9g ms: at most %.9g ms (the tuning runs each "
                   "reference thousands of times)",
                   i, spec, *dur_ms, FES_MANIFEST_REF_MAX_MS);
    return 0;
}

/* The loop's settings: period, currents, references. */
static int read_loop(reader *r, json_t *root)
{
    fes_manifest *m = r->m;
    int rc;
    m->period_ms = FES_MANIFEST_PERIOD_DEFAULT_MS;
    m->i_ident_ma = FES_MANIFEST_I_IDENT_DEFAULT_MA;
    m->i_max_ma = FES_MANIFEST_I_MAX_DEFAULT_MA;
    if ((rc = opt_number(r, root, "period_ms", "ms", 0, 1, FES_MANIFEST_PERIOD_MAX_MS,
                         "one pulse a second", &m->period_ms, &m->has_period)) < 0 ||
        (rc = opt_number(r, root, "i_ident_ma", "mA", 0, 1, FES_MANIFEST_CURRENT_MAX_MA,
                         "the line protocol's largest current", &m->i_ident_ma,
                         &m->has_i_ident)) < 0 ||
        (rc = opt_number(r, root, "i_max_ma", "mA", 0, 1, FES_MANIFEST_CURRENT_MAX_MA,
                         "the line protocol's largest current", &m->i_max_ma, &m->has_i_max)) < 0)
        return rc;
    if (m->period_ms < FES_MANIFEST_PERIOD_MIN_MS)
        return bad(r, FES_FAIL(FES_EINVAL),
                   "\"period_ms\" %.9g ms: must be at least %.9g ms (the loop's grid)",
                   m->period_ms, FES_MANIFEST_PERIOD_MIN_MS);
    if (m->i_ident_ma > m->i_max_ma)
        return bad(r, FES_FAIL(FES_EINVAL), "\"i_ident_ma\" (%.9g mA) is above \"i_max_ma\" (%.9g mA)",
                   m->i_ident_ma, m->i_max_ma);
    json_t *refs = json_object_get(root, "refs");
    if (!refs)
        return 0;
    if (!json_is_array(refs) || json_array_size(refs) < 2 ||
        json_array_size(refs) > FES_MANIFEST_MAX_REFS)
        return bad(r, FES_FAIL(FES_EINVAL),
                   "\"refs\" must be a list of 2 to %d REF strings (the tuning uses all "
                   "but the last; the last is the staircase of Fig. 6)",
                   FES_MANIFEST_MAX_REFS);
    size_t n = json_array_size(refs);
    for (size_t i = 0; i < n; i++) {
        const char *spec = json_string_value(json_array_get(refs, i));
        if (!spec)
            return bad(r, FES_FAIL(FES_EINVAL), "refs[%zu] is not a string", i);
        if ((rc = read_ref(r, i, spec, &m->ref_max_n[i], &m->ref_ms[i])) < 0)
            return rc;
        if (!(m->refs[i] = fes_strdup(spec)))
            return oom(r);
        m->n_refs = i + 1;
        if (m->period_ms > m->ref_ms[i])
            return bad(r, FES_FAIL(FES_EINVAL),
                       "\"period_ms\" %.9g ms is longer than refs[%zu] '%s' (%.9g ms): the loop "
                       "would not pulse within it",
                       m->period_ms, i, spec, m->ref_ms[i]);
    }
    return 0;
}

/* The facts of the subject: description, noise, the truth. */
static int read_facts(reader *r, json_t *root)
{
    fes_manifest *m = r->m;
    json_t *d = json_object_get(root, "description");
    if (d && !json_is_string(d))
        return bad(r, FES_FAIL(FES_EINVAL), "\"description\" must be a string");
    if (d && !(m->description = fes_strdup(json_string_value(d))))
        return oom(r);
    json_t *noise = json_object_get(root, "noise_sd_n");
    if (noise && !(json_is_number(noise) && json_number_value(noise) >= 0))
        return bad(r, FES_FAIL(FES_EINVAL), "\"noise_sd_n\" must be a number >= 0 (N)");
    if (noise && json_number_value(noise) > FES_MANIFEST_FORCE_MAX_N)
        return bad(r, FES_FAIL(FES_EINVAL), "\"noise_sd_n\" %.9g N: must be at most %.9g N",
                   json_number_value(noise), FES_MANIFEST_FORCE_MAX_N);
    m->has_noise = noise != NULL;
    m->noise_sd_n = noise ? json_number_value(noise) : 0.0;
    json_t *truth = json_object_get(root, "truth"), *v;
    const char *key;
    m->has_truth = truth != NULL;
    if (!truth)
        return 0;
    if (!json_is_object(truth))
        return bad(r, FES_FAIL(FES_EINVAL), "\"truth\" must be an object {\"A\": ..., \"tau1\": ...}");
    json_object_foreach(truth, key, v)
    {
        if (fes_param_index(key) < 0)
            return bad(r, FES_FAIL(FES_EINVAL),
                       "truth: unknown parameter '%s' (A, tau1, tau2, Km, R0, tau_c)", key);
        if (!json_is_number(v) || !isfinite(json_number_value(v)))
            return bad(r, FES_FAIL(FES_EINVAL), "truth.%s must be a finite number", key);
        /* a JSON object holds each key once: at most the six names */
        size_t k = m->n_truth++;
        snprintf(m->truth_key[k], sizeof m->truth_key[k], "%s", key);
        m->truth_value[k] = json_number_value(v);
        m->truth_is_int[k] = json_is_integer(v);
    }
    return 0;
}

static int read_root(reader *r, json_t *root)
{
    static const char *const keys[] = {"description", "identification", "validation", "truth",
                                       "noise_sd_n",  "i_ident_ma",     "i_max_ma",   "period_ms",
                                       "refs",        "provenance",     "incomplete"};
    if (!json_is_object(root))
        return bad(r, FES_FAIL(FES_EPARSE), "not a JSON object");
    const char *key = unknown_key(root, keys, sizeof keys / sizeof keys[0]);
    if (key)
        return bad(r, FES_FAIL(FES_EINVAL),
                   "unknown key '%s' (description, identification, validation, truth, "
                   "noise_sd_n, i_ident_ma, i_max_ma, period_ms, refs, provenance, incomplete)",
                   key);
    int rc;
    if ((rc = read_loop(r, root)) < 0 || (rc = read_facts(r, root)) < 0)
        return rc;
    fes_manifest *m = r->m;
    if ((rc = read_list(r, root, "identification", 1, m->ident, &m->n_ident)) < 0)
        return rc;
    return read_list(r, root, "validation", 0, m->val, &m->n_val);
}

fes_status fes_manifest_read(const char *dir, fes_manifest **out, fes_error *err)
{
    *out = NULL;
    fes_error local;
    if (!err)
        err = &local; /* the readers look at the source a train's error names */
    struct stat st;
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
        return fes_error_set(err, FES_FAIL(FES_EIO), dir, 0, "%s",
                             stat(dir, &st) == 0 ? "not a directory" : strerror(errno));
    fes_manifest *m = fes_calloc(1, sizeof *m);
    reader r = {.m = m, .err = err};
    if (!m)
        return oom(&r);
    int rc;
    json_t *root = NULL;
    if (!(m->dir = fes_strdup(dir)) || !(m->path = join(dir, "manifest.json"))) {
        rc = oom(&r);
        goto done;
    }
    if (!(r.real_dir = realpath(dir, NULL))) {
        rc = fes_error_set(err, FES_FAIL(FES_EIO), dir, 0, "%s", strerror(errno));
        goto done;
    }
    void *rootv = NULL;
    if ((rc = fes_json_read_file(m->path, &rootv, err)) < 0)
        goto done;
    root = rootv;
    rc = read_root(&r, root);
done:
    json_decref(root);
    free(r.real_dir);
    if (rc < 0)
        fes_manifest_free(m);
    else
        *out = m;
    return rc < 0 ? rc : FES_OK;
}

static void release(fes_manifest_record *r, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        fes_free(r[i].label);
        fes_free(r[i].data);
        fes_free(r[i].path);
        fes_free(r[i].train_spec);
        fes_series_free(r[i].series);
        fes_train_free(r[i].train);
    }
}

void fes_manifest_free(fes_manifest *m)
{
    if (!m)
        return;
    release(m->ident, m->n_ident);
    release(m->val, m->n_val);
    for (size_t i = 0; i < m->n_refs; i++)
        fes_free(m->refs[i]);
    fes_free(m->description);
    fes_free(m->dir);
    fes_free(m->path);
    fes_free(m);
}
