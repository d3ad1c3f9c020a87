/* isa.c — the instruction-set tables, encoding, operand checks and disassembler, all
 * expanded from include/mp2/isa.def. */
#include "mp2/isa.h"

#include <ctype.h>
#include <stdio.h>
#include <string.h>

const mp2_opinfo mp2_ops[OP_COUNT] = {
#define ISA(name, fmt, unit, cls, sem) {#name, fmt, UNIT_##unit, CLASS_##cls, sem},
#include "mp2/isa.def"
};

const char *const mp2_unit_names[UNIT_COUNT] = {
#define ISA_UNIT(name, desc) #name,
#include "mp2/isa.def"
};
const char *const mp2_unit_descs[UNIT_COUNT] = {
#define ISA_UNIT(name, desc) desc,
#include "mp2/isa.def"
};
const char *const mp2_class_names[CLASS_COUNT] = {
#define ISA_CLASS(name, desc) #name,
#include "mp2/isa.def"
};
const char *const mp2_class_descs[CLASS_COUNT] = {
#define ISA_CLASS(name, desc) desc,
#include "mp2/isa.def"
};
const char *const mp2_dir_names[MP2_NDIRS] = {"n", "ne", "e", "se", "s", "sw", "w", "nw"};
const char *const mp2_round_names[MP2_NMODES] = {"rn", "rz", "rd", "ru"};

int isa_slot_kind(char k) { return k == 's' || k == 'r' || k == 'd' || k == 'm'; }
static int is_imm_kind(char k) { return k == 'i' || k == 'f' || k == 'l' || k == 'n'; }

unsigned isa_nslots(mp2_opcode op)
{
    unsigned n = 0;
    for (const char *f = mp2_ops[op].format; *f; f++)
        n += isa_slot_kind(*f) ? 1u : 0u;
    return n;
}

char isa_imm_kind(mp2_opcode op)
{
    for (const char *f = mp2_ops[op].format; *f; f++)
        if (is_imm_kind(*f))
            return *f;
    return 0;
}

const char *isa_class_key(mp2_class cls)
{
    static char keys[CLASS_COUNT][16];
    if (!keys[cls][0]) {
        const char *n = mp2_class_names[cls];
        size_t i;
        for (i = 0; n[i] && i + 1 < sizeof keys[cls]; i++)
            keys[cls][i] = (char)tolower((unsigned char)n[i]);
        keys[cls][i] = '\0';
    }
    return keys[cls];
}

static int lookup_in(const char *const *names, int count, const char *s, size_t len)
{
    for (int i = 0; i < count; i++)
        if (strlen(names[i]) == len && memcmp(names[i], s, len) == 0)
            return i;
    return -1;
}

int isa_lookup(const char *name, size_t len)
{
    for (int i = 0; i < OP_COUNT; i++)
        if (strlen(mp2_ops[i].name) == len && memcmp(mp2_ops[i].name, name, len) == 0)
            return i;
    return -1;
}

int isa_lookup_dir(const char *name, size_t len)
{
    return lookup_in(mp2_dir_names, MP2_NDIRS, name, len);
}

int isa_lookup_round(const char *name, size_t len)
{
    return lookup_in(mp2_round_names, MP2_NMODES, name, len);
}

int isa_is_plural(mp2_opcode op) { return mp2_ops[op].unit != UNIT_ACU; }

int isa_writes_acu(mp2_opcode op)
{
    return mp2_ops[op].unit == UNIT_REDUCE && mp2_ops[op].format[0] == 's';
}

unsigned isa_slot_limit(char kind)
{
    switch (kind) {
    case 's':
    case 'r':
        return MP2_NREGS;
    case 'd':
        return MP2_NDIRS;
    case 'm':
        return MP2_NMODES;
    default:
        return 0;
    }
}

int isa_check(const mp2_insn *in)
{
    if (in->op >= OP_COUNT)
        return -1;
    unsigned slot = 0;
    for (const char *f = mp2_ops[in->op].format; *f; f++) {
        if (!isa_slot_kind(*f))
            continue;
        if (in->a[slot] >= isa_slot_limit(*f))
            return -1;
        slot++;
    }
    for (; slot < MP2_MAX_OPERANDS; slot++)
        if (in->a[slot] != 0)
            return -1;
    if (!isa_imm_kind((mp2_opcode)in->op) && in->imm != 0)
        return -1;
    return 0;
}

uint64_t isa_encode(const mp2_insn *in)
{
    uint64_t w = in->op;
    for (unsigned i = 0; i < MP2_MAX_OPERANDS; i++)
        w |= (uint64_t)(in->a[i] & 0x3f) << (MP2_OPCODE_BITS + MP2_SLOT_BITS * i);
    w |= (uint64_t)in->imm << 32;
    return w;
}

int isa_decode(uint64_t word, mp2_insn *out)
{
    mp2_insn in;
    in.op = (uint8_t)(word & 0xff);
    for (unsigned i = 0; i < MP2_MAX_OPERANDS; i++)
        in.a[i] = (uint8_t)((word >> (MP2_OPCODE_BITS + MP2_SLOT_BITS * i)) & 0x3f);
    in.imm = (uint32_t)(word >> 32);
    if (isa_check(&in) != 0)
        return -1;
    *out = in;
    return 0;
}

static size_t put(char *buf, size_t size, size_t at, const char *fmt, const char *s, long v)
{
    if (at >= size)
        return at;
    int n = s ? snprintf(buf + at, size - at, fmt, s) : snprintf(buf + at, size - at, fmt, v);
    return n < 0 ? at : at + (size_t)n;
}

void isa_disasm(const mp2_insn *in, char *buf, size_t size, mp2_name_fn label_name,
                mp2_name_fn region_name, void *ctx)
{
    const mp2_opinfo *oi = &mp2_ops[in->op < OP_COUNT ? in->op : 0];
    size_t at = 0;
    unsigned slot = 0;
    if (size == 0)
        return;
    buf[0] = '\0';
    if (in->op >= OP_COUNT) {
        snprintf(buf, size, ".word 0x%016llx", (unsigned long long)isa_encode(in));
        return;
    }
    at = put(buf, size, at, "%s", oi->name, 0);
    for (const char *f = oi->format; *f; f++) {
        at = put(buf, size, at, "%s", f == oi->format ? " " : ", ", 0);
        char fb[32];
        const char *name = NULL;
        switch (*f) {
        case 's':
            at = put(buf, size, at, "s%ld", NULL, in->a[slot++]);
            break;
        case 'r':
            at = put(buf, size, at, "r%ld", NULL, in->a[slot++]);
            break;
        case 'd':
            at = put(buf, size, at, "%s", mp2_dir_names[in->a[slot++] & 7], 0);
            break;
        case 'm':
            at = put(buf, size, at, "%s", mp2_round_names[in->a[slot++] & 3], 0);
            break;
        case 'i':
            at = put(buf, size, at, "%ld", NULL, (long)(int32_t)in->imm);
            break;
        case 'f': {
            float v;
            memcpy(&v, &in->imm, sizeof v);
            snprintf(fb, sizeof fb, "%.9g", (double)v);
            if (!strpbrk(fb, ".eEna"))
                strcat(fb, ".0");
            at = put(buf, size, at, "%s", fb, 0);
            break;
        }
        case 'l':
            name = label_name ? label_name(ctx, in->imm) : NULL;
            at = name ? put(buf, size, at, "%s", name, 0)
                      : put(buf, size, at, "@%ld", NULL, (long)in->imm);
            break;
        case 'n':
            name = region_name ? region_name(ctx, in->imm) : NULL;
            at = name ? put(buf, size, at, "%s", name, 0)
                      : put(buf, size, at, "#%ld", NULL, (long)in->imm);
            break;
        default:
            break;
        }
    }
}

static void md_cell(FILE *fp, const char *s)
{
    for (; *s; s++) {
        if (*s == '|')
            fputs("\\|", fp);
        else
            fputc(*s, fp);
    }
}

static const char *kind_word(char k)
{
    switch (k) {
    case 's': return "sreg";
    case 'r': return "reg";
    case 'i': return "imm";
    case 'f': return "fimm";
    case 'l': return "label";
    case 'n': return "name";
    case 'd': return "dir";
    case 'm': return "mode";
    default: return "?";
    }
}

void isa_print_markdown(void *vfp)
{
    FILE *fp = vfp;
    fprintf(fp, "| opcode | operands | unit | class | semantics |\n");
    fprintf(fp, "|---|---|---|---|---|\n");
    for (int i = 0; i < OP_COUNT; i++) {
        const mp2_opinfo *oi = &mp2_ops[i];
        fprintf(fp, "| `%s` | ", oi->name);
        for (const char *f = oi->format; *f; f++)
            fprintf(fp, "%s%s", f == oi->format ? "" : ", ", kind_word(*f));
        fprintf(fp, " | %s | %s | ", mp2_unit_names[oi->unit], mp2_class_names[oi->cls]);
        md_cell(fp, oi->semantics);
        fprintf(fp, " |\n");
    }
}
