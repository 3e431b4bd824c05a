"""The macro API: render FreeCAD shapes or documents under lamp rigs from scripts and freecadcmd.

    import freecad_cylinderlight as cl
    result = cl.render(App.ActiveDocument)            # the document's study, rigs, visible shapes
    result.channels["illuminance.Y"].mean()           # numpy float32 (H, W) arrays
    result.save("/tmp/part.exr")                      # EXR + tone-mapped PNG + JSON report

``render(doc_or_shapes, rig=None, camera=None, settings=None)`` takes
- doc_or_shapes: a document (its first Study, if any, chooses objects, materials, rigs and
  settings), a Study object, a Part.Shape, a document object, a list of shapes/objects, or a file
  path (.FCStd, .step, .iges, .brep);
- rig: None (the study's lamps: a light tunnel fitted to the view, or its rigs; without a study,
  the document's rigs, and without any a tunnel), "tunnel", a LampRig object, a scene-format
  lamp entry in mm (a rig, or a tunnel ``{"fit": "tunnel", ...}``), a rig file (a scene file's
  lamps, a JSON list of rigs or one rig: ``rig_file``), or a list of these;
- camera: None (the study's camera source; headless: fitted to the model), a scene-format camera
  dict in mm, "view" (the active 3D view), "fit", a named view fitted to the model ("iso",
  "front", "back", "left", "right", "top", "bottom") or a view direction [x, y, z] (from the
  model toward the eye);
- settings: dict overriding width, height, antialias, tolerance, shadows, specular,
  coherence_cell, lighting ("Cylinder lamps" / "Point lights"), material (a preset name or
  material dict for every object without an entry in materials) and materials ({object name:
  preset or dict}).
It returns a Result. ``batch(parts, out_dir, ...)`` renders many parts from several views on
Dask worker processes (docs/batch.md), from a jobs file, a list of parts or a document's parts.
``prepare`` does everything but the engine's run (the GUI converts in its main
thread and renders in a worker thread). ``place_lamps`` adds the rigs of the paper's sec. 6.1.
``check_seams`` measures the seams' continuity from the exact reflection lines (SEAMS.json's
content, docs/seams.md) and ``reflection_lines_object`` puts the reflection lines in the document
as a compound of B-spline curves.
"""
import json
import os

import FreeCAD

from cylinderlight.camera import NAMED_VIEWS, view_direction
from cylinderlight.lamps import rig_file
from cylinderlight.settings import LIMITS, SceneError, setting

from . import materials, scenebuild
from .camera import fit_camera, view_camera
from .convert import ConvertError, read_shape
from .rig import is_rig, rig_dict
from .study import find_studies, is_study, material_of, tunnel_entry


class Result:
    """A render's channels ({name: float32 (H, W)}, names as in the EXR), report, camera and
    exposure (EV at ISO 100, cylinderlight.pictures.tone_map: the PNG's, and where the image view
    starts).

    ``objects`` maps patch ids to the objects they came from:
    [{"name", "label", "first", "count", "faces"}], faces: each patch's 0-based index into its
    shape's Faces (the CAD face it is part of)."""

    def __init__(self, channels, report, camera=None, objects=(), exposure_ev=None):
        from cylinderlight.pictures import auto_exposure_ev
        self.channels = channels
        self.report = report
        self.camera = camera
        self.objects = list(objects)
        self.exposure_ev = (auto_exposure_ev(self.radiance()) if exposure_ev is None
                            else float(exposure_ev))

    @property
    def shape(self):
        return self.channels["R"].shape

    def radiance(self):
        import numpy as np
        return np.stack([self.channels[c] for c in "RGB"], axis=-1)

    def image(self, ev=None):
        """The tone-mapped radiance as uint8 (H, W, 3) at exposure ev (default: the result's),
        as the PNG and the image view show it (cylinderlight.pictures.radiance_picture)."""
        from cylinderlight.pictures import radiance_picture
        return radiance_picture(self.channels, self.exposure_ev if ev is None else ev)

    def object_at(self, patch_id):
        """The object entry a patch id belongs to, or None (background)."""
        for o in self.objects:
            if o["first"] <= patch_id < o["first"] + o["count"]:
                return o
        return None

    def face_at(self, patch_id):
        """(object entry, CAD face name such as "Face12" or None) of a patch id; (None, None) on
        the background."""
        o = self.object_at(patch_id)
        if o is None:
            return None, None
        faces = o.get("faces") or ()
        k = patch_id - o["first"]
        return o, (f"Face{faces[k] + 1}" if k < len(faces) and faces[k] >= 0 else None)

    def save(self, path, png=True, report=True):
        """Write the EXR at `path` (its exposure in the header) and, beside it, the PNG at that
        exposure and the JSON report (which also keeps the camera and the patch-to-object map,
        so that Result.load restores them)."""
        from cylinderlight import imageio
        from cylinderlight.outputs import check_image_names
        check_image_names(("Result.save(path)", path))  # the PNG beside it takes its stem
        stem = os.path.splitext(path)[0]
        with imageio.written_together():  # all three, or none if one fails
            imageio.save_render(path, stem + ".png" if png else None, self.channels,
                                self.exposure_ev)
            if report:
                imageio.write_json(stem + ".json", dict(self.report, camera=self.camera,
                                                        objects=self.objects))
        return path

    @staticmethod
    def load(path):
        """A Result from an EXR written by save (the report beside it is optional)."""
        from cylinderlight.imageio import EXPOSURE_ATTRIBUTE, read_exr
        channels, header = read_exr(path, with_header=True)
        report_path = os.path.splitext(path)[0] + ".json"
        report = {}
        if os.path.exists(report_path):
            with open(report_path) as f:
                report = json.load(f)
        return Result(channels, report, report.pop("camera", None), report.pop("objects", ()),
                      header.get(EXPOSURE_ATTRIBUTE))


class Job:
    """A prepared render: the scene dict (shapes already converted) and what it needs to run."""

    def __init__(self, scene, warnings, objects):
        self.scene = scene
        self.warnings = warnings
        self.objects = objects

    def run(self, on_progress=None, cancel_event=None, preview=False):
        """Run the engine (releases the GIL in C: fine in a worker thread); returns a Result.
        preview: at half the width and height and without shadows (a first look at the stripes
        in about a second, where the full render's shadows take a minute)."""
        from cylinderlight.render import render as engine_render
        from cylinderlight.scene import Scene
        d = self.scene
        if preview:
            cam = d["camera"]
            d = dict(d, render=dict(d.get("render", {}), shadows=False),
                     camera=dict(cam, width=max(1, cam["width"] // 2),
                                 height=max(1, cam["height"] // 2)))
        scene = Scene.from_dict(d, base_dir=".", name="study")
        rr = engine_render(scene, on_progress=on_progress, cancel_event=cancel_event)
        rr.report.setdefault("warnings", [])
        rr.report["warnings"] = self.warnings + [w for w in rr.report["warnings"]
                                                 if w not in self.warnings]
        first, objects = 0, []
        for o in self.objects:
            objects.append({"name": o["name"], "label": o["label"], "first": first,
                            "count": o["patches"], "faces": o.get("faces", [])})
            first += o["patches"]
        return Result(rr.channels, rr.report, d["camera"], objects)


def _as_targets(doc_or_shapes):
    """(document or None, study or None, [(name, label, shape, faces)] or None, a document opened
    here to close afterwards or None)."""
    import Part
    if isinstance(doc_or_shapes, str):
        path = doc_or_shapes
        if path.lower().endswith(".fcstd"):
            real = os.path.realpath(path)
            for doc in FreeCAD.listDocuments().values():  # already open: use it, leave it open
                if doc.FileName and os.path.realpath(doc.FileName) == real:
                    return doc, (find_studies(doc) or [None])[0], None, None
            if not os.path.isfile(path):
                raise ConvertError(f"{path}: no such file")
            try:
                doc = FreeCAD.openDocument(path)
            except Exception as e:  # FreeCAD raises its own exception types
                raise ConvertError(f"{path}: FreeCAD cannot open it ({e})") from None
            return doc, (find_studies(doc) or [None])[0], None, doc
        shape = read_shape(path)
        name = os.path.splitext(os.path.basename(path))[0]
        return None, None, [(name, name, shape, None)], None
    if isinstance(doc_or_shapes, FreeCAD.Document):
        return doc_or_shapes, (find_studies(doc_or_shapes) or [None])[0], None, None
    if is_study(doc_or_shapes):
        return doc_or_shapes.Document, doc_or_shapes, None, None
    items = doc_or_shapes if isinstance(doc_or_shapes, (list, tuple)) else [doc_or_shapes]
    out = []
    for k, item in enumerate(items):
        if isinstance(item, Part.Shape):
            out.append((f"shape{k}", f"Shape {k}", item, None))
        elif hasattr(item, "Shape"):
            out.append((item.Name, item.Label, scenebuild.global_shape(item), None))
        else:
            raise TypeError(f"cannot render {type(item).__name__}: give shapes, objects, a "
                            "document, a study or a file path")
    return None, None, out, None


def _rigs(rig, doc, study):
    """The scene's lamp entries (mm): the given ones, else the study's choice (a tunnel fitted
    to the view, or its rigs), else the document's rigs, else a tunnel."""
    if rig is None:
        return scenebuild.study_lamps(doc, study)
    out = []
    for r in rig if isinstance(rig, (list, tuple)) else [rig]:
        if is_rig(r):
            out.append(rig_dict(r))
        elif r == "tunnel":
            out.append(tunnel_entry(None))
        elif isinstance(r, str):
            out += rig_file(r)
        else:
            out.append(dict(r))
    return out


def view_3d(doc=None):
    """The 3D view of a document (default: the active one) in the GUI: its active view, or its
    first 3D view when the active window is another (the image view); None headless."""
    if not FreeCAD.GuiUp:
        return None
    import FreeCADGui
    gdoc = FreeCADGui.getDocument(doc.Name) if doc is not None else FreeCADGui.ActiveDocument
    if gdoc is None:
        return None
    view = gdoc.ActiveView
    if hasattr(view, "getCameraNode"):
        return view
    views = gdoc.mdiViewsOfType("Gui::View3DInventor")
    return views[0] if views else None


def _camera(camera, doc, study, shapes, settings, explicit):
    """The scene camera (mm) with its image size: the settings' size (a study's Width x Height:
    the active view is letterboxed to it), except that a camera dict keeps its own unless the
    caller's settings give one, and without a study the active view sets the height from its
    aspect unless the caller's settings give it."""
    w, h = settings["width"], settings["height"]
    if isinstance(camera, dict):
        cam = dict(camera)
        for key, value in (("width", w), ("height", h)):
            if key in explicit or key not in cam:
                cam[key] = value
        return cam
    source = camera if camera is not None else (study.CameraSource if study is not None
                                                 else "fit")
    if source in ("view", "Active view"):
        view = view_3d(doc)
        if view is not None:
            return view_camera(view, w, h if "height" in explicit or study is not None
                               else None)
    if source in ("Stored", "stored") and study is not None and study.Camera:
        return dict(json.loads(study.Camera), width=w, height=h)
    bb = scenebuild.tight_bound_box([s[2] for s in shapes])
    lo, hi = (bb.XMin, bb.YMin, bb.ZMin), (bb.XMax, bb.YMax, bb.ZMax)
    if not isinstance(source, str) or source in NAMED_VIEWS:
        direction, up = view_direction(source)  # "iso", "front", ... or a direction [x, y, z]
        return fit_camera(lo, hi, w, h, direction, up=up)
    return fit_camera(lo, hi, w, h)


def prepare(doc_or_shapes, rig=None, camera=None, settings=None):
    """Everything of render() but the engine's run: returns a Job (see the module docstring)."""
    settings = dict(settings or {})
    doc, study, plain, opened = _as_targets(doc_or_shapes)
    try:
        defaults = scenebuild.study_settings(study)
        lighting = settings.pop("lighting", study.Lighting if study else "Cylinder lamps")
        default_mat = settings.pop("material", None)
        per_object = settings.pop("materials", {})
        unknown = set(settings) - set(defaults)
        if unknown:
            raise SceneError(f"unknown setting(s): {', '.join(sorted(unknown))}")
        for name, value in settings.items():  # held to their scene keys' bounds
            key = next((k for k in LIMITS if k.endswith("." + name)), None)
            if key is not None:
                settings[name] = setting(key, value, f"settings[{name!r}]")
        explicit = set(settings)
        defaults.update(settings)
        settings = defaults
        if plain is None:
            plain = [(o.Name, o.Label, scenebuild.global_shape(o), faces)
                     for o, faces in scenebuild.targets(doc, study)]
        shapes = []
        for name, label, shape, faces in plain:
            _check_shape(label, shape)
            if name in per_object:
                mat = _material(per_object[name])
            elif default_mat is not None:
                mat = _material(default_mat)
            else:
                mat = material_of(study, name)[1]
            shapes.append((name, label, shape, faces, mat))
        if not shapes:
            raise ConvertError("nothing to render: no visible shape with faces")
        rigs = _rigs(rig, doc, study)
        cam = _camera(camera, doc, study, shapes, settings, explicit)
        scene, warnings, objects = scenebuild.build_scene(shapes, rigs, cam, settings)
        if lighting == "Point lights":  # Fig. 9b: a point source per rig (a tunnel's fitted)
            scene["lamps"], scene["point_lights"] = [], scenebuild.point_lights(
                fitted_lamps(scene))
        return Job(scene, warnings, objects)
    finally:
        if opened is not None:
            FreeCAD.closeDocument(opened.Name)


def fitted_lamps(scene):
    """The lamp entries of a scene dict (mm) with every tunnel {"fit": "tunnel"} fitted to the
    scene's camera (cylinderlight.tunnel): plain rigs only, in mm."""
    from cylinderlight import tunnel
    from cylinderlight.placement import rig_in_units
    from cylinderlight.scene import Scene
    given = [e for e in scene["lamps"] if not tunnel.is_tunnel(e)]
    if len(given) == len(scene["lamps"]):
        return given
    loaded = Scene.from_dict(scene, name="study")
    _, fits = tunnel.resolve(loaded)
    return given + [rig_in_units(r, loaded.unit_m) for f in fits for r in f.rigs]


def freeze_lights(doc_or_study, camera=None):
    """Turn the study's fitted tunnel (or the default one) into LampRig objects for its current
    view: the study then lights with them (LampSource "Lamp rigs") and they no longer follow the
    view. Returns the new rigs; the caller owns the transaction."""
    from .rig import make_rig, rig_values
    from .study import make_study
    job = prepare(doc_or_study, camera=camera)
    doc = doc_or_study.Document if is_study(doc_or_study) else doc_or_study
    study = doc_or_study if is_study(doc_or_study) else (find_studies(doc) or [None])[0]
    rigs = []
    for r in fitted_lamps(job.scene):
        placement, values = rig_values(r)
        rigs.append(make_rig(doc, "TunnelRig", placement, **values))
    if study is None:
        study = make_study(doc)
    study.Rigs = rigs
    study.LampSource = "Lamp rigs"
    return rigs
def _check_shape(label, shape):
    """Refuse, naming the object, what has no face to show (an empty shape, a wire, a sketch)
    and what is smaller than FreeCAD's modelling precision (its edges' tolerances exceed it and
    BRepMesh refuses it)."""
    import Part
    if shape.isNull() or not shape.Faces:
        kind = "" if shape.isNull() else shape.ShapeType.lower()
        what = "an empty shape" if not kind else \
            f"{'an' if kind[0] in 'aeiou' else 'a'} {kind} without faces"
        raise ConvertError(f"{label} is {what}: only faces are rendered (a solid, a shell or a "
                           "face, not a wire or a sketch)")
    size, precision = shape.BoundBox.DiagonalLength, Part.Precision.confusion()
    if not size > 100 * precision:
        raise ConvertError(f"{label} is {size:.3g} mm across, below 100 times FreeCAD's "
                           f"modelling precision ({precision:g} mm): too small to be shown")


def _material(spec):
    return materials.parse_spec(spec)[1] if isinstance(spec, str) else materials.normalised(spec)


def render(doc_or_shapes, rig=None, camera=None, settings=None, on_progress=None,
           cancel_event=None):
    """Render shapes or a document under lamp rigs; returns a Result (see the module docstring)."""
    return prepare(doc_or_shapes, rig, camera, settings).run(on_progress, cancel_event)


def place_lamps(doc_or_study, camera=None, width=240, height=None):
    """Add LampRig objects where the paper's sec. 6.1 puts C-planes: the mirror rays of the
    visible surface (a visibility pass at width x height, no shading) are counted on a reference
    plane above the model, and rigs cover where the count is high (cylinderlight.placement); where
    that plane would catch too few of them (a vertical part), the rigs of a light tunnel fitted to
    the view, as the "Place lamps" command does (placement_command.placement_or_tunnel). The
    document's first rig, if any, gives tube sizes and luminance. Returns (rigs, figures): the
    placement's figures, or the tunnel's under "tunnel" (with "rigs"); the study is not changed
    and the caller owns the transaction."""
    from cylinderlight.placement import rig_in_units
    from cylinderlight.scene import Scene
    from .placement_command import placement_or_tunnel
    from .rig import make_rig, rig_values
    settings = {"width": int(width)}
    if height:
        settings["height"] = int(height)
    job = prepare(doc_or_study, camera=camera, settings=settings)
    scene = Scene.from_dict(job.scene, name="study")
    proposal, fit = placement_or_tunnel(scene)
    doc = doc_or_study.Document if is_study(doc_or_study) else doc_or_study
    rigs = []
    for r in proposal.rigs if proposal is not None else fit.rigs:
        placement, values = rig_values(rig_in_units(r, scene.unit_m))
        rigs.append(make_rig(doc, "PlacedRig", placement, **values))
    figures = proposal.figures if proposal is not None else {"rigs": len(rigs),
                                                             "tunnel": fit.details}
    return rigs, figures


def batch(parts, out_dir, scheduler=None, workers=2, resume=False, defaults=None, **overrides):
    """``cylinderlight batch`` from a macro (docs/batch.md); returns the summary dict.

    parts: a jobs file or a directory of CAD files (a path); a list of part entries as in a jobs
    file (``{"file": ...}`` or ``{"scene": ...}``, paths relative to the current directory, with
    the keys of docs/batch.md); or a document, a study or a list of document objects, whose
    shapes (a study's chosen faces) are written to ``out_dir/parts/<Name>.brep`` for the worker
    processes to read. defaults: keys for every part; overrides (width, height, antialias,
    shadows) win over every job's. scheduler, workers, resume: as on the command line."""
    from cylinderlight.batch import jobs_from_dict, load_jobs
    from cylinderlight.batch_cluster import run_batch
    if isinstance(parts, str):
        if defaults:
            raise ValueError("batch: defaults are for a list of parts or a document (a jobs "
                             "file has its own)")
        jobs = load_jobs(parts, out_dir, overrides)
    else:
        entries = _part_entries(parts, out_dir) if not (
            isinstance(parts, (list, tuple)) and parts and isinstance(parts[0], dict)) else parts
        jobs = jobs_from_dict({"parts": list(entries), "defaults": dict(defaults or {})},
                              os.getcwd(), "batch", out_dir, overrides)
    if scheduler is None:
        _python_for_workers()
    return run_batch(jobs, out_dir, scheduler=scheduler, workers=workers, resume=resume)


def _python_for_workers():
    """Local worker processes are started as `sys.executable -c ...` (multiprocessing's spawn):
    inside FreeCAD or freecadcmd that is FreeCAD itself, so point spawn at the checkout's venv
    Python (which has dask and the project), else at the system Python FreeCAD uses."""
    import multiprocessing
    import sys
    if os.path.basename(sys.executable).startswith("python"):
        return
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    venv = os.path.join(root, ".venv", "bin", "python")
    multiprocessing.set_executable(venv if os.path.exists(venv) else "/usr/bin/python3")


def _part_entries(parts, out_dir):
    """Part entries for a document, a study or document objects: each shape written as a BREP
    file (whole or not at all) that worker processes can read."""
    from cylinderlight.imageio import atomic_path
    if isinstance(parts, FreeCAD.Document) or is_study(parts):
        doc = parts.Document if is_study(parts) else parts
        study = parts if is_study(parts) else (find_studies(doc) or [None])[0]
        chosen = scenebuild.targets(doc, study)
    else:
        chosen = [(o, None) for o in (parts if isinstance(parts, (list, tuple)) else [parts])]
    entries = []
    for obj, faces in chosen:
        shape = scenebuild.global_shape(obj)
        if faces is not None:
            import Part
            shape = Part.makeCompound([shape.Faces[i] for i in faces])
        path = os.path.join(os.path.abspath(out_dir), "parts", obj.Name + ".brep")
        with atomic_path(path) as tmp:
            shape.exportBrep(tmp)
        entries.append({"name": obj.Name, "file": path})
    if not entries:
        raise ValueError("batch: nothing to render: no visible shape with faces")
    return entries


def check_seams(doc_or_shapes, rig=None, camera=None, settings=None, bezier_seams=False,
                curves=False, samples=32, overlay=False):
    """The continuity of the seams between the faces, measured from the exact reflection lines
    (cylinderlight.seams): SEAMS.json's dict (docs/seams.md; lengths and points in mm), with
    CURVES.json's under "curves" when asked, the overlay picture (uint8 (H, W, 3)) under
    "overlay" when asked, and "objects": [{"name", "label", "patches"}] (an edge's "object" is
    the label)."""
    from cylinderlight.scene import Scene
    from cylinderlight.seams import measure_seams
    job = prepare(doc_or_shapes, rig, camera, settings)
    report = measure_seams(Scene.from_dict(job.scene, name="study"), samples=samples,
                           bezier_seams=bezier_seams, curves=curves, overlay=overlay)
    report["objects"] = job.objects
    return report


def reflection_lines_object(doc, curves, name="ReflectionLines"):
    """A Part::Feature holding a compound of B-spline curves interpolating the reflection lines
    (CURVES.json's "curves", mm), so that they can be kept, measured and compared; the caller
    owns the transaction."""
    import Part
    import numpy as np
    edges = []
    for c in curves:
        pts = np.asarray(c["points"], dtype=float)
        # OCCT's interpolation refuses points closer than its confusion tolerance (1e-7 mm)
        pts = pts[np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6]]
        if len(pts) >= 2:
            b = Part.BSplineCurve()
            b.interpolate([FreeCAD.Vector(*p) for p in pts])
            edges.append(b.toShape())
    obj = doc.addObject("Part::Feature", name)
    obj.Shape = Part.makeCompound(edges)
    return obj
