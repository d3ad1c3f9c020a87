/* fuzz_pmem.c — libFuzzer target for the .pmem image reader (both forms: version 1 single
 * stream, version 2 chunked), every way it is used: the in-memory parser, the streaming
 * reader, the PE-range reader and the unit-by-unit reader mp2sim uses (the directive's
 * PE count, size and CRC come from the image's own header when it has one, so the payload
 * checks are reached). */
#include <stdlib.h>
#include <string.h>

#include "fuzz_file.h"
#include "mp2/trace.h"

static void sink_none(void *ctx, size_t offset, const uint8_t *d, size_t n)
{
    (void)ctx;
    (void)offset;
    (void)d;
    (void)n;
}

/* A place for a range read: a buffer of the range's bytes. */
typedef struct fuzz_range {
    uint8_t *buf;
    size_t size;
} fuzz_range;

static uint8_t *place_range(void *ctx, size_t off, size_t *room)
{
    fuzz_range *r = ctx;
    if (off >= r->size)
        return NULL;
    *room = r->size - off;
    return r->buf + off;
}

/* The unit reader's callbacks: every unit must lie inside the range read and the image's
 * bytes per PE (abort otherwise: a finding); columns are placed in a scratch buffer. */
typedef struct fuzz_units {
    uint32_t pes, bytes;
    uint8_t *scratch;
    size_t cap;
} fuzz_units;

static void unit_inside(const fuzz_units *f, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    if (n == 0 || (uint64_t)p + n > f->pes || w == 0 || w > MP2_PMEM_COL ||
        a % MP2_PMEM_COL || (uint64_t)a + w > f->bytes)
        abort();
}

static void units_same(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v,
                       uint32_t w)
{
    unit_inside(ctx, p, n, a, w);
    (void)v;
}

/* On the second pass's threads: a column of the range's first chunk (one thread decodes it)
 * is placed in the scratch buffer, any other given (col) */
static uint8_t *units_place(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    fuzz_units *f = ctx;
    unit_inside(f, p, n, a, w);
    return p == 0 && (size_t)n * w <= f->cap ? f->scratch : NULL;
}

static void units_reserve(void *ctx, uint32_t p, uint32_t n, uint32_t a, uint32_t w)
{
    unit_inside(ctx, p, n, a, w);
}

static void units_col(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d,
                      uint32_t w)
{
    unit_inside(ctx, p, n, a, w);
    volatile uint8_t last = d[(size_t)n * w - 1]; /* its last byte is readable */
    (void)last;
}

static uint32_t le32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *path = fuzz_file(".pmem", data, size);
    mp2_pmem_image img;
    if (pmem_parse(data, size, "fuzz.pmem", &img) == 0)
        pmem_free(&img);
    mp2_program p;
    memset(&p, 0, sizeof p);
    p.path = (char *)"fuzz.trace";
    p.pmem.present = 1;
    p.pmem.file = (char *)path;
    p.pmem.line = 3;
    if (size >= 36) {
        p.pmem.pes = le32(data + 12);
        p.pmem.bytes = le32(data + 16);
        p.pmem.crc32 = le32(data + 32);
    }
    trace_stream_pmem(&p, sink_none, NULL);
    /* the middle third of the PEs, when the image is small enough to hold */
    if (p.pmem.pes >= 3 && p.pmem.bytes && (uint64_t)p.pmem.pes * p.pmem.bytes <= (1u << 24)) {
        const uint32_t lo = p.pmem.pes / 3, hi = 2 * (p.pmem.pes / 3);
        fuzz_range r = {NULL, (size_t)(hi - lo) * p.pmem.bytes};
        r.buf = malloc(r.size ? r.size : 1);
        if (r.buf) {
            trace_place_pmem_range(&p, lo, hi, place_range, &r);
            free(r.buf);
        }
        fuzz_units f = {hi - lo, p.pmem.bytes, NULL, (size_t)(hi - lo) * MP2_PMEM_COL};
        f.scratch = malloc(f.cap ? f.cap : 1);
        const pmem_units units = {&f,        sink_none, units_same, units_place,
                                  units_col, units_reserve, 2, NULL};
        if (f.scratch)
            trace_load_pmem_units(&p, lo, hi, &units);
        free(f.scratch);
    }
    unlink(path);
    return 0;
}
