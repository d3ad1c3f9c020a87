/* gen_frame.c — the frame driver: writes the SIMD program and PE memory of one
 * permutation-warping frame, the paper's Fig. 4 as MP-2 instructions.  It measures the frame
 * on the host (the coordinate ranges of M's shear steps, the ghost width, the margin
 * processors), lays out PE memory, runs the stages in order and fills each PE's memory image.
 * The stages: PPS, the baseline (wz, wt) warp and compositing in gen_stages.c; the octree
 * variants' warp stage (Fig. 6) and dynamic balancing in gen_octree.c; the sample stream with
 * precompositing in gen_precomp.c; the static balancing preprocess trace in gen_balance.c.
 * They build on gen_blocks.c and the emitter (emit.c); nothing below calls back up here.
 *
 *   1.0 PPS        every PE builds the classification tables (opacity, intensity per value)
 *   2.1 assign     each virtual processor π (a voxel of the PE's block, or a margin processor
 *                  outside the cube) computes its screen voxel π′ = Mπ by the shear steps.
 *                  Margin processors exist for the screen voxels M's image of the cube does
 *                  not reach and whose sample reads a voxel of non-zero opacity (octree: a
 *                  non-empty one); every other screen voxel's sample is exactly 0 in opacity,
 *                  the value the screen block starts with.
 *   2.2 recon      p = T⁻¹π′ in f32 (include/mp2/sample.h)
 *   2.3 resample   baseline: Wz its voxel, Wt its 8 corners through the router from the PEs
 *                  that own them; octree: zero-order and trilinear from the PE's stored copy
 *                  (block + ghost layer, or a moved node's brick)
 *   2.4 send       opacity and intensity to the screen PE's block through the router
 *   3.0 composite  each PE composites each of its screen block's ray segments front to back,
 *                  then the z-blocks of the ray combine by a segmented scan of `over` over the
 *                  X-net (rows, then columns), and its front PE writes the pixel
 *
 * Which sentence of the paper each structural choice follows (Wittenbrink & Kim, SPIE 1998;
 * where the paper is silent, what an MPL programmer on the MP-2 would have written):
 *   frame      "The algorithm was also broken up into the resampling and the compositing
 *              time" (Sect. 5, Table 7): the paper's frame is the regions warp + composite
 *              (+ balance for dynamic balancing).  The PPS runs first in its own region and is
 *              reported apart: it is redone only "when user changes volume classification
 *              parameters" (Sect. 3), like the static balancing.
 *   Wz         "The zero-order hold (Wz), simply reads the voxel value needed through the
 *              general interconnection network, which requires general communication"
 *              (Sect. 1): one router load (rldx8) of the voxel at floor(p + 0.5) from the PE
 *              that owns it; its blocks keep no ghost layer.
 *   M          "for any equiareal transform, the mapping M is provably one-to-one" (Sect. 2);
 *              the paper does not say what happens to the screen voxels M's image of the cube
 *              leaves uncovered (its sheared cube does not cover the screen cube).  Silent,
 *              so: one M for every variant, unwrapped, and margin processors for the
 *              uncovered screen voxels, each on the least loaded PE whose stored block holds
 *              the voxels its sample reads (place_margins; the PE of the nearest block when
 *              none does), since the margin loop is as long as the most margin processors one
 *              PE holds.  "The permutation is calculated using an isomorphic operator, M,
 *              whose form is covered in Wittenbrink and Somani" and "run time is nearly
 *              constant across view angle" (Sect. 2): M is one fixed sequence of passes, 3
 *              shear steps per axis rotation at every view (Wittenbrink and Somani's M has a
 *              fixed count of passes too, five); an MPL program takes the view at run time and
 *              runs its passes whatever the angle, so an axis at a multiple of 90° runs its 3
 *              steps with the zero-angle table (all shifts 0; gen_assign; left out where PE
 *              memory is too short for the table, the 256³ octree frames).  Only the quarter
 *              turns (swap and reflect two coordinates) run just where the view has them: the
 *              ACU knows the view, and an MPL programmer branches on it (4 instructions per
 *              quarter turn per processor).  The paper's loop has no
 *              margin step ("2.0) VWS ... processors in parallel", Fig. 4; "for all 3D voxels
 *              pi_i", Fig. 6), so only those the image needs run: a margin sample whose voxels
 *              all have zero opacity is exactly 0 in opacity and adds nothing to a ray
 *              (compositing C += (1 - A) a c, A += (1 - A) a: an a of 0 changes neither), so
 *              it is left out and its screen voxel keeps the 0 it starts with.  Which margin
 *              samples read a voxel of non-zero opacity is known once the classification is
 *              (the PPS), as the octree is.  (An earlier program wrapped Wz's shear steps
 *              around the cube, x' = x + round(a y) mod N, so that it had no margin step; with
 *              the margins left out where they add nothing a wrap saves Wz at most 1-2 margin
 *              steps per PE and costs an `andi` on every shear step of every voxel.)
 *   Wt         "Performing resampling and reading the values of its neighboring processors;
 *              (The number of neighbors used determines the filter order.)" (Sect. 2, step
 *              2.3): the baseline reads the 8 corners of its cell from the (virtual)
 *              processors that hold them, one router load each from the owner PE, as Wz reads
 *              its one voxel; its blocks keep no ghost layer.  The copy of the original
 *              voxels is the octree's ("For SIMD processing we have found it to be most
 *              efficient to keep a copy of the original voxels to simplify the interpolation,
 *              though with obvious memory overhead", said of the octree, Sect. 3; "Such
 *              overlapped storage is expensive, but can be replaced with additional
 *              communication", Sect. 5), and the baseline is the earlier program with its
 *              "efficient memory implementation" (Sect. 1).  The paper's own numbers agree:
 *              Table 5's Wt - Wz is 12,000-13,300 cycles per voxel at every size and PE count
 *              (per voxel, not per block surface, so not a ghost exchange per frame), about 3x
 *              the 4,000 cycles per kept voxel WtO - WzO costs (Table 3), where both read the
 *              copy.  The paper does not say which network the neighbours come through:
 *              the offset of the cell from the processor varies from processor to processor,
 *              which the X-net (one shift for all) cannot serve, so the router.
 *   octree     Fig. 6: no margin processors in the paper's loop ("for all 3D voxels pi_i to be
 *              affected ... send(value, pi'_i)": only the voxels of the nodes send).  The
 *              contract still wants the uncovered screen voxels' samples, so the octree
 *              variants run the margin processors whose sample can add to a ray: it reads a
 *              non-empty voxel ("All voxels below the threshold were considered to be empty,
 *              and were eliminated", Sect. 4) of non-zero opacity (a sample of zero-opacity
 *              voxels is exactly 0 in opacity and changes no pixel); the others stay 0.
 *              "The load is balanced in terms of number of nodes per PE and thus the maximum
 *              number of interpolation is minimized on a SIMD architecture" (Fig. 11): a
 *              margin processor is one more interpolation, so (no dynamic balancing) it runs
 *              as a level-0 record at the head of the node loop on a PE the balanced
 *              lists leave short, with static balancing fetching its voxels through the router
 *              when no PE near it has room (gen_oct_place_margins); not as a loop of its own,
 *              whose length, the most margin processors on one PE, made the frame's time
 *              follow the view (Fig. 9: "constant runtime over view angle").
 *              The node loop is Fig. 6 as written: one while over the PE's list and, per
 *              node, a plural loop "for all 3D voxels pi_i to be affected" that computes
 *              pi'_i = M pi_i and sends; "Then nodes are sorted by their level, so as to
 *              process similar octree nodes in each processor" (Sect. 3) sorts each list, and
 *              "Condensation of octree nodes to higher levels was a smaller impact than
 *              simply skipping empty space" (Sect. 5) is what that loop gives: a step in
 *              which any PE holds a condensed node runs its voxel loop on every PE.  The
 *              paper does not describe a program that runs one level at a time with ACU voxel
 *              loops; it is there as --node-loop level, to show what it would save
 *              (gen_octree.c).
 *              "Load balancing is performed by exchanging nodes and volume data among
 *              neighbors" (Sect. 3): a statically balanced node carries a brick of its voxels
 *              (gen_octree.c), so a frame never reads a moved node's voxels remotely.
 *   composite  "3.0) CS, compositing stage, combine ray intensities and opacities with
 *              parallel product" (Fig. 4), "In Step 3, a parallel binary tree combining
 *              computes ray compositing" (Sect. 2), "Following this resampling, the data are
 *              aligned along view rays, and alpha compositing is efficiently computed by scan
 *              operators" (Sect. 3).  The screen block's samples lie along its rays (z), so
 *              each PE first composites each ray segment front to back in registers, as an
 *              MPL loop over its plural screen array: C += (T a) c, T -= T a with the
 *              transmittance T = 1 - A (6 plural instructions a sample, 4 for the first, which
 *              sets C = a c, T = 1 - a; the contract's C += (1 - A) a c, A += (1 - A) a with
 *              1 - A kept instead of A: f32 rounding differs, within the one grey level).
 *              The segments of a ray then combine by a scan whose operator is `over`,
 *              (C, T) over (C', T') = (C + T C', T T') (associative), segmented by a flag:
 *              the reverse (suffix) form, in which every PE at distance d takes the (C, T) of
 *              the PE d further back and, where that PE is in its segment, combines front
 *              over back, log2 steps per axis over the X-net, the rows (east) first, then the
 *              columns (south), the ray's total ending on its front PE (bz = 0), which writes
 *              the pixel.  The flags depend only on the PE's z-block, so they are computed
 *              once, one register per level, and each level costs 2 X-net moves and 3 flops
 *              under the flag per ray segment.  The scan runs over the z-blocks' tile, log2(zx)
 *              + log2(zy) = log2(z-blocks) levels (4 at 4K and 16K), the "binary tree" of
 *              Sect. 2, not over the whole PE array: the paper does not say how many levels
 *              its scan took; MPL's library scan takes log2(nproc) over the whole array for
 *              one plural value, and with one call per ray segment (bs[0] bs[1] per PE) that
 *              would be 14 levels per segment on 16K, about 24 ms at 128³ against the 13.3
 *              ms Table 7 and Table 3 give the whole compositing stage (the tile's 4 levels:
 *              about 13 ms), so the programmer's scan here is the one along the ray's
 *              PEs.  No down-sweep: front-to-back compositing needs only the ray's total.
 *              The stage's cost is the screen samples (bs[0] bs[1] bs[2] per PE), the ray
 *              segments times the levels and a few flags, "not dependent on threshold, only
 *              volume size" (Sect. 5); the paper is silent on a further fixed part (Table 7's
 *              64³ row implies about 3 ms of one), and none is added.
 *
 * PE memory layout (same addresses on every PE; "per-PE" items differ by PE):
 *   CONST   origin of the block (x, y, z), origin − G, margin count, z-block index   per-PE
 *   LUT     256 opacities, 256 intensities (f32), written by the PPS
 *   SHEAR   one table of shifts per shear step of M, for the coordinate range in use; the
 *           zero-angle table of the identity steps (axes at a multiple of 90°)
 *   VOX     the block's voxels with G more on every side (zeros outside the cube; the
 *           baseline stores no ghost layer, G = 0: it reads other blocks by the router)  per-PE
 *   MARGIN  the PE's margin processors of the margin loop (x, y, z)                    per-PE
 *   SCREEN  the PE's screen block: opacities then intensities (f32), filled by the router
 *   FB      the frame buffer: one byte per pixel of the block's face (PEs with bz = 0)
 * and for the octree variants (gen_octree.c):
 *   OCON    the PE's node count, where its node loop starts (its margin records)   per-PE
 *   NMARG   the node loop's margin records, right-aligned before NODES             per-PE
 *   DYN     dynamic balancing: the grants to the 8 neighbours (count, list offset)
 *   NODES   the node list, 11 bytes per node, capacity the block's voxel count     per-PE
 *   BOFF    static balancing: each list entry's brick offset (u16)                  per-PE
 *   BRICK   static balancing: the bricks of the nodes moved to this PE, then those of
 *           the margin records whose voxels are fetched                             per-PE
 *   MFETCH  static balancing: per fetched margin record and voxel, source PE, source
 *           address, target address (written by the front end per view)           per-PE */
#include "mp2/gen.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/emit.h"
#include "mp2/sample.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "gen_internal.h"

/* ---- what the generator measures on the host before writing the program ---- */

/* Apply M step by step, recording the coordinate range each shear step reads. */
static void track_m(gen_ctx *g, const int32_t q[3], int32_t out[3])
{
    const view_t *vw = g->vw;
    int32_t p[3] = {q[0], q[1], q[2]};
    int32_t n1 = (int32_t)vw->n - 1;
    for (int i = 0; i < vw->nops; i++) {
        const view_op *op = &vw->ops[i];
        if (op->kind == VIEW_QUARTER) {
            int32_t u = p[op->u];
            p[op->u] = n1 - p[op->v];
            p[op->v] = u;
        } else {
            int32_t v = p[op->v];
            if (v < g->qmin[i])
                g->qmin[i] = v;
            if (v > g->qmax[i])
                g->qmax[i] = v;
            int32_t k = v + vw->tab_lo;
            MP2_ASSERT(k >= 0 && k < vw->tab_len);
            p[op->u] += op->tab[k];
        }
    }
    for (int a = 0; a < 3; a++) {
        if (p[a] < g->flo)
            g->flo = p[a];
        if (p[a] > g->fhi)
            g->fhi = p[a];
    }
    out[0] = p[0];
    out[1] = p[1];
    out[2] = p[2];
}

/* Widen G so that every voxel the processor at q (owned by pe) reads lies in its stored
 * block. */
static void track_ghost(gen_ctx *g, uint32_t pe, const int32_t q[3])
{
    int32_t s[3], lo[3], hi[3];
    float p[3];
    track_m(g, q, s);
    smp_recon(&g->sv, s, p);
    if (g->tri) {
        float f[3];
        smp_tri_base(p, lo, f);
        for (int a = 0; a < 3; a++)
            hi[a] = lo[a] + 1;
    } else {
        smp_zoh_index(p, lo);
        memcpy(hi, lo, sizeof hi);
    }
    uint32_t b[3];
    lay_block_of_pe(g->l, pe, b);
    for (int a = 0; a < 3; a++) {
        int32_t o0 = (int32_t)(b[a] * g->l->bs[a]), o1 = o0 + (int32_t)g->l->bs[a] - 1;
        int32_t need = o0 - lo[a] > hi[a] - o1 ? o0 - lo[a] : hi[a] - o1;
        if (need > g->G)
            g->G = need;
    }
}

/* Does the sample of screen voxel s read any voxel inside the cube?  If not it is exactly 0,
 * the value the screen block starts with, and no processor needs to compute it. */
static int reads_cube(const gen_ctx *g, const int32_t s[3])
{
    float p[3];
    int32_t lo[3], n = (int32_t)g->l->n;
    smp_recon(&g->sv, s, p);
    if (!g->tri) {
        smp_zoh_index(p, lo);
        return view_inside(g->l->n, lo);
    }
    float f[3];
    smp_tri_base(p, lo, f);
    for (int a = 0; a < 3; a++)
        if (lo[a] + 1 < 0 || lo[a] >= n)
            return 0;
    return 1;
}

static void measure(gen_ctx *g)
{
    const lay_t *l = g->l;
    int32_t n = (int32_t)l->n;
    for (int i = 0; i < VIEW_MAX_OPS; i++) {
        g->qmin[i] = INT32_MAX;
        g->qmax[i] = INT32_MIN;
    }
    g->flo = INT32_MAX;
    g->fhi = INT32_MIN;
    /* the axes whose rotation has no shear steps (a multiple of 90°) run 3 identity steps */
    static const uint8_t plane[3][2] = {{1, 2}, {2, 0}, {0, 1}};
    g->nident = 0;
    for (int a = 0; a < 3; a++) {
        int has = 0;
        for (int i = 0; i < g->vw->nops; i++)
            has |= g->vw->ops[i].kind == VIEW_SHEAR && g->vw->ops[i].u == plane[a][0] &&
                   g->vw->ops[i].v == plane[a][1];
        if (has)
            continue;
        for (int k = 0; k < 3; k++) {
            g->ident_uv[g->nident][0] = plane[a][k & 1];
            g->ident_uv[g->nident][1] = plane[a][(k & 1) ^ 1];
            g->nident++;
        }
    }
    /* Margin processors: screen voxels whose processor M⁻¹s lies outside the cube and whose
     * sample can add to a ray. */
    g->mcount = mp2_calloc(l->pes, sizeof *g->mcount);
    g->mfirst = mp2_calloc(l->pes + 1, sizeof *g->mfirst);
    for (int pass = 0; pass < 2; pass++) {
        if (pass == 1) {
            for (uint32_t p = 0; p < l->pes; p++)
                g->mfirst[p + 1] = g->mfirst[p] + g->mcount[p];
            g->mtotal = g->mfirst[l->pes];
            g->mq = mp2_calloc(g->mtotal ? g->mtotal : 1, sizeof *g->mq);
            memset(g->mcount, 0, l->pes * sizeof *g->mcount);
        }
        for (int32_t z = 0; z < n; z++)
            for (int32_t y = 0; y < n; y++)
                for (int32_t x = 0; x < n; x++) {
                    int32_t s[3] = {x, y, z}, q[3];
                    view_minv(g->vw, s, q);
                    if (view_inside(l->n, q) || !reads_cube(g, s))
                        continue;
                    float p[3];
                    smp_recon(&g->sv, s, p);
                    if (g->oct) {
                        if (!oct_reads_nonempty(&g->os, g->tri, p))
                            continue; /* adds nothing (render/warp.c, margin_pass) */
                    } else {
                        int32_t cell[3];
                        float f[3];
                        if (g->tri)
                            smp_tri_base(p, cell, f);
                        else
                            smp_zoh_index(p, cell);
                        if (!warp_cell_opaque(&g->cv, g->tri, cell))
                            continue; /* zero opacity: adds nothing (margin_pass) */
                    }
                    uint32_t pe = lay_pe_of_voxel(l, q);
                    if (pass == 1)
                        memcpy(g->mq[g->mfirst[pe] + g->mcount[pe]], q, sizeof q);
                    g->mcount[pe]++;
                }
    }
    /* Ghost width and shear ranges over every voxel's processor; the margin processors
     * follow once they have their PEs (place_margins, finish_margins). */
    g->G = 0;
    for (uint32_t pe = 0; pe < l->pes; pe++) {
        uint32_t b[3];
        lay_block_of_pe(l, pe, b);
        for (uint32_t z = 0; z < l->bs[2]; z++)
            for (uint32_t y = 0; y < l->bs[1]; y++)
                for (uint32_t x = 0; x < l->bs[0]; x++) {
                    int32_t q[3] = {(int32_t)(b[0] * l->bs[0] + x),
                                    (int32_t)(b[1] * l->bs[1] + y),
                                    (int32_t)(b[2] * l->bs[2] + z)};
                    track_ghost(g, pe, q);
                }
    }
}

/* The margin loop runs as many steps as the most margin processors one PE holds, and the
 * PE of the nearest block gathers those of a face's corner: give each to the least loaded of
 * the PEs whose stored block already holds the voxels its sample reads (the ghost layer the
 * block's own processors need), so the loop is as short as the spread allows and no margin
 * processor widens the ghost layer; one no such PE can read stays on the PE of the nearest
 * block. */
static void place_margins(gen_ctx *g)
{
    const lay_t *l = g->l;
    uint32_t *cnt = mp2_calloc(l->pes, sizeof *cnt), *first = mp2_calloc(l->pes + 1, sizeof *first);
    uint32_t *to = mp2_calloc(g->mtotal ? g->mtotal : 1, sizeof *to);
    for (uint32_t pe = 0; pe < l->pes; pe++)
        for (uint32_t m = g->mfirst[pe]; m < g->mfirst[pe + 1]; m++) {
            uint32_t lo[3], hi[3], best = pe, bl = UINT32_MAX;
            if (gen_sample_blocks(g, g->mq[m], lo, hi))
                for (uint32_t bz = lo[2]; bz <= hi[2]; bz++)
                    for (uint32_t by = lo[1]; by <= hi[1]; by++)
                        for (uint32_t bx = lo[0]; bx <= hi[0]; bx++) {
                            uint32_t c = lay_pe_of_block(l, bx, by, bz);
                            if (cnt[c] < bl)
                                bl = cnt[c], best = c;
                        }
            to[m] = best;
            cnt[best]++;
        }
    for (uint32_t pe = 0; pe < l->pes; pe++)
        first[pe + 1] = first[pe] + cnt[pe];
    int32_t (*q)[3] = mp2_calloc(g->mtotal ? g->mtotal : 1, sizeof *q);
    memset(cnt, 0, l->pes * sizeof *cnt);
    for (uint64_t m = 0; m < g->mtotal; m++)
        memcpy(q[first[to[m]] + cnt[to[m]]++], g->mq[m], sizeof *q);
    free(g->mcount), free(g->mfirst), free(g->mq), free(to);
    g->mcount = cnt, g->mfirst = first, g->mq = q;
}

/* The margin processors on their PEs: the shear ranges they use, the ghost layer they need
 * (more only for one no PE's stored block holds), the margin loop's length. */
static void finish_margins(gen_ctx *g)
{
    const lay_t *l = g->l;
    g->mmax = 0;
    for (uint32_t p = 0; p < l->pes; p++)
        if (g->mcount[p] > g->mmax)
            g->mmax = g->mcount[p];
    for (uint32_t pe = 0; pe < l->pes; pe++) {
        for (uint32_t m = g->mfirst[pe]; m < g->mfirst[pe + 1]; m++)
            track_ghost(g, pe, g->mq[m]);
        /* the node loop's margin processors: one whose voxels are fetched into a brick reads
         * no stored block (gen_oct_place_margins made sure the brick holds them) */
        if (g->nfirst)
            for (uint32_t m = g->nfirst[pe]; m < g->nfirst[pe + 1]; m++) {
                int32_t s[3];
                if (g->nhome[m] == pe)
                    track_ghost(g, pe, g->nq[m]);
                else
                    track_m(g, g->nq[m], s);
            }
        /* Masked margin slots compute on (0, 0, 0) in SIMD: keep them in range too. */
        if (g->mcount[pe] < g->mmax) {
            int32_t zero[3] = {0, 0, 0}, s[3];
            track_m(g, zero, s);
        }
    }
    /* The baseline reads its voxels through the router from the PEs that own them (the
     * zero-order hold its voxel, trilinear its 8 corners: gen_resample), so its blocks carry
     * no ghost layer. */
    if (g->o->alg == WARP_WZ || g->o->alg == WARP_WT)
        g->G = 0;
    for (int a = 0; a < 3; a++)
        g->E[a] = l->bs[a] + 2 * (uint32_t)g->G;
}

/* ---- PE memory ---- */

static int layout_pmem(gen_ctx *g, emit_t *e)
{
    const lay_t *l = g->l;
    int64_t a;
    uint32_t B = l->bs[0] * l->bs[1] * l->bs[2], F = l->bs[0] * l->bs[1];
#define ALLOC(field, what, bytes)                                                             \
    do {                                                                                      \
        if ((a = emit_alloc(e, what, bytes, 4)) < 0)                                          \
            return -1;                                                                        \
        g->field = (uint32_t)a;                                                               \
    } while (0)
    ALLOC(a_const, "per-PE constants", CONST_BYTES);
    ALLOC(a_luta, "opacity table", 256 * 4);
    ALLOC(a_lutc, "intensity table", 256 * 4);
    for (int i = 0; i < g->vw->nops; i++) {
        if (g->vw->ops[i].kind != VIEW_SHEAR || g->qmin[i] > g->qmax[i])
            continue;
        ALLOC(a_shear[i], "shear table of M", (uint32_t)(g->qmax[i] - g->qmin[i] + 1) * 4);
    }
    ALLOC(a_vox, "voxels of the block with its ghost layer", g->E[0] * g->E[1] * g->E[2]);
    ALLOC(a_margin, "margin processors", g->mmax * 12);
    ALLOC(a_scra, "screen block opacities", B * 4);
    ALLOC(a_scrc, "screen block intensities", B * 4);
    ALLOC(a_fb, "frame buffer", F);
#undef ALLOC
    return 0;
}

static void put32(uint8_t *m, uint32_t addr, uint32_t v)
{
    m[addr] = (uint8_t)v;
    m[addr + 1] = (uint8_t)(v >> 8);
    m[addr + 2] = (uint8_t)(v >> 16);
    m[addr + 3] = (uint8_t)(v >> 24);
}

static void fill_pe(const gen_ctx *g, uint32_t pe, uint8_t *m)
{
    const lay_t *l = g->l;
    const vol_t *vol = g->vol;
    uint32_t b[3];
    int32_t o[3];
    lay_block_of_pe(l, pe, b);
    for (int a = 0; a < 3; a++)
        o[a] = (int32_t)(b[a] * l->bs[a]);
    put32(m, g->a_const + C_OX, (uint32_t)o[0]);
    put32(m, g->a_const + C_OY, (uint32_t)o[1]);
    put32(m, g->a_const + C_OZ, (uint32_t)o[2]);
    put32(m, g->a_const + C_GX, (uint32_t)(o[0] - g->G));
    put32(m, g->a_const + C_GY, (uint32_t)(o[1] - g->G));
    put32(m, g->a_const + C_GZ, (uint32_t)(o[2] - g->G));
    put32(m, g->a_const + C_NM, g->mcount[pe]);
    put32(m, g->a_const + C_BZ, b[2]);
    for (int i = 0; i < g->vw->nops; i++) {
        const view_op *op = &g->vw->ops[i];
        if (op->kind != VIEW_SHEAR || g->qmin[i] > g->qmax[i])
            continue;
        for (int32_t q = g->qmin[i]; q <= g->qmax[i]; q++)
            put32(m, g->a_shear[i] + (uint32_t)(q - g->qmin[i]) * 4,
                  (uint32_t)op->tab[q + g->vw->tab_lo]);
    }
    int32_t n = (int32_t)l->n;
    uint32_t at = g->a_vox;
    for (uint32_t z = 0; z < g->E[2]; z++)
        for (uint32_t y = 0; y < g->E[1]; y++)
            for (uint32_t x = 0; x < g->E[0]; x++, at++) {
                int32_t q[3] = {o[0] - g->G + (int32_t)x, o[1] - g->G + (int32_t)y,
                                o[2] - g->G + (int32_t)z};
                if (q[0] >= 0 && q[1] >= 0 && q[2] >= 0 && q[0] < n && q[1] < n && q[2] < n)
                    m[at] = vol->v[vol_index(l->n, (uint32_t)q[0], (uint32_t)q[1],
                                             (uint32_t)q[2])];
            }
    for (uint32_t k = 0; k < g->mcount[pe]; k++)
        for (int a = 0; a < 3; a++)
            put32(m, g->a_margin + k * 12 + (uint32_t)a * 4,
                  (uint32_t)g->mq[g->mfirst[pe] + k][a]);
}

/* gen_save's fill: a PE's initial memory. */
static void frame_fill(const void *ctx, uint32_t pe, uint8_t *m)
{
    const gen_ctx *g = ctx;
    fill_pe(g, pe, m);
    if (g->oct)
        gen_oct_fill(g, pe, m);
}

static void free_ctx(gen_ctx *g)
{
    gen_oct_free(g);
    free(g->mcount);
    free(g->mfirst);
    free(g->mq);
    free(g->ncount);
    free(g->nfirst);
    free(g->nq);
    free(g->nhome);
    free(g->nfetch);
}

int gen_frame(const vol_t *vol, const cls_tf *tf, const view_t *vw, const lay_t *l,
              const gen_opts *o, const char *prefix, gen_report *rep)
{
    gen_ctx g;
    memset(&g, 0, sizeof g);
    g.vol = vol;
    g.vw = vw;
    g.l = l;
    g.o = o;
    g.tri = warp_trilinear(o->alg);
    smp_view_init(&g.sv, vw->r, vw->c);
    smp_tf_init(&g.tf, tf->t0, tf->t1, tf->amax);
    g.oct = warp_octree(o->alg);
    g.rflag = g.rhome = -1;
    g.sink = o->precomposite ? &gen_sink_precomp : &gen_sink_send;
    g.vbase = g.vs0 = g.vs01 = -1;
    if (tf->shade) {
        free_ctx(&g);
        return mp2_error("trace generation supports unshaded classification only");
    }
    /* the voxels through the classification's tables: which margin samples can add to a
     * ray (measure) */
    g.cv.n = vol->n;
    g.cv.v = vol->v;
    for (unsigned v = 0; v < 256; v++) {
        g.cv.lut_alpha[v] = cls_alpha(tf, v);
        g.cv.lut_color[v] = cls_color(v);
    }
    if (g.oct) {
        oct_build(vol, l, o->threshold, &g.os); /* the margin needs it (measure) */
        float la[256];
        for (unsigned v = 0; v < 256; v++)
            la[v] = cls_alpha(tf, v);
        oct_margin_opacity(&g.os, la);
    }
    measure(&g);
    if (g.oct)
        gen_oct_plan(&g);
    if (g.oct && o->lb != 2)
        gen_oct_place_margins(&g);
    place_margins(&g);
    finish_margins(&g);
    if (o->precomposite)
        gen_precomp_axis(&g);
    if (g.oct)
        gen_oct_measure(&g);

    mp2_program p;
    size_t plen = strlen(prefix) + 16;
    char *tpath = mp2_malloc(plen), *ppath = mp2_malloc(plen);
    snprintf(tpath, plen, "%s.trace", prefix);
    snprintf(ppath, plen, "%s.pmem", prefix);
    trace_init(&p, tpath);
    emit_t e;
    emit_init(&e, &p, o->pmem_bytes);
    int rc = layout_pmem(&g, &e);
    if (rc == 0 && g.oct)
        rc = gen_oct_layout(&g, &e);
    if (rc == 0 && g.nident && g.flo <= g.fhi) {
        /* the zero-angle table last: where PE memory is too short for it (the octree frames
         * at 256³ on 16K), the identity steps are left out, as the ACU would skip a step of
         * angle 0 */
        uint32_t bytes = (uint32_t)(g.fhi - g.flo + 1) * 4;
        if (((uint64_t)e.pmem_top + 3) / 4 * 4 + bytes <= e.pmem_limit) {
            int64_t az = emit_alloc(&e, "zero-angle shear table of M (identity steps)", bytes, 4);
            MP2_ASSERT(az >= 0);
            g.a_zero = (uint32_t)az;
        } else {
            g.nident = 0;
        }
    }
    if (rc == 0) {
        gen_pps(&g, &e);
        if (g.oct)
            gen_oct_warp(&g, &e);
        else
            gen_warp(&g, &e);
        gen_composite(&g, &e);
        emit_stage(&e, "end of frame");
        emit_none(&e, OP_halt);
        rc = emit_finish(&e);
    }
    if (rc == 0) {
        p.output = (mp2_output){1, l->n, l->n, g.a_fb, PIX_U8, l->bs[0], l->bs[1], 0, l->zx,
                                l->zy};
        char buf[64];
        trace_add_meta(&p, "volume", vol->spec);
        if (vol->from_file) { /* phantoms are generated on the cube: no fit, unit spacing */
            trace_add_meta(&p, "fit", vol_fit_name(vol->fit));
            snprintf(buf, sizeof buf, "%g,%g,%g", vol->spacing[0], vol->spacing[1],
                     vol->spacing[2]);
            trace_add_meta(&p, "spacing", buf);
        }
        gen_meta_num(&p, "size", l->n);
        trace_add_meta(&p, "alg", warp_alg_name(o->alg));
        gen_meta_num(&p, "threshold", o->threshold);
        trace_add_meta(&p, "lb", o->lb == 2 ? "dynamic" : o->lb == 1 ? "static" : "none");
        trace_add_meta(&p, "precomposite", o->precomposite ? "1" : "0");
        snprintf(buf, sizeof buf, "%g,%g,%g", vw->angle[0], vw->angle[1], vw->angle[2]);
        trace_add_meta(&p, "view", buf);
        snprintf(buf, sizeof buf, "%g,%g,%g", tf->t0, tf->t1, tf->amax);
        trace_add_meta(&p, "tf", buf);
        gen_meta_num(&p, "pes", l->pes);
        gen_meta_num(&p, "ghost", g.G);
        gen_meta_num(&p, "screen_alpha_addr", g.a_scra);
        gen_meta_num(&p, "screen_color_addr", g.a_scrc);
        if (g.oct) {
            gen_meta_num(&p, "count_addr", g.a_ocon + OC_NN);
            gen_meta_num(&p, "nodes_addr", g.a_nodes);
        }
        rc = gen_save(&p, l->pes, e.pmem_top, frame_fill, &g, tpath, ppath);
        if (rc == 0 && g.oct && o->lb == 1)
            rc = gen_balance(&g, prefix, rep);
        if (rep) {
            if (g.oct) {
                rep->nodes_max = g.plan.sa.max;
                rep->nodes = g.os.nnodes;
                rep->balance_trace = o->lb == 1;
                rep->balance_iterations = g.plan.iterations;
            }
            rep->pmem_used = e.pmem_top;
            rep->ghost = (uint32_t)g.G;
            rep->margin_max = g.mmax;
            rep->margin_total = g.mtotal;
            rep->insns = p.n;
        }
    } else {
        emit_finish(&e);
    }
    trace_free(&p);
    free(tpath);
    free(ppath);
    free_ctx(&g);
    return rc;
}
