/*
 * Penumbrae (paper sec. 5 and Fig. 8): the light of a row averaged across the tube's apparent
 * width. One linear source through the axis gives hard shadow edges where an occluder's edge runs
 * along the tubes (the paper's penumbra stripes); the paper's remedy, several linear sources
 * across the width, leaves a staircase of as many steps. Here the average over the width is an
 * integral, computed by adaptive bisection to the tolerance.
 */
#ifndef CL_PENUMBRA_H
#define CL_PENUMBRA_H

#include "cylinderlight.h"

/* The offsets across row `row` of `rig` that P can see: lines origin + (row_offset + t u[0])
 * across + t u[1] normal + x axis for t in [t[0], t[1]], u the unit direction across the axis
 * and the line of sight in the (across, normal) plane (the paper's strip turned to face P,
 * sec. 2), t inside [-radius, radius] and in front of P's tangent plane somewhere along the row
 * (a tube straddling the tangent plane is seen only over its front part: lines behind it would
 * count as shadowed what is merely below the horizon, which the diffuse and specular models
 * already clip). Returns 1, 0 when no part is in front, or CL_ERR_ARG. */
int cl_penumbra_span(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                     double u[2], double t[2]);

/* The light of the parts visible along the line at offset t: writes out[0] (illuminance) and
 * out[1] (specular lobe integral), returns CL_OK or a negative error. */
typedef int (*cl_line_light)(void *ctx, double t, double out[2]);

/* The mean over t in [t[0], t[1]] of light(t), both components: `panels` equal panels refined by
 * bisection while the midpoint differs from the chord (the trapezoid's error) by more than
 * tol/4 of scale[k] (per unit width), no piece narrower than tol/8 of the span. A smooth light (an
 * occluder's edge crossing the tubes) is integrated to tol; a step (an edge along them) is found
 * to within tol/2 of the width, so its error is below tol/4 of the step. A half (below the
 * panels) whose ends have the same light is taken as flat without its midpoint (a step's flat
 * sides). Features narrower than half a panel can be missed. Returns CL_OK or light's error. */
int cl_penumbra_mean(cl_line_light light, void *ctx, const double t[2], int panels, double tol,
                     const double scale[2], double out[2]);

/* End tracking across the width. cl_penumbra_mean bisects on the lines' light, and every line it
 * asks for is a walk of the shadow stage; but between two lines whose visible parts have the same
 * structure (as many parts, each end of the same kind: a tube's end, where the line crosses P's
 * tangent plane, or made by an occluder), the light is a smooth function of the ends, and the ends
 * move smoothly with the offset. Each end made by an occluder is then modelled across [t_l, t_r]
 * by the parabola through its positions at t_l, t and t_r (a tube's end stays, and the tangent
 * plane's moves linearly: the line's height above it is linear in its axis coordinate and its
 * offset, so the parabola is exact there), and the light of any line between them is the closed
 * form's (eq. (1)-(2), eq. (7)-(9)) over the modelled parts.
 * cl_track_deviation: the deviation of the parabola from the chord at the middle of [t_l, t_r],
 * (x - chord(t)) / (4 s (1 - s)) with s = (t - t_l) / (t_r - t_l). The parabola's error is taken as a
 * quarter of it: what it adds to the broken line through the three positions, largest at the
 * quarters (the lower order's error bounding the higher's, as cl_penumbra_mean's criterion does
 * for the trapezoid). */
double cl_track_deviation(const double t[3], const double x[3]);

/* The parabola through (t[i], x[i]), i = 0..2, at offset s (Lagrange's form). */
double cl_track_end(const double t[3], const double x[3], double s);

/* The specular lobe's footprint across a row's width (eq. (7) over the lines of cl_penumbra_span).
 * cl_penumbra_mean weighs every line across the width alike, which is right for the diffuse light
 * (a Lambertian tube looks equally bright across its width) but not for a narrow lobe: its
 * footprint (about 1/sqrt(n) radians wide) can cover a small part of the width, and where an
 * occluder's edge crosses the tube obliquely the lines' visible parts differ, so the lines under
 * the footprint must count for what it holds. Seen from P, the line at offset t lies in the plane
 * through P parallel to the axis at angle lambda(t) about it; the normalised lobe's mass between
 * two such planes is, for a lobe narrow against a radian, that of a Gaussian in lambda of rate
 * k = sin(alpha_R) sqrt(n / 2) (alpha_R the angle between R and the axis): differences of
 * erf(k (lambda - lambda_R)). cos^n theta is taken as exp(-n theta^2 / 2), which differs by
 * about n theta^4 / 12 (a few 1/n within three widths of the axis). A broad lobe is nearly even
 * across the width (k times the width's angle is small), and the form tends to that. The error
 * of the weighted mean is measured in tests/shadows/test_occluded_lobe.py against quadrature. */
typedef struct {
    double sa, sn, u[2]; /* the line at offset t is at (sa + t u[0], sn + t u[1]) from P, in
                          * (across, normal) coordinates */
    double lam, k;       /* lambda_R and the rate k */
    double t[2];         /* the span */
    double za, zb, mass; /* z = k (lambda - lambda_R) at the span's ends, the erf mass between */
} cl_lobe_across;

/* The footprint of the lobe about the unit mirror direction R, exponent n, across the span t of
 * row `row` seen from P along the direction u (cl_penumbra_span's). Returns how uneven it is,
 * the ratio of its largest to its smallest density over the span less 1 (0: even), or -1 when the
 * lobe holds no mass there that double precision can tell apart (take it as even). */
double cl_lobe_across_make(const cl_rig *rig, int32_t row, const double P[3], const double R[3],
                           double n, const double u[2], const double t[2], cl_lobe_across *la);

/* The footprint's share of its mass over the span from the span's start to offset t. */
double cl_lobe_across_share(const cl_lobe_across *la, double t);

/* The offset t of the span at which the footprint's mass from the span's start is the share F
 * (in [0, 1]) of its mass over the span: the lines at F = (k + 1/2) / m hold equal parts. */
double cl_lobe_across_offset(const cl_lobe_across *la, double F);

/* The true cylinder's end arcs across a row's width (tubes under CL_DIFFUSE_CYLINDER). The light
 * of a part that ends at a tube's end takes the tube's outline there, its end arc, for the whole
 * width; but the line at offset t meets the arc at xp + (x_end - xp) s(t) (xp: P's axis
 * coordinate), s(t) = (rho^2 + sqrt(rho^2 r^2 - t^2 (rho^2 - r^2))) / (rho^2 - r^2) (the inverse
 * of where the ray from P to the line meets the cylinder, rho the axis' distance from P): lines
 * in the middle of the width reach further, by about r / rho of x_end - xp. The mean across the
 * width weighs its lines alike, which is right while every line sees the same tube ends; where an
 * occluder hides an end from some lines and not others (a thin rim along the tubes, P in its
 * penumbra) the lines' light errs by the density there times (x_end - xp)(s(t) - mean s), up to
 * 5e-4 of the light for a 26 mm tube 2 m away. This is the correction to the mean: at holds n
 * pairs (offset t_i, H_i), H_i the sum over the tube ends line i does not see of
 * sign (x_end - xp) times the light per unit length there (sign +1 at a tube's upper end, -1 at
 * its lower), sorted here in place; each H_i is held to halfway to its neighbours' offsets
 * (cl_penumbra_mean finds where a line's parts change to the tolerance). Returns
 * -(1 / w) sum_i H_i integral (s - mean s) dt over its stretch of the span t (width w). */
double cl_end_arc_correction(double rho, double r, const double t[2], double *at, int n);

#endif
