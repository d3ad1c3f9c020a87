/* test_diff.c — `tinspect diff`, run as a binary ("${BIN:-bin}/tinspect") on hand-made
 * traces and profiles in a temporary folder: a known alignment (a balancing stage inserted
 * in the middle of a resampling stage whose code changed) with exact deltas per line, stage
 * and region; the opcode-only fallback when a trace is missing or is not the one profiled;
 * the block-wise path for long programs; deterministic output; bad input (one message,
 * exit status 2). */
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

#include "mp2/util.h"

static char dir[64];

static const char hdr[] = "pc\tline\topcode\texecutions\tcycles\tactive_pe_sum\t"
                          "masked_pe_cycles\tcomm_cycles\trouter_rounds\trouter_conflicts\n";

/* A: setup, resampling (3 lines, the last two continuing the stage), send, end.  Stages:
 * "2.0 VWS", "2.3 resample" (text before ':'), "2.4" (no ':': the section number) and
 * "end of frame". */
static const char trace_a[] =
    ".mp2trace 1\n"
    ".machine pes=16\n"
    "    region warp          ; 2.0 VWS: setup\n"
    "    li r1, 0             ; 2.0 VWS: setup\n"
    "    addi r1, r1, 1       ; 2.3 resample: trilinear\n"
    "    fmul r2, r2, r2\n"
    "    fadd r2, r2, r2\n"
    "    endregion warp       ; 2.4 send\n"
    "    halt                 ; end of frame\n";

/* B: the resampling changed (addi's immediate, no fmul) and a balancing region sits in the
 * middle of it. */
static const char trace_b[] =
    ".mp2trace 1\n"
    ".machine pes=16\n"
    "    region warp          ; 2.0 VWS: setup\n"
    "    li r1, 0             ; 2.0 VWS: setup\n"
    "    addi r1, r1, 2       ; 2.3 resample: zero-order\n"
    "    region balance       ; 4.1 balance: pull work\n"
    "    li r3, 5             ; 4.1 balance: pull work\n"
    "    endregion balance    ; 4.1 balance: pull work\n"
    "    fadd r2, r2, r2      ; 2.3 resample: zero-order\n"
    "    endregion warp       ; 2.4 send\n"
    "    halt                 ; end of frame\n";

/* Profile rows: opcode executions cycles active masked comm rounds conflicts. */
typedef struct row {
    const char *op;
    unsigned e, c, act, m, comm, r, x;
} row;

static const row prof_a[] = {
    {"region", 1, 0, 0, 0, 0, 0, 0}, {"li", 1, 2, 16, 0, 0, 0, 0},
    {"addi", 10, 100, 120, 40, 0, 0, 0}, {"fmul", 10, 50, 160, 0, 0, 0, 0},
    {"fadd", 10, 30, 160, 0, 0, 0, 0}, {"endregion", 1, 0, 0, 0, 0, 0, 0},
    {"halt", 1, 1, 0, 0, 0, 0, 0},
};
static const row prof_b[] = {
    {"region", 1, 0, 0, 0, 0, 0, 0}, {"li", 1, 2, 16, 0, 0, 0, 0},
    {"addi", 10, 60, 140, 20, 0, 0, 0}, {"region", 1, 0, 0, 0, 0, 0, 0},
    {"li", 7, 200, 12, 700, 150, 3, 1}, {"endregion", 1, 0, 0, 0, 0, 0, 0},
    {"fadd", 10, 45, 160, 0, 0, 0, 0}, {"endregion", 1, 0, 0, 0, 0, 0, 0},
    {"halt", 1, 1, 0, 0, 0, 0, 0},
};

static void path_of(char *buf, size_t size, const char *name)
{
    snprintf(buf, size, "%s/%s", dir, name);
}

static void write_text(const char *name, const char *text)
{
    char path[128];
    path_of(path, sizeof path, name);
    FILE *fp = fopen(path, "w");
    assert_non_null(fp);
    fputs(text, fp);
    assert_int_equal(fclose(fp), 0);
}

static void write_prof(const char *name, const char *trace, unsigned long long cycles,
                       const row *rows, size_t n)
{
    char path[128];
    path_of(path, sizeof path, name);
    FILE *fp = fopen(path, "w");
    assert_non_null(fp);
    fprintf(fp, "# mp2prof 1\n# trace=%s machine=test pes=16 cycles=%llu clock_mhz=12.5\n%s",
            trace, cycles, hdr);
    for (size_t i = 0; i < n; i++)
        fprintf(fp, "%zu\t%zu\t%s\t%u\t%u\t%u\t%u\t%u\t%u\t%u\n", i, i + 3, rows[i].op, rows[i].e,
                rows[i].c, rows[i].act, rows[i].m, rows[i].comm, rows[i].r, rows[i].x);
    assert_int_equal(fclose(fp), 0);
}

/* Run "tinspect diff ARGS"; stdout and stderr into out[] and err[].  The exit status. */
static char out[1 << 20], err[4096];

static int run_diff(const char *args)
{
    const char *bin = getenv("BIN");
    char cmd[1024], po[128], pe[128];
    path_of(po, sizeof po, "stdout");
    path_of(pe, sizeof pe, "stderr");
    snprintf(cmd, sizeof cmd, "%s/tinspect diff %s >%s 2>%s", bin && *bin ? bin : "bin", args,
             po, pe);
    int st = system(cmd);
    assert_true(WIFEXITED(st));
    uint8_t *data;
    size_t n;
    assert_int_equal(mp2_read_file(po, &data, &n), 0);
    assert_true(n < sizeof out);
    memcpy(out, data, n + 1);
    free(data);
    assert_int_equal(mp2_read_file(pe, &data, &n), 0);
    snprintf(err, sizeof err, "%s", (const char *)data);
    free(data);
    return WEXITSTATUS(st);
}

static void has(const char *text, const char *want)
{
    if (!strstr(text, want))
        fail_msg("output lacks '%s':\n%s", want, text);
}

/* The JSON line of rank r, into buf. */
static void rank_line(int r, char *buf, size_t size)
{
    char key[32];
    snprintf(key, sizeof key, "{\"rank\": %d,", r);
    const char *s = strstr(out, key);
    if (!s)
        fail_msg("no rank %d in:\n%s", r, out);
    const char *e = strchr(s, '\n');
    snprintf(buf, size, "%.*s", (int)(e ? e - s : (long)strlen(s)), s);
}

static int setup(void **state)
{
    (void)state;
    const char *tmp = getenv("TMPDIR");
    snprintf(dir, sizeof dir, "%s/mp2diff.XXXXXX", tmp && *tmp && strlen(tmp) < 40 ? tmp : "/tmp");
    if (!mkdtemp(dir))
        return -1;
    char abs_b[128];
    path_of(abs_b, sizeof abs_b, "tB.trace");
    write_text("tA.trace", trace_a);
    write_text("tB.trace", trace_b);
    /* A names its trace relative to the profile's folder, B by an absolute path */
    write_prof("a.prof", "tA.trace", 190, prof_a, sizeof prof_a / sizeof prof_a[0]);
    write_prof("b.prof", abs_b, 300, prof_b, sizeof prof_b / sizeof prof_b[0]);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, getenv("KEEP") ? "true %s" : "rm -rf %s", dir);
    return system(cmd) == 0 ? 0 : -1;
}

static void test_alignment_json(void **state)
{
    (void)state;
    char args[512], buf[2048];
    snprintf(args, sizeof args, "%s/a.prof %s/b.prof --json", dir, dir);
    assert_int_equal(run_diff(args), 0);
    assert_string_equal(err, "");
    has(out, "\"cycles\": 190, \"clock_mhz\": 12.5, \"ms\": 0.015200, \"instructions\": 7, "
             "\"instruction_cycles\": 183}");
    has(out, "\"instructions\": 9, \"instruction_cycles\": 308}");
    has(out, "\"delta_cycles\": 110, \"delta_ms\": 0.008800, \"ratio\": 1.578947,");
    has(out, "\"delta_instruction_cycles\": 125,");
    has(out, "\"alignment\": {\"mode\": \"stage\", \"paired\": 6, \"same_text\": 5, "
             "\"same_opcode\": 1, \"only_a\": 1, \"only_b\": 3}");
    has(out, "\"notes\": []");
    /* regions, in program order */
    has(out, "{\"region\": \"warp\", \"a\": {\"lines\": 6, \"executions\": 33, \"cycles\": 182, "
             "\"masked\": 40, \"comm\": 0, \"rounds\": 0}, \"b\": {\"lines\": 5, \"executions\": "
             "23, \"cycles\": 107, \"masked\": 20, \"comm\": 0, \"rounds\": 0}, "
             "\"delta_cycles\": -75, \"share\": -60.000000}");
    has(out, "{\"region\": \"warp/balance\", \"a\": {\"lines\": 0, \"executions\": 0, "
             "\"cycles\": 0, \"masked\": 0, \"comm\": 0, \"rounds\": 0}, \"b\": {\"lines\": 3, "
             "\"executions\": 9, \"cycles\": 200, \"masked\": 700, \"comm\": 150, \"rounds\": 3}, "
             "\"delta_cycles\": 200, \"share\": 160.000000}");
    has(out, "{\"region\": \"-\", \"a\": {\"lines\": 1, \"executions\": 1, \"cycles\": 1, "
             "\"masked\": 0, \"comm\": 0, \"rounds\": 0}, \"b\": {\"lines\": 1, \"executions\": 1, "
             "\"cycles\": 1, \"masked\": 0, \"comm\": 0, \"rounds\": 0}, \"delta_cycles\": 0, "
             "\"share\": 0}");
    /* stages: 2.3 keeps its key across the two comments and the split */
    has(out, "{\"region\": \"warp\", \"stage\": \"2.3 resample\", \"label\": \"2.3 resample\", "
             "\"a\": {\"lines\": 3, \"executions\": 30, \"cycles\": 180, \"masked\": 40, "
             "\"comm\": 0, \"rounds\": 0}, \"b\": {\"lines\": 2, \"executions\": 20, \"cycles\": 105, "
             "\"masked\": 20, \"comm\": 0, \"rounds\": 0}, \"delta_cycles\": -75, \"share\": "
             "-60.000000}");
    has(out, "\"stage\": \"4.1 balance\", \"label\": \"4.1 balance\"");
    has(out, "\"stage\": \"end of frame\", \"label\": \"end of frame\"");
    const char *order[] = {"\"stage\": \"2.0 VWS\"", "\"stage\": \"2.3 resample\"",
                           "\"stage\": \"4.1 balance\"", "\"stage\": \"2.4\"",
                           "\"stage\": \"end of frame\""};
    const char *prev = out;
    for (size_t i = 0; i < sizeof order / sizeof order[0]; i++) {
        const char *at = strstr(prev, order[i]);
        if (!at)
            fail_msg("stage %s missing or out of order", order[i]);
        prev = at;
    }
    /* lines by |delta cycles| */
    has(out, "\"metric\": \"cycles\",\n  \"differing_lines\": 4,");
    rank_line(1, buf, sizeof buf);
    has(buf, "\"match\": \"only_b\", \"region\": \"warp/balance\", \"stage\": \"4.1 balance\", "
             "\"delta\": 200, \"a\": null, \"b\": {\"pc\": 4, \"line\": 7, \"text\": \"li r3, 5\"");
    has(buf, "\"executions\": 7, \"cycles\": 200, \"masked\": 700, \"comm\": 150, "
             "\"rounds\": 3, \"conflicts\": 1}}");
    rank_line(2, buf, sizeof buf);
    has(buf, "\"match\": \"only_a\", \"region\": \"warp\", \"stage\": \"2.3 resample\", "
             "\"delta\": -50, \"a\": {\"pc\": 3, \"line\": 6, \"text\": \"fmul r2, r2, r2\", "
             "\"comment\": \"\"");
    has(buf, "\"b\": null}");
    rank_line(3, buf, sizeof buf);
    has(buf, "\"match\": \"same_opcode\", \"region\": \"warp\", \"stage\": \"2.3 resample\", "
             "\"delta\": -40, \"a\": {\"pc\": 2,");
    has(buf, "\"text\": \"addi r1, r1, 1\"");
    has(buf, "\"b\": {\"pc\": 2, \"line\": 5, \"text\": \"addi r1, r1, 2\", \"comment\": "
             "\"2.3 resample: zero-order\"");
    rank_line(4, buf, sizeof buf);
    has(buf, "\"match\": \"same_text\", \"region\": \"warp\", \"stage\": \"2.3 resample\", "
             "\"delta\": 15, \"a\": {\"pc\": 4,");
    has(buf, "\"b\": {\"pc\": 6,");
    assert_null(strstr(out, "{\"rank\": 5,"));

    /* -n 2 keeps the top two; --by masked ranks by masked PE-cycles */
    snprintf(args, sizeof args, "%s/a.prof %s/b.prof --json -n 2 --by masked", dir, dir);
    assert_int_equal(run_diff(args), 0);
    has(out, "\"metric\": \"masked\",\n  \"differing_lines\": 2,");
    rank_line(1, buf, sizeof buf);
    has(buf, "\"delta\": 700,");
    rank_line(2, buf, sizeof buf);
    has(buf, "\"match\": \"same_opcode\", \"region\": \"warp\", \"stage\": \"2.3 resample\", "
             "\"delta\": -20,");
}

static void test_alignment_text(void **state)
{
    (void)state;
    char args[512];
    snprintf(args, sizeof args, "%s/a.prof %s/b.prof", dir, dir);
    assert_int_equal(run_diff(args), 0);
    assert_string_equal(err, "");
    has(out, "B-A +110 cycles (+0.008800 ms), B/A = 1.579\n");
    has(out, "instruction cycles summed over lines: A 183, B 308, B-A +125");
    has(out, "aligned by region, stage and instruction: A 7 lines, B 9; 6 paired (5 same text, "
             "1 same opcode only); 1 only in A, 3 only in B\n");
    has(out, "\nwarp             2.3 resample                        180          105          "
             "-75  -60.0%              40              20           0           0        0        "
             "0\n");
    has(out, "\nwarp/balance     4.1 balance                           0          200         "
             "+200 +160.0%               0             700           0         150        0        "
             "3\n");
    has(out, "\n-                           1            1           +0    0.0%");
    has(out, "\ntotal                                                183          308         "
             "+125 +100.0%              40             720           0         150        0        "
             "3\n");
    has(out, "\n   1          +200            -          200          -          7               "
             "-             700           -         150      -      4 > 4.1 balance             "
             "   li r3, 5\n");
    has(out, "\n   2           -50           50            -         10          -               "
             "0               -           0           -      3      - < 2.3 resample");
    has(out, " ~ 2.3 resample               addi r1, r1, 1 | addi r1, r1, 2\n");
    has(out, "      4      6 = 2.3 resample               fadd r2, r2, r2\n");
    /* deterministic */
    char first[sizeof out];
    memcpy(first, out, sizeof out);
    assert_int_equal(run_diff(args), 0);
    assert_string_equal(first, out);
}

static void test_missing_trace(void **state)
{
    (void)state;
    char args[512];
    write_prof("lost.prof", "no/such.trace", 190, prof_a, sizeof prof_a / sizeof prof_a[0]);
    snprintf(args, sizeof args, "%s/lost.prof %s/b.prof --json", dir, dir);
    assert_int_equal(run_diff(args), 0);
    has(out, "\"trace_used\": false");
    has(out, "\"alignment\": {\"mode\": \"opcode\", \"paired\": 6, \"same_text\": 0, "
             "\"same_opcode\": 6, \"only_a\": 1, \"only_b\": 3}");
    has(out, "\"notes\": [\"A's trace is not used (no/such.trace: cannot open");
    has(out, "both runs aligned by opcode only, no stages or regions\"]");
    has(out, "\"stage\": \"(no trace)\"");
    has(err, "tinspect: warning: ");
    has(err, "lost.prof: trace not used (no/such.trace: cannot open");
    /* the text form says so too */
    snprintf(args, sizeof args, "%s/lost.prof %s/b.prof", dir, dir);
    assert_int_equal(run_diff(args), 0);
    has(out, "aligned by opcode only: A 7 lines, B 9; 6 paired (0 same text, 6 same opcode "
             "only)");
    has(out, "\nnote: A's trace is not used (no/such.trace: cannot open");
    /* --trace-a names it */
    snprintf(args, sizeof args, "%s/lost.prof %s/b.prof --json --trace-a %s/tA.trace", dir, dir,
             dir);
    assert_int_equal(run_diff(args), 0);
    has(out, "\"mode\": \"stage\", \"paired\": 6, \"same_text\": 5");
    /* a trace that is not the one profiled: B's trace for A's profile */
    snprintf(args, sizeof args, "%s/a.prof %s/b.prof --json --trace-a %s/tB.trace", dir, dir,
             dir);
    assert_int_equal(run_diff(args), 0);
    has(out, "\"mode\": \"opcode\"");
    has(out, "a.prof: profile has 7 instructions, trace ");
    /* --opcode-only */
    snprintf(args, sizeof args, "%s/a.prof %s/b.prof --opcode-only --json", dir, dir);
    assert_int_equal(run_diff(args), 0);
    assert_string_equal(err, "");
    has(out, "\"mode\": \"opcode\", \"paired\": 6");
    has(out, "\"notes\": [\"--opcode-only: both runs aligned by opcode only\"]");
}

/* Programs too long to align in one piece go block by block. */
static void test_long_programs(void **state)
{
    (void)state;
    enum { HALF = 4100, EXTRA = 10 };
    size_t cap = 64 * (2 * HALF + EXTRA) + 64;
    char *ta = malloc(cap), *tb = malloc(cap);
    row *ra = calloc(2 * HALF, sizeof *ra), *rb = calloc(2 * HALF + EXTRA, sizeof *rb);
    assert_true(ta && tb && ra && rb);
    size_t la = (size_t)sprintf(ta, ".mp2trace 1\n"), lb = (size_t)sprintf(tb, ".mp2trace 1\n");
    for (int i = 0; i < 2 * HALF; i++) {
        const char *c = i < HALF ? "2.0 setup" : "2.3 resample";
        la += (size_t)sprintf(ta + la, "    li r1, %d ; %s\n", i, c);
        ra[i].op = "li";
        ra[i].e = 1;
        ra[i].c = 2;
    }
    for (int i = 0; i < 2 * HALF + EXTRA; i++) {
        int k = i < HALF ? i : i < HALF + EXTRA ? -1 : i - EXTRA;
        if (k < 0)
            lb += (size_t)sprintf(tb + lb, "    li r3, 0 ; 4.1 balance\n");
        else
            lb += (size_t)sprintf(tb + lb, "    li r1, %d ; %s\n", k,
                                  k < HALF ? "2.0 setup" : "2.3 resample");
        rb[i].op = "li";
        rb[i].e = 1;
        rb[i].c = k < 0 ? 5u : 2u;
    }
    write_text("long_a.trace", ta);
    write_text("long_b.trace", tb);
    write_prof("long_a.prof", "long_a.trace", 1, ra, 2 * HALF);
    write_prof("long_b.prof", "long_b.trace", 1, rb, 2 * HALF + EXTRA);
    char args[512];
    snprintf(args, sizeof args, "%s/long_a.prof %s/long_b.prof --json -n 1", dir, dir);
    assert_int_equal(run_diff(args), 0);
    has(out, "\"alignment\": {\"mode\": \"stage\", \"paired\": 8200, \"same_text\": 8200, "
             "\"same_opcode\": 0, \"only_a\": 0, \"only_b\": 10}");
    has(out, "too long to align in one piece");
    assert_null(strstr(out, "paired by position"));
    has(out, "\"stage\": \"4.1\", \"label\": \"4.1 balance\", \"a\": {\"lines\": 0");
    has(out, "\"delta_instruction_cycles\": 50,");
    free(ta);
    free(tb);
    free(ra);
    free(rb);
}

static void test_bad_input(void **state)
{
    (void)state;
    char args[512];
    static const struct {
        const char *args;  /* %1$s is the folder */
        const char *msg;
    } cases[] = {
        {"%s/none.prof %s/b.prof", "none.prof: cannot open"},
        {"%s/bad.prof %s/b.prof", "bad.prof:4: column cycles: expected a number, found 'x'"},
        {"%s/notprof.prof %s/b.prof", "notprof.prof:1: not an mp2sim profile"},
        {"%s/a.prof", "diff: need two profiles"},
        {"%s/a.prof %s/b.prof %s/a.prof", "diff: unexpected argument"},
        {"%s/a.prof %s/b.prof -n x", "diff: -n needs a number (0 = all), not 'x'"},
        {"%s/a.prof %s/b.prof --by time", "diff: --by must be cycles, masked or comm"},
        {"%s/a.prof %s/b.prof --frob", "diff: unexpected argument '--frob'"},
    };
    write_text("bad.prof", "# mp2prof 1\n# pes=4\npc\tline\topcode\texecutions\tcycles\t"
                           "active_pe_sum\tmasked_pe_cycles\tcomm_cycles\trouter_rounds\t"
                           "router_conflicts\n0\t1\tli\t1\tx\t3\t4\t5\t6\t7\n");
    write_text("notprof.prof", "hello\n");
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        snprintf(args, sizeof args, cases[i].args, dir, dir, dir);
        assert_int_equal(run_diff(args), 2);
        assert_string_equal(out, "");
        if (strncmp(err, "tinspect: ", 10) != 0 || !strstr(err, cases[i].msg))
            fail_msg("case %zu: got '%s', want '%s'", i, err, cases[i].msg);
        const char *nl = strchr(err, '\n');
        if (!nl || nl[1])
            fail_msg("case %zu: not one line: '%s'", i, err);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_alignment_json), cmocka_unit_test(test_alignment_text),
        cmocka_unit_test(test_missing_trace),  cmocka_unit_test(test_long_programs),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
