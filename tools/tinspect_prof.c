/* tinspect_prof.c — the inspector's profile verbs: `annotate FILE.trace FILE.prof` (the
 * listing with each instruction's cycles, share of the run, SIMD efficiency, masked PE-cycles
 * and communication) and `hot FILE.trace FILE.prof [-n N]` (the top N instructions by cycles
 * and by masked PE-cycles).  The profile format is in mp2/profile.h. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/profile.h"
#include "mp2/trace.h"
#include "mp2/util.h"
#include "tinspect_args.h"

/* Check that a profile was taken of this trace: same instruction count, same opcode at
 * every pc.  One message and -1 if not. */
int prof_match_trace(const mp2_profile *pf, const char *ppath, const mp2_program *p)
{
    if (pf->n != p->n)
        return mp2_error("%s: profile has %zu instructions, trace %s has %zu", ppath, pf->n,
                         p->path, p->n);
    for (size_t pc = 0; pc < p->n; pc++)
        if (strcmp(pf->rows[pc].opcode, mp2_ops[p->code[pc].op].name) != 0)
            return mp2_error("%s: pc %zu is %s in the profile but %s in %s", ppath, pc,
                             pf->rows[pc].opcode, mp2_ops[p->code[pc].op].name, p->path);
    return 0;
}

/* Load a trace and its profile and check that they belong together. */
static int load_pair(const char *tpath, const char *ppath, mp2_program *p, mp2_profile *pf)
{
    if (trace_load(p, tpath) != 0)
        return -1;
    if (prof_read(ppath, pf) != 0) {
        trace_free(p);
        return -1;
    }
    if (prof_match_trace(pf, ppath, p) != 0) {
        prof_free(pf);
        trace_free(p);
        return -1;
    }
    return 0;
}

static double share(uint64_t c, uint64_t total)
{
    return total ? 100.0 * (double)c / (double)total : 0.0;
}

/* SIMD efficiency of one instruction as text ("-" for singular ones). */
static const char *eff_text(const mp2_program *p, const mp2_profile *pf, size_t pc, char *buf,
                            size_t size)
{
    const mp2_profstat *s = &pf->rows[pc].s;
    if (!isa_is_plural((mp2_opcode)p->code[pc].op) || s->executions == 0)
        return "-";
    snprintf(buf, size, "%.3f",
             (double)s->active_sum / ((double)s->executions * (double)pf->pes));
    return buf;
}

int tinspect_annotate(int argc, char **argv)
{
    if (argc != 3) {
        mp2_error("annotate: expected FILE.trace FILE.prof");
        return MP2_EXIT_INPUT;
    }
    mp2_program p;
    mp2_profile pf;
    if (load_pair(argv[1], argv[2], &p, &pf) != 0)
        return MP2_EXIT_INPUT;
    uint64_t sum = 0, masked = 0;
    for (size_t pc = 0; pc < p.n; pc++) {
        sum += pf.rows[pc].s.cycles;
        masked += pf.rows[pc].s.masked;
    }
    printf("; %s on %s (%u PEs): %llu cycles (%.6f ms); share = cycles / run cycles (ACU "
           "and array overlap, so shares need not add up to 100%%)\n",
           p.path, pf.machine, pf.pes, (unsigned long long)pf.cycles,
           pf.clock_mhz > 0 ? (double)pf.cycles / pf.clock_mhz * 1e-3 : 0.0);
    printf(";%5s %5s %10s %12s %6s %6s %14s %10s %7s %9s  %s\n", "pc", "line", "execs",
           "cycles", "share", "SIMD", "masked", "comm", "rounds", "conflicts", "instruction");
    for (uint32_t pc = 0; pc <= p.n; pc++) {
        for (size_t i = 0; i < p.nlabels; i++)
            if (p.labels[i].pc == pc)
                printf("%s:\n", p.labels[i].name);
        if (pc == p.n)
            break;
        const mp2_profstat *s = &pf.rows[pc].s;
        char dis[256], eb[16];
        trace_disasm_insn(&p, pc, dis, sizeof dis);
        printf("%6u %5u %10llu %12llu %5.1f%% %6s %14llu %10llu %7llu %9llu  %s%s%s\n", pc,
               p.line[pc], (unsigned long long)s->executions, (unsigned long long)s->cycles,
               share(s->cycles, pf.cycles), eff_text(&p, &pf, pc, eb, sizeof eb),
               (unsigned long long)s->masked, (unsigned long long)s->comm,
               (unsigned long long)s->rounds, (unsigned long long)s->conflicts, dis, p.comment[pc] ? "  ; " : "",
               p.comment[pc] ? p.comment[pc] : "");
    }
    printf("; total: %llu instruction cycles, %llu masked PE-cycles\n",
           (unsigned long long)sum, (unsigned long long)masked);
    prof_free(&pf);
    trace_free(&p);
    return MP2_EXIT_OK;
}

static const mp2_profile *sort_pf;
static int sort_masked;

static int by_cost(const void *a, const void *b)
{
    const mp2_profstat *x = &sort_pf->rows[*(const uint32_t *)a].s;
    const mp2_profstat *y = &sort_pf->rows[*(const uint32_t *)b].s;
    uint64_t vx = sort_masked ? x->masked : x->cycles, vy = sort_masked ? y->masked : y->cycles;
    if (vx != vy)
        return vx < vy ? 1 : -1;
    uint32_t px = *(const uint32_t *)a, py = *(const uint32_t *)b;
    return px < py ? -1 : px > py;
}

static void print_top(const mp2_program *p, const mp2_profile *pf, uint32_t *order, size_t n,
                      int masked, const char *title)
{
    sort_pf = pf;
    sort_masked = masked;
    qsort(order, p->n, sizeof *order, by_cost);
    uint64_t total = 0;
    for (size_t pc = 0; pc < p->n; pc++)
        total += masked ? pf->rows[pc].s.masked : pf->rows[pc].s.cycles;
    printf("%s\n", title);
    printf("%4s %14s %6s %6s %5s %6s  %s\n", "rank", masked ? "masked" : "cycles", "share",
           "SIMD", "line", "pc", "instruction");
    for (size_t i = 0; i < n && i < p->n; i++) {
        uint32_t pc = order[i];
        const mp2_profstat *s = &pf->rows[pc].s;
        uint64_t v = masked ? s->masked : s->cycles;
        if (v == 0)
            break;
        char dis[256], eb[16];
        trace_disasm_insn(p, pc, dis, sizeof dis);
        printf("%4zu %14llu %5.1f%% %6s %5u %6u  %s%s%s\n", i + 1, (unsigned long long)v,
               share(v, masked ? total : pf->cycles), eff_text(p, pf, pc, eb, sizeof eb),
               p->line[pc], pc, dis, p->comment[pc] ? "  ; " : "",
               p->comment[pc] ? p->comment[pc] : "");
    }
}

int tinspect_hot(int argc, char **argv)
{
    const char *files[2] = {NULL, NULL}, *bad;
    long top = 10;
    switch (tinspect_two_files(argc - 1, argv + 1, "-n", 1, INT32_MAX, &top, files, &bad)) {
    case 0:
        break;
    case ARGS_BAD_VALUE:
        mp2_error("hot: -n needs a positive number, not '%s'", bad);
        return MP2_EXIT_INPUT;
    default:
        mp2_error("hot: expected FILE.trace FILE.prof [-n N]");
        return MP2_EXIT_INPUT;
    }
    mp2_program p;
    mp2_profile pf;
    if (load_pair(files[0], files[1], &p, &pf) != 0)
        return MP2_EXIT_INPUT;
    uint32_t *order = mp2_malloc((p.n ? p.n : 1) * sizeof *order);
    for (uint32_t pc = 0; pc < p.n; pc++)
        order[pc] = pc;
    printf("%s on %s (%u PEs): %llu cycles\n", p.path, pf.machine, pf.pes,
           (unsigned long long)pf.cycles);
    print_top(&p, &pf, order, (size_t)top, 0, "\nby cycles (share of the run):");
    for (uint32_t pc = 0; pc < p.n; pc++)
        order[pc] = pc;
    print_top(&p, &pf, order, (size_t)top, 1, "\nby masked PE-cycles (share of all masked):");
    free(order);
    prof_free(&pf);
    trace_free(&p);
    return MP2_EXIT_OK;
}
