"""Hostile and careless input (issue 25's campaign): every case is refused before any work in one
line `cylinderlight: error: ...` (status 2) that names the key or the option, never a traceback, a
hang or a silently wrong result."""
import json
import os
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = os.path.join(ROOT, "examples", "teapot", "teapot.json")
MODEL = os.path.join(ROOT, "examples", "teapot", "teapot_freeglut.bpt")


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
