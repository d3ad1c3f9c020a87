/* event.c — binary min-heap of events keyed by (time, seq).  Push and pop are O(log n); the
 * simulator keeps only a handful of events queued (one per agent), so the heap stays tiny. */
#include "mp2/event.h"

#include <stdlib.h>

#include "mp2/util.h"

static int earlier(const mp2_event *a, const mp2_event *b)
{
    return a->time < b->time || (a->time == b->time && a->seq < b->seq);
}

void ev_init(mp2_evq *q)
{
    q->heap = NULL;
    q->n = q->cap = 0;
    q->next_seq = 0;
    q->now = 0;
    q->pushed = 0;
}

void ev_free(mp2_evq *q)
{
    free(q->heap);
    ev_init(q);
}

uint64_t ev_push(mp2_evq *q, uint64_t time, uint32_t kind, uint32_t arg)
{
    MP2_ASSERT(time >= q->now);
    if (q->n == q->cap) {
        q->cap = q->cap ? q->cap * 2 : 16;
        q->heap = mp2_realloc(q->heap, q->cap * sizeof *q->heap);
    }
    mp2_event e = {time, q->next_seq++, kind, arg};
    size_t i = q->n++;
    while (i > 0) {
        size_t parent = (i - 1) / 2;
        if (!earlier(&e, &q->heap[parent]))
            break;
        q->heap[i] = q->heap[parent];
        i = parent;
    }
    q->heap[i] = e;
    q->pushed++;
    return e.seq;
}

int ev_pop(mp2_evq *q, mp2_event *out)
{
    if (q->n == 0)
        return -1;
    *out = q->heap[0];
    q->now = out->time;
    mp2_event last = q->heap[--q->n];
    size_t i = 0;
    for (;;) {
        size_t c = 2 * i + 1;
        if (c >= q->n)
            break;
        if (c + 1 < q->n && earlier(&q->heap[c + 1], &q->heap[c]))
            c++;
        if (!earlier(&q->heap[c], &last))
            break;
        q->heap[i] = q->heap[c];
        i = c;
    }
    if (q->n > 0)
        q->heap[i] = last;
    return 0;
}

const mp2_event *ev_peek(const mp2_evq *q) { return q->n ? &q->heap[0] : NULL; }
