/*
 * record_out.c - what `fes record` writes: each recording's force and
 * pulse files, whole when its train is over, and the manifest after every
 * train (docs/rig.md), read by `fes paper --data DIR` as it stands.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <string.h>

#include <jansson.h>

#include "cli.h"
#include "fes/io.h"
#include "loop.h"
#include "record.h"

int record_join(char *buf, size_t n, const char *dir, const char *name)
{
    return snprintf(buf, n, "%s/%s", dir, name) < (int)n ? 0 : -1;
}

int record_put_file(recorder *r, const char *name, int pulses, fes_error *err)
{
    char path[4200];
    if (record_join(path, sizeof path, r->out, name) < 0)
        return fes_error_set(err, FES_EIO, name, 0, "path too long");
    fes_ofile of;
    int rc = fes_ofile_open(&of, path, err);
    if (rc < 0)
        return rc;
    const rec_data *d = &r->d;
    if (pulses) {
        fputs("t_ms,current_ma,width_us,sent_ms\n", of.fp);
        for (size_t i = 0; i < d->np; i++) {
            cli_put_exact(of.fp, d->p_t[i], ",");
            cli_put_exact(of.fp, d->p_ma[i], ",");
            cli_put_exact(of.fp, d->p_us[i], ",");
            cli_put_exact(of.fp, d->p_sent[i], "\n");
        }
    } else {
        fputs("t_ms,force_n\n", of.fp);
        for (size_t i = 0; i < d->n; i++) {
            cli_put_exact(of.fp, d->t_ms[i], ",");
            cli_put_exact(of.fp, (d->reading[i] - r->offset) * r->scale, "\n");
        }
    }
    return fes_ofile_commit(&of, err);
}

static json_t *entry(const recorder *r, size_t k, int partial)
{
    char data[64], train[64];
    snprintf(data, sizeof data, "rec%02zu_force%s.csv", k + 1, partial ? ".partial" : "");
    snprintf(train, sizeof train, "file:rec%02zu_pulses%s.csv", k + 1, partial ? ".partial" : "");
    return json_pack("{s:s,s:s,s:s}", "data", data, "train", train, "label",
                     r->label[k] ? r->label[k] : r->spec[k]);
}

int record_put_manifest(recorder *r, fes_error *err)
{
    size_t n_ident = 0;
    fes_error e2;
    if (fes_record_split(r->n, r->fit, &n_ident, &e2) < 0)
        n_ident = r->n;
    json_t *id = json_array(), *val = json_array();
    for (size_t j = 0; j < r->n_done; j++)
        json_array_append_new(r->done[j] < n_ident ? id : val, entry(r, r->done[j], 0));
    json_t *sensor = json_pack("{s:s,s:f,s:f,s:f,s:I}", "sensor", r->sensor_arg, "scale_n_per_unit",
                               r->scale, "offset_units", r->offset, "delay_ms", r->sdelay_ms,
                               "sensor_bad_lines", (json_int_t)r->sl.p.bad_lines);
    json_t *prov = cli_provenance();
    json_object_set_new(prov, "stimulator", json_string(r->stim_arg));
    json_object_set_new(prov, "sensor", sensor);
    json_t *m = json_pack("{s:s,s:f,s:f,s:o,s:o,s:o}", "description",
                          r->description ? r->description : "recorded with fes record",
                          "i_ident_ma", r->o.i_ident_ma, "i_max_ma", r->i_max_ma,
                          "identification", id, "validation", val, "provenance", prov);
    if (r->period_ms > 0)
        json_object_set_new(m, "period_ms", json_real(r->period_ms));
    if (r->n_refs) {
        json_t *refs = json_array();
        for (size_t i = 0; i < r->n_refs; i++)
            json_array_append_new(refs, json_string(r->refs[i]));
        json_object_set_new(m, "refs", refs);
    }
    if (r->have_incomplete) {
        json_t *e = entry(r, r->incomplete, 1);
        json_object_set_new(e, "reason", json_string(r->reason));
        json_object_set_new(m, "incomplete", json_pack("[o]", e));
    }
    char path[4200];
    int rc = FES_EIO;
    fes_ofile of;
    if (record_join(path, sizeof path, r->out, "manifest.json") < 0)
        fes_error_set(err, FES_EIO, "manifest.json", 0, "path too long");
    else if ((rc = fes_ofile_open(&of, path, err)) == 0) {
        rc = cli_json_put(&of, m) < 0 ? fes_error_set(err, FES_EIO, path, 0, "cannot write")
                                      : fes_ofile_commit(&of, err);
        if (rc < 0)
            fes_ofile_abort(&of);
    }
    json_decref(m);
    return rc;
}

