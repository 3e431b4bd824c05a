"""The command line never destroys its own inputs, never replaces what is not a file, and a failed
run leaves every output as it was (issue 25): the rules of cylinderlight.outputs, for every
subcommand and every output option."""
import json
import os
import shutil
import stat
import subprocess
import sys

import pytest

from _paths import DATA, ROOT
from cylinderlight import cli, imageio

TEAPOT = os.path.join(ROOT, "examples", "teapot")
BALL = os.path.join(DATA, "occt", "occt_Ball.step")


def run(*args, cwd=None, **kw):
    exe = os.path.join(os.path.dirname(sys.executable), "cylinderlight")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "cylinderlight.cli"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, cwd=cwd, timeout=600,
                          **kw)


def one_error_line(p, *words):
    assert p.returncode == 2, (p.returncode, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("cylinderlight: error:"), p.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


@pytest.fixture
def folder(tmp_path):
    """A small scene (32 x 24, no shadows) beside its model, s.json, in a folder of its own."""
    shutil.copy(os.path.join(TEAPOT, "teapot_freeglut.bpt"), tmp_path)
    d = json.load(open(os.path.join(TEAPOT, "teapot.json")))
    d["camera"].update(width=32, height=24)
    d["render"]["shadows"] = False
    (tmp_path / "s.json").write_text(json.dumps(d))
    return tmp_path


def make_non_files(folder):
    """dir, fifo, loop (a symlink to itself) and, as root, null: a device node like /dev/null;
    a pipe in its place otherwise."""
    (folder / "dir").mkdir()
    os.mkfifo(folder / "fifo")
    os.symlink("loop", folder / "loop")
    if os.geteuid() == 0:
        os.mknod(folder / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    else:
        os.mkfifo(folder / "null")


def snapshot(folder):
    return {p.name: (p.read_bytes() if p.is_file() and not p.is_symlink() else None)
            for p in folder.iterdir()}


# (subcommand arguments before the output options, the output options); {m} is the model
COMMANDS = {
    "render": (["render", "s.json"], ["-o", "--png", "--report"]),
    "grid": (["grid", "s.json"], ["-o", "--png"]),
    "place": (["place", "s.json", "--width", "32", "--height", "24"], ["-o", "--hitmap"]),
}
OTHER_NAMES = {"-o": "out.x", "--png": "out.png", "--report": "out.json", "--hitmap": "hits.png"}


def outputs(options, option, path):
    out = []
    for o in options:
        out += [o, path if o == option else OTHER_NAMES[o]]
    return out


@pytest.mark.parametrize("command,option", [(c, o) for c, (_, opts) in COMMANDS.items()
                                            for o in opts])
@pytest.mark.parametrize("target", ["s.json", "teapot_freeglut.bpt", "link", "null", "fifo",
                                    "dir", "", "loop"])
def test_no_output_may_be_an_input_or_not_a_regular_file(folder, command, option, target):
    """Each output option of each subcommand refuses, in one line naming the option and before
    any work: the scene, the model it reads (by name or through a symlink), a device node (a
    copy of /dev/null's: the real one, replaced by a file as root, breaks the machine), a pipe,
    a directory, an empty path and a symlink loop. Nothing in the folder changes."""
    make_non_files(folder)
    os.symlink("s.json", folder / "link")
    before = snapshot(folder)
    args, opts = COMMANDS[command]
    p = run(*args, *outputs(opts, option, target), cwd=folder)
    one_error_line(p, option)
    assert snapshot(folder) == before
    assert not (folder / "null").is_file() and not (folder / "fifo").is_file()


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_one_path_for_two_outputs_is_refused(folder, command):
    args, opts = COMMANDS[command]
    # not named .png: render's -o would be refused for that first (an EXR named as a PNG)
    p = run(*args, opts[0], "same.out", opts[1], "same.out", cwd=folder)
    one_error_line(p, opts[1], "also the output of " + opts[0])
    assert not (folder / "same.out").exists()


@pytest.mark.skipif(not os.path.exists(BALL), reason="needs ../shared/data")
@pytest.mark.parametrize("target", ["ball.step", "null", "fifo", "", "dir", "loop"])
def test_convert_refuses_its_model_and_non_files(tmp_path, target):
    shutil.copy(BALL, tmp_path / "ball.step")
    make_non_files(tmp_path)
    before = (tmp_path / "ball.step").read_bytes()
    p = run("convert", "ball.step", "-o", target, cwd=tmp_path)
    one_error_line(p, "-o")
    assert (tmp_path / "ball.step").read_bytes() == before


def test_grid_names_cannot_leave_the_output_folder(folder):
    """A grid named ../../../escaped (or ..) gets a picture inside the folder of --png."""
    d = json.loads((folder / "s.json").read_text())
    g = d["grids"][0]
    d["grids"] = [dict(g, nu=4, nv=4, name=n) for n in ("../../../escaped", "..", "a/b", "a_b")]
    (folder / "g.json").write_text(json.dumps(d))
    out = folder / "out"
    out.mkdir()
    p = run("grid", "g.json", "-o", "out/lux.json", "--png", "out/lux.png", cwd=folder)
    assert p.returncode == 0, p.stderr
    made = sorted(os.listdir(out))
    assert len(made) == 5 and all(m.startswith("lux") for m in made), made
    assert not any("escaped" in f for f in os.listdir(folder.parent)), "escaped the folder"


def test_a_failed_run_leaves_every_output_as_it_was(folder, monkeypatch, capsys):
    """The EXR is written, then the PNG fails: the run leaves neither (the old EXR stays as it
    was), and no temporary file."""
    (folder / "x.exr").write_bytes(b"old")
    monkeypatch.chdir(folder)

    def no_png(path, rgb):
        with imageio.atomic_path(path):
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(imageio, "write_png", no_png)
    before = snapshot(folder)
    assert cli.main(["render", "s.json", "-o", "x.exr", "--png", "x.png", "--report",
                     "r.json"]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert snapshot(folder) == before


def test_full_disk_during_the_exr_write_is_one_line_and_leaves_nothing(folder):
    """A file-size limit makes the EXR write fail as a full disk does (EFBIG instead of
    ENOSPC): one line, status 2, no file and no temporary left."""
    import resource
    import signal

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))

    before = snapshot(folder)
    p = run("render", "s.json", "-o", "x.exr", "--width", "64", "--height", "48", cwd=folder,
            preexec_fn=limit)
    one_error_line(p, "x.exr")
    assert snapshot(folder) == before


def test_a_symlink_loop_leaves_no_temporary(tmp_path):
    """The writer itself (the macro API's path) refuses a symlink loop without leaving its
    temporary file."""
    os.symlink("loop", tmp_path / "loop")
    with pytest.raises(OSError):
        imageio.write_json(str(tmp_path / "loop"), {"a": 1})
    assert os.listdir(tmp_path) == ["loop"]


def test_a_closed_stdout_does_not_fail_a_finished_render(folder):
    """`render ... | head -0`: the reader has gone when the run prints what it wrote; the run
    still succeeds (status 0) with its outputs in place and nothing on stderr."""
    r, w = os.pipe()
    os.close(r)
    p = subprocess.run([os.path.join(os.path.dirname(sys.executable), "cylinderlight"),
                        "render", "s.json", "-o", "x.exr", "--png", "x.png"], stdout=w,
                       stderr=subprocess.PIPE, text=True, cwd=folder, timeout=600)
    os.close(w)
    assert p.returncode == 0 and not p.stderr.strip(), (p.returncode, p.stderr)
    assert (folder / "x.exr").exists() and (folder / "x.png").exists()


@pytest.mark.parametrize("options,named", [(["-o", "x.png"], "-o x.png"),
                                           (["-o", "x.PNG", "--png", "y.png"], "-o x.PNG"),
                                           (["-o", "x.exr", "--png", "y.exr"], "--png y.exr")])
def test_an_image_named_for_the_other_kind_is_refused(folder, options, named):
    """`render -o x.png` wrote an OpenEXR file under a PNG's name, which picture viewers
    reject: refused before any work, in one line that names the option and says which option
    writes which kind. Nothing is written."""
    before = snapshot(folder)
    p = run("render", "s.json", *options, cwd=folder)
    one_error_line(p, named, "OpenEXR", "PNG")
    assert snapshot(folder) == before


def test_the_api_refuses_an_exr_named_png_before_writing(tmp_path):
    """The same rule where a macro saves a render (imageio.save_render): an EXR named .png
    is refused and no file is made; an EXR without an extension is the caller's choice."""
    import numpy as np

    from cylinderlight.outputs import OutputPathError
    channels = {c: np.full((2, 3), 0.5, np.float32) for c in "RGB"}
    with pytest.raises(OutputPathError, match="exr_path"):
        imageio.save_render(str(tmp_path / "x.png"), None, channels)
    assert os.listdir(tmp_path) == []
    imageio.save_render(str(tmp_path / "x"), None, channels)
    assert imageio.read_exr(str(tmp_path / "x"))["R"].shape == (2, 3)
