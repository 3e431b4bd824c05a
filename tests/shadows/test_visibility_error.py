"""The visibility's share of a shaded point's error, against closed forms (core/clib/shade.c).

The shadow stage finds the ends of the visible parts to tol times the shortest tube (shadow.c).
Where P sees the tubes only through a narrow gap, that is a large error against the little light
that passes, so cl_shade estimates it per row and shades the rows again with a finer visibility
when it exceeds the tolerance of the light at P. Reference: two exact round bars (rational cylinders) across the
tubes leave a slit whose ends are where the lines of sight graze them, x' = z0 tan(phi +- asin(R /
D)); its light is cl_row_illuminance over those ends (the diffuse stage, tested on its own
elsewhere). The bars lie across the tubes, so every line across a tube's width sees the same
parts and the width's mean is that light."""
import math

import numpy as np
import pytest

from _shadows_util import round_bar_nets as cylinder_nets

from cylinderlight.clscene import CScene
from cylinderlight.illuminance import row_illuminance
from cylinderlight.patchset import PatchSet
from cylinderlight.render import shade_points
from cylinderlight.scene import Scene

HEIGHT, LENGTH = 2.0, 6.0  # one tube along x over [-3, 3] at this height above P = 0


def bars_scene(bars, tubes=1, gap=0.0, side_luminance=None):
    """The bars under the rig of one row; side_luminance: a second rig of one tube at y = 16,
    beside the bars' ends (nothing hides it from P), of that luminance."""
    nets = [n for b in bars for n in cylinder_nets(*b)]
    lamps = [{"frame": {"origin": [-LENGTH / 2, 0.0, HEIGHT], "axis": [1, 0, 0],
                        "across": [0, -1, 0]},
              "rows": 1, "tubes_per_row": tubes, "tube_gap": gap,
              "tube_length": (LENGTH - (tubes - 1) * gap) / tubes,
              "diameter": 0.026, "luminance": 10000}]
    if side_luminance:
        lamps.append({"frame": {"origin": [-LENGTH / 2, 16.0, HEIGHT], "axis": [1, 0, 0],
                                "across": [0, -1, 0]},
                      "rows": 1, "tubes_per_row": 1, "tube_length": LENGTH,
                      "diameter": 0.026, "luminance": side_luminance})
    d = {"format": "cylinderlight-scene/1", "units": "m",
         "materials": {"m": {"diffuse": 0.5}},
         "objects": [{"patches": PatchSet.from_patches(nets), "material": "m"}],
         "lamps": lamps}
    sc = Scene.from_dict(d)
    sc.bars = bars
    return sc, CScene(sc.patches)


def hidden(xc, zc, R):
    """The part of the tube (axis coordinate) a bar hides from P = 0."""
    phi, alpha = math.atan2(xc, zc), math.asin(R / math.hypot(xc, zc))
    return (HEIGHT * math.tan(phi - alpha) + LENGTH / 2,
            HEIGHT * math.tan(phi + alpha) + LENGTH / 2)


def bar_hiding(lo, hi, D):
    """A bar at distance D from P hiding the axis coordinates [lo, hi] of the tube."""
    a, b = (math.atan((x - LENGTH / 2) / HEIGHT) for x in (lo, hi))
    phi, alpha = 0.5 * (a + b), 0.5 * (b - a)
    return D * math.sin(phi), D * math.cos(phi), D * math.sin(alpha)


def visible(rig, bars):
    """The tubes minus the bars' shadows: sorted disjoint parts."""
    parts = []
    for t0, t1 in zip(rig.tube_x0, rig.tube_x1):
        x = t0
        for lo, hi in sorted(hidden(*b) for b in bars):
            if lo > x:
                parts.append((x, min(lo, t1)))
            x = max(x, hi)
        if x < t1:
            parts.append((x, t1))
    return [(a, b) for a, b in parts if b > a]


DIM = 1e-3  # shade.c: below this share of the unshadowed light, errors are held to tol of it


def shaded(sc, cs, tol):
    """The shaded light at P, the closed form's and the error allowed: tol of the light, or of
    DIM of the unshadowed light where less passes."""
    P, N = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    E, _, _, st = shade_points(cs, sc, P, N, settings={"tolerance": tol, "threads": 1},
                               want_radiance=False)
    ref = row_illuminance(sc.rigs[0], 0, P[0], N[0], visible=visible(sc.rigs[0], sc.bars))
    whole = row_illuminance(sc.rigs[0], 0, P[0], N[0])
    return E[0], ref, tol * max(ref, DIM * whole), st


@pytest.mark.parametrize("slit", [0.05, 0.01])
@pytest.mark.parametrize("tol", [1e-1, 1e-2, 1e-3, 1e-4])
def test_light_through_a_slit_within_tolerance_of_itself(slit, tol):
    """Two bars hide the tube but for a slit of 5 or 1 cm (a hundredth or less of the tube, whose
    length sets the shadow stage's tolerance; 0.6 % and 0.1 % of the unshadowed light pass): the
    light through it is within tol of itself, not only of the tube's unshadowed light, and the
    row was refined to get there (before, at tol 1e-2 the 5 cm slit passed 76 % too much). Where
    the slit is narrower than half the shadow stage's tolerance (3 cm at 1e-2, 30 cm at 1e-1) it
    is closed at first, like the gaps between occluders: the length closed counts in the estimate,
    so the row is shaded again and the slit found (before, no light passed)."""
    bars = [bar_hiding(-1.0, 3.4, 0.5), bar_hiding(3.4 + slit, LENGTH + 1.0, 0.5)]
    sc, cs = bars_scene(bars)
    try:
        assert np.allclose(visible(sc.rigs[0], bars), [(3.4, 3.4 + slit)])
        E, ref, allowed, st = shaded(sc, cs, tol)
        assert abs(E - ref) <= allowed, (E, ref, tol)
        assert st["rows_refined"] > 0
    finally:
        cs.close()


@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-4])
def test_a_rig_seen_through_a_slit_is_weighed_against_the_light_at_p(tol):
    """The 5 cm slit's rig beside a second rig that nothing hides from P (a light tunnel's
    facets: the part hides some from a point, others light it). The visibility's error is
    weighed against the light at P, all rigs together: where the second rig gives 250 times the
    light through the slit, the slit's row is not shaded again (alone, it is: the test above) and
    the light at P is still within tol of the closed forms'; where the second rig is dim (a
    40th of the slit's light), the slit's row is refined as when alone."""
    bars = [bar_hiding(-1.0, 3.4, 0.5), bar_hiding(3.4 + 0.05, LENGTH + 1.0, 0.5)]
    P, N = np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]])
    for side, refined in ((1e7, False), (1e3, True)):
        sc, cs = bars_scene(bars, side_luminance=side)
        try:
            slit = row_illuminance(sc.rigs[0], 0, P[0], N[0], visible=visible(sc.rigs[0], bars))
            other = row_illuminance(sc.rigs[1], 0, P[0], N[0])
            whole = row_illuminance(sc.rigs[0], 0, P[0], N[0]) + other
            assert (other > 100 * slit) == (not refined)
            E, _, _, st = shade_points(cs, sc, P, N, settings={"tolerance": tol, "threads": 1},
                                       want_radiance=False)
            ref = slit + other
            assert abs(E[0] - ref) <= tol * max(ref, DIM * whole), (E[0], ref, side, tol)
            assert (st["rows_refined"] > 0) == refined, (st, side, tol)
        finally:
            cs.close()


@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-4])
def test_mostly_visible_row_needs_no_refinement(tol):
    """One bar hides 0.8 m of a row of four 1.35 m tubes: the ends' error is small against the
    light, so the row is not shaded again (the refinement costs nothing where it is not needed), and
    the light is within tol of the closed form."""
    bars = [bar_hiding(2.0, 2.8, 0.8)]
    sc, cs = bars_scene(bars, tubes=4, gap=0.2)
    try:
        E, ref, allowed, st = shaded(sc, cs, tol)
        assert abs(E - ref) <= allowed, (E, ref, tol)
        assert st["rows_refined"] == 0
    finally:
        cs.close()


# -- the mean across the width at a point that sees little: a plate's oblique edge past a tube end --
END_P = np.array([1.4, 0.0, 0.0])  # on the floor, 0.1 m short of the tube's upper end
STRIP_R = 0.013


def oblique_edge_scene(x0, slope):
    """A plate at height 1 hides, from END_P, the default rig's tube (x in [-1.5, 1.5] at height
    2) below its edge X = x0 + slope Y (Y = 0: x0): the line across the tube's width at world y
    sees x in [a(y), 1.5] with a(y) = 2 x0 - 1.4 + slope y, nothing where a(y) >= 1.5 (the strip
    diffuse model, so a line's light is the row's closed form over its part)."""
    from _stability_util import make_scene, patch_object, quad_cp, rig, scene_dict
    c = [[-3.0, -1.0, 1.0], [x0 - slope, -1.0, 1.0], [x0 + slope, 1.0, 1.0], [-3.0, 1.0, 1.0]]
    return make_scene(scene_dict([rig()], [patch_object([quad_cp(c)])],
                                 render={"diffuse_model": "strip"}))


def oblique_edge_light(sc, x0, slope):
    """The closed form's light at END_P: the mean over the tube's apparent width (the strip of
    width 2r across the axis and the line of sight, here along y) of the row's light over each
    line's visible part; Gauss-Legendre on the lines that see a part, up to where none does (the
    kink of the mean's integrand), exact to round-off."""
    lamp = sc.rigs[0]
    kink = min(max((1.5 - 2.0 * x0 + 1.4) / slope, -STRIP_R), STRIP_R)
    g, w = np.polynomial.legendre.leggauss(40)
    total = 0.0
    for y, wy in zip(0.5 * (kink + STRIP_R) * (g + 1.0) - STRIP_R, 0.5 * (kink + STRIP_R) * w):
        a = 2.0 * x0 - 1.4 + slope * y + 1.5  # the rig's axis coordinate (from the tube's start)
        total += wy * row_illuminance(lamp, 0, END_P, np.array([0.0, 0.0, 1.0]), "strip",
                                      visible=np.array([[a, 3.0]]))
    return total / (2.0 * STRIP_R), row_illuminance(lamp, 0, END_P, np.array([0.0, 0.0, 1.0]),
                                                    "strip")


@pytest.mark.parametrize("x0,slope", [(1.4525, 1.15), (1.4525, 0.6), (1.451, 1.15), (1.452, 2.0)])
@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-4])
def test_mean_across_the_width_within_tolerance_of_itself(x0, slope, tol):
    """A plate's edge crosses the tube obliquely next to its end: the lines across one side of the
    width see 10 to 20 mm of it (the visible length falling to nothing part way across), the
    others none; 0.02 to 0.3 % of the unshadowed light passes. The mean across the width
    (cl_penumbra_mean) is held to the tolerance of the row's unshadowed light, which is 300 to
    5000 times the tolerance of the light there (DIM of it): so a row shaded again for its
    visibility is held finer across its width too. Before, the light was 3.9 to 31 tolerances of
    the closed form off at every tolerance (the rows were refined, their means were not)."""
    sc = oblique_edge_scene(x0, slope)
    cs = CScene(sc.patches)
    try:
        ref, whole = oblique_edge_light(sc, x0, slope)
        assert 1e-4 * whole < ref < 5e-3 * whole
        E, _, _, st = shade_points(cs, sc, END_P[None], np.array([[0.0, 0.0, 1.0]]),
                                   settings={"tolerance": tol, "threads": 1}, want_radiance=False)
        assert abs(E[0] - ref) <= tol * max(ref, DIM * whole), (E[0], ref, tol)
        assert st["rows_refined"] > 0
    finally:
        cs.close()


# -- a near-mirror's footprint seen through a slit that the shadow stage closes at first --
SLIT_P, UP = np.zeros(3), np.array([0.0, 0.0, 1.0])


def slit_lobe_case(slit, n):
    """Two plates 1 m above P, halfway to the default rig's tube (x in [-1.5, 1.5] at height 2),
    hide it from P = 0 but for a slit of `slit` (on the tube) about P's foot, where the mirror
    direction (exponent n) points, and for the tube's far part x > 0.8: (scene, V, and from
    tests/reference the specular light, its error, the unshadowed one, the illuminance and the
    unshadowed one)."""
    from reference import cylinder as refcyl
    from reference.occlusion import Occluders
    from _stability_util import (make_scene, mirror_view, patch_object, quad_cp, reference,
                                 rig, scene_dict)
    a, b = -0.25 * slit, 0.25 * slit  # seen from P the plates' edges project twice as far
    plates = [[[-3.0, -1.0, 1.0], [a, -1.0, 1.0], [a, 1.5, 1.0], [-3.0, 1.5, 1.0]],
              [[b, -1.0, 1.0], [0.4, -1.0, 1.0], [0.4, 1.5, 1.0], [b, 1.5, 1.0]]]
    tris = np.array([t for c in plates for t in ((c[0], c[1], c[2]), (c[0], c[2], c[3]))])
    d = scene_dict([rig()], [patch_object([quad_cp(c) for c in plates])],
                   materials={"m": {"diffuse": 0.5, "specular": 1.0, "exponent": n}})
    V, R = mirror_view(SLIT_P, UP, np.array([0.0, 0.0, 2.0]))
    ref = reference(d, tris)
    occ = Occluders(ref.triangles).at(SLIT_P, UP)
    S, err = refcyl.specular(ref, SLIT_P, UP, R, n, True, occ, 1e-9)
    free, _ = refcyl.specular(ref, SLIT_P, UP, R, n, True, None, 1e-9)
    E, _ = refcyl.illuminance(ref, SLIT_P, UP, occ, 1e-9)
    whole, _ = refcyl.illuminance(ref, SLIT_P, UP, None, 1e-9)
    return make_scene(d), V, S, err, free, E, whole


@pytest.mark.parametrize("n", [1e4, 1e5])
@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-4])
def test_lobe_through_a_closed_slit_opened_at_once(n, tol):
    """A near-mirror's footprint (2 and 0.6 cm on the tube) seen through a 30 um slit that the
    shadow stage closes at first (below half of tol_x, 1.5 mm to 15 mm), the tube's far part
    seen past the plates: the closed gap makes most of the specular share of the estimate (the
    illuminance's is its ends'), and it stays the same however much finer the visibility, until
    the merge width falls below the slit. The row is shaded again fine enough for the widest gap
    at once, as where closed gaps make the illuminance's share: the specular light (0.06 to 0.2 %
    of the unshadowed lobe) and the illuminance are within tol of the reference (DIM of the
    unshadowed light where less passes), in two passes at most (before, at 1e-2 the slit stayed
    closed after four, the lobe's light 60 and 100 tolerances off, and at 1e-3 it took three)."""
    from _stability_util import shade
    sc, V, S, err, free, E, whole = slit_lobe_case(3e-5, n)
    assert 5e-4 * free < S < 3e-3 * free and err < 1e-7 * S, (S, free, err)
    Er, _, spe, st = shade(sc, SLIT_P[None], UP, V[None], mat=0, tol=tol)
    assert abs(spe[0, 0] - S) <= tol * max(S, DIM * free), (spe[0, 0], S, tol)
    assert abs(Er[0] - E) <= tol * max(E, DIM * whole), (Er[0], E, tol)
    assert 0 < st["rows_refined"] <= 2, st
