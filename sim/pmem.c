/* pmem.c — the binary initial PE memory image format (NAME.pmem, layout in mp2/trace.h):
 * parser (whole or streamed), writer, and loading the image a program's .pmem directive
 * names.  Errors are "file: what", one line. */
#define _DEFAULT_SOURCE /* preadv (Linux, the BSDs) */
#include "mp2/trace.h"

#include <stdlib.h>
#include <stdint.h>
#include <string.h>
#include <unistd.h>
#include <sys/uio.h>
#include <lz4.h>
#include <zlib.h>
#define ZSTD_STATIC_LINKING_ONLY /* ZSTD_c_literalCompressionMode (zstd_chunk_params) */
#include <zstd.h>

#include "mp2/util.h"

/* ------------------------------------------------------------------------------------------
 * .pmem images
 * ---------------------------------------------------------------------------------------- */

static const char pmem_magic[8] = {'M', 'P', '2', 'P', 'M', 'E', 'M', '\0'};
enum { MAX_PMEM_TOTAL = 1u << 31 }; /* 2 GiB: 16K PEs x 64 KB is 1 GiB */

static uint32_t rd32(const uint8_t *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static void wr32(uint8_t *b, uint32_t v)
{
    b[0] = (uint8_t)v;
    b[1] = (uint8_t)(v >> 8);
    b[2] = (uint8_t)(v >> 16);
    b[3] = (uint8_t)(v >> 24);
}

static size_t regs_bytes(uint32_t pes)
{
    return ((size_t)pes * MP2_NREGS + MP2_NREGS) * 4;
}

uint32_t pmem_crc(const mp2_pmem_image *img)
{
    return mp2_crc32(img->data, (size_t)img->pes * img->bytes);
}

void pmem_free(mp2_pmem_image *img)
{
    free(img->data);
    free(img->regs);
    free(img->acu_regs);
    memset(img, 0, sizeof *img);
}

/* What the header of a .pmem file says. */
typedef struct pmem_head {
    uint32_t pes, bytes, flags;
    size_t mem;        /* pes * bytes: the memory part of the payload */
    size_t want;       /* the whole uncompressed payload: memory, then registers if flagged */
    uint32_t crc_mem;  /* CRC-32 of the memory part (what a .pmem directive records) */
} pmem_head;

/* Where the payload at offset at of the memory part goes when place gives it a window: the
 * window, with *room set to its size clamped to the memory part and to cap; NULL (and *room
 * unchanged) when the piece goes through the sink instead. */
static uint8_t *place_window(pmem_place place, void *ctx, size_t at, size_t mem, size_t cap,
                             size_t *room)
{
    if (!place || at >= mem)
        return NULL;
    size_t r = 0;
    uint8_t *d = place(ctx, at, &r);
    if (!d || !r)
        return NULL;
    r = r < mem - at ? r : mem - at;
    *room = r < cap ? r : cap;
    return d;
}

/* Check the header of an image file held in memory and stream its whole uncompressed
 * payload into sink, chunk by chunk, as it is decompressed; then check the length and the
 * CRC.  With place, the memory part is decompressed (or copied) straight to where place
 * says instead (the sink sees only what follows it).  The one reader of the format:
 * pmem_parse, trace_stream_pmem and trace_place_pmem are built on it. */
static int pmem_stream(const uint8_t *file, size_t n, const char *path, pmem_sink sink,
                       pmem_place place, void *ctx, pmem_head *h)
{
    if (n < MP2_PMEM_HEADER)
        return mp2_error("%s: truncated header (%zu bytes, a .pmem header is %d)", path, n,
                         MP2_PMEM_HEADER);
    if (memcmp(file, pmem_magic, sizeof pmem_magic) != 0)
        return mp2_error("%s: not a .pmem file (bad magic)", path);
    uint32_t version = rd32(file + 8), pes = rd32(file + 12), bytes = rd32(file + 16);
    uint32_t flags = rd32(file + 20);
    uint64_t stored = (uint64_t)rd32(file + 24) | (uint64_t)rd32(file + 28) << 32;
    uint32_t crc = rd32(file + 32);
    if (mp2_crc32(file, 36) != rd32(file + 36))
        return mp2_error("%s: corrupt header (header checksum mismatch)", path);
    if (version != MP2_PMEM_VERSION)
        return mp2_error("%s: unsupported .pmem version %u (this reads versions %d and %d)",
                         path, version, MP2_PMEM_VERSION, MP2_PMEM_VERSION_CHUNKED);
    if (flags & ~(uint32_t)(MP2_PMEM_F_ZLIB | MP2_PMEM_F_REGS | MP2_PMEM_F_ZSTD) ||
        ((flags & MP2_PMEM_F_ZLIB) && (flags & MP2_PMEM_F_ZSTD)))
        return mp2_error("%s: unknown flags 0x%x", path, flags);
    /* no memory with registers: the dump of a program that used none */
    if (pes == 0 || (bytes == 0 && !(flags & MP2_PMEM_F_REGS)) ||
        (uint64_t)pes * bytes > MAX_PMEM_TOTAL)
        return mp2_error("%s: impossible size: %u PEs x %u bytes", path, pes, bytes);
    size_t mem = (size_t)pes * bytes;
    size_t want = mem + ((flags & MP2_PMEM_F_REGS) ? regs_bytes(pes) : 0);
    if (stored > n - MP2_PMEM_HEADER)
        return mp2_error("%s: truncated: header says %llu payload bytes, file has %zu", path,
                         (unsigned long long)stored, n - MP2_PMEM_HEADER);
    if (stored < n - MP2_PMEM_HEADER)
        return mp2_error("%s: %zu bytes of trailing garbage after the payload", path,
                         n - MP2_PMEM_HEADER - (size_t)stored);
    const uint8_t *payload = file + MP2_PMEM_HEADER;
    uint32_t c_all = 0, c_mem = 0;
    size_t done = 0;
    /* hand a piece of the payload to the sink (memory part only) and fold it into the CRCs */
#define FEED(buf, len)                                                                        \
    do {                                                                                      \
        size_t len_ = (len);                                                                  \
        c_all = mp2_crc32_more(c_all, (buf), len_);                                           \
        if (want != mem && done < mem) /* registers follow: the memory has its own CRC */     \
            c_mem = mp2_crc32_more(c_mem, (buf), len_ < mem - done ? len_ : mem - done);      \
        if (!placed_)                                                                         \
            sink(ctx, done, (buf), len_);                                                     \
        done += len_;                                                                         \
    } while (0)
    int placed_ = 0;
    if (flags & MP2_PMEM_F_ZLIB) {
        enum { CHUNK = 1 << 18 };
        uint8_t *buf = mp2_malloc(CHUNK);
        z_stream z;
        memset(&z, 0, sizeof z);
        int zr = inflateInit(&z);
        z.next_in = (Bytef *)(uintptr_t)payload;
        uint64_t left = stored;
        while (zr == Z_OK) {
            if (z.avail_in == 0 && left) {
                uInt take = left > (1u << 30) ? (1u << 30) : (uInt)left;
                z.avail_in = take;
                left -= take;
            }
            size_t room = CHUNK;
            uint8_t *d = place_window(place, ctx, done, mem, 1u << 30, &room);
            uint8_t *dst = d ? d : buf;
            placed_ = d != NULL;
            z.next_out = dst;
            z.avail_out = (uInt)room;
            zr = inflate(&z, Z_NO_FLUSH);
            size_t got = room - z.avail_out;
            if (done + got > want) {
                zr = Z_DATA_ERROR;
                break;
            }
            if (got)
                FEED(dst, got);
            if (zr == Z_BUF_ERROR && z.avail_in == 0 && !left)
                break;
        }
        inflateEnd(&z);
        free(buf);
        if (zr != Z_STREAM_END || done != want)
            return mp2_error("%s: corrupt compressed data (%s)", path,
                             zr == Z_STREAM_END || zr == Z_BUF_ERROR ? "wrong length"
                                                                     : zError(zr));
    } else if (flags & MP2_PMEM_F_ZSTD) {
        enum { CHUNK = 1 << 18 };
        uint8_t *buf = mp2_malloc(CHUNK);
        ZSTD_DCtx *zd = ZSTD_createDCtx();
        ZSTD_inBuffer zin = {payload, (size_t)stored, 0};
        size_t zr = 1;
        const char *why = NULL;
        while (!why) {
            size_t room = CHUNK;
            uint8_t *d = place_window(place, ctx, done, mem, SIZE_MAX, &room);
            uint8_t *dst = d ? d : buf;
            placed_ = d != NULL;
            ZSTD_outBuffer zout = {dst, room, 0};
            zr = ZSTD_decompressStream(zd, &zout, &zin);
            if (ZSTD_isError(zr)) {
                why = ZSTD_getErrorName(zr);
                break;
            }
            if (done + zout.pos > want) {
                why = "wrong length";
                break;
            }
            if (zout.pos)
                FEED(dst, zout.pos);
            if (zr == 0 || (zout.pos == 0 && zin.pos == zin.size))
                break;
        }
        ZSTD_freeDCtx(zd);
        free(buf);
        if (!why && (zr != 0 || zin.pos != zin.size || done != want))
            why = "wrong length";
        if (why)
            return mp2_error("%s: corrupt compressed data (%s)", path, why);
    } else {
        if (stored != want)
            return mp2_error("%s: payload is %llu bytes, %u PEs x %u bytes needs %zu", path,
                             (unsigned long long)stored, pes, bytes, want);
        for (size_t at = 0; at < want;) {
            size_t k = want - at < (1u << 30) ? want - at : 1u << 30;
            uint8_t *d = place_window(place, ctx, at, mem, 1u << 30, &k);
            placed_ = d != NULL;
            if (d)
                memcpy(d, payload + at, k);
            FEED(payload + at, k);
            at += k;
        }
    }
#undef FEED
    if ((uint32_t)c_all != crc)
        return mp2_error("%s: checksum mismatch: data has CRC-32 0x%08x, header says 0x%08x",
                         path, (uint32_t)c_all, crc);
    h->pes = pes;
    h->bytes = bytes;
    h->flags = flags;
    h->mem = mem;
    h->want = want;
    h->crc_mem = want == mem ? (uint32_t)c_all : (uint32_t)c_mem;
    return 0;
}

/* ------------------------------------------------------------------------------------------
 * Version 2: chunked images
 * ---------------------------------------------------------------------------------------- */

/* A writer's default chunk: about CHUNK_TARGET bytes; of the column form, larger, so that
 * each column is COL_TARGET bytes, while the chunk stays within COL_CHUNK_MAX (a reader puts
 * a column stored as it is straight into its place with one piece of a read: 2 KB pieces of
 * 64-PE chunks made a 256^3 octree frame's 385 MB image take 1.6 times the CPU of 32 KB ones,
 * most of it the system's per-piece work) */
enum { MAX_PMEM2_TOTAL_SHIFT = 36, MAX_CHUNK = 1u << 30, CHUNK_TARGET = 4u << 20,
       COL_TARGET = 32u << 10, COL_CHUNK_MAX = 64u << 20, WRITE_PIECE = 1u << 20 };
/* The chunked writer's LZ4 acceleration (1 = LZ4's default; larger: faster, larger files). */
enum { LZ4_ACCEL = 1 };

/* Where a reader gets the file's bytes: held in memory, or read from an open file. */
typedef struct psrc {
    const uint8_t *mem;
    FILE *fp;
    uint64_t size;
} psrc;

/* n bytes at off into buf; -1 if they are not all there. */
static int src_read(const psrc *s, uint64_t off, void *buf, size_t n)
{
    if (off > s->size || n > s->size - off)
        return -1;
    if (s->mem) {
        memcpy(buf, s->mem + off, n);
        return 0;
    }
    /* pread: readers on several threads share the file */
    for (uint8_t *b = buf; n;) {
        const ssize_t r = pread(fileno(s->fp), b, n, (off_t)off);
        if (r <= 0)
            return -1;
        b += r;
        off += (uint64_t)r;
        n -= (size_t)r;
    }
    return 0;
}

static uint64_t rd64(const uint8_t *b)
{
    return (uint64_t)rd32(b) | (uint64_t)rd32(b + 4) << 32;
}

static void wr64(uint8_t *b, uint64_t v)
{
    wr32(b, (uint32_t)v);
    wr32(b + 4, (uint32_t)(v >> 32));
}

/* A chunked image's header and index, checked. */
typedef struct chunked {
    uint32_t pes, bytes, flags, cpes, nchunks, crc_mem;
    uint8_t *index;          /* nchunks entries of MP2_PMEM2_ENTRY bytes */
    uint32_t acu[MP2_NREGS]; /* with registers */
    size_t max_stored;       /* the largest chunk as stored */
} chunked;

static uint32_t chunk_count(const chunked *c, uint32_t k)
{
    uint32_t lo = k * c->cpes;
    return c->pes - lo < c->cpes ? c->pes - lo : c->cpes;
}

/* Uncompressed bytes of a chunk of n PEs. */
static size_t chunk_raw_bytes(uint32_t n, uint32_t bytes, uint32_t flags)
{
    return (size_t)n * bytes + ((flags & MP2_PMEM_F_REGS) ? (size_t)n * MP2_NREGS * 4 : 0);
}

static int chunked_fail(chunked *c)
{
    free(c->index);
    c->index = NULL;
    return -1;
}

static int chunked_open(const psrc *s, const char *path, chunked *c)
{
    memset(c, 0, sizeof *c);
    uint8_t h[MP2_PMEM2_HEADER];
    if (src_read(s, 0, h, sizeof h) != 0)
        return mp2_error("%s: truncated header (%llu bytes, a chunked .pmem header is %d)", path,
                         (unsigned long long)s->size, MP2_PMEM2_HEADER);
    if (mp2_crc32(h, 52) != rd32(h + 52))
        return mp2_error("%s: corrupt header (header checksum mismatch)", path);
    c->pes = rd32(h + 12);
    c->bytes = rd32(h + 16);
    c->flags = rd32(h + 20);
    c->cpes = rd32(h + 24);
    c->nchunks = rd32(h + 28);
    c->crc_mem = rd32(h + 32);
    uint64_t ioff = rd64(h + 40);
    const uint32_t codecs = c->flags & (MP2_PMEM_F_ZLIB | MP2_PMEM_F_ZSTD | MP2_PMEM_F_LZ4);
    if (c->flags & ~(uint32_t)(MP2_PMEM_F_REGS | MP2_PMEM_F_COLS | codecs) ||
        (codecs & (codecs - 1)) || ((c->flags & MP2_PMEM_F_COLS) && codecs != MP2_PMEM_F_LZ4))
        return mp2_error("%s: unknown flags 0x%x", path, c->flags);
    /* no memory at all is allowed with registers: the dump of a program that used none */
    if (c->pes == 0 || (c->bytes == 0 && !(c->flags & MP2_PMEM_F_REGS)) ||
        (uint64_t)c->pes * c->bytes > (UINT64_C(1) << MAX_PMEM2_TOTAL_SHIFT))
        return mp2_error("%s: impossible size: %u PEs x %u bytes", path, c->pes, c->bytes);
    if (c->cpes == 0 || c->cpes > c->pes ||
        chunk_raw_bytes(c->cpes, c->bytes, c->flags) > MAX_CHUNK ||
        c->nchunks != (c->pes - 1) / c->cpes + 1)
        return mp2_error("%s: impossible chunking: %u chunks of %u PEs for %u PEs of %u bytes",
                         path, c->nchunks, c->cpes, c->pes, c->bytes);
    const size_t ilen = (size_t)c->nchunks * MP2_PMEM2_ENTRY +
                        ((c->flags & MP2_PMEM_F_REGS) ? MP2_NREGS * 4 : 0);
    if (ioff < MP2_PMEM2_HEADER || ioff > s->size || s->size - ioff < ilen + 4)
        return mp2_error("%s: truncated index: header says %u chunks indexed at byte %llu, "
                         "file has %llu bytes", path, c->nchunks, (unsigned long long)ioff,
                         (unsigned long long)s->size);
    if (s->size - ioff > ilen + 4)
        return mp2_error("%s: %llu bytes of trailing garbage after the index", path,
                         (unsigned long long)(s->size - ioff - ilen - 4));
    c->index = mp2_malloc(ilen + 4);
    if (src_read(s, ioff, c->index, ilen + 4) != 0) {
        chunked_fail(c);
        return mp2_error("%s: read error in the index", path);
    }
    if (mp2_crc32(c->index, ilen) != rd32(c->index + ilen)) {
        chunked_fail(c);
        return mp2_error("%s: corrupt index (index checksum mismatch)", path);
    }
    if (c->flags & MP2_PMEM_F_REGS)
        for (uint32_t r = 0; r < MP2_NREGS; r++)
            c->acu[r] = rd32(c->index + (size_t)c->nchunks * MP2_PMEM2_ENTRY + 4 * r);
    /* the chunks lie back to back from the header to the index */
    uint64_t at = MP2_PMEM2_HEADER;
    const int codec = codecs != 0;
    for (uint32_t k = 0; k < c->nchunks; k++) {
        const uint8_t *e = c->index + (size_t)k * MP2_PMEM2_ENTRY;
        uint64_t off = rd64(e), st = rd64(e + 8);
        size_t raw = chunk_raw_bytes(chunk_count(c, k), c->bytes, c->flags);
        if (off != at || st > ioff - off || (!codec && st != raw) ||
            st > 2 * (uint64_t)raw + 4096) {
            chunked_fail(c);
            return mp2_error("%s: corrupt index: chunk %u lies at byte %llu, %llu bytes "
                             "(expected at byte %llu, before the index at %llu)", path, k,
                             (unsigned long long)off, (unsigned long long)st,
                             (unsigned long long)at, (unsigned long long)ioff);
        }
        if (st > c->max_stored)
            c->max_stored = (size_t)st;
        at = off + st;
    }
    if (at != ioff) {
        chunked_fail(c);
        return mp2_error("%s: corrupt index: the chunks end at byte %llu, the index starts at "
                         "%llu", path, (unsigned long long)at, (unsigned long long)ioff);
    }
    return 0;
}

/* ---- the column form ---- */

/* A unit's kind in a chunk's table.  The writer stores a column in LZ4 (COL_LZ4) only when
 * its block takes at most 1/COL_LZ4_PART of the column's bytes, else as it is (COL_RAW), which
 * a reader of a file reads straight into PE memory: the kernel's copy out of the page cache
 * costs less CPU than decoding a block into place however well LZ4 did, so LZ4 is kept only
 * where it makes the file much smaller (mostly repeats, which decode fast).  On 128^3 wto's
 * image, whose LZ4 columns it stored in 45 % of their bytes, all-raw loading took 0.62 of the
 * CPU (file +24 %), this rule 0.62-0.74 (file +17 %); 256^3 wto 0.72 (+8 %) and 0.74 (+4 %). */
enum { COL_SAME = 0, COL_LZ4 = 1, COL_RAW = 2, COL_LZ4_PART = 4 };

static uint32_t col_units(uint32_t bytes)
{
    return (uint32_t)(((uint64_t)bytes + MP2_PMEM_COL - 1) / MP2_PMEM_COL);
}

/* Bytes of unit u. */
static uint32_t col_width(uint32_t bytes, uint32_t u)
{
    const uint32_t a = u * MP2_PMEM_COL;
    return bytes - a < MP2_PMEM_COL ? bytes - a : MP2_PMEM_COL;
}

/* Bytes of a column chunk's kinds, padded. */
static size_t col_table(uint32_t units)
{
    return ((size_t)units + 3) / 4 * 4;
}

/* Scratch space a column reader needs: one column of a whole chunk, or its registers. */
static size_t col_scratch(const chunked *c)
{
    const size_t col = (size_t)c->cpes * MP2_PMEM_COL;
    const size_t regs = (c->flags & MP2_PMEM_F_REGS) ? (size_t)c->cpes * MP2_NREGS * 4 : 0;
    return col > regs ? col : regs;
}

static int chunk_corrupt(const char *path, uint32_t k, uint32_t lo, uint32_t n, const char *why)
{
    return mp2_error("%s: chunk %u (PEs %u..%u): corrupt compressed data (%s)", path, k, lo,
                     lo + n - 1, why);
}

/* One LZ4 block of st bytes at src into exactly raw bytes at out; NULL or what is wrong. */
static const char *lz4_block(const uint8_t *src, uint64_t st, uint8_t *out, size_t raw)
{
    /* raw <= MAX_CHUNK fits an int (chunked_open); st may not */
    const int r = st > INT32_MAX ? -1
                                 : LZ4_decompress_safe((const char *)src, (char *)out, (int)st,
                                                       (int)raw);
    return r < 0 ? "malformed LZ4 block" : (size_t)r != raw ? "wrong length" : NULL;
}

/* What is wrong with a chunk in columns, if anything: why (NULL: nothing, or a checksum
 * mismatch when crc_bad), the CRC-32 its data has. */
typedef struct col_err {
    const char *why;
    int crc_bad;
    uint32_t crc;
} col_err;

/* The table of chunk k (n PEs) in columns: its kinds at src (avail bytes of its st stored
 * there, at least its head when st is consistent), checked against st; *head the bytes
 * before the units' bytes, *same the units' bytes stored once.  NULL or what is wrong. */
static const char *cols_parse(const chunked *c, uint32_t n, const uint8_t *src, size_t avail,
                              size_t st, size_t *head, size_t *same)
{
    const uint32_t units = col_units(c->bytes);
    const size_t tab = col_table(units), regs = (c->flags & MP2_PMEM_F_REGS) != 0;
    if (st < tab || avail < tab)
        return "column table cut short";
    size_t ncols = 0;
    *same = 0;
    for (uint32_t v = 0; v < units; v++) {
        if (src[v] > COL_RAW)
            return "unknown unit kind";
        ncols += src[v] != COL_SAME;
        *same += src[v] ? 0 : col_width(c->bytes, v);
    }
    *head = tab + 4 * (ncols + regs);
    if (st < *head || avail < *head)
        return "column sizes do not add up";
    uint64_t blocks = 0;
    for (uint32_t v = 0, i = 0; v < units; v++) {
        if (src[v] == COL_SAME)
            continue;
        const uint32_t sz = rd32(src + tab + 4 * i++);
        if (src[v] == COL_RAW && sz != (uint64_t)n * col_width(c->bytes, v))
            return "a column stored as it is has the wrong size";
        blocks += sz;
    }
    if (regs)
        blocks += rd32(src + tab + 4 * ncols);
    return (uint64_t)*head + *same + blocks != st ? "column sizes do not add up" : NULL;
}

/* The most bytes of a chunk's table: its kinds and a size per column and for the registers. */
static size_t col_sizes_max(uint32_t units)
{
    return col_table(units) + 4 * ((size_t)units + 1);
}

/* Chunk k's table read from the file into buf (col_sizes_max bytes of room; no more than
 * the chunk's stored bytes are read) and parsed: *st the chunk's stored size, *head and *same
 * as cols_parse, *why NULL or what is wrong with it.  0, or -1 if it could not be read. */
static int col_table_read(const psrc *s, const chunked *c, uint32_t k, uint8_t *buf,
                          size_t *st, size_t *head, size_t *same, const char **why)
{
    const uint8_t *e = c->index + (size_t)k * MP2_PMEM2_ENTRY;
    const size_t lim = col_sizes_max(col_units(c->bytes));
    *st = (size_t)rd64(e + 8);
    const size_t got = lim < *st ? lim : *st;
    if (src_read(s, rd64(e), buf, got) != 0)
        return -1;
    *why = cols_parse(c, chunk_count(c, k), buf, got, *st, head, same);
    return 0;
}

/* Where a chunk's blocks are (its columns in unit order, then its registers), when not one
 * after another after the units stored once as the chunk is stored (cols_fetch): block i's
 * stored bytes at at[i], or, for a column stored as it is, already in place at done[i], its
 * CRC-32 dcrc[i] (worked out as it was read, while in the host's cache). */
typedef struct col_blocks {
    size_t avail; /* the bytes of the chunk's head at src */
    const uint8_t **at;
    uint8_t **done;
    uint32_t *dcrc;
} col_blocks;

/* Chunk k of an image in columns, its st stored bytes at src (or its head there and its
 * blocks where bl says): its columns for PEs in [lo, hi) handed to u (PE indices from lo;
 * the units stored once too if u->same), in unit order; its registers decoded into regs
 * (NULL: scratch, only checked); its CRC checked.  scratch: col_scratch bytes.  The whole
 * chunk is decoded and checked even when only some of its PEs are wanted.  0, or -1 with
 * *err said. */
static int cols_decode(const chunked *c, uint32_t k, const uint8_t *src, size_t st, uint32_t lo,
                       uint32_t hi, const pmem_units *u, uint8_t *scratch, uint8_t *regs,
                       const col_blocks *bl, col_err *err)
{
    const uint32_t n = chunk_count(c, k), c0 = k * c->cpes, units = col_units(c->bytes);
    const uint32_t a = lo > c0 ? lo : c0, b = hi < c0 + n ? hi : c0 + n;
    const int whole = a == c0 && b == c0 + n;
    size_t head, same;
    memset(err, 0, sizeof *err);
    if ((err->why = cols_parse(c, n, src, bl ? bl->avail : st, st, &head, &same)) != NULL)
        return -1;
    const size_t tab = col_table(units);
    uint32_t crc = mp2_crc32_more(0, src, units);
    const uint8_t *sv = src + head, *bp = sv + same;
    size_t bi = 0;
    /* a column read into place: its CRC-32 appended to crc's (zlib's operator, for the
     * columns' two lengths: every unit's but the last, and the last's) */
    uLong op_len = 0, op_last = 0;
    if (bl && units) {
        op_len = crc32_combine_gen((z_off_t)((size_t)n * MP2_PMEM_COL));
        op_last = crc32_combine_gen((z_off_t)((size_t)n * col_width(c->bytes, units - 1)));
    }
    for (uint32_t v = 0; v < units; v++) {
        const uint32_t w = col_width(c->bytes, v), at = v * MP2_PMEM_COL;
        if (!src[v]) {
            crc = mp2_crc32_more(crc, sv, w);
            if (a < b && u->same)
                u->same(u->ctx, a - lo, b - a, at, sv, w);
            sv += w;
            continue;
        }
        const uint32_t sz = rd32(src + tab + 4 * bi);
        const uint8_t *from = bl ? bl->at[bi] : bp;
        uint8_t *done = bl ? bl->done[bi] : NULL;
        const size_t len = (size_t)n * w;
        bi++;
        bp += sz;
        if (done) { /* read straight into place */
            crc = (uint32_t)crc32_combine_op(crc, bl->dcrc[bi - 1],
                                             v + 1 == units ? op_last : op_len);
            continue;
        }
        uint8_t *dst = whole && u->place ? u->place(u->ctx, a - lo, n, at, w) : NULL;
        const uint8_t *out = from;
        if (src[v] == COL_RAW) {
            if (dst)
                memcpy(dst, from, len);
        } else {
            if ((err->why = lz4_block(from, sz, dst ? dst : scratch, len)) != NULL)
                return -1;
            out = dst ? dst : scratch;
        }
        crc = mp2_crc32_more(crc, out, len);
        if (!dst && a < b)
            u->col(u->ctx, a - lo, b - a, at, out + (size_t)(a - c0) * w, w);
    }
    if (c->flags & MP2_PMEM_F_REGS) {
        uint8_t *out = regs ? regs : scratch;
        if ((err->why = lz4_block(bl ? bl->at[bi] : bp, rd32(src + tab + 4 * bi), out,
                                  (size_t)n * MP2_NREGS * 4)) != NULL)
            return -1;
        crc = mp2_crc32_more(crc, out, (size_t)n * MP2_NREGS * 4);
    }
    err->crc = crc;
    err->crc_bad = crc != rd32(c->index + (size_t)k * MP2_PMEM2_ENTRY + 16);
    return err->crc_bad ? -1 : 0;
}

/* Say what cols_decode found wrong with chunk k.  -1. */
static int cols_fail(const char *path, const chunked *c, uint32_t k, const col_err *err)
{
    const uint32_t n = chunk_count(c, k), c0 = k * c->cpes;
    if (!err->crc_bad)
        return chunk_corrupt(path, k, c0, n, err->why);
    return mp2_error("%s: chunk %u (PEs %u..%u): checksum mismatch: data has CRC-32 0x%08x, "
                     "index says 0x%08x", path, k, c0, c0 + n - 1, err->crc,
                     rd32(c->index + (size_t)k * MP2_PMEM2_ENTRY + 16));
}

static int cols_chunk(const char *path, const chunked *c, uint32_t k, const uint8_t *src,
                      size_t st, uint32_t lo, uint32_t hi, const pmem_units *u,
                      uint8_t *scratch, uint8_t *regs)
{
    col_err err;
    return cols_decode(c, k, src, st, lo, hi, u, scratch, regs, NULL, &err) != 0
               ? cols_fail(path, c, k, &err)
               : 0;
}

/* A chunk in columns put back PE-major: PE i's memory at out + i * bytes. */
typedef struct transposed {
    uint8_t *out;
    uint32_t bytes;
} transposed;

static void tr_same(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *v, uint32_t w)
{
    const transposed *t = ctx;
    for (uint32_t i = p; i < p + n; i++)
        memcpy(t->out + (size_t)i * t->bytes + a, v, w);
}

static void tr_col(void *ctx, uint32_t p, uint32_t n, uint32_t a, const uint8_t *d, uint32_t w)
{
    const transposed *t = ctx;
    for (uint32_t i = 0; i < n; i++)
        memcpy(t->out + (size_t)(p + i) * t->bytes + a, d + (size_t)i * w, w);
}

/* The first n of chunk k's stored bytes (n 0: all of them, *st): in the image held in
 * memory, or read into in; NULL on a read error (chunk_unread says it). */
static const uint8_t *chunk_stored(const psrc *s, const chunked *c, uint32_t k, uint8_t *in,
                                   size_t n, size_t *st)
{
    const uint8_t *e = c->index + (size_t)k * MP2_PMEM2_ENTRY;
    uint64_t off = rd64(e);
    *st = (size_t)rd64(e + 8);
    if (s->mem)
        return s->mem + off;
    return src_read(s, off, in, n && n < *st ? n : *st) == 0 ? in : NULL;
}

static int chunk_unread(const char *path, const chunked *c, uint32_t k)
{
    uint32_t n = chunk_count(c, k), lo = k * c->cpes;
    return mp2_error("%s: chunk %u (PEs %u..%u): read error", path, k, lo, lo + n - 1);
}

/* Decode chunk k into out (chunk_raw_bytes of it), checking its CRC; in is scratch space of
 * max_stored bytes (unused when the image is held in memory), cs col_scratch bytes (for an
 * image in columns).  *crc_mem: the CRC-32 of its memory part (what the whole-image CRC is
 * combined from). */
static int chunk_decode(const psrc *s, const char *path, const chunked *c, uint32_t k,
                        uint8_t *out, uint8_t *in, uint8_t *cs, uint32_t *crc_mem,
                        ZSTD_DCtx *zd)
{
    const uint8_t *e = c->index + (size_t)k * MP2_PMEM2_ENTRY;
    size_t st;
    uint32_t n = chunk_count(c, k), lo = k * c->cpes;
    size_t raw = chunk_raw_bytes(n, c->bytes, c->flags);
    const uint8_t *src = chunk_stored(s, c, k, in, 0, &st);
    if (!src)
        return chunk_unread(path, c, k);
    const size_t mem = (size_t)n * c->bytes;
    if (c->flags & MP2_PMEM_F_COLS) {
        transposed t = {out, c->bytes};
        const pmem_units tu = {&t, NULL, tr_same, NULL, tr_col, NULL, 1, NULL};
        if (cols_chunk(path, c, k, src, st, lo, lo + n, &tu, cs, out + mem) != 0)
            return -1;
        *crc_mem = mp2_crc32_more(0, out, mem);
        if (*crc_mem != rd32(e + 20))
            return mp2_error("%s: chunk %u (PEs %u..%u): checksum mismatch: memory has CRC-32 "
                             "0x%08x, index says 0x%08x", path, k, lo, lo + n - 1, *crc_mem,
                             rd32(e + 20));
        return 0;
    }
    const char *why = NULL;
    if (c->flags & MP2_PMEM_F_ZLIB) {
        z_stream z;
        memset(&z, 0, sizeof z);
        if (inflateInit(&z) != Z_OK) {
            why = "zlib init failed";
        } else {
            z.next_in = (Bytef *)(uintptr_t)src;
            z.avail_in = (uInt)st;
            z.next_out = out;
            z.avail_out = (uInt)raw;
            int zr = inflate(&z, Z_FINISH);
            if (zr != Z_STREAM_END || z.avail_out != 0 || z.avail_in != 0)
                why = zr == Z_STREAM_END || zr == Z_BUF_ERROR ? "wrong length" : zError(zr);
            inflateEnd(&z);
        }
    } else if (c->flags & MP2_PMEM_F_ZSTD) {
        size_t r = zd ? ZSTD_decompressDCtx(zd, out, raw, src, st)
                      : ZSTD_decompress(out, raw, src, st);
        if (ZSTD_isError(r))
            why = ZSTD_getErrorName(r);
        else if (r != raw)
            why = "wrong length";
    } else if (c->flags & MP2_PMEM_F_LZ4) {
        why = lz4_block(src, st, out, raw);
    } else {
        memcpy(out, src, raw);
    }
    if (why)
        return chunk_corrupt(path, k, lo, n, why);
    /* one pass: the memory part's CRC, then on over the registers to the chunk's */
    const uint32_t cm = mp2_crc32_more(0, out, mem);
    uint32_t crc = mp2_crc32_more(cm, out + mem, raw - mem);
    *crc_mem = cm;
    if (crc != rd32(e + 16))
        return mp2_error("%s: chunk %u (PEs %u..%u): checksum mismatch: data has CRC-32 "
                         "0x%08x, index says 0x%08x", path, k, lo, lo + n - 1, crc,
                         rd32(e + 16));
    return 0;
}

/* What a chunked read hands on, chunk by chunk: PEs [lo, lo + n), their memory (n * bytes)
 * and registers (64 u32 each, little-endian, or NULL). */
typedef void (*chunk_fn)(void *ctx, uint32_t lo, uint32_t n, const uint8_t *mem,
                         const uint8_t *regs);

/* Read the chunks covering PEs [lo, hi) in order, handing each to fn; a whole read (0, pes)
 * also checks the whole-image CRC against the header's. */
static int chunked_read(const psrc *s, const char *path, const chunked *c, uint32_t lo,
                        uint32_t hi, chunk_fn fn, void *ctx)
{
    uint8_t *out = mp2_malloc(chunk_raw_bytes(c->cpes, c->bytes, c->flags));
    uint8_t *in = s->mem ? NULL : mp2_malloc(c->max_stored ? c->max_stored : 1);
    uint8_t *cs = (c->flags & MP2_PMEM_F_COLS) ? mp2_malloc(col_scratch(c)) : NULL;
    uLong crc = 0;
    ZSTD_DCtx *zd = (c->flags & MP2_PMEM_F_ZSTD) ? ZSTD_createDCtx() : NULL;
    int rc = 0;
    for (uint32_t k = lo / c->cpes; rc == 0 && k < c->nchunks && k * c->cpes < hi; k++) {
        uint32_t cm = 0;
        rc = chunk_decode(s, path, c, k, out, in, cs, &cm, zd);
        if (rc == 0) {
            uint32_t n = chunk_count(c, k);
            crc = crc32_combine(crc, cm, (z_off_t)((size_t)n * c->bytes));
            fn(ctx, k * c->cpes, n, out,
               (c->flags & MP2_PMEM_F_REGS) ? out + (size_t)n * c->bytes : NULL);
        }
    }
    if (rc == 0 && lo == 0 && hi == c->pes && (uint32_t)crc != c->crc_mem)
        rc = mp2_error("%s: checksum mismatch: memory has CRC-32 0x%08x, header says 0x%08x",
                       path, (uint32_t)crc, c->crc_mem);
    ZSTD_freeDCtx(zd);
    free(out);
    free(in);
    free(cs);
    return rc;
}

/* An image in columns, PEs [lo, hi), unit by unit to u, in two passes.  First, on this
 * thread and in PE order, each chunk's table: its units stored once to u->same, its columns
 * announced to u->reserve, so that whatever the consumer decides from them (which units of
 * PE memory stay uniform) is decided here; a chunk the range cuts is decoded whole there
 * (its columns may be uniform on the PEs wanted).  Then the other chunks' columns, decoded
 * and checked on up to u->threads threads, each its own run of chunks: u->place and u->col
 * see disjoint PEs.  A chunk at fault is said the same way whatever the threads: the first
 * in PE order of the first pass, else of the second.  The checks are chunked_read's: each
 * chunk's CRC; on a whole read the header's CRC against the chunks' memory CRCs in the
 * index. */
typedef struct col_job {
    const psrc *s;
    const chunked *c;
    const pmem_units *u;
    uint32_t lo, hi, k0, k1;
    uint32_t bad;      /* the chunk at fault (UINT32_MAX: none) */
    int unread;        /* it could not be read */
    col_err err;
} col_job;

/* Whether the range [lo, hi) holds all of chunk k. */
static int chunk_inside(const chunked *c, uint32_t k, uint32_t lo, uint32_t hi)
{
    const uint32_t c0 = k * c->cpes;
    return c0 >= lo && c0 + chunk_count(c, k) <= hi;
}

/* The bytes at off into the cnt iovecs, in as few reads as the system takes; -1 if they are
 * not all there.  iov is used up. */
static int src_readv(const psrc *s, uint64_t off, struct iovec *iov, int cnt)
{
    enum { BATCH = 512 }; /* under every system's IOV_MAX */
    while (cnt > 0) {
        const ssize_t r = preadv(fileno(s->fp), iov, cnt < BATCH ? cnt : BATCH, (off_t)off);
        if (r <= 0)
            return -1;
        off += (uint64_t)r;
        for (size_t left = (size_t)r; left;) {
            const size_t k = left < iov->iov_len ? left : iov->iov_len;
            iov->iov_base = (uint8_t *)iov->iov_base + k;
            iov->iov_len -= k;
            left -= k;
            if (iov->iov_len == 0) {
                iov++;
                cnt--;
            }
        }
    }
    return 0;
}

/* n bytes to p as the next iovec of *ni, or the last one made longer when p follows it. */
static void iov_add(struct iovec *iov, int *ni, uint8_t *p, size_t n)
{
    if (n == 0)
        return;
    if (*ni && (uint8_t *)iov[*ni - 1].iov_base + iov[*ni - 1].iov_len == p)
        iov[*ni - 1].iov_len += n;
    else
        iov[(*ni)++] = (struct iovec){p, n};
}

/* The ni iovecs of a read at *off (src_readv), then the CRC-32 of each column of blocks
 * [b0, b1) that it put in place, while its bytes are still in the host's cache; *off past
 * them.  0, or -1 if they are not all there. */
static int fetch_part(const psrc *s, uint64_t *off, struct iovec *iov, int ni, col_blocks *bl,
                      const uint32_t *sizes, size_t b0, size_t b1)
{
    uint64_t n = 0;
    for (int i = 0; i < ni; i++)
        n += iov[i].iov_len;
    if (src_readv(s, *off, iov, ni) != 0)
        return -1;
    *off += n;
    for (size_t b = b0; b < b1; b++)
        if (bl->done[b])
            bl->dcrc[b] = mp2_crc32_more(0, bl->done[b], sizes[b]);
    return 0;
}

/* Chunk k of an image in columns from a file, all of whose PEs [lo, hi) holds: its table
 * read, then the rest in reads of about READ_PART bytes (fetch_part) that put each column
 * stored as it is straight into its place (u->place), its CRC-32 worked out there, and
 * everything else into in after the table, where bl then says; *st its stored size.  1: read
 * so; 0: not (its table does not parse: the caller reads it whole and cols_decode says what
 * is wrong); -1: a read error.  iov: room for U + 2; sizes: for U + 1. */
static int cols_fetch(const psrc *s, const chunked *c, uint32_t k, uint32_t lo,
                      const pmem_units *u, uint8_t *in, col_blocks *bl, struct iovec *iov,
                      uint32_t *sizes, size_t *st)
{
    /* a part's bytes: so many that a read costs little beside its copy, so few that they are
     * still in the host's L2 cache when their CRC is worked out (a CRC-32 of a 24 MB chunk
     * after it had been read in one took a fifth of the time of a 256^3 frame's image) */
    enum { READ_PART = 256u << 10 };
    const uint64_t off = rd64(c->index + (size_t)k * MP2_PMEM2_ENTRY);
    const uint32_t n = chunk_count(c, k), c0 = k * c->cpes, units = col_units(c->bytes);
    const size_t tab = col_table(units), regs = (c->flags & MP2_PMEM_F_REGS) != 0;
    size_t head, same;
    const char *why;
    if (col_table_read(s, c, k, in, st, &head, &same, &why) != 0)
        return -1;
    if (why)
        return 0;
    bl->avail = head;
    size_t pos = head + same, bi = 0, b0 = 0, part = same;
    uint64_t at = off + head;
    int ni = 0;
    iov_add(iov, &ni, in + head, same);
    for (uint32_t v = 0; v < units; v++) {
        if (in[v] == COL_SAME)
            continue;
        const uint32_t sz = rd32(in + tab + 4 * bi);
        uint8_t *dst = in[v] == COL_RAW && u->place
                           ? u->place(u->ctx, c0 - lo, n, v * MP2_PMEM_COL, col_width(c->bytes, v))
                           : NULL;
        sizes[bi] = sz;
        bl->done[bi] = dst;
        bl->at[bi++] = dst ? NULL : in + pos;
        iov_add(iov, &ni, dst ? dst : in + pos, sz);
        pos += dst ? 0 : sz;
        part += sz;
        if (part >= READ_PART) {
            if (fetch_part(s, &at, iov, ni, bl, sizes, b0, bi) != 0)
                return -1;
            ni = 0;
            part = 0;
            b0 = bi;
        }
    }
    if (regs) {
        bl->done[bi] = NULL;
        bl->at[bi] = in + pos;
        iov_add(iov, &ni, in + pos, rd32(in + tab + 4 * bi));
    }
    return fetch_part(s, &at, iov, ni, bl, sizes, b0, bi) == 0 ? 1 : -1;
}

static void *col_job_run(void *arg)
{
    col_job *j = arg;
    const uint32_t units = col_units(j->c->bytes);
    uint8_t *in = j->s->mem ? NULL : mp2_malloc(j->c->max_stored ? j->c->max_stored : 1);
    uint8_t *cs = mp2_malloc(col_scratch(j->c));
    struct iovec *iov = j->s->mem ? NULL : mp2_malloc(((size_t)units + 2) * sizeof *iov);
    col_blocks bl = {0, NULL, NULL, NULL};
    uint32_t *sizes = NULL;
    if (!j->s->mem) {
        bl.at = mp2_malloc(((size_t)units + 1) * sizeof *bl.at);
        bl.done = mp2_malloc(((size_t)units + 1) * sizeof *bl.done);
        bl.dcrc = mp2_malloc(((size_t)units + 1) * sizeof *bl.dcrc);
        sizes = mp2_malloc(((size_t)units + 1) * sizeof *sizes);
    }
    pmem_units cols = *j->u;
    cols.same = NULL; /* said in the first pass */
    j->bad = UINT32_MAX;
    for (uint32_t k = j->k0; k < j->k1; k++) {
        if (!chunk_inside(j->c, k, j->lo, j->hi))
            continue; /* decoded in the first pass */
        size_t st = 0;
        const int got =
            j->s->mem ? 0 : cols_fetch(j->s, j->c, k, j->lo, &cols, in, &bl, iov, sizes, &st);
        const uint8_t *src = got > 0 ? in : got == 0 ? chunk_stored(j->s, j->c, k, in, 0, &st) : NULL;
        j->unread = !src;
        if (!src || cols_decode(j->c, k, src, st, j->lo, j->hi, &cols, cs, NULL,
                                got > 0 ? &bl : NULL, &j->err) != 0) {
            j->bad = k;
            break;
        }
    }
    free(in);
    free(cs);
    free(iov);
    free(bl.at);
    free(bl.done);
    free(bl.dcrc);
    free(sizes);
    return NULL;
}

/* The first pass over chunk k (cols_read). */
static int cols_plan(const psrc *s, const char *path, const chunked *c, uint32_t k,
                     uint32_t lo, uint32_t hi, const pmem_units *u, uint8_t *hb, size_t hmax)
{
    size_t st, head, same;
    const uint8_t *src = chunk_stored(s, c, k, hb, hmax, &st);
    if (!src)
        return chunk_unread(path, c, k);
    const uint32_t n = chunk_count(c, k), c0 = k * c->cpes;
    const char *why = cols_parse(c, n, src, st < hmax ? st : hmax, st, &head, &same);
    if (why)
        return chunk_corrupt(path, k, c0, n, why);
    const uint32_t a = lo > c0 ? lo : c0, b = hi < c0 + n ? hi : c0 + n;
    const uint8_t *sv = src + head;
    for (uint32_t v = 0; v < col_units(c->bytes) && a < b; v++) {
        const uint32_t w = col_width(c->bytes, v), at = v * MP2_PMEM_COL;
        if (src[v]) {
            if (u->reserve)
                u->reserve(u->ctx, a - lo, b - a, at, w);
        } else {
            u->same(u->ctx, a - lo, b - a, at, sv, w);
            sv += w;
        }
    }
    return 0;
}

static int cols_read(const psrc *s, const char *path, const chunked *c, uint32_t lo,
                     uint32_t hi, const pmem_units *u)
{
    const uint32_t k0 = lo / c->cpes, k1 = (hi - 1) / c->cpes + 1;
    /* a chunk's head: its kinds, sizes and the units stored once, at most */
    const uint32_t units = col_units(c->bytes);
    const size_t hmax = col_sizes_max(units) + c->bytes;
    uint8_t *hb = s->mem ? NULL : mp2_malloc(hmax > c->max_stored ? hmax : c->max_stored);
    uint8_t *cs = NULL;
    int rc = 0;
    for (uint32_t k = k0; rc == 0 && k < k1; k++) {
        if (chunk_inside(c, k, lo, hi)) {
            rc = cols_plan(s, path, c, k, lo, hi, u, hb, hmax);
            continue;
        }
        size_t st;
        const uint8_t *src = chunk_stored(s, c, k, hb, 0, &st);
        cs = cs ? cs : mp2_malloc(col_scratch(c));
        rc = src ? cols_chunk(path, c, k, src, st, lo, hi, u, cs, NULL)
                 : chunk_unread(path, c, k);
    }
    free(hb);
    free(cs);
    if (rc != 0)
        return rc;
    uint32_t nj = u->threads > 1 ? u->threads : 1;
    nj = nj < MP2_PARTS_MAX ? nj : MP2_PARTS_MAX;
    nj = nj < k1 - k0 ? nj : k1 - k0;
    if (u->ready)
        u->ready(u->ctx, nj);
    col_job jobs[MP2_PARTS_MAX];
    for (uint32_t t = 0; t < nj; t++)
        jobs[t] = (col_job){s, c, u, lo, hi, k0 + (k1 - k0) * t / nj,
                            k0 + (k1 - k0) * (t + 1) / nj, UINT32_MAX, 0, {NULL, 0, 0}};
    mp2_run_parts(col_job_run, jobs, sizeof *jobs, nj);
    for (uint32_t t = 0; t < nj; t++)
        if (jobs[t].bad != UINT32_MAX)
            return jobs[t].unread ? chunk_unread(path, c, jobs[t].bad)
                                  : cols_fail(path, c, jobs[t].bad, &jobs[t].err);
    uLong crc = 0;
    for (uint32_t k = k0; k < k1; k++)
        crc = crc32_combine(crc, rd32(c->index + (size_t)k * MP2_PMEM2_ENTRY + 20),
                            (z_off_t)((size_t)chunk_count(c, k) * c->bytes));
    if (lo == 0 && hi == c->pes && (uint32_t)crc != c->crc_mem)
        return mp2_error("%s: checksum mismatch: the chunks' memory has CRC-32 0x%08x, header "
                         "says 0x%08x", path, (uint32_t)crc, c->crc_mem);
    return 0;
}

/* ---- the chunked writer ---- */

struct pmem_writer {
    mp2_outfile o;
    char *path;
    uint32_t pes, bytes, cpes, nchunks, next, k;
    int regs, codec;
    uint8_t *chunk;  /* the chunk being filled: memory of cpes PEs, then their registers
                        (mp2_zalloc: huge pages where the system has them, so that gathering
                        a column a piece a PE does not miss the TLB for each) */
    size_t raw;      /* its bytes */
    uint8_t *col;    /* columns: one unit of the chunk's PEs, gathered */
    uint8_t *cbuf;   /* compressed */
    size_t ccap;
    uint8_t *index;
    uint64_t at;     /* where the next chunk goes */
    uint32_t crc_mem;
    ZSTD_CCtx *zc;
};

void pmem_writer_abort(pmem_writer *w)
{
    if (!w)
        return;
    if (w->o.fp)
        mp2_out_abort(&w->o);
    if (w->zc)
        ZSTD_freeCCtx(w->zc);
    free(w->path);
    mp2_zfree(w->chunk, w->raw);
    free(w->col);
    free(w->cbuf);
    free(w->index);
    free(w);
}

/* How the chunked writer's zstd compresses: level 1 with the literals stored as they are, not
 * Huffman-coded.  Loading an image is mostly decoding it: on the octree frames' images
 * (0.9 GB of PE memory, 416 MB of it not zero) this decodes in half the time of level 3
 * with coded literals, for a third more bytes on disk, and compresses in half the time too.
 * A zstd that refuses the literal mode (it is of the library's advanced API) keeps its
 * default; any zstd frame decodes the same way. */
static void zstd_chunk_params(ZSTD_CCtx *zc)
{
    ZSTD_CCtx_setParameter(zc, ZSTD_c_compressionLevel, 1);
#ifdef ZSTD_c_literalCompressionMode
    (void)ZSTD_CCtx_setParameter(zc, ZSTD_c_literalCompressionMode, ZSTD_ps_disable);
#endif
}

pmem_writer *pmem_writer_open(const char *path, uint32_t pes, uint32_t bytes, int regs,
                              int compress, uint32_t chunk_pes)
{
    if (pes == 0 || (bytes == 0 && !regs) ||
        (uint64_t)pes * bytes > (UINT64_C(1) << MAX_PMEM2_TOTAL_SHIFT)) {
        mp2_error("%s: impossible size: %u PEs x %u bytes", path, pes, bytes);
        return NULL;
    }
    if (compress != MP2_PMEM_RAW && compress != MP2_PMEM_ZLIB && compress != MP2_PMEM_ZSTD &&
        compress != MP2_PMEM_LZ4 && compress != MP2_PMEM_COLS) {
        mp2_error("%s: unknown compression %d", path, compress);
        return NULL;
    }
    const size_t per = (size_t)bytes + (regs ? MP2_NREGS * 4 : 0);
    if (chunk_pes == 0) {
        chunk_pes = 1;
        while ((size_t)chunk_pes * 2 * per <= CHUNK_TARGET && chunk_pes * 2 <= pes)
            chunk_pes *= 2;
        while (compress == MP2_PMEM_COLS && (size_t)chunk_pes * MP2_PMEM_COL < COL_TARGET &&
               (size_t)chunk_pes * 2 * per <= COL_CHUNK_MAX && chunk_pes * 2 <= pes)
            chunk_pes *= 2;
    }
    if (chunk_pes > pes)
        chunk_pes = pes;
    if ((size_t)chunk_pes * per > MAX_CHUNK) {
        mp2_error("%s: a chunk of %u PEs x %zu bytes exceeds %u bytes", path, chunk_pes, per,
                  (unsigned)MAX_CHUNK);
        return NULL;
    }
    pmem_writer *w = mp2_calloc(1, sizeof *w);
    if (mp2_out_open(&w->o, path) != 0) {
        free(w);
        return NULL;
    }
    w->path = mp2_strdup(path);
    w->pes = pes;
    w->bytes = bytes;
    w->cpes = chunk_pes;
    w->nchunks = (pes - 1) / chunk_pes + 1;
    w->regs = regs != 0;
    w->codec = compress;
    const size_t raw = (size_t)chunk_pes * per;
    w->raw = raw;
    w->chunk = mp2_zalloc(raw);
    w->ccap = compress == MP2_PMEM_ZSTD   ? ZSTD_compressBound(raw)
              : compress == MP2_PMEM_ZLIB ? (size_t)compressBound((uLong)raw)
              : compress == MP2_PMEM_LZ4  ? (size_t)LZ4_compressBound((int)raw)
                                          : 0;
    if (compress == MP2_PMEM_COLS) {
        /* the table, every unit's bytes once, every unit a column at worst, the registers */
        const uint32_t units = col_units(bytes);
        w->ccap = col_sizes_max(units) + bytes +
                  (size_t)units * (size_t)LZ4_compressBound((int)(chunk_pes * MP2_PMEM_COL)) +
                  (regs ? (size_t)LZ4_compressBound((int)(chunk_pes * MP2_NREGS * 4)) : 0);
        w->col = mp2_malloc((size_t)chunk_pes * MP2_PMEM_COL);
    }
    w->cbuf = w->ccap ? mp2_malloc(w->ccap) : NULL;
    w->index = mp2_calloc((size_t)w->nchunks * MP2_PMEM2_ENTRY + MP2_NREGS * 4 + 4, 1);
    w->at = MP2_PMEM2_HEADER;
    w->crc_mem = 0;
    if (compress == MP2_PMEM_ZSTD) {
        w->zc = ZSTD_createCCtx();
        zstd_chunk_params(w->zc);
    }
    uint8_t hdr[MP2_PMEM2_HEADER];
    memset(hdr, 0, sizeof hdr);
    if (fwrite(hdr, 1, sizeof hdr, w->o.fp) != sizeof hdr) {
        mp2_error("%s: write failed", path);
        pmem_writer_abort(w);
        return NULL;
    }
    return w;
}

uint32_t pmem_writer_chunk_pes(const pmem_writer *w)
{
    return w->cpes;
}

uint32_t pmem_writer_crc(const pmem_writer *w)
{
    return (uint32_t)w->crc_mem;
}

/* One LZ4 block of n bytes at src to w->cbuf + *at; -1 if it does not fit. */
static int lz4_put(pmem_writer *w, const uint8_t *src, size_t n, size_t *at, uint32_t *size)
{
    const int r = LZ4_compress_fast((const char *)src, (char *)w->cbuf + *at, (int)n,
                                    (int)(w->ccap - *at), LZ4_ACCEL);
    if (r <= 0)
        return mp2_error("%s: LZ4 compression failed", w->path);
    *size = (uint32_t)r;
    *at += (size_t)r;
    return 0;
}

/* The chunk of n PEs (memory PE-major in w->chunk, registers after it) in columns, into
 * w->cbuf: *st bytes, *crc the chunk's CRC (the layout in mp2/trace.h). */
static int cols_flush(pmem_writer *w, uint32_t n, size_t *st, uint32_t *crc)
{
    const uint32_t units = col_units(w->bytes);
    const size_t tab = col_table(units);
    uint8_t *o = w->cbuf;
    size_t ncols = 0, same = 0;
    memset(o, 0, tab);
    for (uint32_t v = 0; v < units; v++) {
        const uint32_t wd = col_width(w->bytes, v);
        const uint8_t *p0 = w->chunk + (size_t)v * MP2_PMEM_COL;
        for (uint32_t i = 1; i < n && !o[v]; i++)
            o[v] = memcmp(p0 + (size_t)i * w->bytes, p0, wd) != 0;
        ncols += o[v];
        same += o[v] ? 0 : wd;
    }
    size_t sizes = tab, sv = tab + 4 * (ncols + (size_t)w->regs), at = sv + same;
    /* the CRC of the units' bytes; the kinds' (which a column's compression may change) is
     * put before it at the end */
    uint32_t dcrc = 0;
    size_t dlen = 0;
    for (uint32_t v = 0; v < units; v++) {
        const uint32_t wd = col_width(w->bytes, v);
        const uint8_t *p0 = w->chunk + (size_t)v * MP2_PMEM_COL;
        if (!o[v]) {
            memcpy(o + sv, p0, wd);
            dcrc = mp2_crc32_more(dcrc, p0, wd);
            dlen += wd;
            sv += wd;
            continue;
        }
        const size_t len = (size_t)n * wd;
        for (uint32_t i = 0; i < n; i++)
            memcpy(w->col + (size_t)i * wd, p0 + (size_t)i * w->bytes, wd);
        dcrc = mp2_crc32_more(dcrc, w->col, len);
        dlen += len;
        uint32_t size = 0;
        if (lz4_put(w, w->col, len, &at, &size) != 0)
            return -1;
        if (size > len / COL_LZ4_PART) {
            /* stored as it is, read straight into place */
            at -= size;
            memcpy(o + at, w->col, len);
            at += len;
            size = (uint32_t)len;
            o[v] = COL_RAW;
        }
        wr32(o + sizes, size);
        sizes += 4;
    }
    if (w->regs) {
        const uint8_t *r = w->chunk + (size_t)n * w->bytes;
        dcrc = mp2_crc32_more(dcrc, r, (size_t)n * MP2_NREGS * 4);
        dlen += (size_t)n * MP2_NREGS * 4;
        uint32_t size = 0;
        if (lz4_put(w, r, (size_t)n * MP2_NREGS * 4, &at, &size) != 0)
            return -1;
        wr32(o + sizes, size);
    }
    *crc = (uint32_t)crc32_combine(mp2_crc32_more(0, o, units), dcrc, (z_off_t)dlen);
    *st = at;
    return 0;
}

/* Compress and write the chunk holding PEs [k cpes, next). */
static int writer_flush(pmem_writer *w)
{
    const uint32_t n = w->next - w->k * w->cpes;
    const size_t mem = (size_t)n * w->bytes;
    const size_t raw = chunk_raw_bytes(n, w->bytes, w->regs ? MP2_PMEM_F_REGS : 0);
    if (w->regs && n < w->cpes) /* a short last chunk: its registers follow its memory */
        memmove(w->chunk + mem, w->chunk + (size_t)w->cpes * w->bytes,
                (size_t)n * MP2_NREGS * 4);
    const uint8_t *out = w->chunk;
    size_t st = raw;
    uint32_t crc = 0, crc_mem = 0;
    if (w->codec == MP2_PMEM_COLS) {
        if (cols_flush(w, n, &st, &crc) != 0)
            return -1;
        out = w->cbuf;
        crc_mem = mp2_crc32_more(0, w->chunk, mem);
    } else if (w->codec == MP2_PMEM_ZLIB) {
        uLongf len = (uLongf)w->ccap;
        if (compress2(w->cbuf, &len, w->chunk, (uLong)raw, 6) != Z_OK)
            return mp2_error("%s: zlib compression failed", w->path);
        out = w->cbuf;
        st = len;
    } else if (w->codec == MP2_PMEM_ZSTD) {
        size_t r = ZSTD_compress2(w->zc, w->cbuf, w->ccap, w->chunk, raw);
        if (ZSTD_isError(r))
            return mp2_error("%s: zstd compression failed (%s)", w->path, ZSTD_getErrorName(r));
        out = w->cbuf;
        st = r;
    } else if (w->codec == MP2_PMEM_LZ4) {
        size_t at = 0;
        uint32_t size = 0;
        if (lz4_put(w, w->chunk, raw, &at, &size) != 0)
            return -1;
        out = w->cbuf;
        st = size;
    }
    if (w->codec != MP2_PMEM_COLS)
        crc = mp2_crc32_more(0, w->chunk, raw);
    /* in pieces of WRITE_PIECE: this system took six times as long over a 24 MB write as
     * over the same bytes in 1.5 MB ones */
    for (size_t at = 0; at < st; at += WRITE_PIECE) {
        const size_t k = st - at < WRITE_PIECE ? st - at : WRITE_PIECE;
        if (fwrite(out + at, 1, k, w->o.fp) != k)
            return mp2_error("%s: write failed", w->path);
    }
    uint8_t *e = w->index + (size_t)w->k * MP2_PMEM2_ENTRY;
    wr64(e, w->at);
    wr64(e + 8, st);
    wr32(e + 16, crc);
    wr32(e + 20, crc_mem);
    w->at += st;
    w->k++;
    return 0;
}

int pmem_writer_put(pmem_writer *w, uint32_t pe_lo, uint32_t pe_hi, const uint8_t *base,
                    size_t stride, const uint8_t *resident, const uint32_t *reg, size_t rp,
                    size_t rr)
{
    if (pe_lo != w->next || pe_hi < pe_lo || pe_hi > w->pes)
        return mp2_error("%s: PEs %u..%u put out of order (next is PE %u of %u)", w->path,
                         pe_lo, pe_hi, w->next, w->pes);
    static const uint8_t zeros[4096];
    const uintptr_t page0 = (uintptr_t)base / 4096;
    for (uint32_t i = 0; i < pe_hi - pe_lo; i++) {
        const uint32_t slot = w->next - w->k * w->cpes;
        uint8_t *m = w->chunk + (size_t)slot * w->bytes;
        const uint8_t *src = base + (size_t)i * stride;
        if (!resident) {
            memcpy(m, src, w->bytes);
        } else {
            /* pages never backed read as zeros: copy zeros for them instead of reading them
             * (reading would back them) */
            for (size_t at = 0; at < w->bytes;) {
                const uintptr_t a = (uintptr_t)(src + at), pg = a / 4096;
                size_t k = (pg + 1) * 4096 - a;
                if (k > w->bytes - at)
                    k = w->bytes - at;
                memcpy(m + at, (resident[pg - page0] & 1) ? src + at : zeros, k);
                at += k;
            }
        }
        w->crc_mem = mp2_crc32_more(w->crc_mem, m, w->bytes);
        if (w->regs) {
            uint8_t *r8 = w->chunk + (size_t)w->cpes * w->bytes + (size_t)slot * MP2_NREGS * 4;
            for (uint32_t r = 0; r < MP2_NREGS; r++)
                wr32(r8 + 4 * r, reg ? reg[(size_t)i * rp + (size_t)r * rr] : 0);
        }
        w->next++;
        if (w->next - w->k * w->cpes == w->cpes && writer_flush(w) != 0)
            return -1;
    }
    return 0;
}

int pmem_writer_close(pmem_writer *w, const uint32_t *acu)
{
    if (w->next != w->pes) {
        mp2_error("%s: closed after %u of %u PEs", w->path, w->next, w->pes);
        pmem_writer_abort(w);
        return -1;
    }
    if (w->k < w->nchunks && writer_flush(w) != 0) { /* the short last chunk */
        pmem_writer_abort(w);
        return -1;
    }
    size_t ilen = (size_t)w->nchunks * MP2_PMEM2_ENTRY;
    if (w->regs) {
        for (uint32_t r = 0; r < MP2_NREGS; r++)
            wr32(w->index + ilen + 4 * r, acu ? acu[r] : 0);
        ilen += MP2_NREGS * 4;
    }
    wr32(w->index + ilen, mp2_crc32(w->index, ilen));
    uint8_t hdr[MP2_PMEM2_HEADER];
    memset(hdr, 0, sizeof hdr);
    memcpy(hdr, pmem_magic, sizeof pmem_magic);
    wr32(hdr + 8, MP2_PMEM_VERSION_CHUNKED);
    wr32(hdr + 12, w->pes);
    wr32(hdr + 16, w->bytes);
    wr32(hdr + 20, (w->codec == MP2_PMEM_ZLIB ? MP2_PMEM_F_ZLIB : 0u) |
                       (w->codec == MP2_PMEM_ZSTD ? MP2_PMEM_F_ZSTD : 0u) |
                       (w->codec == MP2_PMEM_LZ4 ? MP2_PMEM_F_LZ4 : 0u) |
                       (w->codec == MP2_PMEM_COLS ? MP2_PMEM_F_LZ4 | MP2_PMEM_F_COLS : 0u) |
                       (w->regs ? MP2_PMEM_F_REGS : 0u));
    wr32(hdr + 24, w->cpes);
    wr32(hdr + 28, w->nchunks);
    wr32(hdr + 32, (uint32_t)w->crc_mem);
    wr64(hdr + 40, w->at);
    wr32(hdr + 52, mp2_crc32(hdr, 52));
    if (fwrite(w->index, 1, ilen + 4, w->o.fp) != ilen + 4 ||
        fseeko(w->o.fp, 0, SEEK_SET) != 0 || fwrite(hdr, 1, sizeof hdr, w->o.fp) != sizeof hdr) {
        mp2_error("%s: write failed", w->path);
        pmem_writer_abort(w);
        return -1;
    }
    int rc = mp2_out_commit(&w->o);
    w->o.fp = NULL;
    pmem_writer_abort(w);
    return rc;
}

/* pmem_parse collects the payload into one buffer. */
typedef struct collect {
    uint8_t *buf;
    size_t cap;
} collect;

static void collect_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    collect *c = ctx;
    if (off + n > c->cap) {
        size_t cap = c->cap ? c->cap : 1 << 16;
        while (cap < off + n)
            cap *= 2;
        c->buf = mp2_realloc(c->buf, cap);
        c->cap = cap;
    }
    memcpy(c->buf + off, data, n);
}

/* pmem_parse of a chunked image: each chunk's memory and registers to their place. */
static void whole_fn(void *ctx, uint32_t lo, uint32_t n, const uint8_t *mem, const uint8_t *regs)
{
    mp2_pmem_image *img = ctx;
    memcpy(img->data + (size_t)lo * img->bytes, mem, (size_t)n * img->bytes);
    if (regs)
        for (size_t i = 0; i < (size_t)n * MP2_NREGS; i++)
            img->regs[(size_t)lo * MP2_NREGS + i] = rd32(regs + 4 * i);
}

/* The version field of a file held in memory (0 if it is too short to have one). */
static uint32_t file_version(const uint8_t *file, size_t n)
{
    return n >= 12 && memcmp(file, pmem_magic, sizeof pmem_magic) == 0 ? rd32(file + 8) : 0;
}

int pmem_parse(const uint8_t *file, size_t n, const char *path, mp2_pmem_image *img)
{
    collect c = {NULL, 0};
    pmem_head h;
    memset(img, 0, sizeof *img);
    if (file_version(file, n) == MP2_PMEM_VERSION_CHUNKED) {
        psrc src = {file, NULL, n};
        chunked ck;
        if (chunked_open(&src, path, &ck) != 0)
            return -1;
        img->pes = ck.pes;
        img->bytes = ck.bytes;
        img->data = mp2_malloc((size_t)ck.pes * ck.bytes);
        if (ck.flags & MP2_PMEM_F_REGS) {
            img->regs = mp2_malloc((size_t)ck.pes * MP2_NREGS * 4);
            img->acu_regs = mp2_malloc(MP2_NREGS * 4);
            memcpy(img->acu_regs, ck.acu, sizeof ck.acu);
        }
        int rc = chunked_read(&src, path, &ck, 0, ck.pes, whole_fn, img);
        free(ck.index);
        if (rc != 0)
            pmem_free(img);
        return rc;
    }
    if (pmem_stream(file, n, path, collect_sink, NULL, &c, &h) != 0) {
        free(c.buf);
        return -1;
    }
    img->pes = h.pes;
    img->bytes = h.bytes;
    img->data = c.buf;
    if (h.flags & MP2_PMEM_F_REGS) {
        size_t rn = (size_t)h.pes * MP2_NREGS;
        img->regs = mp2_malloc(rn * 4);
        img->acu_regs = mp2_malloc(MP2_NREGS * 4);
        for (size_t i = 0; i < rn; i++)
            img->regs[i] = rd32(c.buf + h.mem + 4 * i);
        for (size_t i = 0; i < MP2_NREGS; i++)
            img->acu_regs[i] = rd32(c.buf + h.mem + 4 * (rn + i));
        img->data = mp2_realloc(c.buf, h.mem);
    }
    return 0;
}

int pmem_read(const char *path, mp2_pmem_image *img)
{
    uint8_t *file;
    size_t n;
    memset(img, 0, sizeof *img);
    if (mp2_read_file(path, &file, &n) != 0)
        return -1;
    int rc = pmem_parse(file, n, path, img);
    free(file);
    return rc;
}

/* The payload on its way out: compressed (or not) as it comes, its CRC folded in. */
typedef struct pmem_out {
    FILE *fp;
    int mode;
    z_stream z;
    ZSTD_CCtx *zc;
    uint8_t *obuf;
    size_t ocap;
    uint32_t crc;
    uint64_t stored;
    int err;
} pmem_out;

static void out_bytes(pmem_out *w, const uint8_t *d, size_t n)
{
    if (n && fwrite(d, 1, n, w->fp) != n)
        w->err = 1;
    w->stored += n;
}

/* Feed n bytes (last: the payload ends with them). */
static void out_feed(pmem_out *w, const uint8_t *d, size_t n, int last)
{
    w->crc = mp2_crc32_more(w->crc, d, n);
    if (w->mode == MP2_PMEM_RAW) {
        out_bytes(w, d, n);
    } else if (w->mode == MP2_PMEM_ZLIB) {
        size_t at = 0;
        for (;;) {
            uInt take = n - at < (1u << 30) ? (uInt)(n - at) : 1u << 30;
            w->z.next_in = (Bytef *)(uintptr_t)(d + at);
            w->z.avail_in = take;
            at += take;
            const int flush = last && at == n ? Z_FINISH : Z_NO_FLUSH;
            int zr;
            do {
                w->z.next_out = w->obuf;
                w->z.avail_out = (uInt)w->ocap;
                zr = deflate(&w->z, flush);
                out_bytes(w, w->obuf, w->ocap - w->z.avail_out);
            } while (zr == Z_OK && (w->z.avail_out == 0 || (flush == Z_FINISH)));
            if (zr != Z_OK && zr != Z_STREAM_END && zr != Z_BUF_ERROR)
                w->err = 1;
            if (at == n)
                break;
        }
    } else {
        ZSTD_inBuffer zin = {d, n, 0};
        const ZSTD_EndDirective end = last ? ZSTD_e_end : ZSTD_e_continue;
        for (;;) {
            ZSTD_outBuffer zout = {w->obuf, w->ocap, 0};
            size_t left = ZSTD_compressStream2(w->zc, &zout, &zin, end);
            if (ZSTD_isError(left)) {
                w->err = 1;
                break;
            }
            out_bytes(w, w->obuf, zout.pos);
            if (last ? left == 0 : zin.pos == zin.size)
                break;
        }
    }
}

/* The one writer: PE p's memory at base + p * stride, register r of PE p at reg[p * rp +
 * r * rr] (reg NULL: no registers), then the ACU registers (acu NULL: zeros). */
static int pmem_write_gen(const char *path, uint32_t pes, uint32_t bytes, const uint8_t *base,
                          size_t stride, const uint8_t *resident, const uint32_t *reg,
                          size_t rp, size_t rr, const uint32_t *acu, int compress)
{
    if (!(compress & MP2_PMEM_SINGLE)) {
        pmem_writer *w = pmem_writer_open(path, pes, bytes, reg != NULL, compress, 0);
        if (!w)
            return -1;
        if (pmem_writer_put(w, 0, pes, base, stride, resident, reg, rp, rr) != 0) {
            pmem_writer_abort(w);
            return -1;
        }
        return pmem_writer_close(w, acu);
    }
    compress &= ~MP2_PMEM_SINGLE;
    if (compress != MP2_PMEM_RAW && compress != MP2_PMEM_ZLIB && compress != MP2_PMEM_ZSTD)
        return mp2_error("%s: the single-stream form is stored, zlib or zstd", path);
    size_t mem = (size_t)pes * bytes;
    size_t total = mem + (reg ? regs_bytes(pes) : 0);
    uint8_t hdr[MP2_PMEM_HEADER];
    memset(hdr, 0, sizeof hdr);
    mp2_outfile o;
    if (mp2_out_open(&o, path) != 0)
        return -1;
    pmem_out w;
    memset(&w, 0, sizeof w);
    w.fp = o.fp;
    w.mode = compress;
    w.crc = 0;
    w.ocap = 1 << 18;
    w.obuf = mp2_malloc(w.ocap);
    if (compress == MP2_PMEM_ZLIB) {
        if (deflateInit(&w.z, 6) != Z_OK)
            w.err = 1;
    } else if (compress == MP2_PMEM_ZSTD) {
        w.zc = ZSTD_createCCtx();
        ZSTD_CCtx_setParameter(w.zc, ZSTD_c_compressionLevel, 3);
        ZSTD_CCtx_setParameter(w.zc, ZSTD_c_checksumFlag, 0);
        ZSTD_CCtx_setPledgedSrcSize(w.zc, total);
    }
    if (fwrite(hdr, 1, sizeof hdr, o.fp) != sizeof hdr)
        w.err = 1;
    if (!resident) {
        for (uint32_t p = 0; p < pes && !w.err; p++)
            out_feed(&w, base + (size_t)p * stride, bytes, !reg && p + 1 == pes);
    } else {
        /* pages never backed read as zeros: feed zeros for them instead of reading them
         * (reading would back them) */
        static const uint8_t zeros[4096];
        for (uint32_t p = 0; p < pes && !w.err; p++) {
            const size_t start = (size_t)p * stride, end = start + bytes;
            for (size_t at = start; at < end && !w.err;) {
                const size_t pg = at / 4096, stop = (pg + 1) * 4096 < end ? (pg + 1) * 4096 : end;
                const int last = !reg && p + 1 == pes && stop == end;
                out_feed(&w, (resident[pg] & 1) ? base + at : zeros, stop - at, last);
                at = stop;
            }
        }
    }
    if (reg && !w.err) {
        /* the registers, PE-major, then the ACU registers, a block of PEs at a time */
        enum { BLK = 256 };
        uint8_t *rb = mp2_malloc((size_t)BLK * MP2_NREGS * 4);
        for (uint32_t p0 = 0; p0 < pes && !w.err; p0 += BLK) {
            uint32_t n = pes - p0 < BLK ? pes - p0 : BLK;
            for (uint32_t i = 0; i < n; i++)
                for (uint32_t r = 0; r < MP2_NREGS; r++)
                    wr32(rb + 4 * ((size_t)i * MP2_NREGS + r), reg[(size_t)(p0 + i) * rp + r * rr]);
            out_feed(&w, rb, (size_t)n * MP2_NREGS * 4, 0);
        }
        for (uint32_t r = 0; r < MP2_NREGS; r++)
            wr32(rb + 4 * r, acu ? acu[r] : 0);
        if (!w.err)
            out_feed(&w, rb, MP2_NREGS * 4, 1);
        free(rb);
    }
    if (compress == MP2_PMEM_ZLIB)
        deflateEnd(&w.z);
    if (w.zc)
        ZSTD_freeCCtx(w.zc);
    free(w.obuf);
    (void)total;
    memcpy(hdr, pmem_magic, sizeof pmem_magic);
    wr32(hdr + 8, MP2_PMEM_VERSION);
    wr32(hdr + 12, pes);
    wr32(hdr + 16, bytes);
    wr32(hdr + 20, (compress == MP2_PMEM_ZLIB ? MP2_PMEM_F_ZLIB : 0u) |
                       (compress == MP2_PMEM_ZSTD ? MP2_PMEM_F_ZSTD : 0u) |
                       (reg ? MP2_PMEM_F_REGS : 0u));
    wr32(hdr + 24, (uint32_t)w.stored);
    wr32(hdr + 28, (uint32_t)(w.stored >> 32));
    wr32(hdr + 32, (uint32_t)w.crc);
    wr32(hdr + 36, mp2_crc32(hdr, 36));
    if (w.err || fseek(o.fp, 0, SEEK_SET) != 0 || fwrite(hdr, 1, sizeof hdr, o.fp) != sizeof hdr) {
        mp2_out_abort(&o);
        return mp2_error("%s: write failed", path);
    }
    return mp2_out_commit(&o);
}

int pmem_write_from(const char *path, uint32_t pes, uint32_t bytes, const uint8_t *base,
                    size_t stride, const uint8_t *resident, const uint32_t *reg,
                    const uint32_t *acu, int compress)
{
    return pmem_write_gen(path, pes, bytes, base, stride, resident, reg, 1, pes, acu, compress);
}

int pmem_write(const char *path, const mp2_pmem_image *img, int compress)
{
    return pmem_write_gen(path, img->pes, img->bytes, img->data, img->bytes, NULL, img->regs,
                          MP2_NREGS, 1, img->acu_regs, compress);
}

/* trace_stream_pmem forwards the memory part of the payload to the caller's sink. */
typedef struct forward {
    pmem_sink sink;
    void *ctx;
    size_t mem;
} forward;

static void forward_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    const forward *f = ctx;
    if (off < f->mem)
        f->sink(f->ctx, off, data, n < f->mem - off ? n : f->mem - off);
}

/* Messages about the image (it cannot be opened, is truncated, corrupt...) start with the
 * trace's file:line of the .pmem directive that names it. */
static void directive_context(const mp2_program *p)
{
    char ctx[600];
    snprintf(ctx, sizeof ctx, "%s:%u: ", p->path, p->pmem.line);
    mp2_error_context(ctx);
}

static void drop_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    (void)ctx, (void)off, (void)data, (void)n;
}

/* trace_place_pmem: place gets the memory part's offsets up to the directive's size. */
typedef struct bounded {
    pmem_place place;
    void *ctx;
    size_t mem;
} bounded;

static uint8_t *bounded_place(void *ctx, size_t off, size_t *room)
{
    const bounded *b = ctx;
    if (off >= b->mem)
        return NULL;
    uint8_t *d = b->place(b->ctx, off, room);
    if (*room > b->mem - off)
        *room = b->mem - off;
    return d;
}

/* A read of PEs [lo, hi): the memory part's bytes [lo, hi) (of the PE-major image) go to
 * place at offsets from lo, or to sink at their own offsets. */
typedef struct ranged {
    pmem_sink sink;
    pmem_place place;
    void *ctx;
    size_t lo, hi;
    uint32_t bytes;
} ranged;

static void put_range(const ranged *r, size_t off, const uint8_t *data, size_t n)
{
    size_t a = off > r->lo ? off : r->lo, b = off + n < r->hi ? off + n : r->hi;
    if (a >= b)
        return;
    if (r->sink) {
        r->sink(r->ctx, a - r->lo, data + (a - off), b - a);
        return;
    }
    while (r->place && a < b) {
        size_t room = 0;
        uint8_t *d = r->place(r->ctx, a - r->lo, &room);
        if (!d || !room)
            return;
        size_t k = room < b - a ? room : b - a;
        memcpy(d, data + (a - off), k);
        a += k;
    }
}

static void ranged_sink(void *ctx, size_t off, const uint8_t *data, size_t n)
{
    put_range(ctx, off, data, n);
}

static void ranged_chunk(void *ctx, uint32_t lo, uint32_t n, const uint8_t *mem,
                         const uint8_t *regs)
{
    const ranged *r = ctx;
    (void)regs;
    put_range(r, (size_t)lo * r->bytes, mem, (size_t)n * r->bytes);
}

/* The directive's PE count, size and CRC against what the image says. */
static int check_directive(const mp2_program *p, const char *path, uint32_t pes, uint32_t bytes,
                           uint32_t crc)
{
    if (pes != p->pmem.pes)
        return mp2_error("%s:%u: .pmem says %u PEs but %s holds %u", p->path, p->pmem.line,
                         p->pmem.pes, path, pes);
    if (bytes != p->pmem.bytes)
        return mp2_error("%s:%u: .pmem says %u bytes per PE but %s holds %u", p->path,
                         p->pmem.line, p->pmem.bytes, path, bytes);
    if (crc != p->pmem.crc32)
        return mp2_error("%s:%u: checksum mismatch: %s has CRC-32 0x%08x, .pmem says 0x%08x",
                         p->path, p->pmem.line, path, crc, p->pmem.crc32);
    return 0;
}

/* The open file fp (path in messages) as a source of its whole size. */
static int src_of_file(FILE *fp, const char *path, psrc *src)
{
    *src = (psrc){NULL, fp, 0};
    off_t end = -1;
    if (fseeko(fp, 0, SEEK_END) != 0 || (end = ftello(fp)) < 0)
        return mp2_error("%s: cannot seek", path);
    src->size = (uint64_t)end;
    return 0;
}

int pmem_column_kinds(const char *path, uint64_t count[3], uint64_t bytes[3])
{
    for (int i = 0; i < 3; i++)
        count[i] = bytes[i] = 0;
    FILE *fp = fopen(path, "rb");
    if (!fp)
        return mp2_error("%s: cannot open", path);
    uint8_t head[12];
    psrc src;
    if (fread(head, 1, sizeof head, fp) != sizeof head ||
        file_version(head, sizeof head) != MP2_PMEM_VERSION_CHUNKED) {
        fclose(fp);
        return 0; /* not chunked: no columns */
    }
    chunked ck;
    if (src_of_file(fp, path, &src) != 0 || chunked_open(&src, path, &ck) != 0) {
        fclose(fp);
        return -1;
    }
    int rc = 0;
    if (ck.flags & MP2_PMEM_F_COLS) {
        const uint32_t units = col_units(ck.bytes);
        const size_t tab = col_table(units);
        uint8_t *hb = mp2_malloc(col_sizes_max(units));
        for (uint32_t k = 0; rc == 0 && k < ck.nchunks; k++) {
            size_t st, hd, same;
            const char *why;
            if (col_table_read(&src, &ck, k, hb, &st, &hd, &same, &why) != 0) {
                rc = chunk_unread(path, &ck, k);
            } else if (why) {
                rc = chunk_corrupt(path, k, k * ck.cpes, chunk_count(&ck, k), why);
            } else {
                for (uint32_t v = 0, i = 0; v < units; v++) {
                    count[hb[v]]++;
                    bytes[hb[v]] += hb[v] == COL_SAME ? col_width(ck.bytes, v)
                                                      : rd32(hb + tab + 4 * i++);
                }
            }
        }
        free(hb);
    }
    free(ck.index);
    fclose(fp);
    return rc;
}

/* A chunked image: its header against the directive first, then only the chunks covering
 * [lo, hi), read from the file; an image in columns unit by unit to units if given. */
static int read_chunked(const mp2_program *p, const char *path, FILE *fp, uint32_t lo,
                        uint32_t hi, ranged *r, const pmem_units *units)
{
    psrc src;
    if (src_of_file(fp, path, &src) != 0)
        return -1;
    chunked ck;
    directive_context(p);
    int rc = chunked_open(&src, path, &ck);
    mp2_error_context(NULL);
    if (rc != 0)
        return -1;
    rc = check_directive(p, path, ck.pes, ck.bytes, ck.crc_mem);
    if (rc == 0) {
        directive_context(p);
        rc = units && (ck.flags & MP2_PMEM_F_COLS)
                 ? cols_read(&src, path, &ck, lo, hi, units)
                 : chunked_read(&src, path, &ck, lo, hi, ranged_chunk, r);
        mp2_error_context(NULL);
    }
    free(ck.index);
    return rc;
}

static int load_checked(const mp2_program *p, uint32_t lo, uint32_t hi, pmem_sink sink,
                        pmem_place place, void *ctx, const pmem_units *units)
{
    if (!p->pmem.present)
        return mp2_error("%s: no .pmem directive", p->path);
    if (lo >= hi || hi > p->pmem.pes)
        return mp2_error("%s:%u: PE range %u..%u is outside the image's %u PEs", p->path,
                         p->pmem.line, lo, hi, p->pmem.pes);
    char *path = trace_resolve(p, p->pmem.file);
    const size_t bytes = p->pmem.bytes;
    ranged r = {sink, sink ? NULL : place, ctx, lo * bytes, hi * bytes, p->pmem.bytes};
    /* which form: the version field says */
    FILE *fp = fopen(path, "rb");
    uint8_t head[12];
    int chunked_form = fp && fread(head, 1, sizeof head, fp) == sizeof head &&
                       file_version(head, sizeof head) == MP2_PMEM_VERSION_CHUNKED;
    int rc;
    if (chunked_form) {
        rc = read_chunked(p, path, fp, lo, hi, &r, units);
        fclose(fp);
        free(path);
        return rc;
    }
    if (fp)
        fclose(fp);
    /* a single stream: decoded whole (and checked whole); the range's part is kept */
    uint8_t *file = NULL;
    size_t n;
    pmem_head h = {0, 0, 0, 0, 0, 0};
    /* the memory part is the directive's size; a file of another size fails below or in
     * the stream, before the sink sees more than the directive's bytes */
    forward f = {sink, ctx, (size_t)p->pmem.pes * p->pmem.bytes};
    bounded b = {place, ctx, f.mem};
    const int whole = lo == 0 && hi == p->pmem.pes;
    directive_context(p);
    rc = mp2_read_file(path, &file, &n);
    if (rc == 0)
        rc = !whole  ? pmem_stream(file, n, path, ranged_sink, NULL, &r, &h)
             : place ? pmem_stream(file, n, path, drop_sink, bounded_place, &b, &h)
                     : pmem_stream(file, n, path, forward_sink, NULL, &f, &h);
    mp2_error_context(NULL);
    if (rc == 0)
        rc = check_directive(p, path, h.pes, h.bytes, h.crc_mem);
    free(file);
    free(path);
    return rc;
}

int trace_stream_pmem(const mp2_program *p, pmem_sink sink, void *ctx)
{
    return load_checked(p, 0, p->pmem.present ? p->pmem.pes : 1, sink, NULL, ctx, NULL);
}

int trace_place_pmem(const mp2_program *p, pmem_place place, void *ctx)
{
    return load_checked(p, 0, p->pmem.present ? p->pmem.pes : 1, NULL, place, ctx, NULL);
}

int trace_place_pmem_range(const mp2_program *p, uint32_t pe_lo, uint32_t pe_hi,
                           pmem_place place, void *ctx)
{
    return load_checked(p, pe_lo, pe_hi, NULL, place, ctx, NULL);
}

int trace_stream_pmem_range(const mp2_program *p, uint32_t pe_lo, uint32_t pe_hi,
                            pmem_sink sink, void *ctx)
{
    return load_checked(p, pe_lo, pe_hi, sink, NULL, ctx, NULL);
}

int trace_load_pmem_units(const mp2_program *p, uint32_t pe_lo, uint32_t pe_hi,
                          const pmem_units *units)
{
    return load_checked(p, pe_lo, pe_hi, units->sink, NULL, units->ctx, units);
}

char *trace_resolve(const mp2_program *p, const char *file)
{
    const char *slash = strrchr(p->path, '/');
    if (file[0] == '/' || !slash)
        return mp2_strdup(file);
    size_t dn = (size_t)(slash - p->path) + 1;
    char *r = mp2_malloc(dn + strlen(file) + 1);
    memcpy(r, p->path, dn);
    strcpy(r + dn, file);
    return r;
}

int trace_load_pmem(const mp2_program *p, mp2_pmem_image *img)
{
    memset(img, 0, sizeof *img);
    if (!p->pmem.present)
        return mp2_error("%s: no .pmem directive", p->path);
    char *path = trace_resolve(p, p->pmem.file);
    directive_context(p);
    int rc = pmem_read(path, img);
    mp2_error_context(NULL);
    if (rc == 0 && img->pes != p->pmem.pes)
        rc = mp2_error("%s:%u: .pmem says %u PEs but %s holds %u", p->path, p->pmem.line,
                       p->pmem.pes, path, img->pes);
    else if (rc == 0 && img->bytes != p->pmem.bytes)
        rc = mp2_error("%s:%u: .pmem says %u bytes per PE but %s holds %u", p->path,
                       p->pmem.line, p->pmem.bytes, path, img->bytes);
    else if (rc == 0 && pmem_crc(img) != p->pmem.crc32)
        rc = mp2_error("%s:%u: checksum mismatch: %s has CRC-32 0x%08x, .pmem says 0x%08x",
                       p->path, p->pmem.line, path, pmem_crc(img), p->pmem.crc32);
    if (rc != 0)
        pmem_free(img);
    free(path);
    return rc;
}
