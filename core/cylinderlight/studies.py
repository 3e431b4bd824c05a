"""Illuminance studies: the sample points of a scene's grids, their lux (shadowed by every object)
and statistics, and their false-colour pictures (pictures.grid_picture).
"""
import numpy as np

from . import imageio, pictures, tunnel
from .settings import Grid


def grid_points(grid):
    """Sample points (nv * nu, 3) of a grid (a settings.Grid, or a scene-format grid dict in
    metres): ``origin + (i + 0.5)/nu*u + (j + 0.5)/nv*v`` at index j * nu + i (row j of the grid
    after the other), so ``E.reshape(nv, nu)[j, i]``."""
    g = grid if isinstance(grid, Grid) else Grid.from_dict(grid, key="grid")
    si = (np.arange(g.nu) + 0.5) / g.nu
    sj = (np.arange(g.nv) + 0.5) / g.nv
    pts = g.origin + sj[:, None, None] * g.v + si[None, :, None] * g.u
    return pts.reshape(-1, 3)


def lux_stats(lux):
    """Average, minimum, maximum and uniformity (min / average, as in EN 12464) of a grid."""
    a = np.asarray(lux, dtype=np.float64)
    avg = float(a.mean())
    return {"average": avg, "min": float(a.min()), "max": float(a.max()),
            "uniformity": float(a.min() / avg) if avg > 0 else 0.0}


def grid_illuminance(scene, on_progress=None, cancel_event=None):
    """Illuminance (lux) at every point of every grid of the scene, shadowed by every object."""
    from .clscene import CScene
    from .render import BYTES_PER_GRID_POINT, check_memory, check_work, shade_points

    scene, _ = tunnel.resolve(scene)  # a tunnel fitted to the scene's camera
    sizes = [g.nu * g.nv for g in scene.grids]
    if sizes:
        i = int(np.argmax(sizes))
        check_memory(sum(sizes) * BYTES_PER_GRID_POINT,
                      f"the grids' {sum(sizes)} points (the largest grids[{i}], "
                      f"{scene.grids[i].nu} x {scene.grids[i].nv}: grids[{i}].nu, .nv)")
        check_work(sum(sizes), scene.rigs, f"the grids' {sum(sizes)} points")
    cscene = CScene(scene.patches) if scene.patches.n else None
    out = []
    for g in scene.grids:
        pts = grid_points(g)
        N = np.tile(g.normal, (len(pts), 1))
        E, _, _, _ = shade_points(cscene, scene, pts, N, want_radiance=False,
                                  on_progress=on_progress, cancel_event=cancel_event)
        lux = E.reshape(g.nv, g.nu)
        entry = {"name": g.name, "nu": g.nu, "nv": g.nv,
                 "lux": [[float(x) for x in row] for row in lux]}
        entry.update(lux_stats(lux))
        out.append(entry)
    return {"grids": out}


def false_colour_png(lux2d, path, title=None, vmin=None, vmax=None, cell=None, levels=8,
                     stats=True):
    """Write the false-colour picture of a grid (pictures.grid_picture) with, when `stats`, its
    lux_stats line. Returns (vmin, vmax)."""
    a = np.asarray(lux2d, dtype=np.float64)
    img, vmin, vmax = pictures.grid_picture(a, title, vmin, vmax, cell, levels,
                                            lux_stats(a) if stats and a.size else None)
    imageio.write_png(path, img)
    return vmin, vmax
