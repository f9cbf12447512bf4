/*
 * fes/stim.h - driving a ScienceMode stimulator pulse by pulse: the hard
 * limits every pulse passes before a byte is encoded, the PC side's state
 * machine (handshake, one command per pulse, acknowledgements, keep-alive,
 * the stop on any doubt) and the device side's, which `fes plant` uses as
 * a simulated stimulator. docs/devices.md describes the exchange.
 *
 * Both machines are pure: the caller passes the time (ms, any monotonic
 * clock), hands in the bytes it read and takes out the bytes to write; no
 * I/O, no allocation, nothing blocks. The caller's loop is
 *
 *     read what arrived          -> fes_stim_driver_rx
 *     timers                     -> fes_stim_driver_poll (by fes_stim_driver_next_ms)
 *     a pulse is due             -> fes_stim_driver_pulse
 *     write fes_stim_driver_output's bytes, then fes_stim_driver_consume
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_STIM_H
#define FES_STIM_H

#include <stddef.h>
#include <stdint.h>

#include "fes/base.h"
#include "fes/sciencemode.h"

#ifdef __cplusplus
extern "C" {
#endif

/** fes_stim_proto - which protocol a stimulator speaks. */
typedef enum fes_stim_proto { FES_STIM_SM2 = 2, FES_STIM_SM4 = 4 } fes_stim_proto;

/* Protocol timing (wall time). */
#define FES_STIM_ACK_MS 100.0        /* an acknowledgement is due within this [ms] */
#define FES_STIM_WATCHDOG_MS 1200.0  /* the device stops after this long without a frame [ms] */
#define FES_STIM_KEEPALIVE_MS 400.0  /* the driver sends a keep-alive after this long idle [ms] */
#define FES_STIM_INIT_MS 500.0       /* an SM2 device repeats Init this often [ms] */
#define FES_STIM_OUT_MAX 2048u       /* bytes a machine can hold for the caller to write */
#define FES_STIM_PENDING_MAX 16u     /* commands awaiting their acknowledgement */

/** fes_stim_limits - hard limits below the controller (fes_stim_limits_default). */
typedef struct fes_stim_limits {
    double current_max_ma; /* [mA] default 130, at most 130 */
    double width_min_us;   /* [us] per phase, default 20, at least 20 */
    double width_max_us;   /* [us] per phase, default 500, at most 500 */
    double charge_max_uc;  /* [uC] per phase, default 65, at most 65 */
    double period_min_ms;  /* [ms] between two pulses of one channel, default 8, at least 8 */
} fes_stim_limits;

/** fes_stim_limits_default - the defaults above. */
FES_API void fes_stim_limits_default(fes_stim_limits *lim);

/**
 * fes_stim_limits_validate - FES_OK if every limit is finite and inside
 * the devices' own (a configuration cannot loosen them); else FES_EINVAL
 * with the limit named in err.
 */
FES_API int fes_stim_limits_validate(const fes_stim_limits *lim, fes_error *err);

/** fes_stim_step_ma - the device's current step [mA]: SM2 1, SM4 0.5. */
FES_API double fes_stim_step_ma(fes_stim_proto proto);

/** fes_stim_pulse - a pulse that passed fes_stim_check, on the device's steps. */
typedef struct fes_stim_pulse {
    unsigned channel;  /* 1-8 */
    unsigned width_us; /* [us] per phase, whole */
    double current_ma; /* [mA] a multiple of the device's step */
} fes_stim_pulse;

/**
 * fes_stim_check - the one path from a controller's numbers to a pulse:
 * current_ma [mA] (>= 0, <= the limit; NaN, inf and negative refused) goes
 * to the nearest device step not above the limit, width_us [us] to whole
 * us within the width limits, the charge per phase within its limit, the
 * channel 1-8, and t_ms [ms] at least period_min_ms after prev_t_ms (NaN:
 * no previous pulse on this channel). FES_OK and *out filled, or FES_ERANGE
 * (FES_EINVAL for a bad proto or limits) with the value named in err and
 * *out untouched.
 */
FES_API int fes_stim_check(const fes_stim_limits *lim, fes_stim_proto proto, unsigned channel,
                           double current_ma, double width_us, double t_ms, double prev_t_ms,
                           fes_stim_pulse *out, fes_error *err);

/**
 * fes_stim_encode_pulse - the pulse command of a checked pulse as one
 * frame: SM2 SinglePulse, SM4 Ll_Channel_Config (W, +I), (100 us, 0),
 * (W, -I). number is the packet number (SM4: 0-63). Returns the frame's
 * length, or a negative status (nothing written) when p is outside the
 * hard limits or cap is short.
 */
FES_API int fes_stim_encode_pulse(fes_stim_proto proto, unsigned number, const fes_stim_pulse *p,
                                  uint8_t *out, size_t cap);

/** fes_stim_bytes - bytes a machine holds for the caller to write. */
typedef struct fes_stim_bytes {
    uint8_t b[FES_STIM_OUT_MAX];
    size_t n;
} fes_stim_bytes;

/* ------------------------- PC side ------------------------- */

/** fes_stim_state - the driver's states. */
typedef enum fes_stim_state {
    FES_STIM_HANDSHAKE = 0, /* waiting for the connection (no pulse yet) */
    FES_STIM_READY = 1,     /* pulses go out */
    FES_STIM_STOPPING = 2,  /* the caller ended the session: the stop is out */
    FES_STIM_FAULT = 3      /* a fault: no further current, the stop is out */
} fes_stim_state;

/** fes_stim_driver - PC side of one stimulator link (fes_stim_driver_init). */
typedef struct fes_stim_driver {
    fes_stim_proto proto;
    unsigned channel;
    fes_stim_limits lim;
    fes_stim_state state;
    unsigned next_number;   /* the packet number of the next command */
    double last_tx_ms;      /* when the last frame to the device was queued */
    double prev_pulse_ms;   /* plant time of the last pulse (NaN: none) */
    double stop_ms;         /* when the stop went out (NaN: not yet) */
    int stop_acked;
    struct {
        uint8_t number, command;
        double sent_ms;
    } pending[FES_STIM_PENDING_MAX];
    size_t npending;
    fes_sm2_decoder d2;
    fes_sm4_decoder d4;
    fes_stim_bytes out;
    unsigned device_version;  /* SM2 Init's version */
    uint64_t frames_out;      /* frames queued */
    uint64_t pulses_out;      /* pulse commands queued */
    char status[96];          /* "ok", or the device's code and name, or what failed */
    char reason[256];         /* the fault in one line ("" while none) */
} fes_stim_driver;

/**
 * fes_stim_driver_init - a driver for channel (1-8) under lim (NULL: the
 * defaults). SM4 queues Ll_Init at once; SM2 waits for the device's Init.
 * FES_EINVAL with err for a bad proto, channel or limits.
 */
FES_API int fes_stim_driver_init(fes_stim_driver *d, fes_stim_proto proto, unsigned channel,
                                 const fes_stim_limits *lim, double now_ms, fes_error *err);

/**
 * fes_stim_driver_rx - bytes from the device at now_ms. Answers the
 * handshake, matches acknowledgements; a StimulationError, a result other
 * than 0, a garbled or unexpected frame or UnknownCommand is a fault
 * (after the handshake; before it, noise on a line just opened is
 * skipped). Returns FES_OK, or FES_ESTATE once the driver is in fault.
 */
FES_API int fes_stim_driver_rx(fes_stim_driver *d, double now_ms, const uint8_t *in, size_t n);

/**
 * fes_stim_driver_poll - timers at now_ms: a missing acknowledgement
 * (FES_STIM_ACK_MS) is a fault; after FES_STIM_KEEPALIVE_MS without a frame
 * a keep-alive goes out (SM2 Watchdog, SM4 Ll_Channel_Config without
 * pulse). Returns as fes_stim_driver_rx.
 */
FES_API int fes_stim_driver_poll(fes_stim_driver *d, double now_ms);

/** fes_stim_driver_next_ms - the latest time the next poll is due [ms]. */
FES_API double fes_stim_driver_next_ms(const fes_stim_driver *d);

/**
 * fes_stim_driver_pulse - queue the pulse at plant time t_ms [ms] with
 * current_ma [mA] and width_us [us per phase], through fes_stim_check.
 * *sent (may be NULL) gets what goes out. FES_ESTATE before the handshake
 * or after a stop or fault; a pulse outside the limits is refused with
 * FES_ERANGE and is itself a fault (the controller should never ask).
 */
FES_API int fes_stim_driver_pulse(fes_stim_driver *d, double now_ms, double t_ms,
                                  double current_ma, double width_us, fes_stim_pulse *sent,
                                  fes_error *err);

/**
 * fes_stim_driver_fault - a fault seen by the caller (signal, force
 * watchdog, link lost): status is the short word for the log ("link lost"),
 * reason the line for the user. No further pulse; any queued pulse bytes
 * are dropped and the stop goes out. Ignored if already in fault.
 */
FES_API void fes_stim_driver_fault(fes_stim_driver *d, double now_ms, const char *status,
                                   const char *reason);

/** fes_stim_driver_finish - the normal end: queue the stop (no-op after a fault). */
FES_API void fes_stim_driver_finish(fes_stim_driver *d, double now_ms);

/**
 * fes_stim_driver_done - 1 once the stop is out and acknowledged, or
 * FES_STIM_ACK_MS passed without its acknowledgement (nothing more can be
 * done); else 0.
 */
FES_API int fes_stim_driver_done(const fes_stim_driver *d, double now_ms);

/** fes_stim_driver_output - the bytes to write now (*bytes; count returned). */
FES_API size_t fes_stim_driver_output(const fes_stim_driver *d, const uint8_t **bytes);
/** fes_stim_driver_consume - n bytes of the output were written. */
FES_API void fes_stim_driver_consume(fes_stim_driver *d, size_t n);

/* ------------------------- device side (simulator) ------------------------- */

/** fes_stim_fault_kind - faults the simulated device can inject. */
typedef enum fes_stim_fault_kind {
    FES_STIM_FAULT_NONE = 0,
    FES_STIM_FAULT_ELECTRODE = 1, /* SM2 StimulationError -2; SM4 next pulse answered 10 */
    FES_STIM_FAULT_EMERGENCY = 2, /* SM2 StimulationError -1 */
    FES_STIM_FAULT_MODULE = 3,    /* SM2 StimulationError -3 */
    FES_STIM_FAULT_GARBLE = 4,    /* one byte of the next frame it sends is flipped */
    FES_STIM_FAULT_SILENT = 5,    /* from then on it acknowledges nothing */
    FES_STIM_FAULT_UNPLUG = 6     /* the link goes away (the caller closes it) */
} fes_stim_fault_kind;

/** fes_stim_fault_parse - "electrode", "emergency", "module", "garble",
 *  "silent", "unplug" -> kind; FES_EINVAL for another word. */
FES_API int fes_stim_fault_parse(const char *word, fes_stim_fault_kind *kind);
/** fes_stim_fault_name - the word of a kind. */
FES_API const char *fes_stim_fault_name(fes_stim_fault_kind kind);

/** fes_stim_fired - a pulse the simulated device fired. */
typedef struct fes_stim_fired {
    double t_ms;       /* [ms] device time it fired */
    unsigned channel;  /* 1-8 */
    double current_ma; /* [mA] */
    unsigned width_us; /* [us] per phase */
} fes_stim_fired;

#define FES_STIM_FIRED_MAX 64u

/** fes_stim_device - device side of one link (fes_stim_device_init). */
typedef struct fes_stim_device {
    fes_stim_proto proto;
    int connected;        /* handshake done, watchdog running */
    int halted;           /* after an injected stimulation fault: nothing fires */
    unsigned mode;        /* SM2: 0 start, 1 initialized, 2 started */
    unsigned active_mask; /* SM2 channel list */
    uint8_t own_number;   /* SM2: the device's own packet counter */
    uint8_t init_number;  /* SM2: the number of the last Init */
    double last_init_ms, last_rx_ms;
    fes_stim_fault_kind fault;
    double fault_ms;
    int fault_fired, garble_next, silent, unplugged;
    fes_sm2_decoder d2;
    fes_sm4_decoder d4;
    fes_stim_bytes out;
    fes_stim_fired fired[FES_STIM_FIRED_MAX];
    size_t nfired;
    uint64_t fired_total, refused, frames_in, watchdog_expiries;
    uint64_t stops; /* the PC's stop commands answered */
} fes_stim_device;

/** fes_stim_device_init - a device at now_ms, waiting for its PC. */
FES_API int fes_stim_device_init(fes_stim_device *v, fes_stim_proto proto, double now_ms);

/**
 * fes_stim_device_inject - at device time at_ms [ms] the fault kind
 * happens. FES_EINVAL for a kind the protocol does not have (SM4 has no
 * emergency or module error).
 */
FES_API int fes_stim_device_inject(fes_stim_device *v, fes_stim_fault_kind kind, double at_ms);

/** fes_stim_device_rx - bytes from the PC at now_ms; answers them. */
FES_API void fes_stim_device_rx(fes_stim_device *v, double now_ms, const uint8_t *in, size_t n);
/** fes_stim_device_poll - timers: Init repetition, watchdog, injected faults. */
FES_API void fes_stim_device_poll(fes_stim_device *v, double now_ms);

/** fes_stim_device_take_fired - move up to cap fired pulses to out (oldest
 *  first); returns how many. */
FES_API size_t fes_stim_device_take_fired(fes_stim_device *v, fes_stim_fired *out, size_t cap);

/** fes_stim_device_output / _consume - as for the driver. */
FES_API size_t fes_stim_device_output(const fes_stim_device *v, const uint8_t **bytes);
FES_API void fes_stim_device_consume(fes_stim_device *v, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* FES_STIM_H */
