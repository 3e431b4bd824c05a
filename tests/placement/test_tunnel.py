"""The light tunnel fitted to the view (core/cylinderlight/tunnel.py), checked independently.

The coverage the report claims is counted again here: every visible target sample's eye ray
(camera.pixel_rays, the sample's depth) is reflected at the normal of the Bezier patch evaluated
from its control points with the Bernstein basis written out below (not the C library's normal),
and intersected with the fitted rigs' tube areas by this file's own ray-rectangle test.
"""
import json
import math
import os

import numpy as np
import pytest

from _tunnel_util import in_tube_area
from cylinderlight import cli
from cylinderlight.camera import camera_from_scene, fit_camera, pixel_rays, view_direction
from cylinderlight.render import render
from cylinderlight.scene import Scene, SceneError, load_scene

from _paths import ROOT
TEAPOT = os.path.join(ROOT, "examples", "teapot", "teapot_freeglut.bpt")
PAINT = {"diffuse": 0.02, "specular": 0.05, "exponent": 20000}


def bernstein(n, t):
    return np.array([math.comb(n, i) * t ** i * (1 - t) ** (n - i) for i in range(n + 1)])


def bernstein_dt(n, t):
    if n == 0:
        return np.zeros(1)
    b = bernstein(n - 1, t)
    return n * (np.r_[0.0, b] - np.r_[b, 0.0])


def patch_normal(cp, u, v):
    """Unit normal of the rational Bezier patch cp (du+1, dv+1, 4) at (u, v), or None where the
    partial derivatives are (nearly) parallel (a pole)."""
    du, dv = cp.shape[0] - 1, cp.shape[1] - 1
    H = np.einsum("i,ijk,j->k", bernstein(du, u), cp, bernstein(dv, v))
    Hu = np.einsum("i,ijk,j->k", bernstein_dt(du, u), cp, bernstein(dv, v))
    Hv = np.einsum("i,ijk,j->k", bernstein(du, u), cp, bernstein_dt(dv, v))
    S = H[:3] / H[3]
    Su, Sv = (Hu[:3] - S * Hu[3]) / H[3], (Hv[:3] - S * Hv[3]) / H[3]
    n = np.cross(Su, Sv)
    size = np.linalg.norm(Su) * np.linalg.norm(Sv)
    if not np.linalg.norm(n) > 1e-6 * size:
        return None
    return n / np.linalg.norm(n)


def independent_coverage(scene, result, rigs, targets=None):
    """The share of the visible target samples (aa 1) whose mirror ray meets a rig's tube area,
    counted with the patches' own normals; and the number of samples counted."""
    ch = result.channels
    cam = scene.camera if result.report["settings"]["width"] == scene.camera["width"] else dict(
        scene.camera, width=result.report["settings"]["width"],
        height=result.report["settings"]["height"])
    origins, dirs = pixel_rays(camera_from_scene(cam), 1)
    pid = ch["patch.id"].astype(int)
    hit = pid >= 0
    if targets is not None:
        hit &= np.isin(scene.patches.object_index[np.maximum(pid, 0)], targets)
    n_cov = n_all = 0
    for iy, ix in zip(*np.nonzero(hit)):
        p = pid[iy, ix]
        cp = scene.patches.control_points(p)
        nrm = patch_normal(cp, float(ch["uv.U"][iy, ix]), float(ch["uv.V"][iy, ix]))
        if nrm is None:
            continue
        D = dirs[iy, ix]
        P = origins[iy, ix] + float(ch["depth.Z"][iy, ix]) * D
        R = D - 2 * (D @ nrm) * nrm
        n_all += 1
        n_cov += in_tube_area(rigs, P, R)
    return n_cov / n_all, n_all


def part_scene(objects, view, width=96, height=72, lamps=None, materials=None, fov=32.0):
    """A scene of the given objects seen from a named view or direction, lit by a tunnel."""
    s = Scene.from_dict({"format": "cylinderlight-scene/1",
                         "materials": materials or {"paint": PAINT}, "objects": objects})
    lo, hi = s.patches.bounds()
    direction, up = view_direction(view)
    cam = fit_camera(lo, hi, width, height, direction, fov, up)
    return Scene.from_dict({"format": "cylinderlight-scene/1", "camera": cam,
                            "materials": materials or {"paint": PAINT}, "objects": objects,
                            "lamps": lamps or [{"fit": "tunnel"}],
                            "render": {"antialias": 1, "shadows": False}})


def teapot(**kw):
    return part_scene([{"bpt": TEAPOT, "material": "paint"}], **kw)


def blade_bpt(path):
    """A vertical twisted blade: a bicubic patch 0.2 wide (x) and 1 tall (z), cambered in y."""
    lines = ["1", "3 3"]
    for i in range(4):
        s = -1 + 2 * i / 3
        for j in range(4):
            t = j / 3
            lines.append(f"{0.1 * s} {0.04 * (1 - s * s) + 0.03 * s * (t - 0.5)} {t}")
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.parametrize("view", ["iso", "front", "top", (0.3, -0.5, -1.0)])
def test_coverage_claimed_matches_an_independent_count(view):
    """The report's coverage is what the patches' own normals and the rigs' rectangles give,
    and it reaches the default 95 %, from above, the side, and below (the last view)."""
    scene = teapot(view=view)
    res = render(scene)
    claimed = res.report["coverage"]
    counted, n = independent_coverage(scene, res, res.report["fitted_lamps"])
    assert n > 500
    assert abs(claimed - counted) < 0.005, (claimed, counted, n)
    assert counted >= 0.95, res.report["tunnel"]
    assert res.report["tunnel"][0]["samples"] >= 0.99 * n


def test_vertical_blade_gets_stripes_over_its_whole_height(tmp_path):
    """A tall vertical part (whose normals are horizontal: a ceiling rig's reflections miss it)
    is covered, and the render shows stripes in every third of its height."""
    scene = part_scene([{"bpt": blade_bpt(tmp_path / "blade.bpt"), "material": "paint"}],
                       view="iso", width=120, height=160)
    res = render(scene)
    counted, n = independent_coverage(scene, res, res.report["fitted_lamps"])
    assert counted >= 0.95 and abs(counted - res.report["coverage"]) < 0.005
    on = res.channels["patch.id"] >= 0
    spec = res.channels["specular.G"]
    lit = on & (spec > 0.05 * PAINT["specular"] * 10000.0)
    share = lit.sum() / on.sum()
    assert 0.1 < share < 0.9, share
    rows = np.nonzero(on.any(axis=1))[0]
    for third in np.array_split(np.arange(rows[0], rows[-1] + 1), 3):
        assert lit[third].any() and (on[third] & ~lit[third]).any(), "stripes, not a wash"


def test_refitted_when_the_view_changes():
    """Each view gets its own tunnel (the fit runs on the render's own visibility pass), and each
    reaches the coverage in its own view, counted independently."""
    a, b = teapot(view="iso"), teapot(view=(-1.0, 0.4, 0.2))
    ra, rb = render(a), render(b)
    assert ra.report["fitted_lamps"] != rb.report["fitted_lamps"]
    for scene, res in ((a, ra), (b, rb)):
        counted, _ = independent_coverage(scene, res, res.report["fitted_lamps"])
        assert counted >= 0.95


def test_targets_default_to_specular_objects_and_the_floor_does_not_count():
    floor = {"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "floor"}
    mats = {"paint": PAINT, "floor": {"diffuse": 0.4}}
    scene = part_scene([{"bpt": TEAPOT, "material": "paint", "transform": {"scale": 0.1}},
                        floor], view="iso", materials=mats, fov=12.0)
    res = render(scene)
    t = res.report["tunnel"][0]
    assert t["targets"] == "every object with a specular material"
    counted, n = independent_coverage(scene, res, res.report["fitted_lamps"], targets=[0])
    assert abs(counted - res.report["coverage"]) < 0.005 and counted >= 0.95
    assert t["samples"] == pytest.approx(n, rel=0.01)


def test_given_direction_and_stripes_are_obeyed():
    scene = teapot(view="iso", lamps=[{"fit": "tunnel", "direction_deg": 30, "stripes": 20}])
    res = render(scene)
    cam = scene.camera
    f = np.asarray(cam["target"]) - np.asarray(cam["eye"])
    f /= np.linalg.norm(f)
    right = np.cross(f, cam["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    want = math.cos(math.radians(30)) * right + math.sin(math.radians(30)) * up
    rigs = res.report["fitted_lamps"]
    along = [r for r in rigs if abs(abs(np.dot(r["frame"]["axis"], want)) - 1) < 1e-9]
    caps = [r for r in rigs if abs(np.dot(r["frame"]["axis"], want)) < 1e-9]
    assert len(caps) == res.report["tunnel"][0].get("end_caps", 0) and len(along) + len(
        caps) == len(rigs)
    assert sum(r["rows"] for r in along) >= 20
    assert res.report["tunnel"][0]["direction_reason"] == "given (direction_deg)"


def test_report_says_what_is_not_covered_and_why():
    """A coverage of 1 cannot be met where mirror rays run along the tubes: the report names the
    cause and counts it, and the counts add up to what is missing."""
    scene = teapot(view="iso", lamps=[{"fit": "tunnel", "coverage": 1.0}])
    t = render(scene).report["tunnel"][0]
    missing = round((1 - t["coverage"]) * t["samples"])
    assert sum(c["samples"] for c in t["uncovered"].values()) == missing
    for c in t["uncovered"].values():
        assert c["why"]


@pytest.mark.parametrize("entry, key", [
    ({"fit": "arch"}, "lamps[0].fit"),
    ({"fit": "tunnel", "stripes": 0}, "lamps[0].stripes"),
    ({"fit": "tunnel", "stripes": 2.5}, "lamps[0].stripes"),
    ({"fit": "tunnel", "coverage": 1.5}, "lamps[0].coverage"),
    ({"fit": "tunnel", "direction_deg": "up"}, "lamps[0].direction_deg"),
    ({"fit": "tunnel", "targets": [3]}, "lamps[0].targets"),
    ({"fit": "tunnel", "targets": "all"}, "lamps[0].targets"),
    ({"fit": "tunnel", "diameter": -1}, "lamps[0].diameter"),
    ({"fit": "tunnel", "rows": 3}, "lamps[0].rows"),
])
def test_bad_tunnel_entries_name_the_key(entry, key):
    with pytest.raises(SceneError, match=key.replace("[", r"\[").replace("]", r"\]")):
        teapot(view="iso", lamps=[entry])


def test_place_fit_tunnel_writes_ordinary_rigs(tmp_path):
    """`place --fit tunnel` writes the scene with the fitted rigs as plain lamp rigs (no fit
    entry left), which cover the view when counted independently at the render's size."""
    scene_path = tmp_path / "teapot.json"
    scene = teapot(view="iso")
    d = {"format": "cylinderlight-scene/1", "camera": scene.source["camera"],
         "materials": {"paint": PAINT}, "objects": [{"bpt": TEAPOT, "material": "paint"}],
         "lamps": [{"fit": "tunnel", "stripes": 10}],
         "render": {"antialias": 1, "shadows": False}}
    scene_path.write_text(json.dumps(d))
    out = tmp_path / "placed.json"
    assert cli.main(["place", str(scene_path), "--fit", "tunnel", "-o", str(out)]) == 0
    placed = json.loads(out.read_text())
    assert placed["lamps"] and not any("fit" in r for r in placed["lamps"])
    s = load_scene(str(out))
    res = render(s)
    counted, _ = independent_coverage(s, res, placed["lamps"])
    assert counted >= 0.95
    assert "coverage" not in res.report  # nothing left to fit


def test_scene_given_is_not_changed_by_the_fit():
    scene = teapot(view="iso")
    render(scene)
    assert scene.rigs == [] and len(scene.tunnels) == 1


def test_grid_lux_under_a_tunnel_is_the_lux_of_its_rigs():
    """A lux grid of a scene with a tunnel is lit by the rigs fitted to its camera: the same
    lux as the scene with those rigs written out (place --fit tunnel's output)."""
    from cylinderlight import tunnel
    from cylinderlight.studies import grid_illuminance
    scene = teapot(view="iso")
    d = dict(scene.source, grids=[{"name": "desk", "origin": [-0.6, -0.6, -0.3],
                                   "u": [1.2, 0, 0], "v": [0, 1.2, 0], "nu": 3, "nv": 3}])
    with_tunnel = Scene.from_dict(d)
    _, fits = tunnel.resolve(with_tunnel)
    plain = Scene.from_dict(dict(d, lamps=[r for f in fits for r in f.rigs]))
    a = grid_illuminance(with_tunnel)["grids"][0]["lux"]
    b = grid_illuminance(plain)["grids"][0]["lux"]
    assert np.max(a) > 0 and np.allclose(a, b, rtol=1e-9)


def test_orthographic_view_and_a_tiny_part_are_covered():
    """Parallel eye rays (an orthographic camera, FreeCAD's default view) and a part a million
    times smaller than a metre: the fit is scale-free."""
    scene = teapot(view="iso")
    cam = dict(scene.source["camera"], ortho_height=4.0)
    tiny = {"bpt": TEAPOT, "material": "paint", "transform": {"scale": 1e-6}}
    for objects, camera in (([{"bpt": TEAPOT, "material": "paint"}], cam),
                            ([tiny], dict(cam, eye=[c * 1e-6 for c in cam["eye"]],
                                          target=[c * 1e-6 for c in cam["target"]],
                                          ortho_height=4e-6))):
        s = Scene.from_dict(dict(scene.source, objects=objects, camera=camera))
        res = render(s)
        counted, n = independent_coverage(s, res, res.report["fitted_lamps"])
        assert n > 300 and counted >= 0.95 and abs(counted - res.report["coverage"]) < 0.005


def test_a_tunnel_with_no_visible_target_is_refused_naming_the_key():
    scene = teapot(view="iso")
    away = dict(scene.source["camera"], target=[50, 50, 50])
    s = Scene.from_dict(dict(scene.source, camera=away))
    with pytest.raises(SceneError, match=r"lamps\[0\].*no target sample is visible"):
        render(s)
