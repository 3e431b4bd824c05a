"""Live mode's pacing on CAD models: the renders without shadows (antialias 1) an orbit asks
for, each sized from the last one's time by freecad_cylinderlight.pacing.next_width (as the GUI's
live mode does), starting at 160 pixels wide on a 640 x 480 study. The camera turns 8 degrees
about the model per update. Prints each update's size and time, and the median time of the
updates after the first five (the size has settled by then); written to build/bench/live.json.
Target (issue 21): each update within about 0.3 s (LiveMode.TARGET_S = 0.25 s for the engine).

Run: .venv/bin/python bench/bench_live.py [--updates 20]
"""
import argparse
import math
import os
import statistics
import time

import _bench  # first: puts this checkout's core/ and root on sys.path

from freecad_cylinderlight import api
from freecad_cylinderlight.pacing import next_width

MODELS = ["occt/shell1.brep", "occt/hammer.iges", "occt/linkrods.step"]
TARGET_S, START, SIZE = 0.25, 160, (640, 480)  # as freecad_cylinderlight.live.LiveMode


def orbit(cam, degrees):
    """The camera turned about the vertical through its target."""
    a = math.radians(degrees)
    ex, ey, ez = (cam["eye"][k] - cam["target"][k] for k in range(3))
    eye = [cam["target"][0] + ex * math.cos(a) - ey * math.sin(a),
           cam["target"][1] + ex * math.sin(a) + ey * math.cos(a), cam["target"][2] + ez]
    return dict(cam, eye=eye)


def main(updates):
    import Part
    out = {}
    for rel in MODELS:
        path = os.path.join(_bench.SHARED, "data", rel)
        job = api.prepare([Part.read(path)], settings={"width": SIZE[0], "height": SIZE[1],
                                                       "material": "Black car paint"})
        width, rows = START, []
        for k in range(updates):
            h = max(8, round(width * SIZE[1] / SIZE[0]))
            cam = dict(orbit(job.scene["camera"], 8 * k), width=width, height=h)
            scene = dict(job.scene, camera=cam,
                         render=dict(job.scene["render"], shadows=False, antialias=1))
            t = time.perf_counter()
            api.Job(scene, [], job.objects).run()
            dt = time.perf_counter() - t
            rows.append({"width": width, "height": h, "seconds": dt})
            width = next_width(width, dt, TARGET_S, 32, SIZE[0])
        settled = [r["seconds"] for r in rows[5:]]
        name = os.path.basename(rel)
        out[name] = {"updates": rows, "median_settled_s": statistics.median(settled),
                     "max_settled_s": max(settled),
                     "median_settled_width": statistics.median(r["width"] for r in rows[5:])}
        print(f"{name}: " + ", ".join(f"{r['width']}x{r['height']} {r['seconds']:.2f}s"
                                      for r in rows))
        print(f"  after 5 updates: median {out[name]['median_settled_s']:.3f} s, max "
              f"{out[name]['max_settled_s']:.3f} s, median width "
              f"{out[name]['median_settled_width']:.0f} (target {TARGET_S} s)")
    _bench.write_json(os.path.join(_bench.OUT_DIR, "live.json"),
                      {"target_s": TARGET_S, "study_size": SIZE, "models": out})


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--updates", type=int, default=20)
    main(ap.parse_args().updates)
