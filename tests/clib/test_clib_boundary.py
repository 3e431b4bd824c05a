"""The boundary between the engine's Python and its C library: the library exports exactly the
functions its header marks CL_API, one module binds them, and every entry point answers bad
arguments and its workers' errors with a status and a message (cylinderlight.h's contract)."""
import os
import re
import subprocess

import numpy as np
import pytest

import _clib_calls
from _paths import ROOT
from cylinderlight import _clib

HEADER = os.path.join(ROOT, "core", "clib", "cylinderlight.h")
LIBDIR = os.path.join(ROOT, "core", "cylinderlight", "lib")


def header_api():
    """The names of the functions the header declares CL_API (parsed from its text)."""
    text = re.sub(r"/\*.*?\*/", " ", open(HEADER).read(), flags=re.S)
    text = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#"))
    decls = re.findall(r"\bCL_API\b([^;{]*?)\(", text)
    names = [re.findall(r"(\w+)\s*$", d)[0] for d in decls]
    assert len(names) == len(set(names)) and len(names) >= 12, names
    return set(names)


def exported(path):
    """The functions the shared library exports (nm -D --defined-only, type T)."""
    out = subprocess.run(["nm", "-D", "--defined-only", path], capture_output=True, text=True,
                         check=True).stdout
    return {line.split()[2] for line in out.splitlines() if len(line.split()) == 3
            and line.split()[1] == "T"}


@pytest.mark.parametrize("target,name", [("lib", "libcylinderlight.so"),
                                         ("lib-sanitize", "libcylinderlight-sanitize.so")])
def test_the_library_exports_exactly_the_header_api(target, name):
    subprocess.run(["make", "-s", "-C", ROOT, target], check=True)
    api = header_api()
    assert "cl_shade" in api and "cl_probe_line_visible" in api
    assert exported(os.path.join(LIBDIR, name)) == api


def python_files():
    for top in ("core", "freecad_cylinderlight", "tests", "bench", "tools"):
        for base, dirs, files in os.walk(os.path.join(ROOT, top)):
            dirs[:] = [d for d in dirs if not d.startswith(".")]
            for f in files:
                if f.endswith(".py"):
                    yield os.path.join(base, f)


def test_one_module_imports_ctypes():
    binding = os.path.join(ROOT, "core", "cylinderlight", "_clib.py")
    users = [os.path.relpath(p, ROOT) for p in python_files() if p != binding and re.search(
        r"^\s*(import ctypes|from ctypes)", open(p, encoding="utf-8").read(), re.M)]
    assert users == []


def test_every_entry_point_refuses_bad_arguments_with_a_message():
    covered = set(_clib_calls.check_all())
    assert covered == header_api() - {"cl_version", "cl_scene_release"}


def test_shade_reports_the_workers_error_with_its_point_rig_and_row():
    """A row seen through 400 slits has more visible intervals than a row holds: the status is
    the shadow stage's (CL_ERR_LIMIT), the message names one point, rig and row, and is the same
    whole message when two threads fail at once (the first error wins, atomically)."""
    cs = _clib_calls.slats_scene()
    rig = _clib_calls.rig_struct()
    assert len(_clib.row_visible(cs.handle, rig.struct, 0, [0, 0, 0], [0, 0, 1],
                                 max_iv=1000)) > 256
    rc, msg = _clib_calls.shade(cs, rig, 1, 1)[0]
    assert rc == _clib.CL_ERR_LIMIT, msg
    assert re.fullmatch(r"point 0, rig 0, row [01]: more than 256 visible intervals, or a line "
                        r"needing more sub-patches than the shadow stage examines "
                        r"\(error -4\)", msg), msg
    for _ in range(5):
        rc, msg = _clib_calls.shade(cs, rig, 600, 2)[0]
        assert rc == _clib.CL_ERR_LIMIT
        assert re.fullmatch(r"point \d+, rig 0, row [01]: more than 256 visible intervals, or a "
                            r"line needing more sub-patches than the shadow stage examines "
                            r"\(error -4\)", msg), msg
    cs.close()


def test_a_rig_without_tubes_gives_no_light_and_no_error():
    """A rig with no rows or no tubes emits nothing (the shadow stage used to refuse it, which
    cl_shade reported as too many visible intervals)."""
    cs = _clib_calls.slats_scene(3)
    for field in ("nrows", "ntubes"):
        rig = _clib_calls.rig_struct()
        setattr(rig.struct, field, 0)
        (rc, msg), E = _clib_calls.shade(cs, rig, 3, 1)
        assert rc == _clib.CL_OK, msg
        assert np.all(E == 0.0)
    cs.close()


def test_out_parameters_are_left_alone_on_an_error():
    """No value doubles as an error: a refused call writes nothing (the NaN of cl_row_illuminance
    and cl_row_specular is gone)."""
    rig = _clib_calls.rig_struct()
    out = np.full(1, 42.0)
    rc, msg = _clib.status("cl_row_specular", _clib.ref(rig.struct), 0, _clib.ptr(np.zeros(3)),
                           _clib.ptr(np.array([0.0, 0, 1])), _clib.ptr(np.zeros(3)), 10.0, 1,
                           None, 0, 1e-3, _clib.ptr(out))
    assert rc == _clib.CL_ERR_ARG and "mirror direction" in msg and out[0] == 42.0
    with pytest.raises(ValueError, match="mirror direction"):
        _clib.row_specular(rig.struct, 0, [0, 0, 0], [0, 0, 1], [0, 0, 0], 10.0)
