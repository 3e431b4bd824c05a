/* The lamp's outline seen from P, shared by eq. (1)-(2) and eq. (7)-(10) (outline.h). */
#include "outline.h"

#include "vec3.h"

#include <math.h>
#include <string.h>

int cl_row_foot_of(const cl_rig *rig, double offset, const double P[3], cl_row_foot *foot)
{
    double v[3];
    for (int k = 0; k < 3; k++) {
        foot->base[k] = rig->origin[k] + offset * rig->across[k];
        v[k] = P[k] - foot->base[k];
    }
    if (!(dot3(rig->normal, v) > 0.0))
        return 0; /* back side of the C-plane, or on it */
    foot->x = dot3(v, rig->axis);
    for (int k = 0; k < 3; k++)
        foot->w[k] = v[k] - foot->x * rig->axis[k];
    foot->dist = sqrt(dot3(foot->w, foot->w));
    return 1;
}

void cl_lamp_frame(const double axis[3], const double w[3], double dist, double toward[3],
                   double width[3])
{
    for (int k = 0; k < 3; k++)
        toward[k] = w[k] / dist;
    cross3(axis, toward, width);
}

void cl_silhouette(double r, double dist, double *c, double *s)
{
    *c = r / dist;
    *s = sqrt((dist - r) * (dist + r)) / dist; /* sqrt(1 - c^2) */
}

void cl_section_point(double r, double c, double s, const double toward[3], const double width[3],
                      double out[3])
{
    for (int k = 0; k < 3; k++)
        out[k] = r * (c * toward[k] + s * width[k]);
}

void cl_tube_memo_clear(cl_tube_memo *memo, const double *iv, int32_t ntubes)
{
    if (!memo || iv)
        return;
    memo->n = ntubes < CL_TUBE_MEMO ? ntubes : CL_TUBE_MEMO;
    memset(memo->added, 0, (size_t)memo->n);
}

int cl_tube_seen_whole(const double *iv, int32_t niv, int32_t j, double x0, double x1)
{
    return j < niv && iv[2 * j] <= x0 && iv[2 * j + 1] >= x1;
}
