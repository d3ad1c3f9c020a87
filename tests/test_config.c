/* test_config.c — machine configs: the committed spec files load and equal the built-in spec
 * machines; every key is echoed; unknown keys, repeats, missing keys, bad values and
 * impossible machines are errors with file:line. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mp2/sim.h"
#include "mp2/util.h"

static void test_spec_files_match_builtin(void **state)
{
    (void)state;
    static const struct { const char *path; uint32_t pes, nx; } files[] = {
        {"sim/configs/mp2-1k.cfg", 1024, 32},
        {"sim/configs/mp2-4k.cfg", 4096, 64},
        {"sim/configs/mp2-16k.cfg", 16384, 128},
    };
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        mp2_machine f, b;
        assert_int_equal(machine_load(&f, files[i].path), 0);
        assert_int_equal(machine_spec(&b, files[i].pes), 0);
        assert_int_equal(f.pes, files[i].pes);
        assert_int_equal(f.nxproc, files[i].nx);
        assert_memory_equal(&f, &b, sizeof f);
    }
    mp2_machine d, s16;
    machine_default(&d);
    machine_load(&s16, "sim/configs/mp2-16k.cfg");
    assert_memory_equal(&d, &s16, sizeof d);
    assert_int_equal(machine_spec(&d, 3000), -1);
}

/* The machines beyond the MP-2: they load, hold their grids, keep the MP-2's per-PE figures
 * (the -cal ones with the calibrated three, the same as mp2-16k-cal's), and pass the 64 GiB
 * limit of pes * pmem_bytes. */
static void test_larger_machines(void **state)
{
    (void)state;
    static const struct {
        const char *path;
        uint32_t pes, nx, issue, setup;
        double sustain;
        int cal;
    } files[] = {
        {"sim/configs/mp2-64k.cfg", 65536, 256, 1, 8, 1, 0},
        {"sim/configs/mp2-64k-cal.cfg", 65536, 256, 107, 10, 1, 1},
        {"sim/configs/mp2-1m.cfg", 1048576, 1024, 1, 8, 1, 0},
        {"sim/configs/mp2-1m-cal.cfg", 1048576, 1024, 107, 10, 1, 1},
    };
    mp2_machine s16, c16;
    assert_int_equal(machine_load(&s16, "sim/configs/mp2-16k.cfg"), 0);
    assert_int_equal(machine_load(&c16, "sim/configs/mp2-16k-cal.cfg"), 0);
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        mp2_machine m;
        assert_int_equal(machine_load(&m, files[i].path), 0);
        assert_int_equal(m.pes, files[i].pes);
        assert_int_equal(m.nxproc, files[i].nx);
        assert_int_equal(m.nyproc, files[i].nx);
        assert_int_equal(m.acu_issue, files[i].issue);
        assert_int_equal(m.router_setup, files[i].setup);
        assert_true(m.array_sustain == files[i].sustain);
        const mp2_machine *ref = files[i].cal ? &c16 : &s16;
        assert_int_equal(m.acu_issue, ref->acu_issue);
        assert_int_equal(m.router_setup, ref->router_setup);
        assert_true(m.array_sustain == ref->array_sustain);
        assert_memory_equal(m.cost, ref->cost, sizeof m.cost);
        assert_true(m.clock_mhz == ref->clock_mhz);
        assert_int_equal(m.pmem_bytes, ref->pmem_bytes);
        assert_int_equal(m.xnet_setup, ref->xnet_setup);
        assert_int_equal(m.router_bits_per_clock, ref->router_bits_per_clock);
    }
    /* the current-technology machine: a thousand times the MP-2's clock (nearly 100x),
     * word-wide networks, one-clock ALU */
    mp2_machine t;
    assert_int_equal(machine_load(&t, "sim/configs/tech-1m.cfg"), 0);
    assert_int_equal(t.pes, 1048576);
    assert_true(t.clock_mhz == 1100.0);
    assert_int_equal(t.xnet_bits_per_clock, 32);
    assert_int_equal(t.router_bits_per_clock, 32);
    assert_int_equal(t.cost[CLASS_IALU], 1);
    assert_int_equal(t.acu_issue, 1);
}

static void test_mp1(void **state)
{
    (void)state;
    mp2_machine m;
    assert_int_equal(machine_load(&m, "sim/configs/mp1-16k.cfg"), 0);
    assert_int_equal(m.regs, 48);
    assert_int_equal(m.pmem_bytes, 16384);
    assert_int_equal(m.alu_bits, 4);
    assert_true(m.clock_mhz > 12.04 && m.clock_mhz < 12.05);
    assert_int_equal(m.cost[CLASS_IALU], 8);
}

static void test_core_cfg(void **state)
{
    (void)state;
    mp2_machine m;
    assert_int_equal(machine_load(&m, "tests/data/core-1k.cfg"), 0);
    assert_int_equal(m.bcast_queue, 4);
    assert_int_equal(m.cost[CLASS_FDIV], 17);
    assert_int_equal(m.cost[CLASS_STI32], 15);
    assert_true(machine_cycle_seconds(&m) > 0.99e-7 && machine_cycle_seconds(&m) < 1.01e-7);
}

/* Write the core config with line `n` replaced (or, if repl is NULL, removed; if n is 0,
 * `repl` appended) to a temp file, load it, return the captured message. */
static int load_variant(int n, const char *repl, char *msg, size_t size)
{
    uint8_t *data;
    size_t len;
    assert_int_equal(mp2_read_file("tests/data/core-1k.cfg", &data, &len), 0);
    char path[64];
    snprintf(path, sizeof path, "/tmp/mp2-test_config.%d.cfg", (int)getpid());
    FILE *fp = fopen(path, "w");
    assert_non_null(fp);
    int line = 1;
    for (char *l = (char *)data; *l;) {
        char *nl = strchr(l, '\n');
        size_t k = nl ? (size_t)(nl - l) : strlen(l);
        if (line == n) {
            if (repl)
                fprintf(fp, "%s\n", repl);
        } else {
            fprintf(fp, "%.*s\n", (int)k, l);
        }
        l += k + (nl ? 1 : 0);
        line++;
    }
    if (n == 0)
        fprintf(fp, "%s\n", repl);
    fclose(fp);
    free(data);
    mp2_machine m;
    mp2_capture_errors(msg, size);
    int rc = machine_load(&m, path);
    mp2_capture_errors(NULL, 0);
    remove(path);
    return rc;
}

static void test_errors(void **state)
{
    (void)state;
    /* line of tests/data/core-1k.cfg to replace (0: append), replacement, expected message */
    static const struct { int line; const char *repl; const char *msg; } cases[] = {
        {0, "bogus = 1", ".cfg:58: unknown key 'bogus'"},
        {0, "pes = 1024", ".cfg:58: key 'pes' repeats line 5"},
        {6, NULL, ".cfg: missing key 'grid'"},
        {6, "grid = 16x32", ".cfg: grid 16x32 does not hold pes = 1024"},
        {6, "grid = 32by32", ".cfg:6: bad value '32by32' for grid"},
        {7, "cluster = 3x4", ".cfg: cluster 3x4 does not divide the grid 32x32"},
        {7, "cluster = 0x4", ".cfg: cluster 0x4 does not divide the grid 32x32"},
        {8, "clock_mhz = 0", ".cfg: clock_mhz must be positive"},
        {8, "clock_mhz = fast", ".cfg:8: bad value 'fast' for clock_mhz"},
        {9, "regs = 65", ".cfg: regs must be 1..64"},
        {12, "bcast_queue = 0", ".cfg: bcast_queue must be at least 1"},
        {10, "pmem_bytes = 134217728", ".cfg: pes * pmem_bytes exceeds 64 GiB"},
        {10, "pmem_bytes = 0", ".cfg: pmem_bytes must be 1..1073741824"},
        {14, "cost.salu = -1", ".cfg:14: bad value '-1' for cost.salu"},
        {14, NULL, ".cfg: missing key 'cost.salu'"},
        {14, "cost.salu 1", ".cfg:14: expected 'key = value'"},
        {5, "pes = 99999999999", ".cfg:5: bad value '99999999999' for pes"},
        {0, "array.sustain = 0.5", ".cfg: array.sustain must be 1..1000 (1: the peak rates)"},
        {0, "array.sustain = -2", ".cfg:58: bad value '-2' for array.sustain"},
        {0, "array.sustain = fast", ".cfg:58: bad value 'fast' for array.sustain"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char msg[512];
        assert_int_equal(load_variant(cases[i].line, cases[i].repl, msg, sizeof msg), -1);
        if (!strstr(msg, cases[i].msg))
            fail_msg("case %zu: got '%s', expected '%s'", i, msg, cases[i].msg);
    }
    char msg[512];
    assert_int_equal(load_variant(0, "# a comment only", msg, sizeof msg), 0);
    assert_int_equal(load_variant(0, "array.sustain = 2.5", msg, sizeof msg), 0);
}

static void test_json_echo(void **state)
{
    (void)state;
    mp2_machine m;
    assert_int_equal(machine_load(&m, "tests/data/core-1k.cfg"), 0);
    char *buf = NULL;
    size_t len = 0;
    FILE *fp = open_memstream(&buf, &len);
    machine_write_json(&m, fp, 0);
    fclose(fp);
    assert_non_null(strstr(buf, "\"grid\": \"32x32\""));
    assert_non_null(strstr(buf, "\"cost.fdiv\": 17"));
    assert_non_null(strstr(buf, "\"bcast_queue\": 4"));
    assert_non_null(strstr(buf, "\"name\": \"core-1k\""));
    /* every class has its key */
    for (int c = 0; c < CLASS_COUNT; c++) {
        char key[64];
        snprintf(key, sizeof key, "\"cost.%s\":", isa_class_key((mp2_class)c));
        assert_non_null(strstr(buf, key));
    }
    /* array.sustain, left out of the file, is 1 and not echoed (the stats of a machine at
     * its peak rates are those written before the key); any other value is echoed */
    assert_true(m.array_sustain == 1);
    assert_null(strstr(buf, "array.sustain"));
    free(buf);
    m.array_sustain = 2.25;
    fp = open_memstream(&buf, &len);
    machine_write_json(&m, fp, 0);
    fclose(fp);
    assert_non_null(strstr(buf, "\"acu.issue\": 1,\n  \"array.sustain\": 2.25,\n"));
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_spec_files_match_builtin),
        cmocka_unit_test(test_larger_machines),
        cmocka_unit_test(test_mp1),
        cmocka_unit_test(test_core_cfg),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_json_echo),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
