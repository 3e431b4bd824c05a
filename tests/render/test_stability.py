"""The stability suite (issue 9): stiff and extreme cases, each with its stated expectation.

The lamp is one 3 m tube (diameter 26 mm, 10000 cd/m^2) 2 m above the origin, emitting downward,
unless a case says otherwise. "Reference" means tests/reference (brute-force quadrature over the
true cylinder surface, no code shared with the renderer) or a closed form from it. TOL is the
tolerance the renderer is run at; "within the tolerance" allows 2 * TOL relative.
"""
import math

import numpy as np
import pytest

from _occluder_util import P as OCC_P, edge_case
from _stability_util import (channels_finite, elevate, finite, make_scene, mirror_view,
                             patch_object, quad_cp, ref_E, ref_specular, reference, rig,
                             scene_dict, shade)
from reference import closed_forms
from cylinderlight.render import render
from cylinderlight.scene import SceneError

TOL = 1e-4
UP = np.array([0.0, 0.0, 1.0])
CENTRE = np.array([0.0, 0.0, 2.0])


def within(value, expected, rel=2 * TOL, floor=0.0):
    return abs(value - expected) <= rel * max(abs(expected), floor)


# -- Phong exponents from 1 to 1e6 ----------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 10, 100, 1e3, 1e4, 1e5, 1e6])
def test_phong_exponent_range(n):
    """Expectation: the specular radiance at a point whose mirror ray hits the tube's axis is
    finite, positive, and within the tolerance of the reference for every n; at n = 1e6 the lobe
    lies inside the tube, so it is k0 * L to 1e-6."""
    d = scene_dict([rig()], materials={"m": {"specular": 1.0, "exponent": n}})
    s = make_scene(d)
    P = np.array([0.0, 0.3, 0.0])
    V, R = mirror_view(P, UP, CENTRE)
    _, _, spe, _ = shade(s, P, UP, V, mat=0, tol=TOL)
    expected = ref_specular(reference(d), P, UP, R, n)
    assert finite(spe) and spe[0, 0] > 0
    assert within(spe[0, 0], expected), (n, spe[0, 0], expected)
    if n >= 1e6:
        assert abs(spe[0, 0] / 10000.0 - 1) < 1e-6


@pytest.mark.parametrize("target", [[-1.49, 0.0, 2.0], [0.0, 0.0128, 2.0], [-1.49, -0.0128, 2.0],
                                    [-1.52, 0.0, 2.0], [0.0, 0.0135, 2.0]])
def test_phong_highlight_at_tube_edge(target):
    """Expectation: a near-mirror (n = 2e4) whose mirror ray meets the tube 1 cm from its end, near
    its silhouette, at both, or just misses it (beyond the end, beside the silhouette): the
    specular radiance is within the tolerance of the reference (relative to k0 L)."""
    d = scene_dict([rig()], materials={"m": {"specular": 1.0, "exponent": 2e4}})
    s = make_scene(d)
    P = np.array([0.3, 0.4, 0.0])
    V, R = mirror_view(P, UP, np.array(target))
    _, _, spe, _ = shade(s, P, UP, V, mat=0, tol=TOL)
    expected = ref_specular(reference(d), P, UP, R, 2e4)
    assert finite(spe) and abs(spe[0, 0] - expected) <= 2 * TOL * 1e4, (spe[0, 0], expected)


def test_phong_n1_is_illuminance_over_pi():
    """Expectation: with n = 1 the normalised lobe integrates to E_R / pi, the illuminance on a
    receiver facing the mirror direction R (Arvo's first moment; the tube is above both tangent
    planes), so the renderer's specular equals its own illuminance toward R within the tolerance."""
    d = scene_dict([rig()], materials={"m": {"specular": 1.0, "exponent": 1}})
    s = make_scene(d)
    P = np.array([0.0, 0.3, 0.0])
    V, R = mirror_view(P, UP, CENTRE)
    _, _, spe, _ = shade(s, P, UP, V, mat=0, tol=TOL)
    E_R, _, _, _ = shade(s, P, R, tol=TOL)
    assert within(spe[0, 0], E_R[0] / math.pi), (spe[0, 0], E_R[0] / math.pi)


# -- grazing views and grazing light --------------------------------------------------------------
@pytest.mark.parametrize("nv", [1e-3, 1e-6, 1e-9, 0.0])
def test_grazing_view(nv):
    """Expectation: a view direction at grazing incidence (N.V from 1e-3 down to 0) gives finite,
    non-negative diffuse and specular radiance, and the diffuse part does not depend on V."""
    d = scene_dict([rig()], materials={"m": {"diffuse": 0.5, "specular": 0.5,
                                             "exponent": 1000}})
    s = make_scene(d)
    P = np.array([0.0, 0.3, 0.0])
    V = np.array([0.0, -math.sqrt(1 - nv * nv), nv])
    E, dif, spe, _ = shade(s, P, UP, V, mat=0, tol=TOL)
    assert finite(E, dif, spe) and np.all(spe >= 0) and np.all(dif >= 0)
    assert within(dif[0, 0], 0.5 / math.pi * E[0], 1e-12)


@pytest.mark.parametrize("h", [2e-2, 1e-2, 1e-4, 1e-6, 0.0, -1e-6, -1e-2])
def test_grazing_light(h):
    """Expectation: 1 m beside the tube, with the tangent plane (horizontal) passing h metres under
    the tube's axis - from just under the tube, through it, to near its top - the light arrives at
    grazing incidence; the illuminance is finite, non-negative and within the tolerance of the
    reference (relative to the light on a receiver facing the tube)."""
    d = scene_dict([rig()])
    s = make_scene(d)
    P = np.array([0.0, 1.0, 2.0 - h])
    E, _, _, _ = shade(s, P, UP, tol=TOL)
    expected = ref_E(reference(d), P, UP)[0]
    facing = ref_E(reference(d), P, np.array([0.0, -1.0, 0.0]))[0]
    assert finite(E) and E[0] >= 0
    assert abs(E[0] - expected) <= 2 * TOL * facing, (h, E[0], expected)


# -- points on the C-plane, under a tube, at a tube's end -----------------------------------------
def test_point_on_c_plane():
    """Expectation: a point on the C-plane itself (between two tubes, facing them) gets no NaN, no
    infinity, no negative light; a point 1 um in front of the plane matches the reference."""
    d = scene_dict([rig(rows=2, pitch=0.2, origin=(-1.5, 0.1, 2.0))])
    s = make_scene(d)
    for dz, check in ((0.0, False), (1e-6, True)):
        P = np.array([0.0, 0.0, 2.0 - dz])
        N = np.array([0.0, 1.0, 0.0])
        E, _, _, _ = shade(s, P, N, tol=TOL)
        assert finite(E) and E[0] >= 0
        if check:
            assert within(E[0], ref_E(reference(d), P, N)[0]), E


@pytest.mark.parametrize("gap", [1e-2, 1e-3, 1e-5])
def test_point_under_tube(gap):
    """Expectation: a point `gap` metres under the tube's surface, facing it, is lit like the
    reference (the long-tube closed form pi L r h / D^2 for this long tube, checked against the
    reference too), finite however close."""
    d = scene_dict([rig(origin=(-500, 0, 2.0), length=1000.0)])
    s = make_scene(d)
    r = 0.013
    P = np.array([0.0, 0.0, 2.0 - r - gap])
    E, _, _, _ = shade(s, P, UP, tol=TOL)
    closed = closed_forms.long_tube_illuminance(P, UP, CENTRE, [1, 0, 0], r, 10000.0)
    assert finite(E)
    assert within(E[0], closed, 2 * TOL + 1e-6), (gap, E[0], closed)


@pytest.mark.parametrize("where", ["on_axis_beyond_end", "at_end_plane", "beside_end"])
def test_point_at_tube_end(where):
    """Expectation: points at a tube's end (on its axis line beyond the end, facing along the
    axis; in the end's plane; just beside the end cap) give finite light within the tolerance of
    the reference (relative to the light of a point 0.3 m under the tube's middle)."""
    d = scene_dict([rig()])
    s = make_scene(d)
    P, N = {"on_axis_beyond_end": ([-1.6, 0.0, 2.0], [1.0, 0.0, 0.0]),
            "at_end_plane": ([-1.5, 0.0, 1.7], [0.0, 0.0, 1.0]),
            "beside_end": ([-1.5001, 0.0, 1.98], [0.6, 0.0, 0.8])}[where]
    P, N = np.array(P), np.array(N)
    E, _, _, _ = shade(s, P, N, tol=TOL)
    expected = ref_E(reference(d), P, N)[0]
    scale = ref_E(reference(d), [0.0, 0.0, 1.7], UP)[0]
    assert finite(E) and E[0] >= 0
    assert abs(E[0] - expected) <= 2 * TOL * scale, (where, E[0], expected)


# -- tubes partly below the tangent plane ---------------------------------------------------------
@pytest.mark.parametrize("tilt_deg", [0.0, 30.0, 60.0, 89.0])
def test_tube_partly_below_tangent_plane_across(tilt_deg):
    """Expectation: the tangent plane contains the axis of a long tube (P 0.5 m from the axis,
    tilted by tilt_deg from straight below it, N perpendicular to the axis and to P's direction):
    half the tube is above the plane, and the closed form pi L / 2 (1 - sin(a_lo)) holds within
    the tolerance."""
    d = scene_dict([rig(origin=(-500, 0, 2.0), length=1000.0)])
    s = make_scene(d)
    t = math.radians(tilt_deg)
    P = CENTRE + 0.5 * np.array([0.0, -math.sin(t), -math.cos(t)])
    N = np.array([0.0, math.cos(t), -math.sin(t)])
    E, _, _, _ = shade(s, P, N, tol=TOL)
    closed = closed_forms.long_tube_illuminance(P, N, CENTRE, [1, 0, 0], 0.013, 10000.0)
    assert finite(E)
    assert within(E[0], closed, 2 * TOL + 1e-6), (tilt_deg, E[0], closed)


@pytest.mark.parametrize("N", [[0.5, 0.0, 0.866], [-0.9, 0.1, 0.42], [0.99, 0.0, 0.141]])
def test_tube_partly_below_tangent_plane_along(N):
    """Expectation: a tangent plane that cuts the tube across its length (N leaning along the
    axis) gives the reference's value within the tolerance."""
    d = scene_dict([rig()])
    s = make_scene(d)
    N = np.array(N) / np.linalg.norm(N)
    P = np.array([0.2, 0.1, 1.0])
    E, _, _, _ = shade(s, P, N, tol=TOL)
    expected = ref_E(reference(d), P, N)[0]
    assert finite(E) and within(E[0], expected), (E[0], expected)


# -- rational weights -----------------------------------------------------------------------------
FLOOR = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
CAM = {"eye": [0.0, -2.5, 1.2], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 50,
       "width": 24, "height": 16}


def _floor_render(cp):
    d = scene_dict([rig()], [patch_object([cp])], camera=CAM,
                   render={"antialias": 1, "tolerance": 1e-3})
    return render(make_scene(d))


@pytest.mark.parametrize("w", [1e-8, 1e-3, 1e3, 1e8])
def test_uniform_rational_weights(w):
    """Expectation: multiplying every weight of a patch by w leaves the surface unchanged, so the
    image equals the weight-1 image (within the tolerance) for w from 1e-8 to 1e8."""
    base = _floor_render(quad_cp(FLOOR))
    scaled = _floor_render(quad_cp(FLOOR, w))
    assert channels_finite(scaled)
    a, b = base.channels["R"], scaled.channels["R"]
    assert np.array_equal(base.channels["patch.id"] >= 0, scaled.channels["patch.id"] >= 0)
    assert np.allclose(a, b, rtol=2e-3, atol=0), np.abs(a - b).max()


def test_widely_varying_rational_weights():
    """Expectation: a biquadratic patch with weights from 1e-6 to 1e6 renders with finite
    channels (or is refused with a message that names the problem)."""
    cp = elevate(elevate(quad_cp(FLOOR), 0, 1), 1, 1)
    w = np.array([[1e-6, 1.0, 1e6], [1.0, 1e3, 1.0], [1e6, 1.0, 1e-6]])
    cp = cp * w[..., None]  # same Euclidean control points, weights w: a different surface
    try:
        res = _floor_render(cp)
    except (SceneError, ValueError, RuntimeError) as e:
        assert "weight" in str(e).lower() or "patch" in str(e).lower(), e
        return
    assert channels_finite(res)


# -- degenerate patches and collapsed edges -------------------------------------------------------
def test_collapsed_edge_patch():
    """Expectation: a bilinear patch with one collapsed edge (a triangle) renders with finite
    channels, unit normals where it is hit, and the illuminance on it equals that of the flat
    floor (same plane) within the tolerance."""
    tri = [[-1, -1, 0], [1, -1, 0], [0, 1, 0], [0, 1, 0]]
    res = _floor_render(quad_cp(tri))
    full = _floor_render(quad_cp(FLOOR))
    assert channels_finite(res)
    hit = res.channels["patch.id"] >= 0
    assert hit.any()
    n = np.stack([res.channels["normal." + c][hit] for c in "XYZ"])
    assert np.allclose(np.linalg.norm(n, axis=0), 1, atol=1e-5)
    both = hit & (full.channels["patch.id"] >= 0)
    e1, e2 = res.channels["illuminance.Y"][both], full.channels["illuminance.Y"][both]
    assert np.allclose(e1, e2, rtol=2e-3)


def test_fully_degenerate_patch():
    """Expectation: a patch with all control points equal (no area) is dropped or ignored: the
    render beside a real floor is finite and the floor's light is unchanged."""
    point = quad_cp([[0, 0, 0.5]] * 4)
    d = scene_dict([rig()], [patch_object([quad_cp(FLOOR), point])], camera=CAM,
                   render={"antialias": 1, "tolerance": 1e-3})
    try:
        res = render(make_scene(d))
    except SceneError as e:
        assert "patch" in str(e).lower(), e
        return
    assert channels_finite(res)
    ref = _floor_render(quad_cp(FLOOR))
    assert np.allclose(res.channels["illuminance.Y"], ref.channels["illuminance.Y"], rtol=2e-3,
                       equal_nan=True)


# -- high degree ----------------------------------------------------------------------------------
@pytest.mark.parametrize("degree", [9, 12, 20])
def test_high_degree_patch(degree):
    """Expectation: the floor degree-elevated (exactly) to degree 9, 12, 20 is the same surface:
    the image equals the bilinear floor's within the tolerance."""
    cp = elevate(elevate(quad_cp(FLOOR), 0, degree - 1), 1, degree - 1)
    res = _floor_render(cp)
    ref = _floor_render(quad_cp(FLOOR))
    assert channels_finite(res)
    assert np.array_equal(res.channels["patch.id"] >= 0, ref.channels["patch.id"] >= 0)
    assert np.allclose(res.channels["R"], ref.channels["R"], rtol=2e-3)


def test_degree_beyond_limit_is_refused():
    """Expectation: degree 40 (above the library's 32) is refused with a message naming the degree
    (or the limit), never a crash."""
    cp = elevate(quad_cp(FLOOR), 0, 39)
    with pytest.raises((SceneError, ValueError, RuntimeError)) as e:
        _floor_render(cp)
    assert "degree" in str(e.value).lower() or "limit" in str(e.value).lower()


# -- scale ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("scale", [1e-3, 1e4])
def test_model_scale(scale):
    """Expectation: illuminance from a source of given luminance depends only on solid angles, so
    scaling the whole scene (geometry, lamps, camera) by 1e-3 or 1e4 leaves the image unchanged
    within the tolerance (a box on the floor casts the same shadows)."""

    def build(s):
        box = {"box": {"min": [-0.2 * s, -0.2 * s, 0], "max": [0.2 * s, 0.2 * s, 0.3 * s]},
               "material": "m"}
        floor = {"quad": [[x * s for x in p] for p in FLOOR], "material": "m"}
        cam = dict(CAM, eye=[x * s for x in CAM["eye"]])
        r = rig(origin=(-1.5 * s, 0.3 * s, 2.0 * s), rows=3, pitch=0.3 * s, length=3.0 * s,
                d=0.026 * s)
        return make_scene(scene_dict([r], [floor, box], camera=cam,
                                     render={"antialias": 1, "tolerance": 1e-3}))

    a, b = render(build(1.0)), render(build(scale))
    assert channels_finite(b)
    assert np.array_equal(a.channels["patch.id"], b.channels["patch.id"])
    lit = a.channels["R"] > 0
    assert np.allclose(a.channels["R"][lit], b.channels["R"][lit], rtol=2e-3)


# -- a million to one -----------------------------------------------------------------------------
def test_million_to_one_dynamic_range():
    """Expectation: on a 2 km floor under one long tube the light falls by more than 1e6 from
    under the tube to the far end; both the brightest and the dimmest points are within the
    tolerance of the reference, and a render of the floor has finite, non-negative pixels with
    a max/min ratio above 1e6."""
    d = scene_dict([rig(origin=(-1.5, 0.0, 1.0), length=3.0)],
                   [{"quad": [[-1.5, -1000, 0], [1.5, -1000, 0], [1.5, 1000, 0],
                              [-1.5, 1000, 0]], "material": "m"}],
                   camera={"eye": [0, -1, 0.5], "target": [0, 1000, 0.5], "up": [0, 0, 1],
                           "fov_y_deg": 70, "width": 4, "height": 256},
                   render={"antialias": 1, "tolerance": TOL})
    s = make_scene(d)
    P = np.array([[0.0, 0.0, 0.0], [0.0, 999.0, 0.0]])
    E, _, _, _ = shade(s, P, UP, tol=TOL)
    Er = ref_E(reference(d), P, UP)
    assert Er[0] / Er[1] > 1e6
    assert finite(E) and np.all(np.abs(E - Er) <= 2 * TOL * Er), (E, Er)
    res = render(s)
    assert channels_finite(res)
    lux = res.channels["illuminance.Y"][res.channels["patch.id"] >= 0]
    assert np.all(lux >= 0) and lux.max() / lux.min() > 1e6


# -- a near-mirror stripe partly hidden (issue 28) ------------------------------------------------
@pytest.mark.parametrize("n", [1e3, 1e6])
@pytest.mark.parametrize("s", [-0.5, 0.5])
def test_mirror_stripe_partly_hidden(n, s):
    """Expectation: a round bar halfway up whose silhouette crosses the lobe's footprint on the
    tube half a footprint from the mirror point, which lies 0.6 m along the tube from P's foot (the
    edge seen obliquely across the tube): the specular radiance is within the tolerance of the
    reference (tests/reference over the true cylinder, the bar's silhouettes as an exact quad;
    tests/_occluder_util.py), whether most of the lobe is seen or little of it."""
    scene, V, expected, _, free = edge_case("bar", n, 0.6, s)
    _, _, spe, _ = shade(scene, OCC_P, UP, V, mat=0, tol=TOL)
    assert finite(spe) and 0.1 * free < expected < 0.9 * free
    assert within(spe[0, 0], expected), (spe[0, 0], expected)


@pytest.mark.parametrize("kind", ["plate", "bar"])
@pytest.mark.parametrize("s", [-1.5, 0.0, 1.5])
def test_mirror_stripe_partly_hidden_tube_close(kind, s):
    """Expectation: the case above with the tube 1 m above the floor (n = 1e6: a 1 mm footprint,
    the issue's held-out scene), the occluder's edge across the footprint at three places: the
    specular radiance is within the tolerance of the reference (the lobe integrals, the ends and
    the mean across the width each err by a part of it: 1.45 TOL measured at worst)."""
    scene, V, expected, _, free = edge_case(kind, 1e6, 0.6, s, tube_z=1.0)
    _, _, spe, _ = shade(scene, OCC_P, UP, V, mat=0, tol=TOL)
    assert finite(spe) and 0.05 * free < expected < 0.95 * free
    assert within(spe[0, 0], expected), (spe[0, 0], expected)
