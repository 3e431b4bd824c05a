/* Diffuse illuminance from a row of tubes (paper sec. 3, eq. (1)-(2)): the internal stage behind
 * cl_row_illuminance. */
#ifndef CL_DIFFUSE_H
#define CL_DIFFUSE_H

#include "cylinderlight.h"
#include "outline.h"

/* The illuminance (lux) at P (normal N) from the parts iv of row `row` (NULL: the whole tubes),
 * model CL_DIFFUSE_*, in closed form: cl_row_illuminance's result, without its argument checks
 * (the caller has made them). */
double cl_diffuse_row(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                      const double *iv, int32_t niv, int32_t model);

/* cl_diffuse_row keeping each tube's sum: with iv NULL it records them in memo, with parts it takes
 * the recorded sum of every tube they show whole (the same P, N, row and model; memo NULL: none). */
double cl_diffuse_row_memo(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                           const double *iv, int32_t niv, int32_t model, cl_tube_memo *memo);

#endif
