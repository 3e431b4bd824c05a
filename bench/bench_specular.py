"""Specular stage (paper sec. 6, eq. (7)-(10)): error against run time for tolerances 1e-1 .. 1e-5,
and the time with and without the cone of eq. (10), on teapot_rows and shell1_lamps (n = 20000).

The configurations are the shiny samples of each scene's own render (its camera, 640 x 480,
antialias 2: the library's visibility pass gives position and normal, the camera the view, hence
the mirror direction R). Timing runs in C (the library's probe cl_probe_specular_stage, looping
over points and rows the way cl_shade does: the cone test of eq. (10), then cl_row_specular;
unshadowed), in thread CPU time, one thread; the stage of a full render is every shiny sample's
time shared by 2 cores.
Also timed: without the cone (every row and tube integrated), and with cl_specular_row_range
(eq. (10)'s box across the rows, once per point) before the per-row test, which is what cl_shade
does. Stage times are the median of --runs runs; per call: the cone tests alone (the same loop
without cl_row_specular) per (point, row) pair, and the rest per row integrated.
The error of each point's specular sum over all rows is measured against tests/_specular_util.py
(an independent area quadrature) on a subset of the points, half of them lit.

Prints a table and writes build/bench/specular.json and build/bench/specular.png. Usage:
    .venv/bin/python bench/bench_specular.py [--points 20000] [--ref-points 40] [--seed 1]
        [--runs 3] [--stage-only]
--stage-only: only the stage of the full render (both loops, per-call figures), shell1_lamps and
teapot_rows, no sweep, no reference, no plot (writes build/bench/specular_stage.json).
"""
import argparse
import os
import time

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import _clib, specular

import _specular_util as ref_util  # noqa: E402

TOLS = [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5]
TARGET_RENDER_S = 3.0
AA = 2

# --- configurations ------------------------------------------------------------------------------
def render_samples(name, aa):
    """The shiny samples of the scene's own render (its camera, 640 x 480, antialias aa): position,
    normal (toward the eye) and mirror direction, from the library's visibility pass."""
    from cylinderlight import camera as cammod, visibility
    from cylinderlight.clscene import CScene
    from cylinderlight.scene import load_scene

    scene = load_scene(os.path.join(_bench.SCENES, name + ".json"))
    hits = visibility.trace(CScene(scene.patches), cammod.camera_from_scene(scene.camera), aa=aa)
    hit = hits["patch"] >= 0
    mat = scene.patches.material[hits["patch"][hit]]
    shiny_mats = [i for i, m in enumerate(scene.materials) if m.has_specular]
    shiny = np.isin(mat, shiny_mats)
    P = np.ascontiguousarray(hits["position"][hit][shiny])
    N = np.ascontiguousarray(hits["normal"][hit][shiny])
    V = np.asarray(scene.camera["eye"], float)[None, :] - P
    V /= np.linalg.norm(V, axis=1)[:, None]
    R = np.ascontiguousarray(2 * np.einsum("ij,ij->i", N, V)[:, None] * N - V)
    n = max(scene.materials[i].exponent for i in shiny_mats)
    return scene.rigs[0], P, N, R, n, int(hit.size)


def reference_rows(rig):
    rows = []
    for off in rig.row_offsets:
        B = rig.origin + off * rig.across
        rows.append(ref_util.Row(B.tolist(), rig.axis.tolist(), rig.across.tolist(),
                                 ref_util.TUBE, rig.radius, rig.luminance,
                                 list(zip(rig.tube_x0.tolist(), rig.tube_x1.tolist()))))
    return rows


# --- the measurements ----------------------------------------------------------------------------
def run(rig, P, N, R, n, tol, flags=specular.SPEC_ALL, row_test="row"):
    """One pass of the stage (cl_probe_specular_stage); flags=-1: the cone tests alone."""
    st = specular.SpecularStats()
    sec, out, visited = _clib.specular_stage(rig.struct, P, N, R, n, tol, flags,
                                             row_test_mode(row_test), st)
    return sec, out, st.as_dict(), visited


def row_test_mode(name):
    return {"none": 0, "row": 1, "range": 2}[name]


def measure_stage(rig, P, N, R, n, runs, tol=1e-3):
    """The specular stage of the full render (every shiny sample, all rows, tol 1e-3), median CPU
    seconds of `runs` passes, for the per-row cone loop and cl_shade's (rows' range first), and
    the per-call figures."""
    out = {}
    for mode in ("row", "range"):
        full = [run(rig, P, N, R, n, tol, row_test=mode) for _ in range(runs)]
        cone = [run(rig, P, N, R, n, tol, flags=-1, row_test=mode)[0] for _ in range(runs)]
        sec, sec_cone = float(np.median([f[0] for f in full])), float(np.median(cone))
        st, visited = full[0][2], full[0][3]
        out[mode] = {
            "cpu_s": sec, "cpu_s_runs": [f[0] for f in full], "two_cores_s": sec / 2,
            "cone_tests_cpu_s": sec_cone,
            "ns_per_point_row_cone_test": 1e9 * sec_cone / (len(P) * rig.nrows),
            "us_per_row_integrated": 1e6 * (sec - sec_cone) / max(visited, 1),
            "us_per_polygon": 1e6 * (sec - sec_cone) / max(st["polygons"], 1),
            "rows_integrated": visited, "polygons": st["polygons"],
            "methods": {k: st[k] for k in ("by_arvo", "by_asymptotic", "by_contour")},
            "contour_evals": st["evals"]}
    return out


def print_stage(name, stage):
    for mode, label in (("row", "per-row cone test"), ("range", "rows' range first (cl_shade)")):
        s = stage[mode]
        m = s["methods"]
        print(f"{name} stage, {label}: {s['cpu_s']:.3f} CPU s (median of "
              f"{len(s['cpu_s_runs'])}), {s['two_cores_s']:.3f} s on 2 cores; cone tests "
              f"{s['cone_tests_cpu_s']:.3f} s ({s['ns_per_point_row_cone_test']:.0f} ns per "
              f"point and row); {s['us_per_row_integrated']:.2f} us per row integrated "
              f"({s['rows_integrated']} rows, {s['polygons']} polygons: "
              f"{m['by_arvo']}/{m['by_asymptotic']}/{m['by_contour']} arvo/asym/contour, "
              f"{s['contour_evals']} contour evaluations)")


def measure_scene(name, npoints, nref, rng, aa, runs):
    rig, P_all, N_all, R_all, n, nsamples = render_samples(name, aa)
    sub = rng.choice(len(P_all), min(npoints, len(P_all)), replace=False)
    P, N, R = (np.ascontiguousarray(a[sub]) for a in (P_all, N_all, R_all))
    # reference on a subset: half where the tight result is bright, half at random
    _, tight, _, _ = run(rig, P, N, R, n, 1e-9)
    bright = np.flatnonzero(tight > 1e-3 * rig.luminance)
    pick = np.concatenate([rng.choice(bright, min(nref // 2, len(bright)), replace=False),
                           rng.choice(len(P), nref - min(nref // 2, len(bright)), replace=False)])
    rows = reference_rows(rig)
    t = time.perf_counter()
    refs = np.array([sum(ref_util.reference(row, P[k].tolist(), N[k].tolist(), R[k].tolist(), n)
                         for row in rows) for k in pick])
    ref_time = time.perf_counter() - t
    result = {"samples": nsamples, "shiny_samples": len(P_all), "points": len(P), "exponent": n,
              "rows": rig.nrows, "tubes_per_row": rig.ntubes, "luminance": rig.luminance,
              "reference_points": len(pick),
              "reference_time_s": round(ref_time, 2), "tolerances": []}
    for tol in TOLS:
        sec, out, st, visited = run(rig, P, N, R, n, tol)
        err = np.abs(out[pick] - refs)
        ratio = err / (tol * refs + tol * tol * rig.luminance)
        lit = refs > 1e-3 * rig.luminance
        result["tolerances"].append({
            "tol": tol, "seconds": sec, "us_per_point": 1e6 * sec / len(P),
            "rows_visited_per_point": visited / len(P),
            "max_rel_error_lit": float(np.max(err[lit] / refs[lit])) if lit.any() else None,
            "median_rel_error_lit": float(np.median(err[lit] / refs[lit])) if lit.any() else None,
            "max_abs_error_over_L": float(np.max(err) / rig.luminance),
            "max_error_over_budget": float(np.max(ratio)),
            "methods": {k: st[k] for k in ("by_arvo", "by_asymptotic", "by_contour")},
            "tubes_skipped": st["tubes_skipped"], "contour_evals": st["evals"]})
    tol = 1e-3
    stage = measure_stage(rig, P_all, N_all, R_all, n, runs, tol)
    sec_cone, sec_range = stage["row"]["cpu_s"], stage["range"]["cpu_s"]
    vis_cone = stage["row"]["rows_integrated"]
    _, out_range, _, _ = run(rig, P_all, N_all, R_all, n, tol, row_test="range")
    _, out_row, _, _ = run(rig, P_all, N_all, R_all, n, tol)
    sec_all, _, _, vis_all = run(rig, P, N, R, n, tol,
                                 specular.SPEC_ALL | specular.SPEC_NO_CONE, row_test="none")
    per_point = sec_cone / len(P_all)
    result["cone_at_tol_1e-3"] = {
        "us_per_point_with": 1e6 * per_point, "us_per_point_without": 1e6 * sec_all / len(P),
        "us_per_point_with_row_range": 1e6 * sec_range / len(P_all),
        "row_range_changes_results": bool(np.any(out_range != out_row)),
        "speedup": sec_all / len(P) / per_point,
        "rows_visited_per_point_with": vis_cone / len(P_all),
        "rows_visited_per_point_without": vis_all / len(P)}
    # every shiny sample of the render, all rows, shared by 2 cores
    result["render_stage_cpu_s"] = sec_cone
    result["render_stage_2_cores_s"] = sec_cone / 2
    result["render_stage_2_cores_with_row_range_s"] = sec_range / 2
    result["stage"] = stage
    return result


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for name, res in results.items():
        rows = res["tolerances"]
        tol = [r["tol"] for r in rows]
        ax1.loglog(tol, [max(r["max_rel_error_lit"], 1e-17) for r in rows], "-o", ms=4,
                   label=f"{name}: max relative error (lit points)")
        ax1.loglog(tol, [max(r["max_abs_error_over_L"], 1e-17) for r in rows], ":s", ms=3,
                   color=ax1.lines[-1].get_color(), label=f"{name}: max error / L (all points)")
        ax2.loglog(tol, [r["us_per_point"] for r in rows], "-o", ms=4, label=f"{name}: with cone")
        c = res["cone_at_tol_1e-3"]
        col = ax2.lines[-1].get_color()
        ax2.loglog([1e-3], [c["us_per_point_without"]], "x", ms=9, color=col,
                   label=f"{name}: without cone (tol 1e-3)")
        ax2.loglog([1e-3], [c["us_per_point_with_row_range"]], "^", ms=7, color=col,
                   label=f"{name}: rows' range first (tol 1e-3)")
    tols = [r["tol"] for r in next(iter(results.values()))["tolerances"]]
    ax1.loglog(tols, tols, "k--", lw=1, label="tolerance")
    ax1.loglog(tols, [t * t for t in tols], "k:", lw=1, label="tolerance^2 (absolute floor)")
    ax1.set_xlabel("tolerance")
    ax1.set_ylabel("error of the point's specular sum (all rows)")
    ax2.set_xlabel("tolerance")
    ax2.set_ylabel("time per point, all 12 rows (us, 1 thread, CPU)")
    n = next(iter(results.values()))["exponent"]
    ax1.set_title(f"error vs an independent area quadrature, n = {n:g}")
    ax2.set_title("run time of the specular stage")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--ref-points", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--runs", type=int, default=3, help="runs per stage time (median)")
    ap.add_argument("--stage-only", action="store_true",
                    help="only the stage of the full render: no sweep, reference or plot")
    ap.add_argument("--outdir", default=_bench.OUT_DIR)
    args = ap.parse_args(argv)
    os.makedirs(args.outdir, exist_ok=True)
    if args.stage_only:
        stages = {}
        for name in ("teapot_rows", "shell1_lamps"):
            rig, P, N, R, n, _ = render_samples(name, AA)
            stages[name] = measure_stage(rig, P, N, R, n, args.runs)
            print_stage(name, stages[name])
        path = os.path.join(args.outdir, "specular_stage.json")
        _bench.write_json(path, {"scenes": stages, "library": _clib.version()})
        print(f"wrote {path}")
        return
    rng = np.random.default_rng(args.seed)
    results = {}
    for name in ("teapot_rows", "shell1_lamps"):
        res = results[name] = measure_scene(name, args.points, args.ref_points, rng, AA,
                                            args.runs)
        print(f"\n{name}: {res['shiny_samples']} shiny of {res['samples']} samples (640x480, aa "
              f"{AA}); sweep on {res['points']} of them x {res['rows']} rows, n = "
              f"{res['exponent']:g}; reference on {res['reference_points']} points "
              f"({res['reference_time_s']} s)")
        print(f"{'tol':>8} {'us/point':>9} {'rows/pt':>8} {'max rel err':>12} {'median':>10} "
              f"{'max err/L':>10} {'err/budget':>10}  methods (arvo/asym/contour)")
        for r in res["tolerances"]:
            m = r["methods"]
            print(f"{r['tol']:8.0e} {r['us_per_point']:9.3f} {r['rows_visited_per_point']:8.3f} "
                  f"{r['max_rel_error_lit']:12.2e} {r['median_rel_error_lit']:10.2e} "
                  f"{r['max_abs_error_over_L']:10.2e} {r['max_error_over_budget']:10.3f}  "
                  f"{m['by_arvo']}/{m['by_asymptotic']}/{m['by_contour']}")
        c = res["cone_at_tol_1e-3"]
        print(f"cone of eq. (10) at tol 1e-3: {c['us_per_point_with']:.3f} us/point with the "
              f"per-row test, {c['us_per_point_with_row_range']:.3f} with the rows' range first "
              f"(same results: {not c['row_range_changes_results']}), "
              f"{c['us_per_point_without']:.3f} without (x{c['speedup']:.1f}; rows visited per "
              f"point {c['rows_visited_per_point_with']:.3f} vs "
              f"{c['rows_visited_per_point_without']:.0f})")
        print(f"specular stage of the full render at tol 1e-3: {res['render_stage_cpu_s']:.3f} CPU "
              f"s, {res['render_stage_2_cores_s']:.3f} s on 2 cores "
              f"({res['render_stage_2_cores_with_row_range_s']:.3f} s with the rows' range); "
              f"target for the whole render: {TARGET_RENDER_S} s")
        print_stage(name, res["stage"])
    out = {"target_render_s": TARGET_RENDER_S, "scenes": results,
           "library": _clib.version()}
    _bench.write_json(os.path.join(args.outdir, "specular.json"), out)
    plot(results, os.path.join(args.outdir, "specular.png"))
    print(f"\nwrote {os.path.join(args.outdir, 'specular.json')} and specular.png")


if __name__ == "__main__":
    main()
