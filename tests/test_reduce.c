/* test_reduce.c — the reduction network: every reduction over full, masked and empty active
 * sets with exact results, the deterministic f32 summation order, scans, and tree latency;
 * the global OR the blocked engine's ranges work out as they finish, against the plain
 * interpreter's. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdlib.h>

#include "mp2/net.h"
#include "mp2/util.h"
#include "simtest.h"
#include "testutil.h"

static uint32_t fbits(float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    return u;
}

static float ffrom(uint32_t u)
{
    float f;
    memcpy(&f, &u, 4);
    return f;
}

typedef struct rig {
    mp2_machine m;
    mp2_net *n;
    uint32_t v[1024], fv[1024];
    uint8_t act[1024];
} rig;

static void rig_init(rig *r)
{
    test_machine(&r->m, 32, 32);
    r->n = net_new(&r->m);
    for (uint32_t p = 0; p < 1024; p++) {
        r->v[p] = (uint32_t)((int32_t)p - 500);      /* -500 .. 523 */
        r->fv[p] = fbits((float)p * 0.5f - 100.0f);  /* -100 .. 411.5 */
        r->act[p] = 1;
    }
}

static uint32_t red(rig *r, mp2_opcode op, const uint32_t *v)
{
    uint64_t cyc;
    uint32_t x = red_reduce(r->n, op, v, r->act, &cyc, NULL);
    /* latency: cost.reduce + setup + step * log2(1024) */
    assert_int_equal(cyc, r->m.cost[CLASS_REDUCE] + 6 + 2 * 10);
    return x;
}

static void test_full_set(void **state)
{
    (void)state;
    rig r;
    rig_init(&r);
    assert_int_equal(red(&r, OP_gor, r.v), 0xffffffffu); /* negative values set every bit */
    int64_t sum = 0;
    for (int p = 0; p < 1024; p++)
        sum += p - 500;
    assert_int_equal((int32_t)red(&r, OP_radd, r.v), (int32_t)sum);
    assert_int_equal((int32_t)red(&r, OP_rmax, r.v), 523);
    assert_int_equal((int32_t)red(&r, OP_rmin, r.v), -500);
    assert_int_equal(red(&r, OP_count, r.v), 1023); /* PE 500 holds 0 */
    assert_int_equal((int32_t)red(&r, OP_first, r.v), -500);
    assert_true(ffrom(red(&r, OP_rmaxf, r.fv)) == 411.5f);
    assert_true(ffrom(red(&r, OP_rminf, r.fv)) == -100.0f);
    /* the f32 sum of an arithmetic series of exactly representable halves is exact */
    assert_true(ffrom(red(&r, OP_raddf, r.fv)) == 1024.0f * (-100.0f + 411.5f) / 2.0f);
    net_free(r.n);
}

static void test_masked_set(void **state)
{
    (void)state;
    rig r;
    rig_init(&r);
    /* active: PEs 600..609 only */
    for (uint32_t p = 0; p < 1024; p++)
        r.act[p] = (uint8_t)(p >= 600 && p < 610);
    assert_int_equal(red(&r, OP_radd, r.v), 100 + 101 + 102 + 103 + 104 + 105 + 106 + 107 + 108 + 109);
    assert_int_equal(red(&r, OP_rmax, r.v), 109);
    assert_int_equal(red(&r, OP_rmin, r.v), 100);
    assert_int_equal(red(&r, OP_first, r.v), 100);
    assert_int_equal(red(&r, OP_count, r.v), 10);
    assert_int_equal(red(&r, OP_gor, r.v), 100 | 101 | 102 | 103 | 104 | 105 | 106 | 107 | 108 | 109);
    net_free(r.n);
}

static void test_empty_set(void **state)
{
    (void)state;
    rig r;
    rig_init(&r);
    memset(r.act, 0, sizeof r.act);
    assert_int_equal(red(&r, OP_gor, r.v), 0);
    assert_int_equal(red(&r, OP_radd, r.v), 0);
    assert_int_equal(red(&r, OP_count, r.v), 0);
    assert_int_equal(red(&r, OP_first, r.v), 0);
    assert_int_equal((int32_t)red(&r, OP_rmax, r.v), INT32_MIN);
    assert_int_equal((int32_t)red(&r, OP_rmin, r.v), INT32_MAX);
    assert_true(ffrom(red(&r, OP_raddf, r.fv)) == 0.0f);
    assert_true(isinf(ffrom(red(&r, OP_rmaxf, r.fv))) && ffrom(red(&r, OP_rmaxf, r.fv)) < 0);
    assert_true(isinf(ffrom(red(&r, OP_rminf, r.fv))) && ffrom(red(&r, OP_rminf, r.fv)) > 0);
    net_free(r.n);
}

/* Pairwise over PE positions: (PE0 + PE1) + (PE2 + PE3).  With 1e8, 1, -1e8, 1 that is
 * 1e8 + -1e8 = 0 in f32, where a left-to-right sum would give 1.  The order is fixed by the
 * positions of the active PEs: 1e8, -1e8, 1 on PEs 0, 1, 3 gives (1e8 + -1e8) + 1 = 1, but on
 * PEs 0, 2, 3 gives 1e8 + (-1e8 + 1) = 0. */
static void test_f32_sum_order(void **state)
{
    (void)state;
    rig r;
    rig_init(&r);
    memset(r.act, 0, sizeof r.act);
    r.fv[0] = fbits(1e8f);
    r.fv[1] = fbits(1.0f);
    r.fv[2] = fbits(-1e8f);
    r.fv[3] = fbits(1.0f);
    r.act[0] = r.act[1] = r.act[2] = r.act[3] = 1;
    assert_true(ffrom(red(&r, OP_raddf, r.fv)) == 0.0f);
    r.fv[1] = fbits(-1e8f);
    r.act[2] = 0;
    assert_true(ffrom(red(&r, OP_raddf, r.fv)) == 1.0f);
    r.fv[2] = fbits(-1e8f);
    r.act[2] = 1;
    r.act[1] = 0;
    assert_true(ffrom(red(&r, OP_raddf, r.fv)) == 0.0f);
    net_free(r.n);
}

static void test_scanadd(void **state)
{
    (void)state;
    rig r;
    rig_init(&r);
    uint32_t one[1024], out[1024];
    for (uint32_t p = 0; p < 1024; p++) {
        one[p] = 1;
        out[p] = 77;
        r.act[p] = (uint8_t)(p % 4 == 1);
    }
    uint64_t c = red_scanadd(r.n, out, one, r.act, NULL);
    assert_int_equal(c, r.m.cost[CLASS_SCAN] + 6 + 2 * 3 * 10);
    for (uint32_t p = 0; p < 1024; p++)
        assert_int_equal(out[p], p % 4 == 1 ? p / 4 + 1 : 77); /* rank among active, or kept */
    red_scanadd(r.n, one, one, r.act, NULL); /* in place */
    assert_int_equal(one[1021], 256);
    net_free(r.n);
}

/* NaN and signed zeros in rminf / rmaxf: NaNs (quiet or signalling, anywhere in PE order)
 * are skipped, -0 is below +0, all-NaN gives the empty-set value. */
static void test_f32_minmax_nan(void **state)
{
    (void)state;
    const uint32_t snan = 0x7f800001u, qnan = 0x7fc00000u, nsnan = 0xff800001u;
    rig r;
    rig_init(&r);
    for (uint32_t p = 0; p < 1024; p++)
        r.fv[p] = fbits((float)p);
    r.fv[5] = snan; /* PEs 0..4 before the NaN must still count */
    assert_true(ffrom(red(&r, OP_rminf, r.fv)) == 0.0f);
    assert_true(ffrom(red(&r, OP_rmaxf, r.fv)) == 1023.0f);
    r.fv[1023] = qnan;
    r.fv[0] = nsnan;
    assert_true(ffrom(red(&r, OP_rminf, r.fv)) == 1.0f);
    assert_true(ffrom(red(&r, OP_rmaxf, r.fv)) == 1022.0f);
    for (uint32_t p = 0; p < 1024; p++)
        r.fv[p] = p % 2 ? snan : qnan;
    assert_int_equal(red(&r, OP_rminf, r.fv), fbits(INFINITY));
    assert_int_equal(red(&r, OP_rmaxf, r.fv), fbits(-INFINITY));
    for (uint32_t p = 0; p < 1024; p++)
        r.fv[p] = fbits(p % 3 ? 0.0f : -0.0f);
    assert_int_equal(red(&r, OP_rminf, r.fv), 0x80000000u);
    assert_int_equal(red(&r, OP_rmaxf, r.fv), 0x00000000u);
    net_free(r.n);
}

/* Global ORs after held instructions (the ranges fold them: sim/engine.c eng_flush_or), under
 * every E-bit set, a few, the complement of some, none, after an X-net shift that followed
 * another OR (nothing held: the column is folded as it is, not the last OR's value) and over
 * a uniform register.  PE p holds 1 << (p % 32), so an inactive PE's bit would show.  The
 * same values and cycles on the plain interpreter, the engine on one thread and on two with
 * 64-PE ranges (core-1k.cfg: 1024 PEs). */
static void test_gor_in_ranges(void **state)
{
    (void)state;
    mp2_machine m;
    core_machine(&m);
    const char *text = ".mp2trace 1\n"
                       "    iproc r0\n"
                       "    andi r1, r0, 31\n"
                       "    li r2, 1\n"
                       "    shl r3, r2, r1\n"  /* 1 << (p % 32) */
                       "    gor s1, r3\n"      /* every PE */
                       "    lti r4, r0, 3\n"
                       "    if r4\n"
                       "    gor s2, r3\n"      /* PEs 0..2 */
                       "    endif\n"
                       "    lti r5, r0, 1000\n"
                       "    if r5\n"
                       "    else\n"
                       "    gor s3, r3\n"      /* PEs 1000..1023: bits 8..31 */
                       "    xget r3, r3, e, 1\n" /* from the east: bits 9..31 and 0 */
                       "    gor s4, r3\n"      /* nothing held since the last OR */
                       "    endif\n"
                       "    lti r6, r0, 0\n"
                       "    if r6\n"
                       "    gor s5, r3\n"      /* no PE */
                       "    endif\n"
                       "    li r7, 0x50\n"
                       "    gor s6, r7\n"      /* one value on every PE */
                       "    halt\n";
    const uint32_t want[7] = {0, 0xffffffffu, 7, 0xffffff00u, 0xfffffe01u, 0, 0x50};
    uint64_t cycles = 0;
    for (int k = 0; k < 3; k++) {
        simtest t;
        simtest_mode(&t, &m, text, k);
        for (unsigned r = 1; r <= 6; r++)
            if (t.s.acu.s[r] != want[r])
                fail_msg("mode %d: s%u = 0x%x, want 0x%x", k, r, t.s.acu.s[r], want[r]);
        if (k == 0)
            cycles = t.s.st.cycles;
        assert_int_equal(t.s.st.cycles, cycles);
        simtest_free(&t);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_full_set),
        cmocka_unit_test(test_masked_set),
        cmocka_unit_test(test_empty_set),
        cmocka_unit_test(test_f32_sum_order),
        cmocka_unit_test(test_scanadd),
        cmocka_unit_test(test_f32_minmax_nan),
        cmocka_unit_test(test_gor_in_ranges),
    };
    return cmocka_run_group_tests_name("reduce", tests, NULL, NULL);
}
