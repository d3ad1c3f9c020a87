/* trace.h — trace files: NAME.trace (text SIMD program with directives) and NAME.pmem (binary
 * initial PE memory).  Parse, validate, write.  DESIGN.md §5 and README "Trace format".
 *
 * Every parse error is reported as one line "prog: file:line:col: what" through mp2_error and
 * the function returns -1; binaries then exit with MP2_EXIT_INPUT (2). */
#ifndef MP2_TRACE_H
#define MP2_TRACE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "mp2/isa.h"

enum { MP2_TRACE_VERSION = 1, MP2_PMEM_VERSION = 1 }; /* .pmem: version 1 and 2 are read */

/* A label: a name for a code address (pc == n_insns is allowed: the end). */
typedef struct mp2_label {
    char *name;
    uint32_t pc;
    uint32_t line;  /* source line where it was defined */
} mp2_label;

/* A .meta key=value pair, in file order. */
typedef struct mp2_kv {
    char *key;
    char *value;
} mp2_kv;

/* .pmem file=F pes=P bytes=B crc32=C — the initial PE memory image. */
typedef struct mp2_pmem_ref {
    int present;
    char *file;      /* as written: relative to the trace file's folder unless absolute */
    uint32_t pes;    /* PE count of the image */
    uint32_t bytes;  /* bytes per PE of the image */
    uint32_t crc32;  /* CRC-32 of the uncompressed PE-major data */
    uint32_t line;   /* source line of the directive, for messages */
} mp2_pmem_ref;

/* Element type of a frame buffer in PE memory. */
typedef enum mp2_pixtype { PIX_U8, PIX_F32 } mp2_pixtype;

/* .output width=W height=H addr=A type=u8|f32 tile=TWxTH [stride=SXxSY]
 * Pixel (x, y) lives on the PE at column (x / TW) * SX, row (y / TH) * SY, at byte address
 * A + ((y % TH) * TW + (x % TW)) * sizeof(type).  f32 pixels are written as
 * round(255 * clamp(v, 0, 1)).  The stride (default 1x1) lets the frame buffer sit on every
 * SX-th column and SY-th row of PEs (the front z-block of each ray in the renderer's layout). */
typedef struct mp2_output {
    int present;
    uint32_t width, height;
    uint32_t addr;
    mp2_pixtype type;
    uint32_t tile_w, tile_h;
    uint32_t line;
    uint32_t stride_x, stride_y;
} mp2_output;

/* A whole trace program. */
typedef struct mp2_program {
    char *path;            /* file name used in messages */
    uint32_t version;      /* from ".mp2trace N" */
    mp2_insn *code;        /* instructions, pc = index */
    uint32_t *line;        /* source line of each instruction */
    char **comment;        /* trailing "; ..." text of each instruction (without ';'), or NULL */
    size_t n, cap;
    mp2_label *labels;     /* in definition order */
    size_t nlabels;
    char **names;          /* region names; an n operand's imm indexes this */
    size_t nnames;
    uint32_t machine_pes;  /* .machine pes=P (0 = any) */
    uint32_t machine_pmem; /* .machine pmem=B: bytes of PMEM per PE required (0 = any) */
    uint32_t machine_line;
    mp2_pmem_ref pmem;
    mp2_output output;
    mp2_kv *meta;          /* .meta pairs in file order */
    size_t nmeta;
} mp2_program;

/* The initial (or final) memory of every PE, PE-major: PE p's bytes at data[p * bytes]. */
typedef struct mp2_pmem_image {
    uint32_t pes;
    uint32_t bytes;        /* bytes per PE */
    uint8_t *data;         /* pes * bytes */
    uint32_t *regs;        /* optional: 64 registers per PE, PE-major (dump files), or NULL */
    uint32_t *acu_regs;    /* optional: the 64 ACU registers (dump files), or NULL */
} mp2_pmem_image;

/* .pmem file layout (little-endian).  Two forms share the magic and the version field.
 *
 * Version 1, one stream (still read; written only with MP2_PMEM_SINGLE):
 *   0  char[8]  magic "MP2PMEM\0"
 *   8  u32      version (1)
 *  12  u32      PE count
 *  16  u32      bytes per PE
 *  20  u32      flags: bit 0 = payload is zlib-compressed, bit 1 = registers follow the memory,
 *               bit 2 = payload is zstd-compressed (one zstd frame); bit 3 (LZ4) is of
 *               version 2 only
 *  24  u64      payload size in bytes (as stored)
 *  32  u32      CRC-32 of the uncompressed payload
 *  36  u32      CRC-32 of bytes 0..35 (header check)
 *  40  payload: PE-major memory, pes * bytes; then, with bit 1, 64 u32 registers per PE
 *      PE-major and 64 u32 ACU registers.
 *
 * Version 2, chunked (what every writer writes): the PEs are cut into chunks of C PEs (the
 * last may be shorter), each compressed on its own, so a reader of a PE range decodes only
 * the chunks that cover it.
 *   0  char[8]  magic "MP2PMEM\0"
 *   8  u32      version (2)
 *  12  u32      PE count
 *  16  u32      bytes per PE
 *  20  u32      flags, as version 1 (bit 0 zlib, bit 1 registers, bit 2 zstd, bit 3 LZ4: one
 *               LZ4 block; at most one codec; per chunk; bit 4, with bit 3 only: columns, below)
 *  24  u32      C, PEs per chunk (>= 1)
 *  28  u32      chunk count, ceil(PE count / C)
 *  32  u32      CRC-32 of the whole memory, PE-major (the .pmem directive's crc32)
 *  36  u32      0 (reserved)
 *  40  u64      offset of the index
 *  48  u32      0 (reserved)
 *  52  u32      CRC-32 of bytes 0..51 (header check)
 *  56  the chunks, back to back in PE order; chunk k holds PEs [k C, min((k+1) C, PE count)):
 *      their memory PE-major, then with bit 1 their 64 u32 registers each, PE-major;
 *      one zlib stream, one zstd frame, one LZ4 block, or stored as is
 *  index: per chunk 24 bytes: u64 offset, u64 stored size, u32 CRC-32 of the chunk's
 *      uncompressed bytes, u32 0 (columns: the CRC-32 of the chunk's memory, PE-major); then
 *      with bit 1 the 64 u32 ACU registers; then u32 CRC-32 of the index bytes before it.
 *      The file ends there.
 * The header's CRC identifies the whole image (a whole read checks it); each chunk's CRC lets
 * a range reader check what it reads without reading the rest.
 *
 * Columns (bit 4): a chunk's memory is stored the way the simulator keeps PE memory, in
 * units of MP2_PMEM_COL bytes (unit u: bytes [u C', u C' + w_u) of every PE, C' =
 * MP2_PMEM_COL, w_u = min(C', bytes - u C')).  A unit whose bytes are the same on every PE
 * of the chunk is stored once; any other is a column: its bytes of each PE, PE-major
 * (n w_u bytes for a chunk of n PEs), one LZ4 block, or stored as they are (a reader of a
 * file puts those straight into place, decoding nothing; the writer stores a column so
 * unless LZ4 takes at most a quarter of its bytes).  Zeros and data that every PE shares
 * are then not decoded at all.  A chunk of n PEs, U = ceil(bytes / C') units:
 *      U bytes, the units' kinds: 0 = the same on every PE, 1 = a column in LZ4, 2 = a column
 *      as it is; zeros to a multiple of 4; a u32 stored size per column (n w_u for kind 2),
 *      in unit order, and with bit 1 one for the registers' block; the kind 0 units' bytes,
 *      w_u each, in unit order; the columns in unit order; with bit 1 the chunk's
 *      registers (64 u32 per PE, PE-major), one LZ4 block.  The chunk's CRC-32 is of the
 *      kinds (U bytes), then each unit's bytes in unit order (w_u, or a column's n w_u), then
 *      the registers. */
enum {
    MP2_PMEM_HEADER = 40,
    MP2_PMEM_F_ZLIB = 1,
    MP2_PMEM_F_REGS = 2,
    MP2_PMEM_F_ZSTD = 4,
    MP2_PMEM_F_LZ4 = 8,
    MP2_PMEM_F_COLS = 16,
    MP2_PMEM_COL = 32, /* bytes per unit of the column form (mp2/pe.h's MP2_UNIT) */
};
enum { MP2_PMEM_VERSION_CHUNKED = 2, MP2_PMEM2_HEADER = 56, MP2_PMEM2_ENTRY = 24 };
/* pmem_write's compress argument. */
enum { MP2_PMEM_RAW = 0, MP2_PMEM_ZLIB = 1, MP2_PMEM_ZSTD = 2, MP2_PMEM_LZ4 = 3,
       MP2_PMEM_COLS = 4 /* LZ4 columns */ };
/* OR'ed into compress: write the version 1 single-stream form instead (old readers). */
enum { MP2_PMEM_SINGLE = 16 };
/* Write an image whose PE p's memory is at base + p * stride (bytes of it), registers reg[r *
 * pes + p] (NULL: none) and ACU registers acu (with reg), straight from there: no copy of the
 * whole image is made.  resident (NULL: all) has one byte per 4 KiB page from base, bit 0
 * clear where the page was never backed (it is written as zeros without being read).
 * compress as pmem_write.  0 or -1 (message printed). */
int pmem_write_from(const char *path, uint32_t pes, uint32_t bytes, const uint8_t *base,
                    size_t stride, const uint8_t *resident, const uint32_t *reg,
                    const uint32_t *acu, int compress);

/* ---- writing a chunked image one PE range at a time ----
 * pmem_writer_open starts path (written to a temporary file, renamed into place by close);
 * regs says whether registers follow each chunk's memory; compress as pmem_write (without
 * MP2_PMEM_SINGLE); chunk_pes the PEs per chunk (0: a default, a power of two: about 4 MiB
 * of memory, or with MP2_PMEM_COLS enough PEs for columns of 32 KiB where a chunk stays
 * within 64 MiB).  NULL (message printed) on error. */
typedef struct pmem_writer pmem_writer;
pmem_writer *pmem_writer_open(const char *path, uint32_t pes, uint32_t bytes, int regs,
                              int compress, uint32_t chunk_pes);
uint32_t pmem_writer_chunk_pes(const pmem_writer *w);
/* The next PEs [pe_lo, pe_hi) (pe_lo must be where the previous put ended; any length, a
 * range need not match chunks): PE pe_lo + i's memory at base + i * stride, bytes of it.
 * resident (NULL: all) has one byte per 4 KiB page from the page holding base, bit 0 clear
 * where the page was never backed (written as zeros, not read).  With registers, register r
 * of PE pe_lo + i is reg[i * rp + r * rr] (reg NULL: zeros).  0 or -1 (message printed; the
 * writer is then only good for pmem_writer_abort). */
int pmem_writer_put(pmem_writer *w, uint32_t pe_lo, uint32_t pe_hi, const uint8_t *base,
                    size_t stride, const uint8_t *resident, const uint32_t *reg, size_t rp,
                    size_t rr);
/* CRC-32 of the memory put so far (after the last put: what the .pmem directive records). */
uint32_t pmem_writer_crc(const pmem_writer *w);
/* Finish: every PE must have been put.  acu: the 64 ACU registers (NULL: zeros; used with
 * registers only).  Writes the index and header and renames the file into place; frees w.
 * 0 or -1 (message printed, no file left). */
int pmem_writer_close(pmem_writer *w, const uint32_t *acu);
void pmem_writer_abort(pmem_writer *w); /* remove the temporary file, free w */

/* ---- building a program in memory (the assembler, the renderer's emitter) ---- */
void trace_init(mp2_program *p, const char *path);
void trace_free(mp2_program *p);
/* Append an instruction; comment may be NULL.  Returns its pc. */
uint32_t trace_append(mp2_program *p, const mp2_insn *in, uint32_t line, const char *comment);
/* Intern a region name, returning its index. */
uint32_t trace_intern_name(mp2_program *p, const char *name);
/* Define a label at pc; -1 (with message) if it already exists. */
int trace_add_label(mp2_program *p, const char *name, uint32_t pc, uint32_t line);
int trace_find_label(const mp2_program *p, const char *name); /* index or -1 */
/* First label at pc, or NULL. */
const char *trace_label_at(const mp2_program *p, uint32_t pc);
void trace_add_meta(mp2_program *p, const char *key, const char *value);
const char *trace_meta(const mp2_program *p, const char *key); /* NULL if absent */

/* ---- text form ---- */
/* Parse a whole trace from text (path is used in messages only).  p need not be initialised;
 * on failure it is left empty (freed).  0 or -1. */
int trace_parse(mp2_program *p, const char *path, const char *text, size_t len);
/* Read and parse a file. */
int trace_load(mp2_program *p, const char *path);
/* Disassemble the instruction at pc, with label and region names. */
void trace_disasm_insn(const mp2_program *p, uint32_t pc, char *buf, size_t size);
/* Write the canonical text form (labels, instructions, comments, directives). */
int trace_write(const mp2_program *p, FILE *fp);
/* Write to a file atomically. */
int trace_save(const mp2_program *p, const char *path);

/* ---- .pmem images ---- */
/* Load the image a program's .pmem directive names (resolved against the trace's folder) and
 * check it against the directive's PE count, size and CRC.  0 or -1. */
int trace_load_pmem(const mp2_program *p, mp2_pmem_image *img);
int pmem_read(const char *path, mp2_pmem_image *img);
/* An image in columns: its chunks' units by kind (0 stored once, 1 a column in LZ4, 2 a
 * column as it is), how many and their stored bytes; all zero for any other form.  0, or -1
 * with the error said (a chunk's table that does not parse is corrupt). */
int pmem_column_kinds(const char *path, uint64_t count[3], uint64_t bytes[3]);
/* The same checks as trace_load_pmem, without holding the image: the memory part of the
 * payload is handed to sink in pieces (offset into the PE-major memory, bytes, length), as it
 * is decompressed.  On an error the sink may have seen part of the data.  0 or -1. */
typedef void (*pmem_sink)(void *ctx, size_t offset, const uint8_t *data, size_t n);
int trace_stream_pmem(const mp2_program *p, pmem_sink sink, void *ctx);
/* The same, with no intermediate buffer: place returns where the memory part's bytes from
 * offset go and sets *room to how many fit there contiguously; the payload is decompressed
 * (or copied) straight there.  0 or -1. */
typedef uint8_t *(*pmem_place)(void *ctx, size_t offset, size_t *room);
int trace_place_pmem(const mp2_program *p, pmem_place place, void *ctx);
/* trace_place_pmem for PEs [pe_lo, pe_hi) only: place gets offsets relative to PE pe_lo's
 * first byte, (pe - pe_lo) * bytes + a.  A chunked image is read only where its chunks cover
 * the range (each checked against its CRC; the header's PE count, size and whole-image CRC
 * against the directive); a single-stream image is decoded whole (and checked whole) and the
 * rest skipped.  0 <= pe_lo < pe_hi <= the directive's PE count.  0 or -1. */
int trace_place_pmem_range(const mp2_program *p, uint32_t pe_lo, uint32_t pe_hi,
                           pmem_place place, void *ctx);
/* trace_stream_pmem for PEs [pe_lo, pe_hi) only: sink gets offsets relative to PE pe_lo's
 * first byte, in increasing order (only the chunks of a chunked image that hold these PEs
 * are read). */
int trace_stream_pmem_range(const mp2_program *p, uint32_t pe_lo, uint32_t pe_hi,
                            pmem_sink sink, void *ctx);
/* The image of PEs [pe_lo, pe_hi) as units of PE memory, for a reader that keeps it that way
 * (the simulator).  An image in columns is handed on unit by unit, PE indices p counted from
 * pe_lo, the unit bytes [a, a + w) of each PE (a a multiple of MP2_PMEM_COL, w at most it),
 * in two passes: first, on the calling thread, chunk by chunk in PE order and within a chunk
 * in unit order,
 *   same:    PEs [p, p + n) all hold the w bytes at v there;
 *   reserve: the unit of PEs [p, p + n) is a column, to come in the second pass (may be NULL);
 *   (and col, below, for a chunk the range cuts: it is decoded whole in this pass)
 * then the other chunks' columns, on up to threads threads (0 or 1: the calling one), each
 * thread a run of whole chunks (so the PEs two threads are given never meet), in PE order
 * within its run:
 *   place:   where the unit of PEs [p, p + n) may be decoded to, n w bytes PE-major, or NULL
 *            (asked only of a whole chunk; then col is called);
 *   col:     the unit of PEs [p, p + n): PE p + i's w bytes at d + i w.
 * Any other form goes to sink, as trace_stream_pmem_range.  The checks are those of
 * trace_stream_pmem_range, and a chunk at fault is said the same way whatever the threads
 * (the first in PE order of the first pass, else of the second); a whole read of columns
 * checks each chunk's CRC and the header's CRC against the index's memory CRCs.  0 or -1. */
typedef struct pmem_units {
    void *ctx;
    pmem_sink sink;
    void (*same)(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v, uint32_t w);
    uint8_t *(*place)(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w);
    void (*col)(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d, uint32_t w);
    void (*reserve)(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w);
    unsigned threads;
    /* after the first pass has reserved every column's place, with the threads that will
     * fill them (may be NULL) */
    void (*ready)(void *ctx, unsigned threads);
} pmem_units;
int trace_load_pmem_units(const mp2_program *p, uint32_t pe_lo, uint32_t pe_hi,
                          const pmem_units *units);
/* Parse an image held in memory (path is used in messages only). */
int pmem_parse(const uint8_t *file, size_t n, const char *path, mp2_pmem_image *img);
/* Write an image atomically, chunked (MP2_PMEM_RAW, _ZLIB, _ZSTD, _LZ4 or _COLS;
 * | MP2_PMEM_SINGLE for the version 1 form, which has neither LZ4 nor columns).  Registers are written if img->regs. */
int pmem_write(const char *path, const mp2_pmem_image *img, int compress);
void pmem_free(mp2_pmem_image *img);
/* CRC-32 of an image's memory (what the .pmem directive records). */
uint32_t pmem_crc(const mp2_pmem_image *img);

/* Resolve a file named in a trace against the trace's folder (malloc'd). */
char *trace_resolve(const mp2_program *p, const char *file);

#endif
