/* Rational Bezier patch algebra (see bezier.h). */
#include "bezier.h"

#include <math.h>
#include <string.h>

/* One de Casteljau pass over n+1 homogeneous points spaced `stride` doubles apart. */
static void casteljau(const double *src, int n, int stride, double t, double *left, double *right,
                      int ostride)
{
    double tmp[4 * 64];
    /* n <= CL_MAX_DEGREE (32) is validated at scene creation; tmp holds 64 points */
    for (int k = 0; k <= n; k++)
        memcpy(tmp + 4 * k, src + (long)k * stride, 4 * sizeof(double));
    if (left)
        memcpy(left, tmp, 4 * sizeof(double));
    if (right)
        memcpy(right + (long)n * ostride, tmp + 4 * n, 4 * sizeof(double));
    for (int r = 1; r <= n; r++) {
        for (int k = 0; k <= n - r; k++)
            for (int c = 0; c < 4; c++)
                tmp[4 * k + c] = (1.0 - t) * tmp[4 * k + c] + t * tmp[4 * (k + 1) + c];
        if (left)
            memcpy(left + (long)r * ostride, tmp, 4 * sizeof(double));
        if (right)
            memcpy(right + (long)(n - r) * ostride, tmp + 4 * (n - r), 4 * sizeof(double));
    }
}

void cl_bez_split_u(const double *cp, int du, int dv, double t, double *left, double *right)
{
    int stride = 4 * (dv + 1);
    for (int j = 0; j <= dv; j++)
        casteljau(cp + 4 * j, du, stride, t, left ? left + 4 * j : 0, right ? right + 4 * j : 0,
                  stride);
}

void cl_bez_split_v(const double *cp, int du, int dv, double t, double *left, double *right)
{
    int stride = 4 * (dv + 1);
    for (int i = 0; i <= du; i++)
        casteljau(cp + (long)i * stride, dv, 4, t, left ? left + (long)i * stride : 0,
                  right ? right + (long)i * stride : 0, 4);
}

/* In place: the control points of the part [a, b] of the curve of n+1 points spaced `stride`
 * doubles apart, each point `len` doubles (a multiple of 4: one homogeneous point, or a whole row
 * of them, i.e. len / 4 curves side by side, which share their de Casteljau steps and run as one
 * loop over contiguous doubles), for `count` such curves `offset` doubles apart: de Casteljau at
 * b keeping the left part (in place, the new point k is the first of level k), then at a/b
 * keeping the right part. Each step is taken for every curve before the next (independent work
 * between the dependent steps). Inlined where n, stride and len are constants (sub_patch_n), the
 * loops unroll into the same operations in the same order. */
static inline __attribute__((always_inline)) void curve_range(double *p, int n, long stride,
                                                              int len, int count, long offset,
                                                              double a, double b)
{
    if (b < 1.0) {
        double s = 1.0 - b;
#pragma GCC unroll 8
        for (int r = 1; r <= n; r++)
            for (int k = n; k >= r; k--)
                for (int c = 0; c < count; c++) {
                    double *q = p + c * offset + k * stride, *q0 = q - stride;
#pragma GCC unroll 16
                    for (int e = 0; e < len; e += 4)
                        cl_bez_lerp4(q + e, q0 + e, q + e, s, b);
                }
    }
    if (a > 0.0 && b > 0.0) {
        double t = a / b, s = 1.0 - t;
#pragma GCC unroll 8
        for (int r = 1; r <= n; r++)
            for (int k = 0; k <= n - r; k++)
                for (int c = 0; c < count; c++) {
                    double *q = p + c * offset + k * stride, *q1 = q + stride;
#pragma GCC unroll 16
                    for (int e = 0; e < len; e += 4)
                        cl_bez_lerp4(q + e, q + e, q1 + e, s, t);
                }
    }
}

/* cl_bez_sub_patch's de Casteljau steps on out (already a copy of the patch). */
static inline __attribute__((always_inline)) void sub_patch_n(double *out, int du, int dv,
                                                              double u0, double u1, double v0,
                                                              double v1)
{
    /* along u: the rows i (each the dv + 1 points of one u-parameter) as one curve of rows */
    if (u0 > 0.0 || u1 < 1.0)
        curve_range(out, du, 4L * (dv + 1), 4 * (dv + 1), 1, 0, u0, u1);
    /* along v: the du + 1 rows, each a curve of points */
    if (v0 > 0.0 || v1 < 1.0)
        curve_range(out, dv, 4, 4, du + 1, 4L * (dv + 1), v0, v1);
}

/* cl_bez_sub_patch's steps, with constant degrees for the bicubic and bilinear patches (most of
 * the scenes' occluders). */
static inline __attribute__((always_inline)) void sub_patch_degrees(double *out, int du, int dv,
                                                                    double u0, double u1,
                                                                    double v0, double v1)
{
    if (du == 3 && dv == 3)
        sub_patch_n(out, 3, 3, u0, u1, v0, v1);
    else if (du == 1 && dv == 1)
        sub_patch_n(out, 1, 1, u0, u1, v0, v1);
    else
        sub_patch_n(out, du, dv, u0, u1, v0, v1);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
/* The same built for AVX2, used where the processor has it: a homogeneous point's four coordinates
 * in one register halve the instructions of the de Casteljau steps, the shadow stage's most
 * frequent arithmetic. The same IEEE operations in the same order (AVX2 brings no fused
 * multiply-add): the same results. */
__attribute__((target("avx2"))) static void sub_patch_avx2(double *out, int du, int dv, double u0,
                                                           double u1, double v0, double v1)
{
    sub_patch_degrees(out, du, dv, u0, u1, v0, v1);
}
#define SUB_PATCH_AVX2 1
#endif

void cl_bez_sub_patch(const double *cp, int du, int dv, double u0, double u1, double v0, double v1,
                      double *out)
{
    int n = 4 * (du + 1) * (dv + 1);
    if (out != cp)
        memcpy(out, cp, n * sizeof(double));
#ifdef SUB_PATCH_AVX2
    if (__builtin_cpu_supports("avx2")) {
        sub_patch_avx2(out, du, dv, u0, u1, v0, v1);
        return;
    }
#endif
    sub_patch_degrees(out, du, dv, u0, u1, v0, v1);
}

/* Homogeneous point and its derivatives along one direction by de Casteljau on n+1 points. */
static void curve_eval(const double *pts, int n, double t, double H[4], double dH[4])
{
    double tmp[4 * 64];
    memcpy(tmp, pts, 4 * (n + 1) * sizeof(double));
    for (int r = 1; r < n; r++)
        for (int k = 0; k <= n - r; k++)
            for (int c = 0; c < 4; c++)
                tmp[4 * k + c] = (1.0 - t) * tmp[4 * k + c] + t * tmp[4 * (k + 1) + c];
    if (n == 0) {
        memcpy(H, tmp, 4 * sizeof(double));
        memset(dH, 0, 4 * sizeof(double));
        return;
    }
    for (int c = 0; c < 4; c++) {
        dH[c] = n * (tmp[4 + c] - tmp[c]);
        H[c] = (1.0 - t) * tmp[c] + t * tmp[4 + c];
    }
}

int cl_bez_eval(const double *cp, int du, int dv, double u, double v, double P[3], double Pu[3],
                double Pv[3])
{
    /* The rational patch of eq. (3) and its derivatives: every row evaluated along v, then the
     * resulting curves along u (de Casteljau on the homogeneous points). */
    double row[4 * 33], drow[4 * 33], H[4], Hu[4], Hv[4], dummy[4];
    for (int i = 0; i <= du; i++)
        curve_eval(cp + 4L * i * (dv + 1), dv, v, row + 4 * i, drow + 4 * i);
    curve_eval(row, du, u, H, Hu);
    curve_eval(drow, du, u, Hv, dummy);
    if (!(H[3] > 0.0) && !(H[3] < 0.0))
        return -1;
    double iw = 1.0 / H[3];
    for (int c = 0; c < 3; c++) {
        P[c] = H[c] * iw;
        /* quotient rule: d(H/w) = (dH - P dw) / w */
        if (Pu)
            Pu[c] = (Hu[c] - P[c] * Hu[3]) * iw;
        if (Pv)
            Pv[c] = (Hv[c] - P[c] * Hv[3]) * iw;
    }
    return 0;
}

/* Unit a x b, or -1 where it is not defined: at a collapsed edge one derivative is rounding noise
 * (shorter than 1e-10 of the patch size) pointing anywhere, so its angle with the other says nothing. */
static int unit_cross(const double a[3], const double b[3], double size, double n[3])
{
    n[0] = a[1] * b[2] - a[2] * b[1];
    n[1] = a[2] * b[0] - a[0] * b[2];
    n[2] = a[0] * b[1] - a[1] * b[0];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    double la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    double lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
    if (!(la > 1e-10 * size) || !(lb > 1e-10 * size) || !(l > 1e-12 * la * lb) || !isfinite(l))
        return -1;
    n[0] /= l, n[1] /= l, n[2] /= l;
    return 0;
}

int cl_bez_frame(const double *cp, int du, int dv, double u, double v, double size, double P[3],
                 double Pu[3], double Pv[3], double N[3])
{
    if (cl_bez_eval(cp, du, dv, u, v, P, Pu, Pv) != 0)
        return -1;
    if (unit_cross(Pu, Pv, size, N) == 0)
        return 0;
    /* A collapsed edge (sphere or cone pole): the normal has a limit, approached by stepping into
     * the patch toward its centre; lengthen the step until the cross product is well defined. */
    double Q[3], Qu[3], Qv[3];
    for (double h = 1e-6; h <= 0.25; h *= 4.0) {
        double uu = u + (0.5 - u) * h * 2.0, vv = v + (0.5 - v) * h * 2.0;
        if (cl_bez_eval(cp, du, dv, uu, vv, Q, Qu, Qv) == 0 && unit_cross(Qu, Qv, size, N) == 0)
            return 0;
    }
    return -1;
}

int cl_bez_normal(const double *cp, int du, int dv, double u, double v, double N[3])
{
    double P[3], Pu[3], Pv[3], lo[3], hi[3];
    cl_bez_bounds(cp, du, dv, lo, hi);
    double size = sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                       (hi[2] - lo[2]) * (hi[2] - lo[2]));
    return cl_bez_frame(cp, du, dv, u, v, size, P, Pu, Pv, N);
}

void cl_bez_bounds(const double *cp, int du, int dv, double lo[3], double hi[3])
{
    int n = (du + 1) * (dv + 1);
    for (int c = 0; c < 3; c++)
        lo[c] = INFINITY, hi[c] = -INFINITY;
    for (int k = 0; k < n; k++)
        for (int c = 0; c < 3; c++) {
            double x = cp[4 * k + c] / cp[4 * k + 3];
            if (x < lo[c])
                lo[c] = x;
            if (x > hi[c])
                hi[c] = x;
        }
}

void cl_bez_plane_values(const double *cp, int du, int dv, const double plane[4], double *d)
{
    int n = (du + 1) * (dv + 1);
    for (int k = 0; k < n; k++)
        d[k] = plane[0] * cp[4 * k] + plane[1] * cp[4 * k + 1] + plane[2] * cp[4 * k + 2] +
               plane[3] * cp[4 * k + 3];
}

int cl_bez_clip_range(const double *d, int du, int dv, int along, double *lo, double *hi)
{
    /* Bezier clipping of d(u, v) = sum W_ij d_ij B_i(u) B_j(v) = 0 (eq. (6)) along one parameter.
     * For each parameter index i the column's min and max bound the hull from below and above;
     * the hull meets zero on [lo, hi] = the extreme crossings of all segments joining a point on or
     * below zero to one on or above zero (the hull's crossings are among them). */
    int n = along == 0 ? du : dv, m = along == 0 ? dv : du;
    double mn[33], mx[33];
    for (int i = 0; i <= n; i++) {
        mn[i] = INFINITY, mx[i] = -INFINITY;
        for (int j = 0; j <= m; j++) {
            double x = along == 0 ? d[i * (dv + 1) + j] : d[j * (dv + 1) + i];
            if (x < mn[i])
                mn[i] = x;
            if (x > mx[i])
                mx[i] = x;
        }
    }
    double a = INFINITY, b = -INFINITY;
    for (int i = 0; i <= n; i++) {
        double ti = n ? (double)i / n : 0.0;
        if (mn[i] <= 0.0 && mx[i] >= 0.0) {
            if (ti < a)
                a = ti;
            if (ti > b)
                b = ti;
        }
        for (int k = 0; k <= n; k++) {
            if (k == i)
                continue;
            double tk = n ? (double)k / n : 0.0;
            /* segments from a negative point at i to a positive point at k: the hull's edges join
             * column extremes, and the upper (max-max) and lower (min-min) ones bound its zero
             * set, so all four pairings are needed (min-max alone lies inside the hull) */
            const double ei[2] = {mn[i], mx[i]}, ek[2] = {mn[k], mx[k]};
            for (int x = 0; x < 2; x++)
                for (int y = 0; y < 2; y++)
                    if (ei[x] < 0.0 && ek[y] > 0.0) {
                        double t = ti + (tk - ti) * (-ei[x]) / (ek[y] - ei[x]);
                        if (t < a)
                            a = t;
                        if (t > b)
                            b = t;
                    }
        }
    }
    if (!(a <= b))
        return 0;
    *lo = a < 0.0 ? 0.0 : a;
    *hi = b > 1.0 ? 1.0 : b;
    return 1;
}

int cl_bez_hull_reach(const double *e, int n, double *lo, double *hi)
{
    /* The part <= 0 of the lower hull spans from the points <= 0 to the crossings of the segments
     * joining one point <= 0 to one > 0; the least (greatest) crossing lies left (right) of its
     * point <= 0, so each side only looks that way. */
    double a = INFINITY, b = -INFINITY, dn = n ? 1.0 / n : 0.0;
    for (int i = 0; i <= n; i++) {
        if (!(e[i] <= 0.0))
            continue;
        double ti = i * dn;
        if (ti < a)
            a = ti;
        if (ti > b)
            b = ti;
        for (int k = 0; k < i; k++)
            if (e[k] > 0.0) {
                double t = ti + (k - i) * dn * (-e[i]) / (e[k] - e[i]);
                if (t < a)
                    a = t;
            }
        for (int k = i + 1; k <= n; k++)
            if (e[k] > 0.0) {
                double t = ti + (k - i) * dn * (-e[i]) / (e[k] - e[i]);
                if (t > b)
                    b = t;
            }
    }
    if (!(a <= b))
        return 0;
    *lo = a < 0.0 ? 0.0 : a;
    *hi = b > 1.0 ? 1.0 : b;
    return 1;
}

int cl_bez_reach(const double *d, int du, int dv, int along, int sign, double *lo, double *hi)
{
    /* e[i] = the column's extreme toward the wanted side, negated for sign > 0 so that the test is
     * always "some hull point <= 0", which the lower hull of (i/n, e[i]) decides. */
    int n = along == 0 ? du : dv, m = along == 0 ? dv : du;
    double e[33];
    for (int i = 0; i <= n; i++) {
        e[i] = INFINITY;
        for (int j = 0; j <= m; j++) {
            double x = along == 0 ? d[i * (dv + 1) + j] : d[j * (dv + 1) + i];
            if (sign > 0)
                x = -x;
            if (x < e[i])
                e[i] = x;
        }
    }
    return cl_bez_hull_reach(e, n, lo, hi);
}
