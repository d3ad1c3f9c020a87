/* gen_octree.c — the warp stage of the octree variants (wzo, wto): the paper's Fig. 6 as
 * MP-2 instructions.
 *
 * Each PE's node list lies in its PMEM (NODES), one 11-byte record per node (gen_internal.h:
 * home PE, level, local corner x y z, value, Morton code), in the order the PE processes them
 * (sorted by level, as the paper sorts them; after static balancing, the balanced lists
 * sorted by level again, stably).  Static or no balancing, the paper's Fig. 6 as written
 * (node_loop, GEN_LOOP_LIST):
 *
 *   while (any PE has a node left)            global OR of (index < list end) feeding bz
 *     [PEs with no node left sit masked]
 *     pi = node corner + (2^level - 1)/2        pointRepresentedByNode
 *     pi' = M pi;  p = T^-1 pi'                 gen_assign, gen_recon
 *     value = interpolate(p)                    gen_resample (the f32 sequence of sample.h)
 *     for j < 8^level (global OR)               for all 3D voxels pi_i of the node: plural,
 *       pi_i' = M pi_i; send(value, pi_i')      as long as the largest node of the step
 *
 * --node-loop level (GEN_LOOP_LEVEL) runs one such while per level instead, each to the end of
 * that level in the sorted list, with the voxels of a level-L node stepped by ACU loops (2^L per
 * axis) and a level-0 node sending to the pi' it has.  Dynamic balancing keeps one loop over
 * the PE's remaining nodes of any level, with the plural voxel loop.
 *
 * Voxels for the interpolation come from the PE's stored block when the node's home is the
 * PE itself.  Static balancing moves each node with its voxel data ("Load balancing is
 * performed by exchanging nodes and volume data among neighbors", Sect. 3): a node owned
 * away from its home carries a brick, its voxels with the ghost layer ((2^level + 2G)^3
 * bytes, in BRICK at the offset BOFF gives), and one address formula with strides chosen by a
 * select reads either source, so there is no SIMD branch and no router in the frame.  With
 * dynamic balancing the taker reads the voxels from the home PE's stored block through the
 * router (rldx8), under a plural if/else so both paths are issued: "dynamic load balancing
 * drove the communication costs higher than the improved efficiences in redistributed work"
 * (Sect. 6).  Empty space sends nothing; margin processors run only where their sample reads
 * a non-empty voxel (render/warp.c, margin_pass), and without dynamic balancing they run at
 * the head of the node loop as level-0 records of their own (gen_oct_place_margins),
 * right-aligned before the list, so the loop starts at minus their count (OCON).  A record's
 * local corner is stored plus NR_BIAS, so a margin processor's corner, outside the cube, fits
 * its bytes; the frame subtracts the bias where it adds the home block's origin.
 *
 * Dynamic balancing (--lb dynamic) replaces the node loop by rounds: in each round PEs with no
 * node left read their 8 X-net neighbours' remaining counts, ask the most loaded for N nodes
 * (fewer — half of what it has — when it has no more than N), donors grant requests in
 * direction order from the end of their remaining lists and publish the grants in PMEM, the
 * takers fetch grant and records through the router; then every PE with a node left
 * processes one. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/emit.h"
#include "mp2/util.h"
#include "gen_internal.h"

/* Stable counting sort of every PE's list by node level. */
static void sort_by_level(gen_ctx *g)
{
    uint32_t nl = g->os.max_level + 1, *tmp = mp2_calloc(g->os.nnodes ? g->os.nnodes : 1,
                                                         sizeof *tmp);
    for (uint32_t pe = 0; pe < g->l->pes; pe++) {
        uint32_t k0 = g->plan.first[pe], k1 = g->plan.first[pe + 1], at = 0;
        for (uint32_t lv = 0; lv < nl; lv++)
            for (uint32_t k = k0; k < k1; k++)
                if (g->os.node[g->plan.list[k]].level == lv)
                    tmp[at++] = g->plan.list[k];
        MP2_ASSERT(at == k1 - k0);
        memcpy(g->plan.list + k0, tmp, at * sizeof *tmp);
    }
    free(tmp);
}

void gen_oct_plan(gen_ctx *g)
{
    const lay_t *l = g->l;
    if (g->o->lb == 1)
        bal_static(&g->os, l, &g->plan);
    else
        bal_none(&g->os, l, &g->plan);
    /* "sort nodes locally by octree level" (Fig. 6, after "load balance among near
     * neighbors"): each PE's balanced list, stably by level, so the frame's node loop can run
     * one level at a time (node_loop).  The build leaves each PE's own list sorted already. */
    if (g->o->lb == 1)
        sort_by_level(g);
}

/* The margin processors in the node loop.  "The load is balanced in terms of number of nodes
 * per PE and thus the maximum number of interpolation is minimized on a SIMD architecture"
 * (Fig. 11): a margin processor is one more interpolation, so it runs as one more level-0
 * record at the head of the node loop (of its level-0 phase, --node-loop level), on a PE the
 * balanced lists leave short of the longest, in a step the loop takes anyway.  A separate
 * margin loop adds as many steps as the most margin processors any PE holds, whatever their
 * count over all PEs (at 64³ on 16K, 13 margin processors in all made 4 margin steps beside 4
 * node steps), so the frame's time followed the view.  First choice: the least loaded PE
 * whose stored block holds the voxels the sample reads.  When all of those are as loaded as
 * the most loaded PE, with static balancing the least loaded PE of the machine takes it (the
 * router does not care about distance) and fetches the voxels the sample reads from their
 * owners through the router into a brick at the start of the warp stage (the margins depend
 * on the view: the front end computes them per view, like the shear tables; the balanced
 * lists do not, so their voxels cannot travel with the preprocess as a node's brick does).
 * A record's corner is local to its home block plus NR_BIAS, so a margin processor's,
 * outside the cube, fits the same bytes; one that fits neither way stays in the margin loop
 * (finish_margins). */
void gen_oct_place_margins(gen_ctx *g)
{
    const lay_t *l = g->l;
    uint32_t *load = mp2_calloc(l->pes, sizeof *load), *pe_of = mp2_calloc(g->mtotal ? g->mtotal : 1,
                                                                          sizeof *pe_of);
    uint32_t *home_of = mp2_calloc(g->mtotal ? g->mtotal : 1, sizeof *home_of);
    uint32_t lmax = 0;
    /* the steps a PE's list takes: the whole list in the paper's loop, its level-0 part in
     * the per-level loop's level-0 phase */
    int level0 = g->o->node_loop == GEN_LOOP_LEVEL;
    for (uint32_t pe = 0; pe < l->pes; pe++) {
        for (uint32_t k = g->plan.first[pe]; k < g->plan.first[pe + 1]; k++)
            if (!level0 || g->os.node[g->plan.list[k]].level == 0)
                load[pe]++;
        if (load[pe] > lmax)
            lmax = load[pe];
    }
    /* the PEs in order of load, lowest first (water filling: level t, then t + 1, ...) */
    uint32_t *ring = mp2_calloc(l->pes, sizeof *ring), nring = 0, at = 0, t = 0, built = 0;
    g->ncount = mp2_calloc(l->pes, sizeof *g->ncount);
    g->nfirst = mp2_calloc(l->pes + 1, sizeof *g->nfirst);
    g->nfetch = mp2_calloc(l->pes, sizeof *g->nfetch);
    uint32_t *lcount = mp2_calloc(l->pes, sizeof *lcount);
    for (uint32_t pe = 0; pe < l->pes; pe++)
        for (uint32_t m = g->mfirst[pe]; m < g->mfirst[pe + 1]; m++) {
            const int32_t *q = g->mq[m];
            uint32_t lo[3], hi[3], best = UINT32_MAX, bl = UINT32_MAX;
            if (gen_sample_blocks(g, q, lo, hi))
                for (uint32_t bz = lo[2]; bz <= hi[2]; bz++)
                    for (uint32_t by = lo[1]; by <= hi[1]; by++)
                        for (uint32_t bx = lo[0]; bx <= hi[0]; bx++) {
                            uint32_t b[3] = {bx, by, bz}, c = lay_pe_of_block(l, bx, by, bz);
                            int fits = 1;
                            for (int a = 0; a < 3; a++) {
                                int32_t r = q[a] - (int32_t)(b[a] * l->bs[a]) + NR_BIAS;
                                fits &= r >= 0 && r <= 255;
                            }
                            if (fits && load[c] < bl)
                                bl = load[c], best = c;
                        }
            uint32_t home = best;
            if (g->o->lb == 1 && (best == UINT32_MAX || bl >= lmax)) {
                /* a brick around q (its corner q - G, edge 1 + 2G) must hold the sample's
                 * voxels; the record's home is the PE of the nearest block */
                int32_t c[3], ok = 1;
                uint32_t h = lay_pe_of_voxel(l, q), hb[3];
                gen_sample_cell(g, q, c);
                lay_block_of_pe(l, h, hb);
                for (int a = 0; a < 3; a++) {
                    int32_t r = q[a] - (int32_t)(hb[a] * l->bs[a]) + NR_BIAS;
                    ok &= c[a] >= q[a] - g->G && c[a] + (g->tri ? 1 : 0) <= q[a] + g->G &&
                          r >= 0 && r <= 255;
                }
                uint32_t far = UINT32_MAX;
                while (ok && far == UINT32_MAX) {
                    while (at == nring) {
                        t += built;
                        built = 1;
                        nring = at = 0;
                        for (uint32_t p2 = 0; p2 < l->pes; p2++)
                            if (load[p2] == t)
                                ring[nring++] = p2;
                    }
                    uint32_t c2 = ring[at++];
                    if (load[c2] == t && c2 != h)
                        far = c2;
                }
                if (ok && load[far] < bl) {
                    best = far;
                    home = h;
                    g->nfetch[far]++;
                }
            }
            pe_of[m] = best;
            home_of[m] = home;
            if (best == UINT32_MAX) {
                lcount[pe]++;
                continue;
            }
            load[best]++;
            g->ncount[best]++;
        }
    for (uint32_t pe = 0; pe < l->pes; pe++) {
        g->nfirst[pe + 1] = g->nfirst[pe] + g->ncount[pe];
        if (g->ncount[pe] > g->nmax)
            g->nmax = g->ncount[pe];
        if (g->nfetch[pe] > g->nfmax)
            g->nfmax = g->nfetch[pe];
    }
    g->ntotal = g->nfirst[l->pes];
    g->nq = mp2_calloc(g->ntotal ? g->ntotal : 1, sizeof *g->nq);
    g->nhome = mp2_calloc(g->ntotal ? g->ntotal : 1, sizeof *g->nhome);
    /* the rest stay in the margin loop */
    uint32_t *first = mp2_calloc(l->pes + 1, sizeof *first);
    for (uint32_t pe = 0; pe < l->pes; pe++)
        first[pe + 1] = first[pe] + lcount[pe];
    int32_t (*rest)[3] = mp2_calloc(first[l->pes] ? first[l->pes] : 1, sizeof *rest);
    memset(g->ncount, 0, l->pes * sizeof *g->ncount);
    memset(lcount, 0, l->pes * sizeof *lcount);
    for (uint32_t pe = 0; pe < l->pes; pe++)
        for (uint32_t m = g->mfirst[pe]; m < g->mfirst[pe + 1]; m++) {
            uint32_t to = pe_of[m];
            if (to == UINT32_MAX) {
                memcpy(rest[first[pe] + lcount[pe]++], g->mq[m], sizeof *rest);
                continue;
            }
            uint32_t j = g->nfirst[to] + g->ncount[to]++;
            memcpy(g->nq[j], g->mq[m], sizeof *g->nq);
            g->nhome[j] = home_of[m];
        }
    free(g->mcount), free(g->mfirst), free(g->mq), free(load), free(pe_of), free(home_of);
    free(ring);
    g->mcount = lcount, g->mfirst = first, g->mq = rest;
    g->mtotal = first[l->pes];
}

void gen_oct_measure(gen_ctx *g)
{
    const lay_t *l = g->l;
    /* The list must hold the whole block while the octree is built on the PE (every voxel is
     * a node before condensation: the paper's memory limit), and every list it holds later. */
    uint32_t cap = l->bs[0] * l->bs[1] * l->bs[2];
    if (g->plan.sa.max > cap)
        cap = g->plan.sa.max;
    if (g->plan.sb.max > cap)
        cap = g->plan.sb.max;
    if (g->o->lb == 2 && g->o->dyn_take > cap)
        cap = g->o->dyn_take;
    g->ncap = cap;
    /* Static balancing moves each node with its voxel data (Sect. 3: "Load balancing is
     * performed by exchanging nodes and volume data among neighbors"): a node owned away
     * from its home gets a brick on its owner, offsets in list order. */
    g->bmax = 0;
    if (g->o->lb == 1) {
        g->boff = mp2_calloc(g->os.nnodes ? g->os.nnodes : 1, sizeof *g->boff);
        for (uint32_t pe = 0; pe < l->pes; pe++) {
            uint32_t at = 0;
            for (uint32_t k = g->plan.first[pe]; k < g->plan.first[pe + 1]; k++) {
                const oct_node *nd = &g->os.node[g->plan.list[k]];
                if (nd->home == pe)
                    continue;
                uint32_t side = (1u << nd->level) + 2 * (uint32_t)g->G;
                g->boff[k] = at;
                at += side * side * side;
            }
            if (at > g->bmax)
                g->bmax = at;
        }
        /* the fetched margin records' bricks follow (gen_oct_place_margins) */
        uint32_t side = 1 + 2 * (uint32_t)g->G;
        g->mbrick0 = g->bmax;
        g->bmax += g->nfmax * side * side * side;
    }
}

void gen_oct_free(gen_ctx *g)
{
    if (g->os.first)
        oct_free(&g->os);
    if (g->plan.first)
        bal_free(&g->plan);
    free(g->boff);
}

int gen_oct_layout(gen_ctx *g, emit_t *e)
{
    int64_t a;
    if ((a = emit_alloc(e, "octree constants (node count, end of each level in the list)",
                        OCON_BYTES + 4 * (g->os.max_level + 1), 4)) < 0)
        return -1;
    g->a_ocon = (uint32_t)a;
    if (g->o->lb == 2) {
        if ((a = emit_alloc(e, "dynamic balancing grants (8 neighbours)", 64, 4)) < 0)
            return -1;
        g->a_dyn = (uint32_t)a;
    }
    /* the margin processors the node loop runs (gen_oct_place_margins), right-aligned just
     * before the list so the node loop (its level-0 phase) runs through them into the list */
    if (g->nmax && emit_alloc(e, "margin processors of the node loop (11-byte records)",
                              g->nmax * NR_BYTES, 4) < 0)
        return -1;
    /* 11 bytes per node; 1 byte more so a 32-bit router load of a record's last 3 bytes stays
     * inside the area */
    if ((a = emit_alloc(e, "octree node list (11 bytes per node, build capacity)",
                        g->ncap * NR_BYTES + 1, 4)) < 0)
        return -1;
    g->a_nodes = (uint32_t)a;
    if (g->o->lb == 1) {
        /* the margin records' brick offsets, right-aligned before the list's (as the records) */
        if (g->nmax && emit_alloc(e, "brick offsets of the node loop's margin processors",
                                  g->nmax * 2, 4) < 0)
            return -1;
        if ((a = emit_alloc(e, "brick offsets of the balanced list (u16 per node)",
                            g->ncap * 2, 4)) < 0)
            return -1;
        g->a_boff = (uint32_t)a;
        if ((a = emit_alloc(e, "bricks: voxels of the nodes moved here, with ghost layer",
                            g->bmax ? g->bmax : 1, 4)) < 0)
            return -1;
        g->a_brick = (uint32_t)a;
        if (g->nfmax) {
            if ((a = emit_alloc(e, "margin processors' voxel fetches (source PE, address, target)",
                                g->nfmax * MF_SLOT, 4)) < 0)
                return -1;
            g->a_mfetch = (uint32_t)a;
        }
    }
    return 0;
}

void gen_oct_fill(const gen_ctx *g, uint32_t pe, uint8_t *m)
{
    uint32_t k0 = g->plan.first[pe], k1 = g->plan.first[pe + 1], cnt = k1 - k0;
    m[g->a_ocon + OC_NN] = (uint8_t)cnt;
    m[g->a_ocon + OC_NN + 1] = (uint8_t)(cnt >> 8);
    m[g->a_ocon + OC_NN + 2] = (uint8_t)(cnt >> 16);
    m[g->a_ocon + OC_NN + 3] = (uint8_t)(cnt >> 24);
    uint32_t nm = g->ncount ? g->ncount[pe] : 0, i0 = (uint32_t)-(int32_t)nm,
             r0 = (uint32_t)-(int32_t)(nm * NR_BYTES);
    for (int b = 0; b < 4; b++) {
        m[g->a_ocon + OC_I0 + (uint32_t)b] = (uint8_t)(i0 >> (8 * b));
        m[g->a_ocon + OC_R0 + (uint32_t)b] = (uint8_t)(r0 >> (8 * b));
    }
    if (nm) {
        /* level-0 records of this PE's margin processors, the corner relative to the home's
         * block plus NR_BIAS: home = the PE itself (its stored block holds the voxels), or the
         * PE of the nearest block, the voxels then fetched into a brick (fetch table) */
        const lay_t *l = g->l;
        uint32_t side = 1 + 2 * (uint32_t)g->G, jf = 0, nf = g->nfetch ? g->nfetch[pe] : 0;
        for (int b = 0; b < 4; b++)
            m[g->a_ocon + OC_NF + (uint32_t)b] = (uint8_t)(nf >> (8 * b));
        for (uint32_t j = 0; j < nm; j++) {
            uint8_t *at = m + g->a_nodes - (nm - j) * NR_BYTES;
            const int32_t *q = g->nq[g->nfirst[pe] + j];
            uint32_t home = g->nhome[g->nfirst[pe] + j], hb[3];
            lay_block_of_pe(l, home, hb);
            memset(at, 0, NR_BYTES);
            at[NR_HOME] = (uint8_t)home;
            at[NR_HOME + 1] = (uint8_t)(home >> 8);
            at[NR_LEVEL] = (uint8_t)((home >> 16) << 4);
            for (int a = 0; a < 3; a++)
                at[NR_X + a] = (uint8_t)(q[a] - (int32_t)(hb[a] * l->bs[a]) + NR_BIAS);
            if (home == pe)
                continue;
            uint32_t bo = g->mbrick0 + jf * side * side * side, ba = g->a_boff - (nm - j) * 2;
            m[ba] = (uint8_t)bo;
            m[ba + 1] = (uint8_t)(bo >> 8);
            int32_t c[3];
            gen_sample_cell(g, q, c);
            for (int k = 0; k < (g->tri ? 8 : 1); k++) {
                int32_t v[3] = {c[0] + (k & 1), c[1] + ((k >> 1) & 1), c[2] + ((k >> 2) & 1)};
                uint32_t dst = g->a_brick + bo +
                               ((uint32_t)(v[2] - q[2] + g->G) * side + (uint32_t)(v[1] - q[1] + g->G)) *
                                   side + (uint32_t)(v[0] - q[0] + g->G);
                uint32_t spe = pe, sad = dst;
                if (view_inside(l->n, v)) {
                    uint32_t ob[3];
                    spe = lay_pe_of_voxel(l, v);
                    lay_block_of_pe(l, spe, ob);
                    int32_t d[3];
                    for (int a = 0; a < 3; a++)
                        d[a] = v[a] - (int32_t)(ob[a] * l->bs[a]) + g->G;
                    sad = g->a_vox + ((uint32_t)d[2] * g->E[1] + (uint32_t)d[1]) * g->E[0] + (uint32_t)d[0];
                }
                uint32_t w[3] = {spe, sad, dst}, f = g->a_mfetch + jf * MF_SLOT + (uint32_t)k * MF_CORNER;
                for (int i = 0; i < 3; i++)
                    for (int b = 0; b < 4; b++)
                        m[f + 4 * (uint32_t)i + (uint32_t)b] = (uint8_t)(w[i] >> (8 * b));
            }
            jf++;
        }
    }
    for (uint32_t k = k0; k < k1; k++)
        gen_put_record(m + g->a_nodes + (k - k0) * NR_BYTES, &g->os.node[g->plan.list[k]]);
    for (uint32_t lv = 0, end = 0; lv <= g->os.max_level; lv++) {
        while (k0 + end < k1 && g->os.node[g->plan.list[k0 + end]].level <= lv)
            end++;
        for (int b = 0; b < 4; b++)
            m[g->a_ocon + OC_LEND + 4 * lv + (uint32_t)b] = (uint8_t)(end >> (8 * b));
    }
    if (g->o->lb != 1)
        return;
    const lay_t *l = g->l;
    int32_t n = (int32_t)l->n;
    for (uint32_t k = k0; k < k1; k++) {
        const oct_node *nd = &g->os.node[g->plan.list[k]];
        if (nd->home == pe)
            continue;
        uint32_t b[3], x, y, z;
        lay_block_of_pe(l, nd->home, b);
        oct_unmorton(nd->code, &x, &y, &z);
        int32_t o[3] = {(int32_t)(b[0] * l->bs[0] + x) - g->G, (int32_t)(b[1] * l->bs[1] + y) - g->G,
                        (int32_t)(b[2] * l->bs[2] + z) - g->G};
        int32_t side = (1 << nd->level) + 2 * g->G;
        uint8_t *at = m + g->a_brick + g->boff[k];
        m[g->a_boff + 2 * (k - k0)] = (uint8_t)g->boff[k];
        m[g->a_boff + 2 * (k - k0) + 1] = (uint8_t)(g->boff[k] >> 8);
        for (int32_t dz = 0; dz < side; dz++)
            for (int32_t dy = 0; dy < side; dy++)
                for (int32_t dx = 0; dx < side; dx++, at++) {
                    int32_t q[3] = {o[0] + dx, o[1] + dy, o[2] + dz};
                    if (q[0] >= 0 && q[1] >= 0 && q[2] >= 0 && q[0] < n && q[1] < n && q[2] < n)
                        *at = g->vol->v[vol_index(l->n, (uint32_t)q[0], (uint32_t)q[1],
                                                  (uint32_t)q[2])];
                }
    }
}

/* home = the home PE of the record at NODES + rec: 16 bits, above 64K PEs 4 more from the
 * level byte's high nibble. */
static void gen_load_home(gen_ctx *g, emit_t *e, int home, int rec)
{
    emit_rri(e, OP_ldx16, home, rec, (int32_t)(g->a_nodes + NR_HOME));
    if (g->l->pes > 65536) {
        int t = emit_reg(e);
        emit_rri(e, OP_ldx8, t, rec, (int32_t)(g->a_nodes + NR_LEVEL));
        emit_rri(e, OP_shri, t, t, 4);
        emit_rri(e, OP_shli, t, t, 16);
        emit_rrr(e, OP_or, home, home, t);
        emit_free(e, t);
    }
}

/* One node of the list: the record at NODES + rec (Fig. 6, the body of the while loop).
 * L >= 0: every PE in this phase holds a node of level L (node_loop runs the sorted list one
 * level at a time), so the edge, the brick side and the voxel count are constants the ACU
 * knows, and the voxels of the node are stepped by ACU loops, as the baseline steps its block.
 * A level-0 node is its one voxel: pi_0 = pi, so pi'_0 = M pi is the pi' already computed and
 * the node sends its value there.  L < 0 (dynamic balancing: the PEs' nodes have any level):
 * the level comes from the record and the voxel loop is plural, driven by a global OR. */
static void gen_node(gen_ctx *g, emit_t *e, const gen_regs *R, int rec, int idx, int L)
{
    emit_stage(e, "2.0 octree: read the node record (Fig. 6: currentNode)");
    int lvl = -1, org[3], one = -1, edge = -1, h = -1;
    if (L < 0) {
        lvl = emit_reg(e), one = emit_reg(e), edge = emit_reg(e), h = emit_reg(e);
        emit_rri(e, OP_ldx8, lvl, rec, (int32_t)(g->a_nodes + NR_LEVEL));
        if (g->l->pes > 65536) /* the high nibble holds home PE bits (gen_put_record) */
            emit_rri(e, OP_andi, lvl, lvl, 15);
    }
    for (int a = 0; a < 3; a++) {
        org[a] = emit_reg(e);
        emit_rri(e, OP_ldx8, org[a], rec, (int32_t)(g->a_nodes + NR_X) + a);
    }
    gen_regs H;
    int remote = g->o->lb == 2, brick = g->o->lb == 1, me;
    if (brick) {
        /* The node's voxels are in this PE's stored block (home) or in the brick that came
         * with it (balanced): one address formula, base + ((z - oz) S1 + (y - oy)) S0 +
         * x - ox, with the four chosen by a select, so neither case is a SIMD branch. */
        emit_stage(e, "2.0 octree: where the node's voxels are: stored block, or its brick");
        int home = emit_reg(e), mv = emit_reg(e), t = emit_reg(e), side = emit_reg(e);
        me = emit_reg(e);
        gen_load_home(g, e, home, rec);
        emit_r(e, OP_iproc, me);
        emit_rrr(e, OP_ne, mv, home, me);
        emit_free(e, me);
        for (int a = 0; a < 3; a++) {
            H.o[a] = emit_reg(e);
            H.og[a] = emit_reg(e);
        }
        gen_block_origin(g, e, home, H.o);
        emit_free(e, home);
        g->vbase = emit_reg(e);
        g->vs0 = emit_reg(e);
        g->vs01 = emit_reg(e);
        emit_rri(e, OP_shli, t, idx, 1);
        emit_rri(e, OP_ldx16, t, t, (int32_t)g->a_boff);
        emit_rri(e, OP_addi, t, t, (int32_t)g->a_brick);
        emit_ri(e, OP_li, g->vbase, (int32_t)g->a_vox);
        emit_rrrr(e, OP_sel, g->vbase, mv, t, g->vbase);
        if (L < 0) {
            emit_ri(e, OP_li, t, 1);
            emit_rrr(e, OP_shl, side, t, lvl);
            emit_rri(e, OP_addi, side, side, 2 * g->G);
        } else {
            emit_ri(e, OP_li, side, (1 << L) + 2 * g->G);
        }
        for (int a = 0; a < 3; a++) {
            /* moved: the node's corner (home block origin + local corner) - G */
            emit_rrr(e, OP_add, t, H.o[a], org[a]);
            emit_rri(e, OP_addi, t, t, -g->G - NR_BIAS);
            emit_rrrr(e, OP_sel, H.og[a], mv, t, R->og[a]);
        }
        emit_ri(e, OP_li, g->vs0, (int32_t)g->E[0]);
        emit_rrrr(e, OP_sel, g->vs0, mv, side, g->vs0);
        if (L < 0)
            emit_rrr(e, OP_mul, t, side, side);
        else
            emit_ri(e, OP_li, t, ((1 << L) + 2 * g->G) * ((1 << L) + 2 * g->G));
        emit_ri(e, OP_li, g->vs01, (int32_t)(g->E[0] * g->E[1]));
        emit_rrrr(e, OP_sel, g->vs01, mv, t, g->vs01);
        emit_free(e, mv), emit_free(e, t), emit_free(e, side);
    } else if (remote) {
        emit_stage(e, "2.0 octree: the node's home PE and its block origin (balanced nodes)");
        g->rhome = emit_reg(e);
        g->rflag = emit_reg(e);
        me = emit_reg(e);
        gen_load_home(g, e, g->rhome, rec);
        emit_r(e, OP_iproc, me);
        emit_rrr(e, OP_ne, g->rflag, g->rhome, me);
        emit_free(e, me);
        for (int a = 0; a < 3; a++) {
            H.o[a] = emit_reg(e);
            H.og[a] = emit_reg(e);
        }
        gen_block_origin(g, e, g->rhome, H.o);
        for (int a = 0; a < 3; a++)
            emit_rri(e, OP_addi, H.og[a], H.o[a], -g->G);
    } else {
        H = *R;
    }
    emit_stage(e, "2.0 octree: pi = pointRepresentedByNode(currentNode) (Fig. 6)");
    for (int a = 0; a < 3; a++) {
        emit_rrr(e, OP_add, org[a], org[a], H.o[a]);
        if (L != 0) /* the corner, less the record's bias (level 0: folded into pi below) */
            emit_rri(e, OP_addi, org[a], org[a], -NR_BIAS);
    }
    if (L < 0) {
        emit_ri(e, OP_li, one, 1);
        emit_rrr(e, OP_shl, edge, one, lvl);
        emit_rri(e, OP_addi, h, edge, -1);
        emit_rri(e, OP_shri, h, h, 1);
    }
    int pi[3], p[3], alpha = emit_reg(e), color = emit_reg(e);
    for (int a = 0; a < 3; a++) {
        pi[a] = emit_reg(e);
        if (L < 0)
            emit_rrr(e, OP_add, pi[a], org[a], h);
        else if (L == 0)
            emit_rri(e, OP_addi, pi[a], org[a], -NR_BIAS);
        else
            emit_rri(e, OP_addi, pi[a], org[a], ((1 << L) - 1) / 2);
    }
    /* registers are scarce in the trilinear resampling: give back what can be recomputed */
    if (L < 0)
        emit_free(e, one), emit_free(e, edge), emit_free(e, h);
    if (remote || brick)
        for (int a = 0; a < 3; a++)
            emit_free(e, H.o[a]);
    if (L == 0)
        for (int a = 0; a < 3; a++)
            emit_free(e, org[a]);
    gen_assign(g, e, pi);
    for (int a = 0; a < 3; a++)
        p[a] = emit_reg(e);
    gen_recon(g, e, pi, p);
    gen_resample(g, e, &H, p, alpha, color);
    for (int a = 0; a < 3; a++)
        emit_free(e, p[a]);
    if (L == 0) {
        /* the node's one voxel is pi: send(value, pi') with the pi' computed above */
        gen_out(g, e, pi, alpha, color);
    }
    for (int a = 0; a < 3; a++)
        emit_free(e, pi[a]);
    if (remote) {
        for (int a = 0; a < 3; a++)
            emit_free(e, H.og[a]);
        emit_free(e, g->rhome), emit_free(e, g->rflag);
        g->rhome = g->rflag = -1;
    }
    if (brick) {
        for (int a = 0; a < 3; a++)
            emit_free(e, H.og[a]);
        emit_free(e, g->vbase), emit_free(e, g->vs0), emit_free(e, g->vs01);
        g->vbase = g->vs0 = g->vs01 = -1;
    }
    if (L == 0) {
        emit_free(e, alpha), emit_free(e, color);
        return;
    }
    int fast = g->fast, mid = fast == 1 ? 0 : 1, slow = 3 - fast - mid, q[3];
    if (L > 0) {
        /* for all 3D voxels pi_i of the node: ACU loops over the 2^L edge of each axis, slow
         * axis outermost (the order of the plural loop below) */
        emit_stage(e, "2.0 octree: for all voxels pi_i of the node, 8^level of them (Fig. 6)");
        int32_t ne = 1 << L;
        gen_loop lp[3];
        int ax[3] = {slow, mid, fast}, sv[3], rv = emit_sreg(e);
        for (int i = 0; i < 3; i++) {
            gen_loop_begin(e, &lp[i], i == 0 ? "vs" : i == 1 ? "vm" : "vf", ne);
            sv[ax[i]] = lp[i].s;
        }
        if (g->fast_rev) {
            emit_si(e, OP_sli, rv, ne - 1);
            emit_sss(e, OP_ssub, rv, rv, sv[fast]);
            sv[fast] = rv;
        }
        for (int a = 0; a < 3; a++) {
            q[a] = emit_reg(e);
            emit_rs(e, OP_lis, q[a], sv[a]);
            emit_rrr(e, OP_add, q[a], q[a], org[a]);
        }
        gen_assign(g, e, q);
        gen_out(g, e, q, alpha, color);
        for (int a = 0; a < 3; a++)
            emit_free(e, q[a]);
        emit_stage(e, "2.0 octree: next voxel of the node");
        for (int i = 2; i >= 0; i--)
            gen_loop_end(e, &lp[i]);
        emit_sfree(e, rv);
        for (int a = 0; a < 3; a++)
            emit_free(e, org[a]);
        emit_free(e, alpha), emit_free(e, color);
        return;
    }

    /* for all 3D voxels pi_i of the node: j < 8^level, j = (slow, mid, fast) digits */
    emit_stage(e, "2.0 octree: for all voxels pi_i of the node, 8^level of them (Fig. 6)");
    int nv = emit_reg(e), mask = emit_reg(e), l2 = emit_reg(e), j = emit_reg(e), act = emit_reg(e);
    int s = emit_sreg(e);
    one = emit_reg(e);
    edge = emit_reg(e);
    emit_ri(e, OP_li, one, 1);
    emit_rrr(e, OP_shl, edge, one, lvl);
    emit_rri(e, OP_muli, l2, lvl, 3);
    emit_rrr(e, OP_shl, nv, one, l2);
    emit_rri(e, OP_addi, mask, edge, -1);
    emit_rri(e, OP_shli, l2, lvl, 1);
    emit_ri(e, OP_li, j, 0);
    const char *top = emit_label(e, "vox"), *done = emit_label(e, "voxdone");
    emit_place(e, top);
    emit_rrr(e, OP_lt, act, j, nv);
    emit_sr(e, OP_gor, s, act);
    emit_sl(e, OP_bz, s, done);
    emit_r(e, OP_if, act);
    for (int a = 0; a < 3; a++)
        q[a] = emit_reg(e);
    emit_rrr(e, OP_and, q[fast], j, mask);
    emit_rrr(e, OP_shr, q[mid], j, lvl);
    emit_rrr(e, OP_and, q[mid], q[mid], mask);
    emit_rrr(e, OP_shr, q[slow], j, l2);
    if (g->fast_rev)
        emit_rrr(e, OP_sub, q[fast], mask, q[fast]);
    for (int a = 0; a < 3; a++)
        emit_rrr(e, OP_add, q[a], q[a], org[a]);
    gen_assign(g, e, q);
    gen_out(g, e, q, alpha, color);
    emit_stage(e, "2.0 octree: next voxel of the node");
    emit_rri(e, OP_addi, j, j, 1);
    emit_none(e, OP_endif);
    emit_l(e, OP_jmp, top);
    emit_place(e, done);
    for (int a = 0; a < 3; a++)
        emit_free(e, q[a]), emit_free(e, org[a]);
    emit_free(e, nv), emit_free(e, mask), emit_free(e, l2), emit_free(e, j), emit_free(e, act);
    emit_free(e, lvl), emit_free(e, one), emit_free(e, edge);
    emit_free(e, alpha), emit_free(e, color);
    emit_sfree(e, s);
}

/* A while loop of the node loop (Fig. 6): while (currentNode < end), the end read from OCON
 * + at, each step one node of level L (L < 0: any level, read from its record). */
typedef struct node_regs { int cnt, idx, rec, act, s; } node_regs;

static void node_while(gen_ctx *g, emit_t *e, const gen_regs *R, int zero, int32_t at, int L,
                       const node_regs *n)
{
    int cnt = n->cnt, idx = n->idx, rec = n->rec, act = n->act, s = n->s;
    emit_rsi(e, OP_ld32, cnt, zero, (int32_t)g->a_ocon + at);
    const char *top = emit_label(e, "node"), *done = emit_label(e, "nodedone");
    emit_place(e, top);
    emit_stage(e, "2.0 octree: while (currentNode < endOfLocalList), global OR (Fig. 6)");
    emit_rrr(e, OP_lt, act, idx, cnt);
    emit_sr(e, OP_gor, s, act);
    emit_sl(e, OP_bz, s, done);
    emit_r(e, OP_if, act);
    gen_node(g, e, R, rec, idx, L);
    emit_stage(e, "2.0 octree: currentNode = next(currentNode)");
    emit_rri(e, OP_addi, idx, idx, 1);
    emit_rri(e, OP_addi, rec, rec, NR_BYTES);
    emit_none(e, OP_endif);
    emit_l(e, OP_jmp, top);
    emit_place(e, done);
}

/* The paper's loop (Fig. 6): while (currentNode < endOfLocalList) over the PE's own (or
 * statically balanced) list, sorted by level ("Then nodes are sorted by their level, so as to
 * process similar octree nodes in each processor", Sect. 3).
 *   GEN_LOOP_LIST (the default): Fig. 6 as written, one while loop over the whole list; per
 *     node pi' = M pi and the sample, then "for all 3D voxels pi_i to be affected: pi'_i =
 *     M pi_i; send(value, pi'_i)", a plural loop over the node's 8^level voxels (a level-0
 *     node runs it once, computing M of its one voxel again, as the pseudo-code does), as
 *     long as the largest node any PE holds in that step.  The sort then groups a PE's
 *     nodes of one size but does not line the PEs' levels up: a step in which one PE works
 *     on a level-1 node and the others on level-0 nodes runs 8 voxel iterations for all.
 *     This is also what the paper reports of condensation: "Condensation of octree nodes to
 *     higher levels was a smaller impact than simply skipping empty space" (Sect. 5).
 *   GEN_LOOP_LEVEL (--node-loop level): the sort made to pay, one while loop per level, each
 *     to the end of that level in the PE's list, so the PEs working in a step all hold a node
 *     of the same size, whose voxels are stepped by ACU loops of a length the ACU knows, and
 *     a level-0 node sends to the pi' it has computed.  The paper does not describe this; it
 *     is what the simulator can show such a program would have saved. */
static void node_loop(gen_ctx *g, emit_t *e, const gen_regs *R, int zero)
{
    emit_stage(e, "2.0 octree: currentNode = head(octreeList) (Fig. 6)");
    node_regs n; /* allocated in this order (an initializer list's order is unspecified) */
    n.cnt = emit_reg(e);
    n.idx = emit_reg(e);
    n.rec = emit_reg(e);
    n.act = emit_reg(e);
    n.s = emit_sreg(e);
    int idx = n.idx, rec = n.rec;
    /* from the PE's margin records (before the list; none: index 0) into its list */
    emit_rsi(e, OP_ld32, idx, zero, (int32_t)(g->a_ocon + OC_I0));
    emit_rsi(e, OP_ld32, rec, zero, (int32_t)(g->a_ocon + OC_R0));
    if (g->o->node_loop == GEN_LOOP_LIST) {
        node_while(g, e, R, zero, OC_NN, -1, &n);
    } else {
        for (uint32_t lv = 0; lv <= g->os.max_level; lv++) {
            if (g->os.per_level[lv] == 0 && !(lv == 0 && g->ntotal))
                continue;
            emit_stage(e, "2.0 octree: the nodes of level %u: to the end of the level in the list",
                       lv);
            node_while(g, e, R, zero, OC_LEND + 4 * (int32_t)lv, (int)lv, &n);
        }
    }
    emit_free(e, n.cnt), emit_free(e, idx), emit_free(e, rec), emit_free(e, n.act);
    emit_sfree(e, n.s);
}

/* Dynamic balancing inside the render loop (see the file comment). */
static void dynamic_loop(gen_ctx *g, emit_t *e, const gen_regs *R, int zero)
{
    int32_t take = (int32_t)(g->o->dyn_take ? g->o->dyn_take : 1);
    emit_stage(e, "2.0 octree, dynamic: the PE's remaining list is [head, end)");
    int head = emit_reg(e), end = emit_reg(e);
    int s = emit_sreg(e);
    emit_ri(e, OP_li, head, 0);
    emit_rsi(e, OP_ld32, end, zero, (int32_t)(g->a_ocon + OC_NN));
    const char *top = emit_label(e, "round"), *done = emit_label(e, "rounddone"),
               *bal_end = emit_label(e, "balend");
    emit_place(e, top);
    emit_stage(e, "2.0 octree, dynamic: while any PE has a node left (global OR)");
    int me = emit_reg(e), rem = emit_reg(e), flag = emit_reg(e), bdir = emit_reg(e),
        tk = emit_reg(e), tkv = emit_reg(e), m1 = emit_reg(e), z0 = emit_reg(e),
        t1 = emit_reg(e), t2 = emit_reg(e), t3 = emit_reg(e);
    emit_rrr(e, OP_sub, rem, end, head);
    emit_rri(e, OP_gti, flag, rem, 0);
    emit_sr(e, OP_gor, s, flag);
    emit_sl(e, OP_bz, s, done);
    emit_n(e, OP_region, "balance");
    emit_stage(e, "2.0 dynamic balancing: PEs with no node left look for work");
    emit_ri(e, OP_li, bdir, -1);
    emit_ri(e, OP_li, tk, 0);
    emit_rri(e, OP_eqi, flag, rem, 0);
    emit_sr(e, OP_gor, s, flag);
    emit_sl(e, OP_bz, s, bal_end);
    emit_r(e, OP_iproc, me);
    emit_ri(e, OP_li, tkv, take);
    emit_ri(e, OP_li, m1, -1);
    emit_ri(e, OP_li, z0, 0);
    int best = emit_reg(e), bpe = emit_reg(e), bslot = emit_reg(e), nr = emit_reg(e),
        npe = emit_reg(e), better = emit_reg(e), kk = emit_reg(e);
    emit_r(e, OP_if, flag);
    emit_stage(e, "2.0 dynamic balancing: read the 8 X-net neighbours' remaining counts");
    emit_ri(e, OP_li, best, 0);
    emit_ri(e, OP_li, bpe, 0);
    emit_ri(e, OP_li, bslot, 0);
    for (int k = 0; k < 8; k++) {
        emit_rrdi(e, OP_xget, nr, rem, (mp2_dir)k, 1);
        emit_rrdi(e, OP_xget, npe, me, (mp2_dir)k, 1);
        emit_rrr(e, OP_gt, better, nr, best);
        emit_rrrr(e, OP_sel, best, better, nr, best);
        emit_rrrr(e, OP_sel, bpe, better, npe, bpe);
        emit_ri(e, OP_li, kk, 8 * ((k + 4) & 7));
        emit_rrrr(e, OP_sel, bslot, better, kk, bslot);
        emit_ri(e, OP_li, kk, k);
        emit_rrrr(e, OP_sel, bdir, better, kk, bdir);
    }
    emit_stage(e, "2.0 dynamic balancing: ask the most loaded for N nodes (fewer if it has <= N)");
    emit_rri(e, OP_gti, t1, best, take);
    emit_rri(e, OP_shri, t2, best, 1);
    emit_rrrr(e, OP_sel, tk, t1, tkv, t2);
    emit_rri(e, OP_eqi, t1, tk, 0);
    emit_rrrr(e, OP_sel, bdir, t1, m1, bdir);
    emit_none(e, OP_endif);
    emit_rri(e, OP_gti, flag, tk, 0);
    emit_sr(e, OP_gor, s, flag);
    emit_sl(e, OP_bz, s, bal_end);
    emit_stage(e, "2.0 dynamic balancing: donors grant requests in direction order");
    for (int k = 0; k < 8; k++) {
        emit_rrdi(e, OP_xget, nr, bdir, (mp2_dir)k, 1);
        emit_rrdi(e, OP_xget, npe, tk, (mp2_dir)k, 1);
        emit_rri(e, OP_eqi, better, nr, (k + 4) & 7);
        emit_rrr(e, OP_sub, rem, end, head);
        emit_rri(e, OP_gti, t1, rem, take);
        emit_rri(e, OP_shri, t2, rem, 1);
        emit_rrrr(e, OP_sel, t3, t1, tkv, t2);
        emit_rrr(e, OP_min, t3, t3, npe);
        emit_rrrr(e, OP_sel, t3, better, t3, z0);
        emit_rrr(e, OP_sub, end, end, t3);
        emit_rsi(e, OP_st32, t3, zero, (int32_t)g->a_dyn + 8 * k);
        emit_rsi(e, OP_st32, end, zero, (int32_t)g->a_dyn + 8 * k + 4);
    }
    emit_stage(e, "2.0 dynamic balancing: takers read their grant and the node records (router)");
    int src = nr, dst = npe, j = best, w = kk;
    emit_r(e, OP_if, flag);
    emit_rrri(e, OP_rldx32, t3, bpe, bslot, (int32_t)g->a_dyn);
    emit_rrri(e, OP_rldx32, src, bpe, bslot, (int32_t)g->a_dyn + 4);
    emit_rri(e, OP_muli, src, src, NR_BYTES);
    emit_ri(e, OP_li, dst, 0);
    emit_ri(e, OP_li, j, 0);
    const char *mtop = emit_label(e, "take"), *mdone = emit_label(e, "takedone");
    emit_place(e, mtop);
    emit_rrr(e, OP_lt, better, j, t3);
    emit_sr(e, OP_gor, s, better);
    emit_sl(e, OP_bz, s, mdone);
    emit_r(e, OP_if, better);
    for (int b = 0; b < 12; b += 4) {
        emit_rrri(e, OP_rldx32, w, bpe, src, (int32_t)g->a_nodes + b);
        emit_rri(e, OP_stx32, w, dst, (int32_t)g->a_nodes + b);
    }
    emit_rri(e, OP_addi, src, src, NR_BYTES);
    emit_rri(e, OP_addi, dst, dst, NR_BYTES);
    emit_rri(e, OP_addi, j, j, 1);
    emit_none(e, OP_endif);
    emit_l(e, OP_jmp, mtop);
    emit_place(e, mdone);
    emit_ri(e, OP_li, head, 0);
    emit_rr(e, OP_mov, end, t3);
    emit_none(e, OP_endif);
    emit_free(e, best), emit_free(e, bpe), emit_free(e, bslot), emit_free(e, nr);
    emit_free(e, npe), emit_free(e, better), emit_free(e, kk);
    emit_place(e, bal_end);
    emit_n(e, OP_endregion, "balance");
    emit_stage(e, "2.0 octree, dynamic: every PE with a node left processes one (Fig. 6)");
    emit_free(e, me), emit_free(e, rem), emit_free(e, bdir), emit_free(e, tk);
    emit_free(e, tkv), emit_free(e, m1), emit_free(e, z0), emit_free(e, t1), emit_free(e, t2);
    emit_free(e, t3);
    int rec = emit_reg(e);
    emit_rrr(e, OP_lt, flag, head, end);
    emit_r(e, OP_if, flag);
    emit_rri(e, OP_muli, rec, head, NR_BYTES);
    gen_node(g, e, R, rec, -1, -1);
    emit_stage(e, "2.0 octree, dynamic: next node");
    emit_rri(e, OP_addi, head, head, 1);
    emit_none(e, OP_endif);
    emit_l(e, OP_jmp, top);
    emit_place(e, done);
    emit_free(e, rec), emit_free(e, flag), emit_free(e, head), emit_free(e, end);
    emit_sfree(e, s);
}

/* The voxels the node loop's far margin processors read, from their owners' stored blocks
 * into the margin bricks (router): per fetch slot, per voxel the sample reads, the source PE,
 * the source address and the target address the front end wrote (gen_oct_fill). */
static void fetch_margins(gen_ctx *g, emit_t *e, int zero)
{
    emit_stage(e, "2.0 octree: margin processors' voxels from their owners (router)");
    int cnt = emit_reg(e), act = emit_reg(e), sp = emit_reg(e), sa = emit_reg(e), da = emit_reg(e),
        v = emit_reg(e), fs = emit_sreg(e);
    emit_rsi(e, OP_ld32, cnt, zero, (int32_t)(g->a_ocon + OC_NF));
    gen_loop lf;
    gen_loop_begin(e, &lf, "mfetch", (int32_t)g->nfmax);
    emit_rs(e, OP_lis, act, lf.s);
    emit_rrr(e, OP_lt, act, act, cnt);
    emit_r(e, OP_if, act);
    emit_ssi(e, OP_smuli, fs, lf.s, MF_SLOT);
    for (int k = 0; k < (g->tri ? 8 : 1); k++) {
        int32_t f = (int32_t)g->a_mfetch + k * MF_CORNER;
        emit_rsi(e, OP_ld32, sp, fs, f);
        emit_rsi(e, OP_ld32, sa, fs, f + 4);
        emit_rsi(e, OP_ld32, da, fs, f + 8);
        emit_rrri(e, OP_rldx8, v, sp, sa, 0);
        emit_rri(e, OP_stx8, v, da, 0);
    }
    emit_none(e, OP_endif);
    gen_loop_end(e, &lf);
    emit_free(e, cnt), emit_free(e, act), emit_free(e, sp), emit_free(e, sa), emit_free(e, da);
    emit_free(e, v);
    emit_sfree(e, fs);
}

void gen_oct_warp(gen_ctx *g, emit_t *e)
{
    gen_regs R;
    int zero = emit_sreg(e);
    emit_stage(e, "2.0 VWS: load the block origin");
    emit_n(e, OP_region, "warp");
    emit_si(e, OP_sli, zero, 0);
    gen_regs_load(g, e, &R, zero);
    gen_out_begin(g, e);
    if (g->nfmax)
        fetch_margins(g, e, zero);
    if (g->o->lb == 2)
        dynamic_loop(g, e, &R, zero);
    else
        node_loop(g, e, &R, zero);
    gen_margin(g, e, &R, zero);
    gen_out_end(g, e);
    emit_n(e, OP_endregion, "warp");
    gen_regs_free(e, &R);
    emit_sfree(e, zero);
}
