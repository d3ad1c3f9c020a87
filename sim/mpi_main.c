/* mpi_main.c — bin/mp2sim-mpi: bin/mp2sim with the PE array split over MPI ranks (Open MPI).
 *   mpirun -np K bin/mp2sim-mpi TRACE [the options of mp2sim]
 * Rank r holds PEs [r P/K, (r+1) P/K) of the P-PE machine (whole rows) and only their
 * registers and memory; every rank runs the ACU; sim/mpi_net.c makes the networks and the
 * counts the machine's, so every simulated number is the one bin/mp2sim gives.  Rank 0
 * writes the outputs (the image, the per-PE table and the dump gathered to it), after a run
 * that halted, together; the stats' "host" object gets the ranks, their seconds in MPI calls
 * and their peak memory.  Exit status as mp2sim's, the same on every rank. */
#include <mpi.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>

#include "mp2/cli.h"
#include "mp2/profile.h"
#include "mp2/sim.h"
#include "mp2/util.h"
#include "mpi_net.h"

static const char usage[] =
    "usage: mpirun -np K mp2sim-mpi [--machine CFG] TRACE [--stats F.json] [--profile F.prof]\n"
    "                         [--timeline F.json] [--image F.png] [--dump F.pmem] [--pe-stats F.tsv]\n"
    "                         [--progress] [--quiet]\n"
    MP2_CLI_OPTIONS_HELP
    "The PE array is split over the K ranks by whole rows: K must divide the machine's rows\n"
    "and give every rank a power-of-two number of PEs (else exit 2).  Every result is the\n"
    "one bin/mp2sim gives; rank 0 writes the outputs.\n"
    "exit status: 0 halted, 1 internal error, 2 bad input, 3 simulated fault\n";

static int finish(int status)
{
    MPI_Finalize();
    return status;
}

/* The same status on every rank: rank 0's if it is worse. */
static int agree_status(int status)
{
    int all = status;
    MPI_Allreduce(&status, &all, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    return all;
}

/* ---- the image's bytes of this rank's PEs into PE memory ----
 * sim_stream_image reads only the chunks of a chunked image that hold these PEs (a
 * single-stream image is decoded whole and the rest skipped). */

static int load_range(mp2_sim *s)
{
    const mp2_program *p = s->prog;
    if (p->pmem.bytes == 0) {
        s->st.pmem_image_bytes = 0;
        return 0;
    }
    return sim_stream_image(s, 1);
}

/* ---- the machine's numbers from the ranks' PEs ---- */

/* PMEM high water and divisions by zero over every rank, as sim_run computes them. */
static void combine_pe_counts(mp2_sim *s, mpi_ctx *c)
{
    const mp2_pe *pe = &s->pe;
    uint64_t sum = 0, touched = 0;
    struct { int v, i; } best = {0, (int)pe->base}, gbest;
    for (uint32_t p = 0; p < pe->pes; p++) {
        uint32_t h = pe->hw[p];
        sum += h;
        if ((int)h > best.v) {
            best.v = (int)h;
            best.i = (int)(pe->base + p);
        }
        touched += h > 0;
    }
    uint64_t loc[3] = {sum, touched, s->pe_div0}, all[3];
    double t0 = MPI_Wtime();
    MPI_Allreduce(loc, all, 3, MPI_UINT64_T, MPI_SUM, MPI_COMM_WORLD);
    MPI_Allreduce(&best, &gbest, 1, MPI_2INT, MPI_MAXLOC, MPI_COMM_WORLD);
    mpi_add_seconds(c, MPI_Wtime() - t0);
    s->st.hw_max = (uint32_t)gbest.v;
    s->st.hw_max_pe = gbest.v ? (uint32_t)gbest.i : 0;
    s->st.hw_pes_touched = (uint32_t)all[1];
    s->st.hw_mean = s->m->pes ? (double)all[0] / s->m->pes : 0;
    s->st.div_by_zero = s->st.div_by_zero - s->pe_div0 + all[2];
}

/* The frame: each rank's pixels, OR'd together on rank 0 (malloc'd there, NULL elsewhere). */
static uint8_t *gather_frame(mp2_sim *s, int rank, uint32_t *w, uint32_t *h)
{
    uint8_t *pix = sim_frame(s, w, h);
    size_t n = (size_t)*w * *h;
    uint8_t *all = rank == 0 ? mp2_malloc(n) : NULL;
    MPI_Reduce(pix, all, (int)n, MPI_UINT8_T, MPI_BOR, 0, MPI_COMM_WORLD);
    free(pix);
    return all;
}

/* The end state (memory up to the highest byte any PE touched or the image size; registers;
 * ACU registers) written by rank 0 as sim_dump writes it, one rank's PEs at a time: each
 * rank packs its PEs' memory and register columns and sends them in rank order, so rank 0
 * holds its own share and one other rank's, never the whole machine. */
static int dump_gathered(mp2_sim *s, int rank, int size, const char *path)
{
    const mp2_pe *pe = &s->pe;
    const uint32_t P = s->m->pes, n = pe->pes;
    const uint32_t bytes =
        s->st.pmem_image_bytes > s->st.hw_max ? s->st.pmem_image_bytes : s->st.hw_max;
    const size_t mem_n = (size_t)n * bytes, reg_n = (size_t)MP2_NREGS * n;
    uint8_t *mine = mp2_calloc(mem_n + 1, 1);
    pe_gather(pe, 0, n, bytes, mine);
    int ok = 1;
    if (rank != 0) {
        MPI_Send(mine, (int)mem_n, MPI_BYTE, 0, 1, MPI_COMM_WORLD);
        MPI_Send(pe->reg, (int)reg_n, MPI_UINT32_T, 0, 2, MPI_COMM_WORLD);
    } else {
        pmem_writer *w = pmem_writer_open(path, P, bytes, 1, MP2_PMEM_ZLIB, 0);
        ok = w != NULL;
        uint8_t *mem = mp2_malloc(mem_n + 1);
        uint32_t *reg = mp2_malloc(reg_n * sizeof *reg);
        for (int r = 0; r < size; r++) {
            const uint8_t *m = mine;
            const uint32_t *g = pe->reg;
            if (r > 0) { /* every rank holds as many PEs as rank 0 (the rank rule) */
                MPI_Recv(mem, (int)mem_n, MPI_BYTE, r, 1, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
                MPI_Recv(reg, (int)reg_n, MPI_UINT32_T, r, 2, MPI_COMM_WORLD,
                         MPI_STATUS_IGNORE);
                m = mem;
                g = reg;
            }
            if (ok && pmem_writer_put(w, (uint32_t)r * n, (uint32_t)(r + 1) * n, m, bytes, NULL,
                                      g, 1, n) != 0)
                ok = 0;
        }
        if (w && ok)
            ok = pmem_writer_close(w, s->acu.s) == 0;
        else if (w)
            pmem_writer_abort(w);
        free(mem);
        free(reg);
    }
    free(mine);
    return ok ? 0 : -1;
}

/* The per-PE table on rank 0: the ranks' high-water marks and enabled cycles gathered. */
static int pe_stats_gathered(mp2_sim *s, int rank, const char *path)
{
    const uint32_t P = s->m->pes, n = s->pe.pes;
    uint32_t *hw = rank == 0 ? mp2_malloc((size_t)P * sizeof *hw) : NULL;
    uint64_t *work = rank == 0 ? mp2_malloc((size_t)P * sizeof *work) : NULL;
    MPI_Gather(s->pe.hw, (int)n, MPI_UINT32_T, hw, (int)n, MPI_UINT32_T, 0, MPI_COMM_WORLD);
    MPI_Gather(s->pe_work, (int)n, MPI_UINT64_T, work, (int)n, MPI_UINT64_T, 0, MPI_COMM_WORLD);
    int rc = 0;
    if (rank == 0) {
        mp2_sim v = *s; /* a view of the whole machine for the writer */
        v.pe.pes = P;
        v.pe.base = 0;
        v.pe.ny = s->m->nyproc;
        v.pe.hw = hw;
        v.pe_work = work;
        rc = stats_write_pe(&v, path);
    }
    free(hw);
    free(work);
    return rc;
}

/* The "host" object's MPI members: ranks, per-rank seconds in MPI calls, CPU seconds and
 * peak resident memory (rank 0 gets them; NULL elsewhere). */
static char *host_members(mpi_ctx *c, int rank, int size, double cpu)
{
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    double mine[4] = {mpi_seconds(c), cpu, (double)ru.ru_maxrss, (double)mpi_calls(c)};
    double *all = rank == 0 ? mp2_malloc((size_t)size * 4 * sizeof *all) : NULL;
    MPI_Gather(mine, 4, MPI_DOUBLE, all, 4, MPI_DOUBLE, 0, MPI_COMM_WORLD);
    if (rank != 0)
        return NULL;
    size_t cap = 256 + (size_t)size * 96, len = 0;
    char *b = mp2_malloc(cap);
    static const char *const names[4] = {"mpi_seconds", "rank_cpu_seconds", "rank_max_rss_kib",
                                         "mpi_calls"};
    len += (size_t)snprintf(b + len, cap - len, "\"mpi_ranks\": %d", size);
    for (int k = 0; k < 4; k++) {
        len += (size_t)snprintf(b + len, cap - len, ", \"%s\": [", names[k]);
        for (int r = 0; r < size; r++)
            len += (size_t)snprintf(b + len, cap - len, k == 0 || k == 1 ? "%s%.6f" : "%s%.0f",
                                    r ? ", " : "", all[4 * r + k]);
        len += (size_t)snprintf(b + len, cap - len, "]");
    }
    free(all);
    return b;
}

int main(int argc, char **argv)
{
    MPI_Init(&argc, &argv);
    int rank = 0, size = 1;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    mp2_set_progname(argv[0]);
    if (rank != 0) {
        /* every rank reads the same input and reaches the same verdict: rank 0 says it */
        int fd = open("/dev/null", O_WRONLY);
        if (fd >= 0) {
            dup2(fd, STDOUT_FILENO);
            dup2(fd, STDERR_FILENO);
            close(fd);
        }
    }
    mp2_cli c;
    int pr = cli_parse(&c, argc, argv, (unsigned)size); /* the cores, shared */
    if (pr == 1) {
        if (rank == 0)
            fputs(usage, stdout);
        return finish(rank == 0 && mp2_stdout_check() != 0 ? MP2_EXIT_INTERNAL : MP2_EXIT_OK);
    }
    if (pr != 0)
        return finish(MP2_EXIT_INPUT);
    const char *trace_path = c.trace_path, *stats_path = c.stats_path, *prof_path = c.prof_path;
    const char *tl_path = c.tl_path, *image_path = c.image_path, *dump_path = c.dump_path;
    const char *pe_path = c.pe_path;
    const int quiet = c.quiet, progress = c.progress;
    mp2_engine_opts eo = c.eo;
    if (!trace_path) {
        if (rank == 0)
            fputs(usage, stderr);
        return finish(MP2_EXIT_INPUT);
    }

    /* Every output path is checked (by rank 0) before the run. */
    int status = MP2_EXIT_INPUT;
    if (rank == 0) {
        const char *outs[] = {stats_path, prof_path, tl_path, image_path, dump_path, pe_path};
        status = MP2_EXIT_OK;
        for (size_t k = 0; k < sizeof outs / sizeof outs[0]; k++)
            if (outs[k] && mp2_out_check(outs[k]) != 0)
                status = MP2_EXIT_INPUT;
    }
    MPI_Bcast(&status, 1, MPI_INT, 0, MPI_COMM_WORLD);
    if (status != MP2_EXIT_OK)
        return finish(status);
    mp2_out_defer();

    status = MP2_EXIT_INPUT;
    mp2_machine m;
    mp2_program prog;
    mp2_sim sim;
    mpi_ctx *ctx = NULL;
    char *host = NULL;
    memset(&sim, 0, sizeof sim);
    if (trace_load(&prog, trace_path) != 0) {
        mp2_out_finish(0);
        return finish(agree_status(MP2_EXIT_INPUT));
    }
    if (cli_machine(&c, &prog, &m) != 0)
        goto out;
    char why[512];
    if (mpi_rank_rule(&m, size, why, sizeof why) != 0) {
        mp2_error("%s", why);
        goto out;
    }
    if (image_path && !prog.output.present) {
        mp2_error("%s: --image given but the trace has no .output directive", trace_path);
        goto out;
    }
    if (sim_check_program(&m, &prog) != 0)
        goto out;
    const uint32_t per = m.pes / (uint32_t)size;
    if (sim_init_range(&sim, &m, &prog, tl_path != NULL, per * (uint32_t)rank, per) != 0)
        goto out;
    if (prog.pmem.present && load_range(&sim) != 0)
        goto out;
    status = MP2_EXIT_OK;
out:
    /* a bad input is the same on every rank, but a rank's host may refuse what others take */
    status = agree_status(status);
    if (status != MP2_EXIT_OK)
        goto done;
    ctx = mpi_attach(&sim, MPI_COMM_WORLD);
    sim.max_cycles = c.max_cycles;
    sim_set_engine(&sim, &eo);
    if (pe_path)
        sim_track_pe_work(&sim);
    if (rank == 0 && progress)
        sim_progress_on(&sim, 0.25, 1);
    else if (rank == 0 && !quiet && isatty(STDERR_FILENO))
        sim_progress_on(&sim, 0.25, 0);

    MPI_Barrier(MPI_COMM_WORLD);
    double t0 = cli_wall_seconds(), c0 = cli_cpu_seconds();
    int rc = sim_run(&sim);
    if (rc == 0)
        combine_pe_counts(&sim, ctx);
    sim.st.host_seconds = cli_wall_seconds() - t0;
    sim.st.host_cpu_seconds = cli_cpu_seconds() - c0;
    sim.st.host_threads = eo.plain ? 1 : eo.threads;
    if (rc != 0) {
        mp2_error("%s", sim.fault);
        status = MP2_EXIT_FAULT;
        goto done;
    }
    host = host_members(ctx, rank, size, sim.st.host_cpu_seconds);
    sim.st.host_extra = host;
    if (rank == 0 && sim.st.unclosed_regions)
        mp2_error("warning: %llu region(s) still open at halt were closed there",
                  (unsigned long long)sim.st.unclosed_regions);
    if (rank == 0 && stats_path && stats_write_json(&sim, stats_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (rank == 0 && prof_path && stats_write_profile(&sim, prof_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (rank == 0 && tl_path && stats_write_timeline(&sim, tl_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (pe_path && pe_stats_gathered(&sim, rank, pe_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (image_path) {
        uint32_t w, h;
        uint8_t *pix = gather_frame(&sim, rank, &w, &h);
        if (rank == 0 && mp2_png_write_gray8(image_path, pix, w, h) != 0)
            status = MP2_EXIT_INTERNAL;
        free(pix);
    }
    if (dump_path && dump_gathered(&sim, rank, size, dump_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (rank == 0 && !quiet)
        stats_print_summary(&sim, stdout);
    if (rank == 0 && mp2_stdout_check() != 0 && status == MP2_EXIT_OK)
        status = MP2_EXIT_INTERNAL;
    if (rank == 0 && mp2_out_finish(status == MP2_EXIT_OK) != 0)
        status = MP2_EXIT_INTERNAL;
    status = agree_status(status);
done:
    if (status != MP2_EXIT_OK)
        mp2_out_finish(0);
    free(host);
    mpi_detach(ctx);
    sim_free(&sim);
    trace_free(&prog);
    return finish(status);
}
