/*
 * Shading of many points: for each point and each row of each rig, the visible parts of the row
 * (sec. 5), the diffuse illuminance over them (eq. (1)-(2)) and the specular lobe over them
 * (eq. (7)-(10)).
 * Work a point does not need is left out before it is done, and counted (cl_shade_stats):
 *  - a rig whose emitting side faces away from P, or whose whole C-plane lies behind P's tangent
 *    plane, and rows wholly behind the tangent plane (they give P nothing);
 *  - the specular term where the material has none, and rows outside the specular cone (eq. (10)).
 */
#include "cl_internal.h"
#include "diffuse.h"
#include "penumbra.h"
#include "shadow.h"
#include "specular.h"
#include "vec3.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define CHUNK 256   /* points per work item: enough to amortise the pool, small enough to balance */
#define MAX_IV 256  /* visible intervals per row */
#define MAX_CAND 4096 /* shadow candidates listed per point and rig (more: every patch is tested) */
#define MAX_LINES 16 /* fixed linear sources across a tube's width (set.penumbra_lines) */
#define MAX_BREAKS 16 /* offsets across a row's width where the mean starts a panel (width_edges) */
#define MAX_THIN 32   /* candidates thin enough to lie inside a row's width, per point and rig */
#define ARC_LINES 64  /* lines of a row's mean recorded for the end arcs without an allocation */
#define ARC_ENDS 256  /* and their hidden tube ends */
#define KEPT_LINES 32 /* exact lines of a row kept for end tracking without an allocation ... */
#define KEPT_ENDS 512 /* ... and their ends */
#define TRACKED 64    /* stretches of a row whose ends may be modelled, without an allocation */
/* Where P sees little of a rig, below DIM of its unshadowed light, the error is held to the
 * tolerance of that share instead (the image's errors are floored the same way: coherence.c). */
#define DIM 1e-3

typedef struct {
    const cl_scene *scene;
    const cl_rig *rigs;
    int32_t nrigs;
    const cl_material *mats;
    int32_t nmats;
    int64_t npoints;
    const double *P, *N, *V;
    const int32_t *mat, *self_patch;
    cl_shade_settings set;
    double *E, *diffuse_out, *specular_out;
    const cl_row_groups *groups; /* NULL: every row, no split */
    /* per point and group, the terms shaded (TERM_*; NULL: both): cl_shade_image without shadows
     * asks for a row group's diffuse and specular terms apart. Only without shadows (set.shadows
     * 0): the lines across a row's width always take both terms (their mean is bisected on
     * both), and only the unshadowed light (whole_row) leaves the diffuse term out. */
    const uint8_t *terms;
    cl_progress *pairs; /* or NULL: (point, group) pairs shaded added to done; cancel read */
    cl_shade_stats stats; /* totals, added to atomically by each work item */
    cl_first_error error; /* the first worker's error (the shadow stage's), with its message */
} shade_job;

/* Records a worker's error (the first one wins) with the point, rig and row it stopped on
 * (row < 0: the rig's shadow candidates). */
static void shade_error(shade_job *job, const double *P, const cl_rig *rig, int row, int code)
{
    char what[128];
    if (code == CL_ERR_LIMIT)
        snprintf(what, sizeof what,
                 "more than %d visible intervals, or a line needing more sub-patches than the "
                 "shadow stage examines", MAX_IV);
    else
        snprintf(what, sizeof what, "%s",
                 code == CL_ERR_NOMEM ? "out of memory" : "the shadow stage refused the point");
    long long k = (long long)((P - job->P) / 3);
    int r = (int)(rig - job->rigs);
    if (row < 0)
        cl_first_error_set(&job->error, code,
                           "point %lld, rig %d, shadow candidates: %s (error %d)", k, r, what,
                           code);
    else
        cl_first_error_set(&job->error, code, "point %lld, rig %d, row %d: %s (error %d)", k, r,
                           row, what, code);
}


/* Signed height of X above P's tangent plane. */
static double above(const double X[3], const double P[3], const double N[3])
{
    double d[3] = {X[0] - P[0], X[1] - P[1], X[2] - P[2]};
    return dot3(d, N);
}

/* The point of the rig at row offset y and axis coordinate x. */
static void rig_point(const cl_rig *rig, double y, double x, double out[3])
{
    for (int c = 0; c < 3; c++)
        out[c] = rig->origin[c] + y * rig->across[c] + x * rig->axis[c];
}

/* Is the segment of the rig at offset y over [x0, x1] (a tube's radius added) wholly behind the
 * tangent plane of P? Then it gives P neither diffuse nor specular light. */
static int behind(const cl_rig *rig, double y, double x0, double x1, const double P[3],
                  const double N[3])
{
    double a[3], b[3];
    rig_point(rig, y, x0, a);
    rig_point(rig, y, x1, b);
    return above(a, P, N) < -rig->radius && above(b, P, N) < -rig->radius;
}

/* Visible intervals shorter than a billionth of the row are rounding slivers between two
 * occluders that meet (a closed surface seen from below): they carry no light, but a tube's end arc
 * would be counted on them by the cylinder model, so they are removed. */
static int32_t drop_slivers(double *iv, int32_t niv, double x0, double x1)
{
    double eps = 1e-9 * (x1 - x0);
    int32_t m = 0;
    for (int32_t i = 0; i < niv; i++)
        if (iv[2 * i + 1] - iv[2 * i] > eps) {
            iv[2 * m] = iv[2 * i];
            iv[2 * m + 1] = iv[2 * i + 1];
            m++;
        }
    return m;
}

/* The shadow stage gives its parts in the axis coordinates of P's C-plane system shifted back,
 * so a part that ends at a tube's end can miss it by a rounding: such ends are set to the tube's
 * own, so that a tube seen whole is known to be (wholly_visible, the tube memos). */
static void snap_tube_ends(const cl_rig *rig, double *iv, int32_t niv)
{
    for (int32_t i = 0, k = 0; i < 2 * niv; i++) {
        double eps = 1e-12 * (rig->tube_x1[k] - rig->tube_x0[k]);
        while (k + 1 < rig->ntubes && iv[i] > rig->tube_x1[k] + eps)
            k++, eps = 1e-12 * (rig->tube_x1[k] - rig->tube_x0[k]);
        if (fabs(iv[i] - rig->tube_x0[k]) <= eps)
            iv[i] = rig->tube_x0[k];
        else if (fabs(iv[i] - rig->tube_x1[k]) <= eps)
            iv[i] = rig->tube_x1[k];
    }
}

static void add_stats(cl_shade_stats *to, const cl_shade_stats *from)
{
    int64_t *t = (int64_t *)to;
    const int64_t *f = (const int64_t *)from;
    for (size_t k = 0; k < sizeof *to / sizeof(int64_t); k++)
        __atomic_add_fetch(&t[k], f[k], __ATOMIC_RELAXED);
}

/* What one point needs to know about one rig while its rows are shaded. */
typedef struct {
    const double *P, *N, *R;
    const cl_material *m;  /* NULL: illuminance only */
    int self;
    int spec;              /* the specular lobe may reach this rig (eq. (10) band) */
    double band[2];        /* row offsets inside that band */
    const int32_t *cand;   /* patches that may shadow the point from this rig (eq. (4)), or NULL */
    int32_t ncand;
    cl_self_hint *hint;    /* P on its own patch, found once for all its rows and lines */
    double x0, x1;         /* the row's extent along the axis */
    double tube_len;       /* the tubes' length along a row */
    const double *thin;    /* thin_candidates': 16 numbers per thin candidate */
    int nthin;
} point_rig;

/* Is the visible set the whole of every tube? */
static int wholly_visible(const cl_rig *rig, const double *iv, int32_t niv)
{
    if (niv != rig->ntubes)
        return 0;
    for (int t = 0; t < niv; t++)
        if (iv[2 * t] != rig->tube_x0[t] || iv[2 * t + 1] != rig->tube_x1[t])
            return 0;
    return 1;
}

/* The parts iv (axis coordinates, niv of them) of a row as the lamp models take them, in out.
 * The shadow stage cuts its lines through the axis and across the line of sight (sec. 5,
 * cl_penumbra_span), so an end that an occluder makes lies in the plane through P, the axis point
 * at x and the width direction; the true cylinder's outline (diffuse.c, specular.c) cuts a part
 * straight across between its silhouette generators, r^2 / rho from the axis toward P, which that
 * plane meets at xp + (x - xp) (1 - r^2 / rho^2) (xp: P's axis coordinate, rho: its distance
 * from the axis). A near-mirror's footprint is narrow enough to tell: 25 um at 0.6 m from P's
 * foot and 2 m from the axis is 1 % of the light of a lobe of n = 1e6 cut there. The diffuse
 * light, even along the tube, moves by the density times that shift (1e-5 of it there), so only
 * the specular term takes the parts so. The tubes' own ends stay (they are where the outline's
 * end arcs are); the strip models cut at x itself. */
static const double *silhouette_parts(shade_job *job, const cl_rig *rig, int row,
                                      const point_rig *pr, const double *iv, int32_t niv,
                                      double *out)
{
    if (!iv || rig->kind != CL_SOURCE_TUBE || job->set.diffuse_model != CL_DIFFUSE_CYLINDER)
        return iv;
    double d[3];
    for (int m = 0; m < 3; m++)
        d[m] = pr->P[m] - rig->origin[m] - rig->row_offset[row] * rig->across[m];
    double xp = dot3(d, rig->axis);
    double rho2 = dot3(d, d) - xp * xp, shrink = 1.0 - rig->radius * rig->radius / rho2;
    if (!(rho2 > 0.0) || !(shrink > 0.0))
        return iv;
    for (int32_t i = 0; i < 2 * niv; i++) {
        double x = iv[i];
        out[i] = xp + (x - xp) * shrink;
        for (int k = 0; k < rig->ntubes; k++)
            if (fabs(x - rig->tube_x0[k]) <= 1e-12 * (rig->tube_x1[k] - rig->tube_x0[k]) ||
                fabs(x - rig->tube_x1[k]) <= 1e-12 * (rig->tube_x1[k] - rig->tube_x0[k]))
                out[i] = x;
        /* a cut within the shift of a tube's end it is not moved past: the parts stay in order
         * (a part left empty gives nothing) */
        if (i > 0)
            out[i] = fmax(out[i], out[i - 1]);
    }
    return out;
}

/* The specular lobe integral over the parts iv (NULL: the whole tubes; in the shadow stage's
 * axis coordinates) of a row, seen as the diffuse model sees the lamp outline: the true
 * cylinder, or the paper's strip. */
static double specular_of_parts(shade_job *job, const cl_rig *rig, int row, const point_rig *pr,
                                const double *iv, int32_t niv, cl_tube_memo *memo)
{
    double buf[4 * MAX_IV];
    const double *cut = silhouette_parts(job, rig, row, pr, iv, niv, buf);
    int flags = CL_SPEC_ALL | (job->set.diffuse_model == CL_DIFFUSE_STRIP ? CL_SPEC_STRIP : 0);
    return cl_row_specular_memo(rig, row, pr->P, pr->N, pr->R, pr->m->exponent,
                                pr->m->normalised, cut, niv, job->set.tol, flags, NULL, memo);
}

/* The terms of a row's light: the diffuse illuminance (eq. (2)) and the specular lobe integral
 * (eq. (7)-(9)). */
enum { TERM_DIFFUSE = 1, TERM_SPECULAR = 2, TERMS_BOTH = 3 };

/* The terms asked for (TERM_*) of the light from the parts iv (NULL: the whole tubes) of a row:
 * diffuse illuminance added to E, specular lobe integral to S. Both terms see the same visible
 * parts (sec. 5 feeds eq. (2) and eq. (7)-(9) alike). memo (NULL: none): each term's tube memo
 * (cl_tube_memo: recorded with iv NULL, read with parts). */
static void light_of_parts(shade_job *job, const cl_rig *rig, int row, const point_rig *pr,
                           int terms, const double *iv, int32_t niv, double *E, double *S,
                           cl_tube_memo memo[2])
{
    if (terms & TERM_DIFFUSE)
        *E += cl_diffuse_row_memo(rig, row, pr->P, pr->N, iv, niv, job->set.diffuse_model,
                                  memo ? &memo[0] : NULL);
    if (terms & TERM_SPECULAR)
        *S += specular_of_parts(job, rig, row, pr, iv, niv, memo ? &memo[1] : NULL);
}

/* The terms of a row seen from a point whose lobe reaches the row or not (spec_row). */
static int row_terms(int spec_row)
{
    return TERM_DIFFUSE | (spec_row ? TERM_SPECULAR : 0);
}

/* An exact line of a row kept for end tracking (penumbra.h): its offset, the gaps the shadow
 * stage closed on it (cl_line_visible_hint's closed), and where its parts and their ends' kinds
 * (end_kind) start in the row's pools. */
typedef struct {
    double t, closed[2];
    int32_t niv, at;
} kept_line;

/* A stretch [t[0], t[1]] of a row's width between exact lines (line[0], line[2], and line[1]
 * inside) whose ends may be modelled (cl_track_end); state 0 until a line inside is asked for,
 * then 1 where its lines are taken from the model (track_stretch), -1 where they are not. */
typedef struct {
    double t[2];
    int32_t line[3], state;
} tracked;

/* The line at offset t across a row's width, seen from one point (cl_penumbra_mean's
 * cl_line_light): its visible parts (sec. 5) and their light. */
typedef struct {
    shade_job *job;
    const cl_rig *rig;
    int row, spec_row;
    const point_rig *pr;
    double u[2];                /* the direction of the offsets (cl_penumbra_span) */
    double vis_tol;             /* the tolerance the visible parts are found to (shadow.c) */
    double tol_x;               /* its length along the axis (cl_shadow_tol_x), once per row */
    double iv[2][2 * MAX_IV];   /* this line's visible parts and the previous line's */
    int32_t niv_prev;
    int cur;
    double light[2];            /* the previous line's light: reused when its parts are the same */
    double end_error[2];        /* the error of that light from its ends' (line_error) */
    double spec_lo, spec_hi;    /* the least and the largest specular light of the lines */
    int whole;                  /* every line saw every tube whole */
    double density[2];          /* the row's unshadowed light per unit length (both components) */
    const double *unshadowed;   /* the row's unshadowed light (both components), or NULL */
    cl_tube_memo memo[2];       /* and its tubes' (diffuse, specular), when it is there */
    double error[2];            /* the largest error estimate of the lines' light (line_light) */
    double gap_error[2], widest; /* the closed gaps' share of error (both components), the
                                  * widest gap closed */
    int64_t lines;              /* lines tested */
    cl_walk_counts walked;      /* what their walks did, summed (shadow.h) */
    cl_shadow_sector sector;    /* where each line starts from the previous (shadow.h) */
    /* the end arcs (cl_end_arc_correction), while the diffuse mean is taken (arcs): per line,
     * its offset and where its list of the tube ends it does not see starts in arc_ends (ends
     * numbered 2 k for tube k's lower, 2 k + 1 for its upper) */
    int arcs;
    double xp;                  /* P's axis coordinate */
    double *arc_at;             /* 2 per line: offset, first index in arc_ends */
    int32_t *arc_ends;
    int narc, arc_cap, nends, ends_cap;
    double arc_buf[2 * ARC_LINES];  /* the first ARC_LINES lines without an allocation */
    int32_t ends_buf[ARC_ENDS];
    /* end tracking (penumbra.h), while the adaptive mean is taken (track): the lines tested so
     * far (kept), their parts' ends in kept_x, and the stretches between them (tr) */
    int track;
    double w;                   /* the span's width */
    double mean_tol, held[2];   /* the mean's tolerance and scales (mean_over's) */
    kept_line *kept;
    double *kept_x;
    tracked *tr;
    int nkept, kept_cap, nx, x_cap, ntr, tr_cap;
    int64_t tracked_lines;      /* lines taken from the model */
    kept_line kept_buf[KEPT_LINES];
    double x_buf[KEPT_ENDS];
    tracked tr_buf[TRACKED];
} row_lines;

/* The kind of the end x (axis coordinate) of a visible part on the line at offsets (dy, dz):
 * END_TUBE at the end of a tube, END_TANGENT where the line crosses P's tangent plane (both
 * exact), END_OCCLUDER where an occluder makes it. */
enum { END_OCCLUDER, END_TUBE, END_TANGENT };
static int end_kind(const row_lines *c, double dy, double dz, double x)
{
    const cl_rig *rig = c->rig;
    double eps = 1e-9 * (c->pr->x1 - c->pr->x0), T[3];
    for (int k = 0; k < rig->ntubes; k++)
        if (fabs(x - rig->tube_x0[k]) <= eps || fabs(x - rig->tube_x1[k]) <= eps)
            return END_TUBE;
    rig_point(rig, rig->row_offset[c->row] + dy, x, T);
    for (int m = 0; m < 3; m++)
        T[m] += dz * rig->normal[m] - c->pr->P[m];
    return fabs(dot3(T, c->pr->N)) <= 1e-9 * sqrt(dot3(T, T)) ? END_TANGENT : END_OCCLUDER;
}

/* Adds the window [x - h, x + h] about an end x to the windows win (nwin of them, ordered by
 * their ends, as the ends x come), merged with the last one where they overlap. */
static void add_window(double *win, int32_t *nwin, double x, double h)
{
    if (*nwin > 0 && win[2 * *nwin - 1] >= x - h)
        win[2 * *nwin - 1] = fmax(win[2 * *nwin - 1], x + h);
    else
        win[2 * *nwin] = x - h, win[2 * *nwin + 1] = x + h, ++*nwin;
}

/* An estimate of the visibility's error on a line's light, relative to that light. The shadow
 * stage finds each end of a visible part that an occluder makes to within tol_x (vis_tol times the
 * shortest tube, cl_shadow_tol_x), measured within 0.4 tol_x on round bars
 * (tests/shadows/test_shadows.py), so half of tol_x is taken; such an end moves the light by the
 * density there times its error. With the density taken as even over the visible parts, their light
 * errs by (such ends) tol_x / 2 / (their length): small where much of a row of short tubes is seen,
 * large where P sees the tubes through narrow gaps (deep in a penumbra, under an object resting on
 * the floor). Writes the windows of half-width tol_x / 2 about those ends, merged where they
 * overlap, to win (capacity 2 * MAX_IV intervals) and their count to *nwin. */
static double line_error(const row_lines *c, double dy, double dz, const double *iv, int32_t niv,
                         double *win, int32_t *nwin)
{
    double len = 0.0, h = 0.5 * c->tol_x;
    int ends = 0;
    *nwin = 0;
    for (int32_t i = 0; i < 2 * niv; i++) {
        if (i % 2)
            len += iv[i] - iv[i - 1];
        if (end_kind(c, dy, dz, iv[i]) != END_OCCLUDER)
            continue;
        ends++;
        add_window(win, nwin, iv[i], h);
    }
    return ends && len > 0.0 ? 0.5 * ends * c->tol_x / len : 0.0;
}

/* The light per unit length of row c's tube next to its end e (2 k: tube k's lower end, 2 k + 1:
 * its upper), from the part one to two thousandths of the tube's length inside it: cut straight
 * across at both ends, so without the end arc itself. */
static double end_density(const row_lines *c, int e)
{
    const cl_rig *rig = c->rig;
    int k = e / 2, upper = e % 2;
    double x0 = rig->tube_x0[k], x1 = rig->tube_x1[k], h = 1e-3 * (x1 - x0);
    double part[2] = {upper ? x1 - 2.0 * h : x0 + h, upper ? x1 - h : x0 + 2.0 * h};
    return cl_diffuse_row(rig, c->row, c->pr->P, c->pr->N, part, 1,
                          c->job->set.diffuse_model) / h;
}

/* Frees a buffer that grow() moved off the stack one `first` it started as. */
static void release(void *buf, const void *first)
{
    if (buf != first)
        free(buf);
}

/* Grows a buffer that starts as the stack one `first` (its contents kept) to hold `need` items
 * of `size` bytes; returns NULL when out of memory. */
static void *grow(void *buf, const void *first, int n, int *cap, int need, size_t size)
{
    if (need <= *cap)
        return buf;
    int c = 2 * *cap > need ? 2 * *cap : need;
    void *a = malloc((size_t)c * size);
    if (!a)
        return NULL;
    memcpy(a, buf, (size_t)n * size);
    release(buf, first);
    *cap = c;
    return a;
}

/* Records the line at offset t with visible parts iv for the end arcs: the tube ends it does not
 * see. */
static int record_arcs(row_lines *c, double t, const double *iv, int32_t niv)
{
    const cl_rig *rig = c->rig;
    double eps = 1e-9 * (c->pr->x1 - c->pr->x0);
    double *at = grow(c->arc_at, c->arc_buf, 2 * c->narc, &c->arc_cap, 2 * c->narc + 2,
                      sizeof(double));
    if (!at)
        return CL_ERR_NOMEM;
    c->arc_at = at;
    at[2 * c->narc] = t, at[2 * c->narc + 1] = c->nends;
    c->narc++;
    int32_t j = 0;
    for (int e = 0; e < 2 * rig->ntubes; e++) {
        int upper = e % 2;
        double x = upper ? rig->tube_x1[e / 2] : rig->tube_x0[e / 2];
        while (j < niv && iv[2 * j + 1] < x - eps)
            j++;
        if (j < niv && fabs(iv[2 * j + upper] - x) <= eps)
            continue; /* a visible part ends there */
        int32_t *ends = grow(c->arc_ends, c->ends_buf, c->nends, &c->ends_cap, c->nends + 1,
                             sizeof(int32_t));
        if (!ends)
            return CL_ERR_NOMEM;
        c->arc_ends = ends;
        ends[c->nends++] = e;
    }
    return CL_OK;
}

/* The end arcs' correction to the row's diffuse mean (cl_end_arc_correction) from the lines
 * recorded: each line's coefficient, the sum over the tube ends it does not see of
 * sign (x_end - xp) times the light per unit length there (sign +1 at an upper end, -1 at a
 * lower), over the ends that some lines see and others do not (an end every line misses adds the
 * same to each, which the correction takes as nothing: their densities are not computed).
 * Writes the coefficients over arc_at's indices. */
static int end_arcs(row_lines *c, double rho, const double t[2], double *out)
{
    *out = 0.0;
    if (c->nends == 0)
        return CL_OK; /* every line saw every tube end: the common case */
    int ne = 2 * c->rig->ntubes;
    int32_t *count = calloc((size_t)ne, sizeof(int32_t));
    double *coef = malloc((size_t)ne * sizeof(double));
    if (!count || !coef) {
        free(count), free(coef);
        return CL_ERR_NOMEM;
    }
    for (int i = 0; i < c->nends; i++)
        count[c->arc_ends[i]]++;
    for (int e = 0; e < ne; e++) {
        coef[e] = 0.0;
        if (count[e] > 0 && count[e] < c->narc) {
            double x = e % 2 ? c->rig->tube_x1[e / 2] : c->rig->tube_x0[e / 2];
            coef[e] = (e % 2 ? 1.0 : -1.0) * (x - c->xp) * end_density(c, e);
        }
    }
    for (int i = 0; i < c->narc; i++) {
        int a = (int)c->arc_at[2 * i + 1], b = i + 1 < c->narc ? (int)c->arc_at[2 * i + 3] : c->nends;
        double H = 0.0;
        for (int k = a; k < b; k++)
            H += coef[c->arc_ends[k]];
        c->arc_at[2 * i + 1] = H;
    }
    free(count), free(coef);
    *out = cl_end_arc_correction(rho, c->rig->radius, t, c->arc_at, c->narc);
    return CL_OK;
}

/* Is the stretch p, between the kept lines l < m < r (by offset), tracked (penumbra.h)? Where
 * their parts have the same structure and the model's error, a quarter of each occluder end's
 * deviation (cl_track_deviation), moves the row's mean by no more than cl_penumbra_mean lets a
 * piece of that share of the width err: the density at each end times its error, the light of
 * windows of half-width the error about the ends, halved, times the share, within a quarter of
 * the tolerance of the mean's scale. The specular term's is held to what lobe_mean asks of a
 * piece too, whose lines it weighs by the lobe's footprint: for any share of its mass, within a
 * quarter of the tolerance of DIM of the row's unshadowed lobe (near a narrow lobe's footprint
 * the ends stay exact). Asked only when a line inside is: most stretches have none. */
static int track_stretch(const row_lines *c, const tracked *p)
{
    const kept_line *k[3] = {&c->kept[p->line[0]], &c->kept[p->line[1]], &c->kept[p->line[2]]};
    double t[3] = {k[0]->t, k[1]->t, k[2]->t}, win[4 * MAX_IV];
    int32_t nwin = 0;
    for (int32_t i = 0; i < 2 * k[1]->niv; i++) {
        double x[3];
        int kind[3];
        for (int j = 0; j < 3; j++) {
            x[j] = c->kept_x[k[j]->at + i];
            kind[j] = end_kind(c, c->u[0] * t[j], c->u[1] * t[j], x[j]);
        }
        if (kind[0] != kind[1] || kind[2] != kind[1])
            return 0;
        if (kind[1] == END_TUBE && (x[0] != x[1] || x[2] != x[1]))
            return 0; /* ends at different tubes' ends */
        if (kind[1] != END_OCCLUDER)
            continue; /* a tube's end stays, the tangent plane's moves linearly */
        double e = 0.25 * fabs(cl_track_deviation(t, x));
        if (!(e < INFINITY))
            return 0;
        add_window(win, &nwin, x[1], e);
    }
    if (nwin == 0)
        return 1;
    double h = (t[2] - t[0]) / c->w;
    double E = cl_diffuse_row(c->rig, c->row, c->pr->P, c->pr->N, win, nwin,
                              c->job->set.diffuse_model);
    return 0.5 * E * h <= 0.25 * c->mean_tol * c->held[0] &&
           (!c->spec_row ||
            0.5 * specular_of_parts(c->job, c->rig, c->row, c->pr, win, nwin, NULL) <=
                0.25 * c->mean_tol * c->held[1] * DIM);
}

/* The stretch over the kept lines l < m < r (by offset, none between them) as a candidate, where
 * m lies in its middle half (so that its deviation from the chord tells the parabola's curvature)
 * and they have as many parts. */
static int add_stretch(row_lines *c, int l, int m, int r)
{
    const kept_line *k = c->kept;
    if (l < 0 || r < 0 || k[l].niv != k[m].niv || k[r].niv != k[m].niv)
        return CL_OK;
    double s = (k[m].t - k[l].t) / (k[r].t - k[l].t);
    if (!(s >= 0.25 && s <= 0.75))
        return CL_OK;
    tracked *tr = grow(c->tr, c->tr_buf, c->ntr, &c->tr_cap, c->ntr + 1, sizeof *tr);
    if (!tr)
        return CL_ERR_NOMEM;
    c->tr = tr;
    tr[c->ntr++] = (tracked){{k[l].t, k[r].t}, {l, m, r}, 0};
    return CL_OK;
}

/* Keeps the exact line at offset t (its parts iv, the gaps closed on it) for end tracking, with
 * the stretches of three consecutive kept lines that it makes as candidates (add_stretch): the one
 * it is the middle of (cl_penumbra_mean asks for the middle of a piece whose ends it has), and
 * those it ends, toward its two nearest on either side. Where the bisection closes in on a
 * feature (a step, or a kink where an end meets a tube's end), the pieces beside it then take
 * their middle lines from the lines further out. */
static int keep_line(row_lines *c, double t, const double *iv, int32_t niv,
                     const double closed[2])
{
    kept_line *k = grow(c->kept, c->kept_buf, c->nkept, &c->kept_cap, c->nkept + 1, sizeof *k);
    if (!k)
        return CL_ERR_NOMEM;
    c->kept = k;
    double *x = grow(c->kept_x, c->x_buf, c->nx, &c->x_cap, c->nx + 2 * niv, sizeof *x);
    if (!x)
        return CL_ERR_NOMEM;
    c->kept_x = x;
    memcpy(x + c->nx, iv, 2 * (size_t)niv * sizeof *x);
    int m = c->nkept++, l[2] = {-1, -1}, r[2] = {-1, -1}; /* the nearest two on either side */
    k[m] = (kept_line){t, {closed[0], closed[1]}, niv, c->nx};
    c->nx += 2 * niv;
    for (int i = 0; i < m; i++) {
        if (k[i].t < t && (l[0] < 0 || k[i].t > k[l[0]].t))
            l[1] = l[0], l[0] = i;
        else if (k[i].t < t && (l[1] < 0 || k[i].t > k[l[1]].t))
            l[1] = i;
        if (k[i].t > t && (r[0] < 0 || k[i].t < k[r[0]].t))
            r[1] = r[0], r[0] = i;
        else if (k[i].t > t && (r[1] < 0 || k[i].t < k[r[1]].t))
            r[1] = i;
    }
    int rc = add_stretch(c, l[0], m, r[0]);
    if (rc == CL_OK && l[0] >= 0)
        rc = add_stretch(c, l[1], l[0], m);
    if (rc == CL_OK && r[0] >= 0)
        rc = add_stretch(c, m, r[0], r[1]);
    return rc;
}

/* The kept line at offset t, or -1: the panels of mean_over share their ends, and lobe_mean
 * asks for the span's ends and the panels' again. */
static int kept_at(const row_lines *c, double t)
{
    for (int i = c->nkept - 1; i >= 0; i--)
        if (c->kept[i].t == t)
            return i;
    return -1;
}

/* A tracked stretch holding offset t inside it, or NULL; the candidates' fates are settled here,
 * so that a line is tested only where every stretch holding it is given up (a tracked one holds
 * no tested line but its middle one). */
static const tracked *tracked_at(row_lines *c, double t)
{
    for (int i = c->ntr - 1; i >= 0; i--) {
        tracked *p = &c->tr[i];
        if (p->state >= 0 && p->t[0] < t && t < p->t[1]) {
            if (p->state == 0)
                p->state = track_stretch(c, p) ? 1 : -1;
            if (p->state > 0)
                return p;
        }
    }
    return NULL;
}

/* The parts of the line at offset t inside the tracked stretch p, from its ends' model, into iv;
 * the gaps closed, as the most of its three lines'. Returns their count. */
static int32_t tracked_parts(const row_lines *c, const tracked *p, double t, double *iv,
                             double closed[2])
{
    const kept_line *L = &c->kept[p->line[0]], *M = &c->kept[p->line[1]],
                    *R = &c->kept[p->line[2]];
    double ts[3] = {L->t, M->t, R->t};
    for (int32_t i = 0; i < 2 * M->niv; i++) {
        double x[3] = {c->kept_x[L->at + i], c->kept_x[M->at + i], c->kept_x[R->at + i]};
        /* an end that stays (a tube's) is kept as it is, not rounded by the parabola */
        iv[i] = x[0] == x[1] && x[2] == x[1] ? x[1] : cl_track_end(ts, x, t);
        if (i > 0)
            iv[i] = fmax(iv[i], iv[i - 1]); /* the parts stay in order (one may shrink to none) */
    }
    for (int k = 0; k < 2; k++)
        closed[k] = fmax(L->closed[k], fmax(M->closed[k], R->closed[k]));
    return M->niv;
}

/* The light of a line's visible parts iv (whole: they are every tube whole): the row's
 * unshadowed light, found once for the row (shade_row), where the line sees every tube whole (its
 * sum over the same parts, so the same value), else that of its parts. Added to light. */
static void light_of_line(row_lines *c, const double *iv, int32_t niv, int whole,
                          double light[2])
{
    if (whole && c->unshadowed) {
        light[0] += c->unshadowed[0], light[1] += c->unshadowed[1];
        return;
    }
    light_of_parts(c->job, c->rig, c->row, c->pr, row_terms(c->spec_row), iv, niv, &light[0],
                   &light[1], c->unshadowed ? c->memo : NULL);
}

static int line_light(void *ctx, double t, double out[2])
{
    row_lines *c = ctx;
    const point_rig *pr = c->pr;
    double *iv = c->iv[c->cur], dy = c->u[0] * t, dz = c->u[1] * t;
    double closed[2];
    /* a line kept already has its parts, one inside a tracked stretch its ends' model's; the
     * others the shadow stage's */
    int same = c->track ? kept_at(c, t) : -1;
    const tracked *p = c->track && same < 0 ? tracked_at(c, t) : NULL;
    int32_t niv;
    if (same >= 0) {
        const kept_line *k = &c->kept[same];
        niv = k->niv;
        memcpy(iv, c->kept_x + k->at, 2 * (size_t)niv * sizeof(double));
        closed[0] = k->closed[0], closed[1] = k->closed[1];
    } else if (p) {
        niv = tracked_parts(c, p, t, iv, closed);
        c->tracked_lines++;
    } else {
        cl_walk_counts w;
        niv = cl_line_visible_hint(c->job->scene, c->rig, c->row, dy, dz, pr->P, pr->N, pr->self,
                                   c->vis_tol, pr->cand, pr->ncand, iv, MAX_IV, &w, pr->hint,
                                   closed, c->job->set.shadow_method, &c->sector);
        if (niv < 0)
            return niv;
        c->lines++;
        cl_walk_counts_add(&c->walked, &w);
        niv = drop_slivers(iv, niv, pr->x0, pr->x1);
        snap_tube_ends(c->rig, iv, niv);
    }
    int whole = wholly_visible(c->rig, iv, niv);
    c->whole = c->whole && whole;
    /* a tracked line sees the tube ends its stretch's lines see (the same structure): the end
     * arcs count them already */
    int tested = same < 0 && !p;
    int rc = c->arcs && tested ? record_arcs(c, t, iv, niv) : CL_OK;
    if (rc == CL_OK && c->track && tested)
        rc = keep_line(c, t, iv, niv, closed);
    if (rc != CL_OK)
        return rc;
    double win[4 * MAX_IV];
    int32_t nwin;
    double rel = line_error(c, dy, dz, iv, niv, win, &nwin);
    /* a line that sees the previous line's parts (often all of them, or the same parts where an
     * occluder's edge crosses the tubes squarely) has its light, and its ends' error */
    if (niv != c->niv_prev || memcmp(iv, c->iv[1 - c->cur], 2 * (size_t)niv * sizeof(double))) {
        c->light[0] = c->light[1] = c->end_error[1] = 0.0;
        if (niv > 0)
            light_of_line(c, iv, niv, whole, c->light);
        /* the lobe is not even over the parts: a near-mirror's footprint on the tube (about
         * 1/sqrt(n) radians wide, eq. (7)) can be narrower than tol_x and lie on an end. So the
         * specular term's ends err by the lobe's light within tol_x / 2 of them, taken whole
         * (a footprint narrower than that may lie wholly on the wrong side of the end found;
         * where the lobe is broad it is twice the even share's estimate above) */
        if (c->spec_row && nwin > 0)
            c->end_error[1] = specular_of_parts(c->job, c->rig, c->row, pr, win, nwin, NULL);
    }
    c->end_error[0] = rel * c->light[0];
    /* the estimate of this line's error: its ends' (line_error), and the light of the gaps the
     * shadow stage closed at the row's mean density (what P loses where it sees nothing else,
     * deep in a shadow), doubled to be as pessimistic as the ends' (refine_rows) */
    for (int k = 0; k < 2; k++) {
        c->error[k] = fmax(c->error[k], c->end_error[k] + 2.0 * closed[0] * c->density[k]);
        c->gap_error[k] = fmax(c->gap_error[k], 2.0 * closed[0] * c->density[k]);
    }
    c->spec_lo = fmin(c->spec_lo, c->light[1]), c->spec_hi = fmax(c->spec_hi, c->light[1]);
    c->widest = fmax(c->widest, closed[1]);
    c->niv_prev = niv;
    c->cur ^= 1;
    out[0] = c->light[0], out[1] = c->light[1];
    return CL_OK;
}

/* Where the candidates' bounds begin and end across the width of a row seen from P: the offsets
 * in the open span t of the lines (cl_penumbra_span's, at u) that pass a corner of a candidate
 * patch's box, as projected from P onto the strip of those lines. cl_penumbra_mean finds what
 * varies between the lines it samples, but an occluder whose shadow lies wholly between two of
 * them hides nothing from any (a thin rim running along the tubes, P in its penumbra: the light
 * of the unshadowed row, far too much at every tolerance for a thin rod between P and a
 * tube). With the ends of each box's shadow among the panels' ends, the panel it lies
 * in has its middle line sampled too. Only boxes whose shadow lies wholly inside the span are
 * such features: one that reaches past an end may hide the line there, and where it hides one
 * of two lines and not the other the mean splits between them anyway (and the breaks of every
 * box that reaches into the width would double the lines on a shell whose own patches surround
 * P). Writes t[0], the breaks in order (at most MAX_BREAKS, evenly chosen when there are more)
 * and t[1] to edges and returns their count. */
static int width_edges(const cl_rig *rig, int row, const point_rig *pr, const double u[2],
                       const double t[2], double *edges)
{
    double o[3] = {rig->origin[0] - pr->P[0], rig->origin[1] - pr->P[1],
                   rig->origin[2] - pr->P[2]};
    double sa = dot3(o, rig->across) + rig->row_offset[row], sn = dot3(o, rig->normal);
    /* the line at offset t is at (sa, sn) + t u from P; the sight line along (ca, cn) meets it
     * at t = (ca sn - cn sa) / D, D = u0 cn - u1 ca, on the row's side where D has the sign
     * it has for (sa, sn) */
    double dref = u[0] * sn - u[1] * sa, brk[2 * MAX_THIN];
    int nb = 0;
    for (int i = 0; i < pr->nthin; i++) {
        const double *cc = pr->thin + 16 * i;
        double a = INFINITY, b = -INFINITY;
        for (int k = 0; k < 8; k++) {
            double ca = cc[2 * k], cn = cc[2 * k + 1], D = u[0] * cn - u[1] * ca;
            if (!(D * dref > 1e-12 * fabs(dref) * hypot(ca, cn))) {
                a = NAN; /* not wholly on the row's side */
                break;
            }
            double tc = (ca * sn - cn * sa) / D;
            a = fmin(a, tc), b = fmax(b, tc);
        }
        if (!(a > t[0] && b < t[1]))
            continue;
        brk[nb++] = a;
        brk[nb++] = b;
    }
    for (int i = 1; i < nb; i++) /* insertion: a few breaks */
        for (int j = i; j > 0 && brk[j - 1] > brk[j]; j--) {
            double x = brk[j];
            brk[j] = brk[j - 1], brk[j - 1] = x;
        }
    int ne = 0;
    edges[ne++] = t[0];
    for (int i = 0; i < (nb < MAX_BREAKS ? nb : MAX_BREAKS); i++)
        edges[ne++] = brk[nb <= MAX_BREAKS ? i : (int)((i + 0.5) * nb / MAX_BREAKS)];
    edges[ne++] = t[1];
    return ne;
}

/* The candidates (eq. (4)) whose boxes are thin enough to shadow less than a row's width, for
 * width_edges: seen from P, the sight lines through a box's corners meet the C-plane over a
 * stretch of the across axis; a row's width (2r across the line of sight, at distance l from P)
 * meets it over 2 r l / h, h the C-plane's distance from P. A box wholly toward the C-plane whose
 * stretch is below the widest row's is thin: its corners' (across, normal) coordinates from P go
 * to out (16 numbers each, up to MAX_THIN boxes: the largest seen from P come first); returns how
 * many. Once per point and rig, so that the rows test only these (most points: none). */
static int thin_candidates(const shade_job *job, const cl_rig *rig, const point_rig *pr,
                           double *out)
{
    double o[3] = {rig->origin[0] - pr->P[0], rig->origin[1] - pr->P[1],
                   rig->origin[2] - pr->P[2]};
    double sa0 = dot3(o, rig->across), sn = dot3(o, rig->normal), lmax = 0.0;
    if (!pr->cand || sn == 0.0)
        return 0;
    for (int i = 0; i < rig->nrows; i++)
        lmax = fmax(lmax, hypot(sa0 + rig->row_offset[i], sn));
    double widest = 2.02 * rig->radius * lmax / fabs(sn);
    int n = 0;
    for (int32_t i = 0; i < pr->ncand && n < MAX_THIN; i++) {
        const double *lo = job->scene->lo + 3 * pr->cand[i], *hi = job->scene->hi + 3 * pr->cand[i];
        double *cc = out + 16 * n, a = INFINITY, b = -INFINITY;
        for (int k = 0; k < 8; k++) {
            double c[3] = {(k & 1 ? hi[0] : lo[0]) - pr->P[0], (k & 2 ? hi[1] : lo[1]) - pr->P[1],
                           (k & 4 ? hi[2] : lo[2]) - pr->P[2]};
            cc[2 * k] = dot3(c, rig->across), cc[2 * k + 1] = dot3(c, rig->normal);
            if (!(cc[2 * k + 1] * sn > 0.0)) {
                a = NAN; /* not wholly toward the C-plane */
                break;
            }
            double x = cc[2 * k] * sn / cc[2 * k + 1];
            a = fmin(a, x), b = fmax(b, x);
        }
        n += b - a < widest;
    }
    return n;
}

/* cl_penumbra_mean over the panels between the n edges (increasing), each held to the tolerance
 * of its share of the width; a span without width (a line source) is its one line. */
static int mean_over(cl_line_light light, void *ctx, const double *edges, int n, double tol,
                     const double scale[2], double out[2])
{
    out[0] = out[1] = 0.0;
    double w = edges[n - 1] - edges[0];
    if (!(w > 0.0))
        return light(ctx, edges[0], out);
    for (int i = 0; i + 1 < n; i++) {
        double piece[2] = {edges[i], edges[i + 1]}, m[2];
        if (!(piece[1] > piece[0]))
            continue;
        int rc = cl_penumbra_mean(light, ctx, piece, 1, tol, scale, m);
        if (rc != CL_OK)
            return rc;
        for (int k = 0; k < 2; k++)
            out[k] += m[k] * (piece[1] - piece[0]) / w;
    }
    return CL_OK;
}

/* The lines of a row placed by the specular lobe's footprint across its width: the line at
 * share F of the footprint's mass (cl_lobe_across_offset), its specular light alone. */
typedef struct {
    row_lines *c;
    cl_lobe_across la;
} lobe_lines;

static int lobe_line_light(void *ctx, double F, double out[2])
{
    lobe_lines *l = ctx;
    int rc = line_light(l->c, cl_lobe_across_offset(&l->la, F), out);
    out[0] = 0.0;
    return rc;
}

/* The specular light of a row whose lines saw different specular light (an occluder's edge
 * crossing the tubes obliquely): the mean across the width weighs every line alike, but a narrow
 * lobe's light comes from the lines under its footprint (cl_lobe_across). Where the footprint is
 * uneven enough across the span t that weighing the lines alike could err by a quarter of the
 * tolerance (the lines' range of light times half its unevenness, as cl_penumbra_mean's
 * criterion), the mean is taken again over the footprint's mass: lines placed at equal shares of
 * it, bisected as cl_penumbra_mean does, so they gather where the lobe's light is. */
static int lobe_mean(row_lines *c, const double t[2], const double *edges, int nedges,
                     const double scale[2], double *S)
{
    if (!(c->spec_hi > c->spec_lo))
        return CL_OK;
    const point_rig *pr = c->pr;
    lobe_lines l;
    l.c = c;
    double uneven = cl_lobe_across_make(c->rig, c->row, pr->P, pr->R, pr->m->exponent, c->u, t,
                                        &l.la);
    double tol = c->job->set.tol;
    if (!((c->spec_hi - c->spec_lo) * 0.5 * uneven > 0.25 * tol * scale[1]))
        return CL_OK;
    /* the panels' ends (width_edges) at their shares of the footprint; held to the tolerance
     * of the row's light where an occluder hides most of the footprint (the mean across the
     * width holds it to that of the unshadowed light) */
    double shares[MAX_BREAKS + 2], out[2], held[2] = {scale[0], fmax(*S, DIM * scale[1])};
    for (int i = 0; i < nedges; i++) /* increasing with t, from 0 to 1 */
        shares[i] = i == 0 ? 0.0 : i == nedges - 1 ? 1.0 : cl_lobe_across_share(&l.la, edges[i]);
    int rc = mean_over(lobe_line_light, &l, shares, nedges, tol, held, out);
    if (rc == CL_OK)
        *S = out[1];
    return rc;
}

/* What shading one row at one point gave: its light (illuminance, specular lobe integral), its
 * unshadowed light, and the estimate of the visibility's error in it (the largest of its lines',
 * 0 when no line was clipped). */
typedef struct {
    int rig, row, group;
    int terms; /* those asked for (TERM_*, shade_job.terms): the others stay 0 */
    double light[2], scale[2], error[2];
    double gap_error[2], widest; /* as row_lines' */
} row_result;

/* A row's result before it is shaded: no light, no error. */
static void no_light(row_result *out)
{
    out->light[0] = out->light[1] = out->scale[0] = out->scale[1] = 0.0;
    out->error[0] = out->error[1] = out->gap_error[0] = out->gap_error[1] = out->widest = 0.0;
}

/* A row whose tubes P sees whole (nothing can hide a part of them): its light (the terms asked
 * for) is its unshadowed light, which is also its scale. */
static void whole_row(shade_job *job, const cl_rig *rig, int row, const point_rig *pr,
                      int spec_row, row_result *out)
{
    light_of_parts(job, rig, row, pr, row_terms(spec_row) & out->terms, NULL, 0, &out->light[0],
                   &out->light[1], NULL);
    out->scale[0] = out->light[0], out->scale[1] = out->light[1];
}

/* One row seen from one point with the visible parts found to vis_tol: the mean over the tube's
 * apparent width of the light of the parts visible along each line across it (sec. 5; a
 * Lambertian tube looks equally bright across its width). By default adaptive (cl_penumbra_mean:
 * shadow edges along the tubes located to the tolerance, no penumbra stripes, the tolerance
 * relative to the row's unshadowed light: mean_tol of it for the diffuse light, the render's for
 * the specular); with set.penumbra_lines, the paper's remedy for the stripes of one linear source
 * (Fig. 8): that many lines at the midpoints of equal parts of the width. mean_err (0: none): an
 * absolute illuminance the diffuse mean and the visible parts may err by where it is coarser
 * than mean_tol and vis_tol (the latter only without a specular lobe) of the row's unshadowed
 * light (shade_dim_after). */
static void shade_row(shade_job *job, const cl_rig *rig, const point_rig *pr, double vis_tol,
                      double mean_tol, double mean_err, row_result *out, cl_shade_stats *st)
{
    int row = out->row, spec_row = 0;
    no_light(out);
    if (pr->spec && (out->terms & TERM_SPECULAR)) {
        double y = rig->row_offset[row];
        spec_row = y >= pr->band[0] && y <= pr->band[1] &&
                   cl_row_in_specular_cone(rig, row, pr->P, pr->R, pr->m->exponent,
                                           job->set.tol) == 1;
        if (spec_row)
            st->specular_rows++;
        else
            st->specular_rows_skipped++;
    }
    if (!job->set.shadows || pr->ncand == 0) {
        /* no patch in the pyramid of P over the C-plane (eq. (4)): nothing to clip */
        if (job->set.shadows)
            st->rows_unshadowed++;
        whole_row(job, rig, row, pr, spec_row, out);
        return;
    }
    row_lines c;
    c.job = job, c.rig = rig, c.row = row, c.spec_row = spec_row, c.pr = pr, c.vis_tol = vis_tol;
    c.tol_x = cl_shadow_tol_x(rig, vis_tol);
    c.niv_prev = -1, c.cur = 0, c.light[0] = c.light[1] = 0.0, c.whole = 1, c.lines = 0;
    c.walked = (cl_walk_counts){0, 0, 0, 0};
    c.end_error[0] = c.end_error[1] = 0.0, c.spec_lo = INFINITY, c.spec_hi = -INFINITY;
    c.error[0] = c.error[1] = c.gap_error[0] = c.gap_error[1] = c.widest = 0.0;
    c.arcs = 0, c.arc_at = c.arc_buf, c.arc_ends = c.ends_buf, c.narc = c.nends = 0;
    c.arc_cap = 2 * ARC_LINES, c.ends_cap = ARC_ENDS;
    c.track = 0, c.tracked_lines = 0, c.nkept = c.nx = c.ntr = 0;
    c.kept = c.kept_buf, c.kept_x = c.x_buf, c.tr = c.tr_buf;
    c.kept_cap = KEPT_LINES, c.x_cap = KEPT_ENDS, c.tr_cap = TRACKED;
    double t[2];
    int rc = cl_penumbra_span(rig, row, pr->P, pr->N, c.u, t);
    if (rc == 0) {
        /* the whole width behind P's tangent plane along the row: no light */
        st->rows_behind++;
        return;
    }
    c.unshadowed = NULL, c.memo[0].n = c.memo[1].n = 0;
    /* the lines test only the candidates that reach the pyramid of P over them; none: each
     * line would see every tube whole */
    int32_t near[MAX_CAND];
    point_rig own = *pr;
    int32_t nnear = rc > 0 && pr->cand
                        ? cl_row_candidates(job->scene, rig, row, pr->P, pr->N, c.u, t, pr->cand,
                                            pr->ncand, pr->self, pr->hint, near)
                        : -1;
    if (nnear == 0) {
        st->rows_unshadowed++;
        whole_row(job, rig, row, pr, spec_row, out);
        return;
    }
    if (nnear > 0)
        own.cand = near, own.ncand = nnear, c.pr = &own;
    if (rc > 0) {
        light_of_parts(job, rig, row, pr, row_terms(spec_row), NULL, 0, &out->scale[0],
                       &out->scale[1], c.memo);
        c.unshadowed = out->scale;
        if (out->scale[0] > 0.0 && mean_err / out->scale[0] > mean_tol) {
            mean_tol = mean_err / out->scale[0];
            /* before any line is walked; not where a lobe is cut by the parts' ends (its
             * light is the render's tolerance's, and may be most of P's) */
            if (mean_tol > c.vis_tol && !spec_row)
                c.vis_tol = mean_tol, c.tol_x = cl_shadow_tol_x(rig, mean_tol);
        }
        cl_shadow_sector_init(&c.sector, c.u, t);
        if (job->set.penumbra_lines == 1)
            c.sector.state = -1; /* one line per pair: nothing to share */
    }
    for (int k = 0; k < 2; k++)
        c.density[k] = pr->tube_len > 0.0 ? out->scale[k] / pr->tube_len : 0.0;
    int lines = job->set.penumbra_lines;
    if (rc > 0 && lines > 0) {
        for (int k = 0; k < lines && rc >= 0; k++) {
            double o[2];
            rc = line_light(&c, t[0] + (k + 0.5) * (t[1] - t[0]) / lines, o);
            out->light[0] += o[0] / lines, out->light[1] += o[1] / lines;
        }
    } else if (rc > 0) {
        double edges[MAX_BREAKS + 2], o[3];
        int nedges = width_edges(rig, row, pr, c.u, t, edges);
        for (int m = 0; m < 3; m++)
            o[m] = rig->origin[m] + rig->row_offset[row] * rig->across[m] - pr->P[m];
        double rho = hypot(dot3(o, rig->across), dot3(o, rig->normal));
        c.xp = -dot3(o, rig->axis);
        c.arcs = rig->kind == CL_SOURCE_TUBE && job->set.diffuse_model == CL_DIFFUSE_CYLINDER;
        /* the specular mean keeps the render's tolerance (lobe_mean holds it to the row's
         * specular light) */
        double held[2] = {out->scale[0], out->scale[1] * job->set.tol / mean_tol};
        c.track = 1, c.w = t[1] - t[0], c.mean_tol = mean_tol;
        c.held[0] = held[0], c.held[1] = held[1];
        rc = mean_over(line_light, &c, edges, nedges, mean_tol, held, out->light);
        c.arcs = 0;
        double arcs = 0.0;
        if (rc == CL_OK)
            rc = end_arcs(&c, rho, t, &arcs);
        /* occlusion only takes light away: the row's light lies between none and its unshadowed
         * light, which the end arcs' correction (an estimate from the lines' ends) can overshoot
         * where P sees almost nothing of the row */
        out->light[0] = fmin(fmax(out->light[0] + arcs, 0.0), out->scale[0]);
        if (rc == CL_OK && spec_row)
            rc = lobe_mean(&c, t, edges, nedges, out->scale, &out->light[1]);
        release(c.arc_at, c.arc_buf), release(c.arc_ends, c.ends_buf);
        release(c.kept, c.kept_buf), release(c.kept_x, c.x_buf), release(c.tr, c.tr_buf);
    }
    if (rc < 0) {
        shade_error(job, pr->P, rig, row, rc);
        return;
    }
    st->shadow_lines += c.lines;
    st->tracked_lines += c.tracked_lines;
    st->line_nodes += c.walked.examined, st->line_splits += c.walked.split;
    st->line_leaves += c.walked.leaf, st->line_hidden += c.walked.hidden;
    if (c.lines > 0)
        st->rows_tested++, st->row_candidates += c.pr->cand ? c.pr->ncand : job->scene->npatches;
    if (c.lines > 3 && job->set.penumbra_lines == 0) /* the adaptive mean's least is three */
        st->rows_bisected++, st->bisected_lines += c.lines;
    if (c.whole)
        st->rows_unshadowed++;
    else
        st->rows_shadowed++;
    out->error[0] = c.error[0], out->error[1] = c.error[1];
    out->gap_error[0] = c.gap_error[0], out->gap_error[1] = c.gap_error[1];
    out->widest = c.widest;
}

#define MAX_TIGHTEN 1e3 /* the finest visibility asked for: the tolerance over this ... */
/* ... or over this where the specular term asks for it: the tail of a near-mirror's lobe seen past
 * an occluder's edge (n = 1e6, a 1 mm footprint on a 3 m tube 1 m away, 1.5 footprints of it
 * seen) moves by a tolerance of its light as the edge moves by tol / 2 footprints, 3e-8 m at
 * 1e-4: the visibility's tolerance 6e3 times finer (1e3 left it 1.45 tolerances off) */
#define MAX_TIGHTEN_LOBE 1e5
#define MAX_HELD 256    /* rows weighed together at a point (more: each on its own) */
#define MAX_PASSES 4    /* times a row is shaded again while its share stays too large */

/* What one point keeps while its rigs are shaded: its mirror direction, the self hint its rows
 * share, and one rig's point_rig (with its shadow candidates) at a time. */
typedef struct {
    shade_job *job;
    int64_t k;
    const cl_material *m;
    double R[3];
    int want_spec;
    cl_self_hint hint;
    int rig;                   /* the rig pr is set up for (-1: none) */
    int with_shadows;          /* and whether with its shadow candidates */
    point_rig pr;
    int32_t cand[MAX_CAND];
    double thin[16 * MAX_THIN];
} point_ctx;

/* Adds to pc->pr, set up for rig pc->rig, the rig's shadow candidates where the render has
 * shadows: eq. (4) once per point and rig, the patches inside the pyramid of P over the C-plane;
 * every row then tests only those (too many to list: test them all). 0 where they are refused
 * (the error set, pc->rig -1). */
static int rig_candidates(point_ctx *pc)
{
    shade_job *job = pc->job;
    const cl_rig *rig = &job->rigs[pc->rig];
    point_rig *pr = &pc->pr;
    pc->with_shadows = 1;
    if (!job->set.shadows)
        return 1;
    pr->ncand = cl_shadow_candidates(job->scene, rig, pr->P, pr->N, pc->cand, MAX_CAND);
    if (pr->ncand >= 0)
        pr->cand = pc->cand;
    else if (pr->ncand == CL_ERR_LIMIT)
        pr->cand = NULL, pr->ncand = -1;
    else {
        shade_error(job, pr->P, rig, -1, pr->ncand);
        pc->rig = -1;
        return 0;
    }
    pr->nthin = thin_candidates(job, rig, pr, pc->thin);
    return 1;
}

/* Sets pc->pr up for rig r at the point: 0 where none of its rows is shaded (no tubes, none of
 * its rows wanted, its emitting side facing away, its C-plane behind P's tangent plane, or its
 * shadow candidates refused). st NULL: set up again for a row's shading or refinement, which
 * counts nothing twice (it gave 1 the first time). shadows 0: without the shadow candidates (the
 * rows' unshadowed light only). */
static int rig_at_point(point_ctx *pc, int r, int base, cl_shade_stats *st, int shadows)
{
    shade_job *job = pc->job;
    const cl_rig *rig = &job->rigs[r];
    const double *P = job->P + 3 * pc->k, *N = job->N + 3 * pc->k;
    const cl_row_groups *g = job->groups;
    const uint8_t *mask = g && g->mask ? g->mask + pc->k * g->ngroups : NULL;
    pc->rig = -1;
    if (rig->nrows == 0 || rig->ntubes == 0)
        return 0; /* a rig without tubes emits nothing */
    /* a rig none of whose rows is wanted costs nothing (not even its shadow candidates) */
    int wanted = !mask || !st;
    for (int i = 0; !wanted && i < rig->nrows; i++)
        wanted = mask[g->group[base + i]] != 0;
    if (!wanted)
        return 0;
    double first = rig->row_offset[0], last = first;
    for (int i = 0; i < rig->nrows; i++) {
        first = fmin(first, rig->row_offset[i]);
        last = fmax(last, rig->row_offset[i]);
    }
    point_rig pr = {P, N, pc->R, pc->m, job->self_patch ? job->self_patch[pc->k] : -1, 0,
                    {0.0, -1.0}, NULL, -1, &pc->hint, rig->tube_x0[0],
                    rig->tube_x1[rig->ntubes - 1], 0.0, pc->thin, 0};
    for (int t = 0; t < rig->ntubes; t++)
        pr.tube_len += rig->tube_x1[t] - rig->tube_x0[t];
    double d[3] = {P[0] - rig->origin[0], P[1] - rig->origin[1], P[2] - rig->origin[2]};
    if (st)
        st->row_pairs += rig->nrows;
    /* the emitting side (normal = axis x across) must face P; and the C-plane must not lie
     * wholly behind the tangent plane */
    if (dot3(d, rig->normal) <= 0.0 || (behind(rig, first, pr.x0, pr.x1, P, N) &&
                                        behind(rig, last, pr.x0, pr.x1, P, N))) {
        if (st)
            st->rows_behind += rig->nrows;
        return 0;
    }
    /* eq. (10) across the rows, once per point: the band of row offsets the lobe can reach */
    pr.spec = pc->want_spec &&
              cl_specular_row_range(rig, P, pc->R, pc->m->exponent, job->set.tol, pr.band) == 1;
    pc->pr = pr, pc->rig = r, pc->with_shadows = 0;
    return !shadows || rig_candidates(pc);
}

/* Sets pc->pr up for rig r with its shadow candidates unless it is so already (a rig set up
 * without them gets only them). */
static int rig_ready(point_ctx *pc, int r)
{
    if (pc->rig == r)
        return pc->with_shadows || rig_candidates(pc);
    return rig_at_point(pc, r, 0, NULL, 1);
}

/* A row's estimate of the visibility's error in units of the budget (the larger of its two
 * components'). */
static double row_share(const row_result *r, const double budget[2])
{
    double share = 0.0;
    for (int k = 0; k < 2; k++)
        if (budget[k] > 0.0)
            share = fmax(share, r->error[k] / budget[k]);
    return share;
}

/* Which component makes the row's share (row_share): 1 where the specular lobe's does. */
static int share_component(const row_result *r, const double budget[2])
{
    return budget[1] > 0.0 && r->error[1] * budget[0] >= r->error[0] * budget[1];
}

/* The visibility's share of the error of the point's light: each row's estimate, summed over the
 * rows of every rig (held[0..n-1]), in units of the budget, the tolerance of the light at P (or
 * of DIM of its unshadowed light), in illuminance or in the specular lobe. The illuminance's
 * counts other_E, the light of the rows not shaded here (cl_row_groups: known to coherence,
 * interpolated or shaded in an earlier call), as when every row is shaded together; where a
 * sample's rows are shaded in k calls each call is held so, and their errors may add to k
 * budgets (an estimate, as coherence's test is). The estimate takes each
 * end's error at half of tol_x where most ends err by a quarter, so when it exceeds twice the
 * budget the rows with the largest shares are shaded again: as few as bring the others' sum
 * within half the budget, each with a visibility fine enough to bring its share to an equal part
 * of the other half, and its diffuse mean across the width held to the budget. So a row seen
 * through narrow gaps is refined where its light matters at P (under an object resting on the
 * floor every row is), and not where the other rows outshine it (a sliver deep in one row's
 * penumbra, or a facet of a light tunnel that the part hides from P while others light it). The
 * share falls in proportion to the visibility's tolerance where the light is even near the ends,
 * but more slowly where a narrow lobe's footprint lies within tol_x of one (line_light): a row
 * whose share is still above twice its part is shaded again, up to MAX_PASSES times. The rows
 * are refined rig by rig, pc set up again for each (rig_at_point). */
static void refine_rows(point_ctx *pc, row_result *held, int n, double other_E,
                        cl_shade_stats *st)
{
    shade_job *job = pc->job;
    double budget[2], share[MAX_HELD], total = 0.0;
    for (int k = 0; k < 2; k++) {
        double light = k == 0 ? other_E : 0.0, scale = 0.0;
        for (int i = 0; i < n; i++)
            light += held[i].light[k], scale += held[i].scale[k];
        budget[k] = job->set.tol * fmax(light, DIM * scale);
    }
    for (int i = 0; i < n; i++)
        total += share[i] = row_share(&held[i], budget);
    if (!(total > 2.0))
        return;
    int order[MAX_HELD]; /* by share, largest first: insertion (few rows, few points come here) */
    for (int i = 0; i < n; i++) {
        int j = i;
        for (; j > 0 && share[order[j - 1]] < share[i]; j--)
            order[j] = order[j - 1];
        order[j] = i;
    }
    int m = 0;
    while (m < n && total > 0.5)
        total -= share[order[m++]];
    double part = 0.5 / m;
    /* the rows to refine, rig by rig (each row's passes are its own: the order changes nothing) */
    for (int i = 1; i < m; i++)
        for (int j = i; j > 0 && held[order[j - 1]].rig > held[order[j]].rig; j--) {
            int t = order[j];
            order[j] = order[j - 1], order[j - 1] = t;
        }
    for (int j = 0; j < m; j++) {
        row_result *r = held + order[j];
        double f = 1.0, s = share[order[j]];
        double finest = 1.0 / (share_component(r, budget) ? MAX_TIGHTEN_LOBE : MAX_TIGHTEN);
        if (!(s > part))
            continue; /* within its part already (one of many small shares): shaded again, it
                       * would be held more coarsely than it was */
        if (!rig_ready(pc, r->rig))
            continue;
        const cl_rig *rig = &job->rigs[r->rig];
        double tol_x = cl_shadow_tol_x(rig, job->set.tol);
        for (int pass = 0; pass == 0 || (pass < MAX_PASSES && s > 2.0 * part && f > finest);
             pass++) {
            f *= part / s;
            /* a closed gap stays closed until the shadow stage's merge width (half of tol_x)
             * falls below it, its light in the estimate unchanged however much finer the
             * rest: where closed gaps make most of the component that sets the share (the
             * lobe's too: a near-mirror's footprint seen through a slit), fine enough for the
             * widest at once */
            int k = share_component(r, budget);
            if (r->gap_error[k] >= 0.5 * r->error[k] && r->widest > 0.0)
                f = fmin(f, r->widest / tol_x);
            f = fmax(f, finest);
            cl_shade_stats again;
            memset(&again, 0, sizeof again);
            /* the diffuse mean across the width, held to the render's tolerance of the row's
             * unshadowed light, may err by far more than the budget where P sees little (the
             * lines of one side of the width seeing a tube's end past an occluder, the others
             * nothing): it is held to the budget, or to the visibility's tolerance where that
             * is coarser */
            double mean_tol = job->set.tol;
            if (r->scale[0] > 0.0)
                mean_tol = fmin(mean_tol, fmax(job->set.tol * f, budget[0] / r->scale[0]));
            shade_row(job, rig, &pc->pr, job->set.tol * f, mean_tol, 0.0, r, &again);
            st->shadow_lines += again.shadow_lines;
            st->tracked_lines += again.tracked_lines;
            st->rows_tested += again.rows_tested, st->row_candidates += again.row_candidates;
            st->line_nodes += again.line_nodes, st->line_splits += again.line_splits;
            st->line_leaves += again.line_leaves, st->line_hidden += again.line_hidden;
            st->rows_bisected += again.rows_bisected;
            st->bisected_lines += again.bisected_lines;
            st->rows_refined++;
            s = row_share(r, budget);
        }
    }
}

static void add_row(const row_result *r, double *E, double *S, double *gE, double *gS)
{
    *E += r->light[0], *S += r->light[1];
    if (gE)
        gE[r->group] += r->light[0];
    if (gS)
        gS[r->group] += r->light[1];
}

#define DIM_ROWS_SHARE 0.25 /* of the tolerance of P's light, for the eased dim rows together */

/* How bright row `row` looks from P, to order the rows by (shade_dim_after): a line of the rig's
 * luminance times its diameter, over the tubes' length or twice the distance where that is
 * shorter, at the distance d of the row's nearest axis point, times the cosine there. An
 * estimate that costs a few products: the order changes which rows the mean is eased for, not
 * what the easing adds. */
static double row_brightness(const cl_rig *rig, int row, const double P[3], const double N[3],
                             double tube_len)
{
    double X[3], d[3];
    rig_point(rig, rig->row_offset[row], 0.0, X);
    double x = 0.0;
    for (int m = 0; m < 3; m++)
        x += (P[m] - X[m]) * rig->axis[m];
    x = fmin(fmax(x, rig->tube_x0[0]), rig->tube_x1[rig->ntubes - 1]);
    rig_point(rig, rig->row_offset[row], x, X);
    for (int m = 0; m < 3; m++)
        d[m] = X[m] - P[m];
    double d2 = dot3(d, d), dist = sqrt(d2), c = dot3(d, N);
    if (!(c > 0.0) || !(d2 > 0.0))
        return 0.0;
    return rig->luminance * 2.0 * rig->radius * fmin(tube_len, 2.0 * dist) * c / (dist * d2);
}

/* Shades the n held rows of a point, brightest first (row_brightness). The adaptive mean across
 * a row's width (cl_penumbra_mean) is held to the tolerance of the row's unshadowed illuminance,
 * but the point's light may err by the tolerance of that light: a row far dimmer than the
 * others (the far facets of a light tunnel, a row seen near the horizon) took as many lines as
 * the brightest to hold a mean that is a sliver of P's light. So once rows of illuminance L have
 * been shaded, each further row is held to DIM_ROWS_SHARE / n of the tolerance of L (its mean,
 * and its visible parts: shade_row's mean_err) where that is coarser than its own tolerance:
 * together they add at most DIM_ROWS_SHARE of the tolerance of P's light (L only grows), and a
 * row dimmer than L / n keeps few lines. L starts at other_E, the light of the rows coherence
 * knows here (interpolated, or shaded in an earlier call), as if they had been shaded first.
 * The specular mean keeps the render's tolerance (shade_row); the visibility's error estimate
 * goes to refine_rows as any row's, weighed against the same light. */
static void shade_dim_after(point_ctx *pc, row_result *held, const double *bright, int n,
                            double other_E, cl_shade_stats *st)
{
    shade_job *job = pc->job;
    int order[MAX_HELD];
    for (int i = 0; i < n; i++) { /* insertion, brightest first (stable: ties keep their order) */
        int j = i;
        for (; j > 0 && bright[order[j - 1]] < bright[i]; j--)
            order[j] = order[j - 1];
        order[j] = i;
    }
    double lit = other_E, tol = job->set.tol;
    for (int j = 0; j < n; j++) {
        row_result *r = held + order[j];
        if (!rig_ready(pc, r->rig)) {
            no_light(r);
            continue;
        }
        shade_row(job, &job->rigs[r->rig], &pc->pr, tol, tol, DIM_ROWS_SHARE * tol * lit / n, r,
                  st);
        lit += r->light[0];
    }
}

/* Shade point k: returns illuminance, adds specular radiance per unit k0 to *spec. The rows of
 * every rig are held (up to MAX_HELD, the rest weighed alone) until the visibility's error is
 * weighed against the light at P (refine_rows). */
static double shade_point(shade_job *job, int64_t k, const cl_material *m, double *spec,
                          cl_shade_stats *st)
{
    const double *P = job->P + 3 * k, *N = job->N + 3 * k;
    point_ctx pc;
    pc.job = job, pc.k = k, pc.m = m, pc.rig = -1, pc.with_shadows = 0;
    pc.R[0] = pc.R[1] = pc.R[2] = 0.0;
    pc.want_spec = m && job->set.specular &&
                   (m->specular[0] > 0 || m->specular[1] > 0 || m->specular[2] > 0);
    const cl_row_groups *g = job->groups;
    if (pc.want_spec && job->terms) {
        /* no group asks for the specular term here: no lobe to set up (its cone, eq. (10)) */
        int asked = 0;
        for (int i = 0; i < g->ngroups; i++)
            asked |= (job->terms[k * g->ngroups + i] & TERM_SPECULAR) != 0;
        pc.want_spec = asked;
    }
    if (pc.want_spec) {
        /* mirror direction of the view about the normal (the Phong lobe's axis, sec. 6) */
        const double *V = job->V + 3 * k;
        double nv = dot3(N, V);
        for (int c = 0; c < 3; c++)
            pc.R[c] = 2.0 * nv * N[c] - V[c];
        st->specular_points++;
    }
    cl_self_hint_init(&pc.hint);
    double E = 0.0;
    *spec = 0.0;
    const uint8_t *mask = g && g->mask ? g->mask + k * g->ngroups : NULL;
    double *gE = g && g->E ? g->E + k * g->ngroups : NULL;
    double *gS = g && g->S ? g->S + k * g->ngroups : NULL;
    for (int i = 0; g && i < g->ngroups; i++) {
        if (gE)
            gE[i] = 0.0;
        if (gS)
            gS[i] = 0.0;
    }
    row_result held[MAX_HELD];
    double brightness[MAX_HELD];
    int nheld = 0;
    /* where the mean across the width is adaptive, the rows are held unshaded with an estimate
     * of their brightness, their rigs set up without shadow candidates, and shaded brightest
     * first (shade_dim_after); else shaded as they come */
    int by_light = job->set.shadows && job->set.penumbra_lines == 0;
    for (int r = 0, base = 0; r < job->nrigs; base += job->rigs[r].nrows, r++) {
        if (!rig_at_point(&pc, r, base, st, !by_light))
            continue;
        const cl_rig *rig = &job->rigs[r];
        for (int row = 0; row < rig->nrows; row++) {
            int gi = g ? g->group[base + row] : 0;
            if (mask && !mask[gi])
                continue;
            if (behind(rig, rig->row_offset[row], pc.pr.x0, pc.pr.x1, P, N)) {
                st->rows_behind++;
                continue;
            }
            row_result one, *res = nheld < MAX_HELD ? &held[nheld++] : &one;
            res->rig = r, res->row = row, res->group = gi;
            res->terms = job->terms ? job->terms[k * g->ngroups + gi] : TERMS_BOTH;
            if (by_light && res != &one) {
                brightness[nheld - 1] = row_brightness(rig, row, P, N, pc.pr.tube_len);
                continue;
            }
            if (!rig_ready(&pc, r)) { /* its candidates refused: the error is set */
                nheld -= res != &one;
                continue;
            }
            shade_row(job, rig, &pc.pr, job->set.tol, job->set.tol, 0.0, res, st);
            if (res == &one) {
                refine_rows(&pc, res, 1, 0.0, st);
                add_row(res, &E, spec, gE, gS);
            }
        }
    }
    double other_E = g && g->other_E ? g->other_E[k] : 0.0;
    if (by_light)
        shade_dim_after(&pc, held, brightness, nheld, other_E, st);
    refine_rows(&pc, held, nheld, other_E, st);
    for (int i = 0; i < nheld; i++)
        add_row(&held[i], &E, spec, gE, gS);
    return E;
}

/* Radiance from the light at a point (NULL material: none): diffuse rho / pi (E + extra)
 * (Lambert; extra the illuminance of other lights, added as its own term) and specular k0 S, S the
 * lobe integral (sec. 6). */
static void radiance(const cl_material *m, double E, double S, double extra, double dif[3],
                     double spe[3])
{
    for (int c = 0; c < 3; c++) {
        dif[c] = m ? m->diffuse[c] / M_PI * E + m->diffuse[c] / M_PI * extra : 0.0;
        spe[c] = m ? m->specular[c] * S : 0.0;
    }
}

/* Is every value point k's shading gives finite? Each is finite for a valid scene, but a rig's
 * luminance times its size may exceed the range of doubles (a line source of radius 1e308): the
 * caller gets an error, never an infinite light. */
static int light_finite(const shade_job *job, int64_t k, double E, double spec)
{
    int ok = isfinite(E) && isfinite(spec);
    for (int g = 0; job->groups && g < job->groups->ngroups; g++)
        ok = ok && isfinite(job->groups->E[k * job->groups->ngroups + g]) &&
             isfinite(job->groups->S[k * job->groups->ngroups + g]);
    return ok;
}

static void shade_chunk(void *arg, int64_t item)
{
    shade_job *job = arg;
    if (job->pairs && job->pairs->cancel)
        return;
    cl_shade_stats st;
    memset(&st, 0, sizeof st);
    int64_t a = item * CHUNK, b = a + CHUNK < job->npoints ? a + CHUNK : job->npoints, pairs = 0;
    for (int64_t k = a; k < b; k++) {
        int mi = job->mat ? job->mat[k] : -1;
        const cl_material *m = mi >= 0 ? &job->mats[mi] : NULL;
        double spec, dif[3], spe[3];
        double E = shade_point(job, k, m, &spec, &st);
        st.points++;
        job->E[k] = E;
        radiance(m, E, spec, 0.0, dif, spe);
        for (int c = 0; c < 3; c++) {
            if (job->diffuse_out)
                job->diffuse_out[3 * k + c] = dif[c];
            if (job->specular_out)
                job->specular_out[3 * k + c] = spe[c];
        }
        for (int g = 0; job->pairs && g < job->groups->ngroups; g++) {
            int64_t at = k * job->groups->ngroups + g;
            /* coherence's pairs: a group's terms asked for apart count apart */
            pairs += job->terms ? !!(job->terms[at] & TERM_DIFFUSE) +
                                      !!(job->terms[at] & TERM_SPECULAR)
                                : job->groups->mask[at] != 0;
        }
        if (!light_finite(job, k, E, spec))
            cl_first_error_set(&job->error, CL_ERR_LIMIT, "point %lld: its light overflows the "
                               "range of doubles (a rig's luminance times its size too large)",
                               (long long)k);
    }
    add_stats(&job->stats, &st);
    if (job->pairs)
        __atomic_add_fetch(&job->pairs->done, pairs, __ATOMIC_RELAXED);
}

/* cl_shade's checks of what every point shares: the settings, rigs, materials and row groups. */
static int check_setup(const cl_scene *scene, const cl_rig *rigs, int32_t nrigs,
                       const cl_material *mats, int32_t nmats, const cl_shade_settings *set,
                       const cl_row_groups *groups, char *err, int errlen)
{
    if (set->shadows && !scene)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: shadows need a scene");
    if (set->shadow_method != CL_SHADOW_PENCIL && set->shadow_method != CL_SHADOW_CLIP)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: shadow_method %d is neither %d "
                       "(pencil) nor %d (clip)", set->shadow_method, CL_SHADOW_PENCIL,
                       CL_SHADOW_CLIP);
    if (set->penumbra_lines < 0 || set->penumbra_lines > MAX_LINES)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "cl_shade: penumbra_lines %d outside 0..%d",
                       set->penumbra_lines, MAX_LINES);
    if (!(set->tol > 0.0) || !(set->tol < 1.0))
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: tolerance %g outside (0, 1)", set->tol);
    if (set->diffuse_model != CL_DIFFUSE_CYLINDER && set->diffuse_model != CL_DIFFUSE_STRIP)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: unknown diffuse model %d",
                       set->diffuse_model);
    for (int r = 0; r < nrigs; r++) {
        char msg[160];
        int rc = cl_rig_check(&rigs[r], -1, msg, (int)sizeof msg);
        if (rc != CL_OK)
            return cl_fail(err, errlen, rc, "rig %d: %s", r, msg);
    }
    for (int i = 0; i < nmats; i++) {
        const cl_material *m = &mats[i];
        int ok = isfinite(m->exponent) && m->exponent >= 0.0;
        for (int c = 0; c < 3; c++)
            ok = ok && isfinite(m->diffuse[c]) && isfinite(m->specular[c]) &&
                 m->diffuse[c] >= 0.0 && m->specular[c] >= 0.0;
        if (!ok)
            return cl_fail(err, errlen, CL_ERR_ARG, "material %d: invalid values", i);
    }
    if (groups) {
        int64_t nrows = 0;
        for (int r = 0; r < nrigs; r++)
            nrows += rigs[r].nrows;
        if (groups->ngroups < 1 || groups->ngroups > CL_MAX_ROW_GROUPS)
            return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: row groups %d outside 1..%d",
                           groups->ngroups, CL_MAX_ROW_GROUPS);
        if (groups->nrows != nrows || (nrows && !groups->group))
            return cl_fail(err, errlen, CL_ERR_ARG,
                           "cl_shade: row groups list %d rows, the rigs have %lld",
                           groups->nrows, (long long)nrows);
        for (int64_t i = 0; i < nrows; i++)
            if (groups->group[i] < 0 || groups->group[i] >= groups->ngroups)
                return cl_fail(err, errlen, CL_ERR_ARG,
                               "cl_shade: row %lld: group %d outside [0, %d)", (long long)i,
                               groups->group[i], groups->ngroups);
    }
    return CL_OK;
}

/* cl_shade's checks of point k: its material, its patch, a finite position and a unit normal. */
static int check_point(const cl_scene *scene, int32_t nmats, int64_t k, const double P[3],
                       const double N[3], int mi, int self, char *err, int errlen)
{
    if (mi < -1 || mi >= nmats)
        return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: material %d outside [-1, %d)",
                       (long long)k, mi, nmats);
    if (scene && (self < -1 || self >= scene->npatches))
        return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: patch %d out of range",
                       (long long)k, self);
    for (int c = 0; c < 3; c++)
        if (!isfinite(P[c]) || !isfinite(N[c]))
            return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: position or normal not finite",
                           (long long)k);
    if (!(fabs(dot3(N, N) - 1.0) < 1e-6))
        return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: normal is not a unit vector",
                       (long long)k);
    return CL_OK;
}

int cl_shade(const cl_scene *scene, const cl_rig *rigs, int32_t nrigs, const cl_material *mats,
             int32_t nmats, int64_t npoints, const double *P, const double *N, const double *V,
             const int32_t *mat, const int32_t *self_patch, const cl_shade_settings *set,
             double *E, double *diffuse_out, double *specular_out,
             const cl_row_groups *groups, cl_shade_stats *stats,
             cl_progress *progress, char *err, int errlen)
{
    if (!set || !E || (npoints > 0 && (!P || !N)) || npoints < 0 || nrigs < 0 || nmats < 0 ||
        (nrigs && !rigs) || (nmats && !mats))
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: NULL or negative argument");
    int rc = check_setup(scene, rigs, nrigs, mats, nmats, set, groups, err, errlen);
    if (rc != CL_OK)
        return rc;
    int need_v = 0;
    for (int64_t k = 0; k < npoints; k++) {
        int mi = mat ? mat[k] : -1;
        rc = check_point(scene, nmats, k, P + 3 * k, N + 3 * k, mi,
                         self_patch ? self_patch[k] : -1, err, errlen);
        if (rc != CL_OK)
            return rc;
        need_v |= mi >= 0 && set->specular;
        const double *other = groups ? groups->other_E : NULL;
        if (other && !(other[k] >= 0.0 && isfinite(other[k])))
            return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: row groups' other_E %g is not a "
                           "finite illuminance >= 0", (long long)k, other[k]);
    }
    if (need_v && !V)
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade: specular needs view directions V");
    for (int64_t k = 0; need_v && k < npoints; k++)
        if ((mat ? mat[k] : -1) >= 0 && !finite3(V + 3 * k))
            return cl_fail(err, errlen, CL_ERR_ARG, "point %lld: view direction not finite",
                           (long long)k);
    shade_job job;
    memset(&job, 0, sizeof job);
    atomic_init(&job.error.code, CL_OK);
    job.scene = scene, job.rigs = rigs, job.nrigs = nrigs, job.mats = mats, job.nmats = nmats;
    job.npoints = npoints, job.P = P, job.N = N, job.V = V, job.mat = mat;
    job.self_patch = self_patch, job.set = *set, job.E = E;
    job.diffuse_out = diffuse_out, job.specular_out = specular_out, job.groups = groups;
    int64_t items = (npoints + CHUNK - 1) / CHUNK;
    if (progress) {
        progress->total = items;
        progress->done = 0;
    }
    rc = cl_parallel_for(items, set->threads, shade_chunk, &job, progress);
    if (stats)
        *stats = job.stats;
    if (rc == CL_OK)
        rc = cl_first_error_report(&job.error, err, errlen);
    if (rc == CL_ERR_CANCELLED)
        return cl_fail(err, errlen, rc, "cancelled");
    return rc;
}

/* cl_shade_image's exact shading of coherence's samples: cl_shade's work on the samples asked
 * for, their groups' light kept apart (the values per group: illuminance, lobe integral). */
typedef struct {
    shade_job job; /* the scene, rigs, materials and settings: the points are set per call */
    const cl_image_samples *img;
    const cl_camera *cam;
    int32_t ngroups; /* coherence's: the row groups', or twice as many (terms) */
    int32_t rgroups; /* the row groups' */
    int terms;       /* each row group's diffuse and specular terms refined apart */
    double *P, *N, *V, *E, *gE, *gS, *other_E;
    int32_t *mat, *self;
    uint8_t *row_terms; /* with terms: each row group's terms asked for (0: not asked for) */
    int64_t cap;
    char *err;
    int errlen;
} image_shading;

static int image_buffers(image_shading *s, int64_t n)
{
    if (n <= s->cap)
        return 1;
    free(s->P), free(s->N), free(s->V), free(s->E), free(s->gE), free(s->gS);
    free(s->mat), free(s->self), free(s->other_E), free(s->row_terms);
    size_t g = (size_t)s->rgroups, t = s->terms ? (size_t)n * g : 1;
    s->P = malloc((size_t)n * 3 * sizeof(double)), s->N = malloc((size_t)n * 3 * sizeof(double));
    s->V = malloc((size_t)n * 3 * sizeof(double)), s->E = malloc((size_t)n * sizeof(double));
    s->gE = malloc((size_t)n * g * sizeof(double)), s->gS = malloc((size_t)n * g * sizeof(double));
    s->mat = malloc((size_t)n * sizeof(int32_t)), s->self = malloc((size_t)n * sizeof(int32_t));
    s->other_E = malloc((size_t)n * sizeof(double));
    s->row_terms = malloc(t);
    s->cap = s->P && s->N && s->V && s->E && s->gE && s->gS && s->mat && s->self && s->other_E &&
                     s->row_terms
                 ? n
                 : 0;
    return s->cap > 0;
}

/* The view direction at P: toward the eye, or -forward for parallel rays. The norm's squares are
 * summed in order, as numpy's norm does, so the render is that of shading with numpy's V. */
static void view_direction(const cl_camera *cam, const double P[3], double V[3])
{
    if (cam->ortho) {
        for (int c = 0; c < 3; c++)
            V[c] = -cam->forward[c];
        return;
    }
    double d[3] = {cam->eye[0] - P[0], cam->eye[1] - P[1], cam->eye[2] - P[2]};
    double n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int c = 0; c < 3; c++)
        V[c] = d[c] / n;
}

static int shade_image_samples(void *ctx, int64_t n, const int32_t *ys, const int32_t *xs,
                               const uint8_t *mask, double *out, cl_progress *progress)
{
    image_shading *s = ctx;
    const cl_image_samples *img = s->img;
    const int G = s->ngroups;
    if (!image_buffers(s, n))
        return cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "shading: out of memory");
    for (int64_t i = 0; i < n; i++) {
        int64_t at = (int64_t)ys[i] * img->width + xs[i];
        int p = img->patch[at];
        memcpy(s->P + 3 * i, img->position + 3 * at, 3 * sizeof(double));
        memcpy(s->N + 3 * i, img->normal + 3 * at, 3 * sizeof(double));
        view_direction(s->cam, s->P + 3 * i, s->V + 3 * i);
        s->mat[i] = img->patch_material[p], s->self[i] = p;
        /* the groups not asked for hold their light where coherence knows it (cl_coherence_shade):
         * the rest of the light at P, which the shaded rows' tolerance is weighed against (an
         * interpolated value may dip below none by the tolerance beside a shadow: none) */
        s->other_E[i] = 0.0;
        for (int q = 0; q < G; q++)
            s->other_E[i] += mask[i * G + q] ? 0.0 : fmax(out[2 * (i * G + q)], 0.0);
    }
    shade_job job = s->job;
    cl_row_groups groups = *s->job.groups;
    const int R = s->rgroups; /* G, or G / 2 with terms */
    if (s->terms) /* coherence's group 2 r: row group r's diffuse term, 2 r + 1: its specular */
        for (int64_t i = 0; i < n * R; i++)
            s->row_terms[i] = (uint8_t)((mask[2 * i] ? TERM_DIFFUSE : 0) |
                                        (mask[2 * i + 1] ? TERM_SPECULAR : 0));
    /* a row group is asked for where any of its terms is (the mask's values are only tested
     * against 0) */
    groups.mask = s->terms ? s->row_terms : mask, groups.E = s->gE, groups.S = s->gS;
    groups.other_E = s->other_E;
    job.groups = &groups, job.pairs = progress, job.terms = s->terms ? s->row_terms : NULL;
    job.npoints = n, job.P = s->P, job.N = s->N, job.V = s->V, job.mat = s->mat;
    job.self_patch = s->self, job.E = s->E;
    memset(&job.stats, 0, sizeof job.stats);
    atomic_init(&job.error.code, CL_OK);
    int rc = cl_parallel_for((n + CHUNK - 1) / CHUNK, job.set.threads, shade_chunk, &job, NULL);
    add_stats(&s->job.stats, &job.stats);
    if (rc == CL_OK && progress->cancel)
        rc = CL_ERR_CANCELLED;
    if (rc == CL_OK)
        rc = cl_first_error_report(&job.error, s->err, s->errlen);
    if (rc != CL_OK)
        return rc;
    if (!s->terms)
        for (int64_t i = 0; i < n * G; i++)
            out[2 * i] = s->gE[i], out[2 * i + 1] = s->gS[i];
    else /* each term in its own group, the other channel none (the film sums the groups) */
        for (int64_t i = 0; i < n * R; i++) {
            out[4 * i] = s->gE[i], out[4 * i + 1] = 0.0;
            out[4 * i + 2] = 0.0, out[4 * i + 3] = s->gS[i];
        }
    return CL_OK;
}

/* The film: the samples' light combined into pixels. */
typedef struct {
    const cl_image_samples *img;
    const cl_material *mats;
    const float *vals; /* per sample and group: illuminance, lobe integral */
    int G;
    double *E, *diffuse, *specular;
} film;

/* Sample k's illuminance and radiance: its groups summed in double, in order, the other lights'
 * illuminance added; 0 where no surface. */
static void sample_light(const film *f, int64_t k, double *E, double dif[3], double spe[3])
{
    const cl_image_samples *img = f->img;
    int p = img->patch[k], mi = p >= 0 ? img->patch_material[p] : -1;
    *E = 0.0;
    for (int c = 0; c < 3; c++)
        dif[c] = spe[c] = 0.0;
    if (p < 0)
        return;
    const float *v = f->vals + k * f->G * 2;
    double e = v[0], sp = v[1], extra = img->extra_E ? img->extra_E[k] : 0.0;
    for (int g = 1; g < f->G; g++)
        e += v[2 * g], sp += v[2 * g + 1];
    *E = e + extra;
    radiance(mi >= 0 ? &f->mats[mi] : NULL, e, sp, extra, dif, spe);
}

/* One row of pixels: the means over each pixel's aa x aa samples, summed row of samples by row,
 * left to right, then divided (the order of the Python film's strided sums, so that the image is
 * the same); illuminance over the samples that see a surface. */
static void film_row(void *arg, int64_t py)
{
    const film *f = arg;
    const int aa = f->img->aa, W = f->img->width, pw = W / aa;
    const double n = (double)aa * aa;
    for (int px = 0; px < pw; px++) {
        double e = 0.0, hit = 0.0, dif[3] = {0.0}, spe[3] = {0.0};
        for (int i = 0; i < aa; i++)
            for (int j = 0; j < aa; j++) {
                int64_t k = (py * aa + i) * (int64_t)W + px * aa + j;
                double se, sd[3], ss[3];
                sample_light(f, k, &se, sd, ss);
                e += se, hit += f->img->patch[k] >= 0;
                for (int c = 0; c < 3; c++)
                    dif[c] += sd[c], spe[c] += ss[c];
            }
        int64_t at = py * pw + px;
        f->E[at] = hit / n > 0.0 ? (e / n) / (hit / n) : NAN;
        for (int c = 0; c < 3; c++)
            f->diffuse[3 * at + c] = dif[c] / n, f->specular[3 * at + c] = spe[c] / n;
    }
}

/* The checks of an image's samples: the arrays, the patches and materials they name, finite
 * positions and unit normals where a surface is seen. */
static int check_image(const cl_scene *scene, int32_t nmats, const cl_camera *cam,
                       const cl_image_samples *img, char *err, int errlen)
{
    if (!cam || !img || !img->patch || !img->position || !img->normal ||
        (img->npatches > 0 && (!img->patch_material || !img->patch_surface)))
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade_image: an argument is missing");
    if (img->height < 1 || img->width < 1 || img->npatches < 0 || img->aa < 1 ||
        img->height % img->aa || img->width % img->aa ||
        (scene && img->npatches != scene->npatches))
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade_image: %d x %d samples (%d a pixel "
                       "side) of %d patches (the scene has %d)", img->width, img->height,
                       img->aa, img->npatches, scene ? scene->npatches : 0);
    for (int c = 0; c < 3; c++)
        if (!isfinite(cam->eye[c]) || !isfinite(cam->forward[c]))
            return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade_image: camera not finite");
    for (int p = 0; p < img->npatches; p++)
        if (img->patch_material[p] < -1 || img->patch_material[p] >= nmats ||
            img->patch_surface[p] < 0)
            return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade_image: patch %d: material %d "
                           "outside [-1, %d) or surface %d negative", p, img->patch_material[p],
                           nmats, img->patch_surface[p]);
    for (int64_t k = 0; k < (int64_t)img->height * img->width; k++) {
        int p = img->patch[k];
        if (p < -1 || p >= img->npatches)
            return cl_fail(err, errlen, CL_ERR_ARG, "sample %lld: patch %d outside [-1, %d)",
                           (long long)k, p, img->npatches);
        if (img->extra_E && !(img->extra_E[k] >= 0.0 && isfinite(img->extra_E[k])))
            return cl_fail(err, errlen, CL_ERR_ARG, "sample %lld: extra illuminance %g",
                           (long long)k, img->extra_E[k]);
        if (p < 0)
            continue;
        int rc = check_point(scene, nmats, k, img->position + 3 * k, img->normal + 3 * k,
                             img->patch_material[p], p, err, errlen);
        if (rc != CL_OK)
            return rc;
    }
    return CL_OK;
}

int cl_shade_image(const cl_scene *scene, const cl_rig *rigs, int32_t nrigs,
                   const cl_material *mats, int32_t nmats, const cl_camera *cam,
                   const cl_image_samples *img, const cl_shade_settings *set,
                   const cl_row_groups *groups, int32_t cell, double *E, double *diffuse,
                   double *specular, cl_coherence_counts *counts, cl_shade_stats *stats,
                   cl_progress *progress, char *err, int errlen)
{
    if (!set || !groups || !E || !diffuse || !specular || !counts || nrigs < 0 || nmats < 0 ||
        (nrigs && !rigs) || (nmats && !mats))
        return cl_fail(err, errlen, CL_ERR_ARG, "cl_shade_image: NULL or negative argument");
    int rc = check_setup(scene, rigs, nrigs, mats, nmats, set, groups, err, errlen);
    if (rc == CL_OK)
        rc = check_image(scene, nmats, cam, img, err, errlen);
    if (rc != CL_OK)
        return rc;
    const int64_t HW = (int64_t)img->height * img->width;
    /* Without shadows a row group's terms are refined apart (while the groups fit twice in
     * CL_MAX_ROW_GROUPS): the diffuse light is smooth across the highlights that make most of
     * the cells split (the stripes of a glossy paint), so it is interpolated there while the
     * specular term is shaded exactly, and the diffuse term (the cylinder's closed form,
     * diffuse.c: most of an unshadowed sample's cost under a narrow lobe, less under a broad one)
     * is shaded at fewer samples. With shadows both terms come from the same visible parts, which
     * are the cost: they are shaded together. */
    const int terms = !set->shadows && set->specular &&
                      2 * groups->ngroups <= CL_MAX_ROW_GROUPS;
    const int G = groups->ngroups * (terms ? 2 : 1);
    /* what the error test watches, per group: the illuminance and the radiance (diffuse +
     * specular, summed over the colour channels) of the sample's material; the last: none */
    double *measure = malloc(((size_t)nmats + 1) * 4 * sizeof *measure);
    int32_t *surface = malloc((size_t)HW * sizeof *surface);
    int32_t *index = malloc((size_t)HW * sizeof *index);
    float *vals = calloc((size_t)HW * G * 2, sizeof *vals);
    image_shading s;
    memset(&s, 0, sizeof s);
    if (!measure || !surface || !index || !vals) {
        rc = cl_fail(err, errlen, CL_ERR_NOMEM, "cl_shade_image: out of memory");
        goto out;
    }
    for (int i = 0; i <= nmats; i++) {
        const double *rho = i < nmats ? mats[i].diffuse : NULL, *ks = i < nmats ? mats[i].specular
                                                                                   : NULL;
        double *m = measure + 4 * i;
        m[0] = 1.0, m[1] = 0.0;
        m[2] = rho ? (rho[0] + rho[1] + rho[2]) / M_PI : 0.0;
        m[3] = ks ? ks[0] + ks[1] + ks[2] : 0.0;
    }
    for (int64_t k = 0; k < HW; k++) {
        int p = img->patch[k], mi = p >= 0 ? img->patch_material[p] : -1;
        surface[k] = p >= 0 ? img->patch_surface[p] : -1;
        index[k] = mi >= 0 ? mi : nmats;
    }
    s.job.scene = scene, s.job.rigs = rigs, s.job.nrigs = nrigs, s.job.mats = mats;
    s.job.nmats = nmats, s.job.set = *set, s.job.groups = groups;
    s.img = img, s.cam = cam, s.ngroups = G, s.rgroups = groups->ngroups, s.terms = terms;
    s.err = err, s.errlen = errlen;
    cl_coherence_grid grid = {img->height, img->width, G, 2, surface, nmats + 1, 2, index,
                              measure, set->tol, cell, set->threads};
    rc = cl_coherence(&grid, shade_image_samples, &s, vals, counts, progress, err, errlen);
    if (stats)
        *stats = s.job.stats;
    if (rc != CL_OK)
        goto out;
    film f = {img, mats, vals, G, E, diffuse, specular};
    rc = cl_parallel_for(img->height / img->aa, set->threads, film_row, &f, NULL);
out:
    free(measure), free(surface), free(index), free(vals);
    free(s.P), free(s.N), free(s.V), free(s.E), free(s.gE), free(s.gS), free(s.mat), free(s.self);
    free(s.other_E), free(s.row_terms);
    return rc;
}
