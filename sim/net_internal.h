/* net_internal.h — the networks' shared scratch state (private to xnet.c, router.c and
 * reduce.c).  Sized once per machine so no network operation allocates. */
#ifndef MP2_NET_INTERNAL_H
#define MP2_NET_INTERNAL_H

#include <stdatomic.h>
#include <string.h>

#include "mp2/net.h"

struct mp2_net {
    const mp2_machine *m;
    uint32_t *tmp;        /* snapshot of a source column */
    uint32_t *tmp2;       /* second column (router destinations) */
    uint32_t *mark;       /* router: epoch at which a destination was last written */
    uint32_t epoch;
    uint32_t *queue;      /* router: pending requests grouped by source port */
    uint32_t *qhead;      /* per source port: first index into queue */
    uint32_t *port_busy;  /* router: round in which a destination port was last claimed */
    uint32_t *port;       /* router port (cluster) of every PE, computed once */
    struct rtr_hslot *hslot; /* router stores: open-addressing set of (PE, aligned word)
                                written, one slot in one place (a look-up is one cache miss) */
    uint32_t hsize;       /* slots, a power of two >= 4 pes (a message touches <= 2 words) */
    uint32_t hepoch;
    struct rtr_arb *arb;  /* router arbitration scratch (router.c), made on first use */
    float *fbuf;          /* reductions: f32 tree */
    uint8_t *fhave;
    mp2_zblock zb;        /* the arrays above, but hslot and arb */
    /* host threads (net_set_workers): the router's data movement runs on them */
    void (*run)(void *ctx, mp2_task_fn *fn, void *arg);
    void *run_ctx;
    unsigned threads;
};

/* A slot of the router stores' set: in use this operation when tag == hepoch. */
struct rtr_hslot {
    uint32_t tag;
    uint32_t pe, word;
    uint32_t bytes;       /* the bytes of that word written so far (4-bit mask) */
};

void rtr_free_scratch(mp2_net *n);

/* An operation on the host threads works in ranges of PEs: PE t is in range t >> shift,
 * 2^shift PEs each (the last may have fewer); one range without threads, else up to
 * NET_RANGES_PER_THREAD per thread.  *R: how many. */
enum { NET_RANGES_MAX = 64, NET_RANGES_PER_THREAD = 8 };
static inline uint32_t net_job_shift(const mp2_net *n, uint32_t *R)
{
    const uint64_t pes = n->m->pes, per = (uint64_t)n->threads * NET_RANGES_PER_THREAD;
    const uint64_t want = n->threads <= 1 ? 1 : per < NET_RANGES_MAX ? per : NET_RANGES_MAX;
    uint32_t shift = 0;
    while (shift < 31 && (pes + (1ull << shift) - 1) >> shift > want)
        shift++;
    *R = (uint32_t)((pes + (1ull << shift) - 1) >> shift);
    return shift;
}

/* The first PE of range r of 2^shift PEs each (r = R: pes). */
static inline uint32_t net_range_lo(uint32_t pes, uint32_t shift, uint32_t r)
{
    const uint64_t lo = (uint64_t)r << shift;
    return (uint32_t)(lo < pes ? lo : pes);
}

/* The R ranges in blocks, one a thread (threads of them, at most R): block b is ranges
 * end[b] .. end[b + 1] - 1, claimed through cur[b] (mp2_claim_range), first by thread b,
 * which runs those PEs in the engine's passes and whose cache holds their registers and
 * memory.  Returns the number of blocks. */
static inline uint32_t net_blocks(uint32_t R, unsigned threads, uint32_t *end, atomic_uint *cur)
{
    const uint32_t nb = threads < R ? threads : R;
    for (uint32_t b = 0; b <= nb; b++)
        end[b] = (uint32_t)((uint64_t)R * b / nb);
    for (uint32_t b = 0; b < nb; b++)
        atomic_init(&cur[b], end[b]);
    return nb;
}

/* Cycles to move one 32-bit word over a link of the given width. */
static inline uint32_t word_clocks(uint32_t bits_per_clock)
{
    uint32_t b = bits_per_clock ? bits_per_clock : 1;
    return (32 + b - 1) / b;
}

/* Bits a router round carries for a PE-memory operation: a store its 32-bit word and the
 * address, ceil(log2(pmem_bytes)) bits; a load the address out and its width bytes back (8
 * data bits for rldx8).  mp2sim's router and mp2sim-mpi's both charge these. */
static inline uint32_t rtr_addr_bits(uint32_t pmem_bytes)
{
    uint32_t k = 0;
    while (k < 32 && (1ull << k) < pmem_bytes)
        k++;
    return k;
}

static inline uint32_t rtr_store_bits(uint32_t pmem_bytes)
{
    return 32 + rtr_addr_bits(pmem_bytes);
}

static inline uint32_t rtr_load_bits(unsigned width, uint32_t pmem_bytes)
{
    return 8 * width + rtr_addr_bits(pmem_bytes);
}

/* Cycles of one X-net transfer of dist steps (pipe mode, or copy mode if copy). */
static inline uint64_t xnet_transfer_cycles(const mp2_machine *m, uint32_t dist, int copy)
{
    uint64_t w = word_clocks(m->xnet_bits_per_clock);
    return copy ? m->cost[CLASS_XCOPY] + (uint64_t)dist * (m->xnet_setup + w)
                : m->cost[CLASS_XPIPE] + m->xnet_setup + w + (uint64_t)m->xnet_hop * dist;
}

/* The reductions' f32 values as the words registers hold, and back. */
static inline float net_as_f(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline uint32_t net_as_u(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* The reductions' pairwise f32 tree over positions [0, n) of (have, value) leaves, in place:
 * levels combine neighbours 2k and 2k+1; the sum is b[0] if h[0]. */
static inline void net_f32_tree(float *b, uint8_t *h, uint32_t n)
{
    for (uint32_t len = n; len > 1; len = (len + 1) / 2)
        for (uint32_t k = 0; 2 * k < len; k++) {
            uint32_t i = 2 * k, j = 2 * k + 1;
            if (j < len && h[j]) {
                b[k] = h[i] ? b[i] + b[j] : b[j];
                h[k] = 1;
            } else {
                b[k] = b[i];
                h[k] = h[i];
            }
        }
}

/* Levels of a binary tree over v leaves: ceil(log2 v). */
static inline uint32_t net_log2_ceil(uint32_t v)
{
    uint32_t l = 0;
    while ((1u << l) < v && l < 31)
        l++;
    return l;
}

#endif
