/*
 * stimlink.h - the stimulator side of `fes run --stim` and of `fes plant
 * --stim-device`: the serial line (or pseudo-terminal) I/O around the
 * library's pure machines (fes/stim.h, fes/serial.h), on the monotonic
 * clock. docs/devices.md describes the exchange and the safety behaviour.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_STIMLINK_H
#define FES_CLI_STIMLINK_H

#include <pthread.h>
#include <stdint.h>

#include "fes/stim.h"

/* "sm2" / "sm4" -> proto; 0, or -1 with a message for cmd. */
int stim_proto_parse(const char *cmd, const char *opt, const char *word, fes_stim_proto *proto);

/* ---- fes run: the PC side ---- */

typedef struct stim_pc {
    fes_stim_proto proto;
    const char *path;
    int fd;
    fes_stim_driver drv;
    int64_t t0_ns; /* the driver's ms count from here */
} stim_pc;

/* "sm2:PATH" / "sm4:PATH" -> proto and path; 0, or -1 with a message. */
int stim_pc_parse(stim_pc *s, const char *cmd, const char *arg);

/* Open the line and wait (at most wait_s) for the handshake, serving the
 * line; a signal or a fault ends the wait. Returns 0 (ready), or the exit
 * code after one message (3: the device failed or never answered). */
int stim_pc_open(stim_pc *s, const char *cmd, unsigned channel, double i_max_ma, double wait_s);

/* The driver's clock [ms] now. */
double stim_pc_now_ms(const stim_pc *s);

/* Read what the line has, run the driver's timers, write what it holds.
 * A hang-up or an error on the line is the driver's fault "link lost". */
void stim_pc_service(stim_pc *s);

/* The latest instant [ns, monotonic] the next service is due. */
int64_t stim_pc_next_ns(const stim_pc *s);

/* End the link: the fault (status, reason) if not complete, else the
 * normal stop; serve the line until the stop is acknowledged (or its
 * 100 ms have passed). */
void stim_pc_end(stim_pc *s, int complete, const char *status, const char *reason);

void stim_pc_close(stim_pc *s);

/* ---- fes plant: the simulated device, on its own thread ---- */

#define STIM_DEV_QUEUE 256

typedef struct stim_dev {
    fes_stim_proto proto;
    const char *link;
    int master, keep;
    pthread_t th;
    int running;
    pthread_mutex_t mu; /* guards everything below */
    fes_stim_device dev;
    int64_t dev_t0_ns;   /* device time 0 */
    int64_t plant_t0_ns; /* plant time 0 (0: the session has not started) */
    fes_stim_fault_kind fault;
    double fault_ms; /* [plant ms] */
    int fault_armed;
    fes_stim_fired q[STIM_DEV_QUEUE]; /* fired pulses, in plant ms */
    size_t qn;
    uint64_t fired, fired_before_start, overflow;
    int stop, gone;
    char warn[256];
} stim_dev;

/* Open the pseudo-terminal at link and start the device's thread. 0, or
 * the exit code after one message. */
int stim_dev_start(stim_dev *d, const char *cmd, fes_stim_proto proto, const char *link,
                   fes_stim_fault_kind fault, double fault_ms);

/* The session started at t0_ns: plant time runs from there. */
void stim_dev_session_start(stim_dev *d, int64_t t0_ns);

/* Move the pulses fired so far (plant ms) into out; returns how many. */
size_t stim_dev_take(stim_dev *d, fes_stim_fired *out, size_t cap);

/* Stop the thread, close the pseudo-terminal, remove the link. */
void stim_dev_stop(stim_dev *d);

#endif
