"""Numerics of cl_row_illuminance: points on or near a tube, on the C-plane, exactly on the tangent
plane through a tube end, tubes seen end-on, huge and tiny scales, far points; each with no NaN and
a bounded error against an independent reference (tests/reference/planar.py)."""

import numpy as np
import pytest

from reference import planar as ref

from cylinderlight import _clib, lamps
from cylinderlight.illuminance import row_illuminance

LUM = 1e4
R = 0.013
X1 = 1.2
# one tube along +x from the origin; the rig's normal (emitting side) is -z
AXIS, ACROSS = np.array([1.0, 0, 0]), np.array([0, -1.0, 0])


def rig_of(kind="tube", scale=1.0, r=R):
    return lamps.Rig([0, 0, 0], AXIS, ACROSS, [0.0], [0.0], [X1 * scale], r * scale, LUM,
                     kind=kind)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def strip_ref(P, N, x0=0.0, x1=X1):
    return ref.strip_illuminance([0, 0, 0], AXIS, R, x0, x1, P, N, LUM)[0]


def cyl_ref(P, N):
    value, err = ref.cylinder_illuminance([0, 0, 0], AXIS, R, 0.0, X1, P, N, LUM)
    assert err <= 1e-10 * max(value, 1e-300)
    return value


@pytest.mark.parametrize("model", ["cylinder", "strip"])
def test_inside_and_on_the_tube_is_zero(model):
    """Inside the cylinder (or on its surface, or on the axis' extension beyond an end, from where
    no lateral point is visible) the documented value is 0."""
    rig = rig_of()
    for P in ([0.5, 0, -0.5 * R], [0.5, 0, 0], [0.5, 0, -R], [1.5, 0, -0.2 * R], [-3.0, 0, 0]):
        for N in ([0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.4, 0.5]):
            assert row_illuminance(rig, 0, P, unit(N), model) == 0.0


def test_near_the_surface_is_finite_and_bounded():
    rig = rig_of()
    for gap in (1e-15, 1e-12, 1e-9, 1e-6, 1e-3):
        for x in (0.0, 1e-9, 0.6, X1 - 1e-9, X1):
            P = np.array([x, 0, -(1 + gap) * R])
            for N in ([0, 0, 1], [0, 0.7, 0.7], [1, 0, 0.1]):
                for model in ("cylinder", "strip"):
                    E = row_illuminance(rig, 0, P, unit(N), model)
                    assert np.isfinite(E) and 0 <= E <= np.pi * LUM * (1 + 1e-12)


def test_in_the_plane_of_a_tube_end_next_to_the_surface():
    """Within rounding of the end circle (P in the end's plane, the gap 1e-15 to 1e-9 radii) the
    light comes from a vanishing neighbourhood of P on the surface, of which the tube holds one
    half (x > 0; N has no axis component, so the halves weigh the same): half the light beside
    the same point in the middle of the tube. The end arc's |R|^2 once rounded to 0 there (NaN)."""
    rig = rig_of()
    N = unit([0, 0.7, 0.7])
    for gap in (1e-15, 1e-12, 1e-9):
        z = -(1 + gap) * R
        middle = row_illuminance(rig, 0, np.array([0.6, 0, z]), N, "cylinder")
        end = row_illuminance(rig, 0, np.array([0.0, 0, z]), N, "cylinder")
        assert end == pytest.approx(middle / 2, rel=1e-3)


def test_light_beyond_the_range_of_doubles_is_an_error():
    """A line source's intensity per unit length is 2 r L: with r = 1.8e308 its light (and its
    specular integral) overflows. An error naming the overflow, never an infinite light (a
    fuzzing input once got cl_row_specular's infinity with CL_OK)."""
    rig = rig_of("line", r=1.7976931348623157e308)
    P, N = np.array([0.6, 0.3, -1.0]), unit([0, 0, 1])
    with pytest.raises(_clib.CLibError, match="overflows the range of doubles"):
        row_illuminance(rig, 0, P, N, "strip")
    with pytest.raises(_clib.CLibError, match="overflows the range of doubles"):
        _clib.row_specular(rig.struct, 0, P, N, [0, 0, 1], 20.0)
    # cl_shade over two points, the second one under the line: the error names the point
    Ps, Ns = _clib.f64([[0.6, 0.3, 1.0], P]), _clib.f64([N, N])
    settings = _clib.ShadeSettings(shadows=0, specular=0, diffuse_model=0, threads=1, tol=1e-3)
    with pytest.raises(_clib.CLibError, match="point 1: its light overflows"):
        _clib.shade(None, _clib.rig_array([rig.struct]), 1, None, 0, Ps, Ns, None, None,
                    _clib.i32([-1, -1]), settings, np.zeros(2))


@pytest.mark.parametrize("kind", ["tube", "flat", "line"])
def test_on_the_c_plane(kind):
    """On the C-plane (and behind it) nothing; just in front, finite values that match the
    quadrature with an error bounded in absolute terms (a flat source is then seen edge-on)."""
    rig = rig_of(kind)
    for P in ([0.6, 0.3, 0.0], [0.6, 0.3, 1e-9], [2.0, -0.5, 0.3]):
        for N in ([0, 0, 1], [0, 1, 0], [0.2, -0.5, -0.3]):
            assert row_illuminance(rig, 0, P, unit(N), "strip") == 0.0
            assert row_illuminance(rig, 0, P, unit(N), "cylinder") == 0.0
    N = unit([0, 0.3, 1.0])
    for h in (1e-13, 1e-8, 1e-4):
        P = np.array([0.6, 3 * R, -h])
        E = row_illuminance(rig, 0, P, N, "cylinder")
        if kind == "tube":
            assert E == pytest.approx(cyl_ref(P, N), rel=1e-8)
        elif kind == "flat":
            want, _ = ref.parallelogram_illuminance([0, -R, 0], [X1, 0, 0], [0, 2 * R, 0],
                                                    [0, 0, -1], P, N, LUM)
            assert abs(E - want) <= 1e-11 * LUM
        else:
            want = ref.line_illuminance([0, 0, 0], AXIS, 0, X1, P, N, LUM * 2 * R)
            assert E == pytest.approx(want, rel=1e-9, abs=1e-11 * LUM)


def test_exactly_on_the_tangent_plane_through_a_tube_end():
    rig = rig_of()
    # P in the plane of the end circle x = X1: facing back along the tube, the end circle lies in
    # the tangent plane; facing away, the whole tube is behind it
    P = np.array([X1, 0.3, -0.5])
    assert row_illuminance(rig, 0, P, [-1.0, 0, 0], "cylinder") == pytest.approx(
        cyl_ref(P, [-1.0, 0, 0]), rel=1e-8)
    assert row_illuminance(rig, 0, P, [-1.0, 0, 0], "strip") == pytest.approx(
        strip_ref(P, [-1.0, 0, 0]), rel=1e-9)
    for model in ("cylinder", "strip"):
        assert row_illuminance(rig, 0, P, [1.0, 0, 0], model) == 0.0
    # a tangent plane through a corner of the rotated strip
    P = np.array([X1 + 0.4, 0.25, -0.7])
    w = np.cross(AXIS, np.cross(P, AXIS))
    corner = X1 * AXIS + R * np.cross(AXIS, unit(w))
    for other in ([0, 0, 1.0], [0, 1.0, 0], [1.0, 1.0, 1.0]):
        N = unit(np.cross(corner - P, other))
        for N in (N, -N):
            got = row_illuminance(rig, 0, P, N, "strip")
            assert np.isfinite(got)
            assert got == pytest.approx(strip_ref(P, N), rel=1e-9, abs=1e-12 * LUM)


def test_tube_seen_end_on():
    """P nearly on the axis' extension: the long edges subtend beta ~ 0."""
    rig = rig_of()
    for off in (1.5, 3.0, 20.0):
        for dist in (0.05, 1.0, 100.0):
            P = np.array([X1 + dist, 0.0, -off * R])
            N = np.array([-1.0, 0, 0])
            got = row_illuminance(rig, 0, P, N, "cylinder")
            assert got == pytest.approx(cyl_ref(P, N), rel=1e-8)
            assert row_illuminance(rig, 0, P, N, "strip") == pytest.approx(
                strip_ref(P, N), rel=1e-9)


CONFIGS = [(np.array([0.4, 0.3, -0.9]), unit([0.1, -0.2, 1.0])),
           (np.array([1.5, -0.1, -0.05]), unit([-1.0, 0.2, 0.3])),
           (np.array([0.6, 0.02, -0.03]), unit([0.0, -0.3, 1.0]))]


@pytest.mark.parametrize("kind,model", [("tube", "cylinder"), ("tube", "strip"), ("flat", "strip"),
                                        ("line", "strip")])
def test_scale_invariance(kind, model):
    """Illuminance is a projected solid angle times L: the same at every scale of the scene."""
    for P, N in CONFIGS:
        base = row_illuminance(rig_of(kind), 0, P, N, model)
        assert base > 0
        for s in (1e-150, 1e-8, 1e8, 1e150):
            got = row_illuminance(rig_of(kind, s), 0, P * s, N, model)
            assert got == pytest.approx(base, rel=1e-12)


@pytest.mark.parametrize("kind,model", [("tube", "cylinder"), ("tube", "strip"), ("flat", "strip"),
                                        ("line", "strip")])
def test_far_points_keep_relative_accuracy(kind, model):
    """Far away the value is tiny (1/distance^2); against quadrature and, at 1e6 tube lengths,
    against the point-source limit E = L A_proj cos(theta) / dist^2."""
    rig = rig_of(kind)
    d = unit([0.3, 0.5, -0.8])
    N = unit([0.2, -0.4, 1.0])
    centre = np.array([X1 / 2, 0, 0])
    for dist in (1e2, 1e4):
        P = centre + dist * d
        got = row_illuminance(rig, 0, P, N, model)
        if kind == "line":
            want = ref.line_illuminance([0, 0, 0], AXIS, 0, X1, P, N, LUM * 2 * R)
        elif kind == "flat":
            want, _ = ref.parallelogram_illuminance([0, -R, 0], [X1, 0, 0], [0, 2 * R, 0],
                                                    [0, 0, -1], P, N, LUM)
        elif model == "strip":
            want = strip_ref(P, N)
        else:
            want = cyl_ref(P, N)
        assert got == pytest.approx(want, rel=1e-8)
    dist = 1e6 * X1
    P = centre + dist * d
    sin_axis = np.linalg.norm(np.cross(AXIS, d))
    area = 2 * R * X1 * (abs(d[2]) if kind == "flat" else sin_axis)
    limit = LUM * area * (N @ -d) / dist ** 2
    assert row_illuminance(rig, 0, P, N, model) == pytest.approx(limit, rel=1e-5)


def test_invalid_arguments_get_a_status_and_a_message():
    """Each bad argument: CL_ERR_ARG and a message naming it, *E left alone (no NaN result)."""
    rig = rig_of()
    P = np.array([0.5, 0.2, -1.0])
    N = np.array([0, 0, 1.0])
    bad_P = np.array([np.nan, 0, 0])
    iv = np.array([0.0, 1.0])
    D = _clib.ptr

    def call(r=rig.struct, row=0, p=P, n=N, ivp=None, niv=0, model=0, out=True):
        E = np.full(1, -7.0)
        rc, msg = _clib.status("cl_row_illuminance", _clib.ref(r), row, D(p), D(n), D(ivp), niv,
                               model, D(E) if out else None)
        return rc, msg, E[0]

    rc, msg, E = call()
    assert rc == _clib.CL_OK and E > 0
    for kwargs, words in (({"r": None}, "rig is NULL"), ({"row": 1}, "row 1 outside"),
                          ({"row": -1}, "row -1 is negative"), ({"p": bad_P}, "point"),
                          ({"p": None}, "point"), ({"n": np.zeros(3)}, "normal"),
                          ({"n": None}, "normal"), ({"niv": 1}, "no array"),
                          ({"niv": -1}, "-1 visible intervals"), ({"model": 5}, "model 5"),
                          ({"ivp": iv[::-1].copy(), "niv": 1}, "increasing order"),
                          ({"out": False}, "result pointer")):
        rc, msg, E = call(**kwargs)
        assert rc == _clib.CL_ERR_ARG and words in msg and E == -7.0, (kwargs, msg)
    assert call(ivp=iv, niv=1)[2] > 0
    with pytest.raises(_clib.InvalidArgument, match="point"):
        row_illuminance(rig, 0, bad_P, N)


def test_random_points_stay_finite_and_bounded():
    """Fuzz: points anywhere, many on or next to the tube, its ends and the C-plane. A projected
    solid angle is at most pi; a line source (no width) grows like 1/D near it, at most
    2 L (2r) / D at the distance D from its line."""
    rng = np.random.default_rng(11)
    special = np.array([[0, 0, -R], [X1, 0, -R], [X1, R, 0], [0, 0, 0], [X1 + 1e-3, 0, -1e-9]])
    rigs = [rig_of(k) for k in ("tube", "flat", "line")]
    for _ in range(1500):
        if rng.random() < 0.5:
            P = special[rng.integers(len(special))] + rng.normal(size=3) * 10.0 ** rng.uniform(
                -14, -1)
        else:
            P = rng.uniform([-1, -1, -2], [2.5, 1, 0.1])
        N = rng.normal(size=3)
        N /= np.linalg.norm(N)
        for rig in rigs:
            for model in ("cylinder", "strip"):
                E = row_illuminance(rig, 0, P, N, model)
                bound = np.pi * LUM
                if rig.kind == "line":
                    bound = 4 * LUM * R / np.hypot(P[1], P[2])
                assert np.isfinite(E) and 0 <= E <= bound * (1 + 1e-9)
