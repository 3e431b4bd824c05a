"""Task panels: edit a LampRig or a Study. Changes apply live (the 3D view follows) inside one
transaction: OK commits it, Cancel undoes every change."""
import json
import math

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from . import materials
from .paths import icon
from .rig import rig_centre

MM = " mm"


def _spin(lo, hi, value, decimals=1, suffix="", step=1.0):
    s = QtGui.QDoubleSpinBox()
    s.setRange(lo, hi)
    s.setDecimals(decimals)
    s.setSingleStep(step)
    s.setSuffix(suffix)
    s.setValue(value)
    return s


def _int_spin(lo, hi, value):
    s = QtGui.QSpinBox()
    s.setRange(lo, hi)
    s.setValue(value)
    return s


def _box(title, icon_name=None):
    box = QtGui.QWidget()
    box.setWindowTitle(title)
    if icon_name:
        box.setWindowIcon(QtGui.QIcon(icon(icon_name)))
    form = QtGui.QFormLayout(box)
    return box, form


class _TransactionPanel:
    """Opens a transaction on start; accept commits, reject aborts (undoing the live edits)."""

    title = ""

    def __init__(self, obj):
        self.obj = obj
        self.doc = obj.Document
        self.doc.openTransaction(self.title)

    def accept(self):
        self.doc.commitTransaction()
        self._close()
        return True

    def reject(self):
        self.doc.abortTransaction()
        self._close()
        return True

    def _close(self):
        self.doc.recompute()
        FreeCADGui.Control.closeDialog()
        FreeCADGui.ActiveDocument.resetEdit()

    def getStandardButtons(self):
        return int(QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel)


def rig_orientation(rotation):
    """(yaw, tilt) in degrees of a rig rotation R = Rz(yaw) Rx(180 + tilt) (tubes horizontal,
    lighting downward tilted by `tilt` about the tube axis), or None when R is not of that form."""
    axis = rotation.multVec(FreeCAD.Vector(1, 0, 0))
    if abs(axis.z) > 1e-9:
        return None
    yaw = math.degrees(math.atan2(axis.y, axis.x))
    n = FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), -yaw).multVec(
        rotation.multVec(FreeCAD.Vector(0, 0, 1)))
    tilt = math.degrees(math.atan2(n.y, -n.z))
    return yaw, tilt


def rig_rotation(yaw, tilt):
    return FreeCAD.Rotation(FreeCAD.Vector(0, 0, 1), yaw).multiply(
        FreeCAD.Rotation(FreeCAD.Vector(1, 0, 0), 180 + tilt))


class RigTaskPanel(_TransactionPanel):
    title = "Edit lamp rig"

    def __init__(self, obj):
        super().__init__(obj)
        geo, f1 = _box("C-plane", "LampRig.svg")
        base = obj.Placement.Base
        self.origin = [_spin(-1e7, 1e7, v, 1, MM, 10) for v in (base.x, base.y, base.z)]
        for axis, s in zip("XYZ", self.origin):
            s.setToolTip("Corner Q00 of the C-plane: where row 0 and tube 0 start")
            f1.addRow(f"Corner {axis}", s)
        orient = rig_orientation(obj.Placement.Rotation)
        self.yaw = _spin(-360, 360, orient[0] if orient else 0.0, 1, " °", 5)
        self.tilt = _spin(-89, 89, orient[1] if orient else 0.0, 1, " °", 5)
        self.yaw.setToolTip("Direction of the tubes in plan (0° = along X)")
        self.tilt.setToolTip("Slope of the C-plane about the tube axis (0° = horizontal ceiling "
                             "lighting downward; the paper's reference plane of given slope)")
        if orient is None:
            self.yaw.setEnabled(False)
            self.tilt.setEnabled(False)
            f1.addRow(QtGui.QLabel("Custom orientation: edit Placement in the property view"))
        f1.addRow("Tube direction", self.yaw)
        f1.addRow("Slope", self.tilt)
        self.orient_ok = orient is not None

        tubes, f2 = _box("Tubes", "LampRig.svg")
        self.rows = _int_spin(1, 10000, obj.Rows)
        self.pitch = _spin(0.1, 1e6, obj.RowPitch.Value, 1, MM, 10)
        self.offsets = QtGui.QLineEdit(", ".join(f"{x:g}" for x in obj.RowOffsets))
        self.offsets.setPlaceholderText("e.g. 0, 60, 1200, 1260 (instead of rows × pitch)")
        self.per_row = _int_spin(1, 1000, obj.TubesPerRow)
        self.length = _spin(1, 1e6, obj.TubeLength.Value, 1, MM, 50)
        self.gap = _spin(0, 1e6, obj.TubeGap.Value, 1, MM, 10)
        self.diameter = _spin(0.1, 1e4, obj.Diameter.Value, 1, MM, 1)
        for label, w in (("Rows", self.rows), ("Row pitch", self.pitch),
                         ("Row offsets", self.offsets), ("Tubes per row", self.per_row),
                         ("Tube length", self.length), ("Gap", self.gap),
                         ("Diameter", self.diameter)):
            f2.addRow(label, w)

        light, f3 = _box("Light", "CylinderLight.svg")
        self.photometry = QtGui.QComboBox()
        self.photometry.addItems(["Luminance", "Flux per tube"])
        self.photometry.setCurrentText(obj.Photometry)
        self.luminance = _spin(0, 1e9, obj.Luminance, 0, " cd/m²", 500)
        self.flux = _spin(0, 1e7, obj.FluxPerTube, 0, " lm", 100)
        f3.addRow("Give", self.photometry)
        f3.addRow("Luminance", self.luminance)
        f3.addRow("Flux per tube", self.flux)
        self.form = [geo, tubes, light]
        for w in self.origin + [self.yaw, self.tilt, self.pitch, self.length, self.gap,
                                self.diameter, self.luminance, self.flux]:
            w.valueChanged.connect(self.apply)
        for w in (self.rows, self.per_row):
            w.valueChanged.connect(self.apply)
        self.offsets.editingFinished.connect(self.apply)
        self.photometry.currentIndexChanged.connect(self.apply)
        self.apply()

    def apply(self, *args):
        o = self.obj
        rot = rig_rotation(self.yaw.value(), self.tilt.value()) if self.orient_ok \
            else o.Placement.Rotation
        base = FreeCAD.Vector(*[s.value() for s in self.origin])
        if not rot.isSame(o.Placement.Rotation, 1e-12):
            # a turn keeps the rig's centre in place (not its corner Q00)
            c = rig_centre(o)
            base = base + o.Placement.Rotation.multVec(c) - rot.multVec(c)
            for spin, value in zip(self.origin, (base.x, base.y, base.z)):
                spin.blockSignals(True)
                spin.setValue(value)
                spin.blockSignals(False)
        o.Placement = FreeCAD.Placement(base, rot)
        o.Rows = self.rows.value()
        o.RowPitch = self.pitch.value()
        try:
            o.RowOffsets = [float(x) for x in self.offsets.text().replace(";", ",").split(",")
                            if x.strip()]
            self.offsets.setStyleSheet("")
        except ValueError:
            self.offsets.setStyleSheet("color: #c0392b")
        use_offsets = bool(len(o.RowOffsets))
        self.rows.setEnabled(not use_offsets)
        self.pitch.setEnabled(not use_offsets)
        o.TubesPerRow = self.per_row.value()
        o.TubeLength = self.length.value()
        o.TubeGap = self.gap.value()
        o.Diameter = self.diameter.value()
        o.Photometry = self.photometry.currentText()
        o.Luminance = self.luminance.value()
        o.FluxPerTube = self.flux.value()
        flux = o.Photometry == "Flux per tube"
        self.luminance.setEnabled(not flux)
        self.flux.setEnabled(flux)
        o.touch()
        self.doc.recompute()


class StudyTaskPanel(_TransactionPanel):
    title = "Edit study"
    CUSTOM = "Custom…"

    def __init__(self, obj):
        super().__init__(obj)
        from .scenebuild import targets
        geo, f1 = _box("Geometry and materials", "Study.svg")
        self.scope = QtGui.QLabel()
        self.scope.setWordWrap(True)
        pick = QtGui.QPushButton("Use selection")
        pick.setToolTip("Render only the selected shapes or faces")
        everything = QtGui.QPushButton("All visible")
        pick.clicked.connect(self.use_selection)
        everything.clicked.connect(self.use_all)
        buttons = QtGui.QHBoxLayout()
        buttons.addWidget(pick)
        buttons.addWidget(everything)
        f1.addRow(self.scope)
        f1.addRow(buttons)
        self.default = QtGui.QComboBox()
        self.default.addItems(list(materials.PRESETS))
        self.default.setCurrentText(obj.DefaultMaterial)
        self.default.currentIndexChanged.connect(self.apply)
        f1.addRow("Default material", self.default)
        self.table = QtGui.QTableWidget(0, 5)
        self.table.setHorizontalHeaderLabels(["Object", "Material", "Diffuse", "Specular",
                                              "Exponent"])
        self.table.verticalHeader().setVisible(False)
        header = self.table.horizontalHeader()
        for col in range(5):
            header.setSectionResizeMode(col, QtGui.QHeaderView.ResizeToContents if col < 2
                                        else QtGui.QHeaderView.Stretch)
        self.table.setMinimumHeight(140)
        f1.addRow(self.table)
        self._targets = targets

        img, f2 = _box("Image and shading", "Render.svg")
        self.width = _int_spin(8, 16384, obj.Width)
        self.height = _int_spin(8, 16384, obj.Height)
        size = QtGui.QHBoxLayout()
        size.addWidget(self.width)
        size.addWidget(QtGui.QLabel("×"))
        size.addWidget(self.height)
        for w in (self.width, self.height):
            w.setToolTip("The render's size in pixels, whatever the 3D view's shape: the view "
                         "is letterboxed to its aspect (the largest centred rectangle of it is "
                         "rendered), so renders of one study always compare")
        f2.addRow("Resolution", size)
        self.aa = _int_spin(1, 8, obj.Antialias)
        self.aa.setToolTip("Sub-scanlines and sub-samples per pixel side")
        f2.addRow("Antialias", self.aa)
        self.tol = QtGui.QComboBox()
        self.tol.setEditable(True)
        self.tol.addItems(["1e-2", "3e-3", "1e-3", "3e-4", "1e-4"])
        self.tol.setCurrentText(f"{obj.Tolerance:g}")
        self.tol.setToolTip("Target relative error of each pixel's shading: smaller is slower")
        f2.addRow("Tolerance", self.tol)
        self.shadows = QtGui.QCheckBox("Shadows and penumbrae")
        self.shadows.setChecked(obj.Shadows)
        self.specular = QtGui.QCheckBox("Specular reflection of the tubes")
        self.specular.setChecked(obj.Specular)
        f2.addRow(self.shadows)
        f2.addRow(self.specular)
        self.max_work = _spin(1e-3, 1e9, obj.MaxWork, decimals=0, suffix=" s", step=10.0)
        self.max_work.setToolTip("A render whose work is estimated beyond this (a lower bound "
                                 "of its run time) is refused before any shading, with the "
                                 "estimate: raise it to run such a render anyway")
        f2.addRow("Work budget", self.max_work)
        self.lighting = QtGui.QComboBox()
        self.lighting.addItems(["Cylinder lamps", "Point lights"])
        self.lighting.setCurrentText(obj.Lighting)
        self.lighting.setToolTip("Point lights: the paper's Fig. 9b comparison, one point source "
                                 "per rig at its centre")
        f2.addRow("Lighting", self.lighting)

        cam, f3 = _box("Camera", "ShowResult.svg")
        self.camera = QtGui.QComboBox()
        self.camera.addItems(["Active view", "Stored", "Fit to objects"])
        self.camera.setCurrentText(obj.CameraSource)
        store = QtGui.QPushButton("Store current view")
        store.clicked.connect(self.store_view)
        self.camera_info = QtGui.QLabel()
        f3.addRow("Camera", self.camera)
        f3.addRow(store)
        f3.addRow(self.camera_info)
        lamps = self._lamps_box(obj)
        self.form = [geo, img, lamps, cam]
        for w in (self.width, self.height, self.aa, self.max_work):
            w.valueChanged.connect(self.apply)
        for w in (self.shadows, self.specular):
            w.toggled.connect(self.apply)
        for w in (self.lighting, self.camera):
            w.currentIndexChanged.connect(self.apply)
        self.tol.currentTextChanged.connect(self.apply)
        self.refresh()
        self._sync()

    def _lamps_box(self, obj):
        """Where the lamps come from: a light tunnel fitted to each render's view (its stripes,
        their direction, "across this edge", Freeze lights) or the LampRig objects."""
        box, form = _box("Lamps", "LampRig.svg")
        self.source = QtGui.QComboBox()
        self.source.addItems(["Fitted tunnel", "Lamp rigs"])
        self.source.setCurrentText(obj.LampSource)
        self.source.setToolTip("Fitted tunnel: parallel tubes around the part, fitted to each "
                               "render's view so that the stripes cover it")
        form.addRow("Lamps", self.source)
        self.stripes = _int_spin(1, 1000, obj.TunnelStripes)
        self.stripes.setToolTip("How many tubes across the visible part")
        form.addRow("Stripes", self.stripes)
        self.auto_direction = QtGui.QCheckBox("Across the seams (automatic)")
        self.auto_direction.setChecked(obj.TunnelAutoDirection)
        self.direction = _spin(-180, 180, float(obj.TunnelDirection), 1, " °", 5)
        self.direction.setToolTip("The tubes' direction in the image, from the view's right "
                                  "toward its up (the stripes run along them)")
        form.addRow(self.auto_direction)
        form.addRow("Direction", self.direction)
        across = QtGui.QPushButton("Across selected edge")
        across.setToolTip("Turn the tubes to 90° from the edge selected in the 3D view, so "
                          "that the stripes cross it")
        across.clicked.connect(self.across_edge)
        freeze = QtGui.QPushButton("Freeze lights")
        freeze.setToolTip("Make LampRig objects of the tunnel fitted to the current view; the "
                          "study then lights with them (Cancel undoes it)")
        freeze.clicked.connect(self.freeze)
        buttons = QtGui.QHBoxLayout()
        buttons.addWidget(across)
        buttons.addWidget(freeze)
        form.addRow(buttons)
        self.source.currentIndexChanged.connect(self.apply)
        self.stripes.valueChanged.connect(self.apply)
        self.direction.valueChanged.connect(self.apply)
        self.auto_direction.toggled.connect(self.apply)
        return box

    def _study_camera(self):
        """The camera the study renders with now (the active view's or the stored one)."""
        from .api import view_3d
        from .camera import view_camera
        view = view_3d(self.doc)
        if self.obj.CameraSource == "Active view" and view is not None:
            return view_camera(view, self.obj.Width, self.obj.Height)
        return json.loads(self.obj.Camera) if self.obj.Camera else None

    def across_edge(self):
        from cylinderlight.tunnel import direction_across
        from .scenebuild import global_shape
        bar = FreeCADGui.getMainWindow().statusBar()
        edges = [(sel.Object, name) for sel in FreeCADGui.Selection.getSelectionEx(self.doc.Name)
                 for name in sel.SubElementNames if name.startswith("Edge")]
        cam = self._study_camera()
        if not edges or cam is None:
            bar.showMessage("Across selected edge: select an edge in the 3D view first" if
                            not edges else "Across selected edge: the study has no camera", 5000)
            return
        obj, name = edges[0]
        edge = global_shape(obj).getElement(name)
        tangent = edge.tangentAt(0.5 * (edge.FirstParameter + edge.LastParameter))
        self.auto_direction.setChecked(False)
        self.direction.setValue(direction_across(cam, (tangent.x, tangent.y, tangent.z)))
        self.source.setCurrentText("Fitted tunnel")
        self.apply()

    def freeze(self):
        from .api import freeze_lights
        try:
            rigs = freeze_lights(self.obj, camera=self._study_camera())
        except Exception as e:
            QtGui.QMessageBox.warning(FreeCADGui.getMainWindow(), "CylinderLight",
                                      f"Cannot freeze the lights: {e}")
            return
        self.source.setCurrentText("Lamp rigs")
        FreeCADGui.getMainWindow().statusBar().showMessage(
            f"The fitted tunnel is now {len(rigs)} lamp rig(s)", 5000)

    # -- geometry ---------------------------------------------------------------------------
    def use_selection(self):
        links = []
        for sel in FreeCADGui.Selection.getSelectionEx(self.doc.Name):
            if sel.Object.isDerivedFrom("Part::Feature"):
                subs = [s for s in sel.SubElementNames if s.startswith("Face")]
                # an empty sub-element list would drop the link: "" links the whole object
                links.append((sel.Object, subs or ""))
        self.obj.Objects = links
        self.refresh()

    def use_all(self):
        self.obj.Objects = []
        self.refresh()

    def refresh(self):
        """Show the study's scope and one material row per object it renders."""
        obj = self.obj
        if obj.Objects:
            parts = [o.Label + (f" ({len(s)} faces)" if s and s[0] else "")
                     for o, s in obj.Objects]
            self.scope.setText("Renders: " + ", ".join(parts))
        else:
            self.scope.setText("Renders every visible shape of the document.")
        rows = self._targets(self.doc, obj)
        self.table.blockSignals(True)
        self.table.setRowCount(len(rows))
        for r, (target, _) in enumerate(rows):
            item = QtGui.QTableWidgetItem(target.Label)
            item.setFlags(item.flags() & ~QtCore.Qt.ItemIsEditable)
            item.setData(QtCore.Qt.UserRole, target.Name)
            self.table.setItem(r, 0, item)
            combo = QtGui.QComboBox()
            combo.addItems(["(default)"] + list(materials.PRESETS) + [self.CUSTOM])
            spec = obj.Materials.get(target.Name)
            label, mat = materials.parse_spec(spec or obj.DefaultMaterial)
            combo.setCurrentText("(default)" if spec is None else
                                 (label if label in materials.PRESETS else self.CUSTOM))
            combo.currentIndexChanged.connect(lambda i, row=r: self.preset_chosen(row))
            self.table.setCellWidget(r, 1, combo)
            self._set_values(r, mat)
        self.table.blockSignals(False)
        try:
            self.table.itemChanged.disconnect(self.value_edited)
        except (RuntimeError, TypeError):
            pass
        self.table.itemChanged.connect(self.value_edited)
        self.camera_info.setText(self._camera_text())

    def _set_values(self, r, mat):
        self.table.blockSignals(True)
        d = mat.get("diffuse", [0, 0, 0])
        diffuse = f"{d[0]:g}" if d[0] == d[1] == d[2] else " ".join(f"{c:g}" for c in d)
        for col, text in ((2, diffuse), (3, f"{mat.get('specular', 0):g}"),
                          (4, f"{mat.get('exponent', 0):g}" if mat.get("specular") else "–")):
            self.table.setItem(r, col, QtGui.QTableWidgetItem(text))
        self.table.blockSignals(False)

    def preset_chosen(self, r):
        name = self.table.item(r, 0).data(QtCore.Qt.UserRole)
        choice = self.table.cellWidget(r, 1).currentText()
        mats = dict(self.obj.Materials)
        if choice == "(default)":
            mats.pop(name, None)
        elif choice in materials.PRESETS:
            mats[name] = choice
        else:
            return  # Custom: the value cells define it
        self.obj.Materials = mats
        self._set_values(r, materials.parse_spec(mats.get(name, self.obj.DefaultMaterial))[1])

    def value_edited(self, item):
        r = item.row()
        if item.column() < 2:
            return
        try:
            diffuse = [float(x) for x in self.table.item(r, 2).text().split()]
            k0 = float(self.table.item(r, 3).text() or 0)
            n_text = self.table.item(r, 4).text()
            mat = {"diffuse": diffuse[0] if len(diffuse) == 1 else diffuse}
            if k0 > 0:
                mat.update(specular=k0, exponent=float(n_text) if n_text not in ("", "–")
                           else 100.0)
            spec = materials.format_spec(mat)
        except (ValueError, IndexError) as e:
            FreeCADGui.getMainWindow().statusBar().showMessage(f"Material: {e}", 5000)
            return
        name = self.table.item(r, 0).data(QtCore.Qt.UserRole)
        mats = dict(self.obj.Materials)
        mats[name] = spec
        self.obj.Materials = mats
        combo = self.table.cellWidget(r, 1)
        combo.blockSignals(True)
        combo.setCurrentText(spec if spec in materials.PRESETS else self.CUSTOM)
        combo.blockSignals(False)

    # -- settings ---------------------------------------------------------------------------
    def apply(self, *args):
        o = self.obj
        o.DefaultMaterial = self.default.currentText()
        o.Width = self.width.value()
        o.Height = self.height.value()
        o.Antialias = self.aa.value()
        try:
            tol = float(self.tol.currentText())
            if not 0 < tol < 1:
                raise ValueError
            o.Tolerance = tol
            self.tol.setStyleSheet("")
        except ValueError:
            self.tol.setStyleSheet("color: #c0392b")
        o.Shadows = self.shadows.isChecked()
        o.Specular = self.specular.isChecked()
        o.MaxWork = self.max_work.value()
        o.Lighting = self.lighting.currentText()
        o.CameraSource = self.camera.currentText()
        o.LampSource = self.source.currentText()
        o.TunnelStripes = self.stripes.value()
        o.TunnelAutoDirection = self.auto_direction.isChecked()
        o.TunnelDirection = self.direction.value()
        self._sync()

    def _sync(self):
        """Widgets that depend on the choices, and the render's frame in the 3D view."""
        from . import letterbox
        tunnel = self.obj.LampSource == "Fitted tunnel"
        for w in (self.stripes, self.auto_direction):
            w.setEnabled(tunnel)
        self.direction.setEnabled(tunnel and not self.obj.TunnelAutoDirection)
        self.camera_info.setText(self._camera_text())
        letterbox.follow_study(self.obj)

    def store_view(self):
        from .api import view_3d
        from .camera import view_camera
        view = view_3d(self.doc)
        if view is None:
            return
        cam = view_camera(view, self.obj.Width, self.obj.Height)
        self.obj.Camera = json.dumps(cam)
        self.camera.setCurrentText("Stored")
        self.apply()

    def _camera_text(self):
        if not self.obj.Camera:
            return "No stored camera."
        c = json.loads(self.obj.Camera)
        kind = "orthographic" if "ortho_height" in c else f"{c['fov_y_deg']:.1f}° perspective"
        eye = ", ".join(f"{v:.0f}" for v in c["eye"])
        return f"Stored: {kind}, eye ({eye}) mm"
