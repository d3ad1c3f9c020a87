/* balance.h — load balancing of octree nodes over the PE grid (the paper's §3 and §5).
 * Static: a preprocess that moves nodes between X-net neighbours until loads are even
 * (the paper: find the maximum and minimum, compute the target load, send nodes to neighbours,
 * iterate).  Two phases.  (1) Dimension exchange on the toroidal grid: iteration i pairs each
 * PE with one neighbour (x axis on even i, y axis on odd i, alternating which of the two
 * pairings) and the more loaded of a pair sends ⌊difference/2⌋ nodes, from the end of its
 * list, which starts in descending level (so a PE sends its smallest nodes, the least volume
 * data); it stops when max − min ≤ 1 or four iterations in a row move nothing
 * (what is left is a staircase of neighbour differences of 1).  (2) Exact balancing along a
 * boustrophedon path through the grid (consecutive PEs are X-net neighbours): the flow across
 * each edge is prefix load − prefix target, and every iteration each PE passes the nodes it
 * holds one hop toward where they are needed, so afterwards max − min ≤ 1.  Nodes keep their
 * home PE (where their voxels are); the trace generator moves the data with them.
 * Dynamic: a plan of run-time transfers — in each round every PE with nodes left processes
 * one; a PE with none takes up to `take` nodes from its most-loaded of 8 X-net neighbours
 * (fewer — half of what that neighbour has — when the neighbour has no more than `take`). */
#ifndef MP2_BALANCE_H
#define MP2_BALANCE_H

#include <stddef.h>
#include <stdint.h>
#include "mp2/layout.h"
#include "mp2/octree.h"

enum { BAL_HIST = 16, BAL_MAX_ITER = 200000 };

typedef struct bal_stats {
    uint32_t max, min;       /* largest and smallest per-PE node count */
    double mean;             /* mean per-PE node count */
    uint32_t hist[BAL_HIST]; /* PEs per bucket of node count, bucket width hist_width */
    uint32_t hist_width;     /* bucket width: ceil((max + 1) / BAL_HIST), at least 1 */
} bal_stats;

typedef struct bal_plan {
    uint32_t pes;            /* PE count */
    uint32_t *before;        /* [pes] nodes per PE before balancing (home PE) */
    uint32_t *after;         /* [pes] nodes per PE after balancing (owner PE) */
    uint32_t *first;         /* [pes + 1] node list of owner pe: list[first[pe] .. first[pe+1]) */
    uint32_t *list;          /* [nnodes] indices into oct_set.node, each owner's in its order */
    uint32_t iterations;     /* static: iterations run, both phases (0 for none) */
    uint32_t iterations_exchange; /* static: iterations of the first (dimension-exchange) phase */
    uint64_t moved;          /* static: node transfers between neighbours (one per hop) */
    bal_stats sb, sa;        /* statistics before and after */
} bal_plan;

/* No balancing: owner = home. */
void bal_none(oct_set *o, const lay_t *l, bal_plan *p);
/* Static balancing; writes each node's owner. */
void bal_static(oct_set *o, const lay_t *l, bal_plan *p);
void bal_free(bal_plan *p);

void bal_stats_of(const uint32_t *load, uint32_t pes, bal_stats *s);

/* Iterations of the balancing Sect. 3 of the paper describes ("We simply find PEs with
 * maximum and minimum loads. We calculate a target load per PE, and balance processor's
 * work"), counted on the host for comparison with its 10,000-16,000 (16K) and 2,800-3,600
 * (4K): each iteration pairs a most loaded PE with a least loaded one and moves half their
 * difference, until max - min <= 1.  Which PEs of equal load pair changes no count. */
uint64_t bal_maxmin_iterations(const uint32_t *load, uint32_t pes);

/* One run-time transfer of the dynamic scheme. */
typedef struct bal_xfer {
    uint32_t round;          /* round in which it happens (before that round's processing) */
    uint32_t from, to;       /* donor and taker PE (X-net neighbours) */
    uint32_t count;          /* nodes moved, taken from the end of the donor's remaining list */
} bal_xfer;

typedef struct bal_dyn {
    uint32_t take;           /* N: nodes an idle PE asks for */
    uint32_t rounds;         /* rounds until every node is processed */
    uint32_t rounds_none;    /* rounds without balancing: the largest initial load */
    size_t nxfer;            /* transfers in the plan */
    bal_xfer *xfer;          /* the transfers, in round order, takers in PE order */
    uint64_t moved;          /* nodes moved in total */
} bal_dyn;

/* Plan dynamic balancing for the per-PE loads. */
void bal_dynamic(const uint32_t *load, const lay_t *l, uint32_t take, bal_dyn *d);
void bal_dyn_free(bal_dyn *d);

/* Per-PE load heatmap as an 8-bit PNG: grid gx × gy, each PE a scale × scale square,
 * grey = 255·load/vmax (clamped). */
int bal_heatmap_png(const char *path, const uint32_t *load, const lay_t *l, uint32_t vmax,
                    uint32_t scale);

#endif
