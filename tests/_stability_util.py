"""Helpers for tests/render/test_stability*.py and tests/render/test_pruning.py: small scenes
built in memory and the independent reference of tests/reference (brute-force quadrature over
true cylinders)."""

import numpy as np

from _paths import ROOT

from reference import cylinder as refcyl
from reference import scene as refscene
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet
from cylinderlight.render import shade_points
from cylinderlight.scene import Scene

FORMAT = "cylinderlight-scene/1"


def rig(origin=(-1.5, 0.0, 2.0), rows=1, pitch=0.2, tubes=1, length=3.0, gap=0.0, d=0.026,
        lum=10000.0, axis=(1, 0, 0), across=(0, -1, 0)):
    """A rig whose emitting side (axis x across) faces -z for the default frame: lamps above."""
    out = {"frame": {"origin": list(origin), "axis": list(axis), "across": list(across)},
           "tubes_per_row": tubes, "tube_length": length, "tube_gap": gap, "diameter": d,
           "luminance": lum}
    if rows == 1:
        out["row_offsets"] = [0.0]
    else:
        out.update(rows=rows, row_pitch=pitch)
    return out


def scene_dict(lamps, objects=(), materials=None, camera=None, render=None):
    d = {"format": FORMAT, "materials": materials or {"m": {"diffuse": 0.5}},
         "objects": list(objects), "lamps": list(lamps)}
    if camera:
        d["camera"] = camera
    if render:
        d["render"] = render
    return d


def make_scene(d):
    return Scene.from_dict(d, base_dir=ROOT)


def patch_object(cps, material="m"):
    """A scene object made of homogeneous control-point arrays (du+1, dv+1, 4) (Python API)."""
    return {"patches": PatchSet.from_patches(cps), "material": material}


def reference(d, triangles=None, chord=0.0):
    """The reference (tests/reference) for a scene dict (tubes only unless triangles are given)."""
    tubes = [t for r in d["lamps"] for t in refscene.rig_tubes(r, 1.0)]
    tri = np.zeros((0, 3, 3)) if triangles is None else np.asarray(triangles, float)
    return refscene.RefScene(tubes, tri, materials=d["materials"], chord_tol=chord,
                             object_chord=[chord])


def shade(scene, P, N, V=None, mat=None, tol=1e-4, shadows=True, cs=None):
    """The renderer's (E, diffuse, specular, stats) at points (one material for all)."""
    P = np.atleast_2d(np.asarray(P, float))
    N = np.broadcast_to(np.asarray(N, float), P.shape).copy()
    n = len(P)
    if V is not None:
        V = np.broadcast_to(np.asarray(V, float), P.shape).copy()
    m = None if mat is None else np.full(n, mat, np.int32)
    own = cs is None and scene.patches.n > 0
    cs = CScene(scene.patches) if own else cs
    try:
        return shade_points(cs, scene, P, N, V, m, None if m is None else np.full(n, -1, np.int32),
                            {"tolerance": tol, "shadows": shadows})
    finally:
        if own:
            cs.close()


def ref_E(ref, P, N, shadows=False, tol=1e-8):
    pr = refcyl.PointReference(ref, shadows=shadows, tol=tol)
    return np.array([pr.illuminance(p, N if np.ndim(N) == 1 else N[i])[0]
                     for i, p in enumerate(np.atleast_2d(P))])


def ref_specular(ref, P, N, R, n, tol=1e-8):
    return refcyl.specular(ref, np.asarray(P, float), np.asarray(N, float), np.asarray(R, float),
                           n, True, None, tol)[0]


def mirror_view(P, N, target):
    """The view direction V for which the mirror direction at P (normal N) points at target."""
    R = np.asarray(target, float) - P
    R /= np.linalg.norm(R)
    V = 2 * float(R @ N) * N - R
    return V, R


def finite(*arrays):
    return all(np.all(np.isfinite(np.asarray(a, float))) for a in arrays if a is not None)


def channels_finite(result):
    """Every channel finite where there is a surface; where there is none, the radiance, normal,
    uv channels are finite too and depth/illuminance may be +inf/NaN. stripe.S (the reflection
    map) is NaN where the mirror ray meets no rig, as documented, and never infinite."""
    ch = result.channels
    hit = ch["patch.id"] >= 0
    for k, v in ch.items():
        if k == "stripe.S":
            if np.any(np.isinf(v)):
                return False
        elif not np.all(np.isfinite(v[hit] if k in ("depth.Z", "illuminance.Y") else v)):
            return False
    return True


def elevate(cp, axis, times):
    """Degree elevation (exact) of a homogeneous patch along axis 0 (u) or 1 (v), `times` times:
    Q_i = i/(n+1) P_{i-1} + (1 - i/(n+1)) P_i."""
    cp = np.asarray(cp, float)
    for _ in range(times):
        cp = np.moveaxis(cp, axis, 0)
        n = cp.shape[0] - 1
        q = np.zeros((n + 2,) + cp.shape[1:])
        for i in range(n + 2):
            a = i / (n + 1)
            q[i] = (a * cp[i - 1] if i > 0 else 0) + ((1 - a) * cp[i] if i <= n else 0)
        cp = np.moveaxis(q, 0, axis)
    return cp


def quad_cp(corners, w=1.0):
    """Bilinear homogeneous patch through four corners (in order around it), weights w."""
    q = np.asarray(corners, float)
    e = np.array([[q[0], q[3]], [q[1], q[2]]])
    ww = np.broadcast_to(np.asarray(w, float), (2, 2))[..., None]
    return np.concatenate([e * ww, ww], axis=-1)
