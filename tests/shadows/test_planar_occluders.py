"""Parallelogram occluders (walls, desks, any untrimmed flat patch without twist) are cut by the
pencil method in closed form (planar_occlusion, shadow.c): the scan plane meets them in a segment
whose projection from P is the hidden interval. Their shadows' ends are exact, to rounding, not
to tol_x: held here to ray casting on the parallelogram's two triangles, each step between
visible and hidden located by bisection to 1e-12 of the row."""
import numpy as np
import pytest

import _shadows_util as U

from cylinderlight import shadows

UP = np.array([0.0, 0.0, 1.0])


def line_rig():
    """One row of one tube x in [-1, 1] along the axis y = 0, z = 2, emitting downward."""
    return U.RigStruct([0.0, 0.0, 2.0], [1, 0, 0], [0, -1, 0], [0.0], [-1.0], [1.0], radius=0.02)


def triangles(corners):
    c = np.asarray(corners, float)
    return np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]])


def ray_ends(P, T0, T1, tris, n=4001):
    """The ends of the visible parts of the segment T0 -> T1 seen from P (ray casting on tris),
    each located by bisection between samples to 1e-12 of the segment: a sorted list of
    (x0, x1) in the segment's parameter times its length."""
    s = np.linspace(0.0, 1.0, n)

    def seen(t):
        T = T0 + np.outer(np.atleast_1d(t), T1 - T0)
        return ~U.ray_blocked(P, T, tris, 1e-12)

    vis = seen(s)
    edges = []
    for k in np.nonzero(vis[1:] != vis[:-1])[0]:
        a, b, va = s[k], s[k + 1], vis[k]
        while b - a > 1e-13:
            m = 0.5 * (a + b)
            if seen(m)[0] == va:
                a = m
            else:
                b = m
        edges.append(0.5 * (a + b))
    cuts = [0.0] + edges + [1.0]
    L = np.linalg.norm(T1 - T0)
    return [(cuts[i] * L, cuts[i + 1] * L) for i in range(len(cuts) - 1)
            if seen(0.5 * (cuts[i] + cuts[i + 1]))[0]]


def parallelogram(rng, P):
    """A tilted parallelogram between P and the row, its centre on the sight line from P to a
    point of the row, two random spanning vectors."""
    T = np.array([rng.uniform(-0.7, 0.7), 0.0, 2.0])
    centre = P + rng.uniform(0.25, 0.8) * (T - P)
    a, b = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3
    return [centre - a - b, centre + a - b, centre + a + b, centre - a + b]


@pytest.mark.parametrize("seed", range(8))
def test_parallelogram_shadow_ends_are_exact(seed):
    """Several lines across the width, at a tolerance whose tol_x is 2e-3: the ends agree with the
    rays to 1e-9 (where Bezier clipping would stop at tol_x)."""
    rng = np.random.default_rng(seed)
    rig = line_rig()
    P = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0.0])
    corners = parallelogram(rng, P)
    cs = U.cscene_of([U.quad_net(corners)])
    tris = triangles(corners)
    seen, u, t = shadows.penumbra_span(rig.struct, 0, P, UP)
    assert seen
    hidden = 0
    for f in (0.0, 0.3, 0.5, 1.0):
        s = t[0] + f * (t[1] - t[0])
        dy, dz = u[0] * s, u[1] * s
        got = shadows.line_visible(cs, rig.struct, 0, P, UP, dy=dy, dz=dz, tol=1e-3)[0]
        T0 = rig.origin + dy * rig.across + dz * rig.normal - rig.axis
        ref = [(a - 1.0, b - 1.0) for a, b in ray_ends(P, T0, T0 + 2.0 * rig.axis, tris)]
        assert len(got) == len(ref), (seed, f, got, ref)
        assert np.allclose(got, ref, rtol=0, atol=1e-9), (seed, f, got, ref)
        hidden += ref != [(-1.0, 1.0)]
    assert hidden > 0
