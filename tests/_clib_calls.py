"""Bad arguments for every entry point and probe of the C library (core/clib/cylinderlight.h): each
call must return its error status with a message naming what is wrong, never crash, never return
a value as an error. Used by test_clib_boundary.py and, under the sanitizers, by
_sanitize_driver.py."""
import numpy as np

from cylinderlight import _clib, lamps
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet

ARG, LIMIT = _clib.CL_ERR_ARG, _clib.CL_ERR_LIMIT
NAN = float("nan")


def _floor():
    cp = np.ones((2, 2, 4))
    cp[0, 0, :3], cp[1, 0, :3], cp[1, 1, :3], cp[0, 1, :3] = (
        [-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0])
    return cp


class Fixture:
    """A scene (a floor under a blocker), a rig two metres up, a point and its frame: the good
    arguments that each case spoils one at a time."""

    def __init__(self):
        floor = _floor()
        blocker = floor.copy()
        blocker[..., :2] *= 0.2
        blocker[..., 2] = 0.5
        self.scene = CScene(PatchSet.from_patches([floor, blocker]))
        self.rig = lamps.rig_from_dict(
            {"frame": {"origin": [-1, 1, 2], "axis": [1, 0, 0], "across": [0, -1, 0]},
             "rows": 2, "row_pitch": 0.5, "tubes_per_row": 2, "tube_length": 0.9,
             "tube_gap": 0.1, "diameter": 0.026, "luminance": 1e4}, "lamps[0]")
        self.P, self.N, self.R = np.zeros(3), np.array([0.0, 0, 1]), np.array([0.0, 0.6, 0.8])
        self.iv, self.bad_iv = np.array([0.0, 0.5]), np.array([0.5, 0.0])
        self.out = np.zeros(64)
        self.i32 = np.zeros(64, np.int32)
        self.i64 = np.zeros(4, np.int64)
        self.cp = _floor()
        self.vals = np.zeros((3, 3, 1, 1), np.float32)
        # a 3 x 3 coherence grid that sees no surface, and a 1-sample image of the scene
        self.surface, self.index = np.full(9, -1, np.int32), np.zeros(9, np.int32)
        self.measure = np.ones((1, 1, 1))
        self.no_shading = _clib.COHERENCE_SHADE(lambda *args: _clib.CL_OK)
        self.patch, self.position = np.full(1, -1, np.int32), np.zeros(3)
        self.patch_material, self.patch_surface = np.zeros(2, np.int32), np.arange(2, dtype=np.int32)
        self.group = np.zeros(2, np.int32)
        self.pixel = np.zeros(3)

    def close(self):
        self.scene.close()


def cases(f):
    """(entry point, good arguments, [(argument index, bad value, status, words), ...])."""
    D, I32, I64 = _clib.ptr, _clib._I32, _clib._I64
    rig, sc = _clib.ref(f.rig.struct), f.scene.handle
    P, N, R, out = D(f.P), D(f.N), D(f.R), D(f.out)
    zero, nanv = D(np.zeros(3)), D(np.full(3, NAN))
    count, nodes = D(f.i32, I32), D(f.i64, I64)
    shade_set = _clib.ShadeSettings(shadows=1, specular=1, threads=1, tol=1e-3)
    bad_tol = _clib.ShadeSettings(shadows=1, specular=1, threads=1, tol=2.0)
    mats = _clib.material_array([((0.5,) * 3, (0.1,) * 3, 10.0, True)])
    mat0 = D(np.zeros(1, np.int32), I32)
    grid = _clib.CoherenceGrid(3, 3, 1, 1, D(f.surface, I32), 1, 1, D(f.index, I32),
                               D(f.measure), 1e-3, 2, 1)
    image = _clib.ImageSamples(1, 1, 1, D(f.patch, I32), D(f.position), N, 2,
                               D(f.patch_material, I32), D(f.patch_surface, I32), None)
    bad_image = _clib.ImageSamples(1, 1, 1, D(f.patch, I32), D(f.position), N, 1,
                                   D(f.patch_material, I32), D(f.patch_surface, I32), None)
    groups = _clib.RowGroups(ngroups=1, nrows=2, group=D(f.group, I32))
    pixel = D(f.pixel)
    vals = D(f.vals, _clib._F32)
    cam = _clib.Camera()
    cam.forward[2] = -1.0
    vis = _clib.VisibilitySettings(aa=1)
    hits = _clib.Hits()
    row_point = [(0, None, ARG, "rig is NULL"), (1, 7, ARG, "row 7 outside"),
                 (1, -1, ARG, "negative"), (2, nanv, ARG, "point"), (2, None, ARG, "point")]
    normal = [(3, zero, ARG, "normal"), (3, None, ARG, "normal")]
    return [
        ("cl_scene_create", [_clib.ref(_clib.SceneDesc()), None],
         [(0, None, ARG, "NULL"), (1, None, ARG, "NULL")]),
        ("cl_visibility", [sc, _clib.ref(cam), _clib.ref(vis), _clib.ref(hits), None],
         [(0, None, ARG, "NULL"), (1, None, ARG, "NULL"), (3, None, ARG, "NULL")]),
        ("cl_row_illuminance", [rig, 0, P, N, D(f.iv), 1, 0, out],
         row_point + normal + [(4, D(f.bad_iv), ARG, "increasing"), (5, -1, ARG, "intervals"),
                               (6, 9, ARG, "model 9"), (7, None, ARG, "result")]),
        ("cl_row_specular", [rig, 0, P, N, R, 10.0, 1, D(f.iv), 1, 1e-3, out],
         row_point + normal + [(4, zero, ARG, "mirror"), (5, -1.0, ARG, "exponent"),
                               (5, NAN, ARG, "exponent"), (9, 0.0, ARG, "tolerance"),
                               (9, 0.7, ARG, "tolerance"), (7, None, ARG, "no array"),
                               (10, None, ARG, "result")]),
        ("cl_row_visible", [sc, rig, 0, P, N, -1, 1e-4, out, 32, count],
         [(0, None, ARG, "scene is NULL"), (1, None, ARG, "rig is NULL"),
          (2, 9, ARG, "row 9"), (3, nanv, ARG, "point"), (4, zero, ARG, "normal"),
          (5, 2, ARG, "self patch 2"), (6, -1.0, ARG, "tolerance"),
          (7, None, ARG, "interval array"), (9, None, ARG, "count")]),
        ("cl_shade", [sc, _clib.rig_array([f.rig.struct]), 1, mats, 1, 1, P, N, R, mat0, None,
                      _clib.ref(shade_set), out, None, None, None, None, None],
         [(11, None, ARG, "NULL"), (11, _clib.ref(bad_tol), ARG, "tolerance 2"),
          (8, None, ARG, "view directions"), (8, nanv, ARG, "view direction not finite"),
          (6, nanv, ARG, "point 0"), (0, None, ARG, "need a scene")]),
        ("cl_point_light_visible", [sc, 1, P, N, None, D(np.array([0.0, 0, 1])), 1, out, None],
         [(0, None, ARG, "NULL"), (5, nanv, ARG, "not finite"), (3, zero, ARG, "unit")]),
        ("cl_coherence", [_clib.ref(grid), f.no_shading, None, vals,
                          _clib.ref(_clib.CoherenceCounts()), _clib.ref(_clib.Progress())],
         [(0, None, ARG, "missing"), (1, _clib.COHERENCE_SHADE(), ARG, "missing"),
          (3, None, ARG, "missing")]),
        ("cl_shade_image", [sc, _clib.rig_array([f.rig.struct]), 1, mats, 1, _clib.ref(cam),
                            _clib.ref(image), _clib.ref(shade_set), _clib.ref(groups), 1, pixel,
                            pixel, pixel, _clib.ref(_clib.CoherenceCounts()), None, None],
         [(5, None, ARG, "missing"), (6, None, ARG, "missing"), (10, None, ARG, "NULL"),
          (6, _clib.ref(bad_image), ARG, "samples"), (9, 0, ARG, "cell")]),
        ("cl_probe_row_specular", [rig, 0, P, N, R, 10.0, 1, None, 0, 1e-3, 7, None, out],
         row_point + normal + [(10, 99, ARG, "methods 99"), (12, None, ARG, "result")]),
        ("cl_probe_row_in_specular_cone", [rig, 0, P, R, 10.0, 1e-3, count],
         row_point + [(3, zero, ARG, "mirror"), (5, 0.0, ARG, "tolerance"),
                      (6, None, ARG, "result")]),
        ("cl_probe_specular_row_range", [rig, P, R, 10.0, 1e-3, out, count],
         [(0, None, ARG, "rig is NULL"), (1, nanv, ARG, "point"), (2, zero, ARG, "mirror"),
          (6, None, ARG, "result")]),
        ("cl_probe_specular_stage", [rig, 1, P, N, R, 10.0, 1e-3, 7, 1, out, None, nodes,
                                     out],
         [(0, None, ARG, "rig is NULL"), (1, -1, ARG, "negative"), (3, zero, ARG, "normal"),
          (8, 3, ARG, "row test 3"), (11, None, ARG, "NULL")]),
        ("cl_probe_shadow_candidates", [sc, rig, P, N, D(f.i32, I32), 64, count],
         [(0, None, ARG, "scene is NULL"), (3, zero, ARG, "normal"),
          (5, -1, ARG, "candidate array"), (6, None, ARG, "count"),
          (5, 0, LIMIT, "more than 0 candidates")]),
        ("cl_probe_line_visible", [sc, rig, 0, 0.0, 0.0, P, N, -1, 1e-4,
                                   D(np.array([0, 1], np.int32), I32), 2, out, 32, count, None, 0],
         [(0, None, ARG, "scene is NULL"), (3, NAN, ARG, "offsets"), (6, zero, ARG, "normal"),
          (10, 3, ARG, "3 candidates of 2"),
          (9, D(np.array([5, 0], np.int32), I32), ARG, "candidate 0: patch 5"),
          (13, None, ARG, "count"), (15, 2, ARG, "shadow method 2")]),
        ("cl_probe_pair_visible", [sc, rig, 0, P, N, -1, 1e-4, D(np.zeros(2)), 2, 1, out, 16,
                                   count],
         [(0, None, ARG, "scene is NULL"), (3, nanv, ARG, "point"), (4, zero, ARG, "normal"),
          (6, 0.0, ARG, "tolerance"), (7, D(np.array([0.0, 5.0])), ARG, "offset 1 (5)"),
          (7, None, ARG, "offsets (2)"), (10, None, ARG, "interval array"),
          (12, None, ARG, "counts")]),
        ("cl_probe_row_clear", [sc, rig, 0, P, N, -1, count],
         [(0, None, ARG, "scene is NULL"), (3, nanv, ARG, "point"), (4, zero, ARG, "normal"),
          (5, 2, ARG, "self patch 2"), (6, None, ARG, "result")]),
        ("cl_probe_penumbra_span", [rig, 0, P, N, out, out, count],
         row_point + normal + [(4, None, ARG, "result")]),
        ("cl_probe_penumbra_mean", [_clib.LINE_LIGHT(lambda ctx, t, o: 0), None,
                                    D(np.array([0.0, 1.0])), 2, 1e-3, D(np.ones(2)), out],
         [(0, _clib.LINE_LIGHT(), ARG, "NULL"), (2, D(np.array([1.0, 0.0])), ARG, "span"),
          (3, 0, ARG, "0 panels"), (4, 0.0, ARG, "tolerance")]),
        ("cl_probe_bez_eval", [D(f.cp), 1, 1, 0.5, 0.5, out, None, None],
         [(0, None, ARG, "NULL"), (1, 0, LIMIT, "degree"), (1, 40, LIMIT, "degree"),
          (3, NAN, ARG, "not finite"), (5, None, ARG, "NULL")]),
        ("cl_probe_bez_normal", [D(f.cp), 1, 1, 0.5, 0.5, out],
         [(0, None, ARG, "NULL"), (2, -1, LIMIT, "degree"), (5, None, ARG, "NULL")]),
        ("cl_probe_bez_sub_patch", [D(f.cp), 1, 1, 0.0, 0.5, 0.0, 0.5, out],
         [(0, None, ARG, "NULL"), (1, 33, LIMIT, "degree"), (4, NAN, ARG, "not finite"),
          (7, None, ARG, "NULL")]),
        ("cl_probe_scene_in_trim", [sc, 0, 0.5, 0.5, 1, count],
         [(0, None, ARG, "NULL"), (1, 2, ARG, "patch 2 outside"), (2, NAN, ARG, "not finite"),
          (4, 2, ARG, "neither 0 nor 1"), (5, None, ARG, "NULL")]),
    ]


def run(name, good, bad):
    """The good call returns CL_OK; each bad one its status and a message with its words.
    Returns the failures as strings."""
    failures = []
    rc, msg = _clib.status(name, *good)
    if rc != _clib.CL_OK and name not in ("cl_scene_create", "cl_visibility"):
        failures.append(f"{name}: the good call returned {rc} ({msg})")
    for i, value, want, words in bad:
        args = list(good)
        args[i] = value
        rc, msg = _clib.status(name, *args)
        if rc != want or words not in msg:
            failures.append(f"{name} argument {i} = {value!r}: status {rc} {msg!r}, expected "
                            f"{want} with {words!r}")
    return failures


def check_all():
    """Every case of every entry point; raises AssertionError listing the failures. Returns the
    names covered."""
    f = Fixture()
    try:
        table = cases(f)
        failures = [msg for name, good, bad in table for msg in run(name, good, bad)]
    finally:
        f.close()
    assert not failures, "\n".join(failures)
    return [name for name, _, _ in table]


# -- the scene and call that make cl_shade's workers fail (more than 256 intervals a row) -----
def slats_scene(n=800):
    """n thin strips across the tubes halfway between P and the rig: more than 256 visible
    intervals along every row seen from below."""
    patches = []
    for k in range(n):
        x0 = -0.5 + k / n
        cp = np.ones((2, 2, 4))
        cp[0, 0, :3], cp[1, 0, :3] = [x0, -1, 1.0], [x0 + 0.4 / n, -1, 1.0]
        cp[1, 1, :3], cp[0, 1, :3] = [x0 + 0.4 / n, 1, 1.0], [x0, 1, 1.0]
        patches.append(cp)
    return CScene(PatchSet.from_patches(patches))


def rig_struct(rows=2, tubes=1):
    return lamps.rig_from_dict(
        {"frame": {"origin": [-0.5, 0.25, 2], "axis": [1, 0, 0], "across": [0, -1, 0]},
         "rows": rows, "row_pitch": 0.5, "tubes_per_row": tubes, "tube_length": 1.0,
         "tube_gap": 0.0, "diameter": 0.026, "luminance": 1e4}, "lamps[0]")


def shade(cs, rig, npoints, threads):
    P = np.zeros((npoints, 3))
    P[:, 0] = np.linspace(-0.2, 0.2, npoints)
    N = np.tile([0.0, 0.0, 1.0], (npoints, 1))
    settings = _clib.ShadeSettings(shadows=1, specular=0, threads=threads, tol=1e-3)
    E = np.full(npoints, -1.0)
    return _clib.status("cl_shade", cs.handle, _clib.rig_array([rig.struct]), 1, None, 0,
                        npoints, _clib.ptr(P), _clib.ptr(N), None, None, None,
                        _clib.ref(settings), _clib.ptr(E), None, None, None, None, None), E
