/*
 * libFuzzer target of the C library's entry points (cylinderlight.h), built with AddressSanitizer
 * and UndefinedBehaviorSanitizer (tools/run_fuzz.sh). The contract under test: every entry point
 * validates what it is given and returns an error status (or NaN, for the per-row functions),
 * never aborts, never reads or writes outside the arrays, never hangs.
 *
 * The fuzz bytes edit a valid scene rather than spell one: with no bytes (or all zero) the harness
 * builds a unit bilinear patch at z = 0 seen from above, under a rig of two rows of tubes facing
 * it, so that most inputs get past validation into the scanline, shadows and shading. Each value
 * read is either its valid default or, when the fuzzer chooses, a hostile one (NaN, +-inf, 1e308,
 * denormals, zero and negative weights, degenerate patches, wrong offsets and counts).
 *
 * The harness allocates every array at the length the header says its counts imply, so that any
 * out-of-bounds access ASan reports is the library's. Where a count it passes is invalid, it
 * allocates one element: an entry point that accepted it would overflow that element.
 * Only the header's declarations are used (names, structs, CL_* constants).
 */
#include "cylinderlight.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAXP 4     /* patches */
#define MAXCP 256  /* control points */
#define MAXSIDE 12 /* pixels a side of a valid image */
#define MAXROWS 6
#define MAXTUBES 4
#define MAXPTS 8

typedef struct {
    const uint8_t *p;
    size_t n;
} bytes;

static uint8_t u8(bytes *b)
{
    if (!b->n)
        return 0;
    b->n--;
    return *b->p++;
}

/* An integer: `def` when the byte is 0, lo..hi otherwise; one byte in 16 picks a hostile value. */
static int32_t whole(bytes *b, int32_t def, int32_t lo, int32_t hi)
{
    /* each refused wherever a count or size is read: no array could hold it */
    static const int32_t hostile[] = {-1, INT32_MIN, INT32_MAX, -65537, 1 << 30};
    uint8_t c = u8(b);
    if (c == 0)
        return def;
    if (c >= 240)
        return hostile[(c - 240) % (sizeof hostile / sizeof *hostile)];
    return lo + (int32_t)(c % (uint32_t)(hi - lo + 1));
}

/* A double: `def` when the byte is 0; a hostile value, a small perturbation of def, a raw
 * eight-byte double, or one of a small grid otherwise. */
static double number(bytes *b, double def)
{
    static const double hostile[] = {NAN, INFINITY, -INFINITY, 0.0, -0.0, 1e308, -1e308,
                                     DBL_MIN, 5e-324, -5e-324, 1e-300, 1e300, DBL_MAX, 1e15,
                                     -1e15, 1e-12};
    uint8_t c = u8(b);
    if (c == 0)
        return def;
    if (c < 17)
        return hostile[c - 1];
    if (c < 128)
        return def + ((int)c - 72) / 64.0;
    if (c == 255) {
        double d = 0.0;
        uint8_t raw[8];
        for (int k = 0; k < 8; k++)
            raw[k] = u8(b);
        memcpy(&d, raw, 8);
        return d;
    }
    return def * ((int)c - 128) / 32.0;
}

static void vec(bytes *b, double v[3], double x, double y, double z)
{
    v[0] = number(b, x), v[1] = number(b, y), v[2] = number(b, z);
}

/* The scene: up to MAXP patches, each (du x dv) bilinear-or-higher, placed side by side. */
typedef struct {
    int32_t degree[2 * MAXP], face[MAXP];
    int64_t cp_offset[MAXP];
    double cp[4 * MAXCP], domain[4 * MAXP];
    int32_t face_loop_offset[MAXP + 2], loop_vertex_offset[8];
    double loop_uv[2 * 32];
    cl_scene_desc d;
} scene_in;

static void make_scene(bytes *b, scene_in *s)
{
    memset(s, 0, sizeof *s);
    int np = whole(b, 1, 0, MAXP);
    if (np < 0 || np > MAXP)
        np = MAXP + 1; /* refused before any array is read */
    int64_t ncp = 0;
    for (int p = 0; p < np && p < MAXP; p++) {
        int du = whole(b, 1, 1, 4), dv = whole(b, 1, 1, 4);
        s->degree[2 * p] = du, s->degree[2 * p + 1] = dv;
        s->cp_offset[p] = ncp;
        if (du >= 1 && dv >= 1 && du <= 6 && dv <= 6 && ncp + (du + 1) * (dv + 1) <= MAXCP) {
            for (int i = 0; i <= du; i++)
                for (int j = 0; j <= dv; j++) {
                    double *h = s->cp + 4 * (ncp + i * (dv + 1) + j);
                    double w = number(b, 1.0);
                    h[0] = number(b, p + (double)i / du) * w;
                    h[1] = number(b, (double)j / dv) * w;
                    h[2] = number(b, 0.0) * w;
                    h[3] = w;
                }
            ncp += (du + 1) * (dv + 1);
        }
        s->cp_offset[p] = whole(b, (int32_t)s->cp_offset[p], -2, (int32_t)ncp + 2);
        for (int c = 0; c < 4; c++)
            s->domain[4 * p + c] = number(b, c & 1);
        s->face[p] = -1;
    }
    /* trims: faces whose loops are a square and a triangle inside the unit box */
    int nfaces = whole(b, 0, 0, 2), nloops = 0, nuv = 0;
    if (nfaces < 0 || nfaces > 2)
        nfaces = -1;
    for (int f = 0; f <= nfaces && f <= 2; f++)
        s->face_loop_offset[f] = f; /* one loop a face */
    if (nfaces > 0) {
        nloops = nfaces;
        for (int k = 0; k < nloops; k++) {
            int nv = whole(b, 3 + k, 2, 5);
            if (nv < 2 || nv > 8)
                nv = 2;
            s->loop_vertex_offset[k] = nuv;
            for (int v = 0; v < nv; v++) {
                double a = 6.283185307179586 * v / nv;
                s->loop_uv[2 * (nuv + v)] = number(b, 0.5 + 0.4 * cos(a));
                s->loop_uv[2 * (nuv + v) + 1] = number(b, 0.5 + 0.4 * sin(a));
            }
            nuv += nv;
        }
        s->loop_vertex_offset[nloops] = nuv;
        for (int k = 1; k < nloops; k++)
            s->loop_vertex_offset[k] = whole(b, s->loop_vertex_offset[k], -1, nuv);
        s->face_loop_offset[1] = whole(b, s->face_loop_offset[1], -1, nloops + 1);
        for (int p = 0; p < np && p < MAXP; p++)
            s->face[p] = whole(b, -1, -2, nfaces);
    }
    s->d = (cl_scene_desc){.npatches = np, .degree = s->degree, .cp_offset = s->cp_offset,
                           .ncp = ncp, .cp = s->cp, .domain = s->domain, .face = s->face,
                           .nfaces = nfaces, .face_loop_offset = s->face_loop_offset,
                           .nloops = nloops, .loop_vertex_offset = s->loop_vertex_offset,
                           .loop_uv = s->loop_uv};
    if (u8(b) == 1)
        s->d.ncp = whole(b, 0, -1, (int32_t)ncp); /* fewer than the patches use */
}

/* A rig of rows along x, across -y, emitting toward -z (normal = axis x across), above the
 * patch. */
typedef struct {
    double row_offset[MAXROWS], x0[MAXTUBES], x1[MAXTUBES];
    cl_rig r;
} rig_in;

static void make_rig(bytes *b, rig_in *g)
{
    memset(g, 0, sizeof *g);
    cl_rig *r = &g->r;
    vec(b, r->origin, -0.2, 0.8, 1.5);
    vec(b, r->axis, 1, 0, 0);
    vec(b, r->across, 0, -1, 0);
    vec(b, r->normal, 0, 0, -1);
    r->kind = whole(b, CL_SOURCE_TUBE, CL_SOURCE_TUBE, CL_SOURCE_LINE + 1);
    r->radius = number(b, 0.02);
    r->luminance = number(b, 1000.0);
    int nrows = whole(b, 2, 0, MAXROWS), ntubes = whole(b, 2, 0, MAXTUBES);
    int rows_ok = nrows >= 0 && nrows <= MAXROWS, tubes_ok = ntubes >= 0 && ntubes <= MAXTUBES;
    for (int k = 0; k < MAXROWS; k++)
        g->row_offset[k] = number(b, 0.3 * k);
    for (int k = 0; k < MAXTUBES; k++) {
        g->x0[k] = number(b, 0.4 * k);
        g->x1[k] = number(b, 0.4 * k + 0.3);
    }
    /* an invalid count with arrays of one element: accepting it would overflow them */
    r->nrows = nrows, r->ntubes = ntubes;
    r->row_offset = rows_ok ? g->row_offset : g->row_offset + MAXROWS - 1;
    r->tube_x0 = tubes_ok ? g->x0 : g->x0 + MAXTUBES - 1;
    r->tube_x1 = tubes_ok ? g->x1 : g->x1 + MAXTUBES - 1;
}

static int valid_side(int32_t n, int32_t aa)
{
    return n >= 1 && n <= MAXSIDE && aa >= 1 && aa <= 3;
}

/* The shading of up to MAXPTS points (on the patch where visibility found them, or read). */
static void shade(bytes *b, const cl_scene *scene, rig_in *rigs, int nrigs, const double *hitP,
                  const double *hitN, const int32_t *hitpatch, int64_t nhits)
{
    char err[256];
    int64_t npts = whole(b, 4, 0, MAXPTS);
    if (npts < 0 || npts > MAXPTS)
        npts = -1;
    double P[3 * MAXPTS], N[3 * MAXPTS], V[3 * MAXPTS], E[MAXPTS], dif[3 * MAXPTS],
        spec[3 * MAXPTS];
    int32_t mat[MAXPTS], self[MAXPTS];
    for (int k = 0; k < MAXPTS; k++) {
        int64_t h = nhits > 0 ? (k * 7919) % nhits : -1;
        int on = h >= 0 && hitpatch[h] >= 0;
        vec(b, P + 3 * k, on ? hitP[3 * h] : 0.25 * k, on ? hitP[3 * h + 1] : 0.5,
            on ? hitP[3 * h + 2] : 0.0);
        vec(b, N + 3 * k, on ? hitN[3 * h] : 0, on ? hitN[3 * h + 1] : 0, on ? hitN[3 * h + 2] : 1);
        vec(b, V + 3 * k, 0, 0, 1);
        mat[k] = whole(b, k % 2, -2, 2);
        self[k] = whole(b, on ? hitpatch[h] : -1, -2, MAXP);
    }
    cl_material mats[2];
    for (int m = 0; m < 2; m++) {
        for (int c = 0; c < 3; c++) {
            mats[m].diffuse[c] = number(b, 0.5);
            mats[m].specular[c] = number(b, 0.3 * m);
        }
        mats[m].exponent = number(b, 20.0);
        mats[m].normalised = whole(b, 1, 0, 1);
    }
    cl_shade_settings set = {.shadows = whole(b, 1, 0, 1), .specular = whole(b, 1, 0, 1),
                             .diffuse_model = whole(b, CL_DIFFUSE_CYLINDER, 0, 2),
                             .threads = 1, .tol = number(b, 1e-2),
                             .penumbra_lines = whole(b, 0, 0, 4)};
    cl_rig rig[2] = {rigs[0].r, rigs[1].r};
    int32_t nrows = 0;
    for (int r = 0; r < nrigs; r++)
        nrows += rig[r].nrows > 0 && rig[r].nrows <= MAXROWS ? rig[r].nrows : 0;
    int32_t group[2 * MAXROWS];
    uint8_t mask[MAXPTS * 3];
    double gE[MAXPTS * 3], gS[MAXPTS * 3];
    for (int k = 0; k < 2 * MAXROWS; k++)
        group[k] = whole(b, k % 3, -1, 3);
    for (int k = 0; k < MAXPTS * 3; k++)
        mask[k] = u8(b) & 1;
    cl_row_groups groups = {.ngroups = 3, .nrows = nrows, .group = group, .mask = mask, .E = gE,
                            .S = gS};
    uint8_t c = u8(b);
    if (c & 2) /* a group count the arrays do not hold: must be refused */
        groups.ngroups = whole(b, 3, -1, CL_MAX_ROW_GROUPS + 1) > 3 ? CL_MAX_ROW_GROUPS + 1 : 0;
    if (c & 4)
        groups.nrows = nrows + 1;
    cl_shade_stats stats;
    cl_progress prog = {0, 0, 0};
    int rc = cl_shade(scene, rig, nrigs, (c & 8) ? NULL : mats, (c & 8) ? 0 : 2, npts, P, N, V,
                      mat, self, &set, E, dif, spec, (c & 1) ? &groups : NULL, &stats, &prog, err,
                      sizeof err);
    if (rc == CL_OK)
        for (int64_t k = 0; k < npts; k++)
            if (!(E[k] >= 0.0) || !isfinite(E[k]) || !isfinite(dif[3 * k]) ||
                !isfinite(spec[3 * k]))
                __builtin_trap(); /* accepted inputs must give finite light */

    double L[3], vis[MAXPTS];
    vec(b, L, 0.5, 0.5, 2.0);
    cl_point_light_visible(scene, npts, P, N, (c & 16) ? NULL : self, L, 1, vis, NULL, err,
                           sizeof err);
}

/* CL_FUZZ_PRINT=1 ./fuzz_clib INPUT prints the scene and camera an input makes (triage). */
static void print_input(const scene_in *s, const cl_camera *c, const cl_visibility_settings *v)
{
    if (!getenv("CL_FUZZ_PRINT"))
        return;
    fprintf(stderr, "npatches %d ncp %lld nfaces %d nloops %d\n", s->d.npatches,
            (long long)s->d.ncp, s->d.nfaces, s->d.nloops);
    for (int p = 0; p < s->d.npatches && p < MAXP; p++) {
        fprintf(stderr, "patch %d: degree %d %d offset %lld face %d domain %g %g %g %g\n", p,
                s->degree[2 * p], s->degree[2 * p + 1], (long long)s->cp_offset[p], s->face[p],
                s->domain[4 * p], s->domain[4 * p + 1], s->domain[4 * p + 2], s->domain[4 * p + 3]);
    }
    for (int64_t k = 0; k < s->d.ncp && k < MAXCP; k++)
        fprintf(stderr, "cp %lld: %.17g %.17g %.17g %.17g\n", (long long)k, s->cp[4 * k],
                s->cp[4 * k + 1], s->cp[4 * k + 2], s->cp[4 * k + 3]);
    fprintf(stderr, "eye %g %g %g forward %g %g %g right %g %g %g up %g %g %g tan %g ortho %d %g "
            "size %d x %d aa %d eps %g\n", c->eye[0], c->eye[1], c->eye[2], c->forward[0],
            c->forward[1], c->forward[2], c->right[0], c->right[1], c->right[2], c->up[0],
            c->up[1], c->up[2], c->tan_half_fov_y, c->ortho, c->ortho_half_height, c->width,
            c->height, v->aa, v->eps_param);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    bytes b = {data, size};
    char err[256];
    static scene_in s;
    make_scene(&b, &s);
    cl_scene *scene = NULL;
    int rc = cl_scene_create(&s.d, &scene, err, sizeof err);
    if (rc != CL_OK && scene)
        __builtin_trap(); /* a failed create leaves no scene */

    cl_camera cam;
    memset(&cam, 0, sizeof cam);
    vec(&b, cam.eye, 0.5, 0.5, 3.0);
    vec(&b, cam.forward, 0, 0, -1);
    vec(&b, cam.right, 1, 0, 0);
    vec(&b, cam.up, 0, -1, 0);
    cam.tan_half_fov_y = number(&b, 0.4);
    cam.ortho = whole(&b, 0, 0, 1);
    cam.ortho_half_height = number(&b, 0.8);
    cam.width = whole(&b, 8, 1, MAXSIDE);
    cam.height = whole(&b, 6, 1, MAXSIDE);
    cl_visibility_settings vset = {.aa = whole(&b, 1, 1, 3), .threads = 1,
                                   .eps_param = number(&b, 0.0)};
    print_input(&s, &cam, &vset);
    int64_t n = valid_side(cam.width, vset.aa) && valid_side(cam.height, vset.aa)
                    ? (int64_t)cam.width * cam.height * vset.aa * vset.aa
                    : 1;
    int32_t *patch = calloc(n, sizeof *patch);
    double *uv = calloc(2 * n, sizeof *uv), *depth = calloc(n, sizeof *depth),
           *pos = calloc(3 * n, sizeof *pos), *nrm = calloc(3 * n, sizeof *nrm),
           *du = calloc(3 * n, sizeof *du), *dv = calloc(3 * n, sizeof *dv);
    cl_visibility_stats vstats;
    cl_hits hits = {patch, uv, depth, pos, nrm, du, dv, &vstats};
    cl_progress prog = {0, 0, 0};
    int64_t nhits = 0;
    if (scene && cl_visibility(scene, &cam, &vset, &hits, &prog, err, sizeof err) == CL_OK)
        nhits = n;

    static rig_in rigs[2];
    make_rig(&b, &rigs[0]);
    make_rig(&b, &rigs[1]);
    int nrigs = whole(&b, 1, 0, 2);
    if (nrigs < 0 || nrigs > 2)
        nrigs = 0;

    /* the per-row entry points, on a point read (on the patch by default) */
    double P[3], N[3], R[3], iv[2 * 8], out[2 * 8];
    vec(&b, P, 0.5, 0.5, 0.0);
    vec(&b, N, 0, 0, 1);
    vec(&b, R, 0, 0, 1);
    int32_t row = whole(&b, 0, -1, MAXROWS), niv = whole(&b, 0, 0, 8);
    int32_t model = whole(&b, CL_DIFFUSE_CYLINDER, 0, 2);
    if (niv < 0 || niv > 8)
        niv = 8;
    for (int k = 0; k < 2 * 8; k++)
        iv[k] = number(&b, 0.05 * k);
    double tol = number(&b, 1e-3), expo = number(&b, 20.0);
    double E = 0.0, I = 0.0;
    if (cl_row_illuminance(&rigs[0].r, row, P, N, niv ? iv : NULL, niv, model, &E, err,
                           sizeof err) == CL_OK && !isfinite(E))
        __builtin_trap();
    if (cl_row_specular(&rigs[0].r, row, P, N, R, expo, whole(&b, 1, 0, 1), niv ? iv : NULL, niv,
                        tol, &I, err, sizeof err) == CL_OK && !isfinite(I))
        __builtin_trap();
    if (scene) {
        int32_t max_iv = whole(&b, 8, 0, 8), k = 0;
        if (max_iv < 0 || max_iv > 8)
            max_iv = 0;
        if (cl_row_visible(scene, &rigs[0].r, row, P, N, whole(&b, -1, -2, MAXP), tol, out,
                           max_iv, &k, err, sizeof err) == CL_OK && (k < 0 || k > max_iv))
            __builtin_trap();
    }
    shade(&b, scene, rigs, nrigs, pos, nrm, patch, nhits);

    free(patch), free(uv), free(depth), free(pos), free(nrm), free(du), free(dv);
    cl_scene_release(scene);
    return 0;
}
