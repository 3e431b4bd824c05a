"""Full renders of the shared scenes and the example at their own settings (640x480, antialias 2,
tolerance 1e-3 unless given): time per stage, median of --runs runs, and the work counts, among
them how many samples image-space coherence shaded and how many it interpolated, and the share of
(sample, row group) pairs it shaded exactly (coherence refines each group of lamp rows on its own).

    .venv/bin/python bench/bench_render.py [--runs 3] [--width W --height H] [--tolerance T]
        [--coherence-cell C] [--compare-exact] [--by-object] [--no-shadows] [--compare LIB]
        [--methods] [scene.json ...]

--compare-exact also renders once with every sample shaded (coherence cell 1) and prints the
relative error of the interpolating render against it at lit pixels (illuminance and radiance:
maximum, 99th percentile, RMSE): what coherence costs in accuracy; written to
build/bench/render_exact.json, with or without --no-shadows (the timings of render.json and
render_no_shadows.json stay those of renders alone).

--by-object also renders once with the exact shading of each scene object timed apart (every
call of the shading stage split by the object its samples see): where the time goes, per object,
as exactly shaded (sample, row group) pairs and wall seconds.

--no-shadows renders without the shadow stage (render.shadows off): what the rest of the renderer
(visibility, unshadowed light and specular, coherence, the combine) costs, the interactive preview;
each scene at its own size and, unless --width/--height are given, at half its width and height
too (the preview's two targets); written to build/bench/render_no_shadows.json.

--compare LIB renders each scene with this checkout's build and with LIB (another build of the C
library, e.g. the one before a change, or another checkout's directory: its Python and its build,
for a change on both sides of the boundary) in turn, each render in a process of its own, --runs
times interleaved: the median times of both (wall, and the render process's CPU, less disturbed
by other work on a shared machine), their ratios, and the work counts of both (shadow lines, rows
refined); written to build/bench/render_compare.json, or with --no-shadows (at the preview's two
sizes, as above) to build/bench/render_compare_no_shadows.json (the JSON says which: "shadows").

--methods renders each scene with each shadow method (render.shadow_method: "pencil", the
default, and "clip", the reference), interleaved run by run in this process: the median wall and
process CPU time of each, their ratio, the shadow lines, and the largest difference of the
illuminance (relative, at lit pixels) between the two images; with no scenes given, the shared
three and bench/scenes/linkrods_rows.json (a CAD part at 400 x 300, antialias 1); written to
build/bench/render_methods.json.


Prints a table (wall seconds per stage, and the render's CPU seconds, all threads: less disturbed
by other work on a shared machine) and writes build/bench/render.json. Targets (issues 4, 6, 7):
teapot_rows and shell1_lamps under 3 s on the 2 cores here; without shadows (issue 26, the
interactive preview) at or under 1 s at 640 x 480 and 0.3 s at 320 x 240."""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import render as render_module
from cylinderlight.render import render
from cylinderlight.scene import load_scene

DEFAULT = [os.path.join(_bench.SCENES, n)
           for n in ("teapot_rows.json", "office.json", "shell1_lamps.json")]
STAGES = ("prepare", "visibility", "shading", "combine", "total")


def error_vs_exact(res, exact):
    """Relative error at lit pixels (above 1e-3 of the brightest) of res against exact."""
    out = {}
    for name, f in (("illuminance", lambda r: r.channels["illuminance.Y"]),
                    ("radiance", lambda r: r.radiance().sum(axis=-1))):
        a, b = f(res).astype(float), f(exact).astype(float)
        lit = np.isfinite(b) & (b > 1e-3 * np.nanmax(b))
        rel = np.abs(a - b)[lit] / b[lit]
        out[name] = {"max": float(rel.max()), "p99": float(np.percentile(rel, 99)),
                     "rmse": float(np.sqrt(np.mean(rel ** 2)))}
    return out


def by_object(scene, **kw):
    """One render whose shading is done twice: once by the C library's coherence with the exact
    shading in Python (coherence.refine, the same quadtree and error test as cl_shade_image's),
    each call split by the object each sample sees (the samples' own patch), for the figures; then
    as usual, for the image. Per object name: exactly shaded (sample, row group) pairs, the wall
    seconds their shading took, the rows found shadowed among them and the lines across the
    tubes' width clipped for them (shading_stats.shadow_lines)."""
    from cylinderlight import coherence

    real = render_module.shade_samples
    obj = np.asarray(scene.patches.object_index)
    out = {}

    def split(cscene, sc, hits, ccam, settings, *a, **k):
        patch, material = hits["patch"], sc.patches.material
        group, ngroups = render_module.row_groups(sc.rigs,
                                                  render_module.image_group_limit(settings))

        def shade(iy, ix, mask, report, known):
            P, N, p = hits["position"][iy, ix], hits["normal"][iy, ix], patch[iy, ix]
            if ccam.ortho:
                V = np.tile(-np.array(ccam.forward[:]), (len(P), 1))
            else:
                V = np.array(ccam.eye[:])[None, :] - P
                V /= np.linalg.norm(V, axis=1, keepdims=True)
            gE, gS = np.zeros((len(P), ngroups)), np.zeros((len(P), ngroups))
            # the light of the groups not shaded, as cl_shade_image's (an interpolated value
            # below none taken as none)
            other_E = np.where(mask, 0.0, np.maximum(known[..., 0], 0.0)).sum(axis=1)
            which = obj[p]
            for o in np.unique(which):
                s = which == o
                t = time.perf_counter()
                gE[s], gS[s], st = render_module.shade_row_groups(
                    cscene, sc, P[s], N[s], V[s], material[p[s]], p[s], settings, group,
                    ngroups, mask[s], other_E=other_E[s])
                rec = out.setdefault(scene.objects[o]["name"], {
                    "pairs_shaded": 0, "shading_s": 0.0, "rows_shadowed": 0, "shadow_lines": 0})
                rec["shading_s"] += time.perf_counter() - t
                rec["pairs_shaded"] += int(mask[s].sum())
                rec["rows_shadowed"] += st["rows_shadowed"]
                rec["shadow_lines"] += st["shadow_lines"]
            return np.stack([gE, gS], axis=2)

        # the error test's quantities, as cl_shade_image's: illuminance and the radiance (R+G+B)
        # per material, the last row for samples without one
        rho, ks = render_module._material_table(sc)
        at = material[np.maximum(patch, 0)]
        index = np.where((patch >= 0) & (at >= 0), at, len(rho) - 1)
        mats = np.stack([np.stack([np.ones(len(rho)), np.zeros(len(rho))], axis=1),
                         np.stack([rho.sum(axis=1) / np.pi, ks.sum(axis=1)], axis=1)], axis=1)
        coherence.refine(render_module.surface_image(sc.patches, patch), shade, ngroups, 2,
                         settings["tolerance"], settings["coherence_cell"], (index, mats),
                         threads=settings["threads"], with_known=True)
        return real(cscene, sc, hits, ccam, settings, *a, **k)

    render_module.shade_samples = split
    try:
        render(scene, **kw)
    finally:
        render_module.shade_samples = real
    return out


def compare_builds(args):
    """--compare: each scene rendered by this build and by args.compare in turn, one process per
    render (a build is loaded once per process), the two interleaved run by run."""
    this = os.path.join(_bench.ROOT, "core", "cylinderlight", "lib", "libcylinderlight.so")
    opts = [f"--{k.replace('_', '-')}={v}" for k, v in
            (("tolerance", args.tolerance), ("coherence_cell", args.coherence_cell))
            if v is not None]
    if args.no_shadows:
        opts.append("--no-shadows")
    rows = []
    print(f"{'scene':<18} {'build':<6} {'total s':>8} {'shading s':>10} {'CPU s':>8} "
          f"{'lines':>10} {'refined':>8}   (median of {args.runs}, interleaved)")
    for path, width, height in sizes(args):
        # each render of one size, given (a build's script renders one size then)
        size = [f"--{k}={v}" for k, v in (("width", width), ("height", height)) if v is not None]
        runs = {"this": [], "other": []}
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "r.json")
            for _ in range(max(1, args.runs)):
                for key, lib in (("this", this), ("other", args.compare)):
                    script = os.path.abspath(__file__)
                    if os.path.isdir(lib):  # a checkout: its own script (its Python) and build
                        script = os.path.join(lib, "bench", "bench_render.py")
                        lib = os.path.join(lib, "core", "cylinderlight", "lib",
                                           "libcylinderlight.so")
                    env = dict(os.environ, CYLINDERLIGHT_LIB=os.path.abspath(lib))
                    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                    subprocess.run([sys.executable, script, path, "--runs", "1", "--output", out]
                                   + opts + size, env=env, check=True, stdout=subprocess.DEVNULL)
                    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                    with open(out) as f:
                        runs[key].append(json.load(f)["renders"][0])
                    # the render's process CPU (all its threads, loading included): less
                    # disturbed than wall time by others' work on a shared machine
                    runs[key][-1]["cpu_s"] = (cpu1.ru_utime - cpu0.ru_utime +
                                              cpu1.ru_stime - cpu0.ru_stime)
        row = {"scene": os.path.basename(path), "compared": os.path.abspath(args.compare)}
        for key, rs in runs.items():
            row[key] = {"total_s": statistics.median(r["median_s"]["total"] for r in rs),
                        "cpu_s": statistics.median(r["cpu_s"] for r in rs),
                        "runs_cpu_s": [r["cpu_s"] for r in rs],
                        # the render call's own CPU (no start-up), where the script records it
                        "render_cpu_s": (statistics.median(r["median_cpu_s"] for r in rs)
                                         if all("median_cpu_s" in r for r in rs) else None),
                        "shading_s": statistics.median(r["median_s"]["shading"] for r in rs),
                        "runs_total_s": [r["median_s"]["total"] for r in rs],
                        "shadow_lines": rs[-1]["shading_stats"]["shadow_lines"],
                        "rows_refined": rs[-1]["shading_stats"]["rows_refined"],
                        "coherence": rs[-1]["coherence"],
                        "size": [rs[-1]["width"], rs[-1]["height"]]}
            r = row[key]
            print(f"{row['scene']:<18} {key:<6} {r['total_s']:>8.2f} {r['shading_s']:>10.2f} "
                  f"{r['cpu_s']:>8.2f} {r['shadow_lines']:>10} {r['rows_refined']:>8}")
        row["total_ratio"] = row["this"]["total_s"] / row["other"]["total_s"]
        row["cpu_ratio"] = row["this"]["cpu_s"] / row["other"]["cpu_s"]
        print(f"{'':<18} this / other: wall {row['total_ratio']:.3f}, CPU {row['cpu_ratio']:.3f}")
        rows.append(row)
    name = "render_compare_no_shadows.json" if args.no_shadows else "render_compare.json"
    _bench.write_json(args.output or os.path.join(_bench.OUT_DIR, name),
                      {"cpus": os.cpu_count(), "load_average": os.getloadavg(),
                       "shadows": not args.no_shadows, "renders": rows})


METHODS = ("pencil", "clip")


def compare_methods(args):
    """--methods: each scene rendered by both shadow methods, interleaved run by run."""
    scenes = args.scenes if args.scenes != DEFAULT else DEFAULT + [
        os.path.join(_bench.ROOT, "bench", "scenes", "linkrods_rows.json")]
    rows = []
    print(f"{'scene':<22} {'method':<7} {'total s':>8} {'CPU s':>8} {'lines':>10}   "
          f"(median of {args.runs}, interleaved)")
    for path in scenes:
        scene = load_scene(path)
        runs = {m: [] for m in METHODS}
        last = {}
        for _ in range(max(1, args.runs)):
            for m in METHODS:
                scene.render["shadow_method"] = m
                cpu = time.process_time()
                res = render(scene, width=args.width, height=args.height,
                             tolerance=args.tolerance, coherence_cell=args.coherence_cell)
                runs[m].append((res.report["time_s"]["total"], time.process_time() - cpu))
                last[m] = res
        st = last[METHODS[0]].report["settings"]
        row = {"scene": os.path.basename(path), "width": st["width"], "height": st["height"],
               "antialias": st["antialias"], "tolerance": st["tolerance"],
               "patches": last[METHODS[0]].report["counts"]["patches"]}
        for m in METHODS:
            row[m] = {"total_s": statistics.median(t for t, _ in runs[m]),
                      "cpu_s": statistics.median(c for _, c in runs[m]),
                      "runs_total_s": [t for t, _ in runs[m]],
                      "runs_cpu_s": [c for _, c in runs[m]],
                      "shadow_lines": last[m].report["shading_stats"]["shadow_lines"],
                      "shading_stats": last[m].report["shading_stats"]}
            print(f"{row['scene']:<22} {m:<7} {row[m]['total_s']:>8.2f} {row[m]['cpu_s']:>8.2f} "
                  f"{row[m]['shadow_lines']:>10}")
        a, b = (last[m].channels["illuminance.Y"].astype(float) for m in METHODS)
        lit = np.isfinite(b) & (b > 1e-3 * np.nanmax(b))
        row["illuminance_rel_diff_max"] = float((np.abs(a - b)[lit] / b[lit]).max())
        row["cpu_ratio"] = row["pencil"]["cpu_s"] / row["clip"]["cpu_s"]
        row["total_ratio"] = row["pencil"]["total_s"] / row["clip"]["total_s"]
        print(f"{'':<22} pencil / clip: wall {row['total_ratio']:.3f}, CPU {row['cpu_ratio']:.3f};"
              f" illuminance differs by at most {row['illuminance_rel_diff_max']:.2e}")
        rows.append(row)
    _bench.write_json(args.output or os.path.join(_bench.OUT_DIR, "render_methods.json"),
                      {"cpus": os.cpu_count(), "load_average": os.getloadavg(), "renders": rows})


def sizes(args):
    """(scene path, width, height) of each render to time: the sizes given, or the scene's own
    (None), and without shadows the scene's own size and half its width and height (the
    preview's two targets), unless a size is given."""
    for path in args.scenes:
        if not args.no_shadows or args.width is not None or args.height is not None:
            yield path, args.width, args.height
            continue
        with open(path) as f:
            cam = json.load(f).get("camera", {})
        w, h = cam.get("width"), cam.get("height")
        yield path, w, h
        if w and h:
            yield path, w // 2, h // 2


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=DEFAULT)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--tolerance", type=float)
    ap.add_argument("--coherence-cell", type=int)
    ap.add_argument("--compare-exact", action="store_true")
    ap.add_argument("--by-object", action="store_true")
    ap.add_argument("--no-shadows", action="store_true")
    ap.add_argument("--compare", metavar="LIB",
                    help="another build of the C library, or another checkout, to time")
    ap.add_argument("--methods", action="store_true",
                    help="both shadow methods, interleaved (render_methods.json)")
    ap.add_argument("--output")
    args = ap.parse_args(argv)
    if args.compare:
        return compare_builds(args)
    if args.methods:
        return compare_methods(args)
    shadows = False if args.no_shadows else None  # None: the scene's own setting
    args.output = args.output or os.path.join(
        _bench.OUT_DIR, "render_exact.json" if args.compare_exact else
        "render_no_shadows.json" if args.no_shadows else "render.json")
    rows = []
    print(f"{'scene':<18} {'size':>9} " + " ".join(f"{s:>10}" for s in STAGES)
          + "   (seconds, median of %d)" % args.runs)
    for path, width, height in sizes(args):
        scene = load_scene(path)
        times, cpu = [], []
        for _ in range(max(1, args.runs)):
            res, _, c = _bench.timed(lambda: render(
                scene, width=width, height=height, tolerance=args.tolerance,
                coherence_cell=args.coherence_cell, shadows=shadows))
            times.append(res.report["time_s"])
            cpu.append(c)
        med = {s: statistics.median(t.get(s, 0.0) for t in times) for s in STAGES}
        st = res.report["settings"]
        row = {"scene": os.path.basename(path), "width": st["width"], "height": st["height"],
               "antialias": st["antialias"], "tolerance": st["tolerance"],
               "shadows": st["shadows"], "penumbra_lines": st["penumbra_lines"],
               "runs": len(times), "median_s": med, "median_cpu_s": statistics.median(cpu),
               "runs_s": times, "runs_cpu_s": cpu, "counts": res.report["counts"],
               "shading_stats": res.report["shading_stats"],
               "coherence_cell": st["coherence_cell"], "coherence": res.report["coherence"]}
        c = res.report["coherence"]
        print(f"{row['scene']:<18} {st['width']:>4}x{st['height']:<4} " +
              " ".join(f"{med[s]:>10.3f}" for s in STAGES) + f"   CPU {row['median_cpu_s']:.3f}" +
              f"   shaded {c['samples_shaded']}, interpolated {c['samples_interpolated']}, "
              f"row-group pairs shaded {100 * c['group_share_shaded']:.1f} %")
        if args.compare_exact:
            exact = render(scene, width=width, height=height,
                           tolerance=args.tolerance, coherence_cell=1, shadows=shadows)
            row["exact_total_s"] = exact.report["time_s"]["total"]
            row["error_vs_exact"] = error_vs_exact(res, exact)
            print(f"{'':<18} against every sample shaded ({row['exact_total_s']:.1f} s): " +
                  ", ".join(f"{k} max {v['max']:.2e} p99 {v['p99']:.2e} rmse {v['rmse']:.2e}"
                            for k, v in row["error_vs_exact"].items()))
        if args.by_object:
            row["by_object"] = by_object(scene, width=width, height=height,
                                         tolerance=args.tolerance,
                                         coherence_cell=args.coherence_cell, shadows=shadows)
            for name, rec in row["by_object"].items():
                print(f"{'':<18} {name}: {rec['pairs_shaded']} (sample, row group) pairs shaded "
                      f"exactly in {rec['shading_s']:.2f} s, {rec['rows_shadowed']} rows "
                      f"shadowed, {rec['shadow_lines']} lines")
        rows.append(row)
    _bench.write_json(args.output, {"cpus": os.cpu_count(), "load_average": os.getloadavg(),
                                    "renders": rows})
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
