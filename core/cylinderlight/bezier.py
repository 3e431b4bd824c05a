"""Rational Bezier algebra on homogeneous control points, in numpy.

A patch of degrees (du, dv) is an array ``cp`` of shape (du+1, dv+1, 4) holding
P[i][j] = (w x, w y, w z, w), i along u, j along v (the layout of ``PatchSet`` and of the C
library's ``core/clib/bezier.h``). A rational curve of degree n in d dimensions is an array
(n+1, d+1) whose last column is the weight. Working in homogeneous coordinates makes subdivision
and affine maps exact: the rational patch is the perspective image of a polynomial patch in R^4
(paper, sec. 3: surfaces are rational Bezier patches and control points are transformed, never the
surface samples).

Evaluation is vectorised over many parameters. Normals are robust at collapsed edges (sphere and
cone poles): where dP/du x dP/dv vanishes the limit normal is taken by stepping into the patch, as
``cl_bez_normal`` in C does; the result is never NaN for a patch that has any area near the point.
"""
import math

import numpy as np


def bernstein(n, t):
    """Bernstein basis B_{k,n}(t) = C(n, k) t^k (1 - t)^(n - k), k = 0..n, for an array of t:
    shape (len(t), n+1). For t in [0, 1] and n <= 32 every factor is positive, so the product
    form is accurate to a few ulps."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
    k = np.arange(n + 1)
    return _binomials(n) * t ** k * (1.0 - t) ** (n - k)


_BINOMIALS = {}


def _binomials(n):
    if n not in _BINOMIALS:
        _BINOMIALS[n] = np.array([math.comb(n, k) for k in range(n + 1)], dtype=np.float64)
    return _BINOMIALS[n]


def bernstein_derivative(n, t, order=1):
    """The order-th derivative d^r/dt^r of B_{k,n}(t), shape (len(t), n+1): applying
    d/dt B_{k,m} = m (B_{k-1,m-1} - B_{k,m-1}) r times, B_{k,n}^(r) = n!/(n-r)! sum_i (-1)^(r-i)
    C(r, i) B_{k-i,n-r}; zero when r > n."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if order > n:
        return np.zeros((len(t), n + 1))
    d = bernstein(n - order, t)
    for m in range(n - order + 1, n + 1):
        up = np.zeros((len(t), m + 1))
        up[:, 1:] += m * d
        up[:, :-1] -= m * d
        d = up
    return d


def _homogeneous_and_derivatives(cp, u, v):
    """Homogeneous H, H_u, H_v at each (u[k], v[k]): three arrays (N, 4)."""
    du, dv = cp.shape[0] - 1, cp.shape[1] - 1
    bu, bv = bernstein(du, u), bernstein(dv, v)
    dbu, dbv = bernstein_derivative(du, u), bernstein_derivative(dv, v)
    # Contract v first: C[k, i, c] = sum_j bv[k, j] cp[i, j, c].
    cv = np.einsum('kj,ijc->kic', bv, cp)
    cdv = np.einsum('kj,ijc->kic', dbv, cp)
    h = np.einsum('ki,kic->kc', bu, cv)
    hu = np.einsum('ki,kic->kc', dbu, cv)
    hv = np.einsum('ki,kic->kc', bu, cdv)
    return h, hu, hv


def homogeneous_taylor(cp, u, v, order):
    """Taylor coefficients of the homogeneous patch H = (w P, w) at (u[k], v[k]) up to total
    degree `order`: an array (order+1, order+1, N, 4) holding d^(i+j) H / du^i dv^j / (i! j!) at
    [i, j] for i + j <= order (zero elsewhere). H is polynomial, so these are exact sums of
    Bernstein derivatives; the rational point's series follows by dividing by w's (jets.py)."""
    cp = np.asarray(cp, dtype=np.float64)
    u, v = np.broadcast_arrays(np.atleast_1d(u).astype(float), np.atleast_1d(v).astype(float))
    du, dv = cp.shape[0] - 1, cp.shape[1] - 1
    out = np.zeros((order + 1, order + 1, len(u), 4))
    bv = [bernstein_derivative(dv, v, j) / math.factorial(j) for j in range(order + 1)]
    for i in range(order + 1):
        bu = bernstein_derivative(du, u, i) / math.factorial(i)
        cu = np.einsum('ki,ijc->kjc', bu, cp)
        for j in range(order + 1 - i):
            out[i, j] = np.einsum('kj,kjc->kc', bv[j], cu)
    return out


def evaluate(cp, u, v):
    """Euclidean points of the patch (eq. (3)) at parameters (u[k], v[k]) in [0,1]^2: shape
    (N, 3)."""
    cp = np.asarray(cp, dtype=np.float64)
    u, v = np.broadcast_arrays(np.atleast_1d(u).astype(float), np.atleast_1d(v).astype(float))
    bu, bv = bernstein(cp.shape[0] - 1, u), bernstein(cp.shape[1] - 1, v)
    h = np.einsum('ki,kj,ijc->kc', bu, bv, cp)
    return h[:, :3] / h[:, 3:4]


def derivatives(cp, u, v):
    """Point P, dP/du and dP/dv at (u[k], v[k]): three arrays (N, 3).

    Quotient rule on the homogeneous patch H = (w P, w): P_u = (H_u[:3] - w_u P) / w."""
    cp = np.asarray(cp, dtype=np.float64)
    u, v = np.broadcast_arrays(np.atleast_1d(u).astype(float), np.atleast_1d(v).astype(float))
    h, hu, hv = _homogeneous_and_derivatives(cp, u, v)
    w = h[:, 3:4]
    p = h[:, :3] / w
    pu = (hu[:, :3] - hu[:, 3:4] * p) / w
    pv = (hv[:, :3] - hv[:, 3:4] * p) / w
    return p, pu, pv


def control_scale(cp):
    """Diagonal of the Euclidean control points' bounding box (a length scale of the patch)."""
    lo, hi = bounds(cp)
    return float(np.linalg.norm(hi - lo))


def normal(cp, u, v, steps=tuple(1e-6 * 4.0 ** k for k in range(10))):
    """Unit normals dP/du x dP/dv at (u[k], v[k]): shape (N, 3).

    Where the cross product vanishes (a collapsed edge: pole of a sphere or apex of a cone) the
    limit normal is approached by stepping toward the patch centre, u + (0.5 - u) 2h, with growing
    h (the stepping of cl_bez_normal; the test for "vanishes" is stricter, see below). A point whose
    neighbourhood has no area gets a zero vector (never NaN); ``degenerate_patch`` reports such
    patches before they reach the renderer."""
    cp = np.asarray(cp, dtype=np.float64)
    u, v = np.broadcast_arrays(np.atleast_1d(u).astype(float), np.atleast_1d(v).astype(float))
    out = np.zeros((len(u), 3))
    todo = np.arange(len(u))
    # |Pu x Pv| = |Pu| |Pv| sin(angle). At a pole the short derivative is rounding noise of about
    # 1e-16 of the patch size in a random direction (so the angle test alone is fooled); the
    # cross product "vanishes" when the short derivative's component across the long one is below
    # 1e-10 of the patch size.
    scale = max(control_scale(cp), 1e-300)
    for h in (0.0,) + tuple(steps):
        uu = u[todo] + (0.5 - u[todo]) * 2.0 * h
        vv = v[todo] + (0.5 - v[todo]) * 2.0 * h
        _, pu, pv = derivatives(cp, uu, vv)
        n = np.cross(pu, pv)
        length = np.linalg.norm(n, axis=1)
        longer = np.maximum(np.linalg.norm(pu, axis=1), np.linalg.norm(pv, axis=1))
        ok = np.isfinite(length) & (length > 1e-10 * scale * longer)
        out[todo[ok]] = n[ok] / length[ok, None]
        todo = todo[~ok]
        if not len(todo):
            break
    return out


def split_u(cp, t):
    """de Casteljau split along u at t: (left over [0, t], right over [t, 1]), both (du+1, dv+1, 4).

    Exact in homogeneous coordinates (the rational patch splits with its weights)."""
    cp = np.asarray(cp, dtype=np.float64)
    n = cp.shape[0] - 1
    left, right = np.empty_like(cp), np.empty_like(cp)
    work = cp.copy()
    left[0], right[n] = work[0], work[n]
    for r in range(1, n + 1):
        work = (1.0 - t) * work[:-1] + t * work[1:]
        left[r], right[n - r] = work[0], work[-1]
    return left, right


def split_v(cp, t):
    """de Casteljau split along v at t: (lower over [0, t], upper over [t, 1])."""
    a, b = split_u(np.swapaxes(cp, 0, 1), t)
    return np.swapaxes(a, 0, 1).copy(), np.swapaxes(b, 0, 1).copy()


def _sub_range_u(cp, a, b):
    """The part of the patch over u in [a, b], re-parametrised to [0, 1]."""
    if b < 1.0:
        cp = split_u(cp, b)[0]
    if a > 0.0:
        cp = split_u(cp, a / b)[1]
    return cp


def sub_patch(cp, u0, u1, v0, v1):
    """The sub-patch over [u0, u1] x [v0, v1] of [0,1]^2, re-parametrised to [0,1]^2."""
    if not (0.0 <= u0 < u1 <= 1.0 and 0.0 <= v0 < v1 <= 1.0):
        raise ValueError("sub_patch: need 0 <= u0 < u1 <= 1 and 0 <= v0 < v1 <= 1, got %r"
                         % ((u0, u1, v0, v1),))
    cp = _sub_range_u(np.asarray(cp, dtype=np.float64), u0, u1)
    cp = np.swapaxes(_sub_range_u(np.swapaxes(cp, 0, 1), v0, v1), 0, 1)
    return np.ascontiguousarray(cp)


def bounds(cp):
    """Axis-aligned bounds (lo, hi) of the Euclidean control points; with positive weights the patch
    lies in their convex hull, hence in this box."""
    cp = np.asarray(cp, dtype=np.float64).reshape(-1, 4)
    e = cp[:, :3] / cp[:, 3:4]
    return e.min(axis=0), e.max(axis=0)


def convex_hull_2d(points):
    """Convex hull of 2-D points (Andrew's monotone chain), counter-clockwise, no repeated vertex.

    Collinear points on the hull's edges are dropped; fewer than 3 distinct points come back as they
    are (sorted, unique)."""
    pts = np.unique(np.asarray(points, dtype=np.float64).reshape(-1, 2), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        chain = []
        for p in seq:
            while len(chain) >= 2:
                a, b = chain[-2], chain[-1]
                if (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) > 0.0:
                    break
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def hull_zero_range(d, along=0):
    """Bezier clipping (Nishita, Sederberg, Kakimoto 1990) of a scalar Bezier function.

    ``d`` has shape (du+1, dv+1) (values of a plane at the control points, eq. (5)-(6) of the paper
    in homogeneous form). The convex hull of the points (i/du, d[i][j]) over all j (along = 0, or
    the same over v for along = 1) meets the axis d = 0 on a parameter range [lo, hi] that contains
    every root; returns (lo, hi) or None when the hull misses zero. Mirrors cl_bez_clip_range."""
    d = np.asarray(d, dtype=np.float64)
    if along == 1:
        d = d.T
    n = d.shape[0] - 1
    ts = np.arange(n + 1) / max(n, 1)
    pts = np.column_stack([np.repeat(ts, 2), np.column_stack([d.min(1), d.max(1)]).ravel()])
    hull = convex_hull_2d(pts)
    if len(hull) == 1:
        return (hull[0, 0], hull[0, 0]) if hull[0, 1] == 0.0 else None
    crossings = []
    m = len(hull)
    for k in range(m if m > 2 else 1):
        (x0, y0), (x1, y1) = hull[k], hull[(k + 1) % m]
        if y0 == 0.0:
            crossings.append(x0)
        if y1 == 0.0:
            crossings.append(x1)
        if (y0 < 0.0 < y1) or (y1 < 0.0 < y0):
            crossings.append(x0 + (x1 - x0) * y0 / (y0 - y1))
    if not crossings:
        return None
    return min(crossings), max(crossings)


def degenerate_patch(cp, samples=8):
    """Why the patch is unusable, or None: non-finite values, non-positive weights, or no area.

    Area is estimated by the midpoint rule on a samples x samples grid of |P_u x P_v|, compared with
    the control points' size squared (1e-12 relative): a patch with all control points collinear or
    coincident has none. Collapsed edges (poles) are fine, they only lose area on a line."""
    cp = np.asarray(cp, dtype=np.float64)
    if cp.ndim != 3 or cp.shape[2] != 4 or cp.shape[0] < 2 or cp.shape[1] < 2:
        return "control point array of shape %r (need (du+1, dv+1, 4), du, dv >= 1)" % (cp.shape,)
    if not np.all(np.isfinite(cp)):
        return "non-finite control point or weight"
    w = cp[..., 3]
    if np.any(w <= 0.0):
        return "non-positive weight %g" % w.min()
    if not np.all(np.isfinite(cp[..., :3] / w[..., None])):
        return "control point overflows when divided by its weight"
    t = (np.arange(samples) + 0.5) / samples
    uu, vv = np.meshgrid(t, t, indexing='ij')
    _, pu, pv = derivatives(cp, uu.ravel(), vv.ravel())
    area = np.linalg.norm(np.cross(pu, pv), axis=1).mean()
    scale = control_scale(cp)
    if not area > 1e-12 * scale * scale:
        return "zero area (degenerate patch, size %.3g)" % scale
    return None


def curve_evaluate(cp, t):
    """Points of a rational Bezier curve (n+1, d+1) (last column the weight) at t: shape (N, d)."""
    cp = np.asarray(cp, dtype=np.float64)
    h = bernstein(cp.shape[0] - 1, t) @ cp
    return h[:, :-1] / h[:, -1:]


def curve_split(cp, t):
    """de Casteljau split of a rational Bezier curve at t: (left over [0, t], right over [t, 1])."""
    cp = np.asarray(cp, dtype=np.float64)
    a, b = split_u(cp[:, None, :], t)
    return a[:, 0, :], b[:, 0, :]
