/*
 * fes/serial.h - the serial transport of the stimulator links (POSIX
 * termios), kept apart from the numeric modules: opening a stimulator's
 * line with its protocol's settings, and the pseudo-terminal a simulated
 * stimulator listens on.
 *
 * Settings (docs/devices.md): ScienceMode 2, 460800 baud, 8 data bits, even
 * parity, 1 stop bit, no flow control; ScienceMode 4, 3000000 baud, 8 data
 * bits, no parity, 2 stop bits, RTS/CTS. Every line is raw (no echo, no
 * line editing, no translation) and non-blocking. A setting the line does
 * not keep (a pseudo-terminal has no parity and no baud rate) is reported
 * in a warning, not refused: the caller prints it.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_SERIAL_H
#define FES_SERIAL_H

#include <stddef.h>

#include "fes/base.h"
#include "fes/stim.h"

#ifdef __cplusplus
extern "C" {
#endif

/** fes_serial_settings - a protocol's line settings. */
typedef struct fes_serial_settings {
    unsigned baud;      /* [bit/s] */
    char parity;        /* 'N' none, 'E' even */
    unsigned stop_bits; /* 1 or 2 */
    int rtscts;         /* hardware flow control */
} fes_serial_settings;

/** fes_serial_settings_of - the settings proto's devices use. */
FES_API void fes_serial_settings_of(fes_stim_proto proto, fes_serial_settings *s);

/**
 * fes_serial_check - is path a serial line this process may open (it
 * exists, is a character device, readable and writable)? Checked without
 * opening it (opening a line can reset a device). FES_OK, or FES_EINVAL with
 * err naming the path and the reason, so a command refuses before any
 * session opens.
 */
FES_API int fes_serial_check(const char *path, fes_error *err);

/**
 * fes_serial_open - open the serial line at path for proto: raw,
 * non-blocking, the protocol's settings, stale input and output flushed.
 * *fd gets the descriptor. warn (n bytes, may be NULL) gets "" or one line
 * naming the settings the line did not keep. FES_EIO with err (naming the
 * path and errno's text) when it cannot be opened or is not a terminal.
 */
FES_API int fes_serial_open(const char *path, fes_stim_proto proto, int *fd, char *warn,
                            size_t n, fes_error *err);

/**
 * fes_serial_open_line - fes_serial_open with the settings s (a force
 * sensor's line: s->baud, 8 data bits, s->parity, s->stop_bits).
 */
FES_API int fes_serial_open_line(const char *path, const fes_serial_settings *s, int *fd,
                                 char *warn, size_t n, fes_error *err);

/** fes_serial_baud_ok - 1 if this system can set baud [bit/s] (9600 to
 *  460800, and the higher rates it has), else 0. */
FES_API int fes_serial_baud_ok(unsigned baud);

/**
 * fes_serial_pty_open - a pseudo-terminal for a simulated device: *master
 * is the device's end (non-blocking); the terminal end, which the PC
 * opens, gets proto's settings and is linked at link_path (a symlink). A
 * link_path that exists, whatever it is (another plant's live link, a
 * stale one, a file), is refused with FES_EIO naming it: nothing there is
 * replaced or removed.
 * *keep is a descriptor of the terminal end held open so the device's end
 * never reads a hang-up between two PC sessions; close it with the master.
 */
FES_API int fes_serial_pty_open(const char *link_path, fes_stim_proto proto, int *master,
                                int *keep, char *warn, size_t n, fes_error *err);

/** fes_serial_pty_open_line - fes_serial_pty_open with the settings s. */
FES_API int fes_serial_pty_open_line(const char *link_path, const fes_serial_settings *s,
                                     int *master, int *keep, char *warn, size_t n,
                                     fes_error *err);

/**
 * fes_serial_pty_close - close both descriptors (-1: none) and remove the
 * symlink link_path (NULL: keep it) if it still points at this master's
 * terminal (a link made by someone else since stays). A PC that has the
 * line open then reads a hang-up, as from an unplugged device.
 */
FES_API void fes_serial_pty_close(const char *link_path, int master, int keep);

#ifdef __cplusplus
}
#endif

#endif /* FES_SERIAL_H */
