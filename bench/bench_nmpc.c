/*
 * bench_nmpc.c - the predictive controller: its decision time per pulse
 * against the horizon (N = 5, 10, 20, 40; median, p99, max over repeated
 * staircase sessions), and the MSE table of the open-loop optimum, the NMPC
 * at the default horizon and weights, and the Table 1 PID, on the paper's
 * muscle and under +-30 % model error (A, tau1, Km).
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/control.h"
#include "fes/nmpc.h"
#include "fes/sim.h"

#define MAX_DEC 4000
#define TWO_PI 6.283185307179586
#define NAN_D ((double)NAN)

static double dec_us[MAX_DEC], cpu_us[MAX_DEC];

/* CPU time of this thread [s]: on a shared machine, the wall time of a
 * decision includes the time slices other processes took. */
static double cpu_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static fes_ref *make_ref(int kind)
{
    fes_ref *r = fes_ref_alloc();
    if (!r)
        return NULL;
    static const char *specs[] = {"80@1000,130@1000,180@1000", "80@1000", "120@1000",
                                  "150@1000"};
    if (kind < 4) {
        fes_ref_parse(r, specs[kind], NULL, NULL, NULL);
    } else if (kind == 4) {
        for (int i = 0; i <= 300; i++) {
            double t = 10.0 * i;
            fes_ref_add_knot(r, t, 100.0 + 40.0 * sin(TWO_PI * t / 1000.0), NULL);
        }
    } else {
        fes_ref_add_knot(r, 0.0, 0.0, NULL);
        fes_ref_add_knot(r, 1000.0, 120.0, NULL);
        fes_ref_add_knot(r, 3000.0, 120.0, NULL);
    }
    return r;
}
static const char *ref_names[] = {"staircase 80/130/180", "80 N 1 s", "120 N 1 s",
                                  "150 N 1 s", "sine 100+-40 N 1 Hz", "ramp 0-120 N, hold"};

/* One closed loop on fes_sim(plant); decision times appended to dec_us. */
static double nmpc_loop(const fes_params *model, const fes_params *plant, const fes_ref *r,
                        const fes_nmpc_options *o, size_t *nd)
{
    fes_nmpc *m = fes_nmpc_alloc();
    fes_sim s;
    if (!m || fes_nmpc_set(m, model, r, o, NULL) != FES_OK ||
        fes_sim_init(&s, plant, 0, NULL) != FES_OK) {
        fes_nmpc_free(m);
        return NAN_D;
    }
    double T = o->period_ms, D = r->end_ms, sum = 0.0;
    size_t ng = (size_t)floor(D) + 1, k = 0;
    for (size_t j = 0; j < ng; j++) {
        double tj = (double)j;
        while ((double)k * T < D && (double)k * T <= tj) {
            fes_sim_advance(&s, (double)k * T);
            double u, y = fes_sim_force(&s), c0 = cpu_now_s(), t0 = bench_now_s();
            fes_nmpc_decide(m, (double)k * T, y, &u);
            double us = (bench_now_s() - t0) * 1e6, cus = (cpu_now_s() - c0) * 1e6;
            if (nd && *nd < MAX_DEC) {
                cpu_us[*nd] = cus;
                dec_us[(*nd)++] = us;
            }
            fes_sim_pulse(&s, u);
            k++;
        }
        fes_sim_advance(&s, tj);
        double e = fes_ref_eval(r, tj) - fes_sim_force(&s);
        sum += e * e;
    }
    fes_nmpc_free(m);
    return sum / (double)ng;
}

static double pid_loop(const fes_params *plant, const fes_ref *r)
{
    fes_control *c = fes_control_alloc();
    fes_control_metrics mt;
    double mse = NAN_D;
    if (c && fes_control_set(c, plant, r, NULL, NULL) == FES_OK && fes_control_run(c) == FES_OK &&
        fes_control_get_metrics(c, &mt) == FES_OK)
        mse = mt.mse;
    fes_control_free(c);
    return mse;
}

static double optimum(const fes_params *p, const fes_ref *r, double *secs)
{
    static double u[FES_NMPC_OPEN_LOOP_MAX_PULSES];
    fes_nmpc_options o;
    fes_nmpc_options_init(&o);
    o.w_effort = o.w_rate = 0.0;
    fes_nmpc_open_loop_result res;
    double t0 = bench_now_s();
    int rc = fes_nmpc_open_loop(p, r, &o, u, FES_NMPC_OPEN_LOOP_MAX_PULSES, &res, NULL);
    *secs = bench_now_s() - t0;
    return rc < 0 ? NAN_D : res.mse;
}

int main(void)
{
    fes_params p;
    fes_params_preset("paper", &p);

    printf("NMPC decision time per pulse, paper muscle, staircase 80/130/180 N, T = 20 ms,\n"
           "true model, default weights and iteration cap (5 sessions of 150 pulses);\n"
           "wall time, then this thread's CPU time (what the wall time is on a free core)\n");
    printf("%8s %10s %10s %10s %10s %10s %10s %10s\n", "horizon", "median_us", "p99_us",
           "max_us", "cpu_med", "cpu_p99", "mse_N2", "evals/dec");
    fes_ref *stair = make_ref(0);
    const size_t hs[] = {5, 10, 20, 40};
    for (size_t hi = 0; hi < 4; hi++) {
        fes_nmpc_options o;
        fes_nmpc_options_init(&o);
        o.horizon = hs[hi];
        size_t nd = 0;
        double mse = 0.0;
        for (int rep = 0; rep < 5; rep++)
            mse = nmpc_loop(&p, &p, stair, &o, &nd);
        /* evaluations per decision, from one more counted session */
        fes_nmpc *m = fes_nmpc_alloc();
        double epd = NAN_D;
        if (m && fes_nmpc_set(m, &p, stair, &o, NULL) == FES_OK) {
            fes_sim s;
            fes_sim_init(&s, &p, 0, NULL);
            for (size_t k = 0; k < 150; k++) {
                double u;
                fes_sim_advance(&s, 20.0 * (double)k);
                fes_nmpc_decide(m, 20.0 * (double)k, fes_sim_force(&s), &u);
                fes_sim_pulse(&s, u);
            }
            fes_nmpc_stats st;
            fes_nmpc_get_stats(m, &st);
            epd = (double)st.evaluations / (double)st.decisions;
        }
        fes_nmpc_free(m);
        double med = bench_median(dec_us, nd), cmed = bench_median(cpu_us, nd); /* sort */
        size_t i99 = (size_t)ceil(0.99 * (double)nd) - 1;
        printf("%8zu %10.1f %10.1f %10.1f %10.1f %10.1f %10.2f %10.2f\n", hs[hi], med,
               dec_us[i99], dec_us[nd - 1], cmed, cpu_us[i99], mse, epd);
    }

    printf("\nMSE [N^2] on the 1 ms grid, paper model in the controller, T = 20 ms, alpha in "
           "[0, 2.6]:\nopen-loop optimum on the plant, NMPC (N = 10, default weights), PID "
           "(Table 1 gains, safe defaults)\n");
    printf("%-22s %-10s %10s %10s %10s %8s %9s\n", "reference", "plant", "optimum", "nmpc",
           "pid", "nmpc/opt", "opt_s");
    for (int kind = 0; kind < 6; kind++) {
        fes_ref *r = make_ref(kind);
        for (int pe = 0; pe < 3; pe++) {
            if (kind >= 1 && kind <= 3 && pe > 0)
                continue;
            fes_params q = p;
            double sg = pe == 1 ? 1.0 : pe == 2 ? -1.0 : 0.0;
            q.A *= 1.0 + 0.3 * sg;
            q.tau1_ms *= 1.0 - 0.3 * sg;
            q.Km *= 1.0 + 0.3 * sg;
            fes_nmpc_options o;
            fes_nmpc_options_init(&o);
            double secs, opt = optimum(&q, r, &secs);
            double nm = nmpc_loop(&p, &q, r, &o, NULL);
            double pid = pid_loop(&q, r);
            printf("%-22s %-10s %10.4g %10.4g %10.4g %8.4f %9.3f\n", ref_names[kind],
                   pe == 0 ? "paper" : pe == 1 ? "A+,t1-,K+" : "A-,t1+,K-", opt, nm, pid,
                   nm / opt, secs);
        }
        fes_ref_free(r);
    }
    fes_ref_free(stair);
    return 0;
}
