"""Hostile and careless input (issue 25's campaign): every case is refused before any work in one
line `cylinderlight: error: ...` (status 2) that names the key or the option, never a traceback, a
hang or a silently wrong result."""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from _paths import ROOT
EXAMPLE = os.path.join(ROOT, "examples", "teapot", "teapot.json")
MODEL = os.path.join(ROOT, "examples", "teapot", "teapot_freeglut.bpt")
SHARED = os.path.join(os.path.dirname(ROOT), "shared", "scenes")


def run(*args, cwd=None, timeout=120):
    exe = os.path.join(os.path.dirname(sys.executable), "cylinderlight")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "cylinderlight.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


def one_error_line(p, *words):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("cylinderlight: error:"), lines[0]
    assert "Traceback" not in p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


def scene(**over):
    d = json.load(open(EXAMPLE))
    d["objects"][0]["bpt"] = MODEL
    d.update(over)
    return d


def write(tmp_path, d, name="s.json"):
    path = tmp_path / name
    if isinstance(d, bytes):
        path.write_bytes(d)
    else:
        path.write_text(d if isinstance(d, str) else json.dumps(d))
    return str(path)


# -- options: the same bounds as their scene keys ------------------------------------------------
@pytest.mark.parametrize("command,option,value,key", [
    ("render", "--tolerance", "1e-300", "render.tolerance"),
    ("render", "--tolerance", "nan", "render.tolerance"),
    ("render", "--width", "0", "camera.width"),
    ("render", "--height", "0", "camera.height"),
    ("render", "--width", "-5", "camera.width"),
    ("render", "--width", "16385", "camera.width"),
    ("render", "--antialias", "17", "render.antialias"),
    ("render", "--antialias", "0", "render.antialias"),
    ("render", "--coherence-cell", "0", "render.coherence_cell"),
    ("grid", "--tolerance", "0", "render.tolerance"),
    ("place", "--width", "0", "camera.width"),
    ("place", "--height", "99999", "camera.height"),
])
def test_options_are_held_to_their_keys_bounds(tmp_path, command, option, value, key):
    p = run(command, EXAMPLE, "-o", str(tmp_path / "out"), option, value)
    one_error_line(p, option, key)
    assert not os.listdir(tmp_path)


@pytest.mark.parametrize("args,words", [
    (["render", EXAMPLE, "-o", "x.exr", "--width", "abc"], ["--width", "abc"]),
    (["render", EXAMPLE, "-o", "x.exr", "--width", "16384", "--height", "16384",
      "--antialias", "16"], ["camera.width", "camera.height", "render.antialias", "2^28"]),
    (["render", EXAMPLE], ["-o/--output"]),
    (["frob"], ["frob"]),
    (["place", EXAMPLE, "-o", "p.json", "--threshold", "1.5"], ["--threshold"]),
    (["place", EXAMPLE, "-o", "p.json", "--plane", "wall:1e308"], ["--plane", "1e308"]),
    (["place", EXAMPLE, "-o", "p.json", "--plane", "ceiling:abc"], ["--plane", "abc"]),
    (["place", EXAMPLE, "-o", "p.json", "--plane", "0,0,1e308,0,0,1"], ["--plane"]),
    (["place", EXAMPLE, "-o", "p.json", "--plane", "0,0,2,0,0,x"], ["--plane", "nx,ny,nz"]),
    (["place", EXAMPLE, "-o", "p.json", "--cell", "nan"], ["--cell"]),
    (["place", EXAMPLE, "-o", "p.json", "--cell", "0"], ["--cell"]),
    (["place", EXAMPLE, "-o", "p.json", "--coverage", "nan"], ["--coverage"]),
    (["place", EXAMPLE, "-o", "p.json", "--threshold", "-3"], ["--threshold"]),
    (["place", EXAMPLE, "-o", "p.json", "--pixels", "0", "0", "nan", "5"], ["--pixels"]),
])
def test_option_errors_are_one_line(tmp_path, args, words):
    """argparse's usage block and the place options' conversion errors (could not convert string
    to float, cannot convert float NaN to integer, OverflowError in bincount) are one line
    naming the option."""
    p = run(*args, cwd=tmp_path)
    one_error_line(p, *words)
    assert not os.listdir(tmp_path)


# -- hangs: absurd work is refused before it starts ------------------------------------------------
def test_overlapping_rows_are_refused(tmp_path):
    """100000 rows 0.1 mm apart (tubes 26 mm thick inside each other) on a 32 x 24 image ran for
    hours; it is refused at once, naming the key."""
    d = scene()
    d["lamps"][0].update(rows=100000, row_pitch=1e-4)
    t = time.monotonic()
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "x.exr"), "--width", "32",
            "--height", "24")
    one_error_line(p, "lamps[0].row_pitch", "overlap")
    assert time.monotonic() - t < 30


def test_work_beyond_the_limit_is_refused_before_it_starts(tmp_path):
    """100000 rows (properly apart) at 640 x 480, antialias 2: 1.2e11 (sample, row) pairs, days
    of work; refused at once, naming the image's keys and the rows'."""
    d = scene()
    d["lamps"][0].update(rows=100000, row_pitch=0.03)
    t = time.monotonic()
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "x.exr"))
    one_error_line(p, "camera.width", "render.antialias", "lamps[0].rows", "pairs")
    assert time.monotonic() - t < 30


def test_slow_rigs_are_refused_with_the_estimate(tmp_path):
    """100000 rows properly apart on a 64 x 48 image: 1.2e9 (sample, row) pairs, hours on the 2
    cores (about 6 us of CPU per pair), shown with progress but not refused. It is refused at
    once with the estimate of the work (at least 123 s on 2 cores), naming the budget's key, its
    option and the rows' key."""
    d = scene()
    d["lamps"][0].update(rows=100000, row_pitch=0.03)
    d["render"]["threads"] = 2
    t = time.monotonic()
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "x.exr"), "--width", "64",
            "--height", "48")
    one_error_line(p, "render.max_work = 60 s", "--max-work", "lamps[0].rows", "at least 123 s",
                   "1.23e+09")
    assert time.monotonic() - t < 30
    assert not os.path.exists(tmp_path / "x.exr")


@pytest.mark.parametrize("command", ["render", "grid"])
def test_the_work_budget_is_the_users(tmp_path, command):
    """The budget is a key with an option: the small teapot (a 32 x 24 image, a 48 x 48 grid) is
    refused under a budget of a millisecond, and runs under the default one; the option goes
    through the key's bounds."""
    d = scene()
    d["camera"].update(width=32, height=24)
    d["grids"][0].update(nu=48, nv=48)
    path = write(tmp_path, d)
    out = str(tmp_path / "out")
    one_error_line(run(command, path, "-o", out, "--max-work", "0.001"), "render.max_work",
                   "--max-work", "(point, row) pairs")
    one_error_line(run(command, path, "-o", out, "--max-work", "0"), "--max-work",
                   "render.max_work")
    assert not os.path.exists(out)
    p = run(command, path, "-o", out, "--max-work", "1e9")
    assert p.returncode == 0 and os.path.exists(out), p.stderr


@pytest.mark.parametrize("path,size", [(EXAMPLE, (32, 24)),
                                       (os.path.join(SHARED, "office.json"), (320, 200))])
def test_the_work_estimate_is_a_floor(path, size):
    """The estimate (pairs x US_PER_PAIR of one core) is below the CPU time the render takes, so
    what it refuses would take longer still: teapot at 32 x 24 and office at 320 x 200 (its
    smooth walls make it the cheapest per pair of the shared scenes), in this process."""
    from cylinderlight import memory, render as rmod
    from cylinderlight.scene import load_scene

    s = load_scene(path)
    cpu = time.process_time()
    res = rmod.render(s, width=size[0], height=size[1])
    cpu = time.process_time() - cpu
    pairs = size[0] * size[1] * s.render["antialias"] ** 2 * sum(r.nrows for r in s.rigs)
    assert pairs * memory.US_PER_PAIR * 1e-6 < cpu
    # the report gives the estimate (on all cores) and the budget
    cores = os.cpu_count()
    assert res.report["work"] == {"estimate_s": round(pairs * memory.US_PER_PAIR * 1e-6 / cores, 3),
                                  "max_work": 60}


# -- scenes that gave tracebacks ---------------------------------------------------------------
@pytest.mark.parametrize("content,words", [
    ("[" * 100000, ["s.json", "nested too deeply"]),
    (bytes(range(256)) * 4, ["s.json", "JSON"]),
    (b'{"format": "\xc3\x28"}', ["s.json", "UTF-8, UTF-16 or UTF-32"]),
])
def test_unreadable_scenes_are_one_line(tmp_path, content, words):
    p = run("render", write(tmp_path, content), "-o", str(tmp_path / "x.exr"))
    one_error_line(p, *words)


def test_a_utf16_scene_is_read(tmp_path):
    """A scene saved as UTF-16 (PowerShell's `>`) is JSON all the same (RFC 8259 allows it)."""
    d = scene()
    d["camera"].update(width=16, height=12)
    d["render"]["shadows"] = False
    path = tmp_path / "s.json"
    path.write_text(json.dumps(d), encoding="utf-16")
    p = run("render", str(path), "-o", str(tmp_path / "x.exr"))
    assert p.returncode == 0, p.stderr


def test_an_endless_scene_is_refused(tmp_path):
    """/dev/zero as the scene: refused once past the size limit, not a MemoryError."""
    p = run("render", "/dev/zero", "-o", str(tmp_path / "x.exr"))
    one_error_line(p, "zero", "MiB")


@pytest.mark.parametrize("path,value,words", [
    (("units",), ["m"], ["units", "'m' or 'mm'"]),
    (("objects", 0, "material"), ["paint"], ["objects[0].material"]),
    (("camera", "eye"), [1e308, 0, 0], ["camera.eye", "1e+15 m"]),
    (("camera", "target"), [0, -1e300, 0], ["camera.target"]),
    (("lamps", 0, "luminance"), 1e308, ["lamps[0].luminance"]),
    (("lamps", 0, "frame", "origin"), [1e300, 0, 0], ["lamps[0]", "frame.origin"]),
    (("lamps", 0, "row_pitch"), 1e300, ["lamps[0]", "row_pitch"]),
    (("materials", "paint", "diffuse"), 1e308, ["materials.paint.diffuse", "[0, 1]"]),
    (("materials", "floor", "diffuse"), [0.5, 2, 0.5], ["materials.floor.diffuse"]),
    (("materials", "paint", "specular"), 1e308, ["materials.paint.specular"]),
    (("point_lights",), [{"position": [0, 0, 1], "intensity": 1e308}],
     ["point_lights[0].intensity"]),
    (("point_lights",), [{"position": [0, 0, 1e300], "intensity": 1}],
     ["point_lights[0].position"]),
    (("grids", 0, "origin"), [1e300, 0, 0], ["grids[0].origin"]),
    (("objects", 0, "transform"), {"scale": 1e300}, ["objects[0]", "transform"]),
])
def test_values_beyond_the_bounds_are_named(tmp_path, path, value, words):
    """Unhashable values (a traceback), values that made inf radiance in an EXR with exit 0 and
    coordinates that overflowed (camera.eye at 1e308 blamed camera.up): each refused, naming the
    key."""
    d = scene()
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "x.exr"))
    one_error_line(p, *words)
    assert not (tmp_path / "x.exr").exists()


def test_a_scene_too_far_from_the_origin_for_its_size_is_refused(tmp_path):
    """The teapot (0.5 m across) moved 1e14 m away: doubles there are 0.016 m apart, 3 % of its
    size (it lost its shape, or vanished, without a word); refused with the precision and the
    ratio of sizes. 1e11 m away (1.6e-5 m apart) it renders."""
    for far, ok in ((1e14, False), (1e11, True)):
        d = scene()
        d["objects"] = [dict(d["objects"][0], transform={"scale": 0.1,
                                                         "translate": [far, 0, 0]})]
        for k in ("eye", "target"):
            d["camera"][k][0] += far
        d["camera"].update(width=16, height=12)
        d["lamps"], d["grids"] = [], []
        d["point_lights"] = [{"position": [far, 0, 1.0], "intensity": 10.0}]
        p = run("render", write(tmp_path, d), "-o", str(tmp_path / "x.exr"))
        if ok:
            assert p.returncode == 0, p.stderr
            assert "warning" not in p.stderr
        else:
            one_error_line(p, "doubles are", "ratio of sizes", "render.tolerance")


def test_a_camera_that_sees_nothing_says_so(tmp_path):
    d = scene()
    d["camera"]["target"] = [0, 0, 10]
    d["camera"]["eye"] = [0, 0, 5]
    d["camera"]["up"] = [0, 1, 0]
    d["camera"].update(width=16, height=12)
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "x.exr"))
    assert p.returncode == 0
    assert "warning: no sample sees a surface" in p.stderr


def test_non_finite_output_is_refused(monkeypatch):
    """The last guard: were a value to overflow all the same, the render raises instead of
    returning inf radiance."""
    from cylinderlight import render as R
    from cylinderlight.scene import Scene, SceneError

    d = scene()
    d["camera"].update(width=8, height=6)
    d["render"].update(shadows=False, antialias=1)
    d["lamps"], d["grids"] = [], []
    d["point_lights"] = [{"position": [0, 0, 1.0], "intensity": 10.0}]
    s = Scene.from_dict(d)
    real = R.shade_samples

    def overflowing(*a, **kw):
        E, dif, spe, stats, counts = real(*a, **kw)
        return E, dif * np.inf, spe, stats, counts

    monkeypatch.setattr(R, "shade_samples", overflowing)
    with pytest.raises(SceneError, match="not finite"):
        R.render(s)
