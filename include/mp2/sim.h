/* sim.h — one simulated machine running one program: the ACU and PE array agents, the
 * broadcast queue between them, the event core that orders them, and the accounting.
 *
 * Execution model (DESIGN.md §3).  Instructions execute functionally in program order at the
 * moment the ACU issues them, so results are exact whatever the timing.  Timing is separate:
 * the ACU agent issues one instruction per EV_ACU event; plural ones enter the broadcast
 * queue (at most bcast_queue waiting) with the cycles they will occupy the array; the array
 * agent takes them in order, one EV_ARRAY event per instruction.  The ACU waits when the
 * queue is full and when a reduction writes one of its registers (until the array has
 * finished everything before it and the reduction itself).  Region markers travel through
 * the queue too, so a region's time is the time the array spends between them. */
#ifndef MP2_SIM_H
#define MP2_SIM_H

#include <stdint.h>

#include "mp2/acu.h"
#include "mp2/event.h"
#include "mp2/machine.h"
#include "mp2/net.h"
#include "mp2/pe.h"
#include "mp2/stats.h"
#include "mp2/trace.h"

/* A broadcast-queue entry. */
typedef enum mp2_qkind { Q_PLURAL, Q_BEGIN, Q_END } mp2_qkind;
typedef struct mp2_qent {
    uint64_t cycles;    /* array occupancy (Q_PLURAL) */
    uint32_t pc;
    uint16_t kind;      /* mp2_qkind */
    uint16_t wake_acu;  /* the ACU waits for this one's completion */
    uint32_t active;    /* active PEs when it executed (Q_PLURAL); region index (markers) */
} mp2_qent;

/* A region open in simulated time (array side). */
typedef struct mp2_rframe {
    uint32_t region;
    uint32_t traced;    /* its begin went into the timeline */
    uint64_t begin;
    uint64_t child;     /* cycles of directly nested regions */
} mp2_rframe;

enum { MP2_REGION_DEPTH = 256, MP2_FAULT_MSG = 512 };

struct mp2_engine;
struct mp2_sim;

/* The PE array split over several processes (bin/mp2sim-mpi, sim/mpi_net.c): each holds a
 * range of whole PE rows (mp2_pe.base on) and runs the same ACU; these calls make what the
 * ACU sees the machine's.  NULL in one process. */
typedef struct mp2_par {
    void *ctx;
    /* a network instruction (XNET, ROUTER, REDUCE unit) over the whole machine */
    int (*net_exec)(struct mp2_sim *s, const mp2_insn *in, uint64_t *cycles);
    /* the machine's active PEs now */
    uint32_t (*active)(struct mp2_sim *s);
    /* after a held run of n instructions of which the first kf ran here (kf < n: the range
     * here faulted at instruction kf), nact PEs here active after it: act[k] becomes the
     * machine's active PEs of instruction k for k below the returned value, the machine's
     * first faulting instruction (n if none) */
    uint32_t (*flush)(struct mp2_sim *s, uint32_t *act, uint32_t n, uint32_t kf, uint32_t nact);
    /* a PE instruction done (rc 0 or -1 after sim_fault here): the machine's result, with the
     * fault of the lowest PE in s->fault */
    int (*agree)(struct mp2_sim *s, int rc);
} mp2_par;

typedef struct mp2_sim {
    const mp2_machine *m;
    /* cycles a PE-unit instruction of each class occupies the array: cost.<class> x
     * array.sustain, rounded (the machine's cost.<class> itself at array.sustain = 1) */
    uint64_t pe_cost[CLASS_COUNT];
    const mp2_program *prog;
    mp2_evq evq;
    mp2_acu acu;
    mp2_pe pe;
    mp2_net *net;
    mp2_stats st;
    /* broadcast queue: a ring, grown as needed (markers do not count toward the depth) */
    mp2_qent *q;
    uint32_t qcap, qhead, qlen, qplural;
    /* array agent */
    int array_busy;
    mp2_qent cur;            /* what the array is executing */
    /* regions: issue side (program order, for counters) and time side (array) */
    uint32_t *ropen;         /* region indices open at issue, innermost last */
    uint32_t nropen;
    uint8_t *ris_open;       /* per region: open at issue */
    mp2_rframe *rtime;
    uint32_t nrtime;
    /* end of run */
    int done;                /* 1: halted, -1: faulted */
    uint64_t max_cycles;     /* stop with a fault past this simulated time (0: no limit) */
    char fault[MP2_FAULT_MSG];
    struct mp2_engine *eng;  /* the blocked engine (sim/engine.c); NULL: plain interpreter */
    /* per-PE work (sim_track_pe_work): enabled cycles per PE, and the plural cycles issued
     * since the E-bits last changed */
    uint64_t *pe_work;
    uint64_t work_pending;
    /* progress (sim_progress_on): a line on stderr a few times a second */
    struct mp2_progress *progress;
    const mp2_par *par;      /* the array split over processes; NULL: all PEs here */
    uint64_t pe_div0;        /* integer divisions by zero of the PEs held here (end of run) */
} mp2_sim;

/* Set up machine m to run program p with initial memory img (may be NULL).  The image must
 * hold exactly m->pes PEs and at most m->pmem_bytes bytes per PE.  0 or -1 (message printed;
 * bad input). */
int sim_init(mp2_sim *s, const mp2_machine *m, const mp2_program *p, const mp2_pmem_image *img,
             int timeline);
/* The same holding only the pes PEs from machine PE base on (whole rows; no image; s->net is
 * NULL when they are not all of them): the state of one process of bin/mp2sim-mpi. */
int sim_init_range(mp2_sim *s, const mp2_machine *m, const mp2_program *p, int timeline,
                   uint32_t base, uint32_t pes);
/* After sim_init with img NULL (or sim_init_range): read the trace's .pmem image of the
 * state's PEs straight into PE memory, with the checks of trace_load_pmem (no second copy of
 * a large image); an image in columns is decoded on up to `threads` host threads.  The same
 * PE memory, and the same error line if any, whatever the threads.  0 or -1 after one error
 * line. */
int sim_stream_image(mp2_sim *s, unsigned threads);
/* Check a program against a machine (register numbers, branch targets, region names,
 * .machine and .output requirements).  0 or -1 with a message (bad input). */
int sim_check_program(const mp2_machine *m, const mp2_program *p);
/* Run to halt.  0 on halt; -1 on a simulated fault, whose one-line message is in s->fault
 * (not printed). */
int sim_run(mp2_sim *s);
/* Before sim_run: count every PE's enabled cycles (for --pe-stats; costs one pass over the
 * PEs per enable-stack instruction). */
void sim_track_pe_work(mp2_sim *s);
/* Before sim_run: write a progress line to stderr (carriage return, no newline until the
 * end) about every period seconds of host time: simulated ms, the innermost open region,
 * PE-instructions per second, host seconds.  The host clock is read every few thousand
 * instructions only.  The last line ends the run with a newline; if always is 0, it is
 * written only when a line was (so a short run prints nothing). */
void sim_progress_on(mp2_sim *s, double period, int always);
void sim_free(mp2_sim *s);

/* Record a simulated fault at the instruction being issued (pc): the message gets the trace
 * file, line and pc in front.  Returns -1. */
int sim_fault(mp2_sim *s, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* The frame buffer named by the program's .output, as 8-bit grey (malloc'd w*h); pixels of
 * PEs not held here are 0. */
uint8_t *sim_frame(mp2_sim *s, uint32_t *w, uint32_t *h);
/* The end state as an image (memory up to the highest byte any PE touched or the initial
 * image size, registers, ACU registers).  Free with pmem_free. */
void sim_end_state(mp2_sim *s, mp2_pmem_image *img);
/* The same end state written to a .pmem file straight from PE memory (no copy of it);
 * compress as pmem_write.  0 or -1 (message printed). */
int sim_dump(mp2_sim *s, const char *path, int compress);

/* ---- how plural PE instructions run (sim/engine.c) ----
 * The plain interpreter executes each instruction on all PEs when the ACU issues it.  The
 * blocked engine (the default) collects the run of PE-unit instructions between two
 * synchronisation points (a network instruction, a region marker, halt, a fault) and then
 * executes it range of PEs by range of PEs (`block` PEs at a time, so the range's registers
 * and memory stay in the host caches), on `threads` host threads.  The ranges are
 * independent, so every result is the same; the per-instruction accounting (cycles, active
 * PEs, masked PE-cycles, profile) is the same code, run when the active counts are known.
 * With a timeline or per-PE work (sim_track_pe_work) the blocked engine runs one
 * instruction at a time. */
typedef struct mp2_engine_opts {
    int plain;           /* 1: the plain interpreter */
    unsigned threads;    /* host threads (0: 1) */
    unsigned block;      /* PEs per range (0: the default) */
} mp2_engine_opts;
/* Choose the engine (after sim_init, before sim_run).  sim_init sets the blocked engine
 * with one thread. */
void sim_set_engine(mp2_sim *s, const mp2_engine_opts *o);
/* Execute what the blocked engine holds (a no-op for the plain one).  0, or -1 after
 * sim_fault (then the fault is the earliest one in program order, at the lowest PE). */
int eng_flush(mp2_sim *s);

/* ---- PE-unit instructions in two parts (sim/pe.c) ----
 * pe_prepare: the part done once at issue (ACU values, direct-address check, enable-stack
 * depth); fills b; 0 (ready for pe_kernel), 1 (must run on the whole array: pe_exec_full),
 * -1 after sim_fault.  pe_exec_full: the rest on all PEs now, as the plain interpreter.
 * pe_lane_fault: the fault a LANE_FAULT describes. */
int pe_prepare(mp2_sim *s, const mp2_insn *in, mp2_bent *b);
int pe_exec_full(mp2_sim *s, const mp2_bent *b);
int pe_lane_fault(mp2_sim *s, const mp2_lane *lx);


/* ---- one handler per isa.def row ----
 * Each executes one instruction functionally.  *cycles holds cost.<class> on entry for ACU
 * and PE instructions, 0 for network ones, which add the cycles their network reports (the
 * network models include cost.<class> in them).  Returns 0, or -1 after sim_fault.
 * Singular handlers are acu_op_<name> (sim/acu.c), plural ones pe_op_<name> (sim/pe.c); the
 * dispatch table in sim/sim.c is generated from isa.def, so a missing handler fails the link. */
#define MP2_EXEC_NAME(unit, name) MP2_EXEC_##unit(name)
#define MP2_EXEC_ACU(name) acu_op_##name
#define MP2_EXEC_PE(name) pe_op_##name
#define MP2_EXEC_XNET(name) pe_op_##name
#define MP2_EXEC_ROUTER(name) pe_op_##name
#define MP2_EXEC_REDUCE(name) pe_op_##name
typedef int (*mp2_exec_fn)(mp2_sim *s, const mp2_insn *in, uint64_t *cycles);
#define ISA(name, fmt, unit, cls, sem) \
    int MP2_EXEC_NAME(unit, name)(mp2_sim * s, const mp2_insn *in, uint64_t *cycles);
#include "mp2/isa.def"

extern const mp2_exec_fn mp2_exec[OP_COUNT];

#endif
