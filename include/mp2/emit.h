/* emit.h — the only way instructions enter a trace the renderer writes.  Every emit_<format>
 * helper asserts that the opcode has that operand format and that every register is in range
 * and allocated, so a generator bug fails at generation time, not as a strange simulation.
 * The emitter also allocates PE registers, ACU registers and PE memory for the generators,
 * makes labels, and writes a source comment on each instruction: the stage of the algorithm
 * and the line of the paper's pseudo-code (Fig. 4, Fig. 6) it implements. */
#ifndef MP2_EMIT_H
#define MP2_EMIT_H

#include <stdint.h>

#include "mp2/isa.h"
#include "mp2/trace.h"

/* A named block of PE memory, the same address on every PE. */
typedef struct emit_area {
    const char *name;
    uint32_t addr;
    uint32_t bytes;
} emit_area;

enum { EMIT_MAX_AREAS = 32 };

typedef struct emit {
    mp2_program *p;
    char stage[96];          /* comment written on each instruction, e.g. "2.3 resample" */
    uint64_t rused;          /* allocated PE registers (bit r) */
    uint64_t sused;          /* allocated ACU registers (bit s) */
    uint32_t pmem_top;       /* next free PE memory byte */
    uint32_t pmem_limit;     /* bytes of PE memory on the target machine */
    emit_area areas[EMIT_MAX_AREAS];
    int nareas;
    uint32_t nlabels;        /* counter for unique label names */
    uint32_t line;           /* pseudo source line recorded per instruction */
    struct emit_fix {        /* a branch to a label not placed yet */
        uint32_t pc;
        char *label;
    } *fix;
    size_t nfix;
    char **lnames;           /* label names made by emit_label (owned, freed by emit_finish) */
    size_t nlnames;
} emit_t;

void emit_init(emit_t *e, mp2_program *p, uint32_t pmem_limit);
/* Set the stage comment for the instructions that follow (printf format). */
void emit_stage(emit_t *e, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* Registers: allocation fails (internal error) when all 64 are in use. */
int emit_reg(emit_t *e);
void emit_free(emit_t *e, int r);
int emit_sreg(emit_t *e);
void emit_sfree(emit_t *e, int s);

/* PE memory: reserve bytes (aligned to align) named what.  Returns the address, or -1 after
 * one error line "needs N bytes of PE memory per PE (have M): what" when it does not fit. */
int64_t emit_alloc(emit_t *e, const char *what, uint32_t bytes, uint32_t align);

/* Labels: a fresh unique name (base + counter), placed later with emit_place. */
const char *emit_label(emit_t *e, const char *base);
void emit_place(emit_t *e, const char *label);

/* One helper per operand format (the letters of isa.def). */
void emit_none(emit_t *e, mp2_opcode op);                                  /* "" */
void emit_r(emit_t *e, mp2_opcode op, int d);                              /* r */
void emit_rr(emit_t *e, mp2_opcode op, int d, int a);                      /* rr */
void emit_rrr(emit_t *e, mp2_opcode op, int d, int a, int b);              /* rrr */
void emit_rrrr(emit_t *e, mp2_opcode op, int d, int a, int b, int c);      /* rrrr */
void emit_ri(emit_t *e, mp2_opcode op, int d, int32_t imm);                /* ri */
void emit_rf(emit_t *e, mp2_opcode op, int d, float imm);                  /* rf */
void emit_rs(emit_t *e, mp2_opcode op, int d, int s);                      /* rs */
void emit_rri(emit_t *e, mp2_opcode op, int d, int a, int32_t imm);        /* rri */
void emit_rrf(emit_t *e, mp2_opcode op, int d, int a, float imm);          /* rrf */
void emit_rrm(emit_t *e, mp2_opcode op, int d, int a, mp2_round mode);     /* rrm */
void emit_rsi(emit_t *e, mp2_opcode op, int r, int s, int32_t imm);        /* rsi */
void emit_rrri(emit_t *e, mp2_opcode op, int d, int a, int b, int32_t imm);  /* rrri */
void emit_rrdi(emit_t *e, mp2_opcode op, int d, int a, mp2_dir dir, uint32_t dist); /* rrdi */
void emit_si(emit_t *e, mp2_opcode op, int d, int32_t imm);                /* si */
void emit_ss(emit_t *e, mp2_opcode op, int d, int a);                      /* ss */
void emit_sss(emit_t *e, mp2_opcode op, int d, int a, int b);              /* sss */
void emit_ssi(emit_t *e, mp2_opcode op, int d, int a, int32_t imm);        /* ssi */
void emit_sr(emit_t *e, mp2_opcode op, int d, int a);                      /* sr */
void emit_l(emit_t *e, mp2_opcode op, const char *label);                  /* l */
void emit_sl(emit_t *e, mp2_opcode op, int s, const char *label);          /* sl */
void emit_n(emit_t *e, mp2_opcode op, const char *name);                   /* n */

/* Resolve label references; returns 0, or -1 (internal error line) on an undefined label. */
int emit_finish(emit_t *e);

#endif
