/* util.h — small services every part of mp2sim shares: one-line user errors, output files
 * that appear whole or not at all, grey-scale PNG read/write, checked allocation.
 * Fallible functions return 0 on success and -1 on failure, having printed one line. */
#ifndef MP2_UTIL_H
#define MP2_UTIL_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* Exit codes shared by every binary (DESIGN.md §8). */
enum { MP2_EXIT_OK = 0, MP2_EXIT_INTERNAL = 1, MP2_EXIT_INPUT = 2, MP2_EXIT_FAULT = 3 };

/* The program name used as the prefix of every message ("mp2sim: ..."). */
void mp2_set_progname(const char *argv0);
const char *mp2_progname(void);

/* Print "prog: <message>\n" to stderr.  Returns -1 so callers can `return mp2_error(...)`. */
int mp2_error(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
int mp2_verror(const char *fmt, va_list ap);

/* While set, every message starts with ctx (e.g. "trace.trace:3: "): for errors found in a
 * file another file names, so the message carries where it was named.  NULL clears. */
void mp2_error_context(const char *ctx);

/* When set (tests do this), messages are copied into this buffer instead of stderr. */
void mp2_capture_errors(char *buf, size_t size);

/* Internal invariant: prints expression, file and line, exits with MP2_EXIT_INTERNAL. */
#define MP2_ASSERT(e) ((e) ? (void)0 : mp2_assert_fail(#e, __FILE__, __LINE__))
_Noreturn void mp2_assert_fail(const char *expr, const char *file, int line);

/* Allocation that never returns NULL: out of memory is an internal error (exit 1). */
void *mp2_malloc(size_t n);
void *mp2_calloc(size_t n, size_t size);
void *mp2_realloc(void *p, size_t n);
char *mp2_strdup(const char *s);

/* n zeroed bytes for large, long-lived arrays (PE memory, register columns): fresh anonymous
 * pages that the host may back with huge pages, so that first touching them costs one fault
 * per huge page instead of one per small page.  Pages never written stay unbacked.  Freed
 * with mp2_zfree(p, n), the same n. */
void *mp2_zalloc(size_t n);
/* Only the first `used` bytes of the n-byte block p from mp2_zalloc will be touched: when
 * they fit in less than a huge page, the block is kept in small pages (a huge page would back
 * more memory than is used).  Call it before the block is touched. */
void mp2_zsmall(void *p, size_t n, size_t used);
/* Back bytes [p, p + n) of a block from mp2_zalloc now, split between up to `threads` host
 * threads by whole huge pages (advice: where the host cannot, they are backed when first
 * written, as before). */
void mp2_zpopulate(void *p, size_t n, unsigned threads);

/* fn(part) for the n parts of an array, `stride` bytes apart from `parts`: part 0 on this
 * thread, the others each on a host thread of its own, or here when none could be started;
 * returns when every part is done.  n <= MP2_PARTS_MAX. */
enum { MP2_PARTS_MAX = 16 };
void mp2_run_parts(void *(*fn)(void *), void *parts, size_t stride, unsigned n);
void mp2_zfree(void *p, size_t n);

/* Many zeroed arrays of one structure made once and freed whole, each of them used all
 * over (the router's and the networks' scratch, the PE array's masks), carved from one block
 * of small pages that is backed in one call when it is made, so that first touching them
 * costs no fault per page (8 us each on a host whose page tables its hypervisor keeps).  Lay
 * the arrays out twice: with a fresh mp2_zblock (base NULL) mp2_zblock_take only counts and
 * returns NULL; mp2_zblock_alloc then maps what was counted (whole 4 KB pages) and rewinds,
 * and the same takes again hand out the arrays, each on a 64-byte boundary. */
typedef struct mp2_zblock {
    uint8_t *base;
    size_t size, used;
} mp2_zblock;
void *mp2_zblock_take(mp2_zblock *z, size_t n, size_t size);
void mp2_zblock_alloc(mp2_zblock *z);
void mp2_zblock_free(mp2_zblock *z);

/* Output files written to "<path>.tmp.<pid>" and renamed into place by mp2_out_commit, so a
 * killed or failed run never leaves a half-written file under the real name.  SIGINT, SIGTERM
 * and SIGHUP remove the temporary files before the process dies of the signal; after a
 * SIGKILL the next mp2_out_open of the same path removes the "<path>.tmp.<pid>" files of
 * processes that no longer exist. */
typedef struct mp2_outfile {
    FILE *fp;      /* write here */
    char *path;    /* final name */
    char *tmp;     /* temporary name */
} mp2_outfile;
int mp2_out_open(mp2_outfile *o, const char *path);
int mp2_out_commit(mp2_outfile *o);  /* flush, close, rename; on error removes the temp file */
void mp2_out_abort(mp2_outfile *o);  /* close and remove the temporary file */
/* Check before a run that path can be written (its folder exists and is writable, it is not
 * a folder), creating and removing its temporary file.  0, or -1 with a message. */
int mp2_out_check(const char *path);
/* From now on mp2_out_commit only closes a file; mp2_out_finish(1) then renames every one of
 * them into place, mp2_out_finish(0) removes them all: a run's outputs appear together or not
 * at all.  0, or -1 if a rename failed. */
void mp2_out_defer(void);
int mp2_out_finish(int ok);
/* Flush standard output: 0, or -1 with a message if anything written to it was lost. */
int mp2_stdout_check(void);

/* Write a whole file atomically from a buffer. */
int mp2_write_file(const char *path, const void *data, size_t n);
/* Read a whole file; *data is malloc'd (NUL-terminated for convenience). */
int mp2_read_file(const char *path, uint8_t **data, size_t *n);

/* 8-bit grey PNG, rows top to bottom; written atomically, no timestamps (deterministic). */
int mp2_png_write_gray8(const char *path, const uint8_t *pix, uint32_t w, uint32_t h);
/* Read an 8-bit grey PNG written by mp2_png_write_gray8 (or any 8-bit grey PNG). */
int mp2_png_read_gray8(const char *path, uint8_t **pix, uint32_t *w, uint32_t *h);

/* Strict numbers for options and files: an integer is "0", decimal without a leading zero, or
 * 0x hex (a leading '-' for the signed one); nothing else (no spaces, '+', empty value, octal,
 * trailing text) and nothing outside lo..hi (no clamping).  Reals: n comma-separated decimal
 * numbers [-+]digits[.digits][e[-+]digits] (no spaces, hex, inf or nan).  0 or -1, no
 * message. */
int mp2_parse_u64(const char *s, uint64_t lo, uint64_t hi, uint64_t *out);
int mp2_parse_i64(const char *s, int64_t lo, int64_t hi, int64_t *out);
int mp2_parse_reals(const char *s, int n, double *out);

/* CRC-32 (zlib's and gzip's) of a buffer; _more goes on from the CRC of what came before
 * (0 for nothing), as zlib's crc32() does.  Computed by Intel's ISA-L (Debian libisal-dev),
 * several times faster than zlib's, so that checking a PE memory image costs little. */
uint32_t mp2_crc32(const void *data, size_t n);
uint32_t mp2_crc32_more(uint32_t crc, const void *data, size_t n);

/* Write s as a JSON string literal (quoted, escaped). */
void mp2_json_string(FILE *fp, const char *s);

#endif
