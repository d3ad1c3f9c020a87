/* gen_stages.c — the stages of the baseline frame (wz, wt): 1.0 PPS, the classification
 * tables every variant starts with; the baseline warp stage (every voxel of the PE's block,
 * then the margin processors); 3.0 the compositing stage and the frame buffer, which every
 * variant ends with.  Built from gen_blocks.c and the emitter only. */
#include "mp2/emit.h"
#include "mp2/util.h"
#include "gen_internal.h"

/* 1.0 PPS: the classification tables, on every PE. */
void gen_pps(gen_ctx *g, emit_t *e)
{
    emit_stage(e, "1.0 PPS: classify, opacity and intensity tables (Fig. 4)");
    emit_n(e, OP_region, "pps");
    int v = emit_reg(e), x = emit_reg(e), c = emit_reg(e), k255 = emit_reg(e), zero = emit_reg(e),
        one = emit_reg(e), den = emit_reg(e);
    emit_rf(e, OP_lif, k255, 255.0f);
    emit_rf(e, OP_lif, zero, 0.0f);
    emit_rf(e, OP_lif, one, 1.0f);
    emit_rf(e, OP_lif, den, g->tf.den);
    gen_loop lp;
    gen_loop_begin(e, &lp, "pps", 256);
    int sa = emit_sreg(e);
    emit_rs(e, OP_lis, v, lp.s);
    emit_rr(e, OP_itof, v, v);
    emit_rrf(e, OP_faddi, x, v, g->tf.negt0);
    emit_rrr(e, OP_fdiv, x, x, den);
    emit_rrr(e, OP_fmax, x, x, zero);
    emit_rrr(e, OP_fmin, x, x, one);
    emit_rrf(e, OP_fmuli, x, x, g->tf.amax);
    emit_rrr(e, OP_fdiv, c, v, k255);
    emit_ssi(e, OP_sshli, sa, lp.s, 2);
    emit_rsi(e, OP_st32, x, sa, (int32_t)g->a_luta);
    emit_rsi(e, OP_st32, c, sa, (int32_t)g->a_lutc);
    emit_sfree(e, sa);
    gen_loop_end(e, &lp);
    emit_n(e, OP_endregion, "pps");
    emit_free(e, v), emit_free(e, x), emit_free(e, c), emit_free(e, k255), emit_free(e, zero);
    emit_free(e, one), emit_free(e, den);
}

/* 2.1: π′ = Mπ on the registers q[3] (in place). */
void gen_warp(gen_ctx *g, emit_t *e)
{
    const lay_t *l = g->l;
    gen_regs R;
    int zero = emit_sreg(e);
    emit_stage(e, "2.0 VWS: load the block origin");
    emit_n(e, OP_region, "warp");
    emit_si(e, OP_sli, zero, 0);
    gen_regs_load(g, e, &R, zero);
    gen_out_begin(g, e);
    /* every voxel of the block: ACU loops, outermost first; the innermost axis is x, or with
     * precompositing the object axis that runs closest to the screen rays */
    int ax[3] = {2, 1, 0};
    if (g->fast != 0) {
        ax[2] = g->fast;
        ax[1] = g->fast == 1 ? 0 : 1;
        ax[0] = 3 - ax[1] - ax[2];
    }
    static const char *const names[3] = {"vx", "vy", "vz"};
    gen_loop lp[3];
    int q[3], ls[3];
    for (int i = 0; i < 3; i++) {
        gen_loop_begin(e, &lp[i], names[ax[i]], (int32_t)l->bs[ax[i]]);
        ls[ax[i]] = lp[i].s;
    }
    emit_stage(e, "2.0 VWS: virtual processor = block origin + (x, y, z)");
    for (int a = 0; a < 3; a++) {
        q[a] = emit_reg(e);
        emit_rs(e, OP_lis, q[a], ls[a]);
        if (a == g->fast && g->fast_rev) {
            emit_rr(e, OP_neg, q[a], q[a]);
            emit_rri(e, OP_addi, q[a], q[a], (int32_t)l->bs[a] - 1);
        }
        emit_rrr(e, OP_add, q[a], q[a], R.o[a]);
    }
    gen_processor(g, e, &R, q);
    for (int a = 0; a < 3; a++)
        emit_free(e, q[a]);
    for (int i = 2; i >= 0; i--)
        gen_loop_end(e, &lp[i]);
    gen_margin(g, e, &R, zero);
    gen_out_end(g, e);
    emit_n(e, OP_endregion, "warp");
    gen_regs_free(e, &R);
    emit_sfree(e, zero);
}

/* 3.0 CS, ray by ray: for each of the F = bs[0]·bs[1] ray segments of the screen block,
 *   (1) front to back over its bs[2] samples, in registers, as transmittance T = 1 − A:
 *       C += (T·α)·c, T −= T·α: 6 plural instructions a sample (the first one sets C = α·c,
 *       T = 1 − α: 4), with precompositing's premultiplied pieces C += T·C_p, T −= T·A_p;
 *   (2) the z-blocks' segments of the ray combined by the segmented scan of `over`,
 *       (C, T) over (C_b, T_b) = (C + T·C_b, T·T_b), as the reverse (suffix) scan: at the
 *       level of distance d every PE takes the (C, T) of the PE d further back along the ray
 *       over the X-net and, where that PE lies in its segment (the level's flag, the same for
 *       all of the PE's rays: computed once before the loop), combines front over back; the
 *       rows first (east, the z-blocks bz mod zx of a tile row), then the columns (south, the
 *       tile rows' totals), so the ray's total ends on its front PE (bz = 0);
 *   (3) pixel = round(255 C) into the frame buffer.
 * gen_scan_levels gives the levels of (2) along each axis. */
void gen_scan_levels(const lay_t *l, uint32_t lv[2])
{
    lv[0] = gen_ilog2(l->zx);
    lv[1] = gen_ilog2(l->zy);
}

void gen_composite(gen_ctx *g, emit_t *e)
{
    const lay_t *l = g->l;
    uint32_t F = l->bs[0] * l->bs[1], lv[2];
    gen_scan_levels(l, lv);
    uint32_t nlev = lv[0] + lv[1];
    emit_n(e, OP_region, "composite");
    emit_stage(e, "3.0 CS: the scan's segment flags, one per level (the z-block's place in its tile)");
    int one = emit_reg(e), bz = emit_reg(e), t = emit_reg(e), zero = emit_sreg(e);
    int m[2 * 16];
    MP2_ASSERT(nlev <= 2 * 16);
    emit_rf(e, OP_lif, one, 1.0f);
    emit_si(e, OP_sli, zero, 0);
    emit_rsi(e, OP_ld32, bz, zero, (int32_t)g->a_const + C_BZ);
    for (uint32_t k = 0; k < nlev; k++) {
        /* along the row: the PE's place r = bz mod zx, partner r + d inside the tile row;
         * along the column: the tile row j = bz div zx, partner j + d inside the tile */
        int row = k < lv[0];
        uint32_t d = 1u << (row ? k : k - lv[0]), span = row ? l->zx : l->zy;
        m[k] = emit_reg(e);
        if (row)
            emit_rri(e, OP_andi, t, bz, (int32_t)l->zx - 1);
        else
            emit_rri(e, OP_shri, t, bz, (int32_t)gen_ilog2(l->zx));
        emit_rri(e, OP_lti, m[k], t, (int32_t)span - (int32_t)d);
    }
    int C = emit_reg(e), T = emit_reg(e), a = emit_reg(e), c = emit_reg(e), Cb = emit_reg(e),
        Tb = emit_reg(e), sa = emit_sreg(e);
    gen_loop lc;
    gen_loop_begin(e, &lc, "ray", (int32_t)F);
    emit_stage(e, "3.0 CS: the ray segment front to back (C += T a c, T -= T a)");
    emit_ssi(e, OP_sshli, sa, lc.s, 2);
    for (uint32_t z = 0; z < l->bs[2]; z++) {
        int32_t off = (int32_t)(z * F * 4);
        int pre = g->o->precomposite;
        emit_rsi(e, OP_ld32, a, sa, (int32_t)g->a_scra + off);
        emit_rsi(e, OP_ld32, pre && z == 0 ? C : c, sa, (int32_t)g->a_scrc + off);
        if (pre) {
            /* premultiplied pieces (gen_precomp.c): C = C_p, T = 1 − A_p for the first,
             * then C += T·C_p, T −= T·A_p */
            if (z == 0) {
                emit_rrr(e, OP_fsub, T, one, a);
                continue;
            }
            emit_rrr(e, OP_fmul, c, T, c);
            emit_rrr(e, OP_fadd, C, C, c);
            emit_rrr(e, OP_fmul, a, T, a);
            emit_rrr(e, OP_fsub, T, T, a);
            continue;
        }
        if (z == 0) {
            emit_rrr(e, OP_fmul, C, a, c);
            emit_rrr(e, OP_fsub, T, one, a);
            continue;
        }
        emit_rrr(e, OP_fmul, a, T, a);
        emit_rrr(e, OP_fmul, c, a, c);
        emit_rrr(e, OP_fadd, C, C, c);
        emit_rrr(e, OP_fsub, T, T, a);
    }
    emit_stage(e, "3.0 CS: segmented scan of over along the ray, rows then columns (X-net)");
    for (uint32_t k = 0; k < nlev; k++) {
        int row = k < lv[0];
        uint32_t d = 1u << (row ? k : k - lv[0]);
        mp2_dir dir = row ? DIR_E : DIR_S;
        emit_rrdi(e, OP_xget, Cb, C, dir, d);
        emit_rrdi(e, OP_xget, Tb, T, dir, d);
        emit_r(e, OP_if, m[k]);
        emit_rrr(e, OP_fmul, Cb, T, Cb);
        emit_rrr(e, OP_fadd, C, C, Cb);
        emit_rrr(e, OP_fmul, T, T, Tb);
        emit_none(e, OP_endif);
    }
    emit_stage(e, "3.0 CS: pixel = round(255 C) into the frame buffer");
    emit_rrf(e, OP_fmuli, C, C, 255.0f);
    emit_rrm(e, OP_ftoi, C, C, RND_NEAREST);
    emit_rri(e, OP_maxi, C, C, 0);
    emit_rri(e, OP_mini, C, C, 255);
    emit_rsi(e, OP_st8, C, lc.s, (int32_t)g->a_fb);
    gen_loop_end(e, &lc);
    emit_n(e, OP_endregion, "composite");
    for (uint32_t k = 0; k < nlev; k++)
        emit_free(e, m[k]);
    emit_free(e, C), emit_free(e, T), emit_free(e, a), emit_free(e, c), emit_free(e, Cb);
    emit_free(e, Tb), emit_free(e, one), emit_free(e, bz), emit_free(e, t);
    emit_sfree(e, sa), emit_sfree(e, zero);
}
