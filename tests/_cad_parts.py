"""A mechanical part made in FreeCAD's Part module, for the CAD visibility test and benchmark: a
plate with rounded corners, a boss filleted to it, three through-holes, two of them with
filleted rims (planes with holes, cylinders, tori: the trimmed faces of machined parts)."""



def bracket():
    """The part (a Part.Shape, 60 x 40 x 20 model units, 18 faces)."""
    import FreeCAD  # noqa: F401  (before Part)
    import Part
    from FreeCAD import Vector

    def circles(shape, radius, z):
        return [e for e in shape.Edges if isinstance(e.Curve, Part.Circle)
                and abs(e.Curve.Radius - radius) < 1e-6 and abs(e.Curve.Center.z - z) < 1e-6]

    plate = Part.makeBox(60, 40, 8)
    plate = plate.makeFillet(6, [e for e in plate.Edges
                                 if abs(e.Vertexes[0].Point.z - e.Vertexes[1].Point.z) > 1])
    body = plate.fuse(Part.makeCylinder(9, 12, Vector(40, 20, 8))).removeSplitter()
    body = body.makeFillet(3, circles(body, 9, 8))
    for x, y in ((12, 12), (12, 28)):
        body = body.cut(Part.makeCylinder(4, 30, Vector(x, y, -5)))
    body = body.cut(Part.makeCylinder(4.5, 40, Vector(40, 20, -5)))
    body = body.makeFillet(1.5, circles(body, 4, 8))
    if not body.isValid():
        raise RuntimeError("bracket: FreeCAD made an invalid shape")
    return body
