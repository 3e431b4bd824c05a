"""Lamp placement by counting reflected rays (the paper's sec. 6.1).

The paper fixes the slope of a reference plane (a ceiling or a wall, as in a design studio), counts
on a grid of that plane the mirror rays of every visible surface point, and puts C-planes where the
count exceeds a threshold. Hidden surfaces are removed first and shadows are ignored, "in order to
reduce shadow calculation time": only the visibility pass runs, no shading.

Here:
1. ``visible_samples`` traces the view (visibility only) and returns P, N, V per sample;
2. ``region_mask`` selects the samples that count: the specular ones by default, or chosen
   patches / objects / a pixel rectangle (the surfacer's reverse question "where must the rig be
   for its reflection to cover this region" is the same counting restricted to that region);
3. ``mirror_rays`` gives R = 2 (N.V) N - V, the centre of the Phong lobe of eq. (7)-(9);
4. ``count_hits`` intersects the rays with the reference plane and counts them per cell (bincount);
5. ``propose`` thresholds the count map smoothed over 3 x 3 cells (by default at the density
   whose cells hold ``coverage`` of the rays that reach the grid), splits the cells above it into
   8-connected components, and fits one rig per component:
   a rectangle aligned with the component's principal axes (count-weighted), tubes along the major
   axis unless asked otherwise, rows and pitch from the rectangle's width and a default pitch;
6. ``predict`` says which rays the proposed tubes catch (an ideal mirror ray meeting a tube), which
   is what the count predicts the specular channel will show.

Everything is in metres internally (as ``Scene``); rigs are written in the scene file's units.
"""
import copy
import math
import os
import time

import numpy as np

from .pictures import heat_colours

#: Lamp sizes used when the scene has no rig to copy them from (metres, cd/m^2): T8 tubes.
DEFAULT_PITCH = 0.15
DEFAULT_DIAMETER = 0.026
DEFAULT_LUMINANCE = 10000.0

#: Largest grid side in cells (the cell grows when a window would need more).
MAX_CELLS = 1024
MAX_PLANE_DISTANCE_M = 1e6  # a reference plane's coordinates: no lamp lights from farther
# Memory per sample of the visibility pass and the counting: 144-148 B (teapot_rows from 640 x 480
# to 1280 x 960, the growth of the peak resident size: `.venv/bin/python bench/bench_memory.py`);
# taken as 200.
BYTES_PER_SAMPLE = 200


class PlacementError(ValueError):
    """A placement that cannot be made (no sample in the region, no ray reaching the plane)."""


def _unit(v, what):
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = float(np.linalg.norm(v))
    if not (np.all(np.isfinite(v)) and n > 0):
        raise PlacementError(f"{what} must be a finite non-zero vector, got {v.tolist()}")
    return v / n


class ReferencePlane:
    """The plane the C-planes slide on: a point, the unit normal ``n`` facing the surfaces (the side
    the tubes light), and in-plane axes ``e1``, ``e2`` with e1 x e2 = n.

    e2 is the plane's "up" (world +z projected) unless the plane is (nearly) horizontal, then e1 is
    world +x projected. Seen from the surfaces looking at the plane, e1 points right and e2 up: the
    hit-map picture uses that view."""

    def __init__(self, point, normal):
        self.point = np.asarray(point, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(self.point)):
            raise PlacementError(f"reference plane point must be finite, got {self.point}")
        self.n = _unit(normal, "reference plane normal")
        z = np.array([0.0, 0.0, 1.0])
        if abs(self.n @ z) < 0.99:
            self.e2 = _unit(z - (z @ self.n) * self.n, "plane up")
            self.e1 = np.cross(self.e2, self.n)
        else:
            x = np.array([1.0, 0.0, 0.0])
            self.e1 = _unit(x - (x @ self.n) * self.n, "plane right")
            self.e2 = np.cross(self.n, self.e1)

    @staticmethod
    def ceiling(height):
        """A horizontal plane at z = height lighting downward."""
        return ReferencePlane([0.0, 0.0, height], [0.0, 0.0, -1.0])

    @staticmethod
    def sloped(point, slope_deg, facing_azimuth_deg):
        """A plane through `point` tilted `slope_deg` from horizontal (0: ceiling, 90: wall) whose
        lit side faces the horizontal direction `facing_azimuth_deg` (degrees from +x toward +y)
        as it tilts."""
        s, a = math.radians(slope_deg), math.radians(facing_azimuth_deg)
        return ReferencePlane(point, [math.sin(s) * math.cos(a), math.sin(s) * math.sin(a),
                                      -math.cos(s)])

    def facing(self, x):
        """This plane with its normal turned toward x (its lit side facing the surfaces)."""
        if (np.asarray(x) - self.point) @ self.n >= 0:
            return self
        return ReferencePlane(self.point, -self.n)

    def coords(self, X):
        """In-plane coordinates (u, v) of points X (..., 3) (their projections)."""
        d = np.asarray(X) - self.point
        return np.stack([d @ self.e1, d @ self.e2], axis=-1)

    def world(self, uv):
        uv = np.asarray(uv, dtype=np.float64)
        return self.point + uv[..., :1] * self.e1 + uv[..., 1:2] * self.e2

    def intersect(self, P, R):
        """(uv (m, 2), ok (m,)): where the rays P + t R, t > 0, meet the plane coming from its lit
        side; ok is False for rays going away from it or starting behind it."""
        toward = R @ self.n
        h = (P - self.point) @ self.n  # height of P above the plane on the lit side
        ok = (toward < 0) & (h > 0)
        t = np.where(ok, h / np.where(ok, -toward, 1.0), 0.0)
        return self.coords(P + t[:, None] * R), ok

    def as_dict(self):
        return {"point": self.point.tolist(), "normal": self.n.tolist(), "e1": self.e1.tolist(),
                "e2": self.e2.tolist()}


class HitMap:
    """Counts of mirror rays per cell of a grid on a reference plane.

    counts[j, i] is the cell [u0 + i cell, u0 + (i+1) cell) x [v0 + j cell, v0 + (j+1) cell);
    nrays the rays of the region (every selected sample), nplane those meeting the plane, ngrid
    those counted in the grid."""

    def __init__(self, plane, counts, u0, v0, cell, nrays, nplane):
        self.plane = plane
        self.counts = counts
        self.u0, self.v0, self.cell = float(u0), float(v0), float(cell)
        self.nrays, self.nplane = int(nrays), int(nplane)

    @property
    def ngrid(self):
        return int(self.counts.sum())

    @property
    def shape(self):
        return self.counts.shape

    def cell_centres(self):
        """(u, v) of every cell centre, arrays shaped like counts."""
        nv, nu = self.counts.shape
        u = self.u0 + (np.arange(nu) + 0.5) * self.cell
        v = self.v0 + (np.arange(nv) + 0.5) * self.cell
        return np.meshgrid(u, v)

    def density(self):
        """Hits in the 3 x 3 cells around each cell: the count map smoothed so that a sparse map
        (few rays per cell) still gives connected regions rather than speckle."""
        p = np.pad(self.counts, 1)
        nv, nu = self.counts.shape
        return sum(p[j:j + nv, i:i + nu] for j in range(3) for i in range(3))

    def threshold_for(self, coverage):
        """The smallest density d (see ``density``) such that the cells of density at least d
        hold at least `coverage` of the rays in the grid (the densest cells first)."""
        if not 0 < coverage <= 1:
            raise PlacementError(f"coverage must be in (0, 1], got {coverage}")
        dens, c = self.density().ravel(), self.counts.ravel()
        order = np.argsort(-dens, kind="stable")
        held = np.cumsum(c[order])
        if held[-1] == 0:
            raise PlacementError("no reflected ray reaches the reference plane's grid")
        k = int(np.searchsorted(held, coverage * held[-1] - 0.5))
        return int(max(dens[order[k]], 1))


def mirror_rays(N, V):
    """Unit mirror directions R = 2 (N.V) N - V of unit normals N toward unit view directions V
    (both (m, 3)): the axis of the specular lobe of eq. (7)-(9)."""
    d = np.einsum("ij,ij->i", N, V)
    R = 2.0 * d[:, None] * N - V
    return R / np.linalg.norm(R, axis=1, keepdims=True)


def view_directions(cam, P):
    """Unit directions from the points P toward the eye (a scene camera dict, metres)."""
    if "ortho_height" in cam:
        f = cam["target"] - cam["eye"]
        return np.tile(-f / np.linalg.norm(f), (len(P), 1))
    V = cam["eye"][None, :] - P
    return V / np.linalg.norm(V, axis=1, keepdims=True)


def visible_samples(scene, width=None, height=None, aa=1, on_progress=None, cancel_event=None):
    """The visibility pass of the scene's camera (no shading), at width x height (a width alone
    keeps the camera's aspect): the hits dict of ``visibility.trace`` (arrays (H*aa, W*aa[, 3]))
    and the settings.Camera used."""
    from . import camera as cammod
    from . import visibility
    from .clscene import CScene
    from .render import check_memory
    from .scene import SceneError

    if scene.camera is None:
        raise SceneError("camera is missing: placement needs the view to place lamps for")
    cam = scene.camera
    if width and not height:  # the camera's aspect kept
        height = max(1, round(cam.height * int(width) / cam.width))
    cam = cam.replace(width=width or cam.width, height=height or cam.height)
    check_memory(cam.width * cam.height * aa * aa * BYTES_PER_SAMPLE,
                  f"placement's view of {cam.width} x {cam.height} pixels at antialias {aa} "
                  f"(camera.width, camera.height)")
    with CScene(scene.patches) as cscene:
        hits = visibility.trace(cscene, cammod.camera_from_scene(cam), aa=aa,
                                threads=scene.render.threads, on_progress=on_progress,
                                cancel_event=cancel_event)
    return hits, cam


def region_mask(scene, patch, patches=None, objects=None, pixels=None, aa=1):
    """Which samples count (boolean, shaped like the ``patch`` id array of the visibility pass).

    patches: patch indices; objects: object indices or names (scene.objects order); pixels:
    (x0, y0, x1, y1) a rectangle in pixel units of the image (sample centres inside it count).
    Criteria given together intersect. Without patches or objects, only samples whose material
    has a specular term count (a diffuse surface shows no reflection of the lamps)."""
    hit = patch >= 0
    ids = np.where(hit, patch, 0)
    mask = hit.copy()
    if patches is not None or objects is not None:
        chosen = np.zeros(scene.patches.n, bool)
        if patches is not None:
            p = np.asarray(list(patches), dtype=np.int64)
            if p.size and (p.min() < 0 or p.max() >= scene.patches.n):
                raise PlacementError(f"patch indices must be in 0..{scene.patches.n - 1}")
            chosen[p] = True
        if objects is not None:
            names = [o["name"] for o in scene.objects]
            for o in objects:
                k = names.index(o) if o in names else (
                    int(o) if isinstance(o, str) and o.isdigit() else o)
                if not isinstance(k, (int, np.integer)) or not 0 <= k < len(names):
                    raise PlacementError(f"no object {o!r} in the scene (objects: {names})")
                chosen |= scene.patches.object_index == k
        mask &= chosen[ids]
    else:
        spec = np.array([m.has_specular for m in scene.materials] or [False])
        mask &= spec[scene.patches.material[ids]] if scene.patches.n else False
    if pixels is not None:
        x0, y0, x1, y1 = (float(c) for c in pixels)
        sy, sx = np.indices(patch.shape)
        x, y = (sx + 0.5) / aa, (sy + 0.5) / aa
        mask &= (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    return mask


def default_plane(scene, P):
    """A ceiling through the first rig's origin, or without rigs one above the region at a height
    of the region's size (at least 1 m), as the paper's studio ceiling."""
    given = _given_rigs(scene)
    if given:
        z = float(np.asarray(given[0]["frame"]["origin"])[2]) * scene.unit_m
    else:
        size = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) if len(P) else 1.0
        z = float(P[:, 2].max()) + max(size, 1.0)
    return ReferencePlane.ceiling(z)


def count_hits(plane, P, R, cell, window=None):
    """The hit map of rays P + t R on `plane`: counts per cell of side `cell` (metres).

    window: (u0, v0, u1, v1) the part of the plane gridded (rays landing outside are not
    counted); default: centred on the foot of the points' centroid, half side twice the
    centroid's distance from the plane (rays up to 63 deg from its normal). The grid is then
    trimmed to the cells that received rays. Returns (HitMap, uv (m, 2), on_plane (m,))."""
    uv, ok = plane.intersect(P, R)
    if window is None:
        c = P.mean(axis=0)
        foot = plane.coords(c)
        half = 2.0 * max(abs(float((c - plane.point) @ plane.n)), cell)
        window = (foot[0] - half, foot[1] - half, foot[0] + half, foot[1] + half)
    wu0, wv0, wu1, wv1 = (float(w) for w in window)
    if not (wu1 > wu0 and wv1 > wv0 and cell > 0):
        raise PlacementError(f"empty grid window {window} or cell {cell}")
    inside = ok & (uv[:, 0] >= wu0) & (uv[:, 0] < wu1) & (uv[:, 1] >= wv0) & (uv[:, 1] < wv1)
    if not inside.any():
        raise PlacementError("no reflected ray of the region reaches the reference plane "
                             "inside the grid window (a vertical part's reflections miss a "
                             "ceiling: try --plane wall, or --fit tunnel)")
    q = uv[inside]
    cell = max(float(cell), float(np.max(q.max(axis=0) - q.min(axis=0))) / MAX_CELLS * 1.001)
    u0 = math.floor(q[:, 0].min() / cell) * cell
    v0 = math.floor(q[:, 1].min() / cell) * cell
    iu = np.minimum(((q[:, 0] - u0) / cell).astype(np.int64), MAX_CELLS - 1)
    iv = np.minimum(((q[:, 1] - v0) / cell).astype(np.int64), MAX_CELLS - 1)
    nu, nv = int(iu.max()) + 1, int(iv.max()) + 1
    counts = np.bincount(iv * nu + iu, minlength=nu * nv).reshape(nv, nu)
    return HitMap(plane, counts, u0, v0, cell, len(P), int(ok.sum())), uv, ok


def label_components(mask):
    """8-connected components of a boolean grid: int labels (-1 outside), 0..k-1 inside.

    Every cell starts with its flat index as label; each round takes the largest label among the
    3 x 3 neighbours, then jumps to the label of the cell its label names (that cell is in the
    same component and its label is no smaller), which halves the distance a label still has to
    travel; the labels are final when a round changes nothing."""
    nv, nu = mask.shape
    lab = np.where(mask, np.arange(nv * nu).reshape(nv, nu), -1)
    while True:
        p = np.pad(lab, 1, constant_values=-1)
        best = lab.copy()
        for dv in (-1, 0, 1):
            for du in (-1, 0, 1):
                best = np.maximum(best, p[1 + dv:1 + dv + nv, 1 + du:1 + du + nu])
        best = np.where(mask, best, -1)
        best = np.where(mask, best.ravel()[np.maximum(best, 0)], -1)
        if np.array_equal(best, lab):
            break
        lab = best
    _, out = np.unique(lab, return_inverse=True)
    out = out.reshape(nv, nu) - (1 if (~mask).any() else 0)
    return np.where(mask, out, -1)


def _given_rigs(scene):
    """The scene file's lamp entries that are rigs (not tunnels to fit), as written."""
    from .tunnel import is_tunnel

    return [e for e in (scene.source or {}).get("lamps") or [] if not is_tunnel(e)]


def _template(scene):
    """Tube sizes and photometry to copy (metres): the scene's first rig, or T8 defaults."""
    t = {"row_pitch": DEFAULT_PITCH, "diameter": DEFAULT_DIAMETER,
         "luminance": DEFAULT_LUMINANCE, "tube_length": None, "tube_gap": 0.0, "axis": None}
    lamps = _given_rigs(scene)
    if lamps:
        r, s = lamps[0], scene.unit_m
        t["diameter"] = float(r["diameter"]) * s
        if "row_pitch" in r and int(r.get("rows", 1)) > 1:
            t["row_pitch"] = float(r["row_pitch"]) * s
        elif len(r.get("row_offsets", [])) > 1:
            t["row_pitch"] = float(np.min(np.diff(np.sort(r["row_offsets"])))) * s
        length = float(r["tube_length"]) * s
        if "luminance" in r:
            t["luminance"] = float(r["luminance"])
        else:  # flux = pi^2 L d length for a Lambertian cylinder (SCENE_FORMAT, lamps)
            t["luminance"] = float(r["flux_lm"]) / (math.pi ** 2 * t["diameter"] * length)
        if int(r.get("tubes_per_row", 1)) > 1:
            t["tube_length"], t["tube_gap"] = length, float(r.get("tube_gap", 0.0)) * s
        t["axis"] = np.asarray(r["frame"]["axis"], dtype=np.float64)
    return t


def _direction_2d(orientation, plane, major, template_axis):
    """Unit tube direction in plane coordinates for an orientation choice."""
    if isinstance(orientation, str):
        if orientation == "major":
            return major
        if orientation == "minor":
            return np.array([-major[1], major[0]])
        if orientation == "template":
            if template_axis is None:
                return major
            d = np.array([template_axis @ plane.e1, template_axis @ plane.e2])
            if np.linalg.norm(d) < 1e-9:
                raise PlacementError("the first rig's tubes are perpendicular to the plane")
            return d / np.linalg.norm(d)
        raise PlacementError(f"orientation must be 'major', 'minor', 'template', an angle in "
                             f"degrees or a direction, got {orientation!r}")
    o = np.asarray(orientation, dtype=np.float64).reshape(-1)
    if o.size == 1:
        a = math.radians(float(o[0]))
        return np.array([math.cos(a), math.sin(a)])
    d = np.array([o @ plane.e1, o @ plane.e2])
    if o.size != 3 or np.linalg.norm(d) < 1e-9:
        raise PlacementError(f"tube direction {o.tolist()} is not a direction in the plane")
    return d / np.linalg.norm(d)


def fit_rig(hitmap, cells, template, orientation="major", min_rows=3):
    """One rig (scene-format dict, metres) covering the cells (boolean grid) of a hit map.

    The rectangle is aligned with the tube direction: the principal axis of the cells'
    count-weighted positions (or the chosen orientation); it bounds every corner of the cells.
    Rows are stacked across it at the template pitch (at least `min_rows`, the pitch shrinking to
    no less than 3 diameters when the rectangle is narrow), centred on it; tubes run its length,
    one tube per row or the template's tube modules."""
    plane = hitmap.plane
    U, V = hitmap.cell_centres()
    w = hitmap.counts[cells].astype(np.float64)
    xy = np.stack([U[cells], V[cells]], axis=1)
    mean = (w[:, None] * xy).sum(0) / w.sum()
    d = xy - mean
    cov = (w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(0) / w.sum()
    evals, evecs = np.linalg.eigh(cov)
    major = evecs[:, 1] if evals[1] > evals[0] * (1 + 1e-9) else np.array([1.0, 0.0])
    ax = _direction_2d(orientation, plane, major, template["axis"])
    ac = np.array([-ax[1], ax[0]])  # across = n x axis, so that axis x across = n (lit side)
    h = 0.5 * hitmap.cell
    corners = np.concatenate([xy + [su * h, sv * h] for su in (-1, 1) for sv in (-1, 1)])
    a, b = corners @ ax, corners @ ac
    a0, a1, b0, b1 = a.min(), a.max(), b.min(), b.max()
    pitch, dia = template["row_pitch"], template["diameter"]
    width = b1 - b0
    rows = int(math.ceil(width / pitch - 1e-9)) + 1
    if rows < min_rows:
        pitch = max(width / (min_rows - 1), 3.0 * dia)
        rows = int(math.ceil(width / pitch - 1e-9)) + 1
    first = 0.5 * (b0 + b1) - 0.5 * (rows - 1) * pitch
    if template["tube_length"]:
        tl, gap = template["tube_length"], template["tube_gap"]
        n = max(1, int(math.ceil((a1 - a0 + gap) / (tl + gap) - 1e-9)))
    else:
        tl, gap, n = a1 - a0, 0.0, 1
    start = 0.5 * (a0 + a1) - 0.5 * (n * tl + (n - 1) * gap)
    axis = ax[0] * plane.e1 + ax[1] * plane.e2
    across = ac[0] * plane.e1 + ac[1] * plane.e2
    origin = plane.world(start * ax + first * ac)
    return {"frame": {"origin": origin.tolist(), "axis": axis.tolist(),
                      "across": across.tolist()},
            "rows": rows, "row_pitch": float(pitch), "tubes_per_row": n,
            "tube_length": float(tl), "tube_gap": float(gap), "diameter": float(dia),
            "luminance": float(template["luminance"])}


def propose(hitmap, template, threshold, orientation="major", min_rows=3, min_share=0.05,
            max_rigs=4):
    """Rigs (metres) over the connected regions of cells whose density (``HitMap.density``) is at
    least `threshold`: each is fitted to the region's cells that received rays, the fullest region
    first; regions holding less than `min_share` of the thresholded rays are dropped (the fullest
    is always kept), and at most `max_rigs` kept. Connectivity comes from the smoothed density, so
    a sparse map's neighbouring hit cells join one region. Regions whose rigs' rectangles would
    overlap are fitted with one rig together (no two rigs share a part of the plane).
    Returns (rigs, mask of the cells the rigs were fitted to)."""
    dens = hitmap.density()
    above = dens >= max(int(threshold), 1)
    if not (above & (hitmap.counts > 0)).any():
        raise PlacementError(f"no cell of the hit map has a density of {threshold} hits (most: "
                             f"{int(dens.max())})")
    lab = label_components(above)
    hit = above & (hitmap.counts > 0)
    weight = np.bincount(lab[hit], weights=hitmap.counts[hit], minlength=int(lab.max()) + 1)
    order = np.argsort(-weight, kind="stable")
    keep = [int(c) for i, c in enumerate(order[:max_rigs])
            if i == 0 or weight[c] >= min_share * weight.sum()]
    kept = hit & np.isin(lab, keep)
    groups = [[c] for c in keep]
    while True:
        rigs = [fit_rig(hitmap, hit & np.isin(lab, g), template, orientation, min_rows)
                for g in groups]
        pair = _overlapping(rigs, hitmap.plane)
        if pair is None:
            return rigs, kept
        # two C-planes cannot share the ceiling: their regions get one rig (a small region in
        # the bend of an L-shaped one is inside the L's rectangle)
        i, j = pair
        groups[i] += groups.pop(j)


def _footprint(rig, plane):
    """The corners (4, 2) of a rig's rectangle (see rays_in_footprint) in plane coordinates, in
    order around it."""
    origin, axis, across, x0, x1 = _rig_arrays(rig)
    half, top = 0.5 * float(rig["row_pitch"]), (int(rig["rows"]) - 1) * float(rig["row_pitch"])
    xy = ((x0[0], -half), (x1[-1], -half), (x1[-1], top + half), (x0[0], top + half))
    return plane.coords(np.array([origin + x * axis + y * across for x, y in xy]))


def _overlapping(rigs, plane):
    """The first pair (i, j), i < j, of rigs whose rectangles overlap (more than touch), or None:
    two convex polygons are disjoint when the edge normal of one of them separates them."""
    quads = [_footprint(r, plane) for r in rigs]
    for i in range(len(quads)):
        for j in range(i + 1, len(quads)):
            a, b = quads[i], quads[j]
            apart = False
            for q in (a, b):
                for k in range(4):
                    e = q[(k + 1) % 4] - q[k]
                    n = np.array([-e[1], e[0]])
                    pa, pb = a @ n, b @ n
                    tol = 1e-9 * np.abs(n).sum() * (np.abs(a).max() + np.abs(b).max() + 1.0)
                    if pa.max() <= pb.min() + tol or pb.max() <= pa.min() + tol:
                        apart = True
            if not apart:
                return i, j
    return None


def _rig_arrays(rig):
    f = rig["frame"]
    axis = np.asarray(f["axis"], dtype=np.float64)
    across = np.asarray(f["across"], dtype=np.float64)
    axis, across = axis / np.linalg.norm(axis), across / np.linalg.norm(across)
    n, L, g = int(rig["tubes_per_row"]), float(rig["tube_length"]), float(rig.get("tube_gap", 0))
    x0 = np.arange(n) * (L + g)
    return np.asarray(f["origin"], dtype=np.float64), axis, across, x0, x0 + L


def _rig_crossing(rig, P, R):
    """Where the rays P + t R (t > 0) cross the rig's C-plane from its lit side: (ok, x along the
    axis, y along across, R.across, |R.n|) in the rig's frame, x and y measured from its origin."""
    origin, axis, across, _, _ = _rig_arrays(rig)
    n = np.cross(axis, across)
    toward = R @ n
    h = (P - origin) @ n
    ok = (toward < 0) & (h > 0)
    t = np.where(ok, h / np.where(ok, -toward, 1.0), 0.0)
    X = P + t[:, None] * R - origin
    return ok, X @ axis, X @ across, R @ across, np.abs(toward)


def rays_on_rig(rig, P, R):
    """Which rays P + t R (t > 0) meet a tube of the rig (metres) from its lit side: the ideal
    mirror's view of the rig, as the count predicts it.

    A tube of radius r along `axis` through row line y_k: in the cross-section perpendicular to the
    axis the ray is a 2D line through the point where it meets the C-plane, and meets the circle
    iff its distance to the circle's centre, |y - y_k| |R.n| / |(R.across, R.n)|, is at most r;
    the nearest row decides. Along the axis the crossing point must lie on a tube (which ignores
    the tube's end caps' lean, at most r |R.axis| / |R.n|)."""
    _, _, _, x0, x1 = _rig_arrays(rig)
    ok, x, y, ra, rn = _rig_crossing(rig, P, R)
    rows, pitch = int(rig["rows"]), float(rig["row_pitch"])
    k = np.clip(np.round(y / pitch), 0, rows - 1) if rows > 1 else np.zeros_like(y)
    near = np.abs(y - k * pitch) * rn <= 0.5 * float(rig["diameter"]) * np.hypot(ra, rn)
    j = np.clip(np.searchsorted(x0, x, side="right") - 1, 0, len(x0) - 1)
    return ok & near & (x >= x0[j]) & (x <= x1[j])


def rays_in_footprint(rig, P, R):
    """Which rays meet the rig's rectangle (its tubes' length by its rows +- half a pitch)."""
    return rays_in_footprints([rig], P, R)


def rays_in_footprints(rigs, P, R):
    """Which rays meet any rig's rectangle (its tubes' length by its rows +- half a pitch), from
    its lit side: the rays' crossings of all the C-planes at once, as (rays, rigs) arrays."""
    if not rigs:
        return np.zeros(len(P), bool)
    arrays = [_rig_arrays(r) for r in rigs]
    O = np.array([a[0] for a in arrays])
    A = np.array([a[1] for a in arrays])
    B = np.array([a[2] for a in arrays])
    Nrm = np.cross(A, B)
    toward = R @ Nrm.T
    h = P @ Nrm.T - np.einsum("ij,ij->i", O, Nrm)
    ok = (toward < 0) & (h > 0)
    t = np.where(ok, h / np.where(ok, -toward, 1.0), 0.0)
    x = P @ A.T - np.einsum("ij,ij->i", O, A) + t * (R @ A.T)
    y = P @ B.T - np.einsum("ij,ij->i", O, B) + t * (R @ B.T)
    half = np.array([0.5 * float(r["row_pitch"]) for r in rigs])
    top = np.array([(int(r["rows"]) - 1) * float(r["row_pitch"]) for r in rigs])
    x0 = np.array([a[3][0] for a in arrays])
    x1 = np.array([a[4][-1] for a in arrays])
    return (ok & (x >= x0) & (x <= x1) & (y >= -half) & (y <= top + half)).any(axis=1)


def predict(rigs, P, R):
    """(on_tube, in_footprint): boolean per ray for a list of rigs (metres)."""
    on = np.zeros(len(P), bool)
    for r in rigs:
        on |= rays_on_rig(r, P, R)
    return on, rays_in_footprints(rigs, P, R)


class Proposal:
    """The result of ``place``: rigs (metres, scene-format dicts), the hit map, the threshold, the
    selected samples (mask over the visibility samples), the per-sample predictions and figures."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def rigs_in_units(self, unit_m):
        """The rigs with every length in the scene file's unit (luminance unchanged)."""
        return [rig_in_units(r, unit_m) for r in self.rigs]

    def hitmap_rgb(self):
        return hitmap_rgb(self.hitmap, self.rigs, self.threshold)


def rig_in_units(rig, unit_m):
    """A rig (metres) with its lengths in the unit `unit_m` (metres per unit, lamps.scale_rig),
    its lengths and frame rounded to 1e-9 of that unit so the file stays readable."""
    from .lamps import LENGTH_KEYS, scale_rig

    def tidy(x):
        return round(float(x), 9)

    out = scale_rig(rig, 1.0 / unit_m)
    out["frame"] = {k: [tidy(c) for c in v] for k, v in out["frame"].items()}
    for k in LENGTH_KEYS:
        if k in out:
            out[k] = tidy(out[k])
    return out


def place(scene, plane=None, cell=None, window=None, coverage=0.8, threshold=None,
          orientation="major", min_rows=3, min_share=0.05, max_rigs=4, patches=None,
          objects=None, pixels=None, width=None, height=None, aa=1, hits=None,
          on_progress=None, cancel_event=None):
    """Propose rigs for the scene's view by counting mirror rays on a reference plane (sec. 6.1).

    plane: a ReferencePlane (default ``default_plane``; turned to face the region); cell: grid
    cell side in metres (default half the row pitch); window: gridded part of the plane, see
    ``count_hits``; threshold: minimum hits in a cell's 3 x 3 neighbourhood (``HitMap.density``),
    default the one whose cells hold `coverage` of the rays in the grid; orientation:
    'major' | 'minor' | 'template' | degrees from e1 | a 3D direction; patches / objects / pixels:
    the region (``region_mask``; pixels in units of the camera at width x height); hits: a
    visibility pass to reuse (as ``visible_samples`` returns, with aa given). Returns a Proposal.
    """
    t0 = time.perf_counter()
    if hits is None:
        hits, cam = visible_samples(scene, width, height, aa, on_progress, cancel_event)
    else:
        height, width = (n // aa for n in hits["patch"].shape)
        cam = scene.camera.replace(width=width, height=height)
    t_vis = time.perf_counter()
    mask = region_mask(scene, hits["patch"], patches, objects, pixels, aa)
    if not mask.any():
        raise PlacementError("no visible sample in the region (nothing specular in view, or an "
                             "empty selection)")
    P = hits["position"][mask]
    N = hits["normal"][mask]
    R = mirror_rays(N, view_directions(cam, P))
    template = _template(scene)
    plane = (plane or default_plane(scene, P)).facing(P.mean(axis=0))
    cell = float(cell) if cell else 0.5 * template["row_pitch"]
    hitmap, _, _ = count_hits(plane, P, R, cell, window)
    thr = int(threshold) if threshold is not None else hitmap.threshold_for(coverage)
    rigs, cells = propose(hitmap, template, thr, orientation, min_rows, min_share, max_rigs)
    on, foot = predict(rigs, P, R)
    t_end = time.perf_counter()
    return Proposal(
        rigs=rigs, hitmap=hitmap, threshold=thr, cells=cells, hits=hits, mask=mask, on_tube=on,
        in_footprint=foot, camera=cam, aa=aa,
        figures={"samples": int(hits["patch"].size), "region_samples": int(mask.sum()),
                 "rays_on_plane": hitmap.nplane, "rays_in_grid": hitmap.ngrid,
                 "threshold": thr, "cells_fitted": int(cells.sum()),
                 "grid": list(hitmap.shape[::-1]), "cell_m": hitmap.cell,
                 "rigs": len(rigs),
                 "fraction_in_cells_fitted": float(hitmap.counts[cells].sum() / len(P)),
                 "fraction_in_footprint": float(foot.mean()),
                 "predicted_lit_fraction": float(on.mean()),
                 "time_s": {"visibility": round(t_vis - t0, 6),
                            "counting": round(t_end - t_vis, 6),
                            "total": round(t_end - t0, 6)},
                 "plane": plane.as_dict()})


# -- pictures ----------------------------------------------------------------------------------
def hitmap_rgb(hitmap, rigs=(), threshold=None, min_side=480):
    """The hit map as a picture seen from the surfaces (e1 right, e2 up): the square root of the
    count per cell in the colour map, cells under the threshold density dimmed, each proposed rig's
    rectangle outlined in white and its row lines in cyan."""
    nv, nu = hitmap.shape
    s = max(1, int(math.ceil(min_side / max(nu, nv))))
    s = min(s, max(1, 4096 // max(nu, nv)))
    c = hitmap.counts[::-1].astype(np.float64)  # image row 0 = the largest v
    img = heat_colours(np.sqrt(c / max(c.max(), 1.0)))
    if threshold is not None:
        dim = hitmap.density()[::-1] < threshold
        img = np.where(dim[..., None], (img * 0.55).astype(np.uint8), img)
    img = np.repeat(np.repeat(img, s, axis=0), s, axis=1)
    px = hitmap.cell / s
    iy, ix = np.indices(img.shape[:2])
    uv = np.stack([hitmap.u0 + (ix + 0.5) * px, hitmap.v0 + nv * hitmap.cell - (iy + 0.5) * px],
                  axis=-1)
    X = hitmap.plane.world(uv)
    for r in rigs:
        origin, axis, across, x0, x1 = _rig_arrays(r)
        x, y = (X - origin) @ axis, (X - origin) @ across
        pitch = float(r["row_pitch"])
        half, top = 0.5 * pitch, (int(r["rows"]) - 1) * pitch
        inside = (x >= x0[0]) & (x <= x1[-1]) & (y >= -half) & (y <= top + half)
        edge = inside & ((x < x0[0] + 1.5 * px) | (x > x1[-1] - 1.5 * px) |
                         (y < -half + 1.5 * px) | (y > top + half - 1.5 * px))
        k = np.clip(np.round(y / pitch), 0, int(r["rows"]) - 1)
        row = inside & (np.abs(y - k * pitch) < max(0.5 * px, 0.5 * float(r["diameter"])))
        img[row] = (img[row] // 2 + np.array([45, 115, 128], np.uint8))
        img[edge] = (255, 255, 255)
    return img


# -- scene files and the command line's plane ----------------------------------------------------
def scene_with_rigs(scene, rigs, out_path, add=False):
    """The scene file's dict (scene.source) with `rigs` (metres) in its `lamps` (replacing them,
    or after them with add=True), model paths made relative to the directory of out_path."""
    d = copy.deepcopy(scene.source)
    out_dir = os.path.dirname(os.path.abspath(out_path))
    for o in d.get("objects", []):
        for k in ("bpt", "cad"):
            if k in o and not os.path.isabs(o[k]):
                o[k] = os.path.relpath(os.path.join(scene.base_dir, o[k]), out_dir)
    new = [rig_in_units(r, scene.unit_m) for r in rigs]
    d["lamps"] = (list(d.get("lamps", [])) if add else []) + new
    return d


def plane_from_spec(spec, scene):
    """'ceiling' | 'ceiling:Z' | 'wall' | 'wall:D' | 'px,py,pz,nx,ny,nz' (scene units) -> plane
    or None (the default). A wall is vertical, faces the camera's horizontal view direction
    reversed, and stands D behind the camera target toward the eye (default: through the eye)."""
    if not spec:
        return None
    s = scene.unit_m
    kind, _, arg = str(spec).partition(":")

    def length(text):
        try:
            x = float(text) * s
        except ValueError:
            x = math.nan
        if not abs(x) <= MAX_PLANE_DISTANCE_M:
            raise PlacementError(f"--plane {spec!r}: {text!r} is not a distance within "
                                 f"{MAX_PLANE_DISTANCE_M:g} m")
        return x

    if kind == "ceiling":
        return ReferencePlane.ceiling(length(arg)) if arg else None
    if kind == "wall":
        cam = scene.camera
        if cam is None:
            raise PlacementError("a wall plane needs the scene's camera")
        h = cam["eye"] - cam["target"]
        h[2] = 0.0
        h = _unit(h, "the camera's horizontal view direction")
        dist = length(arg) if arg else float(h @ (cam["eye"] - cam["target"]))
        return ReferencePlane(cam["target"] + dist * h, -h)
    parts = str(spec).split(",")
    if len(parts) != 6:
        raise PlacementError(f"--plane must be 'ceiling[:Z]', 'wall[:D]' or 'px,py,pz,nx,ny,nz', "
                             f"got {spec!r}")
    try:
        normal = [float(x) for x in parts[3:]]
    except ValueError:
        raise PlacementError(f"--plane {spec!r}: nx,ny,nz must be numbers") from None
    return ReferencePlane(np.array([length(x) for x in parts[:3]]), normal)
