/* util.c — one-line user errors, atomic output files, grey PNG I/O, checked allocation.
 * Everything that writes a user-visible file goes through mp2_outfile so that a failed or
 * killed run leaves either the complete old file or nothing. */
#define _DEFAULT_SOURCE /* MAP_ANONYMOUS and madvise's MADV_HUGEPAGE (Linux, the BSDs) */
#include "mp2/util.h"

#include <dirent.h>
#include <isa-l/crc.h>
#include <errno.h>
#include <fcntl.h>
#include <png.h>
#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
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

static char err_context[512];

void mp2_error_context(const char *ctx)
{
    snprintf(err_context, sizeof err_context, "%s", ctx ? ctx : "");
}

int mp2_verror(const char *fmt, va_list ap)
{
    char msg[1024];
    size_t at = strlen(err_context);
    memcpy(msg, err_context, at + 1);
    vsnprintf(msg + at, sizeof msg - at, fmt, ap);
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

/* Huge pages are 2 MB on the hosts that have them; a smaller mapping is not worth one. */
enum { HUGE_PAGE = 2u << 20 };

/* n rounded up to whole huge pages: what mp2_zalloc maps and mp2_zfree unmaps. */
static size_t huge_round(size_t n)
{
    return (n + HUGE_PAGE - 1) & ~(size_t)(HUGE_PAGE - 1);
}

void *mp2_zalloc(size_t n)
{
    if (n < HUGE_PAGE)
        return mp2_calloc(n, 1);
    /* whole huge pages, and one more, so that the block can start on a huge-page boundary;
     * the slack before and after it is given back */
    n = huge_round(n);
    size_t len = n + HUGE_PAGE;
    uint8_t *m = mmap(NULL, len, PROT_READ | PROT_WRITE,
                      MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (m == MAP_FAILED)
        out_of_memory(n);
    uintptr_t a = ((uintptr_t)m + HUGE_PAGE - 1) & ~(uintptr_t)(HUGE_PAGE - 1);
    uint8_t *p = (uint8_t *)a;
    size_t head = (size_t)(p - m), tail = len - head - n;
    if (head)
        munmap(m, head);
    if (tail)
        munmap(p + n, tail);
#ifdef MADV_HUGEPAGE
    madvise(p, n, MADV_HUGEPAGE); /* advice only: without huge pages the block still works */
#endif
    return p;
}

void mp2_zsmall(void *p, size_t n, size_t used)
{
#ifdef MADV_NOHUGEPAGE
    if (n >= HUGE_PAGE && used < HUGE_PAGE)
        madvise(p, huge_round(n), MADV_NOHUGEPAGE); /* advice only, as in mp2_zalloc */
#else
    (void)p, (void)n, (void)used;
#endif
}

typedef struct zpart {
    uint8_t *p;
    size_t n;
} zpart;

static void *zpopulate_part(void *arg)
{
#ifdef MADV_POPULATE_WRITE
    const zpart *z = arg;
    if (z->n)
        madvise(z->p, z->n, MADV_POPULATE_WRITE); /* advice only, as in mp2_zalloc */
#else
    (void)arg;
#endif
    return NULL;
}

/* Where part i of `parts` of [p, p + n) starts: on a huge-page boundary (p and p + n at the
 * ends). */
static uintptr_t zpart_at(uintptr_t p, size_t n, size_t i, size_t parts)
{
    if (i == 0 || i == parts)
        return i ? p + n : p;
    const uintptr_t at = (p + n / parts * i + HUGE_PAGE - 1) & ~(uintptr_t)(HUGE_PAGE - 1);
    return at < p + n ? at : p + n;
}

void mp2_zpopulate(void *p, size_t n, unsigned threads)
{
    size_t parts = threads < MP2_PARTS_MAX ? threads : MP2_PARTS_MAX;
    parts = parts < n / HUGE_PAGE ? parts : n / HUGE_PAGE;
    parts = parts ? parts : 1;
    /* each part whole huge pages, so that no two threads fault on one page */
    zpart z[MP2_PARTS_MAX];
    for (size_t i = 0; i < parts; i++) {
        const uintptr_t lo = zpart_at((uintptr_t)p, n, i, parts);
        z[i].p = (uint8_t *)p + (lo - (uintptr_t)p);
        z[i].n = zpart_at((uintptr_t)p, n, i + 1, parts) - lo;
    }
    mp2_run_parts(zpopulate_part, z, sizeof *z, (unsigned)parts);
}

void mp2_run_parts(void *(*fn)(void *), void *parts, size_t stride, unsigned n)
{
    MP2_ASSERT(n <= MP2_PARTS_MAX);
    pthread_t tid[MP2_PARTS_MAX];
    int started[MP2_PARTS_MAX] = {0};
    uint8_t *at = parts;
    for (unsigned i = 1; i < n; i++)
        started[i] = pthread_create(&tid[i], NULL, fn, at + i * stride) == 0;
    for (unsigned i = 0; i < n; i++) { /* the first here, and any no thread took */
        if (started[i])
            pthread_join(tid[i], NULL);
        else
            fn(at + i * stride);
    }
}

void mp2_zfree(void *p, size_t n)
{
    if (!p)
        return;
    if (n < HUGE_PAGE)
        free(p);
    else
        munmap(p, huge_round(n));
}

void *mp2_zblock_take(mp2_zblock *z, size_t n, size_t size)
{
    const size_t bytes = (n * size + 63) & ~(size_t)63;
    void *p = z->base ? z->base + z->used : NULL;
    z->used += bytes;
    MP2_ASSERT(!z->base || z->used <= z->size); /* the same takes as when counted */
    return p;
}

void mp2_zblock_alloc(mp2_zblock *z)
{
    /* small pages, as many as the arrays fill, all backed in one call: 0.5-0.8 us a page on
     * this host against a fault of 8 us at each one's first touch, and no more memory than
     * the arrays hold (a huge page would back 2 MB for a few hundred KB) */
    MP2_ASSERT(!z->base);
    const size_t page = 4096;
    z->size = ((z->used ? z->used : 64) + page - 1) / page * page;
    void *m = mmap(NULL, z->size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (m == MAP_FAILED)
        out_of_memory(z->size);
#ifdef MADV_NOHUGEPAGE
    madvise(m, z->size, MADV_NOHUGEPAGE); /* advice only, as in mp2_zalloc */
#endif
#ifdef MADV_POPULATE_WRITE
    madvise(m, z->size, MADV_POPULATE_WRITE); /* advice only: else backed as first touched */
#endif
    z->base = m;
    z->used = 0;
}

void mp2_zblock_free(mp2_zblock *z)
{
    if (z->base)
        munmap(z->base, z->size);
    memset(z, 0, sizeof *z);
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

/* ---- output files ----
 * Every temporary name in use is in tmp_live, so SIGINT / SIGTERM / SIGHUP can remove them
 * before the process dies of the signal.  With deferral on, committed files stay under their
 * temporary names (in tmp_live) until mp2_out_finish renames all of them or removes all. */
enum { TMP_SLOTS = 64 };
static char *volatile tmp_live[TMP_SLOTS];
static mp2_outfile deferred[TMP_SLOTS];
static int ndeferred, deferring, handlers_set;

static void on_signal(int sig)
{
    for (int i = 0; i < TMP_SLOTS; i++) {
        char *t = tmp_live[i];
        if (t)
            unlink(t);
    }
    signal(sig, SIG_DFL);
    raise(sig);
}

static void tmp_register(char *tmp)
{
    if (!handlers_set) {
        static const int sigs[] = {SIGINT, SIGTERM, SIGHUP};
        for (size_t k = 0; k < sizeof sigs / sizeof sigs[0]; k++) {
            struct sigaction sa, old;
            memset(&sa, 0, sizeof sa);
            sa.sa_handler = on_signal;
            sigemptyset(&sa.sa_mask);
            /* keep an inherited "ignore" (nohup) */
            if (sigaction(sigs[k], NULL, &old) == 0 && old.sa_handler == SIG_IGN)
                continue;
            sigaction(sigs[k], &sa, NULL);
        }
        handlers_set = 1;
    }
    for (int i = 0; i < TMP_SLOTS; i++)
        if (!tmp_live[i]) {
            tmp_live[i] = tmp;
            return;
        }
    MP2_ASSERT(!"more than 64 output files open at once");
}

static void tmp_unregister(const char *tmp)
{
    for (int i = 0; i < TMP_SLOTS; i++)
        if (tmp_live[i] == tmp)
            tmp_live[i] = NULL;
}

/* Remove "<base>.tmp.<pid>" files next to path left by a process that no longer exists (a
 * run killed by SIGKILL or a crash); a live process's temporary files are left alone. */
static void clean_stale(const char *path)
{
    const char *slash = strrchr(path, '/');
    size_t dlen = slash ? (size_t)(slash - path) : 0;
    const char *base = slash ? slash + 1 : path;
    char *dir = mp2_malloc(dlen + 2);
    if (slash) {
        memcpy(dir, path, dlen ? dlen : 1);
        dir[dlen ? dlen : 1] = '\0';
    } else {
        strcpy(dir, ".");
    }
    DIR *d = opendir(dir);
    size_t blen = strlen(base);
    if (d) {
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            const char *nm = e->d_name;
            if (strncmp(nm, base, blen) != 0 || strncmp(nm + blen, ".tmp.", 5) != 0)
                continue;
            const char *digits = nm + blen + 5;
            char *end;
            errno = 0;
            long pid = strtol(digits, &end, 10);
            if (!*digits || *digits < '1' || *digits > '9' || *end || errno || pid <= 0 ||
                pid == (long)getpid())
                continue;
            if (kill((pid_t)pid, 0) == 0 || errno != ESRCH)
                continue; /* that process is alive (or not ours to judge) */
            size_t n = dlen + strlen(nm) + 2;
            char *full = mp2_malloc(n);
            snprintf(full, n, "%s/%s", dir, nm);
            unlink(full);
            free(full);
        }
        closedir(d);
    }
    free(dir);
}

static char *tmp_name(const char *path)
{
    size_t n = strlen(path) + 32;
    char *t = mp2_malloc(n);
    snprintf(t, n, "%s.tmp.%ld", path, (long)getpid());
    return t;
}

int mp2_out_check(const char *path)
{
    struct stat st;
    if (!*path)
        return mp2_error("an output file name is empty");
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
        return mp2_error("%s: cannot write: is a directory", path);
    char *t = tmp_name(path);
    int fd = open(t, O_WRONLY | O_CREAT | O_EXCL, 0666);
    if (fd < 0 && errno == EEXIST) {
        unlink(t); /* ours, from this very process id: stale */
        fd = open(t, O_WRONLY | O_CREAT | O_EXCL, 0666);
    }
    if (fd < 0) {
        int err = errno;
        free(t);
        return mp2_error("%s: cannot write: %s", path, strerror(err));
    }
    close(fd);
    unlink(t);
    free(t);
    return 0;
}

int mp2_out_open(mp2_outfile *o, const char *path)
{
    o->path = mp2_strdup(path);
    o->tmp = tmp_name(path);
    clean_stale(path);
    tmp_register(o->tmp);
    o->fp = fopen(o->tmp, "wb");
    if (!o->fp) {
        mp2_error("%s: cannot write: %s", path, strerror(errno));
        tmp_unregister(o->tmp);
        free(o->path);
        free(o->tmp);
        o->path = o->tmp = NULL;
        return -1;
    }
    return 0;
}

static void out_free(mp2_outfile *o)
{
    if (o->tmp)
        tmp_unregister(o->tmp);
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

static int out_rename(mp2_outfile *o)
{
    if (rename(o->tmp, o->path) != 0) {
        mp2_error("%s: cannot rename into place: %s", o->path, strerror(errno));
        unlink(o->tmp);
        out_free(o);
        return -1;
    }
    out_free(o);
    return 0;
}

int mp2_out_commit(mp2_outfile *o)
{
    int bad = ferror(o->fp);
    if (fclose(o->fp) != 0)
        bad = 1;
    o->fp = NULL;
    if (bad) {
        mp2_error("%s: write failed: %s", o->path, strerror(errno));
        unlink(o->tmp);
        out_free(o);
        return -1;
    }
    if (deferring) {
        MP2_ASSERT(ndeferred < TMP_SLOTS);
        deferred[ndeferred++] = *o; /* stays registered under its temporary name */
        o->path = o->tmp = NULL;
        return 0;
    }
    return out_rename(o);
}

void mp2_out_defer(void)
{
    deferring = 1;
}

int mp2_out_finish(int ok)
{
    int rc = 0;
    for (int i = 0; i < ndeferred; i++) {
        if (ok && rc == 0) {
            if (out_rename(&deferred[i]) != 0)
                rc = -1;
        } else {
            unlink(deferred[i].tmp);
            out_free(&deferred[i]);
        }
    }
    ndeferred = 0;
    deferring = 0;
    return rc;
}

int mp2_stdout_check(void)
{
    if (fflush(stdout) != 0 || ferror(stdout))
        return mp2_error("standard output: write failed: %s", strerror(errno ? errno : EIO));
    return 0;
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

uint32_t mp2_crc32_more(uint32_t crc, const void *data, size_t n)
{
    return crc32_gzip_refl(crc, data, n);
}

uint32_t mp2_crc32(const void *data, size_t n)
{
    return mp2_crc32_more(0, data, n);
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

/* ---- strict numbers ---- */

/* Unsigned magnitude: "0", decimal without leading zeros, or 0x hex.  *end past it. */
static int parse_mag(const char *s, const char **end, uint64_t *out)
{
    uint64_t v = 0;
    const char *p = s;
    if (p[0] == '0' && (p[1] == 'x' || p[1] == 'X')) {
        p += 2;
        const char *d = p;
        for (; *p; p++) {
            int h = *p >= '0' && *p <= '9'   ? *p - '0'
                    : *p >= 'a' && *p <= 'f' ? *p - 'a' + 10
                    : *p >= 'A' && *p <= 'F' ? *p - 'A' + 10
                                             : -1;
            if (h < 0)
                break;
            if (v > UINT64_MAX >> 4)
                return -1;
            v = v << 4 | (uint64_t)h;
        }
        if (p == d)
            return -1;
    } else {
        if (*p < '0' || *p > '9' || (p[0] == '0' && p[1] >= '0' && p[1] <= '9'))
            return -1; /* empty, sign, space, or a leading zero (not octal, not decimal) */
        for (; *p >= '0' && *p <= '9'; p++) {
            uint64_t d = (uint64_t)(*p - '0');
            if (v > (UINT64_MAX - d) / 10)
                return -1;
            v = v * 10 + d;
        }
    }
    *end = p;
    *out = v;
    return 0;
}

int mp2_parse_u64(const char *s, uint64_t lo, uint64_t hi, uint64_t *out)
{
    const char *end;
    uint64_t v;
    if (!s || parse_mag(s, &end, &v) != 0 || *end || v < lo || v > hi)
        return -1;
    *out = v;
    return 0;
}

int mp2_parse_i64(const char *s, int64_t lo, int64_t hi, int64_t *out)
{
    const char *end;
    uint64_t v;
    int neg = s && s[0] == '-';
    if (!s || parse_mag(s + neg, &end, &v) != 0 || *end)
        return -1;
    if (v > (neg ? (uint64_t)INT64_MAX + 1 : (uint64_t)INT64_MAX))
        return -1;
    int64_t x = neg ? (v == (uint64_t)INT64_MAX + 1 ? INT64_MIN : -(int64_t)v) : (int64_t)v;
    if (x < lo || x > hi)
        return -1;
    *out = x;
    return 0;
}

int mp2_parse_reals(const char *s, int n, double *out)
{
    const char *p = s;
    for (int k = 0; k < n; k++) {
        const char *q = p;
        if (*q == '-' || *q == '+')
            q++;
        int digits = 0;
        while (*q >= '0' && *q <= '9')
            q++, digits++;
        if (*q == '.') {
            q++;
            while (*q >= '0' && *q <= '9')
                q++, digits++;
        }
        if (!digits)
            return -1;
        if (*q == 'e' || *q == 'E') {
            q++;
            if (*q == '-' || *q == '+')
                q++;
            if (*q < '0' || *q > '9')
                return -1;
            while (*q >= '0' && *q <= '9')
                q++;
        }
        if (*q != (k + 1 < n ? ',' : '\0'))
            return -1;
        char buf[128];
        size_t len = (size_t)(q - p);
        if (len >= sizeof buf)
            return -1;
        memcpy(buf, p, len);
        buf[len] = '\0';
        errno = 0;
        double v = strtod(buf, NULL);
        if (errno == ERANGE && (v > 1 || v < -1))
            return -1;
        if (!(v == v) || v > 1e300 || v < -1e300)
            return -1;
        out[k] = v;
        p = q + (k + 1 < n);
    }
    return 0;
}
