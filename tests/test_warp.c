/* test_warp.c — native rendering: exact against the direct definition at view 0,0,0,
 * within one grey level at other views, every screen voxel produced, octree variants equal to
 * the baseline when nothing condenses, precompositing, and RMS growth with threshold on the
 * MR brain (skipped when `make data` has not been run). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "mp2/util.h"
#include "mp2/warp.h"

/* Render vol through the whole pipeline (layout, permutation, octree, balancing, blocks,
 * tree) into img. */
static void render(const vol_t *vol, const cls_tf *tf, double rx, double ry, double rz,
                   uint32_t pes, warp_alg alg, int threshold, int lb_static, int precomp,
                   uint8_t *img)
{
    cls_vol cv;
    view_t vw;
    lay_t l;
    oct_set o;
    bal_plan plan;
    warp_screen s;
    warp_comp f;
    cls_classify(vol, tf, &cv);
    view_init(&vw, vol->n, rx, ry, rz);
    assert_int_equal(lay_init(&l, vol->n, pes), 0);
    int oct = warp_octree(alg);
    if (oct) {
        oct_build(vol, &l, threshold, &o);
        if (lb_static) bal_static(&o, &l, &plan);
        else bal_none(&o, &l, &plan);
    }
    warp_screen_build(&cv, &vw, &l, alg, oct ? &o : NULL, oct ? &plan : NULL, &s);
    if (!oct) {
        /* the baseline produces every screen voxel but the margin samples of zero opacity */
        uint64_t none = 0;
        for (int32_t z = 0; z < (int32_t)vol->n; z++)
            for (int32_t y = 0; y < (int32_t)vol->n; y++)
                for (int32_t x = 0; x < (int32_t)vol->n; x++) {
                    size_t i = vol_index(vol->n, (uint32_t)x, (uint32_t)y, (uint32_t)z);
                    if (s.src[i] != WARP_NO_SRC) continue;
                    int32_t sp[3] = { x, y, z };
                    float p[3], a, c;
                    warp_point(&vw, sp, p);
                    warp_sample(&cv, warp_trilinear(alg), p, &a, &c);
                    assert_true(a == 0.0f);
                    none++;
                }
        assert_int_equal(s.delivered + none, (uint64_t)vol->n * vol->n * vol->n);
    }
    warp_composite(&l, &s, precomp, img, &f);
    warp_screen_free(&s);
    if (oct) {
        bal_free(&plan);
        oct_free(&o);
    }
    view_free(&vw);
    cls_free(&cv);
}

static int maxdiff(const uint8_t *a, const uint8_t *b, size_t n)
{
    int m = 0;
    for (size_t i = 0; i < n; i++) {
        int d = abs((int)a[i] - (int)b[i]);
        if (d > m) m = d;
    }
    return m;
}

static void test_view0_exact(void **state)
{
    (void)state;
    static const char *specs[] = { "head", "sphere" };
    cls_tf tf = cls_tf_default();
    for (int k = 0; k < 2; k++) {
        vol_t v;
        assert_int_equal(vol_phantom(specs[k], 64, &v), 0);
        cls_vol cv;
        cls_classify(&v, &tf, &cv);
        view_t vw;
        view_init(&vw, 64, 0, 0, 0);
        uint8_t a[64 * 64], b[64 * 64];
        for (int tri = 0; tri < 2; tri++)
            for (uint32_t pes = 1024; pes <= 16384; pes *= 4) {
                warp_direct(&cv, &vw, tri, a);
                render(&v, &tf, 0, 0, 0, pes, tri ? WARP_WT : WARP_WZ, 0, 0, 0, b);
                assert_memory_equal(a, b, sizeof a);
            }
        size_t nonzero = 0;
        for (size_t i = 0; i < sizeof a; i++) nonzero += a[i] != 0;
        assert_true(nonzero > 1000); /* the comparison is not between empty images */
        view_free(&vw);
        cls_free(&cv);
        vol_free(&v);
    }
}

static void test_views_within_one(void **state)
{
    (void)state;
    static const double ang[][3] = { { 30, 20, 10 }, { -45, 60, 135 }, { 90, 0, 0 },
                                     { 13, -170, 77 } };
    cls_tf tf = cls_tf_default();
    vol_t v;
    assert_int_equal(vol_phantom("head", 32, &v), 0);
    cls_vol cv;
    cls_classify(&v, &tf, &cv);
    for (size_t k = 0; k < sizeof ang / sizeof ang[0]; k++)
        for (int tri = 0; tri < 2; tri++) {
            view_t vw;
            uint8_t a[32 * 32], b[32 * 32];
            view_init(&vw, 32, ang[k][0], ang[k][1], ang[k][2]);
            warp_direct(&cv, &vw, tri, a);
            render(&v, &tf, ang[k][0], ang[k][1], ang[k][2], 1024, tri ? WARP_WT : WARP_WZ, 0,
                   0, k % 2, b);
            assert_true(maxdiff(a, b, sizeof a) <= 1);
            view_free(&vw);
        }
    cls_free(&cv);
    vol_free(&v);
}

/* Every voxel non-zero, no two octant siblings equal: nothing is empty or condensable, so
 * each octree node is one voxel interpolated at its own reconstruction point. */
static void test_octree_threshold0_is_baseline(void **state)
{
    (void)state;
    vol_t v;
    vol_alloc(&v, 32);
    for (uint32_t z = 0; z < 32; z++)
        for (uint32_t y = 0; y < 32; y++)
            for (uint32_t x = 0; x < 32; x++) {
                uint32_t h = (x * 73856093u ^ y * 19349663u ^ z * 83492791u) % 30;
                v.v[vol_index(32, x, y, z)] =
                    (uint8_t)(1 + ((x & 1) | (y & 1) << 1 | (z & 1) << 2) + 8 * h);
            }
    cls_tf tf = cls_tf_default();
    lay_t l;
    oct_set o;
    assert_int_equal(lay_init(&l, 32, 1024), 0);
    oct_build(&v, &l, 0, &o);
    assert_int_equal(o.nnodes, 32 * 32 * 32); /* no condensation */
    oct_free(&o);
    static const double ang[][3] = { { 0, 0, 0 }, { 25, -35, 50 } };
    for (int k = 0; k < 2; k++)
        for (int tri = 0; tri < 2; tri++) {
            uint8_t a[32 * 32], b[32 * 32];
            render(&v, &tf, ang[k][0], ang[k][1], ang[k][2], 1024, tri ? WARP_WT : WARP_WZ, 0,
                   0, 0, a);
            render(&v, &tf, ang[k][0], ang[k][1], ang[k][2], 1024, tri ? WARP_WTO : WARP_WZO, 0,
                   1, 0, b);
            assert_memory_equal(a, b, sizeof a);
        }
    vol_free(&v);
}

/* Balancing changes who computes a node, never the image. */
static void test_balancing_keeps_image(void **state)
{
    (void)state;
    vol_t v;
    assert_int_equal(vol_phantom("head", 32, &v), 0);
    cls_tf tf = cls_tf_default();
    uint8_t a[32 * 32], b[32 * 32];
    render(&v, &tf, 20, 30, 40, 1024, WARP_WTO, 10, 0, 0, a);
    render(&v, &tf, 20, 30, 40, 1024, WARP_WTO, 10, 1, 0, b);
    assert_memory_equal(a, b, sizeof a);
    render(&v, &tf, 20, 30, 40, 1024, WARP_WTO, 10, 1, 1, b);
    assert_true(maxdiff(a, b, sizeof a) <= 1);
    vol_free(&v);
}

static void test_composite_counts(void **state)
{
    (void)state;
    vol_t v;
    assert_int_equal(vol_phantom("sphere", 32, &v), 0);
    for (size_t i = 0; i < (size_t)32 * 32; i++) v.v[i] = 200; /* slice z = 0: the faces */
    cls_tf tf = cls_tf_default();
    cls_vol cv;
    view_t vw;
    lay_t l;
    warp_screen s;
    warp_comp f0, f1;
    uint8_t a[32 * 32], b[32 * 32];
    cls_classify(&v, &tf, &cv);
    view_init(&vw, 32, 10, 20, 30);
    assert_int_equal(lay_init(&l, 32, 4096), 0);
    warp_screen_build(&cv, &vw, &l, WARP_WT, NULL, NULL, &s);
    /* margin processors run where they read the opaque slice, not elsewhere */
    assert_true(s.margin > 0);
    assert_true(s.delivered < 32 * 32 * 32);
    warp_composite(&l, &s, 0, a, &f0);
    warp_composite(&l, &s, 1, b, &f1);
    assert_int_equal(f0.messages, s.delivered);
    assert_true(f1.messages < f0.messages);
    assert_int_equal(f0.tree_steps, 32 * 32 * (l.bn[2] - 1));
    assert_true(maxdiff(a, b, sizeof a) <= 1);
    warp_screen_free(&s);
    view_free(&vw);
    cls_free(&cv);
    vol_free(&v);
}

static void test_rms(void **state)
{
    (void)state;
    uint8_t a[4] = { 0, 0, 0, 0 }, b[4] = { 2, 2, 2, 2 };
    assert_true(warp_rms(a, a, 4) == 0);
    assert_true(warp_rms(a, b, 4) == 2);
    assert_int_equal(warp_pixel(0.5 / 255), 1);
    assert_int_equal(warp_pixel(1.5), 255);
    assert_int_equal(warp_pixel(-1), 0);
}

/* The paper's Table 2: RMS error of WtO against Wt grows with threshold. */
static void test_mrbrain_rms_grows(void **state)
{
    (void)state;
    const char *dir = getenv("MP2_DATA");
    char path[512];
    snprintf(path, sizeof path, "%s/brain.256x256x109", dir && *dir ? dir : "data");
    struct stat st;
    if (stat(path, &st) != 0) skip();
    vol_t v;
    assert_int_equal(vol_load("mrbrain", 64, VOL_FIT_STRETCH, &v), 0);
    cls_tf tf = cls_tf_default();
    uint8_t base[64 * 64], img[64 * 64];
    render(&v, &tf, 30, 20, 0, 4096, WARP_WT, 0, 0, 0, base);
    static const int th[] = { 0, 5, 50 };
    double last = -1;
    for (int k = 0; k < 3; k++) {
        render(&v, &tf, 30, 20, 0, 4096, WARP_WTO, th[k], 0, 0, img);
        double r = warp_rms(base, img, sizeof img);
        assert_true(r > last);
        last = r;
    }
    vol_free(&v);
}

/* warp_frame, the one-pass renderer pwarp runs, equals the reference path (warp_screen_build,
 * warp_composite, view_measure) in every number: image, counts, per-PE sent, compositing facts
 * and the view facts, for every variant, with and without the N³ arrays (tables only). */
static void test_frame_equals_reference(void **state)
{
    (void)state;
    vol_t vol;
    assert_int_equal(vol_phantom("head", 32, &vol), 0);
    for (size_t i = 0; i < (size_t)32 * 32 * 32; i += 7) vol.v[i] = (uint8_t)(i * 13 % 256);
    /* the default transfer function, and a nearly opaque one with shading, whose rays the
     * one-pass renderer stops sampling early (the pixels must not change) */
    cls_tf tfs[2] = { cls_tf_default(), { 5, 40, 0.95, 1 } };
    static const double views[][3] = { { 30, 20, 10 }, { 0, 0, 0 }, { 90, 180, -45 },
                                       { -20, 45, 5 } };
    for (int ti = 0; ti < 2; ti++)
    for (int vi = 0; vi < 4; vi++)
        for (int alg = 0; alg < 4; alg++)
            for (int lb = 0; lb < 2; lb++)
                for (int pc = 0; pc < 2; pc++)
                    for (int tables = 0; tables < 2; tables++) {
                        if (!warp_octree((warp_alg)alg) && lb) continue;
                        cls_vol cv;
                        view_t vw;
                        lay_t l;
                        oct_set o;
                        bal_plan plan;
                        const cls_tf *tf = &tfs[ti];
                        if (ti && tables) continue; /* shading needs the N³ arrays */
                        cls_classify(&vol, tf, &cv);
                        view_init(&vw, 32, views[vi][0], views[vi][1], views[vi][2]);
                        assert_int_equal(lay_init(&l, 32, 1024), 0);
                        int oct = warp_octree((warp_alg)alg);
                        if (oct) {
                            oct_build(&vol, &l, 10, &o);
                            if (lb) bal_static(&o, &l, &plan);
                            else bal_none(&o, &l, &plan);
                        }
                        warp_screen rs, fs;
                        warp_comp rc, fc;
                        view_facts rf, ff;
                        uint8_t ri[32 * 32], fi[32 * 32];
                        warp_screen_build(&cv, &vw, &l, (warp_alg)alg, oct ? &o : NULL,
                                          oct ? &plan : NULL, &rs);
                        warp_composite(&l, &rs, pc, ri, &rc);
                        view_measure(&vw, &rf);
                        cls_vol tv = cv;
                        if (tables) { /* the tables and the voxels only */
                            tv.alpha = tv.color = NULL;
                            tv.v = vol.v;
                        }
                        /* warp_frame, or with the occupancy built beforehand */
                        uint64_t *occ = (vi & 1) ? warp_occupancy(&tv) : NULL;
                        warp_frame_occ(&tv, &vw, &l, (warp_alg)alg, oct ? &o : NULL,
                                       oct ? &plan : NULL, pc, occ, fi, &fs, &fc, &ff);
                        free(occ);
                        assert_memory_equal(ri, fi, sizeof ri);
                        assert_int_equal(rs.samples, fs.samples);
                        assert_int_equal(rs.delivered, fs.delivered);
                        assert_int_equal(rs.margin, fs.margin);
                        assert_memory_equal(rs.sent, fs.sent, 1024 * sizeof(uint32_t));
                        assert_int_equal(rc.messages, fc.messages);
                        assert_int_equal(rc.tree_steps, fc.tree_steps);
                        assert_true(memcmp(&rf, &ff, sizeof rf) == 0);
                        warp_screen_free(&rs);
                        warp_screen_free(&fs);
                        if (oct) {
                            bal_free(&plan);
                            oct_free(&o);
                        }
                        view_free(&vw);
                        cls_free(&cv);
                    }
    vol_free(&vol);
}

/* Machines beyond the MP-2: 256x256 and 1024x1024 PEs (PE numbers of 16 and 20 bits),
 * warp_frame equals the reference path in every number, per-PE sent included. */
static void test_frame_equals_reference_big(void **state)
{
    (void)state;
    vol_t vol;
    assert_int_equal(vol_phantom("head", 128, &vol), 0);
    cls_tf tf = cls_tf_default();
    static const uint32_t pes[2] = { 65536, 1u << 20 };
    static const double views[][3] = { { 30, 20, 10 }, { -20, 75, 40 } };
    for (int pi = 0; pi < 2; pi++)
        for (int alg = 0; alg < 4; alg++) {
            int vi = (alg + pi) % 2;
            cls_vol cv;
            view_t vw;
            lay_t l;
            oct_set o;
            bal_plan plan;
            int oct = warp_octree((warp_alg)alg), pc = alg / 2 == pi;
            cls_classify(&vol, &tf, &cv);
            view_init(&vw, 128, views[vi][0], views[vi][1], views[vi][2]);
            assert_int_equal(lay_init(&l, 128, pes[pi]), 0);
            if (oct) {
                oct_build(&vol, &l, 10, &o);
                bal_none(&o, &l, &plan);
            }
            warp_screen rs, fs;
            warp_comp rc, fc;
            view_facts rf, ff;
            uint8_t *ri = mp2_malloc(128 * 128), *fi = mp2_malloc(128 * 128);
            warp_screen_build(&cv, &vw, &l, (warp_alg)alg, oct ? &o : NULL,
                              oct ? &plan : NULL, &rs);
            warp_composite(&l, &rs, pc, ri, &rc);
            view_measure(&vw, &rf);
            warp_frame(&cv, &vw, &l, (warp_alg)alg, oct ? &o : NULL, oct ? &plan : NULL, pc,
                       fi, &fs, &fc, &ff);
            assert_memory_equal(ri, fi, 128 * 128);
            assert_int_equal(rs.samples, fs.samples);
            assert_int_equal(rs.delivered, fs.delivered);
            assert_int_equal(rs.margin, fs.margin);
            assert_memory_equal(rs.sent, fs.sent, pes[pi] * sizeof(uint32_t));
            uint64_t high = 0; /* the upper half of the PEs send (their top id bit set) */
            for (uint32_t p = pes[pi] / 2; p < pes[pi]; p++) high += fs.sent[p];
            assert_true(high > 0);
            assert_int_equal(rc.messages, fc.messages);
            assert_int_equal(rc.tree_steps, fc.tree_steps);
            assert_true(memcmp(&rf, &ff, sizeof rf) == 0);
            free(ri);
            free(fi);
            warp_screen_free(&rs);
            warp_screen_free(&fs);
            if (oct) {
                bal_free(&plan);
                oct_free(&o);
            }
            view_free(&vw);
            cls_free(&cv);
        }
    vol_free(&vol);
}

int main(void)
{
    static char errs[512];
    mp2_capture_errors(errs, sizeof errs);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_view0_exact),
        cmocka_unit_test(test_views_within_one),
        cmocka_unit_test(test_octree_threshold0_is_baseline),
        cmocka_unit_test(test_balancing_keeps_image),
        cmocka_unit_test(test_composite_counts),
        cmocka_unit_test(test_rms),
        cmocka_unit_test(test_mrbrain_rms_grows),
        cmocka_unit_test(test_frame_equals_reference),
        cmocka_unit_test(test_frame_equals_reference_big),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
