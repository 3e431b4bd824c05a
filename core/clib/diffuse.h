/* Diffuse illuminance from a row of tubes (paper sec. 3, eq. (1)-(2)): the internal stage behind
 * cl_row_illuminance. */
#ifndef CL_DIFFUSE_H
#define CL_DIFFUSE_H

#include "cylinderlight.h"

/* The illuminance (lux) at P (normal N) from the parts iv of row `row` (NULL: the whole tubes),
 * model CL_DIFFUSE_*, in closed form: cl_row_illuminance's result, without its argument checks
 * (the caller has made them). */
double cl_diffuse_row(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                      const double *iv, int32_t niv, int32_t model);

#endif
