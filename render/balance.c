/* balance.c — static (preprocess) and dynamic (run-time plan) octree load balancing. */
#include "mp2/balance.h"
#include "mp2/util.h"

#include <stdlib.h>
#include <string.h>

void bal_stats_of(const uint32_t *load, uint32_t pes, bal_stats *s)
{
    memset(s, 0, sizeof *s);
    s->min = UINT32_MAX;
    uint64_t sum = 0;
    for (uint32_t i = 0; i < pes; i++) {
        if (load[i] > s->max) s->max = load[i];
        if (load[i] < s->min) s->min = load[i];
        sum += load[i];
    }
    s->mean = pes ? (double)sum / pes : 0;
    s->hist_width = (s->max + BAL_HIST) / BAL_HIST;
    if (s->hist_width == 0) s->hist_width = 1;
    for (uint32_t i = 0; i < pes; i++) {
        uint32_t b = load[i] / s->hist_width;
        s->hist[b < BAL_HIST ? b : BAL_HIST - 1]++;
    }
}

/* Per-PE lists of node indices. */
typedef struct lists {
    uint32_t **idx;
    uint32_t *len, *cap;
} lists;

static void reserve(lists *ls, uint32_t pe, uint32_t more)
{
    uint32_t need = ls->len[pe] + more;
    if (need <= ls->cap[pe]) return;
    uint32_t cap = ls->cap[pe] ? ls->cap[pe] : 16;
    while (cap < need) cap *= 2;
    ls->cap[pe] = cap;
    ls->idx[pe] = mp2_realloc(ls->idx[pe], cap * sizeof(uint32_t));
}

/* Append k indices to pe's list (v may not lie in pe's own list). */
static void append(lists *ls, uint32_t pe, const uint32_t *v, uint32_t k)
{
    reserve(ls, pe, k);
    memcpy(ls->idx[pe] + ls->len[pe], v, k * sizeof *v);
    ls->len[pe] += k;
}

/* Move the last k indices of from's list to the end of to's list, in their order. */
static void move_tail(lists *ls, uint32_t from, uint32_t to, uint32_t k)
{
    ls->len[from] -= k;
    append(ls, to, ls->idx[from] + ls->len[from], k);
}

/* desc: each list from its last node to its first (the build sorts a PE's nodes by level,
 * ascending), so the tail a PE sends holds its smallest nodes. */
static void start(oct_set *o, const lay_t *l, bal_plan *p, lists *ls, int desc)
{
    memset(p, 0, sizeof *p);
    p->pes = l->pes;
    p->before = mp2_calloc(l->pes, sizeof(uint32_t));
    p->after = mp2_calloc(l->pes, sizeof(uint32_t));
    ls->idx = mp2_calloc(l->pes, sizeof *ls->idx);
    ls->len = mp2_calloc(l->pes, sizeof *ls->len);
    ls->cap = mp2_calloc(l->pes, sizeof *ls->cap);
    for (uint32_t pe = 0; pe < l->pes; pe++) {
        p->before[pe] = oct_count(o, pe);
        reserve(ls, pe, p->before[pe]);
        for (size_t i = o->first[pe]; i < o->first[pe + 1]; i++)
            ls->idx[pe][ls->len[pe]++] =
                (uint32_t)(desc ? o->first[pe + 1] - 1 - (i - o->first[pe]) : i);
    }
    bal_stats_of(p->before, l->pes, &p->sb);
}

static void finish(oct_set *o, bal_plan *p, lists *ls)
{
    p->first = mp2_calloc(p->pes + 1, sizeof(uint32_t));
    p->list = mp2_malloc((o->nnodes ? o->nnodes : 1) * sizeof(uint32_t));
    uint32_t k = 0;
    for (uint32_t pe = 0; pe < p->pes; pe++) {
        p->after[pe] = ls->len[pe];
        for (uint32_t i = 0; i < ls->len[pe]; i++) {
            p->list[k++] = ls->idx[pe][i];
            o->node[ls->idx[pe][i]].owner = pe;
        }
        p->first[pe + 1] = k;
        free(ls->idx[pe]);
    }
    free(ls->idx);
    free(ls->len);
    free(ls->cap);
    bal_stats_of(p->after, p->pes, &p->sa);
}

void bal_none(oct_set *o, const lay_t *l, bal_plan *p)
{
    lists ls;
    start(o, l, p, &ls, 0);
    finish(o, p, &ls);
}

/* Neighbour of pe in direction d (0 E, 1 S, 2 W, 3 N) on the torus. */
static uint32_t nbr(const lay_t *l, uint32_t pe, int d)
{
    uint32_t x = pe % l->gx, y = pe / l->gx;
    if (d == 0) x = (x + 1) % l->gx;
    else if (d == 1) y = (y + 1) % l->gy;
    else if (d == 2) x = (x + l->gx - 1) % l->gx;
    else y = (y + l->gy - 1) % l->gy;
    return y * l->gx + x;
}

/* PE at position i of the boustrophedon order: rows top to bottom, even rows west to east,
 * odd rows east to west, so consecutive PEs are X-net neighbours. */
static uint32_t snake_pe(const lay_t *l, uint32_t i)
{
    uint32_t y = i / l->gx, x = i % l->gx;
    return y * l->gx + (y % 2 ? l->gx - 1 - x : x);
}

/* Nodes position r of the snake sends in this iteration: backward (to r−1) and forward. */
static inline uint32_t out_back(const int64_t *amt, uint32_t r)
{
    return r > 0 && amt[r - 1] < 0 ? (uint32_t)-amt[r - 1] : 0;
}
static inline uint32_t out_fwd(const int64_t *amt, uint32_t pes, uint32_t r)
{
    return r + 1 < pes && amt[r] > 0 ? (uint32_t)amt[r] : 0;
}

/* Rewrite the list of snake position r: what it keeps of its l0[r] nodes, then the forward
 * nodes of r−1, then the backward nodes of r+1 (read from their lists as they were). */
static void deliver(lists *ls, const uint32_t *order, const uint32_t *l0, const int64_t *amt,
                    uint32_t pes, uint32_t r)
{
    uint32_t pe = order[r];
    ls->len[pe] = l0[r] - out_back(amt, r) - out_fwd(amt, pes, r);
    if (r > 0 && amt[r - 1] > 0) {
        uint32_t s = r - 1, end = l0[s] - out_back(amt, s);
        append(ls, pe, ls->idx[order[s]] + end - (uint32_t)amt[r - 1], (uint32_t)amt[r - 1]);
    }
    if (r + 1 < pes && amt[r] < 0) {
        uint32_t s = r + 1;
        append(ls, pe, ls->idx[order[s]] + l0[s] - (uint32_t)-amt[r], (uint32_t)-amt[r]);
    }
}

/* Second phase: exact balancing along the snake.  The flow across edge i (position i to
 * i+1) is prefix load − prefix target; each iteration every PE passes what it holds (nodes it
 * had at the start of the iteration) across its edges toward what they still need, so nodes
 * move one hop per iteration. */
static void snake(const lay_t *l, bal_plan *p, lists *ls)
{
    uint32_t pes = l->pes;
    uint64_t total = 0;
    for (uint32_t i = 0; i < pes; i++) total += ls->len[i];
    int64_t *need = mp2_calloc(pes, sizeof *need), *amt = mp2_calloc(pes, sizeof *amt);
    uint32_t *order = mp2_malloc(pes * sizeof *order);
    for (uint32_t i = 0; i < pes; i++) order[i] = snake_pe(l, i);
    int64_t pl = 0, pt = 0;
    int left = 0;
    for (uint32_t i = 0; i + 1 < pes; i++) {
        pl += ls->len[order[i]];
        pt = (int64_t)((i + 1) * total / pes);
        need[i] = pl - pt;
        if (need[i]) left = 1;
    }
    uint32_t *l0 = mp2_malloc(pes * sizeof *l0);
    while (left && p->iterations < BAL_MAX_ITER) {
        left = 0;
        /* amounts: each sender first serves its backward edge, then its forward edge */
        for (uint32_t i = 0; i < pes; i++) {
            uint32_t pe = order[i];
            int64_t avail = ls->len[pe];
            if (i > 0 && need[i - 1] < 0) {
                int64_t k = -need[i - 1] < avail ? -need[i - 1] : avail;
                amt[i - 1] = -k;
                avail -= k;
            }
            if (i + 1 < pes && need[i] > 0) amt[i] = need[i] < avail ? need[i] : avail;
            else if (i + 1 < pes && need[i] >= 0) amt[i] = 0;
        }
        /* every sender's nodes leave from the end of what it held at the start of the
         * iteration: [kept | forward | backward]; each receiver's list becomes kept ++ from
         * i−1 ++ from i+1.  Written in place, one copy per node: a list is rewritten only
         * after its receivers have read from it (first, descending, the positions that send
         * nothing backward, whose only receiver i+1 sends nothing backward either; then,
         * ascending, the rest) */
        for (uint32_t i = 0; i < pes; i++) l0[i] = ls->len[order[i]];
        for (uint32_t r = pes; r-- > 0;)
            if (!(r > 0 && amt[r - 1] < 0)) deliver(ls, order, l0, amt, pes, r);
        for (uint32_t r = 1; r < pes; r++)
            if (amt[r - 1] < 0) deliver(ls, order, l0, amt, pes, r);
        for (uint32_t i = 0; i + 1 < pes; i++) {
            if (!amt[i]) continue;
            p->moved += (uint64_t)(amt[i] > 0 ? amt[i] : -amt[i]);
            need[i] -= amt[i];
            amt[i] = 0;
        }
        for (uint32_t i = 0; i + 1 < pes; i++) if (need[i]) left = 1;
        p->iterations++;
    }
    free(need);
    free(amt);
    free(l0);
    free(order);
}

void bal_static(oct_set *o, const lay_t *l, bal_plan *p)
{
    lists ls;
    /* A PE sends from the end of its list: the smallest nodes, whose bricks carry the least
     * volume data ("exchanging nodes and volume data among neighbors", Sect. 3), and whose
     * voxel loops are shortest, so no PE collects many large nodes. */
    start(o, l, p, &ls, 1);
    uint32_t pes = l->pes, idle = 0;
    int32_t *send = mp2_calloc(pes, sizeof *send); /* >0: pe → partner, <0: partner → pe */
    while (p->iterations < BAL_MAX_ITER) {
        uint32_t mx = 0, mn = UINT32_MAX;
        for (uint32_t i = 0; i < pes; i++) {
            if (ls.len[i] > mx) mx = ls.len[i];
            if (ls.len[i] < mn) mn = ls.len[i];
        }
            if (mx - mn <= 1 || idle >= 4)
            break;
        /* Iteration i pairs PEs along the x axis (i even) or the y axis (i odd); PEs whose
         * coordinate has parity (i / 2) mod 2 take their +1 neighbour, so every PE has
         * exactly one partner and four iterations visit all four X-net directions. */
        int d = (p->iterations % 2) ? 1 : 0;
        uint32_t phase = (p->iterations / 2) % 2;
        uint64_t moved = 0;
        memset(send, 0, pes * sizeof *send);
        /* the pairs in PE order (row by row); partner q = nbr(l, pe, d) */
        uint32_t gx = l->gx, gy = l->gy;
        for (uint32_t y = 0; y < gy; y++) {
            if (d == 1 && y % 2 != phase) continue;
            uint32_t qy = d == 1 ? (y + 1 == gy ? 0 : y + 1) : y;
            for (uint32_t x = d == 0 ? phase : 0; x < gx; x += d == 0 ? 2 : 1) {
                uint32_t pe = y * gx + x, q = qy * gx + (d == 0 ? (x + 1 == gx ? 0 : x + 1) : x);
                uint32_t a = ls.len[pe], b = ls.len[q];
                if (a >= b + 2) send[pe] = (int32_t)((a - b) / 2);
                else if (b >= a + 2) send[pe] = -(int32_t)((b - a) / 2);
            }
        }
        for (uint32_t pe = 0; pe < pes; pe++) {
            if (!send[pe]) continue;
            uint32_t q = nbr(l, pe, d), from = send[pe] > 0 ? pe : q, to = send[pe] > 0 ? q : pe;
            uint32_t k = (uint32_t)(send[pe] > 0 ? send[pe] : -send[pe]);
            move_tail(&ls, from, to, k);
            moved += k;
        }
        p->moved += moved;
        idle = moved ? 0 : idle + 1;
        p->iterations++;
    }
    free(send);
    p->iterations_exchange = p->iterations;
    snake(l, p, &ls);
    finish(o, p, &ls);
}

uint64_t bal_maxmin_iterations(const uint32_t *load, uint32_t pes)
{
    uint32_t hi = 0, lo = UINT32_MAX;
    for (uint32_t i = 0; i < pes; i++) {
        if (load[i] > hi) hi = load[i];
        if (load[i] < lo) lo = load[i];
    }
    if (pes == 0 || hi - lo <= 1) return 0;
    /* PEs per load value: the pair's loads are all the iteration needs */
    uint64_t *cnt = mp2_calloc((size_t)hi + 1, sizeof *cnt), n = 0;
    for (uint32_t i = 0; i < pes; i++) cnt[load[i]]++;
    for (;;) {
        while (cnt[hi] == 0) hi--;
        while (cnt[lo] == 0) lo++;
        if (hi - lo <= 1) break;
        uint32_t k = (hi - lo) / 2;
        cnt[hi]--, cnt[lo]--;
        cnt[hi - k]++, cnt[lo + k]++;
        n++;
    }
    free(cnt);
    return n;
}

void bal_free(bal_plan *p)
{
    free(p->before);
    free(p->after);
    free(p->first);
    free(p->list);
    memset(p, 0, sizeof *p);
}

void bal_dynamic(const uint32_t *load, const lay_t *l, uint32_t take, bal_dyn *d)
{
    memset(d, 0, sizeof *d);
    d->take = take ? take : 1;
    uint32_t pes = l->pes, *rem = mp2_malloc(pes * sizeof *rem);
    uint64_t left = 0;
    for (uint32_t i = 0; i < pes; i++) {
        rem[i] = load[i];
        left += load[i];
        if (load[i] > d->rounds_none) d->rounds_none = load[i];
    }
    size_t cap = 0;
    static const int dx[8] = { 0, 1, 1, 1, 0, -1, -1, -1 }, dy[8] = { -1, -1, 0, 1, 1, 1, 0, -1 };
    while (left > 0) {
        for (uint32_t pe = 0; pe < pes; pe++) {
            if (rem[pe]) continue;
            uint32_t x = pe % l->gx, y = pe / l->gx, best = 0, bq = 0;
            for (int k = 0; k < 8; k++) {
                uint32_t qx = (x + l->gx + (uint32_t)(dx[k] + 1) - 1) % l->gx;
                uint32_t qy = (y + l->gy + (uint32_t)(dy[k] + 1) - 1) % l->gy;
                uint32_t q = qy * l->gx + qx;
                if (rem[q] > best) { best = rem[q]; bq = q; }
            }
            uint32_t t = best > d->take ? d->take : best / 2;
            if (t == 0) continue;
            if (d->nxfer == cap) {
                cap = cap ? 2 * cap : 1024;
                d->xfer = mp2_realloc(d->xfer, cap * sizeof *d->xfer);
            }
            d->xfer[d->nxfer++] = (bal_xfer){ d->rounds, bq, pe, t };
            rem[bq] -= t;
            rem[pe] += t;
            d->moved += t;
        }
        for (uint32_t pe = 0; pe < pes; pe++)
            if (rem[pe]) { rem[pe]--; left--; }
        d->rounds++;
    }
    free(rem);
}

void bal_dyn_free(bal_dyn *d)
{
    free(d->xfer);
    memset(d, 0, sizeof *d);
}

int bal_heatmap_png(const char *path, const uint32_t *load, const lay_t *l, uint32_t vmax,
                    uint32_t scale)
{
    uint32_t w = l->gx * scale, h = l->gy * scale;
    uint8_t *pix = mp2_malloc((size_t)w * h);
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            uint32_t v = load[(y / scale) * l->gx + x / scale];
            uint64_t g = vmax ? (uint64_t)v * 255 / vmax : 0;
            pix[(size_t)y * w + x] = (uint8_t)(g > 255 ? 255 : g);
        }
    int rc = mp2_png_write_gray8(path, pix, w, h);
    free(pix);
    return rc;
}
