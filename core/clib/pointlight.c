/*
 * Shadows of point lights (the paper's Fig. 9b compares its tubes with point sources): is the
 * segment from P to the light unobstructed? Answered by the tubes' own shadow stage (sec. 5,
 * shadow.c) on a tube shrunk to a point: a line a millionth of the scene long through the light,
 * across the direction to P, seen from P. A point source has no penumbra, so the answer is the
 * visible share of that line: 1 or 0, a fraction only where an occluder's edge passes within
 * that millionth of the light's line of sight.
 */
#include "cl_internal.h"
#include "shadow.h"
#include "vec3.h"

#include <math.h>
#include <string.h>

#define CHUNK 256          /* points per work item */
#define POINT_SIZE 1e-6    /* the light's stand-in line, times the scene size */

typedef struct {
    const cl_scene *scene;
    int64_t npoints;
    const double *P, *N, *L;
    const int32_t *self_patch;
    double *visible;
    cl_first_error error; /* the shadow stage's first error (none expected: inputs checked) */
} light_job;

/* The visible share of the light seen from point k. */
static double seen(light_job *job, int64_t k)
{
    const double *P = job->P + 3 * k, *N = job->N + 3 * k, *L = job->L;
    double d[3] = {P[0] - L[0], P[1] - L[1], P[2] - L[2]}, n[3];
    if (!unit3(d, n) || dot3(d, N) >= 0.0)
        return 0.0; /* the light at P, or behind P's tangent plane: no direct light */
    /* a frame whose C-plane passes through the light facing P (normal = axis x across = n) */
    double e[3] = {0.0, 0.0, 0.0}, a[3], c[3];
    int m = fabs(n[0]) <= fabs(n[1]) ? (fabs(n[0]) <= fabs(n[2]) ? 0 : 2)
                                     : (fabs(n[1]) <= fabs(n[2]) ? 1 : 2);
    e[m] = 1.0;
    cross3(n, e, a);
    unit3(a, a);
    cross3(n, a, c);
    double len = POINT_SIZE * job->scene->size, offset = 0.0, x0 = 0.0, x1 = len, iv[8];
    cl_rig rig;
    memset(&rig, 0, sizeof rig);
    for (int i = 0; i < 3; i++) {
        rig.origin[i] = L[i] - 0.5 * len * a[i];
        rig.axis[i] = a[i], rig.across[i] = c[i], rig.normal[i] = n[i];
    }
    rig.kind = CL_SOURCE_LINE, rig.radius = 0.5 * len, rig.luminance = 1.0;
    rig.nrows = 1, rig.row_offset = &offset, rig.ntubes = 1, rig.tube_x0 = &x0, rig.tube_x1 = &x1;
    int32_t niv = cl_line_visible(job->scene, &rig, 0, 0.0, 0.0, P, N,
                                  job->self_patch ? job->self_patch[k] : -1, 0.25, NULL, 0, iv,
                                  4, NULL);
    if (niv < 0) {
        cl_first_error_set(&job->error, niv, "point %lld: the shadow stage failed (error %d)",
                           (long long)k, niv);
        return 0.0;
    }
    double open = 0.0;
    for (int i = 0; i < niv; i++)
        open += iv[2 * i + 1] - iv[2 * i];
    return fmin(1.0, fmax(0.0, open / len));
}

static void light_chunk(void *arg, int64_t item)
{
    light_job *job = arg;
    int64_t a = item * CHUNK, b = a + CHUNK < job->npoints ? a + CHUNK : job->npoints;
    for (int64_t k = a; k < b; k++)
        job->visible[k] = seen(job, k);
}

int cl_point_light_visible(const cl_scene *scene, int64_t npoints, const double *P,
                           const double *N, const int32_t *self_patch, const double L[3],
                           int32_t threads, double *visible, cl_progress *progress, char *err,
                           int errlen)
{
    if (!scene || npoints < 0 || (npoints > 0 && (!P || !N || !visible)) || !L)
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "cl_point_light_visible: NULL or negative argument");
    if (!finite3(L))
        return cl_fail(err, errlen, CL_ERR_ARG, "point light: position not finite");
    for (int64_t k = 0; k < npoints; k++) {
        if (!finite3(P + 3 * k) || !finite3(N + 3 * k))
            return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: position or normal not finite",
                           (long long)k);
        if (!(fabs(dot3(N + 3 * k, N + 3 * k) - 1.0) < 1e-6))
            return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: normal is not a unit vector",
                           (long long)k);
        if (self_patch && (self_patch[k] < -1 || self_patch[k] >= scene->npatches))
            return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: patch %d out of range",
                           (long long)k, self_patch[k]);
    }
    light_job job;
    memset(&job, 0, sizeof job);
    job.scene = scene, job.npoints = npoints, job.P = P, job.N = N, job.L = L;
    job.self_patch = self_patch, job.visible = visible;
    atomic_init(&job.error.code, CL_OK);
    int64_t items = (npoints + CHUNK - 1) / CHUNK;
    if (progress) {
        progress->total = items;
        progress->done = 0;
    }
    int rc = cl_parallel_for(items, threads, light_chunk, &job, progress);
    if (rc == CL_OK)
        rc = cl_first_error_report(&job.error, err, errlen);
    if (rc == CL_ERR_CANCELLED)
        return cl_fail(err, errlen, rc, "cancelled");
    return rc;
}
