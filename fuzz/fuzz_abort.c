/*
 * fuzz_abort.c - what a broken invariant does in the libFuzzer binaries:
 * say which one and abort, so libFuzzer reports a crash and keeps the
 * input as an artifact. (The replay test defines its own.)
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <stdlib.h>

#include "fuzz.h"

void fes_fuzz_violation(const char *file, int line, const char *what)
{
    fprintf(stderr, "%s:%d: invariant violated: %s\n", file, line, what);
    abort();
}
