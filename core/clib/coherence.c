/* Image-space coherence (core/cylinderlight/coherence.py): the error test of the cells of a level
 * (which groups of each cell may be interpolated) and the interpolated samples of the cells it
 * accepted. Python walks the quadtree and shades the nodes and test points; these are the loops
 * over every cell, group and test point that numpy's temporaries made the slowest part of an
 * unshadowed render. */
#include "cl_internal.h"

#include <math.h>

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

/* The five positions along a cell's side (coherence._nodes): its ends, its midpoint (the nodes
 * of its interpolant) and the midpoints of its halves (the test points' coordinates). */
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

/* Are the cells (x0, y0, x1, y1, corners inclusive) inside the H x W grid? If not, says which. */
static int cells_inside(const int32_t *cells, int64_t ncells, int32_t H, int32_t W,
                        const char *what, char *err, int errlen)
{
    for (int64_t k = 0; k < ncells; k++) {
        const int32_t *c = cells + 4 * k;
        if (!(0 <= c[0] && c[0] <= c[2] && c[2] < W && 0 <= c[1] && c[1] <= c[3] && c[3] < H)) {
            cl_fail(err, errlen, CL_ERR_ARG, "coherence %s: cell %lld (%d, %d)-(%d, %d) is not "
                    "inside the %d x %d grid", what, (long long)k, c[0], c[1], c[2], c[3], W, H);
            return 0;
        }
    }
    return 1;
}

#define DARK 1e-3 /* coherence.DARK: errors below this share of M are held to tol of that share */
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
    uint8_t *ok;
} judge_job;

/* The quantities (K) of group g at sample `at`: measure[index[at]] (K x C) times the values v
 * (the group's C channels at that sample, or their interpolant); coherence._measured computes
 * the same for M of the lattice. */
static void measured(const judge_job *j, int64_t at, const double *v, double *q)
{
    const double *m = j->measure + (int64_t)j->index[at] * j->K * j->C;
    for (int k = 0; k < j->K; k++) {
        double s = m[k * j->C] * v[0];
        for (int c = 1; c < j->C; c++)
            s += m[k * j->C + c] * v[c];
        q[k] = s;
    }
}

/* One cell: the signed error of each open group's biquadratic interpolant at the twelve test
 * points in units of the whole budget there (tol (|exact| + DARK M), |exact| the light of all
 * groups), then coherence._choose: every open group passes when the error of their sum fits the
 * cell's budget at every test point; otherwise the groups with the smallest errors pass as long as
 * the error of their sum stays within half of it, and what it uses is taken from the budget. */
static void judge_cell(const judge_job *j, int64_t n)
{
    const int32_t *cell = j->cells + 4 * n;
    const int G = j->G, C = j->C, K = j->K, TK = TESTS * j->K;
    const int64_t gc = (int64_t)G * C;
    const uint8_t *open = j->open + n * G;
    uint8_t *ok = j->ok + n * G;
    int X[5], Y[5];
    side_nodes(cell[0], cell[2], X);
    side_nodes(cell[1], cell[3], Y);
    static const int TX[TESTS] = {1, 3, 1, 3, 1, 3, 1, 3, 0, 0, 4, 4};
    static const int TY[TESTS] = {1, 1, 3, 3, 0, 0, 4, 4, 1, 3, 1, 3};
    double e[CL_MAX_ROW_GROUPS][TESTS * MAX_K];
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
            double v[MAX_C], guess[MAX_C], q[MAX_K];
            for (int c = 0; c < C; c++)
                v[c] = j->vals[at * gc + g * C + c];
            measured(j, at, v, exact[g]);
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
            measured(j, at, guess, q);
            for (int k = 0; k < K; k++)
                e[g][t * K + k] = exact[g][k] - q[k];
        }
        for (int k = 0; k < K; k++) {
            double allowed = j->tol * (fabs(sum[k]) + DARK * j->top[k]);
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
}

static void judge_chunk(void *arg, int64_t k)
{
    const judge_job *j = arg;
    int64_t end = (k + 1) * 256 < j->ncells ? (k + 1) * 256 : j->ncells;
    for (int64_t n = k * 256; n < end; n++)
        judge_cell(j, n);
}

int cl_coherence_judge(const float *vals, int32_t H, int32_t W, int32_t G, int32_t C,
                       const int32_t *index, int32_t M, int32_t K, const double *measure,
                       double tol, const double *top, int64_t ncells, const int32_t *cells,
                       const uint8_t *same, const uint8_t *open, double *budget, uint8_t *ok,
                       int32_t threads, char *err, int errlen)
{
    if (!vals || !index || !measure || !top ||
        (ncells > 0 && (!cells || !same || !open || !budget || !ok)))
        return cl_fail(err, errlen, CL_ERR_ARG, "coherence test: an array is missing");
    if (H < 1 || W < 1 || G < 1 || C < 1 || M < 1 || K < 1 || ncells < 0 || !(tol > 0.0))
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "coherence test: grid %d x %d, %d groups, %d channels, %d measures of %d "
                       "quantities, tolerance %g, %lld cells", H, W, G, C, M, K, tol,
                       (long long)ncells);
    if (G > CL_MAX_ROW_GROUPS || C > MAX_C || K > MAX_K)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "coherence test: %d groups of %d channels, %d "
                       "quantities (at most %d, %d and %d)", G, C, K, CL_MAX_ROW_GROUPS, MAX_C,
                       MAX_K);
    for (int64_t k = 0; k < (int64_t)H * W; k++)
        if (index[k] < 0 || index[k] >= M)
            return cl_fail(err, errlen, CL_ERR_ARG, "coherence test: the measure of sample (%lld, "
                           "%lld) is %d, not one of the %d given", (long long)(k % W),
                           (long long)(k / W), index[k], M);
    if (!cells_inside(cells, ncells, H, W, "test", err, errlen))
        return CL_ERR_ARG;
    judge_job j = {vals, W, G, C, K, index, measure, tol, top, ncells, cells, same, open, budget,
                   ok};
    return cl_parallel_for((ncells + 255) / 256, threads, judge_chunk, &j, NULL);
}

int cl_coherence_fill(float *vals, int32_t H, int32_t W, int32_t G, int32_t C,
                      const uint8_t *done, uint8_t *filled, int64_t ncells,
                      const int32_t *cells, const uint8_t *ok, int64_t *nfilled, char *err,
                      int errlen)
{
    if (!vals || !done || !filled || !nfilled || (ncells > 0 && (!cells || !ok)))
        return cl_fail(err, errlen, CL_ERR_ARG, "coherence fill: an array is missing");
    if (H < 1 || W < 1 || G < 1 || C < 1 || ncells < 0)
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "coherence fill: grid %d x %d, %d groups, %d channels, %lld cells", H, W,
                       G, C, (long long)ncells);
    if (!cells_inside(cells, ncells, H, W, "fill", err, errlen))
        return CL_ERR_ARG;
    /* in the caller's order: where cells of different sizes share an edge the later one's values
     * stay (coherence._fill puts the larger last) */
    int64_t gc = (int64_t)G * C;
    enum { MAX_GC = CL_MAX_ROW_GROUPS * 4 };
    double row[3][MAX_GC];
    if (gc > MAX_GC)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "coherence fill: %d groups of %d channels is "
                       "more than %d values per sample", G, C, MAX_GC);
    *nfilled = 0;
    for (int64_t k = 0; k < ncells; k++) {
        const int32_t *c = cells + 4 * k;
        const uint8_t *okc = ok + k * G;
        int x0 = c[0], y0 = c[1], sw = c[2] - c[0], sh = c[3] - c[1], X[5], Y[5];
        side_nodes(c[0], c[2], X);
        side_nodes(c[1], c[3], Y);
        const float *node[9];
        cell_nodes(vals, W, gc, X, Y, node);
        for (int ox = 0; ox <= sw; ox++) {
            /* along x first: the quadratic through each row of nodes at ox (every group and
             * channel at once, contiguous), then along y for each sample of the column */
            double wx[3];
            side_weights(ox, 0.0, sw / 2, sw, wx);
            for (int j = 0; j < 3; j++)
                for (int64_t q = 0; q < gc; q++)
                    row[j][q] = wx[0] * node[3 * j][q] + wx[1] * node[3 * j + 1][q] +
                                wx[2] * node[3 * j + 2][q];
            for (int oy = 0; oy <= sh; oy++) {
                double wy[3];
                side_weights(oy, 0.0, sh / 2, sh, wy);
                int64_t at = (int64_t)(y0 + oy) * W + x0 + ox;
                for (int g = 0; g < G; g++) {
                    if (!okc[g] || done[at * G + g])
                        continue;
                    for (int ch = 0; ch < C; ch++) {
                        int64_t q = (int64_t)g * C + ch;
                        vals[at * gc + q] = (float)(wy[0] * row[0][q] + wy[1] * row[1][q] +
                                                    wy[2] * row[2][q]);
                    }
                    *nfilled += !filled[at * G + g];
                    filled[at * G + g] = 1;
                }
            }
        }
    }
    return CL_OK;
}

int cl_coherence_sum(const float *vals, int64_t n, int32_t G, int32_t C, double *out, char *err,
                     int errlen)
{
    if (!vals || !out || n < 0 || G < 1 || C < 1)
        return cl_fail(err, errlen, CL_ERR_ARG, "coherence sum: %lld samples of %d groups of %d "
                       "channels%s", (long long)n, G, C, vals && out ? "" : ", an array missing");
    /* one sample's groups after one another, in double: the order numpy's loop over the groups
     * had, so the image is the same */
    for (int64_t k = 0; k < n; k++) {
        const float *v = vals + k * G * C;
        for (int c = 0; c < C; c++) {
            double s = v[c];
            for (int g = 1; g < G; g++)
                s += v[g * C + c];
            out[k * C + c] = s;
        }
    }
    return CL_OK;
}
