/* gen_balance.c — the static load-balancing preprocess as its own trace (PREFIX.balance.trace
 * and PREFIX.balance.pmem): the machine moves octree node records between X-net neighbours
 * until the loads are even, so its iterations and simulated time can be set beside the
 * paper's ("30 s for 128³, 1.9 min for 256³"; "10,000–16,000 iterations on 16K").
 *
 * It performs render/balance.c's algorithm (the host plan the frame trace starts from), step
 * for step, so the node lists it leaves equal the host plan's:
 *
 *   phase 1, dimension exchange (the paper: find max and min, send nodes to neighbours,
 *   iterate): while max − min > 1 and some node moved in the last 4 iterations —
 *     iteration i pairs PEs along x (i even) or y (i odd); a PE whose coordinate has parity
 *     (i/2) mod 2 pairs with its +1 neighbour, the others with their −1 neighbour; the more
 *     loaded of a pair sends ⌊difference/2⌋ records from the end of its list over the X-net
 *     (each PE's list starts in descending level, so the end holds its smallest nodes, whose
 *     bricks carry the least volume data; the frame sorts the lists by level afterwards).
 *   phase 2, the path: along the boustrophedon path through the grid (even rows west to east,
 *     odd rows east to west, rows joined north–south), edge i carries prefix load − prefix
 *     target (target: ⌊(i+1)·total/P⌋, computed with scanadd and a router fetch of the row
 *     total); each iteration every PE first serves its backward edge, then its forward edge,
 *     from the end of its list, receives from behind and then from ahead (staged, then
 *     appended), until no edge carries anything.
 *
 * Its .output is the load map after balancing, one pixel per PE (node count, at most 255);
 * PREFIX.balance.native.png is the host plan's map, so the simulated preprocess is checked
 * like a frame.
 *
 * PE memory: CNT (node count), ITER (phase-1 and total iterations, written at the end on every
 * PE), IMG (the load-map pixel), NODES (11-byte records, the build capacity of the frame trace), IN (records received in
 * one path iteration). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/emit.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "gen_internal.h"

typedef struct bal_gen {
    gen_ctx *g;
    uint32_t a_cnt, a_iter, a_img, a_nodes, a_in, cap;
} bal_gen;

/* ACU loop for (sj = 0; sj < sn; sj++) with sn an ACU register. */
typedef struct sloop {
    int sj, st;
    const char *top, *done;
} sloop;

static void sloop_begin(emit_t *e, sloop *lp, int sn, const char *name)
{
    lp->sj = emit_sreg(e);
    lp->st = emit_sreg(e);
    emit_si(e, OP_sli, lp->sj, 0);
    lp->top = emit_label(e, name);
    lp->done = emit_label(e, "done");
    emit_place(e, lp->top);
    emit_sss(e, OP_slt, lp->st, lp->sj, sn);
    emit_sl(e, OP_bz, lp->st, lp->done);
}

static void sloop_end(emit_t *e, sloop *lp)
{
    emit_ssi(e, OP_saddi, lp->sj, lp->sj, 1);
    emit_l(e, OP_jmp, lp->top);
    emit_place(e, lp->done);
    emit_sfree(e, lp->sj);
    emit_sfree(e, lp->st);
}

/* Load the 12 bytes at base + off (one record and the next record's first byte) into w. */
static void load_rec(emit_t *e, int addr, uint32_t base, int w[3])
{
    for (int k = 0; k < 3; k++)
        emit_rri(e, OP_ldx32, w[k], addr, (int32_t)base + 4 * k);
}

static void store_rec(emit_t *e, int addr, uint32_t base, const int w[3])
{
    for (int k = 0; k < 3; k++)
        emit_rri(e, OP_stx32, w[k], addr, (int32_t)base + 4 * k);
}

/* dst = src of the neighbour in direction dir (a per-PE mp2_dir in a register; PEs whose dir
 * is none of n e s w receive nothing). */
static void xget_var(emit_t *e, int dst, int src, int dir, int m)
{
    static const mp2_dir d4[4] = {DIR_N, DIR_E, DIR_S, DIR_W};
    for (int k = 0; k < 4; k++) {
        emit_rri(e, OP_eqi, m, dir, (int32_t)d4[k]);
        emit_r(e, OP_if, m);
        emit_rrdi(e, OP_xget, dst, src, d4[k], 1);
        emit_none(e, OP_endif);
    }
}

/* Phase 1, one iteration with pairing along axis (0 x, 1 y) and parity ph. */
static void exchange_body(bal_gen *b, emit_t *e, int len, int axis, int ph, int smoved)
{
    emit_stage(e, "LB preprocess 1: pair with a neighbour along %c (parity %d), exchange counts",
               "xy"[axis], ph);
    int c = emit_reg(e), low = emit_reg(e), pl = emit_reg(e), t = emit_reg(e),
        kout = emit_reg(e), kin = emit_reg(e), addr = emit_reg(e), w[3], m = emit_reg(e);
    for (int k = 0; k < 3; k++)
        w[k] = emit_reg(e);
    mp2_dir up = axis == 0 ? DIR_E : DIR_S, down = axis == 0 ? DIR_W : DIR_N;
    emit_r(e, axis == 0 ? OP_ixproc : OP_iyproc, c);
    emit_rri(e, OP_andi, c, c, 1);
    emit_rri(e, OP_eqi, low, c, ph);
    emit_rrdi(e, OP_xget, pl, len, up, 1);
    emit_rrdi(e, OP_xget, t, len, down, 1);
    emit_rrrr(e, OP_sel, pl, low, pl, t);
    emit_stage(e, "LB preprocess 1: the more loaded sends half the difference");
    emit_rrr(e, OP_sub, t, len, pl);
    emit_rri(e, OP_gei, c, t, 2);
    emit_rri(e, OP_srai, kout, t, 1);
    emit_ri(e, OP_li, m, 0);
    emit_rrrr(e, OP_sel, kout, c, kout, m);
    emit_rr(e, OP_neg, t, t);
    emit_rri(e, OP_gei, c, t, 2);
    emit_rri(e, OP_srai, kin, t, 1);
    emit_rrrr(e, OP_sel, kin, c, kin, m);
    int smax = emit_sreg(e);
    emit_sr(e, OP_rmax, smax, kout);
    emit_ss(e, OP_smov, smoved, smax);
    emit_stage(e, "LB preprocess 1: move node records over the X-net, one per step");
    sloop lp;
    sloop_begin(e, &lp, smax, "xrec");
    /* senders: record len − kout + j */
    emit_rrr(e, OP_sub, addr, len, kout);
    emit_rs(e, OP_lis, t, lp.sj);
    emit_rrr(e, OP_add, addr, addr, t);
    emit_rri(e, OP_muli, addr, addr, NR_BYTES);
    emit_rrr(e, OP_lt, c, t, kout);
    emit_r(e, OP_if, c);
    load_rec(e, addr, b->a_nodes, w);
    emit_none(e, OP_endif);
    /* receivers: from the partner, appended at len + j */
    emit_rrr(e, OP_lt, c, t, kin);
    emit_r(e, OP_if, c);
    emit_rrr(e, OP_add, addr, len, t);
    emit_rri(e, OP_muli, addr, addr, NR_BYTES);
    emit_r(e, OP_if, low);
    for (int k = 0; k < 3; k++)
        emit_rrdi(e, OP_xget, w[k], w[k], up, 1);
    emit_none(e, OP_else);
    for (int k = 0; k < 3; k++)
        emit_rrdi(e, OP_xget, w[k], w[k], down, 1);
    emit_none(e, OP_endif);
    store_rec(e, addr, b->a_nodes, w);
    emit_none(e, OP_endif);
    sloop_end(e, &lp);
    emit_stage(e, "LB preprocess 1: new counts");
    emit_rrr(e, OP_sub, len, len, kout);
    emit_rrr(e, OP_add, len, len, kin);
    emit_sfree(e, smax);
    emit_free(e, c), emit_free(e, low), emit_free(e, pl), emit_free(e, t), emit_free(e, kout);
    emit_free(e, kin), emit_free(e, addr), emit_free(e, m);
    for (int k = 0; k < 3; k++)
        emit_free(e, w[k]);
}

static void program(bal_gen *b, emit_t *e)
{
    const lay_t *l = b->g->l;
    uint32_t pes = l->pes;
    int zero = emit_sreg(e), si = emit_sreg(e), sidle = emit_sreg(e), smx = emit_sreg(e),
        smn = emit_sreg(e), st = emit_sreg(e), smoved = emit_sreg(e), si1 = emit_sreg(e);
    int len = emit_reg(e);
    emit_stage(e, "LB preprocess: node count of the PE (Fig. 6: load balance among near neighbors)");
    emit_n(e, OP_region, "balance");
    emit_si(e, OP_sli, zero, 0);
    emit_si(e, OP_sli, si, 0);
    emit_si(e, OP_sli, sidle, 0);
    emit_rsi(e, OP_ld32, len, zero, (int32_t)b->a_cnt);
    emit_n(e, OP_region, "exchange");
    const char *top = emit_label(e, "exchange"), *p2 = emit_label(e, "path");
    const char *body[4];
    for (int k = 0; k < 4; k++)
        body[k] = emit_label(e, "pairing");
    emit_place(e, top);
    emit_stage(e, "LB preprocess 1: find the maximum and minimum loads (reductions)");
    emit_sr(e, OP_rmax, smx, len);
    emit_sr(e, OP_rmin, smn, len);
    emit_sss(e, OP_ssub, st, smx, smn);
    emit_ssi(e, OP_slti, st, st, 2);
    emit_sl(e, OP_bnz, st, p2);
    emit_ssi(e, OP_slti, st, sidle, 4);
    emit_sl(e, OP_bz, st, p2);
    emit_ssi(e, OP_sandi, st, si, 3);
    for (int k = 1; k < 4; k++) {
        emit_ssi(e, OP_seqi, smoved, st, k);
        emit_sl(e, OP_bnz, smoved, body[k]);
    }
    for (int k = 0; k < 4; k++) {
        emit_place(e, body[k]);
        exchange_body(b, e, len, k & 1, (k >> 1) & 1, smoved);
        const char *next = emit_label(e, "counted");
        emit_stage(e, "LB preprocess 1: iterations without a move");
        emit_ssi(e, OP_saddi, si, si, 1);
        emit_ssi(e, OP_saddi, sidle, sidle, 1);
        emit_sl(e, OP_bz, smoved, next);
        emit_si(e, OP_sli, sidle, 0);
        emit_place(e, next);
        emit_l(e, OP_jmp, top);
    }
    emit_place(e, p2);
    emit_stage(e, "LB preprocess 2: position on the path and the directions along it");
    emit_n(e, OP_endregion, "exchange");
    emit_ss(e, OP_smov, si1, si);

    /* ---- phase 2: the boustrophedon path ---- */
    emit_n(e, OP_region, "path");
    int x = emit_reg(e), y = emit_reg(e), odd = emit_reg(e), t = emit_reg(e), u = emit_reg(e),
        fdir = emit_reg(e), bdir = emit_reg(e), pos = emit_reg(e), nf = emit_reg(e),
        m = emit_reg(e);
    uint32_t lg = gen_ilog2(l->gx);
    emit_r(e, OP_ixproc, x);
    emit_r(e, OP_iyproc, y);
    emit_rri(e, OP_andi, odd, y, 1);
    /* pos = y·gx + (odd ? gx − 1 − x : x) */
    emit_rr(e, OP_neg, t, x);
    emit_rri(e, OP_addi, t, t, (int32_t)l->gx - 1);
    emit_rrrr(e, OP_sel, t, odd, t, x);
    emit_rri(e, OP_shli, pos, y, (int32_t)lg);
    emit_rrr(e, OP_add, pos, pos, t);
    /* along the row: forward E on even rows, W on odd; at the row's end S (none for the last);
     * backward the opposite, N at the row's start (none for the first) */
    emit_rri(e, OP_eqi, u, t, (int32_t)l->gx - 1);           /* last in its row */
    emit_ri(e, OP_li, fdir, DIR_E);
    emit_ri(e, OP_li, m, DIR_W);
    emit_rrrr(e, OP_sel, fdir, odd, m, fdir);
    emit_ri(e, OP_li, m, DIR_S);
    emit_rrrr(e, OP_sel, fdir, u, m, fdir);
    emit_rri(e, OP_eqi, u, pos, (int32_t)pes - 1);
    emit_ri(e, OP_li, m, -1);
    emit_rrrr(e, OP_sel, fdir, u, m, fdir);
    emit_rri(e, OP_eqi, u, t, 0);                            /* first in its row */
    emit_ri(e, OP_li, bdir, DIR_W);
    emit_ri(e, OP_li, m, DIR_E);
    emit_rrrr(e, OP_sel, bdir, odd, m, bdir);
    emit_ri(e, OP_li, m, DIR_N);
    emit_rrrr(e, OP_sel, bdir, u, m, bdir);
    emit_rri(e, OP_eqi, u, pos, 0);
    emit_ri(e, OP_li, m, -1);
    emit_rrrr(e, OP_sel, bdir, u, m, bdir);

    emit_stage(e, "LB preprocess 2: prefix load along the path (scanadd, row total by router)");
    int stot = emit_sreg(e), sq = emit_sreg(e), sr = emit_sreg(e);
    emit_sr(e, OP_radd, stot, len);
    emit_rr(e, OP_scanadd, t, len);                   /* row-major inclusive prefix */
    emit_rri(e, OP_shli, u, y, (int32_t)lg);
    emit_rri(e, OP_addi, u, u, (int32_t)l->gx - 1);   /* the row's last PE */
    emit_rrr(e, OP_rfetch, u, u, t);                  /* its prefix: the rows so far */
    /* odd rows: prefix(previous row's end) + prefix(row end) − prefix(pe) + len(pe) */
    emit_rrr(e, OP_sub, u, u, t);
    emit_rrr(e, OP_add, u, u, len);
    emit_r(e, OP_if, odd);
    emit_rri(e, OP_shli, m, y, (int32_t)lg);
    emit_rri(e, OP_addi, m, m, -1);
    emit_rrr(e, OP_rfetch, m, m, t);
    emit_rrr(e, OP_add, u, u, m);
    emit_none(e, OP_endif);
    emit_rrrr(e, OP_sel, t, odd, u, t);
    emit_stage(e, "LB preprocess 2: target (i+1)·total/P = (i+1)·q + (i+1)·r/P; edge need");
    emit_ssi(e, OP_sshri, sq, stot, (int32_t)gen_ilog2(pes));
    emit_ssi(e, OP_sandi, sr, stot, (int32_t)pes - 1);
    emit_rri(e, OP_addi, u, pos, 1);
    emit_rs(e, OP_lis, m, sr);
    emit_rrr(e, OP_mul, m, m, u);
    emit_rri(e, OP_shri, m, m, (int32_t)gen_ilog2(pes));
    emit_rrr(e, OP_sub, nf, t, m);
    emit_rs(e, OP_lis, m, sq);
    emit_rrr(e, OP_mul, m, m, u);
    emit_rrr(e, OP_sub, nf, nf, m);
    emit_rri(e, OP_eqi, u, pos, (int32_t)pes - 1);
    emit_ri(e, OP_li, m, 0);
    emit_rrrr(e, OP_sel, nf, u, m, nf);
    emit_sfree(e, stot), emit_sfree(e, sq), emit_sfree(e, sr);
    emit_free(e, x), emit_free(e, y), emit_free(e, odd), emit_free(e, pos);

    int kb = emit_reg(e), kf = emit_reg(e), rf = emit_reg(e), rb = emit_reg(e),
        base = emit_reg(e), addr = emit_reg(e), c = emit_reg(e), w[3], v[3];
    for (int k = 0; k < 3; k++)
        w[k] = emit_reg(e), v[k] = emit_reg(e);
    const char *ptop = emit_label(e, "pathiter"), *pdone = emit_label(e, "pathdone");
    emit_place(e, ptop);
    emit_stage(e, "LB preprocess 2: while some edge of the path still carries nodes");
    emit_rri(e, OP_nei, c, nf, 0);
    emit_sr(e, OP_gor, st, c);
    emit_sl(e, OP_bz, st, pdone);
    emit_stage(e, "LB preprocess 2: serve the backward edge, then the forward edge");
    emit_ri(e, OP_li, u, 0);
    xget_var(e, u, nf, bdir, m);                      /* need of the backward edge */
    emit_rr(e, OP_neg, u, u);
    emit_rri(e, OP_maxi, u, u, 0);
    emit_rrr(e, OP_min, kb, u, len);
    emit_rrr(e, OP_sub, u, len, kb);
    emit_rri(e, OP_maxi, kf, nf, 0);
    emit_rrr(e, OP_min, kf, kf, u);
    emit_ri(e, OP_li, rf, 0);
    emit_ri(e, OP_li, rb, 0);
    xget_var(e, rf, kf, bdir, m);                     /* what comes from behind */
    xget_var(e, rb, kb, fdir, m);                     /* what comes from ahead */
    emit_rrr(e, OP_sub, base, len, kb);
    emit_rrr(e, OP_sub, base, base, kf);
    for (int stream = 0; stream < 2; stream++) {
        int kout = stream ? kb : kf, kin = stream ? rb : rf, from = stream ? fdir : bdir;
        emit_stage(e, "LB preprocess 2: records %s over the X-net, one per step",
                   stream ? "backward (from ahead)" : "forward (from behind)");
        int smax = emit_sreg(e);
        emit_sr(e, OP_rmax, smax, kin);
        sloop lp;
        sloop_begin(e, &lp, smax, stream ? "bwd" : "fwd");
        emit_rs(e, OP_lis, t, lp.sj);
        /* sender: forward records at base + j, backward at len − kb + j */
        if (stream)
            emit_rrr(e, OP_sub, addr, len, kb);
        else
            emit_rr(e, OP_mov, addr, base);
        emit_rrr(e, OP_add, addr, addr, t);
        emit_rri(e, OP_muli, addr, addr, NR_BYTES);
        emit_rrr(e, OP_lt, c, t, kout);
        emit_r(e, OP_if, c);
        load_rec(e, addr, b->a_nodes, w);
        emit_none(e, OP_endif);
        emit_rrr(e, OP_lt, c, t, kin);
        emit_r(e, OP_if, c);
        for (int k = 0; k < 3; k++) /* into v: a receiver may be sending w to another */
            xget_var(e, v[k], w[k], from, m);
        if (stream)
            emit_rrr(e, OP_add, addr, rf, t);
        else
            emit_rr(e, OP_mov, addr, t);
        emit_rri(e, OP_muli, addr, addr, NR_BYTES);
        store_rec(e, addr, b->a_in, v);
        emit_none(e, OP_endif);
        sloop_end(e, &lp);
        emit_sfree(e, smax);
    }
    emit_stage(e, "LB preprocess 2: append what arrived to the list");
    emit_rrr(e, OP_add, u, rf, rb);
    int smax = emit_sreg(e);
    emit_sr(e, OP_rmax, smax, u);
    sloop lp;
    sloop_begin(e, &lp, smax, "append");
    emit_rs(e, OP_lis, t, lp.sj);
    emit_rrr(e, OP_lt, c, t, u);
    emit_r(e, OP_if, c);
    emit_rri(e, OP_muli, addr, t, NR_BYTES);
    load_rec(e, addr, b->a_in, w);
    emit_rrr(e, OP_add, addr, base, t);
    emit_rri(e, OP_muli, addr, addr, NR_BYTES);
    store_rec(e, addr, b->a_nodes, w);
    emit_none(e, OP_endif);
    sloop_end(e, &lp);
    emit_sfree(e, smax);
    emit_stage(e, "LB preprocess 2: new count and what the forward edge still carries");
    emit_rrr(e, OP_add, len, base, u);
    emit_rrr(e, OP_sub, nf, nf, kf);
    emit_rrr(e, OP_add, nf, nf, rb);
    emit_ssi(e, OP_saddi, si, si, 1);
    emit_l(e, OP_jmp, ptop);
    emit_place(e, pdone);
    emit_n(e, OP_endregion, "path");
    emit_stage(e, "LB preprocess: store the count and the iterations");
    emit_rsi(e, OP_st32, len, zero, (int32_t)b->a_cnt);
    emit_rs(e, OP_lis, t, si1);
    emit_rsi(e, OP_st32, t, zero, (int32_t)b->a_iter);
    emit_rs(e, OP_lis, t, si);
    emit_rsi(e, OP_st32, t, zero, (int32_t)b->a_iter + 4);
    emit_stage(e, "LB preprocess: the load map, one pixel per PE (node count, at most 255)");
    emit_rri(e, OP_mini, t, len, 255);
    emit_rsi(e, OP_st8, t, zero, (int32_t)b->a_img);
    emit_n(e, OP_endregion, "balance");
    emit_none(e, OP_halt);
    emit_free(e, kb), emit_free(e, kf), emit_free(e, rf), emit_free(e, rb), emit_free(e, base);
    emit_free(e, addr), emit_free(e, c), emit_free(e, t), emit_free(e, u), emit_free(e, fdir);
    emit_free(e, bdir), emit_free(e, nf), emit_free(e, m), emit_free(e, len);
    for (int k = 0; k < 3; k++)
        emit_free(e, w[k]), emit_free(e, v[k]);
    emit_sfree(e, zero), emit_sfree(e, si), emit_sfree(e, sidle), emit_sfree(e, smx);
    emit_sfree(e, smn), emit_sfree(e, st), emit_sfree(e, smoved), emit_sfree(e, si1);
}

static void put32(uint8_t *m, uint32_t a, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        m[a + (uint32_t)i] = (uint8_t)(v >> (8 * i));
}

/* gen_save's fill: a PE's node count and node records. */
static void balance_fill(const void *ctx, uint32_t pe, uint8_t *m)
{
    const bal_gen *b = ctx;
    const gen_ctx *g = b->g;
    uint32_t n = oct_count(&g->os, pe);
    put32(m, b->a_cnt, n);
    for (uint32_t k = 0; k < n; k++)
        gen_put_record(m + b->a_nodes + k * NR_BYTES,
                       &g->os.node[g->os.first[pe] + n - 1 - k]); /* bal_static's order */
}

int gen_balance(gen_ctx *g, const char *prefix, gen_report *rep)
{
    const lay_t *l = g->l;
    bal_gen b;
    memset(&b, 0, sizeof b);
    b.g = g;
    b.cap = g->ncap;
    size_t plen = strlen(prefix) + 32;
    char *tpath = mp2_malloc(plen), *ppath = mp2_malloc(plen);
    snprintf(tpath, plen, "%s.balance.trace", prefix);
    snprintf(ppath, plen, "%s.balance.pmem", prefix);
    mp2_program p;
    trace_init(&p, tpath);
    emit_t e;
    emit_init(&e, &p, g->o->pmem_bytes);
    int rc = 0;
    int64_t a;
    if ((a = emit_alloc(&e, "node count", 4, 4)) < 0) rc = -1;
    else b.a_cnt = (uint32_t)a;
    if (rc == 0 && (a = emit_alloc(&e, "iterations (exchange, total)", 8, 4)) < 0) rc = -1;
    else b.a_iter = (uint32_t)a;
    if (rc == 0 && (a = emit_alloc(&e, "load map pixel", 1, 4)) < 0) rc = -1;
    else b.a_img = (uint32_t)a;
    if (rc == 0 && (a = emit_alloc(&e, "node list", b.cap * NR_BYTES + 1, 4)) < 0) rc = -1;
    else b.a_nodes = (uint32_t)a;
    if (rc == 0 && (a = emit_alloc(&e, "records received in one path iteration",
                                   b.cap * NR_BYTES + 1, 4)) < 0) rc = -1;
    else b.a_in = (uint32_t)a;
    if (rc == 0) {
        program(&b, &e);
        rc = emit_finish(&e);
    } else {
        emit_finish(&e);
    }
    if (rc == 0) {
        trace_add_meta(&p, "volume", g->vol->spec);
        gen_meta_num(&p, "size", l->n);
        trace_add_meta(&p, "alg", warp_alg_name(g->o->alg));
        gen_meta_num(&p, "threshold", g->o->threshold);
        trace_add_meta(&p, "lb", "static-preprocess");
        gen_meta_num(&p, "pes", l->pes);
        gen_meta_num(&p, "count_addr", b.a_cnt);
        gen_meta_num(&p, "iterations_addr", b.a_iter);
        gen_meta_num(&p, "nodes_addr", b.a_nodes);
        gen_meta_num(&p, "host_iterations", g->plan.iterations);
        p.output = (mp2_output){1, l->gx, l->gy, b.a_img, PIX_U8, 1, 1, 0, 1, 1};
        rc = gen_save(&p, l->pes, e.pmem_top, balance_fill, &b, tpath, ppath);
        if (rc == 0) {
            /* the host plan's load map, what the trace's .output must reproduce */
            uint8_t *map = mp2_malloc(l->pes);
            for (uint32_t pe = 0; pe < l->pes; pe++)
                map[pe] = (uint8_t)(g->plan.after[pe] > 255 ? 255 : g->plan.after[pe]);
            snprintf(ppath, plen, "%s.balance.native.png", prefix);
            rc = mp2_png_write_gray8(ppath, map, l->gx, l->gy);
            free(map);
        }
        if (rep) {
            rep->balance_insns = p.n;
            rep->balance_pmem = e.pmem_top;
        }
    }
    trace_free(&p);
    free(tpath);
    free(ppath);
    return rc;
}
