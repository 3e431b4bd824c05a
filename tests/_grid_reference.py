"""Comparing `grid_illuminance` with the independent reference lux of ../shared/reference
(adaptive cubature over each tube, visibility by ray casting a fine tessellation: no shared code)."""
import json
import os

import numpy as np

from _paths import SHARED


def reference(name):
    with open(os.path.join(SHARED, "reference", name)) as f:
        return json.load(f)


def relative_errors(scene_file, ref_file, model):
    """Per grid: the error at every point in units of its bound (the test passes below 1)."""
    from cylinderlight.studies import grid_illuminance
    from cylinderlight.scene import load_scene

    scene = load_scene(os.path.join(SHARED, "scenes", scene_file))
    ref = reference(ref_file)
    scene = scene.overridden(diffuse_model=model, tolerance=1e-4)
    scene._load_grids([g["grid"] for g in ref["grids"]])
    out = grid_illuminance(scene)["grids"]
    key = "E_cylinder_lux" if model == "cylinder" else "E_strip_lux"
    result = []
    for mine, g in zip(out, ref["grids"]):
        want = np.asarray(g[key])
        got = np.asarray(mine["lux"])
        assert got.shape == want.shape
        # the error in units of the bound: 0.5 % of the reference value (the criterion,
        # or twice the reference's own cubature estimate where larger) plus 1e-4 of the grid's
        # largest value, the reference's stated accuracy near penumbrae (its ray-cast
        # tessellation leaks light into nearly full shadows; ../shared/reference/README.md)
        rel = max(5e-3, 2 * g["max_rel_error_estimate"])
        bound = rel * want + 1e-4 * want.max()
        result.append(np.abs(got - want) / bound)
    return result
