/* isa.h — the instruction set as C: opcodes, units, timing classes, operand formats, the
 * binary encoding, the assembler and the disassembler.  Everything here is generated from
 * include/mp2/isa.def; nothing else lists opcodes. */
#ifndef MP2_ISA_H
#define MP2_ISA_H

#include <stddef.h>
#include <stdint.h>

typedef enum mp2_opcode {
#define ISA(name, fmt, unit, cls, sem) OP_##name,
#include "mp2/isa.def"
    OP_COUNT
} mp2_opcode;

typedef enum mp2_unit {
#define ISA_UNIT(name, desc) UNIT_##name,
#include "mp2/isa.def"
    UNIT_COUNT
} mp2_unit;

typedef enum mp2_class {
#define ISA_CLASS(name, desc) CLASS_##name,
#include "mp2/isa.def"
    CLASS_COUNT
} mp2_class;

/* Operand kinds, the letters of a format string. */
enum {
    MP2_MAX_OPERANDS = 4,
    MP2_NREGS = 64,     /* s0..s63 and r0..r63 */
    MP2_NDIRS = 8,      /* X-net directions */
    MP2_NMODES = 4,     /* ftoi rounding modes */
};

/* X-net directions, clockwise from north.  North is row - 1 (toward iyproc 0). */
typedef enum mp2_dir { DIR_N, DIR_NE, DIR_E, DIR_SE, DIR_S, DIR_SW, DIR_W, DIR_NW } mp2_dir;
/* ftoi rounding modes. */
typedef enum mp2_round { RND_NEAREST, RND_ZERO, RND_DOWN, RND_UP } mp2_round;

/* One decoded instruction.  Register, direction and mode operands fill a[] in operand order;
 * the one immediate (integer, f32 bits, label target pc, or region-name index) is imm. */
typedef struct mp2_insn {
    uint8_t op;                  /* mp2_opcode */
    uint8_t a[MP2_MAX_OPERANDS]; /* slot operands in format order, unused slots 0 */
    uint32_t imm;                /* immediate operand, 0 if the format has none */
} mp2_insn;

/* Static facts about one opcode, from its isa.def row. */
typedef struct mp2_opinfo {
    const char *name;       /* mnemonic */
    const char *format;     /* operand kinds, e.g. "rrr" */
    mp2_unit unit;
    mp2_class cls;
    const char *semantics;  /* one line */
} mp2_opinfo;

extern const mp2_opinfo mp2_ops[OP_COUNT];
extern const char *const mp2_unit_names[UNIT_COUNT];
extern const char *const mp2_unit_descs[UNIT_COUNT];
extern const char *const mp2_class_names[CLASS_COUNT];  /* upper case, e.g. "IALU" */
extern const char *const mp2_class_descs[CLASS_COUNT];
extern const char *const mp2_dir_names[MP2_NDIRS];
extern const char *const mp2_round_names[MP2_NMODES];

/* Binary encoding, 64 bits: opcode in bits 0..7, slots a[0..3] in 6-bit fields at bits
 * 8, 14, 20, 26, the immediate in bits 32..63. */
enum { MP2_OPCODE_BITS = 8, MP2_SLOT_BITS = 6 };
uint64_t isa_encode(const mp2_insn *in);
/* Returns 0, or -1 if the word holds no valid instruction (bad opcode or slot range). */
int isa_decode(uint64_t word, mp2_insn *out);

/* Operands of op that go to a[] (s r d m), and the kind of its immediate ('i' 'f' 'l' 'n',
 * or 0 if none). */
unsigned isa_nslots(mp2_opcode op);
char isa_imm_kind(mp2_opcode op);
/* The config key suffix of a class: its name in lower case, e.g. "ialu". */
const char *isa_class_key(mp2_class cls);

/* Look up a mnemonic; returns the opcode or -1. */
int isa_lookup(const char *name, size_t len);
int isa_lookup_dir(const char *name, size_t len);
int isa_lookup_round(const char *name, size_t len);
/* Is the op executed by the PE array (anything the ACU broadcasts)? */
int isa_is_plural(mp2_opcode op);
/* Does the instruction wait for a result from the array (reductions)? */
int isa_writes_acu(mp2_opcode op);
/* Whether operand kind k of a format takes a slot of a[] ('s', 'r', 'd', 'm'; the others are
 * the immediate). */
int isa_slot_kind(char kind);
/* Valid slot values for operand kind k ('s','r' -> 64, 'd' -> 8, 'm' -> 4). */
unsigned isa_slot_limit(char kind);
/* Check an instruction against its format (slot ranges, unused slots zero). 0 or -1. */
int isa_check(const mp2_insn *in);

/* Disassemble one instruction into buf.  label_name(pc) and region_name(index) render l and n
 * operands; either may be NULL (then "@pc" / "#index" is printed). */
typedef const char *(*mp2_name_fn)(void *ctx, uint32_t value);
void isa_disasm(const mp2_insn *in, char *buf, size_t size, mp2_name_fn label_name,
                mp2_name_fn region_name, void *ctx);

/* f32 min and max on raw bits, as fmin/fmax, rminf/rmaxf define them: a NaN operand (quiet
 * or signalling) gives the other operand; two NaNs give the first, bits unchanged (no
 * quieting); -0 is below +0 (fmin(+0, -0) = -0, fmax(-0, +0) = +0).  No FP exceptions. */
static inline int isa_f32_isnan(uint32_t a) { return (a & 0x7fffffffu) > 0x7f800000u; }
/* Total order of the non-NaN f32 values (-0 < +0) as an unsigned key. */
static inline uint32_t isa_f32_key(uint32_t a) { return a & 0x80000000u ? ~a : a | 0x80000000u; }
static inline uint32_t isa_fmin(uint32_t a, uint32_t b)
{
    if (isa_f32_isnan(a))
        return isa_f32_isnan(b) ? a : b;
    if (isa_f32_isnan(b))
        return a;
    return isa_f32_key(b) < isa_f32_key(a) ? b : a;
}
static inline uint32_t isa_fmax(uint32_t a, uint32_t b)
{
    if (isa_f32_isnan(a))
        return isa_f32_isnan(b) ? a : b;
    if (isa_f32_isnan(b))
        return a;
    return isa_f32_key(b) > isa_f32_key(a) ? b : a;
}

/* Print the ISA reference as a Markdown table (README). */
void isa_print_markdown(void *fp);

#endif
