/* tinspect_report.c — `tinspect report`: one self-contained HTML page (inline CSS and SVG,
 * one small inline script that only sorts tables; no file, font or script from elsewhere)
 * showing where a run's cycles went: a header of the run's figures, bars per region and
 * stage, active PEs over simulated time with the regions as bands, the source view (every
 * trace line with its counters and a heat colour), per-PE heatmaps, and with --diff two runs
 * side by side.  All input is read through the file formats (profile TSV, stats and timeline
 * JSON, pwarp's JSON, the per-PE TSV); the page is deterministic for the same inputs except
 * for the host figures the stats carry. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/isa.h"
#include "mp2/json.h"
#include "mp2/pestats.h"
#include "mp2/profile.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "svg.h"
#include "tinspect_diff.h"

enum { TL_BINS = 1000, TL_MAX_BANDS = 4000, MOVED_MAX = 200 };

/* One run's inputs. */
typedef struct run {
    const char *name;                  /* "A", "B", or "" for a single run */
    const char *stats_path, *tl_path, *render_path, *pe_path;
    json stats, tl, render;
    int have_stats, have_tl, have_render, have_pe;
    mp2_pestats pe;
    side *sd;                          /* lines: profile, trace, region and stage */
} run;

static void esc(FILE *fp, const char *s)
{
    svg_text(fp, s);
}

static double ms_of(const mp2_profile *pf, double cycles)
{
    return pf->clock_mhz > 0 ? cycles / pf->clock_mhz * 1e-3 : 0.0;
}

/* ---- loading ---- */

static int load_json(const char *path, json *j, const char *key, const char *what)
{
    if (json_load(path, j) != 0)
        return -1;
    if (!json_get(j, key)) {
        json_free(j);
        return mp2_error("%s:1: not %s (no \"%s\")", path, what, key);
    }
    return 0;
}

static int load_run(run *r)
{
    const mp2_profile *pf = &r->sd->pf;
    if (r->stats_path) {
        if (load_json(r->stats_path, &r->stats, "mp2stats", "an mp2sim --stats file") != 0)
            return -1;
        r->have_stats = 1;
        double c = json_num(&r->stats, "cycles", -1);
        if (c != (double)pf->cycles)
            return mp2_error("%s:1: the run took %.0f cycles but profile %s says %llu (not the "
                             "same run)", r->stats_path, c, r->sd->ppath,
                             (unsigned long long)pf->cycles);
    }
    if (r->tl_path) {
        if (load_json(r->tl_path, &r->tl, "traceEvents", "an mp2sim --timeline file") != 0)
            return -1;
        r->have_tl = 1;
    }
    if (r->render_path) {
        if (load_json(r->render_path, &r->render, "pwarp", "a pwarp JSON file") != 0)
            return -1;
        r->have_render = 1;
    }
    if (r->pe_path) {
        if (pestats_read(r->pe_path, &r->pe) != 0)
            return -1;
        r->have_pe = 1;
        if (r->pe.pes != pf->pes)
            return mp2_error("%s: %u PEs but profile %s has %u", r->pe_path, r->pe.pes,
                             r->sd->ppath, pf->pes);
    }
    return 0;
}

static void free_run(run *r)
{
    if (r->have_stats)
        json_free(&r->stats);
    if (r->have_tl)
        json_free(&r->tl);
    if (r->have_render)
        json_free(&r->render);
    if (r->have_pe)
        pestats_free(&r->pe);
}

/* ---- figures of a run ---- */

typedef struct figures {
    uint64_t plural_execs, active_sum, masked, comm, acu_cycles, rounds;
} figures;

static int is_plural(const side *sd, size_t i)
{
    if (sd->have_trace)
        return isa_is_plural((mp2_opcode)sd->p.code[i].op);
    int op = isa_lookup(sd->pf.rows[i].opcode, strlen(sd->pf.rows[i].opcode));
    return op >= 0 && isa_is_plural((mp2_opcode)op);
}

static void figures_of(const side *sd, figures *f)
{
    memset(f, 0, sizeof *f);
    for (size_t i = 0; i < sd->pf.n; i++) {
        const mp2_profstat *s = &sd->pf.rows[i].s;
        if (is_plural(sd, i)) {
            f->plural_execs += s->executions;
            f->active_sum += s->active_sum;
        } else {
            f->acu_cycles += s->cycles;
        }
        f->masked += s->masked;
        f->comm += s->comm;
        f->rounds += s->rounds;
    }
}

enum { NFACT = 20 };

typedef struct facts {
    const char *key[NFACT];
    char val[NFACT][512];
    int n;
} facts;

static void fact(facts *fs, const char *k, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void fact(facts *fs, const char *k, const char *fmt, ...)
{
    MP2_ASSERT(fs->n < NFACT);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(fs->val[fs->n], sizeof fs->val[0], fmt, ap);
    va_end(ap);
    fs->key[fs->n++] = k;
}

/* The run's figures; the same keys for every run, so that two runs line up. */
static void facts_of(const run *r, facts *fs)
{
    const side *sd = r->sd;
    const mp2_profile *pf = &sd->pf;
    figures f;
    figures_of(sd, &f);
    const json *st = r->have_stats ? &r->stats : NULL;
    const char *none = "(not known without --stats)";
    fs->n = 0;
    fact(fs, "trace", "%s", pf->trace[0] ? pf->trace : "(not named)");
    fact(fs, "profile", "%s", sd->ppath);
    if (st)
        fact(fs, "machine", "%s: %u PEs (%s grid, clusters %s), %g MHz, %g-bit ALU",
             json_str(st, "machine.name", pf->machine), pf->pes,
             json_str(st, "machine.grid", "?"), json_str(st, "machine.cluster", "?"),
             json_num(st, "machine.clock_mhz", pf->clock_mhz),
             json_num(st, "machine.alu_bits", 0));
    else
        fact(fs, "machine", "%s: %u PEs, %g MHz", pf->machine, pf->pes, pf->clock_mhz);
    fact(fs, "simulated time", "%.6f ms (%llu cycles)", ms_of(pf, (double)pf->cycles),
         (unsigned long long)pf->cycles);
    double eff = f.plural_execs ? (double)f.active_sum / ((double)f.plural_execs * pf->pes) : 0;
    fact(fs, "SIMD efficiency", "%.4f", eff);
    fact(fs, "PE-instructions", "%llu (%llu plural instructions x %u PEs; %llu by active PEs)",
         (unsigned long long)(f.plural_execs * pf->pes), (unsigned long long)f.plural_execs,
         pf->pes, (unsigned long long)f.active_sum);
    fact(fs, "masked PE-cycles", "%llu", (unsigned long long)f.masked);
    fact(fs, "communication", "%llu cycles, %llu router rounds", (unsigned long long)f.comm,
         (unsigned long long)f.rounds);
    double mv = st ? json_num(st, "mvoxels_per_s", 0) : 0;
    if (mv > 0)
        fact(fs, "rendering rate", "%.3f Mvoxels/s (simulated)", mv);
    else
        fact(fs, "rendering rate", "%s", st ? "(the trace names no volume size)" : none);
    if (st) {
        double busy = json_num(st, "array.busy_cycles", 0);
        fact(fs, "array busy", "%.0f cycles (%.1f%%)", busy,
             pf->cycles ? 100.0 * busy / (double)pf->cycles : 0.0);
        fact(fs, "ACU", "busy %.0f, stalled %.0f (queue full %.0f, waiting for reduction "
             "results %.0f), halt wait %.0f cycles",
             json_num(st, "acu.busy_cycles", 0), json_num(st, "acu.stall_cycles", 0),
             json_num(st, "acu.stall_queue_full", 0), json_num(st, "acu.stall_reduction_result", 0),
             json_num(st, "acu.halt_wait_cycles", 0));
        fact(fs, "PMEM high water", "%.0f bytes (PE %.0f), mean %.1f, of %.0f per PE",
             json_num(st, "pmem.high_water_max", 0), json_num(st, "pmem.high_water_max_pe", 0),
             json_num(st, "pmem.high_water_mean", 0), json_num(st, "pmem.bytes_per_pe", 0));
        fact(fs, "host speed", "%.3f s, %.3g PE-instructions/s, slowdown %.3g",
             json_num(st, "host.seconds", 0), json_num(st, "host.pe_instructions_per_second", 0),
             json_num(st, "host.slowdown", 0));
    } else {
        fact(fs, "array busy", "%s", none);
        fact(fs, "ACU", "%s", none);
        fact(fs, "PMEM high water", "%s", none);
        fact(fs, "host speed", "%s", none);
    }
}

/* One table: a column per run. */
static void header_table(FILE *fp, run *const *rs, int nr)
{
    facts fs[2];
    for (int i = 0; i < nr; i++)
        facts_of(rs[i], &fs[i]);
    fprintf(fp, "<table class=\"facts\">\n");
    if (nr > 1) {
        fprintf(fp, "<tr><th></th>");
        for (int i = 0; i < nr; i++)
            fprintf(fp, "<th>%s</th>", rs[i]->name);
        fprintf(fp, "</tr>\n");
    }
    for (int k = 0; k < fs[0].n; k++) {
        fprintf(fp, "<tr><th>");
        esc(fp, fs[0].key[k]);
        fprintf(fp, "</th>");
        for (int i = 0; i < nr; i++) {
            fprintf(fp, "<td>");
            esc(fp, fs[i].val[k]);
            fprintf(fp, "</td>");
        }
        fprintf(fp, "</tr>\n");
    }
    fprintf(fp, "</table>\n");
}

/* ---- groups of lines: per region path, per (region, stage) ---- */

typedef struct gsum {
    const char *region, *key, *label;
    double compute, comm, acu, masked;  /* cycles; masked in PE-cycles */
} gsum;

typedef struct gsums {
    gsum *v;
    size_t n, cap;
} gsums;

static gsum *gsum_of(gsums *g, const dline *d, int by_stage)
{
    for (size_t i = 0; i < g->n; i++)
        if (strcmp(g->v[i].region, d->region) == 0 &&
            (!by_stage || strcmp(g->v[i].key, d->key) == 0))
            return &g->v[i];
    if (g->n == g->cap) {
        g->cap = g->cap ? g->cap * 2 : 16;
        g->v = mp2_realloc(g->v, g->cap * sizeof *g->v);
    }
    gsum *s = &g->v[g->n++];
    memset(s, 0, sizeof *s);
    s->region = d->region;
    s->key = by_stage ? d->key : NULL;
    s->label = by_stage ? d->label : NULL;
    return s;
}

static void gsum_add(gsum *g, const side *sd, size_t i)
{
    const mp2_profstat *s = &sd->pf.rows[i].s;
    if (is_plural(sd, i)) {
        g->compute += (double)(s->cycles - (s->comm < s->cycles ? s->comm : s->cycles));
        g->comm += (double)s->comm;
    } else {
        g->acu += (double)s->cycles;
    }
    g->masked += (double)s->masked;
}

static void group_lines(const side *sd, gsums *g, int by_stage)
{
    for (size_t i = 0; i < sd->pf.n; i++)
        gsum_add(gsum_of(g, &sd->l[i], by_stage), sd, i);
}

static char *cat_label(const char *region, const char *label)
{
    size_t n = strlen(region) + (label ? strlen(label) : 0) + 4;
    char *s = mp2_malloc(n);
    if (label)
        snprintf(s, n, "%s | %s", region, label);
    else
        snprintf(s, n, "%s", region);
    return s;
}

/* Draw the cycles chart b and, after it, the masked PE-cycles chart of the same categories
 * (series ser, bar groups bar, colours colour, values m); then free the categories, b's
 * values v and m. */
static int cycles_and_masked(FILE *fp, const svg_bars *b, const char *title, const char *ylabel,
                             size_t nser, const char *const *ser, const int *bar,
                             const int *colour, double *v, double *m, char **cats)
{
    size_t n = b->ncat;
    int rc = n ? svg_bar_chart(fp, b) : 0;
    svg_bars mb = *b;
    mb.title = title;
    mb.ylabel = ylabel;
    mb.nser = nser;
    mb.ser = ser;
    mb.v = m;
    mb.bar = bar;
    mb.colour = colour;
    if (rc == 0 && n)
        rc = svg_bar_chart(fp, &mb);
    for (size_t i = 0; i < n; i++)
        free(cats[i]);
    free(cats);
    free(v);
    free(m);
    return rc;
}

/* Bars of one run: array time (compute + communication) and ACU cycles per group, and the
 * masked PE-cycles (in cycles of the whole array: masked / PEs). */
static int single_bars(FILE *fp, const side *sd, int by_stage)
{
    gsums g = {NULL, 0, 0};
    group_lines(sd, &g, by_stage);
    size_t n = g.n;
    char **cats = mp2_malloc((n ? n : 1) * sizeof *cats);
    double *v = mp2_malloc((n ? n : 1) * 3 * sizeof *v), *m = mp2_malloc((n ? n : 1) * sizeof *m);
    for (size_t i = 0; i < n; i++) {
        cats[i] = cat_label(g.v[i].region, by_stage ? g.v[i].label : NULL);
        v[3 * i] = g.v[i].compute;
        v[3 * i + 1] = g.v[i].comm;
        v[3 * i + 2] = g.v[i].acu;
        m[i] = g.v[i].masked / (double)sd->pf.pes;
    }
    static const char *const ser[] = {"compute (array)", "communication (array)",
                                      "ACU (singular instructions)"};
    static const int bar[] = {0, 0, 1};
    svg_bars b = {0};
    b.title = by_stage ? "Cycles per stage" : "Cycles per region";
    b.xlabel = by_stage ? "region | stage" : "region";
    b.ylabel = "cycles (summed over instructions)";
    b.ncat = n;
    b.nser = 3;
    b.cat = (const char *const *)cats;
    b.ser = ser;
    b.v = v;
    b.bar = bar;
    b.horizontal = 1;
    static const char *const mser[] = {"masked PE-cycles / PEs"};
    static const int mcol[] = {2};
    int rc = cycles_and_masked(fp, &b, by_stage ? "Masked PE-cycles per stage" : "Masked PE-cycles per region",
                               "masked PE-cycles / PEs (cycles of the whole array)", 1, mser, NULL, mcol,
                               v, m, cats);
    free(g.v);
    return rc;
}

/* Paired bars of two runs, from the diff's groups. */
static int paired_bars(FILE *fp, const diff_run *d, int by_stage)
{
    const groups *gs = by_stage ? &d->stages : &d->regions;
    /* the diff's groups sum cycles and comm; split into compute/ACU from the lines */
    gsums ga = {NULL, 0, 0}, gb = {NULL, 0, 0};
    group_lines(&d->A, &ga, by_stage);
    group_lines(&d->B, &gb, by_stage);
    size_t n = gs->n;
    char **cats = mp2_malloc((n ? n : 1) * sizeof *cats);
    double *v = mp2_calloc((n ? n : 1) * 6, sizeof *v), *m = mp2_calloc((n ? n : 1) * 2, sizeof *m);
    for (size_t i = 0; i < n; i++) {
        const group *g = &gs->v[i];
        cats[i] = cat_label(g->region, by_stage ? g->label : NULL);
        for (size_t k = 0; k < 2; k++) {
            const gsums *gg = k ? &gb : &ga;
            for (size_t j = 0; j < gg->n; j++)
                if (strcmp(gg->v[j].region, g->region) == 0 &&
                    (!by_stage || strcmp(gg->v[j].key, g->key) == 0)) {
                    v[6 * i + 3 * k] = gg->v[j].compute;
                    v[6 * i + 3 * k + 1] = gg->v[j].comm;
                    v[6 * i + 3 * k + 2] = gg->v[j].acu;
                    m[2 * i + k] = gg->v[j].masked / (double)(k ? d->B.pf.pes : d->A.pf.pes);
                }
        }
    }
    static const char *const ser[] = {"compute", "communication", "ACU",
                                      "compute", "communication", "ACU"};
    static const int bar[] = {0, 0, 0, 1, 1, 1}, col[] = {0, 1, 4, 0, 1, 4};
    static const char *const bn[] = {"A", "B"};
    svg_bars b = {0};
    b.title = by_stage ? "Cycles per stage, A (solid) and B (light)"
                       : "Cycles per region, A (solid) and B (light)";
    b.ylabel = "cycles (summed over instructions)";
    b.ncat = n;
    b.nser = 6;
    b.cat = (const char *const *)cats;
    b.ser = ser;
    b.v = v;
    b.bar = bar;
    b.colour = col;
    b.bar_names = bn;
    b.horizontal = 1;
    static const char *const mser[] = {"masked PE-cycles / PEs", "masked PE-cycles / PEs"};
    static const int mbar[] = {0, 1}, mcol[] = {2, 2};
    int rc = cycles_and_masked(fp, &b,
                               by_stage ? "Masked PE-cycles per stage, A and B"
                                        : "Masked PE-cycles per region, A and B",
                               "masked PE-cycles / PEs", 2, mser, mbar, mcol, v, m, cats);
    free(ga.v);
    free(gb.v);
    return rc;
}

/* ---- the timeline ---- */

typedef struct tline {
    double *x, *y;      /* TL_BINS + 1 points, ms and mean active PEs */
    size_t n;
    svg_band *bands;
    char **labels;
    size_t nb;
    double end_ms;
    int truncated, dropped;
} tline;

static void tline_free(tline *t)
{
    free(t->x);
    free(t->y);
    for (size_t i = 0; i < t->nb; i++)
        free(t->labels[i]);
    free(t->labels);
    free(t->bands);
    memset(t, 0, sizeof *t);
}

/* The counter as the time-weighted mean of active PEs in TL_BINS equal bins, and the region
 * spans as bands (nesting depth from the B/E order). */
static int tline_of(const run *r, tline *t)
{
    memset(t, 0, sizeof *t);
    const json *ev = json_get(&r->tl, "traceEvents");
    if (!ev || ev->kind != JSON_ARR)
        return mp2_error("%s:1: traceEvents is not an array", r->tl_path);
    double end = 0;
    for (size_t i = 0; i < ev->n; i++) {
        double ts = json_num(&ev->item[i], "ts", -1);
        if (ts > end)
            end = ts;
    }
    t->truncated = json_num(&r->tl, "otherData.truncated", 0) != 0;
    t->end_ms = end / 1e3;
    double *sum = mp2_calloc(TL_BINS, sizeof *sum);
    double w = end > 0 ? end / TL_BINS : 1, last_t = -1, last_v = 0;
    double open_t[64];
    const char *open_n[64];
    int depth = 0;
    size_t cap = 0;
    for (size_t i = 0; i < ev->n; i++) {
        const json *e = &ev->item[i];
        const char *ph = json_str(e, "ph", "");
        double ts = json_num(e, "ts", 0);
        if (strcmp(ph, "C") == 0) {
            const json *a = json_get(e, "args.active");
            if (!a || a->kind != JSON_NUM)
                return free(sum), mp2_error("%s: event %zu: counter without args.active",
                                            r->tl_path, i);
            if (last_t >= 0 && ts > last_t) {
                /* spread last_v over [last_t, ts) */
                double a0 = last_t;
                while (a0 < ts) {
                    size_t b = (size_t)(a0 / w);
                    if (b < TL_BINS - 1 && (double)(b + 1) * w <= a0)
                        b++;
                    if (b >= TL_BINS)
                        b = TL_BINS - 1;
                    double bend = b == TL_BINS - 1 ? ts : fmin(ts, (double)(b + 1) * w);
                    if (bend <= a0)
                        bend = fmin(ts, a0 + w);
                    sum[b] += last_v * (bend - a0);
                    a0 = bend;
                }
            }
            last_t = ts;
            last_v = a->num;
        } else if (strcmp(ph, "B") == 0) {
            if (depth < 64) {
                open_t[depth] = ts;
                open_n[depth] = json_str(e, "name", "?");
            }
            depth++;
        } else if (strcmp(ph, "E") == 0 && depth > 0) {
            depth--;
            if (depth < 64) {
                if (t->nb >= TL_MAX_BANDS) {
                    t->dropped++;
                    continue;
                }
                if (t->nb == cap) {
                    cap = cap ? cap * 2 : 64;
                    t->bands = mp2_realloc(t->bands, cap * sizeof *t->bands);
                    t->labels = mp2_realloc(t->labels, cap * sizeof *t->labels);
                }
                t->labels[t->nb] = mp2_strdup(open_n[depth]);
                t->bands[t->nb] = (svg_band){open_t[depth] / 1e3, ts / 1e3, t->labels[t->nb], depth};
                t->nb++;
            }
        }
    }
    t->n = TL_BINS + 1;
    t->x = mp2_malloc(t->n * sizeof *t->x);
    t->y = mp2_malloc(t->n * sizeof *t->y);
    for (size_t b = 0; b < TL_BINS; b++) {
        t->x[b] = (double)b * w / 1e3;
        t->y[b] = sum[b] / w;
    }
    t->x[TL_BINS] = end / 1e3;
    t->y[TL_BINS] = t->y[TL_BINS - 1];
    free(sum);
    return 0;
}

static int timeline_chart(FILE *fp, const run *r, double xmax, const char *title)
{
    tline t;
    if (tline_of(r, &t) != 0)
        return -1;
    svg_series s = {"active PEs (mean per bin)", t.x, t.y, t.n};
    svg_lines c = {0};
    c.title = title;
    c.xlabel = "simulated time (ms)";
    c.ylabel = "active PEs";
    c.s = &s;
    c.ns = 1;
    c.bands = t.bands;
    c.nb = t.nb;
    c.step = 1;
    c.ymin = 0;
    c.ymax = r->sd->pf.pes;
    c.xmax = xmax;
    c.width = 1000;
    c.height = 320;
    int rc = svg_line_chart(fp, &c);
    if (t.truncated || t.dropped)
        fprintf(fp, "<p class=\"note\">The timeline is incomplete: %s%s.</p>\n",
                t.truncated ? "mp2sim truncated it (too many events)" : "",
                t.dropped ? "; only the first region spans are shown" : "");
    tline_free(&t);
    return rc;
}

static double tl_end_ms(const run *r)
{
    const json *ev = json_get(&r->tl, "traceEvents");
    double end = 0;
    for (size_t i = 0; ev && i < ev->n; i++)
        end = fmax(end, json_num(&ev->item[i], "ts", 0));
    return end / 1e3;
}

/* ---- per-PE heatmaps ---- */

/* Cells of a heatmap that fits in about 384 pixels, so that two sit side by side. */
static int heat_cell(uint32_t w, uint32_t h)
{
    uint32_t big = w > h ? w : h;
    return big >= 384 ? 1 : (int)(384 / big);
}

static int heat_from_array(FILE *fp, const json *arr, uint32_t gx, uint32_t gy, double vmin,
                           double vmax, const char *title, const char *scale)
{
    if (!arr || arr->kind != JSON_ARR || arr->n != (size_t)gx * gy)
        return 0;
    double *v = mp2_malloc(arr->n * sizeof *v);
    for (size_t i = 0; i < arr->n; i++)
        v[i] = arr->item[i].kind == JSON_NUM ? arr->item[i].num : NAN;
    svg_heat h = {title, NULL, NULL, scale, gx, gy, v, vmin, vmax, heat_cell(gx, gy)};
    int rc = svg_heatmap(fp, &h);
    free(v);
    return rc;
}

static double arr_max(const json *a)
{
    double m = 0;
    for (size_t i = 0; a && a->kind == JSON_ARR && i < a->n; i++)
        m = fmax(m, a->item[i].num);
    return m;
}

static int heatmaps(FILE *fp, const run *r, int *shown)
{
    const mp2_profile *pf = &r->sd->pf;
    int rc = 0;
    if (r->have_render) {
        const json *g = json_get(&r->render, "layout.grid");
        uint32_t gx = 0, gy = 0;
        if (g && g->kind == JSON_ARR && g->n == 2) {
            gx = (uint32_t)g->item[0].num;
            gy = (uint32_t)g->item[1].num;
        }
        if ((uint64_t)gx * gy != pf->pes) {
            mp2_error("%s: layout.grid %ux%u does not hold the profile's %u PEs", r->render_path,
                      gx, gy, pf->pes);
            return -1;
        }
        const json *nb = json_get(&r->render, "per_pe.nodes_before");
        const json *na = json_get(&r->render, "per_pe.nodes_after");
        const json *sent = json_get(&r->render, "per_pe.sent");
        double top = fmax(arr_max(nb), arr_max(na));
        char t1[160], t2[160];
        snprintf(t1, sizeof t1, "%s octree nodes per PE before balancing", r->name);
        snprintf(t2, sizeof t2, "%s octree nodes per PE after %s balancing", r->name,
                 json_str(&r->render, "lb", "?"));
        if (nb && (rc = heat_from_array(fp, nb, gx, gy, 0, top, t1, "nodes")) == 0)
            *shown += 1;
        if (rc == 0 && na && (rc = heat_from_array(fp, na, gx, gy, 0, top, t2, "nodes")) == 0)
            *shown += 1;
        snprintf(t1, sizeof t1, "%s samples each PE sends in the warp", r->name);
        if (rc == 0 && sent && (rc = heat_from_array(fp, sent, gx, gy, 0, 0, t1, "samples")) == 0)
            *shown += 1;
    }
    if (rc == 0 && r->have_pe) {
        const mp2_pestats *ps = &r->pe;
        size_t n = (size_t)ps->nx * ps->ny;
        double *v = mp2_malloc(n * sizeof *v);
        for (size_t i = 0; i < n; i++)
            v[i] = (double)ps->hw[i];
        char t[160];
        snprintf(t, sizeof t, "%s PMEM high water per PE", r->name);
        svg_heat h = {t, NULL, NULL, "bytes", ps->nx, ps->ny, v, 0, 0, heat_cell(ps->nx, ps->ny)};
        rc = svg_heatmap(fp, &h);
        for (size_t i = 0; rc == 0 && i < n; i++)
            v[i] = (double)ps->work[i];
        snprintf(t, sizeof t, "%s work per PE: cycles it was enabled", r->name);
        svg_heat hw = {t, NULL, NULL, "enabled cycles", ps->nx, ps->ny, v, 0, 0,
                      heat_cell(ps->nx, ps->ny)};
        if (rc == 0)
            rc = svg_heatmap(fp, &hw);
        *shown += 2;
        free(v);
    }
    return rc;
}

/* ---- the source view ---- */

static void th(FILE *fp, const char *name, const char *kind)
{
    fprintf(fp, "<th data-sort=\"%s\">", kind);
    esc(fp, name);
    fprintf(fp, "</th>");
}

static void td_num(FILE *fp, uint64_t v, const char *style)
{
    fprintf(fp, "<td class=\"n\" data-v=\"%llu\"%s%s%s>%llu</td>", (unsigned long long)v,
            style ? " style=\"background:" : "", style ? style : "", style ? "\"" : "",
            (unsigned long long)v);
}

static void source_view(FILE *fp, const side *sd, const char *id)
{
    const mp2_profile *pf = &sd->pf;
    uint64_t maxc = 1;
    for (size_t i = 0; i < pf->n; i++)
        if (pf->rows[i].s.cycles > maxc)
            maxc = pf->rows[i].s.cycles;
    fprintf(fp, "<table class=\"sortable source\" id=\"%s\">\n<thead><tr>", id);
    th(fp, "pc", "n");
    th(fp, "line", "n");
    th(fp, "executions", "n");
    th(fp, "cycles", "n");
    th(fp, "share", "n");
    th(fp, "SIMD eff.", "n");
    th(fp, "masked PE-cycles", "n");
    th(fp, "comm cycles", "n");
    th(fp, "router rounds", "n");
    th(fp, "region", "s");
    th(fp, "stage", "s");
    th(fp, "instruction", "s");
    th(fp, "comment", "s");
    fprintf(fp, "</tr></thead>\n<tbody>\n");
    for (size_t i = 0; i < pf->n; i++) {
        const dline *d = &sd->l[i];
        const mp2_profstat *s = d->s;
        char heat[8], eff[32];
        svg_ramp(0.7 * sqrt((double)s->cycles / (double)maxc), heat);
        double share = pf->cycles ? 100.0 * (double)s->cycles / (double)pf->cycles : 0;
        fprintf(fp, "<tr>");
        td_num(fp, d->pc, NULL);
        td_num(fp, d->line, NULL);
        td_num(fp, s->executions, NULL);
        td_num(fp, s->cycles, s->cycles ? heat : NULL);
        fprintf(fp, "<td class=\"n\" data-v=\"%.6f\">%.2f%%</td>", share, share);
        if (is_plural(sd, i) && s->executions) {
            double e = (double)s->active_sum / ((double)s->executions * pf->pes);
            snprintf(eff, sizeof eff, "%.3f", e);
            fprintf(fp, "<td class=\"n\" data-v=\"%s\">%s</td>", eff, eff);
        } else {
            fprintf(fp, "<td class=\"n\" data-v=\"-1\">-</td>");
        }
        td_num(fp, s->masked, NULL);
        td_num(fp, s->comm, NULL);
        td_num(fp, s->rounds, NULL);
        fprintf(fp, "<td>");
        esc(fp, d->region);
        fprintf(fp, "</td><td>");
        esc(fp, d->label);
        fprintf(fp, "</td><td class=\"code\">");
        esc(fp, d->text);
        fprintf(fp, "</td><td class=\"comment\">");
        esc(fp, d->comment);
        fprintf(fp, "</td></tr>\n");
    }
    fprintf(fp, "</tbody>\n</table>\n");
}

/* The aligned lines that moved most (diff). */
static void moved_lines(FILE *fp, const diff_run *d, size_t top)
{
    size_t shown = top && top < d->nrk ? top : d->nrk;
    fprintf(fp, "<p>%zu of %zu aligned lines differ in cycles; the %zu that moved most "
                "(= same text, ~ same opcode, &lt; only in A, &gt; only in B):</p>\n",
            d->nrk, d->al.n, shown);
    fprintf(fp, "<table class=\"sortable moved\" id=\"moved\">\n<thead><tr>");
    static const char *const cols[] = {"rank", "B-A cycles", "cycles A", "cycles B",
                                       "execs A", "execs B", "masked A", "masked B",
                                       "comm A", "comm B", "rounds A", "rounds B",
                                       "pc A", "pc B"};
    for (size_t i = 0; i < sizeof cols / sizeof cols[0]; i++)
        th(fp, cols[i], "n");
    th(fp, "m", "s");
    th(fp, "region", "s");
    th(fp, "stage", "s");
    th(fp, "instruction", "s");
    fprintf(fp, "</tr></thead>\n<tbody>\n");
    int64_t maxd = 1;
    for (size_t r = 0; r < shown; r++)
        if ((int64_t)d->rk[r].mag > maxd)
            maxd = (int64_t)d->rk[r].mag;
    for (size_t r = 0; r < shown; r++) {
        const pair *pr = &d->al.v[d->rk[r].k];
        const dline *x = pr->a != NONE ? &d->A.l[pr->a] : NULL;
        const dline *y = pr->b != NONE ? &d->B.l[pr->b] : NULL;
        const dline *any = x ? x : y;
        int64_t delta = (int64_t)(y ? y->s->cycles : 0) - (int64_t)(x ? x->s->cycles : 0);
        char heat[8];
        svg_ramp(0.7 * sqrt((double)(delta < 0 ? -delta : delta) / (double)maxd), heat);
        fprintf(fp, "<tr><td class=\"n\" data-v=\"%zu\">%zu</td>", r + 1, r + 1);
        fprintf(fp, "<td class=\"n\" data-v=\"%lld\" style=\"background:%s\">%+lld</td>",
                (long long)delta, heat, (long long)delta);
        const dline *sides[2] = {x, y};
        uint64_t vals[6][2];
        for (int k = 0; k < 2; k++) {
            const dline *z = sides[k];
            vals[0][k] = z ? z->s->cycles : 0;
            vals[1][k] = z ? z->s->executions : 0;
            vals[2][k] = z ? z->s->masked : 0;
            vals[3][k] = z ? z->s->comm : 0;
            vals[4][k] = z ? z->s->rounds : 0;
            vals[5][k] = z ? z->pc : 0;
        }
        for (int c = 0; c < 6; c++)
            for (int k = 0; k < 2; k++) {
                if (sides[k])
                    td_num(fp, vals[c][k], NULL);
                else
                    fprintf(fp, "<td class=\"n\" data-v=\"-1\">-</td>");
            }
        const char *mn = diff_match(d, pr);
        fprintf(fp, "<td>%s</td><td>", strcmp(mn, "same_text") == 0     ? "="
                                       : strcmp(mn, "same_opcode") == 0 ? "~"
                                       : strcmp(mn, "only_a") == 0      ? "&lt;"
                                                                        : "&gt;");
        esc(fp, any->region);
        fprintf(fp, "</td><td>");
        esc(fp, any->label);
        fprintf(fp, "</td><td class=\"code\">");
        if (x && y && strcmp(x->text, y->text) != 0) {
            esc(fp, x->text);
            fprintf(fp, " | ");
            esc(fp, y->text);
        } else {
            esc(fp, any->text);
        }
        fprintf(fp, "</td></tr>\n");
    }
    fprintf(fp, "</tbody>\n</table>\n");
}

/* The stats' own region table (inclusive simulated time between the markers). */
static void region_table(FILE *fp, const run *r)
{
    const json *rg = json_get(&r->stats, "regions");
    if (!rg || rg->kind != JSON_ARR || rg->n == 0)
        return;
    fprintf(fp, "<table class=\"sortable regions\">\n<thead><tr>");
    th(fp, "region", "s");
    th(fp, "entries", "n");
    th(fp, "simulated ms", "n");
    th(fp, "share", "n");
    th(fp, "self cycles", "n");
    th(fp, "SIMD eff.", "n");
    th(fp, "masked PE-cycles", "n");
    th(fp, "comm cycles", "n");
    fprintf(fp, "</tr></thead>\n<tbody>\n");
    for (size_t i = 0; i < rg->n; i++) {
        const json *e = &rg->item[i];
        fprintf(fp, "<tr><td>");
        esc(fp, json_str(e, "name", "?"));
        fprintf(fp, "</td>");
        td_num(fp, (uint64_t)json_num(e, "entries", 0), NULL);
        double ms = json_num(e, "ms", 0), sh = 100 * json_num(e, "share", 0);
        fprintf(fp, "<td class=\"n\" data-v=\"%.6f\">%.3f</td>", ms, ms);
        fprintf(fp, "<td class=\"n\" data-v=\"%.6f\">%.1f%%</td>", sh, sh);
        td_num(fp, (uint64_t)json_num(e, "self_cycles", 0), NULL);
        double eff = json_num(e, "simd_efficiency", 0);
        fprintf(fp, "<td class=\"n\" data-v=\"%.6f\">%.3f</td>", eff, eff);
        td_num(fp, (uint64_t)json_num(e, "masked_pe_cycles", 0), NULL);
        td_num(fp, (uint64_t)json_num(e, "comm_cycles", 0), NULL);
        fprintf(fp, "</tr>\n");
    }
    fprintf(fp, "</tbody>\n</table>\n");
}

/* ---- the page ---- */

static const char css[] =
    "body{font-family:sans-serif;margin:0 auto;max-width:1400px;padding:0 16px 40px;"
    "color:#222;background:#fff}\n"
    "h1{font-size:20px;margin:16px 0 4px}h2{font-size:17px;margin:28px 0 8px;"
    "border-bottom:1px solid #ccc}h3{font-size:14px;margin:16px 0 6px}\n"
    "nav a{margin-right:14px}\n"
    ".cols{display:flex;gap:24px;flex-wrap:wrap;align-items:flex-start}\n"
    "table{border-collapse:collapse;font-size:12px}\n"
    "table.facts th{text-align:left;padding:2px 12px 2px 0;font-weight:600;vertical-align:top}\n"
    "table.facts td{padding:2px 16px 2px 0;vertical-align:top}\n"
    "table.sortable th{background:#eef;position:sticky;top:0;padding:3px 6px;"
    "border-bottom:1px solid #99a;white-space:nowrap}\n"
    "table.sortable td{padding:1px 6px;border-bottom:1px solid #eee;white-space:nowrap}\n"
    "td.n{text-align:right;font-variant-numeric:tabular-nums}\n"
    "td.code{font-family:monospace}td.comment{color:#555;white-space:normal;min-width:200px}\n"
    ".scroll{max-height:640px;overflow:auto;border:1px solid #ddd}\n"
    ".note{color:#555;font-size:12px}\n"
    ".js-only{display:none}body[data-script=ok] .js-only{display:inline}\n"
    "body[data-script=ok] table.sortable th{cursor:pointer}\n"
    "th.sorted-up::after{content:' \\25B2'}th.sorted-down::after{content:' \\25BC'}\n"
    "svg.chart{display:block;margin:6px 0}\n";

/* Sorting: click a header to sort by it (numbers by data-v), again to reverse.  The page
 * reads fine without it; when it has run, body[data-script] is "ok". */
static const char script[] =
    "(function(){\n"
    "function key(td,num){return num?parseFloat(td.getAttribute('data-v')):td.textContent;}\n"
    "document.querySelectorAll('table.sortable').forEach(function(t){\n"
    " var hs=t.querySelectorAll('thead th');\n"
    " hs.forEach(function(h,i){h.addEventListener('click',function(){\n"
    "  var num=h.getAttribute('data-sort')==='n',up=!h.classList.contains('sorted-up');\n"
    "  hs.forEach(function(o){o.classList.remove('sorted-up','sorted-down');});\n"
    "  h.classList.add(up?'sorted-up':'sorted-down');\n"
    "  var b=t.tBodies[0],rows=Array.prototype.slice.call(b.rows);\n"
    "  rows.forEach(function(r,k){r._k=k;});\n"
    "  rows.sort(function(x,y){var a=key(x.cells[i],num),c=key(y.cells[i],num);\n"
    "   var d=num?a-c:(a<c?-1:a>c?1:0);return (up?d:-d)||x._k-y._k;});\n"
    "  rows.forEach(function(r){b.appendChild(r);});\n"
    " });});\n"
    "});\n"
    "document.body.setAttribute('data-script','ok');\n"
    "})();\n";

static void page_head(FILE *fp, const char *title)
{
    fprintf(fp, "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
                "<meta name=\"generator\" content=\"tinspect report\">\n<title>");
    esc(fp, title);
    fprintf(fp, "</title>\n<style>\n%s</style>\n</head>\n<body data-script=\"off\">\n<h1>", css);
    esc(fp, title);
    fprintf(fp, "</h1>\n<nav><a href=\"#run\">run</a><a href=\"#bars\">regions and stages</a>"
                "<a href=\"#timeline\">active PEs</a><a href=\"#heatmaps\">per PE</a>"
                "<a href=\"#source\">source</a></nav>\n");
}

static void page_tail(FILE *fp)
{
    fprintf(fp, "<p class=\"note\">Written by tinspect report. Cycles per region and stage "
                "add up each instruction's own cycles (the array's for plural instructions, "
                "the ACU's for singular ones); the two overlap in time, so the sums need not "
                "equal the run. ACU stalls are counted for the whole run only (header).</p>\n");
    fprintf(fp, "<script>\n%s</script>\n</body>\n</html>\n", script);
}

static int timeline_section(FILE *fp, run *const *rs, int nr)
{
    fprintf(fp, "<h2 id=\"timeline\">Active PEs over simulated time</h2>\n");
    double xmax = 0;
    int any = 0;
    for (int i = 0; i < nr; i++)
        if (rs[i]->have_tl) {
            xmax = fmax(xmax, tl_end_ms(rs[i]));
            any = 1;
        }
    if (!any) {
        fprintf(fp, "<p class=\"note\">No timeline: run mp2sim with --timeline T.json and give "
                    "it with --timeline.</p>\n");
        return 0;
    }
    fprintf(fp, "<p class=\"note\">The counter is averaged over %d equal bins of simulated "
                "time; regions are the shaded bands (nested ones in the lower lanes).</p>\n",
            TL_BINS);
    for (int i = 0; i < nr; i++) {
        if (!rs[i]->have_tl)
            continue;
        char t[256];
        snprintf(t, sizeof t, "%s%sactive PEs (of %u)", rs[i]->name, rs[i]->name[0] ? ": " : "",
                 rs[i]->sd->pf.pes);
        if (timeline_chart(fp, rs[i], xmax, t) != 0)
            return -1;
    }
    return 0;
}

static int heat_section(FILE *fp, run *const *rs, int nr)
{
    fprintf(fp, "<h2 id=\"heatmaps\">Per PE</h2>\n<div class=\"cols\">\n");
    int shown = 0;
    for (int i = 0; i < nr; i++)
        if (heatmaps(fp, rs[i], &shown) != 0)
            return -1;
    fprintf(fp, "</div>\n");
    if (!shown)
        fprintf(fp, "<p class=\"note\">No per-PE data: give pwarp's PREFIX.json with --render "
                    "(octree nodes per PE before and after balancing, samples sent) and/or "
                    "mp2sim --pe-stats F.tsv with --pe-stats (PMEM high water and enabled "
                    "cycles per PE).</p>\n");
    return 0;
}

static int write_single(FILE *fp, run *r, const char *title)
{
    page_head(fp, title);
    fprintf(fp, "<h2 id=\"run\">The run</h2>\n");
    run *one[1] = {r};
    header_table(fp, one, 1);
    fprintf(fp, "<h2 id=\"bars\">Where the cycles went</h2>\n");
    if (r->have_stats) {
        fprintf(fp, "<h3>Regions (simulated time between the markers)</h3>\n");
        region_table(fp, r);
    }
    if (single_bars(fp, r->sd, 0) != 0 || single_bars(fp, r->sd, 1) != 0)
        return -1;
    run *rs[1] = {r};
    if (timeline_section(fp, rs, 1) != 0 || heat_section(fp, rs, 1) != 0)
        return -1;
    fprintf(fp, "<h2 id=\"source\">Source view</h2>\n<p class=\"note\">Every instruction of "
                "the trace in program order; the cycles column is coloured by its cycles "
                "(square root of the share of the hottest line).<span class=\"js-only\"> "
                "Click a column header to sort by it.</span></p>\n<div class=\"scroll\">\n");
    source_view(fp, r->sd, "source-table");
    fprintf(fp, "</div>\n");
    page_tail(fp);
    return 0;
}

static int write_diff(FILE *fp, diff_run *d, run *ra, run *rb, const char *title, size_t top)
{
    page_head(fp, title);
    fprintf(fp, "<h2 id=\"run\">The runs</h2>\n");
    int64_t dc = (int64_t)d->B.pf.cycles - (int64_t)d->A.pf.cycles;
    fprintf(fp, "<p><b>B - A: %+lld cycles (%+.6f ms), B/A = %.3f.</b> Aligned by %s: %zu "
                "paired (%zu same text), %zu only in A, %zu only in B.</p>\n",
            (long long)dc, ms_of(&d->B.pf, (double)d->B.pf.cycles) - ms_of(&d->A.pf, (double)d->A.pf.cycles),
            d->A.pf.cycles ? (double)d->B.pf.cycles / (double)d->A.pf.cycles : 0.0,
            d->A.have_trace && d->B.have_trace ? "region, stage and instruction" : "opcode only",
            d->paired, d->same_text, d->A.pf.n - d->paired, d->B.pf.n - d->paired);
    if (d->notes[0]) {
        fprintf(fp, "<pre class=\"note\">");
        esc(fp, d->notes);
        fprintf(fp, "</pre>\n");
    }
    run *two[2] = {ra, rb};
    header_table(fp, two, 2);
    fprintf(fp, "<h2 id=\"bars\">Where the cycles went, A and B</h2>\n");
    if (ra->have_stats || rb->have_stats) {
        fprintf(fp, "<div class=\"cols\">\n");
        run *rr[2] = {ra, rb};
        for (int i = 0; i < 2; i++)
            if (rr[i]->have_stats) {
                fprintf(fp, "<div><h3>%s: regions (simulated time between the markers)</h3>\n",
                        rr[i]->name);
                region_table(fp, rr[i]);
                fprintf(fp, "</div>\n");
            }
        fprintf(fp, "</div>\n");
    }
    if (paired_bars(fp, d, 0) != 0 || paired_bars(fp, d, 1) != 0)
        return -1;
    run *rs[2] = {ra, rb};
    if (timeline_section(fp, rs, 2) != 0 || heat_section(fp, rs, 2) != 0)
        return -1;
    fprintf(fp, "<h2 id=\"source\">The lines that moved most</h2>\n<div class=\"scroll\">\n");
    moved_lines(fp, d, top);
    fprintf(fp, "</div>\n");
    for (int i = 0; i < 2; i++) {
        const side *sd = i ? &d->B : &d->A;
        fprintf(fp, "<details><summary>Source view of %c (%s)</summary>\n<div class=\"scroll\">\n",
                "AB"[i], sd->ppath);
        source_view(fp, sd, i ? "source-b" : "source-a");
        fprintf(fp, "</div>\n</details>\n");
    }
    page_tail(fp);
    return 0;
}

/* The page into OUT by a temporary file renamed into place (never half a report): one run's
 * page when D is NULL, else D's comparison of RA and RB.  MP2_EXIT_OK; MP2_EXIT_INPUT when a
 * section cannot be made of its inputs (and nothing is written); MP2_EXIT_INTERNAL when OUT
 * cannot be opened or committed. */
static int write_report(const char *out, diff_run *d, run *ra, run *rb, const char *title,
                        size_t top)
{
    mp2_outfile o;
    if (mp2_out_open(&o, out) != 0)
        return MP2_EXIT_INTERNAL;
    if ((d ? write_diff(o.fp, d, ra, rb, title, top) : write_single(o.fp, ra, title)) != 0) {
        mp2_out_abort(&o);
        return MP2_EXIT_INPUT;
    }
    return mp2_out_commit(&o) == 0 ? MP2_EXIT_OK : MP2_EXIT_INTERNAL;
}

/* the last component of PATH */
static const char *file_name(const char *path)
{
    const char *slash = strrchr(path, '/');
    return slash ? slash + 1 : path;
}

/* ---- the verb ---- */

static int usage_error(const char *what)
{
    mp2_error("report: %s (expected TRACE PROF | --diff A.prof B.prof, then [--stats S.json] "
              "[--timeline T.json] [--render R.json] [--pe-stats P.tsv] [-b variants for B] "
              "[--title T] [-n N] -o OUT.html; see tinspect --help)", what);
    return MP2_EXIT_INPUT;
}

int tinspect_report(int argc, char **argv)
{
    const char *pos[2] = {NULL, NULL}, *out = NULL, *title = NULL, *topt[2] = {NULL, NULL};
    int npos = 0, diff = 0;
    long top = 50;
    run ra, rb;
    memset(&ra, 0, sizeof ra);
    memset(&rb, 0, sizeof rb);
    ra.name = "";
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        const char **opt = NULL;
        if (strcmp(a, "--diff") == 0) {
            diff = 1;
            continue;
        }
        if (a[0] != '-') {
            if (npos == 2)
                return usage_error("more than two files");
            pos[npos++] = a;
            continue;
        }
        if (!strcmp(a, "-o")) opt = &out;
        else if (!strcmp(a, "--title")) opt = &title;
        else if (!strcmp(a, "--stats") || !strcmp(a, "--stats-a")) opt = &ra.stats_path;
        else if (!strcmp(a, "--timeline") || !strcmp(a, "--timeline-a")) opt = &ra.tl_path;
        else if (!strcmp(a, "--render") || !strcmp(a, "--render-a")) opt = &ra.render_path;
        else if (!strcmp(a, "--pe-stats") || !strcmp(a, "--pe-stats-a")) opt = &ra.pe_path;
        else if (!strcmp(a, "--stats-b")) opt = &rb.stats_path;
        else if (!strcmp(a, "--timeline-b")) opt = &rb.tl_path;
        else if (!strcmp(a, "--render-b")) opt = &rb.render_path;
        else if (!strcmp(a, "--pe-stats-b")) opt = &rb.pe_path;
        else if (!strcmp(a, "--trace-a")) opt = &topt[0];
        else if (!strcmp(a, "--trace-b")) opt = &topt[1];
        else if (!strcmp(a, "-n")) {
            char *end;
            if (!v || (top = strtol(v, &end, 10), *end) || top < 0) {
                mp2_error("report: -n needs a number (0 = all), not '%s'", v ? v : "");
                return MP2_EXIT_INPUT;
            }
            i++;
            continue;
        } else {
            char what[300];
            snprintf(what, sizeof what, "unknown option '%s'", a);
            return usage_error(what);
        }
        if (!v)
            return usage_error("an option lacks its value");
        *opt = v;
        i++;
    }
    if (!out)
        return usage_error("no -o OUT.html");
    if (npos != 2)
        return usage_error(diff ? "--diff needs A.prof B.prof" : "need TRACE PROF");
    if (!diff && (rb.stats_path || rb.tl_path || rb.render_path || rb.pe_path || topt[1]))
        return usage_error("the -b options are for --diff");
    int rc = MP2_EXIT_INPUT;
    char deftitle[1200];
    if (!diff) {
        side sd;
        if (diff_side_open(&sd, pos[1], pos[0]) != 0)
            return MP2_EXIT_INPUT;
        ra.sd = &sd;
        if (load_run(&ra) == 0) {
            snprintf(deftitle, sizeof deftitle, "mp2sim report: %s", file_name(pos[0]));
            rc = write_report(out, NULL, &ra, NULL, title ? title : deftitle, 0);
        }
        free_run(&ra);
        diff_side_close(&sd);
        return rc;
    }
    diff_run d;
    if (diff_open(&d, pos[0], pos[1], topt[0], topt[1], 0, BY_CYCLES) != 0)
        return MP2_EXIT_INPUT;
    ra.name = "A";
    rb.name = "B";
    ra.sd = &d.A;
    rb.sd = &d.B;
    if (load_run(&ra) == 0 && load_run(&rb) == 0) {
        const char *ta = d.A.pf.trace[0] ? d.A.pf.trace : pos[0];
        const char *tb = d.B.pf.trace[0] ? d.B.pf.trace : pos[1];
        snprintf(deftitle, sizeof deftitle, "mp2sim report: A %s vs B %s", file_name(ta),
                 file_name(tb));
        rc = write_report(out, &d, &ra, &rb, title ? title : deftitle, (size_t)top);
    }
    free_run(&ra);
    free_run(&rb);
    diff_close(&d);
    return rc;
}
