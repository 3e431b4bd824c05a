"""Independent reference for the specular tests: eq. (7)-(8) in area form, by tensor Gauss-Legendre.

Pure Python (no numpy, no scipy, none of the library's formulas): the lamp rectangle (the tube's
rectangle of width 2r through the axis rotated to face P, or the flat strip in the C-plane) is
integrated in its own coordinates (x along the axis, s across) of
L * lobe(cos theta) * cos(alpha) / d^2 dx ds, on panels graded geometrically (ratio 2) away from the
lobe's peak (along x from where R meets the lamp's plane; along s, for each x, from the lobe's
ridge, the point of that cross line nearest to R in angle), 16 Gauss-Legendre nodes each. The
tangent plane and Phong's cut-off (R . (Q - P) > 0) are half-planes of (x, s): for each x node the
s range is clipped exactly, and their crossings of the rectangle's long edges are x panel
boundaries, so every panel's integrand is smooth.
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


def reference(row, P, N, R, n, normalised=True, intervals=None):
    """The specular radiance at P (k0 = 1) by graded tensor Gauss-Legendre in area form."""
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
