"""Material presets and the per-object material specification of a Study.

A material is the scene format's dictionary ``{"diffuse": [r, g, b], "specular": k0, "exponent":
n}`` (SCENE_FORMAT.md, materials). A Study stores, per object name, either a preset name or such a
dictionary as JSON (FreeCAD's App::PropertyMap holds strings only).
"""
import json

from cylinderlight.materials import DEFAULT_PRESET, PRESETS  # noqa: F401 (the workbench's)


def normalised(material):
    """The material as a scene-format dictionary with diffuse as an RGB list; raises ValueError on
    anything that is not a valid material."""
    if not isinstance(material, dict):
        raise ValueError(f"a material must be a dictionary, not {type(material).__name__}")
    unknown = set(material) - {"diffuse", "specular", "exponent", "lobe"}
    if unknown:
        raise ValueError(f"unknown material key(s): {', '.join(sorted(unknown))}")
    out = {}
    diffuse = material.get("diffuse", 0.0)
    rgb = [float(diffuse)] * 3 if isinstance(diffuse, (int, float)) else [float(c) for c in diffuse]
    if len(rgb) != 3 or any(not 0.0 <= c <= 1.0 for c in rgb):
        raise ValueError(f"diffuse must be a number or an RGB triple in [0, 1], got {diffuse!r}")
    out["diffuse"] = rgb
    if "specular" in material and material["specular"]:
        k0 = float(material["specular"]) if isinstance(material["specular"], (int, float)) else \
            [float(c) for c in material["specular"]]
        n = float(material.get("exponent", 0.0))
        if n <= 0.0:
            raise ValueError("a specular material needs an exponent > 0")
        out["specular"] = k0
        out["exponent"] = n
    if "lobe" in material:
        out["lobe"] = material["lobe"]
    return out


def parse_spec(spec):
    """A Study's material string (a preset name or a JSON dictionary) -> (label, material dict)."""
    spec = (spec or "").strip()
    if spec in PRESETS:
        return spec, normalised(PRESETS[spec])
    try:
        material = json.loads(spec)
    except ValueError:
        raise ValueError(f"material {spec!r} is neither a preset ({', '.join(PRESETS)}) nor JSON")
    return "Custom", normalised(material)


def format_spec(material):
    """The string a Study stores for a material: the preset name when it equals a preset."""
    mat = normalised(material)
    for name, preset in PRESETS.items():
        if normalised(preset) == mat:
            return name
    return json.dumps(mat)
