"""Specular lobes at a tube's true end (paper sec. 6 with the true cylinder): the facing half-arc of
the end circle is integrated as the curve it is. Against the independent area quadrature of
tests/_specular_util.py (which integrates the end's circular segment on its own), for lobes on the
arc, inside the sliver between the arc and the silhouette points' chord, seen from beyond the end
(the outline concave), and with the tangent plane cutting the arc."""
import math

import pytest

import _specular_util as U

from cylinderlight import specular as S
from cylinderlight.lamps import Rig

L = 10000.0
R_TUBE = 0.013
ROW = U.Row([-1.5, 0.3, 1.8], [1, 0, 0], [0, -1, 0], U.TUBE, R_TUBE, L, [(0.0, 0.6), (0.65, 1.2)])
RIG = Rig(ROW.B, ROW.axis, ROW.across, [0.0], [t[0] for t in ROW.tubes],
          [t[1] for t in ROW.tubes], R_TUBE, L, kind="tube")
END = 0.6  # the first tube's end at x = 0.6 (axis coordinate)


def end_point(P, u, phi):
    """The point of the end plane at x = END with coordinates u along the direction from the axis
    toward P and r sin(phi) across (u = r cos(phi): on the end circle)."""
    nrm, wdir, _ = ROW.frame(P)
    c = U.add(ROW.B, ROW.axis, END)
    return U.add(U.add(c, nrm, u), wdir, R_TUBE * math.sin(phi))


def phi0(P):
    return math.acos(R_TUBE / ROW.frame(P)[2])


def case(name):
    """(P, N, R) of each configuration."""
    up = [0.0, 0.0, 1.0]
    inside = [-1.5 + 0.3, 0.1, 1.3]  # axis coordinate 0.3 < END: the arc bulges outward
    beyond = [-1.5 + 0.9, 0.1, 1.3]  # past the end: P sees the end disc, the outline is concave
    if name == "on_arc":
        P = inside
        T = end_point(P, R_TUBE * math.cos(0.4), 0.4)
    elif name == "arc_near_silhouette":
        P = inside
        T = end_point(P, R_TUBE * math.cos(0.97 * phi0(P)), -0.97 * phi0(P))
    elif name == "in_sliver":
        # between the chord (u = r^2 / rho) and the arc, off both: the lobe wholly on the lamp
        P = inside
        rc = R_TUBE * math.cos(phi0(P))
        T = end_point(P, 0.5 * (rc + R_TUBE), 0.0)
        T = U.add(T, ROW.axis, -1e-9)
    elif name == "beyond_end":
        P = beyond
        T = end_point(P, R_TUBE * math.cos(0.3), 0.3)
    else:  # "tangent_plane_cuts_arc": the plane through P nearly contains the direction to T
        P = inside
        T = end_point(P, R_TUBE * math.cos(0.2), 0.2)
        d = U.unit(U.sub(T, P))
        up = U.unit(U.add(U.add(up, d, -U.dot(up, d)), d, 1e-3))
    return P, up, U.unit(U.sub(T, P))


CASES = ["on_arc", "arc_near_silhouette", "in_sliver", "beyond_end", "tangent_plane_cuts_arc"]


def within(v, ref, tol):
    return abs(v - ref) <= tol * ref + tol * tol * L


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("n", [20.5, 1e3, 1e5, 1e6])
def test_end_arc_matches_area_quadrature(name, n):
    P, N, R = case(name)
    ref = U.reference(ROW, P, N, R, n)
    assert ref > 1e-4 * L  # the lobe meets the lamp
    for tol in (1e-3, 1e-5):
        st = S.SpecularStats()
        v = S.row_specular(RIG.struct, 0, P, N, R, n, tol=tol, stats=st)
        assert within(v, ref, tol), (name, n, tol, v, ref)
        assert st.by_contour >= 1  # the curved edge: the contour form


def test_lobe_inside_the_sliver_is_whole():
    """A near-mirror lobe inside the sliver between the end arc and the chord through the
    silhouette points sees the lamp all around: the value is L (the azimuth the arc sweeps about R
    differs from its chord's by 2 pi there)."""
    P, N, R = case("in_sliver")
    assert S.row_specular(RIG.struct, 0, P, N, R, 1e8, tol=1e-5) == pytest.approx(L, rel=1e-5)


@pytest.mark.parametrize("n", [2, 30, 64])
def test_closed_form_with_arc_chords(n):
    """Integer n <= 64: Arvo's moments over the outline with the arcs as chords, within tol."""
    for name in ("on_arc", "beyond_end", "tangent_plane_cuts_arc"):
        P, N, R = case(name)
        ref = U.reference(ROW, P, N, R, n)
        st = S.SpecularStats()
        v = S.row_specular(RIG.struct, 0, P, N, R, n, tol=1e-4, stats=st)
        assert st.by_arvo >= 1 and within(v, ref, 1e-4), (name, v, ref)


ONE = U.Row(ROW.B, ROW.axis, ROW.across, U.TUBE, R_TUBE, L, [(0.0, 0.6)])
ONE_RIG = Rig(ONE.B, ONE.axis, ONE.across, [0.0], [0.0], [0.6], R_TUBE, L, kind="tube")


@pytest.mark.parametrize("n", [1, 10, 40, 64])
def test_closed_form_takes_few_chords_unless_the_end_matters(n):
    """A broad lobe (the closed form's n <= 64) sees a tube's end disc as a small part of an even
    outline: aimed at the middle of a tube (so no denser at its ends than on average), the
    half-arcs as the few equal chords of the first try are within the tolerance and nothing finer
    is taken (what makes a glossy desk under a row cheap). Seen end-on from between two tubes,
    the end discs are much of what P sees, and more chords are taken. Both within tol of the
    independent area quadrature."""
    below = [-1.5 + 0.3, 0.1, 1.3]
    between = [-1.5 + 0.625, 0.3 + 0.04, 1.8 - 0.02]  # 4.5 cm off the axis, in the 5 cm gap
    for row, rig, P, aim, more in ((ONE, ONE_RIG, below, [-1.5 + 0.3, 0.3, 1.8], False),
                                   (ROW, RIG, between, [-1.5 + 0.6, 0.3, 1.8], True)):
        R = U.unit(U.sub(aim, P))
        ref = U.reference(row, P, R, R, n)
        assert ref > 1e-3 * L
        for tol in (1e-2, 1e-3, 1e-4):
            st = S.SpecularStats()
            v = S.row_specular(rig.struct, 0, P, R, R, n, tol=tol, stats=st)
            assert st.by_arvo >= 1 and within(v, ref, tol), (P, tol, v, ref)
            assert (st.fine_arcs > 0) == more, (P, tol, st.as_dict())
