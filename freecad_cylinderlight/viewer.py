"""The image view: an MDI window inside FreeCAD showing a Result (tone-mapped radiance, diffuse,
specular, illuminance in false colour with a legend, normal, patch id, depth), with an exposure
control, the paper's Fig. 9 overlays, and a read-out of the pixel under the cursor; and the compare
view (before, after, difference, and the numbers of how much changed). The EXR stays the data: the
window shows pictures of its channels (FreeCAD's image module reads no EXR)."""
import os

import numpy as np
import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from cylinderlight.compare import difference

from . import views
from .canvas import ImageCanvas
from .paths import icon

EXPOSURE_STEPS = 10  # slider steps per EV
EXPOSURE_RANGE = 8  # EV either side of the result's own exposure
PARAMETER_LINE_SPACING = 12  # screen-independent: image pixels between parameter lines at least


def qimage(rgb):
    """A QImage owning a copy of a uint8 (H, W, 3) array."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    return QtGui.QImage(rgb.tobytes(), w, h, 3 * w, QtGui.QImage.Format_RGB888).copy()


class Legend(QtGui.QWidget):
    """A vertical false-colour bar with round tick values and the unit."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.range = None
        self.setFixedWidth(92)

    def set_range(self, legend):
        self.range = legend
        self.setVisible(legend is not None)
        self.update()

    def paintEvent(self, event):
        if self.range is None:
            return
        lo, hi, unit = self.range
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.Antialiasing)
        fm = p.fontMetrics()
        top, bottom = fm.height() + 14, self.height() - 12
        bar = QtCore.QRect(8, top, 18, bottom - top)
        grad = QtGui.QLinearGradient(0, bar.bottom(), 0, bar.top())
        for t in np.linspace(0, 1, 17):
            r, g, b = views.colour_scale(t)
            grad.setColorAt(float(t), QtGui.QColor(int(r), int(g), int(b)))
        p.fillRect(bar, grad)
        p.setPen(self.palette().color(QtGui.QPalette.WindowText))
        p.drawRect(bar)
        p.drawText(QtCore.QRect(0, 2, self.width(), fm.height() + 6), QtCore.Qt.AlignCenter,
                   unit)
        for t in views.nice_ticks(lo, hi):
            y = bar.bottom() - (t - lo) / (hi - lo) * bar.height()
            p.drawLine(bar.right(), int(y), bar.right() + 5, int(y))
            p.drawText(bar.right() + 8, int(y + fm.ascent() / 2 - 1), f"{t:g}")
        p.end()


def surface_name(result, pid):
    """What the user calls the surface of patch id pid: "<object label>, Face12" for a CAD face
    (the name FreeCAD's selection and property view use), "<label>, patch 5" for a Bezier model
    without faces."""
    obj, face = result.face_at(pid)
    if obj is None:
        return f"patch {pid}"
    return f"{obj['label']}, " + (face or f"patch {pid - obj['first']}")


def _readout(result, x, y):
    """The read-out text of pixel (x, y): object and CAD face, u, v, lux, radiance."""
    ch = result.channels
    if x < 0:
        return ("Move the cursor over the image to read face, u, v, illuminance and radiance; "
                "click to select the face.\n")
    pid = int(ch["patch.id"][y, x])
    if pid < 0:
        return f"({x}, {y})   background\n"
    lum = float((ch["R"][y, x] + ch["G"][y, x] + ch["B"][y, x]) / 3)
    spec = float((ch["specular.R"][y, x] + ch["specular.G"][y, x] + ch["specular.B"][y, x]) / 3)
    return (f"({x}, {y})   {surface_name(result, pid)}   u {ch['uv.U'][y, x]:.4f}   "
            f"v {ch['uv.V'][y, x]:.4f}\nE {ch['illuminance.Y'][y, x]:.1f} lx   L {lum:.3g} cd/m² "
            f"(specular {spec:.3g})   depth {ch['depth.Z'][y, x]:.1f} mm")


def select_face(result, doc_name, x, y):
    """Select the CAD face seen at pixel (x, y) in the 3D view (FreeCADGui.Selection; the whole
    object when its patches name no face); returns (object name, face name or None), or None on
    the background or when the object is not in the document."""
    pid = int(result.channels["patch.id"][y, x])
    obj, face = result.face_at(pid) if pid >= 0 else (None, None)
    FreeCADGui.Selection.clearSelection()
    if obj is None or doc_name is None:
        return None
    doc = FreeCAD.getDocument(doc_name) if doc_name in FreeCAD.listDocuments() else None
    if doc is None or doc.getObject(obj["name"]) is None:
        return None
    FreeCADGui.Selection.addSelection(doc.Name, obj["name"], face or "")
    return obj["name"], face


class ChannelControls(QtGui.QWidget):
    """Channel choice, exposure (EV at ISO 100, the PNG's tone map) and Fig. 9 overlays."""

    changed = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        # narrower than its rows, the controls are cut at the right rather than widening the
        # window (an image view tiled beside the 3D view in live mode)
        self.setSizePolicy(QtGui.QSizePolicy.Ignored, QtGui.QSizePolicy.Preferred)
        lay = QtGui.QGridLayout(self)
        lay.setContentsMargins(6, 4, 6, 2)
        lay.setVerticalSpacing(2)
        self.channel = QtGui.QComboBox()
        self.channel.addItems(views.CHANNELS)
        self.channel.setToolTip("Channel of the EXR to show")
        self.base_ev = None
        self.base_name = "PNG"  # what the result's own exposure is: its PNG's, or automatic
        self.exposure = QtGui.QSlider(QtCore.Qt.Horizontal)
        self.exposure.setMinimumWidth(120)
        self.exposure.setToolTip("Exposure in EV (ISO 100): white is 1.2 · 2^EV cd/m², "
                                 "linear below (the PNG's tone map, README); it starts at the "
                                 "PNG's exposure, stored in the EXR; double-click: back to it")
        self.ev = QtGui.QLabel()
        self.ev.setMinimumWidth(self.ev.fontMetrics().horizontalAdvance("EV -10.0 (PNG)") + 4)
        self.edges = QtGui.QCheckBox("Patch edges")
        self.params = QtGui.QCheckBox("Parameter lines")
        self.contours = QtGui.QCheckBox("Isophotes")
        self.edges.setToolTip("Boundaries between patches (the paper's Fig. 9a)")
        self.params.setToolTip("Lines of constant u and v on each patch, at 1/2, 1/4 or 1/8 "
                               f"steps: as fine as keeps them {PARAMETER_LINE_SPACING} pixels "
                               "apart")
        top = QtGui.QHBoxLayout()
        for w in (QtGui.QLabel("Channel"), self.channel):
            top.addWidget(w)
        top.addSpacing(12)
        for w in (QtGui.QLabel("Exposure"), self.exposure, self.ev):
            top.addWidget(w)
        top.addStretch(1)
        bottom = QtGui.QHBoxLayout()
        bottom.addWidget(QtGui.QLabel("Overlays"))
        bottom.addSpacing(6)
        for w in (self.edges, self.params, self.contours):
            bottom.addWidget(w)
            w.toggled.connect(self.changed)
        bottom.addStretch(1)
        self.bottom = bottom
        lay.addLayout(top, 0, 0)
        lay.addLayout(bottom, 1, 0)
        self.set_base_ev(0.0)
        self._channel_changed(0)
        self.channel.currentIndexChanged.connect(self._channel_changed)
        self.exposure.valueChanged.connect(self._exposure_changed)

    def add_button(self, button):
        """A button at the end of the controls' second row."""
        self.bottom.addWidget(button)

    def set_base_ev(self, ev, keep_offset=True):
        """The result's own exposure (its PNG's): the slider centres on it and keeps the user's
        offset from the last one (a live view's exposure follows each update's), or, with
        keep_offset False, shows it."""
        offset = 0.0 if self.base_ev is None or not keep_offset else \
            self.ev_value() - self.base_ev
        self.base_ev = float(ev)
        self.exposure.blockSignals(True)
        self.exposure.setRange(round((ev - EXPOSURE_RANGE) * EXPOSURE_STEPS),
                               round((ev + EXPOSURE_RANGE) * EXPOSURE_STEPS))
        self.exposure.setValue(round((ev + offset) * EXPOSURE_STEPS))
        self.exposure.blockSignals(False)
        self._label()

    def ev_value(self):
        # as 32-bit, the EV an EXR header keeps and a saved PNG is drawn at (imageio.save_render):
        # the view and the PNG then use the very same scale
        return float(np.float32(self.exposure.value() / EXPOSURE_STEPS))

    def _label(self):
        ev = self.ev_value()
        same = abs(ev - self.base_ev) < 0.5 / EXPOSURE_STEPS
        self.ev.setText(f"EV {ev:.1f}" + (f" ({self.base_name})" if same else ""))

    def _channel_changed(self, i):
        name = self.channel.currentText()
        self.exposure.setEnabled(name in ("Radiance", "Diffuse", "Specular"))
        what = views.contoured(name)
        self.contours.setText(what[0])
        self.contours.setToolTip(what[1])
        self.changed.emit()

    def _exposure_changed(self, v):
        self._label()
        self.changed.emit()

    def mouseDoubleClickEvent(self, event):
        self.exposure.setValue(round(self.base_ev * EXPOSURE_STEPS))

    def picture(self, result, value_limits=None):
        """The picture of a result for the current choices, and its legend. The exposure is the
        slider's (the compare view shows both results at the same exposure, else a uniform
        change would not show)."""
        ch = result.channels
        name = self.channel.currentText()
        img, legend = views.picture(ch, name, self.ev_value(), value_limits)
        if self.contours.isChecked():
            v = views.scalar(ch, views.contoured(name)[2])
            lo, hi = legend[:2] if legend else views.value_range(v, views.coverage(ch))
            img = views.overlay(img, views.contours(v, ch, np.linspace(lo, hi, 12)[1:-1]),
                                (255, 255, 255))
        if self.params.isChecked():
            img = views.overlay(img, views.iso_parameter_lines(ch, PARAMETER_LINE_SPACING),
                                (110, 200, 255))
        if self.edges.isChecked():
            img = views.overlay(img, views.patch_boundaries(ch), (255, 196, 0))
        return img, legend


def _summary(result):
    rep = result.report
    h, w = result.shape
    parts = [f"{w} × {h}"]
    t = rep.get("time_s", {}).get("total")
    if t is not None:
        parts.append(f"{t:.1f} s")
    counts = rep.get("counts", {})
    if "patches" in counts:
        parts.append(f"{counts['patches']} patches")
    if counts.get("tubes"):
        parts.append(f"{counts['tubes']} tubes")
    if counts.get("point_lights"):
        parts.append(f"{counts['point_lights']} point lights")
    s = rep.get("settings", {})
    if "tolerance" in s:
        parts.append(f"AA {s.get('antialias')}, tolerance {s['tolerance']:g}")
    lux = result.channels["illuminance.Y"][views.coverage(result.channels)]
    lux = lux[np.isfinite(lux)]
    if lux.size:
        parts.append(f"E mean {lux.mean():.0f} lx, min {lux.min():.0f}, max {lux.max():.0f}")
    return "   ·   ".join(parts)


class ImageView(QtGui.QWidget):
    """One result in an MDI window; doc_name: the document whose faces a click selects."""

    def __init__(self, result, path, title, note=None, doc_name=None):
        super().__init__()
        self.doc_name = doc_name
        self.setWindowTitle(title)
        self.setWindowIcon(QtGui.QIcon(icon("ShowResult.svg")))
        self.controls = ChannelControls()
        self.canvas = ImageCanvas()
        self.legend = Legend()
        self.readout = QtGui.QLabel()
        self.readout.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
        # a long read-out is cut at the right rather than widening the window
        self.readout.setSizePolicy(QtGui.QSizePolicy.Ignored, QtGui.QSizePolicy.Preferred)
        self.info = QtGui.QLabel()
        self.info.setStyleSheet("color: palette(mid)")
        self.info.setWordWrap(True)
        mid = QtGui.QHBoxLayout()
        mid.setContentsMargins(0, 0, 0, 0)
        mid.addWidget(self.canvas, 1)
        mid.addWidget(self.legend)
        lay = QtGui.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 4)
        lay.setSpacing(2)
        lay.addWidget(self.controls)
        lay.addLayout(mid, 1)
        for label in (self.readout, self.info):
            label.setContentsMargins(8, 0, 8, 0)
            lay.addWidget(label)
        self.save_png = QtGui.QPushButton("Save PNG")
        self.save_png.setToolTip("Write the result's PNG again at the exposure shown (and keep "
                                 "that EV in the EXR's header), so that the PNG is what you see")
        self.save_png.clicked.connect(self.write_png)
        self.controls.add_button(self.save_png)
        self.controls.changed.connect(self.redraw)
        self.canvas.hovered.connect(self.hover)
        self.canvas.clicked.connect(self.select)
        self.set_result(result, path, note)

    def set_result(self, result, path=None, note=None):
        """Show another result in this window (a live update, the full render after a preview),
        keeping the channel, overlays, zoom and the exposure's offset from the result's own."""
        self.result, self.path = result, path
        self.info.setToolTip(f"Saved as {path}" if path else "")
        self.save_png.setEnabled(bool(path))  # a preview or live update is not saved
        self.controls.base_name = "PNG" if path else "auto"
        self.set_note(note)
        self.controls.set_base_ev(result.exposure_ev)
        self.hover(-1, -1)
        self.redraw()

    def set_note(self, note):
        self.info.setText((note + "   ·   " if note else "") + _summary(self.result))

    def write_png(self):
        """The saved result's EXR and PNG written again (whole or not at all) with the exposure
        shown; that exposure becomes the result's."""
        if not self.path:
            return
        from cylinderlight.imageio import save_render
        ev = self.controls.ev_value()
        try:
            ev = save_render(self.path, os.path.splitext(self.path)[0] + ".png",
                             self.result.channels, ev)
        except Exception as e:  # e.g. a read-only folder
            QtGui.QMessageBox.warning(self, "CylinderLight", f"Cannot write the PNG: {e}")
            return
        self.result.exposure_ev = ev
        self.controls.set_base_ev(ev, keep_offset=False)
        FreeCADGui.getMainWindow().statusBar().showMessage(
            f"CylinderLight: {os.path.splitext(self.path)[0]}.png written at EV {ev:.1f}", 5000)

    def redraw(self):
        img, legend = self.controls.picture(self.result)
        self.canvas.set_image(qimage(img))
        self.legend.set_range(legend)

    def hover(self, x, y):
        self.readout.setText(_readout(self.result, x, y))

    def select(self, x, y):
        select_face(self.result, self.doc_name, x, y)


class CompareView(QtGui.QWidget):
    """Before and after side by side, their signed difference, and the numbers; the three
    canvases zoom and pan together."""

    def __init__(self, before, after, title, doc_name=None):
        super().__init__()
        self.before, self.after, self.doc_name = before, after, doc_name
        self.setWindowTitle(title)
        self.setWindowIcon(QtGui.QIcon(icon("Compare.svg")))
        self.rel, self.stats = difference(before.channels, after.channels)
        self.controls = ChannelControls()
        self.controls.set_base_ev(before.exposure_ev)
        self.canvases = [ImageCanvas() for _ in range(3)]
        grid = QtGui.QGridLayout()
        for k, (name, c) in enumerate(zip(("Before", "After", "Difference (red brighter, blue "
                                           "darker; ±20 % of white)"), self.canvases)):
            t = QtGui.QLabel(name)
            t.setAlignment(QtCore.Qt.AlignCenter)
            grid.addWidget(t, 0, k)
            grid.addWidget(c, 1, k)
            c.hovered.connect(self.hover)
            c.clicked.connect(lambda x, y, r=(before, after, after)[k]:
                              select_face(r, self.doc_name, x, y))
            c.view_changed.connect(lambda s, x, y, me=c: self.follow(me, s, x, y))
        grid.setRowStretch(1, 1)
        self.readout = QtGui.QLabel()
        self.numbers = QtGui.QLabel(self._numbers_text())
        self.numbers.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
        lay = QtGui.QVBoxLayout(self)
        lay.addWidget(self.controls)
        lay.addLayout(grid, 1)
        lay.addWidget(self.readout)
        lay.addWidget(self.numbers)
        self.controls.changed.connect(self.redraw)
        self.hover(-1, -1)
        self.redraw()

    def follow(self, source, scale, x, y):
        """The other canvases take the zoom and pan of the one the user moved."""
        for c in self.canvases:
            if c is not source:
                c.set_view(scale or None, x, y)

    def _numbers_text(self):
        s = self.stats
        ea, eb = s["illuminance_mean_before"], s["illuminance_mean_after"]
        de = f" ({100 * (eb - ea) / ea:+.1f} %)" if ea > 0 else ""
        return (f"Radiance change over {s['pixels_compared']} pixels, relative to the stripe white "
                f"({s['radiance_white']:.3g} cd/m²): mean {100 * s['mean_abs_change']:.2f} %, "
                f"RMS {100 * s['rms_change']:.2f} %, max {100 * s['max_change']:.1f} %; "
                f"{100 * s['pixels_changed_1pct']:.1f} % of pixels changed by more than 1 %.\n"
                f"Illuminance mean {ea:.1f} → {eb:.1f} lx{de}.   Silhouette changed in "
                f"{s['coverage_changed_pixels']} pixels, visible patch in "
                f"{s['patch_changed_pixels']}.")

    def redraw(self):
        name = self.controls.channel.currentText()
        limits = None
        if name in views.FALSE_COLOUR:  # one scale for both, so colours compare
            va = views.scalar(self.before.channels, name)
            vb = views.scalar(self.after.channels, name)
            la = views.value_range(va, views.coverage(self.before.channels))
            lb = views.value_range(vb, views.coverage(self.after.channels))
            limits = (min(la[0], lb[0]), max(la[1], lb[1]))
        for c, r in zip(self.canvases, (self.before, self.after)):
            img, _ = self.controls.picture(r, limits)
            c.set_image(qimage(img))
        mask = views.coverage(self.before.channels) & views.coverage(self.after.channels)
        self.canvases[2].set_image(qimage(views.difference_picture(self.rel, mask)))

    def hover(self, x, y):
        if x < 0:
            self.readout.setText("Move the cursor over an image to read both results.")
            return
        a, b = _readout(self.before, x, y), _readout(self.after, x, y)
        self.readout.setText(f"Before: {a.replace(chr(10), '   ')}\n"
                             f"After:  {b.replace(chr(10), '   ')}")


def _mdi():
    return FreeCADGui.getMainWindow().findChild(QtGui.QMdiArea)


def _show(widget):
    """Add a widget as an MDI sub-window (replacing one with the same title) and activate it."""
    area = _mdi()
    for sub in area.subWindowList():
        if sub.windowTitle() == widget.windowTitle():
            sub.close()
    sub = area.addSubWindow(widget)
    sub.setAttribute(QtCore.Qt.WA_DeleteOnClose)
    sub.showMaximized()
    area.setActiveSubWindow(sub)
    return widget


def show_result(result, path, doc, study, note=None, tile=False):
    """The result in the study's image view: an open one shows it in place (its channel, zoom
    and overlays kept), else a new one opens; note: a line before its summary (a preview says
    what it leaves out); tile: lay the image view beside the 3D view (live mode) when it hides
    it."""
    name = study.Label if study is not None else doc.Label
    title = f"CylinderLight – {name}"
    area = _mdi()
    view = next((sub.widget() for sub in area.subWindowList()
                 if sub.windowTitle() == title and isinstance(sub.widget(), ImageView)), None)
    if view is not None:
        view.set_result(result, path, note)
    else:
        view = _show(ImageView(result, path, title, note, doc.Name))
    if tile and (area.viewMode() == QtGui.QMdiArea.TabbedView or
                 any(sub.isMaximized() for sub in area.subWindowList())):
        area.setViewMode(QtGui.QMdiArea.SubWindowView)
        for sub in area.subWindowList():
            sub.showNormal()
        area.tileSubWindows()
    return view


def show_compare(before, after, path_before, path_after, doc=None):
    name = os.path.splitext(os.path.basename(path_after))[0]
    return _show(CompareView(before, after, f"CylinderLight compare – {name}",
                             doc.Name if doc is not None else None))
