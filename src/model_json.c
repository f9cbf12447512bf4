/*
 * model_json.c - the model file: its one schema ({"params": {...},
 * "fatigue": {...}, "recruitment": {...}, "offset_n"}), read and written
 * here only, the model given by a preset name or a file, and the gain files
 * {"Kp", "Ki", "Kd"} (see fes/model_json.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include <jansson.h>

#include "fes/joint_json.h"
#include "fes/json.h"
#include "fes/model_json.h"
#include "fes_internal.h"

static int json_number(json_t *v, const char *where, const char *key, double *out,
                       fes_error *err)
{
    if (!json_is_number(v))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "%s: '%s' must be a number", where, key);
    double x = json_number_value(v);
    if (!isfinite(x))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "%s: '%s' must be finite", where, key);
    *out = x;
    return FES_OK;
}

static int read_fatigue(json_t *o, fes_params *p, fes_error *err)
{
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'fatigue' must be an object");
    fes_fatigue_default(&p->fatigue);
    p->has_fatigue = 1;
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        double *dst = NULL;
        if (strcmp(key, "alpha_A") == 0)
            dst = &p->fatigue.alpha_A;
        else if (strcmp(key, "alpha_tau1") == 0)
            dst = &p->fatigue.alpha_tau1;
        else if (strcmp(key, "alpha_Km") == 0)
            dst = &p->fatigue.alpha_Km;
        else if (strcmp(key, "tau_fat") == 0 || strcmp(key, "tau_fat_ms") == 0)
            dst = &p->fatigue.tau_fat_ms;
        else if (strcmp(key, "r0_follows_km") == 0) {
            if (!json_is_boolean(v))
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "fatigue: 'r0_follows_km' must be true or false");
            p->fatigue.r0_follows_km = json_is_true(v);
            continue;
        } else
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "fatigue: unknown key '%s' (known: alpha_A, alpha_tau1, "
                                 "alpha_Km, tau_fat, r0_follows_km)",
                                 key);
        int rc = json_number(v, "fatigue", key, dst, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

static int read_recruitment(json_t *o, fes_params *p, fes_error *err)
{
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "'recruitment' must be an object");
    fes_recruitment_default(&p->recruitment);
    p->has_recruitment = 1;
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        double *dst = NULL;
        if (strcmp(key, "ar") == 0)
            dst = &p->recruitment.ar;
        else if (strcmp(key, "bs") == 0)
            dst = &p->recruitment.bs_per_ma;
        else if (strcmp(key, "Is") == 0)
            dst = &p->recruitment.Is_ma;
        else if (strcmp(key, "cr") == 0)
            dst = &p->recruitment.cr;
        else
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "recruitment: unknown key '%s' (known: ar, bs, Is, cr)", key);
        int rc = json_number(v, "recruitment", key, dst, err);
        if (rc < 0)
            return rc;
    }
    return FES_OK;
}

/* The numbers of block o: keys[0..n-1] into dst[], the first `required`
 * of them required; keys in skip (NULL-terminated, or NULL) left to the
 * caller; an unknown key is an error ending in `tail` (the known keys). */
static int read_fixed(json_t *o, const char *block, const char *const *keys, double *const *dst,
                      int n, int required, const char *const *skip, const char *tail,
                      fes_error *err)
{
    int seen[8] = {0};
    const char *key;
    json_t *v;
    json_object_foreach(o, key, v)
    {
        int skipped = 0;
        for (size_t k = 0; skip && skip[k]; k++)
            skipped |= strcmp(key, skip[k]) == 0;
        if (skipped)
            continue;
        int i = 0;
        while (i < n && strcmp(key, keys[i]) != 0)
            i++;
        if (i == n)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "%s: unknown key '%s'%s",
                                 block, key, tail);
        int rc = json_number(v, block, key, dst[i], err);
        if (rc < 0)
            return rc;
        seen[i] = 1;
    }
    for (int i = 0; i < required; i++)
        if (!seen[i])
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "%s: missing '%s'", block,
                                 keys[i]);
    return FES_OK;
}

/* The width block of Ding 2007: a_scale [N/ms] (which takes A's place),
 * pd0_us and pdt_us [us], all required. */
static int read_width(json_t *o, fes_params *p, fes_error *err)
{
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'width' must be an object");
    static const char *const keys[3] = {"a_scale", "pd0_us", "pdt_us"};
    double *const dst[3] = {&p->A, &p->width.pd0_us, &p->width.pdt_us};
    int rc = read_fixed(o, "width", keys, dst, 3, 3, NULL, " (known: a_scale, pd0_us, pdt_us)",
                        err);
    if (rc < 0)
        return rc;
    p->has_width = 1;
    return FES_OK;
}

/* Riener's fitness block {"mu_min", "T_fat_ms", "T_rec_ms"}, all required. */
static int read_riener(json_t *o, fes_params *p, fes_error *err)
{
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'riener' must be an object");
    static const char *const keys[3] = {"mu_min", "T_fat_ms", "T_rec_ms"};
    double *const dst[3] = {&p->riener.mu_min, &p->riener.T_fat_ms, &p->riener.T_rec_ms};
    int rc = read_fixed(o, "riener", keys, dst, 3, 3, NULL,
                        " (known: mu_min, T_fat_ms, T_rec_ms)", err);
    if (rc < 0)
        return rc;
    p->has_riener = 1;
    return FES_OK;
}

/* The params of Veltink's family {"family": "veltink1992", "Ta_ms",
 * "I_th_ma", "I_sat_ma", "Fmax_n"} (all required), with a riener block
 * inside or beside them and a joint block beside them. */
static int read_veltink(json_t *root, json_t *po, fes_params *p, fes_error *err)
{
    static const char *const keys[4] = {"Ta_ms", "I_th_ma", "I_sat_ma", "Fmax_n"};
    static const char *const skip[3] = {"family", "riener", NULL};
    double *const dst[4] = {&p->veltink.Ta_ms, &p->veltink.I_th_ma, &p->veltink.I_sat_ma,
                            &p->veltink.Fmax_n};
    p->family = FES_FAMILY_VELTINK;
    int rc = read_fixed(po, "params", keys, dst, 4, 4, skip,
                        " for the veltink1992 family (known: family, Ta_ms, I_th_ma, I_sat_ma, "
                        "Fmax_n)",
                        err);
    if (rc < 0)
        return rc;
    json_t *rie = json_object_get(po, "riener");
    if (root != po) {
        static const char *const ding_only[] = {"fatigue", "recruitment", "width", "angle"};
        for (size_t i = 0; i < 4; i++)
            if (json_object_get(root, ding_only[i]))
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "'%s' is a block of Ding's family, not of veltink1992",
                                     ding_only[i]);
        json_t *r2 = json_object_get(root, "riener"), *j = json_object_get(root, "joint");
        if (r2 && rie)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "'riener' given both inside and beside 'params'");
        rie = rie ? rie : r2;
        if (j && !json_is_null(j)) {
            if ((rc = fes_joint_from_json(j, &p->joint, err)) < 0)
                return rc;
            p->has_joint = 1;
        }
    }
    if (rie && !json_is_null(rie) && (rc = read_riener(rie, p, err)) < 0)
        return rc;
    return fes_params_validate(p, err);
}

int fes_angle_from_json(const json_t *co, fes_angle *g, fes_error *err)
{
    json_t *o = (json_t *)co; /* jansson iterates through non-const pointers */
    if (!json_is_object(o))
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "'angle' must be an object");
    static const char *const keys[3] = {"a", "b", "theta_ref_deg"};
    double *const dst[3] = {&g->a, &g->b, &g->theta_ref_deg};
    g->theta_ref_deg = 90.0;
    int rc = read_fixed(o, "angle", keys, dst, 3, 2, NULL, " (known: a, b, theta_ref_deg)", err);
    if (rc < 0)
        return rc;
    return fes_angle_validate(g, err);
}

/* Read the params object `po` (and extension blocks found in it or in root). */
static int read_params_object(json_t *root, json_t *po, fes_params *p, fes_error *err)
{
    memset(p, 0, sizeof *p);
    json_t *fam = json_object_get(po, "family");
    if (fam) {
        const char *f = json_is_string(fam) ? json_string_value(fam) : "";
        if (strcmp(f, "veltink1992") == 0)
            return read_veltink(root, po, p, err);
        if (strcmp(f, "ding") != 0)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "params: 'family' must be \"ding\" or \"veltink1992\"");
    }
    int seen[FES_P_COUNT] = {0};
    json_t *fat = NULL, *rec = NULL, *wid = NULL, *ang = NULL, *jnt = NULL;
    const char *key;
    json_t *v;
    json_object_foreach(po, key, v)
    {
        if (strcmp(key, "fatigue") == 0) {
            fat = v;
            continue;
        }
        if (strcmp(key, "recruitment") == 0) {
            rec = v;
            continue;
        }
        if (strcmp(key, "width") == 0) {
            wid = v;
            continue;
        }
        if (strcmp(key, "family") == 0)
            continue;
        if (strcmp(key, "angle") == 0 || strcmp(key, "joint") == 0) {
            *(key[0] == 'a' ? &ang : &jnt) = v;
            continue;
        }
        int i = fes_param_index(key);
        if (i < 0)
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "params: unknown key '%s' (known: A, tau1, tau2, Km, R0, tau_c)",
                                 key);
        if (seen[i])
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "params: '%s' given twice", fes_param_names[i]);
        double x;
        int rc = json_number(v, "params", key, &x, err);
        if (rc < 0)
            return rc;
        fes_params_set(p, i, x);
        seen[i] = 1;
    }
    if (root != po) {
        json_t *w2 = json_object_get(root, "width");
        if (w2 && !json_is_null(w2)) {
            if (wid)
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "'width' given both inside and beside 'params'");
            wid = w2;
        }
    }
    if (wid && json_is_null(wid))
        wid = NULL;
    if (wid && seen[FES_P_A])
        return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                             "params: 'A' and a 'width' block: the width block's a_scale "
                             "takes A's place, give one of them");
    static const int required[] = {FES_P_A, FES_P_TAU1, FES_P_TAU2, FES_P_KM};
    for (size_t k = wid ? 1 : 0; k < sizeof required / sizeof required[0]; k++)
        if (!seen[required[k]])
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0, "params: missing '%s'",
                                 fes_param_names[required[k]]);
    /* the joint and angle blocks sit beside "params" */
    if (root != po) {
        json_t *a2 = json_object_get(root, "angle"), *j2 = json_object_get(root, "joint");
        if ((a2 && ang) || (j2 && jnt))
            return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                 "'%s' given both inside and beside 'params'",
                                 a2 && ang ? "angle" : "joint");
        ang = ang ? ang : a2;
        jnt = jnt ? jnt : j2;
    }
    int rc;
    if (ang && !json_is_null(ang)) {
        if ((rc = fes_angle_from_json(ang, &p->angle, err)) < 0)
            return rc;
        p->has_angle = 1;
    }
    if (jnt && !json_is_null(jnt)) {
        if ((rc = fes_joint_from_json(jnt, &p->joint, err)) < 0)
            return rc;
        p->has_joint = 1;
    }
    if (!seen[FES_P_R0])
        p->R0 = p->Km + fes_params_r0_offset(p);
    if (!seen[FES_P_TAU_C])
        p->tau_c_ms = 20.0;
    if (root != po) {
        json_t *f2 = json_object_get(root, "fatigue"), *r2 = json_object_get(root, "recruitment");
        if (f2 && !json_is_null(f2)) {
            if (fat)
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "'fatigue' given both inside and beside 'params'");
            fat = f2;
        }
        if (r2 && !json_is_null(r2)) {
            if (rec)
                return fes_error_set(err, FES_FAIL(FES_EPARSE), NULL, 0,
                                     "'recruitment' given both inside and beside 'params'");
            rec = r2;
        }
    }
    if (wid && (rc = read_width(wid, p, err)) < 0)
        return rc;
    if (fat && !json_is_null(fat) && (rc = read_fatigue(fat, p, err)) < 0)
        return rc;
    if (rec && !json_is_null(rec) && (rc = read_recruitment(rec, p, err)) < 0)
        return rc;
    return fes_params_validate(p, err);
}

static int params_from_root(json_t *root, const char *name, fes_params *p, fes_error *err)
{
    int rc;
    if (!json_is_object(root)) {
        rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0,
                           "expected a JSON object with a 'params' object");
    } else {
        json_t *po = json_object_get(root, "params");
        if (po && !json_is_object(po))
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0, "'params' must be an object");
        else if (!po && !json_object_get(root, "A"))
            rc = fes_error_set(err, FES_FAIL(FES_EPARSE), name, 0,
                               "no 'params' object (expected {\"params\": {\"A\": ..., "
                               "\"tau1\": ..., \"tau2\": ..., \"Km\": ...}})");
        else
            rc = read_params_object(root, po ? po : root, p, err);
        if (rc < 0 && err && err->source[0] == '\0')
            snprintf(err->source, sizeof err->source, "%s", name);
    }
    return rc;
}

/* The offset a fit with a free offset carries: a number, or absent (null
 * when the fit's offset was not finite). */
static void read_offset(const json_t *root, fes_model_file *m)
{
    json_t *o = json_object_get(root, "offset_n");
    m->has_offset = json_is_number(o);
    m->offset_n = m->has_offset ? json_number_value(o) : 0.0;
}

int fes_model_from_json(const json_t *root, const char *name, fes_model_file *m,
                        fes_error *err)
{
    memset(m, 0, sizeof *m);
    /* jansson iterates objects through non-const pointers but does not
     * change them. */
    int rc = params_from_root((json_t *)root, name, &m->params, err);
    if (rc < 0)
        return rc;
    read_offset(root, m);
    return FES_OK;
}

int fes_model_read_text(const char *text, const char *name, fes_model_file *m,
                        fes_error *err)
{
    fes_error_clear(err);
    json_t *root;
    int rc = fes_json_parse(text, name, &root, err);
    if (rc < 0)
        return rc;
    rc = fes_model_from_json(root, name, m, err);
    json_decref(root);
    return rc;
}

int fes_model_read_file(const char *path, fes_model_file *m, fes_error *err)
{
    fes_error_clear(err);
    json_t *root;
    int rc = fes_json_load_file(path, &root, err);
    if (rc < 0)
        return rc;
    rc = fes_model_from_json(root, path, m, err);
    json_decref(root);
    return rc;
}

int fes_model_resolve(const char *model, fes_model_file *m, fes_error *err)
{
    fes_error_clear(err);
    memset(m, 0, sizeof *m);
    if (!model || !*model)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "empty model name");
    if (fes_params_preset(model, &m->params) == FES_OK)
        return FES_OK;
    if (access(model, F_OK) != 0 && !strchr(model, '/') && !strchr(model, '.')) {
        char names[200] = "";
        for (size_t i = 0; fes_preset_names[i]; i++) {
            size_t u = strlen(names);
            snprintf(names + u, sizeof names - u, "%s%s", i ? ", " : "", fes_preset_names[i]);
        }
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "'%.200s%s' is neither a preset (%s) nor a file", model,
                             strlen(model) > 200 ? "..." : "", names);
    }
    return fes_model_read_file(model, m, err);
}

json_t *fes_params_to_json(const fes_params *p)
{
    fes_io_init();
    if (p->family == FES_FAMILY_VELTINK)
        return json_pack("{s:s,s:f,s:f,s:f,s:f}", "family", "veltink1992", "Ta_ms",
                         p->veltink.Ta_ms, "I_th_ma", p->veltink.I_th_ma, "I_sat_ma",
                         p->veltink.I_sat_ma, "Fmax_n", p->veltink.Fmax_n);
    json_t *o = json_object();
    if (!o)
        return NULL;
    for (int i = p->has_width ? 1 : 0; i < FES_P_COUNT; i++) {
        if (json_object_set_new(o, fes_param_names[i], json_real(fes_params_get(p, i))) < 0) {
            json_decref(o);
            return NULL;
        }
    }
    return o;
}

int fes_params_extensions_to_json(const fes_params *p, json_t *root)
{
    if (p->has_fatigue) {
        json_t *f = json_pack("{s:f,s:f,s:f,s:f,s:b}", "alpha_A", p->fatigue.alpha_A, "alpha_tau1",
                              p->fatigue.alpha_tau1, "alpha_Km", p->fatigue.alpha_Km, "tau_fat",
                              p->fatigue.tau_fat_ms, "r0_follows_km", p->fatigue.r0_follows_km);
        if (!f || json_object_set_new(root, "fatigue", f) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    if (p->has_recruitment) {
        json_t *r = json_pack("{s:f,s:f,s:f,s:f}", "ar", p->recruitment.ar, "bs",
                              p->recruitment.bs_per_ma, "Is", p->recruitment.Is_ma, "cr",
                              p->recruitment.cr);
        if (!r || json_object_set_new(root, "recruitment", r) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    if (p->has_width) {
        json_t *w = json_pack("{s:f,s:f,s:f}", "a_scale", p->A, "pd0_us", p->width.pd0_us,
                              "pdt_us", p->width.pdt_us);
        if (!w || json_object_set_new(root, "width", w) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    if (p->has_riener) {
        json_t *r = json_pack("{s:f,s:f,s:f}", "mu_min", p->riener.mu_min, "T_fat_ms",
                              p->riener.T_fat_ms, "T_rec_ms", p->riener.T_rec_ms);
        if (!r || json_object_set_new(root, "riener", r) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    if (p->has_angle) {
        json_t *g = fes_angle_to_json(&p->angle);
        if (!g || json_object_set_new(root, "angle", g) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    if (p->has_joint) {
        json_t *j = fes_joint_to_json(&p->joint);
        if (!j || json_object_set_new(root, "joint", j) < 0)
            return FES_FAIL(FES_ENOMEM);
    }
    return FES_OK;
}

int fes_model_to_json(const fes_params *p, json_t *root)
{
    json_t *po = fes_params_to_json(p);
    if (!po || json_object_set_new(root, "params", po) < 0)
        return FES_FAIL(FES_ENOMEM);
    return fes_params_extensions_to_json(p, root);
}

json_t *fes_model_json(const fes_params *p)
{
    fes_io_init();
    json_t *root = json_object();
    if (root && fes_model_to_json(p, root) < 0) {
        json_decref(root);
        root = NULL;
    }
    return root;
}

json_t *fes_model_params_json(const fes_params *p)
{
    json_t *o = fes_params_to_json(p);
    if (o && fes_params_extensions_to_json(p, o) < 0) {
        json_decref(o);
        o = NULL;
    }
    return o;
}

/* ---- gain files ---- */

int fes_gains_from_json(const json_t *root, const char *name, fes_pid_gains *g,
                        fes_error *err)
{
    static const char *const names[3] = {"Kp", "Ki", "Kd"};
    double v[3];
    for (int i = 0; i < 3; i++) {
        json_t *x = json_is_object(root) ? json_object_get(root, names[i]) : NULL;
        if (!json_is_number(x))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), name, 0,
                                 "'%s' %s: a gain file needs numbers Kp, Ki and Kd", names[i],
                                 x ? "is not a number" : "is missing");
        v[i] = json_number_value(x);
    }
    fes_pid_gains t = {v[0], v[1], v[2]};
    int rc = fes_gains_check(&t, name, err);
    if (rc == FES_OK)
        *g = t;
    return rc;
}

int fes_gains_check(const fes_pid_gains *g, const char *name, fes_error *err)
{
    static const char *const names[3] = {"Kp", "Ki", "Kd"};
    const double v[3] = {g->Kp, g->Ki, g->Kd};
    for (int i = 0; i < 3; i++)
        if (!(isfinite(v[i]) && v[i] >= 0))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), name, 0,
                                 "%s = %g must be finite and >= 0", names[i], v[i]);
    return FES_OK;
}

int fes_gains_read_file(const char *path, fes_pid_gains *g, fes_error *err)
{
    fes_error_clear(err);
    json_t *root;
    int rc = fes_json_load_file(path, &root, err);
    if (rc < 0)
        return rc;
    rc = fes_gains_from_json(root, path, g, err);
    json_decref(root);
    return rc;
}

json_t *fes_gains_json(const fes_pid_gains *g)
{
    fes_io_init();
    return json_pack("{s:f,s:f,s:f}", "Kp", g->Kp, "Ki", g->Ki, "Kd", g->Kd);
}

/* ---- the names used before the model file had a module of its own ---- */

int fes_params_from_json_text(const char *text, const char *name, fes_params *p, fes_error *err)
{
    fes_model_file m;
    int rc = fes_model_read_text(text, name, &m, err);
    if (rc >= 0)
        *p = m.params;
    return rc;
}

int fes_params_from_json_file(const char *path, fes_params *p, fes_error *err)
{
    fes_model_file m;
    int rc = fes_model_read_file(path, &m, err);
    if (rc >= 0)
        *p = m.params;
    return rc;
}

int fes_model_load(const char *model, fes_params *p, fes_error *err)
{
    fes_model_file m;
    int rc = fes_model_resolve(model, &m, err);
    if (rc >= 0)
        *p = m.params;
    return rc;
}
