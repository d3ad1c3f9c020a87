/* cli.c — the command line of bin/mp2sim and bin/mp2sim-mpi (see mp2/cli.h). */
#include "mp2/cli.h"

#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mp2/util.h"

int cli_parse(mp2_cli *c, int argc, char **argv, unsigned share)
{
    memset(c, 0, sizeof *c);
    c->max_cycles = 10000000000ull;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN) / (long)(share ? share : 1);
    c->eo.threads = ncpu > 256 ? 256 : ncpu > 0 ? (unsigned)ncpu : 1; /* as --threads allows */
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char **opt = NULL;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            return 1;
        } else if (strcmp(a, "--quiet") == 0 || strcmp(a, "-q") == 0) {
            c->quiet = 1;
            continue;
        } else if (strcmp(a, "--progress") == 0) {
            c->progress = 1;
            continue;
        } else if (strcmp(a, "--max-cycles") == 0) {
            uint64_t v;
            if (i + 1 >= argc || mp2_parse_u64(argv[i + 1], 0, UINT64_MAX, &v) != 0)
                return mp2_error("--max-cycles %s: expected a number of cycles, 0..%llu (0: no "
                                 "limit)", i + 1 < argc ? argv[i + 1] : "",
                                 (unsigned long long)UINT64_MAX);
            c->max_cycles = v;
            i++;
            continue;
        } else if (strcmp(a, "--threads") == 0 || strcmp(a, "--block") == 0) {
            const int thr = a[2] == 't';
            const uint64_t hi = thr ? 256u : 1u << 20;
            uint64_t v;
            if (i + 1 >= argc || mp2_parse_u64(argv[i + 1], 1, hi, &v) != 0)
                return mp2_error(thr ? "%s %s: expected a number of threads, 1..%llu"
                                     : "%s %s: expected a number of PEs, 1..%llu",
                                 a, i + 1 < argc ? argv[i + 1] : "", (unsigned long long)hi);
            if (thr)
                c->eo.threads = (unsigned)v;
            else
                c->eo.block = (unsigned)v;
            i++;
            continue;
        } else if (strcmp(a, "--engine") == 0) {
            if (i + 1 >= argc || (strcmp(argv[i + 1], "plain") && strcmp(argv[i + 1], "blocked")))
                return mp2_error("--engine %s: expected plain or blocked",
                                 i + 1 < argc ? argv[i + 1] : "");
            c->eo.plain = strcmp(argv[++i], "plain") == 0;
            continue;
        } else if (strcmp(a, "--machine") == 0) {
            opt = &c->machine_path;
        } else if (strcmp(a, "--stats") == 0) {
            opt = &c->stats_path;
        } else if (strcmp(a, "--profile") == 0) {
            opt = &c->prof_path;
        } else if (strcmp(a, "--timeline") == 0) {
            opt = &c->tl_path;
        } else if (strcmp(a, "--image") == 0) {
            opt = &c->image_path;
        } else if (strcmp(a, "--dump") == 0) {
            opt = &c->dump_path;
        } else if (strcmp(a, "--pe-stats") == 0) {
            opt = &c->pe_path;
        } else if (a[0] == '-' && a[1]) {
            return mp2_error("unknown option '%s' (try --help)", a);
        } else if (!c->trace_path) {
            c->trace_path = a;
            continue;
        } else {
            return mp2_error("more than one trace given ('%s', '%s')", c->trace_path, a);
        }
        if (i + 1 >= argc)
            return mp2_error("%s needs an argument", a);
        *opt = argv[++i];
    }
    return 0;
}

int cli_machine(const mp2_cli *c, const mp2_program *prog, mp2_machine *m)
{
    if (c->machine_path)
        return machine_load(m, c->machine_path);
    if (!prog->machine_pes) {
        machine_default(m);
        return 0;
    }
    if (machine_spec(m, prog->machine_pes) != 0)
        return mp2_error("%s:%u: .machine pes=%u: no built-in machine of that size (the spec "
                         "MP-2 has 1024, 2048, 4096, 8192 or 16384 PEs); give --machine CFG",
                         c->trace_path, prog->machine_line, prog->machine_pes);
    return 0;
}

double cli_wall_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

double cli_cpu_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}
