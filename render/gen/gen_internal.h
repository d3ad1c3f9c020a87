/* gen_internal.h — the SIMD program generator's own interfaces (render/gen/): the measured
 * facts of a frame and its PE memory layout (gen_ctx), the building blocks of gen_blocks.c,
 * the stages (gen_stages.c, gen_octree.c, gen_precomp.c, gen_balance.c) the frame driver
 * (gen_frame.c) runs.  Layers, each using only those below it: emit.c < gen_blocks.c <
 * the stage files < gen_frame.c.  Private to render/gen/. */
#ifndef MP2_GEN_INTERNAL_H
#define MP2_GEN_INTERNAL_H

#include "mp2/balance.h"
#include "mp2/emit.h"
#include "mp2/gen.h"
#include "mp2/octree.h"
#include "mp2/sample.h"

typedef struct gen_ctx gen_ctx;

/* Where the warp stage's samples go (2.4): straight to the screen PE (gen_sink_send,
 * gen_blocks.c) or into a precompositing run (gen_sink_precomp, gen_precomp.c).  The frame
 * driver chooses; gen_out_begin / gen_out / gen_out_end call through it. */
typedef struct gen_sink {
    void (*begin)(gen_ctx *g, emit_t *e);
    void (*out)(gen_ctx *g, emit_t *e, const int s[3], int alpha, int color);
    void (*end)(gen_ctx *g, emit_t *e);
} gen_sink;

struct gen_ctx {
    const vol_t *vol;
    const view_t *vw;
    const lay_t *l;
    const gen_opts *o;
    smp_view sv;
    smp_tf tf;
    int tri;
    cls_vol cv;             /* the voxels read through the classification's tables */
    /* margin processors of the margin loop (gen_margin), grouped by the PE that runs them */
    uint32_t *mcount;       /* [pes] */
    uint32_t *mfirst;       /* [pes + 1] */
    int32_t (*mq)[3];       /* [total] coordinates */
    uint32_t mmax;
    uint64_t mtotal;
    /* octree variants without dynamic balancing: margin processors that run at the head of
     * the node loop as level-0 records (gen_oct_place_margins), grouped by PE */
    uint32_t *ncount;       /* [pes] */
    uint32_t *nfirst;       /* [pes + 1] */
    int32_t (*nq)[3];       /* [total] coordinates */
    uint32_t *nhome;        /* [total] the record's home: the PE itself, or (static balancing)
                             * the PE of the nearest block, its voxels then fetched into a brick */
    uint32_t nmax;
    uint64_t ntotal;
    uint32_t *nfetch;       /* [pes] of the PE's margin records, those with a fetched brick */
    uint32_t nfmax;         /* the most on one PE: the fetch loop's length */
    uint32_t a_mfetch;      /* per fetch slot and corner: source PE, source address, target */
    uint32_t mbrick0;       /* offset in BRICK of the margin records' bricks */
    /* shear tables: coordinate range used by each step */
    int32_t qmin[VIEW_MAX_OPS], qmax[VIEW_MAX_OPS];
    /* M as a fixed sequence of passes: 3 shear steps per axis at every view; an axis whose
     * angle is a multiple of 90° runs its 3 steps with the zero-angle table (all shifts 0),
     * over the range [flo, fhi] of M's result coordinates (gen_assign) */
    int nident;             /* identity steps: 3 per such axis */
    uint8_t ident_uv[9][2]; /* their (u, v) */
    int32_t flo, fhi;
    uint32_t a_zero;
    /* stored block */
    int32_t G;              /* ghost layer width */
    uint32_t E[3];          /* stored block edges: bs + 2G */
    /* PMEM addresses */
    uint32_t a_const, a_luta, a_lutc, a_shear[VIEW_MAX_OPS], a_vox, a_margin, a_scra, a_scrc,
        a_fb;
    /* octree variants (render/gen_octree.c) */
    int oct;                /* 1 for wzo / wto */
    oct_set os;             /* the per-PE octrees */
    bal_plan plan;          /* owners and per-owner order (none or static) */
    uint32_t ncap;          /* node records each PE's list holds */
    uint32_t a_ocon, a_nodes, a_dyn;
    /* resampling from another PE's stored block: registers, or -1 when every read is local */
    int rflag;              /* 1 where the voxels lie in the home PE's block, not this PE's */
    int rhome;              /* the home PE */
    /* precompositing (render/gen_precomp.c): run state registers, -1 when off */
    struct gen_run {
        int valid, dest, addr, s[3], C, A;
    } runr, *run;
    int fast;               /* object axis stepped innermost (precompositing: along the ray) */
    int fast_rev;           /* 1: step that axis downward (its screen image runs toward -z) */
    const gen_sink *sink;   /* the sample stream of the warp stage */
    /* static balancing: every node processed away from its home carries a brick, a copy of
     * its voxels with the ghost layer (edge + 2G per side), so a frame reads them locally */
    uint32_t *boff;         /* [nnodes in list order] byte offset of the node's brick in BRICK */
    uint32_t bmax;          /* BRICK bytes of the most loaded PE */
    uint32_t a_boff, a_brick;
    int vbase, vs0, vs01;   /* registers: voxel source base, row and slice strides; -1: VOX */
};

/* Octree constants block (OCON), octree variants only. */
/* OC_NN: u32, the PE's node count; OC_I0, OC_R0: the list index and record offset the node
 * loop starts at, minus the PE's margin records (right-aligned just before NODES);
 * OC_LEND + 4 L: u32, index one past the PE's last node of level <= L (lists sorted by level) */
/* OC_NF: u32, how many of the PE's margin records fetch their voxels (static balancing) */
enum { OC_NN = 0, OC_I0 = 4, OC_R0 = 8, OC_NF = 12, OC_LEND = 16, OCON_BYTES = 16 };
enum { MF_CORNER = 12, MF_SLOT = 8 * MF_CORNER }; /* fetch table: bytes per corner, per slot */

/* A node record in PMEM: the paper's 11 bytes per node.  The 7 bytes of "code" are the
 * Morton code, the value and the home PE; the 4 bytes of "spatial location and level" are
 * the local corner (x, y, z) inside the home block and the level. */
enum { NR_HOME = 0,   /* u16: PE whose stored block holds the node's voxels (bits 0..15) */
       NR_LEVEL = 2,  /* u8: edge 2^level voxels (bits 0..3); home PE bits 16..19 (4..7) */
       NR_X = 3, NR_Y = 4, NR_Z = 5, /* u8: lowest corner, local to the home block, plus
                                      * NR_BIAS (a margin processor's lies outside it) */
       NR_VALUE = 6,  /* u8: the voxel value every voxel of the node holds */
       NR_CODE = 7,   /* u32: Morton code of the corner in the home block */
       NR_BYTES = 11 };
enum { NR_BIAS = 64 };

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

/* ---- the building blocks (gen_blocks.c): use only the emitter ---- */

uint32_t gen_ilog2(uint32_t v);

/* Add a numeric .meta key. */
void gen_meta_num(mp2_program *p, const char *key, long long v);
/* Write PPATH, the initial memory of pes PEs of bytes each, one chunk of PEs at a time (fill
 * writes PE pe's memory into m, zeroed, bytes long; the whole image is never held), name it
 * in p's .machine and .pmem directives, then write TPATH (the trace); each atomically.
 * 0 or -1. */
typedef void (*gen_fill_fn)(const void *ctx, uint32_t pe, uint8_t *m);
int gen_save(mp2_program *p, uint32_t pes, uint32_t bytes, gen_fill_fn fill, const void *ctx,
             const char *tpath, const char *ppath);

/* ACU loop: gen_loop_begin sets lp->s = 0 and places the top label; the body follows;
 * gen_loop_end increments and branches back while lp->s < n.  The two s registers are
 * allocated by begin and freed by end. */
void gen_loop_begin(emit_t *e, gen_loop *lp, const char *name, int32_t n);
void gen_loop_end(emit_t *e, gen_loop *lp);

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
/* 2.4 in = (s lies in the screen cube); dest, addr = its screen PE and byte offset there. */
void gen_screen_in(gen_ctx *g, emit_t *e, const int s[3], int in, int t);
void gen_screen_dest(gen_ctx *g, emit_t *e, const int s[3], int dest, int addr, int t);
/* 2.4 if s lies in the screen cube, router-store (alpha, color) into its PE's SCREEN. */
void gen_send(gen_ctx *g, emit_t *e, const int s[3], int alpha, int color);
/* 2.1-2.4 for one virtual processor at q[3] (q is consumed as the screen voxel). */
void gen_processor(gen_ctx *g, emit_t *e, const gen_regs *R, int q[3]);
/* 2.0 load the block origin registers (R, allocated here; free with gen_regs_free). */
void gen_regs_load(gen_ctx *g, emit_t *e, gen_regs *R, int zero);
void gen_regs_free(emit_t *e, gen_regs *R);
/* 2.0 the margin processors of the PE (those whose sample can add to a ray, measure()). */
void gen_margin(gen_ctx *g, emit_t *e, const gen_regs *R, int zero);
/* The blocks whose PE's stored block (block + G) holds every voxel the sample of the
 * processor at q reads: lo[a] .. hi[a] along each axis; 0 if there is none. */
int gen_sample_blocks(const gen_ctx *g, const int32_t q[3], uint32_t lo[3], uint32_t hi[3]);
/* The lowest voxel the sample of the processor at q reads (trilinear: the cell c .. c + 1). */
void gen_sample_cell(const gen_ctx *g, const int32_t q[3], int32_t c[3]);
/* Plural block origin of PE number pe (registers o[3] allocated by the caller). */
void gen_block_origin(gen_ctx *g, emit_t *e, int pe, int o[3]);

/* The sample stream of one PE (through g->sink): gen_out replaces gen_send;
 * gen_out_begin / gen_out_end bracket the warp stage. */
void gen_out_begin(gen_ctx *g, emit_t *e);
void gen_out(gen_ctx *g, emit_t *e, const int s[3], int alpha, int color);
void gen_out_end(gen_ctx *g, emit_t *e);
extern const gen_sink gen_sink_send;
/* An octree node as its 11-byte PMEM record. */
void gen_put_record(uint8_t *at, const oct_node *nd);

/* ---- the stages: use only the building blocks and the emitter; gen_frame.c runs them ---- */

/* gen_stages.c: 1.0 PPS, the opacity and intensity tables at LUT on every PE; the baseline
 * warp stage, every voxel of the block, then the margin processors; 3.0 the compositing
 * stage and the frame buffer. */
void gen_pps(gen_ctx *g, emit_t *e);
void gen_warp(gen_ctx *g, emit_t *e);
void gen_composite(gen_ctx *g, emit_t *e);
/* Levels of the compositing scan along the PE rows (lv[0]) and columns (lv[1]). */
void gen_scan_levels(const lay_t *l, uint32_t lv[2]);

/* Octree variants (gen_octree.c). */
void gen_oct_plan(gen_ctx *g);
void gen_oct_place_margins(gen_ctx *g);
void gen_oct_measure(gen_ctx *g);
int gen_oct_layout(gen_ctx *g, emit_t *e);
void gen_oct_fill(const gen_ctx *g, uint32_t pe, uint8_t *m);
void gen_oct_warp(gen_ctx *g, emit_t *e);
void gen_oct_free(gen_ctx *g);

/* The static balancing preprocess as its own trace, PREFIX.balance.{trace,pmem}
 * (gen_balance.c). */
int gen_balance(gen_ctx *g, const char *prefix, gen_report *rep);

/* Precompositing (gen_precomp.c): the sink that composites runs before sending. */
extern const gen_sink gen_sink_precomp;
/* Choose g->fast: the object axis whose screen image runs most nearly along the rays. */
void gen_precomp_axis(gen_ctx *g);

#endif
