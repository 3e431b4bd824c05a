"""Cameras for the visibility pass (``cl_camera`` of core/clib/cylinderlight.h).

A pinhole camera per the scene format (``eye``, ``target``, ``up``, ``fov_y_deg``, ``width``,
``height``, optionally ``ortho_height`` for an orthographic view), or one built from a 3D view's
position, direction and up vector (FreeCAD's active view). Sample (sx, sy) of an image at ``aa``
samples per pixel side sits at the image point ((sx + 0.5)/aa, (sy + 0.5)/aa) in pixels, (0, 0) the
top-left corner; ``pixel_rays`` gives the same rays in numpy, for independent checks.
"""
import math

import numpy as np

from . import _clib
from .settings import Camera, finite_vector, setting


def camera_from_view(position, direction, up, fov_y_deg=None, ortho_height=None, width=640,
                     height=480, prefix="camera"):
    """A camera at `position` looking along `direction` with `up` (need not be perpendicular).

    Exactly one of fov_y_deg (perspective, full vertical field of view) and ortho_height
    (orthographic, full height of the view in model units) is given."""
    eye = finite_vector(position, f"{prefix}.eye")
    fwd = finite_vector(direction, f"{prefix}.direction")
    upv = finite_vector(up, f"{prefix}.up")
    w = setting("camera.width", width, where=f"{prefix}.width")
    h = setting("camera.height", height, where=f"{prefix}.height")
    ln = np.linalg.norm(fwd)
    if not ln > 0.0:
        raise ValueError(f"{prefix}: the view direction is zero (target equals eye)")
    fwd = fwd / ln
    right = np.cross(fwd, upv)
    lr = np.linalg.norm(right)
    if not lr > 1e-9 * max(np.linalg.norm(upv), 1e-300):
        raise ValueError(f"{prefix}.up is zero or parallel to the view direction")
    right /= lr
    true_up = np.cross(right, fwd)
    cam = _clib.Camera()
    cam.eye[:], cam.forward[:], cam.right[:], cam.up[:] = eye, fwd, right, true_up
    cam.width, cam.height = w, h
    if (fov_y_deg is None) == (ortho_height is None):
        raise ValueError(f"{prefix}: give exactly one of fov_y_deg and ortho_height")
    if ortho_height is not None:
        cam.ortho = 1
        cam.ortho_half_height = 0.5 * setting("camera.ortho_height", ortho_height,
                                              where=f"{prefix}.ortho_height")
    else:
        fov = setting("camera.fov_y_deg", fov_y_deg, where=f"{prefix}.fov_y_deg")
        cam.ortho = 0
        cam.tan_half_fov_y = math.tan(math.radians(fov) / 2.0)
    return cam


def camera_from_scene(cam):
    """The C library's camera of a settings.Camera or of a scene-format ``camera`` dict (metres;
    checked as a scene file's, defaults as in docs/scene_format.md)."""
    if not isinstance(cam, Camera):
        cam = Camera.from_dict(cam)
    return camera_from_view(cam.eye, cam.target - cam.eye, cam.up,
                            fov_y_deg=None if cam.ortho else cam.fov_y_deg,
                            ortho_height=cam.ortho_height, width=cam.width, height=cam.height)


def pixel_rays(cam, aa=1):
    """Origins and unit directions of every sample, two arrays (height*aa, width*aa, 3)."""
    aa = int(aa)
    if aa < 1:
        raise ValueError(f"aa must be >= 1, got {aa}")
    ws, hs = cam.width * aa, cam.height * aa
    eye, fwd = np.array(cam.eye[:]), np.array(cam.forward[:])
    right, up = np.array(cam.right[:]), np.array(cam.up[:])
    k = (cam.ortho_half_height if cam.ortho else cam.tan_half_fov_y) / (0.5 * cam.height)
    xx = ((np.arange(ws) + 0.5) / aa - 0.5 * cam.width) * k
    yy = (0.5 * cam.height - (np.arange(hs) + 0.5) / aa) * k
    off = xx[None, :, None] * right + yy[:, None, None] * up
    if cam.ortho:
        return eye + off, np.broadcast_to(fwd, off.shape).copy()
    d = fwd + off
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    return np.broadcast_to(eye, d.shape).copy(), d


#: Named view directions (from the part toward the eye) and their up vectors: the batch's and the
#: macro API's "iso", "front", "top", ... (FreeCAD's standard views, z up).
NAMED_VIEWS = {"iso": ((1.0, -1.0, 1.0), (0, 0, 1)), "front": ((0.0, -1.0, 0.0), (0, 0, 1)),
               "back": ((0.0, 1.0, 0.0), (0, 0, 1)), "left": ((-1.0, 0.0, 0.0), (0, 0, 1)),
               "right": ((1.0, 0.0, 0.0), (0, 0, 1)), "top": ((0.0, 0.0, 1.0), (0, 1, 0)),
               "bottom": ((0.0, 0.0, -1.0), (0, 1, 0))}


def view_direction(view):
    """(direction toward the eye, up) of a named view or of a direction [x, y, z] (up: z, or y
    for a direction near the vertical)."""
    if isinstance(view, str):
        if view not in NAMED_VIEWS:
            raise ValueError(f"view must be one of {', '.join(NAMED_VIEWS)} or [x, y, z], "
                             f"got {view!r}")
        return NAMED_VIEWS[view]
    d = finite_vector(view, "view")
    if not np.linalg.norm(d) > 0:
        raise ValueError("view direction must not be zero")
    d = d / np.linalg.norm(d)
    return tuple(d), ((0, 1, 0) if abs(d[2]) > 0.99 else (0, 0, 1))


def fit_camera(lo, hi, width, height, direction=(0.55, -1.0, 0.75), fov_y_deg=30.0, up=(0, 0, 1)):
    """A perspective camera (a scene camera dict) looking along -direction at the centre of the
    box lo..hi, far enough that the box's bounding sphere fits the smaller field of view with a
    small margin."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-9)
    d = np.asarray(direction, dtype=float)
    d /= np.linalg.norm(d)
    half_y = math.radians(fov_y_deg) / 2.0
    half = min(half_y, math.atan(math.tan(half_y) * width / height))
    dist = 1.05 * radius / math.sin(half)
    return {"eye": (centre + dist * d).tolist(), "target": centre.tolist(), "up": list(up),
            "fov_y_deg": float(fov_y_deg), "width": int(width), "height": int(height)}


def image_basis(cam):
    """(forward, right, up): the unit view direction and the image's right and up directions of
    a scene camera dict (up made perpendicular to the view)."""
    forward = np.asarray(cam["target"], float) - np.asarray(cam["eye"], float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(cam.get("up", (0.0, 0.0, 1.0)), float))
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward)


def image_angle(cam, vector):
    """The angle (degrees, from the image's right toward its up) of a 3D direction as the
    camera sees it (its projection on the image plane)."""
    _, right, up = image_basis(cam)
    v = np.asarray(vector, float)
    return math.degrees(math.atan2(v @ up, v @ right))


def project(cam, X):
    """Image coordinates (x right, y down, pixel (0, 0)'s centre at (0.5, 0.5)) of points X (n, 3)
    seen by a scene camera dict: the inverse of pixel_rays' mapping."""
    forward, right, up = image_basis(cam)
    d = np.asarray(X, float) - np.asarray(cam["eye"], float)
    if "ortho_height" in cam:
        depth, k = np.ones(len(d)), 0.5 * cam["ortho_height"] / (0.5 * cam["height"])
    else:
        depth, k = d @ forward, math.tan(math.radians(cam["fov_y_deg"]) / 2) / (0.5 * cam["height"])
    return np.stack([(d @ right) / depth / k + 0.5 * cam["width"],
                     0.5 * cam["height"] - (d @ up) / depth / k], axis=1)
