/* test_isa.c — the instruction-set table itself: unique names, well-formed formats, the
 * encoding fits its fields, encode -> decode and disassemble -> assemble round trips for every
 * opcode, and the README's ISA table matches isa.def. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/isa.h"
#include "mp2/trace.h"
#include "testutil.h"
#include "mp2/util.h"

static void test_names_unique(void **state)
{
    (void)state;
    for (int i = 0; i < OP_COUNT; i++) {
        assert_non_null(mp2_ops[i].name);
        assert_true(strlen(mp2_ops[i].name) > 0);
        assert_true(strlen(mp2_ops[i].semantics) > 0);
        for (int j = i + 1; j < OP_COUNT; j++)
            assert_string_not_equal(mp2_ops[i].name, mp2_ops[j].name);
        assert_int_equal(isa_lookup(mp2_ops[i].name, strlen(mp2_ops[i].name)), i);
    }
    assert_int_equal(isa_lookup("nosuchop", 8), -1);
}

static void test_fields_fit(void **state)
{
    (void)state;
    assert_true(OP_COUNT <= (1 << MP2_OPCODE_BITS));
    assert_true(MP2_NREGS <= (1 << MP2_SLOT_BITS));
    assert_true(MP2_NDIRS <= (1 << MP2_SLOT_BITS));
    assert_true(MP2_NMODES <= (1 << MP2_SLOT_BITS));
    assert_true(MP2_OPCODE_BITS + MP2_MAX_OPERANDS * MP2_SLOT_BITS <= 32);
}

static void test_formats_well_formed(void **state)
{
    (void)state;
    for (int i = 0; i < OP_COUNT; i++) {
        const char *f = mp2_ops[i].format;
        int imms = 0;
        assert_true(strlen(f) <= MP2_MAX_OPERANDS);
        for (; *f; f++) {
            assert_non_null(strchr("srifldmn", *f));
            if (strchr("ifln", *f))
                imms++;
        }
        assert_true(imms <= 1);
        assert_true(isa_nslots((mp2_opcode)i) <= MP2_MAX_OPERANDS);
        /* ACU ops are singular; everything else is broadcast to the array. */
        assert_int_equal(isa_is_plural((mp2_opcode)i), mp2_ops[i].unit != UNIT_ACU);
        if (mp2_ops[i].unit == UNIT_ACU)
            assert_true(mp2_ops[i].cls <= CLASS_MARK);
    }
    /* Reductions to the ACU write an s register; scans write an r register. */
    assert_true(isa_writes_acu(OP_gor));
    assert_true(isa_writes_acu(OP_first));
    assert_false(isa_writes_acu(OP_scanadd));
    assert_false(isa_writes_acu(OP_add));
}

/* Fill an instruction of opcode op with operand values derived from k. */
static void make_insn(int op, unsigned k, mp2_insn *in)
{
    memset(in, 0, sizeof *in);
    in->op = (uint8_t)op;
    unsigned slot = 0;
    for (const char *f = mp2_ops[op].format; *f; f++) {
        if (strchr("srdm", *f)) {
            unsigned lim = isa_slot_limit(*f);
            in->a[slot] = (uint8_t)((k * 7u + slot * 13u + 5u) % lim);
            if (k == 0)
                in->a[slot] = (uint8_t)(lim - 1);
            slot++;
        } else if (*f == 'i') {
            in->imm = k == 0 ? 0x80000000u : k * 2654435761u;
        } else if (*f == 'f') {
            float v = k == 0 ? -0.0f : (float)k * 1.25e-3f;
            memcpy(&in->imm, &v, sizeof v);
        }
    }
}

static void test_encode_decode_round_trip(void **state)
{
    (void)state;
    for (int op = 0; op < OP_COUNT; op++)
        for (unsigned k = 0; k < 50; k++) {
            mp2_insn in, out;
            make_insn(op, k, &in);
            assert_int_equal(isa_check(&in), 0);
            uint64_t w = isa_encode(&in);
            assert_int_equal(isa_decode(w, &out), 0);
            assert_insn_equal(&in, &out);
        }
    /* Invalid words are rejected: opcode past the table, slot out of range, stray fields. */
    mp2_insn bad;
    assert_int_equal(isa_decode((uint64_t)OP_COUNT, &bad), -1);
    assert_int_equal(isa_decode(0xffull, &bad), -1);
    mp2_insn in;
    make_insn(OP_xget, 1, &in);
    in.a[2] = MP2_NDIRS; /* direction 8 does not exist */
    assert_int_equal(isa_decode(isa_encode(&in), &bad), -1);
    make_insn(OP_halt, 1, &in);
    in.a[0] = 3; /* halt has no operands */
    assert_int_equal(isa_decode(isa_encode(&in), &bad), -1);
    make_insn(OP_add, 1, &in);
    in.imm = 1; /* add has no immediate */
    assert_int_equal(isa_decode(isa_encode(&in), &bad), -1);
}

/* Every opcode: disassemble, assemble the text back, get the same instruction. */
static void test_disasm_assemble_round_trip(void **state)
{
    (void)state;
    char text[8192];
    for (int op = 0; op < OP_COUNT; op++)
        for (unsigned k = 0; k < 5; k++) {
            mp2_insn in;
            make_insn(op, k, &in);
            char fmt = isa_imm_kind((mp2_opcode)op);
            if (fmt == 'l' || fmt == 'n')
                in.imm = 0; /* label 'top' at pc 0, region name index 0 */
            mp2_program p;
            trace_init(&p, "rt.trace");
            trace_add_label(&p, "top", 0, 1);
            if (fmt == 'n')
                trace_intern_name(&p, "stage");
            trace_append(&p, &in, 2, NULL);
            FILE *fp = fmemopen(text, sizeof text, "w");
            assert_non_null(fp);
            assert_int_equal(trace_write(&p, fp), 0);
            fclose(fp);
            mp2_program q;
            assert_int_equal(trace_parse(&q, "rt.trace", text, strlen(text)), 0);
            assert_int_equal(q.n, 1);
            assert_insn_equal(&q.code[0], &in);
            trace_free(&q);
            trace_free(&p);
        }
}

/* The README's ISA table is generated from isa.def (tinspect isa --markdown). */
static void test_readme_table_current(void **state)
{
    (void)state;
    uint8_t *readme;
    size_t n;
    assert_int_equal(mp2_read_file("README.md", &readme, &n), 0);
    const char *begin = strstr((char *)readme, "<!-- isa-table-begin -->\n");
    const char *end = strstr((char *)readme, "<!-- isa-table-end -->");
    assert_non_null(begin);
    assert_non_null(end);
    begin += strlen("<!-- isa-table-begin -->\n");
    char *gen = NULL;
    size_t gn = 0;
    FILE *fp = open_memstream(&gen, &gn);
    isa_print_markdown(fp);
    fclose(fp);
    if ((size_t)(end - begin) != gn || memcmp(begin, gen, gn) != 0)
        fail_msg("README.md ISA table is out of date: run 'make isadoc'");
    free(gen);
    free(readme);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_names_unique),
        cmocka_unit_test(test_fields_fit),
        cmocka_unit_test(test_formats_well_formed),
        cmocka_unit_test(test_encode_decode_round_trip),
        cmocka_unit_test(test_disasm_assemble_round_trip),
        cmocka_unit_test(test_readme_table_current),
    };
    return cmocka_run_group_tests_name("isa", tests, NULL, NULL);
}
