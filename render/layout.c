/* layout.c — slice-and-dice block layout of the cube over the PE grid. */
#include "mp2/layout.h"
#include "mp2/util.h"

#include <string.h>

static uint32_t log2u(uint32_t v)
{
    uint32_t k = 0;
    while ((1u << k) < v) k++;
    return k;
}

int lay_init(lay_t *l, uint32_t n, uint32_t pes)
{
    memset(l, 0, sizeof *l);
    /* a square grid of PEs, 32x32 to 1024x1024: an even power of two */
    if (pes < LAY_MIN_PES || pes > LAY_MAX_PES || (pes & (pes - 1)) || log2u(pes) % 2)
        return mp2_error("--pes %u: must be 1024, 4096, 16384, 65536, 262144 or 1048576 (a "
                         "square grid of 32x32 to 1024x1024 PEs)", pes);
    uint32_t p = log2u(pes), pz = p / 3;
    l->n = n;
    l->pes = pes;
    l->gx = l->gy = 1u << (p / 2);
    l->zx = 1u << ((pz + 1) / 2);
    l->zy = 1u << (pz / 2);
    l->bn[0] = l->gx / l->zx;
    l->bn[1] = l->gy / l->zy;
    l->bn[2] = 1u << pz;
    l->tree_levels = pz;
    for (int a = 0; a < 3; a++) {
        if (n < l->bn[a])
            return mp2_error("a %u³ cube is too small for %u PEs (%u blocks along %c)", n, pes,
                             l->bn[a], "xyz"[a]);
        l->bs[a] = n / l->bn[a];
    }
    l->xnet_max = l->zx / 2 > l->zy / 2 ? l->zx / 2 : l->zy / 2;
    if (l->xnet_max == 0) l->xnet_max = 1;
    return 0;
}

uint32_t lay_pe_of_block(const lay_t *l, uint32_t bx, uint32_t by, uint32_t bz)
{
    uint32_t px = bx * l->zx + bz % l->zx, py = by * l->zy + bz / l->zx;
    return py * l->gx + px;
}

void lay_block_of_pe(const lay_t *l, uint32_t pe, uint32_t b[3])
{
    uint32_t px = pe % l->gx, py = pe / l->gx;
    b[0] = px / l->zx;
    b[1] = py / l->zy;
    b[2] = (py % l->zy) * l->zx + px % l->zx;
}

uint32_t lay_pe_of_voxel(const lay_t *l, const int32_t q[3])
{
    uint32_t b[3];
    for (int a = 0; a < 3; a++) {
        int32_t v = q[a] < 0 ? 0 : q[a] >= (int32_t)l->n ? (int32_t)l->n - 1 : q[a];
        b[a] = (uint32_t)v / l->bs[a];
    }
    return lay_pe_of_block(l, b[0], b[1], b[2]);
}
