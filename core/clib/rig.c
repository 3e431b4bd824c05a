/* Validation of a lamp rig (cl_rig, paper sec. 2), shared by every entry point that reads one. */
#include "cl_internal.h"
#include "vec3.h"

#include <math.h>

#define FRAME_EPS 1e-6 /* unit lengths and right angles of the frame, to this */

int cl_rig_check(const cl_rig *rig, int row, char *err, int errlen)
{
    if (!rig)
        return cl_fail(err, errlen, CL_ERR_ARG, "rig is NULL");
    if (!finite3(rig->origin) || !finite3(rig->axis) || !finite3(rig->across) ||
        !finite3(rig->normal))
        return cl_fail(err, errlen, CL_ERR_ARG, "frame not finite");
    /* every module reads C-plane coordinates as dot products with the frame, and the emitting
     * side is normal = axis x across: the frame must be orthonormal and right-handed */
    double c[3];
    cross3(rig->axis, rig->across, c);
    if (fabs(dot3(rig->axis, rig->axis) - 1.0) > 2.0 * FRAME_EPS ||
        fabs(dot3(rig->across, rig->across) - 1.0) > 2.0 * FRAME_EPS ||
        fabs(dot3(rig->axis, rig->across)) > FRAME_EPS || fabs(c[0] - rig->normal[0]) > FRAME_EPS ||
        fabs(c[1] - rig->normal[1]) > FRAME_EPS || fabs(c[2] - rig->normal[2]) > FRAME_EPS)
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "frame not orthonormal (unit axis and across, normal = axis x across)");
    if (!(rig->radius > 0.0) || !isfinite(rig->radius) || !(rig->luminance >= 0.0) ||
        !isfinite(rig->luminance))
        return cl_fail(err, errlen, CL_ERR_ARG, "radius or luminance invalid");
    if (rig->kind < CL_SOURCE_TUBE || rig->kind > CL_SOURCE_LINE)
        return cl_fail(err, errlen, CL_ERR_ARG, "unknown source kind %d", rig->kind);
    if (rig->nrows < 0 || rig->ntubes < 0 || rig->nrows > CL_MAX_RIG_COUNT ||
        rig->ntubes > CL_MAX_RIG_COUNT)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "rows or tubes out of range");
    if ((rig->nrows && !rig->row_offset) || (rig->ntubes && (!rig->tube_x0 || !rig->tube_x1)))
        return cl_fail(err, errlen, CL_ERR_ARG, "NULL row or tube array");
    if (row >= rig->nrows)
        return cl_fail(err, errlen, CL_ERR_ARG, "row %d outside [0, %d)", row, rig->nrows);
    /* one row: only its offset (a per-row call stays O(tubes)); row < 0: every row's */
    for (int i = row < 0 ? 0 : row; i < (row < 0 ? rig->nrows : row + 1); i++)
        if (!isfinite(rig->row_offset[i]))
            return cl_fail(err, errlen, CL_ERR_ARG, "row %d offset not finite", i);
    for (int t = 0; t < rig->ntubes; t++)
        if (!isfinite(rig->tube_x0[t]) || !isfinite(rig->tube_x1[t]) ||
            !(rig->tube_x1[t] > rig->tube_x0[t]) || (t && rig->tube_x0[t] < rig->tube_x1[t - 1]))
            return cl_fail(err, errlen, CL_ERR_ARG, "tube %d extent invalid", t);
    return CL_OK;
}
