"""The error of every sample shaded exactly (no image-space coherence): random visible samples of
each scene shaded by cl_shade at the tolerance, against the same samples at 1e-6 (self-convergence:
shadow ends, width means and lobes all found a thousand times more finely), with the CPU time.

    .venv/bin/python bench/bench_point_error.py [--samples 3000] [--tolerance 1e-3]
        [--shadow-method pencil|clip] [scene.json ...]

The error is relative to each sample's own illuminance (and radiance, R+G+B), floored at 1e-3 of
the largest value among the samples, as the image errors of bench_render and error_vs_time are:
the worst sample, the 99th percentile and the RMSE. It shows what a point of the picture costs
and how close to the tolerance it is, including the points a few random ones miss: those that see
the tubes through narrow gaps (rows_refined counts the lines whose visible parts cl_shade found
again more finely there).

Two sample sets that the scenes' random samples seldom hit come after them, checked against
tests/reference (quadrature over the true cylinder, exact occluders; tests/_occluder_util.py)
instead of the renderer at 1e-6: occluded_mirror, near-mirror stripes (n = 1e3 to 1e6) partly
hidden by an occluder's edge at five places across the lobe's footprint (the specular radiance;
--tube-height 1 brings the tube from 2 m down to 1 m), and thin_rim, a floor point in the
penumbra of a 6 mm rod (the illuminance). --no-sets leaves them out.

--shadow-method clip measures the reference shadow method instead (render.shadow_method, the
shading and its reference alike; written to point_error_clip.json).

Prints a table and writes build/bench/point_error.json."""
import argparse
import os

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path
import _occluder_util as occ  # noqa: E402

from cylinderlight import camera, tunnel, visibility
from cylinderlight.clscene import CScene
from cylinderlight.render import _material_table, shade_points
from cylinderlight.scene import load_scene

DEFAULT = [os.path.join(_bench.SCENES, n)
           for n in ("teapot_rows.json", "office.json", "shell1_lamps.json")]
REFERENCE_TOL = 1e-6


def samples(scene, cs, n, seed):
    """n random visible samples of the scene's camera at 160 x 120, antialias 2: position, normal,
    view direction, material, patch."""
    cam = dict(scene.camera, width=160, height=120)
    ccam = camera.camera_from_scene(cam)
    hits = visibility.trace(cs, ccam, aa=2, threads=0)
    hit = np.flatnonzero(hits["patch"].reshape(-1) >= 0)
    pick = np.sort(np.random.default_rng(seed).choice(hit, min(n, len(hit)), replace=False))
    P = hits["position"].reshape(-1, 3)[pick]
    V = np.array(ccam.eye[:])[None, :] - P
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    patch = hits["patch"].reshape(-1)[pick]
    return P, hits["normal"].reshape(-1, 3)[pick], V, scene.patches.material[patch], patch


def shade(scene, cs, pts, tol, method="pencil"):
    P, N, V, mat, patch = pts
    (E, dif, spe, st), wall, cpu = _bench.timed(lambda: shade_points(
        cs, scene, P, N, V, mat, patch, settings={"tolerance": tol, "shadow_method": method}))
    return E, (dif + spe).sum(axis=1), st, cpu


def errors(x, ref):
    rel = np.abs(x - ref) / (np.abs(ref) + 1e-3 * np.abs(ref).max())
    return {"max": float(rel.max()), "p99": float(np.percentile(rel, 99)),
            "rmse": float(np.sqrt(np.mean(rel ** 2)))}


def occluded_sets(tol, tube_z=occ.TUBE_Z, method="pencil"):
    """The occluded_mirror (its tube at height tube_z) and thin_rim sets at tolerance tol: per
    set, the samples' relative errors against the reference (relative to each sample's own value)
    and the CPU time of the renderer's shading."""
    out = []
    for name, cases, build in (("occluded_mirror", occ.EDGE_CASES, occ.edge_case),
                               ("thin_rim", occ.ROD_CASES, occ.rod_case)):
        got, ref, cpu, refined = [], [], 0.0, 0
        for case in cases:
            if name == "occluded_mirror":   # the specular radiance per unit k0 (k0 = 1 there)
                scene, V, value, _, _ = build(*case, tube_z=tube_z)
                args = (occ.P[None], occ.UP[None], V[None], np.zeros(1, np.int32),
                        np.full(1, -1, np.int32))
            else:                           # the illuminance
                scene, value, _, _ = build(*case)
                args = (occ.FLOOR_P[None], occ.UP[None], None, None, None)
            cs = CScene(scene.patches)
            try:
                (E, dif, spe, st), _, c = _bench.timed(lambda: shade_points(
                    cs, scene, *args, settings={"tolerance": tol, "shadow_method": method}))
            finally:
                cs.close()
            got.append(spe[0, 0] if name == "occluded_mirror" else E[0])
            ref.append(value)
            cpu += c
            refined += st["rows_refined"]
        rel = np.abs(np.array(got) - ref) / np.abs(ref)
        out.append({"set": name, "samples": len(cases), "tolerance": tol, "cpu_s": cpu,
                    "tube_height": tube_z if name == "occluded_mirror" else occ.TUBE_Z,
                    "rows_refined": refined,
                    "error": {"max": float(rel.max()), "p99": float(np.percentile(rel, 99)),
                              "rmse": float(np.sqrt(np.mean(rel ** 2))),
                              "max_over_tolerance": float(rel.max() / tol)}})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=DEFAULT)
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--tolerance", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--no-sets", action="store_true", help="leave out the occluded sample sets")
    ap.add_argument("--tube-height", type=float, default=occ.TUBE_Z,
                    help="the occluded_mirror set's tube height (m; 1: footprints of 1 mm)")
    ap.add_argument("--shadow-method", choices=("pencil", "clip"), default="pencil",
                    help="render.shadow_method of the shading and its reference alike")
    ap.add_argument("--output")
    args = ap.parse_args(argv)
    args.output = args.output or os.path.join(_bench.OUT_DIR, "point_error.json" if
                                              args.shadow_method == "pencil" else
                                              f"point_error_{args.shadow_method}.json")
    rows = []
    print(f"{'scene':<18} {'samples':>7} {'cpu s':>7} {'ref cpu s':>9} {'refined':>8}   "
          "illuminance max / p99 / rmse      radiance max / p99 / rmse")
    for path in args.scenes:
        # a fitted tunnel's rigs as the render fits them to the scene's camera (tunnel.py)
        scene, _ = tunnel.resolve(load_scene(path))
        cs = CScene(scene.patches)
        try:
            pts = samples(scene, cs, args.samples, args.seed)
            E, L, st, cpu = shade(scene, cs, pts, args.tolerance, args.shadow_method)
            Er, Lr, _, cpu_ref = shade(scene, cs, pts, REFERENCE_TOL, args.shadow_method)
        finally:
            cs.close()
        row = {"scene": os.path.basename(path), "samples": len(E), "tolerance": args.tolerance,
               "shadow_method": args.shadow_method,
               "cpu_s": cpu, "reference_cpu_s": cpu_ref, "rows_refined": st["rows_refined"],
               "shadow_lines": st["shadow_lines"], "illuminance": errors(E, Er),
               "radiance": errors(L, Lr) if _material_table(scene)[0].any() else None}
        rows.append(row)
        fmt = " / ".join("{%s:.2e}" % k for k in ("max", "p99", "rmse"))
        rad = fmt.format(**row["radiance"]) if row["radiance"] else "-"
        print(f"{row['scene']:<18} {len(E):>7} {cpu:>7.2f} {cpu_ref:>9.2f} "
              f"{st['rows_refined']:>8}   {fmt.format(**row['illuminance'])}   {rad}")
    sets = [] if args.no_sets else occluded_sets(args.tolerance, args.tube_height,
                                                 args.shadow_method)
    for r in sets:
        e = r["error"]
        print(f"{r['set']:<18} {r['samples']:>7} {r['cpu_s']:>7.2f} {'(quadrature)':>9} "
              f"{r['rows_refined']:>8}   against tests/reference: max / p99 / rmse "
              f"{e['max']:.2e} / {e['p99']:.2e} / {e['rmse']:.2e} "
              f"(max {e['max_over_tolerance']:.2f} of the tolerance)")
    _bench.write_json(args.output, {"cpus": os.cpu_count(), "load_average": os.getloadavg(),
                                    "reference_tolerance": REFERENCE_TOL, "rows": rows,
                                    "sets": sets})
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
