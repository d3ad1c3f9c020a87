/* layout.h — slice-and-dice virtualization (DESIGN.md §6): the N³ cube is cut into equal
 * 3-D blocks, one per PE, in all three dimensions; the screen volume likewise.  The blocks of
 * one column of z-blocks (the segments of a ray) are laid on a small zx × zy tile of the PE
 * grid so every binary-tree compositing partner lies in the same PE row or column
 * (X-net reachable in one straight-line transfer).
 * PE number = pe_y·gx + pe_x; pe_x = bx·zx + bz mod zx, pe_y = by·zy + bz div zx. */
#ifndef MP2_LAYOUT_H
#define MP2_LAYOUT_H

#include <stdint.h>

typedef struct lay {
    uint32_t n;       /* cube edge */
    uint32_t pes;     /* P = gx·gy (1024, 4096 or 16384) */
    uint32_t gx, gy;  /* PE grid (32×32, 64×64, 128×128) */
    uint32_t bn[3];   /* blocks along x, y, z; bn[0]·bn[1]·bn[2] = P */
    uint32_t bs[3];   /* block edge in voxels along x, y, z: n / bn[a] */
    uint32_t zx, zy;  /* the bn[2] z-blocks of one (bx, by) column tile zx × zy PEs */
    uint32_t tree_levels; /* log2 bn[2]: levels of the compositing tree */
    uint32_t xnet_max;    /* largest X-net distance between two compositing-tree partners */
} lay_t;

/* PE counts the layout takes: the even powers of two from 32x32 to 1024x1024 PEs. */
enum { LAY_MIN_PES = 1024, LAY_MAX_PES = 1 << 20 };
/* Set up the layout; fails (one line) if P is not 1024, 4096, 16384, 65536, 262144 or
 * 1048576, or the cube is too small. */
int lay_init(lay_t *l, uint32_t n, uint32_t pes);

/* PE holding block (bx, by, bz). */
uint32_t lay_pe_of_block(const lay_t *l, uint32_t bx, uint32_t by, uint32_t bz);
/* Block coordinates of a PE. */
void lay_block_of_pe(const lay_t *l, uint32_t pe, uint32_t b[3]);
/* PE holding voxel q; coordinates outside the cube are clamped to it first, so a margin
 * processor belongs to the PE of the nearest block. */
uint32_t lay_pe_of_voxel(const lay_t *l, const int32_t q[3]);
/* PE grid position of a PE. */
static inline void lay_pe_xy(const lay_t *l, uint32_t pe, uint32_t *x, uint32_t *y)
{
    *x = pe % l->gx;
    *y = pe / l->gx;
}

#endif
