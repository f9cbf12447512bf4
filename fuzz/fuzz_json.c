/*
 * fuzz_json.c - libFuzzer target for the JSON model reader:
 * fes_params_from_json_text, and fes_params_from_json_file (through
 * fes_json_read_file) on the same bytes served from an in-memory file.
 *
 * Invariants: accepted parameters pass fes_params_validate and survive the
 * round trip identify's output takes (fes_params_to_json and
 * fes_params_extensions_to_json, dumped at 17 digits, read back bit for
 * bit); a failure is a parse or argument error with a message naming the
 * input, on one printable line; the text and file readers agree on text without a NUL byte (the
 * text reader stops at one, the file reader does not). Nothing leaks,
 * including jansson's allocations, which fes_io_init routes through the
 * library's counter.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdlib.h>
#include <string.h>

#include <jansson.h>

#include "fes/io.h"
#include "fes/model.h"
#include "fes_internal.h"
#include "fuzz.h"

#define NAME "fuzz.json"

static int same_bits(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

static void check_same_params(const fes_params *p, const fes_params *q)
{
    for (int i = 0; i < FES_P_COUNT; i++)
        FUZZ_CHECK(same_bits(fes_params_get(p, i), fes_params_get(q, i)));
    FUZZ_CHECK(p->has_fatigue == q->has_fatigue && p->has_recruitment == q->has_recruitment);
    if (p->has_fatigue) {
        const fes_fatigue *a = &p->fatigue, *b = &q->fatigue;
        FUZZ_CHECK(same_bits(a->alpha_A, b->alpha_A) && same_bits(a->alpha_tau1, b->alpha_tau1) &&
                   same_bits(a->alpha_Km, b->alpha_Km) && same_bits(a->tau_fat_ms, b->tau_fat_ms) &&
                   a->r0_follows_km == b->r0_follows_km);
    }
    if (p->has_recruitment) {
        const fes_recruitment *a = &p->recruitment, *b = &q->recruitment;
        FUZZ_CHECK(same_bits(a->ar, b->ar) && same_bits(a->bs_per_ma, b->bs_per_ma) &&
                   same_bits(a->Is_ma, b->Is_ma) && same_bits(a->cr, b->cr));
    }
}

static void check_failure(int rc, const fes_error *err, const char *source)
{
    FUZZ_CHECK(rc == FES_EPARSE || rc == FES_EINVAL);
    fes_fuzz_check_error(rc, err);
    FUZZ_CHECK(strcmp(err->source, source) == 0);
}

/* What `fes identify --json` writes must read back as the same model. */
static void check_round_trip(const fes_params *p)
{
    json_t *root = json_object();
    json_t *po = fes_params_to_json(p);
    FUZZ_CHECK(root && po && json_object_set_new(root, "params", po) == 0);
    FUZZ_CHECK(fes_params_extensions_to_json(p, root) == FES_OK);
    char *text = json_dumps(root, JSON_REAL_PRECISION(17));
    FUZZ_CHECK(text != NULL);
    json_decref(root);
    fes_params q;
    fes_error err;
    int rc = fes_params_from_json_text(text, "round-trip", &q, &err);
    fes_free(text); /* jansson allocated it with fes_malloc */
    FUZZ_CHECK(rc == FES_OK);
    check_same_params(p, &q);
}

int fes_fuzz_json(const uint8_t *data, size_t size)
{
    /* A fixed hash seed (jansson draws one from /dev/urandom otherwise)
     * keeps runs reproducible; only the first call has an effect. */
    json_object_seed(1);
    fes_io_init();
    size_t live = fes_alloc_live();
    char *text = fes_fuzz_cstring(data, size);

    fes_params p;
    fes_error err;
    int rc = fes_params_from_json_text(text, NAME, &p, &err);
    if (rc < 0) {
        check_failure(rc, &err, NAME);
    } else {
        FUZZ_CHECK(rc == FES_OK);
        FUZZ_CHECK(fes_params_validate(&p, NULL) == FES_OK);
        check_round_trip(&p);
    }
    FUZZ_CHECK(fes_alloc_live() == live);

    if (!memchr(data, '\0', size)) {
        const char *path = fes_fuzz_memfile(data, size);
        fes_params q;
        fes_error ferr;
        int frc = fes_params_from_json_file(path, &q, &ferr);
        FUZZ_CHECK(frc == rc);
        if (frc < 0) {
            check_failure(frc, &ferr, path);
            FUZZ_CHECK(ferr.line == err.line && strcmp(ferr.msg, err.msg) == 0);
        } else {
            check_same_params(&p, &q);
        }
        FUZZ_CHECK(fes_alloc_live() == live);
    }
    free(text);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_json)
