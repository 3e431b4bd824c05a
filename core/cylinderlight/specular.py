"""Specular reflection of the tubes (paper sec. 6, eq. 7-10): Python access to the C library.

``row_specular`` is the specular radiance (cd/m^2 for k0 = 1) at a point from one row of a rig:
the integral over the visible lamp surface of L * lobe(theta) dOmega, the lobe normalised
((n+1)/(2 pi) cos^n, the scene format's) or the paper's (cos^n). Error contract (C header
core/clib/specular.h): ``|I - I_exact| <= tol * I_exact + tol**2 * M``, M the largest value the row
could give (L, or L * 2 pi / (n+1) for the paper's lobe); rows outside the cone of eq. (10) give
exactly 0 (``row_in_specular_cone`` tells which; ``specular_row_range`` bounds them all at once).
"""
import ctypes as C

import numpy as np

from . import _clib

SPEC_ARVO = 1
SPEC_ASYMPTOTIC = 2
SPEC_CONTOUR = 4
SPEC_ALL = 7
SPEC_NO_CONE = 8
SPEC_STRIP = 16  # a tube as the paper's strip through the axis facing P, not the true cylinder
ARVO_MAX = 64

_D = C.POINTER(C.c_double)


class SpecularStats(C.Structure):
    """cl_specular_stats: what a call did (polygons by method, tubes skipped by eq. 10, evals,
    closed-form polygons whose end arcs needed fine chords)."""
    _fields_ = [(name, C.c_int64) for name in (
        "polygons", "by_arvo", "by_asymptotic", "by_contour", "tubes_skipped", "evals",
        "fine_arcs")]

    def as_dict(self):
        return {name: int(getattr(self, name)) for name, _ in self._fields_}


_declared = set()


def _fn(name):
    """The C function `name` with its prototype (declared here: specular.h is this module's)."""
    lib = _clib.lib()
    fn = getattr(lib, name)
    if name not in _declared:
        rig = C.POINTER(_clib.Rig)
        if name == "cl_row_in_specular_cone":
            fn.restype = C.c_int
            fn.argtypes = [rig, C.c_int, _D, _D, C.c_double, C.c_double]
        elif name == "cl_specular_row_range":
            fn.restype = C.c_int
            fn.argtypes = [rig, _D, _D, C.c_double, C.c_double, _D]
        elif name == "cl_row_specular_ex":
            fn.restype = C.c_double
            fn.argtypes = [rig, C.c_int32, _D, _D, _D, C.c_double, C.c_int32, _D, C.c_int32,
                           C.c_double, C.c_int32, C.POINTER(SpecularStats)]
        _declared.add(name)
    return fn


def _intervals(intervals):
    if intervals is None:
        return None, 0
    iv = _clib.f64(np.asarray(intervals, float).reshape(-1))
    if iv.size % 2:
        raise ValueError("intervals must be pairs (x0, x1)")
    return iv, iv.size // 2


def row_specular(rig_struct, row, P, N, R, n, normalised=True, intervals=None, tol=1e-3,
                 methods=SPEC_ALL, cone=True, stats=None):
    """Specular radiance at P (unit normal N, unit mirror direction R) from row `row`.

    intervals: the visible parts (x0, x1) of the row along the axis (sorted, disjoint), None for
    the whole tubes. methods: SPEC_* bits the C library may use (the contour method is always
    allowed; SPEC_STRIP: a tube is the paper's strip through the axis facing P instead of the true
    cylinder); cone=False integrates every tube, even outside the cone of eq. (10) (benchmarks).
    stats: a SpecularStats to add to. Raises ValueError for invalid arguments (NaN from C).
    """
    iv, niv = _intervals(intervals)
    flags = int(methods) | (0 if cone else SPEC_NO_CONE)
    v = _fn("cl_row_specular_ex")(
        C.byref(rig_struct), int(row), _clib.ptr(_clib.f64(P)), _clib.ptr(_clib.f64(N)),
        _clib.ptr(_clib.f64(R)), float(n), 1 if normalised else 0, _clib.ptr(iv), niv,
        float(tol), flags, C.byref(stats) if stats is not None else None)
    if np.isnan(v):
        raise ValueError("cl_row_specular: invalid arguments")
    return v


def row_in_specular_cone(rig_struct, row, P, R, n, tol=1e-3):
    """Eq. (10): may row `row` hold more than tol**2/2 of the lobe about R? (False: skip it.)"""
    rc = _fn("cl_row_in_specular_cone")(C.byref(rig_struct), int(row), _clib.ptr(_clib.f64(P)),
                                        _clib.ptr(_clib.f64(R)), float(n), float(tol))
    if rc < 0:
        raise ValueError("cl_row_in_specular_cone: invalid arguments")
    return bool(rc)


def specular_row_range(rig_struct, P, R, n, tol=1e-3):
    """Eq. (10)'s box across the rows: (lo, hi), the across-offsets of the rows that may meet the
    cone (rows outside give exactly 0), or None when no row can."""
    out = np.zeros(2)
    rc = _fn("cl_specular_row_range")(C.byref(rig_struct), _clib.ptr(_clib.f64(P)),
                                      _clib.ptr(_clib.f64(R)), float(n), float(tol),
                                      _clib.ptr(out))
    if rc < 0:
        raise ValueError("cl_specular_row_range: invalid arguments")
    return (float(out[0]), float(out[1])) if rc else None
