/* Small 3-vector helpers shared by the library's modules (internal). */
#ifndef CL_VEC3_H
#define CL_VEC3_H

#include <math.h>

static inline double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static inline void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static inline int finite3(const double a[3])
{
    return isfinite(a[0]) && isfinite(a[1]) && isfinite(a[2]);
}

/* out = a / |a| (out may be a); 0 when a is zero or not finite, 1 otherwise. */
static inline int unit3(const double a[3], double out[3])
{
    double l = sqrt(dot3(a, a));
    if (!(l > 0.0) || !isfinite(l))
        return 0;
    double inv = 1.0 / l;
    for (int k = 0; k < 3; k++)
        out[k] = a[k] * inv;
    return 1;
}

#endif
