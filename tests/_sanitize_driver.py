"""Drives every C entry point with good and bad arguments; run by test_sanitize.py under the
AddressSanitizer + UndefinedBehaviorSanitizer build. Exits 0 when every call returned as
documented (an out-of-bounds access or undefined behaviour aborts the process with a report)."""
import math

import numpy as np


import _clib_calls
from cylinderlight import _clib
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet


def bilinear(corners, w=1.0):
    c = np.asarray(corners, float)
    P = np.ones((2, 2, 4)) * w
    P[0, 0, :3], P[1, 0, :3], P[1, 1, :3], P[0, 1, :3] = c * w
    return P


def main():
    floor = bilinear([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    blocker = bilinear([[-.2, -.2, .5], [.2, -.2, .5], [.2, .2, .5], [-.2, .2, .5]], w=2.0)
    ps = PatchSet.from_patches([floor, blocker])
    scene = CScene(ps)
    # bad scenes: every one must be refused with an error code, never a crash
    bad = []
    for mutate in ("nan", "weight", "degree", "offset"):
        q = PatchSet.from_patches([floor])
        if mutate == "nan":
            q.cp[0, 0] = math.nan
        elif mutate == "weight":
            q.cp[1, 3] = 0.0
        elif mutate == "degree":
            q.degree[0] = (40, 1)
        else:
            q.cp_offset[0] = 3
        try:
            CScene(q)
        except _clib.CLibError:
            bad.append(mutate)
    assert bad == ["nan", "weight", "degree", "offset"], bad
    rc, msg = _clib.status("cl_scene_create", None, None)
    assert rc == _clib.CL_ERR_ARG and msg
    # every entry point and probe, each bad argument: a status and a message
    _clib_calls.check_all()

    # visibility: a small image, and bad cameras
    from cylinderlight import camera, visibility
    cam = camera.camera_from_scene({"eye": [0.3, -2.0, 1.5], "target": [0, 0, 0.2],
                                    "up": [0, 0, 1], "fov_y_deg": 40, "width": 24,
                                    "height": 16})
    hits = visibility.trace(scene, cam, aa=2, threads=2)
    assert (hits["patch"] >= 0).any()
    # a trimmed face: a curved (degree 2 x 1) plate with a round hole and a square hole, so the
    # pieces are sorted against the loops (kept, dropped, tested) and the counts written
    cp = np.ones((3, 2, 4))
    for i in range(3):
        for j in range(2):
            cp[i, j, :3] = [-1 + i, -1 + 2 * j, 0.3 * (i == 1)]
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    hole = np.column_stack([0.3 + 0.1 * np.cos(t), 0.5 + 0.2 * np.sin(t)])
    square = np.array([[0.6, 0.2], [0.6, 0.4], [0.8, 0.4], [0.8, 0.2]])
    outer = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    loops = [outer, hole, square]
    plate = PatchSet(np.array([[2, 1]]), [0], cp.reshape(-1, 4), face=[0],
                     face_loop_offset=[0, 3],
                     loop_vertex_offset=np.cumsum([0] + [len(lp) for lp in loops]),
                     loop_uv=np.concatenate(loops))
    with CScene(plate) as trimmed:
        st = {}
        hits = visibility.trace(trimmed, cam, aa=2, threads=2, stats=st)
        assert (hits["patch"] >= 0).any() and st["pieces_on_trim"] > 0, st
    cam.width = 0
    try:
        visibility.trace(scene, cam, aa=1)
        raise AssertionError("width 0 accepted")
    except _clib.CLibError:
        pass

    # lamps, shadows, diffuse, specular, shading
    from cylinderlight import lamps
    rig_dict = {"frame": {"origin": [-1, 1, 2], "axis": [1, 0, 0], "across": [0, -1, 0]},
                "rows": 4, "row_pitch": 0.5, "tubes_per_row": 2, "tube_length": 0.9,
                "tube_gap": 0.1, "diameter": 0.026, "luminance": 1e4}
    rig = lamps.rig_from_dict(rig_dict, "lamps[0]", 1.0)
    rs = rig.struct
    rng = np.random.default_rng(1)
    for _ in range(200):
        P, N, R = rng.uniform(-1.5, 1.5, 3), rng.normal(size=3), rng.normal(size=3)
        try:
            _clib.row_visible(scene.handle, rs, 1, P, N, -1, 1e-4, 8)
        except _clib.CLibError as e:
            assert "more than 8 visible intervals" in str(e), e
        e = _clib.row_illuminance(rs, 1, P, N)
        s = _clib.row_specular(rs, 1, P, N, R, 1e3)
        assert math.isfinite(e) and math.isfinite(s)
        for n_broad in (3.0, 40.0):  # the closed form, its end arcs as few or more chords
            assert math.isfinite(_clib.row_specular(rs, 1, P, N, R, n_broad))
    for bad_row in (-1, 4, 10 ** 6):
        try:
            _clib.row_visible(scene.handle, rs, bad_row, [0, 0, 0], [0, 0, 1], -1, 1e-4, 8)
            raise AssertionError(f"row {bad_row} accepted")
        except _clib.InvalidArgument as e:
            assert "row" in str(e)
    from cylinderlight.scene import Scene
    sc = Scene.from_dict({"format": "cylinderlight-scene/1", "materials": {
        "m": {"diffuse": 0.5, "specular": 0.1, "exponent": 100}}, "objects": [],
        "lamps": [rig_dict]})
    sc.patches = ps
    from cylinderlight.render import shade_points
    P = rng.uniform(-1, 1, (300, 3)) * [1, 1, 0]
    N = np.tile([0, 0, 1.0], (300, 1))
    V = np.tile([0, 0.6, 0.8], (300, 1))
    E, d, s, st = shade_points(scene, sc, P, N, V, np.zeros(300, np.int32),
                               np.zeros(300, np.int32))
    assert np.all(np.isfinite(E)) and st["points"] == 300
    # both shadow methods (render.shadow_method), and a method neither is
    E2 = shade_points(scene, sc, P, N, V, np.zeros(300, np.int32), np.zeros(300, np.int32),
                      settings={"shadow_method": "clip"})[0]
    assert np.all(np.isfinite(E2))
    count = np.zeros(1, np.int32)
    for m in (0, 1, 2, -1):
        rc, _ = _clib.status("cl_probe_line_visible", scene.handle, _clib.ref(rs), 1, 0.01, 0.0,
                             _clib.ptr(_clib.f64([0.1, 0.2, 0.0])), _clib.ptr(_clib.f64([0, 0, 1])),
                             0, 1e-3, None, 0, _clib.ptr(np.zeros(16)), 8,
                             _clib.ptr(count, _clib._I32),
                             None, m)
        assert rc in (_clib.CL_OK, _clib.CL_ERR_LIMIT) if m in (0, 1) else rc == _clib.CL_ERR_ARG
    # a point that sees the tubes only through a slit: its rows are shaded again (shade.c)
    slit = CScene(PatchSet.from_patches([
        bilinear([[-2, -1, .5], [.2, -1, .5], [.2, 1, .5], [-2, 1, .5]]),
        bilinear([[.21, -1, .5], [2, -1, .5], [2, 1, .5], [.21, 1, .5]])]))
    _, _, _, st1 = shade_points(slit, sc, np.zeros((1, 3)), N[:1], V[:1], np.zeros(1, np.int32),
                                None, settings={"tolerance": 1e-2})
    assert st1["rows_refined"] > 0, st1
    slit.close()
    # issue 28: a near-mirror's footprint cut obliquely by a bar (the windows about the ends, the
    # passes of refine_rows, the lobe's mean across the width) and a thin rod along the tubes
    # (the thin candidates' breaks across the width)
    import _occluder_util as occ
    mirror, Vm, _, _, _ = occ.edge_case("bar", 1e6, 0.6, -0.5)
    rod = occ.rod_case(0.0, -0.5)[0]
    for scn, Pq, Vq, m in ((mirror, occ.P, Vm, 0), (rod, occ.FLOOR_P, None, None)):
        cs = CScene(scn.patches)
        E1, _, s1, st2 = shade_points(cs, scn, Pq[None], occ.UP[None],
                                      None if Vq is None else Vq[None],
                                      None if m is None else np.zeros(1, np.int32),
                                      None if m is None else np.full(1, -1, np.int32),
                                      settings={"tolerance": 1e-4})
        assert np.all(np.isfinite(E1)) and np.all(np.isfinite(s1)), st2
        cs.close()
    P[5, 1] = math.nan
    try:
        shade_points(scene, sc, P, N, V, np.zeros(300, np.int32), None)
        raise AssertionError("NaN point accepted")
    except _clib.CLibError:
        pass
    # point light shadows: good points, a light at a point, bad lights and normals
    from cylinderlight import shadows
    vis = shadows.point_light_visible(scene, P[:5], N[:5], [0.05, 0.0, 1.5],
                                      np.zeros(5, np.int32), threads=2)
    assert np.all((vis >= 0) & (vis <= 1))
    assert shadows.point_light_visible(scene, P[:1], N[:1], P[0])[0] == 0.0
    for light, normal in (([math.inf, 0, 1], N[:1]), ([0, 0, 1], 2 * N[:1])):
        try:
            shadows.point_light_visible(scene, P[:1], normal, light)
            raise AssertionError("bad point light call accepted")
        except _clib.CLibError:
            pass
    # a skewed rig frame is refused by every entry point that reads rigs
    skew = lamps.rig_from_dict(rig_dict, "lamps[0]", 1.0)
    skew.struct.across = _clib.vec3([0.1, -1.0, 0.0])
    for call in (lambda: _clib.row_visible(scene.handle, skew.struct, 1, [0, 0, 0], [0, 0, 1]),
                 lambda: _clib.row_illuminance(skew.struct, 1, [0, 0, 0], [0, 0, 1])):
        try:
            call()
            raise AssertionError("a skewed rig accepted")
        except _clib.InvalidArgument as e:
            assert "orthonormal" in str(e), e
    scene.close()
    # coherence on grids with one-sample sides and cells of every size at their edges, with NaN
    # and infinite values among the exact ones (the error test never passes them), two threads;
    # then a bad measure index and a cell size out of range, each refused
    from cylinderlight import coherence
    rng = np.random.default_rng(3)
    for H, W, cell in ((9, 7, 4), (1, 13, 8), (17, 1, 2), (2, 2, 256), (31, 45, 16)):
        table = rng.random((H, W, 3, 2)) * 100 + 1
        table[rng.random((H, W)) < 0.05] = np.nan
        table[rng.random((H, W)) < 0.05] = np.inf
        key = (rng.random((H, W)) < 0.1).astype(int) - (rng.random((H, W)) < 0.05)
        coherence.refine(key, lambda iy, ix, mask, report: table[iy, ix], 3, 2, 1e-3, cell,
                         (np.zeros((H, W), np.int32), rng.random((1, 3, 2))), threads=2)
    for kw in ({"measure": (np.ones((9, 7), np.int32), np.ones((1, 1, 1)))}, {"cell": 257}):
        try:
            coherence.refine(np.zeros((9, 7), int), lambda iy, ix, m, r: np.ones((len(iy), 1, 1)),
                             1, 1, 1e-3, kw.get("cell", 4), kw.get("measure"))
            raise AssertionError(f"coherence accepted {kw}")
        except _clib.CLibError:
            pass
    # no lattice sample sees a surface (a patch smaller than a cell, a box seen from far): the
    # error test's largest values are zeros, one per quantity (a scalar was read past its end)
    key = np.full((9, 9), -1)
    key[3:6, 3:6] = 0
    smooth = coherence.refine(key, lambda iy, ix, mask, report: np.stack(
        [np.stack([iy + 1.0, ix + 1.0], 1)] * 2, 1), 2, 2, 1e-3, 8, threads=2)[0]
    assert np.allclose(smooth[3:6, 3:6, 0, 0], np.arange(4, 7)[:, None]), smooth[..., 0, 0]
    # the same through a render: a 1e-12 m patch alone, 2 x 2 pixels of a 40 x 30 image
    from cylinderlight.render import render
    t = 1e-12
    tiny = Scene.from_dict({
        "format": "cylinderlight-scene/1", "objects": [
            {"quad": [[-t, -t, 0], [t, -t, 0], [t, t, 0], [-t, t, 0]], "material": "m"}],
        "camera": {"eye": [0, -3e-11, 2e-11], "target": [0, 0, 0], "width": 40, "height": 30},
        "materials": {"m": {"diffuse": 0.5, "specular": 0.1, "exponent": 10}},
        "lamps": [dict(rig_dict, rows=2)], "render": {"antialias": 1}})
    assert (render(tiny).channels["patch.id"] >= 0).sum() > 0
    # cl_shade_image's film at antialias 3 (an image not a multiple of the cells), a point light's
    # illuminance added in C, shadows on; then samples it refuses
    lit = Scene.from_dict({
        "format": "cylinderlight-scene/1", "objects": [
            {"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "m"},
            {"box": {"min": [-0.2, -0.2, 0], "max": [0.2, 0.2, 0.3]}, "material": "m"}],
        "camera": {"eye": [0.5, -3, 2], "target": [0, 0, 0], "width": 13, "height": 11},
        "materials": {"m": {"diffuse": 0.5, "specular": 0.1, "exponent": 10}},
        "point_lights": [{"position": [0.5, 0.5, 1.0], "intensity": 5.0}],
        "lamps": [dict(rig_dict, rows=2)], "render": {"antialias": 3, "coherence_cell": 4}})
    assert np.isfinite(render(lit).channels["R"]).all()
    # without shadows: each row group's diffuse and specular terms refined apart, the rows as one
    # group (the render's choice) and each its own (row groups' and coherence's indices differ)
    import cylinderlight.render as rendering
    chosen = rendering.image_group_limit
    for limit in (1, 2):
        rendering.image_group_limit = lambda settings, limit=limit: limit
        assert np.isfinite(render(lit, shadows=False).channels["R"]).all()
    rendering.image_group_limit = chosen
    cs = CScene(lit.patches)
    cam = _clib.Camera()
    cam.eye[:], cam.forward[:] = [0.0, -3.0, 2.0], [0.0, 1.0, 0.0]
    for aa, patch in ((2, np.full((5, 4), -1)), (1, np.full((4, 4), lit.patches.n))):
        try:
            _clib.shade_image(cs.handle, lamps.rig_array(lit.rigs), 1, (_clib.Material * 1)(), 1,
                              cam, patch, np.zeros(patch.shape + (3,)),
                              np.zeros(patch.shape + (3,)), aa, np.zeros(lit.patches.n),
                              np.zeros(lit.patches.n), None, _clib.ShadeSettings(tol=1e-3),
                              np.zeros(2), 1, 4)
            raise AssertionError(f"cl_shade_image accepted {patch.shape} at antialias {aa}")
        except _clib.CLibError:
            pass
    cs.close()
    print("sanitize driver: all calls returned as documented")


if __name__ == "__main__":
    main()
