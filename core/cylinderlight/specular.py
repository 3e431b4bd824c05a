"""Specular reflection of the tubes (paper sec. 6, eq. (7)-(10)): Python access to the C library.

``row_specular`` is the specular radiance (cd/m^2 for k0 = 1) at a point from one row of a rig:
the integral over the visible lamp surface of L * lobe(theta) dOmega, the lobe normalised
((n+1)/(2 pi) cos^n, the scene format's) or the paper's (cos^n). Error contract (C header
core/clib/specular.h): ``|I - I_exact| <= tol * I_exact + tol**2 * M``, M the largest value the row
could give (L, or L * 2 pi / (n+1) for the paper's lobe); rows outside the cone of eq. (10) give
exactly 0 (``row_in_specular_cone`` tells which; ``specular_row_range`` bounds them all at once).
"""
from . import _clib
from ._clib import SPEC_ALL, SPEC_NO_CONE
# the methods and the statistics, for the callers of row_specular
from ._clib import SPEC_ARVO, SPEC_ASYMPTOTIC, SPEC_CONTOUR, SPEC_STRIP  # noqa: F401
from ._clib import SPEC_ARVO_MAX as ARVO_MAX, SpecularStats  # noqa: F401


def row_specular(rig_struct, row, P, N, R, n, normalised=True, intervals=None, tol=1e-3,
                 methods=SPEC_ALL, cone=True, stats=None):
    """Specular radiance at P (unit normal N, unit mirror direction R) from row `row`.

    intervals: the visible parts (x0, x1) of the row along the axis (sorted, disjoint), None for
    the whole tubes. methods: SPEC_* bits the C library may use (the contour method is always
    allowed; SPEC_STRIP: a tube is the paper's strip through the axis facing P instead of the true
    cylinder); cone=False integrates every tube, even outside the cone of eq. (10) (benchmarks).
    stats: a SpecularStats to add to. Raises ValueError (_clib.InvalidArgument) for invalid
    arguments, with the C library's message.
    """
    flags = int(methods) | (0 if cone else SPEC_NO_CONE)
    return _clib.row_specular(rig_struct, row, P, N, R, n, normalised, intervals, tol, flags,
                              stats)


def row_in_specular_cone(rig_struct, row, P, R, n, tol=1e-3):
    """eq. (10): may row `row` hold more than tol**2/2 of the lobe about R? (False: skip it.)"""
    return _clib.row_in_specular_cone(rig_struct, row, P, R, n, tol)


def specular_row_range(rig_struct, P, R, n, tol=1e-3):
    """eq. (10)'s box across the rows: (lo, hi), the across-offsets of the rows that may meet the
    cone (rows outside give exactly 0), or None when no row can."""
    return _clib.specular_row_range(rig_struct, P, R, n, tol)
