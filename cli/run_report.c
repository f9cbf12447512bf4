/*
 * run_report.c - what `fes run` writes when its session is over: the run
 * log, the timing percentiles and the JSON summary (cli/run.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/control.h"
#include "fes/nmpc.h"
#include "knee.h"
#include "run.h"

void run_write_rows(const run *x, FILE *f)
{
    int64_t t0 = fes_session_t0_ns(&x->s);
    /* the angle loop: the angle in the force's place, as fes control's pulses */
    fputs(x->angle ? "k,t_ms,theta_deg,error_deg" : "k,t_ms,force_n,error_n", f);
    fputs(",alpha,current_ma,voltage_v,sample_seq,sample_t_ms,age_ms,"
          "deadline_ms,sent_ms,jitter_us,latency_us,unix_ms,event,width_us",
          f);
    fputs(x->stim ? ",device_status" : "", f);
    fputs(x->nmpc ? ",decision_us,fallback\n" : "\n", f);
    for (size_t i = 0; i < x->nrows; i++) {
        const row *r = &x->rows[i];
        const fes_session_cmd *c = &r->c;
        const fes_session_sample *s = &c->sample;
        fprintf(f, "%zu,", c->k);
        rt_put_num(f, c->t_ms, ",");
        rt_put_num(f, x->angle ? c->theta_deg : c->force_n, ",");
        rt_put_num(f, x->angle ? c->error_deg : c->error_n, ",");
        rt_put_num(f, c->alpha, ",");
        rt_put_num(f, c->current_ma, ",");
        rt_put_num(f, c->voltage_v, ",");
        if (s->have) {
            fprintf(f, "%llu,", (unsigned long long)s->seq);
            rt_put_num(f, s->t_ms, ",");
        } else {
            fputs(",,", f);
        }
        rt_put_num(f, r->zero || !s->have ? CLI_NAN : c->t_ms - s->t_ms, ",");
        rt_put_num(f, r->zero ? CLI_NAN : (double)(c->deadline_ns - t0) * 1e-6, ",");
        rt_put_num(f, (double)(r->sent_ns - t0) * 1e-6, ",");
        rt_put_num(f, r->zero ? CLI_NAN : (double)(r->sent_ns - c->deadline_ns) * 1e-3, ",");
        rt_put_num(f, r->zero ? CLI_NAN : (double)(r->sent_ns - s->recv_ns) * 1e-3, ",");
        fprintf(f, "%.3f,%s,", r->unix_ms, r->zero ? "zero" : "pulse");
        rt_put_num(f, r->width_us, x->stim || x->nmpc ? "," : "\n");
        if (x->stim)
            fprintf(f, "%s%s", r->status, x->nmpc ? "," : "\n");
        if (x->nmpc) {
            rt_put_num(f, r->zero ? CLI_NAN : c->decision_us, ",");
            fprintf(f, "%s\n", r->zero ? "" : fes_session_fallback_name(c->fallback));
        }
    }
}

/* Latency and jitter of the pulses [us], as percentiles. */
void run_timing(const run *x, rt_pct *lat, rt_pct *jit)
{
    size_t n = 0;
    double *a = malloc((x->nrows + 1) * sizeof(double));
    double *b = malloc((x->nrows + 1) * sizeof(double));
    if (a && b)
        for (size_t i = 0; i < x->nrows; i++)
            if (!x->rows[i].zero) {
                a[n] = (double)(x->rows[i].sent_ns - x->rows[i].c.sample.recv_ns) * 1e-3;
                b[n] = (double)(x->rows[i].sent_ns - x->rows[i].c.deadline_ns) * 1e-3;
                n++;
            }
    *lat = rt_percentiles(a, n);
    *jit = rt_percentiles(b, n);
    free(a);
    free(b);
}

void *run_summary_json(const run *x, const rt_pct *lat, const rt_pct *jit, double rate,
                          double plant_i_max, const char *ref_arg, size_t planned)
{
    const cli_loop *l = x->l;
    fes_session_stats st;
    fes_session_get_stats(&x->s, &st);
    fes_session_end end = fes_session_get_end(&x->s);
    const char *kind = fes_session_end_name(end);
    int ok = end == FES_SESSION_END_COMPLETE;
    json_t *fault = ok ? json_null()
                       : json_pack("{s:s,s:s,s:I,s:f}", "kind", kind, "message",
                                   fes_session_message(&x->s), "pulses_sent",
                                   (json_int_t)st.pulses_sent, "t_ms",
                                   fes_session_stop_t_ms(&x->s));
    json_t *t =
        json_pack("{s:o,s:o,s:f,s:o,s:f,s:f}", "latency_us", rt_pct_json(lat), "jitter_us",
                  rt_pct_json(jit), "guard_ms", x->guard_ms, "hold_ms", cli_num(x->hold_ms),
                  "watchdog_ms", x->watchdog_ms, "speed", x->speed);
    json_t *s = json_pack("{s:I,s:I,s:I,s:I,s:o}", "received", (json_int_t)st.received,
                          "duplicates", (json_int_t)st.duplicates, "out_of_order",
                          (json_int_t)st.out_of_order, "stale_pulses",
                          (json_int_t)st.stale_pulses, "max_age_ms",
                          cli_num(st.pulses_sent ? st.max_age_ms : CLI_NAN));
    json_t *r =
        json_pack("{s:s,s:o,s:I,s:I,s:o,s:o,s:{s:o,s:o,s:s},s:I,s:f,s:f,s:f}", "end",
                  ok ? "complete" : kind, "fault", fault, "pulses_planned", (json_int_t)planned,
                  "pulses_sent", (json_int_t)st.pulses_sent, "timing", t, "samples",
                  s, "plant", "rate_hz", cli_num(rate), "i_max_ma", cli_num(plant_i_max),
                  "link", x->link->where, "refused", (json_int_t)x->link->refused, "Kp",
                  l->ctl.gains.Kp, "Ki", l->ctl.gains.Ki, "Kd", l->ctl.gains.Kd);
    if (!r)
        return NULL;
    if (x->stim) {
        const fes_stim_driver *d = &x->stim->drv;
        json_object_set_new(
            r, "stimulator",
            json_pack("{s:s,s:s,s:I,s:s,s:s,s:I,s:I,s:b}", "protocol",
                      x->stim->proto == FES_STIM_SM2 ? "sm2" : "sm4", "path", x->stim->path,
                      "channel", (json_int_t)d->channel, "status", d->status, "reason", d->reason,
                      "frames_out", (json_int_t)d->frames_out, "pulses_out",
                      (json_int_t)d->pulses_out, "stop_acknowledged", d->stop_acked));
    }
    if (x->sensor) {
        /* the load cell: what it sent and how its readings became force */
        const run_sensor *sn = x->sensor;
        json_object_set_new(
            r, "sensor",
            json_pack("{s:s,s:I,s:f,s:f,s:o,s:I,s:f,s:I,s:I}", "path", sn->sl.path, "baud",
                      (json_int_t)sn->sl.baud, "scale_n_per_unit", sn->scale, "offset_units",
                      sn->offset, "tare_ms", cli_num(sn->tare_ms > 0 ? sn->tare_ms : CLI_NAN),
                      "tare_readings", (json_int_t)sn->tare_n, "delay_ms",
                      sn->sl.p.delay_ms, "readings", (json_int_t)sn->sl.p.readings,
                      "bad_lines", (json_int_t)sn->sl.p.bad_lines));
    }
    json_t *set = cli_loop_json(l);
    json_object_set_new(set, "ref", json_string(ref_arg));
    json_object_set_new(set, "volts_per_ma", cli_num(x->volts_per_ma));
    json_object_set_new(set, "pulse_width_us", json_real(x->width_us));
    /* did each pulse's width go over the link (protocol's width extension)? */
    json_object_set_new(set, "widths_sent", json_boolean(x->line_widths));
    cli_nmpc_json(set, &l->ctl);
    if (x->nmpc && !x->has_gains) /* no fallback PID: no gains */
        for (const char *const *k = (const char *const[]){"Kp", "Ki", "Kd", NULL}; *k; k++)
            json_object_set_new(r, *k, json_null());
    json_object_set_new(set, "decision_budget_us", x->nmpc ? json_real(x->budget_us) : json_null());
    json_object_set_new(r, "fallbacks", json_integer((json_int_t)st.fallbacks));
    {
        double *v = malloc((x->nrows + 1) * sizeof(double));
        size_t n = 0;
        for (size_t i = 0; v && i < x->nrows; i++)
            if (!x->rows[i].zero)
                v[n++] = x->rows[i].c.decision_us;
        json_object_set_new(r, "decision_us",
                            v ? cli_decision_json(v, n) : json_null());
        free(v);
    }
    json_object_set_new(set, "ref_angle", json_boolean(x->angle));
    json_object_set_new(set, "angle_min_deg",
                        x->angle ? json_real(l->ctl.angle_min_deg) : json_null());
    {
        /* the tracking on the samples received: N, or with the angle deg */
        fes_session_tracking tr;
        fes_session_get_tracking(&x->s, &tr);
        json_t *m = json_pack("{s:I,s:o,s:o,s:o}", "samples", (json_int_t)tr.n, "mse",
                              cli_num(tr.mse), "rmse", cli_num(tr.rmse), "iae", cli_num(tr.iae));
        if (m && x->angle) {
            fes_angle_result_json(m);
            json_object_set_new(s, "angles", json_integer((json_int_t)st.angles));
            json_object_set_new(s, "angle_duplicates",
                                json_integer((json_int_t)st.angle_duplicates));
            json_object_set_new(s, "angle_out_of_order",
                                json_integer((json_int_t)st.angle_out_of_order));
        }
        json_object_set_new(r, "metrics", m);
    }
    json_object_set_new(r, "settings", set);
    json_object_set_new(r, "model", cli_loop_model_json(l));
    json_object_set_new(r, "provenance", cli_loop_provenance(l, l->noise_seed));
    return r;
}

/* The NMPC's model plays what went out (a fallback's current, or zero). */
