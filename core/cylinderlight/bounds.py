"""The largest values a scene may hold, and the precision its coordinates leave the scanline.

Beyond these a render does not fail, it goes silently wrong: a luminance of 1e308 cd/m^2 made inf
radiance in the EXR, and a scene placed far from the origin loses its shape to the rounding of
its coordinates. So the loader refuses them, naming the key and the reason.
"""
import numpy as np

# Coordinates (metres): 1e15 m is 7000 times the Earth's orbit; squares and products of lengths
# (the C library's dot products, r^2 in eq. (1)) stay far inside a double's range.
MAX_COORD_M = 1e15
# Lamp luminance (cd/m^2): the sun's disc is 1.6e9; radiance = k0 * L stays finite in float32.
MAX_LUMINANCE = 1e12
# Point-light intensity (cd): E = I cos / d^2 stays finite in float32 down to d = 1e-9 m.
MAX_INTENSITY = 1e20
# The spacing of doubles relative to their magnitude.
ULP = float(np.finfo(np.float64).eps)


def precision_error(reach, size, tolerance):
    """Why coordinates reaching `reach` (m, the largest distance from the origin of a patch,
    the eye or the target) cannot show a scene of `size` (m, the patches' bounding-box
    diagonal) within `tolerance`, or None when they can.

    Doubles at distance `reach` are reach * 2^-52 apart: every control point, and every point
    the scanline finds on the patches (Bezier clipping, paper sec. 1), is rounded by that much.
    Relative to the scene's size this must stay below the tolerance the visible parts are found
    to (the render's tolerance), or surfaces move, fold or vanish by more than it."""
    quantum = reach * ULP
    if size > 0 and quantum <= tolerance * size:
        return None
    ratio = reach / size if size > 0 else np.inf
    return (f"its coordinates reach {reach:.3g} m from the origin, where doubles are "
            f"{quantum:.3g} m apart: {quantum / size if size > 0 else np.inf:.2g} of the scene's "
            f"size {size:.3g} m (a ratio of sizes of {ratio:.3g}), more than the tolerance "
            f"{tolerance:g}: move the scene nearer the origin (at most "
            f"{tolerance / ULP:.3g} times its size away)")
