/* Image-space coherence (cl_coherence): shade a subset of the samples exactly and interpolate the
 * rest where an error test says the interpolation is within the tolerance.
 *
 * Neighbouring samples on one smooth surface see nearly the same light, so each group of lamp
 * rows is a smooth function over the sample grid except along its own shadow and highlight edges,
 * silhouettes and surface boundaries. The grid is covered by cells of at most `cell` samples a
 * side, refined as a quadtree, each group on its own: a group of a cell is interpolated
 * biquadratically from the cell's nine nodes (corners, side midpoints, centre: a bilinear
 * interpolant errs by the light's curvature, h^2 f'' / 8, a biquadratic one by its third
 * derivative) where its error at twelve test points (the quarters' centres and the midpoints of the
 * sides' halves, where a quadratic interpolant errs most; the nodes of the cell's children) is
 * within tol (|exact| + DARK M), M the largest value on the coarsest lattice, and the cell sees one
 * surface. Otherwise the groups with the smallest errors are interpolated as long as their errors
 * fit in half the cell's budget, and the cell splits into four with the others open and the budget
 * left, or into two across an edge of the light or a boundary between surfaces that runs along a
 * row or a column of samples (split_of). A cell of at most 2 x 2 samples is all nodes: exact. The
 * test is an estimate, not a bound: a feature narrower than a quarter of a cell that misses all
 * twelve test points can be smoothed away; cell 1 shades every sample. */
#include "cl_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The Lagrange weights at t of the quadratic through nodes a <= m <= b, for the error test and the
 * fill alike (so that a cell is filled with the interpolant it was tested with): linear between a
 * and b where the side is too short for a midpoint, the value at a where a == b. */
static void side_weights(double t, double a, double m, double b, double w[3])
{
    if (m > a && b > m) {
        double sa = m - a, sm = b - m, sb = b - a;
        w[0] = (t - m) * (t - b) / (sa * sb);
        w[1] = (t - a) * (t - b) / (-sa * sm);
        w[2] = (t - a) * (t - m) / (sb * sm);
    } else {
        double sb = b - a > 1.0 ? b - a : 1.0;
        w[0] = 1.0 - (t - a) / sb, w[1] = 0.0, w[2] = (t - a) / sb;
    }
}

/* The five positions along a cell's side: its ends, its midpoint (these three are the nodes of
 * the cell's interpolant) and the midpoints of its halves (the test points' coordinates, and the
 * nodes of its children, so that no exact value is wasted when the cell splits). */
static void side_nodes(int a0, int a1, int out[5])
{
    int am = (a0 + a1) / 2;
    out[0] = a0, out[1] = (a0 + am) / 2, out[2] = am, out[3] = (am + a1) / 2, out[4] = a1;
}

/* The values of a cell's nine nodes (X[0, 2, 4] x Y[0, 2, 4], side_nodes), row by row: each
 * points at that sample's gc values (every group and channel). */
static void cell_nodes(const float *vals, int32_t W, int64_t gc, const int X[5], const int Y[5],
                       const float *node[9])
{
    for (int b = 0; b < 3; b++)
        for (int a = 0; a < 3; a++)
            node[3 * b + a] = vals + ((int64_t)Y[2 * b] * W + X[2 * a]) * gc;
}

#define DARK 1e-3 /* below this share of M, errors are held to tol of that share */
#define TESTS 12
#define MAX_K 4   /* quantities the error test watches per group */
#define MAX_C 4   /* channels per group it takes (a render has two) */

typedef struct {
    const float *vals;
    int32_t W, G, C, K;
    const int32_t *index;
    const double *measure;
    double tol;
    const double *top;
    int64_t ncells;
    const int32_t *cells;
    const uint8_t *same, *open;
    double *budget;
    uint8_t *ok, *split;
} judge_job;

/* The quantities (K) of group g at sample `at`: measure[index[at]] (K x C) times the values v
 * (the group's C channels at that sample, or their interpolant). */
static inline void measured(const judge_job *j, int C, int K, int64_t at, const double *v,
                            double *q)
{
    const double *m = j->measure + (int64_t)j->index[at] * K * C;
    for (int k = 0; k < K; k++) {
        double s = m[k * C] * v[0];
        for (int c = 1; c < C; c++)
            s += m[k * C + c] * v[c];
        q[k] = s;
    }
}

/* How a cell with failing groups splits: in four, or in two across one direction only where the
 * failing groups' light varies along that direction alone. Such light (a shadow or highlight
 * edge, a kink, running along x) errs by the same amount at every test point of a row of them,
 * whatever x, and not at all on the cell's bottom and top sides (TY 0 and 4, on the rows of
 * nodes): where the errors of the failing groups' sum are so (within `limit`, the share a
 * child's group is held to) and beyond `limit` somewhere, halving the height resolves the edge
 * with about a third of the new exact samples four quarters would need (a cell of 9 x 9 samples:
 * 16, not 44), and each half is judged by its own twelve test points like any cell. An oblique
 * edge errs differently along a row: four quarters. */
enum { SPLIT_BOTH, SPLIT_X, SPLIT_Y }; /* SPLIT_X: halve the width only, SPLIT_Y: the height */

/* The test points (indices into TX, TY) of a row or column: the two lines of test points across
 * y (Y[1], Y[3]), then across x (X[1], X[3]), four each; and the four of the two sides on the
 * nodes' lines, along x (TY 0 and 4), then along y (TX 0 and 4). */
static const int LINE[4][4] = {{0, 1, 8, 10}, {2, 3, 9, 11}, {0, 2, 4, 6}, {1, 3, 5, 7}};
static const int ON_NODES[2][4] = {{4, 5, 6, 7}, {8, 9, 10, 11}};

static int split_of(const double e[][TESTS * MAX_K], const double *allowed, const uint8_t *open,
                    const uint8_t *ok, int G, int K, double limit)
{
    double sum[TESTS * MAX_K] = {0.0}, worst = 0.0;
    for (int tk = 0; tk < TESTS * K; tk++) {
        for (int g = 0; g < G; g++)
            sum[tk] += open[g] && !ok[g] ? e[g][tk] : 0.0;
        worst = fmax(worst, fabs(sum[tk]));
        if (!(allowed[tk] > 0.0))
            return SPLIT_BOTH;
    }
    if (!(worst > limit))
        return SPLIT_BOTH; /* failing for the budget alone */
    /* d: 0 light varying along y alone (halve the height), 1 along x alone (the width); the
     * errors along a line compared in light, not in units of each point's budget (which follows
     * the light itself) */
    for (int d = 0; d < 2; d++) {
        int one = 1;
        for (int k = 0; k < K && one; k++) {
            for (int i = 0; i < 4; i++)
                one &= fabs(sum[ON_NODES[d][i] * K + k]) <= limit;
            for (int l = 2 * d; l < 2 * d + 2; l++) {
                double lo = INFINITY, hi = -INFINITY, least = INFINITY;
                for (int i = 0; i < 4; i++) {
                    int tk = LINE[l][i] * K + k;
                    lo = fmin(lo, sum[tk] * allowed[tk]), hi = fmax(hi, sum[tk] * allowed[tk]);
                    least = fmin(least, allowed[tk]);
                }
                one &= hi - lo <= limit * least;
            }
        }
        if (one)
            return d == 0 ? SPLIT_Y : SPLIT_X;
    }
    return SPLIT_BOTH;
}

/* One cell: the signed error of each open group's biquadratic interpolant at the twelve test
 * points in units of the whole budget there (tol (|exact| + DARK M), |exact| the light of all
 * groups), then the choice: every open group passes when the error of their sum fits the
 * cell's budget at every test point; otherwise the groups with the smallest errors pass as long as
 * the error of their sum stays within half of it, and what it uses is taken from the budget. */
static inline __attribute__((always_inline)) void judge_cell(const judge_job *j, int64_t n, int C,
                                                            int K)
{
    const int32_t *cell = j->cells + 4 * n;
    const int G = j->G, TK = TESTS * K;
    const int64_t gc = (int64_t)G * C;
    const uint8_t *open = j->open + n * G;
    uint8_t *ok = j->ok + n * G;
    int X[5], Y[5];
    side_nodes(cell[0], cell[2], X);
    side_nodes(cell[1], cell[3], Y);
    static const int TX[TESTS] = {1, 3, 1, 3, 1, 3, 1, 3, 0, 0, 4, 4};
    static const int TY[TESTS] = {1, 1, 3, 3, 0, 0, 4, 4, 1, 3, 1, 3};
    double e[CL_MAX_ROW_GROUPS][TESTS * MAX_K], allow[TESTS * MAX_K];
    const float *node[9];
    cell_nodes(j->vals, j->W, gc, X, Y, node);
    for (int t = 0; t < TESTS; t++) {
        int tx = X[TX[t]], ty = Y[TY[t]];
        int64_t at = (int64_t)ty * j->W + tx;
        double wx[3], wy[3], exact[CL_MAX_ROW_GROUPS][MAX_K], sum[MAX_K] = {0.0};
        side_weights(tx, X[0], X[2], X[4], wx);
        side_weights(ty, Y[0], Y[2], Y[4], wy);
        /* the budget counts every group's light, the closed ones' too (they are exact here);
         * only the open groups are interpolated */
        for (int g = 0; g < G; g++) {
            double v[MAX_C], guess[MAX_C] = {0.0}, q[MAX_K]; /* C >= 1: -O3 cannot tell */
            for (int c = 0; c < C; c++)
                v[c] = j->vals[at * gc + g * C + c];
            measured(j, C, K, at, v, exact[g]);
            for (int k = 0; k < K; k++)
                sum[k] += exact[g][k];
            if (!open[g])
                continue;
            for (int c = 0; c < C; c++) {
                double s = 0.0;
                for (int b = 0; b < 3; b++)
                    for (int a = 0; a < 3; a++)
                        s += wy[b] * wx[a] * node[3 * b + a][g * C + c];
                guess[c] = s;
            }
            measured(j, C, K, at, guess, q);
            for (int k = 0; k < K; k++)
                e[g][t * K + k] = exact[g][k] - q[k];
        }
        for (int k = 0; k < K; k++) {
            double allowed = allow[t * K + k] = j->tol * (fabs(sum[k]) + DARK * j->top[k]);
            for (int g = 0; g < G; g++) {
                if (!open[g])
                    continue;
                double *x = &e[g][t * K + k];
                /* an error where nothing is allowed, or not a number, never passes */
                *x = allowed > 0.0 ? *x / allowed : (*x != 0.0 ? INFINITY : 0.0);
                if (isnan(*x))
                    *x = INFINITY;
            }
        }
    }
    double budget = j->budget[n], worst = 0.0, key[CL_MAX_ROW_GROUPS];
    int same = j->same[n] != 0, order[CL_MAX_ROW_GROUPS], m = 0;
    for (int tk = 0; tk < TK; tk++) {
        double s = 0.0;
        for (int g = 0; g < G; g++)
            s += open[g] ? e[g][tk] : 0.0;
        worst = fmax(worst, fabs(s));
    }
    int all = same && worst <= budget;
    for (int g = 0; g < G; g++) {
        ok[g] = all && open[g];
        if (!(same && open[g]))
            continue;
        key[g] = 0.0;
        for (int tk = 0; tk < TK; tk++)
            key[g] = fmax(key[g], fabs(e[g][tk]));
        int i = m++; /* insertion by the group's largest error, stable */
        for (; i > 0 && key[order[i - 1]] > key[g]; i--)
            order[i] = order[i - 1];
        order[i] = g;
    }
    double run[TESTS * MAX_K] = {0.0}, spent = 0.0;
    for (int i = 0; i < m; i++) {
        double s = 0.0;
        for (int tk = 0; tk < TK; tk++) {
            run[tk] += e[order[i]][tk];
            s = fmax(s, fabs(run[tk]));
        }
        if (!(s <= budget / 2))
            break;
        ok[order[i]] = 1, spent = fmax(spent, s);
    }
    j->budget[n] = budget - spent;
    if (same)
        j->split[n] = (uint8_t)split_of(e, allow, open, ok, G, K, j->budget[n] / 2);
}

static void judge_chunk(void *arg, int64_t k)
{
    const judge_job *j = arg;
    int64_t end = (k + 1) * 256 < j->ncells ? (k + 1) * 256 : j->ncells;
    /* a render's two channels and two quantities as constants: loops the compiler unrolls */
    for (int64_t n = k * 256; n < end; n++)
        if (j->C == 2 && j->K == 2)
            judge_cell(j, n, 2, 2);
        else
            judge_cell(j, n, j->C, j->K);
}


/* Cells judged at once: their nodes and test points are shaded in one call of the shading (so a
 * sample shared by several of them is shaded once, with every group any of them asks for). */
#define CELLS_AT_ONCE (1 << 14)
#define NODES 17 /* per cell: the five nodes besides the corners, then the twelve test points */

/* A level of the quadtree: cells (x0, y0, x1, y1), the groups still open in each (bits), and the
 * budget each has left (in units of the whole budget). */
typedef struct {
    int64_t n, cap;
    int32_t *cell;
    uint64_t *open;
    double *budget;
} level;

typedef struct {
    const cl_coherence_grid *g;
    cl_coherence_shade shade;
    void *ctx;
    float *vals;
    uint8_t *done, *filled; /* per (sample, group): shaded exactly; interpolated */
    int32_t *sh, *sv;       /* summed tables of the surface changes along x (H+1 x W), y (H x W+1) */
    uint64_t *need;         /* per sample: the groups asked for in the pass being gathered */
    int64_t *list, nlist, cap_list;
    int32_t *ys, *xs;       /* the pass's samples, their groups (mask) and exact values (out) */
    uint8_t *mask;
    double *out;
    int64_t cap_batch;
    int64_t exact, open;    /* (sample, group) pairs shaded exactly; neither shaded nor filled */
    int64_t fresh;          /* the pairs shaded exactly that were open (the progress's done) */
    double top[MAX_K];
    cl_coherence_counts *counts;
    cl_progress *progress, local;
    char *err;
    int errlen;
} coh;

static int grow(void **p, int64_t *cap, int64_t need, size_t size)
{
    if (need <= *cap)
        return 1;
    int64_t c = need > 2 * *cap ? need : 2 * *cap;
    void *q = realloc(*p, (size_t)c * size);
    if (!q)
        return 0;
    *p = q, *cap = c;
    return 1;
}

static int level_push(level *l, int x0, int y0, int x1, int y1, uint64_t open, double budget)
{
    int64_t cap = l->cap;
    if (l->n == l->cap) {
        int64_t c = cap ? 2 * cap : 1024;
        int32_t *cell = realloc(l->cell, (size_t)c * 4 * sizeof *cell);
        if (cell)
            l->cell = cell;
        uint64_t *o = realloc(l->open, (size_t)c * sizeof *o);
        if (o)
            l->open = o;
        double *b = realloc(l->budget, (size_t)c * sizeof *b);
        if (b)
            l->budget = b;
        if (!cell || !o || !b)
            return 0;
        l->cap = c;
    }
    int32_t *c = l->cell + 4 * l->n;
    c[0] = x0, c[1] = y0, c[2] = x1, c[3] = y1;
    l->open[l->n] = open, l->budget[l->n] = budget;
    l->n++;
    return 1;
}

static void level_free(level *l)
{
    free(l->cell), free(l->open), free(l->budget);
    memset(l, 0, sizeof *l);
}

static void report(coh *s)
{
    s->progress->total = s->fresh + s->open;
    s->progress->done = s->fresh;
}

/* Ask for the groups `bits` at sample (x, y), for the pass being gathered (not those it has
 * exactly already, nor any where no surface is seen); the pairs not asked for yet are counted in
 * *tally (the level of the cell that asks first: pairs_by_side, the lattice or the misses). */
static int ask(coh *s, int x, int y, uint64_t bits, int64_t *tally)
{
    const cl_coherence_grid *g = s->g;
    int64_t at = (int64_t)y * g->width + x;
    if (g->surface[at] < 0)
        return 1;
    for (int k = 0; k < g->groups; k++)
        if (s->done[at * g->groups + k])
            bits &= ~((uint64_t)1 << k);
    if (!bits)
        return 1;
    if (!s->need[at]) {
        if (!grow((void **)&s->list, &s->cap_list, s->nlist + 1, sizeof *s->list))
            return 0;
        s->list[s->nlist++] = at;
    }
    for (uint64_t fresh = bits & ~s->need[at]; fresh; fresh &= fresh - 1)
        (*tally)++;
    s->need[at] |= bits;
    return 1;
}

/* Shade the samples of the pass gathered by ask() with a pair interpolated already (again: a
 * node or test point of a cell on an edge that a neighbour accepted before filled), or the
 * others, in one call of the shading, each sample with all the groups asked for (a sample's rows
 * are weighed together: shading them apart would change their light). The first are shaded with
 * a progress of their own, not shown: the progress counts the pairs that were open, which bound
 * the pairs left (so it rises monotonically and is never ahead of the work), and the shading adds
 * each pair it shades. */
static int shade_batch(coh *s, int again)
{
    const cl_coherence_grid *g = s->g;
    const int G = g->groups, C = g->channels, W = g->width;
    int64_t m = 0, pairs = 0;
    for (int64_t i = 0; i < s->nlist; i++) {
        int64_t at = s->list[i];
        int filled = 0;
        for (int k = 0; k < G; k++)
            filled |= ((s->need[at] >> k) & 1) && s->filled[at * G + k];
        if (filled != again)
            continue;
        for (int k = 0; k < G; k++)
            s->mask[m * G + k] = (s->need[at] >> k) & 1, pairs += s->mask[m * G + k];
        s->ys[m] = (int32_t)(at / W), s->xs[m] = (int32_t)(at % W), m++;
    }
    if (!m)
        return CL_OK;
    memset(s->out, 0, (size_t)m * G * C * sizeof *s->out);
    /* the groups not asked for hold their values where known (cl_coherence_shade) */
    for (int64_t i = 0; i < m; i++) {
        int64_t at = (int64_t)s->ys[i] * W + s->xs[i];
        for (int k = 0; k < G; k++)
            if (!s->mask[i * G + k] && (s->done[at * G + k] || s->filled[at * G + k]))
                for (int c = 0; c < C; c++)
                    s->out[(i * G + k) * C + c] = s->vals[(at * G + k) * C + c];
    }
    cl_progress quiet;
    memset(&quiet, 0, sizeof quiet);
    quiet.cancel = s->progress->cancel;
    int rc = s->shade(s->ctx, m, s->ys, s->xs, s->mask, s->out, again ? &quiet : s->progress);
    if (rc != CL_OK) {
        report(s);
        if (rc == CL_ERR_CANCELLED || s->progress->cancel)
            return cl_fail(s->err, s->errlen, CL_ERR_CANCELLED, "cancelled");
        /* the shading wrote its own message */
        return rc;
    }
    for (int64_t i = 0; i < m; i++) {
        int64_t at = (int64_t)s->ys[i] * W + s->xs[i];
        for (int k = 0; k < G; k++) {
            if (!s->mask[i * G + k])
                continue;
            int64_t q = at * G + k;
            for (int c = 0; c < C; c++)
                s->vals[q * C + c] = (float)s->out[(i * G + k) * C + c];
            s->done[q] = 1;
            s->fresh += !s->filled[q], s->open -= !s->filled[q];
        }
    }
    s->exact += pairs;
    report(s);
    return CL_OK;
}

/* Shade the pass gathered by ask(): the samples with a pair interpolated already, then the
 * others. */
static int shade_pass(coh *s)
{
    const cl_coherence_grid *g = s->g;
    const int G = g->groups, C = g->channels;
    int64_t n = s->nlist;
    int rc = CL_OK;
    if (s->progress->cancel)
        rc = cl_fail(s->err, s->errlen, CL_ERR_CANCELLED, "cancelled");
    if (rc == CL_OK && n && grow((void **)&s->ys, &s->cap_batch, n, sizeof *s->ys)) {
        int64_t cap = s->cap_batch;
        int32_t *xs = realloc(s->xs, (size_t)cap * sizeof *xs);
        if (xs)
            s->xs = xs;
        uint8_t *mask = realloc(s->mask, (size_t)cap * G);
        if (mask)
            s->mask = mask;
        double *out = realloc(s->out, (size_t)cap * G * C * sizeof *out);
        if (out)
            s->out = out;
        if (!xs || !mask || !out)
            rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
    } else if (rc == CL_OK && n)
        rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
    for (int again = 1; again >= 0 && rc == CL_OK && n; again--)
        rc = shade_batch(s, again);
    for (int64_t i = 0; i < n; i++)
        s->need[s->list[i]] = 0;
    s->nlist = 0;
    return rc;
}

/* The sum over the rectangle of rows y0..y1-1, columns x0..x1-1 of a summed table of width w. */
static int64_t rect(const int32_t *t, int w, int y0, int y1, int x0, int x1)
{
    return (int64_t)t[(int64_t)y1 * w + x1] - t[(int64_t)y0 * w + x1] - t[(int64_t)y1 * w + x0] +
           t[(int64_t)y0 * w + x0];
}

/* The changes of surface between neighbouring samples inside the cell (corners inclusive):
 * along x (between a sample and the next one in its row), along y. */
static void surface_changes(const coh *s, const int32_t *c, int64_t n[2])
{
    int W = s->g->width;
    n[0] = rect(s->sh, W, c[1], c[3] + 1, c[0], c[2]);
    n[1] = rect(s->sv, W + 1, c[1], c[3], c[0], c[2] + 1);
}

static int summed_tables(coh *s)
{
    const int H = s->g->height, W = s->g->width;
    const int32_t *key = s->g->surface;
    s->sh = calloc((size_t)(H + 1) * W, sizeof *s->sh);
    s->sv = calloc((size_t)H * (W + 1), sizeof *s->sv);
    if (!s->sh || !s->sv)
        return 0;
    /* sh: the changes key[y][x+1] != key[y][x] (H x W-1), sv: key[y+1][x] != key[y][x] (H-1 x W),
     * each summed with a zero first row and column */
    for (int y = 0; y < H; y++)
        for (int x = 0; x + 1 < W; x++) {
            int64_t at = (int64_t)y * W + x;
            s->sh[(int64_t)(y + 1) * W + x + 1] = (key[at + 1] != key[at]) +
                s->sh[(int64_t)y * W + x + 1] + s->sh[(int64_t)(y + 1) * W + x] -
                s->sh[(int64_t)y * W + x];
        }
    for (int y = 0; y + 1 < H; y++)
        for (int x = 0; x < W; x++) {
            int64_t at = (int64_t)y * W + x;
            s->sv[(int64_t)(y + 1) * (W + 1) + x + 1] = (key[at + W] != key[at]) +
                s->sv[(int64_t)y * (W + 1) + x + 1] + s->sv[(int64_t)(y + 1) * (W + 1) + x] -
                s->sv[(int64_t)y * (W + 1) + x];
        }
    return 1;
}

/* The positions 0, cell, 2 cell, ... and n - 1 (the coarsest lattice along a side), their count. */
static int lattice(int n, int cell, int *out)
{
    int m = 0;
    for (int a = 0; a < n; a += cell)
        out[m++] = a;
    if (out[m - 1] != n - 1)
        out[m++] = n - 1;
    return m;
}

/* The lattice shaded (every group), M of it, and its cells: the first level. */
static int start(coh *s, level *first)
{
    const cl_coherence_grid *g = s->g;
    const int G = g->groups, C = g->channels, K = g->quantities;
    int *lx = malloc(((size_t)g->width / g->cell + 2) * sizeof *lx);
    int *ly = malloc(((size_t)g->height / g->cell + 2) * sizeof *ly);
    if (!lx || !ly) {
        free(lx), free(ly);
        return cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
    }
    int nx = lattice(g->width, g->cell, lx), ny = lattice(g->height, g->cell, ly), rc = CL_OK;
    uint64_t all = G == 64 ? ~(uint64_t)0 : (((uint64_t)1 << G) - 1);
    for (int j = 0; j < ny && rc == CL_OK; j++)
        for (int i = 0; i < nx && rc == CL_OK; i++)
            if (!ask(s, lx[i], ly[j], all, &s->counts->pairs_lattice))
                rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
    if (rc == CL_OK)
        rc = shade_pass(s);
    /* M: the largest magnitude of each quantity of the light of all groups on the lattice */
    for (int k = 0; k < K; k++)
        s->top[k] = 0.0;
    for (int j = 0; j < ny && rc == CL_OK; j++)
        for (int i = 0; i < nx; i++) {
            int64_t at = (int64_t)ly[j] * g->width + lx[i];
            if (g->surface[at] < 0)
                continue;
            const double *m = g->measure + (int64_t)g->measure_index[at] * K * C;
            for (int k = 0; k < K; k++) {
                double sum = 0.0;
                for (int q = 0; q < G; q++) {
                    const float *v = s->vals + (at * G + q) * C;
                    double x = m[k * C] * (double)v[0];
                    for (int c = 1; c < C; c++)
                        x += m[k * C + c] * (double)v[c];
                    sum += x;
                }
                s->top[k] = fmax(s->top[k], fabs(sum));
            }
        }
    /* the cells between the lattice's lines, row by row (a side of one position: the position) */
    for (int j = 0; j < (ny > 1 ? ny - 1 : 1) && rc == CL_OK; j++)
        for (int i = 0; i < (nx > 1 ? nx - 1 : 1); i++)
            if (!level_push(first, lx[i], ly[j], lx[nx > 1 ? i + 1 : i], ly[ny > 1 ? j + 1 : j],
                            all, 1.0)) {
                rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
                break;
            }
    free(lx), free(ly);
    return rc;
}

/* The interpolated samples of the cells accepted in a pass: for every sample of a cell and
 * accepted group not shaded, the biquadratic through the cell's nine nodes (the test's own
 * interpolant); filled set. Cells of one size sharing an edge give it the same values (the
 * quadratic through the same three nodes), so the image has no cracks there; where two sizes meet
 * the larger cell's values stay: the cells are filled by width, then height (order). */
static void fill(coh *s, const int32_t *cells, const uint8_t *ok, const int64_t *order, int64_t n)
{
    const cl_coherence_grid *g = s->g;
    const int G = g->groups, C = g->channels, W = g->width;
    const int64_t gc = (int64_t)G * C;
    double row[3][CL_MAX_ROW_GROUPS * MAX_C], wy[CL_COHERENCE_MAX_CELL + 1][3];
    int acc[CL_MAX_ROW_GROUPS];
    for (int64_t i = 0; i < n; i++) {
        int64_t k = order[i];
        const int32_t *c = cells + 4 * k;
        int x0 = c[0], y0 = c[1], sw = c[2] - c[0], sh = c[3] - c[1], X[5], Y[5], na = 0;
        for (int q = 0; q < G; q++)
            if (ok[k * G + q])
                acc[na++] = q;
        side_nodes(c[0], c[2], X);
        side_nodes(c[1], c[3], Y);
        const float *node[9];
        cell_nodes(s->vals, W, gc, X, Y, node);
        for (int oy = 0; oy <= sh; oy++)
            side_weights(oy, 0.0, sh / 2, sh, wy[oy]);
        for (int ox = 0; ox <= sw; ox++) {
            /* along x first: the quadratic through each row of nodes at ox (the accepted
             * groups' channels), then along y for each sample of the column */
            double wx[3];
            side_weights(ox, 0.0, sw / 2, sw, wx);
            for (int j = 0; j < 3; j++)
                for (int a = 0; a < na; a++)
                    for (int64_t v = (int64_t)acc[a] * C; v < (int64_t)(acc[a] + 1) * C; v++)
                        row[j][v] = wx[0] * node[3 * j][v] + wx[1] * node[3 * j + 1][v] +
                                    wx[2] * node[3 * j + 2][v];
            for (int oy = 0; oy <= sh; oy++) {
                const double *w = wy[oy];
                int64_t at = (int64_t)(y0 + oy) * W + x0 + ox;
                for (int a = 0; a < na; a++) {
                    int q = acc[a];
                    if (s->done[at * G + q])
                        continue;
                    for (int64_t v = (int64_t)q * C; v < (int64_t)(q + 1) * C; v++)
                        s->vals[at * gc + v] = (float)(w[0] * row[0][v] + w[1] * row[1][v] +
                                                       w[2] * row[2][v]);
                    s->open -= !s->filled[at * G + q];
                    s->filled[at * G + q] = 1;
                }
            }
        }
    }
}

static int increasing(const void *a, const void *b)
{
    int64_t i = *(const int64_t *)a, j = *(const int64_t *)b;
    return (i > j) - (i < j);
}

/* The level a cell's exact pairs are counted for: its largest side, rounded up to a power of two
 * (the quadtree's side there; a cell at the grid's edge or a half of one is smaller), at most
 * the coarsest cell. */
static int level_side(const int32_t *c, int cell)
{
    int side = c[2] - c[0] > c[3] - c[1] ? c[2] - c[0] : c[3] - c[1], p = 1;
    while (p < side && p < cell)
        p *= 2;
    return p < cell ? p : cell;
}

/* One pass over at most CELLS_AT_ONCE cells of a level (their corners shaded): shade their nodes
 * and test points, fill the groups that pass, push their children (whose corners are among
 * those) with the groups still open and their budgets to `next`. */
static int judge_pass(coh *s, const level *l, int64_t a, int64_t b, level *next)
{
    const cl_coherence_grid *g = s->g;
    const int G = g->groups, W = g->width;
    int64_t n = 0;
    int rc = CL_OK;
    int32_t *cells = malloc((size_t)(b - a) * 4 * sizeof *cells);
    uint8_t *same = malloc((size_t)(b - a)), *open = malloc((size_t)(b - a) * G);
    uint8_t *ok = calloc((size_t)(b - a) * G, 1), *split = malloc((size_t)(b - a));
    double *budget = malloc((size_t)(b - a) * sizeof *budget);
    int64_t *order = malloc((size_t)(b - a) * sizeof *order);
    uint64_t *bits = malloc((size_t)(b - a) * sizeof *bits);
    if (!cells || !same || !open || !ok || !split || !budget || !order || !bits) {
        rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
        goto out;
    }
    /* the cells that see a surface somewhere */
    for (int64_t k = a; k < b; k++) {
        const int32_t *c = l->cell + 4 * k;
        int64_t change[2];
        surface_changes(s, c, change);
        int one = !change[0] && !change[1];
        if (one && g->surface[(int64_t)c[1] * W + c[0]] < 0)
            continue;
        memcpy(cells + 4 * n, c, 4 * sizeof *c);
        same[n] = (uint8_t)one, bits[n] = l->open[k], budget[n] = l->budget[k];
        /* a boundary between surfaces running along x (changes along y only) is resolved by
         * halving the height alone, as a light's edge is (split_of), and one along y by halving
         * the width */
        split[n] = !change[0] ? SPLIT_Y : !change[1] ? SPLIT_X : SPLIT_BOTH;
        n++;
    }
    static const int NX[NODES] = {2, 2, 0, 4, 2, 1, 3, 1, 3, 1, 3, 1, 3, 0, 0, 4, 4};
    static const int NY[NODES] = {0, 4, 2, 2, 2, 1, 1, 3, 3, 0, 0, 4, 4, 1, 3, 1, 3};
    for (int t = 0; t < NODES; t++)
        for (int64_t k = 0; k < n; k++) {
            int X[5], Y[5];
            side_nodes(cells[4 * k], cells[4 * k + 2], X);
            side_nodes(cells[4 * k + 1], cells[4 * k + 3], Y);
            if (!ask(s, X[NX[t]], Y[NY[t]], bits[k], &s->counts->pairs_by_side[level_side(
                         cells + 4 * k, g->cell)])) {
                rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
                goto out;
            }
        }
    if ((rc = shade_pass(s)) != CL_OK)
        goto out;
    /* the nodes of a cell of at most 2 x 2 samples are all of its samples: it is exact now */
    int64_t m = 0;
    for (int64_t k = 0; k < n; k++) {
        const int32_t *c = cells + 4 * k;
        if (c[2] - c[0] <= 2 && c[3] - c[1] <= 2)
            continue;
        memmove(cells + 4 * m, c, 4 * sizeof *c);
        same[m] = same[k], bits[m] = bits[k], budget[m] = budget[k], split[m] = split[k];
        for (int q = 0; q < G; q++)
            open[m * G + q] = (bits[m] >> q) & 1;
        m++;
    }
    judge_job j = {s->vals, W, G, g->channels, g->quantities, g->measure_index, g->measure,
                   g->tol, s->top, m, cells, same, open, budget, ok, split};
    if ((rc = cl_parallel_for((m + 255) / 256, g->threads, judge_chunk, &j, &s->local)) != CL_OK)
        goto out;
    int64_t nacc = 0;
    for (int64_t k = 0; k < m; k++) {
        int any = 0;
        for (int q = 0; q < G; q++)
            any |= ok[k * G + q], s->counts->cells += ok[k * G + q];
        /* ordered by width, then height, then place (cells < 2^14, sides <= 256) */
        const int32_t *c = cells + 4 * k;
        if (any)
            order[nacc++] = ((int64_t)(c[2] - c[0]) << 48) | ((int64_t)(c[3] - c[1]) << 32) | k;
    }
    qsort(order, (size_t)nacc, sizeof *order, increasing);
    for (int64_t i = 0; i < nacc; i++)
        order[i] &= 0xffffffff;
    fill(s, cells, ok, order, nacc);
    report(s);
    /* the four quarters of each cell with a group failing, or its two halves across the one
     * direction split_of chose (halves or the cell itself along a side of one sample), quarter
     * by quarter */
    for (int hx = 0; hx < 2; hx++)
        for (int hy = 0; hy < 2; hy++)
            for (int64_t k = 0; k < m; k++) {
                const int32_t *c = cells + 4 * k;
                uint64_t failing = 0;
                for (int q = 0; q < G; q++)
                    if (open[k * G + q] && !ok[k * G + q])
                        failing |= (uint64_t)1 << q;
                int wide = c[2] - c[0] >= 2, tall = c[3] - c[1] >= 2;
                int sx = wide && (split[k] != SPLIT_Y || !tall);
                int sy = tall && (split[k] != SPLIT_X || !wide);
                if (!failing || (hx && !sx) || (hy && !sy))
                    continue;
                int cx = sx ? (c[0] + c[2]) / 2 : c[2], cy = sy ? (c[1] + c[3]) / 2 : c[3];
                if (!level_push(next, hx ? cx : c[0], hy ? cy : c[1], hx ? c[2] : cx,
                                hy ? c[3] : cy, failing, budget[k])) {
                    rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
                    goto out;
                }
            }
out:
    free(cells), free(same), free(open), free(ok), free(split), free(budget), free(order), free(bits);
    return rc;
}

static int refine(coh *s)
{
    const cl_coherence_grid *g = s->g;
    const int G = g->groups;
    const int64_t HW = (int64_t)g->height * g->width;
    level cur = {0}, next = {0};
    int rc = start(s, &cur);
    while (rc == CL_OK && cur.n) {
        for (int64_t a = 0; a < cur.n && rc == CL_OK; a += CELLS_AT_ONCE)
            rc = judge_pass(s, &cur, a, a + CELLS_AT_ONCE < cur.n ? a + CELLS_AT_ONCE : cur.n,
                            &next);
        level t = cur;
        cur = next, next = t;
        next.n = 0;
    }
    level_free(&cur), level_free(&next);
    /* every sample is shaded or filled now (each cell's samples are nodes or interpolated): this
     * shades any the quadtree missed */
    for (int64_t at = 0; at < HW && rc == CL_OK; at++) {
        uint64_t miss = 0;
        for (int q = 0; q < G; q++)
            if (!s->done[at * G + q] && !s->filled[at * G + q])
                miss |= (uint64_t)1 << q;
        if (miss && !ask(s, (int)(at % g->width), (int)(at / g->width), miss,
                         &s->counts->pairs_missing))
            rc = cl_fail(s->err, s->errlen, CL_ERR_NOMEM, "coherence: out of memory");
    }
    if (rc == CL_OK)
        rc = shade_pass(s);
    if (rc != CL_OK)
        return rc;
    for (int64_t at = 0; at < HW; at++) {
        if (g->surface[at] < 0)
            continue;
        int any = 0;
        for (int q = 0; q < G; q++)
            any |= s->done[at * G + q], s->counts->pairs_shaded += s->done[at * G + q];
        s->counts->samples_shaded += any;
        s->counts->samples_interpolated += !any;
        s->counts->pairs_hit += G;
    }
    return CL_OK;
}

int cl_coherence(const cl_coherence_grid *g, cl_coherence_shade shade, void *ctx, float *vals,
                 cl_coherence_counts *counts, cl_progress *progress, char *err, int errlen)
{
    if (!g || !shade || !vals || !counts || !g->surface || !g->measure_index || !g->measure)
        return cl_fail(err, errlen, CL_ERR_ARG, "coherence: an argument is missing");
    if (g->height < 1 || g->width < 1 || g->groups < 1 || g->channels < 1 ||
        g->nmeasures < 1 || g->quantities < 1 || !(g->tol > 0.0) || !(g->tol < 1.0) ||
        g->cell < 1 || g->cell > CL_COHERENCE_MAX_CELL)
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "coherence: grid %d x %d, %d groups, %d channels, %d measures of %d "
                       "quantities, tolerance %g, cell %d (1..%d)", g->width, g->height,
                       g->groups, g->channels, g->nmeasures, g->quantities, g->tol, g->cell,
                       CL_COHERENCE_MAX_CELL);
    if (g->groups > CL_MAX_ROW_GROUPS || g->channels > MAX_C || g->quantities > MAX_K ||
        (int64_t)g->height * g->width > ((int64_t)1 << 30))
        return cl_fail(err, errlen, CL_ERR_LIMIT, "coherence: %d groups of %d channels, %d "
                       "quantities, %d x %d samples (at most %d, %d, %d and 2^30)", g->groups,
                       g->channels, g->quantities, g->width, g->height, CL_MAX_ROW_GROUPS, MAX_C,
                       MAX_K);
    const int64_t HW = (int64_t)g->height * g->width;
    for (int64_t k = 0; k < HW; k++)
        if (g->measure_index[k] < 0 || g->measure_index[k] >= g->nmeasures)
            return cl_fail(err, errlen, CL_ERR_ARG, "coherence: the measure of sample (%lld, "
                           "%lld) is %d, not one of the %d given", (long long)(k % g->width),
                           (long long)(k / g->width), g->measure_index[k], g->nmeasures);
    for (int64_t k = 0; k < (int64_t)g->nmeasures * g->quantities * g->channels; k++)
        if (!isfinite(g->measure[k]))
            return cl_fail(err, errlen, CL_ERR_ARG, "coherence: measure entry %lld is not finite",
                           (long long)k);
    coh s;
    memset(&s, 0, sizeof s);
    s.g = g, s.shade = shade, s.ctx = ctx, s.vals = vals, s.counts = counts;
    s.progress = progress ? progress : &s.local, s.err = err, s.errlen = errlen;
    memset(counts, 0, sizeof *counts);
    int64_t hit = 0;
    for (int64_t k = 0; k < HW; k++)
        hit += g->surface[k] >= 0;
    s.open = hit * g->groups;
    s.done = calloc((size_t)HW * g->groups, 1);
    s.filled = calloc((size_t)HW * g->groups, 1);
    s.need = calloc((size_t)HW, sizeof *s.need);
    int rc = s.done && s.filled && s.need && summed_tables(&s)
                 ? CL_OK : cl_fail(err, errlen, CL_ERR_NOMEM, "coherence: out of memory");
    if (rc == CL_OK) {
        report(&s);
        rc = refine(&s);
    }
    free(s.done), free(s.filled), free(s.need), free(s.sh), free(s.sv), free(s.list);
    free(s.ys), free(s.xs), free(s.mask), free(s.out);
    return rc;
}
