/* octree.h — per-PE linear octrees (the paper's §3).  Each PE's object block is encoded as a
 * list of nodes, each a cube of 2^level voxels on a side that all hold one voxel value.
 * Voxels ≤ threshold are empty and not stored; a node whose 8 octants are equal, non-empty
 * nodes is condensed into one node of the next level; each PE's list is sorted by level (then
 * Morton code), as the paper sorts it so that similar nodes are processed in step. */
#ifndef MP2_OCTREE_H
#define MP2_OCTREE_H

#include <stddef.h>
#include <stdint.h>
#include "mp2/layout.h"
#include "mp2/volume.h"

/* Bytes per node in PMEM as the paper stores it: 7 for the octant code, 4 for the spatial
 * location and level. */
enum { OCT_NODE_BYTES = 11, OCT_MAX_LEVELS = 10, OCT_PMEM_BYTES = 65536 };

typedef struct oct_node {
    uint32_t code;   /* Morton code of the node's lowest corner inside its home block: bit 3i
                      * is bit i of local x, 3i+1 of local y, 3i+2 of local z */
    uint8_t level;   /* edge 2^level voxels (0 = a single voxel) */
    uint8_t value;   /* the voxel value every voxel of the node holds */
    uint32_t home;   /* PE whose block holds the node's voxels (and their original data) */
    uint32_t owner;  /* PE that interpolates the node: home, or another after balancing */
} oct_node;

typedef struct oct_set {
    int threshold;          /* voxels with value ≤ threshold are empty (-1: none are) */
    int margin_threshold;   /* a margin sample runs only if it reads a voxel above this:
                             * threshold, or higher where oct_margin_opacity says so */
    uint32_t pes;           /* PE count of the layout */
    size_t nnodes;          /* nodes over all PEs */
    oct_node *node;         /* grouped by home PE; each group sorted by (level, code) */
    size_t *first;          /* [pes + 1]: node[first[pe] .. first[pe+1]) have home pe */
    uint64_t per_level[OCT_MAX_LEVELS]; /* node count per level, all PEs */
    uint64_t voxels;        /* voxels covered by the nodes (non-empty voxels) */
    uint32_t max_level;     /* highest level a node may have: log2 of the smallest block edge */
    const vol_t *vol;       /* the volume the octrees were built from (not owned) */
} oct_set;

/* Does the sample at p read a voxel above o->margin_threshold (zero-order: the voxel at
 * floor(p + 0.5); trilinear: any of the 8 corners inside the cube)?  A margin processor of
 * an octree variant whose sample reads no such voxel sends nothing and its screen voxel
 * stays 0: it reads only empty voxels (as an empty node's partners), or only voxels of zero
 * opacity, whose sample adds exactly nothing to a ray. */
int oct_reads_nonempty(const oct_set *o, int tri, const float p[3]);
/* The same for the sample's lowest corner q (zero-order: its voxel), as smp_tri_base /
 * smp_zoh_index give it. */
int oct_cell_nonempty(const oct_set *o, int tri, const int32_t q[3]);

/* Raise o->margin_threshold to below the lowest voxel value of non-zero opacity (lut_alpha:
 * the classification's opacity per value): a margin sample all of whose voxels have zero
 * opacity is exactly 0 in opacity and adds nothing to the image, so the octree variants,
 * whose Fig. 6 loop sends only from the nodes' voxels, skip it. */
void oct_margin_opacity(oct_set *o, const float lut_alpha[256]);

/* Build the octrees of every PE block of vol under layout l. */
void oct_build(const vol_t *vol, const lay_t *l, int threshold, oct_set *o);
void oct_free(oct_set *o);

/* Count of nodes whose home is pe. */
static inline uint32_t oct_count(const oct_set *o, uint32_t pe)
{
    return (uint32_t)(o->first[pe + 1] - o->first[pe]);
}

/* Morton interleave of local coordinates (each < 1024) and its inverse. */
uint32_t oct_morton(uint32_t x, uint32_t y, uint32_t z);
void oct_unmorton(uint32_t code, uint32_t *x, uint32_t *y, uint32_t *z);

/* Global coordinates of the lowest corner of a node. */
void oct_origin(const lay_t *l, const oct_node *nd, int32_t q[3]);
/* The lattice point that represents a node (the processor π of the paper's Fig. 6): the voxel
 * nearest the node's centre on the low side, lowest corner + (2^level − 1)/2 per axis. */
void oct_point(const lay_t *l, const oct_node *nd, int32_t q[3]);

/* PMEM a PE needs (bytes), by this accounting model of what one PE stores:
 *   voxels  the block's 8-bit voxels with a ghost layer of g on every side
 *   tables  the transfer-function tables (256 opacities + 256 intensities, f32)
 *   screen  the block of the screen volume, opacity and intensity as f32
 *   nodes   OCT_NODE_BYTES per octree node.  While the tree is built every voxel of the block
 *           is a node (condensation starts from the full list), so octree variants need a
 *           list of block-size capacity; after condensation and balancing the render-time list
 *           is the PE's node count. */
typedef struct oct_pmem {
    uint32_t ghost;       /* ghost-layer width g used */
    uint32_t voxels;      /* bytes of voxels with ghost */
    uint32_t tables;      /* bytes of classification tables */
    uint32_t screen;      /* bytes of screen block */
    uint32_t base;        /* voxels + tables + screen: what wz and wt need */
    uint32_t build;       /* base + block voxels × OCT_NODE_BYTES: octree build peak */
} oct_pmem;
void oct_pmem_model(const lay_t *l, uint32_t ghost, oct_pmem *m);

#endif
