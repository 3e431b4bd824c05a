"""The one tone map (pictures.tone_map): exposure in EV at ISO 100 with ISO 12232's saturation
luminance as white, linear below it, sRGB; the PNG of a render is that map of its EXR at the EV
stored in the EXR's header. The references here are the standards' formulas written out anew."""
import os
import subprocess
import sys

import numpy as np
import pytest

from cylinderlight import imageio, pictures

from _paths import ROOT
EXAMPLE = os.path.join(ROOT, "examples", "teapot", "teapot.json")


def srgb_reference(linear):
    """IEC 61966-2-1's encoding of a linear value in [0, 1], to 8 bits."""
    v = 12.92 * linear if linear <= 0.0031308 else 1.055 * linear ** (1 / 2.4) - 0.055
    return int(np.floor(v * 255 + 0.5))


def white_reference(ev):
    """ISO 12232 saturation-based speed: L_sat = 78 / (S q) * 2^EV, S = 100, q = 0.65."""
    return 78.0 / (100 * 0.65) * 2.0 ** ev


@pytest.mark.parametrize("ev", [-2.0, 0.0, 6.3, 11.0])
def test_exposure_maps_the_saturation_luminance_to_white_and_is_linear_below(ev):
    white = white_reference(ev)
    shares = np.array([0.0, 0.002, 0.01, 0.18, 0.5, 0.999, 1.0, 4.0])
    img = pictures.tone_map(np.array([shares * white]), ev)[0]
    assert list(img) == [srgb_reference(min(x, 1.0)) for x in shares]
    assert img[-2] == 255 and img[-1] == 255 and img[0] == 0


def test_auto_exposure_puts_the_stripe_peaks_at_white_and_keeps_black_paint_black():
    # black car paint: a body of ~6 cd/m^2 (diffuse 0.02 under ~1000 lx) crossed by stripes of
    # ~500 cd/m^2 on 5 % of its pixels; the old percentile-to-0.5 Reinhard map showed it at a
    # mean of 171/255.
    rng = np.random.default_rng(3)
    body = rng.uniform(4.0, 8.0, (100, 200))
    body[:, 90:100] = rng.uniform(450.0, 520.0, (100, 10))
    rad = np.repeat(body[..., None], 3, axis=2)
    ev = pictures.auto_exposure_ev(rad)
    peak = np.percentile(body, 99.9)
    # white within 0.1 EV below the 99.9th percentile (rounded down: the peaks saturate)
    assert 0.0 <= np.log2(peak / white_reference(ev)) < 0.1 + 1e-12
    img = pictures.tone_map(rad, ev)
    assert img[:, 90:100].max() == 255  # the peaks saturate, the rest of a stripe is linear
    assert img[:, 90:100].min() >= srgb_reference(450.0 / peak) - 1
    dark = img[:, :90].astype(float)
    assert dark.mean() < 45  # ~ sRGB(6 / 500) = 28: black reads black
    assert abs(dark.mean() - np.mean([srgb_reference(x / white_reference(ev))
                                      for x in body[:, :90].ravel()[::97]])) < 2


def test_cli_png_is_the_tone_map_of_the_exr_at_the_header_exposure(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "cylinderlight")
    out, png = tmp_path / "o.exr", tmp_path / "o.png"
    p = subprocess.run([exe, "render", EXAMPLE, "-o", str(out), "--png", str(png), "--width",
                        "64", "--height", "48", "--no-shadows"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    ch, header = imageio.read_exr(str(out), with_header=True)
    ev = header[imageio.EXPOSURE_ATTRIBUTE]
    img = imageio.read_png(str(png))
    white = white_reference(ev)
    lut = {}
    want = np.empty_like(img)
    for y in range(48):
        for x in range(64):
            for k, c in enumerate("RGB"):
                lin = min(max(float(ch[c][y, x]) / white, 0.0), 1.0)
                want[y, x, k] = lut.setdefault(lin, srgb_reference(lin))
    assert np.all(ch["patch.id"] >= 0)  # the teapot on its floor fills the frame
    # the sRGB of float32 radiance may round the other way at a half step: at most 1 level
    assert np.abs(img.astype(int) - want.astype(int)).max() <= 1
    assert len(np.unique(img)) > 50  # a picture, not a flat or clipped field
    assert ev == np.float32(pictures.auto_exposure_ev(np.stack([ch[c] for c in "RGB"], axis=-1)))


def test_exr_attributes_round_trip(tmp_path):
    path = str(tmp_path / "a.exr")
    imageio.write_exr(path, {"R": np.ones((2, 3))}, {imageio.EXPOSURE_ATTRIBUTE: 7.5})
    ch, header = imageio.read_exr(path, with_header=True)
    assert header[imageio.EXPOSURE_ATTRIBUTE] == 7.5 and ch["R"].shape == (2, 3)


def test_the_picture_shows_the_background_where_no_surface_is_seen():
    ch = {c: np.full((2, 2), 0.6) for c in "RGB"}
    ch["patch.id"] = np.array([[0, -1], [2, -1]])
    img = pictures.radiance_picture(ch, 0.0)
    assert np.all(img[:, 1] == pictures.BACKGROUND)
    assert np.all(img[:, 0] == srgb_reference(0.6 / white_reference(0.0)))


def test_cli_exposure_option_sets_the_png_and_the_header(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "cylinderlight")
    out, png = tmp_path / "o.exr", tmp_path / "o.png"
    p = subprocess.run([exe, "render", EXAMPLE, "-o", str(out), "--png", str(png), "--width",
                        "32", "--height", "24", "--no-shadows", "--exposure", "5.5"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    ch, header = imageio.read_exr(str(out), with_header=True)
    assert header[imageio.EXPOSURE_ATTRIBUTE] == 5.5
    lin = np.clip(ch["G"][5, 7] / white_reference(5.5), 0, 1)
    assert abs(int(imageio.read_png(str(png))[5, 7, 1]) - srgb_reference(float(lin))) <= 1
