"""The C library's patch algebra (core/clib/bezier.c) against closed forms: a sphere octant as a
rational biquadratic patch, whose normal is radial everywhere, its collapsed pole row included."""
import numpy as np
import pytest

from cylinderlight import _clib

S = np.sqrt(0.5)


def sphere_octant(r=2.0, centre=(0.5, -1.0, 3.0)):
    """Meridian quarter circle (pole to equator, along u) swept by a quarter turn (along v):
    homogeneous control points (3, 3, 4); row u = 0 collapses to the north pole."""
    merid = [((0, 1), 1.0), ((1, 1), S), ((1, 0), 1.0)]        # (rho, z) and weight
    turn = [((1, 0), 1.0), ((1, 1), S), ((0, 1), 1.0)]         # (x, y) and weight
    cp = np.zeros((3, 3, 4))
    for i, ((rho, z), wi) in enumerate(merid):
        for j, ((x, y), wj) in enumerate(turn):
            w = wi * wj
            p = np.array([rho * x * r, rho * y * r, z * r]) + centre
            cp[i, j] = [*(p * w), w]
    return cp, np.array(centre), r


def c_normal(cp, u, v):
    return _clib.bez_normal(cp, u, v)


def c_point(cp, u, v):
    return _clib.bez_eval(cp, u, v)


@pytest.mark.parametrize("v", [0.0, 0.3, 0.77, 1.0])
def test_pole_normal_is_the_limit(v):
    cp, c, r = sphere_octant()
    n = c_normal(cp, 0.0, v)
    assert np.all(np.isfinite(n))
    # the outward normal at the north pole is +z (or -z with the patch's orientation): never sideways
    assert abs(abs(n[2]) - 1.0) < 1e-5, n


def test_points_on_sphere_and_normals_radial():
    cp, c, r = sphere_octant()
    rng = np.random.default_rng(3)
    for u, v in rng.uniform(0, 1, (200, 2)):
        p = c_point(cp, u, v)
        assert abs(np.linalg.norm(p - c) - r) < 1e-12 * r
        n = c_normal(cp, u, v)
        radial = (p - c) / r
        assert abs(abs(n @ radial) - 1.0) < 1e-9
