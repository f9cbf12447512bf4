/*
 * sim.c - Ding model integration: the fes_sim step for closed loops, the
 * trains' checks, fes_sim_eval and the fit's residuals (see fes/sim.h; the
 * hot loops are in sim_kernel.h, the fes_run iterator in sim_run.c).
 *
 * SPDX-License-Identifier: MIT
 */
#include "sim_kernel.h"

/* ---- public API ---- */

double fes_sim_default_dt(const fes_params *p)
{
    /* Veltink's activation is linear with a time constant of hundreds of
     * ms: 1 ms steps resolve it (and the knee bounds its own steps) */
    if (p->family == FES_FAMILY_VELTINK)
        return FES_SIM_DT_DEFAULT_MS;
    /* C_N is exact, but x = C_N/(Km + C_N) varies on the scale of tau_c:
     * tau_c/20 keeps RK4 accurate on it. tau1 bounds the force's decay
     * rate (dF/dt = ... - F/(tau1 + tau2 x)): h <= tau1/4 keeps h k <= 0.25,
     * well inside RK4's stability interval (2.78); accuracy needs no more
     * (below 4e-5 N in tests down to tau1 = 0.3 ms), because the force follows its smooth quasi-static value when it
     * decays faster than x changes. */
    double h = p->tau_c_ms / 20.0;
    if (p->tau1_ms / 4.0 < h)
        h = p->tau1_ms / 4.0;
    if (!(h < FES_SIM_DT_DEFAULT_MS))
        h = FES_SIM_DT_DEFAULT_MS;
    if (h < FES_SIM_DT_MIN_MS)
        h = FES_SIM_DT_MIN_MS;
    return h;
}

void fes_sim_reset(fes_sim *s)
{
    s->t_ms = 0.0;
    s->E = 0.0;
    s->cn = 0.0;
    s->F = 0.0;
    s->A = s->p.A;
    s->tau1_ms = s->p.tau1_ms;
    s->Km = s->p.Km;
    /* without a width block A is A; with one, no pulse has set it yet */
    s->width_frac = s->p.has_width ? 0.0 : 1.0;
    s->t_prev_ms = 0.0;
    s->n_pulses = 0;
    s->n_steps = 0;
    s->a_now = 0.0; /* A x at C_N = 0; and 1/(tau1 + tau2 x) there */
    s->k_now = s->p.family == FES_FAMILY_DING ? 1.0 / s->p.tau1_ms : 0.0;
    s->act = 0.0;
    s->mu = 1.0;
    s->u_held = 0.0;
    s->u_until_ms = 0.0;
    s->theta_rad = s->p.has_joint ? s->p.joint.theta0_deg * FES_RAD_PER_DEG : 0.0;
    s->omega_rad_s = s->p.has_joint ? s->p.joint.omega0_deg_s * FES_RAD_PER_DEG : 0.0;
}

int fes_sim_init(fes_sim *s, const fes_params *p, double dt_max_ms, fes_error *err)
{
    int rc = fes_params_validate(p, err);
    if (rc < 0)
        return rc;
    int given = dt_max_ms > 0;
    if (!given) {
        dt_max_ms = fes_sim_default_dt(p);
    } else if (!isfinite(dt_max_ms) || dt_max_ms < FES_SIM_DT_MIN_MS) {
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "step %.9g ms: must be finite and >= %g ms", dt_max_ms,
                             FES_SIM_DT_MIN_MS);
    }
    /* Between pulses the force decays at rate up to 1/tau1, and RK4 is
     * stable only for steps below 2.785 tau1: beyond, the force grows by a
     * factor (h/tau1)^4/24 per step and overflows mid-run (a 1e-6 ms tau1 on
     * the smallest step went to inf after 2.4 s). Refuse it up front. */
    if (p->family == FES_FAMILY_DING && dt_max_ms > STABLE_STEPS_PER_TAU1 * p->tau1_ms) {
        if (!given)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "tau1 = %.9g ms: too short to integrate (the smallest "
                                 "step, %g ms, needs tau1 >= %g ms)",
                                 p->tau1_ms, FES_SIM_DT_MIN_MS,
                                 FES_SIM_DT_MIN_MS / STABLE_STEPS_PER_TAU1);
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "step %.9g ms: unstable for tau1 = %.9g ms (at most %.9g ms, "
                             "%g tau1)",
                             dt_max_ms, p->tau1_ms, STABLE_STEPS_PER_TAU1 * p->tau1_ms,
                             STABLE_STEPS_PER_TAU1);
    }
    memset(s, 0, sizeof *s);
    s->p = *p;
    s->dt_max_ms = dt_max_ms;
    s->inv_tau_c = p->family == FES_FAMILY_DING ? 1.0 / p->tau_c_ms : 0.0;
    s->i_ident_ma = FES_VELTINK_I_IDENT_MA;
    s->h_cached = -1.0;
    s->dtp_cached = -1.0;
    s->hold_deg = FES_NAN;
    fes_sim_reset(s);
    return FES_OK;
}

int fes_sim_advance(fes_sim *s, double t_ms)
{
    if (!(t_ms >= s->t_ms) || !isfinite(t_ms))
        return FES_FAIL(FES_EINVAL);
    if (kcoupled(&s->p))
        return fes_knee_advance_(s, t_ms);
    if (t_ms > s->t_ms) {
        kconst kc;
        kern k;
        kconst_load(&kc, s);
        kern_load(&k, s);
        if (s->p.has_fatigue)
            kadvance(&k, &kc, t_ms, 1);
        else
            kadvance(&k, &kc, t_ms, 0);
        kern_store(&k, s);
    }
    kern k;
    kern_load(&k, s);
    if (!kern_finite(&k, s->inv_tau_c))
        return FES_FAIL(FES_ERANGE);
    return FES_OK;
}

int fes_sim_pulse(fes_sim *s, double scale)
{
    if (s->p.has_width)
        return FES_FAIL(FES_EINVAL);
    return fes_sim_pulse_w(s, scale, FES_NAN);
}

int fes_sim_pulse_w(fes_sim *s, double scale, double width_us)
{
    if (!(scale >= 0) || !isfinite(scale))
        return FES_FAIL(FES_EINVAL);
    if (s->p.family == FES_FAMILY_VELTINK)
        return fes_veltink_pulse_(s, scale * s->i_ident_ma, FES_NAN);
    if (s->p.has_width && !(isfinite(width_us) && width_us >= 0))
        return FES_FAIL(FES_EINVAL);
    kconst kc;
    kern k;
    kconst_load(&kc, s);
    kern_load(&k, s);
    if (kpulse(&k, &kc, scale, width_us) < 0)
        return FES_FAIL(FES_EINVAL);
    kern_store(&k, s);
    return FES_OK;
}

int fes_sim_pulse_current(fes_sim *s, double current_ma)
{
    if (!(current_ma >= 0) || !isfinite(current_ma))
        return FES_FAIL(FES_EINVAL);
    if (s->p.family == FES_FAMILY_VELTINK)
        return fes_veltink_pulse_(s, current_ma, FES_NAN);
    if (!s->p.has_recruitment)
        return FES_FAIL(FES_EINVAL);
    return fes_sim_pulse(s, fes_recruit_lambda(&s->p.recruitment, current_ma));
}

static int bad_width(fes_error *err, size_t i, double t_ms, double w)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                         "pulse %zu at %.9g ms: the model's A depends on the pulse width, and %s",
                         i + 1, t_ms, isnan(w) ? "this pulse has none" : "its width is invalid");
}

static int bad_current(fes_error *err, size_t i, double t_ms, double c)
{
    return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                         "pulse %zu at %.9g ms gives a current (%.9g mA) but the model has no "
                         "recruitment curve",
                         i + 1, t_ms, c);
}

int fes_sim_check_train(const fes_params *p, const fes_train *tr, fes_error *err)
{
    if (p->family == FES_FAMILY_VELTINK) /* any current; no width model */
        return FES_OK;
    if (p->has_width)
        for (size_t i = 0; i < tr->n; i++) {
            double w = fes_train_pulse_width(tr, i);
            if (!(isfinite(w) && w >= 0))
                return bad_width(err, i, tr->t_ms[i], w);
        }
    if (!tr->current_ma || p->has_recruitment)
        return FES_OK;
    for (size_t i = 0; i < tr->n; i++)
        if (!isnan(tr->current_ma[i]))
            return bad_current(err, i, tr->t_ms[i], tr->current_ma[i]);
    return FES_OK;
}

int fes_sim_check_lazy(const fes_params *p, const fes_train_lazy *lz, fes_error *err)
{
    /* as fes_sim_check_train: every width first, then every current; a
     * periodic part's pulses all have its width and no current */
    if (p->family == FES_FAMILY_VELTINK)
        return FES_OK;
    const fes_train *tr = lz->pulses;
    size_t before = 0;
    for (size_t j = 0; p->has_width && j < lz->nparts; j++) {
        const fes_train_part *pt = &lz->part[j];
        if (pt->periodic) {
            if (!(isfinite(pt->width_us) && pt->width_us >= 0)) {
                fes_train_cursor c;
                fes_train_cursor_init(&c, lz);
                while (c.part < j)
                    fes_train_cursor_next(&c);
                return bad_width(err, before, c.t_ms, pt->width_us);
            }
        } else {
            for (size_t i = 0; i < pt->n; i++) {
                double w = fes_train_pulse_width(tr, pt->i0 + i);
                if (!(isfinite(w) && w >= 0))
                    return bad_width(err, before + i, tr->t_ms[pt->i0 + i], w);
            }
        }
        before += pt->n;
    }
    if (!tr->current_ma || p->has_recruitment)
        return FES_OK;
    before = 0;
    for (size_t j = 0; j < lz->nparts; j++) {
        const fes_train_part *pt = &lz->part[j];
        for (size_t i = 0; !pt->periodic && i < pt->n; i++)
            if (!isnan(tr->current_ma[pt->i0 + i]))
                return bad_current(err, before + i, tr->t_ms[pt->i0 + i],
                                   tr->current_ma[pt->i0 + i]);
        before += pt->n;
    }
    return FES_OK;
}

/* Samples i, i+1, ... of eval_loop (sse = 0) or sse_loop (sse = 1),
 * fatigue off, for as long as each is one step of kadvance's fast path from
 * the previous and comes before the next pulse (at tp): the force (and
 * C_N) into force_n (and cn), or the squared residuals into *acc, stopping
 * (*stop = 1) once *acc exceeds limit. At 1 kHz data and 1 ms steps
 * (identification) this is nearly every sample. Returns the first sample
 * it did not take. */
HOT size_t samples_plain(kern *k, const kconst *kc, const double *t_ms, size_t i, size_t n,
                         double tp, double *force_n, double *cn, const double *data,
                         double offset, double limit, double *acc, int *stop, int sse)
{
    if (i >= n || !pfast_ok(k, kc))
        return i;
    pfast f;
    pfast_const pc;
    pfast_load(&f, &pc, k, kc);
    const double hc = k->hc, dtm = kc->dt_max, itc = kc->itc;
    double now = k->t, hprev = -1.0, a = sse ? *acc : 0.0;
    v2 vht = v2_dup(0.0), uvh = vht, h6 = vht;
    const size_t i0 = i;
    for (; i < n; i++) {
        const double t = t_ms[i];
        if (!(t < tp))
            break;
        const double span = t - now;
        if (span != hprev) {
            /* kadvance's fast path with step_factors' cached decay (a span
             * equal to the last one passed this already) */
            if (!(span > 0 && span <= dtm) || fabs(span - hc) > 1e-12 * span)
                break;
            hprev = span;
            vht = v2_dup(span * itc);
            uvh = v2_set(0.5 * span, span);
            h6 = v2_dup(span * (1.0 / 6.0));
        }
        if (!pfast_fits(&f, &pc, span))
            break;
        pfast_step(&f, &pc, vht, uvh, h6);
        now = t;
        if (sse) {
            const double d = (f.F + offset) - data[i];
            a += d * d;
            if (a > limit) {
                *stop = 1;
                i++;
                break;
            }
        } else {
            force_n[i] = f.F;
            if (cn)
                cn[i] = f.c0;
        }
    }
    pfast_store(&f, k, i - i0);
    k->t = now;
    if (sse)
        *acc = a;
    return i;
}

HOT void eval_loop(kern *k, const kconst *kc, const fes_train *tr, const fes_params *p,
                   const double *t_ms, size_t n, double *force_n, double *cn, int fat)
{
    size_t next = 0;
    for (size_t i = 0; i < n; i++) {
        if (!fat) {
            i = samples_plain(k, kc, t_ms, i, n, next < tr->n ? tr->t_ms[next] : FES_INF, force_n,
                              cn, NULL, 0.0, 0.0, NULL, NULL, 0);
            if (i >= n)
                break;
        }
        double t = t_ms[i];
        if (t < 0) {
            force_n[i] = 0.0;
            if (cn)
                cn[i] = 0.0;
            continue;
        }
        play_to(k, kc, tr, p, &next, t, fat);
        force_n[i] = k->F;
        if (cn)
            cn[i] = k->c;
    }
}

/* A validated muscle at rest, as the hot loops' state and constants. */
static int kstart(const fes_params *p, const fes_train *tr, double dt_max_ms, kconst *kc, kern *k,
                  fes_error *err)
{
    fes_sim s;
    int rc = fes_sim_init(&s, p, dt_max_ms, err);
    if (rc < 0)
        return rc;
    if ((rc = fes_sim_check_train(p, tr, err)) < 0)
        return rc;
    kconst_load(kc, &s);
    kern_load(k, &s);
    return FES_OK;
}

int fes_sim_eval_sorted(const fes_params *p, const fes_train *tr, double dt_max_ms,
                        const double *t_ms, size_t n, double *force_n, double *cn, fes_error *err)
{
    kconst kc;
    kern k;
    if (kcoupled(p)) {
        fes_sim s;
        int rc = fes_sim_init(&s, p, dt_max_ms, err);
        if (rc >= 0)
            rc = fes_sim_check_train(p, tr, err);
        if (rc >= 0 && fes_knee_eval_(&s, tr, t_ms, n, force_n, cn, NULL, 0.0, 0.0, NULL) < 0)
            rc = fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0,
                               "the force or the knee became non-finite: parameters too extreme");
        return rc;
    }
    int rc = kstart(p, tr, dt_max_ms, &kc, &k, err);
    if (rc < 0)
        return rc;
    if (p->has_fatigue)
        eval_loop(&k, &kc, tr, p, t_ms, n, force_n, cn, 1);
    else
        eval_loop(&k, &kc, tr, p, t_ms, n, force_n, cn, 0);
    if (!kern_finite(&k, kc.itc))
        return fes_error_set(err, FES_FAIL(FES_ERANGE), NULL, 0,
                             "the force became non-finite: parameters too extreme");
    return FES_OK;
}

/* Squared residuals of the force (plus offset) against data, summed into
 * *sse in sample order, until the sum exceeds limit. */
HOT int sse_loop(kern *k, const kconst *kc, const fes_train *tr, const fes_params *p,
                 const double *t_ms, size_t n, const double *data, double offset, double limit,
                 double *sse, int fat)
{
    size_t next = 0;
    double acc = *sse;
    for (size_t i = 0; i < n; i++) {
        if (!fat) {
            int stop = 0;
            i = samples_plain(k, kc, t_ms, i, n, next < tr->n ? tr->t_ms[next] : FES_INF, NULL,
                              NULL, data, offset, limit, &acc, &stop, 1);
            if (stop) {
                *sse = acc;
                return 1;
            }
            if (i >= n)
                break;
        }
        double t = t_ms[i], f = 0.0;
        if (t >= 0) {
            play_to(k, kc, tr, p, &next, t, fat);
            f = k->F;
        }
        const double d = (f + offset) - data[i];
        acc += d * d;
        if (acc > limit) {
            *sse = acc;
            return 1;
        }
    }
    *sse = acc;
    return 0;
}

int fes_sim_sse_sorted(const fes_params *p, const fes_train *tr, double dt_max_ms,
                       const double *t_ms, size_t n, const double *data, double offset,
                       double limit, double *sse)
{
    kconst kc;
    kern k;
    if (kcoupled(p)) {
        fes_sim s;
        int rc = fes_sim_init(&s, p, dt_max_ms, NULL);
        if (rc >= 0)
            rc = fes_sim_check_train(p, tr, NULL);
        if (rc >= 0)
            rc = fes_knee_eval_(&s, tr, t_ms, n, NULL, NULL, data, offset, limit, sse);
        return rc;
    }
    int rc = kstart(p, tr, dt_max_ms, &kc, &k, NULL);
    if (rc < 0)
        return rc;
    int stopped = p->has_fatigue
                      ? sse_loop(&k, &kc, tr, p, t_ms, n, data, offset, limit, sse, 1)
                      : sse_loop(&k, &kc, tr, p, t_ms, n, data, offset, limit, sse, 0);
    if (!stopped && !kern_finite(&k, kc.itc))
        return FES_FAIL(FES_ERANGE);
    return FES_OK;
}

int fes_sim_eval(const fes_params *p, const fes_train *tr, double dt_max_ms, const double *t_ms,
                 size_t n, double *force_n, double *cn, fes_error *err)
{
    double prev = -FES_INF;
    for (size_t i = 0; i < n; i++) {
        if (!(t_ms[i] >= prev && t_ms[i] <= 10.0 * FES_TRAIN_MAX_MS))
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "sample time %.9g ms: times must be finite and non-decreasing",
                                 t_ms[i]);
        prev = t_ms[i];
    }
    return fes_sim_eval_sorted(p, tr, dt_max_ms, t_ms, n, force_n, cn, err);
}

size_t fes_sim_pulses(const fes_sim *s) { return s->n_pulses; }

double fes_sim_last_pulse_ms(const fes_sim *s) { return s->t_prev_ms; }
