/*
 * test_record.c - the plan of a lab session (src/record.c): what each
 * pulse asks for, the whole plan refused before the first pulse when the
 * stimulator cannot play a pulse of any train, the length of a recording
 * and the identification / validation split.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/record.h"
#include "test_util.h"

static fes_train *train(const char *spec)
{
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_non_null(tr);
    assert_int_equal(fes_train_parse(tr, spec, NULL, NULL, &err), FES_OK);
    return tr;
}

static void ask(void **state)
{
    (void)state;
    fes_record_opts o;
    fes_record_opts_default(&o);
    o.i_ident_ma = 40;
    fes_train *tr = train("cft50:200:w300,cft20:100");
    double c, w;
    fes_record_ask(tr, 0, &o, &c, &w);
    assert_true(c == 40 && w == 300);
    fes_record_ask(tr, tr->n - 1, &o, &c, &w);
    assert_true(c == 40 && w == 500);
    fes_error err;
    assert_int_equal(fes_train_add_pulse(tr, 1000, 1, 25, &err), FES_OK);
    fes_record_ask(tr, tr->n - 1, &o, &c, &w);
    assert_true(c == 25); /* a given current as it stands */
    assert_true(fes_record_length_ms(tr, &o) == 500 + 1000 + 1000);
    fes_train_free(tr);
}

static void check(void **state)
{
    (void)state;
    fes_record_opts o;
    fes_record_opts_default(&o);
    fes_stim_limits lim;
    fes_stim_limits_default(&lim);
    fes_train *ok = train("cft80:1000,rest:500,cft30:1000"), *doublet = train("vft50:300");
    fes_error err;
    const fes_train *plan[2] = {ok, ok};
    assert_int_equal(fes_record_check(plan, 2, &o, &lim, FES_STIM_SM2, 1, &err), FES_OK);
    /* the 5 ms doublet is below the device's 8 ms: refused, naming it */
    plan[1] = doublet;
    assert_int_equal(fes_record_check(plan, 2, &o, &lim, FES_STIM_SM4, 1, &err), FES_ERANGE);
    assert_non_null(strstr(err.msg, "train 2, pulse 2"));
    /* a current above the limit, in the first train */
    plan[1] = ok;
    lim.current_max_ma = 40;
    assert_true(fes_record_check(plan, 2, &o, &lim, FES_STIM_SM2, 1, &err) < 0);
    assert_non_null(strstr(err.msg, "train 1, pulse 1"));
    fes_stim_limits_default(&lim);
    /* the charge: 50 mA x 500 us is 25 uC, over a limit of 20 */
    lim.charge_max_uc = 20;
    assert_true(fes_record_check(plan, 1, &o, &lim, FES_STIM_SM2, 1, &err) < 0);
    fes_stim_limits_default(&lim);
    o.pre_ms = -1;
    assert_int_equal(fes_record_check(plan, 1, &o, &lim, FES_STIM_SM2, 1, &err), FES_EINVAL);
    fes_train_free(ok);
    fes_train_free(doublet);
}

static void split(void **state)
{
    (void)state;
    size_t k;
    fes_error err;
    assert_int_equal(fes_record_split(3, 0, &k, &err), FES_OK);
    assert_int_equal(k, 2);
    assert_int_equal(fes_record_split(1, 0, &k, &err), FES_OK);
    assert_int_equal(k, 1);
    assert_int_equal(fes_record_split(3, 3, &k, &err), FES_OK);
    assert_int_equal(k, 3);
    assert_int_equal(fes_record_split(2, 3, &k, &err), FES_EINVAL);
}

static void currents(void **state)
{
    (void)state;
    fes_train *tr = fes_train_alloc();
    fes_error err;
    assert_int_equal(fes_train_add_pulse(tr, 10, 1, 20, &err), FES_OK);
    assert_int_equal(fes_train_add_pulse(tr, 30, 0.5, (double)NAN, &err), FES_OK);
    fes_record_alpha_of_currents(tr, 40);
    assert_true(tr->alpha[0] == 0.5 && isnan(tr->current_ma[0]));
    assert_true(tr->alpha[1] == 0.5);
    fes_train_free(tr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(ask), cmocka_unit_test(check),
                                       cmocka_unit_test(split), cmocka_unit_test(currents)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
