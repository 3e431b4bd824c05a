"""The command line's contract: error paths print one clear line and exit non-zero; outputs are
whole files with the documented layout."""
import json
import os
import subprocess
import sys

import pytest

from _paths import ROOT
EXAMPLE = os.path.join(ROOT, "examples", "teapot", "teapot.json")


def run(*args, cwd=None):
    exe = os.path.join(os.path.dirname(sys.executable), "cylinderlight")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "cylinderlight.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, cwd=cwd, timeout=600)


def one_error_line(p, *words):
    assert p.returncode != 0
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("cylinderlight: error:"), lines[0]
    for w in words:
        assert w in lines[0], (w, lines[0])


def write(tmp_path, d, name="s.json"):
    path = tmp_path / name
    path.write_text(json.dumps(d) if not isinstance(d, str) else d)
    return str(path)


def scene(**over):
    d = json.load(open(EXAMPLE))
    d["objects"][0]["bpt"] = os.path.join(ROOT, "examples", "teapot", "teapot_freeglut.bpt")
    d.update(over)
    return d


def test_progress_tells_the_time_left_once_it_can():
    """The progress line: nothing in a stage's first second, then the percentage, and the time
    left once a twentieth is done and two seconds have passed (elapsed (1 - f) / f)."""
    import io

    from cylinderlight.cli import Progress
    from cylinderlight.progress import time_left

    now = [100.0]
    out = io.StringIO()
    p = Progress(out, clock=lambda: now[0])
    for t, done in ((100.0, 0), (100.5, 1), (101.5, 2), (110.0, 25), (120.0, 50)):
        now[0] = t
        p("shading", done, 100)
    lines = out.getvalue().splitlines()
    assert lines == ["cylinderlight: shading   2.0%   ", "cylinderlight: shading  25.0%, about "
                     "30 s left   ", "cylinderlight: shading  50.0%, about 20 s left   "], lines
    assert time_left(10.0, 0.04) is None and time_left(1.0, 0.5) is None
    assert time_left(10.0, 1.0) is None and time_left(10.0, 0.25) == 30.0


def test_missing_scene_file(tmp_path):
    p = run("render", str(tmp_path / "nope.json"), "-o", str(tmp_path / "o.exr"))
    one_error_line(p, "not found", "nope.json")
    assert not (tmp_path / "o.exr").exists()


def test_malformed_json(tmp_path):
    p = run("render", write(tmp_path, '{"format": "cylinderlight-scene/1", '), "-o",
            str(tmp_path / "o.exr"))
    one_error_line(p, "not valid JSON", "line 1")


def test_unknown_top_level_key(tmp_path):
    p = run("render", write(tmp_path, scene(lamp=[])), "-o", str(tmp_path / "o.exr"))
    one_error_line(p, "unknown key 'lamp'")


def test_unknown_nested_key_is_named_with_its_path(tmp_path):
    d = scene()
    d["objects"][1]["colour"] = 1
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "o.exr"))
    one_error_line(p, "objects[1]", "colour")


def test_missing_model_file(tmp_path):
    d = scene()
    d["objects"][0]["bpt"] = "missing.bpt"
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "o.exr"))
    one_error_line(p, "objects[0].bpt", "missing.bpt")


@pytest.mark.parametrize("key,value,words", [
    ("render", {"tolerance": -1}, ["render.tolerance"]),
    ("render", {"antialias": 0}, ["render.antialias"]),
    ("render", {"coherence_cell": 0}, ["render.coherence_cell"]),
    ("format", "cylinderlight-scene/2", ["format"]),
    ("units", "inch", ["units"]),
])
def test_bad_values_are_named(tmp_path, key, value, words):
    p = run("render", write(tmp_path, scene(**{key: value})), "-o", str(tmp_path / "o.exr"))
    one_error_line(p, *words)


def test_bad_coherence_cell_option_is_named(tmp_path):
    p = run("render", write(tmp_path, scene()), "-o", str(tmp_path / "o.exr"),
            "--coherence-cell", "1000")
    one_error_line(p, "render.coherence_cell")


def test_render_larger_than_memory_is_refused_before_any_work(tmp_path):
    """16000 x 16000 samples (under the sample limit) need about 100 GiB: refused at once, naming
    the keys, instead of being killed by the system part way (FreeCAD with it)."""
    from cylinderlight import memory as R

    need = 16000 * 16000 * (R.BYTES_PER_SAMPLE + R.BYTES_PER_GROUP * 2)
    free = R.available_memory()
    if free is None or free >= need:
        pytest.skip(f"this machine has {free} bytes available, enough for the render")
    d = scene()
    d["render"]["antialias"] = 1
    p = run("render", write(tmp_path, d), "-o", str(tmp_path / "o.exr"), "--width", "16000",
            "--height", "16000")
    one_error_line(p, "16000 x 16000", "camera.width", "render.antialias", "GiB of memory")
    assert not (tmp_path / "o.exr").exists()


def test_grid_larger_than_memory_is_refused_before_any_work(tmp_path):
    """A grid of 100000 x 100000 points (the format's largest) needs about 1.4 TiB: refused at
    once, naming the grid's keys."""
    d = scene()
    d["grids"][0]["nu"] = d["grids"][0]["nv"] = 100000
    p = run("grid", write(tmp_path, d), "-o", str(tmp_path / "g.json"))
    one_error_line(p, "grids[0].nu", "100000 x 100000", "GiB of memory")
    assert not (tmp_path / "g.json").exists()


def test_placement_larger_than_memory_is_refused_before_any_work(tmp_path):
    """Placement's view at 16384 x 16384 pixels (the largest side) needs about 50 GiB."""
    from cylinderlight import memory as R, placement

    free = R.available_memory()
    if free is None or free >= 16384 ** 2 * placement.BYTES_PER_SAMPLE:
        pytest.skip(f"this machine has {free} bytes available, enough for the view")
    p = run("place", EXAMPLE, "-o", str(tmp_path / "p.json"), "--width", "16384", "--height",
            "16384")
    one_error_line(p, "16384 x 16384", "camera.width", "GiB of memory")
    assert not (tmp_path / "p.json").exists()


def test_memory_error_is_one_line_too(tmp_path, monkeypatch, capsys):
    """Should an allocation fail all the same (the estimate is an estimate), the command line
    says so in one line and exits with 2, as for any bad input."""
    from cylinderlight import cli, render as R

    def no_memory(*a, **k):
        raise MemoryError("Unable to allocate 9.5 GiB for an array with shape (1280, 960, 16)")

    monkeypatch.setattr(R, "render", no_memory)
    assert cli.main(["render", EXAMPLE, "-o", str(tmp_path / "o.exr")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert err == ["cylinderlight: error: Unable to allocate 9.5 GiB for an array with shape "
                   "(1280, 960, 16)"]
    assert not (tmp_path / "o.exr").exists()


def test_nan_in_scene_is_rejected(tmp_path):
    d = scene()
    d["camera"]["eye"] = [0.5, float("nan"), 1.0]  # json writes NaN, which Python's json reads
    p = run("render", write(tmp_path, json.dumps(d)), "-o", str(tmp_path / "o.exr"))
    one_error_line(p, "camera.eye", "finite")


def test_grid_without_grids_is_an_error(tmp_path):
    d = scene()
    del d["grids"]
    p = run("grid", write(tmp_path, d), "-o", str(tmp_path / "g.json"))
    one_error_line(p, "grids")


def test_render_writes_every_channel_and_report(tmp_path):
    from cylinderlight import imageio

    out, png, rep = tmp_path / "o.exr", tmp_path / "o.png", tmp_path / "r.json"
    p = run("render", EXAMPLE, "-o", str(out), "--png", str(png), "--report", str(rep),
            "--width", "64", "--height", "48", cwd=str(tmp_path))
    assert p.returncode == 0, p.stderr
    ch = imageio.read_exr(str(out))
    want = {"R", "G", "B", "diffuse.R", "diffuse.G", "diffuse.B", "specular.R", "specular.G",
            "specular.B", "illuminance.Y", "depth.Z", "normal.X", "normal.Y", "normal.Z",
            "patch.id", "uv.U", "uv.V"}
    assert want <= set(ch)
    assert ch["R"].shape == (48, 64)
    assert imageio.read_png(str(png)).shape == (48, 64, 3)
    r = json.loads(rep.read_text())
    assert r["counts"]["pixels"] == 64 * 48 and r["counts"]["samples"] == 64 * 48 * 4
    assert r["counts"]["tubes"] == 48 and r["counts"]["patches"] == 33
    for stage in ("visibility", "shading", "total"):
        assert r["time_s"][stage] >= 0
    assert "left_out" in r and r["settings"]["antialias"] == 2


def test_no_shadows_option_leaves_out_only_the_shadows(tmp_path):
    """--no-shadows: the report says so, no row is clipped, and every pixel gets at least the
    light it gets with shadows (within the tolerance), more where the teapot shades the floor."""
    from cylinderlight import imageio

    lux = {}
    for opt in ((), ("--no-shadows",)):
        out, rep = tmp_path / f"o{len(opt)}.exr", tmp_path / f"r{len(opt)}.json"
        p = run("render", EXAMPLE, "-o", str(out), "--report", str(rep), "--width", "64",
                "--height", "48", *opt, cwd=str(tmp_path))
        assert p.returncode == 0, p.stderr
        r = json.loads(rep.read_text())
        assert r["settings"]["shadows"] is (not opt)
        assert (r["shading_stats"]["shadow_lines"] == 0) is bool(opt)
        lux[bool(opt)] = imageio.read_exr(str(out))["illuminance.Y"].astype(float)
    lit = lux[False] > 0
    assert (lux[True][lit] >= lux[False][lit] * (1 - 2e-3)).all()
    assert (lux[True][lit] > 1.5 * lux[False][lit]).sum() > 20  # the teapot's shadow


def test_grid_output_layout(tmp_path):
    out = tmp_path / "g.json"
    p = run("grid", EXAMPLE, "-o", str(out))
    assert p.returncode == 0, p.stderr
    g = json.loads(out.read_text())["grids"][0]
    assert g["nu"] == 24 and g["nv"] == 24 and len(g["lux"]) == 24 and len(g["lux"][0]) == 24
    flat = [x for row in g["lux"] for x in row]
    assert abs(g["average"] - sum(flat) / len(flat)) < 1e-6 * g["average"]
    assert g["min"] == min(flat) and g["max"] == max(flat)
    assert abs(g["uniformity"] - g["min"] / g["average"]) < 1e-9
