/*
 * test_noise.c - the noise source: reproducible by seed, mean 0 and the
 * requested standard deviation (checked against the sampling error).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>

#include "fes/noise.h"
#include "test_util.h"

static void moments_and_reproducibility(void **state)
{
    (void)state;
    const double sigma = 2.35;
    const int n = 200000;
    fes_noise *a = fes_noise_alloc(42, sigma), *b = fes_noise_alloc(42, sigma);
    fes_noise *c = fes_noise_alloc(43, sigma);
    double s = 0, s2 = 0;
    int differ = 0;
    for (int i = 0; i < n; i++) {
        double x = fes_noise_draw(a);
        assert_true(x == fes_noise_draw(b));
        differ += x != fes_noise_draw(c);
        s += x;
        s2 += x * x;
    }
    double mean = s / n, sd = sqrt(s2 / n - mean * mean);
    /* 5 standard errors: sigma/sqrt(n) for the mean, sigma/sqrt(2n) for the sd */
    fes_assert_abs(mean, 0.0, 5 * sigma / sqrt(n));
    fes_assert_abs(sd, sigma, 5 * sigma / sqrt(2.0 * n));
    assert_true(differ > n - 10);
    fes_noise_free(a);
    fes_noise_free(b);
    fes_noise_free(c);
    fes_noise *z = fes_noise_alloc(1, 0.0);
    fes_assert_abs(fes_noise_draw(z), 0.0, 0);
    double u = fes_noise_uniform(z);
    assert_true(u >= 0 && u < 1);
    fes_noise_free(z);
    assert_null(fes_noise_alloc(1, -1.0));
    assert_null(fes_noise_alloc(1, (double)NAN));
    fes_noise_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(moments_and_reproducibility)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
