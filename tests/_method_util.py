"""The shadow stage's methods held to each other (shared by the tests of tests/shadows): each
finds an end of a visible part to tol_x (the tolerance times the shortest tube) and closes gaps up
to half of it, so the pencil method's answer and the clip method's (the reference) may disagree on
pieces of the line up to 2 tol_x long, never more."""
import numpy as np

import _shadows_util as U

from cylinderlight import shadows

TOL = 1e-3


def tol_x(rig, tol=TOL):
    return tol * min(b - a for a, b in zip(rig.x0, rig.x1))


def disagreement(a, b, x0, x1):
    """The pieces of [x0, x1] visible by one interval list and not the other: their lengths."""
    cuts = sorted({x0, x1, *[v for iv in a + b for v in iv]})
    pieces, start = [], None
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        m = 0.5 * (lo + hi)
        differ = U.inside(np.array([m]), a)[0] != U.inside(np.array([m]), b)[0]
        if differ and start is None:
            start = lo
        if not differ and start is not None:
            pieces.append(lo - start)
            start = None
    if start is not None:
        pieces.append(cuts[-1] - start)
    return pieces


def agree(cs, rig, row, P, N, self_patch=-1, dy=0.0, dz=0.0, tol=TOL):
    """Both methods on one line; asserts they agree to 2 tol_x; returns (pencil's parts, hidden
    pieces of the row seen by clip)."""
    got = {m: shadows.line_visible(cs, rig.struct, row, P, N, dy=dy, dz=dz,
                                   self_patch=self_patch, tol=tol, method=m)[0]
           for m in ("pencil", "clip")}
    pieces = disagreement(got["pencil"], got["clip"], rig.x0[0], rig.x1[-1])
    assert max(pieces, default=0.0) <= 2.0 * tol_x(rig, tol) * (1 + 1e-9), (P, row, dy, dz, got)
    return got["pencil"], got["clip"]


# where cl_penumbra_mean puts a row's lines across the width, in its order: the outer edges of
# the width P sees, the middle, then halves of halves
PAIR_SHARES = (0.0, 1.0, 0.5, 0.25, 0.75, 0.125, 0.375, 0.625, 0.875)


def agree_pair(cs, rig, row, P, N, self_patch=-1, tol=TOL, shares=PAIR_SHARES):
    """The lines of one (point, row) pair taken in turn as cl_shade takes them with the pencil
    method (each walks from where the previous one stopped: the pair's sector), each held to
    clip's answer for that line on its own to 2 tol_x, and all of them to the same walk without
    its reuse (each line examining every sub-patch afresh: no value kept for the pair's later
    lines nor for a deferred sub-patch's second examination), bit for bit. Returns the lines'
    parts."""
    seen, u, t = shadows.penumbra_span(rig.struct, row, P, N)
    if not seen:
        return []
    ts = [t[0] + f * (t[1] - t[0]) for f in shares]
    got = shadows.pair_visible(cs, rig.struct, row, P, N, ts, self_patch=self_patch, tol=tol)
    afresh = shadows.pair_visible(cs, rig.struct, row, P, N, ts, self_patch=self_patch, tol=tol,
                                  reuse=False)
    assert got == afresh, (P, row, got, afresh)
    for s, pencil in zip(ts, got):
        clip = shadows.line_visible(cs, rig.struct, row, P, N, dy=u[0] * s, dz=u[1] * s,
                                    self_patch=self_patch, tol=tol, method="clip")[0]
        pieces = disagreement(pencil, clip, rig.x0[0], rig.x1[-1])
        assert max(pieces, default=0.0) <= 2.0 * tol_x(rig, tol) * (1 + 1e-9), (P, row, s, got)
    return got


def offsets(rig, row, P, N):
    """The lines a row's mean takes first: the two outer edges of the width P sees and its middle
    (cl_penumbra_span), and the axis."""
    rc, u, t = shadows.penumbra_span(rig.struct, row, P, N)
    out = [(0.0, 0.0)]
    if rc > 0:
        out += [(u[0] * s, u[1] * s) for s in (t[0], 0.5 * (t[0] + t[1]), t[1])]
    return out
