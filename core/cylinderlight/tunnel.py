"""The light tunnel: parallel tubes on the planes of a prism around the part, fitted to the view.

A design studio judges a surface in a light tunnel, rows of parallel tubes on several planes (or an
arch) around the part, so that every visible point reflects some of them. A scene asks for one
with a lamp entry ``{"fit": "tunnel"}`` (docs/scene_format.md); at render time it becomes ordinary
rigs (C-planes of the paper's sec. 2), fitted to the camera and to the mirror directions of the
visible target samples:

1. the tubes' direction ``t`` lies in the image plane, at ``direction_deg`` from the camera's right
   toward its up; by default across the longest visible seams (``seam_direction``), else across
   the part's long axis in the image, turned by 90 or 45 degrees where more of the reflections
   then meet the side planes (``_choose_direction``);
2. in the cross-section perpendicular to ``t`` through the targets' centre, each sample's mirror
   ray R = 2 (N.V) N - V (the axis of the specular lobe of eq. (7)-(9)) leaves a circle of
   ``DISTANCE`` times the targets' radius at an angle phi; the tunnel spans the smallest arc of phi
   that holds the share of the rays to cover (or the whole circle), with a little to spare;
3. the arc is cut into facets of at most ``MAX_FACET_DEG``, crowded ones halved
   (``_facet_edges``), each a plane whose corners lie on the circle: one rig whose rows (at one
   pitch) fill the facet from corner to corner, so the rigs' tube areas (rows +- half a pitch,
   ``placement.rays_in_footprint``) tile the arc without a gap; the ``stripes`` tubes go to the
   facets mostly in proportion to the rays they receive, so the stripes are dense where the part
   is, and at least one to each, so none of the arc is dark;
4. the tubes' common length holds the share of the rays' crossings along ``t``, at most
   ``MAX_AXIAL_DEG`` from the cross-section (longer tubes would be hidden by the part itself from
   most points, and the shadow stage slows with them); where the rays left out run along the
   tubes, end caps (``_end_caps``) close the tunnel's ends; if the share covered still falls
   short, the shares are raised and the fit repeated. What stays uncovered is counted by cause
   in the report (``_uncovered_reasons``).

Coverage is what the fit promises and what the report states: the share of the target samples
whose mirror ray meets a fitted rig's tube area (``placement.rays_in_footprints``; between the
tubes counts).
Everything is in metres, as in a loaded ``Scene``.
"""
import copy
import math
import time

import numpy as np

from .camera import image_angle, image_basis
from .lamps import RigError, rig_from_dict
from .scene import SceneError

TUNNEL_KEYS = {"fit", "stripes", "direction_deg", "targets", "coverage", "diameter", "luminance",
               "kind", "name"}
DEFAULTS = {"stripes": 12, "coverage": 0.95, "luminance": 10000.0, "kind": "tube"}
#: the corners of the tunnel's planes lie on a circle of this many times the targets' radius about
#: its axis (the larger, the less a ray's start point matters and the longer the tubes)
DISTANCE = 4.0
#: largest angle one plane of the tunnel spans, seen from its axis
MAX_FACET_DEG = 30.0
#: the tubes' length is at most 2 tan(MAX_AXIAL_DEG) times the tunnel's distance: rays closer than
#: 90 - MAX_AXIAL_DEG to the tubes' direction leave through the ends (or meet the end caps)
MAX_AXIAL_DEG = 40.0
#: a tube's diameter as a share of its row pitch when the entry gives none: the lit share of a
#: stripe's period on a mirror-like surface
DUTY = 0.35
#: target samples the fit looks at (evenly spread over the image)
FIT_SAMPLES = 20000
#: the longer side of the visibility pass when the fit has none to reuse
FIT_SIDE = 200


class TunnelSpec:
    """A validated ``{"fit": "tunnel"}`` lamp entry (lengths in metres)."""

    def __init__(self, index, stripes, direction_deg, targets, coverage, diameter, luminance,
                 kind, name):
        self.index, self.stripes, self.direction_deg = index, stripes, direction_deg
        self.targets, self.coverage, self.diameter = targets, coverage, diameter
        self.luminance, self.kind, self.name = luminance, kind, name

    @property
    def where(self):
        return f"lamps[{self.index}]"


def is_tunnel(entry):
    """Whether a scene's lamp entry asks for a fitted tunnel rather than giving a rig."""
    return isinstance(entry, dict) and "fit" in entry


def spec_from_dict(entry, index, unit_m=1.0):
    """The TunnelSpec of lamp entry `index`; raises RigError naming the key."""
    where = f"lamps[{index}]"
    unknown = sorted(set(entry) - TUNNEL_KEYS)
    if unknown:
        raise RigError(f"{where}.{unknown[0]} is not a key of a fitted tunnel "
                       f"(allowed: {', '.join(sorted(TUNNEL_KEYS))})")
    if entry["fit"] != "tunnel":
        raise RigError(f"{where}.fit must be 'tunnel', got {entry['fit']!r}")

    def number(key, lo, hi, default, integer=False):
        v = entry.get(key, default)
        ok = not isinstance(v, bool) and isinstance(v, int if integer else (int, float))
        if not ok or not math.isfinite(v) or not lo <= v <= hi:
            kind = "a whole number" if integer else "a number"
            raise RigError(f"{where}.{key} must be {kind} in [{lo}, {hi}], got {v!r}")
        return v

    stripes = number("stripes", 1, 1000, DEFAULTS["stripes"], integer=True)
    coverage = float(number("coverage", 0.01, 1.0, DEFAULTS["coverage"]))
    direction = entry.get("direction_deg")
    if direction is not None:
        direction = float(number("direction_deg", -360.0, 360.0, None))
    targets = entry.get("targets")
    if targets is not None and (not isinstance(targets, list) or not targets or not all(
            isinstance(t, int) and not isinstance(t, bool) and t >= 0 for t in targets)):
        raise RigError(f"{where}.targets must be a list of object indices >= 0, got {targets!r}")
    diameter = entry.get("diameter")
    if diameter is not None:
        diameter = float(number("diameter", 0.0, 1e12, None)) * unit_m
        if not diameter > 0:
            raise RigError(f"{where}.diameter must be > 0")
    luminance = float(number("luminance", 0.0, 1e12, DEFAULTS["luminance"]))
    kind = entry.get("kind", DEFAULTS["kind"])
    if kind not in ("tube", "flat", "line"):
        raise RigError(f"{where}.kind must be one of flat, line, tube, not {kind!r}")
    name = entry.get("name")
    if name is not None and not isinstance(name, str):
        raise RigError(f"{where}.name must be a string")
    return TunnelSpec(index, stripes, direction, targets, coverage, diameter, luminance, kind,
                      name)


class TunnelFit:
    """A fitted tunnel: its rigs (scene-format dicts in metres), the share of the target samples
    covered, and the figures of the fit (``details``, JSON-ready)."""

    def __init__(self, spec, rigs, coverage, details):
        self.spec, self.rigs, self.coverage, self.details = spec, rigs, coverage, details


# -- the direction of the tubes ------------------------------------------------------------------
def _doubled_mean_angle(angles, weights):
    """The mean of axial directions (angles modulo pi) weighted: half the angle of the mean of
    the doubled angles' unit vectors, and the length of that mean (0: no preferred direction)."""
    c, s = (weights * np.cos(2 * angles)).sum(), (weights * np.sin(2 * angles)).sum()
    w = weights.sum()
    return 0.5 * math.atan2(s, c), (math.hypot(c, s) / w if w > 0 else 0.0)


def _principal_angle(x, y, w=None):
    """Angle of the principal axis of points (x, y) in the image (y up), and its anisotropy."""
    w = np.ones_like(x) if w is None else w
    mx, my = (w * x).sum() / w.sum(), (w * y).sum() / w.sum()
    cxx, cyy = (w * (x - mx) ** 2).sum(), (w * (y - my) ** 2).sum()
    cxy = (w * (x - mx) * (y - my)).sum()
    return 0.5 * math.atan2(2 * cxy, cxx - cyy), math.hypot(cxx - cyy, 2 * cxy) / max(
        cxx + cyy, 1e-300)


def seam_direction(key, mask):
    """The direction (radians from the image's right toward its up) of the longest visible seams
    among the target samples, or None when they show none: `key` (H, W) is the surface each
    sample sees (``render.surface_key``: a CAD face or a Bezier patch, -1 for none), `mask` the
    target samples. Each seam (the samples where one surface meets another) counts with its
    length (samples along it) and how straight it is (the anisotropy of its samples' spread),
    so a long straight seam outweighs a ring of short ones."""
    pairs, xs, ys = [], [], []
    for dy, dx in ((0, 1), (1, 0)):
        a, b = key[:key.shape[0] - dy, :key.shape[1] - dx], key[dy:, dx:]
        both = mask[:key.shape[0] - dy, :key.shape[1] - dx] & mask[dy:, dx:]
        seam = both & (a != b)
        iy, ix = np.nonzero(seam)
        lo, hi = np.minimum(a[seam], b[seam]), np.maximum(a[seam], b[seam])
        pairs.append(lo * (int(key.max()) + 2) + hi)
        xs.append(ix + 0.5 * dx)
        ys.append(-(iy + 0.5 * dy))
    pair = np.concatenate(pairs)
    if pair.size < 8:
        return None
    x, y = np.concatenate(xs).astype(float), np.concatenate(ys).astype(float)
    _, group = np.unique(pair, return_inverse=True)
    angles, weights = [], []
    for g in range(group.max() + 1):
        sel = group == g
        if sel.sum() < 4:
            continue
        angle, aniso = _principal_angle(x[sel], y[sel])
        angles.append(angle)
        weights.append(sel.sum() * aniso)
    if not angles or sum(weights) <= 0:
        return None
    angle, strength = _doubled_mean_angle(np.array(angles), np.array(weights))
    return angle if strength > 0.2 else None


def auto_direction(key, mask):
    """The default direction of the tubes (degrees from the camera's right toward its up) and
    why: across the longest visible seams, else across the targets' long axis in the image
    (stripes run along the tubes, so tubes across a seam make the stripes cross it)."""
    seam = seam_direction(key, mask)
    if seam is not None:
        return math.degrees(seam) + 90.0, "across the longest visible seams"
    iy, ix = np.nonzero(mask)
    if len(ix) < 3:
        return 0.0, "too few target samples to choose (the camera's right)"
    angle, aniso = _principal_angle(ix.astype(float), -iy.astype(float))
    if aniso < 0.05:
        return 0.0, "the part shows no long axis (the camera's right)"
    return math.degrees(angle) + 90.0, "across the part's long axis in the image"


def direction_across(cam, edge_direction):
    """direction_deg for tubes at right angles to an edge (3D direction) as the camera sees it:
    the stripes, which run along the tubes, then cross the edge (the workbench's "across this
    edge")."""
    return float(np.mod(image_angle(cam, edge_direction) + 90.0 + 180.0, 360.0) - 180.0)


# -- the fit ---------------------------------------------------------------------------------------
def _smallest_arc(phi, share):
    """(start, width) of the smallest arc of the circle holding `share` of the angles phi."""
    s = np.sort(np.mod(phi, 2 * math.pi))
    n = len(s)
    k = min(n, max(1, int(math.ceil(share * n - 1e-9))))
    ext = np.concatenate([s, s + 2 * math.pi])
    widths = ext[k - 1:k - 1 + n] - ext[:n]
    i = int(np.argmin(widths))
    return float(ext[i]), float(widths[i])


def _shortest_interval(x, share):
    """(lo, hi): the shortest interval holding `share` of the values x."""
    s = np.sort(x)
    n = len(s)
    k = min(n, max(1, int(math.ceil(share * n - 1e-9))))
    widths = s[k - 1:] - s[:n - k + 1]
    i = int(np.argmin(widths))
    return float(s[i]), float(s[i + k - 1])


def _apportion(total, mass):
    """Whole tube counts per facet, at least one each, in proportion to mass and adding up to
    `total` (or to the number of facets when that is more): the largest remainders get the
    tubes that rounding down leaves over."""
    raw = total * np.asarray(mass, float) / max(float(np.sum(mass)), 1e-300)
    rows = np.maximum(1, np.floor(raw)).astype(int)
    left = total - int(rows.sum())
    if left > 0:
        rows[np.argsort(-(raw - np.floor(raw)), kind="stable")[:left]] += 1
    return rows


class _Frame:
    """The tunnel's axis through `centre` along t, and its cross-section's axes b1 (the view's
    forward direction, made perpendicular to t) and b2 = t x b1, so that (b1, b2, t) is
    right-handed: the direction at angle phi is cos(phi) b1 + sin(phi) b2."""

    def __init__(self, centre, t, forward):
        self.c, self.t = centre, t / np.linalg.norm(t)
        b1 = forward - (forward @ self.t) * self.t
        self.b1 = b1 / np.linalg.norm(b1)
        self.b2 = np.cross(self.t, self.b1)

    def radial(self, phi):
        return math.cos(phi) * self.b1 + math.sin(phi) * self.b2


def _circle_angles(p, r, D):
    """Where the 2D rays p + s r (p inside the circle of radius D) leave it: angles, and which
    rays move in the cross-section at all."""
    a = (r * r).sum(1)
    moving = a > 1e-12
    b = 2 * (p * r).sum(1)
    c = (p * p).sum(1) - D * D
    s = (-b + np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))) / (2 * np.where(moving, a, 1.0))
    q = p + s[:, None] * r
    return np.arctan2(q[:, 1], q[:, 0]), moving


def _rig(origin, axis, across, rows, pitch, length, spec):
    """A scene-format rig (metres): `rows` rows at `pitch`, one tube of `length` per row."""
    dia = spec.diameter if spec.diameter else DUTY * pitch
    rig = {"frame": {"origin": origin.tolist(), "axis": axis.tolist(), "across": across.tolist()},
           "rows": int(rows), "row_pitch": float(pitch), "tubes_per_row": 1,
           "tube_length": float(length), "tube_gap": 0.0,
           "diameter": float(min(dia, 0.9 * pitch)), "luminance": spec.luminance}
    if spec.kind != "tube":
        rig["kind"] = spec.kind
    if spec.name:
        rig["name"] = spec.name
    return rig


#: a facet is not split narrower than this (degrees)
MIN_FACET_DEG = 1.0


def _facet_edges(rel, width, stripes):
    """The facets' edges (angles from the arc's start): facets of at most MAX_FACET_DEG, and any
    holding more than 1.5 / stripes of the rays `rel` (sorted angles from the arc's start) halved
    until none does (or it is MIN_FACET_DEG wide): within a facet the rows are evenly spaced, so
    a facet where the rays crowd (a flat region of the part) must be narrow for its tubes to land
    where the rays are."""
    n0 = max(1, int(math.ceil(width / math.radians(MAX_FACET_DEG) - 1e-9)))
    edges = list(np.linspace(0.0, width, n0 + 1))
    limit = 1.5 / stripes * max(len(rel), 1)
    for _ in range(4 * stripes):
        counts = np.diff(np.searchsorted(rel, edges))
        widths = np.diff(edges)
        crowded = (counts > limit) & (widths > 2 * math.radians(MIN_FACET_DEG))
        if not crowded.any():
            break
        j = int(np.argmax(np.where(crowded, counts, -1)))
        edges.insert(j + 1, 0.5 * (edges[j] + edges[j + 1]))
    counts = np.diff(np.searchsorted(rel, edges))
    return np.array(edges), counts


def _facets(frame, D, phi, moving, share, stripes):
    """The prism's facets for the arc holding `share` of the rays' angles: [(n, s, h, y0, y1,
    rows)] (outward normal, direction of increasing phi, the facet's distance from the axis, its
    extent along s, its tube count), and the arc's figures. Every facet's corners lie on the
    circle of radius D, so neighbouring facets meet and their tube areas tile the arc."""
    start, width = _smallest_arc(phi[moving], share) if moving.any() else (0.0, 0.0)
    # a ray crossing the circle drifts in angle before it meets a facet inside it; spare a little
    margin = 0.05 * width + math.radians(MAX_FACET_DEG) * 0.25
    full = width + 2 * margin >= 2 * math.pi - math.radians(MAX_FACET_DEG)
    if full:
        start, width = start + 0.5 * width - math.pi, 2 * math.pi
    else:
        start, width = start - margin, width + 2 * margin
    rel = np.sort(np.mod(phi[moving] - start, 2 * math.pi))
    rel = rel[rel <= width]
    edges, counts = _facet_edges(rel, width, stripes)
    widths = np.diff(edges)
    # tubes per facet: mostly in proportion to the rays it receives, a little to its angle
    rows = _apportion(stripes, 0.9 * counts / max(counts.sum(), 1) + 0.1 * widths / width)
    facets = []
    for j in range(len(widths)):
        ac = start + 0.5 * (edges[j] + edges[j + 1])
        n = frame.radial(ac)
        s = np.cross(frame.t, n)  # increasing phi; t x s = -n: the tubes light the axis
        half = D * math.sin(0.5 * widths[j])
        facets.append((n, s, D * math.cos(0.5 * widths[j]), -half, half, int(rows[j])))
    return facets, {"arc_deg": math.degrees(width), "closed": bool(full),
                    "facets": len(widths), "circumradius_m": D}


def _facet_crossings(frame, facets, d, R):
    """Where the rays (start d from the axis' centre, direction R) cross the facets' planes along
    t, and whether between the facets' corners: two (rays, facets) arrays."""
    N = np.array([f[0] for f in facets])
    S = np.array([f[1] for f in facets])
    H = np.array([f[2] for f in facets])
    y0, y1 = np.array([f[3] for f in facets]), np.array([f[4] for f in facets])
    toward = R @ N.T
    h = H - d @ N.T
    ok = (toward > 1e-12) & (h > 0)
    k = np.where(ok, h / np.where(ok, toward, 1.0), 0.0)
    y = d @ S.T + k * (R @ S.T)
    inside = ok & (y >= y0) & (y <= y1)
    x = (d @ frame.t)[:, None] + k * (R @ frame.t)[:, None]
    return x, inside


def _end_caps(frame, x_lo, x_hi, half, ends, spec):
    """Rigs closing the tunnel's ends (planes across t at x_lo and x_hi, squares of side 2 half),
    tubes along b2, for the ends in `ends` (+1: x_hi, -1: x_lo): they catch the mirror rays that
    run nearly along the tubes."""
    rows = max(2, spec.stripes // 2)
    pitch = 2 * half / rows
    caps = []
    for e in ends:
        across = e * frame.b1  # axis x across = b2 x (e b1) = -e t: it lights into the tunnel
        x = x_hi if e > 0 else x_lo
        origin = frame.c + x * frame.t - half * frame.b2 + (-half + 0.5 * pitch) * across
        caps.append(_rig(origin, frame.b2, across, rows, pitch, 2 * half, spec))
    return caps


def _fit_direction(P, R, t, forward, spec, radius_floor):
    """Fit the tunnel around the rays P + s R (the target samples' mirror rays) with tubes along
    t; returns (rigs in metres, covered (n,) bool, in_arc (n,) bool: the rays that meet a
    facet's plane between its corners, whatever their crossing along t, figures)."""
    from .placement import rays_in_footprints

    lo, hi = P.min(axis=0), P.max(axis=0)
    frame = _Frame(0.5 * (lo + hi), t, forward)
    d = P - frame.c
    p = np.stack([d @ frame.b1, d @ frame.b2], axis=1)
    r = np.stack([R @ frame.b1, R @ frame.b2], axis=1)
    rho = max(float(np.sqrt((p * p).sum(1)).max()), radius_floor)
    D = DISTANCE * rho
    phi, moving = _circle_angles(p, r, D)
    half_len_cap = D * math.tan(math.radians(MAX_AXIAL_DEG))
    share = 1.0 - 0.25 * (1.0 - spec.coverage)
    best = None
    for _ in range(5):
        facets, figures = _facets(frame, D, phi, moving, share, spec.stripes)
        x, inside = _facet_crossings(frame, facets, d, R)
        in_arc = inside.any(axis=1)
        x_lo, x_hi = _shortest_interval(x[inside], share) if in_arc.any() else (-rho, rho)
        x_lo, x_hi = max(x_lo, -half_len_cap), min(x_hi, half_len_cap)
        pad = 0.02 * (x_hi - x_lo) + 0.05 * rho
        x_lo, x_hi = x_lo - pad, x_hi + pad
        rigs = [_rig(frame.c + h * n + (y0 + 0.5 * (y1 - y0) / m) * s + x_lo * frame.t,
                     frame.t, s, m, (y1 - y0) / m, x_hi - x_lo, spec)
                for n, s, h, y0, y1, m in facets]
        # a facet's rig's tube area is the facet (its rows +- half a pitch fill it corner to
        # corner) over the tubes' length
        covered = (inside & (x >= x_lo) & (x <= x_hi)).any(axis=1)
        figures["side_coverage"] = float(covered.mean())
        if covered.mean() < spec.coverage:
            # the rays left out along the tubes, by end: close the ends they leave through
            along = R @ frame.t
            ends = [e for e in (1, -1) if (~covered & (e * along > 0)).mean() > 0.002]
            if ends:
                caps = _end_caps(frame, x_lo, x_hi, figures["circumradius_m"], ends, spec)
                rigs += caps
                miss = np.flatnonzero(~covered)
                covered[miss] = rays_in_footprints(caps, P[miss], R[miss])
            figures["end_caps"] = len(ends)
        figures.update(distance_m=D, radius_m=rho, tubes=sum(r["rows"] for r in rigs),
                       length_m=x_hi - x_lo, share_sized_for=share)
        if best is None or covered.mean() > best[1].mean():
            best = (rigs, covered, in_arc, figures)
        if covered.mean() >= spec.coverage or share >= 1.0 - 1e-6:
            break
        share = 1.0 - 0.5 * (1.0 - share)
    return best


def _uncovered_reasons(R, t, covered, in_arc):
    """Why the uncovered samples are uncovered, counted by cause: mirror rays more than
    MAX_AXIAL_DEG out of the cross-section (nearly along the tubes: out of the tunnel's ends), rays
    that pass the facets' ends (the tubes' length holds the share asked for, not every ray), and
    rays where the tunnel's arc stops (the fit leaves out the fewest, farthest directions)."""
    along = np.abs(R @ t) > math.sin(math.radians(MAX_AXIAL_DEG))
    miss = ~covered
    causes = (
        ("along_tubes", miss & along,
         f"their mirror rays run within {90 - MAX_AXIAL_DEG:g} degrees of the tubes' direction "
         "and leave through the tunnel's ends (another direction_deg lights them)"),
        ("past_ends", miss & ~along & in_arc,
         "their mirror rays pass beyond the tubes' ends (the length holds the share asked for)"),
        ("outside_arc", miss & ~along & ~in_arc,
         "their mirror rays point where the tunnel's arc stops: the fit leaves out the fewest, "
         "farthest directions (a higher coverage reaches them)"))
    return {name: {"samples": int(sel.sum()), "why": why} for name, sel, why in causes
            if sel.any()}


def target_mask(scene, patch, spec):
    """The samples a tunnel is fitted to: its `targets` objects, or every object whose material
    has a specular term, or (a scene without one) every visible sample; and what was used."""
    from .placement import PlacementError, region_mask

    hit = patch >= 0
    if spec.targets is not None:
        bad = [t for t in spec.targets if t >= len(scene.objects)]
        if bad:
            raise SceneError(f"{spec.where}.targets: no object {bad[0]} (the scene has "
                           f"{len(scene.objects)})")
        try:
            return region_mask(scene, patch, objects=spec.targets), "the targets given"
        except PlacementError as e:
            raise SceneError(f"{spec.where}.targets: {e}") from None
    mask = region_mask(scene, patch)
    if mask.any():
        return mask, "every object with a specular material"
    return hit, "every visible object (no material in view has a specular term)"


def _choose_direction(candidates, P, R, forward, right, up, spec, floor):
    """The index of the first direction (degrees in the image) whose side planes alone reach the
    coverage; else of the one covering most (end caps included), the side planes' share breaking
    ties: the caps' stripes run across the others', so the fewer rays they take, the more
    uniform the picture."""
    best, best_key = 0, None
    for k, deg in enumerate(candidates):
        a = math.radians(deg)
        _, covered, _, figures = _fit_direction(P, R, math.cos(a) * right + math.sin(a) * up,
                                                forward, spec, floor)
        if figures["side_coverage"] >= spec.coverage:
            return k
        key = (round(covered.mean(), 3), figures["side_coverage"])
        if best_key is None or key > best_key:
            best, best_key = k, key
    return best


def fit(scene, spec, cam, hits):
    """Fit the tunnel `spec` to the view: `cam` the scene camera dict (metres) of the visibility
    pass `hits` (``visibility.trace``'s dict, at any antialias). Returns a TunnelFit."""
    from .placement import mirror_rays, view_directions
    from .render import surface_image

    t0 = time.perf_counter()
    # every s-th sample each way, for about 4 FIT_SAMPLES of them: what the fit looks at
    s = max(1, int(math.sqrt(hits["patch"].size / (4 * FIT_SAMPLES))))
    patch = hits["patch"][::s, ::s]
    mask, chosen = target_mask(scene, patch, spec)
    if not mask.any():
        raise SceneError(f"{spec.where}: no target sample is visible from the camera: the tunnel "
                       f"has nothing to be fitted to (lamps[{spec.index}].targets, camera)")
    forward, right, up = image_basis(cam)
    if spec.direction_deg is not None:
        candidates, reason = [spec.direction_deg], "given (direction_deg)"
    else:
        auto, reason = auto_direction(surface_image(scene.patches, patch), mask)
        candidates = [auto, auto + 90.0, auto + 45.0, auto - 45.0]
    idx = np.flatnonzero(mask.ravel())
    if len(idx) > FIT_SAMPLES:
        idx = idx[np.linspace(0, len(idx) - 1, FIT_SAMPLES).astype(np.int64)]
    P = hits["position"][::s, ::s].reshape(-1, 3)[idx]
    N = hits["normal"][::s, ::s].reshape(-1, 3)[idx]
    R = mirror_rays(N, view_directions(cam, P))
    floor = 1e-3 * max(scene.size(), 1e-9)
    if len(candidates) > 1:  # choose the direction on a tenth of the samples
        few = np.linspace(0, len(P) - 1, min(len(P), FIT_SAMPLES // 10)).astype(np.int64)
        k = _choose_direction(candidates, P[few], R[few], forward, right, up, spec, floor)
        candidates = [candidates[k]]
        if k > 0:
            reason += (f"; turned by {candidates[0] - auto:+g} degrees, where more of the "
                       "reflections meet the side planes")
    deg = candidates[0]
    a = math.radians(deg)
    t = math.cos(a) * right + math.sin(a) * up
    rigs, covered, in_arc, figures = _fit_direction(P, R, t, forward, spec, floor)
    share = float(covered.mean())
    details = {"lamps_index": spec.index, "direction_deg": round(float(np.mod(deg + 180, 360)
                                                                       - 180), 6),
               "direction_reason": reason, "stripes": spec.stripes,
               "targets": chosen, "samples": int(len(P)), "coverage": share,
               "coverage_target": spec.coverage, "rigs": len(rigs),
               **{name: (round(v, 6) if isinstance(v, float) else v)
                  for name, v in figures.items()},
               "uncovered": _uncovered_reasons(R, t, covered, in_arc),
               "time_s": round(time.perf_counter() - t0, 6)}
    if share < spec.coverage:
        details["short_of_target"] = (
            f"{100 * share:.1f} % covered, short of {100 * spec.coverage:.0f} %: see uncovered")
    return TunnelFit(spec, rigs, share, details)


def fit_hits(scene, cam, side=None):
    """A visibility pass for fitting without a render's: the camera `cam` (a settings.Camera) at
    a longer side of `side` pixels (default FIT_SIDE; never more than its own), antialias 1.
    Returns (hits, the camera used)."""
    from .placement import visible_samples

    k = min(1.0, (side or FIT_SIDE) / max(cam.width, cam.height))
    probe = copy.copy(scene)
    probe.camera = cam.replace(width=max(1, round(cam.width * k)),
                               height=max(1, round(cam.height * k)))
    return visible_samples(probe)


def resolve(scene, hits=None, cam=None):
    """The scene with its fitted tunnels as ordinary rigs (a shallow copy; the scene given is not
    changed) and the fits. hits/cam: a visibility pass to reuse (the render's own); without
    one a small pass of the scene's camera is made. A scene without tunnels is returned as is."""
    if not scene.tunnels:
        return scene, []
    if hits is None:
        if scene.camera is None:
            raise SceneError(f"{scene.tunnels[0].where}: a fitted tunnel needs the scene's camera "
                           "(camera is missing)")
        hits, cam = fit_hits(scene, scene.camera)
    fits = [fit(scene, spec, cam, hits) for spec in scene.tunnels]
    out = copy.copy(scene)
    out.rigs = list(scene.rigs)
    for f in fits:
        for j, r in enumerate(f.rigs):
            out.rigs.append(rig_from_dict(r, f"{f.spec.where} (fitted rig {j})"))
    out.tunnels = []
    return out, fits


def report_entries(fits, unit_m):
    """The report's keys for fitted tunnels: ``fitted_lamps`` (scene-format rigs in the scene's
    units, as a scene file would give them), ``coverage`` (the share of the target samples whose
    mirror ray meets a fitted rig's tube area; the least of the tunnels') and ``tunnel`` (each
    fit's figures)."""
    from .placement import rig_in_units

    return {"fitted_lamps": [rig_in_units(r, unit_m) for f in fits for r in f.rigs],
            "coverage": min(f.coverage for f in fits),
            "tunnel": [f.details for f in fits]}
