/* tinspect.c — the trace inspector: see what a trace contains and, with a profile, where its
 * cycles went.  Verbs: disasm, summary, isa, and the profile verbs (annotate, hot in
 * tools/tinspect_prof.c; diff in tools/tinspect_diff.c). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "mp2/isa.h"
#include "mp2/profile.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "tinspect_args.h"
#include "tinspect_diff.h"

static void usage(FILE *fp)
{
    fprintf(fp,
            "usage: tinspect VERB [options] FILE...\n"
            "\n"
            "verbs:\n"
            "  disasm FILE.trace            numbered listing: pc, source line, labels, unit,\n"
            "                               op class, instruction, source comment\n"
            "  summary [--json] FILE.trace [--profile FILE.prof]\n"
            "                               instruction mix by unit and op class, regions,\n"
            "                               the .pmem image, the .output and .meta keys; with\n"
            "                               a profile also executions, cycles, masked PE-cycles\n"
            "                               and communication (cycles, router rounds,\n"
            "                               conflicts) per unit and class, and the top lines\n"
            "  annotate FILE.trace FILE.prof   the listing with each line's cycles, share of\n"
            "                               the total, SIMD efficiency, masked PE-cycles and\n"
            "                               communication (X-net/router cycles, router rounds,\n"
            "                               conflicts) from an mp2sim --profile\n"
            "  hot FILE.trace FILE.prof [-n N]  the top N lines by cycles and by masked\n"
            "                               PE-cycles\n"
            "  diff A.prof B.prof [-n N] [--by cycles|masked|comm] [--json]\n"
            "       [--trace-a F] [--trace-b F] [--opcode-only]\n"
            "                               where cycles, masked PE-cycles and communication\n"
            "                               moved between two runs (usually of two traces):\n"
            "                               totals, per region, per stage, then the top N\n"
            "                               (default 20, 0 = all) aligned lines by |B-A|.\n"
            "                               Alignment uses the traces the profiles name\n"
            "                               (else --trace-a/-b): each line's region (open\n"
            "                               region markers), stage (its comment's text\n"
            "                               before ':', \"2.3 resample\"; without ':' its\n"
            "                               leading section number, else all of it; no\n"
            "                               comment: the previous line's) and\n"
            "                               disassembly.  One longest common subsequence\n"
            "                               pairs lines of the same region, stage and opcode,\n"
            "                               preferring identical text, then comment, then\n"
            "                               source line; the rest are only in A or in B.\n"
            "                               Without a usable trace: opcode only, with a note\n"
            "  report TRACE PROF [--stats S.json] [--timeline T.json] [--render R.json]\n"
            "       [--pe-stats P.tsv] [--title T] -o OUT.html\n"
            "  report --diff A.prof B.prof [--trace-a F] [--trace-b F] [--stats S.json]\n"
            "       [--stats-b S.json] [--timeline T.json] [--timeline-b T.json]\n"
            "       [--render R.json] [--render-b R.json] [--pe-stats P.tsv]\n"
            "       [--pe-stats-b P.tsv] [-n N] [--title T] -o OUT.html\n"
            "                               one self-contained HTML page (inline SVG and CSS,\n"
            "                               a small inline script that sorts the tables; works\n"
            "                               offline): the run's figures (from the profile and\n"
            "                               mp2sim --stats), cycles and masked PE-cycles per\n"
            "                               region and stage, active PEs over simulated time\n"
            "                               with the regions as bands (mp2sim --timeline),\n"
            "                               per-PE heatmaps (pwarp's PREFIX.json: octree nodes\n"
            "                               before and after balancing, samples sent; mp2sim\n"
            "                               --pe-stats: PMEM high water, enabled cycles) and\n"
            "                               the source view (every line, sortable).  --diff:\n"
            "                               two runs side by side, paired bars, and the top N\n"
            "                               (default 50, 0 = all) lines that moved, aligned as\n"
            "                               by diff; the plain options are A's, -b ones B's\n"
            "  chart bar|line|heatmap [options] [DATA.tsv] -o OUT.svg\n"
            "                               one SVG chart of a tab-separated table (stdin if no\n"
            "                               file; '#' lines skipped).  bar: header \"label<TAB>\n"
            "                               series...\", rows \"category<TAB>values...\";\n"
            "                               --grouped (default), --stacked, or --paired (first\n"
            "                               half of the series run A, second half B; --names\n"
            "                               A,B); --horizontal.  line: header \"x<TAB>series...\",\n"
            "                               rows \"x<TAB>y...\"; --step, --band X0:X1:LABEL\n"
            "                               (repeatable), --ymin/--ymax.  heatmap: rows of\n"
            "                               numbers, row 0 at the top (\"-\": no data);\n"
            "                               --vmin/--vmax, --cell PX, --scale-label.  All:\n"
            "                               --title, --xlabel, --ylabel, --width, --height\n"
            "  imgdiff A.png B.png [--tol N]  compare two grey images: exit 0 if no pixel\n"
            "                               differs by more than N (default 1), else 1\n"
            "  isa [--markdown]             the instruction set reference (from isa.def)\n"
            "  mkpmem OUT.pmem --pes P --bytes B [--fill zero|index|random:SEED]\n"
            "       [--zlib | --lz4 | --cols] [--chunk-pes C] [--single]\n"
            "                               write a PE memory image for a hand-written trace\n"
            "                               and print the .pmem directive that names it;\n"
            "                               chunked (C PEs per chunk, default about 4 MiB;\n"
            "                               --cols: columns of 32 KiB within 64 MiB),\n"
            "                               --cols: LZ4 columns (units of 32 bytes, each\n"
            "                               stored once where a chunk's PEs share it);\n"
            "                               --single: the version 1 single stream\n"
            "  pmem FILE.pmem               what an image holds: a \"content:\" line (PEs,\n"
            "                               bytes per PE, CRC-32 of the memory, of the PE\n"
            "                               registers and of the ACU registers: equal for\n"
            "                               equal contents whatever the form) and a \"form:\"\n"
            "                               line (version, chunks, compression); in columns,\n"
            "                               the chunks' units by kind (stored once, LZ4,\n"
            "                               as they are) and their stored bytes\n"
            "\n"
            "Exit status: 0 ok, 2 bad input (one line: file:line:col: what is wrong).\n");
}

/* ---- disasm ---- */

static int cmd_disasm(int argc, char **argv)
{
    if (argc != 1) {
        mp2_error("disasm: expected one FILE.trace (see tinspect --help)");
        return MP2_EXIT_INPUT;
    }
    mp2_program p;
    if (trace_load(&p, argv[0]) != 0)
        return MP2_EXIT_INPUT;
    printf("; %s: %zu instructions, %zu labels, %zu regions\n", p.path, p.n, p.nlabels,
           p.nnames);
    printf(";%5s %5s  %-6s %-6s  %-34s %s\n", "pc", "line", "unit", "class", "instruction",
           "; source");
    for (uint32_t pc = 0; pc <= p.n; pc++) {
        for (size_t i = 0; i < p.nlabels; i++)
            if (p.labels[i].pc == pc)
                printf("%s:\n", p.labels[i].name);
        if (pc == p.n)
            break;
        const mp2_opinfo *oi = &mp2_ops[p.code[pc].op];
        char buf[256];
        trace_disasm_insn(&p, pc, buf, sizeof buf);
        if (p.comment[pc])
            printf("%6u %5u  %-6s %-6s  %-34s ; %s\n", pc, p.line[pc],
                   mp2_unit_names[oi->unit], mp2_class_names[oi->cls], buf, p.comment[pc]);
        else
            printf("%6u %5u  %-6s %-6s  %s\n", pc, p.line[pc], mp2_unit_names[oi->unit],
                   mp2_class_names[oi->cls], buf);
    }
    trace_free(&p);
    return 0;
}

/* ---- summary ---- */

typedef struct summary {
    uint32_t by_unit[UNIT_COUNT];
    uint32_t by_class[CLASS_COUNT];
    uint32_t by_op[OP_COUNT];
    uint32_t *region_begins;  /* per region name: static 'region' count */
    uint32_t *region_ends;
    uint32_t plural;
    int pmem_ok;              /* image loaded and matches the directive */
    long long pmem_file_bytes;
    mp2_pmem_image img;
} summary;

static void summarize(const mp2_program *p, summary *s)
{
    memset(s, 0, sizeof *s);
    s->region_begins = mp2_calloc(p->nnames + 1, sizeof *s->region_begins);
    s->region_ends = mp2_calloc(p->nnames + 1, sizeof *s->region_ends);
    for (size_t pc = 0; pc < p->n; pc++) {
        const mp2_insn *in = &p->code[pc];
        const mp2_opinfo *oi = &mp2_ops[in->op];
        s->by_unit[oi->unit]++;
        s->by_class[oi->cls]++;
        s->by_op[in->op]++;
        if (isa_is_plural((mp2_opcode)in->op))
            s->plural++;
        if (in->op == OP_region && in->imm < p->nnames)
            s->region_begins[in->imm]++;
        if (in->op == OP_endregion && in->imm < p->nnames)
            s->region_ends[in->imm]++;
    }
}

static int load_image(const mp2_program *p, summary *s)
{
    if (!p->pmem.present)
        return 0;
    if (trace_load_pmem(p, &s->img) != 0)
        return -1;
    char *path = trace_resolve(p, p->pmem.file);
    struct stat st;
    s->pmem_file_bytes = stat(path, &st) == 0 ? (long long)st.st_size : -1;
    free(path);
    s->pmem_ok = 1;
    return 0;
}

static void summary_text(const mp2_program *p, const summary *s)
{
    printf("trace        %s (version %u)\n", p->path, p->version);
    printf("instructions %zu static (%u plural, %zu singular), %zu labels\n", p->n, s->plural,
           p->n - s->plural, p->nlabels);
    if (p->machine_pes || p->machine_pmem)
        printf("machine      needs %u PEs, %u bytes of PMEM per PE\n", p->machine_pes,
               p->machine_pmem);
    printf("\nby unit\n");
    for (int u = 0; u < UNIT_COUNT; u++)
        if (s->by_unit[u])
            printf("  %-7s %7u  %5.1f%%\n", mp2_unit_names[u], s->by_unit[u],
                   100.0 * s->by_unit[u] / (double)(p->n ? p->n : 1));
    printf("\nby op class\n");
    for (int c = 0; c < CLASS_COUNT; c++)
        if (s->by_class[c])
            printf("  %-7s %7u  %5.1f%%  %s\n", mp2_class_names[c], s->by_class[c],
                   100.0 * s->by_class[c] / (double)(p->n ? p->n : 1), mp2_class_descs[c]);
    printf("\nregions\n");
    if (p->nnames == 0)
        printf("  (none)\n");
    for (size_t i = 0; i < p->nnames; i++)
        printf("  %-20s %u begin, %u end markers\n", p->names[i], s->region_begins[i],
               s->region_ends[i]);
    printf("\npmem\n");
    if (!p->pmem.present) {
        printf("  (no .pmem directive: PE memory starts zeroed)\n");
    } else {
        printf("  file         %s (%lld bytes on disk)\n", p->pmem.file, s->pmem_file_bytes);
        printf("  PEs          %u\n", s->img.pes);
        printf("  bytes per PE %u\n", s->img.bytes);
        printf("  image        %llu bytes, CRC-32 0x%08x (matches the directive)\n",
               (unsigned long long)s->img.pes * s->img.bytes, p->pmem.crc32);
    }
    printf("\noutput\n");
    if (!p->output.present)
        printf("  (none)\n");
    else
        printf("  %ux%u %s frame buffer at PMEM address %u, %ux%u pixels per PE\n",
               p->output.width, p->output.height, p->output.type == PIX_F32 ? "f32" : "u8",
               p->output.addr, p->output.tile_w, p->output.tile_h);
    printf("\nmeta\n");
    if (p->nmeta == 0)
        printf("  (none)\n");
    for (size_t i = 0; i < p->nmeta; i++)
        printf("  %-16s %s\n", p->meta[i].key, p->meta[i].value);
}

static void json_counts(const char *key, const uint32_t *v, int n, const char *const *names,
                        int last)
{
    printf("  \"%s\": {", key);
    int first = 1;
    for (int i = 0; i < n; i++) {
        if (!v[i])
            continue;
        printf("%s\"%s\": %u", first ? "" : ", ", names[i], v[i]);
        first = 0;
    }
    printf("}%s\n", last ? "" : ",");
}

static void summary_json(const mp2_program *p, const summary *s)
{
    const char *opnames[OP_COUNT];
    for (int i = 0; i < OP_COUNT; i++)
        opnames[i] = mp2_ops[i].name;
    printf("{\n  \"trace\": ");
    mp2_json_string(stdout, p->path);
    printf(",\n  \"version\": %u,\n", p->version);
    printf("  \"instructions\": %zu,\n  \"plural\": %u,\n  \"singular\": %zu,\n", p->n,
           s->plural, p->n - s->plural);
    printf("  \"labels\": %zu,\n", p->nlabels);
    printf("  \"machine\": {\"pes\": %u, \"pmem\": %u},\n", p->machine_pes, p->machine_pmem);
    json_counts("by_unit", s->by_unit, UNIT_COUNT, mp2_unit_names, 0);
    json_counts("by_class", s->by_class, CLASS_COUNT, mp2_class_names, 0);
    json_counts("by_opcode", s->by_op, OP_COUNT, opnames, 0);
    printf("  \"regions\": [");
    for (size_t i = 0; i < p->nnames; i++) {
        printf("%s{\"name\": ", i ? ", " : "");
        mp2_json_string(stdout, p->names[i]);
        printf(", \"begin\": %u, \"end\": %u}", s->region_begins[i], s->region_ends[i]);
    }
    printf("],\n  \"pmem\": ");
    if (!p->pmem.present) {
        printf("null");
    } else {
        printf("{\"file\": ");
        mp2_json_string(stdout, p->pmem.file);
        printf(", \"file_bytes\": %lld, \"pes\": %u, \"bytes_per_pe\": %u, \"crc32\": "
               "\"0x%08x\"}",
               s->pmem_file_bytes, s->img.pes, s->img.bytes, p->pmem.crc32);
    }
    printf(",\n  \"output\": ");
    if (!p->output.present)
        printf("null");
    else
        printf("{\"width\": %u, \"height\": %u, \"addr\": %u, \"type\": \"%s\", "
               "\"tile\": [%u, %u]}",
               p->output.width, p->output.height, p->output.addr,
               p->output.type == PIX_F32 ? "f32" : "u8", p->output.tile_w, p->output.tile_h);
    printf(",\n  \"meta\": {");
    for (size_t i = 0; i < p->nmeta; i++) {
        printf("%s", i ? ", " : "");
        mp2_json_string(stdout, p->meta[i].key);
        printf(": ");
        mp2_json_string(stdout, p->meta[i].value);
    }
    printf("}\n}\n");
}

/* The dynamic side of summary: with a profile, what each unit and class executed and where
 * the communication went. */
static void summary_profile(const mp2_program *p, const mp2_profile *pf)
{
    mp2_profstat u[UNIT_COUNT], c[CLASS_COUNT];
    memset(u, 0, sizeof u);
    memset(c, 0, sizeof c);
    for (size_t pc = 0; pc < p->n; pc++) {
        const mp2_opinfo *oi = &mp2_ops[p->code[pc].op];
        const mp2_profstat *s = &pf->rows[pc].s;
        mp2_profstat *d[2] = {&u[oi->unit], &c[oi->cls]};
        for (int k = 0; k < 2; k++) {
            d[k]->executions += s->executions;
            d[k]->cycles += s->cycles;
            d[k]->comm += s->comm;
            d[k]->rounds += s->rounds;
            d[k]->conflicts += s->conflicts;
            d[k]->masked += s->masked;
        }
    }
    printf("\nprofile      %llu cycles on %s (%u PEs)\n", (unsigned long long)pf->cycles,
           pf->machine, pf->pes);
    printf("  %-8s %12s %14s %14s %12s %10s %12s\n", "", "executions", "cycles",
           "masked PE-cyc", "comm cycles", "rounds", "conflicts");
    for (int k = 0; k < UNIT_COUNT; k++)
        if (u[k].executions)
            printf("  %-8s %12llu %14llu %14llu %12llu %10llu %12llu\n", mp2_unit_names[k],
                   (unsigned long long)u[k].executions, (unsigned long long)u[k].cycles,
                   (unsigned long long)u[k].masked, (unsigned long long)u[k].comm,
                   (unsigned long long)u[k].rounds, (unsigned long long)u[k].conflicts);
    printf("  by class (communication classes)\n");
    for (int k = 0; k < CLASS_COUNT; k++)
        if (c[k].executions && c[k].comm)
            printf("  %-8s %12llu %14llu %14llu %12llu %10llu %12llu\n", mp2_class_names[k],
                   (unsigned long long)c[k].executions, (unsigned long long)c[k].cycles,
                   (unsigned long long)c[k].masked, (unsigned long long)c[k].comm,
                   (unsigned long long)c[k].rounds, (unsigned long long)c[k].conflicts);
    /* the five instructions with the most communication cycles */
    uint32_t top[5];
    int nt = 0;
    for (uint32_t pc = 0; pc < p->n; pc++) {
        uint64_t v = pf->rows[pc].s.comm;
        if (!v)
            continue;
        int at = nt < 5 ? nt++ : 5;
        while (at > 0 && pf->rows[top[at - 1]].s.comm < v) {
            if (at < 5)
                top[at] = top[at - 1];
            at--;
        }
        if (at < 5)
            top[at] = pc;
    }
    if (nt)
        printf("  most communication\n");
    for (int k = 0; k < nt; k++) {
        char dis[256];
        const mp2_profstat *s = &pf->rows[top[k]].s;
        trace_disasm_insn(p, top[k], dis, sizeof dis);
        printf("  pc %5u line %5u  %10llu comm cycles %8llu rounds %9llu conflicts  %s\n",
               top[k], p->line[top[k]], (unsigned long long)s->comm,
               (unsigned long long)s->rounds, (unsigned long long)s->conflicts, dis);
    }
}

static int cmd_summary(int argc, char **argv)
{
    int json = 0;
    const char *file = NULL, *prof = NULL;
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], "--json") == 0)
            json = 1;
        else if (strcmp(argv[i], "--profile") == 0 && i + 1 < argc)
            prof = argv[++i];
        else if (argv[i][0] == '-' || file) {
            mp2_error("summary: unexpected argument '%s' (see tinspect --help)", argv[i]);
            return MP2_EXIT_INPUT;
        } else
            file = argv[i];
    }
    if (!file) {
        mp2_error("summary: expected FILE.trace (see tinspect --help)");
        return MP2_EXIT_INPUT;
    }
    mp2_program p;
    summary s;
    if (trace_load(&p, file) != 0)
        return MP2_EXIT_INPUT;
    summarize(&p, &s);
    int rc = load_image(&p, &s);
    mp2_profile pf;
    memset(&pf, 0, sizeof pf);
    if (rc == 0 && prof && (prof_read(prof, &pf) != 0 || prof_match_trace(&pf, prof, &p) != 0))
        rc = -1;
    if (rc == 0 && prof && json) {
        mp2_error("summary: --profile is for the text summary (use annotate for the rows)");
        rc = -1;
    }
    if (rc == 0) {
        if (json)
            summary_json(&p, &s);
        else
            summary_text(&p, &s);
        if (prof)
            summary_profile(&p, &pf);
    }
    if (prof)
        prof_free(&pf);
    free(s.region_begins);
    free(s.region_ends);
    pmem_free(&s.img);
    trace_free(&p);
    return rc == 0 ? 0 : MP2_EXIT_INPUT;
}

static int cmd_isa(int argc, char **argv)
{
    if (argc == 1 && strcmp(argv[0], "--markdown") == 0) {
        isa_print_markdown(stdout);
        return 0;
    }
    if (argc != 0) {
        mp2_error("isa: unexpected argument '%s'", argv[0]);
        return MP2_EXIT_INPUT;
    }
    for (int i = 0; i < OP_COUNT; i++)
        printf("%-10s %-5s %-6s %-6s %s\n", mp2_ops[i].name, mp2_ops[i].format,
               mp2_unit_names[mp2_ops[i].unit], mp2_class_names[mp2_ops[i].cls],
               mp2_ops[i].semantics);
    return 0;
}

/* ---- mkpmem ---- */

static int parse_count(const char *opt, const char *v, uint32_t lo, uint32_t hi, uint32_t *out)
{
    uint64_t x;
    if (mp2_parse_u64(v, lo, hi, &x) != 0)
        return mp2_error("mkpmem: %s needs a number from %u to %u (decimal or 0x hex), got '%s'",
                         opt, lo, hi, v ? v : "");
    *out = (uint32_t)x;
    return 0;
}

/* Fill patterns: zero; index (32-bit word w of PE p holds p * 65536 + w); random:SEED
 * (xorshift32 bytes, PE-major). */
static int fill_image(mp2_pmem_image *img, const char *fill)
{
    size_t total = (size_t)img->pes * img->bytes;
    if (strcmp(fill, "zero") == 0)
        return 0;
    if (strcmp(fill, "index") == 0) {
        for (uint32_t p = 0; p < img->pes; p++)
            for (uint32_t b = 0; b < img->bytes; b++) {
                uint32_t w = p * 65536u + b / 4;
                img->data[(size_t)p * img->bytes + b] = (uint8_t)(w >> (8 * (b % 4)));
            }
        return 0;
    }
    if (strncmp(fill, "random:", 7) == 0) {
        uint64_t seed;
        if (mp2_parse_u64(fill + 7, 0, UINT32_MAX, &seed) != 0)
            return mp2_error("mkpmem: bad seed in '%s' (0..%u, decimal or 0x hex)", fill,
                             UINT32_MAX);
        uint32_t x = (uint32_t)seed ? (uint32_t)seed : 1u;
        for (size_t i = 0; i < total; i++) {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            img->data[i] = (uint8_t)(x >> 24);
        }
        return 0;
    }
    return mp2_error("mkpmem: --fill must be zero, index or random:SEED, got '%s'", fill);
}

static int cmd_mkpmem(int argc, char **argv)
{
    const char *out = NULL, *fill = "zero";
    uint32_t pes = 0, bytes = 0, chunk = 0;
    int codec = MP2_PMEM_RAW, single = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--pes") == 0) {
            if (parse_count(a, i + 1 < argc ? argv[++i] : NULL, 1, 1u << 20, &pes) != 0)
                return MP2_EXIT_INPUT;
        } else if (strcmp(a, "--bytes") == 0) {
            if (parse_count(a, i + 1 < argc ? argv[++i] : NULL, 1, 1u << 20, &bytes) != 0)
                return MP2_EXIT_INPUT;
        } else if (strcmp(a, "--fill") == 0 && i + 1 < argc) {
            fill = argv[++i];
        } else if (strcmp(a, "--zlib") == 0) {
            codec = MP2_PMEM_ZLIB;
        } else if (strcmp(a, "--lz4") == 0) {
            codec = MP2_PMEM_LZ4;
        } else if (strcmp(a, "--cols") == 0) {
            codec = MP2_PMEM_COLS;
        } else if (strcmp(a, "--single") == 0) {
            single = 1;
        } else if (strcmp(a, "--chunk-pes") == 0) {
            if (parse_count(a, i + 1 < argc ? argv[++i] : NULL, 1, 1u << 20, &chunk) != 0)
                return MP2_EXIT_INPUT;
        } else if (a[0] != '-' && !out) {
            out = a;
        } else {
            mp2_error("mkpmem: unexpected argument '%s' (see tinspect --help)", a);
            return MP2_EXIT_INPUT;
        }
    }
    if (!out || !pes || !bytes) {
        mp2_error("mkpmem: need OUT.pmem, --pes and --bytes (see tinspect --help)");
        return MP2_EXIT_INPUT;
    }
    if (single && (codec == MP2_PMEM_LZ4 || codec == MP2_PMEM_COLS)) {
        mp2_error("mkpmem: %s is of the chunked form only (not with --single)",
                  codec == MP2_PMEM_LZ4 ? "--lz4" : "--cols");
        return MP2_EXIT_INPUT;
    }
    mp2_pmem_image img = {pes, bytes, NULL, NULL, NULL};
    img.data = mp2_calloc((size_t)pes * bytes, 1);
    int rc = fill_image(&img, fill);
    if (rc == 0)
        rc = mp2_out_check(out);
    if (rc == 0 && single) {
        rc = pmem_write(out, &img, codec | MP2_PMEM_SINGLE);
    } else if (rc == 0) {
        pmem_writer *w = pmem_writer_open(out, pes, bytes, 0, codec, chunk);
        rc = w ? pmem_writer_put(w, 0, pes, img.data, bytes, NULL, NULL, 0, 0) : -1;
        if (rc == 0)
            rc = pmem_writer_close(w, NULL);
        else
            pmem_writer_abort(w);
    }
    if (rc == 0) {
        const char *base = strrchr(out, '/');
        printf(".pmem file=%s pes=%u bytes=%u crc32=0x%08x\n", base ? base + 1 : out, pes,
               bytes, pmem_crc(&img));
    }
    pmem_free(&img);
    return rc == 0 ? 0 : MP2_EXIT_INPUT;
}

/* ---- pmem ---- */

static uint32_t le32(const uint8_t *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static int cmd_pmem(int argc, char **argv)
{
    if (argc != 1) {
        mp2_error("pmem: expected one FILE.pmem (see tinspect --help)");
        return MP2_EXIT_INPUT;
    }
    mp2_pmem_image img;
    if (pmem_read(argv[0], &img) != 0)
        return MP2_EXIT_INPUT;
    printf("content: pes=%u bytes=%u mem_crc32=0x%08x", img.pes, img.bytes, pmem_crc(&img));
    if (img.regs) {
        /* the registers as the file holds them: little-endian, PE-major */
        size_t n = (size_t)img.pes * MP2_NREGS;
        uint8_t *b = mp2_malloc(n * 4);
        for (size_t i = 0; i < n; i++)
            for (int k = 0; k < 4; k++)
                b[4 * i + (size_t)k] = (uint8_t)(img.regs[i] >> (8 * k));
        printf(" regs_crc32=0x%08x", mp2_crc32(b, n * 4));
        for (size_t i = 0; i < MP2_NREGS; i++)
            for (int k = 0; k < 4; k++)
                b[4 * i + (size_t)k] = (uint8_t)(img.acu_regs[i] >> (8 * k));
        printf(" acu_crc32=0x%08x\n", mp2_crc32(b, MP2_NREGS * 4));
        free(b);
    } else {
        printf(" regs=none\n");
    }
    pmem_free(&img);
    /* the form, from the header (pmem_read has checked it) */
    FILE *fp = fopen(argv[0], "rb");
    uint8_t h[32];
    if (!fp || fread(h, 1, sizeof h, fp) != sizeof h) {
        if (fp)
            fclose(fp);
        mp2_error("%s: read error", argv[0]);
        return MP2_EXIT_INPUT;
    }
    fclose(fp);
    uint32_t flags = le32(h + 20);
    const char *codec = (flags & MP2_PMEM_F_ZLIB)   ? "zlib"
                        : (flags & MP2_PMEM_F_ZSTD) ? "zstd"
                        : (flags & MP2_PMEM_F_COLS) ? "lz4 columns"
                        : (flags & MP2_PMEM_F_LZ4)  ? "lz4"
                                                    : "stored";
    if (le32(h + 8) == MP2_PMEM_VERSION_CHUNKED)
        printf("form: version 2, %u chunks of %u PEs, %s\n", le32(h + 28), le32(h + 24), codec);
    else
        printf("form: version 1, one stream, %s\n", codec);
    if (flags & MP2_PMEM_F_COLS) {
        uint64_t n[3], b[3];
        if (pmem_column_kinds(argv[0], n, b) != 0)
            return MP2_EXIT_INPUT;
        printf("units of the chunks: %llu stored once (%llu bytes), %llu columns in LZ4 "
               "(%llu bytes), %llu columns as they are (%llu bytes)\n",
               (unsigned long long)n[0], (unsigned long long)b[0], (unsigned long long)n[1],
               (unsigned long long)b[1], (unsigned long long)n[2], (unsigned long long)b[2]);
    }
    return 0;
}

/* ---- imgdiff ---- */

int tinspect_two_files(int argc, char **argv, const char *opt, int64_t lo, int64_t hi,
                       long *val, const char *files[2], const char **bad)
{
    int nf = 0;
    *bad = NULL;
    for (int i = 0; i < argc; i++) {
        if (strcmp(argv[i], opt) == 0 && i + 1 < argc) {
            int64_t v;
            if (mp2_parse_i64(argv[++i], lo, hi, &v) != 0) {
                *bad = argv[i];
                return ARGS_BAD_VALUE;
            }
            *val = (long)v;
        } else if (nf < 2 && argv[i][0] != '-') {
            files[nf++] = argv[i];
        } else {
            *bad = argv[i];
            return ARGS_UNEXPECTED;
        }
    }
    return nf == 2 ? 0 : ARGS_COUNT;
}

static int cmd_imgdiff(int argc, char **argv)
{
    long tol = 1;
    const char *f[2] = {NULL, NULL}, *bad;
    switch (tinspect_two_files(argc, argv, "--tol", 0, 255, &tol, f, &bad)) {
    case 0:
        break;
    case ARGS_BAD_VALUE:
        mp2_error("imgdiff: --tol needs 0..255, got '%s'", bad);
        return MP2_EXIT_INPUT;
    case ARGS_UNEXPECTED:
        mp2_error("imgdiff: unexpected argument '%s' (see tinspect --help)", bad);
        return MP2_EXIT_INPUT;
    default:
        mp2_error("imgdiff: expected two PNG files (see tinspect --help)");
        return MP2_EXIT_INPUT;
    }
    uint8_t *a = NULL, *b = NULL;
    uint32_t aw, ah, bw, bh;
    int rc = MP2_EXIT_INPUT;
    if (mp2_png_read_gray8(f[0], &a, &aw, &ah) != 0 || mp2_png_read_gray8(f[1], &b, &bw, &bh) != 0)
        goto out;
    if (aw != bw || ah != bh) {
        mp2_error("imgdiff: %s is %ux%u but %s is %ux%u", f[0], aw, ah, f[1], bw, bh);
        goto out;
    }
    size_t n = (size_t)aw * ah, ndiff = 0;
    int maxd = 0, mx = 0, my = 0;
    for (size_t i = 0; i < n; i++) {
        int d = abs((int)a[i] - (int)b[i]);
        if (d)
            ndiff++;
        if (d > maxd)
            maxd = d, mx = (int)(i % aw), my = (int)(i / aw);
    }
    printf("%s vs %s: %ux%u, max |a-b| = %d", f[0], f[1], aw, ah, maxd);
    if (maxd)
        printf(" (first at %d,%d: %d vs %d)", mx, my, a[(size_t)my * aw + (size_t)mx],
               b[(size_t)my * aw + (size_t)mx]);
    printf(", %zu of %zu pixels differ: %s\n", ndiff, n, maxd <= tol ? "within tolerance" : "DIFFERENT");
    rc = maxd <= tol ? 0 : 1;
out:
    free(a);
    free(b);
    return rc;
}

typedef struct verb {
    const char *name;
    int (*fn)(int argc, char **argv);
} verb;

static const verb verbs[] = {
    {"disasm", cmd_disasm},
    {"summary", cmd_summary},
    {"isa", cmd_isa},
    {"mkpmem", cmd_mkpmem},
    {"pmem", cmd_pmem},
    {"imgdiff", cmd_imgdiff},
    {"annotate", NULL},
    {"hot", NULL},
    {"diff", NULL},
    {"report", NULL},
    {"chart", NULL},
};

int main(int argc, char **argv)
{
    mp2_set_progname("tinspect");
    if (argc < 2) {
        usage(stderr);
        return MP2_EXIT_INPUT;
    }
    if (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0 ||
        strcmp(argv[1], "help") == 0) {
        usage(stdout);
        return mp2_stdout_check() == 0 ? 0 : MP2_EXIT_INTERNAL;
    }
    for (size_t i = 0; i < sizeof verbs / sizeof verbs[0]; i++)
        if (strcmp(argv[1], verbs[i].name) == 0) {
            for (int j = 2; j < argc; j++)
                if (strcmp(argv[j], "--help") == 0) {
                    usage(stdout);
                    return mp2_stdout_check() == 0 ? 0 : MP2_EXIT_INTERNAL;
                }
            /* the profile verbs take the verb as argv[0] */
            int rc = verbs[i].fn ? verbs[i].fn(argc - 2, argv + 2)
                     : strcmp(argv[1], "annotate") == 0 ? tinspect_annotate(argc - 1, argv + 1)
                     : strcmp(argv[1], "hot") == 0      ? tinspect_hot(argc - 1, argv + 1)
                     : strcmp(argv[1], "report") == 0   ? tinspect_report(argc - 1, argv + 1)
                     : strcmp(argv[1], "chart") == 0    ? tinspect_chart(argc - 1, argv + 1)
                                                        : tinspect_diff(argc - 1, argv + 1);
            if (mp2_stdout_check() != 0)
                return MP2_EXIT_INTERNAL;
            return rc;
        }
    mp2_error("unknown verb '%s' (see tinspect --help)", argv[1]);
    return MP2_EXIT_INPUT;
}
