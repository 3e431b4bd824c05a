"""Closed forms the quadrature (and the renderer) can be checked against.

- Lambert's polygon formula (the paper's eq. (1)): E = L/2 * sum_i beta_i cos(delta_i), written as
  E = L/2 * N . sum_i beta_i u_i (u_i the unit normal of the triangle P, Q_i, Q_i+1, beta_i the
  angle that edge subtends at P), after clipping the polygon at P's tangent plane.
- The infinitely long tube: in the cross-section, the light from an infinite Lambertian cylinder is
  pi L / 2 * integral of cos(alpha) d(alpha) over the directions alpha (from N) that see it, and the
  cylinder subtends +-asin(r/D) about its centre: E = pi L r h / D^2 when it lies wholly above the
  tangent plane (h = N . (centre - P), D the distance to the axis), and
  pi L / 2 * (1 - sin(alpha_lo)) when the tangent plane cuts it.
- Specular moments of the normalised Phong lobe (n+1)/(2 pi) cos^n(theta) (SCENE_FORMAT.md) over
  the same tube: n = 0 is L/(2 pi) times its solid angle 4 asin(r/D); n = 1 is E_R / pi, the
  illuminance on a receiver facing the mirror direction R (Arvo's first axial moment).
"""
import math

import numpy as np


def clip_polygon(poly, P, N):
    """The part of polygon `poly` (m, 3) with N . (Q - P) >= 0 (one Sutherland-Hodgman pass)."""
    poly = np.asarray(poly, float)
    s = (poly - P) @ N
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if s[i] >= 0:
            out.append(poly[i])
        if (s[i] >= 0) != (s[j] >= 0):
            t = s[i] / (s[i] - s[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 3)


def lambert_polygon_illuminance(P, N, poly, L):
    """Illuminance (lux) at P (normal N) from a planar Lambertian polygon of luminance L whose
    emitting side faces P, clipped at P's tangent plane (eq. (1))."""
    P, N = np.asarray(P, float), np.asarray(N, float)
    q = clip_polygon(poly, P, N)
    if len(q) < 3:
        return 0.0
    v = q - P
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    total = np.zeros(3)
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        c = np.cross(a, b)
        sn = np.linalg.norm(c)
        if sn > 0:
            total += math.atan2(sn, float(a @ b)) * c / sn
    return abs(float(L / 2 * (N @ total)))


def _cross_section(P, N, centre, axis):
    """Distance D from P to the tube axis and the angle of the axis direction from N, in the plane
    perpendicular to the axis (N must be perpendicular to the axis)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    if abs(float(np.asarray(N) @ axis)) > 1e-12:
        raise ValueError("the long-tube formula needs N perpendicular to the tube axis")
    d = np.asarray(centre, float) - np.asarray(P, float)
    d -= (d @ axis) * axis
    D = float(np.linalg.norm(d))
    return D, math.acos(max(-1.0, min(1.0, float(d @ N) / D)))


def long_tube_illuminance(P, N, centre, axis, r, L):
    """Illuminance at P (normal N perpendicular to the axis) from an infinitely long Lambertian
    cylinder through `centre` along `axis`, clipped at P's tangent plane."""
    D, theta0 = _cross_section(P, N, centre, axis)
    g = math.asin(r / D)
    lo, hi = theta0 - g, min(theta0 + g, math.pi / 2)
    if lo >= math.pi / 2:
        return 0.0
    lo = max(lo, -math.pi / 2)
    return math.pi * L / 2 * (math.sin(hi) - math.sin(lo))


def long_tube_specular_n0(P, centre, axis, r, L):
    """Normalised lobe with n = 0 (a uniform hemisphere about R that holds the whole tube):
    L / (2 pi) times the solid angle 4 asin(r / D) of the infinite cylinder."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    d = np.asarray(centre, float) - np.asarray(P, float)
    D = float(np.linalg.norm(d - (d @ axis) * axis))
    return L / (2 * math.pi) * 4 * math.asin(r / D)


def long_tube_specular_n1(P, R, centre, axis, r, L):
    """Normalised lobe with n = 1: (2 / 2 pi) * integral of L cos(theta_R) dOmega = E_R / pi."""
    return long_tube_illuminance(P, R, centre, axis, r, L) / math.pi
