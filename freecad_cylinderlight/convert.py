"""FreeCAD faces to the engine's trimmed rational Bezier patches, exactly (paper, sec. 3).

Every ``Part.Face`` becomes the rational Bezier patches of its surface over the face's parameter
rectangle, plus trim loops:
- B-spline and Bezier surfaces are used as they are (their own parameters). Every other surface
  (plane, cylinder, cone, sphere, torus, revolution, extrusion, offset) goes through
  ``face.toNurbs()``, which is exact for the analytic ones but re-parametrises them (a rational
  circle is not angle-linear): the patches then live in the parameters of the converted face, and
  the trims come from that face's pcurves. Offset surfaces (and anything else FreeCAD approximates)
  are measured: points of the patches are projected onto the original surface and the largest
  distance is reported as a warning when it exceeds 1e-9 of the model's size.
- The B-spline is cut into Bezier patches by Boehm knot insertion in numpy
  (``cylinderlight.bspline``), restricted to the face's ``ParameterRange``.
- Trims: the pcurves of every wire's edges, flattened to polylines within ``tolerance`` model
  units (``cylinderlight.trims``) and chained into closed loops; a point of the face's (u, v) is
  on the face when it is inside an odd number of loops. A face whose loops only trace its parameter
  rectangle gets no loops (patch face -1), so the renderer skips the test.
- Orientation: a ``Reversed`` face's normal is -(S_u x S_v). The patches keep dP/du x dP/dv as the
  normal, so for a reversed face u is mirrored: the control points are reversed along u and the
  stored face parameter is u' = -u (domain and loops negated). A reversed face's patch (s, t) thus
  is FreeCAD's (u, v) = (-(u'0 + s (u'1 - u'0)), v0 + t (v1 - v0)).
- Placement: FreeCAD gives each face's surface with its shape's placement applied; patches are in
  the document's global coordinates.

Bad faces (non-finite or non-positive weights, non-finite poles, zero-area patches, empty faces, a
conversion FreeCAD refuses) give a warning naming the face and what is wrong; the rest converts.
"""
import math
import os
import sys

import numpy as np

try:
    import FreeCAD
except ImportError:
    sys.path.append('/usr/lib/freecad-python3/lib')
    import FreeCAD
import Part  # noqa: E402  (FreeCAD must be imported first)

try:
    import cylinderlight  # noqa: F401
except ImportError:
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                    'core'))
from cylinderlight import bezier, bspline, trims  # noqa: E402
from cylinderlight.geometry import GeometryError  # noqa: E402
from cylinderlight.patchset import PatchSet  # noqa: E402

#: Default trim tolerance, relative to the model's bounding-box diagonal.
DEFAULT_RELATIVE_TOLERANCE = 1e-5
#: Approximations (offset surfaces) further than this fraction of the model size are reported.
APPROXIMATION_REPORT = 1e-9


class ConvertError(GeometryError):
    """A model that cannot be converted at all (unreadable file, no faces)."""


class _FaceError(Exception):
    """One face that cannot be converted (becomes a warning)."""


def read_shape(path):
    """The shape of a .step/.stp/.iges/.igs/.brep/.brp file, or of an .FCStd document's visible
    Part objects (opened headless, in global coordinates)."""
    if not os.path.isfile(path):
        raise ConvertError("%s: no such file" % path)
    if os.path.splitext(path)[1].lower() == ".fcstd":
        return _read_fcstd(path)
    _check_complete(path)
    try:
        shape = Part.read(path)
    except Exception as e:  # FreeCAD raises its own exception types
        raise ConvertError("%s: FreeCAD cannot read it (%s)" % (path, e)) from None
    if shape.isNull() or not shape.Faces:
        raise ConvertError("%s: the model has no faces" % path)
    return shape


def _check_complete(path):
    """Refuse a STEP or IGES file cut short: FreeCAD reads the faces before the cut without a
    word (40 of hammer.iges's 68). A STEP file ends with END-ISO-10303-21; (ISO 10303-21), an
    IGES file with its Terminate line, 'T' in column 73 (IGES 5.3, sec. 2.2.4.6)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".step", ".stp", ".iges", ".igs"):
        return
    with open(path, "rb") as f:
        f.seek(max(0, os.path.getsize(path) - 4096))
        tail = f.read().rstrip()
    if ext in (".step", ".stp"):
        complete, end = tail.endswith(b"END-ISO-10303-21;"), "END-ISO-10303-21;"
    else:
        last = tail.splitlines()[-1] if tail else b""
        complete, end = last[72:73] == b"T", "its Terminate line (T in column 73)"
    if not complete:
        raise ConvertError("%s: the file is cut short (it does not end with %s)" % (path, end))


def _read_fcstd(path):
    try:
        doc = FreeCAD.openDocument(path, True)
    except Exception as e:
        raise ConvertError("%s: FreeCAD cannot open it (%s)" % (path, e)) from None
    try:
        shapes = []
        for obj in doc.Objects:
            if not (obj.isDerivedFrom("Part::Feature") and getattr(obj, "Visibility", True)):
                continue
            # Part.getShape applies the placements of enclosing App::Part containers.
            shape = Part.getShape(obj)
            if not shape.isNull() and shape.Faces:
                shapes.append(shape)
    finally:
        FreeCAD.closeDocument(doc.Name)
    if not shapes:
        raise ConvertError("%s: no visible Part object with faces" % path)
    return shapes[0] if len(shapes) == 1 else Part.makeCompound(shapes)


def _exact_face(face):
    """(face whose surface is a B-spline or Bezier, that surface, True if via toNurbs)."""
    surface = face.Surface
    if isinstance(surface, (Part.BSplineSurface, Part.BezierSurface)):
        return face, surface, False
    try:
        nf = face.toNurbs().Faces[0]
    except Exception as e:
        raise _FaceError("toNurbs failed on its %s (%s)" % (type(surface).__name__, e)) from None
    if not isinstance(nf.Surface, (Part.BSplineSurface, Part.BezierSurface)):
        raise _FaceError("toNurbs gave a %s" % type(nf.Surface).__name__)
    return nf, nf.Surface, True


def _spline_data(surface):
    """Homogeneous poles (nu, nv, 4) and the knot data of a B-spline or Bezier surface."""
    poles = np.array([[(p.x, p.y, p.z) for p in row] for row in surface.getPoles()], float)
    weights = np.array(surface.getWeights(), float)
    if not np.all(np.isfinite(poles)):
        raise _FaceError("non-finite control point")
    if not np.all(np.isfinite(weights)) or np.any(weights <= 0):
        raise _FaceError("weight %g (must be finite and > 0)"
                         % weights[~(np.isfinite(weights) & (weights > 0))][0])
    hom = np.concatenate([poles * weights[..., None], weights[..., None]], axis=2)
    if isinstance(surface, Part.BezierSurface):
        du, dv = surface.UDegree, surface.VDegree
        return hom, ([0.0, 1.0], [du + 1, du + 1], du, False), ([0.0, 1.0], [dv + 1, dv + 1],
                                                                 dv, False)
    return hom, (surface.getUKnots(), surface.getUMultiplicities(), surface.UDegree,
                 surface.isUPeriodic()), (surface.getVKnots(), surface.getVMultiplicities(),
                                          surface.VDegree, surface.isVPeriodic())


def _face_rect(nf, surface, u_periodic, v_periodic):
    """The face's parameter rectangle, clamped to the surface's domain where it is not periodic."""
    r = list(nf.ParameterRange)
    if not all(math.isfinite(x) for x in r):
        raise _FaceError("parameter range %r is not finite" % (r,))
    b = surface.bounds()
    if not u_periodic:
        r[0], r[1] = max(r[0], b[0]), min(r[1], b[1])
    if not v_periodic:
        r[2], r[3] = max(r[2], b[2]), min(r[3], b[3])
    if not (r[1] > r[0] and r[3] > r[2]):
        raise _FaceError("empty face (parameter range %r)" % (r,))
    return r


def _flatten_pcurve(curve, first, last, delta):
    """The pcurve over [first, last] as a polyline in (u, v), within delta."""
    if not isinstance(curve, Part.Geom2d.BSplineCurve2d):
        curve = curve.toBSpline(first, last)
    pts = np.array([(p.x, p.y) for p in curve.getPoles()], float)
    w = np.array(curve.getWeights(), float)
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(w)) and np.all(w > 0)):
        raise _FaceError("a trim curve has a non-finite pole or a non-positive weight")
    hom = np.column_stack([pts * w[:, None], w])
    return trims.flatten_bspline(hom, curve.getKnots(), curve.getMultiplicities(), curve.Degree,
                                 curve.isPeriodic(), first, last, delta)


def _face_loops(nf, rect, delta, warnings, name):
    """Trim loops of the face in its (u, v), or [] when its boundary is its parameter rectangle."""
    gap = 1e-4 * math.hypot(rect[1] - rect[0], rect[3] - rect[2])
    loops = []
    for k, wire in enumerate(nf.Wires):
        pieces = []
        # OrderedEdges visits a seam edge twice (once per pcurve), Edges only once.
        for edge in wire.OrderedEdges:
            c = nf.curveOnSurface(edge)
            if not c:
                raise _FaceError("wire %d: an edge has no curve on the surface" % k)
            pieces.append(_flatten_pcurve(c[0], c[1], c[2], delta))
        found, worst = trims.chain_loops(pieces, gap)
        if worst > gap:
            warnings.append("%s: wire %d does not close in parameter space (gap %.3g); closed "
                            "with a straight segment" % (name, k, worst))
        loops += found
    if not loops:
        raise _FaceError("no boundary")
    return [] if trims.is_natural_boundary(loops, rect, delta) else loops


def _approximation_error(face, patches, samples=3):
    """Largest distance from sample points of the patches to the original face's surface."""
    t = (np.arange(samples) + 0.5) / samples
    uu, vv = [a.ravel() for a in np.meshgrid(t, t, indexing="ij")]
    worst = 0.0
    surface = face.Surface
    for cp, _ in patches:
        for p in bezier.evaluate(cp, uu, vv):
            q = FreeCAD.Vector(*p)
            u, v = surface.parameter(q)
            worst = max(worst, (surface.value(u, v) - q).Length)
    return worst


def _convert_face(face, name, tolerance, size, warnings):
    """(patches [(cp, domain)], loops) of one face; raises _FaceError when it cannot be used."""
    nf, surface, via_nurbs = _exact_face(face)
    hom, (uk, um, ud, uper), (vk, vm, vd, vper) = _spline_data(surface)
    rect = _face_rect(nf, surface, uper, vper)
    try:
        pieces = bspline.surface_to_bezier(hom, uk, um, ud, vk, vm, vd, uper, vper,
                                           (rect[0], rect[1]), (rect[2], rect[3]))
    except ValueError as e:
        raise _FaceError(str(e)) from None
    patches = []
    for k, (cp, dom) in enumerate(pieces):
        why = bezier.degenerate_patch(cp)
        if why:
            warnings.append("%s: Bezier patch %d of %d over u [%.6g, %.6g] v [%.6g, %.6g]: %s; "
                            "skipped" % ((name, k, len(pieces)) + tuple(dom) + (why,)))
        else:
            patches.append((cp, dom))
    if not patches:
        raise _FaceError("no usable patch (empty face)")
    if via_nurbs:
        err = _approximation_error(face, patches)
        if err > APPROXIMATION_REPORT * size:
            warnings.append("%s: %s approximated by FreeCAD's toNurbs, deviation %.3g (%.3g of "
                            "the model size) at sample points"
                            % (name, type(face.Surface).__name__, err, err / size))
    mu, mv = trims.derivative_bounds(patches)
    loops = _face_loops(nf, rect, trims.uv_tolerance(tolerance, mu, mv), warnings, name)
    if face.Orientation == "Reversed":
        patches = [(np.ascontiguousarray(cp[::-1]), (-dom[1], -dom[0], dom[2], dom[3]))
                   for cp, dom in patches]
        loops = [lp * np.array([-1.0, 1.0]) for lp in loops]
    return patches, loops


def convert_shape(shape, faces=None, tolerance=None, label="shape"):
    """Trimmed rational Bezier patches of a shape's faces (all, or the 0-based indices ``faces``).

    ``tolerance``: the trim loops' chord error in model units (default 1e-5 of the model's
    bounding-box diagonal). ``label`` names the model in face names ("hammer.iges face 12") and
    warnings. Returns (PatchSet, warnings): ``source_face`` holds each patch's index into
    ``shape.Faces``; the PatchSet's faces (``face``, loops, ``face_name``) are the trimmed faces
    only, untrimmed patches have face -1.
    """
    all_faces = shape.Faces
    size = shape.BoundBox.DiagonalLength if all_faces else 0.0
    if not (math.isfinite(size) and size > 0):
        size = 1.0
    if tolerance is None:
        tolerance = DEFAULT_RELATIVE_TOLERANCE * size
    if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0):
        raise ConvertError("tolerance must be a positive number, got %r" % (tolerance,))
    warnings = []
    if faces is None:
        indices = range(len(all_faces))
    else:
        indices = []
        for i in faces:
            if isinstance(i, (int, np.integer)) and 0 <= i < len(all_faces):
                indices.append(int(i))
            else:
                raise ConvertError("%s: face %r does not exist (the model has %d faces, 0-based)"
                                   % (label, i, len(all_faces)))
    cps, degree, offset, domain, patch_face, source = [], [], [], [], [], []
    loop_offset, vertex_offset, loop_uv, names = [0], [0], [], []
    o = 0
    for i in indices:
        name = "%s face %d" % (label, i)
        try:
            patches, loops = _convert_face(all_faces[i], name, tolerance, size, warnings)
        except _FaceError as e:
            warnings.append("%s: %s; skipped" % (name, e))
            continue
        except Exception as e:  # a FreeCAD failure on one face must not stop the model
            warnings.append("%s: FreeCAD failed (%s: %s); skipped" % (name, type(e).__name__, e))
            continue
        f = -1
        if loops:
            f = len(names)
            names.append(name)
            for lp in loops:
                loop_uv.append(lp)
                vertex_offset.append(vertex_offset[-1] + len(lp))
            loop_offset.append(len(vertex_offset) - 1)
        for cp, dom in patches:
            degree.append(cp.shape[:2])
            offset.append(o)
            o += cp.shape[0] * cp.shape[1]
            cps.append(cp.reshape(-1, 4))
            domain.append(dom)
            patch_face.append(f)
            source.append(i)
    n = len(degree)
    degree = np.array(degree, np.int32).reshape(n, 2) - 1
    ps = PatchSet(degree, offset, np.concatenate(cps) if cps else np.zeros((0, 4)),
                  np.array(domain, float).reshape(n, 4), patch_face, loop_offset, vertex_offset,
                  np.concatenate(loop_uv) if loop_uv else None, face_name=names,
                  source_face=source)
    return ps, warnings


def convert_file(path, faces=None, tolerance=None):
    """``convert_shape`` of a model file (see ``read_shape``); face names use the file's name."""
    return convert_shape(read_shape(path), faces, tolerance, os.path.basename(path))


def patchset_to_json(ps):
    """The command line's patch file: ``{"patches": [...]}``, one entry per patch:

    - ``face``: the patch's face index in the source model (``source_face``; -1 if none);
    - ``degree``: [du, dv]; ``points``: (du+1) rows of (dv+1) homogeneous points [w x, w y, w z, w]
      (P[i][j], i along u);
    - ``domain``: [u0, u1, v0, v1], the patch's range of its face's parameters (patch parameters
      (s, t) in [0, 1]^2 map to u0 + s (u1 - u0), v0 + t (v1 - v0); for a reversed face u is minus
      FreeCAD's u, see the module doc);
    - ``trims``: the face's trim loops, a list of loops, each a list of [u, v] vertices in the
      face's parameters (closed, the last vertex not repeated); a point is on the face when it is
      inside an odd number of loops (even-odd). [] means untrimmed (the whole domain).
    """
    out = []
    for p in range(ps.n):
        f = int(ps.face[p])
        out.append({"face": int(ps.source_face[p]),
                    "degree": [int(d) for d in ps.degree[p]],
                    "points": ps.control_points(p).tolist(),
                    "domain": [float(x) for x in ps.domain[p]],
                    "trims": [lp.tolist() for lp in ps.loops_of_face(f)] if f >= 0 else []})
    return {"patches": out}
