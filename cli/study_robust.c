/*
 * study_robust.c - part 3 of `fes study`: the tuned safe loop on plants
 * with parameter errors, sensor noise and a delay (fes_robust_cases,
 * fes_robust_run, summarised by fes_robust_summarise): robust.csv, the
 * traces, study.json's "robustness", a table and a figure.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/stats.h"
#include "fes/study.h"
#include "study.h"

#define ROBUST_MAX 64

typedef struct robust_trace {
    double *force; /* n samples */
    size_t n;
} robust_trace;

static int robust_row(const fes_control_event *ev, double mean, void *vctx)
{
    (void)mean;
    robust_trace *c = vctx;
    if (ev->kind == FES_CONTROL_EVENT_SAMPLE && c->force) {
        size_t j = (size_t)ev->sample.t_ms;
        if (j < c->n)
            c->force[j] = ev->sample.force_n;
    }
    return 0;
}

int study_robust(study *s, const fes_study_tuned *ts)
{
    const char *cmd = s->cmd;
    fes_robust_case *cs = calloc(ROBUST_MAX, sizeof *cs);
    fes_robust_result *rr = calloc(ROBUST_MAX, sizeof *rr);
    fes_ref *ref = fes_ref_alloc();
    double *traces = NULL;
    fes_ofile of = {0}, ot = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!cs || !rr || !ref) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (fes_ref_parse(ref, FES_STUDY_ROBUST_REF, NULL, NULL, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    size_t n = fes_robust_cases(&s->fresh, 1e-2 * s->o.error_pct, s->o.noise, s->o.n_noise,
                                s->o.delay, cs, ROBUST_MAX);
    if (n > ROBUST_MAX) {
        cli_msg(cmd, "too many robustness cases (%zu)", n);
        goto out;
    }
    const size_t ns = (size_t)ref->end_ms + 1, nt = 9; /* nominal and one at a time */
    if (!(traces = calloc(nt * ns, sizeof *traces))) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    fes_control_options o;
    study_loop_safe(s, &o);
    o.gains = ts->gains;
    o.noise_seed = s->o.seed;
    double t0 = cli_now_s();
    for (size_t i = 0; i < n; i++) {
        robust_trace tr = {i < nt ? traces + i * ns : NULL, ns};
        if ((rc = fes_robust_run(&cs[i], ref, &o, &rr[i], robust_row, &tr, &err)) < 0) {
            cli_error(cmd, &err);
            rc = cli_exit_code(rc);
            goto out;
        }
    }
    double run_s = cli_now_s() - t0;
    rc = FES_EXIT_FAIL;
    FILE *f = study_open(s, &of, "robust.csv");
    FILE *g = f ? study_open(s, &ot, "robust_traces.csv") : NULL;
    if (!f || !g)
        goto out;
    fputs("case,kind,f_A,f_tau1,f_tau2,f_Km,noise_n,delay_pulses,mse,overshoot_pct,settle_ms,"
          "n_unsettled,current_max_ma\n",
          f);
    fes_robust_summary sum;
    fes_robust_summarise(rr, n, &sum);
    json_t *ja = json_array();
    for (size_t i = 0; i < n; i++) {
        const fes_robust_case *c = &cs[i];
        const fes_robust_result *r = &rr[i];
        fprintf(f, "\"%s\",%s,%.6g,%.6g,%.6g,%.6g,%.6g,%zu,%.10g,%.10g,", c->name,
                fes_robust_kind_name(c->kind), c->factor[0], c->factor[1], c->factor[2],
                c->factor[3], c->noise_sd_n, c->delay_pulses, r->mse, r->overshoot_pct);
        if (isnan(r->settle_ms))
            fputc(',', f);
        else
            fprintf(f, "%.10g,", r->settle_ms);
        fprintf(f, "%zu,%.10g\n", r->n_unsettled, r->current_max_ma);
        json_array_append_new(
            ja, json_pack("{s:s,s:s,s:[f,f,f,f],s:f,s:I,s:o,s:o,s:o,s:I,s:o,s:o,s:o}", "case",
                          c->name, "kind", fes_robust_kind_name(c->kind),
                          "factors_A_tau1_tau2_Km", c->factor[0], c->factor[1], c->factor[2],
                          c->factor[3], "noise_sd_n", c->noise_sd_n, "delay_pulses",
                          (json_int_t)c->delay_pulses, "mse", cli_num(r->mse),
                          "overshoot_pct", cli_num(r->overshoot_pct), "settle_ms",
                          cli_num(r->settle_ms), "n_unsettled", (json_int_t)r->n_unsettled,
                          "current_max_ma", cli_num(r->current_max_ma), "rmse",
                          cli_num(r->metrics.rmse), "iae", cli_num(r->metrics.iae)));
    }
    fputs("t_s,ref_n", g);
    for (size_t k = 0; k < nt; k++)
        fprintf(g, ",\"%s\"", cs[k].name);
    fputc('\n', g);
    for (size_t j = 0; j < ns; j += 5) {
        fprintf(g, "%.10g,%.10g", 1e-3 * (double)j, fes_ref_eval(ref, (double)j));
        for (size_t k = 0; k < nt; k++)
            fprintf(g, ",%.10g", traces[k * ns + j]);
        fputc('\n', g);
    }
    if (study_close(s, &of) < 0 || study_close(s, &ot) < 0)
        goto out;
    json_object_set_new(
        s->root, "robustness",
        json_pack("{s:s,s:o,s:o,s:f,s:I,s:f,s:o}", "ref", FES_STUDY_ROBUST_REF, "gains",
                  fes_gains_json(&ts->gains),
                  "loop", study_loop_json(&o), "error", 1e-2 * s->o.error_pct, "noise_seed",
                  (json_int_t)s->o.seed, "run_s", run_s, "cases", ja));

    study_md(s, "## 3. The tuned controller on plants that are not its model\n\n");
    study_md(
        s,
        "The PSO-tuned PID of the safe loop (Kp %.5f, Ki %.6f, Kd %.5f; 130 mA, clamping "
        "anti-windup, derivative on the measurement), tuned on the fresh nominal model, tracks "
        "the paper's staircase %s on plants without fatigue whose A, tau1, tau2 and Km are off "
        "by %.0f %% (alone, then all 16 corners; R0 keeps R0 = Km + 1.04), with white sensor "
        "noise (seed %llu) and with a delay. MSE on the true force (Eq. 10); overshoot the "
        "largest of the three steps (%% of the step); settling the longest (2 %% band of the "
        "step), `never` when a step does not settle. %zu sessions in %.3f s.\n\n",
        ts->gains.Kp, ts->gains.Ki, ts->gains.Kd, FES_STUDY_ROBUST_REF, s->o.error_pct,
        s->o.seed, n, run_s);
    study_md(s, "| case | MSE (N^2) | overshoot (%%) | settling (ms) | max current (mA) |\n");
    study_md(s, "| --- | --- | --- | --- | --- |\n");
    for (size_t i = 0; i < n; i++) {
        char st[48];
        if (isnan(rr[i].settle_ms))
            snprintf(st, sizeof st, "never (%zu of 3)", rr[i].n_unsettled);
        else
            snprintf(st, sizeof st, "%.0f", rr[i].settle_ms);
        study_md(s, "| %s | %.2f | %.1f | %s | %.1f |\n", cs[i].name, rr[i].mse,
                 rr[i].overshoot_pct, st, rr[i].current_max_ma);
    }
    study_md(s, "\n![robustness](robust.png)\n\n");
    snprintf(s->readme[2], sizeof s->readme[2],
             "With A, tau1, tau2 and Km off by %.0f %% (alone and at all 16 corners), %.3g-%.3g "
             "N of sensor noise or a %zu-pulse delay, the PSO-tuned safe PID tracks the "
             "80/130/180 N staircase with an MSE of %.1f to %.1f N^2 (nominal %.1f N^2; worst: "
             "%s), overshoots at most %.1f %%, never exceeds %.0f mA, and leaves a step "
             "unsettled in %zu of the %zu cases (a force out of reach at 130 mA, a response "
             "still ringing after the second, or noise wider than the 2 %% band).",
             s->o.error_pct, s->o.n_noise ? s->o.noise[0] : 0.0,
             s->o.n_noise ? s->o.noise[s->o.n_noise - 1] : 0.0, s->o.delay, sum.mse_lo, sum.mse_hi,
             rr[0].mse, cs[sum.i_worst].name, sum.overshoot_max_pct, sum.current_max_ma,
             sum.n_unsettled_cases, n);

    char body[4096];
    int len = snprintf(
        body, sizeof body,
        "  set multiplot layout 2,1 title 'The tuned safe PID on plants with %.0f %% parameter "
        "errors, noise and delay'\n"
        "  set grid\n  set key outside right top\n  set xrange [0:%.0f]\n"
        "  set xlabel 'time (s)'\n  set ylabel 'force (N)'\n  set yrange [0:220]\n"
        "  plot 'robust_traces.csv' every ::1 using 1:2 with lines dt 2 lw 2 lc rgb 'black' "
        "title 'reference', \\\n"
        "       '' every ::1 using 1:3 with lines lw 3 lc rgb '#2ca02c' title 'nominal'",
        s->o.error_pct, 1e-3 * ref->end_ms);
    /* one colour per parameter: dashed below the model, solid above */
    static const char *pc[4] = {"#1f77b4", "#ff7f0e", "#d62728", "#9467bd"};
    for (size_t k = 1; k < nt; k++)
        len += snprintf(body + len, sizeof body - (size_t)len,
                        ", \\\n       '' every ::1 using 1:%zu with lines lw 1.5 dt %d lc rgb "
                        "'%s' title \"%s\"",
                        k + 3, k % 2 ? 2 : 1, pc[(k - 1) / 2], cs[k].name);
    snprintf(body + len, sizeof body - (size_t)len,
             "\n  unset xlabel\n  set ylabel 'MSE (N^2)'\n  set logscale y\n  set yrange [*:*]\n"
             "  set xrange [-0.7:%zu.7]\n  set style fill solid 0.8 noborder\n  set boxwidth 0.7\n"
             "  set xtics rotate by -60 left font ',9'\n  set key inside top left\n"
             "  set linetype 101 lc rgb '#1f77b4'\n  set linetype 102 lc rgb '#ff7f0e'\n"
             "  plot 'robust.csv' every ::1 using 0:9:($12 > 0 ? 102 : 101):xtic(1) with boxes "
             "lc variable notitle, \\\n"
             "       NaN with boxes lc rgb '#1f77b4' title 'every step settles (2 %% band)', "
             "\\\n"
             "       NaN with boxes lc rgb '#ff7f0e' title 'a step never settles'\n"
             "  unset multiplot",
             n - 1);
    study_figure(s, "robust", 1100, 900, body);
    rc = 0;
out:
    fes_ofile_abort(&of);
    fes_ofile_abort(&ot);
    free(traces);
    fes_ref_free(ref);
    free(cs);
    free(rr);
    return rc;
}

