/* util.c — one-line user errors, atomic output files, grey PNG I/O, checked allocation.
 * Everything that writes a user-visible file goes through mp2_outfile so that a failed or
 * killed run leaves either the complete old file or nothing. */
#include "mp2/util.h"

#include <errno.h>
#include <png.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zlib.h>

static const char *progname = "mp2";
static char *capture_buf;
static size_t capture_size;

void mp2_set_progname(const char *argv0)
{
    const char *slash = strrchr(argv0, '/');
    progname = slash ? slash + 1 : argv0;
}

const char *mp2_progname(void) { return progname; }

void mp2_capture_errors(char *buf, size_t size)
{
    capture_buf = buf;
    capture_size = size;
    if (buf && size)
        buf[0] = '\0';
}

int mp2_verror(const char *fmt, va_list ap)
{
    char msg[1024];
    vsnprintf(msg, sizeof msg, fmt, ap);
    if (capture_buf && capture_size) {
        snprintf(capture_buf, capture_size, "%s: %s", progname, msg);
    } else {
        fprintf(stderr, "%s: %s\n", progname, msg);
    }
    return -1;
}

int mp2_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    mp2_verror(fmt, ap);
    va_end(ap);
    return -1;
}

_Noreturn void mp2_assert_fail(const char *expr, const char *file, int line)
{
    fprintf(stderr, "%s: internal error: assertion '%s' failed at %s:%d\n", progname, expr,
            file, line);
    exit(MP2_EXIT_INTERNAL);
}

static _Noreturn void out_of_memory(size_t n)
{
    fprintf(stderr, "%s: internal error: out of memory allocating %zu bytes\n", progname, n);
    exit(MP2_EXIT_INTERNAL);
}

void *mp2_malloc(size_t n)
{
    void *p = malloc(n ? n : 1);
    if (!p)
        out_of_memory(n);
    return p;
}

void *mp2_calloc(size_t n, size_t size)
{
    void *p = calloc(n ? n : 1, size ? size : 1);
    if (!p)
        out_of_memory(n * size);
    return p;
}

void *mp2_realloc(void *p, size_t n)
{
    void *q = realloc(p, n ? n : 1);
    if (!q)
        out_of_memory(n);
    return q;
}

char *mp2_strdup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = mp2_malloc(n);
    memcpy(d, s, n);
    return d;
}

int mp2_out_open(mp2_outfile *o, const char *path)
{
    size_t n = strlen(path) + 32;
    o->path = mp2_strdup(path);
    o->tmp = mp2_malloc(n);
    snprintf(o->tmp, n, "%s.tmp.%ld", path, (long)getpid());
    o->fp = fopen(o->tmp, "wb");
    if (!o->fp) {
        mp2_error("%s: cannot write: %s", path, strerror(errno));
        free(o->path);
        free(o->tmp);
        o->path = o->tmp = NULL;
        return -1;
    }
    return 0;
}

static void out_free(mp2_outfile *o)
{
    free(o->path);
    free(o->tmp);
    o->path = o->tmp = NULL;
    o->fp = NULL;
}

void mp2_out_abort(mp2_outfile *o)
{
    if (o->fp)
        fclose(o->fp);
    if (o->tmp)
        unlink(o->tmp);
    out_free(o);
}

int mp2_out_commit(mp2_outfile *o)
{
    int bad = ferror(o->fp);
    if (fclose(o->fp) != 0)
        bad = 1;
    o->fp = NULL;
    if (bad) {
        mp2_error("%s: write failed: %s", o->path, strerror(errno));
        goto out_unlink;
    }
    if (rename(o->tmp, o->path) != 0) {
        mp2_error("%s: cannot rename into place: %s", o->path, strerror(errno));
        goto out_unlink;
    }
    out_free(o);
    return 0;
out_unlink:
    unlink(o->tmp);
    out_free(o);
    return -1;
}

int mp2_write_file(const char *path, const void *data, size_t n)
{
    mp2_outfile o;
    if (mp2_out_open(&o, path) != 0)
        return -1;
    if (n && fwrite(data, 1, n, o.fp) != n) {
        mp2_error("%s: write failed: %s", path, strerror(errno));
        mp2_out_abort(&o);
        return -1;
    }
    return mp2_out_commit(&o);
}

int mp2_read_file(const char *path, uint8_t **data, size_t *n)
{
    FILE *fp = fopen(path, "rb");
    uint8_t *buf = NULL;
    size_t len = 0, cap = 0;
    if (!fp)
        return mp2_error("%s: cannot open: %s", path, strerror(errno));
    for (;;) {
        if (cap - len < 65536) {
            cap = cap ? cap * 2 : 65536;
            buf = mp2_realloc(buf, cap + 1);
        }
        size_t got = fread(buf + len, 1, cap - len, fp);
        len += got;
        if (got == 0)
            break;
    }
    if (ferror(fp)) {
        fclose(fp);
        free(buf);
        return mp2_error("%s: read error", path);
    }
    fclose(fp);
    buf[len] = '\0';
    *data = buf;
    *n = len;
    return 0;
}

uint32_t mp2_crc32(const void *data, size_t n)
{
    uLong c = crc32(0L, Z_NULL, 0);
    const Bytef *p = data;
    while (n > 0) {
        uInt chunk = n > 0x40000000u ? 0x40000000u : (uInt)n;
        c = crc32(c, p, chunk);
        p += chunk;
        n -= chunk;
    }
    return (uint32_t)c;
}

int mp2_png_write_gray8(const char *path, const uint8_t *pix, uint32_t w, uint32_t h)
{
    mp2_outfile o;
    png_structp png = NULL;
    png_infop info = NULL;
    if (w == 0 || h == 0)
        return mp2_error("%s: cannot write an empty %ux%u image", path, w, h);
    if (mp2_out_open(&o, path) != 0)
        return -1;
    png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    if (png)
        info = png_create_info_struct(png);
    if (!png || !info)
        goto out_fail;
    if (setjmp(png_jmpbuf(png)))
        goto out_fail;
    png_init_io(png, o.fp);
    png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (uint32_t y = 0; y < h; y++)
        png_write_row(png, (png_const_bytep)(pix + (size_t)y * w));
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    return mp2_out_commit(&o);
out_fail:
    png_destroy_write_struct(&png, &info);
    mp2_out_abort(&o);
    return mp2_error("%s: PNG encoding failed", path);
}

int mp2_png_read_gray8(const char *path, uint8_t **pix, uint32_t *w, uint32_t *h)
{
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path))
        return mp2_error("%s: cannot read PNG: %s", path, img.message);
    img.format = PNG_FORMAT_GRAY;
    size_t n = PNG_IMAGE_SIZE(img);
    uint8_t *buf = mp2_malloc(n);
    if (!png_image_finish_read(&img, NULL, buf, 0, NULL)) {
        free(buf);
        png_image_free(&img);
        return mp2_error("%s: cannot decode PNG: %s", path, img.message);
    }
    *pix = buf;
    *w = img.width;
    *h = img.height;
    return 0;
}

void mp2_json_string(FILE *fp, const char *s)
{
    fputc('"', fp);
    for (; *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\')
            fprintf(fp, "\\%c", ch);
        else if (ch < 0x20)
            fprintf(fp, "\\u%04x", ch);
        else
            fputc(ch, fp);
    }
    fputc('"', fp);
}
