"""What the workbench adds to the engine's command line and scenes (cylinderlight.loaders): the
scene format's ``cad`` objects and the ``convert`` command, both read with FreeCAD (``convert``).

``register`` is the entry point pyproject.toml names in the group ``cylinderlight.plugins``; the
package calls it too when FreeCAD imports it. FreeCAD itself is imported only when a CAD file is
read, so that a missing FreeCAD is one clear error naming the object or the command; numpy and
the rest of the engine only when a command or a scene needs them (FreeCAD imports this package at
its start).
"""
import os
import sys

from cylinderlight import loaders


def _converter(what):
    """(ConvertError, convert_file, patchset_to_json), or SceneError saying `what` needs FreeCAD."""
    from cylinderlight.settings import SceneError

    try:
        from .convert import ConvertError, convert_file, patchset_to_json
    except ImportError as e:
        raise SceneError(f"{what} needs FreeCAD ({e})") from None
    return ConvertError, convert_file, patchset_to_json


def load_cad(o, key, scene):
    """A scene's ``cad`` object: the exact patches of the faces of a STEP, IGES, BREP or FCStd
    file (``faces``: their 0-based indices, default every face)."""
    from cylinderlight.settings import SceneError

    path = scene.input_path(o["cad"], key + ".cad")
    faces = o.get("faces")
    if faces is not None and (not isinstance(faces, list) or not all(
            isinstance(f, int) and not isinstance(f, bool) and f >= 0 for f in faces)):
        raise SceneError(f"{key}.faces must be a list of face indices >= 0")
    ConvertError, convert_file, _ = _converter(f"{key}.cad: reading {os.path.basename(path)}")
    try:
        ps, warnings = convert_file(path, faces=faces)
    except ConvertError as e:
        raise SceneError(f"{key}: {e}") from None
    scene.warnings += [f"{key}: {w}" for w in warnings]
    return ps


def _convert_arguments(parser):
    parser.add_argument("model")
    parser.add_argument("-o", "--output", required=True)
    parser.add_argument("--faces", type=int, nargs="*", help="0-based face indices")


def convert_command(args):
    """``cylinderlight convert MODEL -o PATCHES.json [--faces ...]``."""
    from cylinderlight import imageio
    from cylinderlight.outputs import check_outputs
    from cylinderlight.settings import SceneError

    _, convert_file, patchset_to_json = _converter("convert")
    if not os.path.isfile(args.model):
        raise SceneError(f"model file not found: {args.model}")
    check_outputs([("-o", args.output)], [args.model])
    ps, warnings = convert_file(args.model, faces=args.faces)
    for w in warnings:
        print(f"cylinderlight: warning: {w}", file=sys.stderr)
    imageio.write_json(args.output, patchset_to_json(ps))
    print(f"wrote {ps.n} patches to {os.path.abspath(args.output)}")


def register():
    loaders.register_object("cad", load_cad)
    loaders.register_command("convert", "the exact rational Bezier patches of a CAD model",
                             _convert_arguments, convert_command)
