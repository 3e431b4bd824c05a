"""Error against run time: the tolerance knob and the antialias setting, measured on every scene.

For each scene (../shared/scenes/*.json and examples/teapot/teapot.json) and each antialias setting,
the scene is rendered at a ladder of tolerances; each row of the table gives the median wall time
of several runs per stage and in total, and three errors, each against its own reference:

- ``img_rmse``: relative RMSE of the image (R+G+B) over lit pixels against a render of the same
  size and antialias at tolerance 1e-6 (self-convergence: the renderer against itself, tightened).
  Each pixel's error is relative to its value or to 1e-3 of the brightest pixel, whichever is
  larger, as for ``pt_E``: the renderer's tolerance bounds errors relative to the unshadowed light,
  and a pixel in deep shadow would otherwise count 100 % (shell1: ~150 floor pixels under the
  shell, dark at tolerance 1e-3, at ~3e-6 of the unshadowed light at 1e-6 from slivers the shadow
  test leaves open, 1e-14 in tests/reference);
- ``pt_L``, ``pt_E``: maximum relative error of the radiance (R+G+B) and of the illuminance at
  sample points picked at random from lit pixels, against ``tests/reference`` (brute-force
  quadrature over the true cylinders, visibility against a fine mesh; shares no code with the
  renderer). Each error is relative to the point's value or to 1e-3 of the largest among the
  points, whichever is larger (a point on a lit pixel can still see almost no light: shell1 has
  points of ~1e-9 of the others' radiance under the part, where a relative error means nothing).
  The renderer shades exactly those points (``shade_points``) at the row's tolerance;
  ``pt_L*`` leaves out points whose reference error estimate exceeds 1e-4 of their value: the
  quadrature's, plus that of the extrapolation to no lift of the ray origin over the mesh (tubes
  grazing P's horizon, ``PointReference``); the chord error elsewhere is not in it;
- ``grid``: maximum relative lux error on the illuminance grids, against
  ../shared/reference/<scene>_grids.json (``E_cylinder_lux`` for the default diffuse model
  "cylinder", ``E_strip_lux`` for "strip"), or against ``tests/reference`` where no shared
  reference exists (the example teapot: every k-th point of its grid, at most about 64). Points
  below 1 % of the grid's maximum are compared relative to that 1 %.

Writes build/bench/error_vs_time.json and the log-log plot build/bench/error_vs_time.png; the
reference values at the sample points are cached in build/tests/reference_points_<scene>.json.

    .venv/bin/python bench/error_vs_time.py                 # every scene, 96 x 72 pixels
    .venv/bin/python bench/error_vs_time.py --scenes office --width 160 --height 100 --runs 5
"""
import argparse
import glob
import hashlib
import json
import math
import os
import time

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from reference import cylinder as refcyl
from reference import scene as refscene
from reference.metrics import DIM, image_rmse, lit_mask
from cylinderlight.clscene import CScene
from cylinderlight.render import render, shade_points
from cylinderlight.scene import load_scene

TOLERANCES = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5)
HIGH_TOL = 1e-6
REFERENCE_VERSION = 5  # bump when tests/reference changes what it returns (invalidates caches)
STAGES = ("prepare", "visibility", "shading", "combine", "total")


def scene_paths():
    paths = sorted(glob.glob(os.path.join(_bench.SCENES, "*.json")))
    return paths + [os.path.join(_bench.ROOT, "examples", "teapot", "teapot.json")]


def pixel_directions(cam, width, height):
    """Unit directions of the pixel-centre rays of the scene-format pinhole camera (computed here,
    not taken from the renderer): (height, width, 3)."""
    eye, target = np.asarray(cam["eye"], float), np.asarray(cam["target"], float)
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, np.asarray(cam.get("up", [0, 0, 1]), float))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    k = math.tan(math.radians(cam.get("fov_y_deg", 35.0)) / 2) / (0.5 * height)
    xx = ((np.arange(width) + 0.5) - 0.5 * width) * k
    yy = (0.5 * height - (np.arange(height) + 0.5)) * k
    d = f + xx[None, :, None] * r + yy[:, None, None] * u
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def pick_points(scene, width, height, npoints, seed=1):
    """Sample points from the lit pixels of an antialias-1 render: positions from depth along the
    pixel ray (lifted 1e-6 of the depth along the normal), normals from the normal channel, the
    patch and its material and object."""
    res = render(scene, width=width, height=height, antialias=1)
    ch = res.channels
    rad = ch["R"].astype(float) + ch["G"] + ch["B"]
    patch = ch["patch.id"].astype(int)
    lit = np.argwhere(lit_mask(rad, patch >= 0))
    rng = np.random.default_rng(seed)
    sel = lit[rng.choice(len(lit), size=min(npoints, len(lit)), replace=False)]
    cam = scene.source["camera"]
    unit = scene.unit_m
    eye = np.asarray(cam["eye"], float) * unit
    dirs = pixel_directions(cam, width, height)
    pts = []
    for y, x in sel:
        depth = float(ch["depth.Z"][y, x]) * unit
        N = np.array([ch["normal." + c][y, x] for c in "XYZ"], float)
        N /= np.linalg.norm(N)
        # the float32 depth puts P up to ~1e-7 depth off the surface, maybe inside a solid: lift
        # it clear (renderer and reference then shade the very same point)
        P = eye + dirs[y, x] * depth + N * 1e-6 * depth
        V = eye - P
        V /= np.linalg.norm(V)
        p = int(patch[y, x])
        pts.append({"pixel": [int(x), int(y)], "P": P.tolist(), "N": N.tolist(), "V": V.tolist(),
                    "patch": p, "material": int(scene.patches.material[p]),
                    "object": int(scene.patches.object_index[p])})
    return pts


def reference_points(path, scene, pts, out_dir, rel_tol):
    """Reference radiance and illuminance at the points (cached on disk by their inputs)."""
    key = hashlib.sha1(json.dumps([os.path.abspath(path), pts, rel_tol, REFERENCE_VERSION])
                       .encode()).hexdigest()
    cache = os.path.join(out_dir, "reference_points_%s.json" % os.path.splitext(
        os.path.basename(path))[0])
    if os.path.exists(cache):
        with open(cache) as f:
            d = json.load(f)
        if d.get("key") == key:
            return d["values"], d.get("time_s")
    ref = refscene.load(path, rel_tol=rel_tol)
    pr = refcyl.PointReference(ref)
    t = time.perf_counter()
    vals = []
    for q in pts:
        name = scene.materials[q["material"]].name
        r = pr.shade(q["P"], q["N"], q["V"], name, on_object=q["object"])
        vals.append({"E": r["E"], "E_err": r["E_err"], "L": float(r["radiance"].sum()),
                     "L_err": float(r["radiance_err"].sum()), "lift_err": r["lift_err"]})
    dt = time.perf_counter() - t
    _bench.write_json(cache, {"key": key, "scene": path, "values": vals, "time_s": dt,
                              "n_triangles": int(len(ref.triangles)), "chord_m": ref.chord_tol},
                      indent=None)
    return vals, dt


def grid_references(path, scene, out_dir, rel_tol):
    """[(points (n,3), normal, E_ref (n,), source)] for the scene's illuminance grids."""
    name = os.path.splitext(os.path.basename(path))[0]
    model = scene.render["diffuse_model"]
    shared = os.path.join(_bench.SHARED, "reference", name + "_grids.json")
    out = []
    if os.path.exists(shared):
        with open(shared) as f:
            d = json.load(f)
        col = "E_cylinder_lux" if model == "cylinder" else "E_strip_lux"
        for g in d["grids"]:
            pts, N = grid_points(g["grid"], scene.unit_m)
            out.append((pts, N, np.asarray(g[col], float).reshape(-1), f"shared {col}"))
        return out
    if model != "cylinder":
        return out
    grids = scene.source.get("grids") or [{"name": "floor", "origin": [-0.6, -0.6, 0.0],
                                           "u": [1.2, 0, 0], "v": [0, 1.2, 0], "nu": 6, "nv": 6,
                                           "normal": [0, 0, 1]}]
    ref = refscene.load(path, rel_tol=rel_tol)
    pr = refcyl.PointReference(ref)
    for g in grids:
        pts, N = grid_points(g, scene.unit_m)
        # every k-th point of every k-th row: at most about 64 points (the reference is slow)
        k = max(1, math.ceil(math.sqrt(len(pts) / 64)))
        keep = [j * g["nu"] + i for j in range(0, g["nv"], k) for i in range(0, g["nu"], k)]
        pts = pts[keep]
        E = np.array([pr.illuminance(p, N)[0] for p in pts])
        out.append((pts, N, E, "tests/reference"))
    return out


def grid_points(g, unit):
    o, u, v = (np.asarray(g[k], float) * unit for k in ("origin", "u", "v"))
    i, j = np.meshgrid(np.arange(g["nu"]), np.arange(g["nv"]))
    pts = (o + ((i.reshape(-1) + 0.5) / g["nu"])[:, None] * u
           + ((j.reshape(-1) + 0.5) / g["nv"])[:, None] * v)
    N = np.asarray(g.get("normal", [0, 0, 1]), float)
    return pts, N / np.linalg.norm(N)


def reference_converged(r):
    """Whether a sample point's reference error estimate is within 1e-4 of its radiance."""
    return r["L_err"] <= 1e-4 * max(r["L"], 1e-300)


def point_errors(scene, cs, pts, refs, tol):
    P = np.array([q["P"] for q in pts])
    N = np.array([q["N"] for q in pts])
    V = np.array([q["V"] for q in pts])
    mat = np.array([q["material"] for q in pts])
    sp = np.array([q["patch"] for q in pts])
    E, dif, spe, _ = shade_points(cs, scene, P, N, V, mat, sp, {"tolerance": tol})
    L = (dif + spe).sum(axis=1)
    Lr = np.array([r["L"] for r in refs])
    Er = np.array([r["E"] for r in refs])
    good = np.array([reference_converged(r) for r in refs])
    eL = np.abs(L - Lr) / np.maximum(Lr, 1e-3 * Lr.max())
    eE = np.abs(E - Er) / np.maximum(Er, 1e-3 * Er.max())
    return float(eL.max()), float(eE.max()), float(eL[good].max()) if good.any() else None


def grid_scale(Eref):
    """What the grid column's errors are relative to: each point's reference value, or 1 % of
    the grid's largest where darker."""
    return np.maximum(Eref, 0.01 * Eref.max())


def grid_error(scene, cs, grids, tol):
    worst = 0.0
    for pts, N, Eref, _ in grids:
        E, _, _, _ = shade_points(cs, scene, pts, np.tile(N, (len(pts), 1)),
                                  settings={"tolerance": tol}, want_radiance=False)
        worst = max(worst, float(np.max(np.abs(E - Eref) / grid_scale(Eref))))
    return worst


def timed_renders(scene, w, h, aa, tol, runs):
    times, res = {k: [] for k in STAGES}, None
    for _ in range(runs):
        res = render(scene, width=w, height=h, antialias=aa, tolerance=tol)
        for k in STAGES:
            times[k].append(res.report["time_s"].get(k, 0.0))
    return {k: float(np.median(v)) for k, v in times.items()}, res


def run_scene(path, args):
    scene = load_scene(path)
    name = os.path.splitext(os.path.basename(path))[0]
    t = time.perf_counter()
    pts = pick_points(scene, args.width, args.height, args.points)
    refs, ref_time = reference_points(path, scene, pts, args.out, args.rel_tol)
    grids = grid_references(path, scene, args.out, args.rel_tol)
    unsure = sum(not reference_converged(r) for r in refs)
    print(f"# {name}: {len(pts)} sample points ({unsure} with reference error > 1e-4, not in "
          f"pt_L*), reference {ref_time or 0:.1f} s, "
          f"grids: {', '.join(sorted({g[3] for g in grids})) or 'none'}", flush=True)
    cs = CScene(scene.patches)
    per_tol = {tol: point_errors(scene, cs, pts, refs, tol) + (grid_error(scene, cs, grids, tol)
                                                                if grids else None,)
               for tol in args.tolerances}
    rows = []
    for aa in args.antialias:
        hi = render(scene, width=args.width, height=args.height, antialias=aa,
                    tolerance=HIGH_TOL)
        for tol in args.tolerances:
            times, res = timed_renders(scene, args.width, args.height, aa, tol, args.runs)
            eL, eE, eL_good, eg = per_tol[tol]
            row = {"scene": name, "antialias": aa, "tolerance": tol, "time_s": times,
                   "img_rmse": image_rmse(res, hi), "pt_L": eL, "pt_E": eE, "pt_L_good": eL_good,
                   "grid": eg, "left_out": res.report.get("left_out", {})}
            rows.append(row)
            print(format_row(row), flush=True)
    cs.close()
    return rows, {"scene": name, "points": len(pts), "points_not_converged": unsure,
                  "reference_time_s": ref_time,
                  "bench_time_s": time.perf_counter() - t}


HEADER = ("scene           aa   tol    prep   vis    shade  comb   total | img_rmse  pt_L      "
          "pt_L*     pt_E      grid")


def _fmt(x):
    return "    -    " if x is None else f"{x:9.2e}"


def format_row(r):
    t = r["time_s"]
    return (f"{r['scene'][:15]:15s} {r['antialias']:2d} {r['tolerance']:6.0e} "
            + " ".join(f"{t[k]:6.3f}" for k in STAGES)
            + f" | {_fmt(r['img_rmse'])} {_fmt(r['pt_L'])} {_fmt(r['pt_L_good'])} "
              f"{_fmt(r['pt_E'])} {_fmt(r['grid'])}")


def markdown_table(rows):
    """The table as Markdown (for bench/README.md)."""
    out = ["| scene | aa | tol | prepare | visibility | shading | combine | total (s) | img_rmse "
           "| pt_L | pt_L* | pt_E | grid |", "|---" * 13 + "|"]
    for r in rows:
        t = r["time_s"]
        cells = [r["scene"], str(r["antialias"]), f"{r['tolerance']:.0e}"]
        cells += [f"{t[k]:.3f}" for k in STAGES]
        cells += [_fmt(r[k]).strip() for k in ("img_rmse", "pt_L", "pt_L_good", "pt_E", "grid")]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    titles = (("img_rmse", "image rel. RMSE vs tol 1e-6 render"),
              ("pt_L", "max rel. radiance error at points vs tests/reference"),
              ("grid", "max rel. lux error on grids vs reference grids"))
    for ax, (key, title) in zip(axes, titles):
        for scene in sorted({r["scene"] for r in rows}):
            for aa in sorted({r["antialias"] for r in rows}):
                sel = [r for r in rows if r["scene"] == scene and r["antialias"] == aa
                       and r[key] is not None and r[key] > 0]
                if sel:
                    ax.loglog([r["time_s"]["total"] for r in sel], [r[key] for r in sel],
                              "o-" if aa == 1 else "s--", label=f"{scene} aa{aa}")
        ax.set_xlabel("render time (s, median)")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("error")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="*", help="scene names or paths (default: all)")
    ap.add_argument("--width", type=int, default=96)
    ap.add_argument("--height", type=int, default=72)
    ap.add_argument("--tolerances", type=float, nargs="*", default=list(TOLERANCES))
    ap.add_argument("--antialias", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--points", type=int, default=100)
    ap.add_argument("--rel-tol", type=float, default=1e-4,
                    help="chord error of the reference's mesh, relative to each object's size")
    ap.add_argument("--out", default=_bench.OUT_DIR)
    ap.add_argument("--markdown", metavar="JSON",
                    help="print the table of an earlier run's JSON as Markdown and stop")
    args = ap.parse_args(argv)
    if args.markdown:
        with open(args.markdown) as f:
            print(markdown_table(json.load(f)["rows"]))
        return
    os.makedirs(args.out, exist_ok=True)
    paths = scene_paths()
    if args.scenes:
        paths = [p for p in paths if os.path.splitext(os.path.basename(p))[0] in args.scenes] + [
            s for s in args.scenes if s.endswith(".json")]
    print(HEADER)
    rows, meta = [], []
    for path in paths:
        r, m = run_scene(path, args)
        rows += r
        meta.append(m)
    out = {"columns": {
        "time_s": "median wall time of --runs renders, per stage and total",
        "img_rmse": f"relative RMSE over lit pixels vs the same render at tolerance {HIGH_TOL} "
                    f"(errors relative to at least {DIM} of the brightest pixel)",
        "pt_L": "max relative radiance error at sample points vs tests/reference (relative to "
                "at least 1e-3 of the largest)",
        "pt_L_good": "pt_L over the points whose reference error estimate (quadrature and "
                     "extrapolation to no lift over the mesh) is <= 1e-4 of their radiance",
        "pt_E": "max relative illuminance error at the sample points vs tests/reference",
        "grid": "max relative lux error on grids vs ../shared/reference (E_cylinder_lux or "
                "E_strip_lux by the scene's diffuse_model) or tests/reference"},
        "settings": {"width": args.width, "height": args.height, "runs": args.runs,
                     "points": args.points, "reference_rel_tol": args.rel_tol},
        "scenes": meta, "rows": rows}
    _bench.write_json(os.path.join(args.out, "error_vs_time.json"), out)
    plot(rows, os.path.join(args.out, "error_vs_time.png"))
    print(f"wrote {os.path.join(args.out, 'error_vs_time.json')} and error_vs_time.png")


if __name__ == "__main__":
    main()
