"""Shadows (paper sec. 5): the parts of a row of tubes that a point sees, from the C library.

``row_visible`` wraps ``cl_row_visible`` (core/clib/cylinderlight.h). ``line_visible`` and
``shadow_candidates`` expose the stages behind it (core/clib/shadow.h): the per-rig candidate
patches (the pyramid of P over the C-plane, eq. 4) shared by every row of a point, and a line
parallel to a row's axis, offset across it, for the penumbra option (several linear sources across
a tube's width); ``penumbra_offsets`` places those lines as cl_shade does.
``point_light_visible`` wraps ``cl_point_light_visible``: the shadows of a point light (the
paper's Fig. 9b comparison).
"""
import ctypes as C

import numpy as np

from . import _clib

_declared = False


def _lib():
    """The library, with the prototypes of the internal shadow stages declared once."""
    global _declared
    h = _clib.lib()
    if not _declared:
        h.cl_shadow_candidates.restype = C.c_int32
        h.cl_shadow_candidates.argtypes = [C.c_void_p, C.POINTER(_clib.Rig), _clib._D, _clib._D,
                                           _clib._I32, C.c_int32]
        h.cl_line_visible.restype = C.c_int32
        h.cl_line_visible.argtypes = [C.c_void_p, C.POINTER(_clib.Rig), C.c_int32, C.c_double,
                                      C.c_double, _clib._D, _clib._D, C.c_int32, C.c_double,
                                      _clib._I32, C.c_int32, _clib._D, C.c_int32,
                                      C.POINTER(C.c_int64)]
        h.cl_penumbra_span.restype = C.c_int
        h.cl_penumbra_span.argtypes = [C.POINTER(_clib.Rig), C.c_int32, _clib._D, _clib._D,
                                       _clib._D, _clib._D]
        _declared = True
    return h


def _vec(v, name):
    a = _clib.f64(v).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector")
    return a


def _intervals(rc, buf, what):
    if rc == _clib.CL_ERR_LIMIT:
        raise _clib.CLibError(f"{what}: more visible intervals than max_iv")
    if rc < 0:
        raise _clib.CLibError(f"{what}: invalid argument (error {rc})")
    return [(float(buf[2 * k]), float(buf[2 * k + 1])) for k in range(rc)]


def row_visible(cscene, rig, row, P, N, self_patch=-1, tol=1e-4, max_iv=256):
    """The parts of row `row` of the rig (a ``_clib.Rig`` struct) visible from P (normal N).

    Returns sorted disjoint intervals ``(x0, x1)`` of the axis coordinate, inside the row's tubes
    and in front of P's tangent plane; `self_patch` is the patch P lies on (or -1), `tol` the
    accuracy of the interval ends relative to the tube length.
    """
    P, N = _vec(P, "P"), _vec(N, "N")
    buf = np.zeros(2 * max_iv)
    rc = _clib.lib().cl_row_visible(cscene.handle, C.byref(rig), int(row), _clib.ptr(P),
                                    _clib.ptr(N), int(self_patch), float(tol), _clib.ptr(buf),
                                    int(max_iv))
    return _intervals(rc, buf, "cl_row_visible")


def shadow_candidates(cscene, rig, P, N):
    """Indices of the patches that may shadow P from the rig (eq. 4 pyramid and tangent plane)."""
    P, N = _vec(P, "P"), _vec(N, "N")
    out = np.zeros(max(cscene.patches.n, 1), np.int32)
    rc = _lib().cl_shadow_candidates(cscene.handle, C.byref(rig), _clib.ptr(P), _clib.ptr(N),
                                     _clib.ptr(out, _clib._I32), len(out))
    if rc < 0:
        raise _clib.CLibError(f"cl_shadow_candidates: error {rc}")
    return out[:rc].copy()


def line_visible(cscene, rig, row, P, N, dy=0.0, dz=0.0, self_patch=-1, tol=1e-4,
                 candidates=None, max_iv=256, method="pencil"):
    """Like row_visible for the row's axis moved by dy*across + dz*normal.

    Returns ``(intervals, nodes)``, nodes = Bezier-clipping nodes visited (0: settled by the
    bounding tests alone). `candidates` (from shadow_candidates) skips the per-patch pyramid test.
    `method`: the shadow stage's method, "pencil" or "clip" (render.shadow_method).
    """
    P, N = _vec(P, "P"), _vec(N, "N")
    buf = np.zeros(2 * max_iv)
    nodes = C.c_int64(0)
    cand = None if candidates is None else _clib.i32(candidates)
    if method not in _clib.SHADOW_METHODS:
        raise ValueError(f"method must be one of {sorted(_clib.SHADOW_METHODS)}, got {method!r}")
    rc = _clib.lib().cl_line_visible_method(
        cscene.handle, C.byref(rig), int(row), float(dy), float(dz), _clib.ptr(P), _clib.ptr(N),
        int(self_patch), float(tol), _clib.ptr(cand, _clib._I32), 0 if cand is None else len(cand),
        _clib.ptr(buf), int(max_iv), C.byref(nodes), _clib.SHADOW_METHODS[method])
    return _intervals(rc, buf, "cl_line_visible"), int(nodes.value)


def penumbra_span(rig, row, P, N):
    """cl_penumbra_span (penumbra.c): (rc, u, t) with u the direction (across, normal) of the
    offsets across the tube's width that P sees, t their range in front of P's tangent plane;
    rc 1, 0 when all of the width is behind the plane, negative for invalid arguments."""
    u, t = np.zeros(2), np.zeros(2)
    rc = _lib().cl_penumbra_span(C.byref(rig), int(row), _clib.ptr(_vec(P, "P")),
                                 _clib.ptr(_vec(N, "N")), _clib.ptr(u), _clib.ptr(t))
    return rc, u, t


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
    rc, u, t = penumbra_span(rig, row, P, N)
    if rc < 0:
        raise _clib.CLibError(f"cl_penumbra_span: invalid argument (error {rc})")
    if rc == 0:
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
    light = _vec(L, "light position")
    progress = _clib.Progress()
    err = C.create_string_buffer(256)
    rc = _clib.run_long(
        lambda: _clib.lib().cl_point_light_visible(cscene.handle, len(P), _clib.ptr(P),
                                                   _clib.ptr(N), _clib.ptr(sp, _clib._I32),
                                                   _clib.ptr(light), int(threads),
                                                   _clib.ptr(out), C.byref(progress), err,
                                                   len(err)),
        progress, on_progress, cancel_event)
    _clib.check(rc, err, "point light shadows")
    return out
