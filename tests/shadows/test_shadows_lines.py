"""The shadow stage inside cl_shade with the penumbra option (several linear sources per tube).

The lines of one point share work in cl_shade: P's parameters on its own patch are found once for
all its rows and lines, and a line whose visible parts equal the previous line's reuses its light.
With the pencil method the lines of one (point, row) pair also share their walk (each starts where
the previous one stopped, clipping to the wedge of the pair's scan planes: the pair's sector),
which moves their shadow ends within the tolerance. Each line must still get its own answer:
checked against brute-force rays cast along every offset line on its own, and against the lines
computed one call at a time (cl_line_visible)."""

import numpy as np
import pytest

import _shadows_util as U

from cylinderlight import _clib, illuminance, shadows

UP = np.array([0.0, 0.0, 1.0])
TOL = 1e-3


def shade(cs, rig, P, N, self_patch, lines, tol=TOL, method="pencil"):
    """Illuminance at the points from cl_shade with shadows, `lines` linear sources per tube."""
    P, N = _clib.f64(P).reshape(-1, 3), _clib.f64(N).reshape(-1, 3)
    sp = _clib.i32(self_patch)
    E = np.zeros(len(P))
    settings = _clib.ShadeSettings(shadows=1, specular=0, diffuse_model=0, threads=1, tol=tol,
                                   penumbra_lines=lines,
                                   shadow_method=_clib.SHADOW_METHODS[method])
    stats = _clib.shade(cs.handle, _clib.rig_array([rig.struct]), 1, None, 0, P, N, None, None,
                        sp, settings, E)
    return E, stats


def light(rig, row, P, N, ivs):
    return illuminance.row_illuminance(rig, row, P, N,
                                       visible=np.array(ivs).reshape(-1, 2)) if ivs else 0.0


def brute_line(P, N, rig, row, dy, dz, tris, samples, t_min=1e-9):
    """Visible intervals of the offset line by rays from P to `samples` points along its tubes:
    runs of unblocked samples, each end half a spacing beyond its last sample (within the tube)."""
    shift = dy * rig.across + dz * rig.normal
    span = rig.x1[-1] - rig.x0[0]
    xs = [np.linspace(a, b, max(2, int(samples * (b - a) / span)))
          for a, b in zip(rig.x0, rig.x1)]
    T = rig.axis_point(row, np.concatenate(xs)) + shift
    A, B = rig.axis_point(row, [rig.x0[0], rig.x1[-1]]) + shift
    vis = ((T - P) @ N > 0) & ~U.ray_blocked(P, T, U.relevant_triangles(P, A, B, tris), t_min)
    out, k = [], 0
    for (a, b), x in zip(zip(rig.x0, rig.x1), xs):
        v, k = vis[k:k + len(x)], k + len(x)
        h = 0.5 * (x[1] - x[0])
        edges = np.flatnonzero(np.diff(np.concatenate([[0], v.astype(int), [0]])))
        out += [(max(a, x[i] - h), min(b, x[j - 1] + h)) for i, j in zip(edges[::2], edges[1::2])]
    return out


@pytest.fixture(scope="module")
def teapot():
    nets, d = U.scene_nets("teapot_rows")
    return nets, U.cscene_of(nets), U.RigStruct.from_scene(d["lamps"][0]), U.tessellate(nets, 24)


def body_point(nets, p, s, t):
    g = U.eval_net(nets[p], [s - 1e-6, s, s + 1e-6], [t - 1e-6, t, t + 1e-6])
    P = g[1, 1]
    N = np.cross(g[2, 1] - g[0, 1], g[1, 2] - g[1, 0])
    N /= np.linalg.norm(N)
    return P, (-N if N @ np.array([P[0], P[1], 0.0]) < 0 else N)


def sample_points(nets, rng):
    """Floor points in and around the teapot's shadows, and points on its body (self patch)."""
    pts = [(np.array([*rng.uniform(-0.35, 0.35, 2), 0.0]), UP, len(nets) - 1) for _ in range(4)]
    while len(pts) < 6:  # body points facing up enough to see the rows
        p = int(rng.integers(4, 12))
        P, N = body_point(nets, p, *rng.uniform(0.1, 0.9, 2))
        if N[2] > 0.3:
            pts.append((P, N, p))
    return pts


def test_lines_against_rays(teapot):
    """cl_shade's illuminance with 3 lines per tube against the mean over the lines of the light
    over each line's brute-force visible parts (3000 rays per line, every line on its own, against
    a 24 x 24 tessellation of each patch, within 5e-5 of it; body points lift the rays' origin off
    it). The rays place each shadow end within half
    a spacing (0.43 mm, tol_x is 0.6 mm): the two agree to 0.1 % of the unshadowed light."""
    nets, cs, rig, tris = teapot
    rng = np.random.default_rng(11)
    pts = sample_points(nets, rng)
    E, stats = shade(cs, rig, [p[0] for p in pts], [p[1] for p in pts], [p[2] for p in pts], 3)
    penumbra = 0
    for k, (P, N, sp) in enumerate(pts):
        lift, t_min = (0.0, 1e-9) if sp == len(nets) - 1 else (2e-4, 1e-3)
        ref = free = 0.0
        for row in range(rig.row_offsets.size):
            free += illuminance.row_illuminance(rig, row, P, N)
            parts = [brute_line(P + lift * N, N, rig, row, dy, dz, tris, 3000, t_min)
                     for dy, dz in shadows.penumbra_offsets(rig.struct, row, P, N, 3)]
            # no lines: the row's width is all behind P's tangent plane
            ref += np.mean([light(rig, row, P, N, iv) for iv in parts]) if parts else 0.0
            penumbra += len({tuple(map(tuple, np.round(iv, 3))) for iv in parts}) > 1
        assert free > 0.0 and abs(E[k] - ref) <= 1e-3 * free, (k, P, E[k], ref, free)
    assert stats["rows_shadowed"] > 10 and penumbra >= 3  # shadows, and lines that differ


@pytest.mark.parametrize("method", ["clip", "pencil"])
def test_lines_match_single_line_calls(teapot, method):
    """The work shared between a point's lines changes nothing but the pair's shared walk does
    (the pencil method's, with more than one line): cl_shade equals the lines computed one
    cl_line_visible call at a time (no hint, no reuse), for 1, 3 and 5 lines, to rounding; the
    pencil method's pairs of 3 and 5 lines to the tolerance of the light (each line's ends within
    2 tol_x of their own: tests/shadows/test_shadow_method.py holds them so line by line)."""
    nets, cs, rig, _ = teapot
    rng = np.random.default_rng(4)
    pts = sample_points(nets, rng) + sample_points(nets, rng)
    shared = 0
    for lines in (1, 3, 5):
        E, _ = shade(cs, rig, [p[0] for p in pts], [p[1] for p in pts], [p[2] for p in pts],
                     lines, method=method)
        for k, (P, N, sp) in enumerate(pts):
            ref = free = 0.0
            for row in range(rig.row_offsets.size):
                free += illuminance.row_illuminance(rig, row, P, N)
                offs = shadows.penumbra_offsets(rig.struct, row, P, N, lines)
                ref += np.mean([light(rig, row, P, N, shadows.line_visible(
                    cs, rig.struct, row, P, N, dy=dy, dz=dz, self_patch=sp, tol=TOL,
                    method=method)[0]) for dy, dz in offs]) if offs else 0.0
            if method == "pencil" and lines > 1:
                assert abs(E[k] - ref) <= TOL * free, (lines, k, E[k], ref, free)
                shared += abs(E[k] - ref) > 1e-9 * max(ref, 1.0)
            else:
                assert abs(E[k] - ref) <= 1e-9 * max(ref, 1.0), (lines, k, E[k], ref)
    assert method == "clip" or shared > 0  # the pairs' walks were shared


def curved_own_patch(surface):
    """A patch that hides parts of the rows from points on itself, its control net and the point
    and unit normal at (x, y): the parabolic trough z = y^2 (concave across), or the saddle
    z = (x^2 - y^2) / 2 (concave along x, convex along y), both exact quadratic Bezier patches."""
    if surface == "trough":
        return U.trough_net(), lambda x, y: (np.array([x, y, y * y]), np.array([0.0, -2 * y, 1.0]))
    net = U.quadric_net(0.5, -0.5)
    return net, lambda x, y: (np.array([x, y, 0.5 * (x * x - y * y)]), np.array([-x, y, 1.0]))


@pytest.mark.parametrize("surface", ["trough", "saddle"])
def test_own_patch_in_the_shading_matches_rays(surface):
    """Points on a curved patch that hides parts of the rows from them, shaded by cl_shade: there
    the parts of P's own patch about P, and the chain of halves below them, are kept for all the
    point's lines and rows (shadow.c's self_part_walk), where a single call walks each part. The
    illuminance, one line per tube, against the light over each line's brute-force visible parts
    (3000 rays along it against a 200 x 200 tessellation, from P lifted by 1e-5 along N), to
    0.1 % of the unshadowed light; some rows must be partly hidden by the patch itself."""
    net, at = curved_own_patch(surface)
    cs = U.cscene_of([net])
    height = {"trough": 1.5, "saddle": 0.6}[surface]  # low enough for the saddle to rise into
    rig = U.RigStruct([-1.5, 2.5, height], [1, 0, 0], [0, -1, 0], np.linspace(0, 5, 11), [0],
                      [3.0])
    tris = U.tessellate([net], 200)
    xy = {"trough": [(0.1, -0.4), (0.5, -0.7), (-0.3, 0.3), (0.8, 0.6)],
          "saddle": [(0.3, 0.5), (-0.4, 0.2), (0.6, -0.6), (-0.7, -0.3)]}[surface]
    pts = [at(x, y) for x, y in xy]
    P = np.array([p for p, _ in pts])
    N = np.array([n / np.linalg.norm(n) for _, n in pts])
    E, stats = shade(cs, rig, P, N, [0] * len(P), 1)
    hidden = 0
    for k in range(len(P)):
        ref = free = 0.0
        for row in range(rig.row_offsets.size):
            u = illuminance.row_illuminance(rig, row, P[k], N[k])
            free += u
            for dy, dz in shadows.penumbra_offsets(rig.struct, row, P[k], N[k], 1):
                iv = brute_line(P[k] + 1e-5 * N[k], N[k], rig, row, dy, dz, tris, 3000, 1e-4)
                lit = light(rig, row, P[k], N[k], iv)
                ref += lit
                hidden += lit < 0.99 * u
        assert free > 0.0 and abs(E[k] - ref) <= 1e-3 * free, (k, P[k], E[k], ref, free)
    assert hidden >= 2 and stats["rows_shadowed"] >= 2
