/*
 * Rational Bezier patch algebra on homogeneous control points (w x, w y, w z, w).
 * Internal to the library. A patch of degrees (du, dv) stores P[i][j] at cp[4*(i*(dv+1)+j)].
 */
#ifndef CL_BEZIER_H
#define CL_BEZIER_H

/* out = s x + t y for one homogeneous point (out may be x or y): the four coordinates are read
 * before any is written, so that the compiler may pair them in vector registers (de Casteljau's
 * step; the same arithmetic as coordinate by coordinate). */
static inline void cl_bez_lerp4(double *out, const double *x, const double *y, double s, double t)
{
    double x0 = x[0], x1 = x[1], x2 = x[2], x3 = x[3], y0 = y[0], y1 = y[1], y2 = y[2], y3 = y[3];
    out[0] = s * x0 + t * y0, out[1] = s * x1 + t * y1;
    out[2] = s * x2 + t * y2, out[3] = s * x3 + t * y3;
}

/* Split at u = t (de Casteljau along u, for every column j): left covers [0,t], right [t,1].
 * left or right may be NULL; either may alias nothing else. */
void cl_bez_split_u(const double *cp, int du, int dv, double t, double *left, double *right);
/* The same along v. */
void cl_bez_split_v(const double *cp, int du, int dv, double t, double *left, double *right);

/* The sub-patch over [u0,u1] x [v0,v1] of the parameter square, re-parametrised to [0,1]^2.
 * out may be cp itself (computed in place). */
void cl_bez_sub_patch(const double *cp, int du, int dv, double u0, double u1, double v0, double v1,
                      double *out);

/* Point and first derivatives of the rational patch at (u, v): P, dP/du, dP/dv (Pu, Pv may be NULL).
 * Returns 0, or -1 if the weight vanishes there (invalid patch). */
int cl_bez_eval(const double *cp, int du, int dv, double u, double v, double P[3], double Pu[3],
                double Pv[3]);

/* Unit normal dP/du x dP/dv at (u, v). At a collapsed edge (a pole, where the cross product
 * vanishes) it takes the limit normal by evaluating slightly inside the patch. Returns 0, or -1 if
 * no normal exists anywhere near (a degenerate patch). */
int cl_bez_normal(const double *cp, int du, int dv, double u, double v, double N[3]);

/* Point, derivatives and unit normal at (u, v) in one evaluation, the normal as cl_bez_normal's
 * (size: the patch's bounding-box diagonal, which sets what a vanishing derivative is). Returns 0,
 * or -1 if the weight vanishes at (u, v) or no normal exists anywhere near. */
int cl_bez_frame(const double *cp, int du, int dv, double u, double v, double size, double P[3],
                 double Pu[3], double Pv[3], double N[3]);

/* Axis-aligned bounds of the Euclidean control points (the patch lies inside). */
void cl_bez_bounds(const double *cp, int du, int dv, double lo[3], double hi[3]);

/* Signed functions for Bezier clipping: d[i*(dv+1)+j] = plane . (w x, w y, w z, w) with
 * plane = (a, b, c, e): the numerator of a*x + b*y + c*z + e, which has the sign of the distance
 * since w > 0 (eq. (5)-(6) in homogeneous form). */
void cl_bez_plane_values(const double *cp, int du, int dv, const double plane[4], double *d);

/* Bezier clipping (Nishita, Sederberg, Kakimoto 1990) of one scalar Bezier function along one
 * direction: d holds (du+1)(dv+1) values; along = 0 treats i (u) as the parameter and takes the
 * convex hull of the points (i/du, d[i][j]) over all j. Writes the parameter range [lo, hi] where
 * the hull meets zero and returns 1, or returns 0 if the hull does not meet zero (no root). */
int cl_bez_clip_range(const double *d, int du, int dv, int along, double *lo, double *hi);

/* One side of Bezier clipping: the parameter range [lo, hi] (along = 0: u, 1: v) where the convex
 * hull of the points (i/du, d[i][j]) has a point <= 0 (sign < 0) or >= 0 (sign > 0), i.e. where the
 * function may be <= 0 (>= 0). Returns 0 if nowhere. Clipping a band |f| <= tau or a half-space
 * (depth <= best) needs the two sides separately; cl_bez_clip_range is their intersection. */
int cl_bez_reach(const double *d, int du, int dv, int along, int sign, double *lo, double *hi);

/* The same from the column extremes e[i] (i = 0..n, at parameter i/n) already reduced to the
 * "<= 0" side: the range where the lower convex hull of the points (i/n, e[i]) is <= 0. */
int cl_bez_hull_reach(const double *e, int n, double *lo, double *hi);

#endif
