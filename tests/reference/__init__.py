"""Independent references for the CylinderLight renderer (bench and tests only).

Nothing here imports ``cylinderlight``: the scene file is read again (``scene``), the geometry is
tessellated finely (``tessellate``: Bernstein evaluation in numpy, or FreeCAD's
``shape.tessellate``),
visibility is decided against those triangles (``occlusion``), and the light is integrated by brute
force over each tube's true cylinder surface (``cylinder``). ``closed_forms`` holds the formulas a
test can check the quadrature (and the renderer) against. Slow, converged, with its own error
estimate; meant for a few hundred points, not for images.
"""
from .closed_forms import lambert_polygon_illuminance, long_tube_illuminance
from .cylinder import PointReference, illuminance, radiance, specular
from .occlusion import Occluders
from .scene import RefScene, Tube, load

__all__ = ["RefScene", "Tube", "load", "Occluders", "PointReference", "illuminance", "specular",
           "radiance", "lambert_polygon_illuminance", "long_tube_illuminance"]
