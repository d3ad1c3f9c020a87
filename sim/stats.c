/* stats.c — the run's counters and their three reports: the text summary, the stats JSON
 * (deterministic, except the separate "host" object on the last line) and the Chrome
 * trace-event timeline (regions as B/E spans on one track, active PEs as a counter). */
#include "mp2/stats.h"

#include <stdlib.h>
#include <string.h>

#include "mp2/pestats.h"
#include "mp2/sim.h"
#include "mp2/util.h"

void stats_init(mp2_stats *st, uint32_t npc, uint32_t nregion)
{
    memset(st, 0, sizeof *st);
    st->npc = npc;
    st->pc = mp2_calloc(npc ? npc : 1, sizeof *st->pc);
    st->nregion = nregion;
    st->region = mp2_calloc(nregion ? nregion : 1, sizeof *st->region);
    st->tl_last_active = UINT32_MAX;
}

void stats_free(mp2_stats *st)
{
    free(st->pc);
    free(st->region);
    free(st->tl);
    memset(st, 0, sizeof *st);
}

static void tl_add(mp2_stats *st, uint64_t time, mp2_tl_kind kind, uint32_t value)
{
    if (st->ntl == st->tl_cap) {
        st->tl_cap = st->tl_cap ? st->tl_cap * 2 : 4096;
        st->tl = mp2_realloc(st->tl, st->tl_cap * sizeof *st->tl);
    }
    st->tl[st->ntl++] = (mp2_tl_event){time, (uint32_t)kind, value};
}

void stats_tl_active(mp2_stats *st, uint64_t time, uint32_t active)
{
    if (!st->tl_on || active == st->tl_last_active)
        return;
    if (st->tl_counters >= MP2_TL_MAX_COUNTER) {
        st->tl_truncated = 1;
        return;
    }
    st->tl_last_active = active;
    st->tl_counters++;
    tl_add(st, time, TL_ACTIVE, active);
}

int stats_tl_begin(mp2_stats *st, uint64_t time, uint32_t region)
{
    if (!st->tl_on)
        return 0;
    if (st->tl_spans >= MP2_TL_MAX_SPANS) {
        st->tl_truncated = 1;
        return 0;
    }
    st->tl_spans++;
    tl_add(st, time, TL_BEGIN, region);
    return 1;
}

void stats_tl_end(mp2_stats *st, uint64_t time, uint32_t region)
{
    if (st->tl_on)
        tl_add(st, time, TL_END, region);
}

/* ---- derived figures ---- */

static double ms_of(const mp2_sim *s, uint64_t cycles)
{
    return (double)cycles * machine_cycle_seconds(s->m) * 1e3;
}

static double efficiency(uint64_t active, uint64_t n, uint32_t pes)
{
    return n ? (double)active / ((double)n * pes) : 0.0;
}

/* Voxels the trace renders, from .meta voxels=V or size=N (N³); 0 if unknown. */
static double meta_voxels(const mp2_program *p)
{
    const char *v = trace_meta(p, "voxels");
    if (v)
        return strtod(v, NULL);
    v = trace_meta(p, "size");
    if (v) {
        double n = strtod(v, NULL);
        return n * n * n;
    }
    return 0;
}

void stats_print_summary(const mp2_sim *s, FILE *fp)
{
    const mp2_stats *st = &s->st;
    const uint32_t P = s->m->pes;
    double sim_s = (double)st->cycles * machine_cycle_seconds(s->m);
    fprintf(fp, "mp2sim: %s on %s (%u PEs, %ux%u, %.6g MHz)\n", s->prog->path, s->m->name, P,
            s->m->nxproc, s->m->nyproc, s->m->clock_mhz);
    fprintf(fp, "  cycles            %llu (%.6f ms)\n", (unsigned long long)st->cycles,
            ms_of(s, st->cycles));
    double vox = meta_voxels(s->prog);
    if (vox > 0 && sim_s > 0)
        fprintf(fp, "  Mvoxels/s         %.3f\n", vox / sim_s / 1e6);
    fprintf(fp, "  instructions      %llu singular, %llu plural (%llu PE-instructions)\n",
            (unsigned long long)st->singular, (unsigned long long)st->plural,
            (unsigned long long)(st->plural * P));
    fprintf(fp, "  SIMD efficiency   %.4f   masked PE-cycles %llu\n",
            efficiency(st->active_sum, st->plural, P), (unsigned long long)st->masked);
    fprintf(fp, "  array busy        %llu cycles (%.1f %%)\n", (unsigned long long)st->array_busy,
            st->cycles ? 100.0 * (double)st->array_busy / (double)st->cycles : 0.0);
    fprintf(fp, "  ACU               busy %llu, stalled %llu (queue full %llu, reduction "
            "results %llu), halt wait %llu\n",
            (unsigned long long)st->acu_busy,
            (unsigned long long)(st->stall_queue + st->stall_result),
            (unsigned long long)st->stall_queue, (unsigned long long)st->stall_result,
            (unsigned long long)st->halt_wait);
    fprintf(fp, "  units            ");
    for (int u = 0; u < UNIT_COUNT; u++)
        fprintf(fp, " %s %llu", mp2_unit_names[u], (unsigned long long)st->unit_cycles[u]);
    fprintf(fp, "\n");
    if (st->net.router_rounds || st->net.router_words)
        fprintf(fp, "  router            %llu rounds, %llu conflicts, %llu collisions\n",
                (unsigned long long)st->net.router_rounds,
                (unsigned long long)st->net.router_conflicts,
                (unsigned long long)st->net.router_collisions);
    for (uint32_t r = 0; r < st->nregion; r++) {
        const mp2_regionstat *rs = &st->region[r];
        if (!rs->entries)
            continue;
        fprintf(fp, "  region %-10s %llu cycles (%.6f ms, %.1f %%), self %llu, SIMD eff %.4f\n",
                s->prog->names[r], (unsigned long long)rs->incl_cycles,
                ms_of(s, rs->incl_cycles),
                st->cycles ? 100.0 * (double)rs->incl_cycles / (double)st->cycles : 0.0,
                (unsigned long long)rs->excl_cycles,
                efficiency(rs->incl_active, rs->incl_plural, P));
    }
    fprintf(fp, "  PMEM high water   %u bytes (PE %u), image %u bytes per PE\n", st->hw_max,
            st->hw_max_pe, st->pmem_image_bytes);
    if (st->div_by_zero)
        fprintf(fp, "  divide by zero    %llu\n", (unsigned long long)st->div_by_zero);
    double pei = st->host_seconds > 0 ? (double)st->plural * P / st->host_seconds : 0;
    fprintf(fp, "  host              %.3f s, %.3g PE-instructions/s, slowdown %.3g\n",
            st->host_seconds, pei, sim_s > 0 ? st->host_seconds / sim_s : 0.0);
}

/* ---- JSON ---- */

static void jkey(FILE *fp, int indent, const char *k)
{
    fprintf(fp, "%*s\"%s\": ", indent, "", k);
}

static void ju64(FILE *fp, int indent, const char *k, uint64_t v, int more)
{
    jkey(fp, indent, k);
    fprintf(fp, "%llu%s\n", (unsigned long long)v, more ? "," : "");
}

static void jdbl(FILE *fp, int indent, const char *k, double v, int more)
{
    jkey(fp, indent, k);
    fprintf(fp, "%.9g%s\n", v, more ? "," : "");
}

int stats_write_json(const mp2_sim *s, const char *path)
{
    const mp2_stats *st = &s->st;
    const uint32_t P = s->m->pes;
    mp2_outfile o;
    if (mp2_out_open(&o, path) != 0)
        return -1;
    FILE *fp = o.fp;
    double sim_s = (double)st->cycles * machine_cycle_seconds(s->m);
    fprintf(fp, "{\n");
    ju64(fp, 2, "mp2stats", 1, 1);
    jkey(fp, 2, "trace");
    mp2_json_string(fp, s->prog->path ? s->prog->path : "");
    fprintf(fp, ",\n");
    jkey(fp, 2, "machine");
    machine_write_json(s->m, fp, 2);
    fprintf(fp, ",\n");
    ju64(fp, 2, "cycles", st->cycles, 1);
    jdbl(fp, 2, "ms", ms_of(s, st->cycles), 1);
    double vox = meta_voxels(s->prog);
    jdbl(fp, 2, "mvoxels_per_s", vox > 0 && sim_s > 0 ? vox / sim_s / 1e6 : 0.0, 1);
    ju64(fp, 2, "singular_instructions", st->singular, 1);
    ju64(fp, 2, "plural_instructions", st->plural, 1);
    ju64(fp, 2, "pe_instructions", st->plural * P, 1);
    ju64(fp, 2, "active_pe_instructions", st->active_sum, 1);
    jdbl(fp, 2, "simd_efficiency", efficiency(st->active_sum, st->plural, P), 1);
    ju64(fp, 2, "masked_pe_cycles", st->masked, 1);
    ju64(fp, 2, "divide_by_zero", st->div_by_zero, 1);
    fprintf(fp, "  \"acu\": {\n");
    ju64(fp, 4, "busy_cycles", st->acu_busy, 1);
    ju64(fp, 4, "stall_cycles", st->stall_queue + st->stall_result, 1);
    ju64(fp, 4, "stall_queue_full", st->stall_queue, 1);
    ju64(fp, 4, "stall_reduction_result", st->stall_result, 1);
    ju64(fp, 4, "halt_wait_cycles", st->halt_wait, 0);
    fprintf(fp, "  },\n  \"array\": {\n");
    ju64(fp, 4, "busy_cycles", st->array_busy, 1);
    ju64(fp, 4, "idle_cycles", st->cycles - st->array_busy, 0);
    fprintf(fp, "  },\n  \"units\": {\n");
    for (int u = 0; u < UNIT_COUNT; u++)
        fprintf(fp, "    \"%s\": {\"instructions\": %llu, \"cycles\": %llu}%s\n",
                mp2_unit_names[u], (unsigned long long)st->unit_n[u],
                (unsigned long long)st->unit_cycles[u], u + 1 < UNIT_COUNT ? "," : "");
    fprintf(fp, "  },\n");
    fprintf(fp, "  \"histogram_buckets\": \"0: no PE active; k = 1..10: more than (k-1)/10 "
                "and at most k/10 of the PEs\",\n");
    fprintf(fp, "  \"classes\": {\n");
    int first = 1;
    for (int c = 0; c < CLASS_COUNT; c++) {
        const mp2_classstat *cs = &st->cls[c];
        if (!cs->n)
            continue;
        fprintf(fp, "%s    \"%s\": {\"instructions\": %llu, \"cycles\": %llu, "
                    "\"active_pe_sum\": %llu, \"masked_pe_cycles\": %llu, \"histogram\": [",
                first ? "" : ",\n", isa_class_key((mp2_class)c), (unsigned long long)cs->n,
                (unsigned long long)cs->cycles, (unsigned long long)cs->active_sum,
                (unsigned long long)cs->masked);
        for (int b = 0; b < MP2_HIST_BUCKETS; b++)
            fprintf(fp, "%s%llu", b ? ", " : "", (unsigned long long)cs->hist[b]);
        fprintf(fp, "]}");
        first = 0;
    }
    fprintf(fp, "%s  },\n  \"regions\": [\n", first ? "" : "\n");
    first = 1;
    for (uint32_t r = 0; r < st->nregion; r++) {
        const mp2_regionstat *rs = &st->region[r];
        if (!rs->entries)
            continue;
        fprintf(fp, "%s    {\"name\": ", first ? "" : ",\n");
        mp2_json_string(fp, s->prog->names[r]);
        fprintf(fp, ", \"entries\": %llu, \"cycles\": %llu, \"ms\": %.9g, \"self_cycles\": "
                    "%llu, \"share\": %.9g, \"plural_instructions\": %llu, "
                    "\"simd_efficiency\": %.9g, \"masked_pe_cycles\": %llu, "
                    "\"comm_cycles\": %llu, \"self_plural_instructions\": %llu, "
                    "\"self_masked_pe_cycles\": %llu, \"self_comm_cycles\": %llu}",
                (unsigned long long)rs->entries, (unsigned long long)rs->incl_cycles,
                ms_of(s, rs->incl_cycles), (unsigned long long)rs->excl_cycles,
                st->cycles ? (double)rs->incl_cycles / (double)st->cycles : 0.0,
                (unsigned long long)rs->incl_plural,
                efficiency(rs->incl_active, rs->incl_plural, P),
                (unsigned long long)rs->incl_masked, (unsigned long long)rs->incl_comm,
                (unsigned long long)rs->excl_plural, (unsigned long long)rs->excl_masked,
                (unsigned long long)rs->excl_comm);
        first = 0;
    }
    fprintf(fp, "%s  ],\n", first ? "" : "\n");
    ju64(fp, 2, "unclosed_regions", st->unclosed_regions, 1);
    fprintf(fp, "  \"network\": {\n");
    ju64(fp, 4, "xnet_cycles", st->net.xnet_cycles, 1);
    ju64(fp, 4, "xnet_words", st->net.xnet_words, 1);
    ju64(fp, 4, "router_cycles", st->net.router_cycles, 1);
    ju64(fp, 4, "router_rounds", st->net.router_rounds, 1);
    ju64(fp, 4, "router_conflicts", st->net.router_conflicts, 1);
    ju64(fp, 4, "router_collisions", st->net.router_collisions, 1);
    ju64(fp, 4, "router_words", st->net.router_words, 1);
    ju64(fp, 4, "reduce_cycles", st->net.reduce_cycles, 0);
    fprintf(fp, "  },\n  \"pmem\": {\n");
    ju64(fp, 4, "bytes_per_pe", s->m->pmem_bytes, 1);
    ju64(fp, 4, "image_bytes_per_pe", st->pmem_image_bytes, 1);
    ju64(fp, 4, "high_water_max", st->hw_max, 1);
    ju64(fp, 4, "high_water_max_pe", st->hw_max_pe, 1);
    jdbl(fp, 4, "high_water_mean", st->hw_mean, 1);
    ju64(fp, 4, "pes_touched", st->hw_pes_touched, 0);
    fprintf(fp, "  },\n");
    double pei = st->host_seconds > 0 ? (double)st->plural * P / st->host_seconds : 0;
    /* the PE memory units of this process: how many, how many materialised at the end */
    fprintf(fp, "  \"host\": {\"seconds\": %.6f, \"cpu_seconds\": %.6f, \"threads\": %u, "
            "\"pe_instructions_per_second\": %.6g, \"slowdown\": %.6g, \"pmem_units\": %u, "
            "\"pmem_units_materialised\": %u%s%s}\n}\n",
            st->host_seconds, st->host_cpu_seconds, st->host_threads, pei,
            sim_s > 0 ? st->host_seconds / sim_s : 0.0, s->pe.units, s->pe.slabs,
            st->host_extra ? ", " : "", st->host_extra ? st->host_extra : "");
    return mp2_out_commit(&o);
}

/* ---- Chrome trace-event timeline ---- */

int stats_write_timeline(const mp2_sim *s, const char *path)
{
    const mp2_stats *st = &s->st;
    double us = machine_cycle_seconds(s->m) * 1e6;
    mp2_outfile o;
    if (mp2_out_open(&o, path) != 0)
        return -1;
    FILE *fp = o.fp;
    fprintf(fp, "{\"displayTimeUnit\": \"ns\", \"otherData\": {\"trace\": ");
    mp2_json_string(fp, s->prog->path ? s->prog->path : "");
    fprintf(fp, ", \"machine\": ");
    mp2_json_string(fp, s->m->name);
    fprintf(fp, ", \"cycles\": %llu, \"truncated\": %s},\n\"traceEvents\": [\n",
            (unsigned long long)st->cycles, st->tl_truncated ? "true" : "false");
    fprintf(fp, "{\"name\": \"process_name\", \"ph\": \"M\", \"pid\": 1, \"args\": {\"name\": "
                "\"MP-2 %s\"}},\n", s->m->name);
    fprintf(fp, "{\"name\": \"thread_name\", \"ph\": \"M\", \"pid\": 1, \"tid\": 1, \"args\": "
                "{\"name\": \"regions\"}}");
    for (uint32_t i = 0; i < st->ntl; i++) {
        const mp2_tl_event *e = &st->tl[i];
        double ts = (double)e->time * us;
        if (e->kind == TL_ACTIVE) {
            fprintf(fp, ",\n{\"name\": \"active PEs\", \"ph\": \"C\", \"ts\": %.4f, \"pid\": 1, "
                        "\"args\": {\"active\": %u}}", ts, e->value);
        } else {
            fprintf(fp, ",\n{\"name\": ");
            mp2_json_string(fp, s->prog->names[e->value]);
            fprintf(fp, ", \"ph\": \"%s\", \"ts\": %.4f, \"pid\": 1, \"tid\": 1}",
                    e->kind == TL_BEGIN ? "B" : "E", ts);
        }
    }
    /* the counter's last value holds to the end of the run */
    if (st->tl_last_active != UINT32_MAX)
        fprintf(fp, ",\n{\"name\": \"active PEs\", \"ph\": \"C\", \"ts\": %.4f, \"pid\": 1, "
                    "\"args\": {\"active\": %u}}", (double)st->cycles * us, st->tl_last_active);
    fprintf(fp, "\n]}\n");
    return mp2_out_commit(&o);
}

int stats_write_profile(const mp2_sim *s, const char *path)
{
    mp2_profmeta h = {s->m->name, s->m->pes, s->st.cycles, s->m->clock_mhz};
    return prof_write(path, s->prog, &h, s->st.pc);
}

/* ---- the per-PE table ---- */

int stats_write_pe(const mp2_sim *s, const char *path)
{
    MP2_ASSERT(s->pe_work != NULL);
    mp2_outfile o;
    if (mp2_out_open(&o, path) != 0)
        return -1;
    const mp2_pe *pe = &s->pe;
    fprintf(o.fp, "# mp2pe %d\n# trace=%s machine=%s pes=%u grid=%ux%u\n", MP2_PESTATS_VERSION,
            s->prog->path ? s->prog->path : "", s->m->name, pe->pes, pe->nx, pe->ny);
    fprintf(o.fp, "pe\tx\ty\tpmem_high_water\tenabled_cycles\n");
    for (uint32_t p = 0; p < pe->pes; p++)
        fprintf(o.fp, "%u\t%u\t%u\t%u\t%llu\n", p, p % pe->nx, p / pe->nx, pe->hw[p],
                (unsigned long long)s->pe_work[p]);
    return mp2_out_commit(&o);
}
