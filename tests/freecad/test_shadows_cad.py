"""Shadows on a CAD model (paper sec. 5): shell1 shadows itself and the floor.

The patches come from the geometry converter (freecad_cylinderlight.convert); the reference is
independent of it: FreeCAD's own tessellation of the trimmed faces, ray cast from each point to
dense samples along each row's axis (Moller-Trumbore)."""
import json
import os

import numpy as np
import pytest

import FreeCAD  # noqa: E402,F401
import Part

import _shadows_util as U

convert = pytest.importorskip("freecad_cylinderlight.convert")

from cylinderlight import shadows  # noqa: E402
from cylinderlight.clscene import CScene  # noqa: E402
from _paths import SHARED  # noqa: E402

SCENE = os.path.join(SHARED, "scenes", "shell1_lamps.json")


@pytest.fixture(scope="module")
def shell():
    d = json.load(open(SCENE))
    obj = d["objects"][0]
    path = os.path.normpath(os.path.join(os.path.dirname(SCENE), obj["cad"]))
    s, t = obj["transform"]["scale"], np.array(obj["transform"]["translate"], float)
    M = np.eye(4)
    M[:3, :3] *= s
    M[:3, 3] = t
    ps, warnings = convert.convert_file(path)
    ps = ps.transformed(M)
    shape = Part.read(path)
    pts, tri = shape.tessellate(0.002)
    P = np.array([[v.x, v.y, v.z] for v in pts]) * s + t
    tris = P[np.array(tri)]
    return shape, ps, CScene(ps), U.RigStruct.from_scene(d["lamps"][0]), tris, (s, t)


def surface_point(shape, ps, scale_shift, f, u, v):
    """The point of face f at (u, v) with the upward-facing normal and the patch it lies on (found
    from the converter's documented face parameters)."""
    s, t = scale_shift
    face = shape.Faces[f]
    p = face.valueAt(u, v)
    n = face.normalAt(u, v)
    N = np.array([n.x, n.y, n.z])
    if N[2] < 0:
        N = -N
    uu = -u if face.Orientation == "Reversed" else u
    patch = -1
    for k in np.nonzero(ps.source_face == f)[0]:
        a, b, c, e = ps.domain[k]
        if a <= uu <= b and c <= v <= e:
            patch = int(k)
    assert patch >= 0
    return np.array([p.x, p.y, p.z]) * s + t, N, patch


def surface_points(shape, ps, scale_shift, rng, count):
    """Random points on the shell's faces (inside their trims): surface_point's."""
    out = []
    while len(out) < count:
        f = int(rng.integers(len(shape.Faces)))
        face = shape.Faces[f]
        u0, u1, v0, v1 = face.ParameterRange
        u, v = rng.uniform(u0, u1), rng.uniform(v0, v1)
        if face.isPartOfDomain(u, v):
            out.append(surface_point(shape, ps, scale_shift, f, u, v))
    return out


def exact_visible(shape, scale_shift, P, N, rig, row, xs, start=1e-6):
    """Is the axis point x of the row seen from P (in front of N), on the exact faces? The segment
    from `start` m past P to it against every face whose box it crosses, by OCCT's line-surface
    intersection on the face's B-spline surface, kept inside the face's trims: no mesh, and no lift
    off P's own surface."""
    s, t = scale_shift
    faces = [(f, f.BoundBox) for f in shape.Faces]
    out = np.zeros(len(xs), bool)
    for k, T in enumerate(rig.axis_point(row, xs)):
        if (T - P) @ N <= 0:
            continue
        d = (T - P) / np.linalg.norm(T - P)
        A, B = (P + start * d - t) / s, (T - t) / s
        seg = Part.LineSegment(FreeCAD.Vector(*A), FreeCAD.Vector(*B))
        out[k] = True
        for f, box in faces:
            if not box.intersect(FreeCAD.Vector(*A), FreeCAD.Vector(*(B - A))):
                continue
            points, curves = f.Surface.intersect(seg)
            if curves or any(f.isPartOfDomain(*f.Surface.parameter(q.toShape().Point))
                             for q in points):
                out[k] = False
                break
    return out


def test_shell_shadows_itself(shell):
    shape, ps, cs, rig, tris, st = shell
    rng = np.random.default_rng(4)
    spacing = (rig.x1[-1] - rig.x0[0]) / 3000
    hidden = 0
    for P, N, patch in surface_points(shape, ps, st, rng, 8):
        for row in range(0, rig.row_offsets.size, 2):
            iv = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=patch)
            xs, vis = U.brute_visible(P + 1e-4 * N, N, rig, row, tris, 3000, t_min=1e-3)
            assert U.mismatch_distance(xs, vis, iv) <= 3 * spacing, (P, N, row, iv)
            front = (rig.axis_point(row, xs) - P) @ N > 0
            hidden += not vis[front].all()
    assert hidden >= 3  # the shell does hide tubes from itself


def test_shell_shadow_on_the_floor(shell):
    shape, ps, cs, rig, tris, _ = shell
    rng = np.random.default_rng(9)
    spacing = (rig.x1[-1] - rig.x0[0]) / 3000
    up = np.array([0.0, 0.0, 1.0])
    hidden = 0
    for _ in range(6):
        P = np.array([*rng.uniform([-0.5, -0.6], [0.5, 0.6]), 0.0])
        for row in range(0, rig.row_offsets.size, 2):
            iv = shadows.row_visible(cs, rig.struct, row, P, up)
            xs, vis = U.brute_visible(P, up, rig, row, tris, 3000)
            assert U.mismatch_distance(xs, vis, iv) <= 2 * spacing, (P, row, iv)
            hidden += not vis.all()
    assert hidden >= 5


# points on the shell (face, u, v) and rows whose visible parts end where the lines of sight
# graze the point's own face, 2 to 15 mm from it
GRAZING = [((52, 0.04196803718127051, 0.9150572012401724), 4),
           ((53, 0.22393171097209494, 0.6171147570912221), 2),
           ((61, 0.9697327316602876, 0.33327068011099165), 2)]


@pytest.mark.parametrize("where,row", GRAZING)
def test_shell_shadows_itself_where_sight_grazes_it(shell, where, row):
    """Where the lines of sight from a point on the shell graze its own face, the rays of
    test_shell_shadows_itself (lifted 0.1 mm off the mesh) pass over the face where the exact
    lines cross it a few millimetres from P: the visible parts' ends move by 8 to 51 mm (27 of
    1404 such lines, none a fault of the shadow stage). Against the exact faces (exact_visible),
    the parts agree to the shadow stage's tolerance (tol_x: 0.3 mm at 1e-4) and the sampling,
    near the disagreement of the rays and along the rest of the row."""
    shape, ps, cs, rig, tris, st = shell
    P, N, patch = surface_point(shape, ps, st, *where)
    iv = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=patch, tol=1e-4)
    xs_mesh, vis_mesh = U.brute_visible(P + 1e-4 * N, N, rig, row, tris, 3000, t_min=1e-3)
    spacing = xs_mesh[1] - xs_mesh[0]
    assert U.mismatch_distance(xs_mesh, vis_mesh, iv) > 5 * spacing  # the rays' grazing error
    xs = np.concatenate([xs_mesh[::10], np.linspace(iv[0][1] - 0.01, iv[0][1] + 0.1, 1101)])
    xs = np.sort(xs[(xs >= rig.x0[0]) & (xs <= rig.x1[-1])])
    vis = exact_visible(shape, st, P, N, rig, row, xs)
    assert U.mismatch_distance(xs, vis, iv) <= 1e-4 * 3.0 + 1e-4, (iv, xs[vis != U.inside(xs, iv)])
