"""Seam continuity measured from the exact reflection lines.

A G^k join of two surfaces gives reflection lines that are G^(k-1) across it (Klass 1980; Theisel
and Farin on characteristic curves): a G0 join (a normal kink) breaks the lines, a G1 join (a
curvature jump) kinks them, a G2 join leaves them tangent-continuous with a jump of their
curvature. At sample points of a seam the reflection map S (reflection.py) is evaluated on both
sides with the exact patches and its jets, and four measures are taken:

- ``g0_break``: |S_a - S_b|, the break of the reflection lines, in row pitches;
- ``g1_kink_deg``: the angle between the two sides' reflection lines (the level lines of S);
- ``g2_jump``: |k_a - k_b| / max(|k_a|, |k_b|, 1 / size): the relative jump of the lines'
  curvature vectors (as space curves), size the diagonal of the scene's patches;
- ``normal_jump_deg``: the angle between the two sides' normals, for reference.

A seam is G0 when its break or its normal jump exceeds the thresholds, else G1 when its kink does,
else G2 (THRESHOLDS, the round-off that the exact evaluation reaches, with a wide margin; see
docs/seams.md).

Seams are found between the Bezier patches' boundaries of untrimmed faces (CAD faces, or the
patches of a Bezier model): two boundary curves that coincide within MATCH_TOLERANCE of the
scene size; and along the trim loops of trimmed faces (cad_edges.py: their vertices within
TRIM_MATCH_TOLERANCE of another face). With ``bezier_seams`` the seams between the patches of one
face are measured too.
"""
import time

import numpy as np

from . import bezier, cad_edges, jets, reflection, trims

#: Defaults: a seam is G0 above either of the first two, G1 above the kink's (docs/seams.md)
THRESHOLDS = {"g0_break": 1e-7, "normal_jump_deg": 1e-6, "g1_kink_deg": 1e-6}
MATCH_TOLERANCE = 1e-7  # boundary curves closer than this share of the scene size coincide
TRIM_MATCH_TOLERANCE = 1e-6  # a trim loop's vertex this near another face lies on their edge
SIDES = ("u0", "u1", "v0", "v1")


def side_parameters(side, t):
    """Patch parameters (u, v) of the points t in [0, 1] along a side of [0, 1]^2."""
    t = np.asarray(t, dtype=np.float64)
    zero, one = np.zeros_like(t), np.ones_like(t)
    return {"u0": (zero, t), "u1": (one, t), "v0": (t, zero), "v1": (t, one)}[side]


def _inward(side, u, v, step):
    """The parameters stepped into the patch across a side (for the trim test)."""
    du = {"u0": step, "u1": -step}.get(side, 0.0)
    dv = {"v0": step, "v1": -step}.get(side, 0.0)
    return u + du, v + dv


def boundary_points(cp, side, m):
    """Points of a patch's side at m + 1 even parameters: (m + 1, 3)."""
    u, v = side_parameters(side, np.linspace(0.0, 1.0, m + 1))
    return bezier.evaluate(cp, u, v)


def project_to_side(cp, side, X, iterations=12, starts=64):
    """The parameter t of the point of a patch's side nearest each X (n, 3), and the distance:
    the nearest of `starts` + 1 even samples, then Gauss-Newton on (C(t) - X).C'(t) = 0."""
    grid = np.linspace(0.0, 1.0, starts + 1)
    C = boundary_points(cp, side, starts)
    t = grid[np.argmin(np.linalg.norm(X[:, None, :] - C[None], axis=2), axis=1)]
    k = 0 if side[0] == "v" else 1  # which derivative runs along the side
    for _ in range(iterations):
        u, v = side_parameters(side, t)
        p, pu, pv = bezier.derivatives(cp, u, v)
        d = (pu, pv)[k]
        step = np.einsum("ij,ij->i", p - X, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
        t = np.clip(t - step, 0.0, 1.0)
    u, v = side_parameters(side, t)
    return t, np.linalg.norm(bezier.evaluate(cp, u, v) - X, axis=1)


def _face_key(ps):
    """(object, face) of every patch: its CAD face, or the patch itself in a Bezier model."""
    return ps.object_index, ps.surface_face


def find_seams(ps, bezier_seams=False, tolerance=None, probe=8):
    """Pairs of patch sides that coincide: a list of (p, side_p, q, side_q), p < q, p's side
    sampled at `probe` points all within `tolerance` (default MATCH_TOLERANCE of the patches'
    size) of q's side or q's side's within it of p's (a side may cover part of the other)."""
    lo, hi = ps.bounds()
    tol = (tolerance if tolerance is not None else
           MATCH_TOLERANCE * max(float(np.linalg.norm(hi - lo)), 1e-300))
    obj, face = _face_key(ps)
    cps = [ps.control_points(p) for p in range(ps.n)]
    t_probe = (np.arange(probe) + 0.5) / probe
    owners, probes, polys, reach = [], [], [], []
    for p in range(ps.n):
        for s in SIDES:
            owners.append((p, s))
            probes.append(bezier.evaluate(cps[p], *side_parameters(s, t_probe)))
            polys.append(boundary_points(cps[p], s, 64))
            # a point of the side lies within half an arc between two vertices of its
            # polyline of one of them: within the longest chord, with a wide margin
            reach.append(np.linalg.norm(np.diff(polys[-1], axis=0), axis=1).max() + tol)
    blo = np.array([c.min(0) for c in polys]) - np.array(reach)[:, None]
    bhi = np.array([c.max(0) for c in polys]) + np.array(reach)[:, None]

    def on(a, b):
        """All of side a's probes on side b: a cheap necessary test, then the projection."""
        d = np.linalg.norm(probes[a][:, None, :] - polys[b][None], axis=2).min(axis=1)
        if np.any(d > reach[b]):
            return False
        q, r = owners[b]
        return bool(np.all(project_to_side(cps[q], r, probes[a])[1] <= tol))

    out = []
    for a, (p, s) in enumerate(owners):
        near = np.nonzero(np.all(blo[a + 1:] <= bhi[a], axis=1) &
                          np.all(bhi[a + 1:] >= blo[a], axis=1))[0] + a + 1
        for b in near:
            q, r = owners[b]
            if q == p or obj[p] != obj[q] or (not bezier_seams and face[p] == face[q]):
                continue
            if face[p] != face[q] and (ps.face[p] >= 0 or ps.face[q] >= 0):
                continue  # a trimmed face's edges come from its loops (cad_edges.py)
            if on(a, b) or on(b, a):
                out.append((p, s, q, r))
    return out, tol


def _inside_trim(ps, p, side, u, v):
    """Whether the points of patch p's side at (u, v) lie on its face (trim test just inside)."""
    f = ps.face[p]
    if f < 0:
        return np.ones(len(u), bool)
    uu, vv = _inward(side, u, v, 1e-4)
    d = ps.domain[p]
    return trims.point_in_loops(ps.loops_of_face(f), d[0] + uu * (d[1] - d[0]),
                                d[2] + vv * (d[3] - d[2]))


def seam_samples(ps, seam, n, tol):
    """Sample points of one seam: n even parameters on p's side (midpoints of n intervals) and,
    where the side runs beyond q's, of q's side projected back (a side covering part of the
    other); kept where they lie on both sides (within tol) and on both faces. Returns the
    parameters (u_p, v_p, u_q, v_q) (arrays) and the seam's length (the sampled side's length
    times the share of its samples kept)."""
    p, s, q, r = seam
    cp, cq = ps.control_points(p), ps.control_points(q)
    t = (np.arange(n) + 0.5) / n
    up, vp = side_parameters(s, t)
    tq, dist = project_to_side(cq, r, bezier.evaluate(cp, up, vp))
    keep = dist <= tol
    if keep.sum() < n // 2:  # p's side is the longer one: sample q's side instead
        uq, vq = side_parameters(r, t)
        tp, dist = project_to_side(cp, s, bezier.evaluate(cq, uq, vq))
        up, vp = side_parameters(s, tp)
        keep = dist <= tol
        sampled = side_length(cq, r)
    else:
        uq, vq = side_parameters(r, tq)
        sampled = side_length(cp, s)
    keep &= _inside_trim(ps, p, s, up, vp) & _inside_trim(ps, q, r, uq, vq)
    return up[keep], vp[keep], uq[keep], vq[keep], sampled * keep.sum() / n


def angle_deg(a, b, lines=False):
    """Angles (degrees) between unit vectors a and b (n, 3), of lines when `lines` (sign
    ignored): atan2(|a x b|, a.b), accurate at small angles (acos is not)."""
    c = np.einsum("ij,ij->i", a, b)
    s = np.linalg.norm(np.cross(a, b), axis=1)
    return np.degrees(np.arctan2(s, np.abs(c) if lines else c))


def measure_side_pair(cp_a, ua, va, cp_b, ub, vb, cam, frame, size):
    """The four measures at each sample (arrays), the points (side a) and S on side a."""
    Pa, Na, Sa, lit_a, _ = reflection.patch_stripe(cp_a, ua, va, cam, frame)
    Pb, Nb, Sb, lit_b, _ = reflection.patch_stripe(cp_b, ub, vb, cam, frame)
    _, ta, ka = reflection.line_geometry(Pa, Sa)
    _, tb, kb = reflection.line_geometry(Pb, Sb)
    na, nb = jets.values(Na), jets.values(Nb)
    mag_a, mag_b = np.linalg.norm(ka, axis=1), np.linalg.norm(kb, axis=1)
    return {"g0_break": np.abs(Sa.value - Sb.value),
            "g1_kink_deg": angle_deg(ta, tb, lines=True),
            "g2_jump": np.linalg.norm(ka - kb, axis=1) / np.maximum(
                np.maximum(mag_a, mag_b), 1.0 / size),
            "normal_jump_deg": angle_deg(na, nb, lines=True),
            "point": jets.values(Pa), "S": Sa.value, "ok": lit_a & lit_b}


def classify(m, thresholds):
    if m["g0_break"] > thresholds["g0_break"] or m["normal_jump_deg"] > thresholds[
            "normal_jump_deg"]:
        return "G0"
    if m["g1_kink_deg"] > thresholds["g1_kink_deg"]:
        return "G1"
    return "G2"


#: which measure locates the worst point of a seam of each class
WORST_BY = {"G0": "g0_break", "G1": "g1_kink_deg", "G2": "g2_jump"}
MEASURES = ("g0_break", "g1_kink_deg", "g2_jump", "normal_jump_deg")


def _edge_entry(scene, key, pieces, thresholds, unit_m, cam):
    """One edge of SEAMS.json from the measured samples of its pieces."""
    obj, fa, fb = key
    m = {k: np.concatenate([pc[k] for pc in pieces]) for k in MEASURES + ("point",)}
    entry = {"object": scene.objects[obj]["name"], "faces": [int(fa), int(fb)],
             "patches": sorted({int(x) for pc in pieces for x in pc["patches"]}),
             "length": float(sum(pc["length"] for pc in pieces)) / unit_m,
             "samples": int(len(m["g0_break"]))}
    if not entry["samples"]:
        entry.update({"class": None, "worst": None}, **{k: None for k in MEASURES})
        return entry
    worst = {k: float(np.max(m[k])) for k in MEASURES}
    cls = classify(worst, thresholds)
    i = int(np.argmax(m[WORST_BY[cls]]))
    pixel = project_pixel(cam, m["point"][i:i + 1])[0]
    entry.update({"class": cls}, **worst)
    entry["worst"] = {"point": (m["point"][i] / unit_m).tolist(), "pixel": pixel}
    return entry


def project_pixel(cam, X):
    from .camera import project

    return [[float(round(c, 3)) for c in xy] for xy in project(cam, X)]


def measure_seams(scene, samples=32, thresholds=None, bezier_seams=False, width=None,
                  curves=False, overlay=False):
    """SEAMS.json's content (docs/seams.md) for a scene (cylinderlight.scene.Scene): every seam
    found, sampled at `samples` points per pair of patch sides, measured where both sides are
    visible in the scene's camera (at `width` pixels, default the camera's) and the mirror ray of
    side a meets a rig's footprint (fitted tunnels included). Times each step (time_s). curves:
    also CURVES.json's content under "curves" (reflection_lines.py); overlay: the overlay
    picture (uint8 (H, W, 3), overlay_rgb) under "overlay"."""
    report, detail = _measure(scene, samples, thresholds, bezier_seams, width)
    if curves:
        report["curves"] = _curves(report, detail)
    if overlay:
        report["overlay"] = _overlay(report, detail)
    return report


def _curves(report, detail):
    """CURVES.json's content for the measured scene (its fitted rigs), timed in the report."""
    from .reflection_lines import reflection_lines

    t = time.perf_counter()
    out = reflection_lines(detail["scene"], detail["camera"])
    out["time_s"] = _took(report, "curves", t)
    return out


def _overlay(report, detail):
    """overlay_rgb, timed in the report."""
    t = time.perf_counter()
    rgb = overlay_rgb(report, detail)
    _took(report, "overlay", t)
    return rgb


def _took(report, step, t):
    """Record a step that started at t in the report's time_s (and its total)."""
    dt = time.perf_counter() - t
    times = report["time_s"]
    times[step] = round(dt, 6)
    times["total"] = round(times["total"] + dt, 6)
    return times[step]


def _measure(scene, samples, thresholds, bezier_seams, width):
    """(the report, the details the overlay draws: hits, camera, each edge's sample points)."""
    from . import placement, tunnel
    from .scene import SceneError

    if not (isinstance(samples, int) and samples >= 1):
        raise SceneError(f"seams: samples (--samples) must be an integer >= 1, got {samples!r}")
    bad = [k for k in (thresholds or {}) if k not in THRESHOLDS]
    if bad:
        raise SceneError(f"seams: unknown threshold {bad[0]!r} (known: {', '.join(THRESHOLDS)})")
    thresholds = dict(THRESHOLDS, **(thresholds or {}))
    times = {}
    t0 = time.perf_counter()
    hits, cam = placement.visible_samples(scene, width=width)
    times["visibility"] = time.perf_counter() - t0
    t = time.perf_counter()
    scene, _ = tunnel.resolve(scene, hits, cam)
    if not scene.rigs:
        raise SceneError("lamps: seams needs a rig (or a fitted tunnel) to reflect")
    times["fit"] = time.perf_counter() - t
    t = time.perf_counter()
    ps = scene.patches
    found, tol = find_seams(ps, bezier_seams)
    pieces = [(p, q) + seam_samples(ps, (p, s, q, r), samples, tol) for p, s, q, r in found]
    lo, hi = ps.bounds()
    pieces += cad_edges.trim_pieces(ps, TRIM_MATCH_TOLERANCE * float(np.linalg.norm(hi - lo)))
    times["find"] = time.perf_counter() - t
    t = time.perf_counter()
    size = float(np.linalg.norm(hi - lo))
    obj, face = _face_key(ps)
    frames = [reflection.StripeFrame(r) for r in scene.rigs]
    edges = {}
    for p, q, up, vp, uq, vq, length in pieces:
        key = (int(obj[p]),) + tuple(sorted((int(face[p]), int(face[q]))))
        piece = {"patches": (p, q), "length": length}
        cp, cq = ps.control_points(p), ps.control_points(q)
        X = bezier.evaluate(cp, up, vp)
        seen = _visible(hits["patch"], cam, X, face, obj, {int(face[p]), int(face[q])},
                        int(obj[p]))
        _, rig = reflection.stripe_samples(scene.rigs, cam, X, bezier.normal(cp, up, vp))
        use = seen & (rig >= 0)
        parts = []
        for k in np.unique(rig[use]):
            sel = use & (rig == k)
            m = measure_side_pair(cp, up[sel], vp[sel], cq, uq[sel], vq[sel], cam, frames[k],
                                  size)
            good = m["ok"] & np.all([np.isfinite(m[x]) for x in MEASURES], axis=0)
            parts.append({x: m[x][good] for x in MEASURES + ("point",)})
        for x in MEASURES + ("point",):
            piece[x] = np.concatenate([np.zeros((0, 3) if x == "point" else 0)] +
                                      [pt[x] for pt in parts])
        edges.setdefault(key, []).append(piece)
    keys = sorted(edges)
    out = [_edge_entry(scene, k, edges[k], thresholds, scene.unit_m, cam) for k in keys]
    times["measure"] = time.perf_counter() - t
    times["total"] = time.perf_counter() - t0
    report = {"format": "cylinderlight-seams/1", "edges": out, "thresholds": thresholds,
              "match_tolerance": tol / scene.unit_m, "samples_per_side": samples,
              "trim_match_tolerance": TRIM_MATCH_TOLERANCE * size / scene.unit_m,
              "bezier_seams": bool(bezier_seams), "rigs": len(scene.rigs),
              "time_s": {k: round(v, 6) for k, v in times.items()}}
    points = [np.concatenate([pc["point"] for pc in edges[k]]) for k in keys]
    return report, {"hits": hits, "camera": cam, "points": points, "scene": scene}


def side_length(cp, side):
    """The length of a patch's side (a 64-segment polyline, the seams' report figure)."""
    return float(np.linalg.norm(np.diff(boundary_points(cp, side, 64), axis=0), axis=1).sum())


def _visible(hit_patch, cam, X, face, obj, faces, o):
    """Whether the visible surface at each point's pixel belongs to one of the seam's faces."""
    from .camera import project

    xy = np.floor(project(cam, X)).astype(np.int64)
    h, w = hit_patch.shape
    inside = (xy[:, 0] >= 0) & (xy[:, 0] < w) & (xy[:, 1] >= 0) & (xy[:, 1] < h)
    pid = np.full(len(X), -1)
    pid[inside] = hit_patch[xy[inside, 1], xy[inside, 0]]
    ok = pid >= 0
    hit_face = np.where(ok, face[np.maximum(pid, 0)], -1)
    return ok & np.isin(hit_face, list(faces)) & (obj[np.maximum(pid, 0)] == o)


CLASS_RGB = {"G0": (230, 40, 30), "G1": (250, 160, 0), "G2": (40, 200, 60)}


def overlay_rgb(report, detail):
    """The overlay picture: the visible surface as a zebra of the reflection map (light where
    frac(S) < 1/2, a stripe per row pitch; dark grey where the mirror ray meets no rig), each
    edge's measured samples as dots in its class's colour (G0 red, G1 orange, G2 green) and its
    worst point as a white-ringed square."""
    from .camera import project

    hits, cam = detail["hits"], detail["camera"]
    S, _ = reflection.stripe_samples(detail["scene"].rigs, cam, hits["position"], hits["normal"])
    on = hits["patch"] >= 0
    img = np.where(on[..., None], reflection.zebra(S)[..., None], 0).repeat(3, axis=2)
    img = img.astype(np.uint8)
    h, w = img.shape[:2]

    def dot(x, y, r, rgb):
        x0, x1, y0, y1 = max(x - r, 0), min(x + r + 1, w), max(y - r, 0), min(y + r + 1, h)
        if x0 < x1 and y0 < y1:
            img[y0:y1, x0:x1] = rgb

    for e, pts in zip(report["edges"], detail["points"]):
        if e["class"] is None:
            continue
        for x, y in np.floor(project(cam, pts)).astype(int):
            dot(x, y, 1, CLASS_RGB[e["class"]])
        x, y = (int(c) for c in np.floor(e["worst"]["pixel"]))
        dot(x, y, 4, (255, 255, 255))
        dot(x, y, 2, CLASS_RGB[e["class"]])
    return img


def seams_command(args):
    """`cylinderlight seams SCENE.json -o SEAMS.json [--curves CURVES.json] [--png OVERLAY.png]
    ...` (cli.py)."""
    from . import imageio
    from .scene import load_scene

    scene = load_scene(args.scene)
    thresholds = {k: v for k, v in (("g0_break", args.g0_break),
                                    ("g1_kink_deg", args.g1_kink_deg),
                                    ("normal_jump_deg", args.normal_jump_deg)) if v is not None}
    report, detail = _measure(scene, args.samples, thresholds, args.bezier_seams, args.width)
    if args.curves:
        imageio.write_json(args.curves, _curves(report, detail))
    if args.png:
        imageio.write_png(args.png, _overlay(report, detail))
    times = report["time_s"]
    imageio.write_json(args.output, report)
    counts = {c: sum(e["class"] == c for e in report["edges"]) for c in ("G0", "G1", "G2")}
    unseen = sum(e["class"] is None for e in report["edges"])
    print(f"{len(report['edges'])} seams: {counts['G0']} G0, {counts['G1']} G1, {counts['G2']} G2"
          f", {unseen} not seen; wrote {args.output}"
          + (f" and {args.curves}" if args.curves else "") + f" ({times['total']:.2f} s)")


CLASS_RANK = {"G0": 0, "G1": 1, "G2": 2}
SAME_WITHIN = 0.01  # relative change of the deciding measure under which a seam is unchanged


def compare(before, after):
    """Edge by edge, what changed between two SEAMS reports (matched by object and faces): a list
    of {"object", "faces", "before", "after", "change"} with before/after {"class", and the
    measure that decides it} (None for an edge only in one of them) and change "better" (a higher
    class, or the same with its deciding measure down by more than SAME_WITHIN), "worse" (the
    reverse), "same", "new" or "gone"; worst changes first."""
    def key(e):
        return e["object"], tuple(e["faces"])

    def state(e):
        if e is None or e["class"] is None:
            return None
        m = WORST_BY[e["class"]]
        return {"class": e["class"], m: e[m]}

    a = {key(e): e for e in before["edges"]}
    b = {key(e): e for e in after["edges"]}
    out = []
    for k in sorted(set(a) | set(b)):
        sa, sb = state(a.get(k)), state(b.get(k))
        if sa is None or sb is None:
            change = "same" if sa == sb else ("new" if sa is None else "gone")
        elif sa["class"] != sb["class"]:
            change = "better" if CLASS_RANK[sb["class"]] > CLASS_RANK[sa["class"]] else "worse"
        else:
            m = WORST_BY[sa["class"]]
            ratio = sb[m] / sa[m] if sa[m] > 0 else (1.0 if sb[m] == 0 else np.inf)
            change = ("worse" if ratio > 1 + SAME_WITHIN else
                      "better" if ratio < 1 - SAME_WITHIN else "same")
        out.append({"object": k[0], "faces": list(k[1]), "before": sa, "after": sb,
                    "change": change})
    order = {"worse": 0, "gone": 1, "new": 2, "better": 3, "same": 4}
    return sorted(out, key=lambda c: order[c["change"]])
