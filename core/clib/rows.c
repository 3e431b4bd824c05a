/* The per-row entry points (cl_row_illuminance, cl_row_specular, cl_row_visible): each argument
 * checked with a message naming it, then the internal stage (diffuse.c, specular.c, shadow.c). */
#include "cl_internal.h"
#include "diffuse.h"
#include "shadow.h"
#include "specular.h"
#include "vec3.h"

#include <math.h>

int cl_check_row(const cl_rig *rig, int32_t row, const double P[3], char *err, int errlen)
{
    char msg[160];
    if (row < 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "row %d is negative", row);
    int rc = cl_rig_check(rig, row, msg, (int)sizeof msg);
    if (rc != CL_OK)
        return cl_fail(err, errlen, rc, "rig: %s", msg);
    if (!P || !finite3(P))
        return cl_fail(err, errlen, CL_ERR_ARG, "point is NULL or not finite");
    return CL_OK;
}

int cl_check_row_point(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                       char *err, int errlen)
{
    int rc = cl_check_row(rig, row, P, err, errlen);
    if (rc != CL_OK)
        return rc;
    double u[3];
    if (!N || !finite3(N) || !unit3(N, u))
        return cl_fail(err, errlen, CL_ERR_ARG, "normal is NULL, not finite or zero");
    return CL_OK;
}

int cl_check_intervals(const double *iv, int32_t niv, char *err, int errlen)
{
    if (niv < 0 || (niv > 0 && !iv))
        return cl_fail(err, errlen, CL_ERR_ARG, "%d visible intervals%s", niv,
                       niv > 0 ? " but no array" : "");
    for (int32_t k = 0; k < 2 * niv; k++)
        if (!isfinite(iv[k]) || (k > 0 && iv[k] < iv[k - 1]))
            return cl_fail(err, errlen, CL_ERR_ARG,
                           "visible interval %d: not finite, or not in increasing order", k / 2);
    return CL_OK;
}

int cl_check_lobe(const double R[3], double n, double tol, char *err, int errlen)
{
    double u[3];
    if (!R || !finite3(R) || !unit3(R, u))
        return cl_fail(err, errlen, CL_ERR_ARG, "mirror direction is NULL, not finite or zero");
    if (!(n >= 0.0) || !(n <= 1e12))
        return cl_fail(err, errlen, CL_ERR_ARG, "exponent %g outside [0, 1e12]", n);
    if (!(tol > 0.0) || !(tol <= 0.5))
        return cl_fail(err, errlen, CL_ERR_ARG, "tolerance %g outside (0, 0.5]", tol);
    return CL_OK;
}

/* A row's light from valid arguments is finite unless the rig's luminance times its size (a line
 * source's intensity per unit length, 2 r L) exceeds the range of doubles: an error, not an
 * infinite light. */
static int light_status(double v, const char *what, const cl_rig *rig, char *err, int errlen)
{
    if (isfinite(v))
        return CL_OK;
    return cl_fail(err, errlen, CL_ERR_LIMIT, "the row's %s overflows the range of doubles "
                   "(luminance %g, radius %g)", what, rig->luminance, rig->radius);
}

int cl_row_illuminance(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                       const double *iv, int32_t niv, int32_t model, double *E, char *err,
                       int errlen)
{
    int rc = cl_check_row_point(rig, row, P, N, err, errlen);
    if (rc == CL_OK)
        rc = cl_check_intervals(iv, niv, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (model != CL_DIFFUSE_CYLINDER && model != CL_DIFFUSE_STRIP)
        return cl_fail(err, errlen, CL_ERR_ARG, "unknown diffuse model %d", model);
    if (!E)
        return cl_fail(err, errlen, CL_ERR_ARG, "the result pointer is NULL");
    *E = cl_diffuse_row(rig, row, P, N, iv, niv, model);
    return light_status(*E, "illuminance", rig, err, errlen);
}

int cl_check_specular(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                      const double R[3], double n, const double *iv, int32_t niv, double tol,
                      const double *I, char *err, int errlen)
{
    int rc = cl_check_row_point(rig, row, P, N, err, errlen);
    if (rc == CL_OK)
        rc = cl_check_lobe(R, n, tol, err, errlen);
    if (rc == CL_OK)
        rc = cl_check_intervals(iv, niv, err, errlen);
    if (rc == CL_OK && !I)
        rc = cl_fail(err, errlen, CL_ERR_ARG, "the result pointer is NULL");
    return rc;
}

/* The specular integral and the shadow stage of one row need up to half a megabyte of stack (a
 * specular polygon, a line's walk): they run on a worker of cl_parallel_for, whose stack the
 * library sizes, not on the caller's (a Python thread's may be smaller). */
typedef struct {
    const cl_scene *scene;
    const cl_rig *rig;
    int32_t row, normalised, niv, self_patch, max_iv;
    const double *P, *N, *R, *iv;
    double n, tol, *out;
    int32_t result;
} row_task;

static void specular_task(void *arg, int64_t k)
{
    row_task *t = arg;
    *t->out = cl_row_specular_ex(t->rig, t->row, t->P, t->N, t->R, t->n, t->normalised, t->iv,
                                 t->niv, t->tol, CL_SPEC_ALL, NULL);
}

static void visible_task(void *arg, int64_t k)
{
    row_task *t = arg;
    t->result = cl_line_visible(t->scene, t->rig, t->row, 0.0, 0.0, t->P, t->N, t->self_patch,
                                t->tol, NULL, 0, t->out, t->max_iv, NULL);
}

static int on_worker(void (*task)(void *, int64_t), row_task *t, char *err, int errlen)
{
    if (cl_parallel_for(1, 1, task, t, NULL) != CL_OK)
        return cl_fail(err, errlen, CL_ERR_NOMEM, "no worker thread could be started");
    return CL_OK;
}

int cl_row_specular(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                    const double R[3], double n, int32_t normalised, const double *iv,
                    int32_t niv, double tol, double *I, char *err, int errlen)
{
    int rc = cl_check_specular(rig, row, P, N, R, n, iv, niv, tol, I, err, errlen);
    if (rc != CL_OK)
        return rc;
    row_task t = {.rig = rig, .row = row, .normalised = normalised, .niv = niv, .P = P, .N = N,
                  .R = R, .iv = iv, .n = n, .tol = tol, .out = I};
    if ((rc = on_worker(specular_task, &t, err, errlen)) != CL_OK)
        return rc;
    return light_status(*I, "specular lobe integral", rig, err, errlen);
}

int cl_check_shadow_point(const cl_scene *scene, const cl_rig *rig, int32_t row,
                          const double P[3], const double N[3], int32_t self_patch, double tol,
                          char *err, int errlen)
{
    if (!scene)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene is NULL");
    int rc = cl_check_row_point(rig, row, P, N, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (self_patch < -1 || self_patch >= scene->npatches)
        return cl_fail(err, errlen, CL_ERR_ARG, "self patch %d outside [-1, %d)", self_patch,
                       scene->npatches);
    if (!(tol > 0.0) || !isfinite(tol))
        return cl_fail(err, errlen, CL_ERR_ARG, "tolerance %g is not positive and finite", tol);
    return CL_OK;
}

int cl_visible_status(int32_t n, int32_t max_iv, int32_t *niv, char *err, int errlen)
{
    if (n >= 0) {
        *niv = n;
        return CL_OK;
    }
    if (n == CL_ERR_LIMIT)
        return cl_fail(err, errlen, n, "more than %d visible intervals", max_iv);
    return cl_fail(err, errlen, n, "the shadow stage refused the arguments (error %d)", n);
}

int cl_row_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, const double P[3],
                   const double N[3], int32_t self_patch, double tol, double *iv_out,
                   int32_t max_iv, int32_t *niv, char *err, int errlen)
{
    int rc = cl_check_shadow_point(scene, rig, row, P, N, self_patch, tol, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (max_iv < 0 || (max_iv > 0 && !iv_out) || !niv)
        return cl_fail(err, errlen, CL_ERR_ARG, "the interval array (%d) or its count is NULL",
                       max_iv);
    row_task t = {.scene = scene, .rig = rig, .row = row, .self_patch = self_patch,
                  .max_iv = max_iv, .P = P, .N = N, .tol = tol, .out = iv_out};
    if ((rc = on_worker(visible_task, &t, err, errlen)) != CL_OK)
        return rc;
    return cl_visible_status(t.result, max_iv, niv, err, errlen);
}
