"""Reflection lines as curves: 3D polylines on the exact surface along which the mirror ray meets a
tube's axis (the level sets S = row of the reflection map, reflection.py).

Every point is found by Newton's method on the exact patch (S - s_row driven to zero along S's
gradient in (u, v)) until its mirror ray passes the axis closer than AXIS_TOLERANCE of the eye's
distance; consecutive points are spaced so that the chord's distance from the curve, about
kappa h^2 / 8 for a step h on a line of curvature kappa (line_geometry), stays below the chord
tolerance. Curves are traced on each patch from where they enter it (sign changes of S along the
patch's sides, found on a grid and refined by Newton along the side) until they leave it; a curve
traced from both ends is kept once. A reflection line closed inside one patch (no side crossed)
is not found.
"""
import numpy as np

from . import bezier, jets, reflection, trims
from .seams import SIDES, side_parameters

AXIS_TOLERANCE = 1e-6  # of the eye distance: how near each point's mirror ray passes its axis
NEWTON_GOAL = 1e-3 * AXIS_TOLERANCE  # where Newton stops (quadratic: a step past the goal)


def _goal(P, cam, frame):
    """|S - s| that puts the mirror ray within NEWTON_GOAL of the eye distance of the axis (in
    pitches; the ray's distance to the axis is at most |S - s| pitch)."""
    d = np.linalg.norm(jets.values(P) - np.asarray(cam["eye"], float), axis=1)
    return NEWTON_GOAL * d / frame.pitch


def _newton(cp, u, v, level, cam, frame, iterations=8):
    """Points (u, v) moved onto S = level along S's gradient in (u, v), minimum-norm steps; and
    whether each got within the goal."""
    done = np.zeros(len(u), bool)
    for _ in range(iterations):
        P, _, S, _, _ = reflection.patch_stripe(cp, u, v, cam, frame, 1)
        r = S.value - level
        done = np.abs(r) <= _goal(P, cam, frame)
        if np.all(done):
            break
        su, sv = S.derivative(1, 0), S.derivative(0, 1)
        g2 = np.maximum(su * su + sv * sv, 1e-300)
        u, v = u - r * su / g2, v - r * sv / g2
    return u, v, done


def side_seeds(cp, cam, frame, levels, n=32):
    """Where each level crosses a side of the patch: (u, v, level index) arrays, the crossings
    bracketed on n intervals of each side and refined by Newton along the side."""
    us, vs, ks = [], [], []
    t = np.linspace(0.0, 1.0, n + 1)
    levels = np.asarray(levels, float)
    for side in SIDES:
        u, v = side_parameters(side, t)
        _, _, S, _, _ = reflection.patch_stripe(cp, u, v, cam, frame, 0)
        d = S.value[None, :] - levels[:, None]  # (levels, n + 1)
        with np.errstate(invalid="ignore"):
            k, i = np.nonzero(np.isfinite(d[:, :-1]) & np.isfinite(d[:, 1:]) &
                              (d[:, :-1] * d[:, 1:] < 0))
        if not len(k):
            continue
        tt = t[i] + (t[i + 1] - t[i]) * d[k, i] / (d[k, i] - d[k, i + 1])
        tt, ok = _along_side(cp, side, tt, levels[k], cam, frame)
        uu, vv = side_parameters(side, tt[ok])  # a crossing Newton cannot reach is none
        us.append(uu)
        vs.append(vv)
        ks.append(k[ok])
    if not us:
        return np.zeros(0), np.zeros(0), np.zeros(0, int)
    return np.concatenate(us), np.concatenate(vs), np.concatenate(ks)


def trace_patch(cp, cam, frame, levels, chord, max_steps=4000):
    """The reflection lines of the given levels on one patch: a list of (level index, (m, 2)
    parameter arrays), each from a side to a side, spaced for a chord error below `chord`."""
    u, v, k = side_seeds(cp, cam, frame, levels)
    m = len(u)
    if not m:
        return []
    level = np.asarray(levels, float)[k]
    size = bezier.control_scale(cp)
    paths = [[(u[i], v[i])] for i in range(m)]
    active = np.ones(m, bool)
    prev = np.zeros((m, 2))
    for step in range(max_steps):
        idx = np.nonzero(active)[0]
        if not len(idx):
            break
        uu, vv = u[idx], v[idx]
        P, _, S, _, _ = reflection.patch_stripe(cp, uu, vv, cam, frame, 2)
        _, _, curvature = reflection.line_geometry(P, S)
        d = np.stack([-S.derivative(0, 1), S.derivative(1, 0)], axis=1)
        speed = np.linalg.norm(jets.derivatives(P, 1, 0) * d[:, :1] +
                               jets.derivatives(P, 0, 1) * d[:, 1:], axis=1)
        d /= np.maximum(speed, 1e-300)[:, None]  # unit 3D speed along the line
        if step == 0:  # into the patch: toward its centre
            flip = np.einsum("ij,ij->i", d, 0.5 - np.stack([uu, vv], axis=1)) < 0
        else:
            flip = np.einsum("ij,ij->i", d, prev[idx]) < 0
        d[flip] *= -1.0
        kappa = np.linalg.norm(curvature, axis=1)
        # chord error kappa h^2 / 8 <= chord / 2 (a factor 2 of margin for kappa's change)
        h = np.minimum(np.sqrt(4.0 * chord / np.maximum(kappa, 1e-300)), 0.125 * size)
        nu, nv, ok = _newton(cp, uu + h * d[:, 0], vv + h * d[:, 1], level[idx], cam, frame)
        for _ in range(6):  # Newton far from the line: a shorter step
            if np.all(ok):
                break
            h = np.where(ok, h, 0.25 * h)
            bad = ~ok
            nu[bad], nv[bad], ok[bad] = _newton(cp, uu[bad] + h[bad] * d[bad, 0],
                                                vv[bad] + h[bad] * d[bad, 1], level[idx][bad],
                                                cam, frame)
        active[idx[~ok]] = False  # the line is lost (a fold of S): ends here
        nu, nv = np.where(ok, nu, uu), np.where(ok, nv, vv)
        prev[idx] = np.stack([nu - uu, nv - vv], axis=1)
        out = (nu < 0) | (nu > 1) | (nv < 0) | (nv > 1) | ~np.isfinite(nu) | ~np.isfinite(nv)
        for j, i in enumerate(idx):
            if not ok[j]:
                continue
            if out[j]:
                end = _exit(cp, uu[j], vv[j], nu[j], nv[j], level[i], cam, frame)
                if end is not None:
                    paths[i].append(end)
                active[i] = False
            else:
                paths[i].append((nu[j], nv[j]))
        u[idx], v[idx] = nu, nv
    # a line traced from both its ends: keep the trace from the lower seed
    seeds = np.stack([np.array(p[0]) for p in paths])
    keep = []
    for i, p in enumerate(paths):
        end = np.array(p[-1])
        twin = np.nonzero((k == k[i]) & (np.linalg.norm(seeds - end, axis=1) < 1e-6))[0]
        p = np.array(p)
        # no repeated point (a line touching a corner is one point, no line): none within 1e-9
        # of the patch's size of the one before
        X = bezier.evaluate(cp, p[:, 0], p[:, 1])
        p = p[np.r_[True, np.linalg.norm(np.diff(X, axis=0), axis=1) > 1e-9 * size]]
        if len(p) > 1 and not any(j < i for j in twin if j != i):
            keep.append((int(k[i]), p))
    return keep


def _exit(cp, u0, v0, u1, v1, level, cam, frame):
    """Where the step from (u0, v0) inside to (u1, v1) outside leaves the patch: on the side
    crossed, refined by Newton along it; None when Newton leaves the side."""
    su = [(0.0 - u0) / (u1 - u0) if u1 < 0 else np.inf, (1.0 - u0) / (u1 - u0) if u1 > 1 else
          np.inf, (0.0 - v0) / (v1 - v0) if v1 < 0 else np.inf,
          (1.0 - v0) / (v1 - v0) if v1 > 1 else np.inf]
    if not np.all(np.isfinite([u1, v1])):
        return None
    j = int(np.argmin(su))
    side = SIDES[j]
    t = float(np.clip(v0 + su[j] * (v1 - v0) if side[0] == "u" else u0 + su[j] * (u1 - u0),
                      0.0, 1.0))
    t, ok = _along_side(cp, side, np.array([t]), np.array([level]), cam, frame)
    if not ok[0]:
        return None
    uu, vv = side_parameters(side, t)
    return float(uu[0]), float(vv[0])


def _along_side(cp, side, t, level, cam, frame, iterations=8):
    """Newton along a side of the patch onto S = level from parameters t: (t, converged); a
    point that Newton takes off the side does not converge."""
    ok = np.zeros(len(t), bool)
    for _ in range(iterations):
        u, v = side_parameters(side, t)
        P, _, S, _, _ = reflection.patch_stripe(cp, u, v, cam, frame, 1)
        ds = S.derivative(1, 0) if side[0] == "v" else S.derivative(0, 1)
        r = S.value - level
        ok = np.abs(r) <= _goal(P, cam, frame)
        if np.all(ok):
            break
        t = np.clip(t - r / np.where(ds == 0, 1e-300, ds), 0.0, 1.0)
    return t, ok


def may_reflect(cp, cam, frame, n=16):
    """Whether the patch may reflect a tube of the rig: on an (n+1)^2 grid of its parameters some
    mirror ray crosses the lit side of the C-plane and the crossings (S across the rows, x along
    the tubes) do not all lie beyond the rig's rows or tubes on one side by more than the largest
    step between grid neighbours (so a reflection between grid points is not missed)."""
    g = np.linspace(0.0, 1.0, n + 1)
    uu, vv = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    _, _, S, lit, x = reflection.patch_stripe(cp, uu, vv, cam, frame, 0)
    if not lit.any():
        return False
    ranges = ((S.value, frame.rows[0] - 0.5, frame.rows[-1] + 0.5),
              (x, frame.tube_x0[0], frame.tube_x1[-1]))
    for val, lo, hi in ranges:
        grid = val.reshape(n + 1, n + 1)
        with np.errstate(invalid="ignore"):
            step = max(np.nanmax(np.abs(np.diff(grid, axis=0)), initial=0.0),
                       np.nanmax(np.abs(np.diff(grid, axis=1)), initial=0.0))
            v = val[lit]
            if np.all(v < lo - step) or np.all(v > hi + step):
                return False
    return True


def axis_distance(cp, uv, cam, frame, row):
    """Each point's mirror ray's distance to the row's axis line, over the eye distance."""
    P, _, S, _, _ = reflection.patch_stripe(cp, uv[:, 0], uv[:, 1], cam, frame, 0)
    p = jets.values(P)
    V = reflection.toward_eye(cam, jets.vector(p[None, None], 0))
    Nn = bezier.normal(cp, uv[:, 0], uv[:, 1])
    Vv = jets.values(V)
    R = 2.0 * np.einsum("ij,ij->i", Nn, Vv)[:, None] * Nn - Vv
    a = frame.axis
    q = frame.origin + (frame.y0 + row * frame.pitch) * frame.across  # a point of the axis
    w = np.cross(R, a)
    dist = np.abs(np.einsum("ij,ij->i", p - q, w)) / np.linalg.norm(w, axis=1)
    return dist / np.linalg.norm(p - np.asarray(cam["eye"], float), axis=1)


def reflection_lines(scene, cam, chord=None):
    """CURVES.json's content: every rig's reflection lines on every patch of a material with a
    specular term (docs/seams.md). chord: the largest chord error (metres; default
    render.tolerance times those patches' diagonal)."""
    ps = scene.patches
    glossy = [p for p in range(ps.n)
              if ps.material[p] >= 0 and scene.materials[ps.material[p]].has_specular]
    if chord is None:
        e = np.concatenate([ps.control_points(p).reshape(-1, 4) for p in glossy] or
                           [np.zeros((1, 4)) + 1.0])
        e = e[:, :3] / e[:, 3:]
        chord = float(scene.render["tolerance"]) * float(np.linalg.norm(np.ptp(e, axis=0)))
    curves, worst, face = [], 0.0, ps.surface_face
    for r_index, rig in enumerate(scene.rigs):
        frame = reflection.StripeFrame(rig)
        for p in glossy:
            cp = ps.control_points(p)
            if not may_reflect(cp, cam, frame):
                continue
            for k, uv in trace_patch(cp, cam, frame, frame.rows, chord):
                worst = max(worst, float(np.max(axis_distance(cp, uv, cam, frame,
                                                              frame.rows[k]))))
                for tube, run in _runs(ps, p, cp, uv, cam, frame):
                    pts = bezier.evaluate(cp, run[:, 0], run[:, 1]) / scene.unit_m
                    curves.append({"rig": r_index, "row": int(k), "tube": tube,
                                   "object": scene.objects[ps.object_index[p]]["name"],
                                   "face": int(face[p]),
                                   "patch": p, "points": pts.tolist()})
    return {"format": "cylinderlight-curves/1", "curves": curves,
            "chord_tolerance": chord / scene.unit_m, "axis_tolerance": AXIS_TOLERANCE,
            "axis_distance_max": worst}


def _runs(ps, p, cp, uv, cam, frame):
    """The parts of a traced line that lie on the face (its trims) and reflect a tube (the
    crossing's x on it, the C-plane's lit side): (tube index, (m, 2) parameters) pairs."""
    _, _, _, lit, x = reflection.patch_stripe(cp, uv[:, 0], uv[:, 1], cam, frame, 0)
    f = ps.face[p]
    on = lit.copy()
    if f >= 0:
        d = ps.domain[p]
        on &= trims.point_in_loops(ps.loops_of_face(f), d[0] + uv[:, 0] * (d[1] - d[0]),
                                   d[2] + uv[:, 1] * (d[3] - d[2]))
    x0, x1 = frame.tube_x0, frame.tube_x1
    j = np.clip(np.searchsorted(x0, x, side="right") - 1, 0, len(x0) - 1)
    tube = np.where(on & (x >= x0[j]) & (x <= x1[j]), j, -1)
    out, start = [], 0
    for i in range(1, len(uv) + 1):
        if i == len(uv) or tube[i] != tube[start]:
            if tube[start] >= 0 and i - start >= 2:
                out.append((int(tube[start]), uv[start:i]))
            start = i
    return out
