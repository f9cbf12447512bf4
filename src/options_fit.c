/*
 * options_fit.c - the fit's options, checked once for every front end
 * (fes/options.h): the free set, the held values, the search bounds, the
 * method variant's defaults, and the option grammar's numbers and lists.
 *
 * SPDX-License-Identifier: MIT
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/options.h"
#include "fes_internal.h"

static const char *nm(fes_option_namer namer, const char *key)
{
    const char *s = namer ? namer(key) : NULL;
    return s ? s : key;
}

static int is_number_text(const char *s)
{
    for (const char *p = s; *p; p++)
        if (!((*p >= '0' && *p <= '9') || *p == '.' || *p == 'e' || *p == 'E' || *p == '+' ||
              *p == '-'))
            return 0;
    return *s != '\0';
}

int fes_option_number(const char *key, const char *text, fes_option_namer namer, double *out,
                      fes_error *err)
{
    if (!is_number_text(text))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: '%s' is not a number",
                             nm(namer, key), text);
    errno = 0;
    char *end;
    double v = strtod(text, &end);
    if (*end != '\0')
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: '%s' is not a number",
                             nm(namer, key), text);
    if (!isfinite(v) || (errno == ERANGE && fabs(v) > 1.0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: '%s' is out of range",
                             nm(namer, key), text);
    *out = v;
    return FES_OK;
}

void fes_fit_spec_init(fes_fit_spec *s, const fes_params *p, fes_option_namer namer)
{
    memset(s, 0, sizeof *s);
    s->base = *p;
    s->namer = namer;
}

/* "KEY: BEFORE'NAME'AFTER", the key as the front end spells it. */
static int bad(const fes_fit_spec *s, const char *key, const char *before, const char *name,
               const char *after, fes_error *err)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: %s'%s'%s", nm(s->namer, key),
                         before, name, after);
}

/* The block quantity i needs: "fatigue", "recruitment", "width", "joint",
 * or NULL. */
static const char *block_of(int i)
{
    if (i >= FES_IP_ALPHA_A && i <= FES_IP_TAU_FAT)
        return "fatigue";
    if (i >= FES_IP_AR && i <= FES_IP_CR)
        return "recruitment";
    if (i == FES_IP_PD0 || i == FES_IP_PDT)
        return "width";
    if (fes_iparam_in_joint_block(i))
        return "joint";
    return NULL;
}

static int has_block(const fes_params *p, const char *block)
{
    return !block || (strcmp(block, "fatigue") == 0     ? p->has_fatigue
                      : strcmp(block, "recruitment") == 0 ? p->has_recruitment
                      : strcmp(block, "joint") == 0       ? p->has_joint
                                                          : p->has_width);
}

int fes_fit_spec_fix(fes_fit_spec *s, const char *name, double v, fes_error *err)
{
    int i = fes_iparam_index(name);
    if (i < 0)
        return bad(s, "fix", "unknown parameter ", name, "", err);
    if (s->fixed[i])
        return bad(s, "fix", "", name, " given twice", err);
    if (!isfinite(v))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: %s = %.9g is not finite",
                             nm(s->namer, "fix"), name, v);
    if (i == FES_IP_OFFSET)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s offset: use %s N to subtract a known offset",
                             nm(s->namer, "fix"), nm(s->namer, "baseline"));
    const char *block = block_of(i);
    if (!has_block(&s->base, block))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s %s: the model has no %s block (give %s with one)",
                             nm(s->namer, "fix"), fes_iparam_names[i], block,
                             nm(s->namer, "model"));
    s->fixed[i] = 1;
    double offset = 0.0;
    fes_iparam_set(&s->base, i, v, &offset);
    return FES_OK;
}

static int already_free(const fes_fit_spec *s, int i)
{
    for (size_t k = 0; k < s->n_free; k++)
        if (s->which[k] == i)
            return 1;
    return 0;
}

int fes_fit_spec_free_count(fes_fit_spec *s, long k, fes_error *err)
{
    if (k < 4 || k > 6)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s: %ld is not 4, 5, 6 or parameter names", nm(s->namer, "free"), k);
    for (long j = 0; j < k; j++) {
        int i = fes_iparam_free_order[j];
        if (!s->fixed[i] && !already_free(s, i))
            s->which[s->n_free++] = i;
    }
    return FES_OK;
}

int fes_fit_spec_free_name(fes_fit_spec *s, const char *name, fes_error *err)
{
    int i = fes_iparam_index(name);
    if (i < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s: unknown parameter '%s' (4, 5, 6 or names such as A,tau1)",
                             nm(s->namer, "free"), name);
    if (s->fixed[i])
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: '%s' is also held by %s",
                             nm(s->namer, "free"), name, nm(s->namer, "fix"));
    if (already_free(s, i))
        return bad(s, "free", "", name, " given twice", err);
    s->which[s->n_free++] = i; /* at most FES_IP_COUNT: no duplicates */
    return FES_OK;
}

int fes_fit_spec_bound(fes_fit_spec *s, const char *name, double lo, double hi, fes_error *err)
{
    int i = fes_iparam_index(name);
    if (i < 0)
        return bad(s, "bounds", "unknown parameter ", name, "", err);
    if (s->has_bounds[i])
        return bad(s, "bounds", "", name, " given twice", err);
    s->has_bounds[i] = 1;
    s->lb[i] = lo;
    s->ub[i] = hi;
    return FES_OK;
}

/* ---- the string forms ---- */

typedef int (*item_fn)(fes_fit_spec *s, char *item, const char *whole, fes_error *err);

/* Split text at commas into items (no empty one, at most the limit) and
 * give each to fn, in order. */
static int each_item(fes_fit_spec *s, const char *key, const char *text, item_fn fn,
                     fes_error *err)
{
    char buf[FES_LIMIT_LIST_TEXT_MAX + 1];
    size_t len = strlen(text);
    if (len > FES_LIMIT_LIST_TEXT_MAX)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%s: the value is longer than %u bytes", nm(s->namer, key),
                             FES_LIMIT_LIST_TEXT_MAX);
    memcpy(buf, text, len + 1);
    size_t k = 0;
    for (char *p = buf;; k++) {
        char *comma = strchr(p, ',');
        if (comma)
            *comma = '\0';
        if (!*p)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s: empty item in '%s'",
                                 nm(s->namer, key), text);
        if (k == FES_LIMIT_LIST_ITEMS_MAX)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "%s: more than %u items in '%s'", nm(s->namer, key),
                                 FES_LIMIT_LIST_ITEMS_MAX, text);
        int rc = fn(s, p, text, err);
        if (rc < 0)
            return rc;
        if (!comma)
            return FES_OK;
        p = comma + 1;
    }
}

static int fix_item(fes_fit_spec *s, char *tok, const char *whole, fes_error *err)
{
    (void)whole;
    char *eq = strchr(tok, '=');
    if (!eq)
        return bad(s, "fix", "", tok, " is not NAME=VALUE", err);
    *eq = '\0';
    if (fes_iparam_index(tok) < 0) /* the name first: it is what the user got wrong */
        return bad(s, "fix", "unknown parameter ", tok, "", err);
    double v;
    int rc = fes_option_number("fix", eq + 1, s->namer, &v, err);
    return rc < 0 ? rc : fes_fit_spec_fix(s, tok, v, err);
}

static int free_item(fes_fit_spec *s, char *tok, const char *whole, fes_error *err)
{
    (void)whole;
    return fes_fit_spec_free_name(s, tok, err);
}

static int bound_item(fes_fit_spec *s, char *tok, const char *whole, fes_error *err)
{
    (void)whole;
    char *eq = strchr(tok, '='), *colon = eq ? strchr(eq, ':') : NULL;
    if (!eq || !colon)
        return bad(s, "bounds", "", tok, " is not NAME=LO:HI", err);
    *eq = '\0';
    *colon = '\0';
    if (fes_iparam_index(tok) < 0)
        return bad(s, "bounds", "unknown parameter ", tok, "", err);
    double lo, hi;
    int rc;
    if ((rc = fes_option_number("bounds", eq + 1, s->namer, &lo, err)) < 0 ||
        (rc = fes_option_number("bounds", colon + 1, s->namer, &hi, err)) < 0)
        return rc;
    return fes_fit_spec_bound(s, tok, lo, hi, err);
}

int fes_fit_spec_parse_fix(fes_fit_spec *s, const char *text, fes_error *err)
{
    return each_item(s, "fix", text, fix_item, err);
}

int fes_fit_spec_parse_free(fes_fit_spec *s, const char *text, fes_error *err)
{
    if (text[0] >= '4' && text[0] <= '6' && text[1] == '\0')
        return fes_fit_spec_free_count(s, text[0] - '0', err);
    return each_item(s, "free", text, free_item, err);
}

int fes_fit_spec_parse_bounds(fes_fit_spec *s, const char *text, fes_error *err)
{
    return each_item(s, "bounds", text, bound_item, err);
}

int fes_fit_spec_apply(const fes_fit_spec *s, int fit_offset, fes_ident *id, fes_error *err)
{
    int which[FES_IP_COUNT];
    size_t n = s->n_free;
    memcpy(which, s->which, n * sizeof *which);
    if (fit_offset && !already_free(s, FES_IP_OFFSET))
        which[n++] = FES_IP_OFFSET;
    if (n == 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "no free parameter left (every one is held by %s)",
                             nm(s->namer, "fix"));
    fes_ident_set_r0_tie(id, !s->fixed[FES_IP_R0]);
    int rc;
    if ((rc = fes_ident_set_model(id, &s->base, err)) < 0 ||
        (rc = fes_ident_set_free(id, which, n, err)) < 0)
        return rc;
    for (int i = 0; i < FES_IP_COUNT; i++) {
        if (!s->has_bounds[i])
            continue;
        fes_error sub;
        if ((rc = fes_ident_set_bounds(id, i, s->lb[i], s->ub[i], &sub)) < 0)
            return fes_error_set(err, rc, NULL, 0, "%s: %s", nm(s->namer, "bounds"), sub.msg);
    }
    return FES_OK;
}

void fes_fit_options_set_variant(fes_fit_options *o, fes_pso_variant v)
{
    o->variant = v;
    if (v == FES_PSO_PAPER)
        o->space = FES_FIT_SPACE_LINEAR; /* the paper searched the parameters as they are */
}
