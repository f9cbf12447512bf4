/*
 * stim_device.c - the device side of a ScienceMode link (fes/stim.h), the
 * simulated stimulator behind `fes plant --stim-device`: it speaks as the
 * protocol descriptions say a RehaStim 2 or RehaMove 3 does, checks every
 * frame, answers with the protocol's result codes, enforces its own limits
 * (0-130 mA, 20-500 us per phase), stops after FES_STIM_WATCHDOG_MS without
 * a valid frame, and injects faults.
 *
 * Simplifications (documented in docs/devices.md): SM2 StartChannelListMode
 * fires its list once per command whatever the main interval (one-shot);
 * an SM2 device not yet acknowledged answers nothing but Init; SM4
 * Unknown_Cmd goes out without payload (its payload is not documented).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/stim.h"
#include "fes_internal.h"
#include "stim_internal.h"

int fes_stim_device_init(fes_stim_device *v, fes_stim_proto proto, double now_ms)
{
    memset(v, 0, sizeof *v);
    if (proto != FES_STIM_SM2 && proto != FES_STIM_SM4)
        return FES_FAIL(FES_EINVAL);
    v->proto = proto;
    v->last_init_ms = -FES_INF;
    v->last_rx_ms = now_ms;
    v->fault_ms = FES_INF;
    fes_sm2_decoder_init(&v->d2);
    fes_sm4_decoder_init(&v->d4);
    return FES_OK;
}

int fes_stim_device_inject(fes_stim_device *v, fes_stim_fault_kind kind, double at_ms)
{
    if (kind <= FES_STIM_FAULT_NONE || kind > FES_STIM_FAULT_UNPLUG || !(at_ms >= 0))
        return FES_FAIL(FES_EINVAL);
    if (v->proto == FES_STIM_SM4 &&
        (kind == FES_STIM_FAULT_EMERGENCY || kind == FES_STIM_FAULT_MODULE))
        return FES_FAIL(FES_EINVAL);
    v->fault = kind;
    v->fault_ms = at_ms;
    v->fault_fired = 0;
    return FES_OK;
}

/* Queue one frame, flipping a byte of it if a garble is due. */
static void emit(fes_stim_device *v, uint8_t *frame, int len)
{
    if (len <= 0 || v->silent || v->unplugged)
        return;
    if (v->garble_next) {
        /* The byte after the header: the checksum cannot match any more. */
        size_t at = v->proto == FES_STIM_SM2 ? 5u : 9u;
        frame[at] ^= 0x40u;
        if (frame[at] == FES_SM_START || frame[at] == FES_SM_STOP || frame[at] == FES_SM_STUFF)
            frame[at] ^= 0x01u;
        v->garble_next = 0;
    }
    (void)fes_stim_queue(&v->out, frame, (size_t)len);
}

static void sm2_send(fes_stim_device *v, unsigned number, fes_sm2_cmd cmd, int result,
                     unsigned extra)
{
    fes_sm2_msg m;
    memset(&m, 0, sizeof m);
    m.number = (uint8_t)number;
    m.command = cmd;
    m.result = result;
    m.version = extra;
    m.unknown = extra;
    m.mode = extra;
    fes_sm2_packet p;
    uint8_t frame[FES_SM2_FRAME_MAX];
    if (fes_sm2_build(&m, &p) == FES_OK)
        emit(v, frame, fes_sm2_encode(&p, frame, sizeof frame));
}

static void sm4_send(fes_stim_device *v, unsigned number, fes_sm4_cmd cmd, int result,
                     unsigned channel, unsigned connector)
{
    fes_sm4_msg m;
    memset(&m, 0, sizeof m);
    m.number = (uint8_t)number;
    m.command = cmd;
    m.result = result;
    m.channel = channel;
    m.connector = connector;
    fes_sm4_packet p;
    uint8_t frame[64];
    if (fes_sm4_build(&m, &p) == FES_OK)
        emit(v, frame, fes_sm4_encode(&p, frame, sizeof frame));
}

static void fire(fes_stim_device *v, double now_ms, unsigned channel, double ma, unsigned w)
{
    if (v->nfired == FES_STIM_FIRED_MAX) {
        memmove(v->fired, v->fired + 1, (FES_STIM_FIRED_MAX - 1) * sizeof v->fired[0]);
        v->nfired--;
    }
    v->fired[v->nfired++] = (fes_stim_fired){now_ms, channel, ma, w};
    v->fired_total++;
}

/* A fault whose time has come. The stimulation errors of SM2 go out at
 * once; SM4's electrode error waits for the next pulse command. */
static void due_faults(fes_stim_device *v, double now_ms)
{
    if (v->fault == FES_STIM_FAULT_NONE || v->fault_fired || now_ms < v->fault_ms)
        return;
    switch (v->fault) {
    case FES_STIM_FAULT_ELECTRODE:
    case FES_STIM_FAULT_EMERGENCY:
    case FES_STIM_FAULT_MODULE:
        if (v->proto == FES_STIM_SM4)
            return; /* answered on the next Ll_Channel_Config */
        v->fault_fired = 1;
        v->halted = 1;
        v->mode = 0;
        sm2_send(v, v->own_number++, FES_SM2_STIM_ERROR,
                 v->fault == FES_STIM_FAULT_ELECTRODE   ? FES_SM2_ERR_ELECTRODE
                 : v->fault == FES_STIM_FAULT_EMERGENCY ? FES_SM2_ERR_EMERGENCY
                                                        : FES_SM2_ERR_MODULE,
                 0);
        return;
    case FES_STIM_FAULT_GARBLE:
        v->fault_fired = 1;
        v->garble_next = 1;
        return;
    case FES_STIM_FAULT_SILENT:
        v->fault_fired = 1;
        v->silent = 1;
        return;
    case FES_STIM_FAULT_UNPLUG:
        v->fault_fired = 1;
        v->unplugged = 1;
        v->halted = 1;
        v->out.n = 0;
        return;
    default:
        return;
    }
}

static unsigned popcount8(unsigned x)
{
    unsigned c = 0;
    for (; x; x &= x - 1)
        c++;
    return c;
}

/* The ack a command gets, or 0 if it has none (Watchdog). */
static fes_sm2_cmd sm2_ack_of(unsigned cmd)
{
    switch (cmd) {
    case FES_SM2_GET_MODE:
    case FES_SM2_INIT_CL:
    case FES_SM2_START_CL:
    case FES_SM2_STOP_CL:
    case FES_SM2_SINGLE_PULSE:
        return (fes_sm2_cmd)(cmd + 1);
    default:
        return (fes_sm2_cmd)0;
    }
}

static void sm2_frame(fes_stim_device *v, double now_ms, const fes_sm2_packet *p)
{
    fes_sm2_msg m;
    int rc = fes_sm2_parse(p, &m);
    if (!v->connected) {
        /* Before its InitAck the device speaks of nothing but Init. */
        if (rc == FES_OK && m.command == FES_SM2_INIT_ACK && m.number == v->init_number &&
            m.result == FES_SM2_OK && v->last_init_ms > -FES_INF) {
            v->connected = 1;
            v->mode = 0;
            v->last_rx_ms = now_ms;
        }
        return;
    }
    v->last_rx_ms = now_ms;
    v->frames_in++;
    fes_sm2_cmd ack = sm2_ack_of(p->command);
    if (rc == FES_ERANGE || (rc == FES_OK && ack == 0 && m.command != FES_SM2_WATCHDOG &&
                             m.command != FES_SM2_INIT_ACK)) {
        sm2_send(v, p->number, FES_SM2_UNKNOWN_COMMAND, 0, p->command);
        return;
    }
    if (rc < 0) {
        v->refused++;
        if (ack)
            sm2_send(v, p->number, ack,
                     ack == FES_SM2_GET_MODE_ACK || ack == FES_SM2_STOP_CL_ACK ? FES_SM2_ETRANSFER
                                                                               : FES_SM2_EPARAM,
                     0);
        return;
    }
    switch (m.command) {
    case FES_SM2_GET_MODE:
        sm2_send(v, m.number, ack, FES_SM2_OK, v->mode);
        return;
    case FES_SM2_INIT_CL:
        if (v->mode == 2) {
            sm2_send(v, m.number, ack, FES_SM2_EMODE, 0);
            return;
        }
        v->active_mask = m.active_mask;
        v->mode = 1;
        sm2_send(v, m.number, ack, FES_SM2_OK, 0);
        return;
    case FES_SM2_START_CL:
        if (v->mode == 0 || v->halted) {
            sm2_send(v, m.number, ack, FES_SM2_EMODE, 0);
            return;
        }
        if (m.nblocks != popcount8(v->active_mask)) {
            v->refused++;
            sm2_send(v, m.number, ack, FES_SM2_EPARAM, 0);
            return;
        }
        for (unsigned ch = 0, b = 0; ch < 8; ch++)
            if (v->active_mask & (1u << ch)) {
                fire(v, now_ms, ch + 1, m.block[b].current_ma, m.block[b].width_us);
                b++;
            }
        v->mode = 2;
        sm2_send(v, m.number, ack, FES_SM2_OK, 0);
        return;
    case FES_SM2_STOP_CL:
        v->mode = 0;
        v->stops++;
        sm2_send(v, m.number, ack, FES_SM2_OK, 0);
        return;
    case FES_SM2_SINGLE_PULSE:
        if (v->mode != 0 || v->halted) {
            sm2_send(v, m.number, ack, FES_SM2_EMODE, 0);
            return;
        }
        fire(v, now_ms, m.channel, m.current_ma, m.width_us);
        sm2_send(v, m.number, ack, FES_SM2_OK, 0);
        return;
    default: /* Watchdog, a late InitAck: nothing to answer */
        return;
    }
}

static void sm4_frame(fes_stim_device *v, double now_ms, const fes_sm4_packet *p)
{
    fes_sm4_msg m;
    int rc = fes_sm4_parse(p, &m);
    unsigned cmd = p->command;
    if (rc == FES_ERANGE || (rc == FES_OK && cmd != FES_SM4_LL_INIT &&
                             cmd != FES_SM4_LL_CHANNEL_CONFIG && cmd != FES_SM4_LL_STOP)) {
        sm4_send(v, p->number, FES_SM4_UNKNOWN_CMD, 0, 0, 0);
        return;
    }
    fes_sm4_cmd ack = (fes_sm4_cmd)(cmd + 1);
    if (rc < 0) {
        v->refused++;
        sm4_send(v, p->number, ack, FES_SM4_EPARAM, m.channel, m.connector);
        return;
    }
    if (v->connected)
        v->last_rx_ms = now_ms;
    v->frames_in++;
    switch (m.command) {
    case FES_SM4_LL_INIT:
        v->connected = 1;
        v->last_rx_ms = now_ms;
        sm4_send(v, m.number, ack, FES_SM4_OK, 0, 0);
        return;
    case FES_SM4_LL_STOP:
        v->connected = 0;
        v->stops++;
        sm4_send(v, m.number, ack, FES_SM4_OK, 0, 0);
        return;
    case FES_SM4_LL_CHANNEL_CONFIG: {
        int result = FES_SM4_OK;
        if (!v->connected) {
            result = FES_SM4_ENOTINIT;
        } else if (m.enable) {
            if (v->fault == FES_STIM_FAULT_ELECTRODE && !v->fault_fired && now_ms >= v->fault_ms) {
                v->fault_fired = 1;
                v->halted = 1;
            }
            if (v->halted) {
                result = FES_SM4_EELECTRODE;
            } else {
                /* The pulse's current and width: its first phase with a current. */
                double ma = 0;
                unsigned w = m.point[0].time_us;
                for (unsigned i = 0; i < m.npoints; i++)
                    if (fes_sm4_q_ma(m.point[i].q) != 0) {
                        ma = fabs(fes_sm4_q_ma(m.point[i].q));
                        w = m.point[i].time_us;
                        break;
                    }
                fire(v, now_ms, m.connector * 4 + m.channel + 1, ma, w);
            }
        }
        sm4_send(v, m.number, ack, result, m.channel, m.connector);
        return;
    }
    default:
        return;
    }
}

void fes_stim_device_poll(fes_stim_device *v, double now_ms)
{
    if (v->unplugged)
        return;
    due_faults(v, now_ms);
    if (v->connected && now_ms - v->last_rx_ms > FES_STIM_WATCHDOG_MS) {
        /* The watchdog: stop, reset every mode, ask for the PC again. */
        v->connected = 0;
        v->mode = 0;
        v->watchdog_expiries++;
        v->last_init_ms = -FES_INF;
    }
    if (v->proto == FES_STIM_SM2 && !v->connected &&
        now_ms - v->last_init_ms >= FES_STIM_INIT_MS) {
        v->init_number = v->own_number++;
        v->last_init_ms = now_ms;
        /* Older Inits nobody read are stale: only the newest can be answered. */
        v->out.n = 0;
        sm2_send(v, v->init_number, FES_SM2_INIT, 0, 1);
    }
}

void fes_stim_device_rx(fes_stim_device *v, double now_ms, const uint8_t *in, size_t n)
{
    if (v->unplugged)
        return;
    due_faults(v, now_ms);
    while (n > 0) {
        size_t used = 0;
        fes_sm_why why;
        int hh = 0, rc;
        if (v->proto == FES_STIM_SM2) {
            fes_sm2_packet p;
            rc = fes_sm2_decoder_feed(&v->d2, in, n, &used, &p, &why, &hh);
            if (rc == 1) {
                sm2_frame(v, now_ms, &p);
            } else if (rc < 0 && hh && v->connected &&
                       (why == FES_SM_CHECKSUM || why == FES_SM_LENGTH)) {
                /* Bad length or checksum: the command's ack with -1. */
                v->refused++;
                fes_sm2_cmd ack = sm2_ack_of(p.command);
                if (ack)
                    sm2_send(v, p.number, ack, FES_SM2_ETRANSFER, 0);
            }
        } else {
            fes_sm4_packet p;
            rc = fes_sm4_decoder_feed(&v->d4, in, n, &used, &p, &why, &hh);
            if (rc == 1) {
                sm4_frame(v, now_ms, &p);
            } else if (rc < 0 && hh && (why == FES_SM_CHECKSUM || why == FES_SM_LENGTH) &&
                       (p.command == FES_SM4_LL_INIT || p.command == FES_SM4_LL_CHANNEL_CONFIG ||
                        p.command == FES_SM4_LL_STOP)) {
                v->refused++;
                sm4_send(v, p.number, (fes_sm4_cmd)(p.command + 1), FES_SM4_ETRANSFER, 0, 0);
            }
        }
        in += used;
        n -= used;
    }
}

size_t fes_stim_device_take_fired(fes_stim_device *v, fes_stim_fired *out, size_t cap)
{
    size_t k = v->nfired < cap ? v->nfired : cap;
    if (k == 0)
        return 0;
    memcpy(out, v->fired, k * sizeof *out);
    memmove(v->fired, v->fired + k, (v->nfired - k) * sizeof *out);
    v->nfired -= k;
    return k;
}

size_t fes_stim_device_output(const fes_stim_device *v, const uint8_t **bytes)
{
    *bytes = v->out.b;
    return v->out.n;
}

void fes_stim_device_consume(fes_stim_device *v, size_t n)
{
    fes_stim_bytes_consume(&v->out, n);
}
