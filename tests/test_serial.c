/*
 * test_serial.c - the serial transport over a real pseudo-terminal pair:
 * the simulated device's end linked at a path, the PC's end opened through
 * that path with the protocol's settings (a pty keeps no parity: warned,
 * not refused), a whole session of driver and device through the kernel's
 * tty layer on both protocols, and the hang-up the PC reads when the
 * device's end goes (an unplugged stimulator).
 *
 * Time is a fake clock that advances only once the bytes written have
 * arrived, so no wall-time threshold decides the outcome.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fes/serial.h"
#include "fes/stim.h"
#include "test_util.h"

static char dir[64];
static char link_path[128];

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "/tmp/fes-serial-XXXXXX");
    assert_non_null(mkdtemp(dir));
    snprintf(link_path, sizeof link_path, "%s/stim", dir);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    unlink(link_path);
    rmdir(dir);
    return 0;
}

/* Write all of b to fd, then read exactly n bytes from the other end into
 * got (waiting for the tty layer up to 5 s). */
static void transfer(int from, int to, const uint8_t *b, size_t n, uint8_t *got)
{
    size_t w = 0, r = 0;
    while (w < n) {
        ssize_t k = write(from, b + w, n - w);
        if (k < 0 && errno == EAGAIN) {
            struct pollfd p = {from, POLLOUT, 0};
            poll(&p, 1, 100);
            continue;
        }
        assert_true(k > 0);
        w += (size_t)k;
    }
    while (r < n) {
        struct pollfd p = {to, POLLIN, 0};
        int pr = poll(&p, 1, 5000);
        if (pr <= 0)
            fail_msg("bytes did not arrive through the pty (%zu of %zu)", r, n);
        ssize_t k = read(to, got + r, n - r);
        if (k < 0 && errno == EAGAIN)
            continue;
        assert_true(k > 0);
        r += (size_t)k;
    }
}

static void session_over_pty(fes_stim_proto proto)
{
    int master, keep, pc;
    char warn[256];
    fes_error err;
    if (fes_serial_pty_open(link_path, proto, &master, &keep, warn, sizeof warn, &err) != FES_OK)
        fail_msg("pty: %s: %s", err.source, err.msg);
    if (fes_serial_open(link_path, proto, &pc, warn, sizeof warn, &err) != FES_OK)
        fail_msg("open: %s: %s", err.source, err.msg);
    if (proto == FES_STIM_SM2)
        print_message("sm2 over a pty: '%s'\n", warn); /* parity, as a rule */
    static fes_stim_driver drv;
    static fes_stim_device dev;
    assert_int_equal(fes_stim_driver_init(&drv, proto, 2, NULL, 0, &err), FES_OK);
    assert_int_equal(fes_stim_device_init(&dev, proto, 0), FES_OK);
    uint8_t got[FES_STIM_OUT_MAX];
    size_t fired = 0, sent = 0;
    double t = 0;
    for (; t < 1500; t += 1) {
        fes_stim_device_poll(&dev, t);
        fes_stim_driver_poll(&drv, t);
        if (drv.state == FES_STIM_READY && t >= 300 && (long)t % 30 == 0) {
            assert_int_equal(fes_stim_driver_pulse(&drv, t, t, 12.5 + (double)sent, 200, NULL,
                                                   &err),
                             FES_OK);
            sent++;
        }
        if (t == 1400)
            fes_stim_driver_finish(&drv, t);
        const uint8_t *b;
        size_t n = fes_stim_driver_output(&drv, &b);
        if (n) {
            transfer(pc, master, b, n, got);
            fes_stim_driver_consume(&drv, n);
            fes_stim_device_rx(&dev, t, got, n);
        }
        n = fes_stim_device_output(&dev, &b);
        if (n) {
            transfer(master, pc, b, n, got);
            fes_stim_device_consume(&dev, n);
            fes_stim_driver_rx(&drv, t, got, n);
        }
        fes_stim_fired f[8];
        size_t k;
        while ((k = fes_stim_device_take_fired(&dev, f, 8)) > 0) {
            for (size_t i = 0; i < k; i++) {
                assert_int_equal(f[i].channel, 2);
                assert_int_equal(f[i].width_us, 200);
            }
            fired += k;
        }
    }
    assert_string_equal(drv.status, "ok");
    assert_true(fes_stim_driver_done(&drv, t));
    assert_true(drv.stop_acked);
    assert_true(sent > 30);
    assert_int_equal(fired, sent);
    /* The device's end goes: the PC reads a hang-up (0 or EIO), not silence. */
    fes_serial_pty_close(link_path, master, keep);
    struct pollfd p = {pc, POLLIN, 0};
    assert_true(poll(&p, 1, 5000) == 1);
    assert_true(p.revents & (POLLHUP | POLLERR | POLLIN));
    uint8_t c;
    ssize_t r = read(pc, &c, 1);
    assert_true(r == 0 || (r < 0 && errno == EIO));
    close(pc);
    assert_int_equal(access(link_path, F_OK), -1);
}

static void sm2_over_pty(void **state)
{
    (void)state;
    session_over_pty(FES_STIM_SM2);
}

static void sm4_over_pty(void **state)
{
    (void)state;
    session_over_pty(FES_STIM_SM4);
}

static void refusals(void **state)
{
    (void)state;
    int fd, m, k;
    fes_error err;
    assert_int_equal(fes_serial_open("/nonexistent/tty", FES_STIM_SM2, &fd, NULL, 0, &err), FES_EIO);
    assert_non_null(strstr(err.source, "/nonexistent/tty"));
    assert_int_equal(fes_serial_open("/dev/null", FES_STIM_SM2, &fd, NULL, 0, &err), FES_EIO);
    assert_non_null(strstr(err.msg, "not a serial line"));
    /* a regular file at the link's path is not replaced */
    FILE *f = fopen(link_path, "w");
    assert_non_null(f);
    fclose(f);
    assert_int_equal(fes_serial_pty_open(link_path, FES_STIM_SM4, &m, &k, NULL, 0, &err), FES_EIO);
    unlink(link_path);
    /* nor a stale link, nor another device's live one: both stay as they are */
    assert_int_equal(symlink("/nonexistent/pts", link_path), 0);
    assert_int_equal(fes_serial_pty_open(link_path, FES_STIM_SM2, &m, &k, NULL, 0, &err), FES_EIO);
    assert_non_null(strstr(err.msg, "exists"));
    char to[64];
    ssize_t n = readlink(link_path, to, sizeof to - 1);
    assert_true(n > 0);
    to[n] = '\0';
    assert_string_equal(to, "/nonexistent/pts");
    unlink(link_path);
    assert_int_equal(fes_serial_pty_open(link_path, FES_STIM_SM2, &m, &k, NULL, 0, &err), FES_OK);
    int m2, k2;
    assert_int_equal(fes_serial_pty_open(link_path, FES_STIM_SM2, &m2, &k2, NULL, 0, &err),
                     FES_EIO);
    /* closing removes only its own link: one put there since stays */
    unlink(link_path);
    assert_int_equal(symlink("/nonexistent/other", link_path), 0);
    fes_serial_pty_close(link_path, m, k);
    n = readlink(link_path, to, sizeof to - 1);
    assert_true(n > 0);
    unlink(link_path);
    /* the check before a session: a character device this process may use */
    assert_int_equal(fes_serial_check("/dev/null", &err), FES_OK);
    assert_int_equal(fes_serial_check("/nonexistent/tty", &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "No such file"));
    assert_int_equal(fes_serial_check("/", &err), FES_EINVAL);
    assert_non_null(strstr(err.msg, "not a character device"));
    fes_serial_settings s;
    fes_serial_settings_of(FES_STIM_SM4, &s);
    assert_int_equal(s.baud, 3000000);
    assert_int_equal(s.stop_bits, 2);
    assert_true(s.rtscts && s.parity == 'N');
    fes_serial_settings_of(FES_STIM_SM2, &s);
    assert_int_equal(s.baud, 460800);
    assert_true(!s.rtscts && s.parity == 'E' && s.stop_bits == 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(sm2_over_pty, setup, teardown),
        cmocka_unit_test_setup_teardown(sm4_over_pty, setup, teardown),
        cmocka_unit_test_setup_teardown(refusals, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
