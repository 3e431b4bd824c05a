"""The macro API's errors (issue 25): the project's own exception types (ConvertError for what a
shape cannot give, SceneError for a setting), with a message naming the object and the face,
never FreeCAD's OCCError, FloatingPointError or ZeroDivisionError."""
import os

import pytest

FreeCAD = pytest.importorskip("FreeCAD")
import Part  # noqa: E402

from cylinderlight.scene import SceneError  # noqa: E402
from freecad_cylinderlight import api  # noqa: E402
from freecad_cylinderlight.convert import ConvertError  # noqa: E402

SMALL = {"width": 24, "height": 18, "shadows": False}


def degenerate_face():
    """A B-spline face whose poles lie on a line: no area."""
    s = Part.BSplineSurface()
    s.buildFromPolesMultsKnots([[FreeCAD.Vector(i, 0, 0) for _ in range(2)] for i in range(2)],
                               [2, 2], [2, 2], [0, 1], [0, 1], False, False, 1, 1)
    return Part.Face(s)


@pytest.mark.parametrize("make,words", [
    (lambda: Part.Shape(), ["Shape 0", "empty shape"]),
    (lambda: Part.makeCircle(10), ["Shape 0", "edge without faces"]),
    (lambda: Part.Wire([Part.makeLine((0, 0, 0), (10, 0, 0)),
                        Part.makeLine((10, 0, 0), (10, 10, 0))]), ["wire without faces"]),
    (lambda: Part.Vertex(0, 0, 0), ["vertex without faces"]),
    (lambda: Part.makeSphere(1e-9), ["Shape 0", "modelling precision"]),
    (degenerate_face, ["Shape 0", "face 0", "zero area"]),
])
def test_shapes_that_cannot_be_shown_are_named(make, words):
    with pytest.raises(ConvertError) as e:
        api.render(make(), settings=dict(SMALL))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


@pytest.mark.parametrize("settings,words", [
    ({"width": 0}, ["settings['width']", "camera.width"]),
    ({"height": -3}, ["settings['height']", "camera.height"]),
    ({"tolerance": float("nan")}, ["settings['tolerance']", "render.tolerance"]),
    ({"antialias": 17}, ["settings['antialias']", "render.antialias"]),
    ({"widht": 10}, ["widht"]),
])
def test_bad_settings_are_named(settings, words):
    with pytest.raises(SceneError) as e:
        api.render(Part.makeBox(10, 10, 10), settings=dict(SMALL, **settings))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_a_huge_box_renders():
    """The issue's Part.makeBox(1e9, 1e9, 1e9) (1000 km): renders, and some samples see it."""
    r = api.render(Part.makeBox(1e9, 1e9, 1e9), settings=dict(SMALL))
    assert (r.channels["patch.id"] >= 0).any()


@pytest.mark.parametrize("name,content,words", [
    ("missing.step", None, ["missing.step", "no such file"]),
    ("missing.FCStd", None, ["missing.FCStd", "no such file"]),
    ("garbage.step", b"this is not STEP\n", ["garbage.step"]),
    ("cut.step", b"ISO-10303-21;\nHEADER;\n", ["cut.step", "cut short"]),
    ("garbage.FCStd", b"not a zip", ["garbage.FCStd", "cannot open"]),
])
def test_model_files_that_cannot_be_read_are_named(tmp_path, name, content, words):
    """A file path given to the API: FreeCAD's own exceptions (OCCError from Part.read, its
    document errors) become ConvertError naming the file."""
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ConvertError) as e:
        api.render(str(path), settings=dict(SMALL))
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_a_result_is_saved_whole_or_not_at_all(tmp_path, monkeypatch):
    """Result.save writes the EXR, the PNG and the report together: when the PNG fails, no EXR
    is left either (and no temporary file)."""
    from cylinderlight import imageio

    r = api.render(Part.makeBox(10, 10, 10), settings=dict(SMALL))

    def no_png(path, rgb):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(imageio, "write_png", no_png)
    with pytest.raises(OSError):
        r.save(str(tmp_path / "r.exr"))
    assert os.listdir(tmp_path) == []


def test_a_result_named_png_is_refused_before_anything_is_written(tmp_path):
    """Result.save(path) writes the EXR at path and the PNG and report beside it: a path named
    .png (the PNG's own name, a file picture viewers would reject) is refused, naming the call,
    and nothing is written."""
    from cylinderlight.outputs import OutputPathError

    r = api.render(Part.makeBox(10, 10, 10), settings=dict(SMALL))
    with pytest.raises(OutputPathError, match=r"Result.save\(path\) .*x.png.*name it .exr"):
        r.save(str(tmp_path / "x.png"))
    assert os.listdir(tmp_path) == []
