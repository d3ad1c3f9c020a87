/* cli.h — the command line shared by bin/mp2sim and bin/mp2sim-mpi (sim/cli.c): their
 * options, parsed by one function, the option lines of their usage, the machine a trace runs
 * on, and the host clocks they report. */
#ifndef MP2_CLI_H
#define MP2_CLI_H

#include "mp2/machine.h"
#include "mp2/sim.h"
#include "mp2/trace.h"

/* What the options say. */
typedef struct mp2_cli {
    const char *machine_path, *trace_path, *stats_path, *prof_path, *tl_path, *image_path,
        *dump_path, *pe_path;
    int quiet, progress;
    unsigned long long max_cycles;
    mp2_engine_opts eo;
} mp2_cli;

/* The option lines of the usage text (after its first "usage:" lines). */
#define MP2_CLI_OPTIONS_HELP \
    "  --machine CFG   machine config (sim/configs/*.cfg); default: the built-in spec MP-2\n" \
    "                  with the trace's .machine pes (1K, 2K, 4K, 8K or 16K; others need\n" \
    "                  --machine), else the 16K spec machine\n" \
    "  --stats F       counters as JSON (deterministic but for its \"host\" object)\n" \
    "  --profile F     per-instruction profile, TSV (tinspect annotate / hot read it)\n" \
    "  --timeline F    Chrome trace-event JSON: regions as spans, active PEs as a counter\n" \
    "  --image F       the trace's .output frame buffer as an 8-bit grey PNG, after halt\n" \
    "  --dump F        end state: PMEM, PE registers and ACU registers, .pmem format\n" \
    "  --pe-stats F    per-PE table, TSV: PMEM high water and enabled cycles of every PE\n" \
    "  --progress      a progress line on stderr a few times a second (simulated ms, region,\n" \
    "                  PE-instructions/s, host seconds); on by default when stderr is a\n" \
    "                  terminal and --quiet is not given\n" \
    "  --quiet         no summary on stdout (and no progress unless --progress)\n" \
    "  --max-cycles N  stop with a fault (exit 3) past N simulated cycles; default 1e10\n" \
    "                  (13 simulated minutes), 0 for no limit (decimal or 0x hex)\n" \
    "  --threads N     host threads for the PE array, 1..256 (default: the cores online)\n" \
    "  --engine E      blocked (default: runs of PE instructions range by range of PEs)\n" \
    "                  or plain (each instruction on all PEs at once); same results\n" \
    "  --block N       PEs per range of the blocked engine, 1..1048576 (default 2048,\n" \
    "                  or fewer for at least 2 ranges per thread)\n" \
    "Output paths are checked before the run (exit 2); the outputs appear together, only\n" \
    "after a run that halted.  An output (stdout too) that cannot be written: exit 1.\n"

/* Parse argv; the default thread count is the cores online divided by share (the processes
 * that share them, at least 1).  0: parsed (c->trace_path may still be NULL: the caller prints
 * the usage); 1: --help or -h was given; -1: bad input, after one error line. */
int cli_parse(mp2_cli *c, int argc, char **argv, unsigned share);
/* The machine the trace runs on: --machine, else the spec MP-2 of the trace's .machine pes,
 * else the default 16K machine.  0 or -1 after one error line. */
int cli_machine(const mp2_cli *c, const mp2_program *prog, mp2_machine *m);
/* Host clocks, in seconds: monotonic wall time and this process's CPU time. */
double cli_wall_seconds(void);
double cli_cpu_seconds(void);

#endif
