/*
 * view_queue.c - the view's single-producer single-consumer ring
 * (cli/view_queue.h). The producer owns head, the consumer tail; each
 * reads the other's with acquire and publishes its own with release, so a
 * slot is written before the consumer can see it and read before the
 * producer can reuse it. Counters run freely (size_t wraps, the difference
 * stays right); the slot is the counter modulo the capacity.
 *
 * SPDX-License-Identifier: MIT
 */
#include "view_queue.h"

#include <string.h>

const char *view_state_name(int state)
{
    static const char *const names[] = {"waiting", "running", "resting",
                                        "done",    "stopped", "fault"};
    return state >= 0 && (size_t)state < sizeof names / sizeof names[0] ? names[state] : "?";
}

void view_queue_init(view_queue *q)
{
    atomic_init(&q->head, 0);
    atomic_init(&q->tail, 0);
    atomic_init(&q->dropped, 0);
}

int view_queue_push(view_queue *q, const view_event *e)
{
    size_t head = atomic_load_explicit(&q->head, memory_order_relaxed);
    size_t tail = atomic_load_explicit(&q->tail, memory_order_acquire);
    if (head - tail >= VIEW_QUEUE_CAP) {
        atomic_fetch_add_explicit(&q->dropped, 1, memory_order_relaxed);
        return 0;
    }
    q->slot[head & (VIEW_QUEUE_CAP - 1)] = *e;
    atomic_store_explicit(&q->head, head + 1, memory_order_release);
    return 1;
}

int view_queue_pop(view_queue *q, view_event *e)
{
    size_t tail = atomic_load_explicit(&q->tail, memory_order_relaxed);
    size_t head = atomic_load_explicit(&q->head, memory_order_acquire);
    if (tail == head)
        return 0;
    *e = q->slot[tail & (VIEW_QUEUE_CAP - 1)];
    atomic_store_explicit(&q->tail, tail + 1, memory_order_release);
    return 1;
}

size_t view_queue_dropped(view_queue *q)
{
    return atomic_load_explicit(&q->dropped, memory_order_relaxed);
}
