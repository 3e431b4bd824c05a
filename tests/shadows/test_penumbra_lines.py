"""The light of a row averaged across the tube's width (cl_shade's adaptive penumbra,
core/clib/penumbra.c, called by core/clib/shade.c) against an independent
dense reference: the lines' visible parts from cl_line_visible and their light from
cl_row_illuminance / cl_row_specular (the stages, each tested on its own elsewhere), each line's
illuminance moved by the true cylinder's end arcs where it meets them (RowCase._end_arcs: the
ray's entry into the cylinder, solved here), averaged in Python over 64 equal panels refined by
bisection where the midpoint strays from the chord by 1e-7 of the row's light. On real teapot_rows samples (floor points in the teapot's penumbra, points
on the teapot) and on constructed cases: an occluder edge parallel to the tubes inside the width
(a step), and a silhouette tangent to the axis inside the width (a disc just reaching into it).
Errors must be within the tolerance relative to the row's unshadowed light."""
import copy
import math
import os

import numpy as np
import pytest

from cylinderlight import _clib, camera, shadows, visibility
from cylinderlight.clscene import CScene
from cylinderlight.lamps import Rig
from cylinderlight.patchset import PatchSet
from cylinderlight.render import shade_points
from cylinderlight.scene import Scene, load_scene

from _paths import SHARED
TEAPOT_ROWS = os.path.join(SHARED, "scenes", "teapot_rows.json")
TOLS = (1e-2, 1e-3, 1e-4)


def one_row(rig, row):
    """The rig cut down to one row: cl_shade's light of a point is then that row's mean."""
    return Rig(rig.origin, rig.axis, rig.across, [rig.row_offsets[row]], rig.tube_x0, rig.tube_x1,
               rig.radius, rig.luminance, rig.kind)


class RowCase:
    """One point and one row of a scene: the engine's mean and the dense reference (its lines
    walked by the shadow stage's `method`)."""

    def __init__(self, scene, cscene, rig, row, P, N, self_patch=-1, mat=-1, V=None,
                 method="pencil"):
        self.scene, self.cs, self.method = scene, cscene, method
        self.rig = one_row(rig, row)
        self.P, self.N = np.asarray(P, float), np.asarray(N, float)
        self.self_patch, self.mat = int(self_patch), int(mat)
        self.V = self.N if V is None else np.asarray(V, float)
        m = scene.materials[mat] if mat >= 0 else None
        self.spec = m is not None and float(np.max(m.specular)) > 0
        if self.spec:
            nv = float(self.N @ self.V)
            self.R = 2 * nv * self.N - self.V
            self.k0, self.exponent, self.normalised = m.specular[0], m.exponent, m.normalised
        self.front, self.u, self.t = shadows.penumbra_span(self.rig.struct, 0, self.P, self.N)
        self.arcs = self.front == 1 and self.rig.kind == "tube" and self.t[1] > self.t[0]
        if self.arcs:
            self._end_arcs()

    def _end_arcs(self):
        """The true cylinder's end arcs across the width, for the reference: the line at offset t
        meets the arc of the end at x_end where the ray from P to the line's point there meets
        the cylinder, at axis coordinate xp + (x_end - xp) s(t) along the line (found here by
        solving for the ray's entry into the cylinder's cross-section); the light of a part that
        ends there takes it at the width's mean of s, so each line's light moves by the density
        there times (x_end - xp) (s(t) - mean s)."""
        rig = self.rig
        o = rig.origin + rig.row_offsets[0] * rig.across - self.P
        C2 = np.array([o @ rig.across, o @ rig.normal])     # the axis from P, cross-section
        self.xp, r = -(o @ rig.axis), rig.radius

        def s(t):
            d = C2 + t * np.array(self.u)                   # towards the line's point
            a, b, c = d @ d, -2 * (d @ C2), C2 @ C2 - r * r  # |lam d - C2|^2 = r^2
            lam = (-b - np.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a)
            return 1.0 / lam
        self.s = s
        x, w = np.polynomial.legendre.leggauss(64)
        t0, t1 = self.t
        self.s_mean = 0.5 * float(sum(wi * s(0.5 * (t1 - t0) * xi + 0.5 * (t1 + t0))
                                      for xi, wi in zip(x, w)))
        self.end_density = {}
        for x0, x1 in zip(rig.tube_x0, rig.tube_x1):       # central: 1e-3 of the tube inside
            h = 1e-3 * (x1 - x0)
            for end, part in ((x0, (x0 + 0.5 * h, x0 + 1.5 * h)), (x1, (x1 - 1.5 * h, x1 - 0.5 * h))):
                self.end_density[float(end)] = self.light([part], 1e-9)[0] / h

    def arc_shift(self, t, iv):
        """The end arcs' share of line t's illuminance with visible parts iv (see _end_arcs)."""
        eps = 1e-9 * (self.rig.tube_x1[-1] - self.rig.tube_x0[0])
        shift = 0.0
        for a, b in iv:
            for end, sign in ((a, -1.0), (b, 1.0)):
                for x, d in self.end_density.items():
                    if abs(end - x) <= eps:
                        shift += sign * d * (x - self.xp) * (self.s(t) - self.s_mean)
        return shift

    def parts(self, t, tol):
        iv, _ = shadows.line_visible(self.cs, self.rig.struct, 0, self.P, self.N,
                                     dy=self.u[0] * t, dz=self.u[1] * t,
                                     self_patch=self.self_patch, tol=tol, method=self.method)
        eps = 1e-9 * (self.rig.tube_x1[-1] - self.rig.tube_x0[0])
        return [p for p in iv if p[1] - p[0] > eps]  # slivers carry no light (shade.c)

    def light(self, iv, tol):
        """(illuminance, specular lobe integral) of the parts iv (None: the whole tubes)."""
        if iv is not None and not iv:
            return np.zeros(2)
        E = _clib.row_illuminance(self.rig.struct, 0, self.P, self.N, iv, _clib.DIFFUSE_CYLINDER)
        S = 0.0
        if self.spec:
            S = _clib.row_specular(self.rig.struct, 0, self.P, self.N, self.R, self.exponent,
                                   self.normalised, iv, tol)
        return np.array([E, S])

    def unshadowed(self, tol):
        return self.light(None, tol)

    def reference(self, tol, panels=64, rel=1e-7, depth=24):
        """The mean over the width: trapezoids on `panels` equal panels, each bisected while its
        midpoint is off the chord by more than rel of the unshadowed light (steps located to
        2^-depth of a panel). Returns (mean, lines evaluated)."""
        if self.front != 1:
            return np.zeros(2), 0
        scale = np.maximum(self.unshadowed(tol), 1e-300)

        def f(t):
            iv = self.parts(t, tol)
            out = self.light(iv, tol)
            if self.arcs:
                out[0] += self.arc_shift(t, iv)
            return out
        t0, t1 = self.t
        ts = np.linspace(t0, t1, panels + 1)
        fs = [f(t) for t in ts]
        count = len(ts)
        total = np.zeros(2)
        stack = [(ts[k], ts[k + 1], fs[k], fs[k + 1], 0) for k in range(panels)]
        while stack:
            a, b, fa, fb, d = stack.pop()
            m = 0.5 * (a + b)
            fm = f(m)
            count += 1
            if d < depth and np.any(np.abs(fm - 0.5 * (fa + fb)) > rel * scale):
                stack += [(a, m, fa, fm, d + 1), (m, b, fm, fb, d + 1)]
            else:
                total += (b - a) * (fa + 2 * fm + fb) / 4
        return total / (t1 - t0), count

    def engine(self, tol):
        """cl_shade's adaptive mean: (illuminance, specular lobe integral), lines used."""
        sc = copy.copy(self.scene)
        sc.rigs = [self.rig]
        V = self.V[None]
        mat = None if self.mat < 0 else np.array([self.mat], np.int32)
        E, _, spe, st = shade_points(self.cs, sc, self.P[None], self.N[None], V, mat,
                                     np.array([self.self_patch], np.int32),
                                     {"tolerance": tol, "penumbra_lines": 0, "threads": 1},
                                     want_radiance=self.spec)
        S = spe[0, 0] / self.k0 if self.spec else 0.0
        self.stats = st
        return np.array([E[0], S]), st["shadow_lines"]


def check(case, tol, ref=None):
    """The engine's error against the reference, relative to the unshadowed light, per
    component; returns (errors, lines)."""
    ref = case.reference(tol)[0] if ref is None else ref
    got, lines = case.engine(tol)
    scale = case.unshadowed(tol)
    err = np.where(scale > 0, np.abs(got - ref) / np.where(scale > 0, scale, 1), 0.0)
    return err, lines


# -- real samples: teapot_rows --------------------------------------------------------------


@pytest.fixture(scope="module")
def teapot():
    sc = load_scene(TEAPOT_ROWS)
    cs = CScene(sc.patches)
    yield sc, cs
    cs.close()


def partial_rows(case_of, rows, limit):
    """Rows whose end lines or middle line are partly hidden: the penumbra cases."""
    out = []
    for row in rows:
        c = case_of(row)
        if c.front != 1:
            continue
        whole = [(float(a), float(b)) for a, b in zip(c.rig.tube_x0, c.rig.tube_x1)]
        seen = [c.parts(t, 1e-4) for t in (c.t[0], 0.5 * (c.t[0] + c.t[1]), c.t[1])]
        if any(s != whole for s in seen) and any(s for s in seen):
            out.append(c)
        if len(out) >= limit:
            break
    return out


def floor_cases(sc, cs, limit=12):
    rig = sc.rigs[0]
    floor = [i for i, m in enumerate(sc.materials) if m.name == "floor"][0]
    rng = np.random.default_rng(3)
    out = []
    for x, y in rng.uniform(-0.35, 0.35, (400, 2)):
        P, N = [x, y, 0.0], [0.0, 0.0, 1.0]
        rows = rng.permutation(rig.nrows)
        out += partial_rows(lambda r: RowCase(sc, cs, rig, r, P, N, -1, floor), rows, 1)
        if len(out) >= limit:
            break
    return out


def teapot_cases(sc, cs, limit=12):
    rig = sc.rigs[0]
    cam = dict(sc.camera, width=48, height=36)
    hits = visibility.trace(cs, camera.camera_from_scene(cam))
    paint = [i for i, m in enumerate(sc.materials) if m.name == "paint"][0]
    iy, ix = np.nonzero(hits["patch"] >= 0)
    rng = np.random.default_rng(5)
    eye = np.asarray(sc.camera["eye"], float)
    out = []
    for k in rng.permutation(len(iy)):
        p = int(hits["patch"][iy[k], ix[k]])
        if sc.patches.material[p] != paint:
            continue
        P, N = hits["position"][iy[k], ix[k]], hits["normal"][iy[k], ix[k]]
        V = (eye - P) / np.linalg.norm(eye - P)
        rows = rng.permutation(rig.nrows)
        out += partial_rows(lambda r: RowCase(sc, cs, rig, r, P, N, p, paint, V), rows, 1)
        if len(out) >= limit:
            break
    return out


@pytest.mark.parametrize("where", ["floor", "teapot"])
def test_teapot_rows_penumbra_within_tolerance(teapot, where):
    sc, cs = teapot
    cases = (floor_cases if where == "floor" else teapot_cases)(sc, cs)
    assert len(cases) >= 8
    for case in cases:
        for tol in TOLS:
            err, lines = check(case, tol)
            assert np.all(err <= tol), (where, tol, case.P, err, lines)


# -- constructed cases ------------------------------------------------------------------------

def board_scene(quads, tubes=1, nets=(), luminances=(10000,)):
    """A row 3 m long of `tubes` tubes (0.3 m apart) at height 2 m above a floor point, occluded
    by flat quads and the patches `nets` (one rig of that row per luminance, in its order)."""
    gap = 0.3 if tubes > 1 else 0.0
    objects = [{"quad": q, "material": "m"} for q in quads]
    if nets:
        objects.append({"patches": PatchSet.from_patches(nets), "material": "m"})
    d = {"format": "cylinderlight-scene/1", "units": "m",
         "materials": {"m": {"diffuse": 0.5}},
         "objects": objects,
         "lamps": [{"frame": {"origin": [-1.5, 0.0, 2.0], "axis": [1, 0, 0],
                              "across": [0, -1, 0]},
                    "rows": 1, "tubes_per_row": tubes, "tube_gap": gap,
                    "tube_length": (3.0 - gap * (tubes - 1)) / tubes,
                    "diameter": 0.026, "luminance": lum} for lum in luminances]}
    sc = Scene.from_dict(d)
    return sc, CScene(sc.patches)


def within_tolerance(quads, P, N, what):
    """Row 0 of a board scene seen from P: the engine's mean within each tolerance of the
    reference."""
    sc, cs = board_scene(quads)
    try:
        case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
        for tol in TOLS:
            err, _ = check(case, tol)
            assert err[0] <= tol, (what, tol, err)
    finally:
        cs.close()


def test_edge_along_the_tubes_inside_the_width():
    """A board's edge parallel to the tubes casts its penumbra on P: the light is a step across
    the width, located to the tolerance, at the step's place anywhere across it."""
    P, N = [0.2, 0.0, 0.0], [0.0, 0.0, 1.0]
    for frac in (0.13, 0.5, 0.91):
        # the edge at height 1 m halfway to the tube: its shadow line crosses the width at frac
        y = 0.5 * 0.013 * (2 * frac - 1)
        within_tolerance([[[-3, y, 1.0], [3, y, 1.0], [3, 1.0, 1.0], [-3, 1.0, 1.0]]], P, N, frac)


def test_edge_across_the_tubes_takes_three_lines():
    """A board's edge crossing the tubes squarely hides their far part: every line sees the same
    part, so the midpoint line agrees with the chord of the end lines (mirror images about the
    plane through P and the axis) and three lines settle it exactly: to the reference's own
    precision (its bisection of the end arcs' term, which is not flat, stops at 1e-7 of the
    light)."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    sc, cs = board_scene([[[0.5, -1.0, 1.0], [3, -1.0, 1.0], [3, 1.0, 1.0], [0.5, 1.0, 1.0]]])
    try:
        case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
        for tol in TOLS:
            err, lines = check(case, tol)
            assert err[0] <= 1e-7 and lines == 3, (tol, err, lines)
    finally:
        cs.close()


def test_the_counts_say_which_rows_were_bisected():
    """cl_shade's counts of the shadow stage's work (the report's shading_stats): a row whose
    light is a step across the width (a board's edge along the tubes, its shadow across the
    middle) is bisected past three lines, and all its lines are counted as the bisected row's; one
    whose every line sees the same part (the edge across the tubes) takes three and is not; one
    the board cannot reach from P tests no line. Each row that tested lines walked the board, its
    one candidate. The paper's fixed lines (render.penumbra_lines 5) bisect nothing."""
    P, N = [0.2, 0.0, 0.0], [0.0, 0.0, 1.0]
    along = [[-3, 0.0, 1.0], [3, 0.0, 1.0], [3, 1.0, 1.0], [-3, 1.0, 1.0]]
    across = [[0.5, -1.0, 1.0], [3, -1.0, 1.0], [3, 1.0, 1.0], [0.5, 1.0, 1.0]]
    beside = [[-3, 2.0, 1.0], [3, 2.0, 1.0], [3, 3.0, 1.0], [-3, 3.0, 1.0]]
    for board, bisected in ((along, True), (across, False), (beside, None)):
        sc, cs = board_scene([board])
        try:
            case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
            case.engine(1e-3)
        finally:
            cs.close()
        st = case.stats
        if bisected is None:
            assert st["rows_tested"] == 0 and st["shadow_lines"] == 0, st
            continue
        assert st["rows_tested"] == 1 and st["row_candidates"] == 1, st
        if bisected:
            assert st["rows_bisected"] == 1 and st["bisected_lines"] == st["shadow_lines"] > 3, st
        else:
            assert st["rows_bisected"] == 0 and st["bisected_lines"] == 0, st
            assert st["shadow_lines"] == 3, st
    sc, cs = board_scene([along])
    try:
        _, _, _, st = shade_points(cs, sc, np.array([P]), np.array([N]), self_patch=None,
                                   settings={"penumbra_lines": 5, "threads": 1},
                                   want_radiance=False)
    finally:
        cs.close()
    assert st["shadow_lines"] == 5 and st["rows_bisected"] == 0, st


def test_the_counts_say_how_the_examinations_ended(teapot):
    """How the lines' examinations of sub-patches ended (shading_stats line_splits, line_leaves,
    line_hidden; the rest lay outside the lines' wedges): a board across the row, a
    parallelogram, has its crossing exact on every line that meets it, one leaf and no split; a
    ball of radius 30 mm (8 rational patches) whose silhouette hides a part of the tube is split
    to find the ends of its shadow, its chords leaves; on the floor in the teapot's penumbrae the
    far side of its body lies behind the near side, whose crossing is in the cover first: some
    sub-patches are found hidden already. No count exceeds the examinations."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    board = [[-3, -1.0, 0.2], [0.3, -1.0, 0.2], [0.3, 1.0, 0.2], [-3, 1.0, 0.2]]
    ball = sphere_nets((0.1, 0.0266, 0.4), 0.03)
    stats = {}
    for quads, nets, what in (([board], (), "board"), ([], ball, "ball")):
        sc, cs = board_scene(quads, nets=nets)
        try:
            case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
            case.engine(1e-3)
        finally:
            cs.close()
        stats[what] = case.stats
    stats["teapot"] = {}
    for case in floor_cases(*teapot, limit=4):
        case.engine(1e-3)
        for k, v in case.stats.items():
            stats["teapot"][k] = stats["teapot"].get(k, 0) + v
    for what, st in stats.items():
        ended = st["line_splits"] + st["line_leaves"] + st["line_hidden"]
        assert st["shadow_lines"] > 0 and 0 < ended <= st["line_nodes"], (what, st)
    b = stats["board"]
    assert b["line_splits"] == b["line_hidden"] == 0, b
    assert b["line_leaves"] == b["line_nodes"] == b["shadow_lines"], b
    assert stats["ball"]["line_splits"] > 0 and stats["ball"]["line_leaves"] > 0, stats["ball"]
    assert stats["teapot"]["line_hidden"] > 0, stats["teapot"]


def test_a_dim_row_beside_a_bright_one_takes_fewer_lines():
    """A row a thousand times dimmer than another that P sees too, both with a board's edge
    along the tubes casting a step across their width (cl_shade's shade_dim_after): shaded after
    the bright one, the dim row's mean is held to a share of the tolerance of P's light, not of its
    own, so it takes fewer lines than shaded alone (when its own light is all P has, and it is
    held to that), and P's illuminance stays within the tolerance of the two rows' references
    summed. The rigs are given dim first: the bright one is shaded first all the same."""
    P, N = [0.2, 0.0, 0.0], [0.0, 0.0, 1.0]
    along = [[-3, 0.001, 1.0], [3, 0.001, 1.0], [3, 1.0, 1.0], [-3, 1.0, 1.0]]
    sc, cs = board_scene([along], luminances=(10.0, 10000.0))
    try:
        dim, bright = sc.rigs
        refs = {}
        for tol in (1e-2, 1e-3):
            lines = {}
            for name, rigs in (("dim", [dim]), ("bright", [bright]), ("both", [dim, bright])):
                one = copy.copy(sc)
                one.rigs = rigs
                E, _, _, st = shade_points(cs, one, np.array([P]), np.array([N]),
                                           self_patch=None,
                                           settings={"tolerance": tol, "threads": 1},
                                           want_radiance=False)
                lines[name] = (E[0], st["shadow_lines"])
            assert lines["dim"][1] > 3, lines  # the step bisected on its own
            assert lines["both"][1] < lines["dim"][1] + lines["bright"][1], (tol, lines)
            for rig in (dim, bright):
                if (rig.luminance, tol) not in refs:
                    case = RowCase(sc, cs, rig, 0, P, N)
                    refs[rig.luminance, tol] = case.reference(tol)[0][0]
            ref = refs[dim.luminance, tol] + refs[bright.luminance, tol]
            assert abs(lines["both"][0] - ref) <= tol * ref, (tol, lines, ref)
            assert abs(lines["dim"][0] - refs[dim.luminance, tol]) <= tol * refs[dim.luminance,
                                                                                   tol]
    finally:
        cs.close()


def test_a_row_shaded_where_coherence_knows_the_others_takes_fewer_lines():
    """The dim row of test_a_dim_row_beside_a_bright_one_takes_fewer_lines shaded alone, its
    group the only one marked (as coherence asks where it interpolates the bright one's), given
    the bright row's light as other_E (cl_row_groups): held to a share of the tolerance of P's
    whole light, it takes fewer lines than without, and stays within the tolerance of that light
    of its dense reference; other_E 0 changes nothing."""
    from cylinderlight.render import shade_row_groups

    P, N = np.array([[0.2, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    along = [[-3, 0.001, 1.0], [3, 0.001, 1.0], [3, 1.0, 1.0], [-3, 1.0, 1.0]]
    sc, cs = board_scene([along], luminances=(10.0, 10000.0))
    try:
        dim, bright = sc.rigs
        group, mask = np.array([0, 1], np.int32), np.array([[True, False]])
        own, mat = np.array([-1], np.int32), np.array([-1], np.int32)
        for tol in (1e-2, 1e-3):
            settings = {"tolerance": tol, "threads": 1}
            refs = [RowCase(sc, cs, rig, 0, P[0], N[0]).reference(tol)[0][0]
                    for rig in (dim, bright)]
            got = {}
            for name, other in (("none", None), ("zero", 0.0), ("bright", refs[1])):
                gE, _, st = shade_row_groups(cs, sc, P, N, N, mat, own, settings, group, 2, mask,
                                             other_E=other)
                assert gE[0, 1] == 0.0
                got[name] = (gE[0, 0], st["shadow_lines"])
            assert got["zero"] == got["none"], got
            assert got["none"][1] > 3, got  # the step bisected to the dim row's own light
            assert got["bright"][1] < got["none"][1], (tol, got)
            assert abs(got["bright"][0] - refs[0]) <= tol * (refs[0] + refs[1]), (tol, got, refs)
            # eased by at most DIM_ROWS_SHARE (1/4) of the tolerance of the rest of the light
            assert abs(got["bright"][0] - refs[0]) <= tol * (refs[0] + 0.25 * refs[1])
            assert abs(got["none"][0] - refs[0]) <= tol * refs[0], (tol, got, refs)
        for bad in (np.nan, -1.0, np.inf):
            with pytest.raises(_clib.CLibError, match="point 0: row groups' other_E"):
                shade_row_groups(cs, sc, P, N, N, mat, own, {"threads": 1}, group, 2, mask,
                                 other_E=np.array([bad]))
    finally:
        cs.close()


def test_a_row_seen_through_a_slit_is_refined_unless_the_rest_of_the_light_outshines_it():
    """P sees its row only through a slit 2 cm wide across the tubes: the visibility's error
    estimate is large against the row's light, and refine_rows shades it again. Given a thousand
    times that light as other_E (the rows coherence interpolates at P), the row's estimate is
    weighed against the whole light, and it is not refined; it stays within the tolerance of the
    whole light of its dense reference."""
    from cylinderlight.render import shade_row_groups

    P, N = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 1.0]])
    boards = [[[-3, -1, 1.0], [0.0, -1, 1.0], [0.0, 1, 1.0], [-3, 1, 1.0]],
              [[0.02, -1, 1.0], [3, -1, 1.0], [3, 1, 1.0], [0.02, 1, 1.0]]]
    sc, cs = board_scene(boards)
    try:
        group, mask = np.array([0], np.int32), np.array([[True]])
        own, mat = np.array([-1], np.int32), np.array([-1], np.int32)
        tol = 1e-3
        ref = RowCase(sc, cs, sc.rigs[0], 0, P[0], N[0]).reference(tol)[0][0]
        got = {}
        for name, other in (("alone", None), ("outshone", 1000.0 * ref)):
            gE, _, st = shade_row_groups(cs, sc, P, N, N, mat, own, {"tolerance": tol,
                                         "threads": 1}, group, 1, mask, other_E=other)
            got[name] = (gE[0, 0], st["rows_refined"], st["line_nodes"])
        assert got["alone"][1] >= 1 and got["outshone"][1] == 0, got
        assert got["outshone"][2] < got["alone"][2], got
        assert abs(got["alone"][0] - ref) <= tol * ref, (got, ref)
        assert abs(got["outshone"][0] - ref) <= tol * 1001.0 * ref, (got, ref)
    finally:
        cs.close()


def test_tubes_seen_whole_beside_a_partly_hidden_one():
    """A row of three tubes, a narrow board across the middle one hiding a part of it from every
    line: the outer tubes are seen whole by every line (their light is the unshadowed row's,
    kept per tube while the lines are shaded: cl_tube_memo) and the middle one in two parts. The
    lines' light is as the reference's, which integrates every line's parts anew, to its own
    precision, with three lines."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    # the middle tube spans x in [-0.4, 0.4] at 2 m; the board at 1 m hides about [0.2, 0.3]
    sc, cs = board_scene([[[0.1, -1.0, 1.0], [0.15, -1.0, 1.0], [0.15, 1.0, 1.0],
                           [0.1, 1.0, 1.0]]], tubes=3)
    try:
        case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
        parts = case.parts(0.5 * (case.t[0] + case.t[1]), 1e-6)
        assert len(parts) == 4 and parts[0] == (sc.rigs[0].tube_x0[0], sc.rigs[0].tube_x1[0])
        assert parts[3] == (sc.rigs[0].tube_x0[2], sc.rigs[0].tube_x1[2])
        for tol in TOLS:
            err, lines = check(case, tol)
            assert err[0] <= 1e-7 and lines == 3, (tol, err, lines)
    finally:
        cs.close()


def test_oblique_edge_takes_its_midpoint_line():
    """A board's edge crossing the tubes obliquely: the end lines see the edge at two places, and
    the midpoint line is evaluated and agrees with their chord (the light is linear)."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    sc, cs = board_scene([[[0.0, -1.0, 1.0], [0.3, 1.0, 1.0], [3, 1.0, 1.0], [3, -1.0, 1.0]]])
    try:
        case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
        for tol in TOLS:
            err, lines = check(case, tol)
            assert err[0] <= tol and lines == 3, (tol, err, lines)
    finally:
        cs.close()


@pytest.mark.parametrize("reach", [0.2, 0.5, 0.8, 1.2])
def test_silhouette_tangent_inside_the_width(reach):
    """A disc whose silhouette seen from P is tangent to the axis inside the width (reach < 1:
    the share of the width its shadow covers): lines on one side of the tangent miss it, lines
    past it see its chord, growing as the square root of the offset from the tangent. The end
    lines see different parts. With reach 1.2 the tangent is just outside the width and both
    end lines see the disc, their chords far apart (the chord of the ends errs by 6e-3 there)."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    # the cap of a disc of radius 0.2 m at height 1 m, cut in strips parallel to the axis, dense
    # near its tip (the width is 0.026 m at the tube, 0.013 m at the disc)
    rad = 0.2
    tip = 0.5 * 0.013 * (1 - 2 * reach)
    ys = tip + 0.05 * np.linspace(0, 1, 41) ** 2
    half = np.sqrt(np.maximum(rad ** 2 - (ys - tip - rad) ** 2, 0.0))
    quads = [[[-half[j], ys[j], 1.0], [half[j], ys[j], 1.0], [half[j + 1], ys[j + 1], 1.0],
              [-half[j + 1], ys[j + 1], 1.0]] for j in range(len(ys) - 1)]
    within_tolerance(quads, P, N, reach)


def test_kink_between_equal_ends():
    """Two boards whose edges cross inside the width, moving opposite ways: the visible part ends
    at the nearer edge, a kink, and both end lines (mirror images) see the end at the same
    place while the lines between see it up to 13 mm further (the chord of the ends errs by
    2.4e-3): the midpoint is evaluated."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    sc, cs = board_scene([[[-0.7, -1.0, 1.0], [3, -1.0, 1.0], [3, 1.0, 1.0], [1.3, 1.0, 1.0]],
                          [[1.3, -1.0, 1.0], [3, -1.0, 1.0], [3, 1.0, 1.0], [-0.7, 1.0, 1.0]]])
    try:
        case = RowCase(sc, cs, sc.rigs[0], 0, P, N)
        ends = [case.parts(t, 1e-4) for t in case.t]
        assert len(ends[0]) == len(ends[1]) and np.allclose(ends[0], ends[1], rtol=0, atol=1e-12)
        for tol in TOLS:
            err, lines = check(case, tol)
            assert err[0] <= tol and lines >= 3, (tol, err, lines)
    finally:
        cs.close()


# -- end tracking (shade.c, penumbra.h): lines between two lines of the same structure taken from
# their ends' parabola; the reference walks every line with the clip method --------------------

def tracked_within_tolerance(quads, P, N, what, tubes=1, nets=(), tols=TOLS):
    """Row 0 of a board scene seen from P against the dense reference of the clip method's
    lines: the engine's mean within each tolerance of the unshadowed light. Returns the lines the
    engine tested and took from its tracked ends, per tolerance."""
    sc, cs = board_scene(quads, tubes, nets)
    try:
        case = RowCase(sc, cs, sc.rigs[0], 0, P, N, method="clip")
        counts = []
        for tol in tols:
            err, lines = check(case, tol)
            assert err[0] <= tol, (what, tol, err, lines)
            counts.append((lines, case.stats["tracked_lines"]))
        return counts
    finally:
        cs.close()


def sphere_nets(centre, R):
    """A sphere as 8 exact rational biquadratic patches: the quarter circle of its profile
    (weights 1, sqrt(2)/2, 1) turned about z by quarter circles, the tensor product of the two
    (weights multiplied); degenerate at the poles."""
    q = [(1.0, 0.0, 1.0), (1.0, 1.0, math.sqrt(0.5)), (0.0, 1.0, 1.0)]
    nets = []
    for up in (1.0, -1.0):
        for k in range(4):
            c, s = math.cos(k * math.pi / 2), math.sin(k * math.pi / 2)
            net = np.zeros((3, 3, 4))
            for i, (rx, rz, wi) in enumerate(q):       # the profile: radius rx, height rz
                for j, (ax, ay, wj) in enumerate(q):   # the turn: (ax, ay) turned by k quarters
                    x, y = c * ax - s * ay, s * ax + c * ay
                    p = np.array(centre) + R * np.array([rx * x, rx * y, up * rz])
                    net[i, j] = (*(wi * wj * p), wi * wj)
            nets.append(net)
    return nets


@pytest.mark.parametrize("centre", [(0.1, 0.0266, 0.4), (0.1, -0.0262, 0.4), (0.1, 0.0285, 0.6),
                                    (0.3, 0.0275, 0.4), (0.1, 0.004, 0.4)])
def test_curved_silhouette_across_the_width(centre):
    """A ball of radius 30 mm between P and the tube: its silhouette, a circle seen from P, hides
    a part of the tube whose ends move along curves as the lines go across the width, both made
    by the ball: the planes through P and the lines cut it in circles whose chords shrink toward
    its rim (the first two: from about 18 to 7 mm across the width, so the ends on the tube, 5
    times as far from P, move by 55 mm, as a square root), the next two with the rim inside the
    width (the lines past it miss the ball), the last with chords near its middle. The mean is
    within the tolerance, lines are
    taken from the tracked ends' model at some tolerance (it is used), and so it must be: taking
    every stretch of the same structure as tracked, the first two err by 1.8 and 1.0 tolerances
    at 1e-4."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    counts = tracked_within_tolerance([], P, N, centre, nets=sphere_nets(centre, 0.03))
    assert any(tracked > 0 for _, tracked in counts), counts


def test_sphere_nets_are_on_the_sphere():
    """sphere_nets' patches lie on the sphere (the test's occluder is what it says)."""
    from _shadows_util import eval_net
    centre, R = np.array([0.1, 0.2, 0.3]), 0.05
    g = np.linspace(0, 1, 7)
    for net in sphere_nets(centre, R):
        pts = eval_net(net, g, g).reshape(-1, 3)
        assert np.allclose(np.linalg.norm(pts - centre, axis=1), R, rtol=0, atol=1e-14)


@pytest.mark.parametrize("shift", [-0.4, 0.0, 0.35])
def test_end_crossing_a_tube_end_within_the_width(shift):
    """Three tubes: a board's oblique edge hides the middle tube's far part, and its shadow's end
    crosses that tube's upper end (x = 0.4) within the width, at `shift` of the half width from
    its middle: the lines on one side see the part end at the edge, the others at the tube's
    end (a kink in the light, and a change of the parts' structure, across which no stretch is
    tracked; the lines beside it may be). The kink is found to the tolerance."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    # the tube's upper end at 2 m is at x = 0.4; the edge at 1 m meets it at 0.2 at y = y0
    y0, slope = shift * 0.0065, 1.5
    x0 = 0.2 - slope * y0
    quad = [[x0 - slope, -1.0, 1.0], [3.0, -1.0, 1.0], [3.0, 1.0, 1.0], [x0 + slope, 1.0, 1.0]]
    tracked_within_tolerance([quad], P, N, shift, tubes=3)


@pytest.mark.parametrize("frac", [0.2, 0.37, 0.62])
def test_narrow_occluder_between_tracked_lines(frac):
    """A rod along the tubes whose shadow covers a tenth of the width from `frac` of it, beside
    the curved ends of a ball's shadow that the lines track (test_curved_silhouette_across_the_
    width's first ball): the lines at the width's ends and middle do not see the rod, but its box
    lies inside the width, so the panels end at its shadow's ends (width_edges) and no tracked
    stretch spans it. Missing it would give the lines in its shadow the 0.6 m of the tube it
    hides from them, 2e-2 of the row's light over the width."""
    P, N = [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    # the lines' offsets across the width at 1 m: y in [-0.0065, 0.0065]
    y = -0.0065 + 0.013 * frac
    rod = [[-0.4, y, 1.0], [-0.1, y, 1.0], [-0.1, y + 0.0013, 1.0], [-0.4, y + 0.0013, 1.0]]
    counts = tracked_within_tolerance([rod], P, N, frac,
                                      nets=sphere_nets((0.1, 0.0266, 0.4), 0.03))
    assert any(tracked > 0 for _, tracked in counts), counts
