"""Independent reference for the specular tests: eq. (7)-(8) in area form, by tensor Gauss-Legendre.

Pure Python (no numpy, no scipy, none of the library's formulas). The lamp:
 - TUBE (``reference``): the TRUE cylinder's lateral surface, its visible part (outward normal
   facing P: phi in [-phi0, phi0] about the direction toward P, cos(phi0) = r / rho), integrated in
   (x, phi) of L * lobe * cos(alpha) / d^2 * r dx dphi. A cut of a visible interval inside a tube
   is straight across (the chord between the silhouette points; the library's linear-source
   visibility): the planar circular segment between that chord and the surface's edge arc is
   added or removed (by which side of the end plane P is on: the lateral part, the chord plane and
   the end segments bound a solid, so their signed solid angles from P cancel) and integrated in
   its plane in (e, u) of L * lobe * cos(alpha) / d^2.
 - TUBE with ``strip=True``, FLAT: the rectangle (the paper's strip of width 2r through the axis
   facing P; the flat strip in the C-plane) in its own coordinates (x along the axis, s across).
 - LINE: the strip's zero-width limit.
Panels are graded geometrically (ratio 2) away from the lobe's peak (along x from where R meets the
lamp's plane; across, for each outer node, from the lobe's ridge), 16 Gauss-Legendre nodes each.
The tangent plane and Phong's cut-off (R . (Q - P) > 0) are clipped exactly for each outer node,
and where they cross the lamp's long edges are outer panel boundaries, so every panel's integrand
is smooth.
"""
import math

TUBE, FLAT, LINE = 0, 1, 2


def _gauss_legendre(m):
    xs, ws = [], []
    for i in range(1, m + 1):
        x = math.cos(math.pi * (i - 0.25) / (m + 0.5))
        for _ in range(100):
            p0, p1 = 1.0, x
            for k in range(2, m + 1):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            dp = m * (x * p1 - p0) / (x * x - 1.0)
            dx = p1 / dp
            x -= dx
            if abs(dx) < 1e-16:
                break
        xs.append(x)
        ws.append(2.0 / ((1.0 - x * x) * dp * dp))
    return xs, ws


GL_X, GL_W = _gauss_legendre(16)


def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def add(a, b, t=1.0):
    return [a[0] + t * b[0], a[1] + t * b[1], a[2] + t * b[2]]


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def unit(a):
    n = math.sqrt(dot(a, a))
    return [a[0] / n, a[1] / n, a[2] / n]


def mirror(N, V):
    """The mirror direction of the unit view direction V (toward the eye) about the unit N."""
    d = 2.0 * dot(N, V)
    return unit([d * N[k] - V[k] for k in range(3)])


def _graded(lo, hi, centre, h):
    """Breakpoints in [lo, hi]: centre +- h * 2^k (k >= -3), and the ends."""
    pts = {lo, hi}
    c = min(max(centre, lo), hi)
    pts.add(c)
    for sign in (-1.0, 1.0):
        k = -3
        while True:
            x = c + sign * h * 2.0 ** k
            if x <= lo or x >= hi:
                break
            pts.add(x)
            k += 1
    return sorted(pts)


def _gl(f, a, b):
    m, r = 0.5 * (a + b), 0.5 * (b - a)
    return r * sum(w * f(m + r * x) for x, w in zip(GL_X, GL_W))


class Row:
    """One row of a rig, described independently of the C structures."""

    def __init__(self, B, axis, across, kind, radius, luminance, tubes):
        self.B, self.axis, self.across = list(B), unit(axis), unit(across)
        self.normal = cross(self.axis, self.across)
        self.kind, self.r, self.L, self.tubes = kind, radius, luminance, list(tubes)

    def frame(self, P):
        """(plane normal toward P, width direction, distance of P from the axis)."""
        v = sub(P, self.B)
        xp = dot(v, self.axis)
        h = add(v, self.axis, -xp)
        rho = math.sqrt(dot(h, h))
        hh = [c / rho for c in h]
        if self.kind == FLAT:
            return self.normal, self.across, rho
        return hh, cross(self.axis, hh), rho


def pieces(row, intervals):
    out = []
    for t0, t1 in row.tubes:
        if intervals is None:
            out.append((t0, t1))
            continue
        for a, b in intervals:
            lo, hi = max(a, t0), min(b, t1)
            if hi > lo:
                out.append((lo, hi))
    return out


def reference(row, P, N, R, n, normalised=True, intervals=None, strip=False):
    """The specular radiance at P (k0 = 1) by graded tensor Gauss-Legendre in area form; a TUBE
    row is the true cylinder unless strip (the paper's strip through the axis facing P)."""
    if dot(sub(P, row.B), row.normal) <= 0.0:
        return 0.0
    nrm, wdir, rho = row.frame(P)
    if row.kind == TUBE and rho <= row.r:
        return 0.0
    norm = (n + 1.0) / (2.0 * math.pi) if normalised else 1.0
    r = row.r
    # the peak: where R meets the lamp plane (else the axis point of largest R . direction)
    dBP = sub(row.B, P)
    rn = dot(R, nrm)
    if rn < -1e-12:
        t = dot(dBP, nrm) / rn
        H = add(P, R, t)
        xH, sH = dot(sub(H, row.B), row.axis), dot(sub(H, row.B), wdir)
        dist = t
    else:
        xs = [row.tubes[0][0] + (row.tubes[-1][1] - row.tubes[0][0]) * i / 2000.0
              for i in range(2001)]
        xH = max(xs, key=lambda x: dot(R, unit(add(dBP, row.axis, x))))
        sH = 0.0
        dist = math.sqrt(dot(add(dBP, row.axis, xH), add(dBP, row.axis, xH)))
    h = dist / math.sqrt(n + 1.0)

    def lobe(d):
        dd = math.sqrt(dot(d, d))
        c = dot(R, d) / dd
        if c <= 0.0 or dot(N, d) <= 0.0:
            return 0.0, dd
        return norm * c ** n, dd

    # half-planes of (x, s) to keep: f0 + fx x + fs s > 0, for N and R
    clips = []
    for vec in (N, R):
        clips.append((dot(vec, dBP), dot(vec, row.axis), dot(vec, wdir)))
    total = 0.0
    if row.kind == TUBE and not strip:
        return _cylinder(row, P, N, R, lobe, (xH, h), intervals)
    for a, b in pieces(row, intervals):
        if row.kind == LINE:
            def fx(x):
                d = add(dBP, row.axis, x)
                lb, dd = lobe(d)
                return lb * (rho / dd) / (dd * dd)
            brk = _graded(a, b, xH, h)
            for f0, fxx, _ in clips:  # the line's clip points
                if fxx != 0.0 and a < -f0 / fxx < b:
                    brk.append(-f0 / fxx)
            brk = sorted(set(brk))
            total += 2.0 * r * row.L * sum(_gl(fx, u, v) for u, v in zip(brk[:-1], brk[1:]))
            continue
        brk = _graded(a, b, xH, h)
        for f0, fxx, fss in clips:
            for s in (-r, r):
                if fxx != 0.0:
                    x = -(f0 + fss * s) / fxx
                    if a < x < b:
                        brk.append(x)
        brk = sorted(set(brk))

        def srange(x):
            lo, hi = -r, r
            for f0, fxx, fss in clips:
                g = f0 + fxx * x
                if fss > 0.0:
                    lo = max(lo, -g / fss)
                elif fss < 0.0:
                    hi = min(hi, -g / fss)
                elif g <= 0.0:
                    return None
            return (lo, hi) if hi > lo else None

        def ridge(d0):
            """s of the direction nearest to R on the line d0 + s w (seen from P): where the line
            meets R's projection onto the plane (P, line); the lobe's ridge at this x."""
            m = cross(d0, wdir)
            mm = dot(m, m)
            if mm == 0.0:
                return sH
            Rp = add(R, m, -dot(R, m) / mm)
            # d0 + s w = t Rp: least squares in (s, t)
            a11, a12, a22 = dot(wdir, wdir), -dot(wdir, Rp), dot(Rp, Rp)
            b1, b2 = -dot(wdir, d0), dot(Rp, d0)
            det = a11 * a22 - a12 * a12
            if det <= 1e-300:
                return sH
            s_ = (b1 * a22 - a12 * b2) / det
            t_ = (a11 * b2 - a12 * b1) / det
            return s_ if t_ > 0.0 else sH

        def inner(x):
            rng = srange(x)
            if rng is None:
                return 0.0
            base = add(dBP, row.axis, x)

            def fs(s):
                d = add(base, wdir, s)
                lb, dd = lobe(d)
                return lb * (-dot(d, nrm) / dd) / (dd * dd)
            sb = _graded(rng[0], rng[1], ridge(base), h)
            return sum(_gl(fs, u, v) for u, v in zip(sb[:-1], sb[1:]))
        total += row.L * sum(_gl(inner, u, v) for u, v in zip(brk[:-1], brk[1:]))
    return total


def _golden_max(f, lo, hi, iters=60):
    """The maximiser of a unimodal f on [lo, hi] (the lobe's ridge: a hint for the panels)."""
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
        else:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
    return 0.5 * (a + b)


def _trig_intervals(lo, hi, conds):
    """Sub-intervals of [lo, hi] where every g0 + A cos(phi) + B sin(phi) > 0, (g0, A, B) in conds:
    split at the roots, each part tested at its midpoint."""
    pts = [lo, hi]
    for g0, A, B in conds:
        M = math.hypot(A, B)
        if M > abs(g0):
            psi, dd = math.atan2(B, A), math.acos(-g0 / M)
            for ph in (psi + dd, psi - dd):
                ph = math.remainder(ph, 2.0 * math.pi)
                if lo < ph < hi:
                    pts.append(ph)
    pts.sort()
    out = []
    for u, v in zip(pts[:-1], pts[1:]):
        m = 0.5 * (u + v)
        if v > u and all(g0 + A * math.cos(m) + B * math.sin(m) > 0.0 for g0, A, B in conds):
            out.append((u, v))
    return out


def _pieces_with_cuts(row, intervals):
    """(a, b, cut at a, cut at b) per visible piece: a cut is an end that is not the tube's."""
    out = []
    for t0, t1 in row.tubes:
        for a, b in ([(t0, t1)] if intervals is None else intervals):
            lo, hi = max(a, t0), min(b, t1)
            if hi > lo:
                out.append((lo, hi, lo > t0, hi < t1))
    return out


def _cylinder(row, P, N, R, lobe, peak, intervals):
    """The true cylinder's visible lateral surface, cuts straight across (module docstring)."""
    _, h = peak
    r = row.r
    dBP = sub(row.B, P)
    v = sub(P, row.B)
    xp = dot(v, row.axis)
    hv = add(v, row.axis, -xp)
    # the peak along x: where R meets the cylinder (near side), else R's closest approach to it
    dR = add(R, row.axis, -dot(R, row.axis))
    qa, qb, qc = dot(dR, dR), dot(hv, dR), dot(hv, hv) - r * r
    t = -qb / qa if qa > 0.0 else 0.0
    if qa > 0.0 and qb * qb - qa * qc >= 0.0:
        t = (-qb - math.sqrt(qb * qb - qa * qc)) / qa
    xH = xp + max(t, 0.0) * dot(R, row.axis)
    rho = math.sqrt(dot(hv, hv))
    uh = [c / rho for c in hv]
    eh = cross(row.axis, uh)
    phi0 = math.atan2(math.sqrt((rho - r) * (rho + r)), r)
    # half-spaces vec . (Q - P) > 0 as f0 + fx x + fu u + fe e > 0 (Q = B + x axis + u uh + e eh)
    clips = [(dot(w, dBP), dot(w, row.axis), dot(w, uh), dot(w, eh)) for w in (N, R)]
    geo = (r, dBP, uh, eh, phi0, lobe, clips, h, R)
    total = 0.0
    for a, b, cut0, cut1 in _pieces_with_cuts(row, intervals):
        total += _lateral(row, geo, xH, a, b)
        for x, is_cut, sign in ((a, cut0, 1.0), (b, cut1, -1.0)):
            if is_cut:
                # the chord replaces the arc: remove the segment when P is on the piece's side of
                # the end plane (the arc bulges outward, seen from P), add it when beyond
                seg = _segment(row, geo, x)
                total += -seg if (xp - x) * sign > 0.0 else seg
    return row.L * total


def _lateral(row, geo, xH, a, b):
    r, dBP, uh, eh, phi0, lobe, clips, h, R = geo

    def point(x, ph):
        nrm = add([math.cos(ph) * c for c in uh], eh, math.sin(ph))
        return add(add(dBP, row.axis, x), nrm, r), nrm

    def conds(x):
        return [(f0 + fx * x, r * fu, r * fe) for f0, fx, fu, fe in clips]

    brk = _graded(a, b, xH, h)
    for f0, fx, fu, fe in clips:
        if fx == 0.0:
            continue
        for ph in (-phi0, phi0):  # crossings of the silhouette generators
            x = -(f0 + r * (fu * math.cos(ph) + fe * math.sin(ph))) / fx
            if a < x < b:
                brk.append(x)
        for m in (1.0, -1.0):  # tangency of the clip curve to a generator circle
            x = (m * r * math.hypot(fu, fe) - f0) / fx
            if a < x < b:
                brk.append(x)
    brk = sorted(set(brk))

    def inner(x):
        def f(ph):
            d, nrm = point(x, ph)
            lb, dd = lobe(d)
            return lb * (-dot(d, nrm) / dd) / (dd * dd) * r
        out = 0.0
        for lo, hi in _trig_intervals(-phi0, phi0, conds(x)):
            ridge = _golden_max(lambda ph: dot(unit(point(x, ph)[0]), R), lo, hi)
            sb = _graded(lo, hi, ridge, h / r)  # the lobe's width in phi
            out += sum(_gl(f, u, w) for u, w in zip(sb[:-1], sb[1:]))
        return out
    return sum(_gl(inner, u, w) for u, w in zip(brk[:-1], brk[1:]))


def _segment(row, geo, x):
    """Lobe-weighted solid angle of the planar circular segment at x between the chord through the
    silhouette points (u = r cos(phi0)) and the facing arc: in (ph, u), e = r sin(ph),
    u in [r cos(phi0), r cos(ph)], de = r cos(ph) dph (smooth where e = r sin ph nears r)."""
    r, dBP, uh, eh, phi0, lobe, clips, h, R = geo
    base = add(dBP, row.axis, x)
    c0 = r * math.cos(phi0)

    def point(e, u):
        return add(add(base, uh, u), eh, e)

    def inner(ph):
        e = r * math.sin(ph)
        lo, hi = c0, r * math.cos(ph)
        for f0, fx, fu, fe in clips:
            g = f0 + fx * x + fe * e
            if fu > 0.0:
                lo = max(lo, -g / fu)
            elif fu < 0.0:
                hi = min(hi, -g / fu)
            elif g <= 0.0:
                return 0.0
        if not hi > lo:
            return 0.0

        def f(u):
            d = point(e, u)
            lb, dd = lobe(d)
            return lb * abs(dot(d, row.axis)) / (dd * dd * dd)
        um = _golden_max(lambda u: dot(unit(point(e, u)), R), lo, hi)
        sb = _graded(lo, hi, um, h)
        return r * math.cos(ph) * sum(_gl(f, u, w) for u, w in zip(sb[:-1], sb[1:]))
    pm = _golden_max(lambda ph: dot(unit(point(r * math.sin(ph), 0.5 * (c0 + r))), R),
                     -phi0, phi0)
    brk = _graded(-phi0, phi0, pm, h / r)
    for f0, fx, fu, fe in clips:  # where a clip line meets the arc: kinks of inner
        for lo, hi in _trig_intervals(-phi0, phi0, [(f0 + fx * x, r * fu, r * fe)]):
            brk += [p_ for p_ in (lo, hi) if -phi0 < p_ < phi0]
    brk = sorted(set(brk))
    return sum(_gl(inner, u, w) for u, w in zip(brk[:-1], brk[1:]))
