"""Image-space coherence: shade a subset of the samples exactly and interpolate the rest, where an
error test says the interpolation is within the tolerance.

Neighbouring samples on one smooth surface see nearly the same light (the same candidate
occluders, nearly the same visible intervals, eq. 2 and 7-9 smooth in P and N), so the shading is
a smooth function over the sample grid except at silhouettes, surface boundaries, shadow edges and
highlights. The grid is covered by cells of at most `cell` x `cell` samples, refined as a quadtree:

- a cell's four corners are shaded exactly;
- the cell is interpolated (bilinearly from its corners) only when every one of its samples sees
  the same surface (the visible-surface pass knows that for every sample, so silhouettes and
  surface boundaries are never smoothed over) and the interpolation predicts the exact values at
  its five test points (the midpoints of its edges and its centre, where the error of a bilinear
  interpolant of a smooth function is largest) within |error| <= tol (|exact| + 1e-3 M), M the
  largest value shaded so far in that channel (so the dark side of a bright highlight is held to
  the tolerance down to a thousandth of the image's brightest value, where refining would stop);
- otherwise it splits into four; its test points are its children's corners, so no exact value
  is wasted. A cell of 2 x 2 samples or less has only corners: it is exact.

The test is an error estimate, not a bound: a feature narrower than half a cell that misses all
five test points (a thin shadow or stripe) can be smoothed away. `cell = 1` shades every sample
exactly; the benchmarks measure the error of the interpolated samples against that.
"""
import numpy as np

from ._clib import Cancelled

FILL_CHUNK = 1 << 20  # interpolated values built at once while filling cells (memory bound)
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


def _lerp2(vals, x0, y0, x1, y1, tx, ty):
    """Bilinear interpolation between the values at the corners (x0, y0) .. (x1, y1) of cells at
    fractions tx, ty of their sides (arrays broadcasting against vals[y0, x0])."""
    top = vals[y0, x0] * (1 - tx) + vals[y0, x1] * tx
    bottom = vals[y1, x0] * (1 - tx) + vals[y1, x1] * tx
    return top * (1 - ty) + bottom * ty


def _fraction(a, a0, a1):
    return np.where(a1 > a0, (a - a0) / np.maximum(a1 - a0, 1), 0.0)


def refine(key, shade, nchannels, tol, cell, measure=None, on_progress=None, cancel_event=None):
    """Values (H, W, nchannels) at every sample of the grid, shaded or interpolated.

    key: (H, W) int array, the surface each sample sees (-1: nothing to shade, the value is 0).
    shade(iy, ix, on_progress) returns the exact values (n, nchannels) at samples (iy, ix);
    on_progress(done, total) is then called with samples settled so far. measure(values) gives
    the quantities (n, k) the error test is applied to (default: every channel); they must be
    linear in the values, so that interpolating the values interpolates them.
    Returns (values, counts) with counts = {"samples_shaded", "samples_interpolated", "cells"}.
    """
    key = np.asarray(key)
    H, W = key.shape
    cell = max(1, int(cell))
    vals = np.zeros((H, W, nchannels))
    done = np.zeros((H, W), bool)
    total = int((key >= 0).sum())
    measure = measure or (lambda v: v)
    state = {"settled": 0, "top": None}  # samples shaded; largest |measure| shaded so far

    def compute(ys, xs):
        """Shade the samples (ys, xs) that see a surface and are not shaded yet."""
        if cancel_event is not None and cancel_event.is_set():
            raise Cancelled("cancelled")
        flat = np.unique(ys * W + xs)
        ys, xs = flat // W, flat % W
        m = (key[ys, xs] >= 0) & ~done[ys, xs]
        ys, xs = ys[m], xs[m]
        if len(ys) == 0:
            return
        base = state["settled"]
        report = (lambda d, t: on_progress(min(total, base + d * len(ys) // max(t, 1)), total)
                  ) if on_progress else None
        v = np.asarray(shade(ys, xs, report), dtype=np.float64).reshape(len(ys), nchannels)
        vals[ys, xs] = v
        done[ys, xs] = True
        m = np.abs(measure(v)).max(axis=0)
        state["top"] = m if state["top"] is None else np.maximum(state["top"], m)
        state["settled"] += len(ys)

    lx, ly = _lattice(W, cell), _lattice(H, cell)
    gy, gx = np.meshgrid(ly, lx, indexing="ij")
    compute(gy.ravel(), gx.ravel())
    px = (lx[:-1], lx[1:]) if len(lx) > 1 else (lx, lx)
    py = (ly[:-1], ly[1:]) if len(ly) > 1 else (ly, ly)
    cy0, cx0 = np.meshgrid(py[0], px[0], indexing="ij")
    cy1, cx1 = np.meshgrid(py[1], px[1], indexing="ij")
    cells = [a.ravel() for a in (cx0, cy0, cx1, cy1)]
    surfaces = _Surfaces(key)
    accepted = []
    while len(cells[0]):
        x0, y0, x1, y1 = cells
        # cells of at most 2 x 2 samples have only corners, all shaded
        keep = (x1 - x0 >= 2) | (y1 - y0 >= 2)
        same = surfaces.uniform(x0, y0, x1, y1)
        empty = same & (key[y0, x0] < 0)
        keep &= ~empty
        x0, y0, x1, y1, same = x0[keep], y0[keep], x1[keep], y1[keep], same[keep]
        xm, ym = (x0 + x1) // 2, (y0 + y1) // 2
        tests = ((xm, y0), (xm, y1), (x0, ym), (x1, ym), (xm, ym))
        compute(np.concatenate([t[1] for t in tests]), np.concatenate([t[0] for t in tests]))
        ok = same.copy()
        for tx, ty in tests:
            if not ok.any():
                break
            guess = _lerp2(vals, x0, y0, x1, y1, _fraction(tx, x0, x1)[:, None],
                           _fraction(ty, y0, y1)[:, None])
            exact = measure(vals[ty, tx])
            err = np.abs(exact - measure(guess))
            ok &= (err <= tol * (np.abs(exact) + DARK * state["top"])).all(axis=1)
        accepted.append(np.stack([x0[ok], y0[ok], x1[ok], y1[ok]]))
        if on_progress:
            area = ((x1[ok] - x0[ok] + 1) * (y1[ok] - y0[ok] + 1)).sum()
            on_progress(min(total, state["settled"] + int(area)), total)
        x0, y0, x1, y1, xm, ym = (a[~ok] for a in (x0, y0, x1, y1, xm, ym))
        cells = _children(x0, y0, x1, y1, xm, ym)
    acc = np.concatenate(accepted, axis=1) if accepted else np.zeros((4, 0), np.int64)
    filled = _fill(vals, done, key, acc)
    missing = (key >= 0) & ~done & ~filled
    if missing.any():  # cannot happen (every cell splits to corners): shade rather than guess
        compute(*np.nonzero(missing))
    if on_progress:
        on_progress(total, total)
    counts = {"samples_shaded": int(done.sum()),
              "samples_interpolated": int(((key >= 0) & ~done).sum()), "cells": int(acc.shape[1])}
    return vals, counts


def _children(x0, y0, x1, y1, xm, ym):
    """The four quarters of each cell (halves or the cell itself along a side of 1 sample)."""
    def halves(a0, a1, am):
        split = a1 - a0 >= 2
        cut = np.where(split, am, a1)
        # a side that does not split keeps one child, the cell's own side
        return [(a0, cut, np.ones(len(a0), bool)), (cut, a1, split)]

    out = [[], [], [], []]
    for ax0, ax1, realx in halves(x0, x1, xm):
        for ay0, ay1, realy in halves(y0, y1, ym):
            real = realx & realy
            for lst, a in zip(out, (ax0, ay0, ax1, ay1)):
                lst.append(a[real])
    return [np.concatenate(lst) for lst in out]


def _fill(vals, done, key, acc):
    """Bilinear values at the samples of the accepted cells that were not shaded; returns the
    mask of samples filled. Cells sharing an edge give it the same values (linear between the
    same two corners), so the interpolated image has no cracks."""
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
