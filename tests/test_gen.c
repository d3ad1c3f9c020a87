/* test_gen.c — trace generation end to end: for a representative set of variants (wz, wt,
 * wzo, wto; thresholds 0 and 10; balancing none, static, dynamic; precompositing on and off;
 * phantoms at 32³ on 1K PEs and 64³ on 4K) the generated program, run on the simulator,
 * gives pwarp's native image within one grey level, every screen sample bit-identical to the
 * native warp's (without precompositing), and no router collisions.  The static balancing
 * preprocess trace leaves exactly the host plan's node lists; octree variants of 256³ on 4K
 * PEs fail at generation for lack of PE memory while the baseline fits.  The compositing
 * stage has the scan's levels and its instruction count per ray segment at 1K and 16K PEs,
 * the same at every threshold. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mp2/balance.h"
#include "mp2/classify.h"
#include "mp2/gen.h"
#include "mp2/layout.h"
#include "mp2/octree.h"
#include "mp2/sim.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "mp2/view.h"
#include "mp2/volume.h"
#include "mp2/warp.h"

static char tmpdir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/mp2gen.XXXXXX");
    return mkdtemp(tmpdir) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

typedef struct gcase {
    const char *volume;
    uint32_t n, pes;
    warp_alg alg;
    int threshold, lb, precomposite;
    int node_loop; /* GEN_LOOP_LIST (the paper's Fig. 6, 0) or GEN_LOOP_LEVEL */
} gcase;

/* Native warp and image as pwarp computes them. */
static void native(const gcase *c, const vol_t *vol, const cls_tf *tf, const view_t *vw,
                   const lay_t *l, warp_screen *s, uint8_t *img)
{
    cls_vol cv;
    oct_set o;
    bal_plan plan;
    warp_comp f;
    int oct = warp_octree(c->alg);
    cls_classify(vol, tf, &cv);
    if (oct) {
        oct_build(vol, l, c->threshold, &o);
        if (c->lb == 1)
            bal_static(&o, l, &plan);
        else
            bal_none(&o, l, &plan);
    }
    warp_screen_build(&cv, vw, l, c->alg, oct ? &o : NULL, oct ? &plan : NULL, s);
    warp_composite(l, s, c->precomposite, img, &f);
    if (oct) {
        bal_free(&plan);
        oct_free(&o);
    }
    cls_free(&cv);
}

static uint32_t meta_u(const mp2_program *p, const char *key)
{
    const char *v = trace_meta(p, key);
    assert_non_null(v);
    return (uint32_t)strtoul(v, NULL, 10);
}

/* Run TRACE on the spec machine; returns the end state in *end (caller frees) and the frame. */
static uint8_t *simulate(const char *path, uint32_t pes, mp2_program *p, mp2_pmem_image *end,
                         uint64_t *collisions)
{
    mp2_machine m;
    mp2_pmem_image img;
    mp2_sim s;
    assert_int_equal(trace_load(p, path), 0);
    assert_int_equal(trace_load_pmem(p, &img), 0);
    assert_int_equal(machine_spec(&m, pes), 0);
    assert_int_equal(sim_init(&s, &m, p, &img, 0), 0);
    assert_int_equal(sim_run(&s), 0);
    uint32_t w = 0, h = 0;
    uint8_t *frame = p->output.present ? sim_frame(&s, &w, &h) : NULL;
    *collisions = s.st.net.router_collisions;
    sim_end_state(&s, end);
    sim_free(&s);
    pmem_free(&img);
    return frame;
}

static uint32_t rd32(const uint8_t *m)
{
    return (uint32_t)m[0] | (uint32_t)m[1] << 8 | (uint32_t)m[2] << 16 | (uint32_t)m[3] << 24;
}

/* How the program reads its voxels (gen_blocks.c, gen_frame.c): the baseline through the
 * router from the owner PEs, with no ghost layer stored (wz one router load per virtual
 * processor, wt its 8 corners), in the body and in the margin loop if there is one; the
 * octree variants from the stored copy with its ghost layer, so without balancing no
 * router load at all.  The baseline without precompositing also runs on the MP-1
 * (tools/paper.sh), whose PEs have 48 registers. */
static void check_structure(const gcase *c, const mp2_program *p, const gen_report *rep)
{
    uint32_t loads = 0, top = 0;
    for (size_t i = 0; i < p->n; i++) {
        const mp2_insn *in = &p->code[i];
        loads += in->op == OP_rldx8 || in->op == OP_rldx32;
        const char *f = mp2_ops[in->op].format;
        for (size_t k = 0; f[k] && k < MP2_MAX_OPERANDS; k++)
            if (f[k] == 'r' && in->a[k] >= top)
                top = in->a[k] + 1u;
    }
    if ((c->alg == WARP_WZ || c->alg == WARP_WT) && !c->precomposite)
        assert_true(top <= 48);
    /* The octree's node loop without dynamic balancing (gen_octree.c, node_loop): the paper's
     * Fig. 6 as written is one while over the list and, inside it, the plural loop over the
     * node's voxels: two global ORs.  Per level: one while per level and ACU voxel loops, so
     * every global OR is a node while's. */
    if (warp_octree(c->alg) && c->lb != 2) {
        uint32_t gors = 0, voxel_gors = 0;
        for (size_t i = 0; i < p->n; i++)
            if (p->code[i].op == OP_gor) {
                gors++;
                voxel_gors += p->comment && p->comment[i] && strstr(p->comment[i], "voxels pi_i");
            }
        if (c->node_loop == GEN_LOOP_LIST) {
            assert_int_equal(gors, 2);
            assert_int_equal(voxel_gors, 1);
        } else {
            assert_true(gors >= 1);
            assert_int_equal(voxel_gors, 0);
        }
    }
    uint32_t copies = 1 + (rep->margin_max > 0);
    if (c->alg == WARP_WZ || c->alg == WARP_WT) {
        assert_int_equal(rep->ghost, 0);
        assert_int_equal(loads, (c->alg == WARP_WT ? 8 : 1) * copies);
    } else {
        assert_true(rep->ghost > 0);
        if (c->lb == 0)
            assert_int_equal(loads, 0);
    }
}

static void run_case(const gcase *c)
{
    vol_t vol;
    view_t vw;
    lay_t l;
    cls_tf tf = cls_tf_default();
    assert_int_equal(vol_load(c->volume, c->n, VOL_FIT_ASPECT, &vol), 0);
    assert_int_equal(lay_init(&l, vol.n, c->pes), 0);
    view_init(&vw, vol.n, 30, 20, 10);
    uint32_t n = vol.n;
    uint8_t *want = mp2_malloc((size_t)n * n);
    warp_screen scr;
    native(c, &vol, &tf, &vw, &l, &scr, want);

    char prefix[400], path[420];
    snprintf(prefix, sizeof prefix, "%s/%s_%u_%u_t%d_lb%d_p%d_l%d", tmpdir, warp_alg_name(c->alg),
             n, c->pes, c->threshold, c->lb, c->precomposite, c->node_loop);
    gen_opts o = {c->alg, c->threshold, c->lb, c->precomposite, 65536, 4, c->node_loop};
    gen_report rep;
    memset(&rep, 0, sizeof rep);
    assert_int_equal(gen_frame(&vol, &tf, &vw, &l, &o, prefix, &rep), 0);
    snprintf(path, sizeof path, "%s.trace", prefix);
    mp2_program p;
    mp2_pmem_image end;
    uint64_t coll = 1;
    uint8_t *got = simulate(path, c->pes, &p, &end, &coll);
    assert_non_null(got);
    check_structure(c, &p, &rep);
    int worst = 0;
    for (size_t i = 0; i < (size_t)n * n; i++) {
        int d = abs((int)got[i] - (int)want[i]);
        if (d > worst)
            worst = d;
    }
    if (worst > 1)
        fprintf(stderr, "%s: max difference %d\n", prefix, worst);
    assert_true(worst <= 1);
    assert_int_equal(coll, 0);

    /* Without precompositing each screen voxel holds the sample itself: bit-identical. */
    if (!c->precomposite) {
        uint32_t sa = meta_u(&p, "screen_alpha_addr"), sc = meta_u(&p, "screen_color_addr");
        uint64_t bad = 0;
        for (uint32_t z = 0; z < n; z++)
            for (uint32_t y = 0; y < n; y++)
                for (uint32_t x = 0; x < n; x++) {
                    int32_t q[3] = {(int32_t)x, (int32_t)y, (int32_t)z};
                    uint32_t pe = lay_pe_of_voxel(&l, q);
                    uint32_t lx = x % l.bs[0], ly = y % l.bs[1], lz = z % l.bs[2];
                    uint32_t off = ((lz * l.bs[1] + ly) * l.bs[0] + lx) * 4;
                    const uint8_t *m = end.data + (size_t)pe * end.bytes;
                    size_t v = vol_index(n, x, y, z);
                    float a, col;
                    uint32_t ua = rd32(m + sa + off), uc = rd32(m + sc + off);
                    memcpy(&a, &ua, 4);
                    memcpy(&col, &uc, 4);
                    if (memcmp(&a, &scr.alpha[v], 4) != 0 || memcmp(&col, &scr.color[v], 4) != 0)
                        bad++;
                }
        if (bad)
            fprintf(stderr, "%s: %llu screen voxels differ\n", prefix, (unsigned long long)bad);
        assert_int_equal(bad, 0);
    }
    free(got);
    pmem_free(&end);
    trace_free(&p);

    /* The balancing preprocess leaves the lists the frame trace starts from, which sorts
     * each PE's list by level (stably: byte 2 of a record). */
    if (warp_octree(c->alg) && c->lb == 1) {
        assert_int_equal(rep.balance_trace, 1);
        mp2_program fp, bp;
        mp2_pmem_image fimg, bend;
        snprintf(path, sizeof path, "%s.trace", prefix);
        assert_int_equal(trace_load(&fp, path), 0);
        assert_int_equal(trace_load_pmem(&fp, &fimg), 0);
        snprintf(path, sizeof path, "%s.balance.trace", prefix);
        uint8_t *map = simulate(path, c->pes, &bp, &bend, &coll);
        assert_non_null(map); /* the load map after balancing, one pixel per PE */
        uint32_t fc = meta_u(&fp, "count_addr"), fn = meta_u(&fp, "nodes_addr");
        uint32_t bc = meta_u(&bp, "count_addr"), bn = meta_u(&bp, "nodes_addr");
        uint32_t bi = meta_u(&bp, "iterations_addr");
        for (uint32_t pe = 0; pe < c->pes; pe++) {
            const uint8_t *fm = fimg.data + (size_t)pe * fimg.bytes;
            const uint8_t *bm = bend.data + (size_t)pe * bend.bytes;
            uint32_t k = rd32(fm + fc);
            assert_int_equal(rd32(bm + bc), k);
            uint8_t *sorted = malloc((size_t)k * 11 + 1);
            assert_non_null(sorted);
            uint32_t at = 0;
            for (uint32_t lv = 0; lv < 16; lv++)
                for (uint32_t i = 0; i < k; i++)
                    if (bm[bn + i * 11 + 2] == lv)
                        memcpy(sorted + 11 * at++, bm + bn + i * 11, 11);
            assert_int_equal(at, k);
            assert_memory_equal(fm + fn, sorted, (size_t)k * 11);
            free(sorted);
            assert_int_equal(map[pe], k > 255 ? 255 : k);
        }
        free(map);
        assert_int_equal(rd32(bend.data + bi + 4), rep.balance_iterations);
        pmem_free(&fimg);
        pmem_free(&bend);
        trace_free(&fp);
        trace_free(&bp);
    }
    warp_screen_free(&scr);
    free(want);
    view_free(&vw);
    vol_free(&vol);
}

static const gcase small[] = {
    {"phantom:head", 32, 1024, WARP_WZ, 0, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WT, 0, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WZO, 0, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WZO, 10, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WTO, 0, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WTO, -1, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WTO, 10, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WZO, 10, 1, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WTO, 10, 1, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WZO, 10, 2, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WTO, 10, 2, 0, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WT, 0, 0, 1, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WZO, 0, 0, 1, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WTO, 10, 1, 1, GEN_LOOP_LIST},
    {"phantom:sphere", 32, 1024, WARP_WTO, 10, 2, 1, GEN_LOOP_LIST},
    {"phantom:head", 32, 1024, WARP_WZO, 10, 0, 0, GEN_LOOP_LEVEL},
    {"phantom:head", 32, 1024, WARP_WTO, 10, 1, 0, GEN_LOOP_LEVEL},
    {"phantom:head", 32, 1024, WARP_WTO, 10, 1, 1, GEN_LOOP_LEVEL},
};

static const gcase medium[] = {
    {"phantom:head", 64, 4096, WARP_WT, 0, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 64, 4096, WARP_WZO, 0, 0, 0, GEN_LOOP_LIST},
    {"phantom:head", 64, 4096, WARP_WTO, 10, 1, 0, GEN_LOOP_LIST},
    {"phantom:head", 64, 4096, WARP_WTO, 10, 2, 0, GEN_LOOP_LIST},
    {"phantom:head", 64, 4096, WARP_WTO, 10, 1, 1, GEN_LOOP_LIST},
    {"phantom:box64", 64, 4096, WARP_WZO, 0, 1, 0, GEN_LOOP_LIST},
    {"phantom:head", 64, 4096, WARP_WTO, 10, 1, 0, GEN_LOOP_LEVEL},
};

static void test_small(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof small / sizeof small[0]; i++)
        run_case(&small[i]);
}

static void test_medium(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof medium / sizeof medium[0]; i++)
        run_case(&medium[i]);
}

/* The paper's Table 3 has no 4K row at 256³: octree variants do not fit 64 KB per PE there
 * (the node list must hold the whole block while the octree is built), the baseline does. */
static void test_memory(void **state)
{
    (void)state;
    vol_t vol;
    view_t vw;
    lay_t l;
    cls_tf tf = cls_tf_default();
    char prefix[400];
    assert_int_equal(vol_load("phantom:sphere", 256, VOL_FIT_ASPECT, &vol), 0);
    assert_int_equal(lay_init(&l, vol.n, 4096), 0);
    view_init(&vw, vol.n, 0, 0, 0);
    gen_opts o = {WARP_WZO, 0, 0, 0, 65536, 4, GEN_LOOP_LIST};
    snprintf(prefix, sizeof prefix, "%s/m256", tmpdir);
    mp2_set_progname("test_gen");
    fprintf(stderr, "(the next line is the expected generation error)\n");
    assert_int_equal(gen_frame(&vol, &tf, &vw, &l, &o, prefix, NULL), -1);
    o.alg = WARP_WZ;
    gen_report rep;
    assert_int_equal(gen_frame(&vol, &tf, &vw, &l, &o, prefix, &rep), 0);
    assert_true(rep.pmem_used <= 65536);
    view_free(&vw);
    vol_free(&vol);
}

/* The compositing stage's structure and cost (gen_stages.c): the segmented scan of `over`
 * runs log2(zx) levels east at distances 1, 2, ... then log2(zy) south, two X-net moves a
 * level; the region executes 2 + 2 L flag instructions once, then per ray segment of the
 * screen block 4 + 6 (bs[2] − 1) for its samples, 7 L for the scan and 5 for the pixel; and
 * it costs the same at every threshold, the octree's as the baseline's. */
static uint64_t composite_plural(const char *volume, uint32_t n, uint32_t pes, warp_alg alg,
                                 int threshold, const lay_t *l)
{
    vol_t vol;
    view_t vw;
    cls_tf tf = cls_tf_default();
    char prefix[400], path[420];
    assert_int_equal(vol_load(volume, n, VOL_FIT_ASPECT, &vol), 0);
    view_init(&vw, vol.n, 30, 20, 10);
    snprintf(prefix, sizeof prefix, "%s/comp_%s_%u_%u_t%d", tmpdir, warp_alg_name(alg), n, pes,
             threshold);
    gen_opts o = {alg, threshold, 0, 0, 65536, 4, GEN_LOOP_LIST};
    assert_int_equal(gen_frame(&vol, &tf, &vw, l, &o, prefix, NULL), 0);
    snprintf(path, sizeof path, "%s.trace", prefix);
    mp2_program p;
    mp2_pmem_image end;
    uint64_t coll = 1;
    uint8_t *frame = simulate(path, pes, &p, &end, &coll);
    assert_non_null(frame);
    /* the X-net moves of the region, in program order */
    uint32_t lzx = 0, lzy = 0;
    while ((1u << lzx) < l->zx) lzx++;
    while ((1u << lzy) < l->zy) lzy++;
    uint32_t L = lzx + lzy, nx = 0;
    int in = 0;
    size_t reg = p.nnames;
    for (size_t pc = 0; pc < p.n; pc++) {
        const mp2_insn *ins = &p.code[pc];
        if (ins->op == OP_region && strcmp(p.names[ins->imm], "composite") == 0) {
            in = 1;
            reg = ins->imm;
        }
        if (ins->op == OP_endregion && in)
            in = 0;
        if (!in || ins->op != OP_xget)
            continue;
        uint32_t k = nx++ / 2;
        assert_true(k < L);
        assert_int_equal(ins->a[2], k < lzx ? DIR_E : DIR_S);
        assert_int_equal(ins->imm, 1u << (k < lzx ? k : k - lzx));
    }
    assert_int_equal(nx, 2 * L);
    assert_true(reg < p.nnames);
    /* the executed plural instructions of the region, from a second run for its stats */
    mp2_machine m;
    mp2_pmem_image img;
    mp2_sim sm;
    assert_int_equal(trace_load_pmem(&p, &img), 0);
    assert_int_equal(machine_spec(&m, pes), 0);
    assert_int_equal(sim_init(&sm, &m, &p, &img, 0), 0);
    assert_int_equal(sim_run(&sm), 0);
    uint64_t got = sm.st.region[reg].excl_plural;
    uint64_t F = (uint64_t)l->bs[0] * l->bs[1];
    assert_int_equal(got, 2 + 2 * L + F * (4 + 6 * (l->bs[2] - 1) + 7 * L + 5));
    sim_free(&sm);
    pmem_free(&img);
    free(frame);
    pmem_free(&end);
    trace_free(&p);
    view_free(&vw);
    vol_free(&vol);
    return got;
}

static void test_composite(void **state)
{
    (void)state;
    lay_t l;
    assert_int_equal(lay_init(&l, 32, 1024), 0); /* tile 4 x 2: 2 + 1 levels */
    assert_int_equal(l.zx * l.zy, l.bn[2]);
    uint64_t wz = composite_plural("phantom:head", 32, 1024, WARP_WZ, 0, &l);
    assert_int_equal(composite_plural("phantom:head", 32, 1024, WARP_WTO, 0, &l), wz);
    assert_int_equal(composite_plural("phantom:head", 32, 1024, WARP_WTO, 50, &l), wz);
    assert_int_equal(lay_init(&l, 64, 16384), 0); /* tile 4 x 4: 2 + 2 levels */
    assert_int_equal(l.zx, 4);
    assert_int_equal(l.zy, 4);
    assert_int_equal(composite_plural("phantom:head", 64, 16384, WARP_WZ, 0, &l),
                     2 + 2 * 4 + 4 * (4 + 6 * 3 + 7 * 4 + 5));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_small),
        cmocka_unit_test(test_medium),
        cmocka_unit_test(test_memory),
        cmocka_unit_test(test_composite),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
