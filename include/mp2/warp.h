/* warp.h — native permutation warping, every variant (the reference images).
 * Volume warping stage: each object-space (virtual) processor π computes screen voxel
 * π′ = Mπ by resampling opacity and intensity, separately, at p = T⁻¹π′; screen voxels that
 * no object voxel reaches are computed by margin processors M⁻¹π′ outside the cube (owned by
 * the PE of the nearest block), so every screen voxel gets the contract's value.  Octree
 * variants interpolate once per node, at p = T⁻¹Mπ for the node's point π, and send that
 * value to the partners of all its voxels; empty space sends nothing (partners stay 0).
 * Margin processors hold no voxels and belong to no octree: every variant runs those whose
 * sample reads a voxel of non-zero opacity (the others add nothing to the image).
 * Compositing stage: each PE composites the ray segments of its screen block front to back,
 * optionally first precompositing the runs of a segment that come from one source PE, then
 * the segments of each ray are combined by a binary tree of `over`.  All compositing is in
 * double precision; pixel = round(255·C). */
#ifndef MP2_WARP_H
#define MP2_WARP_H

#include <stdint.h>
#include "mp2/balance.h"
#include "mp2/classify.h"
#include "mp2/layout.h"
#include "mp2/octree.h"
#include "mp2/view.h"

typedef enum warp_alg { WARP_WZ, WARP_WT, WARP_WZO, WARP_WTO } warp_alg;

int warp_alg_parse(const char *s, warp_alg *a);  /* -1 after an error line naming --alg */
const char *warp_alg_name(warp_alg a);
static inline int warp_trilinear(warp_alg a) { return a == WARP_WT || a == WARP_WTO; }
static inline int warp_octree(warp_alg a) { return a == WARP_WZO || a == WARP_WTO; }

/* The screen-space volume after the warp. */
enum { WARP_NO_SRC = 0xffffffffu }; /* PE ids are 0..pes-1, pes <= 2^20 */
typedef struct warp_screen {
    uint32_t n;        /* cube edge */
    float *alpha;      /* N³ resampled opacities, screen layout s[(z*N + y)*N + x], z = depth */
    float *color;      /* N³ resampled intensities */
    uint32_t *src;     /* N³ PE that sent each screen voxel, WARP_NO_SRC if none sent one */
    uint32_t *sent;    /* [pes] screen samples each object PE sent (margin processors included) */
    uint64_t samples;  /* interpolations performed (one per processor, one per octree node) */
    uint64_t delivered;/* screen voxels that received a value */
    uint64_t margin;   /* screen voxels computed by margin processors */
} warp_screen;

/* Reconstruction point p = T⁻¹s of screen voxel s, in f32 (include/mp2/sample.h: the same
 * operations the SIMD program performs). */
void warp_point(const view_t *vw, const int32_t s[3], float p[3]);
/* Resample one point of the classified volume (zero-order or trilinear, f32 in the order of
 * include/mp2/sample.h; corners outside the cube count as 0). */
void warp_sample(const cls_vol *cv, int trilinear, const float p[3], float *a, float *c);
/* Does the sample whose lowest corner is q (smp_tri_base / smp_zoh_index) read a voxel of
 * non-zero opacity (zero-order: the voxel q; trilinear: one of its 8 corners inside the
 * cube)?  A baseline margin processor whose sample reads none is exactly 0 in opacity, adds
 * nothing to a ray and is not run (the octree variants use oct_cell_nonempty instead). */
int warp_cell_opaque(const cls_vol *cv, int trilinear, const int32_t q[3]);

/* Warp: baseline (o == NULL) or octree variant (o with owners set by a balance plan, and the
 * plan's per-owner lists giving the processing order). */
void warp_screen_build(const cls_vol *cv, const view_t *vw, const lay_t *l, warp_alg alg,
                       const oct_set *o, const bal_plan *plan, warp_screen *s);
void warp_screen_free(warp_screen *s);

/* Facts of the compositing stage. */
typedef struct warp_comp {
    uint64_t messages;     /* messages object PEs send to screen PEs: one per screen sample, or
                            * with precompositing one per run of a segment from one source PE */
    uint64_t tree_steps;   /* `over` combinations in the binary trees */
    uint32_t tree_levels;  /* depth of each ray's tree */
} warp_comp;

/* Composite the screen volume into an N×N image (row j = screen y). */
void warp_composite(const lay_t *l, const warp_screen *s, int precomposite, uint8_t *img,
                    warp_comp *f);

/* The whole frame in one pass, ray by ray, without the N³ screen arrays: for every screen
 * voxel s its processor M⁻¹s (an object voxel, or a margin processor outside the cube), its
 * value (the contract's sample at T⁻¹s, or its octree node's), then the ray composited as
 * warp_composite does.  Gives the image, s's counts and per-PE `sent` (s->alpha, color and src
 * stay NULL), f, and (if vf) the facts view_measure gives — the same numbers as
 * warp_screen_build + warp_composite + view_measure. */
void warp_frame(const cls_vol *cv, const view_t *vw, const lay_t *l, warp_alg alg,
                const oct_set *o, const bal_plan *plan, int precomposite, uint8_t *img,
                warp_screen *s, warp_comp *f, view_facts *vf);

/* The cell occupancy trilinear warp_frame reads (bit per interior cell: one of its 8
 * corners has a non-zero opacity): it depends on the classified volume only, not on the view,
 * so a renderer builds it once with the classification; free() it. */
uint64_t *warp_occupancy(const cls_vol *cv);
/* warp_frame with that occupancy given (NULL: warp_frame builds its own); the same numbers. */
void warp_frame_occ(const cls_vol *cv, const view_t *vw, const lay_t *l, warp_alg alg,
                    const oct_set *o, const bal_plan *plan, int precomposite,
                    const uint64_t *occ, uint8_t *img, warp_screen *s, warp_comp *f,
                    view_facts *vf);

/* The definition, directly: for each pixel, sample every screen voxel along the ray and
 * composite front to back, C += (1−A)·α·c, A += (1−A)·α. */
void warp_direct(const cls_vol *cv, const view_t *vw, int trilinear, uint8_t *img);

/* Root-mean-square difference of two images of count pixels. */
double warp_rms(const uint8_t *a, const uint8_t *b, size_t count);

/* round(255·C) clamped to 0..255. */
uint8_t warp_pixel(double c);

#endif
