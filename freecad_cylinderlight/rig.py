"""The LampRig document object: one C-plane of parallel fluorescent tubes (the paper's sec. 2).

Every key of the scene format's rig is a property. The C-plane frame is the object's Placement: its
base is the corner Q00, its local x axis the tube axis and its local y axis the direction the rows
are stacked along; the tubes emit toward local +z (``axis x across``). Lengths are FreeCAD lengths
(mm); the scene a Study builds is in mm accordingly.
"""
import math

import FreeCAD

from .proxy import Proxy, ViewProxy

PHOTOMETRY = ["Luminance", "Flux per tube"]


class LampRig(Proxy):
    Type = "CylinderLight::LampRig"
    properties = (
        ("App::PropertyPlacement", "Placement", "Base",
         "The C-plane: base = corner Q00, local x = tube axis, local y = row direction, tubes emit "
         "toward local +z", None),
        ("App::PropertyIntegerConstraint", "Rows", "Rows",
         "Number of rows of tubes (ignored when RowOffsets is set)", (12, 1, 10000, 1)),
        ("App::PropertyLength", "RowPitch", "Rows", "Distance between neighbouring rows", 200.0),
        ("App::PropertyFloatList", "RowOffsets", "Rows",
         "Explicit row positions along the row direction in mm (e.g. two tubes per luminaire); "
         "empty: Rows x RowPitch", []),
        ("App::PropertyIntegerConstraint", "TubesPerRow", "Tubes",
         "Tubes following each other along a row", (1, 1, 1000, 1)),
        ("App::PropertyLength", "TubeLength", "Tubes", "Length of one tube", 1500.0),
        ("App::PropertyLength", "TubeGap", "Tubes", "Gap between consecutive tubes of a row", 0.0),
        ("App::PropertyLength", "Diameter", "Tubes", "Tube diameter (T8: 26 mm)", 26.0),
        ("App::PropertyEnumeration", "Photometry", "Light",
         "Give the tubes' luminance or each tube's luminous flux", PHOTOMETRY),
        ("App::PropertyFloat", "Luminance", "Light", "Luminance of the tube surface in cd/m^2",
         10000.0),
        ("App::PropertyFloat", "FluxPerTube", "Light",
         "Luminous flux of one tube in lm (Lambertian cylinder: flux = pi^2 L d length)", 3350.0),
    )

    def execute(self, obj):
        """Nothing to compute: the rig is its properties; the view provider draws them."""


def make_rig(doc, name="LampRig", placement=None, **values):
    """A LampRig in `doc` (values: property name -> value), inside the caller's transaction."""
    obj = doc.addObject("App::FeaturePython", name)
    LampRig(obj)
    if placement is not None:
        obj.Placement = placement
    for key, value in values.items():
        setattr(obj, key, value)
    if FreeCAD.GuiUp:
        ViewProviderLampRig(obj.ViewObject)
    return obj


def is_rig(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", "") == LampRig.Type


def rig_dict(obj):
    """The scene-format rig (SCENE_FORMAT.md, lamps) of a LampRig, in mm."""
    rot = obj.Placement.Rotation
    axis = rot.multVec(FreeCAD.Vector(1, 0, 0))
    across = rot.multVec(FreeCAD.Vector(0, 1, 0))
    base = obj.Placement.Base
    d = {"frame": {"origin": [base.x, base.y, base.z], "axis": [axis.x, axis.y, axis.z],
                   "across": [across.x, across.y, across.z]},
         "tubes_per_row": int(obj.TubesPerRow), "tube_length": float(obj.TubeLength),
         "tube_gap": float(obj.TubeGap), "diameter": float(obj.Diameter)}
    if len(obj.RowOffsets):
        d["row_offsets"] = [float(x) for x in obj.RowOffsets]
    else:
        d["rows"] = int(obj.Rows)
        d["row_pitch"] = float(obj.RowPitch)
    if obj.Photometry == "Flux per tube":
        d["flux_lm"] = float(obj.FluxPerTube)
    else:
        d["luminance"] = float(obj.Luminance)
    return d


def rig_values(d):
    """(Placement, property values) of a LampRig from a scene-format rig dict in mm: the inverse
    of rig_dict (the frame's axis, across and axis x across become the rotation's columns)."""
    f = d["frame"]
    a, b = FreeCAD.Vector(*f["axis"]).normalize(), FreeCAD.Vector(*f["across"]).normalize()
    n = a.cross(b)
    m = FreeCAD.Matrix(a.x, b.x, n.x, 0, a.y, b.y, n.y, 0, a.z, b.z, n.z, 0, 0, 0, 0, 1)
    values = {"TubesPerRow": int(d.get("tubes_per_row", 1)),
              "TubeLength": float(d["tube_length"]), "TubeGap": float(d.get("tube_gap", 0.0)),
              "Diameter": float(d["diameter"])}
    if "row_offsets" in d:
        values["RowOffsets"] = [float(x) for x in d["row_offsets"]]
    else:
        values.update(Rows=int(d["rows"]), RowPitch=float(d["row_pitch"]))
    if "flux_lm" in d:
        values.update(Photometry="Flux per tube", FluxPerTube=float(d["flux_lm"]))
    else:
        values.update(Photometry="Luminance", Luminance=float(d["luminance"]))
    return FreeCAD.Placement(FreeCAD.Vector(*f["origin"]), FreeCAD.Rotation(m)), values


def row_offsets(rig):
    """Distances of the rows from the frame origin along `across` (scene-format rig dict)."""
    if "row_offsets" in rig:
        return [float(x) for x in rig["row_offsets"]]
    return [k * float(rig["row_pitch"]) for k in range(int(rig["rows"]))]


def tube_spans(rig):
    """The (x0, x1) extent of each tube of a row along `axis`, tubes following each other with the
    gap between them (SCENE_FORMAT.md, lamps)."""
    n, length = int(rig["tubes_per_row"]), float(rig["tube_length"])
    gap = float(rig.get("tube_gap", 0.0))
    return [(k * (length + gap), k * (length + gap) + length) for k in range(n)]


def fitted_rig_values(bound_box):
    """Placement and sizes of a default rig for a model with this bounding box: a studio ceiling
    of 12 rows, 4 model sizes long and 3 wide, 1.5 model sizes above the model's top, the tubes
    emitting downward. That is the proportion of the paper's Fig. 10 (a car body under 12 long
    tubes): wide enough that the mirror rays of most upward-facing points meet a tube's row."""
    size = max(bound_box.XLength, bound_box.YLength, bound_box.ZLength, 1e-6)
    rows = 12
    length, span = 4.0 * size, 3.0 * size
    pitch = span / (rows - 1)
    height = bound_box.ZMax + 1.5 * size
    # Rotating 180 deg about x keeps the tubes along +x and turns the emitting side to -z; rows then
    # run toward -y, so the corner Q00 is at the +y edge.
    rot = FreeCAD.Rotation(FreeCAD.Vector(1, 0, 0), 180)
    origin = FreeCAD.Vector(bound_box.Center.x - length / 2, bound_box.Center.y + span / 2, height)
    # T8 tubes (26 mm) at car scale; thinner for small models so a tube stays a line (13 % of the
    # pitch, the shared shell1 scene's proportion).
    values = {"Rows": rows, "RowPitch": pitch, "TubeLength": length,
              "Diameter": min(0.13 * pitch, 26.0)}
    return FreeCAD.Placement(origin, rot), values


class ViewProviderLampRig(ViewProxy):
    """Draws the tubes the rig describes as Coin cylinders, the C-plane outline, and an arrow for
    the side they light."""

    icon = "LampRig.svg"

    def attach(self, vobj):
        from pivy import coin
        super().attach(vobj)
        self.root = coin.SoSeparator()
        self.placement = coin.SoTransform()
        self.content = coin.SoSeparator()
        self.root.addChild(self.placement)
        self.root.addChild(self.content)
        vobj.addDisplayMode(self.root, "Tubes")
        self.rebuild(vobj.Object)

    def getDisplayModes(self, vobj):
        return ["Tubes"]

    def getDefaultDisplayMode(self):
        return "Tubes"

    def setDisplayMode(self, mode):
        return mode

    def updateData(self, obj, prop):
        if hasattr(self, "root") and prop in {p[1] for p in LampRig.properties}:
            self.rebuild(obj)

    def rebuild(self, obj):
        """Rebuild the Coin graph in the rig's local frame (the Placement is one SoTransform)."""
        from pivy import coin
        if "Diameter" not in obj.PropertiesList:
            return  # still being created: properties arrive one by one
        pl = obj.Placement
        self.placement.translation.setValue(tuple(pl.Base))
        self.placement.rotation.setValue(tuple(pl.Rotation.Q))
        self.content.removeAllChildren()
        rig = rig_dict_local(obj)
        radius = 0.5 * rig["diameter"]
        tubes = coin.SoSeparator()
        mat = coin.SoMaterial()
        mat.diffuseColor.setValue(1.0, 1.0, 0.92)
        mat.emissiveColor.setValue(0.85, 0.85, 0.75)
        tubes.addChild(mat)
        # SoCylinder's axis is its local y; turn it onto the tube axis (local x).
        turn = coin.SoRotationXYZ()
        turn.axis = coin.SoRotationXYZ.Z
        turn.angle = -math.pi / 2
        spans = tube_spans(rig)
        for y in row_offsets(rig):
            for x0, x1 in spans:
                sep = coin.SoSeparator()
                t = coin.SoTranslation()
                t.translation.setValue(0.5 * (x0 + x1), y, 0.0)
                cyl = coin.SoCylinder()
                cyl.radius = radius
                cyl.height = x1 - x0
                sep.addChild(t)
                sep.addChild(turn)
                sep.addChild(cyl)
                tubes.addChild(sep)
        self.content.addChild(tubes)
        self.content.addChild(self._outline(coin, rig, spans))

    @staticmethod
    def _outline(coin, rig, spans):
        """The C-plane rectangle and an arrow from its centre toward the lit side (local +z)."""
        ys = row_offsets(rig)
        x0, x1 = spans[0][0], spans[-1][1]
        y0, y1 = min(ys), max(ys)
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        arrow = 0.25 * max(x1 - x0, y1 - y0, 1e-6)
        sep = coin.SoSeparator()
        col = coin.SoBaseColor()
        col.rgb.setValue(0.95, 0.75, 0.2)
        style = coin.SoDrawStyle()
        style.lineWidth = 2
        style.linePattern = 0xF0F0
        pts = [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0), (x0, y0, 0),
               (cx, cy, 0), (cx, cy, arrow)]
        coords = coin.SoCoordinate3()
        coords.point.setValues(0, len(pts), pts)
        lines = coin.SoLineSet()
        lines.numVertices.setValues(0, 2, [5, 2])
        sep.addChild(col)
        sep.addChild(style)
        sep.addChild(coords)
        sep.addChild(lines)
        return sep

    def edit(self, obj):
        import FreeCADGui
        from .taskpanels import RigTaskPanel
        FreeCADGui.Control.showDialog(RigTaskPanel(obj))


def rig_centre(obj):
    """The centre of a rig's C-plane rectangle (its tubes' extent by its rows) in its own frame,
    a FreeCAD Vector: the point it turns about."""
    d = rig_dict_local(obj)
    spans, rows = tube_spans(d), row_offsets(d)
    return FreeCAD.Vector(0.5 * (spans[0][0] + spans[-1][1]), 0.5 * (min(rows) + max(rows)), 0)


def rig_dict_local(obj):
    """rig_dict in the rig's own frame (identity placement), for drawing under its SoTransform."""
    d = rig_dict(obj)
    d["frame"] = {"origin": [0, 0, 0], "axis": [1, 0, 0], "across": [0, 1, 0]}
    return d
