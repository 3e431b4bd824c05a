"""Image-space coherence: shade a subset of the samples exactly and interpolate the rest, where an
error test says the interpolation is within the tolerance.

Neighbouring samples on one smooth surface see nearly the same light (the same candidate
occluders, nearly the same visible intervals, eq. 2 and 7-9 smooth in P and N), so the shading is
a smooth function over the sample grid except at silhouettes, surface boundaries, shadow edges and
highlights. The light is split into groups (the caller's: groups of lamp rows), each smooth except
along its own edges: a row's shadow has kinks only where an occluder's outline crosses that row's
tube ends, and its highlight is that row's stripe; the sum of a dozen rows has all of their edges.
So each group is refined on its own, and only the groups with an edge in a cell are shaded again
inside it. The grid is covered by cells of at most `cell` x `cell` samples, refined as a quadtree:

- a cell's four corners are shaded exactly (for the groups still open in the cell);
- the cell's groups are interpolated (bilinearly from the corners) only when every sample of the
  cell sees the same surface (the visible-surface pass knows that for every sample, so silhouettes
  and surface boundaries are never smoothed over), and the errors of the interpolation at the
  cell's five test points (the midpoints of its edges and its centre, where the error of a
  bilinear interpolant of a smooth function is largest) are within the budget: summed over the
  groups, at most tol (|exact| + 1e-3 M) of the whole light, M the largest value on the coarsest
  lattice (so the dark side of a bright highlight is held to the tolerance down to a thousandth of
  the image's brightest value, where refining would stop);
- otherwise (in cells more than 4 samples a side) the groups with the smallest errors are
  interpolated as long as their errors fit in half the cell's budget, and the cell splits into
  four with the other groups open and the budget left over; its test points are its children's
  corners, so no exact value is wasted. A cell of 2 x 2 samples or less has only corners: it is
  exact. With one group this is the plain test.

The test is an error estimate, not a bound: a feature narrower than half a cell that misses all
five test points (a thin shadow or stripe) can be smoothed away. `cell = 1` shades every sample
exactly; the benchmarks measure the error of the interpolated samples against that.
"""
import numpy as np

from ._clib import Cancelled

FILL_CHUNK = 1 << 20  # interpolated values built at once while filling cells (memory bound)
CELLS_AT_ONCE = 1 << 14  # cells judged at once (memory: their errors per test point and group)
DARK = 1e-3  # below this share of the brightest value, errors are held to tol of that share
# groups are interpolated apart from the others only in cells more than this many samples a side:
# in smaller ones a feature of one row two or three samples wide fits between the test points
# (office at tolerance 1e-3: worst pixel 4.7e-3 when allowed in 4 x 4 cells, 8.2e-4 without)
APART_ABOVE = 4


def _summed(a):
    """Summed-area table with a zero first row and column."""
    s = np.zeros((a.shape[0] + 1, a.shape[1] + 1), np.int64)
    s[1:, 1:] = a.cumsum(0).cumsum(1)
    return s


def _rect(s, y0, y1, x0, x1):
    """Sum of the summed table's array over rows y0..y1-1, columns x0..x1-1 (vectorised)."""
    return s[y1, x1] - s[y0, x1] - s[y1, x0] + s[y0, x0]


class _Surfaces:
    """Which cells see one surface only: no change of key between neighbouring samples inside."""

    def __init__(self, key):
        self.key = key
        self.h = _summed((key[:, 1:] != key[:, :-1]).astype(np.int32))
        self.v = _summed((key[1:, :] != key[:-1, :]).astype(np.int32))

    def uniform(self, x0, y0, x1, y1):
        """Cells with corners (x0, y0), (x1, y1), inclusive."""
        return ((_rect(self.h, y0, y1 + 1, x0, x1) == 0) &
                (_rect(self.v, y0, y1, x0, x1 + 1) == 0))


def _lattice(n, cell):
    return np.unique(np.r_[np.arange(0, n, cell), n - 1])


def _lerp2(vals, x0, y0, x1, y1, tx, ty):
    """Bilinear interpolation between the values at the corners (x0, y0) .. (x1, y1) of cells at
    fractions tx, ty of their sides (arrays broadcasting against vals[y0, x0])."""
    top = vals[y0, x0] * (1 - tx) + vals[y0, x1] * tx
    bottom = vals[y1, x0] * (1 - tx) + vals[y1, x1] * tx
    return top * (1 - ty) + bottom * ty


def _fraction(a, a0, a1):
    return np.where(a1 > a0, (a - a0) / np.maximum(a1 - a0, 1), 0.0)


def refine(key, shade, groups, channels, tol, cell, measure=None, on_progress=None,
           cancel_event=None):
    """Values (H, W, groups, channels), float32, at every sample of the grid, shaded or
    interpolated.

    key: (H, W) int array, the surface each sample sees (-1: nothing to shade, the value is 0).
    shade(iy, ix, mask, on_progress) returns the exact values (n, groups, channels) at samples
    (iy, ix) for the groups where mask (n, groups) is set (the others are ignored);
    on_progress(done, total) is then called with samples settled so far. measure(values, iy, ix)
    gives the quantities (n, groups, k) the error test is applied to (default: every channel);
    they must be linear in the values, so that interpolating the values interpolates them.
    Returns (values, counts) with counts = {"samples_shaded" (with at least one group exact),
    "samples_interpolated" (every group interpolated), "group_share_shaded" (exact (sample,
    group) pairs over all), "cells" (accepted (cell, group) pairs)}.
    """
    key = np.asarray(key)
    H, W = key.shape
    G = int(groups)
    cell = max(1, int(cell))
    vals = np.zeros((H, W, G, channels), np.float32)  # the image channels are float32 too
    done = np.zeros((H, W, G), bool)
    filled = np.zeros((H, W, G), bool)
    total = int((key >= 0).sum())
    measure = measure or (lambda v, iy, ix: v)
    state = {"settled": 0, "top": 0.0}  # (sample, group) pairs settled; M of the lattice

    def report(extra=0):
        if on_progress:
            on_progress(min(total, (state["settled"] + extra) // G), total)

    def compute(ys, xs, need):
        """Shade the groups `need` (n, G) at samples (ys, xs) that see a surface and do not have
        them exactly yet."""
        if cancel_event is not None and cancel_event.is_set():
            raise Cancelled("cancelled")
        need = need & (key[ys, xs] >= 0)[:, None] & ~done[ys, xs]
        some = need.any(axis=1)
        if not some.any():
            return
        flat, need = ys[some] * W + xs[some], need[some]
        order = np.argsort(flat, kind="stable")
        flat, need = flat[order], need[order]
        starts = np.flatnonzero(np.r_[True, flat[1:] != flat[:-1]])
        need = np.logical_or.reduceat(need, starts, axis=0)
        ys, xs = flat[starts] // W, flat[starts] % W
        pairs = int(need.sum())
        v = np.asarray(shade(ys, xs, need, (lambda d, t: report(pairs * d // max(t, 1)))
                             if on_progress else None), dtype=np.float64)
        v = v.reshape(len(ys), G, channels)
        vals[ys, xs] = np.where(need[..., None], v, vals[ys, xs])
        done[ys, xs] |= need
        state["settled"] += pairs

    lx, ly = _lattice(W, cell), _lattice(H, cell)
    gy, gx = (a.ravel() for a in np.meshgrid(ly, lx, indexing="ij"))
    compute(gy, gx, np.ones((len(gy), G), bool))
    lit = key[gy, gx] >= 0
    if lit.any():
        state["top"] = np.abs(measure(vals[gy[lit], gx[lit]], gy[lit], gx[lit]).sum(axis=1)).max(0)
    px = (lx[:-1], lx[1:]) if len(lx) > 1 else (lx, lx)
    py = (ly[:-1], ly[1:]) if len(ly) > 1 else (ly, ly)
    cy0, cx0 = np.meshgrid(py[0], px[0], indexing="ij")
    cy1, cx1 = np.meshgrid(py[1], px[1], indexing="ij")
    surfaces = _Surfaces(key)
    accepted = 0

    def judge(x0, y0, x1, y1, open_, budget):
        """One pass over some cells of a level: shade their test points, interpolate the groups
        that pass, return the children with the groups still open and their budgets."""
        nonlocal accepted
        # cells of at most 2 x 2 samples have only corners, all shaded
        keep = (x1 - x0 >= 2) | (y1 - y0 >= 2)
        same = surfaces.uniform(x0, y0, x1, y1)
        keep &= ~(same & (key[y0, x0] < 0))
        x0, y0, x1, y1, same, open_, budget = (a[keep] for a in (x0, y0, x1, y1, same, open_,
                                                                 budget))
        xm, ym = (x0 + x1) // 2, (y0 + y1) // 2
        tests = ((xm, y0), (xm, y1), (x0, ym), (x1, ym), (xm, ym))
        compute(np.concatenate([t[1] for t in tests]), np.concatenate([t[0] for t in tests]),
                np.tile(open_, (len(tests), 1)))
        errs = np.stack([_errors(vals, measure, tol, state["top"], x0, y0, x1, y1, tx, ty)
                         for tx, ty in tests])
        ok, budget = _choose(np.where(open_[None, :, :, None], errs, 0.0), open_, same, budget,
                             np.maximum(x1 - x0, y1 - y0) > APART_ABOVE)
        for g in np.flatnonzero(ok.any(axis=0)):
            c = ok[:, g]
            filled[..., g] |= _fill(vals[..., g, :], done[..., g],
                                    np.stack([x0[c], y0[c], x1[c], y1[c]]))
        state["settled"] += int((((x1 - x0 + 1) * (y1 - y0 + 1))[:, None] * ok).sum())
        accepted += int(ok.sum())
        report()
        failing = open_ & ~ok
        split = failing.any(axis=1)
        children, parent = _children(*(a[split] for a in (x0, y0, x1, y1, xm, ym)))
        return children + [failing[split][parent], budget[split][parent]]

    level = [a.ravel() for a in (cx0, cy0, cx1, cy1)]
    level += [np.ones((len(level[0]), G), bool), np.ones(len(level[0]))]
    while len(level[0]):
        parts = [judge(*(a[i:i + CELLS_AT_ONCE] for a in level))
                 for i in range(0, len(level[0]), CELLS_AT_ONCE)]
        level = [np.concatenate(c) for c in zip(*parts)]
    missing = (key >= 0)[..., None] & ~done & ~filled
    if missing.any():  # cannot happen (every cell splits to corners): shade rather than guess
        ys, xs = np.nonzero(missing.any(axis=2))
        compute(ys, xs, missing[ys, xs])
    report(total * G)
    hit = key >= 0
    exact = done.any(axis=2) & hit
    counts = {"samples_shaded": int(exact.sum()),
              "samples_interpolated": int((hit & ~exact).sum()),
              "group_share_shaded": round(float(done[hit].mean()) if hit.any() else 0.0, 4),
              "cells": accepted}
    return vals, counts


def _errors(vals, measure, tol, top, x0, y0, x1, y1, tx, ty):
    """The signed error (cells, groups, k) of the bilinear interpolation of each group at test
    points (tx, ty) of the cells, in units of the whole budget tol (|exact| + 1e-3 M) there."""
    guess = _lerp2(vals, x0, y0, x1, y1, _fraction(tx, x0, x1)[:, None, None],
                   _fraction(ty, y0, y1)[:, None, None])
    exact = measure(vals[ty, tx].astype(np.float64), ty, tx)
    err = exact - measure(guess, ty, tx)
    allowed = tol * (np.abs(exact.sum(axis=1, keepdims=True)) + DARK * top)
    return np.divide(err, allowed, out=np.where(err != 0, np.inf, 0.0), where=allowed > 0)


def _choose(errs, open_, same, budget, apart):
    """Which open groups of each cell are interpolated, and the budget left to the others
    (apart: the cells where some groups may be interpolated without the others).

    errs (tests, cells, groups, k): signed errors in units of the whole budget, 0 for closed
    groups. All open groups pass when the error of their sum is within the cell's budget at every
    test point (the errors of rows can cancel: the sum is what the image shows). Otherwise the
    groups with the smallest errors pass as long as the error of their sum stays within half the
    budget, and what that error uses is taken from the budget of the rest."""
    smooth = open_ & same[:, None]
    ok = open_ & (same & (np.abs(errs.sum(axis=2)).max(axis=(0, 2)) <= budget))[:, None]
    order = np.argsort(np.where(smooth, np.abs(errs).max(axis=(0, 3)), np.inf), axis=1)
    ranked = np.take_along_axis(errs, order[None, :, :, None], axis=2)
    spent = np.abs(np.cumsum(ranked, axis=2)).max(axis=(0, 3))  # the first j+1 groups together
    fits = np.cumprod(spent <= budget[:, None] / 2, axis=1).astype(bool)
    fits &= np.take_along_axis(smooth & apart[:, None], order, axis=1)
    first = np.zeros_like(fits)
    np.put_along_axis(first, order, fits, axis=1)
    return ok | first, budget - np.where(fits, spent, 0.0).max(axis=1, initial=0.0)


def _children(x0, y0, x1, y1, xm, ym):
    """The four quarters of each cell (halves or the cell itself along a side of 1 sample), and
    the index of each child's parent."""
    def halves(a0, a1, am):
        split = a1 - a0 >= 2
        cut = np.where(split, am, a1)
        # a side that does not split keeps one child, the cell's own side
        return [(a0, cut, np.ones(len(a0), bool)), (cut, a1, split)]

    out = [[], [], [], [], []]
    index = np.arange(len(x0))
    for ax0, ax1, realx in halves(x0, x1, xm):
        for ay0, ay1, realy in halves(y0, y1, ym):
            real = realx & realy
            for lst, a in zip(out, (ax0, ay0, ax1, ay1, index)):
                lst.append(a[real])
    out = [np.concatenate(lst) for lst in out]
    return out[:4], out[4]


def _fill(vals, done, acc):
    """Bilinear values at the samples of the accepted cells that were not shaded (vals (H, W, C)
    and done (H, W) of one group); returns the mask of samples filled. Cells sharing an edge give
    it the same values (linear between the same two corners), so the interpolated image has no
    cracks."""
    filled = np.zeros(done.shape, bool)
    x0, y0, x1, y1 = acc
    w, h = x1 - x0, y1 - y0
    sizes = np.unique(np.stack([w, h], axis=1), axis=0) if acc.shape[1] else []
    for sw, sh in sizes:
        sel = np.nonzero((w == sw) & (h == sh))[0]
        per = (sw + 1) * (sh + 1)
        ox, oy = np.meshgrid(np.arange(sw + 1), np.arange(sh + 1))
        tx = _fraction(ox, 0, sw).ravel()[:, None]
        ty = _fraction(oy, 0, sh).ravel()[:, None]
        for a in range(0, len(sel), max(1, FILL_CHUNK // per)):
            c = sel[a:a + max(1, FILL_CHUNK // per)]
            X = x0[c][:, None] + ox.ravel()[None, :]
            Y = y0[c][:, None] + oy.ravel()[None, :]
            v = _lerp2(vals, x0[c][:, None], y0[c][:, None], x1[c][:, None], y1[c][:, None],
                       tx, ty)
            m = ~done[Y, X]
            vals[Y[m], X[m]] = v[m]
            filled[Y[m], X[m]] = True
    return filled
