"""The visible surface point of every sample: the C library's scanline method with Bezier clipping
(``cl_visibility``), exactly on the rational patches (paper sec. 1)."""
import numpy as np

from . import _clib


def trace(cscene, camera, aa=1, threads=0, on_progress=None, cancel_event=None, eps_param=0.0,
          stats=None, derivatives=True):
    """Hidden-surface removal of `cscene` (a CScene) seen by `camera` (a _clib.Camera).

    Returns arrays shaped (height*aa, width*aa[, k]): ``patch`` (int32, -1 where no surface),
    ``uv`` (patch-local parameters), ``depth`` (distance along the ray, +inf where none),
    ``position``, ``normal`` (unit, toward the eye), ``dpdu``, ``dpdv``. Misses hold NaN in the
    vector channels. on_progress(done, total) counts sub-scanlines; setting cancel_event stops the
    work (raises _clib.Cancelled). A dict passed as `stats` receives the pass's counts (pieces,
    pieces_off_face, pieces_on_trim, line_entries, samples, clips, clip_rounds, trim_tests,
    trim_edges, trim_rejects: cl_visibility_stats in cylinderlight.h). derivatives False: without
    ``dpdu`` and ``dpdv`` (a render does not read them: 48 bytes a sample less to write)."""
    aa = int(aa)
    if aa < 1:
        raise ValueError(f"antialias must be >= 1, got {aa}")
    hs, ws = camera.height * aa, camera.width * aa
    out = {"patch": np.empty((hs, ws), np.int32), "uv": np.empty((hs, ws, 2)),
           "depth": np.empty((hs, ws))}
    for name in ("position", "normal") + (("dpdu", "dpdv") if derivatives else ()):
        out[name] = np.empty((hs, ws, 3))
    settings = _clib.VisibilitySettings(aa=aa, threads=int(threads), eps_param=float(eps_param))
    counts = _clib.visibility(cscene.handle, camera, settings, out, stats is not None,
                              on_progress, cancel_event)
    if stats is not None:
        stats.update(counts)
    return out
