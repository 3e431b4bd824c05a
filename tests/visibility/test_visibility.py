"""Exact hidden-surface removal (cl_visibility): the teapot against an independent ray-cast
reference, and one test per known failure case of Bezier clipping, each with a closed form."""
import math
import os
import threading

import numpy as np
import pytest

from cylinderlight import _clib, camera, visibility
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet

import _visibility_util as ref
from _paths import DATA

TEAPOT = os.path.join(DATA, "teaset", "teapot_freeglut.bpt")


def scene_of(patches):
    return CScene(PatchSet.from_patches(patches))


def ortho(eye, forward, up, half_height, width, height):
    return camera.camera_from_view(eye, forward, up, ortho_height=2.0 * half_height, width=width,
                                   height=height)


def size_of(patches):
    pts = np.concatenate([(p[..., :3] / p[..., 3:]).reshape(-1, 3) for p in patches])
    return float(np.linalg.norm(pts.max(0) - pts.min(0)))


def check_on_rays(hits, cam, aa, size):
    """Every hit lies on its sample's ray at its depth; normals are unit and face the eye."""
    O, D = ref.sample_rays(cam, aa)
    hit = hits["patch"] >= 0
    P = O[hit] + hits["depth"][hit][:, None] * D[hit]
    assert np.abs(P - hits["position"][hit]).max() <= 1e-9 * size
    N = hits["normal"][hit]
    assert np.allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-9)
    assert (np.einsum("ij,ij->i", N, D[hit]) <= 1e-12).all()
    uv = hits["uv"][hit]
    assert (uv >= 0).all() and (uv <= 1).all()
    assert np.isinf(hits["depth"][~hit]).all()


def compare_with_reference(patches, cam, aa=1, threads=2):
    size = size_of(patches)
    hits = visibility.trace(scene_of(patches), cam, aa=aa, threads=threads)
    pid, depth, uv, ok = ref.raycast(patches, cam, aa)
    inner = ref.interior(pid) & (pid >= 0)
    judged = inner & ok
    agree = hits["patch"] == pid
    assert judged.sum() > 1000
    assert agree[judged].mean() >= 0.999, agree[judged].mean()
    both = judged & agree
    assert np.abs(hits["depth"][both] - depth[both]).max() <= 1e-6 * size
    # no cracks: every sample inside a patch (all neighbours on it too) has a surface
    assert (hits["patch"][inner] >= 0).all()
    # nothing where the reference sees only background around the sample
    empty = ref.interior(np.where(pid < 0, -1, 0)) & (pid < 0)
    assert (hits["patch"][empty] < 0).all()
    check_on_rays(hits, cam, aa, size)
    # the derivatives are those of the patch at (u, v) (own Bernstein evaluation)
    k = np.nonzero(both.ravel())[0][::97]
    for i in k:
        p = hits["patch"].ravel()[i]
        u, v = hits["uv"].reshape(-1, 2)[i]
        P, Pu, Pv = ref.evaluate(patches[p], np.array([u]), np.array([v]))
        assert np.allclose(P[0], hits["position"].reshape(-1, 3)[i], atol=1e-9 * size)
        assert np.allclose(Pu[0], hits["dpdu"].reshape(-1, 3)[i], atol=1e-9 * size)
        assert np.allclose(Pv[0], hits["dpdv"].reshape(-1, 3)[i], atol=1e-9 * size)
    return hits


@pytest.fixture(scope="module")
def teapot():
    return ref.read_bpt(TEAPOT)


@pytest.mark.parametrize("eye", [(5.5, -6.7, 6.0), (-4.0, 5.0, -3.0)])
def test_teapot_matches_ray_cast_reference(teapot, eye):
    cam = camera.camera_from_scene({"eye": list(eye), "target": [0, 0, 1.2], "fov_y_deg": 35,
                                    "width": 320, "height": 240})
    compare_with_reference(teapot, cam)


@pytest.mark.parametrize("scale", [1e-3, 1e4])
def test_teapot_very_small_and_very_large(teapot, scale):
    patches = [np.concatenate([p[..., :3] * scale, p[..., 3:]], -1) for p in teapot]
    cam = camera.camera_from_scene({"eye": [5.5 * scale, -6.7 * scale, 6.0 * scale],
                                    "target": [0, 0, 1.2 * scale], "width": 160, "height": 120})
    compare_with_reference(patches, cam)


def test_antialias_samples_and_threads(teapot):
    """aa=2 samples sit at the sub-pixel positions of the reference; threads do not change it."""
    cam = camera.camera_from_scene({"eye": [5.5, -6.7, 6.0], "target": [0, 0, 1.2],
                                    "width": 80, "height": 60})
    hits = compare_with_reference(teapot, cam, aa=2, threads=1)
    again = visibility.trace(scene_of(teapot), cam, aa=2, threads=2)
    assert np.array_equal(hits["patch"], again["patch"])
    assert np.array_equal(hits["depth"], again["depth"])
    O, D = camera.pixel_rays(cam, 2)
    O2, D2 = ref.sample_rays(cam, 2)
    assert np.allclose(O, O2) and np.allclose(D, D2, atol=1e-15)


# --- robustness cases, each with its closed form ----------------------------------------------

def arc90(a, r):
    """Rational quadratic quarter circle from angle a (control points (x, y), weights)."""
    b = a + math.pi / 2
    pts = r * np.array([[math.cos(a), math.sin(a)], [math.cos(a) + math.cos(b),
                                                     math.sin(a) + math.sin(b)],
                        [math.cos(b), math.sin(b)]])
    return pts, np.array([1.0, math.sqrt(0.5), 1.0])


def cylinder_patches(r, z0, z1, weight_factor=1.0, scale=1.0):
    """The front half (y < 0) of the cylinder x^2 + y^2 = r^2, z0 <= z <= z1: two degree (2, 1)
    patches. The weights (1, w1 c, c^2) (c = weight_factor) reparametrise the same circle, and
    `scale` multiplies every homogeneous coordinate: the geometry is unchanged by both."""
    out = []
    for a in (math.pi, 1.5 * math.pi):
        pts, w = arc90(a, r)
        w = w * np.array([1.0, weight_factor, weight_factor ** 2])
        cp = np.zeros((3, 2, 4))
        for i in range(3):
            for j, z in enumerate((z0, z1)):
                cp[i, j] = np.array([pts[i, 0], pts[i, 1], z, 1.0]) * w[i] * scale
        out.append(cp)
    return out


@pytest.mark.parametrize("weight_factor,scale", [(1.0, 1.0), (1e3, 1e-3), (1e-3, 1e3)])
def test_grazing_rays_at_the_silhouette_and_far_weights(weight_factor, scale):
    """Orthographic rays x = const toward +y at a cylinder of radius 1: a hit exactly when
    |x| < 1, at depth 10 - sqrt(1 - x^2); the outermost columns x = +-1 are tangent (a double root
    at the silhouette) and hit at the tangent point; |x| > 1 misses. Weights span 1e-3..1e3."""
    patches = cylinder_patches(1.0, -1.0, 1.0, weight_factor, scale)
    if weight_factor != 1.0:
        w = np.concatenate([p[..., 3].ravel() for p in patches])
        assert w.min() <= 1e-3 * 1.0001 and w.max() >= 1e3 * 0.9999
    cam = ortho([0, -10, 0], [0, 1, 0], [0, 0, 1], 21 / 40, 41, 21)  # columns x = (sx - 20)/20
    hits = visibility.trace(scene_of(patches), cam)
    O, D = ref.sample_rays(cam)
    x = O[..., 0]
    inside = np.abs(x) < 1 - 1e-12
    assert (hits["patch"][inside] >= 0).all()
    assert (hits["patch"][np.abs(x) > 1 + 1e-12] < 0).all()
    got = hits["patch"] >= 0
    expect = 10.0 - np.sqrt(np.clip(1.0 - x ** 2, 0.0, None))
    assert np.abs(hits["depth"][inside] - expect[inside]).max() <= 1e-6
    tangent = np.abs(np.abs(x) - 1.0) < 1e-9
    assert tangent.sum() == 42 and got[tangent].all()
    assert np.abs(hits["depth"][tangent] - expect[tangent]).max() <= TANGENT_TOL
    n = hits["normal"][got]
    radial = np.stack([hits["position"][got][:, 0], hits["position"][got][:, 1]], -1)
    assert np.allclose(n[:, :2], radial, atol=1e-6) and np.allclose(n[:, 2], 0, atol=1e-9)


# A tangent ray's intersection is ill-conditioned: moving the ray by d moves it by sqrt(2 R d)
# (R the radius of curvature); the library accepts points within 1e-12 of the scene size of the
# ray (its band), so for R ~ 1 and sizes ~ 3 the tangent point is found to about 3e-6.
TANGENT_TOL = 1e-5


def bezier_from_samples(f, lo, hi, degree):
    """Bernstein coefficients of the polynomial f (degree <= degree) on [lo, hi]."""
    t = np.linspace(0, 1, degree + 1)
    B = np.array([[math.comb(degree, i) * s ** i * (1 - s) ** (degree - i)
                   for i in range(degree + 1)] for s in t])
    return np.linalg.solve(B, f(lo + (hi - lo) * t))


def graph_patch(f, degree, a=1.5):
    """The surface z = f(x), -a <= x <= a, -1 <= y <= 1 (x and y linear in u and v)."""
    zc = bezier_from_samples(f, -a, a, degree)
    cp = np.zeros((degree + 1, 2, 4))
    for i in range(degree + 1):
        for j, y in enumerate((-1.0, 1.0)):
            cp[i, j] = [-a + 2 * a * i / degree, y, zc[i], 1.0]
    return cp


def rays_along_x(height):
    """Orthographic rays toward +x from x = -5, rows at z = (H/2 - sy - 0.5)/100 (the middle row
    exactly z = 0)."""
    return ortho([-5, 0, 0], [1, 0, 0], [0, 0, 1], height / 200.0, 5, height)


def test_double_root_tangent_ray():
    """z = x^2: rays at height c > 0 meet it twice (nearest at x = -sqrt c), the ray c = 0
    touches it at x = 0 (a double root: a hit at depth 5, to TANGENT_TOL), rays below miss."""
    cam = rays_along_x(41)
    hits = visibility.trace(scene_of([graph_patch(lambda x: x * x, 2)]), cam)
    O, _ = ref.sample_rays(cam)
    c = O[..., 2]
    above, at = c > 1e-12, np.abs(c) <= 1e-12
    assert (hits["patch"][above | at] == 0).all()
    assert (hits["patch"][c < -1e-12] < 0).all()
    expect = 5.0 - np.sqrt(np.clip(c, 0, None))
    assert np.abs(hits["depth"][above] - expect[above]).max() <= 1e-6
    assert np.abs(hits["depth"][at] - 5.0).max() <= TANGENT_TOL


def test_several_roots_nearest_wins():
    """z = x^3 - x crosses rays near z = 0 three times; the nearest root is found."""
    cam = rays_along_x(41)
    hits = visibility.trace(scene_of([graph_patch(lambda x: x ** 3 - x, 3)]), cam)
    O, _ = ref.sample_rays(cam)
    for c, d, p in zip(O[:, 2, 2], hits["depth"][:, 2], hits["patch"][:, 2]):
        roots = np.roots([1.0, 0.0, -1.0, -c])
        real = np.sort(roots[np.abs(roots.imag) < 1e-9].real)
        real = real[(real >= -1.5) & (real <= 1.5)]
        assert p == 0 and len(real) >= 1
        assert abs(d - (real[0] + 5.0)) <= 1e-6, (c, d, real)


def split_patch(cp, t, along):
    """De Casteljau split of a homogeneous patch (own code): the two halves."""
    a = np.moveaxis(cp, along, 0).copy()
    n = a.shape[0] - 1
    left, right = [a[0].copy()], [a[n].copy()]
    for r in range(1, n + 1):
        a = (1 - t) * a[:-1] + t * a[1:]
        left.append(a[0].copy())
        right.append(a[-1].copy())
    return (np.moveaxis(np.array(left), 0, along), np.moveaxis(np.array(right[::-1]), 0, along))


def test_shared_borders_have_no_cracks():
    """A paraboloid z = 1 - x^2 - y^2 over [-1, 1]^2 cut into four patches at x = 0 and y = 0;
    the middle row and column of rays run exactly along the seams. Every ray over the square hits
    (no crack) at the analytic height."""
    cp = np.zeros((3, 3, 4))
    for i, x in enumerate((-1, 0, 1)):
        for j, y in enumerate((-1, 0, 1)):
            cp[i, j] = [x, y, 0.0, 1.0]
    # z = 1 - x^2 - y^2 in Bernstein form: each square term has coefficients (1, -1, 1)
    sq = np.array([1.0, -1.0, 1.0])
    cp[..., 2] = 1.0 - sq[:, None] - sq[None, :]
    left, right = split_patch(cp, 0.5, 0)
    quarters = [h for q in (left, right) for h in split_patch(q, 0.5, 1)]
    cam = ortho([0, 0, 5], [0, 0, -1], [0, 1, 0], 1.25, 51, 51)
    hits = visibility.trace(scene_of(quarters), cam)
    O, _ = ref.sample_rays(cam)
    x, y = O[..., 0], O[..., 1]
    over = (np.abs(x) < 1 - 1e-9) & (np.abs(y) < 1 - 1e-9)
    assert (hits["patch"][over] >= 0).all()
    seam = over & ((np.abs(x) < 1e-12) | (np.abs(y) < 1e-12))
    assert seam.sum() >= 4 * 19
    assert np.abs(hits["depth"][over] - (4.0 + x[over] ** 2 + y[over] ** 2)).max() <= 1e-6
    assert (hits["patch"][(np.abs(x) > 1 + 1e-9) | (np.abs(y) > 1 + 1e-9)] < 0).all()


def sphere_octants(r):
    """The sphere of radius r as eight rational biquadratic patches (surfaces of revolution of a
    quarter meridian); each has a collapsed edge at a pole, and they share their borders."""
    out = []
    m, mw = arc90(0.0, r)               # meridian (rho, z) from the equator to the pole
    c, cw = arc90(0.0, 1.0)             # unit quarter circle in (x, y)
    for sx in (1, -1):
        for sy in (1, -1):
            for sz in (1, -1):
                cp = np.zeros((3, 3, 4))
                for i in range(3):
                    for j in range(3):
                        w = mw[i] * cw[j]
                        p = [sx * m[i, 0] * c[j, 0], sy * m[i, 0] * c[j, 1], sz * m[i, 1]]
                        cp[i, j] = [p[0] * w, p[1] * w, p[2] * w, w]
                out.append(cp)
    return out


def test_collapsed_edges_at_the_poles():
    """Looking down at the pole of a sphere made of eight patches with collapsed edges there: the
    centre ray hits the pole (normal +z), every ray inside the disc hits at the analytic depth
    with the radial normal, even along the seams through the pole."""
    patches = sphere_octants(1.0)
    cam = ortho([0, 0, 5], [0, 0, -1], [0, 1, 0], 1.1, 45, 45)
    hits = visibility.trace(scene_of(patches), cam)
    O, _ = ref.sample_rays(cam)
    rho2 = O[..., 0] ** 2 + O[..., 1] ** 2
    inside = rho2 < 1 - 1e-9
    assert (hits["patch"][inside] >= 0).all()
    assert (hits["patch"][rho2 > 1 + 1e-9] < 0).all()
    expect = 5.0 - np.sqrt(np.clip(1 - rho2, 0, None))
    assert np.abs(hits["depth"][inside] - expect[inside]).max() <= 1e-6
    P = hits["position"][inside]
    assert np.allclose(hits["normal"][inside], P / np.linalg.norm(P, axis=1)[:, None], atol=1e-5)
    assert np.allclose(hits["normal"][22, 22], [0, 0, 1], atol=1e-5)
    assert abs(hits["depth"][22, 22] - 4.0) <= 1e-8


def test_hits_are_the_exact_roots_on_a_rational_sphere():
    """Seen in perspective from an oblique eye, the sphere of eight rational patches (poles,
    shared seams) is hit where the ray meets the sphere in closed form. Away from the silhouette
    and the poles, where the intersection is well conditioned, the hit is the root itself (far
    below the library's clipping tolerance of 1e-9 of the size); everywhere in the disc within
    that tolerance; the position lies on the ray."""
    r = 1.0
    patches = sphere_octants(r)
    eye = np.array([2.3, -3.1, 1.7])
    cam = camera.camera_from_view(eye, -eye, [0, 0, 1], fov_y_deg=32, width=96, height=72)
    hits = visibility.trace(scene_of(patches), cam, aa=2)
    O, D = ref.sample_rays(cam, 2)
    b = np.einsum("...i,...i->...", O, D)
    disc = b * b - (np.einsum("...i,...i->...", O, O) - r * r)
    meets = disc > 0.0
    t = -b - np.sqrt(np.where(meets, disc, 0.0))
    size = size_of(patches)
    # impact parameter below 0.95 r: away from the silhouette (tangent rays)
    judged = meets & (disc > (1 - 0.95 ** 2) * r * r)
    assert judged.sum() > 2000
    assert (hits["patch"][judged] >= 0).all()
    assert (hits["patch"][disc < -1e-9] < 0).all()
    err = np.abs(hits["depth"] - t)
    assert err[judged].max() <= 1e-9 * size
    hit_z = (O + t[..., None] * D)[..., 2]
    well = judged & (np.abs(hit_z) < 0.9 * r)  # away from the collapsed edges at the poles
    assert well.sum() > 1000
    assert err[well].max() <= 1e-11 * size, err[well].max()
    check_on_rays(hits, cam, 2, size)


def quad(c):
    cp = np.ones((2, 2, 4))
    cp[0, 0, :3], cp[1, 0, :3], cp[1, 1, :3], cp[0, 1, :3] = c
    return cp


def test_rays_parallel_to_a_patch():
    """The eye in the plane of a quad (x in [1, 3], |y| <= 1, z = 0): the middle row of rays
    lies in that plane and meets the quad along a segment, the nearest point being on its near
    edge x = 1 (depth sqrt(1 + dy^2)); other rays are parallel to it or meet its plane only at
    the eye, and miss."""
    cam = camera.camera_from_view([0, 0, 0], [1, 0, 0], [0, 0, 1], fov_y_deg=60, width=33,
                                  height=21)
    hits = visibility.trace(scene_of([quad([[1, -1, 0], [3, -1, 0], [3, 1, 0], [1, 1, 0]])]), cam)
    _, D = ref.sample_rays(cam)
    mid = 10
    assert (hits["patch"][np.arange(21) != mid] < 0).all()
    slope = D[mid, :, 1] / D[mid, :, 0]
    meets = np.abs(slope) < 1 - 1e-9
    assert (hits["patch"][mid][meets] == 0).all()
    assert np.abs(hits["depth"][mid][meets] - np.sqrt(1 + slope[meets] ** 2)).max() <= 1e-6


def test_patches_behind_the_eye_and_crossing_its_plane():
    """A floor z = 0 under the eye (0, 0, 1) extending far behind it, and a wall wholly behind:
    the rays going down hit the floor at depth 1/|D_z|, the rays going up miss; the wall behind
    is never seen."""
    floor = quad([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]])
    wall = quad([[-5, -5, -1], [-5, 5, -1], [-5, 5, 3], [-5, -5, 3]])
    cam = camera.camera_from_view([0, 0, 1], [1, 0, 0], [0, 0, 1], fov_y_deg=90, width=40,
                                  height=30)
    hits = visibility.trace(scene_of([floor, wall]), cam)
    _, D = ref.sample_rays(cam)
    down = D[..., 2] < 0
    reach = down & (np.abs(1.0 / D[..., 2] * D[..., 0]) < 50) & (np.abs(D[..., 1] / D[..., 2]) < 50)
    assert (hits["patch"][reach] == 0).all()
    assert (hits["patch"][~down] < 0).all()
    assert np.abs(hits["depth"][reach] - 1.0 / -D[..., 2][reach]).max() <= 1e-9 * 150


def test_trims_cut_holes():
    """A square with a circular hole (even-odd loops) in front of a backdrop: rays through the
    hole (by a margin) reach the backdrop, the others stop on the square. The square is cut into
    pieces of at most 16 samples, so the pieces wholly in the hole are left out and the hits are
    tested against the few edges of the circle near them (cl_visibility_stats)."""
    sq = quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    back = quad([[-2, -2, -1], [2, -2, -1], [2, 2, -1], [-2, 2, -1]])
    ang = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    circle = np.stack([0.5 + 0.25 * np.cos(ang), 0.5 + 0.25 * np.sin(ang)], -1)
    outer = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    base = PatchSet.from_patches([sq, back])
    ps = PatchSet(base.degree, base.cp_offset, base.cp, face=[0, -1], face_loop_offset=[0, 2],
                  loop_vertex_offset=[0, 4, 204], loop_uv=np.concatenate([outer, circle]))
    cam = ortho([0, 0, 5], [0, 0, -1], [0, 1, 0], 1.5, 240, 240)
    stats = {}
    hits = visibility.trace(CScene(ps), cam, stats=stats)
    O, _ = ref.sample_rays(cam)
    r = np.hypot(O[..., 0], O[..., 1])  # the hole has radius 0.5 in x, y
    on_square = (np.abs(O[..., 0]) < 1) & (np.abs(O[..., 1]) < 1)
    assert (hits["patch"][r < 0.495] == 1).all()
    assert (hits["patch"][on_square & (r > 0.505)] == 0).all()
    assert np.allclose(hits["depth"][r < 0.495], 6.0)
    assert stats["samples"] == 240 * 240 and stats["pieces_off_face"] > 0, stats
    # every hit on the square near the circle is tested, against a few of its 200 edges
    assert stats["trim_tests"] >= (on_square & (np.abs(r - 0.5) < 0.02)).sum()
    assert 0 < stats["trim_edges"] < 20 * stats["trim_tests"], stats


def test_trim_edges_through_the_pieces_centres():
    """A square trimmed to the rectangle u >= 3/8, v <= 5/8 (CAD trims run along iso-lines at
    round parameters) seen so that it is cut into 4 x 4 pieces: the trim edges pass through the
    centres of pieces, where a piece's trim test could start on an edge. The square is seen
    exactly over its trimmed region (by a margin of half a sample), the backdrop elsewhere."""
    sq = quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    back = quad([[-2, -2, -1], [2, -2, -1], [2, 2, -1], [-2, 2, -1]])
    loop = np.array([[0.375, 0.0], [1.0, 0.0], [1.0, 0.625], [0.375, 0.625]])
    base = PatchSet.from_patches([sq, back])
    ps = PatchSet(base.degree, base.cp_offset, base.cp, face=[0, -1], face_loop_offset=[0, 1],
                  loop_vertex_offset=[0, 4], loop_uv=loop)
    cam = ortho([0, 0, 5], [0, 0, -1], [0, 1, 0], 1.0, 64, 64)
    stats = {}
    hits = visibility.trace(CScene(ps), cam, stats=stats)
    assert stats["pieces_on_trim"] > 0 and stats["pieces_off_face"] > 0, stats
    O, _ = ref.sample_rays(cam)
    u, v = (O[..., 0] + 1) / 2, (O[..., 1] + 1) / 2  # the square's parameters under each ray
    half = 0.5 / 64
    assert (hits["patch"][(u > 0.375 + half) & (v < 0.625 - half)] == 0).all()
    assert (hits["patch"][(u < 0.375 - half) | (v > 0.625 + half)] == 1).all()


# --- arguments, progress, cancel ---------------------------------------------------------------

def raw_call(scene, cam, aa=1, threads=0, eps=0.0, hits_ok=True):
    n = cam.width * aa * cam.height * aa if cam is not None else 1
    n = max(1, min(n, 1 << 16))
    bufs = [np.zeros(n, np.int32), np.zeros(2 * n), np.zeros(n)]
    hits = _clib.Hits(patch=_clib.ptr(bufs[0], _clib._I32) if hits_ok else None,
                      uv=_clib.ptr(bufs[1]), depth=_clib.ptr(bufs[2]))
    st = _clib.VisibilitySettings(aa=aa, threads=threads, eps_param=eps)
    return _clib.status("cl_visibility", scene, _clib.ref(cam), _clib.ref(st), _clib.ref(hits),
                        None)


def test_bad_arguments_return_errors():
    sc = scene_of([quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])])
    good = camera.camera_from_view([0, 0, 5], [0, 0, -1], [0, 1, 0], fov_y_deg=40, width=8,
                                   height=6)
    assert raw_call(sc.handle, good)[0] == _clib.CL_OK
    assert raw_call(None, good)[0] == _clib.CL_ERR_ARG
    assert raw_call(sc.handle, None)[0] == _clib.CL_ERR_ARG
    assert raw_call(sc.handle, good, hits_ok=False)[0] == _clib.CL_ERR_ARG
    assert raw_call(sc.handle, good, aa=0)[0] == _clib.CL_ERR_ARG
    assert raw_call(sc.handle, good, aa=20000)[0] == _clib.CL_ERR_LIMIT
    assert raw_call(sc.handle, good, threads=-1)[0] == _clib.CL_ERR_ARG
    for eps in (-1.0, float("nan"), 0.5):
        assert raw_call(sc.handle, good, eps=eps)[0] == _clib.CL_ERR_ARG

    def broken(**kw):
        cam = camera.camera_from_view([0, 0, 5], [0, 0, -1], [0, 1, 0], fov_y_deg=40, width=8,
                                      height=6)
        for k, v in kw.items():
            if isinstance(v, tuple):
                getattr(cam, k)[:] = v
            else:
                setattr(cam, k, v)
        return raw_call(sc.handle, cam)

    for kw in ({"eye": (float("nan"), 0, 0)}, {"forward": (0, 0, 0)}, {"up": (0, 0, 2)},
               {"right": (0, 0, -1)}, {"tan_half_fov_y": 0.0}, {"tan_half_fov_y": float("inf")},
               {"width": 0}, {"height": -3}, {"ortho": 1, "ortho_half_height": -1.0}):
        rc, msg = broken(**kw)
        assert rc == _clib.CL_ERR_ARG and msg, kw
    rc, msg = broken(width=70000)
    assert rc == _clib.CL_ERR_LIMIT and "65536" in msg


@pytest.mark.parametrize("cam,words", [
    ({"eye": [0, 0, 1], "target": [0, 0, 0]}, "camera.up is zero or parallel"),
    ({"eye": [0, 0, 1], "target": [0, 0, 1]}, "camera.target equals camera.eye"),
    ({"target": [0, 0, 0]}, "camera.eye is missing"),
    ({"eye": [1, 2], "target": [0, 0, 0]}, "camera.eye"),
    ({"eye": [1, 2, 3], "target": [0, 0, 0], "fov_y_deg": 180}, "camera.fov_y_deg"),
    ({"eye": [1, 2, 3], "target": [0, 0, 0], "width": 0}, "camera.width"),
    ({"eye": [1, 2, 3], "target": [0, 0, 0], "zoom": 2}, "camera: unknown key 'zoom'"),
    ({"eye": [1, 2, 3], "target": [0, 0, 0], "ortho_height": -1}, "camera.ortho_height"),
])
def test_camera_errors_name_the_key(cam, words):
    with pytest.raises(ValueError, match=words.replace(".", r"\.")):
        camera.camera_from_scene(cam)


def test_camera_from_view_frame():
    cam = camera.camera_from_view([1, 2, 3], [0, 2, 0], [0, 0, 5], fov_y_deg=90, width=4,
                                  height=2)
    assert np.allclose(cam.forward[:], [0, 1, 0]) and np.allclose(cam.right[:], [1, 0, 0])
    assert np.allclose(cam.up[:], [0, 0, 1]) and math.isclose(cam.tan_half_fov_y, 1.0)
    o = camera.camera_from_view([0, 0, 0], [0, 0, -1], [0, 1, 0], ortho_height=3, width=4,
                                height=2)
    assert o.ortho == 1 and o.ortho_half_height == 1.5
    with pytest.raises(ValueError, match="exactly one"):
        camera.camera_from_view([0, 0, 0], [0, 0, -1], [0, 1, 0], width=4, height=2)


def test_progress_and_cancel(teapot):
    sc = scene_of(teapot)
    cam = camera.camera_from_scene({"eye": [5.5, -6.7, 6.0], "target": [0, 0, 1.2],
                                    "width": 64, "height": 48})
    seen = []
    visibility.trace(sc, cam, aa=2, on_progress=lambda d, t: seen.append((d, t)))
    big = camera.camera_from_scene({"eye": [5.5, -6.7, 6.0], "target": [0, 0, 1.2],
                                    "width": 2000, "height": 1500})
    ev = threading.Event()
    ev.set()
    with pytest.raises(_clib.Cancelled):
        visibility.trace(sc, big, aa=1, cancel_event=ev)
    assert all(t == 96 and 0 <= d <= t for d, t in seen)


def test_empty_scene_and_scene_out_of_view():
    cam = camera.camera_from_view([0, 0, 5], [0, 0, -1], [0, 1, 0], fov_y_deg=40, width=16,
                                  height=12)
    hits = visibility.trace(scene_of([]), cam)
    assert (hits["patch"] == -1).all() and np.isinf(hits["depth"]).all()
    aside = quad([[10, 10, 0], [12, 10, 0], [12, 12, 0], [10, 12, 0]])
    behind = quad([[-1, -1, 6], [1, -1, 6], [1, 1, 6], [-1, 1, 6]])
    hits = visibility.trace(scene_of([aside, behind]), cam, aa=3)
    assert hits["patch"].shape == (36, 48) and (hits["patch"] == -1).all()
