"""Shared test setup: the engine package (core/) and FreeCAD's modules importable, paths to data."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED = os.path.join(os.path.dirname(ROOT), "shared")
for p in (os.path.join(ROOT, "core"), ROOT, os.path.join(ROOT, "tests"),
          "/usr/lib/freecad-python3/lib"):
    if p not in sys.path:
        sys.path.append(p)
