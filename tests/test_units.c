/* test_units.c — PE memory in units (mp2/pe.h): a unit every PE holds the same bytes of is
 * kept once (uniform), any other is materialised.  Each program runs on the plain
 * interpreter and on the blocked engine (one thread, and two threads with small ranges);
 * every PE's memory, registers and high-water mark must come out the same, and where a unit
 * must have been materialised (or must have stayed uniform) the test says so.  Also: image
 * loading (a unit differing only on the last PE, pieces split anywhere, an image of fewer PEs
 * than the array; an image in columns against the same bytes put PE-major), a router store into a uniform unit, and the zeroed blocks units live in.  Machine: tests/data/core-1k.cfg
 * (1024 PEs, 64 KB of PMEM). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <unistd.h>

#include "simtest.h"
#include "testutil.h"

enum { MODES = 3, PES = 1024 };

static uint32_t word(const mp2_pe *pe, uint32_t p, uint32_t a)
{
    uint32_t v = 0;
    pe_read(pe, p, a, &v, 4);
    return v;
}

/* A uniform store, then one of a different value on each PE into the same unit: the unit
 * is materialised with the uniform value on every PE kept; the next unit stays uniform. */
static void test_uniform_then_plural_store(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    const char *text = ".mp2trace 1\n"
                       "    li r1, 7\n"
                       "    sli s0, 128\n"
                       "    st32 r1, s0, 0\n"   /* [128] = 7 on every PE: the shadow */
                       "    ld32 r4, s0, 0\n"   /* 7, read from the shadow */
                       "    iproc r0\n"
                       "    st32 r0, s0, 4\n"   /* [132] = p: unit 2 materialised */
                       "    ld32 r2, s0, 0\n"
                       "    ld32 r3, s0, 4\n"
                       "    st32 r1, s0, 64\n"  /* [192] = 7: unit 3 stays uniform */
                       "    halt\n";
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        const mp2_pe *pe = &t.s.pe;
        assert_false(pe_uniform_unit(pe, 128 / MP2_UNIT));
        assert_true(pe_uniform_unit(pe, 192 / MP2_UNIT));
        assert_true(pe_uniform_unit(pe, 0));
        for (uint32_t p = 0; p < PES; p++) {
            assert_int_equal(word(pe, p, 128), 7);
            assert_int_equal(word(pe, p, 132), p);
            assert_int_equal(word(pe, p, 192), 7);
            assert_int_equal(reg(&t, 2, p), 7);
            assert_int_equal(reg(&t, 3, p), p);
            assert_int_equal(reg(&t, 4, p), 7);
            assert_int_equal(pe->hw[p], 196);
        }
        simtest_free(&t);
    }
}

/* Uniform stores the engine does at issue (into the shadow) must not overtake a held load of
 * the same bytes, direct or indirect. */
static void test_issue_order(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    const char *text = ".mp2trace 1\n"
                       "    li r1, 4\n"
                       "    sli s0, 640\n"
                       "    st32 r1, s0, 0\n"
                       "    ld32 r2, s0, 0\n"    /* 4 */
                       "    li r3, 8\n"
                       "    st32 r3, s0, 0\n"
                       "    ld32 r4, s0, 0\n"    /* 8 */
                       "    iproc r0\n"
                       "    andi r7, r0, 0\n"    /* 0 on every PE, not known uniform */
                       "    st32 r1, s0, 64\n"
                       "    ldx32 r5, r7, 704\n" /* 4 */
                       "    st32 r3, s0, 64\n"
                       "    ldx32 r6, r7, 704\n" /* 8 */
                       "    halt\n";
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        for (uint32_t p = 0; p < PES; p++) {
            assert_int_equal(reg(&t, 2, p), 4);
            assert_int_equal(reg(&t, 4, p), 8);
            assert_int_equal(reg(&t, 5, p), 4);
            assert_int_equal(reg(&t, 6, p), 8);
            assert_int_equal(word(&t.s.pe, p, 640), 8);
            assert_int_equal(word(&t.s.pe, p, 704), 8);
        }
        simtest_free(&t);
    }
}

/* Accesses across a unit boundary: direct and indirect, stores and loads, uniform and not
 * (unaligned accesses are allowed). */
static void test_straddling(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    char text[2048];
    snprintf(text, sizeof text,
             ".mp2trace 1\n"
             "    li r7, 0x11223344\n"
             "    sli s1, %u\n"
             "    st32 r7, s1, 0\n"       /* 4U - 2.. on every PE: both units stay uniform */
             "    ld16 r8, s1, 1\n"
             "    iproc r0\n"
             "    sli s0, %u\n"
             "    st32 r0, s0, 0\n"       /* bytes 62..65 = p */
             "    ld32 r1, s0, 0\n"
             "    ld16 r2, s0, 1\n"       /* bytes 63..64 */
             "    andi r3, r0, 3\n"
             "    addi r3, r3, %u\n"      /* 125..128: some cross 127 | 128 */
             "    addi r4, r0, 1000\n"
             "    stx32 r4, r3, 0\n"
             "    ldx32 r5, r3, 0\n"
             "    ldx16 r6, r3, 2\n"
             "    halt\n",
             4 * MP2_UNIT - 2, MP2_UNIT - 2, 2 * MP2_UNIT - 3);
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        const mp2_pe *pe = &t.s.pe;
        assert_false(pe_uniform_unit(pe, 0));
        assert_false(pe_uniform_unit(pe, 1));
        assert_false(pe_uniform_unit(pe, 2));
        assert_true(pe_uniform_unit(pe, 3));
        assert_true(pe_uniform_unit(pe, 4));
        for (uint32_t p = 0; p < PES; p++) {
            const uint32_t a = 2 * MP2_UNIT - 3 + (p & 3);
            assert_int_equal(word(pe, p, MP2_UNIT - 2), p);
            assert_int_equal(reg(&t, 1, p), p);
            assert_int_equal(reg(&t, 2, p), (p >> 8) & 0xffff);
            assert_int_equal(word(pe, p, a), p + 1000);
            assert_int_equal(reg(&t, 5, p), p + 1000);
            assert_int_equal(reg(&t, 6, p), ((p + 1000) >> 16) & 0xffff);
            assert_int_equal(word(pe, p, 4 * MP2_UNIT - 2), 0x11223344u);
            assert_int_equal(reg(&t, 8, p), 0x2233);
        }
        simtest_free(&t);
    }
}

/* One value to one address, but not on every PE: the unit is materialised (the PEs left out
 * keep the old bytes). */
static void test_partial_mask_store(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    const char *text = ".mp2trace 1\n"
                       "    li r2, 9\n"
                       "    sli s0, 256\n"
                       "    st32 r2, s0, 4\n"   /* [260] = 9 everywhere */
                       "    iproc r0\n"
                       "    lti r1, r0, 5\n"
                       "    li r3, 6\n"
                       "    if r1\n"
                       "        st32 r3, s0, 0\n"  /* [256] = 6 on PEs 0..4 only */
                       "    endif\n"
                       "    ld32 r4, s0, 0\n"
                       "    ld32 r5, s0, 4\n"
                       "    halt\n";
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        const mp2_pe *pe = &t.s.pe;
        assert_false(pe_uniform_unit(pe, 256 / MP2_UNIT));
        for (uint32_t p = 0; p < PES; p++) {
            assert_int_equal(word(pe, p, 256), p < 5 ? 6 : 0);
            assert_int_equal(reg(&t, 4, p), p < 5 ? 6 : 0);
            assert_int_equal(word(pe, p, 260), 9);
            assert_int_equal(reg(&t, 5, p), 9);
            assert_int_equal(pe->hw[p], 264);
        }
        simtest_free(&t);
    }
}

/* An indirect load whose PEs read from a uniform unit (even PEs) and a materialised one (odd
 * PEs) at once; an indirect store into the uniform one materialises it. */
static void test_indirect_mixed(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    char text[2048];
    snprintf(text, sizeof text,
             ".mp2trace 1\n"
             "    li r1, 5\n"
             "    sli s0, 512\n"
             "    st32 r1, s0, 0\n"        /* [512] = 5: uniform */
             "    iproc r0\n"
             "    st32 r0, s0, %u\n"       /* [512 + U] = p: materialised */
             "    andi r2, r0, 1\n"
             "    muli r2, r2, %u\n"
             "    ldx32 r3, r2, 512\n"     /* even PEs the uniform unit, odd the other */
             "    ldx8 r4, r2, 513\n"
             "    gti r5, r0, 1000\n"
             "    if r5\n"
             "        stx32 r0, r2, 1024\n"   /* PEs 1001.. into units of 1024 and 1024 + U */
             "    endif\n"
             "    halt\n",
             MP2_UNIT, MP2_UNIT);
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        const mp2_pe *pe = &t.s.pe;
        assert_true(pe_uniform_unit(pe, 512 / MP2_UNIT));
        assert_false(pe_uniform_unit(pe, 512 / MP2_UNIT + 1));
        assert_false(pe_uniform_unit(pe, 1024 / MP2_UNIT));
        assert_false(pe_uniform_unit(pe, 1024 / MP2_UNIT + 1));
        for (uint32_t p = 0; p < PES; p++) {
            assert_int_equal(reg(&t, 3, p), (p & 1) ? p : 5);
            assert_int_equal(reg(&t, 4, p), (p & 1) ? (p >> 8) & 0xff : 0);
            const uint32_t a = 1024 + (p & 1) * MP2_UNIT;
            assert_int_equal(word(pe, p, a), p > 1000 ? p : 0);
            assert_int_equal(pe->hw[p], p > 1000 ? a + 4 : 512 + MP2_UNIT + 4);
        }
        simtest_free(&t);
    }
}

/* Indirect 4-byte loads from a table of 256 words every PE holds alike (the host may pick
 * each PE's word from registers instead of memory): the whole table, a window of it read
 * two bytes off the words, addresses on different word boundaries, under a mask, and past
 * the table's end (zeros, the high-water marks beyond the stores'). */
static void test_table_words(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    enum { BASE = 4096, WORDS = 256 };
    static char text[WORDS * 48 + 1024];
    size_t n = (size_t)snprintf(text, sizeof text, ".mp2trace 1\n    sli s0, %d\n", BASE);
    uint8_t tab[WORDS * 4 + 8] = {0};
    for (uint32_t i = 0; i < WORDS; i++) {
        const uint32_t v = 0x9E3779B9u * (i + 1);
        memcpy(tab + 4 * i, &v, 4);
        n += (size_t)snprintf(text + n, sizeof text - n, "    li r9, %u\n    st32 r9, s0, %u\n", v,
                              4 * i);
    }
    snprintf(text + n, sizeof text - n,
             "    iproc r0\n"
             "    andi r1, r0, 255\n"
             "    muli r1, r1, 4\n"
             "    ldx32 r2, r1, %d\n"       /* word p mod 256 */
             "    modi r3, r0, 200\n"
             "    muli r3, r3, 4\n"
             "    ldx32 r4, r3, %d\n"       /* two bytes into word p mod 200 */
             "    andi r5, r0, 7\n"
             "    ldx32 r6, r5, %d\n"       /* bytes p mod 8 .. + 3 */
             "    andi r7, r0, 1\n"
             "    if r7\n"
             "        ldx32 r8, r1, %d\n"   /* odd PEs only */
             "    endif\n"
             "    ldx32 r10, r1, %d\n"      /* past the table: zeros */
             "    halt\n",
             BASE, BASE + 2, BASE, BASE, BASE + 4 * WORDS);
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        for (uint32_t p = 0; p < PES; p++) {
            uint32_t w2, w4, w6;
            memcpy(&w2, tab + 4 * (p % 256), 4);
            memcpy(&w4, tab + 4 * (p % 200) + 2, 4);
            memcpy(&w6, tab + p % 8, 4);
            assert_int_equal(reg(&t, 2, p), w2);
            assert_int_equal(reg(&t, 4, p), w4);
            assert_int_equal(reg(&t, 6, p), w6);
            assert_int_equal(reg(&t, 8, p), (p & 1) ? w2 : 0);
            assert_int_equal(reg(&t, 10, p), 0);
            assert_int_equal(t.s.pe.hw[p], BASE + 4 * WORDS + 4 * (p % 256) + 4);
        }
        assert_true(pe_uniform_unit(&t.s.pe, BASE / MP2_UNIT));
        simtest_free(&t);
    }
}

/* Image loading: every PE the same except the last one, in one unit; pieces delivered in
 * odd sizes; an image of fewer PEs than the array (the rest stays zero). */
static void test_image_units(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    const uint32_t bytes = 3 * MP2_UNIT + 10;
    uint8_t *img = mp2_malloc((size_t)PES * bytes);
    for (uint32_t p = 0; p < PES; p++)
        for (uint32_t a = 0; a < bytes; a++)
            img[(size_t)p * bytes + a] = (uint8_t)(a * 7 + 1);
    img[(size_t)(PES - 1) * bytes + MP2_UNIT + 5] ^= 0x80; /* only the last PE differs */
    for (int form = 0; form < 3; form++) {
        mp2_pe pe;
        pe_init(&pe, &m);
        const uint32_t n = form == 2 ? PES / 2 : PES;
        if (form == 0) {
            pe_load_image(&pe, img, n, bytes);
        } else {
            pe_loader ld;
            pe_load_begin(&ld, &pe, 0, n, bytes);
            for (size_t at = 0; at < (size_t)n * bytes; at += 37)
                pe_load_put(&ld, at, img + at, (size_t)n * bytes - at < 37 ? (size_t)n * bytes - at : 37);
        }
        /* the whole array: the first PE's bytes are the shadow, only unit 1 differs (on the
         * last PE); half of it: every unit the image writes differs from the zeros */
        assert_int_equal(pe_uniform_unit(&pe, 0), form != 2);
        assert_false(pe_uniform_unit(&pe, 1));
        assert_int_equal(pe_uniform_unit(&pe, 2), form != 2);
        assert_true(pe_uniform_unit(&pe, 4));
        for (uint32_t p = 0; p < PES; p++) {
            uint8_t row[4 * MP2_UNIT];
            pe_read(&pe, p, 0, row, sizeof row);
            if (form == 2 && p >= n) {
                /* not in the image: zeros (the first PE does not define the shadow) */
                for (uint32_t a = 0; a < sizeof row; a++)
                    assert_int_equal(row[a], 0);
                continue;
            }
            assert_memory_equal(row, img + (size_t)p * bytes, bytes);
            for (uint32_t a = bytes; a < sizeof row; a++)
                assert_int_equal(row[a], 0);
        }
        pe_free(&pe);
    }
    /* unit 2 differs from PE 500 on, found in a piece of 10 bytes that starts inside PE
     * 500's unit 2, after a piece of it that matched: PEs 0..500 hold the shadow's bytes
     * there, PE 500 too before its differing byte */
    const uint32_t cut = 10 - (500 * bytes + 2 * MP2_UNIT) % 10, diff = 2 * MP2_UNIT + cut + 3;
    assert_true(cut + 3 < MP2_UNIT);
    for (uint32_t p = 500; p < PES; p++)
        img[(size_t)p * bytes + diff] = (uint8_t)p;
    mp2_pe pe;
    pe_init(&pe, &m);
    pe_loader ld;
    pe_load_begin(&ld, &pe, 0, PES, bytes);
    const size_t total = (size_t)PES * bytes;
    for (size_t at = 0; at < total; at += 10)
        pe_load_put(&ld, at, img + at, total - at < 10 ? total - at : 10);
    assert_true(pe_uniform_unit(&pe, 0));
    assert_false(pe_uniform_unit(&pe, 1));
    assert_false(pe_uniform_unit(&pe, 2));
    for (uint32_t p = 0; p < PES; p++) {
        uint8_t row[4 * MP2_UNIT];
        pe_read(&pe, p, 0, row, bytes);
        assert_memory_equal(row, img + (size_t)p * bytes, bytes);
    }
    pe_free(&pe);
    free(img);
}

/* The loader's unit-by-unit entry points, as the simulator gives them to
 * trace_load_pmem_units; place counts the columns written straight into a slab. */
typedef struct units_ld {
    pe_loader ld;
    _Atomic unsigned placed; /* columns are put in from several threads */
} units_ld;

static void ul_same(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v, uint32_t w)
{
    pe_load_same(&((units_ld *)ctx)->ld, p, n, a, v, w);
}

static uint8_t *ul_place(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    units_ld *x = ctx;
    uint8_t *d = pe_load_place(&x->ld, p, n, a, w);
    x->placed += d != NULL;
    return d;
}

static void ul_col(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d, uint32_t w)
{
    pe_load_column(&((units_ld *)ctx)->ld, p, n, a, d, w);
}

static void ul_reserve(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    pe_load_reserve(&((units_ld *)ctx)->ld, p, n, a, w);
}

static void ul_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    pe_load_put(&((units_ld *)ctx)->ld, off, data, n);
}

/* An image in columns loads into the same units as the same bytes put PE-major: which units
 * stay uniform, the shadow, every PE's bytes.  The image has 40 PEs more than the array and is
 * read from PE 0, 40 (not a chunk boundary: the first chunk is cut) and 16 (whole chunks), on
 * one thread and on three.
 * Its units: 0 zero, 1 the same value everywhere, 2 the same within each chunk of 64 PEs, 3
 * different on every PE, 4 different on the last PE only, 5 on PE 0 only, 6 (10 bytes) on
 * the first PE of the second chunk only. */
static void test_image_columns(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    enum { EXTRA = 40, CH = 64, BYTES = 6 * MP2_PMEM_COL + 10 };
    const uint32_t total = PES + EXTRA;
    uint8_t *img = mp2_calloc((size_t)total * BYTES, 1);
    for (uint32_t p = 0; p < total; p++) {
        uint8_t *r = img + (size_t)p * BYTES;
        for (uint32_t i = 0; i < MP2_PMEM_COL; i++) {
            r[MP2_PMEM_COL + i] = (uint8_t)(i + 1);
            r[2 * MP2_PMEM_COL + i] = (uint8_t)(p / CH + i);
            r[3 * MP2_PMEM_COL + i] = (uint8_t)(p * 3 + i);
            r[4 * MP2_PMEM_COL + i] = (uint8_t)(p + 1 == total ? 9 : 0);
        }
        r[5 * MP2_PMEM_COL + 3] = p == 0 ? 7 : 0;
        r[6 * MP2_PMEM_COL + 9] = p == CH ? 5 : 0;
    }
    char dir[] = "/tmp/mp2-test-units-XXXXXX", ppath[64], tpath[64], text[256];
    assert_non_null(mkdtemp(dir));
    snprintf(ppath, sizeof ppath, "%s/c.pmem", dir);
    snprintf(tpath, sizeof tpath, "%s/c.trace", dir);
    pmem_writer *w = pmem_writer_open(ppath, total, BYTES, 0, MP2_PMEM_COLS, CH);
    assert_non_null(w);
    assert_int_equal(pmem_writer_put(w, 0, total, img, BYTES, NULL, NULL, 0, 0), 0);
    const uint32_t crc = pmem_writer_crc(w);
    assert_int_equal(pmem_writer_close(w, NULL), 0);
    snprintf(text, sizeof text, ".mp2trace 1\n.pmem file=c.pmem pes=%u bytes=%d crc32=0x%08x\n",
             total, BYTES, crc);
    test_write_text(tpath, text);
    mp2_program prog;
    assert_int_equal(trace_load(&prog, tpath), 0);
    static const uint32_t firsts[] = {0, EXTRA, 16};
    for (size_t f = 0; f < 2 * sizeof firsts / sizeof firsts[0]; f++) {
        const uint32_t lo = firsts[f % 3], threads = f < 3 ? 1 : 3;
        mp2_pe want, got;
        pe_init(&want, &m);
        pe_init(&got, &m);
        pe_load_image(&want, img + (size_t)lo * BYTES, PES, BYTES);
        units_ld x = {{0}, 0};
        pe_load_begin(&x.ld, &got, 0, PES, BYTES);
        const pmem_units units = {&x, ul_sink, ul_same, ul_place, ul_col, ul_reserve, threads, NULL};
        assert_int_equal(trace_load_pmem_units(&prog, lo, lo + PES, &units), 0);
        assert_true(x.placed > 0);
        for (uint32_t u = 0; u < got.units; u++) {
            if (pe_uniform_unit(&got, u) != pe_uniform_unit(&want, u))
                fail_msg("from PE %u, %u threads: unit %u uniform %d, PE-major %d", lo, threads, u,
                         pe_uniform_unit(&got, u), pe_uniform_unit(&want, u));
            if (pe_uniform_unit(&got, u))
                assert_memory_equal(got.shadow + (size_t)u * MP2_UNIT,
                                    want.shadow + (size_t)u * MP2_UNIT, MP2_UNIT);
        }
        /* as the units above say: 0 and 1 uniform; 2, 3 and 6 not (PE 64 is always read);
         * 4 only if the last PE is not read, 5 only if PE 0 is not */
        assert_true(pe_uniform_unit(&got, 0) && pe_uniform_unit(&got, 1));
        assert_false(pe_uniform_unit(&got, 2) || pe_uniform_unit(&got, 3));
        assert_false(pe_uniform_unit(&got, 6));
        assert_int_equal(pe_uniform_unit(&got, 4), lo + PES < total);
        assert_int_equal(pe_uniform_unit(&got, 5), lo > 0);
        for (uint32_t p = 0; p < PES; p++) {
            uint8_t a[BYTES], b[BYTES];
            pe_read(&got, p, 0, a, BYTES);
            pe_read(&want, p, 0, b, BYTES);
            assert_memory_equal(a, b, BYTES);
            assert_memory_equal(a, img + (size_t)(lo + p) * BYTES, BYTES);
        }
        pe_free(&want);
        pe_free(&got);
    }
    trace_free(&prog);
    remove(ppath);
    remove(tpath);
    rmdir(dir);
    free(img);
}

/* A router store into a uniform unit materialises it; a router load reads both kinds. */
static void test_router_store_uniform(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    for (int k = 0; k < MODES; k++) {
        simtest t;
        simtest_mode(&t, &m,
                 ".mp2trace 1\n"
                 "    li r1, 3\n"
                 "    sli s0, 320\n"
                 "    st32 r1, s0, 0\n"
                 "    iproc r0\n"
                 "    lti r2, r0, 4\n"
                 "    addi r3, r0, 7\n"      /* PE p sends to PE p + 7 (mod 1024) */
                 "    andi r3, r3, 1023\n"
                 "    li r4, 320\n"
                 "    addi r5, r0, 100\n"
                 "    if r2\n"
                 "        rstx32 r5, r3, r4, 4\n"   /* [324] of the target = p + 100 */
                 "    endif\n"
                 "    rldx32 r6, r3, r4, 4\n"       /* the target's [324] */
                 "    rldx32 r7, r3, r4, 0\n"       /* the target's [320]: 3 */
                 "    halt\n",
                 k);
        const mp2_pe *pe = &t.s.pe;
        assert_false(pe_uniform_unit(pe, 320 / MP2_UNIT));
        for (uint32_t p = 0; p < PES; p++) {
            const uint32_t from = (p + PES - 7) % PES;
            assert_int_equal(word(pe, p, 320), 3);
            assert_int_equal(word(pe, p, 324), from < 4 ? from + 100 : 0);
            assert_int_equal(reg(&t, 6, p), p < 4 ? p + 100 : 0);
            assert_int_equal(reg(&t, 7, p), 3);
            assert_int_equal(pe->hw[p], from < 4 ? 328 : 324);
        }
        simtest_free(&t);
    }
}

/* mp2_zalloc: zeroed, writable to its last byte, a block of a huge page or more starts on a
 * huge-page boundary (so the host can back it with huge pages), two blocks never overlap. */
static void test_zalloc(void **state)
{
    (void)state;
    const size_t huge = (size_t)2 << 20;
    const size_t sizes[] = {1, 4095, huge - 1, huge, 5 * huge + 3};
    uint8_t *keep = mp2_zalloc(3 * huge);
    memset(keep, 0x5a, 3 * huge);
    for (size_t i = 0; i < sizeof sizes / sizeof *sizes; i++) {
        const size_t n = sizes[i];
        uint8_t *p = mp2_zalloc(n);
        size_t nonzero = 0;
        for (size_t k = 0; k < n; k++)
            nonzero += p[k] != 0;
        assert_int_equal(nonzero, 0);
        if (n >= huge)
            assert_int_equal((uintptr_t)p % huge, 0);
        memset(p, 0xa5, n);
        assert_int_equal(p[n - 1], 0xa5);
        mp2_zfree(p, n);
    }
    size_t changed = 0;
    for (size_t k = 0; k < 3 * huge; k++)
        changed += keep[k] != 0x5a;
    assert_int_equal(changed, 0);
    mp2_zfree(keep, 3 * huge);
    mp2_zfree(NULL, huge);
}

/* mp2_zblock: the takes counted (NULL, nothing mapped), then the same takes handed out one
 * after another on 64-byte boundaries, zeroed, within the block and not overlapping; the
 * block is whole 4 KB pages, no more than the takes need; after it is freed it counts
 * afresh. */
static void test_zblock(void **state)
{
    (void)state;
    static const size_t counts[][4] = {{1, 3, 100, 7}, {16384, 16385, 65536, 1}, {0, 5, 0, 2}};
    static const size_t sizes[4] = {4, 8, 1, 16};
    for (size_t c = 0; c < sizeof counts / sizeof *counts; c++) {
        mp2_zblock z = {NULL, 0, 0};
        size_t want = 0;
        for (int pass = 0; pass < 2; pass++) {
            uint8_t *got[4];
            for (int i = 0; i < 4; i++) {
                got[i] = mp2_zblock_take(&z, counts[c][i], sizes[i]);
                if (pass == 0)
                    assert_null(got[i]);
            }
            if (pass == 0) {
                want = z.used;
                assert_int_equal(want % 64, 0);
                mp2_zblock_alloc(&z);
                assert_non_null(z.base);
                assert_int_equal(z.used, 0);
                assert_int_equal(z.size, ((want ? want : 64) + 4095) / 4096 * 4096);
                assert_int_equal((uintptr_t)z.base % 4096, 0);
                continue;
            }
            assert_int_equal(z.used, want);
            for (int i = 0; i < 4; i++) {
                const size_t n = counts[c][i] * sizes[i];
                assert_int_equal((uintptr_t)got[i] % 64, 0);
                assert_true(got[i] >= z.base && got[i] + n <= z.base + z.size);
                if (i > 0)
                    assert_true(got[i] >= got[i - 1] + counts[c][i - 1] * sizes[i - 1]);
                size_t nonzero = 0;
                for (size_t k = 0; k < n; k++)
                    nonzero += got[i][k] != 0;
                assert_int_equal(nonzero, 0);
                memset(got[i], 0xa5, n);
            }
        }
        mp2_zblock_free(&z);
        assert_null(z.base);
        assert_int_equal(z.used, 0);
        assert_null(mp2_zblock_take(&z, 10, 4));
        assert_int_equal(z.used, 64);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_uniform_then_plural_store),
        cmocka_unit_test(test_issue_order),
        cmocka_unit_test(test_straddling),
        cmocka_unit_test(test_partial_mask_store),
        cmocka_unit_test(test_indirect_mixed),
        cmocka_unit_test(test_table_words),
        cmocka_unit_test(test_image_units),
        cmocka_unit_test(test_image_columns),
        cmocka_unit_test(test_router_store_uniform),
        cmocka_unit_test(test_zalloc),
        cmocka_unit_test(test_zblock),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
