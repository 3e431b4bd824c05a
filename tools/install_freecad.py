#!/usr/bin/env python3
"""Link this checkout into FreeCAD's user Mod folder as CylinderLight, or remove the link.

    python tools/install_freecad.py install     # <UserAppData>/Mod/CylinderLight -> checkout
    python tools/install_freecad.py uninstall

The folder is FreeCAD.getUserAppDataDir() + "Mod" (it follows $HOME, as FreeCAD does), so FreeCAD
finds Init.py and InitGui.py at its next start. Only a link this script made is ever removed.
"""
import argparse
import os
import sys

FREECAD_LIB = "/usr/lib/freecad-python3/lib"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAME = "CylinderLight"


def mod_dir():
    try:
        import FreeCAD
    except ImportError:
        sys.path.append(FREECAD_LIB)
        import FreeCAD
    return os.path.join(FreeCAD.getUserAppDataDir(), "Mod")


def install(target):
    os.makedirs(os.path.dirname(target), exist_ok=True)
    if os.path.islink(target):
        if os.path.realpath(target) == os.path.realpath(ROOT):
            print(f"already installed: {target} -> {ROOT}")
            return 0
        os.remove(target)
    elif os.path.exists(target):
        print(f"install_freecad: error: {target} exists and is not a link; remove it first",
              file=sys.stderr)
        return 2
    os.symlink(ROOT, target)
    print(f"installed: {target} -> {ROOT} (restart FreeCAD, then choose the CylinderLight "
          "workbench)")
    return 0


def uninstall(target):
    if os.path.islink(target):
        os.remove(target)
        print(f"removed {target}")
        return 0
    if os.path.exists(target):
        print(f"install_freecad: error: {target} is not a link made by this script; left alone",
              file=sys.stderr)
        return 2
    print(f"not installed ({target} does not exist)")
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("action", choices=["install", "uninstall"])
    args = p.parse_args(argv)
    target = os.path.join(mod_dir(), NAME)
    return install(target) if args.action == "install" else uninstall(target)


if __name__ == "__main__":
    sys.exit(main())
