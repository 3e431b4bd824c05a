"""Visibility of a tube's surface from a point, against a fine triangle mesh of the scene.

For a point P and one ruling of a tube (the line B + x a on the cylinder at angle phi), the rays
from P to the ruling fill a fan (a half-plane through P). A triangle meets the fan in a segment;
projected centrally from P onto the ruling, the part of that segment between P and the ruling hides
an interval of x. The union of those intervals is exactly what the mesh hides of that ruling, so the
quadrature in ``cylinder`` integrates along x over the visible pieces only: no step function under
a quadrature rule. Triangles are culled per point and tube by their angular extent in the plane
perpendicular to the tubes and by their extent along the axis.

``ray_hits`` is a plain vectorised Moller-Trumbore ray caster for cross-checks.
"""
import numpy as np


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


class Occluders:
    """A triangle mesh (n, 3, 3) in metres."""

    def __init__(self, triangles):
        self.tri = np.ascontiguousarray(triangles, dtype=np.float64).reshape(-1, 3, 3)

    def at(self, P, N, offset=0.0):
        """The mesh as seen from P (unit normal N), lifted by `offset` along N first: a point on
        a curved surface must be lifted above the mesh's chord error, or the surface would shadow
        itself through its own facets."""
        return PointView(self, np.asarray(P, float) + offset * np.asarray(N, float),
                         np.asarray(N, float))


class PointView:
    """Work shared by every tube seen from one ray origin Po."""

    def __init__(self, occ, Po, N):
        self.Po, self.N = Po, N
        rel = occ.tri - Po
        # rays leave Po above its tangent plane: a triangle wholly below it hides nothing
        self.rel = rel[(rel @ N).max(axis=1) >= 0]
        self.cache = {}

    def candidates(self, tube):
        """Triangles that may hide part of `tube` from Po: (X, U, W) coordinates of their
        vertices relative to Po (along the axis, across, rig normal), each (m, 3), or None."""
        if not len(self.rel):
            return None
        cache, Po = self.cache, self.Po
        fkey = (tuple(tube.a), tuple(tube.e1))
        if fkey not in cache:
            rel = self.rel
            U, W = rel @ tube.e1, rel @ tube.e2
            cr = [U[:, i] * W[:, (i + 1) % 3] - W[:, i] * U[:, (i + 1) % 3] for i in range(3)]
            around = ((cr[0] >= 0) & (cr[1] >= 0) & (cr[2] >= 0)) | (
                (cr[0] <= 0) & (cr[1] <= 0) & (cr[2] <= 0))
            cache[fkey] = (rel @ tube.a, U, W, np.arctan2(W, U), around)
        X, U, W, ang, around = cache[fkey]
        c = tube.A - Po
        cu, cw = float(c @ tube.e1), float(c @ tube.e2)
        rkey = fkey + (cu, cw, tube.r)
        if rkey not in cache:
            half = np.arcsin(min(1.0, tube.r / np.hypot(cu, cw))) + 1e-9
            d = _wrap(ang - np.arctan2(cw, cu))
            span = d.max(axis=1) - d.min(axis=1)
            front = (span <= np.pi) & (d.max(axis=1) >= -half) & (d.min(axis=1) <= half)
            db = _wrap(d + np.pi)
            back = (span > np.pi) & ((db.max(axis=1) >= np.pi - half) |
                                     (db.min(axis=1) <= half - np.pi))
            cache[rkey] = np.nonzero(front | back | around)[0]
        idx = cache[rkey]
        if not len(idx):
            return None
        Xr = X[idx]
        xp = float((Po - tube.A) @ tube.a)
        lo, hi = min(0.0, tube.x0 - xp), max(0.0, tube.x1 - xp)
        k = idx[(Xr.max(axis=1) >= lo) & (Xr.min(axis=1) <= hi)]
        if not len(k):
            return None
        return X[k], U[k], W[k]


def hidden_intervals(cand, Po, tube, phi):
    """Intervals of x hidden on the rulings at angles phi (M,): arrays lo, hi (M, m), NaN
    where a triangle hides nothing of that ruling."""
    X, U, W = cand
    c = tube.A - Po
    bu = float(c @ tube.e1) + tube.r * np.cos(phi)
    bw = float(c @ tube.e2) + tube.r * np.sin(phi)
    H = np.hypot(bu, bw)[:, None, None]
    cs, sn = (bu / H[:, 0, 0])[:, None, None], (bw / H[:, 0, 0])[:, None, None]
    Y = U[None] * cs + W[None] * sn          # toward the ruling, in the fan plane
    Z = -U[None] * sn + W[None] * cs         # signed distance from the fan plane
    Xb = np.broadcast_to(X[None], Y.shape)
    pos = Z >= 0
    ends = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        cross = pos[..., i] != pos[..., j]
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(cross, Z[..., i] / np.where(cross, Z[..., i] - Z[..., j], 1), 0)
        ends.append((cross, Xb[..., i] + t * (Xb[..., j] - Xb[..., i]),
                     Y[..., i] + t * (Y[..., j] - Y[..., i])))
    flags = np.stack([e[0] for e in ends], axis=-1)
    xs = np.stack([e[1] for e in ends], axis=-1)
    ys = np.stack([e[2] for e in ends], axis=-1)
    first = np.argmax(flags, axis=-1)[..., None]
    last = 2 - np.argmax(flags[..., ::-1], axis=-1)[..., None]
    x1, y1 = np.take_along_axis(xs, first, -1)[..., 0], np.take_along_axis(ys, first, -1)[..., 0]
    x2, y2 = np.take_along_axis(xs, last, -1)[..., 0], np.take_along_axis(ys, last, -1)[..., 0]
    Hm = H[..., 0]
    ylo, yhi = 1e-9 * Hm, Hm
    valid = flags.any(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        dy = y2 - y1
        flat = np.abs(dy) < 1e-300
        sa = np.where(flat, 0.0, (np.where(dy > 0, ylo, yhi) - y1) / np.where(flat, 1, dy))
        sb = np.where(flat, 1.0, (np.where(dy > 0, yhi, ylo) - y1) / np.where(flat, 1, dy))
        sa, sb = np.maximum(sa, 0.0), np.minimum(sb, 1.0)
        inside = np.where(flat, (y1 > ylo) & (y1 < yhi), sb > sa)
        valid &= inside
        xa, ya = x1 + sa * (x2 - x1), y1 + sa * (y2 - y1)
        xb, yb = x1 + sb * (x2 - x1), y1 + sb * (y2 - y1)
        pa = xa * Hm / ya
        pb = xb * Hm / yb
    xp = float((Po - tube.A) @ tube.a)
    lo = np.where(valid, np.minimum(pa, pb) + xp, np.nan)
    hi = np.where(valid, np.maximum(pa, pb) + xp, np.nan)
    return lo, hi


def visible_pieces(lo, hi, a, b):
    """The parts of [a[k], b[k]] not covered by the intervals lo[k], hi[k] (NaN = none), for each
    ruling k: (ruling index, start, end) of every visible piece, flat arrays."""
    M = len(a)
    if lo is None:
        lo = np.full((M, 0), np.nan)
        hi = lo
    lo = np.where(np.isnan(lo), np.inf, lo)
    hi = np.where(np.isnan(hi), np.inf, hi)
    lo = np.concatenate([lo, np.full((M, 1), np.inf)], axis=1)  # sentinel: the last gap
    hi = np.concatenate([hi, np.full((M, 1), np.inf)], axis=1)
    order = np.argsort(lo, axis=1)
    lo = np.take_along_axis(lo, order, 1)
    hi = np.take_along_axis(hi, order, 1)
    runmax = np.maximum.accumulate(hi, axis=1)
    prev = np.concatenate([np.full((M, 1), -np.inf), runmax[:, :-1]], axis=1)
    start = lo > prev
    ga = np.maximum(prev, np.asarray(a)[:, None])
    gb = np.minimum(lo, np.asarray(b)[:, None])
    ok = start & (gb > ga)
    k, j = np.nonzero(ok)
    return k, ga[k, j], gb[k, j]


def ray_hits(tri, origins, dirs, tmax, eps=1e-12, chunk=1 << 22):
    """Whether each ray origin + t dir, 0 < t < tmax, hits a triangle (Moller-Trumbore, brute
    force in chunks): bool (n,)."""
    tri = np.asarray(tri, float)
    d = np.atleast_2d(dirs)
    o = np.broadcast_to(np.asarray(origins, float), d.shape)
    tmax = np.broadcast_to(np.asarray(tmax, float), (len(o),))
    out = np.zeros(len(o), bool)
    if not len(tri):
        return out
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    step = max(1, chunk // len(tri))
    for s in range(0, len(o), step):
        oo, dd, tm = o[s:s + step, None], d[s:s + step, None], tmax[s:s + step, None]
        p = np.cross(dd, e2[None])
        det = np.einsum("rtk,tk->rt", p, e1)
        with np.errstate(invalid="ignore", divide="ignore"):
            inv = 1.0 / det
            tv = oo - v0[None]
            u = np.einsum("rtk,rtk->rt", tv, p) * inv
            q = np.cross(tv, e1[None])
            v = np.einsum("rtk,rtk->rt", dd, q) * inv
            t = np.einsum("tk,rtk->rt", e2, q) * inv
        hit = (np.abs(det) > eps) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < tm)
        out[s:s + step] = hit.any(axis=1)
    return out
