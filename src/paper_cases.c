/*
 * paper_cases.c - the experiments of `fes paper` (fes/paper.h): the
 * paper's scenarios and cases, the setup a manifest gives, the force the
 * fitted muscle can reach and the references drawn from it, and the two
 * controllers run side by side.
 *
 * SPDX-License-Identifier: MIT
 */
#include "fes/paper.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/sim.h"
#include "fes/train.h"
#include "fes_internal.h"

const char *const fes_paper_scenario_refs[FES_PAPER_N_SCENARIOS] = {"80@1000", "120@1000",
                                                                    "150@1000"};
const double fes_paper_scenario_n[FES_PAPER_N_SCENARIOS] = {80, 120, 150};
const char *const fes_paper_run_names[FES_PAPER_N_RUNS] = {"80", "120", "150", "staircase"};

const fes_paper_case fes_paper_cases[FES_PAPER_N_CASES] = {
    [FES_PAPER_CASE_PAPER] = {"paper", 1, 20, FES_PID_I_SUM, 1},
    [FES_PAPER_CASE_DEFAULT] = {"default", 0, 20, FES_PID_I_SUM, 1},
    [FES_PAPER_CASE_PAPER_T30] = {"paper_T30", 1, 30, FES_PID_I_SUM, 1},
    [FES_PAPER_CASE_DEFAULT_T30] = {"default_T30", 0, 30, FES_PID_I_SUM, 1},
    [FES_PAPER_CASE_PAPER_TRAPEZOID] = {"paper_trapezoid", 1, 20, FES_PID_I_TRAPEZOID, 0},
    [FES_PAPER_CASE_DEFAULT_TRAPEZOID] = {"default_trapezoid", 0, 20, FES_PID_I_TRAPEZOID, 0},
};

/* The runs' references and names: the scenarios, then the staircase. */
static void set_run_names(fes_paper_setup *su, int paper_names)
{
    su->n_runs = su->n_scen + 1;
    for (size_t i = 0; i < su->n_scen; i++) {
        snprintf(su->run_ref[i], sizeof su->run_ref[i], "%s", su->scen_ref[i]);
        if (paper_names)
            snprintf(su->run_name[i], sizeof su->run_name[i], "%s", fes_paper_run_names[i]);
        else
            snprintf(su->run_name[i], sizeof su->run_name[i], "ref%u", (unsigned)(i + 1));
    }
    snprintf(su->run_ref[su->n_scen], sizeof su->run_ref[0], "%s", su->staircase);
    snprintf(su->run_name[su->n_scen], sizeof su->run_name[0], "staircase");
}

void fes_paper_setup_init(fes_paper_setup *su, const fes_manifest *m)
{
    memset(su, 0, sizeof *su);
    su->user = !m->has_truth;
    su->period_ms = m->period_ms;
    su->i_ident_ma = m->i_ident_ma;
    su->i_max_ma = m->i_max_ma;
    if (m->n_refs > 0) {
        size_t n = m->n_refs;
        for (size_t i = 0; i + 1 < n; i++) {
            snprintf(su->scen_ref[i], sizeof su->scen_ref[i], "%s", m->refs[i]);
            su->scen_max_n[i] = m->ref_max_n[i];
            su->scen_ms[i] = m->ref_ms[i];
        }
        snprintf(su->staircase, sizeof su->staircase, "%s", m->refs[n - 1]);
        su->staircase_max_n = m->ref_max_n[n - 1];
        su->staircase_ms = m->ref_ms[n - 1];
        su->n_scen = n - 1;
        su->refs_from = "manifest";
        set_run_names(su, 0);
    } else if (!su->user) {
        su->n_scen = FES_PAPER_N_SCENARIOS;
        for (size_t i = 0; i < FES_PAPER_N_SCENARIOS; i++) {
            snprintf(su->scen_ref[i], sizeof su->scen_ref[i], "%s", fes_paper_scenario_refs[i]);
            su->scen_max_n[i] = fes_paper_scenario_n[i];
            su->scen_ms[i] = FES_PAPER_SCENARIO_MS;
        }
        snprintf(su->staircase, sizeof su->staircase, "%s", FES_PAPER_STAIRCASE);
        su->staircase_max_n = 180;
        su->staircase_ms = 3 * FES_PAPER_SCENARIO_MS;
        su->refs_from = "paper";
        set_run_names(su, 1);
    } else {
        su->refs_from_data = 1; /* after the identification: fes_paper_reach */
        su->refs_from = "fitted muscle";
    }
}

void fes_paper_case_options(const fes_paper_case *c, const fes_paper_setup *su,
                            const fes_params *model, fes_control_options *ctl)
{
    fes_control_options_init(ctl);
    /* the text's CFT20 is the subject's own period; Fig. 5's MCFT30 stays */
    ctl->period_ms = c->period_ms == 20 ? su->period_ms : c->period_ms;
    ctl->i_ident_ma = su->i_ident_ma;
    ctl->i_max_ma = su->i_max_ma;
    if (c->paper_loop)
        fes_pid_options_paper(&ctl->pid); /* alpha in [0, 1e9], no anti-windup, D on e */
    else
        ctl->pid.alpha_max = fes_ctl_alpha_max_for(model, ctl->i_ident_ma, ctl->i_max_ma);
    ctl->pid.integral = c->integral;
}

double fes_paper_pct(double ours, double theirs) { return 100.0 * (ours - theirs) / theirs; }

int fes_paper_near_bound(double x, double lb, double ub)
{
    double w = ub - lb;
    return x - lb <= 1e-3 * w || ub - x <= 1e-3 * w;
}

/* The references drawn from the reach: a third, a half and two thirds of
 * what the muscle can make at the limit, each held 1 s; the staircase
 * climbs through them: within reach, with room for the controller to
 * correct an overshoot. */
static void default_refs(fes_paper_setup *su)
{
    static const double frac[3] = {1.0 / 3, 0.5, 2.0 / 3};
    double v[3];
    for (int i = 0; i < 3; i++) {
        v[i] = su->reach_n * frac[i];
        /* two significant digits: references a person would write */
        double e = pow(10, floor(log10(v[i])) - 1);
        v[i] = round(v[i] / e) * e;
    }
    su->n_scen = 3;
    for (int i = 0; i < 3; i++) {
        snprintf(su->scen_ref[i], sizeof su->scen_ref[i], "%.4g@1000", v[i]);
        su->scen_max_n[i] = v[i];
        su->scen_ms[i] = 1000;
    }
    snprintf(su->staircase, sizeof su->staircase, "%.4g@1000,%.4g@1000,%.4g@1000", v[0], v[1],
             v[2]);
    su->staircase_max_n = v[2];
    su->staircase_ms = 3000;
    set_run_names(su, 0);
}

fes_status fes_paper_reach(fes_paper_setup *su, const fes_params *model, fes_error *err)
{
    fes_control_options ctl;
    fes_paper_case_options(&fes_paper_cases[FES_PAPER_CASE_DEFAULT], su, model, &ctl);
    double alpha = ctl.pid.alpha_max;
    enum { N_T = 3001 };
    double *t = fes_malloc(2 * N_T * sizeof *t);
    fes_train *tr = fes_train_alloc();
    int rc = FES_OK;
    if (!t || !tr) {
        rc = fes_error_set(err, FES_FAIL(FES_ENOMEM), NULL, 0, "out of memory");
        goto done;
    }
    for (double tp = 0; tp < N_T - 1 && rc == FES_OK; tp += su->period_ms)
        rc = fes_train_add_pulse(tr, tp, alpha, (double)NAN, err);
    for (size_t k = 0; k < N_T && rc == FES_OK; k++)
        t[k] = (double)k;
    if (rc == FES_OK)
        rc = fes_sim_eval(model, tr, 0, t, N_T, t + N_T, NULL, err);
    if (rc < 0)
        goto done;
    double m = 0;
    for (size_t k = 0; k < N_T; k++)
        m = fmax(m, t[N_T + k]);
    su->reach_n = m;
    if (su->refs_from_data)
        default_refs(su);
    rc = FES_OK;
done:
    fes_free(t);
    fes_train_free(tr);
    return rc;
}

int fes_paper_pair_next(fes_control *a, fes_control *b, fes_control_event *ea,
                        fes_control_event *eb, fes_error *err)
{
    int r0 = fes_control_next(a, ea);
    int r1 = r0 == FES_CONTINUE ? fes_control_next(b, eb)
             : r0 == FES_OK     ? fes_control_next(b, NULL)
                                : r0;
    if (r0 < 0 || r1 < 0)
        return fes_error_set(err, FES_FAIL(FES_EBADFUNC), NULL, 0,
                             "the simulation became non-finite");
    if (r0 != r1 || (r0 == FES_CONTINUE && ea->kind != eb->kind))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the two sessions went out of step");
    return r0;
}
