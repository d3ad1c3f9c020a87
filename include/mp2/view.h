/* view.h — the view transform T and the permutation M (DESIGN.md §6).
 * T: π′ = c + R(π − c), R = Rz·Ry·Rx, c = ((N−1)/2)(1,1,1).  A screen voxel π′ samples the
 * object at p = T⁻¹π′ = c + Rᵀ(π′ − c).
 * M: a one-to-one map of Z³ onto itself approximating T, built per axis rotation from an exact
 * quarter-turn (k·90°) and three rounded Paeth shears for the residual angle r, |r| ≤ 45°:
 * u += round(−tan(r/2)·(v−c)), v += round(sin r·(u−c)), u += round(−tan(r/2)·(v−c)).
 * Each step is a bijection of the lattice, so M is too, and M⁻¹ undoes the steps in reverse.
 * M decides which (virtual) processor computes a screen voxel, never its value. */
#ifndef MP2_VIEW_H
#define MP2_VIEW_H

#include <stdint.h>

enum { VIEW_MAX_OPS = 18 }; /* per axis: up to 3 quarter-turns and 3 shears */

/* One step of M, acting on integer lattice coordinates q[3]. */
typedef struct view_op {
    uint8_t kind;    /* VIEW_QUARTER: (q[u], q[v]) ← (N−1−q[v], q[u]);  VIEW_SHEAR: q[u] +=
                      * round(coef·(q[v] − c)) */
    uint8_t u, v;    /* the coordinate changed and the one it depends on (0 = x, 1 = y, 2 = z) */
    double coef;     /* shear coefficient (VIEW_SHEAR only) */
    int32_t *tab;    /* shift for q[v] = k − tab_lo, k < tab_len (VIEW_SHEAR only) */
} view_op;
enum { VIEW_QUARTER = 0, VIEW_SHEAR = 1 };

typedef struct view {
    uint32_t n;             /* cube edge N */
    double c;               /* centre coordinate (N−1)/2 */
    double angle[3];        /* rx, ry, rz in degrees */
    double r[3][3];         /* R = Rz·Ry·Rx, row-major: π′ − c = R (π − c) */
    int nops;               /* steps of M, applied in order ops[0], ops[1], ... */
    view_op ops[VIEW_MAX_OPS];
    int32_t tab_lo;         /* shear tables start at coordinate −tab_lo */
    int32_t tab_len;        /* entries per shear table */
} view_t;

/* Measured facts of M against T over the cube (view_measure). */
typedef struct view_facts {
    double ghost;           /* max |T⁻¹Mπ − π| (Euclidean) over every processor that computes a
                             * screen voxel of the cube: object voxels and margin processors */
    double ghost_inf;       /* the same, largest single-axis component */
    uint32_t ghost_width;   /* layers of neighbours a PE needs around its block for trilinear
                             * reconstruction: ceil(ghost_inf) + 1 (0 when M equals T exactly) */
    uint64_t margin;        /* screen voxels whose processor M⁻¹π′ lies outside the cube */
    uint64_t sent_outside;  /* object voxels whose partner Mπ lies outside the screen cube */
    uint32_t margin_depth;  /* largest distance (per axis) of a margin processor from the cube */
} view_facts;

/* Build T and M for angles (degrees) on an N³ cube; view_free releases the shear tables. */
void view_init(view_t *vw, uint32_t n, double rx, double ry, double rz);
void view_free(view_t *vw);
/* Parse "rx,ry,rz"; returns -1 after an error line naming --view. */
int view_parse(const char *s, double ang[3]);

/* Screen partner of object voxel q: out = M q (any lattice point, inside the cube or not). */
void view_m(const view_t *vw, const int32_t q[3], int32_t out[3]);
/* The processor of screen voxel s: out = M⁻¹ s. */
void view_minv(const view_t *vw, const int32_t s[3], int32_t out[3]);
/* Steps last, last−1, ..., first of M⁻¹ (view_minv undoes ops[nops−1] down to ops[0]) applied
 * to p in place: M⁻¹ in pieces, each piece the same operations view_minv performs. */
void view_minv_steps(const view_t *vw, int first, int last, int32_t p[3]);
/* M⁻¹ of count points at once, in place: p[0][k], p[1][k], p[2][k] are the x, y, z of point k
 * (the same values as view_minv); the three pointers may be permuted on return (a quarter turn
 * swaps two coordinate arrays), so read the results through p[0..2] afterwards. */
void view_minv_many(const view_t *vw, int32_t *p[3], uint32_t count);
/* Reconstruction point of screen voxel s: p = c + Rᵀ(s − c). */
void view_tinv(const view_t *vw, const int32_t s[3], double p[3]);

/* Measure ghost width and margin over the whole N³ screen cube. */
void view_measure(const view_t *vw, view_facts *f);

/* 1 if q lies inside the N³ cube. */
static inline int view_inside(uint32_t n, const int32_t q[3])
{
    return q[0] >= 0 && q[1] >= 0 && q[2] >= 0 && q[0] < (int32_t)n && q[1] < (int32_t)n &&
           q[2] < (int32_t)n;
}

#endif
