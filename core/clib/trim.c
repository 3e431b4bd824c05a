/* Trim loops against parameter boxes: which edges of a face's loops meet a box, and the
 * point-in-trim test of a point in a box from those edges alone (the visibility pass's index of the
 * trims: a face of long loops is tested per hit against the few edges near the hit). */
#include "cl_internal.h"

#include <math.h>

int cl_trim_edge_meets_box(const double *p0, const double *p1, const double box[4])
{
    /* Liang-Barsky clipping of the segment to the box; min and max inlined (the finite values
     * here need not libm's calls, which the shadow and visibility stages make per sub-patch) */
    double t0 = 0.0, t1 = 1.0;
    for (int c = 0; c < 2; c++) {
        double d = p1[c] - p0[c], lo = box[2 * c], hi = box[2 * c + 1];
        if (d == 0.0) {
            if (!(p0[c] >= lo && p0[c] <= hi))
                return 0;
            continue;
        }
        double ta = (lo - p0[c]) / d, tb = (hi - p0[c]) / d;
        double near = ta < tb ? ta : tb, far = ta < tb ? tb : ta;
        t0 = near > t0 ? near : t0, t1 = far < t1 ? far : t1;
        if (!(t0 <= t1))
            return 0;
    }
    return 1;
}

int cl_trim_face_box(const cl_scene *s, int p, const double box[4], double fbox[4])
{
    const double *dm = s->domain + 4 * p;
    fbox[0] = dm[0] + box[0] * (dm[1] - dm[0]), fbox[1] = dm[0] + box[1] * (dm[1] - dm[0]);
    fbox[2] = dm[2] + box[2] * (dm[3] - dm[2]), fbox[3] = dm[2] + box[3] * (dm[3] - dm[2]);
    return s->face[p];
}

void cl_trim_face_point(const cl_scene *s, int p, double u, double v, double q[2])
{
    const double *dm = s->domain + 4 * p;
    q[0] = dm[0] + u * (dm[1] - dm[0]), q[1] = dm[2] + v * (dm[3] - dm[2]);
}

int cl_trim_edges_in_box(const cl_scene *s, int p, const double box[4], const int32_t *in, int nin,
                         int32_t *out)
{
    double fb[4];
    int f = cl_trim_face_box(s, p, box, fb), m = 0;
    if (f < 0)
        return 0;
    if (in) {
        for (int k = 0; k < nin; k++)
            if (cl_trim_edge_meets_box(s->loop_uv + 2 * in[2 * k], s->loop_uv + 2 * in[2 * k + 1],
                                       fb))
                out[2 * m] = in[2 * k], out[2 * m + 1] = in[2 * k + 1], m++;
        return m;
    }
    for (int k = s->face_loop_offset[f]; k < s->face_loop_offset[f + 1]; k++) {
        int a = s->loop_vertex_offset[k], b = s->loop_vertex_offset[k + 1];
        for (int i = a; i < b; i++) {
            int j = i + 1 < b ? i + 1 : a;
            if (cl_trim_edge_meets_box(s->loop_uv + 2 * i, s->loop_uv + 2 * j, fb))
                out[2 * m] = i, out[2 * m + 1] = j, m++;
        }
    }
    return m;
}

int cl_trim_face_edges(const cl_scene *s, int p)
{
    int f = s->face[p];
    if (f < 0)
        return 0;
    return s->loop_vertex_offset[s->face_loop_offset[f + 1]] -
           s->loop_vertex_offset[s->face_loop_offset[f]];
}

/* Even-odd rule along the segment from r to q: the status flips at each edge the segment crosses
 * (Jordan), and only edges meeting a box holding both points can cross it. An edge crosses when
 * its ends lie on either side of the line r-q (one strictly left, the other not: the half-open rule
 * of cl_scene_in_trim's ray, turned to this line, so a vertex on the line counts once) and the
 * crossing lies in (r, q]. */
int cl_trim_inside_from(const cl_scene *s, const int32_t *edge, int n, const double r[2],
                        int r_inside, const double q[2])
{
    double d[2] = {q[0] - r[0], q[1] - r[1]};
    int inside = r_inside;
    for (int k = 0; k < n; k++) {
        const double *a = s->loop_uv + 2 * edge[2 * k], *b = s->loop_uv + 2 * edge[2 * k + 1];
        double ar[2] = {a[0] - r[0], a[1] - r[1]}, br[2] = {b[0] - r[0], b[1] - r[1]};
        int sa = d[0] * ar[1] - d[1] * ar[0] > 0.0, sb = d[0] * br[1] - d[1] * br[0] > 0.0;
        if (sa == sb)
            continue;
        double e[2] = {b[0] - a[0], b[1] - a[1]};
        double den = d[0] * e[1] - d[1] * e[0], num = ar[0] * e[1] - ar[1] * e[0];
        /* the crossing at r + (num / den) d, in (r, q] when 0 < num / den <= 1 */
        if (den < 0.0)
            num = -num, den = -den;
        if (num > 0.0 && num <= den)
            inside ^= 1;
    }
    return inside;
}

/* Squared distance from x to the segment a-b. */
static double seg_dist2(const double *x, const double *a, const double *b)
{
    double e[2] = {b[0] - a[0], b[1] - a[1]}, d[2] = {x[0] - a[0], x[1] - a[1]};
    double ee = e[0] * e[0] + e[1] * e[1], t = ee > 0.0 ? (d[0] * e[0] + d[1] * e[1]) / ee : 0.0;
    t = t < 0.0 ? 0.0 : t > 1.0 ? 1.0 : t;
    d[0] -= t * e[0], d[1] -= t * e[1];
    return d[0] * d[0] + d[1] * d[1];
}

void cl_trim_reference(const cl_scene *s, int p, const double box[4], const int32_t *edge, int n,
                       double local[2], double face[2])
{
    /* the centre first, then points at golden-ratio fractions of the box: CAD trims often run
     * along iso-lines at round parameters, which the halvings' centres can lie on */
    static const double frac[5][2] = {{0.5, 0.5}, {0.381966011, 0.618033989},
                                      {0.618033989, 0.381966011}, {0.236067977, 0.236067977},
                                      {0.763932023, 0.763932023}};
    double best = -1.0;
    for (int k = 0; k < 5; k++) {
        double l[2] = {box[0] + frac[k][0] * (box[1] - box[0]),
                       box[2] + frac[k][1] * (box[3] - box[2])};
        double x[2], fb[4], far = INFINITY;
        cl_trim_face_point(s, p, l[0], l[1], x);
        cl_trim_face_box(s, p, box, fb);
        double lim = 1e-9 * hypot(fb[1] - fb[0], fb[3] - fb[2]);
        for (int j = 0; j < n; j++)
            far = fmin(far, seg_dist2(x, s->loop_uv + 2 * edge[2 * j],
                                      s->loop_uv + 2 * edge[2 * j + 1]));
        if (far > best)
            best = far, local[0] = l[0], local[1] = l[1], face[0] = x[0], face[1] = x[1];
        if (far > lim * lim)
            return;
    }
}
