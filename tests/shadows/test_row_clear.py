"""A row whose lines no candidate can reach (cl_row_candidates, shadow.c): cl_shade then takes its
unshadowed light without a line. Held to the reference method ("clip", every line on its own) on
lines across the whole width P sees, on the office (flat occluders, P on walls, desks and floor)
and the teapot (P on an occluder, curved patches), on an occluder thinner than the spacing of
any fixed set of lines across the width, and on P's own patch, which is left out of the row's
candidates where the bounds of its parts about P show that it hides nothing: a dome P is on top
of, a trough P lies at the bottom of whose walls hide the rows low beside it."""
import json
import os

import numpy as np
import pytest

import _shadows_util as U
from _paths import SCENES

from cylinderlight import _clib, camera, shadows, visibility
from cylinderlight.clscene import CScene
from cylinderlight.scene import load_scene

SHARES = np.linspace(0.0, 1.0, 17)  # lines across the width P sees, its outer edges included


def whole(ivs, rig):
    """Do the parts ivs cover every tube (to rounding)?"""
    return len(ivs) == len(rig.x0) and all(
        abs(a - x0) <= 1e-9 and abs(b - x1) <= 1e-9 for (a, b), x0, x1 in zip(ivs, rig.x0, rig.x1))


def lines_whole(cs, rig, row, P, N, self_patch):
    """Does every line of SHARES across the width see every tube whole (the clip method)? None
    when P sees none of the width."""
    seen, u, t = shadows.penumbra_span(rig.struct, row, P, N)
    if not seen:
        return None
    for f in SHARES:
        s = t[0] + f * (t[1] - t[0])
        ivs = shadows.line_visible(cs, rig.struct, row, P, N, dy=u[0] * s, dz=u[1] * s,
                                   self_patch=self_patch, tol=1e-4, method="clip")[0]
        if not whole(ivs, rig):
            return False
    return True


def samples(name, w=40, h=30):
    scene = load_scene(os.path.join(SCENES, name + ".json"))
    cs = CScene(scene.patches)
    cam = camera.camera_from_scene(dict(scene.camera, width=w, height=h))
    hits = visibility.trace(cs, cam, aa=1)
    ok = hits["patch"].reshape(-1) >= 0
    with open(os.path.join(SCENES, name + ".json")) as f:
        lamp = json.load(f)["lamps"][0]
    return (cs, U.RigStruct.from_scene(lamp), hits["position"].reshape(-1, 3)[ok],
            hits["normal"].reshape(-1, 3)[ok], hits["patch"].reshape(-1)[ok])


@pytest.mark.parametrize("name, picks, caught", [("office", 60, 0.9), ("teapot_rows", 40, 0.5)])
def test_clear_rows_are_seen_whole_by_every_line(name, picks, caught):
    """Every row called clear is seen whole by every line across its width (never a shadow
    left out), and most rows that every line sees whole are called clear (the shortcut is
    taken: on the office the boxes of its flat occluders are the occluders)."""
    cs, rig, P, N, patch = samples(name)
    rng = np.random.default_rng(7)
    unshadowed = clear = shadowed = 0
    for k in rng.choice(len(P), picks, replace=False):
        for row in range(len(rig.row_offsets)):
            ref = lines_whole(cs, rig, row, P[k], N[k], int(patch[k]))
            got = _clib.row_clear(cs.handle, rig.struct, row, P[k], N[k], int(patch[k]))
            if ref is None:
                assert not got
                continue
            assert ref or not got, (name, k, row, P[k])
            unshadowed += ref
            shadowed += not ref
            clear += got
    assert shadowed > 0 and unshadowed > 0  # both cases exercised
    assert clear >= caught * unshadowed, (clear, unshadowed)


def test_a_rod_between_any_fixed_lines_keeps_the_row():
    """A rod along the tubes, 1/40 of the width P sees across it, in the middle of that width:
    between the lines of any fixed set of 17, yet it hides a stretch of the tubes from the lines
    it meets, so the row is not clear; moved out of the pyramid of P over the row, it is."""
    rig = U.RigStruct([0, 0, 2.0], [1, 0, 0], [0, -1, 0], [0.0], [-0.6], [0.6], radius=0.013)
    P, N = np.array([0.0, -0.3, 0.0]), np.array([0.0, 0.0, 1.0])
    seen, u, t = shadows.penumbra_span(rig.struct, 0, P, N)
    assert seen
    # the line through the middle of the width at the rod's height, and the width there
    h, mid = 1.0, 0.5 * (t[0] + t[1])
    T = rig.origin + u[0] * mid * rig.across + u[1] * mid * rig.normal
    c = P + (T - P) * h / (T[2] - P[2])
    half = 0.5 * (t[1] - t[0]) * h / (T[2] - P[2]) / 40
    for y, expect in ((c[1], False), (c[1] + 0.2, True)):
        lo, hi = [-0.2, y - half, h - half], [0.2, y + half, h + half]
        cs = U.cscene_of(U.box_nets(lo, hi))
        assert _clib.row_clear(cs.handle, rig.struct, 0, P, N) is expect, y
        hidden = [not whole(shadows.line_visible(cs, rig.struct, 0, P, N, dy=u[0] * mid,
                                                 dz=u[1] * mid, tol=1e-4, method="clip")[0], rig)]
        assert hidden == [not expect]


ROWS = [0.0, 0.5, -0.5, 1.0, 1.6, -2.4, 3.0, -4.0, 8.0]  # across offsets; tubes 2 above P


@pytest.mark.parametrize("shape", ["dome", "trough"])
def test_own_patch_left_out_only_where_it_hides_nothing(shape):
    """P's own patch (cl_row_candidates with self_patch) is left out of a row's candidates only
    where every line across the width sees every tube whole (the clip method with P's own patch):
    on top of a dome (z = -(x^2 + y^2)), every row; at the bottom of a trough (z = y^2, walls at 45
    degrees seen from P), the rows above its walls, and none of the rows its walls hide. P's patch
    is the only occluder, so a row it is left out of has no candidate and no line."""
    net = U.quadric_net(-1.0, -1.0) if shape == "dome" else U.quadric_net(0.0, 1.0)
    cs = U.cscene_of([net])
    rig = U.RigStruct([0, 0, 2.0], [1, 0, 0], [0, -1, 0], ROWS, [-0.6], [0.6], radius=0.013)
    P, N = np.zeros(3), np.array([0.0, 0.0, 1.0])
    clear, whole_rows, by_chain = [], [], 0
    for row in range(len(ROWS)):
        ref = lines_whole(cs, rig, row, P, N, 0)
        got = _clib.row_clear(cs.handle, rig.struct, row, P, N, 0)
        assert ref is not None
        assert ref or not got, (shape, row, ROWS[row])
        # as any other candidate (P not said to be on it): down its hierarchy's control points
        by_chain += got and not _clib.row_clear(cs.handle, rig.struct, row, P, N, -1)
        clear.append(got)
        whole_rows.append(ref)
    if shape == "dome":
        assert all(clear)
    else:
        # elevation sines of the rows' lines against the walls' 0.71 at most (y / sqrt(1 + y^2))
        assert clear[:4] == [True] * 4 and whole_rows[5:] == [False] * 4, (clear, whole_rows)
        assert by_chain > 0  # rows the hierarchy's hulls about P do not clear
