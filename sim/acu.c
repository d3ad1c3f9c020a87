/* acu.c — the array control unit's own instructions: singular ALU on s0..s63, branches,
 * halt and region markers.  The fetch/issue loop that drives them is the ACU agent in
 * sim/sim.c; each handler here just executes one instruction and sets acu.next_pc. */
#include <stdint.h>

#include "mp2/sim.h"

#define S(i) (s->acu.s[in->a[i]])
#define SI(i) ((int32_t)s->acu.s[in->a[i]])

/* sD = f(sA, sB) or f(sA, imm); x and y are uint32_t, ix and iy their signed values. */
#define ACU_SSS(name, expr)                                                                   \
    int acu_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                       \
    {                                                                                         \
        (void)cycles;                                                                         \
        uint32_t x = S(1), y = S(2);                                                          \
        int32_t ix = (int32_t)x, iy = (int32_t)y;                                             \
        (void)ix, (void)iy;                                                                   \
        S(0) = (uint32_t)(expr);                                                              \
        return 0;                                                                             \
    }
#define ACU_SSI(name, expr)                                                                   \
    int acu_op_##name(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)                       \
    {                                                                                         \
        (void)cycles;                                                                         \
        uint32_t x = S(1), y = in->imm;                                                       \
        int32_t ix = (int32_t)x, iy = (int32_t)y;                                             \
        (void)ix, (void)iy;                                                                   \
        S(0) = (uint32_t)(expr);                                                              \
        return 0;                                                                             \
    }

/* Signed division with the ISA's rules: x/0 = x%0 = 0 (counted), INT32_MIN/-1 wraps. */
static uint32_t sdiv32(mp2_sim *s, int32_t a, int32_t b, int rem)
{
    if (b == 0) {
        s->st.div_by_zero++;
        return 0;
    }
    if (a == INT32_MIN && b == -1)
        return rem ? 0 : (uint32_t)a;
    return (uint32_t)(rem ? a % b : a / b);
}

int acu_op_sli(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)cycles;
    S(0) = in->imm;
    return 0;
}

int acu_op_smov(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)cycles;
    S(0) = S(1);
    return 0;
}

ACU_SSS(sadd, x + y)
ACU_SSS(ssub, x - y)
ACU_SSS(smul, x * y)
ACU_SSS(sdiv, sdiv32(s, ix, iy, 0))
ACU_SSS(smod, sdiv32(s, ix, iy, 1))
ACU_SSS(sand, x & y)
ACU_SSS(sor, x | y)
ACU_SSS(sxor, x ^ y)
ACU_SSS(sshl, x << (y & 31))
ACU_SSS(sshr, x >> (y & 31))
ACU_SSS(ssra, ix >> (y & 31))
ACU_SSS(slt, ix < iy)
ACU_SSS(sle, ix <= iy)
ACU_SSS(seq, x == y)
ACU_SSS(sne, x != y)
ACU_SSI(saddi, x + y)
ACU_SSI(smuli, x * y)
ACU_SSI(sandi, x & y)
ACU_SSI(sshli, x << (y & 31))
ACU_SSI(sshri, x >> (y & 31))
ACU_SSI(slti, ix < iy)
ACU_SSI(seqi, x == y)

int acu_op_jmp(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)cycles;
    s->acu.next_pc = in->imm;
    return 0;
}

int acu_op_bz(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)cycles;
    if (S(0) == 0)
        s->acu.next_pc = in->imm;
    return 0;
}

int acu_op_bnz(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)cycles;
    if (S(0) != 0)
        s->acu.next_pc = in->imm;
    return 0;
}

/* halt, region and endregion only change the run state; the ACU agent (sim/sim.c) handles
 * them around the call, so their handlers have nothing left to do. */
int acu_op_halt(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)in, (void)cycles;
    s->acu.next_pc = s->acu.pc;
    return 0;
}

int acu_op_region(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)s, (void)in, (void)cycles;
    return 0;
}

int acu_op_endregion(mp2_sim *s, const mp2_insn *in, uint64_t *cycles)
{
    (void)s, (void)in, (void)cycles;
    return 0;
}
