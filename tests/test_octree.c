/* test_octree.c — per-PE linear octrees: Morton codes, threshold, condensation, level sort,
 * coverage, and the PMEM model (octrees of 256³ do not fit a 4K-PE MP-2, the baseline does). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/octree.h"
#include "mp2/util.h"

static void test_morton(void **state)
{
    (void)state;
    static const uint32_t c[][4] = { { 0, 0, 0, 0 }, { 1, 0, 0, 1 }, { 0, 1, 0, 2 },
                                     { 0, 0, 1, 4 }, { 3, 3, 3, 63 }, { 2, 0, 0, 8 } };
    for (size_t i = 0; i < sizeof c / sizeof c[0]; i++) {
        assert_int_equal(oct_morton(c[i][0], c[i][1], c[i][2]), c[i][3]);
        uint32_t x, y, z;
        oct_unmorton(c[i][3], &x, &y, &z);
        assert_true(x == c[i][0] && y == c[i][1] && z == c[i][2]);
    }
    uint32_t x, y, z;
    oct_unmorton(oct_morton(511, 300, 17), &x, &y, &z);
    assert_true(x == 511 && y == 300 && z == 17);
}

/* Every non-empty voxel is covered by exactly one node of its own value; no empty voxel is. */
static void check_cover(const vol_t *v, const lay_t *l, const oct_set *o, int threshold)
{
    size_t count = (size_t)v->n * v->n * v->n;
    uint8_t *seen = mp2_calloc(count, 1);
    for (size_t i = 0; i < o->nnodes; i++) {
        int32_t q[3];
        oct_origin(l, &o->node[i], q);
        int32_t e = 1 << o->node[i].level;
        for (int32_t dz = 0; dz < e; dz++)
            for (int32_t dy = 0; dy < e; dy++)
                for (int32_t dx = 0; dx < e; dx++) {
                    size_t k = vol_index(v->n, (uint32_t)(q[0] + dx), (uint32_t)(q[1] + dy),
                                         (uint32_t)(q[2] + dz));
                    assert_int_equal(seen[k], 0);
                    seen[k] = 1;
                    assert_int_equal(v->v[k], o->node[i].value);
                }
    }
    for (size_t k = 0; k < count; k++)
        assert_int_equal(seen[k], v->v[k] > threshold);
    free(seen);
}

static void test_box_condenses(void **state)
{
    (void)state;
    vol_t v;
    lay_t l;
    oct_set o;
    assert_int_equal(vol_phantom("box64", 64, &v), 0);
    assert_int_equal(lay_init(&l, 64, 4096), 0); /* 4×4×4 blocks: levels 0..2 */
    oct_build(&v, &l, 0, &o);
    assert_int_equal(o.max_level, 2);
    check_cover(&v, &l, &o, 0);
    assert_int_equal(o.voxels, 44u * 36u * 28u);
    assert_true(o.per_level[2] > 0 && o.per_level[1] > 0);
    /* the box interior condenses: far fewer nodes than voxels */
    assert_true(o.nnodes * 10 < o.voxels);
    /* each PE's list is sorted by level */
    for (uint32_t pe = 0; pe < l.pes; pe++)
        for (size_t i = o.first[pe] + 1; i < o.first[pe + 1]; i++) {
            assert_true(o.node[i - 1].level <= o.node[i].level);
            assert_int_equal(o.node[i].home, pe);
        }
    oct_free(&o);
    /* above the box's value everything is empty */
    oct_build(&v, &l, 200, &o);
    assert_int_equal(o.nnodes, 0);
    oct_free(&o);
    vol_free(&v);
}

static void test_threshold(void **state)
{
    (void)state;
    vol_t v;
    lay_t l;
    oct_set o;
    assert_int_equal(vol_phantom("head", 32, &v), 0);
    assert_int_equal(lay_init(&l, 32, 1024), 0);
    uint64_t last = UINT64_MAX;
    static const int th[] = { -1, 0, 1, 50, 200 };
    for (int k = 0; k < 5; k++) {
        oct_build(&v, &l, th[k], &o);
        check_cover(&v, &l, &o, th[k]);
        assert_true(o.voxels <= last);
        last = o.voxels;
        oct_free(&o);
    }
    vol_free(&v);
}

static void test_pmem_model(void **state)
{
    (void)state;
    lay_t l;
    oct_pmem m;
    assert_int_equal(lay_init(&l, 256, 4096), 0);
    oct_pmem_model(&l, 3, &m);
    assert_true(m.base <= OCT_PMEM_BYTES);   /* Wz, Wt at 256³ run on 4K PEs */
    assert_true(m.build > OCT_PMEM_BYTES);   /* WzO, WtO do not (the paper's Table 3) */
    assert_int_equal(lay_init(&l, 256, 16384), 0);
    oct_pmem_model(&l, 3, &m);
    assert_true(m.build <= OCT_PMEM_BYTES);  /* they do on 16K PEs */
    assert_int_equal(lay_init(&l, 128, 4096), 0);
    oct_pmem_model(&l, 3, &m);
    assert_true(m.build <= OCT_PMEM_BYTES);  /* and 128³ on 4K */
}

static void test_layout(void **state)
{
    (void)state;
    static const uint32_t pes[] = { 1024, 4096, 16384 };
    for (int k = 0; k < 3; k++) {
        lay_t l;
        assert_int_equal(lay_init(&l, 128, pes[k]), 0);
        assert_int_equal(l.bn[0] * l.bn[1] * l.bn[2], pes[k]);
        assert_int_equal(l.gx * l.gy, pes[k]);
        uint8_t *used = mp2_calloc(pes[k], 1);
        for (uint32_t pe = 0; pe < pes[k]; pe++) {
            uint32_t b[3];
            lay_block_of_pe(&l, pe, b);
            assert_int_equal(lay_pe_of_block(&l, b[0], b[1], b[2]), pe);
            used[pe]++;
            /* compositing partners share a PE row or column */
            if (b[2] % 2 == 0) {
                uint32_t q = lay_pe_of_block(&l, b[0], b[1], b[2] + 1), px, py, qx, qy;
                lay_pe_xy(&l, pe, &px, &py);
                lay_pe_xy(&l, q, &qx, &qy);
                assert_true(px == qx || py == qy);
            }
        }
        free(used);
        int32_t out[3] = { -5, 200, 64 };
        assert_true(lay_pe_of_voxel(&l, out) < pes[k]);
    }
    static char errs[256];
    mp2_capture_errors(errs, sizeof errs);
    lay_t l;
    assert_int_equal(lay_init(&l, 128, 2048), -1);
    assert_int_equal(lay_init(&l, 16, 16384), -1);
    assert_non_null(strstr(errs, "too small"));
    mp2_capture_errors(NULL, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_morton),
        cmocka_unit_test(test_box_condenses),
        cmocka_unit_test(test_threshold),
        cmocka_unit_test(test_pmem_model),
        cmocka_unit_test(test_layout),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
