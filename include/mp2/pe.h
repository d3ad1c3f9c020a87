/* pe.h — the PE array's state: registers and PE memory in structure-of-arrays layout, the
 * E-bit and the enable stack.  A plural instruction is one loop over PEs (sim/pe.c); the
 * handlers themselves are declared in mp2/sim.h, one per isa.def row. */
#ifndef MP2_PE_H
#define MP2_PE_H

#include <stdint.h>

#include "mp2/isa.h"
#include "mp2/machine.h"

/* The enable stack is MP2_ENABLE_DEPTH levels deep: one saved mask column per level. */
enum { MP2_ENABLE_DEPTH = 64 };

typedef struct mp2_pe {
    uint32_t pes;          /* number of PEs held here */
    uint32_t base;         /* machine number of PE 0 held here (0 unless the array is split
                              over processes: sim/mpi_net.c) */
    uint32_t nx, ny;       /* grid: PE p sits at column p % nx, row p / nx */
    uint32_t pmem_bytes;   /* bytes of PMEM per PE */
    uint32_t *reg;         /* register columns: r of PE p at reg[r * pes + p] */
    uint32_t cap;          /* bytes per PE laid out on the host so far (<= pmem_bytes): the
                              trace's declared need; grown to pmem_bytes by pe_ensure the first
                              time a program goes beyond it */
    size_t stride;         /* host bytes between two PEs' memories: cap plus one cache line,
                              so that PEs do not alias in the host caches */
    uint8_t *pmem;         /* PE-major memory: byte a of PE p at pmem[p * stride + a] */
    size_t pmem_alloc;     /* bytes mapped for pmem */
    uint32_t *mask;        /* E-bit per PE as a word, 0 or 0xffffffff (what plural ops blend
                              with) */
    uint8_t *active;       /* the same as 0/1 bytes (what the networks read); refreshed from
                              mask by pe_active() when active_stale is set */
    int active_stale;
    uint32_t *saved;       /* enable stack: level L's saved mask column at saved + L * pes */
    uint64_t kinds;        /* per level, 1 = pushed by if, 0 = pushed by all; bit 0 is the top */
    uint32_t depth;        /* enable-stack depth (the same on every PE) */
    uint32_t nactive;      /* PEs with E set */
    uint32_t *hw;          /* PMEM high-water mark per PE: 1 + highest byte touched, 0 if none */
    uint64_t div_by_zero;  /* integer divisions by zero in active PEs */
} mp2_pe;

/* What a held entry of the blocked engine does (pe_prepare gives BENT_OP). */
enum {
    BENT_OP,   /* the instruction's lane part */
    BENT_SKIP, /* the instruction, its result already known on every PE: counted, no lanes */
    BENT_SETV, /* the instruction, its result val the same on every PE: rD = val where E */
    BENT_FILL, /* not an instruction: register reg = val on every PE (a uniform register's
                  column written out; in is NULL) */
};

/* One plural PE-unit instruction as issued: what pe_prepare resolved from the ACU. */
typedef struct mp2_bent {
    const mp2_insn *in;
    uint32_t pc;
    uint32_t val;          /* li/lif/lis: the value broadcast; ld/st: the address; ldx/stx
                              with uaddr: the address; BENT_SETV/BENT_FILL: the value */
    uint32_t level;        /* enable-stack depth it works at (if/all: after the push;
                              else/endif/endall: the level it reads) */
    uint8_t kind;          /* BENT_* */
    uint8_t div0;          /* BENT_SKIP/BENT_SETV: every active PE divides by zero */
    uint8_t usrc;          /* st/stx value, if condition: the same on every PE, uval */
    uint8_t uaddr;         /* ldx/stx: the address is the same on every PE (in val, checked
                              at issue): a direct access */
    uint8_t reg;           /* BENT_FILL: the register */
    uint32_t uval;
} mp2_bent;

/* What one range of PEs reports from a lane part. */
typedef struct mp2_lane {
    uint32_t nact;         /* active PEs of the range (kept current by the enable ops) */
    uint32_t fpe, faddr, fwidth; /* LANE_FAULT: the PE, address and width */
    uint64_t grow_top;     /* LANE_GROW: bytes per PE the host layout must reach */
    uint64_t div0;         /* integer divisions by zero in active PEs */
} mp2_lane;
enum { LANE_FAULT = 1, LANE_GROW = 2 };

/* Run the lane part of b on PEs [p0, p1), whose active count is lx->nact: 0, LANE_FAULT or
 * LANE_GROW (then the range is untouched). */
int pe_kernel(mp2_pe *pe, const mp2_bent *b, uint32_t p0, uint32_t p1, mp2_lane *lx);
/* Active PEs in [p0, p1). */
uint32_t pe_count_active(const mp2_pe *pe, uint32_t p0, uint32_t p1);
/* if, else, endif, all, endall (they change the E-bits). */
int pe_is_enable(mp2_opcode op);
/* An element-wise op: rD a function of its register operands and immediate alone. */
int pe_is_elementwise(mp2_opcode op);
/* Evaluate element-wise b once, its register operands holding val[r]: the result, and in
 * *div0 1 if it divides by zero. */
uint32_t pe_uniform_value(const mp2_bent *b, const uint32_t *val, uint64_t *div0);

/* Allocate for machine m; every PE active, registers and memory zero. */
void pe_init(mp2_pe *pe, const mp2_machine *m, uint32_t cap);
/* The same for the pes PEs from machine PE base on (whole rows). */
void pe_init_range(mp2_pe *pe, const mp2_machine *m, uint32_t cap, uint32_t base, uint32_t pes);
/* The bytes per PE pe_init lays out for a declared need of cap, and the host bytes per PE
 * of PE memory that takes (its stride). */
uint32_t pe_cap_for(const mp2_machine *m, uint32_t cap);
size_t pe_stride_for(uint32_t cap);
/* Make bytes [0, end) of every PE's memory addressable on the host (end <= pmem_bytes). */
void pe_ensure(mp2_pe *pe, uint64_t end);
void pe_free(mp2_pe *pe);
/* Register column r. */
static inline uint32_t *pe_col(mp2_pe *pe, unsigned r) { return pe->reg + (size_t)r * pe->pes; }
/* One byte per 4 KiB page of pmem, bit 0 set where the page is backed (malloc'd; NULL when
 * the host cannot tell, e.g. when it has swap). */
uint8_t *pe_resident(const mp2_pe *pe);
/* Back bytes [0, bytes) of every PE's memory with host pages now (a hint; the image that
 * follows overwrites them). */
void pe_populate(mp2_pe *pe, uint32_t bytes);
/* Copy an initial memory image in (bytes per PE may be less than pmem_bytes). */
void pe_load_image(mp2_pe *pe, const uint8_t *data, uint32_t pes, uint32_t bytes);
/* Recount nactive after mask changed (marks active[] stale). */
void pe_update_mask(mp2_pe *pe);
/* The E-bits as 0/1 bytes, brought up to date. */
const uint8_t *pe_active(mp2_pe *pe);

#endif
