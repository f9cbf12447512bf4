/*
 * fuzz_sm2.c - libFuzzer target for the ScienceMode 2 codec and the two
 * stimulator machines on it (fes/sciencemode.h, fes/stim.h).
 *
 * Invariants: the decoder consumes the whole input and yields the same
 * events fed at once or byte by byte; a frame it yields has at most
 * FES_SM2_DATA_MAX data bytes and, encoded again, decodes to the same
 * packet; a packet that parses builds back to the same bytes; a pulse
 * command that parses is within the hard limits. The input as the
 * device's bytes to a connected driver, and as the PC's bytes to a
 * connected simulated device: each answers only with frames that decode,
 * a driver in fault sends no pulse command, and nothing allocates.
 *
 * SPDX-License-Identifier: MIT
 */
#include <string.h>

#include "fes/sciencemode.h"
#include "fes/stim.h"
#include "fes_internal.h"
#include "fuzz.h"

static void one_packet(const fes_sm2_packet *p)
{
    FUZZ_CHECK(p->len <= FES_SM2_DATA_MAX);
    uint8_t buf[FES_SM2_FRAME_MAX];
    int n = fes_sm2_encode(p, buf, sizeof buf);
    FUZZ_CHECK(n > 0 && (size_t)n <= sizeof buf);
    fes_sm2_decoder d;
    fes_sm2_decoder_init(&d);
    fes_sm2_packet q;
    fes_sm_why why;
    size_t used;
    FUZZ_CHECK(fes_sm2_decoder_feed(&d, buf, (size_t)n, &used, &q, &why, NULL) == 1);
    FUZZ_CHECK(used == (size_t)n && q.number == p->number && q.command == p->command &&
               q.len == p->len && memcmp(q.data, p->data, p->len) == 0);
    fes_sm2_msg m;
    int rc = fes_sm2_parse(p, &m);
    FUZZ_CHECK(rc == FES_OK || rc == FES_EPARSE || rc == FES_ERANGE);
    if (rc != FES_OK)
        return;
    if (m.command == FES_SM2_SINGLE_PULSE)
        FUZZ_CHECK(m.channel >= 1 && m.channel <= 8 && m.current_ma <= 130 && m.width_us >= 20 &&
                   m.width_us <= 500 && m.current_ma * m.width_us <= 65000);
    fes_sm2_packet b;
    FUZZ_CHECK(fes_sm2_build(&m, &b) == FES_OK);
    FUZZ_CHECK(b.len == p->len && memcmp(b.data, p->data, p->len) == 0);
}

/* Events of one feeding: >= 0 a frame's length, < 0 minus a reason. */
static size_t feed(const uint8_t *data, size_t size, size_t chunk, int check, int *ev, size_t cap)
{
    fes_sm2_decoder d;
    fes_sm2_decoder_init(&d);
    size_t pos = 0, nev = 0;
    while (pos < size) {
        size_t piece = size - pos < chunk ? size - pos : chunk, used = 0;
        fes_sm2_packet p;
        fes_sm_why why = FES_SM_OK;
        int rc = fes_sm2_decoder_feed(&d, data + pos, piece, &used, &p, &why, NULL);
        FUZZ_CHECK(used <= piece && (used > 0 || rc != 0));
        FUZZ_CHECK(rc == 0 || rc == 1 || (rc == FES_EPARSE && why != FES_SM_OK));
        if (rc == 0)
            FUZZ_CHECK(used == piece);
        pos += used;
        if (rc == 0)
            continue;
        if (rc == 1 && check)
            one_packet(&p);
        if (nev < cap)
            ev[nev] = rc == 1 ? p.len : -(int)why;
        nev++;
    }
    return nev;
}

/* Every byte a machine wants to send decodes as whole valid frames. */
static void frames_valid(const uint8_t *b, size_t n, int no_pulse)
{
    fes_sm2_decoder d;
    fes_sm2_decoder_init(&d);
    size_t pos = 0;
    while (pos < n) {
        size_t used;
        fes_sm2_packet p;
        fes_sm_why why;
        int rc = fes_sm2_decoder_feed(&d, b + pos, n - pos, &used, &p, &why, NULL);
        FUZZ_CHECK(rc >= 0);
        pos += used;
        if (rc == 1 && no_pulse)
            FUZZ_CHECK(p.command != FES_SM2_SINGLE_PULSE && p.command != FES_SM2_START_CL);
    }
    FUZZ_CHECK(!d.in_frame);
}

static void machines(const uint8_t *data, size_t size)
{
    static fes_stim_driver drv;
    static fes_stim_device dev;
    uint8_t frame[FES_SM2_FRAME_MAX];
    const uint8_t *out;
    /* A driver past its handshake with one pulse out. */
    FUZZ_CHECK(fes_stim_driver_init(&drv, FES_STIM_SM2, 1, NULL, 0, NULL) == FES_OK);
    fes_sm2_packet init = {.number = 0, .command = FES_SM2_INIT, .len = 1, .data = {1}};
    int n = fes_sm2_encode(&init, frame, sizeof frame);
    fes_stim_driver_rx(&drv, 1, frame, (size_t)n);
    FUZZ_CHECK(drv.state == FES_STIM_READY);
    FUZZ_CHECK(fes_stim_driver_pulse(&drv, 2, 2, 20, 300, NULL, NULL) == FES_OK);
    fes_stim_driver_consume(&drv, fes_stim_driver_output(&drv, &out));
    fes_stim_driver_rx(&drv, 3, data, size);
    fes_stim_driver_poll(&drv, 4);
    size_t k = fes_stim_driver_output(&drv, &out);
    frames_valid(out, k, drv.state == FES_STIM_FAULT);
    /* A device past its handshake. */
    FUZZ_CHECK(fes_stim_device_init(&dev, FES_STIM_SM2, 0) == FES_OK);
    fes_stim_device_poll(&dev, 0);
    fes_stim_device_consume(&dev, fes_stim_device_output(&dev, &out));
    fes_sm2_packet ack = {.number = 0, .command = FES_SM2_INIT_ACK, .len = 1, .data = {0}};
    n = fes_sm2_encode(&ack, frame, sizeof frame);
    fes_stim_device_rx(&dev, 1, frame, (size_t)n);
    FUZZ_CHECK(dev.connected);
    fes_stim_device_rx(&dev, 2, data, size);
    k = fes_stim_device_output(&dev, &out);
    frames_valid(out, k, 0);
    fes_stim_fired f[FES_STIM_FIRED_MAX];
    size_t nf = fes_stim_device_take_fired(&dev, f, FES_STIM_FIRED_MAX);
    for (size_t i = 0; i < nf; i++)
        FUZZ_CHECK(f[i].current_ma <= 130 && f[i].width_us >= 20 && f[i].width_us <= 500);
}

int fes_fuzz_sm2(const uint8_t *data, size_t size)
{
    size_t count = fes_alloc_count();
    int a[64], b[64];
    size_t na = feed(data, size, size ? size : 1, 1, a, 64);
    size_t nb = feed(data, size, 1, 0, b, 64);
    FUZZ_CHECK(na == nb);
    for (size_t i = 0; i < na && i < 64; i++)
        FUZZ_CHECK(a[i] == b[i]);
    machines(data, size);
    FUZZ_CHECK(fes_alloc_count() == count);
    return 0;
}

FES_FUZZ_MAIN(fes_fuzz_sm2)
