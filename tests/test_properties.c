/*
 * test_properties.c - the controller's safety invariants as property tests
 * over the full closed loop (fes_control_*), for thousands of random but
 * valid sessions (seeded: a failure names its case, which replays alone
 * with FES_PROPERTY_CASE=N).
 *
 * A case draws a muscle (Ding's parameters over wide ranges, with and
 * without fatigue, with and without a recruitment curve), gains (from tiny
 * to absurd, so the output saturates and the arithmetic may overflow), a
 * reference (constant, a staircase, or file-like knots with steps and
 * ramps), a period, limits (alpha_min, alpha_max up to what I_max allows,
 * a rate limit, a soft start), anti-windup and derivative variants,
 * measurement noise, a delay, and sometimes a broken sensor. Then, at every
 * pulse:
 *  - alpha_cmd (the PID's output) is finite, within [alpha_min, upper(k)]
 *    (upper(k) the soft-start ramp, alpha_max after it) and within rate_max
 *    of the previous command (alpha_min before the first);
 *  - the delivered alpha is the command of pulse k - d (0 for the first d);
 *  - the current is finite, >= 0, and never above I_max (alpha_max is at
 *    most fes_ctl_alpha_max_for(I_max)); with a recruitment curve
 *    within [0, I_max] whatever the curve;
 *  - from a NaN or infinite measurement on (a broken sensor), or an
 *    arithmetic overflow, stimulation is off at once: that pulse and every
 *    later one deliver alpha 0 and 0 mA, whatever the delay line held,
 *    even with alpha_min > 0; a sensor that cannot measure at all (returns
 *    < 0) ends the session at that pulse with FES_EBADFUNC and no pulse is
 *    delivered there or after;
 * and at every grid sample the force is finite and the alpha and current
 * shown are those of the last pulse. The metrics agree (alpha_max,
 * current_max, the fault and its pulse). One fes_control serves every
 * case, so a session must not inherit anything from the one before (a
 * noise-free session used to add the previous session's noise).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/control.h"
#include "fes/model.h"
#include "fes_internal.h"
#include "test_util.h"

/* ---- a small seeded generator (splitmix64): the same cases everywhere ---- */

static uint64_t rng_state;

static uint64_t next_u64(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uni(double lo, double hi)
{
    return lo + (hi - lo) * ((double)(next_u64() >> 11) * 0x1.0p-53);
}

static double logu(double lo, double hi) { return exp(uni(log(lo), log(hi))); }

static int chance(double p) { return uni(0, 1) < p; }

static size_t pick(size_t n) { return (size_t)(next_u64() % n); }

/* ---- one case ---- */

typedef enum sensor_kind { SENSOR_NONE, SENSOR_NAN, SENSOR_INF, SENSOR_ABORT } sensor_kind;

typedef struct sensor {
    sensor_kind kind;
    size_t k_bad;  /* first pulse with a bad measurement */
    int stays;     /* 1: bad from k_bad on; 0: only at k_bad */
} sensor;

static int sensor_fn(size_t k, double t_ms, double force_n, void *ctx, double *measured_n)
{
    (void)t_ms;
    const sensor *s = ctx;
    *measured_n = force_n;
    int bad = k == s->k_bad || (s->stays && k > s->k_bad);
    if (!bad)
        return 0;
    switch (s->kind) {
    case SENSOR_NAN: *measured_n = FES_NAN; return 0;
    case SENSOR_INF: *measured_n = k % 2 ? FES_INF : -FES_INF; return 0;
    case SENSOR_ABORT: return -1; /* no measurement at all */
    default: return 0;
    }
}

typedef struct scenario {
    fes_params p;
    fes_ref *ref;
    fes_control_options o;
    sensor sens;
    char what[512];
} scenario;

static void draw_muscle(fes_params *p)
{
    memset(p, 0, sizeof *p);
    p->A = logu(0.1, 30);
    p->tau1_ms = logu(2, 400);
    p->tau2_ms = chance(0.1) ? 0.0 : logu(1, 800);
    p->Km = logu(0.005, 5);
    p->R0 = chance(0.5) ? p->Km + FES_R0_KM_OFFSET : uni(1, 6);
    p->tau_c_ms = logu(4, 150);
    if (chance(0.3)) {
        p->has_fatigue = 1;
        fes_fatigue_default(&p->fatigue);
        /* Ding's signs (A and tau1 fall and rise with force), wide magnitudes */
        p->fatigue.alpha_A = -logu(1e-9, 2e-6);
        p->fatigue.alpha_tau1 = logu(1e-7, 1e-4);
        p->fatigue.alpha_Km = logu(1e-10, 1e-7);
        p->fatigue.tau_fat_ms = logu(1e4, 1e6);
        p->fatigue.r0_follows_km = chance(0.5);
    }
    if (chance(0.3)) {
        p->has_recruitment = 1;
        p->recruitment.ar = logu(0.2, 3);
        p->recruitment.bs_per_ma = logu(0.005, 0.2);
        p->recruitment.Is_ma = uni(0, 120);
        p->recruitment.cr = uni(-0.5, 1.5);
    }
}

static void draw_reference(fes_ref *ref, char *what, size_t n)
{
    fes_ref_clear(ref);
    double total = 0;
    switch (pick(3)) {
    case 0: {
        double v = uni(0, 250), d = uni(100, 1200);
        assert_int_equal(fes_ref_add_hold(ref, v, d, NULL), FES_OK);
        snprintf(what, n, "constant %.6g@%.6g", v, d);
        break;
    }
    case 1: {
        size_t pieces = 2 + pick(5);
        for (size_t i = 0; i < pieces; i++) {
            double d = uni(50, 400);
            total += d;
            assert_int_equal(fes_ref_add_hold(ref, uni(0, 250), d, NULL), FES_OK);
        }
        snprintf(what, n, "staircase of %zu pieces over %.6g ms", pieces, total);
        break;
    }
    default: {
        /* what a reference file gives: knots at increasing times, some
         * sharing a time (a step), linear between */
        size_t knots = 2 + pick(12);
        double t = chance(0.5) ? 0.0 : uni(0, 100);
        for (size_t i = 0; i < knots; i++) {
            assert_int_equal(fes_ref_add_knot(ref, t, uni(0, 250), NULL), FES_OK);
            if (!chance(0.25) || i == knots - 1 || (i > 0 && ref->t_ms[ref->n - 2] == t))
                t += uni(1, 250);
        }
        if (!(ref->end_ms > 0))
            assert_int_equal(fes_ref_add_knot(ref, ref->end_ms + 100, 50, NULL), FES_OK);
        snprintf(what, n, "%zu knots over %.6g ms", ref->n, ref->end_ms);
        break;
    }
    }
}

static void draw_case(scenario *sc)
{
    draw_muscle(&sc->p);
    char ref_what[128];
    draw_reference(sc->ref, ref_what, sizeof ref_what);
    fes_control_options *o = &sc->o;
    fes_control_options_init(o);
    o->period_ms = logu(4, 60);
    o->i_ident_ma = uni(15, 90);
    o->i_max_ma = uni(20, 160);
    static const double gain_scale[] = {1e-3, 0.1, 1, 100, 1e200, 1e306};
    double gs = gain_scale[pick(6)];
    o->gains.Kp = chance(0.1) ? 0.0 : gs * logu(1e-3, 1);
    o->gains.Ki = chance(0.2) ? 0.0 : gs * logu(1e-5, 0.1);
    o->gains.Kd = chance(0.2) ? 0.0 : gs * logu(1e-4, 1);
    fes_pid_options *po = &o->pid;
    double top = fes_ctl_alpha_max_for(&sc->p, o->i_ident_ma, o->i_max_ma);
    if (!(top > 0.01)) {
        /* a curve that gives (almost) nothing at I_max: no controller range */
        sc->p.has_recruitment = 0;
        top = fes_ctl_alpha_max_for(&sc->p, o->i_ident_ma, o->i_max_ma);
    }
    po->alpha_min = chance(0.6) ? 0.0 : uni(0, 0.4) * top;
    po->alpha_max = chance(0.5) ? top : uni(po->alpha_min + 1e-3 * top, top);
    if (!(po->alpha_max > po->alpha_min)) {
        po->alpha_min = 0;
        po->alpha_max = top;
    }
    po->anti_windup = (fes_pid_anti_windup)pick(3);
    po->derivative = (fes_pid_derivative)pick(2);
    po->kb = uni(0.05, 1);
    po->rate_max = chance(0.5) ? 0.0 : logu(1e-3, 1) * top;
    po->soft_start_pulses = chance(0.6) ? 0 : 1 + pick(30);
    o->noise_sd_n = chance(0.5) ? 0.0 : logu(0.01, 30);
    o->noise_seed = next_u64();
    o->delay_pulses = chance(0.6) ? 0 : pick(4);
    if ((double)o->delay_pulses > floor(sc->ref->end_ms / o->period_ms))
        o->delay_pulses = 0; /* at most the session's pulses */
    sc->sens.kind = chance(0.75) ? SENSOR_NONE : (sensor_kind)(1 + pick(3));
    sc->sens.k_bad = pick(60);
    sc->sens.stays = chance(0.5);
    o->sensor = sc->sens.kind == SENSOR_NONE ? NULL : sensor_fn;
    o->sensor_ctx = &sc->sens;
    snprintf(sc->what, sizeof sc->what,
             "A %.4g tau1 %.4g tau2 %.4g Km %.4g R0 %.4g tau_c %.4g%s%s; %s; T %.4g ms; "
             "gains %.3g %.3g %.3g; alpha [%.4g, %.4g] top %.4g; aw %d der %d kb %.3g "
             "rate %.3g soft %zu; I %.4g/%.4g mA; noise %.3g; delay %zu; sensor %d at %zu%s",
             sc->p.A, sc->p.tau1_ms, sc->p.tau2_ms, sc->p.Km, sc->p.R0, sc->p.tau_c_ms,
             sc->p.has_fatigue ? " fatigue" : "", sc->p.has_recruitment ? " recruitment" : "",
             ref_what, o->period_ms, o->gains.Kp, o->gains.Ki, o->gains.Kd, po->alpha_min,
             po->alpha_max, top, (int)po->anti_windup, (int)po->derivative, po->kb,
             po->rate_max, po->soft_start_pulses, o->i_ident_ma, o->i_max_ma, o->noise_sd_n,
             o->delay_pulses, (int)sc->sens.kind, sc->sens.k_bad,
             sc->sens.stays ? " on" : "");
}

/* The soft-start ramp: alpha_min + (alpha_max - alpha_min) k / N for k < N. */
static double upper_of(const fes_pid_options *po, size_t k)
{
    if (k >= po->soft_start_pulses)
        return po->alpha_max;
    return po->alpha_min +
           (po->alpha_max - po->alpha_min) * ((double)k / (double)po->soft_start_pulses);
}

#define CHECK(cond, ...)                                                           \
    do {                                                                           \
        if (!(cond)) {                                                             \
            char msg_[1024];                                                        \
            snprintf(msg_, sizeof msg_, __VA_ARGS__);                              \
            fail_msg("case %zu: %s\n  (%s)", ci, msg_, sc->what);               \
        }                                                                          \
    } while (0)

typedef struct tally {
    size_t cases, pulses, faults_input, faults_overflow, aborts, saturated, soft, delayed;
} tally;

static void run_case(size_t ci, scenario *sc, fes_control *c, tally *t)
{
    const fes_control_options *o = &sc->o;
    const fes_pid_options *po = &o->pid;
    fes_error err;
    int rc = fes_control_set(c, &sc->p, sc->ref, o, &err);
    CHECK(rc == FES_OK, "fes_control_set: %s", err.msg);
    double *cmds = calloc(fes_control_n_pulses(c) + 1, sizeof *cmds);
    assert_non_null(cmds);
    double cmd_prev = po->alpha_min, alpha_last = 0, current_last = 0, eps = 1e-12;
    double i_top = sc->p.has_recruitment ? o->i_max_ma : po->alpha_max * o->i_ident_ma;
    size_t fault_k = SIZE_MAX, n_pulses = 0;
    fes_pid_fault fault = FES_PID_FAULT_NONE;
    fes_control_event ev;
    while ((rc = fes_control_next(c, &ev)) == FES_CONTINUE) {
        if (ev.kind == FES_CONTROL_EVENT_SAMPLE) {
            const fes_control_sample *s = &ev.sample;
            CHECK(isfinite(s->force_n) && isfinite(s->stim), "sample at %g ms: force %g",
                  s->t_ms, s->force_n);
            CHECK(s->alpha == alpha_last && s->current_ma == current_last,
                  "sample at %g ms shows alpha %g, current %g; the last pulse had %g, %g",
                  s->t_ms, s->alpha, s->current_ma, alpha_last, current_last);
            continue;
        }
        const fes_control_pulse *q = &ev.pulse;
        size_t k = q->k;
        CHECK(k == n_pulses, "pulse %zu after %zu pulses", k, n_pulses);
        n_pulses++;
        t->pulses++;
        CHECK(isfinite(q->alpha_cmd) && isfinite(q->alpha) && isfinite(q->current_ma) &&
                  isfinite(q->scale),
              "pulse %zu: alpha_cmd %g alpha %g current %g scale %g", k, q->alpha_cmd,
              q->alpha, q->current_ma, q->scale);
        /* without noise or a sensor the controller sees the true force (the
         * object is reused across cases: nothing of an earlier session may
         * leak into this one) */
        if (o->noise_sd_n == 0 && !o->sensor)
            CHECK(q->measured_n == q->force_n, "pulse %zu: measured %.17g, the force is %.17g",
                  k, q->measured_n, q->force_n);
        int bad_input = !isfinite(q->measured_n);
        if (fault_k == SIZE_MAX && q->faulted) {
            fault_k = k;
            fault = bad_input ? FES_PID_FAULT_INPUT : FES_PID_FAULT_OVERFLOW;
        }
        CHECK(!bad_input || q->faulted, "pulse %zu: measurement %g did not trip the latch", k,
              q->measured_n);
        if (fault_k != SIZE_MAX) {
            /* off at once, latched, whatever the delay line held */
            CHECK(q->faulted && q->alpha_cmd == 0 && q->alpha == 0 && q->current_ma == 0 &&
                      q->scale == 0,
                  "pulse %zu after the fault at %zu: cmd %g alpha %g current %g", k, fault_k,
                  q->alpha_cmd, q->alpha, q->current_ma);
            cmds[k] = 0;
        } else {
            double up = upper_of(po, k);
            CHECK(q->alpha_cmd >= po->alpha_min && q->alpha_cmd <= up + eps * po->alpha_max,
                  "pulse %zu: command %.17g outside [%.17g, %.17g]", k, q->alpha_cmd,
                  po->alpha_min, up);
            CHECK(q->alpha_cmd <= po->alpha_max, "pulse %zu: command %.17g above alpha_max",
                  k, q->alpha_cmd);
            if (po->rate_max > 0)
                CHECK(fabs(q->alpha_cmd - cmd_prev) <= po->rate_max,
                      "pulse %zu: command %.17g moved %.17g from %.17g (rate %.17g)", k,
                      q->alpha_cmd, fabs(q->alpha_cmd - cmd_prev), cmd_prev, po->rate_max);
            cmds[k] = q->alpha_cmd;
            cmd_prev = q->alpha_cmd;
            double want = k < o->delay_pulses ? 0.0 : cmds[k - o->delay_pulses];
            CHECK(q->alpha == want, "pulse %zu: delivered %.17g, the command of pulse %zu "
                                    "was %.17g",
                  k, q->alpha, k - o->delay_pulses, want);
            if (po->soft_start_pulses && k < po->soft_start_pulses)
                t->soft++;
            if (q->alpha_cmd == po->alpha_max || q->alpha_cmd == po->alpha_min)
                t->saturated++;
            if (k < o->delay_pulses)
                t->delayed++;
        }
        CHECK(q->current_ma >= 0 && q->current_ma <= i_top * (1 + eps) &&
                  q->current_ma <= o->i_max_ma * (1 + eps),
              "pulse %zu: current %.17g mA above I_max %.17g (alpha %g)", k, q->current_ma,
              o->i_max_ma, q->alpha);
        CHECK(q->alpha > 0 || q->current_ma == 0, "pulse %zu: %g mA at alpha %g", k,
              q->current_ma, q->alpha);
        alpha_last = q->alpha;
        current_last = q->current_ma;
    }
    if (sc->sens.kind == SENSOR_ABORT && sc->sens.k_bad < fes_control_n_pulses(c)) {
        /* no measurement: the session ends at that pulse, nothing delivered there */
        CHECK(rc == FES_EBADFUNC, "a sensor abort at pulse %zu ended with %d", sc->sens.k_bad,
              rc);
        CHECK(n_pulses == sc->sens.k_bad, "%zu pulses delivered before the abort at %zu",
              n_pulses, sc->sens.k_bad);
        CHECK(fes_control_next(c, &ev) == FES_EBADFUNC, "the session went on after the abort");
        t->aborts++;
    } else {
        CHECK(rc == FES_OK, "the session ended with %d (%s)", rc, fes_strerror(rc));
        CHECK(n_pulses == fes_control_n_pulses(c), "%zu pulses of %zu", n_pulses,
              fes_control_n_pulses(c));
        if ((sc->sens.kind == SENSOR_NAN || sc->sens.kind == SENSOR_INF) &&
            sc->sens.k_bad < n_pulses)
            CHECK(fault_k != SIZE_MAX && fault_k <= sc->sens.k_bad,
                  "a bad measurement at pulse %zu left stimulation on", sc->sens.k_bad);
        fes_control_metrics m;
        assert_int_equal(fes_control_get_metrics(c, &m), FES_OK);
        CHECK(m.fault == fault, "metrics fault %d, seen %d", (int)m.fault, (int)fault);
        if (fault != FES_PID_FAULT_NONE)
            CHECK(m.fault_pulse == fault_k, "metrics fault pulse %zu, seen %zu", m.fault_pulse,
                  fault_k);
        if (n_pulses)
            CHECK(m.alpha_max <= po->alpha_max && m.current_max_ma <= o->i_max_ma * (1 + eps),
                  "metrics alpha_max %g current_max %g", m.alpha_max, m.current_max_ma);
        CHECK(isfinite(m.mse) && isfinite(m.iae), "metrics mse %g iae %g", m.mse, m.iae);
        if (fault == FES_PID_FAULT_INPUT)
            t->faults_input++;
        if (fault == FES_PID_FAULT_OVERFLOW)
            t->faults_overflow++;
    }
    free(cmds);
    t->cases++;
}

static void closed_loop_invariants_hold(void **state)
{
    (void)state;
    size_t n = (size_t)(3000.0 * fes_test_scale());
    if (n < 200)
        n = 200;
    const char *only = getenv("FES_PROPERTY_CASE");
    scenario sc;
    memset(&sc, 0, sizeof sc);
    sc.ref = fes_ref_alloc();
    fes_control *c = fes_control_alloc();
    assert_non_null(sc.ref);
    assert_non_null(c);
    tally t;
    memset(&t, 0, sizeof t);
    for (size_t i = 0; i < n; i++) {
        /* every case from its own seed, so one replays alone */
        rng_state = 0x5EEDull * 1000003ull + i;
        draw_case(&sc);
        if (only && strtoul(only, NULL, 10) != i)
            continue;
        run_case(i, &sc, c, &t);
    }
    print_message("properties: %zu cases, %zu pulses: %zu saturated commands, %zu in soft "
                  "starts, %zu delayed, %zu input faults, %zu overflow faults, %zu sensor "
                  "aborts\n",
                  t.cases, t.pulses, t.saturated, t.soft, t.delayed, t.faults_input,
                  t.faults_overflow, t.aborts);
    if (!only) {
        /* the draws reach every branch the invariants speak of */
        assert_true(t.faults_input > 0 && t.faults_overflow > 0 && t.aborts > 0);
        assert_true(t.saturated > 0 && t.soft > 0 && t.delayed > 0);
    }
    fes_control_free(c);
    fes_ref_free(sc.ref);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(closed_loop_invariants_hold),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
