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

- each group of a cell is interpolated biquadratically from its nine nodes (the corners, the
  midpoints of the sides, the centre). Shading follows the normal, so on a curved surface it is
  the curvature of the light that a bilinear interpolant errs by (h^2 f'' / 8); a biquadratic
  one errs by the third derivative (h^3), and so accepts cells a few times larger there;
- the interpolation is tested at twelve points, the centres of the cell's quarters and the
  midpoints of the halves of its sides (where the error of a quadratic interpolant is largest).
  They are nodes of the cell's children, so no exact value is wasted when the cell splits. A
  cell is interpolated only when every sample of it sees the same surface (the visible-surface
  pass knows that for every sample, so silhouettes and surface boundaries are never smoothed
  over);
- all open groups pass when the error of their sum is at most tol (|exact| + 1e-3 M) of the
  whole light at every test point, M the largest value on the coarsest lattice (so the dark side
  of a bright highlight is held to the tolerance down to a thousandth of the image's brightest
  value, where refining would stop);
- otherwise the groups with the smallest errors are interpolated as long as their errors fit
  in half the cell's budget, and the cell splits into four with the other groups open and the
  budget left over. (Twelve test points are what lets a group be interpolated apart in cells of
  4 x 4 samples: with the five of a bilinear cell, a feature of one row two samples wide slipped
  between them, office's worst pixel at tolerance 1e-3 was 4.7e-3; now it is 7.9e-4.) The nodes of a cell of 2 x 2
  samples or less are all of its samples: it is exact. With one group this is the plain test.

The test is an error estimate, not a bound: a feature narrower than a quarter of a cell that
misses all twelve test points (a thin shadow or stripe) can be smoothed away. `cell = 1` shades
every sample exactly; the benchmarks measure the error of the interpolated samples against that.
"""

import numpy as np

from . import _clib
from ._clib import Cancelled

CELLS_AT_ONCE = 1 << 14  # cells judged at once (memory: their nodes' and test points' groups)
DARK = 1e-3  # below this share of the brightest value, errors are held to tol of that share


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


def _halve(a0, a1):
    return (a0 + a1) // 2


def _nodes(a0, a1):
    """The five positions along a cell's side: its ends, its midpoint (these three are the nodes
    of the cell's interpolant) and the midpoints of its halves (the nodes of its children)."""
    am = _halve(a0, a1)
    return a0, _halve(a0, am), am, _halve(am, a1), a1


def refine(key, shade, groups, channels, tol, cell, measure=None, on_progress=None,
           cancel_event=None, threads=0):
    """Values (H, W, groups, channels), float32, at every sample of the grid, shaded or
    interpolated.

    key: (H, W) int array, the surface each sample sees (-1: nothing to shade, the value is 0).
    shade(iy, ix, mask, on_progress) returns the exact values (n, groups, channels) at samples
    (iy, ix) for the groups where mask (n, groups) is set (the others are ignored);
    on_progress(done, total) is then called with the exact shading's progress (report, below).
    measure = (index, matrices) gives the quantities the error test is applied to: at sample
    (y, x), the matrix matrices[index[y, x]] (k x channels, k <= 4) times each group's values
    (default: every channel). They are linear in the values, so that interpolating the values
    interpolates them. threads: the error test's (0: all cores).
    Returns (values, counts) with counts = {"samples_shaded" (with at least one group exact),
    "samples_interpolated" (every group interpolated), "group_share_shaded" (exact (sample,
    group) pairs over all), "cells" (accepted (cell, group) pairs), "pairs_by_level" (exact
    (sample, group) pairs shaded for the lattice and for each level of the refinement, named by
    the level's largest cell side in samples: where the exact shading goes)}.
    """
    key = np.asarray(key)
    H, W = key.shape
    G = int(groups)
    cell = max(1, int(cell))
    vals = np.zeros((H, W, G, channels), np.float32)  # the image channels are float32 too
    done = np.zeros((H, W, G), bool)
    filled = np.zeros((H, W, G), bool)
    total = int((key >= 0).sum())
    if measure is None:
        measure = (np.zeros((H, W), np.int32), np.eye(channels)[None])
    measure = (_clib.i32(measure[0]), _clib.f64(measure[1]))
    if measure[0].shape != (H, W) or measure[1].ndim != 3 or measure[1].shape[2] != channels:
        raise ValueError(f"coherence: the measure's index is {measure[0].shape} for a grid of "
                         f"{(H, W)}, its matrices {measure[1].shape} for {channels} channels")
    # exact (sample, group) pairs shaded; pairs neither shaded nor interpolated yet; M of the
    # lattice (one per quantity, 0 when no lattice sample sees a surface)
    state = {"exact": 0, "open": total * G, "top": np.zeros(measure[1].shape[1])}
    by_level = {}

    def report(extra=0):
        """Progress as the exact pairs shaded (extra: of the pass running) over those plus the
        pairs still open, which bound the pairs left to shade: it follows the exact shading,
        where the time goes (most of it in the last levels, which settle few samples), and is
        never ahead of it; it rises monotonically and reaches the end only with the work."""
        if on_progress:
            on_progress(state["exact"] + extra, state["exact"] + state["open"])

    def compute(ys, xs, need, level):
        """Shade the groups `need` (n, G) at samples (ys, xs) that see a surface and do not have
        them exactly yet (counted for `level`)."""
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
        state["exact"] += pairs
        state["open"] -= int((need & ~filled[ys, xs]).sum())
        by_level[level] = by_level.get(level, 0) + pairs

    lx, ly = _lattice(W, cell), _lattice(H, cell)
    gy, gx = (a.ravel() for a in np.meshgrid(ly, lx, indexing="ij"))
    compute(gy, gx, np.ones((len(gy), G), bool), "lattice")
    lit = key[gy, gx] >= 0
    if lit.any():
        at = measure[1][measure[0][gy[lit], gx[lit]]]
        state["top"] = np.abs(_measured(vals[gy[lit], gx[lit]], at).sum(axis=1)).max(0)
    px = (lx[:-1], lx[1:]) if len(lx) > 1 else (lx, lx)
    py = (ly[:-1], ly[1:]) if len(ly) > 1 else (ly, ly)
    cy0, cx0 = np.meshgrid(py[0], px[0], indexing="ij")
    cy1, cx1 = np.meshgrid(py[1], px[1], indexing="ij")
    surfaces = _Surfaces(key)
    accepted = 0

    def judge(x0, y0, x1, y1, open_, budget):
        """One pass over some cells of a level (their corners shaded): shade their nodes and
        test points, fill the groups that pass, return the children (whose corners are among
        those) with the groups still open and their budgets."""
        nonlocal accepted
        same = surfaces.uniform(x0, y0, x1, y1)
        keep = ~(same & (key[y0, x0] < 0))
        x0, y0, x1, y1, same, open_, budget = (a[keep] for a in (x0, y0, x1, y1, same, open_,
                                                                 budget))
        X, Y = _nodes(x0, x1), _nodes(y0, y1)
        # the nodes besides the corners (edge midpoints, centre), and the test points: the
        # centres of the quarters and the midpoints of the halves of the sides
        nodes = ((X[2], Y[0]), (X[2], Y[4]), (X[0], Y[2]), (X[4], Y[2]), (X[2], Y[2]))
        tests = ((X[1], Y[1]), (X[3], Y[1]), (X[1], Y[3]), (X[3], Y[3]),
                 (X[1], Y[0]), (X[3], Y[0]), (X[1], Y[4]), (X[3], Y[4]),
                 (X[0], Y[1]), (X[0], Y[3]), (X[4], Y[1]), (X[4], Y[3]))
        compute(np.concatenate([t[1] for t in nodes + tests]),
                np.concatenate([t[0] for t in nodes + tests]),
                np.tile(open_, (len(nodes + tests), 1)),
                str(int(np.maximum(x1 - x0, y1 - y0).max())) if len(x0) else "empty")
        # the nodes of a cell of at most 2 x 2 samples are all of its samples: it is exact now
        big = (x1 - x0 > 2) | (y1 - y0 > 2)
        x0, y0, x1, y1, same, open_, budget = (a[big] for a in (x0, y0, x1, y1, same, open_,
                                                                budget))
        ok, budget = _judge(vals, measure, tol, state["top"], np.stack([x0, y0, x1, y1]), open_,
                            same, budget, threads)
        c = ok.any(axis=1)
        state["open"] -= _fill(vals, done, filled, np.stack([x0[c], y0[c], x1[c], y1[c]]), ok[c])
        accepted += int(ok.sum())
        report()
        failing = open_ & ~ok
        split = failing.any(axis=1)
        children, parent = _children(*(a[split] for a in (x0, y0, x1, y1, _halve(x0, x1),
                                                          _halve(y0, y1))))
        return children + [failing[split][parent], budget[split][parent]]

    level = [a.ravel() for a in (cx0, cy0, cx1, cy1)]
    level += [np.ones((len(level[0]), G), bool), np.ones(len(level[0]))]
    while len(level[0]):
        parts = [judge(*(a[i:i + CELLS_AT_ONCE] for a in level))
                 for i in range(0, len(level[0]), CELLS_AT_ONCE)]
        level = [np.concatenate(c) for c in zip(*parts)]
    missing = (key >= 0)[..., None] & ~done & ~filled
    if missing.any():  # cannot happen
        ys, xs = np.nonzero(missing.any(axis=2))
        compute(ys, xs, missing[ys, xs], "missing")
    report()
    hit = key >= 0
    exact = done.any(axis=2) & hit
    counts = {"samples_shaded": int(exact.sum()),
              "samples_interpolated": int((hit & ~exact).sum()),
              "group_share_shaded": round(float(done[hit].mean()) if hit.any() else 0.0, 4),
              "cells": accepted, "pairs_by_level": by_level}
    return vals, counts


def _measured(vals, mats):
    """The quantities (n, groups, k) the error test watches: each sample's matrix (n, k, channels)
    times each group's values (n, groups, channels); what the C error test's `measured` computes
    per sample, here for M of the lattice."""
    return np.einsum("nkc,ngc->ngk", mats, vals.astype(np.float64))


def _judge(vals, measure, tol, top, cells, open_, same, budget, threads):
    """Which open groups of each cell may be interpolated (ok (n, G)), and the budget left to the
    others, by the C library's error test (cl_coherence_judge): the errors of the groups'
    biquadratic interpolants at the twelve test points in units of the whole budget tol
    (|exact| + DARK M) there; all open groups pass when the error of their sum is within the
    cell's budget at every test point (the errors of rows can cancel: the sum is what the image
    shows); otherwise the groups with the smallest errors pass as long as the error of their sum
    stays within half the budget, and what that error uses is taken from the budget of the
    rest."""
    index, mats = measure
    G = vals.shape[2]
    n = cells.shape[1]
    cells = np.ascontiguousarray(cells.T, dtype=np.int32)
    open8 = np.ascontiguousarray(open_, dtype=np.uint8)
    same8 = np.ascontiguousarray(same, dtype=np.uint8)
    budget = np.array(budget, np.float64)
    ok = np.zeros((n, G), np.uint8)
    top = _clib.f64(top)
    if top.shape != (mats.shape[1],):  # the C test reads one per quantity
        raise ValueError(f"coherence: {top.shape} largest values for {mats.shape[1]} quantities")
    _clib.coherence_judge(vals, index, mats, tol, top, cells, same8, open8, budget, ok, threads)
    return ok.astype(bool), budget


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


def _fill(vals, done, filled, acc, ok):
    """Biquadratic values at the samples of the accepted cells acc (4, n) for their accepted
    groups ok (n, G) that were not shaded (vals (H, W, G, C), done and filled (H, W, G); filled
    is set where a value is written), by the C library's loop (cl_coherence_fill). Cells of one
    size sharing an edge give it the same values (the quadratic through the same three nodes), so
    the interpolated image has no cracks there; where two sizes meet, the larger cell's values
    stay (cells are filled by width, then height). Returns the number of (sample, group) pairs
    filled that were not before."""
    if not acc.shape[1]:
        return 0
    x0, y0, x1, y1 = acc
    order = np.lexsort((y1 - y0, x1 - x0))
    cells = np.ascontiguousarray(acc.T[order], dtype=np.int32)
    ok8 = np.ascontiguousarray(ok[order], dtype=np.uint8)
    return _clib.coherence_fill(vals, done, filled, cells, ok8)


def sum_groups(vals):
    """The values (H, W, G, C) summed over the groups, (H, W, C) float64 (cl_coherence_sum: the
    groups one after the other, a few times faster than numpy's strided loop over them)."""
    H, W, G, C = vals.shape
    vals = np.ascontiguousarray(vals, dtype=np.float32)
    out = np.empty((H, W, C), np.float64)
    _clib.coherence_sum(vals, out)
    return out
