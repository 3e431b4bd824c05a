"""Ctrl-C and errors while the C library works: nothing the C work reads may be freed before it
has stopped (issue 25: Ctrl-C during render or place segfaulted about 4 times in 10)."""
import os
import random
import signal
import subprocess
import sys
import threading
import time

import pytest

from _campaign import times
from cylinderlight import _clib

from _paths import ROOT
EXAMPLE = os.path.join(ROOT, "examples", "teapot", "teapot.json")


def _slow_call(progress, finished, seconds=0.6):
    """A call that runs `seconds` with the GIL released (sleep), then notes that it returned."""
    def call():
        progress.total = 1
        time.sleep(seconds)
        finished.append(time.monotonic())
        return 0
    return call


def _sigint_after(delay):
    threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT)).start()


def test_ctrl_c_returns_only_after_the_c_call_has():
    """A SIGINT while run_long waits: Cancelled is raised, and only once the call has returned
    (a join interrupted by KeyboardInterrupt on Python 3.11 reported the worker stopped while it
    ran, and the caller freed the scene under it)."""
    for _ in range(3):
        progress, finished = _clib.Progress(), []
        _sigint_after(0.15)
        with pytest.raises(_clib.Cancelled):
            _clib.run_long(_slow_call(progress, finished), progress, poll=0.05)
        assert finished, "run_long raised while the C call still ran"
        assert progress.cancel == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_failing_progress_callback_waits_for_the_c_call():
    """An exception from on_progress asks the library to stop, and is raised after it has."""
    progress, finished = _clib.Progress(), []

    def on_progress(done, total):
        raise RuntimeError("the progress bar is gone")

    with pytest.raises(RuntimeError, match="progress bar"):
        _clib.run_long(_slow_call(progress, finished), progress, on_progress, poll=0.05)
    assert finished and progress.cancel == 1


def test_cancel_event_from_another_thread():
    """cancel_event set (the GUI's Cancel) sets the library's cancel flag while it works."""
    progress, finished, event = _clib.Progress(), [], threading.Event()
    threading.Timer(0.1, event.set).start()
    assert _clib.run_long(_slow_call(progress, finished), progress, cancel_event=event,
                          poll=0.05) == 0
    assert finished and progress.cancel == 1


def _cli():
    exe = os.path.join(os.path.dirname(sys.executable), "cylinderlight")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "cylinderlight.cli"]


def _mapped(pid, name):
    """Whether the process has a library named `name` loaded."""
    try:
        with open(f"/proc/{pid}/maps") as f:
            return name in f.read()
    except OSError:
        return False


def _library_loaded(pid):
    return _mapped(pid, "libcylinderlight")


def _interrupt(args, rng, tmp_path, spread):
    """Start the command, wait until it has loaded the C library (its modules are imported and
    the C work begins), SIGINT it after a random delay up to `spread` seconds; (status, stderr)."""
    p = subprocess.Popen(_cli() + args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                         cwd=tmp_path, text=True)
    while p.poll() is None and not _library_loaded(p.pid):
        time.sleep(0.005)
    time.sleep(rng.uniform(0.0, spread))
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    return p.returncode, err


@pytest.mark.parametrize("command", ["render", "place"])
def test_ctrl_c_many_times_never_crashes(tmp_path, command):
    """SIGINT at random moments of the C work, 10 times per command (times CYLINDERLIGHT_FUZZ):
    every run ends with status 130 (or 0 if it finished first), never by a signal (the crash,
    -11 before the fix), and leaves no output."""
    rng = random.Random(25)
    out = str(tmp_path / ("out.exr" if command == "render" else "placed.json"))
    size, spread = (("160", "120"), 2.0) if command == "render" else (("1600", "1200"), 0.3)
    args = [command, EXAMPLE, "-o", out, "--width", size[0], "--height", size[1]]
    statuses = []
    for _ in range(times(10)):
        rc, err = _interrupt(args, rng, tmp_path, spread)
        statuses.append(rc)
        assert rc in (0, 130), (rc, err)
        if rc == 130:
            assert err.strip().endswith("cylinderlight: cancelled"), err
            assert not os.path.exists(out)
        elif os.path.exists(out):
            os.remove(out)
    assert statuses.count(130) >= len(statuses) // 2, statuses


def test_sigkill_never_leaves_a_partial_output(tmp_path):
    """SIGKILL at random moments of a render (640 x 480, 1.3 s, then 0.3 s of writing), most
    near its end where the outputs are written, 10 times (times CYLINDERLIGHT_FUZZ):
    each output is either absent or whole (an EXR OpenEXR reads, a PNG that decodes), never a
    partial file under its name; only temporaries (.tmp-*) may stay, which SIGKILL cannot
    clean."""
    from cylinderlight import imageio

    rng = random.Random(9)
    exr, png = tmp_path / "x.exr", tmp_path / "x.png"
    args = ["render", EXAMPLE, "-o", str(exr), "--png", str(png), "--width", "640",
            "--height", "480", "--antialias", "1", "--no-shadows"]
    for _ in range(times(10)):
        p = subprocess.Popen(_cli() + args, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, cwd=tmp_path)
        while p.poll() is None and not _library_loaded(p.pid):
            time.sleep(0.005)
        time.sleep(rng.uniform(0.8, 1.8))
        p.kill()
        p.wait(timeout=60)
        if exr.exists():
            assert set(imageio.read_exr(str(exr))) >= {"R", "G", "B", "illuminance.Y"}
        if png.exists():
            assert imageio.read_png(str(png)).shape == (480, 640, 3)
        for f in (exr, png):
            if f.exists():
                f.unlink()
        assert all(f.startswith(".tmp-") for f in os.listdir(tmp_path)), os.listdir(tmp_path)


def test_ctrl_c_while_the_modules_load(tmp_path):
    """SIGINT as soon as numpy's core library is mapped (the engine's modules are loading, before
    cli.main runs), 5 times: one line, status 130, no traceback (it was a traceback and a death
    by SIGINT)."""
    for _ in range(times(5)):
        p = subprocess.Popen(_cli() + ["render", EXAMPLE, "-o", str(tmp_path / "x.exr")],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        while p.poll() is None and not _mapped(p.pid, "_multiarray_umath"):
            time.sleep(0.001)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 130 and "Traceback" not in err, (p.returncode, err)
        assert err.strip().splitlines()[-1] == "cylinderlight: cancelled", err
