"""The reference the stability suite and bench/error_vs_time.py trust (tests/reference) checked
against what does not depend on it: closed forms, the shared reference grids (computed elsewhere,
with Embree), and a plain Moller-Trumbore ray caster for its visibility."""
import json
import math
import os

import numpy as np

from _stability_util import reference, rig, scene_dict
from reference import closed_forms, cylinder, occlusion, scene, tessellate
LONG = reference(scene_dict([rig(origin=(-5000, 0, 2.0), length=10000.0)]))
CENTRE = np.array([0.0, 0.0, 2.0])


def test_long_tube_illuminance_closed_form():
    """pi L r h / D^2 (and its clipped form) to 1e-6 at points from 1 mm to 3 m from the tube."""
    for P, N in (([0, 0.5, 0], [0, 0, 1]), ([0, 1.0, 0], [0, 0.6, 0.8]),
                 ([0, 3, 0], [0, -0.8, 0.6]), ([0, 0.3, 1.99], [0, 0, 1]),
                 ([0, 0.0, 1.986], [0, 0, 1])):
        P, N = np.array(P, float), np.array(N, float) / np.linalg.norm(N)
        E, err = cylinder.illuminance(LONG, P, N)
        closed = closed_forms.long_tube_illuminance(P, N, CENTRE, [1, 0, 0], 0.013, 10000.0)
        assert abs(E / closed - 1) < 1e-6, (P, E, closed)
        assert err < 1e-6 * E


def test_specular_moments_closed_form():
    """The normalised lobe's n = 0 and n = 1 moments of a long tube (solid angle; E_R / pi), and
    the near-mirror limit k0 L for n = 1e6."""
    P, N = np.array([0.0, 0.5, 0.0]), np.array([0.0, 0.0, 1.0])
    R = (CENTRE - P) / np.linalg.norm(CENTRE - P)
    s0 = cylinder.specular(LONG, P, N, R, 0)[0]
    s1 = cylinder.specular(LONG, P, N, R, 1)[0]
    s6 = cylinder.specular(LONG, P, N, R, 1e6)[0]
    assert abs(s0 / closed_forms.long_tube_specular_n0(P, CENTRE, [1, 0, 0], 0.013, 1e4) - 1) < 1e-6
    assert abs(s1 / closed_forms.long_tube_specular_n1(P, R, CENTRE, [1, 0, 0], 0.013, 1e4) - 1) \
        < 1e-6
    assert abs(s6 / 1e4 - 1) < 1e-8


def test_lambert_polygon_formula():
    """The polygon formula itself: a unit square 1 m above, centred: E = L * form factor
    (4 * the corner rectangle's closed form), and half of it clipped by a vertical tangent plane."""
    sq = [[-0.5, -0.5, 1], [0.5, -0.5, 1], [0.5, 0.5, 1], [-0.5, 0.5, 1]]
    E = closed_forms.lambert_polygon_illuminance([0, 0, 0], [0, 0, 1], sq, 1.0)
    a = b = 0.5  # corner rectangle a x b at height 1 (Howell's catalogue, configuration B-3)
    f = (a / math.sqrt(1 + a * a) * math.atan(b / math.sqrt(1 + a * a))
         + b / math.sqrt(1 + b * b) * math.atan(a / math.sqrt(1 + b * b))) / (2 * math.pi)
    assert abs(E / (4 * f * math.pi) - 1) < 1e-12
    half = closed_forms.lambert_polygon_illuminance([0, 0, 0], [1, 0, 0], sq, 1.0)
    assert 0 < half < E


def test_office_grid_against_shared_reference(shared):
    """Eight points of the office's work-plane grid (desks shadow some) to 1e-5 of the shared
    reference (its own error estimate is 1e-6)."""
    ref = scene.load(os.path.join(shared, "scenes", "office.json"))
    pr = cylinder.PointReference(ref)
    with open(os.path.join(shared, "reference", "office_grids.json")) as f:
        g = json.load(f)["grids"][0]
    gd, E = g["grid"], np.array(g["E_cylinder_lux"])
    o, u, v = (np.array(gd[k], float) for k in ("origin", "u", "v"))
    for j, i in ((0, 0), (3, 5), (5, 9), (6, 2), (8, 15), (11, 19), (2, 12), (9, 7)):
        P = o + (i + 0.5) / gd["nu"] * u + (j + 0.5) / gd["nv"] * v
        Em, _ = pr.illuminance(P, np.array([0.0, 0.0, 1.0]))
        assert abs(Em / E[j][i] - 1) < 1e-5, (i, j, Em, E[j][i])


def test_ruling_visibility_matches_ray_casting():
    """The hidden intervals along a ruling (fan-plane clipping of the mesh) agree with plain
    Moller-Trumbore rays to every point of that ruling, for a tessellated sphere-like patch."""
    rng = np.random.default_rng(3)
    cp = tessellate.quad_patch([[-0.3, -0.2, 1.0], [0.3, -0.2, 1.1], [0.3, 0.2, 0.9],
                                [-0.3, 0.2, 1.0]])
    tri, _ = tessellate.patch_triangles(cp, 1e-4)
    tri = np.concatenate([tri, tri + [0.5, 0.1, 0.3]])
    tube = scene.rig_tubes(rig())[0]
    occ = occlusion.Occluders(tri)
    P, N = np.array([0.05, 0.02, 0.0]), np.array([0.0, 0.0, 1.0])
    view = occ.at(P, N)
    cand = view.candidates(tube)
    phi = rng.uniform(-math.pi, 0, 6)
    lo, hi = occlusion.hidden_intervals(cand, view.Po, tube, phi)
    xs = np.linspace(tube.x0, tube.x1, 301)
    for k, f in enumerate(phi):
        Q = tube.A + xs[:, None] * tube.a + tube.r * (math.cos(f) * tube.e1 + math.sin(f) * tube.e2)
        d = Q - view.Po
        dist = np.linalg.norm(d, axis=1)
        hit = occlusion.ray_hits(tri, view.Po, d / dist[:, None], dist)
        inside = np.zeros(len(xs), bool)
        for a, b in zip(lo[k], hi[k]):
            if np.isfinite(a):
                inside |= (xs > a) & (xs < b)
        # the two may differ only at interval ends (within a sample spacing)
        mismatch = np.nonzero(hit != inside)[0]
        assert len(mismatch) <= 4 and hit.any(), (k, mismatch)
