"""Instructions of the shading stage (shade_chunk), counted by valgrind's callgrind.

shade_chunk is the C library's exact shading of a chunk of samples, with everything it calls (the
diffuse, specular and shadow terms); callgrind counts its instructions in one render of each scene
on 1 thread: the steady measure of the shading's cost where wall and CPU times on this 2-core
shared machine swing by 20-40 % from run to run (a build's count for one scene and size repeats
to within about 1e-6).

    .venv/bin/python bench/bench_instructions.py [--width W --height H] [--compare LIB]
        [--output OUT] [scene.json ...]

Each scene (default: the shared teapot_rows, shell1_lamps and office, and
bench/scenes/linkrods_rows.json) is copied with render.threads 1 and its model paths made
absolute, and rendered by `valgrind --tool=callgrind --toggle-collect=shade_chunk
.venv/bin/cylinderlight render` at a small size (SIZES: about a minute each under callgrind,
linkrods over two, most of it loading the CAD part; --width/--height for all scenes); the count
is the callgrind output's "summary:" line. The visibility pass, coherence's judging and the
combine are not counted.

--compare LIB also counts another build of the C library (a checkout with its
core/cylinderlight/lib/libcylinderlight.so built, or the .so itself; loaded through
CYLINDERLIGHT_LIB under this checkout's Python) on the same scenes, two callgrind runs at a time,
and prints both counts, their ratio this / other, and whether the two images are the same (every
channel bit for bit) or the largest relative difference of their illuminance at lit pixels: a
change of the shading's algorithm may move the image within the tolerance.

A checkout whose library is older than its C sources is refused (its count would not be of the
commit it is named by). Writes build/bench/instructions.json, with --compare
build/bench/instructions_compare.json.
Needs valgrind (a developer tool for this bench only, no dependency of the product).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight.imageio import read_exr

DEFAULT = [os.path.join(_bench.SCENES, n)
           for n in ("teapot_rows.json", "shell1_lamps.json", "office.json")] + [
    os.path.join(_bench.ROOT, "bench", "scenes", "linkrods_rows.json")]
# each scene's size: about a minute under callgrind; other scenes 64 x 48
SIZES = {"teapot_rows.json": (64, 48), "shell1_lamps.json": (48, 36), "office.json": (160, 100),
         "linkrods_rows.json": (64, 48)}
CLI = os.path.join(_bench.ROOT, ".venv", "bin", "cylinderlight")
JOBS = 2  # callgrind runs at a time: the machine's 2 cores


def build(lib):
    """(the .so, its name) of a build given as a checkout or a .so: a checkout by its commit
    (noting uncommitted changes to core/clib or the Makefile), else the .so's path."""
    if not os.path.isdir(lib):
        return os.path.abspath(lib), os.path.abspath(lib)
    so = os.path.join(os.path.abspath(lib), "core", "cylinderlight", "lib", "libcylinderlight.so")
    git = ["git", "-C", lib]
    try:
        name = subprocess.run(git + ["rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return so, so
    dirty = subprocess.run(git + ["status", "--porcelain", "--untracked-files=no", "--",
                                  "core/clib", "Makefile"], capture_output=True, text=True).stdout
    src = os.path.join(lib, "core", "clib")
    stale = os.path.isfile(so) and any(
        os.path.getmtime(os.path.join(src, f)) > os.path.getmtime(so) for f in os.listdir(src))
    if stale:  # the count would be of an older build than the commit names
        sys.exit(f"bench_instructions.py: {so} is older than {src}: run make lib there")
    return so, name + (" with uncommitted changes to core/clib or the Makefile"
                       if dirty.strip() else "")


def scene_copy(path, out):
    """The scene with render.threads 1 and its model paths absolute, written to out."""
    with open(path) as f:
        d = json.load(f)
    d.setdefault("render", {})["threads"] = 1
    for o in d.get("objects", []):
        for k in ("bpt", "cad"):  # the keys naming files (Scene.input_path)
            if k in o and not os.path.isabs(o[k]):
                o[k] = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(path)), o[k]))
    with open(out, "w") as f:
        json.dump(d, f)


def count(scene, width, height, lib, out):
    """Instructions in shade_chunk of one render of scene by the build lib under callgrind, the
    run's wall seconds, and the render's report; the image is out + ".exr"."""
    cmd = ["valgrind", "--tool=callgrind", "--toggle-collect=shade_chunk",
           f"--callgrind-out-file={out}", CLI, "render", scene, "-o", out + ".exr",
           "--report", out + ".report.json", "--width", str(width), "--height", str(height)]
    t = time.perf_counter()
    r = subprocess.run(cmd, env=dict(os.environ, CYLINDERLIGHT_LIB=lib), capture_output=True,
                       text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stderr[-2000:]}")
    with open(out) as f:
        n = next(int(ln.split()[1]) for ln in f if ln.startswith("summary:"))
    with open(out + ".report.json") as f:
        return n, wall, json.load(f)


def image_difference(a, b):
    """(same image, the largest relative difference of the illuminance at lit pixels: above 1e-3
    of b's brightest) of two EXR files."""
    ca, cb = read_exr(a), read_exr(b)
    same = ca.keys() == cb.keys() and all(np.array_equal(ca[k], cb[k], equal_nan=True)
                                          for k in ca)
    x, y = ca["illuminance.Y"].astype(float), cb["illuminance.Y"].astype(float)
    lit = np.isfinite(y) & (y > 1e-3 * np.nanmax(y))
    return same, float((np.abs(x - y)[lit] / y[lit]).max())


def measure(args, builds, tmp, pool):
    """The rows of the table: each scene's count by each build, the runs JOBS at a time."""
    jobs = []
    for i, path in enumerate(args.scenes):
        w, h = SIZES.get(os.path.basename(path), (64, 48))
        scene = os.path.join(tmp, f"{i}.json")
        scene_copy(path, scene)
        jobs.append((path, {key: pool.submit(count, scene, args.width or w, args.height or h, lib,
                                             os.path.join(tmp, f"{i}.{key}.out"))
                            for key, (lib, _) in builds.items()}))
    print(f"{'scene':<20} {'size':>9} {'build':<6} {'instructions':>16}   (in shade_chunk, "
          f"1 thread, callgrind)")
    rows = []
    for i, (path, runs) in enumerate(jobs):
        row = {"scene": os.path.basename(path)}
        for key, run in runs.items():
            n, wall, report = run.result()
            st = report["settings"]
            row.update(width=st["width"], height=st["height"], antialias=st["antialias"],
                       tolerance=st["tolerance"], shadows=st["shadows"])
            row[key] = {"instructions": n, "callgrind_wall_s": wall,
                        "shading_stats": report["shading_stats"]}
            print(f"{row['scene']:<20} {row['width']:>4}x{row['height']:<4} {key:<6} {n:>16,}")
        if "other" in runs:
            row["ratio"] = row["this"]["instructions"] / row["other"]["instructions"]
            row["same_image"], row["illuminance_rel_diff_max"] = image_difference(
                *(os.path.join(tmp, f"{i}.{key}.out.exr") for key in ("this", "other")))
            print(f"{'':<20} this / other: {row['ratio']:.3f}; " + (
                "the same image" if row["same_image"] else
                f"illuminance differs by at most {row['illuminance_rel_diff_max']:.2e}"))
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=DEFAULT)
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--compare", metavar="LIB",
                    help="another build of the C library (a checkout or its .so) to count")
    ap.add_argument("--output")
    args = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        sys.exit("bench_instructions.py: valgrind is not installed (e.g. apt-get install "
                 "valgrind); it counts the instructions, a tool for this bench only")
    builds = {"this": build(_bench.ROOT)}
    if args.compare:
        builds["other"] = build(args.compare)
        if not os.path.isfile(builds["other"][0]):
            sys.exit(f"bench_instructions.py: --compare: no library at {builds['other'][0]}")
    for key, (lib, name) in builds.items():
        print(f"{key}: {name} ({lib})")
    with tempfile.TemporaryDirectory() as tmp:
        pool = ThreadPoolExecutor(JOBS)
        try:
            rows = measure(args, builds, tmp, pool)
        finally:  # after a failed run, none started any more
            pool.shutdown(cancel_futures=True)
    out = args.output or os.path.join(
        _bench.OUT_DIR, "instructions_compare.json" if args.compare else "instructions.json")
    _bench.write_json(out, {"cpus": os.cpu_count(), "load_average": os.getloadavg(),
                            "counted": "callgrind --toggle-collect=shade_chunk, render.threads 1",
                            "builds": {key: {"build": name, "library": lib}
                                       for key, (lib, name) in builds.items()},
                            "renders": rows})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
