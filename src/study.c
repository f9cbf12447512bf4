/*
 * study.c - the hold test, strategies held under fatigue, the robustness
 * cases and long sessions burst by burst (see fes/study.h).
 *
 * Everything here sequences fes_control and fes_run: the study has the
 * simulator's accuracy and the controller's guarantees, and a strategy is
 * measured by the code that measures every other.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/study.h"
#include "fes/tune.h"
#include "fes_internal.h"

/* ====================================================================== */
/* The hold test                                                          */
/* ====================================================================== */

void fes_hold_options_init(fes_hold_options *o)
{
    o->target_n = 0.0;
    o->band = FES_HOLD_BAND_DEFAULT;
    o->window_ms = FES_HOLD_WINDOW_MS_DEFAULT;
    o->grid_ms = FES_CONTROL_GRID_MS;
}

/* A window longer than this many samples is surely a units mistake. */
#define HOLD_MAX_WINDOW 100000000.0

size_t fes_hold_window_len(const fes_hold_options *o)
{
    if (!(isfinite(o->grid_ms) && o->grid_ms > 0 && isfinite(o->window_ms) &&
          o->window_ms >= o->grid_ms))
        return 0;
    double w = floor(o->window_ms / o->grid_ms + 0.5);
    if (!(w <= HOLD_MAX_WINDOW))
        return 0;
    return w < 1 ? 1 : (size_t)w;
}

int fes_hold_init(fes_hold *h, const fes_hold_options *o, double *ring, size_t len,
                  fes_error *err)
{
    if (!(isfinite(o->target_n) && o->target_n > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "target %.9g N: must be finite and > 0", o->target_n);
    if (!(isfinite(o->band) && o->band > 0 && o->band < 1))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "band %.9g: must be a fraction of the target in (0, 1)", o->band);
    if (!(isfinite(o->grid_ms) && o->grid_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "grid %.9g ms: must be finite and > 0", o->grid_ms);
    size_t w = fes_hold_window_len(o);
    if (w == 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "window %.9g ms: must be finite, at least the grid (%.9g ms) "
                             "and at most %.0f samples",
                             o->window_ms, o->grid_ms, HOLD_MAX_WINDOW);
    if (len < w)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the window needs %zu samples, the buffer holds %zu", w, len);
    memset(h, 0, sizeof *h);
    h->o = *o;
    h->ring = ring;
    h->w = w;
    h->lo = o->target_n * (1.0 - o->band);
    h->hi = o->target_n * (1.0 + o->band);
    h->mean_n = FES_NAN;
    h->t_enter_ms = FES_NAN;
    h->t_fail_ms = FES_NAN;
    return FES_OK;
}

double fes_hold_push(fes_hold *h, double force_n)
{
    size_t slot = h->n % h->w;
    double t = (double)h->n * h->o.grid_ms;
    if (h->n >= h->w)
        h->sum -= h->ring[slot];
    h->ring[slot] = force_n;
    h->sum += force_n;
    h->n++;
    if (slot == h->w - 1) {
        /* once per window: the exact sum, so rounding cannot accumulate */
        double s = 0.0;
        for (size_t i = 0; i < h->w; i++)
            s += h->ring[i];
        h->sum = s;
    }
    if (h->n < h->w)
        return FES_NAN;
    double m = h->sum / (double)h->w;
    h->mean_n = m;
    int in = m >= h->lo && m <= h->hi;
    if (in)
        h->n_in_band++;
    if (isnan(h->t_enter_ms)) {
        if (in)
            h->t_enter_ms = t;
    } else if (isnan(h->t_fail_ms) && !in) {
        h->t_fail_ms = t;
    }
    return m;
}

void fes_hold_get(const fes_hold *h, fes_hold_result *r)
{
    r->n_samples = h->n;
    r->end_ms = h->n ? (double)(h->n - 1) * h->o.grid_ms : FES_NAN;
    r->t_enter_ms = h->t_enter_ms;
    r->t_fail_ms = h->t_fail_ms;
    r->in_band_ms = (double)h->n_in_band * h->o.grid_ms;
    r->held_to_end = !isnan(h->t_enter_ms) && isnan(h->t_fail_ms);
    if (isnan(h->t_enter_ms))
        r->held_ms = 0.0;
    else
        r->held_ms = (r->held_to_end ? r->end_ms : h->t_fail_ms) - h->t_enter_ms;
}

/* ====================================================================== */
/* Strategies under fatigue                                               */
/* ====================================================================== */

/* Play a whole session, handing every event to fn; a hold test on the
 * samples if h is not NULL. *acc (if not NULL) accumulates the pulses
 * until the hold test fails. */
typedef struct pulse_acc {
    size_t n, n_over, n_over_held;
    double i_sum, i_max, q_sum, t_over, i_limit;
} pulse_acc;

static int play(fes_control *c, fes_hold *h, pulse_acc *acc, fes_study_event_fn fn, void *ctx)
{
    fes_control_event ev;
    int rc;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        double mean = FES_NAN;
        if (ev.kind == FES_CONTROL_EVENT_SAMPLE) {
            if (h)
                mean = fes_hold_push(h, ev.sample.force_n);
        } else if (acc) {
            const fes_control_pulse *q = &ev.pulse;
            /* alpha_max = i_max / i_ident can round a last bit above i_max */
            int over = q->current_ma > acc->i_limit * (1.0 + 1e-12);
            if (over) {
                if (isnan(acc->t_over))
                    acc->t_over = q->t_ms;
                acc->n_over++;
            }
            if (!h || isnan(h->t_fail_ms)) {
                acc->n++;
                acc->n_over_held += (size_t)over;
                acc->i_sum += q->current_ma;
                acc->i_max = fmax(acc->i_max, q->current_ma);
                acc->q_sum += q->charge_uc;
            }
        }
        if (fn && fn(&ev, mean, ctx) < 0)
            return FES_FAIL(FES_EBADFUNC);
    }
    return rc;
}

int fes_endurance_run(const fes_params *plant, double duration_ms,
                      const fes_control_options *ctl, const fes_hold_options *hold,
                      fes_endurance_result *res, fes_study_event_fn fn, void *ctx,
                      fes_error *err)
{
    memset(res, 0, sizeof *res);
    if (hold->grid_ms != FES_CONTROL_GRID_MS)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "hold grid %.9g ms: the closed loop samples every %g ms",
                             hold->grid_ms, FES_CONTROL_GRID_MS);
    fes_hold h;
    size_t w = fes_hold_window_len(hold);
    double *ring = w ? fes_malloc(w * sizeof *ring) : NULL;
    fes_ref *ref = fes_ref_alloc();
    fes_control *c = fes_control_alloc();
    int rc;
    if ((w && !ring) || !ref || !c) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto out;
    }
    if ((rc = fes_hold_init(&h, hold, ring, w, err)) < 0 ||
        (rc = fes_ref_add_hold(ref, hold->target_n, duration_ms, err)) < 0 ||
        (rc = fes_control_set(c, plant, ref, ctl, err)) < 0)
        goto out;
    pulse_acc acc = {0, 0, 0, 0.0, 0.0, 0.0, FES_NAN, ctl->i_max_ma};
    rc = play(c, &h, &acc, fn, ctx);
    if (rc < 0) {
        if (rc == FES_ERANGE)
            fes_error_set(err, rc, NULL, 0, "the muscle's state became non-finite");
        else
            fes_error_set(err, rc, NULL, 0, "the event callback aborted");
        goto out;
    }
    fes_hold_get(&h, &res->hold);
    res->n_pulses = acc.n;
    res->current_mean_ma = acc.n ? acc.i_sum / (double)acc.n : FES_NAN;
    res->current_max_ma = acc.n ? acc.i_max : FES_NAN;
    res->charge_uc = isnan(ctl->pulse_width_us) ? FES_NAN : acc.q_sum;
    res->t_over_ms = acc.t_over;
    res->n_over = acc.n_over;
    res->n_over_held = acc.n_over_held;
    fes_control_get_metrics(c, &res->session);
    rc = FES_OK;
out:
    fes_control_free(c);
    fes_ref_free(ref);
    fes_free(ring);
    return rc;
}

int fes_strategy_constant(const fes_params *plant, const fes_control_options *base,
                          double target_n, fes_control_options *out, double *alpha,
                          fes_error *err)
{
    fes_params fresh = *plant;
    fresh.has_fatigue = 0;
    fes_tune_fopdt fit;
    int rc = fes_tune_baseline(&fresh, base, target_n, &fit, NULL, NULL, err);
    if (rc < 0)
        return rc;
    /* The bisection stops at 1e-9 of alpha: its force is that close too. */
    if (!(fabs(fit.f_ss_n - target_n) <= 1e-6 * target_n))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "target %.9g N: the fresh muscle reaches %.9g N at the largest "
                             "amplitude (alpha %.9g)",
                             target_n, fit.f_ss_n, fit.alpha_step);
    *out = *base;
    out->gains = (fes_pid_gains){0.0, 0.0, 0.0};
    out->pid.alpha_min = fit.alpha_step;
    if (!(out->pid.alpha_max > fit.alpha_step))
        out->pid.alpha_max = 2.0 * fit.alpha_step;
    out->pid.rate_max = 0.0;
    out->pid.soft_start_pulses = 0;
    if (alpha)
        *alpha = fit.alpha_step;
    return FES_OK;
}

/* ====================================================================== */
/* Robustness                                                             */
/* ====================================================================== */

static const int robust_param[FES_ROBUST_NPARAM] = {FES_P_A, FES_P_TAU1, FES_P_TAU2, FES_P_KM};

/* Case `c` of model p with the four factors f[]. */
static void make_case(fes_robust_case *c, const fes_params *p, fes_robust_kind kind,
                      const double f[FES_ROBUST_NPARAM])
{
    memset(c, 0, sizeof *c);
    c->kind = kind;
    c->plant = *p;
    for (int i = 0; i < FES_ROBUST_NPARAM; i++) {
        c->factor[i] = f[i];
        fes_params_set(&c->plant, robust_param[i], f[i] * fes_params_get(p, robust_param[i]));
    }
    c->plant.R0 = p->R0 + (c->plant.Km - p->Km);
}

const char *fes_robust_kind_name(fes_robust_kind kind)
{
    static const char *const names[] = {"nominal", "param", "corner", "noise", "delay"};
    return (unsigned)kind < sizeof names / sizeof names[0] ? names[kind] : "?";
}

size_t fes_robust_cases(const fes_params *p, double rel, const double *noise_n, size_t n_noise,
                        size_t max_delay, fes_robust_case *out, size_t cap)
{
    const size_t total = 1 + 2 * FES_ROBUST_NPARAM + 16 + n_noise + max_delay;
    if (!(rel > 0 && rel < 1))
        return total;
    const double one[FES_ROBUST_NPARAM] = {1.0, 1.0, 1.0, 1.0};
    size_t k = 0;
    fes_robust_case c;
#define EMIT()              \
    do {                    \
        if (k < cap)        \
            out[k] = c;     \
        k++;                \
    } while (0)
    make_case(&c, p, FES_ROBUST_NOMINAL, one);
    snprintf(c.name, sizeof c.name, "nominal");
    EMIT();
    for (int i = 0; i < FES_ROBUST_NPARAM; i++)
        for (int s = -1; s <= 1; s += 2) {
            double f[FES_ROBUST_NPARAM] = {1.0, 1.0, 1.0, 1.0};
            f[i] = 1.0 + s * rel;
            make_case(&c, p, FES_ROBUST_PARAM, f);
            snprintf(c.name, sizeof c.name, "%s %+.0f%%", fes_param_names[robust_param[i]],
                     100.0 * s * rel);
            EMIT();
        }
    for (unsigned bits = 0; bits < 16; bits++) {
        double f[FES_ROBUST_NPARAM];
        char *nm = c.name;
        for (int i = 0; i < FES_ROBUST_NPARAM; i++)
            f[i] = (bits >> i) & 1u ? 1.0 + rel : 1.0 - rel;
        make_case(&c, p, FES_ROBUST_CORNER, f);
        size_t used = 0;
        for (int i = 0; i < FES_ROBUST_NPARAM; i++)
            used += (size_t)snprintf(nm + used, sizeof c.name - used, "%s%s%c", i ? " " : "",
                                     fes_param_names[robust_param[i]],
                                     (bits >> i) & 1u ? '+' : '-');
        EMIT();
    }
    for (size_t i = 0; i < n_noise; i++) {
        make_case(&c, p, FES_ROBUST_NOISE, one);
        c.noise_sd_n = noise_n[i];
        snprintf(c.name, sizeof c.name, "noise %.3g N", noise_n[i]);
        EMIT();
    }
    for (size_t d = 1; d <= max_delay; d++) {
        make_case(&c, p, FES_ROBUST_DELAY, one);
        c.delay_pulses = d;
        snprintf(c.name, sizeof c.name, "delay %zu pulse%s", d, d > 1 ? "s" : "");
        EMIT();
    }
#undef EMIT
    return k;
}

int fes_robust_run(const fes_robust_case *cs, const fes_ref *ref, const fes_control_options *ctl,
                   fes_robust_result *r, fes_study_event_fn fn, void *ctx, fes_error *err)
{
    memset(r, 0, sizeof *r);
    fes_control_options o = *ctl;
    o.noise_sd_n = cs->noise_sd_n;
    o.delay_pulses = cs->delay_pulses;
    fes_control *c = fes_control_alloc();
    if (!c)
        return fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
    int rc = fes_control_set(c, &cs->plant, ref, &o, err);
    if (rc < 0)
        goto out;
    if ((rc = play(c, NULL, NULL, fn, ctx)) < 0) {
        fes_error_set(err, rc, NULL, 0, "%s: %s", cs->name,
                      rc == FES_ERANGE ? "the muscle's state became non-finite"
                                       : "the event callback aborted");
        goto out;
    }
    fes_control_get_metrics(c, &r->metrics);
    r->mse = r->metrics.mse;
    r->current_max_ma = r->metrics.current_max_ma;
    r->overshoot_pct = 0.0;
    r->settle_ms = 0.0;
    for (size_t i = 0; i < fes_control_n_steps(c); i++) {
        fes_control_step s;
        fes_control_get_step(c, i, &s);
        if (s.overshoot_pct > r->overshoot_pct)
            r->overshoot_pct = s.overshoot_pct;
        if (isnan(s.settle_ms))
            r->n_unsettled++;
        else if (s.settle_ms > r->settle_ms)
            r->settle_ms = s.settle_ms;
    }
    if (r->n_unsettled)
        r->settle_ms = FES_NAN;
    rc = FES_OK;
out:
    fes_control_free(c);
    return rc;
}

/* ====================================================================== */
/* Sessions, burst by burst                                               */
/* ====================================================================== */

size_t fes_burst_count(const fes_train *tr, double gap_ms)
{
    size_t n = 0;
    for (size_t i = 0; i < tr->n; i++)
        if (i == 0 || tr->t_ms[i] - tr->t_ms[i - 1] > gap_ms)
            n++;
    return n;
}

int fes_burst_run(const fes_params *p, const fes_train *tr, double gap_ms, double dt_max_ms,
                  double sample_ms, fes_burst *bursts, size_t cap, size_t *n_bursts,
                  fes_burst_fn fn, void *ctx, fes_error *err)
{
    *n_bursts = 0;
    if (!(isfinite(gap_ms) && gap_ms > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "burst gap %.9g ms: must be finite and > 0", gap_ms);
    fes_run run;
    int rc = fes_run_init(&run, p, tr, dt_max_ms, sample_ms, FES_NAN, err);
    if (rc < 0)
        return rc;
    /* The bursts' pulses and bounds, from the train alone. */
    size_t nb = 0;
    for (size_t i = 0; i < tr->n; i++) {
        if (i > 0 && !(tr->t_ms[i] - tr->t_ms[i - 1] > gap_ms)) {
            if (nb <= cap)
                bursts[nb - 1].n_pulses++;
            continue;
        }
        if (nb > 0 && nb <= cap)
            bursts[nb - 1].t_end_ms = tr->t_ms[i];
        if (nb < cap) {
            fes_burst *b = &bursts[nb];
            memset(b, 0, sizeof *b);
            b->first_pulse = i;
            b->n_pulses = 1;
            b->t_start_ms = tr->t_ms[i];
            b->t_end_ms = tr->end_ms;
            b->peak_n = -FES_INF;
            b->t_peak_ms = FES_NAN;
            b->A = b->tau1_ms = b->Km = FES_NAN;
        }
        nb++;
    }
    size_t filled = nb < cap ? nb : cap;
    size_t b = 0, in_b = 0; /* current burst, its samples so far */
    fes_sample s = {0};
    while ((rc = fes_run_next(&run, &s)) == FES_CONTINUE) {
        while (b + 1 < filled && s.t_ms >= bursts[b + 1].t_start_ms) {
            b++;
            in_b = 0;
        }
        if (b < filled && s.t_ms >= bursts[b].t_start_ms &&
            (s.t_ms < bursts[b].t_end_ms || b + 1 == nb)) {
            fes_burst *q = &bursts[b];
            if (in_b == 0) {
                /* the fatigue states move on the scale of tau_fat (minutes):
                 * the first sample of the burst stands for its start */
                q->A = s.A;
                q->tau1_ms = s.tau1_ms;
                q->Km = s.Km;
            }
            if (s.force_n > q->peak_n) {
                q->peak_n = s.force_n;
                q->t_peak_ms = s.t_ms;
            }
            /* running mean: no sum to overflow or lose precision */
            in_b++;
            q->mean_n += (s.force_n - q->mean_n) / (double)in_b;
        }
        if (fn && fn(&s, ctx) < 0)
            return fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0,
                                 "the sample callback aborted at %.9g ms", s.t_ms);
    }
    if (rc < 0)
        return fes_error_set(err, rc, NULL, 0,
                             "the muscle's state became non-finite after %.9g ms", s.t_ms);
    *n_bursts = filled;
    return FES_OK;
}
