"""Seam measures (core/cylinderlight/seams.py): their round-off on G2 joins, and their time.

- Round-off: the largest break, kink and normal jump measured on the G2 panel made with FreeCAD's
  Part module (tests/_seam_panels.py) and on a Bezier patch cut in two by de Casteljau (a join
  inside one surface), with the weak G1 panel's kink beside them (what the thresholds must tell
  apart).
- Time: `cylinderlight seams --curves` on shell1 (the shared scene, 640 x 480, every seam between
  its faces) and on linkrods (scaled to a unit diagonal, iso view fitted at 640 x 480, a fitted
  light tunnel as in bench_tunnel.py), median of --runs, per step, with the curves' count and
  their largest axis distance (each point's mirror ray to its tube's axis, over the eye distance).
- The curves' accuracy against FreeCAD: on the weak G1 panel, every point's mirror ray computed
  from FreeCAD's own point and normal (Surface.parameter, value, normal) against the tube's axis.
Prints a table and writes build/bench/seams.json. Usage:
    .venv/bin/python bench/bench_seams.py [--runs 3]
"""
import argparse
import os
import statistics
import tempfile

import _bench  # first: puts this checkout's core/ and root on sys.path


import numpy as np  # noqa: E402

import _seam_panels as panels  # noqa: E402
import bench_tunnel  # noqa: E402
from _seam_panels import whole_patch, write_bpt  # noqa: E402
from cylinderlight import bezier, seams  # noqa: E402
from cylinderlight.scene import Scene, load_scene  # noqa: E402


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


def curves_by_freecad():
    """The largest axis distance (over the eye distance) of the weak G1 panel's curve points,
    with FreeCAD's point and normal at each, and the number of points."""
    import FreeCAD

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "weak_g1.brep")
        shape = panels.panel("weak_g1")
        shape.exportBrep(path)
        scene = Scene.from_dict(panels.scene_dict(path))
        curves = seams.measure_seams(scene, curves=True)["curves"]["curves"]
    rig, eye = scene.rigs[0], np.asarray(scene.camera["eye"], float)
    worst, n = 0.0, 0
    for c in curves:
        surface = shape.Faces[c["face"]].Surface
        q = rig.origin + rig.row_offsets[c["row"]] * rig.across
        for X in c["points"]:
            u, v = surface.parameter(FreeCAD.Vector(*X))
            P, N = np.array(surface.value(u, v)), np.array(surface.normal(u, v))
            V = (eye - P) / np.linalg.norm(eye - P)
            w = np.cross(2 * (N @ V) * N - V, rig.axis)
            worst = max(worst, abs((P - q) @ w) / np.linalg.norm(w) / np.linalg.norm(eye - P))
            n += 1
    return {"points": n, "curves": len(curves), "axis_distance_max": worst}


def timed_scenes():
    shell1 = load_scene(os.path.join(_bench.SCENES, "shell1_lamps.json"))
    link = bench_tunnel.unit_part(os.path.join(bench_tunnel.DATA, bench_tunnel.PARTS["linkrods"]))
    return {"shell1": shell1, "linkrods": bench_tunnel.scene_for(link, "iso", 640, 480)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--output", default=os.path.join(_bench.OUT_DIR, "seams.json"))
    args = ap.parse_args(argv)
    out = {"runs": args.runs, "round_off": round_off(), "time": {},
           "curves_by_freecad": curves_by_freecad()}
    print(f"{'join':<16} {'class':>5} {'g0_break':>10} {'kink deg':>10} {'normal deg':>10}")
    for k, e in out["round_off"].items():
        print(f"{k:<16} {e['class']:>5} {e['g0_break']:>10.2g} {e['g1_kink_deg']:>10.2g} "
              f"{e['normal_jump_deg']:>10.2g}")
    c = out["curves_by_freecad"]
    print(f"weak G1 panel's curves by FreeCAD's normals: {c['points']} points of {c['curves']} "
          f"curves, axis distance at most {c['axis_distance_max']:.2g} of the eye distance")
    print(f"\n{'scene':<9} {'patches':>7} {'seams':>5} {'seen':>5} {'G0/G1/G2':>9} "
          f"{'curves':>6} {'axis':>8} {'total s':>8}  steps (median s)")
    for name, scene in timed_scenes().items():
        reports = [seams.measure_seams(scene, curves=True) for _ in range(max(1, args.runs))]
        steps = {k: statistics.median(r["time_s"][k] for r in reports)
                 for k in reports[0]["time_s"]}
        edges = reports[-1]["edges"]
        classes = {c: sum(e["class"] == c for e in edges) for c in ("G0", "G1", "G2")}
        row = {"patches": int(scene.patches.n), "seams": len(edges),
               "seen": int(sum(e["class"] is not None for e in edges)), "classes": classes,
               "time_s": steps, "runs_total_s": [r["time_s"]["total"] for r in reports],
               "largest_normal_jump_deg": max((e["normal_jump_deg"] for e in edges
                                               if e["class"]), default=None),
               "curves": len(reports[-1]["curves"]["curves"]),
               "curve_axis_distance_max": reports[-1]["curves"]["axis_distance_max"]}
        out["time"][name] = row
        print(f"{name:<9} {row['patches']:>7} {row['seams']:>5} {row['seen']:>5} "
              f"{'/'.join(str(classes[c]) for c in ('G0', 'G1', 'G2')):>9} "
              f"{row['curves']:>6} {row['curve_axis_distance_max']:>8.1e} "
              f"{steps['total']:>8.2f}  " +
              ", ".join(f"{k} {v:.2f}" for k, v in steps.items() if k != "total"), flush=True)
    _bench.write_json(args.output, out)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
