/* simtest.h — helpers for the simulator-core tests: load tests/data/core-1k.cfg (whose costs
 * the tests' hand-computed cycle counts use), load and run a trace, read registers. */
#ifndef MP2_SIMTEST_H
#define MP2_SIMTEST_H

#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mp2/sim.h"
#include "mp2/trace.h"
#include "mp2/util.h"

#define CORE_CFG "tests/data/core-1k.cfg"

typedef struct simtest {
    mp2_machine m;
    mp2_program p;
    mp2_pmem_image img;
    mp2_sim s;
    int rc;           /* sim_run's result */
} simtest;

/* Load machine cfg and trace path, run it.  Returns the run's result (0 halt, -1 fault);
 * setup failures fail the test. */
static inline int simtest_run(simtest *t, const char *cfg, const char *path)
{
    memset(t, 0, sizeof *t);
    if (machine_load(&t->m, cfg) != 0)
        fail_msg("cannot load %s", cfg);
    if (trace_load(&t->p, path) != 0)
        fail_msg("cannot load %s", path);
    int have = 0;
    if (t->p.pmem.present) {
        if (trace_load_pmem(&t->p, &t->img) != 0)
            fail_msg("cannot load the .pmem of %s", path);
        have = 1;
    }
    if (sim_init(&t->s, &t->m, &t->p, have ? &t->img : NULL, 1) != 0)
        fail_msg("sim_init failed for %s", path);
    t->rc = sim_run(&t->s);
    return t->rc;
}

static inline void simtest_free(simtest *t)
{
    sim_free(&t->s);
    if (t->img.data)
        pmem_free(&t->img);
    trace_free(&t->p);
}

static inline uint32_t reg(simtest *t, unsigned r, uint32_t pe)
{
    return pe_col(&t->s.pe, r)[pe];
}

static inline float fre(simtest *t, unsigned r, uint32_t pe)
{
    float f;
    uint32_t u = reg(t, r, pe);
    memcpy(&f, &u, sizeof f);
    return f;
}

#endif

/* Parse text and set up machine m (already loaded) to run it, the timeline on or off; a
 * parse or setup failure fails the test. */
static inline void simtest_setup(simtest *t, const mp2_machine *m, const char *text,
                                 int timeline)
{
    memset(t, 0, sizeof *t);
    t->m = *m;
    if (trace_parse(&t->p, "test.trace", text, strlen(text)) != 0)
        fail_msg("cannot parse test program");
    if (sim_init(&t->s, &t->m, &t->p, NULL, timeline) != 0)
        fail_msg("sim_init failed");
}

/* Run a program given as trace text on machine m (already set up).  Returns sim_run's
 * result; a parse or setup failure fails the test. */
static inline int simtest_text(simtest *t, const mp2_machine *m, const char *text)
{
    simtest_setup(t, m, text, 1);
    t->rc = sim_run(&t->s);
    return t->rc;
}

/* Run text on machine m in mode k (0 the plain interpreter, 1 the blocked engine on one
 * thread, 2 on two threads with 64-PE ranges); the run must halt. */
static inline void simtest_mode(simtest *t, const mp2_machine *m, const char *text, int k)
{
    simtest_setup(t, m, text, 0);
    mp2_engine_opts eo = {k == 0, k == 2 ? 2u : 1u, k == 2 ? 64u : 0u};
    sim_set_engine(&t->s, &eo);
    t->rc = sim_run(&t->s);
    if (t->rc != 0)
        fail_msg("mode %d: run failed: %s", k, t->s.fault);
}

static inline void core_machine(mp2_machine *m)
{
    if (machine_load(m, CORE_CFG) != 0)
        fail_msg("cannot load " CORE_CFG);
}
