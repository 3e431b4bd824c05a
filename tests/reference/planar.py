"""Independent references for planar and linear sources, and one tube on its own (no code shared
with core/clib/diffuse.c).

Everything here integrates the definition of illuminance numerically,

    E = L * integral over the emitting surface of cos(theta_P) cos(theta_Q) / rho^2 dA,

over the part of the surface in front of P's tangent plane (theta_P < 90 deg) and facing P
(theta_Q < 90 deg), with Gauss-Legendre rules on panels placed at every kink of the integration
domain, so the rules converge exponentially; each function also returns its own error estimate
(the change from a lower-order rule).
"""
import numpy as np

from .cylinder import tube_integral
from .scene import Tube


def _gl(n):
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


# --- planar sources ------------------------------------------------------------------------------

def _clip_convex_2d(poly, h):
    """Clip a convex polygon in the (s, t) plane to h(s, t) > 0 (h affine)."""
    out = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        ha, hb = h(a), h(b)
        if ha > 0:
            out.append(a)
        if (ha > 0) != (hb > 0):
            s = ha / (ha - hb)
            out.append((a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])))
    return out


def _triangle_rule(tri, f, n):
    """Duffy-collapsed tensor Gauss rule over a triangle in the (s, t) plane."""
    A, B, C = (np.asarray(p, dtype=np.float64) for p in tri)
    x, w = _gl(n)
    u, v = np.meshgrid(x, x, indexing="ij")
    wu, wv = np.meshgrid(w, w, indexing="ij")
    pts = A + u[..., None] * (B - A) + (u * v)[..., None] * (C - B)
    det = abs((B - A)[0] * (C - B)[1] - (B - A)[1] * (C - B)[0])
    return float(np.sum(f(pts[..., 0], pts[..., 1]) * u * det * wu * wv))


def _adaptive_triangle(tri, f, n, atol, depth=0):
    whole = _triangle_rule(tri, f, n)
    A, B, C = (np.asarray(p, dtype=np.float64) for p in tri)
    ab, bc, ca = (A + B) / 2, (B + C) / 2, (C + A) / 2
    subs = [(A, ab, ca), (ab, B, bc), (ca, bc, C), (ab, bc, ca)]
    parts = [_triangle_rule(t, f, n) for t in subs]
    if abs(sum(parts) - whole) <= atol or depth >= 8:
        return sum(parts), abs(sum(parts) - whole)
    total, err = 0.0, 0.0
    for t in subs:
        v, e = _adaptive_triangle(t, f, n, atol / 4, depth + 1)
        total += v
        err += e
    return total, err


def parallelogram_illuminance(corner, e1, e2, src_normal, P, N, L, rtol=1e-12, n=16):
    """E (lux) at P (unit receiver normal N) from the one-sided Lambertian parallelogram
    corner + s e1 + t e2, (s, t) in [0, 1]^2, emitting toward src_normal with luminance L, clipped
    at P's tangent plane. Returns (E, error estimate)."""
    corner, e1, e2, P = (np.asarray(v, dtype=np.float64) for v in (corner, e1, e2, P))
    N, ns = _unit(N), _unit(src_normal)
    d0 = corner - P
    if (P - corner) @ ns <= 0:
        return 0.0, 0.0
    area = np.linalg.norm(np.cross(e1, e2))

    def h(p):
        return N @ (d0 + p[0] * e1 + p[1] * e2)

    poly = _clip_convex_2d([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], h)
    if len(poly) < 3:
        return 0.0, 0.0

    def f(s, t):
        R = d0 + s[..., None] * e1 + t[..., None] * e2
        r2 = np.einsum("...k,...k->...", R, R)
        cos_p = np.maximum(R @ N, 0.0)
        cos_q = np.maximum(-(R @ ns), 0.0)
        return L * cos_p * cos_q / (r2 * r2) * area

    tris = [(poly[0], poly[i], poly[i + 1]) for i in range(1, len(poly) - 1)]
    rough = sum(_triangle_rule(t, f, n) for t in tris)
    total, err = 0.0, 0.0
    for t in tris:
        v, e = _adaptive_triangle(t, f, n, rtol * abs(rough) / len(tris))
        total += v
        err += e
    return total, err


def strip_illuminance(A, axis, r, x0, x1, P, N, L, **kw):
    """The paper's model: the rectangle of width 2r through the axis A + x axis, x in [x0, x1],
    rotated about the axis to face P (sec. 3)."""
    a = _unit(axis)
    A, P = np.asarray(A, dtype=np.float64), np.asarray(P, dtype=np.float64)
    v = P - A
    w = v - (v @ a) * a
    facing = _unit(w)
    e = np.cross(a, facing)
    return parallelogram_illuminance(A + x0 * a - r * e, (x1 - x0) * a, 2 * r * e, facing, P, N,
                                     L, **kw)


# --- the true cylinder --------------------------------------------------------------------------

def cylinder_illuminance(A, axis, r, x0, x1, P, N, L, tol=1e-13):
    """E (lux) at P (unit normal N) from the lateral surface of the Lambertian cylinder of radius r
    around A + x axis, x in [x0, x1] (no end caps): the true-cylinder quadrature of
    ``cylinder.tube_integral`` for one tube with no rig plane. Returns (E, error estimate)."""
    a = _unit(axis)
    A, P = np.asarray(A, dtype=np.float64), np.asarray(P, dtype=np.float64)
    v = P - A
    w = v - (v @ a) * a
    across = _unit(np.cross(a, [1.0, 0, 0]) if abs(a[0]) < 0.9 else np.cross(a, [0, 1.0, 0]))
    towards = _unit(w) if np.linalg.norm(w) > 0 else across
    tube = Tube(A, a, x0, x1, r, L, A - towards, towards, across)
    return tube_integral(P, _unit(N), tube, tol=tol, max_panels=4000)


def _graded(centre, lo, hi, first, ratio=2.0):
    """Break points from `centre` outward (first, first*ratio, ...) inside (lo, hi)."""
    pts = [lo, hi]
    if lo < centre < hi:
        pts.append(centre)
    step = first
    while step < hi - lo:
        for p in (centre - step, centre + step):
            if lo < p < hi:
                pts.append(p)
        step *= ratio
    return np.unique(pts)


def line_illuminance(A, axis, x0, x1, P, N, intensity_per_length, n=40):
    """E (lux) at P from a linear Lambertian source on A + x axis, x in [x0, x1], emitting
    I(alpha) = intensity_per_length * sin(alpha) dx (alpha from the axis), clipped at P's tangent
    plane: 1-D Gauss on panels graded toward the foot of P."""
    a = _unit(axis)
    A, P, N = np.asarray(A, float), np.asarray(P, float), _unit(N)
    xP = (P - A) @ a
    D = np.linalg.norm((P - A) - xP * a)
    br = list(_graded(xP, x0, x1, 0.25 * D))
    na = N @ a
    if na != 0:
        xc = -(N @ (A - P)) / na
        if x0 < xc < x1:
            br.append(xc)
    br = np.unique(br)
    xg, wg = _gl(n)
    xs = (br[:-1, None] + (br[1:] - br[:-1])[:, None] * xg).ravel()
    ws = ((br[1:] - br[:-1])[:, None] * wg).ravel()
    R = A - P + xs[:, None] * a
    r2 = np.einsum("ij,ij->i", R, R)
    cos_p = np.maximum(R @ N, 0.0) / np.sqrt(r2)
    sin_alpha = D / np.sqrt(r2)
    return float(np.sum(intensity_per_length * sin_alpha * cos_p / r2 * ws))
