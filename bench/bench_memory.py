"""Peak memory of a render per sample and of a grid per point: what render.check_memory's
estimates (BYTES_PER_SAMPLE + BYTES_PER_GROUP per group of rows; BYTES_PER_GRID_POINT) must cover.
Each run is a child process (peak resident size is a high-water mark). Renders run without shadows
(they allocate nothing per sample) so that they are quick, with the rows kept apart in 1, 4 and
the scene's own number of groups; grids are office's workplane at two sizes (its objects kept,
the JSON written) and placement teapot_rows' view at two sizes, per point (pixel) the difference
of the peaks over that of the points.

    .venv/bin/python bench/bench_memory.py [--width 1280 --height 960] [scene.json ...]

Prints the peak over the child's resident size before the work, per sample (per grid point),
beside the estimate, and writes build/bench/memory.json."""
import argparse
import json
import os
import subprocess
import sys

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import memory, placement, render as render_module

CHILD = """
import json, resource, sys
sys.path[:0] = {path!r}
from cylinderlight import render as R
from cylinderlight.scene import load_scene
scene = load_scene({scene!r})
own = R.row_groups
R.row_groups = lambda rigs, limit={groups}: own(rigs, min(limit, {groups}))
groups = R.row_groups(scene.rigs)[1]
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
R.render(scene, width={width}, height={height}, shadows=False)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"groups": groups, "antialias": scene.render["antialias"],
                  "before_kib": before, "peak_kib": peak}}))
"""


def measure(scene, width, height, groups):
    r = child_peak(CHILD, scene=scene, width=width, height=height, groups=groups)
    samples = width * height * r["antialias"] ** 2
    r["bytes_per_sample"] = round((r["peak_kib"] - r["before_kib"]) * 1024 / samples, 1)
    r["estimate_per_sample"] = (memory.BYTES_PER_SAMPLE +
                                memory.BYTES_PER_GROUP * r["groups"])
    return r


GRID_CHILD = """
import json, resource, sys
sys.path[:0] = {path!r}
from cylinderlight.studies import grid_illuminance
from cylinderlight.scene import Scene, load_scene
scene = load_scene({scene!r})  # its first grid at n x n points (a scene's entries are frozen)
grid = dict(scene.source["grids"][0], nu={n}, nv={n})
scene = Scene.from_dict(dict(scene.source, grids=[grid]), scene.base_dir)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
text = json.dumps(grid_illuminance(scene))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"before_kib": before, "peak_kib": peak, "json_bytes": len(text)}}))
"""


PLACE_CHILD = """
import json, resource, sys
sys.path[:0] = {path!r}
from cylinderlight.placement import place
from cylinderlight.scene import load_scene
scene = load_scene({scene!r})
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
place(scene, width={n}, height={n} * 3 // 4)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({{"before_kib": before, "peak_kib": peak}}))
"""


def child_peak(template, **fields):
    """What the child process `template` (formatted with fields and this checkout's path)
    prints last, as JSON: its peak resident size and what else it reports."""
    code = template.format(path=[_bench.CORE, _bench.ROOT], **fields)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def growth(template, scene, sizes, count):
    """Bytes per unit (count(n) of them at size n) from the peaks at two sizes."""
    small, large = (child_peak(template, scene=scene, n=n) for n in sizes)
    per = (large["peak_kib"] - small["peak_kib"]) * 1024 / (count(sizes[1]) - count(sizes[0]))
    return round(per, 1), [small, large]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=[os.path.join(_bench.SCENES, n) for n in (
        "teapot_rows.json", "office.json", "shell1_lamps.json")])
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=960)
    ap.add_argument("--out", default=os.path.join(_bench.OUT_DIR, "memory.json"))
    a = ap.parse_args()
    rows = []
    print(f"{'scene':22s} {'groups':>6s} {'B/sample':>9s} {'estimate':>9s}")
    for scene in a.scenes:
        for groups in (1, 4, render_module.ROW_GROUPS):
            r = measure(scene, a.width, a.height, groups)
            r.update(scene=os.path.basename(scene), width=a.width, height=a.height)
            rows.append(r)
            print(f"{r['scene']:22s} {r['groups']:6d} {r['bytes_per_sample']:9.1f} "
                  f"{r['estimate_per_sample']:9d}", flush=True)
    per_point, runs = growth(GRID_CHILD, os.path.join(_bench.SCENES, "office.json"), (300, 600),
                             lambda n: n * n)
    grids = {"scene": "office.json", "sizes": [300, 600], "runs": runs,
             "bytes_per_point": per_point, "estimate_per_point": memory.BYTES_PER_GRID_POINT}
    print(f"office grid 300^2 -> 600^2: {per_point:.1f} B per point, estimate "
          f"{memory.BYTES_PER_GRID_POINT}")
    per_pixel, runs = growth(PLACE_CHILD, os.path.join(_bench.SCENES, "teapot_rows.json"),
                             (640, 1280), lambda n: n * (n * 3 // 4))
    placing = {"scene": "teapot_rows.json", "widths": [640, 1280], "runs": runs,
               "bytes_per_pixel": per_pixel, "estimate_per_pixel": placement.BYTES_PER_SAMPLE}
    print(f"teapot_rows placement 640 -> 1280 wide: {per_pixel:.1f} B per pixel, estimate "
          f"{placement.BYTES_PER_SAMPLE}")
    _bench.write_json(a.out, {"renders": rows, "grids": grids, "placement": placing})
    print("wrote", a.out)


if __name__ == "__main__":
    main()
