/*
 * Shadows (sec. 5, eq. (4)-(6)): the parts of a row of tubes visible from a point P, by Bezier
 * clipping of the patches against the scan plane through P and the row's axis in the C-plane
 * coordinate system, cheapest rejection first (pyramid, wedge, quadtree, clipping).
 * The hierarchy, the error of the ends and the tests: docs/algorithms.md, "Shadows".
 */
#include "shadow.h"

#include "bezier.h"
#include "cl_internal.h"
#include "occluders.h"
#include "vec3.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#define MAX_COVER 1024   /* occluded intervals kept per line (more: CL_ERR_LIMIT) */
#define MAX_DEPTH 80     /* clipping/subdivision levels per patch (u and v together) */
/* sub-patches examined on one line (a line of a real scene takes tens): more is a pathological
 * patch (coordinates of 1e15 m beside unit ones, slivers split to the depth limit over and over;
 * a thin rim at tolerance 1e-4 needs more than 20000),
 * refused with CL_ERR_LIMIT instead of walked for minutes */
#define MAX_LINE_NODES 200000
#define NEAR_P 1e-6      /* crossings this close to P (times scene size) are ignored: no acne */
#define NEAR_SELF 1e-5   /* the same for P's own patch, whose P carries the hit's error */
#define FRONT_EPS 1e-9   /* occluders within this (times scene size) of P's tangent plane: none */
#define CLIP_MARGIN 1e-9 /* clipped ranges are widened by this (of the sub-patch) */
#define PARAM_MIN 1e-12  /* narrowest sub-patch kept by clipping (patch parameters) */
#define MAX_CP ((CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1))
/* values per control point (fv[NF k + F_*]): scan-plane distance, the wedge functions z0 X - xa Z
 * and xb Z - z0 X, Z, height above the tangent plane, X */
#define NF 6
enum { F_D, F_W0, F_W1, F_Z, F_H, F_X };

typedef struct {
    double a[3], e;
} plane;

/* min and max of finite values, inlined (libm's fmin/fmax are calls in the hot loops) */
static inline double mind(double a, double b)
{
    return a < b ? a : b;
}

static inline double maxd(double a, double b)
{
    return a > b ? a : b;
}

/* Value of the plane function at a Euclidean point. */
static double pl_at(const plane *p, const double q[3])
{
    return dot3(p->a, q) + p->e;
}

/* Largest value of the plane function over an axis-aligned box. */
static double pl_box_max(const plane *p, const double lo[3], const double hi[3])
{
    double m = p->e;
    for (int c = 0; c < 3; c++)
        m += p->a[c] > 0.0 ? p->a[c] * hi[c] : p->a[c] * lo[c];
    return m;
}

static double pl_box_min(const plane *p, const double lo[3], const double hi[3])
{
    double m = p->e;
    for (int c = 0; c < 3; c++)
        m += p->a[c] > 0.0 ? p->a[c] * lo[c] : p->a[c] * hi[c];
    return m;
}

/* Is the box wholly outside one of the half-spaces pl >= 0? */
static int box_outside(const plane *pl, int npl, const double lo[3], const double hi[3])
{
    for (int k = 0; k < npl; k++)
        if (pl_box_max(pl + k, lo, hi) <= 0.0)
            return 1;
    return 0;
}

/* ------------------------------------------------------------------------------------------ */
/* The occluded part of the line: sorted disjoint intervals of local X. */
typedef struct {
    int n, overflow;
    int full;     /* one interval holds [xa, xb]: the whole line is hidden */
    double xa, xb; /* the line's extent (full is only set once these are) */
    double merge; /* gaps up to this are closed (slivers between neighbouring leaves) */
    double closed[2]; /* the length of the gaps closed so, and the widest of them */
    double lo[MAX_COVER], hi[MAX_COVER];
} cover;

/* Counts a gap of width w that the merge width closes (its length and the widest so far). */
static void gap_closed(cover *cv, double w)
{
    cv->closed[0] += w;
    cv->closed[1] = maxd(cv->closed[1], w);
}

/* Adds to the cover's closed gaps those between the intervals i..j-1 (sorted, disjoint) and
 * [a, b], which one interval is about to replace: walked in the order of their starts. */
static void closed_gaps(cover *cv, int i, int j, double a, double b)
{
    double end = -INFINITY;
    int taken = 0; /* [a, b] walked */
    for (int k = i; k < j || !taken;) {
        double lo, hi;
        if (!taken && (k == j || a <= cv->lo[k]))
            lo = a, hi = b, taken = 1;
        else
            lo = cv->lo[k], hi = cv->hi[k], k++;
        if (end > -INFINITY && lo > end)
            gap_closed(cv, lo - end);
        end = maxd(end, hi);
    }
}

static void cover_add(cover *cv, double a, double b)
{
    if (!(b > a))
        return;
    int i = 0;
    while (i < cv->n && cv->hi[i] < a - cv->merge)
        i++;
    int j = i;
    double a0 = a, b0 = b;
    while (j < cv->n && cv->lo[j] <= b + cv->merge) {
        if (cv->lo[j] < a)
            a = cv->lo[j];
        if (cv->hi[j] > b)
            b = cv->hi[j];
        j++;
    }
    closed_gaps(cv, i, j, a0, b0);
    if (j == i) { /* a new interval at i */
        if (cv->n == MAX_COVER) {
            cv->overflow = 1;
            return;
        }
        memmove(cv->lo + i + 1, cv->lo + i, (size_t)(cv->n - i) * sizeof(double));
        memmove(cv->hi + i + 1, cv->hi + i, (size_t)(cv->n - i) * sizeof(double));
        cv->n++;
    } else if (j > i + 1) { /* intervals i..j-1 become one */
        memmove(cv->lo + i + 1, cv->lo + j, (size_t)(cv->n - j) * sizeof(double));
        memmove(cv->hi + i + 1, cv->hi + j, (size_t)(cv->n - j) * sizeof(double));
        cv->n -= j - i - 1;
    }
    cv->lo[i] = a, cv->hi[i] = b;
    /* the intervals stay apart (each gap wider than merge >= 0), so the line is wholly hidden
     * exactly when one of them holds it: what cover_gap(xa, xb) <= 0 says, in O(1) per test */
    cv->full = cv->full || (a <= cv->xa && b >= cv->xb);
}

/* Length of [lo, hi] not yet occluded. */
static double cover_gap(const cover *cv, double lo, double hi)
{
    double g = 0.0, x = lo;
    for (int i = 0; i < cv->n && x < hi; i++) {
        if (cv->hi[i] <= x)
            continue;
        if (cv->lo[i] >= hi)
            break;
        if (cv->lo[i] > x)
            g += cv->lo[i] - x;
        x = cv->hi[i];
    }
    return x < hi ? g + (hi - x) : g;
}

/* ------------------------------------------------------------------------------------------ */
typedef struct {
    const cl_scene *s;
    const double *P;
    double z0, ys;   /* the line in the C-plane system: Y = ys, Z = z0 */
    double xa, xb;   /* the hull of the row's parts in front of the tangent plane (local X) */
    double tol_x;    /* the tolerance in axis units: tol times the tube length */
    double gain;     /* (z0 + max|X'|): projection gain numerator, divided by Z per sub-patch */
    double ga, gb;   /* N . (T(X) - P) = ga X + gb for the line's point T(X) */
    double front_eps; /* the tangent plane's margin (FRONT_EPS times the scene size) */
    double ns[3];    /* unit normal of the scan plane */
    plane px, pz;    /* X and Z of the C-plane system */
    plane pd;        /* the scan plane, as signed distance (eq. (5)-(6)) */
    plane tri[5];    /* the wedge: X' >= xa, X' <= xb, Z <= z0, front of the tangent plane, Z > 0 */
    cover cv;
    cl_walk_counts walked; /* the sub-patches examined and how they ended (shadow.h) */
    cl_self_hint *hint; /* P's parameters on its own patch, shared by the lines of a point */
    /* CL_SHADOW_PENCIL: the sub-patches that need Bezier clipping wait (up to MAX_DEFER) until
     * every candidate's coarse crossings are in the cover */
    int defer, ndefer;
    struct deferred *deferred;
    double *keep; /* the pool of the deferred sub-patches' values (keep_exam): nkeep of cap used */
    int nkeep, keep_cap;
    int pencil; /* the method is CL_SHADOW_PENCIL (else the reference, CL_SHADOW_CLIP) */
    /* the pair's sector when this line keeps to it (else NULL): the walk clips the candidates
     * (not P's own patch) to its wedge and records where it stops */
    cl_shadow_sector *sec;
    plane wedge[2]; /* its planes (sec->slab) */
    double slope_g;  /* sqrt(z0^2 + ys^2) / z0: a distance from the scan plane in slopes
                      * (sector_slopes) */
    int32_t self_patch, pos; /* P's own patch; the position among the candidates of the patch
                              * walked */
} line_ctx;

/* A sub-patch of the walk: a stored node of the hierarchy (tn >= 0), or the part [u0,u1] x
 * [v0,v1] (patch-local) of the stored node `base` that clipping left (tn = -1). */
typedef struct {
    double u0, u1, v0, v1;
    int depth;
    int32_t tn, base;
    int32_t own; /* clipped to this line's own scan plane below a sub-patch of the pair's
                  * sector (sector_record): walked for this line only */
    int32_t keep; /* its values in the sector's pool (record_keep), or -1 */
} node;

#define MAX_DEFER 256 /* sub-patches deferred per line (more: refined at once) */
/* values kept for them (keep_exam): a bicubic sub-patch takes 16 or 80, one of degree 6 x 10 77
 * or 385 (more: the rest are examined again) */
#define DEFER_KEEP 8192

/* Plane through P from the C-plane-system linear form alpha X + beta Y + gamma Z + c, scaled to
 * unit gradient (so its values are distances). */
static inline __attribute__((always_inline)) plane
local_plane(const cl_rig *rig, const double P[3], double alpha, double beta, double gamma,
            double c)
{
    plane p;
    for (int k = 0; k < 3; k++)
        p.a[k] = alpha * rig->axis[k] + beta * rig->across[k] - gamma * rig->normal[k];
    double l = sqrt(dot3(p.a, p.a)), il = l > 0.0 ? 1.0 / l : 1.0;
    for (int k = 0; k < 3; k++)
        p.a[k] *= il;
    p.e = c * il - dot3(p.a, P);
    return p;
}

/* Clips the segment A + t (B - A), t in [0, 1], to the half-spaces pl >= 0; returns 0 if empty. */
static int clip_segment(const plane *pl, int npl, const double A[3], const double B[3],
                        double *t0, double *t1)
{
    *t0 = 0.0, *t1 = 1.0;
    for (int k = 0; k < npl; k++) {
        double fa = pl_at(pl + k, A), fb = pl_at(pl + k, B);
        if (fa < 0.0 && fb < 0.0)
            return 0;
        if (fa < 0.0)
            *t0 = maxd(*t0, fa / (fa - fb));
        else if (fb < 0.0)
            *t1 = mind(*t1, fa / (fa - fb));
    }
    return *t1 > *t0;
}

/* Where edge e of the sub-patch (0: v = 0, 1: u = 1, 2: v = 1, 3: u = 0, each run from corner e to
 * corner e+1) meets the scan plane, given opposite signs at its ends: Newton's method on the
 * edge's Bezier function d (the sub-patch's homogeneous plane values, whose sign is the
 * distance's; value and derivative by de Casteljau), started at the false position and kept
 * inside the bracket of the sign changes (bisection where a step leaves it), to 1e-12; then the
 * point by de Casteljau. Returns the edge parameter and writes the Euclidean point. Inlined with
 * the edge's degree n a constant (edge_crossing), the loops unroll into straight code whose
 * operations are those of the general case in the same order: the same results. */
static inline __attribute__((always_inline)) double
edge_crossing_n(const double *cp, const double *d, int du, int dv, int e, double Q[3], int n)
{
    /* the edge's k-th control point is idx0 + k step */
    int idx0 = e == 0 ? 0 : e == 1 ? du * (dv + 1) : e == 2 ? du * (dv + 1) + dv : dv;
    int step = e == 0 ? dv + 1 : e == 1 ? 1 : e == 2 ? -(dv + 1) : -1;
    double f[CL_MAX_DEGREE + 1], b[CL_MAX_DEGREE + 1];
#pragma GCC unroll 8
    for (int k = 0; k <= n; k++)
        f[k] = d[idx0 + k * step];
    double t0 = 0.0, t1 = 1.0, t = f[0] != f[n] ? f[0] / (f[0] - f[n]) : 0.5;
    int neg0 = f[0] < 0.0;
    for (int it = 0; it < 60 && n > 0; it++) {
#pragma GCC unroll 8
        for (int k = 0; k <= n; k++) /* a loop, not memcpy: a few doubles, no library call */
            b[k] = f[k];
#pragma GCC unroll 8
        for (int r = 1; r < n; r++)
#pragma GCC unroll 8
            for (int k = 0; k <= n - r; k++)
                b[k] = (1.0 - t) * b[k] + t * b[k + 1];
        double ft = (1.0 - t) * b[0] + t * b[1], dft = n * (b[1] - b[0]);
        if (ft == 0.0)
            break;
        if ((ft < 0.0) == neg0)
            t0 = t;
        else
            t1 = t;
        double step_t = dft != 0.0 ? ft / dft : INFINITY;
        if (fabs(step_t) <= 1e-12)
            break; /* converged (quadratically: t is far closer than the step) */
        t = t - step_t > t0 && t - step_t < t1 ? t - step_t : 0.5 * (t0 + t1);
        if (t1 - t0 <= 1e-12)
            break;
    }
    /* the point by de Casteljau on the edge's homogeneous control points */
    double h[4 * (CL_MAX_DEGREE + 1)];
#pragma GCC unroll 8
    for (int k = 0; k <= n; k++)
        memcpy(h + 4 * k, cp + 4 * (idx0 + k * step), 4 * sizeof(double));
#pragma GCC unroll 8
    for (int r = 1; r <= n; r++)
#pragma GCC unroll 8
        for (int k = 0; k <= n - r; k++)
            cl_bez_lerp4(h + 4 * k, h + 4 * k, h + 4 * (k + 1), 1.0 - t, t);
    for (int m = 0; m < 3; m++)
        Q[m] = h[m] / h[3];
    return t;
}

/* edge_crossing_n for the edge's degree, a constant for the common ones (the scenes' bilinear,
 * biquadratic and bicubic patches, and a CAD part's fillets of degree 6 x 3, 6 x 8, 6 x 10;
 * inlined into node_chords, its one caller). */
#define EDGE_DEGREE(k)                                                                           \
    case k:                                                                                      \
        return edge_crossing_n(cp, d, du, dv, e, Q, k)
static inline __attribute__((always_inline)) double
edge_crossing(const double *cp, const double *d, int du, int dv, int e, double Q[3])
{
    switch (e & 1 ? dv : du) {
        EDGE_DEGREE(1);
        EDGE_DEGREE(2);
        EDGE_DEGREE(3);
        EDGE_DEGREE(6);
        EDGE_DEGREE(8);
        EDGE_DEGREE(10);
    default: /* 1..CL_MAX_DEGREE (the scene's check); the mask shows the compiler n >= 0 */
        return edge_crossing_n(cp, d, du, dv, e, Q, (e & 1 ? dv : du) & 63);
    }
}
#undef EDGE_DEGREE

/* The crossing of the sub-patch with the scan plane as chords: marching squares on the corners
 * says which edges are crossed and how the crossings pair up; each crossing is the edge's true
 * point on the plane (so a chord's ends lie on the occluding curve), each segment clipped to
 * the wedge, projected from P (a straight segment with Z > 0 projects onto the interval between its
 * ends' projections) and kept only where the patch is on its face (trims: tested at the segment's
 * middle). Writes up to 2 intervals of local X to lo/hi and returns their count. */
static int node_chords(line_ctx *c, int p, const node *nd, const double *cp, const double *d,
                       int du, int dv, const double C[4][3], double lo[2], double hi[2])
{
    static const double cu[4] = {0, 1, 1, 0}, cvv[4] = {0, 0, 1, 1};
    double dc[4], Q[4][3], uv[4][2];
    int pos[4], n = 0;
    for (int k = 0; k < 4; k++) {
        dc[k] = pl_at(&c->pd, C[k]);
        pos[k] = dc[k] >= 0.0;
    }
    for (int e = 0; e < 4; e++) {
        int a = e, b = (e + 1) & 3;
        if (pos[a] == pos[b])
            continue;
        double t = edge_crossing(cp, d, du, dv, e, Q[n]);
        uv[n][0] = cu[a] + t * (cu[b] - cu[a]);
        uv[n][1] = cvv[a] + t * (cvv[b] - cvv[a]);
        n++;
    }
    int seg[2][2] = {{0, 1}, {2, 3}}, nseg = n / 2, count = 0;
    if (n == 4) {
        /* saddle: the sign at the centre says which pair of opposite corners is connected */
        double mid = 0.25 * (dc[0] + dc[1] + dc[2] + dc[3]);
        if ((mid >= 0.0) != pos[0]) { /* corners 0 and 2 are cut off: edges (3,0) and (1,2) */
            seg[0][0] = 3, seg[0][1] = 0, seg[1][0] = 1, seg[1][1] = 2;
        }
    }
    for (int k = 0; k < nseg; k++) {
        const double *A = Q[seg[k][0]], *B = Q[seg[k][1]];
        double t0, t1;
        if (!clip_segment(c->tri, 5, A, B, &t0, &t1))
            continue;
        double tm = 0.5 * (t0 + t1);
        double su = uv[seg[k][0]][0] + tm * (uv[seg[k][1]][0] - uv[seg[k][0]][0]);
        double sv = uv[seg[k][0]][1] + tm * (uv[seg[k][1]][1] - uv[seg[k][0]][1]);
        if (!cl_occ_in_trim(c->s, c->s->occ, c->s->occ->node + nd->base, p,
                            nd->u0 + su * (nd->u1 - nd->u0), nd->v0 + sv * (nd->v1 - nd->v0)))
            continue;
        double x[2];
        for (int m = 0; m < 2; m++) {
            double t = m ? t1 : t0, q[3];
            for (int i = 0; i < 3; i++)
                q[i] = A[i] + t * (B[i] - A[i]);
            x[m] = c->z0 * pl_at(&c->px, q) / pl_at(&c->pz, q);
        }
        lo[count] = maxd(mind(x[0], x[1]), c->xa), hi[count] = mind(maxd(x[0], x[1]), c->xb);
        count += hi[count] > lo[count];
    }
    return count;
}

/* Sine of the elevation of the line's point X above P's tangent plane. */
static double elevation(const line_ctx *c, double X)
{
    return (c->ga * X + c->gb) / sqrt(X * X + c->ys * c->ys + c->z0 * c->z0);
}

/* Bounds over a sub-patch's hull cut by the scan plane: of the wedge functions z0 X - xa Z
 * (X' >= xa) and xb Z - z0 X (X' <= xb), of Z, of the height above the tangent plane H, and the
 * projection's range where Z > 0. */
typedef struct {
    double m0, m1, zmin, zmax, hmin, hmax, xlo, xhi;
    /* where xlo and xhi are reached: at weight t[s] of control point b[s] on the segment from
     * control point a[s] (s = 0: xlo, 1: xhi); reach_uv turns it into parameters when a split
     * needs them (seldom, so not per sub-patch) */
    int a[2], b[2];
    double t[2];
} cut_bounds;

/* A sub-patch of patch p whose chords (nch of them, projected to [alo, ahi]) leave more than
 * tol_x of its cut's projected range [lo, hi] open: Bezier clipping refines it, in the pencil
 * method only once every candidate's coarser crossings are in the cover, which often hides that
 * open part by then. With it, what its examination found that the cover does not change (its
 * control points cp and their scan-plane values d, corners C, the cut's bounds cb, the acne
 * bound sine and the tests on its chords), so that the second pass decides from those instead
 * of examining it again (resume); d is NULL where the line's pool had no room for them
 * (keep_exam): then it is examined again. */
typedef struct deferred {
    node nd;
    int p;
    double near, lo, hi, alo[2], ahi[2];
    int nch;
    int rec, pos; /* its record in the sector (sector_record), or -1; its patch's position */
    const double *cp, *d;
    double C[4][3], zmin, sine;
    cut_bounds cb;
    int flat, simple, inside;
} deferred;

/* Where (in the sub-patch's parameters) a bound of the cut's x' range is reached: at weight t
 * of control point b on the segment from control point a (indices), estimated from their Greville
 * abscissae (i / du, j / dv). */
static void reach_uv(int du, int dv, int a, int b, double t, double uv[2])
{
    uv[0] = du ? ((1.0 - t) * (a / (dv + 1)) + t * (b / (dv + 1))) / du : 0.0;
    uv[1] = dv ? ((1.0 - t) * (a % (dv + 1)) + t * (b % (dv + 1))) / dv : 0.0;
}

/* Bounds u[0] >= the least and u[1] <= the greatest x / z over the pairs (a, b) of values
 * xn[a] + xp[b] and zn[a] + zp[b] (z > 0): two steps of Dinkelbach's iteration for fractional
 * programs from the first pair's value. From a pair's value lambda, the pair that minimises
 * (maximises) x - lambda z, found for a and b separately, has a value at least as extreme, and
 * the steps converge fast to the extreme; each bound is a pair's value, so it is safe at any
 * step. */
static void pair_range(const double *xn, const double *zn, int nn, const double *xp,
                       const double *zp, int np, double u[2])
{
    u[0] = u[1] = (xn[0] + xp[0]) / (zn[0] + zp[0]);
    for (int it = 0; it < 2; it++) {
        int al = 0, ah = 0, bl = 0, bh = 0;
        double gal = INFINITY, gah = -INFINITY, gbl = INFINITY, gbh = -INFINITY;
        for (int k = 0; k < nn; k++) {
            double gl = xn[k] - u[0] * zn[k], gh = xn[k] - u[1] * zn[k];
            al = gl < gal ? k : al, gal = mind(gal, gl);
            ah = gh > gah ? k : ah, gah = maxd(gah, gh);
        }
        for (int k = 0; k < np; k++) {
            double gl = xp[k] - u[0] * zp[k], gh = xp[k] - u[1] * zp[k];
            bl = gl < gbl ? k : bl, gbl = mind(gbl, gl);
            bh = gh > gbh ? k : bh, gbh = maxd(gbh, gh);
        }
        u[0] = mind(u[0], (xn[al] + xp[bl]) / (zn[al] + zp[bl]));
        u[1] = maxd(u[1], (xn[ah] + xp[bh]) / (zn[ah] + zp[bh]));
    }
}

/* The projection's range alone over the cut of the hull (as cut_hull), for a hull wholly
 * between P and the row in front of the tangent plane (Z > 0 everywhere). The least and greatest
 * X / Z are kept as fractions (numerator, positive denominator) and compared crosswise, so that
 * only the two winners are divided.
 * Only the few pairs whose vertex can come near a winner go through that chain of dependent
 * comparisons. With each point's X and Z divided by its distance |D| to the plane (hats), the
 * vertex of pair (a, b) is (X^a + X^b) / (Z^a + Z^b), at most lambda exactly when (X^a - lambda
 * Z^a) + (X^b - lambda Z^b) <= 0: one sum per pair, and one per row against the row's least
 * second term. pair_range gives U, the value of a pair, at least the least vertex; with m = 1e-9
 * of a bound R of |X / Z| over the hull (these values' rounding is a few 1e-16 R), a pair failing
 * the test at U + m has its vertex above U + m / 2 and never beats, crosswise, a running bound
 * at most U + m / 4. Skipping it changes the running bound only while that is above U + m / 4:
 * a pair beating one skipped bound but not the other run's bound lies within rounding of both.
 * U's own pair, never skipped, then replaces both, and from there the runs hold the same bound.
 * So the winners are unchanged, bit for bit (the greatest alike); with a value not finite (the
 * rounding's bound unknown) every pair is compared. */
static void cut_projection(const line_ctx *c, const double *fv, int du, int dv, cut_bounds *cb)
{
    int nn = 0, np = 0, ncp = (du + 1) * (dv + 1), nk[MAX_CP], pk[MAX_CP];
    int alo = 0, blo = 0, ahi = 0, bhi = 0;
    double tlo = 0.0, thi = 0.0, nlo = 1.0, dlo = 0.0, nhi = -1.0, dhi = 0.0; /* +-infinity */
    /* the hats below (n) and above (p) the plane, the range of |X|, Z and |D| off the plane, and
     * a sum that is finite only if every X and Z is */
    double xn[MAX_CP], zn[MAX_CP], xp[MAX_CP], zp[MAX_CP], xmax = 0.0, zlo = INFINITY;
    double zhi = 0.0, admin = INFINITY, admax = 0.0, sum = 0.0;
    for (int k = 0; k < ncp; k++) {
        const double *f = fv + NF * k;
        double ad = fabs(f[F_D]);
        xmax = maxd(xmax, fabs(f[F_X])), zlo = mind(zlo, f[F_Z]), zhi = maxd(zhi, f[F_Z]);
        sum += f[F_X] + f[F_Z];
        if (f[F_D] < 0.0 || f[F_D] > 0.0) {
            double w = 1.0 / ad;
            admin = mind(admin, ad), admax = maxd(admax, ad);
            if (f[F_D] < 0.0)
                xn[nn] = f[F_X] * w, zn[nn] = f[F_Z] * w, nk[nn++] = k;
            else
                xp[np] = f[F_X] * w, zp[np] = f[F_Z] * w, pk[np++] = k;
        } else {
            if (f[F_X] * dlo < nlo * f[F_Z])
                nlo = f[F_X], dlo = f[F_Z], alo = blo = k, tlo = 0.0;
            if (f[F_X] * dhi > nhi * f[F_Z])
                nhi = f[F_X], dhi = f[F_Z], ahi = bhi = k, thi = 0.0;
        }
    }
    /* The tests' terms at the two thresholds (pairs with gl + hl > 0 and gh + hh < 0 are
     * skipped), the least hl and the greatest hh. The filter needs each value in [2^-200, 2^200]
     * (|X| below it, |D| off the plane in it), where no product of the comparisons overflows and
     * underflow moves a ratio by 2^-270 at most; else every pair is kept. The margin m from the
     * bound R = xmax / zlo of |X / Z|, with an absolute part for underflow. */
    double gl[MAX_CP], gh[MAX_CP], hl[MAX_CP], hh[MAX_CP], hlmin = 0.0, hhmax = 0.0;
    int every = !(sum - sum == 0.0 && xmax <= 0x1p200 && zlo >= 0x1p-200 && zhi <= 0x1p200 &&
                  admin >= 0x1p-200 && admax <= 0x1p200) || nn == 0 || np == 0;
    if (every) {
        for (int a = 0; a < nn; a++)
            gl[a] = -INFINITY, gh[a] = INFINITY;
        for (int b = 0; b < np; b++)
            hl[b] = hh[b] = 0.0;
    } else {
        double u[2], m = 1e-9 * xmax / zlo + 0x1p-200;
        pair_range(xn, zn, nn, xp, zp, np, u);
        double ul = u[0] + m, uh = u[1] - m;
        hlmin = INFINITY, hhmax = -INFINITY;
        for (int a = 0; a < nn; a++)
            gl[a] = xn[a] - ul * zn[a], gh[a] = xn[a] - uh * zn[a];
        for (int b = 0; b < np; b++) {
            hl[b] = xp[b] - ul * zp[b], hh[b] = xp[b] - uh * zp[b];
            hlmin = mind(hlmin, hl[b]), hhmax = maxd(hhmax, hh[b]);
        }
    }
    int plo = -1, phi = -1; /* the winning pairs a * np + b (-1: none) */
    for (int a = 0; a < nn; a++) {
        if (!(gl[a] + hlmin <= 0.0) & !(gh[a] + hhmax >= 0.0))
            continue; /* no vertex of this row near either winner */
        const double *fa = fv + NF * nk[a];
        for (int b = 0; b < np; b++) {
            if (!(gl[a] + hl[b] <= 0.0) & !(gh[a] + hh[b] >= 0.0))
                continue;
            /* X / Z at the vertex: the weights' common factor cancels */
            const double *fb = fv + NF * pk[b];
            double ta = fb[F_D], tb = -fa[F_D];
            double X = fa[F_X] * ta + fb[F_X] * tb, Z = fa[F_Z] * ta + fb[F_Z] * tb;
            int l = X * dlo < nlo * Z, h = X * dhi > nhi * Z; /* selects, not branches */
            nlo = l ? X : nlo, dlo = l ? Z : dlo, plo = l ? a * np + b : plo;
            nhi = h ? X : nhi, dhi = h ? Z : dhi, phi = h ? a * np + b : phi;
        }
    }
    if (plo >= 0) {
        const double *fa = fv + NF * nk[plo / np], *fb = fv + NF * pk[plo % np];
        alo = nk[plo / np], blo = pk[plo % np], tlo = -fa[F_D] / (fb[F_D] - fa[F_D]);
    }
    if (phi >= 0) {
        const double *fa = fv + NF * nk[phi / np], *fb = fv + NF * pk[phi % np];
        ahi = nk[phi / np], bhi = pk[phi % np], thi = -fa[F_D] / (fb[F_D] - fa[F_D]);
    }
    cb->xlo = c->z0 * nlo / dlo, cb->xhi = c->z0 * nhi / dhi;
    cb->a[0] = alo, cb->b[0] = blo, cb->t[0] = tlo;
    cb->a[1] = ahi, cb->b[1] = bhi, cb->t[1] = thi;
}

/* Above this many control points (a bicubic has 16) the projection's range over the cut is taken
 * from the convex hull of the control points seen from P (cut_projection_hull), in O(n log n),
 * instead of from every pair across the scan plane, O(n^2): a CAD part's fillets convert to
 * patches of degree 6 x 10, whose 77 control points make some 1400 pairs. */
#define HULL_CUT_MIN 17

/* A control point seen from P in the plane of (X / Z, d / Z): the projection along the row and
 * the scan plane's distance over Z. */
typedef struct {
    double x, y;
    int k;
} seen;

static int seen_before(const seen *p, const seen *q)
{
    return p->x < q->x || (p->x == q->x && p->y < q->y);
}

/* Sorts the n points by x, then y, stably: a sub-patch's control points come nearly in order
 * along the row in one of the net's directions (taken in the net's order, or backwards where x
 * falls along it), so in a few runs (a row of the net each), which a natural merge sort joins in
 * O(n log runs); no library call per comparison. Stable, as an insertion sort of the same
 * sequence: points of equal x and y keep their order (the hull then keeps the same one). */
static void sort_seen(seen *pt, int n)
{
    if (n > 1 && pt[n - 1].x < pt[0].x)
        for (int i = 0, j = n - 1; i < j; i++, j--) {
            seen t = pt[i];
            pt[i] = pt[j], pt[j] = t;
        }
    seen tmp[MAX_CP], *src = pt, *dst = tmp;
    /* the runs, start[r] .. start[r + 1] - 1: ascending, or strictly descending and reversed
     * (no two of its points equal, so the order of equal points stays that of the sequence) */
    int start[MAX_CP + 1], nr = 0;
    for (int i = 0; i < n;) {
        int j = i + 1;
        if (j < n && seen_before(pt + j, pt + i)) {
            while (j < n && seen_before(pt + j, pt + j - 1))
                j++;
            for (int a = i, b = j - 1; a < b; a++, b--) {
                seen t = pt[a];
                pt[a] = pt[b], pt[b] = t;
            }
        } else {
            while (j < n && !seen_before(pt + j, pt + j - 1))
                j++;
        }
        start[nr++] = i, i = j;
    }
    start[nr] = n;
    while (nr > 1) {
        int k = 0;
        for (int r = 0; r < nr; r += 2) {
            int i = start[r], b = start[r + 1], e = start[r + 2 <= nr ? r + 2 : nr], j = b;
            int o = i;
            while (i < b && j < e) /* the left run's point first unless strictly after */
                dst[o++] = seen_before(src + j, src + i) ? src[j++] : src[i++];
            while (i < b)
                dst[o++] = src[i++];
            while (j < e)
                dst[o++] = src[j++];
            start[k++] = start[r];
        }
        start[k] = n, nr = k;
        seen *t = src;
        src = dst, dst = t;
    }
    if (src != pt)
        memcpy(pt, src, (size_t)n * sizeof *pt);
}

/* cut_projection for many control points. The central projection from P, q -> (X / Z, d / Z),
 * is projective with Z > 0 over the hull (all X, Z and d vanish at P), so it maps the hull of the
 * control points onto the convex hull of their images and the scan plane d = 0 onto the line
 * y = 0: the range of X / Z over the cut is where that hull meets y = 0, at two of its edges (or
 * vertices on the line). The hull by Andrew's monotone chain; each crossing is then computed from
 * its two control points exactly as cut_projection computes a pair's, so that the bound is the
 * same up to the rounding of which pair attains it. */
static void cut_projection_hull(const line_ctx *c, const double *fv, int ncp, cut_bounds *cb)
{
    seen pt[MAX_CP];
    int h[2 * MAX_CP + 1], m = 0;
    for (int k = 0; k < ncp; k++) {
        const double *f = fv + NF * k;
        pt[k] = (seen){f[F_X] / f[F_Z], f[F_D] / f[F_Z], k};
    }
    sort_seen(pt, ncp);
    /* the lower chain left to right, then the upper one back: counter-clockwise, h[m-1] = h[0];
     * the chain's points' coordinates kept beside their indices (hx, hy), read without going
     * through pt */
    double hx[2 * MAX_CP + 1], hy[2 * MAX_CP + 1];
    for (int pass = 0; pass < 2; pass++) {
        int base = m;
        for (int i = 0; i < ncp; i++) {
            int j = pass ? ncp - 1 - i : i;
            double qx = pt[j].x, qy = pt[j].y;
            while (m >= base + 2) {
                double ax = hx[m - 2], ay = hy[m - 2];
                if ((hx[m - 1] - ax) * (qy - ay) - (hy[m - 1] - ay) * (qx - ax) > 0.0)
                    break;
                m--;
            }
            h[m] = j, hx[m] = qx, hy[m] = qy, m++;
        }
        m--; /* each chain's last point starts the other */
    }
    double nlo = 1.0, dlo = 0.0, nhi = -1.0, dhi = 0.0; /* +-infinity, as fractions */
    int alo = 0, blo = 0, ahi = 0, bhi = 0;
    double tlo = 0.0, thi = 0.0;
    for (int i = 0; i < m; i++) { /* vertex i and the edge from it to the next */
        int ka = pt[h[i]].k;
        const double *fa = fv + NF * ka;
        if (fa[F_D] == 0.0) { /* a vertex on the plane */
            if (fa[F_X] * dlo < nlo * fa[F_Z])
                nlo = fa[F_X], dlo = fa[F_Z], alo = blo = ka, tlo = 0.0;
            if (fa[F_X] * dhi > nhi * fa[F_Z])
                nhi = fa[F_X], dhi = fa[F_Z], ahi = bhi = ka, thi = 0.0;
            continue;
        }
        int kb = pt[h[(i + 1) % m]].k;
        const double *fb = fv + NF * kb;
        if (!((fa[F_D] < 0.0 && fb[F_D] > 0.0) || (fa[F_D] > 0.0 && fb[F_D] < 0.0)))
            continue;
        if (fa[F_D] > 0.0) { /* below first, as cut_projection's pairs */
            const double *ft = fa;
            int kt = ka;
            fa = fb, ka = kb, fb = ft, kb = kt;
        }
        double ta = fb[F_D], tb = -fa[F_D];
        double X = fa[F_X] * ta + fb[F_X] * tb, Z = fa[F_Z] * ta + fb[F_Z] * tb;
        double t = -fa[F_D] / (fb[F_D] - fa[F_D]);
        if (X * dlo < nlo * Z)
            nlo = X, dlo = Z, alo = ka, blo = kb, tlo = t;
        if (X * dhi > nhi * Z)
            nhi = X, dhi = Z, ahi = ka, bhi = kb, thi = t;
    }
    cb->xlo = c->z0 * nlo / dlo, cb->xhi = c->z0 * nhi / dhi;
    cb->a[0] = alo, cb->b[0] = blo, cb->t[0] = tlo;
    cb->a[1] = ahi, cb->b[1] = bhi, cb->t[1] = thi;
}

/* The pairs' part of cut_hull: over the vertices of the cut where the segment from control point
 * nk[a] (below the scan plane) to pk[b] (above) meets it, the greatest wedge functions, the range
 * of Z and H and the least and greatest projection where Z > 0 (with the pair and weight where
 * each is reached: the first pair in the order a, then b, that reaches it), taken on from the
 * on-plane points' bounds in cb. */
static void cut_pairs(const line_ctx *c, const double *fv, const int *nk, int nn, const int *pk,
                      int np, cut_bounds *cb)
{
    for (int a = 0; a < nn; a++) {
        const double *fa = fv + NF * nk[a];
        for (int b = 0; b < np; b++) {
            /* the vertex at t = da / (da - db): value (fa db - fb da) / (db - da) */
            const double *fb = fv + NF * pk[b];
            double r = 1.0 / (fb[F_D] - fa[F_D]), ta = fb[F_D] * r, tb = -fa[F_D] * r;
            double Z = fa[F_Z] * ta + fb[F_Z] * tb, H = fa[F_H] * ta + fb[F_H] * tb;
            cb->m0 = maxd(cb->m0, fa[F_W0] * ta + fb[F_W0] * tb);
            cb->m1 = maxd(cb->m1, fa[F_W1] * ta + fb[F_W1] * tb);
            cb->zmin = mind(cb->zmin, Z), cb->zmax = maxd(cb->zmax, Z);
            cb->hmin = mind(cb->hmin, H), cb->hmax = maxd(cb->hmax, H);
            if (Z > 0.0) {
                double xp = c->z0 * (fa[F_X] * ta + fb[F_X] * tb) / Z;
                if (xp < cb->xlo)
                    cb->xlo = xp, cb->a[0] = nk[a], cb->b[0] = pk[b], cb->t[0] = tb;
                if (xp > cb->xhi)
                    cb->xhi = xp, cb->a[1] = nk[a], cb->b[1] = pk[b], cb->t[1] = tb;
            }
        }
    }
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
/* cut_pairs four pairs at a time (four points above the plane against one below), built for AVX2
 * and used where the processor has it and every value is finite and in [2^-200, 2^200] (|D|, off
 * the plane) or below 2^200 (the others): then no pair's value is a NaN (its weights lie in
 * [0, 1]; a projection over Z = 0 is masked), where the running comparisons would depend on their
 * order. Each pair's values are cut_pairs' operations in its order (AVX2 brings no fused
 * multiply-add), so they are the same; the extremes of a set of numbers do not depend on the
 * order they are taken in (the one exception: which zero, -0 or +0, is kept where both occur,
 * which only comparisons and sums with other terms then see); and each lane keeps the first pair
 * in the loop's order to reach its extreme of the projection, the lanes' earliest being the
 * first of all. The points above go in columns padded to a multiple of 4 with copies of the last
 * one (the same values and pair). */
__attribute__((target("avx2"))) static void cut_pairs_avx2(const line_ctx *c, const double *fv,
                                                           const int *nk, int nn, const int *pk,
                                                           int np, cut_bounds *cb)
{
    int n4 = (np + 3) & ~3;
    double col[7][MAX_CP + 3];
    for (int b = 0; b < n4; b++) {
        int j = b < np ? b : np - 1;
        const double *f = fv + NF * pk[j];
        col[0][b] = f[F_D], col[1][b] = f[F_Z], col[2][b] = f[F_H], col[3][b] = f[F_W0];
        col[4][b] = f[F_W1], col[5][b] = f[F_X], col[6][b] = j;
    }
    __m256d m0 = _mm256_set1_pd(cb->m0), m1 = _mm256_set1_pd(cb->m1);
    __m256d zl = _mm256_set1_pd(cb->zmin), zh = _mm256_set1_pd(cb->zmax);
    __m256d hl = _mm256_set1_pd(cb->hmin), hh = _mm256_set1_pd(cb->hmax);
    __m256d xl = _mm256_set1_pd(cb->xlo), xh = _mm256_set1_pd(cb->xhi);
    __m256d il = _mm256_set1_pd(-1.0), ih = _mm256_set1_pd(-1.0); /* -1: the on-plane bound */
    const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd();
    const __m256d z0 = _mm256_set1_pd(c->z0);
    for (int a = 0; a < nn; a++) {
        const double *fa = fv + NF * nk[a];
        const __m256d ad = _mm256_set1_pd(fa[F_D]), nad = _mm256_set1_pd(-fa[F_D]);
        const __m256d az = _mm256_set1_pd(fa[F_Z]), ah = _mm256_set1_pd(fa[F_H]);
        const __m256d aw0 = _mm256_set1_pd(fa[F_W0]), aw1 = _mm256_set1_pd(fa[F_W1]);
        const __m256d ax = _mm256_set1_pd(fa[F_X]), row = _mm256_set1_pd((double)a * np);
        for (int b = 0; b < n4; b += 4) {
            __m256d bd = _mm256_loadu_pd(col[0] + b);
            __m256d r = _mm256_div_pd(one, _mm256_sub_pd(bd, ad));
            __m256d ta = _mm256_mul_pd(bd, r), tb = _mm256_mul_pd(nad, r);
            __m256d Z = _mm256_add_pd(_mm256_mul_pd(az, ta),
                                      _mm256_mul_pd(_mm256_loadu_pd(col[1] + b), tb));
            __m256d H = _mm256_add_pd(_mm256_mul_pd(ah, ta),
                                      _mm256_mul_pd(_mm256_loadu_pd(col[2] + b), tb));
            m0 = _mm256_max_pd(m0, _mm256_add_pd(_mm256_mul_pd(aw0, ta),
                                                 _mm256_mul_pd(_mm256_loadu_pd(col[3] + b), tb)));
            m1 = _mm256_max_pd(m1, _mm256_add_pd(_mm256_mul_pd(aw1, ta),
                                                 _mm256_mul_pd(_mm256_loadu_pd(col[4] + b), tb)));
            zl = _mm256_min_pd(zl, Z), zh = _mm256_max_pd(zh, Z);
            hl = _mm256_min_pd(hl, H), hh = _mm256_max_pd(hh, H);
            __m256d X = _mm256_add_pd(_mm256_mul_pd(ax, ta),
                                      _mm256_mul_pd(_mm256_loadu_pd(col[5] + b), tb));
            __m256d xp = _mm256_div_pd(_mm256_mul_pd(z0, X), Z);
            __m256d pos = _mm256_cmp_pd(Z, zero, _CMP_GT_OQ);
            __m256d lo = _mm256_and_pd(pos, _mm256_cmp_pd(xp, xl, _CMP_LT_OQ));
            __m256d hi = _mm256_and_pd(pos, _mm256_cmp_pd(xp, xh, _CMP_GT_OQ));
            __m256d idx = _mm256_add_pd(row, _mm256_loadu_pd(col[6] + b));
            xl = _mm256_blendv_pd(xl, xp, lo), il = _mm256_blendv_pd(il, idx, lo);
            xh = _mm256_blendv_pd(xh, xp, hi), ih = _mm256_blendv_pd(ih, idx, hi);
        }
    }
    double v[10][4];
    _mm256_storeu_pd(v[0], m0), _mm256_storeu_pd(v[1], m1), _mm256_storeu_pd(v[2], zl);
    _mm256_storeu_pd(v[3], zh), _mm256_storeu_pd(v[4], hl), _mm256_storeu_pd(v[5], hh);
    _mm256_storeu_pd(v[6], xl), _mm256_storeu_pd(v[7], il), _mm256_storeu_pd(v[8], xh);
    _mm256_storeu_pd(v[9], ih);
    double bl = -1.0, bh = -1.0;
    for (int l = 0; l < 4; l++) {
        cb->m0 = maxd(cb->m0, v[0][l]), cb->m1 = maxd(cb->m1, v[1][l]);
        cb->zmin = mind(cb->zmin, v[2][l]), cb->zmax = maxd(cb->zmax, v[3][l]);
        cb->hmin = mind(cb->hmin, v[4][l]), cb->hmax = maxd(cb->hmax, v[5][l]);
        /* the least (greatest) projection, reached first: the lowest pair index among equals */
        if (v[7][l] >= 0.0 && (v[6][l] < cb->xlo || (v[6][l] == cb->xlo && v[7][l] < bl)))
            cb->xlo = v[6][l], bl = v[7][l];
        if (v[9][l] >= 0.0 && (v[8][l] > cb->xhi || (v[8][l] == cb->xhi && v[9][l] < bh)))
            cb->xhi = v[8][l], bh = v[9][l];
    }
    double pick[2] = {bl, bh};
    for (int s = 0; s < 2; s++) {
        if (pick[s] < 0.0)
            continue; /* kept from the on-plane points */
        int a = (int)pick[s] / np, b = (int)pick[s] % np;
        const double *fa = fv + NF * nk[a], *fb = fv + NF * pk[b];
        double r = 1.0 / (fb[F_D] - fa[F_D]);
        cb->a[s] = nk[a], cb->b[s] = pk[b], cb->t[s] = -fa[F_D] * r;
    }
}
#define CUT_PAIRS_AVX2 1
#endif

/* The crossing lies in the hull of the control points cut by the scan plane: a polygon whose
 * vertices are where the segments joining control points of opposite sides meet the plane (and
 * the points on it). Over it the wedge functions, Z and H (affine: interpolated at the vertices)
 * and the projection x' = z0 X / Z (linear-fractional, so extreme at vertices too) are bounded
 * much more tightly than over the whole hull, whose bounds cb holds on entry. When the whole hull
 * lies between P and the row, in front of the tangent plane, the cut's wedge bounds would only
 * decide what its projection's range decides, and the hull's Z and H bounds (looser) keep the
 * flat and acne tests on the safe side: only the projection's range is taken over the cut. */
static void cut_hull(const line_ctx *c, const double *fv, int du, int dv, cut_bounds *cb)
{
    if (cb->zmin > c->front_eps && cb->zmax < c->z0 && cb->hmin > 0.0) {
        int ncp = (du + 1) * (dv + 1);
        if (ncp >= HULL_CUT_MIN)
            cut_projection_hull(c, fv, ncp, cb);
        else
            cut_projection(c, fv, du, dv, cb);
        return;
    }
    int nn = 0, np = 0, ncp = (du + 1) * (dv + 1), nk[MAX_CP], pk[MAX_CP];
    cut_bounds q = {-INFINITY, -INFINITY, INFINITY, -INFINITY, INFINITY, -INFINITY, INFINITY,
                    -INFINITY, {0, 0}, {0, 0}, {0.0, 0.0}};
    /* cut_pairs_avx2's range: every value finite, none too large, no distance too small */
    int moderate = 1;
    for (int k = 0; k < ncp; k++) {
        const double *f = fv + NF * k;
        double ad = fabs(f[F_D]);
        moderate &= (ad == 0.0 || (ad >= 0x1p-200 && ad <= 0x1p200)) &&
                    fabs(f[F_W0]) <= 0x1p200 && fabs(f[F_W1]) <= 0x1p200 &&
                    fabs(f[F_Z]) <= 0x1p200 && fabs(f[F_H]) <= 0x1p200 &&
                    fabs(f[F_X]) <= 0x1p200;
        if (f[F_D] < 0.0) {
            nk[nn++] = k; /* below the plane */
        } else if (f[F_D] > 0.0) {
            pk[np++] = k; /* above */
        } else { /* on the plane: a vertex itself */
            q.m0 = maxd(q.m0, f[F_W0]), q.m1 = maxd(q.m1, f[F_W1]);
            q.zmin = mind(q.zmin, f[F_Z]), q.zmax = maxd(q.zmax, f[F_Z]);
            q.hmin = mind(q.hmin, f[F_H]), q.hmax = maxd(q.hmax, f[F_H]);
            if (f[F_Z] > 0.0) {
                double xp = c->z0 * f[F_X] / f[F_Z];
                if (xp < q.xlo)
                    q.xlo = xp, q.a[0] = q.b[0] = k, q.t[0] = 0.0;
                if (xp > q.xhi)
                    q.xhi = xp, q.a[1] = q.b[1] = k, q.t[1] = 0.0;
            }
        }
    }
#ifdef CUT_PAIRS_AVX2
    if (moderate && nn > 0 && np > 0 && __builtin_cpu_supports("avx2"))
        cut_pairs_avx2(c, fv, nk, nn, pk, np, &q);
    else
#endif
        cut_pairs(c, fv, nk, nn, pk, np, &q);
    *cb = q;
}

/* Where on [lo, hi] the elevation sine equals s, by bisection (elevation increasing from lo to
 * hi when up, else decreasing). */
static double elevation_cross(const line_ctx *c, double lo, double hi, double s, int up)
{
    for (int it = 0; it < 60 && hi - lo > 1e-3 * c->tol_x; it++) {
        double m = 0.5 * (lo + hi);
        if ((elevation(c, m) <= s) == up)
            lo = m;
        else
            hi = m;
    }
    return 0.5 * (lo + hi);
}

/* The open (not yet hidden) length of the parts of [lo, hi] seen from P at an elevation sine of at
 * most s. Along the row the elevation is quasi-concave (its sine is N.(T - P) / |T - P|, linear
 * over convex): it rises to a single maximum, at X = ga (ys^2 + z0^2) / gb when gb > 0, at an end
 * otherwise; the low parts are the two ends of [lo, hi] on either side of it. */
static double low_open(const line_ctx *c, double lo, double hi, double s)
{
    double c2 = c->ys * c->ys + c->z0 * c->z0;
    double xm = c->gb > 0.0 ? c->ga * c2 / c->gb : c->ga > 0.0 ? hi : lo;
    xm = mind(maxd(xm, lo), hi);
    double open = 0.0;
    if (elevation(c, lo) <= s)
        open += cover_gap(&c->cv, lo,
                          elevation(c, xm) <= s ? xm : elevation_cross(c, lo, xm, s, 1));
    if (elevation(c, hi) <= s && xm < hi)
        open += cover_gap(&c->cv, elevation(c, xm) <= s ? xm : elevation_cross(c, xm, hi, s, 0),
                          hi);
    return open;
}

/* Bezier clipping (Nishita, Sederberg, Kakimoto 1990) of the plane values d in both directions:
 * the parameter ranges where the hull of the points (i/du, d[i][j]) (and of (j/dv, d[i][j]))
 * meets zero, i.e. where its lower boundary is <= 0 and its upper one >= 0: each from the rows'
 * (columns') extremes, taken in one pass for both directions. Returns 0 if the hull misses zero. */
static int clip_ranges(const double *d, int du, int dv, double r[4])
{
    double umin[CL_MAX_DEGREE + 1], umax[CL_MAX_DEGREE + 1];
    double vmin[CL_MAX_DEGREE + 1], vmax[CL_MAX_DEGREE + 1];
    for (int j = 0; j <= dv; j++)
        vmin[j] = INFINITY, vmax[j] = INFINITY;
    for (int i = 0; i <= du; i++) {
        umin[i] = umax[i] = INFINITY;
        for (int j = 0; j <= dv; j++) {
            double x = d[i * (dv + 1) + j];
            umin[i] = mind(umin[i], x), umax[i] = mind(umax[i], -x);
            vmin[j] = mind(vmin[j], x), vmax[j] = mind(vmax[j], -x);
        }
    }
    double a[2], b[2], e[2];
    if (!cl_bez_hull_reach(umin, du, a, a + 1) || !cl_bez_hull_reach(umax, du, b, b + 1) ||
        !cl_bez_hull_reach(vmin, dv, e, e + 1))
        return 0;
    r[0] = maxd(a[0], b[0]), r[1] = mind(a[1], b[1]);
    if (!cl_bez_hull_reach(vmax, dv, a, a + 1))
        return 0;
    r[2] = maxd(e[0], a[0]), r[3] = mind(e[1], a[1]);
    return r[1] >= r[0] && r[3] >= r[2];
}

/* Widens [*a, *b] (inside [lo, hi]) to at least PARAM_MIN. */
static void widen(double *a, double *b, double lo, double hi)
{
    if (*b - *a >= PARAM_MIN)
        return;
    double m = 0.5 * (*a + *b);
    *a = maxd(lo, m - 0.5 * PARAM_MIN), *b = mind(hi, m + 0.5 * PARAM_MIN);
}

/* Does the scan plane cross the sub-patch's boundary twice at most? Each edge's control polygon
 * (values d, homogeneous, signed as the distance) changes sign at most once, so each edge has at
 * most one root (variation diminishing), and two edges are crossed, or none: the crossing curve
 * then joins those two boundary points inside the sub-patch (its other parts are closed loops),
 * so their chord's projection is occluded; it never leaves the sub-patch between them. A value 0
 * counts as positive, as in node_chords (the plane moved by an infinitesimal, whose crossing
 * tends to this one): an edge lying in the plane is then a side of the crossing, not a cause for
 * refining along it. */
static int simple_crossing(const double *d, int du, int dv)
{
    int total = 0;
    for (int e = 0; e < 4; e++) {
        int n = e & 1 ? dv : du, changes = 0;
        double prev = 0.0;
        for (int k = 0; k <= n; k++) {
            int idx = e == 0 ? k * (dv + 1) : e == 1 ? du * (dv + 1) + k
                    : e == 2 ? (du - k) * (dv + 1) + dv : dv - k;
            changes += k > 0 && (d[idx] < 0.0) != (prev < 0.0);
            prev = d[idx];
        }
        if (changes > 1)
            return 0;
        total += changes;
    }
    return total <= 2;
}

/* Is the box wholly within distance r of P? */
static int box_near(const double P[3], const double lo[3], const double hi[3], double r)
{
    double d2 = 0.0;
    for (int m = 0; m < 3; m++) {
        double a = lo[m] - P[m], b = hi[m] - P[m];
        d2 += maxd(a * a, b * b);
    }
    return d2 <= r * r;
}

/* The range of the projection x' = z0 X / Z over a box with Z > 0 (linear-fractional, so extreme
 * at its corners), clamped to [xa, xb]. Returns 0 if Z <= 0 somewhere in the box. The planes'
 * terms at both ends of each axis are taken once; a corner's X and Z are then pl_at's sums in
 * its order (the same values). */
static int box_projection(const line_ctx *c, const double lo[3], const double hi[3], double *a,
                          double *b)
{
    double xl = INFINITY, xh = -INFINITY, tx[3][2], tz[3][2];
    for (int m = 0; m < 3; m++) {
        tx[m][0] = c->px.a[m] * lo[m], tx[m][1] = c->px.a[m] * hi[m];
        tz[m][0] = c->pz.a[m] * lo[m], tz[m][1] = c->pz.a[m] * hi[m];
    }
    for (int k = 0; k < 8; k++) {
        int i = k & 1, j = k >> 1 & 1, l = k >> 2;
        double Z = tz[0][i] + tz[1][j] + tz[2][l] + c->pz.e;
        if (!(Z > 0.0))
            return 0;
        double x = c->z0 * (tx[0][i] + tx[1][j] + tx[2][l] + c->px.e) / Z;
        xl = mind(xl, x), xh = maxd(xh, x);
    }
    *a = maxd(xl, c->xa), *b = mind(xh, c->xb);
    return 1;
}

/* Does the box of stored node tn lie wholly between P and the row (Z above the front margin,
 * below the row's Z) in front of P's tangent plane? Writes its least Z to *zb. */
static int box_inside(const line_ctx *c, const cl_occ_node *tn, double *zb)
{
    *zb = pl_box_min(&c->pz, tn->lo, tn->hi);
    return *zb > c->front_eps && pl_box_min(c->tri + 2, tn->lo, tn->hi) > 0.0 &&
           pl_box_min(c->tri + 3, tn->lo, tn->hi) > 0.0;
}

/* A stored node flat enough for this line, seen from P: its crossing with the scan plane is
 * taken from the corners' quadrilateral (marching squares on the corners' sides, each crossing
 * interpolated along the straight edge), projected from P and added to the occluded set. Flat
 * enough: the surface lies within `flat` of the corners' bilinear patch, whose crossing lies within
 * its twist (part of `flat`) of those chords, so the true crossing is within 2 flat / sin(theta)
 * of them in the scan plane (theta the angle between the node and the scan plane); projected from
 * P that moves x' by at most (z0 + |x'|) / Z times as much, to be kept below a quarter of tol_x.
 * Only for a node wholly between P and the row, in front of the tangent plane, with Z > 0
 * (its box), on its face, whose crossing joins the chord's ends inside it (simple_crossing: one
 * that leaves through an edge and comes back, along a rim nearly in the scan plane, hides a
 * window less than its chord, however flat the node); [bl, bh] is its box's projection. Node tn
 * of patch p. Returns 1 if done. */
static int flat_chords(line_ctx *c, int p, const cl_occ_node *tn, double bl, double bh)
{
    double zb;
    if (!box_inside(c, tn, &zb))
        return 0;
    double x[3] = {tn->n[1] * c->ns[2] - tn->n[2] * c->ns[1],
                   tn->n[2] * c->ns[0] - tn->n[0] * c->ns[2],
                   tn->n[0] * c->ns[1] - tn->n[1] * c->ns[0]};
    double sin_t = sqrt(dot3(x, x));
    double gain = c->z0 + maxd(fabs(bl), fabs(bh));
    if (!(2.0 * tn->flat * gain <= 0.25 * c->tol_x * sin_t * zb))
        return 0;
    int du = c->s->degree[2 * p], dv = c->s->degree[2 * p + 1];
    const double *cp = c->s->occ->cp + 4 * tn->cp;
    double d[MAX_CP];
    for (int k = 0; k < (du + 1) * (dv + 1); k++)
        d[k] = dot3(c->pd.a, cp + 4 * k) + c->pd.e * cp[4 * k + 3];
    if (!simple_crossing(d, du, dv))
        return 0;
    double dc[4], Q[4][3];
    int pos[4], n = 0;
    for (int k = 0; k < 4; k++) {
        dc[k] = pl_at(&c->pd, tn->C[k]);
        pos[k] = dc[k] >= 0.0;
    }
    for (int e = 0; e < 4; e++) {
        int a = e, b = (e + 1) & 3;
        if (pos[a] == pos[b])
            continue;
        double t = dc[a] / (dc[a] - dc[b]);
        for (int m = 0; m < 3; m++)
            Q[n][m] = tn->C[a][m] + t * (tn->C[b][m] - tn->C[a][m]);
        n++;
    }
    int seg[2][2] = {{0, 1}, {2, 3}};
    if (n == 4) {
        /* saddle: the sign at the centre says which pair of opposite corners is connected */
        double mid = 0.25 * (dc[0] + dc[1] + dc[2] + dc[3]);
        if ((mid >= 0.0) != pos[0])
            seg[0][0] = 3, seg[0][1] = 0, seg[1][0] = 1, seg[1][1] = 2;
    }
    for (int k = 0; k < n / 2; k++) {
        double xs[2];
        for (int m = 0; m < 2; m++) {
            const double *q = Q[seg[k][m]];
            xs[m] = c->z0 * pl_at(&c->px, q) / pl_at(&c->pz, q);
        }
        cover_add(&c->cv, maxd(mind(xs[0], xs[1]), c->xa), mind(maxd(xs[0], xs[1]), c->xb));
    }
    return 1;
}

/* An elevation bound from P's side: the sub-patch lies in the hull of its control points E_k, so
 * in the cone of apex P spanned by w_k = E_k - P. If every w_k is within the angle acos(cs) of
 * one direction (cs > 0), a point q = P + sum l_k w_k (l_k >= 0) of the cone has |q - P| >=
 * cs sum l_k |w_k| and N.(q - P) <= m sum l_k |w_k|, m the largest N.w_k / |w_k|: its elevation
 * sine above P's tangent plane is at most m / cs. Useful where P is (next to) a corner of the
 * sub-patch, as on its own patch split at P; returns 1 (no bound) otherwise. fv holds the
 * tangent-plane heights minus the front margin (fv[NF k + F_H]). */
static double cone_sine(const line_ctx *c, const double *cp, int ncp, const double *fv)
{
    double dir[3] = {0.0, 0.0, 0.0}, w[MAX_CP][3], len[MAX_CP], m = -INFINITY;
    double tiny = 1e-12 * c->s->size;
    for (int k = 0; k < ncp; k++) {
        const double *h = cp + 4 * k;
        double l2 = 0.0;
        for (int i = 0; i < 3; i++) {
            w[k][i] = h[i] / h[3] - c->P[i];
            l2 += w[k][i] * w[k][i];
        }
        len[k] = sqrt(l2);
        if (!(len[k] > tiny))
            continue; /* the apex itself */
        for (int i = 0; i < 3; i++)
            dir[i] += w[k][i] / len[k];
        m = maxd(m, (fv[NF * k + F_H] + c->front_eps) / len[k]);
    }
    double ld = sqrt(dot3(dir, dir)), cs = INFINITY;
    if (!(ld > 0.0))
        return 1.0;
    for (int k = 0; k < ncp; k++)
        if (len[k] > tiny)
            cs = mind(cs, dot3(w[k], dir) / (ld * len[k]));
    if (!(cs > 0.05))
        return 1.0;
    return m <= 0.0 ? m : m / cs;
}

/* P's parameters on its own patch (the patch's control points cp): Gauss-Newton on |S - P|^2
 * from the nearest of a 3 x 3 grid of starts. Returns 1 and writes uv if S(uv) is within
 * 1e-9 times the scene size of P, else 0. */
static int self_params(const line_ctx *c, const double *cp, int du, int dv, double uv[2])
{
    double best = INFINITY, S[3], Su[3], Sv[3];
    uv[0] = uv[1] = 0.5;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double u = 0.25 + 0.25 * i, v = 0.25 + 0.25 * j, d2 = 0.0;
            if (cl_bez_eval(cp, du, dv, u, v, S, NULL, NULL))
                return 0;
            for (int m = 0; m < 3; m++)
                d2 += (S[m] - c->P[m]) * (S[m] - c->P[m]);
            if (d2 < best)
                best = d2, uv[0] = u, uv[1] = v;
        }
    for (int it = 0; it < 30; it++) {
        if (cl_bez_eval(cp, du, dv, uv[0], uv[1], S, Su, Sv))
            return 0;
        double r[3] = {c->P[0] - S[0], c->P[1] - S[1], c->P[2] - S[2]};
        if (sqrt(dot3(r, r)) <= 1e-9 * c->s->size)
            return 1;
        double a = dot3(Su, Su), b = dot3(Su, Sv), e = dot3(Sv, Sv);
        double det = a * e - b * b, gu = dot3(Su, r), gv = dot3(Sv, r);
        if (!(det > 0.0) || !isfinite(det))
            return 0;
        uv[0] = mind(1.0, maxd(0.0, uv[0] + (e * gu - b * gv) / det));
        uv[1] = mind(1.0, maxd(0.0, uv[1] + (a * gv - b * gu) / det));
    }
    return 0;
}

/* The bounds of part q of P's own patch (the patch's control points cp; buf and fv are scratch):
 * its control points as patch_occlusion takes them from the patch, their box, their greatest
 * height above P's tangent plane and cone_sine's bound of their elevation. */
static void quarter_bounds(const line_ctx *c, const double *cp, int du, int dv, double *buf,
                           double *fv, cl_self_quarter *q)
{
    int ncp = (du + 1) * (dv + 1);
    cl_bez_sub_patch(cp, du, dv, q->u0, q->u1, q->v0, q->v1, buf);
    q->hmax = -INFINITY;
    for (int m = 0; m < 3; m++)
        q->lo[m] = INFINITY, q->hi[m] = -INFINITY;
    for (int k = 0; k < ncp; k++) {
        const double *h = buf + 4 * k;
        double iw = 1.0 / h[3], E[3] = {h[0] * iw, h[1] * iw, h[2] * iw};
        for (int m = 0; m < 3; m++)
            q->lo[m] = mind(q->lo[m], E[m]), q->hi[m] = maxd(q->hi[m], E[m]);
        fv[NF * k + F_H] = pl_at(c->tri + 3, E);
        q->hmax = maxd(q->hmax, fv[NF * k + F_H]);
    }
    q->sine = cone_sine(c, buf, ncp, fv);
}

/* Does patch p reach into the pyramid faces fence (nf of them)? Down its stored hierarchy: a node
 * whose box lies outside one face is out, and so is a leaf all of whose control points do (its
 * sub-patch lies in their hull: positive weights). */
static int hierarchy_meets(const cl_scene *s, const plane *fence, int nf, int p)
{
    const cl_occluders *T = s->occ;
    if (T->root[p] < 0)
        return 0; /* trimmed away entirely */
    int ncp = (s->degree[2 * p] + 1) * (s->degree[2 * p + 1] + 1);
    int32_t stack[4 * CL_OCC_MAX_LEVEL + 4];
    int top = 0;
    stack[top++] = T->root[p];
    while (top > 0) {
        const cl_occ_node *tn = T->node + stack[--top];
        if (box_outside(fence, nf, tn->lo, tn->hi))
            continue;
        if (tn->nchild > 0) {
            if (top + tn->nchild > (int)(sizeof stack / sizeof *stack))
                return 1; /* not a quadtree: kept */
            for (int q = 0; q < tn->nchild; q++)
                stack[top++] = tn->child + q;
            continue;
        }
        const double *cp = T->cp + 4 * tn->cp;
        int out = 0;
        for (int k = 0; k < nf && !out; k++) {
            out = 1;
            for (int i = 0; i < ncp && out; i++) /* homogeneous: the sign of pl_at times w */
                out = fence[k].a[0] * cp[4 * i] + fence[k].a[1] * cp[4 * i + 1] +
                          fence[k].a[2] * cp[4 * i + 2] + fence[k].e * cp[4 * i + 3] <=
                      0.0;
        }
        if (!out)
            return 1;
    }
    return 0;
}

/* Does part q of P's own patch surely hide nothing of this line that is still open? When its
 * control points lie below the tangent plane, on one side of the scan plane or outside the wedge,
 * or when what it could hide (seen no higher than its elevation bound) is below tol_x: what
 * patch_occlusion would find from its control points. */
static int quarter_settled(const line_ctx *c, const cl_self_quarter *q)
{
    if (q->hmax <= 0.0 || pl_box_min(&c->pd, q->lo, q->hi) > 0.0 ||
        pl_box_max(&c->pd, q->lo, q->hi) < 0.0 || box_outside(c->tri, 4, q->lo, q->hi))
        return 1;
    return q->sine < 1.0 && low_open(c, c->xa, c->xb, q->sine) <= c->tol_x;
}

/* The per-control-point values of a sub-patch (control points cp) for walk: d[k] the homogeneous
 * scan-plane values, fv the values NF per point (F_*), and over the hull the greatest wedge
 * functions m0, m1 and the range of Z and of H. Returns 0 when every d[k] has one sign: the hull
 * is on one side of the scan plane (fv and the bounds are then left unset unless `all`). The
 * line's planes are read into locals first, which the compiler may keep in registers (the stores
 * to fv cannot change them), with the same operations as pl_at's. xzh (may be NULL): each control
 * point's 1 / w, X, Z and H, which do not depend on the line: read from it when `known`, else
 * written to it as they are found. */
static inline int hull_values(const line_ctx *c, const double *cp, int ncp, double *d,
                              double *fv, int all, double *xzh, int known, double *m0,
                              double *m1, double *zlo, double *zhi, double *hlo, double *hhi)
{
    const plane pd = c->pd, px = c->px, pz = c->pz, ph = c->tri[3];
    const double z0 = c->z0, xa = c->xa, xb = c->xb;
    double dmin = INFINITY, dmax = -INFINITY;
    for (int k = 0; k < ncp; k++) {
        const double *h = cp + 4 * k;
        d[k] = dot3(pd.a, h) + pd.e * h[3];
        dmin = mind(dmin, d[k]), dmax = maxd(dmax, d[k]);
    }
    int crosses = !(dmin > 0.0 || dmax < 0.0);
    if (!crosses && !all)
        return 0;
    double a0 = -INFINITY, a1 = -INFINITY, zl = INFINITY, zh = -INFINITY, hl = INFINITY;
    double hh = -INFINITY;
    for (int k = 0; k < ncp; k++) {
        double iw, X, Z, H, *f = fv + NF * k;
        if (known) {
            iw = xzh[4 * k], X = xzh[4 * k + 1], Z = xzh[4 * k + 2], H = xzh[4 * k + 3];
        } else {
            const double *h = cp + 4 * k;
            iw = 1.0 / h[3];
            double E[3] = {h[0] * iw, h[1] * iw, h[2] * iw};
            X = pl_at(&px, E), Z = pl_at(&pz, E), H = pl_at(&ph, E);
            if (xzh)
                xzh[4 * k] = iw, xzh[4 * k + 1] = X, xzh[4 * k + 2] = Z, xzh[4 * k + 3] = H;
        }
        f[F_D] = d[k] * iw, f[F_X] = X, f[F_Z] = Z, f[F_H] = H;
        f[F_W0] = z0 * X - xa * Z, f[F_W1] = xb * Z - z0 * X;
        a0 = maxd(a0, f[F_W0]), a1 = maxd(a1, f[F_W1]);
        zl = mind(zl, Z), zh = maxd(zh, Z);
        hl = mind(hl, f[F_H]), hh = maxd(hh, f[F_H]);
    }
    *m0 = a0, *m1 = a1, *zlo = zl, *zhi = zh, *hlo = hl, *hhi = hh;
    return crosses;
}

/* ------------------------------------------------------------------------------------------ */
/* The sector of a (point, row) pair (shadow.h): the wedge of its lines' scan planes, and the
 * sub-patches where the last line's walk stopped. */
#define SECTOR_MARGIN 1e-9 /* the wedge's planes widened by this (relative): rounding */
/* and its upper plane by this much of its width more: halving a sub-patch clipped to a
 * symmetric wedge would put an edge on the middle line's plane (exactly so for a flat face
 * along the rows), where rounding can lose the crossing between the sub-patches on either
 * side */
#define SECTOR_SKEW 1e-6
/* A sub-patch of the sector whose projection from P spans less than this many tol_x is refined
 * by each line with its own scan plane (below it, what the lines need differs: the ends of their
 * own hidden parts) */
#define SECTOR_OWN 16.0

void cl_shadow_sector_init(cl_shadow_sector *sec, const double u[2], const double t[2])
{
    sec->state = t[1] > t[0] ? 0 : -1; /* a line source is its one line: nothing to share */
    sec->u[0] = u[0], sec->u[1] = u[1], sec->t[0] = t[0], sec->t[1] = t[1];
    sec->reuse = 1;
    sec->n = sec->nnext = sec->npool = 0;
}

/* Does the walk of patch p keep to the sector (clip to its wedge, record where it stops)? P's
 * own patch does not: its walk starts from the parts around P that each line tests anew. */
static int keeps_sector(const line_ctx *c, int p)
{
    return c->sec && p != c->self_patch;
}

/* The range of slopes s0 + g D / Z of points at distances D from the line's scan plane and Z
 * whose D / Z lie in [lo, hi] (sector_slopes), widened for rounding (they are compared with
 * other lines' slopes). */
static void slope_range(const line_ctx *c, double lo, double hi, double *smin, double *smax)
{
    double g = c->slope_g, s0 = c->ys / c->z0;
    double m = SECTOR_MARGIN * (fabs(s0) + fabs(g * lo) + fabs(g * hi) + 1.0);
    *smin = s0 + g * lo - m, *smax = s0 + g * hi + m;
}

/* Records that the walk of patch p took sub-patch nd, as where the pair's next line starts
 * (sector_unrecord when it is split further, sector_culled or sector_slopes narrow the lines it
 * concerns). Returns its index, or -1 (not recorded). */
static int sector_record(line_ctx *c, int p, const node *nd)
{
    cl_shadow_sector *sec = c->sec;
    if (!keeps_sector(c, p) || sec->state != 1 || nd->own)
        return -1;
    if (sec->nnext == CL_SECTOR_NODES) {
        sec->state = -1; /* too many to keep: the pair's next lines walk on their own */
        return -1;
    }
    sec->next[sec->nnext] = (cl_sector_node){nd->u0, nd->u1, nd->v0, nd->v1, -INFINITY, INFINITY,
                                             nd->depth, nd->tn, nd->base, c->pos, nd->keep};
    return sec->nnext++;
}

static void sector_unrecord(line_ctx *c, int r);

/* The layout of a sector sub-patch's values in the pool (ncp control points): each control
 * point's 1 / w, X, Z and H; cone_sine's bound and whether no trim curve crosses it (1, 0; NaN
 * and -1: not found yet); for one clipped from a stored node (own), also its corners and control
 * points. */
#define KEEP_MISC(ncp) (4 * (ncp))
#define KEEP_C(ncp) (4 * (ncp) + 2)
#define KEEP_CP(ncp) (4 * (ncp) + 14)

/* Room in the sector's pool for the values of record rec's sub-patch nd (ncp control points,
 * own or stored), which the pair's later lines then read (node.keep, cl_sector_node.keep); NULL
 * when it is not a record or the pool is full. */
static double *record_keep(line_ctx *c, int rec, node *nd, int ncp, int own)
{
    cl_shadow_sector *sec = c->sec;
    if (rec < 0 || !sec->reuse)
        return NULL;
    int need = own ? KEEP_CP(ncp) + 4 * ncp : KEEP_C(ncp);
    if (sec->npool + need > CL_SECTOR_POOL)
        return NULL;
    double *kv = sec->pool + sec->npool;
    kv[KEEP_MISC(ncp)] = NAN, kv[KEEP_MISC(ncp) + 1] = -1.0;
    nd->keep = sec->next[rec].keep = sec->npool;
    sec->npool += need;
    return kv;
}

/* The stored node of record r, box [lo, hi], hides nothing from this line by its box. Outside
 * the pair's wedge (beyond either plane, behind P's tangent plane or P) it hides nothing from
 * any line of the pair: dropped. Wholly on one side of this line's scan plane, it lies on that
 * side of every line's plane beyond this one's (the slopes Y / Z of its points with Z > 0 are all
 * below this line's, or all above): the lines it still concerns are narrowed to the other side. */
static void sector_culled(line_ctx *c, int r, const double lo[3], const double hi[3])
{
    if (r < 0 || c->sec->state != 1)
        return;
    cl_sector_node *q = c->sec->next + r;
    double s0 = c->ys / c->z0, m = SECTOR_MARGIN * (fabs(s0) + 1.0);
    if (box_outside(c->wedge, 2, lo, hi) || box_outside(c->tri + 3, 2, lo, hi))
        sector_unrecord(c, r);
    else if (pl_box_max(&c->pd, lo, hi) < 0.0)
        q->smax = mind(q->smax, s0 + m);
    else if (pl_box_min(&c->pd, lo, hi) > 0.0)
        q->smin = maxd(q->smin, s0 - m);
}

/* The range of slopes Y / Z (C-plane system) of the control points of the sub-patch of record r,
 * all with Z > 0, from their scan-plane distances and Z (fv, as the walk finds them): the scan
 * plane of slope r is z0 Y - ys Z = 0 scaled to unit gradient, so a point at distance D from it
 * has slope ys / z0 + D sqrt(z0^2 + ys^2) / (z0 Z). A line whose slope is outside the range has
 * the hull on one side of its plane where Z > 0: the sub-patch hides nothing from it, which the
 * pair's next lines then see without its control points (sector_lines). */
static void sector_slopes(line_ctx *c, int r, const double *fv, int ncp)
{
    double lo = INFINITY, hi = -INFINITY;
    for (int k = 0; k < ncp; k++) {
        double q = fv[NF * k + F_D] / fv[NF * k + F_Z];
        lo = mind(lo, q), hi = maxd(hi, q);
    }
    slope_range(c, lo, hi, &c->sec->next[r].smin, &c->sec->next[r].smax);
}

/* The record r (sector_record) is replaced by the sub-patches it was split into (or dropped). */
static void sector_unrecord(line_ctx *c, int r)
{
    if (r < 0 || c->sec->state != 1)
        return;
    if (r == c->sec->nnext - 1)
        c->sec->nnext--;
    else
        c->sec->next[r].depth = -1; /* removed by sector_keep */
}

/* Bezier clipping to the sector's wedge (instead of the line's own scan plane, so that what is
 * clipped away hides nothing from any line of the pair): the parameter ranges where the hulls of
 * both bounding planes' values may be >= 0, in both directions. Returns 0 if the hull misses the
 * wedge. */
static int wedge_ranges(const line_ctx *c, const double *cp, int du, int dv, double r[4])
{
    double d[MAX_CP], lo, hi;
    int ncp = (du + 1) * (dv + 1);
    r[0] = r[2] = 0.0, r[1] = r[3] = 1.0;
    for (int k = 0; k < 2; k++) {
        cl_bez_plane_values(cp, du, dv, c->sec->slab[k], d);
        int inside = 1; /* every control point on the plane's inner side (not a NaN) */
        for (int q = 0; q < ncp; q++)
            inside &= d[q] >= 0.0;
        for (int along = 0; along < 2; along++) {
            if (inside) {
                /* cl_bez_reach's answer then, without its hull: the whole range, from its first
                 * abscissa 0 to its last, n (1 / n) */
                int n = along ? dv : du;
                lo = 0.0, hi = mind(1.0, n * (1.0 / n));
            } else if (!cl_bez_reach(d, du, dv, along, 1, &lo, &hi))
                return 0;
            r[2 * along] = maxd(r[2 * along], lo), r[2 * along + 1] = mind(r[2 * along + 1], hi);
        }
    }
    return r[1] >= r[0] && r[3] >= r[2];
}

/* Depth first: at most 3 siblings wait per stored level, 1 per clipping level. */
#define WALK_CAP (3 * CL_OCC_MAX_LEVEL + MAX_DEPTH + 8)

static void walk(line_ctx *c, int p, double near, node *stack, int top);

/* Does the pencil method examine the stored inner node tn (a patch's root, a node of its first
 * level) of patch p, before its children, as any sub-patch is examined? Its chords settle it by
 * the tests of a leaf's (settled: its crossing joins two points of its edges inside the wedge and
 * leaves at most tol_x of its hull's projected range open once they are in), one examination
 * where its crossing runs through several leaves (a shadow's middle, where the other chords cover
 * what its hull adds); where they do not, the examination was spent and its children are walked
 * (split). So only a node they can settle: no trim curve across it, its box wholly between P and
 * the row in front of the tangent plane (what `inside` asks of its hull), and within INNER_FLAT of
 * its size of its corners' bilinear patch (one that turns further, as a quarter of a teapot's
 * body, has a hull reaching far beyond its chords). And only one of few control points (below
 * HULL_CUT_MIN): an examination of many costs several of a bicubic's, and a CAD part's
 * high-degree fillets turn too far for their inner nodes' crossings to join two edges. Which
 * nodes are examined changes the cost only, never what settles a node. The clip method, the
 * reference, walks from the leaves. */
#define INNER_FLAT 0.1 /* of the sum of its box's sides */
static int inner_exam(const line_ctx *c, int p, const cl_occ_node *tn)
{
    double zb;
    return c->pencil && !tn->trimmed &&
           (c->s->degree[2 * p] + 1) * (c->s->degree[2 * p + 1] + 1) < HULL_CUT_MIN &&
           box_inside(c, tn, &zb) &&
           tn->flat <= INNER_FLAT * (tn->hi[0] - tn->lo[0] + tn->hi[1] - tn->lo[1] +
                                     tn->hi[2] - tn->lo[2]);
}

/* Splits the stored node nd (record rec) as stored: its children go on the stack (*top of them,
 * capacity WALK_CAP), their boxes tested when they are taken. */
static void stored_children(line_ctx *c, const node *nd, int rec, node *stack, int *top)
{
    const cl_occ_node *tn = c->s->occ->node + nd->tn;
    int q = 0;
    for (; q < tn->nchild && *top < WALK_CAP; q++) {
        const cl_occ_node *ch = c->s->occ->node + tn->child + q;
        stack[(*top)++] = (node){ch->u0, ch->u1, ch->v0, ch->v1, nd->depth + 2, tn->child + q,
                                 tn->child + q, 0, -1};
    }
    if (q == tn->nchild)
        sector_unrecord(c, rec);
}

/* Can the sub-patch whose cut projects onto [lo, hi] still hide something of the line? Not when
 * its acne bound sine says it can hide only the parts seen that low and less than tol_x of those
 * is still open, nor when its projection lies in the part already hidden (or is a point); else
 * writes the open length of [lo, hi]. */
static int still_open(const line_ctx *c, double lo, double hi, double sine, double *open)
{
    if (sine < 1.0 && low_open(c, lo, hi, sine) <= c->tol_x)
        return 0;
    *open = cover_gap(&c->cv, lo, hi);
    return *open > 0.0;
}

/* Is the examined sub-patch nd (its cut from zmin on, projecting onto [lo, hi], open of it; its
 * chords alo/ahi and the tests on them: flat, simple, inside) a leaf? Then its chords are in the
 * cover (returns 1). */
static int settled(line_ctx *c, const node *nd, double zmin, double lo, double hi, double open,
                   int flat, int simple, int inside, int nch, const double *alo,
                   const double *ahi)
{
    double chord = 0.0;
    for (int m = 0; m < nch; m++)
        chord += ahi[m] - alo[m];
    int tight = simple && inside && hi - lo - chord <= c->tol_x;
    if (simple && inside && !tight && !flat) {
        /* the chords' projections are occluded: once they are in, refine only if what stays
         * open exceeds tol_x */
        for (int m = 0; m < nch; m++)
            cover_add(&c->cv, alo[m], ahi[m]);
        tight = cover_gap(&c->cv, lo, hi) <= c->tol_x;
    }
    if (zmin > 0.0 &&
        ((simple && (flat || tight)) || open <= c->tol_x || nd->depth >= MAX_DEPTH)) {
        for (int m = 0; m < nch; m++)
            cover_add(&c->cv, alo[m], ahi[m]);
        return 1;
    }
    /* straddling Z = 0 at the finest level: only next to P, which is excluded */
    return nd->depth >= MAX_DEPTH;
}

/* Splits the examined sub-patch nd of patch p (its record rec, control points cp and their
 * scan-plane values d, corners C, cut bounds cb, its cut's projection [lo, hi] and chords
 * alo/ahi) and pushes its parts on the stack (*top of them, capacity WALK_CAP); or puts its
 * chords in the cover where its crossing collapsed to a parameter line. */
static void split(line_ctx *c, int p, const node *nd, int rec, const double *cp, const double *d,
                  const double C[4][3], const cut_bounds *cb, double lo, double hi, int nch,
                  const double *alo, const double *ahi, node *stack, int *top)
{
    if (nd->tn >= 0 && c->s->occ->node[nd->tn].nchild > 0) {
        stored_children(c, nd, rec, stack, top);
        return;
    }
    int du = c->s->degree[2 * p], dv = c->s->degree[2 * p + 1];
    /* Bezier clipping: the parameter ranges where the hull of d meets zero. The control
     * points lie on both sides of the scan plane (above), so their hull meets it: a miss is
     * rounding, on a sliver that clipping along a crossing on a parameter line left (a flat
     * face parallel to the tubes, trimmed), which is then split as it stands */
    double cr[4];
    /* in the pair's sector: clipped to its wedge while that narrows the sub-patch, and
     * halved across it while its projection spans SECTOR_OWN tol_x or more; below that, to
     * the line's own plane (its parts for this line only: the sub-patch stays where the
     * pair's next line starts) */
    int wedge = keeps_sector(c, p) && !nd->own;
    int hit = wedge ? wedge_ranges(c, cp, du, dv, cr) : clip_ranges(d, du, dv, cr);
    if (wedge && hit && cr[1] - cr[0] > 0.8 && cr[3] - cr[2] > 0.8 &&
        hi - lo < SECTOR_OWN * c->tol_x)
        wedge = 0, hit = clip_ranges(d, du, dv, cr);
    if (!hit)
        cr[0] = 0.0, cr[1] = 1.0, cr[2] = 0.0, cr[3] = 1.0;
    double ulo = cr[0], uhi = cr[1], vlo = cr[2], vhi = cr[3];
    /* a root on the range's end lands on the sub-patch's edge, where rounding may move it
     * just outside: keep a margin */
    ulo = maxd(0.0, ulo - CLIP_MARGIN), uhi = mind(1.0, uhi + CLIP_MARGIN);
    vlo = maxd(0.0, vlo - CLIP_MARGIN), vhi = mind(1.0, vhi + CLIP_MARGIN);
    double w = nd->u1 - nd->u0, h = nd->v1 - nd->v0;
    int32_t base = nd->tn >= 0 ? nd->tn : nd->base;
    node k = {nd->u0 + ulo * w, nd->u0 + uhi * w, nd->v0 + vlo * h, nd->v0 + vhi * h,
              nd->depth + 1, -1, base, nd->own || (keeps_sector(c, p) && !wedge), -1};
    /* a crossing along a parameter line clips to zero width: keep a sliver of it to split */
    widen(&k.u0, &k.u1, nd->u0, nd->u1);
    widen(&k.v0, &k.v1, nd->v0, nd->v1);
    if ((k.u1 - k.u0) > 0.8 * w && (k.v1 - k.v0) > 0.8 * h && *top + 2 <= WALK_CAP) {
        /* clipping stalls along the crossing curve: halve the longer side (in space) */
        double lu = 0.0, lv = 0.0;
        for (int m = 0; m < 3; m++) {
            lu += fabs(C[1][m] - C[0][m]) + fabs(C[2][m] - C[3][m]);
            lv += fabs(C[3][m] - C[0][m]) + fabs(C[2][m] - C[1][m]);
        }
        node k2 = k;
        /* split where the projection's bound is reached that the chords explain least (a
         * fold of the crossing seen from P: each part then has it on its edge, where the
         * chord's end is exact), else in the middle */
        double s = 0.5, gl = 0.0, gh = 0.0;
        if (nch > 0) { /* the open parts beyond the chords */
            double cl = alo[0], ch = ahi[0];
            for (int m = 1; m < nch; m++)
                cl = mind(cl, alo[m]), ch = maxd(ch, ahi[m]);
            gl = cover_gap(&c->cv, lo, cl), gh = cover_gap(&c->cv, ch, hi);
        }
        if (maxd(gl, gh) > c->tol_x) {
            int side = gh >= gl;
            double uv[2];
            reach_uv(du, dv, cb->a[side], cb->b[side], cb->t[side], uv);
            double q = lu >= lv ? (nd->u0 + uv[0] * w - k.u0) / (k.u1 - k.u0)
                                : (nd->v0 + uv[1] * h - k.v0) / (k.v1 - k.v0);
            s = mind(0.75, maxd(0.25, q));
        }
        if (lu >= lv)
            k.u1 = k2.u0 = k.u0 + s * (k.u1 - k.u0);
        else
            k.v1 = k2.v0 = k.v0 + s * (k.v1 - k.v0);
        if (!(k.u1 > k.u0 && k.v1 > k.v0 && k2.u1 > k2.u0 && k2.v1 > k2.v0))
            return; /* below double resolution */
        stack[(*top)++] = k2;
    }
    if (k.u1 > k.u0 && k.v1 > k.v0 && *top < WALK_CAP) {
        stack[(*top)++] = k;
        if (!k.own)
            sector_unrecord(c, rec); /* its parts (k, and k2 when split) take its place */
    } else /* the crossing collapsed to a parameter line */
        for (int m = 0; m < nch; m++)
            cover_add(&c->cv, alo[m], ahi[m]);
}

/* Keeps in the line's pool what the examination of deferred sub-patch w found for resume: the
 * ncp scan-plane values w->d and, when they are the walk's own (not the stored hierarchy's), its
 * control points w->cp; and its corners C. Without room, w->d is NULL. */
static void keep_exam(line_ctx *c, deferred *w, int ncp, int own, const double C[4][3])
{
    int need = ncp * (own ? 5 : 1);
    if (c->nkeep + need > c->keep_cap) {
        w->d = NULL;
        return;
    }
    double *q = c->keep + c->nkeep;
    c->nkeep += need;
    memcpy(q, w->d, (size_t)ncp * sizeof *q);
    w->d = q;
    if (own) {
        memcpy(q + ncp, w->cp, 4 * (size_t)ncp * sizeof *q);
        w->cp = q + ncp;
    }
    memcpy(w->C, C, sizeof w->C);
}

/* The second examination of deferred sub-patch w (kept by keep_exam), as walk makes it from the
 * cover as it is now: the same tests in the same order on the same values, less those the cover
 * does not change (passed the first time). Returns the number of its parts put on the stack, to
 * be walked on. */
static int resume(line_ctx *c, const deferred *w, node *stack)
{
    cl_shadow_sector *sec = c->sec;
    /* its record's slopes come from its control points' values: the same as the first time */
    int old = w->rec >= 0 && sec->state == 1;
    double smin = old ? sec->next[w->rec].smin : -INFINITY;
    double smax = old ? sec->next[w->rec].smax : INFINITY;
    sector_unrecord(c, w->rec);
    int rec = sector_record(c, w->p, &w->nd), top = 0;
    if (c->walked.examined > MAX_LINE_NODES) {
        c->cv.overflow = 1; /* refused (CL_ERR_LIMIT) */
        return 0;
    }
    if (rec >= 0)
        sec->next[rec].smin = smin, sec->next[rec].smax = smax;
    if (w->nd.tn >= 0) { /* a stored node: its box's projection may be hidden by now */
        const cl_occ_node *tn = c->s->occ->node + w->nd.tn;
        double bl, bh;
        if (box_projection(c, tn->lo, tn->hi, &bl, &bh) &&
            (!(bh >= bl) || cover_gap(&c->cv, bl, bh) <= 0.0)) {
            c->walked.hidden++;
            return 0;
        }
    }
    double open;
    if (!still_open(c, w->lo, w->hi, w->sine, &open)) {
        c->walked.hidden++;
        return 0;
    }
    if (settled(c, &w->nd, w->zmin, w->lo, w->hi, open, w->flat, w->simple, w->inside, w->nch,
                w->alo, w->ahi)) {
        c->walked.leaf++;
        return 0;
    }
    c->walked.split++;
    split(c, w->p, &w->nd, rec, w->cp, w->d, w->C, &w->cb, w->lo, w->hi, w->nch, w->alo,
          w->ahi, stack, &top);
    return top;
}

/* The parts of P's own patch p about P, P a corner of each (at most four, written to own; buf and
 * fv scratch): P's parameters on the patch (self_params), with the hint found once per point and
 * kept there with the parts' bounds (quarter_bounds), its chain emptied. Returns their count, 0
 * when P is not on the patch. */
static int self_parts(line_ctx *c, int p, double *buf, double *fv, cl_self_quarter own[4])
{
    const cl_occluders *T = c->s->occ;
    const double *cp = T->cp + 4 * T->node[T->root[p]].cp;
    int du = c->s->degree[2 * p], dv = c->s->degree[2 * p + 1];
    cl_self_hint *hint = c->hint;
    double uv[2];
    int on_self;
    if (hint && hint->state != 0 && hint->patch == p && !memcmp(hint->P, c->P, sizeof hint->P)) {
        on_self = hint->state > 0, uv[0] = hint->uv[0], uv[1] = hint->uv[1];
    } else {
        on_self = self_params(c, cp, du, dv, uv);
        if (hint) {
            memcpy(hint->P, c->P, sizeof hint->P);
            hint->patch = p, hint->state = on_self ? 1 : -1;
            hint->uv[0] = uv[0], hint->uv[1] = uv[1];
            hint->nq = 0;
        }
    }
    if (!on_self)
        return 0;
    double us[3] = {0.0, uv[0], 1.0}, vs[3] = {0.0, uv[1], 1.0};
    int nq = 0;
    for (int i = 0; i < 2; i++)
        for (int j = 0; j < 2; j++)
            if (us[i + 1] > us[i] && vs[j + 1] > vs[j])
                own[nq++] = (cl_self_quarter){us[i], us[i + 1], vs[j], vs[j + 1], {0.0}, {0.0}, 0.0,
                                              1.0};
    if (hint && hint->nq == 0) {
        for (int q = 0; q < nq; q++)
            quarter_bounds(c, cp, du, dv, buf, fv, own + q);
        memcpy(hint->q, own, (size_t)nq * sizeof *own);
        hint->nq = nq;
        for (int q = 0; q < 4; q++)
            hint->levels[q] = 0;
    }
    return nq;
}

/* Level k of the hint's chain about P for its part i of P's own patch p (buf and fv scratch): the
 * four halves of the part about P of level k - 1, found when first asked for (in order of k). */
static const cl_self_quarter *chain_level(line_ctx *c, int p, double *buf, double *fv, int i,
                                          int k)
{
    cl_self_hint *hint = c->hint;
    cl_self_quarter *half = hint->chain[i][k];
    if (hint->levels[i] > k)
        return half;
    const cl_occluders *T = c->s->occ;
    const double *cp = T->cp + 4 * T->node[T->root[p]].cp;
    const cl_self_quarter *part = k == 0 ? hint->q + i : hint->chain[i][k - 1];
    double um = 0.5 * (part->u0 + part->u1), vm = 0.5 * (part->v0 + part->v1);
    int pu = hint->uv[0] <= part->u0, pv = hint->uv[1] <= part->v0; /* P at the u0, v0 side */
    /* [h & 1] the halves in u at P and away from it, [h >> 1] in v */
    double ua[2][2] = {{pu ? part->u0 : um, pu ? um : part->u1},
                       {pu ? um : part->u0, pu ? part->u1 : um}};
    double va[2][2] = {{pv ? part->v0 : vm, pv ? vm : part->v1},
                       {pv ? vm : part->v0, pv ? part->v1 : vm}};
    for (int h = 0; h < 4; h++) {
        half[h] = (cl_self_quarter){ua[h & 1][0], ua[h & 1][1], va[h >> 1][0], va[h >> 1][1],
                                    {0.0}, {0.0}, 0.0, 1.0};
        quarter_bounds(c, cp, c->s->degree[2 * p], c->s->degree[2 * p + 1], buf, fv, half + h);
    }
    hint->levels[i] = k + 1;
    return half;
}

/* The walk of part q of P's own patch p (the hint's part about P, self_parts) for this line. A
 * part its bounds do not settle (quarter_settled) goes down the hint's chain about P
 * (chain_level): of its four halves, the three away from P are walked where their own bounds do
 * not settle them, and the one about P goes on down, its bounds shrinking with its size where the
 * patch is smooth at P, until they settle it or CL_SELF_LEVELS levels down, where it is walked as
 * it stands. The chain depends on P only, so every line and row of the point shares it: what
 * the parts' bounds settle costs no examination, where walking the whole part would have
 * clipped it to the scan plane about P, level by level (buf and fv: scratch). */
static void self_part_walk(line_ctx *c, int p, double near, int q, double *buf, double *fv)
{
    int32_t root = c->s->occ->root[p];
    node stack[WALK_CAP];
    const cl_self_quarter *part = c->hint->q + q;
    for (int k = 0; !quarter_settled(c, part); k++) {
        int top = 0;
        if (k == CL_SELF_LEVELS) {
            stack[top++] = (node){part->u0, part->u1, part->v0, part->v1, k + 1, -1, root, 0, -1};
            walk(c, p, near, stack, top);
            return;
        }
        const cl_self_quarter *half = chain_level(c, p, buf, fv, q, k);
        for (int h = 1; h < 4; h++)
            if (!quarter_settled(c, half + h))
                stack[top++] = (node){half[h].u0, half[h].u1, half[h].v0, half[h].v1, k + 2, -1,
                                      root, 0, -1};
        walk(c, p, near, stack, top);
        part = half;
    }
}

/* The occluded intervals of one patch, depth first: down its stored hierarchy of sub-patches
 * (occluders.h), where each node's bounding box is tested against the row's wedge, the ball
 * around P and the part of the row already hidden before its control points are looked at; then,
 * below the hierarchy's leaves, by Bezier clipping and splitting of the leaf's sub-patches. */
static void patch_occlusion(line_ctx *c, int p, double near, int self)
{
    const cl_scene *s = c->s;
    const cl_occluders *T = s->occ;
    if (T->root[p] < 0)
        return; /* trimmed away entirely */
    double buf[4 * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    double fv[NF * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    node stack[WALK_CAP];
    int top = 0;
    const cl_occ_node *rn = T->node + T->root[p];
    if (pl_box_min(&c->pd, rn->lo, rn->hi) > 0.0 || pl_box_max(&c->pd, rn->lo, rn->hi) < 0.0 ||
        box_outside(c->tri, 5, rn->lo, rn->hi))
        return; /* the patch misses the wedge: no need to find P on it either */
    cl_self_quarter own[4];
    int nq = self ? self_parts(c, p, buf, fv, own) : 0;
    /* P's own patch split at P: P is a corner of the parts around it, where cone_sine bounds
     * what they can hide without subdividing down to the ball around P. Their bounds depend on
     * P only: with a hint they are found once per point, with the chain below them
     * (self_part_walk); without one each part is walked */
    for (int q = 0; q < nq; q++) {
        if (c->hint)
            self_part_walk(c, p, near, q, buf, fv);
        else
            stack[top++] = (node){own[q].u0, own[q].u1, own[q].v0, own[q].v1, 1, -1, T->root[p],
                                  0, -1};
    }
    if (nq == 0)
        stack[top++] = (node){rn->u0, rn->u1, rn->v0, rn->v1, 0, T->root[p], T->root[p], 0, -1};
    walk(c, p, near, stack, top);
}

/* The walk of patch_occlusion from the sub-patches stack[0..top-1] of patch p (capacity
 * WALK_CAP). */
static void walk(line_ctx *c, int p, double near, node *stack, int top)
{
    double near2 = near * near;
    const cl_scene *s = c->s;
    const cl_occluders *T = s->occ;
    int du = s->degree[2 * p], dv = s->degree[2 * p + 1], ncp = (du + 1) * (dv + 1);
    double buf[4 * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    double d[(CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    double fv[NF * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    const cl_occ_node *rn = T->node + T->root[p];
    while (top > 0) {
        node nd = stack[--top];
        int rec = sector_record(c, p, &nd);
        if (c->walked.examined > MAX_LINE_NODES)
            c->cv.overflow = 1; /* refused (CL_ERR_LIMIT) */
        if (c->cv.overflow || c->cv.full) {
            /* the row is hidden already: the rest is where the pair's next line starts */
            while (top > 0)
                sector_record(c, p, &stack[--top]);
            return;
        }
        const cl_occ_node *tn = nd.tn >= 0 ? T->node + nd.tn : NULL, *bn = T->node + nd.base;
        if (tn) {
            /* a stored node: its box against the scan plane, the wedge (both already passed by
             * the root's, above), the ball around P and the part of the row already hidden */
            double bl = c->xa, bh = c->xb;
            if ((tn != rn && (pl_box_min(&c->pd, tn->lo, tn->hi) > 0.0 ||
                              pl_box_max(&c->pd, tn->lo, tn->hi) < 0.0 ||
                              box_outside(c->tri, 5, tn->lo, tn->hi))) ||
                box_near(c->P, tn->lo, tn->hi, near)) {
                sector_culled(c, rec, tn->lo, tn->hi);
                continue;
            }
            int proj = box_projection(c, tn->lo, tn->hi, &bl, &bh);
            if (proj && (!(bh >= bl) || cover_gap(&c->cv, bl, bh) <= 0.0))
                continue;
            if (proj && !tn->trimmed && flat_chords(c, p, tn, bl, bh))
                continue;
            if (tn->nchild > 0 && !inner_exam(c, p, tn)) {
                stored_children(c, &nd, rec, stack, &top);
                continue;
            }
        }
        c->walked.examined++;
        const double *cp;
        double C[4][3];
        /* a sub-patch of the pair's sector: its values that no line changes, found by the first
         * line that examines it (known: by an earlier one), or NULL where the pool is full */
        int known = nd.keep >= 0;
        double *kv = known ? c->sec->pool + nd.keep : record_keep(c, rec, &nd, ncp, !tn);
        if (tn) {
            cp = T->cp + 4 * tn->cp;
            memcpy(C, tn->C, sizeof C);
        } else if (known) {
            cp = kv + KEEP_CP(ncp);
            memcpy(C, kv + KEEP_C(ncp), sizeof C);
        } else {
            double w = bn->u1 - bn->u0, h = bn->v1 - bn->v0, *out = kv ? kv + KEEP_CP(ncp) : buf;
            cl_bez_sub_patch(T->cp + 4 * bn->cp, du, dv, (nd.u0 - bn->u0) / w,
                             (nd.u1 - bn->u0) / w, (nd.v0 - bn->v0) / h, (nd.v1 - bn->v0) / h,
                             out);
            cp = out;
            cl_occ_corners(cp, du, dv, C);
            if (kv)
                memcpy(kv + KEEP_C(ncp), C, sizeof C);
        }
        /* per control point: the scan-plane distance and the affine functions of the wedge; over
         * the whole hull they bound what the cut below bounds more tightly, and often already
         * settle the sub-patch (culled by the hull, so by the cut inside it) */
        double m0, m1, zlo, zhi, hlo, hhi;
        /* a sub-patch the pair's sector records needs its values on either side of the scan
         * plane: its slopes tell the pair's next lines whether their planes cross it */
        int crosses = hull_values(c, cp, ncp, d, fv, rec >= 0, kv, known, &m0, &m1, &zlo, &zhi,
                                  &hlo, &hhi);
        if (rec >= 0 && zlo > 0.0)
            sector_slopes(c, rec, fv, ncp);
        if (!crosses)
            continue; /* one side of the scan plane */
        if (zhi <= near && zlo >= -near) { /* else a control point is farther from P than |Z| */
            double r2 = 0.0;
            for (int k = 0; k < ncp; k++) {
                const double *h = cp + 4 * k;
                double rr = 0.0;
                for (int m = 0; m < 3; m++)
                    rr += (h[m] / h[3] - c->P[m]) * (h[m] / h[3] - c->P[m]);
                r2 = maxd(r2, rr);
            }
            if (r2 <= near2)
                continue; /* all next to P */
        }
        if (m0 <= 0.0 || m1 <= 0.0 || zlo >= c->z0 || hhi <= 0.0)
            continue; /* the hull is outside the wedge (below) */
        /* the whole hull's bounds; the cut's replace them unless the hull is wholly inside the
         * part of the wedge where they decide nothing the projection's range does not */
        cut_bounds cb = {m0, m1, zlo, zhi, hlo, hhi, -INFINITY, INFINITY, {0, 0}, {0, 0},
                         {0.0, 0.0}};
        cut_hull(c, fv, du, dv, &cb);
        /* outside the wedge: beyond xa or xb, beyond the tube line, behind the tangent plane */
        if (cb.m0 <= 0.0 || cb.m1 <= 0.0 || cb.zmin >= c->z0 || cb.hmax <= 0.0)
            continue;
        double zmin = cb.zmin, xlo = cb.xlo, xhi = cb.xhi;
        double lo = c->xa, hi = c->xb;
        if (zmin > 0.0)
            lo = maxd(lo, xlo), hi = mind(hi, xhi);
        if (!(hi >= lo))
            continue;
        /* An acne bound (with the ball of radius near around P where crossings are ignored): a
         * point q of the cut hull outside the ball sees what it hides at the elevation of q, whose
         * sine is at most maxN / near, maxN bounding the cut hull's height above P's tangent
         * plane. So the sub-patch can hide only the parts of [lo, hi] seen that low: if less than
         * tol_x of them is still open, it is done (a sliver next to the horizon at most). A bound
         * of 1 or more says nothing (every sine is at most 1). */
        double sine = (cb.hmax + c->front_eps) / near;
        if (zmin <= c->front_eps) {
            double *cone = kv ? kv + KEEP_MISC(ncp) : NULL;
            if (!cone || isnan(*cone)) {
                double cs = cone_sine(c, cp, ncp, fv);
                if (cone)
                    *cone = cs;
                sine = mind(sine, cs);
            } else
                sine = mind(sine, *cone);
        }
        double open;
        if (!still_open(c, lo, hi, sine, &open)) {
            c->walked.hidden++;
            continue;
        }
        /* flat: the surface is within `flatness` of the corners' bilinear patch; moved by that
         * much across a plane at angle theta to the scan plane, the crossing moves
         * flatness / sin(theta), which the projection from P magnifies by at most gain / Z */
        int flat = 0;
        if (zmin > 0.0) {
            double eu[3], ev[3], nq[3];
            for (int m = 0; m < 3; m++) {
                eu[m] = C[1][m] - C[0][m] + C[2][m] - C[3][m];
                ev[m] = C[3][m] - C[0][m] + C[2][m] - C[1][m];
            }
            nq[0] = eu[1] * ev[2] - eu[2] * ev[1];
            nq[1] = eu[2] * ev[0] - eu[0] * ev[2];
            nq[2] = eu[0] * ev[1] - eu[1] * ev[0];
            double ln = sqrt(dot3(nq, nq));
            if (ln > 0.0) {
                double x[3] = {nq[1] * c->ns[2] - nq[2] * c->ns[1],
                               nq[2] * c->ns[0] - nq[0] * c->ns[2],
                               nq[0] * c->ns[1] - nq[1] * c->ns[0]};
                double bound = 0.25 * c->tol_x * sqrt(dot3(x, x)) / ln * zmin / c->gain;
                /* the twist alone (a part of the flatness) often says no at once */
                flat = tn ? tn->flat <= bound : cl_occ_flat_within(cp, du, dv, C, bound);
            }
        }
        /* a leaf when the chords are trusted (flat), or when they leave at most tol_x of the hull's
         * projected range unexplained (the true occlusion lies between the two), both only where no
         * trim curve crosses the sub-patch; or when what is still open there is below tol_x */
        double alo[2], ahi[2];
        int nch = zmin > 0.0 ? node_chords(c, p, &nd, cp, d, du, dv, C, alo, ahi) : 0;
        /* the chords bound the occlusion from inside only if the whole cut lies where a crossing
         * does hide (between P and the row, in front of the tangent plane): a crossing curve
         * that leaves that region between the chord's ends need not cover the chord's projection
         * (nor one through P, where Z = 0: hence the margin) */
        int inside = zmin > c->front_eps && cb.zmax < c->z0 && cb.hmin > 0.0;
        int uniform;
        if (tn)
            uniform = !tn->trimmed;
        else if (kv && kv[KEEP_MISC(ncp) + 1] >= 0.0)
            uniform = kv[KEEP_MISC(ncp) + 1] > 0.0;
        else {
            uniform = !cl_occ_meets_trim(s, T, bn, p, nd.u0, nd.u1, nd.v0, nd.v1);
            if (kv)
                kv[KEEP_MISC(ncp) + 1] = uniform;
        }
        /* Flat or inside, they describe the crossing only where it joins their ends inside the
         * sub-patch (simple_crossing): one that leaves through an edge and comes back (a rim
         * seen from below) hides less than its chord, however flat the sub-patch or tight the
         * chord to the hull's range */
        int simple = uniform && (flat || inside) && simple_crossing(d, du, dv);
        if (settled(c, &nd, zmin, lo, hi, open, flat, simple, inside, nch, alo, ahi)) {
            c->walked.leaf++;
            continue;
        }
        if (c->defer && zmin > 0.0 && c->ndefer < MAX_DEFER) {
            deferred *w = c->deferred + c->ndefer++;
            *w = (deferred){nd, p, near, lo, hi, {0.0, 0.0}, {0.0, 0.0}, nch, rec, c->pos, cp, d,
                            {{0.0}}, zmin, sine, cb, flat, simple, inside};
            for (int m = 0; m < nch; m++)
                w->alo[m] = alo[m], w->ahi[m] = ahi[m];
            keep_exam(c, w, ncp, cp == buf, C);
            continue;
        }
        c->walked.split++;
        split(c, p, &nd, rec, cp, d, C, &cb, lo, hi, nch, alo, ahi, stack, &top);
    }
}
/* ------------------------------------------------------------------------------------------ */
static int check_rig(const cl_rig *rig, int row)
{
    /* the one rig validation (rig.c: its frame is orthonormal, used as it is); a shadow needs a
     * row to cast on */
    if (cl_rig_check(rig, row, NULL, 0) != CL_OK || rig->nrows < 1)
        return CL_ERR_ARG;
    return CL_OK;
}

/* The pyramid of P over the C-plane rectangle (eq. (4)) with the tangent plane: 6 half-spaces. */
static void rig_pyramid(const cl_rig *rig, const double P[3], const double N[3],
                        double size, plane out[6], double *z0)
{
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double ox = dot3(o, rig->axis), oy = dot3(o, rig->across);
    *z0 = -dot3(o, rig->normal);
    double xmin = rig->ntubes ? rig->tube_x0[0] + ox : ox, xmax =
        rig->ntubes ? rig->tube_x1[rig->ntubes - 1] + ox : ox;
    double ymin = INFINITY, ymax = -INFINITY;
    for (int r = 0; r < rig->nrows; r++)
        ymin = mind(ymin, rig->row_offset[r] + oy), ymax = maxd(ymax, rig->row_offset[r] + oy);
    /* widened by the tube radius so that it holds the penumbra option's offset lines too */
    ymin -= rig->radius, ymax += rig->radius;
    out[0] = local_plane(rig, P, *z0, 0, -xmin, 0);
    out[1] = local_plane(rig, P, -*z0, 0, xmax, 0);
    out[2] = local_plane(rig, P, 0, *z0, -ymin, 0);
    out[3] = local_plane(rig, P, 0, -*z0, ymax, 0);
    out[4] = local_plane(rig, P, 0, 0, -1, *z0 + rig->radius);
    for (int k = 0; k < 3; k++)
        out[5].a[k] = N[k];
    out[5].e = -dot3(N, P) - FRONT_EPS * size;
}

static int check_point(const cl_scene *s, const double P[3], const double N[3], double Nu[3])
{
    if (!s || !P || !N || !finite3(P) || !unit3(N, Nu))
        return CL_ERR_ARG;
    return CL_OK;
}

/* Candidates are taken largest first, as seen from P (box diagonal over distance, squared):
 * the big occluders hide most of a row early, and the small ones behind or inside their shadow
 * are then dropped by the part already hidden, before any clipping. Sorting needs a key per
 * candidate: at most MAX_SORT of them are sorted (more stay in patch order). */
#define MAX_SORT 1024

static double size_seen(const cl_scene *s, int p, const double P[3])
{
    const double *lo = s->lo + 3 * p, *hi = s->hi + 3 * p;
    double dg = 0.0, dc = 0.0;
    for (int m = 0; m < 3; m++) {
        double q = 0.5 * (lo[m] + hi[m]) - P[m];
        dg += (hi[m] - lo[m]) * (hi[m] - lo[m]), dc += q * q;
    }
    return dc > 0.0 ? dg / dc : INFINITY;
}

/* Is candidate a taken before b (larger size seen, then lower index)? */
static int before(const double *key, const int32_t *idx, int a, int b)
{
    return key[a] > key[b] || (key[a] == key[b] && idx[a] < idx[b]);
}

/* Sifts entry r down the heap key/idx[0..end-1] whose root is the candidate taken last. */
static void sift_down(double *key, int32_t *idx, int r, int end)
{
    for (int ch = 2 * r + 1; ch < end; r = ch, ch = 2 * r + 1) {
        if (ch + 1 < end && before(key, idx, ch, ch + 1))
            ch++;
        if (!before(key, idx, r, ch))
            return;
        double tk = key[r];
        int32_t ti = idx[r];
        key[r] = key[ch], idx[r] = idx[ch], key[ch] = tk, idx[ch] = ti;
    }
}

/* Heap sort of idx[0..n-1] (n <= MAX_SORT), the largest seen from P first. */
static void sort_candidates(const cl_scene *s, const double P[3], int32_t *idx, int n)
{
    double key[MAX_SORT];
    for (int i = 0; i < n; i++)
        key[i] = size_seen(s, idx[i], P);
    for (int r = n / 2 - 1; r >= 0; r--)
        sift_down(key, idx, r, n);
    for (int end = n - 1; end > 0; end--) {
        double tk = key[0];
        int32_t ti = idx[0];
        key[0] = key[end], idx[0] = idx[end], key[end] = tk, idx[end] = ti;
        sift_down(key, idx, 0, end);
    }
}

/* The patches whose bounds meet the pyramid (eq. (4)), in patch order; at most max of them
 * (returns max + 1 when there are more). */
static int32_t gather_candidates(const cl_scene *s, const plane pyr[6], int32_t *out, int32_t max)
{
    int32_t n = 0;
    for (int p = 0; p < s->npatches; p++) {
        if (box_outside(pyr, 6, s->lo + 3 * p, s->hi + 3 * p))
            continue;
        if (n == max)
            return max + 1;
        out[n++] = p;
    }
    return n;
}

int32_t cl_shadow_candidates(const cl_scene *scene, const cl_rig *rig, const double P[3],
                             const double N[3], int32_t *cand, int32_t max_cand)
{
    double Nu[3], z0;
    plane pyr[6];
    if (check_point(scene, P, N, Nu) || check_rig(rig, -1) || max_cand < 0 ||
        (max_cand > 0 && !cand))
        return CL_ERR_ARG;
    rig_pyramid(rig, P, Nu, scene->size, pyr, &z0);
    if (!(z0 > 0.0))
        return 0;
    int32_t n = gather_candidates(scene, pyr, cand, max_cand);
    if (n > max_cand)
        return CL_ERR_LIMIT;
    if (n <= MAX_SORT)
        sort_candidates(scene, P, cand, n);
    return n;
}

/* Does the box meet the line's wedge: both sides of the scan plane, inside the triangle of P and
 * the row's visible segment, in front of the tangent plane? */
static int line_box(const line_ctx *c, const double lo[3], const double hi[3])
{
    return pl_box_min(&c->pd, lo, hi) <= 0.0 && pl_box_max(&c->pd, lo, hi) >= 0.0 &&
           !box_outside(c->tri, 4, lo, hi);
}

/* A patch whose stored root is this flat (times the scene size) is a parallelogram: its corners'
 * bilinear patch with no twist (cl_occ_twist), and the surface on it */
#define PLANAR_FLAT 1e-12

/* The occlusion of a parallelogram patch (untrimmed, its root within PLANAR_FLAT of its corners'
 * bilinear patch: a wall, a desk's face), exactly: the scan plane meets it (convex, planar) in the
 * segment between the crossings of two of its edges, which clipped to the wedge (between P and
 * the row, in front of the tangent plane, Z > 0) projects from P onto the interval between its
 * ends' projections. Not for a patch within the ball about P where crossings are ignored (P on
 * it or next to it: the walk's acne rules hold there), nor for one whose corner lies on the scan
 * plane to rounding (an edge or the whole face in it). Returns 1 when done. */
static int planar_occlusion(line_ctx *c, int p, double near)
{
    const cl_occluders *T = c->s->occ;
    double eps = PLANAR_FLAT * c->s->size;
    if (T->root[p] < 0)
        return 0;
    const cl_occ_node *rn = T->node + T->root[p];
    if (rn->trimmed || !(rn->flat <= eps))
        return 0;
    double d2 = 0.0, dc[4], Q[2][3];
    for (int m = 0; m < 3; m++) {
        double g = maxd(maxd(rn->lo[m] - c->P[m], c->P[m] - rn->hi[m]), 0.0);
        d2 += g * g;
    }
    if (!(d2 > near * near))
        return 0;
    for (int k = 0; k < 4; k++)
        if (!(fabs(dc[k] = pl_at(&c->pd, rn->C[k])) > eps))
            return 0;
    int n = 0;
    for (int e = 0; e < 4; e++) {
        int a = e, b = (e + 1) & 3;
        if ((dc[a] > 0.0) == (dc[b] > 0.0))
            continue;
        if (n == 2)
            return 0; /* not convex after all */
        double t = dc[a] / (dc[a] - dc[b]);
        for (int m = 0; m < 3; m++)
            Q[n][m] = rn->C[a][m] + t * (rn->C[b][m] - rn->C[a][m]);
        n++;
    }
    c->walked.examined++;
    double t0, t1;
    if (n < 2 || !clip_segment(c->tri, 5, Q[0], Q[1], &t0, &t1))
        return 1;
    double x[2];
    for (int k = 0; k < 2; k++) {
        double t = k ? t1 : t0, q[3];
        for (int m = 0; m < 3; m++)
            q[m] = Q[0][m] + t * (Q[1][m] - Q[0][m]);
        x[k] = c->z0 * pl_at(&c->px, q) / pl_at(&c->pz, q);
    }
    double a = maxd(mind(x[0], x[1]), c->xa), b = mind(maxd(x[0], x[1]), c->xb);
    if (b > a)
        cover_add(&c->cv, a, b), c->walked.leaf++; /* a leaf: its crossing is exact */
    return 1;
}

/* Patch p's share of the line's occlusion: (1) its bounds against the pyramid over the C-plane,
 * eq. (4), when pyr is given (the caller did not do it per rig), (2) against the row's wedge,
 * (3) a parallelogram exactly (the pencil method), else Bezier clipping down its hierarchy.
 * Returns 1 when nothing more is to be done (the line is hidden, or the occluded set
 * overflowed). */
static int line_patch(line_ctx *c, int p, const plane *pyr, int32_t self_patch)
{
    const double *lo = c->s->lo + 3 * p, *hi = c->s->hi + 3 * p;
    if ((pyr && box_outside(pyr, 6, lo, hi)) || !line_box(c, lo, hi))
        return 0;
    double near = (p == self_patch ? NEAR_SELF : NEAR_P) * c->s->size;
    if (!c->pencil || !planar_occlusion(c, p, near))
        patch_occlusion(c, p, near, p == self_patch);
    return c->cv.overflow || c->cv.full;
}

/* The pencil method's second pass over the sub-patches deferred by the first: each is settled
 * by the cover as it is now (when at most tol_x of its range is still open, its chords, as a leaf
 * of the first pass would be) or walked on from, clipping as the reference does. */
static void refine_deferred(line_ctx *c)
{
    c->defer = 0;
    /* the widest open range first: its refinement hides most of what the others may hide */
    double key[MAX_DEFER];
    for (int i = 0; i < c->ndefer; i++)
        key[i] = c->deferred[i].hi - c->deferred[i].lo;
    for (int i = 1; i < c->ndefer; i++)
        for (int j = i; j > 0 && key[j - 1] < key[j]; j--) {
            double k = key[j];
            deferred w = c->deferred[j];
            key[j] = key[j - 1], c->deferred[j] = c->deferred[j - 1];
            key[j - 1] = k, c->deferred[j - 1] = w;
        }
    for (int i = 0; i < c->ndefer && !c->cv.overflow && !c->cv.full; i++) {
        const deferred *w = c->deferred + i;
        if (cover_gap(&c->cv, w->lo, w->hi) <= c->tol_x) { /* a leaf now (settled's test) */
            for (int m = 0; m < w->nch; m++)
                cover_add(&c->cv, w->alo[m], w->ahi[m]);
            c->walked.leaf++;
            continue;
        }
        node stack[WALK_CAP];
        int top = 1;
        if (w->d) {
            c->pos = w->pos;
            top = resume(c, w, stack);
        } else { /* its examination not kept: walked again, recorded anew */
            stack[0] = w->nd;
            sector_unrecord(c, w->rec);
            c->pos = w->pos;
        }
        if (top > 0)
            walk(c, w->p, w->near, stack, top);
    }
}

/* The line's occlusion from the candidates cand[0..ncand-1] in their order, P's own patch last,
 * or (cand NULL) from every patch whose box meets the pyramid pyr (eq. (4)). */
static void candidate_lines(line_ctx *c, const plane pyr[6], const int32_t *cand, int32_t ncand,
                            int32_t self_patch)
{
    const cl_scene *scene = c->s;
    int32_t list[MAX_SORT], count = ncand;
    if (!cand) {
        /* the candidates as cl_shadow_candidates gives them, when they are few enough to sort */
        count = gather_candidates(scene, pyr, list, MAX_SORT);
        if (count <= MAX_SORT) {
            sort_candidates(scene, c->P, list, count);
            cand = list;
        }
    }
    if (cand) {
        /* P's own patch last: it needs the deepest clipping (next to P), and other patches
         * often hide the row, or its part near P's horizon, before */
        int done = 0, self = 0;
        for (int32_t k = 0; k < count && !done; k++) {
            if (cand[k] == self_patch)
                self = 1;
            else
                done = line_patch(c, cand[k], NULL, self_patch);
        }
        if (!done && self)
            line_patch(c, self_patch, NULL, self_patch);
    } else {
        for (int32_t k = 0; k < scene->npatches; k++)
            if (line_patch(c, k, pyr, self_patch))
                break;
    }
}

/* The sector's first line: the pair it holds for and its wedge, between the scan planes of the
 * lines at t[0] and t[1] (oy, z0r: the rig origin's across and normal coordinates from P, as
 * cl_line_visible_hint takes the lines). A line not in front of P (z0 <= 0) leaves it unusable. */
static void sector_start(cl_shadow_sector *sec, const cl_rig *rig, int32_t row, const double P[3],
                         const double N[3], int32_t self_patch, const int32_t *cand,
                         int32_t ncand, double oy, double z0r)
{
    sec->rig = rig, sec->row = row, sec->self_patch = self_patch;
    sec->cand = cand, sec->ncand = ncand;
    memcpy(sec->P, P, sizeof sec->P), memcpy(sec->N, N, sizeof sec->N);
    double r[2];
    for (int k = 0; k < 2; k++) {
        double dy = sec->u[0] * sec->t[k], dz = sec->u[1] * sec->t[k], z0 = z0r - dz;
        if (!(z0 > 0.0)) {
            sec->state = -1;
            return;
        }
        r[k] = (oy + rig->row_offset[row] + dy) / z0;
    }
    sec->rlo = mind(r[0], r[1]), sec->rhi = maxd(r[0], r[1]);
    /* Y - r Z >= 0 and r' Z - Y >= 0: for Z > 0 the slopes between (their margin for rounding) */
    double m = SECTOR_MARGIN * (sec->rhi - sec->rlo + fabs(sec->rlo) + fabs(sec->rhi) + 1.0);
    plane lo = local_plane(rig, P, 0, 1, -(sec->rlo - m), 0);
    plane hi = local_plane(rig, P, 0, -1, sec->rhi + m + SECTOR_SKEW * (sec->rhi - sec->rlo), 0);
    for (int k = 0; k < 3; k++)
        sec->slab[0][k] = lo.a[k], sec->slab[1][k] = hi.a[k];
    sec->slab[0][3] = lo.e, sec->slab[1][3] = hi.e;
    sec->state = 1, sec->n = sec->nnext = sec->npool = 0;
}

/* Is the sector usable by this line: kept for its point, row and candidates, its scan plane's
 * slope ys / z0 inside the wedge? */
static int sector_holds(const cl_shadow_sector *sec, const cl_rig *rig, int32_t row,
                        const double P[3], const double N[3], int32_t self_patch,
                        const int32_t *cand, int32_t ncand, double ys, double z0)
{
    double r = ys / z0;
    return sec->state == 1 && sec->rig == rig && sec->row == row &&
           sec->self_patch == self_patch && sec->cand == cand && sec->ncand == ncand &&
           !memcmp(sec->P, P, sizeof sec->P) && !memcmp(sec->N, N, sizeof sec->N) &&
           r >= sec->rlo && r <= sec->rhi;
}

/* Keeps the sector's record k for the next line unchanged (the line did not walk it). */
static void sector_carry(cl_shadow_sector *sec, int k)
{
    if (sec->state != 1)
        return;
    if (sec->nnext == CL_SECTOR_NODES) {
        sec->state = -1;
        return;
    }
    sec->next[sec->nnext++] = sec->node[k];
}

/* The line's occlusion in the sector: each candidate in their order from where the previous line
 * stopped on it (from its root when no line walked it: the box tests of line_patch first), P's
 * own patch last as without the sector. What the line does not walk (a candidate it misses, or
 * everything once it is hidden) is kept as it was for the next line. */
static void sector_lines(line_ctx *c, cl_shadow_sector *sec, const int32_t *cand, int32_t ncand,
                         int32_t self_patch)
{
    const cl_scene *s = c->s;
    const cl_occluders *T = s->occ;
    double near = NEAR_P * s->size;
    int done = 0, self = 0, e0 = 0;
    sec->nnext = 0;
    for (int32_t k = 0; k < ncand; k++) {
        int p = cand[k];
        if (p == self_patch) {
            self = 1;
            continue;
        }
        /* its records: in the candidates' order (sector_keep) */
        int a = e0;
        while (e0 < sec->n && sec->node[e0].pos == k)
            e0++;
        c->pos = k;
        if (a == e0) {
            if (!done)
                done = line_patch(c, p, NULL, self_patch);
            continue;
        }
        const cl_occ_node *rn = T->node + T->root[p];
        int skip = done || !line_box(c, s->lo + 3 * p, s->hi + 3 * p) ||
                   pl_box_min(&c->pd, rn->lo, rn->hi) > 0.0 ||
                   pl_box_max(&c->pd, rn->lo, rn->hi) < 0.0 ||
                   box_outside(c->tri, 5, rn->lo, rn->hi);
        double r = c->ys / c->z0;
        for (int e = a; e < e0; e++) {
            const cl_sector_node *q = sec->node + e;
            if (skip || r < q->smin || r > q->smax) {
                sector_carry(sec, e);
                continue;
            }
            node stack[WALK_CAP];
            stack[0] = (node){q->u0, q->u1, q->v0, q->v1, q->depth, q->tn, q->base, 0, q->keep};
            walk(c, p, near, stack, 1);
            skip = c->cv.overflow || c->cv.full;
        }
        done = done || c->cv.overflow || c->cv.full;
    }
    c->pos = -1;
    if (!done && self)
        line_patch(c, self_patch, NULL, self_patch);
}

/* After the line: where it stopped becomes where the next line starts, without the records it
 * split further, in the candidates' order (stable: insertion into a list that comes in that
 * order but for the sub-patches walked again after all candidates, refine_deferred). */
static void sector_keep(cl_shadow_sector *sec)
{
    if (sec->state != 1)
        return;
    int n = 0;
    for (int i = 0; i < sec->nnext; i++) {
        if (sec->next[i].depth < 0)
            continue;
        cl_sector_node q = sec->next[i];
        int j = n++;
        for (; j > 0 && sec->node[j - 1].pos > q.pos; j--)
            sec->node[j] = sec->node[j - 1];
        sec->node[j] = q;
    }
    sec->n = n, sec->nnext = 0;
}

double cl_shadow_tol_x(const cl_rig *rig, double tol)
{
    double len = INFINITY;
    for (int k = 0; k < rig->ntubes; k++)
        if (rig->tube_x1[k] > rig->tube_x0[k])
            len = mind(len, rig->tube_x1[k] - rig->tube_x0[k]);
    return mind(tol, 0.5) * len;
}

/* The planes of P's C-plane system for the rig that do not depend on the line (the pyramid pyr
 * of eq. (4) with the tangent plane, X, Z, Z > 0) and the C-plane's distance z0: from the hint
 * when its first line of this point and rig found them, else found and kept there. */
static void point_frame(cl_self_hint *hint, const cl_scene *scene, const cl_rig *rig,
                        const double P[3], const double Nu[3], plane pyr[6], double *z0,
                        plane *px, plane *pz, plane *zpos)
{
    _Static_assert(sizeof(plane) == 4 * sizeof(double), "a plane is its 4 coefficients");
    if (hint && hint->frame_rig == rig && !memcmp(hint->frame_P, P, sizeof hint->frame_P) &&
        !memcmp(hint->frame_N, Nu, sizeof hint->frame_N)) {
        memcpy(pyr, hint->frame, 6 * sizeof *pyr);
        memcpy(px, hint->frame[6], sizeof *px);
        memcpy(pz, hint->frame[7], sizeof *pz);
        memcpy(zpos, hint->frame[8], sizeof *zpos);
        *z0 = hint->frame_z0;
        return;
    }
    rig_pyramid(rig, P, Nu, scene->size, pyr, z0);
    *px = local_plane(rig, P, 1, 0, 0, 0);
    *pz = local_plane(rig, P, 0, 0, 1, 0);
    *zpos = local_plane(rig, P, 0, 0, 1, -1e-12 * scene->size);
    if (hint) {
        hint->frame_rig = rig;
        memcpy(hint->frame_P, P, sizeof hint->frame_P);
        memcpy(hint->frame_N, Nu, sizeof hint->frame_N);
        memcpy(hint->frame, pyr, 6 * sizeof *pyr);
        memcpy(hint->frame[6], px, sizeof *px);
        memcpy(hint->frame[7], pz, sizeof *pz);
        memcpy(hint->frame[8], zpos, sizeof *zpos);
        hint->frame_z0 = *z0;
    }
}

/* The tubes' axis coordinates [x0, x1] (local X) wholly in front of P's tangent plane on the
 * line at (ys, z0): N . (T(X) - P) = a X + b > 0 there with a margin for rounding (the line's own
 * clipping at -b / a then leaves them whole). */
static int tubes_in_front(const cl_rig *rig, const double Nu[3], double ys, double z0, double x0,
                          double x1)
{
    double a = dot3(rig->axis, Nu);
    double b = ys * dot3(rig->across, Nu) - z0 * dot3(rig->normal, Nu);
    double m = 1e-9 * (fabs(a) * maxd(fabs(x0), fabs(x1)) + fabs(b));
    return a * x0 + b > m && a * x1 + b > m;
}

/* The plane through a, b, c positive on the side of `in`, moved out by margin (a distance: its
 * gradient's length times it; only signs are read); 0 when the three points lie on one line. */
static int face_plane(const double a[3], const double b[3], const double c[3],
                      const double in[3], double margin, plane *out)
{
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {c[0] - a[0], c[1] - a[1],
                                                                   c[2] - a[2]};
    cross3(u, v, out->a);
    double l = sqrt(dot3(out->a, out->a));
    if (!(l > 0.0))
        return 0;
    out->e = -dot3(out->a, a);
    if (pl_at(out, in) < 0.0) {
        for (int k = 0; k < 3; k++)
            out->a[k] = -out->a[k];
        out->e = -out->e;
    }
    out->e += margin * l;
    return 1;
}

/* The faces of the pyramid of apex P over the strip of corners V (moved out by margin; mid
 * inside), with P's tangent plane and Z > 0 as the lines take them; returns their count. */
static int pyramid_faces(const cl_scene *scene, const cl_rig *rig, const double P[3],
                         const double Nu[3], const double V[4][3], const double mid[3],
                         double margin, plane fence[7])
{
    static const int faces[5][3] = {{0, 1, 4}, {2, 3, 4}, {0, 2, 4}, {1, 3, 4}, {0, 1, 2}};
    int nf = 0;
    for (int f = 0; f < 5; f++) {
        const double *q[3];
        for (int j = 0; j < 3; j++)
            q[j] = faces[f][j] == 4 ? P : V[faces[f][j]];
        nf += face_plane(q[0], q[1], q[2], mid, margin, &fence[nf]);
    }
    for (int k = 0; k < 3; k++)
        fence[nf].a[k] = Nu[k];
    fence[nf++].e = -dot3(Nu, P) - FRONT_EPS * scene->size;
    for (int k = 0; k < 3; k++) /* Z > 0 as the lines' (point_frame's zpos): Z = -normal.(q - P) */
        fence[nf].a[k] = -rig->normal[k];
    fence[nf++].e = dot3(rig->normal, P) - 1e-12 * scene->size;
    return nf;
}

/* Does part q of P's own patch surely hide nothing of the lines inside the pyramid faces fence,
 * whose points P sees at elevation sines of at least low? Where it lies below P's tangent plane,
 * outside a face, or in the cone of directions from P that cone_sine bounds below low. */
static int part_clear(const cl_self_quarter *q, const plane *fence, int nf, double low)
{
    return q->hmax <= 0.0 || q->sine < low || box_outside(fence, nf, q->lo, q->hi);
}

/* Does P's own patch p (c: its point's frame and hint) surely hide nothing of those lines? Each
 * part about P clear (part_clear), or the three halves of it away from P and, down the chain,
 * the one about P (its bound shrinks with its size where the patch is smooth at P). P off the
 * patch: not known (its lines walk it from its root). */
static int self_clear(line_ctx *c, int p, const plane *fence, int nf, double low)
{
    double buf[4 * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    double fv[NF * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    cl_self_quarter own[4];
    int nq = self_parts(c, p, buf, fv, own);
    for (int i = 0; i < nq; i++) {
        const cl_self_quarter *part = c->hint->q + i;
        for (int k = 0; !part_clear(part, fence, nf, low); k++) {
            if (k == CL_SELF_LEVELS)
                return 0;
            const cl_self_quarter *half = chain_level(c, p, buf, fv, i, k);
            for (int h = 1; h < 4; h++)
                if (!part_clear(half + h, fence, nf, low))
                    return 0;
            part = half;
        }
    }
    return nq > 0;
}

int32_t cl_row_candidates(const cl_scene *scene, const cl_rig *rig, int32_t row, const double P[3],
                          const double N[3], const double u[2], const double t[2],
                          const int32_t *cand, int32_t ncand, int32_t self_patch,
                          cl_self_hint *hint, int32_t *out)
{
    /* the rig and the point as the caller checked them (cl_shade, the probe): once a row */
    double Nu[3];
    if (!cand || ncand < 0 || !out || check_point(scene, P, N, Nu) || row < 0 ||
        row >= rig->nrows || rig->ntubes < 1 || !(t[1] >= t[0]) || !isfinite(t[0]) ||
        !isfinite(t[1]))
        return -1;
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double ox = dot3(o, rig->axis), oy = dot3(o, rig->across) + rig->row_offset[row];
    double z0r = -dot3(o, rig->normal), x[2] = {rig->tube_x0[0], rig->tube_x1[rig->ntubes - 1]};
    /* the corners of the lines at both ends of the span, V[2 k + e]: line k at tube end x[e]
     * (the lines between lie on the strip between them) */
    double V[4][3], lo[3], hi[3], mid[3];
    for (int k = 0; k < 2; k++) {
        double dy = u[0] * t[k], dz = u[1] * t[k], ys = oy + dy, z0 = z0r - dz;
        if (!(z0 > 0.0) || !tubes_in_front(rig, Nu, ys, z0, x[0] + ox, x[1] + ox))
            return -1;
        for (int e = 0; e < 2; e++)
            for (int m = 0; m < 3; m++)
                V[2 * k + e][m] = rig->origin[m] + (rig->row_offset[row] + dy) * rig->across[m] +
                                  dz * rig->normal[m] + x[e] * rig->axis[m];
    }
    /* everything that can hide a part of a line lies in the triangle of P and the line, so in
     * the pyramid of apex P over the strip: its bounds and its faces (moved out for rounding)
     * against each candidate's box, with P's tangent plane and Z > 0 as the lines take them */
    for (int m = 0; m < 3; m++) {
        lo[m] = hi[m] = P[m], mid[m] = 0.2 * P[m];
        for (int v = 0; v < 4; v++)
            lo[m] = mind(lo[m], V[v][m]), hi[m] = maxd(hi[m], V[v][m]), mid[m] += 0.2 * V[v][m];
    }
    double margin = 1e-9 * scene->size;
    plane fence[7];
    int nf = -1; /* the faces are found for the first box within the bounds */
    int32_t n = 0;
    for (int32_t k = 0; k < ncand; k++) {
        int32_t p = cand[k];
        if (p < 0 || p >= scene->npatches)
            return -1;
        const double *blo = scene->lo + 3 * p, *bhi = scene->hi + 3 * p;
        int apart = 0;
        for (int m = 0; m < 3 && !apart; m++)
            apart = blo[m] > hi[m] + margin || bhi[m] < lo[m] - margin;
        if (apart)
            continue;
        if (nf < 0)
            nf = pyramid_faces(scene, rig, P, Nu, V, mid, margin, fence);
        /* P's own patch reaches the pyramid at P, its apex: tested on its own below */
        if (!box_outside(fence, nf, blo, bhi) &&
            (p == self_patch || hierarchy_meets(scene, fence, nf, p)))
            out[n++] = p;
    }
    int own = 0;
    while (own < n && out[own] != self_patch)
        own++;
    if (own == n || !hint || self_patch < 0 || scene->occ->root[self_patch] < 0)
        return n;
    /* P's own patch: the parts about P in its point's frame (the lines', point_frame) against the
     * lowest elevation of the strip, seen from P at one of its corners (the elevation of a
     * direction has no minimum inside an arc between two directions above the horizon) */
    line_ctx c; /* the fields the parts' bounds read (self_params, quarter_bounds, cone_sine) */
    plane pyr[6], px, pz, zpos;
    double z0, low = INFINITY;
    point_frame(hint, scene, rig, P, Nu, pyr, &z0, &px, &pz, &zpos);
    c.s = scene, c.P = P, c.hint = hint, c.front_eps = FRONT_EPS * scene->size, c.tri[3] = pyr[5];
    for (int v = 0; v < 4; v++) {
        double d[3] = {V[v][0] - P[0], V[v][1] - P[1], V[v][2] - P[2]};
        low = mind(low, dot3(Nu, d) / sqrt(dot3(d, d)));
    }
    if (self_clear(&c, self_patch, fence, nf, low * (1.0 - 1e-9))) {
        memmove(out + own, out + own + 1, (size_t)(n - own - 1) * sizeof *out);
        n--;
    }
    return n;
}

void cl_self_hint_init(cl_self_hint *hint)
{
    memset(hint, 0, offsetof(cl_self_hint, chain));
    hint->patch = -1;
}

int32_t cl_line_visible_hint(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                             double dz, const double P[3], const double N[3], int32_t self_patch,
                             double tol, const int32_t *cand, int32_t ncand, double *iv_out,
                             int32_t max_iv, cl_walk_counts *counts, cl_self_hint *hint,
                             double closed[2], int32_t method, cl_shadow_sector *sector)
{
    double Nu[3], z0r;
    plane pyr[6];
    if (counts)
        *counts = (cl_walk_counts){0, 0, 0, 0};
    if (closed)
        closed[0] = closed[1] = 0.0;
    if (check_point(scene, P, N, Nu) || row < 0 || check_rig(rig, row) ||
        !isfinite(dy) || !isfinite(dz) || !isfinite(tol) || !(tol > 0.0) ||
        self_patch < -1 || self_patch >= scene->npatches || max_iv < 0 ||
        (max_iv > 0 && !iv_out) || (cand && (ncand < 0 || ncand > scene->npatches)) ||
        (method != CL_SHADOW_PENCIL && method != CL_SHADOW_CLIP))
        return CL_ERR_ARG;
    if (cand)
        for (int32_t k = 0; k < ncand; k++)
            if (cand[k] < 0 || cand[k] >= scene->npatches)
                return CL_ERR_ARG;
    tol = mind(tol, 0.5);
    line_ctx c; /* every field is set below; the cover's arrays are filled as it grows */
    c.cv.n = c.cv.overflow = c.cv.full = 0;
    c.cv.closed[0] = c.cv.closed[1] = 0.0;
    c.cv.xa = -INFINITY, c.cv.xb = INFINITY; /* never full before the line is known */
    c.walked = (cl_walk_counts){0, 0, 0, 0};
    c.hint = hint;
    deferred waiting[MAX_DEFER];
    double keep[DEFER_KEEP];
    c.defer = c.pencil = method == CL_SHADOW_PENCIL, c.ndefer = 0, c.deferred = waiting;
    c.keep = keep, c.nkeep = 0, c.keep_cap = sector && !sector->reuse ? 0 : DEFER_KEEP;
    plane zpos;
    point_frame(hint, scene, rig, P, Nu, pyr, &z0r, &c.px, &c.pz, &zpos);
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double ox = dot3(o, rig->axis);
    c.s = scene, c.P = P;
    c.z0 = z0r - dz;
    c.ys = dot3(o, rig->across) + rig->row_offset[row] + dy;
    if (!(c.z0 > 0.0))
        return 0; /* behind the rig (or its line): nothing emitted toward P */

    /* the row's tubes in front of the tangent plane: (T - P).N > 0 with
     * T - P = X axis + ys across - z0 normal, a half-line in X */
    double a = dot3(rig->axis, Nu);
    double b = c.ys * dot3(rig->across, Nu) - c.z0 * dot3(rig->normal, Nu);
    c.ga = a, c.gb = b, c.front_eps = FRONT_EPS * scene->size;
    double clo = -INFINITY, chi = INFINITY;
    if (fabs(a) <= 1e-15)
        clo = b > 0.0 ? -INFINITY : INFINITY;
    else if (a > 0.0)
        clo = -b / a;
    else
        chi = -b / a;
    c.cv.merge = 0.0;
    c.xa = INFINITY, c.xb = -INFINITY;
    for (int k = 0; k < rig->ntubes; k++) {
        double x0 = maxd(rig->tube_x0[k] + ox, clo), x1 = mind(rig->tube_x1[k] + ox, chi);
        if (!(x1 > x0))
            continue;
        if (c.xb > -INFINITY && x0 > c.xb)
            cover_add(&c.cv, c.xb, x0); /* the gap between tubes hides nothing: mark it done */
        c.xa = mind(c.xa, x0), c.xb = x1;
    }
    if (!(c.xb > c.xa))
        return 0;
    c.tol_x = cl_shadow_tol_x(rig, tol);
    c.cv.merge = 0.5 * c.tol_x;
    /* the gaps between tubes lie strictly inside [xa, xb]: none holds it */
    c.cv.xa = c.xa, c.cv.xb = c.xb;
    c.gain = c.z0 + maxd(fabs(c.xa), fabs(c.xb));

    /* C-plane-system planes of this line (all through P) */
    c.pd = local_plane(rig, P, 0, c.z0, -c.ys, 0);
    memcpy(c.ns, c.pd.a, sizeof c.ns);
    c.tri[0] = local_plane(rig, P, c.z0, 0, -c.xa, 0);
    c.tri[1] = local_plane(rig, P, -c.z0, 0, c.xb, 0);
    c.tri[2] = local_plane(rig, P, 0, 0, -1, c.z0);
    c.tri[3] = pyr[5];
    c.tri[4] = zpos;

    if (sector && (method != CL_SHADOW_PENCIL || !cand))
        sector = NULL;
    if (sector && sector->state == 0)
        sector_start(sector, rig, row, P, N, self_patch, cand, ncand, dot3(o, rig->across), z0r);
    if (sector && !sector_holds(sector, rig, row, P, N, self_patch, cand, ncand, c.ys, c.z0))
        sector = NULL;
    c.sec = sector, c.self_patch = self_patch, c.pos = -1;
    for (int k = 0; sector && k < 2; k++)
        memcpy(&c.wedge[k], sector->slab[k], sizeof c.wedge[k]);
    c.slope_g = sqrt(c.z0 * c.z0 + c.ys * c.ys) / c.z0;
    if (sector)
        sector_lines(&c, sector, cand, ncand, self_patch);
    else
        candidate_lines(&c, pyr, cand, ncand, self_patch);
    refine_deferred(&c);
    if (sector)
        sector_keep(sector);
    if (c.cv.overflow)
        return CL_ERR_LIMIT;
    if (counts)
        *counts = c.walked;

    /* the visible parts: [xa, xb] minus the occluded set (tube gaps included), in axis x; slivers
     * up to the merge width (half the tolerance) are dropped like the gaps between occluders */
    int32_t n = 0;
    double x = c.xa;
    for (int i = 0; i <= c.cv.n; i++) {
        double e = i < c.cv.n ? mind(c.cv.lo[i], c.xb) : c.xb;
        if (e - x > c.cv.merge) {
            if (n == max_iv)
                return CL_ERR_LIMIT;
            iv_out[2 * n] = x - ox, iv_out[2 * n + 1] = e - ox;
            n++;
        } else if (e > x) {
            gap_closed(&c.cv, e - x);
        }
        if (i < c.cv.n)
            x = maxd(x, c.cv.hi[i]);
        if (x >= c.xb)
            break;
    }
    if (closed)
        closed[0] = c.cv.closed[0], closed[1] = c.cv.closed[1];
    return n;
}

int32_t cl_line_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                        double dz, const double P[3], const double N[3], int32_t self_patch,
                        double tol, const int32_t *cand, int32_t ncand, double *iv_out,
                        int32_t max_iv, int64_t *nodes)
{
    return cl_line_visible_method(scene, rig, row, dy, dz, P, N, self_patch, tol, cand, ncand,
                                  iv_out, max_iv, nodes, CL_SHADOW_PENCIL);
}

int32_t cl_line_visible_method(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                               double dz, const double P[3], const double N[3],
                               int32_t self_patch, double tol, const int32_t *cand,
                               int32_t ncand, double *iv_out, int32_t max_iv, int64_t *nodes,
                               int32_t method)
{
    cl_walk_counts w;
    int32_t n = cl_line_visible_hint(scene, rig, row, dy, dz, P, N, self_patch, tol, cand, ncand,
                                     iv_out, max_iv, &w, NULL, NULL, method, NULL);
    if (nodes)
        *nodes = w.examined;
    return n;
}
