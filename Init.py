# CylinderLight: FreeCAD start-up (no GUI imports here; InitGui.py adds the workbench).
# Importing the package puts the engine (core/cylinderlight) on sys.path; the package itself is
# lazy, so this costs FreeCAD's start next to nothing.
import freecad_cylinderlight  # noqa: F401
