"""Specular reflection of the tubes (paper sec. 6, eq. (7)-(10)): cl_row_specular against an
independent area quadrature (tests/_specular_util.py), the mirror limit, smoothness, the far lobe,
eq. (10)."""
import math
import random
import threading

import pytest

import _specular_util as U

from cylinderlight import specular as S
from cylinderlight.illuminance import row_illuminance
from cylinderlight.lamps import Rig

L = 10000.0
RADIUS = 0.013
B = [-1.5, 0.3, 1.8]
TUBES = [(0.0, 0.6), (0.65, 1.25), (1.3, 1.9)]
NS = [1, 10, 100, 1e3, 1e4, 1e5, 1e6]
KIND_NAMES = {U.TUBE: "tube", U.FLAT: "flat", U.LINE: "line"}


def make(kind=U.TUBE):
    row = U.Row(B, [1, 0, 0], [0, -1, 0], kind, RADIUS, L, TUBES)
    rig = Rig(row.B, row.axis, row.across, [0.0], [t[0] for t in TUBES], [t[1] for t in TUBES],
              RADIUS, L, kind=KIND_NAMES[kind])
    return row, rig


def random_config(rng):
    """A point below the row, its mirror direction aimed near a tube, a view and the normal."""
    P = [rng.uniform(-1.0, 1.0), rng.uniform(-0.8, 0.8), rng.uniform(0.0, 0.8)]
    T = [B[0] + rng.uniform(-0.1, 2.0), B[1] + rng.uniform(-0.03, 0.03),
         B[2] + rng.uniform(-0.01, 0.01)]
    R = U.unit(U.sub(T, P))
    while True:
        V = U.unit([rng.gauss(0, 1) for _ in range(3)])
        if U.dot(V, R) > -0.7:
            break
    return P, U.unit(U.add(V, R)), R


def random_intervals(rng):
    x = sorted(rng.uniform(-0.1, 2.0) for _ in range(4))
    return [(x[0], x[1]), (x[2], x[3])]


def within(value, ref, tol, M=L):
    """The error contract of specular.h: |I - I_exact| <= tol I_exact + tol^2 M."""
    return abs(value - ref) <= tol * ref + tol * tol * M


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("shadowed", [False, True])
def test_matches_area_quadrature(n, shadowed):
    rng = random.Random(int(n) * 7 + shadowed)
    row, rig = make()
    for _ in range(4):
        P, N, R = random_config(rng)
        iv = random_intervals(rng) if shadowed else None
        ref = U.reference(row, P, N, R, n, intervals=iv)
        for tol in (1e-2, 1e-3, 1e-5):
            v = S.row_specular(rig.struct, 0, P, N, R, n, intervals=iv, tol=tol)
            assert within(v, ref, tol), (P, N, R, iv, tol, v, ref)


@pytest.mark.parametrize("method, ns", [
    (S.SPEC_CONTOUR, [0, 1, 3.5, 64, 1e3, 1e5, 1e6]),
    (S.SPEC_ARVO, [0, 1, 2, 7, 30, 64]),
    (S.SPEC_ASYMPTOTIC, [1e3, 2e4, 1e5, 1e6]),
])
def test_each_method(method, ns):
    """Each method alone (the contour method is the fallback of the others) within tolerance, and
    each is really used where it applies."""
    rng = random.Random(method)
    row, rig = make()
    used = 0
    for n in ns:
        for _ in range(3):
            P, N, R = random_config(rng)
            st = S.SpecularStats()
            ref = U.reference(row, P, N, R, n)
            v = S.row_specular(rig.struct, 0, P, N, R, n, tol=1e-4, methods=method, stats=st)
            assert within(v, ref, 1e-4), (n, P, N, R, v, ref)
            used += {S.SPEC_CONTOUR: st.by_contour, S.SPEC_ARVO: st.by_arvo,
                     S.SPEC_ASYMPTOTIC: st.by_asymptotic}[method]
            if method != S.SPEC_CONTOUR:
                assert st.by_contour == 0 or method == S.SPEC_ASYMPTOTIC
    assert used > 0


@pytest.mark.parametrize("kind", [U.FLAT, U.LINE])
@pytest.mark.parametrize("n", [1, 100, 1e4, 1e6])
def test_flat_strip_and_line(kind, n):
    rng = random.Random(kind * 31 + int(n))
    row, rig = make(kind)
    for _ in range(3):
        P, N, R = random_config(rng)
        iv = random_intervals(rng)
        ref = U.reference(row, P, N, R, n, intervals=iv)
        v = S.row_specular(rig.struct, 0, P, N, R, n, intervals=iv, tol=1e-3)
        # a line has no area: its largest value is the lobe's peak across the line (specular.h)
        rho = math.hypot(P[1] - B[1], P[2] - B[2])
        M = L if kind == U.FLAT else L * 2 * RADIUS / rho * math.sqrt((n + 1) / (2 * math.pi))
        assert within(v, ref, 1e-3, M), (P, N, R, v, ref)


@pytest.mark.parametrize("n", [1, 100, 2e4])
def test_paper_lobe(n):
    """normalised=False is the paper's eq. (7)-(9): cos^n without (n+1)/(2 pi)."""
    rng = random.Random(3)
    row, rig = make()
    P, N, R = random_config(rng)
    ref = U.reference(row, P, N, R, n, normalised=False)
    v = S.row_specular(rig.struct, 0, P, N, R, n, normalised=False, tol=1e-3)
    assert within(v, ref, 1e-3, L * 2 * math.pi / (n + 1))


def test_method_switches_are_continuous():
    """Across n = 64 (closed form -> others) and n = 50 (where the asymptotic form starts) the
    result moves only as much as the lobe does."""
    rng = random.Random(11)
    row, rig = make()
    for _ in range(5):
        P, N, R = random_config(rng)
        for n in (64, 50):
            a = S.row_specular(rig.struct, 0, P, N, R, n - 1e-9, tol=1e-4)
            b = S.row_specular(rig.struct, 0, P, N, R, n, tol=1e-4)
            c = S.row_specular(rig.struct, 0, P, N, R, n + 1e-9, tol=1e-4)
            for x in (a, c):
                assert abs(x - b) <= 2e-4 * b + 2e-8 * L


# --- a line of floor points under one tube, seen from an eye: the stripe ------------------------
EYE = [0.0, -2.0, 1.5]
UP = [0.0, 0.0, 1.0]


def floor_point(y):
    P = [0.0, y, 0.0]
    return P, U.mirror(UP, U.unit(U.sub(EYE, P)))


def bisect(f, a, b, it=60):
    fa = f(a)
    for _ in range(it):
        m = 0.5 * (a + b)
        fm = f(m)
        if (fm > 0) == (fa > 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


def mirror_s(row, y):
    """Width coordinate s where the mirror ray from floor point y meets the lamp rectangle."""
    P, R = floor_point(y)
    nrm, wdir, _ = row.frame(P)
    t = U.dot(U.sub(row.B, P), nrm) / U.dot(R, nrm)
    return U.dot(U.sub(U.add(P, R, t), row.B), wdir)


def test_mirror_limit_stripe_edges():
    """As n grows the stripe's edges (value L/2) converge to the exact mirror image of the tube's
    rectangle (where R crosses its long edges), the soft edge narrows like 1/sqrt(n), and the
    inside tends to L."""
    row, rig = make()
    y0, y1 = -1.05, -0.85  # brackets the stripe (the mirror point of the tube is y ~ -0.954)
    edges = sorted(bisect(lambda y: mirror_s(row, y) - s, y0, y1) for s in (-RADIUS, RADIUS))
    width = edges[1] - edges[0]
    mid = 0.5 * (edges[0] + edges[1])
    dist, soft = [], []
    for n in (1e5, 1e6, 1e7, 1e9):
        def level(q):
            def f(y):
                P, R = floor_point(y)
                return S.row_specular(rig.struct, 0, P, UP, R, n, tol=1e-6) - q * L
            return f
        assert level(0.5)(mid) > 0
        half = [bisect(level(0.5), y0, mid), bisect(level(0.5), mid, y1)]
        dist.append(max(abs(half[0] - edges[0]), abs(half[1] - edges[1])))
        soft.append(bisect(level(0.75), y0, mid) - bisect(level(0.25), y0, mid))
    assert all(b <= a for a, b in zip(dist, dist[1:])) and dist[-1] < 1e-4 * width, dist
    for a, b in zip(soft, soft[1:3]):  # 1e5 -> 1e6 -> 1e7: the edge narrows by sqrt(10) each
        assert b / a == pytest.approx(10 ** -0.5, rel=0.1), soft
    assert 0 < soft[-1] < 1e-2 * width
    P, R = floor_point(mid)
    assert S.row_specular(rig.struct, 0, P, UP, R, 1e9, tol=1e-6) == pytest.approx(L, rel=1e-6)
    P, R = floor_point(edges[0] - 0.1 * width)  # just off the mirror image: dark
    assert S.row_specular(rig.struct, 0, P, UP, R, 1e9, tol=1e-6) < 1e-6 * L


@pytest.mark.parametrize("n", [1e3, 2e4, 1e6])
def test_profile_smooth(n):
    """Along a line of points across the stripe: no NaN, values in [0, L], one peak (rising then
    falling, no band steps), second differences as small as a smooth profile's."""
    row, rig = make()
    ys = [-1.0 + 0.1 * i / 1000 for i in range(1001)]
    vs = []
    for y in ys:
        P, R = floor_point(y)
        vs.append(S.row_specular(rig.struct, 0, P, UP, R, n, tol=1e-3))
    assert all(math.isfinite(v) and 0.0 <= v <= L * (1 + 1e-12) for v in vs)
    k = max(range(len(vs)), key=vs.__getitem__)
    d1 = [b - a for a, b in zip(vs, vs[1:])]
    assert all(d >= 0 for d in d1[:k]) and all(d <= 0 for d in d1[k:])
    d2 = max(abs(a - 2 * b + c) for a, b, c in zip(vs, vs[1:], vs[2:]))
    assert d2 < 0.1 * max(abs(d) for d in d1)


@pytest.mark.parametrize("n", [1e4, 1e6, 1e9])
@pytest.mark.parametrize("strip", [False, True])
def test_narrow_highlights_are_not_lost(n, strip):
    """R aimed at a lamp's corner at a tube's end and into a 0.2 mm visible sliver: highlights far
    narrower than any fixed sampling of the lamp keep their value (the lobe is integrated, not
    sampled). The lamp: the true cylinder (its corner: a silhouette point on an end circle), or
    the paper's strip through the axis facing P (SPEC_STRIP; its corner: the rectangle's)."""
    row, rig = make()
    P, N = [0.0, -0.2, 0.1], [0.0, 0.0, 1.0]
    nrm, wdir, rho = row.frame(P)
    methods = S.SPEC_ALL | (S.SPEC_STRIP if strip else 0)
    c = 0.0 if strip else RADIUS / rho  # the lamp's plane: r c toward P; edges r sqrt(1 - c^2) out

    def lamp_point(x, side):
        q = U.add(U.add(row.B, row.axis, x), nrm, RADIUS * c)  # side 0: inside a cut sliver
        return U.add(q, wdir, side * RADIUS * math.sqrt(1.0 - c * c))
    cases = [(lamp_point(0.6, 1), None, 1), (lamp_point(1.9, -1), None, -1),
             (lamp_point(1.0001, 0), [(1.0, 1.0002)], 0)]
    for T, iv, side in cases:
        R = U.unit(U.sub(T, P))
        ref = U.reference(row, P, N, R, n, intervals=iv, strip=strip)
        v = S.row_specular(rig.struct, 0, P, N, R, n, intervals=iv, tol=1e-4, methods=methods)
        assert ref > 1e-3 * L and within(v, ref, 1e-4), (T, v, ref)
        if iv is None and n >= 1e6:  # the lobe far narrower than the tube
            if not strip:
                # the true cylinder's end circle touches its silhouette there (both lie in the
                # tangent plane through P): a smooth convex outline holds at most half the lobe
                assert 0.0 < v <= 0.5 * L * (1.0 + 1e-4)
                continue
            # R on the strip's corner: the lobe's share on the lamp tends to the corner's angle
            # seen from P (between the edges' tangents there, projected normal to R) over 2 pi
            def tangent(e):
                return U.unit(U.add(e, R, -U.dot(e, R)))
            ta = tangent([-c for c in row.axis])
            tw = tangent([-c * side for c in wdir])
            share = math.acos(U.dot(ta, tw)) / (2 * math.pi)
            assert v == pytest.approx(share * L, rel=1e-3)


def test_far_lobe_consistent_zero():
    """Turning R away from the tube: the value decays monotonically, never negative, accurate
    while above the floor, and exactly 0 once the row is outside the cone of eq. (10)."""
    row, rig = make()
    P, N = [0.0, 0.0, 0.2], [0.0, 0.0, 1.0]
    R0 = U.unit(U.sub([-1.2, 0.3, 1.8], P))
    for n in (100, 2e4, 1e6):
        prev = math.inf
        for i in range(60):
            a = 0.02 * i * (100 / n) ** 0.5 * 3
            c, s = math.cos(a), math.sin(a)
            R = U.unit([R0[0], c * R0[1] - s * R0[2], s * R0[1] + c * R0[2]])
            v = S.row_specular(rig.struct, 0, P, N, R, n, tol=1e-3)
            cone = S.row_in_specular_cone(rig.struct, 0, P, R, n, tol=1e-3)
            assert v >= 0.0 and v <= prev * (1 + 1e-9)
            prev = v
            if not cone:
                assert v == 0.0
            if i % 6 == 0:
                ref = U.reference(row, P, N, R, n)
                assert within(v, ref, 1e-3)


def test_cone_is_conservative():
    """A row that cl_row_in_specular_cone skips holds less than tol^2/2 of the lobe."""
    rng = random.Random(5)
    row, rig = make()
    skipped = 0
    for i in range(40):
        P, N, R = random_config(rng)
        R = U.unit(U.add(R, [rng.gauss(0, 0.02) for _ in range(3)]))
        n = [100, 1e4, 1e6][i % 3]
        tol = 1e-2
        if not S.row_in_specular_cone(rig.struct, 0, P, R, n, tol):
            skipped += 1
            assert U.reference(row, P, N, R, n) <= 0.5 * tol * tol * L
            assert S.row_specular(rig.struct, 0, P, N, R, n, tol=tol) == 0.0
    assert skipped > 3


def test_row_range_bounds_every_row_in_the_cone():
    """eq. (10)'s box across the rows contains every row the per-row cone test keeps, and is not
    much wider where the cone's trace lies within the rig (the box ignores the tubes' ends)."""
    rng = random.Random(8)
    offsets = [-1.0 + 0.004 * i for i in range(501)]
    rig = Rig(B, [1, 0, 0], [0, -1, 0], offsets, [0.0], [1.9], RADIUS, L)
    finite = 0
    for i in range(60):
        P = [rng.uniform(-1.0, 1.0), rng.uniform(-0.8, 0.8), rng.uniform(0.0, 1.5)]
        R = U.unit([rng.gauss(0, 0.6), rng.gauss(0, 0.6), 1.0])
        n, tol = [10, 1e3, 2e4, 1e6][i % 4], [1e-1, 1e-3, 1e-5][i % 3]
        rr = S.specular_row_range(rig.struct, P, R, n, tol)
        inside = [o for k, o in enumerate(offsets)
                  if S.row_in_specular_cone(rig.struct, k, P, R, n, tol)]
        if rr is None:
            assert not inside
            continue
        assert all(rr[0] <= o <= rr[1] for o in inside), (P, R, n, tol, rr)
        if math.isfinite(rr[0]) and math.isfinite(rr[1]) and inside and \
                offsets[0] < min(inside) and max(inside) < offsets[-1]:
            finite += 1
            assert rr[0] > min(inside) - 0.1 and rr[1] < max(inside) + 0.1, (rr, inside)
    assert finite > 5
    assert S.specular_row_range(rig.struct, [0, 0, 2.5], [0, 0, 1], 100) is None  # back side


def test_degenerate_and_invalid():
    row, rig = make()
    P, N, R = [0.0, 0.0, 0.2], [0.0, 0.0, 1.0], U.unit([-1.2, 0.3, 1.6])
    f = S.row_specular
    assert f(rig.struct, 0, [0, 0, 2.5], N, R, 100) == 0.0  # back side of the rig
    assert f(rig.struct, 0, [-1.0, 0.3, 1.8 - 0.5 * RADIUS], N, R, 100) == 0.0  # inside the tube
    assert f(rig.struct, 0, P, N, [0, 0, -1], 100) == 0.0  # R away from the rig
    assert f(rig.struct, 0, P, [0, 0, -1], R, 100) == 0.0  # the rig behind the tangent plane
    assert f(rig.struct, 0, P, N, R, 100, intervals=[(0.61, 0.64)]) == 0.0  # only a gap visible
    assert f(rig.struct, 0, P, N, R, 100, intervals=[]) == 0.0
    assert f(rig.struct, 0, P, N, R, 1e12) >= 0.0
    for bad in (dict(n=-1.0), dict(n=math.nan), dict(tol=0.0), dict(tol=0.9),
                dict(R=[0, 0, 0]), dict(P=[math.inf, 0, 0]), dict(row=1),
                dict(intervals=[(1.0, 0.5)]), dict(intervals=[(0.5, 1.0), (0.2, 0.3)])):
        args = dict(row=0, P=P, N=N, R=R, n=100.0, tol=1e-3)
        args.update(bad)
        iv = args.pop("intervals", None)
        with pytest.raises(ValueError):
            f(rig.struct, args["row"], args["P"], args["N"], args["R"], args["n"],
              intervals=iv, tol=args["tol"])
    with pytest.raises(ValueError):
        S.row_in_specular_cone(rig.struct, 3, P, R, 100)


def test_many_threads_agree():
    """No globals: concurrent calls (ctypes releases the GIL) give the serial results."""
    rng = random.Random(9)
    row, rig = make()
    cases = [random_config(rng) + (n,) for n in (7, 300.5, 2e4, 1e6) for _ in range(30)]
    serial = [S.row_specular(rig.struct, 0, P, N, R, n) for P, N, R, n in cases]
    out = [[None] * len(cases) for _ in range(4)]

    def work(t):
        for i in range(len(cases)):
            P, N, R, n = cases[(i + 17 * t) % len(cases)]
            out[t][(i + 17 * t) % len(cases)] = S.row_specular(rig.struct, 0, P, N, R, n)
    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(o == serial for o in out)


@pytest.mark.parametrize("shadowed", [False, True])
def test_lambert_lobe_is_the_true_cylinders_illuminance(shadowed):
    """n = 1 (lobe cos/pi): the specular radiance is E_R / pi, E_R the illuminance on a receiver
    facing R, which cl_row_illuminance(CL_DIFFUSE_CYLINDER) gives in closed form (Lambert's contour
    integral over the same true-cylinder outline, diffuse.c, no code shared), when all of the lamp
    is in front of P's tangent plane; the paper's strip (SPEC_STRIP) is CL_DIFFUSE_STRIP's."""
    rng = random.Random(11 + shadowed)
    row, rig = make()
    done = 0
    while done < 6:
        P, _, R = random_config(rng)
        N = [0.0, 0.0, 1.0]  # the lamp lies above every P here: nothing is clipped by N
        iv = random_intervals(rng) if shadowed else None
        for strip, model in ((False, "cylinder"), (True, "strip")):
            E = row_illuminance(rig, 0, P, R, model=model, visible=iv)
            v = S.row_specular(rig.struct, 0, P, N, R, 1, intervals=iv, tol=1e-6,
                               methods=S.SPEC_ALL | (S.SPEC_STRIP if strip else 0))
            assert within(v, E / math.pi, 1e-6), (strip, P, R, iv, v, E / math.pi)
        done += 1
