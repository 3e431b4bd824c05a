/*
 * Shadows (paper sec. 5): the parts of a row of tubes visible from a point P, by Bezier clipping.
 *
 * The C-plane coordinate system: P at the origin, X along the tubes (rig axis), Y across the rows
 * (rig across), Z toward the C-plane (minus the rig normal). The rotation is the rig's frame; per
 * point only the translation by P changes, so every test below is a plane function
 * a . (w x, w y, w z) + e w evaluated on the homogeneous world control points (no transformed copy
 * of the scene). The row's axis is the scan line Y = ys on the screen Z = z0; the scan plane
 * through P and that line is d = z0 Y - ys Z = 0 (eq. 5-6, scaled by z0), and a patch point Q in
 * it hides the axis point X' = z0 X / Z (the projection from P) when 0 < Z < z0.
 *
 * Hierarchy (cheap rejection first): (1) the patch bounds against the pyramid of P over the
 * C-plane (eq. 4) and P's tangent plane, (2) against the row's wedge (both sides of the scan
 * plane, the triangle P + the row's visible segment), (3) Bezier clipping with subdivision: a
 * sub-patch is dropped when its control points lie on one side of the scan plane, when its hull
 * cut by the scan plane lies outside the triangle or behind the tangent plane, or projects into
 * the part of the row already hidden. It is a leaf when its chords (the true crossings on its
 * edges, joined as marching squares pairs them) explain its projected range to tol, or it is
 * flat, or what it could still hide is below tol; the chords' projections are then occluded.
 * The visible parts are the tubes minus the union of the occluded intervals.
 * Everything lives on the stack: the function is called concurrently from many threads.
 */
#include "shadow.h"

#include "bezier.h"
#include "cl_internal.h"

#include <math.h>
#include <string.h>

#define MAX_COVER 1024   /* occluded intervals kept per line (more: CL_ERR_LIMIT) */
#define MAX_DEPTH 80     /* clipping/subdivision levels per patch (u and v together) */
#define NEAR_P 1e-6      /* crossings this close to P (times scene size) are ignored: no acne */
#define NEAR_SELF 1e-5   /* the same for P's own patch, whose P carries the hit's error */
#define FRONT_EPS 1e-9   /* occluders within this (times scene size) of P's tangent plane: none */
#define CLIP_MARGIN 1e-9 /* clipped ranges are widened by this (of the sub-patch) */
#define PARAM_MIN 1e-12  /* narrowest sub-patch kept by clipping (patch parameters) */
#define MAX_CP ((CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1))
#define NF 7             /* values per control point: scan plane, X, Z, the 4 wedge functions */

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

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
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

/* ------------------------------------------------------------------------------------------ */
/* The occluded part of the line: sorted disjoint intervals of local X. */
typedef struct {
    int n, overflow;
    double merge; /* gaps up to this are closed (slivers between neighbouring leaves) */
    double lo[MAX_COVER], hi[MAX_COVER];
} cover;

static void cover_add(cover *cv, double a, double b)
{
    if (!(b > a))
        return;
    int i = 0;
    while (i < cv->n && cv->hi[i] < a - cv->merge)
        i++;
    int j = i;
    while (j < cv->n && cv->lo[j] <= b + cv->merge) {
        if (cv->lo[j] < a)
            a = cv->lo[j];
        if (cv->hi[j] > b)
            b = cv->hi[j];
        j++;
    }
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
    plane pd;        /* the scan plane, as signed distance (eq. 5-6) */
    plane tri[5];    /* the wedge: X' >= xa, X' <= xb, Z <= z0, front of the tangent plane, Z > 0 */
    cover cv;
    int64_t nodes;
} line_ctx;

typedef struct {
    double u0, u1, v0, v1;
    int depth;
} node;

/* The rig's unit frame: axis, across and the emitting normal. */
typedef struct {
    double ax[3], ac[3], nm[3];
} rig_frame;


/* Plane through P from the C-plane-system linear form alpha X + beta Y + gamma Z + c, scaled to
 * unit gradient (so its values are distances). */
static plane local_plane(const rig_frame *f, const double P[3], double alpha, double beta,
                         double gamma, double c)
{
    plane p;
    for (int k = 0; k < 3; k++)
        p.a[k] = alpha * f->ax[k] + beta * f->ac[k] - gamma * f->nm[k];
    double l = sqrt(dot3(p.a, p.a));
    if (!(l > 0.0))
        l = 1.0;
    for (int k = 0; k < 3; k++)
        p.a[k] /= l;
    p.e = (-dot3(p.a, P) * l + c) / l;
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
 * corner e+1) meets the scan plane, given opposite signs at its ends: Illinois false position on
 * the edge's Bezier function d (homogeneous values, whose sign is the distance's), then the point
 * by de Casteljau. Returns the edge parameter and writes the Euclidean point. */
static double edge_crossing(const line_ctx *c, const double *cp, int du, int dv, int e, double Q[3])
{
    int n = e & 1 ? dv : du;
    double h[4 * (CL_MAX_DEGREE + 1)], f[CL_MAX_DEGREE + 1], tmp[4 * (CL_MAX_DEGREE + 1)];
    for (int k = 0; k <= n; k++) {
        int idx = e == 0 ? k * (dv + 1) : e == 1 ? du * (dv + 1) + k
                : e == 2 ? (du - k) * (dv + 1) + dv : dv - k;
        memcpy(h + 4 * k, cp + 4 * idx, 4 * sizeof(double));
        f[k] = dot3(c->pd.a, h + 4 * k) + c->pd.e * h[4 * k + 3];
    }
    double t0 = 0.0, t1 = 1.0, f0 = f[0], f1 = f[n], t = 0.0;
    int side = 0;
    for (int it = 0; it < 60 && t1 - t0 > 1e-12; it++) {
        t = f0 == f1 ? 0.5 * (t0 + t1) : t0 + (t1 - t0) * f0 / (f0 - f1);
        if (!(t > t0 && t < t1))
            t = 0.5 * (t0 + t1);
        memcpy(tmp, f, (size_t)(n + 1) * sizeof(double));
        for (int r = 1; r <= n; r++)
            for (int k = 0; k <= n - r; k++)
                tmp[k] = (1.0 - t) * tmp[k] + t * tmp[k + 1];
        double ft = tmp[0];
        if (ft == 0.0)
            break;
        if ((ft < 0.0) == (f0 < 0.0)) {
            t0 = t, f0 = ft;
            if (side == -1)
                f1 *= 0.5; /* Illinois: halve the stale end so the bracket shrinks on both sides */
            side = -1;
        } else {
            t1 = t, f1 = ft;
            if (side == 1)
                f0 *= 0.5;
            side = 1;
        }
    }
    for (int r = 1; r <= n; r++)
        for (int k = 0; k <= n - r; k++)
            for (int m = 0; m < 4; m++)
                h[4 * k + m] = (1.0 - t) * h[4 * k + m] + t * h[4 * (k + 1) + m];
    for (int m = 0; m < 3; m++)
        Q[m] = h[m] / h[3];
    return t;
}

/* The crossing of the sub-patch with the scan plane as chords: marching squares on the corners
 * says which edges are crossed and how the crossings pair up; each crossing is the edge's true
 * point on the plane (so a chord's ends lie on the occluding curve), each segment clipped to
 * the wedge, projected from P (a straight segment with Z > 0 projects onto the interval between its
 * ends' projections) and kept only where the patch is on its face (trims: tested at the segment's
 * middle). Writes up to 2 intervals of local X to lo/hi and returns their count. */
static int node_chords(line_ctx *c, int p, const node *nd, const double *cp, int du, int dv,
                       const double C[4][3], double lo[2], double hi[2])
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
        double t = edge_crossing(c, cp, du, dv, e, Q[n]);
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
        if (!cl_scene_in_trim(c->s, p, nd->u0 + su * (nd->u1 - nd->u0),
                              nd->v0 + sv * (nd->v1 - nd->v0)))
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

/* One vertex of a sub-patch's hull cut by the scan plane, at t on the segment between two control
 * points' values fa -> fb: the wedge functions' extremes, the least Z, the projection's range. */
static inline void hull_vertex(const line_ctx *c, const double *fa, const double *fb, double t,
                               double fmaxv[4], double fminv[4], double *zmin, double *xlo,
                               double *xhi)
{
    for (int m = 0; m < 4; m++) {
        double f = fa[3 + m] + t * (fb[3 + m] - fa[3 + m]);
        fmaxv[m] = maxd(fmaxv[m], f), fminv[m] = mind(fminv[m], f);
    }
    double Z = fa[2] + t * (fb[2] - fa[2]);
    *zmin = mind(*zmin, Z);
    if (Z > 0.0) {
        double xp = c->z0 * (fa[1] + t * (fb[1] - fa[1])) / Z;
        *xlo = mind(*xlo, xp), *xhi = maxd(*xhi, xp);
    }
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

/* Widens [*a, *b] (inside [lo, hi]) to at least PARAM_MIN. */
static void widen(double *a, double *b, double lo, double hi)
{
    if (*b - *a >= PARAM_MIN)
        return;
    double m = 0.5 * (*a + *b);
    *a = maxd(lo, m - 0.5 * PARAM_MIN), *b = mind(hi, m + 0.5 * PARAM_MIN);
}

/* Does the sub-patch's parameter box meet one of its face's trim curves (Liang-Barsky clipping of
 * each trim segment to the box)? If not, the box is wholly on the face or wholly off it. */
static int node_meets_trim(const cl_scene *s, int p, const node *nd)
{
    int f = s->face[p];
    if (f < 0)
        return 0;
    const double *dm = s->domain + 4 * p;
    double box[4] = {dm[0] + nd->u0 * (dm[1] - dm[0]), dm[0] + nd->u1 * (dm[1] - dm[0]),
                     dm[2] + nd->v0 * (dm[3] - dm[2]), dm[2] + nd->v1 * (dm[3] - dm[2])};
    for (int k = s->face_loop_offset[f]; k < s->face_loop_offset[f + 1]; k++) {
        int a = s->loop_vertex_offset[k], b = s->loop_vertex_offset[k + 1];
        for (int i = a; i < b; i++) {
            const double *p0 = s->loop_uv + 2 * i, *p1 = s->loop_uv + 2 * (i + 1 < b ? i + 1 : a);
            double t0 = 0.0, t1 = 1.0;
            int in = 1;
            for (int c = 0; c < 2 && in; c++) {
                double d = p1[c] - p0[c], lo = box[2 * c], hi = box[2 * c + 1];
                if (d == 0.0) {
                    in = p0[c] >= lo && p0[c] <= hi;
                    continue;
                }
                double ta = (lo - p0[c]) / d, tb = (hi - p0[c]) / d;
                t0 = maxd(t0, mind(ta, tb)), t1 = mind(t1, maxd(ta, tb));
                in = t0 <= t1;
            }
            if (in)
                return 1;
        }
    }
    return 0;
}

/* The occluded intervals of one patch, depth first over its clipped and split sub-patches. */
static void patch_occlusion(line_ctx *c, int p, double near)
{
    double near2 = near * near;
    const cl_scene *s = c->s;
    int du = s->degree[2 * p], dv = s->degree[2 * p + 1], ncp = (du + 1) * (dv + 1);
    const double *root = cl_patch_cp(s, p);
    double buf[4 * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    double d[(CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    double fv[NF * (CL_MAX_DEGREE + 1) * (CL_MAX_DEGREE + 1)];
    int neg[MAX_CP], pos[MAX_CP]; /* control points below and above the scan plane */
    node stack[MAX_DEPTH + 2];
    int top = 0;
    stack[top++] = (node){0.0, 1.0, 0.0, 1.0, 0};
    const int corner[4] = {0, du * (dv + 1), du * (dv + 1) + dv, dv};
    while (top > 0) {
        node nd = stack[--top];
        if (c->cv.overflow || cover_gap(&c->cv, c->xa, c->xb) <= 0.0)
            return; /* the row is hidden already */
        c->nodes++;
        const double *cp = root;
        if (nd.u0 > 0.0 || nd.u1 < 1.0 || nd.v0 > 0.0 || nd.v1 < 1.0) {
            cl_bez_sub_patch(root, du, dv, nd.u0, nd.u1, nd.v0, nd.v1, buf);
            cp = buf;
        }
        double C[4][3];
        for (int k = 0; k < 4; k++)
            for (int i = 0; i < 3; i++)
                C[k][i] = cp[4 * corner[k] + i] / cp[4 * corner[k] + 3];
        /* per control point: the scan-plane distance and the affine functions of the wedge */
        double dmin = INFINITY, dmax = -INFINITY, r2 = 0.0, dev = 0.0;
        for (int i = 0; i <= du; i++)
            for (int j = 0; j <= dv; j++) {
                int k = i * (dv + 1) + j;
                const double *h = cp + 4 * k;
                double E[3] = {h[0] / h[3], h[1] / h[3], h[2] / h[3]}, *f = fv + NF * k;
                d[k] = dot3(c->pd.a, h) + c->pd.e * h[3];
                dmin = mind(dmin, d[k]), dmax = maxd(dmax, d[k]);
                f[0] = pl_at(&c->pd, E), f[1] = pl_at(&c->px, E), f[2] = pl_at(&c->pz, E);
                for (int m = 0; m < 4; m++)
                    f[3 + m] = pl_at(c->tri + m, E);
                double rr = 0.0;
                for (int m = 0; m < 3; m++)
                    rr += (E[m] - c->P[m]) * (E[m] - c->P[m]);
                r2 = maxd(r2, rr);
                /* distance of the control point from the corners' bilinear (flatness) */
                double su = (double)i / du, sv = (double)j / dv, dd = 0.0;
                for (int m = 0; m < 3; m++) {
                    double b = (1 - su) * (1 - sv) * C[0][m] + su * (1 - sv) * C[1][m] +
                               su * sv * C[2][m] + (1 - su) * sv * C[3][m];
                    dd += (E[m] - b) * (E[m] - b);
                }
                dev = maxd(dev, dd);
            }
        if (dmin > 0.0 || dmax < 0.0 || r2 <= near2)
            continue; /* one side of the scan plane, or all next to P */
        /* The crossing lies in the hull of the control points cut by the scan plane: a polygon
         * whose vertices are where the segments joining control points of opposite sides meet the
         * plane. Over it the wedge functions and the projection x' = z0 X / Z (linear-fractional,
         * so extreme at vertices) are bounded much more tightly than over the whole hull. */
        double fmaxv[4] = {-INFINITY, -INFINITY, -INFINITY, -INFINITY};
        double fminv[4] = {INFINITY, INFINITY, INFINITY, INFINITY};
        double zmin = INFINITY, xlo = INFINITY, xhi = -INFINITY;
        int nneg = 0, npos = 0;
        for (int a = 0; a < ncp; a++) {
            double da = fv[NF * a];
            if (da < 0.0)
                neg[nneg++] = a;
            else if (da > 0.0)
                pos[npos++] = a;
            else /* on the plane: a vertex itself */
                hull_vertex(c, fv + NF * a, fv + NF * a, 0.0, fmaxv, fminv, &zmin, &xlo, &xhi);
        }
        for (int a = 0; a < nneg; a++) {
            const double *fa = fv + NF * neg[a];
            for (int b = 0; b < npos; b++) {
                const double *fb = fv + NF * pos[b];
                hull_vertex(c, fa, fb, fa[0] / (fa[0] - fb[0]), fmaxv, fminv, &zmin, &xlo, &xhi);
            }
        }
        /* outside the wedge: beyond xa or xb, beyond the tube line, behind the tangent plane */
        if (fmaxv[0] <= 0.0 || fmaxv[1] <= 0.0 || fmaxv[2] <= 0.0 || fmaxv[3] <= 0.0)
            continue;
        double lo = c->xa, hi = c->xb;
        if (zmin > 0.0)
            lo = maxd(lo, xlo), hi = mind(hi, xhi);
        if (!(hi >= lo))
            continue;
        /* An acne bound (with the ball of radius near around P where crossings are ignored): a
         * point q of the cut hull outside the ball sees what it hides at the elevation of q, whose
         * sine is at most maxN / near, maxN bounding the cut hull's height above P's tangent
         * plane. So the sub-patch can hide only the parts of [lo, hi] seen that low: if less than
         * tol_x of them is still open, it is done (a sliver next to the horizon at most). */
        if (low_open(c, lo, hi, (fmaxv[3] + c->front_eps) / near) <= c->tol_x)
            continue;
        double open = cover_gap(&c->cv, lo, hi);
        if (open <= 0.0)
            continue; /* projects into the part already hidden (or onto a point) */
        /* flat: the surface is within dev + twist of the corners' plane; moved by that much across
         * a plane at angle theta to the scan plane, the crossing moves dev/sin(theta), which the
         * projection from P magnifies by at most gain / Z */
        int flat = 0;
        if (zmin > 0.0) {
            double eu[3], ev[3], nq[3], tw = 0.0;
            for (int m = 0; m < 3; m++) {
                eu[m] = C[1][m] - C[0][m] + C[2][m] - C[3][m];
                ev[m] = C[3][m] - C[0][m] + C[2][m] - C[1][m];
                double t = 0.25 * (C[0][m] - C[1][m] + C[2][m] - C[3][m]);
                tw += t * t;
            }
            nq[0] = eu[1] * ev[2] - eu[2] * ev[1];
            nq[1] = eu[2] * ev[0] - eu[0] * ev[2];
            nq[2] = eu[0] * ev[1] - eu[1] * ev[0];
            double ln = sqrt(dot3(nq, nq));
            if (ln > 0.0) {
                double x[3] = {nq[1] * c->ns[2] - nq[2] * c->ns[1],
                               nq[2] * c->ns[0] - nq[0] * c->ns[2],
                               nq[0] * c->ns[1] - nq[1] * c->ns[0]};
                double sin_t = sqrt(dot3(x, x)) / ln;
                double err = (sqrt(dev) + sqrt(tw)) * c->gain / zmin;
                flat = err <= 0.25 * c->tol_x * sin_t;
            }
        }
        /* a leaf when the chords are trusted (flat), or when they leave at most tol_x of the hull's
         * projected range unexplained (the true occlusion lies between the two), both only where no
         * trim curve crosses the sub-patch; or when what is still open there is below tol_x */
        double alo[2], ahi[2], chord = 0.0;
        int nch = zmin > 0.0 ? node_chords(c, p, &nd, cp, du, dv, C, alo, ahi) : 0;
        for (int m = 0; m < nch; m++)
            chord += ahi[m] - alo[m];
        /* the chords bound the occlusion from inside only if the whole cut lies where a crossing
         * does hide (between P and the row, in front of the tangent plane): a crossing curve
         * that leaves that region between the chord's ends need not cover the chord's projection
         * (nor one through P, where Z = 0: hence the margin) */
        int inside = zmin > c->front_eps && fminv[2] > 0.0 && fminv[3] > 0.0;
        int tight = inside && hi - lo - chord <= c->tol_x;
        int uniform = !node_meets_trim(s, p, &nd);
        if (zmin > 0.0 &&
            ((uniform && (flat || tight)) || open <= c->tol_x || nd.depth >= MAX_DEPTH)) {
            for (int m = 0; m < nch; m++)
                cover_add(&c->cv, alo[m], ahi[m]);
            continue;
        }
        if (nd.depth >= MAX_DEPTH)
            continue; /* straddles Z = 0 at the finest level: only next to P, which is excluded */
        /* Bezier clipping: the parameter ranges where the hull of d meets zero */
        double ulo, uhi, vlo, vhi;
        if (!cl_bez_clip_range(d, du, dv, 0, &ulo, &uhi) ||
            !cl_bez_clip_range(d, du, dv, 1, &vlo, &vhi))
            continue;
        /* a root on the range's end lands on the sub-patch's edge, where rounding may move it
         * just outside: keep a margin */
        ulo = maxd(0.0, ulo - CLIP_MARGIN), uhi = mind(1.0, uhi + CLIP_MARGIN);
        vlo = maxd(0.0, vlo - CLIP_MARGIN), vhi = mind(1.0, vhi + CLIP_MARGIN);
        double w = nd.u1 - nd.u0, h = nd.v1 - nd.v0;
        node k = {nd.u0 + ulo * w, nd.u0 + uhi * w, nd.v0 + vlo * h, nd.v0 + vhi * h,
                  nd.depth + 1};
        /* a crossing along a parameter line clips to zero width: keep a sliver of it to split */
        widen(&k.u0, &k.u1, nd.u0, nd.u1);
        widen(&k.v0, &k.v1, nd.v0, nd.v1);
        if ((k.u1 - k.u0) > 0.8 * w && (k.v1 - k.v0) > 0.8 * h) {
            /* clipping stalls along the crossing curve: halve the longer side (in space) */
            double lu = 0.0, lv = 0.0;
            for (int m = 0; m < 3; m++) {
                lu += fabs(C[1][m] - C[0][m]) + fabs(C[2][m] - C[3][m]);
                lv += fabs(C[3][m] - C[0][m]) + fabs(C[2][m] - C[1][m]);
            }
            node k2 = k;
            if (lu >= lv)
                k.u1 = k2.u0 = 0.5 * (k.u0 + k.u1);
            else
                k.v1 = k2.v0 = 0.5 * (k.v0 + k.v1);
            if (!(k.u1 > k.u0 && k.v1 > k.v0 && k2.u1 > k2.u0 && k2.v1 > k2.v0))
                continue; /* below double resolution */
            stack[top++] = k2;
        }
        if (k.u1 > k.u0 && k.v1 > k.v0)
            stack[top++] = k;
        else /* the crossing collapsed to a parameter line */
            for (int m = 0; m < nch; m++)
                cover_add(&c->cv, alo[m], ahi[m]);
    }
}

/* ------------------------------------------------------------------------------------------ */
static int finite3(const double v[3])
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

static int unit3(const double v[3], double out[3])
{
    double l = sqrt(dot3(v, v));
    if (!finite3(v) || !(l > 0.0) || !isfinite(l))
        return -1;
    for (int k = 0; k < 3; k++)
        out[k] = v[k] / l;
    return 0;
}

static int check_rig(const cl_rig *rig, rig_frame *f)
{
    if (!rig || unit3(rig->axis, f->ax) || unit3(rig->across, f->ac) ||
        unit3(rig->normal, f->nm) || !finite3(rig->origin))
        return CL_ERR_ARG;
    if (fabs(dot3(f->ax, f->ac)) > 1e-6 || fabs(dot3(f->ax, f->nm)) > 1e-6 ||
        fabs(dot3(f->ac, f->nm)) > 1e-6)
        return CL_ERR_ARG;
    if (!isfinite(rig->radius) || rig->radius < 0.0 || rig->nrows < 1 || !rig->row_offset ||
        rig->ntubes < 0 ||
        (rig->ntubes > 0 && (!rig->tube_x0 || !rig->tube_x1)))
        return CL_ERR_ARG;
    for (int r = 0; r < rig->nrows; r++)
        if (!isfinite(rig->row_offset[r]))
            return CL_ERR_ARG;
    for (int k = 0; k < rig->ntubes; k++)
        if (!isfinite(rig->tube_x0[k]) || !isfinite(rig->tube_x1[k]) ||
            rig->tube_x1[k] < rig->tube_x0[k] || (k > 0 && rig->tube_x0[k] < rig->tube_x1[k - 1]))
            return CL_ERR_ARG;
    return CL_OK;
}

/* The pyramid of P over the C-plane rectangle (eq. 4) with the tangent plane: 6 half-spaces. */
static void rig_pyramid(const cl_rig *rig, const rig_frame *f, const double P[3], const double N[3],
                        double size, plane out[6], double *z0)
{
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double ox = dot3(o, f->ax), oy = dot3(o, f->ac);
    *z0 = -dot3(o, f->nm);
    double xmin = rig->ntubes ? rig->tube_x0[0] + ox : ox, xmax =
        rig->ntubes ? rig->tube_x1[rig->ntubes - 1] + ox : ox;
    double ymin = INFINITY, ymax = -INFINITY;
    for (int r = 0; r < rig->nrows; r++)
        ymin = mind(ymin, rig->row_offset[r] + oy), ymax = maxd(ymax, rig->row_offset[r] + oy);
    /* widened by the tube radius so that it holds the penumbra option's offset lines too */
    ymin -= rig->radius, ymax += rig->radius;
    out[0] = local_plane(f, P, *z0, 0, -xmin, 0);
    out[1] = local_plane(f, P, -*z0, 0, xmax, 0);
    out[2] = local_plane(f, P, 0, *z0, -ymin, 0);
    out[3] = local_plane(f, P, 0, -*z0, ymax, 0);
    out[4] = local_plane(f, P, 0, 0, -1, *z0 + rig->radius);
    for (int k = 0; k < 3; k++)
        out[5].a[k] = N[k];
    out[5].e = -dot3(N, P) - FRONT_EPS * size;
}

static int box_outside(const plane *pl, int npl, const double lo[3], const double hi[3])
{
    for (int k = 0; k < npl; k++)
        if (pl_box_max(pl + k, lo, hi) <= 0.0)
            return 1;
    return 0;
}

static int check_point(const cl_scene *s, const double P[3], const double N[3], double Nu[3])
{
    if (!s || !P || !N || !finite3(P) || unit3(N, Nu))
        return CL_ERR_ARG;
    return CL_OK;
}

int32_t cl_shadow_candidates(const cl_scene *scene, const cl_rig *rig, const double P[3],
                             const double N[3], int32_t *cand, int32_t max_cand)
{
    rig_frame f;
    double Nu[3], z0;
    plane pyr[6];
    if (check_point(scene, P, N, Nu) || check_rig(rig, &f) || max_cand < 0 ||
        (max_cand > 0 && !cand))
        return CL_ERR_ARG;
    rig_pyramid(rig, &f, P, Nu, scene->size, pyr, &z0);
    if (!(z0 > 0.0))
        return 0;
    int32_t n = 0;
    for (int p = 0; p < scene->npatches; p++) {
        if (box_outside(pyr, 6, scene->lo + 3 * p, scene->hi + 3 * p))
            continue;
        if (n == max_cand)
            return CL_ERR_LIMIT;
        cand[n++] = p;
    }
    return n;
}

int32_t cl_line_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                        double dz, const double P[3], const double N[3], int32_t self_patch,
                        double tol, const int32_t *cand, int32_t ncand, double *iv_out,
                        int32_t max_iv, int64_t *nodes)
{
    rig_frame f;
    double Nu[3], z0r;
    plane pyr[6];
    if (nodes)
        *nodes = 0;
    if (check_point(scene, P, N, Nu) || check_rig(rig, &f) || row < 0 || row >= rig->nrows ||
        !isfinite(dy) || !isfinite(dz) || !isfinite(tol) || !(tol > 0.0) ||
        self_patch < -1 || self_patch >= scene->npatches || max_iv < 0 ||
        (max_iv > 0 && !iv_out) || (cand && (ncand < 0 || ncand > scene->npatches)))
        return CL_ERR_ARG;
    if (cand)
        for (int32_t k = 0; k < ncand; k++)
            if (cand[k] < 0 || cand[k] >= scene->npatches)
                return CL_ERR_ARG;
    tol = mind(tol, 0.5);
    rig_pyramid(rig, &f, P, Nu, scene->size, pyr, &z0r);
    line_ctx c; /* every field is set below; the cover's arrays are filled as it grows */
    c.cv.n = c.cv.overflow = 0;
    c.nodes = 0;
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double ox = dot3(o, f.ax);
    c.s = scene, c.P = P;
    c.z0 = z0r - dz;
    c.ys = dot3(o, f.ac) + rig->row_offset[row] + dy;
    if (!(c.z0 > 0.0))
        return 0; /* behind the rig (or its line): nothing emitted toward P */

    /* the row's tubes in front of the tangent plane: (T - P).N > 0 with
     * T - P = X axis + ys across - z0 normal, a half-line in X */
    double a = dot3(f.ax, Nu), b = c.ys * dot3(f.ac, Nu) - c.z0 * dot3(f.nm, Nu);
    c.ga = a, c.gb = b, c.front_eps = FRONT_EPS * scene->size;
    double clo = -INFINITY, chi = INFINITY;
    if (fabs(a) <= 1e-15)
        clo = b > 0.0 ? -INFINITY : INFINITY;
    else if (a > 0.0)
        clo = -b / a;
    else
        chi = -b / a;
    double len = INFINITY;
    c.cv.merge = 0.0;
    c.xa = INFINITY, c.xb = -INFINITY;
    for (int k = 0; k < rig->ntubes; k++) {
        double x0 = rig->tube_x0[k] + ox, x1 = rig->tube_x1[k] + ox;
        if (x1 > x0)
            len = mind(len, x1 - x0);
        x0 = maxd(x0, clo), x1 = mind(x1, chi);
        if (!(x1 > x0))
            continue;
        if (c.xb > -INFINITY && x0 > c.xb)
            cover_add(&c.cv, c.xb, x0); /* the gap between tubes hides nothing: mark it done */
        c.xa = mind(c.xa, x0), c.xb = x1;
    }
    if (!(c.xb > c.xa))
        return 0;
    c.tol_x = tol * len;
    c.cv.merge = 0.5 * c.tol_x;
    c.gain = c.z0 + maxd(fabs(c.xa), fabs(c.xb));

    /* C-plane-system planes of this line (all through P) */
    c.px = local_plane(&f, P, 1, 0, 0, 0);
    c.pz = local_plane(&f, P, 0, 0, 1, 0);
    c.pd = local_plane(&f, P, 0, c.z0, -c.ys, 0);
    memcpy(c.ns, c.pd.a, sizeof c.ns);
    c.tri[0] = local_plane(&f, P, c.z0, 0, -c.xa, 0);
    c.tri[1] = local_plane(&f, P, -c.z0, 0, c.xb, 0);
    c.tri[2] = local_plane(&f, P, 0, 0, -1, c.z0);
    c.tri[3] = pyr[5];
    c.tri[4] = local_plane(&f, P, 0, 0, 1, -1e-12 * scene->size);

    double near = NEAR_P * scene->size, near_self = NEAR_SELF * scene->size;
    int32_t count = cand ? ncand : scene->npatches;
    for (int32_t k = 0; k < count; k++) {
        int p = cand ? cand[k] : k;
        const double *lo = scene->lo + 3 * p, *hi = scene->hi + 3 * p;
        /* (1) the pyramid over the C-plane, eq. (4), when the caller did not do it per rig */
        if (!cand && box_outside(pyr, 6, lo, hi))
            continue;
        /* (2) the row's wedge: both sides of the scan plane, inside the triangle */
        if (pl_box_min(&c.pd, lo, hi) > 0.0 || pl_box_max(&c.pd, lo, hi) < 0.0 ||
            box_outside(c.tri, 4, lo, hi))
            continue;
        /* (3) Bezier clipping */
        double r = p == self_patch ? near_self : near;
        patch_occlusion(&c, p, r);
        if (c.cv.overflow)
            return CL_ERR_LIMIT;
        if (cover_gap(&c.cv, c.xa, c.xb) <= 0.0)
            break; /* a tube fully hidden needs no more patches */
    }
    if (nodes)
        *nodes = c.nodes;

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
        }
        if (i < c.cv.n)
            x = maxd(x, c.cv.hi[i]);
        if (x >= c.xb)
            break;
    }
    return n;
}

int cl_penumbra_offsets(const cl_rig *rig, int32_t row, const double P[3], int32_t lines,
                        double *dy, double *dz)
{
    rig_frame f;
    if (check_rig(rig, &f) || !P || !finite3(P) || row < 0 || row >= rig->nrows || lines < 1 ||
        !dy || !dz)
        return CL_ERR_ARG;
    /* the axis point nearest P minus P, in (across, normal) parts; the strip's direction is
     * perpendicular to it in that plane */
    double o[3] = {rig->origin[0] - P[0], rig->origin[1] - P[1], rig->origin[2] - P[2]};
    double sa = dot3(o, f.ac) + rig->row_offset[row], sn = dot3(o, f.nm), l = hypot(sa, sn);
    double ua = l > 0.0 ? -sn / l : 1.0, un = l > 0.0 ? sa / l : 0.0;
    for (int32_t k = 0; k < lines; k++) {
        double t = rig->radius * (2.0 * (k + 0.5) / lines - 1.0);
        dy[k] = ua * t, dz[k] = un * t;
    }
    return CL_OK;
}

int32_t cl_row_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, const double P[3],
                       const double N[3], int32_t self_patch, double tol, double *iv_out,
                       int32_t max_iv)
{
    return cl_line_visible(scene, rig, row, 0.0, 0.0, P, N, self_patch, tol, NULL, 0, iv_out,
                           max_iv, NULL);
}
