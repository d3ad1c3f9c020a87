/* xnet.c — the X-net: an 8-neighbour toroidal mesh of bit-serial links.  A transfer moves one
 * 32-bit word per PE from the PE `dist` steps away in one direction to every active PE.
 *
 * Timing (cycles), w = 32 bits, b = xnet.bits_per_clock:
 *   pipe mode:  cost.xpipe + xnet.setup + ceil(w / b) + xnet.hop * dist
 *               (the word streams through the intermediate switches, one extra clock a hop)
 *   copy mode:  cost.xcopy + dist * (xnet.setup + ceil(w / b))
 *               (stored and forwarded by every PE on the way) */
#include "mp2/net.h"

#include <stdlib.h>
#include <string.h>

#include "mp2/util.h"
#include "net_internal.h"


static const int dir_dx[MP2_NDIRS] = {0, 1, 1, 1, 0, -1, -1, -1};
static const int dir_dy[MP2_NDIRS] = {-1, -1, 0, 1, 1, 1, 0, -1};

mp2_net *net_new(const mp2_machine *m)
{
    mp2_net *n = mp2_calloc(1, sizeof *n);
    uint32_t ports = (m->pes / (m->cluster_x * m->cluster_y));
    n->m = m;
    n->tmp = mp2_calloc(m->pes, sizeof *n->tmp);
    n->tmp2 = mp2_calloc(m->pes, sizeof *n->tmp2);
    n->mark = mp2_calloc(m->pes, sizeof *n->mark);
    n->queue = mp2_calloc(m->pes, sizeof *n->queue);
    n->qhead = mp2_calloc(ports, sizeof *n->qhead);
    n->port_busy = mp2_calloc(ports, sizeof *n->port_busy);
    n->port = mp2_malloc(m->pes * sizeof *n->port);
    for (uint32_t p = 0; p < m->pes; p++) {
        uint32_t x = p % m->nxproc, y = p / m->nxproc;
        n->port[p] = (y / m->cluster_y) * (m->nxproc / m->cluster_x) + x / m->cluster_x;
    }
    n->hsize = 1;
    while (n->hsize < 4 * (uint64_t)m->pes)
        n->hsize <<= 1;
    n->hslot = mp2_calloc(n->hsize, sizeof *n->hslot);
    n->fbuf = mp2_calloc(m->pes, sizeof *n->fbuf);
    n->fhave = mp2_calloc(m->pes, sizeof *n->fhave);
    n->threads = 1;
    return n;
}

void net_set_workers(mp2_net *n, void (*run)(void *ctx, mp2_task_fn *fn, void *arg), void *ctx,
                     unsigned threads)
{
    n->run = run;
    n->run_ctx = ctx;
    n->threads = run && threads > 1 ? threads : 1;
}

void net_free(mp2_net *n)
{
    if (!n)
        return;
    free(n->tmp);
    free(n->tmp2);
    free(n->mark);
    free(n->queue);
    free(n->qhead);
    free(n->port_busy);
    free(n->port);
    free(n->hslot);
    free(n->fbuf);
    free(n->fhave);
    rtr_free_scratch(n);
    free(n);
}

/* (a + d) mod n for a in [0, n), any d. */
static uint32_t wrap(uint32_t a, int64_t d, uint32_t n)
{
    int64_t v = ((int64_t)a + d) % (int64_t)n;
    return (uint32_t)(v < 0 ? v + n : v);
}

uint32_t xnet_neighbor(const mp2_machine *m, uint32_t p, mp2_dir dir, uint32_t d)
{
    uint32_t x = p % m->nxproc, y = p / m->nxproc;
    uint32_t nx = wrap(x, (int64_t)dir_dx[dir] * d, m->nxproc);
    uint32_t ny = wrap(y, (int64_t)dir_dy[dir] * d, m->nyproc);
    return ny * m->nxproc + nx;
}

/* d[i] = s[i] where a[i] is set, for i < len; returns how many are.  Every d[i] is written
 * (its own value where a[i] is clear), so the loop needs no branch and vectorizes; d and s
 * do not share memory. */
static uint32_t move_active(uint32_t *restrict d, const uint32_t *restrict s,
                            const uint8_t *restrict a, uint32_t len)
{
    uint32_t w = 0;
    for (uint32_t i = 0; i < len; i++) {
        const uint32_t on = a[i] != 0, keep = on - 1; /* all ones where a[i] is clear */
        d[i] = (s[i] & ~keep) | (d[i] & keep);
        w += on;
    }
    return w;
}

uint64_t xnet_get(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint8_t *active,
                  mp2_dir dir, uint32_t dist, int copy, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    uint32_t nx = m->nxproc, ny = m->nyproc;
    uint32_t sx = wrap(0, (int64_t)dir_dx[dir] * dist, nx);
    uint32_t words = 0;
    /* the words are read from a snapshot when dst shares memory with src (one register) */
    const uintptr_t ds = (uintptr_t)dst, ss = (uintptr_t)src, len = (uintptr_t)m->pes * 4;
    if (ds < ss + len && ss < ds + len) {
        memcpy(n->tmp, src, (size_t)m->pes * sizeof *src);
        src = n->tmp;
    }
    /* row y's PE x takes the word of PE (x + sx) mod nx of row yy: x < nx - sx from
     * sx + x, the rest from the row's start */
    for (uint32_t y = 0; y < ny; y++) {
        uint32_t yy = wrap(y, (int64_t)dir_dy[dir] * dist, ny);
        const uint32_t *srow = src + (size_t)yy * nx;
        uint32_t *drow = dst + (size_t)y * nx;
        const uint8_t *arow = active + (size_t)y * nx;
        words += move_active(drow, srow + sx, arow, nx - sx);
        words += move_active(drow + (nx - sx), srow, arow + (nx - sx), sx);
    }
    uint64_t cycles = xnet_transfer_cycles(m, dist, copy);
    if (st) {
        st->xnet_cycles += cycles;
        st->xnet_words += words;
    }
    return cycles;
}

