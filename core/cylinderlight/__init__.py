"""CylinderLight engine: exact shading of rational Bezier patches under rows of cylindrical lamps.

Nishita, Takita and Nakamae, "A Shading Model of Parallel Cylindrical Light Sources". This package is
numpy plus a plain C library; nothing here imports FreeCAD or names the workbench: CAD files and
the ``convert`` command come from a plugin that registers them (loaders.py).
"""
__version__ = "0.1.0"
