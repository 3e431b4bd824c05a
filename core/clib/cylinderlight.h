/*
 * CylinderLight C library: the public API (the only header Python sees).
 *
 * Nishita, Takita and Nakamae, "A Shading Model of Parallel Cylindrical Light Sources".
 * Equation numbers in comments are the paper's.
 *
 * Conventions (Embree-like):
 *  - Plain C11, no Python.h; loaded with ctypes (core/cylinderlight/_clib.py, the one binding), so
 *    one binary serves every FreeCAD Python. The library exports exactly the functions marked
 *    CL_API here (built with -fvisibility=hidden; tests/clib/test_clib_boundary.py checks the
 *    list).
 *  - Every entry point (cl_version and cl_scene_release aside) validates its arguments and
 *    returns CL_OK or a negative CL_ERR_* code; on error it writes a one-line message into err
 *    (if err != NULL, at most errlen bytes, NUL ended). Results go to out-parameters; no value
 *    (NaN or other) doubles as an error. A refused argument leaves the outputs untouched; after
 *    any other error status (a worker's, a cancel) they are not valid. Nothing aborts, nothing
 *    writes outside the arrays it was given.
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

/* The exported functions (every other symbol of the library is hidden). */
#if defined(__GNUC__)
#define CL_API __attribute__((visibility("default")))
#else
#define CL_API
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

CL_API int cl_scene_create(const cl_scene_desc *desc, cl_scene **out, char *err, int errlen);
CL_API void cl_scene_release(cl_scene *scene);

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

CL_API int cl_visibility(const cl_scene *scene, const cl_camera *cam,
                         const cl_visibility_settings *set, cl_hits *out, cl_progress *progress,
                         char *err, int errlen);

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
#define CL_DIFFUSE_STRIP 1    /* the paper's thin rectangle through the axis rotated to face P
                               * (eq. (2)) */

/* Illuminance (lux) at P with normal N (non-zero, any length) from the parts [iv[2k], iv[2k+1]]
 * (k < niv, axis coordinate x, sorted, disjoint, inside the row's tubes) of row `row` of the rig:
 * eq. (1)-(2), the tube clipped at P's tangent plane, written to *E. Pass iv = NULL to mean the
 * whole tubes (no shadow). Every model is in closed form (diffuse.c), so there is no tolerance:
 * *E is exact to rounding. *E = 0 for P on or behind the C-plane or (CL_SOURCE_TUBE) within r
 * of the row's axis line. Returns CL_OK, CL_ERR_ARG or CL_ERR_LIMIT (the rig's sizes, or a light
 * beyond the range of doubles: a rig's luminance times its size too large). */
CL_API int cl_row_illuminance(const cl_rig *rig, int32_t row, const double P[3],
                              const double N[3], const double *iv, int32_t niv, int32_t model,
                              double *E, char *err, int errlen);

/* Specular (sec. 6, eq. (7)-(10)): *I = integral over the same visible parts of the row of
 * L * lobe(theta) dOmega, lobe = cos^n(theta) * (normalised ? (n+1)/(2 pi) : 1), theta the
 * angle between the mirror direction R (non-zero) and the direction to the lamp point; only the
 * part of the tube in front of P's tangent plane (normal N, non-zero) counts. n in [0, 1e12],
 * tol in (0, 0.5]: |*I - exact| <= tol * exact + tol^2 * M (M the largest value the row could
 * give, specular.h). Returns CL_OK, CL_ERR_ARG or CL_ERR_LIMIT (as cl_row_illuminance's). */
CL_API int cl_row_specular(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                           const double R[3], double n, int32_t normalised, const double *iv,
                           int32_t niv, double tol, double *I, char *err, int errlen);

/* Shadows (sec. 5): the parts of row `row` visible from P (normal N, non-zero), not hidden by any
 * patch of the scene, as sorted disjoint intervals of the axis coordinate written to iv_out
 * (2*max_iv doubles), their number to *niv. self_patch (or -1) is the patch P lies on: it does
 * not shadow P near P (no acne). tol > 0: the accuracy of the interval ends relative to the
 * shortest tube. Returns CL_OK, CL_ERR_ARG, or CL_ERR_LIMIT when more than max_iv intervals are
 * visible (then iv_out holds the first max_iv). */
CL_API int cl_row_visible(const cl_scene *scene, const cl_rig *rig, int32_t row,
                          const double P[3], const double N[3], int32_t self_patch, double tol,
                          double *iv_out, int32_t max_iv, int32_t *niv, char *err, int errlen);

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
    int64_t specular_points;    /* points with a specular material whose term was asked for */
    int64_t specular_rows;      /* rows inside the specular cone (eq. (10)) */
    int64_t specular_rows_skipped; /* rows outside it (both: where the term was asked for) */
    int64_t shadow_lines;       /* lines across the tubes' widths tested for shadows */
    int64_t rows_refined;       /* rows shaded again with a finer visibility: their error estimate
                                   was large against the light at P (seen through narrow gaps) */
    int64_t tracked_lines;      /* lines across the widths whose parts were taken from their
                                   neighbours' ends (end tracking, penumbra.h), not tested */
    int64_t rows_tested;        /* rows whose lines were tested (shaded again by a refinement:
                                   counted again, as the other counts below) */
    int64_t row_candidates;     /* the patches their lines walked (each row's candidates,
                                   cl_row_candidates, or every patch where eq. (4)'s were too
                                   many to list), summed over those rows */
    int64_t line_nodes;         /* sub-patches the tested lines examined (their control points
                                   looked at: the shadow stage's unit of work) */
    int64_t rows_bisected;      /* rows whose adaptive mean across the width (penumbra_lines 0)
                                   tested more than three lines (its light changes across the
                                   width: most often a step, an occluder's edge along the tubes) */
    int64_t bisected_lines;     /* the lines those rows tested */
    /* how the examinations of line_nodes ended (the rest lay outside a line's wedge, on one side
     * of its plane or next to P, or waited when the whole line was found hidden): */
    int64_t line_splits;        /* split further, by Bezier clipping or halving (refinements) */
    int64_t line_leaves;        /* settled as leaves: their crossings' chords hide their part */
    int64_t line_hidden;        /* nothing they could hide was still open (the part hidden
                                   already culled them) */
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
    const double *other_E; /* npoints: the illuminance (>= 0) of the rows of the groups not
                              marked there, as far as the caller knows it (interpolated or shaded
                              before), weighed with the marked rows' light as the light at the
                              point (shade.c, shade_point); NULL: none. cl_shade_image sets its
                              own from coherence's values */
} cl_row_groups;

/* For point k: position P[3k..], unit normal N[3k..] (facing the viewer, or the receiver side),
 * view direction V[3k..] (unit, from P toward the eye; ignored when no specular), material index
 * mat[k] (or -1: only illuminance), self patch[k] (or -1).
 * Writes E[k] (lux, shadows included when set->shadows), diffuse_out[3k..] and specular_out[3k..]
 * (radiance, cd/m^2); diffuse_out/specular_out may be NULL. stats may be NULL. groups may be NULL
 * (every row, no split); otherwise only the marked groups are shaded, E and the radiances are their
 * sum, and groups->E/S receive each group's part (0 for groups not marked). A point whose light
 * overflows the range of doubles (a rig's luminance times its size too large) is CL_ERR_LIMIT. */
CL_API int cl_shade(const cl_scene *scene, const cl_rig *rigs, int32_t nrigs,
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
CL_API int cl_point_light_visible(const cl_scene *scene, int64_t npoints, const double *P,
                                  const double *N, const int32_t *self_patch, const double L[3],
                                  int32_t threads, double *visible, cl_progress *progress,
                                  char *err, int errlen);

/* ---------------------------------------------------------------------------------------------
 * Image-space coherence (coherence.c): shade a subset of an image's samples exactly and interpolate
 * the rest biquadratically where an error test at twelve points per cell says the interpolant is
 * within tol (|exact| + 1e-3 M) of the light of all groups, M the largest value on the coarsest
 * lattice; each group of values (of lamp rows) refined on its own, never across a change of
 * surface. An error estimate, not a bound; cell 1 shades every sample.
 * ------------------------------------------------------------------------------------------- */
#define CL_COHERENCE_MAX_CELL 256

typedef struct {
    int32_t height, width;    /* the sample grid, row-major */
    int32_t groups, channels; /* values per sample: groups x channels (<= CL_MAX_ROW_GROUPS x 4) */
    const int32_t *surface;   /* height*width: the surface each sample sees (-1: none, value 0) */
    int32_t nmeasures, quantities; /* the error test watches, at sample s, measure[index[s]] */
    const int32_t *measure_index;  /* height*width, each in [0, nmeasures) */
    const double *measure;    /* nmeasures x quantities (<= 4) x channels: times each group's
                                 values (linear, so interpolating values interpolates them) */
    double tol;               /* in (0, 1) */
    int32_t cell;             /* the coarsest cells' side in samples, 1..CL_COHERENCE_MAX_CELL */
    int32_t threads;          /* the error test's (0: all cores) */
} cl_coherence_grid;

/* Where the exact shading went: (sample, group) pairs shaded for the lattice, for the level whose
 * largest cell side is s (pairs_by_side[s]) and for samples the quadtree missed (none). */
typedef struct {
    int64_t samples_shaded;       /* samples that see a surface with at least one group exact */
    int64_t samples_interpolated; /* samples that see a surface with every group interpolated */
    int64_t pairs_shaded, pairs_hit; /* exact (sample, group) pairs, and all of those seen */
    int64_t cells;                /* accepted (cell, group) pairs */
    int64_t pairs_lattice, pairs_missing;
    int64_t pairs_by_side[CL_COHERENCE_MAX_CELL + 1];
} cl_coherence_counts;

/* The caller's exact shading: the values (n x groups x channels) at samples (ys[i], xs[i]) for
 * the groups mask[i * groups + g] set (each sample once per call, each pair once in all). On the
 * call out holds zeros for the groups asked for, and for the others their values where they are
 * known (shaded, or interpolated within the tolerance), else zeros: the rest of the light there,
 * which the shading may weigh its own tolerance against. Only the groups asked for are read back.
 * It may add to progress->done the pairs it has shaded as it goes (the library sets done and total
 * again after the call: pairs shaded that were open over those plus the pairs still open; a call
 * for pairs interpolated already, nodes of a cell on an edge its neighbour filled, gets a progress
 * of its own with total 0, not to be shown) and should stop soon when progress->cancel is set. Returns CL_OK or a negative CL_ERR_* (its message written to the
 * err given to cl_coherence). */
typedef int (*cl_coherence_shade)(void *ctx, int64_t n, const int32_t *ys, const int32_t *xs,
                                  const uint8_t *mask, double *out, cl_progress *progress);

/* Refine the grid: writes vals (height x width x groups x channels, float, zeroed by the caller:
 * where no surface is seen it stays 0) and counts. Returns
 * CL_OK, CL_ERR_ARG, CL_ERR_LIMIT, CL_ERR_NOMEM, CL_ERR_CANCELLED or the shading's error. */
CL_API int cl_coherence(const cl_coherence_grid *grid, cl_coherence_shade shade, void *ctx,
                        float *vals, cl_coherence_counts *counts, cl_progress *progress,
                        char *err, int errlen);

/* The samples of an image (a cl_visibility pass) to shade: per sample the patch seen (-1: none),
 * position and unit normal (3 each); per patch its material (or -1) and the surface coherence
 * must not interpolate across; extra_E (per sample, or NULL): illuminance of other lights (point
 * lights) added to the rows' light and its radiance; aa: samples per pixel side (height and width
 * are multiples of it). */
typedef struct {
    int32_t height, width, aa;
    const int32_t *patch;
    const double *position, *normal;
    int32_t npatches;
    const int32_t *patch_material, *patch_surface;
    const double *extra_E;
} cl_image_samples;

/* Shade every sample of an image by image-space coherence (cl_coherence, cell `cell`, the rows in
 * groups->ngroups groups by groups->group; its mask, E and S are not read; with set->shadows 0 and
 * set->specular 1, and groups->ngroups at most CL_MAX_ROW_GROUPS / 2, each group's diffuse and
 * specular terms are refined apart, as two groups of coherence, which counts their pairs apart),
 * the view direction of
 * each from cam (toward the eye; -forward for an orthographic camera), and combine them into
 * pixels (the box filter of the multi-scanning): per pixel ((height / aa) x (width / aa)) E, the
 * mean illuminance (lux) of its samples that see a surface (NaN where none does), and diffuse and
 * specular, the mean radiance (3 each: rho / pi E and k0 S, 0 where no surface) of all its samples.
 * stats may be NULL. Returns as cl_shade and cl_coherence. */
CL_API int cl_shade_image(const cl_scene *scene, const cl_rig *rigs, int32_t nrigs,
                          const cl_material *mats, int32_t nmats, const cl_camera *cam,
                          const cl_image_samples *img, const cl_shade_settings *set,
                          const cl_row_groups *groups, int32_t cell, double *E, double *diffuse,
                          double *specular, cl_coherence_counts *counts, cl_shade_stats *stats,
                          cl_progress *progress, char *err, int errlen);

/* Version string of the library, for reports. */
CL_API const char *cl_version(void);


/* ---------------------------------------------------------------------------------------------
 * Probes: internal stages exposed for the tests and the benchmarks (tests/, bench/), so that each
 * stage can be checked against its own reference and timed alone. Not part of the rendering API:
 * their arguments may change with the stages. They follow the conventions above (status and
 * message, results in out-parameters), but run on the caller's thread, whose stack must hold the
 * stage's frames (up to about 1 MB); the entry points above run their stages on the library's
 * own workers, whatever the caller's stack.
 * ------------------------------------------------------------------------------------------- */

/* Methods cl_probe_row_specular may use for a lamp polygon (a bit set; cl_row_specular allows
 * all; specular.c describes them). */
#define CL_SPEC_ARVO 1        /* closed form, integer n <= CL_SPEC_ARVO_MAX (Arvo 1995) */
#define CL_SPEC_ASYMPTOTIC 2  /* large n: half-space masses of the lobe, Laplace expansion */
#define CL_SPEC_CONTOUR 4     /* any n: contour integral, exact across, quadrature along edges */
#define CL_SPEC_ALL 7
#define CL_SPEC_NO_CONE 8     /* do not skip tubes outside the cone of eq. (10) (benchmark only) */
#define CL_SPEC_STRIP 16      /* CL_SOURCE_TUBE as the paper's strip through the axis facing P
                               * (CL_DIFFUSE_STRIP's lamp) instead of the true cylinder */
#define CL_SPEC_ARVO_MAX 64

/* What a specular call did (added to, never reset: the caller zeroes it). */
typedef struct {
    int64_t polygons;     /* lamp polygons integrated */
    int64_t by_arvo, by_asymptotic, by_contour;
    int64_t tubes_skipped;/* tubes outside the cone of eq. (10) */
    int64_t evals;        /* integrand evaluations of the contour quadrature */
    int64_t fine_arcs;    /* closed-form polygons whose end arcs needed more than the few chords */
} cl_specular_stats;

/* cl_row_specular with a choice of methods (CL_SPEC_* bits; the contour method is always allowed)
 * and statistics (stats may be NULL). */
CL_API int cl_probe_row_specular(const cl_rig *rig, int32_t row, const double P[3],
                                 const double N[3], const double R[3], double n,
                                 int32_t normalised, const double *iv, int32_t niv, double tol,
                                 int32_t methods, cl_specular_stats *stats, double *I, char *err,
                                 int errlen);

/* eq. (10) for one row: *inside = 1 when some tube of the row may lie inside the cone about R
 * holding all but tol^2/2 of the normalised lobe, 0 when cl_row_specular gives exactly 0. */
CL_API int cl_probe_row_in_specular_cone(const cl_rig *rig, int32_t row, const double P[3],
                                         const double R[3], double n, double tol,
                                         int32_t *inside, char *err, int errlen);

/* eq. (10) across the rows: *any = 1 and range = the row offsets that may meet that cone, or
 * *any = 0 when no row can (specular.h). */
CL_API int cl_probe_specular_row_range(const cl_rig *rig, const double P[3], const double R[3],
                                       double n, double tol, double range[2], int32_t *any,
                                       char *err, int errlen);

/* The specular stage as cl_shade runs it, for npts points (P, N, R: 3 each) and every row of one
 * rig, unshadowed, in one thread: row_test 0: no cone test, 1: eq. (10) per row, 2: first the
 * rows' offset range per point, then the per-row test; then cl_probe_row_specular with `methods`
 * (methods < 0: not called, the cone tests alone). out[k]: point k's sum over the rows
 * (normalised lobe); *visited: (point, row) pairs integrated; *cpu_s: the thread's CPU time. */
CL_API int cl_probe_specular_stage(const cl_rig *rig, int64_t npts, const double *P,
                                   const double *N, const double *R, double n, double tol,
                                   int32_t methods, int32_t row_test, double *out,
                                   cl_specular_stats *stats, int64_t *visited, double *cpu_s,
                                   char *err, int errlen);

/* eq. (4): the patches that may shadow P from the rig (the pyramid of P over the C-plane and the
 * tangent plane), up to max_cand of them in cand, their number in *ncand (CL_ERR_LIMIT: more). */
CL_API int cl_probe_shadow_candidates(const cl_scene *scene, const cl_rig *rig,
                                      const double P[3], const double N[3], int32_t *cand,
                                      int32_t max_cand, int32_t *ncand, char *err, int errlen);

/* cl_row_visible for the row's axis moved by dy*across + dz*normal (the penumbra's lines across
 * the width), optionally testing only the ncand patches cand, by the shadow method `method`
 * (CL_SHADOW_PENCIL or CL_SHADOW_CLIP); *nodes: Bezier-clipping nodes visited (NULL: not
 * counted). */
CL_API int cl_probe_line_visible(const cl_scene *scene, const cl_rig *rig, int32_t row,
                                 double dy, double dz, const double P[3], const double N[3],
                                 int32_t self_patch, double tol, const int32_t *cand,
                                 int32_t ncand, double *iv_out, int32_t max_iv, int32_t *niv,
                                 int64_t *nodes, int32_t method, char *err, int errlen);

/* The lines at offsets t[0..nlines-1] across the width of row `row` seen from P (each on the
 * span of cl_probe_penumbra_span, along its direction u), in that order, as cl_shade takes the
 * lines of one (point, row) pair with the pencil method: each walks from where the previous one
 * stopped (the pair's sector, shadow.h), the candidates those of cl_probe_shadow_candidates.
 * reuse 0: each line examines every sub-patch afresh instead of reading what the pair's earlier
 * lines found about it (the reference of that reuse: the same answers). Line k's visible parts
 * go to iv_out + 2 max_iv k, their count to niv[k]. */
CL_API int cl_probe_pair_visible(const cl_scene *scene, const cl_rig *rig, int32_t row,
                                 const double P[3], const double N[3], int32_t self_patch,
                                 double tol, const double *t, int32_t nlines, int32_t reuse,
                                 double *iv_out, int32_t max_iv, int32_t *niv, char *err,
                                 int errlen);

/* Does every line across the width of row `row` that P sees (cl_probe_penumbra_span) see every
 * tube whole, as shown by the boxes of the candidates (cl_probe_shadow_candidates) against the
 * pyramid of P over the lines, and by the bounds of the parts about P of its own patch self_patch
 * (-1: none) (shadow.h, cl_row_candidates)? *clear 1: yes, so cl_shade takes the row's unshadowed
 * light without a line; 0: not shown (a candidate's box reaches the pyramid, a tube crosses P's
 * tangent plane, or P sees none of the width). */
CL_API int cl_probe_row_clear(const cl_scene *scene, const cl_rig *rig, int32_t row,
                              const double P[3], const double N[3], int32_t self_patch,
                              int32_t *clear, char *err, int errlen);

/* The span of offsets across the width of row `row` that P sees (penumbra.h): direction u
 * (across, normal) and range t in front of P's tangent plane; *seen = 0 when all of the width is
 * behind that plane. */
CL_API int cl_probe_penumbra_span(const cl_rig *rig, int32_t row, const double P[3],
                                  const double N[3], double u[2], double t[2], int32_t *seen,
                                  char *err, int errlen);

/* The adaptive mean over [t[0], t[1]] of a line's light (two components) across a tube's width
 * (penumbra.h), from `panels` panels to the tolerance tol relative to scale. A negative return of
 * light stops the mean and is returned. */
typedef int (*cl_probe_line_light)(void *ctx, double t, double out[2]);
CL_API int cl_probe_penumbra_mean(cl_probe_line_light light, void *ctx, const double t[2],
                                  int32_t panels, double tol, const double scale[2],
                                  double out[2], char *err, int errlen);

/* The rational Bezier patch algebra (bezier.h) on homogeneous control points cp
 * ((du+1) x (dv+1) x 4, degrees 1..CL_MAX_DEGREE): the Euclidean point and its partial
 * derivatives (Pu, Pv may be NULL) at (u, v); the unit normal (the limit at a collapsed edge);
 * the sub-patch over [u0, u1] x [v0, v1] written to out (may be cp). */
CL_API int cl_probe_bez_eval(const double *cp, int32_t du, int32_t dv, double u, double v,
                             double P[3], double Pu[3], double Pv[3], char *err, int errlen);
CL_API int cl_probe_bez_normal(const double *cp, int32_t du, int32_t dv, double u, double v,
                               double N[3], char *err, int errlen);
CL_API int cl_probe_bez_sub_patch(const double *cp, int32_t du, int32_t dv, double u0, double u1,
                                  double v0, double v1, double *out, char *err, int errlen);

/* Is the patch-local point (u, v) of patch `patch` on its face (inside its trims)? *inside. By
 * the whole loops (by_occluders 0), or as the shadow stage tells it (1): from the trim grid of
 * the leaf of the occluder hierarchy holding (u, v) (0 where that part is trimmed away). */
CL_API int cl_probe_scene_in_trim(const cl_scene *scene, int32_t patch, double u, double v,
                                  int32_t by_occluders, int32_t *inside, char *err, int errlen);

#ifdef __cplusplus
}
#endif
#endif
