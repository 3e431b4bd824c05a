"""Fine triangle meshes of a scene's surfaces, for the reference's visibility tests.

Bezier patches (``bpt``, ``quad``, ``box``) are evaluated here with their own Bernstein basis on a
uniform grid fine enough that the chord error is below a tolerance; ``cad`` files go through
FreeCAD's ``shape.tessellate(tol)``, which respects the faces' trims. No code is shared with the
renderer, which never tessellates (it clips the exact patches, paper sec. 3 and 5).
"""
import math
import os

import numpy as np


def bernstein(n, t):
    """B_{k,n}(t) for k = 0..n: shape (len(t), n+1), from the binomial formula."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    k = np.arange(n + 1)[None, :]
    binom = np.array([math.comb(n, i) for i in range(n + 1)], dtype=np.float64)[None, :]
    return binom * t ** k * (1.0 - t) ** (n - k)


def evaluate_grid(cp, mu, mv):
    """Points of the rational patch cp (du+1, dv+1, 4) (homogeneous) at (i/mu, j/mv):
    an array (mu+1, mv+1, 3)."""
    cp = np.asarray(cp, dtype=np.float64)
    bu = bernstein(cp.shape[0] - 1, np.linspace(0.0, 1.0, mu + 1))
    bv = bernstein(cp.shape[1] - 1, np.linspace(0.0, 1.0, mv + 1))
    h = np.einsum("ai,bj,ijc->abc", bu, bv, cp)
    return h[..., :3] / h[..., 3:4]


def grid_size(cp, tol):
    """Grid steps (mu, mv) whose chord error stays below tol, and that error's bound (from the
    control net: |S_uu| <= du (du-1) max|second difference|, plus the twist of bilinear cells)."""
    cp = np.asarray(cp, dtype=np.float64)
    e = cp[..., :3] / cp[..., 3:4]
    du, dv = cp.shape[0] - 1, cp.shape[1] - 1
    w = cp[..., 3]
    # a rational patch bends more where the weights vary: widen the bound by the weight ratio
    ratio = float(w.max() / w.min())

    def second(axis, d):
        if d < 2:
            return 0.0
        diff = np.diff(e, n=2, axis=axis)
        return d * (d - 1) * float(np.linalg.norm(diff, axis=-1).max()) * ratio ** 2

    twist = du * dv * float(np.linalg.norm(
        e[1:, 1:] - e[1:, :-1] - e[:-1, 1:] + e[:-1, :-1], axis=-1).max()) * ratio ** 2
    mu = math.ceil(math.sqrt(second(0, du) / (8 * tol) + twist / (4 * tol)))
    mv = math.ceil(math.sqrt(second(1, dv) / (8 * tol) + twist / (4 * tol)))
    mu, mv = int(min(max(mu, 1), 512)), int(min(max(mv, 1), 512))
    bound = second(0, du) / (8 * mu * mu) + second(1, dv) / (8 * mv * mv) + twist / (4 * mu * mv)
    return mu, mv, bound


def grid_triangles(pts):
    """Two triangles per grid cell of points (mu+1, mv+1, 3): array (2 mu mv, 3, 3)."""
    a, b = pts[:-1, :-1], pts[1:, :-1]
    c, d = pts[1:, 1:], pts[:-1, 1:]
    t1 = np.stack([a, b, c], axis=-2).reshape(-1, 3, 3)
    t2 = np.stack([a, c, d], axis=-2).reshape(-1, 3, 3)
    return np.concatenate([t1, t2])


def patch_triangles(cp, tol):
    """Triangles of patch cp with chord error below tol, and the error bound."""
    mu, mv, bound = grid_size(cp, tol)
    return grid_triangles(evaluate_grid(cp, mu, mv)), bound


def read_bpt(path):
    """Homogeneous control-point arrays of a .bpt file (count; per patch 'du dv' and the
    (du+1)(dv+1) points, j fastest), weights 1."""
    with open(path) as f:
        tok = f.read().split()
    pos = 1
    patches = []
    for _ in range(int(tok[0])):
        du, dv = int(tok[pos]), int(tok[pos + 1])
        pos += 2
        n = (du + 1) * (dv + 1)
        xyz = np.array(tok[pos:pos + 3 * n], dtype=np.float64).reshape(du + 1, dv + 1, 3)
        pos += 3 * n
        patches.append(np.concatenate([xyz, np.ones((du + 1, dv + 1, 1))], axis=-1))
    return patches


def quad_patch(corners):
    """The bilinear patch through four corners given in order around it."""
    q = np.asarray(corners, dtype=np.float64)
    cp = np.array([[q[0], q[3]], [q[1], q[2]]])
    return np.concatenate([cp, np.ones((2, 2, 1))], axis=-1)


def box_patches(lo, hi):
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    faces = [[(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)],
             [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)],
             [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],
             [(x0, y1, z0), (x0, y1, z1), (x1, y1, z1), (x1, y1, z0)],
             [(x0, y0, z0), (x0, y0, z1), (x0, y1, z1), (x0, y1, z0)],
             [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)]]
    return [quad_patch(f) for f in faces]


def cad_triangles(path, rel_tol, faces=None):
    """Triangles of a CAD file's faces from FreeCAD's mesher (trims respected), in file units,
    with chord tolerance rel_tol times the shape's diagonal; returns (triangles, tolerance)."""
    import FreeCAD  # noqa: F401  (must come before Part)
    import Part

    ext = os.path.splitext(path)[1].lower()
    if ext == ".fcstd":
        doc = FreeCAD.openDocument(path)
        shapes = [o.Shape for o in doc.Objects if hasattr(o, "Shape") and not o.Shape.isNull()]
        shape = Part.makeCompound(shapes)
    else:
        shape = Part.read(path)
    tol = rel_tol * shape.BoundBox.DiagonalLength
    chosen = shape.Faces if faces is None else [shape.Faces[i] for i in faces]
    out = []
    for face in chosen:
        pts, tris = face.tessellate(tol)
        if not tris:
            continue
        p = np.array([[v.x, v.y, v.z] for v in pts])
        out.append(p[np.array(tris)])
    return (np.concatenate(out) if out else np.zeros((0, 3, 3))), tol
