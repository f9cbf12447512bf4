/*
 * sim_run.c - the fes_run iterator: a train (or a lazy train through its
 * cursor) played sample by sample on a uniform grid, for fes simulate and
 * the Python module (see fes/sim.h; the hot loops are in sim_kernel.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "sim_kernel.h"

/* play_to for a lazy train: the same pulses, from the cursor. */
HOT void play_lazy(kern *k, const kconst *kc, fes_train_cursor *c, const fes_params *p, double t,
                   int fat)
{
    while (c->t_ms <= t) {
        kadvance(k, kc, c->t_ms, fat);
        double scale = !isnan(c->current_ma) && p->has_recruitment
                           ? fes_recruit_lambda(&p->recruitment, c->current_ma)
                           : c->alpha;
        kpulse(k, kc, scale, c->width_us);
        fes_train_cursor_next(c);
    }
    kadvance(k, kc, t, fat);
}

/* The samples of a run ending at tr_end_ms (or until_ms), after the train's check. */
static int run_grid(fes_run *r, double tr_end_ms, double sample_ms, double until_ms,
                    fes_error *err)
{
    if (!(isfinite(sample_ms) && sample_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "sample interval %.9g ms: must be finite and > 0", sample_ms);
    double end = tr_end_ms;
    if (!isnan(until_ms)) {
        if (!(isfinite(until_ms) && until_ms >= 0 && until_ms <= FES_TRAIN_MAX_MS))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "end time %.9g ms: must be finite, >= 0 and <= %.0f", until_ms,
                                 FES_TRAIN_MAX_MS);
        end = until_ms;
    }
    double q = floor(end / sample_ms * (1.0 + 1e-9) + 1e-9);
    if (q + 1.0 > (double)FES_RUN_MAX_SAMPLES)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "%.0f samples of %.9g ms up to %.9g ms: the limit is %u rows",
                             q + 1.0, sample_ms, end, FES_RUN_MAX_SAMPLES);
    r->sample_ms = sample_ms;
    r->n = (size_t)q + 1;
    return FES_OK;
}

int fes_run_init(fes_run *r, const fes_params *p, const fes_train *tr, double dt_max_ms,
                 double sample_ms, double until_ms, fes_error *err)
{
    memset(r, 0, sizeof *r);
    int rc = fes_sim_init(&r->sim, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_train(p, tr, err)) < 0)
        return rc;
    if ((rc = run_grid(r, tr->end_ms, sample_ms, until_ms, err)) < 0)
        return rc;
    r->train = tr;
    return FES_OK;
}

int fes_run_init_lazy(fes_run *r, const fes_params *p, const fes_train_lazy *lz,
                      double dt_max_ms, double sample_ms, double until_ms, fes_error *err)
{
    memset(r, 0, sizeof *r);
    int rc = fes_sim_init(&r->sim, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_lazy(p, lz, err)) < 0)
        return rc;
    if ((rc = run_grid(r, fes_train_lazy_end(lz), sample_ms, until_ms, err)) < 0)
        return rc;
    r->lazy = lz;
    fes_train_cursor_init(&r->cursor, lz);
    return FES_OK;
}

int fes_run_next(fes_run *r, fes_sample *out)
{
    if (r->k >= r->n)
        return FES_OK;
    fes_sim *s = &r->sim;
    double t = (double)r->k * r->sample_ms;
    kconst kc;
    kern k;
    kconst_load(&kc, s);
    kern_load(&k, s);
    if (r->lazy) {
        if (s->p.has_fatigue)
            play_lazy(&k, &kc, &r->cursor, &s->p, t, 1);
        else
            play_lazy(&k, &kc, &r->cursor, &s->p, t, 0);
    } else if (s->p.has_fatigue) {
        play_to(&k, &kc, r->train, &s->p, &r->next, t, 1);
    } else {
        play_to(&k, &kc, r->train, &s->p, &r->next, t, 0);
    }
    kern_store(&k, s);
    if (!kern_finite(&k, kc.itc))
        return FES_FAIL(FES_ERANGE);
    out->t_ms = t;
    out->cn = s->cn;
    out->force_n = s->F;
    out->stim = fes_sim_stim(s);
    out->A = s->A;
    out->tau1_ms = s->tau1_ms;
    out->Km = s->Km;
    r->k++;
    return FES_CONTINUE;
}
