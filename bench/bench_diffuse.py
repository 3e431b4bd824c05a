"""Benchmark of the diffuse term (cl_row_illuminance): time per (sample, tube) pair and the cost of
1, 12, 48 and 480 tubes per sample, for both diffuse models.

The samples are shaded by cl_shade on one thread without shadows or specular, so the time is the
per-point loop calling cl_row_illuminance once per row. Rows share work (the long lines' plane
normals, eq. (2), and for the cylinder its silhouette), so a row of many tubes costs less per tube
than many rows of one tube: the fit t = a * rows + b * tubes per sample separates the two.

    .venv/bin/python bench/bench_diffuse.py [--samples 4000]

Writes build/bench/diffuse.json.
"""
import argparse
import os
import time

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import _clib, lamps

# (name, rows, tubes per row): the paper's examples and a large ceiling
CONFIGS = [("1 tube", 1, 1), ("12 long tubes (car, 12 rows x 1)", 12, 1),
           ("48 tubes (office, 12 rows x 4)", 12, 4), ("48 tubes (48 rows x 1)", 48, 1),
           ("480 tubes (10 rows x 48)", 10, 48), ("480 tubes (40 rows x 12)", 40, 12),
           ("480 tubes (480 rows x 1)", 480, 1)]


def make_rig(rows, per_row):
    """Rows 0.15 m apart, tubes 1.2 m with 0.3 m gaps, at 2.75 m, emitting downward."""
    return lamps.Rig([0, 0, 2.75], [1, 0, 0], [0, -1, 0], np.arange(rows) * 0.15,
                     np.arange(per_row) * 1.5, np.arange(per_row) * 1.5 + 1.2, 0.013, 1e4)


def samples(rig, n, rng):
    """Receivers on the floor and the work plane under the rig, normals up or tilted."""
    x1 = rig.tube_x1[-1]
    y0 = -rig.row_offsets[-1]
    P = np.column_stack([rng.uniform(-0.5, x1 + 0.5, n), rng.uniform(y0 - 0.5, 0.5, n),
                         rng.choice([0.0, 0.75], n)])
    N = np.tile([0, 0, 1.0], (n, 1)) + rng.normal(scale=0.3, size=(n, 3))
    return P, N / np.linalg.norm(N, axis=1, keepdims=True)


def shade_time(rig, P, N, model, tol, repeat):
    """Best CPU time of cl_shade over the points (one thread, no shadows, no specular); CPU time,
    not wall time, so that other work on the machine does not count."""
    n = len(P)
    P, N = _clib.f64(P), _clib.f64(N)
    E = np.zeros(n)
    rigs = lamps.rig_array([rig])
    settings = _clib.ShadeSettings(shadows=0, specular=0, diffuse_model=model, threads=1, tol=tol)
    best = np.inf
    for _ in range(repeat):
        t = time.process_time()
        _clib.shade(None, rigs, 1, None, 0, P, N, None, None, None, settings, E)
        best = min(best, time.process_time() - t)
    return best, E


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=4000,
                    help="samples for 48 tubes (scaled inversely with the tube count)")
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    results = []
    print(f"cl_shade diffuse only, 1 thread, CPU time, tol {args.tol:g}, best of {args.repeat}")
    print(f"{'config':36s} {'model':9s} {'us/sample':>10s} {'ns/(sample,tube)':>17s} "
          f"{'ns/(sample,row)':>16s}")
    for name, rows, per_row in CONFIGS:
        rig = make_rig(rows, per_row)
        tubes = rows * per_row
        n = max(200, args.samples * 48 // tubes)
        P, N = samples(rig, n, rng)
        for model_name, model in (("cylinder", _clib.DIFFUSE_CYLINDER),
                                  ("strip", _clib.DIFFUSE_STRIP)):
            t, E = shade_time(rig, P, N, model, args.tol, args.repeat)
            per = t / n
            row = {"config": name, "rows": rows, "tubes_per_row": per_row, "tubes": tubes,
                   "model": model_name, "samples": n, "us_per_sample": per * 1e6,
                   "ns_per_sample_tube": per / tubes * 1e9, "ns_per_sample_row": per / rows * 1e9,
                   "mean_lux": float(E.mean())}
            results.append(row)
            print(f"{name:36s} {model_name:9s} {row['us_per_sample']:10.2f} "
                  f"{row['ns_per_sample_tube']:17.1f} {row['ns_per_sample_row']:16.1f}")
    fits = {}
    for model_name in ("cylinder", "strip"):
        rs = [r for r in results if r["model"] == model_name]
        A = np.array([[r["rows"], r["tubes"]] for r in rs], dtype=float)
        y = np.array([r["us_per_sample"] * 1e3 for r in rs])
        (per_row, per_tube), *_ = np.linalg.lstsq(A, y, rcond=None)
        fits[model_name] = {"ns_per_row": per_row, "ns_per_tube": per_tube}
        print(f"{model_name}: time per sample ~ {per_row:.0f} ns * rows + "
              f"{per_tube:.0f} ns * tubes")
    out = os.path.join(_bench.OUT_DIR, "diffuse.json")
    _bench.write_json(out, {"tol": args.tol, "results": results, "fit": fits,
                            "note": "cl_shade, 1 thread, CPU time, no shadows, no specular"})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
