/* pe.c — the PE array: plural instructions as loops over PEs on structure-of-arrays state.
 *
 * Element-wise operations run in chunks: the result of a chunk goes to a local buffer, then
 * is blended into the destination column under the E-bit mask.  The two-pass form lets the
 * compiler vectorize both loops even when the destination is also a source (add r1, r1, r2),
 * and when every PE is active the blend is a plain copy. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/sim.h"
#include "mp2/util.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "PE memory access assumes a little-endian host"
#endif

enum { CHUNK = 256 };

void pe_init(mp2_pe *pe, const mp2_machine *m)
{
    memset(pe, 0, sizeof *pe);
    pe->pes = m->pes;
    pe->nx = m->nxproc;
    pe->ny = m->nyproc;
    pe->pmem_bytes = m->pmem_bytes;
    pe->reg = mp2_calloc((size_t)MP2_NREGS * m->pes, sizeof *pe->reg);
    /* calloc: pages of PMEM nobody touches are never backed by host memory */
    pe->pmem = mp2_calloc((size_t)m->pes, m->pmem_bytes);
    pe->active = mp2_malloc(m->pes);
    memset(pe->active, 1, m->pes);
    pe->mask = mp2_malloc((size_t)m->pes * sizeof *pe->mask);
    pe->estack = mp2_calloc(m->pes, sizeof *pe->estack);
    pe->hw = mp2_calloc(m->pes, sizeof *pe->hw);
    pe_update_mask(pe);
}

void pe_free(mp2_pe *pe)
{
    free(pe->reg);
    free(pe->pmem);
    free(pe->active);
    free(pe->mask);
    free(pe->estack);
    free(pe->hw);
    memset(pe, 0, sizeof *pe);
}

void pe_load_image(mp2_pe *pe, const uint8_t *data, uint32_t pes, uint32_t bytes)
{
    MP2_ASSERT(pes <= pe->pes && bytes <= pe->pmem_bytes);
    for (uint32_t p = 0; p < pes; p++)
        memcpy(pe->pmem + (size_t)p * pe->pmem_bytes, data + (size_t)p * bytes, bytes);
}

void pe_update_mask(mp2_pe *pe)
{
    uint32_t n = 0;
    for (uint32_t p = 0; p < pe->pes; p++) {
        pe->mask[p] = 0u - (uint32_t)pe->active[p];
        n += pe->active[p];
    }
    pe->nactive = n;
}

/* dst[i] = active ? t[i] : dst[i] for one chunk. */
static inline void blend(uint32_t *dst, const uint32_t *t, const uint32_t *m, uint32_t n,
                         int all)
{
    if (all) {
        memcpy(dst, t, n * sizeof *dst);
        return;
    }
    for (uint32_t i = 0; i < n; i++)
        dst[i] = (t[i] & m[i]) | (dst[i] & ~m[i]);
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

/* The loop shared by every element-wise op: for each chunk, t[i] = EXPR with a = rA, b = rB
 * (or the immediate), c = rC, p = the PE number; then blend into rD. */
#define EW_LOOP(LOAD_B, LOAD_C, EXPR)                                                         \
    mp2_pe *pe = &s->pe;                                                                      \
    const uint32_t P = pe->pes;                                                               \
    const int all = pe->nactive == P;                                                         \
    uint32_t *D = pe_col(pe, in->a[0]);                                                       \
    const uint32_t *A = pe_col(pe, in->a[1]);                                                 \
    (void)A, (void)cycles;                                                                    \
    for (uint32_t p0 = 0; p0 < P; p0 += CHUNK) {                                              \
        const uint32_t n = P - p0 < CHUNK ? P - p0 : CHUNK;                                   \
        uint32_t t[CHUNK];                                                                    \
        for (uint32_t i = 0; i < n; i++) {                                                    \
            const uint32_t a = A[p0 + i];                                                     \
            LOAD_B;                                                                           \
            LOAD_C;                                                                           \
            (void)a;                                                                          \
            t[i] = (uint32_t)(EXPR);                                                          \
        }                                                                                     \
        blend(D + p0, t, pe->mask + p0, n, all);                                              \
    }                                                                                         \
    return 0;

#define NOLOAD (void)0
#define B_REG const uint32_t b = B[p0 + i]
#define B_IMM const uint32_t b = imm
#define C_REG const uint32_t c = C[p0 + i]

#define OP_RR(name, expr)                                                                     \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles) { EW_LOOP(NOLOAD, NOLOAD, expr) }
#define OP_RRR(name, expr)                                                                    \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        const uint32_t *B = pe_col(&s->pe, in->a[2]);                                         \
        EW_LOOP(B_REG, NOLOAD, expr)                                                          \
    }
#define OP_RRI(name, expr)                                                                    \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        const uint32_t imm = in->imm;                                                         \
        EW_LOOP(B_IMM, NOLOAD, expr)                                                          \
    }

/* ---- broadcast and identity ---- */
#define BCAST(name, value)                                                                    \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        const uint32_t v = (value);                                                           \
        EW_LOOP(NOLOAD, NOLOAD, v)                                                            \
    }
BCAST(li, in->imm)
BCAST(lif, in->imm)
BCAST(lis, s->acu.s[in->a[1]])

#define IDENT(name, expr)                                                                     \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        const uint32_t nx = s->pe.nx;                                                         \
        (void)nx;                                                                             \
        EW_LOOP(const uint32_t p = p0 + i, NOLOAD, expr)                                      \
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

/* Divisions count the active PEs that divide by zero. */
static void count_div0(mp2_pe *pe, const uint32_t *B, uint32_t imm, int is_imm)
{
    if (is_imm) {
        if (imm == 0)
            pe->div_by_zero += pe->nactive;
        return;
    }
    uint64_t n = 0;
    for (uint32_t p = 0; p < pe->pes; p++)
        n += (uint64_t)(pe->active[p] & (B[p] == 0));
    pe->div_by_zero += n;
}
#define OP_DIV(name, fn)                                                                      \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        const uint32_t *B = pe_col(&s->pe, in->a[2]);                                         \
        count_div0(&s->pe, B, 0, 0);                                                          \
        EW_LOOP(B_REG, NOLOAD, fn(a, b))                                                      \
    }
#define OP_DIVI(name, fn)                                                                     \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        const uint32_t imm = in->imm;                                                         \
        count_div0(&s->pe, NULL, imm, 1);                                                     \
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

int pe_op_sel(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    const uint32_t *B = pe_col(&s->pe, in->a[2]);
    const uint32_t *C = pe_col(&s->pe, in->a[3]);
    EW_LOOP(B_REG, C_REG, a != 0 ? b : c)
}

/* ---- f32 ---- */
OP_RRR(fadd, u32(f32(a) + f32(b)))
OP_RRR(fsub, u32(f32(a) - f32(b)))
OP_RRR(fmul, u32(f32(a) * f32(b)))
OP_RRR(fdiv, u32(f32(a) / f32(b)))
OP_RR(fsqrt, u32(sqrtf(f32(a))))
OP_RRR(fmin, u32(fminf(f32(a), f32(b))))
OP_RRR(fmax, u32(fmaxf(f32(a), f32(b))))
OP_RR(fneg, a ^ 0x80000000u)
OP_RR(fabs, a & 0x7fffffffu)
OP_RRI(faddi, u32(f32(a) + f32(b)))
OP_RRI(fmuli, u32(f32(a) * f32(b)))
OP_RRR(feq, f32(a) == f32(b))
OP_RRR(flt, f32(a) < f32(b))
OP_RRR(fle, f32(a) <= f32(b))
OP_RR(itof, u32((float)i32(a)))

/* f32 to int32 with a rounding mode: nan gives 0, out of range saturates. */
static inline uint32_t ftoi(uint32_t a, uint32_t mode)
{
    float f = f32(a);
    if (f != f)
        return 0;
    switch (mode) {
    case RND_ZERO:
        f = truncf(f);
        break;
    case RND_DOWN:
        f = floorf(f);
        break;
    case RND_UP:
        f = ceilf(f);
        break;
    default:
        f = nearbyintf(f); /* the host's default mode: nearest, ties to even */
        break;
    }
    if (f >= 2147483648.0f)
        return 0x7fffffffu;
    if (f < -2147483648.0f)
        return 0x80000000u;
    return (uint32_t)(int32_t)f;
}
int pe_op_ftoi(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    const uint32_t mode = in->a[2];
    EW_LOOP(NOLOAD, NOLOAD, ftoi(a, mode))
}

/* ---- PE memory ---- */

/* Load `width` bytes at a (little-endian, zero-extended). */
static inline uint32_t mem_get(const uint8_t *q, unsigned width)
{
    uint32_t v = 0;
    memcpy(&v, q, width);
    return v;
}

static int mem_fault(mp2_sim *s, uint32_t p, uint32_t addr, unsigned width)
{
    return sim_fault(s, "PE %u: %u-byte access at address %u is outside PE memory (%u bytes)",
                     p, width, addr, s->pe.pmem_bytes);
}

static uint32_t first_active(const mp2_pe *pe)
{
    for (uint32_t p = 0; p < pe->pes; p++)
        if (pe->active[p])
            return p;
    return pe->pes;
}

/* Direct access: the same address on every active PE. */
static int direct(mp2_sim *s, const mp2_insn *in, unsigned width, int store)
{
    mp2_pe *pe = &s->pe;
    const uint32_t P = pe->pes, B = pe->pmem_bytes;
    const uint32_t addr = s->acu.s[in->a[1]] + in->imm;
    if (pe->nactive == 0)
        return 0;
    if ((uint64_t)addr + width > B)
        return mem_fault(s, first_active(pe), addr, width);
    const uint32_t top = addr + width;
    uint32_t *R = pe_col(pe, in->a[0]);
    uint8_t *mem = pe->pmem + addr;
    for (uint32_t p = 0; p < P; p++) {
        if (!pe->active[p])
            continue;
        uint8_t *q = mem + (size_t)p * B;
        if (store)
            memcpy(q, &R[p], width);
        else
            R[p] = mem_get(q, width);
        if (pe->hw[p] < top)
            pe->hw[p] = top;
    }
    return 0;
}

/* Indirect access: each active PE at rA + imm. */
static int indirect(mp2_sim *s, const mp2_insn *in, unsigned width, int store)
{
    mp2_pe *pe = &s->pe;
    const uint32_t P = pe->pes, B = pe->pmem_bytes;
    const uint32_t *A = pe_col(pe, in->a[1]);
    for (uint32_t p = 0; p < P; p++) {
        uint32_t addr = A[p] + in->imm;
        if (pe->active[p] && (uint64_t)addr + width > B)
            return mem_fault(s, p, addr, width);
    }
    uint32_t *R = pe_col(pe, in->a[0]);
    for (uint32_t p = 0; p < P; p++) {
        if (!pe->active[p])
            continue;
        uint32_t addr = A[p] + in->imm;
        uint8_t *q = pe->pmem + (size_t)p * B + addr;
        if (store)
            memcpy(q, &R[p], width);
        else
            R[p] = mem_get(q, width);
        if (pe->hw[p] < addr + width)
            pe->hw[p] = addr + width;
    }
    return 0;
}

#define MEM(name, kind, width, store)                                                         \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        (void)cycles;                                                                         \
        return kind(s, in, width, store);                                                     \
    }
MEM(ld8, direct, 1, 0)
MEM(ld16, direct, 2, 0)
MEM(ld32, direct, 4, 0)
MEM(st8, direct, 1, 1)
MEM(st16, direct, 2, 1)
MEM(st32, direct, 4, 1)
MEM(ldx8, indirect, 1, 0)
MEM(ldx16, indirect, 2, 0)
MEM(ldx32, indirect, 4, 0)
MEM(stx8, indirect, 1, 1)
MEM(stx16, indirect, 2, 1)
MEM(stx32, indirect, 4, 1)

/* ---- enable stack ---- */

static int push_enable(mp2_sim *s, int is_if)
{
    mp2_pe *pe = &s->pe;
    if (pe->depth >= MP2_ENABLE_DEPTH)
        return sim_fault(s, "enable stack overflow (more than %d nested if/all)",
                         MP2_ENABLE_DEPTH);
    for (uint32_t p = 0; p < pe->pes; p++)
        pe->estack[p] = (pe->estack[p] << 1) | pe->active[p];
    pe->kinds = (pe->kinds << 1) | (uint64_t)is_if;
    pe->depth++;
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

static void pop_enable(mp2_pe *pe)
{
    for (uint32_t p = 0; p < pe->pes; p++) {
        pe->active[p] = (uint8_t)(pe->estack[p] & 1);
        pe->estack[p] >>= 1;
    }
    pe->kinds >>= 1;
    pe->depth--;
    pe_update_mask(pe);
}

int pe_op_if(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)cycles;
    mp2_pe *pe = &s->pe;
    if (push_enable(s, 1) != 0)
        return -1;
    const uint32_t *A = pe_col(pe, in->a[0]);
    for (uint32_t p = 0; p < pe->pes; p++)
        pe->active[p] = (uint8_t)(pe->active[p] & (A[p] != 0));
    pe_update_mask(pe);
    return 0;
}

int pe_op_else(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)in, (void)cycles;
    mp2_pe *pe = &s->pe;
    if (check_top(s, 1, "else") != 0)
        return -1;
    for (uint32_t p = 0; p < pe->pes; p++)
        pe->active[p] = (uint8_t)(pe->estack[p] & 1 & (pe->active[p] ^ 1u));
    pe_update_mask(pe);
    return 0;
}

int pe_op_endif(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)in, (void)cycles;
    if (check_top(s, 1, "endif") != 0)
        return -1;
    pop_enable(&s->pe);
    return 0;
}

int pe_op_all(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)in, (void)cycles;
    mp2_pe *pe = &s->pe;
    if (push_enable(s, 0) != 0)
        return -1;
    memset(pe->active, 1, pe->pes);
    pe_update_mask(pe);
    return 0;
}

int pe_op_endall(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)in, (void)cycles;
    if (check_top(s, 0, "endall") != 0)
        return -1;
    pop_enable(&s->pe);
    return 0;
}

/* ---- networks (sim/xnet.c, sim/router.c, sim/reduce.c) ---- */

int pe_op_xget(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    *cycles += xnet_get(s->net, pe_col(&s->pe, in->a[0]), pe_col(&s->pe, in->a[1]),
                        s->pe.active, (mp2_dir)in->a[2], in->imm, 0, &s->st.net);
    return 0;
}

int pe_op_xgetc(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    *cycles += xnet_get(s->net, pe_col(&s->pe, in->a[0]), pe_col(&s->pe, in->a[1]),
                        s->pe.active, (mp2_dir)in->a[2], in->imm, 1, &s->st.net);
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
                 s->pe.active, &c, &bad, &s->st.net) != 0)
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
                  s->pe.active, &c, &bad, &s->st.net) != 0)
        return route_fault(s, bad, src, "fetch from");
    *cycles += c;
    return 0;
}

#define REDUCE(name)                                                                          \
    int pe_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                        \
    {                                                                                         \
        uint64_t c = 0;                                                                       \
        s->acu.s[in->a[0]] = red_reduce(s->net, OP_##name, pe_col(&s->pe, in->a[1]),          \
                                        s->pe.active, &c, &s->st.net);                        \
        *cycles += c;                                                                         \
        return 0;                                                                             \
    }
REDUCE(gor)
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
                           s->pe.active, &s->st.net);
    return 0;
}
