"""Time of lamp placement (paper sec. 6.1) at 640 x 480: the visibility pass (the C library's
scanline Bezier clipping, one sample per pixel) and the counting (mirror rays, hit map, components,
fitted rigs, predictions). Target: under 0.5 s in total on this machine.

Prints the figures and writes build/bench/placement.json. Usage:
    .venv/bin/python bench/bench_placement.py [--repeat 3] [--scene PATH] [--width 640 --height 480]
"""
import argparse
import os
import time

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import placement
from cylinderlight.scene import load_scene

TARGET_S = 0.5


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=os.path.join(_bench.SCENES, "teapot_rows.json"))
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--output", default=os.path.join(_bench.OUT_DIR, "placement.json"))
    args = ap.parse_args(argv)
    scene = load_scene(args.scene)
    runs = []
    for _ in range(max(1, args.repeat)):
        t = time.perf_counter()
        prop = placement.place(scene, width=args.width, height=args.height)
        wall = time.perf_counter() - t
        runs.append(dict(prop.figures["time_s"], wall=round(wall, 6)))
    # the median run (the machine has 2 cores and is noisy)
    best = sorted(runs, key=lambda r: r["wall"])[len(runs) // 2]
    # the counting alone on the same visibility pass (what placement adds to a render's pass)
    t = time.perf_counter()
    placement.place(scene, hits=prop.hits)
    reuse = time.perf_counter() - t
    # the same view counted from every other pixel in each direction (a quarter of the rays):
    # how well its rigs catch the full view's rays
    t = time.perf_counter()
    coarse = placement.place(scene, width=args.width // 2, height=args.height // 2)
    coarse_s = time.perf_counter() - t
    P = prop.hits["position"][prop.mask]
    R = placement.mirror_rays(prop.hits["normal"][prop.mask],
                              placement.view_directions(prop.camera, P))
    on, foot = placement.predict(coarse.rigs, P, R)
    f = prop.figures
    out = {"scene": os.path.basename(args.scene), "width": args.width, "height": args.height,
           "aa": 1, "repeat": len(runs), "median_s": best, "runs_s": runs,
           "counting_on_existing_visibility_s": round(reuse, 6), "target_s": TARGET_S,
           "meets_target": best["wall"] < TARGET_S, "threads": scene.render["threads"],
           "cpus": os.cpu_count(),
           "proposal": {k: f[k] for k in ("samples", "region_samples", "rays_on_plane",
                                          "rays_in_grid", "threshold", "cells_fitted", "grid",
                                          "cell_m", "rigs", "fraction_in_footprint",
                                          "predicted_lit_fraction")},
           "half_resolution": {"width": args.width // 2, "height": args.height // 2,
                               "time_s": round(coarse_s, 6), "rigs": len(coarse.rigs),
                               "full_rays_in_its_footprint": float(foot.mean()),
                               "full_rays_on_its_tubes": float(on.mean())}}
    _bench.write_json(args.output, out)
    print(f"placement {args.width}x{args.height} ({out['scene']}, {f['region_samples']} of "
          f"{f['samples']} samples counted): {best['wall']:.3f} s median of {len(runs)} "
          f"(visibility {best['visibility']:.3f} s, counting {best['counting']:.3f} s); "
          f"counting alone on an existing pass {reuse:.3f} s; target {TARGET_S} s: "
          f"{'met' if out['meets_target'] else 'NOT met'}")
    h = out["half_resolution"]
    print(f"from a quarter of the rays ({h['width']}x{h['height']}): {h['time_s']:.3f} s; its rigs "
          f"catch {100 * h['full_rays_in_its_footprint']:.1f}% of the full view's region rays in "
          f"their footprint (full: {100 * f['fraction_in_footprint']:.1f}%), "
          f"{100 * h['full_rays_on_its_tubes']:.1f}% on a tube "
          f"(full: {100 * f['predicted_lit_fraction']:.1f}%)")
    print(f"wrote {os.path.abspath(args.output)}")


if __name__ == "__main__":
    main()
