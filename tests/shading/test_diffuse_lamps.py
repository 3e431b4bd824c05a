"""Lamp rigs from the scene format, point lights, grid tools, and the office work-plane reference
(../shared/reference, independent cubature) at the grid points no object can shadow."""
import copy
import json
import os

import numpy as np
import pytest

from cylinderlight import lamps
from cylinderlight.illuminance import illuminance, row_illuminance
from cylinderlight.pictures import lux_colours
from cylinderlight.studies import false_colour_png, grid_points, lux_stats
from cylinderlight.imageio import read_png

RIG = {"frame": {"origin": [0.15, 4.0, 2.75], "axis": [1, 0, 0], "across": [0, -1, 0]},
       "rows": 3, "row_pitch": 0.5, "tubes_per_row": 4, "tube_length": 1.2, "tube_gap": 0.3,
       "diameter": 0.026, "luminance": 1e4}


def test_rig_from_scene_dict():
    rig = lamps.rig_from_dict(RIG, "lamps[0]", 1.0)
    assert rig.nrows == 3 and rig.ntubes == 4
    np.testing.assert_allclose(rig.row_offsets, [0, 0.5, 1.0])
    np.testing.assert_allclose(rig.tube_x0, [0, 1.5, 3.0, 4.5])
    np.testing.assert_allclose(rig.tube_x1, [1.2, 2.7, 4.2, 5.7])
    np.testing.assert_allclose(rig.normal, [0, 0, -1])
    assert rig.radius == 0.013 and rig.luminance == 1e4 and rig.kind == "tube"
    t = lamps.tubes(rig)
    assert t.shape == (12, 2, 3)
    np.testing.assert_allclose(t[0], [[0.15, 4.0, 2.75], [1.35, 4.0, 2.75]])
    np.testing.assert_allclose(t[7], [[4.65, 3.5, 2.75], [5.85, 3.5, 2.75]])
    s = rig.struct
    assert s.nrows == 3 and s.ntubes == 4 and s.row_offset[2] == 1.0 and s.tube_x1[3] == 5.7


def test_flux_kind_offsets_and_millimetres():
    d = copy.deepcopy(RIG)
    del d["luminance"], d["rows"], d["row_pitch"]
    d.update(flux_lm=3350, row_offsets=[0.2833, 0.3833], kind="flat")
    rig = lamps.rig_from_dict(d, "lamps[1]", 1.0)
    # a one-sided Lambertian rectangle: flux = pi L d length
    assert rig.luminance == pytest.approx(3350 / (np.pi * 0.026 * 1.2))
    assert rig.kind == "flat" and rig.struct.kind == 1
    # a Lambertian cylinder (and the line, its limit): flux = pi^2 L d length
    for kind in ("tube", "line"):
        t = lamps.rig_from_dict(dict(d, kind=kind), "lamps[1]", 1.0)
        assert t.luminance == pytest.approx(3350 / (np.pi ** 2 * 0.026 * 1.2))
    mm = copy.deepcopy(d)
    f = mm["frame"]
    f["origin"] = [1000 * x for x in f["origin"]]
    for k in ("tube_length", "tube_gap", "diameter"):
        mm[k] *= 1000
    mm["row_offsets"] = [1000 * x for x in mm["row_offsets"]]
    rig_mm = lamps.rig_from_dict(mm, "lamps[1]", 1e-3)
    for attr in ("origin", "row_offsets", "tube_x0", "tube_x1", "radius", "luminance"):
        np.testing.assert_allclose(getattr(rig_mm, attr), getattr(rig, attr), rtol=1e-12)
    P, N = np.array([1.0, 3.5, 0.75]), np.array([0, 0, 1.0])
    assert row_illuminance(rig_mm, 0, P, N) == pytest.approx(row_illuminance(rig, 0, P, N),
                                                             rel=1e-12)


@pytest.mark.parametrize("change,message", [
    ({"row_pitch": 0}, "lamps[2].row_pitch must be > 0"),
    ({"rows": 0}, "lamps[2].rows must be an integer in [1, 100000]"),
    ({"tubes_per_row": 10 ** 9}, "lamps[2].tubes_per_row must be an integer in [1, 100000]"),
    ({"tube_length": -1}, "lamps[2].tube_length must be > 0"),
    ({"tube_gap": -0.1}, "lamps[2].tube_gap must be >= 0"),
    ({"diameter": "big"}, "lamps[2].diameter must be a number"),
    ({"luminance": None}, "lamps[2].luminance must be a number"),
    ({"flux_lm": 3000}, "exactly one of luminance and flux_lm"),
    ({"kind": "bulb"}, "lamps[2].kind must be one of"),
    ({"colour": 1}, "lamps[2].colour is not a lamp rig key"),
    ({"row_offsets": [0, 1]}, "lamps[2].row_offsets excludes rows and row_pitch"),
    ({"frame": {"origin": [0, 0, 0], "axis": [1, 0, 0], "across": [1, 1, 0]}},
     "lamps[2].frame: axis and across are not perpendicular"),
    ({"frame": {"origin": [0, 0, 0], "axis": [0, 0, 0], "across": [0, 1, 0]}},
     "lamps[2].frame.axis must not be zero"),
    ({"frame": {"origin": [0, 0], "axis": [1, 0, 0], "across": [0, 1, 0]}},
     "lamps[2].frame.origin must be [x, y, z]"),
    ({"frame": {"axis": [1, 0, 0], "across": [0, 1, 0]}}, "lamps[2].frame.origin is missing"),
])
def test_rig_errors_name_the_key(change, message):
    d = copy.deepcopy(RIG)
    d.update(change)
    with pytest.raises(lamps.RigError) as e:
        lamps.rig_from_dict(d, "lamps[2]", 1.0)
    assert message in str(e.value)


def test_missing_keys_are_named():
    for key in ("tubes_per_row", "tube_length", "diameter", "rows", "frame"):
        d = copy.deepcopy(RIG)
        del d[key]
        with pytest.raises(lamps.RigError, match=rf"lamps\[0\]\.{key}"):
            lamps.rigs_from_scene([d])


def test_point_lights_inverse_square_and_cosine():
    lights = [{"position": [0, 0, 2], "intensity": 1000}, {"position": [3, 0, 1], "intensity": 50}]
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 3]], dtype=float)
    N = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 1]], dtype=float)
    E = lamps.point_light_illuminance(P, N, lights)
    e1 = 1000 * 2 / np.sqrt(5) ** 3 + 50 * (1 / np.sqrt(5)) / 5   # light 2 seen at 1 m height
    assert E[0] == pytest.approx(1000 / 4 + 50 * 1 / np.sqrt(10) ** 3)
    assert E[1] == pytest.approx(e1)
    assert E[2] == 0.0  # both lights below the receiver
    in_mm = [{"position": [0, 0, 2000], "intensity": 1000}]
    assert lamps.point_light_illuminance(P * 1000, N, in_mm, scale_to_m=1e-3)[0] == \
        pytest.approx(250)
    with pytest.raises(lamps.RigError, match=r"point_lights\[0\]\.intensity"):
        lamps.point_light_illuminance(P, N, [{"position": [0, 0, 1], "intensity": -1}])


def test_grid_points_stats_and_picture(tmp_path):
    g = {"origin": [1, 2, 0.5], "u": [4, 0, 0], "v": [0, 2, 0], "nu": 4, "nv": 2,
         "normal": [0, 0, 1]}
    pts = grid_points(g)
    assert pts.shape == (8, 3)
    np.testing.assert_allclose(pts[0], [1.5, 2.5, 0.5])
    np.testing.assert_allclose(pts[3], [4.5, 2.5, 0.5])
    np.testing.assert_allclose(pts[4], [1.5, 3.5, 0.5])
    lux = np.array([[100, 200, 300, 400], [500, 600, 700, 800.0]])
    st = lux_stats(lux)
    assert st == {"average": 450.0, "min": 100.0, "max": 800.0, "uniformity": 100 / 450}
    path = tmp_path / "g.png"
    assert false_colour_png(lux, str(path), title="workplane") == (100.0, 800.0)
    img = read_png(str(path))
    assert img.ndim == 3 and img.shape[2] == 3
    colours = {tuple(c) for c in img.reshape(-1, 3)}
    assert len(colours) >= 8 + 2  # eight bands, white and black text
    # grid row 0 (100..400 lx) is drawn below row 1 (500..800 lx), first column left of the last
    def where(value):
        band = np.floor((value - 100) / 700 * 8).clip(0, 7)
        c = np.round(lux_colours((band + 0.5) / 8) * 255)
        ys, xs = np.nonzero(np.all(np.abs(img.astype(float) - c) <= 1, axis=2))
        return ys.mean(), xs.min()
    assert where(100)[0] > where(500)[0]
    assert where(100)[1] < where(400)[1]
    with pytest.raises(ValueError):
        false_colour_png(np.array([[np.nan]]), str(path))


def test_office_workplane_matches_the_reference_where_nothing_shadows(shared):
    """The office (48 T8 tubes by flux) at 0.75 m against the reference's cubature, for both
    models. The desks (top 0.72 m) are below the work plane and the walls around the lamps; the
    cabinet (x >= 5.6 m, top 2 m) can block a point only if the segment to a lamp point
    (x <= 5.863 m, z = 2.75 m) reaches x = 5.6 below z = 2, which needs x > 5.18 m at 0.75 m."""
    scene = json.load(open(os.path.join(shared, "scenes", "office.json")))
    data = json.load(open(os.path.join(shared, "reference", "office_grids.json")))
    grid = data["grids"][0]
    rigs = lamps.rigs_from_scene(scene["lamps"], 1.0)
    pts = grid_points(grid["grid"])
    free = pts[:, 0] < 5.18
    assert free.sum() == 12 * 19
    for model, key in (("cylinder", "E_cylinder_lux"), ("strip", "E_strip_lux")):
        want = np.array(grid[key]).reshape(-1)[free]
        got = illuminance(rigs, pts[free], grid["grid"]["normal"], model)
        np.testing.assert_allclose(got, want, rtol=1e-6)


def test_rig_array_and_illuminance_of_several_rigs():
    """Several rigs add up; rig_array hands their structs to cl_shade."""
    a = lamps.rig_from_dict(RIG, "lamps[0]", 1.0)
    d = copy.deepcopy(RIG)
    d["frame"]["origin"] = [0.15, 2.0, 2.5]
    d["kind"] = "line"
    b = lamps.rig_from_dict(d, "lamps[1]", 1.0)
    arr = lamps.rig_array([a, b])
    assert len(arr) == 2 and arr[1].kind == 2 and arr[1].origin[2] == 2.5
    P = np.array([[1.0, 3.0, 0.75], [4.0, 1.0, 0.0]])
    both = illuminance([a, b], P, [0, 0, 1])
    up = [0, 0, 1]
    np.testing.assert_allclose(both, illuminance([a], P, up) + illuminance([b], P, up), rtol=1e-14)
    one = illuminance([a], P[0], [0, 0, 1])
    assert np.ndim(one) == 0 and one == pytest.approx(both[0] - illuminance([b], P[0], [0, 0, 1]))
    with pytest.raises(ValueError, match="model"):
        illuminance([a], P, [0, 0, 1], model="sphere")


@pytest.mark.parametrize("kind,share", [("tube", 0.5), ("flat", 1.0), ("line", 0.5)])
def test_flux_equals_illuminance_over_a_far_hemisphere(kind, share):
    """A rig given by flux_lm sends that flux through a far sphere: integrating E over the front
    hemisphere (the rig's back side gets nothing, which for a tube or a line is half its flux)
    gives share * flux_lm. An independent check of flux -> luminance and of the models."""
    d = {"frame": {"origin": [0, 0, 0], "axis": [1, 0, 0], "across": [0, -1, 0]}, "rows": 1,
         "tubes_per_row": 1, "tube_length": 1.2, "diameter": 0.026, "flux_lm": 3350, "kind": kind}
    rig = lamps.rig_from_dict(d, "lamps[0]", 1.0)
    centre, rho = np.array([0.6, 0, 0]), 200.0
    x, w = np.polynomial.legendre.leggauss(24)
    mu, wmu = 0.5 * (x + 1), 0.5 * w                      # cos of the angle from -z, in (0, 1)
    phi = (np.arange(48) + 0.5) * 2 * np.pi / 48
    total = 0.0
    for m, wm in zip(mu, wmu):
        s = np.sqrt(1 - m * m)
        for p in phi:
            omega = np.array([s * np.cos(p), s * np.sin(p), -m])
            total += wm * (2 * np.pi / 48) * rho ** 2 * row_illuminance(
                rig, 0, centre + rho * omega, -omega)
    assert total == pytest.approx(share * 3350, rel=1e-3)
