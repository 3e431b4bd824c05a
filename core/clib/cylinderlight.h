/*
 * CylinderLight C library: the public API (the only header Python sees).
 *
 * Nishita, Takita and Nakamae, "A Shading Model of Parallel Cylindrical Light Sources".
 * Equation numbers in comments are the paper's.
 *
 * Conventions (Embree-like):
 *  - Plain C99, no Python.h; loaded with ctypes, so one binary serves every FreeCAD Python.
 *  - Every entry point validates its arguments and returns CL_OK or a negative CL_ERR_* code; on
 *    error it writes a one-line message into err (if err != NULL, at most errlen bytes, NUL ended).
 *    Nothing aborts, nothing writes outside the arrays it was given.
 *  - All arrays are caller-owned, contiguous, float64 unless stated (int32 for ints).
 *  - Long calls take a cl_progress*: they add to `done` as work finishes (out of `total`, set by the
 *    callee) and return CL_ERR_CANCELLED soon after the caller sets `cancel` to non-zero.
 */
#ifndef CYLINDERLIGHT_H
#define CYLINDERLIGHT_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define CL_OK 0
#define CL_ERR_ARG (-1)       /* a NULL pointer, a size out of range, a non-finite value */
#define CL_ERR_NOMEM (-2)     /* allocation failed */
#define CL_ERR_CANCELLED (-3) /* the caller set progress->cancel */
#define CL_ERR_LIMIT (-4)     /* a size the library refuses (absurd resolution, degree, count) */

/* Limits the library enforces (and reports as CL_ERR_LIMIT). */
#define CL_MAX_DEGREE 32
#define CL_MAX_PATCHES 10000000
#define CL_MAX_SAMPLES_SIDE 65536

typedef struct {
    volatile int64_t done;  /* work units finished (written by the library) */
    volatile int64_t total; /* work units in all (written by the library at start) */
    volatile int32_t cancel;/* set non-zero by the caller to stop */
} cl_progress;

/* ---------------------------------------------------------------------------------------------
 * Scene: rational Bezier patches (homogeneous control points) with trims.
 * Patch p has degrees du = degree[2p], dv = degree[2p+1]; its control point P[i][j]
 * (i = 0..du along u, j = 0..dv along v) is cp[4*(cp_offset[p] + i*(dv+1) + j) + 0..3]
 * = (w x, w y, w z, w), w > 0.
 * The patch's local parameters (s, t) in [0,1]^2 map to its face's parameters
 * u = domain[4p+0] + s*(domain[4p+1]-domain[4p+0]), v = domain[4p+2] + t*(domain[4p+3]-domain[4p+2]).
 * Trims: face f = face[p] (or -1: untrimmed) owns the loops face_loop_offset[f] ..
 * face_loop_offset[f+1]-1; loop k is the closed polyline of (u, v) vertices
 * loop_uv[2*loop_vertex_offset[k]] .. loop_uv[2*loop_vertex_offset[k+1]-1] (last vertex not repeated).
 * A face point is on the face when it is inside an odd number of its loops (even-odd rule).
 * ------------------------------------------------------------------------------------------- */
typedef struct {
    int32_t npatches;
    const int32_t *degree;        /* 2*npatches */
    const int64_t *cp_offset;     /* npatches */
    int64_t ncp;                  /* number of control points in cp */
    const double *cp;             /* 4*ncp */
    const double *domain;         /* 4*npatches */
    const int32_t *face;          /* npatches, -1 = untrimmed */
    int32_t nfaces;
    const int32_t *face_loop_offset;   /* nfaces+1 (may be NULL when nfaces == 0) */
    int32_t nloops;
    const int32_t *loop_vertex_offset; /* nloops+1 */
    const double *loop_uv;        /* 2*loop_vertex_offset[nloops] */
} cl_scene_desc;

typedef struct cl_scene cl_scene; /* opaque: copies of the arrays, bounds, hulls, bins */

int cl_scene_create(const cl_scene_desc *desc, cl_scene **out, char *err, int errlen);
void cl_scene_release(cl_scene *scene);

/* ---------------------------------------------------------------------------------------------
 * Camera and visibility (scanline hidden-surface removal with Bezier clipping).
 * Sample (sx, sy), sx = 0..width*aa-1, sy = 0..height*aa-1, sits at the image point
 * ((sx+0.5)/aa, (sy+0.5)/aa) in pixel units, (0,0) the top-left corner of the image.
 * ------------------------------------------------------------------------------------------- */
typedef struct {
    double eye[3];
    double forward[3];  /* unit, toward the target */
    double right[3];    /* unit, image +x */
    double up[3];       /* unit, image -y (row 0 is the top) */
    double tan_half_fov_y; /* perspective: tan(fov_y/2) */
    int32_t ortho;      /* non-zero: orthographic, half height of the view = ortho_half_height */
    double ortho_half_height;
    int32_t width, height; /* pixels */
} cl_camera;

/* Per-sample outputs, each an array of nsamples = width*aa*height*aa entries (row-major, sy then sx);
 * patch and uv and depth are required, the others may be NULL. patch = -1 where no surface. */
typedef struct {
    int32_t *patch;
    double *uv;       /* 2 per sample: patch-local (s, t) in [0,1] */
    double *depth;    /* distance from the eye along the ray; +inf where no surface */
    double *position; /* 3 per sample */
    double *normal;   /* 3 per sample: unit shading normal, flipped toward the eye */
    double *dpdu;     /* 3 per sample: dP/ds (patch-local) */
    double *dpdv;     /* 3 per sample: dP/dt */
    struct cl_visibility_stats *stats; /* may be NULL: counts of the work done (below) */
} cl_hits;

/* What the visibility pass did, to tell where its time goes. Pieces: the sub-patches the patches
 * are cut into, at most a few samples across on the image; a piece of a trimmed face whose
 * parameter box no trim edge meets lies wholly on the face (its hits need no trim test) or wholly
 * off it (left out). */
typedef struct cl_visibility_stats {
    int64_t pieces;           /* pieces on the image (kept) */
    int64_t pieces_off_face;  /* pieces left out: wholly trimmed away */
    int64_t pieces_on_trim;   /* pieces a trim edge meets: their hits are tested */
    int64_t line_entries;     /* (sub-scanline, piece) pairs: the piece's hull meets the scan plane */
    int64_t samples;
    int64_t clips;            /* (sample, piece) pairs clipped (Newton or Bezier clipping) */
    int64_t clip_rounds;      /* rounds of those clippings */
    int64_t trim_tests;       /* points tested against their face's trims */
    int64_t trim_edges;       /* trim edges those tests visited */
    int64_t trim_rejects;     /* points found off their face (the search went on) */
} cl_visibility_stats;

typedef struct {
    int32_t aa;          /* samples per pixel side, >= 1 */
    int32_t threads;     /* 0 = all cores */
    double eps_param;    /* Bezier clipping stops when a parameter range is below this (default 1e-10) */
} cl_visibility_settings;

int cl_visibility(const cl_scene *scene, const cl_camera *cam, const cl_visibility_settings *set,
                  cl_hits *out, cl_progress *progress, char *err, int errlen);

/* ---------------------------------------------------------------------------------------------
 * Lamp rigs (the C-plane with parallel tubes), paper sec. 2.
 * Row r's axis is the line origin + row_offset[r]*across + x*axis; tube k of every row covers
 * x in [tube_x0[k], tube_x1[k]]. axis and across are orthogonal unit vectors and normal = axis x
 * across (to 1e-6; every entry point refuses another frame) is the emitting side.
 * ------------------------------------------------------------------------------------------- */
#define CL_SOURCE_TUBE 0   /* cylinder of diameter 2*radius */
#define CL_SOURCE_FLAT 1   /* flat strips of width 2*radius in the C-plane, facing normal */
#define CL_SOURCE_LINE 2   /* linear source (zero width): luminance*2*radius per unit length */

typedef struct {
    double origin[3], axis[3], across[3], normal[3];
    int32_t kind;          /* CL_SOURCE_* */
    double radius;         /* half the diameter (or strip width) */
    double luminance;      /* cd/m^2 */
    int32_t nrows;
    const double *row_offset;  /* nrows */
    int32_t ntubes;            /* tubes per row */
    const double *tube_x0, *tube_x1; /* ntubes each, increasing, not overlapping */
} cl_rig;

/* Diffuse model of a tube for cl_row_illuminance. */
#define CL_DIFFUSE_CYLINDER 0 /* exact silhouette of the true cylinder (beyond the paper) */
#define CL_DIFFUSE_STRIP 1    /* the paper's thin rectangle through the axis rotated to face P (eq. 2) */

/* Illuminance (lux) at P with unit normal N from the parts [iv[2k], iv[2k+1]] (k < niv, axis
 * coordinate x, sorted, disjoint, inside the row's tubes) of row `row` of the rig: eq. (1)-(2), the
 * tube clipped at P's tangent plane. Pass iv = NULL to mean the whole tubes (no shadow).
 * tol is the relative error allowed where the model itself is approximated.
 * Returns 0 for P on or behind the C-plane or (CL_SOURCE_TUBE) within r of the row's axis line,
 * NaN only for invalid arguments. */
double cl_row_illuminance(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                          const double *iv, int32_t niv, int32_t model, double tol);

/* Specular (sec. 6, eq. 7-10): integral over the same visible parts of the row of
 * L * lobe(theta) dOmega, lobe = cos^n(theta) * (normalised ? (n+1)/(2 pi) : 1),
 * theta the angle between the unit mirror direction R and the direction to the lamp point;
 * only the part of the tube in front of P's tangent plane (normal N) counts. */
double cl_row_specular(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                       const double R[3], double n, int32_t normalised,
                       const double *iv, int32_t niv, double tol);

/* Shadows (sec. 5): the parts of row `row` visible from P (not hidden by any patch of the scene),
 * as sorted disjoint intervals of the axis coordinate written to iv_out (2*max_iv doubles).
 * Returns the number of intervals (>= 0), or a negative CL_ERR_* (CL_ERR_LIMIT if more than max_iv).
 * self_patch (or -1) is the patch P lies on: it does not shadow P near P (no acne). */
int32_t cl_row_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, const double P[3],
                       const double N[3], int32_t self_patch, double tol,
                       double *iv_out, int32_t max_iv);

/* ---------------------------------------------------------------------------------------------
 * Shading of many points (threads inside): illuminance, diffuse and specular radiance.
 * ------------------------------------------------------------------------------------------- */
typedef struct {
    double diffuse[3];   /* rho per channel */
    double specular[3];  /* k0 per channel */
    double exponent;     /* Phong n */
    int32_t normalised;  /* 1: scene format lobe (n+1)/(2 pi); 0: the paper's */
} cl_material;

/* The shadow stage's methods (render.shadow_method): both find the visible parts to the same
 * tolerance; "clip" is the reference. */
enum { CL_SHADOW_PENCIL = 0, CL_SHADOW_CLIP = 1 };

typedef struct {
    int32_t shadows;       /* 0: no occlusion tests */
    int32_t specular;      /* 0: skip the specular term */
    int32_t diffuse_model; /* CL_DIFFUSE_* */
    int32_t threads;       /* 0 = all cores */
    double tol;            /* the tolerance knob: relative error of each sample's shading */
    int32_t penumbra_lines;/* 0: the light averaged across each tube's width adaptively, to tol;
                              n > 0: n fixed linear sources across it (the paper's remedy for
                              penumbra stripes, sec. 5) */
    int32_t shadow_method; /* CL_SHADOW_PENCIL (0, the default) or CL_SHADOW_CLIP (the
                              reference): how the shadow stage orders its work (shadow.h) */
} cl_shade_settings;

/* Counts of what was left out (pruning), for the report. */
typedef struct {
    int64_t points;             /* points shaded */
    int64_t row_pairs;          /* (point, row) pairs considered */
    int64_t rows_behind;        /* rows skipped: behind the tangent plane or the rig's back side */
    int64_t rows_unshadowed;    /* rows whose tubes were wholly visible (shadow test passed) */
    int64_t rows_shadowed;      /* rows partly or wholly hidden by patches */
    int64_t specular_points;    /* points with a specular material */
    int64_t specular_rows;      /* rows inside the specular cone (eq. 10) */
    int64_t specular_rows_skipped; /* rows outside it */
    int64_t shadow_lines;       /* lines across the tubes' widths tested for shadows */
    int64_t rows_refined;       /* rows shaded again with a finer visibility: their error estimate
                                   was large against the light at P (seen through narrow gaps) */
} cl_shade_stats;

/* The light of each row kept apart, for image-space coherence per row (the caller interpolates
 * each group of rows where it is smooth and shades only the groups that are not): the rows of all
 * rigs, numbered rig after rig, fall into ngroups groups; per point, only the groups marked are
 * shaded, and each group's light is written separately. */
#define CL_MAX_ROW_GROUPS 64
typedef struct {
    int32_t ngroups;       /* 1..CL_MAX_ROW_GROUPS */
    int32_t nrows;         /* rows of all rigs: the length of group */
    const int32_t *group;  /* row -> its group in [0, ngroups) */
    const uint8_t *mask;   /* npoints x ngroups: nonzero = shade the group there; NULL: all */
    double *E;             /* npoints x ngroups: the group's illuminance (lux), or NULL */
    double *S;             /* npoints x ngroups: its specular lobe integral per unit k0, or NULL */
} cl_row_groups;

/* For point k: position P[3k..], unit normal N[3k..] (facing the viewer, or the receiver side),
 * view direction V[3k..] (unit, from P toward the eye; ignored when no specular), material index
 * mat[k] (or -1: only illuminance), self patch[k] (or -1).
 * Writes E[k] (lux, shadows included when set->shadows), diffuse_out[3k..] and specular_out[3k..]
 * (radiance, cd/m^2); diffuse_out/specular_out may be NULL. stats may be NULL. groups may be NULL
 * (every row, no split); otherwise only the marked groups are shaded, E and the radiances are their
 * sum, and groups->E/S receive each group's part (0 for groups not marked). */
int cl_shade(const cl_scene *scene, const cl_rig *rigs, int32_t nrigs,
             const cl_material *mats, int32_t nmats, int64_t npoints,
             const double *P, const double *N, const double *V, const int32_t *mat,
             const int32_t *self_patch, const cl_shade_settings *set,
             double *E, double *diffuse_out, double *specular_out,
             const cl_row_groups *groups, cl_shade_stats *stats,
             cl_progress *progress, char *err, int errlen);

/* Shadows of a point light at L (the paper's Fig. 9b comparison): visible[k] = 1 when the segment
 * from P[3k..] (unit normal N[3k..], on patch self_patch[k] or -1; self_patch may be NULL) to L is
 * unobstructed by the scene's patches, 0 when it is blocked or L is behind P's tangent plane, a
 * fraction only where an occluder's edge passes within a millionth of the scene size of the line
 * of sight (the tubes' shadow stage on a tube shrunk to a point). threads 0: all cores. */
int cl_point_light_visible(const cl_scene *scene, int64_t npoints, const double *P,
                           const double *N, const int32_t *self_patch, const double L[3],
                           int32_t threads, double *visible, cl_progress *progress, char *err,
                           int errlen);

/* Image-space coherence (coherence.py): the error test of ncells cells (x0, y0, x1, y1, corners
 * inclusive, more than 2 x 2 samples) whose nodes and test points are shaded in vals (H x W x G x
 * C, float). The quantities tested at sample s are measure[index[s]] (K x C, M of them) times each
 * group's values; top (K) is M of the lattice. For each cell, the groups open[n][g] are tested
 * (same[n]: the cell sees one surface) and ok[n][g] says which may be interpolated; budget[n] (in
 * units of the whole budget) is lowered by what they use (coherence._choose). threads 0: all
 * cores. Returns CL_OK, CL_ERR_ARG (nothing written) or CL_ERR_LIMIT (G > CL_MAX_ROW_GROUPS, C or
 * K > 4). */
int cl_coherence_judge(const float *vals, int32_t H, int32_t W, int32_t G, int32_t C,
                       const int32_t *index, int32_t M, int32_t K, const double *measure,
                       double tol, const double *top, int64_t ncells, const int32_t *cells,
                       const uint8_t *same, const uint8_t *open, double *budget, uint8_t *ok,
                       int32_t threads, char *err, int errlen);

/* Image-space coherence (coherence.py): the samples of accepted cells interpolated biquadratically
 * from each cell's nine nodes (corners, side midpoints, centre; linear along a side too short for a
 * midpoint). vals: H x W x G x C (float), done and filled: H x W x G; cells: ncells x (x0, y0, x1,
 * y1) with corners inclusive; ok: ncells x G, the groups accepted in each cell. For every sample of
 * a cell and accepted group not done (shaded exactly), the value is written and filled set; the
 * nodes must be done; *nfilled is the number of (sample, group) pairs filled that were not before.
 * Cells are taken in order. Returns CL_OK, CL_ERR_ARG (nothing written) or CL_ERR_LIMIT (more than
 * CL_MAX_ROW_GROUPS * 4 values per sample). */
int cl_coherence_fill(float *vals, int32_t H, int32_t W, int32_t G, int32_t C,
                      const uint8_t *done, uint8_t *filled, int64_t ncells,
                      const int32_t *cells, const uint8_t *ok, int64_t *nfilled, char *err,
                      int errlen);

/* The groups of coherence's values summed: out[k][c] = sum over g of vals[k][g][c] (n samples of
 * G groups of C channels; in double, the groups in order). Returns CL_OK or CL_ERR_ARG. */
int cl_coherence_sum(const float *vals, int64_t n, int32_t G, int32_t C, double *out, char *err,
                     int errlen);

/* Version string of the library, for reports. */
const char *cl_version(void);

#ifdef __cplusplus
}
#endif
#endif
