"""Trim loops in a face's parameter space: flattening of the boundary curves and point-in-trim.

A trimmed face is its surface restricted to the (u, v) region inside an odd number of its loops
(even-odd rule, the rule of the C library's ``cl_scene_in_trim``). The loops come from the face's
boundary curves in parameter space (pcurves: rational Bezier or B-spline curves in (u, v)). The C
library tests points against polylines, so the pcurves are flattened here with a stated tolerance:

Tolerance (model units). A pcurve segment is replaced by its chord once every Euclidean control
point of the segment lies within delta of the chord (in (u, v)). With positive weights the rational
curve lies in the convex hull of its control points, so the curve is within delta of the chord
everywhere. On the surface S(u, v) a parameter error (du, dv) moves the point by at most
|S_u| |du| + |S_v| |dv| <= sqrt(Mu^2 + Mv^2) |(du, dv)|, Mu and Mv bounds of |S_u| and |S_v| over
the face, so the trimming boundary drawn on the surface is within ``tol`` model units of the exact
one when delta = tol / sqrt(Mu^2 + Mv^2) (``uv_tolerance``). Mu and Mv are estimated from the Bezier
patches' derivatives on a grid (``derivative_bounds``), with a safety factor.
"""
import numpy as np

from . import bezier, bspline

#: The safety factor on sampled derivative magnitudes (sampling can miss the maximum).
DERIVATIVE_SAFETY = 1.5


def derivative_bounds(patches, samples=6):
    """Estimated (Mu, Mv), bounds of |dS/du| and |dS/dv| in face parameters.

    ``patches``: list of (control points (du+1, dv+1, 4), (u0, u1, v0, v1)). The patch-local
    derivative dP/ds divided by (u1 - u0) is the face derivative dS/du."""
    t = np.linspace(0.0, 1.0, samples)
    uu, vv = [a.ravel() for a in np.meshgrid(t, t, indexing="ij")]
    mu = mv = 0.0
    for cp, (u0, u1, v0, v1) in patches:
        _, pu, pv = bezier.derivatives(cp, uu, vv)
        mu = max(mu, np.linalg.norm(pu, axis=1).max() / (u1 - u0))
        mv = max(mv, np.linalg.norm(pv, axis=1).max() / (v1 - v0))
    return DERIVATIVE_SAFETY * mu, DERIVATIVE_SAFETY * mv


def uv_tolerance(tol, mu, mv):
    """The parameter-space chord tolerance that keeps the trim within ``tol`` model units."""
    m = float(np.hypot(mu, mv))
    return tol / m if m > 0 else tol


def _hull_distance_to_chord(pts):
    """Max distance of the points pts[k, i] to the segment pts[k, 0] - pts[k, -1], per k."""
    a, b = pts[:, :1], pts[:, -1:]
    d = b - a
    dd = (d * d).sum(2)
    rel = pts - a
    s = np.clip((rel * d).sum(2) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.sqrt(((rel - s[..., None] * d) ** 2).sum(2)).max(1)


def flatten_bezier(cps, delta, max_depth=40):
    """Polyline (m, 2) through a rational Bezier curve in (u, v), within ``delta`` of the curve
    (convex hull bound, see the module doc); both end points included.

    ``cps``: one segment (n+1, 3) (last column the weight), or the consecutive segments
    (k, n+1, 3) of one piecewise curve (each starting where the previous one ends), which give one
    polyline. Halves every piece that is not flat enough, all pieces of one level at once."""
    cps = np.asarray(cps, dtype=np.float64)
    if cps.ndim == 2:
        cps = cps[None]
    if np.any(cps[..., -1] <= 0) or not np.all(np.isfinite(cps)):
        raise ValueError("trim curve: non-finite control point or non-positive weight")
    n = cps.shape[1] - 1
    active, owner, start = cps, np.arange(len(cps)), np.zeros(len(cps))
    done_owner, done_start, done_end = [], [], []
    for depth in range(max_depth + 1):
        e = active[..., :2] / active[..., 2:3]
        flat = _hull_distance_to_chord(e) <= delta
        if depth == max_depth:
            flat[:] = True
        done_owner.append(owner[flat])
        done_start.append(start[flat])
        done_end.append(e[flat, -1])
        if flat.all():
            break
        rest = active[~flat]
        # de Casteljau at 1/2 for the whole batch: left[r] and right[n-r] are the r-th level ends.
        left, right = np.empty_like(rest), np.empty_like(rest)
        work = rest
        left[:, 0], right[:, n] = work[:, 0], work[:, n]
        for r in range(1, n + 1):
            work = 0.5 * (work[:, :-1] + work[:, 1:])
            left[:, r], right[:, n - r] = work[:, 0], work[:, -1]
        half = 0.5 ** (depth + 1)
        active = np.concatenate([left, right])
        owner = np.concatenate([owner[~flat], owner[~flat]])
        start = np.concatenate([start[~flat], start[~flat] + half])
    order = np.lexsort((np.concatenate(done_start), np.concatenate(done_owner)))
    first = cps[0, 0, :2] / cps[0, 0, 2]
    return np.concatenate([first[None], np.concatenate(done_end)[order]])


def flatten_bspline(poles, knots, mults, degree, periodic, first, last, delta):
    """Polyline through the rational B-spline pcurve restricted to [first, last] (``poles``:
    (n, 3) homogeneous (w u, w v, w)), within ``delta`` in (u, v); both end points included."""
    segments = bspline.curve_to_bezier(poles, knots, mults, degree, periodic, first, last)
    if not segments:
        raise ValueError("trim curve: empty parameter range [%g, %g]" % (first, last))
    return flatten_bezier(np.array([cp for cp, _ in segments]), delta)


def chain_loops(pieces, gap_tol):
    """Closed loops from open polylines that meet end to end, in any order and direction.

    Greedy: start with an unused piece, append the unused piece whose nearer end is closest to the
    loop's end (reversed if needed), close the loop when its end is back at its start within
    ``gap_tol``. Returns (loops, worst gap), each loop an (m, 2) array without the repeated last
    vertex (the C layout). A worst gap above ``gap_tol`` means the boundary does not close."""
    unused = [np.asarray(p, dtype=np.float64) for p in pieces if len(p) >= 2]
    loops, worst = [], 0.0
    while unused:
        loop = [unused.pop(0)]
        start = loop[0][0]
        while unused and np.linalg.norm(loop[-1][-1] - start) > gap_tol:
            end = loop[-1][-1]
            d0 = [np.linalg.norm(p[0] - end) for p in unused]
            d1 = [np.linalg.norm(p[-1] - end) for p in unused]
            k0, k1 = int(np.argmin(d0)), int(np.argmin(d1))
            if d0[k0] <= d1[k1]:
                worst = max(worst, d0[k0])
                loop.append(unused.pop(k0))
            else:
                worst = max(worst, d1[k1])
                loop.append(unused.pop(k1)[::-1])
        worst = max(worst, float(np.linalg.norm(loop[-1][-1] - start)))
        pts = np.concatenate([loop[0]] + [p[1:] for p in loop[1:]])
        if len(pts) > 2 and np.linalg.norm(pts[-1] - pts[0]) <= max(gap_tol, worst):
            pts = pts[:-1]
        if len(pts) >= 2:
            loops.append(pts)
    return loops, worst


def signed_area(loop):
    """Shoelace area of a closed polyline (positive counter-clockwise)."""
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def is_natural_boundary(loops, rect, tol_uv):
    """True when the loops only trace the rectangle ``rect`` = (u0, u1, v0, v1) within ``tol_uv``,
    i.e. the face is its whole parameter rectangle (up to the trim tolerance) and needs no trim
    test: every vertex lies on the rectangle's border and the loops' even-odd area equals the
    rectangle's (up to the area of a band of width tol_uv along the border)."""
    u0, u1, v0, v1 = rect
    for loop in loops:
        on_u = (np.abs(loop[:, 0] - u0) <= tol_uv) | (np.abs(loop[:, 0] - u1) <= tol_uv)
        on_v = (np.abs(loop[:, 1] - v0) <= tol_uv) | (np.abs(loop[:, 1] - v1) <= tol_uv)
        if not np.all(on_u | on_v):
            return False
    full = (u1 - u0) * (v1 - v0)
    slack = 2.0 * ((u1 - u0) + (v1 - v0)) * tol_uv + 1e-9 * full
    area = abs(sum(signed_area(loop) for loop in loops))
    return len(loops) >= 1 and abs(area - full) <= slack


def point_in_loops(loops, u, v, chunk=4096):
    """Even-odd point-in-trim for arrays of (u, v): True inside an odd number of loops.

    The crossing rule is the C library's (cl_scene_in_trim): an edge (p0, p1) counts when
    (p0.v <= v) != (p1.v <= v), a half-open rule that counts a vertex at height v exactly once and a
    tangency (both neighbours on the same side) zero or two times, and when its crossing abscissa is
    > u. Horizontal edges never count."""
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    v = np.atleast_1d(np.asarray(v, dtype=np.float64))
    if not loops:
        return np.zeros(len(u), bool)
    p0 = np.concatenate([np.asarray(lp, dtype=np.float64) for lp in loops])
    p1 = np.concatenate([np.roll(np.asarray(lp, dtype=np.float64), -1, axis=0) for lp in loops])
    inside = np.zeros(len(u), bool)
    for a in range(0, len(u), chunk):
        uu, vv = u[a:a + chunk, None], v[a:a + chunk, None]
        crosses = (p0[None, :, 1] <= vv) != (p1[None, :, 1] <= vv)
        dv = np.where(crosses, p1[:, 1] - p0[:, 1], 1.0)
        x = p0[:, 0] + (vv - p0[:, 1]) * (p1[:, 0] - p0[:, 0]) / dv
        inside[a:a + chunk] = (np.count_nonzero(crosses & (x > uu), axis=1) & 1).astype(bool)
    return inside


def distance_to_loops(loops, u, v):
    """Distance in (u, v) from each point to the nearest loop edge (for excluding a band around the
    boundary in tests)."""
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    v = np.atleast_1d(np.asarray(v, dtype=np.float64))
    q = np.column_stack([u, v])
    best = np.full(len(u), np.inf)
    for lp in loops:
        a = np.asarray(lp, dtype=np.float64)
        b = np.roll(a, -1, axis=0)
        d = b - a
        dd = np.maximum((d * d).sum(1), 1e-300)
        s = np.clip(((q[:, None, :] - a) * d).sum(2) / dd, 0.0, 1.0)
        near = a + s[..., None] * d
        best = np.minimum(best, np.linalg.norm(q[:, None, :] - near, axis=2).min(1))
    return best
