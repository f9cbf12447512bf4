/*
 * test_sm4.c - the ScienceMode 4 low-level codec: every example frame (as
 * Hasomed's ScienceMode 4 C library builds them, listed in docs/devices.md)
 * encoded byte for byte and decoded back, the CRC-16/XMODEM check value,
 * every low-level command round-tripped, the current code, a stuffed length
 * byte, garbage and resynchronisation, bad length and checksum, and the
 * pulse builder's hard limits over random points.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fes/sciencemode.h"
#include "fes_internal.h"
#include "sm_test.h"
#include "test_util.h"

static uint8_t buf[FES_SM4_FRAME_MAX];

static void decode_one(const uint8_t *b, size_t n, size_t chunk, fes_sm4_packet *q)
{
    fes_sm4_decoder d;
    fes_sm4_decoder_init(&d);
    size_t pos = 0, used;
    fes_sm_why why;
    int rc = 0;
    while (pos < n && rc == 0) {
        rc = fes_sm4_decoder_feed(&d, b + pos, n - pos < chunk ? n - pos : chunk, &used, q, &why,
                                  NULL);
        pos += used;
    }
    if (rc != 1)
        fail_msg("decoder: rc %d (%s)", rc, fes_sm_why_name(why));
    assert_int_equal(pos, n);
}

static void expect_frame(const fes_sm4_msg *m, const char *want)
{
    fes_sm4_packet p, q;
    assert_int_equal(fes_sm4_build(m, &p), FES_OK);
    int n = fes_sm4_encode(&p, buf, sizeof buf);
    uint8_t ref[128];
    size_t rn = sm_hex(want, ref);
    if (n != (int)rn || memcmp(buf, ref, rn) != 0) {
        char got[400] = "";
        for (int i = 0; i < n && i < 120; i++)
            snprintf(got + 3 * i, 4, "%02X ", buf[i]);
        fail_msg("%s: got %s, want %s", fes_sm4_cmd_name(m->command), got, want);
    }
    for (size_t chunk = 1; chunk <= rn; chunk += rn - 1) {
        decode_one(ref, rn, chunk, &q);
        assert_int_equal(q.number, p.number);
        assert_int_equal(q.command, p.command);
        assert_int_equal(q.len, p.len);
        assert_memory_equal(q.payload, p.payload, p.len);
        fes_sm4_msg back;
        assert_int_equal(fes_sm4_parse(&q, &back), FES_OK);
        fes_sm4_packet p2;
        assert_int_equal(fes_sm4_build(&back, &p2), FES_OK);
        assert_int_equal(p2.len, p.len);
        assert_memory_equal(p2.payload, p.payload, p.len);
    }
}

static fes_sm4_msg msg(unsigned number, fes_sm4_cmd cmd)
{
    fes_sm4_msg m;
    memset(&m, 0, sizeof m);
    m.number = (uint8_t)number;
    m.command = cmd;
    return m;
}

static fes_sm4_msg pulse(unsigned number, unsigned channel, unsigned connector, unsigned w,
                         double ma)
{
    fes_sm4_msg m = msg(number, FES_SM4_LL_CHANNEL_CONFIG);
    m.enable = 1;
    m.channel = channel;
    m.connector = connector;
    m.npoints = 3;
    m.point[0] = (fes_sm4_point){w, fes_sm4_q(ma), 0};
    m.point[1] = (fes_sm4_point){100, fes_sm4_q(0), 0};
    m.point[2] = (fes_sm4_point){w, fes_sm4_q(-ma), 0};
    return m;
}

static void crc16_check_value(void **state)
{
    (void)state;
    assert_int_equal(fes_sm_crc16((const uint8_t *)"123456789", 9), 0x31C3);
    assert_int_equal(fes_sm4_q(20), 0x154);
    assert_int_equal(fes_sm4_q(-130), 40);
    assert_int_equal(fes_sm4_q(130), 560);
    assert_true(fes_sm4_q_ma(301) == 0.5);
}

static void fact_sheet_frames(void **state)
{
    (void)state;
    fes_sm4_msg m = msg(0, FES_SM4_LL_INIT);
    expect_frame(&m, "F0 81 55 81 58 81 55 81 55 00 00 00 0F");
    m = msg(0, FES_SM4_LL_INIT_ACK);
    expect_frame(&m, "F0 81 55 81 58 81 66 81 64 00 01 00 0F");
    m = pulse(1, 0, 0, 300, 20);
    expect_frame(&m, "F0 81 55 81 4C 81 FC 81 C2 04 02 82 12 C5 50 00 06 44 B0 00 12 C4 10 00 0F");
    m = pulse(3, 1, 1, 250, 130);
    expect_frame(&m, "F0 81 55 81 4E 81 8C 81 72 0C 02 B2 81 5A A8 C0 00 06 44 B0 00 81 5A A0 A0 "
                     "00 0F");
    m = msg(1, FES_SM4_LL_CHANNEL_CONFIG_ACK);
    expect_frame(&m, "F0 81 55 81 5A 81 47 81 8F 04 03 00 00 00 0F");
    m.result = FES_SM4_EELECTRODE;
    expect_frame(&m, "F0 81 55 81 5A 81 80 81 4E 04 03 0A 00 00 0F");
    m = msg(4, FES_SM4_LL_STOP);
    expect_frame(&m, "F0 81 55 81 59 81 16 81 A2 10 04 0F");
    m = msg(4, FES_SM4_LL_STOP_ACK);
    expect_frame(&m, "F0 81 55 81 58 81 E9 81 C3 10 05 00 0F");
}

static void every_command_round_trips(void **state)
{
    (void)state;
    fes_sm4_msg all[10];
    size_t n = 0;
    all[n] = msg(63, FES_SM4_LL_INIT), all[n].measurement = 0, all[n++].high_voltage = 6;
    all[n] = msg(5, FES_SM4_LL_INIT_ACK), all[n++].result = FES_SM4_EHV;
    all[n] = msg(6, FES_SM4_LL_CHANNEL_CONFIG), all[n].channel = 3, all[n++].connector = 1;
    all[n] = pulse(7, 2, 1, 500, 130);
    all[n++].point[1].mode = 0;
    all[n] = msg(8, FES_SM4_LL_CHANNEL_CONFIG_ACK), all[n].result = FES_SM4_ENOTINIT,
    all[n].channel = 2, all[n++].connector = 1;
    all[n++] = msg(9, FES_SM4_LL_STOP);
    all[n] = msg(10, FES_SM4_LL_STOP_ACK), all[n++].result = FES_SM4_EBUSY;
    all[n++] = msg(11, FES_SM4_UNKNOWN_CMD);
    for (size_t i = 0; i < n; i++) {
        fes_sm4_packet p, q;
        assert_int_equal(fes_sm4_build(&all[i], &p), FES_OK);
        int len = fes_sm4_encode(&p, buf, sizeof buf);
        assert_true(len >= (int)FES_SM4_FRAME_MIN);
        decode_one(buf, (size_t)len, (size_t)len, &q);
        fes_sm4_msg b;
        assert_int_equal(fes_sm4_parse(&q, &b), FES_OK);
        const fes_sm4_msg *a = &all[i];
        assert_int_equal(b.number, a->number);
        assert_int_equal(b.command, a->command);
        assert_int_equal(b.result, a->result);
        assert_int_equal(b.high_voltage, a->high_voltage);
        assert_int_equal(b.enable, a->enable);
        assert_int_equal(b.channel, a->channel);
        assert_int_equal(b.connector, a->connector);
        assert_int_equal(b.npoints, a->npoints);
        for (unsigned k = 0; k < a->npoints; k++) {
            assert_int_equal(b.point[k].time_us, a->point[k].time_us);
            assert_int_equal(b.point[k].q, a->point[k].q);
        }
    }
}

/* A 90-byte frame's length low byte is 5A ^ 55 = 0F: sent 81 0F. */
static void stuffed_length_is_literal(void **state)
{
    (void)state;
    fes_sm4_packet p = {.number = 1, .command = 2, .len = 0};
    int len = 0;
    for (p.len = 0; p.len < 100; p.len++) {
        memset(p.payload, 0x11, p.len);
        len = fes_sm4_encode(&p, buf, sizeof buf);
        if (len == 90)
            break;
    }
    assert_int_equal(len, 90);
    assert_int_equal(buf[3], FES_SM_STUFF);
    assert_int_equal(buf[4], FES_SM_STOP);
    fes_sm4_packet q;
    decode_one(buf, 90, 1, &q);
    assert_int_equal(q.len, p.len);
}

static void garbage_and_resync(void **state)
{
    (void)state;
    uint8_t b[256];
    size_t n = sm_hex("01 02 03 "
                   "F0 81 55 81 58 81 66 81 64 00 01 00 0F "
                   "F0 81 55 81 5A 81 47 " /* second start byte */
                   "F0 81 55 81 5A 81 47 81 8F 04 03 00 00 00 0F "
                   "F0 81 55 81 5B 81 47 81 8F 04 03 00 00 00 0F " /* bad length */
                   "F0 81 55 81 5A 81 47 81 8E 04 03 00 00 00 0F " /* bad checksum */
                   "F0 81 55 81 58 81 16 0F "                       /* too short */
                   "0F F0 81 55 81 58 81 E9 81 C3 10 05 00 0F",
                   b);
    for (size_t chunk = 1; chunk <= n; chunk += n - 1) {
        fes_sm4_decoder d;
        fes_sm4_decoder_init(&d);
        int frames = 0, why[8] = {0};
        size_t pos = 0;
        while (pos < n) {
            size_t used;
            fes_sm4_packet q;
            fes_sm_why w;
            int rc = fes_sm4_decoder_feed(&d, b + pos, n - pos < chunk ? n - pos : chunk, &used,
                                          &q, &w, NULL);
            pos += used;
            if (rc == 1)
                frames++;
            else if (rc < 0)
                why[w]++;
        }
        assert_int_equal(frames, 3);
        assert_int_equal(why[FES_SM_GARBAGE], 2);
        assert_int_equal(why[FES_SM_RESTART], 1);
        assert_int_equal(why[FES_SM_LENGTH], 1);
        assert_int_equal(why[FES_SM_CHECKSUM], 1);
        assert_int_equal(why[FES_SM_HEADER], 1);
    }
}

static void encoder_refusals(void **state)
{
    (void)state;
    fes_sm4_packet p = {.number = 64, .command = 2};
    assert_int_equal(fes_sm4_encode(&p, buf, sizeof buf), FES_EINVAL);
    p.number = 0;
    p.command = 0x400;
    assert_int_equal(fes_sm4_encode(&p, buf, sizeof buf), FES_EINVAL);
    p.command = 0;
    p.len = FES_SM4_PAYLOAD_MAX + 1;
    assert_int_equal(fes_sm4_encode(&p, buf, sizeof buf), FES_EINVAL);
    p.len = 1;
    assert_int_equal(fes_sm4_encode(&p, buf, 12), FES_EINVAL);
    fes_sm4_msg m = msg(64, FES_SM4_LL_STOP);
    fes_sm4_packet q;
    assert_int_equal(fes_sm4_build(&m, &q), FES_EINVAL);
}

static void pulse_builder_refuses_outside_limits(void **state)
{
    (void)state;
    srand(4);
    for (int i = 0; i < 100000; i++) {
        fes_sm4_msg m = msg(1, FES_SM4_LL_CHANNEL_CONFIG);
        m.enable = 1;
        m.channel = (unsigned)rand() % 5;
        m.connector = (unsigned)rand() % 3;
        m.npoints = (unsigned)rand() % 18;
        int ok = m.channel <= 3 && m.connector <= 1 && m.npoints >= 1 && m.npoints <= 16;
        for (unsigned k = 0; k < 16; k++) {
            unsigned t = (unsigned)rand() % 4200, q = (unsigned)rand() % 1100;
            m.point[k] = (fes_sm4_point){t, q, 0};
            if (k >= m.npoints)
                continue;
            double ma = ((double)q - 300) / 2;
            double a = ma < 0 ? -ma : ma;
            if (t > 4095 || q > 1023 ||
                (ma != 0 && (a > 130 || t < 20 || t > 500 || a * t > 65000)))
                ok = 0;
        }
        fes_sm4_packet p;
        p.len = 0xABCD;
        int rc = fes_sm4_build(&m, &p);
        if (ok) {
            assert_int_equal(rc, FES_OK);
        } else {
            assert_true(rc == FES_ERANGE);
            assert_int_equal(p.len, 0xABCD);
        }
    }
}

static void names(void **state)
{
    (void)state;
    assert_string_equal(fes_sm4_result_name(10), "electrode error");
    assert_string_equal(fes_sm4_result_name(0), "successful");
    assert_string_equal(fes_sm4_result_name(99), "unknown result");
    assert_string_equal(fes_sm4_cmd_name(67), "Unknown_Cmd");
}

static void no_allocation(void **state)
{
    (void)state;
    fes_alloc_reset();
    for (unsigned i = 0; i < 100; i++) {
        fes_sm4_msg m = pulse(i % 64, i % 4, (i / 4) % 2, 20 + i, (double)i * 0.5);
        fes_sm4_packet p, q;
        assert_int_equal(fes_sm4_build(&m, &p), FES_OK);
        int n = fes_sm4_encode(&p, buf, sizeof buf);
        decode_one(buf, (size_t)n, (size_t)n, &q);
    }
    assert_int_equal(fes_alloc_count(), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(crc16_check_value),
        cmocka_unit_test(fact_sheet_frames),
        cmocka_unit_test(every_command_round_trips),
        cmocka_unit_test(stuffed_length_is_literal),
        cmocka_unit_test(garbage_and_resync),
        cmocka_unit_test(encoder_refusals),
        cmocka_unit_test(pulse_builder_refuses_outside_limits),
        cmocka_unit_test(names),
        cmocka_unit_test(no_allocation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
