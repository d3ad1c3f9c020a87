/* octree.c — per-PE linear octrees: threshold, condensation, sort by level. */
#include "mp2/octree.h"
#include "mp2/sample.h"
#include "mp2/util.h"

#include <stdlib.h>
#include <string.h>

enum { EMPTY = 256, MIXED = -1 };

uint32_t oct_morton(uint32_t x, uint32_t y, uint32_t z)
{
    uint32_t c = 0;
    for (uint32_t i = 0; i < 10; i++)
        c |= ((x >> i) & 1u) << (3 * i) | ((y >> i) & 1u) << (3 * i + 1) |
             ((z >> i) & 1u) << (3 * i + 2);
    return c;
}

void oct_unmorton(uint32_t code, uint32_t *x, uint32_t *y, uint32_t *z)
{
    *x = *y = *z = 0;
    for (uint32_t i = 0; i < 10; i++) {
        *x |= ((code >> (3 * i)) & 1u) << i;
        *y |= ((code >> (3 * i + 1)) & 1u) << i;
        *z |= ((code >> (3 * i + 2)) & 1u) << i;
    }
}

void oct_origin(const lay_t *l, const oct_node *nd, int32_t q[3])
{
    uint32_t b[3], x, y, z;
    lay_block_of_pe(l, nd->home, b);
    oct_unmorton(nd->code, &x, &y, &z);
    q[0] = (int32_t)(b[0] * l->bs[0] + x);
    q[1] = (int32_t)(b[1] * l->bs[1] + y);
    q[2] = (int32_t)(b[2] * l->bs[2] + z);
}

void oct_point(const lay_t *l, const oct_node *nd, int32_t q[3])
{
    oct_origin(l, nd, q);
    int32_t h = ((1 << nd->level) - 1) / 2;
    q[0] += h; q[1] += h; q[2] += h;
}

/* Builder state for one PE block. */
typedef struct build {
    const vol_t *vol;
    int threshold;
    uint32_t ox, oy, oz;     /* block origin */
    uint32_t pe;
    oct_node *out;           /* growing node array */
    size_t n, cap;
} build;

static void add_node(build *b, uint32_t x, uint32_t y, uint32_t z, uint32_t level, int value)
{
    if (b->n == b->cap) {
        b->cap = b->cap ? 2 * b->cap : 1024;
        b->out = mp2_realloc(b->out, b->cap * sizeof *b->out);
    }
    b->out[b->n++] = (oct_node){ oct_morton(x, y, z), (uint8_t)level, (uint8_t)value, b->pe,
                                 b->pe };
}

/* Returns the common value of the cube (EMPTY if all empty) or MIXED, having emitted the
 * maximal uniform non-empty sub-cubes of a MIXED cube. */
static int walk(build *b, uint32_t x, uint32_t y, uint32_t z, uint32_t level)
{
    if (level == 0) {
        int v = b->vol->v[vol_index(b->vol->n, b->ox + x, b->oy + y, b->oz + z)];
        return v <= b->threshold ? EMPTY : v;
    }
    uint32_t h = 1u << (level - 1);
    int kid[8], same = 1;
    for (int k = 0; k < 8; k++) {
        kid[k] = walk(b, x + (k & 1 ? h : 0), y + (k & 2 ? h : 0), z + (k & 4 ? h : 0),
                      level - 1);
        if (kid[k] != kid[0]) same = 0;
    }
    if (same && kid[0] != MIXED)
        return kid[0];
    for (int k = 0; k < 8; k++)
        if (kid[k] != MIXED && kid[k] != EMPTY)
            add_node(b, x + (k & 1 ? h : 0), y + (k & 2 ? h : 0), z + (k & 4 ? h : 0), level - 1,
                 kid[k]);
    return MIXED;
}

static int by_level(const void *a, const void *b)
{
    const oct_node *p = a, *q = b;
    if (p->level != q->level) return p->level < q->level ? -1 : 1;
    return p->code < q->code ? -1 : p->code > q->code;
}

void oct_build(const vol_t *vol, const lay_t *l, int threshold, oct_set *o)
{
    memset(o, 0, sizeof *o);
    o->threshold = threshold;
    o->margin_threshold = threshold;
    o->vol = vol;
    o->pes = l->pes;
    o->first = mp2_calloc(l->pes + 1, sizeof *o->first);
    uint32_t s = l->bs[0];
    if (l->bs[1] < s) s = l->bs[1];
    if (l->bs[2] < s) s = l->bs[2];
    uint32_t top = 0;
    while ((1u << (top + 1)) <= s) top++;
    o->max_level = top;
    build b = { vol, threshold, 0, 0, 0, 0, NULL, 0, 0 };
    for (uint32_t pe = 0; pe < l->pes; pe++) {
        uint32_t blk[3];
        lay_block_of_pe(l, pe, blk);
        b.ox = blk[0] * l->bs[0];
        b.oy = blk[1] * l->bs[1];
        b.oz = blk[2] * l->bs[2];
        b.pe = pe;
        size_t start = b.n;
        for (uint32_t z = 0; z < l->bs[2]; z += s)
            for (uint32_t y = 0; y < l->bs[1]; y += s)
                for (uint32_t x = 0; x < l->bs[0]; x += s) {
                    int v = walk(&b, x, y, z, top);
                    if (v != MIXED && v != EMPTY)
                        add_node(&b, x, y, z, top, v);
                }
        if (b.n > start)
            qsort(b.out + start, b.n - start, sizeof *b.out, by_level);
        o->first[pe + 1] = b.n;
    }
    o->node = b.out;
    o->nnodes = b.n;
    for (size_t i = 0; i < o->nnodes; i++) {
        o->per_level[o->node[i].level]++;
        o->voxels += 1ull << (3 * o->node[i].level);
    }
}

void oct_free(oct_set *o)
{
    free(o->node);
    free(o->first);
    memset(o, 0, sizeof *o);
}

void oct_pmem_model(const lay_t *l, uint32_t ghost, oct_pmem *m)
{
    uint32_t blk = l->bs[0] * l->bs[1] * l->bs[2];
    m->ghost = ghost;
    m->voxels = (l->bs[0] + 2 * ghost) * (l->bs[1] + 2 * ghost) * (l->bs[2] + 2 * ghost);
    m->tables = 2 * 256 * 4;
    m->screen = blk * 2 * 4;
    m->base = m->voxels + m->tables + m->screen;
    m->build = m->base + blk * OCT_NODE_BYTES;
}

int oct_reads_nonempty(const oct_set *o, int tri, const float p[3])
{
    int32_t q[3];
    if (tri) {
        float f[3];
        smp_tri_base(p, q, f);
    } else {
        smp_zoh_index(p, q);
    }
    return oct_cell_nonempty(o, tri, q);
}

void oct_margin_opacity(oct_set *o, const float lut_alpha[256])
{
    int v = 0;
    while (v < 256 && !(lut_alpha[v] > 0.0f))
        v++;
    if (v - 1 > o->margin_threshold)
        o->margin_threshold = v - 1;
}

int oct_cell_nonempty(const oct_set *o, int tri, const int32_t q[3])
{
    int32_t n = (int32_t)o->vol->n;
    int32_t k = tri ? 2 : 1;
    for (int32_t dz = 0; dz < k; dz++)
        for (int32_t dy = 0; dy < k; dy++)
            for (int32_t dx = 0; dx < k; dx++) {
                int32_t x = q[0] + dx, y = q[1] + dy, z = q[2] + dz;
                if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n)
                    continue;
                if ((int)o->vol->v[vol_index(o->vol->n, (uint32_t)x, (uint32_t)y, (uint32_t)z)] >
                    o->margin_threshold)
                    return 1;
            }
    return 0;
}
