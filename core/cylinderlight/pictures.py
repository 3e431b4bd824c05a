"""Pictures: the tone map of a render (radiance to sRGB at an exposure in EV), the colour maps of
the false-colour pictures (lux grids, placement's hit map), and the bitmap font of their legends.
Arrays in, 8-bit pictures out; the files are imageio's.
"""
import numpy as np


# -- the tone map ----------------------------------------------------------------------------------
def srgb_encode(x):
    """Linear [0,1] to 8-bit sRGB."""
    x = np.clip(np.nan_to_num(x, nan=0.0, posinf=1.0), 0.0, 1.0)
    y = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(y * 255.0).astype(np.uint8)


#: The luminance (cd/m^2) that a camera at exposure value EV (ISO 100) saturates: ISO 12232's
#: saturation-based rule L_sat = 78 / (S q) * 2^EV with S = 100 and lens transmission q = 0.65
#: (the figure game and film renderers use, e.g. Lagarde and de Rousiers 2014, "Moving Frostbite
#: to PBR", sec. 5.1). One number then says how bright the picture is, the same in every tool.
SATURATION_LUMINANCE_EV0 = 78.0 / (100 * 0.65)
#: The share of the lit pixels that stays below white under the automatic exposure.
AUTO_WHITE_PERCENTILE = 99.9


def white_luminance(ev):
    """The radiance (cd/m^2) that maps to white at exposure `ev`."""
    return SATURATION_LUMINANCE_EV0 * 2.0 ** float(ev)


def auto_exposure_ev(radiance):
    """The automatic exposure of an (H, W[, 3]) radiance: the EV at which the 99.9th percentile
    of the lit pixels' luminance is white, rounded down to 0.1 EV (a number one can type), so the
    stripes' peaks just saturate and everything darker keeps its linear share (a black paint stays
    black)."""
    rad = np.asarray(radiance, dtype=np.float64)
    lum = rad.mean(axis=-1) if rad.ndim == 3 else rad
    lit = lum[np.isfinite(lum) & (lum > 0)]
    if not lit.size:
        return 0.0
    white = float(np.percentile(lit, AUTO_WHITE_PERCENTILE))
    return float(np.floor(10.0 * np.log2(white / SATURATION_LUMINANCE_EV0)) / 10.0)


def tone_map(radiance, ev):
    """The one tone map of the project (the PNG writer and the image view both use it): radiance
    (cd/m^2) divided by the white luminance of exposure `ev` (EV at ISO 100, auto_exposure_ev by
    default), clipped to [0, 1], sRGB-encoded. Linear below white on purpose: a surfacer reads
    a dark paint's body and a stripe's falloff in proportion, which a compressive curve lifting
    the dark parts would hide."""
    rad = np.nan_to_num(np.asarray(radiance, dtype=np.float64), nan=0.0, posinf=0.0)
    return srgb_encode(rad / white_luminance(ev))


#: The colour of pixels that see no surface (patch.id < 0), in the PNG and the image view alike:
#: a dark grey, so that a black part's silhouette shows.
BACKGROUND = (38, 41, 46)


def radiance_picture(channels, ev, keys="RGB"):
    """The picture of a render: channels `keys` (default the radiance R, G, B) tone-mapped at
    exposure ev, BACKGROUND where no surface is seen. The PNG writer and the image view both draw
    it, so they agree pixel for pixel."""
    img = tone_map(np.stack([channels[k] for k in keys], axis=-1), ev)
    if "patch.id" in channels:
        img[channels["patch.id"] < 0] = BACKGROUND
    return img


# -- colour maps -----------------------------------------------------------------------------------
#: Ordered false colours for lux (dark blue - cyan - green - yellow - red): bands told apart.
LUX_STOPS = np.array([[0.05, 0.05, 0.45], [0.0, 0.55, 0.9], [0.1, 0.8, 0.3], [0.95, 0.9, 0.1],
                      [0.85, 0.1, 0.05]])
#: A dark-to-bright ramp (black, violet, red, orange, pale yellow): brightness grows with the value.
HEAT_STOPS = np.array([[0.00, 0.00, 0.02], [0.23, 0.05, 0.45], [0.75, 0.15, 0.40],
                       [0.98, 0.55, 0.10], [1.00, 1.00, 0.75]])


def ramp(stops, t):
    """The colours (floats in [0, 1]) of t in [0, 1] (NaN as 0) linear between equally spaced
    `stops`."""
    x = np.clip(np.nan_to_num(t), 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(x.astype(int), len(stops) - 2)
    f = (x - i)[..., None]
    return stops[i] * (1 - f) + stops[i + 1] * f


def lux_colours(t):
    """LUX_STOPS of t in [0, 1], floats."""
    return ramp(LUX_STOPS, t)


def heat_colours(x):
    """HEAT_STOPS of x in [0, 1], 8-bit RGB."""
    return np.round(255 * ramp(HEAT_STOPS, x)).astype(np.uint8)


# -- the legend font ----------------------------------------------------------------------------
# A 3x5 bitmap font for legends and titles (letters drawn in capitals).
_GLYPHS = """
0 111 101 101 101 111|1 010 110 010 010 111|2 111 001 111 100 111|3 111 001 111 001 111
4 101 101 111 001 001|5 111 100 111 001 111|6 111 100 111 101 111|7 111 001 010 010 010
8 111 101 111 101 111|9 111 101 111 001 111|A 010 101 111 101 101|B 110 101 110 101 110
C 011 100 100 100 011|D 110 101 101 101 110|E 111 100 110 100 111|F 111 100 110 100 100
G 011 100 101 101 011|H 101 101 111 101 101|I 111 010 010 010 111|J 001 001 001 101 010
K 101 101 110 101 101|L 100 100 100 100 111|M 101 111 111 101 101|N 110 101 101 101 101
O 010 101 101 101 010|P 110 101 110 100 100|Q 010 101 101 110 011|R 110 101 110 101 101
S 011 100 010 001 110|T 111 010 010 010 010|U 101 101 101 101 111|V 101 101 101 101 010
W 101 101 111 111 101|X 101 101 010 101 101|Y 101 101 010 010 010|Z 111 001 010 100 111
. 000 000 000 000 010|- 000 000 111 000 000|+ 000 010 111 010 000|: 000 010 000 010 000
/ 001 001 010 100 100|( 010 100 100 100 010|) 010 001 001 001 010|_ 000 000 000 000 111
= 000 111 000 111 000|% 101 001 010 100 101|, 000 000 000 010 100
"""
_FONT = {g.split()[0]: "".join(g.split()[1:]) for line in _GLYPHS.strip().splitlines()
         for g in line.split("|")}


def draw_text(img, x, y, s, scale, colour):
    """Draw string s with the bitmap font, top-left at (x, y), clipped to the image."""
    h, w = img.shape[:2]
    for ch in s:
        bits = _FONT.get(ch.upper())
        if bits is None:  # a space or a sign the font lacks
            x += 4 * scale
            continue
        for r in range(5):
            for c in range(3):
                if bits[3 * r + c] == "1":
                    y0, x0 = y + r * scale, x + c * scale
                    img[max(y0, 0):min(y0 + scale, h), max(x0, 0):min(x0 + scale, w)] = colour
        x += 4 * scale


def label(value):
    """A legend's number: whole from 10 up, one decimal below, powers of ten outside [1, 1e6)."""
    if value == 0 or 1 <= abs(value) < 1e6:
        return f"{value:.0f}" if abs(value) >= 10 or value == 0 else f"{value:.1f}"
    return f"{value:.2e}".replace("e+0", "e").replace("e-0", "e-")


# -- a grid's picture ------------------------------------------------------------------------------
def grid_picture(lux2d, title=None, vmin=None, vmax=None, cell=None, levels=8, stats=None):
    """The false-colour picture of a grid, 8-bit RGB: row j of `lux2d` is grid row j, drawn
    bottom-up so that the grid's v runs upward, in `levels` colour bands between vmin and vmax
    (default: the grid's range) with a legend labelled in lux, an optional title and, given
    `stats` (studies.lux_stats), a line with the average, minimum, maximum and uniformity.
    Returns (picture, vmin, vmax)."""
    a = np.asarray(lux2d, dtype=np.float64)
    if a.ndim != 2 or a.size == 0 or not np.all(np.isfinite(a)):
        raise ValueError("lux2d must be a non-empty 2-D array of finite values")
    vmin = float(a.min()) if vmin is None else float(vmin)
    vmax = float(a.max()) if vmax is None else float(vmax)
    if not vmax > vmin:
        vmax = vmin + max(1.0, abs(vmin))
    nv, nu = a.shape
    if cell is None:
        cell = max(4, min(40, 480 // max(nu, nv)))
    bands = np.floor((a - vmin) / (vmax - vmin) * levels).clip(0, levels - 1)
    plot = np.repeat(np.repeat(lux_colours((bands + 0.5) / levels)[::-1], cell, axis=0), cell,
                     axis=1)
    scale, margin = 2, 10
    line = 7 * scale                                   # text line height
    top = margin + (line + margin if title else 0) + line
    labels = [label(vmin + (vmax - vmin) * k / levels) for k in range(levels + 1)]
    legend_w = 12 + 6 + 4 * scale * max(len(t) for t in labels)
    band_h = max(line, plot.shape[0] // levels)
    footer = ""
    if stats:
        st = stats
        footer = (f"avg {label(st['average'])} min {label(st['min'])} "
                  f"max {label(st['max'])} lux  U0 {st['uniformity']:.2f}")
    bottom = top + max(plot.shape[0], band_h * levels) + margin
    height = bottom + (line + margin if footer else line // 2)
    width = max(margin + plot.shape[1] + margin + legend_w + margin,
                margin + 4 * scale * max(len(title or ""), len(footer)) + margin)
    img = np.ones((height, width, 3))
    img[top:top + plot.shape[0], margin:margin + plot.shape[1]] = plot
    black = np.zeros(3)
    if title:
        draw_text(img, margin, margin, title, scale, black)
    x0 = 2 * margin + plot.shape[1]
    for k in range(levels):
        y = top + (levels - 1 - k) * band_h
        img[y:y + band_h, x0:x0 + 12] = lux_colours((k + 0.5) / levels)
    for k, text in enumerate(labels):
        draw_text(img, x0 + 18, top + (levels - k) * band_h - 5 * scale // 2, text, scale, black)
    draw_text(img, x0, top - line, "lux", scale, black)
    if footer:
        draw_text(img, margin, bottom, footer, scale, black)
    return (img * 255 + 0.5).astype(np.uint8), vmin, vmax
