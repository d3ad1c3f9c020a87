/* test_view.c — the permutation M: one-to-one and covering over many random views, exact at
 * quarter turns, and the ghost width it reports. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/util.h"
#include "mp2/view.h"

/* Deterministic generator for the random views. */
static uint64_t rng = 0x9e3779b97f4a7c15ull;
static double urand(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (double)(rng >> 11) / 9007199254740992.0;
}

/* For one view: every object voxel's partner is distinct (one-to-one), every screen voxel
 * has exactly one processor (M⁻¹ inverts M), and processors lie within the reported ghost
 * distance of their reconstruction points. */
static void check_view(uint32_t n, double rx, double ry, double rz, uint8_t *hit, int measure)
{
    view_t vw;
    view_facts f;
    view_init(&vw, n, rx, ry, rz);
    size_t count = (size_t)n * n * n;
    memset(hit, 0, count);
    uint64_t inside = 0, bad = 0; /* per-voxel checks are counted, asserted once */
    for (int32_t z = 0; z < (int32_t)n; z++)
        for (int32_t y = 0; y < (int32_t)n; y++)
            for (int32_t x = 0; x < (int32_t)n; x++) {
                int32_t q[3] = { x, y, z }, s[3];
                view_m(&vw, q, s);
                if (!view_inside(n, s)) continue;
                size_t i = ((size_t)s[2] * n + (size_t)s[1]) * n + (size_t)s[0];
                bad += hit[i] != 0; /* no two object voxels may share a partner */
                hit[i] = 1;
                inside++;
            }
    uint64_t margin = 0;
    double ghost_inf = 0;
    for (int32_t z = 0; z < (int32_t)n; z++)
        for (int32_t y = 0; y < (int32_t)n; y++)
            for (int32_t x = 0; x < (int32_t)n; x++) {
                int32_t s[3] = { x, y, z }, q[3], again[3];
                double p[3];
                view_minv(&vw, s, q);
                view_m(&vw, q, again);
                bad += memcmp(s, again, sizeof s) != 0;
                size_t i = ((size_t)z * n + (size_t)y) * n + (size_t)x;
                /* not reached from the cube: the processor is a margin processor outside it */
                bad += (hit[i] != 0) != view_inside(n, q);
                if (!hit[i]) margin++;
                view_tinv(&vw, s, p);
                for (int a = 0; a < 3; a++)
                    if (fabs(p[a] - q[a]) > ghost_inf) ghost_inf = fabs(p[a] - q[a]);
            }
    assert_int_equal(bad, 0);
    assert_true(ghost_inf <= 4.0); /* M stays close to T: the ghost layer is small */
    assert_int_equal(inside + margin, count);
    if (measure) {
        view_measure(&vw, &f);
        assert_int_equal(margin, f.margin);
        assert_int_equal(f.sent_outside, count - inside);
        assert_true(fabs(f.ghost_inf - ghost_inf) < 1e-12);
        assert_true(f.ghost_width >= (uint32_t)ceil(ghost_inf));
    }
    view_free(&vw);
}

static void random_views(uint32_t n)
{
    uint8_t *hit = malloc((size_t)n * n * n);
    for (int v = 0; v < 1000; v++)
        check_view(n, 360 * urand() - 180, 360 * urand() - 180, 360 * urand() - 180, hit,
                   v % 10 == 0);
    free(hit);
}

static void test_random_views_16(void **state) { (void)state; random_views(16); }
static void test_random_views_32(void **state) { (void)state; random_views(32); }

/* Quarter turns and the identity are exact: M = T, ghost 0, no margin. */
static void test_exact_quarters(void **state)
{
    (void)state;
    static const double ang[][3] = { { 0, 0, 0 }, { 90, 0, 0 }, { 0, -90, 0 }, { 0, 0, 180 },
                                     { 90, 270, -90 } };
    for (size_t k = 0; k < sizeof ang / sizeof ang[0]; k++) {
        view_t vw;
        view_facts f;
        view_init(&vw, 16, ang[k][0], ang[k][1], ang[k][2]);
        view_measure(&vw, &f);
        assert_true(f.ghost < 1e-9);
        assert_int_equal(f.margin, 0);
        assert_int_equal(f.ghost_width, 0);
        view_free(&vw);
    }
}

/* T matches the contract's R = Rz·Ry·Rx: a 90° turn about z takes +x to +y. */
static void test_rotation_convention(void **state)
{
    (void)state;
    view_t vw;
    view_init(&vw, 16, 0, 0, 90);
    int32_t q[3] = { 15, 7, 3 }, s[3];
    view_m(&vw, q, s);
    /* relative (7.5, -0.5) → (0.5, 7.5): x = 8, y = 15 */
    assert_int_equal(s[0], 8);
    assert_int_equal(s[1], 15);
    assert_int_equal(s[2], 3);
    double p[3];
    view_tinv(&vw, s, p);
    assert_true(fabs(p[0] - 15) < 1e-12 && fabs(p[1] - 7) < 1e-12 && fabs(p[2] - 3) < 1e-12);
    view_free(&vw);
}

static void test_parse(void **state)
{
    (void)state;
    double a[3];
    assert_int_equal(view_parse("30,20,-5.5", a), 0);
    assert_true(a[0] == 30 && a[1] == 20 && a[2] == -5.5);
    assert_int_equal(view_parse("30,20", a), -1);
    assert_int_equal(view_parse("30,20,x", a), -1);
    assert_int_equal(view_parse("1,2,3,4", a), -1);
}

int main(void)
{
    static char errs[512];
    mp2_capture_errors(errs, sizeof errs);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_random_views_16),
        cmocka_unit_test(test_random_views_32),
        cmocka_unit_test(test_exact_quarters),
        cmocka_unit_test(test_rotation_convention),
        cmocka_unit_test(test_parse),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
