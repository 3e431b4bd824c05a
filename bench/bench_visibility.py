"""Benchmark of the visibility pass alone (cl_visibility: scanline hidden-surface removal with
Bezier clipping): teapot_rows at 640x480 antialias 2 (target: < 0.5 s on 2 cores), its growth with
resolution (320x240 .. 1280x960) and with the number of patches (the teapot repeated 1, 4, 16, 64
times as translated copies, the camera framing them all, so the image stays the same size), and
shell1_lamps when FreeCAD can convert its model.

Each figure is the median of `--repeat` runs (wall time), with the process CPU time of the same
runs (the machine may be shared: CPU time over threads shows the work, wall time what a user waits).
The CPU time of the 1-thread run is the figure to compare variants by on a shared machine: other
users' load stretches wall time but hardly the work itself.

    .venv/bin/python bench/bench_visibility.py [--repeat 5] [--threads 2]

Writes build/bench/visibility.json.
"""
import os
import statistics

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import camera, visibility
from cylinderlight.clscene import CScene
from cylinderlight.patchset import PatchSet
from cylinderlight.scene import load_scene


def measure(cscene, cam, aa, threads, repeat):
    walls, cpus = [], []
    for _ in range(repeat):
        hits, wall, cpu = _bench.timed(lambda: visibility.trace(cscene, cam, aa=aa,
                                                                threads=threads))
        walls.append(wall)
        cpus.append(cpu)
    n = hits["patch"].size
    return {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus),
            "samples": n, "hit_fraction": float((hits["patch"] >= 0).mean()),
            "us_per_sample_cpu": 1e6 * statistics.median(cpus) / n}


def teapot_grid(base, k):
    """k x k copies of the scene's teapot (patches of object 0), 0.8 m apart, on a floor."""
    tea = [base.control_points(p) for p in range(base.n) if base.object_index[p] == 0]
    floor = [base.control_points(p) for p in range(base.n) if base.object_index[p] != 0]
    out = []
    for i in range(k):
        for j in range(k):
            off = np.array([0.8 * (i - (k - 1) / 2), 0.8 * (j - (k - 1) / 2), 0.0, 0.0])
            out += [cp + off * cp[..., 3:] for cp in tea]
    half = 0.8 * k / 2 + 0.5
    for cp in floor:
        cp = cp.copy()
        cp[..., :2] = np.sign(cp[..., :2]) * half * cp[..., 3:]
        out.append(cp)
    return PatchSet.from_patches(out), len(tea) * k * k


def main():
    rep, th = _bench.timing_args(__doc__)
    scene = load_scene(os.path.join(_bench.SCENES, "teapot_rows.json"))
    cs = CScene(scene.patches)
    cam_d = dict(scene.camera)
    out = {"threads": th, "repeat": rep}

    rows = []
    r = measure(cs, camera.camera_from_scene(cam_d), 2, th, rep)
    out["teapot_rows_640x480_aa2"] = r
    rows.append(("teapot_rows 640x480 aa2", r))
    out["teapot_rows_640x480_aa2_1thread"] = r1 = measure(
        cs, camera.camera_from_scene(cam_d), 2, 1, rep)
    rows.append(("teapot_rows 640x480 aa2, 1 thread", r1))

    out["resolution"] = []
    for w, h in ((320, 240), (640, 480), (960, 720), (1280, 960)):
        r = measure(cs, camera.camera_from_scene(dict(cam_d, width=w, height=h)), 1, th, rep)
        r.update(width=w, height=h)
        out["resolution"].append(r)
        rows.append((f"teapot_rows {w}x{h} aa1", r))

    out["patches"] = []
    for k in (1, 2, 4, 8):
        ps, n = teapot_grid(scene.patches, k)
        # frame the grid: the eye moves back along the view direction with the grid's size
        eye, target = np.asarray(cam_d["eye"]), np.asarray(cam_d["target"])
        cam = camera.camera_from_scene(dict(cam_d, eye=list(target + (eye - target) * k)))
        r = measure(CScene(ps), cam, 2, th, rep)
        r.update(teapots=k * k, patches=int(ps.n))
        out["patches"].append(r)
        rows.append((f"{k * k:2d} teapots ({ps.n} patches) 640x480 aa2", r))

    try:
        shell = load_scene(os.path.join(_bench.SCENES, "shell1_lamps.json"))
        r = measure(CScene(shell.patches), camera.camera_from_scene(shell.camera), 2, th, rep)
        r.update(patches=int(shell.patches.n))
        out["shell1_lamps_640x480_aa2"] = r
        rows.append((f"shell1_lamps ({shell.patches.n} patches) 640x480 aa2", r))
    except Exception as e:  # FreeCAD missing: the CAD model cannot be converted
        out["shell1_lamps_640x480_aa2"] = {"skipped": str(e)}
        print(f"shell1_lamps skipped: {e}")

    print(f"visibility alone, median of {rep}, {th} threads (CPU = all threads' time)")
    print(f"{'case':48s} {'wall s':>8s} {'CPU s':>8s} {'us/sample CPU':>14s}")
    for name, r in rows:
        print(f"{name:48s} {r['wall_s']:8.3f} {r['cpu_s']:8.3f} {r['us_per_sample_cpu']:14.3f}")
    target = out["teapot_rows_640x480_aa2"]["wall_s"]
    print(f"target teapot_rows 640x480 aa2 < 0.5 s: {target:.3f} s wall on {th} threads "
          f"({'met' if target < 0.5 else 'NOT met'}); 1 thread: {r1['cpu_s']:.3f} s CPU")
    path = os.path.join(_bench.OUT_DIR, "visibility.json")
    _bench.write_json(path, out)
    print("wrote", path)


if __name__ == "__main__":
    main()
