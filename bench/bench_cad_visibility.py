"""Benchmark of the visibility pass on trimmed mechanical CAD parts against the teapot (issue 27):
hammer.iges, linkrods.step, pygeo_c172.step, shell1.brep and a bracket made in FreeCAD (a plate
with holes, a boss, fillets: tests/_cad_parts.py), each alone, seen from (1.2, -1.4, 0.9) model
diagonals from its centre with a 32-degree field of view (the issue's framing), and teapot_rows
at its own camera, all at 640 x 480, antialias 2, in the same run.

Per case: wall time on `--threads` threads and CPU time on one thread (medians of `--repeat`
runs), the samples on the part, and the 1-thread CPU time per sample on the part (the issue's
measure; the teapot scene's floor makes every one of its samples a sample on a surface). That
measure charges the part with the empty samples around it too (a thin part like the hammer covers
3 % of the image): so the frame with nothing in it is timed in the same run, and the time per
part sample is also given net of it. The pass's counts (cl_visibility_stats) tell where the work
goes: pieces (kept, dropped as wholly off their faces, met by a trim edge), line entries per
sub-scanline, clippings per hit and rounds per clipping, trim tests per hit and the edges each
visits, points found off their faces.

Targets: per part sample within 5x of the teapot's per sample; no part over 0.5 s (wall).

    .venv/bin/python bench/bench_cad_visibility.py [--repeat 5] [--threads 2]

Writes build/bench/cad_visibility.json. Another build can be timed the same way through
CYLINDERLIGHT_LIB=path/to/libcylinderlight.so (its counts read 0 if it has none).
"""
import os
import statistics

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path



from cylinderlight import camera, visibility  # noqa: E402
from cylinderlight.clscene import CScene  # noqa: E402
from cylinderlight.patchset import PatchSet  # noqa: E402
from cylinderlight.scene import load_scene  # noqa: E402

DATA = os.path.join(_bench.SHARED, "data")
PARTS = [("hammer", "occt/hammer.iges"), ("linkrods", "occt/linkrods.step"),
         ("pygeo_c172", "pygeo/pygeo_c172.step"), ("shell1", "occt/shell1.brep"),
         ("bracket", None)]
WIDTH, HEIGHT, AA = 640, 480, 2
RATIO_TARGET, WALL_TARGET = 5.0, 0.5


def issue_camera(ps):
    """The issue's view of a part: from (1.2, -1.4, 0.9) diagonals off its centre, 32 degrees."""
    lo, hi = ps.bounds()
    centre, size = 0.5 * (lo + hi), float(np.linalg.norm(hi - lo))
    eye = centre + size * np.array([1.2, -1.4, 0.9])
    return camera.camera_from_scene({"eye": eye.tolist(), "target": centre.tolist(),
                                     "fov_y_deg": 32, "width": WIDTH, "height": HEIGHT})


def empty_frame():
    """A scene and camera whose image holds no surface (a quad behind the eye)."""
    quad = np.ones((2, 2, 4))
    quad[..., :3] = [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]]]
    cam = camera.camera_from_scene({"eye": [0.5, 0.5, 1.0], "target": [0.5, 0.5, 2.0],
                                    "up": [0, 1, 0], "fov_y_deg": 32, "width": WIDTH,
                                    "height": HEIGHT})
    return PatchSet.from_patches([quad]), cam


def measure(ps, cam, threads, repeat):
    cs = CScene(ps)
    walls, cpus = [], []
    for _ in range(repeat):
        _, wall, _ = _bench.timed(lambda: visibility.trace(cs, cam, aa=AA, threads=threads))
        walls.append(wall)
        stats = {}
        hits, _, cpu = _bench.timed(lambda: visibility.trace(cs, cam, aa=AA, threads=1,
                                                             stats=stats))
        cpus.append(cpu)
    cs.close()
    on = int((hits["patch"] >= 0).sum())
    return {"patches": int(ps.n), "trimmed_faces": int(ps.nfaces),
            "trim_vertices": int(len(ps.loop_uv)), "wall_s": statistics.median(walls),
            "cpu_1thread_s": statistics.median(cpus), "samples": int(hits["patch"].size),
            "samples_on_part": on, "counts": stats}


def load_parts():
    from freecad_cylinderlight import convert

    import _cad_parts

    for name, rel in PARTS:
        if rel is None:
            ps, _ = convert.convert_shape(_cad_parts.bracket(), label=name)
        else:
            ps, _ = convert.convert_file(os.path.join(DATA, rel))
        yield name, ps


def main():
    rep, th = _bench.timing_args(__doc__)
    tea = load_scene(os.path.join(_bench.SCENES, "teapot_rows.json"))
    cases = [("teapot_rows", tea.patches,
              camera.camera_from_scene(dict(tea.camera, width=WIDTH, height=HEIGHT)))]
    cases += [(name, ps, issue_camera(ps)) for name, ps in load_parts()]
    cases.append(("empty frame", *empty_frame()))
    out = {"width": WIDTH, "height": HEIGHT, "aa": AA, "threads": th, "repeat": rep, "cases": {}}
    for name, ps, cam in cases:
        out["cases"][name] = measure(ps, cam, th, rep)
    empty = out["cases"]["empty frame"]["cpu_1thread_s"]
    tea_us = 1e6 * out["cases"]["teapot_rows"]["cpu_1thread_s"] / \
        out["cases"]["teapot_rows"]["samples_on_part"]
    print(f"visibility at {WIDTH}x{HEIGHT} aa {AA}, medians of {rep}: wall on {th} threads, "
          f"CPU on 1 thread; us per part sample (CPU), gross and net of the empty frame "
          f"({empty:.3f} s)")
    print(f"{'case':12s} {'patches':>7s} {'wall s':>7s} {'CPU s':>7s} {'on part':>8s} "
          f"{'us/smp':>7s} {'x tea':>6s} {'net us':>7s} {'x tea':>6s} {'pieces':>7s} "
          f"{'off':>5s} {'trim':>5s} {'ent/ln':>7s} {'clip/hit':>8s} {'rnd/clip':>8s} "
          f"{'trim/hit':>8s} {'edg/test':>8s} {'rej/hit':>7s}")
    met = True
    for name, r in out["cases"].items():
        if name == "empty frame":
            continue
        c, on = r["counts"], max(r["samples_on_part"], 1)
        us = 1e6 * r["cpu_1thread_s"] / on
        net = 1e6 * max(r["cpu_1thread_s"] - empty, 0.0) / on
        lines = r["samples"] / (WIDTH * AA)
        r.update(us_per_part_sample=us, us_per_part_sample_net=net, x_teapot=us / tea_us,
                 x_teapot_net=net / tea_us)
        if name != "teapot_rows":
            met &= r["x_teapot"] <= RATIO_TARGET and r["wall_s"] <= WALL_TARGET
        nz = lambda k: c.get(k, 0) / on  # noqa: E731
        print(f"{name:12s} {r['patches']:7d} {r['wall_s']:7.3f} {r['cpu_1thread_s']:7.3f} "
              f"{on:8d} {us:7.3f} {us / tea_us:6.2f} {net:7.3f} {net / tea_us:6.2f} "
              f"{c.get('pieces', 0):7d} {c.get('pieces_off_face', 0):5d} "
              f"{c.get('pieces_on_trim', 0):5d} {c.get('line_entries', 0) / lines:7.1f} "
              f"{nz('clips'):8.2f} {c.get('clip_rounds', 0) / max(c.get('clips', 0), 1):8.2f} "
              f"{nz('trim_tests'):8.3f} "
              f"{c.get('trim_edges', 0) / max(c.get('trim_tests', 0), 1):8.1f} "
              f"{nz('trim_rejects'):7.3f}")
    out["targets_met"] = bool(met)
    path = os.path.join(_bench.OUT_DIR, "cad_visibility.json")
    _bench.write_json(path, out)
    print(f"targets (each part within {RATIO_TARGET:g}x of the teapot per sample, gross, and "
          f"under {WALL_TARGET} s wall): {'met' if met else 'NOT met'}; figures in {path}")


if __name__ == "__main__":
    main()
