/* The scene handle: validated copies of the patches and trims, with per-patch bounds. */
#include "bezier.h"
#include "cl_internal.h"
#include "occluders.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void cl_scene_release(cl_scene *s)
{
    if (!s)
        return;
    free(s->degree), free(s->cp_offset), free(s->cp), free(s->domain), free(s->face);
    free(s->face_loop_offset), free(s->loop_vertex_offset), free(s->loop_uv);
    free(s->lo), free(s->hi);
    cl_occluders_free(s->occ);
    free(s);
}

static void *dup(const void *src, size_t n)
{
    void *d = malloc(n ? n : 1);
    if (d && n)
        memcpy(d, src, n);
    return d;
}

static int check_patches(const cl_scene_desc *d, char *err, int errlen)
{
    if (d->npatches < 0 || d->npatches > CL_MAX_PATCHES)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "npatches %d out of range [0, %d]", d->npatches,
                       CL_MAX_PATCHES);
    if (d->npatches > 0 && (!d->degree || !d->cp_offset || !d->cp || !d->domain || !d->face))
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: a patch array is NULL");
    if (d->ncp < 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: ncp %lld < 0", (long long)d->ncp);
    for (int p = 0; p < d->npatches; p++) {
        int du = d->degree[2 * p], dv = d->degree[2 * p + 1];
        if (du < 1 || dv < 1 || du > CL_MAX_DEGREE || dv > CL_MAX_DEGREE)
            return cl_fail(err, errlen, CL_ERR_LIMIT, "patch %d: degree (%d, %d) outside 1..%d", p,
                           du, dv, CL_MAX_DEGREE);
        int64_t o = d->cp_offset[p], n = (int64_t)(du + 1) * (dv + 1);
        if (o < 0 || o + n > d->ncp)
            return cl_fail(err, errlen, CL_ERR_ARG,
                           "patch %d: control points [%lld, %lld) outside the array of %lld", p,
                           (long long)o, (long long)(o + n), (long long)d->ncp);
        double wlo = INFINITY, whi = 0.0;
        for (int64_t k = 0; k < n; k++) {
            const double *h = d->cp + 4 * (o + k);
            wlo = fmin(wlo, h[3]), whi = fmax(whi, h[3]);
            if (!isfinite(h[0]) || !isfinite(h[1]) || !isfinite(h[2]) || !isfinite(h[3]))
                return cl_fail(err, errlen, CL_ERR_ARG, "patch %d: control point %lld not finite",
                               p, (long long)k);
            if (!(h[3] > 0.0))
                return cl_fail(err, errlen, CL_ERR_ARG,
                               "patch %d: control point %lld has weight %g (must be > 0)", p,
                               (long long)k, h[3]);
            for (int c = 0; c < 3; c++)
                if (!(fabs(h[c] / h[3]) <= CL_MAX_COORD))
                    return cl_fail(err, errlen, CL_ERR_ARG,
                                   "patch %d: control point %lld beyond %g", p, (long long)k,
                                   CL_MAX_COORD);
        }
        if (whi > CL_MAX_WEIGHT_RATIO * wlo)
            return cl_fail(err, errlen, CL_ERR_ARG, "patch %d: weights %g to %g, a ratio beyond %g",
                           p, wlo, whi, CL_MAX_WEIGHT_RATIO);
        const double *dm = d->domain + 4 * p;
        for (int c = 0; c < 4; c++)
            if (!isfinite(dm[c]))
                return cl_fail(err, errlen, CL_ERR_ARG, "patch %d: domain not finite", p);
        if (!(dm[1] > dm[0]) || !(dm[3] > dm[2]))
            return cl_fail(err, errlen, CL_ERR_ARG, "patch %d: empty domain", p);
        if (d->face[p] < -1 || d->face[p] >= d->nfaces)
            return cl_fail(err, errlen, CL_ERR_ARG, "patch %d: face %d outside [-1, %d)", p,
                           d->face[p], d->nfaces);
    }
    return CL_OK;
}

static int check_trims(const cl_scene_desc *d, char *err, int errlen)
{
    if (d->nfaces < 0 || d->nloops < 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: negative face or loop count");
    if (d->nfaces > 0 && (!d->face_loop_offset || !d->loop_vertex_offset))
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: trim offsets are NULL");
    if (d->nfaces == 0)
        return CL_OK;
    if (d->face_loop_offset[0] != 0 || d->face_loop_offset[d->nfaces] != d->nloops)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: face_loop_offset does not span the loops");
    for (int f = 0; f < d->nfaces; f++)
        if (d->face_loop_offset[f + 1] < d->face_loop_offset[f])
            return cl_fail(err, errlen, CL_ERR_ARG, "face %d: loop offsets decrease", f);
    if (d->loop_vertex_offset[0] != 0)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: loop_vertex_offset[0] != 0");
    for (int k = 0; k < d->nloops; k++)
        if (d->loop_vertex_offset[k + 1] < (int64_t)d->loop_vertex_offset[k] + 2)
            return cl_fail(err, errlen, CL_ERR_ARG, "trim loop %d: fewer than 2 vertices", k);
    int32_t nv = d->loop_vertex_offset[d->nloops];
    if (nv > 0 && !d->loop_uv)
        return cl_fail(err, errlen, CL_ERR_ARG, "scene: loop_uv is NULL");
    for (int32_t k = 0; k < 2 * nv; k++)
        if (!isfinite(d->loop_uv[k]))
            return cl_fail(err, errlen, CL_ERR_ARG, "trim vertex %d not finite", k / 2);
    return CL_OK;
}

int cl_scene_create(const cl_scene_desc *d, cl_scene **out, char *err, int errlen)
{
    if (!d || !out)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_scene_create: NULL argument");
    *out = NULL;
    int rc = check_patches(d, err, errlen);
    if (rc == CL_OK)
        rc = check_trims(d, err, errlen);
    if (rc != CL_OK)
        return rc;
    cl_scene *s = calloc(1, sizeof *s);
    if (!s)
        return cl_fail(err, errlen, CL_ERR_NOMEM, "out of memory");
    int np = d->npatches;
    int32_t nv = d->nfaces ? d->loop_vertex_offset[d->nloops] : 0;
    s->npatches = np, s->ncp = d->ncp, s->nfaces = d->nfaces, s->nloops = d->nfaces ? d->nloops : 0;
    s->degree = dup(d->degree, 2 * sizeof(int32_t) * np);
    s->cp_offset = dup(d->cp_offset, sizeof(int64_t) * np);
    s->cp = dup(d->cp, 4 * sizeof(double) * d->ncp);
    s->domain = dup(d->domain, 4 * sizeof(double) * np);
    s->face = dup(d->face, sizeof(int32_t) * np);
    s->face_loop_offset = dup(d->face_loop_offset, sizeof(int32_t) * (d->nfaces ? d->nfaces + 1 : 0));
    s->loop_vertex_offset =
        dup(d->loop_vertex_offset, sizeof(int32_t) * (d->nfaces ? d->nloops + 1 : 0));
    s->loop_uv = dup(d->loop_uv, 2 * sizeof(double) * nv);
    s->lo = malloc(3 * sizeof(double) * (np ? np : 1));
    s->hi = malloc(3 * sizeof(double) * (np ? np : 1));
    if (!s->degree || !s->cp_offset || !s->cp || !s->domain || !s->face || !s->face_loop_offset ||
        !s->loop_vertex_offset || !s->loop_uv || !s->lo || !s->hi) {
        cl_scene_release(s);
        return cl_fail(err, errlen, CL_ERR_NOMEM, "out of memory copying the scene");
    }
    for (int c = 0; c < 3; c++)
        s->scene_lo[c] = INFINITY, s->scene_hi[c] = -INFINITY;
    for (int p = 0; p < np; p++) {
        cl_bez_bounds(cl_patch_cp(s, p), s->degree[2 * p], s->degree[2 * p + 1], s->lo + 3 * p,
                      s->hi + 3 * p);
        for (int c = 0; c < 3; c++) {
            if (s->lo[3 * p + c] < s->scene_lo[c])
                s->scene_lo[c] = s->lo[3 * p + c];
            if (s->hi[3 * p + c] > s->scene_hi[c])
                s->scene_hi[c] = s->hi[3 * p + c];
        }
    }
    double dd = 0.0;
    for (int c = 0; c < 3 && np > 0; c++)
        dd += (s->scene_hi[c] - s->scene_lo[c]) * (s->scene_hi[c] - s->scene_lo[c]);
    s->size = dd > 0.0 && isfinite(dd) ? sqrt(dd) : 1.0;
    if (cl_occluders_build(s, &s->occ) != CL_OK) {
        cl_scene_release(s);
        return cl_fail(err, errlen, CL_ERR_NOMEM, "out of memory building the shadow hierarchy");
    }
    *out = s;
    return CL_OK;
}

/* Even-odd test of the face point against the face's loops (crossing number of a ray toward +u).
 * Half-open edge rule (v0 <= v < v1) so a ray through a vertex counts it once. */
int cl_scene_in_trim(const cl_scene *s, int p, double u, double v)
{
    int f = s->face[p];
    if (f < 0)
        return 1;
    const double *dm = s->domain + 4 * p;
    double fu = dm[0] + u * (dm[1] - dm[0]), fv = dm[2] + v * (dm[3] - dm[2]);
    int inside = 0;
    for (int k = s->face_loop_offset[f]; k < s->face_loop_offset[f + 1]; k++) {
        int a = s->loop_vertex_offset[k], b = s->loop_vertex_offset[k + 1];
        for (int i = a; i < b; i++) {
            const double *p0 = s->loop_uv + 2 * i, *p1 = s->loop_uv + 2 * (i + 1 < b ? i + 1 : a);
            if ((p0[1] <= fv) != (p1[1] <= fv)) {
                double x = p0[0] + (fv - p0[1]) * (p1[0] - p0[0]) / (p1[1] - p0[1]);
                if (x > fu)
                    inside ^= 1;
            }
        }
    }
    return inside;
}
