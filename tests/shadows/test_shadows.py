"""Shadows (paper sec. 5): cl_row_visible against brute-force ray casting and closed forms."""
import math
import threading

import numpy as np
import pytest

import _shadows_util as U

from cylinderlight import _clib, shadows
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet

UP = np.array([0.0, 0.0, 1.0])


def line_rig(x0=(-1.0,), x1=(1.0,), offsets=(0.0,), height=2.0):
    """One row along x at height `height` above the origin, emitting downward (normal -z)."""
    return U.RigStruct([0, 0, height], [1, 0, 0], [0, -1, 0], offsets, x0, x1)


def scene(*nets):
    return U.cscene_of(list(nets))


def hquad(x0, x1, y0, y1, z):
    return U.quad_net([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])


def assert_intervals(got, want, tol):
    assert len(got) == len(want), (got, want)
    for (a, b), (c, d) in zip(got, want):
        assert abs(a - c) <= tol and abs(b - d) <= tol, (got, want)


def visible_length(ivs):
    return sum(b - a for a, b in ivs)


# ----------------------------------------------------------------------------------------------
# brute force on the shared scenes
@pytest.fixture(scope="module")
def teapot():
    nets, d = U.scene_nets("teapot_rows")
    return nets, U.cscene_of(nets), U.RigStruct.from_scene(d["lamps"][0]), U.tessellate(nets, 40)


def test_teapot_floor_matches_rays(teapot):
    """Random floor points under and around the teapot, all 12 rows: 2000 rays per row against a
    40 x 40 tessellation of every patch; disagreements only within the rays' resolution."""
    nets, cs, rig, tris = teapot
    rng = np.random.default_rng(7)
    spacing = (rig.x1[-1] - rig.x0[0]) / 2000
    shadowed = 0
    for _ in range(6):
        P = np.array([*rng.uniform(-0.4, 0.4, 2), 0.0])
        for row in range(rig.row_offsets.size):
            iv = shadows.row_visible(cs, rig.struct, row, P, UP, self_patch=len(nets) - 1)
            xs, vis = U.brute_visible(P, UP, rig, row, tris, 2000)
            assert U.mismatch_distance(xs, vis, iv) <= 2 * spacing, (P, row, iv)
            shadowed += not vis.all()
    assert shadowed > 20  # the test does exercise shadows


def test_teapot_body_self_shadow_matches_rays(teapot):
    """Points on the teapot itself (spout, handle and lid shadow the body; the body must not
    shadow itself next to P): rays from P lifted off the surface by 2e-4 (the tessellation's
    error) against the tessellation."""
    nets, cs, rig, tris = teapot
    rng = np.random.default_rng(3)
    spacing = (rig.x1[-1] - rig.x0[0]) / 2000
    checked = 0
    for p in rng.choice(np.arange(4, 12), 4):  # body patches
        s, t = rng.uniform(0.05, 0.95, 2)
        net = nets[p]
        g = U.eval_net(net, [s - 1e-6, s, s + 1e-6], [t - 1e-6, t, t + 1e-6])
        P = g[1, 1]
        N = np.cross(g[2, 1] - g[0, 1], g[1, 2] - g[1, 0])
        N /= np.linalg.norm(N)
        if N @ np.array([P[0], P[1], 0.0]) < 0:
            N = -N  # the outward side of the body
        for row in range(0, 12, 2):
            iv = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=int(p))
            # tessellation error near P: lift the ray origin, skip a short stretch
            xs, vis = U.brute_visible(P + 2e-4 * N, N, rig, row, tris, 2000, t_min=1e-3)
            assert U.mismatch_distance(xs, vis, iv) <= 3 * spacing, (p, s, t, row, iv)
            checked += 1
    assert checked == 24


def test_point_on_a_seam(teapot):
    """P on the seam between body patches 4 (its edge v = 0) and 5 (v = 1): the same answer
    whichever patch is called P's own, no acne from the neighbour through P, the rays agree."""
    nets, cs, rig, tris = teapot
    spacing = (rig.x1[-1] - rig.x0[0]) / 2000
    for s in (0.2, 0.5, 0.8):
        g = U.eval_net(nets[4], [s - 1e-6, s, s + 1e-6], [0.0, 1e-6])
        P = g[1, 0]
        assert np.allclose(P, U.eval_net(nets[5], [s], [1.0])[0, 0], atol=1e-12)
        N = np.cross(g[2, 0] - g[0, 0], g[1, 1] - g[1, 0])
        N /= np.linalg.norm(N)
        if N @ np.array([P[0], P[1], 0.0]) < 0:
            N = -N
        for row in range(0, 12, 3):
            a = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=4)
            b = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=5)
            assert len(a) == len(b) and np.allclose(a, b, atol=2e-4 * 0.6), (a, b)
            xs, vis = U.brute_visible(P + 2e-4 * N, N, rig, row, tris, 2000, t_min=1e-3)
            assert U.mismatch_distance(xs, vis, a) <= 3 * spacing, (s, row, a)


@pytest.fixture(scope="module")
def office():
    nets, d = U.scene_nets("office")
    return nets, U.cscene_of(nets), U.RigStruct.from_scene(d["lamps"][0]), U.tessellate(nets)


def test_office_points_match_rays(office):
    """Floor points around the desks (desks and cabinet cast shadows), work-plane points (only the
    cabinet can) and wall points, every row: 4000 rays per row against the exact quads."""
    nets, cs, rig, tris = office
    rng = np.random.default_rng(11)
    spacing = (rig.x1[-1] - rig.x0[0]) / 4000
    points = [(np.array([*rng.uniform([0.6, 0.4], [5.9, 3.6]), 0.0]), UP, 0) for _ in range(12)]
    points += [(np.array([*rng.uniform([4.5, 0.3], [5.55, 2.3]), 0.75]), UP, -1)
               for _ in range(4)]
    points += [(np.array([0.0, rng.uniform(0.2, 3.8), rng.uniform(0.1, 2.0)]),
                np.array([1.0, 0, 0]), 1) for _ in range(3)]
    shadowed = 0
    for P, N, self_patch in points:
        for row in range(rig.row_offsets.size):
            iv = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=self_patch)
            xs, vis = U.brute_visible(P, N, rig, row, tris, 4000)
            assert U.mismatch_distance(xs, vis, iv) <= 1.5 * spacing, (P, row, iv)
            shadowed += not (vis | ((rig.axis_point(row, xs) - P) @ N <= 0)).all()
    assert shadowed > 20


def test_office_grid_under_the_cabinet_only(office):
    """The work plane at 0.75 m lies above the desks (0.72 m): only the cabinet (and nothing
    else) can hide a tube from it; far from the cabinet every row is whole."""
    nets, cs, rig, _ = office
    for P in ([1.5, 1.2, 0.75], [3.0, 2.0, 0.75], [1.0, 3.0, 0.75]):
        for row in range(rig.row_offsets.size):
            iv = shadows.row_visible(cs, rig.struct, row, P, UP)
            assert_intervals(iv, list(zip(rig.x0, rig.x1)), 1e-12)


# ----------------------------------------------------------------------------------------------
# closed forms (P at the origin, the row's axis y = 0, z = 2, the tube x in [-1, 1])
def test_plate_shadow_is_its_projection():
    """A plate at z = 1 over x in [-0.2, 0.3] hides x' = 2x in [-0.4, 0.6]."""
    rig = line_rig()
    cs = scene(hquad(-0.2, 0.3, -0.5, 0.5, 1.0))
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP, tol=1e-6)
    assert_intervals(iv, [(-1, -0.4), (0.6, 1)], 1e-9)


def test_trimmed_hole_lets_light_through():
    """A plate over the whole row with a square hole (trims): light passes only through the hole;
    trimmed-away parts cast no shadow."""
    rig = line_rig()
    net = hquad(-1, 1, -1, 1, 1.0)
    outer = [(0, 0), (1, 0), (1, 1), (0, 1)]
    hole = [(0.4, 0.4), (0.6, 0.4), (0.6, 0.6), (0.4, 0.6)]
    ps = PatchSet([[1, 1]], [0], net.reshape(-1, 4), face=[0], face_loop_offset=[0, 2],
                  loop_vertex_offset=[0, 4, 8], loop_uv=outer + hole)
    cs = CScene(ps)
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP, tol=1e-6)
    assert_intervals(iv, [(-0.4, 0.4)], 1e-4)


@pytest.mark.parametrize("eps", [-1e-3, -1e-7, 0.0, 1e-7, 1e-3])
def test_wall_grazing_the_sight_line_to_a_tube_end(eps):
    """A wall x = 0.5 of height h hides x' >= 1/h: at h = 1 its top edge grazes the line of sight
    to the tube's end x = 1. The visible end moves continuously through the grazing case."""
    rig = line_rig()
    h = 1.0 + eps
    cs = scene(U.quad_net([[0.5, -1, 0.01], [0.5, 1, 0.01], [0.5, 1, h], [0.5, -1, h]]))
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP, tol=1e-5)
    end = min(1.0, 1.0 / h)
    assert len(iv) == 1 and iv[0][0] == -1.0
    assert abs(iv[0][1] - end) <= 2e-5 * 2


@pytest.mark.parametrize("dy", [-1e-9, 0.0, 1e-9])
def test_plate_touching_the_scan_plane(dy):
    """A plate whose edge lies (or nearly lies) in the scan plane y = 0: a clear answer on either
    side; exactly touching gives one of the two one-sided results, never NaN."""
    rig = line_rig()
    cs = scene(hquad(-0.25, 0.25, dy, 1.0, 1.0))
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP, tol=1e-6)
    whole, cut = [(-1.0, 1.0)], [(-1.0, -0.5), (0.5, 1.0)]
    assert all(math.isfinite(x) for v in iv for x in v)
    if dy > 0:
        assert_intervals(iv, whole, 1e-9)
    elif dy < 0:
        assert_intervals(iv, cut, 1e-6)
    else:
        assert any(len(iv) == len(w) and np.allclose(iv, w, atol=1e-6) for w in (whole, cut)), iv


def test_fin_lying_in_the_scan_plane_is_finite():
    """A vertical fin in the plane y = 0 holds the rays themselves: a degenerate case, stated as
    'no shadow' (the rays graze it), and certainly no NaN."""
    rig = line_rig()
    cs = scene(U.quad_net([[-0.2, 0, 0.5], [0.2, 0, 0.5], [0.2, 0, 1.5], [-0.2, 0, 1.5]]))
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP)
    assert_intervals(iv, [(-1.0, 1.0)], 1e-12)


@pytest.mark.parametrize("delta", [1e-2, 1e-4])
def test_point_very_close_to_a_wall(delta):
    """A wall x = delta from z = 0 to 3 hides x' >= delta (the ray to x' reaches x = delta at
    z = 2 delta / x', below the row for x' >= delta): P a hair from the occluder gets its shadow."""
    rig = line_rig()
    cs = scene(U.quad_net([[delta, -1, 0], [delta, 1, 0], [delta, 1, 3], [delta, -1, 3]]))
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP, tol=1e-6)
    assert_intervals(iv, [(-1.0, delta)], 1e-5)


def test_tube_fully_hidden_and_huge_patches():
    """A plate over everything hides the row (0 intervals); a huge plate (1e4 wide) above does the
    same, and a huge floor under P (its own patch) hides nothing."""
    rig = line_rig()
    for net in (hquad(-5, 5, -5, 5, 1.0), hquad(-1e4, 1e4, -1e4, 1e4, 1.0)):
        iv, nodes = shadows.line_visible(scene(net), rig.struct, 0, [0, 0, 0], UP)
        assert iv == [] and nodes <= 2
    floor = hquad(-1e4, 1e4, -1e4, 1e4, 0.0)
    iv, nodes = shadows.line_visible(scene(floor), rig.struct, 0, [3.0, 0.2, 0], UP, self_patch=0)
    assert iv == [(-1.0, 1.0)] and nodes == 0


def test_tangent_plane_limits_the_row():
    """Only the part of the row in front of P's tangent plane counts: N = (1, 0, 1)/sqrt 2 at the
    origin keeps x > -2 ... the tube [-3, 3] at height 2 is cut at x = -2."""
    rig = line_rig([-3.0], [3.0])
    N = np.array([1.0, 0, 1.0]) / math.sqrt(2)
    iv = shadows.row_visible(scene(hquad(10, 11, 10, 11, 1)), rig.struct, 0, [0, 0, 0], N)
    assert_intervals(iv, [(-2.0, 3.0)], 1e-12)
    assert shadows.row_visible(scene(hquad(10, 11, 10, 11, 1)), rig.struct, 0, [0, 0, 3], UP) == []


def test_concave_trough_shadows_itself():
    """A parabolic trough z = y^2 (exact quadratic Bezier across): a point on its floor off the
    middle is hidden from rows beyond the far wall by the surface itself, not near P (no acne);
    checked against rays on a fine tessellation."""
    net = U.trough_net()
    cs = scene(net)
    rig = U.RigStruct([-1.5, 2.5, 1.5], [1, 0, 0], [0, -1, 0], np.linspace(0, 5, 11), [0], [3.0])
    tris = U.tessellate([net], 200)
    y0 = -0.4
    P = np.array([0.1, y0, y0 * y0])
    N = np.array([0, -2 * y0, 1.0]) / math.hypot(2 * y0, 1)
    spacing = 3.0 / 3000
    hidden_rows = 0
    for row in range(11):
        iv = shadows.row_visible(cs, rig.struct, row, P, N, self_patch=0)
        xs, vis = U.brute_visible(P + 1e-5 * N, N, rig, row, tris, 3000, t_min=1e-4)
        assert U.mismatch_distance(xs, vis, iv) <= 2 * spacing, (row, iv)
        hidden_rows += not vis[(rig.axis_point(row, xs) - P) @ N > 0].all()
    assert hidden_rows >= 2


def test_no_flicker_between_neighbouring_points(teapot):
    """Along a line of floor points 1e-4 apart through the teapot's shadow the visible length
    changes smoothly (no pieces appearing and vanishing beyond the tolerance)."""
    nets, cs, rig, _ = teapot
    lengths = []
    for x in np.arange(-0.3, -0.25, 1e-4):
        iv = shadows.row_visible(cs, rig.struct, 4, [x, 0.05, 0.0], UP, tol=1e-4)
        lengths.append(visible_length(iv))
    jumps = np.abs(np.diff(lengths))
    assert jumps.max() < 20 * 1e-4 + 4 * 1e-4 * 0.6
    assert np.ptp(lengths) > 0.01  # the line does cross shadow edges


# ----------------------------------------------------------------------------------------------
# the API
def test_candidates_and_the_hierarchy(teapot):
    """The per-rig candidates (eq. (4) pyramid) change nothing; a point the teapot cannot shadow
    (far away on the floor) is settled without clipping."""
    nets, cs, rig, _ = teapot
    rng = np.random.default_rng(5)
    for _ in range(20):
        P = np.array([*rng.uniform(-0.5, 0.5, 2), 0.0])
        cand = shadows.shadow_candidates(cs, rig.struct, P, UP)
        assert len(nets) - 1 not in cand  # the floor under P cannot shadow it
        for row in (0, 5, 11):
            a = shadows.row_visible(cs, rig.struct, row, P, UP, self_patch=len(nets) - 1)
            b, _ = shadows.line_visible(cs, rig.struct, row, P, UP, candidates=cand)
            assert a == b
    far = [1.4, -1.4, 0.0]
    for row in range(12):
        iv, nodes = shadows.line_visible(cs, rig.struct, row, far, UP)
        assert nodes == 0 and len(iv) == 4
    above = [0.0, 0.0, 1.0]  # above the teapot: nothing between it and the C-plane
    assert len(shadows.shadow_candidates(cs, rig.struct, above, UP)) == 0


def test_penumbra_lines():
    """An offset line (penumbra option) is the row of a rig moved by the same offset; the offsets
    lie across the sight line, symmetric, within the tube's radius."""
    cs = scene(hquad(-0.2, 0.3, -0.05, 0.5, 1.0))
    rig = line_rig()
    moved = line_rig(offsets=(-0.01,), height=2.0 + 0.004)
    a, _ = shadows.line_visible(cs, rig.struct, 0, [0, 0, 0], UP, dy=-0.01, dz=-0.004)
    b = shadows.row_visible(cs, moved.struct, 0, [0, 0, 0], UP)
    assert_intervals(a, b, 1e-12)
    offs = np.array(shadows.penumbra_offsets(rig.struct, 0, [0.5, 1.0, 0.0], UP, 3))
    sight = np.array([-1.0, 2.0])  # (across, normal) parts of the axis point minus P
    assert np.allclose(offs @ sight, 0, atol=1e-15)
    assert np.allclose(offs[0], -offs[2]) and np.allclose(offs[1], 0)
    assert np.all(np.hypot(*offs.T) < rig.struct.radius)
    with pytest.raises(_clib.CLibError):
        shadows.penumbra_offsets(rig.struct, 0, [0.5, 1.0, 0.0], UP, 0)


def test_bad_arguments_and_limits():
    rig = line_rig()
    cs = scene(hquad(-0.2, 0.3, -0.5, 0.5, 1.0))
    buf = np.zeros(8)
    P, N = _clib.f64([0, 0, 0]), _clib.f64(UP)

    def call(row=0, P=P, N=N, self_patch=-1, tol=1e-4, max_iv=4, out=buf, handle=cs.handle,
             count=True):
        """(status, message, intervals): the count is left alone on an error."""
        niv = np.full(1, -9, np.int32)
        rc, msg = _clib.status("cl_row_visible", handle, _clib.ref(rig.struct), row, _clib.ptr(P),
                               _clib.ptr(N), self_patch, tol, _clib.ptr(out), max_iv,
                               _clib.ptr(niv, _clib._I32) if count else None)
        return rc, msg, int(niv[0])

    assert call()[::2] == (_clib.CL_OK, 2)
    rc, msg, n = call(max_iv=1)
    assert rc == _clib.CL_ERR_LIMIT and "more than 1 visible intervals" in msg and n == -9
    for bad, words in ((dict(row=1), "row 1 outside"), (dict(row=-1), "negative"),
                       (dict(P=_clib.f64([np.nan, 0, 0])), "point"),
                       (dict(N=_clib.f64([0, 0, 0])), "normal"), (dict(tol=0.0), "tolerance"),
                       (dict(tol=np.inf), "tolerance"), (dict(self_patch=5), "self patch 5"),
                       (dict(max_iv=-1), "interval array"), (dict(out=None), "interval array"),
                       (dict(count=False), "count"), (dict(handle=None), "scene is NULL")):
        rc, msg, n = call(**bad)
        assert rc == _clib.CL_ERR_ARG and words in msg and n == -9, (bad, msg)
    # behind the rig: nothing is emitted toward P
    assert call(P=_clib.f64([0, 0, 3]))[::2] == (_clib.CL_OK, 0)


def test_threads_agree(teapot):
    """cl_row_visible from several threads at once gives the serial answers (no shared state)."""
    nets, cs, rig, _ = teapot
    rng = np.random.default_rng(2)
    jobs = [(np.array([*rng.uniform(-0.4, 0.4, 2), 0.0]), r) for r in range(12) for _ in range(4)]
    serial = [shadows.row_visible(cs, rig.struct, r, P, UP) for P, r in jobs]
    out = [None] * len(jobs)

    def work(k0):
        for k in range(k0, len(jobs), 4):
            out[k] = shadows.row_visible(cs, rig.struct, jobs[k][1], jobs[k][0], UP)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == serial


cylinder_nets = U.round_bar_nets


@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-4, 1e-5])
@pytest.mark.parametrize("xc,zc,R", [(0.3, 1.0, 0.2), (0.05, 1.6, 0.3), (-0.7, 0.5, 0.1)])
def test_round_bar_shadow_ends_within_tolerance(tol, xc, zc, R):
    """A round bar (exact rational cylinder) between P and the row: the shadow's ends are where the
    lines of sight graze it, x' = z0 tan(phi -+ asin(R / D)), clipped to the tube [-3, 3]. The
    stated bound: each end within 0.4 tol times the tube length (the shadow stage aims at a quarter
    of tol for its chords, plus the merge of slivers up to half of it)."""
    rig = line_rig([-3.0], [3.0])
    cs = scene(*cylinder_nets(xc, zc, R))
    phi, alpha = math.atan2(xc, zc), math.asin(R / math.hypot(xc, zc))
    a, b = 2 * math.tan(phi - alpha), 2 * math.tan(phi + alpha)
    want = [(lo, hi) for lo, hi in ((-3.0, a), (b, 3.0)) if hi > lo]
    iv = shadows.row_visible(cs, rig.struct, 0, [0, 0, 0], UP, tol=tol)
    assert_intervals(iv, want, 0.4 * tol * 6.0)
