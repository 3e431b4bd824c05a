"""Two-face panels made with FreeCAD's Part module (bicubic B-spline faces of a height field
z = f(x, y), x in [-1, 0] on the left face and [0, 1] on the right) joined along x = 0 in four
ways, and a scene that reflects a rig of tubes at 45 degrees to the seam in them (so that the
reflection lines cross it):

- ``g2``: the right face adds 0.3 x^3 (curvature continuous, its derivative jumps);
- ``weak_g1``: the right face's curvature across the seam is 20 % larger (f_xx: K -> 1.2 K);
- ``g1``: 100 % larger (K -> 2 K);
- ``g0``: the right face's slope across the seam is tan(0.2 degrees) steeper (a normal kink).

Each face interpolates its height field at 4 x 4 points, which a bicubic patch reproduces exactly
(f is cubic in x and quadratic in y), so the joins are what the formulas say up to round-off.
"""
import math
import os

import numpy as np


K = 0.6
KINDS = ("g2", "weak_g1", "g1", "g0")


def f_left(x, y):
    return 0.5 * K * x * x + 0.15 * y * y + 0.1 * x * y + 0.3 * x


RIGHT = {"g2": lambda x, y: f_left(x, y) + 0.3 * x ** 3,
         "weak_g1": lambda x, y: f_left(x, y) + 0.5 * 0.2 * K * x * x,
         "g1": lambda x, y: f_left(x, y) + 0.5 * K * x * x,
         "g0": lambda x, y: f_left(x, y) + math.tan(math.radians(0.2)) * x}


def _face(f, x0, x1, y0=-0.5, y1=0.5):
    import FreeCAD
    import Part

    from cylinderlight import bezier

    t = np.linspace(0.0, 1.0, 4)
    B = bezier.bernstein(3, t)
    Z = np.array([[f(x0 + (x1 - x0) * a, y0 + (y1 - y0) * b) for b in t] for a in t])
    C = np.linalg.solve(B, np.linalg.solve(B, Z).T).T  # Bezier ordinates interpolating Z
    poles = [[FreeCAD.Vector(x0 + (x1 - x0) * i / 3, y0 + (y1 - y0) * j / 3, C[i, j])
              for j in range(4)] for i in range(4)]
    s = Part.BSplineSurface()
    s.buildFromPolesMultsKnots(poles, [4, 4], [4, 4], [0, 1], [0, 1], False, False, 3, 3)
    return s.toShape()


def panel(kind):
    """The Part shell of a panel: [left face, right face]."""
    import FreeCAD  # noqa: F401 (before Part, or Part crashes)
    import Part

    return Part.makeShell([_face(f_left, -1.0, 0.0), _face(RIGHT[kind], 0.0, 1.0)])


def scene_dict(brep_path, width=160, height=120):
    """A scene of the panel under one large rig 3 m above it, tubes at 45 degrees to the seam."""
    a = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    c = np.array([1.0, -1.0, 0.0]) / math.sqrt(2)  # a x c = -z: the rig emits downward
    origin = np.array([0.0, 2.0, 3.0]) - 10 * a - 10 * c
    return {"format": "cylinderlight-scene/1",
            "camera": {"eye": [0.5, -3, 3], "target": [0, 0, 0], "fov_y_deg": 40,
                       "width": width, "height": height},
            "materials": {"paint": {"diffuse": 0.05, "specular": 0.5, "exponent": 2000}},
            "objects": [{"cad": os.path.abspath(brep_path), "material": "paint",
                         "name": "panel"}],
            "lamps": [{"frame": {"origin": origin.tolist(), "axis": a.tolist(),
                                 "across": c.tolist()},
                       "rows": 200, "row_pitch": 0.1, "tubes_per_row": 1, "tube_length": 20.0,
                       "diameter": 0.02, "luminance": 1000}]}


def stripe_reference(eye, origin, axis, across, pitch, P, N):
    """S written out (the mirror ray's crossing with the C-plane, across the rows in pitches),
    independent of reflection.py: for FreeCAD's points and normals in the tests."""
    n = np.cross(axis, across)
    V = (eye - P) / np.linalg.norm(eye - P)
    R = 2.0 * (N @ V) * N - V
    X = P + ((origin - P) @ n) / (R @ n) * R
    return ((X - origin) @ across) / pitch


def write_bpt(path, patches):
    """A .bpt file of the rational patches (control nets (du+1, dv+1, 4)), as points."""
    lines = [str(len(patches))]
    for cp in patches:
        lines.append(f"{cp.shape[0] - 1} {cp.shape[1] - 1}")
        for i in range(cp.shape[0]):
            for j in range(cp.shape[1]):
                lines.append("%.17g %.17g %.17g" % tuple(cp[i, j, :3] / cp[i, j, 3]))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def whole_patch():
    """The panels' left height field over x in [-1, 1] as one bicubic patch."""
    from cylinderlight import bezier
    t = np.linspace(0.0, 1.0, 4)
    B = bezier.bernstein(3, t)
    Z = np.array([[f_left(-1 + 2 * a, -0.5 + b) for b in t] for a in t])
    C = np.linalg.solve(B, np.linalg.solve(B, Z).T).T
    cp = np.ones((4, 4, 4))
    for i in range(4):
        for j in range(4):
            cp[i, j, :3] = (-1 + 2 * i / 3, -0.5 + j / 3, C[i, j])
    return cp
