"""The pencil method's examination of the hierarchy's inner nodes (a patch's root and its first
level, shadow.c's inner_exam): a node whose crossing with the scan plane joins two points of its
edges inside the wedge, with no trim curve across it, is settled by its chords when they leave at
most tol_x of its hull's projection open, before its stored children are looked at. Held here to
closed forms, to ray casting on a fine tessellation and to the clip method (which never examines
an inner node), on bumps whose crossing ends on the patch's edges, grazing silhouettes inside
them, planes nearly tangent to them and trim boundaries across them."""
import math

import numpy as np
import pytest

import _shadows_util as U
from _method_util import TOL, agree, agree_pair, offsets, tol_x

from cylinderlight import shadows
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet


UP = np.array([0.0, 0.0, 1.0])
HALF_X, HALF_Y = 0.4, 0.3  # the bump's patch spans [-HALF_X, HALF_X] x [-HALF_Y, HALF_Y]


def bump_net(height):
    """A bicubic patch at z = 1 + height * 16 s (1 - s) t (1 - t) over the rectangle (s, t its
    parameters along x and y): z = 1 all around its edges, the bump's top at its middle. The
    Bernstein coefficients of s (1 - s) in degree 3 are (0, 1/3, 1/3, 0)."""
    b = np.array([0.0, 1.0, 1.0, 0.0]) / 3.0
    net = np.ones((4, 4, 4))
    for i in range(4):
        for j in range(4):
            net[i, j, :3] = (-HALF_X + 2 * HALF_X * i / 3, -HALF_Y + 2 * HALF_Y * j / 3,
                             1.0 + 16.0 * height * b[i] * b[j])
    return net


def rays_agree(cs, tris, rig, row, P, N=UP):
    """The pencil method's parts of the row's axis against rays cast to 2000 points of it through
    the triangles tris (a tessellation whose error is far below tol_x): they differ only within
    2 tol_x of an end."""
    pencil, _ = shadows.line_visible(cs, rig.struct, row, P, N, tol=TOL)
    xs, vis = U.brute_visible(P, N, rig, row, tris, samples=2000)
    assert U.mismatch_distance(xs, vis, pencil) <= 2 * tol_x(rig, TOL), (P, row, pencil)
    return pencil


def test_a_bump_settled_at_its_root():
    """Seen from below, the bump's crossing runs from its edge x = -0.4 to x = 0.4, where z = 1 on
    every line: the hidden stretch is exactly [-0.8, 0.8] (z0 X / Z with z0 = 2), which the root's
    chords already bound to tol_x (its hull reaches no farther there). So one examination settles
    the line, where the clip method splits the patch down to its stored leaves."""
    nets = [bump_net(0.05)]
    cs = U.cscene_of(nets)
    rig = U.RigStruct([0, 0, 2.0], [1, 0, 0], [0, -1, 0], [0.0, -0.3, 0.25], [-1.0], [1.0])
    P = np.zeros(3)
    for row in range(3):
        pencil, nodes = shadows.line_visible(cs, rig.struct, row, P, UP, tol=TOL)
        clip, clip_nodes = shadows.line_visible(cs, rig.struct, row, P, UP, tol=TOL,
                                                method="clip")
        assert nodes == 1 and clip_nodes > 1, (row, nodes, clip_nodes)
        assert len(pencil) == 2, pencil
        assert abs(pencil[0][1] + 0.8) <= tol_x(rig) and abs(pencil[1][0] - 0.8) <= tol_x(rig)
        agree(cs, rig, row, P, UP)
        rays_agree(cs, U.tessellate(nets, 128), rig, row, P)
        agree_pair(cs, rig, row, P, UP)


def wall_rig(heights):
    """Rows along x on a wall at y = 2 facing -y, at the given heights."""
    return U.RigStruct([0.0, 2.0, 0.0], [1, 0, 0], [0, 0, 1], heights, [-1.0], [1.0])


@pytest.mark.parametrize("height", [0.03, 0.1])
def test_grazing_silhouettes_of_a_bump(height):
    """Points beside the bump at about its height, facing rows on a wall beyond it: the planes
    through them and the rows graze the bump, cutting it in arcs from edge to edge or in closed
    loops, whose projections end where a line of sight touches them inside the patch (a
    silhouette). Every line of a pair, held to clip and the axes to rays."""
    nets = [bump_net(height)]
    cs, tris = U.cscene_of(nets), U.tessellate(nets, 128)
    N = np.array([0.0, 1.0, 0.0])
    rig = wall_rig([1.0 + height * f for f in (-1.0, 0.5, 1.5, 3.0)])
    inner = 0
    for x in (-0.9, -0.2, 0.6):
        for z in (1.0 + 0.3 * height, 1.0 + 0.9 * height, 1.0 + 1.2 * height):
            P = np.array([x, -1.0, z])
            for row in range(4):
                for dy, dz in offsets(rig, row, P, N):
                    agree(cs, rig, row, P, N, dy=dy, dz=dz)
                rays_agree(cs, tris, rig, row, P, N)
                agree_pair(cs, rig, row, P, N)
                _, nodes = shadows.line_visible(cs, rig.struct, row, P, N, tol=TOL)
                _, clip_nodes = shadows.line_visible(cs, rig.struct, row, P, N, tol=TOL,
                                                     method="clip")
                inner += nodes < clip_nodes
    assert inner >= 1  # a line that the inner nodes settled


@pytest.mark.parametrize("eps", [-1e-3, -1e-6, 0.0, 1e-6, 1e-3])
def test_scan_plane_nearly_tangent_to_a_bump(eps):
    """P level with the bump's top, facing a row 3 beyond it on a wall: the plane through P and
    the row's axis is the bump's tangent plane at its top (z = 1 + height) when eps = 0, tilted by
    the angle eps otherwise. Below the top it cuts the bump in a closed loop that meets none of
    the patch's edges (so no chord: only refinement finds it), hiding about 3 times the loop's
    width; above it, nothing."""
    height = 0.1
    nets = [bump_net(height)]
    cs = U.cscene_of(nets)
    P, N = np.array([0.0, -1.0, 1.0 + height]), np.array([0.0, 1.0, 0.0])
    rig = wall_rig([1.0 + height + 3.0 * math.tan(eps)])
    pencil, _ = agree(cs, rig, 0, P, N)
    agree_pair(cs, rig, 0, P, N)
    hidden = 2.0 - sum(b - a for a, b in pencil)
    # the plane is |eps| below the top at the bump (1 from P): z = 1 + 16 h s(1-s) t(1-t) falls
    # by 6.25 h dx^2 along x from there (dx = 0.8 ds), so the loop is 2 sqrt(|eps| / (6.25 h))
    # wide, projected 3 times as wide onto the row
    if eps < 0:
        want = 3.0 * 2.0 * math.sqrt(-eps / (6.25 * height))
        assert abs(hidden - want) <= 0.05 * want + 2 * tol_x(rig), (hidden, want)
    if eps > 0:
        assert hidden <= tol_x(rig)
    if abs(eps) >= 1e-3:
        rays_agree(cs, U.tessellate(nets, 128), rig, 0, P, N)


def trimmed_bump(loop, height=0.05):
    """The bump with a hole (the loop, in its parameters)."""
    net = bump_net(height)
    outer = [(0, 0), (1, 0), (1, 1), (0, 1)]
    return CScene(PatchSet([[3, 3]], [0], net.reshape(-1, 4), face=[0], face_loop_offset=[0, 2],
                           loop_vertex_offset=[0, 4, 4 + len(loop)], loop_uv=outer + loop))


def test_trim_boundaries_across_a_bump():
    """A round hole in the bump (a 64-gon trim loop): its root and first level are crossed by the
    trim curve, so they are never settled by their chords; lines across the hole, grazing it and
    beside it, held to clip (the light passes through the hole)."""
    c, r = (0.5, 0.45), 0.2
    loop = [(c[0] + r * math.cos(a), c[1] + r * math.sin(a))
            for a in np.linspace(0.0, 2 * math.pi, 64, endpoint=False)]
    cs = trimmed_bump(loop)
    rig = U.RigStruct([0, 0, 2.0], [1, 0, 0], [0, -1, 0], [0.0], [-1.0], [1.0])
    through = 0
    for y in np.linspace(-0.3, 0.3, 13):
        P = np.array([0.05, y, 0.0])
        for dy, dz in offsets(rig, 0, P, UP):
            pencil, _ = agree(cs, rig, 0, P, UP, dy=dy, dz=dz)
            through += sum(1 for a, b in pencil if a > -0.75 and b < 0.75)
        agree_pair(cs, rig, 0, P, UP)
    assert through > 5  # lines that see the light through the hole
