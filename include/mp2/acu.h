/* acu.h — the array control unit's state: its 64 scalar registers, the program counter, and
 * the run state the scheduler (sim/sim.c) drives.  Singular handlers live in sim/acu.c. */
#ifndef MP2_ACU_H
#define MP2_ACU_H

#include <stdint.h>

#include "mp2/isa.h"

/* Why the ACU is not fetching. */
typedef enum mp2_acu_state {
    ACU_RUN,          /* an EV_ACU event is scheduled */
    ACU_WAIT_QUEUE,   /* the broadcast queue is full: waits for the array to take one */
    ACU_WAIT_RESULT,  /* waits for a reduction's result from the array */
    ACU_HALTED,       /* executed halt: waits for the array to drain */
    ACU_DONE          /* the run is over */
} mp2_acu_state;

typedef struct mp2_acu {
    uint32_t s[MP2_NREGS];   /* ACU registers s0..s63 */
    uint32_t pc;             /* next instruction */
    uint32_t next_pc;        /* set by a handler: pc + 1 unless it branches */
    mp2_acu_state state;
    uint64_t block_time;     /* when the current wait began */
    uint64_t result_ready;   /* for ACU_WAIT_RESULT: earliest resume (issue finished) */
    uint64_t halt_time;      /* when halt finished issuing */
} mp2_acu;

#endif
