/*
 * design_given.c - `fes design --given DIR`: the recordings a lab already
 * made (DIR/manifest.json, the manifest fes paper and fes record use),
 * fitted with the library's fes_fit, and their information at that fit,
 * which the design adds to every candidate.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "design_given.h"
#include "fes/identify.h"
#include "fes/io.h"
#include "fes/json.h"

typedef struct loader {
    const char *dir;
    double i_ident_ma;
} loader;

/* A pulse file named in the manifest, relative to DIR; its currents read
 * as alpha = current / i_ident (the design's model has no recruitment). */
static int load_pulses(const char *path, fes_train *dst, void *ctx, fes_error *err)
{
    const loader *L = ctx;
    char full[8300];
    if (path[0] == '/')
        snprintf(full, sizeof full, "%s", path);
    else
        snprintf(full, sizeof full, "%s/%s", L->dir, path);
    fes_train *raw = fes_train_alloc();
    if (!raw)
        return fes_error_set(err, FES_ENOMEM, NULL, 0, "out of memory");
    int rc = fes_pulses_read(full, raw, NULL, err);
    for (size_t i = 0; rc >= 0 && i < raw->n; i++) {
        double a = raw->alpha[i];
        if (raw->current_ma && !isnan(raw->current_ma[i]))
            a = raw->current_ma[i] / L->i_ident_ma;
        rc = fes_train_add_pulse_w(dst, raw->t_ms[i], a, NAN, fes_train_pulse_width(raw, i),
                                   err);
    }
    if (rc >= 0 && raw->end_ms > dst->end_ms)
        rc = fes_train_set_end(dst, raw->end_ms, err);
    fes_train_free(raw);
    return rc;
}

static int bad(const char *cmd, const char *dir, const char *what)
{
    cli_msg(cmd, "--given %s: manifest.json: %s", dir, what);
    return FES_EXIT_USAGE;
}

int design_given_load(const char *cmd, const char *dir, design_given *g)
{
    memset(g, 0, sizeof *g);
    char path[8300];
    snprintf(path, sizeof path, "%s/manifest.json", dir);
    json_t *root = NULL;
    fes_error err;
    fes_error_clear(&err);
    if (fes_json_load_file(path, &root, &err) < 0) {
        cli_msg(cmd, "--given %s: %s: %s", dir, err.source[0] ? err.source : path, err.msg);
        return FES_EXIT_USAGE;
    }
    int rc = FES_EXIT_USAGE;
    loader L = {dir, 50.0};
    json_t *ii = json_object_get(root, "i_ident_ma");
    if (ii && !(json_is_number(ii) && json_number_value(ii) > 0)) {
        rc = bad(cmd, dir, "\"i_ident_ma\" must be a number > 0");
        goto out;
    }
    if (ii)
        L.i_ident_ma = json_number_value(ii);
    json_t *list = json_object_get(root, "identification");
    if (!json_is_array(list) || json_array_size(list) == 0) {
        rc = bad(cmd, dir, "\"identification\" must be a non-empty list of recordings");
        goto out;
    }
    if (json_array_size(list) > DESIGN_GIVEN_MAX) {
        rc = bad(cmd, dir, "more than 64 identification recordings");
        goto out;
    }
    size_t i;
    json_t *e;
    json_array_foreach(list, i, e)
    {
        const char *data = json_string_value(json_object_get(e, "data"));
        const char *spec = json_string_value(json_object_get(e, "train"));
        if (!data || !spec) {
            cli_msg(cmd, "--given %s: manifest.json: identification[%zu] needs \"data\" and "
                         "\"train\" strings",
                    dir, i);
            goto out;
        }
        char dpath[8300];
        if (data[0] == '/')
            snprintf(dpath, sizeof dpath, "%s", data);
        else
            snprintf(dpath, sizeof dpath, "%s/%s", dir, data);
        fes_series_options so;
        fes_series_options_init(&so);
        if (fes_series_read(dpath, &so, &g->data[i], &err) < 0) {
            cli_error(cmd, &err);
            goto out;
        }
        g->n = i + 1;
        if (!(g->train[i] = fes_train_alloc())) {
            cli_msg(cmd, "out of memory");
            rc = FES_EXIT_FAIL;
            goto out;
        }
        if (fes_train_parse(g->train[i], spec, load_pulses, &L, &err) < 0) {
            if (err.source[0])
                cli_error(cmd, &err);
            else
                cli_msg(cmd, "--given %s: manifest.json: identification[%zu].train '%s': %s",
                        dir, i, spec, err.msg);
            goto out;
        }
    }
    rc = 0;
out:
    json_decref(root);
    return rc;
}

int design_given_fit(const char *cmd, design_given *g, const fes_params *base, const int *which,
                     size_t n, int r0_tie, fes_params *fitted)
{
    fes_ident *id = fes_ident_alloc();
    fes_error err;
    fes_error_clear(&err);
    int rc = FES_EXIT_USAGE;
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    if (!id) {
        cli_msg(cmd, "out of memory");
        return FES_EXIT_FAIL;
    }
    fes_ident_set_r0_tie(id, r0_tie);
    for (size_t i = 0; i < g->n; i++)
        if (fes_ident_add_record(id, g->data[i]->name, g->train[i], g->data[i]->t_ms,
                                 g->data[i]->force_n, g->data[i]->n, &err) < 0) {
            cli_error(cmd, &err);
            goto out;
        }
    if (fes_ident_set_model(id, base, &err) < 0 || fes_ident_set_free(id, which, n, &err) < 0) {
        cli_msg(cmd, "--given: %s", err.msg);
        goto out;
    }
    fes_fit_options o;
    fes_fit_options_init(&o);
    if ((rc = fes_fit(id, &o, &res, &err)) < 0) {
        cli_msg(cmd, "--given: the fit failed: %s", err.msg);
        rc = cli_exit_code(rc);
        goto out;
    }
    *fitted = res.params;
    g->rms_n = sqrt(res.G);
    rc = 0;
out:
    fes_fit_result_release(&res);
    fes_ident_free(id);
    return rc;
}

int design_given_info(const char *cmd, const design_given *g, const fes_fim_setup *s, double *M)
{
    fes_error err;
    fes_error_clear(&err);
    for (size_t i = 0; i < g->n; i++) {
        const fes_series *d = g->data[i];
        double *work = malloc(d->n * (s->nfree + 1) * sizeof *work);
        if (!work) {
            cli_msg(cmd, "out of memory");
            return FES_EXIT_FAIL;
        }
        int rc = fes_fim_add(s, g->train[i], d->t_ms, d->n, work, M, NULL, &err);
        free(work);
        if (rc < 0) {
            cli_msg(cmd, "--given: %s: %s", d->name, err.msg);
            return cli_exit_code(rc);
        }
    }
    return 0;
}

void design_given_release(design_given *g)
{
    for (size_t i = 0; i < g->n; i++) {
        fes_series_free(g->data[i]);
        fes_train_free(g->train[i]);
    }
    g->n = 0;
}
