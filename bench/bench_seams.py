"""Seam measures (core/cylinderlight/seams.py): their round-off on G2 joins, and their time.

- Round-off: the largest break, kink and normal jump measured on the G2 panel made with FreeCAD's
  Part module (tests/_seam_panels.py) and on a Bezier patch cut in two by de Casteljau (a join
  inside one surface), with the weak G1 panel's kink beside them (what the thresholds must tell
  apart).
- Time: `cylinderlight seams` on shell1 (the shared scene, 640 x 480, every seam between its
  faces) and on linkrods (scaled to a unit diagonal, iso view fitted at 640 x 480, a fitted light
  tunnel as in bench_tunnel.py), median of --runs, per step.
Prints a table and writes build/bench/seams.json. Usage:
    .venv/bin/python bench/bench_seams.py [--runs 3]
"""
import argparse
import os
import statistics
import tempfile

import _bench  # first: puts this checkout's core/ and root on sys.path

_bench.on_sys_path(_bench.TESTS)

import numpy as np  # noqa: E402

import _seam_panels as panels  # noqa: E402
import bench_tunnel  # noqa: E402
from cylinderlight import bezier, seams  # noqa: E402
from cylinderlight.scene import Scene, load_scene  # noqa: E402
from test_seams import whole_patch, write_bpt  # noqa: E402


def round_off():
    rows = {}
    with tempfile.TemporaryDirectory() as d:
        for kind in ("g2", "weak_g1"):
            path = os.path.join(d, kind + ".brep")
            panels.panel(kind).exportBrep(path)
            rows["panel_" + kind] = seams.measure_seams(
                Scene.from_dict(panels.scene_dict(path)))["edges"][0]
        path = os.path.join(d, "halves.bpt")
        write_bpt(path, list(bezier.split_u(whole_patch(), 0.5)))
        sd = panels.scene_dict(path)
        sd["objects"] = [{"bpt": path, "material": "paint"}]
        rows["bezier_halves"] = seams.measure_seams(Scene.from_dict(sd))["edges"][0]
    return {k: {m: e[m] for m in seams.MEASURES + ("class", "samples")} for k, e in rows.items()}


def timed_scenes():
    shell1 = load_scene(os.path.join(_bench.SCENES, "shell1_lamps.json"))
    link = bench_tunnel.unit_part(os.path.join(bench_tunnel.DATA, bench_tunnel.PARTS["linkrods"]))
    return {"shell1": shell1, "linkrods": bench_tunnel.scene_for(link, "iso", 640, 480)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--output", default=os.path.join(_bench.OUT_DIR, "seams.json"))
    args = ap.parse_args(argv)
    out = {"runs": args.runs, "round_off": round_off(), "time": {}}
    print(f"{'join':<16} {'class':>5} {'g0_break':>10} {'kink deg':>10} {'normal deg':>10}")
    for k, e in out["round_off"].items():
        print(f"{k:<16} {e['class']:>5} {e['g0_break']:>10.2g} {e['g1_kink_deg']:>10.2g} "
              f"{e['normal_jump_deg']:>10.2g}")
    print(f"\n{'scene':<9} {'patches':>7} {'seams':>5} {'seen':>5} {'G0/G1/G2':>9} "
          f"{'total s':>8}  steps (median s)")
    for name, scene in timed_scenes().items():
        reports = [seams.measure_seams(scene) for _ in range(max(1, args.runs))]
        steps = {k: statistics.median(r["time_s"][k] for r in reports)
                 for k in reports[0]["time_s"]}
        edges = reports[-1]["edges"]
        classes = {c: sum(e["class"] == c for e in edges) for c in ("G0", "G1", "G2")}
        row = {"patches": int(scene.patches.n), "seams": len(edges),
               "seen": int(sum(e["class"] is not None for e in edges)), "classes": classes,
               "time_s": steps, "runs_total_s": [r["time_s"]["total"] for r in reports],
               "largest_normal_jump_deg": max((e["normal_jump_deg"] for e in edges
                                               if e["class"]), default=None)}
        out["time"][name] = row
        print(f"{name:<9} {row['patches']:>7} {row['seams']:>5} {row['seen']:>5} "
              f"{'/'.join(str(classes[c]) for c in ('G0', 'G1', 'G2')):>9} "
              f"{steps['total']:>8.2f}  " +
              ", ".join(f"{k} {v:.2f}" for k, v in steps.items() if k != "total"), flush=True)
    _bench.write_json(args.output, out)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
