/*
 * bench_nmpc_knee.c - the cost of one NMPC decision on the knee angle
 * against one on the isometric force: the CPU time per decision (median,
 * p99, max) and the model evaluations per decision over closed loops on
 * the controller's own model, T = 25 ms, ding2003 (and, for the knee,
 * marion2009 and veltink1992); the force at its default horizon (10
 * pulses) and at the angle's (18), the angle at its defaults.
 *
 * SPDX-License-Identifier: MIT
 */
#include "bench_util.h"

#include <math.h>
#include <string.h>

#include "fes/control.h"
#include "fes/joint.h"
#include "fes/nmpc.h"
#include "fes/sim.h"

#define T_MS 25.0
#define MAX_DEC 2000

static double cpu_us[MAX_DEC];

static double cpu_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One closed loop on p (plant = model) stepped on the 1 ms grid; the CPU
 * time of every decision into cpu_us; evaluations per decision into *ev.
 * Returns the number of decisions (0 on failure). */
static size_t loop(const fes_params *p, int angle, size_t horizon, const char *spec, double *ev)
{
    fes_ref *r = fes_ref_alloc();
    fes_nmpc *m = fes_nmpc_alloc();
    fes_control_options co;
    fes_control_options_init(&co);
    co.period_ms = T_MS;
    co.angle = angle;
    fes_control_nmpc_defaults(&co, &co.horizon, &co.w_rate);
    if (horizon)
        co.horizon = horizon;
    fes_nmpc_options o;
    fes_control_nmpc_options(&co, &o);
    fes_sim s;
    size_t nd = 0;
    if (!r || !m || fes_ref_parse(r, spec, NULL, NULL, NULL) != FES_OK ||
        fes_nmpc_set(m, p, r, &o, NULL) != FES_OK || fes_sim_init(&s, p, 0, NULL) != FES_OK)
        goto done;
    size_t k = 0, ng = (size_t)r->end_ms;
    for (size_t j = 0; j <= ng && nd < MAX_DEC; j++) {
        const double t = (double)j;
        if ((double)k * T_MS <= t && (double)k * T_MS < r->end_ms) {
            fes_sim_advance(&s, t);
            double u, y = angle ? -fes_sim_theta_deg(&s) : fes_sim_force(&s);
            double c0 = cpu_now_s();
            fes_nmpc_decide(m, t, y, &u);
            cpu_us[nd++] = (cpu_now_s() - c0) * 1e6;
            fes_sim_pulse(&s, u);
            k++;
        }
        fes_sim_advance(&s, t);
    }
    fes_nmpc_stats st;
    fes_nmpc_get_stats(m, &st);
    *ev = st.decisions ? (double)st.evaluations / (double)st.decisions : (double)NAN;
done:
    fes_nmpc_free(m);
    fes_ref_free(r);
    return nd;
}

static void row(const char *name, const char *key, const fes_params *p, int angle,
                size_t horizon, const char *spec, double *median)
{
    double ev = (double)NAN;
    size_t nd = loop(p, angle, horizon, spec, &ev);
    if (!nd) {
        printf("%-34s failed\n", name);
        return;
    }
    double med = bench_median(cpu_us, nd); /* sorts */
    double p99 = cpu_us[(size_t)floor(0.99 * (double)(nd - 1))], mx = cpu_us[nd - 1];
    printf("%-34s %10.1f %10.1f %10.1f %8.2f\n", name, med, p99, mx, ev);
    char buf[96];
    snprintf(buf, sizeof buf, "nmpc_decision_%s", key);
    bench_figure(buf, med, "us");
    if (median)
        *median = med;
}

int main(void)
{
    fes_params iso, knee, marion, velt;
    fes_params_preset("ding2003", &iso);
    knee = iso;
    fes_joint_preset("knee", &knee.joint);
    knee.has_joint = 1;
    fes_params_preset("marion2009", &marion);
    fes_joint_preset("knee", &marion.joint);
    marion.has_joint = 1;
    fes_params_preset("veltink1992", &velt);
    fes_joint_preset("knee", &velt.joint);
    velt.has_joint = 1;
    printf("NMPC decision, CPU time per pulse [us] over a 9 s staircase, T = 25 ms, plant = model\n");
    printf("%-34s %10s %10s %10s %8s\n", "loop", "median", "p99", "max", "evals");
    double f10 = (double)NAN, f18 = (double)NAN, a = (double)NAN;
    const char *force = "150@3000,80@3000,120@3000", *ang = "60@3000,40@3000,50@3000";
    row("ding2003 force, N = 10", "force_n10", &iso, 0, 10, force, &f10);
    row("ding2003 force, N = 18", "force_n18", &iso, 0, 18, force, &f18);
    row("ding2003 knee angle, N = 18", "knee_ding2003", &knee, 1, 0, ang, &a);
    row("marion2009 knee angle, N = 18", "knee_marion2009", &marion, 1, 0, ang, NULL);
    row("veltink1992 knee angle, N = 18", "knee_veltink1992", &velt, 1, 0, "60@3000,45@3000,55@3000",
        NULL);
    printf("knee / force at N = 10: %.1f; at N = 18: %.1f (medians)\n", a / f10, a / f18);
    bench_figure("nmpc_decision_knee_over_force_n18", a / f18, "x");
    return 0;
}
