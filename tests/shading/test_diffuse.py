"""Lambert's polygon formula (eq. (1)), the paper's strip model (eq. (2)), flat and linear sources
and the long-tube limit, against independent quadrature and closed forms
(tests/reference/planar.py)."""

import numpy as np
import pytest

from reference import planar as ref

from cylinderlight import lamps
from cylinderlight.illuminance import row_illuminance

LUM = 1e4


def random_frame(rng):
    """A random right-handed orthonormal frame (axis, across, normal)."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    axis, across = q[:, 0], q[:, 1]
    return axis, across, np.cross(axis, across)


def one_tube(origin, axis, across, r, x0, x1, kind="tube", lum=LUM):
    return lamps.Rig(origin, axis, across, [0.0], [x0], [x1], r, lum, kind=kind)


def random_case(rng, kind):
    """A random single-source rig and a receiver on its emitting side; the receiver normal is
    random, so many cases are clipped by the tangent plane."""
    axis, across, normal = random_frame(rng)
    origin = rng.uniform(-1, 1, 3)
    length = rng.uniform(0.2, 3.0)
    r = rng.uniform(0.005, 0.3)
    x0 = rng.uniform(-1, 1)
    rig = one_tube(origin, axis, across, r, x0, x0 + length, kind)
    P = (origin + rng.uniform(-1, 2) * length * axis + rng.uniform(-1, 1) * across
         + rng.uniform(0.05, 2.0) * normal)
    N = rng.normal(size=3)
    return rig, P, N / np.linalg.norm(N)


def partly_clipped(rig, P, N):
    """Whether P's tangent plane cuts the source's footprint (its corners on both sides)."""
    corners = [rig.origin + x * rig.axis + s * rig.radius * rig.across
               for x in (rig.tube_x0[0], rig.tube_x1[0]) for s in (-1, 1)]
    h = [N @ (c - P) for c in corners]
    return min(h) < 0 < max(h)


@pytest.mark.parametrize("seed", range(3))
def test_flat_rectangles_match_quadrature(seed):
    """Random rectangles (CL_SOURCE_FLAT) and receivers, with eq. (1) after clipping, to 1e-9."""
    rng = np.random.default_rng(100 + seed)
    clipped = 0
    for _ in range(12):
        rig, P, N = random_case(rng, "flat")
        r, a, c = rig.radius, rig.axis, rig.across
        x0, x1 = rig.tube_x0[0], rig.tube_x1[0]
        want, err = ref.parallelogram_illuminance(rig.origin + x0 * a - r * c, (x1 - x0) * a,
                                                  2 * r * c, rig.normal, P, N, LUM)
        got = row_illuminance(rig, 0, P, N, "strip")
        assert err <= 1e-11 * max(want, 1e-300)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-300)
        clipped += partly_clipped(rig, P, N) and want > 0
    assert clipped >= 2


@pytest.mark.parametrize("seed", range(3))
def test_strip_model_matches_quadrature(seed):
    """The paper's strip (width d through the axis, rotated to face P) to 1e-9, clipped or not."""
    rng = np.random.default_rng(200 + seed)
    clipped = 0
    for _ in range(12):
        rig, P, N = random_case(rng, "tube")
        want, err = ref.strip_illuminance(rig.origin, rig.axis, rig.radius, rig.tube_x0[0],
                                          rig.tube_x1[0], P, N, LUM)
        got = row_illuminance(rig, 0, P, N, "strip")
        assert err <= 1e-11 * max(want, 1e-300)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-300)
        w = np.cross(rig.axis, np.cross(P - rig.origin, rig.axis))
        e = np.cross(rig.axis, w / np.linalg.norm(w))
        h = [N @ (rig.origin + x * rig.axis + s * rig.radius * e - P)
             for x in (rig.tube_x0[0], rig.tube_x1[0]) for s in (-1, 1)]
        clipped += min(h) < 0 < max(h) and want > 0
    assert clipped >= 2


@pytest.mark.parametrize("model", ["cylinder", "strip"])
@pytest.mark.parametrize("x_over_h", [0.0, 0.5, 1.0, 2.0])
def test_long_tube_closed_form(model, x_over_h):
    """Infinite Lambertian cylinder: E = pi L r h / (x^2 + h^2) on a horizontal receiver at depth h
    and lateral offset x; a tube 100 h long, receiver under its middle, within 1e-3."""
    h, r = 1.0, 0.013
    rig = one_tube([0, 0, h], [1, 0, 0], [0, -1, 0], r, -50 * h, 50 * h)
    P = np.array([0.0, x_over_h * h, 0.0])
    got = row_illuminance(rig, 0, P, [0, 0, 1], model)
    want = np.pi * LUM * r * h / ((x_over_h * h) ** 2 + h ** 2)
    assert got == pytest.approx(want, rel=1e-3)


def test_line_source_matches_quadrature_and_strip_limit():
    """CL_SOURCE_LINE: luminance * 2r per unit length with the Lambertian sin(alpha) distribution;
    the strip model's limit of zero width."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        rig, P, N = random_case(rng, "line")
        x0, x1 = rig.tube_x0[0], rig.tube_x1[0]
        got = row_illuminance(rig, 0, P, N, "strip")
        want = ref.line_illuminance(rig.origin, rig.axis, x0, x1, P, N, LUM * 2 * rig.radius)
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
        thin = one_tube(rig.origin, rig.axis, rig.across, 1e-7, x0, x1)
        limit = row_illuminance(thin, 0, P, N, "strip") * rig.radius / 1e-7
        assert limit == pytest.approx(got, rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("kind,model", [("tube", "cylinder"), ("tube", "strip"),
                                        ("flat", "strip"), ("line", "strip")])
def test_visible_intervals_add_up(kind, model):
    """Pieces from shadow intervals (sec. 5) sum to the whole tube: a cut is a straight edge across,
    shared by both pieces, and end arcs stay at the tubes' true ends."""
    rig = lamps.Rig([0, 0, 2], [1, 0, 0], [0, -1, 0], [0.0, 0.3], [0.0, 1.5], [1.2, 2.7], 0.013,
                    LUM, kind=kind)
    rng = np.random.default_rng(3)
    for _ in range(20):
        P = np.array([rng.uniform(-1, 4), rng.uniform(-1, 1), rng.uniform(0.5, 1.95)])
        N = rng.normal(size=3)
        N /= np.linalg.norm(N)
        for row in (0, 1):
            whole = row_illuminance(rig, row, P, N, model)
            cuts = np.sort(rng.uniform(0, 1.2, 2))
            iv = [[0.0, cuts[0]], [cuts[0], cuts[1]], [cuts[1], 1.2], [1.5, 2.0], [2.0, 2.7]]
            pieces = row_illuminance(rig, row, P, N, model, visible=iv)
            assert pieces == pytest.approx(whole, rel=1e-7, abs=1e-12)
            assert row_illuminance(rig, row, P, N, model,
                                   visible=[[0.0, 1.2], [1.5, 2.7]]) == whole
            # an interval over the gap counts only the tubes' parts
            assert row_illuminance(rig, row, P, N, model,
                                   visible=[[-5.0, 10.0]]) == pytest.approx(whole, rel=1e-12)
            assert row_illuminance(rig, row, P, N, model, visible=[[1.25, 1.45]]) == 0.0
            assert row_illuminance(rig, row, P, N, model, visible=[]) == 0.0


def test_visible_piece_of_the_strip_is_the_sub_rectangle():
    """A visible interval of the paper's strip is the strip over that interval (eq. (2) summed over
    the visible segments)."""
    rig = one_tube([0, 0, 2], [1, 0, 0], [0, -1, 0], 0.013, 0.0, 1.2)
    for P, N in (([0.3, 0.4, 0.7], [0, 0, 1]), ([1.6, -0.2, 1.0], [-0.6, 0, 0.8])):
        got = row_illuminance(rig, 0, P, N, "strip", visible=[[0.25, 0.9]])
        want, _ = ref.strip_illuminance([0, 0, 2], [1, 0, 0], 0.013, 0.25, 0.9, P, N, LUM)
        assert got == pytest.approx(want, rel=1e-9)


@pytest.mark.parametrize("model", ["cylinder", "strip"])
def test_abutting_tubes_are_one_tube(model):
    """Two tubes end to end (no gap) light like one tube of their total length: the shared end's
    edges (the strip's short edges, the cylinder's end arcs) are walked both ways and cancel."""
    two = lamps.Rig([0, 0, 2], [1, 0, 0], [0, -1, 0], [0.0], [0.0, 0.7], [0.7, 1.2], 0.013, LUM)
    one = one_tube([0, 0, 2], [1, 0, 0], [0, -1, 0], 0.013, 0.0, 1.2)
    rng = np.random.default_rng(9)
    for _ in range(30):
        P = np.array([rng.uniform(-0.5, 1.7), rng.uniform(-0.4, 0.4), rng.uniform(1.0, 1.97)])
        N = rng.normal(size=3)
        N /= np.linalg.norm(N)
        assert row_illuminance(two, 0, P, N, model) == pytest.approx(
            row_illuminance(one, 0, P, N, model), rel=1e-10, abs=1e-12)
