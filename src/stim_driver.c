/*
 * stim_driver.c - the PC side of a ScienceMode link (fes/stim.h): the
 * handshake, one command per pulse, every acknowledgement matched in order
 * and due within FES_STIM_ACK_MS, a keep-alive when idle, and on any doubt
 * the fault: no further pulse, unsent pulse bytes dropped, the stop.
 *
 * SM2 pulses are SinglePulse commands: the device fires each one as it
 * processes it, so the PC alone times the pulses, no channel list has to be
 * set up (a device that reset after its watchdog is back in start mode,
 * where SinglePulse is valid, and cannot be left running a list), and each
 * pulse has its own acknowledgement. StartChannelListMode in one-shot mode
 * would do the same with an extra mode to initialise and keep in step.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fes/stim.h"
#include "fes_internal.h"
#include "stim_internal.h"

#define NO_ACK 0xFFFFu

static unsigned stop_cmd(const fes_stim_driver *d)
{
    return d->proto == FES_STIM_SM2 ? FES_SM2_STOP_CL : FES_SM4_LL_STOP;
}

/* In both protocols a command's acknowledgement is the next number. */
static unsigned ack_of(unsigned cmd)
{
    return cmd + 1;
}

static const char *cmd_name(const fes_stim_driver *d, unsigned cmd)
{
    return d->proto == FES_STIM_SM2 ? fes_sm2_cmd_name(cmd) : fes_sm4_cmd_name(cmd);
}

static unsigned take_number(fes_stim_driver *d)
{
    unsigned n = d->next_number;
    unsigned mod = d->proto == FES_STIM_SM2 ? 256u : FES_SM4_NUMBER_MOD;
    d->next_number = (n + 1) % mod;
    return n;
}

/* Queue a frame; ack is the command of its acknowledgement (NO_ACK: none). */
static int put_frame(fes_stim_driver *d, double now_ms, const uint8_t *frame, int len,
                     unsigned number, unsigned ack)
{
    if (len < 0)
        return len;
    if (ack != NO_ACK && d->npending == FES_STIM_PENDING_MAX)
        return FES_FAIL(FES_ERANGE);
    int rc = fes_stim_queue(&d->out, frame, (size_t)len);
    if (rc < 0)
        return rc;
    if (ack != NO_ACK) {
        d->pending[d->npending].number = (uint8_t)number;
        d->pending[d->npending].command = (uint8_t)ack;
        d->pending[d->npending].sent_ms = now_ms;
        d->npending++;
    }
    d->last_tx_ms = now_ms;
    d->frames_out++;
    return FES_OK;
}

/* A command without data fields beyond those given: build, encode, queue. */
static int send_simple(fes_stim_driver *d, double now_ms, unsigned cmd, int result,
                       unsigned number, unsigned ack)
{
    uint8_t frame[FES_SM4_FRAME_MAX];
    int len;
    if (d->proto == FES_STIM_SM2) {
        fes_sm2_msg m;
        memset(&m, 0, sizeof m);
        m.number = (uint8_t)number;
        m.command = (fes_sm2_cmd)cmd;
        m.result = result;
        fes_sm2_packet p;
        len = fes_sm2_build(&m, &p);
        if (len >= 0)
            len = fes_sm2_encode(&p, frame, sizeof frame);
    } else {
        fes_sm4_msg m;
        memset(&m, 0, sizeof m);
        m.number = (uint8_t)number;
        m.command = (fes_sm4_cmd)cmd;
        /* The keep-alive: this channel's config with the enable bit clear. */
        m.channel = (d->channel - 1) % 4;
        m.connector = (d->channel - 1) / 4;
        fes_sm4_packet p;
        len = fes_sm4_build(&m, &p);
        if (len >= 0)
            len = fes_sm4_encode(&p, frame, sizeof frame);
    }
    return put_frame(d, now_ms, frame, len, number, ack);
}

static void send_stop(fes_stim_driver *d, double now_ms)
{
    unsigned number = take_number(d);
    d->stop_ms = now_ms;
    d->stop_acked = 0;
    (void)send_simple(d, now_ms, stop_cmd(d), 0, number, ack_of(stop_cmd(d)));
}

void fes_stim_driver_fault(fes_stim_driver *d, double now_ms, const char *status,
                           const char *reason)
{
    if (d->state == FES_STIM_FAULT)
        return;
    d->state = FES_STIM_FAULT;
    snprintf(d->status, sizeof d->status, "%s", status ? status : "fault");
    snprintf(d->reason, sizeof d->reason, "%s", reason ? reason : "fault");
    /* Whatever was not written yet (a pulse among it) never goes out. */
    d->out.n = 0;
    d->npending = 0;
    send_stop(d, now_ms);
}

int fes_stim_driver_init(fes_stim_driver *d, fes_stim_proto proto, unsigned channel,
                         const fes_stim_limits *lim, double now_ms, fes_error *err)
{
    memset(d, 0, sizeof *d);
    if (proto != FES_STIM_SM2 && proto != FES_STIM_SM4)
        return fes_error_set(err, FES_EINVAL, NULL, 0, "unknown stimulator protocol %d",
                             (int)proto);
    if (channel < 1 || channel > FES_SM_CHANNELS)
        return fes_error_set(err, FES_EINVAL, NULL, 0, "channel %u outside 1-%u", channel,
                             FES_SM_CHANNELS);
    if (lim)
        d->lim = *lim;
    else
        fes_stim_limits_default(&d->lim);
    int rc = fes_stim_limits_validate(&d->lim, err);
    if (rc < 0)
        return rc;
    d->proto = proto;
    d->channel = channel;
    d->state = FES_STIM_HANDSHAKE;
    d->prev_pulse_ms = FES_NAN;
    d->stop_ms = FES_NAN;
    d->last_tx_ms = now_ms;
    snprintf(d->status, sizeof d->status, "ok");
    fes_sm2_decoder_init(&d->d2);
    fes_sm4_decoder_init(&d->d4);
    if (proto == FES_STIM_SM2) {
        d->next_number = 1; /* 0 went with the InitAck the device numbered */
    } else {
        unsigned number = take_number(d);
        rc = send_simple(d, now_ms, FES_SM4_LL_INIT, 0, number, FES_SM4_LL_INIT_ACK);
        if (rc < 0)
            return fes_error_set(err, rc, NULL, 0, "cannot queue Ll_Init");
    }
    return FES_OK;
}

/* The acknowledgement (command ack, packet number, result) of the oldest
 * pending command; anything else is a fault. */
static void on_ack(fes_stim_driver *d, double now_ms, unsigned ack, unsigned number, int result)
{
    char why[200];
    if (d->npending == 0 || d->pending[0].command != ack || d->pending[0].number != number) {
        snprintf(why, sizeof why, "unexpected %s (packet %u) from the stimulator",
                 cmd_name(d, ack), number);
        fes_stim_driver_fault(d, now_ms, "unexpected frame", why);
        return;
    }
    memmove(d->pending, d->pending + 1, (d->npending - 1) * sizeof d->pending[0]);
    d->npending--;
    if (result != 0) {
        const char *name = d->proto == FES_STIM_SM2 ? fes_sm2_result_name(result)
                                                    : fes_sm4_result_name(result);
        char status[96];
        snprintf(status, sizeof status, "%d %s", result, name);
        snprintf(why, sizeof why, "stimulator answered %s (packet %u) with result %d (%s)",
                 cmd_name(d, ack), number, result, name);
        fes_stim_driver_fault(d, now_ms, status, why);
        return;
    }
    if (ack == ack_of(stop_cmd(d)))
        d->stop_acked = 1;
    if (d->state == FES_STIM_HANDSHAKE)
        d->state = FES_STIM_READY; /* SM4: Ll_Init_Ack 0 */
}

static void on_garbled(fes_stim_driver *d, double now_ms, fes_sm_why why)
{
    if (d->state == FES_STIM_HANDSHAKE || d->state == FES_STIM_FAULT)
        return; /* noise on a line just opened; after a fault, only the stop's ack counts */
    char r[160];
    snprintf(r, sizeof r, "garbled frame from the stimulator: %s", fes_sm_why_name(why));
    fes_stim_driver_fault(d, now_ms, "garbled frame", r);
}

static void on_sm2(fes_stim_driver *d, double now_ms, const fes_sm2_packet *p)
{
    fes_sm2_msg m;
    int rc = fes_sm2_parse(p, &m);
    char why[200];
    if (d->state == FES_STIM_FAULT) {
        if (rc == FES_OK && m.command == FES_SM2_STOP_CL_ACK)
            d->stop_acked = 1;
        return;
    }
    if (d->state == FES_STIM_HANDSHAKE || (m.command == FES_SM2_INIT && d->pulses_out == 0)) {
        if (rc != FES_OK || m.command != FES_SM2_INIT)
            return;
        d->device_version = m.version;
        (void)send_simple(d, now_ms, FES_SM2_INIT_ACK, FES_SM2_OK, m.number, NO_ACK);
        d->state = FES_STIM_READY;
        return;
    }
    if (rc == FES_ERANGE) {
        snprintf(why, sizeof why, "unknown command %u from the stimulator", p->command);
        fes_stim_driver_fault(d, now_ms, "unexpected frame", why);
        return;
    }
    if (rc < 0) {
        snprintf(why, sizeof why, "malformed %s from the stimulator (%u data bytes)",
                 fes_sm2_cmd_name(p->command), p->len);
        fes_stim_driver_fault(d, now_ms, "garbled frame", why);
        return;
    }
    switch (m.command) {
    case FES_SM2_STIM_ERROR: {
        char status[96];
        snprintf(status, sizeof status, "%d %s", m.result, fes_sm2_error_name(m.result));
        snprintf(why, sizeof why, "stimulator reported StimulationError %d (%s)", m.result,
                 fes_sm2_error_name(m.result));
        fes_stim_driver_fault(d, now_ms, status, why);
        return;
    }
    case FES_SM2_UNKNOWN_COMMAND:
        snprintf(why, sizeof why, "stimulator did not know command %u (%s)", m.unknown,
                 fes_sm2_cmd_name(m.unknown));
        fes_stim_driver_fault(d, now_ms, "unknown command", why);
        return;
    case FES_SM2_INIT:
        fes_stim_driver_fault(d, now_ms, "device restarted",
                              "stimulator restarted (sent Init) during the session");
        return;
    case FES_SM2_GET_MODE_ACK:
    case FES_SM2_INIT_CL_ACK:
    case FES_SM2_START_CL_ACK:
    case FES_SM2_STOP_CL_ACK:
    case FES_SM2_SINGLE_PULSE_ACK:
        on_ack(d, now_ms, m.command, m.number, m.result);
        return;
    default:
        snprintf(why, sizeof why, "unexpected %s from the stimulator", fes_sm2_cmd_name(m.command));
        fes_stim_driver_fault(d, now_ms, "unexpected frame", why);
        return;
    }
}

static void on_sm4(fes_stim_driver *d, double now_ms, const fes_sm4_packet *p)
{
    fes_sm4_msg m;
    int rc = fes_sm4_parse(p, &m);
    char why[200];
    if (d->state == FES_STIM_FAULT) {
        if (rc == FES_OK && m.command == FES_SM4_LL_STOP_ACK)
            d->stop_acked = 1;
        return;
    }
    if (rc == FES_ERANGE || (rc == FES_OK && m.command == FES_SM4_UNKNOWN_CMD)) {
        if (d->state == FES_STIM_HANDSHAKE && rc == FES_ERANGE)
            return;
        snprintf(why, sizeof why, "stimulator sent %s (command %u)",
                 rc == FES_OK ? "Unknown_Cmd" : "an unknown command", p->command);
        fes_stim_driver_fault(d, now_ms, "unknown command", why);
        return;
    }
    if (rc < 0) {
        if (d->state == FES_STIM_HANDSHAKE)
            return;
        snprintf(why, sizeof why, "malformed %s from the stimulator (%u payload bytes)",
                 fes_sm4_cmd_name(p->command), p->len);
        fes_stim_driver_fault(d, now_ms, "garbled frame", why);
        return;
    }
    switch (m.command) {
    case FES_SM4_LL_INIT_ACK:
    case FES_SM4_LL_CHANNEL_CONFIG_ACK:
    case FES_SM4_LL_STOP_ACK:
        on_ack(d, now_ms, m.command, m.number, m.result);
        return;
    default:
        if (d->state == FES_STIM_HANDSHAKE)
            return;
        snprintf(why, sizeof why, "unexpected %s from the stimulator", fes_sm4_cmd_name(m.command));
        fes_stim_driver_fault(d, now_ms, "unexpected frame", why);
        return;
    }
}

int fes_stim_driver_rx(fes_stim_driver *d, double now_ms, const uint8_t *in, size_t n)
{
    while (n > 0) {
        size_t used = 0;
        fes_sm_why why = FES_SM_OK;
        int rc;
        if (d->proto == FES_STIM_SM2) {
            fes_sm2_packet p;
            rc = fes_sm2_decoder_feed(&d->d2, in, n, &used, &p, &why, NULL);
            if (rc == 1)
                on_sm2(d, now_ms, &p);
        } else {
            fes_sm4_packet p;
            rc = fes_sm4_decoder_feed(&d->d4, in, n, &used, &p, &why, NULL);
            if (rc == 1)
                on_sm4(d, now_ms, &p);
        }
        if (rc < 0)
            on_garbled(d, now_ms, why);
        in += used;
        n -= used;
    }
    return d->state == FES_STIM_FAULT ? FES_ESTATE : FES_OK;
}

int fes_stim_driver_poll(fes_stim_driver *d, double now_ms)
{
    if (d->state == FES_STIM_FAULT)
        return FES_ESTATE;
    if (d->npending > 0 && now_ms - d->pending[0].sent_ms > FES_STIM_ACK_MS) {
        char why[200];
        snprintf(why, sizeof why, "no %s from the stimulator within %g ms (packet %u)",
                 cmd_name(d, d->pending[0].command), FES_STIM_ACK_MS, d->pending[0].number);
        fes_stim_driver_fault(d, now_ms, "no ack", why);
        return FES_ESTATE;
    }
    if (d->state == FES_STIM_READY && now_ms - d->last_tx_ms >= FES_STIM_KEEPALIVE_MS) {
        int rc;
        if (d->proto == FES_STIM_SM2)
            rc = send_simple(d, now_ms, FES_SM2_WATCHDOG, 0, take_number(d), NO_ACK);
        else
            rc = send_simple(d, now_ms, FES_SM4_LL_CHANNEL_CONFIG, 0, take_number(d),
                             FES_SM4_LL_CHANNEL_CONFIG_ACK);
        if (rc < 0) {
            fes_stim_driver_fault(d, now_ms, "backlog",
                                  "bytes to the stimulator are not being written");
            return FES_ESTATE;
        }
    }
    return FES_OK;
}

double fes_stim_driver_next_ms(const fes_stim_driver *d)
{
    double next = d->last_tx_ms + FES_STIM_KEEPALIVE_MS;
    if (d->npending > 0 && d->pending[0].sent_ms + FES_STIM_ACK_MS < next)
        next = d->pending[0].sent_ms + FES_STIM_ACK_MS;
    if (!isnan(d->stop_ms) && !d->stop_acked && d->stop_ms + FES_STIM_ACK_MS < next)
        next = d->stop_ms + FES_STIM_ACK_MS;
    return next;
}

int fes_stim_driver_pulse(fes_stim_driver *d, double now_ms, double t_ms, double current_ma,
                          double width_us, fes_stim_pulse *sent, fes_error *err)
{
    if (d->state != FES_STIM_READY)
        return fes_error_set(err, FES_ESTATE, NULL, 0, "stimulator %s",
                             d->state == FES_STIM_HANDSHAKE ? "not connected yet"
                             : d->state == FES_STIM_FAULT   ? d->reason
                                                            : "already stopped");
    fes_stim_pulse p;
    int rc = fes_stim_check(&d->lim, d->proto, d->channel, current_ma, width_us, t_ms,
                            d->prev_pulse_ms, &p, err);
    if (rc < 0) {
        char why[sizeof d->reason];
        snprintf(why, sizeof why, "refused pulse: %.200s", err ? err->msg : "outside the limits");
        fes_stim_driver_fault(d, now_ms, "refused pulse", why);
        return rc;
    }
    uint8_t frame[FES_SM4_FRAME_MAX];
    unsigned number = take_number(d);
    int len = fes_stim_encode_pulse(d->proto, number, &p, frame, sizeof frame);
    unsigned ack = d->proto == FES_STIM_SM2 ? FES_SM2_SINGLE_PULSE_ACK
                                            : FES_SM4_LL_CHANNEL_CONFIG_ACK;
    rc = put_frame(d, now_ms, frame, len, number, ack);
    if (rc < 0) {
        fes_stim_driver_fault(d, now_ms, "backlog",
                              "too many commands without an acknowledgement, or bytes not written");
        return fes_error_set(err, FES_ESTATE, NULL, 0, "%s", d->reason);
    }
    d->prev_pulse_ms = t_ms;
    d->pulses_out++;
    if (sent)
        *sent = p;
    return FES_OK;
}

void fes_stim_driver_finish(fes_stim_driver *d, double now_ms)
{
    if (d->state == FES_STIM_FAULT || d->state == FES_STIM_STOPPING)
        return;
    d->state = FES_STIM_STOPPING;
    send_stop(d, now_ms);
}

int fes_stim_driver_done(const fes_stim_driver *d, double now_ms)
{
    if (isnan(d->stop_ms))
        return 0;
    return d->stop_acked || now_ms - d->stop_ms >= FES_STIM_ACK_MS;
}

size_t fes_stim_driver_output(const fes_stim_driver *d, const uint8_t **bytes)
{
    *bytes = d->out.b;
    return d->out.n;
}

void fes_stim_driver_consume(fes_stim_driver *d, size_t n)
{
    fes_stim_bytes_consume(&d->out, n);
}
