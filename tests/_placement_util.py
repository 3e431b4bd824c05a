"""Shared by the placement tests that render: the measure of how much of a region a rig lights.

The measure (stated once, used by the teapot and the shell1 tests): render the scene's view with
the rigs at antialias 1 (one sample per pixel, the same samples as the placement's visibility pass
at aa = 1), shadows off unless asked (the counting ignores shadows, as the paper's sec. 6.1 does);
a pixel of the region is *lit* when its specular luminance (mean of R, G, B) is at least
TAU * k0 * L, k0 its material's specular coefficient (mean over channels) and L the rigs'
luminance: the scene format's lobe shows a tube's full reflection at k0 * L, so TAU = 0.25 means a
tube is plainly seen in the mirror direction. The prediction is the fraction of the region's
samples whose ideal mirror ray meets a tube (placement.rays_on_rig).
"""
import copy

import numpy as np

from cylinderlight import lamps, placement
from cylinderlight.render import render

TAU = 0.25


def moved(rigs, distance):
    """The rigs translated by `distance` (metres) along their `across` direction."""
    out = []
    for r in rigs:
        r = copy.deepcopy(r)
        f = r["frame"]
        f["origin"] = (np.asarray(f["origin"]) + distance * np.asarray(f["across"])).tolist()
        out.append(r)
    return out


def width_of(rig):
    """A rig's extent across its rows (its footprint's width)."""
    return rig["rows"] * rig["row_pitch"]


def lit_map(scene, proposal, rigs, shadows=False):
    """(lit (H, W) boolean, specular luminance (H, W)) of the scene rendered with `rigs` (metres)
    in place of its own, on the proposal's camera, at one sample per pixel."""
    assert proposal.aa == 1
    s = copy.copy(scene)
    s.rigs = [lamps.rig_from_dict(r, f"lamps[{i}]", 1.0) for i, r in enumerate(rigs)]
    cam = proposal.camera
    res = render(s, width=cam["width"], height=cam["height"], antialias=1, shadows=shadows)
    spec = np.mean([res.channels["specular." + c] for c in "RGB"], axis=0).astype(np.float64)
    patch = res.channels["patch.id"].astype(np.int64)
    k0 = np.array([m.specular.mean() for m in scene.materials])
    k = np.where(patch >= 0, k0[scene.patches.material[np.maximum(patch, 0)]], 0.0)
    lum = {r["luminance"] for r in rigs}
    assert len(lum) == 1
    return spec >= TAU * k * lum.pop(), spec


def measures(scene, proposal, rigs=None, shadows=False):
    """(rendered lit fraction of the region, predicted fraction, predicted-lit samples rendered
    lit) for the proposal's rigs or other `rigs`."""
    rigs = proposal.rigs if rigs is None else rigs
    lit, _ = lit_map(scene, proposal, rigs, shadows)
    region = proposal.mask
    if rigs is proposal.rigs:
        on = proposal.on_tube
    else:
        hits = proposal.hits
        P = hits["position"][region]
        R = placement.mirror_rays(hits["normal"][region],
                                  placement.view_directions(proposal.camera, P))
        on = placement.predict(rigs, P, R)[0]
    got = lit[region]
    return float(got.mean()), float(on.mean()), float(got[on].mean()) if on.any() else 1.0
