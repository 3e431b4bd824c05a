/*
 * The per-scene occluder hierarchy for shadows (paper sec. 5), built once in cl_scene_create,
 * independent of the shaded point: each patch is split (de Casteljau, uniformly in u and v) into a
 * quadtree of sub-patches, every node keeping its control points, bounds, corners, flatness and
 * whether a trim curve crosses it. Sub-patches wholly trimmed away are left out (they cast no
 * shadow). The shadow stage walks it per (point, line) instead of re-subdividing each patch from
 * its root for every point. Read-only after the build, so any number of threads may share it.
 */
#ifndef CL_OCCLUDERS_H
#define CL_OCCLUDERS_H

#include <stdint.h>

#define CL_OCC_MAX_LEVEL 2 /* quadtree levels below a patch's root (at most 4^2 leaves) */

typedef struct {
    double lo[3], hi[3];   /* bounds of the Euclidean control points (the sub-patch lies inside) */
    double C[4][3];        /* corners (u,v) = (0,0), (1,0), (1,1), (0,1) of the sub-patch */
    double flat;           /* the surface lies within this of the corners' bilinear patch */
    double n[3];           /* unit normal of the corners' quadrilateral (0 if degenerate) */
    double u0, u1, v0, v1; /* its part of the patch's local parameter square */
    int64_t cp;            /* its homogeneous control points: cl_occluders.cp + 4 * cp */
    int32_t child, nchild; /* children node indices child .. child + nchild - 1 (0: a leaf) */
    int32_t level;         /* 0 at the patch's root */
    int32_t trimmed;       /* 1: a trim curve crosses it (0: wholly on its face) */
    /* its part of the face's trims (trimmed nodes): a grid of tr_g x tr_g cells over its
     * parameter box (cl_occluders.tr_cell + tr_cell, row by row in u), each with the few loop
     * edges meeting it, so that a point or a box of the node is tested against those alone */
    int32_t tr_g;
    int64_t tr_cell;
} cl_occ_node;

/* A cell of a trimmed node's grid: its n loop edges (cl_occluders.tr_edge + 2 * off, the pairs of
 * vertex indices of cl_scene.loop_uv) and a point of it off them (face parameters) with its status
 * (on the face or not), from which a point of the cell is tested (cl_trim_inside_from). */
typedef struct {
    int64_t off;
    int32_t n, inside;
    double ref[2];
} cl_occ_cell;

typedef struct cl_occluders {
    int32_t npatches;
    int32_t *root;     /* per patch: its root node, or -1 when the whole patch is trimmed away */
    cl_occ_node *node;
    int64_t nnodes;
    double *cp;
    cl_occ_cell *tr_cell; /* the trimmed nodes' grids */
    int32_t *tr_edge;     /* their cells' edge lists (2 vertex indices per edge) */
} cl_occluders;

struct cl_scene;

/* Builds the hierarchy of the scene's patches (scene fields other than occ must be set).
 * Returns CL_OK or CL_ERR_NOMEM (then *out is NULL). */
int cl_occluders_build(const struct cl_scene *s, cl_occluders **out);
void cl_occluders_free(cl_occluders *o);

/* Does the part [u0,u1] x [v0,v1] of patch p's local parameters, inside the box of its node nd,
 * meet one of its face's trim curves? If not, it lies wholly on its face or wholly off it. Only
 * the edges of nd's grid cells that the part overlaps are tested (the others miss it). */
int cl_occ_meets_trim(const struct cl_scene *s, const cl_occluders *o, const cl_occ_node *nd,
                      int p, double u0, double u1, double v0, double v1);

/* Is the point (u, v) of patch p's local parameters, inside the box of its node nd, on its face?
 * An untrimmed node lies wholly on its face (nodes wholly off it are not kept); a trimmed one's
 * point is tested against the edges of its grid cell from the cell's reference point. */
int cl_occ_in_trim(const struct cl_scene *s, const cl_occluders *o, const cl_occ_node *nd, int p,
                   double u, double v);

/* The corners (u,v) = (0,0), (1,0), (1,1), (0,1) of a sub-patch (Euclidean), from its control
 * points. */
void cl_occ_corners(const double *cp, int du, int dv, double C[4][3]);

/* The twist of the corners' bilinear patch: its largest distance from a plane, a lower bound of
 * cl_occ_flatness (so a cheap early "not flat"). */
double cl_occ_twist(const double C[4][3]);

/* The flatness bound of a sub-patch from its control points and corners C: the largest distance
 * of a control point from the corners' bilinear patch at its Greville point, plus the twist, so
 * the surface lies within it of the bilinear patch. */
double cl_occ_flatness(const double *cp, int du, int dv, const double C[4][3]);

/* cl_occ_twist(C) <= bound && cl_occ_flatness(cp, du, dv, C) <= bound (the same answer), which
 * most sub-patches fail at one of their first control points: the scan stops there. */
int cl_occ_flat_within(const double *cp, int du, int dv, const double C[4][3], double bound);

#endif
