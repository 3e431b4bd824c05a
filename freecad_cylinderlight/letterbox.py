"""The render's frame in the 3D view: a study renders Width x Height pixels whatever the view's
shape, showing the largest centred rectangle of that aspect (camera.view_camera); the bands of
the view outside it are shaded, so the user sees what the render will hold."""
from PySide import QtCore, QtGui

BAND = QtGui.QColor(0, 0, 0, 110)
EDGE = QtGui.QColor(255, 196, 0, 200)


def frame(width, height, aspect):
    """The largest rectangle of `aspect` (width / height) centred in a width x height area, as
    (x, y, w, h) floats."""
    w = min(float(width), height * aspect)
    h = w / aspect
    return (width - w) / 2.0, (height - h) / 2.0, w, h


class Letterbox(QtGui.QWidget):
    """A transparent widget over a 3D view's viewer, shading the bands outside the frame; mouse
    events pass through to the viewer."""

    def __init__(self, viewer):
        super().__init__(viewer)
        self.setObjectName("CylinderLightLetterbox")
        self.aspect = None
        self.setAttribute(QtCore.Qt.WA_TransparentForMouseEvents)
        self.setAttribute(QtCore.Qt.WA_NoSystemBackground)
        viewer.installEventFilter(self)
        self.setGeometry(viewer.rect())

    def set_aspect(self, aspect):
        self.aspect = aspect
        self.show()
        self.raise_()
        self.update()

    def frame(self):
        return frame(self.width(), self.height(), self.aspect)

    def eventFilter(self, obj, event):
        if event.type() == QtCore.QEvent.Resize:
            self.setGeometry(obj.rect())
        return False

    def paintEvent(self, event):
        if not self.aspect:
            return
        x, y, w, h = self.frame()
        inner = QtCore.QRectF(x, y, w, h)
        p = QtGui.QPainter(self)
        path = QtGui.QPainterPath()
        path.addRect(QtCore.QRectF(self.rect()))
        path.addRect(inner)  # odd-even fill: everything but the frame
        p.fillPath(path, BAND)
        p.setPen(QtGui.QPen(EDGE, 1))
        p.drawRect(inner.adjusted(0, 0, -1, -1))
        p.end()


def _viewer_widget(doc):
    """The Qt widget of a document's 3D view's viewer (api.view_3d), or None."""
    from .api import view_3d
    view = view_3d(doc)
    return view.graphicsView() if view is not None and hasattr(view, "graphicsView") else None


def show(doc, width, height):
    """Shade a document's 3D view outside the frame of a width x height render; returns the
    Letterbox widget (None without a 3D view)."""
    viewer = _viewer_widget(doc)
    if viewer is None:
        return None
    box = viewer.findChild(Letterbox, "CylinderLightLetterbox") or Letterbox(viewer)
    box.set_aspect(width / height)
    return box


def hide(doc):
    """No frame in the document's 3D view (its render's camera is not the view)."""
    viewer = _viewer_widget(doc)
    box = viewer.findChild(Letterbox, "CylinderLightLetterbox") if viewer is not None else None
    if box is not None:
        box.hide()


def follow_study(study):
    """The frame of a study's render in its document's 3D view, when the view is its camera."""
    if study.CameraSource == "Active view":
        show(study.Document, study.Width, study.Height)
    else:
        hide(study.Document)
