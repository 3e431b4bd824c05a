"""Where a run may write: the rules every output path of every subcommand passes before any work.

A run must not destroy what it reads (``render scene.json -o scene.json`` replaced the scene with
an EXR), nor replace what is not a file (as root, ``-o /dev/null`` turned the device node into a
regular file), nor write nothing and succeed (``-o ''``). Names that come from a scene and go into
a file name (a grid's) are made safe first (``../../../escaped`` wrote outside the folder).
"""
import os
import re
import stat


class OutputPathError(ValueError):
    """An output path that the run must not write; the message names the option."""


NOT_FILES = ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a pipe"),
             (stat.S_ISSOCK, "a socket"))


def _identity(path, option):
    """(dev, inode) of an existing path (hard links and symlinks to one file are one), else its
    resolved name; refuses what is there but is not a regular file."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        _check_folder(path, option)
        return os.path.realpath(path)
    except OSError as e:  # a symlink loop, a component that is not a folder, no permission
        raise OutputPathError(f"{option} {path}: {e.strerror}") from None
    for test, kind in NOT_FILES:
        if test(st.st_mode):
            raise OutputPathError(f"{option} {path} is {kind}, not a regular file: give a file "
                                  "name")
    return (st.st_dev, st.st_ino)


def _check_folder(path, option):
    """The nearest existing folder above a new file must be a folder (the writer makes the
    missing ones)."""
    folder = os.path.dirname(os.path.abspath(path))
    while not os.path.lexists(folder):
        folder = os.path.dirname(folder)
    if not os.path.isdir(folder):
        raise OutputPathError(f"{option} {path}: {folder} is not a folder")


def check_outputs(outputs, inputs=()):
    """Refuse, before any work, an output that is empty, not a regular file (a directory, a
    device such as /dev/null or /dev/full, a pipe), unreachable (a symlink loop), given twice, or
    one of the run's `inputs` (the scene, its model files, the model converted).

    outputs: (option, path) pairs, path None for an output not asked for."""
    read = {}
    for path in inputs:
        try:
            st = os.stat(path)
            read[(st.st_dev, st.st_ino)] = path
        except OSError:
            pass  # not there: the reader names it
    written = {}
    for option, path in outputs:
        if path is None:
            continue
        if not path:
            raise OutputPathError(f"{option}: the output path is empty")
        ident = _identity(path, option)
        if ident in read:
            raise OutputPathError(f"{option} {path} is an input of this run ({read[ident]}): "
                                  "writing it would destroy it")
        if ident in written:
            raise OutputPathError(f"{option} {path} is also the output of {written[ident]}")
        written[ident] = option


def check_image_names(exr, png=(None, None)):
    """Refuse an image output named for the other kind of image (the case of its extension
    aside): `render -o out.png` wrote an OpenEXR file that picture viewers reject. exr and png:
    (option, path) of the OpenEXR image and of the PNG picture, path None when not asked for
    (option None: the caller writes no PNG of its own choosing); any other name (no extension,
    .tmp) is the caller's choice."""
    (exr_option, exr_path), (png_option, png_path) = exr, png
    if exr_path and os.path.splitext(exr_path)[1].lower() == ".png":
        raise OutputPathError(f"{exr_option} {exr_path}: {exr_option} writes the OpenEXR image; "
                              "name it .exr" + (f", and give {png_option} {exr_path} for the PNG"
                                                if png_option else ""))
    if png_path and os.path.splitext(png_path)[1].lower() == ".exr":
        raise OutputPathError(f"{png_option} {png_path}: {png_option} writes the PNG picture; "
                              f"the OpenEXR image is {exr_option}'s")


def safe_name(name):
    """`name` (from a scene) as a part of a file name: letters, digits, '-', '_' and inner dots
    kept, anything else (a path separator, '..') replaced by '_'."""
    s = re.sub(r"[^A-Za-z0-9._-]", "_", str(name)).strip(".")
    return re.sub(r"\.\.+", "_", s) or "_"
