"""'Place lamps for this view' (the paper's sec. 6.1) in FreeCAD: count the mirror rays of the
study's visible surfaces on a reference plane (the ceiling at the first rig's height by default),
add the proposed C-planes as LampRig objects, and show why (the hit map picture).

``place_lamps(doc, study=None, camera=None, options=None, replace=True)`` works headless (macros,
tests); ``activated()`` is the GUI command's body (the active view's camera, then the hit map in
an image window). Lengths are FreeCAD's (mm), as everywhere in the workbench.
"""
import os
import re

import FreeCAD


def hitmap_path(doc, study=None):
    """Where the hit map picture of a placement goes: beside the study's results."""
    from .study import results_dir
    name = study.Name if study is not None else "Default"
    return os.path.join(results_dir(doc), re.sub(r"[^A-Za-z0-9_.-]", "_", name)
                        + ".placement_hitmap.png")


def place_lamps(doc, study=None, camera=None, options=None, replace=True):
    """Propose rigs for the study's (or document's) view and add them to `doc` as LampRig objects,
    in one undoable transaction. camera: as ``api.render`` ("view", "fit", a camera dict in mm or
    None for the study's choice); options: keyword arguments of ``cylinderlight.placement.place``
    (plane, cell in metres, coverage, threshold, orientation, patches, objects, pixels).
    replace=True makes the study (created when the document has none) light with the new rigs
    only; replace=False adds them to the study's rigs; either way the study then lights with
    rigs (LampSource). Where one plane would catch too few reflections a light tunnel is placed
    (``placement_or_tunnel``). Returns {"rigs": [LampRig objects], "proposal":
    placement.Proposal or None, "hitmap": path of the PNG or None, "tunnel": the tunnel's fit or
    None}."""
    from cylinderlight import imageio, placement
    from cylinderlight.scene import Scene

    from . import api
    from .rig import make_rig, rig_values
    from .study import make_study

    job = api.prepare(study if study is not None else doc, camera=camera)
    scene = Scene.from_dict(job.scene, name="study")
    prop, fit = placement_or_tunnel(scene, options)
    path = None
    if prop is not None:
        path = hitmap_path(doc, study)
        imageio.write_png(path, prop.hitmap_rgb())
    rigs = prop.rigs if prop is not None else fit.rigs
    doc.openTransaction("Place lamps")
    try:
        objs = []
        for r in [placement.rig_in_units(r, scene.unit_m) for r in rigs]:
            pl, values = rig_values(r)
            objs.append(make_rig(doc, "PlacedRig", placement=pl, **values))
        if replace and study is None:
            study = make_study(doc)
        if study is not None:
            study.Rigs = objs if replace or not study.Rigs else list(study.Rigs) + objs
            study.LampSource = "Lamp rigs"
    except Exception:
        doc.abortTransaction()
        raise
    doc.commitTransaction()
    doc.recompute()
    return {"rigs": objs, "proposal": prop, "hitmap": path, "tunnel": fit}


#: below this share of the region's mirror rays in the rigs placed on one plane, a light tunnel
#: fitted to the view is placed instead (a vertical part's reflections miss a ceiling)
TUNNEL_BELOW = 0.2


def placement_or_tunnel(scene, options=None):
    """(proposal or None, tunnel fit or None): the paper's placement on one reference plane
    (sec. 6.1), or, where the rigs it proposes would catch less than TUNNEL_BELOW of the mirror
    rays (or none reach the plane), a light tunnel fitted to the view (cylinderlight.tunnel)."""
    from cylinderlight import placement, tunnel
    try:
        prop = placement.place(scene, **(options or {}))
        if prop.figures["fraction_in_footprint"] >= TUNNEL_BELOW:
            return prop, None
    except placement.PlacementError:
        pass
    hits, cam = tunnel.fit_hits(scene, scene.camera)
    return None, tunnel.fit(scene, tunnel.spec_from_dict({"fit": "tunnel"}, 0), cam, hits)


def summary(result):
    if result["tunnel"] is not None:
        d = result["tunnel"].details
        return (f"{len(result['rigs'])} lamp rig(s) of a light tunnel placed (one reference "
                f"plane would catch too few reflections): {100 * d['coverage']:.1f}% of the "
                f"{d['samples']} visible specular samples reflect inside them")
    f = result["proposal"].figures
    return (f"{len(result['rigs'])} lamp rig(s) placed from {f['region_samples']} visible "
            f"samples: {100 * f['fraction_in_footprint']:.1f}% of them reflect inside the rigs, "
            f"{100 * f['predicted_lit_fraction']:.1f}% onto a tube; hit map: {result['hitmap']}")


def show_hitmap(result, title):
    """The hit map picture in an image window of FreeCAD's main area (GUI only)."""
    from cylinderlight import imageio

    from . import viewer

    canvas = viewer.ImageCanvas()
    canvas.set_image(viewer.qimage(imageio.read_png(result["hitmap"])[..., :3]))
    canvas.setWindowTitle(title)
    canvas.setToolTip(summary(result))
    return viewer._show(canvas)


def activated(replace=True):
    """The GUI command "Place lamps": the active study (or a new one) lit by rigs placed for the
    active 3D view's camera (replacing its rigs, or added to them), the hit map shown beside the
    model."""
    import FreeCADGui

    from .commands import active_study

    doc = FreeCAD.ActiveDocument
    study = active_study(doc)
    # visibility only, at a coarse resolution: a second or so
    result = place_lamps(doc, study, camera="view", options={"width": 240}, replace=replace)
    FreeCAD.Console.PrintMessage("CylinderLight: " + summary(result) + "\n")
    if result["proposal"] is not None:
        show_hitmap(result, f"CylinderLight placement – {doc.Label}")
    FreeCADGui.Selection.clearSelection()
    for r in result["rigs"]:
        FreeCADGui.Selection.addSelection(r)
    return result
