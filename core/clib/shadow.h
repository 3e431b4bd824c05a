/*
 * Shadows (paper sec. 5), internal stages behind cl_row_visible, for callers that want the
 * hierarchy across rows (cl_shade) or the penumbra option (several linear sources per tube).
 */
#ifndef CL_SHADOW_H
#define CL_SHADOW_H

#include "cylinderlight.h"

/* Stage 1, once per (point, rig): the patches whose bounds meet the pyramid of apex P over the
 * rig's C-plane rectangle (eq. (4)), between P and the C-plane and in front of P's tangent plane.
 * Writes their indices to cand (capacity max_cand) and returns their count, CL_ERR_LIMIT if more
 * than max_cand, or CL_ERR_ARG. A point behind the rig gets 0 candidates. They come in the order
 * they are best tested in: the largest seen from P first (up to 1024 of them; more stay in patch
 * order), so that small occluders in a big one's shadow cost no clipping. */
int32_t cl_shadow_candidates(const cl_scene *scene, const cl_rig *rig, const double P[3],
                             const double N[3], int32_t *cand, int32_t max_cand);

/* Stages 2-3: the parts of the line  origin + (row_offset[row] + dy)*across + dz*normal + x*axis
 * (x inside the row's tubes) visible from P, as in cl_row_visible. dy = dz = 0 is the row's
 * axis; other offsets give the extra linear sources of the penumbra option (the paper suggests
 * splitting a tube across its width, sec. 5). cand/ncand: the patches to test (from
 * cl_shadow_candidates, tested in their order, P's own patch last), or cand = NULL to test every
 * patch (the pyramid test and the candidates' order are then done here, so both give the same
 * answer). nodes (may be NULL) receives the number of sub-patches whose control points were
 * examined: 0 means the bounding boxes of the patches and of their stored sub-patches (the
 * hierarchy) settled the line without clipping. */
int32_t cl_line_visible(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                        double dz, const double P[3], const double N[3], int32_t self_patch,
                        double tol, const int32_t *cand, int32_t ncand, double *iv_out,
                        int32_t max_iv, int64_t *nodes);

/* P's parameters on its own patch (where the self-shadow walk splits it) and the bounds of the
 * parts it splits into, found by the first line that needs them and reused by the others of the
 * same point and patch: every row and penumbra line of a point asks the same question. state 0:
 * not known yet (set it so before the first call for a point); the fields are filled in by
 * cl_line_visible_hint. */
typedef struct {
    double u0, u1, v0, v1; /* its part of the patch's parameters, P at one corner */
    double lo[3], hi[3];   /* bounds of its control points */
    double hmax;           /* their greatest height above P's tangent plane (its margin included) */
    double sine;           /* the greatest elevation sine from P of its hull (1: no bound) */
} cl_self_quarter;

/* The levels of the chain about P on its own patch (cl_self_hint.chain). */
#define CL_SELF_LEVELS 12

typedef struct {
    double P[3];
    int32_t patch, state; /* state 1: found at uv, -1: P is not on the patch */
    double uv[2];
    /* the parts of the patch around P (up to 4), whose bounds depend on P only: tested against
     * each line before their control points are (0: not found yet) */
    int32_t nq;
    cl_self_quarter q[4];
    /* the chain about P (cl_row_candidates), found as rows ask for it: level k of part i holds
     * the four halves (in u and v) of the part about P of level k - 1 (part i itself at k = 0),
     * the one P is a corner of first; levels[i] levels of it are found */
    int32_t levels[4];
    cl_self_quarter chain[4][CL_SELF_LEVELS][4];
    /* the planes every line of P and one rig shares (the pyramid of eq. (4) with the tangent
     * plane, X, Z and Z > 0 of the C-plane system) and the C-plane's distance, found by the
     * first line of the point and rig (frame_rig NULL: not yet) */
    const cl_rig *frame_rig;
    double frame_P[3], frame_N[3], frame_z0, frame[9][4];
} cl_self_hint;

/* Prepares a hint for a point: nothing known yet (the chain is left as it is, unread). */
void cl_self_hint_init(cl_self_hint *hint);

/* The sector of a (point, row) pair. The lines across the row's width (offsets t in [t0, t1]
 * along u, cl_penumbra_span) are all parallel to the axis, so their scan planes through P are
 * members of one pencil, about the line through P along the axis, and fill the thin wedge between
 * the planes of the lines at t0 and t1 (half a degree for a 26 mm tube 1.5 m away). Every point
 * that can hide a part of any of those lines lies in that wedge. So the lines of a pair clip
 * the candidates to the wedge rather than to their own scan plane (what clipping drops then
 * hides nothing from any of them), and each line starts where the previous one stopped: the
 * sub-patches its walk ended on (examined, split no further, for whatever reason: settled, hidden
 * already, on one side of its plane) together cover every candidate's part in the wedge, and the
 * next line walks from them instead of from the candidates' roots, splitting further only where
 * its own plane needs it (the refinement about the silhouettes that the previous line did is
 * mostly what the next one needs too). Sub-patches whose projection from P is already short (a
 * few tol_x) are refined by each line with its own plane, below the sector's: there the lines
 * need different things (their own ends), and the wedge's strips bound a crossing more loosely
 * than a band about the line's plane. A sub-patch: its patch, its part [u0, u1] x [v0, v1] of the
 * patch's parameters, the range of the scan planes it meets, its walk depth, its stored node (tn,
 * or -1: clipped from the stored node base). */
typedef struct {
    double u0, u1, v0, v1;
    double smin, smax; /* the slopes Y / Z of its control points (-inf, inf: not known) */
    int32_t depth, tn, base, pos; /* pos: its patch's position among the candidates */
    int32_t keep; /* where its values that no line changes start in the pool (-1: not kept) */
} cl_sector_node;

#define CL_SECTOR_NODES 512 /* sub-patches kept (more: the pair's next lines start afresh) */
/* The pool of the values of the sector's sub-patches that are the same for every line of the
 * pair (their control points, corners, each control point's X, Z and height above P's tangent
 * plane; shadow.c's record_keep): found by the first line that examines one, read by the others.
 * A bicubic sub-patch takes 66 doubles, or 142 when clipped from a stored one, one of degree
 * 6 x 10 308 or 630; more than the pool holds (256 KB) are found by each line again. */
#define CL_SECTOR_POOL 32768

typedef struct {
    int32_t state; /* 0: no line yet, 1: kept, -1: not usable (each line walks on its own) */
    /* 1 (cl_shadow_sector_init): each line reads what an earlier one found about a sub-patch that
     * is the same for every line (the pool below), and a sub-patch deferred by the pencil method
     * is decided from its first examination; 0: each line examines every sub-patch afresh, the
     * reference of that reuse (the same answers, bit for bit) */
    int32_t reuse;
    double u[2], t[2]; /* the pair's lines: offsets t[0] .. t[1] along u (cl_penumbra_span) */
    /* the point, row and candidates it holds for (a line of another pair does not use it) */
    const cl_rig *rig;
    int32_t row, self_patch, ncand;
    const int32_t *cand;
    double P[3], N[3];
    double rlo, rhi;     /* the slopes Y / Z of the lines' scan planes (C-plane system) */
    double slab[2][4];   /* the wedge: both planes' functions >= 0 inside */
    int32_t n, nnext;    /* where the last line stopped (in the candidates' order), and the
                          * line being walked */
    cl_sector_node node[CL_SECTOR_NODES], next[CL_SECTOR_NODES];
    int32_t npool; /* doubles of the pool in use */
    double pool[CL_SECTOR_POOL];
} cl_shadow_sector;

/* Prepares a sector for the lines at offsets t[0] .. t[1] along u of one (point, row) pair. */
void cl_shadow_sector_init(cl_shadow_sector *sec, const double u[2], const double t[2]);

/* The shadow stage's tolerance along the axis for tolerance tol: tol (at most 0.5) times the
 * rig's shortest tube. Ends of visible parts are found to it, and gaps up to half of it closed. */
double cl_shadow_tol_x(const cl_rig *rig, double tol);

/* What one line's walk did: the sub-patches it examined (their control points looked at, as
 * cl_line_visible's nodes), and how the examinations ended: split further (by Bezier clipping or
 * halving: the refinements), settled as leaves (their chords in the hidden part), or found with
 * nothing still open that they could hide (the part hidden already: the inner union culled them).
 * The rest lay outside the line's wedge, on one side of its plane or next to P, or waited (deferred)
 * when the whole line was found hidden. */
typedef struct {
    int64_t examined, split, leaf, hidden;
} cl_walk_counts;

/* to += from, count by count. */
static inline void cl_walk_counts_add(cl_walk_counts *to, const cl_walk_counts *from)
{
    to->examined += from->examined, to->split += from->split;
    to->leaf += from->leaf, to->hidden += from->hidden;
}

/* cl_line_visible with a self hint (NULL: none); the same answers. closed (may be NULL) receives
 * the length of the gaps the tolerance closed (between occluded parts less than half of tol_x
 * apart, and visible parts up to that long: what the visible parts leave out that P may see) and
 * the widest of them. sector (may be NULL; the pencil method with candidates only): the pair's
 * sector (cl_shadow_sector_init), which the line walks from and leaves for the next; a line
 * outside it (its offsets not on the sector's span, another point, row or candidates) walks on
 * its own. The answers stay within the tolerance of those without it. counts (may be NULL): what
 * the walk did. */
int32_t cl_line_visible_hint(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                             double dz, const double P[3], const double N[3], int32_t self_patch,
                             double tol, const int32_t *cand, int32_t ncand, double *iv_out,
                             int32_t max_iv, cl_walk_counts *counts, cl_self_hint *hint,
                             double closed[2], int32_t method, cl_shadow_sector *sector);

/* The candidates (cl_shadow_candidates' cand[0..ncand-1], in their order) that may hide a part of
 * a line at offsets t[0] .. t[1] along u across row `row` (cl_penumbra_span) from P: those whose
 * box meets the pyramid of apex P over the strip of those lines, in front of P's tangent plane
 * (everything that hides a part of a line lies in the triangle of P and the line). P's own patch
 * self_patch (-1: none), whose box always meets that pyramid (P is its apex), is left out too where
 * the bounds of its parts about P show that it hides nothing of those lines: each part below P's
 * tangent plane, outside the pyramid, or seen from P no higher than the lowest corner of the strip
 * (cone_sine's bound, shadow.c), the part about P halved down the hint's chain (found once per
 * point, with hint; none: the patch is kept). Written to out (capacity ncand); returns their
 * count, 0 when no line can be shadowed (the row's light is its unshadowed light, without a line),
 * or -1 when not known (the tubes cross P's tangent plane on those lines, bad arguments): then
 * every candidate is to be tested. The lines find the same parts from these as from all of cand.
 * The rig is not checked again (cl_rig_check): the caller's. */
int32_t cl_row_candidates(const cl_scene *scene, const cl_rig *rig, int32_t row, const double P[3],
                          const double N[3], const double u[2], const double t[2],
                          const int32_t *cand, int32_t ncand, int32_t self_patch,
                          cl_self_hint *hint, int32_t *out);

/* cl_line_visible by the given method (CL_SHADOW_PENCIL or CL_SHADOW_CLIP, cylinderlight.h;
 * cl_line_visible and cl_row_visible use the pencil method): both find each end to the same
 * tolerance, so their answers differ by at most that (tests/shadows/test_shadow_method.py). */
int32_t cl_line_visible_method(const cl_scene *scene, const cl_rig *rig, int32_t row, double dy,
                               double dz, const double P[3], const double N[3],
                               int32_t self_patch, double tol, const int32_t *cand,
                               int32_t ncand, double *iv_out, int32_t max_iv, int64_t *nodes,
                               int32_t method);

#endif
