"""Image-space coherence (cl_coherence, issue 6): samples interpolated only inside one surface and
within the tolerance of the exact values, checked against closed-form fields on synthetic grids and
against the exact render (every sample shaded) of a scene with shadows."""
import threading

import numpy as np
import pytest

from _stability_util import make_scene, rig, scene_dict
from cylinderlight import coherence
from cylinderlight._clib import Cancelled, CLibError
from cylinderlight.render import render


def run(key, f, tol=1e-3, cell=32, measure=None):
    """refine() on grid `key` with exact values f(y, x) -> (n, k) as one group; returns values
    (H, W, k), counts and the mask of samples shaded."""
    shaded = np.zeros(key.shape, bool)

    def shade(ys, xs, mask, progress):
        assert mask.all(), "the only group is asked for"
        assert not shaded[ys, xs].any(), "a sample was shaded twice"
        assert (key[ys, xs] >= 0).all(), "a sample without a surface was shaded"
        shaded[ys, xs] = True
        return f(ys, xs)[:, None, :]

    k = f(np.zeros(1, int), np.zeros(1, int)).shape[1]
    vals, counts = coherence.refine(key, shade, 1, k, tol, cell, measure)
    return vals[:, :, 0, :].astype(float), counts, shaded


def exact(key, f):
    Y, X = np.mgrid[0:key.shape[0], 0:key.shape[1]]
    v = f(Y.ravel(), X.ravel()).reshape(key.shape + (-1,))
    v[key < 0] = 0
    return v


def lambert(ys, xs):
    """Illuminance of a floor under a point light 300 samples up (cosine cubed law)."""
    r2 = (xs - 400.0) ** 2 + (ys - 250.0) ** 2 + 300.0 ** 2
    return (300.0 / r2 ** 1.5)[:, None] * 1e6


def test_smooth_field_is_interpolated_within_tolerance_from_few_samples():
    key = np.zeros((480, 640), int)
    for tol in (1e-2, 1e-3, 1e-4):
        vals, counts, shaded = run(key, lambert, tol)
        ref = exact(key, lambert)
        rel = np.abs(vals - ref) / ref
        # the test points sit where a bilinear interpolant errs most: the estimate holds
        assert rel.max() <= 1.5 * tol, (tol, rel.max())
        assert counts["samples_shaded"] == shaded.sum()
        assert counts["samples_shaded"] + counts["samples_interpolated"] == key.size
        # every exact pair counted once, by the level that asked for it: the lattice of cells
        # of 32 (16 x 21 samples of 480 x 640), then the cells' nodes and test points
        levels = counts["pairs_by_level"]
        assert sum(levels.values()) == shaded.sum() and levels["lattice"] == 16 * 21, levels
        assert all(k == "lattice" or k in ("32", "16", "8", "4", "2") for k in levels), levels
        if tol >= 1e-3:
            assert shaded.mean() < 0.05, shaded.mean()


def test_surfaces_are_never_interpolated_across_and_misses_never_shaded():
    """Two surfaces whose values differ by 1000 (a silhouette) and a hole of misses: any cell
    straddling them would err by ~1000; none does, and no miss is shaded or given a value."""
    H, W = 200, 300
    Y, X = np.mgrid[0:H, 0:W]
    key = np.where((X - 150) ** 2 + (Y - 100) ** 2 < 70 ** 2, 1, 0)
    key[20:40, 20:260] = -1  # a band of background
    key[150, 10:290] = 2     # a one-sample-thin surface (a wire seen edge-on)

    def f(ys, xs):
        return (lambert(ys, xs)[:, 0] + 1000.0 * key[ys, xs])[:, None]

    vals, counts, shaded = run(key, f, 1e-3)
    ref = exact(key, f)
    hit = key >= 0
    assert np.abs(vals - ref)[hit].max() <= 1.5e-3 * ref[hit].max()
    assert np.all(vals[~hit] == 0) and not shaded[~hit].any()
    assert shaded[150, 10:290].all(), "a thin surface is shaded at every sample"


def test_kink_and_step_are_refined_to_single_samples_across_them_only():
    """A shadow edge (a step) and a penumbra edge (a kink) across one surface: refined down to
    the samples beside them, and the interpolation error stays within the tolerance. Both run
    along a grid axis, so the cells about them are halved across them only: beside the step most
    samples are interpolated along it, from nodes on their own side."""
    key = np.zeros((256, 256), int)

    def f(ys, xs):
        return (100.0 + 50.0 * (xs > 100.5) + 0.8 * np.maximum(ys - 80.0, 0))[:, None]

    vals, counts, shaded = run(key, f, 1e-3)
    ref = exact(key, f)
    assert (np.abs(vals - ref) / ref).max() <= 1e-3
    # the step is not smoothed: the samples on both sides of it have their exact values (shaded,
    # or interpolated along the step from one side only, where the field is linear)
    assert np.allclose(vals[:, 99:103], ref[:, 99:103], rtol=1e-6, atol=0)
    # cells halved into quarters all the way down shade every sample beside the step, and 5.5 %
    # of all samples
    assert shaded[:, 100:102].mean() < 0.25 and shaded.mean() < 0.03, shaded.mean()


def test_biquadratic_field_is_reproduced_on_any_grid_shape():
    """A biquadratic field is reproduced exactly by the cells' biquadratic interpolants, whatever
    the grid's size: one row, one column, a single sample, sizes that are not powers of two, last
    cells one sample wide."""
    for H, W in ((1, 1), (1, 37), (29, 1), (2, 3), (17, 33), (100, 7), (34, 67)):
        key = np.zeros((H, W), int)

        def f(ys, xs):
            x, y = xs / 10.0, ys / 10.0
            return np.stack([1.0 + 2.0 * x + 3.0 * y + 0.5 * x * y + 0.3 * x * x * y * y
                             - 0.2 * x * x + 0.1 * y * y * x, 5.0 + xs], axis=1)

        vals, counts, _ = run(key, f, 1e-6, cell=8)
        assert counts["samples_interpolated"] > 0 or H * W <= 9 * 9 or min(H, W) <= 2, (H, W)
        # to the rounding of the float32 image channels
        assert np.allclose(vals, exact(key, f), rtol=1e-6, atol=1e-6), (H, W)
        assert counts["samples_shaded"] + counts["samples_interpolated"] == H * W


def three_groups(ys, xs):
    """Three groups of one channel: two smooth (biquadratic), one with a kink along x = 20.5."""
    x, y = xs / 8.0, ys / 8.0
    return np.stack([1 + 0.3 * x + 0.2 * y - 0.05 * x * y + 0.01 * x ** 2 * y ** 2,
                     2 - 0.1 * x ** 2 + 0.4 * y,
                     3 + np.abs(xs - 20.5) / 4.0], axis=1)[..., None]


def test_shaded_samples_keep_their_exact_values_and_others_the_biquadratic():
    """Three groups on a grid with a kink in one: every (sample, group) pair shaded keeps the
    exact value (float32), never one interpolated over it, and the pairs interpolated are the
    biquadratic of their cell, which is exact for the two smooth groups."""
    H, W = 33, 49
    key = np.zeros((H, W), int)

    asked = np.zeros((H, W, 3), bool)

    def shade(ys, xs, mask, progress):
        assert not (asked[ys, xs] & mask).any(), "a pair was shaded twice"
        asked[ys, xs] |= mask
        return three_groups(ys, xs)

    vals, counts = coherence.refine(key, shade, 3, 1, 1e-6, 16)
    Y, X = np.mgrid[0:H, 0:W]
    ref = three_groups(Y.ravel(), X.ravel()).reshape(H, W, 3).astype(np.float32)
    assert np.array_equal(vals[..., 0][asked], ref[asked])
    assert (~asked[..., :2]).sum() > 0.5 * H * W  # the smooth groups are mostly interpolated
    assert np.allclose(vals[..., :2, 0], ref[..., :2], rtol=1e-6, atol=1e-6)
    # the kinked group is shaded beside its kink, but not all along it (it is linear along the
    # kink, and the cells about it are halved across it only), and interpolated to the tolerance
    assert asked[:, 20:22, 2].any() and not asked[:, 20:22, 2].all()
    assert np.allclose(vals[..., 2, 0], ref[..., 2], rtol=3e-6, atol=0)
    assert counts["group_share_shaded"] == round(asked.mean(), 4)


def test_the_shading_is_told_what_is_known_of_the_groups_it_is_not_asked_for():
    """The grid of test_shaded_samples_keep_their_exact_values_and_others_the_biquadratic with
    with_known: at each sample shaded, the groups not asked for come with their values where they
    are known, shaded or interpolated (here the truth, the biquadratic being exact for the smooth
    groups), else 0, and the groups asked for with 0; beside the kink, where only the kinked group
    is shaded, the two smooth ones are known (the rest of the light a shading may weigh its
    tolerance against)."""
    H, W = 33, 49
    key = np.zeros((H, W), int)

    told = []

    def shade(ys, xs, mask, progress, known):
        assert known.shape == (len(ys), 3, 1) and np.all(known[mask] == 0)
        other = ~mask[..., None] & (known != 0)
        ref = three_groups(ys, xs)
        assert np.allclose(known[other], ref[other], rtol=1e-6, atol=0)
        alone = mask[:, 2] & ~mask[:, 0] & ~mask[:, 1]
        told.append((alone & other[:, 0, 0] & other[:, 1, 0]).sum())
        return ref

    vals, _ = coherence.refine(key, shade, 3, 1, 1e-6, 16, with_known=True)
    assert sum(told) > H, told  # the kinked group shaded alone beside its kink, many times
    Y, X = np.mgrid[0:H, 0:W]
    ref = three_groups(Y.ravel(), X.ravel()).reshape(H, W, 3)
    assert np.allclose(vals[..., 0], ref, rtol=3e-6)


def test_progress_follows_the_exact_shading_never_ahead_of_it():
    """The progress reported rises monotonically, reaches its end only when the work does, and is
    never ahead of the share of the exact shading done (counted here by the pairs asked for),
    though the coarse cells settle most samples long before the fine ones are shaded. The edges
    are oblique, so that the refinement goes deep (cells halved across an edge running along an
    axis settle it in a few passes, most of the work in the first)."""
    key = np.zeros((200, 240), int)
    calls, asked = [], [0]

    def f(ys, xs):
        return (100.0 + 50.0 * (xs + 0.4 * ys > 130.5) +
                0.8 * np.maximum(ys - 80.0 - 0.3 * xs, 0))[:, None, None]

    def shade(ys, xs, mask, progress):
        asked[0] += int(mask.sum())
        for d in (1, 2):  # the C library reports part of a call, then all of it
            progress(d, 2)
        return f(ys, xs)

    def on_progress(done, total):
        calls.append((done / total if total else 0.0, asked[0]))

    coherence.refine(key, shade, 1, 1, 1e-3, 32, on_progress=on_progress)
    frac = np.array([c[0] for c in calls])
    share = np.array([c[1] for c in calls]) / asked[0]
    assert np.all(np.diff(frac) >= 0) and frac[-1] == 1.0
    assert np.all(frac <= share + 1e-12), np.max(frac - share)  # so 1 only once all is asked
    # and it is not stuck near 0 either: half way through the exact work it shows a third at least
    assert frac[np.searchsorted(share, 0.5)] > 0.3, list(zip(frac, share))


def test_cell_one_shades_every_sample():
    key = np.zeros((30, 40), int)
    vals, counts, shaded = run(key, lambert, 1e-1, cell=1)
    assert shaded.all() and counts["samples_interpolated"] == 0
    assert np.allclose(vals, exact(key, lambert), rtol=1e-7, atol=0)


def test_measure_chooses_what_is_tested():
    """The error test watches the measure's quantities: a channel left out of it may be interpolated
    beyond the tolerance (here a wildly oscillating one), the measured one may not."""
    key = np.zeros((64, 64), int)

    def f(ys, xs):
        return np.stack([lambert(ys, xs)[:, 0], np.sin(xs * 1.3) + 2.0], axis=1)

    only_first = run(key, f, 1e-3, measure=(np.zeros(key.shape, int), np.array([[[1.0, 0.0]]])))
    both = run(key, f, 1e-3)
    ref = exact(key, f)
    assert (np.abs(only_first[0][..., 0] - ref[..., 0]) / ref[..., 0]).max() <= 1.5e-3
    assert np.abs(only_first[0][..., 1] - ref[..., 1]).max() > 0.1
    assert np.abs(both[0][..., 1] - ref[..., 1]).max() <= 1e-3 * 3.0 + 1e-6
    assert both[1]["samples_shaded"] > only_first[1]["samples_shaded"]


def test_cancel_stops_between_passes():
    key = np.zeros((64, 64), int)
    ev = threading.Event()
    ev.set()
    with pytest.raises(Cancelled):
        coherence.refine(key, lambda ys, xs, m, p: lambert(ys, xs)[:, None], 1, 1, 1e-3, 16,
                         cancel_event=ev)


FLOOR = {"quad": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], "material": "m"}
BOX = {"box": {"min": [-0.15, -0.1, 0.0], "max": [0.15, 0.1, 0.25]}, "material": "m"}
CAM = {"eye": [0.4, -2.2, 1.6], "target": [0, 0, 0.05], "up": [0, 0, 1], "fov_y_deg": 38,
       "width": 64, "height": 48}


@pytest.mark.parametrize("tol", [1e-2, 1e-3])
def test_render_with_coherence_matches_every_sample_shaded(tol):
    """A box casting penumbrae on a floor under three rows of tubes: the interpolated render is
    within the tolerance (1.5 tol: an estimate) of the render that shades every sample (whose shadows and light
    the shadow and diffuse tests check against brute force), at every lit pixel, in illuminance
    and radiance; and it shades fewer samples."""
    lamps = [rig(rows=3, pitch=0.4, origin=(-1.5, 0.4, 1.5), tubes=2, length=1.4, gap=0.2)]
    d = scene_dict(lamps, [FLOOR, BOX], camera=CAM,
                   render={"antialias": 2, "tolerance": tol})
    coh = render(make_scene(d), coherence_cell=32)
    ref = render(make_scene(d), coherence_cell=1)
    for ch in ("illuminance.Y", "R"):
        a, b = coh.channels[ch].astype(float), ref.channels[ch].astype(float)
        lit = np.isfinite(b) & (b > 1e-3 * np.nanmax(b))
        rel = np.abs(a - b)[lit] / b[lit]
        assert rel.max() <= 1.5 * tol, (ch, rel.max())
    c = coh.report["coherence"]
    assert c["group_share_shaded"] < 0.5, c
    assert ref.report["coherence"]["samples_interpolated"] == 0
    assert ref.report["coherence"]["group_share_shaded"] == 1.0
    assert coh.report["shading_stats"]["points"] >= c["samples_shaded"]


@pytest.mark.parametrize("tol", [1e-2, 1e-3])
def test_render_without_shadows_matches_every_sample_shaded(tol):
    """The preview (render.shadows off), whose rows coherence refines as one group: a glossy floor
    and box under three rows, each row with its own highlight on the floor and its own horizon on
    the box's sides, within the tolerance (1.5 tol: an estimate) of the render that shades every
    sample at every lit pixel, in illuminance and radiance, from fewer samples."""
    lamps = [rig(rows=3, pitch=0.4, origin=(-1.5, 0.4, 1.5), tubes=2, length=1.4, gap=0.2)]
    d = scene_dict(lamps, [FLOOR, BOX], camera=dict(CAM, width=128, height=96),
                   materials={"m": {"diffuse": 0.3, "specular": 0.2, "exponent": 200}},
                   render={"antialias": 2, "tolerance": tol, "shadows": False})
    coh = render(make_scene(d), coherence_cell=32)
    ref = render(make_scene(d), coherence_cell=1)
    assert coh.report["settings"]["shadows"] is False
    for ch in ("illuminance.Y", "R"):
        a, b = coh.channels[ch].astype(float), ref.channels[ch].astype(float)
        lit = np.isfinite(b) & (b > 1e-3 * np.nanmax(b))
        rel = np.abs(a - b)[lit] / b[lit]
        assert rel.max() <= 1.5 * tol, (ch, rel.max())
    assert np.nanmax(ref.channels["specular.R"]) > 0.1 * np.nanmax(ref.channels["R"])
    assert coh.report["coherence"]["samples_shaded"] < 0.5 * ref.report["coherence"][
        "samples_shaded"]


@pytest.mark.parametrize("row_groups", [1, 3])
def test_without_shadows_the_terms_are_refined_apart(monkeypatch, row_groups):
    """The preview refines each row group's diffuse and specular terms apart (cl_shade_image):
    a glossy floor's narrow highlights split the cells about them, where the diffuse light is
    smooth. Each term's picture (the diffuse and specular channels) stays within the tolerance of
    the render that shades every sample, relative to the pixel's radiance, and so does the
    illuminance: with the rows as one group (the render's choice) and in three (each row its own,
    two coherence groups each: the row groups' and coherence's indices differ). With one group,
    coherence counts (sample, term) pairs: more than the samples shaded (the terms apart), fewer
    than twice as many (not both at every sample)."""
    from cylinderlight import render as rendering
    monkeypatch.setattr(rendering, "image_group_limit", lambda settings: row_groups)
    lamps = [rig(rows=3, pitch=0.4, origin=(-1.5, 0.4, 1.5), tubes=2, length=1.4, gap=0.2)]
    tol = 1e-3
    d = scene_dict(lamps, [FLOOR, BOX], camera=dict(CAM, width=128, height=96),
                   materials={"m": {"diffuse": 0.3, "specular": 0.2, "exponent": 2000}},
                   render={"antialias": 2, "tolerance": tol, "shadows": False})
    coh = render(make_scene(d), coherence_cell=32)
    ref = render(make_scene(d), coherence_cell=1)
    R = ref.channels["R"].astype(float)
    lit = np.isfinite(R) & (R > 1e-3 * np.nanmax(R))
    for ch in ("diffuse.R", "specular.R"):
        err = np.abs(coh.channels[ch].astype(float) - ref.channels[ch].astype(float))[lit]
        assert (err / R[lit]).max() <= 1.5 * tol, (ch, (err / R[lit]).max())
    E, Er = coh.channels["illuminance.Y"].astype(float), ref.channels["illuminance.Y"]
    assert (np.abs(E - Er)[lit] / Er[lit]).max() <= 1.5 * tol
    assert np.nanmax(ref.channels["specular.R"]) > np.nanmax(ref.channels["diffuse.R"])
    c = coh.report["coherence"]
    pairs = sum(c["pairs_by_level"].values())
    if row_groups == 1:  # one group per term: as many pairs as samples if not apart
        assert c["samples_shaded"] < pairs < 1.7 * c["samples_shaded"], c


def test_groups_are_refined_only_along_their_own_edges():
    """Two groups of light, each with a kink of its own (a shadow edge of one row, of another
    across it, both oblique to the grid, so that the cells about them are quartered): refined apart, each group is shaded again only near its own kink, so fewer
    (sample, group) pairs are shaded than when the two are refined as one sum; the sum stays within
    the tolerance of the exact values either way, and no group is asked for twice at a sample."""
    key = np.zeros((200, 240), int)

    def parts(ys, xs):
        a = 100.0 + 0.9 * np.maximum(xs - 97.3 + 0.3 * ys, 0)
        b = 80.0 + 0.7 * np.maximum(131.6 - ys + 0.2 * xs, 0)
        return np.stack([a, b], axis=1)

    asked = np.zeros(key.shape + (2,), int)

    def shade(ys, xs, mask, progress):
        asked[ys, xs] += mask
        return parts(ys, xs)[:, :, None]

    vals, counts = coherence.refine(key, shade, 2, 1, 1e-3, 32)
    assert asked.max() == 1
    ref = exact(key, parts).sum(axis=2)
    total = vals[..., 0].astype(float).sum(axis=2)
    assert (np.abs(total - ref) / ref).max() <= 1.5e-3
    one_sum = run(key, lambda ys, xs: parts(ys, xs).sum(axis=1, keepdims=True), 1e-3)
    apart = asked.sum()
    together = 2 * one_sum[2].sum()
    assert apart < 0.75 * together, (apart, together)
    # group a is shaded again along its kink only: far from x = 97 it is interpolated
    assert asked[:, 140:, 0].mean() < 0.05 and asked[:, 140:, 1].mean() > asked[:, 140:, 0].mean()


def test_row_groups_give_each_rows_own_light():
    """cl_shade with row groups (what coherence per row asks for): each group's illuminance and
    specular integral equal those of a scene lit by that group's rows alone (another rig, other
    shadow candidates: an independent path), only the marked groups are shaded, and bad groups
    are refused with a message naming them."""
    from cylinderlight._clib import CLibError
    from cylinderlight.clscene import CScene
    from cylinderlight.render import shade_points, shade_row_groups

    origin, pitch = (-1.5, 0.4, 1.5), 0.4
    mats = {"m": {"diffuse": 0.5, "specular": 0.2, "exponent": 40}}
    whole = make_scene(scene_dict([rig(rows=3, pitch=pitch, origin=origin, tubes=2, length=1.4,
                                       gap=0.2)], [FLOOR, BOX], mats))
    rng = np.random.default_rng(5)
    n = 200
    P = np.c_[rng.uniform(-0.6, 0.6, (n, 2)), np.zeros(n)]
    N = np.tile([0.0, 0.0, 1.0], (n, 1))
    V = np.array([0.3, -0.5, 1.0]) - P
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    mat, own = np.zeros(n, np.int32), np.full(n, -1, np.int32)
    cs = CScene(whole.patches)
    group = np.array([0, 1, 2], np.int32)
    mask = rng.random((n, 3)) < 0.6
    settings = {"tolerance": 1e-4}
    gE, gS, _ = shade_row_groups(cs, whole, P, N, V, mat, own, settings, group, 3, mask)
    assert np.all(gE[~mask] == 0) and np.all(gS[~mask] == 0)
    for g in range(3):
        o = (origin[0], origin[1] - g * pitch, origin[2])  # across is -y
        alone = make_scene(scene_dict([rig(rows=1, origin=o, tubes=2, length=1.4, gap=0.2)],
                                      [FLOOR, BOX], mats))
        E, _, spe, _ = shade_points(cs, alone, P, N, V, mat, own, settings)
        m = mask[:, g]
        assert np.allclose(gE[m, g], E[m], rtol=1e-9, atol=1e-9), g
        assert np.allclose(0.2 * gS[m, g], spe[m, 0], rtol=1e-9, atol=1e-12), g
        assert (E[m] > 0).mean() > 0.8  # lit points (those under the box get nothing)
    for bad, what in ((np.array([0, 1, 3], np.int32), "group 3"),
                      (np.array([0, 1], np.int32), "row groups list 2 rows")):
        with pytest.raises(CLibError, match=what):
            shade_row_groups(cs, whole, P, N, V, mat, own, settings, bad, 3, mask)
    cs.close()


def test_orthographic_view_direction_is_the_cameras():
    """An orthographic camera's rays are parallel: the highlight at every sample is that of the
    view direction -forward (shade_points with V = -forward at the visible points), not of the
    direction to the camera's position."""
    from cylinderlight.clscene import CScene
    from cylinderlight.render import shade_points

    lamps = [rig(rows=3, pitch=0.4, origin=(-1.5, 0.4, 1.5), tubes=2, length=1.4, gap=0.2)]
    mats = {"m": {"diffuse": 0.1, "specular": 0.5, "exponent": 30}}
    cam = {"eye": [0.3, -0.2, 0.5], "target": [0.3, -0.2, 0.0], "up": [0, 1, 0],
           "ortho_height": 1.2, "width": 24, "height": 18}
    sc = make_scene(scene_dict(lamps, [FLOOR], mats, cam, {"antialias": 1, "tolerance": 1e-4}))
    res = render(sc, coherence_cell=1)
    h, w = 18, 24
    # the floor point at each pixel centre of the orthographic view (z = 0)
    xs = 0.3 + ((np.arange(w) + 0.5) / w - 0.5) * 1.2 * w / h
    ys = -0.2 - ((np.arange(h) + 0.5) / h - 0.5) * 1.2
    X, Y = np.meshgrid(xs, ys)
    P = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    N = np.tile([0.0, 0.0, 1.0], (len(P), 1))
    cs = CScene(sc.patches)
    _, _, spe, _ = shade_points(cs, sc, P, N, N.copy(), np.zeros(len(P), np.int32),
                                np.zeros(len(P), np.int32), {"tolerance": 1e-4})
    cs.close()
    got = res.channels["specular.R"].astype(float).ravel()
    hit = res.channels["patch.id"].ravel() >= 0  # the view reaches past the floor's edge
    assert hit.mean() > 0.8 and spe[hit, 0].min() > 0
    assert np.allclose(got[hit], spe[hit, 0], rtol=2e-3, atol=0)


def test_error_test_passes_groups_whose_interpolants_hold_lets_errors_cancel_names_bad_input():
    """The error test on one cell of 9 x 9 samples (its corners the lattice, then its nodes and
    test points), seen by which groups the next pass shades again, against what the rule gives by
    hand: a biquadratic group passes (no error); a group with a bump of size b at a test point
    errs by b there, in units of tol (|light| + 1e-3 M); two opposite bumps cancel in the sum, so
    every group passes together, and a lone bump beyond the budget keeps its group open while
    the others pass; a cell that sees two surfaces passes nothing; a bad measure index is an error
    that names the sample."""
    H = W = 9
    tol = 1e-3

    def refine_with(bumps, key=None):
        """The groups shaded again after the first pass over the cell, given bumps {(y, x, group):
        size} on a smooth group 0 and two flat groups of 25."""
        def f(ys, xs):
            v = np.stack([50.0 + 0.5 * xs + 0.25 * ys + xs * ys ** 2 / 64.0,
                          np.full(len(ys), 25.0), np.full(len(ys), 25.0)], axis=1)
            for (y, x, g), b in bumps.items():
                v[(ys == y) & (xs == x), g] += b
            return v[..., None]

        passes = []

        def shade(ys, xs, mask, progress):
            passes.append(mask.any(axis=0))
            return f(ys, xs)

        coherence.refine(np.zeros((H, W), int) if key is None else key, shade, 3, 1, tol, 8,
                         threads=1)
        assert passes[0].all() and passes[1].all()  # the lattice, then the cell's 17 points
        return passes[2].tolist() if len(passes) > 2 else [False] * 3

    assert refine_with({}) == [False, False, False]
    # M is the light at the corner (8, 8) (the brightest of the lattice): 50 + 4 + 2 + 8 + 50
    light = 50.0 + 0.5 * 2 + 0.25 * 2 + 2 * 4 / 64.0 + 50.0  # at the test point (2, 2)

    def units(b):
        return b / (tol * (light + b + 1e-3 * 114.0))

    assert units(3 / 64) < 0.5 and refine_with({(2, 2, 1): 3 / 64}) == [False] * 3
    assert units(10 / 64) > 1.0 and refine_with({(2, 2, 1): 10 / 64}) == [False, True, False]
    # a small bump in one group (within half the budget) and a large one in another elsewhere:
    # the first passes, the other is refined
    assert refine_with({(2, 2, 1): 1 / 32, (6, 6, 2): 0.5}) == [False, False, True]
    assert refine_with({(2, 2, 1): 0.15, (2, 2, 2): -0.15}) == [False] * 3
    two = np.zeros((H, W), int)
    two[:, 5:] = 1
    assert refine_with({}, key=two) == [True] * 3
    bad = np.zeros((H, W), np.int32)
    bad[3, 7] = 1
    with pytest.raises(CLibError, match=r"measure of sample \(7, 3\) is 1, not one of the 1"):
        coherence.refine(np.zeros((H, W), int), lambda ys, xs, m, p: np.ones((len(ys), 1, 1)), 1,
                         1, tol, 8, measure=(bad, np.ones((1, 1, 1))))
