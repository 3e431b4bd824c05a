"""Illuminance from lamp rigs (eq. 1-2) at given points, and illuminance grids: the sample points of
a scene's ``grids`` entry, lux statistics and a false-colour picture with a legend in lux.

`illuminance` calls the C library's cl_row_illuminance once per (point, row): convenient for tests
and small grids; pictures go through cl_shade (threads in C). Shadows are not applied here.
"""
import numpy as np

from . import _clib
from .imageio import write_png

MODELS = {"cylinder": _clib.DIFFUSE_CYLINDER, "strip": _clib.DIFFUSE_STRIP}


def row_illuminance(rig, row, P, N, model="cylinder", visible=None):
    """Illuminance (lux) at one point P with unit normal N from row `row` of `rig`; `visible` is an
    optional (k, 2) array of visible axis intervals (None: the whole tubes). Exact (closed form):
    there is no tolerance."""
    return _clib.row_illuminance(rig.struct, row, P, N, visible, MODELS[model])


def illuminance(rigs, P, N, model="cylinder"):
    """Illuminance (lux) at points P (n, 3) (or one point (3,)) with unit normals N (same shape, or
    one normal for all) from every row of every rig, without shadows (exact: closed form)."""
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, not {model!r}")
    P = np.asarray(P, dtype=np.float64)
    single = P.ndim == 1
    P = np.atleast_2d(P)
    N = np.broadcast_to(np.asarray(N, dtype=np.float64), P.shape)
    code = MODELS[model]
    E = np.zeros(len(P))
    for rig in rigs:
        for k in range(len(P)):
            for row in range(rig.nrows):
                E[k] += _clib.row_illuminance(rig.struct, row, P[k], N[k], None, code)
    return E[0] if single else E


def grid_points(grid):
    """Sample points (nv * nu, 3) of a scene grid: ``origin + (i + 0.5)/nu*u + (j + 0.5)/nv*v`` at
    index j * nu + i (row j of the grid after the other), so ``E.reshape(nv, nu)[j, i]``."""
    for key in ("origin", "u", "v", "nu", "nv"):
        if key not in grid:
            raise ValueError(f"grid.{key} is missing")
    nu, nv = grid["nu"], grid["nv"]
    for key, value in (("nu", nu), ("nv", nv)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"grid.{key} must be an integer >= 1")
    origin, u, v = (np.asarray(grid[k], dtype=np.float64).reshape(3) for k in ("origin", "u", "v"))
    si = (np.arange(nu) + 0.5) / nu
    sj = (np.arange(nv) + 0.5) / nv
    pts = origin + sj[:, None, None] * v + si[None, :, None] * u
    return pts.reshape(-1, 3)


def lux_stats(lux):
    """Average, minimum, maximum and uniformity (min / average, as in EN 12464) of a grid."""
    a = np.asarray(lux, dtype=np.float64)
    avg = float(a.mean())
    return {"average": avg, "min": float(a.min()), "max": float(a.max()),
            "uniformity": float(a.min() / avg) if avg > 0 else 0.0}


# A 3x5 bitmap font for the legend and the title (letters drawn in capitals).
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


def _text(img, x, y, s, scale, colour):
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


def _colour_map(t):
    """Ordered false colours (dark blue - cyan - green - yellow - red) for t in [0, 1]."""
    stops = np.array([[0.05, 0.05, 0.45], [0.0, 0.55, 0.9], [0.1, 0.8, 0.3], [0.95, 0.9, 0.1],
                      [0.85, 0.1, 0.05]])
    x = np.clip(t, 0, 1) * (len(stops) - 1)
    i = np.minimum(x.astype(int), len(stops) - 2)
    f = (x - i)[..., None]
    return stops[i] * (1 - f) + stops[i + 1] * f


def _label(value):
    if value == 0 or 1 <= abs(value) < 1e6:
        return f"{value:.0f}" if abs(value) >= 10 or value == 0 else f"{value:.1f}"
    return f"{value:.2e}".replace("e+0", "e").replace("e-0", "e-")


def false_colour_png(lux2d, path, title=None, vmin=None, vmax=None, cell=None, levels=8,
                     stats=True):
    """Write a false-colour picture of a grid: row j of `lux2d` is grid row j, drawn bottom-up so
    that the grid's v runs upward, in `levels` colour bands between vmin and vmax (default: the
    grid's range) with a legend labelled in lux, an optional title and (stats) a line with the
    average, minimum, maximum and uniformity. Returns (vmin, vmax)."""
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
    plot = np.repeat(np.repeat(_colour_map((bands + 0.5) / levels)[::-1], cell, axis=0), cell,
                     axis=1)
    scale, margin = 2, 10
    line = 7 * scale                                   # text line height
    top = margin + (line + margin if title else 0) + line
    labels = [_label(vmin + (vmax - vmin) * k / levels) for k in range(levels + 1)]
    legend_w = 12 + 6 + 4 * scale * max(len(t) for t in labels)
    band_h = max(line, plot.shape[0] // levels)
    footer = ""
    if stats:
        st = lux_stats(a)
        footer = (f"avg {_label(st['average'])} min {_label(st['min'])} "
                  f"max {_label(st['max'])} lux  U0 {st['uniformity']:.2f}")
    bottom = top + max(plot.shape[0], band_h * levels) + margin
    height = bottom + (line + margin if footer else line // 2)
    width = max(margin + plot.shape[1] + margin + legend_w + margin,
                margin + 4 * scale * max(len(title or ""), len(footer)) + margin)
    img = np.ones((height, width, 3))
    img[top:top + plot.shape[0], margin:margin + plot.shape[1]] = plot
    black = np.zeros(3)
    if title:
        _text(img, margin, margin, title, scale, black)
    x0 = 2 * margin + plot.shape[1]
    for k in range(levels):
        y = top + (levels - 1 - k) * band_h
        img[y:y + band_h, x0:x0 + 12] = _colour_map((k + 0.5) / levels)
    for k, text in enumerate(labels):
        _text(img, x0 + 18, top + (levels - k) * band_h - 5 * scale // 2, text, scale, black)
    _text(img, x0, top - line, "lux", scale, black)
    if footer:
        _text(img, margin, bottom, footer, scale, black)
    write_png(path, (img * 255 + 0.5).astype(np.uint8))
    return vmin, vmax
