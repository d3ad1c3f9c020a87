/* emit.c — the checked instruction emitter every trace generator writes through: operand
 * formats and register ranges are asserted per instruction, registers and PE memory are
 * allocated here, and each instruction carries its stage comment. */
#include "mp2/emit.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/util.h"

void emit_init(emit_t *e, mp2_program *p, uint32_t pmem_limit)
{
    memset(e, 0, sizeof *e);
    e->p = p;
    e->pmem_limit = pmem_limit;
}

void emit_stage(emit_t *e, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->stage, sizeof e->stage, fmt, ap);
    va_end(ap);
}

int emit_reg(emit_t *e)
{
    for (int r = 0; r < MP2_NREGS; r++)
        if (!(e->rused & (1ull << r))) {
            e->rused |= 1ull << r;
            return r;
        }
    MP2_ASSERT(!"emit: out of PE registers");
    return -1;
}

void emit_free(emit_t *e, int r)
{
    MP2_ASSERT(r >= 0 && r < MP2_NREGS && (e->rused & (1ull << r)));
    e->rused &= ~(1ull << r);
}

int emit_sreg(emit_t *e)
{
    for (int s = 0; s < MP2_NREGS; s++)
        if (!(e->sused & (1ull << s))) {
            e->sused |= 1ull << s;
            return s;
        }
    MP2_ASSERT(!"emit: out of ACU registers");
    return -1;
}

void emit_sfree(emit_t *e, int s)
{
    MP2_ASSERT(s >= 0 && s < MP2_NREGS && (e->sused & (1ull << s)));
    e->sused &= ~(1ull << s);
}

int64_t emit_alloc(emit_t *e, const char *what, uint32_t bytes, uint32_t align)
{
    uint64_t at = ((uint64_t)e->pmem_top + align - 1) / align * align;
    if (at + bytes > e->pmem_limit) {
        mp2_error("the trace needs %llu bytes of PE memory per PE but the machine has %u "
                  "(at '%s', %u bytes)",
                  (unsigned long long)(at + bytes), e->pmem_limit, what, bytes);
        e->pmem_top = (uint32_t)(at + bytes > UINT32_MAX ? UINT32_MAX : at + bytes);
        return -1;
    }
    MP2_ASSERT(e->nareas < EMIT_MAX_AREAS);
    e->areas[e->nareas++] = (emit_area){what, (uint32_t)at, bytes};
    e->pmem_top = (uint32_t)(at + bytes);
    return (int64_t)at;
}

const char *emit_label(emit_t *e, const char *base)
{
    char name[64];
    snprintf(name, sizeof name, "%s_%u", base, e->nlabels++);
    e->lnames = mp2_realloc(e->lnames, (e->nlnames + 1) * sizeof *e->lnames);
    e->lnames[e->nlnames] = mp2_strdup(name);
    return e->lnames[e->nlnames++];
}

void emit_place(emit_t *e, const char *label)
{
    if (trace_add_label(e->p, label, (uint32_t)e->p->n, e->line) != 0)
        MP2_ASSERT(!"emit: label placed twice");
}

/* Append one instruction after checking it against its format. */
static void put(emit_t *e, mp2_opcode op, const char *format, const uint8_t a[4], uint32_t imm)
{
    MP2_ASSERT(op < OP_COUNT);
    if (strcmp(mp2_ops[op].format, format) != 0) {
        fprintf(stderr, "emit: '%s' has format \"%s\", emitted as \"%s\"\n", mp2_ops[op].name,
                mp2_ops[op].format, format);
        MP2_ASSERT(!"emit: operand format mismatch");
    }
    mp2_insn in;
    memset(&in, 0, sizeof in);
    in.op = (uint8_t)op;
    unsigned slot = 0;
    for (const char *f = format; *f; f++) {
        if (*f == 'r' || *f == 's') {
            MP2_ASSERT(a[slot] < MP2_NREGS);
            uint64_t used = *f == 'r' ? e->rused : e->sused;
            if (!(used & (1ull << a[slot]))) {
                fprintf(stderr, "emit: '%s' uses unallocated register %c%u\n",
                        mp2_ops[op].name, *f, a[slot]);
                MP2_ASSERT(!"emit: unallocated register");
            }
        }
        if (isa_slot_kind(*f))
            in.a[slot] = a[slot], slot++;
    }
    in.imm = imm;
    MP2_ASSERT(isa_check(&in) == 0);
    e->line++;
    trace_append(e->p, &in, e->line, e->stage[0] ? e->stage : NULL);
}

static uint32_t fbits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

#define A(...) ((const uint8_t[4]){__VA_ARGS__})
#define U8(x) ((uint8_t)(x))

void emit_none(emit_t *e, mp2_opcode op) { put(e, op, "", A(0), 0); }
void emit_r(emit_t *e, mp2_opcode op, int d) { put(e, op, "r", A(U8(d)), 0); }
void emit_rr(emit_t *e, mp2_opcode op, int d, int a) { put(e, op, "rr", A(U8(d), U8(a)), 0); }
void emit_rrr(emit_t *e, mp2_opcode op, int d, int a, int b)
{
    put(e, op, "rrr", A(U8(d), U8(a), U8(b)), 0);
}
void emit_rrrr(emit_t *e, mp2_opcode op, int d, int a, int b, int c)
{
    put(e, op, "rrrr", A(U8(d), U8(a), U8(b), U8(c)), 0);
}
void emit_ri(emit_t *e, mp2_opcode op, int d, int32_t imm)
{
    put(e, op, "ri", A(U8(d)), (uint32_t)imm);
}
void emit_rf(emit_t *e, mp2_opcode op, int d, float imm) { put(e, op, "rf", A(U8(d)), fbits(imm)); }
void emit_rs(emit_t *e, mp2_opcode op, int d, int s) { put(e, op, "rs", A(U8(d), U8(s)), 0); }
void emit_rri(emit_t *e, mp2_opcode op, int d, int a, int32_t imm)
{
    put(e, op, "rri", A(U8(d), U8(a)), (uint32_t)imm);
}
void emit_rrf(emit_t *e, mp2_opcode op, int d, int a, float imm)
{
    put(e, op, "rrf", A(U8(d), U8(a)), fbits(imm));
}
void emit_rrm(emit_t *e, mp2_opcode op, int d, int a, mp2_round mode)
{
    put(e, op, "rrm", A(U8(d), U8(a), U8(mode)), 0);
}
void emit_rsi(emit_t *e, mp2_opcode op, int r, int s, int32_t imm)
{
    put(e, op, "rsi", A(U8(r), U8(s)), (uint32_t)imm);
}
void emit_rrri(emit_t *e, mp2_opcode op, int d, int a, int b, int32_t imm)
{
    put(e, op, "rrri", A(U8(d), U8(a), U8(b)), (uint32_t)imm);
}
void emit_rrdi(emit_t *e, mp2_opcode op, int d, int a, mp2_dir dir, uint32_t dist)
{
    put(e, op, "rrdi", A(U8(d), U8(a), U8(dir)), dist);
}
void emit_si(emit_t *e, mp2_opcode op, int d, int32_t imm)
{
    put(e, op, "si", A(U8(d)), (uint32_t)imm);
}
void emit_ss(emit_t *e, mp2_opcode op, int d, int a) { put(e, op, "ss", A(U8(d), U8(a)), 0); }
void emit_sss(emit_t *e, mp2_opcode op, int d, int a, int b)
{
    put(e, op, "sss", A(U8(d), U8(a), U8(b)), 0);
}
void emit_ssi(emit_t *e, mp2_opcode op, int d, int a, int32_t imm)
{
    put(e, op, "ssi", A(U8(d), U8(a)), (uint32_t)imm);
}
void emit_sr(emit_t *e, mp2_opcode op, int d, int a) { put(e, op, "sr", A(U8(d), U8(a)), 0); }

static void branch(emit_t *e, mp2_opcode op, const char *format, const uint8_t a[4],
                   const char *label)
{
    int l = trace_find_label(e->p, label);
    uint32_t pc = (uint32_t)e->p->n;
    put(e, op, format, a, l >= 0 ? e->p->labels[l].pc : 0);
    if (l < 0) {
        e->fix = mp2_realloc(e->fix, (e->nfix + 1) * sizeof *e->fix);
        e->fix[e->nfix].pc = pc;
        e->fix[e->nfix].label = mp2_strdup(label);
        e->nfix++;
    }
}

void emit_l(emit_t *e, mp2_opcode op, const char *label) { branch(e, op, "l", A(0), label); }
void emit_sl(emit_t *e, mp2_opcode op, int s, const char *label)
{
    branch(e, op, "sl", A(U8(s)), label);
}
void emit_n(emit_t *e, mp2_opcode op, const char *name)
{
    put(e, op, "n", A(0), trace_intern_name(e->p, name));
}

int emit_finish(emit_t *e)
{
    int rc = 0;
    for (size_t i = 0; i < e->nfix; i++) {
        int l = trace_find_label(e->p, e->fix[i].label);
        if (l < 0 && rc == 0)
            rc = mp2_error("internal error: branch at pc %u to undefined label '%s'",
                           e->fix[i].pc, e->fix[i].label);
        else if (l >= 0)
            e->p->code[e->fix[i].pc].imm = e->p->labels[l].pc;
        free(e->fix[i].label);
    }
    free(e->fix);
    e->fix = NULL;
    e->nfix = 0;
    for (size_t i = 0; i < e->nlnames; i++)
        free(e->lnames[i]);
    free(e->lnames);
    e->lnames = NULL;
    e->nlnames = 0;
    return rc;
}
