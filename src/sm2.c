/*
 * sm2.c - ScienceMode 2 codec (fes/sciencemode.h) and the frame scanner
 * both ScienceMode codecs share (sm_internal.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/sciencemode.h"
#include "fes_internal.h"
#include "sm_internal.h"

const char *fes_sm_why_name(fes_sm_why why)
{
    switch (why) {
    case FES_SM_OK: return "no error";
    case FES_SM_GARBAGE: return "bytes outside a frame";
    case FES_SM_RESTART: return "a start byte inside a frame";
    case FES_SM_TOO_LONG: return "frame too long";
    case FES_SM_HEADER: return "bad frame header";
    case FES_SM_LENGTH: return "bad length";
    case FES_SM_CHECKSUM: return "bad checksum";
    }
    return "unknown decoder event";
}

uint8_t fes_sm_crc8(const uint8_t *b, size_t n)
{
    uint8_t c = 0;
    for (size_t i = 0; i < n; i++) {
        c ^= b[i];
        for (int k = 0; k < 8; k++)
            c = (uint8_t)((c & 0x80u) ? ((unsigned)c << 1) ^ 0x07u : (unsigned)c << 1);
    }
    return c;
}

uint16_t fes_sm_crc16(const uint8_t *b, size_t n)
{
    uint16_t c = 0;
    for (size_t i = 0; i < n; i++) {
        c ^= (uint16_t)(b[i] << 8);
        for (int k = 0; k < 8; k++)
            c = (uint16_t)((c & 0x8000u) ? ((unsigned)c << 1) ^ 0x1021u : (unsigned)c << 1);
    }
    return c;
}

int fes_sm_scan_feed(const sm_scan *s, const uint8_t *in, size_t n, size_t *used,
                     fes_sm_why *why)
{
    size_t i = 0;
    *why = FES_SM_OK;
    while (i < n) {
        uint8_t b = in[i++];
        if (!*s->in_frame) {
            if (b == FES_SM_START) {
                *s->in_frame = 1;
                *s->n = 0;
                *s->escaped = *s->garbage = *s->too_long = 0;
                continue;
            }
            if (*s->garbage)
                continue;
            *s->garbage = 1;
            *used = i;
            *why = FES_SM_GARBAGE;
            return FES_EPARSE;
        }
        if (*s->escaped) {
            /* The byte after the stuffing byte is data, whatever it is. */
            *s->escaped = 0;
        } else if (b == FES_SM_START) {
            int reported = *s->too_long;
            *s->n = 0;
            *s->too_long = 0;
            if (!reported) {
                *used = i;
                *why = FES_SM_RESTART;
                return FES_EPARSE;
            }
            continue;
        } else if (b == FES_SM_STOP) {
            *s->in_frame = 0;
            *s->garbage = 0;
            if (*s->too_long)
                continue;
            *used = i;
            return 1;
        } else if (b == FES_SM_STUFF) {
            *s->escaped = 1;
        }
        if (*s->too_long)
            continue;
        if (*s->n == s->cap) {
            *s->too_long = 1;
            *used = i;
            *why = FES_SM_TOO_LONG;
            return FES_EPARSE;
        }
        s->raw[(*s->n)++] = b;
    }
    *used = i;
    return 0;
}

long fes_sm_unstuff(const uint8_t *src, size_t n, uint8_t *dst, size_t cap)
{
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        uint8_t b = src[i];
        if (b == FES_SM_STUFF) {
            if (++i == n)
                return -1;
            b = (uint8_t)(src[i] ^ FES_SM_KEY);
        }
        if (k == cap)
            return -1;
        dst[k++] = b;
    }
    return (long)k;
}

int fes_sm_phase_ok(double current_ma, unsigned width_us)
{
    double i = fabs(current_ma);
    return isfinite(current_ma) && i <= FES_SM_CURRENT_MAX_MA && width_us >= FES_SM_WIDTH_MIN_US &&
           width_us <= FES_SM_WIDTH_MAX_US && i * width_us / 1000.0 <= FES_SM_CHARGE_MAX_UC;
}

/* ---------------- SM2 frames ---------------- */

int fes_sm2_encode(const fes_sm2_packet *p, uint8_t *out, size_t cap)
{
    if (!p || !out || p->len > FES_SM2_DATA_MAX || cap < FES_SM2_FRAME_MAX)
        return FES_FAIL(FES_EINVAL);
    size_t k = 5; /* the body goes after start and the 4 header bytes */
    fes_sm_put(out, &k, p->number);
    fes_sm_put(out, &k, p->command);
    for (size_t i = 0; i < p->len; i++)
        fes_sm_put(out, &k, p->data[i]);
    size_t blen = k - 5;
    out[0] = FES_SM_START;
    out[1] = FES_SM_STUFF;
    out[2] = (uint8_t)(fes_sm_crc8(out + 5, blen) ^ FES_SM_KEY);
    out[3] = FES_SM_STUFF;
    out[4] = (uint8_t)(blen ^ FES_SM_KEY);
    out[k++] = FES_SM_STOP;
    return (int)k;
}

void fes_sm2_decoder_init(fes_sm2_decoder *d)
{
    memset(d, 0, sizeof *d);
}

int fes_sm2_decoder_feed(fes_sm2_decoder *d, const uint8_t *in, size_t n, size_t *used,
                         fes_sm2_packet *out, fes_sm_why *why, int *have_header)
{
    sm_scan s = {d->raw, sizeof d->raw, &d->n, &d->in_frame, &d->escaped, &d->garbage,
                 &d->too_long};
    int hh = 0;
    if (have_header)
        *have_header = 0;
    int rc = fes_sm_scan_feed(&s, in, n, used, why);
    if (rc != 1)
        return rc;
    const uint8_t *r = d->raw;
    size_t rn = d->n;
    uint8_t body[2 + FES_SM2_FRAME_MAX];
    if (rn < 6 || r[0] != FES_SM_STUFF || r[2] != FES_SM_STUFF) {
        *why = FES_SM_HEADER;
        return FES_EPARSE;
    }
    long bn = fes_sm_unstuff(r + 4, rn - 4, body, sizeof body);
    if (bn < 2) {
        *why = FES_SM_HEADER;
        return FES_EPARSE;
    }
    memset(out, 0, sizeof *out);
    out->number = body[0];
    out->command = body[1];
    hh = 1;
    if (have_header)
        *have_header = hh;
    if ((uint8_t)(r[3] ^ FES_SM_KEY) != rn - 4) {
        *why = FES_SM_LENGTH;
        return FES_EPARSE;
    }
    if ((uint8_t)(r[1] ^ FES_SM_KEY) != fes_sm_crc8(r + 4, rn - 4)) {
        *why = FES_SM_CHECKSUM;
        return FES_EPARSE;
    }
    if ((size_t)bn - 2 > FES_SM2_DATA_MAX) {
        *why = FES_SM_TOO_LONG;
        return FES_EPARSE;
    }
    out->len = (uint8_t)(bn - 2);
    memcpy(out->data, body + 2, out->len);
    return 1;
}

/* ---------------- SM2 messages ---------------- */

const char *fes_sm2_result_name(int result)
{
    switch (result) {
    case FES_SM2_OK: return "ok";
    case FES_SM2_ETRANSFER: return "transfer error (bad length or checksum)";
    case FES_SM2_EPARAM: return "parameter error";
    case FES_SM2_EMODE: return "wrong mode";
    case FES_SM2_EVERSION: return "incompatible version";
    case FES_SM2_EBUSY: return "busy";
    default: return "unknown result";
    }
}

const char *fes_sm2_error_name(int code)
{
    switch (code) {
    case FES_SM2_ERR_EMERGENCY: return "emergency switch activated or not connected";
    case FES_SM2_ERR_ELECTRODE: return "electrode error";
    case FES_SM2_ERR_MODULE: return "stimulation module error";
    default: return "unknown stimulation error";
    }
}

const char *fes_sm2_cmd_name(unsigned cmd)
{
    switch (cmd) {
    case FES_SM2_INIT: return "Init";
    case FES_SM2_INIT_ACK: return "InitAck";
    case FES_SM2_UNKNOWN_COMMAND: return "UnknownCommand";
    case FES_SM2_WATCHDOG: return "Watchdog";
    case FES_SM2_GET_MODE: return "GetStimulationMode";
    case FES_SM2_GET_MODE_ACK: return "GetStimulationModeAck";
    case FES_SM2_INIT_CL: return "InitChannelListMode";
    case FES_SM2_INIT_CL_ACK: return "InitChannelListModeAck";
    case FES_SM2_START_CL: return "StartChannelListMode";
    case FES_SM2_START_CL_ACK: return "StartChannelListModeAck";
    case FES_SM2_STOP_CL: return "StopChannelListMode";
    case FES_SM2_STOP_CL_ACK: return "StopChannelListModeAck";
    case FES_SM2_SINGLE_PULSE: return "SinglePulse";
    case FES_SM2_SINGLE_PULSE_ACK: return "SinglePulseAck";
    case FES_SM2_STIM_ERROR: return "StimulationError";
    default: return "?";
    }
}

static int sbyte(uint8_t b)
{
    return b >= 0x80u ? (int)b - 256 : (int)b;
}

/* A pulse's fields as the device takes them: width and current of a phase. */
static int pulse_ok(unsigned width_us, unsigned current_ma)
{
    return fes_sm_phase_ok((double)current_ma, width_us);
}

int fes_sm2_parse(const fes_sm2_packet *p, fes_sm2_msg *m)
{
    memset(m, 0, sizeof *m);
    m->number = p->number;
    m->command = (fes_sm2_cmd)p->command;
    const uint8_t *d = p->data;
    size_t n = p->len;
    switch (p->command) {
    case FES_SM2_INIT:
        if (n != 1)
            return FES_EPARSE;
        m->version = d[0];
        return FES_OK;
    case FES_SM2_UNKNOWN_COMMAND:
        if (n != 1)
            return FES_EPARSE;
        m->unknown = d[0];
        return FES_OK;
    case FES_SM2_WATCHDOG:
    case FES_SM2_GET_MODE:
    case FES_SM2_STOP_CL:
        return n == 0 ? FES_OK : FES_EPARSE;
    case FES_SM2_INIT_ACK:
    case FES_SM2_INIT_CL_ACK:
    case FES_SM2_START_CL_ACK:
    case FES_SM2_STOP_CL_ACK:
    case FES_SM2_SINGLE_PULSE_ACK:
    case FES_SM2_STIM_ERROR:
        if (n != 1)
            return FES_EPARSE;
        m->result = sbyte(d[0]);
        return FES_OK;
    case FES_SM2_GET_MODE_ACK:
        if (n < 1)
            return FES_EPARSE;
        m->result = sbyte(d[0]);
        if (m->result != 0)
            return n == 1 ? FES_OK : FES_EPARSE;
        if (n != 2 || d[1] > 2)
            return FES_EPARSE;
        m->mode = d[1];
        return FES_OK;
    case FES_SM2_INIT_CL:
        if (n != 7)
            return FES_EPARSE;
        m->lf_factor = d[0];
        m->active_mask = d[1];
        m->lf_mask = d[2];
        m->inter_code = d[3];
        m->main_code = (unsigned)d[4] << 8 | d[5];
        m->cl_mode = d[6];
        if (m->lf_factor > 7 || m->main_code > 2048 || m->cl_mode > 1 || m->active_mask == 0)
            return FES_EPARSE;
        return FES_OK;
    case FES_SM2_START_CL:
        if (n == 0 || n % 4 != 0 || n / 4 > 8)
            return FES_EPARSE;
        m->nblocks = (unsigned)(n / 4);
        for (unsigned b = 0; b < m->nblocks; b++) {
            m->block[b].group = d[4 * b];
            m->block[b].width_us = (unsigned)d[4 * b + 1] << 8 | d[4 * b + 2];
            m->block[b].current_ma = d[4 * b + 3];
            if (m->block[b].group > 2 || !pulse_ok(m->block[b].width_us, m->block[b].current_ma))
                return FES_EPARSE;
        }
        return FES_OK;
    case FES_SM2_SINGLE_PULSE:
        if (n != 4)
            return FES_EPARSE;
        m->channel = d[0] + 1u;
        m->width_us = (unsigned)d[1] << 8 | d[2];
        m->current_ma = d[3];
        if (d[0] > 7 || !pulse_ok(m->width_us, m->current_ma))
            return FES_EPARSE;
        return FES_OK;
    default:
        return FES_ERANGE;
    }
}

static int result_byte(int r, uint8_t *out)
{
    if (r < -128 || r > 127)
        return 0;
    *out = (uint8_t)(r & 0xFF);
    return 1;
}

int fes_sm2_build(const fes_sm2_msg *m, fes_sm2_packet *p)
{
    fes_sm2_packet q;
    memset(&q, 0, sizeof q);
    q.number = m->number;
    q.command = (uint8_t)m->command;
    uint8_t *d = q.data;
    switch (m->command) {
    case FES_SM2_INIT:
        if (m->version > 255)
            return FES_FAIL(FES_EINVAL);
        d[q.len++] = (uint8_t)m->version;
        break;
    case FES_SM2_UNKNOWN_COMMAND:
        if (m->unknown > 255)
            return FES_FAIL(FES_EINVAL);
        d[q.len++] = (uint8_t)m->unknown;
        break;
    case FES_SM2_WATCHDOG:
    case FES_SM2_GET_MODE:
    case FES_SM2_STOP_CL:
        break;
    case FES_SM2_INIT_ACK:
    case FES_SM2_INIT_CL_ACK:
    case FES_SM2_START_CL_ACK:
    case FES_SM2_STOP_CL_ACK:
    case FES_SM2_SINGLE_PULSE_ACK:
    case FES_SM2_STIM_ERROR:
        if (!result_byte(m->result, &d[q.len++]))
            return FES_FAIL(FES_EINVAL);
        break;
    case FES_SM2_GET_MODE_ACK:
        if (!result_byte(m->result, &d[q.len++]) || (m->result == 0 && m->mode > 2))
            return FES_FAIL(FES_EINVAL);
        if (m->result == 0)
            d[q.len++] = (uint8_t)m->mode;
        break;
    case FES_SM2_INIT_CL:
        if (m->lf_factor > 7 || m->active_mask == 0 || m->active_mask > 255 ||
            m->lf_mask > 255 || m->inter_code > 255 || m->main_code > 2048 || m->cl_mode > 1)
            return FES_FAIL(FES_EINVAL);
        d[0] = (uint8_t)m->lf_factor;
        d[1] = (uint8_t)m->active_mask;
        d[2] = (uint8_t)m->lf_mask;
        d[3] = (uint8_t)m->inter_code;
        d[4] = (uint8_t)(m->main_code >> 8);
        d[5] = (uint8_t)(m->main_code & 0xFF);
        d[6] = (uint8_t)m->cl_mode;
        q.len = 7;
        break;
    case FES_SM2_START_CL:
        if (m->nblocks == 0 || m->nblocks > 8)
            return FES_FAIL(FES_EINVAL);
        for (unsigned b = 0; b < m->nblocks; b++) {
            if (!pulse_ok(m->block[b].width_us, m->block[b].current_ma))
                return FES_FAIL(FES_ERANGE);
            if (m->block[b].group > 2)
                return FES_FAIL(FES_EINVAL);
            d[q.len++] = (uint8_t)m->block[b].group;
            d[q.len++] = (uint8_t)(m->block[b].width_us >> 8);
            d[q.len++] = (uint8_t)(m->block[b].width_us & 0xFF);
            d[q.len++] = (uint8_t)m->block[b].current_ma;
        }
        break;
    case FES_SM2_SINGLE_PULSE:
        if (m->channel < 1 || m->channel > FES_SM_CHANNELS || !pulse_ok(m->width_us, m->current_ma))
            return FES_FAIL(FES_ERANGE);
        d[0] = (uint8_t)(m->channel - 1);
        d[1] = (uint8_t)(m->width_us >> 8);
        d[2] = (uint8_t)(m->width_us & 0xFF);
        d[3] = (uint8_t)m->current_ma;
        q.len = 4;
        break;
    default:
        return FES_FAIL(FES_EINVAL);
    }
    *p = q;
    return FES_OK;
}
