"""Penumbrae across a tube's width (core/clib/penumbra.c): the span of offsets P sees and the
adaptive mean over it, against closed forms. The end-to-end check (a shadow edge along the tubes
against the brute-force reference over the true cylinder) is in
tests/render/test_error_convergence.py."""
import numpy as np
import pytest

from cylinderlight import _clib, shadows
from cylinderlight.lamps import Rig

def mean(f, t0, t1, tol, panels=2, scale=(1.0, 1.0)):
    """cl_penumbra_mean of f(t) -> (a, b) (its probe); returns (mean, the evaluations)."""
    calls = []

    def light(t):
        calls.append(t)
        return f(t)

    return _clib.penumbra_mean(light, [t0, t1], panels, tol, scale), calls


@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-5])
@pytest.mark.parametrize("edge", [0.1234, 0.5, 0.987654])
def test_step_is_located_to_the_tolerance(tol, edge):
    """An occluder edge along the tubes: the light jumps at one offset. The mean is the visible
    share of the width to within tol/4, whatever the edge's place (a fixed set of lines gives a
    staircase of 1/lines)."""
    out, calls = mean(lambda t: (1.0 if t < edge else 0.0, 0.0), 0.0, 1.0, tol)
    assert abs(out[0] - edge) <= tol / 4, (out[0], edge)
    assert len(calls) <= 2 * int(np.ceil(np.log2(8 / tol))) + 5


def test_linear_light_is_exact_with_five_lines():
    """An edge crossing the tubes obliquely: the light varies linearly across the width; the
    trapezoid is exact and nothing splits."""
    out, calls = mean(lambda t: (2.0 + 3.0 * t, 1.0 - t), -0.5, 1.5, 1e-6)
    assert out == pytest.approx([2.0 + 3.0 * 0.5, 1.0 - 0.5], rel=1e-14)
    assert len(calls) == 5


def test_smooth_light_is_integrated_to_the_tolerance():
    f = lambda t: (np.exp(3 * t), np.cos(5 * t) + 1.0)  # noqa: E731
    exact = [(np.exp(3.0) - 1.0) / 3.0, np.sin(5.0) / 5.0 + 1.0]
    for tol in (1e-2, 1e-4):
        out, _ = mean(f, 0.0, 1.0, tol, scale=(np.exp(3.0), 2.0))
        assert abs(out[0] - exact[0]) <= tol * np.exp(3.0)
        assert abs(out[1] - exact[1]) <= tol * 2.0


def test_both_components_are_watched():
    """A step in the specular component only (a highlight's edge) is located as well."""
    out, _ = mean(lambda t: (1.0, 5.0 if t > 0.3 else 0.0), 0.0, 1.0, 1e-3, scale=(1.0, 5.0))
    assert out[0] == pytest.approx(1.0)
    assert abs(out[1] - 5.0 * 0.7) <= 5.0 * 1e-3 / 4


def test_zero_width_is_one_line_and_errors_pass_through():
    out, calls = mean(lambda t: (7.0, 1.0), 0.25, 0.25, 1e-3)
    assert list(out) == [7.0, 1.0] and calls == [0.25]

    with pytest.raises(_clib.CLibError, match="returned -4") as e:
        _clib.penumbra_mean(lambda t: _clib.CL_ERR_LIMIT, [0.0, 1.0], 2, 1e-3, [1.0, 1.0])
    assert not isinstance(e.value, _clib.InvalidArgument)
    with pytest.raises(_clib.Cancelled):
        _clib.penumbra_mean(lambda t: _clib.CL_ERR_CANCELLED, [0.0, 1.0], 2, 1e-3, [1.0, 1.0])


def make_rig(kind="tube"):
    """Two rows along x at height 2, emitting downward (normal = axis x across = -z)."""
    return Rig(origin=[-1.0, 0.0, 2.0], axis=[1, 0, 0], across=[0, -1, 0], row_offsets=[0.0, 0.5],
               tube_x0=[0.0], tube_x1=[2.0], radius=0.1, luminance=1000.0, kind=kind)


def span(rig, row, P, N):
    return shadows.penumbra_span(rig.struct, row, P, N)


def line_height(rig, row, u, t, x, P, N):
    """Height above P's tangent plane of the point at axis coordinate x of the line offset t."""
    o, ax, ac, nm = rig.origin, rig.axis, rig.across, rig.normal
    Q = o + (rig.row_offsets[row] + u[0] * t) * ac + u[1] * t * nm + x * ax
    return float(np.dot(Q - np.array(P), N))


def test_span_faces_the_point_and_covers_the_diameter():
    rig = make_rig()
    P, N = [0.3, -1.0, 0.0], [0.0, 0.0, 1.0]
    rc, u, t = span(rig, 0, P, N)
    assert rc == 1 and t == pytest.approx([-0.1, 0.1])
    # u is across the line of sight from P to the axis, in the (across, normal) plane
    o = rig.origin - np.array(P)
    sight = np.array([np.dot(o, rig.across), np.dot(o, rig.normal)])
    assert abs(np.dot(u, sight)) <= 1e-12 * np.linalg.norm(sight)
    assert np.linalg.norm(u) == pytest.approx(1.0)


def test_span_stops_at_the_tangent_plane():
    """A wall point whose tangent plane cuts the tube: the span ends where the line's highest
    point along the row meets the plane, and offsets beyond are behind it."""
    rig = make_rig()
    P = [1.0, 0.3, 1.95]  # beside and below row 0, whose axis is at y = 0, z = 2
    N = np.array([0.0, 0.06, 0.3])  # a tangent plane passing just beside the axis
    N /= np.linalg.norm(N)
    rc, u, t = span(rig, 0, P, N)
    assert rc == 1 and -0.1 <= t[0] < t[1] <= 0.1 and (t[0] > -0.1 or t[1] < 0.1)
    ends = [max(line_height(rig, 0, u, tt, x, P, N) for x in (0.0, 2.0)) for tt in t]
    inner = [e for e, tt in zip(ends, t) if abs(abs(tt) - 0.1) > 1e-12]
    assert inner and all(abs(e) <= 1e-12 for e in inner)
    mid = 0.5 * (t[0] + t[1])
    assert max(line_height(rig, 0, u, mid, x, P, N) for x in (0.0, 2.0)) > 0


def test_span_of_a_row_wholly_behind_is_empty_and_line_sources_have_no_width():
    rig = make_rig()
    rc, _, _ = span(rig, 0, [0.5, 0.0, 3.0], [0.0, 0.0, 1.0])  # P above the rig, facing up
    assert rc == 0
    line = make_rig(kind="line")
    rc, u, t = span(line, 1, [0.3, -1.0, 0.0], [0.0, 0.0, 1.0])
    assert rc == 1 and t[0] == t[1] == 0.0


def test_span_rejects_bad_arguments():
    rig = make_rig()
    with pytest.raises(_clib.InvalidArgument, match="row 5 outside"):
        span(rig, 5, [0, 0, 0], [0, 0, 1])
    with pytest.raises(_clib.InvalidArgument, match="point"):
        span(rig, 0, [np.nan, 0, 0], [0, 0, 1])
