/*
 * paper_results.c - the definitions the steps of `fes paper` and their
 * writers share (paper_results.h): the paper's scenarios and the loop
 * settings of each reading.
 *
 * SPDX-License-Identifier: MIT
 */
#include "paper_results.h"

const char *const paper_scenario_refs[PAPER_N_SCENARIOS] = {"80@1000", "120@1000", "150@1000"};
const double paper_scenario_n[PAPER_N_SCENARIOS] = {80, 120, 150};
const char *const paper_run_names[PAPER_N_RUNS] = {"80", "120", "150", "staircase"};
const char *const paper_run_refs[PAPER_N_RUNS] = {"80@1000", "120@1000", "150@1000",
                                                  PAPER_STAIRCASE};

const paper_case_def paper_cases[PAPER_N_CASES] = {
    [PAPER_CASE_PAPER] = {"paper", 1, 20, FES_PID_I_SUM, 1},
    [PAPER_CASE_DEFAULT] = {"default", 0, 20, FES_PID_I_SUM, 1},
    [PAPER_CASE_PAPER_T30] = {"paper_T30", 1, 30, FES_PID_I_SUM, 1},
    [PAPER_CASE_DEFAULT_T30] = {"default_T30", 0, 30, FES_PID_I_SUM, 1},
    [PAPER_CASE_PAPER_TRAPEZOID] = {"paper_trapezoid", 1, 20, FES_PID_I_TRAPEZOID, 0},
    [PAPER_CASE_DEFAULT_TRAPEZOID] = {"default_trapezoid", 0, 20, FES_PID_I_TRAPEZOID, 0},
};

void paper_case_options(const paper_case_def *c, const paper_setup *su,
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
        ctl->pid.alpha_max = fes_control_alpha_max_for(model, ctl->i_ident_ma, ctl->i_max_ma);
    ctl->pid.integral = c->integral;
}

void paper_settings_of(const paper_case_def *c, const fes_control_options *ctl,
                       paper_settings *s)
{
    s->paper_loop = c->paper_loop;
    s->period_ms = ctl->period_ms;
    s->alpha_min = ctl->pid.alpha_min;
    s->alpha_max = ctl->pid.alpha_max;
    s->anti_windup = ctl->pid.anti_windup;
    s->derivative = ctl->pid.derivative;
    s->integral = c->integral;
    s->i_ident_ma = ctl->i_ident_ma;
    s->i_max_ma = ctl->i_max_ma;
}

double paper_pct(double ours, double theirs) { return 100.0 * (ours - theirs) / theirs; }
