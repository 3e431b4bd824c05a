"""The registry of what reads a scene's objects and of the command line's extra commands.

The engine registers the object kinds it reads itself (``bpt`` files, ``quad``, ``box``, and the
Python API's ``patches``: scene.py). Plugins register more, such as the FreeCAD workbench's ``cad``
objects and ``convert`` command, from a function named in the entry-point group
``cylinderlight.plugins`` of an installed package (pyproject.toml), called once, the first time a
kind or the command line's commands are looked up; a package imported directly (the workbench in
FreeCAD) may call ``register_object`` and ``register_command`` itself.
"""
import sys

ENTRY_POINTS = "cylinderlight.plugins"

_OBJECTS = {}   # kind -> load(entry, key, scene) -> PatchSet
_COMMANDS = {}  # name -> (help, add_arguments(parser), run(args))
_FOUND = []     # the plugins' entry points, once they have been called


def register_object(kind, load):
    """`load(entry, key, scene)` reads a scene's object entries holding `kind` (one of
    scene.OBJECT_GEOMETRY): the PatchSet in the file's units, before the object's transform;
    errors as SceneError (or geometry.GeometryError) naming `key`; files through
    ``scene.input_path`` (no output may overwrite them), warnings into ``scene.warnings``."""
    _OBJECTS[kind] = load


def register_command(name, help, add_arguments, run):
    """A subcommand of ``cylinderlight``: add_arguments(parser) declares its arguments,
    run(args) does it (SceneError for bad input, as the other commands)."""
    _COMMANDS[name] = (help, add_arguments, run)


def discover():
    """Call every installed plugin's registration function once. A plugin that fails to load is
    reported on stderr and left out: the engine's own kinds and commands still work."""
    if _FOUND:
        return
    _FOUND.append(True)
    import importlib.metadata  # here: FreeCAD imports the workbench, and so this, at its start
    for ep in importlib.metadata.entry_points(group=ENTRY_POINTS):
        try:
            ep.load()()
        except Exception as e:  # a broken plugin must not take the engine down with it
            print(f"cylinderlight: warning: plugin {ep.name} ({ep.value}) not loaded: "
                  f"{type(e).__name__}: {e}", file=sys.stderr)


def object_loader(kind):
    """The load function of an object kind, or None when nothing installed reads it."""
    if kind not in _OBJECTS:
        discover()
    return _OBJECTS.get(kind)


def commands():
    """{name: (help, add_arguments, run)} of the plugins' commands."""
    discover()
    return dict(_COMMANDS)
