/* main.c — bin/mp2sim: run a trace on a modelled MP-2 and report where the cycles went.
 * Exit status: 0 halted, 1 internal error, 2 bad input (usage, config, trace, image),
 * 3 simulated fault (the message names the PE, pc, trace line and address). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mp2/cli.h"
#include "mp2/profile.h"
#include "mp2/sim.h"
#include "mp2/util.h"

static const char usage[] =
    "usage: mp2sim [--machine CFG] TRACE [--stats F.json] [--profile F.prof]\n"
    "              [--timeline F.json] [--image F.png] [--dump F.pmem] [--pe-stats F.tsv]\n"
    "              [--progress] [--quiet]\n"
    MP2_CLI_OPTIONS_HELP
    "exit status: 0 halted, 1 internal error, 2 bad input, 3 simulated fault\n";

int main(int argc, char **argv)
{
    mp2_set_progname(argv[0]);
    mp2_cli c;
    int pr = cli_parse(&c, argc, argv, 1);
    if (pr == 1) {
        fputs(usage, stdout);
        return mp2_stdout_check() == 0 ? MP2_EXIT_OK : MP2_EXIT_INTERNAL;
    }
    if (pr != 0)
        return MP2_EXIT_INPUT;
    const char *trace_path = c.trace_path, *stats_path = c.stats_path, *prof_path = c.prof_path;
    const char *tl_path = c.tl_path, *image_path = c.image_path, *dump_path = c.dump_path;
    const char *pe_path = c.pe_path;
    if (!trace_path) {
        fputs(usage, stderr);
        return MP2_EXIT_INPUT;
    }

    /* Every output path is checked before the run; the outputs appear together at the end. */
    const char *outs[] = {stats_path, prof_path, tl_path, image_path, dump_path, pe_path};
    for (size_t k = 0; k < sizeof outs / sizeof outs[0]; k++)
        if (outs[k] && mp2_out_check(outs[k]) != 0)
            return MP2_EXIT_INPUT;
    mp2_out_defer();

    int status = MP2_EXIT_INPUT;
    mp2_machine m;
    mp2_program prog;
    mp2_sim sim;
    memset(&sim, 0, sizeof sim);
    if (trace_load(&prog, trace_path) != 0) {
        mp2_out_finish(0);
        return MP2_EXIT_INPUT; /* nothing to free: a failed load cleans up after itself */
    }
    if (cli_machine(&c, &prog, &m) != 0)
        goto out;
    if (image_path && !prog.output.present) {
        mp2_error("%s: --image given but the trace has no .output directive", trace_path);
        goto out;
    }
    if (sim_check_program(&m, &prog) != 0)
        goto out;
    if (sim_init(&sim, &m, &prog, NULL, tl_path != NULL) != 0)
        goto out;
    if (prog.pmem.present && sim_stream_image(&sim, c.eo.plain ? 1 : c.eo.threads) != 0)
        goto out;
    sim.max_cycles = c.max_cycles;
    sim_set_engine(&sim, &c.eo);
    if (pe_path)
        sim_track_pe_work(&sim);
    if (c.progress)
        sim_progress_on(&sim, 0.25, 1);
    else if (!c.quiet && isatty(STDERR_FILENO))
        sim_progress_on(&sim, 0.25, 0);

    double t0 = cli_wall_seconds(), c0 = cli_cpu_seconds();
    int rc = sim_run(&sim);
    sim.st.host_seconds = cli_wall_seconds() - t0;
    sim.st.host_cpu_seconds = cli_cpu_seconds() - c0;
    sim.st.host_threads = c.eo.plain ? 1 : c.eo.threads;
    if (rc != 0) {
        mp2_error("%s", sim.fault);
        status = MP2_EXIT_FAULT;
        goto out;
    }
    status = MP2_EXIT_OK;
    if (sim.st.unclosed_regions)
        mp2_error("warning: %llu region(s) still open at halt were closed there",
                  (unsigned long long)sim.st.unclosed_regions);
    if (stats_path && stats_write_json(&sim, stats_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (prof_path && stats_write_profile(&sim, prof_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (tl_path && stats_write_timeline(&sim, tl_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (pe_path && stats_write_pe(&sim, pe_path) != 0)
        status = MP2_EXIT_INTERNAL;
    if (image_path) {
        uint32_t w, h;
        uint8_t *pix = sim_frame(&sim, &w, &h);
        if (mp2_png_write_gray8(image_path, pix, w, h) != 0)
            status = MP2_EXIT_INTERNAL;
        free(pix);
    }
    if (dump_path && sim_dump(&sim, dump_path, MP2_PMEM_ZLIB) != 0)
        status = MP2_EXIT_INTERNAL;
    if (!c.quiet)
        stats_print_summary(&sim, stdout);
    if (mp2_stdout_check() != 0 && status == MP2_EXIT_OK)
        status = MP2_EXIT_INTERNAL;
out:
    if (mp2_out_finish(status == MP2_EXIT_OK) != 0)
        status = MP2_EXIT_INTERNAL;
    sim_free(&sim);
    trace_free(&prog);
    return status;
}
