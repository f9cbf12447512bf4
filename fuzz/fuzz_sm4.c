/*
 * fuzz_sm4.c - libFuzzer target for the ScienceMode 4 low-level codec and
 * the two stimulator machines on it (fes/sciencemode.h, fes/stim.h).
 *
 * Invariants as fuzz_sm2.c's: the decoder consumes everything and yields
 * the same events at once or byte by byte; a frame it yields re-encodes to
 * the same packet; a packet that parses builds back to the same payload
 * (Unknown_Cmd and acks with measurements excepted: their payload is not
 * rebuilt); a pulse that parses is within the hard limits; driver and
 * simulated device answer the input only with valid frames, a driver in
 * fault sends no enabled Ll_Channel_Config; nothing allocates.
 *
 * SPDX-License-Identifier: MIT
 */
#include <string.h>

#include "fes/sciencemode.h"
#include "fes/stim.h"
#include "fes_internal.h"
#include "fuzz.h"

static uint8_t buf[FES_SM4_FRAME_MAX];

static void one_packet(const fes_sm4_packet *p)
{
    FUZZ_CHECK(p->len <= FES_SM4_PAYLOAD_MAX && p->number < 64 && p->command < 0x400);
    int n = fes_sm4_encode(p, buf, sizeof buf);
    FUZZ_CHECK(n >= (int)FES_SM4_FRAME_MIN && (size_t)n <= sizeof buf);
    fes_sm4_decoder d;
    fes_sm4_decoder_init(&d);
    static fes_sm4_packet q;
    fes_sm_why why;
    size_t used;
    FUZZ_CHECK(fes_sm4_decoder_feed(&d, buf, (size_t)n, &used, &q, &why, NULL) == 1);
    FUZZ_CHECK(used == (size_t)n && q.number == p->number && q.command == p->command &&
               q.len == p->len && memcmp(q.payload, p->payload, p->len) == 0);
    fes_sm4_msg m;
    int rc = fes_sm4_parse(p, &m);
    FUZZ_CHECK(rc == FES_OK || rc == FES_EPARSE || rc == FES_ERANGE);
    if (rc != FES_OK || m.command == FES_SM4_UNKNOWN_CMD ||
        (m.command == FES_SM4_LL_CHANNEL_CONFIG_ACK && m.measurement != 0))
        return;
    if (m.command == FES_SM4_LL_CHANNEL_CONFIG && m.enable)
        for (unsigned i = 0; i < m.npoints; i++) {
            double ma = fes_sm4_q_ma(m.point[i].q);
            FUZZ_CHECK(ma >= -130 && ma <= 130);
            FUZZ_CHECK(ma == 0 || (m.point[i].time_us >= 20 && m.point[i].time_us <= 500));
        }
    static fes_sm4_packet b;
    FUZZ_CHECK(fes_sm4_build(&m, &b) == FES_OK);
    FUZZ_CHECK(b.len == p->len && memcmp(b.payload, p->payload, p->len) == 0);
}

static size_t feed(const uint8_t *data, size_t size, size_t chunk, int check, int *ev, size_t cap)
{
    static fes_sm4_decoder d;
    fes_sm4_decoder_init(&d);
    size_t pos = 0, nev = 0;
    while (pos < size) {
        size_t piece = size - pos < chunk ? size - pos : chunk, used = 0;
        static fes_sm4_packet p;
        fes_sm_why why = FES_SM_OK;
        int rc = fes_sm4_decoder_feed(&d, data + pos, piece, &used, &p, &why, NULL);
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

static void frames_valid(const uint8_t *b, size_t n, int no_pulse)
{
    static fes_sm4_decoder d;
    fes_sm4_decoder_init(&d);
    size_t pos = 0;
    while (pos < n) {
        size_t used;
        static fes_sm4_packet p;
        fes_sm_why why;
        int rc = fes_sm4_decoder_feed(&d, b + pos, n - pos, &used, &p, &why, NULL);
        FUZZ_CHECK(rc >= 0);
        pos += used;
        if (rc == 1 && no_pulse && p.command == FES_SM4_LL_CHANNEL_CONFIG)
            FUZZ_CHECK(p.len >= 1 && !(p.payload[0] & 0x80u));
    }
    FUZZ_CHECK(!d.in_frame);
}

static void machines(const uint8_t *data, size_t size)
{
    static fes_stim_driver drv;
    static fes_stim_device dev;
    const uint8_t *out;
    FUZZ_CHECK(fes_stim_driver_init(&drv, FES_STIM_SM4, 5, NULL, 0, NULL) == FES_OK);
    fes_sm4_packet ack = {.number = 0, .command = FES_SM4_LL_INIT_ACK, .len = 1, .payload = {0}};
    int n = fes_sm4_encode(&ack, buf, sizeof buf);
    fes_stim_driver_consume(&drv, fes_stim_driver_output(&drv, &out));
    fes_stim_driver_rx(&drv, 1, buf, (size_t)n);
    FUZZ_CHECK(drv.state == FES_STIM_READY);
    FUZZ_CHECK(fes_stim_driver_pulse(&drv, 2, 2, 20, 300, NULL, NULL) == FES_OK);
    fes_stim_driver_consume(&drv, fes_stim_driver_output(&drv, &out));
    fes_stim_driver_rx(&drv, 3, data, size);
    fes_stim_driver_poll(&drv, 4);
    size_t k = fes_stim_driver_output(&drv, &out);
    frames_valid(out, k, drv.state == FES_STIM_FAULT);

    FUZZ_CHECK(fes_stim_device_init(&dev, FES_STIM_SM4, 0) == FES_OK);
    fes_sm4_packet init = {.number = 0, .command = FES_SM4_LL_INIT, .len = 1, .payload = {0}};
    n = fes_sm4_encode(&init, buf, sizeof buf);
    fes_stim_device_rx(&dev, 1, buf, (size_t)n);
    FUZZ_CHECK(dev.connected);
    fes_stim_device_consume(&dev, fes_stim_device_output(&dev, &out));
    fes_stim_device_rx(&dev, 2, data, size);
    k = fes_stim_device_output(&dev, &out);
    frames_valid(out, k, 0);
    fes_stim_fired f[FES_STIM_FIRED_MAX];
    size_t nf = fes_stim_device_take_fired(&dev, f, FES_STIM_FIRED_MAX);
    for (size_t i = 0; i < nf; i++)
        FUZZ_CHECK(f[i].current_ma <= 130 && f[i].width_us >= 20 && f[i].width_us <= 500 &&
                   f[i].channel >= 1 && f[i].channel <= 8);
}

int fes_fuzz_sm4(const uint8_t *data, size_t size)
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

FES_FUZZ_MAIN(fes_fuzz_sm4)
