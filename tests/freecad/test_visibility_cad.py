"""Hidden-surface removal on CAD models (shell1: 99 trimmed B-spline faces; hammer: 45 IGES faces
about 4e4 units across; linkrods: cylinders and high-degree fillets; pygeo_c172: a B-spline
fuselage; a bracket made in FreeCAD with holes and fillets) against an independent reference:
FreeCAD's own tessellation of the trimmed faces, ray cast (Moller-Trumbore), the depth then refined
on FreeCAD's exact surface (projection onto the surface and the ray's intersection with its
tangent plane, iterated), and FreeCAD's own point-in-face test on the hits of trimmed faces.

The patches come from the geometry converter (freecad_cylinderlight.convert); visible face ids are
compared through the patches' source_face."""
import os

import numpy as np
import pytest

import FreeCAD
import Part

import _cad_parts
import _visibility_util as ref

convert = pytest.importorskip("freecad_cylinderlight.convert")

from cylinderlight import camera, visibility  # noqa: E402
from cylinderlight.clscene import CScene  # noqa: E402
from _paths import SHARED  # noqa: E402

DATA = os.path.join(SHARED, "data")


def read_part(name):
    """(FreeCAD shape, its patches) of a model in ../shared/data, or of the bracket."""
    if name == "bracket":
        shape = _cad_parts.bracket()
        return shape, convert.convert_shape(shape)[0]
    path = os.path.normpath(os.path.join(DATA, name))
    return Part.read(path), convert.convert_file(path)[0]


def view(shape, direction, distance, width=320, height=240):
    """A camera looking at the shape's centre from `distance` diagonals along `direction`."""
    bb = shape.BoundBox
    centre = np.array([bb.Center.x, bb.Center.y, bb.Center.z])
    eye = centre + distance * bb.DiagonalLength * np.asarray(direction) / np.linalg.norm(direction)
    return camera.camera_from_scene({"eye": eye.tolist(), "target": centre.tolist(),
                                     "fov_y_deg": 35, "width": width, "height": height})


def tessellation(shape, rel_tol):
    """FreeCAD's triangles of every face (trims honoured) and each triangle's face index."""
    tol = rel_tol * shape.BoundBox.DiagonalLength
    tris, ids = [], []
    for k, f in enumerate(shape.Faces):
        pts, tri = f.tessellate(tol)
        if not tri:
            continue
        P = np.array([[p.x, p.y, p.z] for p in pts])
        tris.append(P[np.array(tri)])
        ids.append(np.full(len(tri), k))
    return np.concatenate(tris), np.concatenate(ids)


def exact_depth(face, o, d, t0, iterations=4):
    """The ray o + t d refined on the face's exact surface from the depth t0."""
    s = face.Surface
    t = t0
    for _ in range(iterations):
        x = o + t * d
        u, v = s.parameter(FreeCAD.Vector(*x))
        p, n = s.value(u, v), s.normal(u, v)
        p, n = np.array([p.x, p.y, p.z]), np.array([n.x, n.y, n.z])
        t = float(np.dot(p - o, n) / np.dot(d, n))
    return t


# the tessellation's tolerance (relative): FreeCAD's mesher takes minutes on linkrods' tori and
# c172's B-splines below 1e-3, and the bracket's tori below 3e-4 (sample spacing: 2.5e-3)
@pytest.mark.parametrize("name,direction,distance,tess", [
    ("occt/shell1.brep", (0.5, -1.0, 0.8), 0.75, 2e-5),
    ("occt/hammer.iges", (1.0, -0.6, 0.15), 1.2, 2e-5),
    ("occt/linkrods.step", (1.2, -1.4, 0.9), 1.0, 1e-3),
    ("pygeo/pygeo_c172.step", (1.2, -1.4, 0.9), 1.0, 1e-3),
    ("bracket", (0.4, -0.7, 1.0), 1.0, 3e-4)])
def test_cad_model_matches_freecad_tessellation(name, direction, distance, tess):
    shape, ps = read_part(name)
    size = shape.BoundBox.DiagonalLength
    cam = view(shape, direction, distance)
    hits = visibility.trace(CScene(ps), cam, threads=2)
    got = np.where(hits["patch"] >= 0, ps.source_face[np.maximum(hits["patch"], 0)], -1)

    tri, tri_face = tessellation(shape, tess)
    tid, tdepth, _ = ref.raycast_triangles(tri, cam)
    want = np.where(tid >= 0, tri_face[np.maximum(tid, 0)], -1).reshape(got.shape)
    inner = ref.interior(want) & (want >= 0)
    assert inner.sum() > 1000
    agree = got == want
    assert agree[inner].mean() >= 0.999, agree[inner].mean()
    assert (hits["patch"][inner] >= 0).all()  # no cracks inside a face
    empty = ref.interior(np.where(want < 0, -1, 0)) & (want < 0)
    assert (hits["patch"][empty] < 0).all()

    O, D = ref.sample_rays(cam)
    both = np.nonzero((inner & agree).ravel())[0]
    both = both[::max(1, len(both) // 300)]
    Of, Df, cd = O.reshape(-1, 3), D.reshape(-1, 3), hits["depth"].ravel()
    err = [abs(exact_depth(shape.Faces[want.ravel()[i]], Of[i], Df[i], tdepth[i]) - cd[i])
           for i in both]
    assert len(err) > 100
    assert max(err) <= 1e-6 * size, max(err) / size


def test_trim_culling_is_exact_on_holes_and_fillets():
    """The bracket seen from above at a slant, so the rays pass through its holes: the pieces of
    its holed planes are sorted against the trim loops (some dropped as wholly in a hole, others
    tested against the few edges near them), and that changes no answer. Every sample that
    FreeCAD's tessellation sees on a trimmed face, away from its outline, is ours on that face;
    every hit on a trimmed face lies on it by FreeCAD's own test (Face.isPartOfDomain at the
    point's parameters on the face's surface), but for points within the trim tolerance of its
    edges; rays that FreeCAD sees through a hole see no surface here either."""
    shape, ps = read_part("bracket")
    size = shape.BoundBox.DiagonalLength
    cam = view(shape, (0.25, -0.35, 1.0), 0.9, 400, 300)
    stats = {}
    hits = visibility.trace(CScene(ps), cam, threads=2, stats=stats)
    longest = max(sum(len(lp) for lp in ps.loops_of_face(f)) for f in range(ps.nfaces))
    assert stats["pieces_off_face"] > 0 and stats["pieces_on_trim"] > 0, stats
    assert stats["trim_edges"] < 0.05 * longest * stats["trim_tests"], (stats, longest)

    got = np.where(hits["patch"] >= 0, ps.source_face[np.maximum(hits["patch"], 0)], -1)
    tri, tri_face = tessellation(shape, 3e-4)
    tid, _, _ = ref.raycast_triangles(tri, cam)
    want = np.where(tid >= 0, tri_face[np.maximum(tid, 0)], -1).reshape(got.shape)
    trimmed_faces = np.unique(ps.source_face[ps.face >= 0])
    on_trimmed = ref.interior(want) & np.isin(want, trimmed_faces)
    assert on_trimmed.sum() > 5000
    assert (got[on_trimmed] == want[on_trimmed]).all()
    through = ref.interior(np.where(want < 0, -1, 0)) & (want < 0)
    assert through.sum() > 100  # the holes are seen through
    assert (hits["patch"][through] < 0).all()

    hit_trimmed = np.nonzero(((hits["patch"] >= 0) & (ps.face[np.maximum(hits["patch"], 0)] >= 0))
                             .ravel())[0]
    P = hits["position"].reshape(-1, 3)
    tol = convert.DEFAULT_RELATIVE_TOLERANCE * size  # the trim loops' chord error
    checked = hit_trimmed[::max(1, len(hit_trimmed) // 1500)]
    assert len(checked) > 1000
    for i in checked:
        face = shape.Faces[int(got.ravel()[i])]
        q = FreeCAD.Vector(*P[i])
        u, v = face.Surface.parameter(q)
        if not face.isPartOfDomain(u, v):
            assert face.distToShape(Part.Vertex(q))[0] <= 2 * tol, (i, P[i])
