"""Scenes for tests/shadows/test_occluded_lobe.py, the stability suite and
bench/bench_point_error.py (issue 28): an occluder crossing what a point on the floor sees of one
3 m tube (diameter 26 mm) 2 m above it, each with its value from tests/reference (adaptive
quadrature over the true cylinder's surface, each ruling's hidden parts found exactly on the
occluder's triangles; no code shared with the renderer).

Near-mirror (edge_case): P on the floor 0.3 m beside the tube, the lobe of exponent n about
1/sqrt(n) radians wide, its footprint on the tube sigma(n) = 2/sqrt(n) m (2 mm at n = 1e6,
against the shadow stage's tol_x = 3 mm at tolerance 1e-3). The occluder's edge passes the line of
sight from P to the tube's axis point at the mirror point plus s sigma: a flat plate (its edge
straight, a polygon for the reference) or a round bar (exact rational patches, whose silhouette
the shadow stage finds to within its tolerance; for the reference, the quad between its two
silhouette lines seen from P hides exactly what the bar hides). With the mirror point off P's
foot along the tube the edge crosses the tube obliquely as seen from P (its shadow moves along
the tube across the tube's width by more than the footprint at n = 1e6).

Thin rim (rod_case): a rod 6 mm thick halfway between a floor point and the tube (3/1000 of the
tube's distance), along, oblique to or across the tubes, P in its penumbra.
"""
import math

import numpy as np

from _shadows_util import bar_silhouette, round_bar_nets, turned_bar
from _stability_util import (make_scene, mirror_view, patch_object, quad_cp,
                             reference, rig, scene_dict)
from reference import cylinder as refcyl
from reference.occlusion import Occluders

UP = np.array([0.0, 0.0, 1.0])
P = np.array([0.0, 0.3, 0.0])
TUBE_Z = 2.0   # the tube's height (edge_case can take another)
BAR_R = 0.05


def sigma(n, tube_z=TUBE_Z):
    return tube_z / math.sqrt(n)


def edge_case(kind, n, xm, s, tube_z=TUBE_Z):
    """(scene, V, reference value, its error estimate, the unshadowed reference value) for the
    occluder `kind` halfway up, whose edge passes the sight line to the tube (at height tube_z)
    at xm + s sigma(n)."""
    T = np.array([xm + s * sigma(n, tube_z), 0.0, tube_z])
    d = (T - P) / np.linalg.norm(T - P)
    Q = P + d * (0.5 * tube_z - P[2]) / d[2]   # where the sight line crosses the edge's height
    if kind == "plate":                         # hides the tube below the edge (x < T.x)
        c = [[-3.0, -1.0, Q[2]], [Q[0], -1.0, Q[2]], [Q[0], 1.5, Q[2]], [-3.0, 1.5, Q[2]]]
        nets, tris = [quad_cp(c)], np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]])
    else:                                       # tangent to the sight line, hides x > T.x
        perp = np.array([-d[2], 0.0, d[0]]) / math.hypot(d[0], d[2])
        C = Q - BAR_R * perp
        nets, tris = round_bar_nets(C[0], C[2], BAR_R), bar_silhouette(P, C[0], C[2], BAR_R)
    d = scene_dict([rig(origin=(-1.5, 0.0, tube_z))], [patch_object(nets)],
                   materials={"m": {"specular": 1.0, "exponent": n}})
    V, R = mirror_view(P, UP, np.array([xm, 0.0, tube_z]))
    ref = reference(d, tris)
    S, err = refcyl.specular(ref, P, UP, R, n, True, Occluders(ref.triangles).at(P, UP), 1e-9)
    free, _ = refcyl.specular(ref, P, UP, R, n, True, None, 1e-9)
    return make_scene(d), V, S, err, free


# -- a thin rim over a diffuse receiver in its penumbra -------------------------------------------
ROD_R = 0.003   # 6 mm thick, 1 m from P: 3/1000 of the tube's distance
FLOOR_P = np.array([0.1, 0.0, 0.0])


def rod_case(psi, frac):
    """A round rod of radius ROD_R halfway between P and the tube, along the horizontal direction
    at psi from the tubes' axis, its middle on the sight line to the tube's axis offset frac r
    across it (psi = 0) or frac 0.3 m along it: (scene, reference E, its error, unshadowed E)."""
    T = np.array([FLOOR_P[0], 0.013 * frac, TUBE_Z]) if psi == 0.0 else \
        np.array([FLOOR_P[0] + 0.3 * frac, 0.0, TUBE_Z])
    nets, tris = turned_bar(FLOOR_P, FLOOR_P + 0.5 * (T - FLOOR_P), ROD_R, psi)
    d = scene_dict([rig()], [patch_object(nets)])
    ref = reference(d, tris)
    E, err = refcyl.illuminance(ref, FLOOR_P, UP, Occluders(ref.triangles).at(FLOOR_P, UP), 1e-9)
    free, _ = refcyl.illuminance(ref, FLOOR_P, UP, None, 1e-9)
    return make_scene(d), E, err, free


# the sample sets: every (kind, n, xm, s) of the tests and every (psi, frac)
EDGE_CASES = [(kind, n, xm, s) for kind in ("plate", "bar") for xm in (-0.3, 0.6)
              for n in (1e3, 1e4, 1e5, 1e6) for s in (-1.5, -0.5, 0.0, 0.5, 1.5)]
ROD_CASES = [(psi, frac) for psi in (0.0, 0.3, math.pi / 2) for frac in (-0.9, -0.5, 0.0, 0.4, 0.8)]
