"""B-spline to rational Bezier extraction by Boehm knot insertion (pure numpy, no FreeCAD).

The paper (sec. 3) works on rational Bezier patches and converts B-spline faces exactly: inserting
every interior knot until its multiplicity equals the degree turns each non-empty knot span into a
Bezier segment whose control points are consecutive control points of the refined B-spline (Boehm
1980). Rational splines are refined in homogeneous coordinates (w x, w y, w z, w), which is exact.

Knot vectors follow Open CASCADE (and so FreeCAD): distinct ``knots`` with ``mults``; ``flat_knots``
expands them. Non-periodic splines may be clamped (end multiplicity degree+1) or not; their domain
is [t_p, t_n] with n poles. Periodic splines store n poles, their first and last knots are one
period T apart and have equal multiplicity; the flat vector is extended by p+1-m on each side with
the knots of the neighbouring periods, and pole index k means pole k mod n (``flat_knots`` returns
the pole index map). This matches OCCT's ``BSplCLib::KnotSequence``, which the FreeCAD tests check.
"""
import numpy as np


def flat_knots(knots, mults, degree, periodic=False, cover=None):
    """(flat knot vector, pole index map) for distinct knots with multiplicities.

    The pole index map lists, for every basis function of the flat vector, the index of the stored
    pole it multiplies (the identity unless periodic). A periodic spline's domain is one period
    [k0, k0 + T], or as many whole periods as needed to contain ``cover`` = (lo, hi) (a face or a
    pcurve may use parameters outside the first period)."""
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
    # Periods a .. b-1 (a <= 0 < b) make the domain [k0 + a T, k0 + b T].
    a, b = 0, 1
    if cover is not None:
        scale = max(abs(knots[0]), abs(knots[-1]), period)
        slack = 1e-12 * scale
        a = min(0, int(np.floor((cover[0] - knots[0] + slack) / period)))
        b = max(1, int(np.ceil((cover[1] - knots[0] - slack) / period)))
    # The knots of one period, repeated as often as the domain and its extension need (a short
    # period can need more than one neighbouring period on each side).
    body = flat[:npoles]
    reps = extra // len(body) + 2
    ext = np.concatenate([body + period * k for k in range(a - reps, b + reps + 1)])
    start = reps * len(body)
    stop = start + (b - a) * len(body) + int(mults[0])
    full = ext[start - extra:stop + extra]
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


def _snap(x, flat, eps):
    """x moved onto the nearest knot when within eps (a face range that misses a knot by rounding
    would otherwise leave a sliver patch of zero width)."""
    k = int(np.argmin(np.abs(flat - x)))
    return flat[k] if abs(flat[k] - x) <= eps else x


def _decompose(flat, degree, poles, axis, lo=None, hi=None):
    """Bezier segments of a (possibly unclamped) B-spline along ``axis``.

    Only the part over [lo, hi] (default and at most: the domain [t_p, t_n]) is returned, as a list
    of (control points with the axis of length degree+1, (a, b) the segment's parameter range).
    The range ends are inserted to multiplicity p (Boehm), which clamps the spline to [lo, hi];
    then every interior knot is raised to multiplicity p in one sweep (Piegl and Tiller, The NURBS
    Book, algorithm A5.6), each span giving one Bezier segment."""
    p = degree
    q = np.moveaxis(np.asarray(poles, dtype=np.float64), axis, 0)
    n = q.shape[0]
    dom_lo, dom_hi = flat[p], flat[n]
    eps = 1e-10 * (dom_hi - dom_lo)
    lo = dom_lo if lo is None else _snap(max(lo, dom_lo), flat, eps)
    hi = dom_hi if hi is None else _snap(min(hi, dom_hi), flat, eps)
    if not hi > lo:
        return []
    for t in (lo, hi):
        m = int(np.count_nonzero(flat == t))
        if m < p:
            flat, q = insert_knot(flat, p, q, t, p - m, 0)
    i0 = int(np.searchsorted(flat, lo, side="right")) - 1
    i1 = int(np.searchsorted(flat, hi, side="left"))
    U = np.concatenate([[lo] * (p + 1), flat[i0 + 1:i1], [hi] * (p + 1)])
    P = q[i0 - p:i1]
    segments = []
    m = len(U) - 1
    a, b = p, p + 1
    cur = P[:p + 1].copy()
    nxt = np.empty_like(cur)
    alphas = np.empty(p)
    while b < m:
        i = b
        while b < m and U[b + 1] == U[b]:
            b += 1
        mult = b - i + 1
        if mult < p:
            numer = U[b] - U[a]
            for j in range(p, mult, -1):
                alphas[j - mult - 1] = numer / (U[a + j] - U[a])
            r = p - mult
            for j in range(1, r + 1):
                save, s = r - j, mult + j
                for k in range(p, s - 1, -1):
                    al = alphas[k - s]
                    cur[k] = al * cur[k] + (1.0 - al) * cur[k - 1]
                if b < m:
                    nxt[save] = cur[p]
        segments.append((cur.copy() if axis == 0 else np.moveaxis(cur, 0, axis).copy(),
                         (U[a], U[b])))
        if b < m:
            nxt[max(p - mult, 0):] = P[b - p + max(p - mult, 0):b + 1]
            cur, nxt = nxt, np.empty_like(nxt)
            a, b = b, b + 1
    return segments


def curve_to_bezier(poles, knots, mults, degree, periodic=False, lo=None, hi=None):
    """Bezier segments of a rational B-spline curve.

    ``poles``: (n, d+1) homogeneous points (last column the weight). Returns a list of
    (control points (degree+1, d+1), (t0, t1)) for the spans meeting [lo, hi] (default: all), cut
    exactly at lo and hi."""
    cover = None if lo is None or hi is None else (lo, hi)
    flat, index = flat_knots(knots, mults, degree, periodic, cover)
    poles = np.asarray(poles, dtype=np.float64)[index]
    return _decompose(flat, degree, poles, 0, lo, hi)


def surface_to_bezier(poles, uknots, umults, udegree, vknots, vmults, vdegree,
                      uperiodic=False, vperiodic=False, urange=None, vrange=None):
    """Bezier patches of a rational B-spline surface.

    ``poles``: (nu, nv, 4) homogeneous control points (w x, w y, w z, w). Returns a list of
    (control points (du+1, dv+1, 4), (u0, u1, v0, v1)) covering the parts of the surface within
    ``urange`` x ``vrange`` (default: the whole domain), cut exactly at the range ends."""
    ufl, uidx = flat_knots(uknots, umults, udegree, uperiodic, urange)
    vfl, vidx = flat_knots(vknots, vmults, vdegree, vperiodic, vrange)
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
