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

/* Output files written to "<path>.tmp.<pid>" and renamed into place by mp2_out_commit, so a
 * killed or failed run never leaves a half-written file under the real name. */
typedef struct mp2_outfile {
    FILE *fp;      /* write here */
    char *path;    /* final name */
    char *tmp;     /* temporary name */
} mp2_outfile;
int mp2_out_open(mp2_outfile *o, const char *path);
int mp2_out_commit(mp2_outfile *o);  /* flush, close, rename; on error removes the temp file */
void mp2_out_abort(mp2_outfile *o);  /* close and remove the temporary file */

/* Write a whole file atomically from a buffer. */
int mp2_write_file(const char *path, const void *data, size_t n);
/* Read a whole file; *data is malloc'd (NUL-terminated for convenience). */
int mp2_read_file(const char *path, uint8_t **data, size_t *n);

/* 8-bit grey PNG, rows top to bottom; written atomically, no timestamps (deterministic). */
int mp2_png_write_gray8(const char *path, const uint8_t *pix, uint32_t w, uint32_t h);
/* Read an 8-bit grey PNG written by mp2_png_write_gray8 (or any 8-bit grey PNG). */
int mp2_png_read_gray8(const char *path, uint8_t **pix, uint32_t *w, uint32_t *h);

/* CRC-32 (zlib's polynomial) of a buffer. */
uint32_t mp2_crc32(const void *data, size_t n);

/* Write s as a JSON string literal (quoted, escaped). */
void mp2_json_string(FILE *fp, const char *s);

#endif
