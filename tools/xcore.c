/* xcore.c — what sharing PE data between two host threads costs on this host (make bench).
 *
 * With two threads, each runs the passes of its own PEs, but every router operation reads
 * what the other thread's PEs hold: a store's plan reads every sender's target, address and
 * E-bit, its writes read every sender's value, a load reads any PE's memory.  A cache line
 * one core has written and the other has since read must be taken back before the writer
 * writes it again.  This measures that on the host, on a buffer of the size of one register
 * column's share of a thread (8K PEs x 4 bytes, three columns), in three ways:
 *   alone        thread A rewrites the buffer; thread B only hands over
 *   after read   thread A rewrites the buffer after thread B has read it
 *   read remote  thread A reads the buffer after thread B has written it
 * and prints the time per 64-byte line of each (medians of 5 runs of up to 4000 rounds).
 * Usage: xcore-bench [KB] (default 96). */
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum { MAX_ROUNDS = 4000, RUNS = 5, LINE = 64 };
enum { ALONE, AFTER_READ, READ_REMOTE, MODES };

static uint32_t *buf;
static size_t words;
static atomic_int turn; /* round r: 2r + 1 thread B's turn, 2r + 2 thread A's; -1 ends */
static int mode, rounds; /* rounds a run: about 384 MiB of the buffer, 4 .. MAX_ROUNDS */
static atomic_uint sink;

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static void wait_for(int want)
{
    while (atomic_load_explicit(&turn, memory_order_acquire) != want)
        ;
}

static uint32_t read_all(void)
{
    uint32_t x = 0;
    for (size_t i = 0; i < words; i += LINE / sizeof *buf)
        x += buf[i];
    return x;
}

static void write_all(uint32_t v)
{
    for (size_t i = 0; i < words; i++)
        buf[i] += v;
}

static void *thread_b(void *arg)
{
    (void)arg;
    for (int r = 0;; r++) {
        int t;
        while ((t = atomic_load_explicit(&turn, memory_order_acquire)) != 2 * r + 1)
            if (t < 0)
                return NULL;
        if (mode == AFTER_READ)
            atomic_fetch_add_explicit(&sink, read_all(), memory_order_relaxed);
        else if (mode == READ_REMOTE)
            write_all((uint32_t)r);
        atomic_store_explicit(&turn, 2 * r + 2, memory_order_release);
    }
}

/* ns per line of thread A's part in one run of `mode` */
static double run(void)
{
    pthread_t b;
    atomic_store(&turn, 0);
    if (pthread_create(&b, NULL, thread_b, NULL) != 0) {
        fprintf(stderr, "xcore-bench: cannot start a thread\n");
        exit(1);
    }
    double spent = 0;
    for (int r = 0; r < rounds; r++) {
        const double t0 = now();
        if (mode == READ_REMOTE)
            atomic_fetch_add_explicit(&sink, read_all(), memory_order_relaxed);
        else
            write_all((uint32_t)r);
        spent += now() - t0;
        atomic_store_explicit(&turn, 2 * r + 1, memory_order_release);
        wait_for(2 * r + 2);
    }
    atomic_store(&turn, -1);
    pthread_join(b, NULL);
    return spent / rounds / (double)(words * sizeof *buf / LINE) * 1e9;
}

static int cmp(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    long kb = argc > 1 ? 0 : 96;
    for (const char *c = argc > 1 ? argv[1] : ""; *c && kb <= 1 << 20; c++)
        kb = *c >= '0' && *c <= '9' && (kb || *c != '0') ? kb * 10 + (*c - '0') : -1;
    if (argc > 2 || kb < 1 || kb > 1 << 20) {
        fprintf(stderr, "usage: xcore-bench [KB, a whole number 1 .. 1048576]\n");
        return 2;
    }
    words = (size_t)kb * 1024 / sizeof *buf;
    rounds = (int)((384l << 10) / kb);
    rounds = rounds < 4 ? 4 : rounds > MAX_ROUNDS ? MAX_ROUNDS : rounds;
    buf = calloc(words, sizeof *buf);
    if (!buf) {
        fprintf(stderr, "xcore-bench: out of memory\n");
        return 1;
    }
    double med[MODES];
    for (mode = 0; mode < MODES; mode++) {
        double t[RUNS];
        for (int i = 0; i < RUNS; i++)
            t[i] = run();
        qsort(t, RUNS, sizeof *t, cmp);
        med[mode] = t[RUNS / 2];
    }
    printf("xcore: per 64-byte line of %ld KB, two threads: rewritten %.1f ns alone, "
           "%.1f ns after the other thread read it; read %.1f ns after the other wrote it\n",
           kb, med[ALONE], med[AFTER_READ], med[READ_REMOTE]);
    free(buf);
    return 0;
}
