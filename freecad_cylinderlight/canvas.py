"""The image canvas of the image and compare views: an image fitted to the window, or zoomed with
the wheel about the cursor (pixels stay sharp squares when enlarged) and panned by dragging; a
double-click fits it again. It reports the image pixel under the cursor and the pixel clicked."""
import math

from PySide import QtCore, QtGui

ZOOM_PER_NOTCH = math.sqrt(2.0)  # one wheel notch (120 eighths of a degree): half a stop of size
MAX_ZOOM = 64.0  # screen pixels per image pixel
DRAG_THRESHOLD = 4  # screen pixels a press may move and still be a click


class ImageCanvas(QtGui.QWidget):
    """An image fitted (aspect kept) or zoomed and panned; signals the pixel under the cursor
    (hovered: x, y or -1, -1), the pixel clicked, and every change of zoom or pan (view_changed:
    scale, x, y of the image's top-left corner in widget pixels) so that canvases can follow one
    another."""

    hovered = QtCore.Signal(int, int)
    clicked = QtCore.Signal(int, int)
    view_changed = QtCore.Signal(float, float, float)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.image = None
        self.scale = None  # None: fit to the widget; else screen pixels per image pixel
        self.origin = QtCore.QPointF(0, 0)  # the image's top-left corner when zoomed
        self.press = None  # (press position, origin then, dragged) while the left button is down
        self.setMouseTracking(True)
        self.setMinimumSize(160, 120)
        self.setSizePolicy(QtGui.QSizePolicy.Expanding, QtGui.QSizePolicy.Expanding)
        self.setToolTip("Wheel: zoom about the cursor · drag: pan · double-click: fit · "
                        "click: select the face in the 3D view")

    def set_image(self, img):
        """Show a QImage; a zoomed view keeps showing the same part of the scene when the new
        image has another size (a live render at another resolution)."""
        if self.image is not None and self.scale is not None and img.width() != \
                self.image.width():
            self.scale *= self.image.width() / img.width()
        self.image = img
        self.update()

    def fit_scale(self):
        w, h = self.image.width(), self.image.height()
        s = min(self.width() / w, self.height() / h)
        return max(1, math.floor(s)) if s >= 1 else s  # whole pixels when enlarging

    def target(self):
        """(QRectF where the image is drawn, screen pixels per image pixel)."""
        w, h = self.image.width(), self.image.height()
        if self.scale is None:
            s = self.fit_scale()
            return QtCore.QRectF((self.width() - w * s) / 2, (self.height() - h * s) / 2,
                                 w * s, h * s), s
        return QtCore.QRectF(self.origin.x(), self.origin.y(), w * self.scale,
                             h * self.scale), self.scale

    def set_view(self, scale, x, y):
        """Zoom and pan to `scale` with the image's corner at (x, y) (None scale: fit)."""
        self.scale = scale
        self.origin = QtCore.QPointF(x, y)
        self.update()

    def image_pixel(self, pos):
        """The image pixel (x, y) at a widget position, or (-1, -1) off the image."""
        if self.image is None:
            return -1, -1
        rect, s = self.target()
        x = math.floor((pos.x() - rect.x()) / s)
        y = math.floor((pos.y() - rect.y()) / s)
        if 0 <= x < self.image.width() and 0 <= y < self.image.height():
            return x, y
        return -1, -1

    def paintEvent(self, event):
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor(30, 32, 36))
        if self.image is not None:
            rect, s = self.target()
            p.setRenderHint(QtGui.QPainter.SmoothPixmapTransform, s < 1)
            p.drawImage(rect, self.image)
        p.end()

    def wheelEvent(self, event):
        if self.image is None:
            return
        rect, s = self.target()
        pos = event.pos()
        new = min(MAX_ZOOM, max(0.5 * self.fit_scale(),
                                s * ZOOM_PER_NOTCH ** (event.angleDelta().y() / 120.0)))
        # the image point under the cursor stays under it
        ix, iy = (pos.x() - rect.x()) / s, (pos.y() - rect.y()) / s
        self.set_view(new, pos.x() - ix * new, pos.y() - iy * new)
        self.view_changed.emit(new, self.origin.x(), self.origin.y())
        event.accept()

    def mousePressEvent(self, event):
        if event.button() == QtCore.Qt.LeftButton and self.image is not None:
            rect, s = self.target()
            self.press = (event.pos(), rect.topLeft(), s, False)

    def mouseMoveEvent(self, event):
        if self.image is None:
            return
        if self.press is not None:
            start, corner, s, dragged = self.press
            d = event.pos() - start
            if dragged or abs(d.x()) + abs(d.y()) > DRAG_THRESHOLD:
                self.press = (start, corner, s, True)
                self.set_view(s, corner.x() + d.x(), corner.y() + d.y())
                self.view_changed.emit(s, self.origin.x(), self.origin.y())
        self.hovered.emit(*self.image_pixel(event.pos()))

    def mouseReleaseEvent(self, event):
        if self.press is not None and event.button() == QtCore.Qt.LeftButton:
            dragged = self.press[3]
            self.press = None
            x, y = self.image_pixel(event.pos())
            if not dragged and x >= 0:
                self.clicked.emit(x, y)

    def mouseDoubleClickEvent(self, event):
        self.set_view(None, 0, 0)
        self.view_changed.emit(0.0, 0.0, 0.0)  # scale 0: fit

    def leaveEvent(self, event):
        self.hovered.emit(-1, -1)
