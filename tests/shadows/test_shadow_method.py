"""The shadow stage's methods (render.shadow_method): the default "pencil" held to "clip", the
reference (today's Bezier clipping line by line), on adversarial lines, and both to closed forms
where one exists. Each method finds an end of a visible part to tol_x (the tolerance times the
shortest tube) and closes gaps up to half of it, so the two may disagree on pieces of the line up
to 2 tol_x long, never more."""
import json
import math
import os

import numpy as np
import pytest

import _shadows_util as U
from _method_util import TOL, agree, agree_pair, disagreement, offsets, tol_x
from _stability_util import elevate
from _paths import SCENES

from cylinderlight import _clib, camera, shadows, visibility
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet
from cylinderlight.render import shade_points
from cylinderlight.scene import SceneError, load_scene

UP = np.array([0.0, 0.0, 1.0])


def hidden_count(ivs, rig):
    """Occluded stretches of the row between its visible parts (tube gaps not counted)."""
    x0, x1 = rig.x0[0], rig.x1[-1]
    edges = [x0] + [v for iv in ivs for v in iv] + [x1]
    gaps = [(a, b) for a, b in zip(edges[0::2], edges[1::2]) if b - a > 1e-9]
    tube_gaps = list(zip(rig.x1[:-1], rig.x0[1:]))
    return sum(1 for a, b in gaps
               if not any(abs(a - g0) < 1e-9 and abs(b - g1) < 1e-9 for g0, g1 in tube_gaps))


@pytest.fixture(scope="module")
def teapot():
    scene = load_scene(os.path.join(SCENES, "teapot_rows.json"))
    cs = CScene(scene.patches)
    cam = camera.camera_from_scene(dict(scene.camera, width=48, height=36))
    hits = visibility.trace(cs, cam, aa=1)
    ok = hits["patch"].reshape(-1) >= 0
    with open(os.path.join(SCENES, "teapot_rows.json")) as f:
        lamp = json.load(f)["lamps"][0]
    return (scene, cs, U.RigStruct.from_scene(lamp), hits["position"].reshape(-1, 3)[ok],
            hits["normal"].reshape(-1, 3)[ok], hits["patch"].reshape(-1)[ok])


def test_points_on_the_teapot_and_its_floor(teapot):
    """Samples of the camera on the teapot (P on an occluder: its own patch shadows it) and on the
    floor, every row, the axis and the outer edges of the width P sees: lid, spout and handle
    make several hidden stretches on one line."""
    scene, cs, rig, P, N, patch = teapot
    rng = np.random.default_rng(3)
    floor = scene.patches.n - 1
    on_teapot = np.nonzero(patch != floor)[0]
    on_floor = np.nonzero(patch == floor)[0]
    picks = np.concatenate([rng.choice(on_teapot, 25, replace=False),
                            rng.choice(on_floor, 25, replace=False)])
    most = 0
    for k in picks:
        for row in range(len(rig.row_offsets)):
            for dy, dz in offsets(rig, row, P[k], N[k]):
                _, ref = agree(cs, rig, row, P[k], N[k], int(patch[k]), dy, dz)
                most = max(most, hidden_count(ref, rig))
            agree_pair(cs, rig, row, P[k], N[k], int(patch[k]))
    assert most >= 2  # the cases were exercised: lines with more than one hidden stretch


def test_floor_points_with_several_hidden_stretches(teapot):
    """Floor points next to the teapot along the rows' axis, where a line passes the spout, the
    body and the handle: several hidden stretches, every one held."""
    scene, cs, rig, *_ = teapot
    many = paired = 0
    floor = scene.patches.n - 1
    for x in np.linspace(-0.45, 0.45, 7):
        for y in np.linspace(-0.25, 0.25, 5):
            P = np.array([x, y, 0.0])
            for row in range(len(rig.row_offsets)):
                for dy, dz in offsets(rig, row, P, UP):
                    _, ref = agree(cs, rig, row, P, UP, -1, dy, dz)
                    many = max(many, hidden_count(ref, rig))
                parts = agree_pair(cs, rig, row, P, UP, floor)
                paired = max([paired] + [hidden_count(iv, rig) for iv in parts])
    assert many >= 3 and paired >= 3


def bar_rig(height=2.0):
    return U.RigStruct([0, 0, height], [1, 0, 0], [0, -1, 0], [0.0], [-1.0], [1.0])


@pytest.mark.parametrize("eps", [-1e-3, -1e-7, 0.0, 1e-7, 1e-3])
def test_scan_plane_tangent_to_a_round_bar(eps):
    """A round bar along the rows (4 exact rational patches), the row placed so that the plane
    through P and its axis touches the bar (eps: the plane's angle off the tangent): the bar hides
    the whole row or none of it, and both methods say the same."""
    yc, zc, R, z0 = 0.3, 1.0, 0.1, 2.0
    nets, _ = U.turned_bar([0.0, 0.0, 0.0], np.array([0.0, yc, zc]), R, 0.0, half=0.5)
    cs = U.cscene_of(nets)
    phi = math.atan2(zc, yc) + math.asin(R / math.hypot(yc, zc)) + eps  # the upper tangent
    y_row = z0 / math.tan(phi)
    rig = U.RigStruct([0, 0, z0], [1, 0, 0], [0, -1, 0], [-y_row], [-1.0], [1.0])
    P = np.zeros(3)
    pencil, _ = agree(cs, rig, 0, P, UP)
    # the pair's lines off the axis: the axis' plane within 1e-7 of the tangent cuts the bar in
    # a sliver that a method may see or miss (the walks of a pair clip to their wedge, which
    # keeps it; clip's line on its own loses it), and a hair's change of angle decides it
    agree_pair(cs, rig, 0, P, UP, shares=(0.0, 1.0, 0.25, 0.75, 0.125, 0.875))
    seen = sum(b - a for a, b in pencil)
    # cut (eps < 0), the bar (x in [-0.5, 0.5], Z about 1.02 at the tangent) hides all of the row
    # but about 0.02 at each end; missed (eps > 0), nothing
    if eps < -1e-6:
        assert seen <= 0.05
    if eps > 1e-6:
        assert seen >= 2.0 - 2 * tol_x(rig)


@pytest.mark.parametrize("xc,zc,R", [(0.15, 1.0, 0.05), (-0.2, 0.6, 0.02), (0.0, 1.4, 0.2)])
def test_grazing_silhouettes_of_round_bars(xc, zc, R):
    """Bars across the rows: each end of the hidden stretch is where a plane through P touches the
    bar (a silhouette grazed by the lines of sight), the closed form of _shadows_util's
    bar_silhouette; both methods find it to tol_x, at the axis and at the outer edges of the
    width."""
    cs = U.cscene_of(U.round_bar_nets(xc, zc, R))
    rig = bar_rig()
    P = np.zeros(3)
    tri = U.bar_silhouette(P, xc, zc, R)
    want = sorted(2.0 * x / z for x, z in ((tri[0][0][0], tri[0][0][2]),
                                            (tri[0][1][0], tri[0][1][2])))
    agree_pair(cs, rig, 0, P, UP)
    for dy, dz in offsets(rig, 0, P, UP):
        pencil, _ = agree(cs, rig, 0, P, UP, dy=dy, dz=dz)
        if dy == 0.0 and dz == 0.0:
            assert len(pencil) == 2
            assert abs(pencil[0][1] - want[0]) <= tol_x(rig)
            assert abs(pencil[1][0] - want[1]) <= tol_x(rig)


def trimmed_plate(loop):
    """A plate at z = 1 over [-1, 1]^2 with a hole (the loop, in the patch's parameters)."""
    net = U.quad_net([[-1, -1, 1.0], [1, -1, 1.0], [1, 1, 1.0], [-1, 1, 1.0]])
    outer = [(0, 0), (1, 0), (1, 1), (0, 1)]
    return CScene(PatchSet([[1, 1]], [0], net.reshape(-1, 4), face=[0],
                           face_loop_offset=[0, 2],
                           loop_vertex_offset=[0, 4, 4 + len(loop)], loop_uv=outer + loop))


def polygon_chord(poly, y):
    """The x range where the line at y crosses the polygon (straight edges), or None."""
    xs = []
    for (xa, ya), (xb, yb) in zip(poly, poly[1:] + poly[:1]):
        if (ya <= y) != (yb <= y):  # half-open: a vertex on the line counts once
            xs.append(xa + (y - ya) * (xb - xa) / (yb - ya))
    return (min(xs), max(xs)) if xs else None


def test_trim_boundaries():
    """A plate at z = 1 (halfway to the row) with a round hole, a 64-gon trim loop: lines across
    the hole, tangent to its edge and beside it; the light passes through the hole only, each
    end where the line leaves the polygon (projected twice as far), and both methods agree."""
    c, r = (0.55, 0.45), 0.12
    loop = [(c[0] + r * math.cos(a), c[1] + r * math.sin(a))
            for a in np.linspace(0.0, 2 * math.pi, 64, endpoint=False)]
    cs = trimmed_plate(loop)
    rig = bar_rig()
    hole = [(2 * u - 1, 2 * v - 1) for u, v in loop]  # the plate maps (u, v) to (2u-1, 2v-1)
    yc = 2 * c[1] - 1
    checked = 0
    for s in np.linspace(-0.26, 0.26, 27):
        P = np.array([0.0, 2 * (yc + s), 0.0])  # the plane through P and the row meets the
        agree_pair(cs, rig, 0, P, UP)           # plate along y = P's y / 2
        for dy, dz in offsets(rig, 0, P, UP):
            pencil, _ = agree(cs, rig, 0, P, UP, dy=dy, dz=dz)
            chord = polygon_chord(hole, yc + s)
            if dy == 0.0 and chord and chord[1] - chord[0] > 4 * tol_x(rig):
                assert len(pencil) == 1
                assert abs(pencil[0][0] - 2 * chord[0]) <= tol_x(rig)
                assert abs(pencil[0][1] - 2 * chord[1]) <= tol_x(rig)
                checked += 1
            elif dy == 0.0 and not chord:
                assert pencil == []
    assert checked > 10


def test_patches_crossing_the_c_plane():
    """Slanted walls from below P's level to above the rig, and a curved sheet through the
    C-plane: the parts beyond the row hide nothing; both methods agree on random points."""
    rng = np.random.default_rng(5)
    wall = U.quad_net([[0.2, -1, -0.5], [0.9, -1, 3.0], [0.9, 1, 3.0], [0.2, 1, -0.5]])
    sheet = np.zeros((4, 2, 4))
    for i, (x, z) in enumerate([(-0.8, 0.5), (-0.2, 1.5), (-0.6, 2.5), (-0.1, 3.5)]):
        for j, y in enumerate((-1.0, 1.0)):
            sheet[i, j] = (x, y, z, 1.0)
    cs = U.cscene_of([wall, sheet])
    rig = U.RigStruct([0, 0, 2.0], [1, 0, 0], [0, -1, 0], [-0.3, 0.0, 0.3], [-1.0, 0.05],
                      [-0.05, 1.0])
    for _ in range(40):
        P = np.array([*rng.uniform(-0.5, 0.5, 2), rng.uniform(0.0, 0.4)])
        N = rng.normal(size=3)
        N[2] = abs(N[2]) + 0.3
        N /= np.linalg.norm(N)
        for row in range(3):
            for dy, dz in offsets(rig, row, P, N):
                agree(cs, rig, row, P, N, dy=dy, dz=dz)
            agree_pair(cs, rig, row, P, N)


def test_shaded_points_agree_within_the_tolerance(teapot):
    """cl_shade with each method on the same samples: the illuminance agrees to the tolerance
    (relative to each sample's, floored at 1e-3 of the largest)."""
    scene, cs, rig, P, N, patch = teapot
    k = np.random.default_rng(9).permutation(len(P))[:300]
    E = {m: shade_points(cs, scene, P[k], N[k], self_patch=patch[k], want_radiance=False,
                         settings={"shadow_method": m})[0] for m in ("pencil", "clip")}
    floor = np.maximum(E["clip"], 1e-3 * E["clip"].max())
    assert np.max(np.abs(E["pencil"] - E["clip"]) / floor) <= 2 * TOL


def test_bad_method_is_refused(tmp_path):
    scene = {"format": "cylinderlight-scene/1", "units": "m",
             "objects": [{"quad": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]}],
             "lamps": [], "render": {"shadow_method": "fast"}}
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scene))
    with pytest.raises(SceneError, match="render.shadow_method"):
        load_scene(str(path))
    cs = U.cscene_of([U.quad_net([[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]])])
    rig = bar_rig()
    with pytest.raises(ValueError, match="method"):
        shadows.line_visible(cs, rig.struct, 0, [0, 0, 0], UP, method="fast")
    buf, count = np.zeros(8), np.zeros(1, np.int32)
    rc, msg = _clib.status(
        "cl_probe_line_visible", cs.handle, _clib.ref(rig.struct), 0, 0.0, 0.0,
        _clib.ptr(_clib.f64([0, 0, 0])), _clib.ptr(_clib.f64(UP)), -1, 1e-3, None, 0,
        _clib.ptr(buf), 4, _clib.ptr(count, _clib._I32), None, 7)
    assert rc == _clib.CL_ERR_ARG and "shadow method 7" in msg


def test_curved_sheet_against_rays():
    """A bicubic (polynomial) sheet bulging down toward the floor between two rows, seen from
    floor points below and beside it: most of its sub-patches face P with no fold (the pencil
    method's exact chords), its rim and bulge make the folds. Both methods against 2000 rays
    per line on a 48 x 48 tessellation, and against each other."""
    net = np.zeros((4, 4, 4))
    for i in range(4):
        for j in range(4):
            x, y = -0.5 + i / 3, -0.4 + 0.8 * j / 3
            sag = 0.35 if 0 < i < 3 and 0 < j < 3 else 0.0
            net[i, j] = (x, y, 1.0 - sag + 0.1 * x, 1.0)
    cs = U.cscene_of([net])
    tris = U.tessellate([net], 48)
    rig = U.RigStruct([-1.0, 0.45, 2.0], [1, 0, 0], [0, -1, 0], [0.0, 0.3, 0.6, 0.9],
                      [0.0], [2.0])
    spacing = 2.0 / 2000
    rng = np.random.default_rng(11)
    shadowed = 0
    for _ in range(8):
        P = np.array([*rng.uniform(-0.6, 0.6, 2), 0.0])
        for row in range(4):
            pencil, _ = agree(cs, rig, row, P, UP, tol=1e-4)
            agree_pair(cs, rig, row, P, UP, tol=1e-4)
            xs, vis = U.brute_visible(P, UP, rig, row, tris, 2000)
            assert U.mismatch_distance(xs, vis, pencil) <= 2 * spacing, (P, row, pencil)
            shadowed += not vis.all()
    assert shadowed > 8


def test_vertical_ruled_face_seen_from_below():
    """A face of the linkrods part (bench/scenes/linkrods_rows.json): a cubic curve swept 75 mm
    upward, seen from a floor point beside it along the lines across row 4's width; the
    lines of sight pass above and below its rim. Both methods against rays on a fine
    tessellation (a shortcut that took such a face's chord as exact hid 0.43 m of the row that
    the rays see at offset -0.00325; a chord across a sub-patch whose crossing leaves it through
    its rim and comes back, taken as tight, hid 0.12-0.31 m at offsets -0.00975 and -0.0065)."""
    xy = [(-0.04883083964556534, -0.03750000000000708), (0.00505716471337625, -0.018909869034031),
          (0.05240356254463552, -0.008641326678490435), (0.10116916035439938, -0.0125000000000128)]
    net = np.array([[[x, y, z, 1.0] for z in (0.059993081617799975, 0.1349930816178001)]
                    for x, y in xy])
    cs = U.cscene_of([net])
    tris = U.tessellate([net], 200)
    origin = np.array([-1.275, 0.825, 1.6])
    offsets, x0 = [0.15 * k for k in range(12)], [0.65 * k for k in range(4)]
    x1 = [x + 0.6 for x in x0]
    rig = U.RigStruct(origin, [1, 0, 0], [0, -1, 0], offsets, x0, x1, 0.013)
    P, row = np.array([0.09974346, -0.03447182, 0.0]), 4
    _, u, t = shadows.penumbra_span(rig.struct, row, P, UP)
    for s in np.linspace(t[0], t[1], 9):
        dy, dz = u[0] * s, u[1] * s
        pencil, _ = agree(cs, rig, row, P, UP, dy=dy, dz=dz, tol=1e-6)
        moved = U.RigStruct(origin + dy * rig.across + dz * rig.normal, [1, 0, 0], [0, -1, 0],
                            offsets, x0, x1, 0.013)
        xs, vis = U.brute_visible(P, UP, moved, row, tris, 4000)
        assert U.mismatch_distance(xs, vis, pencil) <= 2 * (x1[-1] - x0[0]) / 4000, (s, pencil)


def test_high_degree_occluders_hide_what_their_bicubics_hide(teapot):
    """Above 16 control points the projection's range over a sub-patch's cut is taken from the
    convex hull of its control points seen from P (cut_projection_hull), below from every pair
    across the scan plane: the teapot's bicubics raised to degree 6 x 8 (the same surfaces, 63
    control points each, as a CAD part's converted fillets have) must hide what the bicubics hide,
    to 2 tol_x, on floor points around the teapot, every row, the axis and the width's edges."""
    scene, cs, rig, *_ = teapot
    nets, _ = U.scene_nets("teapot_rows")
    high = U.cscene_of([elevate(elevate(n, 0, 3), 1, 5) if n.shape[0] == 4 else n for n in nets])
    worst, shadowed = 0.0, 0
    for x in np.linspace(-0.4, 0.4, 5):
        for y in np.linspace(-0.3, 0.3, 4):
            P = np.array([x, y, 0.0])
            for row in range(0, len(rig.row_offsets), 2):
                for dy, dz in offsets(rig, row, P, UP):
                    a, _ = shadows.line_visible(cs, rig.struct, row, P, UP, dy=dy, dz=dz, tol=TOL)
                    b, _ = shadows.line_visible(high, rig.struct, row, P, UP, dy=dy, dz=dz,
                                                tol=TOL)
                    worst = max(worst, max(disagreement(a, b, rig.x0[0], rig.x1[-1]),
                                           default=0.0))
                    shadowed += hidden_count(a, rig) > 0
    assert worst <= 2.0 * tol_x(rig) * (1 + 1e-9), worst
    assert shadowed >= 40  # the teapot shadowed these lines


def test_pairs_of_lines_over_high_degree_occluders(teapot):
    """The teapot raised to degree 6 x 8 (63 control points per patch: the values a pair's sector
    keeps of each sub-patch take four times a bicubic's room, and the projection's range comes
    from the hull of the control points): floor points in its shadows, every line of each pair
    held to clip's answer and to the walk that examines every sub-patch afresh (agree_pair)."""
    nets, _ = U.scene_nets("teapot_rows")
    high = U.cscene_of([elevate(elevate(n, 0, 3), 1, 5) if n.shape[0] == 4 else n for n in nets])
    _, _, rig, *_ = teapot
    shadowed = 0
    for x, y in [(-0.3, 0.1), (-0.1, -0.2), (0.0, 0.25), (0.15, 0.0), (0.3, -0.1), (0.4, 0.2)]:
        P = np.array([x, y, 0.0])
        for row in range(1, len(rig.row_offsets), 3):
            parts = agree_pair(high, rig, row, P, UP)
            shadowed += any(hidden_count(iv, rig) > 0 for iv in parts)
    assert shadowed >= 4  # the teapot shadowed these pairs


@pytest.mark.parametrize("method", ["pencil", "clip"])
@pytest.mark.parametrize("a, h, u_peak, tol", [
    (16.0, 0.035, 0.375, 1e-3), (16.0, 0.079, 0.375, 1e-3), (16.0, 0.112, 0.375, 1e-3),
    (16.0, 0.00112, 0.6, 1e-3), (0.05, 0.02, 0.375, 1e-2), (0.01, 0.1, 0.375, 1e-3)])
def test_crossing_through_the_rim_and_back(method, a, h, u_peak, tol):
    """A vertical ruled face (a parabola swept upward, degree (2, 1)) seen from a floor point
    below it: the scan plane y = k z cuts it along v(u) = 1 + a (h^2 - (u - u_peak)^2), which
    rises above the rim (v = 1) for |u - u_peak| < h and comes back, so the rays between the two
    rim crossings pass over the face while a sub-patch's corners give one chord across it. The
    visible window is the projection of those rim points from P onto the row: closed form.
    The cases: a chord that spans the hull's projected range of one stored leaf (u in [1/4, 1/2]);
    an excursion of 2e-5 of the face's height, where a clipped sub-patch is flat enough for its
    chord; a rim nearly in the scan plane (small a, the rays pass within 2-10 um of it), where
    whole stored nodes are (flat_chords)."""
    zl, zh, k = 0.05, 0.15, 0.2
    # y(u) = k (zl + v(u) (zh - zl)) puts the crossing on v(u); its quadratic Bernstein form
    y0, y1 = (k * (zl + (1.0 + a * (h * h - (u - u_peak) ** 2)) * (zh - zl)) for u in (0.0, 1.0))
    slope0 = 2 * a * u_peak * k * (zh - zl)
    xy = [(-0.2, y0), (0.0, y0 + 0.5 * slope0), (0.2, y1)]
    net = np.array([[[x, y, z, 1.0] for z in (zl, zh)] for x, y in xy])
    cs = U.cscene_of([net])
    # one tube of 2 m along x at height 1, its axis in the plane y = k z
    rig = U.RigStruct([-1.0, k, 1.0], [1, 0, 0], [0, -1, 0], [0.0], [0.0], [2.0])
    # the rim point x(u) = -0.2 + 0.4 u at z = zh, seen from P = 0 on the row at z = 1
    exact = [(-0.2 + 0.4 * (u_peak + s * h)) / zh + 1.0 for s in (-1, 1)]
    assert exact[1] - exact[0] > 2.0 * tol_x(rig, tol)  # a window the methods must keep
    got = shadows.line_visible(cs, rig.struct, 0, np.zeros(3), UP, tol=tol, method=method)[0]
    assert len(got) == 1, got
    assert np.allclose(got[0], exact, rtol=0, atol=tol_x(rig, tol)), (got, exact)
