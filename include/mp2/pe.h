/* pe.h — the PE array's state: registers and PE memory in structure-of-arrays layout, the
 * E-bit and the enable stack.  A plural instruction is one loop over PEs (sim/pe.c); the
 * handlers themselves are declared in mp2/sim.h, one per isa.def row. */
#ifndef MP2_PE_H
#define MP2_PE_H

#include <stdint.h>

#include "mp2/isa.h"
#include "mp2/machine.h"
#include "mp2/util.h"

/* The enable stack is MP2_ENABLE_DEPTH levels deep: one saved mask column per level. */
enum { MP2_ENABLE_DEPTH = 64 };

/* Bytes per unit of PE memory (a power of two). */
enum { MP2_UNIT_SHIFT = 5, MP2_UNIT = 1 << MP2_UNIT_SHIFT };

typedef struct mp2_memunit {
    uint8_t *base;         /* the slab, or the unit's bytes in the shadow */
    uint32_t stride;       /* MP2_UNIT when materialised, 0 when uniform */
} mp2_memunit;

typedef struct mp2_pe {
    uint32_t pes;          /* number of PEs held here */
    uint32_t base;         /* machine number of PE 0 held here (0 unless the array is split
                              over processes: sim/mpi_net.c) */
    uint32_t nx, ny;       /* grid: PE p sits at column p % nx, row p / nx */
    uint32_t pmem_bytes;   /* bytes of PMEM per PE */
    uint32_t *reg;         /* register columns: r of PE p at reg[r * pes + p] */
    /* PE memory in units of MP2_UNIT bytes (byte a in unit a / MP2_UNIT).  A unit is either
     * uniform, every PE holding the same bytes, kept once in shadow (no per-PE storage), or
     * materialised: a slab of pes x MP2_UNIT bytes, byte a of PE p at
     * slab[p * MP2_UNIT + a % MP2_UNIT].  unit[u] says where byte a of PE p is for both:
     * unit[u].base + p * unit[u].stride + a % MP2_UNIT (stride 0: the shadow).  Every unit
     * starts uniform with zeros. */
    uint32_t units;        /* pmem_bytes / MP2_UNIT rounded up */
    uint32_t slabs;        /* units materialised */
    uint8_t *shadow;       /* units x MP2_UNIT bytes: what every PE holds in a uniform unit */
    uint8_t *arena;        /* units x pes x MP2_UNIT bytes: the slabs, pes x MP2_UNIT each, in
                              the order the units were materialised (mp2_zalloc: unbacked
                              until then) */
    struct mp2_memunit *unit;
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
    mp2_zblock zb;         /* shadow, unit, active, mask and hw */
    uint64_t div_by_zero;  /* integer divisions by zero in active PEs */
} mp2_pe;

/* What a held entry of the blocked engine does (pe_prepare gives BENT_OP). */
enum {
    BENT_OP,   /* the instruction's lane part */
    BENT_SKIP, /* the instruction, its result already known on every PE: counted, no lanes */
    BENT_SETV, /* the instruction, its result val the same on every PE: rD = val where E */
    BENT_FILL, /* not an instruction: register reg = val on every PE (a uniform register's
                  column written out; in is NULL) */
    BENT_HW,   /* a store already done at issue (into the shadow): the lanes only raise the
                  high-water marks of active PEs to val + its width */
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
    uint32_t nneed;        /* LANE_GROW: units to materialise first, need[0..nneed) */
    uint32_t need[8];
    uint64_t div0;         /* integer divisions by zero in active PEs */
} mp2_lane;
enum { LANE_FAULT = 1, LANE_GROW = 2, LANE_NEED = 8 };

/* Run the lane part of b on PEs [p0, p1), whose active count is lx->nact: 0, LANE_FAULT or
 * LANE_GROW (then the range is untouched: it would write into the uniform units lx->need,
 * which pe_materialise_need must materialise before the range is run again).  A lane part
 * never changes which units are uniform, so ranges may run on several threads at once; a
 * store of one value to one address on every PE writes the shadow, but only when [p0, p1)
 * is the whole array. */
int pe_kernel(mp2_pe *pe, const mp2_bent *b, uint32_t p0, uint32_t p1, mp2_lane *lx);
/* Active PEs in [p0, p1). */
uint32_t pe_count_active(const mp2_pe *pe, uint32_t p0, uint32_t p1);
/* The OR of register r over the active PEs in [p0, p1) (0 if none). */
uint32_t pe_or_active(const mp2_pe *pe, unsigned r, uint32_t p0, uint32_t p1);
/* if, else, endif, all, endall (they change the E-bits). */
int pe_is_enable(mp2_opcode op);
/* An element-wise op: rD a function of its register operands and immediate alone. */
int pe_is_elementwise(mp2_opcode op);
/* Evaluate element-wise b once, its register operands holding val[r]: the result, and in
 * *div0 1 if it divides by zero. */
uint32_t pe_uniform_value(const mp2_bent *b, const uint32_t *val, uint64_t *div0);

/* Allocate for machine m; every PE active, registers and memory zero (every unit uniform). */
void pe_init(mp2_pe *pe, const mp2_machine *m);
/* The same for the pes PEs from machine PE base on (whole rows). */
void pe_init_range(mp2_pe *pe, const mp2_machine *m, uint32_t base, uint32_t pes);
/* Only registers 0 .. nregs - 1 will be touched (the program's operands): a few columns of a
 * large array are kept in small pages (mp2_zsmall).  Before any register is written. */
void pe_regs_used(mp2_pe *pe, unsigned nregs);
void pe_free(mp2_pe *pe);
/* Register column r. */
static inline uint32_t *pe_col(mp2_pe *pe, unsigned r) { return pe->reg + (size_t)r * pe->pes; }

/* ---- PE memory ----
 * Where byte a of PE p is (a < pmem_bytes); the bytes after it up to the end of its unit
 * follow it.  Through it only reads, or writes into a materialised unit. */
static inline uint8_t *pe_byte(const mp2_pe *pe, uint32_t p, uint32_t a)
{
    const mp2_memunit *u = &pe->unit[a >> MP2_UNIT_SHIFT];
    return u->base + (size_t)p * u->stride + (a & (MP2_UNIT - 1));
}
static inline int pe_uniform_unit(const mp2_pe *pe, uint32_t u) { return pe->unit[u].stride == 0; }
/* An access of width bytes at a crosses from one unit into the next. */
static inline int pe_straddles(uint32_t a, unsigned width)
{
    return (a & (MP2_UNIT - 1)) + width > MP2_UNIT;
}
/* n bytes of PE p from address a (a + n <= pmem_bytes). */
void pe_read(const mp2_pe *pe, uint32_t p, uint32_t a, void *dst, size_t n);
/* The same bytes at a on every PE (into the shadow where a unit is uniform). */
void pe_write_all(mp2_pe *pe, uint32_t a, const void *src, size_t n);
/* Materialise unit u (every PE's copy filled from the shadow); nothing if it is already. */
void pe_materialise(mp2_pe *pe, uint32_t u);
/* Materialise the units holding bytes [a, a + n). */
void pe_materialise_bytes(mp2_pe *pe, uint32_t a, uint32_t n);
/* Make one access of width <= MP2_UNIT bytes at a writable: it spans at most two units, so
 * the look-up is inline and the call made only when one of them is still uniform. */
static inline void pe_materialise_access(mp2_pe *pe, uint32_t a, unsigned width)
{
    if (pe_uniform_unit(pe, a >> MP2_UNIT_SHIFT) ||
        pe_uniform_unit(pe, (a + width - 1) >> MP2_UNIT_SHIFT))
        pe_materialise_bytes(pe, a, width);
}
/* Materialise the units a lane part asked for (LANE_GROW). */
void pe_materialise_need(mp2_pe *pe, mp2_lane *lx);
/* PEs [p0, p1)'s bytes [0, bytes) PE-major into out ((p1 - p0) x bytes). */
void pe_gather(const mp2_pe *pe, uint32_t p0, uint32_t p1, uint32_t bytes, uint8_t *out);

/* Loading an initial memory image: the bytes of PEs [lo, hi) (relative to this array) in
 * PE-major order of `bytes` per PE, delivered in pieces at increasing offsets.  A unit stays
 * uniform while every PE so far holds the shadow's bytes in it; when the image covers every
 * PE of the array, the first PE's bytes become the shadow. */
typedef struct pe_loader {
    mp2_pe *pe;
    uint32_t lo, hi, bytes;
    int define;            /* the first PE's bytes define the shadow */
    uint32_t slab0;        /* the slabs materialised before the load */
} pe_loader;
void pe_load_begin(pe_loader *ld, mp2_pe *pe, uint32_t lo, uint32_t hi, uint32_t bytes);
/* The slabs the load has materialised so far backed now, by `threads` host threads each on
 * its own huge pages (before the threads that fill them start, whose pieces of every slab
 * would otherwise fault on the same pages and wait for each other). */
void pe_load_ready(pe_loader *ld, unsigned threads);
/* Bytes [off, off + n) of the image (off counted from PE lo's first byte). */
void pe_load_put(pe_loader *ld, size_t off, const uint8_t *data, size_t n);
/* An image a unit at a time (trace_load_pmem_units): bytes [a, a + w) of PEs [p, p + n),
 * p counted from lo.  pe_load_same: every one holds the w bytes at v; pe_load_column: PE
 * p + i's at d + i w; pe_load_place: where the n w bytes of a column may be written
 * straight into its slab (one whole unit of PE memory, materialised for it), or NULL (then
 * pe_load_column).  The end state is that of the same bytes put in PE order, except that a
 * column written through pe_load_place leaves its unit materialised even if its PEs did not
 * differ (an image's columns do). */
void pe_load_same(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v,
                  uint32_t w);
void pe_load_column(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d,
                    uint32_t w);
uint8_t *pe_load_place(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, uint32_t w);
/* A column of those bytes of PEs [p, p + n) is to come: materialise the units it lies in now
 * (as the first differing PE would), so that columns may then be put in from several threads
 * at once (pe_load_place and pe_load_column on a materialised unit only write the PEs'
 * bytes). */
void pe_load_reserve(pe_loader *ld, uint32_t p, uint32_t n, uint32_t a, uint32_t w);
/* Copy a whole image in: pes PEs (from PE 0) of bytes each (bytes may be less than
 * pmem_bytes). */
void pe_load_image(mp2_pe *pe, const uint8_t *data, uint32_t pes, uint32_t bytes);
/* Recount nactive after mask changed (marks active[] stale). */
void pe_update_mask(mp2_pe *pe);
/* The E-bits as 0/1 bytes, brought up to date. */
const uint8_t *pe_active(mp2_pe *pe);
/* The E-bits of PEs [p0, p1) written into pe_active's bytes (a range of the blocked engine,
 * on the thread that ran it, once it has run a batch that changes them). */
void pe_note_active(mp2_pe *pe, uint32_t p0, uint32_t p1);

#endif
