/* volume.c — loading volumes (raw, VolPack .den, NIfTI-1, built-in phantoms, names fetched by
 * `make data`), padding them centred into a power-of-two cube and resampling the cube.
 * Every malformed input is a one-line error naming the file and what is wrong. */
#include "mp2/volume.h"
#include "mp2/util.h"

#include <errno.h>
#include <math.h>

#define MP2_PI 3.14159265358979323846
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <zlib.h>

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
    vol->src_dim[0] = vol->src_dim[1] = vol->src_dim[2] = n;
}

void vol_free(vol_t *vol)
{
    free(vol->v);
    vol->v = NULL;
}

int vol_pad(const uint8_t *data, const uint32_t dim[3], const char *what, vol_t *out)
{
    uint32_t m = dim[0];
    if (dim[1] > m) m = dim[1];
    if (dim[2] > m) m = dim[2];
    if (m > VOL_MAX_N)
        return mp2_error("%s: dimensions %ux%ux%u exceed the largest cube, %u", what, dim[0],
                         dim[1], dim[2], (unsigned)VOL_MAX_N);
    uint32_t n = VOL_MIN_N;
    while (n < m) n *= 2;
    vol_alloc(out, n);
    uint32_t off[3];
    for (int a = 0; a < 3; a++) off[a] = (n - dim[a]) / 2;
    for (uint32_t z = 0; z < dim[2]; z++)
        for (uint32_t y = 0; y < dim[1]; y++)
            memcpy(out->v + vol_index(n, off[0], y + off[1], z + off[2]),
                   data + ((size_t)z * dim[1] + y) * dim[0], dim[0]);
    memcpy(out->src_dim, dim, sizeof out->src_dim);
    out->src_n = n;
    return 0;
}

/* Halve the cube by averaging 2×2×2 blocks (rounded to nearest). */
static void halve(vol_t *vol)
{
    uint32_t n = vol->n, h = n / 2;
    uint8_t *d = mp2_malloc((size_t)h * h * h);
    for (uint32_t z = 0; z < h; z++)
        for (uint32_t y = 0; y < h; y++)
            for (uint32_t x = 0; x < h; x++) {
                unsigned s = 0;
                for (uint32_t k = 0; k < 8; k++)
                    s += vol->v[vol_index(n, 2 * x + (k & 1), 2 * y + ((k >> 1) & 1),
                                          2 * z + (k >> 2))];
                d[vol_index(h, x, y, z)] = (uint8_t)((s + 4) / 8);
            }
    free(vol->v);
    vol->v = d;
    vol->n = h;
}

/* Double the cube by trilinear interpolation at the new voxel centres. */
static void twice(vol_t *vol)
{
    uint32_t n = vol->n, m = 2 * n;
    uint8_t *d = mp2_malloc((size_t)m * m * m);
    for (uint32_t z = 0; z < m; z++)
        for (uint32_t y = 0; y < m; y++)
            for (uint32_t x = 0; x < m; x++) {
                double p[3] = { (x + 0.5) / 2 - 0.5, (y + 0.5) / 2 - 0.5, (z + 0.5) / 2 - 0.5 };
                int i0[3];
                double f[3];
                for (int a = 0; a < 3; a++) {
                    if (p[a] < 0) p[a] = 0;
                    if (p[a] > n - 1) p[a] = n - 1;
                    i0[a] = (int)floor(p[a]);
                    if (i0[a] > (int)n - 2) i0[a] = (int)n - 2;
                    f[a] = p[a] - i0[a];
                }
                double s = 0;
                for (int k = 0; k < 8; k++) {
                    int dx = k & 1, dy = (k >> 1) & 1, dz = k >> 2;
                    double w = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) *
                               (dz ? f[2] : 1 - f[2]);
                    s += w * vol->v[vol_index(n, (uint32_t)(i0[0] + dx), (uint32_t)(i0[1] + dy),
                                              (uint32_t)(i0[2] + dz))];
                }
                d[vol_index(m, x, y, z)] = (uint8_t)lround(s);
            }
    free(vol->v);
    vol->v = d;
    vol->n = m;
}

void vol_resample(vol_t *vol, uint32_t n)
{
    while (vol->n > n) halve(vol);
    while (vol->n < n) twice(vol);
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

static int parse_dims(const char *s, uint32_t dim[3])
{
    char *end;
    for (int a = 0; a < 3; a++) {
        errno = 0;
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

static int load_raw(const char *arg, vol_t *out)
{
    /* PATH:NXxNYxNZ[:fmt] — parsed from the right so PATH may contain ':' */
    char *s = mp2_strdup(arg), *fmt = "u8", *dims, *c;
    int rc = -1;
    uint8_t *data = NULL, *d8 = NULL;
    size_t n = 0;
    c = strrchr(s, ':');
    if (c && (!strcmp(c + 1, "u8") || !strcmp(c + 1, "u16le") || !strcmp(c + 1, "u16be"))) {
        fmt = c + 1;
        *c = '\0';
        c = strrchr(s, ':');
    }
    if (!c) {
        mp2_error("raw:%s: expected raw:PATH:NXxNYxNZ[:u8|u16le|u16be]", arg);
        goto out_free;
    }
    *c = '\0';
    dims = c + 1;
    uint32_t dim[3];
    if (parse_dims(dims, dim) != 0) {
        mp2_error("%s: bad dimensions '%s', expected NXxNYxNZ", s, dims);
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
    if (check_size(s, n, count * (size_t)bpv, what) != 0)
        goto out_free_data;
    if (bpv == 2) {
        d8 = mp2_malloc(count);
        u16_to_u8(data, count, !strcmp(fmt, "u16be"), d8);
    }
    rc = vol_pad(bpv == 2 ? d8 : data, dim, s, out);
out_free_data:
    free(d8);
    free(data);
out_free:
    free(s);
    return rc;
}

/* VolPack .den (Stanford's density format, as written by VolPack's denfile.c): a 62-byte header
 * of 16-bit fields — map_version (1; 0x0100 means the other byte order), orig_min/max/len[3],
 * extr_min/max/len[3], map_min/max/len[3], map_warps — then a 32-bit map_length equal to
 * map_len[0]·map_len[1]·map_len[2], then that many 8-bit densities, x fastest. */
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

static int load_den(const char *path, vol_t *out)
{
    uint8_t *data;
    size_t n;
    int rc = -1;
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
        unsigned v = rd16(data + 2 + 2 * (24 + a), big); /* map_len follows 8 triples */
        if (v >= 0x8000) v = 0;                           /* a negative short */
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
    rc = vol_pad(data + DEN_HEADER, dim, path, out);
out_free:
    free(data);
    return rc;
}

/* NIfTI-1 single file (.nii, or gzip-compressed .nii.gz, both read through zlib's gzread):
 * a 348-byte header (sizeof_hdr 348 in either byte order, dim[] at 40, datatype at 70, bitpix
 * at 72, vox_offset at 108, scl_slope/inter at 112/116, magic "n+1" at 344), then the data at
 * vox_offset.  8-bit unsigned data are used as they are; other types are scaled (after
 * scl_slope/inter) linearly from their minimum..maximum onto 0..255. */
static float rdf32(const uint8_t *p, int big)
{
    uint32_t u = rd32(p, big);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static int load_nifti(const char *path, vol_t *out)
{
    struct stat st;
    if (stat(path, &st) != 0)
        return mp2_error("%s: %s", path, strerror(errno));
    gzFile gz = gzopen(path, "rb");
    if (!gz)
        return mp2_error("%s: cannot open: %s", path, strerror(errno));
    int rc = -1;
    uint8_t h[348], *raw = NULL, *d8 = NULL;
    int got = gzread(gz, h, sizeof h);
    if (got != (int)sizeof h) {
        mp2_error("%s: truncated NIfTI header: %d bytes, expected 348", path, got < 0 ? 0 : got);
        goto out_close;
    }
    int big;
    if (rd32(h, 0) == 348) big = 0;
    else if (rd32(h, 1) == 348) big = 1;
    else {
        mp2_error("%s: not a NIfTI-1 file (sizeof_hdr is not 348)", path);
        goto out_close;
    }
    if (memcmp(h + 344, "n+1", 4) != 0) {
        mp2_error("%s: not a single-file NIfTI-1 (magic is not \"n+1\")", path);
        goto out_close;
    }
    unsigned ndim = rd16(h + 40, big);
    uint32_t dim[3];
    for (int a = 0; a < 3; a++) dim[a] = rd16(h + 42 + 2 * a, big);
    for (unsigned a = 3; a < ndim && a < 7; a++)
        if (rd16(h + 42 + 2 * a, big) > 1) {
            mp2_error("%s: a %u-dimensional NIfTI image; only 3-D volumes are rendered", path,
                      ndim);
            goto out_close;
        }
    if (ndim < 3 || ndim > 7 || dim[0] == 0 || dim[1] == 0 || dim[2] == 0 || dim[0] >= 0x8000 ||
        dim[1] >= 0x8000 || dim[2] >= 0x8000) {
        mp2_error("%s: bad NIfTI dimensions (dim[0]=%u, %ux%ux%u)", path, ndim, dim[0], dim[1],
                  dim[2]);
        goto out_close;
    }
    if (check_dims(path, dim) != 0)
        goto out_close;
    unsigned dtype = rd16(h + 70, big), bitpix = rd16(h + 72, big);
    int bytes;
    switch (dtype) {
    case 2: case 256: bytes = 1; break;              /* uint8, int8 */
    case 4: case 512: bytes = 2; break;              /* int16, uint16 */
    case 8: case 768: case 16: bytes = 4; break;     /* int32, uint32, float32 */
    case 64: bytes = 8; break;                       /* float64 */
    default:
        mp2_error("%s: unsupported NIfTI datatype %u", path, dtype);
        goto out_close;
    }
    if (bitpix != (unsigned)bytes * 8) {
        mp2_error("%s: inconsistent NIfTI header: datatype %u but bitpix %u", path, dtype, bitpix);
        goto out_close;
    }
    float voff = rdf32(h + 108, big);
    if (!(voff >= 348) || voff > 1e8f) {
        mp2_error("%s: bad NIfTI vox_offset %g", path, (double)voff);
        goto out_close;
    }
    size_t skip = (size_t)voff - 348;
    uint8_t tmp[4096];
    while (skip > 0) {
        int want = skip > sizeof tmp ? (int)sizeof tmp : (int)skip;
        if (gzread(gz, tmp, (unsigned)want) != want) {
            mp2_error("%s: truncated: ends before vox_offset %zu", path, (size_t)voff);
            goto out_close;
        }
        skip -= (size_t)want;
    }
    size_t count = (size_t)dim[0] * dim[1] * dim[2], nbytes = count * (size_t)bytes;
    raw = mp2_malloc(nbytes + 1);
    size_t have = 0;
    while (have < nbytes) {
        size_t want = nbytes - have > (1u << 30) ? (1u << 30) : nbytes - have;
        int r = gzread(gz, raw + have, (unsigned)want);
        if (r <= 0) break;
        have += (size_t)r;
    }
    if (have < nbytes) {
        mp2_error("%s: truncated: %zu data bytes, expected %zu for %ux%ux%u", path, have, nbytes,
                  dim[0], dim[1], dim[2]);
        goto out_close;
    }
    if (gzread(gz, tmp, 1) > 0) {
        mp2_error("%s: oversized: data continue past the %ux%ux%u volume", path, dim[0], dim[1],
                  dim[2]);
        goto out_close;
    }
    float slope = rdf32(h + 112, big), inter = rdf32(h + 116, big);
    if (dtype == 2 && (slope == 0 || (slope == 1 && inter == 0))) {
        rc = vol_pad(raw, dim, path, out);
        goto out_close;
    }
    double *f = mp2_malloc(count * sizeof *f), lo = INFINITY, hi = -INFINITY;
    for (size_t i = 0; i < count; i++) {
        const uint8_t *p = raw + i * (size_t)bytes;
        double v;
        uint32_t u;
        switch (dtype) {
        case 2: v = p[0]; break;
        case 256: v = (int8_t)p[0]; break;
        case 4: v = (int16_t)rd16(p, big); break;
        case 512: v = rd16(p, big); break;
        case 8: v = (int32_t)rd32(p, big); break;
        case 768: v = rd32(p, big); break;
        case 16: v = rdf32(p, big); break;
        default: {
            uint64_t w = big ? (uint64_t)rd32(p, 1) << 32 | rd32(p + 4, 1)
                             : (uint64_t)rd32(p + 4, 0) << 32 | rd32(p, 0);
            memcpy(&v, &w, sizeof v);
            (void)u;
        }
        }
        if (slope != 0) v = v * slope + inter;
        if (!isfinite(v)) v = 0;
        f[i] = v;
        if (v < lo) lo = v;
        if (v > hi) hi = v;
    }
    d8 = mp2_malloc(count);
    for (size_t i = 0; i < count; i++)
        d8[i] = hi > lo ? (uint8_t)lround(255 * (f[i] - lo) / (hi - lo)) : 0;
    free(f);
    rc = vol_pad(d8, dim, path, out);
out_close:
    free(d8);
    free(raw);
    gzclose(gz);
    return rc;
}

/* Names fetched by `make data` (tools/fetch-data.sh). */
static int load_named(const char *name, vol_t *out, int *known)
{
    static const struct { const char *name, *file, *fmt; } tab[] = {
        { "mrbrain", "brain.256x256x109", "raw:%s/%s:256x256x109:u8" },
        { "engine", "engine.256x256x110", "raw:%s/%s:256x256x110:u8" },
        { "brainsmall", "brainsmall.den", "den:%s/%s" },
    };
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
        char spec[4200];
        snprintf(spec, sizeof spec, tab[i].fmt, dir, tab[i].file);
        if (!strncmp(spec, "raw:", 4)) return load_raw(spec + 4, out);
        return load_den(spec + 4, out);
    }
    *known = 0;
    return -1;
}

int vol_load(const char *spec, uint32_t size, vol_t *out)
{
    memset(out, 0, sizeof *out);
    if (size && !vol_valid_n(size))
        return mp2_error("--size %u: must be a power of two from %u to %u", size,
                         (unsigned)VOL_MIN_N, (unsigned)VOL_MAX_N);
    int rc, known = 1;
    if (!strncmp(spec, "phantom:", 8)) {
        rc = vol_phantom(spec + 8, size ? size : 64, out);
        if (rc != 0)
            return mp2_error("%s: unknown phantom (phantom:head, phantom:sphere, phantom:box64)",
                             spec);
    } else if (!strncmp(spec, "raw:", 4)) {
        rc = load_raw(spec + 4, out);
    } else if (!strncmp(spec, "den:", 4)) {
        rc = load_den(spec + 4, out);
    } else if (!strncmp(spec, "nifti:", 6)) {
        rc = load_nifti(spec + 6, out);
    } else {
        rc = load_named(spec, out, &known);
        if (!known)
            return mp2_error("%s: unknown volume (phantom:head|sphere|box64, mrbrain, engine, "
                             "brainsmall, raw:PATH:NXxNYxNZ[:u8|u16le|u16be], den:PATH, "
                             "nifti:PATH)", spec);
    }
    if (rc != 0)
        return -1;
    if (size) vol_resample(out, size);
    snprintf(out->spec, sizeof out->spec, "%s", spec);
    return 0;
}
