/*
 * fuzz.h - the entry points of the fuzz harnesses, shared by the libFuzzer
 * binaries (one per target, built by `make fuzz`) and by
 * tests/test_fuzz_regress.c, which replays the kept inputs through exactly
 * the same code in the normal build.
 *
 * Each entry point feeds one input to a parser and checks invariants on the
 * outcome (valid outputs on success; a message and no leak on failure). A
 * broken invariant calls fes_fuzz_violation, which never returns: the
 * fuzzers abort (libFuzzer then saves the input), the replay test fails
 * with the file's name.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_FUZZ_H
#define FES_FUZZ_H

#include <stddef.h>
#include <stdint.h>

#include "fes/train.h"

/* One input through each target. Always return 0 (libFuzzer's contract). */
int fes_fuzz_spec(const uint8_t *data, size_t size);
int fes_fuzz_csv(const uint8_t *data, size_t size);
int fes_fuzz_json(const uint8_t *data, size_t size);
int fes_fuzz_ref(const uint8_t *data, size_t size);
int fes_fuzz_proto(const uint8_t *data, size_t size);
int fes_fuzz_sm2(const uint8_t *data, size_t size);
int fes_fuzz_sm4(const uint8_t *data, size_t size);
int fes_fuzz_gptext(const uint8_t *data, size_t size);
int fes_fuzz_view(const uint8_t *data, size_t size);

/* Report a broken invariant and do not return. Defined by fuzz_abort.c for
 * the fuzzers and by the replay test. */
_Noreturn void fes_fuzz_violation(const char *file, int line, const char *what);

#define FUZZ_CHECK(cond) \
    ((cond) ? (void)0 : fes_fuzz_violation(__FILE__, __LINE__, #cond))

/* ---- fuzz_util.c: helpers of more than one target ---- */

/* Write size bytes to an anonymous in-memory file (created once, rewritten
 * on every call) and return a path that opens it, so the readers that take
 * a path (fes_series_read, fes_pulses_read, fes_params_from_json_file) run
 * on the input without touching the disk. */
const char *fes_fuzz_memfile(const uint8_t *data, size_t size);

/* The invariants of any train a parser returns: n within the limit, times
 * finite, >= 0, <= FES_TRAIN_MAX_MS and strictly increasing, alphas finite
 * and >= 0, currents NaN or finite and >= 0, end finite, >= the last pulse
 * and <= FES_TRAIN_MAX_MS. */
void fes_fuzz_check_train(const fes_train *tr);

/* The invariants of a failure's report: rc < 0 is the code in err, the
 * message is set, and message and source are one printable line (no byte
 * below 0x20 nor 0x7f), as the CLI prints them on one line of stderr. */
void fes_fuzz_check_error(int rc, const fes_error *err);

/* A NUL-terminated copy of the input (a NUL inside ends the text early,
 * as it would on a command line), from libc's malloc: the harness's own
 * memory is not the library's and must not count in the leak check. */
char *fes_fuzz_cstring(const uint8_t *data, size_t size);

/* Each fuzz_<target>.c ends with FES_FUZZ_MAIN(its entry point): libFuzzer's
 * hook in the fuzzers, nothing in the replay test (which links all three). */
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
#ifdef FES_FUZZ_REPLAY
#define FES_FUZZ_MAIN(entry)
#else
#define FES_FUZZ_MAIN(entry)                                      \
    int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) \
    {                                                             \
        return entry(data, size);                                 \
    }
#endif

#endif
