"""Pruning (issue 9): each skip the renderer makes leaves the image unchanged against a render
where the skip cannot apply (or against the brute-force reference), and the report counts it
(report["left_out"], report["shading_stats"])."""
import numpy as np

from _stability_util import (make_scene, mirror_view, ref_specular, reference, rig, scene_dict,
                             shade)
from cylinderlight.render import render

FLOOR = {"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "m"}
CAM = {"eye": [0.0, -2.5, 1.2], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 40,
       "width": 24, "height": 16}
SETTINGS = {"antialias": 1, "tolerance": 1e-3}
IMAGE = ("R", "G", "B", "diffuse.R", "specular.R", "illuminance.Y")


def same_image(a, b, rtol=1e-12):
    for k in IMAGE:
        x, y = a.channels[k], b.channels[k]
        if not np.allclose(x, y, rtol=rtol, atol=0, equal_nan=True):
            return False
    return True


def test_no_specular_material_skips_specular():
    """No material reflects specularly: the report says specular was left out and no point got
    specular work; the image equals that of the same scene where an unused material has a
    specular term (so the specular pass runs, with k0 = 0 on every visible point)."""
    lamps = [rig(rows=3, pitch=0.3, origin=(-1.5, 0.3, 2.0))]
    plain = render(make_scene(scene_dict(lamps, [FLOOR], camera=CAM, render=SETTINGS)))
    mats = {"m": {"diffuse": 0.5}, "shiny": {"diffuse": 0.5, "specular": 0.3, "exponent": 50}}
    full = render(make_scene(scene_dict(lamps, [FLOOR], mats, CAM, SETTINGS)))
    assert "specular" in plain.report["left_out"]
    assert plain.report["shading_stats"]["specular_points"] == 0
    assert "specular" not in full.report["left_out"]
    assert np.all(plain.channels["specular.R"] == 0)
    assert same_image(plain, full)


def test_no_occluder_in_pyramid_skips_shadow_work():
    """A box beside the floor, outside every pyramid from the visible points to the rig: the render
    with shadows equals the render without, and the report counts every (point, row) pair as
    unshadowed, none shadowed. Every sample is shaded: coherence keeps the rows apart with shadows
    and together without them, which changes the float32 rounding of their sum, no more."""
    box = {"box": {"min": [3.0, 3.0, 0.0], "max": [3.2, 3.2, 0.2]}, "material": "m"}
    lamps = [rig(rows=3, pitch=0.3, origin=(-1.5, 0.3, 2.0))]
    cam = dict(CAM, fov_y_deg=25)
    s = make_scene(scene_dict(lamps, [FLOOR, box], camera=cam, render=SETTINGS))
    on, off = (render(s, shadows=shadows, coherence_cell=1) for shadows in (True, False))
    st = on.report["shading_stats"]
    assert st["rows_shadowed"] == 0 and st["rows_unshadowed"] > 0
    assert on.report["left_out"]["rows_wholly_visible_shadow_test_passed"] == st["rows_unshadowed"]
    assert same_image(on, off, rtol=1e-6)


def test_rig_behind_tangent_plane_is_skipped():
    """A second rig below the floor, emitting downward (the floor's points are on its far side):
    the image equals that without the rig, and its rows are counted as skipped for every point."""
    above = rig(rows=3, pitch=0.3, origin=(-1.5, 0.3, 2.0))
    below = rig(rows=2, pitch=0.3, origin=(-1.5, 0.3, -1.0))
    # every sample shaded (coherence would leave the rig's rows out where they are smooth)
    one = render(make_scene(scene_dict([above], [FLOOR], camera=CAM, render=SETTINGS)),
                 coherence_cell=1)
    two = render(make_scene(scene_dict([above, below], [FLOOR], camera=CAM, render=SETTINGS)),
                 coherence_cell=1)
    hit = two.report["counts"]["samples_hit"]
    behind = two.report["shading_stats"]["rows_behind"] - one.report["shading_stats"]["rows_behind"]
    assert behind == 2 * hit
    assert two.report["left_out"]["rows_behind_tangent_plane_or_rig"] >= behind
    assert same_image(one, two)


def test_tubes_outside_specular_cone_are_skipped():
    """A near-mirror (n = 1e4) under 12 rows: the rows outside the cone of eq. (10) are skipped
    (counted in the report), and the specular radiance equals the brute-force reference, which
    integrates over every tube, within the tolerance."""
    d = scene_dict([rig(rows=12, pitch=0.15, origin=(-1.5, 0.825, 2.0))],
                   materials={"m": {"specular": 1.0, "exponent": 1e4}})
    s = make_scene(d)
    P = np.array([0.0, 0.1, 0.0])
    N = np.array([0.0, 0.0, 1.0])
    target = np.array([0.0, 0.825 - 5 * 0.15 + 0.004, 2.0])
    V, R = mirror_view(P, N, target)
    _, _, spe, st = shade(s, P, N, V, mat=0, tol=1e-4)
    assert st["specular_rows_skipped"] >= 8
    expected = ref_specular(reference(d), P, N, R, 1e4)
    assert abs(spe[0, 0] - expected) <= 2e-4 * expected, (spe[0, 0], expected)


def test_empty_pixels_are_left_out():
    """Pixels that see no surface are counted (left_out.empty_samples = samples - samples_hit),
    get zero radiance, patch -1 and infinite depth; the floor's pixels equal those of the same
    view with a far backdrop filling the empty pixels (a wall 50 m away that shadows nothing)."""
    lamps = [rig(rows=3, pitch=0.3, origin=(-1.5, 0.3, 2.0))]
    cam = dict(CAM, fov_y_deg=80)
    res = render(make_scene(scene_dict(lamps, [FLOOR], camera=cam, render=SETTINGS)))
    wall = {"quad": [[-500, 50, -500], [500, 50, -500], [500, 50, 500], [-500, 50, 500]],
            "material": "m"}
    filled = render(make_scene(scene_dict(lamps, [FLOOR, wall], camera=cam, render=SETTINGS)))
    rep = res.report
    empty = res.channels["patch.id"] < 0
    assert empty.any() and filled.report["left_out"]["empty_samples"] < rep["left_out"][
        "empty_samples"]
    counts = rep["counts"]
    assert rep["left_out"]["empty_samples"] == counts["samples"] - counts["samples_hit"]
    assert rep["visibility_stats"]["samples"] == counts["samples"]
    assert rep["left_out"]["empty_samples"] == int(empty.sum())
    assert np.all(res.channels["R"][empty] == 0)
    assert np.all(np.isinf(res.channels["depth.Z"][empty]))
    floor = (res.channels["patch.id"] == 0) & (filled.channels["patch.id"] == 0)
    assert floor.any()
    for k in IMAGE:
        assert np.allclose(res.channels[k][floor], filled.channels[k][floor], rtol=1e-12, atol=0)
