/* Internal definitions shared by the library's modules (not part of the public API). */
#ifndef CL_INTERNAL_H
#define CL_INTERNAL_H

#include "cylinderlight.h"

#include <stdatomic.h>
#include <stdio.h>

struct cl_scene {
    int32_t npatches;
    int32_t *degree;      /* 2 per patch */
    int64_t *cp_offset;   /* per patch, in control points */
    int64_t ncp;
    double *cp;           /* homogeneous, 4 per control point */
    double *domain;       /* 4 per patch */
    int32_t *face;        /* per patch, -1 untrimmed */
    int32_t nfaces;
    int32_t *face_loop_offset;
    int32_t nloops;
    int32_t *loop_vertex_offset;
    double *loop_uv;
    double *lo, *hi;      /* 3 per patch: bounds of the Euclidean control points */
    double scene_lo[3], scene_hi[3];
    double size;          /* diagonal of the scene's bounds (model units), > 0 */
    struct cl_occluders *occ; /* the shadow stage's hierarchy of sub-patches (occluders.h) */
};

/* Control points of patch p. */
static inline const double *cl_patch_cp(const cl_scene *s, int p)
{
    return s->cp + 4 * s->cp_offset[p];
}

/* Is the patch-local point (s, t) of patch p on its face (inside its trims)? */
int cl_scene_in_trim(const cl_scene *s, int p, double u, double v);

/* Trims against parameter boxes (trim.c). An edge of a trim loop is the pair of its vertices'
 * indices into loop_uv. */
/* Does the segment p0-p1 meet the closed box (u0, u1, v0, v1)? */
int cl_trim_edge_meets_box(const double *p0, const double *p1, const double box[4]);
/* The part box = (u0, u1, v0, v1) of patch p's local square in its face's parameters (fbox);
 * returns the face (-1: untrimmed). */
int cl_trim_face_box(const cl_scene *s, int p, const double box[4], double fbox[4]);
/* The patch-local point (u, v) of patch p in its face's parameters (q), as cl_trim_face_box maps
 * a box's corners. */
void cl_trim_face_point(const cl_scene *s, int p, double u, double v, double q[2]);
/* The edges of patch p's face meeting the local box, from the nin edges `in` (a superset, found for
 * a box holding this one) or, if in is NULL, from all the face's edges (at most
 * cl_trim_face_edges): written to out (2 per edge), their number returned. */
int cl_trim_edges_in_box(const cl_scene *s, int p, const double box[4], const int32_t *in, int nin,
                         int32_t *out);
/* The number of edges of patch p's face's loops (0 untrimmed). */
int cl_trim_face_edges(const cl_scene *s, int p);
/* A point of the local box, off the n edges meeting it (farther than 1e-9 of the box's diagonal
 * from each, if one of a few tried is), written patch-local to local and in face parameters to
 * face: a start for cl_trim_inside_from, whose status a point on an edge would not tell. */
void cl_trim_reference(const cl_scene *s, int p, const double box[4], const int32_t *edge, int n,
                       double local[2], double face[2]);
/* Is the face point q inside the trims, given a point r whose status is r_inside and the n edges
 * (edge, 2 each) meeting a box that holds both r and q? Agrees with cl_scene_in_trim but for
 * points within rounding of an edge. */
int cl_trim_inside_from(const cl_scene *s, const int32_t *edge, int n, const double r[2],
                        int r_inside, const double q[2]);

/* Formats an error message into err (if any) and returns code. */
int cl_fail(char *err, int errlen, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* The first error of the workers of a parallel entry point (first wins, with its message): set
 * from any thread, read after cl_parallel_for has joined them. */
typedef struct {
    atomic_int code;   /* CL_OK until an error is recorded */
    char msg[256];     /* its message, written by the thread that recorded it */
} cl_first_error;

/* Records code (< 0) and its message unless an error was recorded before. */
void cl_first_error_set(cl_first_error *e, int code, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* CL_OK, or the recorded error with its message copied into err. */
int cl_first_error_report(cl_first_error *e, char *err, int errlen);

/* Threads: runs fn(arg, k) for k = 0..n-1 shared among `threads` workers (0 = all cores), taking
 * work items from a shared counter so uneven items balance, each worker a thread of its own with
 * a stack the library sizes (the caller's thread only waits). Stops taking items once
 * progress->cancel is set. Returns CL_OK, CL_ERR_CANCELLED or CL_ERR_NOMEM (no worker could be
 * started: nothing was done). */
int cl_parallel_for(int64_t n, int threads, void (*fn)(void *arg, int64_t k), void *arg,
                    cl_progress *progress);

/* Rig validation (rig.c), shared by every entry point that reads a cl_rig: a finite orthonormal
 * frame (normal = axis x across, to 1e-6), a known kind, radius > 0, luminance >= 0, at most
 * CL_MAX_RIG_COUNT rows and tubes, the arrays present, tubes with x0 < x1 in increasing order, not
 * overlapping; row >= 0: that row exists and its offset is finite, row < 0: every row's offset
 * is. Returns CL_OK, CL_ERR_ARG or CL_ERR_LIMIT (message in err, if any, without the rig's
 * index). */
#define CL_MAX_RIG_COUNT 100000
int cl_rig_check(const cl_rig *rig, int row, char *err, int errlen);

/* The largest coordinate a control point may have (the loader's bounds.MAX_COORD_M): products of
 * three differences of coordinates (the clipping's distances to a plane) stay finite. Beyond it
 * the scanline ran for seconds per pixel (tests/fuzz/regressions). */
#define CL_MAX_COORD 1e15
/* The largest ratio of a patch's weights (CAD's rational patches stay within 1e-3..1e3): with
 * 1e15 beside 1 the clipping took 6-17 s for an 8 x 6 image (tests/fuzz/regressions). */
#define CL_MAX_WEIGHT_RATIO 1e12
/* Argument checks of the per-row entry points (rows.c), shared with the probes (probe.c): each
 * returns CL_OK, or the error code with a message naming the argument. */
/* row >= 0 of a valid rig (cl_rig_check), P present and finite. */
int cl_check_row(const cl_rig *rig, int32_t row, const double P[3], char *err, int errlen);
/* The same, and N present, finite and non-zero. */
int cl_check_row_point(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                       char *err, int errlen);
/* niv >= 0 intervals, present, finite, in increasing order. */
int cl_check_intervals(const double *iv, int32_t niv, char *err, int errlen);
/* A mirror direction R (finite, non-zero), a Phong exponent n in [0, 1e12], tol in (0, 0.5]. */
int cl_check_lobe(const double R[3], double n, double tol, char *err, int errlen);
/* All of cl_row_specular's arguments (I: its result pointer). */
int cl_check_specular(const cl_rig *rig, int32_t row, const double P[3], const double N[3],
                      const double R[3], double n, const double *iv, int32_t niv, double tol,
                      const double *I, char *err, int errlen);
/* cl_row_visible's scene, row, point, self patch and tolerance. */
int cl_check_shadow_point(const cl_scene *scene, const cl_rig *rig, int32_t row,
                          const double P[3], const double N[3], int32_t self_patch, double tol,
                          char *err, int errlen);
/* The status of a shadow stage's result n (intervals, or a negative code), its count to *niv. */
int cl_visible_status(int32_t n, int32_t max_iv, int32_t *niv, char *err, int errlen);

#endif
