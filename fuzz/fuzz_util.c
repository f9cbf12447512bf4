/*
 * fuzz_util.c - helpers shared by the fuzz targets (see fuzz.h).
 *
 * SPDX-License-Identifier: MIT
 */
#define _GNU_SOURCE /* memfd_create */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "fes/train.h"
#include "fuzz.h"

const char *fes_fuzz_memfile(const uint8_t *data, size_t size)
{
    /* One descriptor for the life of the process: creating one per input
     * would cost a syscall pair and, in the replay test, risk running out. */
    static int fd = -1;
    static char path[64];
    if (fd < 0) {
        fd = memfd_create("fes-fuzz", MFD_CLOEXEC);
        FUZZ_CHECK(fd >= 0);
        snprintf(path, sizeof path, "/proc/self/fd/%d", fd);
    }
    FUZZ_CHECK(ftruncate(fd, 0) == 0);
    size_t done = 0;
    while (done < size) {
        ssize_t w = pwrite(fd, data + done, size - done, (off_t)done);
        FUZZ_CHECK(w > 0);
        done += (size_t)w;
    }
    return path;
}

char *fes_fuzz_cstring(const uint8_t *data, size_t size)
{
    char *s = malloc(size + 1);
    FUZZ_CHECK(s != NULL);
    memcpy(s, data, size);
    s[size] = '\0';
    return s;
}

static int printable(const char *s)
{
    for (; *s; s++)
        if ((unsigned char)*s < 0x20 || *s == 0x7f)
            return 0;
    return 1;
}

void fes_fuzz_check_error(int rc, const fes_error *err)
{
    FUZZ_CHECK(rc < 0 && err->code == rc);
    FUZZ_CHECK(err->msg[0] != '\0');
    FUZZ_CHECK(printable(err->msg) && printable(err->source));
}

void fes_fuzz_check_train(const fes_train *tr)
{
    FUZZ_CHECK(tr->n <= FES_TRAIN_MAX_PULSES);
    FUZZ_CHECK(tr->n <= tr->cap);
    FUZZ_CHECK(isfinite(tr->end_ms) && tr->end_ms >= 0 && tr->end_ms <= FES_TRAIN_MAX_MS);
    for (size_t i = 0; i < tr->n; i++) {
        double t = tr->t_ms[i];
        FUZZ_CHECK(isfinite(t) && t >= 0 && t <= FES_TRAIN_MAX_MS);
        FUZZ_CHECK(i == 0 || t > tr->t_ms[i - 1]);
        FUZZ_CHECK(isfinite(tr->alpha[i]) && tr->alpha[i] >= 0);
        if (tr->current_ma) {
            double c = tr->current_ma[i];
            FUZZ_CHECK(isnan(c) || (isfinite(c) && c >= 0));
        }
    }
    FUZZ_CHECK(tr->n == 0 || tr->end_ms >= tr->t_ms[tr->n - 1]);
}
