"""A scene's settings as typed, frozen values (`Camera`, `RenderSettings`, `Grid`,
`PointLight`; lamp rigs are `lamps.Rig`), and the one table of limits (LIMITS) they are held to.

Each is built by ``from_dict`` from a scene file's entry (lengths in the file's unit, kept in
metres) and changed only by ``replace``, which makes a new one checked as the file's is: a
command-line option, an argument of ``render()`` and the macro API's settings meet the bounds
a scene file meets, and a loaded scene is never changed. Each also reads as the scene format's
dict (``cam["eye"]``, ``"ortho_height" in cam``, ``dict(settings)``). Errors are SceneError
naming the key, e.g. ``grids[1].nu``.
"""
import dataclasses
import math
import numbers
from collections import namedtuple
from collections.abc import Mapping

import numpy as np

from .bounds import MAX_COORD_M, MAX_INTENSITY


class SceneError(ValueError):
    """A scene that cannot be used; the message names the file and the key."""


MAX_SIDE = 16384         # camera pixels per side (the C library's own limit is 65536)
MAX_COUNT = 100000       # rows of a rig, tubes per row, grid points per side
RIG_FRAME_TOLERANCE = 1e-6  # a rig's axis and across: unit and perpendicular to this (as rig.c)

Limit = namedtuple("Limit", "kind low high low_open", defaults=(False,))
#: The bounds of every number a scene holds that an option or an argument may also give.
LIMITS = {
    "camera.width": Limit("whole", 1, MAX_SIDE),
    "camera.height": Limit("whole", 1, MAX_SIDE),
    "camera.fov_y_deg": Limit("number", 0.0, 179.0, True),
    "camera.ortho_height": Limit("number", 0.0, math.inf, True),
    "render.antialias": Limit("whole", 1, 16),
    "render.tolerance": Limit("number", 1e-9, 0.5),
    "render.threads": Limit("whole", 0, 256),
    "render.penumbra_lines": Limit("whole", 0, 16),
    "render.coherence_cell": Limit("whole", 1, 256),
    "render.max_work": Limit("number", 1e-3, 1e9),
    "grids.nu": Limit("whole", 1, MAX_COUNT),
    "grids.nv": Limit("whole", 1, MAX_COUNT),
    "point_lights.intensity": Limit("number", 0.0, MAX_INTENSITY),
}


# -- checks of one value -----------------------------------------------------------------------
def finite_vector(value, key, n=3):
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{key} must be a list of {n} numbers") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise SceneError(f"{key} must be a list of {n} finite numbers, got {value!r}")
    return a


def number(value, key, lo=-math.inf, hi=math.inf, lo_open=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not math.isfinite(value):
        raise SceneError(f"{key} must be a finite number, got {value!r}")
    if value < lo or value > hi or (lo_open and value == lo):
        bound = f"> {lo}" if lo_open else f">= {lo}"
        raise SceneError(f"{key} = {value!r} is out of range (must be {bound}"
                         + (f" and <= {hi})" if hi != math.inf else ")"))
    return float(value)


def whole(value, key, lo, hi):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
        raise SceneError(f"{key} must be a whole number in [{lo}, {hi}], got {value!r}")
    return int(value)


def truth(value, key):
    if not isinstance(value, (bool, np.bool_)):
        raise SceneError(f"{key} must be true or false, got {value!r}")
    return bool(value)


def setting(key, value, option=None, where=None):
    """`value` checked against LIMITS[key] ("render.tolerance", "camera.width", "grids.nu", ...);
    the message names `where` (default: the key, e.g. "grids[2].nu") and `option` too (a
    command-line option, an API argument) when the value comes from one."""
    kind, lo, hi, lo_open = LIMITS[key]
    where = where or key
    try:
        return whole(value, where, lo, hi) if kind == "whole" else \
            number(value, where, lo, hi, lo_open)
    except SceneError as e:
        raise SceneError(f"{option}: {e}" if option else str(e)) from None


def direction(value, key):
    """A direction, scaled to a largest component of 1 or -1 (or 0): its squares cannot
    overflow (an up of 1e308 was called parallel to the view)."""
    d = finite_vector(value, key)
    top = np.max(np.abs(d))
    return d / top if top > 0 else d


def point(value, key, unit):
    """A position (metres) within bounds.MAX_COORD_M of the origin."""
    p = finite_vector(value, key) * unit
    if not np.all(np.abs(p) <= MAX_COORD_M):
        raise SceneError(f"{key} {value!r} is beyond {MAX_COORD_M:g} m from the origin")
    return p


def only(d, allowed, key):
    """Refuse a `d` that is not an object or has a key outside `allowed`."""
    if not isinstance(d, Mapping):
        raise SceneError(f"{key} must be an object, got {type(d).__name__}")
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise SceneError(f"{key}: unknown key '{unknown[0]}' "
                         f"(allowed: {', '.join(sorted(allowed))})")


def _frozen(a):
    a = np.array(a, dtype=np.float64)
    a.flags.writeable = False
    return a


# -- the settings ------------------------------------------------------------------------------
class _SceneEntry(Mapping):
    """Reads as the scene format's dict of the fields (a field that is None is absent)."""

    def __getitem__(self, key):
        value = getattr(self, key, None) if key in self._names() else None
        if value is None:
            raise KeyError(key)
        return value

    def __iter__(self):
        return (k for k in self._names() if getattr(self, k) is not None)

    def __len__(self):
        return sum(1 for _ in self)

    def __eq__(self, other):
        return isinstance(other, Mapping) and set(self) == set(other) and all(
            np.array_equal(self[k], other[k]) for k in self)

    __hash__ = None

    @classmethod
    def _names(cls):
        return [f.name for f in dataclasses.fields(cls)]

    def _replaced(self, section, labels, changes):
        """The dict of self with `changes`, each checked against its LIMITS entry first (the
        message names labels[name], the option it came from, when given)."""
        unknown = sorted(set(changes) - set(self._names()))
        if unknown:
            raise SceneError(f"{section}: unknown key '{unknown[0]}'")
        for k, v in changes.items():
            if f"{section}.{k}" in LIMITS and v is not None:
                changes[k] = setting(f"{section}.{k}", v, (labels or {}).get(k))
        return dict(self, **changes)


@dataclasses.dataclass(frozen=True, eq=False)
class Camera(_SceneEntry):
    """A pinhole (or, with ortho_height, orthographic) camera; positions and ortho_height in
    metres, up scaled to a largest component of 1."""
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_y_deg: float = 35.0
    width: int = 640
    height: int = 480
    ortho_height: float = None

    KEYS = ("eye", "target", "up", "fov_y_deg", "width", "height", "ortho_height")

    @staticmethod
    def from_dict(c, unit_m=1.0, key="camera"):
        """The camera of a scene's ``camera`` entry, its lengths in units of unit_m metres."""
        only(c, Camera.KEYS, key)
        for k in ("eye", "target"):
            if k not in c:
                raise SceneError(f"{key}.{k} is missing")
        ortho = c.get("ortho_height")
        cam = Camera(
            eye=_frozen(point(c["eye"], f"{key}.eye", unit_m)),
            target=_frozen(point(c["target"], f"{key}.target", unit_m)),
            up=_frozen(direction(c.get("up", [0, 0, 1]), f"{key}.up")),
            fov_y_deg=setting("camera.fov_y_deg", c.get("fov_y_deg", 35.0),
                              where=f"{key}.fov_y_deg"),
            width=setting("camera.width", c.get("width", 640), where=f"{key}.width"),
            height=setting("camera.height", c.get("height", 480), where=f"{key}.height"),
            ortho_height=None if ortho is None else setting(
                "camera.ortho_height", ortho, where=f"{key}.ortho_height") * unit_m)
        view = cam.target - cam.eye
        if not np.linalg.norm(view) > 0:
            raise SceneError(f"{key}.target equals {key}.eye")
        if np.linalg.norm(np.cross(view, cam.up)) <= 1e-9 * np.linalg.norm(view) * max(
                np.linalg.norm(cam.up), 1e-300):
            raise SceneError(f"{key}.up is zero or parallel to the view direction")
        return cam

    def replace(self, labels=None, **changes):
        """This camera with `changes` (metres), checked as a scene file's camera is."""
        return Camera.from_dict(self._replaced("camera", labels, changes))

    @property
    def ortho(self):
        return self.ortho_height is not None


@dataclasses.dataclass(frozen=True, eq=False)
class RenderSettings(_SceneEntry):
    """A scene's ``render`` entry."""
    antialias: int = 2
    shadows: bool = True
    specular: bool = True
    tolerance: float = 1e-3
    diffuse_model: str = "cylinder"
    threads: int = 0
    penumbra_lines: int = 0
    coherence_cell: int = 32
    max_work: float = 60.0  # seconds: work estimated beyond it is refused (memory.check_work)
    shadow_method: str = "pencil"

    # the keys that name one of a few choices
    CHOICES = {"diffuse_model": ("cylinder", "strip"), "shadow_method": ("pencil", "clip")}

    @staticmethod
    def from_dict(r, key="render"):
        only(r, RenderSettings._names(), key)
        out = {}
        for k in RenderSettings._names():
            value = r.get(k, getattr(RenderSettings, k))
            if f"render.{k}" in LIMITS:
                out[k] = setting(f"render.{k}", value, where=f"{key}.{k}")
            elif k in RenderSettings.CHOICES:
                choices = RenderSettings.CHOICES[k]
                if not isinstance(value, str) or value not in choices:
                    raise SceneError(f"{key}.{k} must be " + " or ".join(f"'{c}'" for c in choices)
                                     + f", got {value!r}")
                out[k] = value
            else:
                out[k] = truth(value, f"{key}.{k}")
        return RenderSettings(**out)

    def replace(self, labels=None, **changes):
        """These settings with `changes`, checked as a scene file's are."""
        return RenderSettings.from_dict(self._replaced("render", labels, changes))


@dataclasses.dataclass(frozen=True, eq=False)
class Grid(_SceneEntry):
    """An illuminance grid: nu x nv points over the parallelogram origin + [0, 1] u + [0, 1] v
    (metres), lit from the side of the unit normal."""
    name: str
    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    nu: int
    nv: int
    normal: np.ndarray

    KEYS = ("name", "origin", "u", "v", "nu", "nv", "normal")

    @staticmethod
    def from_dict(g, unit_m=1.0, key="grids[0]", index=0):
        only(g, Grid.KEYS, key)
        normal = finite_vector(g.get("normal", [0, 0, 1]), key + ".normal")
        if not np.linalg.norm(normal) > 0:
            raise SceneError(f"{key}.normal must not be zero")
        return Grid(name=str(g.get("name", f"grid{index}")),
                    origin=_frozen(point(g.get("origin"), key + ".origin", unit_m)),
                    u=_frozen(point(g.get("u"), key + ".u", unit_m)),
                    v=_frozen(point(g.get("v"), key + ".v", unit_m)),
                    nu=setting("grids.nu", g.get("nu"), where=key + ".nu"),
                    nv=setting("grids.nv", g.get("nv"), where=key + ".nv"),
                    normal=_frozen(normal / np.linalg.norm(normal)))


@dataclasses.dataclass(frozen=True, eq=False)
class PointLight(_SceneEntry):
    """An isotropic point light (the paper's Fig. 9b comparison): position (metres), intensity
    (cd)."""
    position: np.ndarray
    intensity: float

    @staticmethod
    def from_dict(p, unit_m=1.0, key="point_lights[0]"):
        only(p, ("position", "intensity"), key)
        if "position" not in p:
            raise SceneError(f"{key}.position is missing")
        return PointLight(position=_frozen(point(p["position"], key + ".position", unit_m)),
                          intensity=setting("point_lights.intensity", p.get("intensity"),
                                            where=key + ".intensity"))
