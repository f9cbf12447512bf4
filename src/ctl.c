/*
 * ctl.c - the per-pulse controller step of fes/ctl.h: the law (the PID
 * or another fes_ctl_law), the delay line, the fault latch and the
 * actuation, once for every loop that stimulates.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fes/ctl.h"
#include "fes_internal.h"

double fes_ctl_alpha_max_for(const fes_params *p, double i_ident_ma, double i_max_ma)
{
    if (p->has_recruitment)
        return fes_recruit_lambda(&p->recruitment, i_max_ma);
    return i_max_ma / i_ident_ma;
}

double fes_ctl_current_for(const fes_params *p, double i_ident_ma, double i_max_ma,
                               double alpha, double *scale)
{
    double i, sc;
    if (!p->has_recruitment) {
        i = alpha * i_ident_ma;
        sc = alpha;
    } else if (!(alpha > 0)) {
        /* 0 mA is no pulse at all, whatever lambda(0) says. */
        i = sc = 0.0;
    } else {
        i = fes_recruit_current(&p->recruitment, alpha);
        if (!(i <= i_max_ma))
            i = i_max_ma; /* also +inf: alpha above the curve's supremum */
        sc = i > 0 ? fes_recruit_lambda(&p->recruitment, i) : 0.0;
    }
    if (scale)
        *scale = sc;
    return i;
}

double fes_ctl_scale_for(const fes_params *p, double i_ident_ma, double current_ma)
{
    double scale = p->has_recruitment
                       ? (current_ma > 0 ? fes_recruit_lambda(&p->recruitment, current_ma) : 0.0)
                       : current_ma / i_ident_ma;
    return scale >= 0 ? scale : 0.0; /* lambda < 0, below the threshold: no calcium */
}

/* ---- actuation by width ---- */

void fes_ctl_actuation_init(fes_ctl_actuation *a)
{
    a->actuate = FES_ACTUATE_CURRENT;
    a->current_ma = FES_NAN;
    a->width_min_us = FES_CTL_WIDTH_MIN_DEFAULT_US;
    a->width_max_us = FES_CTL_WIDTH_MAX_DEFAULT_US;
    a->pulse_width_us = FES_NAN;
}

int fes_ctl_check_actuation(const fes_ctl_actuation *a, const fes_params *p, fes_error *err)
{
    if (!isnan(a->pulse_width_us) && !(isfinite(a->pulse_width_us) && a->pulse_width_us > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "pulse width %.9g us: must be finite and > 0", a->pulse_width_us);
    if (a->actuate == FES_ACTUATE_CURRENT)
        return FES_OK;
    if (a->actuate != FES_ACTUATE_WIDTH)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "unknown actuation %d",
                             (int)a->actuate);
    if (!p->has_width)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "actuation by width needs a model whose force depends on the "
                             "width (a width block, e.g. ding2007)");
    if (!(isfinite(a->current_ma) && a->current_ma > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "current %.9g mA: must be finite and > 0", a->current_ma);
    if (!(isfinite(a->width_min_us) && isfinite(a->width_max_us) && a->width_min_us >= 0 &&
          a->width_min_us <= a->width_max_us))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "widths %.9g to %.9g us: need finite 0 <= min <= max",
                             a->width_min_us, a->width_max_us);
    return FES_OK;
}

double fes_ctl_width_for(const fes_width *w, const fes_ctl_actuation *a, double q)
{
    if (!(q > 0)) /* no force asked for (or NaN): the least charge */
        return a->width_min_us;
    /* widths go out in whole us (what a stimulator takes) */
    double pd = round(fes_width_inverse(w, q)); /* +inf beyond the curve */
    if (!(pd >= a->width_min_us)) /* also NaN */
        pd = a->width_min_us;
    if (pd > a->width_max_us)
        pd = a->width_max_us;
    return pd;
}

/* ---- the PID as a law ---- */

static void pid_reset(void *self) { fes_pid_reset(self); }

static int pid_step(void *self, double t_ms, double measured_n, double ref_n, double *alpha)
{
    (void)t_ms; /* per-pulse gains: the PID has no time in it (fes/pid.h) */
    *alpha = fes_pid_update(self, ref_n, measured_n);
    return FES_OK;
}

static fes_pid_fault pid_fault(const void *self) { return fes_pid_get_fault(self); }

const fes_ctl_law fes_ctl_pid_law = {"pid", pid_reset, pid_step, pid_fault};

/* ---- the step ---- */

int fes_ctl_init(fes_ctl *c, const fes_ctl_law *law, void *self, const fes_params *p,
                 double i_ident_ma, double i_max_ma, size_t delay, double *queue,
                 fes_error *err)
{
    if (!law || !law->step)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "controller: no control law");
    if (!(isfinite(i_ident_ma) && i_ident_ma > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "i_ident %.9g mA: must be finite and > 0", i_ident_ma);
    if (!(isfinite(i_max_ma) && i_max_ma > 0))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "i_max %.9g mA: must be finite and > 0", i_max_ma);
    if (delay > 0 && !queue)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "a delay of %zu pulses needs a delay line", delay);
    c->law = law;
    c->self = self;
    c->p = *p;
    c->i_ident_ma = i_ident_ma;
    c->i_max_ma = i_max_ma;
    c->delay = delay;
    c->queue = delay > 0 ? queue : NULL;
    fes_ctl_actuation_init(&c->act);
    fes_ctl_reset(c);
    return FES_OK;
}

int fes_ctl_check_current(const fes_ctl_actuation *a, double i_max_ma, fes_error *err)
{
    if (a->actuate != FES_ACTUATE_WIDTH)
        return FES_OK;
    /* the fixed current is commanded at every pulse, whatever the law says:
     * it must be within the session's limit, and so its charge at the
     * widest pulse */
    if (!(a->current_ma <= i_max_ma))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "current %.9g mA is above i_max %.9g mA", a->current_ma, i_max_ma);
    double q_uc = a->current_ma * a->width_max_us * 1e-3;
    if (!(q_uc <= FES_LIMIT_CHARGE_MAX_UC))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "current %.9g mA for %.9g us is %.9g uC a phase: above the limit "
                             "of %.9g uC",
                             a->current_ma, a->width_max_us, q_uc, FES_LIMIT_CHARGE_MAX_UC);
    return FES_OK;
}

int fes_ctl_set_actuation(fes_ctl *c, const fes_ctl_actuation *a, fes_error *err)
{
    int rc = fes_ctl_check_actuation(a, &c->p, err);
    if (rc < 0 || (rc = fes_ctl_check_current(a, c->i_max_ma, err)) < 0)
        return rc;
    c->act = *a;
    return FES_OK;
}

int fes_ctl_init_pid(fes_ctl *c, const fes_pid_gains *g, const fes_pid_options *o,
                     const fes_params *p, double i_ident_ma, double i_max_ma, size_t delay,
                     double *queue, fes_error *err)
{
    const char *why = NULL;
    if (fes_pid_init(&c->pid, g, o, &why) < 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "controller: %s", why);
    return fes_ctl_init(c, &fes_ctl_pid_law, &c->pid, p, i_ident_ma, i_max_ma, delay, queue,
                        err);
}

void fes_ctl_reset(fes_ctl *c)
{
    if (c->law->reset)
        c->law->reset(c->self);
    if (c->delay > 0)
        memset(c->queue, 0, c->delay * sizeof *c->queue);
    c->qhead = 0;
    c->k = 0;
    c->fault = FES_PID_FAULT_NONE;
    c->fault_pulse = 0;
    c->fault_t_ms = FES_NAN;
}

int fes_ctl_step(fes_ctl *c, double t_ms, double measured_n, double ref_n, fes_ctl_out *out)
{
    double cmd = 0.0;
    int rc = c->law->step(c->self, t_ms, measured_n, ref_n, &cmd);
    int tripped = 0;
    if (!fes_ctl_faulted(c)) {
        fes_pid_fault f = c->law->fault ? c->law->fault(c->self) : FES_PID_FAULT_NONE;
        /* Whatever the law says, non-finite inputs or output stop it: the
         * latch is the loop's, not a property each law must get right. */
        if (f == FES_PID_FAULT_NONE && !(isfinite(measured_n) && isfinite(ref_n)))
            f = FES_PID_FAULT_INPUT;
        if (f == FES_PID_FAULT_NONE && (rc < 0 || !isfinite(cmd)))
            f = FES_PID_FAULT_OVERFLOW;
        if (f != FES_PID_FAULT_NONE) {
            c->fault = f;
            c->fault_pulse = c->k;
            c->fault_t_ms = t_ms;
            tripped = 1;
            /* Stop at once: what was queued before the fault is not delivered. */
            if (c->delay > 0)
                memset(c->queue, 0, c->delay * sizeof *c->queue);
        }
    }
    int faulted = fes_ctl_faulted(c);
    if (faulted && !isfinite(cmd))
        cmd = 0.0;
    double alpha = cmd;
    if (c->delay > 0) {
        alpha = c->queue[c->qhead];
        c->queue[c->qhead] = faulted ? 0.0 : cmd;
        c->qhead = (c->qhead + 1) % c->delay;
    }
    if (faulted)
        alpha = 0.0;
    double scale, current, width = c->act.pulse_width_us;
    if (c->act.actuate == FES_ACTUATE_WIDTH) {
        /* A zero current is no pulse; the width stays within its limits. */
        width = fes_ctl_width_for(&c->p.width, &c->act, faulted ? 0.0 : alpha);
        current = faulted ? 0.0 : c->act.current_ma;
        scale = fes_ctl_scale_for(&c->p, c->i_ident_ma, current);
    } else {
        current = fes_ctl_current_for(&c->p, c->i_ident_ma, c->i_max_ma, alpha, &scale);
    }
    if (c->k < SIZE_MAX)
        c->k++;
    out->alpha_cmd = cmd;
    out->alpha = alpha;
    out->current_ma = current;
    out->scale = scale;
    out->width_us = width;
    out->faulted = faulted;
    out->tripped = tripped;
    return faulted ? FES_ESTATE : FES_OK;
}

/* ---- text ---- */

int fes_pid_gains_parse(const char *text, fes_pid_gains *g)
{
    double v[3];
    const char *p = text;
    for (int i = 0; i < 3; i++) {
        const char *e = i < 2 ? strchr(p, ',') : p + strlen(p);
        if (!e || fes_parse_number(p, e, &v[i]) < 0)
            return FES_EPARSE;
        p = e + 1;
    }
    g->Kp = v[0];
    g->Ki = v[1];
    g->Kd = v[2];
    return FES_OK;
}
