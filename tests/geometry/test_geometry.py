"""The exact geometry layer without FreeCAD: rational Bezier algebra, B-spline extraction, trims,
and the scene format's geometry readers. References are closed forms (sphere, circle, uniform
B-spline matrix), the Cox-de Boor recursion written out here, and brute-force sampling."""
import math
import os
import warnings

import numpy as np
import pytest

from cylinderlight import bezier, bspline, geometry, trims

from _paths import SHARED
TEASET = os.path.join(SHARED, "data", "teaset")
S2 = math.sqrt(0.5)


def sphere_octant(radius=2.0, centre=(0.5, -1.0, 3.0)):
    """The rational biquadratic patch of one sphere octant: meridian quarter circle (north pole to
    equator) swept by a quarter circle about z. Row i = 0 collapses to the pole."""
    rz = [(0.0, 1.0), (1.0, 1.0), (1.0, 0.0)]       # (r, z) of the meridian
    xy = [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]       # the quarter circle
    w = [1.0, S2, 1.0]
    cp = np.empty((3, 3, 4))
    for i in range(3):
        for j in range(3):
            p = np.array([rz[i][0] * xy[j][0], rz[i][0] * xy[j][1], rz[i][1]]) * radius
            p += centre
            cp[i, j, :3] = p * w[i] * w[j]
            cp[i, j, 3] = w[i] * w[j]
    return cp, np.array(centre), radius


def cox_de_boor(flat, p, i, t):
    """The B-spline basis N_{i,p}(t) by its defining recursion (right-closed at the last knot)."""
    if p == 0:
        if flat[i] <= t < flat[i + 1]:
            return 1.0
        return 1.0 if (t == flat[-1] and flat[i] < flat[i + 1] == flat[-1]) else 0.0
    a = b = 0.0
    if flat[i + p] > flat[i]:
        a = (t - flat[i]) / (flat[i + p] - flat[i]) * cox_de_boor(flat, p - 1, i, t)
    if flat[i + p + 1] > flat[i + 1]:
        b = (flat[i + p + 1] - t) / (flat[i + p + 1] - flat[i + 1]) * cox_de_boor(flat, p - 1,
                                                                                  i + 1, t)
    return a + b


def bspline_surface_point(hom, ufl, p, vfl, q, u, v):
    nu = np.array([cox_de_boor(ufl, p, i, u) for i in range(hom.shape[0])])
    nv = np.array([cox_de_boor(vfl, q, j, v) for j in range(hom.shape[1])])
    h = np.einsum("i,j,ijc->c", nu, nv, hom)
    return h[:3] / h[3]


def random_rational_surface(rng, nu=7, nv=6):
    pts = rng.normal(size=(nu, nv, 3))
    w = rng.uniform(0.4, 2.5, size=(nu, nv))
    return np.concatenate([pts * w[..., None], w[..., None]], axis=2)


# --- rational Bezier algebra --------------------------------------------------------------------

def test_sphere_patch_lies_on_sphere_and_normals_are_radial():
    cp, c, r = sphere_octant()
    rng = np.random.default_rng(1)
    u = np.concatenate([rng.random(500), [0.0, 0.0, 0.0, 1.0, 1.0]])
    v = np.concatenate([rng.random(500), [0.0, 0.5, 1.0, 0.0, 1.0]])
    p = bezier.evaluate(cp, u, v)
    assert np.max(np.abs(np.linalg.norm(p - c, axis=1) - r)) <= 1e-12 * r
    n = bezier.normal(cp, u, v)
    assert np.all(np.isfinite(n))
    radial = (p - c) / r
    # Pu x Pv points outward for this orientation (pole row first, v counter-clockwise).
    cosines = np.einsum("ij,ij->i", n, radial)
    assert cosines.min() > 1 - 1e-9
    # The pole row is collapsed: the cross product vanishes there, the limit normal is the axis.
    _, pu, pv = bezier.derivatives(cp, [0.0], [0.3])
    assert np.linalg.norm(np.cross(pu, pv)) < 1e-12
    assert np.allclose(bezier.normal(cp, 0.0, 0.3), [[0, 0, 1]], atol=1e-5)


def test_derivatives_match_finite_differences():
    cp, _, _ = sphere_octant()
    rng = np.random.default_rng(2)
    u, v = rng.uniform(0.1, 0.9, 50), rng.uniform(0.1, 0.9, 50)
    h = 1e-6
    _, pu, pv = bezier.derivatives(cp, u, v)
    fu = (bezier.evaluate(cp, u + h, v) - bezier.evaluate(cp, u - h, v)) / (2 * h)
    fv = (bezier.evaluate(cp, u, v + h) - bezier.evaluate(cp, u, v - h)) / (2 * h)
    assert np.allclose(pu, fu, atol=1e-7) and np.allclose(pv, fv, atol=1e-7)


def test_cone_apex_normal_is_finite_and_limit():
    # A right circular cone quarter: apex row collapsed, rational in v.
    w = [1.0, S2, 1.0]
    xy = [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    cp = np.empty((2, 3, 4))
    for j in range(3):
        cp[0, j] = [0, 0, 1.0 * w[j], w[j]]                       # apex (0, 0, 1)
        cp[1, j] = [xy[j][0] * w[j], xy[j][1] * w[j], 0.0, w[j]]  # base circle, z = 0
    n = bezier.normal(cp, np.zeros(5), np.linspace(0, 1, 5))
    assert np.all(np.isfinite(n)) and np.allclose(np.linalg.norm(n, axis=1), 1.0)
    # At the apex the limit normal along the generator at angle phi is (cos phi, sin phi, 1)/sqrt2
    # (outward for this orientation); check at v = 0 (phi = 0) and v = 1 (phi = 90 deg).
    assert np.allclose(n[0], np.array([1, 0, 1]) * S2, atol=1e-5)
    assert np.allclose(n[-1], np.array([0, 1, 1]) * S2, atol=1e-5)


def test_subdivision_and_sub_patch_are_consistent():
    rng = np.random.default_rng(3)
    cp = random_rational_surface(rng, 4, 3)   # degrees (3, 2)
    left, right = bezier.split_u(cp, 0.3)
    lower, upper = bezier.split_v(cp, 0.6)
    s, t = rng.random(100), rng.random(100)
    assert np.allclose(bezier.evaluate(left, s, t), bezier.evaluate(cp, 0.3 * s, t), atol=1e-12)
    assert np.allclose(bezier.evaluate(right, s, t), bezier.evaluate(cp, 0.3 + 0.7 * s, t),
                       atol=1e-12)
    assert np.allclose(bezier.evaluate(upper, s, t), bezier.evaluate(cp, s, 0.6 + 0.4 * t),
                       atol=1e-12)
    assert np.allclose(bezier.evaluate(lower, s, t), bezier.evaluate(cp, s, 0.6 * t), atol=1e-12)
    sub = bezier.sub_patch(cp, 0.2, 0.7, 0.1, 0.4)
    assert np.allclose(bezier.evaluate(sub, s, t),
                       bezier.evaluate(cp, 0.2 + 0.5 * s, 0.1 + 0.3 * t), atol=1e-12)
    with pytest.raises(ValueError):
        bezier.sub_patch(cp, 0.5, 0.5, 0, 1)


def test_bounds_contain_the_patch():
    rng = np.random.default_rng(4)
    cp = random_rational_surface(rng, 4, 4)
    lo, hi = bezier.bounds(cp)
    p = bezier.evaluate(cp, rng.random(2000), rng.random(2000))
    assert np.all(p >= lo - 1e-12) and np.all(p <= hi + 1e-12)


def test_convex_hull_2d_against_brute_force():
    rng = np.random.default_rng(5)
    pts = rng.normal(size=(60, 2))
    hull = bezier.convex_hull_2d(pts)
    # Every point is on the inner side of (or on) every hull edge, counter-clockwise.
    for k in range(len(hull)):
        a, b = hull[k], hull[(k + 1) % len(hull)]
        cross = (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0])
        assert cross.min() >= -1e-12
    # Each hull vertex is an input point that is extreme in some direction.
    assert all(np.any(np.all(pts == h, axis=1)) for h in hull)


def test_hull_zero_range_contains_every_root():
    rng = np.random.default_rng(6)
    for _ in range(30):
        d = rng.normal(size=(5, 4))
        # Roots of d(s, t) along s for sampled t, by dense sampling of the Bernstein sums.
        s = np.linspace(0, 1, 2001)
        vals = bezier.bernstein(4, s) @ d @ bezier.bernstein(3, np.linspace(0, 1, 21)).T
        sign_change = np.any(np.diff(np.sign(vals), axis=0) != 0, axis=1)
        roots = s[:-1][sign_change]
        rng_ = bezier.hull_zero_range(d, along=0)
        if len(roots):
            assert rng_ is not None
            assert roots.min() >= rng_[0] - 1e-3 and roots.max() <= rng_[1] + 1e-3
    assert bezier.hull_zero_range(np.ones((3, 3))) is None


def test_degenerate_patch_reports_problems():
    good, _, _ = sphere_octant()
    assert bezier.degenerate_patch(good) is None
    line = np.ones((2, 2, 4))
    line[..., 0] = [[0, 1], [2, 3]]           # all points on the x axis
    assert "zero area" in bezier.degenerate_patch(line)
    bad = good.copy()
    bad[1, 1, 3] = 0.0
    assert "weight" in bezier.degenerate_patch(bad)
    bad = good.copy()
    bad[0, 2, 1] = np.nan
    assert "non-finite" in bezier.degenerate_patch(bad)


# --- B-spline extraction -------------------------------------------------------------------------

@pytest.mark.parametrize("umults,vmults", [([4, 1, 2, 1, 1, 4], [3, 2, 1, 3]),      # clamped
                                           ([2, 1, 2, 1, 1, 2], [1, 2, 2, 1])])     # unclamped
def test_surface_extraction_reproduces_the_bspline(umults, vmults):
    rng = np.random.default_rng(7)
    p, q = 3, 2
    uk, vk = [0.0, 0.4, 0.7, 1.1, 1.5, 1.8], [-1.0, 0.0, 0.5, 2.0]
    ufl, vfl = np.repeat(uk, umults), np.repeat(vk, vmults)
    hom = random_rational_surface(rng, len(ufl) - p - 1, len(vfl) - q - 1)
    patches = bspline.surface_to_bezier(hom, uk, umults, p, vk, vmults, q)
    assert patches
    # Together the patches cover the domain [t_p, t_n] in each direction.
    doms = np.array([d for _, d in patches])
    assert np.isclose(doms[:, 0].min(), ufl[p]) and np.isclose(doms[:, 1].max(), ufl[-p - 1])
    assert np.isclose(doms[:, 2].min(), vfl[q]) and np.isclose(doms[:, 3].max(), vfl[-q - 1])
    worst = 0.0
    for cp, (u0, u1, v0, v1) in patches:
        assert cp.shape == (p + 1, q + 1, 4)
        s, t = rng.random(8), rng.random(8)
        mine = bezier.evaluate(cp, s, t)
        for k in range(8):
            ref = bspline_surface_point(hom, ufl, p, vfl, q, u0 + s[k] * (u1 - u0),
                                        v0 + t[k] * (v1 - v0))
            worst = max(worst, np.abs(mine[k] - ref).max())
    assert worst < 1e-12


def test_surface_extraction_restricted_range():
    rng = np.random.default_rng(8)
    uk, um, vk, vm = [0.0, 0.5, 1.0], [3, 1, 3], [0.0, 1.0], [2, 2]
    hom = random_rational_surface(rng, 4, 2)
    patches = bspline.surface_to_bezier(hom, uk, um, 2, vk, vm, 1, urange=(0.2, 0.9),
                                        vrange=(0.25, 0.5))
    assert [d for _, d in patches] == [(0.2, 0.5, 0.25, 0.5), (0.5, 0.9, 0.25, 0.5)]
    ufl, vfl = np.repeat(uk, um), np.repeat(vk, vm)
    for cp, (u0, u1, v0, v1) in patches:
        ref = bspline_surface_point(hom, ufl, 2, vfl, 1, u0 + 0.3 * (u1 - u0),
                                    v0 + 0.6 * (v1 - v0))
        assert np.allclose(bezier.evaluate(cp, 0.3, 0.6)[0], ref, atol=1e-13)


def test_knot_insertion_keeps_the_surface():
    rng = np.random.default_rng(9)
    uk, um = [0.0, 0.3, 0.8, 1.0], [4, 1, 2, 4]
    flat = np.repeat(uk, um)
    hom = random_rational_surface(rng, len(flat) - 4, 5)
    vfl = np.repeat([0.0, 1.0], [5, 5])
    new_flat, new_hom = bspline.insert_knot(flat, 3, hom, 0.55, times=2, axis=0)
    new_flat, new_hom = bspline.insert_knot(new_flat, 3, new_hom, 0.3, times=1, axis=0)
    assert len(new_flat) == len(flat) + 3 and new_hom.shape[0] == hom.shape[0] + 3
    for u, v in rng.random((40, 2)):
        a = bspline_surface_point(hom, flat, 3, vfl, 4, u, v)
        b = bspline_surface_point(new_hom, new_flat, 3, vfl, 4, u, v)
        assert np.abs(a - b).max() < 1e-13


def test_periodic_curve_matches_the_uniform_cubic_bspline():
    # A closed uniform cubic B-spline: each segment is (1/6) [1 4 1 0; ...] applied to four
    # consecutive poles, indices modulo n (closed form, independent of knot insertion).
    rng = np.random.default_rng(10)
    n = 7
    pts = rng.normal(size=(n, 2))
    hom = np.column_stack([pts, np.ones(n)])
    segs = bspline.curve_to_bezier(hom, np.arange(n + 1.0), [1] * (n + 1), 3, periodic=True)
    assert len(segs) == n
    m = np.array([[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]]) / 6.0
    t = np.linspace(0, 1, 9)
    powers = np.column_stack([np.ones_like(t), t, t * t, t ** 3])

    def closed_form(k):
        return powers @ m @ pts[np.arange(k, k + 4) % n]

    first = bezier.curve_evaluate(segs[0][0], t)
    offset = [k for k in range(n) if np.allclose(closed_form(k), first, atol=1e-12)]
    assert len(offset) == 1
    for s, (cp, (a, b)) in enumerate(segs):
        assert np.isclose(b - a, 1.0)
        assert np.allclose(bezier.curve_evaluate(cp, t), closed_form(offset[0] + s), atol=1e-12)
    # Beyond one period (a pcurve may use parameters past the seam) it repeats.
    far = bspline.curve_to_bezier(hom, np.arange(n + 1.0), [1] * (n + 1), 3, True, 8.25, 9.5)
    assert np.allclose(bezier.curve_evaluate(far[0][0], [0.0]),
                       bezier.curve_evaluate(segs[1][0], [0.25]), atol=1e-12)


def test_bspline_rejects_bad_knots():
    with pytest.raises(ValueError):
        bspline.flat_knots([0, 1, 1], [2, 1, 2], 1)
    with pytest.raises(ValueError):
        bspline.flat_knots([0, 1], [2, 2], 3)        # too few poles
    with pytest.raises(ValueError):
        bspline.flat_knots([0, 1, 2], [2, 1, 1], 2, periodic=True)


# --- trims ---------------------------------------------------------------------------------------

def test_flattened_circle_is_within_tolerance_and_not_over_refined():
    # Rational quadratic quarter circles: the exact circle of radius 1.
    quarters = []
    for k in range(4):
        a = np.array([math.cos(k * math.pi / 2), math.sin(k * math.pi / 2)])
        b = np.array([math.cos((k + 1) * math.pi / 2), math.sin((k + 1) * math.pi / 2)])
        quarters.append([[*a, 1.0], [*((a + b) * S2), S2], [*b, 1.0]])
    delta = 1e-4
    line = trims.flatten_bezier(np.array(quarters), delta)
    assert np.allclose(line[0], line[-1]) and np.allclose(line[0], [1, 0])
    assert np.allclose(np.linalg.norm(line, axis=1), 1.0, atol=1e-14)
    angles = np.unwrap(np.arctan2(line[:, 1], line[:, 0]))
    assert np.all(np.diff(angles) > 0) and np.isclose(angles[-1] - angles[0], 2 * np.pi)
    chord = np.linalg.norm(np.diff(line, axis=0), axis=1)
    sagitta = 1 - np.sqrt(1 - (chord / 2) ** 2)
    assert sagitta.max() <= delta
    assert sagitta.min() > delta / 16      # halving stops as soon as the hull is flat enough
    single = trims.flatten_bezier(np.array(quarters[1]), delta)
    assert np.allclose(single[[0, -1]], [[0, 1], [-1, 0]], atol=1e-15)


def test_flatten_bspline_joins_segments():
    hom = np.array([[0, 0, 1], [1, 2, 1], [2, -1, 1], [3, 0, 1], [4, 1, 1.0]])
    line = trims.flatten_bspline(hom, [0, 1, 2], [3, 2, 3], 2, False, 0.5, 1.8, 1e-3)
    ref = bspline.evaluate_bspline_curve(hom, [0, 0, 0, 1, 1, 2, 2, 2], 2, [0.5, 1.8])
    assert np.allclose(line[0], ref[0]) and np.allclose(line[-1], ref[1])
    assert np.all(np.linalg.norm(np.diff(line, axis=0), axis=1) > 0)


def test_point_in_loops_even_odd_with_holes_vertices_and_tangencies():
    outer = np.array([[0, 0], [4, 0], [4, 4], [0, 4.0]])
    hole = np.array([[1, 1], [1, 3], [3, 3], [3, 1.0]])
    diamond = np.array([[6, 1], [7, 2], [6, 3], [5, 2.0]])
    loops = [outer, hole, diamond]
    pts = np.array([[0.5, 0.5], [2, 2], [3.5, 2], [6, 2], [5.5, 2], [6.9, 2],
                    [4.5, 2],            # between the square and the diamond, at a vertex height
                    [5.5, 3], [6.0, 1],  # at the diamond's apexes' heights (tangency), outside
                    [-1, 1], [2, 1],     # at the hole's bottom edge height (horizontal edge)
                    [0.5, 3.0]])
    expect = [True, False, True, True, True, True, False, False, False, False, False, True]

    def reference(q):
        # Winding number by summed angles (no crossing rule involved).
        total = 0
        for lp in loops:
            d = lp - q
            a = np.arctan2(d[:, 1], d[:, 0])
            da = np.diff(np.append(a, a[0]))
            total += int(round(np.sum((da + np.pi) % (2 * np.pi) - np.pi) / (2 * np.pi)))
        return total % 2 == 1

    got = trims.point_in_loops(loops, pts[:, 0], pts[:, 1])
    for q, g, e in zip(pts, got, expect):
        # Points on the boundary (edge of the hole at (2, 1)) have no reference; the C rule puts
        # a point on a bottom edge outside the hole, i.e. on the face.
        if not np.isclose(trims.distance_to_loops(loops, [q[0]], [q[1]])[0], 0):
            assert g == reference(q) == e, q
    rng = np.random.default_rng(11)
    q = rng.uniform(-1, 8, size=(400, 2))
    got = trims.point_in_loops(loops, q[:, 0], q[:, 1])
    assert all(g == reference(p) for g, p in zip(got, q))


def test_chain_loops_orders_and_reverses_pieces():
    square = [np.array([[0, 0], [1, 0.0]]), np.array([[1, 1], [1, 0.0]]),   # reversed
              np.array([[0, 1], [0, 0.0]]), np.array([[1, 1], [0.5, 1], [0, 1.0]])]
    loops, gap = trims.chain_loops([square[0], square[2], square[1], square[3]], 1e-9)
    assert len(loops) == 1 and gap < 1e-12
    assert np.isclose(abs(trims.signed_area(loops[0])), 1.0)
    assert trims.is_natural_boundary(loops, (0, 1, 0, 1), 1e-9)
    assert not trims.is_natural_boundary(loops, (0, 2, 0, 1), 1e-9)


# --- scene geometry readers ----------------------------------------------------------------------

def test_read_teapot_bpt():
    ps = geometry.read_bpt(os.path.join(TEASET, "teapot_freeglut.bpt"))
    assert ps.n == 32 and np.all(ps.degree == 3) and np.all(ps.cp[:, 3] == 1.0)
    with open(os.path.join(TEASET, "teapot_freeglut.bpt")) as f:
        lines = f.read().split("\n")
    # Patch 0, P[0][1] is the file's second point (j varies fastest).
    assert np.allclose(ps.control_points(0)[0, 1, :3], [float(x) for x in lines[3].split()])
    lo, hi = ps.bounds()
    assert np.isclose(lo[2], 0.0) and hi[2] > 2.4
    # Rim at z = 2.4: the first row of patch 0 lies there.
    assert np.allclose(ps.control_points(0)[0, :, 2], 2.4)
    t = np.linspace(0, 1, 7)
    uu, vv = [a.ravel() for a in np.meshgrid(t, t)]
    for p in range(ps.n):
        n = bezier.normal(ps.control_points(p), uu, vv)
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0), p   # poles (lid, bottom) included
    for name, count in (("teacup", 26), ("teaspoon", 16)):
        assert geometry.read_bpt(os.path.join(TEASET, name + "_freeglut.bpt")).n == count


@pytest.mark.parametrize("text,fragment", [
    ("", "line 1: file ends"),
    ("x\n", "patch count"),
    ("1\n3\n", "line 2"),
    ("1\n0 1\n0 0 0\n1 0 0\n", "degrees (0, 1)"),
    ("1\n40 1\n", "outside 1..32"),
    ("1\n1 1\n0 0 0\n1 0 0\n0 1 0\n", "line 6: file ends"),
    ("1\n1 1\n0 0 0\n1 0 nan\n0 1 0\n1 1 0\n", "line 4: patch 0 control point 1: non-finite"),
    ("1\n1 1\n0 0 0\n1 0\n0 1 0\n1 1 0\n", "line 4"),
    ("1\n1 1\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n7\n", "line 7: unexpected content"),
])
def test_read_bpt_errors_name_the_line(tmp_path, text, fragment):
    path = tmp_path / "bad.bpt"
    path.write_text(text)
    with pytest.raises(geometry.GeometryError) as e:
        geometry.read_bpt(str(path))
    assert fragment in str(e.value) and "bad.bpt" in str(e.value)


def test_read_bpt_skips_degenerate_patch_with_warning(tmp_path):
    path = tmp_path / "two.bpt"
    path.write_text("2\n1 1\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n1 1\n" + "5 5 5\n" * 4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ps = geometry.read_bpt(str(path))
    assert ps.n == 1
    assert any(issubclass(w.category, geometry.GeometryWarning) and "patch 1" in str(w.message)
               for w in caught)
    with pytest.raises(geometry.GeometryError):
        geometry.read_bpt(str(tmp_path / "missing.bpt"))


def test_quad_and_box():
    q = geometry.quad_patches([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]])
    assert np.allclose(bezier.normal(q.control_points(0), 0.3, 0.7), [[0, 0, 1]])
    assert np.allclose(bezier.evaluate(q.control_points(0), 0.5, 0.5), [[1, 0.5, 0]])
    with pytest.raises(geometry.GeometryError, match="zero area"):
        geometry.quad_patches([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    with pytest.raises(geometry.GeometryError, match="quad"):
        geometry.quad_patches([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 3.0, 2.5])
    box = geometry.box_patches(lo, hi)
    assert box.n == 6
    centre = (lo + hi) / 2
    area = 0.0
    for p in range(6):
        cp = box.control_points(p)
        m = bezier.evaluate(cp, 0.5, 0.5)[0]
        n = bezier.normal(cp, 0.5, 0.5)[0]
        assert np.dot(n, m - centre) > 0                      # outward
        assert np.all(m >= lo - 1e-15) and np.all(m <= hi + 1e-15)
        _, pu, pv = bezier.derivatives(cp, 0.5, 0.5)
        area += np.linalg.norm(np.cross(pu, pv))
    d = hi - lo
    assert np.isclose(area, 2 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2]))
    with pytest.raises(geometry.GeometryError, match="box"):
        geometry.box_patches(hi, lo)


def test_transform_matrix_order_and_errors():
    m = geometry.transform_matrix({"scale": 2, "rotate_deg": [90, 0, 90], "translate": [1, 2, 3]})
    # x: Rx keeps it, Rz takes it to y; y: Rx takes it to z, Rz keeps z.
    assert np.allclose(m[:3, :3] @ [1, 0, 0], [0, 2, 0])
    assert np.allclose(m[:3, :3] @ [0, 1, 0], [0, 0, 2])
    assert np.allclose(m @ [0, 0, 0, 1], [1, 2, 3, 1])
    ry = geometry.transform_matrix({"rotate_deg": [0, 90, 0]})
    assert np.allclose(ry[:3, :3] @ [0, 0, 1], [1, 0, 0])      # right-handed about y
    assert np.allclose(geometry.transform_matrix({}), np.eye(4))
    for bad, fragment in (({"scal": 1}, "unknown key 'scal'"), ({"scale": -1}, "scale"),
                          ({"rotate_deg": [0, 0]}, "rotate_deg"),
                          ({"translate": [0, 0, float("inf")]}, "translate")):
        with pytest.raises(geometry.GeometryError, match=fragment):
            geometry.transform_matrix(bad, "objects[3].transform")
    # Applied to patches through PatchSet.transformed, the sphere stays a sphere of radius s r.
    cp, c, r = sphere_octant()
    from cylinderlight.patchset import PatchSet
    ps = PatchSet.from_patches([cp]).transformed(m)
    p = bezier.evaluate(ps.control_points(0), *np.random.default_rng(12).random((2, 200)))
    assert np.allclose(np.linalg.norm(p - (m[:3, :3] @ c + m[:3, 3]), axis=1), 2 * r,
                       rtol=1e-12)


def test_point_in_loops_matches_the_c_library():
    """The same answer as cl_scene_in_trim (internal, through its probe) on a unit-domain patch,
    also at points exactly at vertex heights and on edges, where only the shared half-open rule
    decides."""
    from cylinderlight import _clib
    from cylinderlight.clscene import CScene
    from cylinderlight.patchset import PatchSet

    loops = [np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]]),
             np.array([[0.5, 0.2], [0.7, 0.5], [0.5, 0.8], [0.3, 0.5]]),     # diamond hole
             np.array([[0.2, 0.3], [0.25, 0.35], [0.2, 0.4], [0.15, 0.35]])]  # island
    quad = geometry.quad_patches([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    ps = PatchSet(quad.degree, quad.cp_offset, quad.cp, face=[0], face_loop_offset=[0, 3],
                  loop_vertex_offset=np.cumsum([0] + [len(lp) for lp in loops]),
                  loop_uv=np.concatenate(loops))
    rng = np.random.default_rng(13)
    heights = np.concatenate([lp[:, 1] for lp in loops])
    u = np.concatenate([rng.random(500), rng.random(60), [0.5, 0.3, 0.7, 0.9, 0.1]])
    v = np.concatenate([rng.random(500), rng.choice(heights, 60), [0.5, 0.5, 0.2, 0.5, 0.1]])
    mine = trims.point_in_loops(loops, u, v)
    with CScene(ps) as scene:
        theirs = np.array([_clib.scene_in_trim(scene.handle, 0, a, b) for a, b in zip(u, v)], bool)
    assert np.array_equal(mine, theirs)


@pytest.mark.parametrize("surface", ["flat", "curved"])
def test_the_shadow_stages_trim_grids_agree_with_the_loops(surface):
    """The shadow stage tests a point of a trimmed sub-patch against the few loop edges of its
    cell in its occluder node's grid (occluders.c), from the cell's reference point: the same
    answer as the Python even-odd rule over the whole loops at points off the edges. Loops of
    thousands of vertices (a CAD fillet's polyline: 16 x 16 cells per node), a hole and an island;
    a flat quad (the hierarchy's root only) and a curved patch (split into 16 leaves)."""
    from cylinderlight import _clib
    from cylinderlight.clscene import CScene
    from cylinderlight.patchset import PatchSet

    k = np.linspace(0, 2 * np.pi, 3000, endpoint=False)
    loops = [np.array([[0.05, 0.05], [0.95, 0.05], [0.95, 0.95], [0.05, 0.95]]),
             np.stack([0.5 + 0.3 * np.cos(k) + 0.02 * np.cos(37 * k),
                       0.5 + 0.3 * np.sin(k)], axis=1)[::-1],              # wavy hole
             np.array([[0.45, 0.45], [0.55, 0.45], [0.55, 0.55], [0.45, 0.55]])]  # island
    if surface == "flat":
        pat = geometry.quad_patches([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    else:
        g = np.linspace(0, 1, 4)
        cp = np.array([[[x, y, 0.3 * np.sin(3 * x) * np.cos(2 * y), 1.0] for y in g] for x in g])
        pat = PatchSet([[3, 3]], [0], cp.reshape(-1, 4))
    ps = PatchSet(pat.degree, pat.cp_offset, pat.cp, face=[0], face_loop_offset=[0, 3],
                  loop_vertex_offset=np.cumsum([0] + [len(lp) for lp in loops]),
                  loop_uv=np.concatenate(loops))
    rng = np.random.default_rng(5)
    u, v = rng.random(4000), rng.random(4000)
    ring = rng.random(2000) * 2 * np.pi  # close to the wavy hole's edge
    r = 0.3 + 0.02 * np.cos(37 * ring) + rng.normal(0, 2e-3, ring.size)
    u = np.concatenate([u, 0.5 + r * np.cos(ring)])
    v = np.concatenate([v, 0.5 + r * np.sin(ring)])
    keep = trims.distance_to_loops(loops, u, v) > 1e-9  # off the edges
    u, v = u[keep], v[keep]
    mine = trims.point_in_loops(loops, u, v)
    with CScene(ps) as scene:
        grid = np.array([_clib.scene_in_trim(scene.handle, 0, a, b, by_occluders=True)
                         for a, b in zip(u, v)], bool)
    assert mine.any() and not mine.all()
    assert np.array_equal(mine, grid), int((mine != grid).sum())
