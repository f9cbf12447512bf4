/*
 * view_queue.h - the bounded, lock-free, single-producer single-consumer
 * queue that carries the live view's events from the control loop (the
 * producer) to the view's own thread (the consumer). The producer never
 * blocks, never waits and never allocates: when the queue is full, the
 * event is dropped and counted. C11 atomics only; no library.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef FES_CLI_VIEW_QUEUE_H
#define FES_CLI_VIEW_QUEUE_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

/* What happened. */
enum { VIEW_EV_PULSE = 1, VIEW_EV_ZERO = 2, VIEW_EV_STATE = 3 };

/* Session states (view_state_name gives the page's names). */
typedef enum view_state {
    VIEW_WAITING = 0, /* "waiting": before the first pulse */
    VIEW_RUNNING,     /* "running" */
    VIEW_RESTING,     /* "resting": fes record between trains */
    VIEW_DONE,        /* "done": the whole session */
    VIEW_STOPPED,     /* "stopped": a signal or the view's Stop */
    VIEW_FAULT        /* "fault": the watchdog, a lost peer, a device ... */
} view_state;

const char *view_state_name(int state);

/* One event, a fixed-size value (copied into and out of the queue). For a
 * pulse or the zero command: k, t_ms [plant ms], force_n and ref_n [N] (NaN
 * when none), current_ma [mA], width_us [us] (NaN for none), age_ms [ms]
 * (the age of the sample the pulse used), late (1: sent after its hold).
 * For a state: state and reason. */
typedef struct view_event {
    int kind;
    int state;
    int late;
    size_t k;
    double t_ms, force_n, ref_n, current_ma, width_us, age_ms;
    char reason[160];
} view_event;

/* Capacity in events: a power of two. At 1 kHz it holds 4 s of pulses the
 * view's thread has not yet taken (it takes them every 10 ms). */
#define VIEW_QUEUE_CAP 4096u

typedef struct view_queue {
    _Alignas(64) atomic_size_t head; /* written by the producer only */
    _Alignas(64) atomic_size_t tail; /* written by the consumer only */
    _Alignas(64) atomic_size_t dropped; /* events the full queue refused */
    view_event slot[VIEW_QUEUE_CAP];
} view_queue;

/* Empty queue, no event dropped. */
void view_queue_init(view_queue *q);

/* Producer: copy *e in. 1 taken, 0 dropped (full; counted). Never blocks. */
int view_queue_push(view_queue *q, const view_event *e);

/* Consumer: copy the oldest event out into *e. 1 taken, 0 empty. */
int view_queue_pop(view_queue *q, view_event *e);

/* Events dropped so far (either side may ask). */
size_t view_queue_dropped(view_queue *q);

#endif
