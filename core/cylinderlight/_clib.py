"""ctypes binding of the C library (core/clib/cylinderlight.h): structures and the loaded library.

One binary serves every FreeCAD Python (no Python.h). The library path is
``core/cylinderlight/lib/libcylinderlight.so`` (built by ``make lib``) unless the environment variable
``CYLINDERLIGHT_LIB`` names another build (the sanitizer build in the tests).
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

_D = C.POINTER(C.c_double)
_I32 = C.POINTER(C.c_int32)
_U8 = C.POINTER(C.c_uint8)
_I64 = C.POINTER(C.c_int64)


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
        "rows_refined")]


class RowGroups(C.Structure):
    _fields_ = [("ngroups", C.c_int32), ("nrows", C.c_int32), ("group", C.POINTER(C.c_int32)),
                ("mask", C.POINTER(C.c_uint8)), ("E", C.POINTER(C.c_double)),
                ("S", C.POINTER(C.c_double))]


class CLibError(RuntimeError):
    """An error code returned by the C library, with its message."""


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
    err = (C.c_char_p, C.c_int)
    proto = {
        "cl_version": (C.c_char_p, ()),
        "cl_scene_create": (C.c_int, (C.POINTER(SceneDesc), C.POINTER(C.c_void_p)) + err),
        "cl_scene_release": (None, (C.c_void_p,)),
        "cl_visibility": (C.c_int, (C.c_void_p, C.POINTER(Camera), C.POINTER(VisibilitySettings),
                                    C.POINTER(Hits), C.POINTER(Progress)) + err),
        "cl_row_illuminance": (C.c_double, (C.POINTER(Rig), C.c_int32, _D, _D, _D, C.c_int32,
                                            C.c_int32, C.c_double)),
        "cl_row_specular": (C.c_double, (C.POINTER(Rig), C.c_int32, _D, _D, _D, C.c_double,
                                         C.c_int32, _D, C.c_int32, C.c_double)),
        "cl_row_visible": (C.c_int32, (C.c_void_p, C.POINTER(Rig), C.c_int32, _D, _D, C.c_int32,
                                       C.c_double, _D, C.c_int32)),
        "cl_line_visible_method": (C.c_int32, (C.c_void_p, C.POINTER(Rig), C.c_int32, C.c_double,
                                               C.c_double, _D, _D, C.c_int32, C.c_double, _I32,
                                               C.c_int32, _D, C.c_int32, C.POINTER(C.c_int64),
                                               C.c_int32)),
        "cl_shade": (C.c_int, (C.c_void_p, C.POINTER(Rig), C.c_int32, C.POINTER(Material),
                               C.c_int32, C.c_int64, _D, _D, _D, _I32, _I32,
                               C.POINTER(ShadeSettings), _D, _D, _D, C.POINTER(RowGroups),
                               C.POINTER(ShadeStats),
                               C.POINTER(Progress)) + err),
        "cl_coherence_judge": (C.c_int, (C.POINTER(C.c_float), C.c_int32, C.c_int32, C.c_int32,
                                         C.c_int32, _I32, C.c_int32, C.c_int32, _D, C.c_double,
                                         _D, C.c_int64, _I32, _U8, _U8, _D, _U8, C.c_int32)
                               + err),
        "cl_coherence_sum": (C.c_int, (C.POINTER(C.c_float), C.c_int64, C.c_int32, C.c_int32, _D)
                             + err),
        "cl_coherence_fill": (C.c_int, (C.POINTER(C.c_float), C.c_int32, C.c_int32, C.c_int32,
                                        C.c_int32, _U8, _U8, C.c_int64, _I32, _U8, _I64)
                              + err),
        "cl_point_light_visible": (C.c_int, (C.c_void_p, C.c_int64, _D, _D, _I32, _D, C.c_int32,
                                             _D, C.POINTER(Progress)) + err),
    }
    for name, (res, args) in proto.items():
        fn = getattr(h, name, None)
        if fn is None:  # a module not built yet: calls to it fail clearly
            continue
        fn.restype = res
        fn.argtypes = list(args)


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


def check(rc, errbuf, what):
    """Raise CLibError (or Cancelled) for a negative return code."""
    if rc == CL_ERR_CANCELLED:
        raise Cancelled(f"{what}: cancelled")
    if rc < 0:
        msg = errbuf.value.decode("utf-8", "replace") if errbuf is not None else ""
        raise CLibError(f"{what}: {msg or 'error code %d' % rc}")
    return rc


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
