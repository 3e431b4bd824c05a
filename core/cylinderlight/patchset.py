"""The scene's geometry as the C library reads it: trimmed rational Bezier patches in flat arrays.

A ``PatchSet`` holds n patches of any degrees (du, dv):
- ``degree``: int32 (n, 2); ``cp_offset``: int64 (n,), index of each patch's first control point;
- ``cp``: float64 (ncp, 4) homogeneous control points (w x, w y, w z, w), P[i][j] of patch p at row
  ``cp_offset[p] + i*(dv+1) + j`` (i along u, j along v);
- ``domain``: float64 (n, 4) ``u0, u1, v0, v1``, the patch's sub-range of its face's parameters;
- trims, per face: ``face`` int32 (n,) (-1 untrimmed), ``face_loop_offset`` int32 (nfaces+1),
  ``loop_vertex_offset`` int32 (nloops+1), ``loop_uv`` float64 (nv, 2): closed polylines in the face's
  (u, v), a point on the face when inside an odd number of its face's loops;
- ``material``: int32 (n,) index into the scene's materials; ``object_index`` int32 (n,) the scene
  object each patch came from, and ``face_name`` a label per face for error messages;
- ``source_face``: int32 (n,) the index of each patch's face in its source model (a CAD shape's
  ``Faces``, trimmed or not), -1 when it has none (bpt, quad, box).
"""
import numpy as np


class PatchSet:
    def __init__(self, degree, cp_offset, cp, domain=None, face=None, face_loop_offset=None,
                 loop_vertex_offset=None, loop_uv=None, material=None, object_index=None,
                 face_name=None, source_face=None):
        n = len(degree)
        self.degree = np.ascontiguousarray(np.reshape(degree, (n, 2)), dtype=np.int32)
        self.cp_offset = np.ascontiguousarray(cp_offset, dtype=np.int64).reshape(n)
        self.cp = np.ascontiguousarray(cp, dtype=np.float64).reshape(-1, 4)
        self.domain = (np.tile([0.0, 1.0, 0.0, 1.0], (n, 1)) if domain is None
                       else np.ascontiguousarray(domain, dtype=np.float64).reshape(n, 4))
        self.face = (np.full(n, -1, np.int32) if face is None
                     else np.ascontiguousarray(face, dtype=np.int32).reshape(n))
        self.face_loop_offset = np.ascontiguousarray(
            [0] if face_loop_offset is None else face_loop_offset, dtype=np.int32)
        self.loop_vertex_offset = np.ascontiguousarray(
            [0] if loop_vertex_offset is None else loop_vertex_offset, dtype=np.int32)
        self.loop_uv = np.ascontiguousarray(
            np.zeros((0, 2)) if loop_uv is None else loop_uv, dtype=np.float64).reshape(-1, 2)
        self.material = (np.zeros(n, np.int32) if material is None
                         else np.ascontiguousarray(material, dtype=np.int32).reshape(n))
        self.object_index = (np.zeros(n, np.int32) if object_index is None
                             else np.ascontiguousarray(object_index, dtype=np.int32).reshape(n))
        self.face_name = list(face_name) if face_name is not None else []
        self.source_face = (np.full(n, -1, np.int32) if source_face is None
                            else np.ascontiguousarray(source_face, dtype=np.int32).reshape(n))

    @property
    def n(self):
        return len(self.degree)

    @property
    def nfaces(self):
        return len(self.face_loop_offset) - 1

    def control_points(self, p):
        """Homogeneous control points of patch p as an array (du+1, dv+1, 4) (a view)."""
        du, dv = self.degree[p]
        o = self.cp_offset[p]
        return self.cp[o:o + (du + 1) * (dv + 1)].reshape(du + 1, dv + 1, 4)

    def loops_of_face(self, f):
        """The trim loops of face f, each an (m, 2) array of (u, v) vertices."""
        a, b = self.face_loop_offset[f], self.face_loop_offset[f + 1]
        return [self.loop_uv[self.loop_vertex_offset[k]:self.loop_vertex_offset[k + 1]]
                for k in range(a, b)]

    @staticmethod
    def from_patches(patches, material=0, object_index=0):
        """From a list of homogeneous control-point arrays (du+1, dv+1, 4), untrimmed."""
        degree, offset, cps, o = [], [], [], 0
        for p in patches:
            p = np.asarray(p, dtype=np.float64)
            degree.append((p.shape[0] - 1, p.shape[1] - 1))
            offset.append(o)
            cps.append(p.reshape(-1, 4))
            o += p.shape[0] * p.shape[1]
        n = len(patches)
        return PatchSet(np.reshape(degree, (n, 2)), offset,
                        np.concatenate(cps) if cps else np.zeros((0, 4)),
                        material=np.full(n, material), object_index=np.full(n, object_index))

    @staticmethod
    def concat(sets):
        """One PatchSet from several (patch, face and loop indices renumbered)."""
        sets = [s for s in sets if s.n or s.nfaces]
        if not sets:
            return PatchSet(np.zeros((0, 2)), [], np.zeros((0, 4)))
        cp_base = np.cumsum([0] + [len(s.cp) for s in sets])
        face_base = np.cumsum([0] + [s.nfaces for s in sets])
        loop_base = np.cumsum([0] + [len(s.loop_vertex_offset) - 1 for s in sets])
        vert_base = np.cumsum([0] + [len(s.loop_uv) for s in sets])
        face = np.concatenate([np.where(s.face >= 0, s.face + face_base[k], -1)
                               for k, s in enumerate(sets)])
        flo = np.concatenate([[0]] + [s.face_loop_offset[1:] + loop_base[k]
                                      for k, s in enumerate(sets)])
        lvo = np.concatenate([[0]] + [s.loop_vertex_offset[1:] + vert_base[k]
                                      for k, s in enumerate(sets)])
        names = []
        for s in sets:
            names += s.face_name + [""] * (s.nfaces - len(s.face_name))
        return PatchSet(np.concatenate([s.degree for s in sets]),
                        np.concatenate([s.cp_offset + cp_base[k] for k, s in enumerate(sets)]),
                        np.concatenate([s.cp for s in sets]),
                        np.concatenate([s.domain for s in sets]), face, flo, lvo,
                        np.concatenate([s.loop_uv for s in sets]),
                        np.concatenate([s.material for s in sets]),
                        np.concatenate([s.object_index for s in sets]), names,
                        np.concatenate([s.source_face for s in sets]))

    def transformed(self, matrix):
        """A copy with every control point mapped by the 4x4 affine matrix (homogeneous, exact)."""
        m = np.asarray(matrix, dtype=np.float64)
        cp = self.cp.copy()
        cp[:, :3] = self.cp[:, :3] @ m[:3, :3].T + self.cp[:, 3:4] * m[:3, 3]
        out = PatchSet(self.degree, self.cp_offset, cp, self.domain, self.face,
                       self.face_loop_offset, self.loop_vertex_offset, self.loop_uv, self.material,
                       self.object_index, self.face_name, self.source_face)
        return out

    @property
    def surface_face(self):
        """Each patch's surface: its face in the source model (a CAD model's patches of one face
        join smoothly inside it), or the patch itself in a Bezier model (whose seams between
        patches are what a surfacer inspects); int (n,)."""
        return np.where(self.source_face >= 0, self.source_face, np.arange(self.n))

    def bounds(self):
        """Axis-aligned bounds (lo, hi) of the Euclidean control points."""
        if not len(self.cp):
            return np.zeros(3), np.zeros(3)
        e = self.cp[:, :3] / self.cp[:, 3:4]
        return e.min(axis=0), e.max(axis=0)
