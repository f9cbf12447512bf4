/*
 * record.c - the plan of a lab session (fes/record.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes/record.h"

#include <math.h>

#include "fes_internal.h"

void fes_record_opts_default(fes_record_opts *o)
{
    o->i_ident_ma = 50.0;
    o->pulse_width_us = 500.0;
    o->pre_ms = 500.0;
    o->post_ms = 1000.0;
    o->rest_ms = 2000.0;
}

int fes_record_opts_check(const fes_record_opts *o, fes_error *err)
{
    const struct {
        const char *name;
        double v;
        int positive;
    } f[] = {{"i_ident_ma", o->i_ident_ma, 1},
             {"pulse_width_us", o->pulse_width_us, 1},
             {"pre_ms", o->pre_ms, 0},
             {"post_ms", o->post_ms, 0},
             {"rest_ms", o->rest_ms, 0}};
    for (size_t i = 0; i < sizeof f / sizeof f[0]; i++)
        if (!isfinite(f[i].v) || f[i].v < 0 || (f[i].positive && f[i].v == 0))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "%s %g: must be finite and %s",
                                 f[i].name, f[i].v, f[i].positive ? "> 0" : ">= 0");
    return FES_OK;
}

void fes_record_ask(const fes_train *tr, size_t i, const fes_record_opts *o, double *current_ma,
                    double *width_us)
{
    double c = tr->current_ma ? tr->current_ma[i] : FES_NAN;
    *current_ma = isnan(c) ? tr->alpha[i] * o->i_ident_ma : c;
    double w = fes_train_pulse_width(tr, i);
    *width_us = isnan(w) ? o->pulse_width_us : w;
}

int fes_record_check(const fes_train *const *trains, size_t n, const fes_record_opts *o,
                     const fes_stim_limits *lim, fes_stim_proto proto, unsigned channel,
                     fes_error *err)
{
    int rc = fes_record_opts_check(o, err);
    if (rc < 0)
        return rc;
    for (size_t k = 0; k < n; k++) {
        const fes_train *tr = trains[k];
        double prev = FES_NAN;
        for (size_t i = 0; i < tr->n; i++) {
            double c, w;
            fes_record_ask(tr, i, o, &c, &w);
            fes_stim_pulse p;
            fes_error sub;
            fes_error_clear(&sub);
            rc = fes_stim_check(lim, proto, channel, c, w, tr->t_ms[i], prev, &p, &sub);
            if (rc < 0)
                return fes_error_set(err, rc, NULL, 0,
                                     "train %zu, pulse %zu (at %.9g ms): %s: the stimulator "
                                     "cannot play it",
                                     k + 1, i + 1, tr->t_ms[i], sub.msg);
            prev = tr->t_ms[i];
        }
    }
    return FES_OK;
}

double fes_record_length_ms(const fes_train *tr, const fes_record_opts *o)
{
    return o->pre_ms + tr->end_ms + o->post_ms;
}

int fes_record_split(size_t n, size_t fit, size_t *n_ident, fes_error *err)
{
    if (fit > n)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "--fit %zu: only %zu recordings", fit, n);
    *n_ident = fit ? fit : n > 1 ? n - 1 : n;
    return FES_OK;
}

void fes_record_alpha_of_currents(fes_train *tr, double i_ident_ma)
{
    if (!tr->current_ma || !(i_ident_ma > 0) || !isfinite(i_ident_ma))
        return;
    for (size_t i = 0; i < tr->n; i++)
        if (!isnan(tr->current_ma[i])) {
            tr->alpha[i] = tr->current_ma[i] / i_ident_ma;
            tr->current_ma[i] = FES_NAN;
        }
}
