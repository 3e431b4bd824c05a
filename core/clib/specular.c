/*
 * Specular reflection of the tubes (sec. 6, eq. (7)-(10)): the normalised Phong lobe integrated
 * over the visible parts of a row by a contour integral, Arvo's axial moments or an asymptotic
 * form, whichever is exact or cheapest within the tolerance, tubes outside the cone of eq. (10)
 * skipped. Nothing global or mutable: called from many threads at once.
 * The methods, the tolerance's uses and the tests: docs/algorithms.md, "Specular".
 */
#include "vec3.h"
#include "specular.h"

#include "cl_internal.h"
#include "outline.h"

#include <math.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define ARC_COARSE 64     /* coarse chords per end half-arc (the broad lobes' need, capped) */
#define MAXARC 448        /* all chords per end half-arc: the cost and stack cap */
#define ARC_REACH 6.0     /* the lobe's reach in widths: beyond it the lobe holds < exp(-18) */
#define MAXO 40           /* outline edges (straight or end arcs) after the two clips (<= 32) */
#define MAXV (2 * MAXARC + MAXO) /* the outline with its end arcs as chords (closed form) */
#define ARC_SAMPLES 32    /* cap on the samples bounding a curved edge's lobe core */
#define GK_MAXSTACK 48    /* pending segments of the adaptive quadrature */
#define GK_MAXSEG 400     /* segments per integral: the cost cap (reached only at tol ~ 1e-12) */
#define ASYM_MIN_N 50.0   /* below this the Laplace expansion's bound is too loose to try */
#define TOL_MIN 1e-8      /* the tolerance floor (tol^2 = 1e-16: double precision) */

/* ------------------------------------------------------------------------------------------- */
/* The lobe and the error budget of one call. */

typedef struct {
    double R[3];      /* unit mirror direction */
    double n, np1;    /* exponent, n + 1 */
    double tol;       /* relative tolerance */
    double eps;       /* absolute floor of the mass (tol^2) */
    double logK;      /* log K_n of the asymptotic form (when n >= ASYM_MIN_N) */
    int flags;
    cl_specular_stats *st;
    int64_t evals;
} lobe_ctx;

/* ------------------------------------------------------------------------------------------- */
/* Adaptive Gauss-Kronrod 7/15 along a great circle: c(psi) = C cos(psi - psi0). */

static const double GK_X[8] = {
    0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
    0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
    0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
    0.207784955007898467600689403773245, 0.0};
static const double GK_WK[8] = {
    0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
    0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
    0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
    0.204432940075298892414161999234649, 0.209482141084727828012999174891714};
static const double GK_WG[4] = { /* Gauss 7 at GK_X[1], [3], [5], [7] */
    0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
    0.381830050505118944950369775488975, 0.417959183673469387755102040816327};

enum { F_TAIL, F_NEAR, F_LINE, F_CTAIL, F_CNEAR };

typedef struct {
    int kind; /* F_TAIL: c^(n+1)/(1-c^2); F_NEAR: (1-c^(n+1))/(1-c^2); F_LINE: c^n cos(psi);
               * F_CTAIL, F_CNEAR: the same two times dphi/dt along an end circle (curve_eval) */
    double C, C2, s2, psi0, logC, p; /* p: the power (n+1, or n for the line) */
    /* curves, as sinusoids of the circle's angle t (d(t) the direction from P, unnormalised):
     * R.d = num[0] + num[1] cos t + num[2] sin t, |d|^2 = den[..], R.(d x d') = jac[..],
     * R x d = V[0] + V[1] cos t + V[2] sin t */
    double num[3], den[3], jac[3], V[3][3];
} arc_fn;

/* log cos(u) for cos(u) > 0, accurate near u = 0 */
static inline double log_cos(double su, double cu)
{
    return su * su < 0.5 ? 0.5 * log1p(-su * su) : log(cu);
}

/* Along an end circle: the azimuth about R moves at dphi/dt = R.(d x d') / |R x d|^2 (|R x d|^2 =
 * |d|^2 (1 - c^2), without cancellation), and log c = log1p(-|R x d|^2 / |d|^2) / 2 is exact near
 * c = 1; the same near/tail split as for great circles. */
static double curve_eval(const arc_fn *f, double t)
{
    double sn = sin(t), cs = cos(t);
    double num = f->num[0] + f->num[1] * cs + f->num[2] * sn;
    double den = f->den[0] + f->den[1] * cs + f->den[2] * sn;
    double jac = f->jac[0] + f->jac[1] * cs + f->jac[2] * sn;
    double w[3];
    for (int k = 0; k < 3; k++)
        w[k] = f->V[0][k] + f->V[1][k] * cs + f->V[2][k] * sn;
    double X = dot3(w, w);
    if (!(X > 0.0))
        return f->kind == F_CNEAR ? 0.5 * f->p * jac / den : 0.0; /* at R: the limit, as F_NEAR */
    double x = fmin(X / den, 1.0); /* 1 - c^2 */
    if (f->kind == F_CTAIL)
        return num > 0.0 ? exp(0.5 * f->p * log1p(-x)) * jac / X : 0.0;
    if (!(num > 0.0))
        return jac / X;
    if (f->p * x < 1e-12)
        return 0.5 * f->p * jac / den;
    return -expm1(0.5 * f->p * log1p(-x)) * jac / X;
}

static inline double arc_eval(const arc_fn *f, double psi)
{
    if (f->kind >= F_CTAIL)
        return curve_eval(f, psi);
    double u = psi - f->psi0;
    double su = sin(u), cu = cos(u);
    if (f->kind == F_LINE) {
        if (!(cu > 0.0))
            return 0.0;
        return exp(f->p * (f->logC + log_cos(su, cu))) * cos(psi);
    }
    double den = f->s2 + f->C2 * su * su; /* 1 - c^2 without cancellation */
    if (f->kind == F_TAIL) {
        if (!(cu > 0.0) || !(den > 0.0))
            return 0.0; /* den = 0 only at R itself, where F_NEAR is used */
        return exp(f->p * (f->logC + log_cos(su, cu))) / den;
    }
    if (!(cu > 0.0))
        return 1.0 / den;
    if (f->p * den < 1e-12)
        return 0.5 * f->p; /* the limit (n+1)/2 at R (0/0 otherwise) */
    return -expm1(f->p * (f->logC + log_cos(su, cu))) / den;
}

/* Integral of f over [a, b], adaptive: a segment is accepted when |K15 - G7| <= rel*|K15| + its
 * share of abs_tol. The initial panels are `panel` wide (the lobe's width) so that a narrow peak
 * is always resolved; psi0 (the peak) is a panel boundary. */
static double arc_integral(const arc_fn *f, double a, double b, double panel, double rel,
                           double abs_tol, lobe_ctx *lc)
{
    if (!(b > a))
        return 0.0;
    double len = b - a;
    double total = 0.0;
    int nseg = 0;
    /* Panels: boundaries at psi0 + k*panel inside (a, b); a broad function gets 64 equal ones. */
    double base = f->psi0;
    double kmin = ceil((a - base) / panel), kmax = floor((b - base) / panel);
    if (kmax - kmin > 64.0) {
        panel = len / 64.0;
        base = a;
        kmin = 1.0;
        kmax = 63.0;
    }
    double lo = a;
    for (double k = kmin;; k += 1.0) {
        double hi = (k <= kmax) ? base + k * panel : b;
        if (hi > b)
            hi = b;
        if (hi > lo) {
            double stk[GK_MAXSTACK][2];
            int top = 0;
            stk[top][0] = lo;
            stk[top][1] = hi;
            top++;
            while (top > 0) {
                top--;
                double sa = stk[top][0], sb = stk[top][1];
                double c = 0.5 * (sa + sb), h = 0.5 * (sb - sa);
                double fc = arc_eval(f, c);
                double rk = GK_WK[7] * fc, rg = GK_WG[3] * fc;
                for (int j = 0; j < 7; j++) {
                    double f1 = arc_eval(f, c - h * GK_X[j]), f2 = arc_eval(f, c + h * GK_X[j]);
                    rk += GK_WK[j] * (f1 + f2);
                    if (j & 1)
                        rg += GK_WG[j >> 1] * (f1 + f2);
                }
                rk *= h;
                rg *= h;
                lc->evals += 15;
                nseg++;
                double err = fabs(rk - rg);
                if (err <= rel * fabs(rk) + abs_tol * (sb - sa) / len || top + 2 > GK_MAXSTACK ||
                    nseg >= GK_MAXSEG || h < 1e-15 * (fabs(c) + 1.0)) {
                    total += rk;
                } else {
                    stk[top][0] = c;
                    stk[top][1] = sb;
                    top++;
                    stk[top][0] = sa;
                    stk[top][1] = c;
                    top++;
                }
            }
        }
        lo = hi;
        if (hi >= b)
            break;
    }
    return total;
}

/* ------------------------------------------------------------------------------------------- */
/* An end circle of a tube seen from P: Q(t) = D0 + r (cos t h + sin t e), vectors from P (the
 * facing half-arc is an edge of the lamp's outline, paper sec. 6 with the true cylinder). */
typedef struct {
    double D0[3];      /* the centre */
    double h[3], e[3]; /* unit, in the end plane; nC = h x e is its normal */
    double nC[3];
    double r, dist;    /* radius, |D0| (> r: P is outside the tube) */
    double x, from;    /* its axis coordinate; the half-arc runs from phi = from to -from */
    int even;          /* the equal chords the closed form tries first (lamp_outline) */
    int nn;            /* chord nodes of the half-arc, for the closed form (lamp_mass) */
    double nodes[MAXARC];
} end_circle;

static void circle_point(const end_circle *c, double t, double out[3])
{
    double cs = cos(t), sn = sin(t);
    for (int k = 0; k < 3; k++)
        out[k] = c->D0[k] + c->r * (cs * c->h[k] + sn * c->e[k]);
}

/* The lamp's outline seen from P: edge i runs from v[i] to v[i+1] (cyclic), straight (a great
 * circle seen from P: arc[i] = -1) or along end circle arc[i] from t = ta[i] to tb[i]. */
typedef struct {
    int nv;
    double v[MAXO][3];
    int arc[MAXO];
    double ta[MAXO], tb[MAXO];
} outline;

/* A lamp polygon seen from P: unit vertex directions and per-edge data (great circle or arc). */

typedef struct {
    double s;          /* R . inward unit normal of the edge's plane (P, edge) */
    double m[3];       /* that normal */
    double theta;      /* arc length of the edge (the contour method's: spoly_make's azimuths) */
    double sin_t, cos_t; /* its sine and cosine (|ua x ub| and ua . ub) */
    double a, b;       /* R . start, R . t (t: unit tangent at the start, toward the end) */
    double C, psi0;    /* c(psi) = a cos psi + b sin psi = C cos(psi - psi0), psi in [0, theta]
                        * (spoly_make's azimuths) */
    double cb;         /* R . end */
    double dphi;       /* azimuth swept about R, signed so that the sum is 2 pi [R inside] */
    int arc;           /* -1: great circle; else the end circle, from t = ta to tb */
    double ta, tb;
} edge_t;

typedef struct {
    int nv;            /* edges */
    int nu;            /* vertices */
    double sig;        /* orientation: +1 when the walk is counter-clockwise seen from P */
    const end_circle *ends;
    double u[MAXV][3];
    edge_t e[MAXV];
} spoly;

/* Azimuth about R swept along end circle c from t1 to t2 (|t2 - t1| < pi), in the walk's sense
 * (unsigned by the orientation): the chord's azimuth (atan2 of the two directions' parts normal to
 * R), plus 2 pi when R's ray passes through the circular segment between chord and arc (the loop
 * arc + chord back then winds once about R: counter-clockwise about nC iff t2 > t1, seen from P
 * as the sign of R . nC). */
static double arc_sweep(const end_circle *c, const double R[3], double t1, double t2)
{
    if (t1 == t2)
        return 0.0;
    double q1[3], q2[3], x[3];
    circle_point(c, t1, q1);
    circle_point(c, t2, q2);
    cross3(q1, q2, x);
    double sw = atan2(dot3(R, x), dot3(q1, q2) - dot3(R, q1) * dot3(R, q2));
    double rn = dot3(R, c->nC), t = dot3(c->D0, c->nC) / rn;
    if (rn != 0.0 && t > 0.0) {
        double q[3] = {t * R[0] - c->D0[0], t * R[1] - c->D0[1], t * R[2] - c->D0[2]};
        double tm = 0.5 * (t1 + t2), cm = cos(tm), sm = sin(tm);
        double qm = dot3(q, c->h) * cm + dot3(q, c->e) * sm;
        if (dot3(q, q) < c->r * c->r && qm > c->r * cos(0.5 * fabs(t2 - t1)))
            sw += 2.0 * M_PI * (t2 > t1 ? 1.0 : -1.0) * (rn > 0.0 ? 1.0 : -1.0);
    }
    return sw;
}

/* Builds the spherical polygon from the outline vertices V (from P, in order; arc NULL: all edges
 * straight, else arc/ta/tb per edge as in outline, ends the circles). azimuths: also the edges'
 * theta, C, psi0 and dphi, which only the contour and asymptotic methods read (Arvo's moments
 * take the edges' cosines and the sine and cosine of theta alone: three atan2 calls and a hypot
 * an edge fewer). Returns the number of edges kept (0: nothing to integrate). */
static int spoly_make(const double (*V)[3], const int *arc, const double *ta, const double *tb,
                      int nv, const end_circle *ends, const double R[3], int azimuths, spoly *sp)
{
    /* unit directions; an edge to a repeated direction (a clip through a vertex) is dropped with
     * its start vertex */
    int m = 0, karc[MAXV];
    double kta[MAXV], ktb[MAXV], un[3], ln = nv > 0 ? sqrt(dot3(V[0], V[0])) : 0.0;
    if (nv > 0 && !(ln > 0.0))
        return 0; /* not reached: P is outside the convex tube */
    for (int k = 0; k < 3 && nv > 0; k++)
        un[k] = V[0][k] / ln;
    for (int i = 0; i < nv; i++) {
        /* V[i] / |V[i]|, found as the previous vertex's next */
        double u[3] = {un[0], un[1], un[2]};
        const double *nx = V[(i + 1) % nv];
        ln = sqrt(dot3(nx, nx));
        if (!(ln > 0.0))
            return 0;
        double il = 1.0 / ln;
        for (int k = 0; k < 3; k++)
            un[k] = nx[k] * il;
        double d[3] = {u[0] - un[0], u[1] - un[1], u[2] - un[2]};
        if (dot3(d, d) < 1e-28)
            continue;
        memcpy(sp->u[m], u, sizeof u);
        karc[m] = arc ? arc[i] : -1;
        kta[m] = arc ? ta[i] : 0.0;
        ktb[m] = arc ? tb[i] : 0.0;
        m++;
    }
    int narc = 0;
    for (int i = 0; i < m; i++)
        narc += karc[i] >= 0;
    if (m + narc < 3)
        return 0;
    sp->nu = m;
    sp->ends = ends;
    /* Orientation: the edge normals u_i x u_i+1 point into A iff Newell's normal of the vertex
     * order (arcs through their middles) points away from P (det(u0, u1, u2) > 0 for a triangle).
     */
    double nw[3] = {0.0, 0.0, 0.0}, cen[3] = {0.0, 0.0, 0.0};
    for (int i = 0; i < m; i++) {
        double w[2][3];
        int nw_pts = 1;
        memcpy(w[0], sp->u[i], sizeof w[0]);
        if (karc[i] >= 0) {
            circle_point(&ends[karc[i]], 0.5 * (kta[i] + ktb[i]), w[1]);
            double l = sqrt(dot3(w[1], w[1]));
            for (int k = 0; k < 3; k++)
                w[1][k] /= l;
            nw_pts = 2;
        }
        for (int j = 0; j < nw_pts; j++) {
            const double *nx = j + 1 < nw_pts ? w[j + 1] : sp->u[(i + 1) % m];
            double c[3];
            cross3(w[j], nx, c);
            for (int k = 0; k < 3; k++) {
                nw[k] += c[k];
                cen[k] += w[j][k];
            }
        }
    }
    double sig = dot3(nw, cen) >= 0.0 ? 1.0 : -1.0;
    sp->sig = sig;
    int ne = 0;
    for (int i = 0; i < m; i++) {
        const double *ua = sp->u[i], *ub = sp->u[(i + 1) % m];
        edge_t *e = &sp->e[ne];
        e->arc = karc[i];
        if (e->arc >= 0) {
            e->ta = kta[i];
            e->tb = ktb[i];
            e->dphi = sig * arc_sweep(&ends[e->arc], R, e->ta, e->tb);
            ne++;
            continue;
        }
        double cr[3];
        cross3(ua, ub, cr);
        double sinT = sqrt(dot3(cr, cr)), cosT = dot3(ua, ub);
        if (!(sinT > 0.0))
            continue; /* a zero-length edge sweeps nothing */
        double g[3], t[3]; /* t = (geometric normal) x ua: the tangent at ua toward ub */
        for (int k = 0; k < 3; k++) {
            g[k] = cr[k] / sinT;
            e->m[k] = sig * g[k]; /* sig = +-1: (sig cr) / sinT exactly */
        }
        cross3(g, ua, t);
        e->sin_t = sinT, e->cos_t = cosT;
        e->s = dot3(R, e->m);
        e->a = dot3(R, ua);
        e->b = dot3(R, t);
        e->cb = dot3(R, ub);
        ne++;
        if (!azimuths)
            continue;
        e->C = hypot(e->a, e->b);
        e->theta = atan2(sinT, cosT);
        e->psi0 = atan2(e->b, e->a);
        /* keep the copy of psi0 nearest the arc's middle, so the lobe's core is one interval */
        if (e->psi0 - 0.5 * e->theta > M_PI)
            e->psi0 -= 2.0 * M_PI;
        else if (e->psi0 - 0.5 * e->theta < -M_PI)
            e->psi0 += 2.0 * M_PI;
        /* the swept azimuth: atan2(R.(pa x pb), pa.pb) with p the parts of ua, ub normal to R */
        e->dphi = atan2(e->s * sinT, cosT - e->a * e->cb);
    }
    sp->nv = ne;
    return ne + narc >= 3 ? ne : 0;
}

/* Azimuth about R swept by the sub-arc [p1, p2] of edge e (same sign convention as e->dphi). */
static double sub_dphi(const edge_t *e, double p1, double p2)
{
    if (!(p2 > p1))
        return 0.0; /* an empty tail (atan2 of two round-off zeros would say pi) */
    double c1 = e->C * cos(p1 - e->psi0), c2 = e->C * cos(p2 - e->psi0);
    double d = p2 - p1;
    return atan2(e->s * sin(d), cos(d) - c1 * c2);
}

/* The lobe's integrand along end circle c (arc_fn F_CTAIL/F_CNEAR), from R and the power p. */
static void curve_setup(const end_circle *c, const double R[3], double p, arc_fn *f)
{
    double r = c->r, Dh[3], De[3], RD[3], Rh[3], Re[3];
    cross3(c->D0, c->h, Dh);
    cross3(c->D0, c->e, De);
    cross3(R, c->D0, RD);
    cross3(R, c->h, Rh);
    cross3(R, c->e, Re);
    f->p = p;
    f->num[0] = dot3(R, c->D0);
    f->num[1] = r * dot3(R, c->h);
    f->num[2] = r * dot3(R, c->e);
    f->den[0] = c->dist * c->dist + r * r;
    f->den[1] = 2.0 * r * dot3(c->D0, c->h);
    f->den[2] = 2.0 * r * dot3(c->D0, c->e);
    /* d x d' = D0 x d' + r^2 h x e, d' = r (-sin t h + cos t e) */
    f->jac[0] = r * r * dot3(R, c->nC);
    f->jac[1] = r * dot3(R, De);
    f->jac[2] = -r * dot3(R, Dh);
    for (int k = 0; k < 3; k++) {
        f->V[0][k] = RD[k];
        f->V[1][k] = r * Rh[k];
        f->V[2][k] = r * Re[k];
    }
}

/* Angle between R and the direction to the circle at t. */
static double curve_angle(const arc_fn *f, double t)
{
    double sn = sin(t), cs = cos(t), w[3];
    for (int k = 0; k < 3; k++)
        w[k] = f->V[0][k] + f->V[1][k] * cs + f->V[2][k] * sn;
    return atan2(sqrt(dot3(w, w)), f->num[0] + f->num[1] * cs + f->num[2] * sn);
}

/* G of an edge along an end circle (the half-arc the true cylinder's outline has at a tube's end,
 * integrated as the curve it is): as for a great circle, the swept azimuth in closed form
 * (arc_sweep) less the lobe's part B over its core, or, where the arc passes within the lobe's
 * width of R, the tails' azimuth plus the bounded (1 - c^(n+1)) dphi over the core. The core:
 * the angle theta(t) from R moves at most at lip = r / (|D0| - r) per unit of t, so from samples
 * theta_j spaced h apart theta >= min(theta_j, theta_j+1) - lip h / 2 between them, which bounds
 * where c^(n+1) may exceed the per-edge floor and how near the arc comes to R. */
static double arc_edge_G(const spoly *sp, const edge_t *e, lobe_ctx *lc, double log_eps_edge,
                         double rel, double abs_tol)
{
    const end_circle *c = &sp->ends[e->arc];
    double lo = fmin(e->ta, e->tb), hi = fmax(e->ta, e->tb), dir = e->tb > e->ta ? 1.0 : -1.0;
    arc_fn f;
    curve_setup(c, lc->R, lc->np1, &f);
    double lip = c->r / (c->dist - c->r);
    double cc = exp(log_eps_edge / lc->np1);
    double thc = cc >= 1.0 ? 0.0 : acos(cc); /* the core: theta < thc */
    double span = hi - lo;
    double k = ceil(span * lip / fmax(thc, 1e-300));
    int K = k < 2.0 ? 2 : (k > ARC_SAMPLES ? ARC_SAMPLES : (int)k);
    double h = span / K, slack = 0.5 * lip * h;
    double thmin = INFINITY, tpk = lo, thp = 0.0;
    int first = -1, last = -1;
    for (int j = 0; j <= K; j++) {
        double t = j == K ? hi : lo + j * h;
        double th = curve_angle(&f, t);
        if (th < thmin) {
            thmin = th;
            tpk = t;
        }
        if (j > 0 && fmin(th, thp) - slack < thc) {
            if (first < 0)
                first = j - 1;
            last = j - 1;
        }
        thp = th;
    }
    if (first < 0)
        return e->dphi; /* B below the floor: c^(n+1) < eps_edge all along */
    double a = lo + first * h, b = last + 1 == K ? hi : lo + (last + 1) * h;
    double panel = 4.0 / (sqrt(lc->np1) * lip); /* the lobe's width in t, at the fastest */
    f.psi0 = tpk;
    double tmin = thmin - slack;
    if (tmin <= 0.0 || lc->np1 * pow(sin(fmin(tmin, 0.5 * M_PI)), 2) < 4.0) {
        f.kind = F_CNEAR;
        double c1 = dir > 0.0 ? a : b, c2 = dir > 0.0 ? b : a; /* the core, in the walk's order */
        return sp->sig * (arc_sweep(c, lc->R, e->ta, c1) + arc_sweep(c, lc->R, c2, e->tb) +
                          dir * arc_integral(&f, a, b, panel, rel, abs_tol, lc));
    }
    f.kind = F_CTAIL;
    return e->dphi - sp->sig * dir * arc_integral(&f, a, b, panel, rel, abs_tol, lc);
}

/* ------------------------------------------------------------------------------------------- */
/* Contour method (the paper's sums and march of eq. (9), exact across the lobe):
 * mass = 1/(2 pi) sum_i G_i, G_i = s_i int_edge (1 - c^(n+1)) / (1 - c^2) dpsi.
 * Per edge, G_i = dphi_i - B_i (B_i = s_i int c^(n+1) / (1 - c^2), only over the lobe's core) when
 * R is well away from the edge's great circle, where dphi_i is well-conditioned; and G_i = dphi
 * of the tails (where c^(n+1) is negligible, away from R) + s_i int_core (1 - c^(n+1))/(1 - c^2)
 * when it passes within the lobe's width of R, where that integrand is bounded by (n+1)/2. No
 * step uses an azimuth measured at R itself, so R on an edge or at a vertex is as accurate as
 * anywhere.
 * The dphi_i sum to 2 pi [R inside A] (0 or 2 pi, up to rounding), so when the lobe is far from
 * every edge the sum cancels only to rounding (1e-16, far below the floor tol^2). */
static double mass_contour(const spoly *sp, lobe_ctx *lc)
{
    int ne = sp->nv;
    /* Budget per edge (in units of G = 2 pi * mass): tails dropped below eps_edge. */
    double eps_edge = 0.02 * lc->eps / ne;
    double log_eps_edge = log(eps_edge);
    double rel = 0.01 * lc->tol;
    double abs_tol = 0.02 * 2.0 * M_PI * lc->eps / ne;
    double sigma = 1.0 / sqrt(lc->np1); /* the lobe's width along psi */
    double panel = 4.0 * sigma;
    double sumG = 0.0;
    for (int i = 0; i < ne; i++) {
        const edge_t *e = &sp->e[i];
        if (e->arc >= 0) {
            sumG += arc_edge_G(sp, e, lc, log_eps_edge, rel, abs_tol);
            continue;
        }
        double logC = e->C > 0.0 ? log(e->C) : -INFINITY;
        /* |B_i| <= pi C^(n+1): negligible when the lobe's peak on the great circle is */
        if (lc->np1 * logC <= log_eps_edge) {
            sumG += e->dphi;
            continue;
        }
        double cuc = exp(log_eps_edge / lc->np1 - logC); /* cos of the core's half-width */
        double uc = cuc >= 1.0 ? 0.0 : acos(cuc);
        double lo = fmax(0.0, e->psi0 - uc), hi = fmin(e->theta, e->psi0 + uc);
        if (!(hi > lo)) {
            sumG += e->dphi;
            continue;
        }
        arc_fn f;
        f.C = e->C;
        f.C2 = e->C * e->C;
        f.s2 = e->s * e->s;
        f.psi0 = e->psi0;
        f.logC = logC;
        f.p = lc->np1;
        if (lc->np1 * f.s2 < 4.0) {
            f.kind = F_NEAR;
            sumG += sub_dphi(e, 0.0, lo) + sub_dphi(e, hi, e->theta) +
                    e->s * arc_integral(&f, lo, hi, panel, rel, abs_tol, lc);
        } else {
            f.kind = F_TAIL;
            sumG += e->dphi - e->s * arc_integral(&f, lo, hi, panel, rel, abs_tol, lc);
        }
    }
    double mass = sumG / (2.0 * M_PI);
    return mass > 0.0 ? mass : 0.0;
}

/* ------------------------------------------------------------------------------------------- */
/* Arvo's closed form for integer n (axial moments). */

static double solid_angle(const spoly *sp_u)
{
    int m = sp_u->nu;
    /* Van Oosterom and Strackee over the fan from u0: each triangle's half solid angle is the
     * argument of den + i num. All triangles of a convex polygon have the same orientation, so
     * the magnitudes add, and the polygon lies in a hemisphere (clipped to P's tangent plane):
     * their sum is below pi, the argument of the product of those numbers (one atan2 call, not
     * one a triangle; each factor scaled to keep the product in range). */
    double re = 1.0, im = 0.0;
    const double *u0 = sp_u->u[0];
    for (int i = 1; i + 1 < m; i++) {
        const double *a = sp_u->u[i], *b = sp_u->u[i + 1];
        double c[3];
        cross3(a, b, c);
        double num = dot3(u0, c);
        double den = 1.0 + dot3(u0, a) + dot3(a, b) + dot3(b, u0);
        double x = re * den - im * num, y = re * num + im * den;
        double big = fabs(x) > fabs(y) ? fabs(x) : fabs(y);
        if (!(big > 0.0))
            continue; /* a degenerate triangle: no angle */
        re = x / big, im = y / big;
    }
    return fabs(2.0 * atan2(im, re));
}

typedef double v2d __attribute__((vector_size(16))); /* two lanes (GCC and Clang vectors) */

static double mass_arvo(const spoly *sp, int n)
{
    int ne = sp->nv;
    if (n == 0)
        return solid_angle(sp) / (2.0 * M_PI);
    /* the edges' values as arrays, so that the recursion's loop over them reads them in order */
    double E[MAXV + 1], s[MAXV + 1], C2[MAXV + 1], ga2[MAXV + 1], gb2[MAXV + 1], gpa[MAXV + 1],
        gpb[MAXV + 1], ha[MAXV + 1], hb[MAXV + 1];
    int m0 = (n % 2 == 0) ? 2 : 1;
    /* E(m0 - 1): E(0) = theta, E(1) = h(theta) - h(0), h = a sin psi - b cos psi; g = c(psi) */
    double S = 0.0; /* sum s_i E_i(m - 1), for tau^m */
    for (int i = 0; i < ne; i++) {
        const edge_t *e = &sp->e[i];
        double ga = e->a, gb = e->cb;
        s[i] = e->s;
        C2[i] = e->a * e->a + e->b * e->b;
        ga2[i] = ga * ga;
        gb2[i] = gb * gb;
        ha[i] = -e->b;
        hb[i] = e->a * e->sin_t - e->b * e->cos_t;
        E[i] = (m0 == 1) ? atan2(e->sin_t, e->cos_t) : hb[i] - ha[i];
        gpa[i] = (m0 == 1) ? ga : ga2[i]; /* g^m at the ends, for the step after m0 */
        gpb[i] = (m0 == 1) ? gb : gb2[i];
        S += s[i] * E[i];
    }
    int ne2 = ne + (ne & 1); /* a last lane of zeros where the count is odd */
    if (ne2 > ne)
        E[ne] = s[ne] = C2[ne] = ga2[ne] = gb2[ne] = gpa[ne] = gpb[ne] = ha[ne] = hb[ne] = 0.0;
    double tau_prev = (m0 == 1) ? 0.0 : solid_angle(sp); /* tau^(m0 - 2): tau^-1 = 0, tau^0 */
    double tau = 0.0;
    for (int m = m0;; m += 2) {
        /* tau^m = ((m-1) tau^(m-2) + sum s_i E_i(m-1)) / (m+1) */
        tau = ((m - 1) * tau_prev + S) / (m + 1);
        if (m + 2 > n)
            break;
        tau_prev = tau;
        /* E(k), k = m+1, from E(k-2) = E(m-1): k E(k) = [h g^(k-1)] + (k-1) C^2 E(k-2); and the
         * next step's sum, in the same order */
        int k = m + 1;
        v2d ik = {1.0 / k, 1.0 / k}, k1 = {k - 1, k - 1}, sum = {0.0, 0.0};
        /* two edges at a time (the arrays padded to an even count), each lane the same
         * operations in the same order as one edge alone; the next step's sum in two lanes */
        for (int i = 0; i < ne2; i += 2) {
            v2d e, a, b, c, d, g, x, y, w;
            memcpy(&e, E + i, sizeof e), memcpy(&a, hb + i, sizeof a);
            memcpy(&b, gpb + i, sizeof b), memcpy(&c, ha + i, sizeof c);
            memcpy(&d, gpa + i, sizeof d), memcpy(&g, C2 + i, sizeof g);
            memcpy(&x, ga2 + i, sizeof x), memcpy(&y, gb2 + i, sizeof y);
            memcpy(&w, s + i, sizeof w);
            e = (a * b - c * d + k1 * g * e) * ik;
            d *= x, b *= y, sum += w * e;
            memcpy(E + i, &e, sizeof e), memcpy(gpa + i, &d, sizeof d);
            memcpy(gpb + i, &b, sizeof b);
        }
        S = sum[0] + sum[1];
    }
    double mass = (n + 1) / (2.0 * M_PI) * tau;
    return mass > 0.0 ? mass : 0.0;
}

/* ------------------------------------------------------------------------------------------- */
/* Asymptotic method (large n). */

/* Lobe mass beyond a great circle at angle beta >= 0 from R, with sin(beta) = s >= 0: Q and its
 * error bound (absolute). */
static double half_mass(const lobe_ctx *lc, double s, double *err)
{
    double n = lc->n;
    double y2 = -log1p(-s * s); /* y^2 = -2 log cos(beta) */
    if (!(0.5 * n * y2 < 700.0)) { /* exp(-n y^2 / 2) underflows: nothing out there */
        *err = 0.0;
        return 0.0;
    }
    double y = sqrt(y2);
    double J0 = sqrt(M_PI / (2.0 * n)) * erfc(y * sqrt(0.5 * n));
    double ex = exp(-0.5 * n * y2);
    double J2 = (y * ex + J0) / n;
    double J4 = (y * y2 * ex + 3.0 * J2) / n;
    double K = exp(lc->logK);
    double Q = K * (J0 - 0.25 * J2 + J4 / 96.0);
    double b = y2 + 6.0 / n;
    double rel = b * b * b / 192.0;
    if (y2 > 0.5) /* the series' bound is not trusted this far out: take the value as the error */
        rel = 1.0;
    if (Q < 0.0)
        Q = 0.0;
    *err = Q * rel + 1e-15;
    return Q;
}

/* Returns 1 and the mass when the half-space form holds within the budget; 0 otherwise. */
static int mass_asymptotic(const spoly *sp, lobe_ctx *lc, double *mass_out)
{
    int ne = sp->nv;
    double Q[MAXV], Qerr[MAXV];
    int neg = -1;
    for (int i = 0; i < ne; i++) {
        double s = sp->e[i].s;
        if (s < 0.0) {
            if (neg >= 0)
                return 0; /* R outside two edges: their outer half-spaces overlap at R */
            neg = i;
        }
        Q[i] = half_mass(lc, fabs(s), &Qerr[i]);
    }
    double err = 0.0, mass;
    if (neg < 0) {
        mass = 1.0;
        for (int i = 0; i < ne; i++)
            mass -= Q[i];
    } else {
        mass = Q[neg]; /* = 1 - (1 - Q): the mass inside the edge R is outside of */
        for (int i = 0; i < ne; i++)
            if (i != neg)
                mass -= Q[i];
        Q[neg] = 1.0 - Q[neg]; /* the outer half-space's mass, for the overlap bounds */
    }
    for (int i = 0; i < ne; i++)
        err += Qerr[i];
    double budget = 0.25 * (lc->tol * fmax(mass, 0.0) + lc->eps);
    if (err > budget)
        return 0;
    /* Overlaps of outer half-spaces: at most min(Q_i, Q_j) and at most the cap beyond the
     * overlap's nearest point to R (cos^(n+1) of its angle). An edge of small Q (the many chords
     * of an end arc away from the lobe) is bounded with all its pairs at once, by Q_i (ne - 1)
     * (in all below 1e-3 of the budget): the pair loop is over the few others only. */
    double small = 1e-3 * budget / ((double)ne * ne);
    int big[MAXV], nbig = 0;
    for (int i = 0; i < ne; i++) {
        if (Q[i] <= small)
            err += Q[i] * (ne - 1);
        else
            big[nbig++] = i;
    }
    for (int bi = 0; bi < nbig && err <= budget; bi++) {
        int i = big[bi];
        for (int bj = bi + 1; bj < nbig; bj++) {
            int j = big[bj];
            double q = fmin(Q[i], Q[j]);
            if (q <= 1e-3 * budget) {
                err += q;
                continue;
            }
            const edge_t *ei = &sp->e[i], *ej = &sp->e[j];
            double x[3];
            cross3(ei->m, ej->m, x);
            double xl = sqrt(dot3(x, x));
            if (!(xl > 1e-12))
                return 0; /* (anti)parallel planes: no usable bound */
            double cbest = fabs(dot3(lc->R, x)) / xl;
            double mij = dot3(ei->m, ej->m);
            if (ej->s - ei->s * mij < 0.0 && ei->C > cbest) /* R's foot on circle i is outside j */
                cbest = ei->C;
            if (ei->s - ej->s * mij < 0.0 && ej->C > cbest)
                cbest = ej->C;
            double cap = cbest >= 1.0 ? 1.0 : exp(lc->np1 * log(cbest));
            err += fmin(q, cap);
            if (err > budget)
                break;
        }
    }
    if (err > budget)
        return 0;
    *mass_out = mass > 0.0 ? mass : 0.0;
    return 1;
}

/* ------------------------------------------------------------------------------------------- */
/* Mass of one lamp outline (vectors from P, simple; its end arcs curved), clipped at the tangent
 * plane (N) and at R . w = 0. The contour and Arvo forms are sums over the boundary, right for
 * any simple outline (Sutherland-Hodgman's extra edges along a clip plane of a concave outline
 * come in cancelling pairs); the asymptotic form's half-spaces need a convex polygon: one without
 * arcs (an outline is concave only where an end arc bulges into it). */

typedef struct {
    double a[3], b[3]; /* start, end */
    int arc;
    double ta, tb;
} piece;

/* The parts of edge i of `in` where nrm . w >= 0, in the walk's order; returns how many (<= 2). */
static int clip_edge(const outline *in, int i, const end_circle *ends, const double nrm[3],
                     piece *out)
{
    const double *a = in->v[i], *b = in->v[(i + 1) % in->nv];
    if (in->arc[i] < 0) {
        double ha = dot3(nrm, a), hb = dot3(nrm, b);
        if (ha < 0.0 && hb < 0.0)
            return 0;
        out->arc = -1;
        memcpy(out->a, a, sizeof out->a);
        memcpy(out->b, b, sizeof out->b);
        if ((ha >= 0.0) != (hb >= 0.0)) {
            double t = ha / (ha - hb), *x = ha >= 0.0 ? out->b : out->a;
            for (int k = 0; k < 3; k++)
                x[k] = a[k] + t * (b[k] - a[k]);
        }
        return 1;
    }
    /* along the circle nrm . Q(t) = A + K cos(t - tm): roots tm +- g split [lo, hi] */
    const end_circle *c = &ends[in->arc[i]];
    double ta = in->ta[i], tb = in->tb[i], lo = fmin(ta, tb), hi = fmax(ta, tb);
    double A = dot3(nrm, c->D0), Bc = c->r * dot3(nrm, c->h), Bs = c->r * dot3(nrm, c->e);
    double K = hypot(Bc, Bs), cut[4] = {lo, hi, hi, hi};
    int nc = 2;
    if (K > fabs(A)) {
        double tm = atan2(Bs, Bc), g = acos(-A / K);
        for (int s = -1; s <= 1; s += 2)
            for (int w = -1; w <= 1; w++) {
                double t = tm + s * g + 2.0 * M_PI * w;
                if (t > lo && t < hi && nc < 4)
                    cut[nc++] = t;
            }
    }
    for (int p = 1; p < nc; p++) /* sort the few cuts */
        for (int q = p; q > 0 && cut[q] < cut[q - 1]; q--) {
            double tmp = cut[q];
            cut[q] = cut[q - 1];
            cut[q - 1] = tmp;
        }
    double keep[2][2];
    int nk = 0;
    for (int p = 0; p + 1 < nc; p++) {
        double u = cut[p], w = cut[p + 1], tmid = 0.5 * (u + w);
        if (!(w > u) || A + Bc * cos(tmid) + Bs * sin(tmid) < 0.0)
            continue;
        if (nk > 0 && keep[nk - 1][1] == u)
            keep[nk - 1][1] = w; /* across a tangency */
        else if (nk < 2)
            keep[nk][0] = u, keep[nk][1] = w, nk++;
    }
    for (int p = 0; p < nk; p++) {
        piece *o = &out[p];
        const double *kp = keep[ta < tb ? p : nk - 1 - p];
        o->arc = in->arc[i];
        o->ta = ta < tb ? kp[0] : kp[1];
        o->tb = ta < tb ? kp[1] : kp[0];
        if (o->ta == ta)
            memcpy(o->a, a, sizeof o->a);
        else
            circle_point(c, o->ta, o->a);
        if (o->tb == tb)
            memcpy(o->b, b, sizeof o->b);
        else
            circle_point(c, o->tb, o->b);
    }
    return nk;
}

static void outline_push(outline *o, const double v[3], int arc, double ta, double tb)
{
    if (o->nv >= MAXO)
        return; /* not reached: two clips of the 4-edge outline give at most 32 edges */
    memcpy(o->v[o->nv], v, 3 * sizeof(double));
    o->arc[o->nv] = arc;
    o->ta[o->nv] = ta;
    o->tb[o->nv] = tb;
    o->nv++;
}

static int same3(const double a[3], const double b[3])
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* Sutherland-Hodgman with curved edges: the kept parts of the edges, joined along the clip plane
 * (a great circle seen from P) where one ends and the next starts elsewhere. */
static int outline_clip(const outline *in, const end_circle *ends, const double nrm[3],
                        outline *out)
{
    out->nv = 0;
    double last[3];
    for (int i = 0; i < in->nv; i++) {
        piece pc[2];
        int np = clip_edge(in, i, ends, nrm, pc);
        for (int p = 0; p < np; p++) {
            if (out->nv > 0 && !same3(last, pc[p].a))
                outline_push(out, last, -1, 0.0, 0.0);
            outline_push(out, pc[p].a, pc[p].arc, pc[p].ta, pc[p].tb);
            memcpy(last, pc[p].b, sizeof last);
        }
    }
    if (out->nv > 0 && !same3(last, out->v[0]))
        outline_push(out, last, -1, 0.0, 0.0);
    return out->nv;
}

/* The outline with its arcs as chords through the nodes of arc_nodes (for the closed form). */
static int outline_chords(const outline *o, const end_circle *ends, double (*V)[3])
{
    int m = 0;
    for (int i = 0; i < o->nv && m < MAXV; i++) {
        memcpy(V[m++], o->v[i], 3 * sizeof(double));
        if (o->arc[i] < 0)
            continue;
        const end_circle *c = &ends[o->arc[i]];
        for (int j = 0; j < c->nn && m < MAXV; j++) /* nodes in the walk's order, as the edge */
            if ((c->nodes[j] - o->ta[i]) * (o->tb[i] - c->nodes[j]) > 0.0)
                circle_point(c, c->nodes[j], V[m++]);
    }
    return m;
}

static double polygon_mass(const outline *o, const end_circle *ends, const double N[3],
                           lobe_ctx *lc)
{
    outline o1, o2;
    if (outline_clip(o, ends, N, &o1) < 2 || outline_clip(&o1, ends, lc->R, &o2) < 2)
        return 0.0;
    int has_arc = 0;
    for (int i = 0; i < o2.nv; i++)
        has_arc |= o2.arc[i] >= 0;
    spoly sp;
    double mass;
    if ((lc->flags & CL_SPEC_ARVO) && lc->n <= CL_SPEC_ARVO_MAX && lc->n == floor(lc->n)) {
        double V[MAXV][3];
        int nv = outline_chords(&o2, ends, V);
        if (spoly_make((const double (*)[3])V, NULL, NULL, NULL, nv, ends, lc->R, 0, &sp) == 0)
            return 0.0;
        if (lc->st) {
            lc->st->polygons++;
            lc->st->by_arvo++;
        }
        return mass_arvo(&sp, (int)lc->n);
    }
    if (spoly_make((const double (*)[3])o2.v, o2.arc, o2.ta, o2.tb, o2.nv, ends, lc->R, 1,
                   &sp) == 0)
        return 0.0;
    if (lc->st)
        lc->st->polygons++;
    if (!has_arc && (lc->flags & CL_SPEC_ASYMPTOTIC) && lc->n >= ASYM_MIN_N &&
        mass_asymptotic(&sp, lc, &mass)) {
        if (lc->st)
            lc->st->by_asymptotic++;
        return mass;
    }
    if (lc->st)
        lc->st->by_contour++;
    return mass_contour(&sp, lc);
}

/* ------------------------------------------------------------------------------------------- */
/* The row seen from P. */

typedef struct {
    double B[3];       /* the row's axis point at x = 0 */
    double P[3];       /* the shaded point */
    double xp;         /* axis coordinate of P */
    double rho;        /* distance of P from the axis */
    double hhat[3];    /* unit, from the axis toward P, perpendicular to the axis */
    double wdir[3];    /* width direction of the lamp rectangle */
    double r;
} row_view;

/* Returns 0 when the row gives nothing to P (back side of the rig, inside the tube). */
static int row_setup(const cl_rig *rig, int row, const double P[3], row_view *rv)
{
    cl_row_foot foot;
    if (!cl_row_foot_of(rig, rig->row_offset[row], P, &foot))
        return 0;
    memcpy(rv->B, foot.base, sizeof rv->B);
    memcpy(rv->P, P, sizeof rv->P);
    rv->xp = foot.x;
    rv->rho = foot.dist;
    rv->r = rig->radius;
    if (!(rv->rho > 0.0) || (rig->kind == CL_SOURCE_TUBE && !(rv->rho > rv->r)))
        return 0;
    cl_lamp_frame(rig->axis, foot.w, rv->rho, rv->hhat, rv->wdir);
    if (rig->kind == CL_SOURCE_FLAT)
        memcpy(rv->wdir, rig->across, sizeof rv->wdir);
    return 1;
}

/* The cone of eq. (10) about R: the normalised lobe beyond theta0 holds cos^(n+1)(theta0) of
 * itself, so cos^(n+1)(theta0) = tol^2/2; for a line source (whose largest value M grows like
 * sqrt(n+1), see specular.h) the cone is widened so that a line outside it gives below tol^2/2 of
 * that M. Kept as cos and sin: the tests below compare cosines (no inverse trigonometry), and
 * those are computed only where bounds that need no exp do not already decide (most rows and tubes
 * are far outside the cone: cos(theta0) >= 1 + l and sin(theta0) <= sqrt(-2 l), l = log cos). */
typedef struct {
    double l;    /* log cos(theta0) */
    double c, s; /* cos(theta0), sin(theta0); c < 0 until cone_cs */
} cone_t;

static cone_t cone_make(double np1, double tol, int kind)
{
    double t = tol < TOL_MIN ? TOL_MIN : tol;
    double l = log(0.5 * t * t) / np1;
    if (kind == CL_SOURCE_LINE)
        l -= 0.5 * log(np1) / np1;
    cone_t k = {l, -1.0, 0.0};
    return k;
}

static void cone_cs(cone_t *k)
{
    if (k->c < 0.0) {
        k->c = exp(k->l);
        k->s = sqrt(-expm1(2.0 * k->l)); /* sin from 1 - cos^2, exact for tiny angles */
    }
}

/* Does the capsule around the axis segment [xa, xb] (radius r; 0 for a line) reach into the cone?
 * The direction of the segment nearest to R: R's projection onto the plane (P, segment) if it
 * falls between the directions to the ends, else the nearer end. The capsule widens the segment
 * by delta (sin delta = r / rho): inside iff cos(angle to R) > cos(theta0 + delta). */
static int segment_in_cone(const row_view *rv, const cl_rig *rig, const double R[3], double xa,
                           double xb, cone_t *k)
{
    double da[3], db[3];
    for (int i = 0; i < 3; i++) {
        double base = rv->B[i] - rv->P[i];
        da[i] = base + xa * rig->axis[i];
        db[i] = base + xb * rig->axis[i];
    }
    double la = sqrt(dot3(da, da)), lb = sqrt(dot3(db, db));
    double ca = dot3(R, da) / la, cb = dot3(R, db) / lb;
    double cmax = fmax(ca, cb);
    double m[3];
    cross3(da, db, m); /* normal of the plane (P, segment), da to db counter-clockwise */
    double mm = dot3(m, m);
    if (mm > 0.0) {
        double rm = dot3(R, m) / mm;
        double Rp[3] = {R[0] - rm * m[0], R[1] - rm * m[1], R[2] - rm * m[2]};
        double t1[3], t2[3];
        cross3(da, Rp, t1);
        cross3(Rp, db, t2);
        if (dot3(t1, m) >= 0.0 && dot3(t2, m) >= 0.0 && dot3(Rp, da) + dot3(Rp, db) > 0.0)
            cmax = sqrt(fmax(0.0, 1.0 - rm * rm * mm)); /* |Rp| */
    }
    double sd = rig->kind == CL_SOURCE_LINE ? 0.0 : fmin(1.0, rv->r / rv->rho);
    double cd = sqrt(1.0 - sd * sd);
    /* theta0 < pi/2 (cos theta0 > 0) and delta <= pi/2: cos is monotone on [0, theta0 + delta];
     * the bound below cos(theta0 + delta) (less a rounding margin) rejects without exp */
    if (k->l > -1.0 && cmax <= (1.0 + k->l) * cd - sqrt(-2.0 * k->l) * sd - 1e-15)
        return 0;
    cone_cs(k);
    return cmax > k->c * cd - k->s * sd;
}

int cl_row_in_specular_cone(const cl_rig *rig, int row, const double P[3], const double R[3],
                            double n, double tol)
{
    double Ru[3];
    if (row < 0 || cl_rig_check(rig, row, NULL, 0) != CL_OK || !P || !R || !finite3(P) ||
        !finite3(R) || !unit3(R, Ru) || !isfinite(n) || !(n >= 0.0) || !(tol > 0.0) ||
        !(tol <= 0.5))
        return CL_ERR_ARG;
    if (rig->ntubes == 0)
        return 0;
    cone_t k = cone_make(n + 1.0, tol, rig->kind);
    /* First the plane through P and the row's axis line, which holds every direction to the axis:
     * a direction into the capsule is within delta of it, so the cone can meet the capsule only if
     * |R . m| / |m| < sin(theta0 + delta) <= sqrt(-2 l) + r / rho, m = (P - B) x axis, |m| = rho.
     * It rejects most rows with one square root and no exp. */
    double v[3], m[3];
    for (int i = 0; i < 3; i++)
        v[i] = P[i] - (rig->origin[i] + rig->row_offset[row] * rig->across[i]);
    cross3(v, rig->axis, m);
    double rho = sqrt(dot3(m, m)), rd = rig->kind == CL_SOURCE_LINE ? 0.0 : rig->radius;
    if (fabs(dot3(Ru, m)) > (sqrt(-2.0 * k.l) * rho + rd) * (1.0 + 1e-12) + 1e-300)
        return 0;
    row_view rv;
    if (!row_setup(rig, row, P, &rv))
        return 0;
    return segment_in_cone(&rv, rig, Ru, rig->tube_x0[0], rig->tube_x1[rig->ntubes - 1], &k);
}

int cl_specular_row_range(const cl_rig *rig, const double P[3], const double R[3], double n,
                          double tol, double range[2])
{
    double Ru[3], nu[3];
    if (cl_rig_check(rig, -1, NULL, 0) != CL_OK || !P || !R || !range || !finite3(P) ||
        !finite3(R) ||
        !unit3(R, Ru) || !unit3(rig->normal, nu) || !isfinite(n) || !(n >= 0.0) ||
        !(tol > 0.0) || !(tol <= 0.5))
        return CL_ERR_ARG;
    double v[3] = {P[0] - rig->origin[0], P[1] - rig->origin[1], P[2] - rig->origin[2]};
    double h = dot3(v, nu); /* P's height over the C-plane: every row's distance is >= h */
    if (!(h > 0.0))
        return 0;
    range[0] = -INFINITY;
    range[1] = INFINITY;
    /* Row o is a line in the C-plane; the plane (P, line) has normal m(o) = v x axis + o normal
     * (across x axis = -normal), and the cone meets the row's capsule only if
     * |R . m(o)| <= sin(theta0 + delta) |m(o)|, sin(delta) = r / h bounding every row's capsule. */
    cone_t k = cone_make(n + 1.0, tol, rig->kind);
    cone_cs(&k);
    double sd = rig->kind == CL_SOURCE_LINE ? 0.0 : fmin(1.0, rig->radius / h);
    double cd = sqrt(1.0 - sd * sd);
    double s = k.s * cd + k.c * sd; /* sin(theta0 + delta), theta0 + delta < pi */
    if (k.c * cd - k.s * sd <= 0.0)
        return 1; /* theta0 + delta >= pi/2: any plane through P meets the cone */
    double w[3];
    cross3(v, rig->axis, w);
    double a = dot3(Ru, w), b = dot3(Ru, nu), c0 = dot3(w, w), c1 = dot3(w, nu);
    /* (a + o b)^2 <= s^2 (c0 + 2 o c1 + o^2): A o^2 + 2 B o + C <= 0 */
    double s2 = s * s;
    double A = b * b - s2, B = a * b - s2 * c1, Cq = a * a - s2 * c0;
    double scale = sqrt(c0) + h;
    if (!(A > 1e-12))
        return 1; /* R within the cone's angle of the C-plane: the trace is unbounded */
    double disc = B * B - A * Cq;
    if (disc < 0.0)
        return 0; /* no plane through P and a row meets the cone */
    double q = -(B + copysign(sqrt(disc), B));
    double r1 = q / A, r2 = q != 0.0 ? Cq / q : r1;
    double margin = 1e-9 * (scale + fabs(r1) + fabs(r2)); /* round-off at the boundary */
    range[0] = fmin(r1, r2) - margin;
    range[1] = fmax(r1, r2) + margin;
    return 1;
}

/* The line source: L*2r/rho * int lobe(c(psi)) cos(psi) dpsi over the piece (x = xp + rho tan psi;
 * the solid angle per unit length is sin(alpha')/r^2 = rho / |PQ|^3). Returns the lobe integral
 * without L*2r/rho, in the normalised lobe's units. */
static double line_piece(const row_view *rv, const cl_rig *rig, const double N[3], double xa,
                         double xb, lobe_ctx *lc)
{
    /* tangent plane: N . (A(x) - P) = -rho N.hhat + (x - xp) N.axis > 0 */
    double na = dot3(N, rig->axis), nh = dot3(N, rv->hhat);
    if (na > 0.0)
        xa = fmax(xa, rv->xp + rv->rho * nh / na);
    else if (na < 0.0)
        xb = fmin(xb, rv->xp + rv->rho * nh / na);
    else if (!(nh < 0.0))
        return 0.0;
    if (!(xb > xa))
        return 0.0;
    double a = -dot3(lc->R, rv->hhat), b = dot3(lc->R, rig->axis);
    double C = hypot(a, b);
    if (!(C > 0.0))
        return 0.0;
    double pa = atan((xa - rv->xp) / rv->rho), pb = atan((xb - rv->xp) / rv->rho);
    arc_fn f;
    f.kind = F_LINE;
    f.C = C;
    f.C2 = C * C;
    f.s2 = 0.0;
    f.psi0 = atan2(b, a);
    f.logC = log(C);
    f.p = lc->n;
    double lo = pa, hi = pb;
    if (lc->n > 0.0) { /* the core where c^n > eps * C^n (relative: the integrand has no sign) */
        double uc = acos(exp(log(0.01 * lc->eps) / lc->n));
        lo = fmax(pa, f.psi0 - uc);
        hi = fmin(pb, f.psi0 + uc);
    }
    double v = arc_integral(&f, lo, hi, 2.5 / sqrt(lc->np1), 0.01 * lc->tol, 0.0, lc);
    return lc->np1 / (2.0 * M_PI) * v;
}

/* A point of the end circle at x, phi from hhat toward e (vector from P). */
static void arc_point(const row_view *rv, const cl_rig *rig, const double e[3], double x,
                      double cp, double sp, double out[3])
{
    double q[3];
    cl_section_point(rv->r, cp, sp, rv->hhat, e, q);
    for (int k = 0; k < 3; k++)
        out[k] = rv->B[k] + x * rig->axis[k] - rv->P[k] + q[k];
}

/* The closed form's chords (Arvo's moments need great circles; the other methods integrate the arc
 * itself): the interior nodes (phi, in walk order from `from` = +-phi0 to -from) of the chords
 * replacing the facing half-arc of the end circle at x. A chord of angle d has sagitta
 * r (1 - cos(d/2)) ~ r d^2/8, kept below
 *  - tol r everywhere (coarse chords, what a broad lobe sees: the area between chords and arc is
 *    then below 4/3 tol of the half-disc's, itself a small part of a tube's outline unless seen
 *    end-on), and
 *  - tol/4 of the lobe's width times the distance where the lobe may reach (within ARC_REACH
 *    widths of R, tested per coarse chord on the directions from P): the outline moves by below
 *    tol/4 of a lobe width there, so the mass by about tol/4 of what a lobe on the outline sees.
 * At most MAXARC - 1 nodes (past the cap the fine chords are fewer than asked: tol < ~1e-5 with
 * n > ~1e6 only). Returns the count. */
static int arc_nodes(const row_view *rv, const cl_rig *rig, const lobe_ctx *lc, double x,
                     double from, double *phi)
{
    const double *e = rv->wdir;
    double d[3];
    arc_point(rv, rig, e, x, 0.0, 0.0, d); /* the end's centre */
    double width = sqrt(dot3(d, d)) / (rv->r * sqrt(lc->np1)); /* lobe width over r */
    double span = 2.0 * fabs(from), dir = from > 0.0 ? -1.0 : 1.0;
    double mc = ceil(span / sqrt(8.0 * lc->tol)); /* d^2/8 <= tol */
    int nc = mc < 1.0 ? 1 : (mc > ARC_COARSE ? ARC_COARSE : (int)mc);
    double hc = span / nc;
    double kf = ceil(hc / sqrt(2.0 * lc->tol * fmin(1.0, width))); /* d^2/8 <= tol/4 w */
    int refine[ARC_COARSE], nr = 0;
    if (kf > 1.0) { /* which coarse chords the lobe may reach */
        double reach = ARC_REACH / sqrt(lc->np1);
        double ua[3], ub[3], um[3];
        arc_point(rv, rig, e, x, cos(from), sin(from), ua);
        unit3(ua, ua);
        for (int i = 0; i < nc; i++) {
            double pb = from + dir * hc * (i + 1), pm = pb - 0.5 * dir * hc;
            arc_point(rv, rig, e, x, cos(pb), sin(pb), ub);
            arc_point(rv, rig, e, x, cos(pm), sin(pm), um);
            unit3(ub, ub);
            unit3(um, um);
            double dd[3] = {ua[0] - ub[0], ua[1] - ub[1], ua[2] - ub[2]};
            double t = reach + sqrt(dot3(dd, dd)); /* the chord's angle is below its length */
            double cmax = fmax(fmax(dot3(lc->R, ua), dot3(lc->R, ub)), dot3(lc->R, um));
            refine[i] = t >= M_PI || cmax > cos(t);
            nr += refine[i];
            memcpy(ua, ub, sizeof ua);
        }
    }
    int k = 1;
    if (nr > 0) {
        double kmax = (double)(MAXARC - nc) / nr + 1.0;
        k = (int)fmin(kf, floor(kmax));
    }
    int m = 0;
    for (int i = 0; i < nc; i++) {
        int sub = nr > 0 && refine[i] ? k : 1;
        for (int j = 1; j <= sub; j++)
            if (i + 1 < nc || j < sub)
                phi[m++] = from + dir * hc * (i + (double)j / sub);
    }
    return m;
}

/* The interior nodes of nch equal chords of end c's half-arc. */
static int even_nodes(end_circle *c, int nch)
{
    double dir = c->from > 0.0 ? -1.0 : 1.0, span = 2.0 * fabs(c->from);
    for (int j = 1; j < nch; j++)
        c->nodes[j - 1] = c->from + dir * span * j / nch;
    return nch - 1;
}

/* A bound on the lobe mass between end c's half-arc and nch equal chords of it: each circular
 * segment of angle d has area r^2 (d - sin d) / 2 <= r^2 d^3 / 12, seen from at least dist - r
 * away (so a solid angle below alpha^2 d^3 / 12, alpha = r / (dist - r)), where the lobe's
 * density is at most (n+1)/(2 pi) cos^n of the angle from R to the disc's sphere. It falls as
 * 1 / nch^2. */
static double even_chords_error(const end_circle *c, const lobe_ctx *lc, int nch)
{
    double span = 2.0 * fabs(c->from), d = span / nch, alpha = c->r / (c->dist - c->r);
    double cr = fmax(-1.0, fmin(1.0, dot3(lc->R, c->D0) / c->dist));
    double gap = acos(cr) - asin(fmin(1.0, c->r / c->dist)); /* R to the nearest of the disc */
    double dens = gap <= 0.0 ? 1.0 : gap >= 0.5 * M_PI ? 0.0 : pow(cos(gap), lc->n);
    return lc->np1 / (2.0 * M_PI) * dens * alpha * alpha * d * d * span / 12.0;
}

/* The lobe mass of a piece's outline (polygon_mass). For the closed form the end half-arcs are
 * chords: a few equal ones first (end_circle.even). Where their error bound (even_chords_error)
 * is not within a quarter of the tolerance of that mass (plus a quarter of the floor tol^2), the
 * half-arcs take as many equal chords as the bound asks for, or arc_nodes' chords (fine where
 * the lobe reaches) when those are fewer, and the mass is found again. A broad lobe (the closed
 * form's n <= 64 is one: wider than 7 degrees, where the end disc of a 26 mm tube 2 m away is
 * 0.4 degrees in radius) sees the ends as a small part of an even outline, so about a dozen
 * chords are enough wherever the tube is not seen end-on, and the outline has 30 edges instead of
 * hundreds. */
static double lamp_mass(const row_view *rv, const cl_rig *rig, lobe_ctx *lc, const outline *o,
                        end_circle ends[2], const double N[3])
{
    int present[2] = {0, 0};
    for (int i = 0; i < o->nv; i++)
        if (o->arc[i] >= 0)
            present[o->arc[i]] = 1;
    double mass = polygon_mass(o, ends, N, lc);
    if (!((present[0] && ends[0].nn > 0) || (present[1] && ends[1].nn > 0)))
        return mass; /* no end arc, or not the closed form (the others integrate the arcs) */
    double err = 0.0;
    for (int k = 0; k < 2; k++)
        err += present[k] ? even_chords_error(&ends[k], lc, ends[k].even) : 0.0;
    double allowed = 0.25 * (lc->tol * fmax(mass - err, 0.0) + lc->eps);
    if (err <= allowed)
        return mass;
    double grow = sqrt(err / allowed); /* the bound falls as the square of the chords' angle */
    for (int k = 0; k < 2; k++) {
        if (!present[k])
            continue;
        end_circle *c = &ends[k];
        double need = ceil(c->even * grow);
        c->nn = arc_nodes(rv, rig, lc, c->x, c->from, c->nodes);
        if (need - 1.0 < c->nn)
            c->nn = even_nodes(c, (int)need);
    }
    cl_specular_stats *st = lc->st;
    lc->st = NULL; /* the same polygon, counted once */
    mass = polygon_mass(o, ends, N, lc);
    lc->st = st;
    if (st)
        st->fine_arcs++;
    return mass;
}

/* The lamp seen from P for the piece [a, b] of a tube (paper sec. 6 with the true cylinder, as
 * diffuse.c's CL_DIFFUSE_CYLINDER): a lateral point is visible iff its outward normal faces P
 * (the tube is convex), i.e. phi in [-phi0, phi0] about the direction toward P, cos(phi0) = r/rho.
 * The outline is the two silhouette generators (r^2/rho from the axis toward P, half-width
 * r sqrt(1 - r^2/rho^2)), the straight cuts across at the ends of visible intervals, and at the
 * tube's true ends the facing half-arcs of the end circles (ends[0] at b, ends[1] at a), straight
 * cuts too when the end's sphere lies outside the cone of eq. (10), which then holds below tol^2/2
 * of the lobe anyway. The half-arc of an end that P lies beyond (along the axis) bulges into the
 * outline, P seeing the end disc. CL_SPEC_STRIP: the paper's rectangle of width 2r through the
 * axis facing P (the band source of eq. (8), its width integrated exactly); CL_SOURCE_FLAT: the
 * strip of width 2r in the C-plane. */
static void lamp_outline(const row_view *rv, const cl_rig *rig, const lobe_ctx *lc, cone_t *cone,
                         double a, double b, int cap0, int cap1, int flags, outline *o,
                         end_circle ends[2])
{
    double c = 0.0, s = 1.0; /* cos, sin of phi0: the strip's edges are at phi = +-90 degrees */
    int cyl = rig->kind == CL_SOURCE_TUBE && !(flags & CL_SPEC_STRIP);
    if (cyl)
        cl_silhouette(rv->r, rv->rho, &c, &s);
    double phi0 = atan2(s, c);
    const double *e = rv->wdir; /* axis x hhat; FLAT: the across direction, hc = 0 */
    double hc = rig->kind == CL_SOURCE_FLAT ? 0.0 : c;
    int arvo = (lc->flags & CL_SPEC_ARVO) && lc->n <= CL_SPEC_ARVO_MAX && lc->n == floor(lc->n);
    o->nv = 0;
    /* the walk: generator -phi0 from a to b, the arc at b up to +phi0, generator +phi0 back,
     * the arc at a down to -phi0 */
    for (int side = 0; side < 2; side++) {
        double sg = side ? 1.0 : -1.0, x = side ? a : b;
        int cap = cyl && (side ? cap0 : cap1) &&
                  ((flags & CL_SPEC_NO_CONE) || segment_in_cone(rv, rig, lc->R, x, x, cone));
        double v0[3], v1[3];
        arc_point(rv, rig, e, side ? b : a, hc, sg * s, v0);
        arc_point(rv, rig, e, x, hc, sg * s, v1);
        outline_push(o, v0, -1, 0.0, 0.0);
        if (!cap) {
            outline_push(o, v1, -1, 0.0, 0.0);
            continue;
        }
        end_circle *ec = &ends[side];
        arc_point(rv, rig, e, x, 0.0, 0.0, ec->D0);
        memcpy(ec->h, rv->hhat, sizeof ec->h);
        memcpy(ec->e, e, sizeof ec->e);
        cross3(ec->h, ec->e, ec->nC);
        ec->r = rv->r;
        ec->dist = sqrt(dot3(ec->D0, ec->D0));
        ec->x = x, ec->from = sg * phi0;
        ec->even = ec->nn = 0;
        if (arvo) {
            /* equal chords enough for the closed form where the lobe is as dense at the end as
             * on average over the piece: the segments' share of the piece's solid angle is
             * about pi r d^2 / (12 (b - a)) (even_chords_error over the piece's
             * 2 r (b - a) / dist^2), kept below tol/4 */
            double span = 2.0 * phi0, d = sqrt(3.0 * lc->tol * (b - a) / (M_PI * rv->r));
            ec->even = (int)fmin(ARC_COARSE, fmax(4.0, ceil(span / d)));
            ec->nn = even_nodes(ec, ec->even);
        }
        outline_push(o, v1, side, sg * phi0, -sg * phi0);
    }
}

double cl_row_specular_memo(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                            const double R[3], double n, int32_t normalised, const double *iv,
                            int32_t niv, double tol, int32_t flags, cl_specular_stats *stats,
                            cl_tube_memo *memo)
{
    lobe_ctx lc;
    double Nu[3];
    if (row < 0 || cl_rig_check(rig, row, NULL, 0) != CL_OK || !P || !N || !R || !finite3(P) ||
        !finite3(N) || !finite3(R) ||
        !unit3(R, lc.R) || !unit3(N, Nu) || !isfinite(n) || !(n >= 0.0) || !(n <= 1e12) ||
        !(tol > 0.0) || !(tol <= 0.5) || niv < 0 || (niv > 0 && !iv))
        return NAN;
    for (int k = 0; k < 2 * niv; k++)
        if (!isfinite(iv[k]) || (k > 0 && iv[k] < iv[k - 1]))
            return NAN;
    row_view rv;
    cl_tube_memo_clear(memo, iv, rig->ntubes);
    if (rig->luminance == 0.0 || !row_setup(rig, row, P, &rv))
        return 0.0;
    lc.n = n;
    lc.np1 = n + 1.0;
    lc.tol = tol < TOL_MIN ? TOL_MIN : tol;
    lc.eps = lc.tol * lc.tol;
    lc.flags = flags | CL_SPEC_CONTOUR;
    lc.st = stats;
    lc.evals = 0;
    lc.logK = 0.0;
    if (n >= ASYM_MIN_N) {
        /* K_n = (n+1) Gamma((n+2)/2) / (2 sqrt(pi) Gamma((n+3)/2)); lgamma_r: no global sign */
        int sg;
        lc.logK = log(lc.np1 / (2.0 * sqrt(M_PI))) + lgamma_r(0.5 * (n + 2.0), &sg) -
                  lgamma_r(0.5 * (n + 3.0), &sg);
    }
    cone_t cone = cone_make(lc.np1, lc.tol, rig->kind);
    double total = 0.0;
    int j = 0; /* first interval that may still overlap the current tube (both are sorted) */
    for (int k = 0; k < rig->ntubes; k++) {
        double t0 = rig->tube_x0[k], t1 = rig->tube_x1[k];
        if (!(t1 > t0))
            continue;
        if (!(flags & CL_SPEC_NO_CONE) && !segment_in_cone(&rv, rig, lc.R, t0, t1, &cone)) {
            if (stats)
                stats->tubes_skipped++;
            continue;
        }
        while (iv && j < niv && iv[2 * j + 1] <= t0)
            j++;
        if (iv && memo && k < memo->n && memo->added[k] && cl_tube_seen_whole(iv, niv, j, t0, t1)) {
            total += memo->value[k]; /* the piece [t0, t1] with both caps, as below */
            continue;
        }
        for (int q = (iv ? j : 0); iv ? q < niv : q < 1; q++) {
            double a = t0, b = t1;
            if (iv) {
                if (iv[2 * q + 1] <= t0) {
                    j = q + 1;
                    continue;
                }
                if (iv[2 * q] >= t1)
                    break;
                a = fmax(t0, iv[2 * q]);
                b = fmin(t1, iv[2 * q + 1]);
            }
            /* a part outside the cone of eq. (10) holds below its share of tol^2/2 of the lobe
             * (the shadow stage's parts far from the footprint, shade.c's windows about their
             * ends) */
            if (!(b > a) || (iv && !(flags & CL_SPEC_NO_CONE) &&
                             !segment_in_cone(&rv, rig, lc.R, a, b, &cone)))
                continue;
            if (rig->kind == CL_SOURCE_LINE) {
                total += 2.0 * rv.r / rv.rho * line_piece(&rv, rig, Nu, a, b, &lc);
                continue;
            }
            double eps_end = 1e-12 * (t1 - t0); /* a piece ending here is at the true end */
            int cap0 = a <= t0 + eps_end, cap1 = b >= t1 - eps_end;
            outline o;
            end_circle ends[2];
            lamp_outline(&rv, rig, &lc, &cone, a, b, cap0, cap1, flags, &o, ends);
            double mass = lamp_mass(&rv, rig, &lc, &o, ends, Nu);
            if (!iv && memo && k < CL_TUBE_MEMO)
                memo->value[k] = mass, memo->added[k] = 1;
            total += mass;
        }
    }
    if (stats)
        stats->evals += lc.evals;
    double scale = normalised ? 1.0 : 2.0 * M_PI / lc.np1;
    return rig->luminance * scale * total;
}

double cl_row_specular_ex(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                          const double R[3], double n, int32_t normalised, const double *iv,
                          int32_t niv, double tol, int32_t flags, cl_specular_stats *stats)
{
    return cl_row_specular_memo(rig, row, P, N, R, n, normalised, iv, niv, tol, flags, stats,
                                NULL);
}
