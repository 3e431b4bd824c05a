"""Where ../shared/reference's grids are the limit: at each scene's worst grid points (the engine
at a tight tolerance against the shared E_cylinder_lux / E_strip_lux), tests/reference's own
quadrature on ever finer tessellations (chord error rel_tol times each object's size), so that a
reader can tell the engine's error from the reference's.

The shared grids are ray cast against a fixed tessellation; error_vs_time.py's `grid` column
flattens where that tessellation's error is larger than the engine's at every tolerance. If the
mesh reference moves towards the engine as the mesh is refined, and ends closer to it than the
shared value is, the floor is the reference's.

    .venv/bin/python bench/reference_convergence.py [--points 2] [--rel-tols 1e-4 2e-5 5e-6]

Writes build/bench/reference_convergence.json.
"""
import argparse
import os

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from error_vs_time import grid_references, grid_scale
from reference import cylinder as refcyl
from reference import scene as refscene
from cylinderlight.clscene import CScene
from cylinderlight.render import shade_points
from cylinderlight.scene import load_scene

SCENES = ("teapot_rows", "shell1_lamps", "office")


def worst_points(scene, cs, grids, tol, count):
    """The `count` grid points where the engine at tol is furthest from the shared reference
    (relative to the value, or to 1 % of the grid's largest where darker, as error_vs_time's
    grid column): [(P, N, E_shared, E_engine, error)]."""
    out = []
    for pts, N, Eref, _ in grids:
        E, _, _, _ = shade_points(cs, scene, pts, np.tile(N, (len(pts), 1)),
                                  settings={"tolerance": tol}, want_radiance=False)
        den = grid_scale(Eref)
        err = np.abs(E - Eref) / den
        out += [(pts[i], N, float(Eref[i]), float(E[i]), float(den[i]), float(err[i]))
                for i in np.argsort(-err)[:count]]
    out.sort(key=lambda p: -p[-1])
    return out[:count]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=2, help="worst grid points per scene")
    ap.add_argument("--rel-tols", type=float, nargs="+", default=[1e-4, 2e-5, 5e-6],
                    help="tests/reference tessellations, coarse to fine")
    ap.add_argument("--tolerance", type=float, default=1e-6, help="the engine's tolerance")
    ap.add_argument("--output", default=os.path.join(_bench.OUT_DIR, "reference_convergence.json"))
    ap.add_argument("scenes", nargs="*", default=SCENES)
    args = ap.parse_args()
    rows = []
    for name in args.scenes:
        path = os.path.join(_bench.SCENES, name + ".json")
        scene = load_scene(path)
        grids = grid_references(path, scene, None, args.rel_tols[0])
        if not grids or not grids[0][3].startswith("shared"):
            print(f"# {name}: no shared reference grid")
            continue
        pts = worst_points(scene, CScene(scene.patches), grids, args.tolerance, args.points)
        refs = [refcyl.PointReference(refscene.load(path, rel_tol=t)) for t in args.rel_tols]
        for P, N, shared, engine, den, err in pts:
            mesh = [float(r.illuminance(P, N)[0]) for r in refs]
            row = {"scene": name, "P": [float(x) for x in P], "engine_lux": engine,
                   "shared_lux": shared, "shared_error": err,
                   "mesh_lux": dict(zip(map(str, args.rel_tols), mesh)),
                   "mesh_error": {str(t): abs(engine - m) / den
                                  for t, m in zip(args.rel_tols, mesh)}}
            rows.append(row)
            steps = "  ".join(f"{t:g}: {abs(engine - m) / den:.2e}"
                              for t, m in zip(args.rel_tols, mesh))
            print(f"{name:14s} P {np.round(P, 4)}  engine {engine:.5g} lx  shared "
                  f"{shared:.5g} lx ({err:.2e})  mesh by chord: {steps}", flush=True)
    _bench.write_json(args.output, {"tolerance": args.tolerance, "rel_tols": args.rel_tols,
                                    "points": rows})
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
