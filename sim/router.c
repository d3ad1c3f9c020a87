/* router.c — the global router: a three-stage circuit-switched network with one port per
 * cluster of PEs (4x4 on the MP-2: 1024 ports at 16K PEs).
 *
 * Model, per operation: every active PE has one request (send a word to PE dest, or fetch a
 * word from PE src).  Requests queue at their cluster's port in PE order.  A destination port
 * accepts at most one connection per round.  In each round the source ports, in port order
 * (deterministic arbitration: the lower-numbered port wins a contested destination), each
 * open one connection: the oldest pending request whose destination port is still free.  A
 * port whose oldest request is blocked counts a conflict; blocked requests retry in a later
 * round.  A permutation therefore takes at least (PEs per cluster) rounds, and close to that
 * when destinations spread evenly over the ports.  A round costs router.setup (opening the
 * circuit through the stages) plus ceil(32 / router.bits_per_clock) clocks of data.  The
 * operation costs cost.rsend (or cost.rfetch) plus rounds x that.
 * The middle stage is not modelled separately (router.middle = 0): only port conflicts. */
#include <string.h>

#include "mp2/util.h"
#include "net_internal.h"

/* Route one request per active PE to the port holding target[p]; returns the rounds. */
static uint64_t route_rounds(mp2_net *n, const uint32_t *target, const uint8_t *active,
                             mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t nports = m->pes / (m->cluster_x * m->cluster_y);
    /* Bucket the requests by source port in PE order (counting sort); a request is kept as
     * its destination port, which is all arbitration needs. */
    memset(n->qlen, 0, nports * sizeof *n->qlen);
    for (uint32_t p = 0; p < m->pes; p++)
        if (active[p])
            n->qlen[n->port[p]]++;
    uint32_t pending = 0;
    for (uint32_t q = 0; q < nports; q++) {
        n->qhead[q] = pending;
        pending += n->qlen[q];
        n->qlen[q] = 0;
    }
    for (uint32_t p = 0; p < m->pes; p++)
        if (active[p]) {
            uint32_t q = n->port[p];
            n->queue[n->qhead[q] + n->qlen[q]++] = n->port[target[p]];
        }
    /* The source ports that still have requests, in port order. */
    uint32_t *live = n->tmp2, nlive = 0;
    for (uint32_t q = 0; q < nports; q++)
        if (n->qlen[q])
            live[nlive++] = q;
    memset(n->port_busy, 0, nports * sizeof *n->port_busy);
    uint64_t rounds = 0;
    while (pending > 0) {
        rounds++;
        uint32_t tag = (uint32_t)rounds, kept = 0;
        for (uint32_t i = 0; i < nlive; i++) {
            uint32_t q = live[i], len = n->qlen[q];
            uint32_t *req = n->queue + n->qhead[q];
            /* The port connects its oldest request whose destination port is still free in
             * this round; if the oldest one is blocked, that is a conflict. */
            uint32_t k = 0;
            while (k < len && n->port_busy[req[k]] == tag)
                k++;
            if (k > 0 && st)
                st->router_conflicts++;
            if (k < len) {
                n->port_busy[req[k]] = tag;
                memmove(req + k, req + k + 1, (len - k - 1) * sizeof *req);
                n->qlen[q] = --len;
                pending--;
            }
            if (len)
                live[kept++] = q;
        }
        nlive = kept;
    }
    return rounds;
}

/* Cycles of an operation: cost.<class> + rounds x (setup + clocks for the message bits). */
static uint64_t charge_bits(mp2_net *n, mp2_class cls, uint64_t rounds, uint32_t words,
                            uint32_t bits, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t b = m->router_bits_per_clock ? m->router_bits_per_clock : 1;
    uint64_t cycles = m->cost[cls] + rounds * (m->router_setup + (bits + b - 1) / b);
    if (st) {
        st->router_cycles += cycles;
        st->router_rounds += rounds;
        st->router_words += words;
    }
    return cycles;
}

static uint64_t charge(mp2_net *n, mp2_class cls, uint64_t rounds, uint32_t words,
                       mp2_netstats *st)
{
    return charge_bits(n, cls, rounds, words, 32, st);
}

static int check_targets(const mp2_net *n, const uint32_t *t, const uint8_t *active,
                         uint32_t *bad_pe)
{
    for (uint32_t p = 0; p < n->m->pes; p++)
        if (active[p] && t[p] >= n->m->pes) {
            *bad_pe = p;
            return -1;
        }
    return 0;
}

/* Check the target PEs of a register send or fetch and snapshot the two source columns into
 * tmp (targets) and tmp2 (values): the destination column may be either of them. */
static int prepare(mp2_net *n, const uint32_t *target, const uint32_t *values,
                   const uint8_t *active, uint32_t *bad_pe)
{
    if (check_targets(n, target, active, bad_pe) != 0)
        return -1;
    memcpy(n->tmp, target, (size_t)n->m->pes * sizeof *target);
    memcpy(n->tmp2, values, (size_t)n->m->pes * sizeof *values);
    return 0;
}

int rtr_send(mp2_net *n, uint32_t *dstreg, const uint32_t *dest, const uint32_t *val,
             const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    if (prepare(n, dest, val, active, bad_pe) != 0)
        return -1;
    if (++n->epoch == 0) {
        memset(n->mark, 0, (size_t)m->pes * sizeof *n->mark);
        n->epoch = 1;
    }
    uint32_t words = 0;
    for (uint32_t p = 0; p < m->pes; p++) {
        if (!active[p])
            continue;
        uint32_t t = n->tmp[p];
        words++;
        if (n->mark[t] == n->epoch) {
            if (st)
                st->router_collisions++;
            continue; /* the lower-numbered sender already won */
        }
        n->mark[t] = n->epoch;
        dstreg[t] = n->tmp2[p];
    }
    uint64_t rounds = route_rounds(n, n->tmp, active, st);
    *cycles = charge(n, CLASS_RSEND, rounds, words, st);
    return 0;
}

int rtr_fetch(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint32_t *srcreg,
              const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    if (prepare(n, src, srcreg, active, bad_pe) != 0)
        return -1;
    uint32_t words = 0;
    for (uint32_t p = 0; p < m->pes; p++)
        if (active[p]) {
            dst[p] = n->tmp2[n->tmp[p]];
            words++;
        }
    uint64_t rounds = route_rounds(n, n->tmp, active, st);
    *cycles = charge(n, CLASS_RFETCH, rounds, words, st);
    return 0;
}

/* Bits of a PE memory address: ceil(log2(pmem_bytes)). */
static uint32_t addr_bits(uint32_t pmem_bytes)
{
    uint32_t k = 0;
    while (k < 32 && (1ull << k) < pmem_bytes)
        k++;
    return k;
}

/* Check every active request: target PE in range and [addr + imm, + width) inside memory. */
static int check_mem(const mp2_net *n, uint32_t pmem_bytes, unsigned width, const uint32_t *t,
                     const uint32_t *addr, uint32_t imm, const uint8_t *active,
                     uint32_t *bad_pe, int *bad_kind)
{
    for (uint32_t p = 0; p < n->m->pes; p++) {
        if (!active[p])
            continue;
        if (t[p] >= n->m->pes) {
            *bad_pe = p;
            *bad_kind = 1;
            return -1;
        }
        if ((uint64_t)(uint32_t)(addr[p] + imm) + width > pmem_bytes) {
            *bad_pe = p;
            *bad_kind = 2;
            return -1;
        }
    }
    return 0;
}

/* Insert (pe, address) into this operation's set; returns 1 if it was already there. */
static int seen_before(mp2_net *n, uint32_t pe, uint32_t a)
{
    uint64_t key = (uint64_t)pe << 32 | a;
    uint32_t h = (uint32_t)((key * 0x9E3779B97F4A7C15ull) >> 40) & (n->hsize - 1);
    while (n->htag[h] == n->hepoch) {
        if (n->hkey[h] == key)
            return 1;
        h = (h + 1) & (n->hsize - 1);
    }
    n->htag[h] = n->hepoch;
    n->hkey[h] = key;
    return 0;
}

int rtr_store(mp2_net *n, uint8_t *pmem, uint32_t pmem_bytes, size_t stride, uint32_t *hw, unsigned width,
              const uint32_t *dest, const uint32_t *addr, uint32_t imm, const uint32_t *val,
              const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, int *bad_kind,
              mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    if (check_mem(n, pmem_bytes, width, dest, addr, imm, active, bad_pe, bad_kind) != 0)
        return -1;
    if (++n->hepoch == 0) {
        memset(n->htag, 0, n->hsize * sizeof *n->htag);
        n->hepoch = 1;
    }
    /* The columns may alias each other: read each sender's three values before any write;
     * the writes go to memory, never to the register columns, so reading as we go is safe. */
    uint32_t words = 0;
    for (uint32_t p = 0; p < m->pes; p++) {
        if (!active[p])
            continue;
        uint32_t t = dest[p], a = addr[p] + imm, v = val[p];
        words++;
        if (seen_before(n, t, a)) {
            if (st)
                st->router_collisions++;
            continue;
        }
        memcpy(pmem + (size_t)t * stride + a, &v, width);
        if (hw && hw[t] < a + width)
            hw[t] = a + width;
    }
    uint64_t rounds = route_rounds(n, dest, active, st);
    *cycles = charge_bits(n, CLASS_RSEND, rounds, words, 32 + addr_bits(pmem_bytes), st);
    return 0;
}

int rtr_load(mp2_net *n, const uint8_t *pmem, uint32_t pmem_bytes, size_t stride,
             unsigned width,
             uint32_t *dst, const uint32_t *src, const uint32_t *addr, uint32_t imm,
             const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, int *bad_kind,
             mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    if (check_mem(n, pmem_bytes, width, src, addr, imm, active, bad_pe, bad_kind) != 0)
        return -1;
    /* dst may alias src or addr: snapshot the targets and addresses first. */
    memcpy(n->tmp, src, (size_t)m->pes * sizeof *src);
    memcpy(n->tmp2, addr, (size_t)m->pes * sizeof *addr);
    uint32_t words = 0;
    for (uint32_t p = 0; p < m->pes; p++) {
        if (!active[p])
            continue;
        uint32_t v = 0;
        memcpy(&v, pmem + (size_t)n->tmp[p] * stride + n->tmp2[p] + imm, width);
        dst[p] = v;
        words++;
    }
    uint64_t rounds = route_rounds(n, n->tmp, active, st);
    /* the request carries the address out, the data comes back on the same circuit */
    *cycles = charge_bits(n, CLASS_RFETCH, rounds, words, 32 + addr_bits(pmem_bytes), st);
    return 0;
}
