"""Seam measures on two-face panels made with FreeCAD's Part module (tests/_seam_panels.py): a G2
join, a weak G1 (+20 % curvature), a G1 (+100 %) and a G0 (0.2 degree slope kink).

The measures must rank and classify them (G2 < weak G1 < G1 by the kink, the weak G1 at least 10x
the G2's; G1 < G0 by the break; classes G2, G1, G1, G0), the G2 join must measure at round-off,
and the figures at the worst point must agree with FreeCAD's own evaluation: its normals
(Surface.normal) for the normal jump, and the kink of reflection lines computed from FreeCAD's
points and normals by central differences (step 1e-4 in the face parameters; its truncation and
round-off errors are below 1e-6 of the angle)."""
import math

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD")
import Part  # noqa: E402,F401

import _seam_panels as panels  # noqa: E402
from cylinderlight import seams  # noqa: E402
from cylinderlight.scene import Scene  # noqa: E402


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    out = {}
    d = tmp_path_factory.mktemp("panels")
    for kind in panels.KINDS:
        path = str(d / f"{kind}.brep")
        shape = panels.panel(kind)
        shape.exportBrep(path)
        scene = Scene.from_dict(panels.scene_dict(path), name=kind)
        report = seams.measure_seams(scene)
        out[kind] = (shape, scene, report)
    return out


def edge(measured, kind):
    report = measured[kind][2]
    assert len(report["edges"]) == 1, report["edges"]  # the one shared edge, found
    return report["edges"][0]


def test_classes_and_ranking(measured):
    e = {k: edge(measured, k) for k in panels.KINDS}
    for k in panels.KINDS:
        print(k, {m: e[k][m] for m in seams.MEASURES}, e[k]["class"])
        assert e[k]["faces"] == [0, 1] and e[k]["object"] == "panel"
        assert e[k]["samples"] >= 24  # of 32: the whole edge is seen and meets the rig
        assert e[k]["length"] == pytest.approx(1.00373, abs=1e-4)  # y in [-0.5, 0.5], z = 0.15y^2
    assert [e[k]["class"] for k in panels.KINDS] == ["G2", "G1", "G1", "G0"]
    kink = {k: e[k]["g1_kink_deg"] for k in panels.KINDS}
    assert kink["g2"] < kink["weak_g1"] < kink["g1"]
    assert kink["weak_g1"] >= 10 * kink["g2"]
    assert e["g1"]["g0_break"] < e["g0"]["g0_break"]
    # the G2 join at round-off: far below the thresholds that make a seam G1 or G0
    assert kink["g2"] < 1e-3 * seams.THRESHOLDS["g1_kink_deg"]
    assert e["g2"]["g0_break"] < 1e-3 * seams.THRESHOLDS["g0_break"]
    assert e["g2"]["normal_jump_deg"] < 1e-3 * seams.THRESHOLDS["normal_jump_deg"]


def _freecad_sides(shape, point):
    """(surface, u, v) of both faces at a 3D point of the seam."""
    out = []
    for f in shape.Faces:
        u, v = f.Surface.parameter(FreeCAD.Vector(*point))
        out.append((f.Surface, u, v))
    return out


@pytest.mark.parametrize("kind", panels.KINDS)
def test_normal_jump_is_freecads(measured, kind):
    shape, _, report = measured[kind]
    e = report["edges"][0]
    (sa, ua, va), (sb, ub, vb) = _freecad_sides(shape, e["worst"]["point"])
    na, nb = np.array(sa.normal(ua, va)), np.array(sb.normal(ub, vb))
    ref = math.degrees(math.atan2(np.linalg.norm(np.cross(na, nb)), abs(na @ nb)))
    assert e["normal_jump_deg"] == pytest.approx(ref, abs=1e-9)
    if kind == "g0":
        assert 0.15 < ref < 0.2  # the 0.2 degree slope change, seen on the sloped panel


@pytest.mark.parametrize("kind", ["weak_g1", "g1", "g0"])
def test_kink_agrees_with_freecad_differences(measured, kind):
    shape, scene, report = measured[kind]
    e = report["edges"][0]
    rig = scene.rigs[0]
    eye = np.asarray(scene.camera["eye"], float)
    pitch = rig.row_offsets[1] - rig.row_offsets[0]

    def S(surface, u, v):
        P = np.array(surface.value(u, v))
        N = np.array(surface.normal(u, v))
        return panels.stripe_reference(eye, rig.origin, rig.axis, rig.across, pitch, P, N)

    tangents = []
    h = 1e-4
    for surface, u, v in _freecad_sides(shape, e["worst"]["point"]):
        su = (S(surface, u + h, v) - S(surface, u - h, v)) / (2 * h)
        sv = (S(surface, u, v + h) - S(surface, u, v - h)) / (2 * h)
        pu = (np.array(surface.value(u + h, v)) - np.array(surface.value(u - h, v))) / (2 * h)
        pv = (np.array(surface.value(u, v + h)) - np.array(surface.value(u, v - h))) / (2 * h)
        t = -sv * pu + su * pv
        tangents.append(t / np.linalg.norm(t))
    ta, tb = tangents
    ref = math.degrees(math.atan2(np.linalg.norm(np.cross(ta, tb)), abs(ta @ tb)))
    assert e["g1_kink_deg"] == pytest.approx(ref, rel=1e-6)


def test_reflection_lines_meet_the_axes_by_freecads_normals(measured):
    """CURVES' points on the weak G1 panel, checked with FreeCAD's own point and normal (the
    face's Surface.parameter, value, normal): each mirror ray passes its tube's axis within 1e-6
    of the eye distance."""
    from cylinderlight.reflection_lines import reflection_lines

    shape, scene, _ = measured["weak_g1"]
    curves = reflection_lines(scene, scene.camera)
    assert len(curves["curves"]) > 20 and curves["axis_distance_max"] < 1e-6
    rig = scene.rigs[0]
    eye = np.asarray(scene.camera["eye"], float)
    worst, count = 0.0, 0
    for c in curves["curves"]:
        surface = shape.Faces[c["face"]].Surface
        q = rig.origin + rig.row_offsets[c["row"]] * rig.across
        for X in c["points"][::5]:
            u, v = surface.parameter(FreeCAD.Vector(*X))
            P, N = np.array(surface.value(u, v)), np.array(surface.normal(u, v))
            V = (eye - P) / np.linalg.norm(eye - P)
            R = 2 * (N @ V) * N - V
            w = np.cross(R, rig.axis)
            worst = max(worst, abs((P - q) @ w) / np.linalg.norm(w) / np.linalg.norm(eye - P))
            count += 1
    print(f"{count} points: worst axis distance by FreeCAD's normals {worst:.2e} of the eye "
          "distance")
    assert count > 100 and worst < 1e-6


def test_macro_api_measures_the_same_and_keeps_the_lines(measured):
    """check_seams on the Part shape (the workbench's path: FreeCAD's mm, the scene's numbers read
    as mm; the measures are scale-free) gives the engine's figures, and reflection_lines_object
    puts one B-spline edge per curve through its points in the document."""
    from freecad_cylinderlight import api

    shape, scene, report = measured["weak_g1"]
    d = panels.scene_dict("unused.brep")
    got = api.check_seams(shape, rig=d["lamps"][0], camera=d["camera"], curves=True)
    (e,) = got["edges"]
    ref = report["edges"][0]
    assert e["class"] == ref["class"] == "G1" and e["samples"] == ref["samples"]
    assert e["g1_kink_deg"] == pytest.approx(ref["g1_kink_deg"], rel=1e-9)
    assert e["g0_break"] < 1e-9 and got["objects"][0]["patches"] == 2
    doc = FreeCAD.newDocument("SeamLines")
    try:
        obj = api.reflection_lines_object(doc, got["curves"]["curves"])
        assert len(obj.Shape.Edges) == len(got["curves"]["curves"]) > 20
        for c, edge in list(zip(got["curves"]["curves"], obj.Shape.Edges))[::10]:
            for p in c["points"]:
                assert edge.distToShape(Part.Vertex(FreeCAD.Vector(*p)))[0] < 1e-9
    finally:
        FreeCAD.closeDocument(doc.Name)


def test_edge_along_a_trim_curve(tmp_path):
    """One bicubic face split by a cylinder (Part's generalFuse): two trimmed faces of one surface
    whose shared edge is a trim curve across the patch, not a patch side. The edge is found from
    the trim loops (cad_edges.py), its length is FreeCAD's, and the join inside one surface
    measures at round-off: G2."""
    whole = panels._face(panels.f_left, -1.0, 1.0)
    cyl = Part.makeCylinder(0.6, 4, FreeCAD.Vector(0.3, -0.2, -2), FreeCAD.Vector(0, 0, 1))
    pieces, _ = whole.generalFuse([cyl.Faces[0]])
    faces = [f for f in pieces.Faces if isinstance(f.Surface, Part.BSplineSurface)]
    assert len(faces) == 2
    path = str(tmp_path / "split.brep")
    shell = Part.makeShell(faces)
    shell.exportBrep(path)
    scene = Scene.from_dict(panels.scene_dict(path))
    assert (scene.patches.face >= 0).all() and scene.patches.n == 2  # trimmed, one patch each
    assert not seams.find_seams(scene.patches)[0]  # no patch side is the edge
    (e,) = seams.measure_seams(scene)["edges"]
    shared = [a for a in shell.Faces[0].Edges if any(a.isSame(b) for b in shell.Faces[1].Edges)]
    assert e["length"] == pytest.approx(sum(a.Length for a in shared), rel=1e-4)
    assert e["class"] == "G2" and e["samples"] >= 100
    assert e["g0_break"] < 1e-10 and e["g1_kink_deg"] < 1e-9 and e["normal_jump_deg"] < 1e-9
