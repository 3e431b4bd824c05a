"""The one binding of the C library (core/clib/cylinderlight.h): its structures, the loaded library
and a Python function per entry point, taking numpy arrays and raising CLibError (with the C
library's message) for an error status. No other module imports ctypes.

One binary serves every FreeCAD Python (no Python.h). The library path is
``core/cylinderlight/lib/libcylinderlight.so`` (built by ``make lib``) unless the environment variable
``CYLINDERLIGHT_LIB`` names another build (the sanitizer build in the tests). The functions after
"Probes" bind the header's probe section: internal stages for the tests and the benchmarks.
"""
import ctypes as C
import os
import signal
import threading

import numpy as np

CL_OK = 0
CL_ERR_ARG = -1
CL_ERR_NOMEM = -2
CL_ERR_CANCELLED = -3
CL_ERR_LIMIT = -4

SOURCE_TUBE, SOURCE_FLAT, SOURCE_LINE = 0, 1, 2
DIFFUSE_CYLINDER, DIFFUSE_STRIP = 0, 1

SPEC_ARVO, SPEC_ASYMPTOTIC, SPEC_CONTOUR, SPEC_ALL = 1, 2, 4, 7
SPEC_NO_CONE, SPEC_STRIP, SPEC_ARVO_MAX = 8, 16, 64

_D = C.POINTER(C.c_double)
_I32 = C.POINTER(C.c_int32)
_U8 = C.POINTER(C.c_uint8)
_I64 = C.POINTER(C.c_int64)
_F32 = C.POINTER(C.c_float)
_ERR = (C.c_char_p, C.c_int)
LINE_LIGHT = C.CFUNCTYPE(C.c_int, C.c_void_p, C.c_double, _D)  # cl_probe_line_light


class Progress(C.Structure):
    _fields_ = [("done", C.c_int64), ("total", C.c_int64), ("cancel", C.c_int32)]


class SceneDesc(C.Structure):
    _fields_ = [("npatches", C.c_int32), ("degree", _I32), ("cp_offset", _I64), ("ncp", C.c_int64),
                ("cp", _D), ("domain", _D), ("face", _I32), ("nfaces", C.c_int32),
                ("face_loop_offset", _I32), ("nloops", C.c_int32), ("loop_vertex_offset", _I32),
                ("loop_uv", _D)]


class Camera(C.Structure):
    _fields_ = [("eye", C.c_double * 3), ("forward", C.c_double * 3), ("right", C.c_double * 3),
                ("up", C.c_double * 3), ("tan_half_fov_y", C.c_double), ("ortho", C.c_int32),
                ("ortho_half_height", C.c_double), ("width", C.c_int32), ("height", C.c_int32)]


class _Counts(C.Structure):
    """A C struct of int64 counts, read as a dict."""

    def as_dict(self):
        return {name: int(getattr(self, name)) for name, _ in self._fields_}


class VisibilityStats(_Counts):
    _fields_ = [(name, C.c_int64) for name in (
        "pieces", "pieces_off_face", "pieces_on_trim", "line_entries", "samples", "clips",
        "clip_rounds", "trim_tests", "trim_edges", "trim_rejects")]


class Hits(C.Structure):
    _fields_ = [("patch", _I32), ("uv", _D), ("depth", _D), ("position", _D), ("normal", _D),
                ("dpdu", _D), ("dpdv", _D), ("stats", C.POINTER(VisibilityStats))]


class VisibilitySettings(C.Structure):
    _fields_ = [("aa", C.c_int32), ("threads", C.c_int32), ("eps_param", C.c_double)]


class Rig(C.Structure):
    _fields_ = [("origin", C.c_double * 3), ("axis", C.c_double * 3), ("across", C.c_double * 3),
                ("normal", C.c_double * 3), ("kind", C.c_int32), ("radius", C.c_double),
                ("luminance", C.c_double), ("nrows", C.c_int32), ("row_offset", _D),
                ("ntubes", C.c_int32), ("tube_x0", _D), ("tube_x1", _D)]


class Material(C.Structure):
    _fields_ = [("diffuse", C.c_double * 3), ("specular", C.c_double * 3), ("exponent", C.c_double),
                ("normalised", C.c_int32)]


class ShadeSettings(C.Structure):
    _fields_ = [("shadows", C.c_int32), ("specular", C.c_int32), ("diffuse_model", C.c_int32),
                ("threads", C.c_int32), ("tol", C.c_double), ("penumbra_lines", C.c_int32),
                ("shadow_method", C.c_int32)]


# render.shadow_method -> cl_shade_settings.shadow_method (cylinderlight.h)
SHADOW_METHODS = {"pencil": 0, "clip": 1}


class ShadeStats(_Counts):
    _fields_ = [(name, C.c_int64) for name in (
        "points", "row_pairs", "rows_behind", "rows_unshadowed", "rows_shadowed",
        "specular_points", "specular_rows", "specular_rows_skipped", "shadow_lines",
        "rows_refined", "tracked_lines", "rows_tested", "row_candidates", "line_nodes",
        "rows_bisected", "bisected_lines", "line_splits", "line_leaves", "line_hidden")]


class RowGroups(C.Structure):
    _fields_ = [("ngroups", C.c_int32), ("nrows", C.c_int32), ("group", C.POINTER(C.c_int32)),
                ("mask", C.POINTER(C.c_uint8)), ("E", C.POINTER(C.c_double)),
                ("S", C.POINTER(C.c_double)), ("other_E", C.POINTER(C.c_double))]


class CoherenceGrid(C.Structure):
    _fields_ = [("height", C.c_int32), ("width", C.c_int32), ("groups", C.c_int32),
                ("channels", C.c_int32), ("surface", _I32), ("nmeasures", C.c_int32),
                ("quantities", C.c_int32), ("measure_index", _I32), ("measure", _D),
                ("tol", C.c_double), ("cell", C.c_int32), ("threads", C.c_int32)]


COHERENCE_MAX_CELL = 256


class CoherenceCounts(C.Structure):
    _fields_ = [(name, C.c_int64) for name in (
        "samples_shaded", "samples_interpolated", "pairs_shaded", "pairs_hit", "cells",
        "pairs_lattice", "pairs_missing")] + [("pairs_by_side",
                                                C.c_int64 * (COHERENCE_MAX_CELL + 1))]

    def as_dict(self):
        """The report's coherence counts: pairs_by_level names each level by its largest cell
        side in samples (only levels that shaded some pair)."""
        levels = {"lattice": self.pairs_lattice} if self.pairs_lattice else {}
        for side in range(COHERENCE_MAX_CELL, -1, -1):
            if self.pairs_by_side[side]:
                levels[str(side)] = int(self.pairs_by_side[side])
        if self.pairs_missing:
            levels["missing"] = self.pairs_missing
        share = self.pairs_shaded / self.pairs_hit if self.pairs_hit else 0.0
        return {"samples_shaded": self.samples_shaded,
                "samples_interpolated": self.samples_interpolated,
                "group_share_shaded": round(share, 4), "cells": self.cells,
                "pairs_by_level": levels}


COHERENCE_SHADE = C.CFUNCTYPE(C.c_int, C.c_void_p, C.c_int64, _I32, _I32, _U8, _D,
                              C.POINTER(Progress))


class ImageSamples(C.Structure):
    _fields_ = [("height", C.c_int32), ("width", C.c_int32), ("aa", C.c_int32), ("patch", _I32),
                ("position", _D),
                ("normal", _D), ("npatches", C.c_int32), ("patch_material", _I32),
                ("patch_surface", _I32), ("extra_E", _D)]
class SpecularStats(_Counts):
    """cl_specular_stats: what a specular call did (polygons by method, tubes skipped by eq. (10),
    evals, closed-form polygons whose end arcs needed fine chords)."""
    _fields_ = [(name, C.c_int64) for name in (
        "polygons", "by_arvo", "by_asymptotic", "by_contour", "tubes_skipped", "evals",
        "fine_arcs")]


class CLibError(RuntimeError):
    """An error code returned by the C library, with its message."""


class InvalidArgument(CLibError, ValueError):
    """The C library refused an argument (CL_ERR_ARG)."""


class Cancelled(CLibError):
    """The caller cancelled a long call."""


def _path():
    env = os.environ.get("CYLINDERLIGHT_LIB")
    if env:
        return env
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "lib", "libcylinderlight.so")


_lib = None
_lock = threading.Lock()


def lib():
    """The loaded library with its prototypes declared (loaded once)."""
    global _lib
    with _lock:
        if _lib is None:
            path = _path()
            if not os.path.exists(path):
                raise CLibError(f"C library not built: {path} is missing (run 'make lib')")
            handle = C.CDLL(path)
            _declare(handle)
            _lib = handle
    return _lib


def _declare(h):
    rig, scene = C.POINTER(Rig), C.c_void_p
    proto = {
        "cl_version": (C.c_char_p, ()),
        "cl_scene_create": (C.POINTER(SceneDesc), C.POINTER(C.c_void_p)),
        "cl_scene_release": (C.c_void_p,),
        "cl_visibility": (scene, C.POINTER(Camera), C.POINTER(VisibilitySettings),
                          C.POINTER(Hits), C.POINTER(Progress)),
        "cl_row_illuminance": (rig, C.c_int32, _D, _D, _D, C.c_int32, C.c_int32, _D),
        "cl_row_specular": (rig, C.c_int32, _D, _D, _D, C.c_double, C.c_int32, _D, C.c_int32,
                            C.c_double, _D),
        "cl_row_visible": (scene, rig, C.c_int32, _D, _D, C.c_int32, C.c_double, _D, C.c_int32,
                           _I32),
        "cl_shade": (scene, rig, C.c_int32, C.POINTER(Material), C.c_int32, C.c_int64, _D, _D, _D,
                     _I32, _I32, C.POINTER(ShadeSettings), _D, _D, _D, C.POINTER(RowGroups),
                     C.POINTER(ShadeStats), C.POINTER(Progress)),
        "cl_point_light_visible": (scene, C.c_int64, _D, _D, _I32, _D, C.c_int32, _D,
                                   C.POINTER(Progress)),
        "cl_coherence": (C.POINTER(CoherenceGrid), COHERENCE_SHADE, C.c_void_p,
                         C.POINTER(C.c_float), C.POINTER(CoherenceCounts), C.POINTER(Progress)),
        "cl_shade_image": (scene, rig, C.c_int32, C.POINTER(Material), C.c_int32, C.POINTER(Camera),
                           C.POINTER(ImageSamples), C.POINTER(ShadeSettings), C.POINTER(RowGroups),
                           C.c_int32, _D, _D, _D, C.POINTER(CoherenceCounts),
                           C.POINTER(ShadeStats), C.POINTER(Progress)),
        # probes
        "cl_probe_row_specular": (rig, C.c_int32, _D, _D, _D, C.c_double, C.c_int32, _D,
                                  C.c_int32, C.c_double, C.c_int32, C.POINTER(SpecularStats), _D),
        "cl_probe_row_in_specular_cone": (rig, C.c_int32, _D, _D, C.c_double, C.c_double, _I32),
        "cl_probe_specular_row_range": (rig, _D, _D, C.c_double, C.c_double, _D, _I32),
        "cl_probe_specular_stage": (rig, C.c_int64, _D, _D, _D, C.c_double, C.c_double,
                                    C.c_int32, C.c_int32, _D, C.POINTER(SpecularStats), _I64, _D),
        "cl_probe_shadow_candidates": (scene, rig, _D, _D, _I32, C.c_int32, _I32),
        "cl_probe_line_visible": (scene, rig, C.c_int32, C.c_double, C.c_double, _D, _D,
                                  C.c_int32, C.c_double, _I32, C.c_int32, _D, C.c_int32, _I32,
                                  _I64, C.c_int32),
        "cl_probe_pair_visible": (scene, rig, C.c_int32, _D, _D, C.c_int32, C.c_double, _D,
                                  C.c_int32, C.c_int32, _D, C.c_int32, _I32),
        "cl_probe_penumbra_span": (rig, C.c_int32, _D, _D, _D, _D, _I32),
        "cl_probe_row_clear": (scene, rig, C.c_int32, _D, _D, C.c_int32, _I32),
        "cl_probe_penumbra_mean": (LINE_LIGHT, C.c_void_p, _D, C.c_int32, C.c_double, _D, _D),
        "cl_probe_bez_eval": (_D, C.c_int32, C.c_int32, C.c_double, C.c_double, _D, _D, _D),
        "cl_probe_bez_normal": (_D, C.c_int32, C.c_int32, C.c_double, C.c_double, _D),
        "cl_probe_bez_sub_patch": (_D, C.c_int32, C.c_int32, C.c_double, C.c_double, C.c_double,
                                   C.c_double, _D),
        "cl_probe_scene_in_trim": (scene, C.c_int32, C.c_double, C.c_double, C.c_int32, _I32),
    }
    for name, spec in proto.items():
        fn = getattr(h, name, None)
        if fn is None:  # another build (bench --compare): its missing calls fail when made
            continue
        if name == "cl_version":
            fn.restype, fn.argtypes = spec[0], list(spec[1])
        elif name == "cl_scene_release":
            fn.restype, fn.argtypes = None, list(spec)
        else:  # every other entry point: a status, then (char *err, int errlen)
            fn.restype, fn.argtypes = C.c_int, list(spec + _ERR)


def ptr(a, kind=_D):
    """A ctypes pointer to a contiguous numpy array (None for None)."""
    if a is None:
        return None
    if not a.flags["C_CONTIGUOUS"]:
        raise ValueError("array must be contiguous")
    return a.ctypes.data_as(kind)


def f64(a):
    return np.ascontiguousarray(a, dtype=np.float64)


def i32(a):
    return np.ascontiguousarray(a, dtype=np.int32)


def vec3(v):
    return (C.c_double * 3)(*[float(x) for x in v])


def _vec(v, name):
    a = f64(v).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must be a 3-vector")
    return a


def _intervals(iv):
    """(array, count) of visible intervals [(x0, x1), ...] (None: the whole tubes)."""
    if iv is None:
        return None, 0
    a = f64(np.asarray(iv, float).reshape(-1))
    if a.size % 2:
        raise ValueError("intervals must be pairs (x0, x1)")
    return a, a.size // 2


def _pairs(buf, n):
    return [(float(buf[2 * k]), float(buf[2 * k + 1])) for k in range(n)]


def check(rc, errbuf, what):
    """Raise CLibError (InvalidArgument for CL_ERR_ARG, Cancelled) for a negative status."""
    if rc == CL_ERR_CANCELLED:
        raise Cancelled(f"{what}: cancelled")
    if rc < 0:
        msg = errbuf.value.decode("utf-8", "replace") if errbuf is not None else ""
        kind = InvalidArgument if rc == CL_ERR_ARG else CLibError
        if not msg:
            msg = ("out of memory (an allocation, or a worker thread's stack)"
                   if rc == CL_ERR_NOMEM else "error code %d" % rc)
        raise kind(f"{what}: {msg}")
    return rc


def _call(name, *args, what=None):
    """The entry point `name` called with args and an error buffer; raises on an error status."""
    err = C.create_string_buffer(512)
    return check(getattr(lib(), name)(*args, err, len(err)), err, what or name)


def ref(obj):
    """A by-reference argument for an entry point (None: NULL), for status()."""
    return None if obj is None else C.byref(obj)


def status(name, *args):
    """(status, message) of the entry point `name` called with args (ptr() and ref() values,
    NULL as None) and an error buffer, without raising: the tests of the error contract."""
    err = C.create_string_buffer(512)
    rc = getattr(lib(), name)(*args, err, len(err))
    return rc, err.value.decode("utf-8", "replace")


def _long_call(name, args, what, on_progress=None, cancel_event=None):
    """A long entry point (its last argument before the error buffer is a cl_progress), run by
    run_long: progress reported, cancellable."""
    progress = Progress()
    err = C.create_string_buffer(512)
    fn = getattr(lib(), name)
    rc = run_long(lambda: fn(*args, C.byref(progress), err, len(err)), progress, on_progress,
                  cancel_event)
    return check(rc, err, what)


def run_long(call, progress, on_progress=None, cancel_event=None, poll=0.1):
    """Run call() (a C entry point taking `progress`) in a worker thread; report progress and cancel.

    ctypes releases the GIL during the call, so this thread polls `progress.done/total` and
    forwards them to on_progress(done, total); Ctrl-C or cancel_event set ask the library to stop
    and Cancelled is raised once it has. Returns call()'s return value.

    Nothing returns or raises here before call() has returned: the C work reads memory (the
    CScene, the arrays) that the caller frees as soon as this returns, and a worker still running
    then crashes the process. So the wait does not trust Thread.join/is_alive (on Python 3.11 a
    join interrupted by KeyboardInterrupt can mark a running thread stopped, bpo-45274's
    handler), it polls a flag the worker sets last; in the main thread Ctrl-C is taken by a
    handler that only asks the library to stop (no exception can then land mid-wait), and any
    exception that still arrives (an on_progress error, another handler's) cancels the work and
    is raised after it has stopped.
    """
    state = {"done": False, "interrupted": False}
    finished = threading.Event()  # wakes the wait early; the flag, set first, is what counts

    def target():
        try:
            state["rc"] = call()
        except BaseException as e:  # a ctypes argument error: raised in the caller's thread
            state["error"] = e
        finally:
            state["done"] = True
            finished.set()

    def on_sigint(signum, frame):
        state["interrupted"] = True
        progress.cancel = 1

    own_handler = (threading.current_thread() is threading.main_thread()
                   and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    if own_handler:
        signal.signal(signal.SIGINT, on_sigint)
    pending = None
    try:
        threading.Thread(target=target, daemon=True).start()
        while not state["done"]:
            try:
                finished.wait(poll)
                if cancel_event is not None and cancel_event.is_set():
                    progress.cancel = 1
                if on_progress and progress.total > 0:
                    on_progress(int(progress.done), int(progress.total))
            except BaseException as e:  # KeyboardInterrupt included: stop the C work first
                progress.cancel = 1
                pending = pending or e
    finally:
        if own_handler:
            signal.signal(signal.SIGINT, signal.default_int_handler)
    if state["interrupted"] or isinstance(pending, KeyboardInterrupt):
        raise Cancelled("cancelled by the user")
    if pending is not None:
        raise pending
    if "error" in state:
        raise state["error"]
    return state["rc"]


# --- the entry points --------------------------------------------------------------------------
def version():
    return lib().cl_version().decode()


def scene_create(ps):
    """cl_scene_create of a PatchSet's arrays (the C side copies them): the handle."""
    desc = SceneDesc(
        npatches=ps.n, degree=ptr(ps.degree.reshape(-1), _I32), cp_offset=ptr(ps.cp_offset, _I64),
        ncp=len(ps.cp), cp=ptr(ps.cp.reshape(-1)), domain=ptr(ps.domain.reshape(-1)),
        face=ptr(ps.face, _I32), nfaces=ps.nfaces, face_loop_offset=ptr(ps.face_loop_offset, _I32),
        nloops=len(ps.loop_vertex_offset) - 1,
        loop_vertex_offset=ptr(ps.loop_vertex_offset, _I32), loop_uv=ptr(ps.loop_uv.reshape(-1)))
    handle = C.c_void_p()
    _call("cl_scene_create", C.byref(desc), C.byref(handle), what="scene")
    return handle.value


def scene_release(handle):
    lib().cl_scene_release(handle)


def visibility(scene, camera, settings, out, want_stats=False, on_progress=None,
               cancel_event=None):
    """cl_visibility into the arrays of `out` (patch, uv, depth; position, normal, dpdu, dpdv
    optional); returns the pass's counts (a dict) when want_stats."""
    hits = Hits(patch=ptr(out["patch"], _I32), uv=ptr(out["uv"]), depth=ptr(out["depth"]),
                position=ptr(out.get("position")), normal=ptr(out.get("normal")),
                dpdu=ptr(out.get("dpdu")), dpdv=ptr(out.get("dpdv")))
    counts = VisibilityStats()
    if want_stats:
        hits.stats = C.pointer(counts)
    _long_call("cl_visibility", (scene, C.byref(camera), C.byref(settings), C.byref(hits)),
               "visibility", on_progress, cancel_event)
    return counts.as_dict() if want_stats else None


def rig_array(structs):
    """A C array of Rig structs (their arrays must stay alive while it is used)."""
    arr = (Rig * max(len(structs), 1))()
    for i, s in enumerate(structs):
        arr[i] = s
    return arr


def material_array(materials):
    """A C array of Material structs from (diffuse, specular, exponent, normalised) tuples."""
    arr = (Material * max(1, len(materials)))()
    for i, (rho, k0, exponent, normalised) in enumerate(materials):
        arr[i].diffuse[:] = list(rho)
        arr[i].specular[:] = list(k0)
        arr[i].exponent = exponent
        arr[i].normalised = int(normalised)
    return arr


def row_groups(group, ngroups, mask, E, S, other_E=None):
    """A RowGroups over the caller's arrays (kept alive by the caller)."""
    return RowGroups(ngroups=ngroups, nrows=len(group), group=ptr(group, _I32),
                     mask=ptr(mask, _U8), E=ptr(E), S=ptr(S), other_E=ptr(other_E))


def shade(scene, rigs, nrigs, mats, nmats, P, N, V, mat, self_patch, settings, E,
          diffuse=None, specular=None, groups=None, on_progress=None, cancel_event=None):
    """cl_shade (rigs: rig_array, mats: material_array, settings: ShadeSettings); the arrays are
    contiguous float64 / int32. Writes E (and the radiances); returns the stats as a dict."""
    stats = ShadeStats()
    _long_call("cl_shade", (scene, rigs, int(nrigs), mats, int(nmats), len(P), ptr(P), ptr(N),
                            ptr(V), ptr(mat, _I32), ptr(self_patch, _I32), C.byref(settings),
                            ptr(E), ptr(diffuse), ptr(specular),
                            None if groups is None else C.byref(groups), C.byref(stats)),
               "shading", on_progress, cancel_event)
    return stats.as_dict()


def row_illuminance(rig, row, P, N, intervals=None, model=DIFFUSE_CYLINDER):
    """cl_row_illuminance: lux at P (normal N) from row `row` of the Rig struct `rig`."""
    iv, niv = _intervals(intervals)
    E = C.c_double()
    _call("cl_row_illuminance", C.byref(rig), int(row), ptr(_vec(P, "P")), ptr(_vec(N, "N")),
          ptr(iv), niv, int(model), C.byref(E))
    return E.value


def row_specular(rig, row, P, N, R, n, normalised=True, intervals=None, tol=1e-3,
                 methods=None, stats=None):
    """cl_row_specular (methods None or all of them, no stats), or its probe with the CL_SPEC_*
    bits `methods` and a SpecularStats to add to (a probe runs on the caller's stack)."""
    iv, niv = _intervals(intervals)
    out = C.c_double()
    args = (C.byref(rig), int(row), ptr(_vec(P, "P")), ptr(_vec(N, "N")), ptr(_vec(R, "R")),
            float(n), 1 if normalised else 0, ptr(iv), niv, float(tol))
    if (methods is None or methods == SPEC_ALL) and stats is None:
        _call("cl_row_specular", *args, C.byref(out))
    else:
        _call("cl_probe_row_specular", *args, int(SPEC_ALL if methods is None else methods),
              None if stats is None else C.byref(stats), C.byref(out), what="cl_row_specular")
    return out.value


def row_visible(scene, rig, row, P, N, self_patch=-1, tol=1e-4, max_iv=256):
    """cl_row_visible: the visible parts [(x0, x1), ...] of the row."""
    buf = np.zeros(2 * max(int(max_iv), 0))
    n = C.c_int32()
    _call("cl_row_visible", scene, C.byref(rig), int(row), ptr(_vec(P, "P")), ptr(_vec(N, "N")),
          int(self_patch), float(tol), ptr(buf), int(max_iv), C.byref(n))
    return _pairs(buf, n.value)


def point_light_visible(scene, P, N, self_patch, L, threads, out, on_progress=None,
                        cancel_event=None):
    """cl_point_light_visible into out."""
    _long_call("cl_point_light_visible", (scene, len(P), ptr(P), ptr(N), ptr(self_patch, _I32),
                                          ptr(_vec(L, "light position")), int(threads), ptr(out)),
               "point light shadows", on_progress, cancel_event)


def coherence(key, index, measure, groups, channels, tol, cell, threads, shade):
    """cl_coherence on the grid `key` (H, W) with the caller's exact shading, in this thread:
    shade(ys, xs, mask, progress, known) returns the values (n, groups, channels) at samples
    (ys, xs) for the groups where mask (n, groups) is set; progress is the library's Progress
    (done may be raised as the shading goes), known (n, groups, channels) the values the library
    knows of the groups not asked for (shaded or interpolated; 0 where none). An exception from
    shade stops the refinement and is raised. Returns (values (H, W, groups, channels) float32,
    CoherenceCounts)."""
    H, W = key.shape
    key, index, measure = i32(key), i32(index), f64(measure)
    vals = np.zeros((H, W, groups, channels), np.float32)
    grid = CoherenceGrid(H, W, groups, channels, ptr(key, _I32), measure.shape[0],
                         measure.shape[1], ptr(index, _I32), ptr(measure), float(tol), int(cell),
                         int(threads))
    failure = []

    def exact(ctx, n, ys, xs, mask, out, progress):
        try:
            ys, xs = (np.ctypeslib.as_array(a, (n,)).astype(np.intp) for a in (ys, xs))
            m = np.ctypeslib.as_array(mask, (n, groups)).astype(bool)
            values = np.ctypeslib.as_array(out, (n * groups * channels,))
            known = values.reshape(n, groups, channels).copy()
            v = np.asarray(shade(ys, xs, m, progress.contents, known), np.float64)
            values[:] = v.reshape(-1)
            return CL_OK
        except BaseException as e:  # raised once the library has stopped
            failure.append(e)
            return CL_ERR_ARG

    callback = COHERENCE_SHADE(exact)
    counts, progress, err = CoherenceCounts(), Progress(), C.create_string_buffer(256)
    rc = lib().cl_coherence(C.byref(grid), callback, None, ptr(vals, C.POINTER(C.c_float)),
                            C.byref(counts), C.byref(progress), err, len(err))
    if failure:
        raise failure[0]
    check(rc, err, "coherence")
    return vals, counts


def shade_image(scene, rigs, nrigs, mats, nmats, camera, patch, position, normal, aa,
                patch_material, patch_surface, extra_E, settings, group, ngroups, cell,
                on_progress=None, cancel_event=None):
    """cl_shade_image: every sample of a visibility pass (patch (H, W), position and normal
    (H, W, 3), aa x aa samples a pixel) shaded by image-space coherence and combined into pixels,
    in a worker thread (progress, cancel: run_long). rigs and mats are ctypes arrays (Rig,
    Material) of nrigs and nmats, camera a Camera, settings a ShadeSettings, group the rows'
    groups (ngroups of them); extra_E (H, W) or None. Returns per pixel (E (h, w), the mean lux
    of its samples that see a surface, NaN where none does; diffuse (h, w, 3), specular
    (h, w, 3), the mean radiance), CoherenceCounts and ShadeStats."""
    H, W = patch.shape
    patch, position, normal = i32(patch), f64(position), f64(normal)
    patch_material, patch_surface = i32(patch_material), i32(patch_surface)
    extra_E = None if extra_E is None else f64(extra_E)
    img = ImageSamples(H, W, aa, ptr(patch, _I32), ptr(position), ptr(normal),
                       len(patch_material), ptr(patch_material, _I32), ptr(patch_surface, _I32),
                       ptr(extra_E))
    group = i32(group)
    groups = RowGroups(ngroups=ngroups, nrows=len(group), group=ptr(group, _I32))
    h, w = H // aa, W // aa
    E, dif, spe = np.empty((h, w)), np.empty((h, w, 3)), np.empty((h, w, 3))
    counts, stats = CoherenceCounts(), ShadeStats()
    _long_call("cl_shade_image", (scene, rigs, nrigs, mats, nmats, C.byref(camera), C.byref(img),
                                  C.byref(settings), C.byref(groups), int(cell), ptr(E), ptr(dif),
                                  ptr(spe), C.byref(counts), C.byref(stats)),
               "shading", on_progress, cancel_event)
    return E, dif, spe, counts, stats


def row_in_specular_cone(rig, row, P, R, n, tol=1e-3):
    inside = C.c_int32()
    _call("cl_probe_row_in_specular_cone", C.byref(rig), int(row), ptr(_vec(P, "P")),
          ptr(_vec(R, "R")), float(n), float(tol), C.byref(inside))
    return bool(inside.value)


def specular_row_range(rig, P, R, n, tol=1e-3):
    out, any_ = np.zeros(2), C.c_int32()
    _call("cl_probe_specular_row_range", C.byref(rig), ptr(_vec(P, "P")), ptr(_vec(R, "R")),
          float(n), float(tol), ptr(out), C.byref(any_))
    return (float(out[0]), float(out[1])) if any_.value else None


def specular_stage(rig, P, N, R, n, tol, methods, row_test, stats):
    """cl_probe_specular_stage: (thread CPU seconds, per-point sums, (point, row) pairs)."""
    out = np.zeros(len(P))
    visited, sec = C.c_int64(0), C.c_double(0.0)
    _call("cl_probe_specular_stage", C.byref(rig), len(P), ptr(P), ptr(N), ptr(R), float(n),
          float(tol), int(methods), int(row_test), ptr(out), C.byref(stats), C.byref(visited),
          C.byref(sec))
    return sec.value, out, int(visited.value)


def shadow_candidates(scene, rig, P, N, max_cand):
    out = np.zeros(max(int(max_cand), 1), np.int32)
    n = C.c_int32()
    _call("cl_probe_shadow_candidates", scene, C.byref(rig), ptr(_vec(P, "P")),
          ptr(_vec(N, "N")), ptr(out, _I32), int(max_cand), C.byref(n))
    return out[:n.value].copy()


def line_visible(scene, rig, row, P, N, dy=0.0, dz=0.0, self_patch=-1, tol=1e-4,
                 candidates=None, max_iv=256, method=SHADOW_METHODS["pencil"]):
    """(intervals, Bezier-clipping nodes visited); method: a value of SHADOW_METHODS."""
    buf = np.zeros(2 * max(int(max_iv), 0))
    cand = None if candidates is None else i32(candidates)
    n, nodes = C.c_int32(), C.c_int64(0)
    _call("cl_probe_line_visible", scene, C.byref(rig), int(row), float(dy), float(dz),
          ptr(_vec(P, "P")), ptr(_vec(N, "N")), int(self_patch), float(tol), ptr(cand, _I32),
          0 if cand is None else len(cand), ptr(buf), int(max_iv), C.byref(n), C.byref(nodes),
          int(method))
    return _pairs(buf, n.value), int(nodes.value)


def pair_visible(scene, rig, row, P, N, t, self_patch=-1, tol=1e-4, max_iv=256, reuse=True):
    """The intervals of the lines at offsets t across the row's width (penumbra_span's), taken
    in turn as cl_shade takes a (point, row) pair's lines with the pencil method (reuse False:
    each line examines every sub-patch afresh, the reference of the lines' reuse)."""
    t = f64(t).reshape(-1)
    buf = np.zeros(2 * max(int(max_iv), 0) * max(len(t), 1))
    n = np.zeros(max(len(t), 1), np.int32)
    _call("cl_probe_pair_visible", scene, C.byref(rig), int(row), ptr(_vec(P, "P")),
          ptr(_vec(N, "N")), int(self_patch), float(tol), ptr(t), len(t), int(bool(reuse)),
          ptr(buf), int(max_iv), ptr(n, _I32))
    return [_pairs(buf[2 * int(max_iv) * k:], n[k]) for k in range(len(t))]


def penumbra_span(rig, row, P, N):
    """(seen, u, t): seen False when all of the width is behind P's tangent plane."""
    u, t, seen = np.zeros(2), np.zeros(2), C.c_int32()
    _call("cl_probe_penumbra_span", C.byref(rig), int(row), ptr(_vec(P, "P")),
          ptr(_vec(N, "N")), ptr(u), ptr(t), C.byref(seen))
    return bool(seen.value), u, t


def row_clear(scene, rig, row, P, N, self_patch=-1):
    """cl_probe_row_clear: True when the candidates' boxes, and the bounds of P's own patch
    self_patch about P, show that every line across the row's width P sees sees every tube
    whole."""
    clear = C.c_int32()
    _call("cl_probe_row_clear", scene, C.byref(rig), int(row), ptr(_vec(P, "P")),
          ptr(_vec(N, "N")), int(self_patch), C.byref(clear))
    return bool(clear.value)


def penumbra_mean(light, t, panels, tol, scale):
    """cl_probe_penumbra_mean of light(t) -> (a, b) (or an int < 0: an error status, returned
    by the mean); returns the mean (2,)."""
    def cb(ctx, x, out):
        v = light(x)
        if isinstance(v, int):
            return v
        out[0], out[1] = v
        return CL_OK

    fn = LINE_LIGHT(cb)
    out = np.zeros(2)
    _call("cl_probe_penumbra_mean", fn, None, ptr(f64(t)), int(panels), float(tol),
          ptr(f64(scale)), ptr(out))
    return out


def bez_eval(cp, u, v, derivatives=False):
    """The point (and dP/du, dP/dv) of the rational patch cp (du+1, dv+1, 4) at (u, v)."""
    flat = f64(cp).reshape(-1)
    P, Pu, Pv = np.zeros(3), np.zeros(3), np.zeros(3)
    _call("cl_probe_bez_eval", ptr(flat), cp.shape[0] - 1, cp.shape[1] - 1, float(u), float(v),
          ptr(P), ptr(Pu) if derivatives else None, ptr(Pv) if derivatives else None)
    return (P, Pu, Pv) if derivatives else P


def bez_normal(cp, u, v):
    flat = f64(cp).reshape(-1)
    N = np.zeros(3)
    _call("cl_probe_bez_normal", ptr(flat), cp.shape[0] - 1, cp.shape[1] - 1, float(u),
          float(v), ptr(N))
    return N


def bez_sub_patch(cp, u0, u1, v0, v1, out):
    """The sub-patch over [u0, u1] x [v0, v1] of cp (contiguous float64) into out (may be cp)."""
    _call("cl_probe_bez_sub_patch", ptr(cp.reshape(-1)), cp.shape[0] - 1, cp.shape[1] - 1,
          float(u0), float(u1), float(v0), float(v1), ptr(out.reshape(-1)))


def scene_in_trim(scene, patch, u, v, by_occluders=False):
    """Is patch-local (u, v) on its face: by the whole loops, or as the shadow stage's occluder
    hierarchy tells it (by_occluders: its leaves' trim grids)."""
    inside = C.c_int32()
    _call("cl_probe_scene_in_trim", scene, int(patch), float(u), float(v), int(by_occluders),
          C.byref(inside))
    return bool(inside.value)
