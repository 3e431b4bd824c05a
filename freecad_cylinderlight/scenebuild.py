"""A FreeCAD document's study as a scene (SCENE_FORMAT.md): in memory for rendering, or on disk.

In memory, each shape goes into the scene as the Python-only ``{"patches": PatchSet}`` object
(converted exactly by ``convert.convert_shape``); exported, each shape is written as a .brep beside
the scene file and referenced as ``{"cad": "<name>.brep"}``, which ``cylinderlight render`` converts
the same way, so both give the same image. FreeCAD works in mm: the scene's units are "mm".
"""
import json
import math
import os
import re

import FreeCAD
from cylinderlight.settings import RenderSettings

from . import materials
from .camera import fit_camera
from .rig import is_rig, rig_dict
from .study import is_study, material_of, tunnel_entry

FORMAT = "cylinderlight-scene/1"
#: the render settings a Study carries into the scene (scene format: render.*)
RENDER_SETTINGS = ("antialias", "tolerance", "shadows", "specular", "coherence_cell", "max_work")


def global_shape(obj):
    """obj's shape in world coordinates: the placements of the containers (App::Part) it sits in
    are applied on top of its own. The copy keeps the shape's triangulation (the 3D view's, when
    it shows the object), so that tight_bound_box reuses it instead of meshing again."""
    shape = obj.Shape.copy(True, True)
    parents = obj.getGlobalPlacement().multiply(obj.Placement.inverse())
    shape.Placement = parents.multiply(shape.Placement)
    return shape


def _renderable(obj):
    return (obj.isDerivedFrom("Part::Feature") and not is_rig(obj) and not is_study(obj)
            and getattr(obj, "Visibility", True) and not obj.Shape.isNull()
            and len(obj.Shape.Faces) > 0)


def targets(doc, study=None):
    """[(obj, faces)] a study renders: its Objects (faces: 0-based indices of the chosen faces, or
    None for the whole shape), or when it names none every visible shape of the document."""
    if study is not None and study.Objects:
        out = []
        for obj, subs in study.Objects:
            faces = sorted({int(s[4:]) - 1 for s in subs if re.fullmatch(r"Face\d+", s)})
            out.append((obj, faces or None))
        return out
    return [(obj, None) for obj in doc.Objects if _renderable(obj)]


def rigs_of(doc, study=None):
    if study is not None and study.Rigs:
        return list(study.Rigs)
    return [o for o in doc.Objects if is_rig(o)]


def study_lamps(doc, study=None):
    """The scene's lamp entries (mm) a study asks for: a tunnel fitted to the view
    (``{"fit": "tunnel"}`` with the study's stripes, direction and coverage), or its rigs (the
    study's, else every rig of the document); a tunnel when there is no rig at all."""
    if study is not None and study.LampSource == "Fitted tunnel":
        return [tunnel_entry(study)]
    objs = rigs_of(doc, study) if doc is not None else []
    return [rig_dict(r) for r in objs] or [tunnel_entry(study)]


def point_lights(rigs):
    """The paper's point-light comparison (Fig. 9b): each rig replaced by one point source at its
    centre, with the rig's luminous intensity perpendicular to the tubes (a Lambertian cylinder
    of luminance L seen side-on has the projected area d * length, so I = L d length per tube)."""
    from .rig import row_offsets, tube_spans
    out = []
    for r in rigs:
        f = r["frame"]
        spans, rows = tube_spans(r), row_offsets(r)
        x = 0.5 * (spans[0][0] + spans[-1][1])
        y = 0.5 * (min(rows) + max(rows))
        centre = [f["origin"][k] + x * f["axis"][k] + y * f["across"][k] for k in range(3)]
        d_m, len_m = r["diameter"] * 1e-3, r["tube_length"] * 1e-3
        lum = r["luminance"] if "luminance" in r else r["flux_lm"] / (math.pi ** 2 * d_m * len_m)
        out.append({"position": centre,
                    "intensity": lum * d_m * len_m * len(spans) * len(rows)})
    return out


def build_scene(shapes, rigs, camera, settings, lighting="Cylinder lamps", export_dir=None):
    """The scene dict.

    shapes: [(name, label, Part.Shape in world mm, faces or None, material dict)];
    rigs: scene-format rig dicts (mm); camera: scene-format camera dict (mm, with its image size) or
    None (fitted at the settings' size);
    settings: {"width", "height", "antialias", "tolerance", "shadows", "specular"[,
    "coherence_cell", "max_work"]};
    lighting: "Cylinder lamps" or "Point lights" (Fig. 9b); export_dir: write each shape as
    <export_dir>/<name>.brep and reference it, else convert now (in-memory patches).
    Returns (scene dict, warnings, objects) where objects lists {"name", "label", "patches"[,
    "faces": each patch's 0-based face index in its shape, when converted now]}.
    """
    from .convert import ConvertError, convert_shape

    mats, objects, info, warnings = {}, [], [], []
    for name, label, shape, faces, mat in shapes:
        key = _material_key(mats, materials.normalised(mat), name)
        if export_dir is not None:
            fname = re.sub(r"[^A-Za-z0-9_.-]", "_", name) + ".brep"
            shape.exportBrep(os.path.join(export_dir, fname))
            o = {"cad": fname, "material": key, "name": label}
            if faces is not None:
                o["faces"] = list(faces)
            count = len(faces) if faces is not None else len(shape.Faces)
        else:
            ps, warn = convert_shape(shape, faces=faces, label=label)
            warnings += warn
            if ps.n == 0:
                raise ConvertError(f"{label}: no face could be converted"
                                   + (f" ({warn[0]})" if warn else ""))
            o = {"patches": ps, "material": key, "name": label}
            count = ps.n
        objects.append(o)
        info.append({"name": name, "label": label, "patches": count})
        if export_dir is None:  # each patch's CAD face, for the image view's read-out
            info[-1]["faces"] = ps.source_face.tolist()
    if not objects:
        raise ValueError("nothing to render: no visible shape with faces")
    if camera is None:
        lo, hi = _bounds([s[2] for s in shapes])
        camera = fit_camera(lo, hi, settings["width"], settings["height"])
    scene = {"format": FORMAT, "units": "mm", "camera": dict(camera), "materials": mats,
             "objects": objects,
             "render": {k: settings[k] for k in RENDER_SETTINGS if k in settings}}
    if lighting == "Point lights":
        if any("fit" in r for r in rigs):
            raise ValueError("Point lights need lamp rigs: a fitted tunnel has none until it is "
                             "fitted (Freeze lights makes rigs of it)")
        scene["lamps"], scene["point_lights"] = [], point_lights(rigs)
    else:
        scene["lamps"] = list(rigs)
    return scene, warnings, info


def _material_key(mats, mat, name):
    """The scene's name of a material: a preset keeps its name, others get the object's name."""
    label = materials.format_spec(mat)
    key = re.sub(r"\W+", "_", label.lower()).strip("_") if label in materials.PRESETS else \
        "custom_" + re.sub(r"\W+", "_", name)
    mats[key] = mat
    return key


def tight_bound_box(shapes):
    """The shapes' bounding box. Shape.BoundBox can be much looser than the geometry (it bounds
    B-spline poles and tolerances: shell1's is twice its size) and optimalBoundingBox takes
    seconds; the vertices of a coarse tessellation (deflection 1 % of the loose box) are within
    that 1 % of the surface, enough to frame a camera or fit a rig."""
    bb = FreeCAD.BoundBox()
    for s in shapes:
        points, _ = s.tessellate(0.01 * max(s.BoundBox.DiagonalLength, 1e-9))
        for p in points:
            bb.add(p)
        if not points:  # faces without area (a degenerate B-spline) mesh to nothing
            bb.add(s.BoundBox)
    return bb


def _bounds(shapes):
    bb = tight_bound_box(shapes)
    return (bb.XMin, bb.YMin, bb.ZMin), (bb.XMax, bb.YMax, bb.ZMax)


def study_settings(study):
    """The render settings of a Study object (defaults without one)."""
    if study is None:
        return {"width": 640, "height": 480, "antialias": 2, "tolerance": 1e-3, "shadows": False,
                "specular": True, "coherence_cell": RenderSettings.coherence_cell,
                "max_work": RenderSettings.max_work}
    return {"width": int(study.Width), "height": int(study.Height),
            "antialias": int(study.Antialias), "tolerance": float(study.Tolerance),
            "shadows": bool(study.Shadows), "specular": bool(study.Specular),
            "coherence_cell": int(study.CoherenceCell), "max_work": float(study.MaxWork)}


def study_shapes(doc, study):
    """build_scene's shapes for a document and its (optional) study."""
    out = []
    for obj, faces in targets(doc, study):
        _, mat = material_of(study, obj.Name)
        out.append((obj.Name, obj.Label, global_shape(obj), faces, mat))
    return out


def export_scene(path, doc, study, camera=None):
    """Write the study as a scene file at `path` (and one .brep per shape beside it); returns the
    scene dict. Without a camera the study's stored camera is used, else one fitted to the
    objects."""
    out_dir = os.path.dirname(os.path.abspath(path))
    os.makedirs(out_dir, exist_ok=True)
    if camera is None and study is not None and study.Camera:
        camera = json.loads(study.Camera)
    scene, _, _ = build_scene(study_shapes(doc, study), study_lamps(doc, study),
                              camera, study_settings(study),
                              study.Lighting if study else "Cylinder lamps", export_dir=out_dir)
    scene["description"] = f"FreeCAD document {doc.Label}, study {study.Label if study else '-'}"
    from cylinderlight.imageio import write_json
    write_json(path, scene)
    return scene
