/* testutil.h — small helpers shared by the cmocka tests: a machine built in code (so unit
 * tests do not depend on the config files' values), a deterministic random generator, a
 * text file written, and the networks' work on real host threads (include after
 * cmocka.h). */
#ifndef MP2_TESTUTIL_H
#define MP2_TESTUTIL_H

#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "mp2/isa.h"
#include "mp2/machine.h"
#include "mp2/net.h"

/* net_set_workers' runner on real host threads: fn on new threads 1 .. nt-1 and on the
 * calling thread as 0 (ctx: nt). */
typedef struct trun {
    mp2_task_fn *fn;
    void *arg;
    unsigned t, nt;
} trun;

static inline void *trun_main(void *p)
{
    trun *a = p;
    a->fn(a->arg, a->t, a->nt);
    return NULL;
}

static inline void thread_run(void *ctx, mp2_task_fn *fn, void *arg)
{
    enum { MAXT = 8 };
    const unsigned nt = *(const unsigned *)ctx;
    pthread_t tid[MAXT];
    trun a[MAXT];
    assert_true(nt >= 2 && nt <= MAXT);
    for (unsigned t = 1; t < nt; t++) {
        a[t] = (trun){fn, arg, t, nt};
        assert_int_equal(pthread_create(&tid[t], NULL, trun_main, &a[t]), 0);
    }
    fn(arg, 0, nt);
    for (unsigned t = 1; t < nt; t++)
        pthread_join(tid[t], NULL);
}

/* Two instructions the same, field by field: the bytes between a struct's fields are not
 * part of its value (a build with other instrumentation leaves them otherwise). */
#define assert_insn_equal(x, y)                                                                \
    do {                                                                                       \
        const mp2_insn *x_ = (x), *y_ = (y);                                                   \
        assert_int_equal(x_->op, y_->op);                                                      \
        assert_memory_equal(x_->a, y_->a, sizeof x_->a);                                       \
        assert_int_equal(x_->imm, y_->imm);                                                    \
    } while (0)

/* An MP-2-like machine of nx x ny PEs, 4x4 clusters, with simple round-number costs. */
static inline void test_machine(mp2_machine *m, uint32_t nx, uint32_t ny)
{
    memset(m, 0, sizeof *m);
    strcpy(m->name, "test");
    m->nxproc = nx;
    m->nyproc = ny;
    m->pes = nx * ny;
    m->cluster_x = m->cluster_y = 4;
    m->clock_mhz = 12.5;
    m->regs = 64;
    m->pmem_bytes = 65536;
    m->alu_bits = 32;
    m->bcast_queue = 8;
    m->acu_issue = 1;
    m->array_sustain = 1;
    for (int c = 0; c < CLASS_COUNT; c++)
        m->cost[c] = (uint32_t)(c + 1);
    m->xnet_bits_per_clock = 1;
    m->xnet_setup = 4;
    m->xnet_hop = 1;
    m->router_bits_per_clock = 1;
    m->router_setup = 8;
    m->router_stages = 3;
    m->reduce_setup = 6;
    m->reduce_step = 2;
    m->scan_step = 3;
}

static inline uint32_t test_rand(uint32_t *x)
{
    *x ^= *x << 13;
    *x ^= *x >> 17;
    *x ^= *x << 5;
    return *x;
}

/* Write n bytes to path (the test fails if it cannot). */
static inline void test_write_bytes(const char *path, const void *data, size_t n)
{
    FILE *fp = fopen(path, "wb");
    assert_non_null(fp);
    assert_int_equal(fwrite(data, 1, n, fp), n);
    assert_int_equal(fclose(fp), 0);
}

/* Write text to path (the test fails if it cannot). */
static inline void test_write_text(const char *path, const char *text)
{
    test_write_bytes(path, text, strlen(text));
}

#endif
