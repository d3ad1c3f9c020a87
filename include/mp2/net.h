/* net.h — the MP-2's three networks, as the PE array calls them: the X-net (sim/xnet.c), the
 * global router (sim/router.c) and the reduction tree (sim/reduce.c).
 *
 * Each function is functionally exact over all PEs and returns the cycles the operation
 * occupies its network.  The PE array passes its register columns (one uint32_t per PE) and
 * the active mask (active[p] is 1 where PE p's E-bit is set).  Source and destination columns
 * may be the same register: every function reads all sources before writing. */
#ifndef MP2_NET_H
#define MP2_NET_H

#include <stdatomic.h>
#include <stddef.h>
#include <stdint.h>

#include "mp2/isa.h"
#include "mp2/machine.h"

/* Counters the networks add to, per instruction (the profile) and per run. */
typedef struct mp2_netstats {
    uint64_t xnet_cycles;       /* cycles spent in X-net transfers */
    uint64_t xnet_words;        /* words delivered over the X-net */
    uint64_t router_cycles;     /* cycles spent in router operations */
    uint64_t router_rounds;     /* router rounds (one connection per port per round) */
    uint64_t router_conflicts;  /* connections that lost arbitration and retried */
    uint64_t router_collisions; /* extra senders to one destination register (must be 0 for
                                   a permutation) */
    uint64_t router_words;      /* words delivered by the router */
    uint64_t reduce_cycles;     /* cycles in reductions, global OR and scans */
} mp2_netstats;

/* Scratch space the networks keep between calls (sized for one machine). */
typedef struct mp2_net mp2_net;
mp2_net *net_new(const mp2_machine *m);
void net_free(mp2_net *n);

/* Host threads the networks may use: run(ctx, fn, arg) calls fn(arg, t, nt) on the calling
 * thread (t = 0) and on the threads t = 1 .. nt-1 (nt = threads) that come in before it is
 * done, and returns when every one that came in has returned.  So fn shares its work out as
 * it goes (mp2_claim_range), any thread able to do all of it.  Without run (NULL, as net_new
 * leaves it) everything runs on the calling thread; the results are the same byte for
 * byte. */
typedef void mp2_task_fn(void *arg, unsigned t, unsigned nt);
void net_set_workers(mp2_net *n, void (*run)(void *ctx, mp2_task_fn *fn, void *arg), void *ctx,
                     unsigned threads);

/* Work in ranges end[0] .. end[nb] - 1, in nb blocks (block b: ranges end[b] .. end[b + 1] - 1,
 * claimed through cur[b], which starts at end[b]): the next range thread t takes, from its
 * own block (t mod nb) first, whose PEs its cache holds, then from what is left of the
 * others'; UINT32_MAX when none is left.  *k: the blocks thread t is done with (0 at first). */
static inline uint32_t mp2_claim_range(atomic_uint *cur, const uint32_t *end, uint32_t nb,
                                       unsigned t, uint32_t *k)
{
    for (; *k < nb; ++*k) {
        const uint32_t b = (uint32_t)((t + *k) % nb);
        const uint32_t r = atomic_fetch_add_explicit(&cur[b], 1, memory_order_relaxed);
        if (r < end[b + 1])
            return r;
    }
    return UINT32_MAX;
}

/* X-net distances a program may use (checked before a run): 0..65535 steps, wrapping round
 * the torus as often as they need; every step is paid (xnet.hop).  Negative distances are
 * errors: the opposite direction goes the other way. */
enum { MP2_XNET_MAX_DIST = 65535 };

/* The PE d steps from p in direction dir on the toroidal grid. */
uint32_t xnet_neighbor(const mp2_machine *m, uint32_t p, mp2_dir dir, uint32_t d);

/* X-net: for every active PE p, dst[p] = src[neighbor(p, dir, dist)] (pipe mode, or copy mode
 * if copy); senders need not be active.  Returns cycles. */
uint64_t xnet_get(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint8_t *active,
                  mp2_dir dir, uint32_t dist, int copy, mp2_netstats *st);

/* Router send: every active PE p writes val[p] into dstreg[dest[p]] (inactive destinations
 * receive).  Two senders to one destination: the lower-numbered sender wins, each loser counts
 * as a collision.  A destination >= pes is a fault: returns -1 and sets *bad_pe to the sender,
 * writing nothing.  Otherwise returns 0 and sets *cycles. */
int rtr_send(mp2_net *n, uint32_t *dstreg, const uint32_t *dest, const uint32_t *val,
             const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, mp2_netstats *st);

/* Router fetch: every active PE p sets dst[p] = srcreg[src[p]].  Same fault rule. */
int rtr_fetch(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint32_t *srcreg,
              const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, mp2_netstats *st);

/* Router store into PE memory: every active PE p writes the low `width` bytes of val[p] into
 * PE dest[p]'s memory at addr[p] + imm (inactive destinations receive).  The message carries
 * the address too (ceil(log2(PMEM bytes)) bits).  Collisions are per byte: every byte of a
 * destination PE's memory takes the value of the lowest-numbered sender that writes it, so of
 * two senders to one address or to overlapping unaligned words the lower one wins the shared
 * bytes, the higher one writes only the bytes nobody lower wrote, and each sender that lost
 * at least one byte counts one collision.  Faults, writing
 * nothing: *bad_kind 1 = destination PE out of range, 2 = address outside PE memory; *bad_pe
 * is the sender.  The destinations' high-water marks (pe->hw) are raised; the units the
 * stores write into are materialised first. */
struct mp2_pe;
int rtr_store(mp2_net *n, struct mp2_pe *pe, unsigned width,
              const uint32_t *dest, const uint32_t *addr, uint32_t imm, const uint32_t *val,
              const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, int *bad_kind,
              mp2_netstats *st);

/* Router load from PE memory: every active PE p sets dst[p] to the `width` bytes (zero-
 * extended) at addr[p] + imm in PE src[p]'s memory.  Same faults as rtr_store. */
int rtr_load(mp2_net *n, const struct mp2_pe *pe, unsigned width,
             uint32_t *dst, const uint32_t *src, const uint32_t *addr, uint32_t imm,
             const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, int *bad_kind,
             mp2_netstats *st);

/* The arbitration alone: the rounds of one request per active PE p to PE target[p] (every
 * target < pes), conflicts added to st (used where the array is split over processes). */
uint64_t rtr_rounds(mp2_net *n, const uint32_t *target, const uint8_t *active,
                    mp2_netstats *st);

/* Reductions over the active PEs to one ACU value (results for an empty set as in isa.def).
 * op is one of OP_gor, OP_radd, OP_raddf, OP_rmax, OP_rmaxf, OP_rmin, OP_rminf, OP_count,
 * OP_first.  Returns the value; *cycles gets the tree latency. */
uint32_t red_reduce(mp2_net *n, mp2_opcode op, const uint32_t *v, const uint8_t *active,
                    uint64_t *cycles, mp2_netstats *st);

/* A reduction's cycles (the tree latency), counted in st: red_reduce's cost without its
 * fold (when the value is known). */
uint64_t red_charge(mp2_net *n, mp2_netstats *st);

/* Inclusive prefix sum over active PEs in PE order, written in active PEs only. */
uint64_t red_scanadd(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint8_t *active,
                     mp2_netstats *st);

#endif
