/*
 * bench_study.c - the figures behind docs/study.md: five-minute fatiguing
 * sessions (speed, and accuracy against GSL's rk8pd at 1e-12 for both R0
 * rules), five minutes of closed-loop control under fatigue, and the staged
 * fatigue fit on a three-minute recording (speed, accuracy, and how well its
 * standard errors describe the spread of the estimates over noise seeds).
 * One thread throughout (OMP_WAIT_POLICY=PASSIVE when others share the
 * machine).
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes/stats.h"
#include "fes/study.h"
#include "fes/study_protocol.h"
#include "fes/subject.h"
#include "ref_ding.h"

#define FIVE_MIN 300001

static double T[FIVE_MIN], F[FIVE_MIN], R[FIVE_MIN];

/* n bursts of 1 s CFT30 and 1 s of rest, the study's protocol */
static fes_train *on_off(size_t n)
{
    fes_train *tr = fes_train_alloc();
    fes_protocol_on_off(tr, n, 1.0, NULL);
    return tr;
}

static void bench_session(const char *preset, int follows)
{
    fes_params p;
    fes_params_preset(preset, &p);
    p.has_fatigue = 1;
    fes_fatigue_default(&p.fatigue);
    p.fatigue.r0_follows_km = follows;
    fes_train *tr = on_off(150);
    for (size_t k = 0; k < FIVE_MIN; k++)
        T[k] = (double)k;
    double times[7];
    for (int b = 0; b < 7; b++) {
        double t0 = bench_now_s();
        fes_sim_eval(&p, tr, 0, T, FIVE_MIN, F, NULL, NULL);
        times[b] = bench_now_s() - t0;
    }
    double t0 = bench_now_s();
    ref_ding_eval(&p, tr, T, FIVE_MIN, R, NULL, 1e-12);
    double ref_s = bench_now_s() - t0, err = fes_max_abs_diff(F, R, FIVE_MIN);
    printf("session %-8s 5 min 1 s on/1 s off CFT30, r0_follows_km %d: %.1f ms (median of 7), "
           "max |F - rk8pd| %.2e N over 300001 samples (rk8pd %.1f s)\n",
           preset, follows, bench_median(times, 7) * 1e3, err, ref_s);
    fes_train_free(tr);
}

/* Max |fes - rk8pd| over the 1 ms grid of tr. */
static double max_err(const fes_params *p, const fes_train *tr)
{
    size_t n = (size_t)tr->end_ms + 1;
    for (size_t k = 0; k < n; k++)
        T[k] = (double)k;
    fes_sim_eval(p, tr, 0, T, n, F, NULL, NULL);
    ref_ding_eval(p, tr, T, n, R, NULL, 1e-12);
    return fes_max_abs_diff(F, R, n);
}

static fes_train *repeat(const char *segment, size_t times)
{
    fes_train *tr = fes_train_alloc();
    for (size_t i = 0; i < times; i++)
        fes_train_parse(tr, segment, NULL, NULL, NULL);
    return tr;
}

/* Other trains and the extensions together, against rk8pd. */
static void bench_accuracy(void)
{
    fes_params p;
    fes_params_preset("ding2003-fatigue", &p);
    static const struct {
        const char *segment;
        size_t times;
    } trains[] = {{"dft50:800,rest:700", 20}, {"vft40:1000,rest:1000", 20},
                  {"cft10:20000,rest:1000", 1}, {"cft20:60000,rest:2000", 1}};
    for (size_t i = 0; i < sizeof trains / sizeof trains[0]; i++) {
        fes_train *tr = repeat(trains[i].segment, trains[i].times);
        for (int follows = 1; follows >= 0; follows--) {
            p.fatigue.r0_follows_km = follows;
            printf("accuracy ding2003-fatigue, %zu x %s (%.0f s), r0_follows_km %d: max |F - "
                   "rk8pd| %.2e N\n",
                   trains[i].times, trains[i].segment, 1e-3 * tr->end_ms, follows,
                   max_err(&p, tr));
        }
        fes_train_free(tr);
    }
    /* currents: sawtooth ramps 10 .. 157.5 mA (lambda 0 below 17 mA), with
     * the recruitment curve alone and with fatigue too */
    fes_train *cft = repeat("cft25:1500,rest:1000", 24), *ramp = fes_train_alloc();
    for (size_t i = 0; i < cft->n; i++)
        fes_train_add_pulse(ramp, cft->t_ms[i], 1.0, 10.0 + 2.5 * (double)(i % 60), NULL);
    fes_train_set_end(ramp, cft->end_ms, NULL);
    fes_params_preset("hmed2018", &p);
    printf("accuracy hmed2018, current ramps 10-157.5 mA (60 s): max |F - rk8pd| %.2e N\n",
           max_err(&p, ramp));
    p.has_fatigue = 1;
    fes_fatigue_default(&p.fatigue);
    for (int follows = 1; follows >= 0; follows--) {
        p.fatigue.r0_follows_km = follows;
        printf("accuracy hmed2018 + fatigue, current ramps (60 s), r0_follows_km %d: max |F - "
               "rk8pd| %.2e N\n",
               follows, max_err(&p, ramp));
    }
    fes_train_free(cft);
    fes_train_free(ramp);
}

static void bench_control(void)
{
    fes_params p;
    fes_params_preset("paper", &p);
    p.has_fatigue = 1;
    fes_fatigue_default(&p.fatigue);
    fes_control_options o;
    fes_control_options_init(&o);
    o.pulse_width_us = 500;
    fes_hold_options h;
    fes_hold_options_init(&h);
    h.target_n = 100;
    fes_endurance_result r;
    double times[5];
    for (int b = 0; b < 5; b++) {
        double t0 = bench_now_s();
        fes_endurance_run(&p, 300000.0, &o, &h, &r, NULL, NULL, NULL);
        times[b] = bench_now_s() - t0;
    }
    printf("control 5 min under fatigue (100 N, T 20 ms, 15000 pulses, 300001 samples, hold "
           "test): %.1f ms (median of 5); held %.1f s\n",
           bench_median(times, 5) * 1e3, 1e-3 * r.hold.held_ms);
}

/* The truth of a subject, in the order of fes_subject_free. */
static void truth_vector(const fes_params *p, double x[FES_SUBJECT_NFREE])
{
    for (int k = 0; k < FES_SUBJECT_NFREE; k++)
        x[k] = fes_subject_value(p, fes_subject_free[k]);
}

/* The subject of tests/test_study.c and tests/cli/fatigue.sh. */
static void subject(fes_params *p, double x[8])
{
    fes_subject_test(p);
    truth_vector(p, x);
}

/* The subject of fes study: the paper's muscle, fatigue rates 1.5, 1.43,
 * 1.58 and 0.71 times Ding's typical ones. */
static void subject_paper(fes_params *p, double x[8])
{
    fes_params paper;
    fes_params_preset("paper", &paper);
    fes_subject_study(&paper, p);
    truth_vector(p, x);
}

typedef struct fit_out {
    double x[8], se[8];
    int flags[8];
    double G, sec;
    size_t evals;
} fit_out;

/* Fit a subject from a recording of n_on bursts with noise seed, starting
 * from ding2003-fatigue; fresh_ms 0 is the one-stage search (iters
 * iterations). */
static void fit_once(int paper, size_t n_on, unsigned long seed, size_t runs, double fresh_ms,
                     size_t iters, fit_out *out)
{
    fes_params truth, start;
    double want[8];
    if (paper)
        subject_paper(&truth, want);
    else
        subject(&truth, want);
    fes_subject_start(&truth, &start);
    fes_train *tr = on_off(n_on);
    size_t n = fes_subject_samples(tr);
    fes_subject_record(&truth, tr, seed, 2.0, T, F, n, NULL);
    fes_ident *id = fes_ident_alloc();
    fes_ident_set_model(id, &start, NULL);
    fes_ident_set_free(id, fes_subject_free, FES_SUBJECT_NFREE, NULL);
    fes_ident_add_record(id, "bench", tr, T, F, n, NULL);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.n_threads = 1;
    o.runs = runs;
    o.fresh_ms = fresh_ms;
    o.iters = iters;
    fes_fit_result r;
    double t0 = bench_now_s();
    fes_fit(id, &o, &r, NULL);
    out->sec = bench_now_s() - t0;
    for (int k = 0; k < 8; k++) {
        out->x[k] = r.x[k];
        out->se[k] = r.se[k];
        out->flags[k] = r.flags[k];
    }
    out->G = r.G;
    out->evals = r.evals;
    fes_fit_result_release(&r);
    fes_ident_free(id);
    fes_train_free(tr);
}

static double worst_error(const fit_out *f, const double want[8])
{
    double w = 0;
    for (int k = 0; k < 8; k++)
        w = fmax(w, fabs(f->x[k] - want[k]) / fabs(want[k]));
    return 100 * w;
}

static void bench_identify(void)
{
    double want[8], want_p[8];
    fes_params truth;
    subject(&truth, want);
    subject_paper(&truth, want_p);
    fit_out f;
    fit_once(0, 90, 3, 10, FES_FIT_FRESH_MS_DEFAULT, 100, &f);
    printf("identify 8 parameters, 3 min recording (180001 samples, 2 N noise), staged fit, "
           "10 runs: %.2f s, %zu evaluations, G %.4f N^2; worst error %.3f %%\n",
           f.sec, f.evals, f.G, worst_error(&f, want));
    /* the one-stage search at a tenth of the budget, for scale */
    fit_once(0, 10, 3, 2, 0.0, 30, &f);
    printf("identify 20 s recording, one stage (fresh_ms 0), 2 runs x 30 iterations: %.2f s, "
           "%zu evaluations, G %.4f N^2; worst error %.1f %%\n",
           f.sec, f.evals, f.G, worst_error(&f, want));
    fit_once(0, 10, 3, 2, FES_FIT_FRESH_MS_DEFAULT, 100, &f);
    printf("identify 20 s recording, staged, 2 runs x 100 iterations: %.2f s, %zu evaluations, "
           "G %.4f N^2; worst error %.2f %%\n",
           f.sec, f.evals, f.G, worst_error(&f, want));
    /* what recordings of the study's subject determine: the standard error
     * in % of each value, and the flags (b bound, s large se, c correlated,
     * u undetermined) */
    static const size_t lengths[] = {2, 5, 15, 45, 90};
    for (size_t i = 0; i < sizeof lengths / sizeof lengths[0]; i++) {
        fit_once(1, lengths[i], 1, 3, FES_FIT_FRESH_MS_DEFAULT, 100, &f);
        printf("identify the study's subject, %3zu s recording: se %% of value", 2 * lengths[i]);
        for (int k = 0; k < 8; k++) {
            char fl[8] = "";
            size_t u = 0;
            for (int b = 0; b < 4; b++)
                if (f.flags[k] & (1 << b))
                    fl[u++] = "bscu"[b];
            fl[u] = '\0';
            printf(" %s %.3g%s%s", fes_iparam_names[fes_subject_free[k]], 100 * f.se[k] / fabs(f.x[k]),
                   u ? "/" : "", fl);
        }
        printf("; worst error %.2f %%\n", worst_error(&f, want_p));
    }
    /* the spread of the estimates over 12 seeds against the reported errors
     * (20 s recordings, 3 runs each) */
    enum { SEEDS = 12 };
    fit_out est[SEEDS];
    for (int s = 0; s < SEEDS; s++)
        fit_once(0, 10, (unsigned long)s + 1, 3, FES_FIT_FRESH_MS_DEFAULT, 100, &est[s]);
    printf("identify 20 s recordings, 12 noise seeds: sd of the estimates / mean standard "
           "error:");
    for (int k = 0; k < 8; k++) {
        double x[SEEDS], se[SEEDS], m, sd, e, unused;
        for (int s = 0; s < SEEDS; s++) {
            x[s] = est[s].x[k];
            se[s] = est[s].se[k];
        }
        fes_mean_sd(x, SEEDS, 1, &m, &sd);
        fes_mean_sd(se, SEEDS, 1, &e, &unused);
        printf(" %s %.2f", fes_iparam_names[fes_subject_free[k]], sd / e);
    }
    printf("\n");
}

int main(void)
{
    bench_session("ding2003", 1);
    bench_session("ding2003", 0);
    bench_session("paper", 1);
    bench_accuracy();
    bench_control();
    bench_identify();
    return 0;
}
