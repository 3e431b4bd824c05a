"""Issue 9: why shell1_lamps did not converge in bench/error_vs_time.py.

Two engine faults in the shadows' penumbra option (the linear sources across a tube's width), each
shown on a minimal scene against tests/reference (brute-force quadrature over the true cylinder,
visibility against the exact mesh of flat quads), fixed by core/clib/penumbra.c:

- a tube that straddles P's tangent plane: every line is clipped to the tangent plane by
  cl_line_visible and its light is then the cylinder model's, which clips the tube there again, so
  the horizon is counted twice (one line: the whole tube is dropped when its axis is behind);
- a penumbra cast by an edge parallel to the tubes: the lines (1, 3 or 5 from the tolerance) are
  a midpoint rule on a step, an error up to 1 / (2 lines) of the tube's light at any tolerance.

And two fixes in the benchmark: the image metric, which counted pixels in deep shadow at 100 %
error, and the reference's lift over the mesh, extrapolated to none.
"""

import numpy as np
import pytest


from reference import cylinder as refcyl
from reference import scene as refscene
from reference.metrics import image_rmse
from cylinderlight.clscene import CScene
from cylinderlight.render import shade_points
from cylinderlight.scene import Scene

TUBE_D = 0.026


def _scene(objects, origin, axis=(1, 0, 0), across=(0, -1, 0), length=3.0):
    return {"format": "cylinderlight-scene/1", "units": "m",
            "materials": {"m": {"diffuse": 0.5}},
            "objects": [{"quad": q, "material": "m"} for q in objects],
            "lamps": [{"frame": {"origin": list(origin), "axis": list(axis),
                                 "across": list(across)},
                       "rows": 1, "tubes_per_row": 1, "tube_length": length,
                       "diameter": TUBE_D, "luminance": 10000}]}


def _engine_E(d, P, N, self_patch, tol, lines=0, shadows=True):
    sc = Scene.from_dict(d)
    cs = CScene(sc.patches)
    try:
        E, _, _, _ = shade_points(cs, sc, np.array([P], float), np.array([N], float),
                                  self_patch=np.array([self_patch], np.int32),
                                  settings={"tolerance": tol, "penumbra_lines": lines,
                                            "shadows": shadows},
                                  want_radiance=False)
    finally:
        cs.close()
    return float(E[0])


def _reference_E(d, P, N, on_object):
    ref = refscene.from_dict(d, ".", 1e-5)
    shadowed = refcyl.PointReference(ref).illuminance(P, N, on_object)[0]
    return shadowed, refcyl.illuminance(ref, np.asarray(P, float), np.asarray(N, float))[0]


# P at the origin on a vertical quad facing -y; a tube along x 1 m up, its axis 5 mm behind P's
# tangent plane (y = 0), so that only its front cap is seen; a horizontal quad at z = 0.5 hides
# part of it along x.
GRAZE_P, GRAZE_N = (0.0, 0.0, 0.0), (0.0, -1.0, 0.0)
GRAZE = _scene([[[-0.1, 0, -0.1], [0.1, 0, -0.1], [0.1, 0, 0.1], [-0.1, 0, 0.1]],
                [[0.3, -0.3, 0.5], [0.6, -0.3, 0.5], [0.6, 0.3, 0.5], [0.3, 0.3, 0.5]]],
               origin=(-1.5, 0.005, 1.0))

# P on the floor under a tube 1 m up; a horizontal half-plane at z = 0.5 whose edge, parallel to
# the tube, casts its shadow edge across the tube's width (at 2 edge_y on the tube)
PEN_P, PEN_N = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)


def _penumbra(edge_y):
    return _scene([[[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
                   [[-2, edge_y, 0.5], [2, edge_y, 0.5], [2, 1, 0.5], [-2, 1, 0.5]]],
                  origin=(-1.0, 0.0, 1.0), length=2.0)


PENUMBRA = _penumbra(0.5 * 0.3 * TUBE_D / 2)  # the shadow edge at 0.3 of the tube's radius


def test_reference_half_shadow_is_half():
    """The reference in a penumbra: an edge on the line of sight to the axis hides exactly the
    half y > 0 of the tube (mirror symmetry about y = 0), so half the unshadowed light."""
    E, free = _reference_E(_penumbra(0.0), PEN_P, PEN_N, 0)
    assert free > 0
    assert E == pytest.approx(free / 2, rel=1e-6)


def test_engine_unshadowed_grazing_tube_matches_reference():
    """Without shadows the clipped cylinder model is right at the horizon (the double count
    below comes from the shadow lines, not from the diffuse model)."""
    E = _engine_E(GRAZE, GRAZE_P, GRAZE_N, 0, 1e-6, shadows=False)
    _, free = _reference_E(GRAZE, GRAZE_P, GRAZE_N, 0)
    assert E == pytest.approx(free, rel=1e-6)


@pytest.mark.parametrize("lines", [0, 1, 3])
def test_grazing_tube_in_shadow_matches_reference(lines):
    E = _engine_E(GRAZE, GRAZE_P, GRAZE_N, 0, 1e-4, lines=lines)
    Eref, free = _reference_E(GRAZE, GRAZE_P, GRAZE_N, 0)
    assert 0.5 * free < Eref < 0.95 * free  # the quad hides part of the front cap
    assert abs(E - Eref) <= 1e-3 * free


@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-4])
def test_penumbra_converges_with_tolerance(tol):
    E = _engine_E(PENUMBRA, PEN_P, PEN_N, 0, tol)
    Eref, free = _reference_E(PENUMBRA, PEN_P, PEN_N, 0)
    assert 0.55 * free < Eref < 0.75 * free  # the shadow edge lies across the tube's width
    assert abs(E - Eref) <= 10 * tol * free


class _Res:
    def __init__(self, rad, hit):
        rad = np.asarray(rad, np.float32)
        self.channels = {"R": rad / 3, "G": rad / 3, "B": rad / 3,
                         "patch.id": np.where(hit, 0, -1).astype(np.float32)}


def test_image_rmse_weighs_deep_shadow_by_the_brightest_pixel():
    hi = np.array([[1000.0, 500.0, 2e-3, 1e-3]])
    lo = hi.copy()
    lo[0, 2:] = 0.0  # deep shadow: exactly dark at the looser tolerance
    hit = np.ones_like(hi, bool)
    # 2e-3 / (1e-3 * 1000) = 2e-3 at worst, not 100 %
    assert image_rmse(_Res(lo, hit), _Res(hi, hit)) == pytest.approx(
        np.sqrt((2e-3 ** 2 + 1e-3 ** 2) / 4), rel=1e-3)
    lo[0, 1] = 505.0  # a lit pixel off by 1 % counts in full
    assert image_rmse(_Res(lo, hit), _Res(hi, hit)) == pytest.approx(
        np.sqrt((1e-2 ** 2 + 2e-3 ** 2 + 1e-3 ** 2) / 4), rel=1e-3)


def _dome_bpt(path, height=0.03, half=0.1):
    """A bicubic dome over [-half, half]^2 (top at the centre, normal +z there) as a .bpt file."""
    a = [0.0, 1.0, 1.0, 0.0]
    s = np.linspace(-half, half, 4)
    rows = [f"{s[i]} {s[j]} {height * a[i] * a[j]}" for i in range(4) for j in range(4)]
    path.write_text("1\n3 3\n" + "\n".join(rows) + "\n")
    return height * (3 / 4) ** 2  # the top: Bernstein weights 1/8, 3/8, 3/8, 1/8 at 1/2


def test_reference_extrapolates_the_lift_over_the_mesh(tmp_path):
    """P on a curved object (its mesh has a chord error, so the reference lifts the ray origin)
    and a wall whose top edge crosses a tube's width as seen from P: the lift moves that edge.
    The extrapolated value matches the wall's shadow seen from P itself, unlifted (a convex dome
    hides nothing above its tangent plane), far better than the value at the lift."""
    top = _dome_bpt(tmp_path / "dome.bpt")
    edge = top + 0.102  # 2 mm above the line of sight to the axis (not through it: degenerate)
    d = _scene([[[-2, 0.5, 0], [2, 0.5, 0], [2, 0.5, edge], [-2, 0.5, edge]]],
               origin=(-1.0, 1.0, top + 0.2), length=2.0)
    d["objects"].insert(0, {"bpt": "dome.bpt", "material": "m"})
    ref = refscene.from_dict(d, str(tmp_path), 1e-4)
    P, N = np.array([0.0, 0.0, top]), np.array([0.0, 0.0, 1.0])
    wall = ref.triangles[ref.tri_object == 1]
    truth = refcyl.tube_integral(P, N, ref.tubes[0], refcyl.Occluders(wall).at(P, N), None,
                                 1e-9)[0]
    pr = refcyl.PointReference(ref, tol=1e-9)
    lifted = refcyl.illuminance(ref, P, N, pr.view(P, N, 0), 1e-9)[0]
    got = pr.shade(P, N, [0.0, -1.0, 0.0], "m", on_object=0)
    free = refcyl.illuminance(ref, P, N)[0]
    assert 0.3 * free < truth < 0.7 * free
    assert abs(lifted - truth) > 1e-4 * truth  # the lift alone is visibly off
    assert got["lift_err"] > 0
    # lift_err estimates the extrapolation's error (to its order, not as a strict bound)
    assert abs(got["E"] - truth) <= 2 * got["lift_err"] + 1e-7 * truth
    assert abs(got["E"] - truth) < 1e-3 * abs(lifted - truth)
