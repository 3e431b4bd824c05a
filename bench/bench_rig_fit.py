"""Add lamp rig's fit on CAD models: the time of the bounding box the rig is fitted to
(scenebuild.tight_bound_box), on a shape copied without its triangulation (as before issue 21)
and with it (scenebuild.global_shape now: the 3D view has meshed a shown object already, so the
box reuses that mesh). The 3D view's mesh is made as FreeCAD's view provider makes it (linear
deflection (dx + dy + dz) / 300 * Deviation, Deviation 0.5) and timed too: the user has paid for
it when the part appeared. Median of `--runs` interleaved runs; printed and written to
build/bench/rig_fit.json.

Run: .venv/bin/python bench/bench_rig_fit.py [--runs 3]
"""
import argparse
import os
import statistics
import time

import _bench  # first: puts this checkout's core/ and root on sys.path

from freecad_cylinderlight import convert  # noqa: F401  (imports FreeCAD)
from freecad_cylinderlight.scenebuild import tight_bound_box

MODELS = ["occt/linkrods.step", "occt/hammer.iges", "occt/shell1.brep", "pygeo/pygeo_c172.step"]
DEVIATION = 0.5  # FreeCAD's default ViewProvider Deviation (percent)


def main(runs=3):
    import Part
    rows = {}
    print("%-22s %6s %10s %12s %12s %8s" % ("model", "faces", "view mesh", "box before s",
                                            "box now s", "ratio"))
    for rel in MODELS:
        path = os.path.join(_bench.SHARED, "data", rel)
        if not os.path.exists(path):
            continue
        shape = Part.read(path)
        bb = shape.BoundBox
        deflection = (bb.XLength + bb.YLength + bb.ZLength) / 300.0 * DEVIATION
        meshed = shape.copy()
        t = time.perf_counter()
        meshed.tessellate(deflection)
        view_s = time.perf_counter() - t
        before, now = [], []
        for _ in range(runs):  # interleaved, so both see the same machine load
            for copy, out in ((lambda: shape.copy(), before),
                              (lambda: meshed.copy(True, True), now)):
                s = copy()
                t = time.perf_counter()
                box = tight_bound_box([s])
                out.append(time.perf_counter() - t)
        b, n = statistics.median(before), statistics.median(now)
        name = os.path.basename(rel)
        rows[name] = {"faces": len(shape.Faces), "view_mesh_s": view_s, "box_before_s": b,
                      "box_now_s": n, "ratio": b / n,
                      "box": [box.XMin, box.YMin, box.ZMin, box.XMax, box.YMax, box.ZMax]}
        print("%-22s %6d %10.3f %12.3f %12.3f %8.1f" % (name, len(shape.Faces), view_s, b, n,
                                                         b / n))
    _bench.write_json(os.path.join(_bench.OUT_DIR, "rig_fit.json"), {"runs": runs, "models": rows})


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    main(ap.parse_args().runs)
