/*
 * study_nmpc.c - part 5 of `fes study`: the NMPC (fes/nmpc.h) against the
 * PSO-tuned PID of the safe loop, on the staircase, a sine and a ramp
 * (fes_study_nmpc_ref), with the model right, +-30 % off (A, tau1, Km
 * together, the directions of docs/nmpc.md), with sensor noise and with a
 * delay (fes_study_nmpc_condition, fes_study_nmpc_pair); then the time each holds the target under
 * fatigue (fes_endurance_run, the hold test of part 2): nmpc.csv,
 * nmpc_fatigue.csv, study.json's "nmpc", a table.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "fes/study.h"
#include "study.h"

int study_nmpc(study *s, const fes_study_tuned *ts)
{
    const char *cmd = s->cmd;
    fes_error err;
    fes_ofile of = {0}, og = {0};
    fes_ref *ref = fes_ref_alloc();
    int rc = FES_EXIT_FAIL;
    double mse[FES_STUDY_NMPC_NREF][FES_STUDY_NMPC_NCOND][2];
    char names[FES_STUDY_NMPC_NCOND][48];
    if (!ref) {
        cli_msg(cmd, "out of memory");
        return rc;
    }
    fes_control_options base;
    study_loop_safe(s, &base);
    base.gains = ts->gains;
    base.noise_seed = s->o.seed;
    double t0 = cli_now_s();
    for (int r = 0; r < FES_STUDY_NMPC_NREF; r++) {
        if (fes_study_nmpc_ref(ref, r, &err) < 0)
            goto fail;
        for (int c = 0; c < FES_STUDY_NMPC_NCOND; c++) {
            fes_params plant;
            fes_control_options o = base;
            if (fes_study_nmpc_condition(&s->fresh, c, s->o.error_pct, s->o.noise, s->o.n_noise,
                                         s->o.delay, &plant, &o, names[c], sizeof names[c],
                                         &err) < 0 ||
                fes_study_nmpc_pair(&s->fresh, &plant, ref, &o, mse[r][c], &err) < 0)
                goto fail;
        }
    }
    /* under fatigue: the hold test of part 2 on the tiring plant */
    fes_hold_options ho;
    double dur = study_hold(s, &ho);
    static const char *const fat_names[3] = {"pso_pid", "nmpc_fatigue_unknown",
                                             "nmpc_fatigue_model"};
    fes_endurance_result fr[3];
    for (int k = 0; k < 3; k++) {
        fes_control_options o = base;
        o.controller = k ? FES_CONTROL_LAW_NMPC : FES_CONTROL_LAW_PID;
        /* the NMPC's model: the fresh muscle (fatigue unknown, absorbed by
         * the disturbance estimate), or the plant's own fatigue model (the
         * filter tracks A, tau1, Km) */
        o.has_plant = k == 1;
        o.plant = s->plant;
        if (fes_endurance_run(k == 1 ? &s->fresh : &s->plant, dur, &o, &ho, &fr[k], NULL, NULL,
                              &err) < 0)
            goto fail;
    }
    double run_s = cli_now_s() - t0;

    FILE *f = study_open(s, &of, "nmpc.csv");
    FILE *g = f ? study_open(s, &og, "nmpc_fatigue.csv") : NULL;
    if (!f || !g)
        goto out;
    fputs("ref,condition,mse_pid,mse_nmpc,nmpc_over_pid\n", f);
    json_t *ja = json_array();
    for (int r = 0; r < FES_STUDY_NMPC_NREF; r++)
        for (int c = 0; c < FES_STUDY_NMPC_NCOND; c++) {
            const double *m = mse[r][c];
            fprintf(f, "%s,\"%s\",%.10g,%.10g,%.6g\n", fes_study_nmpc_ref_name(r), names[c], m[0],
                    m[1], m[1] / m[0]);
            json_array_append_new(ja, json_pack("{s:s,s:s,s:o,s:o}", "ref",
                                                fes_study_nmpc_ref_name(r), "condition", names[c],
                                                "mse_pid", cli_num(m[0]), "mse_nmpc",
                                                cli_num(m[1])));
        }
    fputs("controller,held_s,held_to_end,current_mean_ma,current_max_ma,mse\n", g);
    json_t *jf = json_array();
    for (int k = 0; k < 3; k++) {
        const fes_endurance_result *x = &fr[k];
        fprintf(g, "%s,%.6g,%d,%.6g,%.6g,%.10g\n", fat_names[k], 1e-3 * x->hold.held_ms,
                x->hold.held_to_end, x->current_mean_ma, x->current_max_ma, x->session.mse);
        json_array_append_new(
            jf, json_pack("{s:s,s:o,s:b,s:o,s:o,s:o}", "controller", fat_names[k], "held_ms",
                          cli_num(x->hold.held_ms), "held_to_end", x->hold.held_to_end,
                          "current_mean_ma", cli_num(x->current_mean_ma), "current_max_ma",
                          cli_num(x->current_max_ma), "mse", cli_num(x->session.mse)));
    }
    if (study_close(s, &of) < 0 || study_close(s, &og) < 0)
        goto out;
    json_object_set_new(s->root, "nmpc",
                        json_pack("{s:o,s:f,s:f,s:o,s:o,s:f}", "pid_gains",
                                  fes_gains_json(&ts->gains), "error", 1e-2 * s->o.error_pct,
                                  "duration_ms", dur, "cases", ja, "fatigue", jf, "run_s",
                                  run_s));

    study_md(s, "## 5. Predictive control against the tuned PID\n\n");
    study_md(s,
             "The NMPC of `fes control --controller nmpc` (horizon 10, default weights; its "
             "model the fresh nominal muscle) and the PSO-tuned PID of part 3 (Kp %.5f, Ki "
             "%.6f, Kd %.5f) in the same safe loop, on the paper's staircase, a sine 100 +- 40 "
             "N at 1 Hz (3 s) and a ramp 0-120 N in 1 s held 2 s: the model right, off by %.0f "
             "%% (A, tau1 and Km together, both ways), with sensor noise and with a delay. MSE "
             "[N^2] on the true force; %.3f s in all.\n\n",
             ts->gains.Kp, ts->gains.Ki, ts->gains.Kd, s->o.error_pct, run_s);
    study_md(s, "| reference | condition | PID | NMPC | NMPC / PID |\n| --- | --- | --- | --- | --- |\n");
    for (int r = 0; r < FES_STUDY_NMPC_NREF; r++)
        for (int c = 0; c < FES_STUDY_NMPC_NCOND; c++)
            study_md(s, "| %s | %s | %.4g | %.4g | %.3g |\n", fes_study_nmpc_ref_name(r),
                     names[c], mse[r][c][0], mse[r][c][1], mse[r][c][1] / mse[r][c][0]);
    study_md(s,
             "\nUnder fatigue, holding %.0f N (the hold test of part 2, %.0f s on the tiring "
             "plant):\n\n| controller | time held (s) | mean current (mA) | max current (mA) "
             "| session MSE (N^2) |\n| --- | --- | --- | --- | --- |\n",
             s->o.target_n, 1e-3 * dur);
    for (int k = 0; k < 3; k++)
        study_md(s, "| %s | %.1f%s | %.1f | %.1f | %.4g |\n", fat_names[k],
                 1e-3 * fr[k].hold.held_ms, fr[k].hold.held_to_end ? " (to the end)" : "",
                 fr[k].current_mean_ma, fr[k].current_max_ma, fr[k].session.mse);
    study_md(s, "\n");
    rc = 0;
    goto out;
fail:
    cli_error(cmd, &err);
out:
    fes_ofile_abort(&of);
    fes_ofile_abort(&og);
    fes_ref_free(ref);
    return rc;
}
