/* volume.c — loading volumes (raw, VolPack .den, NIfTI through nifti_clib, built-in phantoms,
 * names fetched by `make data`) with their voxel spacing, and making them the N³ cube by one of
 * three fits through one resampling function (vol_resample_box).
 * Every malformed input is a one-line error naming the file and what is wrong. */
#include "mp2/volume.h"
#include "mp2/util.h"

#include <errno.h>
#include <math.h>
#include <nifti2_io.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

#define MP2_PI 3.14159265358979323846

int vol_valid_n(uint32_t n)
{
    return n >= VOL_MIN_N && n <= VOL_MAX_N && (n & (n - 1)) == 0;
}

void vol_alloc(vol_t *vol, uint32_t n)
{
    memset(vol, 0, sizeof *vol);
    vol->n = n;
    vol->src_n = n;
    vol->v = mp2_calloc((size_t)n * n * n, 1);
    vol->fit = VOL_FIT_ASPECT;
    for (int a = 0; a < 3; a++) {
        vol->src_dim[a] = n;
        vol->spacing[a] = 1;
        vol->extent[a] = n;
    }
    snprintf(vol->orient, sizeof vol->orient, "storage");
}

void vol_free(vol_t *vol)
{
    free(vol->v);
    vol->v = NULL;
}

static const char *const fit_names[] = { "stretch", "aspect", "pad" };

const char *vol_fit_name(vol_fit f)
{
    return (unsigned)f < 3 ? fit_names[f] : "?";
}

int vol_fit_parse(const char *s, vol_fit *out)
{
    for (int k = 0; k < 3; k++)
        if (!strcmp(s, fit_names[k])) {
            *out = (vol_fit)k;
            return 0;
        }
    return mp2_error("--fit %s: expected stretch, aspect or pad", s);
}

int vol_parse_spacing(const char *s, double sp[3])
{
    for (int a = 0; a < 3; a++) {
        /* decimal only: strtod would also take hex, inf and nan */
        size_t len = strcspn(s, "xX");
        if (len == 0 || strspn(s, "0123456789.eE+-") < len) return -1;
        char *end;
        errno = 0;
        double v = strtod(s, &end);
        if (end != s + len || errno || !isfinite(v) || !(v > 0)) return -1;
        sp[a] = v;
        s += len;
        if (a < 2) {
            if (*s != 'x' && *s != 'X') return -1;
            s++;
        }
    }
    return *s == '\0' ? 0 : -1;
}

/* ---- the resampling function --------------------------------------------------------- */

/* One axis d -> e: for each output voxel, `taps` source indices (clamped into 0..d-1) and
 * their weights (zero for the unused ones). */
typedef struct axis_w {
    uint32_t taps;
    uint32_t *idx;
    float *w;
} axis_w;

static void axis_weights(uint32_t d, uint32_t e, axis_w *a)
{
    if (e < d) {
        double r = (double)d / e;
        a->taps = (uint32_t)ceil(r) + 1;
    } else {
        a->taps = 2;
    }
    a->idx = mp2_malloc((size_t)e * a->taps * sizeof *a->idx);
    a->w = mp2_malloc((size_t)e * a->taps * sizeof *a->w);
    for (uint32_t i = 0; i < e; i++) {
        uint32_t *ix = a->idx + (size_t)i * a->taps;
        float *w = a->w + (size_t)i * a->taps;
        if (e < d) {
            /* box: output voxel i covers [lo, hi) in source voxels */
            double r = (double)d / e, lo = i * r, hi = (i + 1) * r;
            uint32_t j0 = (uint32_t)floor(lo);
            for (uint32_t t = 0; t < a->taps; t++) {
                uint32_t j = j0 + t;
                double ov = 0;
                if (j < d) {
                    double l = lo > j ? lo : j, h = hi < j + 1.0 ? hi : j + 1.0;
                    if (h > l) ov = (h - l) / r;
                }
                ix[t] = j < d ? j : d - 1;
                w[t] = (float)ov;
            }
        } else {
            /* linear at the output voxel's centre, clamped to the source's first..last voxel */
            double x = ((double)i + 0.5) * d / e - 0.5;
            if (x < 0) x = 0;
            if (x > d - 1.0) x = d - 1.0;
            uint32_t j0 = (uint32_t)floor(x);
            if (d >= 2 && j0 > d - 2) j0 = d - 2;
            double f = x - j0;
            ix[0] = j0;
            ix[1] = j0 + 1 < d ? j0 + 1 : j0;
            w[0] = (float)(1 - f);
            w[1] = (float)f;
        }
    }
}

static void axis_free(axis_w *a)
{
    free(a->idx);
    free(a->w);
}

/* x then y pass over source slice z: d0×d1 bytes -> e0×e1 floats. */
static float *slice_xy(const uint8_t *src, const uint32_t d[3], const uint32_t e[3],
                       const axis_w *ax, const axis_w *ay, uint32_t z, float *row)
{
    const uint8_t *s = src + (size_t)z * d[0] * d[1];
    float *out = mp2_malloc((size_t)e[0] * e[1] * sizeof *out);
    /* row: e0×d1 floats after the x pass */
    for (uint32_t y = 0; y < d[1]; y++)
        for (uint32_t i = 0; i < e[0]; i++) {
            const uint32_t *ix = ax->idx + (size_t)i * ax->taps;
            const float *w = ax->w + (size_t)i * ax->taps;
            float v = 0;
            for (uint32_t t = 0; t < ax->taps; t++) v += w[t] * s[(size_t)y * d[0] + ix[t]];
            row[(size_t)y * e[0] + i] = v;
        }
    for (uint32_t j = 0; j < e[1]; j++) {
        const uint32_t *iy = ay->idx + (size_t)j * ay->taps;
        const float *w = ay->w + (size_t)j * ay->taps;
        float *o = out + (size_t)j * e[0];
        for (uint32_t i = 0; i < e[0]; i++) o[i] = 0;
        for (uint32_t t = 0; t < ay->taps; t++) {
            if (w[t] == 0) continue;
            const float *r = row + (size_t)iy[t] * e[0];
            for (uint32_t i = 0; i < e[0]; i++) o[i] += w[t] * r[i];
        }
    }
    return out;
}

void vol_resample_box(const uint8_t *src, const uint32_t d[3], const uint32_t e[3], uint8_t *dst)
{
    if (d[0] == e[0] && d[1] == e[1] && d[2] == e[2]) {
        memcpy(dst, src, (size_t)d[0] * d[1] * d[2]);
        return;
    }
    axis_w ax, ay, az;
    axis_weights(d[0], e[0], &ax);
    axis_weights(d[1], e[1], &ay);
    axis_weights(d[2], e[2], &az);
    /* the x,y-resampled source slices the z pass needs, computed when first needed and freed
     * once no later output slice uses them (the source indices only grow with the output) */
    float **sl = mp2_calloc(d[2], sizeof *sl);
    float *row = mp2_malloc((size_t)e[0] * d[1] * sizeof *row);
    uint32_t lo = 0;
    size_t plane = (size_t)e[0] * e[1];
    float *acc = mp2_malloc(plane * sizeof *acc);
    for (uint32_t k = 0; k < e[2]; k++) {
        const uint32_t *iz = az.idx + (size_t)k * az.taps;
        const float *w = az.w + (size_t)k * az.taps;
        for (; lo < iz[0]; lo++) {
            free(sl[lo]);
            sl[lo] = NULL;
        }
        for (size_t i = 0; i < plane; i++) acc[i] = 0;
        for (uint32_t t = 0; t < az.taps; t++) {
            if (w[t] == 0) continue;
            if (!sl[iz[t]]) sl[iz[t]] = slice_xy(src, d, e, &ax, &ay, iz[t], row);
            const float *s = sl[iz[t]];
            for (size_t i = 0; i < plane; i++) acc[i] += w[t] * s[i];
        }
        uint8_t *o = dst + (size_t)k * plane;
        for (size_t i = 0; i < plane; i++) {
            float v = acc[i] < 0 ? 0 : acc[i] > 255 ? 255 : acc[i];
            o[i] = (uint8_t)((double)v + 0.5); /* lroundf for v >= 0: v + ½ is exact in double */
        }
    }
    for (uint32_t z = 0; z < d[2]; z++) free(sl[z]);
    free(sl);
    free(row);
    free(acc);
    axis_free(&ax);
    axis_free(&ay);
    axis_free(&az);
}

/* Copy a w×h×d box into the cube of edge n at offset off (x fastest in both). */
static void embed(const uint8_t *box, const uint32_t e[3], const uint32_t off[3], uint32_t n,
                  uint8_t *cube)
{
    for (uint32_t z = 0; z < e[2]; z++)
        for (uint32_t y = 0; y < e[1]; y++)
            memcpy(cube + vol_index(n, off[0], y + off[1], z + off[2]),
                   box + ((size_t)z * e[1] + y) * e[0], e[0]);
}

int vol_fit_cube(const uint8_t *data, const uint32_t dim[3], const double spacing[3],
                 vol_fit fit, uint32_t n, const char *what, vol_t *out)
{
    uint32_t m = dim[0];
    if (dim[1] > m) m = dim[1];
    if (dim[2] > m) m = dim[2];
    if (m > VOL_MAX_N)
        return mp2_error("%s: dimensions %ux%ux%u exceed the largest cube, %u", what, dim[0],
                         dim[1], dim[2], (unsigned)VOL_MAX_N);
    for (int a = 0; a < 3; a++)
        if (!(spacing[a] > 0) || !isfinite(spacing[a]))
            return mp2_error("%s: spacing %gx%gx%g: each must be a positive number", what,
                             spacing[0], spacing[1], spacing[2]);
    uint32_t p2 = VOL_MIN_N;
    while (p2 < m) p2 *= 2;
    if (n == 0) n = p2;
    vol_alloc(out, n);
    memcpy(out->src_dim, dim, sizeof out->src_dim);
    memcpy(out->spacing, spacing, sizeof out->spacing);
    out->fit = fit;
    out->from_file = 1;
    uint32_t e[3], off[3];
    if (fit == VOL_FIT_STRETCH) {
        e[0] = e[1] = e[2] = n;
        vol_resample_box(data, dim, e, out->v);
        for (int a = 0; a < 3; a++) out->extent[a] = n;
    } else if (fit == VOL_FIT_ASPECT) {
        double len[3], lmax = 0;
        for (int a = 0; a < 3; a++) {
            len[a] = dim[a] * spacing[a];
            if (len[a] > lmax) lmax = len[a];
        }
        for (int a = 0; a < 3; a++) {
            long k = len[a] == lmax ? (long)n : lround(n * (len[a] / lmax));
            e[a] = k < 1 ? 1 : k > (long)n ? n : (uint32_t)k;
            off[a] = (n - e[a]) / 2;
            out->extent[a] = e[a];
        }
        uint8_t *box = mp2_malloc((size_t)e[0] * e[1] * e[2]);
        vol_resample_box(data, dim, e, box);
        embed(box, e, off, n, out->v);
        free(box);
    } else {
        uint8_t *cube = p2 == n ? out->v : mp2_calloc((size_t)p2 * p2 * p2, 1);
        for (int a = 0; a < 3; a++) {
            off[a] = (p2 - dim[a]) / 2;
            out->extent[a] = (double)dim[a] * n / p2;
        }
        embed(data, dim, off, p2, cube);
        if (cube != out->v) {
            uint32_t c[3] = { p2, p2, p2 }, t[3] = { n, n, n };
            vol_resample_box(cube, c, t, out->v);
            free(cube);
        }
        out->src_n = p2;
    }
    return 0;
}

/* ---- phantoms ------------------------------------------------------------------------ */

/* 3-D Shepp-Logan head (Kak & Slaney's ellipsoids, with the higher-contrast grey levels of
 * Toft's "modified" phantom so the inner structures survive classification).
 * Columns: centre x, y, z; semi-axes a, b, c; rotation about z in degrees; added density. */
static const double shepp_logan[10][8] = {
    { 0, 0, 0, 0.69, 0.92, 0.90, 0, 1.0 },
    { 0, 0, 0, 0.6624, 0.874, 0.88, 0, -0.8 },
    { -0.22, 0, -0.25, 0.41, 0.16, 0.21, 108, -0.2 },
    { 0.22, 0, -0.25, 0.31, 0.11, 0.22, 72, -0.2 },
    { 0, 0.35, -0.25, 0.21, 0.25, 0.50, 0, 0.2 },
    { 0, 0.1, -0.25, 0.046, 0.046, 0.046, 0, 0.2 },
    { -0.08, -0.65, -0.25, 0.046, 0.023, 0.02, 0, 0.1 },
    { 0.06, -0.65, -0.25, 0.046, 0.023, 0.02, 90, 0.1 },
    { 0.06, -0.105, 0.625, 0.056, 0.04, 0.10, 90, 0.2 },
    { 0, 0.1, 0.625, 0.056, 0.056, 0.10, 0, -0.2 },
};

static uint8_t head_at(double x, double y, double z)
{
    double s = 0;
    for (int e = 0; e < 10; e++) {
        const double *q = shepp_logan[e];
        double th = q[6] * MP2_PI / 180, dx = x - q[0], dy = y - q[1], dz = z - q[2];
        double u = dx * cos(th) + dy * sin(th), w = -dx * sin(th) + dy * cos(th);
        if ((u / q[3]) * (u / q[3]) + (w / q[4]) * (w / q[4]) + (dz / q[5]) * (dz / q[5]) <= 1)
            s += q[7];
    }
    if (s < 0) s = 0;
    if (s > 1) s = 1;
    return (uint8_t)lround(255 * s);
}

int vol_phantom(const char *name, uint32_t n, vol_t *out)
{
    int kind = !strcmp(name, "head") ? 0 : !strcmp(name, "sphere") ? 1
             : !strcmp(name, "box64") ? 2 : -1;
    if (kind < 0)
        return -1;
    vol_alloc(out, n);
    double h = (n - 1) / 2.0;
    for (uint32_t z = 0; z < n; z++)
        for (uint32_t y = 0; y < n; y++)
            for (uint32_t x = 0; x < n; x++) {
                uint8_t v = 0;
                if (kind == 0) {
                    /* head: the unit cube [-1,1]³ spans the volume, y up (image row 0 on top) */
                    v = head_at((x - h) / h, (h - y) / h, (z - h) / h);
                } else if (kind == 1) {
                    /* sphere: radius 0.4·N, density falling linearly from 255 at the centre
                     * to 55 at the surface, 0 outside */
                    double r = sqrt((x - h) * (x - h) + (y - h) * (y - h) + (z - h) * (z - h));
                    double rr = 0.4 * n;
                    if (r <= rr) v = (uint8_t)lround(255 - 200 * r / rr);
                } else {
                    /* box64: on 64³, the box [10,54) × [14,50) × [18,46) of density 200; its
                     * faces deliberately miss the 4-voxel PE blocks of a 4K-PE machine so the
                     * octree load is uneven.  Other sizes scale the box with the cube. */
                    double s = 64.0 / n, px = (x + 0.5) * s, py = (y + 0.5) * s,
                           pz = (z + 0.5) * s;
                    if (px >= 10 && px < 54 && py >= 14 && py < 50 && pz >= 18 && pz < 46)
                        v = 200;
                }
                out->v[vol_index(n, x, y, z)] = v;
            }
    out->src_n = n;
    return 0;
}

/* ---- files --------------------------------------------------------------------------- */

/* What a loader read: 8-bit data x fastest, dimensions, spacing, orientation note. */
typedef struct vol_src {
    uint8_t *d;
    uint32_t dim[3];
    double sp[3];
    char orient[48];
} vol_src;

static void src_init(vol_src *s)
{
    memset(s, 0, sizeof *s);
    s->sp[0] = s->sp[1] = s->sp[2] = 1;
    snprintf(s->orient, sizeof s->orient, "storage");
}

static int parse_dims(const char *s, uint32_t dim[3])
{
    char *end;
    for (int a = 0; a < 3; a++) {
        errno = 0;
        if (*s < '0' || *s > '9') return -1;
        unsigned long v = strtoul(s, &end, 10);
        if (end == s || errno || v == 0 || v > 65535)
            return -1;
        dim[a] = (uint32_t)v;
        if (a < 2) {
            if (*end != 'x' && *end != 'X') return -1;
            s = end + 1;
        }
    }
    return *end == '\0' ? 0 : -1;
}

/* Check the dimensions, then the file size against the expected one. */
static int check_dims(const char *path, const uint32_t dim[3])
{
    for (int a = 0; a < 3; a++)
        if (dim[a] == 0 || dim[a] > VOL_MAX_N)
            return mp2_error("%s: dimensions %ux%ux%u: each must be 1..%u", path, dim[0],
                             dim[1], dim[2], (unsigned)VOL_MAX_N);
    return 0;
}

static int check_size(const char *path, size_t got, size_t want, const char *what)
{
    if (got < want)
        return mp2_error("%s: truncated: %zu bytes, expected %zu for %s", path, got, want, what);
    if (got > want)
        return mp2_error("%s: oversized: %zu bytes, expected %zu for %s", path, got, want, what);
    return 0;
}

/* 16-bit samples are scaled to 8 bits by 255/max (max over the volume, rounded). */
static void u16_to_u8(const uint8_t *b, size_t count, int big, uint8_t *out)
{
    unsigned mx = 0;
    for (size_t i = 0; i < count; i++) {
        unsigned v = big ? (unsigned)(b[2 * i] << 8 | b[2 * i + 1])
                         : (unsigned)(b[2 * i + 1] << 8 | b[2 * i]);
        if (v > mx) mx = v;
    }
    for (size_t i = 0; i < count; i++) {
        unsigned v = big ? (unsigned)(b[2 * i] << 8 | b[2 * i + 1])
                         : (unsigned)(b[2 * i + 1] << 8 | b[2 * i]);
        out[i] = (uint8_t)(mx ? (v * 255u + mx / 2) / mx : 0u);
    }
}

static int is_fmt(const char *s)
{
    return !strcmp(s, "u8") || !strcmp(s, "u16le") || !strcmp(s, "u16be");
}

static const char raw_usage[] = "raw:PATH:NXxNYxNZ[:u8|u16le|u16be][:SXxSYxSZ]";

static int load_raw(const char *arg, vol_src *out)
{
    /* PATH:NXxNYxNZ[:fmt][:spacing] — parsed from the right so PATH may contain ':'.  The last
     * field is the spacing when the field before it is a sample format or the dimensions. */
    char *s = mp2_strdup(arg), *fmt = "u8", *c;
    int rc = -1;
    uint8_t *data = NULL;
    size_t n = 0;
    uint32_t dim[3];
    c = strrchr(s, ':');
    if (c && !is_fmt(c + 1)) {
        *c = '\0';
        char *prev = strrchr(s, ':');
        if (prev && (is_fmt(prev + 1) || parse_dims(prev + 1, dim) == 0)) {
            if (vol_parse_spacing(c + 1, out->sp) != 0) {
                mp2_error("%s: bad spacing '%s', expected SXxSYxSZ (three positive numbers)",
                          s, c + 1);
                goto out_free;
            }
        } else {
            *c = ':';
        }
    }
    c = strrchr(s, ':');
    if (c && is_fmt(c + 1)) {
        fmt = c + 1;
        *c = '\0';
        c = strrchr(s, ':');
    }
    if (!c) {
        mp2_error("raw:%s: expected %s", arg, raw_usage);
        goto out_free;
    }
    *c = '\0';
    if (parse_dims(c + 1, dim) != 0) {
        mp2_error("%s: bad dimensions '%s', expected NXxNYxNZ", s, c + 1);
        goto out_free;
    }
    if (check_dims(s, dim) != 0)
        goto out_free;
    int bpv = strcmp(fmt, "u8") ? 2 : 1;
    size_t count = (size_t)dim[0] * dim[1] * dim[2];
    if (mp2_read_file(s, &data, &n) != 0)
        goto out_free;
    char what[64];
    snprintf(what, sizeof what, "%ux%ux%u %s", dim[0], dim[1], dim[2], fmt);
    if (check_size(s, n, count * (size_t)bpv, what) != 0) {
        free(data);
        goto out_free;
    }
    if (bpv == 2) {
        out->d = mp2_malloc(count);
        u16_to_u8(data, count, !strcmp(fmt, "u16be"), out->d);
        free(data);
    } else {
        out->d = data;
    }
    memcpy(out->dim, dim, sizeof dim);
    rc = 0;
out_free:
    free(s);
    return rc;
}

/* VolPack .den (Stanford's density format, as written by VolPack's denfile.c): a 62-byte header
 * of 16-bit fields — map_version (1; 0x0100 means the other byte order), orig_min/max/len[3],
 * extr_min/max/len[3], map_min/max/len[3], map_warps — then a 32-bit map_length equal to
 * map_len[0]·map_len[1]·map_len[2], then that many 8-bit densities, x fastest.  The spacing is
 * the format's own: extr_len/map_len per axis, in voxels of the original scan (1 where the
 * header gives no extracted length). */
enum { DEN_HEADER = 62 };

static unsigned rd16(const uint8_t *p, int big)
{
    return big ? (unsigned)(p[0] << 8 | p[1]) : (unsigned)(p[1] << 8 | p[0]);
}

static uint32_t rd32(const uint8_t *p, int big)
{
    return big ? (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]
               : (uint32_t)p[3] << 24 | (uint32_t)p[2] << 16 | (uint32_t)p[1] << 8 | p[0];
}

static int load_den(const char *path, vol_src *out)
{
    uint8_t *data;
    size_t n;
    if (mp2_read_file(path, &data, &n) != 0)
        return -1;
    if (n < DEN_HEADER) {
        mp2_error("%s: truncated .den header: %zu bytes, expected at least %d", path, n,
                  DEN_HEADER);
        goto out_free;
    }
    int big;
    unsigned ver = rd16(data, 0);
    if (ver == 1) big = 0;
    else if (ver == 0x0100) big = 1;
    else {
        mp2_error("%s: not a VolPack .den file (map_version %u, expected 1)", path, ver);
        goto out_free;
    }
    uint32_t dim[3];
    for (int a = 0; a < 3; a++) {
        unsigned v = rd16(data + 50 + 2 * a, big); /* map_len follows 8 triples */
        if (v >= 0x8000) v = 0;                    /* a negative short */
        dim[a] = v;
    }
    uint32_t len = rd32(data + 58, big);
    if (dim[0] == 0 || dim[1] == 0 || dim[2] == 0) {
        mp2_error("%s: bad .den header: map_len %ux%ux%u", path, dim[0], dim[1], dim[2]);
        goto out_free;
    }
    size_t count = (size_t)dim[0] * dim[1] * dim[2];
    if (len != count) {
        mp2_error("%s: inconsistent .den header: map_length %u but map_len %ux%ux%u = %zu",
                  path, len, dim[0], dim[1], dim[2], count);
        goto out_free;
    }
    if (check_dims(path, dim) != 0)
        goto out_free;
    char what[64];
    snprintf(what, sizeof what, "a %ux%ux%u .den", dim[0], dim[1], dim[2]);
    if (check_size(path, n, DEN_HEADER + count, what) != 0)
        goto out_free;
    for (int a = 0; a < 3; a++) {
        unsigned ex = rd16(data + 32 + 2 * a, big); /* extr_len */
        out->sp[a] = ex > 0 && ex < 0x8000 ? (double)ex / dim[a] : 1.0;
    }
    memmove(data, data + DEN_HEADER, count);
    out->d = data;
    memcpy(out->dim, dim, sizeof dim);
    return 0;
out_free:
    free(data);
    return -1;
}

/* ---- NIfTI through nifti_clib ---------------------------------------------------------- */

/* Bytes of the file once uncompressed (gzip or plain), or -1. */
static long long file_length(const char *path)
{
    if (!nifti_is_gzfile(path)) {
        struct stat st;
        return stat(path, &st) == 0 ? (long long)st.st_size : -1;
    }
    gzFile gz = gzopen(path, "rb");
    if (!gz) return -1;
    static uint8_t buf[1 << 16];
    long long total = 0;
    int r;
    while ((r = gzread(gz, buf, sizeof buf)) > 0) total += r;
    gzclose(gz);
    return r < 0 ? -1 : total;
}

static int ends_with(const char *s, const char *t)
{
    size_t a = strlen(s), b = strlen(t);
    return a >= b && !strcmp(s + a - b, t);
}

/* The NIfTI header is read by nifti_read_header (checked here so that every defect is one line
 * of ours: the library's own messages are off), the image by nifti_image_read.  Values are
 * scl_slope·x + scl_inter (when scl_slope ≠ 0), mapped onto 0..255 linearly from cal_min..
 * cal_max when the header sets that window, else from their own minimum..maximum; 8-bit
 * unsigned data without scaling or window are used as stored.  Spacing is |pixdim[1..3]|.
 * Orientation: with sform_code > 0 the sform, else with qform_code > 0 the qform (both as the
 * library computes them), gives each voxel axis its nearest patient axis
 * (nifti_dmat44_to_orientation); the axes are permuted and flipped so that the cube's x runs
 * left to right, y anterior to posterior and z superior to inferior (a view at 0,0,0 looks down
 * on an axial scan from above, anterior up, the patient's right on the right; a proper rotation
 * of RAS, nothing mirrored).  The oblique remainder of the transform is not resampled.
 * Without either transform the storage order is kept (i, j, k = x, y, z). */
static int load_nifti(const char *path, vol_src *out)
{
    struct stat st;
    if (stat(path, &st) != 0)
        return mp2_error("%s: %s", path, strerror(errno));
    nifti_set_debug_level(0);
    int nver = 0;
    void *hv = nifti_read_header(path, &nver, 0);
    if (!hv) {
        gzFile gz = gzopen(path, "rb");
        uint8_t h[348];
        int got = gz ? gzread(gz, h, sizeof h) : -1;
        if (gz) gzclose(gz);
        if (got < (int)sizeof h)
            return mp2_error("%s: truncated NIfTI header: %d bytes, expected 348", path,
                             got < 0 ? 0 : got);
        return mp2_error("%s: not a NIfTI-1 or NIfTI-2 file (sizeof_hdr is neither 348 nor 540)",
                         path);
    }
    char magic[5] = { 0 };
    int dtype, bitpix;
    int64_t hd[8];
    if (nver == 2) {
        nifti_2_header *h = hv;
        memcpy(magic, h->magic, 4);
        dtype = h->datatype;
        bitpix = h->bitpix;
        for (int a = 0; a < 8; a++) hd[a] = h->dim[a];
    } else {
        nifti_1_header *h = hv;
        memcpy(magic, h->magic, 4);
        dtype = h->datatype;
        bitpix = h->bitpix;
        for (int a = 0; a < 8; a++) hd[a] = h->dim[a];
    }
    free(hv);
    int single = ends_with(path, ".nii") || ends_with(path, ".nii.gz");
    if (strcmp(magic, "n+1") && strcmp(magic, "n+2") && strcmp(magic, "ni1") &&
        strcmp(magic, "ni2"))
        return mp2_error("%s: not a NIfTI file (magic is not \"n+1\", \"n+2\", \"ni1\" or \"ni2\")",
                         path);
    if (single && magic[1] == 'i')
        return mp2_error("%s: not a single-file NIfTI (magic \"%s\" names a .hdr/.img pair)", path,
                         magic);
    int bytes;
    switch (dtype) {
    case DT_UINT8: case DT_INT8: bytes = 1; break;
    case DT_INT16: case DT_UINT16: bytes = 2; break;
    case DT_INT32: case DT_UINT32: case DT_FLOAT32: bytes = 4; break;
    case DT_FLOAT64: bytes = 8; break;
    default:
        return mp2_error("%s: unsupported NIfTI datatype %d", path, dtype);
    }
    if (bitpix != bytes * 8)
        return mp2_error("%s: inconsistent NIfTI header: datatype %d but bitpix %d", path, dtype,
                         bitpix);
    if (hd[0] < 3 || hd[0] > 7 || hd[1] <= 0 || hd[2] <= 0 || hd[3] <= 0)
        return mp2_error("%s: bad NIfTI dimensions (dim[0]=%lld, %lldx%lldx%lld)", path,
                         (long long)hd[0], (long long)hd[1], (long long)hd[2], (long long)hd[3]);
    for (int a = 4; a <= hd[0]; a++)
        if (hd[a] > 1)
            return mp2_error("%s: a %lld-dimensional NIfTI image; only 3-D volumes are rendered",
                             path, (long long)hd[0]);
    uint32_t dim[3];
    for (int a = 0; a < 3; a++) dim[a] = hd[a + 1] > VOL_MAX_N ? VOL_MAX_N + 1 : (uint32_t)hd[a + 1];
    if (check_dims(path, dim) != 0) return -1;

    /* the header first: the data's length is checked against the file before the library
     * allocates them, so a short file claiming a large volume costs nothing */
    nifti_image *nim = nifti_image_read(path, 0);
    size_t count = (size_t)dim[0] * dim[1] * dim[2];
    long long need = nim ? (long long)nim->iname_offset + (long long)(count * (size_t)bytes) : 0;
    long long flen = nim && nim->iname ? file_length(nim->iname) : -1;
    if (!nim || flen < need || nifti_image_load(nim) != 0 || !nim->data) {
        if (nim) nifti_image_free(nim);
        return mp2_error("%s: truncated: the data end before the %zu bytes of a %ux%ux%u volume",
                         path, count * (size_t)bytes, dim[0], dim[1], dim[2]);
    }
    if (flen > need) {
        nifti_image_free(nim);
        return mp2_error("%s: oversized: data continue past the %ux%ux%u volume", path, dim[0],
                         dim[1], dim[2]);
    }
    double slope = nim->scl_slope, inter = nim->scl_inter;
    int scaled = slope != 0 && isfinite(slope) && isfinite(inter) && !(slope == 1 && inter == 0);
    int window = isfinite(nim->cal_min) && isfinite(nim->cal_max) && nim->cal_max > nim->cal_min;
    uint8_t *d8 = mp2_malloc(count);
    if (dtype == DT_UINT8 && !scaled && !window) {
        memcpy(d8, nim->data, count);
    } else {
        double *f = mp2_malloc(count * sizeof *f), lo = INFINITY, hi = -INFINITY;
        const uint8_t *p = nim->data;
        for (size_t i = 0; i < count; i++) {
            double v;
            switch (dtype) {
            case DT_UINT8: v = p[i]; break;
            case DT_INT8: v = ((const int8_t *)nim->data)[i]; break;
            case DT_INT16: v = ((const int16_t *)nim->data)[i]; break;
            case DT_UINT16: v = ((const uint16_t *)nim->data)[i]; break;
            case DT_INT32: v = ((const int32_t *)nim->data)[i]; break;
            case DT_UINT32: v = ((const uint32_t *)nim->data)[i]; break;
            case DT_FLOAT32: v = ((const float *)nim->data)[i]; break;
            default: v = ((const double *)nim->data)[i]; break;
            }
            if (scaled) v = v * slope + inter;
            if (!isfinite(v)) v = 0;
            f[i] = v;
            if (v < lo) lo = v;
            if (v > hi) hi = v;
        }
        if (window) {
            lo = nim->cal_min;
            hi = nim->cal_max;
        }
        for (size_t i = 0; i < count; i++) {
            double t = hi > lo ? (f[i] - lo) / (hi - lo) : 0;
            t = t < 0 ? 0 : t > 1 ? 1 : t;
            d8[i] = (uint8_t)lround(255 * t);
        }
        free(f);
    }
    double pix[3] = { fabs(nim->dx), fabs(nim->dy), fabs(nim->dz) };
    for (int a = 0; a < 3; a++)
        if (!(pix[a] > 0) || !isfinite(pix[a])) pix[a] = 1;
    const char *xf = nim->sform_code > 0 ? "sform" : nim->qform_code > 0 ? "qform" : NULL;
    int src_of[3] = { 0, 1, 2 }, flip[3] = { 0, 0, 0 };
    if (xf) {
        int code[3];
        nifti_dmat44_to_orientation(nim->sform_code > 0 ? nim->sto_xyz : nim->qto_xyz, &code[0],
                                    &code[1], &code[2]);
        /* wanted along x, y, z: left to right, anterior to posterior, superior to inferior */
        static const int want[3] = { NIFTI_L2R, NIFTI_A2P, NIFTI_S2I };
        int used = 0, ok = 1;
        for (int v = 0; v < 3; v++) {
            if (code[v] < 1 || code[v] > 6) { ok = 0; break; }
            int w = (code[v] - 1) / 2;
            if (used & (1 << w)) { ok = 0; break; }
            used |= 1 << w;
            src_of[w] = v;
            flip[w] = code[v] != want[w];
        }
        if (!ok) {
            nifti_image_free(nim);
            free(d8);
            return mp2_error("%s: the %s transform is degenerate (no axis of the patient for "
                             "each voxel axis)", path, xf);
        }
    }
    nifti_image_free(nim);
    uint32_t od[3];
    size_t stride[3] = { 1, dim[0], (size_t)dim[0] * dim[1] };
    for (int a = 0; a < 3; a++) {
        od[a] = dim[src_of[a]];
        out->sp[a] = pix[src_of[a]];
    }
    if (xf) {
        out->d = mp2_malloc(count);
        size_t o = 0;
        for (uint32_t z = 0; z < od[2]; z++)
            for (uint32_t y = 0; y < od[1]; y++)
                for (uint32_t x = 0; x < od[0]; x++) {
                    uint32_t c[3] = { x, y, z };
                    size_t s = 0;
                    for (int a = 0; a < 3; a++)
                        s += (flip[a] ? od[a] - 1 - c[a] : c[a]) * stride[src_of[a]];
                    out->d[o++] = d8[s];
                }
        free(d8);
        snprintf(out->orient, sizeof out->orient, "%s x=%c%c y=%c%c z=%c%c", xf,
                 flip[0] ? '-' : '+', "ijk"[src_of[0]], flip[1] ? '-' : '+', "ijk"[src_of[1]],
                 flip[2] ? '-' : '+', "ijk"[src_of[2]]);
    } else {
        out->d = d8;
    }
    memcpy(out->dim, od, sizeof od);
    return 0;
}

/* Names fetched by `make data` (tools/fetch-data.sh), with the scan's voxel spacing where the
 * packages give it (README "Data").  The UNC MR brain (tachyon-doc's brain.256x256x109): VolPack
 * ships the same scan as brainsmall.den, and that file's header records it was resampled from
 * 256x256x109 (orig_len) to 128x128x84 (map_len), a volume VolPack's examples render with cubic
 * voxels; so a slice is 2·84/109 ≈ 1.54 pixel widths thick.  brainsmall's own .den spacing
 * (2, 2, 109/84 original voxels) times the scan's (1, 1, 168/109) is (2, 2, 2).  The engine's
 * packages give no geometry (Tachyon's scene box, 2×2×0.8, is the same box it gives the 109-slice
 * brain, so it is a layout, not a measurement): unit spacing. */
static int load_named(const char *name, vol_src *out, int *known)
{
    static const struct { const char *name, *file; int den; double sp[3]; } tab[] = {
        { "mrbrain", "brain.256x256x109", 0, { 1, 1, 168.0 / 109 } },
        { "engine", "engine.256x256x110", 0, { 1, 1, 1 } },
        { "brainsmall", "brainsmall.den", 1, { 1, 1, 168.0 / 109 } },
    };
    static const uint32_t dims[][3] = { { 256, 256, 109 }, { 256, 256, 110 }, { 0, 0, 0 } };
    const char *dir = getenv("MP2_DATA");
    if (!dir || !*dir) dir = "data";
    for (size_t i = 0; i < sizeof tab / sizeof tab[0]; i++) {
        if (strcmp(name, tab[i].name)) continue;
        *known = 1;
        char path[4096];
        struct stat st;
        snprintf(path, sizeof path, "%s/%s", dir, tab[i].file);
        if (stat(path, &st) != 0)
            return mp2_error("%s: not found (volume '%s'); run `make data` to fetch it", path,
                             name);
        int rc;
        if (tab[i].den) {
            rc = load_den(path, out);
        } else {
            char spec[4200];
            snprintf(spec, sizeof spec, "%s:%ux%ux%u:u8", path, dims[i][0], dims[i][1],
                     dims[i][2]);
            rc = load_raw(spec, out);
        }
        if (rc == 0)
            for (int a = 0; a < 3; a++) out->sp[a] *= tab[i].sp[a];
        return rc;
    }
    *known = 0;
    return -1;
}

int vol_load(const char *spec, uint32_t size, vol_fit fit, vol_t *out)
{
    memset(out, 0, sizeof *out);
    if (size && !vol_valid_n(size))
        return mp2_error("--size %u: must be a power of two from %u to %u", size,
                         (unsigned)VOL_MIN_N, (unsigned)VOL_MAX_N);
    if ((unsigned)fit > VOL_FIT_PAD)
        return mp2_error("%s: unknown fit %d", spec, (int)fit);
    int rc, known = 1;
    vol_src src;
    src_init(&src);
    if (!strncmp(spec, "phantom:", 8)) {
        /* generated on the cube itself: unit spacing, and every fit is the identity */
        vol_t ph;
        uint32_t n = size ? size : 64;
        if (vol_phantom(spec + 8, n, &ph) != 0)
            return mp2_error("%s: unknown phantom (phantom:head, phantom:sphere, phantom:box64)",
                             spec);
        rc = vol_fit_cube(ph.v, ph.src_dim, ph.spacing, fit, n, spec, out);
        vol_free(&ph);
        out->from_file = 0;
    } else {
        if (!strncmp(spec, "raw:", 4)) {
            rc = load_raw(spec + 4, &src);
        } else if (!strncmp(spec, "den:", 4)) {
            rc = load_den(spec + 4, &src);
        } else if (!strncmp(spec, "nifti:", 6)) {
            rc = load_nifti(spec + 6, &src);
        } else {
            rc = load_named(spec, &src, &known);
            if (!known)
                return mp2_error("%s: unknown volume (phantom:head|sphere|box64, mrbrain, engine, "
                                 "brainsmall, %s, den:PATH, nifti:PATH)", spec, raw_usage);
        }
        if (rc == 0)
            rc = vol_fit_cube(src.d, src.dim, src.sp, fit, size, spec, out);
        if (rc == 0)
            snprintf(out->orient, sizeof out->orient, "%s", src.orient);
        free(src.d);
    }
    if (rc != 0)
        return -1;
    snprintf(out->spec, sizeof out->spec, "%s", spec);
    return 0;
}
