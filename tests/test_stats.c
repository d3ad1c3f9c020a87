/* test_stats.c — accounting: nested regions (inclusive and exclusive cycles and counters by
 * hand), the active-PE histogram, the stats JSON, and the Chrome timeline (B/E spans and the
 * active-PE counter, merged where it does not change).  Costs from tests/data/core-1k.cfg. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <unistd.h>

#include "simtest.h"

static void test_buckets(void **state)
{
    (void)state;
    assert_int_equal(stats_bucket(0, 1024), 0);
    assert_int_equal(stats_bucket(1, 1024), 1);
    assert_int_equal(stats_bucket(102, 1024), 1);
    assert_int_equal(stats_bucket(103, 1024), 2);
    assert_int_equal(stats_bucket(512, 1024), 5);
    assert_int_equal(stats_bucket(1023, 1024), 10);
    assert_int_equal(stats_bucket(1024, 1024), 10);
    assert_int_equal(stats_bucket(16384, 16384), 10);
}

static const char regions_text[] =
    ".mp2trace 1\n"
    "    region outer\n"
    "    li r1, 1\n"              /* bcast 2: array 0..2 */
    "    region inner\n"          /* reached by the array at 2 */
    "    iproc r0\n"              /* ident 3: 2..5 */
    "    lti r2, r0, 256\n"       /* ialu 3: 5..8 */
    "    if r2\n"                 /* enable 2: 8..10 */
    "        addi r1, r1, 1\n"    /* ialu 3: 10..13, 256 active */
    "    endif\n"                 /* enable 2: 13..15 */
    "    endregion inner\n"       /* at 15 */
    "    fmul r3, r1, r1\n"       /* fmul 13: 15..28 */
    "    endregion outer\n"       /* at 28 */
    "    sli s0, 0\n"
    "    halt\n";

static void test_regions(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    simtest t;
    assert_int_equal(simtest_text(&t, &m, regions_text), 0);
    const mp2_stats *st = &t.s.st;
    int outer = -1, inner = -1;
    for (uint32_t r = 0; r < t.p.nnames; r++) {
        if (strcmp(t.p.names[r], "outer") == 0)
            outer = (int)r;
        if (strcmp(t.p.names[r], "inner") == 0)
            inner = (int)r;
    }
    assert_true(outer >= 0 && inner >= 0);
    const mp2_regionstat *o = &st->region[outer], *i = &st->region[inner];
    assert_int_equal(o->entries, 1);
    assert_int_equal(i->entries, 1);
    assert_int_equal(o->incl_cycles, 28);
    assert_int_equal(i->incl_cycles, 13);
    assert_int_equal(o->excl_cycles, 15);
    assert_int_equal(i->excl_cycles, 13);
    assert_int_equal(o->incl_plural, 7);
    assert_int_equal(o->excl_plural, 2);
    assert_int_equal(i->incl_plural, 5);
    /* masked: addi 3 x 768 and endif 2 x 768 inside inner */
    assert_int_equal(i->incl_masked, 5 * 768);
    assert_int_equal(o->incl_masked, 5 * 768);
    assert_int_equal(o->excl_masked, 0);
    assert_int_equal(i->incl_active, 3 * 1024 + 256 + 256);
    /* the whole run: the array finishes at 28; sli and halt on the ACU end long before */
    assert_int_equal(st->cycles, 28);
    /* histogram: the two 256-active instructions in bucket 3 (257..307 is 3, 256 is 3) */
    assert_int_equal(st->cls[CLASS_IALU].hist[stats_bucket(256, 1024)], 1);
    assert_int_equal(st->cls[CLASS_IALU].hist[10], 1);
    assert_int_equal(st->cls[CLASS_ENABLE].hist[10], 1);
    assert_int_equal(st->cls[CLASS_ENABLE].hist[3], 1);
    simtest_free(&t);
}

/* Read a whole file (NUL-terminated). */
static char *slurp(const char *path)
{
    uint8_t *d = NULL;
    size_t n;
    if (mp2_read_file(path, &d, &n) != 0)
        return NULL;
    return (char *)d;
}

static void test_json_and_timeline(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    simtest t;
    assert_int_equal(simtest_text(&t, &m, regions_text), 0);
    char js[64], tl[64];
    snprintf(js, sizeof js, "/tmp/mp2-test_stats.%d.json", (int)getpid());
    snprintf(tl, sizeof tl, "/tmp/mp2-test_stats.%d.tl.json", (int)getpid());
    assert_int_equal(stats_write_json(&t.s, js), 0);
    assert_int_equal(stats_write_timeline(&t.s, tl), 0);
    char *j = slurp(js), *e = slurp(tl);
    assert_non_null(j);
    assert_non_null(e);
    assert_non_null(strstr(j, "\"cycles\": 28,"));
    assert_non_null(strstr(j, "\"ms\": 0.0028,"));
    assert_non_null(strstr(j, "\"plural_instructions\": 7,"));
    assert_non_null(strstr(j, "\"masked_pe_cycles\": 3840,"));
    assert_non_null(strstr(j, "\"bcast_queue\": 4,"));
    assert_non_null(strstr(j, "{\"name\": \"inner\", \"entries\": 1, \"cycles\": 13,"));
    assert_non_null(strstr(j, "\"ialu\": {\"instructions\": 2, \"cycles\": 6, "
                              "\"active_pe_sum\": 1280, \"masked_pe_cycles\": 2304, "
                              "\"histogram\": [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 1]}"));
    /* host figures are the last object, on its own line */
    size_t jl = strlen(j);
    const char *last = "  \"host\": {\"seconds\": ";
    const char *host = strstr(j, last);
    assert_non_null(host);
    assert_null(memchr(host, '\n', jl - (size_t)(host - j) - 3));
    assert_string_equal(j + jl - 3, "\n}\n");
    /* timeline: spans in simulated microseconds (10 MHz: 0.1 us per cycle) */
    assert_non_null(strstr(e, "\"traceEvents\": ["));
    assert_non_null(strstr(e, "{\"name\": \"outer\", \"ph\": \"B\", \"ts\": 0.0000,"));
    assert_non_null(strstr(e, "{\"name\": \"inner\", \"ph\": \"B\", \"ts\": 0.2000,"));
    assert_non_null(strstr(e, "{\"name\": \"inner\", \"ph\": \"E\", \"ts\": 1.5000,"));
    assert_non_null(strstr(e, "{\"name\": \"outer\", \"ph\": \"E\", \"ts\": 2.8000,"));
    /* the counter (active PEs as each instruction starts) is 1024 from 0, 256 from 10
     * (addi, endif) and 1024 again from 15 (fmul); equal values merge */
    assert_non_null(strstr(e, "\"ts\": 1.0000, \"pid\": 1, \"args\": {\"active\": 256}"));
    assert_non_null(strstr(e, "\"ts\": 1.5000, \"pid\": 1, \"args\": {\"active\": 1024}"));
    assert_int_equal(t.s.st.tl_counters, 3);
    unlink(js);
    unlink(tl);
    free(j);
    free(e);
    simtest_free(&t);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_buckets),
        cmocka_unit_test(test_regions),
        cmocka_unit_test(test_json_and_timeline),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
