/*
 * sm4.c - ScienceMode 4 low-level codec (fes/sciencemode.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/sciencemode.h"
#include "fes_internal.h"
#include "sm_internal.h"

/* Body offset: start byte and the four stuffed header bytes (8). */
#define SM4_BODY 9u

int fes_sm4_encode(const fes_sm4_packet *p, uint8_t *out, size_t cap)
{
    if (!p || !out || p->number >= FES_SM4_NUMBER_MOD || p->command > 0x3FFu ||
        p->len > FES_SM4_PAYLOAD_MAX)
        return FES_FAIL(FES_EINVAL);
    size_t need = SM4_BODY + 2u * (2u + p->len) + 1u;
    if (cap < need)
        return FES_FAIL(FES_EINVAL);
    size_t k = SM4_BODY;
    fes_sm_put(out, &k, (uint8_t)(p->number << 2 | (p->command >> 8)));
    fes_sm_put(out, &k, (uint8_t)(p->command & 0xFFu));
    for (size_t i = 0; i < p->len; i++)
        fes_sm_put(out, &k, p->payload[i]);
    uint16_t crc = fes_sm_crc16(out + SM4_BODY, k - SM4_BODY);
    size_t total = k + 1;
    out[0] = FES_SM_START;
    out[1] = FES_SM_STUFF;
    out[2] = (uint8_t)((total >> 8) ^ FES_SM_KEY);
    out[3] = FES_SM_STUFF;
    out[4] = (uint8_t)((total & 0xFFu) ^ FES_SM_KEY);
    out[5] = FES_SM_STUFF;
    out[6] = (uint8_t)((crc >> 8) ^ FES_SM_KEY);
    out[7] = FES_SM_STUFF;
    out[8] = (uint8_t)((crc & 0xFFu) ^ FES_SM_KEY);
    out[k] = FES_SM_STOP;
    return (int)total;
}

void fes_sm4_decoder_init(fes_sm4_decoder *d)
{
    memset(d, 0, sizeof *d);
}

int fes_sm4_decoder_feed(fes_sm4_decoder *d, const uint8_t *in, size_t n, size_t *used,
                         fes_sm4_packet *out, fes_sm_why *why, int *have_header)
{
    /* The scanner keeps everything after the start byte; the stop byte
     * makes the frame's length two more than that. */
    sm_scan s = {d->raw, sizeof d->raw - 2, &d->n, &d->in_frame, &d->escaped, &d->garbage,
                 &d->too_long};
    if (have_header)
        *have_header = 0;
    int rc = fes_sm_scan_feed(&s, in, n, used, why);
    if (rc != 1)
        return rc;
    const uint8_t *r = d->raw;
    size_t rn = d->n, bstart = SM4_BODY - 1;
    if (rn + 2 < FES_SM4_FRAME_MIN || r[0] != FES_SM_STUFF || r[2] != FES_SM_STUFF ||
        r[4] != FES_SM_STUFF || r[6] != FES_SM_STUFF) {
        *why = FES_SM_HEADER;
        return FES_EPARSE;
    }
    uint8_t body[2 + FES_SM4_PAYLOAD_MAX];
    long bn = fes_sm_unstuff(r + bstart, rn - bstart, body, sizeof body);
    if (bn < 0) {
        *why = FES_SM_TOO_LONG;
        return FES_EPARSE;
    }
    if (bn < 2) {
        *why = FES_SM_HEADER;
        return FES_EPARSE;
    }
    memset(out, 0, sizeof *out);
    out->number = (uint8_t)(body[0] >> 2);
    out->command = (uint16_t)((body[0] & 3u) << 8 | body[1]);
    if (have_header)
        *have_header = 1;
    unsigned len = (unsigned)(r[1] ^ FES_SM_KEY) << 8 | (unsigned)(r[3] ^ FES_SM_KEY);
    unsigned crc = (unsigned)(r[5] ^ FES_SM_KEY) << 8 | (unsigned)(r[7] ^ FES_SM_KEY);
    if (len != rn + 2) {
        *why = FES_SM_LENGTH;
        return FES_EPARSE;
    }
    if (crc != fes_sm_crc16(r + bstart, rn - bstart)) {
        *why = FES_SM_CHECKSUM;
        return FES_EPARSE;
    }
    out->len = (uint16_t)(bn - 2);
    memcpy(out->payload, body + 2, out->len);
    return 1;
}

const char *fes_sm4_result_name(int result)
{
    switch (result) {
    case FES_SM4_OK: return "successful";
    case FES_SM4_ETRANSFER: return "transfer error";
    case FES_SM4_EPARAM: return "parameter error";
    case FES_SM4_EPROTOCOL: return "protocol error";
    case FES_SM4_ENOTINIT: return "not initialized";
    case FES_SM4_EHV: return "high voltage error";
    case FES_SM4_EELECTRODE: return "electrode error";
    case FES_SM4_EINVALID: return "invalid command";
    case FES_SM4_ETIMEOUT: return "pulse timeout";
    case FES_SM4_EBUSY: return "busy";
    case FES_SM4_ELOWCURRENT: return "pulse low current";
    default: return "unknown result";
    }
}

const char *fes_sm4_cmd_name(unsigned cmd)
{
    switch (cmd) {
    case FES_SM4_LL_INIT: return "Ll_Init";
    case FES_SM4_LL_INIT_ACK: return "Ll_Init_Ack";
    case FES_SM4_LL_CHANNEL_CONFIG: return "Ll_Channel_Config";
    case FES_SM4_LL_CHANNEL_CONFIG_ACK: return "Ll_Channel_Config_Ack";
    case FES_SM4_LL_STOP: return "Ll_Stop";
    case FES_SM4_LL_STOP_ACK: return "Ll_Stop_Ack";
    case FES_SM4_UNKNOWN_CMD: return "Unknown_Cmd";
    default: return "?";
    }
}

unsigned fes_sm4_q(double current_ma)
{
    /* Exact for multiples of 0.5 mA; the caller has rounded (fes_stim_check). */
    return (unsigned)lround(2.0 * current_ma + 300.0);
}

double fes_sm4_q_ma(unsigned q)
{
    return ((double)q - 300.0) / 2.0;
}

/* The points of an enabled Ll_Channel_Config within the hard limits. */
static int points_ok(const fes_sm4_msg *m)
{
    if (m->npoints < 1 || m->npoints > FES_SM4_POINTS_MAX)
        return 0;
    for (unsigned i = 0; i < m->npoints; i++) {
        const fes_sm4_point *pt = &m->point[i];
        if (pt->time_us > 4095 || pt->q > 1023 || pt->mode > 3)
            return 0;
        double ma = fes_sm4_q_ma(pt->q);
        if (ma != 0.0 && !fes_sm_phase_ok(ma, pt->time_us))
            return 0;
    }
    return 1;
}

int fes_sm4_parse(const fes_sm4_packet *p, fes_sm4_msg *m)
{
    memset(m, 0, sizeof *m);
    m->number = p->number;
    m->command = (fes_sm4_cmd)p->command;
    const uint8_t *d = p->payload;
    size_t n = p->len;
    switch (p->command) {
    case FES_SM4_LL_INIT:
        if (n != 1 || (d[0] & 0x81u))
            return FES_EPARSE;
        m->measurement = (d[0] >> 4) & 7u;
        m->high_voltage = (d[0] >> 1) & 7u;
        return m->high_voltage <= 6 ? FES_OK : FES_EPARSE;
    case FES_SM4_LL_INIT_ACK:
    case FES_SM4_LL_STOP_ACK:
        if (n != 1)
            return FES_EPARSE;
        m->result = d[0];
        return FES_OK;
    case FES_SM4_LL_STOP:
        return n == 0 ? FES_OK : FES_EPARSE;
    case FES_SM4_UNKNOWN_CMD:
        /* Its payload is not documented: any is taken. */
        return FES_OK;
    case FES_SM4_LL_CHANNEL_CONFIG:
        if (n < 1)
            return FES_EPARSE;
        m->enable = d[0] >> 7;
        m->channel = (d[0] >> 5) & 3u;
        m->connector = (d[0] >> 4) & 1u;
        if (!m->enable)
            return n == 1 && (d[0] & 0x0Fu) == 0 ? FES_OK : FES_EPARSE;
        m->npoints = (d[0] & 0x0Fu) + 1u;
        if (n != 1 + 4u * m->npoints)
            return FES_EPARSE;
        for (unsigned i = 0; i < m->npoints; i++) {
            const uint8_t *b = d + 1 + 4 * i;
            m->point[i].time_us = (unsigned)b[0] << 4 | b[1] >> 4;
            m->point[i].q = (unsigned)(b[1] & 0x0Fu) << 6 | b[2] >> 2;
            m->point[i].mode = b[3] >> 5;
            if ((b[2] & 3u) || (b[3] & 0x1Fu))
                return FES_EPARSE;
        }
        return points_ok(m) ? FES_OK : FES_EPARSE;
    case FES_SM4_LL_CHANNEL_CONFIG_ACK:
        if (n < 3)
            return FES_EPARSE;
        m->result = d[0];
        m->connector = (d[1] >> 4) & 1u;
        m->channel = d[1] & 3u;
        m->measurement = d[2];
        if (m->measurement == 0)
            return n == 3 ? FES_OK : FES_EPARSE;
        if (n != 3 + 2 + 256)
            return FES_EPARSE;
        m->sampling_time = (unsigned)d[3] << 8 | d[4];
        return FES_OK;
    default:
        return FES_ERANGE;
    }
}

int fes_sm4_build(const fes_sm4_msg *m, fes_sm4_packet *p)
{
    if (m->number >= FES_SM4_NUMBER_MOD)
        return FES_FAIL(FES_EINVAL);
    fes_sm4_packet q;
    q.number = m->number;
    q.command = (uint16_t)m->command;
    q.len = 0;
    uint8_t *d = q.payload;
    switch (m->command) {
    case FES_SM4_LL_INIT:
        if (m->measurement > 7 || m->high_voltage > 6)
            return FES_FAIL(FES_EINVAL);
        d[q.len++] = (uint8_t)(m->measurement << 4 | m->high_voltage << 1);
        break;
    case FES_SM4_LL_INIT_ACK:
    case FES_SM4_LL_STOP_ACK:
        if (m->result < 0 || m->result > 255)
            return FES_FAIL(FES_EINVAL);
        d[q.len++] = (uint8_t)m->result;
        break;
    case FES_SM4_LL_STOP:
    case FES_SM4_UNKNOWN_CMD:
        break;
    case FES_SM4_LL_CHANNEL_CONFIG:
        if (m->channel > 3 || m->connector > 1)
            return FES_FAIL(FES_ERANGE);
        if (!m->enable) {
            d[q.len++] = (uint8_t)(m->channel << 5 | m->connector << 4);
            break;
        }
        if (!points_ok(m))
            return FES_FAIL(FES_ERANGE);
        d[q.len++] = (uint8_t)(0x80u | m->channel << 5 | m->connector << 4 | (m->npoints - 1));
        for (unsigned i = 0; i < m->npoints; i++) {
            const fes_sm4_point *pt = &m->point[i];
            d[q.len++] = (uint8_t)(pt->time_us >> 4);
            d[q.len++] = (uint8_t)((pt->time_us & 0xFu) << 4 | pt->q >> 6);
            d[q.len++] = (uint8_t)((pt->q & 0x3Fu) << 2);
            d[q.len++] = (uint8_t)(pt->mode << 5);
        }
        break;
    case FES_SM4_LL_CHANNEL_CONFIG_ACK:
        if (m->result < 0 || m->result > 255 || m->channel > 3 || m->connector > 1 ||
            m->measurement != 0)
            return FES_FAIL(FES_EINVAL);
        d[q.len++] = (uint8_t)m->result;
        d[q.len++] = (uint8_t)(m->connector << 4 | m->channel);
        d[q.len++] = 0;
        break;
    default:
        return FES_FAIL(FES_EINVAL);
    }
    *p = q;
    return FES_OK;
}
