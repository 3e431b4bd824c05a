/* The probes of cylinderlight.h: internal stages behind the checks of the entry points, for the
 * tests and the benchmarks. */
#include "bezier.h"
#include "cl_internal.h"
#include "occluders.h"
#include "penumbra.h"
#include "shadow.h"
#include "specular.h"
#include "vec3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

int cl_probe_row_specular(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                          const double R[3], double n, int32_t normalised, const double *iv,
                          int32_t niv, double tol, int32_t methods, cl_specular_stats *stats,
                          double *I, char *err, int errlen)
{
    int rc = cl_check_specular(rig, row, P, N, R, n, iv, niv, tol, I, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (methods < 0 || methods > 31)
        return cl_fail(err, errlen, CL_ERR_ARG, "methods %d are not CL_SPEC_* bits", methods);
    *I = cl_row_specular_ex(rig, row, P, N, R, n, normalised, iv, niv, tol, methods, stats);
    return CL_OK;
}

int cl_probe_row_in_specular_cone(const cl_rig *rig, int32_t row, const double P[3],
                                  const double R[3], double n, double tol, int32_t *inside,
                                  char *err, int errlen)
{
    int rc = cl_check_row(rig, row, P, err, errlen);
    if (rc == CL_OK)
        rc = cl_check_lobe(R, n, tol, err, errlen);
    if (rc == CL_OK && !inside)
        rc = cl_fail(err, errlen, CL_ERR_ARG, "the result pointer is NULL");
    if (rc != CL_OK)
        return rc;
    *inside = cl_row_in_specular_cone(rig, row, P, R, n, tol);
    return CL_OK;
}

int cl_probe_specular_row_range(const cl_rig *rig, const double P[3], const double R[3], double n,
                                double tol, double range[2], int32_t *any, char *err, int errlen)
{
    char msg[160];
    int rc = cl_rig_check(rig, -1, msg, (int)sizeof msg);
    if (rc != CL_OK)
        return cl_fail(err, errlen, rc, "rig: %s", msg);
    if (!P || !finite3(P))
        return cl_fail(err, errlen, CL_ERR_ARG, "point is NULL or not finite");
    rc = cl_check_lobe(R, n, tol, err, errlen);
    if (rc == CL_OK && (!range || !any))
        rc = cl_fail(err, errlen, CL_ERR_ARG, "a result pointer is NULL");
    if (rc != CL_OK)
        return rc;
    *any = cl_specular_row_range(rig, P, R, n, tol, range);
    return CL_OK;
}

int cl_probe_specular_stage(const cl_rig *rig, int64_t npts, const double *P, const double *N,
                            const double *R, double n, double tol, int32_t methods,
                            int32_t row_test, double *out, cl_specular_stats *stats,
                            int64_t *visited, double *cpu_s, char *err, int errlen)
{
    if (npts < 0 || (npts > 0 && (!P || !N || !R || !out)) || !visited || !cpu_s)
        return cl_fail(err, errlen, CL_ERR_ARG, "specular stage: NULL or negative argument");
    if (row_test < 0 || row_test > 2 || methods > 31)
        return cl_fail(err, errlen, CL_ERR_ARG, "specular stage: row test %d or methods %d",
                       row_test, methods);
    for (int64_t k = 0; k < npts; k++) {
        int rc = cl_check_row_point(rig, 0, P + 3 * k, N + 3 * k, err, errlen);
        if (rc == CL_OK)
            rc = cl_check_lobe(R + 3 * k, n, tol, err, errlen);
        if (rc != CL_OK)
            return rc;
    }
    struct timespec t0, t1;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0); /* CPU time: robust on a shared machine */
    *visited = 0;
    for (int64_t k = 0; k < npts; k++) {
        double s = 0.0, range[2] = {-INFINITY, INFINITY};
        if (row_test == 2 &&
            cl_specular_row_range(rig, P + 3 * k, R + 3 * k, n, tol, range) != 1) {
            out[k] = 0.0;
            continue;
        }
        for (int row = 0; row < rig->nrows; row++) {
            if (rig->row_offset[row] < range[0] || rig->row_offset[row] > range[1])
                continue;
            if (row_test && cl_row_in_specular_cone(rig, row, P + 3 * k, R + 3 * k, n, tol) != 1)
                continue;
            ++*visited;
            if (methods >= 0)
                s += cl_row_specular_ex(rig, row, P + 3 * k, N + 3 * k, R + 3 * k, n, 1, NULL, 0,
                                        tol, methods, stats);
        }
        out[k] = s;
    }
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t1);
    *cpu_s = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
    return CL_OK;
}

int cl_probe_shadow_candidates(const cl_scene *scene, const cl_rig *rig, const double P[3],
                               const double N[3], int32_t *cand, int32_t max_cand,
                               int32_t *ncand, char *err, int errlen)
{
    int rc = cl_check_shadow_point(scene, rig, 0, P, N, -1, 1.0, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (max_cand < 0 || (max_cand > 0 && !cand) || !ncand)
        return cl_fail(err, errlen, CL_ERR_ARG, "the candidate array (%d) or its count is NULL",
                       max_cand);
    int32_t n = cl_shadow_candidates(scene, rig, P, N, cand, max_cand);
    if (n == CL_ERR_LIMIT)
        return cl_fail(err, errlen, n, "more than %d candidates", max_cand);
    if (n < 0)
        return cl_fail(err, errlen, n, "the shadow stage refused the arguments (error %d)", n);
    *ncand = n;
    return CL_OK;
}

int cl_probe_line_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                          double dz, const double P[3], const double N[3], int32_t self_patch,
                          double tol, const int32_t *cand, int32_t ncand, double *iv_out,
                          int32_t max_iv, int32_t *niv, int64_t *nodes, int32_t method, char *err,
                          int errlen)
{
    int rc = cl_check_shadow_point(scene, rig, row, P, N, self_patch, tol, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (!isfinite(dy) || !isfinite(dz))
        return cl_fail(err, errlen, CL_ERR_ARG, "line offsets (%g, %g) not finite", dy, dz);
    if (max_iv < 0 || (max_iv > 0 && !iv_out) || !niv)
        return cl_fail(err, errlen, CL_ERR_ARG, "the interval array (%d) or its count is NULL",
                       max_iv);
    if (cand && (ncand < 0 || ncand > scene->npatches))
        return cl_fail(err, errlen, CL_ERR_ARG, "%d candidates of %d patches", ncand,
                       scene->npatches);
    for (int32_t k = 0; cand && k < ncand; k++)
        if (cand[k] < 0 || cand[k] >= scene->npatches)
            return cl_fail(err, errlen, CL_ERR_ARG, "candidate %d: patch %d out of range", k,
                           cand[k]);
    if (method != CL_SHADOW_PENCIL && method != CL_SHADOW_CLIP)
        return cl_fail(err, errlen, CL_ERR_ARG, "shadow method %d is neither %d (pencil) nor %d "
                       "(clip)", method, CL_SHADOW_PENCIL, CL_SHADOW_CLIP);
    int32_t n = cl_line_visible_method(scene, rig, row, dy, dz, P, N, self_patch, tol, cand, ncand,
                                       iv_out, max_iv, nodes, method);
    return cl_visible_status(n, max_iv, niv, err, errlen);
}

int cl_probe_pair_visible(const cl_scene *scene, const cl_rig *rig, int32_t row,
                          const double P[3], const double N[3], int32_t self_patch, double tol,
                          const double *t, int32_t nlines, int32_t reuse, double *iv_out,
                          int32_t max_iv, int32_t *niv, char *err, int errlen)
{
    int rc = cl_check_shadow_point(scene, rig, row, P, N, self_patch, tol, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (nlines < 0 || (nlines > 0 && (!t || !niv)))
        return cl_fail(err, errlen, CL_ERR_ARG, "the offsets (%d) or their counts are NULL",
                       nlines);
    if (max_iv < 0 || (max_iv > 0 && !iv_out))
        return cl_fail(err, errlen, CL_ERR_ARG, "the interval array (%d) is NULL", max_iv);
    double u[2], span[2];
    int seen = cl_penumbra_span(rig, row, P, N, u, span);
    if (seen < 0)
        return cl_fail(err, errlen, seen, "the rig has no tube");
    for (int32_t k = 0; k < nlines; k++)
        if (!seen || !(t[k] >= span[0] && t[k] <= span[1]))
            return cl_fail(err, errlen, CL_ERR_ARG, "offset %d (%g) outside the span P sees",
                           k, t[k]);
    int32_t *cand = malloc((size_t)(scene->npatches > 0 ? scene->npatches : 1) * sizeof *cand);
    cl_shadow_sector *sec = malloc(sizeof *sec);
    if (!cand || !sec) {
        free(cand), free(sec);
        return cl_fail(err, errlen, CL_ERR_NOMEM, "out of memory");
    }
    int32_t ncand = cl_shadow_candidates(scene, rig, P, N, cand, scene->npatches);
    cl_self_hint hint;
    cl_self_hint_init(&hint);
    cl_shadow_sector_init(sec, u, span);
    sec->reuse = reuse != 0;
    for (int32_t k = 0; k < nlines && rc == CL_OK; k++) {
        int32_t n = ncand < 0 ? ncand
                              : cl_line_visible_hint(scene, rig, row, u[0] * t[k], u[1] * t[k], P,
                                                     N, self_patch, tol, cand, ncand,
                                                     iv_out + 2 * (int64_t)max_iv * k, max_iv,
                                                     NULL, &hint, NULL, CL_SHADOW_PENCIL, sec);
        rc = cl_visible_status(n, max_iv, niv + k, err, errlen);
    }
    free(cand), free(sec);
    return rc;
}

int cl_probe_row_clear(const cl_scene *scene, const cl_rig *rig, int32_t row, const double P[3],
                       const double N[3], int32_t self_patch, int32_t *clear, char *err,
                       int errlen)
{
    int rc = cl_check_shadow_point(scene, rig, row, P, N, self_patch, 1.0, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (rig->ntubes < 1)
        return cl_fail(err, errlen, CL_ERR_ARG, "the rig has no tube");
    if (!clear)
        return cl_fail(err, errlen, CL_ERR_ARG, "the result pointer is NULL");
    double u[2], t[2];
    *clear = 0;
    if (cl_penumbra_span(rig, row, P, N, u, t) != 1)
        return CL_OK;
    int32_t n = scene->npatches > 0 ? scene->npatches : 1;
    int32_t *cand = malloc(2 * (size_t)n * sizeof *cand); /* the candidates, and the row's */
    if (!cand)
        return cl_fail(err, errlen, CL_ERR_NOMEM, "out of memory");
    int32_t ncand = cl_shadow_candidates(scene, rig, P, N, cand, scene->npatches);
    cl_self_hint hint;
    cl_self_hint_init(&hint);
    if (ncand >= 0)
        *clear = cl_row_candidates(scene, rig, row, P, N, u, t, cand, ncand, self_patch, &hint,
                                   cand + n) == 0;
    free(cand);
    return CL_OK;
}

int cl_probe_penumbra_span(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                           double u[2], double t[2], int32_t *seen, char *err, int errlen)
{
    int rc = cl_check_row_point(rig, row, P, N, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (rig->ntubes < 1)
        return cl_fail(err, errlen, CL_ERR_ARG, "the rig has no tube");
    if (!u || !t || !seen)
        return cl_fail(err, errlen, CL_ERR_ARG, "a result pointer is NULL");
    int s = cl_penumbra_span(rig, row, P, N, u, t);
    if (s < 0)
        return cl_fail(err, errlen, s, "penumbra span: error %d", s);
    *seen = s;
    return CL_OK;
}

int cl_probe_penumbra_mean(cl_probe_line_light light, void *ctx, const double t[2],
                           int32_t panels, double tol, const double scale[2], double out[2],
                           char *err, int errlen)
{
    if (!light || !t || !scale || !out)
        return cl_fail(err, errlen, CL_ERR_ARG, "penumbra mean: NULL argument");
    if (!isfinite(t[0]) || !isfinite(t[1]) || !(t[1] >= t[0]) || panels < 1 || panels > 1024 ||
        !(tol > 0.0) || !(tol < 1.0) || !(scale[0] >= 0.0) || !(scale[1] >= 0.0) ||
        !isfinite(scale[0]) || !isfinite(scale[1]))
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "penumbra mean: span [%g, %g], %d panels, tolerance %g or scale invalid",
                       t[0], t[1], panels, tol);
    int rc = cl_penumbra_mean(light, ctx, t, panels, tol, scale, out);
    if (rc < 0)
        return cl_fail(err, errlen, rc, "penumbra mean: the line's light returned %d", rc);
    return CL_OK;
}

/* The degrees and the control points of a probed patch. */
static int check_patch(const double *cp, int32_t du, int32_t dv, char *err, int errlen)
{
    if (!cp)
        return cl_fail(err, errlen, CL_ERR_ARG, "control points are NULL");
    if (du < 1 || dv < 1 || du > CL_MAX_DEGREE || dv > CL_MAX_DEGREE)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "degree (%d, %d) outside 1..%d", du, dv,
                       CL_MAX_DEGREE);
    for (int32_t k = 0; k < 4 * (du + 1) * (dv + 1); k++)
        if (!isfinite(cp[k]) || (k % 4 == 3 && !(cp[k] > 0.0)))
            return cl_fail(err, errlen, CL_ERR_ARG, "control point %d: not finite, or weight <= 0",
                           k / 4);
    return CL_OK;
}

int cl_probe_bez_eval(const double *cp, int32_t du, int32_t dv, double u, double v, double P[3],
                      double Pu[3], double Pv[3], char *err, int errlen)
{
    int rc = check_patch(cp, du, dv, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (!P || !isfinite(u) || !isfinite(v))
        return cl_fail(err, errlen, CL_ERR_ARG, "point pointer NULL or (u, v) not finite");
    if (cl_bez_eval(cp, du, dv, u, v, P, Pu, Pv) != 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "the weight vanishes at (%g, %g)", u, v);
    return CL_OK;
}

int cl_probe_bez_normal(const double *cp, int32_t du, int32_t dv, double u, double v,
                        double N[3], char *err, int errlen)
{
    int rc = check_patch(cp, du, dv, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (!N || !isfinite(u) || !isfinite(v))
        return cl_fail(err, errlen, CL_ERR_ARG, "normal pointer NULL or (u, v) not finite");
    if (cl_bez_normal(cp, du, dv, u, v, N) != 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "no normal near (%g, %g): degenerate patch", u, v);
    return CL_OK;
}

int cl_probe_bez_sub_patch(const double *cp, int32_t du, int32_t dv, double u0, double u1,
                           double v0, double v1, double *out, char *err, int errlen)
{
    int rc = check_patch(cp, du, dv, err, errlen);
    if (rc != CL_OK)
        return rc;
    if (!out || !isfinite(u0) || !isfinite(u1) || !isfinite(v0) || !isfinite(v1))
        return cl_fail(err, errlen, CL_ERR_ARG, "output NULL or parameter range not finite");
    cl_bez_sub_patch(cp, du, dv, u0, u1, v0, v1, out);
    return CL_OK;
}

/* The leaf of the occluder hierarchy of patch p holding its local point (u, v), or NULL where
 * that part of the patch is trimmed away (not kept). */
static const cl_occ_node *occ_leaf(const cl_scene *s, int p, double u, double v)
{
    const cl_occluders *o = s->occ;
    if (o->root[p] < 0)
        return NULL;
    const cl_occ_node *nd = o->node + o->root[p];
    while (nd && nd->nchild > 0) {
        const cl_occ_node *in = NULL;
        for (int k = 0; k < nd->nchild && !in; k++) {
            const cl_occ_node *ch = o->node + nd->child + k;
            if (u >= ch->u0 && u <= ch->u1 && v >= ch->v0 && v <= ch->v1)
                in = ch;
        }
        nd = in;
    }
    return nd;
}

int cl_probe_scene_in_trim(const cl_scene *scene, int32_t patch, double u, double v,
                           int32_t by_occluders, int32_t *inside, char *err, int errlen)
{
    if (!scene || !inside)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene or result pointer is NULL");
    if (patch < 0 || patch >= scene->npatches)
        return cl_fail(err, errlen, CL_ERR_ARG, "patch %d outside [0, %d)", patch,
                       scene->npatches);
    if (!isfinite(u) || !isfinite(v))
        return cl_fail(err, errlen, CL_ERR_ARG, "(u, v) not finite");
    if (by_occluders != 0 && by_occluders != 1)
        return cl_fail(err, errlen, CL_ERR_ARG, "by_occluders %d is neither 0 nor 1", by_occluders);
    if (!by_occluders) {
        *inside = cl_scene_in_trim(scene, patch, u, v);
        return CL_OK;
    }
    const cl_occ_node *leaf = occ_leaf(scene, patch, u, v);
    *inside = leaf && cl_occ_in_trim(scene, scene->occ, leaf, patch, u, v);
    return CL_OK;
}
