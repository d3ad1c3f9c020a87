/* main.c — bin/pwarp: the permutation-warping volume renderer, run natively.
 * Loads and classifies a volume, builds the view transform and permutation, the slice-and-dice
 * layout, per-PE octrees and a load-balancing plan, renders the image and writes it with a JSON
 * of the per-PE facts the paper reports; then (without --native) writes the frame's SIMD
 * program and PE memory for bin/mp2sim, and with --lb static also the balancing preprocess as
 * its own trace (PREFIX.balance.trace). */
#include "mp2/balance.h"
#include "mp2/classify.h"
#include "mp2/layout.h"
#include "mp2/octree.h"
#include "mp2/util.h"
#include "mp2/view.h"
#include "mp2/volume.h"
#include "mp2/warp.h"
#include "mp2/gen.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static const char usage[] =
    "usage: pwarp [options] -o PREFIX          render natively and write the frame's trace\n"
    "       pwarp --native [options] [-o PREFIX] native image and JSON only\n"
    "  --volume SPEC     phantom:head|sphere|box64, mrbrain, engine, brainsmall (`make data`),\n"
    "                    raw:PATH:NXxNYxNZ[:u8|u16le|u16be][:SXxSYxSZ], den:PATH,\n"
    "                    nifti:PATH (default phantom:head)\n"
    "  --size N          cube edge, a power of two 16..512 (default: the volume's own)\n"
    "  --fit F           how the volume becomes the cube: stretch (each axis to N, as the\n"
    "                    paper), aspect (physical proportions from the spacing, longest side\n"
    "                    N, centred in zeros) or pad (centred in its power-of-two cube, then\n"
    "                    scaled to N); default aspect\n"
    "  --alg A           wz (zero-order), wt (trilinear), wzo, wto (octree variants); default wt\n"
    "  --threshold T     octree variants: voxels <= T are empty (default 0; -1: none)\n"
    "  --lb L            none|static|dynamic load balancing of octree nodes (default none)\n"
    "  --take N          dynamic balancing: nodes an idle PE takes (default 4)\n"
    "  --node-loop K     octree without dynamic balancing: list (the paper's Fig. 6, one\n"
    "                    loop over the list, a plural voxel loop per node; the default) or\n"
    "                    level (one loop per level, the voxels of a node by ACU loops)\n"
    "  --precomposite    composite each source PE's run of a ray segment before sending\n"
    "  --pes P           1024, 4096, 16384, 65536, 262144 or 1048576: a square grid of\n"
    "                    PEs, 32x32 to 1024x1024 (default 16384; above 16K, machines larger\n"
    "                    than any MP-2: sim/configs/mp2-64k.cfg, mp2-1m.cfg, tech-1m.cfg)\n"
    "  --view rx,ry,rz   degrees, R = Rz*Ry*Rx (default 0,0,0)\n"
    "  --tf t0,t1,amax   transfer function (default 20,100,0.3)\n"
    "  --shade           diffuse shading in the preprocessing stage (default off)\n"
    "  --native          render natively only: no trace\n"
    "  --progress        each stage on stderr as it starts, with the host time so far\n"
    "                    (the default on a terminal for volumes of 128^3 and more)\n"
    "  --pmem B          PE memory of the target machine for the trace (default 65536)\n"
    "  -o PREFIX         write PREFIX.native.png, PREFIX.json (and, with --lb static,\n"
    "                    PREFIX.lb_before.png and PREFIX.lb_after.png); without --native\n"
    "                    also PREFIX.trace and PREFIX.pmem for bin/mp2sim (octree variants\n"
    "                    with --lb static: PREFIX.balance.trace and .pmem, the preprocess)\n"
    "  -h, --help        this text\n"
    "Output paths are checked first (exit 2); the files appear together at the end of a run\n"
    "that succeeded, replacing every file of an older run with the same PREFIX.\n";

typedef struct opts {
    const char *volume, *prefix;
    uint32_t size, pes, take, pmem;
    vol_fit fit;
    warp_alg alg;
    int threshold, lb, precomposite, native, progress, node_loop;
    double view[3];
    cls_tf tf;
} opts;

enum { LB_NONE, LB_STATIC, LB_DYNAMIC };
static const char *lb_names[] = { "none", "static", "dynamic" };
static const char *loop_names[] = { "list", "level" }; /* GEN_LOOP_LIST, GEN_LOOP_LEVEL */

static double now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

/* Stages on stderr (--progress, or a terminal and a large volume). */
static int stage_on;
static double stage_t0;

static void stage(const char *what)
{
    if (stage_on)
        fprintf(stderr, "pwarp: %6.1f s  %s\n", (now_ms() - stage_t0) / 1e3, what);
}

static double cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec / 1e6;
}

static int parse_long(const char *opt, const char *s, long lo, long hi, long *out)
{
    int64_t v;
    if (mp2_parse_i64(s, lo, hi, &v) != 0)
        return mp2_error("%s %s: expected an integer %ld..%ld", opt, s, lo, hi);
    *out = (long)v;
    return 0;
}

static int parse_args(int argc, char **argv, opts *o)
{
    memset(o, 0, sizeof *o);
    o->volume = "phantom:head";
    o->pes = 16384;
    o->take = 4;
    o->alg = WARP_WT;
    o->fit = VOL_FIT_ASPECT;
    o->tf = cls_tf_default();
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        long x;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            fputs(usage, stdout);
            exit(mp2_stdout_check() == 0 ? 0 : MP2_EXIT_INTERNAL);
        } else if (!strcmp(a, "--native")) {
            o->native = 1;
            continue;
        } else if (!strcmp(a, "--precomposite")) {
            o->precomposite = 1;
            continue;
        } else if (!strcmp(a, "--progress")) {
            o->progress = 1;
            continue;
        } else if (!strcmp(a, "--shade")) {
            o->tf.shade = 1;
            continue;
        }
        if (!v)
            return mp2_error("%s: unknown option or missing value (see --help)", a);
        i++;
        if (!strcmp(a, "--volume")) o->volume = v;
        else if (!strcmp(a, "-o")) o->prefix = v;
        else if (!strcmp(a, "--size")) {
            if (parse_long(a, v, VOL_MIN_N, VOL_MAX_N, &x)) return -1;
            if (!vol_valid_n((uint32_t)x))
                return mp2_error("--size %s: must be a power of two from 16 to 512", v);
            o->size = (uint32_t)x;
        } else if (!strcmp(a, "--fit")) {
            if (vol_fit_parse(v, &o->fit)) return -1;
        } else if (!strcmp(a, "--pes")) {
            if (parse_long(a, v, 1, 1 << 20, &x)) return -1;
            o->pes = (uint32_t)x;
        } else if (!strcmp(a, "--take")) {
            if (parse_long(a, v, 1, 1 << 20, &x)) return -1;
            o->take = (uint32_t)x;
        } else if (!strcmp(a, "--threshold")) {
            if (parse_long(a, v, -1, 255, &x)) return -1;
            o->threshold = (int)x;
        } else if (!strcmp(a, "--alg")) {
            if (warp_alg_parse(v, &o->alg)) return -1;
        } else if (!strcmp(a, "--lb")) {
            int k = -1;
            for (int j = 0; j < 3; j++) if (!strcmp(v, lb_names[j])) k = j;
            if (k < 0) return mp2_error("--lb %s: expected none, static or dynamic", v);
            o->lb = k;
        } else if (!strcmp(a, "--node-loop")) {
            int k = -1;
            for (int j = 0; j < 2; j++) if (!strcmp(v, loop_names[j])) k = j;
            if (k < 0) return mp2_error("--node-loop %s: expected list or level", v);
            o->node_loop = k;
        } else if (!strcmp(a, "--view")) {
            if (view_parse(v, o->view)) return -1;
        } else if (!strcmp(a, "--pmem")) {
            long bytes;
            if (parse_long(a, v, 1024, 1 << 20, &bytes)) return -1;
            o->pmem = (uint32_t)bytes;
        } else if (!strcmp(a, "--tf")) {
            if (cls_tf_parse(v, &o->tf)) return -1;
        } else {
            return mp2_error("%s: unknown option (see --help)", a);
        }
    }
    if (!o->native && !o->prefix)
        return mp2_error("trace generation needs -o PREFIX (or --native for the image only)");
    return 0;
}

static void json_stats(FILE *fp, const char *name, const bal_stats *s)
{
    fprintf(fp, "    \"%s\": {\"max\": %u, \"min\": %u, \"mean\": %.4f, \"hist_width\": %u, "
            "\"hist\": [", name, s->max, s->min, s->mean, s->hist_width);
    for (int i = 0; i < BAL_HIST; i++) fprintf(fp, "%s%u", i ? ", " : "", s->hist[i]);
    fprintf(fp, "]}");
}

static void json_array(FILE *fp, const char *name, const uint32_t *v, uint32_t count)
{
    fprintf(fp, "    \"%s\": [", name);
    for (uint32_t i = 0; i < count; i++)
        fprintf(fp, "%s%u", i ? (i % 32 ? ", " : ",\n      ") : "", v[i]);
    fprintf(fp, "]");
}

/* Everything one run produced, for the report. */
typedef struct run {
    vol_t vol;
    cls_vol cv;
    view_t vw;
    view_facts vf;
    lay_t lay;
    oct_set oct;
    bal_plan plan;
    bal_dyn dyn;
    oct_pmem pm;
    warp_screen scr;
    warp_comp comp;
    uint8_t *img, *base;
    uint64_t *occ;
    double rms, ms_render, ms_total, cpu_render, cpu_total, cpu_load, cpu_frame;
    uint32_t pmem_render_max;
} run;

static int write_json(const opts *o, const run *r, const char *png)
{
    char path[4096];
    snprintf(path, sizeof path, "%s.json", o->prefix);
    mp2_outfile f;
    if (mp2_out_open(&f, path) != 0) return -1;
    FILE *fp = f.fp;
    uint32_t n = r->vol.n;
    int oct = warp_octree(o->alg);
    fprintf(fp, "{\n  \"pwarp\": 1,\n  \"volume\": {\"spec\": ");
    mp2_json_string(fp, o->volume);
    const vol_t *vl = &r->vol;
    fprintf(fp, ", \"dim\": [%u, %u, %u], \"spacing\": [%.6g, %.6g, %.6g], \"orientation\": ",
            vl->src_dim[0], vl->src_dim[1], vl->src_dim[2], vl->spacing[0], vl->spacing[1],
            vl->spacing[2]);
    mp2_json_string(fp, vl->orient);
    fprintf(fp, ", \"fit\": \"%s\", \"extent\": [%.6g, %.6g, %.6g], \"padded\": %u, "
            "\"n\": %u},\n", vl->from_file ? vol_fit_name(vl->fit) : "none", vl->extent[0],
            vl->extent[1], vl->extent[2], vl->src_n, n);
    fprintf(fp, "  \"alg\": \"%s\",\n  \"threshold\": %d,\n  \"lb\": \"%s\",\n"
            "  \"precomposite\": %s,\n  \"pes\": %u,\n", warp_alg_name(o->alg), o->threshold,
            lb_names[o->lb], o->precomposite ? "true" : "false", o->pes);
    if (oct)
        fprintf(fp, "  \"node_loop\": \"%s\",\n", o->lb == LB_DYNAMIC ? "dynamic"
                                                                     : loop_names[o->node_loop]);
    fprintf(fp, "  \"view\": [%.6f, %.6f, %.6f],\n  \"tf\": [%.6f, %.6f, %.6f],\n"
            "  \"shade\": %s,\n", o->view[0], o->view[1], o->view[2], o->tf.t0, o->tf.t1,
            o->tf.amax, o->tf.shade ? "true" : "false");
    fprintf(fp, "  \"layout\": {\"grid\": [%u, %u], \"blocks\": [%u, %u, %u], "
            "\"block\": [%u, %u, %u], \"tree_levels\": %u, \"xnet_max_distance\": %u},\n",
            r->lay.gx, r->lay.gy, r->lay.bn[0], r->lay.bn[1], r->lay.bn[2], r->lay.bs[0],
            r->lay.bs[1], r->lay.bs[2], r->lay.tree_levels, r->lay.xnet_max);
    fprintf(fp, "  \"permutation\": {\"ghost\": %.6f, \"ghost_axis\": %.6f, \"ghost_width\": %u, "
            "\"margin_voxels\": %llu, \"margin_depth\": %u, \"sent_outside\": %llu, "
            "\"steps\": %d},\n", r->vf.ghost, r->vf.ghost_inf, r->vf.ghost_width,
            (unsigned long long)r->vf.margin, r->vf.margin_depth,
            (unsigned long long)r->vf.sent_outside, r->vw.nops);
    if (oct) {
        fprintf(fp, "  \"octree\": {\"nodes\": %zu, \"voxels\": %llu, \"bytes_per_node\": %d, "
                "\"max_level\": %u, \"per_level\": [", r->oct.nnodes,
                (unsigned long long)r->oct.voxels, OCT_NODE_BYTES, r->oct.max_level);
        for (uint32_t k = 0; k <= r->oct.max_level; k++)
            fprintf(fp, "%s%llu", k ? ", " : "", (unsigned long long)r->oct.per_level[k]);
        fprintf(fp, "]},\n  \"balance\": {\n    \"iterations\": %u,\n    \"iterations_exchange\": %u,\n    \"iterations_maxmin\": %llu,\n    \"moved\": %llu,\n",
                r->plan.iterations, r->plan.iterations_exchange,
                (unsigned long long)bal_maxmin_iterations(r->plan.before, r->plan.pes),
                (unsigned long long)r->plan.moved);
        json_stats(fp, "before", &r->plan.sb);
        fprintf(fp, ",\n");
        json_stats(fp, "after", &r->plan.sa);
        if (o->lb == LB_DYNAMIC)
            fprintf(fp, ",\n    \"dynamic\": {\"take\": %u, \"rounds\": %u, \"rounds_without\": "
                    "%u, \"transfers\": %zu, \"moved\": %llu}", r->dyn.take, r->dyn.rounds,
                    r->dyn.rounds_none, r->dyn.nxfer, (unsigned long long)r->dyn.moved);
        fprintf(fp, "\n  },\n");
    }
    fprintf(fp, "  \"pmem\": {\"limit\": %d, \"ghost\": %u, \"voxels\": %u, \"tables\": %u, "
            "\"screen\": %u, \"baseline\": %u, \"octree_build\": %u, \"octree_render_max\": %u, "
            "\"needed\": %u, \"fits\": %s},\n", OCT_PMEM_BYTES, r->pm.ghost, r->pm.voxels,
            r->pm.tables, r->pm.screen, r->pm.base, r->pm.build, r->pmem_render_max,
            oct ? r->pm.build : r->pm.base,
            (oct ? r->pm.build : r->pm.base) <= OCT_PMEM_BYTES ? "true" : "false");
    uint32_t smax = 0;
    for (uint32_t i = 0; i < o->pes; i++) if (r->scr.sent[i] > smax) smax = r->scr.sent[i];
    fprintf(fp, "  \"warp\": {\"samples\": %llu, \"delivered\": %llu, \"margin\": %llu, "
            "\"sent_max_per_pe\": %u},\n", (unsigned long long)r->scr.samples,
            (unsigned long long)r->scr.delivered, (unsigned long long)r->scr.margin, smax);
    fprintf(fp, "  \"composite\": {\"messages\": %llu, \"tree_steps\": %llu},\n",
            (unsigned long long)r->comp.messages, (unsigned long long)r->comp.tree_steps);
    fprintf(fp, "  \"image\": {\"file\": ");
    mp2_json_string(fp, png);
    fprintf(fp, ", \"width\": %u, \"height\": %u, \"crc32\": \"%08x\", \"rms_vs_baseline\": %.6f},\n",
            n, n, mp2_crc32(r->img, (size_t)n * n), r->rms);
    fprintf(fp, "  \"per_pe\": {\n");
    if (oct) {
        json_array(fp, "nodes_before", r->plan.before, o->pes);
        fprintf(fp, ",\n");
        json_array(fp, "nodes_after", r->plan.after, o->pes);
        fprintf(fp, ",\n");
    }
    json_array(fp, "sent", r->scr.sent, o->pes);
    fprintf(fp, "\n  },\n  \"host\": {\"render_ms\": %.3f, \"total_ms\": %.3f, \"render_cpu_ms\": "
            "%.3f, \"total_cpu_ms\": %.3f, \"load_cpu_ms\": %.3f, \"frame_cpu_ms\": %.3f}\n}\n",
            r->ms_render, r->ms_total, r->cpu_render, r->cpu_total, r->cpu_load, r->cpu_frame);
    return mp2_out_commit(&f);
}

static int run_all(const opts *o, run *r)
{
    double t0 = now_ms(), c0 = cpu_ms();
    stage_t0 = t0;
    stage("loading the volume");
    if (vol_load(o->volume, o->size, o->fit, &r->vol) != 0) return -1;
    uint32_t n = r->vol.n;
    if (!stage_on && n >= 128 && isatty(STDERR_FILENO)) {
        stage_on = 1;
        stage("volume loaded");
    }
    stage("layout, classification, view");
    if (lay_init(&r->lay, n, o->pes) != 0) return -1;
    if (o->tf.shade) {
        cls_classify(&r->vol, &o->tf, &r->cv);
    } else {
        /* unshaded: the renderer reads the voxels through the two tables, no N³ arrays */
        r->cv.n = n;
        r->cv.v = r->vol.v;
        for (unsigned v = 0; v < 256; v++) {
            r->cv.lut_alpha[v] = cls_alpha(&o->tf, v);
            r->cv.lut_color[v] = cls_color(v);
        }
    }
    /* the occupancy of the classified volume's cells: view-independent */
    r->occ = warp_occupancy(&r->cv);
    view_init(&r->vw, n, o->view[0], o->view[1], o->view[2]);
    int oct = warp_octree(o->alg);
    double t1 = now_ms(), c1 = cpu_ms();
    r->cpu_load = c1 - c0;
    if (oct) {
        stage("octree build");
        oct_build(&r->vol, &r->lay, o->threshold, &r->oct);
        float la[256];
        for (unsigned v = 0; v < 256; v++)
            la[v] = cls_alpha(&o->tf, v);
        oct_margin_opacity(&r->oct, la);
        stage(o->lb == LB_STATIC ? "static balancing plan" : "node counts");
        if (o->lb == LB_STATIC) bal_static(&r->oct, &r->lay, &r->plan);
        else bal_none(&r->oct, &r->lay, &r->plan);
        if (o->lb == LB_DYNAMIC) stage("dynamic balancing rounds");
        if (o->lb == LB_DYNAMIC) bal_dynamic(r->plan.before, &r->lay, o->take, &r->dyn);
    }
    /* the frame, with the facts of M against T measured on the way */
    stage("warp: resampling and compositing");
    r->img = mp2_malloc((size_t)n * n);
    double cf = cpu_ms();
    warp_frame_occ(&r->cv, &r->vw, &r->lay, o->alg, oct ? &r->oct : NULL,
                   oct ? &r->plan : NULL, o->precomposite, r->occ, r->img, &r->scr, &r->comp,
                   &r->vf);
    r->cpu_frame = cpu_ms() - cf;
    r->ms_render = now_ms() - t1;
    r->cpu_render = cpu_ms() - c1;
    oct_pmem_model(&r->lay, r->vf.ghost_width, &r->pm);
    if (oct) {
        r->pmem_render_max = r->pm.base + r->plan.sa.max * OCT_NODE_BYTES;
        stage("the baseline image (no octree) for the rms");
        warp_screen bs;
        warp_comp bc;
        r->base = mp2_malloc((size_t)n * n);
        warp_frame_occ(&r->cv, &r->vw, &r->lay, warp_trilinear(o->alg) ? WARP_WT : WARP_WZ,
                       NULL, NULL, o->precomposite, r->occ, r->base, &bs, &bc, NULL);
        warp_screen_free(&bs);
        r->rms = warp_rms(r->img, r->base, (size_t)n * n);
    }
    r->ms_total = now_ms() - t0;
    r->cpu_total = cpu_ms() - c0;
    return 0;
}

static void print_summary(const opts *o, const run *r)
{
    printf("pwarp: %s %u^3 (from %ux%ux%u) alg %s pes %u view %g,%g,%g\n", o->volume, r->vol.n,
           r->vol.src_dim[0], r->vol.src_dim[1], r->vol.src_dim[2], warp_alg_name(o->alg),
           o->pes, o->view[0], o->view[1], o->view[2]);
    if (r->vol.from_file)
        printf("  volume: spacing %gx%gx%g (%s), fit %s: extent %gx%gx%g of %u^3\n",
               r->vol.spacing[0], r->vol.spacing[1], r->vol.spacing[2], r->vol.orient,
               vol_fit_name(r->vol.fit), r->vol.extent[0], r->vol.extent[1], r->vol.extent[2],
               r->vol.n);
    printf("  layout: grid %ux%u, blocks %ux%ux%u of %ux%ux%u voxels, tree %u levels\n",
           r->lay.gx, r->lay.gy, r->lay.bn[0], r->lay.bn[1], r->lay.bn[2], r->lay.bs[0],
           r->lay.bs[1], r->lay.bs[2], r->lay.tree_levels);
    printf("  permutation: max |T^-1 M pi - pi| = %.3f (axis %.3f), ghost width %u, margin %llu\n",
           r->vf.ghost, r->vf.ghost_inf, r->vf.ghost_width, (unsigned long long)r->vf.margin);
    if (warp_octree(o->alg)) {
        printf("  octree: threshold %d, %zu nodes covering %llu voxels\n", o->threshold,
               r->oct.nnodes, (unsigned long long)r->oct.voxels);
        printf("  nodes/PE before: max %u min %u mean %.2f; after (%s, %u iterations): max %u "
               "min %u mean %.2f\n", r->plan.sb.max, r->plan.sb.min, r->plan.sb.mean,
               lb_names[o->lb], r->plan.iterations, r->plan.sa.max, r->plan.sa.min,
               r->plan.sa.mean);
        if (o->lb == LB_DYNAMIC)
            printf("  dynamic: %u rounds (without balancing %u), %zu transfers, %llu nodes moved\n",
                   r->dyn.rounds, r->dyn.rounds_none, r->dyn.nxfer,
                   (unsigned long long)r->dyn.moved);
        printf("  pmem/PE: baseline %u, octree build %u, octree render max %u (limit %d): %s\n",
               r->pm.base, r->pm.build, r->pmem_render_max, OCT_PMEM_BYTES,
               r->pm.build <= OCT_PMEM_BYTES ? "fits" : "does not fit");
        printf("  rms vs baseline: %.4f\n", r->rms);
    } else {
        printf("  pmem/PE: %u (limit %d): %s\n", r->pm.base, OCT_PMEM_BYTES,
               r->pm.base <= OCT_PMEM_BYTES ? "fits" : "does not fit");
    }
    printf("  render: %.1f ms (host; CPU %.1f ms, the whole run %.1f ms)\n", r->ms_render,
           r->cpu_render, r->cpu_total);
    printf("  host CPU: load and classification %.1f ms, the frame %.1f ms\n", r->cpu_load,
           r->cpu_frame);
}

/* The files a run with prefix P may write; a run writes some of them (wanted) and removes
 * the others when it succeeds, so the files of one prefix always come from one run. */
static const char *const suffixes[] = {
    ".native.png", ".json", ".lb_before.png", ".lb_after.png", ".trace", ".pmem",
    ".balance.trace", ".balance.pmem", ".balance.native.png",
};
enum { NSUFFIX = sizeof suffixes / sizeof suffixes[0] };

static int wanted(const opts *o, size_t k)
{
    int lbs = warp_octree(o->alg) && o->lb == LB_STATIC;
    switch (k) {
    case 0: case 1: return 1;
    case 2: case 3: return lbs;
    case 4: case 5: return !o->native;
    default: return lbs && !o->native;
    }
}

static void prefix_path(char *buf, size_t size, const char *prefix, size_t k)
{
    snprintf(buf, size, "%s%s", prefix, suffixes[k]);
}

int main(int argc, char **argv)
{
    mp2_set_progname("pwarp");
    opts o;
    if (parse_args(argc, argv, &o) != 0) return MP2_EXIT_INPUT;
    if (o.prefix) {
        /* every output path is checked before the run; the outputs appear together at the
         * end of a run that succeeded, and nothing of a failed run remains */
        for (size_t k = 0; k < NSUFFIX; k++) {
            char path[4096];
            prefix_path(path, sizeof path, o.prefix, k);
            if (wanted(&o, k) && mp2_out_check(path) != 0) return MP2_EXIT_INPUT;
        }
        mp2_out_defer();
    }
    run r;
    memset(&r, 0, sizeof r);
    stage_on = o.progress;
    if (run_all(&o, &r) != 0) {
        vol_free(&r.vol); /* the only allocation before the first check that can fail */
        return MP2_EXIT_INPUT;
    }
    int rc = MP2_EXIT_OK;
    if (o.prefix) {
        char png[4096];
        snprintf(png, sizeof png, "%s.native.png", o.prefix);
        if (mp2_png_write_gray8(png, r.img, r.vol.n, r.vol.n) != 0 || write_json(&o, &r, png))
            rc = MP2_EXIT_INTERNAL;
        if (rc == 0 && warp_octree(o.alg) && o.lb == LB_STATIC) {
            uint32_t scale = r.lay.gx >= 512 ? 1 : 512 / r.lay.gx;
            snprintf(png, sizeof png, "%s.lb_before.png", o.prefix);
            if (bal_heatmap_png(png, r.plan.before, &r.lay, r.plan.sb.max, scale)) rc = 1;
            snprintf(png, sizeof png, "%s.lb_after.png", o.prefix);
            if (bal_heatmap_png(png, r.plan.after, &r.lay, r.plan.sb.max, scale)) rc = 1;
        }
    }
    print_summary(&o, &r);
    if (rc == 0 && !o.native) {
        stage(warp_octree(o.alg) && o.lb == LB_STATIC ? "writing the frame and balance traces"
                                                       : "writing the frame trace");
        gen_opts g = {o.alg, o.threshold, o.lb, o.precomposite, o.pmem ? o.pmem : 65536, o.take,
                      o.node_loop};
        gen_report rep;
        memset(&rep, 0, sizeof rep);
        if (gen_frame(&r.vol, &o.tf, &r.vw, &r.lay, &g, o.prefix, &rep) != 0) {
            rc = MP2_EXIT_INPUT;
        } else {
            printf("  trace: %s.trace, %llu instructions; %s.pmem, %u bytes per PE (ghost %u, "
                   "margin processors %llu, at most %u per PE)\n",
                   o.prefix, (unsigned long long)rep.insns, o.prefix, rep.pmem_used, rep.ghost,
                   (unsigned long long)rep.margin_total, rep.margin_max);
            if (warp_octree(o.alg))
                printf("  octree trace: %llu node records, at most %u per PE at the start of the "
                       "frame (11 bytes each)\n", (unsigned long long)rep.nodes, rep.nodes_max);
            if (rep.balance_trace)
                printf("  balance trace: %s.balance.trace, %llu instructions; %s.balance.pmem, %u "
                       "bytes per PE (the host plan took %u iterations)\n", o.prefix,
                       (unsigned long long)rep.balance_insns, o.prefix, rep.balance_pmem,
                       rep.balance_iterations);
        }
    }
    if (mp2_stdout_check() != 0 && rc == 0) rc = MP2_EXIT_INTERNAL;
    if (o.prefix) {
        if (mp2_out_finish(rc == 0) != 0) rc = MP2_EXIT_INTERNAL;
        for (size_t k = 0; rc == 0 && k < NSUFFIX; k++) {
            char path[4096];
            prefix_path(path, sizeof path, o.prefix, k);
            if (!wanted(&o, k)) remove(path); /* an older run's file of this prefix */
        }
    }
    stage(rc == 0 ? "done" : "failed");
    free(r.img);
    free(r.base);
    free(r.occ);
    warp_screen_free(&r.scr);
    if (warp_octree(o.alg)) {
        bal_free(&r.plan);
        bal_dyn_free(&r.dyn);
        oct_free(&r.oct);
    }
    view_free(&r.vw);
    cls_free(&r.cv);
    vol_free(&r.vol);
    return rc;
}
