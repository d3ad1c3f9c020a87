/* sim.c — the machine put together: the dispatch table generated from isa.def, the ACU and
 * array agents, the broadcast queue between them, region markers, and the end of a run.
 * See mp2/sim.h for the execution and timing model. */
#include "mp2/sim.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mp2/util.h"
#include "engine.h"

const mp2_exec_fn mp2_exec[OP_COUNT] = {
#define ISA(name, fmt, unit, cls, sem) [OP_##name] = MP2_EXEC_NAME(unit, name),
#include "mp2/isa.def"
};

enum { EV_ACU, EV_ARRAY };

/* ---- setup ---- */

int sim_check_program(const mp2_machine *m, const mp2_program *p)
{
    const char *f = p->path ? p->path : "trace";
    if (p->machine_pes && p->machine_pes != m->pes)
        return mp2_error("%s:%u: trace is written for %u PEs; machine %s has %u", f,
                         p->machine_line, p->machine_pes, m->name, m->pes);
    if (p->machine_pmem > m->pmem_bytes)
        return mp2_error("%s:%u: trace needs %u bytes of PMEM per PE; machine %s has %u", f,
                         p->machine_line, p->machine_pmem, m->name, m->pmem_bytes);
    if (p->pmem.present) {
        if (p->pmem.pes != m->pes)
            return mp2_error("%s:%u: .pmem image holds %u PEs; machine %s has %u", f,
                             p->pmem.line, p->pmem.pes, m->name, m->pes);
        if (p->pmem.bytes > m->pmem_bytes)
            return mp2_error("%s:%u: .pmem image has %u bytes per PE; machine %s has %u", f,
                             p->pmem.line, p->pmem.bytes, m->name, m->pmem_bytes);
    }
    if (p->output.present) {
        const mp2_output *o = &p->output;
        uint32_t px = o->type == PIX_F32 ? 4 : 1;
        if (o->tile_w == 0 || o->tile_h == 0 || o->width == 0 || o->height == 0)
            return mp2_error("%s:%u: .output has an empty size or tile", f, o->line);
        uint64_t sx = o->stride_x ? o->stride_x : 1, sy = o->stride_y ? o->stride_y : 1;
        if ((uint64_t)((o->width - 1) / o->tile_w) * sx >= m->nxproc ||
            (uint64_t)((o->height - 1) / o->tile_h) * sy >= m->nyproc)
            return mp2_error("%s:%u: .output %ux%u in %ux%u tiles (PE stride %llux%llu) needs "
                             "more than the %ux%u PE grid", f, o->line, o->width, o->height,
                             o->tile_w, o->tile_h, (unsigned long long)sx,
                             (unsigned long long)sy, m->nxproc, m->nyproc);
        if ((uint64_t)o->addr + (uint64_t)o->tile_w * o->tile_h * px > m->pmem_bytes)
            return mp2_error("%s:%u: .output tile at address %u does not fit in %u bytes of "
                             "PMEM", f, o->line, o->addr, m->pmem_bytes);
    }
    for (size_t pc = 0; pc < p->n; pc++) {
        const mp2_insn *in = &p->code[pc];
        uint32_t line = p->line ? p->line[pc] : 0;
        if (isa_check(in) != 0 || in->op >= OP_COUNT)
            return mp2_error("%s:%u: malformed instruction at pc %zu", f, line, pc);
        const char *fmt = mp2_ops[in->op].format;
        unsigned slot = 0;
        for (const char *k = fmt; *k; k++) {
            if (*k == 'r' && in->a[slot] >= m->regs)
                return mp2_error("%s:%u: %s uses r%u; machine %s has %u PE registers", f,
                                 line, mp2_ops[in->op].name, in->a[slot], m->name, m->regs);
            if (isa_slot_kind(*k))
                slot++;
        }
        char ik = isa_imm_kind((mp2_opcode)in->op);
        if (ik == 'l' && in->imm > p->n)
            return mp2_error("%s:%u: branch target %u is outside the program", f, line,
                             in->imm);
        if ((in->op == OP_xget || in->op == OP_xgetc) && in->imm > MP2_XNET_MAX_DIST)
            return mp2_error("%s:%u: %s distance %d: must be 0..%d steps (for the other way "
                             "use the opposite direction)", f, line, mp2_ops[in->op].name,
                             (int32_t)in->imm, MP2_XNET_MAX_DIST);
        if (ik == 'n' && in->imm >= p->nnames)
            return mp2_error("%s:%u: region name #%u is not defined", f, line, in->imm);
    }
    return 0;
}

/* The image's bytes as they are decoded, into PE memory: an image in columns unit by unit
 * (a column straight into its slab where it can), any other as a stream. */
static void image_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    pe_load_put(ctx, off, data, n);
}

static void image_same(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v,
                       uint32_t w)
{
    pe_load_same(ctx, p, n, a, v, w);
}

static uint8_t *image_place(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    return pe_load_place(ctx, p, n, a, w);
}

static void image_col(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d,
                      uint32_t w)
{
    pe_load_column(ctx, p, n, a, d, w);
}

static void image_reserve(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    pe_load_reserve(ctx, p, n, a, w);
}

static void image_ready(void *ctx, unsigned threads)
{
    pe_load_ready(ctx, threads);
}

int sim_stream_image(mp2_sim *s, unsigned threads)
{
    const mp2_program *p = s->prog;
    MP2_ASSERT(p->pmem.present && (uint64_t)s->pe.base + s->pe.pes <= p->pmem.pes &&
               p->pmem.bytes <= s->pe.pmem_bytes);
    pe_loader ld;
    pe_load_begin(&ld, &s->pe, 0, s->pe.pes, p->pmem.bytes);
    const pmem_units units = {&ld,       image_sink,    image_same, image_place,
                              image_col, image_reserve, threads, image_ready};
    if (trace_load_pmem_units(p, s->pe.base, s->pe.base + s->pe.pes, &units) != 0)
        return -1;
    s->st.pmem_image_bytes = p->pmem.bytes;
    return 0;
}

static int init_part(mp2_sim *s, const mp2_machine *m, const mp2_program *p,
                     const mp2_pmem_image *img, int timeline, uint32_t base, uint32_t pes);

/* One more than the highest PE register the program names (what its instructions can
 * touch; a .pmem image holds memory only). */
static unsigned program_regs(const mp2_program *p)
{
    unsigned n = 0;
    for (size_t pc = 0; pc < p->n; pc++) {
        const mp2_insn *in = &p->code[pc];
        unsigned slot = 0;
        for (const char *k = mp2_ops[in->op].format; *k; k++) {
            if (*k == 'r' && in->a[slot] + 1u > n)
                n = in->a[slot] + 1u;
            if (isa_slot_kind(*k))
                slot++;
        }
    }
    return n;
}

int sim_init(mp2_sim *s, const mp2_machine *m, const mp2_program *p, const mp2_pmem_image *img,
             int timeline)
{
    return init_part(s, m, p, img, timeline, 0, m->pes);
}

int sim_init_range(mp2_sim *s, const mp2_machine *m, const mp2_program *p, int timeline,
                   uint32_t base, uint32_t pes)
{
    MP2_ASSERT(pes > 0 && pes % m->nxproc == 0 && base % m->nxproc == 0 && base + pes <= m->pes);
    return init_part(s, m, p, NULL, timeline, base, pes);
}

static int init_part(mp2_sim *s, const mp2_machine *m, const mp2_program *p,
                     const mp2_pmem_image *img, int timeline, uint32_t base, uint32_t pes)
{
    memset(s, 0, sizeof *s);
    if (sim_check_program(m, p) != 0)
        return -1;
    if (img) {
        if (img->pes != m->pes)
            return mp2_error("%s: PE memory image holds %u PEs; machine %s has %u",
                             p->path ? p->path : "trace", img->pes, m->name, m->pes);
        if (img->bytes > m->pmem_bytes)
            return mp2_error("%s: PE memory image has %u bytes per PE; machine %s has %u",
                             p->path ? p->path : "trace", img->bytes, m->name, m->pmem_bytes);
    }
    /* What the trace declares it needs (.machine pmem=, the image), every unit of it
     * materialised, the registers and the per-PE state must fit in the host's memory (units
     * are materialised only when PEs differ in them, so the machine's whole pmem_bytes is not
     * what it costs). */
    uint32_t cap = p->machine_pmem;
    if (img && img->bytes > cap)
        cap = img->bytes;
    if (!img && p->pmem.present && p->pmem.bytes > cap)
        cap = p->pmem.bytes; /* streamed in by sim_stream_image */
    /* the most PE memory can take: every unit of the declared bytes materialised (rounded
     * up as a host layout would be) */
    uint32_t laid_cap = (cap + 255) / 256 * 256;
    laid_cap = laid_cap < 256 ? 256 : laid_cap > m->pmem_bytes ? m->pmem_bytes : laid_cap;
    const uint64_t laid = ((uint64_t)laid_cap + 63) / 64 * 64 + 64;
    long pages = sysconf(_SC_PHYS_PAGES), psize = sysconf(_SC_PAGESIZE);
    uint64_t need = (uint64_t)pes * (laid + 4ull * MP2_NREGS * 2 + 16);
    if (pages > 0 && psize > 0 && need > (uint64_t)pages * (uint64_t)psize)
        return mp2_error("machine %s: %u PEs x %u bytes of PMEM need %.1f GiB; this host has "
                         "%.1f GiB of memory", m->name, pes, laid_cap,
                         (double)need / (1u << 30),
                         (double)pages * (double)psize / (1u << 30));
    if (!(m->array_sustain >= 1))
        return mp2_error("machine %s: array.sustain must be at least 1", m->name);
    s->m = m;
    for (int c = 0; c < CLASS_COUNT; c++)
        s->pe_cost[c] = m->array_sustain == 1 ? m->cost[c]
                                               : (uint64_t)(m->cost[c] * m->array_sustain + 0.5);
    s->prog = p;
    ev_init(&s->evq);
    pe_init_range(&s->pe, m, base, pes);
    pe_regs_used(&s->pe, program_regs(p));
    if (img) {
        pe_load_image(&s->pe, img->data, img->pes, img->bytes);
        s->st.pmem_image_bytes = img->bytes;
    }
    s->net = pes == m->pes ? net_new(m) : NULL;
    stats_init(&s->st, (uint32_t)p->n, (uint32_t)p->nnames);
    if (img)
        s->st.pmem_image_bytes = img->bytes;
    s->st.tl_on = timeline;
    s->qcap = m->bcast_queue + 16;
    s->q = mp2_malloc(s->qcap * sizeof *s->q);
    s->ropen = mp2_malloc(MP2_REGION_DEPTH * sizeof *s->ropen);
    s->ris_open = mp2_calloc(p->nnames ? p->nnames : 1, 1);
    s->rtime = mp2_malloc(MP2_REGION_DEPTH * sizeof *s->rtime);
    s->eng = eng_new(s);
    return 0;
}

void sim_free(mp2_sim *s)
{
    if (!s->m)
        return;
    free(s->pe_work);
    free(s->progress);
    ev_free(&s->evq);
    pe_free(&s->pe);
    net_free(s->net);
    stats_free(&s->st);
    free(s->q);
    free(s->ropen);
    free(s->ris_open);
    free(s->rtime);
    eng_free(s->eng);
    memset(s, 0, sizeof *s);
}

/* ---- per-PE work and progress ---- */

void sim_track_pe_work(mp2_sim *s)
{
    if (!s->pe_work)
        s->pe_work = mp2_calloc(s->pe.pes ? s->pe.pes : 1, sizeof *s->pe_work);
}

/* Credit the pending plural cycles (plus extra) to the PEs enabled now. */
static void work_flush(mp2_sim *s, uint64_t extra)
{
    uint64_t c = s->work_pending + extra;
    s->work_pending = 0;
    if (!c)
        return;
    const uint32_t *m = s->pe.mask;
    uint64_t *w = s->pe_work;
    for (uint32_t p = 0; p < s->pe.pes; p++)
        w[p] += c & (uint64_t)(int64_t)(int32_t)m[p];
}

typedef struct mp2_progress {
    double period, t0, next;
    uint32_t count;
    int always, shown;
} mp2_progress;

enum { PROGRESS_EVERY = 2048 };

static double host_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

void sim_progress_on(mp2_sim *s, double period, int always)
{
    if (!s->progress)
        s->progress = mp2_calloc(1, sizeof *s->progress);
    mp2_progress *pg = s->progress;
    pg->period = period > 0 ? period : 0.25;
    pg->t0 = host_now();
    pg->next = pg->t0 + pg->period;
    pg->always = always;
}

static void progress_line(mp2_sim *s, uint64_t t, double now, const char *end)
{
    mp2_progress *pg = s->progress;
    double host = now - pg->t0;
    const char *region = s->nrtime ? s->prog->names[s->rtime[s->nrtime - 1].region] : "-";
    double pei = host > 0 ? (double)s->st.plural * s->m->pes / host : 0;
    fprintf(stderr, "\rmp2sim: %.3f ms simulated, region %.24s, %.3g PE-instructions/s, "
                    "%.1f s host%s",
            (double)t * machine_cycle_seconds(s->m) * 1e3, region, pei, host, end);
    fflush(stderr);
    pg->shown = 1;
}

static void progress_tick(mp2_sim *s, uint64_t t)
{
    mp2_progress *pg = s->progress;
    if (++pg->count < PROGRESS_EVERY)
        return;
    pg->count = 0;
    double now = host_now();
    if (now < pg->next)
        return;
    pg->next = now + pg->period;
    progress_line(s, t, now, "   ");
}

/* ---- the broadcast queue ---- */

static void q_push(mp2_sim *s, const mp2_qent *e)
{
    if (s->qlen == s->qcap) {
        uint32_t ncap = s->qcap * 2;
        mp2_qent *nq = mp2_malloc(ncap * sizeof *nq);
        for (uint32_t i = 0; i < s->qlen; i++)
            nq[i] = s->q[(s->qhead + i) % s->qcap];
        free(s->q);
        s->q = nq;
        s->qcap = ncap;
        s->qhead = 0;
    }
    s->q[(s->qhead + s->qlen) % s->qcap] = *e;
    s->qlen++;
    if (e->kind == Q_PLURAL)
        s->qplural++;
}

static mp2_qent q_pop(mp2_sim *s)
{
    mp2_qent e = s->q[s->qhead];
    s->qhead = (s->qhead + 1) % s->qcap;
    s->qlen--;
    if (e.kind == Q_PLURAL)
        s->qplural--;
    return e;
}

/* ---- regions, time side ---- */

static void region_begin_at(mp2_sim *s, uint64_t t, uint32_t r)
{
    mp2_rframe *f = &s->rtime[s->nrtime++];
    f->region = r;
    f->begin = t;
    f->child = 0;
    f->traced = (uint32_t)stats_tl_begin(&s->st, t, r);
    s->st.region[r].entries++;
}

static void region_end_at(mp2_sim *s, uint64_t t)
{
    mp2_rframe *f = &s->rtime[--s->nrtime];
    uint64_t dur = t - f->begin;
    mp2_regionstat *rs = &s->st.region[f->region];
    rs->incl_cycles += dur;
    rs->excl_cycles += dur - f->child;
    if (s->nrtime > 0)
        s->rtime[s->nrtime - 1].child += dur;
    if (f->traced)
        stats_tl_end(&s->st, t, f->region);
}

/* ---- the run's end ---- */

static void finish(mp2_sim *s, uint64_t t)
{
    s->st.halt_wait += t - s->acu.halt_time;
    while (s->nrtime > 0) {
        s->st.unclosed_regions++;
        region_end_at(s, t);
    }
    s->st.cycles = t;
    s->acu.state = ACU_DONE;
    s->done = 1;
}

/* ---- the array agent ---- */

/* If idle, take the next plural instruction (passing markers at the current time). */
static void array_kick(mp2_sim *s, uint64_t t)
{
    if (s->array_busy)
        return;
    while (s->qlen > 0) {
        mp2_qent e = q_pop(s);
        if (e.kind == Q_BEGIN) {
            region_begin_at(s, t, e.active);
            continue;
        }
        if (e.kind == Q_END) {
            region_end_at(s, t);
            continue;
        }
        s->array_busy = 1;
        s->cur = e;
        stats_tl_active(&s->st, t, e.active);
        ev_push(&s->evq, t + e.cycles, EV_ARRAY, 0);
        if (s->acu.state == ACU_WAIT_QUEUE) {
            s->st.stall_queue += t - s->acu.block_time;
            s->acu.state = ACU_RUN;
            ev_push(&s->evq, t, EV_ACU, 0);
        }
        return;
    }
    if (s->acu.state == ACU_HALTED)
        finish(s, t > s->acu.halt_time ? t : s->acu.halt_time);
}

static void array_done(mp2_sim *s, uint64_t t)
{
    s->array_busy = 0;
    s->st.array_busy += s->cur.cycles;
    if (s->cur.wake_acu) {
        uint64_t resume = t > s->acu.result_ready ? t : s->acu.result_ready;
        s->st.stall_result += resume - s->acu.result_ready;
        s->acu.state = ACU_RUN;
        ev_push(&s->evq, resume, EV_ACU, 0);
    }
    array_kick(s, t);
}

/* ---- the ACU agent ---- */

/* Counters of one executed plural instruction (at issue, or for the instructions the
 * blocked engine held, when it has executed them; the region stack is the same then). */
void sim_account_plural(mp2_sim *s, uint32_t pc, const mp2_insn *in, uint64_t cycles,
                        uint32_t active, const mp2_netstats *before)
{
    mp2_stats *st = &s->st;
    const uint32_t P = s->m->pes;
    const mp2_opinfo *oi = &mp2_ops[in->op];
    uint64_t masked = cycles * (uint64_t)(P - active);
    uint64_t comm = 0;
    mp2_pcstat *ps = &st->pc[pc];
    if (before) {
        comm = (st->net.xnet_cycles - before->xnet_cycles) +
               (st->net.router_cycles - before->router_cycles) +
               (st->net.reduce_cycles - before->reduce_cycles);
        ps->rounds += st->net.router_rounds - before->router_rounds;
        ps->conflicts += st->net.router_conflicts - before->router_conflicts;
    }
    ps->executions++;
    ps->cycles += cycles;
    ps->active_sum += active;
    ps->masked += masked;
    ps->comm += comm;
    mp2_classstat *cs = &st->cls[oi->cls];
    cs->n++;
    cs->cycles += cycles;
    cs->active_sum += active;
    cs->masked += masked;
    cs->hist[stats_bucket(active, P)]++;
    st->unit_n[oi->unit]++;
    st->unit_cycles[oi->unit] += cycles;
    st->plural++;
    st->active_sum += active;
    st->masked += masked;
    for (uint32_t i = 0; i < s->nropen; i++) {
        mp2_regionstat *rs = &st->region[s->ropen[i]];
        rs->incl_plural++;
        rs->incl_active += active;
        rs->incl_masked += masked;
        rs->incl_comm += comm;
    }
    if (s->nropen > 0) {
        mp2_regionstat *rs = &st->region[s->ropen[s->nropen - 1]];
        rs->excl_plural++;
        rs->excl_active += active;
        rs->excl_masked += masked;
        rs->excl_comm += comm;
    }
}

/* A region marker at issue: check the nesting, then send it down the queue. */
static int issue_marker(mp2_sim *s, const mp2_insn *in, uint64_t t)
{
    uint32_t r = in->imm;
    mp2_qent e = {0, s->acu.pc, Q_BEGIN, 0, r};
    if (eng_flush(s) != 0) /* the counters of held instructions go to the regions open now */
        return -1;
    if (in->op == OP_region) {
        if (s->ris_open[r])
            return sim_fault(s, "region %s is already open", s->prog->names[r]);
        if (s->nropen >= MP2_REGION_DEPTH)
            return sim_fault(s, "regions nested more than %d deep", MP2_REGION_DEPTH);
        s->ris_open[r] = 1;
        s->ropen[s->nropen++] = r;
    } else {
        if (s->nropen == 0 || s->ropen[s->nropen - 1] != r)
            return sim_fault(s, "endregion %s does not close the innermost open region%s%s",
                             s->prog->names[r], s->nropen ? " " : "",
                             s->nropen ? s->prog->names[s->ropen[s->nropen - 1]] : "");
        s->ris_open[r] = 0;
        s->nropen--;
        e.kind = Q_END;
    }
    q_push(s, &e);
    array_kick(s, t);
    return 0;
}

/* The machine's active PEs (those of every process when the array is split). */
static uint32_t machine_active(mp2_sim *s)
{
    return s->par ? s->par->active(s) : s->pe.nactive;
}

/* Fetch, execute and issue one instruction at time t. */
static int acu_step(mp2_sim *s, uint64_t t)
{
    const mp2_program *p = s->prog;
    uint32_t pc = s->acu.pc;
    if (pc >= p->n)
        return sim_fault(s, "ran off the end of the program (no halt after its last line)");
    const mp2_insn *in = &p->code[pc];
    const mp2_opinfo *oi = &mp2_ops[in->op];
    /* the network models charge cost.<class> themselves, within the cycles they return */
    uint64_t cycles = oi->unit == UNIT_ACU ? s->m->cost[oi->cls]
                      : oi->unit == UNIT_PE ? s->pe_cost[oi->cls] : 0;
    mp2_stats *st = &s->st;

    if (oi->unit == UNIT_ACU) {
        s->acu.next_pc = pc + 1;
        if (in->op == OP_halt && eng_flush(s) != 0)
            return -1;
        if (in->op == OP_region || in->op == OP_endregion) {
            if (issue_marker(s, in, t) != 0)
                return -1;
        } else if (mp2_exec[in->op](s, in, &cycles) != 0) {
            return -1;
        }
        mp2_pcstat *ps = &st->pc[pc];
        ps->executions++;
        ps->cycles += cycles;
        st->singular++;
        st->unit_n[UNIT_ACU]++;
        st->unit_cycles[UNIT_ACU] += cycles;
        st->cls[oi->cls].n++;
        st->cls[oi->cls].cycles += cycles;
        st->acu_busy += cycles;
        if (in->op == OP_halt) {
            s->acu.state = ACU_HALTED;
            s->acu.halt_time = t + cycles;
            if (!s->array_busy && s->qlen == 0)
                finish(s, s->acu.halt_time);
            return 0;
        }
        s->acu.pc = s->acu.next_pc;
        ev_push(&s->evq, t + cycles, EV_ACU, 0);
        return 0;
    }

    /* plural: wait for room in the broadcast queue */
    if (s->qplural >= s->m->bcast_queue) {
        s->acu.state = ACU_WAIT_QUEUE;
        s->acu.block_time = t;
        return 0;
    }
    uint32_t active = 0;
    if (oi->unit == UNIT_PE && eng_batching(s)) {
        /* the issue part now; the lanes wait for the next synchronisation point */
        mp2_bent b;
        int r = pe_prepare(s, in, &b);
        if (r < 0)
            return -1;
        b.pc = pc;
        if (r == 0) {
            if (eng_add(s, &b, cycles) != 0)
                return -1;
        } else {
            if (eng_flush(s) != 0)
                return -1;
            active = machine_active(s);
            int rc = pe_exec_full(s, &b);
            if (s->par)
                rc = s->par->agree(s, rc);
            if (rc != 0)
                return -1;
            sim_account_plural(s, pc, in, cycles, active, NULL);
            eng_untrack(s, in);
            if (pe_is_enable((mp2_opcode)in->op))
                eng_mask_changed(s);
        }
    } else {
        /* a network instruction: a synchronisation point (a global OR's fold done by the
         * ranges as they finish, each on its own thread) */
        if ((in->op == OP_gor && !s->par ? eng_flush_or(s, in->a[1]) : eng_flush(s)) != 0)
            return -1;
        active = machine_active(s);
        mp2_netstats before;
        int net = oi->unit != UNIT_PE;
        if (net)
            before = st->net;
        uint64_t pre = cycles;
        int mask_op = s->pe_work && oi->cls == CLASS_ENABLE;
        if (mask_op)
            work_flush(s, pre); /* this instruction ran on the E-bits it is about to change */
        int rc = s->par && net ? s->par->net_exec(s, in, &cycles)
                               : mp2_exec[in->op](s, in, &cycles);
        if (s->par && !net)
            rc = s->par->agree(s, rc);
        if (rc != 0)
            return -1;
        if (s->pe_work)
            s->work_pending += mask_op ? cycles - pre : cycles;
        sim_account_plural(s, pc, in, cycles, active, net ? &before : NULL);
        eng_untrack(s, in);
        if (pe_is_enable((mp2_opcode)in->op))
            eng_mask_changed(s);
    }
    uint64_t issue = s->m->acu_issue;
    st->acu_busy += issue;
    mp2_qent e = {cycles, pc, Q_PLURAL, 0, active};
    s->acu.pc = pc + 1;
    if (isa_writes_acu((mp2_opcode)in->op)) {
        e.wake_acu = 1;
        s->acu.state = ACU_WAIT_RESULT;
        s->acu.result_ready = t + issue;
    } else {
        ev_push(&s->evq, t + issue, EV_ACU, 0);
    }
    q_push(s, &e);
    array_kick(s, t);
    return 0;
}

int sim_run(mp2_sim *s)
{
    mp2_event ev;
    memset(&ev, 0, sizeof ev);
    s->acu.state = ACU_RUN;
    ev_push(&s->evq, 0, EV_ACU, 0);
    while (!s->done && ev_pop(&s->evq, &ev) == 0) {
        if (s->max_cycles && ev.time > s->max_cycles) {
            sim_fault(s, "the run went past %llu cycles (--max-cycles): an endless loop?",
                      (unsigned long long)s->max_cycles);
            break;
        }
        if (ev.kind == EV_ACU) {
            if (acu_step(s, ev.time) != 0)
                break;
        } else {
            array_done(s, ev.time);
        }
        if (s->progress)
            progress_tick(s, ev.time);
    }
    if (s->progress && (s->progress->shown || s->progress->always))
        progress_line(s, s->done == 1 ? s->st.cycles : ev.time, host_now(),
                      s->done == 1 ? ", done\n" : ", stopped\n");
    if (s->done < 0)
        return -1;
    MP2_ASSERT(s->done == 1);
    if (eng_flush(s) != 0)
        return -1;
    if (s->pe_work)
        work_flush(s, 0);
    s->st.div_by_zero += s->pe.div_by_zero;
    s->pe_div0 += s->pe.div_by_zero;
    s->pe.div_by_zero = 0;
    /* PMEM high water */
    uint64_t sum = 0;
    s->st.hw_max = 0;
    s->st.hw_max_pe = 0;
    s->st.hw_pes_touched = 0;
    for (uint32_t p = 0; p < s->pe.pes; p++) {
        uint32_t h = s->pe.hw[p];
        sum += h;
        if (h > s->st.hw_max) {
            s->st.hw_max = h;
            s->st.hw_max_pe = p;
        }
        s->st.hw_pes_touched += h > 0;
    }
    s->st.hw_mean = s->pe.pes ? (double)sum / s->pe.pes : 0;
    return 0;
}

/* ---- results ---- */

uint8_t *sim_frame(mp2_sim *s, uint32_t *w, uint32_t *h)
{
    const mp2_output *o = &s->prog->output;
    MP2_ASSERT(o->present);
    uint8_t *pix = mp2_malloc((size_t)o->width * o->height);
    uint32_t px = o->type == PIX_F32 ? 4 : 1;
    uint32_t sx = o->stride_x ? o->stride_x : 1, sy = o->stride_y ? o->stride_y : 1;
    for (uint32_t y = 0; y < o->height; y++)
        for (uint32_t x = 0; x < o->width; x++) {
            uint32_t p = (y / o->tile_h) * sy * s->pe.nx + (x / o->tile_w) * sx;
            if (p - s->pe.base >= s->pe.pes) { /* held by another process */
                pix[(size_t)y * o->width + x] = 0;
                continue;
            }
            p -= s->pe.base;
            size_t a = o->addr + ((size_t)(y % o->tile_h) * o->tile_w + x % o->tile_w) * px;
            uint8_t v;
            if (o->type == PIX_U8) {
                v = *pe_byte(&s->pe, p, (uint32_t)a);
            } else {
                float f;
                pe_read(&s->pe, p, (uint32_t)a, &f, sizeof f);
                f = f != f ? 0.0f : f < 0.0f ? 0.0f : f > 1.0f ? 1.0f : f;
                v = (uint8_t)(255.0f * f + 0.5f);
            }
            pix[(size_t)y * o->width + x] = v;
        }
    *w = o->width;
    *h = o->height;
    return pix;
}

static uint32_t end_bytes(const mp2_sim *s)
{
    const mp2_pe *pe = &s->pe;
    uint32_t bytes = s->st.pmem_image_bytes;
    for (uint32_t p = 0; p < pe->pes; p++)
        if (pe->hw[p] > bytes)
            bytes = pe->hw[p];
    return bytes;
}

int sim_dump(mp2_sim *s, const char *path, int compress)
{
    const mp2_pe *pe = &s->pe;
    const uint32_t bytes = end_bytes(s);
    pmem_writer *w = pmem_writer_open(path, pe->pes, bytes, 1, compress, 0);
    if (!w)
        return -1;
    /* a chunk of PEs at a time, gathered from the units */
    const uint32_t blk = pmem_writer_chunk_pes(w);
    uint8_t *buf = mp2_malloc((size_t)blk * bytes + 1);
    int rc = 0;
    for (uint32_t p0 = 0; p0 < pe->pes && rc == 0; p0 += blk) {
        const uint32_t p1 = pe->pes - p0 < blk ? pe->pes : p0 + blk;
        pe_gather(pe, p0, p1, bytes, buf);
        rc = pmem_writer_put(w, p0, p1, buf, bytes, NULL, pe->reg + p0, 1, pe->pes);
    }
    free(buf);
    if (rc != 0) {
        pmem_writer_abort(w);
        return -1;
    }
    return pmem_writer_close(w, s->acu.s);
}

void sim_end_state(mp2_sim *s, mp2_pmem_image *img)
{
    const mp2_pe *pe = &s->pe;
    uint32_t bytes = end_bytes(s);
    img->pes = pe->pes;
    img->bytes = bytes;
    img->data = mp2_malloc((size_t)pe->pes * bytes + 1);
    pe_gather(pe, 0, pe->pes, bytes, img->data);
    img->regs = mp2_malloc((size_t)pe->pes * MP2_NREGS * sizeof *img->regs);
    for (uint32_t r = 0; r < MP2_NREGS; r++)
        for (uint32_t p = 0; p < pe->pes; p++)
            img->regs[(size_t)p * MP2_NREGS + r] = pe->reg[(size_t)r * pe->pes + p];
    img->acu_regs = mp2_malloc(MP2_NREGS * sizeof *img->acu_regs);
    memcpy(img->acu_regs, s->acu.s, sizeof s->acu.s);
}
