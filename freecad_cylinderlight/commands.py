"""The workbench's commands (CylinderLight_<Verb>), registered when the workbench is activated."""
import os

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from .paths import icon

TOOLBAR = ["CylinderLight_OpenCAD", "Separator",
           "CylinderLight_AddRig", "CylinderLight_PlaceLamps", "CylinderLight_PlaceLampsAdd",
           "CylinderLight_FreezeLights", "CylinderLight_EditStudy",
           "Separator", "CylinderLight_Render", "CylinderLight_Live", "CylinderLight_ShowResult",
           "CylinderLight_Compare", "CylinderLight_CheckSeams", "CylinderLight_ReflectionLines",
           "Separator", "CylinderLight_ExportScene"]
MENU = TOOLBAR
CONTEXT = ["CylinderLight_Render", "CylinderLight_ShowResult", "CylinderLight_Compare"]


def active_study(doc):
    """The selected Study, else the document's first, else None."""
    from .study import find_studies, is_study
    for obj in FreeCADGui.Selection.getSelection(doc.Name):
        if is_study(obj):
            return obj
    studies = find_studies(doc)
    return studies[0] if studies else None


def _bound_box(doc, study):
    from .scenebuild import global_shape, targets, tight_bound_box
    return tight_bound_box([global_shape(obj) for obj, _ in targets(doc, study)])


def _busy(what, fn, *args, **kw):
    """fn(*args, **kw) under a wait cursor; None, after telling the user, when it raises (`what`
    it was to do)."""
    QtGui.QApplication.setOverrideCursor(QtCore.Qt.WaitCursor)
    try:
        return fn(*args, **kw)
    except Exception as e:  # bad input: tell the user, never a traceback dialog
        QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                  f"Cannot {what}: {e}")
        return None
    finally:
        QtGui.QApplication.restoreOverrideCursor()


class _Command:
    pixmap = "CylinderLight.svg"
    menu = tooltip = ""

    def GetResources(self):
        return {"Pixmap": icon(self.pixmap), "MenuText": self.menu, "ToolTip": self.tooltip}

    def IsActive(self):
        return FreeCAD.ActiveDocument is not None


class AddRig(_Command):
    pixmap = "LampRig.svg"
    menu = "Add lamp rig"
    tooltip = ("Add a C-plane of parallel fluorescent tubes above the visible shapes "
               "(edit its rows, pitch, tubes, luminance in the task panel)")

    def Activated(self):
        from .rig import fitted_rig_values, make_rig
        doc = FreeCAD.ActiveDocument
        bb = _bound_box(doc, active_study(doc))
        if not bb.isValid():
            bb = FreeCAD.BoundBox(-500, -500, 0, 500, 500, 500)
        placement, values = fitted_rig_values(bb)
        doc.openTransaction("Add lamp rig")
        rig = make_rig(doc, placement=placement, **values)
        doc.commitTransaction()
        doc.recompute()
        FreeCADGui.Selection.clearSelection()
        FreeCADGui.Selection.addSelection(rig)
        FreeCADGui.ActiveDocument.setEdit(rig.Name)


class PlaceLamps(_Command):
    pixmap = "PlaceLamps.svg"
    menu = "Place lamps"
    tooltip = ("Replace the study's lamps by rigs placed where the mirror rays of the visible "
               "surface meet a reference plane above it (the paper's sec. 6.1), or by a light "
               "tunnel where one plane would catch too few of them (a vertical part); undoable")
    replace = True

    def Activated(self):
        from .placement_command import activated
        _busy("place lamps", activated, replace=self.replace)


class PlaceLampsAdd(PlaceLamps):
    menu = "Place lamps (add)"
    tooltip = ("Place lamps as Place lamps does, adding the new rigs to the study's instead of "
               "replacing them")
    replace = False


class FreezeLights(_Command):
    pixmap = "LampRig.svg"
    menu = "Freeze lights"
    tooltip = ("Turn the light tunnel fitted to the current view into LampRig objects that no "
               "longer follow the view (the study then lights with them; undoable)")

    def Activated(self):
        from .api import freeze_lights
        doc = FreeCAD.ActiveDocument
        study = active_study(doc)
        doc.openTransaction("Freeze lights")
        rigs = _busy("freeze the lights", freeze_lights, study if study is not None else doc,
                     None if study is not None else "view")
        if rigs is None:
            doc.abortTransaction()
            return
        doc.commitTransaction()
        doc.recompute()
        FreeCAD.Console.PrintMessage(f"CylinderLight: the fitted tunnel is now {len(rigs)} lamp "
                                     "rig(s)\n")


class EditStudy(_Command):
    pixmap = "Study.svg"
    menu = "Edit study"
    tooltip = ("Choose the shapes or faces, materials, resolution, shading and camera of a render "
               "(creates a study when the document has none)")

    def Activated(self):
        from .study import make_study
        doc = FreeCAD.ActiveDocument
        study = active_study(doc)
        if study is None:
            doc.openTransaction("Add study")
            study = make_study(doc)
            doc.commitTransaction()
        FreeCADGui.ActiveDocument.setEdit(study.Name)


class Render(_Command):
    pixmap = "Render.svg"
    menu = "Render"
    tooltip = ("Render what the 3D view shows under the lamp rigs, exactly on the surfaces "
               "(runs in the background; Cancel in the status bar)")

    def IsActive(self):
        from . import renderjob
        return FreeCAD.ActiveDocument is not None and not renderjob.running()

    def Activated(self):
        from . import renderjob
        from .viewer import show_result
        doc = FreeCAD.ActiveDocument
        study = active_study(doc)
        try:
            renderjob.start(doc, study, None if study is not None else "view",
                            lambda result, paths: show_result(result, paths["exr"], doc, study),
                            lambda preview, note: show_result(preview, None, doc, study, note))
        except Exception as e:  # bad input: tell the user, never a traceback dialog
            FreeCADGui.getMainWindow().statusBar().clearMessage()
            QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                      f"Cannot render: {e}")


class Live(_Command):
    pixmap = "Live.svg"
    menu = "Live mode (start / stop)"
    tooltip = ("While you orbit, the image view follows the 3D view with quick renders without "
               "shadows (about 0.3 s each); the full render follows when the view rests. Run "
               "again or press Stop live in the status bar to end it")

    def Activated(self):
        from . import live
        from .viewer import show_result
        doc = FreeCAD.ActiveDocument
        study = active_study(doc)
        try:
            mode = live.toggle(doc, study, lambda result, path, note:
                               show_result(result, path, doc, study, note, tile=True))
        except Exception as e:
            QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                      f"Cannot start live mode: {e}")
            return
        if mode is not None:
            FreeCADGui.getMainWindow().statusBar().showMessage(
                "CylinderLight: live mode: orbit the 3D view", 5000)


class OpenCAD(_Command):
    pixmap = "CylinderLight.svg"
    menu = "Open CAD file…"
    tooltip = ("Open a STEP, IGES or BREP file as a new document, its part labelled with the "
               "file's name (FreeCAD's Gui.open does not take STEP; ImportGui.open does, but "
               "labels the part after the translator)")

    def IsActive(self):
        return True

    def Activated(self):
        from .cadfile import FILTER, open_cad
        path, _ = QtGui.QFileDialog.getOpenFileName(FreeCADGui.getMainWindow(), "Open CAD file",
                                                    os.getcwd(), FILTER)
        if not path:
            return
        try:
            open_cad(path)
        except Exception as e:
            QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                      f"Cannot open {path}: {e}")
            return
        FreeCADGui.SendMsgToActiveView("ViewFit")


class ShowResult(_Command):
    pixmap = "ShowResult.svg"
    menu = "Show result"
    tooltip = "Open the last render of the study in the image view"

    def IsActive(self):
        return self._path() is not None

    def _path(self):
        from .study import result_paths
        doc = FreeCAD.ActiveDocument
        if doc is None:
            return None
        p = result_paths(doc, active_study(doc))["exr"]
        return p if os.path.exists(p) else None

    def Activated(self):
        from .api import Result
        from .viewer import show_result
        doc = FreeCAD.ActiveDocument
        path = self._path()
        show_result(Result.load(path), path, doc, active_study(doc))


class Compare(_Command):
    pixmap = "Compare.svg"
    menu = "Compare with previous"
    tooltip = ("Show the study's previous and last render side by side with their difference "
               "and how much changed")

    def _paths(self):
        from .study import result_paths
        doc = FreeCAD.ActiveDocument
        if doc is None:
            return None
        study = active_study(doc)
        a = result_paths(doc, study, "previous")["exr"]
        b = result_paths(doc, study)["exr"]
        return (a, b) if os.path.exists(a) and os.path.exists(b) else None

    def IsActive(self):
        return self._paths() is not None

    def Activated(self):
        from .api import Result
        from .seams_view import changes_since_previous
        from .viewer import show_compare
        a, b = self._paths()
        doc = FreeCAD.ActiveDocument
        try:
            view = show_compare(Result.load(a), Result.load(b), a, b, doc)
        except ValueError as e:  # e.g. the two renders differ in size
            QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                      f"Cannot compare: {e}")
            return
        seams = changes_since_previous(doc, active_study(doc))
        if seams:  # the seam table too, edge by edge
            view.numbers.setText(view.numbers.text() + "\n" + seams)


def _seams(doc, study, what, **options):
    """check_seams on the study (its camera, as Render: the 3D view without a study)."""
    from .api import check_seams
    return _busy(what, check_seams, study if study is not None else doc,
                 camera=None if study is not None else "view", **options)


class CheckSeams(_Command):
    menu = "Check seams"
    tooltip = ("Measure every seam between the faces from the exact reflection lines: break, "
               "kink, curvature jump, class G0 / G1 / G2 (a table, worst first; click a row)")

    def Activated(self):
        from .seams_view import save_check, show_seams
        doc = FreeCAD.ActiveDocument
        study = active_study(doc)
        report = _seams(doc, study, "check the seams", overlay=True)
        if report is not None:
            show_seams(report, doc, study, save_check(doc, study, report))


class ReflectionLines(_Command):
    menu = "Reflection lines as curves"
    tooltip = ("Add the reflection lines of the study's lamps (exact, on the faces) to the "
               "document as a compound of B-spline curves, to keep, measure and compare")

    def Activated(self):
        from .api import reflection_lines_object
        doc = FreeCAD.ActiveDocument
        report = _seams(doc, active_study(doc), "trace the reflection lines", curves=True)
        if report is None:
            return
        curves = report["curves"]
        doc.openTransaction("Reflection lines")
        obj = reflection_lines_object(doc, curves["curves"])
        doc.commitTransaction()
        doc.recompute()
        FreeCAD.Console.PrintMessage(
            f"CylinderLight: {len(obj.Shape.Edges)} reflection lines in {obj.Label}, every "
            f"point's mirror ray within {curves['axis_distance_max']:.1e} of the eye distance "
            "of its tube's axis\n")


class ExportScene(_Command):
    pixmap = "ExportScene.svg"
    menu = "Export scene…"
    tooltip = ("Write the study as a cylinderlight-scene/1 JSON file with one .brep per shape "
               "beside it (`cylinderlight render` gives the same image)")

    def Activated(self):
        from .api import view_3d
        from .camera import view_camera
        from .scenebuild import export_scene
        doc = FreeCAD.ActiveDocument
        study = active_study(doc)
        start = os.path.join(os.path.dirname(doc.FileName) if doc.FileName else os.getcwd(),
                             doc.Name + ".json")
        path, _ = QtGui.QFileDialog.getSaveFileName(FreeCADGui.getMainWindow(),
                                                    "Export CylinderLight scene", start,
                                                    "CylinderLight scene (*.json)")
        if not path:
            return
        camera = None
        view = view_3d(doc)
        if (study is None or study.CameraSource == "Active view") and view is not None:
            camera = (view_camera(view, study.Width, study.Height) if study is not None
                      else view_camera(view, 640))
        try:
            export_scene(path, doc, study, camera)
        except Exception as e:
            QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                      f"Cannot export: {e}")
            return
        FreeCAD.Console.PrintMessage(f"CylinderLight: exported {path}\n")


COMMANDS = {"CylinderLight_OpenCAD": OpenCAD, "CylinderLight_Live": Live,
            "CylinderLight_AddRig": AddRig, "CylinderLight_PlaceLamps": PlaceLamps,
            "CylinderLight_PlaceLampsAdd": PlaceLampsAdd,
            "CylinderLight_FreezeLights": FreezeLights,
            "CylinderLight_EditStudy": EditStudy,
            "CylinderLight_Render": Render, "CylinderLight_ShowResult": ShowResult,
            "CylinderLight_Compare": Compare, "CylinderLight_CheckSeams": CheckSeams,
            "CylinderLight_ReflectionLines": ReflectionLines,
            "CylinderLight_ExportScene": ExportScene}


def register():
    for name, cls in COMMANDS.items():
        FreeCADGui.addCommand(name, cls())
