/* event.h — the discrete-event core: a binary min-heap of events ordered by (time, seq).
 * seq is assigned at push time from a per-queue counter, so events with equal timestamps come
 * out in the order they were scheduled, identically on every run.  Time is in clock cycles. */
#ifndef MP2_EVENT_H
#define MP2_EVENT_H

#include <stddef.h>
#include <stdint.h>

/* One scheduled event.  kind and arg are the scheduler's own: the queue never reads them. */
typedef struct mp2_event {
    uint64_t time;   /* when it fires, in cycles */
    uint64_t seq;    /* tie-break: push order */
    uint32_t kind;   /* what happens (the caller's enum) */
    uint32_t arg;    /* a small payload for the handler */
} mp2_event;

typedef struct mp2_evq {
    mp2_event *heap;  /* heap[0] is the earliest; children of i are 2i+1, 2i+2 */
    size_t n;         /* events queued */
    size_t cap;       /* allocated slots */
    uint64_t next_seq;/* seq of the next push */
    uint64_t now;     /* time of the last popped event (never decreases) */
    uint64_t pushed;  /* events pushed over the queue's life (statistics) */
} mp2_evq;

void ev_init(mp2_evq *q);
void ev_free(mp2_evq *q);
/* Schedule an event.  time must not be earlier than q->now (asserted: the past cannot be
 * changed).  Returns its seq. */
uint64_t ev_push(mp2_evq *q, uint64_t time, uint32_t kind, uint32_t arg);
/* Remove the earliest event into *out and advance q->now; 0, or -1 if the queue is empty. */
int ev_pop(mp2_evq *q, mp2_event *out);
/* The earliest event without removing it, or NULL. */
const mp2_event *ev_peek(const mp2_evq *q);
static inline size_t ev_size(const mp2_evq *q) { return q->n; }

#endif
