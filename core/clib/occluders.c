/* The per-scene occluder hierarchy for shadows (see occluders.h). */
#include "occluders.h"

#include "bezier.h"
#include "cl_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Memory the hierarchy may take (control points and nodes): a scene with more patches gets fewer
 * levels, down to the patches' roots alone. */
#define OCC_BUDGET_BYTES (256LL << 20)
/* Sub-patches flatter than this (times the scene size) are not split further: below any
 * tolerance's need (the shadow stage treats them as flat). */
#define OCC_FLAT_STOP 1e-9

/* The grid cells of node nd holding local u (or v) in [a, b]: *i0 .. *i1. */
static void cell_span(const cl_occ_node *nd, int along_v, double a, double b, int *i0, int *i1)
{
    double lo = along_v ? nd->v0 : nd->u0, w = (along_v ? nd->v1 : nd->u1) - lo;
    int g = nd->tr_g;
    double fa = floor((a - lo) / w * g), fb = floor((b - lo) / w * g);
    *i0 = fa < 0.0 ? 0 : fa > g - 1 ? g - 1 : (int)fa;
    *i1 = fb < 0.0 ? 0 : fb > g - 1 ? g - 1 : (int)fb;
}

int cl_occ_meets_trim(const cl_scene *s, const cl_occluders *o, const cl_occ_node *nd, int p,
                      double u0, double u1, double v0, double v1)
{
    if (!nd->trimmed)
        return 0;
    const double box[4] = {u0, u1, v0, v1};
    double fb[4];
    cl_trim_face_box(s, p, box, fb);
    int i0, i1, j0, j1;
    cell_span(nd, 0, u0, u1, &i0, &i1);
    cell_span(nd, 1, v0, v1, &j0, &j1);
    for (int i = i0; i <= i1; i++)
        for (int j = j0; j <= j1; j++) {
            const cl_occ_cell *c = o->tr_cell + nd->tr_cell + i * nd->tr_g + j;
            const int32_t *e = o->tr_edge + 2 * c->off;
            for (int k = 0; k < c->n; k++)
                if (cl_trim_edge_meets_box(s->loop_uv + 2 * e[2 * k],
                                           s->loop_uv + 2 * e[2 * k + 1], fb))
                    return 1;
        }
    return 0;
}

int cl_occ_in_trim(const cl_scene *s, const cl_occluders *o, const cl_occ_node *nd, int p,
                   double u, double v)
{
    if (!nd->trimmed)
        return 1;
    int i, j, unused;
    cell_span(nd, 0, u, u, &i, &unused);
    cell_span(nd, 1, v, v, &j, &unused);
    const cl_occ_cell *c = o->tr_cell + nd->tr_cell + i * nd->tr_g + j;
    double q[2];
    cl_trim_face_point(s, p, u, v, q);
    return cl_trim_inside_from(s, o->tr_edge + 2 * c->off, c->n, c->ref, c->inside, q);
}

void cl_occ_corners(const double *cp, int du, int dv, double C[4][3])
{
    const int corner[4] = {0, du * (dv + 1), du * (dv + 1) + dv, dv};
    for (int k = 0; k < 4; k++)
        for (int m = 0; m < 3; m++)
            C[k][m] = cp[4 * corner[k] + m] / cp[4 * corner[k] + 3];
}

double cl_occ_twist(const double C[4][3])
{
    double tw = 0.0;
    for (int m = 0; m < 3; m++) {
        double t = 0.25 * (C[0][m] - C[1][m] + C[2][m] - C[3][m]);
        tw += t * t;
    }
    return sqrt(tw);
}

/* The largest squared distance of a control point from the corners' bilinear patch at its
 * Greville point; the scan, from the middle of the net (where the distances are largest; the
 * corners' are 0), stops once it is above `stop` (INFINITY: never), returning that distance. */
static double greville_deviation(const double *cp, int du, int dv, const double C[4][3],
                                 double stop)
{
    double dev = 0.0;
    for (int a = 0; a <= du; a++)
        for (int b = 0; b <= dv; b++) {
            int i = (a + du / 2) % (du + 1), j = (b + dv / 2) % (dv + 1);
            const double *h = cp + 4 * (i * (dv + 1) + j);
            double su = (double)i / du, sv = (double)j / dv, dd = 0.0, iw = 1.0 / h[3];
            for (int m = 0; m < 3; m++) {
                double b = (1 - su) * (1 - sv) * C[0][m] + su * (1 - sv) * C[1][m] +
                           su * sv * C[2][m] + (1 - su) * sv * C[3][m];
                dd += (h[m] * iw - b) * (h[m] * iw - b);
            }
            dev = fmax(dev, dd);
            if (dev > stop)
                return dev;
        }
    return dev;
}

double cl_occ_flatness(const double *cp, int du, int dv, const double C[4][3])
{
    return sqrt(greville_deviation(cp, du, dv, C, INFINITY)) + cl_occ_twist(C);
}

/* The scan of the control points stops at the first whose distance alone makes the flatness
 * exceed the bound by more than its rounding: from dev > (bound - twist + 1e-9 bound)^2 (each
 * rounded, relative errors of a few 1e-16), sqrt(dev) + twist > bound (1 + 0.9e-9) and so does
 * its rounded value. Otherwise the flatness is cl_occ_flatness's, its operations the same. */
int cl_occ_flat_within(const double *cp, int du, int dv, const double C[4][3], double bound)
{
    double tw = cl_occ_twist(C);
    if (!(tw <= bound))
        return 0;
    double stop = INFINITY;
    if (bound >= 0x1p-960 && bound <= 0x1p400) {
        double r = bound - tw + 1e-9 * bound;
        stop = r * r;
    }
    double dev = greville_deviation(cp, du, dv, C, stop);
    return !(dev > stop) && sqrt(dev) + tw <= bound;
}

void cl_occluders_free(cl_occluders *o)
{
    if (!o)
        return;
    free(o->root), free(o->node), free(o->cp), free(o->tr_cell), free(o->tr_edge);
    free(o);
}

typedef struct {
    cl_occ_node *node;
    int64_t nnodes, cap_nodes;
    double *cp;
    int64_t ncp, cap_cp;
    cl_occ_cell *tr_cell;  /* the trimmed nodes' grids */
    int64_t ncell, cap_cell;
    int32_t *tr_edge;      /* their cells' edges */
    int64_t ntr, cap_tr;
    int32_t *scratch;      /* a face's edges meeting a node's box, then one cell's (2 per edge
                            * of its loops each) */
} builder;

/* Cells per side of a trimmed node's grid: about 4 edges per cell where they spread evenly. */
#define OCC_TRIM_EDGES_PER_CELL 4
#define OCC_TRIM_GRID_MAX 16

/* The growing array a (used entries of `size` bytes, *cap allocated) with room for n more: a
 * itself, or moved, or NULL when out of memory (a is then still valid). */
static void *reserve(void *a, int64_t used, int64_t *cap, int64_t n, size_t size)
{
    if (used + n <= *cap)
        return a;
    int64_t c = *cap ? 2 * *cap : 4096;
    while (c < used + n)
        c *= 2;
    void *q = realloc(a, (size_t)c * size);
    if (q)
        *cap = c;
    return q;
}

/* The grid of trimmed node nd (its ne edges in the builder's scratch): each cell's edges among
 * the node's, its reference point and that point's status, found from the node's own reference
 * point (whose status the whole loops give) across the node's edges alone. */
static int trim_grid(builder *b, const cl_scene *s, int p, cl_occ_node *nd, int ne)
{
    int g = (int)ceil(sqrt((double)ne / OCC_TRIM_EDGES_PER_CELL));
    g = g < 1 ? 1 : g > OCC_TRIM_GRID_MAX ? OCC_TRIM_GRID_MAX : g;
    void *q = reserve(b->tr_cell, b->ncell, &b->cap_cell, (int64_t)g * g, sizeof *b->tr_cell);
    if (!q)
        return CL_ERR_NOMEM;
    b->tr_cell = q;
    const double box[4] = {nd->u0, nd->u1, nd->v0, nd->v1};
    double nref[2], local[2];
    cl_trim_reference(s, p, box, b->scratch, ne, local, nref);
    int ninside = cl_scene_in_trim(s, p, local[0], local[1]);
    int32_t *mine = b->scratch + 2 * (int64_t)ne;
    nd->tr_g = g, nd->tr_cell = b->ncell;
    double du = (nd->u1 - nd->u0) / g, dv = (nd->v1 - nd->v0) / g;
    for (int i = 0; i < g; i++)
        for (int j = 0; j < g; j++) {
            const double cb[4] = {nd->u0 + i * du, i + 1 < g ? nd->u0 + (i + 1) * du : nd->u1,
                                  nd->v0 + j * dv, j + 1 < g ? nd->v0 + (j + 1) * dv : nd->v1};
            int m = cl_trim_edges_in_box(s, p, cb, b->scratch, ne, mine);
            if (!(q = reserve(b->tr_edge, 2 * b->ntr, &b->cap_tr, 2 * (int64_t)m,
                              sizeof *b->tr_edge)))
                return CL_ERR_NOMEM;
            b->tr_edge = q;
            cl_occ_cell *c = b->tr_cell + b->ncell++;
            cl_trim_reference(s, p, cb, mine, m, local, c->ref);
            c->inside = cl_trim_inside_from(s, b->scratch, ne, nref, ninside, c->ref);
            c->n = m, c->off = b->ntr;
            memcpy(b->tr_edge + 2 * b->ntr, mine, 2 * (size_t)m * sizeof(int32_t));
            b->ntr += m;
        }
    return CL_OK;
}

/* Appends a node for the part of patch p (control points root) and returns its index, or -1 when
 * the part is wholly trimmed away, -2 when out of memory. */
static int64_t add_node(builder *b, const cl_scene *s, int p, const double *root, int level,
                        double u0, double u1, double v0, double v1)
{
    int du = s->degree[2 * p], dv = s->degree[2 * p + 1];
    int64_t n = (int64_t)(du + 1) * (dv + 1);
    const double box[4] = {u0, u1, v0, v1};
    int ne = cl_trim_edges_in_box(s, p, box, NULL, 0, b->scratch);
    if (ne == 0 && !cl_scene_in_trim(s, p, 0.5 * (u0 + u1), 0.5 * (v0 + v1)))
        return -1;
    void *q;
    if (!(q = reserve(b->node, b->nnodes, &b->cap_nodes, 1, sizeof *b->node)))
        return -2;
    b->node = q;
    if (!(q = reserve(b->cp, b->ncp, &b->cap_cp, n, 4 * sizeof(double))))
        return -2;
    b->cp = q;
    double *cp = b->cp + 4 * b->ncp;
    cl_bez_sub_patch(root, du, dv, u0, u1, v0, v1, cp);
    cl_occ_node *nd = b->node + b->nnodes;
    memset(nd, 0, sizeof *nd);
    cl_bez_bounds(cp, du, dv, nd->lo, nd->hi);
    cl_occ_corners(cp, du, dv, nd->C);
    nd->flat = cl_occ_flatness(cp, du, dv, nd->C);
    double eu[3], ev[3], *C0 = nd->C[0], *C1 = nd->C[1], *C2 = nd->C[2], *C3 = nd->C[3];
    for (int m = 0; m < 3; m++)
        eu[m] = C1[m] - C0[m] + C2[m] - C3[m], ev[m] = C3[m] - C0[m] + C2[m] - C1[m];
    double nq[3] = {eu[1] * ev[2] - eu[2] * ev[1], eu[2] * ev[0] - eu[0] * ev[2],
                    eu[0] * ev[1] - eu[1] * ev[0]};
    double ln = sqrt(nq[0] * nq[0] + nq[1] * nq[1] + nq[2] * nq[2]);
    for (int m = 0; m < 3 && ln > 0.0 && isfinite(ln); m++)
        nd->n[m] = nq[m] / ln;
    nd->u0 = u0, nd->u1 = u1, nd->v0 = v0, nd->v1 = v1;
    nd->cp = b->ncp, nd->level = level, nd->trimmed = ne > 0;
    b->ncp += n;
    if (ne > 0 && trim_grid(b, s, p, nd, ne) != CL_OK)
        return -2;
    return b->nnodes++;
}

int cl_occluders_build(const cl_scene *s, cl_occluders **out)
{
    *out = NULL;
    cl_occluders *o = calloc(1, sizeof *o);
    if (!o)
        return CL_ERR_NOMEM;
    o->npatches = s->npatches;
    o->root = malloc(sizeof(int32_t) * (s->npatches ? s->npatches : 1));
    if (!o->root) {
        cl_occluders_free(o);
        return CL_ERR_NOMEM;
    }
    /* the deepest level the budget allows for every patch split fully */
    int levels = CL_OCC_MAX_LEVEL;
    for (; levels > 0; levels--) {
        double bytes = 0.0, nodes = (pow(4.0, levels + 1) - 1.0) / 3.0;
        for (int p = 0; p < s->npatches; p++)
            bytes += nodes * (sizeof(cl_occ_node) +
                              32.0 * (s->degree[2 * p] + 1) * (s->degree[2 * p + 1] + 1));
        if (bytes <= (double)OCC_BUDGET_BYTES)
            break;
    }
    double stop = OCC_FLAT_STOP * s->size;
    builder b = {0};
    int rc = CL_OK, most = 1;
    for (int p = 0; p < s->npatches; p++)
        most = cl_trim_face_edges(s, p) > most ? cl_trim_face_edges(s, p) : most;
    if (!(b.scratch = malloc(4 * sizeof(int32_t) * (size_t)most))) {
        cl_occluders_free(o);
        return CL_ERR_NOMEM;
    }
    for (int p = 0; p < s->npatches && rc == CL_OK; p++) {
        const double *root = cl_patch_cp(s, p);
        int64_t first = add_node(&b, s, p, root, 0, 0.0, 1.0, 0.0, 1.0);
        if (first == -2 || first > INT32_MAX) {
            rc = CL_ERR_NOMEM;
            break;
        }
        o->root[p] = (int32_t)first;
        /* breadth first: the nodes from `first` on are this patch's, children appended in order */
        for (int64_t k = first; k >= 0 && k < b.nnodes && rc == CL_OK; k++) {
            cl_occ_node nd = b.node[k];
            if (nd.level >= levels || nd.flat <= stop)
                continue;
            double um = 0.5 * (nd.u0 + nd.u1), vm = 0.5 * (nd.v0 + nd.v1);
            double part[4][4] = {{nd.u0, um, nd.v0, vm}, {um, nd.u1, nd.v0, vm},
                                 {um, nd.u1, vm, nd.v1}, {nd.u0, um, vm, nd.v1}};
            int64_t child = b.nnodes;
            int nchild = 0;
            for (int q = 0; q < 4; q++) {
                int64_t c = add_node(&b, s, p, root, nd.level + 1, part[q][0], part[q][1],
                                     part[q][2], part[q][3]);
                if (c == -2 || c > INT32_MAX) {
                    rc = CL_ERR_NOMEM;
                    break;
                }
                nchild += c >= 0;
            }
            b.node[k].child = (int32_t)child, b.node[k].nchild = nchild;
        }
    }
    free(b.scratch);
    o->node = b.node, o->nnodes = b.nnodes, o->cp = b.cp;
    o->tr_cell = b.tr_cell, o->tr_edge = b.tr_edge;
    if (rc != CL_OK) {
        cl_occluders_free(o);
        return rc;
    }
    *out = o;
    return CL_OK;
}
