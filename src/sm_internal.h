/*
 * sm_internal.h - what the two ScienceMode codecs (sm2.c, sm4.c) and the
 * stimulator modules share: the byte-level frame scanner, stuffing and the
 * hard-limit check of one phase.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SM_INTERNAL_H
#define FES_SM_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "fes/sciencemode.h"

/* The scanner's view of either decoder's state. */
typedef struct sm_scan {
    uint8_t *raw;
    size_t cap;
    size_t *n;
    int *in_frame, *escaped, *garbage, *too_long;
} sm_scan;

/* Consume bytes up to the first event: 1 when raw[0..*n) holds a whole
 * frame as received (between start and stop byte), 0 when all n bytes were
 * consumed, FES_EPARSE with *why. */
int fes_sm_scan_feed(const sm_scan *s, const uint8_t *in, size_t n, size_t *used,
                     fes_sm_why *why);

/* Unstuff src[0..n) into dst (cap bytes). Returns the length, or -1 when
 * it ends on a stuffing byte or dst is too small. */
long fes_sm_unstuff(const uint8_t *src, size_t n, uint8_t *dst, size_t cap);

/* Append b stuffed at out[*k] (room checked by the caller: 2 bytes). */
static inline void fes_sm_put(uint8_t *out, size_t *k, uint8_t b)
{
    if (b == FES_SM_START || b == FES_SM_STOP || b == FES_SM_STUFF) {
        out[(*k)++] = FES_SM_STUFF;
        out[(*k)++] = (uint8_t)(b ^ FES_SM_KEY);
    } else {
        out[(*k)++] = b;
    }
}

/* 1 if a phase of current_ma [mA] (sign ignored) for width_us [us] is
 * within the devices' hard limits (FES_SM_*). */
int fes_sm_phase_ok(double current_ma, unsigned width_us);

#endif
