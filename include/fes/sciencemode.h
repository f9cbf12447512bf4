/*
 * fes/sciencemode.h - pure codecs of Hasomed's two stimulator protocols:
 * ScienceMode 2 (RehaStim 2; "ScienceMode2 - Description and Protocol"
 * v1.24) and the low level of ScienceMode 4 (RehaMove 3, RehaStim P24;
 * Hasomed's ScienceMode 4 C library). docs/devices.md describes both.
 *
 * Three layers, each bytes in and bytes out, no I/O, no allocation:
 *  - frames: encoder and incremental decoder (start/stop bytes, stuffing,
 *    checksum, length, resynchronisation after garbage);
 *  - packets: number, command and data of one frame (fes_sm2_packet,
 *    fes_sm4_packet);
 *  - messages: every command of the connection, stimulation and error
 *    sets, both directions, built into and parsed from packets
 *    (fes_sm2_msg, fes_sm4_msg), with their result codes and names.
 *
 * The pulse commands (SM2 SinglePulse and StartChannelListMode, SM4
 * Ll_Channel_Config) refuse, and encode nothing for, any value outside the
 * device's hard limits (fes/stim.h: 0-130 mA, 20-500 us, 65 uC per phase,
 * channels 1-8); the configured, lower limits are applied before them by
 * fes_stim_check.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SCIENCEMODE_H
#define FES_SCIENCEMODE_H

#include "fes/limits.h"
#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Framing bytes shared by both protocols. */
#define FES_SM_START 0xF0u
#define FES_SM_STOP 0x0Fu
#define FES_SM_STUFF 0x81u
#define FES_SM_KEY 0x55u

/* The devices' own hard limits, below every configured one (fes/stim.h):
 * what no encoder of this module ever puts in a pulse command. */
#define FES_SM_CURRENT_MAX_MA FES_LIMIT_STIM_CURRENT_MAX_MA /* [mA] */
#define FES_SM_WIDTH_MIN_US FES_LIMIT_STIM_WIDTH_MIN_US /* [us] per phase */
#define FES_SM_WIDTH_MAX_US FES_LIMIT_STIM_WIDTH_MAX_US /* [us] per phase */
#define FES_SM_CHARGE_MAX_UC FES_LIMIT_CHARGE_MAX_UC /* [uC] per phase: 130 mA for 500 us */
#define FES_SM_CHANNELS 8u          /* channels 1-8 */

/** fes_sm_why - why a decoder refused bytes (the event of a negative feed). */
typedef enum fes_sm_why {
    FES_SM_OK = 0,
    FES_SM_GARBAGE = 1,   /* bytes outside a frame (before a start byte) */
    FES_SM_RESTART = 2,   /* a start byte inside a frame: what came before is dropped */
    FES_SM_TOO_LONG = 3,  /* a frame longer than the protocol allows */
    FES_SM_HEADER = 4,    /* a header byte not sent stuffed, or a frame too short */
    FES_SM_LENGTH = 5,    /* the length field does not match the frame */
    FES_SM_CHECKSUM = 6   /* the checksum does not match */
} fes_sm_why;

/** fes_sm_why_name - a static description of a decoder event, never NULL. */
FES_API const char *fes_sm_why_name(fes_sm_why why);

/* ======================= ScienceMode 2 ======================= */

#define FES_SM2_DATA_MAX 60u /* data bytes after P and K (the spec: < 61) */
/* Start, 4 header bytes, P K and data all stuffed at worst, stop. */
#define FES_SM2_FRAME_MAX (1u + 4u + 2u * (2u + FES_SM2_DATA_MAX) + 1u)

/** SM2 command numbers (the spec's section 3). */
typedef enum fes_sm2_cmd {
    FES_SM2_INIT = 1,
    FES_SM2_INIT_ACK = 2,
    FES_SM2_UNKNOWN_COMMAND = 3,
    FES_SM2_WATCHDOG = 4,
    FES_SM2_GET_MODE = 10,
    FES_SM2_GET_MODE_ACK = 11,
    FES_SM2_INIT_CL = 30,
    FES_SM2_INIT_CL_ACK = 31,
    FES_SM2_START_CL = 32,
    FES_SM2_START_CL_ACK = 33,
    FES_SM2_STOP_CL = 34,
    FES_SM2_STOP_CL_ACK = 35,
    FES_SM2_SINGLE_PULSE = 36,
    FES_SM2_SINGLE_PULSE_ACK = 37,
    FES_SM2_STIM_ERROR = 38
} fes_sm2_cmd;

/* SM2 result codes (signed bytes) of the acks. */
#define FES_SM2_OK 0
#define FES_SM2_ETRANSFER (-1) /* bad length or checksum */
#define FES_SM2_EPARAM (-2)    /* wrong number or range of parameters */
#define FES_SM2_EMODE (-3)     /* wrong stimulation mode */
#define FES_SM2_EVERSION (-5)  /* InitAck: incompatible version */
#define FES_SM2_EBUSY (-8)     /* busy */
/* StimulationError codes. */
#define FES_SM2_ERR_EMERGENCY (-1) /* emergency switch activated or not connected */
#define FES_SM2_ERR_ELECTRODE (-2) /* electrode error */
#define FES_SM2_ERR_MODULE (-3)    /* stimulation module error */

/** fes_sm2_result_name - name of an ack's result code, never NULL. */
FES_API const char *fes_sm2_result_name(int result);
/** fes_sm2_error_name - name of a StimulationError code, never NULL. */
FES_API const char *fes_sm2_error_name(int code);
/** fes_sm2_cmd_name - name of a command number ("?" if none). */
FES_API const char *fes_sm2_cmd_name(unsigned cmd);

/** fes_sm2_packet - one SM2 frame's content, unstuffed. */
typedef struct fes_sm2_packet {
    uint8_t number;  /* packet number P */
    uint8_t command; /* K */
    uint8_t len;     /* data bytes, <= FES_SM2_DATA_MAX */
    uint8_t data[FES_SM2_DATA_MAX];
} fes_sm2_packet;

/**
 * fes_sm2_encode - write packet p as one frame into out (cap bytes).
 * Returns the frame's length in bytes (> 0), or FES_EINVAL (data too long,
 * out too small: nothing usable is written).
 */
FES_API int fes_sm2_encode(const fes_sm2_packet *p, uint8_t *out, size_t cap);

/** fes_sm2_decoder - incremental frame decoder state (fes_sm2_decoder_init). */
typedef struct fes_sm2_decoder {
    uint8_t raw[FES_SM2_FRAME_MAX]; /* bytes after the start byte, as received */
    size_t n;
    int in_frame;   /* a start byte was seen */
    int escaped;    /* the last byte was the stuffing byte */
    int garbage;    /* garbage already reported since the last frame */
    int too_long;   /* skipping the rest of an overlong frame */
} fes_sm2_decoder;

/** fes_sm2_decoder_init - reset a decoder to "waiting for a start byte". */
FES_API void fes_sm2_decoder_init(fes_sm2_decoder *d);

/**
 * fes_sm2_decoder_feed - feed n bytes; stops at the first event.
 * *used: the bytes consumed. Returns 1 with *out filled when a valid frame
 * ended, 0 when every byte was consumed without an event, or FES_EPARSE
 * with *why set when bytes were refused (a run of garbage is reported once;
 * for a bad checksum or length, *out holds the number and command when the
 * frame had them, and *have_header is 1). have_header may be NULL.
 */
FES_API int fes_sm2_decoder_feed(fes_sm2_decoder *d, const uint8_t *in, size_t n, size_t *used,
                                 fes_sm2_packet *out, fes_sm_why *why, int *have_header);

/** fes_sm2_msg - a parsed SM2 command; `command` says which fields hold. */
typedef struct fes_sm2_msg {
    uint8_t number;
    fes_sm2_cmd command;
    int result;           /* the acks, InitAck; StimulationError's code */
    unsigned version;     /* Init */
    unsigned unknown;     /* UnknownCommand: the command byte it did not know */
    unsigned mode;        /* GetStimulationModeAck (result 0): 0 start, 1 initialized, 2 started */
    /* SinglePulse: channel 1-8 (byte 0 = channel 1), width [us], current [mA] */
    unsigned channel, width_us, current_ma;
    /* InitChannelListMode */
    unsigned lf_factor, active_mask, lf_mask, inter_code, main_code, cl_mode;
    /* StartChannelListMode: one block per active channel, lowest first */
    unsigned nblocks;
    struct {
        unsigned group, width_us, current_ma;
    } block[8];
} fes_sm2_msg;

/**
 * fes_sm2_parse - packet p as a message. Returns FES_OK; FES_ERANGE for a
 * command number the protocol does not have (m->command holds it; a device
 * answers UnknownCommand); FES_EPARSE for a known command with the wrong
 * number of data bytes or a field out of its range (a device answers -2).
 */
FES_API int fes_sm2_parse(const fes_sm2_packet *p, fes_sm2_msg *m);

/**
 * fes_sm2_build - message m as a packet. The pulse commands check the
 * device's hard limits (channel 1-8, width 20-500 us, current 0-130 mA,
 * 65 uC per phase) and return FES_ERANGE, building nothing, outside them;
 * other fields out of their byte range give FES_EINVAL.
 */
FES_API int fes_sm2_build(const fes_sm2_msg *m, fes_sm2_packet *p);

/* ======================= ScienceMode 4 (low level) ======================= */

#define FES_SM4_FRAME_MIN 12u
#define FES_SM4_FRAME_MAX 1200u /* the length field's limit, start and stop included */
#define FES_SM4_PAYLOAD_MAX 300u /* the largest low-level payload: an ack with 128 values */
#define FES_SM4_POINTS_MAX 16u
#define FES_SM4_NUMBER_MOD 64u

/** SM4 command numbers (smpt's Smpt_Cmd). */
typedef enum fes_sm4_cmd {
    FES_SM4_LL_INIT = 0,
    FES_SM4_LL_INIT_ACK = 1,
    FES_SM4_LL_CHANNEL_CONFIG = 2,
    FES_SM4_LL_CHANNEL_CONFIG_ACK = 3,
    FES_SM4_LL_STOP = 4,
    FES_SM4_LL_STOP_ACK = 5,
    FES_SM4_UNKNOWN_CMD = 67
} fes_sm4_cmd;

/* Smpt_Result codes of the acks. */
#define FES_SM4_OK 0
#define FES_SM4_ETRANSFER 1
#define FES_SM4_EPARAM 2
#define FES_SM4_EPROTOCOL 3
#define FES_SM4_ENOTINIT 7
#define FES_SM4_EHV 8
#define FES_SM4_EELECTRODE 10
#define FES_SM4_EINVALID 11
#define FES_SM4_ETIMEOUT 16
#define FES_SM4_EBUSY 21
#define FES_SM4_ELOWCURRENT 28

/** fes_sm4_result_name - name of a Smpt_Result code, never NULL. */
FES_API const char *fes_sm4_result_name(int result);
/** fes_sm4_cmd_name - name of a command number ("?" if none). */
FES_API const char *fes_sm4_cmd_name(unsigned cmd);

/** fes_sm4_packet - one SM4 frame's content, unstuffed. */
typedef struct fes_sm4_packet {
    uint8_t number;   /* 0-63 */
    uint16_t command; /* 10 bits */
    uint16_t len;     /* payload bytes, <= FES_SM4_PAYLOAD_MAX */
    uint8_t payload[FES_SM4_PAYLOAD_MAX];
} fes_sm4_packet;

/**
 * fes_sm4_encode - write packet p as one frame into out (cap bytes).
 * Returns the frame's length (> 0) or FES_EINVAL (number > 63, command
 * over 10 bits, payload too long, out too small).
 */
FES_API int fes_sm4_encode(const fes_sm4_packet *p, uint8_t *out, size_t cap);

/** fes_sm4_decoder - incremental frame decoder state. */
typedef struct fes_sm4_decoder {
    uint8_t raw[FES_SM4_FRAME_MAX];
    size_t n;
    int in_frame, escaped, garbage, too_long;
} fes_sm4_decoder;

/** fes_sm4_decoder_init - reset a decoder to "waiting for a start byte". */
FES_API void fes_sm4_decoder_init(fes_sm4_decoder *d);

/** fes_sm4_decoder_feed - as fes_sm2_decoder_feed, for SM4 frames. */
FES_API int fes_sm4_decoder_feed(fes_sm4_decoder *d, const uint8_t *in, size_t n, size_t *used,
                                 fes_sm4_packet *out, fes_sm_why *why, int *have_header);

/** fes_sm4_point - one point of a low-level pulse. */
typedef struct fes_sm4_point {
    unsigned time_us; /* 0-4095 (the device counts < 10 as 10) */
    unsigned q;       /* current code 2 * I[mA] + 300, 40-560 (+-130 mA) */
    unsigned mode;    /* interpolation, 0 = jump */
} fes_sm4_point;

/** fes_sm4_q - current code of I [mA] (a multiple of 0.5 mA, |I| <= 130). */
FES_API unsigned fes_sm4_q(double current_ma);
/** fes_sm4_q_ma - current [mA] of a code. */
FES_API double fes_sm4_q_ma(unsigned q);

/** fes_sm4_msg - a parsed SM4 low-level command. */
typedef struct fes_sm4_msg {
    uint8_t number;
    fes_sm4_cmd command;
    int result;             /* the acks */
    unsigned measurement;   /* Ll_Init bits 6-4; Ll_Channel_Config_Ack's type */
    unsigned high_voltage;  /* Ll_Init bits 3-1 */
    /* Ll_Channel_Config (and its ack: channel, connector) */
    unsigned enable, channel, connector, npoints;
    fes_sm4_point point[FES_SM4_POINTS_MAX];
    unsigned sampling_time; /* ack with a measurement */
} fes_sm4_msg;

/** fes_sm4_parse - as fes_sm2_parse (FES_ERANGE: unknown command). */
FES_API int fes_sm4_parse(const fes_sm4_packet *p, fes_sm4_msg *m);

/**
 * fes_sm4_build - message m as a packet. Ll_Channel_Config checks its
 * points against the device's hard limits (|I| <= 130 mA, T <= 4095 us, a
 * phase with a current at most 500 us and 65 uC, 1-16 points, channel 0-3,
 * connector 0-1): FES_ERANGE, nothing built, outside them.
 */
FES_API int fes_sm4_build(const fes_sm4_msg *m, fes_sm4_packet *p);

/* ---- checksums, exposed for the tests and for independent recorders ---- */
/** fes_sm_crc8 - CRC-8, polynomial 07, init 00 ("123456789" -> F4). */
FES_API uint8_t fes_sm_crc8(const uint8_t *b, size_t n);
/** fes_sm_crc16 - CRC-16/XMODEM ("123456789" -> 31C3). */
FES_API uint16_t fes_sm_crc16(const uint8_t *b, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* FES_SCIENCEMODE_H */
