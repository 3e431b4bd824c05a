"""The reflection map: the stripe coordinate of a surface point for a rig, with its exact derivatives.

The eye ray reflected at the exact normal, R = 2 (N.V) N - V (the axis of the specular lobe of
eq. (7)-(9)), meets the rig's C-plane at X; the stripe coordinate is X's coordinate across the
rows in row pitches, S = ((X - origin).across - y_0) / pitch, y_0 the first row's offset and pitch
the mean spacing of the rows (twice the tube radius for a single row). With evenly spaced rows S
is the row number at each tube's axis, so the reflection lines (the highlight lines of the tubes'
axes, Klass 1980) are the level sets S = 0, 1, ..., rows - 1.

S is a smooth function of the surface point, position and normal: built on the jets of the exact
rational Bezier patch (jets.py) its gradient and Hessian in (u, v) are exact to round-off, which is
what the seam measures (seams.py) need to tell a G2 join from a weak G1 one. A G^k join of the
surface gives reflection lines that are G^(k-1) across the seam.

All lengths in metres: rigs are ``lamps.Rig`` objects, cameras scene camera dicts in metres.
"""
import numpy as np

from . import bezier, jets
from .jets import Jet


class StripeFrame:
    """A rig's C-plane as the reflection map reads it: origin, unit axis, across and normal
    (normal = axis x across, the emitting side), y_0 and the pitch, the footprint."""

    def __init__(self, rig):
        self.origin, self.axis, self.across = rig.origin, rig.axis, rig.across
        self.normal = np.cross(rig.axis, rig.across)
        offs = np.asarray(rig.row_offsets, dtype=np.float64)
        self.y0 = float(offs[0])
        self.pitch = (float(offs[-1] - offs[0]) / (len(offs) - 1) if len(offs) > 1
                      else 2.0 * rig.radius)
        self.rows = (offs - self.y0) / self.pitch  # each row's S
        self.tube_x0, self.tube_x1 = rig.tube_x0, rig.tube_x1
        self.x_range = (float(rig.tube_x0[0]), float(rig.tube_x1[-1]))

    def in_footprint(self, x, s):
        """Whether the crossing (x along the axis, S) lies on the rig's rectangle (its tubes'
        length by its rows +- half a pitch)."""
        return ((x >= self.x_range[0]) & (x <= self.x_range[1]) &
                (s >= self.rows[0] - 0.5) & (s <= self.rows[-1] + 0.5))


def toward_eye(cam, P):
    """Unit view directions V (a vector jet) from the points P (a vector jet) to the eye of a
    scene camera dict (metres); constant for an orthographic camera."""
    if "ortho_height" in cam:
        f = np.asarray(cam["target"], float) - np.asarray(cam["eye"], float)
        return jets.constant_vector(-f / np.linalg.norm(f), P[0].order, P[0].value.shape)
    return jets.unit(jets.sub(jets.constant_vector(cam["eye"], P[0].order, P[0].value.shape), P))


def mirror(P, N, cam):
    """The unit mirror directions R = 2 (N.V) N - V (a vector jet) at points P with unit normals
    N (vector jets; N of either orientation: R does not depend on N's sign)."""
    V = toward_eye(cam, P)
    return jets.sub(jets.scale(2.0 * jets.dot(N, V), N), V)


def crossing(P, R, frame):
    """The stripe coordinate S (a jet) of the mirror rays P + t R for one StripeFrame, and, as
    arrays, whether each crosses the C-plane from its lit side, where along the axis and how far
    along the ray (t, |R| = 1) it does."""
    rel = jets.sub(P, jets.constant_vector(frame.origin, P[0].order, P[0].value.shape))
    h = jets.dot(rel, tuple(frame.normal))  # height above the C-plane (lit side > 0)
    rn = jets.dot(R, tuple(frame.normal))
    t = -h / rn  # X = P + t R on the plane
    X = jets.add(rel, jets.scale(t, R))
    S = (jets.dot(X, tuple(frame.across)) - frame.y0) * (1.0 / frame.pitch)
    with np.errstate(invalid="ignore"):
        lit = (h.value > 0) & (rn.value < 0)
    return S, lit, jets.dot(X, tuple(frame.axis)).value, t.value


def stripe(P, N, cam, frame):
    """crossing() of the mirror rays at points P with normals N (vector jets of any order)."""
    return crossing(P, mirror(P, N, cam), frame)


def stripe_samples(rigs, cam, position, normal):
    """S of points (position, normal: arrays (..., 3), metres) for the first rig whose footprint
    each mirror ray meets (the nearest crossing along the ray), and that rig's index (-1, S NaN
    where the ray meets none)."""
    shape = position.shape[:-1]
    best_t = np.full(shape, np.inf)
    out = np.full(shape, np.nan)
    which = np.full(shape, -1, np.int32)
    ok = np.all(np.isfinite(position), axis=-1) & np.all(np.isfinite(normal), axis=-1)
    P = jets.vector(np.where(ok[..., None], position, 0.0)[None, None], 0)
    N = jets.vector(np.where(ok[..., None], normal, [0.0, 0.0, 1.0])[None, None], 0)
    R = mirror(P, N, cam)  # the same for every rig
    for k, rig in enumerate(rigs):
        frame = StripeFrame(rig)
        with np.errstate(invalid="ignore", divide="ignore"):
            S, lit, x, t = crossing(P, R, frame)
            met = ok & lit & frame.in_footprint(x, S.value)
        t = np.where(met, t, np.inf)  # the nearest crossing along the ray wins
        take = t < best_t
        best_t = np.where(take, t, best_t)
        out = np.where(take, S.value, out)
        which = np.where(take, k, which)
    return out, which


def patch_point(cp, u, v, order):
    """The point of a rational Bezier patch (homogeneous cp (du+1, dv+1, 4)) at (u[k], v[k]) as a
    vector jet of the given order: P = H_xyz / H_w, divided as series."""
    H = bezier.homogeneous_taylor(cp, u, v, order)
    inv_w = Jet(H[..., 3]).reciprocal()
    return tuple(Jet(H[..., i]) * inv_w for i in range(3))


def surface_normal(P):
    """The unit normal P_u x P_v / |P_u x P_v| (one order less than P). It vanishes (NaN) at a
    collapsed edge, where no seam is measured."""
    Pu = tuple(x.du() for x in P)
    Pv = tuple(x.dv() for x in P)
    return jets.unit(jets.cross(Pu, Pv))


def patch_stripe(cp, u, v, cam, frame, order=2):
    """(P, N, S) on a patch at (u[k], v[k]): S of the given order needs P of order + 1."""
    P = patch_point(cp, u, v, order + 1)
    N = surface_normal(P)
    S, lit, x, t = stripe(P, N, cam, frame)
    return P, N, S, lit, x


def line_geometry(P, S):
    """The reflection line through each point, from the jets P (order >= 2) and S (order 2):

    - ``gradient``: S's surface gradient in 3D, [P_u P_v] G^-1 (S_u, S_v) (G the first
      fundamental form), per metre;
    - ``tangent``: the unit direction of the level line S = const (perpendicular to the
      gradient in the tangent plane; its sign follows the patch's parametrisation);
    - ``curvature``: the curvature vector of the level line as a space curve (1/metres).

    The level line in (u, v) runs along c' = (-S_v, S_u), so c'' = J c' with J the Jacobian of
    (-S_v, S_u); its 3D image X(s) = P(c(s)) has X' = P_u c'_1 + P_v c'_2 and X'' = P_uu c'_1^2 +
    2 P_uv c'_1 c'_2 + P_vv c'_2^2 + P_u c''_1 + P_v c''_2, and the curvature vector is the part of
    X'' across X', over |X'|^2."""
    Pu, Pv = jets.derivatives(P, 1, 0), jets.derivatives(P, 0, 1)
    Puu, Puv, Pvv = (jets.derivatives(P, 2, 0), jets.derivatives(P, 1, 1),
                     jets.derivatives(P, 0, 2))
    Su, Sv = S.derivative(1, 0), S.derivative(0, 1)
    Suu, Suv, Svv = S.derivative(2, 0), S.derivative(1, 1), S.derivative(0, 2)
    E, F, G = (np.einsum("...i,...i->...", a, b) for a, b in ((Pu, Pu), (Pu, Pv), (Pv, Pv)))
    det = E * G - F * F
    gradient = (Pu * ((G * Su - F * Sv) / det)[..., None] +
                Pv * ((E * Sv - F * Su) / det)[..., None])
    d1, d2 = -Sv, Su
    c1 = -Suv * d1 - Svv * d2
    c2 = Suu * d1 + Suv * d2
    X1 = Pu * d1[..., None] + Pv * d2[..., None]
    X2 = (Puu * (d1 * d1)[..., None] + Puv * (2.0 * d1 * d2)[..., None] +
          Pvv * (d2 * d2)[..., None] + Pu * c1[..., None] + Pv * c2[..., None])
    speed2 = np.einsum("...i,...i->...", X1, X1)
    with np.errstate(invalid="ignore", divide="ignore"):
        tangent = X1 / np.sqrt(speed2)[..., None]
        along = np.einsum("...i,...i->...", X2, tangent)
        curvature = (X2 - along[..., None] * tangent) / speed2[..., None]
    return gradient, tangent, curvature


def zebra(S, light=210, dark=25, none=70):
    """A grey picture (uint8, S's shape) of the reflection map: `light` where frac(S) < 1/2, so
    a stripe per row pitch with its edges a quarter pitch either side of each tube's axis,
    `dark` elsewhere, `none` where S is NaN (the mirror ray meets no rig)."""
    S = np.asarray(S, dtype=np.float64)
    out = np.full(S.shape, none, np.uint8)
    ok = np.isfinite(S)
    out[ok] = np.where(np.mod(S[ok], 1.0) < 0.5, light, dark)
    return out
