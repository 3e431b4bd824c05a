/* Image-space coherence (core/cylinderlight/coherence.py): the interpolated samples of the cells
 * the error test accepted. Python decides which cells pass; filling them is the per-sample loop
 * that numpy's fancy indexing made the slowest part of an unshadowed render. */
#include "cl_internal.h"

/* The Lagrange weights at t of the quadratic through nodes a <= m <= b (coherence._weights, in
 * the same operations so that both give the same values): linear between a and b where the side
 * is too short for a midpoint, the value at a where a == b. */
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

int cl_coherence_fill(float *vals, int32_t H, int32_t W, int32_t G, int32_t C,
                      const uint8_t *done, uint8_t *filled, int64_t ncells,
                      const int32_t *cells, const uint8_t *ok, char *err, int errlen)
{
    if (!vals || !done || !filled || (ncells > 0 && (!cells || !ok)))
        return cl_fail(err, errlen, CL_ERR_ARG, "coherence fill: an array is missing");
    if (H < 1 || W < 1 || G < 1 || C < 1 || ncells < 0)
        return cl_fail(err, errlen, CL_ERR_ARG,
                       "coherence fill: grid %d x %d, %d groups, %d channels, %lld cells", H, W,
                       G, C, (long long)ncells);
    for (int64_t k = 0; k < ncells; k++) {
        const int32_t *c = cells + 4 * k;
        if (!(0 <= c[0] && c[0] <= c[2] && c[2] < W && 0 <= c[1] && c[1] <= c[3] && c[3] < H))
            return cl_fail(err, errlen, CL_ERR_ARG,
                           "coherence fill: cell %lld (%d, %d)-(%d, %d) is not inside the %d x %d "
                           "grid", (long long)k, c[0], c[1], c[2], c[3], W, H);
    }
    /* in the caller's order: where cells of different sizes share an edge the later one's values
     * stay (coherence._fill puts the larger last) */
    int64_t gc = (int64_t)G * C;
    enum { MAX_GC = CL_MAX_ROW_GROUPS * 4 };
    double row[3][MAX_GC];
    if (gc > MAX_GC)
        return cl_fail(err, errlen, CL_ERR_LIMIT, "coherence fill: %d groups of %d channels is "
                       "more than %d values per sample", G, C, MAX_GC);
    for (int64_t k = 0; k < ncells; k++) {
        const int32_t *c = cells + 4 * k;
        const uint8_t *okc = ok + k * G;
        int x0 = c[0], y0 = c[1], sw = c[2] - c[0], sh = c[3] - c[1];
        int xn[3] = {x0, x0 + sw / 2, x0 + sw}, yn[3] = {y0, y0 + sh / 2, y0 + sh};
        const float *node[9];
        for (int j = 0; j < 3; j++)
            for (int i = 0; i < 3; i++)
                node[3 * j + i] = vals + ((int64_t)yn[j] * W + xn[i]) * gc;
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
                    filled[at * G + g] = 1;
                }
            }
        }
    }
    return CL_OK;
}
