/*
 * sm_test.h - what test_sm2.c and test_sm4.c share: frames written as the
 * vendor documents print them ("F0 81 47 ...") turned into bytes.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SM_TEST_H
#define FES_SM_TEST_H

#include <stdint.h>
#include <stdio.h>

#include "test_util.h"

/* Hex bytes separated by spaces -> out; returns the count. */
static inline size_t sm_hex(const char *s, uint8_t *out)
{
    size_t n = 0;
    while (*s) {
        if (*s == ' ') {
            s++;
            continue;
        }
        unsigned v;
        assert_int_equal(sscanf(s, "%2x", &v), 1);
        out[n++] = (uint8_t)v;
        s += 2;
    }
    return n;
}

#endif
