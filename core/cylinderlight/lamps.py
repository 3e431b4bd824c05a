"""Lamp rigs (the paper's C-plane with parallel tubes, sec. 2) and point lights.

A rig comes from a scene file's ``lamps`` entry (SCENE_FORMAT.md)::

    {"frame": {"origin": [x, y, z], "axis": [1, 0, 0], "across": [0, 1, 0]},
     "rows": 12, "row_pitch": 0.15,            # or "row_offsets": [...]
     "tubes_per_row": 4, "tube_length": 0.6, "tube_gap": 0.05,
     "diameter": 0.026, "luminance": 10000,    # or "flux_lm": lumens per tube
     "kind": "tube"}                           # extension: "tube" (default), "flat", "line"

``kind``: "tube" is the Lambertian cylinder of diameter d; "flat" a one-sided Lambertian strip of
width d in the C-plane facing ``axis x across``; "line" a linear source, the tube's limit of zero
width with L * d kept (the paper's method covers all three).

A rig's lengths are converted to metres with ``scale_to_m`` (the scene's unit in metres), like every
other length of a loaded scene: lux needs metres for the flux of a tube (a Lambertian cylinder of
diameter d and length l emits flux = pi^2 * L * d * l) and for the inverse-square law of point
lights.
"""
import dataclasses
import json
import math

import numpy as np

from . import _clib
from .bounds import MAX_COORD_M, MAX_LUMINANCE
from .settings import MAX_COUNT, RIG_FRAME_TOLERANCE, PointLight, SceneError

KINDS = {"tube": _clib.SOURCE_TUBE, "flat": _clib.SOURCE_FLAT, "line": _clib.SOURCE_LINE}
_RIG_KEYS = {"frame", "rows", "row_pitch", "row_offsets", "tubes_per_row", "tube_length",
             "tube_gap", "diameter", "luminance", "flux_lm", "kind", "name"}
_FRAME_KEYS = {"origin", "axis", "across"}


class RigError(ValueError):
    """A lamp rig that the scene format does not allow; the message names the key."""


@dataclasses.dataclass(frozen=True, eq=False)
class Rig:
    """One C-plane of parallel tubes (metres), frozen: the arrays the C library reads (read-only),
    kept alive with `.struct`.

    Row k's axis is the line ``origin + row_offsets[k] * across + x * axis``; tube j of every row
    covers ``x`` in ``[tube_x0[j], tube_x1[j]]``. ``normal = axis x across`` is the emitting side.
    """
    origin: np.ndarray
    axis: np.ndarray
    across: np.ndarray
    row_offsets: np.ndarray
    tube_x0: np.ndarray
    tube_x1: np.ndarray
    radius: float
    luminance: float
    kind: str = "tube"
    name: str = None

    def __post_init__(self):
        def arrays(**named):
            for key, (value, shape) in named.items():
                a = _clib.f64(value).reshape(shape).copy()
                a.flags.writeable = False
                object.__setattr__(self, key, a)

        arrays(origin=(self.origin, 3), axis=(self.axis, 3), across=(self.across, 3),
               row_offsets=(self.row_offsets, -1), tube_x0=(self.tube_x0, -1),
               tube_x1=(self.tube_x1, -1))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "luminance", float(self.luminance))
        self._check()
        normal = np.cross(self.axis, self.across)
        normal.flags.writeable = False
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "struct", _clib.Rig(
            origin=_clib.vec3(self.origin), axis=_clib.vec3(self.axis),
            across=_clib.vec3(self.across), normal=_clib.vec3(self.normal),
            kind=KINDS[self.kind], radius=self.radius, luminance=self.luminance,
            nrows=len(self.row_offsets), row_offset=_clib.ptr(self.row_offsets),
            ntubes=len(self.tube_x0), tube_x0=_clib.ptr(self.tube_x0),
            tube_x1=_clib.ptr(self.tube_x1)))

    def _check(self):
        for name in ("axis", "across"):
            if not abs(np.linalg.norm(getattr(self, name)) - 1.0) <= RIG_FRAME_TOLERANCE:
                raise RigError(f"rig {name} must be a unit vector")
        if not abs(float(self.axis @ self.across)) <= RIG_FRAME_TOLERANCE:
            raise RigError("rig axis and across must be perpendicular")
        if self.kind not in KINDS:
            raise RigError(f"rig kind must be one of {sorted(KINDS)}, not {self.kind!r}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise RigError("rig radius must be > 0")
        if not (np.isfinite(self.luminance) and self.luminance >= 0):
            raise RigError("rig luminance must be >= 0")
        if len(self.tube_x0) != len(self.tube_x1):
            raise RigError("rig tube_x0 and tube_x1 differ in length")
        arrays = (self.origin, self.row_offsets, self.tube_x0, self.tube_x1)
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise RigError("rig values must be finite")
        if np.any(self.tube_x1 <= self.tube_x0) or np.any(self.tube_x0[1:] < self.tube_x1[:-1]):
            raise RigError("rig tubes must be increasing and not overlap")

    @property
    def nrows(self):
        return len(self.row_offsets)

    @property
    def ntubes(self):
        return len(self.tube_x0)


def _vec(value, key):
    try:
        v = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RigError(f"{key} must be [x, y, z]") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise RigError(f"{key} must be [x, y, z] of finite numbers")
    return v


def _number(entry, key, where, positive=False, default=None):
    if key not in entry:
        if default is None:
            raise RigError(f"{where}.{key} is missing")
        return default
    value = entry[key]
    # math.isfinite, not numpy's: a JSON integer beyond 64 bits (2.1e47) is a Python int numpy
    # has no type for
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RigError(f"{where}.{key} must be a number")
    if positive and not value > 0:
        raise RigError(f"{where}.{key} must be > 0")
    if not positive and value < 0:
        raise RigError(f"{where}.{key} must be >= 0")
    if not value <= MAX_COORD_M:  # a length (or a luminance, bounded tighter below)
        raise RigError(f"{where}.{key} must be at most {MAX_COORD_M:g}")
    return float(value)


def _count(entry, key, where):
    if key not in entry:
        raise RigError(f"{where}.{key} is missing")
    value = entry[key]
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_COUNT:
        raise RigError(f"{where}.{key} must be an integer in [1, {MAX_COUNT}]")
    return value


def rig_from_dict(entry, where="lamps[0]", scale_to_m=1.0):
    """The Rig (in metres) of a scene's lamp rig entry `entry`, named `where` in messages, whose
    lengths are in units of `scale_to_m` metres. Raises RigError naming the key, e.g.
    "lamps[0].row_pitch must be > 0"."""
    if isinstance(scale_to_m, bool) or not isinstance(scale_to_m, (int, float)) or \
            not (np.isfinite(scale_to_m) and scale_to_m > 0):
        raise RigError("scale_to_m must be a number > 0")
    if not isinstance(entry, dict):
        raise RigError(f"{where} must be an object")
    unknown = sorted(set(entry) - _RIG_KEYS)
    if unknown:
        raise RigError(f"{where}.{unknown[0]} is not a lamp rig key")
    frame = entry.get("frame")
    if not isinstance(frame, dict):
        raise RigError(f"{where}.frame is missing (an object with origin, axis, across)")
    unknown = sorted(set(frame) - _FRAME_KEYS)
    if unknown:
        raise RigError(f"{where}.frame.{unknown[0]} is not a frame key")
    for key in sorted(_FRAME_KEYS):
        if key not in frame:
            raise RigError(f"{where}.frame.{key} is missing")
    origin = _vec(frame["origin"], f"{where}.frame.origin")
    axis = _vec(frame["axis"], f"{where}.frame.axis")
    across = _vec(frame["across"], f"{where}.frame.across")
    for key, v in (("axis", axis), ("across", across)):
        if not np.max(np.abs(v)) > 0:
            raise RigError(f"{where}.frame.{key} must not be zero")
    # scaled to a largest component of 1 first: the norm of [1e308, 1e308, 0] overflows
    axis, across = axis / np.max(np.abs(axis)), across / np.max(np.abs(across))
    axis = axis / np.linalg.norm(axis)
    across = across / np.linalg.norm(across)
    if not abs(axis @ across) <= RIG_FRAME_TOLERANCE:
        raise RigError(f"{where}.frame: axis and across are not perpendicular "
                       f"(cosine {axis @ across:.3g})")
    # make them exactly perpendicular (the C library relies on it)
    across = across - (axis @ across) * axis
    across /= np.linalg.norm(across)

    if "row_offsets" in entry:
        if "rows" in entry or "row_pitch" in entry:
            raise RigError(f"{where}.row_offsets excludes rows and row_pitch")
        offsets = entry["row_offsets"]
        if (not isinstance(offsets, list) or not 1 <= len(offsets) <= MAX_COUNT or
                not all(isinstance(o, (int, float)) and not isinstance(o, bool)
                        and np.isfinite(o) for o in offsets)):
            raise RigError(f"{where}.row_offsets must be a list of 1 to {MAX_COUNT} numbers")
        offsets = np.array(offsets, dtype=np.float64)
    else:
        rows = _count(entry, "rows", where)
        pitch = _number(entry, "row_pitch", where, positive=True,
                        default=1.0 if rows == 1 else None)
        offsets = np.arange(rows) * pitch

    ntubes = _count(entry, "tubes_per_row", where)
    length = _number(entry, "tube_length", where, positive=True)
    gap = _number(entry, "tube_gap", where, default=0.0)
    diameter = _number(entry, "diameter", where, positive=True)
    spacing = np.diff(np.sort(offsets))
    if spacing.size and spacing.min() < diameter:  # tubes inside tubes: no rig, and no end of work
        raise RigError(f"{where}.{'row_offsets' if 'row_offsets' in entry else 'row_pitch'}: "
                       f"rows {spacing.min():g} apart, closer than the tubes' diameter "
                       f"{diameter:g}: the tubes would overlap")
    start = np.arange(ntubes) * (length + gap)

    if ("luminance" in entry) == ("flux_lm" in entry):
        raise RigError(f"{where}: give exactly one of luminance and flux_lm")
    kind = entry.get("kind", "tube")
    if kind not in KINDS:
        raise RigError(f"{where}.kind must be one of {sorted(KINDS)}, not {kind!r}")
    k = float(scale_to_m)
    if "luminance" in entry:
        luminance = _number(entry, "luminance", where)
    else:
        # a Lambertian cylinder (and its zero-width limit, the line) emits pi^2 L d l, a one-sided
        # Lambertian rectangle d x l emits pi L d l
        per_luminance = (np.pi if kind == "flat" else np.pi ** 2) * diameter * length * k * k
        luminance = _number(entry, "flux_lm", where) / per_luminance
    if not luminance <= MAX_LUMINANCE:
        raise RigError(f"{where}.{'luminance' if 'luminance' in entry else 'flux_lm'}: a "
                       f"luminance of {luminance:.3g} cd/m^2, above {MAX_LUMINANCE:g}")
    reach = np.abs(origin) + np.max(np.abs(offsets)) + (start[-1] + length + diameter)
    if not np.all(reach * k <= MAX_COORD_M):
        raise RigError(f"{where}: the rig reaches beyond {MAX_COORD_M:g} m from the origin "
                       "(frame.origin, row_pitch or row_offsets, tube_length, tube_gap)")
    name = entry.get("name")
    if name is not None and not isinstance(name, str):
        raise RigError(f"{where}.name must be a string")
    return Rig(origin * k, axis, across, offsets * k, start * k, (start + length) * k,
               diameter / 2 * k, luminance, kind=kind, name=name)


#: the keys of a lamp entry (a rig, or a tunnel to fit) that are lengths
LENGTH_KEYS = ("row_pitch", "tube_length", "tube_gap", "diameter")


def scale_rig(entry, k):
    """A lamp entry with every length multiplied by k (a change of units; luminance and flux
    unchanged)."""
    out = dict(entry)
    if "frame" in entry:
        out["frame"] = dict(entry["frame"], origin=[c * k for c in entry["frame"]["origin"]])
    if "row_offsets" in entry:
        out["row_offsets"] = [x * k for x in entry["row_offsets"]]
    for key in LENGTH_KEYS:
        if key in entry:
            out[key] = entry[key] * k
    return out


def rigs_from_scene(lamps, scale_to_m=1.0):
    """Every rig (in metres) of a scene's ``lamps`` list."""
    if not isinstance(lamps, list):
        raise RigError("lamps must be a list of lamp rigs")
    return [rig_from_dict(entry, f"lamps[{i}]", scale_to_m) for i, entry in enumerate(lamps)]


def rig_array(rigs):
    """A C array of the rigs' structs for cl_shade (the Rig objects must stay alive)."""
    return _clib.rig_array([rig.struct for rig in rigs])


def tubes(rig):
    """Every tube's axis end points in world coordinates: an array (nrows * ntubes, 2, 3), row by
    row, tubes in order along the axis."""
    base = rig.origin + rig.row_offsets[:, None] * rig.across            # (nrows, 3)
    ends = np.stack([rig.tube_x0, rig.tube_x1], axis=1)                  # (ntubes, 2)
    pts = base[:, None, None, :] + ends[None, :, :, None] * rig.axis     # (nrows, ntubes, 2, 3)
    return pts.reshape(-1, 2, 3)


def point_light_illuminance(P, N, lights, scale_to_m=1.0, visible=None):
    """Illuminance (lux) at points P (n, 3) with unit normals N (n, 3) from isotropic point lights
    (the paper's Fig. 9b comparison): E = I cos(theta) / dist^2, dist in metres, times
    visible(position) (the share of the light each point sees: shadows.point_light_visible) when
    given, else unshadowed. `lights`: settings.PointLight values, or a scene's ``point_lights``
    list (positions in units of scale_to_m metres)."""
    try:
        lights = [p if isinstance(p, PointLight) else
                  PointLight.from_dict(p, 1.0, f"point_lights[{i}]") for i, p in enumerate(lights)]
    except SceneError as e:
        raise RigError(str(e)) from None
    P = np.atleast_2d(np.asarray(P, dtype=np.float64))
    N = np.atleast_2d(np.asarray(N, dtype=np.float64))
    E = np.zeros(len(P))
    for light in lights:
        d = light.position - P
        d2 = np.einsum("ij,ij->i", d, d)
        cos_d = np.einsum("ij,ij->i", d, N)
        with np.errstate(divide="ignore", invalid="ignore"):
            e = light.intensity * np.maximum(cos_d, 0.0) / (d2 * np.sqrt(d2))
        e = np.where(d2 > 0, e, 0.0) / scale_to_m ** 2
        E += e if visible is None else e * visible(light.position)
    return E


def rig_file(path):
    """The lamp entries of a rig file, in mm: a scene file (its ``lamps``, in its ``units``), a
    JSON list of rigs or one rig (in mm unless the file gives ``units``)."""
    from .scene import UNITS

    try:
        with open(path) as f:
            d = json.load(f)
    except (OSError, ValueError) as e:
        raise ValueError(f"rig file {path}: {e}") from None
    units = d.get("units", "mm") if isinstance(d, dict) else "mm"
    if units not in UNITS:
        raise ValueError(f"rig file {path}: units must be 'm' or 'mm', got {units!r}")
    entries = d.get("lamps", [d]) if isinstance(d, dict) and "frame" not in d else (
        d if isinstance(d, list) else [d])
    if not entries or not all(isinstance(e, dict) for e in entries):
        raise ValueError(f"rig file {path}: no lamp rig in it (give a scene's lamps, a list of "
                         "rigs or one rig)")
    try:
        return [scale_rig(e, UNITS[units] / 1e-3) for e in entries]
    except (TypeError, KeyError) as e:
        raise ValueError(f"rig file {path}: a rig's frame.origin or a length is not a number "
                         f"({e})") from None
