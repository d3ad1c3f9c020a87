/* test_xnet.c — the X-net: toroidal wraparound at every edge and corner in all 8 directions on
 * 1K and 16K grids, any distance, active receivers only, pipe and copy timing; the same on
 * host threads (net_set_workers), ranges of PEs that split rows included. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <stdlib.h>

#include "mp2/net.h"
#include "mp2/util.h"
#include "testutil.h"

static const int dx[8] = {0, 1, 1, 1, 0, -1, -1, -1};
static const int dy[8] = {-1, -1, 0, 1, 1, 1, 0, -1};

/* Independent reference: coordinates, modular arithmetic on signed values. */
static uint32_t ref_neighbor(const mp2_machine *m, uint32_t p, int dir, uint32_t d)
{
    long nx = m->nxproc, ny = m->nyproc;
    long x = (long)(p % m->nxproc) + dx[dir] * (long)d;
    long y = (long)(p / m->nxproc) + dy[dir] * (long)d;
    x = ((x % nx) + nx) % nx;
    y = ((y % ny) + ny) % ny;
    return (uint32_t)(y * nx + x);
}

/* The four corners of a 32x32 grid, by hand: PE 0 = (0,0), 31 = (31,0), 992 = (0,31),
 * 1023 = (31,31).  north is row - 1. */
static void test_corners_by_hand(void **state)
{
    (void)state;
    mp2_machine m;
    test_machine(&m, 32, 32);
    /*                           n    ne   e   se  s   sw  w    nw */
    const uint32_t from0[8] = {992, 993, 1, 33, 32, 63, 31, 1023};
    const uint32_t from1023[8] = {991, 960, 992, 0, 31, 30, 1022, 990};
    const uint32_t from31[8] = {1023, 992, 0, 32, 63, 62, 30, 1022};
    const uint32_t from992[8] = {960, 961, 993, 1, 0, 31, 1023, 991};
    for (int d = 0; d < 8; d++) {
        assert_int_equal(xnet_neighbor(&m, 0, (mp2_dir)d, 1), from0[d]);
        assert_int_equal(xnet_neighbor(&m, 1023, (mp2_dir)d, 1), from1023[d]);
        assert_int_equal(xnet_neighbor(&m, 31, (mp2_dir)d, 1), from31[d]);
        assert_int_equal(xnet_neighbor(&m, 992, (mp2_dir)d, 1), from992[d]);
    }
}

/* Every PE, every direction, distances across the wrap, on an nx x ny grid; with threads
 * (1: none) host threads and, then, every fifth PE inactive (it keeps its word). */
static void check_grid(uint32_t nx, uint32_t ny, unsigned threads)
{
    mp2_machine m;
    test_machine(&m, nx, ny);
    mp2_net *n = net_new(&m);
    if (threads > 1)
        net_set_workers(n, thread_run, &threads, threads);
    uint32_t *src = mp2_malloc(m.pes * 4), *dst = mp2_malloc(m.pes * 4);
    uint8_t *act = mp2_malloc(m.pes);
    const uint32_t dists[] = {1, 2, 3, 7, nx - 1, nx, nx + 1, 2 * nx + 5};
    uint32_t on = 0;
    for (uint32_t p = 0; p < m.pes; p++) {
        act[p] = threads == 1 || p % 5 != 2;
        on += act[p];
    }
    for (int dir = 0; dir < 8; dir++)
        for (size_t k = 0; k < sizeof dists / sizeof dists[0]; k++) {
            for (uint32_t p = 0; p < m.pes; p++) {
                src[p] = p * 3u + 7u;
                dst[p] = ~p;
            }
            mp2_netstats st = {0};
            xnet_get(n, dst, src, act, (mp2_dir)dir, dists[k], 0, &st);
            for (uint32_t p = 0; p < m.pes; p++) {
                uint32_t q = ref_neighbor(&m, p, dir, dists[k]);
                if (dst[p] != (act[p] ? q * 3u + 7u : ~p))
                    fail_msg("%ux%u, %u threads, dir %d dist %u PE %u: got %u want from PE %u",
                             nx, ny, threads, dir, dists[k], p, dst[p], act[p] ? q : p);
                assert_int_equal(xnet_neighbor(&m, p, (mp2_dir)dir, dists[k]), q);
            }
            assert_int_equal(st.xnet_words, on);
        }
    free(src);
    free(dst);
    free(act);
    net_free(n);
}

static void test_wrap_1k(void **state) { (void)state; check_grid(32, 32, 1); }
static void test_wrap_16k(void **state) { (void)state; check_grid(128, 128, 1); }
static void test_wrap_rectangular(void **state) { (void)state; check_grid(64, 32, 1); }

/* On host threads: 16K on 2 (ranges of whole rows), and 48 x 24 on 3 (24 ranges of 64 PEs:
 * most begin or end inside a row). */
static void test_wrap_threads(void **state)
{
    (void)state;
    check_grid(128, 128, 2);
    check_grid(48, 24, 3);
}

/* Receivers must be active; senders need not be.  Source and destination may be one column. */
static void test_masking_and_aliasing(void **state)
{
    (void)state;
    mp2_machine m;
    test_machine(&m, 32, 32);
    mp2_net *n = net_new(&m);
    uint32_t reg[1024];
    uint8_t act[1024];
    for (uint32_t p = 0; p < 1024; p++) {
        reg[p] = p;
        act[p] = (uint8_t)(p % 2 == 0); /* even columns receive */
    }
    xnet_get(n, reg, reg, act, DIR_E, 1, 0, NULL); /* in place: rD == rA */
    for (uint32_t p = 0; p < 1024; p++) {
        uint32_t want = p % 2 == 0 ? ref_neighbor(&m, p, DIR_E, 1) : p;
        assert_int_equal(reg[p], want); /* odd (inactive) PEs sent but kept their value */
    }
    /* again in place on 3 host threads, from the south-west: every word is the one before */
    unsigned threads = 3;
    net_set_workers(n, thread_run, &threads, threads);
    uint32_t before[1024];
    memcpy(before, reg, sizeof reg);
    xnet_get(n, reg, reg, act, DIR_SW, 2, 0, NULL);
    for (uint32_t p = 0; p < 1024; p++)
        assert_int_equal(reg[p], p % 2 == 0 ? before[ref_neighbor(&m, p, DIR_SW, 2)] : before[p]);
    net_free(n);
}

/* pipe: cost.xpipe + setup + 32 + hop * d;  copy: cost.xcopy + d * (setup + 32). */
static void test_timing(void **state)
{
    (void)state;
    mp2_machine m;
    test_machine(&m, 32, 32);
    mp2_net *n = net_new(&m);
    uint32_t a[1024] = {0}, b[1024] = {0};
    uint8_t act[1024];
    memset(act, 1, sizeof act);
    for (uint32_t d = 1; d <= 64; d *= 2) {
        assert_int_equal(xnet_get(n, a, b, act, DIR_N, d, 0, NULL),
                         m.cost[CLASS_XPIPE] + 4 + 32 + d);
        assert_int_equal(xnet_get(n, a, b, act, DIR_N, d, 1, NULL),
                         m.cost[CLASS_XCOPY] + d * 36);
    }
    m.xnet_bits_per_clock = 4; /* a 4-bit link moves a word in 8 clocks */
    assert_int_equal(xnet_get(n, a, b, act, DIR_SW, 3, 0, NULL), m.cost[CLASS_XPIPE] + 4 + 8 + 3);
    net_free(n);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_corners_by_hand),
        cmocka_unit_test(test_wrap_1k),
        cmocka_unit_test(test_wrap_16k),
        cmocka_unit_test(test_wrap_rectangular),
        cmocka_unit_test(test_wrap_threads),
        cmocka_unit_test(test_masking_and_aliasing),
        cmocka_unit_test(test_timing),
    };
    return cmocka_run_group_tests_name("xnet", tests, NULL, NULL);
}
