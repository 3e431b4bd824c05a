/*
 * Specular reflection of the tubes (paper sec. 6, eq. (7)-(10)): the library's internal stages
 * beyond cl_row_specular (cylinderlight.h), used by cl_shade and, through the probes, by the
 * tests and the benchmark.
 *
 * Error contract of every call here and of cl_row_specular: with M the largest value the row
 * could give (M = L for the normalised lobe, L * 2 pi / (n + 1) for the paper's; for
 * CL_SOURCE_LINE, which has no area, M = L * (2r/rho) * sqrt((n+1) / (2 pi)), the normalised
 * lobe's peak integrated across a line at distance rho on the mirror direction), the result I
 * satisfies |I - I_exact| <= tol * I_exact + tol^2 * M. Lamp parts whose whole possible
 * contribution is below that floor (outside the cone of eq. (10)) give exactly 0, consistently with
 * cl_row_in_specular_cone.
 */
#ifndef CL_SPECULAR_H
#define CL_SPECULAR_H

#include "cylinderlight.h"
#include "outline.h"

#ifdef __cplusplus
extern "C" {
#endif

/* eq. (10), the cone test of a whole row: returns 1 when some tube of row `row` may lie inside the
 * cone about the unit mirror direction R that holds all but tol^2/2 of the normalised lobe
 * (cos(theta0)^(n+1) = tol^2 / 2; the paper's cos(theta0) = eps1^(1/n) with eps1 from tol), 0 when
 * the row can be skipped (then cl_row_specular returns exactly 0 for it), CL_ERR_ARG for invalid
 * arguments. The paper bounds the cone's trace on the C-plane by a box; here the cone is tested
 * against the row's bounding capsule (the axis segment from the first tube's start to the last
 * tube's end, radius r) directly, which prunes at least as much and stays bounded when R is nearly
 * parallel to the C-plane (where the box of eq. (10) is unbounded). Points on the back side of the
 * rig, or inside the tube, give 0. Costs a few dot products and one acos. */
int cl_row_in_specular_cone(const cl_rig *rig, int row, const double P[3], const double R[3],
                            double n, double tol);

/* eq. (10)'s bounding box across the rows, for all rows of a rig at once: writes to range the
 * interval [range[0], range[1]] of across-offsets (row_offset values) of the rows that may meet
 * the same cone as cl_row_in_specular_cone (bounds may be -inf/+inf), and returns 1; returns 0 when
 * no row can (P on the back side of the rig, or the cone misses every plane through P and a row),
 * CL_ERR_ARG for invalid arguments. A row whose offset is outside the interval gets 0 from
 * cl_row_in_specular_cone and from cl_row_specular, so a caller can skip it without testing it.
 * Exact for the cone: the paper's box rotates R by +-theta0 in the plane across the rows, which
 * under-covers when R has a component along the tubes; here the extreme rows are where the plane
 * through P and the row is at angle theta0 + delta from R (a quadratic in the offset), delta the
 * capsule's angular radius bound asin(r / h), h the height of P over the C-plane. */
int cl_specular_row_range(const cl_rig *rig, const double P[3], const double R[3], double n,
                          double tol, double range[2]);

/* The methods (CL_SPEC_*) and the statistics (cl_specular_stats) are in cylinderlight.h's probe
 * section. */

/* cl_row_specular with a choice of methods (flags: CL_SPEC_* bits; CL_SPEC_CONTOUR is always
 * allowed as the fallback) and statistics (stats may be NULL). Same arguments and result
 * otherwise; NaN for invalid arguments (the entry points check them first: rows.c). */
double cl_row_specular_ex(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                          const double R[3], double n, int32_t normalised, const double *iv,
                          int32_t niv, double tol, int32_t flags, cl_specular_stats *stats);

/* cl_row_specular_ex keeping each tube's lobe mass: with iv NULL it records them in memo, with
 * parts it takes the recorded mass of every tube they show whole (the same arguments otherwise;
 * memo NULL: none). */
double cl_row_specular_memo(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                            const double R[3], double n, int32_t normalised, const double *iv,
                            int32_t niv, double tol, int32_t flags, cl_specular_stats *stats,
                            cl_tube_memo *memo);

#ifdef __cplusplus
}
#endif
#endif
