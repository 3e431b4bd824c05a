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


def surface_points(shape, ps, scale_shift, rng, count):
    """Random points on the shell's faces (inside their trims) with the upward-facing normal and
    the patch each lies on (found from the converter's documented face parameters)."""
    s, t = scale_shift
    out = []
    while len(out) < count:
        f = int(rng.integers(len(shape.Faces)))
        face = shape.Faces[f]
        u0, u1, v0, v1 = face.ParameterRange
        u, v = rng.uniform(u0, u1), rng.uniform(v0, v1)
        if not face.isPartOfDomain(u, v):
            continue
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
        out.append((np.array([p.x, p.y, p.z]) * s + t, N, patch))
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
