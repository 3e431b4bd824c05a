"""Coverage and time of the light tunnel fitted to the view (core/cylinderlight/tunnel.py).

For each part (scaled to a unit diagonal, black car paint, no floor) and each view (iso, front,
top, a 32-degree camera fitted to the part), the default tunnel {"fit": "tunnel"} is fitted:
- from a visibility pass of its own at a longer side of 200 pixels (what `place --fit tunnel`,
  the workbench's Freeze lights and a lux grid do): the share of the target samples covered and
  the time of that pass and of the fit;
- inside a render without shadows at 640 x 480, antialias 2 (the fit reuses the render's own
  visibility pass): the coverage there, the fit's time and its share of the render's time
  (target: at most 10 %). Renders run for the views in --render-views (default iso: the CAD
  parts' visibility is slow, issue 27).
Prints a table and writes build/bench/tunnel.json. Usage:
    .venv/bin/python bench/bench_tunnel.py [--runs 3] [--parts teapot shell1 ...]
        [--views iso front top] [--render-views iso] [--width 640 --height 480]
"""
import argparse
import os
import statistics
import time

import _bench  # first: puts this checkout's core/ and root on sys.path

import numpy as np

from cylinderlight import tunnel
from cylinderlight.camera import fit_camera, view_direction
from cylinderlight.render import render
from cylinderlight.scene import Scene

DATA = os.path.join(_bench.SHARED, "data")
PARTS = {"teapot": "teaset/teapot_freeglut.bpt", "shell1": "occt/shell1.brep",
         "pygeo_wing": "pygeo/pygeo_wing.step", "pygeo_c172": "pygeo/pygeo_c172.step",
         "hammer": "occt/hammer.iges", "linkrods": "occt/linkrods.step"}
PAINT = {"diffuse": 0.02, "specular": 0.05, "exponent": 20000}
TARGET_SHARE = 0.10


def unit_part(path):
    """The part's patches scaled to a unit diagonal about the origin (a PatchSet)."""
    key = "bpt" if path.endswith(".bpt") else "cad"
    raw = Scene.from_dict({"format": "cylinderlight-scene/1", "materials": {"paint": PAINT},
                           "objects": [{key: path, "material": "paint"}]})
    lo, hi = raw.patches.bounds()
    k = 1.0 / float(np.linalg.norm(hi - lo))
    m = np.diag([k, k, k, 1.0])
    m[:3, 3] = -k * 0.5 * (lo + hi)
    return raw.patches.transformed(m)


def scene_for(patches, view, width, height):
    direction, up = view_direction(view)
    lo, hi = patches.bounds()
    cam = fit_camera(lo, hi, width, height, direction, 32.0, up)
    return Scene.from_dict({"format": "cylinderlight-scene/1", "camera": cam,
                            "materials": {"paint": PAINT},
                            "objects": [{"patches": patches, "material": "paint"}],
                            "lamps": [{"fit": "tunnel"}],
                            "render": {"antialias": 2, "shadows": False}})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", nargs="*", default=list(PARTS))
    ap.add_argument("--views", nargs="*", default=["iso", "front", "top"])
    ap.add_argument("--render-views", nargs="*", default=["iso"])
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--output", default=os.path.join(_bench.OUT_DIR, "tunnel.json"))
    args = ap.parse_args(argv)
    rows = []
    print(f"{'part':<11} {'view':<6} {'cover':>6} {'fit s':>7} {'pass s':>7} {'dir deg':>8}  "
          f"{'render':>7} {'fit in render':>13} {'share':>6} {'cover@render':>12}  uncovered")
    for name in args.parts:
        patches = unit_part(os.path.join(DATA, PARTS[name]))
        for view in args.views:
            scene = scene_for(patches, view, args.width, args.height)
            spec = scene.tunnels[0]
            passes, fits = [], []
            for _ in range(max(1, args.runs)):
                t = time.perf_counter()
                hits, cam = tunnel.fit_hits(scene, scene.camera)
                passes.append(time.perf_counter() - t)
                t = time.perf_counter()
                f = tunnel.fit(scene, spec, cam, hits)
                fits.append(time.perf_counter() - t)
            row = {"part": name, "view": view, "patches": int(patches.n),
                   "coverage": f.coverage, "fit_s": statistics.median(fits),
                   "visibility_pass_s": statistics.median(passes), "details": f.details}
            if view in args.render_views:
                totals, fit_in = [], []
                for _ in range(max(1, args.runs)):
                    rr = render(scene)
                    totals.append(rr.report["time_s"]["total"])
                    fit_in.append(rr.report["time_s"]["fit"])
                row["render_s"] = statistics.median(totals)
                row["fit_in_render_s"] = statistics.median(fit_in)
                row["fit_share_of_render"] = row["fit_in_render_s"] / row["render_s"]
                row["coverage_at_render"] = rr.report["coverage"]
                row["render_samples"] = rr.report["counts"]["samples"]
            rows.append(row)
            unc = ", ".join(f"{k} {v['samples']}" for k, v in f.details["uncovered"].items())
            rend = (f"{row['render_s']:>7.2f} {row['fit_in_render_s']:>13.3f} "
                    f"{100 * row['fit_share_of_render']:>5.1f}% "
                    f"{100 * row['coverage_at_render']:>11.1f}%") if "render_s" in row else \
                f"{'':>7} {'':>13} {'':>6} {'':>12}"
            print(f"{name:<11} {view:<6} {100 * f.coverage:>5.1f}% {row['fit_s']:>7.3f} "
                  f"{row['visibility_pass_s']:>7.3f} {f.details['direction_deg']:>8.1f}  {rend}  "
                  f"{unc or '-'}", flush=True)
    covered = [r["coverage"] >= 0.95 for r in rows]
    shares = [r["fit_share_of_render"] for r in rows if "fit_share_of_render" in r]
    out = {"width": args.width, "height": args.height, "runs": args.runs,
           "coverage_target": 0.95, "fit_share_target": TARGET_SHARE,
           "cases": len(rows), "cases_covered": int(sum(covered)),
           "worst_fit_share": max(shares) if shares else None, "rows": rows}
    print(f"{sum(covered)} of {len(rows)} cases at or above 95 % coverage; the fit's largest "
          f"share of a render: {100 * max(shares):.1f} %" if shares else "")
    _bench.write_json(args.output, out)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
