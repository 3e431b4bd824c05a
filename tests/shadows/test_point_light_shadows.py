"""Shadows of point lights (the paper's Fig. 9b comparison; cl_point_light_visible): the answer
matches ray casting against a fine tessellation at points on the floor of teapot_rows and on the
teapot itself (which shadows itself), grids lit by a point light are dark exactly in the box's
shadow and follow the inverse-square law elsewhere, and bad input is refused with a message."""
import numpy as np
import pytest

from _shadows_util import cscene_of, eval_net, ray_blocked, scene_nets, tessellate
from _stability_util import make_scene, scene_dict
from cylinderlight import _clib, shadows
from cylinderlight.studies import grid_illuminance

LIGHT = np.array([0.25, -0.35, 0.9])
SHIFTS = 2e-3 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])


def brute(P, tris, near=1e-3):
    """Blocked by the mesh (rays cast from the light to each point, stopping `near` (1 mm) short
    of it: the mesh of P's own patch lies up to a fraction of a millimetre off the true surface
    there), and whether that changes when the light moves by 2 mm (rays that pass that close to
    a silhouette, where the mesh's chord error could decide: not compared)."""
    def blocked_from(L):
        d = L - P
        return ray_blocked(L, P + near * d / np.linalg.norm(d, axis=1, keepdims=True), tris, 1e-9)

    blocked = blocked_from(LIGHT)
    moved = np.stack([blocked_from(LIGHT + d) for d in SHIFTS], axis=1)
    return blocked, (moved != blocked[:, None]).any(axis=1)


@pytest.fixture(scope="module")
def teapot():
    nets, _ = scene_nets("teapot_rows")
    return nets, cscene_of(nets), tessellate(nets, 40)


def test_floor_points_match_ray_casting(teapot):
    nets, cs, tris = teapot
    rng = np.random.default_rng(3)
    P = np.c_[rng.uniform(-0.45, 0.45, (200, 2)), np.zeros(200)]
    N = np.tile([0.0, 0.0, 1.0], (200, 1))
    vis = shadows.point_light_visible(cs, P, N, LIGHT, np.full(200, len(nets) - 1, np.int32))
    blocked, unsure = brute(P, tris)
    assert blocked.sum() > 30 and (~blocked).sum() > 30, "the teapot's shadow is in the sample"
    assert unsure.mean() < 0.05
    ok = ~unsure
    assert np.array_equal(vis[ok] == 0.0, blocked[ok])
    assert np.all((vis == 0.0) | (vis == 1.0) | unsure), "fractions only at a shadow's edge"


def test_teapot_points_shadow_each_other_as_ray_casting_says(teapot):
    nets, cs, tris = teapot
    rng = np.random.default_rng(4)
    P, N, patch = [], [], []
    for p in rng.integers(0, len(nets) - 1, 300):  # teapot patches only
        s, t = rng.uniform(0.05, 0.95, 2)
        q = eval_net(nets[p], [s, s + 1e-6], [t, t + 1e-6])
        n = np.cross(q[1, 0] - q[0, 0], q[0, 1] - q[0, 0])
        if not np.linalg.norm(n) > 0:
            continue
        n /= np.linalg.norm(n)
        if n @ (LIGHT - q[0, 0]) < 0:
            n = -n  # the side facing the light (the other side gets 0, trivially)
        P.append(q[0, 0]), N.append(n), patch.append(p)
    P, N = np.array(P), np.array(N)
    vis = shadows.point_light_visible(cs, P, N, LIGHT, np.array(patch, np.int32))
    blocked, unsure = brute(P, tris)
    # grazing light: the tessellation's chord error next to P decides, not compared
    cos = np.einsum("ij,ij->i", N, LIGHT - P) / np.linalg.norm(LIGHT - P, axis=1)
    ok = ~unsure & (cos > 0.05)
    assert blocked[ok].sum() > 20 and (~blocked[ok]).sum() > 20, "self-shadow in the sample"
    assert np.array_equal(vis[ok] == 0.0, blocked[ok])


def test_light_behind_the_tangent_plane_gives_zero(teapot):
    _, cs, _ = teapot
    P = np.array([[0.6, 0.6, 0.0]])
    vis = shadows.point_light_visible(cs, P, [[0.0, 0.0, -1.0]], LIGHT)
    assert vis[0] == 0.0


BOX = {"box": {"min": [-0.2, -0.2, 0.0], "max": [0.2, 0.2, 0.3]}, "material": "m"}
FLOOR = {"quad": [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], "material": "m"}
GRID = {"name": "floor", "origin": [-1.0, -1.0, 0.0], "u": [2.0, 0, 0], "v": [0, 2.0, 0],
        "nu": 20, "nv": 20, "normal": [0, 0, 1]}


@pytest.mark.parametrize("shadows_on", [True, False])
def test_grid_under_a_point_light_is_dark_in_the_box_shadow(shadows_on):
    d = scene_dict([], [FLOOR, BOX], render={"shadows": shadows_on})
    d["point_lights"] = [{"position": [0.0, 0.0, 1.5], "intensity": 300.0}]
    d["grids"] = [GRID]
    lux = np.array(grid_illuminance(make_scene(d))["grids"][0]["lux"])
    i = (np.arange(20) + 0.5) / 20 * 2.0 - 1.0
    X, Y = np.meshgrid(i, i)
    r2 = X ** 2 + Y ** 2 + 1.5 ** 2
    free = 300.0 * 1.5 / r2 ** 1.5
    # the box's shadow from a light above its centre: the floor under the box, and beyond its
    # top edges out to 0.2 * 1.5 / 1.2 = 0.25 from the centre
    under = (np.abs(X) < 0.25) & (np.abs(Y) < 0.25)
    edge = (np.abs(np.abs(X) - 0.25) < 0.06) | (np.abs(np.abs(Y) - 0.25) < 0.06)
    if shadows_on:
        assert np.all(lux[under & ~edge] == 0.0)
        assert np.allclose(lux[~under & ~edge], free[~under & ~edge], rtol=1e-12)
    else:
        assert np.allclose(lux, free, rtol=1e-12)


def test_bad_input_is_refused_with_a_message(teapot):
    _, cs, _ = teapot
    P, N = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(_clib.CLibError, match="point light"):
        shadows.point_light_visible(cs, P, N, [np.nan, 0.0, 1.0])
    with pytest.raises(_clib.CLibError, match="unit vector"):
        shadows.point_light_visible(cs, P, [[0.0, 0.0, 2.0]], LIGHT)
    with pytest.raises(_clib.CLibError, match="patch"):
        shadows.point_light_visible(cs, P, N, LIGHT, np.array([10 ** 6], np.int32))
