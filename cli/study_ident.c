/*
 * study_ident.c - part 4 of `fes study`: the fatigue model identified
 * from a synthetic fatiguing recording of the study subject
 * (fes_subject_study, fes_subject_record) by `fes identify`'s staged fit,
 * each estimate scored against the truth (fes_estimate_compute): the
 * recording and its pulses, the bursts of the truth and the fit,
 * study.json's "identification", a table and a figure.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "fes/identify.h"
#include "fes/stats.h"
#include "fes/study.h"
#include "fes/subject.h"
#include "study.h"

int study_identify(study *s)
{
    const char *cmd = s->cmd;
    /* The subject: the plant's force parameters, fatigue rates unlike Ding's
     * typical ones (the fit starts from those). */
    fes_params truth, start;
    fes_subject_study(&s->plant, &truth);
    fes_subject_start(&truth, &start);
    const double sigma = 2.0;
    size_t nb = fes_study_scaled(FES_STUDY_IDENT_BURSTS, s->o.scale, 3);
    fes_train *tr = fes_train_alloc();
    fes_ident *id = fes_ident_alloc();
    double *t = NULL, *f = NULL;
    fes_burst *bt = calloc(nb, sizeof *bt), *bf = calloc(nb, sizeof *bf);
    fes_fit_result res;
    memset(&res, 0, sizeof res);
    fes_ofile od = {0}, op = {0}, ob = {0};
    fes_error err;
    int rc = FES_EXIT_FAIL;
    if (!tr || !id || !bt || !bf) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (fes_protocol_on_off(tr, nb, 1.0, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    size_t n = fes_subject_samples(tr);
    if (!(t = malloc(n * sizeof *t)) || !(f = malloc(n * sizeof *f))) {
        cli_msg(cmd, "out of memory");
        goto out;
    }
    if (fes_subject_record(&truth, tr, s->o.seed, sigma, t, f, n, &err) < 0) {
        cli_error(cmd, &err);
        rc = FES_EXIT_USAGE;
        goto out;
    }
    /* the recording and its pulses, so `fes identify` can redo the fit */
    FILE *fd = study_open(s, &od, "ident_data.csv");
    FILE *fp = fd ? study_open(s, &op, "ident_pulses.csv") : NULL;
    if (!fd || !fp)
        goto out;
    fputs("t_ms,force_n\n", fd);
    for (size_t k = 0; k < n; k++)
        fprintf(fd, "%.0f,%.17g\n", t[k], f[k]); /* all of it: the file is the data */
    fputs("t_ms,alpha\n", fp);
    for (size_t k = 0; k < tr->n; k++)
        fprintf(fp, "%.0f,1\n", tr->t_ms[k]);
    if (study_close(s, &od) < 0 || study_close(s, &op) < 0)
        goto out;

    fes_fit_options fo;
    fes_fit_options_init(&fo);
    fo.seed = (unsigned long)s->o.seed;
    fo.n_threads = s->o.threads;
    fo.runs = fes_study_scaled(fo.runs, s->o.scale, 2);
    if (fes_ident_set_model(id, &start, &err) < 0 ||
        fes_ident_set_free(id, fes_subject_free, FES_SUBJECT_NFREE, &err) < 0 ||
        fes_ident_add_record(id, "ident_data.csv", tr, t, f, n, &err) < 0) {
        cli_error(cmd, &err);
        goto out;
    }
    fprintf(stderr, "fes study: identifying 8 parameters from %zu samples...\n", n);
    double t0 = cli_now_s();
    if (fes_fit(id, &fo, &res, &err) < 0) {
        cli_msg(cmd, "identification: %s", err.msg);
        goto out;
    }
    double fit_s = cli_now_s() - t0;
    char runs_opt[32] = "";
    if (fo.runs != 10)
        snprintf(runs_opt, sizeof runs_opt, " --runs %zu", fo.runs);
    /* the truth's and the fit's trains, burst by burst */
    size_t nt, nf;
    if (fes_burst_run(&truth, tr, FES_ON_OFF_GAP_MS, 0, 1.0, bt, nb, &nt, NULL, NULL, &err) < 0 ||
        fes_burst_run(&res.params, tr, FES_ON_OFF_GAP_MS, 0, 1.0, bf, nb, &nf, NULL, NULL, &err) <
            0) {
        cli_error(cmd, &err);
        goto out;
    }
    FILE *fb = study_open(s, &ob, "ident_bursts.csv");
    if (!fb)
        goto out;
    fputs("train,t_s,peak_truth_n,peak_fit_n,a_truth,a_fit,tau1_truth,tau1_fit,km_truth,km_fit\n",
          fb);
    for (size_t i = 0; i < nt && i < nf; i++)
        fprintf(fb, "%zu,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g,%.10g\n", i + 1,
                1e-3 * bt[i].t_start_ms, bt[i].peak_n, bf[i].peak_n, bt[i].A, bf[i].A,
                bt[i].tau1_ms, bf[i].tau1_ms, bt[i].Km, bf[i].Km);
    if (study_close(s, &ob) < 0)
        goto out;

    json_t *jp = json_array();
    study_md(s, "## 4. Identifying the fatigue model from a fatiguing session\n\n");
    study_md(s,
       "A synthetic recording: the plant's force parameters with fatigue rates unlike Ding "
       "2003's typical ones, 1 s on / 1 s off CFT30 at 50 mA for %.0f s, 1 kHz, white noise of "
       "%.0f N (seed %llu): `ident_data.csv`, pulses `ident_pulses.csv`. The fit is `fes "
       "identify`'s default method, a staged fatigue fit (docs/identify.md): %zu runs of PSO + "
       "LM on the force parameters over the first 2 s with the fatigue rates held at the start "
       "values (the ding2003-fatigue preset), then LM on all eight over every sample. It took "
       "%.2f s (%zu evaluations); G = %.4f N^2 against a noise floor of %.0f N^2; the condition "
       "number of the (column-scaled) Jacobian is %.3g. The same fit on the command line:\n\n"
       "    fes identify --data %s --train file:%s --model ding2003-fatigue%s \\\n"
       "        --free A,tau1,tau2,Km,alpha_A,alpha_tau1,alpha_Km,tau_fat --seed %llu%s\n\n",
       1e-3 * tr->end_ms, sigma, s->o.seed, fo.runs, fit_s, res.evals, res.G, sigma * sigma,
       res.cond,
       study_path(s, "ident_data.csv"), study_path(s, "ident_pulses.csv"),
       truth.fatigue.r0_follows_km ? "" : " (with r0_follows_km false)", s->o.seed, runs_opt);
    study_md(s, "| parameter | unit | truth | start | estimate | std error | se (%% of value) | "
          "error / se | error (%%) | flags |\n");
    study_md(s, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    fes_estimate est[FES_IP_COUNT];
    char undetermined[256] = "", determined[256] = "";
    for (size_t k = 0; k < res.nfree; k++) {
        int i = res.which[k];
        fes_estimate *e = &est[k];
        fes_estimate_compute(fes_subject_value(&truth, i), fes_subject_value(&start, i), res.x[k],
                             res.se[k], res.flags[k], e);
        char fl[96] = "";
        json_t *jf = json_array();
        for (int b = 0; b < FES_FIT_NFLAGS; b++)
            if (e->flags & (1 << b)) {
                size_t u = strlen(fl);
                snprintf(fl + u, sizeof fl - u, "%s%s", u ? ", " : "", fes_fit_flag_names[b]);
                json_array_append_new(jf, json_string(fes_fit_flag_names[b]));
            }
        char *list = e->well_determined ? determined : undetermined;
        size_t u = strlen(list);
        snprintf(list + u, sizeof undetermined - u, "%s%s", u ? ", " : "", fes_iparam_names[i]);
        study_md(s, "| %s | %s | %.6g | %.6g | %.6g | %.3g | %.2f | %+.2f | %+.3f | %s |\n",
                 fes_iparam_names[i], fes_iparam_units[i], e->truth, e->start, e->estimate,
                 e->se, e->se_pct, e->error_se, e->error_pct, fl);
        json_array_append_new(
            jp, json_pack("{s:s,s:s,s:f,s:f,s:f,s:o,s:o,s:o,s:o,s:b,s:o}", "name",
                          fes_iparam_names[i], "unit", fes_iparam_units[i], "truth", e->truth,
                          "start", e->start, "estimate", e->estimate, "se", cli_num(e->se),
                          "se_pct", cli_num(e->se_pct), "error_se", cli_num(e->error_se),
                          "error_pct", cli_num(e->error_pct), "well_determined",
                          e->well_determined, "flags", jf));
    }
    fes_estimates_summary es;
    fes_estimates_summarise(est, res.nfree, &es);
    study_md(s,
       "\nFlags as in `fes identify`: `large_se` (standard error above half the value), "
       "`correlated` (|r| > 0.99 with another), `undetermined` (a singular direction), "
       "`at_bound`. Poorly determined here: %s (a flag, or a standard error of %.0f %% of the "
       "value or more).\n\n![identification](ident.png)\n\n",
       undetermined[0] ? undetermined : "none", FES_POORLY_DETERMINED_PCT);
    json_object_set_new(
        s->root, "identification",
        json_pack("{s:o,s:o,s:s,s:f,s:f,s:I,s:I,s:o,s:o,s:f,s:I,s:f,s:o}", "truth",
                  fes_model_json(&truth), "start", fes_model_json(&start), "protocol",
                  "1 s on / 1 s off CFT30, alpha 1", "duration_ms", tr->end_ms, "noise_sd_n",
                  sigma, "seed", (json_int_t)s->o.seed, "n_samples", (json_int_t)n, "G",
                  cli_num(res.G), "condition_number", cli_num(res.cond), "fit_s", fit_s,
                  "evaluations", (json_int_t)res.evals, "fresh_ms", fo.fresh_ms, "parameters",
                  jp));
    json_object_set_new(json_object_get(s->root, "identification"), "fit",
                        fes_model_json(&res.params));
    snprintf(s->readme[3], sizeof s->readme[3],
             "From a %.3g-minute synthetic fatiguing recording with 2 N of noise, the staged "
             "fatigue fit recovers %s within %.2f %% of the truth in %.1f s, every estimate "
             "within %.1f standard errors of it%s%s%s.",
             tr->end_ms / 60000.0, determined[0] ? determined : "no parameter",
             es.worst_error_pct, fit_s, es.worst_error_se,
             undetermined[0] ? "; these data leave " : "", undetermined,
             undetermined[0] ? " poorly determined (a standard error of 10 % of the value or "
                               "more), and the fit says so"
                             : "");

    char body[2048];
    snprintf(body, sizeof body,
             "  set multiplot layout 2,1 title 'Fatigue identified from a %.0f s synthetic "
             "recording (2 N noise)'\n"
             "  set grid\n  set lmargin at screen 0.09\n  set rmargin at screen 0.80\n"
             "  set key outside right top\n  set xrange [0:%.0f]\n"
             "  set ylabel 'peak force of each train (N)'\n  set yrange [0:*]\n"
             "  plot 'ident_bursts.csv' every ::1 using 2:3 with lines lw 4 lc rgb '#b0b0b0' "
             "title 'truth', \\\n"
             "       '' every ::1 using 2:4 with lines lw 1.5 dt 2 lc rgb '#c0392b' title "
             "'identified model'\n"
             "  set xlabel 'time (s)'\n  set ylabel 'state / rest value (truth)'\n"
             "  set key outside right center\n"
             "  plot 'ident_bursts.csv' every ::1 using 2:($5/%.10g) with lines lw 4 lc rgb "
             "'#aec7e8' title 'A truth', \\\n"
             "       '' every ::1 using 2:($6/%.10g) with lines lw 1.5 dt 2 lc rgb '#1f77b4' "
             "title 'A fit', \\\n"
             "       '' every ::1 using 2:($7/%.10g) with lines lw 4 lc rgb '#ffbb78' title "
             "'tau1 truth', \\\n"
             "       '' every ::1 using 2:($8/%.10g) with lines lw 1.5 dt 2 lc rgb '#ff7f0e' "
             "title 'tau1 fit', \\\n"
             "       '' every ::1 using 2:($9/%.10g) with lines lw 4 lc rgb '#98df8a' title "
             "'Km truth', \\\n"
             "       '' every ::1 using 2:($10/%.10g) with lines lw 1.5 dt 2 lc rgb '#2ca02c' "
             "title 'Km fit'\n"
             "  unset multiplot",
             1e-3 * tr->end_ms, 1e-3 * tr->end_ms, truth.A, truth.A, truth.tau1_ms, truth.tau1_ms,
             truth.Km, truth.Km);
    study_figure(s, "ident", 1000, 760, body);
    rc = 0;
out:
    fes_ofile_abort(&od);
    fes_ofile_abort(&op);
    fes_ofile_abort(&ob);
    fes_fit_result_release(&res);
    free(bt);
    free(bf);
    free(t);
    free(f);
    fes_ident_free(id);
    fes_train_free(tr);
    return rc;
}

