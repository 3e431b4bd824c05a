"""The sub-patch extraction behind the shadow stage's Bezier clipping (core/clib/bezier.c), which
now runs the de Casteljau steps along u over whole rows of control points at once: the part
[u0, u1] x [v0, v1] of a rational patch must be that patch re-parametrised, checked against an
independent evaluation (Bernstein sums in numpy) of the original patch.

cl_bez_sub_patch is internal (bezier.h), called through its probe (cl_probe_bez_sub_patch); the
shadow answers themselves are checked against rays in test_shadows*.py."""
from math import comb

import numpy as np
import pytest

from cylinderlight import _clib


def bernstein(n, t):
    t = np.asarray(t, dtype=float)
    return np.stack([comb(n, i) * t ** i * (1.0 - t) ** (n - i) for i in range(n + 1)], axis=-1)


def evaluate(h, u, v):
    """Euclidean points of the rational patch with homogeneous control points h (du+1, dv+1, 4)
    at the parameter grids u x v."""
    du, dv = h.shape[0] - 1, h.shape[1] - 1
    H = np.einsum("ai,bj,ijk->abk", bernstein(du, u), bernstein(dv, v), h)
    return H[..., :3] / H[..., 3:]


def sub_patch(h, u0, u1, v0, v1, in_place):
    src = np.ascontiguousarray(h, dtype=np.float64).copy()
    out = src if in_place else np.full_like(src, np.nan)
    _clib.bez_sub_patch(src, u0, u1, v0, v1, out)
    return out


@pytest.mark.parametrize("du,dv", [(1, 1), (3, 3), (2, 5), (6, 3), (1, 7)])
@pytest.mark.parametrize("in_place", [False, True])
def test_sub_patch_is_the_patch_reparametrised(du, dv, in_place):
    rng = np.random.default_rng(100 * du + dv)
    w = rng.uniform(0.3, 3.0, (du + 1, dv + 1, 1))
    h = np.concatenate([rng.normal(size=(du + 1, dv + 1, 3)) * w, w], axis=-1)
    s = np.linspace(0.0, 1.0, 7)
    # both directions, u only, v only (the other left whole), and a sliver
    for u0, u1, v0, v1 in [(0.13, 0.71, 0.4, 0.95), (0.2, 0.6, 0.0, 1.0), (0.0, 1.0, 0.05, 0.3),
                           (0.5, 0.5 + 1e-6, 0.0, 0.25)]:
        got = evaluate(sub_patch(h, u0, u1, v0, v1, in_place), s, s)
        want = evaluate(h, u0 + s * (u1 - u0), v0 + s * (v1 - v0))
        assert np.allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
