/*
 * study_endurance.c - part 2 of `fes study`: the two loops tuned on the
 * fresh muscle (fes_study_tune), then how long each of the five strategies
 * (fes_study_strategies) holds the target under fatigue (fes_endurance_run):
 * the traces, endurance.csv, study.json's "tuning" and "endurance", a table
 * and a figure.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/study.h"
#include "study.h"

typedef struct trace_ctx {
    FILE *f;
    double last_alpha, last_current;
} trace_ctx;

static int endurance_row(const fes_control_event *ev, double mean, void *vctx)
{
    trace_ctx *c = vctx;
    if (ev->kind != FES_CONTROL_EVENT_SAMPLE)
        return 0;
    const fes_control_sample *x = &ev->sample;
    if (fmod(x->t_ms, 10.0) != 0.0)
        return 0;
    fprintf(c->f, "%.10g,%.10g,%.10g,", 1e-3 * x->t_ms, x->ref_n, x->force_n);
    if (isnan(mean))
        fputc(',', c->f);
    else
        fprintf(c->f, "%.10g,", mean);
    fprintf(c->f, "%.10g,%.10g\n", x->alpha, x->current_ma);
    return 0;
}

static const char *fmt_s(double ms, char *buf, size_t n)
{
    if (isnan(ms))
        snprintf(buf, n, "never");
    else
        snprintf(buf, n, "%.1f", 1e-3 * ms);
    return buf;
}

int study_tune(study *s, fes_study_tuned *tp, fes_study_tuned *ts)
{
    fes_control_options lp, ls;
    study_loop_paper(s, &lp);
    study_loop_safe(s, &ls);
    fes_error err;
    int rc;
    if ((rc = fes_study_tune(&s->fresh, &lp, (unsigned long)s->o.seed, s->o.scale, s->o.threads,
                             tp, &err)) < 0 ||
        (rc = fes_study_tune(&s->fresh, &ls, (unsigned long)s->o.seed, s->o.scale, s->o.threads,
                             ts, &err)) < 0) {
        cli_msg(s->cmd, "tuning: %s", err.msg);
        return cli_exit_code(rc);
    }
    json_object_set_new(
        s->root, "tuning",
        json_pack("{s:s,s:I,s:{s:o,s:o,s:o,s:I},s:{s:o,s:o,s:o,s:I}}", "refs",
                  "80@1000, 120@1000, 150@1000 on the fresh plant", "seed",
                  (json_int_t)s->o.seed, "paper_loop", "gains", fes_gains_json(&tp->gains),
                  "mse", cli_num(tp->mse), "mse_table1", cli_num(tp->mse_table1), "evals",
                  (json_int_t)tp->evals, "safe_loop", "gains", fes_gains_json(&ts->gains),
                  "mse", cli_num(ts->mse), "mse_table1", cli_num(ts->mse_table1), "evals",
                  (json_int_t)ts->evals));
    return 0;
}

int study_endurance(study *s, const fes_study_tuned *tp, const fes_study_tuned *ts)
{
    const char *cmd = s->cmd;
    fes_study_strategy st[FES_STUDY_N_STRATEGIES];
    fes_endurance_result res[FES_STUDY_N_STRATEGIES];
    memset(res, 0, sizeof res);
    fes_error err;
    fes_control_options safe, paper;
    study_loop_safe(s, &safe);
    study_loop_paper(s, &paper);
    if (fes_study_strategies(&s->plant, &safe, &paper, s->o.target_n, &tp->gains, &ts->gains,
                             st, &err) < 0) {
        cli_error(cmd, &err);
        return FES_EXIT_USAGE;
    }

    fes_hold_options ho;
    double dur = study_hold(s, &ho);
    double t0 = cli_now_s();
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++) {
        char name[64];
        snprintf(name, sizeof name, "endurance_%s.csv", st[i].key);
        fes_ofile of = {0};
        FILE *f = study_open(s, &of, name);
        if (!f)
            return FES_EXIT_FAIL;
        fputs("t_s,ref_n,force_n,mean_n,alpha,current_ma\n", f);
        trace_ctx tc = {f, 0, 0};
        int rc = fes_endurance_run(&s->plant, dur, &st[i].ctl, &ho, &res[i], endurance_row, &tc,
                                   &err);
        if (rc < 0) {
            fes_ofile_abort(&of);
            cli_error(cmd, &err);
            return cli_exit_code(rc);
        }
        if (study_close(s, &of) < 0)
            return FES_EXIT_FAIL;
    }
    double run_s = cli_now_s() - t0;

    json_t *ja = json_array();
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++) {
        const fes_endurance_result *r = &res[i];
        const fes_control_metrics *m = &r->session;
        json_t *j = json_pack(
            "{s:s,s:s,s:o,s:o,s:o,s:o,s:o,s:o,s:b,s:o,s:I,s:o,s:o,s:o,s:o,s:I,s:I,s:o}", "key",
            st[i].key, "label", st[i].label, "gains", fes_gains_json(&st[i].ctl.gains), "loop",
            study_loop_json(&st[i].ctl), "alpha_constant", cli_num(st[i].alpha), "t_enter_ms",
            cli_num(r->hold.t_enter_ms), "t_fail_ms", cli_num(r->hold.t_fail_ms), "held_ms",
            cli_num(r->hold.held_ms), "held_to_end", r->hold.held_to_end, "in_band_ms",
            cli_num(r->hold.in_band_ms), "n_pulses_held", (json_int_t)r->n_pulses,
            "current_mean_ma", cli_num(r->current_mean_ma), "current_max_ma",
            cli_num(r->current_max_ma), "charge_uc", cli_num(r->charge_uc), "t_over_i_max_ms",
            cli_num(r->t_over_ms), "n_pulses_over_i_max_held", (json_int_t)r->n_over_held,
            "n_pulses_over_i_max", (json_int_t)r->n_over, "session",
            json_pack("{s:o,s:o,s:o,s:o,s:o,s:o,s:I}", "mse", cli_num(m->mse), "current_mean_ma",
                      cli_num(m->current_mean_ma), "current_max_ma", cli_num(m->current_max_ma),
                      "charge_total_uc", cli_num(m->charge_total_uc), "alpha_max",
                      cli_num(m->alpha_max), "duration_ms", cli_num(m->duration_ms), "n_pulses",
                      (json_int_t)m->n_pulses));
        json_array_append_new(ja, j);
    }
    json_object_set_new(
        s->root, "endurance",
        json_pack("{s:f,s:f,s:f,s:f,s:f,s:s,s:f,s:o}", "target_n", ho.target_n, "band",
                  ho.band, "window_ms", ho.window_ms, "duration_ms", dur, "period_ms",
                  s->o.period_ms, "plant", "the study plant (with fatigue)", "run_s", run_s,
                  "strategies", ja));

    study_md(s, "## 2. Holding %.0f N under fatigue\n\n", ho.target_n);
    study_md(
        s,
        "A %.0f s session per strategy on a constant reference of %.0f N (a pulse every %.0f "
        "ms). The target **holds** while the %.0f ms moving mean of the force (1 ms grid, the "
        "true force) is within %.0f %% of it: the time held runs from the first time the mean "
        "enters that band to the first time it leaves. Current and charge are over the pulses "
        "up to that failure (%.0f us pulses). The fresh muscle reaches %.0f N with a constant "
        "%.4f (%.2f mA). The tunings ran on the fresh model (no fatigue), on 80, 120 and 150 N "
        "for 1 s each, seed %llu: paper loop Kp %.5f, Ki %.6f, Kd %.5f (mean MSE %.2f N^2, "
        "Table 1 %.2f); safe loop Kp %.5f, Ki %.6f, Kd %.5f (%.2f N^2, Table 1 %.2f). All five "
        "sessions ran in %.2f s.\n\n",
        1e-3 * dur, ho.target_n, s->o.period_ms, ho.window_ms, 100.0 * ho.band, s->o.width_us,
        ho.target_n, st[0].alpha, st[0].alpha * safe.i_ident_ma, s->o.seed, tp->gains.Kp,
        tp->gains.Ki, tp->gains.Kd, tp->mse, tp->mse_table1, ts->gains.Kp, ts->gains.Ki,
        ts->gains.Kd, ts->mse, ts->mse_table1, run_s);
    study_md(
        s,
        "| strategy | in band from (s) | fails at (s) | time held (s) | mean current (mA) | "
        "max current (mA) | total charge (mC) | pulses above %.0f mA: while holding / in "
        "all |\n",
        safe.i_max_ma);
    study_md(s, "| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++) {
        const fes_endurance_result *r = &res[i];
        char a[32], b[32];
        study_md(s, "| %s | %s | %s | %.1f%s | %.2f | %.1f | %.2f | %zu / %zu |\n", st[i].label,
           fmt_s(r->hold.t_enter_ms, a, sizeof a), fmt_s(r->hold.t_fail_ms, b, sizeof b),
           1e-3 * r->hold.held_ms, r->hold.held_to_end ? " (to the end)" : "",
           r->current_mean_ma, r->current_max_ma, 1e-3 * r->charge_uc, r->n_over_held,
           r->n_over);
    }
    study_md(s, "\n![endurance](endurance.png)\n\n");
    const fes_endurance_result *c = &res[0], *pa = &res[1], *pp = &res[2], *sf = &res[4];
    snprintf(s->readme[1], sizeof s->readme[1],
             "Holding %.0f N under fatigue (the %.0f s mean within %.0f %%), a constant %.1f mA "
             "holds %.1f s, the paper's PID %.1f s, the PSO-tuned PID %.1f s and the tuning "
             "that knows the 130 mA limit %.1f s (mean %.1f mA, %.1f mC): in Ding's model "
             "fatigue follows the force produced, not the current, so control spends the "
             "muscle's capacity to hold the target longer but cannot save it, and the paper's "
             "unbounded loop, %zu pulses above 130 mA while holding, gains %.1f s on the same "
             "gains under the limit.",
             ho.target_n, 1e-3 * ho.window_ms, 100.0 * ho.band, st[0].alpha * safe.i_ident_ma,
             1e-3 * c->hold.held_ms, 1e-3 * pa->hold.held_ms, 1e-3 * pp->hold.held_ms,
             1e-3 * sf->hold.held_ms, sf->current_mean_ma, 1e-3 * sf->charge_uc,
             pa->n_over_held, 1e-3 * (pa->hold.held_ms - res[3].hold.held_ms));

    fes_ofile osum = {0};
    FILE *fsum = study_open(s, &osum, "endurance.csv");
    if (!fsum)
        return FES_EXIT_FAIL;
    fputs("strategy,t_enter_s,t_fail_s,held_s,held_to_end,current_mean_ma,current_max_ma,"
          "charge_mc,pulses_over_i_max_held,pulses_over_i_max\n",
          fsum);
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++) {
        const fes_endurance_result *r = &res[i];
        fprintf(fsum, "%s,%.10g,%.10g,%.10g,%d,%.10g,%.10g,%.10g,%zu,%zu\n", st[i].key,
                1e-3 * r->hold.t_enter_ms, 1e-3 * r->hold.t_fail_ms, 1e-3 * r->hold.held_ms,
                r->hold.held_to_end, r->current_mean_ma, r->current_max_ma, 1e-3 * r->charge_uc,
                r->n_over_held, r->n_over);
    }
    if (study_close(s, &osum) < 0)
        return FES_EXIT_FAIL;

    /* the figure: the moving mean of each strategy, the target and its band;
     * the current on a log scale with the limit */
    char body[4096];
    int len = snprintf(
        body, sizeof body,
        "  set multiplot layout 2,1 title 'Holding %.0f N under fatigue (%.0f ms moving mean, "
        "band %.0f %%)'\n"
        "  set grid\n  set key top right opaque box\n  set xrange [0:%.0f]\n"
        "  set xlabel 'time (s)'\n"
        "  set ylabel '%.0f ms mean force (N)'\n  set yrange [0:%.0f]\n"
        "  set object 1 rect from graph 0, first %.10g to graph 1, first %.10g fc rgb "
        "'#dff0d8' fs solid 0.6 noborder behind\n"
        "  plot %.10g with lines dt 2 lw 2 lc rgb 'black' title 'target', \\\n"
        "       'endurance.csv' every ::1 using 4:(%.10g) with points pt 9 ps 1.6 lc rgb "
        "'black' title 'the hold fails', \\\n",
        ho.target_n, ho.window_ms, 100.0 * ho.band, 1e-3 * dur, ho.window_ms,
        1.9 * ho.target_n, ho.target_n * (1 - ho.band), ho.target_n * (1 + ho.band),
        ho.target_n, ho.target_n * (1 - ho.band));
    static const char *colors[FES_STUDY_N_STRATEGIES] = {"#7f7f7f", "#1f77b4", "#ff7f0e", "#9467bd",
                                               "#2ca02c"};
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++)
        len += snprintf(body + len, sizeof body - (size_t)len,
                        "       'endurance_%s.csv' every ::1 using 1:4 with lines lw 2 lc rgb "
                        "'%s' title \"%s\"%s\n",
                        st[i].key, colors[i], st[i].label,
                        i + 1 < FES_STUDY_N_STRATEGIES ? ", \\" : "");
    len += snprintf(body + len, sizeof body - (size_t)len,
                    "  unset object 1\n  set ylabel 'current (mA)'\n"
                    "  set logscale y\n  set yrange [5:*]\n  set key top left\n"
                    "  plot %.10g with lines dt 2 lw 2 lc rgb 'red' title '%.0f mA limit', \\\n",
                    safe.i_max_ma, safe.i_max_ma);
    for (int i = 0; i < FES_STUDY_N_STRATEGIES; i++)
        len += snprintf(body + len, sizeof body - (size_t)len,
                        "       'endurance_%s.csv' every ::1 using 1:6 with lines lw 1.5 lc "
                        "rgb '%s' notitle%s\n",
                        st[i].key, colors[i], i + 1 < FES_STUDY_N_STRATEGIES ? ", \\" : "");
    snprintf(body + len, sizeof body - (size_t)len, "  unset multiplot");
    study_figure(s, "endurance", 1000, 800, body);
    return 0;
}

