"""CylinderLight for FreeCAD: everything that imports FreeCAD or Qt (the engine is ``cylinderlight``).

``convert`` turns Part faces into the engine's exact trimmed rational Bezier patches.

The workbench (see InitGui.py): ``rig`` and ``study`` (document objects), ``commands``,
``taskpanels``, ``viewer`` (the image view) and ``renderjob`` (renders in a worker thread). The
macro API, for the Python console, macros and freecadcmd (``api``, imported on first use)::

    import freecad_cylinderlight as cl
    result = cl.render(doc_or_shapes, rig=None, camera=None, settings=None)
    result.channels["illuminance.Y"], result.save("part.exr")
"""
import os as _os
import sys as _sys

# The engine package lives in core/ of this checkout (the FreeCAD Mod folder): make it importable
# when FreeCAD, a macro or freecadcmd imports the workbench without the test or CLI setup.
_CORE = _os.path.join(_os.path.dirname(_os.path.dirname(_os.path.abspath(__file__))), "core")
if _os.path.isdir(_os.path.join(_CORE, "cylinderlight")) and _CORE not in _sys.path:
    _sys.path.append(_CORE)
# The engine's PyPI dependencies (OpenEXR) live in the checkout's .venv (tools/setup.sh). FreeCAD's
# own Python does not see them; when it is the venv's Python version, append its site-packages
# (after FreeCAD's paths, so FreeCAD's modules win).
_SITE = _os.path.join(_os.path.dirname(_CORE), ".venv", "lib",
                      f"python{_sys.version_info[0]}.{_sys.version_info[1]}", "site-packages")
if _os.path.isdir(_SITE) and _SITE not in _sys.path:
    _sys.path.append(_SITE)

try:  # the engine reads the scene format's cad objects and gains `convert` (engine_plugin)
    from .engine_plugin import register as _register
    _register()
except ImportError:  # no engine importable here: nothing to register with
    pass

_LAZY = {"render": "api", "prepare": "api", "place_lamps": "api", "Result": "api",
         "batch": "api", "check_seams": "api", "reflection_lines_object": "api"}


def __getattr__(name):
    """Lazy re-exports: ``freecad_cylinderlight.render`` imports FreeCAD only when first used."""
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
