"""The workbench without its GUI (FreeCAD imported into the venv's Python): LampRig and Study
objects on a document with a real model, saved and reopened, exported as a scene, rendered through
the macro API, and the exported scene rendered by the command line giving the same image.

References are independent of the code under test: FreeCAD's own rotations, its distance and
normal evaluation on the model (distToShape, Surface.normal), and the scene format's definitions."""
import json
import math
import os

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD")
import Part  # noqa: E402

from freecad_cylinderlight import api, camera, materials, rig, scenebuild, study, views  # noqa
from freecad_cylinderlight.api import Result  # noqa: E402

from _paths import SHARED  # noqa: E402
BALL = os.path.join(SHARED, "data", "occt", "Ball.brep")


def _vec(v):
    return np.array([v.x, v.y, v.z])


def test_rig_frame_follows_placement():
    doc = FreeCAD.newDocument("RigFrame")
    try:
        rot = FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), 30).multiply(
            FreeCAD.Rotation(FreeCAD.Vector(1, 0, 0), 180))
        r = rig.make_rig(doc, placement=FreeCAD.Placement(FreeCAD.Vector(1, 2, 3), rot),
                         Rows=3, RowPitch=100, TubesPerRow=2, TubeLength=600, TubeGap=50,
                         Diameter=26, Luminance=8000)
        d = rig.rig_dict(r)
        c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
        np.testing.assert_allclose(d["frame"]["axis"], [c, s, 0], atol=1e-12)
        # Rx(180) sends +y to -y, then Rz(30): across = -(−s, c, 0); emitting side axis x across
        # must point down for a ceiling rig.
        np.testing.assert_allclose(d["frame"]["across"], [s, -c, 0], atol=1e-12)
        assert np.cross(d["frame"]["axis"], d["frame"]["across"])[2] == pytest.approx(-1)
        assert d["frame"]["origin"] == [1, 2, 3]
        assert (d["rows"], d["row_pitch"], d["luminance"]) == (3, 100, 8000)
        assert rig.tube_spans(d) == [(0, 600), (650, 1250)]
        assert rig.row_offsets(d) == [0, 100, 200]
        r.RowOffsets = [0, 60, 1200]
        r.Photometry = "Flux per tube"
        r.FluxPerTube = 2500
        d = rig.rig_dict(r)
        assert d["row_offsets"] == [0, 60, 1200] and "rows" not in d
        assert d["flux_lm"] == 2500 and "luminance" not in d
    finally:
        FreeCAD.closeDocument(doc.Name)


def test_camera_from_pose_matches_freecad_rotation():
    q = FreeCAD.Rotation(FreeCAD.Vector(1, 2, 3), 40)
    cam = camera.camera_from_pose((10, 20, 30), q.Q, "Perspective", math.radians(45), 100.0,
                                  400, 300)
    fwd = _vec(q.multVec(FreeCAD.Vector(0, 0, -1)))
    up = _vec(q.multVec(FreeCAD.Vector(0, 1, 0)))
    np.testing.assert_allclose(np.subtract(cam["target"], cam["eye"]), 100 * fwd, atol=1e-9)
    np.testing.assert_allclose(cam["up"], up, atol=1e-12)
    assert cam["fov_y_deg"] == pytest.approx(45)
    # A tall image: Coin fits the height angle to the width, so the vertical field grows.
    tall = camera.camera_from_pose((0, 0, 0), q.Q, "Perspective", math.radians(45), 1.0, 300, 600)
    assert math.tan(math.radians(tall["fov_y_deg"]) / 2) == pytest.approx(
        2 * math.tan(math.radians(45) / 2))
    ortho = camera.camera_from_pose((0, 0, 0), q.Q, "Orthographic", 80.0, 50.0, 640, 480)
    assert ortho["ortho_height"] == 80.0
    assert 2 * 50 * math.tan(math.radians(ortho["fov_y_deg"]) / 2) == pytest.approx(80)


@pytest.mark.parametrize("view_w, view_h, width, height", [
    (1000, 500, 640, 480), (1000, 500, 640, 200), (400, 800, 640, 480), (400, 800, 200, 600),
    (700, 700, 640, 480)])
def test_the_render_is_letterboxed_into_the_view(view_w, view_h, width, height):
    """A render of the study's size shows the largest centred rectangle of its aspect inside
    the 3D view: Coin shows ortho height h0 across the viewport's shorter side, so the view
    spans (h0 w / s, h0 h / s), s the shorter side; the render's extent fits inside that and
    touches it on one side."""
    q = FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), 10)
    h0 = 80.0
    cam = camera.camera_from_pose((0, 0, 0), q.Q, "Orthographic", h0, 50.0, width, height,
                                  view_w / view_h)
    short = min(view_w, view_h)
    span_w, span_h = h0 * view_w / short, h0 * view_h / short
    rw, rh = cam["ortho_height"] * width / height, cam["ortho_height"]
    assert rw <= span_w * (1 + 1e-12) and rh <= span_h * (1 + 1e-12)
    assert max(rw / span_w, rh / span_h) == pytest.approx(1.0)
    persp = camera.camera_from_pose((0, 0, 0), q.Q, "Perspective", math.radians(40), 50.0,
                                    width, height, view_w / view_h)
    assert math.tan(math.radians(persp["fov_y_deg"]) / 2) == pytest.approx(
        math.tan(math.radians(20)) * rh / h0)


def test_material_specs():
    assert materials.parse_spec("Black car paint")[1] == {
        "diffuse": [0.02] * 3, "specular": 0.05, "exponent": 20000.0}
    assert materials.parse_spec("Matte floor")[1] == {"diffuse": [0.4] * 3}
    assert materials.format_spec({"diffuse": 0.5, "specular": 0.02, "exponent": 20}) == "Grey clay"
    custom = materials.format_spec({"diffuse": [0.8, 0.1, 0.1], "specular": 0.3, "exponent": 50})
    assert materials.parse_spec(custom) == ("Custom", {"diffuse": [0.8, 0.1, 0.1],
                                                       "specular": 0.3, "exponent": 50.0})
    with pytest.raises(ValueError, match="exponent"):
        materials.normalised({"diffuse": 0.1, "specular": 0.5})
    with pytest.raises(ValueError, match="neither a preset"):
        materials.parse_spec("Velvet")


def _make_document(path):
    """Ball.brep (17 faces: rational B-splines, sphere, torus, cylinder, plane) on a floor box,
    a fitted rig and a study with one material per object; saved at `path`."""
    doc = FreeCAD.newDocument("Ball")
    ball = doc.addObject("Part::Feature", "Ball")
    ball.Shape = Part.read(BALL)
    bb = ball.Shape.BoundBox
    floor = doc.addObject("Part::Box", "Floor")
    floor.Length, floor.Width, floor.Height = 4 * bb.XLength, 4 * bb.YLength, 1.0
    floor.Placement.Base = FreeCAD.Vector(bb.Center.x - 2 * bb.XLength,
                                          bb.Center.y - 2 * bb.YLength, bb.ZMin - 1.0)
    doc.recompute()
    placement, values = rig.fitted_rig_values(bb)
    lamp = rig.make_rig(doc, placement=placement, **values)
    st = study.make_study(doc)
    st.Width, st.Height, st.Antialias = 48, 36, 1
    st.CameraSource = "Stored"
    st.Camera = json.dumps(camera.fit_camera((bb.XMin, bb.YMin, bb.ZMin),
                                             (bb.XMax, bb.YMax, bb.ZMax), 48, 36))
    st.Materials = {"Floor": "Matte floor"}
    st.DefaultMaterial = "Grey clay"
    st.Rigs = [lamp]
    st.LampSource = "Lamp rigs"
    st.Shadows = True
    doc.recompute()
    doc.saveAs(path)
    return doc


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    d = tmp_path_factory.mktemp("wb")
    path = str(d / "ball.FCStd")
    doc = _make_document(path)
    expected = {"rig": rig.rig_dict(doc.getObject("LampRig")),
                "camera": doc.getObject("Study").Camera}
    FreeCAD.closeDocument(doc.Name)
    doc = FreeCAD.openDocument(path)
    yield doc, expected, d
    FreeCAD.closeDocument(doc.Name)


def test_reopened_document_keeps_objects(saved):
    doc, expected, _ = saved
    lamp, st = doc.getObject("LampRig"), doc.getObject("Study")
    assert isinstance(lamp.Proxy, rig.LampRig) and isinstance(st.Proxy, study.Study)
    assert rig.is_rig(lamp) and study.is_study(st)
    assert rig.rig_dict(lamp) == expected["rig"]
    assert (st.Width, st.Height, st.Antialias, st.CameraSource) == (48, 36, 1, "Stored")
    assert st.Camera == expected["camera"]
    assert st.Materials == {"Floor": "Matte floor"} and st.DefaultMaterial == "Grey clay"
    assert [o.Name for o in st.Rigs] == ["LampRig"]
    assert [o.Name for o, _ in scenebuild.targets(doc, st)] == ["Ball", "Floor"]


def test_export_scene_is_valid_and_complete(saved):
    from cylinderlight.scene import load_scene
    doc, expected, d = saved
    path = str(d / "export" / "ball.json")
    scenebuild.export_scene(path, doc, doc.getObject("Study"))
    with open(path) as f:
        data = json.load(f)
    assert data["units"] == "mm" and data["lamps"] == [expected["rig"]]
    assert [o["cad"] for o in data["objects"]] == ["Ball.brep", "Floor.brep"]
    assert data["materials"]["matte_floor"] == {"diffuse": [0.4] * 3}
    for o in data["objects"]:
        brep = Part.Shape()
        brep.read(str(d / "export" / o["cad"]))
        assert len(brep.Faces) == len(doc.getObject(o["cad"][:-5]).Shape.Faces)
    scene = load_scene(path)
    assert scene.patches.n > 17 and len(scene.rigs) == 1


@pytest.fixture(scope="module")
def rendered(saved):
    doc, _, _ = saved
    return api.render(doc.getObject("Study"))


def _ray(cam, x, y):
    """The scene format's pinhole ray through pixel centre (x + 0.5, y + 0.5), top-left origin."""
    eye, target = np.array(cam["eye"]), np.array(cam["target"])
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, cam["up"])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(cam["fov_y_deg"]) / 2)
    w, h = cam["width"], cam["height"]
    d = f + ((x + 0.5) / w * 2 - 1) * t * w / h * r + (1 - (y + 0.5) / h * 2) * t * u
    return eye, d / np.linalg.norm(d)


def test_render_channels_agree_with_freecad_geometry(saved, rendered):
    doc, _, _ = saved
    res = rendered
    ch = res.channels
    assert res.shape == (36, 48)
    pid = ch["patch.id"]
    hit = pid >= 0
    assert 0.2 < hit.mean() <= 1.0
    assert np.all((ch["uv.U"][hit] >= 0) & (ch["uv.U"][hit] <= 1))
    n = np.stack([ch["normal." + c] for c in "XYZ"], axis=-1)
    np.testing.assert_allclose(np.linalg.norm(n[hit], axis=1), 1, atol=1e-4)
    assert np.all(ch["illuminance.Y"][hit] >= 0) and np.nanmax(ch["illuminance.Y"]) > 0
    shapes = {o.Name: scenebuild.global_shape(o) for o in (doc.Ball, doc.Floor)}
    size = doc.Ball.Shape.BoundBox.DiagonalLength
    ys, xs = np.nonzero(hit)
    rng = np.random.default_rng(1)
    faces_checked = 0
    for k in rng.choice(len(xs), 12, replace=False):
        x, y = xs[k], ys[k]
        eye, d = _ray(res.camera, x, y)
        p = eye + float(ch["depth.Z"][y, x]) * d
        obj = res.object_at(int(pid[y, x]))
        dist, pts, info = shapes[obj["name"]].distToShape(Part.Vertex(*p))
        assert dist < 1e-3 * size, (x, y, obj["name"], dist)
        # The shading normal is the surface's, turned toward the eye (two-sided surfaces).
        # info[0]: (support type, index, parameters) on the shape, then on the vertex
        if info[0][0] == "Face":
            # the read-out's CAD face is the face FreeCAD finds nearest to the visible point
            assert res.face_at(int(pid[y, x])) == (obj, f"Face{info[0][1] + 1}"), (x, y)
            faces_checked += 1
            face = shapes[obj["name"]].Faces[info[0][1]]
            u, v = face.Surface.parameter(FreeCAD.Vector(*pts[0][1]))
            ref = _vec(face.Surface.normal(u, v))
            assert abs(float(np.dot(ref, n[y, x]))) > 0.999, (x, y, obj["name"])
    assert faces_checked >= 6  # most points lie inside a face, not on an edge


def test_materials_reach_the_right_objects(rendered):
    """diffuse radiance = rho / pi * E (SCENE_FORMAT.md): rho 0.5 on the clay ball, 0.4 on the
    matte floor, per the study's materials."""
    ch = rendered.channels
    pid = ch["patch.id"]
    E = ch["illuminance.Y"]
    for name, rho in (("Ball", 0.5), ("Floor", 0.4)):
        o = next(o for o in rendered.objects if o["name"] == name)
        m = (pid >= o["first"]) & (pid < o["first"] + o["count"]) & (E > 1e-6 * np.nanmax(E))
        # pixels inside one object (all four neighbours on it), so the box filter mixes nothing
        inner = m.copy()
        inner[1:-1, 1:-1] &= m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
        inner[[0, -1], :] = inner[:, [0, -1]] = False
        assert inner.sum() > 20, name
        np.testing.assert_allclose(ch["diffuse.R"][inner] / E[inner], rho / math.pi, rtol=1e-4)


def test_saved_result_round_trips(rendered, tmp_path):
    path = str(tmp_path / "r.exr")
    rendered.save(path)
    assert os.path.exists(str(tmp_path / "r.png")) and os.path.exists(str(tmp_path / "r.json"))
    back = Result.load(path)
    for k, v in rendered.channels.items():
        np.testing.assert_array_equal(back.channels[k], v)
    assert back.camera == rendered.camera and back.objects == rendered.objects
    # the PNG is the picture the image view draws at the exposure kept in the EXR
    from cylinderlight.imageio import read_png
    assert back.exposure_ev == np.float32(rendered.exposure_ev)
    np.testing.assert_array_equal(read_png(str(tmp_path / "r.png")), back.image())


def test_command_line_renders_the_exported_scene_identically(saved, rendered):
    from cylinderlight import cli
    from cylinderlight.imageio import read_exr
    doc, _, d = saved
    path = str(d / "cli" / "ball.json")
    scenebuild.export_scene(path, doc, doc.getObject("Study"))
    out = str(d / "cli" / "ball.exr")
    assert cli.main(["render", path, "-o", out]) in (0, None)
    ch = read_exr(out)
    for k in ("R", "G", "B", "illuminance.Y", "patch.id", "depth.Z"):
        a, b = rendered.channels[k], ch[k]
        fin = np.isfinite(a)
        assert np.array_equal(fin, np.isfinite(b)), k
        np.testing.assert_allclose(b[fin], a[fin], rtol=1e-5, atol=1e-6 * np.abs(a[fin]).max(),
                                   err_msg=k)


def test_compare_numbers_measure_a_change(rendered):
    """A brightened copy: every lit pixel changed by the known factor."""
    before = rendered.channels
    after = {k: (v * 1.1 if k in "RGB" else v) for k, v in before.items()}
    from cylinderlight.compare import difference
    rel, stats = difference(before, after)
    lum = views.scalar(before, "Radiance")
    hit = before["patch.id"] >= 0
    np.testing.assert_allclose(rel[hit], 0.1 * lum[hit] / stats["radiance_white"], atol=1e-6)
    assert stats["pixels_compared"] == int(hit.sum()) and stats["patch_changed_pixels"] == 0


def test_point_light_comparison_keeps_rig_intensity(saved):
    """Fig. 9b: each rig becomes one point source at its centre whose intensity equals the rig's
    side-on luminous intensity, sum over tubes of L * d * length."""
    doc, _, _ = saved
    d = rig.rig_dict(doc.LampRig)
    (pl,) = scenebuild.point_lights([d])
    assert pl["intensity"] == pytest.approx(
        d["luminance"] * d["rows"] * d["diameter"] * d["tube_length"] * 1e-6)
    f = d["frame"]
    centre = (np.array(f["origin"]) + 0.5 * d["tube_length"] * np.array(f["axis"])
              + 0.5 * (d["rows"] - 1) * d["row_pitch"] * np.array(f["across"]))
    np.testing.assert_allclose(pl["position"], centre, atol=1e-9)


def test_rig_from_scene_dict_round_trips(scenes):
    """A scene-format rig (one of the shared scenes') becomes a LampRig whose rig_dict is the
    same rig, in mm."""
    with open(os.path.join(scenes, "shell1_lamps.json")) as f:
        src = json.load(f)["lamps"][0]
    mm = dict(src, frame=dict(src["frame"], origin=[1000 * c for c in src["frame"]["origin"]]),
              row_pitch=1000 * src["row_pitch"], tube_length=1000 * src["tube_length"],
              tube_gap=1000 * src["tube_gap"], diameter=1000 * src["diameter"])
    doc = FreeCAD.newDocument("RigRoundTrip")
    try:
        placement, values = rig.rig_values(mm)
        d = rig.rig_dict(rig.make_rig(doc, placement=placement, **values))
        for key in ("origin", "axis", "across"):
            np.testing.assert_allclose(d["frame"][key], mm["frame"][key], atol=1e-9)
        for key in ("rows", "row_pitch", "tubes_per_row", "tube_length", "diameter", "luminance"):
            assert d[key] == pytest.approx(mm[key]), key
    finally:
        FreeCAD.closeDocument(doc.Name)


def test_face_selection_reaches_the_scene(saved, tmp_path):
    """A study limited to two faces renders exactly those: the export names them and the scene's
    patches are the conversion of those faces alone."""
    from cylinderlight.scene import load_scene
    from freecad_cylinderlight.convert import convert_shape
    doc, _, _ = saved
    st = doc.getObject("Study")
    old = st.Objects
    try:
        st.Objects = [(doc.Ball, ["Face1", "Face3"])]
        assert [(o.Name, f) for o, f in scenebuild.targets(doc, st)] == [("Ball", [0, 2])]
        path = str(tmp_path / "faces.json")
        data = scenebuild.export_scene(path, doc, st)
        assert data["objects"] == [{"cad": "Ball.brep", "material": "grey_clay", "name": "Ball",
                                    "faces": [0, 2]}]
        ps, _ = convert_shape(scenebuild.global_shape(doc.Ball), faces=[0, 2])
        assert load_scene(path).patches.n == ps.n
        st.Objects = [(doc.Floor, "")]  # a whole object, as the task panel links one
        assert [(o.Name, f) for o, f in scenebuild.targets(doc, st)] == [("Floor", None)]
    finally:
        st.Objects = old


def test_results_keep_the_previous_one(saved, tmp_path):
    doc, _, _ = saved
    st = doc.getObject("Study")
    cur, prev = study.result_paths(doc, st), study.result_paths(doc, st, "previous")
    assert os.path.dirname(cur["exr"]) == os.path.join(os.path.dirname(doc.FileName),
                                                       "ball_cylinderlight")
    os.makedirs(os.path.dirname(cur["exr"]), exist_ok=True)
    for k in cur:
        with open(cur[k], "w") as f:
            f.write("first " + k)
    study.rotate_results(doc, st)
    assert not os.path.exists(cur["exr"])
    with open(prev["exr"]) as f:
        assert f.read() == "first exr"


def test_overlays_on_a_known_patch_layout():
    """Two patches side by side, u running left to right across each: the boundary is the
    column where the id changes, the iso-parameter lines where u crosses k/n, and contour lines
    where a ramp crosses its levels."""
    h, w = 4, 16
    pid = np.zeros((h, w), np.float32)
    pid[:, 8:] = 1
    u = np.tile(((np.arange(w) % 8) + 0.5) / 8, (h, 1)).astype(np.float32)
    ch = {"patch.id": pid, "uv.U": u, "uv.V": np.full((h, w), 0.5, np.float32)}
    assert np.array_equal(np.nonzero(views.patch_boundaries(ch)[0])[0], [8])
    # the lines' density follows the pixel size: u steps 1/8 per pixel, so lines k/n lie 8/n
    # pixels apart; n is the largest power of two (at most 8) keeping them `spacing` apart
    iso = views.iso_parameter_lines(ch, spacing=2)
    assert np.array_equal(np.nonzero(iso[0])[0], [2, 4, 6, 10, 12, 14])  # n = 4
    iso = views.iso_parameter_lines(ch, spacing=3)
    assert np.array_equal(np.nonzero(iso[0])[0], [4, 12])  # n = 2
    assert not views.iso_parameter_lines(ch, spacing=12).any()  # a patch 8 pixels wide: none
    ramp = np.tile(np.arange(w, dtype=np.float64), (h, 1))
    assert np.array_equal(np.nonzero(views.contours(ramp, ch, [3.5, 11.5])[0])[0], [4, 12])
    assert views.nice_ticks(0, 523) == [0, 100, 200, 300, 400, 500]
    assert views.colour_scale(0.0).tolist() == [48, 18, 59]


def test_cancel_stops_a_render(saved):
    """The GUI's Cancel button sets the event passed to Job.run: the render stops with Cancelled
    instead of producing a result."""
    import threading
    from cylinderlight._clib import Cancelled
    doc, _, _ = saved
    job = api.prepare(doc.getObject("Study"))
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(Cancelled):
        job.run(cancel_event=cancel)


def test_preview_is_half_size_without_shadows_and_at_least_as_bright(saved):
    """The GUI's preview (Job.run(preview=True)): half the width and height, shadows left out,
    so wherever both see the part its light is at least the full render's, more somewhere (the
    shell shades itself); the job's own scene is left as it was."""
    doc, _, _ = saved
    job = api.prepare(doc.getObject("Study"), settings={"width": 64, "height": 48,
                                                        "antialias": 2})
    before = json.dumps([job.scene["render"], job.scene["camera"]], sort_keys=True)
    full, pre = job.run(), job.run(preview=True)
    assert json.dumps([job.scene["render"], job.scene["camera"]], sort_keys=True) == before
    assert full.shape == (48, 64) and pre.shape == (24, 32)
    assert pre.report["settings"]["shadows"] is False and full.report["settings"]["shadows"]
    # a preview pixel covers 2 x 2 full pixels (the same camera, half the resolution)
    f = full.channels["illuminance.Y"].astype(float).reshape(24, 2, 32, 2)
    both = np.isfinite(f).all(axis=(1, 3)) & np.isfinite(pre.channels["illuminance.Y"])
    with np.errstate(invalid="ignore"):  # blocks with background (NaN lux) are left out
        mean = f.mean(axis=(1, 3))[both]
    lux = pre.channels["illuminance.Y"].astype(float)[both]
    assert both.sum() > 50 and (lux >= 0.9 * mean).mean() > 0.95
    assert (lux > 1.2 * mean).any()


def test_placed_lamps_become_rigs(saved):
    """Place lamps (the paper's sec. 6.1): the proposed rigs become LampRig objects whose
    scene-format rigs are the proposal's, in the document's mm, tubes sized like the first rig;
    where the proposal's rigs would catch too few mirror rays (below TUNNEL_BELOW of them), the
    fitted tunnel's rigs instead, as the command does."""
    from cylinderlight import placement, tunnel
    from cylinderlight.placement import place
    from cylinderlight.scene import Scene
    from freecad_cylinderlight.placement_command import TUNNEL_BELOW
    doc, expected, _ = saved
    st = doc.getObject("Study")
    scene = Scene.from_dict(api.prepare(st, settings={"width": 48, "height": 36}).scene)
    proposal = place(scene)
    if proposal.figures["fraction_in_footprint"] >= TUNNEL_BELOW:
        want, diameter = proposal.rigs_in_units(1e-3), expected["rig"]["diameter"]
    else:
        hits, cam = tunnel.fit_hits(scene, scene.camera)
        fit = tunnel.fit(scene, tunnel.spec_from_dict({"fit": "tunnel"}, 0), cam, hits)
        want, diameter = [placement.rig_in_units(r, 1e-3) for r in fit.rigs], None
    before = set(doc.Objects)
    rigs, fig = api.place_lamps(st, width=48, height=36)
    try:
        assert rigs and fig["rigs"] == len(rigs) == len(want)
        assert set(doc.Objects) - before == set(rigs)
        for obj, r in zip(rigs, want):
            d = rig.rig_dict(obj)
            np.testing.assert_allclose(d["frame"]["origin"], r["frame"]["origin"], atol=1e-6)
            assert d["diameter"] == pytest.approx(diameter or r["diameter"], rel=1e-6)
    finally:
        for obj in rigs:
            doc.removeObject(obj.Name)


def test_live_pacing_settles_on_the_size_that_takes_the_target_time():
    """pacing.next_width against a render whose time is c * pixels (+ a fixed part): from 160
    pixels wide it reaches, within a few updates, the width whose time is the target (the closed
    form w = sqrt((target - t0) / (c * h / w))), never changing the pixels by more than 2x per
    update, and stays within its bounds."""
    from freecad_cylinderlight.pacing import next_width
    aspect = 480 / 640
    for c, t0 in ((2.5e-6, 0.0), (1e-5, 0.02), (4e-7, 0.01)):
        want = math.sqrt((0.25 - t0) / (c * aspect))
        w, widths = 160, []
        for _ in range(12):
            new = next_width(w, t0 + c * w * w * aspect, 0.25, 32, 640)
            assert 0.5 - 0.02 <= (new / w) ** 2 <= 2.0 + 0.02
            w = new
            widths.append(w)
        assert abs(widths[-1] - min(want, 640)) <= 0.1 * min(want, 640) + 1, (c, t0, widths)
    assert next_width(100, 10.0, 0.25, 32, 640) == 71  # halved pixels at most
    assert next_width(40, 10.0, 0.25, 32, 640) == 32 and next_width(600, 1e-4, 0.25, 32, 640) == 640


def test_the_studys_max_work_bounds_a_render(saved):
    """MaxWork is the study's render.max_work: it reaches the scene, and a render whose estimate
    exceeds it is refused before any shading with a message naming the study's property."""
    from cylinderlight.scene import SceneError
    from cylinderlight.settings import RenderSettings
    doc, _, _ = saved
    st = doc.getObject("Study")
    assert st.MaxWork == RenderSettings.max_work
    assert api.prepare(st).scene["render"]["max_work"] == st.MaxWork
    st.MaxWork = 1e-3
    try:
        with pytest.raises(SceneError) as e:
            api.render(st)
        assert "MaxWork" in str(e.value) and "render.max_work" in str(e.value), str(e.value)
    finally:
        st.MaxWork = RenderSettings.max_work
