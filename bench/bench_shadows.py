"""Benchmark of the shadow stage (cl_row_visible, paper sec. 5).

1. The shadow stage inside cl_shade for the real samples of teapot_rows, office and (when FreeCAD
   can convert its model) shell1_lamps at 640x480, antialias 2: wall and CPU time of cl_shade with
   shadows minus without on a random subset of the visible samples (the same points, the scene's
   tolerance), scaled to all of them, and cl_shade's counts. Per sample: the CPU time of the shadow
   stage on one thread (with minus without, median of 3 runs) on a fixed subset of the samples;
   --compare LIB measures another build of the library (e.g. the one before a change) on the same
   points in a subprocess and prints both figures and their ratio. Where the work goes (work()):
   candidates and lines per row whose lines were tested, sub-patches examined per line and how
   those examinations ended (split, leaves, hidden already, outside), and the rows bisected past
   three lines with their share of the lines.
2. Per call: cl_row_visible over a random subset of those (sample, row) pairs, one thread, at the
   scene's tolerance and at 1e-4: mean time (over all pairs, over those settled and the rest), and
   the share of pairs the hierarchy settles without Bezier clipping (the patches' and their stored
   sub-patches' bounds against the pyramid, the row's wedge and the part already hidden decide).
3. Growth: teapot floor points with 12, 48 and 192 tubes (12x1, 12x4 and 24x8 per rig, same
   C-plane) and with 32, 128 and 512 patches (the teapot's patches split exactly in 2x2 and 4x4).
4. Penumbra option: the illuminance from one linear source per tube against 3 and 5 lines across
   its width (shadows.penumbra_offsets), at floor points next to the teapot: where it matters,
   relative to the unshadowed illuminance at each point.

    .venv/bin/python bench/bench_shadows.py [--subset 4000] [--stage 20000] [--threads 2]
        [--per-sample 3000] [--compare path/to/libcylinderlight.so] [--scenes teapot_rows,...]
    .venv/bin/python bench/bench_shadows.py --growth-methods

--growth-methods measures only 3. (thread CPU per floor point, all rows), for both shadow
methods (render.shadow_method "pencil" and "clip") interleaved per case, and writes
build/bench/shadows_growth.json.

Per-call figures are thread CPU time (the machine may be shared); stage figures wall and CPU.

Writes build/bench/shadows.json.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import _clib, camera, illuminance, shadows, visibility
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet
from cylinderlight.render import shade_points
from cylinderlight.scene import load_scene


def samples(scene, cs, aa=2):
    """The visible points of the scene's camera (640x480 unless the scene says otherwise)."""
    cam = camera.camera_from_scene(scene.camera)
    hits = visibility.trace(cs, cam, aa=aa)
    ok = hits["patch"].reshape(-1) >= 0
    P = hits["position"].reshape(-1, 3)[ok]
    N = hits["normal"].reshape(-1, 3)[ok]
    return P, N, hits["patch"].reshape(-1)[ok], int(ok.size)


def work(st):
    """Where the shadow stage's work goes, from cl_shade's counts: per row whose lines were
    tested, its candidates and lines; per line, the sub-patches examined; and the rows whose mean
    across the width took more than three lines (bisected, most often at a step where an
    occluder's edge runs along the tubes) with their share of the lines. Per line too, how the
    examinations ended: split (the refinements), leaves (their chords in the hidden part), hidden
    (nothing still open that they could hide: the inner union culled them) and outside (the
    line's wedge, one side of its plane, next to P)."""
    rows, lines = max(st["rows_tested"], 1), max(st["shadow_lines"], 1)
    ended = {k: st[f"line_{k}"] / lines for k in ("splits", "leaves", "hidden")}
    ended["outside"] = st["line_nodes"] / lines - sum(ended.values())
    return {"candidates_per_row": st["row_candidates"] / rows,
            "lines_per_row": st["shadow_lines"] / rows,
            "examinations_per_line": st["line_nodes"] / lines,
            "ended_per_line": ended,
            "rows_bisected_share": st["rows_bisected"] / rows,
            "bisected_lines_share": st["bisected_lines"] / lines}


def shadow_stage(scene, cs, P, N, patch, threads, rng, count):
    """Wall/CPU seconds of cl_shade with and without shadows on `count` random points, and the
    same scaled to all the points."""
    k = rng.choice(len(P), size=min(count, len(P)), replace=False)
    scale = len(P) / len(k)
    P, N, patch = P[k], N[k], patch[k]
    out = {}
    for flag in (0, 1):
        (_, _, _, stats), wall, cpu = _bench.timed(lambda: shade_points(
            cs, scene, P, N, self_patch=patch, want_radiance=False,
            settings={"shadows": bool(flag), "threads": threads}))
        out[flag] = (wall, cpu, stats)
    return {"points": int(len(k)), "wall_s": out[1][0] - out[0][0],
            "cpu_s": out[1][1] - out[0][1], "shade_wall_s_with_shadows": out[1][0],
            "shade_wall_s_without": out[0][0], "stats": out[1][2], "work": work(out[1][2]),
            "all_samples_wall_s": scale * (out[1][0] - out[0][0]),
            "all_samples_cpu_s": scale * (out[1][1] - out[0][1])}


def per_sample(scene, cs, P, N, patch, count, reps=3):
    """CPU microseconds per sample of the shadow stage on one thread: cl_shade with shadows minus
    without, each the median of `reps` runs, on the first `count` of the samples in a fixed random
    order (the same points in every process)."""
    k = np.random.default_rng(12).permutation(len(P))[:count]
    P, N, patch = P[k], N[k], patch[k]
    cpu = {0: [], 1: []}
    for _ in range(reps):
        for flag in (0, 1):
            _, _, dt = _bench.timed(lambda: shade_points(
                cs, scene, P, N, self_patch=patch, want_radiance=False,
                settings={"shadows": bool(flag), "threads": 1}))
            cpu[flag].append(dt)
    with_, without = float(np.median(cpu[1])), float(np.median(cpu[0]))
    return {"points": int(len(k)), "us_per_sample": 1e6 * (with_ - without) / len(k),
            "us_per_sample_with_shadows": 1e6 * with_ / len(k),
            "us_per_sample_without": 1e6 * without / len(k)}


def per_sample_with(lib, name, count):
    """per_sample for scene `name` with another build of the C library, in a subprocess."""
    env = dict(os.environ, CYLINDERLIGHT_LIB=os.path.abspath(lib))
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--per-sample-only", name,
                          "--per-sample", str(count)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def load(name):
    scene = load_scene(os.path.join(_bench.SCENES, name + ".json"))
    cs = CScene(scene.patches)
    return (scene, cs) + samples(scene, cs)


def per_call(cs, rig, P, N, patch, tol, rng, subset):
    """Mean time of cl_row_visible over random (point, row) pairs, over all of them and over those
    the hierarchy settles without clipping (cl_line_visible's node count 0 on the same pairs) and
    the rest, and the share settled."""
    nrows = rig.nrows if hasattr(rig, "nrows") else rig.row_offsets.size
    k = rng.integers(len(P), size=subset)
    rows = rng.integers(nrows, size=subset)
    buf, count = np.zeros(512), np.zeros(1, np.int32)
    Ps, Ns = _clib.f64(P[k]), _clib.f64(N[k])
    args = [(_clib.ptr(Ps[i]), _clib.ptr(Ns[i]), int(rows[i]), int(patch[k[i]]))
            for i in range(subset)]
    rp, bp, cp = _clib.ref(rig.struct), _clib.ptr(buf), _clib.ptr(count, _clib._I32)
    bad = _clib.ptr(_clib.f64([0.0, 0.0, 0.0]))
    nodes = np.array([shadows.line_visible(cs, rig.struct, rows[i], Ps[i], Ns[i],
                                           self_patch=args[i][3], tol=tol)[1]
                      for i in range(subset)])

    def mean_us(sel):
        """Thread CPU time per call minus the call alone (rejected by its checks: zero normal)."""
        chosen = [args[i] for i in np.nonzero(sel)[0]]
        if not chosen:
            return 0.0, 0.0
        t = time.thread_time()
        for pp, nn, r, s in chosen:
            _clib.status("cl_row_visible", cs.handle, rp, r, pp, nn, s, tol, bp, 256, cp)
        dt = time.thread_time() - t
        t = time.thread_time()
        for pp, nn, r, s in chosen:
            _clib.status("cl_row_visible", cs.handle, rp, r, pp, bad, s, tol, bp, 256, cp)
        overhead = time.thread_time() - t
        return 1e6 * (dt - overhead) / len(chosen), 1e6 * overhead / len(chosen)

    every, overhead = mean_us(np.ones(subset, bool))
    settled, _ = mean_us(nodes == 0)
    clipped, _ = mean_us(nodes > 0)
    return {"tol": tol, "pairs": subset, "us_per_call": every, "ctypes_overhead_us": overhead,
            "us_per_settled_call": settled, "us_per_clipped_call": clipped,
            "settled_without_clipping": float(np.mean(nodes == 0)),
            "mean_clipping_nodes": float(np.mean(nodes)), "max_clipping_nodes": int(np.max(nodes))}


def split_patches(ps, k):
    """Each patch cut exactly into k x k sub-patches (de Casteljau in numpy)."""
    def cut(net, axis, t):
        n = net.shape[axis] - 1
        pts = [np.take(net, i, axis=axis) for i in range(n + 1)]
        left, right = [pts[0]], [pts[-1]]
        while len(pts) > 1:
            pts = [(1 - t) * a + t * b for a, b in zip(pts[:-1], pts[1:])]
            left.append(pts[0])
            right.append(pts[-1])
        return np.stack(left, axis), np.stack(right[::-1], axis)

    nets = []
    for p in range(ps.n):
        rows = [ps.control_points(p)]
        for axis in (0, 1):
            out = []
            for net in rows:
                rest = net
                for i in range(k - 1):
                    a, rest = cut(rest, axis, 1.0 / (k - i))
                    out.append(a)
                out.append(rest)
            rows = out
        nets += rows
    return PatchSet.from_patches(nets)


def rig_struct(origin, axis, across, offsets, x0, x1, radius=0.013):
    keep = [_clib.f64(offsets), _clib.f64(x0), _clib.f64(x1)]
    r = _clib.Rig(origin=_clib.vec3(origin), axis=_clib.vec3(axis), across=_clib.vec3(across),
                  normal=_clib.vec3(np.cross(axis, across)), kind=0, radius=radius, luminance=1.0,
                  nrows=len(offsets), row_offset=_clib.ptr(keep[0]), ntubes=len(x0),
                  tube_x0=_clib.ptr(keep[1]), tube_x1=_clib.ptr(keep[2]))

    class Holder:
        struct, arrays, row_offsets = r, keep, keep[0]
    return Holder


def growth(scene, rng, points=200, methods=("pencil",)):
    """Time per floor point for all rows, with more tubes and with more (split) patches, for each
    shadow method (interleaved per case)."""
    P = np.column_stack([rng.uniform(-0.6, 0.6, (points, 2)), np.zeros(points)])
    N = np.tile([0.0, 0.0, 1.0], (points, 1))
    o, ax, ac = [-1.275, 0.825, 1.6], [1.0, 0, 0], [0, -1.0, 0]
    rigs = {12: rig_struct(o, ax, ac, np.arange(12) * 0.15, [0.0], [2.55]),
            48: rig_struct(o, ax, ac, np.arange(12) * 0.15, np.arange(4) * 0.65,
                           np.arange(4) * 0.65 + 0.6),
            192: rig_struct(o, ax, ac, np.arange(24) * 0.075, np.arange(8) * 0.325,
                            np.arange(8) * 0.325 + 0.3)}
    teapot = PatchSet.concat([scene.patches])
    out = {"tubes": {}, "patches": {}}

    def run(cs, rig):
        nrows = rig.row_offsets.size
        us = {}
        for m in methods:
            t = time.thread_time()
            for i in range(points):
                for r in range(nrows):
                    shadows.line_visible(cs, rig.struct, r, P[i], N[i], tol=1e-3, method=m)
            us[m] = 1e6 * (time.thread_time() - t) / points
        return us

    def record(us, **extra):
        rec = dict(extra, us_per_point_all_rows=us[methods[0]])
        if len(methods) > 1:
            rec["by_method"] = us
        return rec

    cs = CScene(teapot)
    for n, rig in rigs.items():
        out["tubes"][n] = record(run(cs, rig), rows=int(rig.row_offsets.size))
    for k in (1, 2, 4):
        ps = split_patches(teapot, k) if k > 1 else teapot
        out["patches"][ps.n] = record(run(CScene(ps), rigs[48]))
    return out


def penumbra(scene, cs, rng, points=150):
    """Illuminance from 1 line per tube vs 3 and 5 lines across its width (the penumbra option),
    at floor points around the teapot: |E_k - E_5| relative to the unshadowed illuminance there."""
    rig = scene.rigs[0]
    P = np.column_stack([rng.uniform(-0.5, 0.5, (points, 2)), np.zeros(points)])
    up = np.array([0.0, 0.0, 1.0])
    E = {1: [], 3: [], 5: []}
    free = []
    for p in P:
        free.append(sum(illuminance.row_illuminance(rig, row, p, up) for row in range(rig.nrows)))
        for lines in E:
            tot = 0.0
            for row in range(rig.nrows):
                for dy, dz in shadows.penumbra_offsets(rig.struct, row, p, up, lines):
                    iv, _ = shadows.line_visible(cs, rig.struct, row, p, up, dy=dy, dz=dz,
                                                 tol=1e-4)
                    if iv:
                        tot += illuminance.row_illuminance(
                            rig, row, p, up, visible=np.array(iv).reshape(-1, 2)) / lines
            E[lines].append(tot)
    E = {k: np.array(v) for k, v in E.items()}
    free = np.array(free)
    out = {}
    for k in (1, 3):
        d = np.abs(E[k] - E[5]) / free
        out[f"{k}_vs_5_lines"] = {"max_rel": float(d.max()), "mean_rel": float(d.mean()),
                                  "share_above_1e-3": float((d > 1e-3).mean()),
                                  "share_above_1e-2": float((d > 1e-2).mean())}
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--subset", type=int, default=4000)
    ap.add_argument("--stage", type=int, default=20000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--per-sample", type=int, default=3000)
    ap.add_argument("--compare", help="another build of the C library to measure per sample")
    ap.add_argument("--scenes", default="teapot_rows,office,shell1_lamps")
    ap.add_argument("--per-sample-only", help=argparse.SUPPRESS)  # the --compare subprocess
    ap.add_argument("--growth-methods", action="store_true",
                    help="only the growth, both shadow methods (shadows_growth.json)")
    args = ap.parse_args()
    if args.growth_methods:
        scene = load("teapot_rows")[0]
        g = growth(scene, np.random.default_rng(1), methods=("pencil", "clip"))
        for kind, cases in g.items():
            for n, v in cases.items():
                print(f"  {n:4d} {kind}: " + ", ".join(
                    f"{m} {us:.0f} us" for m, us in v["by_method"].items()) + " per floor point")
        _bench.write_json(os.path.join(_bench.OUT_DIR, "shadows_growth.json"), g)
        return
    if args.per_sample_only:
        scene, cs, P, N, patch, _ = load(args.per_sample_only)
        print(json.dumps(per_sample(scene, cs, P, N, patch, args.per_sample)))
        return
    rng = np.random.default_rng(1)
    report = {"scenes": {}}
    for name in args.scenes.split(","):
        try:
            scene, cs, P, N, patch, nsamples = load(name)
        except Exception as e:  # shell1 needs FreeCAD's converter
            report["scenes"][name] = {"skipped": str(e)[:200]}
            print(f"{name}: skipped ({e})")
            continue
        sample = per_sample(scene, cs, P, N, patch, args.per_sample)
        if args.compare:
            sample["compared"] = dict(per_sample_with(args.compare, name, args.per_sample),
                                      lib=args.compare)
        stage = shadow_stage(scene, cs, P, N, patch, args.threads, rng, args.stage)
        calls = [per_call(cs, scene.rigs[0], P, N, patch, tol, rng, args.subset)
                 for tol in (scene.render["tolerance"], 1e-4)]
        report["scenes"][name] = {"samples": nsamples, "surface_samples": int(len(P)),
                                  "per_sample": sample, "shadow_stage": stage, "per_call": calls}
        print(f"{name}: {len(P)} surface samples of {nsamples}; shadow stage on {stage['points']}: "
              f"{stage['wall_s']:.2f} s wall, {stage['cpu_s']:.2f} s CPU ({args.threads} threads); "
              f"all samples: {stage['all_samples_wall_s']:.1f} s wall, "
              f"{stage['all_samples_cpu_s']:.1f} s CPU")
        w = stage["work"]
        print(f"  rows with lines: {w['candidates_per_row']:.2f} candidates and "
              f"{w['lines_per_row']:.2f} lines each, {w['examinations_per_line']:.1f} sub-patches "
              f"examined per line; {100 * w['rows_bisected_share']:.1f} % of those rows bisected "
              f"past 3 lines, with {100 * w['bisected_lines_share']:.1f} % of the lines")
        print("  per line, the examinations " + ", ".join(
            f"{k} {v:.1f}" for k, v in w["ended_per_line"].items()))
        print(f"  per sample (1 thread, {sample['points']} samples, median of 3): "
              f"{sample['us_per_sample']:.1f} us CPU of shadows "
              f"({sample['us_per_sample_with_shadows']:.1f} with, "
              f"{sample['us_per_sample_without']:.1f} without)")
        if args.compare:
            o = sample["compared"]
            print(f"  per sample with {args.compare}: {o['us_per_sample']:.1f} us "
                  f"({o['us_per_sample'] / sample['us_per_sample']:.2f} times this build's)")
        for c in calls:
            print(f"  tol {c['tol']:g}: {c['us_per_call']:.1f} us per (sample, row) pair, "
                  f"{100 * c['settled_without_clipping']:.1f} % settled without clipping "
                  f"({c['us_per_settled_call']:.1f} us each, the rest "
                  f"{c['us_per_clipped_call']:.1f} us), "
                  f"{c['mean_clipping_nodes']:.1f} nodes on average "
                  f"(max {c['max_clipping_nodes']})")
        if name == "teapot_rows":
            g = growth(scene, rng)
            report["growth"] = g
            for n, v in g["tubes"].items():
                print(f"  {n:4d} tubes ({v['rows']} rows): {v['us_per_point_all_rows']:.0f} us "
                      f"per floor point")
            for n, v in g["patches"].items():
                print(f"  {n:4d} patches: {v['us_per_point_all_rows']:.0f} us per floor point")
            pen = penumbra(scene, cs, rng)
            report["penumbra"] = pen
            for k, v in pen.items():
                print(f"  penumbra {k}: max {v['max_rel']:.2e}, mean {v['mean_rel']:.2e}, "
                      f"{100 * v['share_above_1e-3']:.1f} % of points above 1e-3")
    _bench.write_json(os.path.join(_bench.OUT_DIR, "shadows.json"), report)


if __name__ == "__main__":
    main()
