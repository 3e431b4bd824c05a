"""The image view: an MDI window inside FreeCAD showing a Result (tone-mapped radiance, diffuse,
specular, illuminance in false colour with a legend, normal, patch id, depth), with an exposure
control, the paper's Fig. 9 overlays, and a read-out of the pixel under the cursor; and the compare
view (before, after, difference, and the numbers of how much changed). The EXR stays the data: the
window shows pictures of its channels (FreeCAD's image module reads no EXR)."""
import math
import os

import numpy as np
import FreeCADGui
from PySide import QtCore, QtGui

from . import views
from .paths import icon

EXPOSURE_STEPS = 10  # slider steps per stop


def qimage(rgb):
    """A QImage owning a copy of a uint8 (H, W, 3) array."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = rgb.shape
    return QtGui.QImage(rgb.tobytes(), w, h, 3 * w, QtGui.QImage.Format_RGB888).copy()


class ImageCanvas(QtGui.QWidget):
    """Paints an image scaled to fit (aspect kept, pixels sharp when enlarged) and reports the
    image pixel under the cursor."""

    hovered = QtCore.Signal(int, int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.image = None
        self.setMouseTracking(True)
        self.setMinimumSize(160, 120)
        self.setSizePolicy(QtGui.QSizePolicy.Expanding, QtGui.QSizePolicy.Expanding)

    def set_image(self, img):
        self.image = img
        self.update()

    def _target(self):
        w, h = self.image.width(), self.image.height()
        s = min(self.width() / w, self.height() / h)
        if s >= 1:  # enlarge by whole pixels so every image pixel stays square
            s = max(1, math.floor(s))
        tw, th = w * s, h * s
        return QtCore.QRectF((self.width() - tw) / 2, (self.height() - th) / 2, tw, th), s

    def paintEvent(self, event):
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor(30, 32, 36))
        if self.image is not None:
            rect, s = self._target()
            p.setRenderHint(QtGui.QPainter.SmoothPixmapTransform, s < 1)
            p.drawImage(rect, self.image)
        p.end()

    def mouseMoveEvent(self, event):
        if self.image is None:
            return
        rect, s = self._target()
        pos = event.pos()
        x = int((pos.x() - rect.x()) / s)
        y = int((pos.y() - rect.y()) / s)
        inside = 0 <= x < self.image.width() and 0 <= y < self.image.height()
        self.hovered.emit(x if inside else -1, y if inside else -1)

    def leaveEvent(self, event):
        self.hovered.emit(-1, -1)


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


def _readout(result, x, y):
    """The read-out text of pixel (x, y): object, patch, u, v, lux, radiance."""
    ch = result.channels
    if x < 0:
        return "Move the cursor over the image to read\npatch, u, v, illuminance and radiance."
    pid = int(ch["patch.id"][y, x])
    if pid < 0:
        return f"({x}, {y})   background\n"
    obj = result.object_at(pid)
    name = f"{obj['label']}, " if obj else ""
    lum = float((ch["R"][y, x] + ch["G"][y, x] + ch["B"][y, x]) / 3)
    spec = float((ch["specular.R"][y, x] + ch["specular.G"][y, x] + ch["specular.B"][y, x]) / 3)
    return (f"({x}, {y})   {name}patch {pid}   u {ch['uv.U'][y, x]:.4f}   "
            f"v {ch['uv.V'][y, x]:.4f}\nE {ch['illuminance.Y'][y, x]:.1f} lx   L {lum:.3g} cd/m² "
            f"(specular {spec:.3g})   depth {ch['depth.Z'][y, x]:.1f} mm")


class ChannelControls(QtGui.QWidget):
    """Channel choice, exposure (stops around the automatic exposure) and Fig. 9 overlays."""

    changed = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        lay = QtGui.QGridLayout(self)
        lay.setContentsMargins(6, 4, 6, 2)
        lay.setVerticalSpacing(2)
        self.channel = QtGui.QComboBox()
        self.channel.addItems(views.CHANNELS)
        self.channel.setToolTip("Channel of the EXR to show")
        self.exposure = QtGui.QSlider(QtCore.Qt.Horizontal)
        self.exposure.setRange(-6 * EXPOSURE_STEPS, 6 * EXPOSURE_STEPS)
        self.exposure.setMinimumWidth(120)
        self.exposure.setToolTip("Exposure in stops relative to the automatic exposure "
                                 "(99th percentile of the lit pixels = white); double-click: 0")
        self.ev = QtGui.QLabel("±0.0 EV")
        self.ev.setMinimumWidth(56)
        self.edges = QtGui.QCheckBox("Patch edges")
        self.params = QtGui.QCheckBox("Parameter lines")
        self.contours = QtGui.QCheckBox("Contours")
        self.edges.setToolTip("Boundaries between patches (the paper's Fig. 9a)")
        self.params.setToolTip("Lines of constant u and v at 1/8 steps on each patch")
        self.contours.setToolTip("Contour lines of the shown quantity: isophotes of the radiance, "
                                 "iso-lux lines of the illuminance")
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
        lay.addLayout(top, 0, 0)
        lay.addLayout(bottom, 1, 0)
        self.channel.currentIndexChanged.connect(self._channel_changed)
        self.exposure.valueChanged.connect(self._exposure_changed)

    def _channel_changed(self, i):
        self.exposure.setEnabled(self.channel.currentText() in ("Radiance", "Diffuse", "Specular"))
        self.changed.emit()

    def _exposure_changed(self, v):
        self.ev.setText(f"{v / EXPOSURE_STEPS:+.1f} EV")
        self.changed.emit()

    def mouseDoubleClickEvent(self, event):
        self.exposure.setValue(0)

    def stops(self):
        return self.exposure.value() / EXPOSURE_STEPS

    def picture(self, result, value_limits=None, reference=None):
        """The picture of a result for the current choices, and its legend. reference: the result
        whose automatic exposure applies (the compare view shows both at the same exposure, else
        a uniform change would not show)."""
        ch = result.channels
        name = self.channel.currentText()
        exposure = None
        if name in ("Radiance", "Diffuse", "Specular"):
            base = reference if reference is not None else result
            exposure = views.auto_exposure(base.channels) * 2.0 ** self.stops()
        img, legend = views.picture(ch, name, exposure, value_limits)
        if self.contours.isChecked():
            v = views.scalar(ch, name)
            if v is None:
                v = views.scalar(ch, "Radiance")
            lo, hi = legend[:2] if legend else views.value_range(v, views.coverage(ch))
            img = views.overlay(img, views.contours(v, ch, np.linspace(lo, hi, 12)[1:-1]),
                                (255, 255, 255))
        if self.params.isChecked():
            img = views.overlay(img, views.iso_parameter_lines(ch), (110, 200, 255))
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
    """One result in an MDI window."""

    def __init__(self, result, path, title, note=None):
        super().__init__()
        self.result, self.path = result, path
        self.setWindowTitle(title)
        self.setWindowIcon(QtGui.QIcon(icon("ShowResult.svg")))
        self.controls = ChannelControls()
        self.canvas = ImageCanvas()
        self.legend = Legend()
        self.readout = QtGui.QLabel()
        self.readout.setTextInteractionFlags(QtCore.Qt.TextSelectableByMouse)
        self.info = QtGui.QLabel()
        self.set_note(note)
        self.info.setToolTip(f"Saved as {path}" if path else "")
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
        self.controls.changed.connect(self.redraw)
        self.canvas.hovered.connect(self.hover)
        self.hover(-1, -1)
        self.redraw()

    def set_note(self, note):
        self.info.setText((note + "   ·   " if note else "") + _summary(self.result))

    def redraw(self):
        img, legend = self.controls.picture(self.result)
        self.canvas.set_image(qimage(img))
        self.legend.set_range(legend)

    def hover(self, x, y):
        self.readout.setText(_readout(self.result, x, y))


class CompareView(QtGui.QWidget):
    """Before and after side by side, their signed difference, and the numbers."""

    def __init__(self, before, after, title):
        super().__init__()
        self.before, self.after = before, after
        self.setWindowTitle(title)
        self.setWindowIcon(QtGui.QIcon(icon("Compare.svg")))
        self.rel, self.stats = views.difference(before.channels, after.channels)
        self.controls = ChannelControls()
        self.canvases = [ImageCanvas() for _ in range(3)]
        grid = QtGui.QGridLayout()
        for k, (name, c) in enumerate(zip(("Before", "After", "Difference (red brighter, blue "
                                           "darker; ±20 % of white)"), self.canvases)):
            t = QtGui.QLabel(name)
            t.setAlignment(QtCore.Qt.AlignCenter)
            grid.addWidget(t, 0, k)
            grid.addWidget(c, 1, k)
            c.hovered.connect(self.hover)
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
            img, _ = self.controls.picture(r, limits, reference=self.before)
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


def show_result(result, path, doc, study, note=None):
    """The result in the study's image view (replacing the one shown); note: a line before its
    summary (a preview says what it leaves out)."""
    name = study.Label if study is not None else doc.Label
    return _show(ImageView(result, path, f"CylinderLight – {name}", note))


def show_compare(before, after, path_before, path_after):
    name = os.path.splitext(os.path.basename(path_after))[0]
    return _show(CompareView(before, after, f"CylinderLight compare – {name}"))
