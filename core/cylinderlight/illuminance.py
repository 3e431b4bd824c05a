"""Illuminance from lamp rigs (eq. 1-2) at given points, without shadows (a scene's grids, shadowed,
are studies.py's).

`illuminance` calls the C library's cl_row_illuminance once per (point, row): convenient for tests
and small sets of points; renders and grids go through cl_shade (threads in C).
"""
import ctypes as C

import numpy as np

from . import _clib

MODELS = {"cylinder": _clib.DIFFUSE_CYLINDER, "strip": _clib.DIFFUSE_STRIP}


def row_illuminance(rig, row, P, N, model="cylinder", tol=1e-3, visible=None):
    """Illuminance (lux) at one point P with unit normal N from row `row` of `rig`; `visible` is an
    optional (k, 2) array of visible axis intervals (None: the whole tubes)."""
    p = _clib.f64(P).reshape(3)
    n = _clib.f64(N).reshape(3)
    iv = None if visible is None else _clib.f64(visible).reshape(-1)
    niv = 0 if iv is None else len(iv) // 2
    E = _clib.lib().cl_row_illuminance(C.byref(rig.struct), int(row), _clib.ptr(p), _clib.ptr(n),
                                       _clib.ptr(iv), niv, MODELS[model], float(tol))
    if np.isnan(E):
        raise ValueError("cl_row_illuminance: invalid arguments")
    return E


def illuminance(rigs, P, N, model="cylinder", tol=1e-3):
    """Illuminance (lux) at points P (n, 3) (or one point (3,)) with unit normals N (same shape, or
    one normal for all) from every row of every rig, without shadows."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, not {model!r}")
    P = np.asarray(P, dtype=np.float64)
    single = P.ndim == 1
    P = np.atleast_2d(P)
    N = np.broadcast_to(np.asarray(N, dtype=np.float64), P.shape)
    fn = _clib.lib().cl_row_illuminance
    code = MODELS[model]
    E = np.zeros(len(P))
    p = np.zeros(3)
    n = np.zeros(3)
    pp, pn = _clib.ptr(p), _clib.ptr(n)
    for rig in rigs:
        ref = C.byref(rig.struct)
        for k in range(len(P)):
            p[:] = P[k]
            n[:] = N[k]
            for row in range(rig.nrows):
                E[k] += fn(ref, row, pp, pn, None, 0, code, tol)
    if np.any(np.isnan(E)):
        raise ValueError("cl_row_illuminance: invalid arguments (non-finite point or normal)")
    return E[0] if single else E
