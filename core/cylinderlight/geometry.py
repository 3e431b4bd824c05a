"""Readers for the scene format's geometry (SCENE_FORMAT.md, objects): ``bpt``, ``quad``, ``box``
and the object ``transform``. Each reader returns a ``PatchSet`` of exact rational Bezier patches
(the paper's sec. 3 input; no tessellation). ``cad`` objects are read by a plugin (loaders.py).

Errors raise ``GeometryError`` (a ValueError) naming the file and line, or the key, and what is
wrong. Patches with no area (all control points on a line or a point) are dropped with a
``GeometryWarning`` naming the patch, so the rest of the file still renders.
"""
import math
import warnings

import numpy as np

from .bezier import degenerate_patch
from .patchset import PatchSet

#: The C library's limit on either degree (CL_MAX_DEGREE in core/clib/cylinderlight.h).
MAX_DEGREE = 32


class GeometryError(ValueError):
    """Bad geometry input; the message names the file and line, or the key, and the problem."""


class GeometryWarning(UserWarning):
    """Geometry that was skipped or approximated; the message names the patch or face."""


def _finite_vector(value, key, n=3):
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError("%s: expected %d numbers, got %r" % (key, n, value)) from None
    if a.shape != (n,):
        raise GeometryError("%s: expected %d numbers, got %r" % (key, n, value))
    if not np.all(np.isfinite(a)):
        raise GeometryError("%s: non-finite value in %r" % (key, value))
    return a


def _tokens_by_line(path):
    """(line number, list of tokens) for every non-blank line of the file."""
    try:
        with open(path, "r", encoding="utf-8") as f:
            lines = f.readlines()
    except OSError as e:
        raise GeometryError("%s: cannot read (%s)" % (path, e.strerror or e)) from None
    except UnicodeDecodeError:
        raise GeometryError("%s: not a text file" % path) from None
    return [(k + 1, line.split()) for k, line in enumerate(lines) if line.strip()]


def read_bpt(path):
    """Bezier patches from a .bpt text file.

    Format: the patch count; per patch a line ``du dv`` (degrees along u and v), then (du+1)(dv+1)
    lines ``x y z``, control point P[i][j] with i = 0..du along u, j = 0..dv along v, j varying
    fastest. Blank lines are ignored. Weights are 1 (polynomial patches)."""
    rows = _tokens_by_line(path)
    pos = 0

    def next_row(what):
        nonlocal pos
        if pos >= len(rows):
            last = rows[-1][0] if rows else 0
            raise GeometryError("%s: line %d: file ends, expected %s" % (path, last + 1, what))
        pos += 1
        return rows[pos - 1]

    def ints(row, count, what):
        line, tok = row
        if len(tok) != count:
            raise GeometryError("%s: line %d: expected %s, got %r" % (path, line, what,
                                                                    " ".join(tok)))
        try:
            return [int(t) for t in tok]
        except ValueError:
            raise GeometryError("%s: line %d: expected %s, got %r" % (path, line, what,
                                                                    " ".join(tok))) from None

    (count,) = ints(next_row("the patch count"), 1, "the patch count (one integer)")
    if count < 0:
        raise GeometryError("%s: line %d: negative patch count %d" % (path, rows[0][0], count))
    patches = []
    for p in range(count):
        row = next_row("patch %d's degrees 'du dv'" % p)
        du, dv = ints(row, 2, "patch %d's degrees 'du dv'" % p)
        if not (1 <= du <= MAX_DEGREE and 1 <= dv <= MAX_DEGREE):
            raise GeometryError("%s: line %d: patch %d: degrees (%d, %d) outside 1..%d"
                                % (path, row[0], p, du, dv, MAX_DEGREE))
        cp = np.ones(((du + 1) * (dv + 1), 4))
        for k in range(len(cp)):
            line, tok = next_row("patch %d control point %d 'x y z'" % (p, k))
            try:
                xyz = [float(t) for t in tok]
            except ValueError:
                xyz = []
            if len(xyz) != 3:
                raise GeometryError("%s: line %d: patch %d control point %d: expected 'x y z', "
                                    "got %r" % (path, line, p, k, " ".join(tok)))
            if not all(math.isfinite(x) for x in xyz):
                raise GeometryError("%s: line %d: patch %d control point %d: non-finite "
                                    "coordinate %r" % (path, line, p, k, " ".join(tok)))
            cp[k, :3] = xyz
        cp = cp.reshape(du + 1, dv + 1, 4)
        why = degenerate_patch(cp)
        if why:
            warnings.warn("%s: patch %d (line %d): %s; skipped" % (path, p, row[0], why),
                          GeometryWarning, stacklevel=2)
            continue
        patches.append(cp)
    if pos < len(rows):
        line, tok = rows[pos]
        raise GeometryError("%s: line %d: unexpected content after %d patches: %r"
                            % (path, line, count, " ".join(tok)))
    return PatchSet.from_patches(patches)


def quad_patches(corners):
    """A bilinear patch from four corners in order around it: P[0][0] = c0, P[1][0] = c1,
    P[1][1] = c2, P[0][1] = c3, so the normal dP/du x dP/dv = (c1 - c0) x (c3 - c0) points to the
    side from which the corners run counter-clockwise."""
    try:
        c = np.asarray(corners, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError("quad: expected four [x, y, z] corners, got %r" % (corners,)) from None
    if c.shape != (4, 3):
        raise GeometryError("quad: expected four [x, y, z] corners, got %r" % (corners,))
    if not np.all(np.isfinite(c)):
        raise GeometryError("quad: non-finite corner coordinate in %r" % (corners,))
    cp = np.ones((2, 2, 4))
    cp[0, 0, :3], cp[1, 0, :3], cp[1, 1, :3], cp[0, 1, :3] = c
    why = degenerate_patch(cp)
    if why:
        raise GeometryError("quad: %s, corners %r" % (why, c.tolist()))
    return PatchSet.from_patches([cp])


def box_patches(lo, hi):
    """Six quads bounding the axis-aligned box [lo, hi], normals pointing out of the box."""
    lo = _finite_vector(lo, "box.min")
    hi = _finite_vector(hi, "box.max")
    if not np.all(hi > lo):
        raise GeometryError("box: max %r must exceed min %r on every axis"
                            % (hi.tolist(), lo.tolist()))
    patches = []
    for axis in range(3):
        a, b = (axis + 1) % 3, (axis + 2) % 3
        for side, sign in ((lo, -1.0), (hi, 1.0)):
            # Corners of the face axis = side, running counter-clockwise seen from outside:
            # (a, b) order for the + face, (b, a) for the - face.
            e1, e2 = (a, b) if sign > 0 else (b, a)
            corners = []
            for s, t in ((0, 0), (1, 0), (1, 1), (0, 1)):
                p = np.empty(3)
                p[axis] = side[axis]
                p[e1] = (lo, hi)[s][e1]
                p[e2] = (lo, hi)[t][e2]
                corners.append(p)
            patches.append(quad_patches(corners))
    return PatchSet.concat(patches)


def _rotation(axis, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    a, b = (axis + 1) % 3, (axis + 2) % 3
    r = np.eye(3)
    r[a, a], r[a, b], r[b, a], r[b, b] = c, -s, s, c
    return r


def transform_matrix(transform, key="transform"):
    """The 4x4 affine matrix of an object's ``transform`` {"scale", "rotate_deg", "translate"}.

    x' = T + Rz Ry Rx (s x): uniform scale first (default 1), then right-handed rotations in degrees
    about x, then y, then z, then the translation. ``None`` or {} is the identity. ``key`` names the
    transform in error messages (e.g. "objects[2].transform")."""
    if transform is None:
        return np.eye(4)
    if not isinstance(transform, dict):
        raise GeometryError("%s: expected an object, got %r" % (key, transform))
    unknown = sorted(set(transform) - {"scale", "rotate_deg", "translate"})
    if unknown:
        raise GeometryError("%s: unknown key %r (known: scale, rotate_deg, translate)"
                            % (key, unknown[0]))
    scale = transform.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not math.isfinite(scale) \
            or scale <= 0:
        raise GeometryError("%s.scale: expected a positive finite number, got %r" % (key, scale))
    rot = _finite_vector(transform.get("rotate_deg", [0, 0, 0]), key + ".rotate_deg")
    move = _finite_vector(transform.get("translate", [0, 0, 0]), key + ".translate")
    m = np.eye(4)
    m[:3, :3] = _rotation(2, rot[2]) @ _rotation(1, rot[1]) @ _rotation(0, rot[0]) * scale
    m[:3, 3] = move
    return m
