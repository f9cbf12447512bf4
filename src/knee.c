/*
 * knee.c - the muscle and the knee as one ODE (fes/joint.h, fes/sim.h):
 * the coupled stepper behind fes_sim_advance, fes_run and fes_sim_eval for
 * models with a joint or an angle factor. The isometric models keep the
 * kernels of sim_kernel.h (and their bits); this file adds the angle and
 * its rate to the state.
 *
 * Per step of h (no pulse inside, steps end on every pulse and every
 * sample): C_N exactly at t, t + h/2, t + h, as sim_kernel.h has it, and
 * classical RK4 (Abramowitz & Stegun 25.5.10) on
 *     y = (F, A, tau1, Km, theta, omega)
 * with the torque balance of fes/joint.h. The step is the muscle's (at
 * most dt_max, refined where x = C_N/(Km + C_N) moves fast) and at most
 * JOINT_STEP_RAD of the joint's fastest mode: the hyperextension term's
 * stiffness grows about 8.6-fold a radian, so the limit shortens the steps
 * only when the knee is driven into hyperextension (docs/knee.md).
 *
 * SPDX-License-Identifier: MIT
 */
#include "sim_kernel.h"

/* The joint's step in radians of its fastest mode, omega_n h with
 * omega_n = sqrt(stiffness/J) + B/J: RK4's error per step is about
 * (omega_n h)^5/120 of the swing, 2e-10 at 0.03. */
#define JOINT_STEP_RAD 0.03

/* The right-hand side has kinks in theta: where Marion's factor reaches 0
 * and is clamped, and at the ends of the cubic moment arm's range. A step
 * across one is only second-order accurate (3.6e-4 N of force with 1 ms
 * steps where the factor vanishes at 112.5 deg), so a step that would
 * cross one ends, to first order, on it and the next crosses it in
 * KINK_STEP_MS. */
#define KINK_STEP_MS 0.01
#define MAX_KINKS 4

/* What the coupled stepper holds fixed over a run. */
typedef struct jconst {
    fes_joint j;
    fes_angle g;
    int joint, angle, fat;
    double mgl, iJ, hold_deg; /* m g l_c [N m]; 1/J [1/(kg m^2)]; the held angle */
    double kink_deg[MAX_KINKS]; /* the kinks' angles [deg] */
    int nkinks;
} jconst;

/* The angles where Marion's s(theta) = 1 + a d^2 + b d (d = theta_ref -
 * theta) is 0, into jc's kinks. */
static void factor_roots(jconst *jc)
{
    const double a = jc->g.a, b = jc->g.b, r = jc->g.theta_ref_deg;
    if (a == 0.0) {
        if (b != 0.0)
            jc->kink_deg[jc->nkinks++] = r + 1.0 / b;
        return;
    }
    const double disc = b * b - 4.0 * a;
    if (!(disc >= 0.0))
        return;
    const double q = sqrt(disc);
    jc->kink_deg[jc->nkinks++] = r - (-b + q) / (2.0 * a);
    jc->kink_deg[jc->nkinks++] = r - (-b - q) / (2.0 * a);
}

static void jconst_load(jconst *jc, const fes_sim *s)
{
    const fes_params *p = &s->p;
    memset(jc, 0, sizeof *jc);
    jc->joint = p->has_joint;
    jc->angle = p->has_angle;
    jc->fat = p->has_fatigue;
    if (p->has_joint) {
        jc->j = p->joint;
        jc->mgl = p->joint.mass_kg * FES_GRAVITY * p->joint.com_m;
        jc->iJ = 1.0 / p->joint.inertia_kgm2;
    }
    if (p->has_angle) {
        jc->g = p->angle;
        jc->hold_deg = isnan(s->hold_deg) ? p->angle.theta_ref_deg : s->hold_deg;
        if (p->has_joint)
            factor_roots(jc);
    }
    if (p->has_joint && p->joint.cubic) {
        jc->kink_deg[jc->nkinks++] = 0.0;
        jc->kink_deg[jc->nkinks++] = 120.0;
    }
}

/* The time [ms] until theta [rad], moving at om [rad/s], reaches the
 * nearest kink ahead (to first order); +inf if none lies ahead. */
HOT double kink_time_ms(const jconst *jc, double th, double om)
{
    double best = FES_INF;
    const double x = th * FES_DEG_PER_RAD, v = om * FES_DEG_PER_RAD * 1e-3; /* deg, deg/ms */
    for (int i = 0; i < jc->nkinks; i++) {
        const double d = jc->kink_deg[i] - x;
        if (d * v > 0.0 && d / v < best)
            best = d / v;
    }
    return best;
}

/* The flexing torque on the knee [N m]: gravity, the scaled passive
 * moment, damping, and the quadriceps' r(theta) F extending. */
HOT double knee_torque(const jconst *jc, double th, double om, double F)
{
    const fes_joint *j = &jc->j;
    return jc->mgl * cos(th) +
           j->passive_scale * fes_knee_passive_nm(th * FES_DEG_PER_RAD, j->hip_deg, j->ankle_deg) -
           j->damping_nms_per_rad * om - fes_joint_moment_arm_m(j, th) * F;
}

/* dy/dt per ms at calcium c; y = (F, A, tau1, Km, theta [rad], omega [rad/s]). */
HOT void knee_rhs(const kconst *kc, const jconst *jc, double wf, double c, const double y[6],
                  double dy[6])
{
    double sA = 1.0;
    if (jc->angle)
        sA = fes_angle_factor(&jc->g, jc->joint ? y[4] * FES_DEG_PER_RAD : jc->hold_deg);
    /* the angle factor scales the (fatigued) A in the force equation only:
     * A's recovery is towards A_rest without it */
    dy[0] = fes_ding_force_rate(y[1] * wf * sA, y[2], kc->tau2, y[3], c, y[0]);
    if (jc->fat) {
        dy[1] = fes_ding_fatigue_rate(y[1], kc->A, kc->ifat, kc->a_fat, y[0]);
        dy[2] = fes_ding_fatigue_rate(y[2], kc->tau1, kc->ifat, kc->t_fat, y[0]);
        dy[3] = fes_ding_fatigue_rate(y[3], kc->Km, kc->ifat, kc->k_fat, y[0]);
    } else {
        dy[1] = dy[2] = dy[3] = 0.0;
    }
    if (jc->joint) {
        dy[4] = 1e-3 * y[5];
        dy[5] = 1e-3 * jc->iJ * knee_torque(jc, y[4], y[5], y[0]);
    } else {
        dy[4] = dy[5] = 0.0;
    }
}

/* The longest step [ms] the joint allows at theta [rad]. */
HOT double joint_step_ms(const jconst *jc, double th)
{
    if (!jc->joint)
        return FES_INF;
    const fes_joint *j = &jc->j;
    const double d = th * FES_DEG_PER_RAD, hip = j->hip_deg, an = j->ankle_deg;
    /* |dM_pass/dtheta| [N m/rad], term by term (an upper bound) */
    const double kp =
        FES_DEG_PER_RAD * j->passive_scale *
        (0.0352 * exp(1.800 - 0.0460 * an - 0.0352 * d + 0.0217 * hip) +
         0.0495 * exp(-3.971 - 0.0004 * an + 0.0495 * d - 0.0128 * hip) +
         0.150 * exp(2.220 - 0.150 * d));
    const double rate = sqrt((kp + jc->mgl) * jc->iJ) + j->damping_nms_per_rad * jc->iJ;
    return 1e3 * JOINT_STEP_RAD / rate;
}

/* One RK4 step of h of the coupled ODE. */
HOT void knee_step(kern *k, const kconst *kc, const jconst *jc, double *th, double *om, double h)
{
    step_factors(k, kc, h);
    const double E = k->E, c0 = k->c, ht = h * kc->itc;
    const double ch = fes_ding_cn_after(c0, 0.5 * E, ht, k->dech);
    const double c1 = fes_ding_cn_after(c0, E, ht, k->dec);
    const double y[6] = {k->F, k->A, k->tau1, k->Km, *th, *om};
    double d1[6], d2[6], d3[6], d4[6], yt[6];
    knee_rhs(kc, jc, k->wf, c0, y, d1);
    for (int i = 0; i < 6; i++)
        yt[i] = y[i] + 0.5 * h * d1[i];
    knee_rhs(kc, jc, k->wf, ch, yt, d2);
    for (int i = 0; i < 6; i++)
        yt[i] = y[i] + 0.5 * h * d2[i];
    knee_rhs(kc, jc, k->wf, ch, yt, d3);
    for (int i = 0; i < 6; i++)
        yt[i] = y[i] + h * d3[i];
    knee_rhs(kc, jc, k->wf, c1, yt, d4);
    const double h6 = h * (1.0 / 6.0);
    double yn[6];
    for (int i = 0; i < 6; i++)
        yn[i] = y[i] + h6 * (d1[i] + 2.0 * d2[i] + 2.0 * d3[i] + d4[i]);
    k->F = yn[0];
    k->A = yn[1];
    k->tau1 = yn[2];
    k->Km = yn[3];
    *th = yn[4];
    *om = yn[5];
    k->c = c1;
    k->E = E * k->dec;
    flush_tiny(k);
    k->nsteps++;
}

/* Integrate the coupled ODE to t (>= k->t). */
HOT void knee_advance(kern *k, const kconst *kc, const jconst *jc, double *th, double *om,
                      double t)
{
    double now = k->t;
    while (t > now) {
        const double span = t - now;
        double hmax = kc->dt_max, hj = joint_step_ms(jc, *th);
        if (hj < hmax)
            hmax = hj;
        const double km = k->Km, rate = fabs(k->E - k->c);
        if (rate * hmax > kc->kscale * (km + k->c)) {
            hmax = kc->kscale * (km + k->c) / rate;
            if (!(hmax >= kc->h_floor))
                hmax = kc->h_floor;
        }
        const double tk = jc->nkinks ? kink_time_ms(jc, *th, *om) : FES_INF;
        if (tk < hmax && tk < span) {
            /* on to the kink, or across it */
            const double h = tk > KINK_STEP_MS ? tk : KINK_STEP_MS;
            if (h >= span) {
                knee_step(k, kc, jc, th, om, span);
                break;
            }
            knee_step(k, kc, jc, th, om, h);
            now += h;
            continue;
        }
        if (span <= hmax * (1.0 + 1e-12)) {
            knee_step(k, kc, jc, th, om, span);
            break;
        }
        const double h = span / ceil(span / hmax);
        knee_step(k, kc, jc, th, om, h);
        now += h;
    }
    if (t > k->t)
        k->t = t;
}

/* ---- Veltink's family: y = (a, mu, theta, omega) ---- */

/* What Veltink's stepper holds fixed over a run. */
typedef struct vconst {
    double iTa, Fmax, mu_min, iTfat, iTrec, dt_max;
    int riener;
} vconst;

static void vconst_load(vconst *vc, const fes_sim *s)
{
    const fes_params *p = &s->p;
    vc->iTa = 1.0 / p->veltink.Ta_ms;
    vc->Fmax = p->veltink.Fmax_n;
    vc->riener = p->has_riener;
    vc->mu_min = p->riener.mu_min;
    vc->iTfat = p->has_riener ? 1.0 / p->riener.T_fat_ms : 0.0;
    vc->iTrec = p->has_riener ? 1.0 / p->riener.T_rec_ms : 0.0;
    vc->dt_max = s->dt_max_ms;
}

/* dy/dt per ms at the held input u. */
HOT void velt_rhs(const vconst *vc, const jconst *jc, double u, const double y[4], double dy[4])
{
    const double a = y[0], mu = y[1];
    dy[0] = (u - a) * vc->iTa;
    dy[1] = vc->riener ? (vc->mu_min - mu) * a * vc->iTfat + (1.0 - mu) * (1.0 - a) * vc->iTrec
                       : 0.0;
    if (jc->joint) {
        dy[2] = 1e-3 * y[3];
        dy[3] = 1e-3 * jc->iJ * knee_torque(jc, y[2], y[3], vc->Fmax * a * mu);
    } else {
        dy[2] = dy[3] = 0.0;
    }
}

/* One RK4 step of h at the held input u. */
HOT void velt_step(const vconst *vc, const jconst *jc, double u, double y[4], double h)
{
    double d1[4], d2[4], d3[4], d4[4], yt[4];
    velt_rhs(vc, jc, u, y, d1);
    for (int i = 0; i < 4; i++)
        yt[i] = y[i] + 0.5 * h * d1[i];
    velt_rhs(vc, jc, u, yt, d2);
    for (int i = 0; i < 4; i++)
        yt[i] = y[i] + 0.5 * h * d2[i];
    velt_rhs(vc, jc, u, yt, d3);
    for (int i = 0; i < 4; i++)
        yt[i] = y[i] + h * d3[i];
    velt_rhs(vc, jc, u, yt, d4);
    const double h6 = h * (1.0 / 6.0);
    for (int i = 0; i < 4; i++)
        y[i] += h6 * (d1[i] + 2.0 * d2[i] + 2.0 * d3[i] + d4[i]);
}

/* Integrate s to t (>= s->t_ms): steps of at most dt_max and the joint's
 * limits, ending where the held input drops to 0. */
static int velt_advance(fes_sim *s, double t)
{
    vconst vc;
    jconst jc;
    vconst_load(&vc, s);
    jconst_load(&jc, s);
    double y[4] = {s->act, s->mu, s->theta_rad, s->omega_rad_s};
    double now = s->t_ms;
    size_t steps = 0;
    while (t > now) {
        if (s->u_held != 0.0 && !(s->u_until_ms > now))
            s->u_held = 0.0;
        double end = t;
        const int drop = s->u_held != 0.0 && s->u_until_ms < t;
        if (drop)
            end = s->u_until_ms;
        while (end > now) {
            const double span = end - now;
            double hmax = vc.dt_max, hj = joint_step_ms(&jc, y[2]);
            if (hj < hmax)
                hmax = hj;
            const double tk = jc.nkinks ? kink_time_ms(&jc, y[2], y[3]) : FES_INF;
            double h;
            if (tk < hmax && tk < span)
                h = tk > KINK_STEP_MS ? tk : KINK_STEP_MS;
            else
                h = span <= hmax * (1.0 + 1e-12) ? span : span / ceil(span / hmax);
            if (h >= span)
                h = span;
            velt_step(&vc, &jc, s->u_held, y, h);
            steps++;
            now = h == span ? end : now + h;
        }
        if (drop)
            s->u_held = 0.0;
    }
    s->act = y[0];
    s->mu = y[1];
    s->theta_rad = y[2];
    s->omega_rad_s = y[3];
    s->F = vc.Fmax * y[0] * y[1];
    if (t > s->t_ms)
        s->t_ms = t;
    s->n_steps += steps;
    return isfinite(s->F) && isfinite(y[2]) && isfinite(y[3]) ? FES_OK : FES_FAIL(FES_ERANGE);
}

int fes_veltink_pulse_(fes_sim *s, double current_ma, double until_ms)
{
    const double t = s->t_ms;
    double until = FES_INF;
    if (s->n_pulses > 0) {
        if (!(t > s->t_prev_ms))
            return FES_FAIL(FES_EINVAL);
        until = t + (t - s->t_prev_ms);
    }
    if (!isnan(until_ms) && until_ms < until)
        until = until_ms;
    s->u_held = fes_veltink_input(&s->p.veltink, current_ma);
    s->u_until_ms = until;
    s->t_prev_ms = t;
    s->n_pulses++;
    return FES_OK;
}

/* The current [mA] of a pulse: its own, or alpha x i_ident. */
static double velt_current(const fes_sim *s, double alpha, double current_ma)
{
    return isnan(current_ma) ? alpha * s->i_ident_ma : current_ma;
}

/* Veltink's fes_knee_run_to_: the pulses of a lazy train's periodic
 * segments hold their current to the segment's end. */
static int velt_run_to(fes_sim *s, const fes_train *tr, size_t *next, fes_train_cursor *cur,
                       double t)
{
    int rc;
    if (tr) {
        while (*next < tr->n && tr->t_ms[*next] <= t) {
            if ((rc = velt_advance(s, tr->t_ms[*next])) < 0)
                return rc;
            const double c = tr->current_ma ? tr->current_ma[*next] : FES_NAN;
            fes_veltink_pulse_(s, velt_current(s, tr->alpha[*next], c), FES_NAN);
            (*next)++;
        }
    } else if (cur) {
        while (cur->t_ms <= t) {
            if ((rc = velt_advance(s, cur->t_ms)) < 0)
                return rc;
            const fes_train_part *pt = &cur->lz->part[cur->part];
            /* a cft/vft/dft segment: its current for its whole duration
             * (lim_ms is the duration less 1e-12 of it) */
            fes_veltink_pulse_(s, velt_current(s, cur->alpha, cur->current_ma), FES_NAN);
            if (pt->periodic) /* not the interval rule */
                s->u_until_ms = pt->t0_ms + pt->lim_ms;
            fes_train_cursor_next(cur);
        }
    }
    return velt_advance(s, t);
}

/* The state of a coupled run, loaded from and stored to a fes_sim. */
typedef struct krun {
    kconst kc;
    jconst jc;
    kern k;
    double th, om;
} krun;

static void krun_load(krun *r, const fes_sim *s)
{
    kconst_load(&r->kc, s);
    jconst_load(&r->jc, s);
    kern_load(&r->k, s);
    r->th = s->theta_rad;
    r->om = s->omega_rad_s;
}

static void krun_store(const krun *r, fes_sim *s)
{
    kern_store(&r->k, s);
    s->theta_rad = r->th;
    s->omega_rad_s = r->om;
}

static int krun_finite(const krun *r)
{
    return kern_finite(&r->k, r->kc.itc) && isfinite(r->th) && isfinite(r->om);
}

int fes_knee_advance_(fes_sim *s, double t_ms)
{
    if (s->p.family == FES_FAMILY_VELTINK)
        return velt_advance(s, t_ms);
    krun r;
    krun_load(&r, s);
    knee_advance(&r.k, &r.kc, &r.jc, &r.th, &r.om, t_ms);
    krun_store(&r, s);
    return krun_finite(&r) ? FES_OK : FES_FAIL(FES_ERANGE);
}

/* Deliver the pulses of the train (or the lazy train's cursor) up to and
 * including t, then integrate to t. */
static void krun_play(krun *r, const fes_train *tr, size_t *next, fes_train_cursor *cur,
                      const fes_params *p, double t)
{
    if (tr) {
        while (*next < tr->n && tr->t_ms[*next] <= t) {
            knee_advance(&r->k, &r->kc, &r->jc, &r->th, &r->om, tr->t_ms[*next]);
            kpulse(&r->k, &r->kc, fes_train_pulse_scale(tr, *next, p),
                   fes_train_pulse_width(tr, *next));
            (*next)++;
        }
    } else if (cur) {
        while (cur->t_ms <= t) {
            knee_advance(&r->k, &r->kc, &r->jc, &r->th, &r->om, cur->t_ms);
            double scale = !isnan(cur->current_ma) && p->has_recruitment
                               ? fes_recruit_lambda(&p->recruitment, cur->current_ma)
                               : cur->alpha;
            kpulse(&r->k, &r->kc, scale, cur->width_us);
            fes_train_cursor_next(cur);
        }
    }
    knee_advance(&r->k, &r->kc, &r->jc, &r->th, &r->om, t);
}

int fes_knee_run_to_(fes_sim *s, const fes_train *tr, size_t *next, fes_train_cursor *cur,
                     double t_ms)
{
    if (s->p.family == FES_FAMILY_VELTINK)
        return velt_run_to(s, tr, next, cur, t_ms);
    krun r;
    krun_load(&r, s);
    krun_play(&r, tr, next, cur, &s->p, t_ms);
    krun_store(&r, s);
    return krun_finite(&r) ? FES_OK : FES_FAIL(FES_ERANGE);
}

/* fes_knee_eval_ for Veltink's family (cn receives the activation). */
static int velt_eval(const fes_sim *s0, const fes_train *tr, const double *t_ms, size_t n,
                     double *force_n, double *cn, const double *data, double offset,
                     double limit, double *sse)
{
    fes_sim s = *s0;
    size_t next = 0;
    double acc = sse ? *sse : 0.0;
    for (size_t i = 0; i < n; i++) {
        double f = 0.0, c = 0.0;
        if (t_ms[i] >= 0) {
            int rc = velt_run_to(&s, tr, &next, NULL, t_ms[i]);
            if (rc < 0)
                return rc;
            f = s.F;
            c = s.act;
        }
        if (sse) {
            const double d = (f + offset) - data[i];
            acc += d * d;
            if (acc > limit)
                break;
        } else {
            force_n[i] = f;
            if (cn)
                cn[i] = c;
        }
    }
    if (sse)
        *sse = acc;
    return FES_OK;
}

int fes_knee_eval_(const fes_sim *s0, const fes_train *tr, const double *t_ms, size_t n,
                   double *force_n, double *cn, const double *data, double offset, double limit,
                   double *sse)
{
    if (s0->p.family == FES_FAMILY_VELTINK)
        return velt_eval(s0, tr, t_ms, n, force_n, cn, data, offset, limit, sse);
    krun r;
    krun_load(&r, s0);
    size_t next = 0;
    double acc = sse ? *sse : 0.0;
    for (size_t i = 0; i < n; i++) {
        double f = 0.0, c = 0.0;
        if (t_ms[i] >= 0) {
            krun_play(&r, tr, &next, NULL, &s0->p, t_ms[i]);
            f = r.k.F;
            c = r.k.c;
        }
        if (sse) {
            const double d = (f + offset) - data[i];
            acc += d * d;
            if (acc > limit) {
                *sse = acc;
                return FES_OK;
            }
        } else {
            force_n[i] = f;
            if (cn)
                cn[i] = c;
        }
    }
    if (sse)
        *sse = acc;
    return krun_finite(&r) ? FES_OK : FES_FAIL(FES_ERANGE);
}

int fes_sim_set_i_ident(fes_sim *s, double i_ident_ma)
{
    if (!(isfinite(i_ident_ma) && i_ident_ma >= 0))
        return FES_FAIL(FES_EINVAL);
    s->i_ident_ma = i_ident_ma;
    return FES_OK;
}

double fes_sim_activation(const fes_sim *s) { return s->act; }

double fes_sim_fitness(const fes_sim *s) { return s->mu; }

int fes_sim_hold_angle(fes_sim *s, double theta_deg)
{
    if (s->p.has_joint || !(isnan(theta_deg) || fabs(theta_deg) <= 180.0))
        return FES_FAIL(FES_EINVAL);
    s->hold_deg = theta_deg;
    return FES_OK;
}

double fes_sim_theta_deg(const fes_sim *s)
{
    if (s->p.has_joint)
        return s->theta_rad * FES_DEG_PER_RAD;
    if (s->p.has_angle)
        return isnan(s->hold_deg) ? s->p.angle.theta_ref_deg : s->hold_deg;
    return 0.0;
}

double fes_sim_omega_deg_s(const fes_sim *s)
{
    return s->p.has_joint ? s->omega_rad_s * FES_DEG_PER_RAD : 0.0;
}

double fes_sim_torque_nm(const fes_sim *s)
{
    return s->p.has_joint ? fes_joint_moment_arm_m(&s->p.joint, s->theta_rad) * s->F : 0.0;
}
