"""Property-based tests of the scene loader and the command line's options (hypothesis): whatever
value a scene key or an option gets, the answer is a Scene or one SceneError line naming the
key, and an option is accepted exactly when the same value in the scene file is (issue 25)."""
import argparse
import contextlib
import copy
import io
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _campaign import HYPOTHESIS, times
from cylinderlight import cli
from cylinderlight.scene import Scene, SceneError

BASE = {
    "format": "cylinderlight-scene/1", "units": "m", "description": "property test",
    "camera": {"eye": [0.5, -3, 2], "target": [0, 0, 0.3], "up": [0, 0, 1], "fov_y_deg": 40,
               "width": 32, "height": 24},
    "materials": {"paint": {"diffuse": [0.1, 0.1, 0.2], "specular": 0.05, "exponent": 200},
                  "floor": {"diffuse": 0.5}},
    "objects": [{"box": {"min": [-0.3, -0.3, 0], "max": [0.3, 0.3, 0.6]}, "material": "paint",
                 "transform": {"scale": 1.0, "rotate_deg": [0, 0, 10], "translate": [0, 0, 0]}},
                {"quad": [[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]],
                 "material": "floor", "name": "floor"}],
    "lamps": [{"frame": {"origin": [-1, 1, 2.5], "axis": [1, 0, 0], "across": [0, -1, 0]},
               "rows": 4, "row_pitch": 0.2, "tubes_per_row": 2, "tube_length": 0.8,
               "tube_gap": 0.1, "diameter": 0.026, "luminance": 1e4},
              {"fit": "tunnel", "stripes": 12, "direction_deg": 30, "targets": [0],
               "coverage": 0.95, "diameter": 0.01, "luminance": 1e4, "kind": "tube",
               "name": "tunnel"}],
    "point_lights": [{"position": [0, 0, 2], "intensity": 100}],
    "grids": [{"name": "floor", "origin": [-1, -1, 0], "u": [2, 0, 0], "v": [0, 2, 0], "nu": 4,
               "nv": 4}],
    "render": {"antialias": 2, "shadows": True, "specular": True, "tolerance": 1e-3,
               "coherence_cell": 32},
}


def paths(node, prefix=()):
    """Every key path of a JSON tree (the inner nodes too)."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += paths(v, prefix + (i,))
    return out


PATHS = paths(BASE)
NUMBERS = st.one_of(st.integers(-10 ** 20, 10 ** 20), st.floats(allow_nan=True,
                                                                 allow_infinity=True),
                    st.sampled_from([0, 1, -1, 1e-300, 1e308, 16384, 16385, 2 ** 31, 2 ** 63]))
JSON = st.recursive(st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=8)),
                    lambda inner: st.one_of(st.lists(inner, max_size=5),
                                            st.dictionaries(st.text(max_size=6), inner,
                                                            max_size=4)),
                    max_leaves=12)


def loads_or_one_line(d):
    """Scene.from_dict(d), or None after a SceneError of one line; any other exception fails."""
    try:
        return Scene.from_dict(d, name="p.json")
    except SceneError as e:
        assert str(e) and "\n" not in str(e), repr(str(e))
        return None


@settings(max_examples=times(300), suppress_health_check=[HealthCheck.too_slow], **HYPOTHESIS)
@given(st.sampled_from(PATHS), JSON, st.booleans())
def test_any_value_at_any_key_is_a_scene_or_one_line(path, value, delete):
    """Replace (or delete) any key of a valid scene by any JSON value: a Scene or a SceneError,
    never a TypeError, KeyError, OverflowError or another traceback; a loaded scene's geometry
    is finite."""
    d = copy.deepcopy(BASE)
    node = d
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    s = loads_or_one_line(d)
    if s is not None:
        import numpy as np
        assert np.all(np.isfinite(s.patches.cp))
        assert all(math.isfinite(r.luminance) for r in s.rigs)


# the options that override a scene key: (subcommand, option attribute, key path, value type)
OPTIONS = [("render", "width", ("camera", "width"), int),
           ("render", "height", ("camera", "height"), int),
           ("render", "antialias", ("render", "antialias"), int),
           ("render", "coherence_cell", ("render", "coherence_cell"), int),
           ("render", "tolerance", ("render", "tolerance"), float),
           ("grid", "tolerance", ("render", "tolerance"), float)]
KEYS = {"width": "camera.width", "height": "camera.height", "antialias": "render.antialias",
        "coherence_cell": "render.coherence_cell", "tolerance": "render.tolerance"}


@pytest.mark.parametrize("command,name,path,kind", OPTIONS)
@settings(max_examples=times(150), **HYPOTHESIS)
@given(data=st.data())
def test_an_option_is_accepted_exactly_when_its_key_is(command, name, path, kind, data):
    """Any value argparse can hand over for an option: accepted by the command line's check
    exactly when the scene loader accepts it at the key; a refusal names the option and the
    key."""
    value = data.draw(st.integers(-10 ** 6, 10 ** 6) if kind is int else st.floats())
    d = copy.deepcopy(BASE)
    d[path[0]][path[1]] = value
    key_ok = loads_or_one_line(d) is not None
    try:
        cli._options(argparse.Namespace(**{name: value}), **{name: KEYS[name]})
        option_ok = True
    except SceneError as e:
        option_ok = False
        assert "--" + name.replace("_", "-") in str(e) and KEYS[name] in str(e), str(e)
    assert option_ok == key_ok, (value, option_ok, key_ok)


@settings(max_examples=times(200), **HYPOTHESIS)
@given(st.sampled_from(["--width", "--height", "--antialias", "--tolerance",
                        "--coherence-cell"]), st.text(max_size=12))
def test_any_option_text_gives_one_error_line(option, text):
    """Any text after an option of `render` (with a scene that is not there): one line
    `cylinderlight: error: ...` and status 2, never argparse's usage block or a traceback."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            status = cli.main(["render", "/nonexistent/s.json", "-o", "/nonexistent/x.exr",
                               option, text])
        except SystemExit as e:  # argparse's exit
            status = e.code
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    assert status == 2 and len(lines) == 1, (status, err.getvalue())
    assert lines[0].startswith("cylinderlight: error:")


@pytest.mark.parametrize("value", [1e308, -1e308, 1e200, [1e308, 1e308, 1e308],
                                   [1e308, -1e308, 0], [1e200, 1e200, 0]])
def test_huge_values_are_refused_before_they_overflow(value):
    """Every key set to a huge number or vector: refused (or loaded) without an overflow on the
    way (an up of 1e308 was called parallel to the view; a corner of 1e200 made inf patches
    before the bound caught them)."""
    import warnings

    for path in PATHS:
        d = copy.deepcopy(BASE)
        node = d
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            loads_or_one_line(d)
