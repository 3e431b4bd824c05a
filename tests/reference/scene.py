"""The scene file read again, independently of ``cylinderlight.scene`` (SCENE_FORMAT.md).

Only what a reference needs: the tubes (true cylinders), the surfaces as fine triangles, the
materials, the camera. Lengths are converted to metres (lux needs metres). No validation beyond what
the reference itself needs: the renderer's loader is the one that validates.
"""
import json
import math
import os

import numpy as np

from . import tessellate

UNITS = {"m": 1.0, "mm": 1e-3}


class Tube:
    """A Lambertian cylinder: axis line A + x a, x in [x0, x1], radius r, luminance L (cd/m^2).
    It lights only points on the side of its rig's C-plane (through `plane_origin`, normal
    `plane_normal`) that the normal points to."""

    def __init__(self, A, a, x0, x1, r, L, plane_origin, plane_normal, across):
        self.A, self.a = np.asarray(A, float), np.asarray(a, float)
        self.x0, self.x1, self.r, self.L = float(x0), float(x1), float(r), float(L)
        self.plane_origin = np.asarray(plane_origin, float)
        self.plane_normal = np.asarray(plane_normal, float)
        self.e1 = np.asarray(across, float)
        self.e2 = np.cross(self.a, self.e1)

    def __repr__(self):
        return f"Tube(A={self.A.tolist()}, x=[{self.x0}, {self.x1}], r={self.r}, L={self.L})"


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def rig_tubes(rig, unit_m=1.0):
    """Every tube of a scene-format lamp rig, in metres."""
    fr = rig["frame"]
    origin = np.asarray(fr["origin"], float) * unit_m
    axis = _unit(fr["axis"])
    across = _unit(fr["across"])
    normal = np.cross(axis, across)
    if "row_offsets" in rig:
        offsets = np.asarray(rig["row_offsets"], float)
    else:
        offsets = np.arange(rig["rows"]) * rig.get("row_pitch", 1.0)
    offsets = offsets * unit_m
    length = rig["tube_length"] * unit_m
    gap = rig.get("tube_gap", 0.0) * unit_m
    d = rig["diameter"] * unit_m
    if "luminance" in rig:
        lum = float(rig["luminance"])
    else:  # Lambertian cylinder: flux = pi^2 L d length
        lum = rig["flux_lm"] / (math.pi ** 2 * d * length)
    tubes = []
    for off in offsets:
        for k in range(rig["tubes_per_row"]):
            x0 = k * (length + gap)
            tubes.append(Tube(origin + off * across, axis, x0, x0 + length, d / 2, lum, origin,
                              normal, across))
    return tubes


def transform_matrix(t):
    """4x4 of a scene transform: uniform scale, rotations about x, y, z (degrees, in that
    order), then translation."""
    s = float(t.get("scale", 1.0))
    rx, ry, rz = (math.radians(a) for a in t.get("rotate_deg", [0, 0, 0]))

    def rot(axis, ang):
        c, s_ = math.cos(ang), math.sin(ang)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m = np.eye(3)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s_, s_, c
        return m

    m = np.eye(4)
    m[:3, :3] = rot(2, rz) @ rot(1, ry) @ rot(0, rx) * s
    m[:3, 3] = t.get("translate", [0, 0, 0])
    return m


def _apply(m, pts):
    return pts @ m[:3, :3].T + m[:3, 3]


class RefScene:
    """tubes (list of Tube), triangles (n, 3, 3) in metres, tri_object (n,) object index,
    materials (name -> dict), object_material (list of names), camera dict (metres)."""

    def __init__(self, tubes, triangles, tri_object=None, materials=None, object_material=None,
                 camera=None, chord_tol=0.0, object_chord=None):
        self.tubes = list(tubes)
        self.triangles = np.asarray(triangles, float).reshape(-1, 3, 3)
        self.tri_object = (np.zeros(len(self.triangles), int) if tri_object is None
                           else np.asarray(tri_object))
        self.materials = materials or {}
        self.object_material = object_material or []
        self.camera = camera
        self.chord_tol = chord_tol  # largest distance of the mesh from the true surface
        self.object_chord = list(object_chord or [chord_tol] * (int(self.tri_object.max()) + 1
                                                                if len(self.tri_object) else 0))

    def size(self):
        pts = [self.triangles.reshape(-1, 3)] + [np.array([t.A + t.x0 * t.a, t.A + t.x1 * t.a])
                                                 for t in self.tubes]
        pts = np.concatenate(pts)
        return float(np.linalg.norm(pts.max(0) - pts.min(0)))


def object_patches(o, base_dir):
    """Homogeneous control points of a bpt/quad/box object (file units, before its transform)."""
    if "bpt" in o:
        return tessellate.read_bpt(os.path.join(base_dir, o["bpt"]))
    if "quad" in o:
        return [tessellate.quad_patch(o["quad"])]
    if "box" in o:
        return tessellate.box_patches(o["box"]["min"], o["box"]["max"])
    raise ValueError(f"object has no patch geometry: {sorted(o)}")


def from_dict(d, base_dir=".", rel_tol=1e-5):
    """A RefScene from a scene dict; every object tessellated with chord error <= rel_tol times
    the object's size."""
    unit = UNITS[d.get("units", "m")]
    tubes = [t for rig in d.get("lamps", []) for t in rig_tubes(rig, unit)]
    tris, owner, mats, chords, worst = [], [], [], [], 0.0
    for i, o in enumerate(d.get("objects", [])):
        m = np.diag([unit] * 3 + [1.0]) @ transform_matrix(o.get("transform", {}))
        scale = unit * float(o.get("transform", {}).get("scale", 1.0))
        if "cad" in o:
            path = os.path.join(base_dir, o["cad"])
            t, tol = tessellate.cad_triangles(path, rel_tol, o.get("faces"))
            t = _apply(m, t)
        else:
            patches = object_patches(o, base_dir)
            pts = np.concatenate([p[..., :3].reshape(-1, 3) / p[..., 3:].reshape(-1, 1)
                                  for p in patches])
            tol = rel_tol * float(np.ptp(pts, axis=0).max())
            parts = [tessellate.patch_triangles(p, tol) for p in patches]
            t = _apply(m, np.concatenate([q[0] for q in parts]))
            tol = max(q[1] for q in parts)
        worst = max(worst, tol * scale)
        chords.append(tol * scale)
        tris.append(t)
        owner.append(np.full(len(t), i))
        mats.append(o.get("material"))
    cam = None
    if d.get("camera"):
        c = d["camera"]
        cam = dict(c)
        cam["eye"] = np.asarray(c["eye"], float) * unit
        cam["target"] = np.asarray(c["target"], float) * unit
    return RefScene(tubes, np.concatenate(tris) if tris else np.zeros((0, 3, 3)),
                    np.concatenate(owner) if owner else np.zeros(0, int),
                    d.get("materials", {}), mats, cam, worst, chords)


def load(path, rel_tol=1e-5):
    with open(path) as f:
        d = json.load(f)
    return from_dict(d, os.path.dirname(os.path.abspath(path)), rel_tol)
