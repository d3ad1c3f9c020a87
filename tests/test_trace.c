/* test_trace.c — the trace formats: parse -> write -> parse round trips of programs and PE
 * memory images, and every kind of malformed input, each with its exact one-line message
 * (checked through the library) and exit status 2 (checked through bin/tinspect). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "mp2/trace.h"
#include "mp2/util.h"
#include "testutil.h"

static char errbuf[1024];
static char tmpdir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/mp2-test-trace-%ld", (long)getpid());
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf %s && mkdir -p %s", tmpdir, tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf %s", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static const char *bin_dir(void)
{
    const char *b = getenv("BIN");
    return b && *b ? b : "bin";
}

/* Compare two programs: code, labels, names, directives, meta, comments. */
static void assert_same_program(const mp2_program *a, const mp2_program *b)
{
    assert_int_equal(a->version, b->version);
    assert_int_equal(a->n, b->n);
    for (size_t i = 0; i < a->n; i++) {
        assert_insn_equal(&a->code[i], &b->code[i]);
        if (a->comment[i] || b->comment[i]) {
            assert_non_null(a->comment[i]);
            assert_non_null(b->comment[i]);
            assert_string_equal(a->comment[i], b->comment[i]);
        }
    }
    assert_int_equal(a->nlabels, b->nlabels);
    for (size_t i = 0; i < a->nlabels; i++) {
        assert_string_equal(a->labels[i].name, b->labels[i].name);
        assert_int_equal(a->labels[i].pc, b->labels[i].pc);
    }
    assert_int_equal(a->nnames, b->nnames);
    for (size_t i = 0; i < a->nnames; i++)
        assert_string_equal(a->names[i], b->names[i]);
    assert_int_equal(a->machine_pes, b->machine_pes);
    assert_int_equal(a->machine_pmem, b->machine_pmem);
    assert_int_equal(a->pmem.present, b->pmem.present);
    if (a->pmem.present) {
        assert_string_equal(a->pmem.file, b->pmem.file);
        assert_int_equal(a->pmem.pes, b->pmem.pes);
        assert_int_equal(a->pmem.bytes, b->pmem.bytes);
        assert_int_equal(a->pmem.crc32, b->pmem.crc32);
    }
    assert_int_equal(a->output.present, b->output.present);
    assert_int_equal(a->output.width, b->output.width);
    assert_int_equal(a->output.height, b->output.height);
    assert_int_equal(a->output.addr, b->output.addr);
    assert_int_equal(a->output.type, b->output.type);
    assert_int_equal(a->output.tile_w, b->output.tile_w);
    assert_int_equal(a->output.tile_h, b->output.tile_h);
    assert_int_equal(a->output.stride_x, b->output.stride_x);
    assert_int_equal(a->output.stride_y, b->output.stride_y);
    assert_int_equal(a->nmeta, b->nmeta);
    for (size_t i = 0; i < a->nmeta; i++) {
        assert_string_equal(a->meta[i].key, b->meta[i].key);
        assert_string_equal(a->meta[i].value, b->meta[i].value);
    }
}

static void round_trip(const mp2_program *p)
{
    char *text = NULL;
    size_t n = 0;
    FILE *fp = open_memstream(&text, &n);
    assert_int_equal(trace_write(p, fp), 0);
    fclose(fp);
    mp2_program q;
    assert_int_equal(trace_parse(&q, p->path, text, n), 0);
    assert_same_program(p, &q);
    /* The canonical form is a fixed point: writing it again gives the same bytes. */
    char *text2 = NULL;
    size_t n2 = 0;
    fp = open_memstream(&text2, &n2);
    assert_int_equal(trace_write(&q, fp), 0);
    fclose(fp);
    assert_int_equal(n, n2);
    assert_memory_equal(text, text2, n);
    free(text);
    free(text2);
    trace_free(&q);
}

static void test_example_round_trip(void **state)
{
    (void)state;
    mp2_program p;
    assert_int_equal(trace_load(&p, "traces/example.trace"), 0);
    assert_true(p.n > 50);
    assert_int_equal(p.machine_pes, 1024);
    assert_string_equal(trace_meta(&p, "title"), "every instruction class");
    round_trip(&p);
    /* Its image loads and matches the directive. */
    mp2_pmem_image img;
    assert_int_equal(trace_load_pmem(&p, &img), 0);
    assert_int_equal(img.pes, 1024);
    assert_int_equal(img.bytes, 64);
    /* --fill index: word w of PE p holds p * 65536 + w */
    uint32_t w;
    memcpy(&w, img.data + 7 * 64 + 12, 4);
    assert_int_equal(w, 7u * 65536u + 3u);
    pmem_free(&img);
    trace_free(&p);
}

static void test_every_class_in_example(void **state)
{
    (void)state;
    mp2_program p;
    assert_int_equal(trace_load(&p, "traces/example.trace"), 0);
    int seen[CLASS_COUNT] = {0};
    for (size_t i = 0; i < p.n; i++)
        seen[mp2_ops[p.code[i].op].cls] = 1;
    for (int c = 0; c < CLASS_COUNT; c++)
        if (!seen[c])
            fail_msg("example.trace has no instruction of class %s", mp2_class_names[c]);
    trace_free(&p);
}

/* A program built in memory with odd values: quoted meta, labels at the end, every field. */
static void test_built_program_round_trip(void **state)
{
    (void)state;
    mp2_program p;
    trace_init(&p, "built.trace");
    p.machine_pes = 4096;
    p.machine_pmem = 65536;
    p.machine_line = 1;
    p.pmem.present = 1;
    p.pmem.file = mp2_strdup("data with space.pmem");
    p.pmem.pes = 4096;
    p.pmem.bytes = 100;
    p.pmem.crc32 = 0xdeadbeef;
    p.output = (mp2_output){1, 64, 64, 128, PIX_F32, 1, 1, 0, 4, 2};
    trace_add_meta(&p, "alg", "wto");
    trace_add_meta(&p, "note", "has \"quotes\"; and a semicolon");
    trace_add_meta(&p, "empty", "");
    for (unsigned k = 0; k < 200; k++) {
        mp2_insn in = {(uint8_t)(k % OP_COUNT), {0, 0, 0, 0}, 0};
        unsigned slot = 0;
        for (const char *f = mp2_ops[in.op].format; *f; f++) {
            if (strchr("srdm", *f))
                in.a[slot] = (uint8_t)((k + slot) % isa_slot_limit(*f)), slot++;
            else if (*f == 'i')
                in.imm = (uint32_t)(k * 1000003u);
            else if (*f == 'f') {
                float v = (float)k / 3.0f;
                memcpy(&in.imm, &v, sizeof v);
            } else if (*f == 'l')
                in.imm = k % 7 == 0 ? 200 : k / 2;
            else if (*f == 'n')
                in.imm = trace_intern_name(&p, k % 2 ? "warp" : "pps");
        }
        trace_append(&p, &in, k + 1, k % 3 ? "stage comment" : NULL);
    }
    for (unsigned pc = 0; pc <= 200; pc++) {
        char name[32];
        snprintf(name, sizeof name, "L%u", pc);
        trace_add_label(&p, name, pc, 1);
    }
    round_trip(&p);
    trace_free(&p);
}

/* ---- malformed traces ---- */

typedef struct bad_case {
    const char *name;
    const char *text;
    const char *message;  /* after "tinspect: FILE:" */
} bad_case;

#define HDR ".mp2trace 1\n"
static const bad_case bad_cases[] = {
    {"unknown opcode", HDR "    frob r1, r2\n", "2:5: unknown opcode 'frob'"},
    {"too few operands", HDR "add r1, r2\n", "2:1: 'add' takes 3 operands (reg, reg, reg), got 2"},
    {"too many operands", HDR "halt r1\n", "2:1: 'halt' takes 0 operands (none), got 1"},
    {"wrong operand kind", HDR "add r1, s2, r3\n",
     "2:9: operand 2 of 'add': expected a PE register r0..r63, got 's2'"},
    {"acu register expected", HDR "sadd s1, s2, r3\n",
     "2:14: operand 3 of 'sadd': expected an ACU register s0..s63, got 'r3'"},
    {"register out of range", HDR "mov r64, r1\n", "2:5: register 'r64' out of range (r0..r63)"},
    {"bad integer", HDR "li r1, 12abc\n",
     "2:8: operand 2 of 'li': expected a 32-bit integer, got '12abc'"},
    {"integer too big", HDR "li r1, 4294967296\n",
     "2:8: operand 2 of 'li': expected a 32-bit integer, got '4294967296'"},
    {"octal-looking integer", HDR "li r1, 010\n",
     "2:8: operand 2 of 'li': '010' has a leading zero (integers are decimal or 0x hex, never "
     "octal)"},
    {"leading zero, not octal", HDR "addi r1, r1, -08\n",
     "2:14: operand 3 of 'addi': '-08' has a leading zero (integers are decimal or 0x hex, "
     "never octal)"},
    {"plus sign", HDR "li r1, +5\n",
     "2:8: operand 2 of 'li': expected a 32-bit integer, got '+5'"},
    {"register with a leading zero", HDR "mov r07, r1\n",
     "2:5: register 'r07' has a leading zero (write r7)"},
    {"acu register with a leading zero", HDR "sli s00, 1\n",
     "2:5: register 's00' has a leading zero (write s0)"},
    {"bad float", HDR "lif r1, x1.5\n", "2:9: operand 2 of 'lif': expected a number, got 'x1.5'"},
    {"bad direction", HDR "xget r1, r2, up, 1\n",
     "2:14: operand 3 of 'xget': expected a direction (n ne e se s sw w nw), got 'up'"},
    {"bad rounding mode", HDR "ftoi r1, r2, nearest\n",
     "2:14: operand 3 of 'ftoi': expected a rounding mode (rn rz rd ru), got 'nearest'"},
    {"undefined label", HDR "jmp nowhere\n", "2:5: undefined label 'nowhere'"},
    {"duplicate label", HDR "a:\nhalt\na:\n", "4:1: duplicate label 'a' (first defined at line 2)"},
    {"missing comma", HDR "add r1 r2, r3\n",
     "2:1: 'add' takes 3 operands (reg, reg, reg), got 2"},
    {"trailing text", HDR "jmp a b\na:\n", "2:7: unexpected text after 'jmp' operands: 'b'"},
    {"missing header", "add r1, r2, r3\n", "1:1: missing '.mp2trace 1' header"},
    {"empty file", "", "1:1: missing '.mp2trace 1' header (empty trace)"},
    {"wrong version", ".mp2trace 2\n", "1:11: unsupported trace version 2 (this reads version 1)"},
    {"header twice", HDR ".mp2trace 1\n", "2:1: '.mp2trace' given twice"},
    {"unknown directive", HDR ".frame x=1\n", "2:1: unknown directive '.frame'"},
    {"directive unknown key", HDR ".machine pes=1024 speed=3\n",
     "2:19: .machine: unknown key 'speed'"},
    {"directive bad value", HDR ".machine pes=lots\n",
     "2:10: .machine: 'pes' must be a non-negative 32-bit integer, got 'lots'"},
    {"directive not key=value", HDR ".meta alg\n", "2:7: expected key=value, got 'alg'"},
    {"pmem missing key", HDR ".pmem file=a.pmem pes=4 bytes=8\n", "2:1: .pmem: missing key 'crc32'"},
    {"pmem twice", HDR ".pmem file=a pes=1 bytes=1 crc32=0\n.pmem file=a pes=1 bytes=1 crc32=0\n",
     "3:1: '.pmem' given twice (first at line 2)"},
    {"output bad type", HDR ".output width=4 height=4 addr=0 type=rgb\n",
     "2:33: .output: type must be u8 or f32, got 'rgb'"},
    {"output bad tile", HDR ".output width=4 height=4 addr=0 tile=4\n",
     "2:33: .output: 'tile' must be WxH (e.g. 4x4), got '4'"},
    {"unterminated quote", HDR ".meta a=\"open\n", "2:7: unterminated quoted value for 'a'"},
    {"garbage line", HDR "42\n", "2:1: expected an instruction or label, got '4'"},
};

static void test_bad_traces(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        const bad_case *c = &bad_cases[i];
        char path[512], want[1024], cmd[1200], err[512];
        snprintf(path, sizeof path, "%s/bad%zu.trace", tmpdir, i);
        test_write_text(path, c->text);

        /* Through the library: the exact message. */
        mp2_program p;
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        int rc = trace_load(&p, path);
        mp2_capture_errors(NULL, 0);
        snprintf(want, sizeof want, "tinspect: %s:%s", path, c->message);
        if (rc != -1 || strcmp(errbuf, want) != 0)
            fail_msg("case '%s': rc %d\n  got:  %s\n  want: %s", c->name, rc, errbuf, want);

        /* Through the binary: one line on stderr and exit status 2. */
        snprintf(err, sizeof err, "%s/bad%zu.err", tmpdir, i);
        snprintf(cmd, sizeof cmd, "%s/tinspect summary %s >/dev/null 2>%s", bin_dir(), path, err);
        int st = system(cmd);
        assert_true(WIFEXITED(st));
        if (WEXITSTATUS(st) != 2)
            fail_msg("case '%s': tinspect exited %d, want 2", c->name, WEXITSTATUS(st));
        uint8_t *out;
        size_t n;
        assert_int_equal(mp2_read_file(err, &out, &n), 0);
        snprintf(want + strlen(want), sizeof want - strlen(want), "\n");
        if (strcmp((char *)out, want) != 0)
            fail_msg("case '%s': stderr\n  got:  %s  want: %s", c->name, out, want);
        free(out);
    }
}

/* ---- .pmem images ---- */

/* The little-endian 64-bit number at b (the chunked form's offsets and sizes). */
static uint64_t le64(const uint8_t *b)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; i--)
        v = v << 8 | b[i];
    return v;
}

/* The little-endian 32-bit number at b (a column table's sizes). */
static uint32_t le32(const uint8_t *b)
{
    return (uint32_t)le64((const uint8_t[8]){b[0], b[1], b[2], b[3], 0, 0, 0, 0});
}

static void make_image(mp2_pmem_image *img, uint32_t pes, uint32_t bytes, int regs)
{
    memset(img, 0, sizeof *img);
    img->pes = pes;
    img->bytes = bytes;
    img->data = mp2_malloc((size_t)pes * bytes);
    for (size_t i = 0; i < (size_t)pes * bytes; i++)
        img->data[i] = (uint8_t)(i * 31 + i / 7);
    if (regs) {
        img->regs = mp2_malloc((size_t)pes * MP2_NREGS * 4);
        img->acu_regs = mp2_malloc(MP2_NREGS * 4);
        for (size_t i = 0; i < (size_t)pes * MP2_NREGS; i++)
            img->regs[i] = (uint32_t)(i * 2654435761u);
        for (size_t i = 0; i < MP2_NREGS; i++)
            img->acu_regs[i] = (uint32_t)i + 1000;
    }
}

static void test_pmem_round_trip(void **state)
{
    (void)state;
    /* every codec, with and without registers, chunked and in the old single stream */
    for (int z = 0; z < 6; z++)
        for (int regs = 0; regs < 2; regs++) {
            char path[512];
            snprintf(path, sizeof path, "%s/rt%d%d.pmem", tmpdir, z, regs);
            mp2_pmem_image a, b;
            make_image(&a, 64, 100, regs);
            assert_int_equal(pmem_write(path, &a, z % 3 | (z >= 3 ? MP2_PMEM_SINGLE : 0)), 0);
            uint8_t *f;
            size_t n;
            assert_int_equal(mp2_read_file(path, &f, &n), 0);
            assert_int_equal(f[8], z >= 3 ? 1 : 2); /* the version field */
            free(f);
            assert_int_equal(pmem_read(path, &b), 0);
            assert_int_equal(b.pes, 64);
            assert_int_equal(b.bytes, 100);
            assert_memory_equal(a.data, b.data, 6400);
            assert_int_equal(pmem_crc(&a), pmem_crc(&b));
            if (regs) {
                assert_non_null(b.regs);
                assert_memory_equal(a.regs, b.regs, 64 * MP2_NREGS * 4);
                assert_memory_equal(a.acu_regs, b.acu_regs, MP2_NREGS * 4);
            } else {
                assert_null(b.regs);
            }
            pmem_free(&a);
            pmem_free(&b);
        }
}

static void put32(uint8_t *b, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        b[i] = (uint8_t)(v >> (8 * i));
}

typedef enum { MUT_TRUNC_HDR, MUT_MAGIC, MUT_VERSION, MUT_HDRCRC, MUT_TRUNC_DATA, MUT_DATACRC,
               MUT_ZLIB, MUT_TRAILING } mutation;

/* Write a valid image then damage it; returns the path. */
static void damaged(const char *path, mutation m, int zlib)
{
    mp2_pmem_image a;
    make_image(&a, 16, 32, 0);
    assert_int_equal(pmem_write(path, &a, zlib | MP2_PMEM_SINGLE), 0);
    pmem_free(&a);
    uint8_t *f;
    size_t n;
    assert_int_equal(mp2_read_file(path, &f, &n), 0);
    switch (m) {
    case MUT_TRUNC_HDR: n = 20; break;
    case MUT_MAGIC: f[0] = 'X'; break;
    case MUT_VERSION: put32(f + 8, 9); put32(f + 36, mp2_crc32(f, 36)); break;
    case MUT_HDRCRC: f[12] ^= 1; break;
    case MUT_TRUNC_DATA: n -= 5; break;
    case MUT_DATACRC: f[n - 1] ^= 0x40; break;
    case MUT_ZLIB: f[45] ^= 0xff; f[46] ^= 0x55; break;
    case MUT_TRAILING: f = mp2_realloc(f, n + 3); memset(f + n, 0, 3); n += 3; break;
    }
    FILE *fp = fopen(path, "wb");
    assert_non_null(fp);
    fwrite(f, 1, n, fp);
    fclose(fp);
    free(f);
}

typedef struct bad_pmem {
    mutation m;
    int zlib;
    const char *message;  /* after "tinspect: PATH: " */
} bad_pmem;

static const bad_pmem bad_pmems[] = {
    {MUT_TRUNC_HDR, 0, "truncated header (20 bytes, a .pmem header is 40)"},
    {MUT_MAGIC, 0, "not a .pmem file (bad magic)"},
    {MUT_VERSION, 0, "unsupported .pmem version 9 (this reads versions 1 and 2)"},
    {MUT_HDRCRC, 0, "corrupt header (header checksum mismatch)"},
    {MUT_TRUNC_DATA, 0, "truncated: header says 512 payload bytes, file has 507"},
    {MUT_TRAILING, 0, "3 bytes of trailing garbage after the payload"},
    {MUT_DATACRC, 0, "checksum mismatch: data has CRC-32 0x"},
    {MUT_ZLIB, 1, "corrupt compressed data"},
};

static void count_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    (void)off;
    (void)data;
    *(size_t *)ctx += n;
}

typedef struct copy_ctx {
    uint8_t *buf;
    size_t at;
} copy_ctx;

static void copy_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    copy_ctx *c = ctx;
    assert_int_equal(off, c->at); /* in order, no gaps */
    memcpy(c->buf + off, data, n);
    c->at += n;
}

static void test_bad_pmem(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof bad_pmems / sizeof bad_pmems[0]; i++) {
        char path[512], want[2048];
        snprintf(path, sizeof path, "%s/bad%zu.pmem", tmpdir, i);
        damaged(path, bad_pmems[i].m, bad_pmems[i].zlib);
        mp2_pmem_image img;
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        int rc = pmem_read(path, &img);
        mp2_capture_errors(NULL, 0);
        snprintf(want, sizeof want, "tinspect: %s: %s", path, bad_pmems[i].message);
        if (rc != -1 || strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("pmem case %zu: rc %d\n  got:  %s\n  want: %s", i, rc, errbuf, want);
        /* The streaming reader (what mp2sim uses) says the same. */
        char tpath[512], text[512];
        snprintf(tpath, sizeof tpath, "%s/bad%zu.trace", tmpdir, i);
        snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=bad%zu.pmem pes=16 bytes=32 crc32=0\n", i);
        test_write_text(tpath, text);
        mp2_program p;
        assert_int_equal(trace_load(&p, tpath), 0);
        size_t seen = 0;
        mp2_capture_errors(errbuf, sizeof errbuf);
        rc = trace_stream_pmem(&p, count_sink, &seen);
        mp2_capture_errors(NULL, 0);
        trace_free(&p);
        /* named by the trace: the message starts with the directive's file:line */
        snprintf(want, sizeof want, "tinspect: %s:2: %s: %s", tpath, path, bad_pmems[i].message);
        if (rc != -1 || strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("streamed pmem case %zu: rc %d\n  got:  %s\n  want: %s", i, rc, errbuf, want);
    }
}

/* Streaming a good image delivers every byte once, in order, and checks the directive. */
static void test_pmem_stream(void **state)
{
    (void)state;
    for (int z = 0; z < 8; z++) { /* z & 4: the old single stream */
        char ppath[512], tpath[512], text[512];
        mp2_pmem_image a;
        /* 1.2 MB: several inflate chunks; z >= 2: a dump file with registers after the
         * memory, of which only the memory is delivered (and checked against .pmem) */
        make_image(&a, 4096, 300, z & 2);
        snprintf(ppath, sizeof ppath, "%s/s%d.pmem", tmpdir, z);
        assert_int_equal(pmem_write(ppath, &a, (z & 1) | (z & 4 ? MP2_PMEM_SINGLE : 0)), 0);
        snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=s%d.pmem pes=4096 bytes=300 crc32=0x%08x\n",
                 z, pmem_crc(&a));
        snprintf(tpath, sizeof tpath, "%s/s%d.trace", tmpdir, z);
        test_write_text(tpath, text);
        mp2_program p;
        assert_int_equal(trace_load(&p, tpath), 0);
        copy_ctx c = {mp2_calloc(4096 * 300, 1), 0};
        assert_int_equal(trace_stream_pmem(&p, copy_sink, &c), 0);
        assert_int_equal(c.at, 4096 * 300);
        assert_memory_equal(c.buf, a.data, 4096 * 300);
        trace_free(&p);
        free(c.buf);
        pmem_free(&a);
    }
}

/* The directive and the image must agree: PE count, bytes per PE, checksum; each through the
 * binary too (exit 2). */
static void test_pmem_directive_mismatch(void **state)
{
    (void)state;
    char ppath[512], tpath[512];
    mp2_pmem_image a;
    make_image(&a, 16, 32, 0);
    snprintf(ppath, sizeof ppath, "%s/img.pmem", tmpdir);
    assert_int_equal(pmem_write(ppath, &a, 1), 0);
    uint32_t crc = pmem_crc(&a);
    pmem_free(&a);
    struct {
        uint32_t pes, bytes, crc;
        const char *msg;
    } cases[] = {
        {16, 32, crc, NULL},
        {1024, 32, crc, "2: .pmem says 1024 PEs but %s holds 16"},
        {16, 64, crc, "2: .pmem says 64 bytes per PE but %s holds 32"},
        {16, 32, crc ^ 1u, "2: checksum mismatch: %s has CRC-32 0x"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char text[256], want[1024], fmt[256], cmd[1200];
        snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=img.pmem pes=%u bytes=%u crc32=0x%08x\nhalt\n",
                 cases[i].pes, cases[i].bytes, cases[i].crc);
        snprintf(tpath, sizeof tpath, "%s/mm%zu.trace", tmpdir, i);
        test_write_text(tpath, text);
        mp2_program p;
        mp2_pmem_image img;
        assert_int_equal(trace_load(&p, tpath), 0);
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        int rc = trace_load_pmem(&p, &img);
        mp2_capture_errors(NULL, 0);
        trace_free(&p);
        snprintf(cmd, sizeof cmd, "%s/tinspect summary %s >/dev/null 2>&1", bin_dir(), tpath);
        int st = system(cmd);
        assert_true(WIFEXITED(st));
        if (!cases[i].msg) {
            assert_int_equal(rc, 0);
            assert_int_equal(WEXITSTATUS(st), 0);
            pmem_free(&img);
            continue;
        }
        assert_int_equal(rc, -1);
        assert_int_equal(WEXITSTATUS(st), 2);
        snprintf(fmt, sizeof fmt, "tinspect: %%s:%s", cases[i].msg);
        snprintf(want, sizeof want, fmt, tpath, ppath);
        if (strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("mismatch case %zu:\n  got:  %s\n  want: %s", i, errbuf, want);
    }
}

/* Robustness: thousands of mutated copies of the example (byte flips, insertions, cuts) must
 * each either parse or fail with one message, never crash (run under ASan by make asan). */
static void test_mutations_never_crash(void **state)
{
    (void)state;
    uint8_t *orig;
    size_t n;
    assert_int_equal(mp2_read_file("traces/example.trace", &orig, &n), 0);
    char *buf = mp2_malloc(n + 64);
    uint32_t x = 12345;
    static const char alphabet[] = " \t\n,;:.=\"-0123456789xrsabcdefghijklmnopqrstuvwxyz\0\xff";
    int parsed = 0, rejected = 0;
    mp2_capture_errors(errbuf, sizeof errbuf);
    for (int iter = 0; iter < 3000; iter++) {
        size_t len = n;
        memcpy(buf, orig, n);
        int edits = 1 + iter % 4;
        for (int e = 0; e < edits; e++) {
            x ^= x << 13, x ^= x >> 17, x ^= x << 5;
            size_t at = x % (len ? len : 1);
            char c = alphabet[(x >> 8) % (sizeof alphabet - 1)];
            switch ((x >> 20) % 3) {
            case 0: buf[at] = c; break;
            case 1: len = at; break; /* truncate */
            default:
                if (len + 1 < n + 64) {
                    memmove(buf + at + 1, buf + at, len - at);
                    buf[at] = c;
                    len++;
                }
            }
        }
        mp2_program p;
        if (trace_parse(&p, "mut.trace", buf, len) == 0) {
            parsed++;
            trace_free(&p);
        } else {
            rejected++;
            assert_non_null(strstr(errbuf, "mut.trace:"));
        }
    }
    mp2_capture_errors(NULL, 0);
    assert_true(parsed > 0);
    assert_true(rejected > 0);
    free(buf);
    free(orig);
}

/* Number syntax that parses: decimal and 0x hex integers (with '-'), and C floating
 * constants for f32 operands (decimal, so 010 is 10.0; hex floats; inf). */
static void test_number_syntax(void **state)
{
    (void)state;
    static const char text[] = HDR "    li r1, 0x10\n    li r2, -0x10\n    li r3, 0\n"
                               "    lif r4, 010\n    lif r5, 0x1.8p1\n    lif r6, -inf\n"
                               "    li r7, -2147483648\n    li r8, 4294967295\n    halt\n";
    mp2_program p;
    assert_int_equal(trace_parse(&p, "n.trace", text, strlen(text)), 0);
    assert_int_equal(p.code[0].imm, 16);
    assert_int_equal(p.code[1].imm, 0xfffffff0u);
    assert_int_equal(p.code[2].imm, 0);
    assert_int_equal(p.code[3].imm, 0x41200000u); /* 10.0f */
    assert_int_equal(p.code[4].imm, 0x40400000u); /* 3.0f */
    assert_int_equal(p.code[5].imm, 0xff800000u);
    assert_int_equal(p.code[6].imm, 0x80000000u);
    assert_int_equal(p.code[7].imm, 0xffffffffu);
    trace_free(&p);
}

/* A .pmem image that cannot be opened or is broken: the message starts with the trace's
 * file:line of the .pmem directive. */
static void test_pmem_named_by_directive(void **state)
{
    (void)state;
    char tpath[512], ppath[512], want[1200];
    snprintf(tpath, sizeof tpath, "%s/named.trace", tmpdir);
    snprintf(ppath, sizeof ppath, "%s/named.pmem", tmpdir);
    test_write_text(tpath, ".mp2trace 1\n; the image\n.pmem file=named.pmem pes=4 bytes=8 "
                      "crc32=0x1\n    halt\n");
    unlink(ppath);
    for (int k = 0; k < 3; k++) {
        if (k == 1)
            test_write_text(ppath, "not a pmem file at all, but long enough for a header.....\n");
        if (k == 2)
            test_write_text(ppath, "MP2P");
        mp2_program p;
        mp2_pmem_image img;
        assert_int_equal(trace_load(&p, tpath), 0);
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        int rc = trace_load_pmem(&p, &img);
        mp2_capture_errors(NULL, 0);
        assert_int_equal(rc, -1);
        const char *what = k == 0 ? "cannot open" : k == 1 ? "not a .pmem file (bad magic)"
                                                           : "truncated header";
        snprintf(want, sizeof want, "tinspect: %s:3: %s: %s", tpath, ppath, what);
        if (strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("case %d:\n  got:  %s\n  want: %s", k, errbuf, want);
        mp2_capture_errors(errbuf, sizeof errbuf);
        rc = trace_stream_pmem(&p, NULL, NULL);
        mp2_capture_errors(NULL, 0);
        assert_int_equal(rc, -1);
        if (strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("stream case %d:\n  got:  %s\n  want: %s", k, errbuf, want);
        trace_free(&p);
    }
}

/* ---- chunked images: the writer one range at a time, range reads ---- */

enum { CK_PES = 100, CK_BYTES = 50, CK_CHUNK = 8 };

/* Write make_image(CK_PES, CK_BYTES, regs) with the range writer, chunk CK_CHUNK, in puts of
 * uneven lengths that do not follow the chunks; returns the image's CRC. */
static uint32_t write_chunked(const char *path, int compress, int regs, mp2_pmem_image *a)
{
    make_image(a, CK_PES, CK_BYTES, regs);
    pmem_writer *w = pmem_writer_open(path, CK_PES, CK_BYTES, regs, compress, CK_CHUNK);
    assert_non_null(w);
    assert_int_equal(pmem_writer_chunk_pes(w), CK_CHUNK);
    static const uint32_t steps[] = {1, 5, 13, 8, 0, 2, 30, 7, 34};
    uint32_t at = 0;
    for (size_t i = 0; i < sizeof steps / sizeof steps[0]; i++) {
        const uint32_t hi = at + steps[i];
        assert_int_equal(pmem_writer_put(w, at, hi, a->data + (size_t)at * CK_BYTES, CK_BYTES,
                                         NULL, regs ? a->regs + (size_t)at * MP2_NREGS : NULL,
                                         MP2_NREGS, 1), 0);
        at = hi;
    }
    assert_int_equal(at, CK_PES);
    uint32_t crc = pmem_writer_crc(w);
    assert_int_equal(crc, pmem_crc(a));
    assert_int_equal(pmem_writer_close(w, a->acu_regs), 0);
    return crc;
}

static void test_chunked_writer(void **state)
{
    (void)state;
    for (int z = MP2_PMEM_RAW; z <= MP2_PMEM_COLS; z++)
        for (int regs = 0; regs < 2; regs++) {
            char path[512];
            snprintf(path, sizeof path, "%s/w%d%d.pmem", tmpdir, z, regs);
            mp2_pmem_image a, b;
            write_chunked(path, z, regs, &a);
            assert_int_equal(pmem_read(path, &b), 0);
            assert_int_equal(b.pes, CK_PES);
            assert_int_equal(b.bytes, CK_BYTES);
            assert_memory_equal(a.data, b.data, CK_PES * CK_BYTES);
            if (regs) {
                assert_memory_equal(a.regs, b.regs, CK_PES * MP2_NREGS * 4);
                assert_memory_equal(a.acu_regs, b.acu_regs, MP2_NREGS * 4);
            }
            pmem_free(&a);
            pmem_free(&b);
        }
    /* the same bytes whatever the puts: one put of everything gives the same file */
    char p1[512], p2[512];
    mp2_pmem_image a;
    snprintf(p1, sizeof p1, "%s/w21.pmem", tmpdir);
    snprintf(p2, sizeof p2, "%s/whole.pmem", tmpdir);
    make_image(&a, CK_PES, CK_BYTES, 1);
    pmem_writer *w = pmem_writer_open(p2, CK_PES, CK_BYTES, 1, MP2_PMEM_ZSTD, CK_CHUNK);
    assert_int_equal(pmem_writer_put(w, 0, CK_PES, a.data, CK_BYTES, NULL, a.regs, MP2_NREGS, 1), 0);
    assert_int_equal(pmem_writer_close(w, a.acu_regs), 0);
    uint8_t *f1, *f2;
    size_t n1, n2;
    assert_int_equal(mp2_read_file(p1, &f1, &n1), 0);
    assert_int_equal(mp2_read_file(p2, &f2, &n2), 0);
    assert_int_equal(n1, n2);
    assert_memory_equal(f1, f2, n1);
    free(f1);
    free(f2);
    /* the single-stream form has no LZ4: one line, no file */
    snprintf(p2, sizeof p2, "%s/single_lz4.pmem", tmpdir);
    mp2_set_progname("tinspect");
    mp2_capture_errors(errbuf, sizeof errbuf);
    assert_int_equal(pmem_write(p2, &a, MP2_PMEM_LZ4 | MP2_PMEM_SINGLE), -1);
    mp2_capture_errors(NULL, 0);
    assert_non_null(strstr(errbuf, "single_lz4.pmem: the single-stream form is stored, zlib or "
                                   "zstd"));
    assert_int_equal(access(p2, F_OK), -1);
    /* misuse: a put out of order, a close before the last PE (no file is left) */
    snprintf(p2, sizeof p2, "%s/partial.pmem", tmpdir);
    w = pmem_writer_open(p2, CK_PES, CK_BYTES, 0, MP2_PMEM_RAW, 0);
    assert_non_null(w);
    assert_int_equal(pmem_writer_chunk_pes(w), 64); /* the default: a power of two, <= pes */
    mp2_set_progname("tinspect");
    mp2_capture_errors(errbuf, sizeof errbuf);
    assert_int_equal(pmem_writer_put(w, 3, 5, a.data, CK_BYTES, NULL, NULL, 0, 0), -1);
    mp2_capture_errors(NULL, 0);
    assert_non_null(strstr(errbuf, "PEs 3..5 put out of order (next is PE 0 of 100)"));
    assert_int_equal(pmem_writer_put(w, 0, 10, a.data, CK_BYTES, NULL, NULL, 0, 0), 0);
    mp2_capture_errors(errbuf, sizeof errbuf);
    assert_int_equal(pmem_writer_close(w, NULL), -1);
    mp2_capture_errors(NULL, 0);
    assert_non_null(strstr(errbuf, "partial.pmem: closed after 10 of 100 PEs"));
    assert_int_equal(access(p2, F_OK), -1);
    pmem_free(&a);
}

/* The writer's default chunk: a power of two of about 4 MiB, or with the column form columns of
 * 32 KiB where the chunk stays within 64 MiB; never more PEs than the image has.  An aborted
 * writer leaves no file. */
static void test_default_chunk(void **state)
{
    (void)state;
    static const struct {
        uint32_t pes, bytes;
        int regs, form;
        uint32_t chunk;
    } cases[] = {
        {16384, 54988, 0, MP2_PMEM_RAW, 64},    /* 4 MiB / 54988 bytes */
        {16384, 54988, 0, MP2_PMEM_LZ4, 64},
        {16384, 54988, 0, MP2_PMEM_COLS, 1024}, /* 32 KiB columns: 54 MiB a chunk */
        {16384, 65536, 1, MP2_PMEM_COLS, 512},  /* 1024 PEs with their registers: > 64 MiB */
        {16384, 65536, 0, MP2_PMEM_COLS, 1024}, /* without: 64 MiB exactly */
        {16384, 200000, 0, MP2_PMEM_COLS, 256}, /* 512 would be 98 MiB */
        {16384, 7944, 1, MP2_PMEM_COLS, 1024},
        {100, 54988, 0, MP2_PMEM_COLS, 64},     /* at most the PEs there are, a power of two */
        {16384, 3000000, 0, MP2_PMEM_RAW, 1},   /* more than 2 MiB a PE: one PE a chunk */
        {16384, 3000000, 0, MP2_PMEM_COLS, 16}, /* 48 MB */
    };
    char path[512];
    snprintf(path, sizeof path, "%s/chunk.pmem", tmpdir);
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        pmem_writer *w = pmem_writer_open(path, cases[i].pes, cases[i].bytes, cases[i].regs,
                                          cases[i].form, 0);
        assert_non_null(w);
        if (pmem_writer_chunk_pes(w) != cases[i].chunk)
            fail_msg("case %zu: %u PEs a chunk, expected %u", i, pmem_writer_chunk_pes(w),
                     cases[i].chunk);
        pmem_writer_abort(w);
        assert_int_equal(access(path, F_OK), -1);
    }
}

/* A place that gives at most `room` bytes at a time into a buffer of the range. */
typedef struct range_buf {
    uint8_t *buf;
    size_t size, room;
    size_t calls;
} range_buf;

static uint8_t *range_place(void *ctx, size_t off, size_t *room)
{
    range_buf *r = ctx;
    assert_true(off < r->size);
    r->calls++;
    *room = r->size - off < r->room ? r->size - off : r->room;
    return r->buf + off;
}

static void write_ck_trace(const char *tpath, const char *pmem, uint32_t crc)
{
    char text[512];
    snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=%s pes=%d bytes=%d crc32=0x%08x\n",
             pmem, CK_PES, CK_BYTES, crc);
    test_write_text(tpath, text);
}

/* Range reads of chunked and single-stream images: every range, across chunk boundaries,
 * gets exactly its PEs' bytes at offsets from its first PE. */
static void test_pmem_range(void **state)
{
    (void)state;
    static const uint32_t ranges[][2] = {{0, CK_PES}, {0, 1}, {3, 5}, {7, 9}, {8, 16},
                                         {15, 41}, {95, CK_PES}, {99, CK_PES}, {40, 48}};
    for (int form = 0; form < 6; form++) { /* chunked zstd, raw; single zlib, raw; chunked lz4,
                                               columns */
        char ppath[512], tpath[512], name[64];
        snprintf(name, sizeof name, "r%d.pmem", form);
        snprintf(ppath, sizeof ppath, "%s/%s", tmpdir, name);
        snprintf(tpath, sizeof tpath, "%s/r%d.trace", tmpdir, form);
        mp2_pmem_image a;
        if (form < 2 || form >= 4) {
            write_chunked(ppath, form == 0   ? MP2_PMEM_ZSTD
                                 : form == 4 ? MP2_PMEM_LZ4
                                 : form == 5 ? MP2_PMEM_COLS
                                             : MP2_PMEM_RAW,
                          form == 0 || form == 5, &a);
        } else {
            make_image(&a, CK_PES, CK_BYTES, form == 2);
            assert_int_equal(pmem_write(ppath, &a, (form == 2) | MP2_PMEM_SINGLE), 0);
        }
        write_ck_trace(tpath, name, pmem_crc(&a));
        mp2_program p;
        assert_int_equal(trace_load(&p, tpath), 0);
        for (size_t i = 0; i < sizeof ranges / sizeof ranges[0]; i++) {
            const uint32_t lo = ranges[i][0], hi = ranges[i][1];
            range_buf r = {mp2_calloc((size_t)(hi - lo) * CK_BYTES, 1),
                           (size_t)(hi - lo) * CK_BYTES, 17, 0};
            if (trace_place_pmem_range(&p, lo, hi, range_place, &r) != 0)
                fail_msg("form %d range %u..%u failed", form, lo, hi);
            assert_memory_equal(r.buf, a.data + (size_t)lo * CK_BYTES, r.size);
            assert_true(r.calls >= (r.size + 16) / 17); /* windows of at most 17 bytes */
            free(r.buf);
        }
        /* outside the image: one line */
        uint8_t one[CK_BYTES];
        range_buf r = {one, sizeof one, sizeof one, 0};
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        assert_int_equal(trace_place_pmem_range(&p, 99, 101, range_place, &r), -1);
        mp2_capture_errors(NULL, 0);
        assert_non_null(strstr(errbuf, ":2: PE range 99..101 is outside the image's 100 PEs"));
        trace_free(&p);
        pmem_free(&a);
    }
}

/* Damage to one chunk: a read of that chunk is one line naming the file and the chunk; a
 * range elsewhere still reads (only the covering chunks are decoded).  A truncated or
 * damaged index is one line too. */
static void test_chunked_damage(void **state)
{
    (void)state;
    for (int z = MP2_PMEM_RAW; z <= MP2_PMEM_COLS; z++) {
        for (int m = 0; m < 4; m++) {
            char ppath[512], tpath[512], name[64], want[1400];
            snprintf(name, sizeof name, "d%d%d.pmem", z, m);
            snprintf(ppath, sizeof ppath, "%s/%s", tmpdir, name);
            snprintf(tpath, sizeof tpath, "%s/d%d%d.trace", tmpdir, z, m);
            mp2_pmem_image a;
            uint32_t crc = write_chunked(ppath, z, 0, &a);
            uint8_t *f;
            size_t n;
            assert_int_equal(mp2_read_file(ppath, &f, &n), 0);
            /* chunk 1 starts where the index's entry 1 says */
            const uint64_t ioff = le64(f + 40), c1 = le64(f + ioff + MP2_PMEM2_ENTRY),
                           s1 = le64(f + ioff + MP2_PMEM2_ENTRY + 8);
            const char *what;
            if (m == 0) { /* a byte inside chunk 1 */
                f[c1 + s1 / 2] ^= 0x5a;
                what = z == MP2_PMEM_RAW ? "chunk 1 (PEs 8..15): checksum mismatch: data has CRC-32"
                                         : "chunk 1 (PEs 8..15): ";
            } else if (m == 1) { /* the file cut inside the index */
                n -= 10;
                what = "truncated index: header says 13 chunks indexed at byte";
            } else if (m == 2) { /* a byte of the index */
                f[ioff + 2 * MP2_PMEM2_ENTRY + 16] ^= 1;
                what = "corrupt index (index checksum mismatch)";
            } else { /* the header */
                f[24] ^= 1;
                what = "corrupt header (header checksum mismatch)";
            }
            test_write_bytes(ppath, f, n);
            free(f);
            write_ck_trace(tpath, name, crc);
            mp2_program p;
            assert_int_equal(trace_load(&p, tpath), 0);
            range_buf r = {mp2_calloc(CK_PES * CK_BYTES, 1), CK_PES * CK_BYTES,
                           CK_PES * CK_BYTES, 0};
            mp2_set_progname("tinspect");
            for (int how = 0; how < 3; how++) {
                mp2_capture_errors(errbuf, sizeof errbuf);
                int rc = how == 0   ? trace_place_pmem_range(&p, 4, 12, range_place, &r)
                         : how == 1 ? trace_place_pmem(&p, range_place, &r)
                                    : trace_stream_pmem(&p, count_sink, &(size_t){0});
                mp2_capture_errors(NULL, 0);
                snprintf(want, sizeof want, "tinspect: %s:2: %s: %s", tpath, ppath, what);
                if (rc != -1 || strncmp(errbuf, want, strlen(want)) != 0)
                    fail_msg("form %d damage %d read %d: rc %d\n  got:  %s\n  want: %s", z, m,
                             how, rc, errbuf, want);
                const char *nl = strchr(errbuf, '\n'); /* one line */
                assert_true(!nl || nl[1] == '\0');
            }
            /* the whole-image reader says it the same way, without the directive */
            mp2_pmem_image b;
            mp2_capture_errors(errbuf, sizeof errbuf);
            assert_int_equal(pmem_read(ppath, &b), -1);
            mp2_capture_errors(NULL, 0);
            snprintf(want, sizeof want, "tinspect: %s: %s", ppath, what);
            if (strncmp(errbuf, want, strlen(want)) != 0)
                fail_msg("form %d damage %d whole: got %s want %s", z, m, errbuf, want);
            if (m == 0) { /* PEs 16..99 do not need chunk 1 */
                r.size = (CK_PES - 16) * CK_BYTES;
                assert_int_equal(trace_place_pmem_range(&p, 16, CK_PES, range_place, &r), 0);
                assert_memory_equal(r.buf, a.data + 16 * CK_BYTES, r.size);
                r.size = 8 * CK_BYTES;
                assert_int_equal(trace_place_pmem_range(&p, 0, 8, range_place, &r), 0);
                assert_memory_equal(r.buf, a.data, r.size);
            }
            free(r.buf);
            trace_free(&p);
            pmem_free(&a);
        }
    }
}

/* What trace_load_pmem_units hands on, put back PE-major into buf (PEs from the range's
 * first): how many units came the same on every PE, as columns placed (each in a buffer of
 * its own, copied in after the read) or given, and pieces of other forms; how often it said
 * the places were reserved (ready), and the reservations and placings made by then. */
typedef struct unit_rec {
    uint8_t *buf;
    uint32_t bytes;
    unsigned same, cols, sunk, placed, reserved;
    unsigned ready, reserved_then, placed_then;
    struct { uint32_t p, n, a, w; uint8_t *d; } put[128];
} unit_rec;

static void rec_same(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v, uint32_t w)
{
    unit_rec *r = ctx;
    for (uint32_t i = p; i < p + n; i++)
        memcpy(r->buf + (size_t)i * r->bytes + a, v, w);
    r->same++;
}

static void rec_col(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d, uint32_t w)
{
    unit_rec *r = ctx;
    for (uint32_t i = 0; i < n; i++)
        memcpy(r->buf + (size_t)(p + i) * r->bytes + a, d + (size_t)i * w, w);
    r->cols++;
}

static uint8_t *rec_place(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    unit_rec *r = ctx;
    if (r->placed == 128)
        return NULL;
    r->put[r->placed].p = p;
    r->put[r->placed].n = n;
    r->put[r->placed].a = a;
    r->put[r->placed].w = w;
    return r->put[r->placed++].d = mp2_malloc((size_t)n * w);
}

static void rec_reserve(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    unit_rec *r = ctx;
    (void)p, (void)n, (void)a, (void)w;
    assert_int_equal(r->placed, 0); /* the first pass comes before the whole chunks' columns */
    r->reserved++;
}

static void rec_ready(void *ctx, unsigned threads)
{
    unit_rec *r = ctx;
    assert_int_equal(threads, 1); /* the threads rec_read asks for */
    r->ready++;
    r->reserved_then = r->reserved;
    r->placed_then = r->placed;
}

static void rec_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    unit_rec *r = ctx;
    memcpy(r->buf + off, data, n);
    r->sunk++;
}

/* Read PEs [lo, hi) of the image p names through trace_load_pmem_units into r (rc of it). */
static int rec_read(const mp2_program *p, uint32_t lo, uint32_t hi, unit_rec *r)
{
    memset(r, 0, sizeof *r);
    r->bytes = p->pmem.bytes;
    r->buf = mp2_calloc((size_t)(hi - lo) * r->bytes, 1);
    const pmem_units u = {r, rec_sink, rec_same, rec_place, rec_col, rec_reserve, 1, rec_ready};
    int rc = trace_load_pmem_units(p, lo, hi, &u);
    for (unsigned i = 0; i < r->placed; i++) {
        rec_col(r, r->put[i].p, r->put[i].n, r->put[i].a, r->put[i].d, r->put[i].w);
        free(r->put[i].d);
    }
    r->cols -= r->placed;
    return rc;
}

/* A consumer that keeps nothing, safe on any number of threads. */
static void none_same(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v, uint32_t w)
{
    (void)ctx, (void)p, (void)n, (void)a, (void)v, (void)w;
}

static void none_col(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d, uint32_t w)
{
    (void)ctx, (void)p, (void)n, (void)a, (void)d, (void)w;
}

/* Bytes 0..51 of a chunked header, and an index, given back their CRCs after a change. */
static void fix_crcs(uint8_t *f)
{
    const uint64_t ioff = le64(f + 40);
    uint32_t nchunks = (uint32_t)f[28] | (uint32_t)f[29] << 8;
    size_t ilen = (size_t)nchunks * MP2_PMEM2_ENTRY + ((f[20] & MP2_PMEM_F_REGS) ? MP2_NREGS * 4 : 0);
    put32(f + ioff + ilen, mp2_crc32(f + ioff, ilen));
    put32(f + 52, mp2_crc32(f, 52));
}

/* Which kind the writer gives a column: LZ4 only where the block takes at most a quarter of
 * the column's bytes, else the column as it is (it is read straight into place, which costs
 * less than decoding): a column of runs is in LZ4, one that LZ4 would store in about half
 * of its bytes as it is; both read back the same. */
static void test_columns_kind_rule(void **state)
{
    (void)state;
    enum { CP = 64, CB = 2 * MP2_PMEM_COL };
    mp2_pmem_image a;
    make_image(&a, CP, CB, 0);
    uint32_t x = 777;
    uint8_t prev[16] = {0};
    for (uint32_t p = 0; p < CP; p++) {
        uint8_t *r = a.data + (size_t)p * CB;
        memset(r, (int)(p & 3), MP2_PMEM_COL); /* unit 0: runs */
        for (uint32_t i = 0; i < MP2_PMEM_COL; i++) { /* unit 1: 16 new bytes, then them again */
            if (i < 16) {
                x ^= x << 13, x ^= x >> 17, x ^= x << 5;
                prev[i] = (uint8_t)x;
            }
            r[MP2_PMEM_COL + i] = prev[i % 16];
        }
    }
    char path[512];
    snprintf(path, sizeof path, "%s/kinds.pmem", tmpdir);
    pmem_writer *w = pmem_writer_open(path, CP, CB, 0, MP2_PMEM_COLS, CP);
    assert_non_null(w);
    assert_int_equal(pmem_writer_put(w, 0, CP, a.data, CB, NULL, NULL, 0, 1), 0);
    assert_int_equal(pmem_writer_close(w, NULL), 0);
    uint8_t *f;
    size_t n;
    assert_int_equal(mp2_read_file(path, &f, &n), 0);
    const uint64_t ioff = le64(f + 40), c0 = le64(f + ioff), sz = le64(f + ioff + 8);
    assert_int_equal(f[c0], 1);     /* runs: in LZ4 */
    assert_int_equal(f[c0 + 1], 2); /* half: as it is */
    /* the second column's stored size is its whole size, and the chunk holds it whole */
    assert_int_equal(f[c0 + 8] | f[c0 + 9] << 8 | f[c0 + 10] << 16, CP * MP2_PMEM_COL);
    assert_true(sz > (uint64_t)CP * MP2_PMEM_COL);
    free(f);
    mp2_pmem_image b;
    assert_int_equal(pmem_read(path, &b), 0);
    assert_memory_equal(a.data, b.data, CP * CB);
    pmem_free(&b);
    pmem_free(&a);
}

/* The column form: units the same on a chunk's PEs stored once, the rest as columns, in LZ4
 * where LZ4 stores them in a quarter of their bytes or less, else as they are; read whole,
 * by range and unit by unit (columns of whole chunks placed, of cut chunks given); other
 * forms through the units reader go to its sink; damage to the column table, to a column, to
 * a chunk's memory CRC and to the flags is one line. */
static void test_columns_form(void **state)
{
    (void)state;
    enum { CP = 100, CB = 3 * MP2_PMEM_COL + 5, CC = 8 };
    mp2_pmem_image a;
    make_image(&a, CP, CB, 1);
    uint32_t x = 12345;
    for (uint32_t p = 0; p < CP; p++) { /* unit 0 zero, 2 the same in each chunk, 3 everywhere */
        uint8_t *r = a.data + (size_t)p * CB;
        memset(r, 0, MP2_PMEM_COL);
        memset(r + 2 * MP2_PMEM_COL, (int)(p / CC), MP2_PMEM_COL);
        memset(r + 3 * MP2_PMEM_COL, 0x33, 5);
        /* unit 1 a column: of noise (stored as it is) in chunks 2, 5, 8 and 11, of a pattern
         * that LZ4 stores in under a quarter of its bytes in the others */
        for (uint32_t i = 0; i < MP2_PMEM_COL; i++) {
            x ^= x << 13, x ^= x >> 17, x ^= x << 5;
            r[MP2_PMEM_COL + i] = p / CC % 3 == 2 ? (uint8_t)x : (uint8_t)(p & 1);
        }
    }
    char ppath[512], tpath[512], lpath[512], text[512];
    snprintf(ppath, sizeof ppath, "%s/cols.pmem", tmpdir);
    snprintf(tpath, sizeof tpath, "%s/cols.trace", tmpdir);
    snprintf(lpath, sizeof lpath, "%s/lz4.pmem", tmpdir);
    pmem_writer *w = pmem_writer_open(ppath, CP, CB, 1, MP2_PMEM_COLS, CC);
    assert_int_equal(pmem_writer_put(w, 0, CP, a.data, CB, NULL, a.regs, MP2_NREGS, 1), 0);
    assert_int_equal(pmem_writer_close(w, a.acu_regs), 0);
    w = pmem_writer_open(lpath, CP, CB, 1, MP2_PMEM_LZ4, CC);
    assert_int_equal(pmem_writer_put(w, 0, CP, a.data, CB, NULL, a.regs, MP2_NREGS, 1), 0);
    assert_int_equal(pmem_writer_close(w, a.acu_regs), 0);
    mp2_pmem_image b;
    assert_int_equal(pmem_read(ppath, &b), 0);
    assert_memory_equal(a.data, b.data, CP * CB);
    assert_memory_equal(a.regs, b.regs, CP * MP2_NREGS * 4);
    assert_memory_equal(a.acu_regs, b.acu_regs, MP2_NREGS * 4);
    pmem_free(&b);
    snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=cols.pmem pes=%d bytes=%d crc32=0x%08x\n",
             CP, CB, pmem_crc(&a));
    test_write_text(tpath, text);
    mp2_program p;
    assert_int_equal(trace_load(&p, tpath), 0);
    static const uint32_t ranges[][2] = {{0, CP}, {3, 5}, {8, 16}, {15, 41}, {99, CP}};
    for (size_t i = 0; i < sizeof ranges / sizeof ranges[0]; i++) {
        const uint32_t lo = ranges[i][0], hi = ranges[i][1];
        unit_rec r;
        assert_int_equal(rec_read(&p, lo, hi, &r), 0);
        assert_memory_equal(r.buf, a.data + (size_t)lo * CB, (size_t)(hi - lo) * CB);
        /* per chunk: units 0, 2 and 3 the same, unit 1 a column */
        const uint32_t chunks = (hi - 1) / CC - lo / CC + 1;
        assert_int_equal(r.same, 3 * chunks);
        assert_int_equal(r.placed + r.cols, chunks);
        unsigned whole = 0; /* the chunks all of whose PEs are read: announced, then placed */
        for (uint32_t c0 = 0; c0 < CP; c0 += CC)
            whole += c0 >= lo && (c0 + CC < CP ? c0 + CC : CP) <= hi;
        assert_int_equal(r.reserved, whole);
        assert_int_equal(r.placed, whole);
        /* said once, after every reservation and before any column is placed */
        assert_int_equal(r.ready, 1);
        assert_int_equal(r.reserved_then, whole);
        assert_int_equal(r.placed_then, 0);
        assert_int_equal(r.sunk, 0);
        free(r.buf);
    }
    trace_free(&p);
    /* another form through the units reader: its sink, PE-major */
    snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=lz4.pmem pes=%d bytes=%d crc32=0x%08x\n",
             CP, CB, pmem_crc(&a));
    test_write_text(tpath, text);
    assert_int_equal(trace_load(&p, tpath), 0);
    unit_rec r;
    assert_int_equal(rec_read(&p, 15, 41, &r), 0);
    assert_memory_equal(r.buf, a.data + 15 * CB, 26 * CB);
    assert_true(r.sunk > 0 && r.same == 0 && r.cols == 0 && r.placed == 0);
    free(r.buf);
    trace_free(&p);
    /* damage, each to a fresh copy: chunk 1's first kind, its first column's size, chunk 2's
     * memory CRC in the index (with the index's own CRC fixed), the flags (header CRC
     * fixed) */
    uint8_t *f0;
    size_t n;
    assert_int_equal(mp2_read_file(ppath, &f0, &n), 0);
    /* chunks 1 and 2's starts, 3 and 10's ends */
    const uint64_t ioff = le64(f0 + 40), c1 = le64(f0 + ioff + MP2_PMEM2_ENTRY),
                   c2 = le64(f0 + ioff + 2 * MP2_PMEM2_ENTRY),
                   e3 = le64(f0 + ioff + 4 * MP2_PMEM2_ENTRY),
                   e10 = le64(f0 + ioff + 11 * MP2_PMEM2_ENTRY);
    /* unit 1's kind in each chunk: in LZ4, but as it is in every third; the table of
     * chunk 2 (4 kinds, sizes of its column and registers), its units stored once (69
     * bytes), then its column, 8 PEs x 32 bytes */
    for (uint32_t k = 0; k * CC < CP; k++)
        assert_int_equal(f0[le64(f0 + ioff + k * MP2_PMEM2_ENTRY) + 1], k % 3 == 2 ? 2 : 1);
    assert_int_equal(f0[c2 + 4] | f0[c2 + 5] << 8, CC * MP2_PMEM_COL);
    snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=cols.pmem pes=%d bytes=%d crc32=0x%08x\n",
             CP, CB, pmem_crc(&a));
    test_write_text(tpath, text);
    for (int m = 0; m < 8; m++) {
        uint8_t *f = mp2_malloc(n);
        memcpy(f, f0, n);
        const char *whole, *units;
        if (m == 0) {
            f[c1] = 3;
            whole = units = "chunk 1 (PEs 8..15): corrupt compressed data (unknown unit kind)";
        } else if (m == 6) {
            f[c2 + 4] ^= 1; /* the size of a column stored as it is */
            whole = units = "chunk 2 (PEs 16..23): corrupt compressed data (a column stored as "
                            "it is has the wrong size)";
        } else if (m == 7) {
            f[c2 + 4 + 8 + 69 + 100] ^= 4; /* a byte of that column */
            whole = units = "chunk 2 (PEs 16..23): checksum mismatch: data has CRC-32";
        } else if (m == 1) {
            f[c1 + 4] ^= 1; /* the table is 4 bytes of kinds, then the sizes */
            whole = units = "chunk 1 (PEs 8..15): corrupt compressed data (column sizes do not add "
                            "up)";
        } else if (m == 2) {
            f[ioff + 2 * MP2_PMEM2_ENTRY + 20] ^= 1;
            fix_crcs(f);
            whole = "chunk 2 (PEs 16..23): checksum mismatch: memory has CRC-32";
            units = "checksum mismatch: the chunks' memory has CRC-32";
        } else if (m == 3) {
            f[20] = MP2_PMEM_F_COLS | MP2_PMEM_F_REGS;
            fix_crcs(f);
            whole = units = "unknown flags 0x12";
        } else {
            /* the registers' block of chunk 10 (the second pass, a later thread's), and with
             * m 5 chunk 3's too: chunk 3 is said */
            f[e10 - 3] ^= 0x40;
            if (m == 5)
                f[e3 - 3] ^= 0x40;
            whole = units = m == 4 ? "chunk 10 (PEs 80..87): " : "chunk 3 (PEs 24..31): ";
        }
        test_write_bytes(ppath, f, n);
        free(f);
        char want[1400];
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        assert_int_equal(pmem_read(ppath, &b), -1);
        mp2_capture_errors(NULL, 0);
        snprintf(want, sizeof want, "tinspect: %s: %s", ppath, whole);
        if (strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("damage %d whole: got %s want %s", m, errbuf, want);
        assert_int_equal(trace_load(&p, tpath), 0);
        mp2_capture_errors(errbuf, sizeof errbuf);
        assert_int_equal(rec_read(&p, 0, CP, &r), -1);
        mp2_capture_errors(NULL, 0);
        free(r.buf);
        snprintf(want, sizeof want, "tinspect: %s:2: %s: %s", tpath, ppath, units);
        if (strncmp(errbuf, want, strlen(want)) != 0)
            fail_msg("damage %d units: got %s want %s", m, errbuf, want);
        const char *nl = strchr(errbuf, '\n'); /* one line */
        assert_true(!nl || nl[1] == '\0');
        /* on three threads: the same line */
        char one[sizeof errbuf];
        strcpy(one, errbuf);
        const pmem_units three = {NULL, NULL, none_same, NULL, none_col, NULL, 3, NULL};
        mp2_capture_errors(errbuf, sizeof errbuf);
        assert_int_equal(trace_load_pmem_units(&p, 0, CP, &three), -1);
        mp2_capture_errors(NULL, 0);
        assert_string_equal(errbuf, one);
        trace_free(&p);
    }
    free(f0);
    pmem_free(&a);
}

/* Chunks in columns of 32 KB, each read in several parts with each part's columns checked
 * as it comes: units stored once and a column in LZ4 among the columns stored as they are,
 * a last unit shorter than the rest, with registers.  The image reads back whole, through the
 * units reader (columns placed) on one thread and three; a byte changed in a column stored
 * as it is, in the first part of a chunk, in its middle and in its last, is said as that
 * chunk's checksum mismatch. */
static void test_columns_parts(void **state)
{
    (void)state;
    enum { CP = 2048, CC = 1024, U = 40, CB = U * MP2_PMEM_COL + 7 };
    mp2_pmem_image a;
    make_image(&a, CP, CB, 1);
    uint32_t x = 99;
    for (uint32_t p = 0; p < CP; p++) {
        uint8_t *r = a.data + (size_t)p * CB;
        for (uint32_t i = 0; i < CB; i++) {
            x ^= x << 13, x ^= x >> 17, x ^= x << 5;
            r[i] = (uint8_t)x; /* noise: stored as it is */
        }
        memset(r + 5 * MP2_PMEM_COL, 0x55, MP2_PMEM_COL);          /* unit 5 stored once */
        memset(r + 17 * MP2_PMEM_COL, (int)(p & 3), MP2_PMEM_COL); /* unit 17 in LZ4 */
    }
    char ppath[512], tpath[512], text[512];
    snprintf(ppath, sizeof ppath, "%s/parts.pmem", tmpdir);
    snprintf(tpath, sizeof tpath, "%s/parts.trace", tmpdir);
    pmem_writer *w = pmem_writer_open(ppath, CP, CB, 1, MP2_PMEM_COLS, CC);
    assert_non_null(w);
    assert_int_equal(pmem_writer_put(w, 0, CP, a.data, CB, NULL, a.regs, MP2_NREGS, 1), 0);
    assert_int_equal(pmem_writer_close(w, a.acu_regs), 0);
    mp2_pmem_image b;
    assert_int_equal(pmem_read(ppath, &b), 0);
    assert_memory_equal(a.data, b.data, (size_t)CP * CB);
    assert_memory_equal(a.regs, b.regs, (size_t)CP * MP2_NREGS * 4);
    pmem_free(&b);
    snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=parts.pmem pes=%d bytes=%d crc32=0x%08x\n",
             CP, CB, pmem_crc(&a));
    test_write_text(tpath, text);
    mp2_program p;
    assert_int_equal(trace_load(&p, tpath), 0);
    unit_rec r;
    assert_int_equal(rec_read(&p, 0, CP, &r), 0);
    assert_memory_equal(r.buf, a.data, (size_t)CP * CB);
    assert_int_equal(r.same, 2);           /* unit 5 of each chunk */
    assert_int_equal(r.placed, 2 * U); /* every other unit (unit 17 decoded into its place) */
    free(r.buf);
    trace_free(&p);
    uint8_t *f0;
    size_t n;
    assert_int_equal(mp2_read_file(ppath, &f0, &n), 0);
    /* chunk 1: its table (U + 1 kinds padded to 44, then U column sizes and the registers'
     * size), its unit stored once, then its columns, CC x 32 bytes each (the one in LZ4, unit
     * 17's, smaller), the last unit's CC x 7 bytes, the registers in LZ4; parts of 256 KB: 8
     * columns */
    const uint64_t ioff = le64(f0 + 40), c1 = le64(f0 + ioff + MP2_PMEM2_ENTRY),
                   end = c1 + le64(f0 + ioff + MP2_PMEM2_ENTRY + 8);
    const size_t tab = (U + 4) / 4 * 4, head = tab + 4 * (size_t)(U + 1),
                 col0 = c1 + head + MP2_PMEM_COL;
    assert_int_equal(f0[c1 + 5], 0);
    assert_int_equal(f0[c1 + 17], 1);
    assert_int_equal(f0[c1 + 0], 2);
    assert_int_equal(f0[c1 + U], 2);
    assert_int_equal(le32(f0 + c1 + tab + 4 * (U - 1)), CC * 7); /* the last unit's column */
    const size_t last = end - le32(f0 + c1 + tab + 4 * U) - CC * 7;
    /* in the first part (column 0), the second (column 10: unit 11), the last (unit U) */
    const size_t at[] = {col0 + 100, col0 + 10 * CC * MP2_PMEM_COL + 7, last + 3000};
    for (size_t m = 0; m < sizeof at / sizeof at[0]; m++) {
        uint8_t *f = mp2_malloc(n);
        memcpy(f, f0, n);
        f[at[m]] ^= 0x10;
        test_write_bytes(ppath, f, n);
        free(f);
        mp2_set_progname("tinspect");
        mp2_capture_errors(errbuf, sizeof errbuf);
        assert_int_equal(pmem_read(ppath, &b), -1);
        mp2_capture_errors(NULL, 0);
        assert_non_null(strstr(errbuf, "chunk 1 (PEs 1024..2047): checksum mismatch: data has"));
        assert_int_equal(trace_load(&p, tpath), 0);
        for (unsigned t = 1; t <= 3; t += 2) {
            const pmem_units u = {NULL, NULL, none_same, NULL, none_col, NULL, t, NULL};
            mp2_capture_errors(errbuf, sizeof errbuf);
            assert_int_equal(rec_read(&p, 0, CP, &r), -1);
            mp2_capture_errors(NULL, 0);
            free(r.buf);
            assert_non_null(strstr(errbuf, "chunk 1 (PEs 1024..2047): checksum mismatch"));
            mp2_capture_errors(errbuf, sizeof errbuf);
            assert_int_equal(trace_load_pmem_units(&p, 0, CP, &u), -1);
            mp2_capture_errors(NULL, 0);
            assert_non_null(strstr(errbuf, "chunk 1 (PEs 1024..2047): checksum mismatch"));
        }
        trace_free(&p);
    }
    free(f0);
    pmem_free(&a);
}

/* Committed traces whose images are version 1 single streams: they load whole and by range,
 * and the range reads agree with the whole image. */
static void test_old_images_load(void **state)
{
    (void)state;
    static const char *const traces[] = {"traces/core_image.trace", "traces/example.trace",
                                         "traces/frames/head64_wto_t10_none_4k.trace"};
    for (size_t t = 0; t < sizeof traces / sizeof traces[0]; t++) {
        mp2_program p;
        mp2_pmem_image img;
        assert_int_equal(trace_load(&p, traces[t]), 0);
        char *path = trace_resolve(&p, p.pmem.file);
        uint8_t *f;
        size_t n;
        assert_int_equal(mp2_read_file(path, &f, &n), 0);
        assert_int_equal(f[8], 1);
        free(f);
        free(path);
        assert_int_equal(trace_load_pmem(&p, &img), 0);
        const uint32_t lo = p.pmem.pes / 3, hi = p.pmem.pes / 3 * 2 + 1;
        range_buf r = {mp2_calloc((size_t)(hi - lo) * p.pmem.bytes, 1),
                       (size_t)(hi - lo) * p.pmem.bytes, 1000, 0};
        assert_int_equal(trace_place_pmem_range(&p, lo, hi, range_place, &r), 0);
        assert_memory_equal(r.buf, img.data + (size_t)lo * p.pmem.bytes, r.size);
        free(r.buf);
        pmem_free(&img);
        trace_free(&p);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_example_round_trip),
        cmocka_unit_test(test_every_class_in_example),
        cmocka_unit_test(test_built_program_round_trip),
        cmocka_unit_test(test_bad_traces),
        cmocka_unit_test(test_pmem_round_trip),
        cmocka_unit_test(test_bad_pmem),
        cmocka_unit_test(test_pmem_stream),
        cmocka_unit_test(test_pmem_directive_mismatch),
        cmocka_unit_test(test_mutations_never_crash),
        cmocka_unit_test(test_number_syntax),
        cmocka_unit_test(test_pmem_named_by_directive),
        cmocka_unit_test(test_chunked_writer),
        cmocka_unit_test(test_default_chunk),
        cmocka_unit_test(test_pmem_range),
        cmocka_unit_test(test_chunked_damage),
        cmocka_unit_test(test_columns_kind_rule),
        cmocka_unit_test(test_columns_form),
        cmocka_unit_test(test_columns_parts),
        cmocka_unit_test(test_old_images_load),
    };
    return cmocka_run_group_tests_name("trace", tests, setup, teardown);
}
