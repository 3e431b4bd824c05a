"""A render in the GUI: shapes converted in the main thread (OCC is not thread-safe next to the 3D
view), the engine run in a worker thread (it releases the GIL in C), progress and a Cancel button in
FreeCAD's status bar, polled by a QTimer so the GUI stays responsive."""
import os
import threading
import time

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from cylinderlight.progress import time_left

from . import api
from .study import rotate_results, result_paths

_current = None  # the running job: one render at a time


def running():
    return _current is not None


def current():
    """The running RenderJob, or None."""
    return _current


class RenderJob(QtCore.QObject):
    """Runs api.Job in a thread; on success saves the result beside the document (the previous
    result moves to the 'previous' slot) and calls on_done(result, paths). With shadows on and
    on_preview given, a preview (half size, no shadows: api.Job.run) is rendered first and passed
    to on_preview(result, note), which shows it with the note and returns its view (or None); it
    is neither saved nor kept."""

    STAGES = {"preview": "Preview", "visibility": "Visible surfaces", "shading": "Shading"}
    # the visible-surface pass's share of a render's time, with and without shadows (as
    # bench/bench_render.py measures it on the shared scenes), so that the bar
    # moves with the time; the shading stage's own progress follows its exact shading
    VISIBILITY_SHARE = {True: 0.03, False: 0.17}
    # the preview's share of a render with shadows (a half-size render without shadows against
    # the full one with them, bench/bench_render.py)
    PREVIEW_SHARE = 0.02
    PREVIEW_NOTE = "Preview: half size, no shadows; the full render {}"

    def __init__(self, doc, study, job, on_done, on_preview=None):
        super().__init__()
        self.doc, self.study, self.job, self.on_done = doc, study, job, on_done
        self.shadows = bool(job.scene.get("render", {}).get("shadows", True))
        self.on_preview = on_preview if self.shadows else None
        self.preview, self.preview_shown, self.preview_view = None, False, None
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
        self.bar = QtGui.QProgressBar()
        # wide enough for the longest text it shows, so that it neither wraps nor clips
        longest = f"{max(self.STAGES.values(), key=len)} 100% · 9999 s left"
        self.bar.setFixedWidth(self.bar.fontMetrics().horizontalAdvance(longest) + 40)
        self.bar.setRange(0, 1000)
        self.bar.setFormat("Rendering %p%")
        self.cancel_button = button("Cancel", "Stop the CylinderLight render", self.cancel)
        add_to_status_bar(self.bar, self.cancel_button)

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
            if self.on_preview:
                self.preview = self.job.run(
                    on_progress=lambda stage, done, total: self._on_progress(
                        "preview", (done + (total if stage == "shading" else 0)), 2 * total),
                    cancel_event=self.cancel_event, preview=True)
            self.result = self.job.run(on_progress=self._on_progress,
                                       cancel_event=self.cancel_event)
        except Exception as e:  # reported in the GUI thread by _poll
            self.error = e
        self.finished = True

    def _on_progress(self, stage, done, total):
        self.progress = (stage, done, total)  # one tuple assignment: atomic for the poller

    def _poll(self):
        stage, done, total = self.progress
        pre = self.PREVIEW_SHARE if self.on_preview else 0.0
        vis = self.VISIBILITY_SHARE[self.shadows] * (1.0 - pre)
        frac = (done / total if total > 0 else 0.0)
        frac = {"preview": pre * frac, "visibility": pre + vis * frac,
                "shading": pre + vis + (1.0 - pre - vis) * frac}.get(stage, 0.0)
        self.bar.setValue(int(1000 * min(frac, 1.0)))
        if not self.cancel_event.is_set():
            left = time_left(time.monotonic() - self.started, frac)
            eta = f" · {left:.0f} s left" if left is not None else ""
            self.bar.setFormat(f"{self.STAGES.get(stage, 'Preparing')} %p%{eta}")
        if self.preview is not None and not self.preview_shown and not self.error:
            self.preview_shown = True
            preview, self.preview = self.preview, None
            try:
                self.preview_view = self.on_preview(preview, self.PREVIEW_NOTE.format("follows"))
            except Exception as e:  # a preview that cannot be shown must not stop the render
                FreeCAD.Console.PrintError(f"CylinderLight: cannot show the preview: {e}\n")
        if self.finished:
            self._finish()

    def _finish(self):
        global _current
        self.timer.stop()
        bar = remove_from_status_bar(self.bar, self.cancel_button)
        _current = None
        elapsed = time.monotonic() - self.started
        if self.error is not None:
            from cylinderlight._clib import Cancelled
            if self.preview_view is not None:  # it said that the full render follows
                try:
                    self.preview_view.set_note(self.PREVIEW_NOTE.format(
                        "was cancelled" if isinstance(self.error, Cancelled) else "failed"))
                except RuntimeError:  # the user closed it
                    pass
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


def button(text, tooltip, slot):
    b = QtGui.QPushButton(text)
    b.setToolTip(tooltip)
    b.clicked.connect(slot)
    return b


def add_to_status_bar(*widgets):
    """Show widgets at the right of FreeCAD's status bar (a render's or live mode's)."""
    bar = FreeCADGui.getMainWindow().statusBar()
    for w in widgets:
        bar.addPermanentWidget(w)


def remove_from_status_bar(*widgets):
    """Remove and delete widgets add_to_status_bar showed; returns the status bar."""
    bar = FreeCADGui.getMainWindow().statusBar()
    for w in widgets:
        bar.removeWidget(w)
        w.deleteLater()
    return bar


def save_result(doc, study, result):
    """Save a new result beside the document, keeping the last one as 'previous'."""
    paths = result_paths(doc, study)
    os.makedirs(os.path.dirname(paths["exr"]), exist_ok=True)
    rotate_results(doc, study)
    result.save(paths["exr"])
    return paths


def start(doc, study, camera, on_done, on_preview=None):
    """Prepare (main thread) and start a render of the study (or the document's defaults);
    on_preview(result, note) shows the preview of a render with shadows (RenderJob)."""
    if camera is None and study is not None:
        from . import letterbox
        letterbox.follow_study(study)  # what of the view the render holds
    bar = FreeCADGui.getMainWindow().statusBar()
    bar.showMessage("CylinderLight: converting faces to Bezier patches…")
    QtGui.QApplication.processEvents()
    try:
        job = api.prepare(study if study is not None else doc, camera=camera)
    finally:
        bar.clearMessage()
    rj = RenderJob(doc, study, job, on_done, on_preview)
    rj.start()
    return rj
