/* engine.h — the blocked engine's interface to the ACU agent (sim/sim.c); see mp2/sim.h. */
#ifndef MP2_ENGINE_H
#define MP2_ENGINE_H

#include "mp2/sim.h"

struct mp2_engine *eng_new(mp2_sim *s);
void eng_free(struct mp2_engine *e);
/* 1 when a PE-unit instruction may wait in the engine (blocked engine, no timeline, no
 * per-PE work counting). */
int eng_batching(const mp2_sim *s);
/* Hold b (prepared at issue, cycles its cost) until the next eng_flush (a full store runs
 * first: 0, or -1 after a fault). */
int eng_add(mp2_sim *s, const mp2_bent *b, uint64_t cycles);
/* in ran outside the engine (a network instruction, or on the whole array): the register
 * it writes is no longer known to be uniform. */
void eng_untrack(mp2_sim *s, const mp2_insn *in);
/* The E-bits changed outside the engine (its per-range active counts are stale). */
void eng_mask_changed(mp2_sim *s);
/* eng_flush before a global OR of register r: each range also ORs r over its active PEs
 * once it has run, on the thread that ran it (whose cache holds the column), and
 * eng_or_result gives the OR of those.  Otherwise the same as eng_flush. */
int eng_flush_or(mp2_sim *s, unsigned r);
/* 1 and *v the OR of register r over the active PEs when the last flush was
 * eng_flush_or(s, r) and ran every range (nothing has run since); else 0: the caller
 * reduces the column itself.  Once per flush. */
int eng_or_result(mp2_sim *s, unsigned r, uint32_t *v);
/* 1 while eng_flush reports a fault (sim_fault must not flush again). */
int eng_flushing(const mp2_sim *s);

/* The counters of one plural instruction (sim/sim.c), with the net counters before it ran
 * (NULL for PE-unit instructions). */
void sim_account_plural(mp2_sim *s, uint32_t pc, const mp2_insn *in, uint64_t cycles,
                        uint32_t active, const mp2_netstats *before);

#endif
