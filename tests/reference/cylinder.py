"""Brute-force quadrature of the light of true cylinders at a point (the reference).

A tube is the lateral surface Q(x, phi) = A + x a + r (cos phi e1 + sin phi e2), dA = r dx dphi,
Lambertian with luminance L. Seen from P only the arc |phi - phi_P| < acos(r / rho) faces P (rho
the distance from P to the axis); that arc is the outer domain. For each ruling (fixed phi):
- the tangent plane of P keeps a half-line of x (N . (Q - P) is linear in x),
- the mesh hides the intervals found by ``occlusion`` (exact for the mesh),
- what is left is integrated by Gauss-Legendre on pieces graded about the foot of P on the axis (the
  1/|Q-P|^4 peak) and, for the specular term, about where the mirror ray passes the tube.
The outer phi integral is adaptive: panels are bisected until the 8- and 16-point tensor rules agree
to the tolerance, and their difference, summed, is the reported error estimate (an over-estimate:
the 16-point value is returned).

Illuminance (lux): E = L * integral of (N . d)(n_S . -d) / |d|^4 dA, d = Q - P (paper eq. (1) on
the true cylinder). Specular (per unit k0):
S = L * integral of lobe(R . d / |d|) (n_S . -d) / |d|^3 dA,
lobe = (n+1)/(2 pi) cos^n (scene format, normalised) or cos^n (the paper's eq. (7)-(9)).
"""
import math

import numpy as np

from .occlusion import Occluders, hidden_intervals, visible_pieces

_GL = {n: np.polynomial.legendre.leggauss(n) for n in (8, 16)}
_GRADE = np.array([0.0] + [s * 2.0 ** k for k in range(-4, 13) for s in (-1, 1)])


def _gl_nodes(a, b, n):
    """Gauss-Legendre nodes and weights on intervals [a_k, b_k]: arrays (len(a), n)."""
    t, w = _GL[n]
    h = 0.5 * (np.asarray(b) - np.asarray(a))[:, None]
    return 0.5 * (np.asarray(a) + np.asarray(b))[:, None] + h * t[None], h * w[None]


class _Lobe:
    """The Phong lobe about the mirror direction R with exponent n."""

    def __init__(self, R, n, normalised):
        self.R = np.asarray(R, float) / np.linalg.norm(R)
        self.n = float(n)
        self.scale = (self.n + 1) / (2 * math.pi) if normalised else 1.0

    def __call__(self, c):
        c = np.clip(c, 0.0, 1.0)
        with np.errstate(divide="ignore"):
            return self.scale * np.where(c > 0, np.exp(self.n * np.log(np.where(c > 0, c, 1))),
                                         0.0)

    def width(self):
        """Angular width of the lobe (radians): where cos^n falls to exp(-1/2)."""
        return min(1.0, 1.0 / math.sqrt(self.n + 1.0))


def _mirror_target(P, lobe, tube):
    """(x, phi) on the tube where the mirror ray hits it, or passes the axis closest."""
    R = lobe.R
    w0 = P - tube.A
    o = np.array([w0 @ tube.e1, w0 @ tube.e2])
    d = np.array([R @ tube.e1, R @ tube.e2])
    dd = float(d @ d)
    b = float(R @ tube.a)
    if dd > 1e-24:
        t = -float(o @ d) / dd
        disc = float((o @ d) ** 2 - dd * (o @ o - tube.r ** 2))
        if disc >= 0:
            t = (-float(o @ d) - math.sqrt(disc)) / dd
    else:
        t = 0.0
    t = max(t, 0.0)
    q = o + t * d
    return float(w0 @ tube.a) + t * b, math.atan2(q[1], q[0]), t


def tube_integral(P, N, tube, view=None, lobe=None, tol=1e-7, max_panels=400):
    """(value, error estimate) at P (unit normal N) from one tube: illuminance (lux) when lobe
    is None, else the specular integral per unit k0 (cd/m^2). view: the occluders seen from P
    (``Occluders.at``), or None for no shadows."""
    P, N = np.asarray(P, float), np.asarray(N, float)
    if (P - tube.plane_origin) @ tube.plane_normal <= 0:
        return 0.0, 0.0  # behind the rig's C-plane: the scene format gives it no light
    p = P - tube.A
    xp, pu, pw = float(p @ tube.a), float(p @ tube.e1), float(p @ tube.e2)
    rho = math.hypot(pu, pw)
    r, L = tube.r, tube.L
    if rho <= r * (1 + 1e-12):
        return 0.0, 0.0
    phip = math.atan2(pw, pu)
    gam = math.acos(r / rho)
    Na, N1, N2 = float(N @ tube.a), float(N @ tube.e1), float(N @ tube.e2)
    c0 = float(N @ (tube.A - P))
    # the whole tube below the tangent plane: nothing (max of N.(Q-P) over the cylinder)
    if c0 + max(Na * tube.x0, Na * tube.x1) + r * math.hypot(N1, N2) <= 0:
        return 0.0, 0.0
    # graded about the foot of P at the scales of the axis' distance and of the surface's (the peak
    # of 1/|Q-P|^4 on the rulings nearest P is as narrow as P is close to the tube)
    xbreak = np.concatenate([xp + rho * _GRADE, xp + (rho - r) * _GRADE])
    phibreak = [phip - gam, phip + gam]
    # where the tangent plane's cut through a ruling crosses a tube end, the phi integrand kinks
    K, phiN = math.hypot(N1, N2), math.atan2(N2, N1)
    for xe in ([tube.x0, tube.x1] if Na != 0 else [0.0]):
        if K > 0 and abs(c0 + Na * xe) <= r * K:
            a = math.acos(-(c0 + Na * xe) / (r * K))
            phibreak += [phiN + a, phiN - a]
    if lobe is not None:
        if _lobe_negligible(P, lobe, tube):
            return 0.0, 0.0
        xr, phir, dist = _mirror_target(P, lobe, tube)
        sa = math.sqrt(max(1e-6, 1 - float(lobe.R @ tube.a) ** 2))
        wx = lobe.width() * max(dist, rho) / sa
        xbreak = np.concatenate([xbreak, xr + wx * _GRADE])
        wphi = min(gam, lobe.width() * max(dist, rho) / r)
        phibreak += list(phir + wphi * _GRADE[np.abs(_GRADE) <= 8])
    xbreak = np.unique(xbreak[(xbreak > tube.x0) & (xbreak < tube.x1)])
    lo_arc, hi_arc = phip - gam, phip + gam
    # bring every phi break into the arc's 2 pi window, keep those inside
    pb = np.asarray(phibreak, float)
    pb = lo_arc + (pb - lo_arc) % (2 * math.pi)
    pb = np.unique(np.concatenate([np.linspace(lo_arc, hi_arc, 5), pb[pb < hi_arc]]))
    geo = dict(P=P, N=N, tube=tube, xp=xp, rho=rho, phip=phip, c0=c0, Na=Na, N1=N1, N2=N2,
               lobe=lobe, xbreak=xbreak, cand=None, Po=None)
    panels = list(zip(pb[:-1], pb[1:]))
    free, free_err = _adaptive(panels, geo, tol, None, max_panels)
    if view is None:
        return free, free_err
    geo["Po"] = view.Po
    geo["cand"] = view.candidates(tube)
    if geo["cand"] is None:
        return free, free_err
    # shadowed: the error allowed is relative to the tube's unshadowed light (a tube hidden but
    # for a sliver would otherwise be refined for ever)
    return _adaptive(panels, geo, tol, tol * free, max_panels)


def _adaptive(panels, geo, tol, abs_tol, max_panels):
    """Adaptive bisection of the phi panels until the 8- and 16-point rules agree."""
    width = sum(b - a for a, b in panels)
    total, err_sum = 0.0, 0.0
    for _ in range(60):
        a = np.array([q[0] for q in panels])
        b = np.array([q[1] for q in panels])
        q8 = _panel_rule(a, b, 8, geo)
        q16 = _panel_rule(a, b, 16, geo)
        err = np.abs(q16 - q8)
        scale = max(abs(total) + float(q16.sum()), 1e-300)
        target = tol * scale if abs_tol is None else abs_tol
        allowed = target * (b - a) / width
        # an error far below double precision of the tube's value needs no more work
        done = (err <= allowed) | (err <= 1e-15 * scale) | ((b - a) < 1e-12)
        total += float(q16[done].sum())
        err_sum += float(err[done].sum())
        todo = np.nonzero(~done)[0]
        if not len(todo) or len(panels) > max_panels:
            total += float(q16[todo].sum())
            err_sum += float(err[todo].sum())
            break
        mid = 0.5 * (a[todo] + b[todo])
        panels = list(zip(a[todo], mid)) + list(zip(mid, b[todo]))
    return total, err_sum


def _lobe_negligible(P, lobe, tube):
    """Whether cos^n stays below 1e-16 / scale over the whole tube (so it adds nothing)."""
    xs = np.linspace(tube.x0, tube.x1, 257)
    Q = tube.A + xs[:, None] * tube.a - P
    dist = np.linalg.norm(Q, axis=1)
    ang = np.arccos(np.clip(Q @ lobe.R / dist, -1, 1))
    step = (tube.x1 - tube.x0) / 256 / dist.min()
    lb = ang.min() - step - math.asin(min(1.0, tube.r / dist.min())) - 1e-6
    if lb <= 0 or lb >= math.pi / 2 and lobe.n == 0:
        return lb >= math.pi / 2 and lobe.n > 0
    return lobe.scale * 4 * math.pi * math.cos(min(lb, math.pi / 2)) ** lobe.n < 1e-16 * max(
        1.0, lobe.scale)


def _panel_rule(a, b, n, g):
    """The n x n tensor rule on each phi panel [a_k, b_k]: array (len(a),)."""
    phi, wphi = _gl_nodes(a, b, n)
    J = _ruling_integrals(phi.reshape(-1), n, g).reshape(phi.shape)
    return (J * wphi).sum(axis=1)


def _ruling_integrals(phi, n, g):
    """Integral over x of the integrand along each ruling phi (visible, above the tangent plane)."""
    tube, P, N = g["tube"], g["P"], g["N"]
    r = tube.r
    M = len(phi)
    cphi, sphi = np.cos(phi), np.sin(phi)
    facing = g["rho"] * np.cos(phi - g["phip"]) - r           # n_S . (P - Q), the same along x
    alpha = g["c0"] + r * (g["N1"] * cphi + g["N2"] * sphi)   # N . (Q - P) = alpha + Na x
    Na = g["Na"]
    ca = np.full(M, tube.x0)
    cb = np.full(M, tube.x1)
    if Na > 0:
        ca = np.maximum(ca, -alpha / Na)
    elif Na < 0:
        cb = np.minimum(cb, -alpha / Na)
    else:
        cb = np.where(alpha > 0, cb, ca)
    lo = hi = None
    if g["cand"] is not None:
        lo, hi = hidden_intervals(g["cand"], g["Po"], tube, phi)
    k, pa, pbb = visible_pieces(lo, hi, ca, cb)
    out = np.zeros(M)
    if not len(k):
        return out
    bp = g["xbreak"]
    edges = np.concatenate([pa[:, None], np.clip(bp[None, :], pa[:, None], pbb[:, None]),
                            pbb[:, None]], axis=1)
    edges.sort(axis=1)
    sa, sb = edges[:, :-1].reshape(-1), edges[:, 1:].reshape(-1)
    kk = np.repeat(k, edges.shape[1] - 1)
    keep = sb > sa
    sa, sb, kk = sa[keep], sb[keep], kk[keep]
    x, w = _gl_nodes(sa, sb, n)
    B = tube.A[None] + r * (cphi[kk, None] * tube.e1[None] + sphi[kk, None] * tube.e2[None])
    d = B[:, None, :] + x[..., None] * tube.a - P                 # Q - P, (pieces, n, 3)
    d2 = np.einsum("ijk,ijk->ij", d, d)
    if g["lobe"] is None:
        f = np.maximum(d @ N, 0.0) / (d2 * d2)
    else:
        f = g["lobe"]((d @ g["lobe"].R) / np.sqrt(d2)) / (d2 * np.sqrt(d2))
    vals = (f * w).sum(axis=1) * facing[kk] * r * tube.L
    np.add.at(out, kk, vals)
    return out


def illuminance(ref, P, N, view=None, tol=1e-7):
    """(E lux, error estimate) at P with unit normal N from every tube of `ref` (a RefScene);
    view: ``Occluders.at(P, N, ...)`` for shadows, or None."""
    vals = [tube_integral(P, N, t, view, None, tol) for t in ref.tubes]
    return sum(v for v, _ in vals), sum(e for _, e in vals)


def specular(ref, P, N, R, n, normalised=True, view=None, tol=1e-7):
    """(integral of L lobe dOmega over the visible lamp surface, error estimate): the specular
    radiance per unit k0 at P (normal N) for the mirror direction R."""
    lobe = _Lobe(R, n, normalised)
    vals = [tube_integral(P, N, t, view, lobe, tol) for t in ref.tubes]
    return sum(v for v, _ in vals), sum(e for _, e in vals)


def _colour(v):
    return np.array([v] * 3 if isinstance(v, (int, float)) else v, dtype=float)


def radiance(ref, P, N, V, material, view=None, tol=1e-7):
    """Reference shading at P: dict with E (lux), diffuse (3,), specular (3,), radiance (3,) and
    error estimates, for a scene-format material dict and unit view direction V (toward the eye)."""
    P, N, V = (np.asarray(x, float) for x in (P, N, V))
    E, eE = illuminance(ref, P, N, view, tol)
    rho = _colour(material.get("diffuse", 0.0))
    k0 = _colour(material.get("specular", 0.0))
    S, eS = 0.0, 0.0
    if np.any(k0 > 0):
        R = 2 * float(N @ V) * N - V
        S, eS = specular(ref, P, N, R, material.get("exponent", 1.0),
                         material.get("lobe", "normalised") == "normalised", view, tol)
    dif, spe = rho / math.pi * E, k0 * S
    return {"E": E, "E_err": eE, "diffuse": dif, "specular": spe, "radiance": dif + spe,
            "radiance_err": rho / math.pi * eE + k0 * eS}


class PointReference:
    """The reference for one scene (a RefScene): its tubes, its mesh as occluders, its
    materials. `on_object` (the index of the scene object a point lies on) lifts the ray origin
    above that object's mesh (4 times its chord error), so that the facets of a curved surface do
    not shadow the point they approximate.

    That lift also raises P's horizon: a tube that grazes it is seen over a surface that in truth
    hides part of it (shell1, a row on the horizon of a point of the paint: 10.3 lux at a lift of 4
    chords, 0.67 mm, 5.3 at 0.1 mm, 4.3 on a 10 times finer mesh without lift). Near the horizon
    what is seen changes about linearly with the lift, so where the lift matters ``shade`` shades
    again at 2 and 1 chords and extrapolates to no lift at all from 4 and 2 chords (Richardson);
    the same from 2 and 1 chord, against it, estimates the extrapolation's error (``lift_err``, lux,
    also added to ``E_err`` and ``radiance_err``). Facets that shadow P at the smaller lifts (a
    concave spot) make that error large: the reference then says it is not converged.
    """

    def __init__(self, ref, shadows=True, tol=1e-7):
        self.ref = ref
        self.tol = tol
        self.occ = Occluders(ref.triangles) if shadows and len(ref.triangles) else None
        # points read back from float32 channels sit up to ~1e-7 of the size off their surface
        self.floor = 1e-6 * ref.size()

    def lift(self, on_object=None, chords=4):
        """How far the ray origin is lifted along N over the mesh of object `on_object`."""
        return self.floor + (chords * self.ref.object_chord[on_object] if on_object is not None
                             else 0.0)

    def view(self, P, N, on_object=None, chords=4):
        if self.occ is None:
            return None
        return self.occ.at(P, N, self.lift(on_object, chords))

    def illuminance(self, P, N, on_object=None):
        P, N = np.asarray(P, float), np.asarray(N, float)
        return illuminance(self.ref, P, N, self.view(P, N, on_object), self.tol)

    def shade(self, P, N, V, material_name, on_object=None):
        P, N = np.asarray(P, float), np.asarray(N, float)
        mat = self.ref.materials[material_name]
        out = radiance(self.ref, P, N, V, mat, self.view(P, N, on_object), self.tol)
        out["lift_err"] = 0.0
        if self.occ is None or on_object is None or not self.ref.object_chord[on_object] > 0:
            return out
        half = radiance(self.ref, P, N, V, mat, self.view(P, N, on_object, chords=2), self.tol)
        if half["E"] == out["E"] and np.array_equal(half["radiance"], out["radiance"]):
            return out  # the lift changes nothing P sees
        one = radiance(self.ref, P, N, V, mat, self.view(P, N, on_object, chords=1), self.tol)
        h4, h2, h1 = (self.lift(on_object, c) for c in (4, 2, 1))
        q, q1 = h2 / (h4 - h2), h1 / (h2 - h1)  # straight lines through two lifts, at lift 0
        alt = {}
        for k in ("E", "diffuse", "specular", "radiance"):
            alt[k] = (1 + q1) * one[k] - q1 * half[k]
            out[k] = (1 + q) * half[k] - q * out[k]
        out["lift_err"] = abs(out["E"] - alt["E"])
        out["E_err"] = (1 + q) * half["E_err"] + q * out["E_err"] + out["lift_err"]
        out["radiance_err"] = ((1 + q) * half["radiance_err"] + q * out["radiance_err"]
                               + np.abs(out["radiance"] - alt["radiance"]))
        return out
