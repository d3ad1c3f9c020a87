/* test_json.c — the readers tinspect report uses: the JSON reader (values, escapes, paths,
 * defaults; errors with file:line:col) and the per-PE table reader (round trip through
 * mp2sim's writer on a hand-made trace whose per-PE work is known; errors). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mp2/json.h"
#include "mp2/pestats.h"
#include "mp2/sim.h"
#include "mp2/util.h"
#include "testutil.h"

static int parse(const char *text, json *j, char *msg, size_t size)
{
    mp2_capture_errors(msg, size);
    msg[0] = '\0';
    int rc = json_parse("t.json", text, strlen(text), j);
    mp2_capture_errors(NULL, 0);
    return rc;
}

static void test_values(void **state)
{
    (void)state;
    char msg[256];
    json j;
    const char *text = "{\"a\": {\"b\": [1, -2.5e3, true, null, \"x\"]}, \"s\": \"q\\\"\\\\\\/\\n"
                       "\\u00e9\\ud83d\\ude00\", \"n\": 12345678901234, \"e\": {}, \"z\": []}";
    assert_int_equal(parse(text, &j, msg, sizeof msg), 0);
    assert_int_equal(j.kind, JSON_OBJ);
    const json *b = json_get(&j, "a.b");
    assert_non_null(b);
    assert_int_equal(b->kind, JSON_ARR);
    assert_int_equal(b->n, 5);
    assert_true(b->item[0].num == 1);
    assert_true(b->item[1].num == -2500);
    assert_int_equal(b->item[2].kind, JSON_BOOL);
    assert_true(b->item[2].num == 1);
    assert_int_equal(b->item[3].kind, JSON_NULL);
    assert_string_equal(b->item[4].str, "x");
    assert_string_equal(json_str(&j, "s", NULL), "q\"\\/\n\xc3\xa9\xf0\x9f\x98\x80");
    assert_true(json_num(&j, "n", 0) == 12345678901234.0);
    assert_true(json_num(&j, "missing", 7) == 7);
    assert_true(json_num(&j, "s", 7) == 7); /* not a number */
    assert_null(json_get(&j, "a.b.c"));
    assert_int_equal(json_get(&j, "e")->n, 0);
    assert_int_equal(json_get(&j, "z")->kind, JSON_ARR);
    json_free(&j);
}

static void test_errors(void **state)
{
    (void)state;
    static const struct {
        const char *text, *msg;
    } bad[] = {
        {"{\"a\": 1,}", "t.json:1:9: expected a string key"},
        {"{\"a\": 1\n  \"b\": 2}", "t.json:2:3: expected ',' or '}'"},
        {"[1, 2", "t.json:1:6: expected ',' or ']'"},
        {"\"abc", "t.json:1:1: unterminated string"},
        {"[01]", "t.json:1:3: expected ',' or ']'"},
        {"[1.]", "t.json:1:2: bad number"},
        {"[tru]", "t.json:1:2: unexpected text (expected a value)"},
        {"{} x", "t.json:1:4: text after the value"},
        {"", "t.json:1:1: unexpected end of input (expected a value)"},
        {"\"a\\qb\"", "t.json:1:4: bad escape in string"},
        {"\"\\u12g4\"", "t.json:1:6: bad hex digit in \\u escape"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char msg[256];
        json j;
        assert_int_equal(parse(bad[i].text, &j, msg, sizeof msg), -1);
        char want[300];
        snprintf(want, sizeof want, "%s: %s", mp2_progname(), bad[i].msg);
        if (strcmp(msg, want) != 0)
            fail_msg("input %zu: got '%s', want '%s'", i, msg, want);
    }
    /* nesting is bounded */
    char deep[1001];
    memset(deep, '[', 1000);
    deep[1000] = '\0';
    char msg[256];
    json j;
    assert_int_equal(parse(deep, &j, msg, sizeof msg), -1);
    assert_non_null(strstr(msg, "nested too deep"));
}

/* A trace where PEs 0..3 do the work of three more instructions (an if on iproc < 4), the
 * last of which stores to PMEM. */
static const char trace[] =
    ".mp2trace 1\n"
    ".machine pes=1024\n"
    "    iproc r1\n"
    "    lti r3, r1, 4\n"
    "    if r3\n"
    "    add r4, r1, r1\n"
    "    add r4, r4, r1\n"
    "    st32 r4, s0, 8\n"
    "    endif\n"
    "    halt\n";

static void test_pestats(void **state)
{
    (void)state;
    char dir[] = "/tmp/test_json.XXXXXX";
    assert_non_null(mkdtemp(dir));
    char tpath[128], ppath[128];
    snprintf(tpath, sizeof tpath, "%s/t.trace", dir);
    snprintf(ppath, sizeof ppath, "%s/t.pe.tsv", dir);
    test_write_text(tpath, trace);
    mp2_program p;
    assert_int_equal(trace_load(&p, tpath), 0);
    mp2_machine m;
    assert_int_equal(machine_load(&m, "tests/data/core-1k.cfg"), 0);
    mp2_sim s;
    assert_int_equal(sim_init(&s, &m, &p, NULL, 0), 0);
    sim_track_pe_work(&s);
    assert_int_equal(sim_run(&s), 0);
    assert_int_equal(stats_write_pe(&s, ppath), 0);
    /* every PE enabled for every plural instruction but the three inside the if and the
     * endif, which only PEs 0..3 execute (as their active counts say) */
    uint64_t all = 0, inside = 0;
    for (uint32_t pc = 0; pc < p.n; pc++) {
        if (!isa_is_plural((mp2_opcode)p.code[pc].op))
            continue;
        if (pc >= 3 && pc <= 6)
            inside += s.st.pc[pc].cycles;
        else
            all += s.st.pc[pc].cycles;
    }
    assert_true(all > 0 && inside > 0);
    mp2_pestats ps;
    assert_int_equal(pestats_read(ppath, &ps), 0);
    assert_int_equal(ps.pes, 1024);
    assert_int_equal(ps.nx, 32);
    assert_int_equal(ps.ny, 32);
    for (uint32_t q = 0; q < 1024; q++) {
        assert_int_equal(ps.work[q], all + (q < 4 ? inside : 0));
        assert_int_equal(ps.hw[q], q < 4 ? 12 : 0); /* bytes 8..11 */
    }
    pestats_free(&ps);
    sim_free(&s);
    trace_free(&p);
    /* errors */
    char msg[256];
    test_write_text(ppath, "# mp2pe 1\n# trace=t machine=m pes=2 grid=2x1\npe\tx\ty\t"
                           "pmem_high_water\tenabled_cycles\n0\t0\t0\t1\t2\n2\t0\t0\t1\t2\n");
    mp2_capture_errors(msg, sizeof msg);
    assert_int_equal(pestats_read(ppath, &ps), -1);
    mp2_capture_errors(NULL, 0);
    assert_non_null(strstr(msg, "t.pe.tsv:5: expected PE 1 at 1,0"));
    test_write_text(ppath, "pe\tx\n");
    mp2_capture_errors(msg, sizeof msg);
    assert_int_equal(pestats_read(ppath, &ps), -1);
    mp2_capture_errors(NULL, 0);
    assert_non_null(strstr(msg, "t.pe.tsv:1: not an mp2sim --pe-stats file"));
    unlink(ppath);
    unlink(tpath);
    rmdir(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_values),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_pestats),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
