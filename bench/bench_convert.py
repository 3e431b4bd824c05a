"""Conversion time of every model in ../shared/data to trimmed rational Bezier patches.

CAD files go through freecad_cylinderlight.convert.convert_file (Part.read included), the .bpt
files through cylinderlight.geometry.read_bpt. Median of 3 runs per model; printed and written to
build/bench/convert.json. Target (issue 3): hammer.iges under 2 s.

Run: .venv/bin/python bench/bench_convert.py
"""
import glob
import os
import statistics
import sys
import time

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import geometry
from freecad_cylinderlight import convert

DATA = os.path.join(_bench.SHARED, "data")
CAD = (".brep", ".step", ".stp", ".iges", ".igs", ".fcstd")
TARGETS = {"hammer.iges": 2.0}


def main(runs=3):
    results = {}
    paths = sorted(p for p in glob.glob(os.path.join(DATA, "*", "*"))
                   if p.lower().endswith(CAD + (".bpt",)))
    print("%-22s %7s %8s %8s %9s %9s" % ("model", "faces", "patches", "trimmed", "median s",
                                         "target s"))
    for path in paths:
        name = os.path.basename(path)
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            if name.endswith(".bpt"):
                ps, warnings = geometry.read_bpt(path), []
            else:
                ps, warnings = convert.convert_file(path)
            times.append(time.perf_counter() - t0)
        faces = len(set(ps.source_face)) if (ps.source_face >= 0).any() else 0
        med = statistics.median(times)
        target = TARGETS.get(name)
        results[name] = {"seconds_median": med, "seconds_runs": times, "faces": faces,
                         "patches": int(ps.n), "trimmed_faces": int(ps.nfaces),
                         "warnings": len(warnings), "target_seconds": target,
                         "meets_target": None if target is None else med < target}
        print("%-22s %7d %8d %8d %9.3f %9s%s" % (name, faces, ps.n, ps.nfaces, med,
                                                "-" if target is None else "%.1f" % target,
                                                "" if target is None or med < target
                                                else "  MISSED"))
    out = {"load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count(), "runs": runs,
           "models": results}
    dest = os.path.join(_bench.OUT_DIR, "convert.json")
    _bench.write_json(dest, out)
    print("load average %.1f on %d cpus; wrote %s" % (out["load_average_1min"], out["cpus"], dest))
    return all(r["meets_target"] is not False for r in results.values())


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
