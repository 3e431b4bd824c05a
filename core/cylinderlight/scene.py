"""Scenes in the format ``cylinderlight-scene/1`` (docs/scene_format.md): load, validate, convert.

Every length is converted to metres at load time (lux needs metres); ``Scene.unit_m`` remembers the
file's unit so outputs in "the scene's units" (depth) can be converted back. Errors are
``SceneError`` with the path of the offending key, e.g. ``objects[2].transform.scale``.
"""
import json
import math
import numbers
import os
import warnings

import numpy as np

from .bounds import MAX_COORD_M, MAX_INTENSITY, precision_error
from .patchset import PatchSet

FORMAT = "cylinderlight-scene/1"
UNITS = {"m": 1.0, "mm": 1e-3}


class SceneError(ValueError):
    """A scene that cannot be used; the message names the file and the key."""


TOP_KEYS = {"format", "description", "units", "camera", "materials", "objects", "lamps",
            "point_lights", "grids", "render"}
MATERIAL_KEYS = {"diffuse", "specular", "exponent", "lobe"}
OBJECT_GEOMETRY = ("bpt", "cad", "quad", "box", "patches")
OBJECT_KEYS = set(OBJECT_GEOMETRY) | {"material", "transform", "faces", "name"}
RENDER_DEFAULTS = {"antialias": 2, "shadows": True, "specular": True, "tolerance": 1e-3,
                   "diffuse_model": "cylinder", "threads": 0, "penumbra_lines": 0,
                   "coherence_cell": 32, "shadow_method": "pencil"}
GRID_KEYS = {"name", "origin", "u", "v", "nu", "nv", "normal"}
MAX_SIDE = 16384
MAX_SCENE_BYTES = 256 << 20  # a scene is settings and names; its models are other files
# The numeric settings a command-line option or an API argument can override, with the bounds the
# scene loader holds them to (kind, low, high): an override goes through `setting`, as the key.
SETTINGS = {"render.antialias": ("whole", 1, 16), "render.tolerance": ("number", 1e-9, 0.5),
            "render.threads": ("whole", 0, 256), "render.penumbra_lines": ("whole", 0, 16),
            "render.coherence_cell": ("whole", 1, 256), "camera.width": ("whole", 1, MAX_SIDE),
            "camera.height": ("whole", 1, MAX_SIDE)}


def _finite_vec(value, key, n=3):
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{key} must be a list of {n} numbers")
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise SceneError(f"{key} must be a list of {n} finite numbers, got {value!r}")
    return a


def _number(value, key, lo=-math.inf, hi=math.inf, lo_open=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneError(f"{key} must be a finite number, got {value!r}")
    if value < lo or value > hi or (lo_open and value == lo):
        bound = f"> {lo}" if lo_open else f">= {lo}"
        raise SceneError(f"{key} = {value!r} is out of range (must be {bound}"
                         + (f" and <= {hi})" if hi != math.inf else ")"))
    return float(value)


def _integer(value, key, lo, hi):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not lo <= value <= hi:
        raise SceneError(f"{key} must be a whole number in [{lo}, {hi}], got {value!r}")
    return value


def setting(key, value, option=None):
    """`value` for the setting `key` (one of SETTINGS: "render.tolerance", "camera.width", ...),
    checked as the scene loader checks the key; the message names `option` too (a command-line
    option, an API argument) when the value comes from one."""
    kind, lo, hi = SETTINGS[key]
    try:
        return _integer(value, key, lo, hi) if kind == "whole" else _number(value, key, lo, hi)
    except SceneError as e:
        raise SceneError(f"{option}: {e}" if option else str(e)) from None


def _direction(value, key):
    """A direction, scaled to a largest component of 1 or -1 (or 0): its squares cannot
    overflow (an up of 1e308 was called parallel to the view)."""
    d = _finite_vec(value, key)
    top = np.max(np.abs(d))
    return d / top if top > 0 else d


def _point(value, key, unit):
    """A position (metres) within bounds.MAX_COORD_M of the origin."""
    p = _finite_vec(value, key) * unit
    if not np.all(np.abs(p) <= MAX_COORD_M):
        raise SceneError(f"{key} {value!r} is beyond {MAX_COORD_M:g} m from the origin")
    return p


def _colour(value, key):
    """A reflectance per channel, in [0, 1]: a surface reflects at most the light it gets (and
    1e308 made the radiance inf)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value] * 3
    c = _finite_vec(value, key)
    if np.any(c < 0) or np.any(c > 1):
        raise SceneError(f"{key} must be a reflectance in [0, 1] per channel, got {value!r}")
    return c


def _only(d, allowed, key):
    if not isinstance(d, dict):
        raise SceneError(f"{key} must be an object, got {type(d).__name__}")
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise SceneError(f"{key}: unknown key '{unknown[0]}' (allowed: {', '.join(sorted(allowed))})")


class Material:
    def __init__(self, name, d):
        key = f"materials.{name}"
        _only(d, MATERIAL_KEYS, key)
        self.name = name
        self.diffuse = _colour(d.get("diffuse", 0.0), key + ".diffuse")
        self.specular = _colour(d.get("specular", 0.0), key + ".specular")
        self.exponent = _number(d.get("exponent", 1.0), key + ".exponent", 0.0, 1e9)
        lobe = d.get("lobe", "normalised")
        if lobe not in ("normalised", "paper"):
            raise SceneError(f"{key}.lobe must be 'normalised' or 'paper', got {lobe!r}")
        self.normalised = lobe == "normalised"

    @property
    def has_specular(self):
        return bool(np.any(self.specular > 0))


class Scene:
    """A validated scene: patches (metres), rigs, materials, camera, grids and render settings."""

    def __init__(self):
        self.base_dir = "."
        self.description = ""
        self.unit_m = 1.0
        self.camera = None
        self.materials = []
        self.patches = PatchSet.from_patches([])
        self.objects = []
        self.rigs = []
        self.tunnels = []  # lamp entries {"fit": "tunnel"}: rigs fitted to the view at render time
        self.point_lights = []
        self.grids = []
        self.render = dict(RENDER_DEFAULTS)
        self.warnings = []
        self.source = None  # the dict as given (for reports and export)
        self.inputs = []  # the files it was read from (its own, its models'): no output may be one

    @staticmethod
    def from_dict(d, base_dir=".", name="scene"):
        s = Scene()
        s.base_dir = base_dir
        s.source = d
        _only(d, TOP_KEYS, name)
        if d.get("format") != FORMAT:
            raise SceneError(f"{name}: format must be '{FORMAT}', got {d.get('format')!r}")
        s.description = str(d.get("description", ""))
        units = d.get("units", "m")
        if not isinstance(units, str) or units not in UNITS:
            raise SceneError(f"units must be 'm' or 'mm', got {units!r}")
        s.unit_m = UNITS[units]
        s._load_render(d.get("render", {}))
        s._load_camera(d.get("camera"))
        s._load_materials(d.get("materials", {}))
        s._load_objects(d.get("objects", []))
        s._load_lamps(d.get("lamps", []))
        s._load_point_lights(d.get("point_lights", []))
        s._load_grids(d.get("grids", []))
        s.check_precision(s.render["tolerance"])
        return s

    # -- sections ---------------------------------------------------------------------------
    def _load_render(self, r):
        _only(r, RENDER_DEFAULTS, "render")
        out = dict(RENDER_DEFAULTS)
        out.update(r)
        out["antialias"] = setting("render.antialias", out["antialias"])
        for k in ("shadows", "specular"):
            if not isinstance(out[k], bool):
                raise SceneError(f"render.{k} must be true or false, got {out[k]!r}")
        out["tolerance"] = setting("render.tolerance", out["tolerance"])
        if out["diffuse_model"] not in ("cylinder", "strip"):
            raise SceneError("render.diffuse_model must be 'cylinder' or 'strip', "
                             f"got {out['diffuse_model']!r}")
        for k in ("threads", "penumbra_lines", "coherence_cell"):
            out[k] = setting("render." + k, out[k])
        if out["shadow_method"] not in ("pencil", "clip"):
            raise SceneError("render.shadow_method must be 'pencil' or 'clip', "
                             f"got {out['shadow_method']!r}")
        self.render = out

    def _load_camera(self, c):
        if c is None:
            self.camera = None
            return
        _only(c, {"eye", "target", "up", "fov_y_deg", "width", "height", "ortho_height"}, "camera")
        for k in ("eye", "target"):
            if k not in c:
                raise SceneError(f"camera.{k} is missing")
        cam = {"eye": _point(c["eye"], "camera.eye", self.unit_m),
               "target": _point(c["target"], "camera.target", self.unit_m),
               "up": _direction(c.get("up", [0, 0, 1]), "camera.up"),
               "fov_y_deg": _number(c.get("fov_y_deg", 35.0), "camera.fov_y_deg", 0.0, 179.0, True),
               "width": setting("camera.width", c.get("width", 640)),
               "height": setting("camera.height", c.get("height", 480))}
        if "ortho_height" in c:
            cam["ortho_height"] = _number(c["ortho_height"], "camera.ortho_height", 0.0,
                                          lo_open=True) * self.unit_m
        view = cam["target"] - cam["eye"]
        if not np.linalg.norm(view) > 0:
            raise SceneError("camera.target equals camera.eye")
        if np.linalg.norm(np.cross(view, cam["up"])) <= 1e-9 * np.linalg.norm(view) * max(
                np.linalg.norm(cam["up"]), 1e-300):
            raise SceneError("camera.up is zero or parallel to the view direction")
        self.camera = cam

    def _load_materials(self, mats):
        if not isinstance(mats, dict):
            raise SceneError("materials must be an object of name -> material")
        self.materials = [Material(name, m) for name, m in mats.items()]
        self._material_index = {m.name: i for i, m in enumerate(self.materials)}

    def _load_objects(self, objs):
        if not isinstance(objs, list):
            raise SceneError("objects must be a list")
        from . import geometry

        sets = []
        for i, o in enumerate(objs):
            key = f"objects[{i}]"
            _only(o, OBJECT_KEYS, key)
            kinds = [k for k in OBJECT_GEOMETRY if k in o]
            if len(kinds) != 1:
                raise SceneError(f"{key} needs exactly one of {', '.join(OBJECT_GEOMETRY[:4])}")
            kind = kinds[0]
            mat = o.get("material")
            if not isinstance(mat, str) or mat not in self._material_index:
                raise SceneError(f"{key}.material {mat!r} is not in materials")
            try:
                ps = self._object_patches(o, kind, key, geometry)
                m = geometry.transform_matrix(o.get("transform", {}), key + ".transform")
            except geometry.GeometryError as e:
                raise SceneError(f"{key}: {e}") from None
            m = np.diag([self.unit_m] * 3 + [1.0]) @ m
            ps = ps.transformed(m)
            reach = float(np.max(np.abs(ps.bounds()))) if ps.n else 0.0
            if not reach <= MAX_COORD_M:
                raise SceneError(f"{key}: its patches reach {reach:.3g} m from the origin (its "
                                 f"{kind}, its transform), beyond {MAX_COORD_M:g} m")
            ps.material[:] = self._material_index[mat]
            ps.object_index[:] = i
            self.objects.append({"kind": kind, "name": o.get("name", f"{kind} {i}"),
                                 "material": mat, "patches": ps.n})
            sets.append(ps)
        self.patches = PatchSet.concat(sets)

    def _object_patches(self, o, kind, key, geometry):
        if kind == "bpt":
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", geometry.GeometryWarning)
                ps = geometry.read_bpt(self._path(o["bpt"], key + ".bpt"))
            self.warnings += [f"{key}.bpt: {w.message}" for w in caught]
            return ps
        if kind == "quad":
            pts = o["quad"]
            if not isinstance(pts, list) or len(pts) != 4:
                raise SceneError(f"{key}.quad must be a list of 4 points")
            return geometry.quad_patches([_point(p, f"{key}.quad[{j}]", 1.0)
                                          for j, p in enumerate(pts)])
        if kind == "box":
            b = o["box"]
            _only(b, {"min", "max"}, key + ".box")
            lo = _point(b.get("min"), key + ".box.min", 1.0)
            hi = _point(b.get("max"), key + ".box.max", 1.0)
            if not np.all(hi > lo):
                raise SceneError(f"{key}.box: max must exceed min on every axis")
            return geometry.box_patches(lo, hi)
        if kind == "patches":  # in-memory extension for the Python API (never in JSON)
            if not isinstance(o["patches"], PatchSet):
                raise SceneError(f"{key}.patches must be a PatchSet (Python API only)")
            return o["patches"]
        path = self._path(o["cad"], key + ".cad")
        faces = o.get("faces")
        if faces is not None and (not isinstance(faces, list) or not all(
                isinstance(f, int) and not isinstance(f, bool) and f >= 0 for f in faces)):
            raise SceneError(f"{key}.faces must be a list of face indices >= 0")
        try:
            from freecad_cylinderlight.convert import ConvertError, convert_file
        except ImportError as e:
            raise SceneError(f"{key}.cad needs FreeCAD to read {os.path.basename(path)} ({e})")
        try:
            ps, conv_warnings = convert_file(path, faces=faces)
        except ConvertError as e:
            raise SceneError(f"{key}: {e}") from None
        self.warnings += [f"{key}: {w}" for w in conv_warnings]
        return ps

    def _path(self, rel, key):
        if not isinstance(rel, str) or not rel:
            raise SceneError(f"{key} must be a file name")
        path = rel if os.path.isabs(rel) else os.path.join(self.base_dir, rel)
        if not os.path.isfile(path):
            raise SceneError(f"{key}: file not found: {path}")
        self.inputs.append(path)
        return path

    def _load_lamps(self, lamps):
        if not isinstance(lamps, list):
            raise SceneError("lamps must be a list of rigs")
        from . import lamps as lampmod
        from . import tunnel

        try:
            for i, entry in enumerate(lamps):
                if tunnel.is_tunnel(entry):
                    spec = tunnel.spec_from_dict(entry, i, self.unit_m)
                    bad = [t for t in spec.targets or () if t >= len(self.objects)]
                    if bad:
                        raise SceneError(f"lamps[{i}].targets: no object {bad[0]} (the scene "
                                         f"has {len(self.objects)})")
                    self.tunnels.append(spec)
                else:
                    self.rigs.append(lampmod.rig_from_dict(entry, f"lamps[{i}]", self.unit_m))
        except lampmod.RigError as e:
            raise SceneError(str(e)) from None

    def _load_point_lights(self, lights):
        if not isinstance(lights, list):
            raise SceneError("point_lights must be a list")
        out = []
        for i, p in enumerate(lights):
            key = f"point_lights[{i}]"
            _only(p, {"position", "intensity"}, key)
            out.append({"position": _point(p.get("position"), key + ".position", self.unit_m),
                        "intensity": _number(p.get("intensity"), key + ".intensity", 0.0,
                                             MAX_INTENSITY)})
        self.point_lights = out

    def _load_grids(self, grids):
        if not isinstance(grids, list):
            raise SceneError("grids must be a list")
        out = []
        for i, g in enumerate(grids):
            key = f"grids[{i}]"
            _only(g, GRID_KEYS, key)
            grid = {"name": str(g.get("name", f"grid{i}")),
                    "origin": _point(g.get("origin"), key + ".origin", self.unit_m),
                    "u": _point(g.get("u"), key + ".u", self.unit_m),
                    "v": _point(g.get("v"), key + ".v", self.unit_m),
                    "nu": _integer(g.get("nu"), key + ".nu", 1, 100000),
                    "nv": _integer(g.get("nv"), key + ".nv", 1, 100000),
                    "normal": _finite_vec(g.get("normal", [0, 0, 1]), key + ".normal")}
            if not np.linalg.norm(grid["normal"]) > 0:
                raise SceneError(f"{key}.normal must not be zero")
            grid["normal"] = grid["normal"] / np.linalg.norm(grid["normal"])
            out.append(grid)
        self.grids = out

    # -- queries ------------------------------------------------------------------------------
    @property
    def needs_specular(self):
        """Whether any material reflects specularly (else no specular work is done at all)."""
        return self.render["specular"] and any(m.has_specular for m in self.materials)

    def check_precision(self, tolerance):
        """Refuse a scene whose coordinates are too coarse for its size at `tolerance`
        (bounds.precision_error): it would render wrong, or not at all, without a word."""
        if not self.patches.n:
            return
        lo, hi = self.patches.bounds()
        reach = max([float(np.max(np.abs([lo, hi])))] + [
            float(np.max(np.abs(self.camera[k]))) for k in ("eye", "target") if self.camera])
        why = precision_error(reach, float(np.linalg.norm(hi - lo)), tolerance)
        if why:
            raise SceneError(f"the scene cannot be shown to render.tolerance: {why}")

    def size(self):
        lo, hi = self.patches.bounds()
        return float(np.linalg.norm(hi - lo))


def load_scene(path):
    """Read and validate a scene file; errors name the file and the key."""
    name = os.path.basename(path)
    try:
        with open(path, "rb") as f:
            data = f.read(MAX_SCENE_BYTES + 1)  # /dev/zero has no end
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {path}") from None
    except OSError as e:
        raise SceneError(f"cannot read {path}: {e.strerror}") from None
    if len(data) > MAX_SCENE_BYTES:
        raise SceneError(f"{name}: larger than {MAX_SCENE_BYTES >> 20} MiB, not a scene (models "
                         "belong in the files its objects name)")
    try:
        d = json.loads(data)  # UTF-8, -16 or -32, told by the first bytes (RFC 8259)
    except json.JSONDecodeError as e:
        raise SceneError(f"{name}: not valid JSON at line {e.lineno} column {e.colno}: {e.msg}") \
            from None
    except UnicodeDecodeError:
        raise SceneError(f"{name}: not a JSON text (UTF-8, UTF-16 or UTF-32), a binary file?") \
            from None
    except RecursionError:
        raise SceneError(f"{name}: nested too deeply to be a scene") from None
    if not isinstance(d, dict):
        raise SceneError(f"{name}: the top level must be an object")
    try:
        scene = Scene.from_dict(d, os.path.dirname(os.path.abspath(path)), name)
    except SceneError as e:
        raise SceneError(f"{name}: {e}") from None
    scene.inputs.insert(0, path)
    return scene
