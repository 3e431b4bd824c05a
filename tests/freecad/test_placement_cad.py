"""Lamp placement (paper sec. 6.1) on CAD geometry: shell1 (99 B-spline faces converted exactly by
FreeCAD) as the teapot in tests/placement/test_placement_render.py (the measure:
tests/_placement_util.py), and the workbench's "place lamps" body on a FreeCAD document."""
import os

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD")
import Part  # noqa: E402

import _placement_util as util  # noqa: E402
from cylinderlight import placement  # noqa: E402
from cylinderlight.scene import load_scene  # noqa: E402
from _paths import SHARED  # noqa: E402

SHELL1 = os.path.join(SHARED, "scenes", "shell1_lamps.json")
W, H = 128, 96


@pytest.fixture(scope="module")
def shell1():
    scene = load_scene(SHELL1)
    return scene, placement.place(scene, width=W, height=H)


def test_shell1_proposal_lights_what_the_count_predicts(shell1):
    scene, prop = shell1
    ids = prop.hits["patch"][prop.mask]
    assert (scene.patches.object_index[ids] == 0).all()  # the black paint, not the floor
    lit, predicted, overlap = util.measures(scene, prop)
    print(f"shell1: rendered lit {lit:.3f}, predicted {predicted:.3f}, overlap {overlap:.3f}, "
          f"footprint {prop.figures['fraction_in_footprint']:.3f}, rigs {prop.rigs}")
    assert predicted > 0.03 and lit >= predicted and overlap >= 0.95


def test_shell1_moved_rig_lights_less(shell1):
    scene, prop = shell1
    lit, _, _ = util.measures(scene, prop)
    lit_away, _, _ = util.measures(scene, prop, util.moved(prop.rigs,
                                                            util.width_of(prop.rigs[0])))
    print(f"shell1: moved by the rig's width: lit {lit_away:.3f} (proposal {lit:.3f})")
    assert lit_away < 0.7 * lit


def test_place_lamps_adds_rig_objects_matching_the_proposal():
    from freecad_cylinderlight.placement_command import place_lamps
    from freecad_cylinderlight.rig import make_rig, rig_dict
    from freecad_cylinderlight.study import find_studies

    doc = FreeCAD.newDocument("placement_test")
    try:
        body = doc.addObject("Part::Feature", "Body")
        body.Shape = Part.makeSphere(150.0, FreeCAD.Vector(0, 0, 200))
        old = make_rig(doc, "OldRig", placement=FreeCAD.Placement(
            FreeCAD.Vector(-800, 700, 1500), FreeCAD.Rotation(FreeCAD.Vector(1, 0, 0), 180)),
            Rows=8, RowPitch=180.0, TubeLength=1600.0)
        doc.recompute()
        cam = {"eye": [600, -900, 900], "target": [0, 0, 200], "up": [0, 0, 1],
               "fov_y_deg": 30, "width": 96, "height": 72}
        out = place_lamps(doc, camera=cam, options={"coverage": 0.8})
        rigs, prop = out["rigs"], out["proposal"]
        assert rigs and len(rigs) == len(prop.rigs)
        for obj, want in zip(rigs, prop.rigs_in_units(1e-3)):
            got = rig_dict(obj)
            for k in ("rows", "tubes_per_row"):
                assert got[k] == want[k]
            for k in ("row_pitch", "tube_length", "diameter", "luminance"):
                assert got[k] == pytest.approx(want[k], rel=1e-9)
            for k in ("origin", "axis", "across"):
                assert np.allclose(got["frame"][k], want["frame"][k], atol=1e-6)
            assert abs(got["frame"]["origin"][2] - 1500.0) < 1e-6  # on the old rig's ceiling
        study = find_studies(doc)[0]
        assert list(study.Rigs) == rigs and old not in study.Rigs
        assert os.path.isfile(out["hitmap"])
    finally:
        FreeCAD.closeDocument(doc.Name)
