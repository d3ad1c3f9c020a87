/* engine.c — the blocked engine: PE-unit instructions collected between synchronisation
 * points, then executed one range of PEs at a time on a few host threads.
 *
 * A range's state (its registers, E-bits, saved E-bits, memory and high-water marks) is
 * touched only by its own lane parts, so ranges can run in any order and on any thread.
 * Each range counts its active PEs before every instruction; the per-instruction sums are
 * integers, so the accounting is the same whatever the split.  A range stops at its first
 * fault; the run's fault is the earliest instruction with one, at its lowest PE, exactly
 * what the plain interpreter reports.  A range that would store into a uniform unit of PE
 * memory stops too; between passes (no range running) the unit is materialised, every PE's
 * copy holding what it held, and the range resumes where it stopped.  A store of a uniform
 * value to a uniform address under E-bits set everywhere is done at issue, into the shadow,
 * when no held entry accesses those bytes (push_store).
 *
 * Uniform registers (eng_add): at issue the engine knows which registers hold one value on
 * every PE, and whether the E-bits are set on every PE (depth 0, inside all, inside an if on
 * a uniform nonzero condition).  An instruction whose result is then the same everywhere is
 * computed once and held as BENT_SKIP (counted like the instruction, no lane work); its
 * column is written by a BENT_FILL entry placed before the first entry that reads the
 * column, and before every synchronisation point (eng_flush), so that whatever runs outside
 * the engine sees every column as the plain interpreter leaves it. */
#include "engine.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/util.h"

enum {
    DEFAULT_BLOCK = 2048, /* PEs per range at most, unless --block says (default_block) */
    MAX_BATCH = 1 << 14,  /* instructions held at most (then executed) */
    MIN_PARALLEL = 1 << 16, /* PE-instructions below which one thread runs a batch */
    SPIN = 1 << 11,       /* polls (about 30 us) before a waiting thread sleeps or yields */
};

enum { CH_RUN, CH_DONE, CH_FAULT = LANE_FAULT, CH_GROW = LANE_GROW };

typedef struct chunk {
    uint32_t pos;         /* next instruction */
    int state;
    int fresh;            /* active count not taken yet */
    uint32_t orv;         /* done, under eng_flush_or: the OR of its active PEs' or_reg */
    mp2_lane lx;
} chunk;

struct mp2_engine {
    mp2_sim *s;
    int plain;
    unsigned threads, block;
    mp2_bent *b;
    uint64_t *cyc;
    uint32_t n, cap;
    uint32_t *act;        /* per thread: active PEs before each held instruction */
    uint32_t nchunks;
    chunk *ch;
    unsigned run_threads; /* threads taking part in the current pass */
    uint32_t *bend;       /* a pass's ranges in a block per thread: block t from bend[t] */
    atomic_uint *next;    /* per block: the next range to take in this pass */
    mp2_task_fn *job;     /* what they run: job(job_arg, t, run_threads) on thread t */
    void *job_arg;
    int counts_valid;     /* ch[].lx.nact are the ranges' active counts now */
    int enable;           /* a held entry changes the E-bits, and the batch runs on several
                             threads: each range writes its PEs' E-bits as bytes (pe_active)
                             when it is done */
    chunk whole;          /* a short run goes over all PEs as one range */
    /* the worker pool (threads - 1 workers; the calling thread is number 0) */
    pthread_t *tid;
    unsigned nworkers;
    pthread_mutex_t mu;
    pthread_cond_t go;
    pthread_cond_t done;  /* the last worker of a job wakes a caller asleep in run_job */
    atomic_uint gen, pending;
    atomic_int waiting;   /* the caller sleeps on done */
    /* The current job's door: its generation (high 32 bits), the workers that came in
     * (DOOR_COUNT), and DOOR_CLOSED once the caller has finished it (a worker that comes
     * later does nothing) */
    atomic_ullong door;
    unsigned sleepers;
    int quit;
    int flushing;
    int or_reg;           /* eng_flush_or's register while it runs the batch, else -1 */
    int or_ok;            /* the last batch ran under it, every range: or_val its result */
    unsigned or_done;
    uint32_t or_val;
    /* Uniform registers: per register U_NONE, or the same value uval on every PE with its
     * column written (U_VALID) or not yet (U_LAZY: a BENT_FILL writes it when a consumer
     * that reads the column comes, and at every eng_flush).  full: bit L set when the E-bits
     * at enable depth L are known to be set on every PE. */
    uint8_t ust[MP2_NREGS];
    uint32_t uval[MP2_NREGS];
    uint8_t full[MP2_ENABLE_DEPTH + 1];
    /* PE memory the held entries access: nind indirect accesses (any address), and the
     * units direct ones access (umark[u] == epoch) */
    uint32_t nind;
    uint32_t epoch;
    uint32_t *umark;
    uint32_t nmark;
};

enum { U_NONE, U_VALID, U_LAZY };

#define DOOR_CLOSED (1ull << 30)
#define DOOR_COUNT (DOOR_CLOSED - 1)

typedef struct worker_arg {
    struct mp2_engine *e;
    unsigned t;
} worker_arg;

static void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

/* Run range [p0, p1) (state ch) from its next instruction to the end or its first stop. */
static void run_range(struct mp2_engine *e, chunk *ch, uint32_t p0, uint32_t p1, uint32_t *act)
{
    mp2_pe *pe = &e->s->pe;
    if (ch->fresh) {
        ch->lx.nact = pe_count_active(pe, p0, p1);
        ch->fresh = 0;
    }
    for (uint32_t k = ch->pos; k < e->n; k++) {
        const mp2_bent *b = &e->b[k];
        const uint32_t before = ch->lx.nact;
        if (b->kind != BENT_FILL) {
            if (before == 0 && !pe_is_enable((mp2_opcode)b->in->op))
                continue; /* no PE of the range is active: nothing changes */
            if (b->kind == BENT_SKIP) {
                ch->lx.div0 += b->div0 ? before : 0;
                act[k] += before;
                continue;
            }
        }
        int rc = pe_kernel(pe, b, p0, p1, &ch->lx);
        if (rc != 0) {
            ch->pos = k;
            ch->state = rc;
            return;
        }
        act[k] += before;
    }
    ch->pos = e->n;
    ch->state = CH_DONE;
    if (e->enable)
        pe_note_active(pe, p0, p1);
    if (e->or_reg >= 0)
        ch->orv = pe_or_active(pe, (unsigned)e->or_reg, p0, p1);
}

static void run_chunk(struct mp2_engine *e, uint32_t c, uint32_t *act)
{
    const uint32_t P = e->s->pe.pes, p0 = c * e->block;
    run_range(e, &e->ch[c], p0, p0 + e->block < P ? p0 + e->block : P, act);
}

/* The first range of thread t's block of a pass (t = run_threads: the number of ranges). */
static uint32_t block_lo(const struct mp2_engine *e, unsigned t)
{
    return (uint32_t)((uint64_t)e->nchunks * t / e->run_threads);
}

/* Thread t's part of a pass: the ranges of its block (the same PEs every pass, so their
 * registers stay in its cache), then any range of the other blocks not taken yet (a thread
 * that comes late, or a block whose PEs have more to do). */
static void run_share(struct mp2_engine *e, unsigned t)
{
    uint32_t *act = e->act + (size_t)t * e->cap;
    for (uint32_t k = 0, c;
         (c = mp2_claim_range(e->next, e->bend, e->run_threads, t, &k)) != UINT32_MAX;)
        if (e->ch[c].state == CH_RUN)
            run_chunk(e, c, act);
}

static void *worker(void *arg)
{
    struct mp2_engine *e = ((worker_arg *)arg)->e;
    const unsigned t = ((worker_arg *)arg)->t;
    free(arg);
    unsigned seen = 0;
    for (;;) {
        unsigned g;
        unsigned spins = 0;
        while ((g = atomic_load_explicit(&e->gen, memory_order_acquire)) == seen) {
            if (++spins < SPIN) {
                cpu_relax();
                continue;
            }
            pthread_mutex_lock(&e->mu);
            e->sleepers++;
            while ((g = atomic_load_explicit(&e->gen, memory_order_acquire)) == seen)
                pthread_cond_wait(&e->go, &e->mu);
            e->sleepers--;
            pthread_mutex_unlock(&e->mu);
            break;
        }
        seen = g;
        if (e->quit)
            return NULL;
        unsigned long long d = atomic_load(&e->door);
        if ((uint32_t)(d >> 32) != g)
            continue; /* a later job is posted (g is over): take that one */
        int in = 0; /* come in unless the caller has finished the job, or a later one */
        while ((uint32_t)(d >> 32) == g && !(d & DOOR_CLOSED) && !in)
            in = atomic_compare_exchange_weak(&e->door, &d, d + 1);
        if (!in)
            continue;
        if (t < e->run_threads)
            e->job(e->job_arg, t, e->run_threads);
        atomic_fetch_sub(&e->pending, 1);
        if (atomic_load(&e->waiting)) {
            pthread_mutex_lock(&e->mu);
            pthread_cond_signal(&e->done);
            pthread_mutex_unlock(&e->mu);
        }
    }
}

static void start_pool(struct mp2_engine *e)
{
    pthread_mutex_init(&e->mu, NULL);
    pthread_cond_init(&e->go, NULL);
    pthread_cond_init(&e->done, NULL);
    e->nworkers = e->threads - 1;
    e->tid = mp2_malloc(e->nworkers * sizeof *e->tid);
    for (unsigned i = 0; i < e->nworkers; i++) {
        worker_arg *a = mp2_malloc(sizeof *a);
        a->e = e;
        a->t = i + 1;
        if (pthread_create(&e->tid[i], NULL, worker, a) != 0) {
            mp2_error("internal error: cannot start a host thread");
            exit(MP2_EXIT_INTERNAL);
        }
    }
}

static void stop_pool(struct mp2_engine *e)
{
    if (!e->nworkers)
        return;
    pthread_mutex_lock(&e->mu);
    e->quit = 1;
    atomic_store_explicit(&e->pending, e->nworkers, memory_order_relaxed);
    atomic_fetch_add_explicit(&e->gen, 1, memory_order_release);
    pthread_cond_broadcast(&e->go);
    pthread_mutex_unlock(&e->mu);
    for (unsigned i = 0; i < e->nworkers; i++)
        pthread_join(e->tid[i], NULL);
    free(e->tid);
    e->tid = NULL;
    e->nworkers = 0;
    e->quit = 0;
    pthread_cond_destroy(&e->go);
    pthread_cond_destroy(&e->done);
    pthread_mutex_destroy(&e->mu);
}

/* fn(arg, t, run_threads) on threads t = 0 .. run_threads - 1 (the calling thread is 0), fn
 * sharing its work out as it goes, so that any thread may do all of it; returns when every
 * thread that came in has finished.  It does not wait for workers that have not come in by
 * the time the calling thread is done: on a host whose other cores are busy with other
 * processes a worker may wait long for a core. */
static void run_job(struct mp2_engine *e, mp2_task_fn *fn, void *arg)
{
    if (e->run_threads <= 1 || e->nworkers == 0) {
        e->run_threads = 1;
        fn(arg, 0, 1);
        return;
    }
    e->job = fn;
    e->job_arg = arg;
    const unsigned g = atomic_load(&e->gen) + 1; /* only this thread writes gen */
    atomic_store(&e->door, (unsigned long long)g << 32);
    atomic_store(&e->pending, 0);
    pthread_mutex_lock(&e->mu);
    atomic_store(&e->gen, g);
    if (e->sleepers)
        pthread_cond_broadcast(&e->go);
    pthread_mutex_unlock(&e->mu);
    fn(arg, 0, e->run_threads);
    /* the workers to wait for count pending down to minus those that came in before the
     * door closed */
    const unsigned target = 0u - (unsigned)(atomic_fetch_or(&e->door, DOOR_CLOSED) & DOOR_COUNT);
    /* Wait for the workers: spin a little, then sleep.  Sleeping rather than yielding lets
     * the host move a worker that waits for a busy core (another process) onto this one.
     * The flag and the count are sequentially consistent, so either the last worker sees
     * the flag or this thread sees the count at its target before it sleeps. */
    for (unsigned spins = 0; spins < SPIN; spins++) {
        if (atomic_load_explicit(&e->pending, memory_order_acquire) == target)
            return;
        cpu_relax();
    }
    pthread_mutex_lock(&e->mu);
    atomic_store(&e->waiting, 1);
    while (atomic_load(&e->pending) != target)
        pthread_cond_wait(&e->done, &e->mu);
    atomic_store(&e->waiting, 0);
    pthread_mutex_unlock(&e->mu);
}

static void share_job(void *arg, unsigned t, unsigned nt)
{
    (void)nt;
    run_share(arg, t);
}

/* One pass over every range still running, on the threads that come. */
static void pass(struct mp2_engine *e)
{
    for (unsigned b = 0; b <= e->run_threads; b++)
        e->bend[b] = block_lo(e, b);
    for (unsigned b = 0; b < e->run_threads; b++)
        atomic_init(&e->next[b], e->bend[b]);
    run_job(e, share_job, e);
}

/* The pool as the networks use it (net_set_workers): every thread of the pool. */
static void net_job(void *ctx, mp2_task_fn *fn, void *arg)
{
    struct mp2_engine *e = ctx;
    e->run_threads = e->threads;
    run_job(e, fn, arg);
}

/* PEs per range without --block: DEFAULT_BLOCK, or fewer so that each thread has at least two
 * ranges (a multiple of 64 PEs, at least 64).  Larger ranges cost less per instruction (its
 * dispatch and active count once per range) and give the host's prefetchers longer runs of
 * PE memory; at 2048 PEs a range's registers that an instruction touches (8 KB a column) stay
 * in the host's L2 cache.  On the MR brain frames (16K PEs) 2048 took 3-12 % less time than 256
 * on 1 and 2 threads; 4096 was no better, the whole array as one range worse. */
static uint32_t default_block(uint32_t pes, unsigned threads)
{
    uint64_t b = pes / (2ull * threads) / 64 * 64;
    return b < 64 ? 64 : b > DEFAULT_BLOCK ? DEFAULT_BLOCK : (uint32_t)b;
}

static void layout(struct mp2_engine *e)
{
    const uint32_t P = e->s->pe.pes;
    free(e->ch);
    e->nchunks = (P + e->block - 1) / e->block;
    e->ch = mp2_calloc(e->nchunks, sizeof *e->ch);
    e->counts_valid = 0;
    free(e->act);
    e->act = mp2_calloc((size_t)e->threads * e->cap, sizeof *e->act);
    free(e->next);
    e->next = mp2_calloc(e->threads, sizeof *e->next);
    free(e->bend);
    e->bend = mp2_calloc((size_t)e->threads + 1, sizeof *e->bend);
}

struct mp2_engine *eng_new(mp2_sim *s)
{
    struct mp2_engine *e = mp2_calloc(1, sizeof *e);
    e->s = s;
    e->threads = 1;
    e->block = default_block(s->pe.pes, 1);
    e->cap = 256;
    e->b = mp2_malloc(e->cap * sizeof *e->b);
    e->cyc = mp2_malloc(e->cap * sizeof *e->cyc);
    layout(e);
    for (unsigned r = 0; r < MP2_NREGS; r++)
        e->ust[r] = U_VALID; /* registers start zero on every PE */
    e->full[0] = 1;      /* and every PE enabled */
    e->or_reg = -1;
    return e;
}

void eng_free(struct mp2_engine *e)
{
    if (!e)
        return;
    stop_pool(e);
    free(e->b);
    free(e->cyc);
    free(e->act);
    free(e->next);
    free(e->bend);
    free(e->ch);
    free(e->umark);
    free(e);
}

void sim_set_engine(mp2_sim *s, const mp2_engine_opts *o)
{
    struct mp2_engine *e = s->eng;
    MP2_ASSERT(e && e->n == 0);
    stop_pool(e);
    e->plain = o->plain;
    e->threads = o->threads ? o->threads : 1;
    e->block = o->block ? (o->block + 63) / 64 * 64 : default_block(s->pe.pes, e->threads);
    if (e->threads > 1 && !e->plain)
        start_pool(e);
    if (s->net)
        net_set_workers(s->net, e->nworkers ? net_job : NULL, e, e->nworkers + 1);
    layout(e);
}

int eng_batching(const mp2_sim *s)
{
    return s->eng && !s->eng->plain && !s->st.tl_on && !s->pe_work;
}

int eng_flushing(const mp2_sim *s) { return s->eng && s->eng->flushing; }

static int run_batch(mp2_sim *s);

/* Bytes a load or store of PE memory (ld, st, ldx, stx) accesses; 0 for anything else. */
static unsigned access_width(const mp2_bent *b)
{
    if (b->kind != BENT_OP)
        return 0;
    switch (b->in->op) {
    case OP_ld8: case OP_st8: case OP_ldx8: case OP_stx8: return 1;
    case OP_ld16: case OP_st16: case OP_ldx16: case OP_stx16: return 2;
    case OP_ld32: case OP_st32: case OP_ldx32: case OP_stx32: return 4;
    default: return 0;
    }
}

/* Note the PE memory held entry b accesses. */
static void note_access(struct mp2_engine *e, const mp2_pe *pe, const mp2_bent *b)
{
    const unsigned width = access_width(b);
    if (!width)
        return;
    const int dir = b->uaddr || b->in->op == OP_ld8 || b->in->op == OP_ld16 ||
                    b->in->op == OP_ld32 || b->in->op == OP_st8 || b->in->op == OP_st16 ||
                    b->in->op == OP_st32;
    if (!dir || (uint64_t)b->val + width > pe->pmem_bytes) {
        e->nind++;
        return;
    }
    if (e->nmark != pe->units) {
        free(e->umark);
        e->nmark = pe->units;
        e->umark = mp2_calloc(e->nmark, sizeof *e->umark);
        e->epoch = 1;
    }
    e->umark[b->val >> MP2_UNIT_SHIFT] = e->epoch;
    e->umark[(b->val + width - 1) >> MP2_UNIT_SHIFT] = e->epoch;
}

/* No held entry may access bytes [a, a + width) of PE memory. */
static int untouched(const struct mp2_engine *e, uint32_t a, unsigned width)
{
    if (e->nind)
        return 0;
    if (!e->umark)
        return 1;
    return e->umark[a >> MP2_UNIT_SHIFT] != e->epoch &&
           e->umark[(a + width - 1) >> MP2_UNIT_SHIFT] != e->epoch;
}

/* A new batch: nothing held accesses PE memory. */
static void forget_accesses(struct mp2_engine *e)
{
    e->nind = 0;
    if (++e->epoch == 0) {
        if (e->umark)
            memset(e->umark, 0, e->nmark * sizeof *e->umark);
        e->epoch = 1;
    }
}

/* Append one entry (a full store runs first). */
static int push(mp2_sim *s, const mp2_bent *b, uint64_t cycles)
{
    struct mp2_engine *e = s->eng;
    if (e->n == e->cap) {
        if (e->cap >= MAX_BATCH) {
            if (run_batch(s) != 0) /* uniform registers may stay unwritten: held on */
                return -1;
        } else {
            e->cap *= 2;
            e->b = mp2_realloc(e->b, e->cap * sizeof *e->b);
            e->cyc = mp2_realloc(e->cyc, e->cap * sizeof *e->cyc);
            free(e->act);
            e->act = mp2_calloc((size_t)e->threads * e->cap, sizeof *e->act);
        }
    }
    e->b[e->n] = *b;
    e->cyc[e->n] = cycles;
    e->n++;
    note_access(e, &s->pe, b);
    return 0;
}

/* A store b of one value (usrc) to one address (b->val) of `width` bytes, under E-bits set on
 * every PE: when the bytes lie in uniform units and no held entry reads or writes them (so no
 * earlier entry can see the difference), it is done now, into the shadow, and held as
 * BENT_HW (the lanes raise the high-water marks).  Otherwise an ordinary entry. */
static int push_store(mp2_sim *s, mp2_bent *b, uint64_t cycles, int full, unsigned width)
{
    struct mp2_engine *e = s->eng;
    mp2_pe *pe = &s->pe;
    if (full && b->usrc && (uint64_t)b->val + width <= pe->pmem_bytes &&
        untouched(e, b->val, width) &&
        pe_uniform_unit(pe, b->val >> MP2_UNIT_SHIFT) &&
        pe_uniform_unit(pe, (b->val + width - 1) >> MP2_UNIT_SHIFT)) {
        pe_write_all(pe, b->val, &b->uval, width);
        b->kind = BENT_HW;
    }
    return push(s, b, cycles);
}

/* Register r's column must hold its value from here on. */
static int need(mp2_sim *s, unsigned r)
{
    struct mp2_engine *e = s->eng;
    if (e->ust[r] != U_LAZY)
        return 0;
    mp2_bent f;
    memset(&f, 0, sizeof f);
    f.kind = BENT_FILL;
    f.reg = (uint8_t)r;
    f.val = e->uval[r];
    e->ust[r] = U_VALID;
    return push(s, &f, 0);
}

static void set_uniform(struct mp2_engine *e, unsigned r, uint32_t v)
{
    e->ust[r] = U_LAZY;
    e->uval[r] = v;
}

static unsigned mem_width(mp2_opcode op)
{
    switch (op) {
    case OP_ldx8: case OP_stx8: return 1;
    case OP_ldx16: case OP_stx16: return 2;
    default: return 4;
    }
}

int eng_add(mp2_sim *s, const mp2_bent *bin, uint64_t cycles)
{
    struct mp2_engine *e = s->eng;
    mp2_pe *pe = &s->pe;
    mp2_bent b = *bin;
    const mp2_insn *in = b.in;
    const mp2_opcode op = (mp2_opcode)in->op;
    const unsigned d = in->a[0];
    /* the E-bits this instruction runs under are set on every PE */
    const int full = e->full[b.level];
    int rc = 0;
    switch (op) {
    case OP_if: {
        /* E = E && rA: known full when it was and rA is a nonzero uniform value */
        int now = 0;
        if (e->ust[d] != U_NONE) {
            b.usrc = 1;
            b.uval = e->uval[d];
            now = e->full[b.level - 1] && b.uval != 0;
        }
        e->full[b.level] = (uint8_t)now;
        return push(s, &b, cycles);
    }
    case OP_all:
        e->full[b.level] = 1;
        return push(s, &b, cycles);
    case OP_else:
        e->full[b.level] = 0;
        return push(s, &b, cycles);
    case OP_endif:
    case OP_endall:
        return push(s, &b, cycles);
    case OP_li:
    case OP_lif:
    case OP_lis:
        if (full) {
            set_uniform(e, d, b.val);
            b.kind = BENT_SKIP;
        } else if (e->ust[d] != U_NONE && e->uval[d] == b.val) {
            b.kind = BENT_SKIP; /* the active PEs already hold it */
        } else {
            rc = need(s, d);
            e->ust[d] = U_NONE;
        }
        return rc ? rc : push(s, &b, cycles);
    case OP_st8: case OP_st16: case OP_st32:
        if (e->ust[d] != U_NONE) {
            b.usrc = 1; /* the same value to the same address on every active PE */
            b.uval = e->uval[d];
        }
        return push_store(s, &b, cycles, full, op == OP_st8 ? 1 : op == OP_st16 ? 2 : 4);
    case OP_ldx8: case OP_ldx16: case OP_ldx32:
    case OP_stx8: case OP_stx16: case OP_stx32: {
        const int store = op == OP_stx8 || op == OP_stx16 || op == OP_stx32;
        const unsigned ra = in->a[1], width = mem_width(op);
        if (e->ust[ra] != U_NONE &&
            (uint64_t)(uint32_t)(e->uval[ra] + in->imm) + width <= pe->pmem_bytes) {
            /* one address for every PE: a direct access (a bad one faults in the lanes) */
            b.uaddr = 1;
            b.val = e->uval[ra] + in->imm;
        } else if ((rc = need(s, ra)) != 0) {
            return rc;
        }
        if (store) {
            if (e->ust[d] != U_NONE) {
                b.usrc = 1;
                b.uval = e->uval[d];
            }
            return b.uaddr ? push_store(s, &b, cycles, full, width) : push(s, &b, cycles);
        }
        if (!full && (rc = need(s, d)) != 0)
            return rc;
        e->ust[d] = U_NONE;
        return push(s, &b, cycles);
    }
    default:
        break;
    }
    if (pe_is_elementwise(op)) {
        /* the register operands after rD */
        const char *fmt = mp2_ops[op].format;
        unsigned slot = 0, nin = 0, ins[MP2_MAX_OPERANDS];
        int uni = 1;
        for (const char *k = fmt; *k; k++) {
            if (*k == 'r' && slot > 0) {
                ins[nin++] = in->a[slot];
                uni &= e->ust[in->a[slot]] != U_NONE;
            }
            if (isa_slot_kind(*k))
                slot++;
        }
        if (uni) {
            /* computed once */
            uint64_t d0 = 0;
            const uint32_t v = pe_uniform_value(&b, e->uval, &d0);
            b.div0 = d0 != 0;
            b.val = v;
            if (full) {
                set_uniform(e, d, v);
                b.kind = BENT_SKIP;
            } else if (e->ust[d] != U_NONE && e->uval[d] == v) {
                b.kind = BENT_SKIP;
            } else {
                if ((rc = need(s, d)) != 0)
                    return rc;
                e->ust[d] = U_NONE;
                b.kind = BENT_SETV;
            }
            return push(s, &b, cycles);
        }
        for (unsigned i = 0; i < nin; i++)
            if ((rc = need(s, ins[i])) != 0)
                return rc;
    }
    /* anything else writing rD (identity, direct loads, element-wise ops on varying
     * operands): where some PE keeps its old value, the column must hold it */
    if (!full && (rc = need(s, d)) != 0)
        return rc;
    e->ust[d] = U_NONE;
    return push(s, &b, cycles);
}

void eng_untrack(mp2_sim *s, const mp2_insn *in)
{
    struct mp2_engine *e = s->eng;
    if (!e)
        return;
    const mp2_opcode op = (mp2_opcode)in->op;
    const char *fmt = mp2_ops[op].format;
    if (fmt[0] != 'r' || op == OP_if)
        return;
    switch (op) {
    case OP_st8: case OP_st16: case OP_st32: case OP_stx8: case OP_stx16: case OP_stx32:
    case OP_rstx32:
        return; /* rD is read */
    default:
        e->ust[in->a[0]] = U_NONE;
    }
}

/* A short run: every instruction on all PEs at once (ranges would only add overhead). */
static void flush_whole(struct mp2_engine *e)
{
    mp2_pe *pe = &e->s->pe;
    chunk *ch = &e->whole;
    memset(ch, 0, sizeof *ch);
    ch->lx.nact = pe->nactive;
    for (;;) {
        run_range(e, ch, 0, pe->pes, e->act);
        if (ch->state != CH_GROW)
            break;
        pe_materialise_need(pe, &ch->lx);
        ch->state = CH_RUN;
    }
}

static void flush_ranges(struct mp2_engine *e)
{
    mp2_pe *pe = &e->s->pe;
    for (uint32_t c = 0; c < e->nchunks; c++) {
        chunk *ch = &e->ch[c];
        ch->pos = 0;
        ch->state = CH_RUN;
        ch->fresh = !e->counts_valid;
        ch->lx.div0 = 0;
    }
    for (;;) {
        pass(e);
        /* ranges that would write into uniform units: the units materialised between passes
         * (no range runs meanwhile), then those ranges go on */
        int grow = 0;
        for (uint32_t c = 0; c < e->nchunks; c++)
            if (e->ch[c].state == CH_GROW) {
                pe_materialise_need(pe, &e->ch[c].lx);
                e->ch[c].state = CH_RUN;
                grow = 1;
            }
        if (!grow)
            break;
    }
}

/* eng_flush, and with or_reg >= 0 eng_flush_or's OR of that register (nothing held: no
 * batch runs, the caller folds the column as it is). */
static int flush_held(mp2_sim *s, int or_reg)
{
    struct mp2_engine *e = s->eng;
    if (!e || e->flushing)
        return 0;
    e->or_ok = 0;
    /* whatever reads the array next sees every register's column */
    for (unsigned r = 0; r < MP2_NREGS; r++)
        if (need(s, r) != 0)
            return -1;
    e->or_reg = or_reg;
    const int rc = run_batch(s);
    e->or_reg = -1;
    return rc;
}

int eng_flush(mp2_sim *s) { return flush_held(s, -1); }

int eng_flush_or(mp2_sim *s, unsigned r) { return flush_held(s, (int)r); }

int eng_or_result(mp2_sim *s, unsigned r, uint32_t *v)
{
    struct mp2_engine *e = s->eng;
    if (!e || !e->or_ok || e->or_done != r)
        return 0;
    e->or_ok = 0;
    *v = e->or_val;
    return 1;
}

static int run_batch(mp2_sim *s)
{
    struct mp2_engine *e = s->eng;
    if (e->n == 0)
        return 0;
    mp2_pe *pe = &s->pe;
    const uint64_t work = (uint64_t)e->n * pe->pes;
    const int whole = e->n < 3 || e->nchunks == 1;
    e->run_threads = !whole && work >= MIN_PARALLEL ? e->threads : 1;
    int enable = 0;
    for (uint32_t k = 0; k < e->n; k++)
        enable |= e->b[k].kind != BENT_FILL && pe_is_enable((mp2_opcode)e->b[k].in->op);
    /* On several threads each range writes its own PEs' bytes, so that no thread reads the
     * E-bits of PEs another one runs (the line would have to move back for its next write);
     * on one thread pe_active makes them when they are read, if ever. */
    e->enable = enable && e->run_threads > 1;
    for (unsigned t = 0; t < e->run_threads; t++)
        memset(e->act + (size_t)t * e->cap, 0, e->n * sizeof *e->act);
    const chunk *first = e->ch;
    uint32_t nch = e->nchunks;
    if (whole) {
        flush_whole(e);
        first = &e->whole;
        nch = 1;
    } else {
        flush_ranges(e);
    }
    uint32_t kf = e->n, cf = 0, nact = 0;
    uint64_t div0 = 0;
    for (uint32_t c = 0; c < nch; c++) {
        const chunk *ch = &first[c];
        if (ch->state == CH_FAULT && ch->pos < kf) {
            kf = ch->pos;
            cf = c;
        }
        nact += ch->lx.nact;
        div0 += ch->lx.div0;
    }
    for (uint32_t k = 0; k < kf; k++)
        for (unsigned t = 1; t < e->run_threads; t++)
            e->act[k] += e->act[(size_t)t * e->cap + k];
    /* split over processes: the machine's counts and first fault */
    const uint32_t kg = s->par ? s->par->flush(s, e->act, e->n, kf, nact) : kf;
    for (uint32_t k = 0; k < kg; k++) {
        if (e->b[k].kind == BENT_FILL)
            continue; /* not an instruction */
        sim_account_plural(s, e->b[k].pc, e->b[k].in, e->cyc[k], e->act[k], NULL);
    }
    const uint32_t n = e->n;
    e->n = 0;
    forget_accesses(e);
    if (kg < n) {
        e->counts_valid = 0;
        if (enable)
            pe->active_stale = 1; /* a range that stopped has not written its bytes */
        e->flushing = 1;
        s->acu.pc = e->b[kg].pc;
        if (kf == kg)
            pe_lane_fault(s, &first[cf].lx);
        if (s->par)
            s->par->agree(s, kf == kg ? -1 : 0);
        e->flushing = 0;
        return -1;
    }
    /* the ranges' counts stay valid unless a run over all PEs moved the E-bits */
    if (!whole)
        e->counts_valid = 1;
    else if (enable)
        e->counts_valid = 0;
    pe->nactive = nact;
    if (enable)
        pe->active_stale = !e->enable; /* or every range wrote its PEs' bytes */
    if (e->or_reg >= 0) {
        uint32_t x = 0;
        for (uint32_t c = 0; c < nch; c++)
            x |= first[c].orv;
        e->or_val = x;
        e->or_done = (unsigned)e->or_reg;
        e->or_ok = 1;
    }
    pe->div_by_zero += div0;
    return 0;
}

void eng_mask_changed(mp2_sim *s)
{
    if (s->eng)
        s->eng->counts_valid = 0;
}
