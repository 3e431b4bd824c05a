"""Rendering a scene: plan the work the scene needs, find the visible points (scanline Bezier
clipping, C), shade them (shadows, diffuse, specular, C), combine the samples into pixels.

The result is channels (float arrays), not a picture: see SCENE_FORMAT's output channels. The
report says how long each stage took, how much work was done, and what was left out.
"""
import ctypes as C
import time

import numpy as np

from . import _clib, coherence, imageio, reflection, tunnel
from .clscene import CScene
from .lamps import rig_array
from .scene import SceneError, setting

STAGES = ("prepare", "visibility", "fit", "shading", "combine")


class Stopwatch:
    """Wall time per stage, for the report's time_s."""

    def __init__(self):
        self.times = {}
        self.t0 = time.perf_counter()

    def run(self, stage, fn, *args, **kw):
        t = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            self.times[stage] = self.times.get(stage, 0.0) + time.perf_counter() - t

    def report(self):
        out = {k: round(v, 6) for k, v in self.times.items()}
        out["total"] = round(time.perf_counter() - self.t0, 6)
        return out


def materials_array(scene):
    arr = (_clib.Material * max(1, len(scene.materials)))()
    for i, m in enumerate(scene.materials):
        arr[i].diffuse[:] = list(m.diffuse)
        arr[i].specular[:] = list(m.specular)
        arr[i].exponent = m.exponent
        arr[i].normalised = int(m.normalised)
    return arr


ROW_GROUPS = 16  # at most this many groups of rows kept apart by image-space coherence (memory)


def _settings(scene, settings):
    """The scene's render settings with the caller's overrides."""
    s = dict(scene.render)
    s.update(settings or {})
    return s


def _cl_shade(cscene, scene, P, N, V, mat, self_patch, settings, want_radiance, groups,
              on_progress, cancel_event):
    """cl_shade on the points: (E, diffuse, specular, stats); groups (a _clib.RowGroups) receives
    each group's light when given."""
    s = _settings(scene, settings)
    n = len(P)
    P, N = _clib.f64(P), _clib.f64(N)
    V = None if V is None else _clib.f64(V)
    mat = None if mat is None else _clib.i32(mat)
    self_patch = None if self_patch is None else _clib.i32(self_patch)
    E = np.zeros(n)
    dif = np.zeros((n, 3)) if want_radiance else None
    spe = np.zeros((n, 3)) if want_radiance else None
    set_ = _clib.ShadeSettings(
        shadows=int(s["shadows"] and scene.patches.n > 0),
        specular=int(scene.needs_specular), threads=int(s["threads"]),
        diffuse_model=_clib.DIFFUSE_STRIP if s["diffuse_model"] == "strip"
        else _clib.DIFFUSE_CYLINDER, tol=float(s["tolerance"]),
        penumbra_lines=int(s["penumbra_lines"]),
        shadow_method=_clib.SHADOW_METHODS[s["shadow_method"]])
    stats = _clib.ShadeStats()
    progress = _clib.Progress()
    err = C.create_string_buffer(512)
    rigs = rig_array(scene.rigs)
    mats = materials_array(scene)
    lib = _clib.lib()
    rc = _clib.run_long(
        lambda: lib.cl_shade(cscene.handle if cscene else None, rigs, len(scene.rigs), mats,
                             len(scene.materials), n, _clib.ptr(P), _clib.ptr(N), _clib.ptr(V),
                             _clib.ptr(mat, _clib._I32), _clib.ptr(self_patch, _clib._I32),
                             C.byref(set_), _clib.ptr(E), _clib.ptr(dif), _clib.ptr(spe),
                             None if groups is None else C.byref(groups),
                             C.byref(stats), C.byref(progress), err, len(err)),
        progress, on_progress, cancel_event)
    _clib.check(rc, err, "shading")
    return E, dif, spe, stats.as_dict()


def shade_points(cscene, scene, P, N, V=None, mat=None, self_patch=None, settings=None,
                 want_radiance=True, on_progress=None, cancel_event=None):
    """Illuminance (lux) and diffuse/specular radiance at points P with normals N (C, threads).

    Returns (E, diffuse (n,3) or None, specular (n,3) or None, stats dict)."""
    E, dif, spe, stats = _cl_shade(cscene, scene, P, N, V, mat, self_patch, settings,
                                   want_radiance, None, on_progress, cancel_event)
    if scene.point_lights:
        E, dif = _add_point_lights(cscene, scene, P, N, mat, self_patch, settings, E, dif,
                                   cancel_event)
    return E, dif, spe, stats


def _add_point_lights(cscene, scene, P, N, mat, self_patch, settings, E, dif, cancel_event=None):
    """The point lights' illuminance (shadowed by the patches, when shadows are on) and its
    diffuse radiance added."""
    from .lamps import point_light_illuminance
    from .shadows import point_light_visible

    s = _settings(scene, settings)
    visible = None
    if s["shadows"] and cscene is not None and scene.patches.n > 0:
        def visible(L):
            return point_light_visible(cscene, P, N, L, self_patch, s["threads"],
                                       cancel_event=cancel_event)
    Ep = point_light_illuminance(P, N, scene.point_lights, visible=visible)
    if dif is not None and mat is not None:
        rho = _material_table(scene)[0]
        dif = dif + rho[np.asarray(mat)] / np.pi * Ep[:, None]
    return E + Ep, dif


def _material_table(scene):
    """rho and k0 per material index, with a last row of zeros for index -1 (no material)."""
    rho = np.array([m.diffuse for m in scene.materials] + [[0.0, 0.0, 0.0]], float)
    ks = np.array([m.specular for m in scene.materials] + [[0.0, 0.0, 0.0]], float)
    return rho, ks


def row_groups(rigs, limit=ROW_GROUPS):
    """The group of every row of every rig (rig after rig) and the number of groups: each row its
    own group when there are at most `limit`, else neighbouring rows together."""
    nrows = sum(r.nrows for r in rigs)
    ngroups = max(1, min(nrows, limit))
    return _clib.i32(np.arange(nrows) * ngroups // max(nrows, 1)), ngroups


def shade_row_groups(cscene, scene, P, N, V, mat, self_patch, settings, group, ngroups, mask,
                     on_progress=None, cancel_event=None):
    """Each group's illuminance (n, ngroups) and specular lobe integral per unit k0 (n, ngroups)
    at the points, shaded only where mask (n, ngroups) is set (0 elsewhere); point lights not
    included. Returns (E, S, stats)."""
    n = len(P)
    gE, gS = np.zeros((n, ngroups)), np.zeros((n, ngroups))
    m8 = np.ascontiguousarray(mask, dtype=np.uint8)
    groups = _clib.RowGroups(ngroups=ngroups, nrows=len(group),
                             group=_clib.ptr(group, _clib._I32), mask=_clib.ptr(m8, _clib._U8),
                             E=_clib.ptr(gE), S=_clib.ptr(gS))
    _, _, _, stats = _cl_shade(cscene, scene, P, N, V, mat, self_patch, settings, False, groups,
                               on_progress, cancel_event)
    return gE, gS, stats


def surface_key(patches):
    """One id per surface the image must not be smoothed across: a face of a CAD model (its
    Bezier patches join smoothly inside it), or a patch of a Bezier model (its seams are what a
    surfacer inspects)."""
    _, key = np.unique(np.stack([patches.object_index, patches.surface_face], axis=1), axis=0,
                       return_inverse=True)
    return key.reshape(-1).astype(np.int64)


def surface_image(patches, patch):
    """surface_key of every sample of a visibility pass's patch ids (-1 where no surface)."""
    hit = patch >= 0
    key = np.full(patch.shape, -1, np.int64)
    key[hit] = surface_key(patches)[patch[hit]]
    return key


def shade_samples(cscene, scene, hits, ccam, settings, on_progress=None, cancel_event=None):
    """Shade the visible samples of an image, exactly or, where image-space coherence allows it
    within the tolerance, by interpolation (coherence.py; render.coherence_cell). Each group of
    lamp rows is interpolated on its own: a row's light is smooth except along its own shadow and
    highlight edges, so only the rows with an edge in a cell are shaded again there.

    Returns per hit sample (in the order of hits["patch"] >= 0): E, diffuse (n,3), specular (n,3),
    the summed shading stats and the coherence counts."""
    patch = hits["patch"]
    hit = patch >= 0
    key = surface_image(scene.patches, patch)
    group, ngroups = row_groups(scene.rigs)
    rho, ks = _material_table(scene)
    # per material: radiance per lux (diffuse) and per unit lobe integral (specular), R+G+B
    per_lux, per_lobe = rho.sum(axis=1) / np.pi, ks.sum(axis=1)
    material = scene.patches.material
    total = {}

    def shade(iy, ix, mask, report):
        P = hits["position"][iy, ix]
        if ccam.ortho:  # parallel rays: one view direction
            V = np.tile(-np.array(ccam.forward[:]), (len(P), 1))
        else:
            V = np.array(ccam.eye[:])[None, :] - P
            V /= np.linalg.norm(V, axis=1, keepdims=True)
        p = patch[iy, ix]
        gE, gS, st = shade_row_groups(cscene, scene, P, hits["normal"][iy, ix], V, material[p],
                                      p, settings, group, ngroups, mask, report, cancel_event)
        for k, v in st.items():
            total[k] = total.get(k, 0) + v
        return np.stack([gE, gS], axis=2)

    # what the error test watches, per group: the illuminance and the radiance (diffuse +
    # specular, summed over the colour channels), per material
    at = material[np.maximum(patch, 0)]
    measure = (np.where(hit & (at >= 0), at, len(per_lux) - 1),  # -1: the last row, no material
               np.stack([np.stack([np.ones_like(per_lux), np.zeros_like(per_lux)], axis=1),
                         np.stack([per_lux, per_lobe], axis=1)], axis=1))
    vals, counts = coherence.refine(key, shade, ngroups, 2, settings["tolerance"],
                                    settings["coherence_cell"], measure, on_progress,
                                    cancel_event, settings["threads"])
    if not total:
        total = {k: 0 for k in _clib.ShadeStats().as_dict()}
    v = coherence.sum_groups(vals)[hit]
    m = material[patch[hit]]
    E = v[:, 0]
    dif = rho[m] / np.pi * E[:, None]
    spe = ks[m] * v[:, 1:2]
    if scene.point_lights:
        E, dif = _add_point_lights(cscene, scene, hits["position"][hit], hits["normal"][hit], m,
                                   patch[hit], settings, E, dif, cancel_event)
    return E, dif, spe, total, counts


class RenderResult:
    """Channels (float32 (H, W) arrays named as in the EXR) and the report."""

    def __init__(self, channels, report):
        self.channels = channels
        self.report = report

    def radiance(self):
        return np.stack([self.channels[c] for c in "RGB"], axis=-1)

    def save(self, exr_path, png_path=None, report_path=None, ev=None):
        """Write the EXR (every channel, the PNG's exposure in its header), the PNG tone-mapped at
        exposure ev (EV at ISO 100; None: automatic) and the JSON report, each whole or not at
        all."""
        imageio.save_render(exr_path, png_path, self.channels, ev)
        if report_path:
            imageio.write_json(report_path, self.report)


def _box(a, aa):
    """Mean over each pixel's aa x aa samples (the box filter of the multi-scanning), as the sum
    of aa x aa strided views (a few times faster than a mean over two strided axes)."""
    out = a[0::aa, 0::aa].astype(np.float64)
    for i in range(aa):
        for j in range(aa):
            if i or j:
                out += a[i::aa, j::aa]
    return out / (aa * aa)


def _centre(a, aa):
    """The sample nearest the pixel centre (geometric channels are not averaged)."""
    return a[aa // 2::aa, aa // 2::aa]


# Memory per sample of a render: the visible-surface hits, the key, the combine's arrays, and per
# group of rows coherence's two channels (float32) and two flags. The peak resident size over the
# start's (`.venv/bin/python bench/bench_memory.py`) is 268-277 B per sample with 1 or 4 groups
# and 322-340 B with 12 (the three scenes at 1280 x 960, antialias 2): about 220 + 10 per group,
# 276 at least. The estimate is 12-25 % above that. A grid point (its position, normal, light and
# its number in the output) takes 93 B (office's workplane from 300 x 300 to 600 x 600, the same
# script; 93-95 B from 250 x 250 to 1000 x 1000 with and without its objects); taken as 150.
BYTES_PER_SAMPLE, BYTES_PER_GROUP, BYTES_PER_GRID_POINT = 300, 10, 150


def available_memory():
    """Bytes of memory available for new work (Linux's MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(need, what):
    """Refuse, before any work, what would need more memory (bytes) than is available: the
    system would kill the process, FreeCAD with it, instead of raising an error."""
    free = available_memory()
    if free is not None and need > free:
        raise SceneError(f"{what} needs about {need / 2 ** 30:.1f} GiB of memory, more than the "
                         f"{free / 2 ** 30:.1f} GiB available: lower them")


# The (point, row) pairs a render or a grid may shade exactly at the most: every point for every
# row of tubes. Coherence shades a tenth to a sixth of them on the shared scenes (README), at 12-60
# us of one core per pair (teapot 32 x 24: 80 k pairs/s on the 2 cores), so above this a run takes
# hours to days: refused before any work, naming the keys, rather than left to run.
MAX_ROW_PAIRS = 2 ** 32


def check_work(points, rigs, what):
    """Refuse `points` to shade under `rigs` beyond MAX_ROW_PAIRS (point, row) pairs."""
    rows = [r.nrows for r in rigs]
    if points * sum(rows) > MAX_ROW_PAIRS:
        most = int(np.argmax(rows))
        raise SceneError(f"{what} under {sum(rows)} rows of tubes (the most in lamps[{most}].rows"
                         f" or .row_offsets: {rows[most]}) are {points * sum(rows):.3g} (point, "
                         f"row) pairs to shade, more than {MAX_ROW_PAIRS:.3g}: lower them")


def render(scene, width=None, height=None, antialias=None, tolerance=None, camera=None,
           shadows=None, coherence_cell=None, on_progress=None, cancel_event=None):
    """Render `scene` (a cylinderlight.scene.Scene); returns a RenderResult.

    Overrides: width/height/antialias/tolerance/shadows/coherence_cell, camera (a scene-format
    camera dict in the scene's units). on_progress(stage, done, total) is called from the calling
    thread; setting cancel_event stops the work soon (raises cylinderlight._clib.Cancelled)."""
    from . import camera as cammod
    from . import visibility

    watch = Stopwatch()
    settings = dict(scene.render)
    for k, v in (("antialias", antialias), ("tolerance", tolerance),
                 ("coherence_cell", coherence_cell)):
        if v is not None:
            settings[k] = setting("render." + k, v)
    if shadows is not None:
        settings["shadows"] = bool(shadows)
    if camera is not None:
        scene._load_camera(camera)
    scene.check_precision(settings["tolerance"])
    cam = dict(scene.camera) if scene.camera else None
    if cam is None:
        raise SceneError("camera is missing: render needs a camera")
    for k, v in (("width", width), ("height", height)):
        if v is not None:
            cam[k] = int(setting("camera." + k, v))
    aa = int(settings["antialias"])
    if cam["width"] * cam["height"] * aa * aa > 2 ** 28:
        raise SceneError(f"{cam['width']} x {cam['height']} pixels at antialias {aa} are "
                         f"{cam['width'] * cam['height'] * aa * aa} samples, more than 2^28 "
                         "(camera.width, camera.height, render.antialias)")
    samples = cam["width"] * cam["height"] * aa * aa
    work = (f"{cam['width']} x {cam['height']} pixels at antialias {aa} (camera.width, "
            "camera.height, render.antialias)")
    check_work(samples, scene.rigs, work)
    groups = ROW_GROUPS if scene.tunnels else row_groups(scene.rigs)[1]
    check_memory(cam["width"] * cam["height"] * aa * aa *
                 (BYTES_PER_SAMPLE + BYTES_PER_GROUP * groups),
                  f"a render of {cam['width']} x {cam['height']} pixels at antialias {aa} "
                  f"(camera.width, camera.height, render.antialias)")

    def stage_progress(stage):
        return (lambda d, t: on_progress(stage, d, t)) if on_progress else None

    cscene = watch.run("prepare", CScene, scene.patches)
    ccam = cammod.camera_from_scene(cam)
    vis_stats = {}
    hits = watch.run("visibility", visibility.trace, cscene, ccam, aa=aa,
                     threads=settings["threads"], on_progress=stage_progress("visibility"),
                     cancel_event=cancel_event, stats=vis_stats)
    # the lamp entries {"fit": "tunnel"} become rigs fitted to this view (tunnel.py)
    scene, fits = watch.run("fit", tunnel.resolve, scene, hits, cam)
    if fits:  # with the fitted rigs' rows too
        check_work(samples, scene.rigs, work)
    patch = hits["patch"]
    hit = patch >= 0
    E, dif, spe, stats, coherent = watch.run(
        "shading", shade_samples, cscene, scene, hits, ccam, settings,
        on_progress=stage_progress("shading"), cancel_event=cancel_event)

    def combine():
        hs, ws = patch.shape
        full = {}
        for name, vals, k in (("diffuse", dif, 3), ("specular", spe, 3)):
            a = np.zeros((hs, ws, k))
            a[hit] = vals
            full[name] = _box(a, aa)
        e = np.zeros((hs, ws))
        e[hit] = E
        nhit = _box(hit.astype(np.float64), aa)
        with np.errstate(invalid="ignore", divide="ignore"):
            lux = np.where(nhit > 0, _box(e, aa) / nhit, np.nan)
        rad = full["diffuse"] + full["specular"]
        ch = {}
        for i, c in enumerate("RGB"):
            ch[c] = rad[..., i]
            ch["diffuse." + c] = full["diffuse"][..., i]
            ch["specular." + c] = full["specular"][..., i]
        ch["illuminance.Y"] = lux
        cp = _centre(patch, aa)
        ch["depth.Z"] = np.where(cp >= 0, _centre(hits["depth"], aa) / scene.unit_m, np.inf)
        nrm = _centre(hits["normal"], aa)
        uv = _centre(hits["uv"], aa)
        for i, c in enumerate("XYZ"):
            ch["normal." + c] = np.where(cp >= 0, nrm[..., i], 0.0)
        ch["patch.id"] = cp.astype(np.float64)
        ch["uv.U"] = np.where(cp >= 0, uv[..., 0], 0.0)
        ch["uv.V"] = np.where(cp >= 0, uv[..., 1], 0.0)
        ch["stripe.S"] = reflection.stripe_samples(scene.rigs, cam, _centre(hits["position"], aa),
                                                   nrm)[0]
        return {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in ch.items()}

    channels = watch.run("combine", combine)
    warnings = list(scene.warnings)
    if scene.patches.n and not hit.any():
        warnings.append(f"no sample sees a surface: the camera sees none of the "
                        f"{scene.patches.n} patches (camera.eye, camera.target, camera.fov_y_deg)")
    lit = _box(hit.astype(np.float64), aa) > 0  # illuminance is NaN on the other pixels
    bad = int(sum(np.count_nonzero(~np.isfinite(channels[c])) for c in "RGB") +
              np.count_nonzero(~np.isfinite(channels["illuminance.Y"][lit])))
    if bad:  # the bounds of the loader keep the values finite; this is the last guard
        raise SceneError(f"the render's radiance or illuminance is not finite at {bad} "
                         "pixel values: lower the lamps' luminance or the point lights' "
                         "intensity, or move them away from the surfaces")
    report = {
        "time_s": watch.report(),
        "counts": {"pixels": cam["width"] * cam["height"], "samples": int(patch.size),
                   "samples_hit": int(hit.sum()), "patches": scene.patches.n,
                   "rigs": len(scene.rigs),
                   "tubes": int(sum(r.nrows * r.ntubes for r in scene.rigs)),
                   "point_lights": len(scene.point_lights)},
        "settings": {"width": cam["width"], "height": cam["height"], "antialias": aa,
                     "tolerance": settings["tolerance"], "shadows": settings["shadows"],
                     "specular": settings["specular"], "diffuse_model": settings["diffuse_model"],
                     "threads": settings["threads"],
                     "penumbra_lines": settings["penumbra_lines"],
                     "shadow_method": settings["shadow_method"],
                     "coherence_cell": settings["coherence_cell"]},
        "left_out": left_out(scene, settings, stats, int(patch.size - hit.sum())),
        "visibility_stats": vis_stats,
        "shading_stats": stats,
        "coherence": coherent,
        "warnings": warnings,
        "library": _clib.lib().cl_version().decode(),
    }
    if fits:
        report.update(tunnel.report_entries(fits, scene.unit_m))
    return RenderResult(channels, report)


def left_out(scene, settings, stats, empty_samples):
    """What the renderer did not compute because the scene does not need it, with counts."""
    out = {"empty_samples": empty_samples,
           "rows_behind_tangent_plane_or_rig": stats["rows_behind"],
           "rows_outside_specular_cone": stats["specular_rows_skipped"],
           "rows_wholly_visible_shadow_test_passed": stats["rows_unshadowed"]}
    if not scene.needs_specular:
        out["specular"] = ("no material has a specular term" if settings["specular"]
                           else "disabled by render.specular")
    if not settings["shadows"]:
        out["shadows"] = "disabled by render.shadows"
    elif scene.patches.n == 0:
        out["shadows"] = "no patch can cast a shadow"
    if scene.point_lights and not settings["shadows"]:
        out["point_light_shadows"] = "disabled by render.shadows"
    return out


def grid_illuminance(scene, on_progress=None, cancel_event=None):
    """Illuminance (lux) at every point of every grid of the scene, shadowed by every object."""
    from .illuminance import grid_points, lux_stats

    scene, _ = tunnel.resolve(scene)  # a tunnel fitted to the scene's camera
    sizes = [g["nu"] * g["nv"] for g in scene.grids]
    if sizes:
        i = int(np.argmax(sizes))
        check_memory(sum(sizes) * BYTES_PER_GRID_POINT,
                      f"the grids' {sum(sizes)} points (the largest grids[{i}], "
                      f"{scene.grids[i]['nu']} x {scene.grids[i]['nv']}: grids[{i}].nu, .nv)")
        check_work(sum(sizes), scene.rigs, f"the grids' {sum(sizes)} points")
    cscene = CScene(scene.patches) if scene.patches.n else None
    out = []
    for g in scene.grids:
        pts = grid_points(g)
        N = np.tile(g["normal"], (len(pts), 1))
        E, _, _, _ = shade_points(cscene, scene, pts, N, want_radiance=False,
                                  on_progress=on_progress, cancel_event=cancel_event)
        lux = E.reshape(g["nv"], g["nu"])
        entry = {"name": g["name"], "nu": g["nu"], "nv": g["nv"],
                 "lux": [[float(x) for x in row] for row in lux]}
        entry.update(lux_stats(lux))
        out.append(entry)
    return {"grids": out}
