/* mpi_net.c — the PE array split over MPI ranks: what the ACU sees, computed from every
 * rank's share, exactly as one process computes it.
 *
 * Rank r holds PEs [r * per, (r + 1) * per): whole rows, per a power of two (mpi_rank_rule).
 * Every rank runs the same ACU, so the instruction stream, the enable-stack depth and every
 * ACU register are the same everywhere; only PE state is split.  The calls:
 *   active   the machine's active PEs as the last flush or agree counted them (the E-bits
 *            change only there), else one MPI_Allreduce (sum);
 *   flush    one MPI_Allreduce of a held run's per-instruction active counts, with a
 *            faulting-rank count and the active PEs after the run in the same vector (a
 *            second one, min, finds the first faulting instruction when some rank faulted);
 *   agree    one MPI_Allreduce (sum) of the faults and the active PEs after a PE
 *            instruction; when some rank faulted, the lowest (the lowest PE's) is found by
 *            a second one (min) and its message goes to every rank by MPI_Bcast;
 *   X-net    source rows come from the rank that holds them, by one MPI_Alltoallv: row y
 *            reads row (y + shift) mod rows, so any distance and the torus wrap are the same
 *            index arithmetic, and a distance of many rows simply names rows of ranks further
 *            away (no rows move for east/west or a whole turn);
 *   router   messages go to the rank of their destination PE by one MPI_Alltoallv (after an
 *            MPI_Alltoall of the counts); fetches and loads answer along the reverse
 *            exchange.  A receiving rank applies its messages in rank order, each rank's in
 *            PE order: the machine's sender order, so the lowest sender wins a register and
 *            every byte exactly as in router.c, and collisions are counted where they
 *            happen.  The arbitration (rounds, conflicts) is router.c's own: it is a greedy
 *            in which, every round, each source port in port order takes its oldest request
 *            whose destination port is still free, so a port's choice depends on what every
 *            lower port took in that round, across all destination ports: it does not split
 *            by destination.  Rank 0 gathers the targets and E-bits (MPI_Gather), runs
 *            rtr_rounds over the whole machine and broadcasts rounds, conflicts and the
 *            collisions summed with MPI_Reduce;
 *   reduce   integer ones by MPI_Allreduce (OR, wrapping sum, max, min, count); first and the
 *            f32 ones by MPI_Allgather of each rank's partial, folded in rank order: the f32
 *            sum is the pairwise tree over PE positions, whose level log2(per) nodes are the
 *            ranks' partial trees, so the rest of the tree over the K partials gives the same
 *            bits; fmax/fmin skip NaNs and order -0 < +0, a total order, so folding partials
 *            is folding the PEs;
 *   scanadd  MPI_Exscan of the ranks' sums as each rank's starting value.
 * Cycles are the networks' formulas on the machine's numbers: the same on every rank. */
#include "mpi_net.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/util.h"
#include "net_internal.h"

struct mpi_ctx {
    MPI_Comm comm;
    int rank, size;
    uint32_t nx, ny, rows;      /* machine grid; rows per rank */
    uint32_t per, lo;           /* PEs per rank; first PE here */
    uint32_t gactive;           /* the machine's active PEs, as last counted */
    int gvalid;                 /* gactive is current (the E-bits change only in held runs
                                   and in PE instructions, which both count them) */
    mp2_net *arb;               /* rank 0: router arbitration over the whole machine */
    uint32_t *gtarget;          /* rank 0: gathered targets */
    uint8_t *gact;              /* rank 0: gathered E-bits */
    int *scount, *sdispl, *rcount, *rdispl;
    uint32_t *cur;              /* per rank: a cursor */
    uint32_t *sbuf, *rbuf, *xbuf, *ybuf;
    size_t scap, rcap, xcap, ycap;
    uint32_t *mark;             /* per PE here: epoch of the last register send to it */
    uint32_t epoch;
    uint64_t *hkey;             /* stores: (PE here, aligned word) -> bytes written */
    uint8_t *hbytes;
    size_t hsize, hused;        /* slots allocated; slots in use by this store */
    uint32_t *smark, *scnt;     /* per PE here: epoch of the last store to it, its senders */
    uint32_t sepoch;
    float *fbuf;                /* f32 tree over the PEs here */
    uint8_t *fhave;
    uint32_t *vec;              /* flush: counts and the faulting-rank count */
    size_t veccap;
    double seconds;
    uint64_t calls;
    mp2_par par;
};

/* Time an MPI call. */
#define T(c, call)                                                                            \
    do {                                                                                      \
        double t0_ = MPI_Wtime();                                                             \
        call;                                                                                 \
        (c)->seconds += MPI_Wtime() - t0_;                                                    \
        (c)->calls++;                                                                         \
    } while (0)

int mpi_rank_rule(const mp2_machine *m, int ranks, char *msg, size_t size)
{
    const uint32_t ny = m->nyproc, nx = m->nxproc;
    int ok = ranks >= 1 && (uint32_t)ranks <= ny && ny % (uint32_t)ranks == 0;
    if (ok && ranks > 1) { /* one rank holds the whole tree */
        uint32_t per = m->pes / (uint32_t)ranks;
        ok = (per & (per - 1)) == 0;
    }
    if (ok)
        return 0;
    char list[256] = "";
    size_t len = 0;
    for (uint32_t k = 1; k <= ny && len + 16 < sizeof list; k++) {
        uint32_t per = m->pes / k;
        if (ny % k == 0 && (k == 1 || (per & (per - 1)) == 0))
            len += (size_t)snprintf(list + len, sizeof list - len, "%s%u", len ? ", " : "", k);
    }
    snprintf(msg, size, "%d ranks cannot split machine %s (%u PEs, %u rows of %u): the rank "
             "count must divide the rows and give every rank a power-of-two share of PEs "
             "(here: %s)", ranks, m->name, m->pes, ny, nx, list[0] ? list : "none");
    return -1;
}

static void *grow(void *p, size_t *cap, size_t want, size_t elem)
{
    if (want <= *cap)
        return p;
    size_t n = *cap ? *cap : 1024;
    while (n < want)
        n *= 2;
    free(p);
    *cap = n;
    return mp2_malloc(n * elem);
}

static uint32_t owner(const mpi_ctx *c, uint32_t pe) { return pe / c->per; }

/* ---- counts and faults ---- */

static uint32_t par_active(mp2_sim *s)
{
    mpi_ctx *c = s->par->ctx;
    if (c->gvalid)
        return c->gactive;
    uint32_t loc = s->pe.nactive, all = 0;
    T(c, MPI_Allreduce(&loc, &all, 1, MPI_UINT32_T, MPI_SUM, c->comm));
    c->gactive = all;
    c->gvalid = 1;
    return all;
}

/* The lowest rank that faulted (rc != 0) sends its message to every rank: -1, or 0 if none
 * did. */
static int par_agree(mp2_sim *s, int rc)
{
    mpi_ctx *c = s->par->ctx;
    uint32_t v[2] = {rc != 0, s->pe.nactive};
    T(c, MPI_Allreduce(MPI_IN_PLACE, v, 2, MPI_UINT32_T, MPI_SUM, c->comm));
    if (v[0] == 0) {
        c->gactive = v[1]; /* the E-bits after the instruction */
        c->gvalid = 1;
        return 0;
    }
    c->gvalid = 0;
    int me = rc != 0 ? c->rank : c->size, first = c->size;
    T(c, MPI_Allreduce(&me, &first, 1, MPI_INT, MPI_MIN, c->comm));
    T(c, MPI_Bcast(s->fault, MP2_FAULT_MSG, MPI_CHAR, first, c->comm));
    s->fault[MP2_FAULT_MSG - 1] = 0;
    s->done = -1;
    return -1;
}

static uint32_t par_flush(mp2_sim *s, uint32_t *act, uint32_t n, uint32_t kf, uint32_t nact)
{
    mpi_ctx *c = s->par->ctx;
    c->vec = grow(c->vec, &c->veccap, (size_t)n + 2, sizeof *c->vec);
    memcpy(c->vec, act, kf * sizeof *act);
    memset(c->vec + kf, 0, (n - kf) * sizeof *act);
    c->vec[n] = kf < n;
    c->vec[n + 1] = nact;
    T(c, MPI_Allreduce(MPI_IN_PLACE, c->vec, (int)n + 2, MPI_UINT32_T, MPI_SUM, c->comm));
    c->gactive = c->vec[n + 1];
    c->gvalid = !c->vec[n];
    uint32_t kg = n;
    if (c->vec[n])
        T(c, MPI_Allreduce(&kf, &kg, 1, MPI_UINT32_T, MPI_MIN, c->comm));
    memcpy(act, c->vec, kg * sizeof *act);
    return kg;
}

/* ---- exchanges ---- */

/* Counts: scount[r] elements for rank r, packed in rank order.  Sets sdispl, exchanges the
 * counts into rcount/rdispl; returns the elements to receive. */
static size_t plan(mpi_ctx *c)
{
    int d = 0;
    for (int r = 0; r < c->size; r++) {
        c->sdispl[r] = d;
        d += c->scount[r];
    }
    T(c, MPI_Alltoall(c->scount, 1, MPI_INT, c->rcount, 1, MPI_INT, c->comm));
    size_t tot = 0;
    for (int r = 0; r < c->size; r++) {
        c->rdispl[r] = (int)tot;
        tot += (size_t)c->rcount[r];
    }
    return tot;
}

/* A router fault check: bad is this rank's first active PE with a bad request (as a machine
 * PE number, UINT32_MAX if none).  On the machine's first one, its rank writes the message
 * (write_msg) and every rank gets it: -1.  Else 0. */
static int route_check(mp2_sim *s, uint32_t bad, void (*write_msg)(mp2_sim *, uint32_t, void *),
                       void *arg)
{
    mpi_ctx *c = s->par->ctx;
    uint32_t first = UINT32_MAX;
    T(c, MPI_Allreduce(&bad, &first, 1, MPI_UINT32_T, MPI_MIN, c->comm));
    if (first == UINT32_MAX)
        return 0;
    int root = (int)owner(c, first);
    if (root == c->rank)
        write_msg(s, first, arg);
    T(c, MPI_Bcast(s->fault, MP2_FAULT_MSG, MPI_CHAR, root, c->comm));
    s->fault[MP2_FAULT_MSG - 1] = 0;
    s->done = -1;
    return -1;
}

typedef struct rmsg {
    const char *what;
    const uint32_t *target, *addr;
    uint32_t imm;
    unsigned width;
    int kind;
} rmsg;

static void route_msg(mp2_sim *s, uint32_t pe, void *arg)
{
    const rmsg *r = arg;
    const uint32_t p = pe - s->pe.base;
    if (r->kind == 1)
        sim_fault(s, "PE %u: router %s PE %u, but the machine has %u PEs", pe, r->what,
                  r->target[p], s->m->pes);
    else
        sim_fault(s, "PE %u: router %u-byte %s PE %u at address %u is outside PE memory "
                  "(%u bytes)", pe, r->width, r->what, r->target[p], r->addr[p] + r->imm,
                  s->m->pmem_bytes);
}

/* Rounds and conflicts of one request per active PE to target[p] (rank 0 arbitrates over
 * the whole machine); collisions summed over ranks; the counters and cycles charged as
 * router.c charges them. */
static uint64_t route_finish(mp2_sim *s, const uint32_t *target, const uint8_t *act,
                             uint64_t coll, mp2_class cls, uint32_t bits)
{
    mpi_ctx *c = s->par->ctx;
    uint64_t res[3] = {0, 0, 0}, tot = 0;
    T(c, MPI_Gather(target, (int)c->per, MPI_UINT32_T, c->gtarget, (int)c->per, MPI_UINT32_T, 0,
                    c->comm));
    T(c, MPI_Gather(act, (int)c->per, MPI_UINT8_T, c->gact, (int)c->per, MPI_UINT8_T, 0,
                    c->comm));
    T(c, MPI_Reduce(&coll, &tot, 1, MPI_UINT64_T, MPI_SUM, 0, c->comm));
    if (c->rank == 0) {
        mp2_netstats ns;
        memset(&ns, 0, sizeof ns);
        res[0] = rtr_rounds(c->arb, c->gtarget, c->gact, &ns);
        res[1] = ns.router_conflicts;
        res[2] = tot;
    }
    T(c, MPI_Bcast(res, 3, MPI_UINT64_T, 0, c->comm));
    const mp2_machine *m = s->m;
    mp2_netstats *st = &s->st.net;
    uint32_t b = m->router_bits_per_clock ? m->router_bits_per_clock : 1;
    uint64_t cycles = m->cost[cls] + res[0] * (m->router_setup + (bits + b - 1) / b);
    st->router_cycles += cycles;
    st->router_rounds += res[0];
    st->router_conflicts += res[1];
    st->router_collisions += res[2];
    st->router_words += c->gactive;
    return cycles;
}

/* Pack one message of w words per active PE p for the rank of target[p]: the words from
 * fill(p, out). */
#define PACK(c, act, target, npe, w, FILL)                                                    \
    do {                                                                                      \
        memset((c)->scount, 0, (size_t)(c)->size * sizeof *(c)->scount);                      \
        for (uint32_t p = 0; p < (npe); p++)                                                  \
            if ((act)[p])                                                                     \
                (c)->scount[owner((c), (target)[p])] += (w);                                  \
        size_t tot_ = 0;                                                                      \
        for (int r = 0; r < (c)->size; r++) {                                                 \
            (c)->cur[r] = (uint32_t)tot_;                                                     \
            tot_ += (size_t)(c)->scount[r];                                                   \
        }                                                                                     \
        (c)->sbuf = grow((c)->sbuf, &(c)->scap, tot_ + 1, sizeof *(c)->sbuf);                 \
        for (uint32_t p = 0; p < (npe); p++)                                                  \
            if ((act)[p]) {                                                                   \
                uint32_t *o = (c)->sbuf + (c)->cur[owner((c), (target)[p])];                  \
                (c)->cur[owner((c), (target)[p])] += (w);                                     \
                FILL;                                                                         \
            }                                                                                 \
    } while (0)

static void exchange(mpi_ctx *c, size_t tot)
{
    c->rbuf = grow(c->rbuf, &c->rcap, tot + 1, sizeof *c->rbuf);
    T(c, MPI_Alltoallv(c->sbuf, c->scount, c->sdispl, MPI_UINT32_T, c->rbuf, c->rcount,
                       c->rdispl, MPI_UINT32_T, c->comm));
}

/* The answers to requests (rbuf, replies one word each in ybuf) back to the requesters
 * (xbuf, in the order they asked); w words per request. */
static void answer(mpi_ctx *c, unsigned w)
{
    int *rc = mp2_malloc((size_t)c->size * 4 * sizeof *rc);
    int *sc = rc + c->size, *sd = sc + c->size, *rd = sd + c->size;
    size_t back = 0;
    for (int r = 0; r < c->size; r++) {
        sc[r] = c->rcount[r] / (int)w;
        sd[r] = c->rdispl[r] / (int)w;
        rc[r] = c->scount[r] / (int)w;
        rd[r] = (int)back;
        back += (size_t)rc[r];
    }
    c->xbuf = grow(c->xbuf, &c->xcap, back + 1, sizeof *c->xbuf);
    T(c, MPI_Alltoallv(c->ybuf, sc, sd, MPI_UINT32_T, c->xbuf, rc, rd, MPI_UINT32_T, c->comm));
    for (int r = 0; r < c->size; r++)
        c->cur[r] = (uint32_t)rd[r];
    free(rc);
}

/* ---- the router ---- */

static uint32_t first_bad_target(mp2_sim *s, const uint32_t *t, const uint8_t *act)
{
    for (uint32_t p = 0; p < s->pe.pes; p++)
        if (act[p] && t[p] >= s->m->pes)
            return s->pe.base + p;
    return UINT32_MAX;
}

static int op_rsend(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    mp2_pe *pe = &s->pe;
    uint32_t *dstreg = pe_col(pe, in->a[0]);
    const uint32_t *dest = pe_col(pe, in->a[1]), *val = pe_col(pe, in->a[2]);
    const uint8_t *act = pe_active(pe);
    rmsg rm = {"send to", dest, NULL, 0, 4, 1};
    if (route_check(s, first_bad_target(s, dest, act), route_msg, &rm) != 0)
        return -1;
    PACK(c, act, dest, pe->pes, 2, (o[0] = dest[p], o[1] = val[p]));
    /* the arbitration reads the targets before the sends land (dest may be dstreg) */
    uint32_t *tgt = mp2_malloc((size_t)pe->pes * sizeof *tgt);
    memcpy(tgt, dest, (size_t)pe->pes * sizeof *tgt);
    exchange(c, plan(c));
    if (++c->epoch == 0) {
        memset(c->mark, 0, (size_t)pe->pes * sizeof *c->mark);
        c->epoch = 1;
    }
    uint64_t coll = 0;
    size_t tot = (size_t)c->rdispl[c->size - 1] + (size_t)c->rcount[c->size - 1];
    for (size_t i = 0; i < tot; i += 2) {
        uint32_t t = c->rbuf[i] - pe->base;
        if (c->mark[t] == c->epoch) {
            coll++;
            continue;
        }
        c->mark[t] = c->epoch;
        dstreg[t] = c->rbuf[i + 1];
    }
    *cycles += route_finish(s, tgt, act, coll, CLASS_RSEND, 32);
    free(tgt);
    return 0;
}

static int op_rfetch(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    mp2_pe *pe = &s->pe;
    uint32_t *dst = pe_col(pe, in->a[0]);
    const uint32_t *src = pe_col(pe, in->a[1]), *srcreg = pe_col(pe, in->a[2]);
    const uint8_t *act = pe_active(pe);
    rmsg rm = {"fetch from", src, NULL, 0, 4, 1};
    if (route_check(s, first_bad_target(s, src, act), route_msg, &rm) != 0)
        return -1;
    PACK(c, act, src, pe->pes, 1, o[0] = src[p]);
    uint32_t *tgt = mp2_malloc((size_t)pe->pes * sizeof *tgt);
    memcpy(tgt, src, (size_t)pe->pes * sizeof *tgt);
    size_t tot = plan(c);
    exchange(c, tot);
    c->ybuf = grow(c->ybuf, &c->ycap, tot + 1, sizeof *c->ybuf);
    for (size_t i = 0; i < tot; i++)
        c->ybuf[i] = srcreg[c->rbuf[i] - pe->base];
    answer(c, 1);
    for (uint32_t p = 0; p < pe->pes; p++)
        if (act[p])
            dst[p] = c->xbuf[c->cur[owner(c, tgt[p])]++];
    *cycles += route_finish(s, tgt, act, 0, CLASS_RFETCH, 32);
    free(tgt);
    return 0;
}

/* The first active PE here whose request is bad: kind 1 target, 2 address. */
static uint32_t first_bad_mem(mp2_sim *s, const uint32_t *t, const uint32_t *addr, uint32_t imm,
                              unsigned width, const uint8_t *act, int *kind)
{
    for (uint32_t p = 0; p < s->pe.pes; p++) {
        if (!act[p])
            continue;
        if (t[p] >= s->m->pes) {
            *kind = 1;
            return s->pe.base + p;
        }
        if ((uint64_t)(uint32_t)(addr[p] + imm) + width > s->m->pmem_bytes) {
            *kind = 2;
            return s->pe.base + p;
        }
    }
    return UINT32_MAX;
}

/* The bytes of aligned word `word` of PE t (here) written so far in this store. */
static uint8_t *written(mpi_ctx *c, uint32_t t, uint32_t word)
{
    uint64_t key = ((uint64_t)t << 32 | word) + 1; /* 0: an empty slot */
    size_t h = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 40) & (c->hused - 1);
    while (c->hkey[h]) {
        if (c->hkey[h] == key)
            return &c->hbytes[h];
        h = (h + 1) & (c->hused - 1);
    }
    c->hkey[h] = key;
    c->hbytes[h] = 0;
    return &c->hbytes[h];
}

static int op_rstx(mp2_sim *s, const mp2_insn *in, unsigned width, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    mp2_pe *pe = &s->pe;
    const uint32_t *val = pe_col(pe, in->a[0]), *dest = pe_col(pe, in->a[1]);
    const uint32_t *addr = pe_col(pe, in->a[2]), imm = in->imm;
    const uint8_t *act = pe_active(pe);
    rmsg rm = {"store to", dest, addr, imm, width, 0};
    if (route_check(s, first_bad_mem(s, dest, addr, imm, width, act, &rm.kind), route_msg,
                    &rm) != 0)
        return -1;
    PACK(c, act, dest, pe->pes, 3, (o[0] = dest[p], o[1] = addr[p] + imm, o[2] = val[p]));
    size_t tot = plan(c);
    exchange(c, tot);
    /* the units written into, materialised first */
    for (size_t i = 0; i < tot; i += 3)
        pe_materialise_access(pe, c->rbuf[i + 1], width);
    /* Senders per target: a target only one message goes to needs no byte bookkeeping
     * (bytes of different targets never meet, so the others' order is unchanged); the set
     * holds the words of the others. */
    if (++c->sepoch == 0) {
        memset(c->smark, 0, (size_t)c->per * sizeof *c->smark);
        c->sepoch = 1;
    }
    const uint32_t ep = c->sepoch;
    size_t nmulti = 0;
    for (size_t i = 0; i < tot; i += 3) {
        const uint32_t t = c->rbuf[i] - pe->base;
        if (c->smark[t] != ep) {
            c->smark[t] = ep;
            c->scnt[t] = 1;
        } else {
            nmulti += ++c->scnt[t] == 2 ? 2 : 1;
        }
    }
    size_t hs = 16;
    while (hs < 4 * nmulti)
        hs *= 2;
    if (hs > c->hsize) {
        free(c->hkey);
        free(c->hbytes);
        c->hkey = mp2_malloc(hs * sizeof *c->hkey);
        c->hbytes = mp2_malloc(hs);
        c->hsize = hs;
    }
    c->hused = hs;
    memset(c->hkey, 0, hs * sizeof *c->hkey);
    uint64_t coll = 0;
    for (size_t i = 0; i < tot; i += 3) {
        uint32_t t = c->rbuf[i] - pe->base, a = c->rbuf[i + 1], v = c->rbuf[i + 2];
        uint8_t bytes[4];
        memcpy(bytes, &v, sizeof bytes);
        if (c->scnt[t] == 1) {
            for (unsigned b = 0; b < width; b++)
                *pe_byte(pe, t, a + b) = bytes[b];
            if (pe->hw[t] < a + width)
                pe->hw[t] = a + width;
            continue;
        }
        int lost = 0;
        uint32_t wtop = 0;
        for (unsigned b = 0; b < width; b++) {
            uint32_t ab = a + b;
            uint8_t *mask = written(c, t, ab >> 2), bit = (uint8_t)(1u << (ab & 3));
            if (*mask & bit) {
                lost = 1;
                continue;
            }
            *mask |= bit;
            *pe_byte(pe, t, ab) = bytes[b];
            wtop = ab + 1;
        }
        coll += (uint64_t)lost;
        if (pe->hw[t] < wtop)
            pe->hw[t] = wtop;
    }
    *cycles += route_finish(s, dest, act, coll, CLASS_RSEND, rtr_store_bits(pe->pmem_bytes));
    return 0;
}

static int op_rldx(mp2_sim *s, const mp2_insn *in, unsigned width, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    mp2_pe *pe = &s->pe;
    uint32_t *dst = pe_col(pe, in->a[0]);
    const uint32_t *src = pe_col(pe, in->a[1]), *addr = pe_col(pe, in->a[2]), imm = in->imm;
    const uint8_t *act = pe_active(pe);
    rmsg rm = {"load from", src, addr, imm, width, 0};
    if (route_check(s, first_bad_mem(s, src, addr, imm, width, act, &rm.kind), route_msg,
                    &rm) != 0)
        return -1;
    PACK(c, act, src, pe->pes, 2, (o[0] = src[p], o[1] = addr[p] + imm));
    uint32_t *tgt = mp2_malloc((size_t)pe->pes * sizeof *tgt);
    memcpy(tgt, src, (size_t)pe->pes * sizeof *tgt);
    size_t tot = plan(c);
    exchange(c, tot);
    c->ybuf = grow(c->ybuf, &c->ycap, tot / 2 + 1, sizeof *c->ybuf);
    for (size_t i = 0; i < tot; i += 2) {
        uint32_t v = 0;
        pe_read(pe, c->rbuf[i] - pe->base, c->rbuf[i + 1], &v, width);
        c->ybuf[i / 2] = v;
    }
    answer(c, 2);
    for (uint32_t p = 0; p < pe->pes; p++)
        if (act[p])
            dst[p] = c->xbuf[c->cur[owner(c, tgt[p])]++];
    /* the address out, the loaded bytes back (sim/router.c, rtr_load) */
    *cycles += route_finish(s, tgt, act, 0, CLASS_RFETCH, rtr_load_bits(width, pe->pmem_bytes));
    free(tgt);
    return 0;
}

/* ---- the X-net ---- */

static int op_xget(mp2_sim *s, const mp2_insn *in, int copy, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    const mp2_machine *m = s->m;
    mp2_pe *pe = &s->pe;
    uint32_t *dst = pe_col(pe, in->a[0]);
    const uint32_t *src = pe_col(pe, in->a[1]);
    const uint8_t *act = pe_active(pe);
    const mp2_dir dir = (mp2_dir)in->a[2];
    const uint32_t dist = in->imm, nx = c->nx, ny = c->ny, R = c->rows, y0 = pe->base / nx;
    const uint32_t nb = xnet_neighbor(m, 0, dir, dist);
    const uint32_t sx = nb % nx, shift = nb / nx; /* row y reads row (y + shift) mod ny */
    /* the source row of every row here, in rows[] */
    c->xbuf = grow(c->xbuf, &c->xcap, (size_t)R * nx, sizeof *c->xbuf);
    uint32_t *rows = c->xbuf;
    const int moves = c->size > 1 && shift != 0;
    if (moves) {
        /* the rows here that other ranks read, in their row order */
        memset(c->scount, 0, (size_t)c->size * sizeof *c->scount);
        for (int r = 0; r < c->size; r++) {
            if (r == c->rank)
                continue;
            for (uint32_t y = (uint32_t)r * R; y < (uint32_t)(r + 1) * R; y++)
                if ((y + shift) % ny / R == (uint32_t)c->rank)
                    c->scount[r] += (int)nx;
        }
        size_t stot = 0;
        for (int r = 0; r < c->size; r++)
            stot += (size_t)c->scount[r];
        c->sbuf = grow(c->sbuf, &c->scap, stot + 1, sizeof *c->sbuf);
        size_t k = 0;
        for (int r = 0; r < c->size; r++) {
            c->sdispl[r] = (int)k;
            if (r == c->rank)
                continue;
            for (uint32_t y = (uint32_t)r * R; y < (uint32_t)(r + 1) * R; y++) {
                uint32_t sy = (y + shift) % ny;
                if (sy / R == (uint32_t)c->rank) {
                    memcpy(c->sbuf + k, src + (size_t)(sy - y0) * nx, nx * sizeof *src);
                    k += nx;
                }
            }
        }
        size_t rtot = 0;
        for (int r = 0; r < c->size; r++) {
            c->rcount[r] = 0;
            c->rdispl[r] = (int)rtot;
            if (r != c->rank)
                for (uint32_t y = y0; y < y0 + R; y++)
                    if ((y + shift) % ny / R == (uint32_t)r)
                        c->rcount[r] += (int)nx;
            rtot += (size_t)c->rcount[r];
        }
        c->rbuf = grow(c->rbuf, &c->rcap, rtot + 1, sizeof *c->rbuf);
        T(c, MPI_Alltoallv(c->sbuf, c->scount, c->sdispl, MPI_UINT32_T, c->rbuf, c->rcount,
                           c->rdispl, MPI_UINT32_T, c->comm));
        for (int r = 0; r < c->size; r++)
            c->cur[r] = (uint32_t)c->rdispl[r];
    }
    for (uint32_t y = y0; y < y0 + R; y++) {
        uint32_t sy = (y + shift) % ny, r = sy / R;
        const uint32_t *from;
        if (r == (uint32_t)c->rank) {
            from = src + (size_t)(sy - y0) * nx;
        } else {
            from = c->rbuf + c->cur[r];
            c->cur[r] += nx;
        }
        memcpy(rows + (size_t)(y - y0) * nx, from, nx * sizeof *from);
    }
    for (uint32_t y = 0; y < R; y++) {
        const uint32_t *srow = rows + (size_t)y * nx;
        uint32_t *drow = dst + (size_t)y * nx;
        const uint8_t *arow = act + (size_t)y * nx;
        uint32_t xx = sx;
        for (uint32_t x = 0; x < nx; x++) {
            if (arow[x])
                drow[x] = srow[xx];
            if (++xx == nx)
                xx = 0;
        }
    }
    uint64_t cyc = xnet_transfer_cycles(m, dist, copy);
    s->st.net.xnet_cycles += cyc;
    s->st.net.xnet_words += c->gactive;
    *cycles += cyc;
    return 0;
}

/* ---- reductions ---- */

static int op_reduce(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    const mp2_machine *m = s->m;
    mp2_pe *pe = &s->pe;
    const uint32_t *v = pe_col(pe, in->a[1]);
    const uint8_t *act = pe_active(pe);
    const uint32_t n = pe->pes;
    const mp2_opcode op = (mp2_opcode)in->op;
    uint32_t r = 0;
    switch (op) {
    case OP_gor:
    case OP_radd:
    case OP_count: {
        uint32_t loc = 0;
        for (uint32_t p = 0; p < n; p++)
            if (act[p])
                loc = op == OP_gor ? loc | v[p] : op == OP_radd ? loc + v[p] : loc + (v[p] != 0);
        T(c, MPI_Allreduce(&loc, &r, 1, MPI_UINT32_T, op == OP_gor ? MPI_BOR : MPI_SUM, c->comm));
        break;
    }
    case OP_rmax:
    case OP_rmin: {
        int32_t best = op == OP_rmax ? INT32_MIN : INT32_MAX, all = 0;
        for (uint32_t p = 0; p < n; p++)
            if (act[p]) {
                int32_t x = (int32_t)v[p];
                if (op == OP_rmax ? x > best : x < best)
                    best = x;
            }
        T(c, MPI_Allreduce(&best, &all, 1, MPI_INT32_T, op == OP_rmax ? MPI_MAX : MPI_MIN,
                           c->comm));
        r = (uint32_t)all;
        break;
    }
    default: {
        /* first, raddf, rmaxf, rminf: (have, value) per rank, folded in rank order */
        uint32_t part[2] = {0, 0};
        if (op == OP_first) {
            for (uint32_t p = 0; p < n; p++)
                if (act[p]) {
                    part[0] = 1;
                    part[1] = v[p];
                    break;
                }
        } else if (op == OP_raddf) {
            for (uint32_t p = 0; p < n; p++) {
                c->fhave[p] = act[p] ? 1 : 0;
                c->fbuf[p] = act[p] ? net_as_f(v[p]) : 0.0f;
            }
            net_f32_tree(c->fbuf, c->fhave, n);
            part[0] = c->fhave[0];
            part[1] = net_as_u(c->fbuf[0]);
        } else {
            MP2_ASSERT(op == OP_rmaxf || op == OP_rminf);
            uint32_t best = net_as_u(op == OP_rmaxf ? -INFINITY : INFINITY);
            for (uint32_t p = 0; p < n; p++)
                if (act[p])
                    best = op == OP_rmaxf ? isa_fmax(best, v[p]) : isa_fmin(best, v[p]);
            part[0] = 1;
            part[1] = best;
        }
        uint32_t *all = mp2_malloc((size_t)c->size * 2 * sizeof *all);
        T(c, MPI_Allgather(part, 2, MPI_UINT32_T, all, 2, MPI_UINT32_T, c->comm));
        if (op == OP_first) {
            for (int k = 0; k < c->size; k++)
                if (all[2 * k]) {
                    r = all[2 * k + 1];
                    break;
                }
        } else if (op == OP_raddf) {
            float *b = mp2_malloc((size_t)c->size * sizeof *b);
            uint8_t *h = mp2_malloc((size_t)c->size);
            for (int k = 0; k < c->size; k++) {
                h[k] = (uint8_t)all[2 * k];
                b[k] = net_as_f(all[2 * k + 1]);
            }
            net_f32_tree(b, h, (uint32_t)c->size);
            r = net_as_u(h[0] ? b[0] : 0.0f);
            free(b);
            free(h);
        } else {
            uint32_t best = net_as_u(op == OP_rmaxf ? -INFINITY : INFINITY);
            for (int k = 0; k < c->size; k++)
                best = op == OP_rmaxf ? isa_fmax(best, all[2 * k + 1])
                                      : isa_fmin(best, all[2 * k + 1]);
            r = best;
        }
        free(all);
        break;
    }
    }
    s->acu.s[in->a[0]] = r;
    uint64_t cyc = m->cost[CLASS_REDUCE] + m->reduce_setup +
                   (uint64_t)m->reduce_step * net_log2_ceil(m->pes);
    s->st.net.reduce_cycles += cyc;
    *cycles += cyc;
    return 0;
}

static int op_scanadd(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    mpi_ctx *c = s->par->ctx;
    const mp2_machine *m = s->m;
    mp2_pe *pe = &s->pe;
    uint32_t *dst = pe_col(pe, in->a[0]);
    const uint32_t *src = pe_col(pe, in->a[1]);
    const uint8_t *act = pe_active(pe);
    uint32_t loc = 0, acc = 0;
    for (uint32_t p = 0; p < pe->pes; p++)
        if (act[p])
            loc += src[p];
    T(c, MPI_Exscan(&loc, &acc, 1, MPI_UINT32_T, MPI_SUM, c->comm));
    if (c->rank == 0)
        acc = 0; /* MPI_Exscan leaves rank 0's undefined */
    for (uint32_t p = 0; p < pe->pes; p++)
        if (act[p]) {
            acc += src[p];
            dst[p] = acc;
        }
    uint64_t cyc = m->cost[CLASS_SCAN] + m->reduce_setup +
                   2ull * m->scan_step * net_log2_ceil(m->pes);
    s->st.net.reduce_cycles += cyc;
    *cycles += cyc;
    return 0;
}

static int par_net_exec(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    switch (in->op) {
    case OP_xget: return op_xget(s, in, 0, cycles);
    case OP_xgetc: return op_xget(s, in, 1, cycles);
    case OP_rsend: return op_rsend(s, in, cycles);
    case OP_rfetch: return op_rfetch(s, in, cycles);
    case OP_rstx32: return op_rstx(s, in, 4, cycles);
    case OP_rldx8: return op_rldx(s, in, 1, cycles);
    case OP_rldx32: return op_rldx(s, in, 4, cycles);
    case OP_scanadd: return op_scanadd(s, in, cycles);
    case OP_gor: case OP_radd: case OP_raddf: case OP_rmax: case OP_rmaxf: case OP_rmin:
    case OP_rminf: case OP_count: case OP_first:
        return op_reduce(s, in, cycles);
    default:
        MP2_ASSERT(0 && "not a network instruction");
        return -1;
    }
}

/* ---- setup ---- */

mpi_ctx *mpi_attach(mp2_sim *s, MPI_Comm comm)
{
    mpi_ctx *c = mp2_calloc(1, sizeof *c);
    c->comm = comm;
    MPI_Comm_rank(comm, &c->rank);
    MPI_Comm_size(comm, &c->size);
    const mp2_machine *m = s->m;
    c->nx = m->nxproc;
    c->ny = m->nyproc;
    c->per = s->pe.pes;
    c->rows = c->per / c->nx;
    c->lo = s->pe.base;
    MP2_ASSERT(c->per * (uint32_t)c->size == m->pes && c->lo == c->per * (uint32_t)c->rank);
    if (c->rank == 0) {
        c->arb = net_new(m);
        c->gtarget = mp2_malloc((size_t)m->pes * sizeof *c->gtarget);
        c->gact = mp2_malloc(m->pes);
    }
    size_t K = (size_t)c->size;
    c->scount = mp2_calloc(K, sizeof *c->scount);
    c->sdispl = mp2_calloc(K, sizeof *c->sdispl);
    c->rcount = mp2_calloc(K, sizeof *c->rcount);
    c->rdispl = mp2_calloc(K, sizeof *c->rdispl);
    c->cur = mp2_calloc(K, sizeof *c->cur);
    c->mark = mp2_calloc(c->per, sizeof *c->mark);
    c->smark = mp2_calloc(c->per, sizeof *c->smark);
    c->scnt = mp2_calloc(c->per, sizeof *c->scnt);
    c->fbuf = mp2_malloc((size_t)c->per * sizeof *c->fbuf);
    c->fhave = mp2_malloc(c->per);
    c->gactive = m->pes; /* every PE starts active */
    c->gvalid = s->pe.nactive == s->pe.pes;
    c->par.ctx = c;
    c->par.net_exec = par_net_exec;
    c->par.active = par_active;
    c->par.flush = par_flush;
    c->par.agree = par_agree;
    s->par = &c->par;
    return c;
}

void mpi_detach(mpi_ctx *c)
{
    if (!c)
        return;
    net_free(c->arb);
    free(c->gtarget);
    free(c->gact);
    free(c->scount);
    free(c->sdispl);
    free(c->rcount);
    free(c->rdispl);
    free(c->cur);
    free(c->sbuf);
    free(c->rbuf);
    free(c->xbuf);
    free(c->ybuf);
    free(c->mark);
    free(c->smark);
    free(c->scnt);
    free(c->hkey);
    free(c->hbytes);
    free(c->fbuf);
    free(c->fhave);
    free(c->vec);
    free(c);
}

double mpi_seconds(const mpi_ctx *c) { return c->seconds; }
uint64_t mpi_calls(const mpi_ctx *c) { return c->calls; }
void mpi_add_seconds(mpi_ctx *c, double sec) { c->seconds += sec; }
