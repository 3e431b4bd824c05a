"""Accuracy of the diffuse models against the true Lambertian cylinder.

The paper replaces a tube by the strip of width d through its axis rotated to face the point
(CL_DIFFUSE_STRIP); CL_DIFFUSE_CYLINDER integrates the exact outline of the visible part of the
cylinder (silhouette generators and end arcs). Both are compared with an independent high-order
quadrature over the cylinder's lateral surface (tests/reference/planar.py) for a T8 tube
(d = 26 mm, 1.2 m), against the distance D from the axis in diameters and
 - the view angle alpha between the axis and the direction from the tube's centre to the point
   (90 deg: beside the middle; small: nearly end-on), receiver facing the tube's centre;
 - the tilt of the receiver normal away from the tube (about the axis), point beside the middle
   (large tilts put part of the tube behind the tangent plane).

    .venv/bin/python bench/bench_diffuse_model.py

Prints a table, writes build/bench/diffuse_model.json and build/bench/diffuse_model.png.
"""
import os

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import lamps
from cylinderlight.illuminance import row_illuminance

from reference import planar as ref  # noqa: E402

R, LENGTH, LUM = 0.013, 1.2, 1e4
RATIOS = np.geomspace(0.6, 1000, 25)       # D / d
ALPHAS = [90, 60, 30, 10]                  # view angle from the axis (deg)
TILTS = [0, 45, 80, 88]                    # receiver tilt (deg)
AXIS = np.array([1.0, 0, 0])


def point(ratio, alpha_deg):
    """P at distance ratio * d from the axis, seen from the tube centre at alpha from the axis."""
    D = ratio * 2 * R
    a = np.radians(alpha_deg)
    along = D / np.tan(a) if alpha_deg < 90 else 0.0
    return np.array([LENGTH / 2 + along, 0.0, -D])


def errors(P, N):
    rig = lamps.Rig([0, 0, 0], AXIS, [0, -1, 0], [0.0], [0.0], [LENGTH], R, LUM)
    true, est = ref.cylinder_illuminance([0, 0, 0], AXIS, R, 0.0, LENGTH, P, N, LUM)
    strip = row_illuminance(rig, 0, P, N, "strip")
    cyl = row_illuminance(rig, 0, P, N, "cylinder")
    return true, est, strip / true - 1, cyl / true - 1


def main():
    rows = []
    for alpha in ALPHAS:
        for ratio in RATIOS:
            P = point(ratio, alpha)
            N = np.array([LENGTH / 2, 0, 0]) - P
            N /= np.linalg.norm(N)
            true, est, es, ec = errors(P, N)
            rows.append({"sweep": "alpha", "alpha_deg": alpha, "tilt_deg": 0, "D_over_d": ratio,
                         "E_true": true, "quadrature_error": est, "strip_rel_error": es,
                         "cylinder_rel_error": ec})
    for tilt in TILTS:
        for ratio in RATIOS:
            P = point(ratio, 90)
            t = np.radians(tilt)
            N = np.array([0, np.sin(t), np.cos(t)])  # up toward the tube, tilted about the axis
            true, est, es, ec = errors(P, N)
            rows.append({"sweep": "tilt", "alpha_deg": 90, "tilt_deg": tilt, "D_over_d": ratio,
                         "E_true": true, "quadrature_error": est, "strip_rel_error": es,
                         "cylinder_rel_error": ec})
    print("relative error of the strip model (paper) and the cylinder model vs the true cylinder")
    print(f"{'sweep':6s} {'alpha':>5s} {'tilt':>5s} {'D/d':>8s} {'E_true lx':>12s} "
          f"{'strip':>11s} {'cylinder':>11s}")
    for r in rows:
        if r["D_over_d"] in RATIOS[::4]:
            print(f"{r['sweep']:6s} {r['alpha_deg']:5.0f} {r['tilt_deg']:5.0f} "
                  f"{r['D_over_d']:8.2f} {r['E_true']:12.4g} {r['strip_rel_error']:11.3e} "
                  f"{r['cylinder_rel_error']:11.3e}")
    worst_cyl = max(abs(r["cylinder_rel_error"]) for r in rows)
    summary = {"max_abs_cylinder_rel_error": worst_cyl}
    for lim in (1e-2, 1e-3):
        far = [r["D_over_d"] for r in rows if abs(r["strip_rel_error"]) > lim]
        summary[f"strip_error_above_{lim:g}_up_to_D_over_d"] = max(far) if far else None
    print(f"cylinder model: max |relative error| {worst_cyl:.2e}")
    for k, v in summary.items():
        print(f"{k}: {v}")
    out_dir = _bench.OUT_DIR
    _bench.write_json(os.path.join(out_dir, "diffuse_model.json"),
                      {"tube": {"diameter": 2 * R, "length": LENGTH}, "rows": rows,
                       "summary": summary})
    plot(rows, os.path.join(out_dir, "diffuse_model.png"))
    print(f"wrote {os.path.join(out_dir, 'diffuse_model.json')} and diffuse_model.png")


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for ax, sweep, key, label in ((axes[0], "alpha", "alpha_deg", "view angle {} deg"),
                                  (axes[1], "tilt", "tilt_deg", "receiver tilt {} deg")):
        values = sorted({r[key] for r in rows if r["sweep"] == sweep}, reverse=sweep == "alpha")
        for v in values:
            sel = [r for r in rows if r["sweep"] == sweep and r[key] == v]
            x = [r["D_over_d"] for r in sel]
            ax.loglog(x, [max(abs(r["strip_rel_error"]), 1e-17) for r in sel], "-o", ms=3,
                      label="strip (paper), " + label.format(v))
            ax.loglog(x, [max(abs(r["cylinder_rel_error"]), 1e-17) for r in sel], ":", lw=1,
                      color=ax.lines[-1].get_color())
        ax.axhline(1e-3, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("distance from the axis / diameter")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("|relative error| vs true cylinder (dotted: cylinder model)")
    axes[0].set_title("receiver facing the tube centre")
    axes[1].set_title("beside the middle, normal tilted about the axis")
    fig.suptitle("T8 tube d = 26 mm, length 1.2 m: rotated strip (eq. (2)) vs exact cylinder")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
