/* gen.h — the SIMD program generators: from a volume, a transfer function, a view and a
 * layout, write the trace (NAME.trace) and the initial PE memory (NAME.pmem) an MP-2 would
 * run to render one frame with permutation warping (the paper's Fig. 4), in any variant.
 * The program's stages are marked with regions: pps (the classification tables), warp
 * (processor assignment, reconstruction point, resampling, router send), composite (per-PE
 * ray segments, then a segmented scan of `over` along each ray over the X-net) and, for the
 * octree variants with balancing, balance. */
#ifndef MP2_GEN_H
#define MP2_GEN_H

#include <stdint.h>

#include "mp2/classify.h"
#include "mp2/layout.h"
#include "mp2/view.h"
#include "mp2/volume.h"
#include "mp2/warp.h"

typedef struct gen_opts {
    warp_alg alg;          /* wz, wt, wzo, wto */
    int threshold;         /* octree variants: voxels <= threshold are empty */
    int lb;                /* 0 none, 1 static, 2 dynamic */
    int precomposite;      /* composite runs of samples bound for one screen PE first */
    uint32_t pmem_bytes;   /* PE memory of the target machine (65536 on the MP-2) */
    uint32_t dyn_take;     /* dynamic balancing: nodes an idle PE takes */
    int node_loop;         /* octree without dynamic balancing: GEN_LOOP_LIST, the paper's
                            * Fig. 6 (one loop over the list, a plural voxel loop per node), or
                            * GEN_LOOP_LEVEL (one loop per level, ACU voxel loops) */
} gen_opts;

enum { GEN_LOOP_LIST = 0, GEN_LOOP_LEVEL = 1 };

/* What the generator measured while writing the program. */
typedef struct gen_report {
    uint32_t pmem_used;    /* bytes of PE memory per PE the layout uses */
    uint32_t ghost;        /* voxels stored around each block (all sides) */
    uint32_t margin_max;   /* most margin processors on one PE */
    uint64_t margin_total; /* margin processors over all PEs */
    uint64_t insns;        /* static instructions */
    uint32_t nodes_max;    /* octree variants: most node records one PE starts the frame with */
    uint64_t nodes;        /* octree variants: node records over all PEs */
    int balance_trace;     /* 1 if PREFIX.balance.trace / .pmem were written (--lb static) */
    uint64_t balance_insns;/* static instructions of the balance trace */
    uint32_t balance_pmem; /* bytes per PE of the balance trace */
    uint32_t balance_iterations; /* iterations of the host plan (the trace performs the same) */
} gen_report;

/* Write PREFIX.trace and PREFIX.pmem (and, for octree variants with static balancing, the
 * balancing preprocess as PREFIX.balance.trace and PREFIX.balance.pmem: the frame trace
 * starts from the distribution that preprocess leaves).  Returns 0, or -1 after one error line (for instance,
 * the variant needs more PE memory than the machine has). */
int gen_frame(const vol_t *vol, const cls_tf *tf, const view_t *vw, const lay_t *l,
              const gen_opts *o, const char *prefix, gen_report *rep);

#endif
