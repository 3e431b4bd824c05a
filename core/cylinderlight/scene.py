"""Scenes in the format ``cylinderlight-scene/1`` (docs/scene_format.md): load, validate, convert.

Every length is converted to metres at load time (lux needs metres); ``Scene.unit_m`` remembers the
file's unit so outputs in "the scene's units" (depth) can be converted back. Errors are
``SceneError`` with the path of the offending key, e.g. ``objects[2].transform.scale``.
"""
import copy
import json
import os
import warnings

import numpy as np

from . import loaders
from .bounds import MAX_COORD_M, precision_error
from .patchset import PatchSet
from .settings import (Camera, Grid, PointLight, RenderSettings, SceneError, finite_vector,
                       number, only, point)

FORMAT = "cylinderlight-scene/1"
UNITS = {"m": 1.0, "mm": 1e-3}
TOP_KEYS = {"format", "description", "units", "camera", "materials", "objects", "lamps",
            "point_lights", "grids", "render"}
MATERIAL_KEYS = {"diffuse", "specular", "exponent", "lobe"}
OBJECT_GEOMETRY = ("bpt", "cad", "quad", "box", "patches")
OBJECT_KEYS = set(OBJECT_GEOMETRY) | {"material", "transform", "faces", "name"}
MAX_SCENE_BYTES = 256 << 20  # a scene is settings and names; its models are other files


def _colour(value, key):
    """A reflectance per channel, in [0, 1]: a surface reflects at most the light it gets (and
    1e308 made the radiance inf)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value] * 3
    c = finite_vector(value, key)
    if np.any(c < 0) or np.any(c > 1):
        raise SceneError(f"{key} must be a reflectance in [0, 1] per channel, got {value!r}")
    return c


class Material:
    def __init__(self, name, d):
        key = f"materials.{name}"
        only(d, MATERIAL_KEYS, key)
        self.name = name
        self.diffuse = _colour(d.get("diffuse", 0.0), key + ".diffuse")
        self.specular = _colour(d.get("specular", 0.0), key + ".specular")
        self.exponent = number(d.get("exponent", 1.0), key + ".exponent", 0.0, 1e9)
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
        self.camera = None  # a settings.Camera
        self.materials = []
        self.patches = PatchSet.from_patches([])
        self.objects = []
        self.rigs = []
        self.tunnels = []  # lamp entries {"fit": "tunnel"}: rigs fitted to the view at render time
        self.point_lights = ()  # settings.PointLight
        self.grids = ()  # settings.Grid
        self.render = RenderSettings()
        self.warnings = []
        self.source = None  # the dict as given (for reports and export)
        self.inputs = []  # the files it was read from (its own, its models'): no output may be one

    @staticmethod
    def from_dict(d, base_dir=".", name="scene"):
        s = Scene()
        s.base_dir = base_dir
        s.source = d
        only(d, TOP_KEYS, name)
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
        s.check_precision(s.render.tolerance)
        return s

    # -- sections ---------------------------------------------------------------------------
    def _load_render(self, r):
        self.render = RenderSettings.from_dict(r)

    def _load_camera(self, c):
        self.camera = None if c is None else Camera.from_dict(c, self.unit_m)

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
            only(o, OBJECT_KEYS, key)
            kinds = [k for k in OBJECT_GEOMETRY if k in o]
            if len(kinds) != 1:
                raise SceneError(f"{key} needs exactly one of {', '.join(OBJECT_GEOMETRY[:4])}")
            kind = kinds[0]
            mat = o.get("material")
            if not isinstance(mat, str) or mat not in self._material_index:
                raise SceneError(f"{key}.material {mat!r} is not in materials")
            try:
                ps = self._object_patches(o, kind, key)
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

    def _object_patches(self, o, kind, key):
        load = loaders.object_loader(kind)
        if load is None:
            raise SceneError(f"{key}.{kind}: nothing installed here reads '{kind}' objects (CAD "
                             "files need the FreeCAD workbench installed beside the engine, as "
                             "make setup does)")
        return load(o, key, self)

    def input_path(self, rel, key):
        """The path of a file the scene's entry `key` names (relative: to the scene's folder),
        recorded among the scene's inputs; SceneError if it is no file."""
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
        self.point_lights = tuple(PointLight.from_dict(p, self.unit_m, f"point_lights[{i}]")
                                  for i, p in enumerate(lights))

    def _load_grids(self, grids):
        if not isinstance(grids, list):
            raise SceneError("grids must be a list")
        self.grids = tuple(Grid.from_dict(g, self.unit_m, f"grids[{i}]", i)
                           for i, g in enumerate(grids))

    def overridden(self, camera=None, width=None, height=None, labels=None, **render):
        """A shallow copy of the scene with another camera (a scene-format dict in the scene's
        units), image size or render settings (None: the scene's), each checked as the scene
        file's are (labels: {name: the option it came from}, for the messages). The scene itself
        is not changed."""
        out = copy.copy(self)
        if camera is not None:
            out.camera = Camera.from_dict(camera, self.unit_m)
        size = {k: v for k, v in (("width", width), ("height", height)) if v is not None}
        if size:
            if out.camera is None:
                raise SceneError("camera is missing: a width or height needs a camera")
            out.camera = out.camera.replace(labels, **size)
        render = {k: v for k, v in render.items() if v is not None}
        if render:
            out.render = self.render.replace(labels, **render)
        if camera is not None or render:
            out.check_precision(out.render.tolerance)
        return out

    # -- queries ------------------------------------------------------------------------------
    @property
    def needs_specular(self):
        """Whether any material reflects specularly (else no specular work is done at all)."""
        return self.render.specular and any(m.has_specular for m in self.materials)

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


def _bpt_patches(o, key, scene):
    from . import geometry

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", geometry.GeometryWarning)
        ps = geometry.read_bpt(scene.input_path(o["bpt"], key + ".bpt"))
    scene.warnings += [f"{key}.bpt: {w.message}" for w in caught]
    return ps


def _quad_patches(o, key, scene):
    from . import geometry

    pts = o["quad"]
    if not isinstance(pts, list) or len(pts) != 4:
        raise SceneError(f"{key}.quad must be a list of 4 points")
    return geometry.quad_patches([point(p, f"{key}.quad[{j}]", 1.0) for j, p in enumerate(pts)])


def _box_patches(o, key, scene):
    from . import geometry

    b = o["box"]
    only(b, {"min", "max"}, key + ".box")
    lo = point(b.get("min"), key + ".box.min", 1.0)
    hi = point(b.get("max"), key + ".box.max", 1.0)
    if not np.all(hi > lo):
        raise SceneError(f"{key}.box: max must exceed min on every axis")
    return geometry.box_patches(lo, hi)


def _given_patches(o, key, scene):
    """The Python API's in-memory objects (never in a scene file)."""
    if not isinstance(o["patches"], PatchSet):
        raise SceneError(f"{key}.patches must be a PatchSet (Python API only)")
    return o["patches"]


for _kind, _load in (("bpt", _bpt_patches), ("quad", _quad_patches), ("box", _box_patches),
                     ("patches", _given_patches)):
    loaders.register_object(_kind, _load)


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
