"""Illuminance from lamp rigs (eq. (1)-(2)) at given points, without shadows (a scene's grids,
shadowed, are studies.py's).

`illuminance` calls the C library's cl_row_illuminance once per (point, row): convenient for tests
and small sets of points; renders and grids go through cl_shade (threads in C).
"""
import numpy as np

from . import _clib

MODELS = {"cylinder": _clib.DIFFUSE_CYLINDER, "strip": _clib.DIFFUSE_STRIP}


def row_illuminance(rig, row, P, N, model="cylinder", visible=None):
    """Illuminance (lux) at one point P with unit normal N from row `row` of `rig`; `visible` is an
    optional (k, 2) array of visible axis intervals (None: the whole tubes). Exact (closed form):
    there is no tolerance."""
    return _clib.row_illuminance(rig.struct, row, P, N, visible, MODELS[model])


def illuminance(rigs, P, N, model="cylinder"):
    """Illuminance (lux) at points P (n, 3) (or one point (3,)) with unit normals N (same shape, or
    one normal for all) from every row of every rig, without shadows (exact: closed form)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, not {model!r}")
    P = np.asarray(P, dtype=np.float64)
    single = P.ndim == 1
    P = np.atleast_2d(P)
    N = np.broadcast_to(np.asarray(N, dtype=np.float64), P.shape)
    code = MODELS[model]
    E = np.zeros(len(P))
    for rig in rigs:
        for k in range(len(P)):
            for row in range(rig.nrows):
                E[k] += _clib.row_illuminance(rig.struct, row, P[k], N[k], None, code)
    return E[0] if single else E
