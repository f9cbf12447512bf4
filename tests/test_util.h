/*
 * test_util.h - helpers shared by the cmocka tests: relative/absolute float
 * assertions (cmocka 1.1.5's assert_float_equal casts to float), fixture
 * paths, scratch files.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_TEST_UTIL_H
#define FES_TEST_UTIL_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

/* Fail unless |actual - expected| <= rtol * |expected| (or both are 0). */
#define fes_assert_rel(actual, expected, rtol) \
    fes_assert_rel_impl((actual), (expected), (rtol), #actual, __FILE__, __LINE__)
/* Fail unless |actual - expected| <= atol. */
#define fes_assert_abs(actual, expected, atol) \
    fes_assert_abs_impl((actual), (expected), (atol), #actual, __FILE__, __LINE__)

void fes_assert_rel_impl(double actual, double expected, double rtol, const char *expr,
                         const char *file, int line);
void fes_assert_abs_impl(double actual, double expected, double atol, const char *expr,
                         const char *file, int line);

/* Path of a file under tests/fixtures (static buffer, valid until next call). */
const char *fes_fixture(const char *name);

/* Write text to a fresh scratch file and return its path (static buffer
 * per call slot: up to 8 live paths). The files live in a per-process
 * directory removed at exit. */
const char *fes_scratch_file(const char *name, const char *text);

/* Scale factor for heavy tests: FES_TEST_SCALE in the environment (default
 * 1.0; sanitizer and valgrind passes set it lower). */
double fes_test_scale(void);

#endif
