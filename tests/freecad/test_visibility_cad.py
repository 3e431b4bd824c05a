"""Hidden-surface removal on CAD models (shell1: 99 trimmed B-spline faces; hammer: 45 IGES faces
about 4e4 units across) against an independent reference: FreeCAD's own tessellation of the
trimmed faces, ray cast (Moller-Trumbore), the depth then refined on FreeCAD's exact surface
(projection onto the surface and the ray's intersection with its tangent plane, iterated).

The patches come from the geometry converter (freecad_cylinderlight.convert); visible face ids are
compared through the patches' source_face."""
import os
import sys

import numpy as np
import pytest

sys.path.append('/usr/lib/freecad-python3/lib')
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
import FreeCAD  # noqa: E402
import Part  # noqa: E402

import _visibility_util as ref  # noqa: E402

convert = pytest.importorskip("freecad_cylinderlight.convert")

from cylinderlight import camera, visibility  # noqa: E402
from cylinderlight.clscene import CScene  # noqa: E402

DATA = os.path.join(os.path.dirname(os.path.dirname(HERE)), "..", "shared", "data", "occt")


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


@pytest.mark.parametrize("name,direction,distance", [("shell1.brep", (0.5, -1.0, 0.8), 0.75),
                                                     ("hammer.iges", (1.0, -0.6, 0.15), 1.2)])
def test_cad_model_matches_freecad_tessellation(name, direction, distance):
    path = os.path.normpath(os.path.join(DATA, name))
    shape = Part.read(path)
    ps, _warnings = convert.convert_file(path)
    bb = shape.BoundBox
    size = bb.DiagonalLength
    centre = np.array([bb.Center.x, bb.Center.y, bb.Center.z])
    eye = centre + distance * size * np.asarray(direction) / np.linalg.norm(direction)
    cam = camera.camera_from_scene({"eye": eye.tolist(), "target": centre.tolist(),
                                    "fov_y_deg": 35, "width": 320, "height": 240})
    hits = visibility.trace(CScene(ps), cam, threads=2)
    got = np.where(hits["patch"] >= 0, ps.source_face[np.maximum(hits["patch"], 0)], -1)

    tri, tri_face = tessellation(shape, 2e-5)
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
