/*
 * identify_motion.c - identification from the knee's motion: the angle
 * observable of a problem (its recordings hold the knee angle, its
 * objective the angle's mean squared error), the angle's evaluation from
 * rest at a recording's first angle, and the rules of the muscle's and
 * the joint's fits (see fes/identify.h and docs/knee.md).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/identify.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "identify_internal.h"
#include "sim_kernel.h"

int fes_ident_set_observable(fes_ident *id, fes_ident_observable obs, fes_error *err)
{
    if (obs != FES_IDENT_FORCE && obs != FES_IDENT_ANGLE)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0, "unknown observable %d",
                             (int)obs);
    if (id->nrec > 0 && obs != id->observe)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the observable is set before the first recording");
    id->observe = obs;
    return FES_OK;
}

fes_ident_observable fes_ident_observable_of(const fes_ident *id) { return id->observe; }

double fes_ident_theta0_deg(const fes_ident *id, size_t r)
{
    return r < id->nrec ? id->rec[r].theta0_deg : FES_NAN;
}

double fes_ident_release_angle(const fes_train *tr, const double *t_ms, const double *theta_deg,
                               size_t n)
{
    double sum = 0.0;
    size_t m = 0;
    while (tr->n > 0 && m < n && t_ms[m] < tr->t_ms[0])
        sum += theta_deg[m++];
    return m > 0 ? sum / (double)m : theta_deg[0];
}

int fes_ident_release_train(fes_train *dst, const fes_train *src, double t0_ms, fes_error *err)
{
    for (size_t i = 0; i < src->n; i++) {
        double cur = src->current_ma ? src->current_ma[i] : FES_NAN;
        int rc = fes_train_add_pulse_w(dst, src->t_ms[i] - t0_ms, src->alpha[i], cur,
                                       fes_train_pulse_width(src, i), err);
        if (rc < 0)
            return rc;
    }
    double end = src->end_ms - t0_ms;
    if (!(end >= dst->end_ms))
        end = dst->end_ms; /* a rest that ended before the release */
    return fes_train_set_end(dst, end, err);
}

int fes_ident_angle_eval(const fes_ident *id, const fes_params *p, const record *rec, double *out,
                         double limit, double *sse)
{
    /* released at rest at the first sample: a leg-drop test lets go of a
     * still shank, and a swing starts from the knee at rest (at the mean
     * angle before its first pulse); a velocity from the first samples'
     * difference would only add their noise */
    fes_params q = *p;
    if (!fes_ident_theta0_free(id))
        q.joint.theta0_deg = rec->theta0_deg; /* else the fitted one, in p */
    q.joint.omega0_deg_s = 0.0;
    fes_sim s;
    int rc = fes_sim_init(&s, &q, id->dt_ms, NULL);
    if (rc < 0)
        return rc;
    size_t next = 0;
    double acc = sse ? *sse : 0.0;
    for (size_t k = 0; k < rec->n; k++) {
        /* the times start at 0 (the release) and increase */
        if ((rc = fes_knee_run_to_(&s, rec->tr, &next, NULL, rec->t_ms[k])) < 0)
            return rc;
        const double th = fes_sim_theta_deg(&s);
        if (!sse) {
            out[k] = th;
            continue;
        }
        const double d = th - rec->force_n[k];
        acc += d * d;
        if (acc > limit)
            break;
    }
    if (sse)
        *sse = acc;
    return FES_OK;
}

int fes_ident_theta0_free(const fes_ident *id)
{
    for (size_t k = 0; k < id->nfree; k++)
        if (id->which[k] == FES_IP_THETA0)
            return 1;
    return 0;
}

/* The first free quantity of the joint's (joint = 1) or of the muscle's
 * (0), or -1; the release angle is neither (it goes with both). */
static int first_of(const fes_ident *id, int joint)
{
    for (size_t k = 0; k < id->nfree; k++)
        if (id->which[k] != FES_IP_THETA0 && fes_iparam_is_joint(id->which[k]) == joint)
            return id->which[k];
    return -1;
}

int fes_ident_check_motion(const fes_ident *id, fes_error *err)
{
    const int jq = first_of(id, 1), mq = first_of(id, 0);
    if (id->observe != FES_IDENT_ANGLE) {
        const int any = jq >= 0 ? jq : fes_ident_theta0_free(id) ? FES_IP_THETA0 : -1;
        if (any >= 0)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                                 "'%s' is free but the recordings hold force: the joint's "
                                 "parameters are fitted from recordings of the knee's angle",
                                 fes_iparam_names[any]);
        return FES_OK;
    }
    if (!id->model.has_joint)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "the recordings hold the knee's angle but the model has no joint");
    if (jq >= 0 && mq >= 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "'%s' (the muscle's) and '%s' (the joint's) cannot be fitted "
                             "together: the muscle's parameters come from a stimulated swing "
                             "with the joint's held, the joint's from a pendulum (leg-drop) "
                             "test without pulses",
                             fes_iparam_names[mq], fes_iparam_names[jq]);
    for (size_t k = 0; k < id->nfree; k++)
        if (id->which[k] == FES_IP_OFFSET)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), NULL, 0,
                             "'offset' is a force offset: a fit of the knee's angle has none");
    for (size_t r = 0; r < id->nrec; r++) {
        const record *rec = &id->rec[r];
        if (jq >= 0 && rec->tr->n > 0)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), rec->name, 0,
                                 "'%s' is free but the recording's train has %zu pulse%s: the "
                                 "joint's parameters are fitted from a pendulum (leg-drop) "
                                 "test, a train without pulses (rest:D)",
                                 fes_iparam_names[jq], rec->tr->n, rec->tr->n > 1 ? "s" : "");
        if (mq >= 0 && rec->tr->n == 0)
            return fes_error_set(err, FES_FAIL(FES_EINVAL), rec->name, 0,
                                 "'%s' is free but the recording's train has no pulse: the "
                                 "muscle's parameters are fitted from a stimulated swing",
                                 fes_iparam_names[mq]);
    }
    return FES_OK;
}
