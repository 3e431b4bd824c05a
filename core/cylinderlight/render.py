"""Rendering a scene: plan the work the scene needs, find the visible points (scanline Bezier
clipping, C), shade them (shadows, diffuse, specular, C), combine the samples into pixels.

The result is channels (float arrays), not a picture: see SCENE_FORMAT's output channels. The
report says how long each stage took, how much work was done, and what was left out.
"""
import time

import numpy as np

from . import _clib, film, imageio, tunnel
from .clscene import CScene
from .lamps import rig_array
from .memory import BYTES_PER_GROUP, BYTES_PER_SAMPLE, check_memory, check_work
from .scene import SceneError
from .settings import RenderSettings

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
    return _clib.material_array([(m.diffuse, m.specular, m.exponent, m.normalised)
                                 for m in scene.materials])


ROW_GROUPS = 16  # at most this many groups of rows kept apart by image-space coherence (memory)


def _settings(scene, settings):
    """The render settings to shade with: `settings` (a RenderSettings), or the scene's with the
    caller's overrides (a dict of render keys, checked as a scene file's)."""
    if isinstance(settings, RenderSettings):
        return settings
    return scene.render.replace(**settings) if settings else scene.render


def _shade_settings(scene, s):
    """The C library's shading settings of the render settings s."""
    return _clib.ShadeSettings(
        shadows=int(s["shadows"] and scene.patches.n > 0),
        specular=int(scene.needs_specular), threads=int(s["threads"]),
        diffuse_model=_clib.DIFFUSE_STRIP if s["diffuse_model"] == "strip"
        else _clib.DIFFUSE_CYLINDER, tol=float(s["tolerance"]),
        penumbra_lines=int(s["penumbra_lines"]),
        shadow_method=_clib.SHADOW_METHODS[s["shadow_method"]])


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
    set_ = _shade_settings(scene, s)
    stats = _clib.shade(cscene.handle if cscene else None, rig_array(scene.rigs), len(scene.rigs),
                        materials_array(scene), len(scene.materials), P, N, V, mat, self_patch,
                        set_, E, dif, spe, groups, on_progress, cancel_event)
    return E, dif, spe, stats


def shade_points(cscene, scene, P, N, V=None, mat=None, self_patch=None, settings=None,
                 want_radiance=True, on_progress=None, cancel_event=None):
    """Illuminance (lux) and diffuse/specular radiance at points P with normals N (C, threads).

    Returns (E, diffuse (n,3) or None, specular (n,3) or None, stats dict)."""
    E, dif, spe, stats = _cl_shade(cscene, scene, P, N, V, mat, self_patch, settings,
                                   want_radiance, None, on_progress, cancel_event)
    if scene.point_lights:
        Ep = _point_light_illuminance(cscene, scene, P, N, self_patch, settings, cancel_event)
        if dif is not None and mat is not None:
            dif = dif + _material_table(scene)[0][np.asarray(mat)] / np.pi * Ep[:, None]
        E = E + Ep
    return E, dif, spe, stats


def _point_light_illuminance(cscene, scene, P, N, self_patch, settings, cancel_event=None):
    """The point lights' illuminance at P (shadowed by the patches, when shadows are on)."""
    from .lamps import point_light_illuminance
    from .shadows import point_light_visible

    s = _settings(scene, settings)
    visible = None
    if s["shadows"] and cscene is not None and scene.patches.n > 0:
        def visible(L):
            return point_light_visible(cscene, P, N, L, self_patch, s["threads"],
                                       cancel_event=cancel_event)
    return point_light_illuminance(P, N, scene.point_lights, visible=visible)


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


def image_group_limit(settings):
    """At most how many groups of rows image-space coherence keeps apart in a render (row_groups):
    with shadows ROW_GROUPS, as each row has its own shadow edges; without them one, as the
    unshadowed rows are cheap to shade and change at few places (their horizons and highlights),
    so that keeping them apart costs more in the error test, the fill and memory (a value per
    group and sample) than the rows it leaves unshaded save (bench/bench_render.py --no-shadows)."""
    return ROW_GROUPS if settings["shadows"] else 1


def shade_row_groups(cscene, scene, P, N, V, mat, self_patch, settings, group, ngroups, mask,
                     on_progress=None, cancel_event=None, other_E=None):
    """Each group's illuminance (n, ngroups) and specular lobe integral per unit k0 (n, ngroups)
    at the points, shaded only where mask (n, ngroups) is set (0 elsewhere); point lights not
    included. other_E (n,): the illuminance of the groups not shaded at each point (known to the
    caller), weighed with the shaded rows' light as the light at P. Returns (E, S, stats)."""
    n = len(P)
    gE, gS = np.zeros((n, ngroups)), np.zeros((n, ngroups))
    m8 = np.ascontiguousarray(mask, dtype=np.uint8)
    other = None if other_E is None else _clib.f64(np.broadcast_to(other_E, (n,)))
    groups = _clib.row_groups(group, ngroups, m8, gE, gS, other)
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


def shade_samples(cscene, scene, hits, ccam, settings, aa, on_progress=None, cancel_event=None):
    """Shade the samples of an image (aa x aa a pixel), exactly or, where image-space coherence
    allows it within the tolerance, by interpolation (cl_shade_image; render.coherence_cell), and
    combine them into pixels. Each group of lamp rows is interpolated on its own: a row's light
    is smooth except along its own shadow and highlight edges, so only the rows with an edge in a
    cell are shaded again there. The point lights' illuminance is found first and added to the
    rows' light in C, which computes the radiance once.

    Returns per pixel (h, w): E (the mean lux of the samples that see a surface, NaN where none
    does), diffuse (h, w, 3), specular (h, w, 3) (mean radiance), the shading stats and the
    coherence counts."""
    patch = hits["patch"]
    hit = patch >= 0
    group, ngroups = row_groups(scene.rigs, image_group_limit(settings))
    extra = None
    if scene.point_lights:
        extra = np.zeros(patch.shape)
        extra[hit] = _point_light_illuminance(cscene, scene, hits["position"][hit],
                                              hits["normal"][hit], patch[hit], settings,
                                              cancel_event)
    E, dif, spe, counts, stats = _clib.shade_image(
        cscene.handle, rig_array(scene.rigs), len(scene.rigs), materials_array(scene),
        len(scene.materials), ccam, patch, hits["position"], hits["normal"], aa,
        scene.patches.material, surface_key(scene.patches), extra,
        _shade_settings(scene, settings), group, ngroups, settings["coherence_cell"],
        on_progress, cancel_event)
    return E, dif, spe, stats.as_dict(), counts.as_dict()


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


def render(scene, width=None, height=None, antialias=None, tolerance=None, camera=None,
           shadows=None, coherence_cell=None, max_work=None, on_progress=None,
           cancel_event=None):
    """Render `scene` (a cylinderlight.scene.Scene); returns a RenderResult.

    Overrides: width/height/antialias/tolerance/shadows/coherence_cell/max_work, camera (a
    scene-format camera dict in the scene's units). on_progress(stage, done, total) is called
    from the calling thread; setting cancel_event stops the work soon (raises
    cylinderlight._clib.Cancelled)."""
    from . import camera as cammod
    from . import visibility

    watch = Stopwatch()
    if camera is None and scene.camera is None:
        raise SceneError("camera is missing: render needs a camera")
    scene = scene.overridden(camera, width, height, antialias=antialias, tolerance=tolerance,
                             shadows=shadows, coherence_cell=coherence_cell, max_work=max_work)
    settings, cam = scene.render, scene.camera
    aa = int(settings["antialias"])
    if cam["width"] * cam["height"] * aa * aa > 2 ** 28:
        raise SceneError(f"{cam['width']} x {cam['height']} pixels at antialias {aa} are "
                         f"{cam['width'] * cam['height'] * aa * aa} samples, more than 2^28 "
                         "(camera.width, camera.height, render.antialias)")
    samples = cam["width"] * cam["height"] * aa * aa
    work = (f"{cam['width']} x {cam['height']} pixels at antialias {aa} (camera.width, "
            "camera.height, render.antialias)")
    limit = image_group_limit(settings)
    groups = limit if scene.tunnels else row_groups(scene.rigs, limit)[1]
    cs = _shade_settings(scene, settings)
    if not cs.shadows and cs.specular:  # cl_shade_image refines each group's terms apart
        groups *= 2
    check_memory(cam["width"] * cam["height"] * aa * aa *
                 (BYTES_PER_SAMPLE + BYTES_PER_GROUP * groups),
                  f"a render of {cam['width']} x {cam['height']} pixels at antialias {aa} "
                  f"(camera.width, camera.height, render.antialias)")
    estimate = check_work(samples, scene.rigs, work, settings)  # a budget: after the memory

    def stage_progress(stage):
        return (lambda d, t: on_progress(stage, d, t)) if on_progress else None

    cscene = watch.run("prepare", CScene, scene.patches)
    ccam = cammod.camera_from_scene(cam)
    vis_stats = {}
    hits = watch.run("visibility", visibility.trace, cscene, ccam, aa=aa,
                     threads=settings["threads"], on_progress=stage_progress("visibility"),
                     cancel_event=cancel_event, stats=vis_stats, derivatives=False)
    # the lamp entries {"fit": "tunnel"} become rigs fitted to this view (tunnel.py)
    scene, fits = watch.run("fit", tunnel.resolve, scene, hits, cam)
    if fits:  # with the fitted rigs' rows too
        estimate = check_work(samples, scene.rigs, work, settings)
    patch = hits["patch"]
    hit = patch >= 0
    E, dif, spe, stats, coherent = watch.run(
        "shading", shade_samples, cscene, scene, hits, ccam, settings, aa,
        on_progress=stage_progress("shading"), cancel_event=cancel_event)

    channels = watch.run("combine", film.channels, scene, cam, aa, hits, E, dif, spe)
    warnings = list(scene.warnings)
    if scene.patches.n and not hit.any():
        warnings.append(f"no sample sees a surface: the camera sees none of the "
                        f"{scene.patches.n} patches (camera.eye, camera.target, camera.fov_y_deg)")
    lit = film.box(hit.astype(np.float64), aa) > 0  # illuminance is NaN on the other pixels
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
        "work": {"estimate_s": round(estimate, 3), "max_work": settings["max_work"]},
        "left_out": left_out(scene, settings, stats, int(patch.size - hit.sum())),
        "visibility_stats": vis_stats,
        "shading_stats": stats,
        "coherence": coherent,
        "warnings": warnings,
        "library": _clib.version(),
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
