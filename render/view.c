/* view.c — view transform T and the rounded-shear permutation M. */
#include "mp2/view.h"
#include "mp2/util.h"

#include <math.h>

#define MP2_PI 3.14159265358979323846
#include <stdlib.h>
#include <string.h>

static void matmul(double a[3][3], const double b[3][3])
{
    double t[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            t[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
    memcpy(a, t, sizeof t);
}

/* Exact sine/cosine for multiples of 90° so that axis-aligned views are exact. */
static void sincos_deg(double deg, double *s, double *c)
{
    double q = deg / 90;
    if (q == floor(q)) {
        static const double ss[4] = { 0, 1, 0, -1 }, cc[4] = { 1, 0, -1, 0 };
        long k = ((long)q % 4 + 4) % 4;
        *s = ss[k];
        *c = cc[k];
        return;
    }
    *s = sin(deg * MP2_PI / 180);
    *c = cos(deg * MP2_PI / 180);
}

/* Rotation in the plane (u, v): u′ = cos·u − sin·v, v′ = sin·u + cos·v.
 * Rx uses (y, z), Ry uses (z, x), Rz uses (x, y). */
static const uint8_t plane[3][2] = { { 1, 2 }, { 2, 0 }, { 0, 1 } };

/* round(coef·(q − c)), halves rounded up: floor(x + 0.5) without a libm call */
static inline int32_t shear_by(double coef, int32_t q, double c)
{
    double x = coef * (q - c) + 0.5;
    int32_t t = (int32_t)x;
    return t > x ? t - 1 : t;
}

void view_init(view_t *vw, uint32_t n, double rx, double ry, double rz)
{
    memset(vw, 0, sizeof *vw);
    vw->n = n;
    vw->c = (n - 1) / 2.0;
    vw->angle[0] = rx;
    vw->angle[1] = ry;
    vw->angle[2] = rz;
    double rot[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
    for (int a = 0; a < 3; a++) {         /* Rx first, then Ry, then Rz: R = Rz·Ry·Rx */
        double s, c, m[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
        sincos_deg(vw->angle[a], &s, &c);
        int u = plane[a][0], v = plane[a][1];
        m[u][u] = c; m[u][v] = -s; m[v][u] = s; m[v][v] = c;
        double t[3][3];
        memcpy(t, m, sizeof t);
        matmul(t, rot);                    /* rot ← m · rot */
        memcpy(rot, t, sizeof rot);

        double k = round(vw->angle[a] / 90), res = vw->angle[a] - 90 * k;
        long quarters = (((long)k % 4) + 4) % 4;
        for (long i = 0; i < quarters; i++)
            vw->ops[vw->nops++] = (view_op){ VIEW_QUARTER, (uint8_t)u, (uint8_t)v, 0, NULL };
        if (res != 0) {
            double t2 = -tan(res * MP2_PI / 360), sn = sin(res * MP2_PI / 180);
            vw->ops[vw->nops++] = (view_op){ VIEW_SHEAR, (uint8_t)u, (uint8_t)v, t2, NULL };
            vw->ops[vw->nops++] = (view_op){ VIEW_SHEAR, (uint8_t)v, (uint8_t)u, sn, NULL };
            vw->ops[vw->nops++] = (view_op){ VIEW_SHEAR, (uint8_t)u, (uint8_t)v, t2, NULL };
        }
    }
    MP2_ASSERT(vw->nops <= VIEW_MAX_OPS);
    memcpy(vw->r, rot, sizeof rot);
    /* tables of every shear's shift for coordinates −2N .. 3N, the range lattice points near
     * the cube reach (others are computed) */
    vw->tab_lo = 2 * (int32_t)n;
    vw->tab_len = 5 * (int32_t)n;
    for (int i = 0; i < vw->nops; i++) {
        view_op *o = &vw->ops[i];
        if (o->kind != VIEW_SHEAR) continue;
        o->tab = mp2_malloc((size_t)vw->tab_len * sizeof *o->tab);
        for (int32_t k = 0; k < vw->tab_len; k++)
            o->tab[k] = shear_by(o->coef, k - vw->tab_lo, vw->c);
    }
}

void view_free(view_t *vw)
{
    for (int i = 0; i < vw->nops; i++) {
        free(vw->ops[i].tab);
        vw->ops[i].tab = NULL;
    }
}

int view_parse(const char *s, double ang[3])
{
    double a[3];
    if (mp2_parse_reals(s, 3, a) != 0 || fabs(a[0]) > 1e6 || fabs(a[1]) > 1e6 ||
        fabs(a[2]) > 1e6)
        return mp2_error("--view %s: expected rx,ry,rz, three decimal numbers of degrees "
                         "(|angle| <= 1e6)", s);
    memcpy(ang, a, sizeof a);
    return 0;
}

/* Shift of a shear step for coordinate value q, from the step's table when q is in range. */
static inline int32_t shift(const view_t *vw, const view_op *o, int32_t q)
{
    int32_t k = q + vw->tab_lo;
    if (k >= 0 && k < vw->tab_len)
        return o->tab[k];
    return shear_by(o->coef, q, vw->c);
}

void view_m(const view_t *vw, const int32_t q[3], int32_t out[3])
{
    int32_t p[3] = { q[0], q[1], q[2] };
    int32_t n1 = (int32_t)vw->n - 1;
    for (int i = 0; i < vw->nops; i++) {
        const view_op *o = &vw->ops[i];
        if (o->kind == VIEW_QUARTER) {
            int32_t u = p[o->u];
            p[o->u] = n1 - p[o->v];
            p[o->v] = u;
        } else {
            p[o->u] += shift(vw, o, p[o->v]);
        }
    }
    out[0] = p[0]; out[1] = p[1]; out[2] = p[2];
}

void view_minv_steps(const view_t *vw, int first, int last, int32_t p[3])
{
    int32_t n1 = (int32_t)vw->n - 1;
    for (int i = last; i >= first; i--) {
        const view_op *o = &vw->ops[i];
        if (o->kind == VIEW_QUARTER) {
            int32_t v = p[o->v];
            p[o->v] = n1 - p[o->u];
            p[o->u] = v;
        } else {
            p[o->u] -= shift(vw, o, p[o->v]);
        }
    }
}

void view_minv(const view_t *vw, const int32_t s[3], int32_t out[3])
{
    int32_t p[3] = { s[0], s[1], s[2] };
    view_minv_steps(vw, 0, vw->nops - 1, p);
    out[0] = p[0]; out[1] = p[1]; out[2] = p[2];
}

void view_minv_many(const view_t *vw, int32_t *p[3], uint32_t count)
{
    int32_t n1 = (int32_t)vw->n - 1;
    for (int i = vw->nops - 1; i >= 0; i--) {
        const view_op *o = &vw->ops[i];
        if (o->kind == VIEW_QUARTER) {
            /* (p[u], p[v]) <- (p[v], n1 - p[u]): flip one array, swap the two */
            int32_t *t = p[o->u];
            for (uint32_t k = 0; k < count; k++) t[k] = n1 - t[k];
            p[o->u] = p[o->v];
            p[o->v] = t;
            continue;
        }
        int32_t *pu = p[o->u];
        const int32_t *pv = p[o->v];
        const int32_t *tab = o->tab, lo = vw->tab_lo, len = vw->tab_len;
        for (uint32_t k = 0; k < count; k++) {
            int32_t j = pv[k] + lo;
            pu[k] -= j >= 0 && j < len ? tab[j] : shear_by(o->coef, pv[k], vw->c);
        }
    }
}

void view_tinv(const view_t *vw, const int32_t s[3], double p[3])
{
    double d[3] = { s[0] - vw->c, s[1] - vw->c, s[2] - vw->c };
    for (int i = 0; i < 3; i++)
        p[i] = vw->c + vw->r[0][i] * d[0] + vw->r[1][i] * d[1] + vw->r[2][i] * d[2];
}

void view_measure(const view_t *vw, view_facts *f)
{
    memset(f, 0, sizeof *f);
    int32_t n = (int32_t)vw->n;
    uint64_t inside = 0;
    for (int32_t z = 0; z < n; z++)
        for (int32_t y = 0; y < n; y++)
            for (int32_t x = 0; x < n; x++) {
                int32_t s[3] = { x, y, z }, q[3];
                double p[3];
                view_minv(vw, s, q);
                view_tinv(vw, s, p);
                double e2 = 0, ei = 0;
                for (int a = 0; a < 3; a++) {
                    double d = fabs(p[a] - q[a]);
                    e2 += d * d;
                    if (d > ei) ei = d;
                }
                if (sqrt(e2) > f->ghost) f->ghost = sqrt(e2);
                if (ei > f->ghost_inf) f->ghost_inf = ei;
                if (view_inside(vw->n, q)) {
                    inside++;
                } else {
                    f->margin++;
                    for (int a = 0; a < 3; a++) {
                        int32_t d = q[a] < 0 ? -q[a] : q[a] >= n ? q[a] - n + 1 : 0;
                        if ((uint32_t)d > f->margin_depth) f->margin_depth = (uint32_t)d;
                    }
                }
            }
    f->sent_outside = (uint64_t)n * (uint64_t)n * (uint64_t)n - inside;
    f->ghost_width = f->ghost_inf < 1e-9 ? 0 : (uint32_t)ceil(f->ghost_inf - 1e-9) + 1;
}
