"""Occluders crossing what a point sees of a tube (issue 28), against tests/reference (the
scenes and their reference values: tests/_occluder_util.py): an occluder's edge across a
near-mirror's footprint on the tube (the specular term), and a thin rod over the floor with P in
its penumbra (the illuminance)."""
import math
import os

import numpy as np
import pytest

from _occluder_util import FLOOR_P, P, UP, edge_case, rod_case
from _stability_util import shade


@pytest.mark.parametrize("kind", ["plate", "bar"])
@pytest.mark.parametrize("xm", [-0.3, 0.6])
@pytest.mark.parametrize("n", [1e3, 1e4, 1e5, 1e6])
def test_edge_across_the_footprint(kind, xm, n):
    """Expectation: for the edge at -1.5, -0.5, 0, 0.5 and 1.5 footprints from the mirror point
    (most of the lobe seen, half, little of it), the specular radiance is within the tolerance of
    the reference, relative to itself (tolerances 1e-2, 1e-3, 1e-4; the reference's own error
    estimate below 1e-7 of it)."""
    for s in (-1.5, -0.5, 0.0, 0.5, 1.5):
        scene, V, S, err, free = edge_case(kind, n, xm, s)
        assert 0.05 * free < S < 0.95 * free and err < 1e-7 * S, (s, S, free, err)
        for tol in (1e-2, 1e-3, 1e-4):
            _, _, spe, _ = shade(scene, P, UP, V, mat=0, tol=tol)
            assert abs(spe[0, 0] - S) <= tol * S, (s, tol, spe[0, 0], S)


@pytest.mark.parametrize("kind", ["plate", "bar"])
@pytest.mark.parametrize("xm", [-0.3, 0.6])
@pytest.mark.parametrize("n", [1e3, 1e4, 1e5, 1e6])
def test_edge_across_the_footprint_1m_away(kind, n, xm):
    """Expectation: as test_edge_across_the_footprint with the tube 1 m above P (a footprint of
    1 mm at n = 1e6 against the shadow stage's tol_x of 3 mm at tolerance 1e-3): within the
    tolerance at 1e-2, 1e-3 and 1e-4. The bar's edge 1.5 footprints short of the mirror point
    (a tenth of the lobe seen) needs the visibility 6e3 times finer than the tolerance at
    n = 1e6 (MAX_TIGHTEN_LOBE in shade.c; at 1e3 it was 1.45 tolerances off at 1e-4)."""
    for s in (-1.5, -0.5, 0.0, 0.5, 1.5):
        scene, V, S, err, free = edge_case(kind, n, xm, s, tube_z=1.0)
        assert 0.05 * free < S < 0.95 * free and err < 1e-7 * S, (s, S, free, err)
        for tol in (1e-2, 1e-3, 1e-4):
            _, _, spe, _ = shade(scene, P, UP, V, mat=0, tol=tol)
            assert abs(spe[0, 0] - S) <= tol * S, (s, tol, spe[0, 0], S)


@pytest.mark.parametrize("psi", [0.0, 0.3, math.pi / 2])
def test_thin_rim_penumbra(psi):
    """Expectation: a rod 6 mm thick halfway to the tube hides a band of the tube seen from P on
    the floor (along the tubes: a band across their width, between the lines across the width
    that the mean starts with; across or oblique: a short part of every line); P's illuminance is
    within the tolerance of the reference, relative to itself, at 1e-2, 1e-3 and 1e-4, wherever
    the rod's shadow falls. Along the tubes, the rod hides both tube ends from the lines of a band
    across the width: the end arcs' correction to the mean (cl_end_arc_correction) is 5e-4 of
    the light there."""
    for frac in (-0.9, -0.5, 0.0, 0.4, 0.8):
        scene, E, err, free = rod_case(psi, frac)
        assert E < 0.999 * free and err < 1e-7 * E, (frac, E, free, err)
        for tol in (1e-2, 1e-3, 1e-4):
            e = shade(scene, FLOOR_P, UP, tol=tol)[0][0]
            assert abs(e - E) <= tol * E, (frac, tol, e, E)


def test_cut_next_to_a_tube_end_stays_in_order(scenes):
    """A point on the teapot (teapot_rows) whose row, at tolerance 1e-6, has a cut within the
    specular term's shift of the cut (issue 28) of a tube's end: the parts stay in order, so the
    lobe integral is a number (it was NaN, the specular code's answer to unordered parts)."""
    from cylinderlight.clscene import CScene
    from cylinderlight.render import shade_points
    from cylinderlight.scene import load_scene
    scene = load_scene(os.path.join(scenes, "teapot_rows.json"))
    cs = CScene(scene.patches)
    try:
        P = [[0.03481107639374312, -0.04513606824022712, 0.2589964536569344]]
        N = [[0.10266394240034425, -0.1339082773866757, 0.9856615484932706]]
        V = [[0.3906127755446225, -0.47376762880281414, 0.7892818846773852]]
        for tol in (1e-3, 1e-6):
            E, _, spe, _ = shade_points(cs, scene, np.array(P), np.array(N), np.array(V),
                                        np.zeros(1, np.int32), np.full(1, 16, np.int32),
                                        settings={"tolerance": tol})
            assert np.isfinite(E[0]) and np.all(np.isfinite(spe)) and spe[0, 0] > 0, (tol, spe)
    finally:
        cs.close()


@pytest.mark.parametrize("kind", ["line", "tube"])
def test_occluder_beside_the_sight_lines_hides_nothing(kind):
    """A plate inside the pyramid of P over the C-plane (so the shadow stage runs) but beside
    every sight line to the row: P's illuminance is that without shadows, for a line source (a
    span without width, one line) as for a tube; a plate hiding the row's far half from P's foot
    on gives the light of the near half (the rig cut there, without shadows)."""
    from _stability_util import make_scene, patch_object, quad_cp, rig, scene_dict
    P, N = [0.0, 0.3, 0.0], [0.0, 0.0, 1.0]
    lamp = dict(rig(), kind=kind)
    beside = [[-1.0, -0.4, 1.0], [1.0, -0.4, 1.0], [1.0, -0.3, 1.0], [-1.0, -0.3, 1.0]]
    far = [[0.0, -0.5, 1.0], [2.0, -0.5, 1.0], [2.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
    free = shade(make_scene(scene_dict([lamp])), P, N, shadows=False)[0][0]
    for tol in (1e-2, 1e-4):
        e = shade(make_scene(scene_dict([lamp], [patch_object([quad_cp(beside)])])), P, N,
                  tol=tol)[0][0]
        assert abs(e - free) <= 1e-12 * free, (tol, e, free)
    near = dict(lamp, tube_length=1.5)  # x in [-1.5, 0]: what the far plate leaves
    want = shade(make_scene(scene_dict([near])), P, N, shadows=False, tol=1e-8)[0][0]
    for tol in (1e-2, 1e-3, 1e-4):
        e = shade(make_scene(scene_dict([lamp], [patch_object([quad_cp(far)])])), P, N,
                  tol=tol)[0][0]
        assert abs(e - want) <= tol * want, (tol, e, want)
