/* test_volume.c — volume loading: raw 8/16-bit, VolPack .den, NIfTI-1 (plain and gzip),
 * phantoms, padding, resampling, and every malformed input as a one-line error naming the file. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zlib.h>

#include "mp2/util.h"
#include "mp2/volume.h"

static char dir[64];
static char errs[1024];

static void put(const char *name, const void *d, size_t n)
{
    char p[256];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    FILE *f = fopen(p, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(d, 1, n, f), n);
    fclose(f);
}

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof dir, "/tmp/test_volume_XXXXXX");
    if (!mkdtemp(dir)) return -1;
    mp2_capture_errors(errs, sizeof errs);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    return system(cmd) == 0 ? 0 : -1;
}

/* a 20×10×5 ramp: voxel (x,y,z) = x + 20y mod 256 */
static uint8_t ramp[20 * 10 * 5];

static void test_raw_u8_pad(void **state)
{
    (void)state;
    for (size_t i = 0; i < sizeof ramp; i++) ramp[i] = (uint8_t)(i % 200 + 1);
    put("r.raw", ramp, sizeof ramp);
    char spec[256];
    snprintf(spec, sizeof spec, "raw:%s/r.raw:20x10x5", dir);
    vol_t v;
    assert_int_equal(vol_load(spec, 0, &v), 0);
    assert_int_equal(v.n, 32);
    /* centred: offsets (6, 11, 13) */
    assert_int_equal(v.v[vol_index(32, 6, 11, 13)], ramp[0]);
    assert_int_equal(v.v[vol_index(32, 25, 20, 17)], ramp[sizeof ramp - 1]);
    assert_int_equal(v.v[vol_index(32, 5, 11, 13)], 0);
    size_t nz = 0;
    for (size_t i = 0; i < 32 * 32 * 32; i++) nz += v.v[i] != 0;
    assert_int_equal(nz, sizeof ramp);
    vol_free(&v);
    assert_int_equal(vol_load(spec, 16, &v), 0); /* resampled down */
    assert_int_equal(v.n, 16);
    vol_free(&v);
    assert_int_equal(vol_load(spec, 64, &v), 0); /* and up */
    assert_int_equal(v.n, 64);
    vol_free(&v);
}

static void test_raw_u16(void **state)
{
    (void)state;
    uint8_t le[2 * 16 * 16 * 16], be[sizeof le];
    for (int i = 0; i < 16 * 16 * 16; i++) {
        unsigned v = (unsigned)(i % 16) * 1000;
        le[2 * i] = (uint8_t)v; le[2 * i + 1] = (uint8_t)(v >> 8);
        be[2 * i] = (uint8_t)(v >> 8); be[2 * i + 1] = (uint8_t)v;
    }
    put("le.raw", le, sizeof le);
    put("be.raw", be, sizeof be);
    char a[256], b[256];
    snprintf(a, sizeof a, "raw:%s/le.raw:16x16x16:u16le", dir);
    snprintf(b, sizeof b, "raw:%s/be.raw:16x16x16:u16be", dir);
    vol_t va, vb;
    assert_int_equal(vol_load(a, 0, &va), 0);
    assert_int_equal(vol_load(b, 0, &vb), 0);
    assert_memory_equal(va.v, vb.v, 16 * 16 * 16);
    assert_int_equal(va.v[15], 255);  /* the maximum maps to 255 */
    assert_int_equal(va.v[0], 0);
    vol_free(&va);
    vol_free(&vb);
}

static void den_header(uint8_t *h, unsigned x, unsigned y, unsigned z, uint32_t len)
{
    memset(h, 0, 62);
    h[0] = 1;
    unsigned d[3] = { x, y, z };
    for (int a = 0; a < 3; a++) {
        h[50 + 2 * a] = (uint8_t)d[a];
        h[51 + 2 * a] = (uint8_t)(d[a] >> 8);
    }
    for (int k = 0; k < 4; k++) h[58 + k] = (uint8_t)(len >> (8 * k));
}

static void test_den(void **state)
{
    (void)state;
    uint8_t buf[62 + 20 * 10 * 5];
    den_header(buf, 20, 10, 5, 1000);
    memcpy(buf + 62, ramp, sizeof ramp);
    put("ok.den", buf, sizeof buf);
    char spec[256];
    snprintf(spec, sizeof spec, "den:%s/ok.den", dir);
    vol_t v;
    assert_int_equal(vol_load(spec, 0, &v), 0);
    assert_int_equal(v.src_dim[0], 20);
    assert_int_equal(v.v[vol_index(32, 6, 11, 13)], ramp[0]);
    vol_free(&v);
}

static void nifti(const char *name, int gz, int16_t dtype, int16_t bitpix, const void *data,
                  size_t n, int16_t dx, int16_t dy, int16_t dz, const char *magic)
{
    uint8_t h[352];
    memset(h, 0, sizeof h);
    int32_t sz = 348;
    memcpy(h, &sz, 4);
    int16_t dim[4] = { 3, dx, dy, dz };
    memcpy(h + 40, dim, sizeof dim);
    memcpy(h + 70, &dtype, 2);
    memcpy(h + 72, &bitpix, 2);
    float off = 352, one = 1;
    memcpy(h + 108, &off, 4);
    memcpy(h + 112, &one, 4);
    memcpy(h + 344, magic, 4);
    char p[256];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    gzFile f = gzopen(p, gz ? "wb" : "wbT");
    assert_non_null(f);
    gzwrite(f, h, sizeof h);
    if (n) gzwrite(f, data, (unsigned)n);
    gzclose(f);
}

static void test_nifti(void **state)
{
    (void)state;
    nifti("a.nii", 0, 2, 8, ramp, sizeof ramp, 20, 10, 5, "n+1");
    nifti("a.nii.gz", 1, 2, 8, ramp, sizeof ramp, 20, 10, 5, "n+1");
    int16_t s16[20 * 10 * 5];
    for (size_t i = 0; i < 1000; i++) s16[i] = (int16_t)(ramp[i] * 10 - 500);
    nifti("s.nii.gz", 1, 4, 16, s16, sizeof s16, 20, 10, 5, "n+1");
    char spec[256];
    vol_t v, w;
    snprintf(spec, sizeof spec, "nifti:%s/a.nii", dir);
    assert_int_equal(vol_load(spec, 0, &v), 0);
    snprintf(spec, sizeof spec, "nifti:%s/a.nii.gz", dir);
    assert_int_equal(vol_load(spec, 0, &w), 0);
    assert_memory_equal(v.v, w.v, 32 * 32 * 32);
    assert_int_equal(v.v[vol_index(32, 6, 11, 13)], ramp[0]);
    vol_free(&w);
    snprintf(spec, sizeof spec, "nifti:%s/s.nii.gz", dir);
    assert_int_equal(vol_load(spec, 0, &w), 0); /* int16, scaled min..max to 0..255 */
    assert_int_equal(w.n, 32);
    vol_free(&w);
    vol_free(&v);
}

static void test_phantoms(void **state)
{
    (void)state;
    static const char *names[] = { "phantom:head", "phantom:sphere", "phantom:box64" };
    for (int k = 0; k < 3; k++) {
        vol_t v;
        assert_int_equal(vol_load(names[k], 0, &v), 0);
        assert_int_equal(v.n, 64);
        size_t nz = 0;
        for (size_t i = 0; i < 64 * 64 * 64; i++) nz += v.v[i] != 0;
        assert_true(nz > 1000 && nz < 64 * 64 * 64);
        vol_free(&v);
    }
    vol_t v;
    assert_int_equal(vol_load("phantom:box64", 128, &v), 0);
    assert_int_equal(v.n, 128);
    vol_free(&v);
}

/* Every malformed input: -1, one line, naming the file and what is wrong. */
static void test_bad_inputs(void **state)
{
    (void)state;
    uint8_t buf[62 + 1001];
    memset(buf, 0, sizeof buf);
    put("short.raw", ramp, 999);
    put("long.raw", buf, 1001);
    den_header(buf, 20, 10, 5, 1000);
    memcpy(buf + 62, ramp, 1000);
    put("trunc.den", buf, 62 + 999);
    put("long.den", buf, 62 + 1001);
    put("hdr.den", buf, 40);
    buf[0] = 7;
    put("magic.den", buf, 62 + 1000);
    den_header(buf, 20, 10, 5, 999);
    put("incons.den", buf, 62 + 1000);
    den_header(buf, 0, 10, 5, 0);
    put("zero.den", buf, 62);
    nifti("short.nii", 0, 2, 8, ramp, 900, 20, 10, 5, "n+1");
    nifti("long.nii", 0, 2, 8, buf, 1001, 20, 10, 5, "n+1");
    nifti("magic.nii", 0, 2, 8, ramp, 1000, 20, 10, 5, "ni1");
    nifti("type.nii", 0, 2, 16, ramp, 1000, 20, 10, 5, "n+1");
    nifti("dtype.nii", 0, 1, 1, ramp, 1000, 20, 10, 5, "n+1");
    nifti("big.nii", 0, 2, 8, ramp, 0, 600, 1, 1, "n+1");
    put("hdr.nii", ramp, 100);
    char a[200];
    setenv("MP2_DATA", dir, 1);
    static const struct { const char *spec, *file, *what; } cases[] = {
        { "raw:%s/short.raw:20x10x5", "short.raw", "truncated" },
        { "raw:%s/long.raw:20x10x5", "long.raw", "oversized" },
        { "raw:%s/long.raw:20x10", "long.raw", "bad dimensions" },
        { "raw:%s/long.raw:1000x1x1", "long.raw", "each must be" },
        { "raw:%s/missing.raw:20x10x5", "missing.raw", "No such file" },
        { "raw:%s/x", "x", "expected raw:" },
        { "den:%s/trunc.den", "trunc.den", "truncated" },
        { "den:%s/long.den", "long.den", "oversized" },
        { "den:%s/hdr.den", "hdr.den", "truncated .den header" },
        { "den:%s/magic.den", "magic.den", "not a VolPack" },
        { "den:%s/incons.den", "incons.den", "inconsistent" },
        { "den:%s/zero.den", "zero.den", "bad .den header" },
        { "nifti:%s/short.nii", "short.nii", "truncated" },
        { "nifti:%s/long.nii", "long.nii", "oversized" },
        { "nifti:%s/magic.nii", "magic.nii", "single-file" },
        { "nifti:%s/type.nii", "type.nii", "inconsistent" },
        { "nifti:%s/dtype.nii", "dtype.nii", "unsupported" },
        { "nifti:%s/big.nii", "big.nii", "each must be" },
        { "nifti:%s/hdr.nii", "hdr.nii", "truncated NIfTI header" },
        { "phantom:%snope", "phantom:", "unknown phantom" },
        { "nosuch%s", "nosuch", "unknown volume" },
        { "mrbrain%s", "brain.256x256x109", "make data" },
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        vol_t v;
        snprintf(a, sizeof a, cases[k].spec, strstr(cases[k].spec, "%s/") ? dir : "");
        errs[0] = '\0';
        if (vol_load(a, 0, &v) != -1)
            fail_msg("%s: accepted", a);
        if (!strstr(errs, cases[k].file) || !strstr(errs, cases[k].what) || strchr(errs, '\n'))
            fail_msg("%s: got '%s'", a, errs);
    }
    vol_t v;
    assert_int_equal(vol_load("phantom:head", 100, &v), -1);
    assert_non_null(strstr(errs, "power of two"));
    unsetenv("MP2_DATA");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_raw_u8_pad),
        cmocka_unit_test(test_raw_u16),
        cmocka_unit_test(test_den),
        cmocka_unit_test(test_nifti),
        cmocka_unit_test(test_phantoms),
        cmocka_unit_test(test_bad_inputs),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
