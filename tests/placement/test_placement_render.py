"""Lamp placement on the teapot (paper sec. 6.1): after placement the rendered specular channel
lights at least the fraction of the selected visible region that the counting predicts, and a rig
moved away from the proposal lights less. The measure is stated in tests/_placement_util.py:
a region pixel is lit when its specular luminance is at least 0.25 k0 L; the prediction is the
fraction of the region's samples whose ideal mirror ray meets a proposed tube."""
import json
import os

import numpy as np
import pytest

import _placement_util as util

from cylinderlight import placement
from cylinderlight.scene import load_scene
from _paths import SHARED

TEAPOT = os.path.join(SHARED, "scenes", "teapot_rows.json")
W, H = 96, 72


@pytest.fixture(scope="module")
def teapot():
    scene = load_scene(TEAPOT)
    return scene, placement.place(scene, width=W, height=H)


@pytest.fixture(scope="module")
def whole_view(teapot):
    """(lit, predicted, overlap) of the whole-view proposal (rendered once for the module)."""
    return util.measures(*teapot)


def test_whole_view_proposal_lights_what_the_count_predicts(teapot, whole_view):
    scene, prop = teapot
    assert prop.rigs and prop.figures["region_samples"] > 500
    # the region: every visible sample of the specular teapot, none of the diffuse floor
    teapot_patches = scene.patches.object_index == 0
    ids = prop.hits["patch"][prop.mask]
    assert teapot_patches[ids].all()
    assert prop.mask.sum() == (prop.hits["patch"] >= 0)[
        teapot_patches[np.maximum(prop.hits["patch"], 0)]].sum()
    lit, predicted, overlap = whole_view
    print(f"teapot, whole view: rendered lit {lit:.3f}, predicted {predicted:.3f}, "
          f"predicted samples lit {overlap:.3f}, rigs {prop.rigs}")
    assert predicted > 0.03
    assert lit >= predicted
    assert overlap >= 0.95
    # the fitted cells hold the chosen share of the rays that reach the grid
    hm = prop.hitmap
    assert hm.counts[prop.cells].sum() >= 0.5 * hm.ngrid


def test_moved_rig_lights_less(teapot, whole_view):
    scene, prop = teapot
    lit = whole_view[0]
    away = util.moved(prop.rigs, util.width_of(prop.rigs[0]))
    lit_away, pred_away, _ = util.measures(scene, prop, away)
    print(f"teapot, rig moved by its width: rendered lit {lit_away:.3f} (proposal {lit:.3f})")
    assert lit_away < 0.7 * lit and pred_away < prop.figures["predicted_lit_fraction"]


def test_region_of_pixels_reverse_question(teapot):
    """Where must the rig be for its reflection to cover this part of the body?"""
    scene, prop = teapot
    ys, xs = np.nonzero(prop.mask)
    x0, x1, y0, y1 = xs.min(), xs.max(), ys.min(), ys.max()
    rect = (x0 + 0.3 * (x1 - x0), y0 + 0.3 * (y1 - y0), x0 + 0.6 * (x1 - x0),
            y0 + 0.55 * (y1 - y0))
    part = placement.place(scene, pixels=rect, hits=prop.hits, coverage=0.9)
    sy, sx = np.nonzero(part.mask)
    assert (sx + 0.5 >= rect[0]).all() and (sx + 0.5 < rect[2]).all()
    assert (sy + 0.5 >= rect[1]).all() and (sy + 0.5 < rect[3]).all()
    assert part.mask.sum() < 0.5 * prop.mask.sum()
    lit, predicted, overlap = util.measures(scene, part)
    away = util.moved(part.rigs, util.width_of(part.rigs[0]))
    lit_away, _, _ = util.measures(scene, part, away)
    print(f"teapot, pixels {rect}: rendered lit {lit:.3f}, predicted {predicted:.3f}, "
          f"overlap {overlap:.3f}, moved {lit_away:.3f}; footprint "
          f"{part.figures['fraction_in_footprint']:.3f}")
    assert predicted > 0.03 and lit >= predicted and overlap >= 0.95
    assert lit_away < 0.7 * lit
    # with shadows (which the counting ignores, as the paper's does) the teapot hides little of
    # the ceiling from this part of its body
    lit_shadowed, _, _ = util.measures(scene, part, shadows=True)
    print(f"  with shadows: rendered lit {lit_shadowed:.3f}")
    assert lit_shadowed >= 0.9 * predicted


def test_place_command_writes_a_loadable_scene_and_a_hit_map(tmp_path):
    from cylinderlight import cli, imageio

    out, png = tmp_path / "placed.json", tmp_path / "hits.png"
    assert cli.main(["place", TEAPOT, "-o", str(out), "--hitmap", str(png), "--plane",
                     "ceiling:1.8", "--coverage", "0.7"]) == 0
    placed = load_scene(str(out))
    assert placed.patches.n == load_scene(TEAPOT).patches.n and placed.rigs
    lamps = json.load(open(out))["lamps"]
    assert all(abs(r["frame"]["origin"][2] - 1.8) < 1e-9 for r in lamps)
    img = imageio.read_png(str(png))
    assert img.ndim == 3 and min(img.shape[:2]) > 100


def test_cli_place_subcommand(tmp_path, capsys):
    from cylinderlight import cli, imageio

    out, png = tmp_path / "sub" / "placed.json", tmp_path / "hits.png"
    assert cli.main(["place", TEAPOT, "-o", str(out), "--hitmap", str(png)]) == 0
    assert "rig(s)" in capsys.readouterr().out
    placed = load_scene(str(out))
    assert placed.rigs and placed.patches.n == load_scene(TEAPOT).patches.n
    assert imageio.read_png(str(png)).shape[2] == 3
    missing = tmp_path / "none.json"
    assert cli.main(["place", str(missing), "-o", str(out)]) == 2
