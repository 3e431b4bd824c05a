"""Run by tests/clib/test_thread_stack.py with a small stack limit (RLIMIT_STACK), which glibc
gives the main thread and every thread started without a size of its own, Python's included:
the library's entry points that need more (a row's lines, a line's walk, a specular polygon) run
on its own workers. Each result is held to an independent reference; a crash is the failure the
test looks for. argv[1]: where to write a render of the bundled teapot."""
import math
import os
import random
import sys

import numpy as np

import _shadows_util as SU  # the script's folder, tests/, is first on sys.path
import _specular_util as PU
from _method_util import tol_x

from cylinderlight import cli, shadows, specular
from cylinderlight.lamps import Rig

from _paths import ROOT

TOL = 1e-3


def shadows_against_rays():
    """cl_row_visible (the shadow stage's walk) for points under a round bar: rays cast through
    the bar's exact silhouette quad disagree with its parts only within 2 tol_x of an end."""
    nets = SU.round_bar_nets(0.0, 1.0, 0.1)
    cs = SU.cscene_of(nets)
    rig = SU.RigStruct([-1.2, 0.0, 2.0], [0, 1, 0], [1, 0, 0], [0.3, 1.0, 1.6], [-1.0], [1.0])
    UP = np.array([0.0, 0.0, 1.0])
    for px in (-0.4, 0.0, 0.25):
        P = np.array([px, 0.1, 0.0])
        for row in range(3):
            parts = shadows.row_visible(cs, rig.struct, row, P, UP, tol=TOL)
            xs, vis = SU.brute_visible(P, UP, rig, row, SU.bar_silhouette(P, 0.0, 1.0, 0.1))
            assert SU.mismatch_distance(xs, vis, parts) <= 2 * tol_x(rig, TOL), (P, row, parts)


def specular_against_quadrature():
    """cl_row_specular (the contour method's polygon) against the area quadrature."""
    tubes = [(0.0, 0.6), (0.65, 1.25)]
    row = PU.Row([-0.5, 0.3, 1.8], [1, 0, 0], [0, -1, 0], PU.TUBE, 0.013, 1e4, tubes)
    rig = Rig(row.B, row.axis, row.across, [0.0], [t[0] for t in tubes], [t[1] for t in tubes],
              0.013, 1e4, kind="tube")
    rng = random.Random(3)
    for n in (10.0, 1e3, 1e5):
        P = [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0]
        R = PU.unit(PU.sub([row.B[0] + 0.4, row.B[1], row.B[2]], P))
        N = PU.unit(PU.add(R, [0.0, 0.0, 1.0]))
        ref = PU.reference(row, P, N, R, n)
        v = specular.row_specular(rig.struct, 0, P, N, R, n, tol=TOL)  # cl_row_specular
        assert abs(v - ref) <= TOL * ref + TOL * TOL * 1e4, (n, v, ref)
        assert ref > 0.0 and math.isfinite(v)


def render(path):
    """A full render (the coherence, shadows, specular) from the command line's entry point, whose
    C call runs on a Python thread of the small size."""
    cli.main(["render", os.path.join(ROOT, "examples", "teapot", "teapot.json"), "--width", "40",
              "--height", "30", "-o", path])


if __name__ == "__main__":
    shadows_against_rays()
    specular_against_quadrature()
    render(sys.argv[1])
    print("all results within their references")
