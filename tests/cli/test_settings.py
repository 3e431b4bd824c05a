"""Typed, frozen settings (cylinderlight.settings) and the loader registry (cylinderlight.loaders):
one table of limits held by the scene file, the command line, render()'s arguments and the camera
builder alike; overrides checked before any work; no call changes the scene it is given; the
engine names no workbench module, and the workbench's plugin gives it CAD objects."""
import copy
import dataclasses
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from _paths import ROOT
from cylinderlight import camera, cli, lamps, loaders, render, settings, studies, tunnel
from cylinderlight.scene import Scene, SceneError, load_scene
from cylinderlight.settings import LIMITS, Camera, PointLight, RenderSettings

SHARED = os.path.join(os.path.dirname(ROOT), "shared")

RIG = {"frame": {"origin": [-0.5, -0.3, 2.0], "axis": [1, 0, 0], "across": [0, 1, 0]},
       "rows": 3, "row_pitch": 0.3, "tubes_per_row": 1, "tube_length": 1.0, "diameter": 0.026,
       "luminance": 10000}


def scene_dict(**extra):
    d = {"format": "cylinderlight-scene/1",
         "materials": {"m": {"diffuse": 0.5, "specular": 0.2, "exponent": 20}},
         "objects": [{"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "m"}],
         "lamps": [RIG], "point_lights": [{"position": [0.2, 0.1, 1.5], "intensity": 50}],
         "camera": {"eye": [0.3, -2.5, 1.8], "target": [0, 0, 0], "width": 16, "height": 12},
         "grids": [{"origin": [-0.5, -0.5, 0.01], "u": [1, 0, 0], "v": [0, 1, 0], "nu": 3,
                    "nv": 2}],
         "render": {"antialias": 1}}
    d.update(extra)
    return d


def snapshot(scene):
    """Everything a caller could see change: the settings as plain data, the rigs' arrays."""
    def plain(x):
        return {k: np.array(v).tolist() for k, v in x.items()} if x is not None else None
    return json.dumps({
        "camera": plain(scene.camera), "render": plain(scene.render),
        "grids": [plain(g) for g in scene.grids],
        "point_lights": [plain(p) for p in scene.point_lights],
        "rigs": [[r.origin.tolist(), r.row_offsets.tolist(), r.luminance] for r in scene.rigs],
        "tunnels": len(scene.tunnels), "warnings": list(scene.warnings),
        "patches": scene.patches.n, "inputs": list(scene.inputs)})


# -- one table of limits --------------------------------------------------------------------
def _scene_with(key, value):
    section, name = key.split(".")
    d = scene_dict()
    entry = d[section][0] if isinstance(d[section], list) else d[section]
    entry[name] = value
    return d


@pytest.mark.parametrize("key", sorted(LIMITS))
def test_every_limit_is_the_scene_files(key):
    """A scene file's value at the limit loads, one step beyond it is refused naming the key."""
    kind, lo, hi, lo_open = LIMITS[key]
    inside = hi if hi != float("inf") else 1e6
    Scene.from_dict(_scene_with(key, inside))
    beyond = [hi + 1 if kind == "whole" else hi * (1 + 1e-9)] if hi != float("inf") else []
    beyond.append(lo if lo_open else (lo - 1 if kind == "whole" else lo - abs(lo) * 1e-9 - 1e-12))
    where = key.replace("grids.", "grids[0].").replace("point_lights.", "point_lights[0].")
    for value in beyond:
        with pytest.raises(SceneError, match=where.replace(".", r"\.").replace("[", r"\[")):
            Scene.from_dict(_scene_with(key, value))


def test_camera_sides_have_one_limit_everywhere(tmp_path):
    top = settings.MAX_SIDE
    assert LIMITS["camera.width"].high == top
    s = Scene.from_dict(scene_dict())
    for bad in ({"width": top + 1}, {"height": top + 1}):
        with pytest.raises(SceneError, match="camera"):
            render.render(s, **bad)
        with pytest.raises(ValueError, match="camera"):
            camera.camera_from_view([0, 0, 1], [0, 0, -1], [0, 1, 0], fov_y_deg=30,
                                    **dict({"width": 8, "height": 8}, **bad))
    assert camera.camera_from_view([0, 0, 1], [0, 0, -1], [0, 1, 0], fov_y_deg=30, width=top,
                                   height=1).width == top
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scene_dict()))
    p = subprocess.run([sys.executable, "-m", "cylinderlight.cli", "render", str(path), "-o",
                        str(tmp_path / "x.exr"), "--width", str(top + 1)],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "--width" in p.stderr and "camera.width" in p.stderr, p.stderr


def test_rig_frame_tolerance_is_the_c_librarys():
    """Rig() and the scene's lamp entries hold a frame to one tolerance, rig.c's FRAME_EPS."""
    with open(os.path.join(ROOT, "core", "clib", "rig.c")) as f:
        eps = re.search(r"#define FRAME_EPS ([0-9.e+-]+)", f.read()).group(1)
    assert float(eps) == settings.RIG_FRAME_TOLERANCE
    t = settings.RIG_FRAME_TOLERANCE
    for off, ok in ((0.5 * t, True), (2 * t, False)):
        axis = [1.0 + off, 0.0, 0.0]
        if ok:
            lamps.Rig([0, 0, 1], axis, [0, 1, 0], [0.0], [0.0], [1.0], 0.01, 1.0)
        else:
            with pytest.raises(lamps.RigError, match="unit"):
                lamps.Rig([0, 0, 1], axis, [0, 1, 0], [0.0], [0.0], [1.0], 0.01, 1.0)
        entry = copy.deepcopy(RIG)
        entry["frame"]["across"] = [off, 1.0, 0.0]  # cosine about off
        if ok:
            r = lamps.rig_from_dict(entry)
            assert abs(r.axis @ r.across) < 1e-15  # made exactly perpendicular
        else:
            with pytest.raises(lamps.RigError, match="perpendicular"):
                lamps.rig_from_dict(entry)


# -- overrides through the same checks, before any work ----------------------------------------
@pytest.fixture
def no_visibility(monkeypatch):
    from cylinderlight import visibility

    def refuse(*a, **k):
        raise AssertionError("the visibility pass ran before the overrides were checked")
    monkeypatch.setattr(visibility, "trace", refuse)


@pytest.mark.parametrize("override,key", [
    ({"tolerance": 2}, r"render\.tolerance"), ({"tolerance": float("nan")}, r"render\.tolerance"),
    ({"antialias": 0}, r"render\.antialias"), ({"antialias": 2.5}, r"render\.antialias"),
    ({"coherence_cell": 0}, r"render\.coherence_cell"), ({"shadows": "no"}, r"render\.shadows"),
    ({"width": 0}, r"camera\.width"), ({"height": True}, r"camera\.height"),
    ({"camera": {"eye": [0, 0, 1], "target": [0, 0, 0]}}, r"camera\.up"),
    ({"camera": {"eye": [0, 0, 1], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y_deg": 180}},
     r"camera\.fov_y_deg"),
])
def test_render_overrides_fail_as_scene_errors_before_visibility(override, key, no_visibility):
    s = Scene.from_dict(scene_dict())
    before = snapshot(s)
    with pytest.raises(SceneError, match=key):
        render.render(s, **override)
    assert snapshot(s) == before


def test_shading_overrides_are_checked_too():
    s = Scene.from_dict(scene_dict())
    P, N = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(SceneError, match=r"render\.tolerance"):
        render.shade_points(None, s, P, N, settings={"tolerance": 2})
    with pytest.raises(SceneError, match="unknown key 'tol'"):
        render.shade_points(None, s, P, N, settings={"tol": 1e-4})
    E = render.shade_points(None, s, P, N, settings={"tolerance": 1e-6, "shadows": False})[0]
    assert E[0] > 0


def test_replace_checks_and_names_the_option():
    r = RenderSettings()
    assert r.replace(tolerance=1e-4).tolerance == 1e-4 and r.tolerance == 1e-3
    with pytest.raises(SceneError, match=r"--tolerance: render\.tolerance"):
        r.replace({"tolerance": "--tolerance"}, tolerance=2)
    with pytest.raises(SceneError, match="unknown key 'tol'"):
        r.replace(tol=1e-4)
    cam = Camera.from_dict({"eye": [1, 2, 3], "target": [0, 0, 0]}, unit_m=1e-3)
    assert np.array_equal(cam.eye, [1e-3, 2e-3, 3e-3]) and "ortho_height" not in cam
    with pytest.raises(SceneError, match=r"camera\.width"):
        cam.replace(width=settings.MAX_SIDE + 1)


# -- frozen, and nothing changes a scene passed in ---------------------------------------------
def test_settings_are_frozen():
    s = Scene.from_dict(scene_dict())
    for obj, field in ((s.camera, "width"), (s.render, "tolerance"), (s.grids[0], "nu"),
                       (s.point_lights[0], "intensity"), (s.rigs[0], "luminance")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(obj, field, 1)
    for a in (s.camera.eye, s.camera["target"], s.grids[0].origin, s.point_lights[0].position,
              s.rigs[0].origin, s.rigs[0].row_offsets):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 7.0
    with pytest.raises(TypeError):
        s.render["tolerance"] = 0.1
    assert isinstance(s.point_lights[0], PointLight)
    assert dict(s.render) == dict(RenderSettings(antialias=1))


def test_nothing_changes_the_scene_given(tmp_path):
    s = Scene.from_dict(scene_dict(lamps=[RIG, {"fit": "tunnel", "stripes": 3}]))
    before = snapshot(s)
    res = render.render(s, width=12, height=10, antialias=2, tolerance=1e-2, shadows=False,
                        coherence_cell=4, camera={"eye": [0.5, -2.0, 2.0], "target": [0, 0, 0],
                                                  "width": 8, "height": 6})
    assert res.channels["R"].shape == (10, 12)
    assert snapshot(s) == before
    tunnel.resolve(s)
    studies.grid_illuminance(s)
    assert snapshot(s) == before
    from cylinderlight import placement
    plain = Scene.from_dict(scene_dict())
    before_plain = snapshot(plain)
    placement.place(plain, width=16, height=12)
    assert snapshot(plain) == before_plain


def test_batch_jobs_leave_the_part_scene_alone(tmp_path):
    from cylinderlight import batch
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scene_dict()))
    part = batch._part_scene(dict(kind="scene", path=str(path), units="m", material="Grey clay"))
    before = snapshot(part)
    job = dict(kind="scene", path=str(path), units="m", material="Grey clay", threads=1,
               tolerance=1e-2, lighting="scene", view="iso", width=20, height=10)
    scene = batch._job_scene(job)
    assert (scene.camera.width, scene.camera.height, scene.render.tolerance) == (20, 10, 1e-2)
    assert snapshot(part) == before


def test_point_lights_as_values_and_as_entries_agree_with_the_inverse_square_law():
    s = Scene.from_dict(scene_dict(units="mm", point_lights=[
        {"position": [200, 100, 1500], "intensity": 50}]))
    P = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.0]])
    N = np.tile([0.0, 0.0, 1.0], (2, 1))
    d = np.array([0.2, 0.1, 1.5]) - P
    want = 50 * d[:, 2] / np.linalg.norm(d, axis=1) ** 3
    np.testing.assert_allclose(lamps.point_light_illuminance(P, N, s.point_lights), want,
                               rtol=1e-12)
    np.testing.assert_allclose(lamps.point_light_illuminance(
        P * 1000, N, [{"position": [200, 100, 1500], "intensity": 50}], scale_to_m=1e-3), want,
        rtol=1e-12)


# -- the loader registry -----------------------------------------------------------------------
def test_the_engine_names_no_workbench_module():
    hits = []
    for folder, dirs, files in os.walk(os.path.join(ROOT, "core")):
        dirs[:] = [d for d in dirs if d != "__pycache__"]  # compiled, maybe from older sources
        for name in files:
            with open(os.path.join(folder, name), "rb") as f:
                if b"freecad_cylinderlight" in f.read():
                    hits.append(os.path.join(folder, name))
    assert hits == []


def _cad_scene(tmp_path):
    d = scene_dict(objects=[{"cad": os.path.join(SHARED, "data", "occt", "wing.brep"),
                             "material": "m", "transform": {"scale": 0.01}}],
                   lamps=[RIG], point_lights=[], grids=[])
    path = tmp_path / "cad.json"
    path.write_text(json.dumps(d))
    return path


def test_cad_objects_without_a_plugin_or_without_freecad_are_clear_errors(tmp_path,
                                                                         monkeypatch):
    path = _cad_scene(tmp_path)
    monkeypatch.setattr(loaders, "_OBJECTS", {k: v for k, v in loaders._OBJECTS.items()
                                              if k != "cad"})
    monkeypatch.setattr(loaders, "_FOUND", [True])  # discovery has run and found nothing
    with pytest.raises(SceneError, match=r"objects\[0\]\.cad: nothing installed here reads 'cad'"):
        load_scene(str(path))
    monkeypatch.setattr(loaders, "_FOUND", [])  # the plugin is installed, FreeCAD is not
    monkeypatch.setitem(sys.modules, "freecad_cylinderlight.convert", None)
    with pytest.raises(SceneError, match=r"objects\[0\]\.cad: reading wing\.brep needs FreeCAD"):
        load_scene(str(path))


def test_plugin_commands_join_the_command_line(monkeypatch, capsys):
    seen = []
    monkeypatch.setattr(loaders, "_COMMANDS", dict(loaders._COMMANDS))
    loaders.register_command("probe", "a test's command",
                             lambda p: p.add_argument("--n", type=int, required=True),
                             lambda args: seen.append(args.n))
    assert cli.main(["probe", "--n", "3"]) == 0 and seen == [3]


def test_the_command_line_reads_cad_objects_through_the_plugin(tmp_path):
    """The installed engine finds the workbench's plugin by its entry point and renders a scene
    with a cad object, FreeCAD reading it (a subprocess: nothing of this test's imports helps)."""
    pytest.importorskip("FreeCAD")
    path = _cad_scene(tmp_path)
    report = tmp_path / "r.json"
    p = subprocess.run([os.path.join(os.path.dirname(sys.executable), "cylinderlight"), "render",
                        str(path), "-o", str(tmp_path / "c.exr"), "--report", str(report),
                        "--no-shadows"], capture_output=True, text=True, cwd=str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert json.loads(report.read_text())["counts"]["patches"] > 0
    p = subprocess.run([os.path.join(os.path.dirname(sys.executable), "cylinderlight"), "convert",
                        os.path.join(SHARED, "data", "occt", "wing.brep"), "-o",
                        str(tmp_path / "wing.json")], capture_output=True, text=True)
    assert p.returncode == 0 and json.loads((tmp_path / "wing.json").read_text())["patches"]
