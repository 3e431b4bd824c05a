"""FreeCAD faces to trimmed rational Bezier patches, checked against FreeCAD's own evaluation.

For every face of every CAD model in ../shared/data: points of the patches equal FreeCAD's
face.valueAt(u, v) (the B-spline face, or for analytic faces the face given by toNurbs) within 1e-9
of the model size, and lie on the original surface; normals agree with face.normalAt, orientation
included. Trims agree with face.isPartOfDomain(u, v) away from the boundary: samples closer than
1e-3 of the face's parameter-rectangle diagonal to a trim loop (in (u, v)) are excluded, which is
far wider than the flattening tolerance (1e-5 of the model size, mapped to (u, v)).
"""
import json
import math
import os

import FreeCAD
import Part
import numpy as np
import pytest

from cylinderlight import bezier, bspline, trims
from freecad_cylinderlight import convert

from _paths import DATA
MODELS = ["occt/shell1.brep", "occt/wing.brep", "occt/Ball.brep", "occt/hammer.iges",
          "occt/linkrods.step", "pygeo/pygeo_c172.step", "pygeo/pygeo_wing.step",
          "occt/occt_shell1.step", "occt/occt_Ball.step"]
SAMPLES_PER_FACE = 200
BAND = 1e-3

_cache = {}


def converted(model):
    if model not in _cache:
        path = os.path.join(DATA, model)
        shape = convert.read_shape(path)
        ps, warnings = convert.convert_shape(shape, label=os.path.basename(path))
        # FreeCAD's exact B-spline face of each face (the reference; toNurbs is slow, do it once).
        exact = [convert._exact_face(face) for face in shape.Faces]
        _cache[model] = (shape, ps, warnings, exact)
    return _cache[model]


def face_parameters(ps, p, s, t, orientation):
    """FreeCAD's (u, v) of patch p's local (s, t) (u is stored negated for reversed faces)."""
    d = ps.domain[p]
    u, v = d[0] + s * (d[1] - d[0]), d[2] + t * (d[3] - d[2])
    return (-u if orientation == "Reversed" else u), v


def angle(a, b):
    return math.acos(max(-1.0, min(1.0, float(np.dot(a, b)))))


@pytest.mark.parametrize("model", MODELS)
def test_patches_reproduce_freecad_faces(model):
    shape, ps, warnings, exact = converted(model)
    assert not warnings, warnings
    size = shape.BoundBox.DiagonalLength
    rng = np.random.default_rng(abs(hash(model)) % 2 ** 32)
    assert sorted(set(ps.source_face)) == list(range(len(shape.Faces)))
    worst_pos = worst_orig = worst_angle = 0.0
    for i, face in enumerate(shape.Faces):
        nf, _, via_nurbs = exact[i]
        mine = np.nonzero(ps.source_face == i)[0]
        which = mine[rng.integers(len(mine), size=SAMPLES_PER_FACE)]
        for p in np.unique(which):
            s, t = rng.random((2, int(np.count_nonzero(which == p))))
            cp = ps.control_points(p)
            points, normals = bezier.evaluate(cp, s, t), bezier.normal(cp, s, t)
            us, vs = face_parameters(ps, p, s, t, face.Orientation)
            for point, normal, u, v in zip(points, normals, us, vs):
                worst_pos = max(worst_pos, np.linalg.norm(point - np.array(nf.valueAt(u, v))))
                worst_angle = max(worst_angle, angle(normal, np.array(nf.normalAt(u, v))))
            if via_nurbs:
                # On the original (analytic) surface, with its normal (FreeCAD's projection).
                surface = face.Surface
                for point, normal in zip(points[:3], normals[:3]):
                    q = FreeCAD.Vector(*point)
                    uo, vo = surface.parameter(q)
                    worst_orig = max(worst_orig, (surface.value(uo, vo) - q).Length)
                    worst_angle = max(worst_angle, angle(normal, np.array(face.normalAt(uo, vo))))
    assert worst_pos <= 1e-9 * size, worst_pos / size
    assert worst_orig <= 1e-9 * size, worst_orig / size
    assert worst_angle < 1e-6, worst_angle


@pytest.mark.parametrize("model", ["occt/hammer.iges", "occt/linkrods.step"])
def test_trims_agree_with_is_part_of_domain(model):
    shape, ps, _, exact = converted(model)
    rng = np.random.default_rng(5)
    trimmed = untrimmed = 0
    for i, face in enumerate(shape.Faces):
        nf = exact[i][0]
        r = nf.ParameterRange
        f = ps.face[np.nonzero(ps.source_face == i)[0]]
        assert len(set(f)) == 1
        # isPartOfDomain costs about a millisecond: fewer samples where the answer is "all in".
        count = 120 if f[0] >= 0 else 30
        u, v = rng.uniform(r[0], r[1], count), rng.uniform(r[2], r[3], count)
        sign = -1.0 if face.Orientation == "Reversed" else 1.0
        band = BAND * math.hypot(r[1] - r[0], r[3] - r[2])
        if f[0] < 0:
            # Untrimmed: the whole rectangle is the face (away from its border).
            keep = ((u - r[0] > band) & (r[1] - u > band) & (v - r[2] > band) & (r[3] - v > band))
            assert all(nf.isPartOfDomain(a, b) for a, b in zip(u[keep], v[keep])), i
            untrimmed += 1
            continue
        loops = ps.loops_of_face(f[0])
        keep = trims.distance_to_loops(loops, sign * u, v) > band
        mine = trims.point_in_loops(loops, sign * u[keep], v[keep])
        ref = np.array([nf.isPartOfDomain(a, b) for a, b in zip(u[keep], v[keep])])
        assert keep.sum() > 20
        assert np.array_equal(mine, ref), (i, int((mine != ref).sum()))
        trimmed += 1
    assert trimmed >= 10 and untrimmed >= 1


@pytest.mark.parametrize("model", ["occt/Ball.brep", "occt/linkrods.step"])
def test_flat_knots_match_occt(model):
    for _, s, _ in converted(model)[3]:
        if not isinstance(s, Part.BSplineSurface):
            continue
        fu, _ = bspline.flat_knots(s.getUKnots(), s.getUMultiplicities(), s.UDegree,
                                   s.isUPeriodic())
        fv, _ = bspline.flat_knots(s.getVKnots(), s.getVMultiplicities(), s.VDegree,
                                   s.isVPeriodic())
        assert np.allclose(fu, s.UKnotSequence, atol=1e-12)
        assert np.allclose(fv, s.VKnotSequence, atol=1e-12)


def test_sphere_patches_lie_on_the_sphere():
    centre, radius = FreeCAD.Vector(1, -2, 0.5), 3.0
    ps, warnings = convert.convert_shape(Part.makeSphere(radius, centre))
    assert not warnings and ps.n >= 2
    rng = np.random.default_rng(2)
    c = np.array(centre)
    for p in range(ps.n):
        cp = ps.control_points(p)
        s, t = np.concatenate([rng.random(300), [0, 1, 0, 1]]), np.concatenate(
            [rng.random(300), [0, 0, 1, 1]])
        pts = bezier.evaluate(cp, s, t)
        assert np.abs(np.linalg.norm(pts - c, axis=1) - radius).max() <= 1e-12 * radius
        n = bezier.normal(cp, s, t)      # corners include the poles
        radial = (pts - c) / radius
        assert np.einsum("ij,ij->i", n, radial).min() > 1 - 1e-9   # outward, never NaN


def test_placement_and_orientation_are_honoured():
    box = Part.makeBox(2, 3, 4)
    moved = box.copy()
    moved.Placement = FreeCAD.Placement(FreeCAD.Vector(5, -1, 2), FreeCAD.Rotation(30, 20, 10))
    a, _ = convert.convert_shape(box)
    b, _ = convert.convert_shape(moved)
    m = np.array(moved.Placement.toMatrix().A).reshape(4, 4)
    st = np.random.default_rng(3).random((2, 50))
    for p in range(a.n):
        pa = bezier.evaluate(a.control_points(p), *st) @ m[:3, :3].T + m[:3, 3]
        assert np.allclose(pa, bezier.evaluate(b.control_points(p), *st), atol=1e-12)
    # The outward normals of the solid's faces point away from its centre.
    centre = np.array(moved.BoundBox.Center)
    for p in range(b.n):
        cp = b.control_points(p)
        assert np.dot(bezier.normal(cp, 0.5, 0.5)[0], bezier.evaluate(cp, 0.5, 0.5)[0] - centre) > 0
    # A reversed face gives the opposite normal at the same point.
    face = Part.makeSphere(1.0).Faces[0]
    fwd, _ = convert.convert_shape(face)
    rev, _ = convert.convert_shape(face.reversed())
    assert fwd.n == rev.n
    for p in range(fwd.n):
        d = fwd.domain[p]
        assert np.allclose(rev.domain[p], [-d[1], -d[0], d[2], d[3]])
        s, t = 0.3, 0.6
        q = bezier.evaluate(rev.control_points(p), s, t)[0]
        assert np.allclose(q, bezier.evaluate(fwd.control_points(p), 1 - s, t)[0])
        assert np.allclose(bezier.normal(rev.control_points(p), s, t),
                           -bezier.normal(fwd.control_points(p), 1 - s, t))


def test_offset_surface_error_is_reported_honestly():
    base = Part.read(os.path.join(DATA, "occt/shell1.brep")).Faces[7]
    offset = Part.OffsetSurface(base.Surface, 2.0).toShape(*base.ParameterRange)
    ps, warnings = convert.convert_shape(offset)
    assert ps.n >= 1
    reported = 1e-9 * offset.BoundBox.DiagonalLength
    for w in warnings:
        assert "OffsetSurface approximated" in w
        reported = float(w.split("deviation ")[1].split()[0])
    # Independent distance (BRepExtrema) from patch points to the offset face.
    worst = 0.0
    rng = np.random.default_rng(4)
    for p in range(ps.n):
        for q in bezier.evaluate(ps.control_points(p), rng.random(5), rng.random(5)):
            worst = max(worst, Part.Vertex(FreeCAD.Vector(*q)).distToShape(offset)[0])
    assert worst <= 10 * reported + 1e-7 * offset.BoundBox.DiagonalLength


def test_bad_input_gives_errors_and_warnings(tmp_path):
    bad = tmp_path / "garbage.step"
    bad.write_text("this is not STEP\n")
    with pytest.raises(convert.ConvertError, match="garbage.step"):
        convert.convert_file(str(bad))
    with pytest.raises(convert.ConvertError, match="no such file"):
        convert.convert_file(str(tmp_path / "missing.iges"))
    box = Part.makeBox(1, 1, 1)
    ps, warnings = convert.convert_shape(box, faces=[0, 2], label="box")
    assert ps.n == 2 and list(ps.source_face) == [0, 2]
    for bad in (7, -1):  # an index the model does not have is an error naming it (issue 25)
        with pytest.raises(convert.ConvertError, match=f"box: face {bad} does not exist"):
            convert.convert_shape(box, faces=[0, bad, 2], label="box")
    with pytest.raises(convert.ConvertError, match="tolerance"):
        convert.convert_shape(box, tolerance=-1.0)
    # A face whose surface has no area (poles on a line) is skipped with a warning naming it; the
    # other faces still convert.
    line = Part.BSplineSurface()
    line.buildFromPolesMultsKnots(
        [[FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(1, 0, 0)],
         [FreeCAD.Vector(2, 0, 0), FreeCAD.Vector(3, 0, 0)]], [2, 2], [2, 2], [0, 1], [0, 1],
        False, False, 1, 1)
    compound = Part.makeCompound([box.Faces[0], line.toShape()])
    ps, warnings = convert.convert_shape(compound, label="mix")
    assert list(set(ps.source_face)) == [0]
    assert any(w.startswith("mix face 1:") and "zero area" in w for w in warnings), warnings


def test_fcstd_collects_visible_part_shapes(tmp_path):
    doc = FreeCAD.newDocument("cl_convert_test")
    try:
        b = doc.addObject("Part::Box", "Box")
        b.Placement.Base = FreeCAD.Vector(10, 0, 0)
        c = doc.addObject("Part::Cylinder", "Hidden")
        c.Visibility = False
        doc.recompute()
        path = str(tmp_path / "two.FCStd")
        doc.saveAs(path)
    finally:
        FreeCAD.closeDocument("cl_convert_test")
    ps, warnings = convert.convert_file(path)
    assert not warnings and ps.n == 6
    lo, hi = ps.bounds()
    assert np.allclose(lo, [10, 0, 0]) and np.allclose(hi, [20, 10, 10])


def test_patchset_to_json_contract():
    ps = converted("occt/hammer.iges")[1]
    doc = json.loads(json.dumps(convert.patchset_to_json(ps)))
    assert len(doc["patches"]) == ps.n
    for p, entry in enumerate(doc["patches"]):
        du, dv = entry["degree"]
        pts = np.array(entry["points"])
        assert pts.shape == (du + 1, dv + 1, 4)
        assert np.array_equal(pts, ps.control_points(p))
        assert entry["face"] == ps.source_face[p] and entry["domain"] == list(ps.domain[p])
        f = ps.face[p]
        assert (entry["trims"] == []) == (f < 0)
        if f >= 0:
            assert [np.array(lp).shape[1] for lp in entry["trims"]] == [2] * len(entry["trims"])


def test_rational_bezier_surface_face():
    rng = np.random.default_rng(6)
    surface = Part.BezierSurface()
    surface.increase(3, 2)
    for i in range(4):
        for j in range(3):
            surface.setPole(i + 1, j + 1, FreeCAD.Vector(i, j, float(rng.normal())),
                            float(rng.uniform(0.5, 2.0)))
    face = surface.toShape()
    ps, warnings = convert.convert_shape(face)
    assert not warnings and ps.n == 1 and tuple(ps.degree[0]) == (3, 2)
    s, t = rng.random((2, 100))
    for q, a, b in zip(bezier.evaluate(ps.control_points(0), s, t), s, t):
        assert np.allclose(q, np.array(face.valueAt(a, b)), atol=1e-13)
