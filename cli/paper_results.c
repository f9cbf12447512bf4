/*
 * paper_results.c - a loop's settings as the results of `fes paper` state
 * them (paper_results.h), from the library's loop options of a case.
 *
 * SPDX-License-Identifier: MIT
 */
#include "paper_results.h"

void paper_settings_of(const fes_paper_case *c, const fes_control_options *ctl,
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
