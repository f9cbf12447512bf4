/*
 * stim_limits.c - the hard limits every pulse passes before it is encoded,
 * the pulse command of a checked pulse, and the byte queue both stimulator
 * machines hand their caller (fes/stim.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "fes/stim.h"
#include "fes_internal.h"
#include "sm_internal.h"
#include "stim_internal.h"

/* Pulses on a grid of k * T ms differ from T by rounding only. */
#define PERIOD_SLACK_MS 1e-6

void fes_stim_limits_default(fes_stim_limits *lim)
{
    lim->current_max_ma = FES_SM_CURRENT_MAX_MA;
    lim->width_min_us = FES_SM_WIDTH_MIN_US;
    lim->width_max_us = FES_SM_WIDTH_MAX_US;
    lim->charge_max_uc = FES_SM_CHARGE_MAX_UC;
    lim->period_min_ms = 8.0;
}

int fes_stim_limits_validate(const fes_stim_limits *lim, fes_error *err)
{
    if (!lim)
        return fes_error_set(err, FES_EINVAL, NULL, 0, "no stimulation limits");
    if (!isfinite(lim->current_max_ma) || lim->current_max_ma < 0 ||
        lim->current_max_ma > FES_SM_CURRENT_MAX_MA)
        return fes_error_set(err, FES_EINVAL, NULL, 0,
                             "current limit %g mA outside 0-%g mA", lim->current_max_ma,
                             FES_SM_CURRENT_MAX_MA);
    if (!isfinite(lim->width_min_us) || !isfinite(lim->width_max_us) ||
        lim->width_min_us < FES_SM_WIDTH_MIN_US || lim->width_max_us > FES_SM_WIDTH_MAX_US ||
        lim->width_min_us > lim->width_max_us)
        return fes_error_set(err, FES_EINVAL, NULL, 0,
                             "width limits %g-%g us outside %u-%u us", lim->width_min_us,
                             lim->width_max_us, FES_SM_WIDTH_MIN_US, FES_SM_WIDTH_MAX_US);
    if (!isfinite(lim->charge_max_uc) || lim->charge_max_uc < 0 ||
        lim->charge_max_uc > FES_SM_CHARGE_MAX_UC)
        return fes_error_set(err, FES_EINVAL, NULL, 0, "charge limit %g uC outside 0-%g uC",
                             lim->charge_max_uc, FES_SM_CHARGE_MAX_UC);
    if (!isfinite(lim->period_min_ms) || lim->period_min_ms < 8.0)
        return fes_error_set(err, FES_EINVAL, NULL, 0,
                             "minimum pulse period %g ms under 8 ms", lim->period_min_ms);
    return FES_OK;
}

double fes_stim_step_ma(fes_stim_proto proto)
{
    return proto == FES_STIM_SM4 ? 0.5 : 1.0;
}

int fes_stim_check(const fes_stim_limits *lim, fes_stim_proto proto, unsigned channel,
                   double current_ma, double width_us, double t_ms, double prev_t_ms,
                   fes_stim_pulse *out, fes_error *err)
{
    if (proto != FES_STIM_SM2 && proto != FES_STIM_SM4)
        return fes_error_set(err, FES_EINVAL, NULL, 0, "unknown stimulator protocol %d",
                             (int)proto);
    int rc = fes_stim_limits_validate(lim, err);
    if (rc < 0)
        return rc;
    if (channel < 1 || channel > FES_SM_CHANNELS)
        return fes_error_set(err, FES_ERANGE, NULL, 0, "channel %u outside 1-%u", channel,
                             FES_SM_CHANNELS);
    if (!isfinite(current_ma) || current_ma < 0 || current_ma > lim->current_max_ma)
        return fes_error_set(err, FES_ERANGE, NULL, 0, "current %g mA outside 0-%g mA",
                             current_ma, lim->current_max_ma);
    if (!isfinite(width_us) || nearbyint(width_us) < lim->width_min_us ||
        nearbyint(width_us) > lim->width_max_us)
        return fes_error_set(err, FES_ERANGE, NULL, 0, "pulse width %g us outside %g-%g us",
                             width_us, lim->width_min_us, lim->width_max_us);
    if (!isfinite(t_ms))
        return fes_error_set(err, FES_ERANGE, NULL, 0, "pulse time %g ms is not finite", t_ms);
    if (!isnan(prev_t_ms) && !(t_ms - prev_t_ms >= lim->period_min_ms - PERIOD_SLACK_MS))
        return fes_error_set(err, FES_ERANGE, NULL, 0,
                             "pulse at %.3f ms only %.3f ms after the last one on channel %u "
                             "(at least %g ms)",
                             t_ms, t_ms - prev_t_ms, channel, lim->period_min_ms);
    double step = fes_stim_step_ma(proto);
    double c = nearbyint(current_ma / step) * step;
    if (c > lim->current_max_ma)
        c = floor(lim->current_max_ma / step) * step;
    unsigned w = (unsigned)nearbyint(width_us);
    if (c * w / 1000.0 > lim->charge_max_uc)
        return fes_error_set(err, FES_ERANGE, NULL, 0,
                             "charge %g uC per phase (%g mA for %u us) over %g uC",
                             c * w / 1000.0, c, w, lim->charge_max_uc);
    out->channel = channel;
    out->width_us = w;
    out->current_ma = c;
    return FES_OK;
}

int fes_stim_encode_pulse(fes_stim_proto proto, unsigned number, const fes_stim_pulse *p,
                          uint8_t *out, size_t cap)
{
    double step = fes_stim_step_ma(proto);
    /* A pulse not on the device's step was not checked: refuse it too. */
    if (!p || !isfinite(p->current_ma) || p->current_ma < 0 ||
        nearbyint(p->current_ma / step) * step != p->current_ma ||
        !fes_sm_phase_ok(p->current_ma, p->width_us) || p->channel < 1 ||
        p->channel > FES_SM_CHANNELS)
        return FES_FAIL(FES_ERANGE);
    if (proto == FES_STIM_SM2) {
        fes_sm2_msg m;
        memset(&m, 0, sizeof m);
        m.number = (uint8_t)number;
        m.command = FES_SM2_SINGLE_PULSE;
        m.channel = p->channel;
        m.width_us = p->width_us;
        m.current_ma = (unsigned)p->current_ma;
        fes_sm2_packet pk;
        int rc = fes_sm2_build(&m, &pk);
        return rc < 0 ? rc : fes_sm2_encode(&pk, out, cap);
    }
    if (proto != FES_STIM_SM4 || number >= FES_SM4_NUMBER_MOD)
        return FES_FAIL(FES_EINVAL);
    fes_sm4_msg m;
    memset(&m, 0, sizeof m);
    m.number = (uint8_t)number;
    m.command = FES_SM4_LL_CHANNEL_CONFIG;
    m.enable = 1;
    m.channel = (p->channel - 1) % 4;
    m.connector = (p->channel - 1) / 4;
    m.npoints = 3;
    m.point[0] = (fes_sm4_point){p->width_us, fes_sm4_q(p->current_ma), 0};
    m.point[1] = (fes_sm4_point){100, fes_sm4_q(0), 0};
    m.point[2] = (fes_sm4_point){p->width_us, fes_sm4_q(-p->current_ma), 0};
    fes_sm4_packet pk;
    int rc = fes_sm4_build(&m, &pk);
    return rc < 0 ? rc : fes_sm4_encode(&pk, out, cap);
}

/* ---------------- the byte queue ---------------- */

int fes_stim_queue(fes_stim_bytes *q, const uint8_t *b, size_t n)
{
    if (n > sizeof q->b - q->n)
        return FES_FAIL(FES_ERANGE);
    memcpy(q->b + q->n, b, n);
    q->n += n;
    return FES_OK;
}

void fes_stim_bytes_consume(fes_stim_bytes *q, size_t n)
{
    if (n >= q->n) {
        q->n = 0;
        return;
    }
    memmove(q->b, q->b + n, q->n - n);
    q->n -= n;
}

/* ---------------- fault kinds ---------------- */

static const char *const fault_words[] = {"none",   "electrode", "emergency", "module",
                                          "garble", "silent",    "unplug"};

int fes_stim_fault_parse(const char *word, fes_stim_fault_kind *kind)
{
    for (size_t i = 1; word && i < sizeof fault_words / sizeof *fault_words; i++)
        if (strcmp(word, fault_words[i]) == 0) {
            *kind = (fes_stim_fault_kind)i;
            return FES_OK;
        }
    return FES_FAIL(FES_EINVAL);
}

const char *fes_stim_fault_name(fes_stim_fault_kind kind)
{
    size_t i = (size_t)kind;
    return i < sizeof fault_words / sizeof *fault_words ? fault_words[i] : "?";
}
