/*
 * stim_internal.h - what the stimulator machines (stim_driver.c,
 * stim_device.c) share with stim_limits.c.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_STIM_INTERNAL_H
#define FES_STIM_INTERNAL_H

#include "fes/stim.h"

/* Append n bytes; FES_ERANGE (nothing appended) when they do not fit. */
int fes_stim_queue(fes_stim_bytes *q, const uint8_t *b, size_t n);
/* Drop the first n bytes (they were written). */
void fes_stim_bytes_consume(fes_stim_bytes *q, size_t n);

#endif
