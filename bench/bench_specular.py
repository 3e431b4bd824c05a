"""Specular stage (paper sec. 6, eq. 7-10): error against run time for tolerances 1e-1 .. 1e-5, and the
time with and without the cone of eq. (10), on configurations sampled from the geometry of
teapot_rows (the Utah teapot's Bezier patches under its 12 x 4 tubes) and of shell1_lamps (a smooth
0.6 x 0.4 m cap where the shell sits, under its 12 long tubes), both with the scenes' n = 20000.

Timing runs in C (a small driver compiled here, looping over points and rows the way cl_shade does:
the cone test of eq. 10, then cl_row_specular), one thread. The error of each point's specular sum
over all rows is measured against tests/_specular_util.py (an independent area quadrature) on a
subset of the points. The projected time of the stage in a full render at 640 x 480, antialias 2,
on 2 cores assumes every sample is shiny (an upper bound).

Prints a table and writes build/bench/specular.json and build/bench/specular.png. Usage:
    .venv/bin/python bench/bench_specular.py [--points 20000] [--ref-points 40] [--seed 1]
"""
import argparse
import ctypes as C
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "core"))
sys.path.insert(0, os.path.join(ROOT, "tests"))

from cylinderlight import _clib, specular  # noqa: E402
from cylinderlight.lamps import rig_from_dict  # noqa: E402

import _specular_util as ref_util  # noqa: E402

SCENES = os.path.join(ROOT, "..", "shared", "scenes")
TOLS = [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5]
TARGET_RENDER_S = 3.0
SAMPLES_640_AA2 = 640 * 480 * 4

DRIVER_C = r"""
#include <time.h>
#include "specular.h"
/* The specular stage of cl_shade for npts points and every row of one rig: the cone test of
 * eq. (10) (if row_test), then cl_row_specular_ex. Writes each point's sum; returns seconds. */
double bench_run(const cl_rig *rig, long npts, const double *P, const double *N, const double *R,
                 double n, double tol, int flags, int row_test, double *out,
                 cl_specular_stats *st, long *visited)
{
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 0; k < npts; k++) {
        double s = 0.0;
        for (int row = 0; row < rig->nrows; row++) {
            if (row_test && cl_row_in_specular_cone(rig, row, P + 3 * k, R + 3 * k, n, tol) != 1)
                continue;
            (*visited)++;
            s += cl_row_specular_ex(rig, row, P + 3 * k, N + 3 * k, R + 3 * k, n, 1, NULL, 0,
                                    tol, flags, st);
        }
        out[k] = s;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    return (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
}
"""


def build_driver(outdir):
    libdir = os.path.join(ROOT, "core", "cylinderlight", "lib")
    src = os.path.join(outdir, "specular_driver.c")
    so = os.path.join(outdir, "specular_driver.so")
    with open(src, "w") as f:
        f.write(DRIVER_C)
    subprocess.run(["cc", "-std=c11", "-D_GNU_SOURCE", "-O2", "-fPIC", "-shared", "-I",
                    os.path.join(ROOT, "core",
                    "clib"), "-o", so, src, "-L", libdir, "-lcylinderlight",
                    "-Wl,-rpath," + libdir], check=True)
    _clib.lib()  # the same library, loaded first
    drv = C.CDLL(so)
    D = C.POINTER(C.c_double)
    drv.bench_run.restype = C.c_double
    drv.bench_run.argtypes = [C.POINTER(_clib.Rig), C.c_long, D, D, D, C.c_double, C.c_double,
                              C.c_int, C.c_int, D, C.POINTER(specular.SpecularStats),
                              C.POINTER(C.c_long)]
    return drv


# --- configurations ------------------------------------------------------------------------------
def bernstein(deg, t):
    return np.array([math.comb(deg, i) * t ** i * (1 - t) ** (deg - i) for i in range(deg + 1)])


def dbernstein(deg, t):
    if deg == 0:
        return np.zeros(1)
    b = bernstein(deg - 1, t)
    return deg * (np.concatenate([[0.0], b]) - np.concatenate([b, [0.0]]))


def read_bpt(path, scale):
    with open(path) as f:
        tok = f.read().split()
    k, patches = 1, []
    for _ in range(int(tok[0])):
        du, dv = int(tok[k]), int(tok[k + 1])
        k += 2
        m = (du + 1) * (dv + 1) * 3
        patches.append(np.array(tok[k:k + m], float).reshape(du + 1, dv + 1, 3) * scale)
        k += m
    return patches


def teapot_points(rng, count, eye):
    scene = json.load(open(os.path.join(SCENES, "teapot_rows.json")))
    obj = scene["objects"][0]
    patches = read_bpt(os.path.join(SCENES, obj["bpt"]), obj["transform"]["scale"])
    P, N = [], []
    while len(P) < count:
        cp = patches[rng.integers(len(patches))]
        u, v = rng.random(2)
        du, dv = cp.shape[0] - 1, cp.shape[1] - 1
        bu, bv = bernstein(du, u), bernstein(dv, v)
        p = np.einsum("i,j,ijk->k", bu, bv, cp)
        n = np.cross(np.einsum("i,j,ijk->k", dbernstein(du, u), bv, cp),
                     np.einsum("i,j,ijk->k", bu, dbernstein(dv, v), cp))
        if np.linalg.norm(n) < 1e-9:
            continue
        P.append(p)
        N.append(n / np.linalg.norm(n))
    return np.array(P), np.array(N)


def shell_points(rng, count, eye):
    """A smooth cap where shell1 sits (0.6 x 0.4 m, up to 0.2 m high), sampled uniformly."""
    th = np.arccos(rng.random(count))  # upper half of the ellipsoid
    ph = rng.random(count) * 2 * np.pi
    a = np.array([0.3, 0.2, 0.2])
    unit = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=1)
    P = unit * a + np.array([-0.01, -0.04, 0.1])
    N = unit / a
    return P, N / np.linalg.norm(N, axis=1)[:, None]


def configurations(name, count, rng):
    scene = json.load(open(os.path.join(SCENES, name + ".json")))
    eye = np.array(scene["camera"]["eye"], float)
    P, N = (teapot_points if name == "teapot_rows" else shell_points)(rng, count, eye)
    V = eye - P
    V /= np.linalg.norm(V, axis=1)[:, None]
    flip = np.einsum("ij,ij->i", N, V) < 0  # two-sided: the normal faces the viewer
    N[flip] *= -1
    R = 2 * np.einsum("ij,ij->i", N, V)[:, None] * N - V
    rig = rig_from_dict(scene["lamps"][0])
    n = scene["materials"]["paint"]["exponent"]
    return rig, np.ascontiguousarray(P), np.ascontiguousarray(N), np.ascontiguousarray(R), n


def reference_rows(rig):
    rows = []
    for off in rig.row_offsets:
        B = rig.origin + off * rig.across
        rows.append(ref_util.Row(B.tolist(), rig.axis.tolist(), rig.across.tolist(),
                                 ref_util.TUBE, rig.radius, rig.luminance,
                                 list(zip(rig.tube_x0.tolist(), rig.tube_x1.tolist()))))
    return rows


# --- the measurements ----------------------------------------------------------------------------
def run(drv, rig, P, N, R, n, tol, flags=specular.SPEC_ALL, row_test=True):
    out = np.zeros(len(P))
    st = specular.SpecularStats()
    visited = C.c_long(0)
    sec = drv.bench_run(C.byref(rig.struct), len(P), _clib.ptr(P), _clib.ptr(N), _clib.ptr(R),
                        n, tol, flags, 1 if row_test else 0, _clib.ptr(out), C.byref(st),
                        C.byref(visited))
    return sec, out, st.as_dict(), visited.value


def measure_scene(drv, name, npoints, nref, rng):
    rig, P, N, R, n = configurations(name, npoints, rng)
    # reference on a subset: half where the tight result is bright, half at random
    _, tight, _, _ = run(drv, rig, P, N, R, n, 1e-9)
    bright = np.flatnonzero(tight > 1e-3 * rig.luminance)
    pick = np.concatenate([rng.choice(bright, min(nref // 2, len(bright)), replace=False),
                           rng.choice(len(P), nref - min(nref // 2, len(bright)), replace=False)])
    rows = reference_rows(rig)
    t = time.perf_counter()
    refs = np.array([sum(ref_util.reference(row, P[k].tolist(), N[k].tolist(), R[k].tolist(), n)
                         for row in rows) for k in pick])
    ref_time = time.perf_counter() - t
    result = {"points": len(P), "exponent": n, "rows": rig.nrows, "tubes_per_row": rig.ntubes,
              "luminance": rig.luminance, "reference_points": len(pick),
              "reference_time_s": round(ref_time, 2), "tolerances": []}
    for tol in TOLS:
        sec, out, st, visited = run(drv, rig, P, N, R, n, tol)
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
    sec_cone, _, _, vis_cone = run(drv, rig, P, N, R, n, tol)
    sec_all, _, _, vis_all = run(drv, rig, P, N, R, n, tol, specular.SPEC_ALL | specular.SPEC_NO_CONE,
                                 row_test=False)
    result["cone_at_tol_1e-3"] = {
        "with_cone_s": sec_cone, "without_cone_s": sec_all, "speedup": sec_all / sec_cone,
        "rows_visited_per_point_with": vis_cone / len(P),
        "rows_visited_per_point_without": vis_all / len(P)}
    per_point = sec_cone / len(P)
    result["projected_render_stage_s"] = per_point * SAMPLES_640_AA2 / 2
    return result


def plot(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 5))
    for name, res in results.items():
        rows = res["tolerances"]
        t = [r["us_per_point"] for r in rows]
        ax.loglog(t, [max(r["max_rel_error_lit"], 1e-17) for r in rows], "-o",
                  label=f"{name}: max relative error (lit points)")
        ax.loglog(t, [r["tol"] for r in rows], ":", color=ax.lines[-1].get_color(),
                  label=f"{name}: tolerance asked")
    ax.set_xlabel("time per point, all rows (us, 1 thread)")
    ax.set_ylabel("relative error of the point's specular sum")
    ax.set_title(f"specular stage, n = {next(iter(results.values()))['exponent']:g}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--ref-points", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--outdir", default=os.path.join(ROOT, "build", "bench"))
    args = ap.parse_args(argv)
    os.makedirs(args.outdir, exist_ok=True)
    drv = build_driver(args.outdir)
    rng = np.random.default_rng(args.seed)
    results = {}
    for name in ("teapot_rows", "shell1_lamps"):
        res = results[name] = measure_scene(drv, name, args.points, args.ref_points, rng)
        print(f"\n{name}: {res['points']} points x {res['rows']} rows, n = {res['exponent']:g}, "
              f"reference on {res['reference_points']} points ({res['reference_time_s']} s)")
        print(f"{'tol':>8} {'us/point':>9} {'rows/pt':>8} {'max rel err':>12} {'median':>10} "
              f"{'max err/L':>10} {'err/budget':>10}  methods (arvo/asym/contour)")
        for r in res["tolerances"]:
            m = r["methods"]
            print(f"{r['tol']:8.0e} {r['us_per_point']:9.3f} {r['rows_visited_per_point']:8.3f} "
                  f"{r['max_rel_error_lit']:12.2e} {r['median_rel_error_lit']:10.2e} "
                  f"{r['max_abs_error_over_L']:10.2e} {r['max_error_over_budget']:10.3f}  "
                  f"{m['by_arvo']}/{m['by_asymptotic']}/{m['by_contour']}")
        c = res["cone_at_tol_1e-3"]
        print(f"cone of eq. (10) at tol 1e-3: {c['with_cone_s']:.4f} s with, "
              f"{c['without_cone_s']:.4f} s without (x{c['speedup']:.1f}; rows visited per point "
              f"{c['rows_visited_per_point_with']:.2f} vs {c['rows_visited_per_point_without']:.0f})")
        print(f"projected specular stage of a 640x480 aa2 render on 2 cores (every sample shiny): "
              f"{res['projected_render_stage_s']:.3f} s (target for the whole render: "
              f"{TARGET_RENDER_S} s)")
    out = {"target_render_s": TARGET_RENDER_S, "scenes": results,
           "library": _clib.lib().cl_version().decode()}
    with open(os.path.join(args.outdir, "specular.json"), "w") as f:
        json.dump(out, f, indent=1)
    plot(results, os.path.join(args.outdir, "specular.png"))
    print(f"\nwrote {os.path.join(args.outdir, 'specular.json')} and specular.png")


if __name__ == "__main__":
    main()
