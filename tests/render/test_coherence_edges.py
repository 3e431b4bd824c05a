"""Image-space coherence in the C library (cl_shade_image) against every sample shaded exactly
(coherence_cell 1, itself held to cl_shade at each sample) on cells made to mislead it: shadow and
highlight edges narrower than a cell, two surfaces inside one cell."""
import numpy as np
import pytest

from _stability_util import make_scene, rig, scene_dict
from cylinderlight.clscene import CScene
from cylinderlight.render import render, shade_points

FLOOR = {"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "floor"}
CAM = {"eye": [0.3, -2.0, 1.7], "target": [0, 0, 0.0], "up": [0, 0, 1], "fov_y_deg": 36,
       "width": 48, "height": 36}
LAMPS = [rig(rows=3, pitch=0.45, origin=(-1.5, 0.45, 1.4), tubes=2, length=1.4, gap=0.2)]


def scene(objects, materials, tol=1e-3, cam=CAM, lamps=LAMPS):
    return make_scene(scene_dict(lamps, [FLOOR] + objects, materials, cam,
                                 {"antialias": 2, "tolerance": tol}))


def worst(coh, ref):
    """The largest relative error of coh against ref at lit pixels (above 1e-3 of the brightest),
    in illuminance and in radiance (R)."""
    out = {}
    for ch in ("illuminance.Y", "R"):
        a, b = coh.channels[ch].astype(float), ref.channels[ch].astype(float)
        lit = np.isfinite(b) & (b > 1e-3 * np.nanmax(b))
        out[ch] = float((np.abs(a - b)[lit] / b[lit]).max())
    return out


def test_every_sample_shaded_is_cl_shade_at_that_sample():
    """cell 1: the render's light at each sample is cl_shade's at its position, normal and view
    direction (computed here), the groups' float32 parts summed: E, diffuse rho / pi E and
    specular k0 S alike, radiance computed once."""
    mats = {"floor": {"diffuse": [0.6, 0.4, 0.2], "specular": 0.3, "exponent": 60},
            "box": {"diffuse": 0.5}}
    box = {"box": {"min": [-0.15, -0.1, 0.0], "max": [0.15, 0.1, 0.25]}, "material": "box"}
    cam = dict(CAM, width=24, height=18)
    sc = scene([box], mats, 1e-4, cam)
    res = render(sc, coherence_cell=1, antialias=1)
    from cylinderlight import camera as cammod, visibility
    cs = CScene(sc.patches)
    hits = visibility.trace(cs, cammod.camera_from_scene(sc.camera), aa=1)
    hit = hits["patch"] >= 0
    P, N, patch = hits["position"][hit], hits["normal"][hit], hits["patch"][hit]
    V = np.array(sc.camera["eye"]) - P
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    E, dif, spe, _ = shade_points(cs, sc, P, N, V, sc.patches.material[patch], patch,
                                  {"tolerance": 1e-4})
    cs.close()
    assert hit.mean() > 0.6
    for got, want in ((res.channels["illuminance.Y"][hit], E),
                      (res.channels["diffuse.R"][hit], dif[:, 0]),
                      (res.channels["diffuse.B"][hit], dif[:, 2]),
                      (res.channels["specular.G"][hit], spe[:, 1])):
        assert np.allclose(got, want, rtol=3e-6, atol=1e-9 * want.max()), np.abs(got - want).max()
    assert spe[:, 1].max() > 0.05 * dif[:, 0].max()  # a highlight in view


@pytest.mark.parametrize("cell", [16, 32])
def test_shadow_edges_narrower_than_a_cell(cell):
    """A thin slab's shadow on the floor, a few samples wide, crossing the cells obliquely, and
    the sharp shadow of a box's edge: the interpolated render stays within the tolerance (1.5 tol:
    an estimate) of every sample shaded."""
    mats = {"floor": {"diffuse": 0.5}, "slab": {"diffuse": 0.3}}
    slab = {"box": {"min": [-0.6, -0.02, 0.6], "max": [0.6, 0.02, 0.62]}, "material": "slab"}
    box = {"box": {"min": [0.2, -0.5, 0.0], "max": [0.5, -0.3, 0.05]}, "material": "slab"}
    sc = scene([slab, box], mats)
    coh, ref = render(sc, coherence_cell=cell), render(sc, coherence_cell=1)
    err = worst(coh, ref)
    assert max(err.values()) <= 1.5e-3, err
    assert coh.report["coherence"]["group_share_shaded"] < 0.6


@pytest.mark.parametrize("cell", [16, 32])
def test_highlight_edges_narrower_than_a_cell(cell):
    """A narrow Phong lobe (exponent 2000) on a glossy floor: each row's highlight is a stripe a
    few samples wide; within the tolerance of every sample shaded, in radiance."""
    mats = {"floor": {"diffuse": 0.05, "specular": 0.6, "exponent": 2000}}
    sc = scene([], mats)
    coh, ref = render(sc, coherence_cell=cell), render(sc, coherence_cell=1)
    spec = ref.channels["specular.R"]
    assert spec.max() > 10 * np.median(spec)  # a highlight, bright against the floor
    err = worst(coh, ref)
    assert max(err.values()) <= 1.5e-3, err


def test_two_surfaces_in_one_cell_are_never_blended():
    """A small bright box on a dark floor (its silhouette and its faces' edges inside cells), and
    bright strips lying on the floor, a sample or two wide, that most cells' test points miss: no
    cell is interpolated across a change of surface, so the render stays within the tolerance of
    every sample shaded, silhouettes and strips included."""
    mats = {"floor": {"diffuse": 0.05}, "box": {"diffuse": 0.9, "specular": 0.2, "exponent": 30}}
    box = {"box": {"min": [-0.07, -0.05, 0.0], "max": [0.07, 0.05, 0.12]}, "material": "box"}
    strips = [{"quad": [[x, -0.8, 0.002], [x + 0.012, -0.8, 0.002], [x + 0.05, 0.6, 0.002],
                        [x + 0.038, 0.6, 0.002]], "material": "box"} for x in (-0.5, -0.31, 0.27)]
    sc = scene([box] + strips, mats)
    coh, ref = render(sc, coherence_cell=32), render(sc, coherence_cell=1)
    err = worst(coh, ref)
    assert max(err.values()) <= 1.5e-3, err
    pid = ref.channels["patch.id"]
    edge = np.zeros(pid.shape, bool)
    edge[:, 1:] |= pid[:, 1:] != pid[:, :-1]
    edge[1:] |= pid[1:] != pid[:-1]
    assert edge.sum() > 40  # many pixels on the surfaces' boundaries


@pytest.mark.parametrize("cell", [16, 32])
def test_edges_along_the_grid_halve_cells_across_them(cell):
    """Seen from straight above, the tubes along x: a slab's sharp shadow edges and penumbra
    kinks, the rows' highlight stripes on a glossy floor and a box's faces' edges on the floor all
    run along the image's rows or columns, where cells are halved across an edge only (the light
    varying across it alone, or the surface changing along one direction). The interpolated
    render stays within the tolerance (1.5 tol: an estimate) of every sample shaded, in
    illuminance and in radiance."""
    mats = {"floor": {"diffuse": 0.3, "specular": 0.4, "exponent": 300},
            "slab": {"diffuse": 0.6}}
    slab = {"box": {"min": [-0.7, -0.04, 0.5], "max": [0.7, 0.04, 0.52]}, "material": "slab"}
    box = {"box": {"min": [-0.35, -0.62, 0.0], "max": [0.25, -0.38, 0.06]}, "material": "slab"}
    cam = {"eye": [0.0, 0.0, 3.2], "target": [0.0, 0.0, 0.0], "up": [0, 1, 0], "fov_y_deg": 34,
           "width": 96, "height": 72}
    sc = scene([slab, box], mats, cam=cam)
    coh, ref = render(sc, coherence_cell=cell), render(sc, coherence_cell=1)
    spec = ref.channels["specular.R"]
    assert spec.max() > 10 * np.median(spec)  # highlight stripes on the floor
    err = worst(coh, ref)
    assert max(err.values()) <= 1.5e-3, err
    assert coh.report["coherence"]["group_share_shaded"] < 0.6
