"""Optional outside check of the renderer's illuminance with Mitsuba 3 (issue #9).

Builds the same scene in Mitsuba 3 (``scalar_rgb`` variant, from PyPI: the optional extra
``pip install -e .[mitsuba]``) and measures the illuminance at the points of the scene's grids with
``irradiancemeter`` sensors on tiny disks, then compares with ``cylinderlight.render.
grid_illuminance`` (tolerances 1e-3 and 1e-5) and with ../shared/reference/<scene>_grids.json
(``E_cylinder_lux``). Mitsuba is never a dependency of the project: without it this script says how
to install it and exits 0.

The Mitsuba scene, built from the project's own loader (lengths in metres):
- each tube: a ``cylinder`` shape (the true cylinder of the rig's radius between the tube's end
  points) with an ``area`` emitter of radiance = the tube's luminance in cd/m^2, so that the
  measured E = int L cos dOmega is in lux. Mitsuba's cylinder is open (no end discs), which is what
  the scene format says a tube is: its lateral surface emits, the end caps do not (the renderer's
  "facing halves of the end circles" are part of the contour of that lateral surface in eq. (1),
  not emitting caps);
- ``quad`` objects: ``rectangle`` shapes mapped onto the parallelogram of their corners; ``box``
  objects: ``cube`` shapes scaled and translated; every object's ``transform`` and the units are
  applied as the loader does;
- every surface (tubes included) black diffuse: only DIRECT light, as the renderer computes;
- integrator ``path`` with ``max_depth`` 1: a sensor ray counts only the emitter it hits.
The irradiance meter samples cosine-weighted directions from its disk (radius 1e-4 m, facing the
grid's normal), so its mean is int L cos dOmega over the hemisphere, shadows included.

Differences from the renderer's model that the scene format accepts: Mitsuba's tubes emit on every
side and shadow each other, the format's rig emits only toward ``axis x across`` and neglects
mutual shadowing. The script refuses points on the far side of a rig's C-plane; for the shared
office the tubes cannot shadow each other as seen from the work plane (two tubes 0.1 m apart at the
same height, seen from 2 m below at slopes > 0.5, pass each other's rays 0.05 m away, more than
their diameter).

Error: one Mitsuba render accumulates in float32 (its spread stops falling beyond ~1e6 samples), so
each point is the float64 mean of independent renders of ``--spp`` samples with different seeds,
as many as a pilot of ``--pilot`` renders says reach the relative standard error ``--target`` (at
most ``--max-renders``); the standard error is reported per point.

Usage: .venv/bin/python bench/mitsuba_check.py [--all] [--points 40] [--target 0.002]
Writes build/bench/mitsuba_check.json.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import geometry, lamps
from cylinderlight.studies import grid_points
from cylinderlight.studies import grid_illuminance
from cylinderlight.scene import load_scene

SENSOR_RADIUS = 1e-4   # m: the illuminance varies by far less than 1e-6 over such a disk
INSTALL_HINT = ("mitsuba is not installed: this optional check needs the extra "
                "`.venv/bin/pip install -e .[mitsuba]` (or `.venv/bin/pip install mitsuba`)")


def _transform(mi, m):
    return mi.ScalarTransform4f(np.asarray(m, dtype=np.float64).tolist())


def _black():
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}}


def _object_matrix(scene, i, o):
    """The loader's object-to-world matrix (its transform, then units to metres)."""
    m = geometry.transform_matrix(o.get("transform", {}), f"objects[{i}].transform")
    return np.diag([scene.unit_m] * 3 + [1.0]) @ m


def _apply(m, p):
    return m[:3, :3] @ np.asarray(p, dtype=np.float64) + m[:3, 3]


def _quad_shape(mi, corners, where):
    """A rectangle shape ([-1,1]^2 in z=0) mapped onto the parallelogram p0 p1 p2 p3."""
    p0, p1, p2, p3 = corners
    e1, e2 = p1 - p0, p3 - p0
    n = np.cross(e1, e2)
    size = max(np.linalg.norm(e1), np.linalg.norm(e2))
    if np.linalg.norm(p2 - (p1 + p3 - p0)) > 1e-9 * size or not np.linalg.norm(n) > 0:
        raise ValueError(f"{where}: only planar parallelogram quads are supported here")
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = e1 / 2, e2 / 2, n / np.linalg.norm(n)
    m[:3, 3] = (p0 + p2) / 2
    return {"type": "rectangle", "to_world": _transform(mi, m), "bsdf": _black()}


def _box_shape(mi, lo, hi, m_obj):
    """A cube shape ([-1,1]^3) scaled to the box, then the object's transform."""
    m = np.diag(list((hi - lo) / 2) + [1.0])
    m[:3, 3] = (hi + lo) / 2
    return {"type": "cube", "to_world": _transform(mi, m_obj @ m), "bsdf": _black()}


def _sensor_disk(mi, k, p, n, spp):
    """Disk `k` of radius SENSOR_RADIUS at p facing n, carrying an irradiance meter."""
    t = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    t /= np.linalg.norm(t)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = SENSOR_RADIUS * t, SENSOR_RADIUS * np.cross(n, t), \
        SENSOR_RADIUS * n
    m[:3, 3] = p
    film = {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"},
            "pixel_format": "rgb"}
    return {"type": "disk", "to_world": _transform(mi, m), "bsdf": _black(),
            "sensor": {"type": "irradiancemeter", "id": f"meter{k}", "film": film,
                       "sampler": {"type": "independent", "sample_count": spp}}}


def mitsuba_scene(mi, scene, points, normals, spp):
    """The Mitsuba scene of `scene` (quads, boxes, tube rigs) with one irradiance meter per point,
    and the list of those meters in the order of the points."""
    d = {"type": "scene", "integrator": {"type": "path", "max_depth": 1}}
    for i, o in enumerate(scene.source.get("objects", [])):
        m = _object_matrix(scene, i, o)
        if "quad" in o:
            d[f"obj{i}"] = _quad_shape(mi, [_apply(m, p) for p in o["quad"]], f"objects[{i}]")
        elif "box" in o:
            d[f"obj{i}"] = _box_shape(mi, np.asarray(o["box"]["min"], dtype=np.float64),
                                      np.asarray(o["box"]["max"], dtype=np.float64), m)
        else:
            raise ValueError(f"objects[{i}]: only quad and box objects are supported here")
    for r, rig in enumerate(scene.rigs):
        if rig.kind != "tube":
            raise ValueError(f"lamps[{r}]: only kind 'tube' is supported here")
        side = (points - rig.origin) @ rig.normal
        if np.any(side <= 0):
            raise ValueError(f"lamps[{r}]: some points are on the far side of its C-plane "
                             "(the format's rig gives them nothing, Mitsuba's tubes would)")
        L = rig.luminance
        for t, (a, b) in enumerate(lamps.tubes(rig)):
            d[f"tube{r}_{t}"] = {
                "type": "cylinder", "p0": a.tolist(), "p1": b.tolist(), "radius": rig.radius,
                "bsdf": _black(),
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [L, L, L]}}}
    for k, (p, n) in enumerate(zip(points, normals)):
        d[f"sensor{k:05d}"] = _sensor_disk(mi, k, p, n, spp)
    msc = mi.load_dict(d, optimize=False)  # merging identical films would share one meter
    meters = [(np.array(list(s.bbox().center())), s.sensor()) for s in msc.shapes()
              if s.is_sensor()]
    order = []
    for p in points:
        dist = [np.linalg.norm(c - p) for c, _ in meters]
        if min(dist) > 2 * SENSOR_RADIUS:
            raise RuntimeError(f"no Mitsuba sensor found at {p}")
        order.append(meters[int(np.argmin(dist))][1])
    return msc, order


def measure(mi, msc, sensor, spp, target, pilot, max_renders, seed0):
    """Mean and standard error (lux) of `sensor` over independent renders of spp samples, and the
    number of renders. A pilot of `pilot` renders estimates their spread, which fixes the number of
    renders that reaches the relative standard error `target` (with a 25 % margin); stopping as soon
    as the running estimate falls below the target would bias both the mean and its error."""
    def run(k0, k1):
        return [float(np.asarray(mi.render(msc, sensor=sensor, spp=spp, seed=seed0 + k))[0, 0, 0])
                for k in range(k0, k1)]

    vals = run(0, pilot)
    mean, std = np.mean(vals), np.std(vals, ddof=1)
    if mean > 0:
        need = math.ceil(1.25 * (std / (target * mean)) ** 2)
        vals += run(pilot, min(max(need, pilot), max_renders))
    return float(np.mean(vals)), float(np.std(vals, ddof=1) / math.sqrt(len(vals))), len(vals)


def pick(nu, nv, count):
    """Grid indices (j, i) of about `count` points spread over the grid, edges included."""
    if count >= nu * nv:
        return [(j, i) for j in range(nv) for i in range(nu)]
    ni = max(2, min(nu, round(math.sqrt(count * nu / nv))))
    nj = max(1, min(nv, math.ceil(count / ni)))
    cols = sorted(set(np.rint(np.linspace(0, nu - 1, ni)).astype(int)))
    rows = sorted(set(np.rint(np.linspace(0, nv - 1, nj)).astype(int)))
    return [(int(j), int(i)) for j in rows for i in cols]


def _rel(a, b):
    return (a - b) / b


def _stats(x):
    a = np.abs(np.asarray(x))
    return {"max": float(a.max()), "median": float(np.median(a))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=os.path.join(_bench.SCENES, "office.json"))
    ap.add_argument("--reference", default=None,
                    help="reference grids JSON (default ../shared/reference/<scene>_grids.json)")
    ap.add_argument("--points", type=int, default=40, help="points per grid (spread over it)")
    ap.add_argument("--all", action="store_true", help="every point of every grid")
    ap.add_argument("--spp", type=int, default=65536, help="samples per Mitsuba render")
    ap.add_argument("--target", type=float, default=0.002,
                    help="relative standard error to reach per point")
    ap.add_argument("--seed", type=int, default=0, help="first seed of the renders")
    ap.add_argument("--pilot", type=int, default=16,
                    help="renders that estimate the spread before the count is fixed")
    ap.add_argument("--max-renders", type=int, default=400)
    ap.add_argument("--out", default=os.path.join(_bench.OUT_DIR, "mitsuba_check.json"))
    args = ap.parse_args(argv)

    try:
        import mitsuba as mi
    except ImportError:
        print(INSTALL_HINT)
        return 0
    mi.set_variant("scalar_rgb")

    t_start = time.time()
    scene = load_scene(args.scene)
    name = os.path.splitext(os.path.basename(args.scene))[0]
    ref_path = args.reference or os.path.join(_bench.SHARED, "reference", f"{name}_grids.json")
    ref = {}
    if os.path.isfile(ref_path):
        with open(ref_path) as f:
            ref = {g["name"]: np.asarray(g["E_cylinder_lux"]) for g in json.load(f)["grids"]}

    ours = {}
    ours_time = {}
    for tol in (1e-3, 1e-5):
        t = time.time()
        ours[tol] = {g["name"]: np.asarray(g["lux"])
                     for g in grid_illuminance(scene.overridden(tolerance=tol))["grids"]}
        ours_time[tol] = time.time() - t

    rows = []
    t_mi = time.time()
    for g in scene.grids:
        sel = pick(g["nu"], g["nv"], g["nu"] * g["nv"] if args.all else args.points)
        pts = grid_points(g).reshape(g["nv"], g["nu"], 3)
        points = np.array([pts[j, i] for j, i in sel])
        normals = np.tile(g["normal"], (len(points), 1))
        msc, meters = mitsuba_scene(mi, scene, points, normals, args.spp)
        for k, (j, i) in enumerate(sel):
            mean, err, n = measure(mi, msc, meters[k], args.spp, args.target, args.pilot,
                                   args.max_renders, seed0=args.seed + 100000 * k)
            row = {"grid": g["name"], "j": j, "i": i, "point_m": points[k].tolist(),
                   "mitsuba_lux": mean, "mitsuba_stderr_lux": err, "mitsuba_samples": n * args.spp,
                   "ours_1e-3_lux": float(ours[1e-3][g["name"]][j, i]),
                   "ours_1e-5_lux": float(ours[1e-5][g["name"]][j, i])}
            if g["name"] in ref:
                row["reference_lux"] = float(ref[g["name"]][j, i])
            rows.append(row)
    t_mi = time.time() - t_mi

    has_ref = all("reference_lux" in r for r in rows)
    print(f"{name}: Mitsuba {mi.__version__} scalar_rgb, {len(rows)} points, "
          f"{args.spp} samples per render")
    print(f"{'grid':>10} {'j':>3} {'i':>3} {'mitsuba lux':>19} {'ours 1e-3':>10} {'ours 1e-5':>10} "
          f"{'reference':>10} {'mi/o3-1':>8} {'mi/o5-1':>8} {'mi/ref-1':>8} {'|d|/err':>7}")
    for r in rows:
        m, e = r["mitsuba_lux"], r["mitsuba_stderr_lux"]
        refv = r.get("reference_lux", float("nan"))
        r["rel_diff_ours_1e-3"] = _rel(m, r["ours_1e-3_lux"])
        r["rel_diff_ours_1e-5"] = _rel(m, r["ours_1e-5_lux"])
        r["rel_diff_reference"] = _rel(m, refv)
        r["sigmas_from_ours_1e-5"] = abs(m - r["ours_1e-5_lux"]) / e
        print(f"{r['grid']:>10} {r['j']:3d} {r['i']:3d} {m:10.2f} +- {e:5.2f} "
              f"{r['ours_1e-3_lux']:10.2f} {r['ours_1e-5_lux']:10.2f} {refv:10.2f} "
              f"{r['rel_diff_ours_1e-3']:8.2e} {r['rel_diff_ours_1e-5']:8.2e} "
              f"{r['rel_diff_reference']:8.2e} {r['sigmas_from_ours_1e-5']:7.2f}")
    summary = {
        "rel_stderr_mitsuba": _stats([r["mitsuba_stderr_lux"] / r["mitsuba_lux"] for r in rows]),
        "rel_diff_ours_1e-3": _stats([r["rel_diff_ours_1e-3"] for r in rows]),
        "rel_diff_ours_1e-5": _stats([r["rel_diff_ours_1e-5"] for r in rows]),
        "sigmas_from_ours_1e-5": _stats([r["sigmas_from_ours_1e-5"] for r in rows]),
    }
    # a bias common to all points: the mean signed difference and its standard error (the points'
    # Mitsuba errors are independent)
    rel_err = np.array([r["mitsuba_stderr_lux"] / r["ours_1e-5_lux"] for r in rows])
    summary["mean_signed_rel_diff_ours_1e-5"] = float(np.mean(
        [r["rel_diff_ours_1e-5"] for r in rows]))
    summary["stderr_of_mean_signed_rel_diff"] = float(np.sqrt(np.sum(rel_err ** 2)) / len(rows))
    if has_ref:
        summary["rel_diff_reference"] = _stats([r["rel_diff_reference"] for r in rows])
        summary["rel_diff_ours_1e-5_vs_reference"] = _stats(
            [_rel(r["ours_1e-5_lux"], r["reference_lux"]) for r in rows])
    for key, s in summary.items():
        if isinstance(s, dict):
            print(f"{key:>32}: max {s['max']:.3e}  median {s['median']:.3e}")
        else:
            print(f"{key:>32}: {s:+.3e}")
    total = time.time() - t_start
    print(f"time: ours {ours_time[1e-3]:.2f} s (1e-3), {ours_time[1e-5]:.2f} s (1e-5); "
          f"Mitsuba {t_mi:.1f} s; total {total:.1f} s")

    _bench.write_json(args.out, {
        "scene": args.scene, "reference": ref_path if has_ref else None,
        "mitsuba": mi.__version__, "variant": "scalar_rgb",
        "spp_per_render": args.spp, "target_rel_stderr": args.target,
        "sensor_radius_m": SENSOR_RADIUS, "end_caps": "none (open cylinders)",
        "time_s": {"ours_1e-3": ours_time[1e-3], "ours_1e-5": ours_time[1e-5],
                   "mitsuba": t_mi, "total": total},
        "summary": summary, "points": rows})
    print(f"wrote {os.path.relpath(args.out, _bench.ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
