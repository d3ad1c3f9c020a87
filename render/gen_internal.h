/* gen_internal.h — the building blocks the stage generators share (render/gen_*.c): the
 * measured facts of a frame, its PE memory layout, and emitters for the steps of the
 * paper's Fig. 4 that every variant performs.  Private to render/. */
#ifndef MP2_GEN_INTERNAL_H
#define MP2_GEN_INTERNAL_H

#include "mp2/emit.h"
#include "mp2/gen.h"
#include "mp2/sample.h"

typedef struct gen_ctx {
    const vol_t *vol;
    const view_t *vw;
    const lay_t *l;
    const gen_opts *o;
    smp_view sv;
    smp_tf tf;
    int tri;
    /* margin processors, grouped by owner PE */
    uint32_t *mcount;       /* [pes] */
    uint32_t *mfirst;       /* [pes + 1] */
    int32_t (*mq)[3];       /* [total] coordinates */
    uint32_t mmax;
    uint64_t mtotal;
    /* shear tables: coordinate range used by each step */
    int32_t qmin[VIEW_MAX_OPS], qmax[VIEW_MAX_OPS];
    /* stored block */
    int32_t G;              /* ghost layer width */
    uint32_t E[3];          /* stored block edges: bs + 2G */
    /* PMEM addresses */
    uint32_t a_const, a_luta, a_lutc, a_shear[VIEW_MAX_OPS], a_vox, a_margin, a_scra, a_scrc,
        a_colc, a_cola, a_fb;
} gen_ctx;

/* Offsets in the per-PE constants block (CONST). */
enum { C_OX = 0, C_OY = 4, C_OZ = 8, C_GX = 12, C_GY = 16, C_GZ = 20, C_NM = 24, C_BZ = 28,
       CONST_BYTES = 32 };

/* Registers that live through the warp stage. */
typedef struct gen_regs {
    int o[3];   /* block origin */
    int og[3];  /* origin − G: stored-block coordinates = q − og */
} gen_regs;

/* ACU loop helpers: for (s = 0; s < n; s++) { body } */
typedef struct gen_loop {
    int s, t;
    const char *top;
    int32_t n;
} gen_loop;

uint32_t gen_ilog2(uint32_t v);

/* ACU loop: gen_loop_begin sets lp->s = 0 and places the top label; the body follows;
 * gen_loop_end increments and branches back while lp->s < n.  The two s registers are
 * allocated by begin and freed by end. */
void gen_loop_begin(emit_t *e, gen_loop *lp, const char *name, int32_t n);
void gen_loop_end(emit_t *e, gen_loop *lp);

/* 1.0 PPS: the opacity and intensity tables at LUT on every PE. */
void gen_pps(gen_ctx *g, emit_t *e);
/* 2.1 π′ = Mπ on the registers q[3], in place. */
void gen_assign(gen_ctx *g, emit_t *e, int q[3]);
/* 2.2 p = T⁻¹s in f32 (registers p[3] must be allocated). */
void gen_recon(gen_ctx *g, emit_t *e, const int s[3], int p[3]);
/* Address in VOX of the voxel at integer coordinates idx[3] (overwrites idx). */
void gen_vox_addr(gen_ctx *g, emit_t *e, const gen_regs *R, int idx[3], int addr);
/* Opacity a and intensity c of the voxel at VOX + addr + off through the tables. */
void gen_lookup(gen_ctx *g, emit_t *e, int addr, int32_t off, int a, int c);
/* d = a + t (b - a), with tmp a scratch register. */
void gen_lerp(emit_t *e, int d, int a, int b, int t, int tmp);
/* 2.3 resample opacity and intensity at p from the PE's stored block. */
void gen_resample(gen_ctx *g, emit_t *e, const gen_regs *R, const int p[3], int alpha,
                  int color);
/* 2.4 if s lies in the screen cube, router-store (alpha, color) into its PE's SCREEN. */
void gen_send(gen_ctx *g, emit_t *e, const int s[3], int alpha, int color);
/* 2.1-2.4 for one virtual processor at q[3] (q is consumed as the screen voxel). */
void gen_processor(gen_ctx *g, emit_t *e, const gen_regs *R, int q[3]);
/* The baseline warp stage: every voxel of the block, then the margin processors. */
void gen_warp(gen_ctx *g, emit_t *e);
/* 3.0 the compositing stage and the frame buffer. */
void gen_composite(gen_ctx *g, emit_t *e);

#endif
