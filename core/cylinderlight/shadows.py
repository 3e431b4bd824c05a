"""Shadows (paper sec. 5): the parts of a row of tubes that a point sees, from the C library.

``row_visible`` wraps ``cl_row_visible`` (core/clib/cylinderlight.h). ``line_visible`` and
``shadow_candidates`` expose the stages behind it (core/clib/shadow.h): the per-rig candidate
patches (the pyramid of P over the C-plane, eq. (4)) shared by every row of a point, and a line
parallel to a row's axis, offset across it, for the penumbra option (several linear sources across
a tube's width); ``penumbra_offsets`` places those lines as cl_shade does.
``point_light_visible`` wraps ``cl_point_light_visible``: the shadows of a point light (the
paper's Fig. 9b comparison).
"""
import numpy as np

from . import _clib


def row_visible(cscene, rig, row, P, N, self_patch=-1, tol=1e-4, max_iv=256):
    """The parts of row `row` of the rig (a ``_clib.Rig`` struct) visible from P (normal N).

    Returns sorted disjoint intervals ``(x0, x1)`` of the axis coordinate, inside the row's tubes
    and in front of P's tangent plane; `self_patch` is the patch P lies on (or -1), `tol` the
    accuracy of the interval ends relative to the tube length.
    """
    return _clib.row_visible(cscene.handle, rig, row, P, N, self_patch, tol, max_iv)


def shadow_candidates(cscene, rig, P, N):
    """Indices of the patches that may shadow P from the rig (eq. (4) pyramid and tangent plane)."""
    return _clib.shadow_candidates(cscene.handle, rig, P, N, max(cscene.patches.n, 1))


def line_visible(cscene, rig, row, P, N, dy=0.0, dz=0.0, self_patch=-1, tol=1e-4,
                 candidates=None, max_iv=256, method="pencil"):
    """Like row_visible for the row's axis moved by dy*across + dz*normal.

    Returns ``(intervals, nodes)``, nodes = Bezier-clipping nodes visited (0: settled by the
    bounding tests alone). `candidates` (from shadow_candidates) skips the per-patch pyramid test.
    `method`: the shadow stage's method, "pencil" or "clip" (render.shadow_method).
    """
    if method not in _clib.SHADOW_METHODS:
        raise ValueError(f"method must be one of {sorted(_clib.SHADOW_METHODS)}, got {method!r}")
    return _clib.line_visible(cscene.handle, rig, row, P, N, dy, dz, self_patch, tol, candidates,
                              max_iv, _clib.SHADOW_METHODS[method])


def pair_visible(cscene, rig, row, P, N, offsets, self_patch=-1, tol=1e-4, max_iv=256,
                 reuse=True):
    """The visible intervals of the lines at `offsets` t across the row's width (along the
    direction u of penumbra_span, each inside its span), taken in that order as cl_shade takes
    the lines of one (point, row) pair with the pencil method: each line's walk starts where the
    previous one's stopped (the pair's sector). One interval list per line. reuse False: each
    line examines every sub-patch afresh instead of reading what the earlier lines found about
    it (the reference of that reuse, which must give the same answers bit for bit)."""
    return _clib.pair_visible(cscene.handle, rig, row, P, N, offsets, self_patch, tol, max_iv,
                              reuse)


def penumbra_span(rig, row, P, N):
    """The span of offsets across the row's width that P sees (penumbra.c): (seen, u, t) with u
    the direction (across, normal) of the offsets, t their range in front of P's tangent plane,
    seen False when all of the width is behind it; CLibError for invalid arguments."""
    return _clib.penumbra_span(rig, row, P, N)


def penumbra_offsets(rig, row, P, N, lines):
    """(dy, dz) offsets of `lines` linear sources across the tube's width as seen from P, where
    cl_shade puts them with render.penumbra_lines = lines.

    A Lambertian tube seen from P is the strip of width 2r through its axis turned to face P (paper
    sec. 2), across the axis and the line of sight; the lines sit at the midpoints of `lines`
    equal parts of the part of it in front of P's tangent plane (penumbra_span).
    [] when all of it is behind the tangent plane.
    """
    if int(lines) < 1:
        raise _clib.CLibError(f"penumbra_offsets: lines must be at least 1, got {lines}")
    seen, u, t = penumbra_span(rig, row, P, N)
    if not seen:
        return []
    mids = t[0] + (np.arange(int(lines)) + 0.5) * (t[1] - t[0]) / int(lines)
    return [(float(u[0] * m), float(u[1] * m)) for m in mids]


def point_light_visible(cscene, P, N, L, self_patch=None, threads=0, on_progress=None,
                        cancel_event=None):
    """Per point P[k] (unit normal N[k], on patch self_patch[k] or -1): 1 where the point light at
    L is unobstructed, 0 where a patch blocks it or L is behind P's tangent plane (a fraction only
    on an occluder's edge, within a millionth of the scene size). Threads in C; on_progress(done,
    total) and cancel_event as for the renders."""
    P, N = _clib.f64(P).reshape(-1, 3), _clib.f64(N).reshape(-1, 3)
    sp = None if self_patch is None else _clib.i32(self_patch)
    out = np.zeros(len(P))
    _clib.point_light_visible(cscene.handle, P, N, sp, L, threads, out, on_progress, cancel_event)
    return out
