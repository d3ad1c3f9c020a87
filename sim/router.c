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
 * circuit through the stages) plus ceil(bits / router.bits_per_clock) clocks of data, bits =
 * 32 for a register send or fetch; a PE-memory store carries its 32-bit word and the
 * address, a PE-memory load the address out and its bytes back (8 x width: rldx8 moves 8 data
 * bits, not 32; rtr_store_bits and rtr_load_bits, net_internal.h).  The operation costs
 * cost.rsend (or cost.rfetch) plus rounds x that.
 * The middle stage is not modelled separately (router.middle = 0): only port conflicts. */
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/pe.h"
#include "mp2/util.h"
#include "net_internal.h"

/* Arbitration scratch, allocated on the first router operation and sized for the machine.
 * A request is kept as its destination port; requests_of(q) are q's in PE order.
 * Per destination port d, the distinct source ports with pending requests to d, in port
 * order, are entries [dstart[d], dstart[d+1]) with a pending count each; dead entries are
 * skipped through a "next alive entry" forest (path halving). */
enum { RTR_PATTERNS = 8 };
enum { RTR_WORDS = 4 }; /* arbitration by ports: up to 64 x RTR_WORDS rounds */
enum { RTR_RANGES_MAX = NET_RANGES_MAX }; /* a PE-memory operation's ranges (net_job_shift) */

/* A source port with pending requests in the arbitration's first part: the pending ones
 * (bit i its i-th request), the port, its first request's index in the queue. */
struct rtr_live {
    uint64_t pm;
    uint32_t q, h;
};

struct rtr_arb {
    uint32_t *qcur, *qend;      /* per source port: oldest pending request, end of its queue */
    uint32_t *rentry;           /* per request: its (destination, source) entry */
    uint32_t *dstart, *dcur;    /* per destination port: first entry; entry of its heap key */
    uint32_t *lastq;            /* build: the source port last counted for a destination */
    uint32_t *esrc, *ecnt, *enxt; /* per entry: source port, pending requests, next alive */
    uint32_t *dlist;            /* destination ports that still have pending requests */
    uint64_t *heap;             /* (source port << 32 | destination port), min first */
    uint32_t *cand;             /* the free destinations of the port being served */
    uint32_t *tcnt;             /* store: per target PE, its senders (all 0 between plans) */
    uint32_t *tstart;           /* store: per target PE, where its senders are in byt */
    uint32_t *byt;              /* store: the senders by target, PE order within one */
    uint32_t *slist;            /* store: the active senders, ascending */
    uint32_t *mlist;            /* store: the targets with more than one sender */
    uint32_t *order;            /* store: the senders by destination range (PE order within one) */
    uint8_t *won;               /* store: per sender, the bytes of its range it wins (bit b:
                                   byte b): 0xf, but for the nw senders in wlist */
    uint32_t *wlist, nw;
    /* The plan of the last store (order, won, its ranges, its collisions): a store with the
     * same E-bits, target and address columns as that one (the second of two values sent to
     * the same places, at another offset) has the same plan, as what a sender wins depends
     * only on the addresses' distances.  The columns are kept to compare with. */
    uint32_t *pdest, *paddr;    /* the target and address columns the plan was made for */
    uint8_t *pact;              /* and the E-bits */
    int pvalid;
    unsigned pwidth;
    uint32_t pimm, pR, pshift, pns; /* its offset, ranges (of 2^pshift PEs), senders */
    uint32_t pamin, pamax;      /* its lowest and highest address */
    uint64_t pcoll;             /* its collisions */
    uint32_t pseg[RTR_RANGES_MAX + 1];
    struct rtr_live *lv;        /* first part: the source ports with pending requests */
    uint64_t *pmask;            /* per source port: its pending requests, bit i the i-th */
    uint8_t *taken;             /* first part: per destination port, claimed this round */
    uint64_t *claimed;          /* by ports: per destination port, the rounds it is claimed in
                                   (W words of 64 rounds) */
    uint32_t words;             /* by ports: the words of rounds to try first (1, 2 or 4;
                                   more: the last pattern went round by round) */
    /* The last routing's pattern and result: the rounds depend only on which source PE
     * sends to which destination port, so a repeated pattern (two values sent along the same
     * targets under the same E-bits) is not arbitrated again. */
    uint32_t *mkey;             /* per PE: the destination port, or UINT32_MAX when inactive */
    uint64_t mrounds, mconflicts;
    int mvalid;
    /* The last RTR_PATTERNS patterns arbitrated, whatever came between: a pattern often comes
     * back a few operations later (the trilinear corners of one sample that lie in the same
     * blocks as another's, the same stage of the next step). */
    struct rtr_pattern {
        uint32_t *key;          /* a copy of mkey (NULL: slot unused) */
        uint64_t hash, rounds, conflicts;
    } pat[RTR_PATTERNS];
    uint32_t pnext;             /* the slot the next new pattern replaces */
    uint32_t *keys;             /* room for their keys, RTR_PATTERNS x PEs */
    mp2_zblock zb;              /* every array above */
};

void rtr_free_scratch(mp2_net *n)
{
    struct rtr_arb *a = n->arb;
    if (!a)
        return;
    mp2_zblock_free(&a->zb);
    free(a);
    n->arb = NULL;
}

/* The arrays of a, zeros (mp2_zblock_take: counted first, then handed out). */
static void arb_layout(struct rtr_arb *a, uint32_t pes, uint32_t nports)
{
    mp2_zblock *z = &a->zb;
#define TAKE(f, count) (a->f = mp2_zblock_take(z, (count), sizeof *a->f))
    TAKE(qcur, nports);
    TAKE(qend, nports);
    TAKE(rentry, pes);
    TAKE(dstart, (size_t)nports + 1);
    TAKE(dcur, nports);
    TAKE(lastq, nports);
    TAKE(esrc, pes);
    TAKE(ecnt, pes);
    TAKE(enxt, (size_t)pes + 1);
    TAKE(dlist, nports);
    TAKE(heap, nports);
    TAKE(cand, nports);
    TAKE(tcnt, pes);
    TAKE(tstart, pes);
    TAKE(byt, pes);
    TAKE(slist, pes);
    TAKE(mlist, pes);
    TAKE(order, pes);
    TAKE(won, pes);
    TAKE(wlist, pes);
    TAKE(pdest, pes);
    TAKE(paddr, pes);
    TAKE(pact, pes);
    TAKE(lv, nports);
    TAKE(pmask, nports);
    TAKE(taken, nports);
    TAKE(claimed, (size_t)nports * RTR_WORDS);
    TAKE(mkey, pes);
    TAKE(keys, (size_t)RTR_PATTERNS * pes);
#undef TAKE
}

static struct rtr_arb *arb_get(mp2_net *n, uint32_t nports)
{
    if (n->arb)
        return n->arb;
    uint32_t pes = n->m->pes;
    struct rtr_arb *a = mp2_calloc(1, sizeof *a);
    arb_layout(a, pes, nports); /* counted */
    mp2_zblock_alloc(&a->zb);
    arb_layout(a, pes, nports);
    memset(a->won, 0xf, pes);
    a->words = 1;
    n->arb = a;
    return a;
}

/* First alive entry at or after i (the sentinel, the entry count, is always alive). */
static uint32_t alive_from(uint32_t *nxt, uint32_t i)
{
    while (nxt[i] != i) {
        nxt[i] = nxt[nxt[i]];
        i = nxt[i];
    }
    return i;
}

static void heap_push(uint64_t *h, uint32_t *len, uint64_t key)
{
    uint32_t i = (*len)++;
    while (i > 0) {
        uint32_t up = (i - 1) / 2;
        if (h[up] <= key)
            break;
        h[i] = h[up];
        i = up;
    }
    h[i] = key;
}

static uint64_t heap_pop(uint64_t *h, uint32_t *len)
{
    uint64_t top = h[0], last = h[--*len];
    uint32_t i = 0, n = *len;
    for (;;) {
        uint32_t c = 2 * i + 1;
        if (c >= n)
            break;
        if (c + 1 < n && h[c + 1] < h[c])
            c++;
        if (last <= h[c])
            break;
        h[i] = h[c];
        i = c;
    }
    if (n)
        h[i] = last;
    return top;
}

/* The source ports of the arbitration: a port is a cluster of cx x cy PEs (the clusters tile
 * the grid of gx PEs a row), ports numbered row-major, pxr of them a row. */
typedef struct port_grid {
    uint32_t nports, gx, cx, cy, pxr;
} port_grid;

static port_grid grid_of(const mp2_machine *m)
{
    const uint32_t cx = m->cluster_x, cy = m->cluster_y;
    return (port_grid){m->pes / (cx * cy), m->nxproc, cx, cy, m->nxproc / cx};
}

/* The first PE of port q (its PEs: cy rows of cx from there, gx apart). */
static uint32_t port_pe0(const port_grid *g, uint32_t q)
{
    return (q / g->pxr) * g->cy * g->gx + (q % g->pxr) * g->cx;
}

/* Route one request per PE whose key[p] (its destination port) is not UINT32_MAX; returns
 * the rounds.
 *
 * The arbitration is the sequential one of the model (source ports in port order each open
 * their oldest request whose destination port is still free in this round), computed without
 * visiting the ports that are blocked: a port is served in a round exactly when one of its
 * destinations is still free when its turn comes, and every free destination's next
 * requester (the lowest source port after the current one with a request to it) sits in a
 * heap.  Every port left unserved had its oldest request blocked, so a round's conflicts are
 * the live ports less the served ones whose oldest request went through.  Work per round is
 * O(C log P) per connection made (C = PEs per cluster), so an operation costs
 * O(messages * C * log) whatever the pattern (all-to-one included), with the same rounds and
 * conflicts as visiting every port in every round. */
static uint64_t arbitrate(mp2_net *n, const uint32_t *key, mp2_netstats *st)
{
    const port_grid g = grid_of(n->m);
    const uint32_t csize = g.cx * g.cy, nports = g.nports, gx = g.gx, cx = g.cx, cy = g.cy;
    struct rtr_arb *a = arb_get(n, nports);
    const uint32_t NONE = UINT32_MAX;
    /* The requests by source port, each port's in PE order. */
    uint32_t pending = 0;
    for (uint32_t q = 0; q < nports; q++) {
        const uint32_t p0 = port_pe0(&g, q);
        n->qhead[q] = a->qcur[q] = pending;
        for (uint32_t dy = 0; dy < cy; dy++)
            for (uint32_t dx = 0; dx < cx; dx++) {
                const uint32_t k = key[p0 + dy * gx + dx];
                n->queue[pending] = k; /* kept unless inactive (pending < PEs seen) */
                pending += k != NONE;
            }
        a->qend[q] = pending;
    }
    if (pending == 0)
        return 0;
    /* While most live ports connect in a round, visit them in port order directly: each
     * opens its oldest pending request whose destination port is still free (a round costs
     * the live ports plus the pending requests looked at: a port's pending ones are the set
     * bits of a mask, which a port of at most 64 PEs has room for).  Once few of them get
     * through (a contended pattern), the rest is arbitrated through the heap below, which
     * visits only the ports that are served; so is everything when a port has more PEs. */
    uint64_t rounds = 0;
    uint32_t nl = 0;
    uint64_t *pm = a->pmask;
    struct rtr_live *lv = a->lv;
    for (uint32_t q = 0; q < nports; q++)
        if (a->qcur[q] < a->qend[q]) {
            const uint32_t len = a->qend[q] - a->qcur[q];
            lv[nl++] = (struct rtr_live){len >= 64 ? ~0ull : (1ull << len) - 1, q, a->qcur[q]};
        }
    uint8_t *taken = a->taken;
    while (csize <= 64 && pending > 0) {
        rounds++;
        uint32_t heads_ok = 0, made = 0, kept = 0;
        memset(taken, 0, nports);
        for (uint32_t k = 0; k < nl; k++) {
            struct rtr_live l = lv[k];
            const uint32_t *qq = n->queue + l.h;
            uint32_t i = (uint32_t)__builtin_ctzll(l.pm), d = qq[i];
            if (__builtin_expect(!taken[d], 1)) {
                /* the oldest pending request goes through: the common case */
                taken[d] = 1;
                heads_ok++;
                made++;
                l.pm &= l.pm - 1;
            } else {
                /* the oldest is blocked: the next pending one whose port is free */
                for (uint64_t b = l.pm & (l.pm - 1); b; b &= b - 1) {
                    i = (uint32_t)__builtin_ctzll(b);
                    d = qq[i];
                    if (!taken[d]) {
                        taken[d] = 1;
                        made++;
                        l.pm &= ~(1ull << i);
                        break;
                    }
                }
            }
            if (l.pm)
                lv[kept++] = l;
            else
                pm[l.q] = 0;
        }
        pending -= made;
        if (st)
            st->router_conflicts += nl - heads_ok;
        nl = kept;
        if ((uint64_t)made * 8 < nl)
            break;
    }
    for (uint32_t k = 0; k < nl; k++)
        pm[lv[k].q] = lv[k].pm;
    if (pending == 0)
        return rounds;
    /* the heap's rounds mark a claimed destination port with the round's number */
    memset(n->port_busy, 0, nports * sizeof *n->port_busy);
    /* The heap's view of the queues: requests made are NONE, qcur the oldest pending. */
    uint32_t nlive = nl;
    if (csize <= 64)
        for (uint32_t q = 0; q < nports; q++) {
            const uint32_t h = n->qhead[q], len = a->qend[q] - h;
            for (uint32_t i = 0; i < len; i++)
                if (!(pm[q] >> i & 1))
                    n->queue[h + i] = NONE;
            a->qcur[q] = len && pm[q] ? h + (uint32_t)__builtin_ctzll(pm[q]) : a->qend[q];
        }
    /* Entries: the distinct pending (destination, source) port pairs, grouped by destination,
     * sources ascending.  Count them per destination, then place them. */
    memset(a->dstart, 0, ((size_t)nports + 1) * sizeof *a->dstart);
    for (uint32_t d = 0; d < nports; d++)
        a->lastq[d] = NONE;
    for (uint32_t q = 0; q < nports; q++)
        for (uint32_t i = a->qcur[q]; i < a->qend[q]; i++) {
            uint32_t d = n->queue[i];
            if (d != NONE && a->lastq[d] != q) {
                a->lastq[d] = q;
                a->dstart[d + 1]++;
            }
        }
    uint32_t ndl = 0;
    for (uint32_t d = 0; d < nports; d++) {
        if (a->dstart[d + 1])
            a->dlist[ndl++] = d;
        a->dstart[d + 1] += a->dstart[d];
        a->dcur[d] = a->dstart[d]; /* fill cursor */
        a->lastq[d] = NONE;
    }
    uint32_t nent = a->dstart[nports];
    for (uint32_t q = 0; q < nports; q++)
        for (uint32_t i = a->qcur[q]; i < a->qend[q]; i++) {
            uint32_t d = n->queue[i];
            if (d == NONE)
                continue;
            if (a->lastq[d] != q) {
                a->lastq[d] = q;
                a->esrc[a->dcur[d]] = q;
                a->ecnt[a->dcur[d]] = 0;
                a->dcur[d]++;
            }
            uint32_t e = a->dcur[d] - 1;
            a->ecnt[e]++;
            a->rentry[i] = e;
        }
    for (uint32_t e = 0; e <= nent; e++)
        a->enxt[e] = e;
    while (pending > 0) {
        rounds++;
        uint32_t tag = (uint32_t)rounds, hlen = 0, heads_ok = 0, emptied = 0;
        /* Every destination with pending requests, keyed by its lowest requesting port. */
        uint32_t kept = 0;
        for (uint32_t k = 0; k < ndl; k++) {
            uint32_t d = a->dlist[k];
            uint32_t e = alive_from(a->enxt, a->dstart[d]);
            if (e >= a->dstart[d + 1])
                continue; /* no requests left for d */
            a->dlist[kept++] = d;
            a->dcur[d] = e;
            heap_push(a->heap, &hlen, (uint64_t)a->esrc[e] << 32 | d);
        }
        ndl = kept;
        while (hlen > 0) {
            uint64_t top = heap_pop(a->heap, &hlen);
            uint32_t q = (uint32_t)(top >> 32), nc = 0;
            a->cand[nc++] = (uint32_t)top;
            while (hlen > 0 && (uint32_t)(a->heap[0] >> 32) == q)
                a->cand[nc++] = (uint32_t)heap_pop(a->heap, &hlen);
            /* Port q opens its oldest request whose destination port is still free. */
            uint32_t i = a->qcur[q]; /* q has pending requests: it is a requester */
            while (n->queue[i] == NONE || n->port_busy[n->queue[i]] == tag)
                i++; /* a free destination exists: q has a request to every candidate */
            uint32_t won = n->queue[i], e = a->rentry[i];
            heads_ok += i == a->qcur[q];
            n->port_busy[won] = tag;
            n->queue[i] = NONE;
            pending--;
            if (--a->ecnt[e] == 0)
                a->enxt[e] = e + 1;
            while (a->qcur[q] < a->qend[q] && n->queue[a->qcur[q]] == NONE)
                a->qcur[q]++;
            if (a->qcur[q] == a->qend[q])
                emptied++;
            /* The other free destinations wait for their next requesting port. */
            for (uint32_t c = 0; c < nc; c++) {
                uint32_t d = a->cand[c];
                if (d == won)
                    continue;
                uint32_t nx = alive_from(a->enxt, a->dcur[d] + 1);
                if (nx < a->dstart[d + 1]) {
                    a->dcur[d] = nx;
                    heap_push(a->heap, &hlen, (uint64_t)a->esrc[nx] << 32 | d);
                }
            }
        }
        if (st)
            st->router_conflicts += nlive - heads_ok;
        nlive -= emptied;
    }
    return rounds;
}

/* arbitrate_ports (below) for one word of rounds (at most 64: nearly every pattern), with
 * claimed[] zero: the port's rounds used in a register, and the round a request takes the
 * lowest free bit.  It is later than all the port's earlier ones exactly when that bit is
 * above all of theirs, and the port is live up to its highest.  A destination port's
 * claimed rounds are kept in a register while the port's requests go to it, rather than
 * stored and loaded again (the requests of a cluster often go to one destination port). */
static int arbitrate_ports64(mp2_net *n, const port_grid *g, const uint32_t *key,
                             uint64_t *rounds, uint64_t *conflicts)
{
    const uint32_t gx = g->gx, cx = g->cx, cy = g->cy, NONE = UINT32_MAX;
    uint64_t *claimed = n->arb->claimed, conf = 0;
    uint32_t last = 0;
    for (uint32_t q = 0; q < g->nports; q++) {
        const uint32_t *kq = key + port_pe0(g, q);
        uint64_t used = 0, cd = 0;
        uint32_t heads = 0, pd = NONE;
        for (uint32_t dy = 0; dy < cy; dy++, kq += gx)
            for (uint32_t dx = 0; dx < cx; dx++) {
                const uint32_t d = kq[dx];
                if (d == NONE)
                    continue;
                if (d != pd) {
                    if (pd != NONE)
                        claimed[pd] = cd;
                    cd = claimed[d];
                    pd = d;
                }
                const uint64_t free_rounds = ~(cd | used);
                if (!free_rounds)
                    return -1;
                const uint64_t bit = free_rounds & (0 - free_rounds);
                heads += bit > used;
                used |= bit;
                cd |= bit;
            }
        if (pd != NONE)
            claimed[pd] = cd;
        const uint32_t live = used ? 64 - (uint32_t)__builtin_clzll(used) : 0;
        conf += live - heads;
        last = live > last ? live : last;
    }
    *rounds = last;
    *conflicts = conf;
    return 0;
}

/* The same arbitration, port by port instead of round by round, for a pattern that needs at
 * most 64 W rounds (W <= RTR_WORDS): returns 0 with the rounds in *rounds and the conflicts
 * in *conflicts, or -1 (a port found no free round among them: the caller tries more, or
 * arbitrates round by round).
 *
 * A port's choices in round r depend only on which destination ports the lower ports claimed
 * in round r and on its own earlier rounds, so the ports can be taken in port order, each
 * through all its rounds, with per destination port the rounds lower ports claimed it in
 * (claimed[d], bit r: round r).  Within a port, its request i (PE order) is opened in the
 * first round in which its destination is free and no earlier request of the port opened:
 * in a round in which an earlier pending request is free, the oldest such one goes instead,
 * and in every other round in which request i is free and pending it is the oldest free one.
 * So with U the rounds the port's earlier requests took, request i takes the lowest round
 * not in claimed[d_i] | U.  The port is live in rounds 0 .. its last; in each such round its
 * oldest pending request either goes through (it is the first to take a round later than all
 * earlier ones) or is blocked: a conflict. */
static int arbitrate_ports(mp2_net *n, const uint32_t *key, uint32_t W, uint64_t *rounds,
                           uint64_t *conflicts)
{
    const port_grid g = grid_of(n->m);
    const uint32_t nports = g.nports, gx = g.gx, cx = g.cx, cy = g.cy, NONE = UINT32_MAX;
    uint64_t *claimed = n->arb->claimed, conf = 0;
    uint32_t last = 0;
    MP2_ASSERT(W >= 1 && W <= RTR_WORDS);
    memset(claimed, 0, (size_t)nports * W * sizeof *claimed);
    if (W == 1)
        return arbitrate_ports64(n, &g, key, rounds, conflicts);
    for (uint32_t q = 0; q < nports; q++) {
        const uint32_t *kq = key + port_pe0(&g, q);
        uint64_t used[RTR_WORDS] = {0};
        uint32_t live = 0, heads = 0; /* rounds 0 .. live - 1; heads that went through */
        for (uint32_t dy = 0; dy < cy; dy++, kq += gx)
            for (uint32_t dx = 0; dx < cx; dx++) {
                const uint32_t d = kq[dx];
                if (d == NONE)
                    continue;
                uint64_t *cd = claimed + (size_t)d * W, free_rounds = ~(cd[0] | used[0]);
                uint32_t w = 0;
                while (!free_rounds && ++w < W)
                    free_rounds = ~(cd[w] | used[w]);
                if (!free_rounds)
                    return -1;
                const uint32_t b = (uint32_t)__builtin_ctzll(free_rounds), r = w * 64 + b;
                used[w] |= 1ull << b;
                cd[w] |= 1ull << b;
                heads += r >= live;
                live = r >= live ? r + 1 : live;
            }
        conf += live - heads;
        last = live > last ? live : last;
    }
    *rounds = last;
    *conflicts = conf;
    return 0;
}

/* The memo of the last routing: mkey holds its pattern, the destination port of every active
 * PE (NONE for an inactive one).  An operation writes its own pattern over mkey as it checks
 * its requests (route_keys), noting whether any PE's key changed; route_memo then arbitrates
 * only when one did.  An operation that faults part way leaves mkey half written: it clears the
 * memo (route_forget). */
/* What is wrong with a request to PE memory of PE t at [a, a + width): 0 nothing, 1 the
 * target PE is out of range, 2 the bytes are outside PE memory (rtr_store's and rtr_load's
 * *bad_kind). */
static inline int request_fault(uint32_t t, uint32_t a, unsigned width, uint32_t pes,
                                uint32_t pmem_bytes)
{
    return t >= pes ? 1 : (uint64_t)a + width > pmem_bytes ? 2 : 0;
}

static int is_pow2(uint32_t x)
{
    return x && !(x & (x - 1));
}

/* The target PE of every active request checked and its destination port written over the
 * memo's pattern (UINT32_MAX for an inactive PE), in one pass that the compiler can
 * vectorize: no early exit, and the port worked out by shifts when the grid and the clusters
 * are powers of two (else from the table).  With addr, also that [addr + imm, + width) lies
 * in PE memory.  Returns whether some active request is bad (the caller looks for the first
 * one); *words: the active requests, *diff: the key bits that changed. */
#if defined(__x86_64__) && defined(__GNUC__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(MP2_NO_CLONES) /* as in sim/pe.c */
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#endif
#endif
static int route_keys(const mp2_net *n, const uint32_t *t, const uint32_t *addr, uint32_t imm,
                      unsigned width, uint32_t pmem_bytes, const uint8_t *active,
                      uint32_t *words, uint32_t *diff)
{
    const mp2_machine *m = n->m;
    const uint32_t pes = m->pes, NONE = UINT32_MAX;
    uint32_t *key = n->arb->mkey, d = 0, w = 0, bad = 0;
    /* a + width > pmem_bytes, as a + width <= pmem_bytes <=> a <= lim */
    const uint32_t lim = addr && pmem_bytes >= width ? pmem_bytes - width : UINT32_MAX;
    const int none_fit = addr && pmem_bytes < width;
    const uint32_t nx = m->nxproc, cx = m->cluster_x, cy = m->cluster_y;
    if (is_pow2(nx) && is_pow2(cx) && is_pow2(cy) && cx <= nx) {
        const unsigned lnx = (unsigned)__builtin_ctz(nx), lcx = (unsigned)__builtin_ctz(cx),
                       lcy = (unsigned)__builtin_ctz(cy);
        const unsigned sy = lnx + lcy, sq = lnx - lcx;
        const uint32_t xm = nx - 1;
        /* on - 1: 0 for an active PE, all ones (NONE) for an inactive one */
#define KEYS_LOOP(BAD)                                                                        \
        for (uint32_t p = 0; p < pes; p++) {                                                  \
            const uint32_t on = active[p] != 0, tp = t[p];                                    \
            const uint32_t k = ((tp >> sy) << sq | (tp & xm) >> lcx) | (on - 1);              \
            bad |= on & (BAD);                                                                \
            w += on;                                                                          \
            d |= k ^ key[p];                                                                  \
            key[p] = k;                                                                       \
        }
        if (addr)
            KEYS_LOOP((tp >= pes) | (addr[p] + imm > lim))
        else
            KEYS_LOOP(tp >= pes)
#undef KEYS_LOOP
    } else {
        for (uint32_t p = 0; p < pes; p++) {
            const uint32_t on = active[p] != 0, tp = t[p];
            const uint32_t a = addr ? addr[p] + imm : 0;
            const uint32_t k = on ? n->port[tp < pes ? tp : 0] : NONE;
            bad |= on & ((tp >= pes) | (a > lim));
            w += on;
            d |= k ^ key[p];
            key[p] = k;
        }
    }
    *words = w;
    *diff = d;
    return bad || (none_fit && w);
}

static void route_forget(mp2_net *n)
{
    n->arb->mvalid = 0;
}

/* A PE-memory load or store that route_keys found bad: the first active PE whose request
 * faults, in *bad_pe with the kind (request_fault) in *bad_kind; the memo forgotten (its
 * pattern was written over).  Returns -1. */
static int mem_fault(mp2_net *n, const uint32_t *t, const uint32_t *addr, uint32_t imm,
                     unsigned width, uint32_t pmem_bytes, const uint8_t *active,
                     uint32_t *bad_pe, int *bad_kind)
{
    const uint32_t pes = n->m->pes;
    for (uint32_t p = 0; p < pes; p++) {
        const int fault =
            active[p] ? request_fault(t[p], addr[p] + imm, width, pes, pmem_bytes) : 0;
        if (fault) {
            *bad_pe = p;
            *bad_kind = fault;
            break;
        }
    }
    route_forget(n);
    return -1;
}

/* Whether the pattern now in mkey must be arbitrated; changed: some PE's key differs from
 * the last pattern's. */
static int memo_stale(const mp2_net *n, uint32_t changed)
{
    return !(n->arb->mvalid && changed == 0);
}

/* A hash of a pattern (a look-up key only: a match is checked word for word); a 32 x 32-bit
 * product a lane, which AVX2 and AVX-512 do four and eight at a time. */
#if defined(__x86_64__) && defined(__GNUC__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(MP2_NO_CLONES) /* as in sim/pe.c */
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#endif
#endif
static uint64_t pattern_hash(const uint32_t *key, uint32_t pes)
{
    uint64_t h = 0;
    for (uint32_t p = 0; p < pes; p++)
        h += (uint64_t)(key[p] + 1u) * (2u * p + 1u);
    return h;
}

/* Arbitrate the pattern in mkey, or take the result of the same pattern arbitrated earlier:
 * the memo's result from now on. */
static void memo_arbitrate(mp2_net *n)
{
    struct rtr_arb *a = n->arb;
    const uint32_t pes = n->m->pes;
    const uint64_t h = pattern_hash(a->mkey, pes);
    a->mvalid = 1;
    for (unsigned i = 0; i < RTR_PATTERNS; i++) {
        const struct rtr_pattern *e = &a->pat[i];
        if (e->key && e->hash == h && memcmp(e->key, a->mkey, (size_t)pes * sizeof *e->key) == 0) {
            a->mrounds = e->rounds;
            a->mconflicts = e->conflicts;
            return;
        }
    }
    /* port by port, in as many words of rounds as the last pattern needed (more if need be),
     * unless that took more than RTR_WORDS: then round by round */
    int done = 0;
    for (uint32_t W = a->words; W <= RTR_WORDS && !done; W *= 2)
        done = arbitrate_ports(n, a->mkey, W, &a->mrounds, &a->mconflicts) == 0;
    if (!done) {
        mp2_netstats loc = {0};
        a->mrounds = arbitrate(n, a->mkey, &loc);
        a->mconflicts = loc.router_conflicts;
    }
    a->words = 1;
    while (a->words <= RTR_WORDS && a->mrounds > 64ull * a->words)
        a->words *= 2;
    struct rtr_pattern *e = &a->pat[a->pnext];
    a->pnext = (a->pnext + 1) % RTR_PATTERNS;
    if (!e->key)
        e->key = a->keys + (size_t)(e - a->pat) * pes;
    memcpy(e->key, a->mkey, (size_t)pes * sizeof *e->key);
    e->hash = h;
    e->rounds = a->mrounds;
    e->conflicts = a->mconflicts;
}

/* The memo's rounds, its conflicts added to st. */
static uint64_t memo_rounds(const mp2_net *n, mp2_netstats *st)
{
    if (st)
        st->router_conflicts += n->arb->mconflicts;
    return n->arb->mrounds;
}

/* The rounds of the pattern now in mkey (arbitrated when stale). */
static uint64_t route_memo(mp2_net *n, uint32_t changed, mp2_netstats *st)
{
    if (memo_stale(n, changed))
        memo_arbitrate(n);
    return memo_rounds(n, st);
}

/* ---- PE-memory operations on the host threads (net_set_workers) ----
 * An rldx/rstx operation first checks its requests on the calling thread, one pass that
 * writes every PE's key of the pattern (a store then makes its plan, unless the last store's
 * holds: the senders of each target gathered, the collisions settled, the senders sorted by
 * destination range, the units written into materialised).  Then its work is split
 * into items the threads claim one at a time (job_task): the arbitration, when the pattern
 * is new, as item 0, and the data movement of R ranges: a load's of the requesting PEs (each
 * item writes only its own PEs' destination register), a store's of the destination PEs
 * (each writes only its own PEs' memory and high-water marks).  No item reads what another
 * writes, so every byte and count is the serial one for any number of threads.  The
 * arbitration is serial by nature (the rounds of the whole pattern); as one item it overlaps
 * the data movement instead of adding to it. */
typedef struct rtr_job {
    mp2_net *n;
    void (*item)(struct rtr_job *j, uint32_t i);
    uint32_t R, shift;         /* ranges, of 2^shift PEs each (net_job_shift) */
    /* Ranges in blocks, block b (ranges bend[b] .. bend[b + 1] - 1) first thread b's: the
     * PEs the thread runs in the engine's passes, whose registers and memory its cache
     * holds; a thread done with its block takes the others' ranges. */
    uint32_t nb, bend[RTR_RANGES_MAX + 1];
    atomic_uint cur[RTR_RANGES_MAX]; /* per block: the next range to claim */
    atomic_int arb_taken;
    int arb;                   /* item 0 arbitrates; range r is item arb + r */
    const mp2_pe *pe;
    unsigned width;
    uint32_t *dst;             /* load: the destination register */
    const uint32_t *tgt, *addr, *val, *order; /* store: val; the senders by (range, unit) */
    const uint8_t *active, *won;
    uint32_t imm;
    const uint32_t *seg;       /* store: range r's senders order[seg[r] .. seg[r + 1]) (the
                                  plan's pseg) */
} rtr_job;

/* Thread t's part: the arbitration if no thread has taken it, its block's ranges, then any
 * range left in the other blocks. */
static void job_task(void *arg, unsigned t, unsigned nt)
{
    rtr_job *j = arg;
    (void)nt;
    if (j->arb && !atomic_exchange_explicit(&j->arb_taken, 1, memory_order_relaxed))
        j->item(j, 0);
    for (uint32_t k = 0, r; (r = mp2_claim_range(j->cur, j->bend, j->nb, t, &k)) != UINT32_MAX;)
        j->item(j, (uint32_t)j->arb + r);
}

/* The arbitration (if j->arb) and the R ranges of j, on the threads when there are
 * several. */
static void job_run(rtr_job *j, void (*item)(rtr_job *, uint32_t))
{
    mp2_net *n = j->n;
    const int threaded = n->run && (uint32_t)j->arb + j->R > 1;
    j->item = item;
    j->nb = net_blocks(j->R, threaded ? n->threads : 1, j->bend, j->cur);
    atomic_init(&j->arb_taken, 0);
    if (threaded)
        n->run(n->run_ctx, job_task, j);
    else
        job_task(j, 0, 1);
}

/* arbitrate, or the last result again when the pattern (the destination port of every active
 * PE) is the same as last time: the rounds and the conflicts added are the same. */
uint64_t rtr_rounds(mp2_net *n, const uint32_t *target, const uint8_t *active,
                    mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    arb_get(n, m->pes / (m->cluster_x * m->cluster_y));
    uint32_t words, diff; /* every target is in range (the caller's promise) */
    (void)route_keys(n, target, NULL, 0, 0, 0, active, &words, &diff);
    return route_memo(n, diff, st);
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

/* Check the target PEs of a register send or fetch (the first active PE with one out of
 * range faults: *bad_pe) and write the routing pattern over the memo's; the active PEs in
 * *words, in *diff whether the pattern changed. */
static int check_route(mp2_net *n, const uint32_t *t, const uint8_t *active, uint32_t *words,
                       uint32_t *diff, uint32_t *bad_pe)
{
    const mp2_machine *m = n->m;
    const uint32_t pes = m->pes;
    arb_get(n, pes / (m->cluster_x * m->cluster_y));
    if (route_keys(n, t, NULL, 0, 0, 0, active, words, diff)) {
        uint32_t p = 0;
        while (!(active[p] && t[p] >= pes))
            p++;
        *bad_pe = p;
        route_forget(n);
        return -1;
    }
    return 0;
}

/* Whether columns a and b of n words share memory. */
static int overlaps(const uint32_t *a, const uint32_t *b, uint32_t n)
{
    const uintptr_t x = (uintptr_t)a, y = (uintptr_t)b, len = (uintptr_t)n * sizeof *a;
    return x < y + len && y < x + len;
}

int rtr_send(mp2_net *n, uint32_t *dstreg, const uint32_t *dest, const uint32_t *val,
             const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t words, diff;
    if (check_route(n, dest, active, &words, &diff, bad_pe) != 0)
        return -1;
    /* the writes go to other PEs' places in dstreg: a source column it shares memory with
     * is read from a snapshot */
    if (overlaps(dstreg, dest, m->pes)) {
        memcpy(n->tmp, dest, (size_t)m->pes * sizeof *dest);
        dest = n->tmp;
    }
    if (overlaps(dstreg, val, m->pes)) {
        memcpy(n->tmp2, val, (size_t)m->pes * sizeof *val);
        val = n->tmp2;
    }
    if (++n->epoch == 0) {
        memset(n->mark, 0, (size_t)m->pes * sizeof *n->mark);
        n->epoch = 1;
    }
    for (uint32_t p = 0; p < m->pes; p++) {
        if (!active[p])
            continue;
        uint32_t t = dest[p];
        if (n->mark[t] == n->epoch) {
            if (st)
                st->router_collisions++;
            continue; /* the lower-numbered sender already won */
        }
        n->mark[t] = n->epoch;
        dstreg[t] = val[p];
    }
    uint64_t rounds = route_memo(n, diff, st);
    *cycles = charge(n, CLASS_RSEND, rounds, words, st);
    return 0;
}

int rtr_fetch(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint32_t *srcreg,
              const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t words, diff;
    if (check_route(n, src, active, &words, &diff, bad_pe) != 0)
        return -1;
    /* PE p reads other PEs' places in srcreg and writes its own in dst: srcreg is read from
     * a snapshot when it shares memory with dst; src (read at p only, before dst[p] is
     * written) needs none */
    if (overlaps(dst, srcreg, m->pes)) {
        memcpy(n->tmp2, srcreg, (size_t)m->pes * sizeof *srcreg);
        srcreg = n->tmp2;
    }
    for (uint32_t p = 0; p < m->pes; p++)
        if (active[p])
            dst[p] = srcreg[src[p]];
    uint64_t rounds = route_memo(n, diff, st);
    *cycles = charge(n, CLASS_RFETCH, rounds, words, st);
    return 0;
}

/* The bytes of aligned word `word` of PE pe already written by this operation (a 4-bit
 * mask in an open-addressing table keyed by (pe, word), cleared by the epoch). */
static uint32_t hslot_of(const mp2_net *n, uint32_t pe, uint32_t word)
{
    uint64_t key = (uint64_t)pe << 32 | word;
    return (uint32_t)((key * 0x9E3779B97F4A7C15ull) >> 40) & (n->hsize - 1);
}

static uint32_t *written_bytes(mp2_net *n, uint32_t pe, uint32_t word)
{
    uint32_t h = hslot_of(n, pe, word);
    struct rtr_hslot *t = n->hslot;
    while (t[h].tag == n->hepoch) {
        if (t[h].pe == pe && t[h].word == word)
            return &t[h].bytes;
        h = (h + 1) & (n->hsize - 1);
    }
    t[h].tag = n->hepoch;
    t[h].pe = pe;
    t[h].word = word;
    t[h].bytes = 0;
    return &t[h].bytes;
}

/* A store's writes of destination range i - arb (or the arbitration): the bytes won never
 * overlap, so their order changes nothing; within a range in the senders' PE order (their
 * targets lie all over: sorting them by unit of memory as well, and prefetching the targets,
 * were measured to cost more than they saved).  The high-water mark is one past the highest
 * byte written. */
static void store_item(rtr_job *j, uint32_t i)
{
    if (j->arb && i == 0) {
        memo_arbitrate(j->n);
        return;
    }
    const uint32_t r = i - (uint32_t)j->arb, end = j->seg[r + 1], imm = j->imm;
    const unsigned width = j->width;
    const uint32_t full = (1u << width) - 1;
    const mp2_pe *pe = j->pe;
    const uint32_t *order = j->order, *dest = j->tgt, *addr = j->addr, *val = j->val;
    uint32_t *hw = pe->hw;
    for (uint32_t k = j->seg[r]; k < end; k++) {
        const uint32_t p = order[k], t = dest[p], a = addr[p] + imm, w = j->won[p] & full;
        if (w == full && width == 4 && !pe_straddles(a, 4)) {
            memcpy(pe_byte(pe, t, a), &val[p], 4);
            if (hw[t] < a + 4)
                hw[t] = a + 4;
            continue;
        }
        uint8_t bytes[4];
        memcpy(bytes, &val[p], sizeof bytes);
        uint32_t top = 0;
        for (unsigned c = 0; c < width; c++)
            if (w & (1u << c)) {
                *pe_byte(pe, t, a + c) = bytes[c];
                top = a + c + 1;
            }
        if (hw[t] < top)
            hw[t] = top;
    }
}

/* Whether the last store's plan holds for this one: the same width and ranges, E-bits, target
 * and address of every PE (the columns compared whole, inactive PEs' words too: one pass that
 * needs no mask). */
static int plan_holds(const struct rtr_arb *a, unsigned width, uint32_t R, uint32_t shift,
                      const uint32_t *dest, const uint32_t *addr, const uint8_t *active,
                      uint32_t pes)
{
    return a->pvalid && a->pwidth == width && a->pR == R && a->pshift == shift &&
           memcmp(a->pact, active, pes) == 0 &&
           memcmp(a->pdest, dest, (size_t)pes * sizeof *dest) == 0 &&
           memcmp(a->paddr, addr, (size_t)pes * sizeof *addr) == 0;
}

/* The units a store's ns senders (slist) write into materialised, bytes amin .. amax + width - 1
 * between them.  Once a frame's arrays are in use every unit from the lowest to the highest
 * one written usually is already: then one look along them, else each sender's. */
static void store_materialise(mp2_pe *pe, const uint32_t *slist, uint32_t ns,
                              const uint32_t *addr, uint32_t imm, unsigned width,
                              uint32_t amin, uint32_t amax)
{
    if (ns == 0)
        return;
    int ready = 1;
    const uint64_t last = ((uint64_t)amax + width - 1) >> MP2_UNIT_SHIFT;
    for (uint64_t u = amin >> MP2_UNIT_SHIFT; ready && u <= last && u < pe->units; u++)
        ready = !pe_uniform_unit(pe, (uint32_t)u);
    for (uint32_t i = 0; !ready && i < ns; i++)
        pe_materialise_access(pe, addr[slist[i]] + imm, width);
}

/* A store's plan made afresh and kept (rtr_store): the senders (slist, ascending; arb->pns),
 * sorted by destination range (order, arb->pseg), the bytes each wins (won), the
 * collisions, the lowest and highest address written to; with the columns it was made for. */
static void store_plan(mp2_net *n, unsigned width, uint32_t R, uint32_t shift,
                       const uint32_t *dest, const uint32_t *addr, uint32_t imm,
                       const uint8_t *active)
{
    const uint32_t pes = n->m->pes;
    struct rtr_arb *arb = n->arb;
    const uint8_t full = (uint8_t)((1u << width) - 1); /* bit b: byte a + b */
    uint32_t *cnt = arb->tcnt, *start = arb->tstart, *byt = arb->byt, *slist = arb->slist;
    uint32_t *mlist = arb->mlist, *order = arb->order, rcnt[RTR_RANGES_MAX] = {0};
    uint8_t *won = arb->won;
    for (uint32_t i = 0; i < arb->nw; i++) /* the last plan's: every byte again */
        won[arb->wlist[i]] = 0xf;
    /* One pass over the active PEs: the senders per target and per destination range. */
    uint32_t ns = 0, amin = UINT32_MAX, amax = 0;
    for (uint32_t p = 0; p < pes; p++) {
        if (!active[p])
            continue;
        const uint32_t t = dest[p], a = addr[p] + imm;
        cnt[t]++;
        rcnt[t >> shift]++;
        amin = a < amin ? a : amin;
        amax = a > amax ? a : amax;
        slist[ns++] = p;
    }
    /* Each target's senders together in byt, in PE order (a counting sort: the groups are
     * then read in order, where a chain of them was followed sender by sender), and the
     * targets with several.  A lone sender wins every byte: won stays 0xf for it. */
    uint32_t pos = 0, nm = 0;
    for (uint32_t t = 0; t < pes; t++) {
        const uint32_t c = cnt[t];
        start[t] = pos;
        pos += c;
        mlist[nm] = t;
        nm += c >= 2;
    }
    for (uint32_t i = 0; i < ns; i++) {
        const uint32_t p = slist[i];
        byt[start[dest[p]]++] = p; /* then one past the target's last */
    }
    /* The bytes each sender of a target with several wins.  Per byte, the lowest-numbered
     * sender wins; a sender that loses any byte to a lower one, at the same address or an
     * overlapping unaligned one, counts one collision and writes only the bytes it won.
     * Every sender of an operation writes `width` bytes, and every byte in an earlier
     * sender's range was written by it or by one before it, so a sender wins the bytes of
     * its range outside all earlier ranges.  A group of up to 32 compares ranges pairwise; a
     * larger one keeps the bytes written per aligned word in the set.  A lone sender wins all. */
    if (++n->hepoch == 0) {
        for (uint32_t i = 0; i < n->hsize; i++)
            n->hslot[i].tag = 0;
        n->hepoch = 1;
    }
    /* The bytes a sender at a keeps of its range beside an earlier sender at b: b - a = d < width
     * takes the bytes from b on (keep_up[d]), a - b = d in [1, width) those before b + width
     * (keep_down[d]); any other distance, 4 included, takes none. */
    uint32_t keep_up[5], keep_down[5];
    for (uint32_t d = 0; d < 5; d++) {
        keep_up[d] = d < width ? (1u << d) - 1 : ~0u;
        keep_down[d] = d >= 1 && d < width ? ~((1u << (width - d)) - 1) : ~0u;
    }
    uint32_t nw = 0;
    for (uint32_t g = 0; g < nm; g++) {
        const uint32_t t = mlist[g], k = cnt[t], *grp = byt + start[t] - k;
        uint32_t seen[32]; /* the addresses of the group's senders so far */
        for (uint32_t i = 0; i < k; i++) {
            const uint32_t q = grp[i], a = addr[q] + imm;
            unsigned w = full;
            if (k <= 32) {
                /* whether an earlier range [b, b + width) overlaps (|b - a| < width): the
                 * senders of a group mostly write apart (the octree frames' compositing:
                 * 5-16 a target, no collision); then each, without branches: the distance
                 * b - a (or a - b) is out of range, 4 in the tables, unless they overlap */
                uint32_t hit = 0;
                for (uint32_t e = 0; e < i; e++)
                    hit |= seen[e] - a + (width - 1) < 2 * width - 1;
                for (uint32_t e = 0; hit && e < i; e++) {
                    const uint32_t b = seen[e], up = b - a, down = a - b;
                    w &= keep_up[up < 4 ? up : 4] & keep_down[down < 4 ? down : 4];
                }
                seen[i] = a;
            } else {
                for (unsigned c = 0; c < width;) {
                    const uint32_t ab = a + c, wd = ab >> 2, first = ab & 3;
                    const unsigned span = 4 - first < width - c ? 4 - first : width - c;
                    const uint32_t bits = ((1u << span) - 1) << first;
                    uint32_t *mask = written_bytes(n, t, wd);
                    w &= ~(((bits & *mask) >> first) << c);
                    *mask |= bits;
                    c += span;
                }
            }
            if (w != full) {
                won[q] = (uint8_t)w;
                arb->wlist[nw++] = q; /* a collision */
            }
        }
    }
    arb->nw = nw;
    memset(cnt, 0, (size_t)pes * sizeof *cnt);
    /* The senders by destination range, PE order within one (a counting sort). */
    uint32_t *seg = arb->pseg;
    pos = 0;
    for (uint32_t r = 0; r < R; r++) {
        seg[r] = pos;
        pos += rcnt[r];
        rcnt[r] = seg[r];
    }
    seg[R] = pos;
    if (R == 1) {
        memcpy(order, slist, (size_t)ns * sizeof *order);
    } else {
        for (uint32_t i = 0; i < ns; i++) {
            const uint32_t p = slist[i];
            order[rcnt[dest[p] >> shift]++] = p;
        }
    }
    /* kept for the next store */
    memcpy(arb->pact, active, pes);
    memcpy(arb->pdest, dest, (size_t)pes * sizeof *dest);
    memcpy(arb->paddr, addr, (size_t)pes * sizeof *addr);
    arb->pvalid = 1;
    arb->pwidth = width;
    arb->pR = R;
    arb->pshift = shift;
    arb->pimm = imm;
    arb->pns = ns;
    arb->pamin = amin;
    arb->pamax = amax;
    arb->pcoll = nw; /* a sender that lost a byte to a lower one */
}

int rtr_store(mp2_net *n, mp2_pe *pe, unsigned width,
              const uint32_t *dest, const uint32_t *addr, uint32_t imm, const uint32_t *val,
              const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, int *bad_kind,
              mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    const uint32_t pes = m->pes, pmem_bytes = pe->pmem_bytes;
    uint32_t R;
    const uint32_t shift = net_job_shift(n, &R);
    struct rtr_arb *arb = arb_get(n, pes / (m->cluster_x * m->cluster_y));
    MP2_ASSERT(width >= 1 && width <= 4);
    /* Check every active request (target PE in range, [addr + imm, + width) inside memory;
     * the first bad PE faults) and write the routing pattern over the memo's (route_keys).
     * The columns may alias each other: the writes below go to memory, never to the register
     * columns, so reading them as we go is safe. */
    uint32_t diff, words;
    if (route_keys(n, dest, addr, imm, width, pmem_bytes, active, &words, &diff))
        return mem_fault(n, dest, addr, imm, width, pmem_bytes, active, bad_pe, bad_kind);
    rtr_job j = {.n = n, .R = R, .shift = shift, .pe = pe, .width = width, .tgt = dest,
                 .addr = addr, .val = val, .order = arb->order, .active = active,
                 .won = arb->won, .imm = imm, .seg = arb->pseg};
    if (!plan_holds(arb, width, R, shift, dest, addr, active, pes))
        store_plan(n, width, R, shift, dest, addr, imm, active);
    /* The kept plan: its addresses moved by the same distance (both in PE memory, which is
     * under 2^31 bytes: imm - pimm as a signed number; 0 for a plan just made), the order of
     * the senders stays good.  The units written into, materialised (the plan does not depend
     * on them). */
    const uint32_t delta = imm - arb->pimm;
    store_materialise(pe, arb->slist, arb->pns, addr, imm, width, arb->pamin + delta,
                      arb->pamax + delta);
    if (st)
        st->router_collisions += arb->pcoll;
    j.arb = memo_stale(n, diff);
    job_run(&j, store_item);
    uint64_t rounds = memo_rounds(n, st);
    *cycles = charge_bits(n, CLASS_RSEND, rounds, words, rtr_store_bits(pmem_bytes), st);
    return 0;
}

/* A load's range i - arb (or the arbitration).  PE p reads src[p] and addr[p] before it
 * writes dst[p] and no other PE's, so dst may be either column; one loop per width, so that
 * each load is a single host load, not a call, with the byte PE p + AHEAD of the range reads
 * prefetched: the loads of different PEs are independent and miss the host caches (the
 * checks made every active request's look-up safe). */
static void load_item(rtr_job *j, uint32_t i)
{
    if (j->arb && i == 0) {
        memo_arbitrate(j->n);
        return;
    }
    enum { AHEAD = 24, RING = 32 };
    const uint32_t r = i - (uint32_t)j->arb, imm = j->imm;
    const uint32_t pes = j->n->m->pes;
    const uint32_t p0 = net_range_lo(pes, j->shift, r), p1 = net_range_lo(pes, j->shift, r + 1);
    const mp2_pe *pe = j->pe;
    const uint32_t *src = j->tgt, *addr = j->addr;
    const uint8_t *active = j->active;
    uint32_t *dst = j->dst;
    /* the byte PE p reads (NULL if p is inactive), worked out AHEAD PEs before it is read,
     * when its line is prefetched, and kept until then */
    const uint8_t *at[RING];
#define LOAD_AT(q) (active[q] ? (const uint8_t *)pe_byte(pe, src[q], addr[q] + imm) : NULL)
    for (uint32_t p = p0; p < p1 && p < p0 + AHEAD; p++)
        at[p % RING] = LOAD_AT(p);
#define LOAD_LOOP(W)                                                                          \
    for (uint32_t p = p0; p < p1; p++) {                                                      \
        if (p + AHEAD < p1) {                                                                 \
            const uint8_t *n = LOAD_AT(p + AHEAD);                                            \
            at[(p + AHEAD) % RING] = n;                                                       \
            if (n)                                                                            \
                __builtin_prefetch(n);                                                        \
        }                                                                                     \
        const uint8_t *q = at[p % RING];                                                      \
        if (!q)                                                                               \
            continue;                                                                         \
        if (W == 1)                                                                           \
            dst[p] = *q;                                                                      \
        else if (!pe_straddles(addr[p] + imm, W)) {                                           \
            if (W == 2) {                                                                     \
                uint16_t h;                                                                   \
                memcpy(&h, q, 2);                                                             \
                dst[p] = h;                                                                   \
            } else {                                                                          \
                uint32_t v = 0;                                                               \
                memcpy(&v, q, W);                                                             \
                dst[p] = v;                                                                   \
            }                                                                                 \
        } else {                                                                              \
            uint32_t v = 0;                                                                   \
            pe_read(pe, src[p], addr[p] + imm, &v, W);                                        \
            dst[p] = v;                                                                       \
        }                                                                                     \
    }
    switch (j->width) {
    case 1: LOAD_LOOP(1) break;
    case 2: LOAD_LOOP(2) break;
    case 3: LOAD_LOOP(3) break;
    default: LOAD_LOOP(4) break;
    }
#undef LOAD_AT
#undef LOAD_LOOP
}

int rtr_load(mp2_net *n, const mp2_pe *pe, unsigned width,
             uint32_t *dst, const uint32_t *src, const uint32_t *addr, uint32_t imm,
             const uint8_t *active, uint64_t *cycles, uint32_t *bad_pe, int *bad_kind,
             mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t R;
    const uint32_t shift = net_job_shift(n, &R);
    arb_get(n, m->pes / (m->cluster_x * m->cluster_y));
    /* the checks on this thread (every active request; the first bad PE faults, writing
     * nothing) and each PE's key of the pattern written over the memo's, in one pass; then
     * the loads */
    const uint32_t pmem_bytes = pe->pmem_bytes;
    uint32_t words, diff;
    if (route_keys(n, src, addr, imm, width, pmem_bytes, active, &words, &diff))
        return mem_fault(n, src, addr, imm, width, pmem_bytes, active, bad_pe, bad_kind);
    rtr_job j = {.n = n, .R = R, .shift = shift, .pe = pe, .width = width, .dst = dst, .tgt = src,
                 .addr = addr, .active = active, .imm = imm};
    j.arb = memo_stale(n, diff);
    job_run(&j, load_item);
    uint64_t rounds = memo_rounds(n, st);
    /* the request carries the address out, the data comes back on the same circuit: the
     * loaded bytes only (8 bits for rldx8), the links being bit-serial at the port rate */
    *cycles = charge_bits(n, CLASS_RFETCH, rounds, words, rtr_load_bits(width, pmem_bytes), st);
    return 0;
}
