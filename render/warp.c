/* warp.c — native permutation warping: resampling through M, block compositing and
 * binary-tree combining of ray segments. */
#include "mp2/warp.h"
#include "mp2/sample.h"
#include "mp2/util.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

int warp_alg_parse(const char *s, warp_alg *a)
{
    static const char *names[] = { "wz", "wt", "wzo", "wto" };
    for (int i = 0; i < 4; i++)
        if (!strcmp(s, names[i])) {
            *a = (warp_alg)i;
            return 0;
        }
    return mp2_error("--alg %s: expected wz, wt, wzo or wto", s);
}

const char *warp_alg_name(warp_alg a)
{
    static const char *names[] = { "wz", "wt", "wzo", "wto" };
    return names[a];
}

uint8_t warp_pixel(double c)
{
    double v = floor(255 * c + 0.5);
    return (uint8_t)(v < 0 ? 0 : v > 255 ? 255 : v);
}

void warp_point(const view_t *vw, const int32_t s[3], float p[3])
{
    smp_view sv;
    smp_view_init(&sv, vw->r, vw->c);
    smp_recon(&sv, s, p);
}

/* Classified value at integer coordinates, 0 outside the cube. */
static inline void voxel_at(const cls_vol *cv, int32_t x, int32_t y, int32_t z, float *a,
                            float *c)
{
    int32_t n = (int32_t)cv->n;
    if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n) {
        *a = *c = 0.0f;
        return;
    }
    size_t i = vol_index(cv->n, (uint32_t)x, (uint32_t)y, (uint32_t)z);
    if (!cv->alpha) {
        *a = cv->lut_alpha[cv->v[i]];
        *c = cv->lut_color[cv->v[i]];
        return;
    }
    *a = cv->alpha[i];
    *c = cv->color[i];
}

void warp_sample(const cls_vol *cv, int trilinear, const float p[3], float *a, float *c)
{
    int32_t q[3];
    if (!trilinear) {
        smp_zoh_index(p, q);
        voxel_at(cv, q[0], q[1], q[2], a, c);
        return;
    }
    float f[3], va[2][2][2], vc[2][2][2];
    smp_tri_base(p, q, f);
    for (int dz = 0; dz < 2; dz++)
        for (int dy = 0; dy < 2; dy++)
            for (int dx = 0; dx < 2; dx++)
                voxel_at(cv, q[0] + dx, q[1] + dy, q[2] + dz, &va[dz][dy][dx], &vc[dz][dy][dx]);
    *a = smp_tri(va, f);
    *c = smp_tri(vc, f);
}

int warp_cell_opaque(const cls_vol *cv, int trilinear, const int32_t q[3])
{
    int32_t k = trilinear ? 2 : 1;
    for (int32_t dz = 0; dz < k; dz++)
        for (int32_t dy = 0; dy < k; dy++)
            for (int32_t dx = 0; dx < k; dx++) {
                float a, c;
                voxel_at(cv, q[0] + dx, q[1] + dy, q[2] + dz, &a, &c);
                if (a != 0.0f)
                    return 1;
            }
    return 0;
}

static void screen_alloc(warp_screen *s, uint32_t n, uint32_t pes)
{
    size_t count = (size_t)n * n * n;
    memset(s, 0, sizeof *s);
    s->n = n;
    s->alpha = mp2_calloc(count, sizeof(float));
    s->color = mp2_calloc(count, sizeof(float));
    s->src = mp2_malloc(count * sizeof(uint32_t));
    for (size_t i = 0; i < count; i++) s->src[i] = WARP_NO_SRC;
    s->sent = mp2_calloc(pes, sizeof(uint32_t));
}

static void put(warp_screen *s, const int32_t q[3], float a, float c, uint32_t pe)
{
    size_t i = vol_index(s->n, (uint32_t)q[0], (uint32_t)q[1], (uint32_t)q[2]);
    MP2_ASSERT(s->src[i] == WARP_NO_SRC); /* M is one-to-one: each screen voxel once */
    s->alpha[i] = a;
    s->color[i] = c;
    s->src[i] = pe;
    s->sent[pe]++;
    s->delivered++;
}

/* Margin processors: screen voxels whose processor M⁻¹π′ lies outside the cube compute the
 * contract's sample there (they belong to the PE of the nearest block).  They hold no voxels
 * of their own, so they are in no octree; every variant runs only those whose sample can add
 * to a ray: the baseline those that read a voxel of non-zero opacity (warp_cell_opaque), the
 * octree variants those that read a non-empty voxel of non-zero opacity (oct_reads_nonempty,
 * oct_margin_opacity); the others add nothing to the image and stay 0. */
static void margin_pass(const cls_vol *cv, const view_t *vw, const lay_t *l, int tri,
                        const oct_set *o, warp_screen *s)
{
    int32_t n = (int32_t)cv->n;
    for (int32_t z = 0; z < n; z++)
        for (int32_t y = 0; y < n; y++)
            for (int32_t x = 0; x < n; x++) {
                int32_t sp[3] = { x, y, z }, q[3];
                if (s->src[vol_index(cv->n, (uint32_t)x, (uint32_t)y, (uint32_t)z)] !=
                    WARP_NO_SRC)
                    continue;
                view_minv(vw, sp, q);
                if (view_inside(cv->n, q))
                    continue; /* an object voxel that sends nothing (octree: empty) */
                float p[3], a, c;
                warp_point(vw, sp, p);
                if (o && !oct_reads_nonempty(o, tri, p))
                    continue; /* octree variants: a margin sample that adds nothing */
                if (!o) {
                    int32_t cell[3];
                    float f[3];
                    if (tri)
                        smp_tri_base(p, cell, f);
                    else
                        smp_zoh_index(p, cell);
                    if (!warp_cell_opaque(cv, tri, cell))
                        continue; /* baseline: a margin sample of zero opacity */
                }
                warp_sample(cv, tri, p, &a, &c);
                s->samples++;
                s->margin++;
                put(s, sp, a, c, lay_pe_of_voxel(l, q));
            }
}

void warp_screen_build(const cls_vol *cv, const view_t *vw, const lay_t *l, warp_alg alg,
                       const oct_set *o, const bal_plan *plan, warp_screen *s)
{
    uint32_t n = cv->n;
    int tri = warp_trilinear(alg);
    screen_alloc(s, n, l->pes);
    if (!o) {
        /* Every object voxel π computes its partner π′ = Mπ, if π′ is on the screen. */
        for (int32_t z = 0; z < (int32_t)n; z++)
            for (int32_t y = 0; y < (int32_t)n; y++)
                for (int32_t x = 0; x < (int32_t)n; x++) {
                    int32_t q[3] = { x, y, z }, sp[3];
                    view_m(vw, q, sp);
                    if (!view_inside(n, sp)) continue;
                    float p[3], a, c;
                    warp_point(vw, sp, p);
                    warp_sample(cv, tri, p, &a, &c);
                    s->samples++;
                    put(s, sp, a, c, lay_pe_of_voxel(l, q));
                }
        margin_pass(cv, vw, l, tri, NULL, s);
        return;
    }
    /* Octree variants: each owner walks its node list (level-sorted) in order. */
    for (uint32_t pe = 0; pe < l->pes; pe++)
        for (uint32_t k = plan->first[pe]; k < plan->first[pe + 1]; k++) {
            const oct_node *nd = &o->node[plan->list[k]];
            int32_t pi[3], sp[3], org[3];
            float p[3], a, c;
            oct_point(l, nd, pi);
            view_m(vw, pi, sp);
            warp_point(vw, sp, p);
            warp_sample(cv, tri, p, &a, &c);
            s->samples++;
            oct_origin(l, nd, org);
            int32_t e = 1 << nd->level;
            for (int32_t dz = 0; dz < e; dz++)
                for (int32_t dy = 0; dy < e; dy++)
                    for (int32_t dx = 0; dx < e; dx++) {
                        int32_t q[3] = { org[0] + dx, org[1] + dy, org[2] + dz };
                        view_m(vw, q, sp);
                        if (view_inside(n, sp))
                            put(s, sp, a, c, nd->owner);
                    }
        }
    margin_pass(cv, vw, l, tri, o, s);
}

void warp_screen_free(warp_screen *s)
{
    free(s->alpha);
    free(s->color);
    free(s->src);
    free(s->sent);
    memset(s, 0, sizeof *s);
}

/* (C, A) of a ray piece; `over`: front (C1, A1) over back (C2, A2). */
typedef struct seg { double c, a; } seg;

static inline void over(seg *f, const seg *b)
{
    f->c += (1 - f->a) * b->c;
    f->a += (1 - f->a) * b->a;
}

static inline void add_sample(seg *g, double a, double c)
{
    g->c += (1 - g->a) * a * c;
    g->a += (1 - g->a) * a;
}

/* One ray: samples (src[z], a[z], c[z]), z = 0..n−1 front to back, composited block by block
 * (segments of l->bs[2] samples, optionally precompositing runs from one source PE), then the
 * segments combined by the binary tree.  A sample of opacity 0 adds exactly nothing
 * (C += (1−A)·0·c, A += (1−A)·0), so it is skipped; only its message is counted. */
static uint8_t composite_ray(const lay_t *l, const uint32_t *src, const float *a, const float *c,
                             int precomposite, seg *sg, warp_comp *f)
{
    uint32_t bz = l->bn[2], len = l->bs[2];
    for (uint32_t k = 0; k < bz; k++) {
        seg g = { 0, 0 }, run = { 0, 0 };
        uint32_t run_src = WARP_NO_SRC;
        for (uint32_t z = k * len; z < (k + 1) * len; z++) {
            uint32_t sz = src[z];
            if (!precomposite) {
                if (sz != WARP_NO_SRC) f->messages++;
                if (a[z] != 0) add_sample(&g, a[z], c[z]);
                continue;
            }
            /* a run: consecutive received samples from one source PE */
            if (sz != run_src || sz == WARP_NO_SRC) {
                if (run_src != WARP_NO_SRC) over(&g, &run);
                run.c = run.a = 0;
                run_src = sz;
                if (sz != WARP_NO_SRC) f->messages++;
            }
            if (sz != WARP_NO_SRC && a[z] != 0) add_sample(&run, a[z], c[z]);
        }
        if (precomposite && run_src != WARP_NO_SRC) over(&g, &run);
        sg[k] = g;
    }
    for (uint32_t lv = 0; (1u << lv) < bz; lv++)
        for (uint32_t k = 0; k + (1u << lv) < bz; k += 2u << lv) {
            over(&sg[k], &sg[k + (1u << lv)]);
            f->tree_steps++;
        }
    return warp_pixel(sg[0].c);
}

void warp_composite(const lay_t *l, const warp_screen *s, int precomposite, uint8_t *img,
                    warp_comp *f)
{
    uint32_t n = s->n;
    seg *sg = mp2_malloc(l->bn[2] * sizeof *sg);
    uint32_t *src = mp2_malloc(n * sizeof *src);
    float *a = mp2_malloc(n * sizeof *a), *c = mp2_malloc(n * sizeof *c);
    memset(f, 0, sizeof *f);
    f->tree_levels = l->tree_levels;
    for (uint32_t j = 0; j < n; j++)
        for (uint32_t i = 0; i < n; i++) {
            for (uint32_t z = 0; z < n; z++) {
                size_t v = vol_index(n, i, j, z);
                src[z] = s->src[v];
                a[z] = s->alpha[v];
                c[z] = s->color[v];
            }
            img[(size_t)j * n + i] = composite_ray(l, src, a, c, precomposite, sg, f);
        }
    free(sg);
    free(src);
    free(a);
    free(c);
}

/* ---- the whole frame, ray by ray ------------------------------------------------------- */

/* Slice z of the occupancy before the z step: byte (y, x) is 1 iff one of the voxels
 * (x..x+1, y..y+1, z) inside the cube has a non-zero opacity.  t: n² + 8 bytes of scratch. */
static void occ_slice(const cls_vol *cv, const uint8_t nz[256], uint32_t z, uint8_t *t,
                      uint8_t *out)
{
    uint32_t n = cv->n;
    size_t nn = (size_t)n * n, o = (size_t)z * nn;
    if (cv->alpha) {
        for (size_t i = 0; i < nn; i++) t[i] = cv->alpha[o + i] != 0;
    } else {
        for (size_t i = 0; i < nn; i++) t[i] = nz[cv->v[o + i]];
    }
    memset(t + nn, 0, 8);
    /* x: t[k] | t[k+1] within each row (8 bytes at a time), then each row's last alone */
    for (size_t k = 0; k < nn; k += 8) {
        uint64_t u, w;
        memcpy(&u, t + k, 8);
        memcpy(&w, t + k + 1, 8);
        u |= w;
        memcpy(out + k, &u, 8);
    }
    for (size_t r = 0; r < n; r++) out[r * n + n - 1] = t[r * n + n - 1];
    /* y: row y | row y+1, except the last row */
    for (size_t k = 0; k + n < nn; k += 8) {
        uint64_t u, w;
        memcpy(&u, out + k, 8);
        memcpy(&w, out + k + n, 8);
        u |= w;
        memcpy(out + k, &u, 8);
    }
}

/* Bit q of the occupancy is set iff one of the 8 corners q..q+(1,1,1) of interior cell q
 * (every coordinate 0..N−2) has a non-zero opacity; a trilinear sample in a cell without one
 * is exactly 0.  Built slice by slice (three slices of scratch, no N³ bytes), packed into
 * 8×8×8 bricks of bits, one 64-byte cache line each (a ray crosses a brick in several samples
 * instead of a new line per sample): word (brick·8 + z%8), bit (y%8)·8 + x%8. */
uint64_t *warp_occupancy(const cls_vol *cv)
{
    uint32_t n = cv->n, nb = n / 8;
    size_t nn = (size_t)n * n;
    uint8_t nz[256];
    if (!cv->alpha)
        for (int v = 0; v < 256; v++) nz[v] = cv->lut_alpha[v] != 0;
    uint8_t *t = mp2_malloc(nn + 8), *cur = mp2_malloc(nn + 8), *next = mp2_malloc(nn + 8);
    uint64_t *w = mp2_calloc((size_t)nb * nb * nb * 8, sizeof *w);
    occ_slice(cv, nz, 0, t, cur);
    for (uint32_t z = 0; z < n; z++) {
        if (z + 1 < n) {
            occ_slice(cv, nz, z + 1, t, next);
            for (size_t k = 0; k < nn; k += 8) {   /* z: slice z | slice z+1, except the last */
                uint64_t u, v;
                memcpy(&u, cur + k, 8);
                memcpy(&v, next + k, 8);
                u |= v;
                memcpy(t + k, &u, 8);
            }
        } else {
            memcpy(t, cur, nn);
        }
        for (uint32_t y = 0; y < n; y++) {
            const uint8_t *r = t + (size_t)y * n;
            uint64_t *wz = w + ((size_t)(z >> 3) * nb + (y >> 3)) * nb * 8 + (z & 7);
            for (uint32_t x = 0; x < n; x += 8) {
                uint64_t u = 0;        /* 8 bytes of 0 or 1 -> 8 bits, byte k to bit k */
                for (uint32_t k = 0; k < 8; k++) u |= (uint64_t)r[x + k] << (8 * k);
                u = (u * 0x0102040810204080ull) >> 56;
                wz[(size_t)(x >> 3) * 8] |= u << ((y & 7) * 8);
            }
        }
        uint8_t *sw = cur;
        cur = next;
        next = sw;
    }
    free(t);
    free(cur);
    free(next);
    return w;
}

/* smp_floor for |x| < 2³¹ (every reconstruction point: within √3·N of the cube), without its
 * NaN and saturation cases: truncate, then step down below zero. */
static inline int32_t floor_small(float x)
{
    int32_t t = (int32_t)x;
    return t - (x < (float)t);
}

static uint32_t log2_of(uint32_t v)
{
    uint32_t k = 0;
    while ((1u << k) < v) k++;
    return k;
}

/* The sample's cell of every z of a ray: p_a = (t01[a] + uz[a·n + z]) + c (smp_recon's last
 * two operations), then trilinear q = floor(p), f = p − q, or zero-order q = floor(p + 0.5)
 * (f unused).  Four z at a time with SSE2 where there is SSE2: the same f32 operations lane
 * by lane (truncation, and one less where that rounded up: floor_small). */
static void ray_cells(uint32_t n, int tri, const float t01[3], float c, const float *uz,
                      int32_t *q[3], float *f[3])
{
    for (int a = 0; a < 3; a++) {
        const float *u = uz + (size_t)a * n;
        int32_t *qa = q[a];
        float *fa = f[a];
        uint32_t z = 0;
#if defined(__SSE2__)
        const __m128 vt = _mm_set1_ps(t01[a]), vc = _mm_set1_ps(c), half = _mm_set1_ps(0.5f);
        for (; z + 4 <= n; z += 4) {
            __m128 x = _mm_add_ps(_mm_add_ps(vt, _mm_loadu_ps(u + z)), vc);
            if (!tri) x = _mm_add_ps(x, half);
            __m128i t = _mm_cvttps_epi32(x);
            __m128i m = _mm_castps_si128(_mm_cmplt_ps(x, _mm_cvtepi32_ps(t)));
            t = _mm_add_epi32(t, m);
            _mm_storeu_si128((__m128i *)(void *)(qa + z), t);
            if (tri) _mm_storeu_ps(fa + z, _mm_sub_ps(x, _mm_cvtepi32_ps(t)));
        }
#endif
        for (; z < n; z++) {
            float t = t01[a] + u[z], x = t + c;
            if (!tri) x = x + 0.5f;
            qa[z] = floor_small(x);
            if (tri) fa[z] = x - (float)qa[z];
        }
    }
}

/* What the samplers of one frame read: the classified volume, its cell occupancy, and
 * (unshaded) the two tables interleaved, opacity then intensity of each voxel value. */
typedef struct smp_ctx {
    const cls_vol *cv;
    const uint64_t *occ;
    float lut2[512];
    uint32_t n;
    int tri;
} smp_ctx;

/* The trilinear sample of interior cell (x, y, z) (every corner inside the cube): smp_tri of
 * the opacities and of the intensities.  With SSE2 both at once, lane by lane the same f32
 * operations in the same order: rows r[dz·2 + dy] = (a, c of dx = 0, a, c of dx = 1), the x
 * step on (dz, dy = 0 | 1) pairs gives (a0, c0, a1, c1) and (a2, c2, a3, c3), the y step
 * (b0, b1), the z step the sample. */
static inline void tri_interior(const smp_ctx *X, uint32_t x, uint32_t y, uint32_t z,
                                const float f[3], float *a, float *c)
{
    const cls_vol *cv = X->cv;
    uint32_t n = X->n;
    size_t i = vol_index(n, x, y, z), nn = (size_t)n * n;
#if defined(__SSE2__)
    __m128 r[4];
    for (int k = 0; k < 4; k++) {
        size_t off = i + (k & 1 ? n : 0) + (k & 2 ? nn : 0);
        if (!cv->alpha) {
            __m128 t = _mm_loadl_pi(_mm_setzero_ps(),
                                    (const __m64 *)(const void *)(X->lut2 + 2 * cv->v[off]));
            r[k] = _mm_loadh_pi(t, (const __m64 *)(const void *)(X->lut2 + 2 * cv->v[off + 1]));
        } else {
            __m128 va = _mm_loadl_pi(_mm_setzero_ps(),
                                     (const __m64 *)(const void *)(cv->alpha + off));
            __m128 vc = _mm_loadl_pi(_mm_setzero_ps(),
                                     (const __m64 *)(const void *)(cv->color + off));
            r[k] = _mm_unpacklo_ps(va, vc);
        }
    }
    const __m128 fx = _mm_set1_ps(f[0]), fy = _mm_set1_ps(f[1]), fz = _mm_set1_ps(f[2]);
    __m128 y0, y1;
    {
        __m128 p = _mm_movelh_ps(r[0], r[1]), q = _mm_movehl_ps(r[1], r[0]);
        y0 = _mm_add_ps(p, _mm_mul_ps(fx, _mm_sub_ps(q, p)));
        p = _mm_movelh_ps(r[2], r[3]);
        q = _mm_movehl_ps(r[3], r[2]);
        y1 = _mm_add_ps(p, _mm_mul_ps(fx, _mm_sub_ps(q, p)));
    }
    __m128 p = _mm_movelh_ps(y0, y1), q = _mm_movehl_ps(y1, y0);
    __m128 zz = _mm_add_ps(p, _mm_mul_ps(fy, _mm_sub_ps(q, p)));
    __m128 w = _mm_movehl_ps(zz, zz);
    __m128 res = _mm_add_ps(zz, _mm_mul_ps(fz, _mm_sub_ps(w, zz)));
    *a = _mm_cvtss_f32(res);
    *c = _mm_cvtss_f32(_mm_shuffle_ps(res, res, 1));
#else
    float va[2][2][2], vc[2][2][2];
    for (int dz = 0; dz < 2; dz++)
        for (int dy = 0; dy < 2; dy++)
            for (int dx = 0; dx < 2; dx++) {
                size_t k = i + (size_t)dx + (size_t)dy * n + (size_t)dz * nn;
                if (cv->alpha) {
                    va[dz][dy][dx] = cv->alpha[k];
                    vc[dz][dy][dx] = cv->color[k];
                } else {
                    va[dz][dy][dx] = X->lut2[2 * cv->v[k]];
                    vc[dz][dy][dx] = X->lut2[2 * cv->v[k] + 1];
                }
            }
    *a = smp_tri(va, f);
    *c = smp_tri(vc, f);
#endif
}

/* warp_sample of the point whose cell (q, f) ray_cells gave, with the interior cells of no
 * opacity answered without touching the volume (the opacity is exactly 0 there; the
 * intensity then plays no part in compositing and is returned as 0). */
static inline void sample_cell(const smp_ctx *X, int32_t q0, int32_t q1, int32_t q2,
                               const float f[3], float *a, float *c)
{
    const cls_vol *cv = X->cv;
    uint32_t n = X->n;
    if (!X->tri) {
        if ((uint32_t)q0 >= n || (uint32_t)q1 >= n || (uint32_t)q2 >= n) {
            *a = *c = 0.0f;
            return;
        }
        uint32_t x = (uint32_t)q0, y = (uint32_t)q1, z = (uint32_t)q2, nb = n >> 3;
        if (X->occ && x < n - 1 && y < n - 1 && z < n - 1 &&
            !(X->occ[(((size_t)(z >> 3) * nb + (y >> 3)) * nb + (x >> 3)) * 8 + (z & 7)] >>
                  ((y & 7) * 8 + (x & 7)) & 1)) {
            /* voxel q is a corner of interior cell q, which has no opacity */
            *a = *c = 0.0f;
            return;
        }
        size_t i = vol_index(n, (uint32_t)q0, (uint32_t)q1, (uint32_t)q2);
        if (!cv->alpha) {
            *a = X->lut2[2 * cv->v[i]];
            *c = *a != 0 ? X->lut2[2 * cv->v[i] + 1] : 0.0f;
            return;
        }
        *a = cv->alpha[i];
        *c = *a != 0 ? cv->color[i] : 0.0f;
        return;
    }
    if ((uint32_t)q0 >= n - 1 || (uint32_t)q1 >= n - 1 || (uint32_t)q2 >= n - 1) {
        /* a cell on or beyond the faces: none of its corners inside (some axis with both q
         * and q+1 outside) is exactly 0, else the corners one by one (warp_sample) */
        int32_t in = (int32_t)n;
        if (q0 < -1 || q0 > in - 1 || q1 < -1 || q1 > in - 1 || q2 < -1 || q2 > in - 1) {
            *a = *c = 0.0f;
            return;
        }
        float va[2][2][2], vc[2][2][2];
        for (int dz = 0; dz < 2; dz++)
            for (int dy = 0; dy < 2; dy++)
                for (int dx = 0; dx < 2; dx++)
                    voxel_at(cv, q0 + dx, q1 + dy, q2 + dz, &va[dz][dy][dx], &vc[dz][dy][dx]);
        *a = smp_tri(va, f);
        *c = smp_tri(vc, f);
        return;
    }
    uint32_t x = (uint32_t)q0, y = (uint32_t)q1, z = (uint32_t)q2, nb = n >> 3;
    uint64_t word = X->occ[(((size_t)(z >> 3) * nb + (y >> 3)) * nb + (x >> 3)) * 8 + (z & 7)];
    if (!(word >> ((y & 7) * 8 + (x & 7)) & 1)) {
        *a = *c = 0.0f;
        return;
    }
    tri_interior(X, x, y, z, f, a, c);
}

/* The PE of every z of a ray as a baseline or margin processor: the block of its processor
 * q clamped to the cube (lay_pe_of_voxel; every factor of the layout a power of two, so its
 * products are shifts), as the source number compositing sees; and the margin facts: how
 * many q lie outside the cube (returned), the largest per-axis distance of one from the cube
 * into *depth.  Eight z at a time with SSE2 where there is SSE2. */
static uint32_t ray_pes(const lay_t *l, const uint32_t sh[3], int32_t *q[3], uint32_t *pe,
                        uint32_t *depth)
{
    uint32_t n = l->n, zxs = log2_of(l->zx), zys = log2_of(l->zy), gxs = log2_of(l->gx);
    int32_t hi = (int32_t)n - 1;
    uint32_t z = 0, outside = 0, dmax = *depth;
#if defined(__SSE2__)
    /* the coordinates in 16 bits, eight z at a time: every q of a ray lies within −2N .. 3N
     * (N ≤ 512), every PE's grid column and row below 2¹⁰, so the narrowing (signed
     * saturation) changes no value; the PE number row·gx + column (below 2²⁰) in 32 bits */
    const __m128i zero = _mm_setzero_si128(), vhi = _mm_set1_epi16((int16_t)hi),
                  zmask = _mm_set1_epi16((int16_t)(l->zx - 1));
    const __m128i czx = _mm_cvtsi32_si128((int)zxs), czy = _mm_cvtsi32_si128((int)zys),
                  cgx = _mm_cvtsi32_si128((int)gxs), cgh = _mm_cvtsi32_si128(16 - (int)gxs);
    __m128i mn = _mm_set1_epi16(INT16_MAX), mx = _mm_set1_epi16(INT16_MIN);
    for (; z + 8 <= n; z += 8) {
        __m128i b[3], out = zero;
        for (int a = 0; a < 3; a++) {
            __m128i v = _mm_packs_epi32(_mm_loadu_si128((const __m128i *)(const void *)(q[a] + z)),
                                        _mm_loadu_si128((const __m128i *)(const void *)(q[a] + z + 4)));
            mn = _mm_min_epi16(mn, v);
            mx = _mm_max_epi16(mx, _mm_sub_epi16(v, vhi));
            out = _mm_or_si128(out, _mm_or_si128(_mm_cmplt_epi16(v, zero), _mm_cmpgt_epi16(v, vhi)));
            v = _mm_min_epi16(_mm_max_epi16(v, zero), vhi);
            b[a] = _mm_srl_epi16(v, _mm_cvtsi32_si128((int)sh[a]));
        }
        uint32_t mm = (uint32_t)_mm_movemask_epi8(out) & 0x5555u; /* one bit per lane */
        mm = (mm & 0x3333u) + (mm >> 2 & 0x3333u);
        mm = (mm & 0x0f0fu) + (mm >> 4 & 0x0f0fu);
        outside += (mm & 0xffu) + (mm >> 8);
        __m128i px = _mm_add_epi16(_mm_sll_epi16(b[0], czx), _mm_and_si128(b[2], zmask));
        __m128i py = _mm_add_epi16(_mm_sll_epi16(b[1], czy), _mm_srl_epi16(b[2], czx));
        /* py·gx + px = py << gxs | px (px < gx): its low 16 bits, and the bits of py shifted
         * beyond them (none below 64K PEs), interleaved into 32-bit numbers */
        __m128i lo = _mm_add_epi16(_mm_sll_epi16(py, cgx), px), up = _mm_srl_epi16(py, cgh);
        _mm_storeu_si128((__m128i *)(void *)(pe + z), _mm_unpacklo_epi16(lo, up));
        _mm_storeu_si128((__m128i *)(void *)(pe + z + 4), _mm_unpackhi_epi16(lo, up));
    }
    /* the largest distance of a q from the cube: −min q or max q − (N − 1), over every axis */
    int16_t tn[8], tx[8];
    _mm_storeu_si128((__m128i *)(void *)tn, mn);
    _mm_storeu_si128((__m128i *)(void *)tx, mx);
    for (int k = 0; k < 8; k++) {
        if (-tn[k] > (int32_t)dmax) dmax = (uint32_t)-tn[k];
        if (tx[k] > (int32_t)dmax) dmax = (uint32_t)tx[k];
    }
#endif
    for (; z < n; z++) {
        uint32_t b[3], d = 0;
        for (int a = 0; a < 3; a++) {
            int32_t e = q[a][z] < 0 ? -q[a][z] : q[a][z] > hi ? q[a][z] - hi : 0;
            if ((uint32_t)e > d) d = (uint32_t)e;
            int32_t v = q[a][z] < 0 ? 0 : q[a][z] > hi ? hi : q[a][z];
            b[a] = (uint32_t)v >> sh[a];
        }
        outside += d > 0;
        if (d > dmax) dmax = d;
        uint32_t px = (b[0] << zxs) + (b[2] & (l->zx - 1)), py = (b[1] << zys) + (b[2] >> zxs);
        pe[z] = (py << gxs) + px;
    }
    *depth = dmax;
    return outside;
}

/* sent[pe[z]]++ for every z of a ray, by runs of one PE (found eight z at a time with SSE2
 * where there is SSE2). */
static void ray_sent(const uint32_t *pe, uint32_t n, uint32_t *sent)
{
    uint32_t start = 0, z = 1, cur = pe[0];
#if defined(__SSE2__)
    for (; z + 8 <= n; z += 8) {
        /* pe[z + k] == pe[z + k − 1] for k = 0..7, the two 32-bit halves packed into one
         * 16-bit lane per z (0 or −1: saturation keeps them) */
        __m128i e0 = _mm_cmpeq_epi32(_mm_loadu_si128((const __m128i *)(const void *)(pe + z)),
                                     _mm_loadu_si128((const __m128i *)(const void *)(pe + z - 1)));
        __m128i e1 = _mm_cmpeq_epi32(_mm_loadu_si128((const __m128i *)(const void *)(pe + z + 4)),
                                     _mm_loadu_si128((const __m128i *)(const void *)(pe + z + 3)));
        unsigned m = (unsigned)_mm_movemask_epi8(_mm_packs_epi32(e0, e1)) ^ 0xffffu;
        while (m) {
            uint32_t k = (uint32_t)__builtin_ctz(m) >> 1;
            m &= ~(3u << (2 * k));
            sent[cur] += z + k - start;
            start = z + k;
            cur = pe[start];
        }
    }
#endif
    for (; z < n; z++)
        if (pe[z] != cur) {
            sent[cur] += z - start;
            start = z;
            cur = pe[z];
        }
    sent[cur] += n - start;
}

enum { NO_NODE = 0xffffffffu, LEVEL0 = 0x80000000u }; /* node ids < 2³¹ (≤ N³ ≤ 2²⁷) */

/* The view facts of one ray (view_measure's |T⁻¹s − M⁻¹s|, Euclidean squared and largest
 * axis): base[a] + gz[a·n + z] is T⁻¹s in double, q its processor; maxima into *e2max,
 * *eimax.  Two z at a time with SSE2 where there is SSE2: the same operations per z, and a
 * maximum does not depend on the order it is taken in. */
static void ray_facts(uint32_t n, const double base[3], const double *gz, const int32_t *qx,
                      const int32_t *qy, const int32_t *qz, double *e2max, double *eimax)
{
    const int32_t *q[3] = { qx, qy, qz };
#if defined(__SSE2__)
    if (n % 2 == 0) {
        __m128d m2 = _mm_set1_pd(*e2max), mi = _mm_set1_pd(*eimax);
        const __m128d sign = _mm_set1_pd(-0.0);
        for (uint32_t z = 0; z < n; z += 2) {
            __m128d e2 = _mm_setzero_pd(), ei = _mm_setzero_pd();
            for (int a = 0; a < 3; a++) {
                __m128d t = _mm_add_pd(_mm_set1_pd(base[a]), _mm_loadu_pd(gz + (size_t)a * n + z));
                __m128i qi = _mm_loadl_epi64((const __m128i *)(const void *)(q[a] + z));
                __m128d d = _mm_andnot_pd(sign, _mm_sub_pd(t, _mm_cvtepi32_pd(qi)));
                e2 = _mm_add_pd(e2, _mm_mul_pd(d, d));
                ei = _mm_max_pd(ei, d);
            }
            m2 = _mm_max_pd(m2, e2);
            mi = _mm_max_pd(mi, ei);
        }
        double v2[2], vi[2];
        _mm_storeu_pd(v2, m2);
        _mm_storeu_pd(vi, mi);
        *e2max = v2[0] > v2[1] ? v2[0] : v2[1];
        *eimax = vi[0] > vi[1] ? vi[0] : vi[1];
        return;
    }
#endif
    for (uint32_t z = 0; z < n; z++) {
        double e2 = 0, ei = 0;
        for (int a = 0; a < 3; a++) {
            double d = fabs(base[a] + gz[(size_t)a * n + z] - q[a][z]);
            e2 += d * d;
            if (d > ei) ei = d;
        }
        if (e2 > *e2max) *e2max = e2;
        if (ei > *eimax) *eimax = ei;
    }
}

/* M⁻¹ by planes: view_init builds M from one rotation per axis, each a quarter turn and
 * shears within one coordinate plane, so M⁻¹ is a run of steps in one plane, then a run in
 * another, ...  Each run (a stage) becomes a table of what it does to every point of the box
 * its inputs lie in (the cube for the first, the exact range of the previous stage's outputs
 * after it), built with view_minv_steps: the same values as view_minv, and along a ray one
 * lookup per stage instead of one per step (a stage whose two inputs are constant along the
 * ray, as the x, y plane's first, is looked up once). */
enum { MINV_STAGES = 6, MINV_TABLE_MAX = 1 << 24 };

typedef struct minv_stage {
    int a, b;                /* the plane's axes, a < b; the third is untouched */
    int32_t lo_a, lo_b;      /* input box: a in lo_a .. lo_a + len_a − 1, b likewise */
    int32_t len_a, len_b;
    int16_t *t;              /* [len_a][len_b][2]: (a, b) after the stage's steps */
} minv_stage;

typedef struct minv_plan {
    int nst;                 /* stages; −1: no plan (view_minv_many instead) */
    minv_stage st[MINV_STAGES];
} minv_plan;

static void minv_plan_free(minv_plan *mp)
{
    for (int k = 0; k < mp->nst; k++) free(mp->st[k].t);
    mp->nst = -1;
}

static void minv_plan_init(const view_t *vw, minv_plan *mp)
{
    memset(mp, 0, sizeof *mp);
    int32_t lo[3] = { 0, 0, 0 }, hi[3], n1 = (int32_t)vw->n - 1;
    hi[0] = hi[1] = hi[2] = n1;
    for (int i = vw->nops - 1; i >= 0;) {
        int a = vw->ops[i].u < vw->ops[i].v ? vw->ops[i].u : vw->ops[i].v;
        int b = vw->ops[i].u < vw->ops[i].v ? vw->ops[i].v : vw->ops[i].u;
        int last = i;
        while (i >= 0 && ((vw->ops[i].u == a && vw->ops[i].v == b) ||
                          (vw->ops[i].u == b && vw->ops[i].v == a)))
            i--;
        int64_t la = (int64_t)hi[a] - lo[a] + 1, lb = (int64_t)hi[b] - lo[b] + 1;
        if (mp->nst == MINV_STAGES || la * lb > MINV_TABLE_MAX) {
            minv_plan_free(mp);
            return;
        }
        minv_stage *st = &mp->st[mp->nst++];
        st->a = a;
        st->b = b;
        st->lo_a = lo[a];
        st->lo_b = lo[b];
        st->len_a = (int32_t)la;
        st->len_b = (int32_t)lb;
        st->t = mp2_malloc((size_t)(la * lb) * 2 * sizeof *st->t);
        int32_t nlo[2] = { INT32_MAX, INT32_MAX }, nhi[2] = { INT32_MIN, INT32_MIN };
        for (int32_t ia = 0; ia < st->len_a; ia++)
            for (int32_t ib = 0; ib < st->len_b; ib++) {
                int32_t p[3] = { 0, 0, 0 };
                p[a] = st->lo_a + ia;
                p[b] = st->lo_b + ib;
                view_minv_steps(vw, i + 1, last, p);
                if (p[a] < INT16_MIN || p[a] > INT16_MAX || p[b] < INT16_MIN || p[b] > INT16_MAX) {
                    minv_plan_free(mp);
                    return;
                }
                int16_t *e = st->t + 2 * ((size_t)ia * (size_t)st->len_b + (size_t)ib);
                e[0] = (int16_t)p[a];
                e[1] = (int16_t)p[b];
                if (p[a] < nlo[0]) nlo[0] = p[a];
                if (p[a] > nhi[0]) nhi[0] = p[a];
                if (p[b] < nlo[1]) nlo[1] = p[b];
                if (p[b] > nhi[1]) nhi[1] = p[b];
            }
        lo[a] = nlo[0];
        hi[a] = nhi[0];
        lo[b] = nlo[1];
        hi[b] = nhi[1];
    }
}

/* M⁻¹ of the ray (i, j, 0 .. n−1) into q[0..2][z] by the plan's stages. */
static void ray_minv(const minv_plan *mp, uint32_t n, int32_t i, int32_t j, int32_t *const q[3])
{
    int32_t cst[3] = { i, j, 0 };
    int var[3] = { 0, 0, 1 }, ident = 1; /* ident: q[2][z] = z, not yet written */
    for (int k = 0; k < mp->nst; k++) {
        const minv_stage *st = &mp->st[k];
        int a = st->a, b = st->b;
        int32_t *qa = q[a], *qb = q[b];
        if (ident && !var[a] && b == 2) {
            /* the ray's z itself: a stretch of one row, read in order */
            const int16_t *e = st->t + 2 * ((size_t)(cst[a] - st->lo_a) * (size_t)st->len_b +
                                            (size_t)(0 - st->lo_b));
            uint32_t z = 0;
#if defined(__SSE2__)
            for (; z + 4 <= n; z += 4) {
                __m128i v = _mm_loadu_si128((const __m128i *)(const void *)(e + 2 * z));
                _mm_storeu_si128((__m128i *)(void *)(qa + z),
                                 _mm_srai_epi32(_mm_slli_epi32(v, 16), 16));
                _mm_storeu_si128((__m128i *)(void *)(qb + z), _mm_srai_epi32(v, 16));
            }
#endif
            for (; z < n; z++) {
                qa[z] = e[2 * z];
                qb[z] = e[2 * z + 1];
            }
            var[a] = 1;
            ident = 0;
            continue;
        }
        if (ident) {
            for (uint32_t z = 0; z < n; z++) q[2][z] = (int32_t)z;
            ident = 0;
        }
        if (!var[a] && !var[b]) {
            const int16_t *e = st->t + 2 * ((size_t)(cst[a] - st->lo_a) * (size_t)st->len_b +
                                            (size_t)(cst[b] - st->lo_b));
            cst[a] = e[0];
            cst[b] = e[1];
            continue;
        }
        if (!var[a]) {
            const int16_t *row = st->t + 2 * (size_t)(cst[a] - st->lo_a) * (size_t)st->len_b;
            for (uint32_t z = 0; z < n; z++) {
                const int16_t *e = row + 2 * (size_t)(qb[z] - st->lo_b);
                qa[z] = e[0];
                qb[z] = e[1];
            }
        } else if (!var[b]) {
            const int16_t *col = st->t + 2 * (size_t)(cst[b] - st->lo_b);
            size_t stride = 2 * (size_t)st->len_b;
            for (uint32_t z = 0; z < n; z++) {
                const int16_t *e = col + stride * (size_t)(qa[z] - st->lo_a);
                qa[z] = e[0];
                qb[z] = e[1];
            }
        } else {
            for (uint32_t z = 0; z < n; z++) {
                const int16_t *e = st->t + 2 * ((size_t)(qa[z] - st->lo_a) * (size_t)st->len_b +
                                                (size_t)(qb[z] - st->lo_b));
                qa[z] = e[0];
                qb[z] = e[1];
            }
        }
        var[a] = var[b] = 1;
    }
    if (ident)
        for (uint32_t z = 0; z < n; z++) q[2][z] = (int32_t)z;
    for (int a = 0; a < 2; a++)
        if (!var[a])
            for (uint32_t z = 0; z < n; z++) q[a][z] = cst[a];
}

/* Messages of one ray's samples src[z] (composite_ray's count): one per received sample, or
 * with precompositing one per run of a segment from one source PE. */
static uint64_t ray_messages(const lay_t *l, const uint32_t *src, int precomposite)
{
    uint32_t n = l->n, len = l->bs[2];
    uint64_t m = 0;
    if (!precomposite) {
        for (uint32_t z = 0; z < n; z++) m += src[z] != WARP_NO_SRC;
        return m;
    }
    for (uint32_t k = 0; k < n; k += len) {
        uint32_t run_src = WARP_NO_SRC;
        for (uint32_t z = k; z < k + len; z++) {
            uint32_t sz = src[z];
            if (sz != run_src || sz == WARP_NO_SRC) {
                run_src = sz;
                m += sz != WARP_NO_SRC;
            }
        }
    }
    return m;
}

/* The pixel of C when what is still to come in front-to-back order can change it by at most
 * r either way: 1 and *pix if every value in [C − r, C + r] gives the same grey level.  The
 * samples are in [0, 1] (f32 trilinear blends of [0, 1] values stay in [0, 1] but for an ulp
 * or two), so the rays' rest adds between 0 and (1 − A)·(1 + 10⁻³); the bound is widened by
 * 10⁻⁶ for the rounding of the double compositing, which over a few thousand `over` steps of
 * values in [0, 1] stays below 10⁻⁹, however they are grouped. */
static inline int pixel_decided(const seg *acc, uint8_t *pix)
{
    double r = fabs(1 - acc->a) * 1.01 + 1e-6;
    if (r >= 0.5 / 255)
        return 0; /* an interval a grey level wide: never one level */
    uint8_t lo = warp_pixel(acc->c - r), hi = warp_pixel(acc->c + r);
    if (lo != hi) return 0;
    *pix = lo;
    return 1;
}

/* Where a sample of a ray comes from (phase 2 of the ray): the contract's sample at the cell
 * ray_cells gave (every z of a baseline ray), a node's value, or nothing. */
enum { HOW_CELL = 0xfffffffeu, HOW_NONE = 0xffffffffu };

/* One ray's pixel from its sources src[z] and samples (how[z]: HOW_CELL, HOW_NONE or a node
 * id into na/nc; how == NULL: all HOW_CELL), composited as composite_ray does: each segment
 * of l->bs[2] samples front to back (precompositing the runs from one source PE), then the
 * segments by the binary tree.  The samples are taken only as compositing needs them: from
 * the segment on where the pixel can no longer change (pixel_decided on the segments so far,
 * composited front to back), the rest of the ray is not sampled, and the pixel is the grey
 * level the tree of every segment gives. */
static uint8_t ray_pixel(const smp_ctx *X, const lay_t *l, const uint32_t *src,
                         const uint32_t *how, const float *na, const float *nc,
                         int32_t *const cq[3], float *const cf[3], int precomposite, seg *sg)
{
    uint32_t bz = l->bn[2], len = l->bs[2];
    seg acc = { 0, 0 };
    uint8_t pix;
    for (uint32_t k = 0; k < bz; k++) {
        seg g = { 0, 0 }, run = { 0, 0 };
        uint32_t run_src = WARP_NO_SRC;
        for (uint32_t z = k * len; z < (k + 1) * len; z++) {
            uint32_t sz = src[z];
            if (precomposite && (sz != run_src || sz == WARP_NO_SRC)) {
                if (run_src != WARP_NO_SRC) over(&g, &run);
                run.c = run.a = 0;
                run_src = sz;
            }
            if (sz == WARP_NO_SRC) continue; /* nothing received: opacity 0 */
            float a, c;
            uint32_t h = how ? how[z] : HOW_CELL;
            if (h == HOW_CELL) {
                float fr[3] = { cf[0][z], cf[1][z], cf[2][z] };
                sample_cell(X, cq[0][z], cq[1][z], cq[2][z], fr, &a, &c);
            } else if (h == HOW_NONE) {
                continue;
            } else {
                a = na[h];
                c = nc[h];
            }
            if (a == 0) continue;
            if (precomposite) {
                add_sample(&run, a, c);
                continue;
            }
            add_sample(&g, a, c);
            /* the pixel may be decided within the segment: the segments before, then g */
            seg t = acc;
            over(&t, &g);
            if (k + 1 < bz || z + 1 < (k + 1) * len) {
                if (fabs(1 - t.a) * 1.01 + 1e-6 < 0.5 / 255 && pixel_decided(&t, &pix))
                    return pix;
            }
        }
        if (precomposite && run_src != WARP_NO_SRC) over(&g, &run);
        sg[k] = g;
        over(&acc, &g);
        if (k + 1 < bz && pixel_decided(&acc, &pix)) return pix;
    }
    for (uint32_t lv = 0; (1u << lv) < bz; lv++)
        for (uint32_t k = 0; k + (1u << lv) < bz; k += 2u << lv)
            over(&sg[k], &sg[k + (1u << lv)]);
    return warp_pixel(sg[0].c);
}

void warp_frame(const cls_vol *cv, const view_t *vw, const lay_t *l, warp_alg alg,
                const oct_set *o, const bal_plan *plan, int precomposite, uint8_t *img,
                warp_screen *s, warp_comp *f, view_facts *vf)
{
    warp_frame_occ(cv, vw, l, alg, o, plan, precomposite, NULL, img, s, f, vf);
}

void warp_frame_occ(const cls_vol *cv, const view_t *vw, const lay_t *l, warp_alg alg,
                    const oct_set *o, const bal_plan *plan, int precomposite,
                    const uint64_t *occ_given, uint8_t *img, warp_screen *s, warp_comp *f,
                    view_facts *vf)
{
    uint32_t n = cv->n;
    size_t nn = (size_t)n * n;
    int tri = warp_trilinear(alg);
    memset(s, 0, sizeof *s);
    s->n = n;
    s->sent = mp2_calloc(l->pes, sizeof(uint32_t));
    memset(f, 0, sizeof *f);
    f->tree_levels = l->tree_levels;
    uint64_t *occ_own = tri && !occ_given ? warp_occupancy(cv) : NULL;
    const uint64_t *occ = occ_given ? occ_given : occ_own;
    (void)plan; /* the owners are in o's nodes; the order of the owners' lists changes no number */
    /* octree: one sample per node (p = T⁻¹Mπ of its point), and the node of every voxel */
    uint32_t *vnode = NULL;
    float *na = NULL, *nc = NULL;
    if (o) {
        vnode = mp2_malloc(nn * n * sizeof *vnode);
        memset(vnode, 0xff, nn * n * sizeof *vnode);
        na = mp2_malloc((o->nnodes + 1) * sizeof *na);
        nc = mp2_malloc((o->nnodes + 1) * sizeof *nc);
        /* by home PE (the order changes no number: each node is sampled once, each voxel is
         * in one node); a node of level 0 is the voxel π itself, its point's sample is the
         * contract's sample at T⁻¹Mπ, which the ray loop computes for screen voxel Mπ as the
         * baseline does (marked LEVEL0, not sampled here) */
        for (uint32_t pe = 0; pe < l->pes; pe++) {
            uint32_t blk[3];
            lay_block_of_pe(l, pe, blk);
            for (size_t k = o->first[pe]; k < o->first[pe + 1]; k++) {
                uint32_t id = (uint32_t)k, x, y, z;
                const oct_node *nd = &o->node[id];
                oct_unmorton(nd->code, &x, &y, &z);
                int32_t org[3] = { (int32_t)(blk[0] * l->bs[0] + x),
                                   (int32_t)(blk[1] * l->bs[1] + y),
                                   (int32_t)(blk[2] * l->bs[2] + z) };
                s->samples++;
                if (nd->level == 0) {
                    vnode[vol_index(n, (uint32_t)org[0], (uint32_t)org[1], (uint32_t)org[2])] =
                        id | LEVEL0;
                    continue;
                }
                int32_t h = ((1 << nd->level) - 1) / 2; /* oct_point */
                int32_t pi[3] = { org[0] + h, org[1] + h, org[2] + h }, sp[3];
                float p[3];
                view_m(vw, pi, sp);
                warp_point(vw, sp, p);
                warp_sample(cv, tri, p, &na[id], &nc[id]);
                uint32_t e = 1u << nd->level;
                for (uint32_t dz = 0; dz < e; dz++)
                    for (uint32_t dy = 0; dy < e; dy++) {
                        uint32_t *row = vnode + vol_index(n, (uint32_t)org[0],
                                                          (uint32_t)org[1] + dy,
                                                          (uint32_t)org[2] + dz);
                        for (uint32_t dx = 0; dx < e; dx++) row[dx] = id;
                    }
            }
        }
    }
    uint32_t sh[3];
    for (int a = 0; a < 3; a++) sh[a] = log2_of(l->bs[a]);
    smp_ctx X;
    X.cv = cv;
    X.occ = occ;
    X.n = n;
    X.tri = tri;
    for (unsigned v = 0; v < 256; v++) {
        X.lut2[2 * v] = cv->lut_alpha[v];
        X.lut2[2 * v + 1] = cv->lut_color[v];
    }
    minv_plan mp;
    minv_plan_init(vw, &mp);
    smp_view sv;
    smp_view_init(&sv, vw->r, vw->c);
    int32_t *buf = mp2_malloc(3 * (size_t)n * sizeof *buf);
    uint32_t *src = mp2_malloc(n * sizeof *src), *rpe = mp2_malloc(n * sizeof *rpe);
    uint32_t *how = o ? mp2_malloc(n * sizeof *how) : NULL;
    seg *sg = mp2_malloc(l->bn[2] * sizeof *sg);
    /* the depth terms every ray shares: R's third row times (z − c) in double (view_tinv),
     * Rᵀ's third column times (z − c) in f32 (smp_recon) */
    double *gz = mp2_malloc(3 * (size_t)n * sizeof *gz);
    float *uz = mp2_malloc(3 * (size_t)n * sizeof *uz);
    for (int a = 0; a < 3; a++)
        for (uint32_t z = 0; z < n; z++) {
            double d2 = (double)z - vw->c;
            gz[(size_t)a * n + z] = vw->r[2][a] * d2;
            float fz = (float)(int32_t)z + sv.negc;
            uz[(size_t)a * n + z] = sv.rt[a][2] * fz;
        }
    int32_t *cqb = mp2_malloc(3 * (size_t)n * sizeof *cqb), *cq[3];
    float *cfb = mp2_calloc(3 * (size_t)n, sizeof *cfb), *cf[3];
    for (int a = 0; a < 3; a++) {
        cq[a] = cqb + (size_t)a * n;
        cf[a] = cfb + (size_t)a * n;
    }
    /* the tree's `over` steps of one ray */
    uint64_t ray_steps = 0;
    for (uint32_t lv = 0; (1u << lv) < l->bn[2]; lv++)
        for (uint32_t k = 0; k + (1u << lv) < l->bn[2]; k += 2u << lv) ray_steps++;
    double e2max = 0, eimax = 0;
    uint64_t margin = 0, samples = 0, delivered = 0, marg_s = 0, messages = 0;
    uint32_t mdepth = 0, *sent = s->sent;
    /* rays in tiles of 16×16 pixels, so that neighbouring rays reuse the cached voxels (the
     * order changes no number: every ray is independent, the counts are sums, the facts maxima) */
    uint32_t tile = n < 16 ? n : 16;
    for (uint32_t tj = 0; tj < n; tj += tile)
    for (uint32_t ti = 0; ti < n; ti += tile)
    for (uint32_t j = tj; j < tj + tile; j++)
        for (uint32_t i = ti; i < ti + tile; i++) {
            int32_t *P[3] = { buf, buf + n, buf + 2 * (size_t)n };
            if (mp.nst >= 0) {
                ray_minv(&mp, n, (int32_t)i, (int32_t)j, P);
            } else {
                for (uint32_t z = 0; z < n; z++) {
                    P[0][z] = (int32_t)i;
                    P[1][z] = (int32_t)j;
                    P[2][z] = (int32_t)z;
                }
                view_minv_many(vw, P, n);
            }
            const int32_t *qx = P[0], *qy = P[1], *qz = P[2];
            /* T⁻¹s in double (view_tinv's operations; the x and y terms are the ray's) */
            double d0 = (double)i - vw->c, d1 = (double)j - vw->c, base[3];
            for (int a = 0; a < 3; a++) base[a] = vw->c + vw->r[0][a] * d0 + vw->r[1][a] * d1;
            /* the f32 reconstruction point (smp_recon's operations) */
            float f0 = (float)(int32_t)i + sv.negc, f1 = (float)(int32_t)j + sv.negc, t01[3];
            for (int a = 0; a < 3; a++) {
                float t = sv.rt[a][0] * f0, u = sv.rt[a][1] * f1;
                t01[a] = t + u;
            }
            ray_facts(n, base, gz, qx, qy, qz, &e2max, &eimax);
            ray_cells(n, tri, t01, sv.c, uz, cq, cf);
            uint32_t outside = ray_pes(l, sh, P, rpe, &mdepth);
            margin += outside;
            int32_t in = (int32_t)n;
            if (!o && !outside) {
                /* baseline: every screen voxel is sampled by its processor, an object voxel
                 * (or a margin processor, below) */
                ray_sent(rpe, n, sent);
                samples += n;
                delivered += n;
                messages += precomposite ? ray_messages(l, rpe, 1) : n;
                img[(size_t)j * n + i] = ray_pixel(&X, l, rpe, NULL, NULL, NULL, cq, cf,
                                                   precomposite, sg);
                continue;
            }
            if (!o) {
                /* a ray with margin processors (the PE of the nearest block): only those whose
                 * sample reads a voxel of non-zero opacity run (margin_pass) */
                for (uint32_t z = 0; z < n; z++) {
                    src[z] = rpe[z];
                    if ((uint32_t)qx[z] < n && (uint32_t)qy[z] < n && (uint32_t)qz[z] < n)
                        continue;
                    int32_t cell[3] = { cq[0][z], cq[1][z], cq[2][z] };
                    if (warp_cell_opaque(cv, tri, cell)) {
                        marg_s++;
                        continue;
                    }
                    src[z] = WARP_NO_SRC;
                }
                for (uint32_t z = 0; z < n; z++)
                    if (src[z] != WARP_NO_SRC) {
                        sent[src[z]]++;
                        samples++;
                        delivered++;
                    }
                messages += ray_messages(l, src, precomposite);
                img[(size_t)j * n + i] = ray_pixel(&X, l, src, NULL, NULL, NULL, cq, cf,
                                                   precomposite, sg);
                continue;
            }
            for (uint32_t z = 0; z < n; z++) {
                int32_t q[3] = { qx[z], qy[z], qz[z] };
                int inside = (uint32_t)q[0] < n && (uint32_t)q[1] < n && (uint32_t)q[2] < n;
                uint32_t pe;
                if (inside) {
                    uint32_t id = vnode[vol_index(n, (uint32_t)q[0], (uint32_t)q[1],
                                                  (uint32_t)q[2])];
                    if (id == NO_NODE) {
                        src[z] = WARP_NO_SRC;
                        how[z] = HOW_NONE;
                        continue;
                    }
                    if (id & LEVEL0) {
                        id &= ~LEVEL0;
                        how[z] = HOW_CELL;
                    } else {
                        how[z] = id;
                    }
                    pe = o->node[id].owner;
                } else {
                    /* a margin processor, only where its sample reads a non-empty voxel of
                     * non-zero opacity: the PE of the nearest block, the contract's sample */
                    int32_t cell[3] = { cq[0][z], cq[1][z], cq[2][z] };
                    /* a cell with no corner inside the cube reads no voxel: empty */
                    int32_t lo = tri ? -1 : 0;
                    if (cell[0] < lo || cell[1] < lo || cell[2] < lo || cell[0] >= in ||
                        cell[1] >= in || cell[2] >= in || !oct_cell_nonempty(o, tri, cell)) {
                        /* a margin sample over empty space (margin_pass) */
                        src[z] = WARP_NO_SRC;
                        how[z] = HOW_NONE;
                        continue;
                    }
                    pe = rpe[z];
                    how[z] = HOW_CELL;
                    samples++;
                    marg_s++;
                }
                src[z] = pe;
                sent[pe]++;
                delivered++;
            }
            messages += ray_messages(l, src, precomposite);
            img[(size_t)j * n + i] = ray_pixel(&X, l, src, how, na, nc, cq, cf, precomposite,
                                               sg);
        }
    f->messages = messages;
    f->tree_steps = ray_steps * nn;
    uint64_t inside_n = (uint64_t)n * nn - margin;
    s->samples += samples;
    s->delivered += delivered;
    s->margin += marg_s;
    if (vf) {
        memset(vf, 0, sizeof *vf);
        vf->ghost = sqrt(e2max);
        vf->ghost_inf = eimax;
        vf->margin = margin;
        vf->margin_depth = mdepth;
        vf->sent_outside = (uint64_t)n * n * n - inside_n;
        vf->ghost_width = eimax < 1e-9 ? 0 : (uint32_t)ceil(eimax - 1e-9) + 1;
    }
    minv_plan_free(&mp);
    free(buf);
    free(gz);
    free(uz);
    free(cqb);
    free(cfb);
    free(rpe);
    free(src);
    free(how);
    free(sg);
    free(occ_own);
    free(vnode);
    free(na);
    free(nc);
}

void warp_direct(const cls_vol *cv, const view_t *vw, int trilinear, uint8_t *img)
{
    uint32_t n = cv->n;
    for (uint32_t j = 0; j < n; j++)
        for (uint32_t i = 0; i < n; i++) {
            double C = 0, A = 0;
            for (uint32_t z = 0; z < n; z++) {
                int32_t sp[3] = { (int32_t)i, (int32_t)j, (int32_t)z };
                float p[3], a, c;
                warp_point(vw, sp, p);
                warp_sample(cv, trilinear, p, &a, &c);
                C += (1 - A) * (double)a * (double)c;
                A += (1 - A) * (double)a;
            }
            img[(size_t)j * n + i] = warp_pixel(C);
        }
}

double warp_rms(const uint8_t *a, const uint8_t *b, size_t count)
{
    double s = 0;
    for (size_t i = 0; i < count; i++) {
        double d = (double)a[i] - (double)b[i];
        s += d * d;
    }
    return count ? sqrt(s / (double)count) : 0;
}
