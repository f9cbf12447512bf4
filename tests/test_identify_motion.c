/*
 * test_identify_motion.c - identification from the knee's motion: the
 * finite-difference information (fes_fim_add_fd) against the force's
 * propagated one, the angle observable's rules (set before the records,
 * the angles' range, the release at the first sample), the joint's
 * quantities, and a leg-drop fitted back at the library's level.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/design.h"
#include "fes/identify.h"
#include "fes/joint.h"
#include "fes/motion.h"
#include "fes/sim.h"
#include "fes_internal.h"
#include "test_util.h"

/* A train of a CFT of period_ms for cft_ms (none for 0), then a rest. */
static fes_train *train_of(double period_ms, double cft_ms, double rest_ms)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_non_null(tr);
    if (cft_ms > 0)
        assert_int_equal(fes_train_add_cft(tr, period_ms, cft_ms, &err), FES_OK);
    if (rest_ms > 0)
        assert_int_equal(fes_train_add_rest(tr, rest_ms, &err), FES_OK);
    return tr;
}

/* The force on the 1 ms grid of a train at free values x (the setup's). */
typedef struct force_model {
    const fes_fim_setup *s;
    const fes_train *tr;
    const double *t;
    size_t n;
} force_model;

static int force_values(void *ctx, const double *x, double *out)
{
    const force_model *m = ctx;
    fes_params p = m->s->model;
    for (size_t k = 0; k < m->s->nfree; k++) {
        fes_iparam_set(&p, m->s->which[k], x[k], NULL);
        if (m->s->which[k] == FES_IP_KM && m->s->r0_tie)
            p.R0 = p.Km + fes_params_r0_offset(&p);
    }
    return fes_sim_eval(&p, m->tr, m->s->dt_max_ms, m->t, m->n, out, NULL, NULL);
}

/* The information by central differences of the simulator agrees with the
 * propagated one, which fes design uses, within the differences' error. */
static void fd_information_matches_the_propagated_one(void **state)
{
    (void)state;
    fes_params p;
    fes_params_preset("paper", &p);
    const int which[4] = {FES_IP_A, FES_IP_TAU1, FES_IP_TAU2, FES_IP_KM};
    fes_fim_setup s;
    fes_error err;
    assert_int_equal(fes_fim_setup_init(&s, &p, which, 4, 1, 0.0, &err), FES_OK);
    fes_train *tr = train_of(40.0, 600.0, 300.0);
    const size_t n = fes_fim_grid_count(tr);
    double *t = fes_malloc(n * sizeof *t), *work = fes_malloc(n * 6 * sizeof *work);
    assert_non_null(t);
    assert_non_null(work);
    for (size_t i = 0; i < n; i++)
        t[i] = (double)i;
    double M1[16] = {0}, M2[16] = {0};
    assert_int_equal(fes_fim_add(&s, tr, t, n, work, M1, NULL, &err), FES_OK);
    force_model fm = {&s, tr, t, n};
    assert_int_equal(fes_fim_add_fd(&s, force_values, &fm, n, work, M2, &err), FES_OK);
    for (size_t a = 0; a < 4; a++)
        for (size_t b = 0; b < 4; b++) {
            const double scale = sqrt(M1[a * 4 + a] * M1[b * 4 + b]);
            assert_true(fabs(M2[a * 4 + b] - M1[a * 4 + b]) < 1e-6 * scale);
            assert_true(M2[a * 4 + b] == M2[b * 4 + a]);
        }
    fes_free(t);
    fes_free(work);
    fes_train_free(tr);
}

/* A leg-drop simulated with fes_run from 20 deg and fitted back from its
 * angle: the joint's two values within 1e-6; the release angle is the
 * first sample's (the model's theta0 is not used). */
static void a_leg_drop_is_fitted_back(void **state)
{
    (void)state;
    fes_params truth;
    fes_params_preset("ding2003", &truth);
    fes_joint_preset("knee", &truth.joint);
    truth.has_joint = 1;
    truth.joint.damping_nms_per_rad = 0.45;
    truth.joint.passive_scale = 1.6;
    truth.joint.theta0_deg = 20.0;
    fes_train *tr = train_of(0.0, 0.0, 1500.0);
    fes_run run;
    fes_error err;
    assert_int_equal(fes_run_init(&run, &truth, tr, 0.0, 2.0, FES_NAN, &err), FES_OK);
    const size_t n = fes_run_count(&run);
    double *t = fes_malloc(n * sizeof *t), *th = fes_malloc(n * sizeof *th);
    fes_sample smp;
    for (size_t k = 0; k < n; k++) {
        assert_int_equal(fes_run_next(&run, &smp), FES_CONTINUE);
        t[k] = smp.t_ms;
        th[k] = smp.theta_deg;
    }
    fes_params model = truth;
    fes_joint_preset("knee", &model.joint); /* theta0 77 deg: not the release */
    fes_ident *id = fes_ident_alloc();
    assert_non_null(id);
    assert_int_equal(fes_ident_set_observable(id, FES_IDENT_ANGLE, &err), FES_OK);
    const int which[2] = {FES_IP_DAMPING, FES_IP_PASSIVE_SCALE};
    assert_int_equal(fes_ident_set_model(id, &model, &err), FES_OK);
    assert_int_equal(fes_ident_set_free(id, which, 2, &err), FES_OK);
    assert_int_equal(fes_ident_add_record(id, "drop", tr, t, th, n, &err), FES_OK);
    assert_true(fes_ident_theta0_deg(id, 0) == 20.0);
    /* the observable is the problem's: not changed once a record is in */
    assert_int_equal(fes_ident_set_observable(id, FES_IDENT_FORCE, &err), FES_EINVAL);
    fes_fit_options o;
    fes_fit_options_init(&o);
    o.runs = 2;
    o.iters = 20;
    o.n_threads = 1;
    fes_fit_result res;
    assert_int_equal(fes_fit(id, &o, &res, &err), FES_OK);
    fes_assert_rel(res.params.joint.damping_nms_per_rad, 0.45, 1e-6);
    fes_assert_rel(res.params.joint.passive_scale, 1.6, 1e-6);
    assert_true(res.G < 1e-20);
    assert_true(isfinite(res.se[0]) && isfinite(res.se[1]));
    fes_fit_result_release(&res);
    fes_ident_free(id);
    fes_free(t);
    fes_free(th);
    fes_train_free(tr);
}

/* The rules a problem of the angle checks. */
static void the_angle_observable_s_rules(void **state)
{
    (void)state;
    fes_error err;
    fes_params p;
    fes_params_preset("ding2003", &p); /* no joint */
    fes_train *rest = train_of(0.0, 0.0, 10.0), *cft = train_of(25.0, 10.0, 0.0);
    const double t[3] = {0, 1, 2}, ok[3] = {77, 77, 77}, far[3] = {77, 77, 181};
    const double late_t[3] = {5, 6, 7};
    fes_ident *id = fes_ident_alloc();
    assert_int_equal(fes_ident_set_observable(id, (fes_ident_observable)7, &err), FES_EINVAL);
    assert_int_equal(fes_ident_set_observable(id, FES_IDENT_ANGLE, &err), FES_OK);
    assert_int_equal(fes_ident_add_record(id, "r", rest, t, far, 3, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "sample 3 (t = 2 ms): angle 181 deg is beyond +-180 deg"));
    assert_int_equal(fes_ident_add_record(id, "r", cft, late_t, ok, 3, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "comes before its first sample"));
    /* a swing's knee starts at the mean angle before its first pulse */
    fes_train *later = fes_train_alloc();
    assert_int_equal(fes_train_add_rest(later, 1.5, &err), FES_OK);
    assert_int_equal(fes_train_add_cft(later, 25.0, 10.0, &err), FES_OK);
    const double pre[3] = {76.0, 78.5, 60.0};
    assert_int_equal(fes_ident_add_record(id, "pre", later, t, pre, 3, &err), FES_OK);
    assert_true(fes_ident_theta0_deg(id, 0) == 77.25);
    fes_train_free(later);
    /* the joint's quantities need a joint block */
    const int damping = FES_IP_DAMPING;
    assert_int_equal(fes_ident_set_free(id, &damping, 1, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "no joint block"));
    /* an angle fit of a model without a joint is refused before any work */
    assert_int_equal(fes_ident_add_record(id, "r", cft, t, ok, 3, &err), FES_OK);
    assert_int_equal(fes_ident_set_model(id, &p, &err), FES_OK);
    fes_fit_options o;
    fes_fit_options_init(&o);
    fes_fit_result res;
    assert_int_equal(fes_fit(id, &o, &res, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "the model has no joint"));
    fes_fit_result_release(&res);
    /* a force problem refuses the joint's quantities */
    fes_ident *f = fes_ident_alloc();
    fes_joint_preset("knee", &p.joint);
    p.has_joint = 1;
    assert_int_equal(fes_ident_set_model(f, &p, &err), FES_OK);
    assert_int_equal(fes_ident_set_free(f, &damping, 1, &err), FES_OK);
    assert_int_equal(fes_ident_add_record(f, "r", cft, t, ok, 3, &err), FES_OK);
    assert_int_equal(fes_fit(f, &o, &res, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "the recordings hold force"));
    fes_fit_result_release(&res);
    const int theta0 = FES_IP_THETA0;
    assert_int_equal(fes_ident_set_free(f, &theta0, 1, &err), FES_OK);
    assert_int_equal(fes_fit(f, &o, &res, &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "'theta0' is free but the recordings hold force"));
    fes_fit_result_release(&res);
    assert_int_equal(fes_iparam_index("damping_nms_per_rad"), FES_IP_DAMPING);
    assert_string_equal(fes_iparam_names[FES_IP_PASSIVE_SCALE], "passive_scale");
    fes_ident_free(f);
    fes_ident_free(id);
    fes_train_free(rest);
    fes_train_free(cft);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(fd_information_matches_the_propagated_one),
        cmocka_unit_test(a_leg_drop_is_fitted_back),
        cmocka_unit_test(the_angle_observable_s_rules),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
