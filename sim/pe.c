/* pe.c — the PE array: plural instructions on structure-of-arrays state.
 *
 * Every PE-unit instruction is split in two.  Its issue part (pe_prepare) does what is the
 * same on every PE: it reads the ACU registers the instruction broadcasts, checks a direct
 * address, moves the enable-stack depth.  Its lane part (pe_kernel) runs the instruction on
 * one range of PEs [p0, p1) and touches only their registers, E-bits, saved E-bits, memory
 * and high-water marks.  The plain interpreter runs each instruction on all PEs at issue
 * (pe_exec_full); the blocked engine (sim/engine.c) runs a run of them range by range.
 *
 * PE memory is in units (mp2/pe.h): uniform ones in the shadow, the others in slabs.  A lane
 * part reads either kind, writes only into materialised units (a store into a uniform one
 * stops the range with LANE_GROW, and the caller materialises the unit while no range runs),
 * and writes the shadow only for a store of one value by every PE of the whole array.
 *
 * Element-wise operations run in sub-chunks: the result goes to a local buffer, then is
 * blended into the destination column under the E-bit mask.  The two-pass form lets the
 * compiler vectorize both loops even when the destination is also a source (add r1, r1, r2),
 * and when every PE of the range is active the blend is a plain copy. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/sim.h"
#include "mp2/util.h"
#include "engine.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "PE memory access assumes a little-endian host"
#endif

enum { CHUNK = 64 };

/* The lane parts three times, where the compiler can: for hosts with AVX-512 (x86-64-v4:
 * sixteen 32-bit lanes a vector), with AVX2 (eight) and for the baseline x86-64 (four),
 * chosen at load time; the lanes are the same integer and IEEE f32 operations every way
 * (no FMA, no contraction in ISO C; conversions defined for every input), so the results
 * are too.  Every element-wise kernel is inlined into pe_kernel so that every copy holds
 * it.  MP2_NO_CLONES (make tsan) keeps one copy: the loader runs the clones' resolvers
 * before ThreadSanitizer's runtime is ready. */
#if defined(__x86_64__) && defined(__GNUC__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(MP2_NO_CLONES)
#define LANE_CLONES __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#endif
#endif
#ifndef LANE_CLONES
#define LANE_CLONES
#endif
#if defined(__GNUC__)
#define LANE_INLINE inline __attribute__((always_inline))
#else
#define LANE_INLINE inline
#endif

void pe_init(mp2_pe *pe, const mp2_machine *m)
{
    pe_init_range(pe, m, 0, m->pes);
}

/* The per-PE arrays and the unit table of pe (units and pes set), zeros (mp2_zblock_take:
 * counted first, then handed out). */
static void pe_layout(mp2_pe *pe, mp2_zblock *z)
{
    const uint32_t pes = pe->pes;
    pe->shadow = mp2_zblock_take(z, (size_t)pe->units * MP2_UNIT + 1, 1);
    pe->unit = mp2_zblock_take(z, (size_t)pe->units + 1, sizeof *pe->unit);
    pe->active = mp2_zblock_take(z, pes, 1);
    pe->mask = mp2_zblock_take(z, pes, sizeof *pe->mask);
    pe->hw = mp2_zblock_take(z, pes, sizeof *pe->hw);
}

void pe_init_range(mp2_pe *pe, const mp2_machine *m, uint32_t base, uint32_t pes)
{
    memset(pe, 0, sizeof *pe);
    pe->pes = pes;
    pe->base = base;
    pe->nx = m->nxproc;
    pe->ny = pes / m->nxproc;
    pe->pmem_bytes = m->pmem_bytes;
    pe->reg = mp2_zalloc((size_t)MP2_NREGS * pes * sizeof *pe->reg);
    pe->units = (m->pmem_bytes + MP2_UNIT - 1) / MP2_UNIT;
    /* address space for every unit's slab, backed only where a materialised unit is written */
    pe->arena = mp2_zalloc((size_t)pe->units * pes * MP2_UNIT);
    pe_layout(pe, &pe->zb); /* counted */
    mp2_zblock_alloc(&pe->zb);
    pe_layout(pe, &pe->zb);
    for (uint32_t u = 0; u < pe->units; u++) {
        pe->unit[u].base = pe->shadow + (size_t)u * MP2_UNIT;
        pe->unit[u].stride = 0;
    }
    for (uint32_t p = 0; p < pes; p++)
        pe->mask[p] = 0xffffffffu;
    /* calloc: levels never pushed are never backed by host memory */
    pe->saved = mp2_calloc((size_t)MP2_ENABLE_DEPTH * pes, sizeof *pe->saved);
    pe_update_mask(pe);
}

void pe_regs_used(mp2_pe *pe, unsigned nregs)
{
    const size_t col = (size_t)pe->pes * sizeof *pe->reg;
    mp2_zsmall(pe->reg, MP2_NREGS * col, nregs * col);
}

void pe_free(mp2_pe *pe)
{
    mp2_zfree(pe->reg, (size_t)MP2_NREGS * pe->pes * sizeof *pe->reg);
    mp2_zfree(pe->arena, (size_t)pe->units * pe->pes * MP2_UNIT);
    mp2_zblock_free(&pe->zb);
    free(pe->saved);
    memset(pe, 0, sizeof *pe);
}

/* ---- PE memory: uniform and materialised units ---- */

/* Materialise uniform unit u with the shadow's bytes on PEs [0, upto); the others' are left
 * to the caller to write (zeros until then). */
static void materialise_head(mp2_pe *pe, uint32_t u, uint32_t upto)
{
    MP2_ASSERT(u < pe->units && upto <= pe->pes);
    mp2_memunit *un = &pe->unit[u];
    if (un->stride)
        return;
    const uint8_t *sh = pe->shadow + (size_t)u * MP2_UNIT;
    int zero = 1;
    for (unsigned i = 0; i < MP2_UNIT; i++)
        zero &= sh[i] == 0;
    /* the next place in the arena, in the order units are materialised (so that the huge
     * pages backing the slabs are full ones): zeros already, and backed only where written */
    uint8_t *slab = pe->arena + (size_t)pe->slabs * pe->pes * MP2_UNIT;
    if (!zero)
        for (uint32_t p = 0; p < upto; p++)
            memcpy(slab + (size_t)p * MP2_UNIT, sh, MP2_UNIT);
    un->base = slab;
    un->stride = MP2_UNIT;
    pe->slabs++;
}

void pe_materialise(mp2_pe *pe, uint32_t u)
{
    materialise_head(pe, u, pe->pes);
}

/* A load materialising unit u at PE p: with the whole array loaded and the unit inside the
 * image's bytes, every PE from p on is written by the load (all of its bytes there), so only
 * PEs [0, p] take the shadow's (p too: its earlier pieces of the unit may have matched). */
static void load_materialise(const pe_loader *ld, uint32_t u, uint32_t p)
{
    const int all = ld->define && ((uint64_t)u + 1) * MP2_UNIT <= ld->bytes;
    materialise_head(ld->pe, u, all ? p + 1 : ld->pe->pes);
}

void pe_materialise_bytes(mp2_pe *pe, uint32_t a, uint32_t n)
{
    if (n == 0)
        return;
    MP2_ASSERT((uint64_t)a + n <= (uint64_t)pe->units * MP2_UNIT);
    for (uint32_t u = a >> MP2_UNIT_SHIFT; u <= (a + n - 1) >> MP2_UNIT_SHIFT; u++)
        pe_materialise(pe, u);
}

void pe_materialise_need(mp2_pe *pe, mp2_lane *lx)
{
    for (uint32_t i = 0; i < lx->nneed; i++)
        pe_materialise(pe, lx->need[i]);
    lx->nneed = 0;
}

/* Record unit u as one a lane part must have materialised (at most LANE_NEED of them: the
 * range runs again after these and asks for the rest). */
static void need_unit(mp2_lane *lx, uint32_t u)
{
    for (uint32_t i = 0; i < lx->nneed; i++)
        if (lx->need[i] == u)
            return;
    if (lx->nneed < LANE_NEED)
        lx->need[lx->nneed++] = u;
}

void pe_read(const mp2_pe *pe, uint32_t p, uint32_t a, void *dst, size_t n)
{
    uint8_t *d = dst;
    while (n) {
        size_t k = MP2_UNIT - (a & (MP2_UNIT - 1));
        k = k < n ? k : n;
        memcpy(d, pe_byte(pe, p, a), k);
        d += k;
        a += (uint32_t)k;
        n -= k;
    }
}

void pe_write_all(mp2_pe *pe, uint32_t a, const void *src, size_t n)
{
    const uint8_t *s = src;
    while (n) {
        size_t k = MP2_UNIT - (a & (MP2_UNIT - 1));
        k = k < n ? k : n;
        const uint32_t u = a >> MP2_UNIT_SHIFT;
        if (pe_uniform_unit(pe, u))
            memcpy(pe->shadow + a, s, k);
        else
            for (uint32_t p = 0; p < pe->pes; p++)
                memcpy(pe_byte(pe, p, a), s, k);
        s += k;
        a += (uint32_t)k;
        n -= k;
    }
}

void pe_gather(const mp2_pe *pe, uint32_t p0, uint32_t p1, uint32_t bytes, uint8_t *out)
{
    MP2_ASSERT(bytes <= pe->pmem_bytes && p1 <= pe->pes);
    for (uint32_t a = 0; a < bytes; a += MP2_UNIT) {
        const uint32_t k = bytes - a < MP2_UNIT ? bytes - a : MP2_UNIT;
        for (uint32_t p = p0; p < p1; p++)
            memcpy(out + (size_t)(p - p0) * bytes + a, pe_byte(pe, p, a), k);
    }
}

void pe_load_begin(pe_loader *ld, mp2_pe *pe, uint32_t lo, uint32_t hi, uint32_t bytes)
{
    MP2_ASSERT(lo <= hi && hi <= pe->pes && bytes <= pe->pmem_bytes);
    ld->pe = pe;
    ld->lo = lo;
    ld->hi = hi;
    ld->bytes = bytes;
    /* every PE's bytes [0, bytes) are about to be overwritten: whatever a uniform unit held
     * there, the first PE's bytes may stand for it */
    ld->define = lo == 0 && hi == pe->pes;
    ld->slab0 = pe->slabs;
}

void pe_load_ready(pe_loader *ld, unsigned threads)
{
    const mp2_pe *pe = ld->pe;
    const size_t slab = (size_t)pe->pes * MP2_UNIT;
    mp2_zpopulate(pe->arena + ld->slab0 * slab, (pe->slabs - ld->slab0) * slab, threads);
}

/* Whether n bytes (at most a unit) at x and y are the same: a whole unit compared as a fixed
 * size, which the compiler does in a few vector compares rather than a call. */
static int same_piece(const uint8_t *x, const uint8_t *y, uint32_t n)
{
    return n == MP2_UNIT ? memcmp(x, y, MP2_UNIT) == 0 : memcmp(x, y, n) == 0;
}

/* n bytes (within one unit) of PE p at a. */
static void load_piece(pe_loader *ld, uint32_t p, uint32_t a, const uint8_t *d, uint32_t n)
{
    mp2_pe *pe = ld->pe;
    const uint32_t u = a >> MP2_UNIT_SHIFT;
    if (pe_uniform_unit(pe, u)) {
        uint8_t *sh = pe->shadow + a;
        if (ld->define && p == ld->lo) {
            memcpy(sh, d, n);
            return;
        }
        if (same_piece(sh, d, n))
            return;
        load_materialise(ld, u, p);
    }
    memcpy(pe_byte(pe, p, a), d, n);
}

/* Bytes [a, a + k) (within one unit) of PEs [p, p + np), PE p + i's at d + i * stride, in PE
 * order, as load_piece would take them; but a materialised unit's pieces go to one run of its
 * slab, and a uniform one is compared with its shadow in one loop. */
static void load_unit(pe_loader *ld, uint32_t p, uint32_t np, uint32_t a, uint32_t k,
                      const uint8_t *d, size_t stride)
{
    mp2_pe *pe = ld->pe;
    const uint32_t u = a >> MP2_UNIT_SHIFT;
    uint32_t i = 0;
    if (pe_uniform_unit(pe, u)) {
        uint8_t *sh = pe->shadow + a;
        if (ld->define && p == ld->lo) {
            memcpy(sh, d, k);
            i = 1;
        }
        if (stride == 0) /* the same bytes on every PE: one look */
            i = i < np && same_piece(sh, d, k) ? np : i;
        else
            while (i < np && same_piece(sh, d + (size_t)i * stride, k))
                i++;
        if (i == np)
            return;
        load_materialise(ld, u, p + i);
    }
    uint8_t *q = pe_byte(pe, p + i, a); /* PE p + i + 1's bytes follow a unit later */
    if (k == MP2_UNIT)
        for (; i < np; i++, q += MP2_UNIT)
            memcpy(q, d + (size_t)i * stride, MP2_UNIT);
    else
        for (; i < np; i++, q += MP2_UNIT)
            memcpy(q, d + (size_t)i * stride, k);
}

/* PEs [p, p + np), whole, their bytes PE-major at data, unit by unit.  What a unit ends as
 * depends only on its own pieces in PE order, so this is the PE-major result. */
static void load_pes(pe_loader *ld, uint32_t p, uint32_t np, const uint8_t *data)
{
    const uint32_t bytes = ld->bytes;
    for (uint32_t a = 0; a < bytes; a += MP2_UNIT)
        load_unit(ld, p, np, a, bytes - a < MP2_UNIT ? bytes - a : MP2_UNIT, data + a, bytes);
}

/* The pieces of bytes [a, a + w) of PEs [p, p + n) (p from ld->lo) in units, d + i * stride
 * PE p + i's (stride 0: the same bytes on every PE). */
static void load_span(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, uint32_t w,
                      const uint8_t *d, size_t stride)
{
    MP2_ASSERT((uint64_t)a + w <= ld->bytes && (uint64_t)p + n <= ld->hi - ld->lo);
    for (uint32_t at = a; at < a + w;) {
        uint32_t k = MP2_UNIT - (at & (MP2_UNIT - 1));
        k = k < a + w - at ? k : a + w - at;
        load_unit(ld, ld->lo + p, n, at, k, d + (at - a), stride);
        at += k;
    }
}

void pe_load_same(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v,
                  uint32_t w)
{
    load_span(ld, p, n, a, w, v, 0);
}

void pe_load_column(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d,
                    uint32_t w)
{
    load_span(ld, p, n, a, w, d, w);
}

void pe_load_reserve(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    MP2_ASSERT((uint64_t)a + w <= ld->bytes && (uint64_t)p + n <= ld->hi - ld->lo);
    (void)n;
    for (uint32_t u = a >> MP2_UNIT_SHIFT; w && u <= (a + w - 1) >> MP2_UNIT_SHIFT; u++)
        if (pe_uniform_unit(ld->pe, u))
            load_materialise(ld, u, ld->lo + p);
}

uint8_t *pe_load_place(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    if (w != MP2_UNIT || (a & (MP2_UNIT - 1)))
        return NULL;
    /* a uniform unit's first PE's bytes define the shadow first (pe_load_column) */
    if (ld->define && p == 0 && pe_uniform_unit(ld->pe, a >> MP2_UNIT_SHIFT))
        return NULL;
    pe_load_reserve(ld, p, n, a, w);
    return pe_byte(ld->pe, ld->lo + p, a);
}

void pe_load_put(pe_loader *ld, size_t off, const uint8_t *data, size_t n)
{
    const uint32_t bytes = ld->bytes;
    if (bytes == 0)
        return;
    MP2_ASSERT(off + n <= (size_t)(ld->hi - ld->lo) * bytes);
    /* PE p, byte a: worked out once, then stepped (a division per piece cost more than the
     * piece) */
    uint32_t p = ld->lo + (uint32_t)(off / bytes), a = (uint32_t)(off % bytes);
    while (n) {
        if (a == 0 && n >= bytes) {
            /* whole PEs (a decoded chunk of the image): unit by unit */
            const uint32_t np = (uint32_t)(n / bytes);
            load_pes(ld, p, np, data);
            p += np;
            data += (size_t)np * bytes;
            n -= (size_t)np * bytes;
            continue;
        }
        uint32_t k = MP2_UNIT - (a & (MP2_UNIT - 1));
        if (k > bytes - a)
            k = bytes - a;
        if (k > n)
            k = (uint32_t)n;
        load_piece(ld, p, a, data, k);
        data += k;
        n -= k;
        a += k;
        if (a == bytes) {
            a = 0;
            p++;
        }
    }
}

void pe_load_image(mp2_pe *pe, const uint8_t *data, uint32_t pes, uint32_t bytes)
{
    MP2_ASSERT(pes <= pe->pes && bytes <= pe->pmem_bytes);
    pe_loader ld;
    pe_load_begin(&ld, pe, 0, pes, bytes);
    pe_load_put(&ld, 0, data, (size_t)pes * bytes);
}

/* m[p] = EXPR for every PE p of [p0, p1), with e = m[p] and x = X[p], counting the active
 * ones into lx->nact.  Full sub-chunks have a constant trip count and chunk-relative
 * pointers so that the loop vectorizes. */
#define MASK_LOOP(pe, p0, p1, lx, X, EXPR)                                                    \
    do {                                                                                      \
        uint32_t *m = (pe)->mask, n_ = 0, q_ = (p0);                                          \
        const uint32_t *X_ = (X);                                                             \
        for (; q_ + CHUNK <= (p1); q_ += CHUNK) {                                             \
            uint32_t t_[CHUNK], nc = 0;                                                       \
            uint32_t *const mc_ = m + q_;                                                     \
            const uint32_t *const xc_ = X_ + q_;                                              \
            for (uint32_t i = 0; i < CHUNK; i++) {                                            \
                const uint32_t e = mc_[i], x = xc_[i];                                        \
                (void)e, (void)x;                                                             \
                t_[i] = (EXPR);                                                               \
            }                                                                                 \
            for (uint32_t i = 0; i < CHUNK; i++) { /* through mc_: a vector loop */           \
                mc_[i] = t_[i];                                                               \
                nc += t_[i] & 1u;                                                             \
            }                                                                                 \
            n_ += nc;                                                                         \
        }                                                                                     \
        for (uint32_t p = q_; p < (p1); p++) {                                                \
            const uint32_t e = m[p], x = X_[p];                                               \
            (void)e, (void)x;                                                                 \
            const uint32_t v_ = (EXPR);                                                       \
            m[p] = v_;                                                                        \
            n_ += v_ & 1u;                                                                    \
        }                                                                                     \
        (lx)->nact = n_;                                                                      \
    } while (0)

void pe_update_mask(mp2_pe *pe)
{
    mp2_lane lx;
    MASK_LOOP(pe, 0, pe->pes, &lx, pe->mask, e);
    pe->nactive = lx.nact;
    pe->active_stale = 1;
}

uint32_t pe_count_active(const mp2_pe *pe, uint32_t p0, uint32_t p1)
{
    uint32_t n = 0;
    for (uint32_t p = p0; p < p1; p++)
        n += pe->mask[p] & 1u;
    return n;
}

uint32_t pe_or_active(const mp2_pe *pe, unsigned r, uint32_t p0, uint32_t p1)
{
    const uint32_t *M = pe->mask, *v = pe->reg + (size_t)r * pe->pes;
    uint32_t x = 0;
    for (uint32_t p = p0; p < p1; p++)
        x |= v[p] & (0u - (M[p] & 1u));
    return x;
}

void pe_note_active(mp2_pe *pe, uint32_t p0, uint32_t p1)
{
    const uint32_t *M = pe->mask;
    uint8_t *A = pe->active;
    for (uint32_t p = p0; p < p1; p++)
        A[p] = (uint8_t)(M[p] & 1u);
}

const uint8_t *pe_active(mp2_pe *pe)
{
    if (pe->active_stale) {
        /* through locals: a byte store may alias pe's own fields, which would be loaded
         * again for every PE and keep the loop scalar */
        const uint32_t *M = pe->mask, n = pe->pes;
        uint8_t *A = pe->active;
        for (uint32_t p = 0; p < n; p++)
            A[p] = (uint8_t)(M[p] & 1u);
        pe->active_stale = 0;
    }
    return pe->active;
}

/* dst[i] = active ? t[i] : dst[i] for one full sub-chunk (a constant trip count, so the
 * compiler vectorizes it under -O2's cheap cost model). */
static inline __attribute__((always_inline)) void blend(uint32_t *restrict dst,
                                                        const uint32_t *restrict t,
                                                        const uint32_t *restrict m)
{
    for (uint32_t i = 0; i < CHUNK; i++) {
        const uint32_t k = m[i];
        dst[i] = (t[i] & k) | (dst[i] & ~k);
    }
}

static inline float f32(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline uint32_t u32(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static inline int32_t i32(uint32_t u) { return (int32_t)u; }

/* GCC: the loop carries no dependence (each PE reads and writes its own word only, so a
 * destination that is also a source changes nothing); clang's hint warns where it cannot
 * vectorize (the fuzz builds), so clang checks the overlap itself. */
#if defined(__GNUC__) && !defined(__clang__)
#define LANE_IVDEP _Pragma("GCC ivdep")
#else
#define LANE_IVDEP
#endif

/* One full sub-chunk at q0 of an element-wise op: OUT[i] = EXPR (EW_LOOP). */
#define EW_CHUNK(OUT, LOAD_B, LOAD_C, EXPR)                                                   \
    {                                                                                         \
        const uint32_t *const Ac = A + q0;                                                    \
        const uint32_t *const Bc = B + q0;                                                    \
        const uint32_t *const Cc = C + q0;                                                    \
        (void)Bc, (void)Cc;                                                                   \
        LANE_IVDEP                                                                            \
        for (uint32_t i = 0; i < CHUNK; i++) {                                                \
            const uint32_t a = Ac[i];                                                         \
            LOAD_B;                                                                           \
            LOAD_C;                                                                           \
            (void)a;                                                                          \
            OUT[i] = (uint32_t)(EXPR);                                                        \
        }                                                                                     \
    }

/* The loop shared by every element-wise op: for each full sub-chunk of [p0, p1), EXPR with
 * a = rA, b = rB (or the immediate), c = rC, p = the PE number; written straight into rD
 * when every PE of the range is active, else into t[] and blended into rD under the E-bits.
 * PEs after the last full sub-chunk run the same expression one at a time. */
#define EW_LOOP(LOAD_B, LOAD_C, EXPR)                                                         \
    const mp2_insn *in = bent->in;                                                            \
    const int all = lx->nact == p1 - p0;                                                      \
    uint32_t *D = pe_col(pe, in->a[0]);                                                       \
    const uint32_t *A = pe_col(pe, in->a[1]);                                                 \
    const uint32_t *B = pe_col(pe, in->a[2]); /* unused slots are 0: a harmless r0 */         \
    const uint32_t *C = pe_col(pe, in->a[3]);                                                 \
    (void)A, (void)in;                                                                        \
    uint32_t q0 = p0;                                                                         \
    for (; all && q0 + CHUNK <= p1; q0 += CHUNK) {                                            \
        uint32_t *const Dc = D + q0;                                                          \
        EW_CHUNK(Dc, LOAD_B, LOAD_C, EXPR)                                                    \
    }                                                                                         \
    for (; q0 + CHUNK <= p1; q0 += CHUNK) {                                                   \
        uint32_t t[CHUNK];                                                                    \
        EW_CHUNK(t, LOAD_B, LOAD_C, EXPR)                                                     \
        blend(D + q0, t, pe->mask + q0);                                                      \
    }                                                                                         \
    for (; q0 < p1; q0++) {                                                                   \
        const uint32_t i = 0;                                                                 \
        const uint32_t *const Bc = B + q0;                                                    \
        const uint32_t *const Cc = C + q0;                                                    \
        (void)Bc, (void)Cc, (void)i;                                                          \
        const uint32_t a = A[q0];                                                             \
        LOAD_B;                                                                               \
        LOAD_C;                                                                               \
        (void)a;                                                                              \
        const uint32_t tv_ = (uint32_t)(EXPR);                                                \
        if (pe->mask[q0])                                                                     \
            D[q0] = tv_;                                                                      \
    }                                                                                         \
    return 0;

#define NOLOAD (void)0
#define B_REG const uint32_t b = Bc[i]
#define B_IMM const uint32_t b = imm
#define C_REG const uint32_t c = Cc[i]

#define KERNEL(name)                                                                          \
    static LANE_INLINE int k_##name(mp2_pe *pe, const mp2_bent *bent, uint32_t p0, uint32_t p1,           \
                        mp2_lane *lx)
#define OP_RR(name, expr)                                                                     \
    KERNEL(name) { EW_LOOP(NOLOAD, NOLOAD, expr) }
#define OP_RRR(name, expr)                                                                    \
    KERNEL(name) { EW_LOOP(B_REG, NOLOAD, expr) }
#define OP_RRI(name, expr)                                                                    \
    KERNEL(name)                                                                              \
    {                                                                                         \
        const uint32_t imm = bent->in->imm;                                                   \
        EW_LOOP(B_IMM, NOLOAD, expr)                                                          \
    }

/* ---- broadcast and identity ---- */
#define BCAST(name)                                                                           \
    KERNEL(name)                                                                              \
    {                                                                                         \
        const uint32_t v = bent->val;                                                         \
        EW_LOOP(NOLOAD, NOLOAD, v)                                                            \
    }
BCAST(li)
BCAST(lif)
BCAST(lis)

#define IDENT(name, expr)                                                                     \
    KERNEL(name)                                                                              \
    {                                                                                         \
        const uint32_t nx = pe->nx, base = pe->base;                                          \
        (void)nx;                                                                             \
        EW_LOOP(const uint32_t p = base + q0 + i, NOLOAD, expr)                               \
    }
IDENT(iproc, p)
IDENT(ixproc, p % nx)
IDENT(iyproc, p / nx)

/* ---- integer ALU ---- */
static inline uint32_t smin(uint32_t a, uint32_t b) { return i32(a) < i32(b) ? a : b; }
static inline uint32_t smax(uint32_t a, uint32_t b) { return i32(a) > i32(b) ? a : b; }
static inline uint32_t sra(uint32_t a, uint32_t b) { return (uint32_t)(i32(a) >> (b & 31)); }
static inline uint32_t sdiv(uint32_t a, uint32_t b)
{
    if (b == 0)
        return 0;
    if (a == 0x80000000u && b == 0xffffffffu)
        return a;
    return (uint32_t)(i32(a) / i32(b));
}
static inline uint32_t smod(uint32_t a, uint32_t b)
{
    if (b == 0 || (a == 0x80000000u && b == 0xffffffffu))
        return 0;
    return (uint32_t)(i32(a) % i32(b));
}

OP_RR(mov, a)
OP_RRR(add, a + b)
OP_RRR(sub, a - b)
OP_RRR(mul, a * b)
OP_RRR(and, a & b)
OP_RRR(or, a | b)
OP_RRR(xor, a ^ b)
OP_RRR(shl, a << (b & 31))
OP_RRR(shr, a >> (b & 31))
OP_RRR(sra, sra(a, b))
OP_RRR(min, smin(a, b))
OP_RRR(max, smax(a, b))
OP_RR(not, ~a)
OP_RR(neg, 0u - a)
OP_RR(abs, i32(a) < 0 ? 0u - a : a)
OP_RRI(addi, a + b)
OP_RRI(muli, a * b)
OP_RRI(andi, a & b)
OP_RRI(ori, a | b)
OP_RRI(shli, a << (b & 31))
OP_RRI(shri, a >> (b & 31))
OP_RRI(srai, sra(a, b))
OP_RRI(mini, smin(a, b))
OP_RRI(maxi, smax(a, b))

/* Divisions count the active PEs that divide by zero (before the quotient is written: the
 * divisor may be the destination). */
#define OP_DIV(name, fn)                                                                      \
    KERNEL(name)                                                                              \
    {                                                                                         \
        const uint32_t *Bd = pe_col(pe, bent->in->a[2]);                                      \
        uint64_t n = 0;                                                                       \
        for (uint32_t p = p0; p < p1; p++)                                                    \
            n += (uint64_t)(pe->mask[p] & (Bd[p] == 0));                                      \
        lx->div0 += n;                                                                        \
        EW_LOOP(B_REG, NOLOAD, fn(a, b))                                                      \
    }
#define OP_DIVI(name, fn)                                                                     \
    KERNEL(name)                                                                              \
    {                                                                                         \
        const uint32_t imm = bent->in->imm;                                                   \
        if (imm == 0)                                                                         \
            lx->div0 += lx->nact;                                                             \
        EW_LOOP(B_IMM, NOLOAD, fn(a, b))                                                      \
    }
OP_DIV(div, sdiv)
OP_DIV(mod, smod)
OP_DIVI(divi, sdiv)
OP_DIVI(modi, smod)

/* ---- compares and select ---- */
OP_RRR(eq, a == b)
OP_RRR(ne, a != b)
OP_RRR(lt, i32(a) < i32(b))
OP_RRR(le, i32(a) <= i32(b))
OP_RRR(gt, i32(a) > i32(b))
OP_RRR(ge, i32(a) >= i32(b))
OP_RRI(eqi, a == b)
OP_RRI(nei, a != b)
OP_RRI(lti, i32(a) < i32(b))
OP_RRI(lei, i32(a) <= i32(b))
OP_RRI(gti, i32(a) > i32(b))
OP_RRI(gei, i32(a) >= i32(b))

KERNEL(sel) { EW_LOOP(B_REG, C_REG, a != 0 ? b : c) }

/* ---- f32 ---- */
OP_RRR(fadd, u32(f32(a) + f32(b)))
OP_RRR(fsub, u32(f32(a) - f32(b)))
OP_RRR(fmul, u32(f32(a) * f32(b)))
OP_RRR(fdiv, u32(f32(a) / f32(b)))
OP_RR(fsqrt, u32(sqrtf(f32(a))))
OP_RRR(fmin, isa_fmin(a, b))
OP_RRR(fmax, isa_fmax(a, b))
OP_RR(fneg, a ^ 0x80000000u)
OP_RR(fabs, a & 0x7fffffffu)
OP_RRI(faddi, u32(f32(a) + f32(b)))
OP_RRI(fmuli, u32(f32(a) * f32(b)))
OP_RRR(feq, f32(a) == f32(b))
OP_RRR(flt, f32(a) < f32(b))
OP_RRR(fle, f32(a) <= f32(b))
OP_RR(itof, u32((float)i32(a)))

/* f32 to int32 with a rounding mode: nan gives 0, out of range saturates.  Without libm's
 * rounding functions and with every decision made on bits, so that each mode's loop
 * vectorizes (a float comparison under a condition would keep it scalar): a float of
 * magnitude 2^31 or more (or an infinity or nan) gives its saturated value; any other is
 * converted truncated, t, the rest r = f - t being exact (|f| < 2^23: f's fraction bits;
 * larger floats are whole, r = 0), and t moves one away from zero where the mode says.
 * Nearest is ties to even, the host's default mode.  -2^31 itself saturates to itself. */
static inline uint32_t ftoi_big(uint32_t a)
{
    return (a & 0x7fffffffu) >= 0x4f000000u; /* |f| >= 2^31, inf, nan */
}

static inline uint32_t ftoi_saturated(uint32_t a)
{
    const uint32_t nan = (a & 0x7fffffffu) > 0x7f800000u;
    return nan ? 0 : (a >> 31) ? 0x80000000u : 0x7fffffffu;
}

/* a's saturated value if it is big, else v: a select by mask, so that the compiler need not
 * branch around the float arithmetic that made v */
static inline uint32_t ftoi_pick(uint32_t a, uint32_t v)
{
    const uint32_t big = 0u - ftoi_big(a);
    return (big & ftoi_saturated(a)) | (~big & v);
}

/* The truncated value of a in range, and the bits of the rest. */
static inline int32_t ftoi_trunc(uint32_t a, uint32_t *rest)
{
    const float c = f32(a & (ftoi_big(a) - 1u)); /* 0 if big */
    const int32_t t = (int32_t)c;
    *rest = u32(c - (float)t);
    return t;
}

static inline uint32_t ftoi_zero(uint32_t a)
{
    uint32_t r;
    const int32_t t = ftoi_trunc(a, &r);
    return ftoi_pick(a, (uint32_t)t);
}

static inline uint32_t ftoi_down(uint32_t a)
{
    uint32_t r;
    const int32_t t = ftoi_trunc(a, &r);
    const uint32_t below = (r >> 31) & ((r & 0x7fffffffu) != 0); /* r < 0 */
    return ftoi_pick(a, (uint32_t)t - below);
}

static inline uint32_t ftoi_up(uint32_t a)
{
    uint32_t r;
    const int32_t t = ftoi_trunc(a, &r);
    const uint32_t above = ((r >> 31) ^ 1u) & ((r & 0x7fffffffu) != 0); /* r > 0 */
    return ftoi_pick(a, (uint32_t)t + above);
}

static inline uint32_t ftoi_nearest(uint32_t a)
{
    uint32_t r;
    const int32_t t = ftoi_trunc(a, &r);
    /* |r| > 0.5 (0x3f000000), or a tie (|r| = 0.5) at an odd t; on r's bits as they are,
     * positive then negative, since a mask of the sign would read as fabsf */
    const uint32_t more = ((r > 0x3f000000u) & (r < 0x80000000u)) | (r > 0xbf000000u);
    const uint32_t tie = (r == 0x3f000000u) | (r == 0xbf000000u);
    const uint32_t away = more | (tie & (uint32_t)t & 1u);
    const uint32_t neg = 0u - (r >> 31); /* all ones if r < 0: step -away */
    return ftoi_pick(a, (uint32_t)t + ((away ^ neg) - neg));
}

KERNEL(ftoi)
{
    switch ((mp2_round)bent->in->a[2]) {
    case RND_ZERO: { EW_LOOP(NOLOAD, NOLOAD, ftoi_zero(a)) }
    case RND_DOWN: { EW_LOOP(NOLOAD, NOLOAD, ftoi_down(a)) }
    case RND_UP: { EW_LOOP(NOLOAD, NOLOAD, ftoi_up(a)) }
    default: { EW_LOOP(NOLOAD, NOLOAD, ftoi_nearest(a)) }
    }
}

/* ---- PE memory ---- */

static int mem_fault(mp2_sim *s, uint32_t p, uint32_t addr, unsigned width)
{
    return sim_fault(s, "PE %u: %u-byte access at address %u is outside PE memory (%u bytes)",
                     s->pe.base + p, width, addr, s->pe.pmem_bytes);
}

static uint32_t first_active(const mp2_pe *pe)
{
    for (uint32_t p = 0; p < pe->pes; p++)
        if (pe->mask[p])
            return p;
    return pe->pes;
}

/* A store's bytes into PE p at a, the units it writes into materialised (the slow path of
 * an access that straddles two units). */
static void put_bytes(mp2_pe *pe, uint32_t p, uint32_t a, uint32_t v, unsigned width)
{
    uint8_t b[4];
    memcpy(b, &v, sizeof b);
    for (unsigned i = 0; i < width; i++)
        *pe_byte(pe, p, a + i) = b[i];
}

static uint32_t get_bytes(const mp2_pe *pe, uint32_t p, uint32_t a, unsigned width)
{
    uint32_t v = 0;
    pe_read(pe, p, a, &v, width);
    return v;
}

/* Direct access: the same address (bent->val, checked at issue) on every active PE. */
static int direct(mp2_pe *pe, const mp2_bent *bent, uint32_t p0, uint32_t p1, mp2_lane *lx,
                  unsigned width, int store)
{
    const uint32_t addr = bent->val, top = addr + width;
    const uint32_t u0 = addr >> MP2_UNIT_SHIFT, u1 = (top - 1) >> MP2_UNIT_SHIFT;
    uint32_t *R = pe_col(pe, bent->in->a[0]);
    const uint32_t *M = pe->mask;
    uint32_t *hw = pe->hw;
    if (store && (pe_uniform_unit(pe, u0) || pe_uniform_unit(pe, u1))) {
        if (p0 == 0 && p1 == pe->pes && lx->nact == pe->pes) {
            /* every PE of the array: one value stays uniform */
            uint32_t v = bent->usrc ? bent->uval : R[0];
            int same = 1;
            for (uint32_t p = 0; p < p1 && same && !bent->usrc; p++)
                same = ((R[p] ^ v) & (0xffffffffu >> (32 - 8 * width))) == 0;
            if (same) {
                pe_write_all(pe, addr, &v, width);
                for (uint32_t p = p0; p < p1; p++)
                    hw[p] = hw[p] < top ? top : hw[p];
                return 0;
            }
        }
        if (pe_uniform_unit(pe, u0))
            need_unit(lx, u0);
        if (pe_uniform_unit(pe, u1))
            need_unit(lx, u1);
        return LANE_GROW;
    }
    /* One loop per width and direction: each access is a single load or store. */
#define DIR_LOOP(BODY)                                                                        \
    for (uint32_t p = p0; p < p1; p++) {                                                      \
        if (!M[p])                                                                            \
            continue;                                                                         \
        BODY;                                                                                 \
        if (hw[p] < top)                                                                      \
            hw[p] = top;                                                                      \
    }
    if (pe_straddles(addr, width)) {
        if (store)
            DIR_LOOP(put_bytes(pe, p, addr, bent->usrc ? bent->uval : R[p], width))
        else
            DIR_LOOP(R[p] = get_bytes(pe, p, addr, width))
        return 0;
    }
    const mp2_memunit *un = &pe->unit[u0];
    uint8_t *mem = un->base + (addr & (MP2_UNIT - 1));
    if (!store && un->stride == 0) {
        /* a uniform unit: one value for every PE */
        uint32_t v = 0;
        memcpy(&v, mem, width);
        DIR_LOOP(R[p] = v)
        return 0;
    }
#define Q (mem + (size_t)p * MP2_UNIT)
    if (store && bent->usrc) {
        /* the value is the same on every PE */
        const uint32_t v = bent->uval;
        switch (width) {
        case 1: DIR_LOOP(*Q = (uint8_t)v) break;
        case 2: DIR_LOOP(uint16_t h = (uint16_t)v; memcpy(Q, &h, 2)) break;
        default: DIR_LOOP(memcpy(Q, &v, 4)) break;
        }
    } else if (store) {
        switch (width) {
        case 1: DIR_LOOP(*Q = (uint8_t)R[p]) break;
        case 2: DIR_LOOP(uint16_t v = (uint16_t)R[p]; memcpy(Q, &v, 2)) break;
        default: DIR_LOOP(memcpy(Q, &R[p], 4)) break;
        }
    } else {
        switch (width) {
        case 1: DIR_LOOP(R[p] = *Q) break;
        case 2: DIR_LOOP(uint16_t v; memcpy(&v, Q, 2); R[p] = v) break;
        default: DIR_LOOP(memcpy(&R[p], Q, 4)) break;
        }
    }
#undef Q
#undef DIR_LOOP
    return 0;
}

/* One PE's indirect load of width bytes at addr (inside PE memory) into R[p]. */
static inline void load_one(const mp2_pe *pe, uint32_t p, uint32_t addr, unsigned width,
                            uint32_t *R)
{
    uint32_t v = 0;
    if (pe_straddles(addr, width))
        pe_read(pe, p, addr, &v, width);
    else
        memcpy(&v, pe_byte(pe, p, addr), width);
    R[p] = v;
    if (pe->hw[p] < addr + width)
        pe->hw[p] = addr + width;
}

#if defined(__x86_64__) && defined(__GNUC__) && defined(__has_attribute)
#if __has_attribute(target)
#define LANE_GATHER 1
#endif
#endif
#ifdef LANE_GATHER
#include <immintrin.h>
#include <stddef.h>
_Static_assert(sizeof(mp2_memunit) == 16 && offsetof(mp2_memunit, stride) == 8,
               "the gather reads unit strides as every fourth 32-bit word from the third");

/* Whether gather_load may run: an AVX2 host, and every byte of the shadow at a 32-bit
 * offset. */
static int gather_ok(const mp2_pe *pe)
{
    return (uint64_t)pe->units * MP2_UNIT <= 0x7fffffffu &&
           __builtin_cpu_supports("avx2");
}

/* Whether perm_load may run: an AVX-512 host. */
static int perm_ok(void)
{
    return __builtin_cpu_supports("avx512f");
}

/* gather_load's 4-byte loads when every active address lies in [lo, hi], hi - lo < 1024,
 * all of them lo modulo 4 and every unit there uniform: the table (up to 256 words of the
 * shadow from lo) held in sixteen vector registers and each lane's word picked by
 * permutes, sixteen PEs at a time, instead of gathered from memory.  The same words and
 * high-water marks. */
__attribute__((target("avx512f"))) static void perm_load(mp2_pe *pe, uint32_t p0, uint32_t p1,
                                                      const uint32_t *A, uint32_t imm,
                                                      uint32_t *R, uint32_t lo, uint32_t hi)
{
    const uint32_t *M = pe->mask;
    uint32_t *hw = pe->hw;
    const uint32_t words = (hi - lo) / 4 + 1; /* <= 256 */
    const uint8_t *tab = pe->shadow + lo;
    __m512i T[16];
    for (uint32_t k = 0; k < 16; k++) {
        const uint32_t left = words > 16 * k ? words - 16 * k : 0;
        const __mmask16 lm = left >= 16 ? (__mmask16)0xffff : (__mmask16)((1u << left) - 1);
        T[k] = _mm512_maskz_loadu_epi32(lm, tab + 64 * k);
    }
    /* a lane's word index (rA + imm - lo) / 4, its high-water mark rA + imm + 4 */
    const __m512i vlo = _mm512_set1_epi32((int)(lo - imm)), vtop = _mm512_set1_epi32((int)(imm + 4));
    const __m512i b5 = _mm512_set1_epi32(32), b6 = _mm512_set1_epi32(64),
                  b7 = _mm512_set1_epi32(128);
    for (uint32_t p = p0; p < p1; p += 16) {
        const __mmask16 in = p + 16 <= p1 ? (__mmask16)0xffff
                                          : (__mmask16)((1u << (p1 - p)) - 1);
        const __m512i m = _mm512_maskz_loadu_epi32(in, M + p);
        const __mmask16 k = _mm512_test_epi32_mask(m, m);
        if (!k)
            continue;
        const __m512i a = _mm512_maskz_loadu_epi32(k, A + p);
        const __m512i idx = _mm512_srli_epi32(_mm512_sub_epi32(a, vlo), 2);
        const __m512i r0 = _mm512_permutex2var_epi32(T[0], idx, T[1]);
        const __m512i r1 = _mm512_permutex2var_epi32(T[2], idx, T[3]);
        const __m512i r2 = _mm512_permutex2var_epi32(T[4], idx, T[5]);
        const __m512i r3 = _mm512_permutex2var_epi32(T[6], idx, T[7]);
        const __m512i r4 = _mm512_permutex2var_epi32(T[8], idx, T[9]);
        const __m512i r5 = _mm512_permutex2var_epi32(T[10], idx, T[11]);
        const __m512i r6 = _mm512_permutex2var_epi32(T[12], idx, T[13]);
        const __m512i r7 = _mm512_permutex2var_epi32(T[14], idx, T[15]);
        const __mmask16 k5 = _mm512_test_epi32_mask(idx, b5), k6 = _mm512_test_epi32_mask(idx, b6),
                        k7 = _mm512_test_epi32_mask(idx, b7);
        const __m512i s0 = _mm512_mask_blend_epi32(k5, r0, r1), s1 = _mm512_mask_blend_epi32(k5, r2, r3);
        const __m512i s2 = _mm512_mask_blend_epi32(k5, r4, r5), s3 = _mm512_mask_blend_epi32(k5, r6, r7);
        const __m512i t0 = _mm512_mask_blend_epi32(k6, s0, s1), t1 = _mm512_mask_blend_epi32(k6, s2, s3);
        _mm512_mask_storeu_epi32(R + p, k, _mm512_mask_blend_epi32(k7, t0, t1));
        const __m512i h = _mm512_maskz_loadu_epi32(k, hw + p);
        _mm512_mask_storeu_epi32(hw + p, k, _mm512_max_epu32(h, _mm512_add_epi32(a, vtop)));
    }
}

/* gather_load's first pass over PEs [p0, p1), whole eights: the lowest and highest active
 * address rA + imm (lo > hi when none is active) and, with bits, the OR and the AND of them
 * (else bor = 0, band = ~0).  Inlined with bits a constant, so that without it the loop does
 * not work them out. */
__attribute__((target("avx2"))) static inline __attribute__((always_inline)) void
addr_span(const uint32_t *M, const uint32_t *A, __m256i vimm, uint32_t p0, uint32_t p1,
          int bits, uint32_t *lo, uint32_t *hi, uint32_t *bor, uint32_t *band)
{
    const __m256i ones = _mm256_set1_epi32(-1);
    __m256i vlo = ones, vhi = _mm256_setzero_si256(), vor = vhi, vand = ones;
    for (uint32_t p = p0; p + 8 <= p1; p += 8) {
        const __m256i m = _mm256_loadu_si256((const __m256i *)(const void *)(M + p));
        const __m256i a =
            _mm256_add_epi32(_mm256_loadu_si256((const __m256i *)(const void *)(A + p)), vimm);
        const __m256i off = _mm256_xor_si256(m, ones); /* inactive lanes */
        vlo = _mm256_min_epu32(vlo, _mm256_or_si256(a, off));
        vhi = _mm256_max_epu32(vhi, _mm256_and_si256(a, m));
        if (bits) {
            vor = _mm256_or_si256(vor, _mm256_and_si256(a, m));
            vand = _mm256_and_si256(vand, _mm256_or_si256(a, off));
        }
    }
    uint32_t los[8], his[8], ors[8], ands[8];
    _mm256_storeu_si256((__m256i *)(void *)los, vlo);
    _mm256_storeu_si256((__m256i *)(void *)his, vhi);
    _mm256_storeu_si256((__m256i *)(void *)ors, vor);
    _mm256_storeu_si256((__m256i *)(void *)ands, vand);
    *lo = UINT32_MAX;
    *hi = 0;
    *bor = 0;
    *band = UINT32_MAX;
    for (int i = 0; i < 8; i++) {
        *lo = los[i] < *lo ? los[i] : *lo;
        *hi = his[i] > *hi ? his[i] : *hi;
        *bor |= ors[i];
        *band &= ands[i];
    }
}

/* An indirect load of width 1 or 4 from uniform units (a table every PE holds alike, kept
 * once in the shadow) on PEs [p0, p1), eight PEs at a time: each lane's unit stride (0
 * uniform, MP2_UNIT materialised) gathered from the unit table (not when every unit between
 * the lowest and highest active address is uniform), then the values from the shadow; a byte
 * comes from the aligned 32-bit word holding it, which never leaves its unit, and a word that
 * straddles two units is loaded one PE at a time.  At the first eight with
 * a lane in a materialised unit it stops (before touching them) and returns their first
 * PE: one miss per PE in the host's memory, those the one-PE loop overlaps better than a
 * gather does.  Else it returns p1.  The same bytes as the one-PE loop, the same
 * high-water marks. */
__attribute__((target("avx2"))) static uint32_t gather_load(mp2_pe *pe, uint32_t p0, uint32_t p1,
                                                        const uint32_t *A, uint32_t imm,
                                                        uint32_t *R, unsigned width)
{
    const uint32_t *M = pe->mask;
    uint32_t *hw = pe->hw;
    const int *strides = (const int *)(const void *)pe->unit + 2;
    const int *shadow = (const int *)(const void *)pe->shadow;
    const __m256i vimm = _mm256_set1_epi32((int)imm), vofs = _mm256_set1_epi32(MP2_UNIT - 1);
    const __m256i zero = _mm256_setzero_si256();
    const __m256i vw = _mm256_set1_epi32((int)width);
    const __m256i lim = _mm256_set1_epi32(MP2_UNIT - (int)width); /* in-unit offsets that fit */
    const __m256i low = width == 1 ? _mm256_set1_epi32(~3) : _mm256_set1_epi32(-1);
    const __m256i keep = width == 1 ? _mm256_set1_epi32(0xff) : _mm256_set1_epi32(-1);
    /* the lowest and highest active address (when every unit between them is uniform, no
     * lane's unit need be looked at), and for perm_load the bits every address has set and
     * those any has */
    const int perm = width == 4 && perm_ok();
    uint32_t lo, hi, bor, band;
    if (perm)
        addr_span(M, A, vimm, p0, p1, 1, &lo, &hi, &bor, &band);
    else
        addr_span(M, A, vimm, p0, p1, 0, &lo, &hi, &bor, &band);
    int uniform = lo <= hi;
    for (uint32_t u = lo >> MP2_UNIT_SHIFT; uniform && u <= (hi + width - 1) >> MP2_UNIT_SHIFT; u++)
        uniform = pe_uniform_unit(pe, u);
    /* a table of at most 256 words, every address on the same word boundary as lo (the
     * lanes past the last multiple of 8 are not in bor, band, lo, hi: only whole ranges) */
    if (perm && uniform && hi - lo < 1024 && ((bor ^ band) & 3) == 0 && (p1 - p0) % 8 == 0) {
        perm_load(pe, p0, p1, A, imm, R, lo, hi);
        return p1;
    }
    uint32_t p = p0;
    for (; p + 8 <= p1; p += 8) {
        __m256i m = _mm256_loadu_si256((const __m256i *)(const void *)(M + p));
        if (_mm256_testz_si256(m, m))
            continue;
        const __m256i a = _mm256_add_epi32(_mm256_loadu_si256((const __m256i *)(const void *)(A + p)), vimm);
        const __m256i u = _mm256_srli_epi32(a, MP2_UNIT_SHIFT);
        const __m256i off = _mm256_and_si256(a, vofs);
        /* lanes whose access straddles two units: one PE at a time below */
        const __m256i split = _mm256_and_si256(m, _mm256_cmpgt_epi32(off, lim));
        m = _mm256_andnot_si256(split, m);
        if (!uniform) {
            const __m256i str = _mm256_mask_i32gather_epi32(zero, strides,
                                                            _mm256_slli_epi32(u, 2), m, 4);
            if (!_mm256_testz_si256(str, str))
                return p; /* a lane in a materialised unit */
        }
        const __m256i wo = _mm256_and_si256(off, low);
        const __m256i is = _mm256_add_epi32(_mm256_slli_epi32(u, MP2_UNIT_SHIFT), wo);
        __m256i v = _mm256_mask_i32gather_epi32(zero, shadow, is, m, 1);
        if (width == 1)
            v = _mm256_srlv_epi32(v, _mm256_slli_epi32(_mm256_and_si256(off, _mm256_set1_epi32(3)), 3));
        v = _mm256_and_si256(v, keep);
        __m256i *rp = (__m256i *)(void *)(R + p), *hp = (__m256i *)(void *)(hw + p);
        _mm256_storeu_si256(rp, _mm256_blendv_epi8(_mm256_loadu_si256(rp), v, m));
        const __m256i h = _mm256_loadu_si256(hp);
        _mm256_storeu_si256(hp, _mm256_blendv_epi8(h, _mm256_max_epu32(h, _mm256_add_epi32(a, vw)), m));
        if (!_mm256_testz_si256(split, split)) {
            const uint32_t bits = (uint32_t)_mm256_movemask_ps(_mm256_castsi256_ps(split));
            for (uint32_t b = bits; b; b &= b - 1) {
                const uint32_t q = p + (uint32_t)__builtin_ctz(b);
                load_one(pe, q, A[q] + imm, width, R);
            }
        }
    }
    return p;
}
#endif

/* Indirect access: each active PE at rA + imm.  The first active PE of the range whose
 * address is outside PE memory makes it a LANE_FAULT (nothing done); a store into a uniform
 * unit a LANE_GROW (nothing done; lx->need says which units). */
static int indirect(mp2_pe *pe, const mp2_bent *bent, uint32_t p0, uint32_t p1,
                    mp2_lane *lx, unsigned width, int store)
{
    if (bent->uaddr)
        return direct(pe, bent, p0, p1, lx, width, store); /* checked at issue */
    const mp2_insn *in = bent->in;
    const uint32_t B = pe->pmem_bytes;
    const uint32_t *A = pe_col(pe, in->a[1]);
    const uint32_t *M = pe->mask;
    const uint32_t imm = in->imm;
    const mp2_memunit *U = pe->unit;
    /* any active PE outside PE memory? (a loop without exits: it vectorizes) */
    uint32_t bad = B < width ? 1 : 0;
    const uint32_t lim = B - width;
    for (uint32_t p = p0; p < p1 && !bad; p += CHUNK) {
        const uint32_t q1 = p + CHUNK < p1 ? p + CHUNK : p1;
        for (uint32_t q = p; q < q1; q++)
            bad |= M[q] & (0u - (uint32_t)(A[q] + imm > lim));
    }
    if (bad) {
        for (uint32_t p = p0; p < p1; p++) {
            uint64_t end = (uint64_t)(uint32_t)(A[p] + imm) + width;
            if (M[p] && end > B) {
                lx->fpe = p;
                lx->faddr = A[p] + imm;
                lx->fwidth = width;
                return LANE_FAULT;
            }
        }
    }
    if (store) {
        for (uint32_t p = p0; p < p1 && lx->nneed < LANE_NEED; p++) {
            if (!M[p])
                continue;
            const uint32_t a = A[p] + imm, u0 = a >> MP2_UNIT_SHIFT;
            const uint32_t u1 = (a + width - 1) >> MP2_UNIT_SHIFT;
            if (U[u0].stride == 0)
                need_unit(lx, u0);
            if (U[u1].stride == 0)
                need_unit(lx, u1);
        }
        if (lx->nneed)
            return LANE_GROW;
    }
    uint32_t *R = pe_col(pe, in->a[0]);
#ifdef LANE_GATHER
    if (!store && width != 2 && gather_ok(pe)) {
        p0 = gather_load(pe, p0, p1, A, imm, R, width);
        if (p0 == p1)
            return 0;
    }
#endif
    /* One loop per width and direction, so each access is a single load or store, with the
     * memory of PE p + AHEAD prefetched when its unit is materialised: the accesses of
     * different PEs are independent and miss the host caches. */
    enum { AHEAD = 32 };
    const uint32_t units = pe->units;
    uint32_t *hw = pe->hw;
#define IND_LOOP(RW, BODY, SLOW)                                                              \
    for (uint32_t p = p0; p < p1; p++) {                                                      \
        if (RW && p + AHEAD < p1) {                                                           \
            const uint32_t an = A[p + AHEAD] + imm, ui = an >> MP2_UNIT_SHIFT;                \
            if (ui < units && U[ui].stride)                                                   \
                __builtin_prefetch(U[ui].base + (size_t)(p + AHEAD) * MP2_UNIT +              \
                                       (an & (MP2_UNIT - 1)), RW);                            \
        }                                                                                     \
        if (!M[p])                                                                            \
            continue;                                                                         \
        const uint32_t addr = A[p] + imm;                                                     \
        if (width > 1 && pe_straddles(addr, width)) {                                         \
            SLOW;                                                                             \
        } else {                                                                              \
            const mp2_memunit *un = &U[addr >> MP2_UNIT_SHIFT];                                  \
            uint8_t *q = un->base + (size_t)p * un->stride + (addr & (MP2_UNIT - 1));         \
            BODY;                                                                             \
        }                                                                                     \
        if (hw[p] < addr + width)                                                             \
            hw[p] = addr + width;                                                             \
    }
    if (store && bent->usrc) {
        const uint32_t v = bent->uval;
        switch (width) {
        case 1: IND_LOOP(1, *q = (uint8_t)v, (void)0) break;
        case 2: IND_LOOP(1, uint16_t h = (uint16_t)v; memcpy(q, &h, 2),
                         put_bytes(pe, p, addr, v, 2)) break;
        default: IND_LOOP(1, memcpy(q, &v, 4), put_bytes(pe, p, addr, v, 4)) break;
        }
    } else if (store) {
        switch (width) {
        case 1: IND_LOOP(1, *q = (uint8_t)R[p], (void)0) break;
        case 2: IND_LOOP(1, uint16_t v = (uint16_t)R[p]; memcpy(q, &v, 2),
                         put_bytes(pe, p, addr, R[p], 2)) break;
        default: IND_LOOP(1, memcpy(q, &R[p], 4), put_bytes(pe, p, addr, R[p], 4)) break;
        }
    } else {
        switch (width) {
        case 1: IND_LOOP(0, R[p] = *q, (void)0) break;
        case 2: IND_LOOP(0, uint16_t v; memcpy(&v, q, 2); R[p] = v,
                         R[p] = get_bytes(pe, p, addr, 2)) break;
        default: IND_LOOP(0, memcpy(&R[p], q, 4), R[p] = get_bytes(pe, p, addr, 4)) break;
        }
    }
#undef IND_LOOP
    return 0;
}

#define MEM(name, kind, width, store)                                                         \
    KERNEL(name) { return direct(pe, bent, p0, p1, lx, width, store); }
#define MEMX(name, width, store)                                                              \
    KERNEL(name) { return indirect(pe, bent, p0, p1, lx, width, store); }
MEM(ld8, direct, 1, 0)
MEM(ld16, direct, 2, 0)
MEM(ld32, direct, 4, 0)
MEM(st8, direct, 1, 1)
MEM(st16, direct, 2, 1)
MEM(st32, direct, 4, 1)
MEMX(ldx8, 1, 0)
MEMX(ldx16, 2, 0)
MEMX(ldx32, 4, 0)
MEMX(stx8, 1, 1)
MEMX(stx16, 2, 1)
MEMX(stx32, 4, 1)

/* ---- enable stack ----
 * The depth and the kind of each level are the same on every PE: pe_prepare moves them at
 * issue and records in bent->level the depth the instruction works at; the lanes keep the
 * saved E-bits of level L at saved + (L - 1) * pes. */

static uint32_t *saved_at(mp2_pe *pe, uint32_t level)
{
    return pe->saved + (size_t)(level - 1) * pe->pes;
}

KERNEL(if)
{
    uint32_t *sv = saved_at(pe, bent->level);
    memcpy(sv + p0, pe->mask + p0, (p1 - p0) * sizeof *sv);
    if (bent->usrc) {
        /* the condition is the same on every PE: E stays or clears */
        const uint32_t keep = 0u - (uint32_t)(bent->uval != 0);
        MASK_LOOP(pe, p0, p1, lx, pe->mask, e & keep);
        return 0;
    }
    const uint32_t *A = pe_col(pe, bent->in->a[0]);
    MASK_LOOP(pe, p0, p1, lx, A, e & (0u - (uint32_t)(x != 0)));
    return 0;
}

KERNEL(else)
{
    const uint32_t *sv = saved_at(pe, bent->level);
    MASK_LOOP(pe, p0, p1, lx, sv, x & ~e);
    return 0;
}

KERNEL(endif)
{
    const uint32_t *sv = saved_at(pe, bent->level);
    MASK_LOOP(pe, p0, p1, lx, sv, x);
    return 0;
}

KERNEL(all)
{
    uint32_t *sv = saved_at(pe, bent->level);
    memcpy(sv + p0, pe->mask + p0, (p1 - p0) * sizeof *sv);
    memset(pe->mask + p0, 0xff, (p1 - p0) * sizeof *pe->mask);
    lx->nact = p1 - p0;
    return 0;
}

KERNEL(endall)
{
    const uint32_t *sv = saved_at(pe, bent->level);
    MASK_LOOP(pe, p0, p1, lx, sv, x);
    return 0;
}

static int check_top(mp2_sim *s, int want_if, const char *what)
{
    mp2_pe *pe = &s->pe;
    if (pe->depth == 0)
        return sim_fault(s, "%s with an empty enable stack", what);
    if ((int)(pe->kinds & 1) != want_if)
        return sim_fault(s, "%s closes an open %s", what, want_if ? "all" : "if");
    return 0;
}

/* ---- the two parts of a PE-unit instruction ---- */

/* Bytes a direct (ld/st) instruction accesses; 0 for every other one. */
static unsigned direct_width(mp2_opcode op)
{
    switch (op) {
    case OP_ld8: case OP_st8: return 1;
    case OP_ld16: case OP_st16: return 2;
    case OP_ld32: case OP_st32: return 4;
    default: return 0;
    }
}

/* Bytes an indirect (ldx/stx) instruction accesses; 0 for every other one. */
static unsigned mem_x_width(mp2_opcode op)
{
    switch (op) {
    case OP_ldx8: case OP_stx8: return 1;
    case OP_ldx16: case OP_stx16: return 2;
    case OP_ldx32: case OP_stx32: return 4;
    default: return 0;
    }
}

int pe_prepare(mp2_sim *s, const mp2_insn *in, mp2_bent *b)
{
    mp2_pe *pe = &s->pe;
    memset(b, 0, sizeof *b);
    b->in = in;
    b->kind = BENT_OP;
    b->level = pe->depth;
    switch (in->op) {
    case OP_li:
    case OP_lif:
        b->val = in->imm;
        return 0;
    case OP_lis:
        b->val = s->acu.s[in->a[1]];
        return 0;
    case OP_ld8: case OP_ld16: case OP_ld32: case OP_st8: case OP_st16: case OP_st32: {
        const unsigned width = direct_width((mp2_opcode)in->op);
        b->val = s->acu.s[in->a[1]] + in->imm;
        if ((uint64_t)b->val + width > pe->pmem_bytes)
            return 1; /* faults unless no PE is active: decided on the whole array */
        return 0;
    }
    case OP_if:
    case OP_all:
        if (pe->depth >= MP2_ENABLE_DEPTH)
            return sim_fault(s, "enable stack overflow (more than %d nested if/all)",
                             MP2_ENABLE_DEPTH);
        pe->kinds = (pe->kinds << 1) | (uint64_t)(in->op == OP_if);
        b->level = ++pe->depth;
        return 0;
    case OP_else:
        return check_top(s, 1, "else");
    case OP_endif:
    case OP_endall:
        if (check_top(s, in->op == OP_endif, in->op == OP_endif ? "endif" : "endall") != 0)
            return -1;
        pe->kinds >>= 1;
        pe->depth--;
        return 0;
    default:
        return 0;
    }
}

/* BENT_FILL: register b->reg = b->val on every PE of the range. */
static void fill(mp2_pe *pe, const mp2_bent *b, uint32_t p0, uint32_t p1)
{
    uint32_t *D = pe_col(pe, b->reg);
    const uint32_t v = b->val;
    for (uint32_t p = p0; p < p1; p++)
        D[p] = v;
}

LANE_CLONES int pe_kernel(mp2_pe *pe, const mp2_bent *b, uint32_t p0, uint32_t p1,
                          mp2_lane *lx)
{
    switch (b->kind) {
    case BENT_FILL:
        fill(pe, b, p0, p1);
        return 0;
    case BENT_SKIP:
        lx->div0 += b->div0 ? lx->nact : 0;
        return 0;
    case BENT_SETV:
        lx->div0 += b->div0 ? lx->nact : 0;
        return k_li(pe, b, p0, p1, lx); /* rD = val where E */
    case BENT_HW: {
        const uint32_t top = b->val + direct_width((mp2_opcode)b->in->op) +
                             mem_x_width((mp2_opcode)b->in->op);
        for (uint32_t p = p0; p < p1; p++)
            if (pe->mask[p] && pe->hw[p] < top)
                pe->hw[p] = top;
        return 0;
    }
    default:
        break;
    }
    switch (b->in->op) {
#define ISA(name, fmt, unit, cls, sem) ISA_LANE_##unit(name)
#define ISA_LANE_PE(name)                                                                     \
    case OP_##name:                                                                           \
        return k_##name(pe, b, p0, p1, lx);
#define ISA_LANE_ACU(name)
#define ISA_LANE_XNET(name)
#define ISA_LANE_ROUTER(name)
#define ISA_LANE_REDUCE(name)
#include "mp2/isa.def"
    default:
        MP2_ASSERT(0 && "not a PE-unit instruction");
        return 0;
    }
}

int pe_is_elementwise(mp2_opcode op)
{
    if (mp2_ops[op].unit != UNIT_PE)
        return 0;
    switch (mp2_ops[op].cls) {
    case CLASS_IALU: case CLASS_IMUL: case CLASS_IDIV: case CLASS_FADD: case CLASS_FMUL:
    case CLASS_FDIV: case CLASS_FSQRT: case CLASS_CONV:
        return 1;
    default:
        return 0;
    }
}

uint32_t pe_uniform_value(const mp2_bent *b, const uint32_t *val, uint64_t *div0)
{
    /* the instruction's own lane part on a one-PE array whose registers hold val */
    uint32_t reg[MP2_NREGS], mask = 0xffffffffu;
    memcpy(reg, val, sizeof reg);
    mp2_pe one;
    memset(&one, 0, sizeof one);
    one.pes = one.nx = one.ny = 1;
    one.reg = reg;
    one.mask = &mask;
    mp2_bent op = *b;
    op.kind = BENT_OP;
    mp2_lane lx;
    memset(&lx, 0, sizeof lx);
    lx.nact = 1;
    MP2_ASSERT(pe_is_elementwise((mp2_opcode)b->in->op));
    pe_kernel(&one, &op, 0, 1, &lx);
    *div0 = lx.div0;
    return reg[b->in->a[0]];
}

int pe_is_enable(mp2_opcode op)
{
    return op == OP_if || op == OP_else || op == OP_endif || op == OP_all || op == OP_endall;
}

int pe_exec_full(mp2_sim *s, const mp2_bent *b)
{
    mp2_pe *pe = &s->pe;
    const unsigned width = direct_width((mp2_opcode)b->in->op);
    if (width) {
        if (pe->nactive == 0)
            return 0;
        if ((uint64_t)b->val + width > pe->pmem_bytes)
            return mem_fault(s, first_active(pe), b->val, width);
    }
    mp2_lane lx = {0};
    lx.nact = pe->nactive;
    int rc = pe_kernel(pe, b, 0, pe->pes, &lx);
    while (rc == LANE_GROW) {
        pe_materialise_need(pe, &lx);
        rc = pe_kernel(pe, b, 0, pe->pes, &lx);
    }
    if (rc == LANE_FAULT)
        return mem_fault(s, lx.fpe, lx.faddr, lx.fwidth);
    MP2_ASSERT(rc == 0);
    pe->div_by_zero += lx.div0;
    if (pe_is_enable((mp2_opcode)b->in->op)) {
        pe->nactive = lx.nact;
        pe->active_stale = 1;
    }
    return 0;
}

int pe_lane_fault(mp2_sim *s, const mp2_lane *lx)
{
    return mem_fault(s, lx->fpe, lx->faddr, lx->fwidth);
}

/* The plain interpreter's handler of every PE-unit row: both parts, on all PEs, now. */
#define ISA(name, fmt, unit, cls, sem) ISA_PLAIN_##unit(name)
#define ISA_PLAIN_PE(name)                                                                    \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        (void)cycles;                                                                         \
        mp2_bent b;                                                                           \
        int r = pe_prepare(s, in, &b);                                                        \
        return r < 0 ? -1 : pe_exec_full(s, &b);                                              \
    }
#define ISA_PLAIN_ACU(name)
#define ISA_PLAIN_XNET(name)
#define ISA_PLAIN_ROUTER(name)
#define ISA_PLAIN_REDUCE(name)
#include "mp2/isa.def"

/* ---- networks (sim/xnet.c, sim/router.c, sim/reduce.c) ---- */

int pe_op_xget(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    *cycles += xnet_get(s->net, pe_col(&s->pe, in->a[0]), pe_col(&s->pe, in->a[1]),
                        pe_active(&s->pe), (mp2_dir)in->a[2], in->imm, 0, &s->st.net);
    return 0;
}

int pe_op_xgetc(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    *cycles += xnet_get(s->net, pe_col(&s->pe, in->a[0]), pe_col(&s->pe, in->a[1]),
                        pe_active(&s->pe), (mp2_dir)in->a[2], in->imm, 1, &s->st.net);
    return 0;
}

static int route_fault(mp2_sim *s, uint32_t pe, const uint32_t *addr, const char *what)
{
    return sim_fault(s, "PE %u: router %s PE %u, but the machine has %u PEs", pe, what,
                     addr[pe], s->pe.pes);
}

int pe_op_rsend(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    uint64_t c = 0;
    uint32_t bad = 0;
    const uint32_t *dest = pe_col(&s->pe, in->a[1]);
    if (rtr_send(s->net, pe_col(&s->pe, in->a[0]), dest, pe_col(&s->pe, in->a[2]),
                 pe_active(&s->pe), &c, &bad, &s->st.net) != 0)
        return route_fault(s, bad, dest, "send to");
    *cycles += c;
    return 0;
}

int pe_op_rfetch(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    uint64_t c = 0;
    uint32_t bad = 0;
    const uint32_t *src = pe_col(&s->pe, in->a[1]);
    if (rtr_fetch(s->net, pe_col(&s->pe, in->a[0]), src, pe_col(&s->pe, in->a[2]),
                  pe_active(&s->pe), &c, &bad, &s->st.net) != 0)
        return route_fault(s, bad, src, "fetch from");
    *cycles += c;
    return 0;
}

/* Router access to another PE's memory: rD, rA (the PE), rB + imm (the address). */
static int remote_mem(mp2_sim *s, const mp2_insn *in, unsigned width, int store,
                      uint64_t *cycles)
{
    mp2_pe *pe = &s->pe;
    uint64_t c = 0;
    uint32_t bad = 0;
    int kind = 0;
    const uint32_t *target = pe_col(pe, in->a[1]), *addr = pe_col(pe, in->a[2]);
    int rc = store ? rtr_store(s->net, pe, width, target, addr, in->imm, pe_col(pe, in->a[0]),
                               pe_active(pe), &c, &bad, &kind, &s->st.net)
                   : rtr_load(s->net, pe, width, pe_col(pe, in->a[0]), target, addr, in->imm,
                              pe_active(pe), &c, &bad, &kind, &s->st.net);
    if (rc != 0) {
        if (kind == 1)
            return route_fault(s, bad, target, store ? "store to" : "load from");
        return sim_fault(s, "PE %u: router %u-byte %s PE %u at address %u is outside PE "
                         "memory (%u bytes)", bad, width, store ? "store to" : "load from",
                         target[bad], addr[bad] + in->imm, pe->pmem_bytes);
    }
    *cycles += c;
    return 0;
}

int pe_op_rstx32(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    return remote_mem(s, in, 4, 1, cycles);
}

int pe_op_rldx8(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    return remote_mem(s, in, 1, 0, cycles);
}

int pe_op_rldx32(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    return remote_mem(s, in, 4, 0, cycles);
}

/* A reduction of rA's column over the active PEs into sD, by the reduction network. */
static int reduce_column(mp2_sim *s, const mp2_insn *in, mp2_opcode op, uint64_t *cycles)
{
    uint64_t c = 0;
    s->acu.s[in->a[0]] = red_reduce(s->net, op, pe_col(&s->pe, in->a[1]), pe_active(&s->pe),
                                    &c, &s->st.net);
    *cycles += c;
    return 0;
}

#define REDUCE(name)                                                                          \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        return reduce_column(s, in, OP_##name, cycles);                                       \
    }
/* The global OR: the ranges of the blocked engine worked it out as they finished (see
 * eng_flush_or), or the reduction network's fold over the column. */
int pe_op_gor(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    uint32_t v;
    if (!eng_or_result(s, in->a[1], &v))
        return reduce_column(s, in, OP_gor, cycles);
    s->acu.s[in->a[0]] = v;
    *cycles += red_charge(s->net, &s->st.net);
    return 0;
}

REDUCE(radd)
REDUCE(raddf)
REDUCE(rmax)
REDUCE(rmaxf)
REDUCE(rmin)
REDUCE(rminf)
REDUCE(count)
REDUCE(first)

int pe_op_scanadd(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    *cycles += red_scanadd(s->net, pe_col(&s->pe, in->a[0]), pe_col(&s->pe, in->a[1]),
                           pe_active(&s->pe), &s->st.net);
    return 0;
}
