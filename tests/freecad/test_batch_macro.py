"""The macro API's batch (freecad_cylinderlight.batch), headless: a document's parts go to Dask
worker processes as BREP files, a study's chosen faces only, and every part-view gets its picture;
a list of part entries runs the same as a jobs file."""
import json
import os

import pytest

FreeCAD = pytest.importorskip("FreeCAD")
pytest.importorskip("distributed")
import Part  # noqa: E402

import freecad_cylinderlight as cl  # noqa: E402
from _paths import SHARED  # noqa: E402
from cylinderlight import imageio  # noqa: E402
from freecad_cylinderlight import study as studymod  # noqa: E402

TINY = {"width": 32, "height": 24, "antialias": 1, "shadows": False}


@pytest.fixture
def doc():
    d = FreeCAD.newDocument("batch_test")
    yield d
    FreeCAD.closeDocument(d.Name)


def test_a_documents_parts_in_two_views(doc, tmp_path):
    doc.addObject("Part::Feature", "Ball").Shape = Part.makeSphere(10)
    box = doc.addObject("Part::Feature", "Block")
    box.Shape = Part.makeBox(10, 20, 5)
    study = studymod.make_study(doc)
    study.Objects = [(box, ["Face6"]), (doc.getObject("Ball"), [""])]  # the box's top face only
    summary = cl.batch(doc, str(tmp_path), defaults={"views": ["iso", "top"]}, **TINY)
    assert (summary["ok"], summary["failed"]) == (4, 0)
    rows = {(r["part"], r["view"]): r for r in summary["jobs"]}
    assert sorted(rows) == [("Ball", "iso"), ("Ball", "top"), ("Block", "iso"), ("Block", "top")]
    assert rows[("Block", "top")]["patches"] == 1  # the chosen face, not the box's six
    for r in rows.values():
        ch = imageio.read_exr(str(tmp_path / r["outputs"]["exr"]))
        assert (ch["patch.id"] >= 0).any()
    exported = Part.read(str(tmp_path / "parts" / "Block.brep"))
    assert len(exported.Faces) == 1 and abs(exported.Area - 200.0) < 1e-6


def test_a_list_of_parts_as_in_a_jobs_file(tmp_path):
    teapot = os.path.join(SHARED, "data", "teaset", "teapot_freeglut.bpt")
    summary = cl.batch([{"file": teapot, "units": "m", "views": ["front"]}], str(tmp_path),
                       **TINY)
    assert summary["ok"] == 1
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["jobs"][0]["part"] == "teapot_freeglut"
    with pytest.raises(ValueError, match="defaults are for"):
        cl.batch(str(tmp_path / "jobs.json"), str(tmp_path), defaults={"width": 8})
