/* Penumbrae: the light of a row averaged across the tube's apparent width (penumbra.h). */
#include "penumbra.h"

#include "cl_internal.h"
#include "vec3.h"

#include <math.h>
#include <stdlib.h>

#define MAX_STACK 64 /* bisection depth is capped below this */

int cl_penumbra_span(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                     double u[2], double t[2])
{
    /* the one rig validation (rig.c: an orthonormal frame among the rest); a span needs a tube */
    if (!P || !N || !u || !t || !finite3(P) || !finite3(N) || row < 0 ||
        cl_rig_check(rig, row, NULL, 0) != CL_OK || rig->ntubes < 1)
        return CL_ERR_ARG;
    const double *ax = rig->axis, *ac = rig->across, *nm = rig->normal;
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double y = rig->row_offset[row];
    double sa = dot3(o, ac) + y, sn = dot3(o, nm), l = hypot(sa, sn);
    if (rig->kind == CL_SOURCE_TUBE && l > 0.0)
        u[0] = -sn / l, u[1] = sa / l; /* across the line of sight: the strip turned to face P */
    else
        u[0] = 1.0, u[1] = 0.0;        /* a flat strip lies in the C-plane */
    double r = rig->kind == CL_SOURCE_LINE ? 0.0 : rig->radius;
    /* height of the line at offset t above P's tangent plane: h(x) + g t, largest at one end
     * of the row */
    double g = u[0] * dot3(ac, N) + u[1] * dot3(nm, N);
    double h0 = dot3(o, N) + y * dot3(ac, N), ha = dot3(ax, N);
    double h = fmax(h0 + ha * rig->tube_x0[0], h0 + ha * rig->tube_x1[rig->ntubes - 1]);
    double lo = -r, hi = r;
    if (g == 0.0 && h <= 0.0)
        return 0;
    if (g > 0.0)
        lo = fmax(lo, -h / g);
    else if (g < 0.0)
        hi = fmin(hi, -h / g);
    if (!(hi >= lo) || (hi == lo && h + g * lo <= 0.0))
        return 0;
    t[0] = lo, t[1] = hi;
    return 1;
}

typedef struct {
    double a, b, fa[2], fb[2];
    int depth;
} piece;

int cl_penumbra_mean(cl_line_light light, void *ctx, const double t[2], int panels, double tol,
                     const double scale[2], double out[2])
{
    out[0] = out[1] = 0.0;
    double w = t[1] - t[0];
    if (!(w > 0.0))
        return light(ctx, t[0], out); /* a line source: nothing to average */
    panels = panels < 1 ? 1 : panels;
    /* pieces down to tol/8 of the width: below the size the criterion stops at for a step */
    int maxdepth = (int)ceil(log2(8.0 / (tol * panels)));
    maxdepth = maxdepth < 0 ? 0 : maxdepth > MAX_STACK - 2 ? MAX_STACK - 2 : maxdepth;
    piece stack[MAX_STACK];
    double fa[2], a = t[0];
    int rc = light(ctx, a, fa);
    for (int p = 1; rc == CL_OK && p <= panels; p++) {
        /* the last panel ends at the span's end itself: a caller's next span may start there */
        piece first = {a, p == panels ? t[1] : t[0] + w * p / panels, {fa[0], fa[1]}, {0.0, 0.0},
                       0};
        if ((rc = light(ctx, first.b, first.fb)) != CL_OK)
            break;
        int n = 0;
        stack[n++] = first;
        while (n > 0 && rc == CL_OK) {
            piece s = stack[--n];
            double m = 0.5 * (s.a + s.b), fm[2], h = (s.b - s.a) / w;
            if (s.depth > 0 && s.fa[0] == s.fb[0] && s.fa[1] == s.fb[1]) {
                /* a half whose ends see the same light (the same parts: a step's flat side, an
                 * occluder's edge crossing the tubes squarely): flat, without the line at its
                 * middle. What it could miss lies within the half: narrower than half a panel,
                 * which the first panel's midpoint test may miss too */
                for (int k = 0; k < 2; k++)
                    out[k] += s.fa[k] * h;
                continue;
            }
            if ((rc = light(ctx, m, fm)) != CL_OK)
                break;
            int split = 0;
            for (int k = 0; k < 2; k++)
                split |= fabs(fm[k] - 0.5 * (s.fa[k] + s.fb[k])) * h > 0.25 * tol * scale[k];
            if (split && s.depth < maxdepth) {
                stack[n++] = (piece){m, s.b, {fm[0], fm[1]}, {s.fb[0], s.fb[1]}, s.depth + 1};
                stack[n++] = (piece){s.a, m, {s.fa[0], s.fa[1]}, {fm[0], fm[1]}, s.depth + 1};
                continue;
            }
            for (int k = 0; k < 2; k++) /* the trapezoid on both halves */
                out[k] += 0.25 * (s.fa[k] + 2.0 * fm[k] + s.fb[k]) * h;
        }
        a = first.b, fa[0] = first.fb[0], fa[1] = first.fb[1];
    }
    return rc;
}

double cl_track_deviation(const double t[3], const double x[3])
{
    double s = (t[1] - t[0]) / (t[2] - t[0]);
    return (x[1] - ((1.0 - s) * x[0] + s * x[2])) / (4.0 * s * (1.0 - s));
}

double cl_track_end(const double t[3], const double x[3], double s)
{
    double a = s - t[0], m = s - t[1], b = s - t[2];
    return x[0] * m * b / ((t[0] - t[1]) * (t[0] - t[2])) +
           x[1] * a * b / ((t[1] - t[0]) * (t[1] - t[2])) +
           x[2] * a * m / ((t[2] - t[0]) * (t[2] - t[1]));
}

/* erf(b) - erf(a) for a <= b without cancellation in the tails. */
static double erf_mass(double a, double b)
{
    if (a >= 0.0)
        return erfc(a) - erfc(b);
    if (b <= 0.0)
        return erfc(-b) - erfc(-a);
    return erf(b) - erf(a);
}

/* lambda(t) - lambda_R, wrapped to (-pi, pi]. */
static double across_angle(const cl_lobe_across *la, double t)
{
    double d = atan2(la->sn + t * la->u[1], la->sa + t * la->u[0]) - la->lam;
    return d > M_PI ? d - 2.0 * M_PI : d <= -M_PI ? d + 2.0 * M_PI : d;
}

double cl_lobe_across_make(const cl_rig *rig, int32_t row, const double P[3], const double R[3],
                           double n, const double u[2], const double t[2], cl_lobe_across *la)
{
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double ra = dot3(R, rig->across), rn = dot3(R, rig->normal);
    la->sa = dot3(o, rig->across) + rig->row_offset[row], la->sn = dot3(o, rig->normal);
    la->u[0] = u[0], la->u[1] = u[1];
    la->lam = atan2(rn, ra);
    la->k = hypot(ra, rn) * sqrt(0.5 * n);
    la->t[0] = t[0], la->t[1] = t[1];
    la->za = la->k * across_angle(la, t[0]);
    la->zb = la->k * across_angle(la, t[1]);
    double lo = fmin(la->za, la->zb), hi = fmax(la->za, la->zb);
    la->mass = erf_mass(lo, hi);
    if (!(la->mass > 0.0) || !isfinite(la->mass))
        return -1.0;
    double near = lo > 0.0 ? lo : hi < 0.0 ? hi : 0.0, far = fmax(fabs(lo), fabs(hi));
    return expm1((far - near) * (far + near)); /* exp(-near^2) / exp(-far^2) - 1 */
}

double cl_lobe_across_share(const cl_lobe_across *la, double t)
{
    double z = la->k * across_angle(la, t);
    double m = la->zb >= la->za ? erf_mass(la->za, z) : erf_mass(z, la->za);
    return fmin(fmax(m / la->mass, 0.0), 1.0);
}

double cl_lobe_across_offset(const cl_lobe_across *la, double F)
{
    /* z from the span's start with erf mass F * mass, by bisection (erf_mass is monotone in the
     * moving end); then the line whose plane is at lambda_R + z / k */
    if (F <= 0.0 || F >= 1.0)
        return la->t[F <= 0.0 ? 0 : 1]; /* the span's ends themselves (lines taken already) */
    double want = F * la->mass, lo = fmin(la->za, la->zb), hi = fmax(la->za, la->zb);
    int up = la->zb >= la->za;
    for (int it = 0; it < 64 && hi - lo > 1e-15 * (1.0 + fabs(lo)); it++) {
        double z = 0.5 * (lo + hi);
        double m = up ? erf_mass(la->za, z) : erf_mass(z, la->za);
        if ((m < want) == up)
            lo = z;
        else
            hi = z;
    }
    double lam = la->lam + 0.5 * (lo + hi) / la->k, c = cos(lam), s = sin(lam);
    /* (sn + t u1) cos(lam) = (sa + t u0) sin(lam) */
    double t = (la->sa * s - la->sn * c) / (la->u[1] * c - la->u[0] * s);
    return fmin(fmax(t, la->t[0]), la->t[1]);
}

/* The integral of s from 0 to t: with q = rho^2 - r^2 and A = rho r / sqrt(q),
 * s = (rho^2 + sqrt(q) sqrt(A^2 - t^2)) / q, and sqrt(A^2 - t^2) integrates to
 * (t sqrt(A^2 - t^2) + A^2 asin(t / A)) / 2. */
static double end_arc_integral(double rho, double r, double t)
{
    double q = rho * rho - r * r, A = rho * r / sqrt(q);
    t = fmin(fmax(t, -A), A);
    double root = sqrt(fmax(A * A - t * t, 0.0));
    return (rho * rho * t + sqrt(q) * 0.5 * (t * root + A * A * asin(t / A))) / q;
}

static int by_offset(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double cl_end_arc_correction(double rho, double r, const double t[2], double *at, int n)
{
    double w = t[1] - t[0];
    int any = 0;
    for (int i = 0; i < n && !any; i++)
        any = at[2 * i + 1] != 0.0;
    if (!any || !(w > 0.0) || !(rho > r) || !(r > 0.0))
        return 0.0; /* every line sees every tube end (the common case): nothing to correct */
    qsort(at, (size_t)n, 2 * sizeof(double), by_offset);
    double s0 = end_arc_integral(rho, r, t[0]);
    double mean = (end_arc_integral(rho, r, t[1]) - s0) / w, sum = 0.0;
    /* the lines' coefficients, each held from its offset to halfway to its neighbours' (the
     * span's ends: the first and the last line's), times the integral of s - mean there */
    double a = t[0], sa = s0;
    for (int i = 0; i < n; i++) {
        double b = i + 1 < n ? 0.5 * (at[2 * i] + at[2 * i + 2]) : t[1];
        b = fmin(fmax(b, a), t[1]);
        double sb = end_arc_integral(rho, r, b);
        if (at[2 * i + 1] != 0.0)
            sum += at[2 * i + 1] * ((sb - sa) - mean * (b - a));
        a = b, sa = sb;
    }
    return -sum / w;
}
