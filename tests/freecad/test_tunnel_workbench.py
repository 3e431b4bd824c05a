"""The light tunnel in the workbench, headless: a new study lights with it, a vertical part gets
stripes, Place lamps falls back to it, Freeze lights turns it into LampRig objects (undoably), and a
study saved before it existed keeps its rigs. Coverage is counted again with FreeCAD's own normals
(Face.normalAt at the visible point's face parameters)."""
import os

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD")
import Part  # noqa: E402

from cylinderlight.camera import camera_from_scene, pixel_rays  # noqa: E402
from freecad_cylinderlight import api, study as studymod  # noqa: E402
from freecad_cylinderlight.rig import is_rig, rig_dict  # noqa: E402
from _paths import DATA, ROOT  # noqa: E402
from _tunnel_util import in_tube_area  # noqa: E402

BLACK_PAINT = "Black car paint"


@pytest.fixture
def doc():
    d = FreeCAD.newDocument("tunnel_test")
    d.UndoMode = 1
    yield d
    FreeCAD.closeDocument(d.Name)


def vertical_panel(doc):
    """A tall vertical cambered B-spline panel (200 x 1000 mm), the kind of part whose
    reflections miss a ceiling rig."""
    pts = [[FreeCAD.Vector(100 * s, 40 * (1 - s * s) + 30 * s * (t - 0.5), 1000 * t)
            for t in (0, 1 / 3, 2 / 3, 1)] for s in (-1, -1 / 3, 1 / 3, 1)]
    surf = Part.BSplineSurface()
    surf.buildFromPolesMultsKnots(pts, [4, 4], [4, 4], [0, 1], [0, 1], False, False, 3, 3)
    obj = doc.addObject("Part::Feature", "Blade")
    obj.Shape = surf.toShape()
    doc.recompute()
    return obj


CAMERA = {"eye": [1500, -2200, 900], "target": [0, 0, 500], "up": [0, 0, 1], "fov_y_deg": 30,
          "width": 60, "height": 80}


def freecad_coverage(result, shape, rigs):
    """Share of the visible samples whose mirror ray (reflected at FreeCAD's normal of the face
    at the sample's face parameters) meets a rig's tube area."""
    ch = result.channels
    cam = dict(result.camera)
    origins, dirs = pixel_rays(camera_from_scene(cam), 1)
    face = shape.Faces[0]
    (u0, u1, v0, v1) = face.ParameterRange
    pid = ch["patch.id"].astype(int)
    covered = total = 0
    for iy, ix in zip(*np.nonzero(pid >= 0)):
        # one Bezier patch per face here: its uv is the face's parameters scaled to [0, 1]
        u = u0 + float(ch["uv.U"][iy, ix]) * (u1 - u0)
        v = v0 + float(ch["uv.V"][iy, ix]) * (v1 - v0)
        n = np.array(face.normalAt(u, v))
        D = dirs[iy, ix]
        P = origins[iy, ix] + float(ch["depth.Z"][iy, ix]) * D
        R = D - 2 * (D @ n) * n
        total += 1
        covered += in_tube_area(rigs, P, R)
    return covered / total


def test_new_study_lights_a_vertical_part_with_a_fitted_tunnel(doc):
    blade = vertical_panel(doc)
    st = studymod.make_study(doc)
    assert st.LampSource == "Fitted tunnel"
    st.DefaultMaterial = BLACK_PAINT
    res = api.render(st, camera=CAMERA, settings={"shadows": False, "antialias": 1})
    assert res.report["coverage"] >= 0.95
    counted = freecad_coverage(res, blade.Shape, res.report["fitted_lamps"])
    assert counted >= 0.95 and abs(counted - res.report["coverage"]) < 0.01
    on = res.channels["patch.id"] >= 0
    assert (res.channels["specular.G"][on] > 25.0).mean() > 0.1  # stripes, not black


def test_place_lamps_falls_back_to_the_tunnel_for_a_vertical_part(doc):
    from freecad_cylinderlight.placement_command import place_lamps
    vertical_panel(doc)
    st = studymod.make_study(doc)
    st.DefaultMaterial = BLACK_PAINT
    out = place_lamps(doc, st, camera=CAMERA)
    assert out["tunnel"] is not None and out["proposal"] is None
    assert out["tunnel"].coverage >= 0.95
    assert list(st.Rigs) == out["rigs"] and st.LampSource == "Lamp rigs"
    doc.undo()
    assert not [o for o in doc.Objects if is_rig(o)] and st.LampSource == "Fitted tunnel"


def test_the_macro_api_places_the_same_tunnel_and_leaves_the_study_alone(doc):
    """api.place_lamps (a macro's call) falls back to the tunnel as the command does: its rigs
    light the vertical part (coverage counted with FreeCAD's normals), and the study keeps its
    lamp source."""
    blade = vertical_panel(doc)
    st = studymod.make_study(doc)
    st.DefaultMaterial = BLACK_PAINT
    rigs, figures = api.place_lamps(st, camera=CAMERA, width=60, height=80)
    assert rigs and figures["rigs"] == len(rigs) and figures["tunnel"]["coverage"] >= 0.95
    assert st.LampSource == "Fitted tunnel" and not list(st.Rigs)
    st.Rigs, st.LampSource = rigs, "Lamp rigs"
    res = api.render(st, camera=CAMERA, settings={"shadows": False, "antialias": 1})
    assert freecad_coverage(res, blade.Shape, [rig_dict(r) for r in rigs]) >= 0.95


def test_freeze_lights_makes_the_tunnel_rigs(doc):
    blade = vertical_panel(doc)
    st = studymod.make_study(doc)
    st.DefaultMaterial = BLACK_PAINT
    fitted = api.render(st, camera=CAMERA, settings={"shadows": False, "antialias": 1})
    doc.openTransaction("Freeze lights")
    rigs = api.freeze_lights(st, camera=CAMERA)
    doc.commitTransaction()
    assert st.LampSource == "Lamp rigs" and list(st.Rigs) == rigs
    frozen = [rig_dict(r) for r in rigs]
    for got, want in zip(frozen, fitted.report["fitted_lamps"]):
        assert np.allclose(got["frame"]["origin"], want["frame"]["origin"], atol=1e-3)
        assert got["rows"] == want["rows"]
    res = api.render(st, camera=CAMERA, settings={"shadows": False, "antialias": 1})
    assert "fitted_lamps" not in res.report
    assert freecad_coverage(res, blade.Shape, frozen) >= 0.95


def test_a_study_saved_before_the_tunnel_keeps_its_rigs(tmp_path):
    d = FreeCAD.newDocument("old_study")
    st = studymod.make_study(d)
    st.removeProperty("LampSource")  # as a file from before the tunnel has it
    path = str(tmp_path / "old.FCStd")
    d.saveAs(path)
    FreeCAD.closeDocument(d.Name)
    d = FreeCAD.openDocument(path)
    try:
        assert d.getObject("Study").LampSource == "Lamp rigs"
    finally:
        FreeCAD.closeDocument(d.Name)


def test_batch_macro_defaults_give_stripes_on_every_part_and_view(tmp_path):
    """examples/batch_macro.py with its defaults (a tunnel fitted to each view) on two real
    parts in three views: each render's tunnel covers the part and its PNG shows stripes."""
    import importlib.util
    path = os.path.join(ROOT, "examples", "batch_macro.py")
    # under another name: the macro runs itself when imported as "batch_macro" (freecadcmd)
    spec = importlib.util.spec_from_file_location("cl_batch_macro", path)
    batch_macro = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(batch_macro)
    from cylinderlight.imageio import read_exr
    parts = [os.path.join(DATA, "occt", "Ball.brep"), os.path.join(DATA, "pygeo", "pygeo_wing.step")]
    rows = batch_macro.render_files(parts, str(tmp_path), 64, 48, ["iso", "front", [1, -1, 0.3]],
                                    antialias=1)
    assert len(rows) == 6
    for name, view, _, cover, _, exr in rows:
        assert cover >= 0.95, (name, view, cover)
        ch = read_exr(exr)
        on = ch["patch.id"] >= 0
        lit = on & (ch["specular.G"] > 25.0)
        assert 0.05 < lit.sum() / on.sum() < 0.95, (name, view)
