/*
 * The shadow stage's leaf-level fast paths against their plain forms, bit for bit: cut_projection
 * against every pair compared in order (the crosswise running comparison without the filter),
 * sort_seen's merge of runs against an insertion sort, cut_hull's pairs four at a time (AVX2)
 * against cut_pairs, cl_occ_flat_within's early stop against the whole flatness,
 * edge_crossing's constant-degree copies and cl_bez_sub_patch's (with AVX2 where the processor
 * has it, and without) against the general code (the degree hidden from the compiler) and against
 * de Casteljau one curve at a time,
 * box_projection's shared terms against pl_at at each corner, wedge_ranges' whole range for a plane
 * every control point is inside against cl_bez_reach's hull. Built with the library's sources
 * and run by test_leaf_identity.py; prints the number of cases and of mismatches.
 */
#include "../../core/clib/bezier.c"
#include "../../core/clib/shadow.c"

#include <stdio.h>
#include <stdlib.h>

static unsigned long long rng = 88172645463325252ULL;

static double uniform(void) /* in [0, 1) */
{
    rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
    return (double)(rng >> 11) * 0x1.0p-53;
}

/* The reference: every vertex of the cut compared in the pairs' order, on-plane points first. */
static void all_pairs(const line_ctx *c, const double *fv, int ncp, cut_bounds *cb)
{
    double nlo = 1.0, dlo = 0.0, nhi = -1.0, dhi = 0.0;
    int pick[2][2] = {{0, 0}, {0, 0}};
    double t[2] = {0.0, 0.0};
    for (int k = 0; k < ncp; k++) {
        const double *f = fv + NF * k;
        if (f[F_D] < 0.0 || f[F_D] > 0.0)
            continue; /* on the plane: neither (a distance not a number too) */
        if (f[F_X] * dlo < nlo * f[F_Z])
            nlo = f[F_X], dlo = f[F_Z], pick[0][0] = pick[0][1] = k, t[0] = 0.0;
        if (f[F_X] * dhi > nhi * f[F_Z])
            nhi = f[F_X], dhi = f[F_Z], pick[1][0] = pick[1][1] = k, t[1] = 0.0;
    }
    for (int a = 0; a < ncp; a++)
        for (int b = 0; b < ncp; b++) {
            const double *fa = fv + NF * a, *fb = fv + NF * b;
            if (!(fa[F_D] < 0.0 && fb[F_D] > 0.0))
                continue;
            double ta = fb[F_D], tb = -fa[F_D];
            double X = fa[F_X] * ta + fb[F_X] * tb, Z = fa[F_Z] * ta + fb[F_Z] * tb;
            if (X * dlo < nlo * Z)
                nlo = X, dlo = Z, pick[0][0] = a, pick[0][1] = b, t[0] = -1.0;
            if (X * dhi > nhi * Z)
                nhi = X, dhi = Z, pick[1][0] = a, pick[1][1] = b, t[1] = -1.0;
        }
    for (int s = 0; s < 2; s++) {
        const double *fa = fv + NF * pick[s][0], *fb = fv + NF * pick[s][1];
        if (t[s] < 0.0)
            t[s] = -fa[F_D] / (fb[F_D] - fa[F_D]);
        cb->a[s] = pick[s][0], cb->b[s] = pick[s][1], cb->t[s] = t[s];
    }
    cb->xlo = c->z0 * nlo / dlo, cb->xhi = c->z0 * nhi / dhi;
}

static int same_bounds(const cut_bounds *x, const cut_bounds *y)
{
    return !memcmp(&x->xlo, &y->xlo, sizeof x->xlo) && !memcmp(&x->xhi, &y->xhi, sizeof x->xhi) &&
           !memcmp(x->a, y->a, sizeof x->a) && !memcmp(x->b, y->b, sizeof x->b) &&
           !memcmp(x->t, y->t, sizeof x->t);
}

/* Control-point values of one kind of hull: 0 random, 1 with repeated points and ratios (ties), 2
 * near-ties (ratios within a few units of rounding), 3 points on the plane, 4 distances spread
 * over 1e-300..1e300, 5 one value not finite. */
static void random_hull(int kind, int ncp, double *fv, double *zmin)
{
    *zmin = INFINITY;
    for (int k = 0; k < ncp; k++) {
        double *f = fv + NF * k;
        f[F_D] = 2.0 * uniform() - 1.0, f[F_X] = 4.0 * uniform() - 2.0, f[F_Z] = 0.1 + uniform();
        if (kind == 1 && k > 1 && uniform() < 0.5)
            memcpy(f, fv + NF * (int)(uniform() * k), NF * sizeof(double));
        if (kind == 1 && uniform() < 0.3)
            f[F_X] = 0.5 * f[F_Z]; /* the same ratio as others */
        if (kind == 2)
            f[F_X] = f[F_Z] * (0.25 + 1e-16 * (double)(int)(8.0 * uniform()));
        if (kind == 3 && uniform() < 0.3)
            f[F_D] = 0.0;
        if (kind == 4)
            f[F_D] = (uniform() < 0.5 ? -1.0 : 1.0) * pow(10.0, 600.0 * uniform() - 300.0);
        *zmin = mind(*zmin, f[F_Z]);
    }
    if (kind == 5)
        fv[NF * (int)(uniform() * ncp) + (uniform() < 0.5 ? F_X : F_D)] =
            uniform() < 0.5 ? NAN : INFINITY;
}

static int check_cut_projection(int *cases)
{
    static const int deg[][2] = {{1, 1}, {2, 2}, {3, 3}, {6, 8}, {2, 1}, {6, 10}};
    int bad = 0;
    line_ctx c;
    memset(&c, 0, sizeof c);
    c.z0 = 1.7;
    double fv[NF * MAX_CP];
    for (int it = 0; it < 20000; it++) {
        int du = deg[it % 6][0], dv = deg[it % 6][1], ncp = (du + 1) * (dv + 1);
        double zmin;
        random_hull(it / 6 % 6, ncp, fv, &zmin);
        cut_bounds got = {0}, want = {0};
        got.zmin = want.zmin = zmin;
        cut_projection(&c, fv, du, dv, &got);
        all_pairs(&c, fv, ncp, &want);
        bad += !same_bounds(&got, &want);
        ++*cases;
    }
    return bad;
}

/* sort_seen's reference: the insertion sort of the same sequence (reversed where its last x is
 * below its first), stable. */
static void sort_seen_plain(seen *pt, int n)
{
    if (n > 1 && pt[n - 1].x < pt[0].x)
        for (int i = 0, j = n - 1; i < j; i++, j--) {
            seen t = pt[i];
            pt[i] = pt[j], pt[j] = t;
        }
    for (int i = 1; i < n; i++) {
        seen t = pt[i];
        int j = i;
        for (; j > 0 && seen_before(&t, pt + j - 1); j--)
            pt[j] = pt[j - 1];
        pt[j] = t;
    }
}

/* Nets of control points seen from P: x rising along one direction of the net (runs), falling,
 * at random, with repeated x (ties broken by y) and repeated points (ties of both: the order of k
 * tells them apart). */
static int check_sort_seen(int *cases)
{
    static const int deg[][2] = {{6, 8}, {6, 10}, {6, 3}, {3, 3}, {32, 32}, {1, 1}};
    int bad = 0;
    seen a[MAX_CP], b[MAX_CP];
    for (int it = 0; it < 20000; it++) {
        int du = deg[it % 6][0], dv = deg[it % 6][1], n = (du + 1) * (dv + 1), kind = it / 6 % 5;
        double su = 2.0 * uniform() - 1.0, sv = 2.0 * uniform() - 1.0;
        for (int k = 0; k < n; k++) {
            int i = k / (dv + 1), j = k % (dv + 1);
            double x = kind == 0 ? uniform() : su * i + sv * j + 0.01 * uniform();
            if (kind == 2)
                x = (double)(int)(4.0 * x); /* repeated x */
            a[k] = (seen){x, kind == 3 ? (double)(int)(3.0 * uniform()) : uniform(), k};
            if (kind == 4 && k > 0 && uniform() < 0.4) {
                a[k] = a[(int)(uniform() * k)]; /* a repeated point */
                a[k].k = k;
            }
        }
        memcpy(b, a, (size_t)n * sizeof *a);
        sort_seen(a, n);
        sort_seen_plain(b, n);
        for (int k = 0; k < n; k++)
            bad += a[k].k != b[k].k || memcmp(&a[k].x, &b[k].x, sizeof a[k].x) ||
                   memcmp(&a[k].y, &b[k].y, sizeof a[k].y);
        ++*cases;
    }
    return bad;
}

/* The same number: equal (which of -0 and +0 the extremes keep may differ, cut_pairs_avx2), or
 * the same bits (a NaN, from values not finite, which only the plain form is given). */
static int same_number(double a, double b)
{
    return a == b || !memcmp(&a, &b, sizeof a);
}

/* Bounds of the cut alike: the same numbers, the projection's range and where it is reached bit
 * for bit. */
static int same_cut(const cut_bounds *x, const cut_bounds *y)
{
    return same_number(x->m0, y->m0) && same_number(x->m1, y->m1) &&
           same_number(x->zmin, y->zmin) && same_number(x->zmax, y->zmax) &&
           same_number(x->hmin, y->hmin) && same_number(x->hmax, y->hmax) && same_bounds(x, y);
}

/* Hulls for cut_hull's pairs: 0 random, 1 repeated points and values (ties), 2 projections within
 * a few units of rounding of each other (near-ties), 3 points on the plane and zeros of either
 * sign, 4 distances over 1e-300..1e300 (outside cut_pairs_avx2's range), 5 one value not finite,
 * 6 no point on one side. */
static void random_cut(int kind, int ncp, double *fv)
{
    for (int k = 0; k < ncp; k++) {
        double *f = fv + NF * k;
        f[F_D] = 2.0 * uniform() - 1.0, f[F_X] = 4.0 * uniform() - 2.0;
        f[F_Z] = 2.0 * uniform() - 0.5, f[F_H] = 2.0 * uniform() - 1.0;
        f[F_W0] = 2.0 * uniform() - 1.0, f[F_W1] = 2.0 * uniform() - 1.0;
        if (kind == 1 && k > 1 && uniform() < 0.5)
            memcpy(f, fv + NF * (int)(uniform() * k), NF * sizeof(double));
        if (kind == 1 && uniform() < 0.3)
            f[F_X] = 0.5 * f[F_Z], f[F_H] = 0.25;
        if (kind == 2)
            f[F_X] = f[F_Z] * (0.25 + 1e-16 * (double)(int)(8.0 * uniform()));
        if (kind == 3) {
            double r = uniform();
            if (r < 0.2)
                f[F_D] = 0.0;
            else if (r < 0.4)
                f[F_Z] = f[F_H] = f[F_X] = uniform() < 0.5 ? 0.0 : -0.0;
            else if (r < 0.6)
                f[F_W0] = f[F_W1] = uniform() < 0.5 ? 0.0 : -0.0;
        }
        if (kind == 4)
            f[F_D] = (uniform() < 0.5 ? -1.0 : 1.0) * pow(10.0, 600.0 * uniform() - 300.0);
        if (kind == 6)
            f[F_D] = fabs(f[F_D]);
    }
    if (kind == 5)
        fv[NF * (int)(uniform() * ncp) + (int)(uniform() * NF)] = uniform() < 0.5 ? NAN : INFINITY;
}

static int check_cut_pairs(int *cases)
{
    static const int deg[][2] = {{1, 1}, {3, 3}, {6, 8}, {6, 10}, {6, 3}, {2, 1}};
    int bad = 0;
    line_ctx c;
    memset(&c, 0, sizeof c);
    c.z0 = 1.7, c.front_eps = 1e-9;
    double fv[NF * MAX_CP];
    for (int it = 0; it < 21000; it++) {
        int du = deg[it % 6][0], dv = deg[it % 6][1], ncp = (du + 1) * (dv + 1);
        random_cut(it / 6 % 7, ncp, fv);
        /* the whole hull's bounds on entry: Z reaching 0, so cut_hull takes every pair */
        cut_bounds got = {INFINITY, INFINITY, -1.0, 1.0, -1.0, 1.0, 0.0, 0.0, {0, 0}, {0, 0},
                          {0.0, 0.0}};
        cut_hull(&c, fv, du, dv, &got);
        /* the reference: cut_pairs from cut_hull's own start */
        cut_bounds want = {-INFINITY, -INFINITY, INFINITY, -INFINITY, INFINITY, -INFINITY,
                           INFINITY, -INFINITY, {0, 0}, {0, 0}, {0.0, 0.0}};
        int nk[MAX_CP], pk[MAX_CP], nn = 0, np = 0;
        for (int k = 0; k < ncp; k++) {
            const double *f = fv + NF * k;
            if (f[F_D] < 0.0)
                nk[nn++] = k;
            else if (f[F_D] > 0.0)
                pk[np++] = k;
            else {
                want.m0 = maxd(want.m0, f[F_W0]), want.m1 = maxd(want.m1, f[F_W1]);
                want.zmin = mind(want.zmin, f[F_Z]), want.zmax = maxd(want.zmax, f[F_Z]);
                want.hmin = mind(want.hmin, f[F_H]), want.hmax = maxd(want.hmax, f[F_H]);
                if (f[F_Z] > 0.0) {
                    double xp = c.z0 * f[F_X] / f[F_Z];
                    if (xp < want.xlo)
                        want.xlo = xp, want.a[0] = want.b[0] = k, want.t[0] = 0.0;
                    if (xp > want.xhi)
                        want.xhi = xp, want.a[1] = want.b[1] = k, want.t[1] = 0.0;
                }
            }
        }
        cut_pairs(&c, fv, nk, nn, pk, np, &want);
        bad += !same_cut(&got, &want);
        ++*cases;
    }
    return bad;
}

static void patch(int du, int dv, double *cp)
{
    for (int k = 0; k < (du + 1) * (dv + 1); k++) {
        double w = 0.5 + uniform();
        for (int m = 0; m < 3; m++)
            cp[4 * k + m] = w * (2.0 * uniform() - 1.0);
        cp[4 * k + 3] = w;
    }
}

/* The degrees through a volatile: the compiler cannot make them constants. */
static volatile int hidden[2];

static int check_edge_crossing(int *cases)
{
    int bad = 0;
    double cp[4 * MAX_CP], d[MAX_CP];
    for (int it = 0; it < 20000; it++) {
        static const int degs[6] = {1, 2, 3, 6, 8, 10};
        int du = degs[it % 6], dv = degs[it / 6 % 6], e = it / 36 % 4, n = e & 1 ? dv : du;
        patch(du, dv, cp);
        double pl[4] = {2.0 * uniform() - 1.0, 2.0 * uniform() - 1.0, 2.0 * uniform() - 1.0,
                        0.2 * uniform() - 0.1};
        cl_bez_plane_values(cp, du, dv, pl, d);
        int idx0 = e == 0 ? 0 : e == 1 ? du * (dv + 1) : e == 2 ? du * (dv + 1) + dv : dv;
        int step = e == 0 ? dv + 1 : e == 1 ? 1 : e == 2 ? -(dv + 1) : -1;
        if ((d[idx0] < 0.0) == (d[idx0 + n * step] < 0.0))
            continue; /* not crossed: edge_crossing is only asked for crossed edges */
        hidden[0] = n;
        double q0[3], q1[3];
        double t0 = edge_crossing(cp, d, du, dv, e, q0);
        double t1 = edge_crossing_n(cp, d, du, dv, e, q1, hidden[0]);
        bad += memcmp(&t0, &t1, sizeof t0) || memcmp(q0, q1, sizeof q0);
        ++*cases;
    }
    return bad;
}

/* sub_patch_n's reference: one curve at a time (each row along v on its own), each step as
 * curve_range takes it. */
static void sub_patch_plain(double *out, int du, int dv, double u0, double u1, double v0,
                            double v1)
{
    if (u0 > 0.0 || u1 < 1.0)
        curve_range(out, du, 4L * (dv + 1), 4 * (dv + 1), 1, 0, u0, u1);
    if (v0 > 0.0 || v1 < 1.0)
        for (int i = 0; i <= du; i++)
            curve_range(out + 4L * i * (dv + 1), dv, 4, 4, 1, 0, v0, v1);
}

static int check_sub_patch(int *cases)
{
    static const int deg[][2] = {{1, 1}, {3, 3}, {6, 8}, {6, 10}, {6, 3}, {2, 1}};
    int bad = 0;
    double cp[4 * MAX_CP], a[4 * MAX_CP], b[4 * MAX_CP];
    for (int it = 0; it < 20000; it++) {
        int du = deg[it % 6][0], dv = deg[it % 6][1], n = 4 * (du + 1) * (dv + 1);
        patch(du, dv, cp);
        double u0 = uniform(), u1 = uniform(), v0 = uniform(), v1 = uniform();
        if (it % 5 == 0)
            u0 = 0.0, v1 = 1.0; /* one end of each range at the patch's */
        cl_bez_sub_patch(cp, du, dv, mind(u0, u1), maxd(u0, u1), mind(v0, v1), maxd(v0, v1), a);
        hidden[0] = du, hidden[1] = dv;
        memcpy(b, cp, n * sizeof(double));
        sub_patch_n(b, hidden[0], hidden[1], mind(u0, u1), maxd(u0, u1), mind(v0, v1),
                    maxd(v0, v1));
        bad += memcmp(a, b, n * sizeof(double)) != 0;
        memcpy(b, cp, n * sizeof(double)); /* the constant degrees without AVX2 */
        sub_patch_degrees(b, du, dv, mind(u0, u1), maxd(u0, u1), mind(v0, v1), maxd(v0, v1));
        bad += memcmp(a, b, n * sizeof(double)) != 0;
        memcpy(b, cp, n * sizeof(double)); /* one curve at a time */
        sub_patch_plain(b, hidden[0], hidden[1], mind(u0, u1), maxd(u0, u1), mind(v0, v1),
                        maxd(v0, v1));
        bad += memcmp(a, b, n * sizeof(double)) != 0;
        ++*cases;
    }
    return bad;
}

/* cl_occ_flat_within against the twist and the whole flatness compared with the bound, for
 * bounds at the flatness itself, a unit of rounding either side of it, within 1e-9 of it (the
 * early stop's margin), far from it, and not finite. */
static int check_flat_within(int *cases)
{
    static const int deg[][2] = {{1, 1}, {3, 3}, {6, 8}, {6, 10}, {6, 3}, {2, 1}};
    int bad = 0;
    double cp[4 * MAX_CP], C[4][3];
    for (int it = 0; it < 24000; it++) {
        int du = deg[it % 6][0], dv = deg[it % 6][1];
        patch(du, dv, cp);
        if (it / 6 % 4 == 0) /* nearly flat: a small bump on a bilinear net */
            for (int k = 0; k < (du + 1) * (dv + 1); k++)
                for (int m = 0; m < 3; m++)
                    cp[4 * k + m] = cp[4 * k + 3] * (0.001 * cp[4 * k + m] +
                                                     (m == 0 ? k / (dv + 1) : m == 1 ? k % (dv + 1)
                                                                                     : 0.0));
        cl_occ_corners(cp, du, dv, C);
        double f = cl_occ_flatness(cp, du, dv, C), bound;
        switch (it / 24 % 8) {
        case 0: bound = f; break;
        case 1: bound = nextafter(f, INFINITY); break;
        case 2: bound = nextafter(f, 0.0); break;
        case 3: bound = f * (1.0 + 1e-9 * (uniform() - 0.5)); break;
        case 4: bound = f * (1.0 + 4e-9 * (uniform() - 0.5)); break;
        case 5: bound = f * 4.0 * uniform(); break;
        case 6: bound = cl_occ_twist(C) * (1.0 + 1e-12 * (uniform() - 0.5)); break;
        default: bound = uniform() < 0.5 ? INFINITY : NAN; break;
        }
        int want = cl_occ_twist(C) <= bound && cl_occ_flatness(cp, du, dv, C) <= bound;
        bad += cl_occ_flat_within(cp, du, dv, C, bound) != want;
        ++*cases;
    }
    return bad;
}

/* box_projection's reference: each corner's X and Z by pl_at. */
static int box_projection_plain(const line_ctx *c, const double lo[3], const double hi[3],
                                double *a, double *b)
{
    double xl = INFINITY, xh = -INFINITY;
    for (int k = 0; k < 8; k++) {
        double q[3] = {k & 1 ? hi[0] : lo[0], k & 2 ? hi[1] : lo[1], k & 4 ? hi[2] : lo[2]};
        double Z = pl_at(&c->pz, q);
        if (!(Z > 0.0))
            return 0;
        double x = c->z0 * pl_at(&c->px, q) / Z;
        xl = mind(xl, x), xh = maxd(xh, x);
    }
    *a = maxd(xl, c->xa), *b = mind(xh, c->xb);
    return 1;
}

static void random_plane(plane *p)
{
    for (int m = 0; m < 3; m++)
        p->a[m] = 2.0 * uniform() - 1.0;
    p->e = 2.0 * uniform() - 1.0;
}

static int check_box_projection(int *cases)
{
    int bad = 0;
    line_ctx c;
    memset(&c, 0, sizeof c);
    for (int it = 0; it < 20000; it++) {
        random_plane(&c.px), random_plane(&c.pz);
        c.pz.e = 3.0 * uniform() - 0.5; /* Z > 0 over most boxes, not all */
        c.z0 = 0.5 + uniform(), c.xa = -1.0 - uniform(), c.xb = 1.0 + uniform();
        double lo[3], hi[3], r0[2] = {0.0, 0.0}, r1[2] = {0.0, 0.0};
        for (int m = 0; m < 3; m++)
            lo[m] = uniform() - 0.5, hi[m] = lo[m] + uniform();
        int k0 = box_projection(&c, lo, hi, r0, r0 + 1);
        int k1 = box_projection_plain(&c, lo, hi, r1, r1 + 1);
        bad += k0 != k1 || memcmp(r0, r1, sizeof r0);
        ++*cases;
    }
    return bad;
}

/* wedge_ranges' plain form: both planes' reach from their hulls, every time. */
static int wedge_ranges_plain(const line_ctx *c, const double *cp, int du, int dv, double r[4])
{
    double d[MAX_CP], lo, hi;
    r[0] = r[2] = 0.0, r[1] = r[3] = 1.0;
    for (int k = 0; k < 2; k++) {
        cl_bez_plane_values(cp, du, dv, c->sec->slab[k], d);
        for (int along = 0; along < 2; along++) {
            if (!cl_bez_reach(d, du, dv, along, 1, &lo, &hi))
                return 0;
            r[2 * along] = maxd(r[2 * along], lo), r[2 * along + 1] = mind(r[2 * along + 1], hi);
        }
    }
    return r[1] >= r[0] && r[3] >= r[2];
}

/* Planes through random sub-patches (every degree up to CL_MAX_DEGREE), each plane placed so
 * that the control points lie on both sides, all on its inner side (some exactly on it: 0 and
 * -0), or a weight is not a number. */
static int check_wedge_ranges(int *cases)
{
    static cl_shadow_sector sec;
    line_ctx c;
    memset(&c, 0, sizeof c);
    c.sec = &sec;
    int bad = 0;
    double cp[4 * MAX_CP];
    for (int it = 0; it < 20000; it++) {
        int du = 1 + it % CL_MAX_DEGREE, dv = 1 + it / CL_MAX_DEGREE % CL_MAX_DEGREE;
        int kind = it / (CL_MAX_DEGREE * CL_MAX_DEGREE) % 4, ncp = (du + 1) * (dv + 1);
        patch(du, dv, cp);
        if (kind == 3)
            cp[4 * (it % ncp) + 3] = NAN;
        for (int k = 0; k < 2; k++) {
            double *pl = sec.slab[k], least = INFINITY;
            for (int m = 0; m < 3; m++)
                pl[m] = 2.0 * uniform() - 1.0;
            for (int q = 0; q < ncp; q++)
                least = mind(least, dot3(pl, cp + 4 * q) / cp[4 * q + 3]);
            /* kind 0: across the net; 1: the nearest point on the plane (to rounding); 2: all
             * inside, some exactly on it (the net's first point at P, the plane through it) */
            pl[3] = kind == 0 ? 2.0 * uniform() - 1.0 : -least + (kind == 1 ? 0.0 : 1e-3);
            if (kind == 2 && k == 0) {
                cp[0] = cp[1] = cp[2] = 0.0;
                pl[3] = 0.0;
                for (int q = 1; q < ncp; q++) /* the others moved to the inner side */
                    if (dot3(pl, cp + 4 * q) < 0.0)
                        for (int m = 0; m < 3; m++)
                            cp[4 * q + m] = -cp[4 * q + m];
            }
        }
        double r0[4], r1[4];
        int k0 = wedge_ranges(&c, cp, du, dv, r0), k1 = wedge_ranges_plain(&c, cp, du, dv, r1);
        bad += k0 != k1 || (k0 && memcmp(r0, r1, sizeof r0));
        ++*cases;
    }
    return bad;
}

int main(void)
{
    int n[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int bad[8] = {check_cut_projection(n), check_edge_crossing(n + 1), check_sub_patch(n + 2),
                  check_box_projection(n + 3), check_sort_seen(n + 4), check_cut_pairs(n + 5),
                  check_flat_within(n + 6), check_wedge_ranges(n + 7)};
    printf("cut_projection %d %d\nedge_crossing %d %d\nsub_patch %d %d\nbox_projection %d %d\n"
           "sort_seen %d %d\ncut_pairs %d %d\nflat_within %d %d\nwedge_ranges %d %d\n",
           n[0], bad[0], n[1], bad[1], n[2], bad[2], n[3], bad[3], n[4], bad[4], n[5], bad[5],
           n[6], bad[6], n[7], bad[7]);
    return 0;
}
