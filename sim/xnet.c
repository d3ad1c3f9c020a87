/* xnet.c — the X-net: an 8-neighbour toroidal mesh of bit-serial links.  A transfer moves one
 * 32-bit word per PE from the PE `dist` steps away in one direction to every active PE.
 * With host threads (net_set_workers) each moves the words of the PEs it runs in the
 * engine's passes (net_blocks), so their registers stay in its cache.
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

/* The arrays of n, zeros (mp2_zblock_take: counted first, then handed out). */
static void net_layout(mp2_net *n, uint32_t ports)
{
    mp2_zblock *z = &n->zb;
    const uint32_t pes = n->m->pes;
#define TAKE(f, count) (n->f = mp2_zblock_take(z, (count), sizeof *n->f))
    TAKE(tmp, pes);
    TAKE(tmp2, pes);
    TAKE(mark, pes);
    TAKE(queue, pes);
    TAKE(qhead, ports);
    TAKE(port_busy, ports);
    TAKE(port, pes);
    TAKE(fbuf, pes);
    TAKE(fhave, pes);
#undef TAKE
}

mp2_net *net_new(const mp2_machine *m)
{
    mp2_net *n = mp2_calloc(1, sizeof *n);
    uint32_t ports = (m->pes / (m->cluster_x * m->cluster_y));
    n->m = m;
    n->hsize = 1;
    while (n->hsize < 4 * (uint64_t)m->pes)
        n->hsize <<= 1;
    net_layout(n, ports); /* counted */
    mp2_zblock_alloc(&n->zb);
    net_layout(n, ports);
    n->hslot = mp2_calloc(n->hsize, sizeof *n->hslot); /* backed where the stores' set is used */
    for (uint32_t p = 0; p < m->pes; p++) {
        uint32_t x = p % m->nxproc, y = p / m->nxproc;
        n->port[p] = (y / m->cluster_y) * (m->nxproc / m->cluster_x) + x / m->cluster_x;
    }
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
    mp2_zblock_free(&n->zb);
    free(n->hslot);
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

/* A transfer in ranges of PEs (net_job_shift), each range's words moved by one thread. */
typedef struct xnet_job {
    const mp2_machine *m;
    uint32_t *dst;
    const uint32_t *src;
    const uint8_t *active;
    uint32_t sx;               /* row y's PE x takes the word of PE (x + sx) mod nx ... */
    int64_t dy;                /* ... of row y + dy (mod ny) */
    uint32_t R, shift, nb, bend[NET_RANGES_MAX + 1];
    atomic_uint cur[NET_RANGES_MAX];
    uint32_t words[NET_RANGES_MAX]; /* per range: its active PEs */
} xnet_job;

/* The words of PEs [p0, p1), row by row: in row y, x < nx - sx from sx + x, the rest from
 * the row's start.  Returns how many PEs are active. */
static uint32_t xnet_part(const xnet_job *j, uint32_t p0, uint32_t p1)
{
    const uint32_t nx = j->m->nxproc, ny = j->m->nyproc, cut = nx - j->sx;
    uint32_t words = 0;
    for (uint32_t y = p0 / nx; y < ny && (uint64_t)y * nx < p1; y++) {
        const uint32_t *srow = j->src + (size_t)wrap(y, j->dy, ny) * nx;
        uint32_t *drow = j->dst + (size_t)y * nx;
        const uint8_t *arow = j->active + (size_t)y * nx;
        const uint32_t x0 = p0 > y * nx ? p0 - y * nx : 0;
        const uint32_t x1 = (uint64_t)p1 < (uint64_t)(y + 1) * nx ? p1 - y * nx : nx;
        if (x0 < cut) {
            const uint32_t e = x1 < cut ? x1 : cut;
            words += move_active(drow + x0, srow + j->sx + x0, arow + x0, e - x0);
        }
        if (x1 > cut) {
            const uint32_t b = x0 > cut ? x0 : cut;
            words += move_active(drow + b, srow + (b - cut), arow + b, x1 - b);
        }
    }
    return words;
}

static void xnet_task(void *arg, unsigned t, unsigned nt)
{
    xnet_job *j = arg;
    (void)nt;
    const uint32_t pes = j->m->pes;
    for (uint32_t k = 0, r; (r = mp2_claim_range(j->cur, j->bend, j->nb, t, &k)) != UINT32_MAX;)
        j->words[r] = xnet_part(j, net_range_lo(pes, j->shift, r),
                                net_range_lo(pes, j->shift, r + 1));
}

uint64_t xnet_get(mp2_net *n, uint32_t *dst, const uint32_t *src, const uint8_t *active,
                  mp2_dir dir, uint32_t dist, int copy, mp2_netstats *st)
{
    const mp2_machine *m = n->m;
    /* the words are read from a snapshot when dst shares memory with src (one register) */
    const uintptr_t ds = (uintptr_t)dst, ss = (uintptr_t)src, len = (uintptr_t)m->pes * 4;
    if (ds < ss + len && ss < ds + len) {
        memcpy(n->tmp, src, (size_t)m->pes * sizeof *src);
        src = n->tmp;
    }
    xnet_job j = {.m = m, .dst = dst, .src = src, .active = active,
                  .sx = wrap(0, (int64_t)dir_dx[dir] * dist, m->nxproc),
                  .dy = (int64_t)dir_dy[dir] * dist};
    j.shift = net_job_shift(n, &j.R);
    uint32_t words = 0;
    if (n->run && j.R > 1) {
        j.nb = net_blocks(j.R, n->threads, j.bend, j.cur);
        n->run(n->run_ctx, xnet_task, &j);
        for (uint32_t r = 0; r < j.R; r++)
            words += j.words[r];
    } else {
        words = xnet_part(&j, 0, m->pes);
    }
    uint64_t cycles = xnet_transfer_cycles(m, dist, copy);
    if (st) {
        st->xnet_cycles += cycles;
        st->xnet_words += words;
    }
    return cycles;
}

