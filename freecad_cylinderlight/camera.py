"""Scene-format cameras (SCENE_FORMAT.md, camera) from FreeCAD's 3D view, or fitted to a model.

A camera dict is ``{"eye", "target", "up", "fov_y_deg", "width", "height"}``; an orthographic view
adds ``"ortho_height"``, the full height of the view volume in scene units (FreeCAD's default view
is orthographic). Nothing here imports FreeCAD: the view's pose comes in as numbers.
"""
import math

import numpy as np
from cylinderlight.camera import fit_camera  # noqa: F401  (re-exported: the workbench's cameras)


def rotate(q, v):
    """Rotate vector v by the unit quaternion q = (x, y, z, w) (Coin's and FreeCAD's order)."""
    x, y, z, w = (float(c) for c in q)
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def camera_from_pose(position, orientation, kind, angle_or_height, focal_distance, width, height,
                     view_aspect=None):
    """The scene camera of a Coin camera node.

    position, orientation (quaternion x, y, z, w): the node's pose; the view direction is the
    rotated -z, the up direction the rotated +y (Coin's convention). kind: "Perspective" (then
    angle_or_height is heightAngle in radians) or "Orthographic" (then it is the view volume's
    height). Coin fits the view volume's height to the viewport when the viewport is wider than
    tall and its width otherwise. view_aspect: the viewport's width / height; the render of
    width x height then shows the largest centred rectangle of its own aspect inside the view
    (letterboxed: the whole render is what the view shows there). Without it the viewport is taken
    to have the render's aspect.
    """
    if width < 1 or height < 1:
        raise ValueError(f"resolution must be at least 1 x 1, got {width} x {height}")
    eye = np.asarray(position, dtype=float)
    forward = rotate(orientation, (0.0, 0.0, -1.0))
    up = rotate(orientation, (0.0, 1.0, 0.0))
    aspect = width / height
    va = aspect if view_aspect is None else float(view_aspect)
    # the view's extent in units of the camera's height: Coin fits the shorter side
    view_w, view_h = (va, 1.0) if va >= 1.0 else (1.0, 1.0 / va)
    fit = min(view_h, view_w / aspect)
    dist = max(float(focal_distance), 1e-9)
    cam = {"eye": eye.tolist(), "target": (eye + dist * forward).tolist(), "up": up.tolist(),
           "width": int(width), "height": int(height)}
    if kind == "Orthographic":
        cam["ortho_height"] = float(angle_or_height) * fit
        # fov_y_deg of the perspective camera at the focal distance that frames the same height:
        # kept so that a reader without orthographic support still sees the same part of the model.
        cam["fov_y_deg"] = math.degrees(2.0 * math.atan(0.5 * cam["ortho_height"] / dist))
    elif kind == "Perspective":
        cam["fov_y_deg"] = math.degrees(2.0 * math.atan(math.tan(0.5 * float(angle_or_height))
                                                        * fit))
    else:
        raise ValueError(f"unknown camera type {kind!r}")
    return cam


def view_camera(view, width, height=None):
    """The camera of a FreeCAD 3D view (Gui.ActiveDocument.ActiveView) for a render of width x
    height pixels, showing the largest centred rectangle of that aspect in the view (so the size
    is the user's, whatever docks are shown); `height` defaults to the view's own aspect."""
    node = view.getCameraNode()
    kind = view.getCameraType()
    w, h = view.getSize()
    if height is None:
        height = max(1, round(width * h / max(w, 1)))
    angle = node.heightAngle.getValue() if kind == "Perspective" else node.height.getValue()
    return camera_from_pose(node.position.getValue().getValue(),
                            node.orientation.getValue().getValue(), kind, angle,
                            node.focalDistance.getValue(), width, height, w / max(h, 1))
