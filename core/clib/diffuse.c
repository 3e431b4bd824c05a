/*
 * Diffuse illuminance from a row of parallel tubes (sec. 3, eq. (1)-(2)): Lambert's contour
 * integral over each tube's visible outline (the paper's rotated strip, or the exact true
 * cylinder), clipped at P's tangent plane and cut at the visible intervals of sec. 5.
 * The outline, the numerics and the tests: docs/algorithms.md, "Diffuse light of a tube".
 */
#include "diffuse.h"

#include "cl_internal.h"
#include "outline.h"
#include "vec3.h"

#include <math.h>
#include <string.h>

/* a tube's outline: 2 long lines and 2 straight ends split at most once each by the tangent
 * plane, an arc at most twice: at most 10 pieces */
#define MAX_PIECES 16


/* atan(q) / q for |q| < 1/10 by its series 1 - q^2/3 + q^4/5 - ... to q^14 (the next term is
 * below 0.1^16 / 17 relative): much cheaper than atan2 for the many small angles (the short edges
 * of a strip, everything far away). */
static inline double atan_over_q(double q)
{
    static const double c[7] = {1.0 / 13.0, 1.0 / 11.0, 1.0 / 9.0, 1.0 / 7.0, 1.0 / 5.0,
                                1.0 / 3.0, 1.0};
    double q2 = q * q, s = 1.0 / 15.0;
    for (int i = 0; i < 7; i++)
        s = c[i] - q2 * s;
    return s;
}

/* atan2(y, x) / y for y > 0: the angle per unit of |a x b|. */
static inline double angle_over(double y, double x)
{
    return y < 0.1 * x ? atan_over_q(y / x) / x : atan2(y, x) / y;
}

/* atan2(y, x), by the series when |y| < x / 10. */
static inline double atan2_small(double y, double x)
{
    return fabs(y) < 0.1 * x ? (y / x) * atan_over_q(y / x) : atan2(y, x);
}

/* eq. (1) for the edge a -> b (vectors from P): beta * cos(delta) with beta = atan2(|a x b|, a.b),
 * written (N . (a x b)) * beta / |a x b| so that small angles keep their relative accuracy. */
static double edge_term(const double a[3], const double b[3], const double N[3])
{
    double c[3];
    cross3(a, b, c);
    double cn = sqrt(dot3(c, c));
    if (!(cn > 0.0))
        return 0.0; /* a zero-length edge or one pointing at P: subtends no area */
    return dot3(N, c) * angle_over(cn, dot3(a, b));
}

/* The row seen from P, lengths divided by `scale`; t = (axis coordinate - xP) / scale. */
typedef struct {
    double N[3];          /* unit receiver normal */
    double a[3];          /* unit axis */
    double w[3];          /* from the axis to P, perpendicular to the axis */
    double D;             /* |w| */
    double xP;            /* axis coordinate of P (unscaled) */
    double scale;
    double r;             /* radius */
    double uhat[3], ehat[3]; /* unit toward P, and axis x uhat */
    double nu, ne, na;    /* N . uhat, N . ehat, N . axis */
    double phi0;          /* the facing arc is phi in [-phi0, phi0], cos(phi0) = r / D */
    double cos_phi0, tan_half_phi0;
    double u[2][3];       /* from P to the two long lines (perpendicular to the axis) */
    double rho[2];        /* distances from P to the long lines */
    double cosd[2];       /* eq. (2): cos(delta) of the plane (P, long line), edge along +axis */
    double hu[2];         /* height over the tangent plane of line k at t: hu[k] + t * na */
    double hw, harc;      /* end circle at t: centre height hw + t * na, radius of its heights */
} row_view;

/* A part of the outline between two points (vectors from P) and its eq. (1) contribution. */
typedef struct {
    double s[3], e[3];
    double val;
    int in; /* in front of P's tangent plane */
} piece;

typedef struct {
    piece p[MAX_PIECES];
    int n;
} outline;

static piece *new_piece(outline *o)
{
    return o->n < MAX_PIECES ? &o->p[o->n++] : NULL;
}

static void line_point(const row_view *rv, int k, double t, double out[3])
{
    for (int j = 0; j < 3; j++)
        out[j] = rv->u[k][j] + t * rv->a[j];
}

/* Long line k from ta to tb, split where it crosses the tangent plane. eq. (2): the plane (P, line)
 * is the row's, so a piece [lo, hi] gives cos(delta_k) * beta with beta = atan2((hi - lo) rho,
 * rho^2 + lo hi), the angle between u + lo axis and u + hi axis. */
static void add_line(outline *o, const row_view *rv, int k, double ta, double tb)
{
    double cut[3] = {ta, tb, tb};
    int nc = 2;
    if (rv->na != 0.0) {
        double tc = -rv->hu[k] / rv->na;
        if ((tc - ta) * (tc - tb) < 0.0) {
            cut[1] = tc;
            nc = 3;
        }
    }
    double rho = rv->rho[k], dir = tb > ta ? 1.0 : -1.0;
    for (int i = 0; i + 1 < nc; i++) {
        piece *q = new_piece(o);
        if (!q)
            return;
        double lo = fmin(cut[i], cut[i + 1]), hi = fmax(cut[i], cut[i + 1]);
        line_point(rv, k, cut[i], q->s);
        line_point(rv, k, cut[i + 1], q->e);
        q->in = rv->hu[k] + 0.5 * (cut[i] + cut[i + 1]) * rv->na > 0.0;
        double y = (hi - lo) * rho;
        q->val = q->in && y > 0.0 ? dir * rv->cosd[k] * y * angle_over(y, rho * rho + lo * hi)
                                  : 0.0;
    }
}

/* The straight edge across at t from line i to line j (a strip's short edge, or a cut). */
static void add_across(outline *o, const row_view *rv, double t, int i, int j)
{
    double A[3], B[3], M[3];
    line_point(rv, i, t, A);
    line_point(rv, j, t, B);
    double ha = dot3(rv->N, A), hb = dot3(rv->N, B);
    const double *pts[3] = {A, B, B};
    int np = 2;
    if ((ha > 0.0) != (hb > 0.0)) {
        double s = ha / (ha - hb);
        for (int k = 0; k < 3; k++)
            M[k] = A[k] + s * (B[k] - A[k]);
        pts[1] = M;
        np = 3;
    }
    for (int k = 0; k + 1 < np; k++) {
        piece *q = new_piece(o);
        if (!q)
            return;
        memcpy(q->s, pts[k], sizeof q->s);
        memcpy(q->e, pts[k + 1], sizeof q->e);
        double mid[3];
        for (int m = 0; m < 3; m++)
            mid[m] = 0.5 * (q->s[m] + q->e[m]);
        q->in = dot3(rv->N, mid) > 0.0;
        q->val = q->in ? edge_term(q->s, q->e, rv->N) : 0.0;
    }
}

/* A point of an end circle, phi from uhat toward ehat, with tan(phi/2) and cos(phi) for the
 * closed form. The arc's ends are the silhouette points: there the row's values are used (no trig),
 * and the point is the long line's end, so the outline closes exactly; phi itself is +-phi0 there,
 * which only an arc split by the tangent plane needs (add_arc sets it). */
typedef struct {
    double phi, tan_half, cosp;
    double pt[3];
} arc_node;

static void arc_end_node(const row_view *rv, int k, double t, arc_node *n)
{
    double sg = k == 0 ? 1.0 : -1.0;
    n->tan_half = sg * rv->tan_half_phi0;
    n->cosp = rv->cos_phi0;
    line_point(rv, k, t, n->pt);
}

static void arc_node_at(const row_view *rv, double t, double phi, arc_node *n)
{
    double c = rv->r * cos(phi), s = rv->r * sin(phi);
    n->phi = phi;
    n->tan_half = tan(0.5 * phi);
    n->cosp = cos(phi);
    for (int j = 0; j < 3; j++)
        n->pt[j] = c * rv->uhat[j] + s * rv->ehat[j] - rv->w[j] + t * rv->a[j];
}

/* Contour integral of N . (R x dR) / |R|^2 along the end circle at t from node a to node b.
 * With R = c + r (cos phi uhat + sin phi ehat), c = -w + t axis (so c . uhat = -D, c . ehat = 0):
 *   N . (R x R') = alpha + beta cos phi + gamma sin phi,
 *     alpha = r^2 (N.a), beta = -r (D (N.a) + t (N.uhat)), gamma = -r t (N.ehat);
 *   |R|^2 = p - m cos phi, p = D^2 + t^2 + r^2, m = 2 r D, p -/+ m = (D -/+ r)^2 + t^2 > 0.
 * In closed form, with u = tan(phi/2) (|phi| <= pi/2), k^2 = (p + m)/(p - m), s^2 = p^2 - m^2:
 *   J0 = int dphi / (p - m cos) = 2/s [atan(k u)],
 *   Jc = int cos / (p - m cos) = (p J0 - dphi) / m = 2/m [(p/s) atan(k u) - atan(u)],
 *   Js = int sin / (p - m cos) = [log(p - m cos)] / m.
 * Jc's bracket is O(m) and would cancel far from the circle (m << p); it is evaluated as
 * (p/s - 1) atan(k u) + (atan(k u) - atan(u)) with p/s - 1 = m^2 / (s (p + s)) and
 * atan(k u) - atan(u) = atan2((k - 1) u, 1 + k u^2), k - 1 = 2m / ((p - m)(k + 1)): no cancellation
 * at any distance. Differences of atan are single atan2 calls (right in every quadrant). */
static double arc_integral(const row_view *rv, double t, const arc_node *a, const arc_node *b)
{
    double r = rv->r, D = rv->D;
    double alpha = r * r * rv->na, beta = -r * (D * rv->na + t * rv->nu), gamma = -r * t * rv->ne;
    double p = D * D + t * t + r * r, m = 2.0 * r * D;
    double pm = (D - r) * (D - r) + t * t, pp = (D + r) * (D + r) + t * t;
    double s = sqrt(pm * pp), k = sqrt(pp / pm), km1 = 2.0 * m / (pm * (k + 1.0));
    double ua = a->tan_half, ub = b->tan_half;
    /* [atan(k u) - atan(u)], odd in u: one call on the whole (symmetric) arc */
    double d1 = ua == -ub ? 2.0 * atan2_small(km1 * ub, 1.0 + k * ub * ub)
                          : atan2_small(km1 * ub, 1.0 + k * ub * ub) -
                                atan2_small(km1 * ua, 1.0 + k * ua * ua);
    /* [atan(k u)]: on the whole facing arc (u = -+tan(phi0 / 2)) that is d1 + [atan(u)], the
     * row's phi0 with the sign of ub (both terms of one sign: no cancellation) */
    double dk = ua == -ub && fabs(ub) == rv->tan_half_phi0 && rv->tan_half_phi0 > 0.0
                    ? d1 + copysign(rv->phi0, ub)
                    : atan2(k * (ub - ua), 1.0 + k * k * ua * ub);
    double J0 = 2.0 * dk / s;
    double Jc = 2.0 * m * dk / (s * (p + s)) + 2.0 * d1 / m;
    /* Js vanishes on the whole (symmetric) arc; |R|^2 at a is p - m cos = pm + 2 m ua^2 / (1 + ua^2)
     * (1 - cos = 2 sin^2(phi / 2)), which keeps it positive where P is within rounding of the
     * circle (p - m cos would be 0 there, and Js infinite times a zero beta) */
    double ra = pm + 2.0 * m * ua * ua / (1.0 + ua * ua);
    double Js = a->cosp == b->cosp ? 0.0 : log1p(m * (a->cosp - b->cosp) / ra) / m;
    return alpha * J0 + beta * Jc + gamma * Js;
}

/* The facing half-arc of the end circle at t from long line k (phi = +-phi0) to the other one,
 * split at the roots of its height over the tangent plane
 * h(phi) = N.c + r (N.uhat) cos phi + r (N.ehat) sin phi. */
static void add_arc(outline *o, const row_view *rv, double t, int k)
{
    double hc = rv->hw + t * rv->na; /* N . c */
    double A = rv->r * rv->nu, B = rv->r * rv->ne, M = rv->harc;
    arc_node node[4];
    int nn = 0;
    double phi0 = rv->phi0, from = k == 0 ? phi0 : -phi0;
    arc_end_node(rv, k, t, &node[nn]);
    node[nn++].phi = from;
    if (M > 0.0 && fabs(hc) < M) {
        double psi = atan2(B, A), d = acos(-hc / M), roots[2];
        int nr = 0;
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            double f = remainder(psi + sgn * d, 2.0 * M_PI); /* in [-pi, pi] */
            if (fabs(f) < phi0)
                roots[nr++] = f;
        }
        /* in walk order: phi decreases from line 0 (+phi0), increases from line 1 (-phi0) */
        if (nr == 2 && (roots[0] < roots[1]) == (k == 0)) {
            double tmp = roots[0];
            roots[0] = roots[1];
            roots[1] = tmp;
        }
        for (int i = 0; i < nr; i++)
            arc_node_at(rv, t, roots[i], &node[nn++]);
    }
    arc_end_node(rv, 1 - k, t, &node[nn]);
    node[nn++].phi = -from;
    for (int i = 0; i + 1 < nn; i++) {
        piece *q = new_piece(o);
        if (!q)
            return;
        memcpy(q->s, node[i].pt, sizeof q->s);
        memcpy(q->e, node[i + 1].pt, sizeof q->e);
        double fm = 0.5 * (node[i].phi + node[i + 1].phi);
        q->in = hc + A * cos(fm) + B * sin(fm) > 0.0;
        q->val = q->in ? arc_integral(rv, t, &node[i], &node[i + 1]) : 0.0;
    }
}

/* Sum over the outline's parts in front of the tangent plane, each exit joined to the next entry by
 * a straight edge in the tangent plane. */
static double walk(const outline *o, const double N[3])
{
    int n = o->n, first = -1;
    for (int i = 0; i < n && first < 0; i++)
        if (o->p[i].in && !o->p[(i + n - 1) % n].in)
            first = i;
    double sum = 0.0;
    if (first < 0) { /* all in front, or all behind */
        for (int i = 0; i < n; i++)
            sum += o->p[i].val;
        return sum;
    }
    const double *exit_pt = NULL;
    for (int k = 0; k <= n; k++) {
        const piece *q = &o->p[(first + k) % n];
        if (q->in) {
            if (exit_pt)
                sum += edge_term(exit_pt, q->s, N);
            exit_pt = NULL;
            if (k == n)
                break;
            sum += q->val;
        } else if (!exit_pt) {
            exit_pt = o->p[(first + k + n - 1) % n].e;
        }
    }
    return sum;
}

/* eq. (2) in its limit of zero width (CL_SOURCE_LINE): the strip of width w facing P gives
 * dE = L w D (N.R) / rho^4 dt with R = -w_vec + t axis, rho^2 = D^2 + t^2; in closed form over
 * [t0, t1] after clipping N.R = alpha + beta t > 0, written without differences of large terms. */
static double line_sum(const row_view *rv, double t0, double t1)
{
    double D = rv->D, alpha = rv->hw, beta = rv->na;
    if (beta != 0.0) {
        double tc = -alpha / beta;
        if (beta > 0.0 && tc > t0)
            t0 = tc;
        if (beta < 0.0 && tc < t1)
            t1 = tc;
    } else if (!(alpha > 0.0)) {
        return 0.0;
    }
    if (!(t1 > t0) || !(D > 0.0))
        return 0.0;
    double r0 = D * D + t0 * t0, r1 = D * D + t1 * t1, dt = t1 - t0;
    double i0 = dt * (D * D - t0 * t1) / (2.0 * D * D * r0 * r1) +
                atan2(D * dt, D * D + t0 * t1) / (2.0 * D * D * D);
    double i1 = dt * (t0 + t1) / (2.0 * r0 * r1);
    /* in the units of the contour sums (E = L/2 * sum): 2 * (w D (alpha i0 + beta i1)), w = 2r */
    return 2.0 * (2.0 * rv->r) * D * (alpha * i0 + beta * i1);
}

/* Sets up the row's view from P; returns 0 when the row gives nothing (P behind the rig or inside
 * the tube), 1 otherwise. */
static int row_setup(const cl_rig *rig, double off, const double P[3], const double N[3],
                     int model, row_view *rv)
{
    cl_row_foot foot;
    if (!cl_row_foot_of(rig, off, P, &foot))
        return 0;
    double D = foot.dist;
    /* The row scale: lengths are divided by it so that tiny and huge scenes compute alike. */
    double scale = D > rig->radius ? D : rig->radius;
    double inv = 1.0 / scale;
    rv->scale = scale;
    rv->xP = foot.x;
    rv->r = rig->radius * inv;
    rv->D = D * inv;
    double nn = sqrt(dot3(N, N));
    for (int k = 0; k < 3; k++) {
        rv->N[k] = N[k] / nn;
        rv->a[k] = rig->axis[k];
        rv->w[k] = foot.w[k] * inv;
    }
    if (rig->kind == CL_SOURCE_TUBE && !(rv->D > rv->r))
        return 0; /* inside the tube or on the extension of its axis: no lateral point visible */
    cl_lamp_frame(rv->a, rv->w, rv->D, rv->uhat, rv->ehat);
    rv->na = dot3(rv->N, rv->a);
    rv->nu = dot3(rv->N, rv->uhat);
    rv->ne = dot3(rv->N, rv->ehat);
    rv->cos_phi0 = rv->tan_half_phi0 = rv->phi0 = 0.0;
    rv->hw = -dot3(rv->N, rv->w);
    rv->harc = rv->r * sqrt(rv->nu * rv->nu + rv->ne * rv->ne); /* parts of a unit N */
    /* Offsets o0, o1 of the two long lines from the axis. */
    double o[2][3];
    if (rig->kind == CL_SOURCE_FLAT) {
        for (int k = 0; k < 3; k++) {
            o[0][k] = rv->r * rig->across[k];
            o[1][k] = -rv->r * rig->across[k];
        }
    } else if (model == CL_DIFFUSE_CYLINDER && rig->kind == CL_SOURCE_TUBE) {
        double c, s;
        cl_silhouette(rv->r, rv->D, &c, &s);
        rv->phi0 = atan2(s, c);
        rv->cos_phi0 = c;
        rv->tan_half_phi0 = s / (1.0 + c);
        cl_section_point(rv->r, c, s, rv->uhat, rv->ehat, o[0]);
        cl_section_point(rv->r, c, -s, rv->uhat, rv->ehat, o[1]);
    } else {
        for (int k = 0; k < 3; k++) {
            o[0][k] = rv->r * rv->ehat[k];
            o[1][k] = -rv->r * rv->ehat[k];
        }
    }
    for (int i = 0; i < 2; i++) {
        double m[3];
        for (int k = 0; k < 3; k++)
            rv->u[i][k] = o[i][k] - rv->w[k];
        /* the true cylinder's silhouette lines are tangent to it: both at sqrt(D^2 - r^2) from
         * P (as one value, so that piece_sum finds their common angle once) */
        rv->rho[i] = rv->cos_phi0 > 0.0 ? sqrt((rv->D - rv->r) * (rv->D + rv->r))
                                        : sqrt(dot3(rv->u[i], rv->u[i]));
        cross3(rv->u[i], rv->a, m);
        rv->cosd[i] = rv->rho[i] > 0.0 ? dot3(rv->N, m) / rv->rho[i] : 0.0;
        rv->hu[i] = dot3(rv->N, rv->u[i]);
    }
    return 1;
}

/* One visible piece [xa, xb] of a tube; cap0/cap1: the piece ends at the tube's true end. */
/* The edge across the tube at axis coordinate t, from long line `from` to long line `to`: the
 * facing half-arc of the end circle at a true tube end (arc), else the straight cut. */
static double end_term(const row_view *rv, double t, int from, int to, int arc)
{
    if (arc) {
        arc_node a, b;
        arc_end_node(rv, from, t, &a);
        arc_end_node(rv, to, t, &b);
        return arc_integral(rv, t, &a, &b);
    }
    double a[3], b[3];
    line_point(rv, from, t, a);
    line_point(rv, to, t, b);
    return edge_term(a, b, rv->N);
}

static double piece_sum(const row_view *rv, const cl_rig *rig, int model, double xa, double xb,
                        int cap0, int cap1)
{
    double inv = 1.0 / rv->scale;
    double t0 = (xa - rv->xP) * inv, t1 = (xb - rv->xP) * inv;
    if (rig->kind == CL_SOURCE_LINE)
        return line_sum(rv, t0, t1);
    int arcs = model == CL_DIFFUSE_CYLINDER && rig->kind == CL_SOURCE_TUBE;
    int arc0 = arcs && cap0, arc1 = arcs && cap1;
    /* Heights over the tangent plane: the long lines' ends, and the lowest and highest points of
     * the end circles (centre height hw + t na, +- harc). */
    double h[4] = {rv->hu[0] + t0 * rv->na, rv->hu[0] + t1 * rv->na, rv->hu[1] + t0 * rv->na,
                   rv->hu[1] + t1 * rv->na};
    double c0 = rv->hw + t0 * rv->na, c1 = rv->hw + t1 * rv->na;
    int front = h[0] > 0.0 && h[1] > 0.0 && h[2] > 0.0 && h[3] > 0.0 &&
                (!arc0 || c0 - rv->harc > 0.0) && (!arc1 || c1 - rv->harc > 0.0);
    if (front) {
        /* all in front (the common case): eq. (2) with the row's plane normals, then the ends */
        double dt = t1 - t0, tt = t0 * t1, sum = 0.0, y = 0.0, ang = 0.0;
        for (int k = 0; k < 2; k++) {
            if (k == 0 || rv->rho[1] != rv->rho[0]) /* else the same angle */
                y = dt * rv->rho[k], ang = angle_over(y, rv->rho[k] * rv->rho[k] + tt);
            sum += (k ? -rv->cosd[k] : rv->cosd[k]) * y * ang;
        }
        sum += end_term(rv, t1, 0, 1, arc1);
        sum += end_term(rv, t0, 1, 0, arc0);
        return fabs(sum);
    }
    int behind = !(h[0] > 0.0 || h[1] > 0.0 || h[2] > 0.0 || h[3] > 0.0) &&
                 (!arc0 || !(c0 + rv->harc > 0.0)) && (!arc1 || !(c1 + rv->harc > 0.0));
    if (behind)
        return 0.0;
    outline o;
    o.n = 0;
    add_line(&o, rv, 0, t0, t1);
    if (arcs && cap1)
        add_arc(&o, rv, t1, 0);
    else
        add_across(&o, rv, t1, 0, 1);
    add_line(&o, rv, 1, t1, t0);
    if (arcs && cap0)
        add_arc(&o, rv, t0, 1);
    else
        add_across(&o, rv, t0, 1, 0);
    /* The outline's orientation is fixed by the row's frame and the region lies in front of the
     * tangent plane: its projected solid angle is |sum|. */
    return fabs(walk(&o, rv->N));
}

double cl_diffuse_row_memo(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                           const double *iv, int32_t niv, int32_t model, cl_tube_memo *memo)
{
    row_view rv;
    cl_tube_memo_clear(memo, iv, rig->ntubes);
    if (!row_setup(rig, rig->row_offset[row], P, N, model, &rv))
        return 0.0;
    double sum = 0.0;
    int j = 0; /* the first interval that may still overlap tube k (both lists are sorted) */
    for (int k = 0; k < rig->ntubes; k++) {
        double x0 = rig->tube_x0[k], x1 = rig->tube_x1[k];
        if (!(x1 > x0))
            continue;
        if (!iv) {
            double v = piece_sum(&rv, rig, model, x0, x1, 1, 1);
            if (memo && k < CL_TUBE_MEMO)
                memo->value[k] = v, memo->added[k] = 1;
            sum += v;
            continue;
        }
        /* an end of a piece within this of the tube's end is the true end (keeps its arc) */
        double eps = 1e-12 * (x1 - x0);
        while (j < niv && iv[2 * j + 1] <= x0)
            j++;
        if (memo && k < memo->n && memo->added[k] && cl_tube_seen_whole(iv, niv, j, x0, x1)) {
            sum += memo->value[k]; /* piece_sum(x0, x1, 1, 1), as below */
            continue;
        }
        for (int i = j; i < niv && iv[2 * i] < x1; i++) {
            double xa = iv[2 * i] > x0 ? iv[2 * i] : x0;
            double xb = iv[2 * i + 1] < x1 ? iv[2 * i + 1] : x1;
            if (xb > xa)
                sum += piece_sum(&rv, rig, model, xa, xb, xa <= x0 + eps, xb >= x1 - eps);
        }
    }
    double E = 0.5 * rig->luminance * sum; /* eq. (1) */
    /* every piece's light is an integral of a density that is nowhere negative: a sum below 0 is
     * the rounding of its differences of angles (-1.7e-45 lx from a line source 1e15 m away); an
     * infinite one (a rig's luminance times its size beyond the range of doubles) is kept for
     * the callers to refuse */
    return E < 0.0 ? 0.0 : E;
}

double cl_diffuse_row(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                      const double *iv, int32_t niv, int32_t model)
{
    return cl_diffuse_row_memo(rig, row, P, N, iv, niv, model, NULL);
}
