/*
 * test_sm2.c - the ScienceMode 2 codec: every example frame of the
 * protocol description (ScienceMode2 Description and Protocol v1.24, as
 * docs/devices.md lists them) encoded byte for byte and decoded back, the
 * CRC-8 check value, every command round-tripped, stuffed checksums,
 * garbage and resynchronisation, a second start byte, bad length and
 * checksum, overlong frames, the pulse builders' hard limits, byte-at-a-time
 * feeding, and no allocation.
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

/* m built and encoded must be the frame want, and decode back to m. */
static void expect_frame(const fes_sm2_msg *m, const char *want)
{
    fes_sm2_packet p;
    assert_int_equal(fes_sm2_build(m, &p), FES_OK);
    uint8_t buf[FES_SM2_FRAME_MAX], ref[FES_SM2_FRAME_MAX];
    int n = fes_sm2_encode(&p, buf, sizeof buf);
    size_t rn = sm_hex(want, ref);
    if (n != (int)rn || memcmp(buf, ref, rn) != 0) {
        char got[3 * FES_SM2_FRAME_MAX + 1] = "";
        for (int i = 0; i < n; i++)
            snprintf(got + 3 * i, 4, "%02X ", buf[i]);
        fail_msg("%s: got %s, want %s", fes_sm2_cmd_name(m->command), got, want);
    }
    /* And back: decoded whole and byte by byte, parsed to the same message. */
    for (int bytewise = 0; bytewise < 2; bytewise++) {
        fes_sm2_decoder d;
        fes_sm2_decoder_init(&d);
        fes_sm2_packet q;
        fes_sm_why why;
        size_t pos = 0, used;
        int rc = 0;
        while (pos < rn && rc == 0) {
            size_t piece = bytewise ? 1 : rn - pos;
            rc = fes_sm2_decoder_feed(&d, ref + pos, piece, &used, &q, &why, NULL);
            pos += used;
        }
        assert_int_equal(rc, 1);
        assert_int_equal(pos, rn);
        assert_int_equal(q.number, p.number);
        assert_int_equal(q.command, p.command);
        assert_int_equal(q.len, p.len);
        assert_memory_equal(q.data, p.data, p.len);
        fes_sm2_msg back;
        assert_int_equal(fes_sm2_parse(&q, &back), FES_OK);
        fes_sm2_packet p2;
        assert_int_equal(fes_sm2_build(&back, &p2), FES_OK);
        assert_int_equal(p2.len, p.len);
        assert_memory_equal(p2.data, p.data, p.len);
    }
}

static fes_sm2_msg msg(unsigned number, fes_sm2_cmd cmd)
{
    fes_sm2_msg m;
    memset(&m, 0, sizeof m);
    m.number = (uint8_t)number;
    m.command = cmd;
    return m;
}

static void crc8_check_value(void **state)
{
    (void)state;
    assert_int_equal(fes_sm_crc8((const uint8_t *)"123456789", 9), 0xF4);
    const uint8_t b[] = {0x01, 0x24, 0x00, 0x00, 0xFA, 0x14};
    assert_int_equal(fes_sm_crc8(b, sizeof b), 0x38);
}

static void fact_sheet_frames(void **state)
{
    (void)state;
    fes_sm2_msg m = msg(0, FES_SM2_INIT);
    m.version = 1;
    expect_frame(&m, "F0 81 47 81 56 00 01 01 0F");
    m = msg(0, FES_SM2_INIT_ACK);
    expect_frame(&m, "F0 81 7F 81 56 00 02 00 0F");
    m = msg(1, FES_SM2_SINGLE_PULSE);
    m.channel = 1;
    m.width_us = 250;
    m.current_ma = 20;
    expect_frame(&m, "F0 81 6D 81 53 01 24 00 00 FA 14 0F");
    m = msg(1, FES_SM2_SINGLE_PULSE_ACK);
    expect_frame(&m, "F0 81 D1 81 56 01 25 00 0F");
    m = msg(2, FES_SM2_SINGLE_PULSE);
    m.channel = 1;
    m.width_us = 240;
    m.current_ma = 15;
    expect_frame(&m, "F0 81 2A 81 5D 02 24 00 00 81 A5 81 5A 0F");
    m = msg(3, FES_SM2_INIT_CL);
    m.active_mask = 1;
    m.inter_code = 13;
    expect_frame(&m, "F0 81 CC 81 5C 03 1E 00 01 00 0D 00 00 00 0F");
    m = msg(4, FES_SM2_START_CL);
    m.nblocks = 1;
    m.block[0].width_us = 300;
    m.block[0].current_ma = 42;
    expect_frame(&m, "F0 81 7A 81 53 04 20 00 01 2C 2A 0F");
    m = msg(5, FES_SM2_STOP_CL);
    expect_frame(&m, "F0 81 FA 81 57 05 22 0F");
    m = msg(7, FES_SM2_STIM_ERROR);
    m.result = FES_SM2_ERR_ELECTRODE;
    expect_frame(&m, "F0 81 67 81 56 07 26 FE 0F");
}

/* Field by field: struct copies need not keep the padding. */
static void same_msg(const fes_sm2_msg *a, const fes_sm2_msg *b)
{
    assert_int_equal(a->number, b->number);
    assert_int_equal(a->command, b->command);
    assert_int_equal(a->result, b->result);
    assert_int_equal(a->version, b->version);
    assert_int_equal(a->unknown, b->unknown);
    assert_int_equal(a->mode, b->mode);
    assert_int_equal(a->channel, b->channel);
    assert_int_equal(a->width_us, b->width_us);
    assert_int_equal(a->current_ma, b->current_ma);
    assert_int_equal(a->lf_factor, b->lf_factor);
    assert_int_equal(a->active_mask, b->active_mask);
    assert_int_equal(a->lf_mask, b->lf_mask);
    assert_int_equal(a->inter_code, b->inter_code);
    assert_int_equal(a->main_code, b->main_code);
    assert_int_equal(a->cl_mode, b->cl_mode);
    assert_int_equal(a->nblocks, b->nblocks);
    for (unsigned i = 0; i < a->nblocks; i++) {
        assert_int_equal(a->block[i].group, b->block[i].group);
        assert_int_equal(a->block[i].width_us, b->block[i].width_us);
        assert_int_equal(a->block[i].current_ma, b->block[i].current_ma);
    }
}

/* Every command, both ways, through build, encode, decode and parse. */
static void every_command_round_trips(void **state)
{
    (void)state;
    uint8_t buf[FES_SM2_FRAME_MAX];
    fes_sm2_msg all[16];
    size_t n = 0;
    all[n] = msg(9, FES_SM2_INIT), all[n++].version = 1;
    all[n] = msg(9, FES_SM2_INIT_ACK), all[n++].result = FES_SM2_EVERSION;
    all[n] = msg(10, FES_SM2_UNKNOWN_COMMAND), all[n++].unknown = 99;
    all[n++] = msg(0xF0, FES_SM2_WATCHDOG);
    all[n++] = msg(0x81, FES_SM2_GET_MODE);
    all[n] = msg(12, FES_SM2_GET_MODE_ACK), all[n++].mode = 2;
    all[n] = msg(12, FES_SM2_GET_MODE_ACK), all[n++].result = FES_SM2_EBUSY;
    all[n] = msg(13, FES_SM2_INIT_CL_ACK), all[n++].result = FES_SM2_EMODE;
    all[n] = msg(14, FES_SM2_START_CL_ACK), all[n++].result = FES_SM2_EPARAM;
    all[n] = msg(15, FES_SM2_STOP_CL_ACK), all[n++].result = FES_SM2_ETRANSFER;
    all[n] = msg(0x0F, FES_SM2_SINGLE_PULSE_ACK), all[n++].result = FES_SM2_OK;
    all[n] = msg(16, FES_SM2_STIM_ERROR), all[n++].result = FES_SM2_ERR_MODULE;
    fes_sm2_msg cl = msg(17, FES_SM2_START_CL);
    cl.nblocks = 8;
    for (unsigned b = 0; b < 8; b++) {
        cl.block[b].group = b % 3;
        cl.block[b].width_us = 20 + 60 * b;
        cl.block[b].current_ma = 15 * b;
    }
    all[n++] = cl;
    fes_sm2_msg sp = msg(18, FES_SM2_SINGLE_PULSE);
    sp.channel = 8;
    sp.width_us = 500;
    sp.current_ma = 130;
    all[n++] = sp;
    fes_sm2_msg ic = msg(19, FES_SM2_INIT_CL);
    ic.lf_factor = 7;
    ic.active_mask = 0xFF;
    ic.lf_mask = 0x0F;
    ic.inter_code = 13;
    ic.main_code = 2048;
    ic.cl_mode = 1;
    all[n++] = ic;
    for (size_t i = 0; i < n; i++) {
        fes_sm2_packet p, q;
        assert_int_equal(fes_sm2_build(&all[i], &p), FES_OK);
        int len = fes_sm2_encode(&p, buf, sizeof buf);
        assert_true(len > 0);
        fes_sm2_decoder d;
        fes_sm2_decoder_init(&d);
        size_t used;
        fes_sm_why why;
        assert_int_equal(fes_sm2_decoder_feed(&d, buf, (size_t)len, &used, &q, &why, NULL), 1);
        assert_int_equal(used, (size_t)len);
        fes_sm2_msg back;
        assert_int_equal(fes_sm2_parse(&q, &back), FES_OK);
        same_msg(&back, &all[i]);
    }
}

/* C = A5 is sent 81 F0: a decoder that looked for F0 there would restart. */
static void stuffed_checksum_is_literal(void **state)
{
    (void)state;
    uint8_t buf[FES_SM2_FRAME_MAX];
    int found = 0;
    for (unsigned number = 0; number < 256 && !found; number++) {
        fes_sm2_packet p = {.number = (uint8_t)number, .command = FES_SM2_WATCHDOG};
        int len = fes_sm2_encode(&p, buf, sizeof buf);
        if (buf[2] != FES_SM_START && buf[2] != FES_SM_STOP)
            continue;
        found = 1;
        fes_sm2_decoder d;
        fes_sm2_decoder_init(&d);
        fes_sm2_packet q;
        size_t used;
        fes_sm_why why;
        assert_int_equal(fes_sm2_decoder_feed(&d, buf, (size_t)len, &used, &q, &why, NULL), 1);
        assert_int_equal(q.number, number);
    }
    assert_true(found);
}

/* Feed everything; count frames and refusals (by reason). */
static void feed_all(const uint8_t *b, size_t n, size_t chunk, int *frames, int *why_count)
{
    fes_sm2_decoder d;
    fes_sm2_decoder_init(&d);
    size_t pos = 0;
    *frames = 0;
    memset(why_count, 0, 8 * sizeof *why_count);
    while (pos < n) {
        size_t piece = n - pos < chunk ? n - pos : chunk, used;
        fes_sm2_packet q;
        fes_sm_why why;
        int rc = fes_sm2_decoder_feed(&d, b + pos, piece, &used, &q, &why, NULL);
        pos += used;
        if (rc == 1)
            (*frames)++;
        else if (rc < 0)
            why_count[why]++;
    }
}

static void garbage_and_resync(void **state)
{
    (void)state;
    uint8_t b[256];
    size_t n = sm_hex("13 37 00 55 " /* garbage: reported once */
                   "F0 81 7F 81 56 00 02 00 0F "
                   "F0 81 6D 81 53 01 24 " /* cut short by a second start byte */
                   "F0 81 D1 81 56 01 25 00 0F "
                   "F0 81 D1 81 57 01 25 00 0F " /* bad length */
                   "F0 81 D2 81 56 01 25 00 0F " /* bad checksum */
                   "F0 7F 81 56 00 02 00 0F "    /* checksum not stuffed */
                   "AA F0 81 FA 81 57 05 22 0F",
                   b);
    for (size_t chunk = 1; chunk <= n; chunk += n - 1) {
        int frames, why[8];
        feed_all(b, n, chunk, &frames, why);
        assert_int_equal(frames, 3);
        assert_int_equal(why[FES_SM_GARBAGE], 2);
        assert_int_equal(why[FES_SM_RESTART], 1);
        assert_int_equal(why[FES_SM_LENGTH], 1);
        assert_int_equal(why[FES_SM_CHECKSUM], 1);
        assert_int_equal(why[FES_SM_HEADER], 1);
    }
}

static void bad_frames_keep_their_header(void **state)
{
    (void)state;
    uint8_t b[64];
    size_t n = sm_hex("F0 81 6E 81 53 01 24 00 00 FA 14 0F", b); /* checksum off by one */
    fes_sm2_decoder d;
    fes_sm2_decoder_init(&d);
    fes_sm2_packet q;
    fes_sm_why why;
    size_t used;
    int hh;
    assert_int_equal(fes_sm2_decoder_feed(&d, b, n, &used, &q, &why, &hh), FES_EPARSE);
    assert_int_equal(why, FES_SM_CHECKSUM);
    assert_int_equal(hh, 1);
    assert_int_equal(q.number, 1);
    assert_int_equal(q.command, FES_SM2_SINGLE_PULSE);
    assert_string_equal(fes_sm_why_name(why), "bad checksum");
}

static void overlong_frame_is_refused_once(void **state)
{
    (void)state;
    uint8_t b[400];
    size_t n = 0;
    b[n++] = FES_SM_START;
    for (int i = 0; i < 300; i++)
        b[n++] = 0x11;
    b[n++] = FES_SM_STOP;
    n += sm_hex("F0 81 FA 81 57 05 22 0F", b + n);
    int frames, why[8];
    feed_all(b, n, n, &frames, why);
    assert_int_equal(frames, 1);
    assert_int_equal(why[FES_SM_TOO_LONG], 1);
    assert_int_equal(why[FES_SM_GARBAGE], 0);
    /* 61 data bytes fit the scanner but not the protocol. */
    fes_sm2_packet p = {.number = 1, .command = 36, .len = FES_SM2_DATA_MAX};
    uint8_t out[FES_SM2_FRAME_MAX];
    assert_true(fes_sm2_encode(&p, out, sizeof out) > 0);
    p.len = FES_SM2_DATA_MAX + 1;
    assert_int_equal(fes_sm2_encode(&p, out, sizeof out), FES_EINVAL);
    p.len = 1;
    assert_int_equal(fes_sm2_encode(&p, out, 10), FES_EINVAL);
}

static void parse_refuses_wrong_lengths_and_ranges(void **state)
{
    (void)state;
    fes_sm2_msg m;
    fes_sm2_packet p = {.number = 1, .command = FES_SM2_SINGLE_PULSE, .len = 3};
    assert_int_equal(fes_sm2_parse(&p, &m), FES_EPARSE);
    p.len = 4;
    p.data[0] = 8; /* channel byte 0-7 */
    p.data[2] = 100;
    p.data[3] = 10;
    assert_int_equal(fes_sm2_parse(&p, &m), FES_EPARSE);
    p.data[0] = 0;
    p.data[3] = 131; /* over 130 mA */
    assert_int_equal(fes_sm2_parse(&p, &m), FES_EPARSE);
    p.data[3] = 10;
    p.data[1] = 0x01;
    p.data[2] = 0xF5; /* 501 us */
    assert_int_equal(fes_sm2_parse(&p, &m), FES_EPARSE);
    p.data[1] = 0;
    p.data[2] = 19; /* under 20 us */
    assert_int_equal(fes_sm2_parse(&p, &m), FES_EPARSE);
    p.data[2] = 20;
    assert_int_equal(fes_sm2_parse(&p, &m), FES_OK);
    p.command = 77;
    assert_int_equal(fes_sm2_parse(&p, &m), FES_ERANGE);
    assert_int_equal(m.command, 77);
    p.command = FES_SM2_WATCHDOG;
    assert_int_equal(fes_sm2_parse(&p, &m), FES_EPARSE); /* Watchdog has no data */
}

/* The pulse builders encode nothing outside the hard limits, whatever the
 * fields hold. */
static void pulse_builders_refuse_outside_limits(void **state)
{
    (void)state;
    srand(12);
    for (int i = 0; i < 100000; i++) {
        fes_sm2_msg m = msg(1, (i & 1) ? FES_SM2_SINGLE_PULSE : FES_SM2_START_CL);
        unsigned ch = (unsigned)rand() % 12, w = (unsigned)rand() % 700,
                 c = (unsigned)rand() % 300;
        if (i % 7 == 0)
            c = UINT32_MAX - (unsigned)rand() % 3;
        m.channel = ch;
        m.width_us = w;
        m.current_ma = c;
        m.nblocks = 1;
        m.block[0].width_us = w;
        m.block[0].current_ma = c;
        fes_sm2_packet p;
        memset(&p, 0xAB, sizeof p);
        int rc = fes_sm2_build(&m, &p);
        int ok = w >= 20 && w <= 500 && c <= 130 && (double)c * w <= 65000.0 &&
                 ((i & 1) == 0 || (ch >= 1 && ch <= 8));
        if (ok) {
            assert_int_equal(rc, FES_OK);
        } else {
            assert_int_equal(rc, FES_ERANGE);
            assert_int_equal(p.len, 0xAB); /* untouched */
        }
    }
}

static void names(void **state)
{
    (void)state;
    assert_string_equal(fes_sm2_error_name(-2), "electrode error");
    assert_string_equal(fes_sm2_error_name(-1), "emergency switch activated or not connected");
    assert_string_equal(fes_sm2_error_name(-3), "stimulation module error");
    assert_string_equal(fes_sm2_result_name(-8), "busy");
    assert_string_equal(fes_sm2_result_name(-5), "incompatible version");
    assert_string_equal(fes_sm2_cmd_name(36), "SinglePulse");
    assert_string_equal(fes_sm2_cmd_name(200), "?");
}

static void no_allocation(void **state)
{
    (void)state;
    fes_alloc_reset();
    uint8_t buf[FES_SM2_FRAME_MAX];
    for (int i = 0; i < 100; i++) {
        fes_sm2_msg m = msg((unsigned)i, FES_SM2_SINGLE_PULSE);
        m.channel = 1;
        m.width_us = 300;
        m.current_ma = (unsigned)i;
        fes_sm2_packet p, q;
        assert_int_equal(fes_sm2_build(&m, &p), FES_OK);
        int n = fes_sm2_encode(&p, buf, sizeof buf);
        fes_sm2_decoder d;
        fes_sm2_decoder_init(&d);
        size_t used;
        fes_sm_why why;
        assert_int_equal(fes_sm2_decoder_feed(&d, buf, (size_t)n, &used, &q, &why, NULL), 1);
    }
    assert_int_equal(fes_alloc_count(), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(crc8_check_value),
        cmocka_unit_test(fact_sheet_frames),
        cmocka_unit_test(every_command_round_trips),
        cmocka_unit_test(stuffed_checksum_is_literal),
        cmocka_unit_test(garbage_and_resync),
        cmocka_unit_test(bad_frames_keep_their_header),
        cmocka_unit_test(overlong_frame_is_refused_once),
        cmocka_unit_test(parse_refuses_wrong_lengths_and_ranges),
        cmocka_unit_test(pulse_builders_refuse_outside_limits),
        cmocka_unit_test(names),
        cmocka_unit_test(no_allocation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
