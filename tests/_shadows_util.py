"""Independent references for the shadow tests: patches read and tessellated here with numpy,
rigs built directly as C structs, and brute-force visibility by ray casting (Moller-Trumbore) from
a point to dense samples along a tube's axis against the triangles."""
import json
import math
import os

import numpy as np

from cylinderlight import _clib
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet

from _paths import SHARED


# ----------------------------------------------------------------------------------------------
# geometry
def read_bpt(path, scale=1.0):
    """Homogeneous control nets (du+1, dv+1, 4) of a .bpt file."""
    tok = open(path).read().split()
    k, n = 1, int(tok[0])
    nets = []
    for _ in range(n):
        du, dv = int(tok[k]), int(tok[k + 1])
        k += 2
        m = (du + 1) * (dv + 1)
        xyz = np.array(tok[k:k + 3 * m], dtype=float).reshape(du + 1, dv + 1, 3) * scale
        k += 3 * m
        nets.append(np.concatenate([xyz, np.ones((du + 1, dv + 1, 1))], axis=2))
    return nets


def quad_net(c):
    """Bilinear patch over the corners in order around it: P[0][0]=c0, P[1][0]=c1, P[1][1]=c2."""
    c = np.asarray(c, float)
    xyz = np.array([[c[0], c[3]], [c[1], c[2]]])
    return np.concatenate([xyz, np.ones((2, 2, 1))], axis=2)


def quadric_net(ax, ay):
    """The biquadratic patch z = ax x^2 + ay y^2 over [-1, 1]^2, exactly (the Bernstein coefficients
    of x^2 over [-1, 1] are 1, -1, 1)."""
    b = np.array([1.0, -1.0, 1.0])
    z = ax * b[:, None] + ay * b[None, :]
    x, y = np.meshgrid([-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0], indexing="ij")
    return np.stack([x, y, z, np.ones_like(z)], axis=2)


def trough_net():
    """The parabolic trough z = y^2 over [-2, 2] x [-1, 1], exactly (linear along x, quadratic
    across)."""
    net = np.zeros((2, 3, 4))
    for i, x in enumerate((-2.0, 2.0)):
        for j, (y, z) in enumerate(((-1, 1), (0, -1), (1, 1))):  # control points of z = y^2
            net[i, j] = (x, y, z, 1.0)
    return net


def box_nets(lo, hi):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = lambda i, j, k: [(x0, x1)[i], (y0, y1)[j], (z0, z1)[k]]  # noqa: E731
    faces = [(v(0, 0, 0), v(0, 1, 0), v(1, 1, 0), v(1, 0, 0)),
             (v(0, 0, 1), v(1, 0, 1), v(1, 1, 1), v(0, 1, 1)),
             (v(0, 0, 0), v(1, 0, 0), v(1, 0, 1), v(0, 0, 1)),
             (v(0, 1, 0), v(0, 1, 1), v(1, 1, 1), v(1, 1, 0)),
             (v(0, 0, 0), v(0, 0, 1), v(0, 1, 1), v(0, 1, 0)),
             (v(1, 0, 0), v(1, 1, 0), v(1, 1, 1), v(1, 0, 1))]
    return [quad_net(f) for f in faces]


def scene_nets(name):
    """Patches of a shared scene's bpt/quad/box objects (not its CAD ones), in object order."""
    path = os.path.join(SHARED, "scenes", name + ".json")
    d = json.load(open(path))
    nets = []
    for o in d["objects"]:
        if "bpt" in o:
            s = o.get("transform", {}).get("scale", 1.0)
            nets += read_bpt(os.path.join(os.path.dirname(path), o["bpt"]), s)
        elif "quad" in o:
            nets.append(quad_net(o["quad"]))
        elif "box" in o:
            nets += box_nets(o["box"]["min"], o["box"]["max"])
    return nets, d


def cscene_of(nets, **trims):
    return CScene(PatchSet.from_patches(nets) if not trims else PatchSet(**trims))


def _bernstein(n, t):
    k = np.arange(n + 1)
    return np.array([math.comb(n, i) for i in k]) * t[:, None] ** k * (1 - t[:, None]) ** (n - k)


def eval_net(net, s, t):
    """Points of the rational patch on the grid s x t: (len(s), len(t), 3)."""
    du, dv = net.shape[0] - 1, net.shape[1] - 1
    h = np.einsum("ai,bj,ijc->abc", _bernstein(du, np.asarray(s, float)),
                  _bernstein(dv, np.asarray(t, float)), net)
    return h[..., :3] / h[..., 3:4]


def tessellate(nets, n=48):
    """Triangles (m, 3, 3) of every patch on an n x n parameter grid (degree-1 patches: 1 x 1)."""
    tris = []
    for net in nets:
        k = 1 if net.shape[0] == 2 and net.shape[1] == 2 else n
        g = eval_net(net, np.linspace(0, 1, k + 1), np.linspace(0, 1, k + 1))
        a, b, c, d = g[:-1, :-1], g[1:, :-1], g[1:, 1:], g[:-1, 1:]
        tris.append(np.stack([a, b, c], -2).reshape(-1, 3, 3))
        tris.append(np.stack([a, c, d], -2).reshape(-1, 3, 3))
    return np.concatenate(tris)


# ----------------------------------------------------------------------------------------------
# rigs
class RigStruct:
    """A _clib.Rig with its arrays kept alive (built from a scene file's lamps entry)."""

    def __init__(self, origin, axis, across, row_offsets, tube_x0, tube_x1, radius=0.013):
        self.origin, self.axis, self.across = (np.array(v, float) for v in (origin, axis, across))
        self.normal = np.cross(self.axis, self.across)
        self.row_offsets = _clib.f64(row_offsets)
        self.x0, self.x1 = _clib.f64(tube_x0), _clib.f64(tube_x1)
        self.struct = _clib.Rig(
            origin=_clib.vec3(self.origin), axis=_clib.vec3(self.axis),
            across=_clib.vec3(self.across), normal=_clib.vec3(self.normal), kind=0,
            radius=radius, luminance=1.0, nrows=len(self.row_offsets),
            row_offset=_clib.ptr(self.row_offsets), ntubes=len(self.x0),
            tube_x0=_clib.ptr(self.x0), tube_x1=_clib.ptr(self.x1))

    @staticmethod
    def from_scene(lamp):
        f = lamp["frame"]
        offs = lamp.get("row_offsets") or [k * lamp["row_pitch"] for k in range(lamp["rows"])]
        L, g = lamp["tube_length"], lamp.get("tube_gap", 0.0)
        x0 = [k * (L + g) for k in range(lamp["tubes_per_row"])]
        return RigStruct(f["origin"], f["axis"], f["across"], offs, x0, [x + L for x in x0],
                         lamp["diameter"] / 2)

    def axis_point(self, row, x):
        return self.origin + self.row_offsets[row] * self.across + np.outer(x, self.axis)


# ----------------------------------------------------------------------------------------------
# brute force
def ray_blocked(P, T, tris, t_min=1e-9):
    """For each target T[k]: does the segment P -> T[k] (t in (t_min, 1)) meet a triangle?"""
    blocked = np.zeros(len(T), bool)
    if len(tris) == 0:
        return blocked
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    s = P - v0
    for k0 in range(0, len(T), 256):
        D = T[k0:k0 + 256] - P                       # (r, 3)
        p = np.cross(D[:, None, :], e2[None])        # (r, m, 3)
        det = np.einsum("rmc,mc->rm", p, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            u = np.einsum("rmc,mc->rm", p, s) * inv
            q = np.cross(s, e1)                      # (m, 3)
            v = np.einsum("rc,mc->rm", D, q) * inv
            t = np.einsum("mc,mc->m", e2, q)[None] * inv
        hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min) & (t < 1) & (det != 0)
        blocked[k0:k0 + 256] = hit.any(axis=1)
    return blocked


def relevant_triangles(P, A, B, tris):
    """The triangles that can meet the triangle P, A, B: both sides of its plane and not wholly
    outside one of its edges' half-planes (a cheap filter; the rays decide)."""
    n = np.cross(A - P, B - P)
    d = (tris - P) @ n
    keep = (d.min(axis=1) <= 0) & (d.max(axis=1) >= 0)
    for a, b, c in ((P, A, B), (A, B, P), (B, P, A)):
        out = np.cross(n, b - a)                      # in the plane, normal to the edge a-b
        if out @ (c - a) < 0:
            out = -out
        keep &= ((tris - a) @ out).max(axis=1) >= 0
    return tris[keep]


def brute_visible(P, N, rig, row, tris, samples=2000, t_min=1e-9):
    """Sample abscissae x along the row's tubes and their visibility from P (in front of N too)."""
    span = rig.x1[-1] - rig.x0[0]
    xs = np.concatenate([np.linspace(a, b, max(2, int(samples * (b - a) / span)))
                         for a, b in zip(rig.x0, rig.x1)])
    T = rig.axis_point(row, xs)
    front = (T - P) @ N > 0
    A, B = rig.axis_point(row, [rig.x0[0], rig.x1[-1]])
    blocked = ray_blocked(P, T, relevant_triangles(P, A, B, tris), t_min)
    return xs, front & ~blocked


def inside(xs, ivs):
    m = np.zeros(len(xs), bool)
    for a, b in ivs:
        m |= (xs >= a) & (xs <= b)
    return m


def mismatch_distance(xs, vis, ivs):
    """Where the intervals and the rays disagree, the largest distance from such a sample to the
    nearest change of visibility (an interval end, or a step between two samples of the rays): a
    correct answer disagrees only next to its ends or the rays' steps, within the sampling."""
    bad = inside(xs, ivs) != vis
    if not bad.any():
        return 0.0
    steps = 0.5 * (xs[1:] + xs[:-1])[vis[1:] != vis[:-1]]
    ends = np.concatenate([np.ravel(ivs), steps])
    if len(ends) == 0:
        return np.inf
    return float(np.max(np.min(np.abs(xs[bad][:, None] - ends[None]), axis=1)))


def round_bar_nets(xc, zc, R, y0=-1.0, y1=1.0):
    """A horizontal circular cylinder along y (y in [y0, y1]) as 4 exact rational patches of
    degree (2, 1): quarter circles (weights 1, sqrt(2)/2, 1) swept along y."""
    nets = []
    for q in range(4):
        a = q * math.pi / 2
        ctrl = [(math.cos(a), math.sin(a)), (math.cos(a) + math.cos(a + math.pi / 2),
                                             math.sin(a) + math.sin(a + math.pi / 2)),
                (math.cos(a + math.pi / 2), math.sin(a + math.pi / 2))]
        net = np.zeros((3, 2, 4))
        for i, ((cx, cz), w) in enumerate(zip(ctrl, (1.0, math.sqrt(0.5), 1.0))):
            for j, y in enumerate((y0, y1)):
                net[i, j] = (w * (xc + R * cx), w * y, w * (zc + R * cz), w)
        nets.append(net)
    return nets


def bar_silhouette(P, xc, zc, R, y0=-1.0, y1=1.0):
    """Two triangles spanning the two silhouette lines, seen from P, of the bar of
    round_bar_nets: the planes through P tangent to the bar touch it along generators at angles
    phi -+ asin(R / D) about P in the xz-plane, so from P the quad between them hides exactly
    what the bar hides (an exact occluder for tests/reference, whose mesh would not be)."""
    dx, dz = xc - P[0], zc - P[2]
    D = math.hypot(dx, dz)
    phi, alpha, L = math.atan2(dz, dx), math.asin(R / D), math.sqrt(D * D - R * R)
    (xa, za), (xb, zb) = [(P[0] + L * math.cos(phi + s * alpha),
                           P[2] + L * math.sin(phi + s * alpha)) for s in (-1, 1)]
    c = [[xa, y0, za], [xb, y0, zb], [xb, y1, zb], [xa, y1, za]]
    return np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]], float)


def turned_bar(P, centre, R, psi, half=1.5):
    """The bar of round_bar_nets (radius R, length 2 half) through `centre` along the horizontal
    direction (cos psi, sin psi, 0): its nets and bar_silhouette's triangles seen from P."""
    c, s = math.cos(psi - math.pi / 2), math.sin(psi - math.pi / 2)
    M = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # world = M @ bar frame + centre
    Pf = M.T @ (np.asarray(P, float) - centre)
    nets = []
    for net in round_bar_nets(0.0, 0.0, R, -half, half):
        w = net[..., 3:4]
        out = net.copy()
        out[..., :3] = ((net[..., :3] / w) @ M.T + centre) * w
        nets.append(out)
    return nets, bar_silhouette(Pf, 0.0, 0.0, R, -half, half) @ M.T + centre
