"""Lamp placement (paper sec. 6.1), the parts that need no visibility pass: mirror rays, the
reference plane, counting, components, fitting, the tube test, pictures and scene files, each
against an independent reference (closed forms, brute-force loops, flood fill, exact
ray-cylinder intersection)."""
import json
import math
import os
from collections import deque

import numpy as np
import pytest

from cylinderlight import imageio, pictures, placement
from cylinderlight.placement import PlacementError, ReferencePlane
from _paths import SHARED

SCENES = os.path.join(SHARED, "scenes")
TEMPLATE = {"row_pitch": 0.15, "diameter": 0.026, "luminance": 1e4, "tube_length": None,
            "tube_gap": 0.0, "axis": None}


def unit_rows(a):
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def test_mirror_rays_reflect_about_the_normal():
    rng = np.random.default_rng(1)
    N = unit_rows(rng.normal(size=(500, 3)))
    V = unit_rows(rng.normal(size=(500, 3)))
    V *= np.sign(np.einsum("ij,ij->i", N, V))[:, None]
    R = placement.mirror_rays(N, V)
    assert np.allclose(np.linalg.norm(R, axis=1), 1.0)
    assert np.allclose(np.einsum("ij,ij->i", R, N), np.einsum("ij,ij->i", V, N))
    assert np.allclose(np.cross(R + V, N), 0.0, atol=1e-12)  # R + V along N: same plane, angle
    z = np.tile([0.0, 0.0, 1.0], (len(V), 1))
    Rz = placement.mirror_rays(z, V * np.sign(V[:, 2:3]))
    assert np.allclose(Rz, V * np.sign(V[:, 2:3]) * [-1, -1, 1])


@pytest.mark.parametrize("plane", [ReferencePlane.ceiling(2.0),
                                   ReferencePlane([0, 3, 1], [0, -1, 0]),
                                   ReferencePlane.sloped([0.5, 0, 2], 30.0, 200.0),
                                   ReferencePlane([1, 2, 3], [0.3, -0.4, -0.2])])
def test_reference_plane_frame_and_intersection(plane):
    F = np.array([plane.e1, plane.e2, plane.n])
    assert np.allclose(F @ F.T, np.eye(3))
    assert np.allclose(np.cross(plane.e1, plane.e2), plane.n)
    rng = np.random.default_rng(2)
    P = plane.point + 1.5 * plane.n + rng.normal(scale=0.5, size=(300, 3))
    R = unit_rows(rng.normal(size=(300, 3)))
    uv, ok = plane.intersect(P, R)
    h = (P - plane.point) @ plane.n
    t = -h / (R @ plane.n)  # closed form of (P + t R - point) . n = 0
    assert np.array_equal(ok, (t > 0) & (h > 0))
    X = P + t[:, None] * R
    assert np.allclose(plane.world(uv)[ok], X[ok], atol=1e-9)
    assert np.allclose(plane.coords(X[ok]), uv[ok], atol=1e-9)


def test_default_frames_look_from_the_surfaces():
    c = ReferencePlane.ceiling(1.0)
    assert np.allclose([c.e1, c.e2, c.n], [[1, 0, 0], [0, -1, 0], [0, 0, -1]])
    w = ReferencePlane([0, 5, 0], [0, -1, 0])
    assert np.allclose([w.e1, w.e2], [[1, 0, 0], [0, 0, 1]])
    s = ReferencePlane.sloped([0, 0, 0], 90.0, -90.0)  # a wall facing -y
    assert np.allclose(s.n, [0, -1, 0])
    assert np.allclose(c.facing([0, 0, 3]).n, [0, 0, 1])
    with pytest.raises(PlacementError):
        ReferencePlane([0, 0, 0], [0, 0, 0])


def test_count_hits_matches_a_brute_force_count():
    rng = np.random.default_rng(3)
    P = rng.normal(scale=0.2, size=(4000, 3))
    R = unit_rows(rng.normal(size=(4000, 3)) + [0.2, 0.0, 1.0])
    plane, cell = ReferencePlane.ceiling(2.0), 0.1
    window = (-1.5, -1.0, 2.0, 1.2)
    hm, uv, ok = placement.count_hits(plane, P, R, cell, window)
    ref = {}
    for p, r in zip(P, R):
        if r[2] <= 0:
            continue
        t = (2.0 - p[2]) / r[2]
        x, y = p[0] + t * r[0], -(p[1] + t * r[1])  # e1 = x, e2 = -y on a ceiling
        if -1.5 <= x < 2.0 and -1.0 <= y < 1.2:
            key = (math.floor(x / cell + 1e-9), math.floor(y / cell + 1e-9))
            ref[key] = ref.get(key, 0) + 1
    got = {}
    i0, j0 = round(hm.u0 / hm.cell), round(hm.v0 / hm.cell)
    for (j, i), c in np.ndenumerate(hm.counts):
        if c:
            got[(i + i0, j + j0)] = int(c)
    assert sum(ref.values()) == hm.ngrid == sum(got.values())
    differ = {k for k in set(ref) | set(got) if ref.get(k) != got.get(k)}
    assert len(differ) <= 2  # at most a ray on a cell border rounded the other way
    assert hm.nrays == len(P) and hm.nplane == int((R[:, 2] > 0).sum())


def flood_fill_partition(mask):
    seen = np.full(mask.shape, -1)
    k = 0
    for start in zip(*np.nonzero(mask)):
        if seen[start] >= 0:
            continue
        seen[start] = k
        q = deque([start])
        while q:
            j, i = q.popleft()
            for dj in (-1, 0, 1):
                for di in (-1, 0, 1):
                    a, b = j + dj, i + di
                    if (0 <= a < mask.shape[0] and 0 <= b < mask.shape[1] and mask[a, b]
                            and seen[a, b] < 0):
                        seen[a, b] = k
                        q.append((a, b))
        k += 1
    return seen


@pytest.mark.parametrize("density", [0.3, 0.5, 0.7])
def test_connected_components_match_a_flood_fill(density):
    mask = np.random.default_rng(4).random((37, 51)) < density
    got, ref = placement.label_components(mask), flood_fill_partition(mask)
    assert np.array_equal(got < 0, ~mask)
    pairs = set(zip(got[mask].tolist(), ref[mask].tolist()))
    assert len(pairs) == len(set(got[mask].tolist())) == len(set(ref[mask].tolist()))


def test_threshold_is_the_least_density_holding_the_coverage():
    rng = np.random.default_rng(5)
    counts = rng.poisson(np.outer(np.hanning(30), np.hanning(40)) * 6)
    hm = placement.HitMap(ReferencePlane.ceiling(1), counts, 0, 0, 0.1, counts.sum(), counts.sum())
    dens = np.zeros_like(counts)
    for j in range(30):
        for i in range(40):
            dens[j, i] = counts[max(j - 1, 0):j + 2, max(i - 1, 0):i + 2].sum()
    assert np.array_equal(hm.density(), dens)
    for cov in (0.5, 0.8, 0.95):
        d = hm.threshold_for(cov)
        assert counts[dens >= d].sum() >= cov * counts.sum() - 0.5
        assert counts[dens >= d + 1].sum() < cov * counts.sum() - 0.5


def rays_to_rectangle(centre, length, width, angle_deg, height=2.0, n=6000, seed=6):
    """Rays from points near the origin aimed at uniform points of a rotated rectangle on the
    ceiling z = height; returns P, R and the in-plane unit direction of the long side (world)."""
    rng = np.random.default_rng(seed)
    a = math.radians(angle_deg)
    d, e = np.array([math.cos(a), math.sin(a), 0]), np.array([-math.sin(a), math.cos(a), 0])
    s, t = rng.uniform(-0.5, 0.5, (2, n))
    target = np.array([centre[0], centre[1], height]) + (length * s)[:, None] * d + \
        (width * t)[:, None] * e
    P = rng.normal(scale=0.05, size=(n, 3))
    return P, unit_rows(target - P), d


def test_fitted_rig_follows_the_region_and_lights_toward_it():
    P, R, long_dir = rays_to_rectangle((0.3, -0.2), 1.2, 0.45, 30.0)
    plane = ReferencePlane.ceiling(2.0)
    hm, _, _ = placement.count_hits(plane, P, R, 0.05)
    rigs, cells = placement.propose(hm, TEMPLATE, 1, min_share=0.05)
    assert len(rigs) == 1
    r = rigs[0]
    axis, across = np.array(r["frame"]["axis"]), np.array(r["frame"]["across"])
    assert abs(abs(axis @ long_dir) - 1) < 1 - math.cos(math.radians(3))
    assert np.allclose(np.cross(axis, across), [0, 0, -1])  # lit side down, toward the rays
    assert abs(r["frame"]["origin"][2] - 2.0) < 1e-12
    _, foot = placement.predict(rigs, P, R)
    assert foot.all()
    # rows: the rectangle's width at the pitch, the tube its length, each up to two cells' slack
    assert 0.45 <= (r["rows"] - 1) * r["row_pitch"] <= 0.45 + 0.15 + 2 * 0.05
    assert 1.2 <= r["tube_length"] <= 1.2 + 2 * 0.05 * 1.5
    rigs, _ = placement.propose(hm, TEMPLATE, 1, orientation="minor")
    assert abs(np.array(rigs[0]["frame"]["axis"]) @ long_dir) < math.sin(math.radians(3))
    rigs, _ = placement.propose(hm, TEMPLATE, 1, orientation=[0, 1, 0])
    assert np.allclose(np.abs(rigs[0]["frame"]["axis"]), [0, 1, 0])
    assert placement.predict(rigs, P, R)[1].all()


def test_narrow_region_gets_min_rows_and_tube_modules():
    P, R, _ = rays_to_rectangle((0, 0), 2.0, 0.1, 0.0)
    hm, _, _ = placement.count_hits(ReferencePlane.ceiling(2.0), P, R, 0.05)
    tpl = dict(TEMPLATE, tube_length=0.6, tube_gap=0.05)
    r = placement.propose(hm, tpl, 1, min_rows=3)[0][0]
    assert r["rows"] >= 3 and r["row_pitch"] >= 3 * tpl["diameter"]
    assert r["tube_length"] == 0.6 and r["tubes_per_row"] * 0.65 - 0.05 >= 2.0


def test_two_separate_regions_get_two_rigs():
    P1, R1, _ = rays_to_rectangle((-1.0, 0.0), 0.6, 0.3, 0.0, seed=7)
    P2, R2, _ = rays_to_rectangle((1.2, 0.5), 0.5, 0.4, 60.0, seed=8)
    P, R = np.concatenate([P1, P2]), np.concatenate([R1, R2])
    hm, _, _ = placement.count_hits(ReferencePlane.ceiling(2.0), P, R, 0.05)
    rigs, _ = placement.propose(hm, TEMPLATE, 1)
    assert len(rigs) == 2
    for Pk, Rk in ((P1, R1), (P2, R2)):
        hits = [placement.rays_in_footprint(r, Pk, Rk).mean() for r in rigs]
        assert max(hits) == 1.0 and min(hits) < 0.05


def exact_tube_hits(rig, P, R):
    """Exact: the ray meets the lateral surface of a finite tube (quadratic in t), t > 0."""
    o, axis, across, x0, x1 = placement._rig_arrays(rig)
    r = 0.5 * rig["diameter"]
    hit = np.zeros(len(P), bool)
    for k in range(rig["rows"]):
        c = o + k * rig["row_pitch"] * across
        D = P - c
        dp = D - (D @ axis)[:, None] * axis
        rp = R - (R @ axis)[:, None] * axis
        a, b, cc = (rp * rp).sum(1), 2 * (dp * rp).sum(1), (dp * dp).sum(1) - r * r
        disc = b * b - 4 * a * cc
        t = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
        x = ((P + t[:, None] * R) - o) @ axis
        on = np.zeros(len(P), bool)
        for lo, hi in zip(x0, x1):
            on |= (x >= lo) & (x <= hi)
        hit |= (disc >= 0) & (t > 0) & on
    return hit


def test_tube_test_agrees_with_exact_ray_cylinder_intersection():
    rig = {"frame": {"origin": [-0.6, 0.3, 1.5], "axis": [1, 0, 0], "across": [0, -1, 0]},
           "rows": 4, "row_pitch": 0.2, "tubes_per_row": 2, "tube_length": 0.55,
           "tube_gap": 0.1, "diameter": 0.06, "luminance": 1e4}
    rng = np.random.default_rng(9)
    n = 20000
    P = rng.normal(scale=0.3, size=(n, 3)) * [1, 1, 0.2]
    target = np.stack([rng.uniform(-0.8, 0.8, n), rng.uniform(-0.4, 0.4, n), np.full(n, 1.5)], 1)
    R = unit_rows(target - P)
    got = placement.rays_on_rig(rig, P, R)
    ref = exact_tube_hits(rig, P, R)
    assert 0.05 * n < ref.sum() < 0.5 * n
    # they may differ only where the ray crosses the C-plane within the end-cap lean of a tube end
    o, axis, across, x0, x1 = placement._rig_arrays(rig)
    t = (1.5 - P[:, 2]) / R[:, 2]
    x = (P + t[:, None] * R - o) @ axis
    lean = 0.5 * rig["diameter"] * np.abs(R @ axis) / np.abs(R[:, 2]) + 1e-9
    near_end = np.min(np.abs(x[:, None] - np.concatenate([x0, x1])[None, :]), axis=1) <= lean
    assert not np.any((got != ref) & ~near_end)
    assert np.sum(got != ref) < 0.01 * n
    down = R * [1, 1, -1]  # rays going away from the C-plane never light
    assert not placement.rays_on_rig(rig, P, down).any()


def test_hitmap_picture_shows_counts_and_rig_outline(tmp_path):
    P, R, _ = rays_to_rectangle((0.3, -0.2), 1.2, 0.45, 30.0)
    hm, _, _ = placement.count_hits(ReferencePlane.ceiling(2.0), P, R, 0.05)
    rigs, _ = placement.propose(hm, TEMPLATE, 1)
    img = placement.hitmap_rgb(hm, rigs, 1)
    nv, nu = hm.shape
    s = img.shape[0] // nv
    assert img.shape == (nv * s, nu * s, 3) and max(img.shape[:2]) >= 480
    white = np.argwhere(np.all(img == 255, axis=-1))
    assert len(white) > 0
    # every white pixel's point on the plane lies on the rig rectangle's border
    iy, ix = white[:, 0], white[:, 1]
    px = hm.cell / s
    uv = np.stack([hm.u0 + (ix + 0.5) * px, hm.v0 + nv * hm.cell - (iy + 0.5) * px], 1)
    X = hm.plane.world(uv)
    o, axis, across, x0, x1 = placement._rig_arrays(rigs[0])
    x, y = (X - o) @ axis, (X - o) @ across
    half, top = 0.5 * rigs[0]["row_pitch"], (rigs[0]["rows"] - 1) * rigs[0]["row_pitch"]
    border = np.minimum.reduce([np.abs(x - x0[0]), np.abs(x - x1[-1]), np.abs(y + half),
                                np.abs(y - top - half)])
    assert border.max() <= 1.5 * px + 1e-9
    plain = placement.hitmap_rgb(hm)[::s, ::s].astype(float) @ [0.2126, 0.7152, 0.0722]
    c = hm.counts[::-1]
    assert np.all(plain[c == 0] < 5) and plain[c == c.max()].min() == plain.max()
    assert np.all(np.diff(plain.ravel()[np.argsort(c.ravel(), kind="stable")]) >= -1e-9)
    path = tmp_path / "h.png"
    imageio.write_png(str(path), img)
    assert np.array_equal(imageio.read_png(str(path)), img)


def test_colour_map_is_monotonic_in_brightness():
    c = pictures.heat_colours(np.linspace(0, 1, 200)).astype(float)
    lum = c @ [0.2126, 0.7152, 0.0722]
    assert np.all(np.diff(lum) >= -1e-9) and lum[0] < 5 and lum[-1] > 240


def test_scene_with_rigs_writes_file_units_and_rebased_paths(tmp_path):
    from cylinderlight.scene import load_scene

    src = json.load(open(os.path.join(SCENES, "teapot_rows.json")))
    src["units"] = "mm"
    src["objects"][0]["transform"]["scale"] = 100.0
    src["objects"][1]["quad"] = [[c * 1000 for c in p] for p in src["objects"][1]["quad"]]
    src["camera"]["eye"] = [c * 1000 for c in src["camera"]["eye"]]
    src["camera"]["target"] = [c * 1000 for c in src["camera"]["target"]]
    r0 = src["lamps"][0]
    for k in ("row_pitch", "tube_length", "tube_gap", "diameter"):
        r0[k] *= 1000
    r0["frame"]["origin"] = [c * 1000 for c in r0["frame"]["origin"]]
    scene_path = tmp_path / "in" / "s.json"
    scene_path.parent.mkdir()
    bpt = os.path.abspath(os.path.join(SCENES, src["objects"][0]["bpt"]))
    src["objects"][0]["bpt"] = os.path.relpath(bpt, scene_path.parent)
    scene_path.write_text(json.dumps(src))
    scene = load_scene(str(scene_path))
    rig_m = {"frame": {"origin": [0.1, -0.2, 1.6], "axis": [0, 1, 0], "across": [1, 0, 0]},
             "rows": 5, "row_pitch": 0.15, "tubes_per_row": 1, "tube_length": 1.2,
             "tube_gap": 0.0, "diameter": 0.026, "luminance": 8000.0}
    out_path = tmp_path / "out" / "deeper" / "placed.json"
    for add, n in ((False, 1), (True, 2)):
        out = placement.scene_with_rigs(scene, [rig_m], str(out_path), add=add)
        imageio.write_json(str(out_path), out)
        again = load_scene(str(out_path))
        assert len(again.rigs) == n and again.patches.n == scene.patches.n
        new = out["lamps"][-1]
        assert np.allclose(new["frame"]["origin"], [100, -200, 1600])
        assert new["row_pitch"] == 150 and new["diameter"] == 26 and new["tube_length"] == 1200
        assert new["luminance"] == 8000.0 and new["frame"]["axis"] == [0, 1, 0]


def test_template_copies_the_first_rig_in_metres():
    from cylinderlight.scene import Scene

    d = json.load(open(os.path.join(SCENES, "teapot_rows.json")))
    d["objects"] = []
    d["units"] = "mm"
    r = d["lamps"][0]
    r.pop("luminance")
    r.update(flux_lm=3000.0, diameter=26.0, tube_length=600.0, tube_gap=50.0, row_pitch=150.0)
    r["frame"]["origin"] = [0, 0, 1600]
    t = placement._template(Scene.from_dict(d))
    assert math.isclose(t["diameter"], 0.026) and math.isclose(t["row_pitch"], 0.15)
    assert math.isclose(t["tube_length"], 0.6) and math.isclose(t["tube_gap"], 0.05)
    assert math.isclose(t["luminance"], 3000.0 / (math.pi ** 2 * 0.026 * 0.6))


def test_sparse_map_still_gives_one_rig_over_the_region():
    # fewer rays than cells: the 3 x 3 density joins neighbouring hit cells into one region
    P, R, long_dir = rays_to_rectangle((0.0, 0.0), 1.2, 0.45, -20.0, n=150, seed=10)
    hm, _, _ = placement.count_hits(ReferencePlane.ceiling(2.0), P, R, 0.05)
    assert hm.counts.max() <= 4 and (hm.counts > 0).sum() > 0.5 * len(P)
    rigs, _ = placement.propose(hm, TEMPLATE, hm.threshold_for(0.9))
    assert len(rigs) == 1
    assert placement.predict(rigs, P, R)[1].mean() >= 0.9
    assert abs(np.array(rigs[0]["frame"]["axis"]) @ long_dir) > math.cos(math.radians(10))


def test_region_mask_selects_patches_objects_pixels():
    from cylinderlight.scene import Scene

    quad = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    d = {"format": "cylinderlight-scene/1",
         "materials": {"gloss": {"diffuse": 0.1, "specular": 0.05, "exponent": 100},
                       "matt": {"diffuse": 0.5}},
         "objects": [{"quad": quad, "material": "gloss", "name": "a"},
                     {"box": {"min": [2, 0, 0], "max": [3, 1, 1]}, "material": "matt",
                      "name": "b"},
                     {"quad": quad, "material": "gloss", "name": "c"}]}
    scene = Scene.from_dict(d)
    n = scene.patches.n
    assert n == 8
    aa = 2
    patch = np.random.default_rng(11).integers(-1, n, size=(12 * aa, 16 * aa)).astype(np.int32)
    obj = scene.patches.object_index
    spec = np.array([scene.materials[m].has_specular for m in scene.patches.material])

    def ref(pred):
        out = np.zeros(patch.shape, bool)
        for (sy, sx), p in np.ndenumerate(patch):
            out[sy, sx] = p >= 0 and pred(int(p), (sx + 0.5) / aa, (sy + 0.5) / aa)
        return out

    got = placement.region_mask(scene, patch, aa=aa)
    assert np.array_equal(got, ref(lambda p, x, y: spec[p]))
    got = placement.region_mask(scene, patch, objects=["b"], aa=aa)
    assert np.array_equal(got, ref(lambda p, x, y: obj[p] == 1))  # chosen: diffuse counts too
    assert np.array_equal(placement.region_mask(scene, patch, objects=["1"], aa=aa), got)
    got = placement.region_mask(scene, patch, patches=[0, 3], objects=[2], aa=aa)
    assert np.array_equal(got, ref(lambda p, x, y: p in (0, 3) or obj[p] == 2))
    got = placement.region_mask(scene, patch, pixels=(3, 2, 9.5, 7), aa=aa)
    assert np.array_equal(got, ref(lambda p, x, y: spec[p] and 3 <= x < 9.5 and 2 <= y < 7))
    with pytest.raises(PlacementError):
        placement.region_mask(scene, patch, objects=["nope"])
    with pytest.raises(PlacementError):
        placement.region_mask(scene, patch, patches=[n])


def test_plane_specs_in_scene_units():
    from cylinderlight.scene import Scene

    d = {"format": "cylinderlight-scene/1", "units": "mm",
         "camera": {"eye": [3000, -4000, 1500], "target": [0, 0, 500]}}
    scene = Scene.from_dict(d)
    c = placement.plane_from_spec("ceiling:2500", scene)
    assert np.allclose(c.point, [0, 0, 2.5]) and np.allclose(c.n, [0, 0, -1])
    w = placement.plane_from_spec("wall", scene)
    assert np.allclose(w.n, [-0.6, 0.8, 0]) and abs(w.n @ (w.point - [3, -4, 0.5])) < 1e-12
    w2 = placement.plane_from_spec("wall:1000", scene)
    assert np.allclose(w2.point, [0.6, -0.8, 0.5])
    g = placement.plane_from_spec("0,0,3000,0,0.5,-1", scene)
    assert np.allclose(g.point, [0, 0, 3]) and np.allclose(g.n, np.array([0, 0.5, -1]) / 1.25 ** .5)
    assert placement.plane_from_spec(None, scene) is None
    with pytest.raises(PlacementError):
        placement.plane_from_spec("floor", scene)


def test_region_in_the_bend_of_another_shares_its_rig():
    """An L-shaped region and a small one in its bend, one cell apart: fitted apart, the L's
    rectangle would cover the small region and its rig overlap the other. They get one rig that
    holds every ray of both, and no two proposed rigs overlap anywhere."""
    P1, R1, _ = rays_to_rectangle((0.0, 0.0), 1.6, 0.2, 0.0, seed=11)     # the L's foot
    P2, R2, _ = rays_to_rectangle((-0.7, 0.7), 0.2, 1.2, 0.0, seed=12)    # the L's upright
    P3, R3, _ = rays_to_rectangle((0.1, 0.55), 0.3, 0.3, 0.0, seed=13)    # in the bend
    P, R = np.concatenate([P1, P2, P3]), np.concatenate([R1, R2, R3])
    plane = ReferencePlane.ceiling(2.0)
    hm, _, _ = placement.count_hits(plane, P, R, 0.05)
    assert placement.label_components(hm.density() >= 1).max() == 1, "two regions"
    rigs, _ = placement.propose(hm, TEMPLATE, 1, min_share=0.01)
    assert len(rigs) == 1
    assert placement.rays_in_footprint(rigs[0], P, R).all()
    # and the test itself: two rectangles crossing overlap, two side by side do not
    a = dict(rigs[0], frame=dict(rigs[0]["frame"]))
    b = dict(a, frame=dict(a["frame"], origin=list(np.add(a["frame"]["origin"], [5.0, 0, 0]))))
    assert placement._overlapping([a, b], plane) is None
    assert placement._overlapping([a, a], plane) == (0, 1)
