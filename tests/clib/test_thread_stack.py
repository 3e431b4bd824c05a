"""The library does not depend on the stack of the thread that calls it: a FreeCAD macro's or an
add-on's Python thread, or a host whose default stack is smaller than the shading's deepest chain
(about 1 MB; 128 KB under musl, 512 KB for threads on macOS, or RLIMIT_STACK lowered), runs the
same work to the same results. The driver (tests/_small_stack_driver.py) runs under a stack limit
of 256 KB, where the library used to crash the process."""
import os
import resource
import subprocess
import sys

import numpy as np

from _paths import ROOT, TESTS
from cylinderlight import imageio

SMALL = 256 * 1024


def run_driver(tmp_path, name, limit):
    def small_stack():
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_STACK, (limit, resource.getrlimit(
                resource.RLIMIT_STACK)[1]))
    out = str(tmp_path / name)
    p = subprocess.run([sys.executable, os.path.join(TESTS, "_small_stack_driver.py"), out],
                       capture_output=True, text=True, timeout=600, preexec_fn=small_stack,
                       cwd=ROOT)
    return p, out


def test_a_small_caller_stack_gives_the_same_results(tmp_path):
    p, small = run_driver(tmp_path, "small.exr", SMALL)
    assert p.returncode == 0, (p.returncode, p.stderr[-3000:])
    assert "all results within their references" in p.stdout
    q, usual = run_driver(tmp_path, "usual.exr", None)
    assert q.returncode == 0, q.stderr[-3000:]
    a, b = imageio.read_exr(small), imageio.read_exr(usual)
    assert set(a) == set(b) and len(a) > 0
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
