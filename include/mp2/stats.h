/* stats.h — everything a run measures (DESIGN.md §7): per static instruction, per timing
 * class (with an active-PE histogram), per unit, per region, ACU stalls, PMEM high water,
 * network counters, and the host's own speed; and the writers for the text summary, the
 * stats JSON and the Chrome trace-event timeline (sim/stats.c). */
#ifndef MP2_STATS_H
#define MP2_STATS_H

#include <stdint.h>
#include <stdio.h>

#include "mp2/isa.h"
#include "mp2/net.h"
#include "mp2/profile.h"

/* Active-PE histogram: bucket 0 = no PE active, bucket k (1..10) = more than (k-1)/10 and at
 * most k/10 of the PEs active (so bucket 10 holds the fully active instructions). */
enum { MP2_HIST_BUCKETS = 11 };

/* One static instruction: the profile format's record (mp2/profile.h), which the machine
 * fills as it runs. */
typedef mp2_profstat mp2_pcstat;

typedef struct mp2_classstat {
    uint64_t n, cycles, active_sum, masked;
    uint64_t hist[MP2_HIST_BUCKETS];
} mp2_classstat;

/* One region name.  Counters of plural instructions go to every open region (inclusive) and
 * to the innermost one (exclusive); cycles are simulated time between the markers as the
 * array reaches them. */
typedef struct mp2_regionstat {
    uint64_t entries;
    uint64_t incl_cycles, excl_cycles;
    uint64_t incl_plural, excl_plural;
    uint64_t incl_active, excl_active;
    uint64_t incl_masked, excl_masked;
    uint64_t incl_comm, excl_comm;
} mp2_regionstat;

/* Timeline records, in simulated time order. */
typedef enum mp2_tl_kind { TL_BEGIN, TL_END, TL_ACTIVE } mp2_tl_kind;
typedef struct mp2_tl_event {
    uint64_t time;
    uint32_t kind;   /* mp2_tl_kind */
    uint32_t value;  /* region index (B/E) or active PEs (counter) */
} mp2_tl_event;
/* At most this many counter samples and this many region spans are kept; beyond, the
 * timeline says it was truncated. */
enum { MP2_TL_MAX_COUNTER = 200000, MP2_TL_MAX_SPANS = 100000 };

typedef struct mp2_stats {
    uint64_t cycles;          /* simulated time of the whole run */
    uint64_t singular;        /* ACU instructions executed (markers and halt included) */
    uint64_t plural;          /* instructions the array executed */
    uint64_t active_sum;      /* PE-instructions by active PEs */
    uint64_t masked;          /* masked PE-cycles */
    uint64_t acu_busy;        /* ACU cycles fetching, executing and issuing */
    uint64_t stall_queue;     /* ACU stall: broadcast queue full */
    uint64_t stall_result;    /* ACU stall: waiting for a reduction result */
    uint64_t halt_wait;       /* after halt, waiting for the array to drain */
    uint64_t array_busy;      /* cycles the array executed something */
    uint64_t unit_n[UNIT_COUNT], unit_cycles[UNIT_COUNT];
    mp2_classstat cls[CLASS_COUNT];
    mp2_pcstat *pc;           /* per static instruction, n entries */
    uint32_t npc;
    mp2_regionstat *region;   /* per region name */
    uint32_t nregion;
    mp2_netstats net;
    uint64_t div_by_zero;     /* integer divisions by zero, ACU and PEs */
    uint64_t unclosed_regions;/* regions still open at halt (closed there) */
    /* PMEM */
    uint32_t pmem_image_bytes;/* bytes per PE of the initial image (0: none) */
    uint32_t hw_max;          /* highest PMEM high-water mark over PEs */
    uint32_t hw_max_pe;       /* the (lowest-numbered) PE that has it */
    double hw_mean;           /* mean high-water mark */
    uint32_t hw_pes_touched;  /* PEs that touched PMEM at all */
    /* timeline (only when asked for) */
    int tl_on;
    mp2_tl_event *tl;
    uint32_t ntl, tl_cap, tl_counters, tl_spans, tl_last_active;
    int tl_truncated;
    /* host */
    double host_seconds;
    double host_cpu_seconds;   /* CPU time of the run, every host thread */
    unsigned host_threads;
    const char *host_extra;    /* more members of the "host" object (JSON text), or NULL */
} mp2_stats;

void stats_init(mp2_stats *st, uint32_t npc, uint32_t nregion);
void stats_free(mp2_stats *st);
/* Timeline recording (no-ops unless st->tl_on). */
void stats_tl_active(mp2_stats *st, uint64_t time, uint32_t active);
/* Returns 1 if the span was recorded (then its end must be recorded too). */
int stats_tl_begin(mp2_stats *st, uint64_t time, uint32_t region);
void stats_tl_end(mp2_stats *st, uint64_t time, uint32_t region);

/* Histogram bucket of an instruction with `active` of `pes` PEs active. */
static inline unsigned stats_bucket(uint32_t active, uint32_t pes)
{
    if (active == 0)
        return 0;
    return (unsigned)(((uint64_t)active * 10 + pes - 1) / pes);
}

struct mp2_sim;
/* The human summary (stdout unless --quiet). */
void stats_print_summary(const struct mp2_sim *s, FILE *fp);
/* Writers; each writes the whole file atomically.  0 or -1. */
int stats_write_json(const struct mp2_sim *s, const char *path);
int stats_write_timeline(const struct mp2_sim *s, const char *path);
/* The per-instruction profile (mp2/profile.h) of the run. */
int stats_write_profile(const struct mp2_sim *s, const char *path);
/* The per-PE table (format in mp2/pestats.h); needs sim_track_pe_work before the run. */
int stats_write_pe(const struct mp2_sim *s, const char *path);

#endif
