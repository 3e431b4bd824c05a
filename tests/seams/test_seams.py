"""Seams of a Bezier model: one bicubic patch cut into pieces by de Casteljau (exact), one piece's
parameters reversed, one cut again across the seam so that a side meets two others in part. The
joins are inside one polynomial surface, so every measure must be at round-off and every seam
G2, the seams must be found whatever the pieces' orientation, and the lengths must add up to the
side's length."""
import json

import numpy as np
import pytest

import _seam_panels as panels
from _seam_panels import whole_patch, write_bpt

from cylinderlight import bezier, cli, seams
from cylinderlight.scene import Scene


@pytest.fixture(scope="module")
def pieces_scene(tmp_path_factory):
    left, right = bezier.split_u(whole_patch(), 0.5)
    right = right[::-1]  # reversed u: the seam is its u1 side
    low, high = bezier.split_v(right, 0.4)
    path = str(tmp_path_factory.mktemp("pieces") / "pieces.bpt")
    write_bpt(path, [left, low, high])
    d = panels.scene_dict(path)
    d["objects"] = [{"bpt": path, "material": "paint", "name": "pieces"}]
    return Scene.from_dict(d), left


def test_found_seams_are_the_cuts(pieces_scene):
    scene, _ = pieces_scene
    found, tol = seams.find_seams(scene.patches)
    assert sorted((p, s, q, r) for p, s, q, r in found) == [
        (0, "u1", 1, "u1"), (0, "u1", 2, "u1"), (1, "v1", 2, "v0")]
    assert tol == pytest.approx(seams.MATCH_TOLERANCE * np.linalg.norm(np.subtract(
        *scene.patches.bounds())))


def test_joins_inside_one_surface_measure_at_round_off(pieces_scene):
    scene, left = pieces_scene
    report = seams.measure_seams(scene)
    edges = {tuple(e["faces"]): e for e in report["edges"]}
    assert sorted(edges) == [(0, 1), (0, 2), (1, 2)]
    for e in edges.values():
        assert e["class"] == "G2" and e["samples"] >= 8, e
        assert e["g0_break"] < 1e-11 and e["g1_kink_deg"] < 1e-9 and e["normal_jump_deg"] < 1e-9
        assert e["g2_jump"] < 1e-9  # analytic continuation: even the curvature is continuous
    # the two parts of the left piece's side add up to its length (32 samples: 1/32 each)
    full = seams.side_length(left, "u1")
    assert edges[(0, 1)]["length"] + edges[(0, 2)]["length"] == pytest.approx(full, rel=1 / 16)
    assert set(report["time_s"]) >= {"visibility", "fit", "find", "measure", "total"}


def test_command_writes_the_contract_and_the_overlay(tmp_path, capsys):
    src = tmp_path / "scene.json"
    d = panels.scene_dict(str(tmp_path / "p.bpt"))
    left, right = bezier.split_u(whole_patch(), 0.5)
    write_bpt(str(tmp_path / "p.bpt"), [left, right])
    d["objects"] = [{"bpt": "p.bpt", "material": "paint", "name": "halves"}]
    src.write_text(json.dumps(d))
    out, png, curves = tmp_path / "seams.json", tmp_path / "overlay.png", tmp_path / "c.json"
    assert cli.main(["seams", str(src), "-o", str(out), "--png", str(png), "--curves",
                     str(curves), "--g1-kink-deg", "1e-5"]) == 0
    report = json.loads(out.read_text())
    assert report["thresholds"]["g1_kink_deg"] == 1e-5
    (e,) = report["edges"]
    assert set(e) >= {"object", "faces", "length", "samples", "class", "g0_break",
                      "g1_kink_deg", "g2_jump", "normal_jump_deg", "worst"}
    assert e["object"] == "halves" and e["faces"] == [0, 1] and e["class"] == "G2"
    assert len(e["worst"]["point"]) == 3 and len(e["worst"]["pixel"]) == 2
    assert set(report["time_s"]) >= {"visibility", "fit", "find", "measure", "overlay",
                                     "curves", "total"}
    c = json.loads(curves.read_text())
    assert c["curves"] and c["axis_distance_max"] < c["axis_tolerance"] == 1e-6
    assert set(c["curves"][0]) >= {"rig", "row", "tube", "object", "face", "points"}
    assert {x["object"] for x in c["curves"]} == {"halves"}
    assert all(len(x["points"]) >= 2 and len(x["points"][0]) == 3 for x in c["curves"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "1 seams: 0 G0, 0 G1, 1 G2" in capsys.readouterr().out
    # bad input: a clear error naming the option
    assert cli.main(["seams", str(src), "-o", str(out), "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err


def test_compare_tells_edge_by_edge_what_got_better_and_worse():
    """Hand-made reports: a G1 seam made G2 is better, a G2 whose curvature jump grew by 50 % is
    worse, one within 1 % the same, an edge only after is new; worse ones first."""
    def edge(faces, cls, **m):
        e = {"object": "part", "faces": faces, "class": cls, "g0_break": 0.0,
             "g1_kink_deg": 0.0, "g2_jump": 0.0, "normal_jump_deg": 0.0}
        e.update(m)
        return e

    before = {"edges": [edge([0, 1], "G1", g1_kink_deg=3.0), edge([1, 2], "G2", g2_jump=0.2),
                        edge([2, 3], "G2", g2_jump=0.2)]}
    after = {"edges": [edge([0, 1], "G2", g2_jump=0.5), edge([1, 2], "G2", g2_jump=0.3),
                       edge([2, 3], "G2", g2_jump=0.201), edge([3, 4], "G0", g0_break=0.1)]}
    got = {tuple(c["faces"]): c["change"] for c in seams.compare(before, after)}
    assert got == {(0, 1): "better", (1, 2): "worse", (2, 3): "same", (3, 4): "new"}
    assert seams.compare(before, after)[0]["faces"] == [1, 2]
    assert all(c["change"] == "same" for c in seams.compare(after, after))
