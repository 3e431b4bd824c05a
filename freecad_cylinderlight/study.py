"""The Study document object: what to render, with which materials, lamps, camera and settings.

A Study holds its choices as FreeCAD properties (saved in the .FCStd). Its results are files, not
properties, so that rendering never modifies the document: ``result_paths(study)`` names them, in a
folder beside the document (a temporary folder for an unsaved document). Each render moves the last
result to the "previous" slot, which the Compare command shows beside the new one.
"""
import os
import re
import tempfile

import FreeCAD

from cylinderlight.settings import RenderSettings

from . import materials
from .proxy import Proxy, ViewProxy

CAMERA_SOURCES = ["Active view", "Stored", "Fit to objects"]
LIGHTING = ["Cylinder lamps", "Point lights"]
#: where a study's lamps come from: a light tunnel fitted to each render's view
#: (cylinderlight.tunnel), or the LampRig objects of the document
LAMP_SOURCES = ["Fitted tunnel", "Lamp rigs"]


class Study(Proxy):
    Type = "CylinderLight::Study"
    properties = (
        ("App::PropertyLinkSubList", "Objects", "Geometry",
         "Shapes or faces to render; empty: every visible shape of the document", None),
        ("App::PropertyLinkList", "Rigs", "Lamps", "Lamp rigs lighting the study; empty: all rigs",
         None),
        ("App::PropertyEnumeration", "LampSource", "Lamps",
         "Fitted tunnel: parallel tubes around the part, fitted to each render's view so that "
         "the stripes cover it; Lamp rigs: the study's (or the document's) LampRig objects",
         LAMP_SOURCES),
        ("App::PropertyIntegerConstraint", "TunnelStripes", "Lamps",
         "Fitted tunnel: how many tubes across the visible part", (12, 1, 1000, 1)),
        ("App::PropertyBool", "TunnelAutoDirection", "Lamps",
         "Fitted tunnel: choose the tubes' direction (across the longest visible seams, else "
         "across the part's long axis)", True),
        ("App::PropertyAngle", "TunnelDirection", "Lamps",
         "Fitted tunnel: the tubes' direction in the image, from the view's right toward its "
         "up (used when TunnelAutoDirection is off)", 0.0),
        ("App::PropertyFloatConstraint", "TunnelCoverage", "Lamps",
         "Fitted tunnel: the share of the visible specular surface whose reflection must meet "
         "the tunnel", (0.95, 0.01, 1.0, 0.01)),
        ("App::PropertyEnumeration", "DefaultMaterial", "Materials",
         "Material of objects without an entry in Materials", list(materials.PRESETS)),
        ("App::PropertyMap", "Materials", "Materials",
         "Object name -> preset name or scene-format material as JSON", None),
        ("App::PropertyIntegerConstraint", "Width", "Image", "Image width in pixels",
         (640, 8, 16384, 16)),
        ("App::PropertyIntegerConstraint", "Height", "Image",
         "Image height in pixels (the active view is letterboxed to Width x Height)",
         (480, 8, 16384, 16)),
        ("App::PropertyIntegerConstraint", "Antialias", "Image",
         "Sub-scanlines and sub-samples per pixel side (the paper's multi-scanning)", (2, 1, 8, 1)),
        ("App::PropertyPrecision", "Tolerance", "Shading",
         "Target relative error of each pixel's shading (trades error for run time)", 1e-3),
        ("App::PropertyIntegerConstraint", "CoherenceCell", "Shading",
         "Largest cell of samples whose shading is interpolated where it is smooth within the "
         "tolerance (1: shade every sample exactly)",
         (RenderSettings.coherence_cell, 1, 256, 1)),
        ("App::PropertyFloatConstraint", "MaxWork", "Shading",
         "Seconds of work (the engine's lower-bound estimate, before any shading) beyond which "
         "a render is refused with the estimate, instead of running for an hour: raise it to run "
         "such a render anyway (render.max_work of the scene format)",
         (RenderSettings.max_work, 1e-3, 1e9, 10.0)),
        ("App::PropertyBool", "Shadows", "Shading",
         "Shadows and penumbrae (the paper's sec. 5); off for a new study: the stripes need none, "
         "and under a light tunnel around the part they take minutes where the stripes take a "
         "second", False),
        ("App::PropertyBool", "Specular", "Shading", "Specular reflection of the tubes (sec. 6)",
         True),
        ("App::PropertyEnumeration", "Lighting", "Shading",
         "Cylinder lamps (the paper's model) or, for comparison (its Fig. 9b), one point light per "
         "rig at its centre with the rig's intensity", LIGHTING),
        ("App::PropertyEnumeration", "CameraSource", "Camera",
         "Camera of the render: the active 3D view, the stored camera, or fitted to the objects",
         CAMERA_SOURCES),
        ("App::PropertyString", "Camera", "Camera",
         "Stored scene-format camera (JSON), set by the task panel's 'Store view' button", ""),
    )


    def onDocumentRestored(self, obj):
        # a study saved before the fitted tunnel existed was lit by the document's rigs: it keeps
        # them (the default of a new study is the tunnel)
        older = "LampSource" not in obj.PropertiesList
        super().onDocumentRestored(obj)
        if older:
            obj.LampSource = "Lamp rigs"


def tunnel_entry(study):
    """The scene-format lamp entry {"fit": "tunnel", ...} of a study's tunnel settings (or the
    defaults without a study)."""
    entry = {"fit": "tunnel"}
    if study is not None:
        entry["stripes"] = int(study.TunnelStripes)
        entry["coverage"] = float(study.TunnelCoverage)
        if not study.TunnelAutoDirection:
            entry["direction_deg"] = float(study.TunnelDirection)
    return entry


def make_study(doc, name="Study"):
    """A Study in `doc`, inside the caller's transaction."""
    obj = doc.addObject("App::FeaturePython", name)
    Study(obj)
    if FreeCAD.GuiUp:
        ViewProviderStudy(obj.ViewObject)
    return obj


def is_study(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", "") == Study.Type


def find_studies(doc):
    return [o for o in doc.Objects if is_study(o)]


def material_of(study, obj_name):
    """(label, material dict) of an object in a study: its entry in Materials or the default."""
    spec = study.Materials.get(obj_name, study.DefaultMaterial) if study is not None \
        else materials.DEFAULT_PRESET
    return materials.parse_spec(spec)


def results_dir(doc):
    """Where a document's results go: ``<document>_cylinderlight`` beside a saved document, else a
    folder per document under the system's temporary directory."""
    if doc.FileName:
        base = os.path.splitext(os.path.basename(doc.FileName))[0]
        return os.path.join(os.path.dirname(doc.FileName), base + "_cylinderlight")
    return os.path.join(tempfile.gettempdir(), "cylinderlight", doc.Name)


def result_paths(doc, study=None, slot="current"):
    """The files of a result: {'exr', 'png', 'report'}, named after the study ("Default" for a
    render without one); slot 'current' or 'previous'."""
    name = study.Name if study is not None else "Default"
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", name) + (".previous" if slot == "previous" else "")
    d = results_dir(doc)
    return {"exr": os.path.join(d, stem + ".exr"), "png": os.path.join(d, stem + ".png"),
            "report": os.path.join(d, stem + ".json")}


def rotate_results(doc, study=None):
    """Move the current result to the previous slot (before a new render writes the current)."""
    cur, prev = result_paths(doc, study), result_paths(doc, study, "previous")
    if not os.path.exists(cur["exr"]):
        return
    for key in cur:
        if os.path.exists(cur[key]):
            os.replace(cur[key], prev[key])


class ViewProviderStudy(ViewProxy):
    icon = "Study.svg"

    def attach(self, vobj):
        from pivy import coin
        super().attach(vobj)
        self.root = coin.SoSeparator()
        vobj.addDisplayMode(self.root, "Default")

    def getDisplayModes(self, vobj):
        return ["Default"]

    def getDefaultDisplayMode(self):
        return "Default"

    def setupContextMenu(self, vobj, menu):
        import FreeCADGui
        from PySide import QtGui
        for cmd, text in (("CylinderLight_Render", "Render"),
                          ("CylinderLight_ShowResult", "Show result"),
                          ("CylinderLight_Compare", "Compare with previous")):
            action = QtGui.QAction(text, menu)
            action.triggered.connect(lambda checked=False, c=cmd: FreeCADGui.runCommand(c))
            menu.addAction(action)

    def edit(self, obj):
        import FreeCADGui
        from .taskpanels import StudyTaskPanel
        FreeCADGui.Control.showDialog(StudyTaskPanel(obj))
