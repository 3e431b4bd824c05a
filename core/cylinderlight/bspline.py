"""B-spline to rational Bezier extraction by Boehm knot insertion (pure numpy, no FreeCAD).

The paper (sec. 3) works on rational Bezier patches and converts B-spline faces exactly: inserting
every interior knot until its multiplicity equals the degree turns each non-empty knot span into a
Bezier segment whose control points are consecutive control points of the refined B-spline (Boehm
1980). Rational splines are refined in homogeneous coordinates (w x, w y, w z, w), which is exact.
``insert_knot`` is that insertion; the extraction (``curve_to_bezier``, ``surface_to_bezier``)
computes the same refined control points directly as blossom values, vectorised over all spans
(see ``_segments``), which is much faster in numpy than one insertion at a time.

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


def _segments(flat, degree, poles, lo=None, hi=None):
    """Bezier segments of a (possibly unclamped) B-spline along the first axis of ``poles``.

    Returns (control points (S, degree+1, ...), ranges (S, 2)) for the non-empty spans meeting
    [lo, hi] (default and at most: the domain [t_p, t_n]), each cut to [lo, hi].

    Inserting every knot of a span's ends to multiplicity p (Boehm) leaves as that span's Bezier
    points the blossom values b(a^(p-k), b^k), k = 0..p, a and b the span's ends (Ramshaw's polar
    form; the NURBS Book, sec. 5.4). They are computed here directly, by the de Boor recursion with
    argument t_r = a for r <= p - k and b after, for all spans and all k at once: the same numbers
    as the insertion, in p vectorised steps instead of one Python loop per inserted knot. A cut at
    lo or hi just replaces a or b, so unclamped ends and face ranges need no special case."""
    p = degree
    q = np.asarray(poles, dtype=np.float64)
    n = q.shape[0]
    dom_lo, dom_hi = flat[p], flat[n]
    eps = 1e-10 * (dom_hi - dom_lo)
    lo = dom_lo if lo is None else _snap(max(lo, dom_lo), flat, eps)
    hi = dom_hi if hi is None else _snap(min(hi, dom_hi), flat, eps)
    i = np.arange(p, n)
    a, b = np.maximum(flat[i], lo), np.minimum(flat[i + 1], hi)
    keep = (flat[i + 1] > flat[i]) & (b > a)
    i, a, b = i[keep], a[keep], b[keep]
    rest = q.shape[1:]
    # d[s, k, jo] = d_{i-p+jo} for span s and Bezier index k.
    d = np.repeat(q[i[:, None] + np.arange(-p, 1)][:, None], p + 1, axis=1)
    k = np.arange(p + 1)
    for r in range(1, p + 1):
        jo = np.arange(r, p + 1)
        j = i[:, None] + jo - p
        uj, ur = flat[j], flat[j + p + 1 - r]
        t = np.where(r <= p - k, a[:, None], b[:, None])
        alpha = (t[:, :, None] - uj[:, None, :]) / (ur - uj)[:, None, :]
        alpha = alpha.reshape(alpha.shape + (1,) * len(rest))
        d[:, :, jo] = (1.0 - alpha) * d[:, :, jo - 1] + alpha * d[:, :, jo]
    return d[:, :, p], np.column_stack([a, b])


def curve_to_bezier(poles, knots, mults, degree, periodic=False, lo=None, hi=None):
    """Bezier segments of a rational B-spline curve.

    ``poles``: (n, d+1) homogeneous points (last column the weight). Returns a list of
    (control points (degree+1, d+1), (t0, t1)) for the spans meeting [lo, hi] (default: all), cut
    exactly at lo and hi."""
    cover = None if lo is None or hi is None else (lo, hi)
    flat, index = flat_knots(knots, mults, degree, periodic, cover)
    poles = np.asarray(poles, dtype=np.float64)[index]
    cps, ranges = _segments(flat, degree, poles, lo, hi)
    return [(cp, (t0, t1)) for cp, (t0, t1) in zip(cps, ranges)]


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
    # Along u for all rows of poles at once, then along v for all u-segments at once.
    su, ur = _segments(ufl, udegree, poles, ulo, uhi)              # (Su, p+1, nv, 4)
    sv, vr = _segments(vfl, vdegree, np.moveaxis(su, 2, 0), vlo, vhi)  # (Sv, q+1, Su, p+1, 4)
    patches = np.moveaxis(sv, (0, 1, 2, 3), (1, 3, 0, 2))          # (Su, Sv, p+1, q+1, 4)
    return [(np.ascontiguousarray(patches[a, b]), (ur[a, 0], ur[a, 1], vr[b, 0], vr[b, 1]))
            for a in range(len(ur)) for b in range(len(vr))]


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
