/* test_balance.c — static balancing of box64 over 4K PEs ends within a node or two and reports
 * its iterations; node ownership stays a partition; the dynamic plan finishes no later than
 * no balancing; heatmaps are written. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "mp2/balance.h"
#include "mp2/util.h"

static void test_box64_static(void **state)
{
    (void)state;
    vol_t v;
    lay_t l;
    oct_set o;
    bal_plan p;
    assert_int_equal(vol_phantom("box64", 64, &v), 0);
    assert_int_equal(lay_init(&l, 64, 4096), 0);
    oct_build(&v, &l, 0, &o);
    bal_static(&o, &l, &p);
    assert_true(p.sb.max - p.sb.min > 2);     /* unbalanced to start with */
    assert_true(p.sa.max - p.sa.min <= 2);    /* a few nodes at most afterwards */
    assert_true(p.sa.max <= p.sb.max);
    assert_true(p.iterations > 0);
    assert_true(p.sa.mean == p.sb.mean);
    /* every node has exactly one owner, and the lists agree with the counts */
    uint64_t total = 0;
    uint8_t *seen = mp2_calloc(o.nnodes, 1);
    for (uint32_t pe = 0; pe < l.pes; pe++) {
        assert_int_equal(p.first[pe + 1] - p.first[pe], p.after[pe]);
        total += p.after[pe];
        for (uint32_t k = p.first[pe]; k < p.first[pe + 1]; k++) {
            assert_int_equal(seen[p.list[k]], 0);
            seen[p.list[k]] = 1;
            assert_int_equal(o.node[p.list[k]].owner, pe);
        }
    }
    assert_int_equal(total, o.nnodes);
    free(seen);

    bal_dyn d;
    bal_dynamic(p.before, &l, 4, &d);
    assert_int_equal(d.rounds_none, p.sb.max);
    assert_true(d.rounds <= d.rounds_none);
    for (size_t i = 0; i < d.nxfer; i++) {
        assert_true(d.xfer[i].count >= 1 && d.xfer[i].count <= 4);
        assert_true(d.xfer[i].from != d.xfer[i].to);
    }
    bal_dyn_free(&d);

    char path[] = "/tmp/test_balance_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    assert_int_equal(bal_heatmap_png(path, p.after, &l, p.sb.max, 2), 0);
    uint8_t *pix;
    uint32_t w, h;
    assert_int_equal(mp2_png_read_gray8(path, &pix, &w, &h), 0);
    assert_true(w == 128 && h == 128);
    free(pix);
    unlink(path);
    bal_free(&p);
    oct_free(&o);
    vol_free(&v);
}

static void test_stats(void **state)
{
    (void)state;
    uint32_t load[5] = { 0, 10, 20, 30, 40 };
    bal_stats s;
    bal_stats_of(load, 5, &s);
    assert_int_equal(s.max, 40);
    assert_int_equal(s.min, 0);
    assert_true(s.mean == 20);
    uint32_t sum = 0;
    for (int i = 0; i < BAL_HIST; i++) sum += s.hist[i];
    assert_int_equal(sum, 5);
}

/* A single loaded PE on 1K PEs: the nodes spread over the whole grid. */
static void test_point_load(void **state)
{
    (void)state;
    vol_t v;
    lay_t l;
    oct_set o;
    bal_plan p;
    vol_alloc(&v, 32);
    for (uint32_t z = 0; z < 4; z++)
        for (uint32_t y = 0; y < 2; y++)
            for (uint32_t x = 0; x < 4; x++)
                v.v[vol_index(32, x, y, z)] = (uint8_t)(1 + x + 4 * y + 8 * z);
    assert_int_equal(lay_init(&l, 32, 1024), 0);
    oct_build(&v, &l, 0, &o);
    assert_int_equal(o.nnodes, 32);
    bal_static(&o, &l, &p);
    assert_int_equal(p.sb.max, 32);
    assert_true(p.sa.max <= 1);
    bal_free(&p);
    oct_free(&o);
    vol_free(&v);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_box64_static),
        cmocka_unit_test(test_stats),
        cmocka_unit_test(test_point_load),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
