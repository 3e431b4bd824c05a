"""B-spline to rational Bezier extraction by Boehm knot insertion (pure numpy, no FreeCAD).

The paper (sec. 3) works on rational Bezier patches and converts B-spline faces exactly: inserting
every interior knot until its multiplicity equals the degree turns each non-empty knot span into a
Bezier segment whose control points are consecutive control points of the refined B-spline (Boehm
1980). Rational splines are refined in homogeneous coordinates (w x, w y, w z, w), which is exact.

Knot vectors follow Open CASCADE (and so FreeCAD): distinct ``knots`` with ``mults``; ``flat_knots``
expands them. Non-periodic splines may be clamped (end multiplicity degree+1) or not; their domain is
[t_p, t_n] with n poles. Periodic splines store n poles, their first and last knots are one period T
apart and have equal multiplicity; the flat vector is extended by p+1-m on each side with the knots
of the neighbouring periods, and pole index k means pole k mod n (``flat_knots`` returns the pole
index map). This matches OCCT's ``BSplCLib::KnotSequence``, which the FreeCAD tests check.
"""
import numpy as np


def flat_knots(knots, mults, degree, periodic=False):
    """(flat knot vector, pole index map) for distinct knots with multiplicities.

    The pole index map lists, for every basis function of the flat vector, the index of the stored
    pole it multiplies (the identity unless periodic)."""
    knots = np.asarray(knots, dtype=np.float64)
    mults = np.asarray(mults, dtype=np.int64)
    p = int(degree)
    if knots.ndim != 1 or len(knots) < 2 or len(mults) != len(knots):
        raise ValueError("B-spline: need >= 2 distinct knots with as many multiplicities")
    if not np.all(np.diff(knots) > 0):
        raise ValueError("B-spline: knots must increase strictly")
    if np.any(mults < 1) or np.any(mults[1:-1] > p + 1) or p < 1:
        raise ValueError("B-spline: bad degree %d or multiplicities %s" % (p, mults.tolist()))
    flat = np.repeat(knots, mults)
    if not periodic:
        npoles = len(flat) - p - 1
        if npoles < p + 1:
            raise ValueError("B-spline: %d knots give %d poles, need >= degree+1 = %d"
                             % (len(flat), npoles, p + 1))
        return flat, np.arange(npoles)
    if mults[0] != mults[-1]:
        raise ValueError("periodic B-spline: first and last multiplicities differ (%d, %d)"
                         % (mults[0], mults[-1]))
    period = knots[-1] - knots[0]
    npoles = int(mults[:-1].sum())
    extra = p + 1 - int(mults[0])
    if extra < 0 or npoles < 1:
        raise ValueError("periodic B-spline: multiplicity %d exceeds degree+1" % mults[0])
    # One period of knots repeated as often as the extension needs (a short period can need more
    # than one neighbouring period on each side).
    body = flat[:npoles]
    reps = extra // len(body) + 2
    ext = np.concatenate([body + period * k for k in range(-reps, reps + 1)])
    start = reps * len(body)
    full = ext[start - extra:start + len(flat) + extra]
    nbasis = len(full) - p - 1
    return full, np.arange(nbasis) % npoles


def insert_knot(flat, degree, poles, t, times=1, axis=0):
    """Boehm insertion of knot value t (times times) into a B-spline along ``axis`` of ``poles``.

    ``poles`` holds homogeneous points along its last axis; every other axis is carried along (a
    surface's other direction). Returns (new flat vector, new poles)."""
    flat = np.asarray(flat, dtype=np.float64)
    q = np.moveaxis(np.asarray(poles, dtype=np.float64), axis, 0)
    p = degree
    for _ in range(times):
        k = int(np.searchsorted(flat, t, side="right")) - 1
        k = min(k, len(flat) - p - 2)
        new = np.empty((q.shape[0] + 1,) + q.shape[1:])
        new[:k - p + 1] = q[:k - p + 1]
        new[k + 1:] = q[k:]
        i = np.arange(k - p + 1, k + 1)
        denom = flat[i + p] - flat[i]
        alpha = np.where(denom > 0, (t - flat[i]) / np.where(denom > 0, denom, 1.0), 0.0)
        alpha = alpha.reshape((-1,) + (1,) * (q.ndim - 1))
        new[k - p + 1:k + 1] = (1.0 - alpha) * q[i - 1] + alpha * q[i]
        q = new
        flat = np.insert(flat, k + 1, t)
    return flat, np.moveaxis(q, 0, axis)


def _decompose(flat, degree, poles, axis, lo=None, hi=None):
    """Bezier segments of a (possibly unclamped) B-spline along ``axis``.

    Only spans meeting [lo, hi] (default: the whole domain [t_p, t_n]) are returned, as a list of
    (control points with the axis of length degree+1, (a, b) the span's parameter range)."""
    p = degree
    n = poles.shape[axis]
    dom_lo, dom_hi = flat[p], flat[n]
    lo = dom_lo if lo is None else max(lo, dom_lo)
    hi = dom_hi if hi is None else min(hi, dom_hi)
    values = np.unique(flat[(flat >= lo) & (flat <= hi)])
    values = np.unique(np.concatenate([[lo, hi], values]))
    for t in values:
        # Interior knots need multiplicity p; the range ends need it too, so that an unclamped or a
        # cut spline starts and ends on a Bezier segment boundary.
        m = int(np.count_nonzero(flat == t))
        if m < p:
            flat, poles = insert_knot(flat, p, poles, t, p - m, axis)
    segments = []
    for i in range(p, len(flat) - p - 1):
        a, b = flat[i], flat[i + 1]
        if b > a and a >= lo and b <= hi:
            seg = np.take(poles, np.arange(i - p, i + 1), axis=axis)
            segments.append((seg, (a, b)))
    return segments


def curve_to_bezier(poles, knots, mults, degree, periodic=False, lo=None, hi=None):
    """Bezier segments of a rational B-spline curve.

    ``poles``: (n, d+1) homogeneous points (last column the weight). Returns a list of
    (control points (degree+1, d+1), (t0, t1)) for the spans meeting [lo, hi] (default: all), cut
    exactly at lo and hi."""
    flat, index = flat_knots(knots, mults, degree, periodic)
    poles = np.asarray(poles, dtype=np.float64)[index]
    return _decompose(flat, degree, poles, 0, lo, hi)


def surface_to_bezier(poles, uknots, umults, udegree, vknots, vmults, vdegree,
                      uperiodic=False, vperiodic=False, urange=None, vrange=None):
    """Bezier patches of a rational B-spline surface.

    ``poles``: (nu, nv, 4) homogeneous control points (w x, w y, w z, w). Returns a list of
    (control points (du+1, dv+1, 4), (u0, u1, v0, v1)) covering the parts of the surface within
    ``urange`` x ``vrange`` (default: the whole domain), cut exactly at the range ends."""
    ufl, uidx = flat_knots(uknots, umults, udegree, uperiodic)
    vfl, vidx = flat_knots(vknots, vmults, vdegree, vperiodic)
    poles = np.asarray(poles, dtype=np.float64)[uidx][:, vidx]
    ulo, uhi = urange if urange is not None else (None, None)
    vlo, vhi = vrange if vrange is not None else (None, None)
    out = []
    # Split along u first (fewer, taller strips), then each strip along v.
    for strip, (u0, u1) in _decompose(ufl, udegree, poles, 0, ulo, uhi):
        for patch, (v0, v1) in _decompose(vfl, vdegree, strip, 1, vlo, vhi):
            out.append((np.ascontiguousarray(patch), (u0, u1, v0, v1)))
    return out


def evaluate_bspline_curve(poles, flat, degree, t):
    """de Boor evaluation of a homogeneous B-spline (independent of the extraction, for tests):
    poles (n, d+1), flat knots, t an array in the domain; returns Euclidean points (len(t), d)."""
    poles = np.asarray(poles, dtype=np.float64)
    flat = np.asarray(flat, dtype=np.float64)
    p = degree
    n = len(poles)
    out = []
    for x in np.atleast_1d(t):
        k = int(np.clip(np.searchsorted(flat, x, side="right") - 1, p, n - 1))
        d = poles[k - p:k + 1].copy()
        for r in range(1, p + 1):
            for j in range(p, r - 1, -1):
                i = j + k - p
                den = flat[i + p + 1 - r] - flat[i]
                a = (x - flat[i]) / den if den > 0 else 0.0
                d[j] = (1.0 - a) * d[j - 1] + a * d[j]
        out.append(d[p, :-1] / d[p, -1])
    return np.array(out)
