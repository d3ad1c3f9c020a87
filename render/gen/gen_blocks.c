/* gen_blocks.c — the building blocks every stage of the SIMD program generator uses (the
 * steps of the paper's Fig. 4 that every variant performs, and the plumbing of a trace):
 * ACU loops, 2.1 processor assignment π′ = Mπ, 2.2 the reconstruction point, 2.3 zero-order
 * and trilinear resampling (the baseline's voxels through the router from their owner PEs,
 * the octree's from the stored copy), 2.4 the screen processor and the router
 * send, the virtual-processor step 2.1-2.4 and the margin processors, the sample stream
 * (gen_out: through the sink the frame driver chose, gen_send or precompositing), octree
 * node records, .meta keys and saving a trace with its PE memory image.
 * Uses only the emitter; the stage files (gen_stages.c, gen_octree.c, gen_precomp.c,
 * gen_balance.c) and the frame driver (gen_frame.c) build on it. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/emit.h"
#include "mp2/sample.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "gen_internal.h"

uint32_t gen_ilog2(uint32_t v)
{
    uint32_t k = 0;
    while ((1u << k) < v)
        k++;
    MP2_ASSERT((1u << k) == v);
    return k;
}

/* ---- ACU loops ---- */

void gen_loop_begin(emit_t *e, gen_loop *lp, const char *name, int32_t n)
{
    lp->s = emit_sreg(e);
    lp->t = emit_sreg(e);
    lp->n = n;
    emit_si(e, OP_sli, lp->s, 0);
    lp->top = emit_label(e, name);
    emit_place(e, lp->top);
}

void gen_loop_end(emit_t *e, gen_loop *lp)
{
    emit_ssi(e, OP_saddi, lp->s, lp->s, 1);
    emit_ssi(e, OP_slti, lp->t, lp->s, lp->n);
    emit_sl(e, OP_bnz, lp->t, lp->top);
    emit_sfree(e, lp->s);
    emit_sfree(e, lp->t);
}

void gen_assign(gen_ctx *g, emit_t *e, int q[3])
{
    emit_stage(e, "2.1 processor assignment: screen voxel = M(processor), shear steps (Fig. 4)");
    int t = emit_reg(e);
    int32_t n1 = (int32_t)g->vw->n - 1;
    for (int i = 0; i < g->vw->nops; i++) {
        const view_op *op = &g->vw->ops[i];
        if (op->kind == VIEW_QUARTER) {
            emit_rr(e, OP_mov, t, q[op->u]);
            emit_rr(e, OP_neg, q[op->u], q[op->v]);
            emit_rri(e, OP_addi, q[op->u], q[op->u], n1);
            emit_rr(e, OP_mov, q[op->v], t);
        } else if (g->qmin[i] <= g->qmax[i]) {
            emit_rri(e, OP_shli, t, q[op->v], 2);
            emit_rri(e, OP_ldx32, t, t, (int32_t)g->a_shear[i] - 4 * g->qmin[i]);
            emit_rrr(e, OP_add, q[op->u], q[op->u], t);
        }
    }
    /* the steps of an axis at a multiple of 90°: a shear by the zero angle, its table all 0
     * (M is one fixed sequence of passes, whatever the view) */
    for (int i = 0; i < g->nident && g->flo <= g->fhi; i++) {
        int u = g->ident_uv[i][0], v = g->ident_uv[i][1];
        emit_rri(e, OP_shli, t, q[v], 2);
        emit_rri(e, OP_ldx32, t, t, (int32_t)g->a_zero - 4 * g->flo);
        emit_rrr(e, OP_add, q[u], q[u], t);
    }
    emit_free(e, t);
}

/* 2.2: p = T⁻¹ s in f32 exactly as smp_recon. */
void gen_recon(gen_ctx *g, emit_t *e, const int s[3], int p[3])
{
    emit_stage(e, "2.2 reconstruction point p = inverse view transform of the screen voxel");
    int d[3], t = emit_reg(e), u = emit_reg(e);
    for (int j = 0; j < 3; j++) {
        d[j] = emit_reg(e);
        emit_rr(e, OP_itof, d[j], s[j]);
        emit_rrf(e, OP_faddi, d[j], d[j], g->sv.negc);
    }
    for (int i = 0; i < 3; i++) {
        emit_rrf(e, OP_fmuli, t, d[0], g->sv.rt[i][0]);
        emit_rrf(e, OP_fmuli, u, d[1], g->sv.rt[i][1]);
        emit_rrr(e, OP_fadd, t, t, u);
        emit_rrf(e, OP_fmuli, u, d[2], g->sv.rt[i][2]);
        emit_rrr(e, OP_fadd, t, t, u);
        emit_rrf(e, OP_faddi, p[i], t, g->sv.c);
    }
    for (int j = 0; j < 3; j++)
        emit_free(e, d[j]);
    emit_free(e, t), emit_free(e, u);
}

/* Address in VOX of the voxel at integer coordinates idx[3] (overwrites idx). */
void gen_vox_addr(gen_ctx *g, emit_t *e, const gen_regs *R, int idx[3], int addr)
{
    for (int a = 0; a < 3; a++)
        emit_rrr(e, OP_sub, idx[a], idx[a], R->og[a]);
    if (g->vs0 >= 0) {
        /* strides and base in registers (a node's brick or the stored block): the address
         * includes the base, loads add only the corner offset */
        emit_rrr(e, OP_mul, addr, idx[2], g->vs01);
        emit_rrr(e, OP_mul, idx[1], idx[1], g->vs0);
        emit_rrr(e, OP_add, addr, addr, idx[1]);
        emit_rrr(e, OP_add, addr, addr, idx[0]);
        emit_rrr(e, OP_add, addr, addr, g->vbase);
        return;
    }
    emit_rri(e, OP_muli, addr, idx[2], (int32_t)g->E[1]);
    emit_rrr(e, OP_add, addr, addr, idx[1]);
    emit_rri(e, OP_muli, addr, addr, (int32_t)g->E[0]);
    emit_rrr(e, OP_add, addr, addr, idx[0]);
}

/* Classified value of the voxel at VOX + addr + off: alpha and color registers. */
void gen_lookup(gen_ctx *g, emit_t *e, int addr, int32_t off, int a, int c)
{
    emit_rri(e, OP_ldx8, a, addr, (int32_t)g->a_vox + off);
    emit_rri(e, OP_shli, a, a, 2);
    emit_rri(e, OP_ldx32, c, a, (int32_t)g->a_lutc);
    emit_rri(e, OP_ldx32, a, a, (int32_t)g->a_luta);
}

/* The voxels at VOX + addr + off[k] (k < n) into v[k]: from this PE's stored block, or, where
 * the node lives in another PE's block (g->rflag), from the home PE's memory through the
 * router ("overlapped storage ... can be replaced with additional communication").  Both
 * sides of the plural if/else are issued. */
static void fetch_voxels(gen_ctx *g, emit_t *e, int addr, const int32_t *off, int n, int *v)
{
    emit_stage(e, "2.3 resample: voxels of a node from its home PE's stored block (router)");
    emit_r(e, OP_if, g->rflag);
    for (int k = 0; k < n; k++)
        emit_rrri(e, OP_rldx8, v[k], g->rhome, addr, (int32_t)g->a_vox + off[k]);
    emit_stage(e, "2.3 resample: voxels of a node from this PE's stored block");
    emit_none(e, OP_else);
    for (int k = 0; k < n; k++)
        emit_rri(e, OP_ldx8, v[k], addr, (int32_t)g->a_vox + off[k]);
    emit_none(e, OP_endif);
    emit_stage(e, "2.3 resample: classify the voxels through the tables");
}

static void lookup_loaded(gen_ctx *g, emit_t *e, int a, int c)
{
    emit_rri(e, OP_shli, a, a, 2);
    emit_rri(e, OP_ldx32, c, a, (int32_t)g->a_lutc);
    emit_rri(e, OP_ldx32, a, a, (int32_t)g->a_luta);
}

void gen_block_origin(gen_ctx *g, emit_t *e, int pe, int o[3])
{
    const lay_t *l = g->l;
    int t = emit_reg(e);
    /* px = pe mod gx, py = pe div gx; bx = px div zx, by = py div zy,
     * bz = (py mod zy)·zx + px mod zx; origin = b·bs */
    emit_rri(e, OP_andi, o[0], pe, (int32_t)l->gx - 1);
    emit_rri(e, OP_shri, o[1], pe, (int32_t)gen_ilog2(l->gx));
    emit_rri(e, OP_andi, o[2], o[1], (int32_t)l->zy - 1);
    emit_rri(e, OP_shli, o[2], o[2], (int32_t)gen_ilog2(l->zx));
    emit_rri(e, OP_andi, t, o[0], (int32_t)l->zx - 1);
    emit_rrr(e, OP_add, o[2], o[2], t);
    emit_rri(e, OP_shri, o[0], o[0], (int32_t)gen_ilog2(l->zx));
    emit_rri(e, OP_shri, o[1], o[1], (int32_t)gen_ilog2(l->zy));
    for (int a = 0; a < 3; a++)
        emit_rri(e, OP_shli, o[a], o[a], (int32_t)gen_ilog2(l->bs[a]));
    emit_free(e, t);
}

void gen_lerp(emit_t *e, int d, int a, int b, int t, int tmp)
{
    emit_rrr(e, OP_fsub, tmp, b, a);
    emit_rrr(e, OP_fmul, tmp, t, tmp);
    emit_rrr(e, OP_fadd, d, a, tmp);
}

/* The owner-PE term *D and the address term *A of coordinate idx[ax] + j along axis ax (new
 * registers): the parts of gen_screen_dest's sums, pe = (by·zy + bz div zx)·gx + bx·zx +
 * bz mod zx and byte (lz·bs1 + ly)·bs0 + lx, one axis at a time; *D = out (the register
 * holding CORNER_OUT) where the coordinate lies outside the cube.  t: scratch. */
static void corner_terms(gen_ctx *g, emit_t *e, int ax, int j, const int idx[3], int t, int out,
                         int *D, int *A)
{
    const lay_t *l = g->l;
    const uint32_t lzx = gen_ilog2(l->zx), lgx = gen_ilog2(l->gx);
    int d = emit_reg(e), a = emit_reg(e), c = idx[ax];
    if (j == 1) {
        c = a;
        emit_rri(e, OP_addi, c, idx[ax], 1);
    }
    emit_rri(e, OP_shri, t, c, (int32_t)gen_ilog2(l->n)); /* nonzero outside 0 <= c < n */
    emit_rri(e, OP_shri, d, c, (int32_t)gen_ilog2(l->bs[ax]));
    emit_rri(e, OP_andi, a, c, (int32_t)l->bs[ax] - 1);
    if (ax == 0) {
        emit_rri(e, OP_shli, d, d, (int32_t)lzx);
    } else if (ax == 1) {
        emit_rri(e, OP_shli, d, d, (int32_t)(gen_ilog2(l->zy) + lgx));
        emit_rri(e, OP_shli, a, a, (int32_t)gen_ilog2(l->bs[0]));
    } else {
        int m = emit_reg(e);
        emit_rri(e, OP_andi, m, d, (int32_t)l->zx - 1);
        emit_rri(e, OP_shri, d, d, (int32_t)lzx);
        emit_rri(e, OP_shli, d, d, (int32_t)lgx);
        emit_rrr(e, OP_add, d, d, m);
        emit_rri(e, OP_shli, a, a, (int32_t)(gen_ilog2(l->bs[0]) + gen_ilog2(l->bs[1])));
        emit_free(e, m);
    }
    emit_rrrr(e, OP_sel, d, t, out, d);
    *D = d;
    *A = a;
}

/* 2.3, baseline trilinear: the 8 corners c0 + (dx, dy, dz) of the cell at idx[3] (c0 =
 * floor(p)) read through the router from the PEs that own them, raw voxel values into v[8]
 * (0 for a corner outside the cube, as the native sample).  Sect. 2: "Performing resampling
 * and reading the values of its neighboring processors"; Sect. 5: overlapped storage "can
 * be replaced with additional communication", which the baseline does: its blocks keep no
 * ghost layer.  The owner PE and the byte in its block are sums of one term per axis (the
 * block layout is separable: gen_screen_dest), so each axis computes its two terms for c
 * and c + 1 once and a corner costs two adds, a compare and its masked load; an MPL
 * programmer writes router[pe].vox[a] for each corner, one router load per corner.  A
 * coordinate outside the cube gets the PE term OUT, so that a corner's PE sum is negative
 * exactly when one of its coordinates is outside (OUT < 0 and 3 OUT + the largest PE sum
 * does not wrap); such a corner is not loaded and reads 0.  The terms of y and z fold into
 * four before x's are made, which keeps the stage within the MP-1's 48 registers. */
#define CORNER_OUT ((int32_t)0xF0000000)
static void tri_corners_router(gen_ctx *g, emit_t *e, const int idx[3], int v[8])
{
    const lay_t *l = g->l;
    MP2_ASSERT(l->pes < (1u << 27));
    emit_stage(e, "2.3 resample: trilinear, the 8 corners from their owner PEs (router)");
    int t = emit_reg(e), out = emit_reg(e);
    emit_ri(e, OP_li, out, CORNER_OUT);
    int D[3][2], A[3][2], Dyz[4], Ayz[4];
    corner_terms(g, e, 2, 0, idx, t, out, &D[2][0], &A[2][0]);
    corner_terms(g, e, 2, 1, idx, t, out, &D[2][1], &A[2][1]);
    for (int jy = 0; jy < 2; jy++) {
        corner_terms(g, e, 1, jy, idx, t, out, &D[1][jy], &A[1][jy]);
        for (int jz = 0; jz < 2; jz++) {
            int k = jy + 2 * jz;
            Dyz[k] = emit_reg(e), Ayz[k] = emit_reg(e);
            emit_rrr(e, OP_add, Dyz[k], D[1][jy], D[2][jz]);
            emit_rrr(e, OP_add, Ayz[k], A[1][jy], A[2][jz]);
        }
        emit_free(e, D[1][jy]), emit_free(e, A[1][jy]);
    }
    for (int j = 0; j < 2; j++)
        emit_free(e, D[2][j]), emit_free(e, A[2][j]);
    corner_terms(g, e, 0, 0, idx, t, out, &D[0][0], &A[0][0]);
    corner_terms(g, e, 0, 1, idx, t, out, &D[0][1], &A[0][1]);
    int dest = emit_reg(e), addr = emit_reg(e);
    for (int k = 0; k < 8; k++) {
        int jx = k & 1, yz = k >> 1;
        emit_rrr(e, OP_add, dest, D[0][jx], Dyz[yz]);
        emit_rrr(e, OP_add, addr, A[0][jx], Ayz[yz]);
        /* v[k] = 0 where a coordinate is outside; the others load over it */
        emit_rri(e, OP_gei, v[k], dest, 0);
        emit_r(e, OP_if, v[k]);
        emit_rrri(e, OP_rldx8, v[k], dest, addr, (int32_t)g->a_vox);
        emit_none(e, OP_endif);
    }
    for (int j = 0; j < 2; j++)
        emit_free(e, D[0][j]), emit_free(e, A[0][j]);
    for (int k = 0; k < 4; k++)
        emit_free(e, Dyz[k]), emit_free(e, Ayz[k]);
    emit_free(e, dest), emit_free(e, addr), emit_free(e, t), emit_free(e, out);
    emit_stage(e, "2.3 resample: classify the voxels through the tables");
}

/* 2.3: resample opacity and intensity at p (registers freed: p). */
void gen_resample(gen_ctx *g, emit_t *e, const gen_regs *R, const int p[3], int alpha,
                          int color)
{
    int idx[3], addr = emit_reg(e);
    for (int a = 0; a < 3; a++)
        idx[a] = emit_reg(e);
    if (!g->tri) {
        emit_stage(e, "2.3 resample: zero-order hold, the voxel at floor(p + 0.5)");
        for (int a = 0; a < 3; a++) {
            emit_rrf(e, OP_faddi, idx[a], p[a], 0.5f);
            emit_rrm(e, OP_ftoi, idx[a], idx[a], RND_DOWN);
        }
        if (g->o->alg == WARP_WZ) {
            /* Sect. 1: "The zero-order hold (Wz), simply reads the voxel value needed through
             * the general interconnection network": the owner PE of the voxel and its byte in
             * the owner's block, fetched with one router load; outside the cube it is 0. */
            emit_stage(e, "2.3 resample: zero-order hold, the voxel from its owner PE (router)");
            int in = emit_reg(e), t = emit_reg(e), dest = emit_reg(e);
            gen_screen_in(g, e, idx, in, t);
            gen_screen_dest(g, e, idx, dest, addr, t);
            emit_rri(e, OP_shri, addr, addr, 2);
            emit_ri(e, OP_li, alpha, 0);
            emit_r(e, OP_if, in);
            emit_rrri(e, OP_rldx8, alpha, dest, addr, (int32_t)g->a_vox);
            emit_none(e, OP_endif);
            emit_free(e, in), emit_free(e, t), emit_free(e, dest);
            lookup_loaded(g, e, alpha, color);
            for (int a = 0; a < 3; a++)
                emit_free(e, idx[a]);
            emit_free(e, addr);
            return;
        }
        gen_vox_addr(g, e, R, idx, addr);
        if (g->vs0 >= 0) {
            emit_rri(e, OP_ldx8, alpha, addr, 0);
            lookup_loaded(g, e, alpha, color);
        } else if (g->rflag >= 0) {
            int32_t off0 = 0;
            fetch_voxels(g, e, addr, &off0, 1, &alpha);
            lookup_loaded(g, e, alpha, color);
        } else {
            gen_lookup(g, e, addr, 0, alpha, color);
        }
    } else {
        emit_stage(e, "2.3 resample: trilinear, opacity and intensity separately");
        int f[3];
        for (int a = 0; a < 3; a++) {
            f[a] = emit_reg(e);
            emit_rrm(e, OP_ftoi, idx[a], p[a], RND_DOWN);
            emit_rr(e, OP_itof, f[a], idx[a]);
            emit_rrr(e, OP_fsub, f[a], p[a], f[a]);
        }
        int va[8], vc[8];
        int32_t offs[8];
        for (int k = 0; k < 8; k++) {
            offs[k] = (k & 1) + ((k >> 1) & 1) * (int32_t)g->E[0] +
                      ((k >> 2) & 1) * (int32_t)(g->E[0] * g->E[1]);
            va[k] = emit_reg(e);
            vc[k] = g->o->alg == WARP_WT ? -1 : emit_reg(e);
        }
        if (g->o->alg == WARP_WT) {
            /* the baseline: corners through the router, no stored copy (tri_corners_router);
             * the intensity registers only once the corners are in */
            tri_corners_router(g, e, idx, va);
            for (int k = 0; k < 8; k++) {
                vc[k] = emit_reg(e);
                lookup_loaded(g, e, va[k], vc[k]);
            }
            emit_stage(e, "2.3 resample: trilinear, opacity and intensity separately");
        } else if (g->vs0 >= 0) {
            gen_vox_addr(g, e, R, idx, addr);
            /* register strides: the corner rows at addr, + S0, + S01, + S0 + S01 */
            int row = idx[0];
            for (int k = 0; k < 8; k += 2) {
                emit_rr(e, OP_mov, row, addr);
                if (k & 2)
                    emit_rrr(e, OP_add, row, row, g->vs0);
                if (k & 4)
                    emit_rrr(e, OP_add, row, row, g->vs01);
                emit_rri(e, OP_ldx8, va[k], row, 0);
                emit_rri(e, OP_ldx8, va[k + 1], row, 1);
            }
            for (int k = 0; k < 8; k++)
                lookup_loaded(g, e, va[k], vc[k]);
        } else if (g->rflag < 0) {
            gen_vox_addr(g, e, R, idx, addr);
            for (int k = 0; k < 8; k++)
                gen_lookup(g, e, addr, offs[k], va[k], vc[k]);
        } else {
            gen_vox_addr(g, e, R, idx, addr);
            fetch_voxels(g, e, addr, offs, 8, va);
            for (int k = 0; k < 8; k++)
                lookup_loaded(g, e, va[k], vc[k]);
            emit_stage(e, "2.3 resample: trilinear, opacity and intensity separately");
        }
        int tmp = emit_reg(e);
        int *vv[2] = {va, vc};
        int out[2] = {alpha, color};
        for (int w = 0; w < 2; w++) {
            int *v = vv[w];
            /* corners k = dx + 2 dy + 4 dz; x, then y, then z, as smp_tri */
            gen_lerp(e, v[0], v[0], v[1], f[0], tmp);
            gen_lerp(e, v[2], v[2], v[3], f[0], tmp);
            gen_lerp(e, v[4], v[4], v[5], f[0], tmp);
            gen_lerp(e, v[6], v[6], v[7], f[0], tmp);
            gen_lerp(e, v[0], v[0], v[2], f[1], tmp);
            gen_lerp(e, v[4], v[4], v[6], f[1], tmp);
            gen_lerp(e, out[w], v[0], v[4], f[2], tmp);
        }
        emit_free(e, tmp);
        for (int k = 0; k < 8; k++)
            emit_free(e, va[k]), emit_free(e, vc[k]);
        for (int a = 0; a < 3; a++)
            emit_free(e, f[a]);
    }
    for (int a = 0; a < 3; a++)
        emit_free(e, idx[a]);
    emit_free(e, addr);
}

/* 2.4: in = 1 where the screen voxel s lies in the screen cube. */
void gen_screen_in(gen_ctx *g, emit_t *e, const int s[3], int in, int t)
{
    emit_rrr(e, OP_or, t, s[0], s[1]);
    emit_rrr(e, OP_or, t, t, s[2]);
    emit_rri(e, OP_shri, t, t, (int32_t)gen_ilog2(g->l->n));
    emit_rri(e, OP_eqi, in, t, 0);
}

/* 2.4: the screen PE of s and the byte offset of s in that PE's screen block. */
void gen_screen_dest(gen_ctx *g, emit_t *e, const int s[3], int dest, int addr, int t)
{
    const lay_t *l = g->l;
    int b[3], lo[3];
    for (int a = 0; a < 3; a++) {
        b[a] = emit_reg(e);
        lo[a] = emit_reg(e);
        emit_rri(e, OP_shri, b[a], s[a], (int32_t)gen_ilog2(l->bs[a]));
        emit_rri(e, OP_andi, lo[a], s[a], (int32_t)l->bs[a] - 1);
    }
    /* pe_x = bx·zx + bz mod zx, pe_y = by·zy + bz div zx, dest = pe_y·gx + pe_x */
    emit_rri(e, OP_shli, b[0], b[0], (int32_t)gen_ilog2(l->zx));
    emit_rri(e, OP_andi, t, b[2], (int32_t)l->zx - 1);
    emit_rrr(e, OP_add, b[0], b[0], t);
    emit_rri(e, OP_shli, b[1], b[1], (int32_t)gen_ilog2(l->zy));
    emit_rri(e, OP_shri, t, b[2], (int32_t)gen_ilog2(l->zx));
    emit_rrr(e, OP_add, b[1], b[1], t);
    emit_rri(e, OP_shli, dest, b[1], (int32_t)gen_ilog2(l->gx));
    emit_rrr(e, OP_add, dest, dest, b[0]);
    /* local index ((lz·bs1 + ly)·bs0 + lx), 4 bytes each */
    emit_rri(e, OP_shli, addr, lo[2], (int32_t)gen_ilog2(l->bs[1]));
    emit_rrr(e, OP_add, addr, addr, lo[1]);
    emit_rri(e, OP_shli, addr, addr, (int32_t)gen_ilog2(l->bs[0]));
    emit_rrr(e, OP_add, addr, addr, lo[0]);
    emit_rri(e, OP_shli, addr, addr, 2);
    for (int a = 0; a < 3; a++)
        emit_free(e, b[a]), emit_free(e, lo[a]);
}

/* 2.4: if the screen voxel s lies in the screen cube, send (alpha, color) to its PE. */
void gen_send(gen_ctx *g, emit_t *e, const int s[3], int alpha, int color)
{
    emit_stage(e, "2.4 send resampled opacity and intensity to the screen processor");
    int t = emit_reg(e), in = emit_reg(e);
    gen_screen_in(g, e, s, in, t);
    emit_r(e, OP_if, in);
    int dest = emit_reg(e), addr = emit_reg(e);
    gen_screen_dest(g, e, s, dest, addr, t);
    emit_rrri(e, OP_rstx32, alpha, dest, addr, (int32_t)g->a_scra);
    emit_rrri(e, OP_rstx32, color, dest, addr, (int32_t)g->a_scrc);
    emit_none(e, OP_endif);
    emit_free(e, dest), emit_free(e, addr), emit_free(e, in), emit_free(e, t);
}

/* One virtual processor at q[3] (registers consumed as the screen voxel). */
void gen_processor(gen_ctx *g, emit_t *e, const gen_regs *R, int q[3])
{
    int p[3], alpha = emit_reg(e), color = emit_reg(e);
    gen_assign(g, e, q);
    for (int a = 0; a < 3; a++)
        p[a] = emit_reg(e);
    gen_recon(g, e, q, p);
    gen_resample(g, e, R, p, alpha, color);
    for (int a = 0; a < 3; a++)
        emit_free(e, p[a]);
    gen_out(g, e, q, alpha, color);
    emit_free(e, alpha), emit_free(e, color);
}

void gen_regs_load(gen_ctx *g, emit_t *e, gen_regs *R, int zero)
{
    for (int a = 0; a < 3; a++) {
        R->o[a] = emit_reg(e);
        R->og[a] = emit_reg(e);
        emit_rsi(e, OP_ld32, R->o[a], zero, (int32_t)g->a_const + C_OX + 4 * a);
        emit_rsi(e, OP_ld32, R->og[a], zero, (int32_t)g->a_const + C_GX + 4 * a);
    }
}

void gen_regs_free(emit_t *e, gen_regs *R)
{
    for (int a = 0; a < 3; a++)
        emit_free(e, R->o[a]), emit_free(e, R->og[a]);
}

static int32_t floor_div(int32_t a, int32_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

void gen_sample_cell(const gen_ctx *g, const int32_t q[3], int32_t c[3])
{
    int32_t s[3];
    float p[3];
    view_m(g->vw, q, s);
    smp_recon(&g->sv, s, p);
    if (g->tri) {
        float f[3];
        smp_tri_base(p, c, f);
    } else {
        smp_zoh_index(p, c);
    }
}

int gen_sample_blocks(const gen_ctx *g, const int32_t q[3], uint32_t lo[3], uint32_t hi[3])
{
    const lay_t *l = g->l;
    int32_t c0[3], c1[3];
    gen_sample_cell(g, q, c0);
    for (int a = 0; a < 3; a++)
        c1[a] = c0[a] + (g->tri ? 1 : 0);
    for (int a = 0; a < 3; a++) {
        int32_t bs = (int32_t)l->bs[a];
        /* b·bs − G <= c0 and c1 <= b·bs + bs − 1 + G */
        int32_t b0 = -floor_div(-(c1[a] - g->G - bs + 1), bs), b1 = floor_div(c0[a] + g->G, bs);
        if (b0 < 0)
            b0 = 0;
        if (b1 > (int32_t)l->bn[a] - 1)
            b1 = (int32_t)l->bn[a] - 1;
        if (b0 > b1)
            return 0;
        lo[a] = (uint32_t)b0;
        hi[a] = (uint32_t)b1;
    }
    return 1;
}

/* Margin processors: PEs next to the cube's faces compute the screen voxels M's image of the
 * cube does not reach. */
void gen_margin(gen_ctx *g, emit_t *e, const gen_regs *R, int zero)
{
    if (g->mmax == 0)
        return;
    int q[3], cnt = emit_reg(e), act = emit_reg(e), ms = emit_sreg(e);
    emit_stage(e, "2.0 VWS: margin processors outside the cube");
    emit_rsi(e, OP_ld32, cnt, zero, (int32_t)g->a_const + C_NM);
    gen_loop lm;
    gen_loop_begin(e, &lm, "margin", (int32_t)g->mmax);
    emit_rs(e, OP_lis, act, lm.s);
    emit_rrr(e, OP_lt, act, act, cnt);
    emit_r(e, OP_if, act);
    emit_ssi(e, OP_smuli, ms, lm.s, 12);
    for (int a = 0; a < 3; a++) {
        q[a] = emit_reg(e);
        emit_rsi(e, OP_ld32, q[a], ms, (int32_t)g->a_margin + 4 * a);
    }
    gen_processor(g, e, R, q);
    for (int a = 0; a < 3; a++)
        emit_free(e, q[a]);
    emit_none(e, OP_endif);
    gen_loop_end(e, &lm);
    emit_free(e, cnt), emit_free(e, act);
    emit_sfree(e, ms);
}

/* ---- the sample stream: the sink the frame driver chose ---- */

static void send_begin(gen_ctx *g, emit_t *e) { (void)g, (void)e; }
static void send_end(gen_ctx *g, emit_t *e) { (void)g, (void)e; }
const gen_sink gen_sink_send = {send_begin, gen_send, send_end};

void gen_out_begin(gen_ctx *g, emit_t *e) { g->sink->begin(g, e); }
void gen_out(gen_ctx *g, emit_t *e, const int s[3], int alpha, int color)
{
    g->sink->out(g, e, s, alpha, color);
}
void gen_out_end(gen_ctx *g, emit_t *e) { g->sink->end(g, e); }

void gen_meta_num(mp2_program *p, const char *key, long long v)
{
    char buf[32];
    snprintf(buf, sizeof buf, "%lld", v);
    trace_add_meta(p, key, buf);
}

int gen_save(mp2_program *p, uint32_t pes, uint32_t bytes, gen_fill_fn fill, const void *ctx,
             const char *tpath, const char *ppath)
{
    pmem_writer *w = pmem_writer_open(ppath, pes, bytes, 0, MP2_PMEM_COLS, 0);
    if (!w)
        return -1;
    const uint32_t cp = pmem_writer_chunk_pes(w);
    uint8_t *buf = mp2_malloc((size_t)cp * bytes);
    int rc = 0;
    for (uint32_t lo = 0; rc == 0 && lo < pes; lo += cp) {
        const uint32_t hi = pes - lo < cp ? pes : lo + cp;
        memset(buf, 0, (size_t)(hi - lo) * bytes);
        for (uint32_t pe = lo; pe < hi; pe++)
            fill(ctx, pe, buf + (size_t)(pe - lo) * bytes);
        rc = pmem_writer_put(w, lo, hi, buf, bytes, NULL, NULL, 0, 0);
    }
    free(buf);
    const uint32_t crc = pmem_writer_crc(w);
    if (rc != 0) {
        pmem_writer_abort(w);
        return -1;
    }
    if (pmem_writer_close(w, NULL) != 0)
        return -1;
    const char *base = strrchr(ppath, '/');
    p->machine_pes = pes;
    p->machine_pmem = bytes;
    p->machine_line = 1;
    p->pmem.present = 1;
    p->pmem.file = mp2_strdup(base ? base + 1 : ppath);
    p->pmem.pes = pes;
    p->pmem.bytes = bytes;
    p->pmem.crc32 = crc;
    return trace_save(p, tpath);
}

/* ---- octree node records (gen_octree.c, gen_balance.c) ---- */

void gen_put_record(uint8_t *at, const oct_node *nd)
{
    uint32_t x, y, z;
    oct_unmorton(nd->code, &x, &y, &z);
    MP2_ASSERT(nd->level < 16 && nd->home < (1u << 20));
    at[NR_HOME] = (uint8_t)nd->home;
    at[NR_HOME + 1] = (uint8_t)(nd->home >> 8);
    /* above 64K PEs the home PE's bits 16..19 ride in the level byte's high nibble (zero,
     * and the records unchanged, at 64K PEs and fewer) */
    at[NR_LEVEL] = (uint8_t)(nd->level | (nd->home >> 16) << 4);
    MP2_ASSERT(x + NR_BIAS <= 255 && y + NR_BIAS <= 255 && z + NR_BIAS <= 255);
    at[NR_X] = (uint8_t)(x + NR_BIAS);
    at[NR_Y] = (uint8_t)(y + NR_BIAS);
    at[NR_Z] = (uint8_t)(z + NR_BIAS);
    at[NR_VALUE] = nd->value;
    for (int i = 0; i < 4; i++)
        at[NR_CODE + i] = (uint8_t)(nd->code >> (8 * i));
}
