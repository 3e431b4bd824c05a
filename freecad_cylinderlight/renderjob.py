"""A render in the GUI: shapes converted in the main thread (OCC is not thread-safe next to the 3D
view), the engine run in a worker thread (it releases the GIL in C), progress and a Cancel button in
FreeCAD's status bar, polled by a QTimer so the GUI stays responsive."""
import os
import threading
import time

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from . import api
from .study import rotate_results, result_paths

_current = None  # the running job: one render at a time


def running():
    return _current is not None


class RenderJob(QtCore.QObject):
    """Runs api.Job in a thread; on success saves the result beside the document (the previous
    result moves to the 'previous' slot) and calls on_done(result, paths)."""

    STAGES = {"visibility": "Visible surfaces", "shading": "Shading"}
    # the visible-surface pass's share of a render's time, with and without shadows (the three
    # shared scenes at 640 x 480: 0.3-4 % and 15-17 %, bench/bench_render.py), so that the bar
    # moves with the time; the shading stage's own progress follows its exact shading
    VISIBILITY_SHARE = {True: 0.03, False: 0.17}

    def __init__(self, doc, study, job, on_done):
        super().__init__()
        self.doc, self.study, self.job, self.on_done = doc, study, job, on_done
        self.cancel_event = threading.Event()
        self.progress = ("starting", 0, 1)
        self.result = self.error = None
        self.finished = False
        self.started = time.monotonic()
        self.thread = threading.Thread(target=self._work, name="CylinderLight render", daemon=True)
        self.timer = QtCore.QTimer(self)
        self.timer.setInterval(100)
        self.timer.timeout.connect(self._poll)
        self._make_status_widgets()

    def _make_status_widgets(self):
        bar = FreeCADGui.getMainWindow().statusBar()
        self.bar = QtGui.QProgressBar()
        self.bar.setMaximumWidth(220)
        self.bar.setRange(0, 1000)
        self.bar.setFormat("Rendering %p%")
        self.cancel_button = QtGui.QPushButton("Cancel")
        self.cancel_button.setToolTip("Stop the CylinderLight render")
        self.cancel_button.clicked.connect(self.cancel)
        bar.addPermanentWidget(self.bar)
        bar.addPermanentWidget(self.cancel_button)

    def start(self):
        global _current
        _current = self
        self.thread.start()
        self.timer.start()

    def cancel(self):
        self.cancel_event.set()
        self.cancel_button.setEnabled(False)
        self.bar.setFormat("Cancelling…")

    def _work(self):
        try:
            self.result = self.job.run(on_progress=self._on_progress,
                                       cancel_event=self.cancel_event)
        except Exception as e:  # reported in the GUI thread by _poll
            self.error = e
        self.finished = True

    def _on_progress(self, stage, done, total):
        self.progress = (stage, done, total)  # one tuple assignment: atomic for the poller

    def _poll(self):
        stage, done, total = self.progress
        first = self.VISIBILITY_SHARE[bool(self.job.scene.get("render", {}).get("shadows", True))]
        frac = (done / total if total > 0 else 0.0)
        frac = first + (1.0 - first) * frac if stage == "shading" else first * frac
        self.bar.setValue(int(1000 * min(frac, 1.0)))
        if not self.cancel_event.is_set():
            self.bar.setFormat(f"{self.STAGES.get(stage, 'Preparing')} %p%")
        if self.finished:
            self._finish()

    def _finish(self):
        global _current
        self.timer.stop()
        bar = FreeCADGui.getMainWindow().statusBar()
        for w in (self.bar, self.cancel_button):
            bar.removeWidget(w)
            w.deleteLater()
        _current = None
        elapsed = time.monotonic() - self.started
        if self.error is not None:
            from cylinderlight._clib import Cancelled
            if isinstance(self.error, Cancelled):
                bar.showMessage("CylinderLight: render cancelled", 5000)
                FreeCAD.Console.PrintMessage("CylinderLight: render cancelled\n")
            else:
                FreeCAD.Console.PrintError(f"CylinderLight: render failed: {self.error}\n")
                QtGui.QMessageBox.critical(FreeCADGui.getMainWindow(), "CylinderLight",
                                           f"The render failed:\n{self.error}")
            return
        try:
            paths = save_result(self.doc, self.study, self.result)
        except Exception as e:  # e.g. no OpenEXR in FreeCAD's Python, or a read-only folder
            FreeCAD.Console.PrintError(f"CylinderLight: cannot save the result: {e}\n")
            QtGui.QMessageBox.critical(FreeCADGui.getMainWindow(), "CylinderLight",
                                       f"The render finished but cannot be saved:\n{e}")
            return
        bar.showMessage(f"CylinderLight: rendered in {elapsed:.1f} s -> {paths['exr']}", 10000)
        FreeCAD.Console.PrintMessage(f"CylinderLight: rendered in {elapsed:.1f} s, saved "
                                     f"{paths['exr']}\n")
        for w in self.result.report.get("warnings", []):
            FreeCAD.Console.PrintWarning(f"CylinderLight: {w}\n")
        self.on_done(self.result, paths)


def save_result(doc, study, result):
    """Save a new result beside the document, keeping the last one as 'previous'."""
    paths = result_paths(doc, study)
    os.makedirs(os.path.dirname(paths["exr"]), exist_ok=True)
    rotate_results(doc, study)
    result.save(paths["exr"])
    return paths


def start(doc, study, camera, on_done):
    """Prepare (main thread) and start a render of the study (or the document's defaults)."""
    bar = FreeCADGui.getMainWindow().statusBar()
    bar.showMessage("CylinderLight: converting faces to Bezier patches…")
    QtGui.QApplication.processEvents()
    job = api.prepare(study if study is not None else doc, camera=camera)
    rj = RenderJob(doc, study, job, on_done)
    rj.start()
    return rj
