/*
 * serial.c - termios lines and pseudo-terminals for the stimulator links
 * (fes/serial.h). The only module of the library that touches a terminal.
 *
 * SPDX-License-Identifier: MIT
 */
#define _GNU_SOURCE /* ptsname_r, cfmakeraw, B3000000 */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include "fes/serial.h"
#include "fes_internal.h"

void fes_serial_settings_of(fes_stim_proto proto, fes_serial_settings *s)
{
    if (proto == FES_STIM_SM4)
        *s = (fes_serial_settings){3000000u, 'N', 2u, 1};
    else
        *s = (fes_serial_settings){460800u, 'E', 1u, 0};
}

static speed_t speed_of(unsigned baud)
{
    switch (baud) {
    case 9600u: return B9600;
    case 19200u: return B19200;
    case 38400u: return B38400;
    case 57600u: return B57600;
    case 115200u: return B115200;
    case 230400u: return B230400;
    case 460800u: return B460800;
#ifdef B921600
    case 921600u: return B921600;
#endif
#ifdef B1000000
    case 1000000u: return B1000000;
#endif
#ifdef B2000000
    case 2000000u: return B2000000;
#endif
#ifdef B3000000
    case 3000000u: return B3000000;
#endif
    default: return B0;
    }
}

static void add_warning(char *warn, size_t n, const char *what)
{
    if (!warn || n == 0)
        return;
    size_t len = strlen(warn);
    snprintf(warn + len, n - len, "%s%s", len ? ", " : "the line did not keep: ", what);
}

/* Raw mode and the protocol's settings on fd; what did not stick is named
 * in warn. Returns FES_OK or FES_EIO with err. */
static int configure(int fd, const char *path, fes_serial_settings s, char *warn, size_t n,
                     fes_error *err)
{
    if (warn && n)
        warn[0] = '\0';
    struct termios t;
    if (tcgetattr(fd, &t) != 0)
        return fes_error_set(err, FES_EIO, path, 0, "not a serial line: %s", strerror(errno));
    cfmakeraw(&t);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
    t.c_cflag |= CS8 | CREAD | CLOCAL;
    if (s.parity == 'E')
        t.c_cflag |= PARENB;
    if (s.stop_bits == 2)
        t.c_cflag |= CSTOPB;
    if (s.rtscts)
        t.c_cflag |= CRTSCTS;
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    speed_t sp = speed_of(s.baud);
    if (sp == B0 || cfsetispeed(&t, sp) != 0 || cfsetospeed(&t, sp) != 0)
        add_warning(warn, n, "the baud rate (not supported here)");
    /* A pseudo-terminal has no parity: Linux drops PARENB the first time
     * and refuses it (EINVAL) once the line holds a setting without it. */
    struct termios want = t;
    if (tcsetattr(fd, TCSANOW, &t) != 0) {
        int e = errno;
        t.c_cflag &= ~(tcflag_t)(PARENB | CRTSCTS);
        if (e != EINVAL || tcsetattr(fd, TCSANOW, &t) != 0)
            return fes_error_set(err, FES_EIO, path, 0, "cannot set the line's settings: %s",
                                 strerror(e));
    }
    t = want;
    struct termios got;
    if (tcgetattr(fd, &got) != 0)
        return fes_error_set(err, FES_EIO, path, 0, "cannot read the line's settings: %s",
                             strerror(errno));
    char what[64];
    if (sp != B0 && (cfgetospeed(&got) != sp || cfgetispeed(&got) != sp)) {
        snprintf(what, sizeof what, "%u baud", s.baud);
        add_warning(warn, n, what);
    }
    if ((got.c_cflag & PARENB) != (t.c_cflag & PARENB))
        add_warning(warn, n, s.parity == 'E' ? "even parity" : "no parity");
    if ((got.c_cflag & CSTOPB) != (t.c_cflag & CSTOPB))
        add_warning(warn, n, s.stop_bits == 2 ? "2 stop bits" : "1 stop bit");
    if ((got.c_cflag & CRTSCTS) != (t.c_cflag & CRTSCTS))
        add_warning(warn, n, s.rtscts ? "RTS/CTS flow control" : "no flow control");
    if ((got.c_cflag & CSIZE) != CS8)
        add_warning(warn, n, "8 data bits");
    return FES_OK;
}

int fes_serial_check(const char *path, fes_error *err)
{
    struct stat st;
    if (stat(path, &st) != 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), path, 0, "cannot use the serial line: %s",
                             strerror(errno));
    if (!S_ISCHR(st.st_mode))
        return fes_error_set(err, FES_FAIL(FES_EINVAL), path, 0,
                             "not a serial line (not a character device)");
    if (access(path, R_OK | W_OK) != 0)
        return fes_error_set(err, FES_FAIL(FES_EINVAL), path, 0, "cannot use the serial line: %s",
                             strerror(errno));
    return FES_OK;
}

int fes_serial_baud_ok(unsigned baud)
{
    return speed_of(baud) != B0;
}

int fes_serial_open(const char *path, fes_stim_proto proto, int *fd, char *warn, size_t n,
                    fes_error *err)
{
    fes_serial_settings s;
    fes_serial_settings_of(proto, &s);
    return fes_serial_open_line(path, &s, fd, warn, n, err);
}

int fes_serial_open_line(const char *path, const fes_serial_settings *s, int *fd, char *warn,
                         size_t n, fes_error *err)
{
    *fd = -1;
    int f = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (f < 0)
        return fes_error_set(err, FES_EIO, path, 0, "cannot open the serial line: %s",
                             strerror(errno));
    if (!isatty(f)) {
        close(f);
        return fes_error_set(err, FES_EIO, path, 0, "not a serial line (not a terminal)");
    }
    int rc = configure(f, path, *s, warn, n, err);
    if (rc < 0) {
        close(f);
        return rc;
    }
    /* Bytes from before this session (an Init long answered) are stale. */
    (void)tcflush(f, TCIOFLUSH);
    *fd = f;
    return FES_OK;
}

int fes_serial_pty_open(const char *link_path, fes_stim_proto proto, int *master, int *keep,
                        char *warn, size_t n, fes_error *err)
{
    fes_serial_settings s;
    fes_serial_settings_of(proto, &s);
    return fes_serial_pty_open_line(link_path, &s, master, keep, warn, n, err);
}

int fes_serial_pty_open_line(const char *link_path, const fes_serial_settings *s, int *master,
                             int *keep, char *warn, size_t n, fes_error *err)
{
    *master = *keep = -1;
    struct stat st;
    /* Another plant's live link, or one it left: never taken over. */
    if (lstat(link_path, &st) == 0)
        return fes_error_set(err, FES_FAIL(FES_EIO), link_path, 0,
                             S_ISLNK(st.st_mode)
                                 ? "exists (another simulated device's link, or a stale one: "
                                   "remove it if no fes plant uses it): not replaced"
                                 : "exists and is not a symbolic link: not replaced");
    int m = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (m < 0)
        return fes_error_set(err, FES_EIO, link_path, 0, "cannot open a pseudo-terminal: %s",
                             strerror(errno));
    char name[128];
    int k = -1;
    if (grantpt(m) != 0 || unlockpt(m) != 0 || ptsname_r(m, name, sizeof name) != 0 ||
        (k = open(name, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC)) < 0) {
        int e = errno;
        close(m);
        return fes_error_set(err, FES_EIO, link_path, 0, "cannot set up the pseudo-terminal: %s",
                             strerror(e));
    }
    int rc = configure(k, name, *s, warn, n, err);
    if (rc == FES_OK && fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK) != 0)
        rc = fes_error_set(err, FES_EIO, name, 0, "cannot make the pseudo-terminal non-blocking");
    if (rc == FES_OK && symlink(name, link_path) != 0)
        rc = fes_error_set(err, FES_EIO, link_path, 0, "cannot link %s there: %s", name,
                           strerror(errno));
    if (rc < 0) {
        close(k);
        close(m);
        return rc;
    }
    *master = m;
    *keep = k;
    return FES_OK;
}

void fes_serial_pty_close(const char *link_path, int master, int keep)
{
    if (link_path && master >= 0) {
        /* only our own link: the terminal of this master */
        char name[128], to[128];
        ssize_t n = readlink(link_path, to, sizeof to - 1);
        if (n > 0 && ptsname_r(master, name, sizeof name) == 0) {
            to[n] = '\0';
            if (strcmp(to, name) == 0)
                (void)unlink(link_path);
        }
    }
    if (keep >= 0)
        close(keep);
    if (master >= 0)
        close(master);
}
