"""GUI smoke test, run by FreeCAD itself under Xvfb (see run_gui_smoke.sh):

start FreeCAD, activate the CylinderLight workbench, open a real model, add a lamp rig, render the
3D view (in the worker thread, as a user's click does), open the image view, save a screenshot of
the main window to build/test-artefacts/gui_workbench.png, and exit with the test's status
(os._exit: FreeCAD can crash on a normal exit). Each step runs from the event loop (QTimer), so the
render's progress polling works as in a session.
"""
import os
import sys
import traceback

import FreeCAD
import FreeCADGui as Gui
import numpy as np
from PySide import QtCore, QtGui

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODEL = os.path.join(os.path.dirname(ROOT), "shared", "data", "occt", "shell1.brep")
ARTEFACTS = os.path.join(ROOT, "build", "test-artefacts")
SHOT = os.path.join(ARTEFACTS, "gui_workbench.png")
TIMEOUT_MS = 300000
checks = []


def log(msg):
    # FreeCAD redirects sys.stdout to its report view and status bar: write to the real one.
    sys.__stdout__.write(f"gui_smoke: {msg}\n")
    sys.__stdout__.flush()


def check(cond, what):
    checks.append((bool(cond), what))
    log(("ok   " if cond else "FAIL ") + what)
    if not cond:
        finish()


def finish():
    failed = [w for ok, w in checks if not ok]
    log(f"{len(checks) - len(failed)} checks passed, {len(failed)} failed")
    os._exit(1 if failed or not checks else 0)


def step(fn, delay=200):
    def run():
        try:
            fn()
        except Exception:
            log(traceback.format_exc())
            check(False, f"{fn.__name__} raised")
    QtCore.QTimer.singleShot(delay, run)


def start():
    mw = Gui.getMainWindow()
    mw.resize(1280, 1000)
    mw.showMaximized()
    combo = [d for d in mw.findChildren(QtGui.QDockWidget) if d.objectName() == "Combo View"]
    if combo:
        mw.resizeDocks(combo, [380], QtCore.Qt.Horizontal)
    Gui.activateWorkbench("CylinderLightWorkbench")
    check(Gui.activeWorkbench().name() == "CylinderLightWorkbench", "workbench activated")
    toolbar = [t for t in mw.findChildren(QtGui.QToolBar) if t.windowTitle() == "CylinderLight"]
    check(toolbar and toolbar[0].isVisible(), "CylinderLight toolbar shown")
    for sub in mw.findChild(QtGui.QMdiArea).subWindowList():
        sub.close()  # the Start page
    doc = FreeCAD.newDocument("Shell")
    obj = doc.addObject("Part::Feature", "Shell")
    import Part
    obj.Shape = Part.read(MODEL)
    doc.recompute()
    Gui.ActiveDocument.ActiveView.viewAxonometric()
    Gui.SendMsgToActiveView("ViewFit")
    check(len(obj.Shape.Faces) == 99, "model opened (99 faces)")
    Gui.runCommand("CylinderLight_AddRig")
    step(after_rig, 500)


def after_rig():
    from freecad_cylinderlight.rig import is_rig
    doc = FreeCAD.ActiveDocument
    rigs = [o for o in doc.Objects if is_rig(o)]
    check(len(rigs) == 1, "lamp rig added")
    check(Gui.Control.activeDialog(), "rig task panel open")
    Gui.Control.closeDialog()
    Gui.ActiveDocument.resetEdit()
    # The rig panel as a user drives it: edits show live, Cancel undoes them.
    from freecad_cylinderlight.taskpanels import RigTaskPanel
    rig = rigs[0]
    vp = rig.ViewObject.Proxy
    panel = RigTaskPanel(rig)
    Gui.Control.showDialog(panel)
    panel.rows.setValue(5)
    check(rig.Rows == 5 and vp.content.getChild(0).getNumChildren() == 1 + 5,
          "rig panel edits apply live (5 tubes drawn)")
    panel.reject()
    check(rig.Rows == 12 and vp.content.getChild(0).getNumChildren() == 1 + 12,
          "Cancel undoes the rig edits (12 tubes again)")
    Gui.runCommand("CylinderLight_EditStudy")
    step(after_study, 500)


def after_study():
    from freecad_cylinderlight.study import find_studies
    doc = FreeCAD.ActiveDocument
    studies = find_studies(doc)
    check(len(studies) == 1, "study added")
    study = studies[0]
    check(Gui.Control.activeDialog(), "study task panel open")
    Gui.Control.closeDialog()
    Gui.ActiveDocument.resetEdit()
    # The study panel as a user drives it: OK keeps the edits.
    from freecad_cylinderlight.taskpanels import StudyTaskPanel
    panel = StudyTaskPanel(study)
    Gui.Control.showDialog(panel)
    panel.width.setValue(160)  # a tunnel's shadows take long: a small render
    panel.aa.setValue(1)
    panel.default.setCurrentText("Black car paint")
    panel.accept()
    check((study.Width, study.Antialias, study.DefaultMaterial) == (160, 1, "Black car paint")
          and not Gui.Control.activeDialog(), "study panel: OK keeps the settings")
    # Render the part, not the empty space around it: fit the view to the shell alone.
    Gui.ActiveDocument.ActiveView.viewAxonometric()
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(doc.getObject("Shell"))
    Gui.SendMsgToActiveView("ViewSelection")
    Gui.Selection.clearSelection()
    step(render, 300)


SHOWN = []  # (note, path) of each result the render command showed, in order


def render():
    from freecad_cylinderlight import renderjob, viewer
    own = viewer.show_result

    def recording(result, path, doc, study, note=None):
        SHOWN.append((note, path))
        return own(result, path, doc, study, note)

    viewer.show_result = recording  # the command imports it when it runs
    Gui.runCommand("CylinderLight_Render")
    check(renderjob.running(), "render started in the background")
    step(wait_render, 200)


def wait_render():
    from freecad_cylinderlight import renderjob
    QtGui.QApplication.processEvents()
    if renderjob.running():
        step(wait_render, 200)
        return
    area = Gui.getMainWindow().findChild(QtGui.QMdiArea)
    views = [s for s in area.subWindowList() if s.windowTitle().startswith("CylinderLight")]
    check(views, "image view opened in the MDI area")
    check(len(SHOWN) == 2 and SHOWN[0][0].startswith("Preview") and SHOWN[0][1] is None and
          SHOWN[1][1] and len(views) == 1,
          f"a preview (not saved) shown first, then replaced by the full render: {SHOWN}")
    view = views[0].widget()
    ch = view.result.channels
    hit = ch["patch.id"] >= 0
    check(0.05 < hit.mean() < 0.95, f"model covers {100 * hit.mean():.0f} % of the image")
    check(np.nanmax(ch["illuminance.Y"]) > 0, "lit (illuminance > 0)")
    stripes_cover(view.result, hit)
    check(os.path.exists(view.path), f"EXR saved beside the document ({view.path})")
    from freecad_cylinderlight import views as pictures
    for name in pictures.CHANNELS:  # every channel and overlay draws
        view.controls.channel.setCurrentText(name)
        for box in (view.controls.edges, view.controls.params, view.controls.contours):
            box.setChecked(True)
            box.setChecked(False)
    view.controls.channel.setCurrentText("Illuminance")
    check(view.legend.isVisible() and view.legend.range[2] == "lx", "lux legend shown")
    view.controls.channel.setCurrentText("Radiance")
    check(not view.legend.isVisible(), "no legend on radiance")
    # The picture for the README: the model tree, the 3D view with the rig, the image view.
    mw = Gui.getMainWindow()
    for tabs in mw.findChildren(QtGui.QTabWidget):
        for i in range(tabs.count()):
            if tabs.tabText(i) == "Model":
                tabs.setCurrentIndex(i)
    area.setViewMode(QtGui.QMdiArea.SubWindowView)
    w, h = area.viewport().width(), area.viewport().height()
    for sub in area.subWindowList():
        sub.showNormal()
        if sub in views:
            sub.setGeometry(w * 9 // 20, 0, w - w * 9 // 20, h)
        else:  # the 3D view: the rig above the part (fitted in screenshot(), once laid out)
            sub.setGeometry(0, 0, w * 9 // 20, h)
    area.setActiveSubWindow(views[0])
    Gui.Selection.addSelection(FreeCAD.ActiveDocument.getObject("Study"))
    ys, xs = np.nonzero(hit)
    k = len(xs) // 2
    view.hover(int(xs[k]), int(ys[k]))
    step(screenshot, 1000)


def stripes_cover(result, hit):
    """The default study lights with the tunnel fitted to the view: its report claims the
    coverage, and the stripes (specular above 5 % of a tube's reflection in black paint) run
    over the whole shell: in each quarter of its box in the image, lit and dark pixels both."""
    rep = result.report
    check(rep.get("coverage", 0) >= 0.95 and rep.get("fitted_lamps"),
          f"default study: a tunnel fitted to the view covers "
          f"{100 * rep.get('coverage', 0):.1f} % of the shell ({len(rep.get('fitted_lamps', []))}"
          f" rigs)")
    lit = hit & (result.channels["specular.G"] > 0.05 * 0.05 * 10000.0)
    ys, xs = np.nonzero(hit)
    my, mx = int(np.median(ys)), int(np.median(xs))
    quarters = [(slice(None, my), slice(None, mx)), (slice(None, my), slice(mx, None)),
                (slice(my, None), slice(None, mx)), (slice(my, None), slice(mx, None))]
    check(all(lit[q].any() and (hit[q] & ~lit[q]).any() for q in quarters)
          and 0.1 < lit.sum() / hit.sum() < 0.9,
          f"stripes over the whole shell ({100 * lit.sum() / hit.sum():.0f} % of it on a stripe)")


def freeze():
    """Freeze lights: the tunnel of this view becomes LampRig objects the study lights with."""
    from freecad_cylinderlight.rig import is_rig
    from freecad_cylinderlight.study import find_studies
    doc = FreeCAD.ActiveDocument
    before = {o.Name for o in doc.Objects if is_rig(o)}
    Gui.runCommand("CylinderLight_FreezeLights")
    study = find_studies(doc)[0]
    new = [o for o in doc.Objects if is_rig(o) and o.Name not in before]
    check(new and list(study.Rigs) == new and study.LampSource == "Lamp rigs",
          f"Freeze lights made {len(new)} rig(s) of the tunnel; the study lights with them")
    step(reopen, 100)


def grab_main_window():
    """The main window as a picture. QWidget.grab() leaves OpenGL viewports blank, so each visible
    3D view's framebuffer is painted over its place."""
    import tempfile
    mw = Gui.getMainWindow()
    pix = mw.grab()
    painter = QtGui.QPainter(pix)
    area = mw.findChild(QtGui.QMdiArea)
    view3d = Gui.ActiveDocument.mdiViewsOfType("Gui::View3DInventor")[0]
    subs = area.subWindowList()
    side_by_side = area.viewMode() == QtGui.QMdiArea.SubWindowView and not any(
        s.isMaximized() for s in subs)
    for sub in subs if side_by_side else []:
        if not sub.windowTitle().startswith("CylinderLight"):  # the 3D view
            widget = sub.widget()
            path = os.path.join(tempfile.mkdtemp(), "view.png")
            view3d.saveImage(path, widget.width(), widget.height(), "Current")
            painter.drawImage(widget.mapTo(mw, QtCore.QPoint(0, 0)), QtGui.QImage(path))
    painter.end()
    return pix


def screenshot():
    os.makedirs(ARTEFACTS, exist_ok=True)
    view3d = Gui.ActiveDocument.mdiViewsOfType("Gui::View3DInventor")[0]
    view3d.fitAll()
    cam = view3d.getCameraNode()  # fitAll frames the bounding sphere: closer for a tall pane
    if view3d.getCameraType() == "Orthographic":
        cam.height.setValue(0.55 * cam.height.getValue())
    QtGui.QApplication.processEvents()
    ok = grab_main_window().save(SHOT)
    check(ok and os.path.getsize(SHOT) > 10000, f"screenshot saved to {SHOT}")
    step(compare, 200)


def compare():
    """The compare view on the result and a copy with the stripes 10 % brighter."""
    from freecad_cylinderlight.api import Result
    from freecad_cylinderlight.viewer import show_compare
    area = Gui.getMainWindow().findChild(QtGui.QMdiArea)
    view = [s for s in area.subWindowList() if s.windowTitle() == "CylinderLight – Study"][0]
    before = view.widget().result
    after = Result({k: v * 1.1 if k in "RGB" else v for k, v in before.channels.items()},
                   before.report, before.camera, before.objects)
    area.setViewMode(QtGui.QMdiArea.TabbedView)
    cmp = show_compare(before, after, "Study.previous.exr", "Study.exr")
    stats = cmp.stats
    hit = before.channels["patch.id"] >= 0
    lum = (before.channels["R"] + before.channels["G"] + before.channels["B"])[hit] / 3
    expected = 0.1 * lum.mean() / stats["radiance_white"]
    check(stats["pixels_compared"] == hit.sum() and stats["patch_changed_pixels"] == 0
          and abs(stats["mean_abs_change"] - expected) < 1e-4 * expected
          and "Radiance change" in cmp.numbers.text(), "compare view with its numbers")
    shot = os.path.join(ARTEFACTS, "gui_compare.png")
    step(lambda: (check(grab_main_window().save(shot), f"compare screenshot {shot}"),
                  step(check_seams, 100)), 800)


def check_seams():
    """Check seams: the table of the seams by class, a click zooms to the worst point and selects
    the two faces; Reflection lines as curves adds their compound to the document."""
    Gui.runCommand("CylinderLight_CheckSeams")
    area = Gui.getMainWindow().findChild(QtGui.QMdiArea)
    subs = [s for s in area.subWindowList() if s.windowTitle().startswith("CylinderLight seams")]
    check(subs, "Check seams opened its window")
    view = subs[0].widget()
    edges = view.report["edges"]
    check(edges and view.table.rowCount() == len(edges)
          and any(e["class"] for e in edges), f"seam table of {len(edges)} seams "
          f"({sum(e['class'] == 'G0' for e in edges)} G0)")
    view.table.cellClicked.emit(0, 0)
    sel = Gui.Selection.getSelectionEx()
    check(view.zoom.image is not None and sel and len(sel[0].SubElementNames) == 2,
          "a row's click zooms to its worst point and selects its two faces")
    shot = os.path.join(ARTEFACTS, "gui_seams.png")
    check(grab_main_window().save(shot), f"seams screenshot {shot}")
    Gui.runCommand("CylinderLight_CheckSeams")  # again: the same seams, compared edge by edge
    again = [s for s in area.subWindowList()
             if s.windowTitle().startswith("CylinderLight seams")][0].widget()
    check(len(again.changes) == len(edges) and all(c == "same" for c in again.changes.values())
          and "Since the previous check: 0 better, 0 worse" in again.info.text(),
          "a second check compares the seam table edge by edge (nothing changed)")
    Gui.runCommand("CylinderLight_ReflectionLines")
    lines = FreeCAD.ActiveDocument.getObject("ReflectionLines")
    check(lines is not None and len(lines.Shape.Edges) > 10,
          f"reflection lines as curves: {len(lines.Shape.Edges) if lines else 0} B-spline edges")
    step(freeze, 100)


def reopen():
    """Saved and reopened, the rig's view provider draws its tubes again."""
    import tempfile
    from freecad_cylinderlight.rig import ViewProviderLampRig
    doc = FreeCAD.ActiveDocument
    path = os.path.join(tempfile.mkdtemp(), "shell.FCStd")
    doc.saveAs(path)
    FreeCAD.closeDocument(doc.Name)
    doc = FreeCAD.openDocument(path)
    vp = doc.getObject("LampRig").ViewObject.Proxy
    check(isinstance(vp, ViewProviderLampRig) and vp.content.getNumChildren() == 2
          and vp.content.getChild(0).getNumChildren() == 1 + 12,
          "reopened document draws the rig's 12 tubes")
    finish()


QtCore.QTimer.singleShot(TIMEOUT_MS, lambda: (check(False, "timed out"), finish()))
step(start, 1000)
