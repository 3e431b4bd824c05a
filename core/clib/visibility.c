/*
 * Exact hidden-surface removal on the rational patches (sec. 1): a scanline method with Bezier
 * clipping of the homogeneous control points against each sample's two planes (eq. (5)-(6)),
 * Newton finishing where a sub-patch provably holds one root, trims tested on the hit.
 * Pieces, active lists, clipping, robustness and the tests: docs/algorithms.md, "Hidden surfaces".
 */
#include "vec3.h"
#include "bezier.h"
#include "cl_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define SPLIT_KEEP 0.8    /* split when a clip round keeps more than 80 % of the area (NSK 1990) */
#define STACK_CAP 192     /* sub-patches pending per search (depth-first: about 2 per level) */
#define NODE_LIMIT 2000   /* clip rounds per (sample, patch): a guard against pathologies */
#define BLOCK_LINES 8     /* sub-scanlines per work item: the active list is updated along them */
#define TAU_REL 1e-12     /* band half-width for d1, d2, relative to the scene size */
#define CONV_REL 1e-9     /* accepted sub-patch: control points this close to the ray (relative) */
#define NEAR_REL 1e-9     /* least depth of a hit (relative): the ray starts at the eye */
#define PIECE_SAMPLES 16  /* patches are cut into pieces at most this many samples across ... */
#define PIECE_LEVELS 12   /* ... in at most this many halvings (4096 pieces a patch) */
#define NEWTON_RHO 0.9    /* Newton finishing where rho(|Jc^-1| R) < this (one_to_one) ... */
#define NEWTON_REL 1e-3   /* ... down to this fraction of conv in both plane distances ... */
#define NEWTON_STEPS 8    /* ... in at most this many steps */

/* A piece's part of its face's trims: the edges meeting its parameter box, so that a hit is tested
 * against these few (cl_trim_inside_from, from a point of the box off them) instead of the whole
 * loops. */
typedef struct {
    int32_t n;             /* edges; -1: no test (untrimmed, or no edge meets it: wholly on) */
    int32_t inside;        /* is ref on the face */
    int64_t off;           /* its edges: tr_edge + 2 * off */
    double ref[2];         /* a point of its box off those edges, in face parameters */
} piece_trim;

typedef struct {
    const cl_scene *s;
    const cl_camera *cam;
    cl_hits *out;
    cl_progress *progress;
    int aa, ws, hs;        /* samples per pixel side, samples per line, sub-scanlines */
    double k;              /* per pixel: view slope (perspective) or world length (ortho) */
    double eps, tau, conv, near;
    int maxn;              /* most control points of a patch */
    double *psize;         /* per patch: the diagonal of its control points' box */
    /* pieces: sub-patches of the visible patches, each at most PIECE_SAMPLES across on the image
     * so that the projected bounds cull tightly and the clipping starts near its answer */
    int npieces, cap;
    int32_t *pc_patch;     /* per piece: its patch */
    double *pc_box;        /* 4 per piece: its range [u0, u1] x [v0, v1] of the patch */
    double *pc_cp;         /* its control points, 4 per point, at pc_off[i] */
    double *pc_eu;         /* the same as Euclidean points (x, y, z, 1): candidate's quick test */
    int64_t *pc_off, ncp, cpcap;
    piece_trim *pc_trim;   /* per piece: the trim edges its hits are tested against */
    int32_t *tr_edge;      /* those edges, 2 vertex indices each, at pc_trim[i].off */
    int64_t ntr, trcap;
    int32_t *ylo, *yhi;    /* per piece: the sub-scanlines it may cover */
    double *xlo, *xhi;     /* per piece: the sample columns it may cover */
    int32_t *order;        /* pieces sorted by ylo */
    int32_t *bucket;       /* hs+1: order[bucket[r] .. bucket[r+1]) start at line r */
    double *colplane;      /* 4 per sample column: the plane through the eye and the column */
    int failed;            /* a worker ran out of memory */
    cl_visibility_stats count; /* the set-up's counts (pieces); the workers add theirs to out */
} vis;

typedef struct {
    double o[3], d[3];     /* ray origin and unit direction */
    double p2[4], p3[4];   /* column plane and depth function (p1 is the line's) */
} ray;

typedef struct {
    double u0, u1, v0, v1;
} node;

typedef struct {
    int32_t piece;
    int64_t off;           /* first d1 value of the piece in the line's pool */
    double xlo, xhi;
} entry;

typedef struct {
    int32_t *active, *open, *cand;
    double *cand_z;
    entry *ent;
    double *d1;            /* the line's d1 values of the entries' control points */
    int64_t d1cap;
    double *pool;          /* STACK_CAP sub-patches of 4*maxn values: (d1, d2, d3, w) each */
    node *nodes;
    double *tmp, *tmp2;
    cl_visibility_stats count; /* this worker's counts, added to the output's at the end */
} scratch;

typedef struct {
    int32_t patch, piece;
    double u, v, t;
    double a, b;           /* the same point in piece coordinates */
    double P[3], Pu[3], Pv[3], N[3]; /* point, derivatives and unit normal there */
} hit;

static double clamp01(double x)
{
    return x < 0.0 ? 0.0 : x > 1.0 ? 1.0 : x;
}

static int piece_n(const vis *v, int i)
{
    int p = v->pc_patch[i];
    return (v->s->degree[2 * p] + 1) * (v->s->degree[2 * p + 1] + 1);
}

/* plane . (w x, w y, w z, w) */
static double hdot(const double *pl, const double *h)
{
    return pl[0] * h[0] + pl[1] * h[1] + pl[2] * h[2] + pl[3] * h[3];
}

/* Offsets of sample column sx (or line sy) from the view centre: slope (perspective) or length. */
static double col_offset(const vis *v, int sx)
{
    return ((sx + 0.5) / v->aa - 0.5 * v->cam->width) * v->k;
}

static double line_offset(const vis *v, int sy)
{
    return (0.5 * v->cam->height - (sy + 0.5) / v->aa) * v->k;
}

/* The scan plane of line sy: through the eye and the line (eq. (5)-(6)'s plane y = y_s z / z0). */
static void scan_plane(const vis *v, int sy, double p1[4])
{
    const cl_camera *c = v->cam;
    double yy = line_offset(v, sy);
    if (c->ortho) {
        memcpy(p1, c->up, 3 * sizeof(double));
        p1[3] = -dot3(c->up, c->eye) - yy;
        return;
    }
    double b[3] = {c->forward[0] + yy * c->up[0], c->forward[1] + yy * c->up[1],
                   c->forward[2] + yy * c->up[2]};
    cross3(c->right, b, p1);
    unit3(p1, p1);
    p1[3] = -dot3(p1, c->eye);
}

/* The plane through the eye and sample column sx (the same for every line). */
static void column_plane(const vis *v, int sx, double p2[4])
{
    const cl_camera *c = v->cam;
    double xx = col_offset(v, sx);
    if (c->ortho) {
        memcpy(p2, c->right, 3 * sizeof(double));
        p2[3] = -dot3(c->right, c->eye) - xx;
        return;
    }
    double cc[3] = {c->forward[0] + xx * c->right[0], c->forward[1] + xx * c->right[1],
                    c->forward[2] + xx * c->right[2]};
    cross3(c->up, cc, p2);
    unit3(p2, p2);
    p2[3] = -dot3(p2, c->eye);
}

/* The ray of sample (sx, sy): origin, unit direction, the column plane and the depth function. */
static void sample_ray(const vis *v, int sx, int sy, ray *r)
{
    const cl_camera *c = v->cam;
    double xx = col_offset(v, sx), yy = line_offset(v, sy);
    for (int a = 0; a < 3; a++) {
        if (c->ortho) {
            r->o[a] = c->eye[a] + xx * c->right[a] + yy * c->up[a];
            r->d[a] = c->forward[a];
        } else {
            r->o[a] = c->eye[a];
            r->d[a] = c->forward[a] + xx * c->right[a] + yy * c->up[a];
        }
    }
    if (!c->ortho)
        unit3(r->d, r->d);
    memcpy(r->p2, v->colplane + 4 * sx, 4 * sizeof(double));
    memcpy(r->p3, r->d, 3 * sizeof(double));
    r->p3[3] = -dot3(r->d, r->o);
}

/* ------------------------------------------------------------------------------------------- */
/* Bezier clipping of one patch against one ray                                                 */

/* Narrows [*a, *b] (parameter `along`) to where the function f = c . P_ij of the sub-patch h may
 * be <= tau (want & 1) and >= -tau (want & 2), tau in distance units (tau w_ij homogeneous); each
 * side is the lower (upper) convex hull of the column extremes meeting the band (NSK 1990).
 * Returns 0 if nothing is left. */
static int clip_fn(const double *h, int du, int dv, int along, const double c[4], double tau,
                   int want, double *a, double *b)
{
    int n = along == 0 ? du : dv, m = along == 0 ? dv : du;
    int si = along == 0 ? dv + 1 : 1, sj = along == 0 ? 1 : dv + 1;
    double elo[33], ehi[33], lo, hi;
    for (int i = 0; i <= n; i++) {
        double mn = INFINITY, mx = INFINITY;
        for (int j = 0; j <= m; j++) {
            const double *x = h + 4 * (i * si + j * sj);
            double f = hdot(c, x), t = tau * x[3];
            if (f - t < mn)
                mn = f - t;
            if (-f - t < mx)
                mx = -f - t;
        }
        elo[i] = mn, ehi[i] = mx;
    }
    if (want & 1) {
        if (!cl_bez_hull_reach(elo, n, &lo, &hi))
            return 0;
        *a = lo > *a ? lo : *a, *b = hi < *b ? hi : *b;
    }
    if (want & 2) {
        if (!cl_bez_hull_reach(ehi, n, &lo, &hi))
            return 0;
        *a = lo > *a ? lo : *a, *b = hi < *b ? hi : *b;
    }
    return *a <= *b;
}

/* The unit normals ab[along] = (a, b) of the lines L_u, L_v through the origin of the (d1, d2)
 * plane along which the sub-patch's image varies least as u (v) changes (NSK 1990): L_u is parallel
 * to the image of the v edges, so the distance to L_u varies mainly with u and one clip on it
 * narrows u even when the ray's two planes cut the patch at a slant. */
static void clip_lines(const double *h, int du, int dv, double ab[2][2])
{
    const int corner[4] = {0, du * (dv + 1), dv, du * (dv + 1) + dv}; /* 00, 10, 01, 11 */
    double q[4][2];
    for (int k = 0; k < 4; k++) {
        const double *x = h + 4 * corner[k];
        double iw = 1.0 / x[3];
        q[k][0] = x[0] * iw, q[k][1] = x[1] * iw;
    }
    for (int along = 0; along < 2; along++) {
        double e[2];
        for (int c = 0; c < 2; c++) /* along u: the v edges 00 -> 01, 10 -> 11; along v: u edges */
            e[c] = along == 0 ? q[2][c] - q[0][c] + q[3][c] - q[1][c]
                              : q[1][c] - q[0][c] + q[3][c] - q[2][c];
        double l2 = e[0] * e[0] + e[1] * e[1];
        if (!(l2 > 0.0) || !isfinite(l2)) { /* no edge direction: this parameter's plane */
            ab[along][0] = along == 0 ? 1.0 : 0.0, ab[along][1] = along == 0 ? 0.0 : 1.0;
            continue;
        }
        double il = 1.0 / sqrt(l2);
        ab[along][0] = -e[1] * il, ab[along][1] = e[0] * il;
    }
}

/* The parameter range along `along` where the sub-patch h may hold a hit: the distance to L
 * within tau, and near <= depth <= best. Any root has distance 0 to every line through the origin,
 * so the clip never loses one; u uses L_u and v uses L_v, which together pin the root down. */
static int clip_dir(const vis *v, const double *h, int du, int dv, int along, const double ab[2],
                    double zmin, double zmax, double best, double *lo, double *hi)
{
    double a = 0.0, b = 1.0;
    const double line[4] = {ab[0], ab[1], 0.0, 0.0};
    if (!clip_fn(h, du, dv, along, line, v->tau, 3, &a, &b))
        return 0;
    if (a <= 0.0 && b >= 1.0) {
        /* L did not narrow: the patch's image is (nearly) a segment along L, as for a patch
         * seen edge-on; the distance to L's perpendicular is what varies then */
        const double perp[4] = {-ab[1], ab[0], 0.0, 0.0};
        if (!clip_fn(h, du, dv, along, perp, v->tau, 3, &a, &b))
            return 0;
    }
    if (zmin < v->near) {
        const double c[4] = {0.0, 0.0, 1.0, -v->near};
        if (!clip_fn(h, du, dv, along, c, 0.0, 2, &a, &b))
            return 0;
    }
    if (zmax > best) {
        const double c[4] = {0.0, 0.0, 1.0, -best};
        if (!clip_fn(h, du, dv, along, c, 0.0, 1, &a, &b))
            return 0;
    }
    *lo = a, *hi = b;
    return 1;
}

/* Least and greatest depth of a sub-patch (convex hull: d3/w is a weighted mean of d3_ij/w_ij). */
static void depth_range(const double *h, int n, double *zmin, double *zmax)
{
    double a = INFINITY, b = -INFINITY;
    for (int k = 0; k < n; k++) {
        double z = h[4 * k + 2] / h[4 * k + 3];
        if (z < a)
            a = z;
        if (z > b)
            b = z;
    }
    *zmin = a, *zmax = b;
}

/* Do all control points lie within conv of the ray (both planes) and of each other in depth? */
static int converged(const vis *v, const double *h, int n, double zmin, double zmax)
{
    if (zmax - zmin > v->conv)
        return 0;
    for (int k = 0; k < n; k++) {
        double lim = v->conv * h[4 * k + 3];
        if (fabs(h[4 * k]) > lim || fabs(h[4 * k + 1]) > lim)
            return 0;
    }
    return 1;
}

/* Bernstein polynomials of degree n at s and their derivatives (n <= CL_MAX_DEGREE). */
static void bernstein(int n, double s, double *b, double *db)
{
    double t = 1.0 - s;
    b[0] = 1.0;
    for (int k = 1; k < n; k++) { /* degree n - 1 first: the derivatives are its differences */
        b[k] = s * b[k - 1];
        for (int j = k - 1; j > 0; j--)
            b[j] = t * b[j] + s * b[j - 1];
        b[0] *= t;
    }
    if (n == 0) {
        db[0] = 0.0;
        return;
    }
    db[n] = n * b[n - 1], db[0] = -n * b[0];
    for (int j = n - 1; j > 0; j--)
        db[j] = n * (b[j - 1] - b[j]);
    b[n] = s * b[n - 1];
    for (int j = n - 1; j > 0; j--)
        b[j] = t * b[j] + s * b[j - 1];
    b[0] *= t;
}

/* Point and first derivatives of the rational patch cp at (u, v) from the Bernstein sums (the
 * quotient rule on the homogeneous sums). Returns -1 if the weight vanishes there. */
static int patch_frame(const double *cp, int du, int dv, double u, double v, double P[3],
                       double Pu[3], double Pv[3])
{
    double bu[CL_MAX_DEGREE + 1], dbu[CL_MAX_DEGREE + 1], bv[CL_MAX_DEGREE + 1];
    double dbv[CL_MAX_DEGREE + 1], H[4] = {0}, Hu[4] = {0}, Hv[4] = {0};
    bernstein(du, u, bu, dbu);
    bernstein(dv, v, bv, dbv);
    for (int i = 0; i <= du; i++)
        for (int j = 0; j <= dv; j++) {
            const double *x = cp + 4 * (i * (dv + 1) + j);
            double b = bu[i] * bv[j], bs = dbu[i] * bv[j], bt = bu[i] * dbv[j];
            for (int c = 0; c < 4; c++)
                H[c] += b * x[c], Hu[c] += bs * x[c], Hv[c] += bt * x[c];
        }
    if (!(H[3] > 0.0) && !(H[3] < 0.0))
        return -1;
    double iw = 1.0 / H[3];
    for (int c = 0; c < 3; c++) {
        P[c] = H[c] * iw;
        Pu[c] = (Hu[c] - P[c] * Hu[3]) * iw, Pv[c] = (Hv[c] - P[c] * Hv[3]) * iw;
    }
    return 0;
}

/* The point (a, b) of piece i (piece coordinates): the hit if it is in front, nearer, and on the
 * face; evaluated on the patch itself (the piece's range mapped back). Its normal is the unit
 * Pu x Pv where that is well conditioned, else by the rule of cl_bez_normal (the limit at
 * collapsed edges; facing the eye if no normal exists at all). */
static void accept(const vis *v, scratch *sc, int i, double a, double b, const ray *r, hit *best)
{
    int p = v->pc_patch[i], du = v->s->degree[2 * p], dv = v->s->degree[2 * p + 1];
    const double *cp = cl_patch_cp(v->s, p), *bx = v->pc_box + 4 * i;
    double u = bx[0] + a * (bx[1] - bx[0]), w = bx[2] + b * (bx[3] - bx[2]);
    double P[3], Pu[3], Pv[3], N[3];
    if (patch_frame(cp, du, dv, u, w, P, Pu, Pv) != 0)
        return;
    double q[3] = {P[0] - r->o[0], P[1] - r->o[1], P[2] - r->o[2]};
    double t = dot3(q, r->d);
    if (!(t >= v->near && t < best->t))
        return;
    const piece_trim *tr = v->pc_trim + i;
    if (tr->n >= 0) {
        double q[2];
        cl_trim_face_point(v->s, p, u, w, q);
        sc->count.trim_tests++, sc->count.trim_edges += tr->n;
        if (!cl_trim_inside_from(v->s, v->tr_edge + 2 * tr->off, tr->n, tr->ref, tr->inside, q)) {
            sc->count.trim_rejects++;
            return;
        }
    }
    cross3(Pu, Pv, N);
    double l2 = dot3(N, N), la2 = dot3(Pu, Pu), lb2 = dot3(Pv, Pv), size = v->psize[p];
    /* well inside cl_bez_frame's own test (which would give the same normal) */
    if (l2 > 1e-12 * la2 * lb2 && la2 > 1e-16 * size * size && lb2 > 1e-16 * size * size &&
        isfinite(l2)) {
        double il = 1.0 / sqrt(l2);
        N[0] *= il, N[1] *= il, N[2] *= il;
    } else {
        double Q[3], Qu[3], Qv[3];
        if (cl_bez_frame(cp, du, dv, u, w, size, Q, Qu, Qv, N) != 0)
            memcpy(N, r->d, sizeof N);
    }
    best->patch = p, best->piece = i, best->u = u, best->v = w, best->t = t;
    best->a = a, best->b = b;
    memcpy(best->P, P, sizeof P), memcpy(best->Pu, Pu, sizeof Pu);
    memcpy(best->Pv, Pv, sizeof Pv), memcpy(best->N, N, sizeof N);
}

/* What one_to_one learns of a sub-patch: its Jacobian's interval [Jc - R, Jc + R], Jc's inverse
 * and the range of its weights, which bound where a root can be and what a Newton step leaves
 * (newton). */
typedef struct {
    double rad[2][2];      /* R */
    double inv[2][2];      /* Y = Jc^-1 */
    double wmin, wmax;
} spread;

/* Range lo[c][d], hi[c][d] (c = 0, 1: d1, d2) of the differences x[step] - x of the sub-patch h's
 * control points x = h + si i + 4 j (i < ni, j < nj): the derivative net along parameter d, over
 * its degree. Accumulated in locals: the loop is the hot part of one_to_one. */
static void net_range(const double *h, int ni, int nj, int si, int step, double lo[2][2],
                      double hi[2][2], int d)
{
    double l0 = INFINITY, l1 = INFINITY, h0 = -INFINITY, h1 = -INFINITY;
    for (int i = 0; i < ni; i++)
        for (int j = 0; j < nj; j++) {
            const double *x = h + si * i + 4 * j;
            double g0 = x[step] - x[0], g1 = x[step + 1] - x[1];
            l0 = g0 < l0 ? g0 : l0, h0 = g0 > h0 ? g0 : h0;
            l1 = g1 < l1 ? g1 : l1, h1 = g1 > h1 ? g1 : h1;
        }
    lo[0][d] = l0, lo[1][d] = l1, hi[0][d] = h0, hi[1][d] = h1;
}

/* Is G = (d1, d2), the homogeneous distances of the sub-patch h to the ray's two planes, one-to-one
 * on the sub-patch? G's roots are the ray's hits (w > 0). For x != y in the parameter square,
 * G(x) - G(y) = M (x - y) with M the mean of the Jacobian on the segment, which lies in the
 * interval matrix [Jc - R, Jc + R] bounded by the derivative nets (convex hull property). Every
 * matrix there is regular when rho(|Jc^-1| R) < 1 (Beeck's criterion): then the square holds at
 * most one hit, and a root that Newton's method finds in it is the only one. A tangent ray (J
 * singular at the tangent point) always fails the test and is left to the clipping. */
static int one_to_one(const double *h, int du, int dv, spread *sp)
{
    if (du < 1 || dv < 1)
        return 0;
    double lo[2][2], hi[2][2], wmin = INFINITY, wmax = -INFINITY;
    int si = 4 * (dv + 1), n = (du + 1) * (dv + 1);
    for (int k = 0; k < n; k++) {
        double w = h[4 * k + 3];
        wmin = w < wmin ? w : wmin, wmax = w > wmax ? w : wmax;
    }
    net_range(h, du, dv + 1, si, si, lo, hi, 0); /* differences along u: the u-derivative net / du */
    net_range(h, du + 1, dv, si, 4, lo, hi, 1);  /* along v */
    double m[2][2];
    for (int c = 0; c < 2; c++)
        for (int d = 0; d < 2; d++) {
            double f = d == 0 ? du : dv;
            m[c][d] = 0.5 * (lo[c][d] + hi[c][d]) * f;
            sp->rad[c][d] = 0.5 * (hi[c][d] - lo[c][d]) * f;
        }
    sp->wmin = wmin, sp->wmax = wmax;
    double det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    if (!(fabs(det) > 0.0) || !isfinite(det))
        return 0;
    double id = 1.0 / det;
    sp->inv[0][0] = m[1][1] * id, sp->inv[0][1] = -m[0][1] * id;
    sp->inv[1][0] = -m[1][0] * id, sp->inv[1][1] = m[0][0] * id;
    double a[2][2]; /* |Y| R */
    for (int c = 0; c < 2; c++)
        for (int d = 0; d < 2; d++)
            a[c][d] = fabs(sp->inv[c][0]) * sp->rad[0][d] + fabs(sp->inv[c][1]) * sp->rad[1][d];
    /* rho = half + sqrt(diff^2 + a01 a10) for this non-negative 2 x 2 matrix */
    double half = 0.5 * (a[0][0] + a[1][1]), diff = 0.5 * (a[0][0] - a[1][1]);
    double room = NEWTON_RHO - half;
    return room > 0.0 && diff * diff + a[0][1] * a[1][0] < room * room;
}

/* Can the sub-patch (one_to_one, spread sp) hold a hit, given G = g at (s, t) inside its square X?
 * A root x of G - e (|e| <= tau w: the clipping's band) in X has G(x0) - e + M (x - x0) = 0 with
 * M = Jc + E, |E| <= R, so x - x0 = -Y (G(x0) - e) - Y E (x - x0) lies in the Krawczyk box
 * -Y G(x0) +- |Y| (R r + tau w_max), r the farthest reach of X from x0. No hit if that box
 * misses X. */
static int krawczyk_may_hold(const vis *v, const spread *sp, const double g[2], double s,
                             double t)
{
    double r[2] = {s > 0.5 ? s : 1.0 - s, t > 0.5 ? t : 1.0 - t}, x0[2] = {s, t};
    double e = v->tau * sp->wmax;
    for (int c = 0; c < 2; c++) {
        const double *y = sp->inv[c];
        double kc = x0[c] - (y[0] * g[0] + y[1] * g[1]);
        double kr = fabs(y[0]) * (sp->rad[0][0] * r[0] + sp->rad[0][1] * r[1] + e) +
                    fabs(y[1]) * (sp->rad[1][0] * r[0] + sp->rad[1][1] * r[1] + e);
        kr = kr * (1.0 + 1e-9) + 1e-12; /* rounding */
        if (kc + kr < 0.0 || kc - kr > 1.0)
            return 0;
    }
    return 1;
}

/* Newton's method on G = (d1, d2) of the sub-patch h (one_to_one, spread sp) from (s, t) (its own
 * coordinates): the root where both homogeneous distances are below NEWTON_REL of conv (times w),
 * if the iteration reaches it inside the parameter square. A step d from x leaves
 * |G(x + d) - G(x) - J(x) d| = |(M - J(x)) d| <= 2 R |d| (M and J(x) both in [Jc - R, Jc + R]),
 * so a step from inside the square whose bound is below the tolerance needs no evaluation after
 * it (the square is convex: the whole step lies where the bounds hold). Returns 1 with the root,
 * -1 if the square holds none (krawczyk_may_hold at the start), 0 if undecided (the clipping goes
 * on). */
static int newton(const vis *v, const double *h, int du, int dv, const spread *sp, double *ps,
                  double *pt)
{
    double bu[CL_MAX_DEGREE + 1], dbu[CL_MAX_DEGREE + 1], bv[CL_MAX_DEGREE + 1];
    double dbv[CL_MAX_DEGREE + 1], s = *ps, t = *pt;
    double tol = NEWTON_REL * v->conv, tolw = tol * sp->wmin;
    int si = 4 * (dv + 1);
    for (int it = 0; it < NEWTON_STEPS; it++) {
        bernstein(du, s, bu, dbu);
        bernstein(dv, t, bv, dbv);
        double g[2] = {0.0, 0.0}, gs[2] = {0.0, 0.0}, gt[2] = {0.0, 0.0}, w = 0.0;
        for (int i = 0; i <= du; i++)
            for (int j = 0; j <= dv; j++) {
                const double *x = h + si * i + 4 * j;
                double b = bu[i] * bv[j], bs = dbu[i] * bv[j], bt = bu[i] * dbv[j];
                g[0] += b * x[0], g[1] += b * x[1], w += b * x[3];
                gs[0] += bs * x[0], gs[1] += bs * x[1];
                gt[0] += bt * x[0], gt[1] += bt * x[1];
            }
        if (it == 0 && !krawczyk_may_hold(v, sp, g, s, t))
            return -1;
        int done = fabs(g[0]) <= tol * w && fabs(g[1]) <= tol * w;
        if (!done) {
            double det = gs[0] * gt[1] - gt[0] * gs[1];
            if (!(fabs(det) > 0.0))
                return 0;
            double ds = (g[0] * gt[1] - gt[0] * g[1]) / det;
            double dt = (gs[0] * g[1] - g[0] * gs[1]) / det;
            int from_inside = s >= 0.0 && s <= 1.0 && t >= 0.0 && t <= 1.0;
            s -= ds, t -= dt;
            ds = fabs(ds), dt = fabs(dt);
            done = from_inside && 2.0 * (sp->rad[0][0] * ds + sp->rad[0][1] * dt) <= tolw &&
                   2.0 * (sp->rad[1][0] * ds + sp->rad[1][1] * dt) <= tolw;
            /* outside the square by more than twice the step: converging to a root outside it
             * (the ray misses this sub-patch), which the clipping rejects sooner */
            double reach = 2.0 * (ds + dt);
            if (!(s >= -reach && s <= 1.0 + reach && t >= -reach && t <= 1.0 + reach))
                return 0;
        }
        if (done) {
            if (!(s >= 0.0 && s <= 1.0 && t >= 0.0 && t <= 1.0))
                return 0;
            *ps = s, *pt = t;
            return 1;
        }
    }
    return 0;
}

/* Depth-first Bezier clipping of piece i (its line's d1 values given) against ray r; warm, if not
 * NULL, is where the previous sample met this piece (piece coordinates): Newton starts there. */
static void clip_piece(const vis *v, scratch *sc, int i, const double *d1, const ray *r,
                       const double *warm, hit *best)
{
    const double *cp = v->pc_cp + v->pc_off[i];
    int p = v->pc_patch[i];
    int du = v->s->degree[2 * p], dv = v->s->degree[2 * p + 1], n = (du + 1) * (dv + 1);
    int stride = 4 * n;
    double *pool = sc->pool;
    for (int k = 0; k < n; k++) {
        const double *P = cp + 4 * k;
        pool[4 * k] = d1[k];
        pool[4 * k + 1] = hdot(r->p2, P);
        pool[4 * k + 2] = hdot(r->p3, P);
        pool[4 * k + 3] = P[3];
    }
    sc->nodes[0] = (node){0.0, 1.0, 0.0, 1.0};
    int top = 0;
    sc->count.clips++;
    for (int rounds = 0; top >= 0 && rounds < NODE_LIMIT; rounds++) {
        sc->count.clip_rounds++;
        node *nd = sc->nodes + top;
        double *h = pool + (size_t)top * stride, zmin, zmax;
        depth_range(h, n, &zmin, &zmax);
        if (zmax < v->near || zmin > best->t) {
            top--;
            continue;
        }
        if (converged(v, h, n, zmin, zmax) ||
            (nd->u1 - nd->u0 <= v->eps && nd->v1 - nd->v0 <= v->eps) || top + 1 >= STACK_CAP) {
            accept(v, sc, i, 0.5 * (nd->u0 + nd->u1), 0.5 * (nd->v0 + nd->v1), r, best);
            top--;
            continue;
        }
        spread sp;
        if (one_to_one(h, du, dv, &sp)) {
            /* at most one hit here: Newton's method finds it (from the previous sample's point
             * on the piece when it lies here) far sooner than more clipping rounds */
            double wu = nd->u1 - nd->u0, wv = nd->v1 - nd->v0, a = 0.5, b = 0.5;
            if (warm && warm[0] >= nd->u0 && warm[0] <= nd->u1 && warm[1] >= nd->v0 &&
                warm[1] <= nd->v1)
                a = (warm[0] - nd->u0) / wu, b = (warm[1] - nd->v0) / wv;
            int found = newton(v, h, du, dv, &sp, &a, &b);
            if (found > 0)
                accept(v, sc, i, nd->u0 + a * wu, nd->v0 + b * wv, r, best);
            if (found != 0) {
                top--;
                continue;
            }
        }
        double area0 = (nd->u1 - nd->u0) * (nd->v1 - nd->v0), ab[2][2];
        int empty = 0;
        clip_lines(h, du, dv, ab); /* from the round's start: any line through 0 is valid */
        for (int along = 0; along < 2 && !empty; along++) {
            double lo, hi;
            if (!clip_dir(v, h, du, dv, along, ab[along], zmin, zmax, best->t, &lo, &hi)) {
                empty = 1;
                break;
            }
            if (lo <= 0.0 && hi >= 1.0)
                continue;
            if (along == 0) {
                cl_bez_sub_patch(h, du, dv, lo, hi, 0.0, 1.0, h);
                double w = nd->u1 - nd->u0;
                nd->u1 = nd->u0 + hi * w, nd->u0 = nd->u0 + lo * w;
            } else {
                cl_bez_sub_patch(h, du, dv, 0.0, 1.0, lo, hi, h);
                double w = nd->v1 - nd->v0;
                nd->v1 = nd->v0 + hi * w, nd->v0 = nd->v0 + lo * w;
            }
            /* zmin, zmax of the unclipped sub-patch still bound it: the v clip stays valid */
        }
        if (empty) {
            top--;
            continue;
        }
        if ((nd->u1 - nd->u0) * (nd->v1 - nd->v0) <= SPLIT_KEEP * area0)
            continue;
        /* Too little clipped (several roots, a tangency or a large curved patch): halve along the
         * wider parameter range and visit the nearer half first, so its hit prunes the other. */
        int along = nd->u1 - nd->u0 >= nd->v1 - nd->v0 ? 0 : 1;
        node a = *nd, b = *nd;
        if (along == 0) {
            cl_bez_split_u(h, du, dv, 0.5, sc->tmp, sc->tmp2);
            a.u1 = b.u0 = 0.5 * (nd->u0 + nd->u1);
        } else {
            cl_bez_split_v(h, du, dv, 0.5, sc->tmp, sc->tmp2);
            a.v1 = b.v0 = 0.5 * (nd->v0 + nd->v1);
        }
        double za, zb, dummy;
        depth_range(sc->tmp, n, &za, &dummy);
        depth_range(sc->tmp2, n, &zb, &dummy);
        int near_a = za <= zb;
        memcpy(h, near_a ? sc->tmp2 : sc->tmp, stride * sizeof(double));
        memcpy(h + stride, near_a ? sc->tmp : sc->tmp2, stride * sizeof(double));
        sc->nodes[top] = near_a ? b : a;
        sc->nodes[top + 1] = near_a ? a : b;
        top++;
    }
}

/* ------------------------------------------------------------------------------------------- */
/* The scan lines                                                                               */

static int by_xlo(const void *a, const void *b)
{
    double x = ((const entry *)a)->xlo, y = ((const entry *)b)->xlo;
    return (x > y) - (x < y);
}

/* Quick test of piece i against the ray: the depth range (in front, nearer than best), then the
 * column band; its least depth. */
static int candidate(const vis *v, int i, const ray *r, double best, double *zmin_out)
{
    const double *eu = v->pc_eu + v->pc_off[i];
    int n = piece_n(v, i);
    double zmin = INFINITY, zmax = -INFINITY;
    for (int k = 0; k < n; k++) {
        double z = hdot(r->p3, eu + 4 * k);
        zmin = z < zmin ? z : zmin, zmax = z > zmax ? z : zmax;
    }
    if (zmax < v->near || zmin > best)
        return 0;
    int below = 0, above = 0;
    for (int k = 0; k < n; k++) {
        double d2 = hdot(r->p2, eu + 4 * k);
        below += d2 < -v->tau;
        above += d2 > v->tau;
    }
    if (below == n || above == n)
        return 0;
    *zmin_out = zmin;
    return 1;
}

/* Writes the empty samples idx .. idx + count - 1 (no surface: patch -1, depth +inf, NaN vectors),
 * channel by channel: a run of them is one contiguous fill per channel, which is what the empty
 * part of a frame costs (a thin CAD part leaves most of the image empty). */
static void write_empty(const vis *v, int64_t idx, int64_t count)
{
    cl_hits *o = v->out;
    for (int64_t k = idx; k < idx + count; k++)
        o->patch[k] = -1, o->depth[k] = INFINITY;
    double *vec[5] = {o->uv, o->position, o->normal, o->dpdu, o->dpdv};
    for (int c = 0; c < 5; c++) {
        int dim = c == 0 ? 2 : 3;
        if (vec[c])
            for (int64_t k = dim * idx; k < dim * (idx + count); k++)
                vec[c][k] = NAN;
    }
}

/* Writes sample (sx, sy)'s outputs from its hit (or the empty sample). */
static void write_sample(const vis *v, int64_t idx, const ray *r, const hit *h)
{
    cl_hits *o = v->out;
    if (h->patch < 0) {
        write_empty(v, idx, 1);
        return;
    }
    o->patch[idx] = h->patch;
    double N[3] = {h->N[0], h->N[1], h->N[2]};
    o->uv[2 * idx] = h->u, o->uv[2 * idx + 1] = h->v;
    o->depth[idx] = h->t;
    if (dot3(N, r->d) > 0.0)
        N[0] = -N[0], N[1] = -N[1], N[2] = -N[2];
    const double *P = h->P, *Pu = h->Pu, *Pv = h->Pv;
    for (int a = 0; a < 3; a++) {
        if (o->position)
            o->position[3 * idx + a] = P[a];
        if (o->normal)
            o->normal[3 * idx + a] = N[a];
        if (o->dpdu)
            o->dpdu[3 * idx + a] = Pu[a];
        if (o->dpdv)
            o->dpdv[3 * idx + a] = Pv[a];
    }
}

/* One sub-scanline: the entries (active pieces meeting the scan plane), then the samples. */
static int do_line(const vis *v, scratch *sc, int nact, int sy)
{
    double p1[4];
    scan_plane(v, sy, p1);
    int64_t need = 0;
    for (int a = 0; a < nact; a++)
        need += piece_n(v, sc->active[a]);
    if (need > sc->d1cap) {
        double *d = realloc(sc->d1, (size_t)need * sizeof(double));
        if (!d)
            return CL_ERR_NOMEM;
        sc->d1 = d, sc->d1cap = need;
    }
    int nent = 0;
    int64_t off = 0;
    for (int a = 0; a < nact; a++) {
        int i = sc->active[a], n = piece_n(v, i), below = 0, above = 0;
        const double *cp = v->pc_cp + v->pc_off[i];
        for (int k = 0; k < n; k++) {
            double d = hdot(p1, cp + 4 * k), lim = v->tau * cp[4 * k + 3];
            sc->d1[off + k] = d;
            below += d < -lim;
            above += d > lim;
        }
        if (below == n || above == n)
            continue; /* the scan plane misses the patch's hull */
        sc->ent[nent++] = (entry){i, off, v->xlo[i], v->xhi[i]};
        off += n;
    }
    sc->count.line_entries += nent, sc->count.samples += v->ws;
    qsort(sc->ent, nent, sizeof(entry), by_xlo);
    int next = 0, nopen = 0;
    /* the hits of the two previous samples: the next one on the same piece is expected where
     * they extrapolate (the root moves smoothly along the line), Newton's start */
    int32_t prev = -1, prev2 = -1;
    double prev_a = 0.5, prev_b = 0.5, prev2_a = 0.5, prev2_b = 0.5;
    int64_t base = (int64_t)sy * v->ws;
    for (int sx = 0; sx < v->ws; sx++) {
        while (next < nent && sc->ent[next].xlo <= sx)
            sc->open[nopen++] = next++;
        int m = 0;
        for (int k = 0; k < nopen; k++)
            if (sc->ent[sc->open[k]].xhi >= sx)
                sc->open[m++] = sc->open[k];
        nopen = m;
        ray r;
        hit best = {.patch = -1, .piece = -1, .t = INFINITY};
        if (nopen == 0) {
            /* no piece here up to the next entry's first column: empty samples, without rays */
            int end = next < nent && sc->ent[next].xlo < v->ws ? (int)ceil(sc->ent[next].xlo)
                                                                : v->ws;
            end = end > sx ? end : sx + 1;
            prev2 = prev = -1;
            write_empty(v, base + sx, end - sx);
            sx = end - 1;
            continue;
        }
        sample_ray(v, sx, sy, &r);
        /* the previous sample's piece first (coherence): its hit prunes the others by depth */
        int warm_k = -1;
        for (int k = 0; k < nopen && prev >= 0; k++)
            if (sc->ent[sc->open[k]].piece == prev)
                warm_k = k;
        if (warm_k >= 0) {
            double warm[2] = {prev_a, prev_b};
            if (prev2 == prev) {
                warm[0] = clamp01(2.0 * prev_a - prev2_a);
                warm[1] = clamp01(2.0 * prev_b - prev2_b);
            }
            const entry *e = sc->ent + sc->open[warm_k];
            clip_piece(v, sc, e->piece, sc->d1 + e->off, &r, warm, &best);
        }
        /* then the others by least depth */
        int nc = 0;
        for (int k = 0; k < nopen; k++) {
            const entry *e = sc->ent + sc->open[k];
            double z = -INFINITY;
            if (k == warm_k)
                continue;
            /* alone: nothing to order, the clipping itself rejects a miss */
            if (nopen > 1 && !candidate(v, e->piece, &r, best.t, &z))
                continue;
            int j = nc++;
            while (j > 0 && sc->cand_z[j - 1] > z) {
                sc->cand_z[j] = sc->cand_z[j - 1], sc->cand[j] = sc->cand[j - 1];
                j--;
            }
            sc->cand_z[j] = z, sc->cand[j] = sc->open[k];
        }
        for (int k = 0; k < nc; k++) {
            const entry *e = sc->ent + sc->cand[k];
            if (sc->cand_z[k] > best.t)
                break;
            clip_piece(v, sc, e->piece, sc->d1 + e->off, &r, NULL, &best);
        }
        prev2 = prev, prev2_a = prev_a, prev2_b = prev_b;
        prev = best.piece, prev_a = best.a, prev_b = best.b;
        write_sample(v, base + sx, &r, &best);
    }
    return CL_OK;
}

static void free_scratch(scratch *sc)
{
    free(sc->active), free(sc->open), free(sc->cand), free(sc->cand_z), free(sc->ent);
    free(sc->d1), free(sc->pool), free(sc->nodes), free(sc->tmp), free(sc->tmp2);
}

/* to += c, field by field (all int64), atomically: the workers share the output's counts. */
static void add_counts(cl_visibility_stats *to, const cl_visibility_stats *c)
{
    int64_t *t = (int64_t *)to;
    const int64_t *a = (const int64_t *)c;
    for (size_t k = 0; k < sizeof *c / sizeof(int64_t); k++)
        __atomic_add_fetch(t + k, a[k], __ATOMIC_RELAXED);
}

static void do_block(void *arg, int64_t b)
{
    vis *v = arg;
    int r0 = (int)(b * BLOCK_LINES), r1 = r0 + BLOCK_LINES < v->hs ? r0 + BLOCK_LINES : v->hs;
    if (__atomic_load_n(&v->failed, __ATOMIC_RELAXED) || (v->progress && v->progress->cancel))
        return;
    size_t na = v->npieces ? (size_t)v->npieces : 1, h4 = 4 * (size_t)v->maxn;
    scratch sc = {0};
    sc.active = malloc(na * sizeof(int32_t));
    sc.open = malloc(na * sizeof(int32_t));
    sc.cand = malloc(na * sizeof(int32_t));
    sc.cand_z = malloc(na * sizeof(double));
    sc.ent = malloc(na * sizeof(entry));
    sc.pool = malloc(STACK_CAP * h4 * sizeof(double));
    sc.nodes = malloc(STACK_CAP * sizeof(node));
    sc.tmp = malloc(h4 * sizeof(double));
    sc.tmp2 = malloc(h4 * sizeof(double));
    int rc = sc.active && sc.open && sc.cand && sc.cand_z && sc.ent && sc.pool && sc.nodes &&
                     sc.tmp && sc.tmp2
                 ? CL_OK
                 : CL_ERR_NOMEM;
    /* the active patches of line r0 from the buckets, then updated incrementally line by line */
    int nact = 0;
    if (rc == CL_OK)
        for (int k = 0; k < v->bucket[r0 + 1]; k++)
            if (v->yhi[v->order[k]] >= r0)
                sc.active[nact++] = v->order[k];
    for (int sy = r0; sy < r1 && rc == CL_OK; sy++) {
        if (v->progress && v->progress->cancel)
            break;
        if (sy > r0) {
            int m = 0;
            for (int a = 0; a < nact; a++)
                if (v->yhi[sc.active[a]] >= sy)
                    sc.active[m++] = sc.active[a];
            nact = m;
            for (int k = v->bucket[sy]; k < v->bucket[sy + 1]; k++)
                sc.active[nact++] = v->order[k];
        }
        rc = do_line(v, &sc, nact, sy);
        if (v->progress)
            __atomic_add_fetch(&v->progress->done, 1, __ATOMIC_RELAXED);
    }
    if (rc != CL_OK)
        __atomic_store_n(&v->failed, 1, __ATOMIC_RELAXED);
    if (v->out->stats)
        add_counts(v->out->stats, &sc.count);
    free_scratch(&sc);
}

/* ------------------------------------------------------------------------------------------- */
/* Set-up: projected bounds of the patches and the buckets                                      */

/* Sample-space bounds b = (x0, x1, y0, y1) of the n control points h, from their projections (the
 * convex hull projects inside theirs when all lie in front of the eye). Returns 0 if they lie
 * wholly behind the eye (no ray meets them), 2 if they straddle the eye plane (perspective: any
 * sample), 1 otherwise. */
static int project_bounds(const vis *v, const double *h, int n, double b[4])
{
    const cl_camera *c = v->cam;
    double zmin = INFINITY, zmax = -INFINITY;
    b[0] = b[2] = INFINITY, b[1] = b[3] = -INFINITY;
    for (int k = 0; k < n; k++) {
        const double *x = h + 4 * k;
        double iw = 1.0 / x[3];
        double q[3] = {x[0] * iw - c->eye[0], x[1] * iw - c->eye[1], x[2] * iw - c->eye[2]};
        double zc = dot3(q, c->forward), xc = dot3(q, c->right), yc = dot3(q, c->up);
        zmin = fmin(zmin, zc), zmax = fmax(zmax, zc);
        if (!c->ortho)
            xc /= zc, yc /= zc;
        double sx = (0.5 * c->width + xc / v->k) * v->aa - 0.5;
        double sy = (0.5 * c->height - yc / v->k) * v->aa - 0.5;
        b[0] = fmin(b[0], sx), b[1] = fmax(b[1], sx), b[2] = fmin(b[2], sy), b[3] = fmax(b[3], sy);
    }
    if (!(zmax > 0.0))
        return 0;
    if (!c->ortho && zmin <= NEAR_REL * v->s->size) {
        b[0] = b[2] = -INFINITY, b[1] = b[3] = INFINITY;
        return 2;
    }
    return 1;
}

/* Appends a piece of patch p: range box, control points h, bounds b (one sample of margin against
 * rounding: the clipping decides exactly), and the ne trim edges meeting its box (ne < 0: its
 * hits need no trim test). Returns CL_ERR_NOMEM if the arrays cannot grow. */
static int add_piece(vis *v, int p, const double box[4], const double *h, int n, const double b[4],
                     const int32_t *edge, int ne)
{
    double x0 = b[0] - 1.0, x1 = b[1] + 1.0, y0 = b[2] - 1.0, y1 = b[3] + 1.0;
    if (!(y1 >= 0.0) || !(y0 <= v->hs - 1) || !(x1 >= 0.0) || !(x0 <= v->ws - 1))
        return CL_OK; /* outside the image */
    if (v->npieces == v->cap) {
        if (v->cap > INT32_MAX / 4)
            return CL_ERR_NOMEM;
        int cap = v->cap ? 2 * v->cap : 1024;
        int32_t *a = realloc(v->pc_patch, cap * sizeof(int32_t));
        if (a)
            v->pc_patch = a;
        double *bx = realloc(v->pc_box, 4 * (size_t)cap * sizeof(double));
        if (bx)
            v->pc_box = bx;
        int64_t *o = realloc(v->pc_off, cap * sizeof(int64_t));
        if (o)
            v->pc_off = o;
        piece_trim *t = realloc(v->pc_trim, cap * sizeof(piece_trim));
        if (t)
            v->pc_trim = t;
        int32_t *y0a = realloc(v->ylo, cap * sizeof(int32_t));
        if (y0a)
            v->ylo = y0a;
        int32_t *y1a = realloc(v->yhi, cap * sizeof(int32_t));
        if (y1a)
            v->yhi = y1a;
        double *x0a = realloc(v->xlo, cap * sizeof(double));
        if (x0a)
            v->xlo = x0a;
        double *x1a = realloc(v->xhi, cap * sizeof(double));
        if (x1a)
            v->xhi = x1a;
        if (!a || !bx || !o || !t || !y0a || !y1a || !x0a || !x1a)
            return CL_ERR_NOMEM;
        v->cap = cap;
    }
    if (ne > 0 && v->ntr + ne > v->trcap) {
        int64_t cap = v->trcap ? 2 * v->trcap : 1024;
        while (cap < v->ntr + ne)
            cap *= 2;
        int32_t *e = realloc(v->tr_edge, 2 * (size_t)cap * sizeof(int32_t));
        if (!e)
            return CL_ERR_NOMEM;
        v->tr_edge = e, v->trcap = cap;
    }
    if (v->ncp + 4 * n > v->cpcap) {
        int64_t cap = v->cpcap ? 2 * v->cpcap : 4096;
        while (cap < v->ncp + 4 * n)
            cap *= 2;
        double *c = realloc(v->pc_cp, (size_t)cap * sizeof(double));
        if (c)
            v->pc_cp = c;
        double *e = realloc(v->pc_eu, (size_t)cap * sizeof(double));
        if (e)
            v->pc_eu = e;
        if (!c || !e)
            return CL_ERR_NOMEM;
        v->cpcap = cap;
    }
    int i = v->npieces++;
    v->pc_patch[i] = p;
    memcpy(v->pc_box + 4 * i, box, 4 * sizeof(double));
    v->pc_off[i] = v->ncp;
    piece_trim *tr = v->pc_trim + i;
    tr->n = ne < 0 ? -1 : ne, tr->inside = 1, tr->off = v->ntr;
    if (ne >= 0) {
        /* the status of a point of the box off its edges by the whole loops: the start of each
         * hit's test */
        double l[2];
        cl_trim_reference(v->s, p, box, edge, ne, l, tr->ref);
        tr->inside = cl_scene_in_trim(v->s, p, l[0], l[1]);
        memcpy(v->tr_edge + 2 * v->ntr, edge, 2 * (size_t)ne * sizeof(int32_t));
        v->ntr += ne;
        v->count.pieces_on_trim++;
    }
    v->count.pieces++;
    memcpy(v->pc_cp + v->ncp, h, 4 * (size_t)n * sizeof(double));
    for (int k = 0; k < n; k++) {
        double *e = v->pc_eu + v->ncp + 4 * k, iw = 1.0 / h[4 * k + 3];
        e[0] = h[4 * k] * iw, e[1] = h[4 * k + 1] * iw, e[2] = h[4 * k + 2] * iw, e[3] = 1.0;
    }
    v->ncp += 4 * n;
    v->ylo[i] = y0 <= 0.0 ? 0 : (int32_t)floor(y0);
    v->yhi[i] = y1 >= v->hs - 1 ? v->hs - 1 : (int32_t)ceil(y1);
    v->xlo[i] = x0, v->xhi[i] = x1;
    return CL_OK;
}

/* Cuts patch p into pieces: halves (along the parameter whose edges look longer on the image)
 * until a piece is at most PIECE_SAMPLES across. Both parameters are halved, a linear one too: a
 * cylinder or a ruled fillet is linear along its rulings, and a piece halved only across them stays
 * as long as the patch (a sliver whose bounds cover many lines and columns: thousands of such
 * slivers on a CAD part, each a candidate at many samples). Only an untrimmed bilinear patch is
 * kept whole: its control points are its corners, so its bounds are already its image's, and
 * Newton's method meets its one root in a step or two at any size; halving it would only add
 * entries (a floor). Pieces off the image, or behind the eye, are dropped; one crossing the eye
 * plane is kept whole.
 * On a trimmed face, each part is also sorted against the trim loops: the edges meeting its
 * parameter box are found among its parent's (cl_trim_edges_in_box); with none, the part lies
 * wholly on its face (its hits need no test) or wholly off it (dropped, with all it would have
 * been cut into: a hole, or the part of a patch's rectangle outside a fillet's narrow strip).
 * `work` holds (PIECE_LEVELS + 2) * 4 * maxn doubles, `ework` (PIECE_LEVELS + 2) * 2 * the face's
 * edge count ints: the edge lists of the parts on the path from the patch to the current part. */
static int cut_patch(vis *v, int p, double *work, int32_t *ework)
{
    int du = v->s->degree[2 * p], dv = v->s->degree[2 * p + 1], n = (du + 1) * (dv + 1);
    size_t stride = 4 * (size_t)n;
    int trimmed = v->s->face[p] >= 0;
    struct {
        double box[4];
        int level;
        int64_t eoff; /* its edge list: ework + eoff, en edges (-1: no test, -2: all the face's) */
        int en;
    } st[PIECE_LEVELS + 2];
    memcpy(work, cl_patch_cp(v->s, p), stride * sizeof(double));
    st[0].box[0] = st[0].box[2] = 0.0, st[0].box[1] = st[0].box[3] = 1.0, st[0].level = 0;
    st[0].eoff = 0, st[0].en = trimmed ? -2 : -1;
    int top = 0;
    while (top >= 0) {
        double *h = work + top * stride, b[4];
        int kind = project_bounds(v, h, n, b), rc = CL_OK;
        if (kind == 0) {
            top--;
            continue;
        }
        if (st[top].en != -1) {
            /* its edges among its parent's, written after the parent's list */
            int64_t base = st[top].en >= 0 ? st[top].eoff + 2 * (int64_t)st[top].en : 0;
            int m = cl_trim_edges_in_box(v->s, p, st[top].box,
                                         st[top].en >= 0 ? ework + st[top].eoff : NULL,
                                         st[top].en, ework + base);
            st[top].eoff = base, st[top].en = m;
            if (m == 0) {
                const double *bx = st[top].box;
                if (!cl_scene_in_trim(v->s, p, 0.5 * (bx[0] + bx[1]), 0.5 * (bx[2] + bx[3]))) {
                    v->count.pieces_off_face++;
                    top--;
                    continue;
                }
                st[top].en = -1;
            }
        }
        if (kind == 2 || st[top].level >= PIECE_LEVELS || (du == 1 && dv == 1 && !trimmed) ||
            (b[1] - b[0] <= PIECE_SAMPLES && b[3] - b[2] <= PIECE_SAMPLES) ||
            b[1] < 0.0 || b[0] > v->ws - 1 || b[3] < 0.0 || b[2] > v->hs - 1) {
            rc = add_piece(v, p, st[top].box, h, n, b, ework + st[top].eoff, st[top].en);
            if (rc != CL_OK)
                return rc;
            top--;
            continue;
        }
        /* the image length of the u edges (P00 -> P10, P01 -> P11) against the v edges */
        double s[4][2];
        const int corner[4] = {0, du * (dv + 1), dv, du * (dv + 1) + dv};
        for (int k = 0; k < 4; k++) {
            double cb[4];
            project_bounds(v, h + 4 * corner[k], 1, cb);
            s[k][0] = cb[0], s[k][1] = cb[2];
        }
        double lu = hypot(s[1][0] - s[0][0], s[1][1] - s[0][1]) +
                    hypot(s[3][0] - s[2][0], s[3][1] - s[2][1]);
        double lv = hypot(s[2][0] - s[0][0], s[2][1] - s[0][1]) +
                    hypot(s[3][0] - s[1][0], s[3][1] - s[1][1]);
        int along = lu >= lv ? 0 : 1;
        double *h2 = h + stride, box[4];
        memcpy(box, st[top].box, sizeof box);
        int level = st[top].level + 1;
        /* h keeps the first half, h2 the second (split in place through the second's slot) */
        if (along == 0) {
            cl_bez_split_u(h, du, dv, 0.5, h2 + stride, h2);
            memcpy(h, h2 + stride, stride * sizeof(double));
            double m = 0.5 * (box[0] + box[1]);
            st[top].box[1] = m, st[top + 1].box[0] = m;
            st[top + 1].box[1] = box[1], st[top + 1].box[2] = box[2], st[top + 1].box[3] = box[3];
        } else {
            cl_bez_split_v(h, du, dv, 0.5, h2 + stride, h2);
            memcpy(h, h2 + stride, stride * sizeof(double));
            double m = 0.5 * (box[2] + box[3]);
            st[top].box[3] = m, st[top + 1].box[2] = m;
            st[top + 1].box[0] = box[0], st[top + 1].box[1] = box[1], st[top + 1].box[3] = box[3];
        }
        st[top].level = st[top + 1].level = level;
        st[top + 1].eoff = st[top].eoff, st[top + 1].en = st[top].en; /* both halves: its list */
        top++;
    }
    return CL_OK;
}

static int bad_vec(const double *a)
{
    return !isfinite(a[0]) || !isfinite(a[1]) || !isfinite(a[2]);
}

static int check_camera(const cl_camera *c, int aa, char *err, int errlen)
{
    if (bad_vec(c->eye) || bad_vec(c->forward) || bad_vec(c->right) || bad_vec(c->up))
        return cl_fail(err, errlen, CL_ERR_ARG, "camera: a non-finite eye or axis");
    const double *ax[3] = {c->forward, c->right, c->up};
    const char *name[3] = {"forward", "right", "up"};
    for (int a = 0; a < 3; a++) {
        double l = sqrt(dot3(ax[a], ax[a]));
        if (!(fabs(l - 1.0) <= 1e-6))
            return cl_fail(err, errlen, CL_ERR_ARG, "camera: %s has length %g (must be unit)",
                           name[a], l);
        for (int b = 0; b < a; b++)
            if (!(fabs(dot3(ax[a], ax[b])) <= 1e-6))
                return cl_fail(err, errlen, CL_ERR_ARG, "camera: %s is not perpendicular to %s",
                               name[a], name[b]);
    }
    if (c->ortho ? !(c->ortho_half_height > 0.0 && isfinite(c->ortho_half_height))
                 : !(c->tan_half_fov_y > 0.0 && c->tan_half_fov_y < 1e6))
        return cl_fail(err, errlen, CL_ERR_ARG, "camera: %s %g out of range",
                       c->ortho ? "ortho_half_height" : "tan_half_fov_y",
                       c->ortho ? c->ortho_half_height : c->tan_half_fov_y);
    if (c->width < 1 || c->height < 1)
        return cl_fail(err, errlen, CL_ERR_ARG, "camera: image size %dx%d", c->width, c->height);
    if (aa < 1)
        return cl_fail(err, errlen, CL_ERR_ARG, "visibility: aa %d < 1", aa);
    if ((int64_t)c->width * aa > CL_MAX_SAMPLES_SIDE ||
        (int64_t)c->height * aa > CL_MAX_SAMPLES_SIDE)
        return cl_fail(err, errlen, CL_ERR_LIMIT,
                       "visibility: %dx%d pixels at aa %d exceed %d samples a side", c->width,
                       c->height, aa, CL_MAX_SAMPLES_SIDE);
    return CL_OK;
}

int cl_visibility(const cl_scene *scene, const cl_camera *cam, const cl_visibility_settings *set,
                  cl_hits *out, cl_progress *progress, char *err, int errlen)
{
    if (!scene || !cam || !set || !out)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_visibility: NULL argument");
    if (!out->patch || !out->uv || !out->depth)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_visibility: patch, uv and depth are required");
    int rc = check_camera(cam, set->aa, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (set->threads < 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "visibility: threads %d < 0", set->threads);
    double eps = set->eps_param == 0.0 ? 1e-10 : set->eps_param;
    if (!(eps > 0.0 && eps <= 1e-2))
        return cl_fail(err, errlen, CL_ERR_ARG, "visibility: eps_param %g outside (0, 0.01]",
                       set->eps_param);
    vis v = {0};
    v.s = scene, v.cam = cam, v.out = out, v.progress = progress, v.aa = set->aa;
    v.ws = cam->width * set->aa, v.hs = cam->height * set->aa;
    v.k = (cam->ortho ? cam->ortho_half_height : cam->tan_half_fov_y) / (0.5 * cam->height);
    v.eps = eps, v.tau = TAU_REL * scene->size, v.conv = CONV_REL * scene->size;
    v.near = NEAR_REL * scene->size;
    int np = scene->npatches;
    v.maxn = 1;
    for (int p = 0; p < np; p++) {
        int n = (scene->degree[2 * p] + 1) * (scene->degree[2 * p + 1] + 1);
        if (n > v.maxn)
            v.maxn = n;
    }
    double *work = malloc((PIECE_LEVELS + 3) * 4 * (size_t)v.maxn * sizeof(double));
    v.colplane = malloc(4 * (size_t)v.ws * sizeof(double));
    v.psize = malloc((np > 0 ? (size_t)np : 1) * sizeof(double));
    for (int p = 0; p < np && v.psize; p++) {
        const double *lo = scene->lo + 3 * p, *hi = scene->hi + 3 * p;
        double d[3] = {hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]};
        v.psize[p] = sqrt(dot3(d, d));
    }
    if (v.colplane)
        for (int sx = 0; sx < v.ws; sx++)
            column_plane(&v, sx, v.colplane + 4 * sx);
    v.bucket = calloc((size_t)v.hs + 2, sizeof(int32_t));
    if (progress) {
        progress->done = 0;
        progress->total = v.hs;
    }
    rc = work && v.bucket && v.colplane && v.psize ? CL_OK : CL_ERR_NOMEM;
    int maxe = 1;
    for (int p = 0; p < np; p++)
        maxe = cl_trim_face_edges(scene, p) > maxe ? cl_trim_face_edges(scene, p) : maxe;
    int32_t *ework = malloc((PIECE_LEVELS + 2) * 2 * (size_t)maxe * sizeof(int32_t));
    if (!ework)
        rc = CL_ERR_NOMEM;
    for (int p = 0; p < np && rc == CL_OK; p++)
        rc = cut_patch(&v, p, work, ework);
    free(work), free(ework);
    if (out->stats) {
        memset(out->stats, 0, sizeof *out->stats);
        out->stats->pieces = v.count.pieces, out->stats->pieces_off_face = v.count.pieces_off_face;
        out->stats->pieces_on_trim = v.count.pieces_on_trim;
    }
    if (rc == CL_OK) {
        /* buckets of pieces by first line (a counting sort) */
        for (int i = 0; i < v.npieces; i++)
            v.bucket[v.ylo[i] + 1]++;
        for (int r = 0; r <= v.hs; r++)
            v.bucket[r + 1] += v.bucket[r];
        v.order = malloc((v.npieces ? (size_t)v.npieces : 1) * sizeof(int32_t));
        int32_t *fill = malloc(((size_t)v.hs + 1) * sizeof(int32_t));
        if (!fill || !v.order)
            rc = CL_ERR_NOMEM;
        else {
            memcpy(fill, v.bucket, ((size_t)v.hs + 1) * sizeof(int32_t));
            for (int i = 0; i < v.npieces; i++)
                v.order[fill[v.ylo[i]]++] = i;
        }
        free(fill);
    }
    if (rc == CL_OK) {
        int64_t nblocks = (v.hs + BLOCK_LINES - 1) / BLOCK_LINES;
        rc = cl_parallel_for(nblocks, set->threads, do_block, &v, NULL);
        if (rc == CL_OK && v.failed)
            rc = CL_ERR_NOMEM;
        if (rc == CL_OK && progress && progress->cancel)
            rc = CL_ERR_CANCELLED;
    }
    free(v.ylo), free(v.yhi), free(v.xlo), free(v.xhi), free(v.order), free(v.bucket);
    free(v.pc_patch), free(v.pc_box), free(v.pc_cp), free(v.pc_eu), free(v.pc_off);
    free(v.pc_trim), free(v.tr_edge);
    free(v.colplane), free(v.psize);
    if (rc == CL_ERR_NOMEM)
        return cl_fail(err, errlen, rc, "visibility: out of memory");
    if (rc == CL_ERR_CANCELLED)
        return cl_fail(err, errlen, rc, "visibility: cancelled");
    return rc;
}
