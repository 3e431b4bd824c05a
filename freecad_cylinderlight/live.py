"""Live mode: while the user orbits, the image view follows the 3D view with renders without
shadows, each kept near LiveMode.TARGET_S by choosing its size from the last update's time; when
the view rests, the study's full render (shadows and all, saved as the Render command saves it)
follows; Stop ends the mode at once (the running render is cancelled).

The faces are converted once, when the mode starts (in the main thread, as OCC requires); each
update only changes the camera of that converted scene. The 3D view's pose is polled by a QTimer
(every change counts, whatever moved the camera: mouse, navigation cube, a script)."""
import threading
import time

import FreeCAD
from PySide import QtCore, QtGui

from . import api, renderjob
from .pacing import next_width

_current = None  # the running live mode


def running():
    return _current is not None


def current():
    """The running LiveMode, or None."""
    return _current


def pose(view):
    """What the render of a view depends on: camera type, position, orientation, height (angle),
    focal distance and the viewport's size."""
    node = view.getCameraNode()
    kind = view.getCameraType()
    height = node.heightAngle.getValue() if kind == "Perspective" else node.height.getValue()
    return (kind, tuple(node.position.getValue().getValue()),
            tuple(node.orientation.getValue().getValue()), height,
            node.focalDistance.getValue(), tuple(view.getSize()))


class LiveMode(QtCore.QObject):
    TARGET_S = 0.25  # the engine's time per update: with drawing, an update within about 0.3 s
    REST_S = 0.6  # the view unchanged this long after an update: the full render starts
    POLL_MS = 40
    MIN_WIDTH = 32
    START_WIDTH = 160
    NOTE = "Live: {w} × {h}, no shadows, {t:.2f} s; the full render follows when the view rests"

    def __init__(self, doc, study, show):
        """show(result, path, note): shows a result in the study's image view (viewer)."""
        super().__init__()
        from .scenebuild import study_settings
        self.doc, self.study, self.show = doc, study, show
        self.view = api.view_3d(doc)
        if self.view is None:
            raise ValueError("live mode needs a 3D view of the document")
        settings = study_settings(study)
        self.size = (settings["width"], settings["height"])
        self.job = api.prepare(study if study is not None else doc, camera="view")
        from . import letterbox
        letterbox.show(doc, *self.size)
        self.width = min(self.START_WIDTH, self.size[0])
        self.thread = self.cancel_event = self.full = None
        self.result = self.error = None
        self.seen_pose = self.shown_pose = self.full_pose = None
        self.last_change = time.monotonic()
        self.updates = []  # (seconds from the pose change to the shown image, engine s, w, h)
        self.timer = QtCore.QTimer(self)
        self.timer.setInterval(self.POLL_MS)
        self.timer.timeout.connect(self._poll)
        self.label = QtGui.QLabel("CylinderLight live")
        self.stop_button = renderjob.button(
            "Stop live", "End live mode now (the running render is cancelled)", self.stop)
        renderjob.add_to_status_bar(self.label, self.stop_button)

    def start(self):
        global _current
        _current = self
        self.timer.start()

    def stop(self):
        """End the mode now: the live render and a full render it started are cancelled."""
        global _current
        self.timer.stop()
        if self.cancel_event is not None:
            self.cancel_event.set()
        if self.full is not None and self.full is renderjob.current():
            self.full.cancel()
        bar = renderjob.remove_from_status_bar(self.label, self.stop_button)
        if _current is self:
            _current = None
        bar.showMessage("CylinderLight: live mode stopped", 3000)

    def busy(self):
        return self.thread is not None and self.thread.is_alive()

    def _poll(self):
        try:
            self._step()
        except Exception as e:  # e.g. the 3D view was closed: end the mode, say why, once
            FreeCAD.Console.PrintError(f"CylinderLight live mode stopped: {e}\n")
            self.stop()

    def _step(self):
        now_pose = pose(self.view)
        now = time.monotonic()
        if self.thread is not None and not self.thread.is_alive():
            self._shown()
        if now_pose != self.seen_pose:
            self.seen_pose, self.last_change = now_pose, now
        if self.busy():
            return
        if now_pose != self.shown_pose:
            if self.full is not None and self.full is renderjob.current():
                self.full.cancel()  # the view moved on: live again
            self._render(now_pose)
        elif (now_pose != self.full_pose and now - self.last_change >= self.REST_S
              and renderjob.current() is None):
            self._full_render(now_pose)

    def _live_size(self):
        return self.width, max(8, round(self.width * self.size[1] / self.size[0]))

    def _render(self, now_pose):
        from .camera import view_camera
        w, h = self._live_size()
        scene = dict(self.job.scene, camera=view_camera(self.view, w, h),
                     render=dict(self.job.scene["render"], shadows=False, antialias=1))
        job = api.Job(scene, self.job.warnings, self.job.objects)
        self.cancel_event = threading.Event()
        self.result = self.error = None
        self.pending = (now_pose, self.last_change, w, h)
        cancel = self.cancel_event

        def work():
            t = time.monotonic()
            try:
                self.result = job.run(cancel_event=cancel)
            except Exception as e:  # Cancelled included: reported by _shown
                self.error = e
            self.engine_s = time.monotonic() - t

        self.thread = threading.Thread(target=work, name="CylinderLight live", daemon=True)
        self.thread.start()

    def _shown(self):
        """The live render finished: show it, and size the next one from its time
        (pacing.next_width)."""
        self.thread = None
        pose_rendered, changed_at, w, h = self.pending
        if self.error is not None:
            from cylinderlight._clib import Cancelled
            if not isinstance(self.error, Cancelled):
                FreeCAD.Console.PrintError(f"CylinderLight live: {self.error}\n")
                self.stop()
            return
        self.show(self.result, None, self.NOTE.format(w=w, h=h, t=self.engine_s))
        self.shown_pose = pose_rendered
        self.updates.append((time.monotonic() - changed_at, self.engine_s, w, h))
        self.width = next_width(w, self.engine_s, self.TARGET_S, self.MIN_WIDTH, self.size[0])
        self.label.setText(f"CylinderLight live: {w} × {h} in {self.engine_s:.2f} s")

    def _full_render(self, now_pose):
        """The view rests: the study's render at its own size and settings, through RenderJob
        (progress, Cancel, saved beside the document, shown in the image view)."""
        from .camera import view_camera
        scene = dict(self.job.scene, camera=view_camera(self.view, *self.size))
        job = api.Job(scene, self.job.warnings, self.job.objects)
        self.full_pose = now_pose
        self.full = renderjob.RenderJob(
            self.doc, self.study, job, lambda result, paths: self.show(result, paths["exr"], None))
        self.full.start()


def toggle(doc, study, show):
    """Start live mode on a document's 3D view, or stop the running one; returns it (None when
    stopped)."""
    if _current is not None:
        _current.stop()
        return None
    mode = LiveMode(doc, study, show)
    mode.start()
    return mode
