/* sample.h — the resampling arithmetic of the warp stage, in IEEE single precision and in a
 * fixed order of operations.  The native renderer and the SIMD program the trace generator
 * writes perform exactly these operations (one f32 instruction per C operator below), so the
 * two produce bit-identical samples: the same reconstruction point, the same voxels, the same
 * weights.  Compositing is compared within one grey level (DESIGN.md §6), sampling exactly.
 *
 * Reconstruction point of screen voxel s (DESIGN.md §6, p = c + Rᵀ(s − c)):
 *   d_j = (float)s_j + (−c)
 *   p_i = ((rt[i][0]·d_0 + rt[i][1]·d_1) + rt[i][2]·d_2) + c        rt = Rᵀ rounded to f32
 * Zero-order hold: the voxel at floor(p + 0.5).
 * Trilinear: i = floor(p), f = p − i; lerp(a, b, t) = a + t·(b − a) along x, then y, then z.
 * Classification by table: opacity and intensity of voxel value v are lut_a[v] and lut_c[v],
 * resampled separately; voxels outside the cube are 0 (value 0 has opacity 0 and intensity 0
 * as long as t0 >= 0, which cls_tf_parse guarantees). */
#ifndef MP2_SAMPLE_H
#define MP2_SAMPLE_H

#include <math.h>
#include <stdint.h>

typedef struct smp_view {
    float rt[3][3];   /* Rᵀ as f32: rt[i][j] = R[j][i] */
    float c;          /* centre (N − 1) / 2 */
    float negc;       /* −c */
} smp_view;

static inline void smp_view_init(smp_view *sv, const double r[3][3], double c)
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            sv->rt[i][j] = (float)r[j][i];
    sv->c = (float)c;
    sv->negc = -(float)c;
}

static inline void smp_recon(const smp_view *sv, const int32_t s[3], float p[3])
{
    float d0 = (float)s[0] + sv->negc, d1 = (float)s[1] + sv->negc, d2 = (float)s[2] + sv->negc;
    for (int i = 0; i < 3; i++) {
        float t = sv->rt[i][0] * d0;
        float u = sv->rt[i][1] * d1;
        t = t + u;
        u = sv->rt[i][2] * d2;
        t = t + u;
        p[i] = t + sv->c;
    }
}

/* floor as the ftoi instruction computes it with mode rd (saturating, nan -> 0). */
static inline int32_t smp_floor(float x)
{
    if (x != x)
        return 0;
    float f = floorf(x);
    if (f >= 2147483648.0f)
        return INT32_MAX;
    if (f < -2147483648.0f)
        return INT32_MIN;
    return (int32_t)f;
}

static inline void smp_zoh_index(const float p[3], int32_t q[3])
{
    for (int i = 0; i < 3; i++)
        q[i] = smp_floor(p[i] + 0.5f);
}

static inline void smp_tri_base(const float p[3], int32_t q[3], float f[3])
{
    for (int i = 0; i < 3; i++) {
        q[i] = smp_floor(p[i]);
        f[i] = p[i] - (float)q[i];
    }
}

static inline float smp_lerp(float a, float b, float t)
{
    float d = b - a;
    d = t * d;
    return a + d;
}

/* Trilinear blend of corner values v[dz][dy][dx] with weights f (x, y, z). */
static inline float smp_tri(const float v[2][2][2], const float f[3])
{
    float a0 = smp_lerp(v[0][0][0], v[0][0][1], f[0]);
    float a1 = smp_lerp(v[0][1][0], v[0][1][1], f[0]);
    float a2 = smp_lerp(v[1][0][0], v[1][0][1], f[0]);
    float a3 = smp_lerp(v[1][1][0], v[1][1][1], f[0]);
    float b0 = smp_lerp(a0, a1, f[1]);
    float b1 = smp_lerp(a2, a3, f[1]);
    return smp_lerp(b0, b1, f[2]);
}

/* The classification tables, as the PPS computes them on every PE (f32, this order):
 *   x = (float)v + (−t0);  x = x / den;  x = max(x, 0);  x = min(x, 1);  α = x · amax
 *   c = (float)v / 255
 * with −t0, den = t1 − t0 and amax rounded to f32 once (the broadcast immediates). */
typedef struct smp_tf {
    float negt0, den, amax;
} smp_tf;

static inline void smp_tf_init(smp_tf *t, double t0, double t1, double amax)
{
    t->negt0 = -(float)t0;
    t->den = (float)(t1 - t0);
    t->amax = (float)amax;
}

static inline void smp_lut(const smp_tf *t, unsigned v, float *a, float *c)
{
    float x = (float)v + t->negt0;
    x = x / t->den;
    x = x > 0.0f ? x : 0.0f;
    x = x < 1.0f ? x : 1.0f;
    *a = x * t->amax;
    *c = (float)v / 255.0f;
}

#endif
