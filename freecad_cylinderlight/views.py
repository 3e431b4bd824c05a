"""Pictures of a Result's channels (numpy only; the image view shows them): tone-mapped radiance,
false colour with a legend, normals, patch ids, the paper's Fig. 9 overlays (patch boundaries,
iso-parameter lines, contour lines), and the before/after difference with its numbers."""
import numpy as np

CHANNELS = ["Radiance", "Diffuse", "Specular", "Illuminance", "Normal", "Patch id", "Depth",
            "Stripes"]
FALSE_COLOUR = ("Illuminance", "Depth")
UNITS = {"Radiance": "cd/m²", "Diffuse": "cd/m²", "Specular": "cd/m²", "Illuminance": "lx",
         "Depth": "mm"}

# Anchors of a perceptually ordered blue-cyan-green-yellow-red scale (as lighting tools show lux).
_ANCHORS = np.array([[0.19, 0.07, 0.23], [0.16, 0.42, 0.87], [0.10, 0.75, 0.82],
                     [0.36, 0.93, 0.40], [0.85, 0.88, 0.21], [0.98, 0.56, 0.14],
                     [0.80, 0.18, 0.04], [0.48, 0.02, 0.01]])


def colour_scale(t):
    """Map t in [0, 1] (any shape) to RGB uint8 (..., 3) along the false-colour scale."""
    t = np.clip(np.nan_to_num(np.asarray(t, dtype=np.float64), nan=0.0), 0.0, 1.0)
    x = t * (len(_ANCHORS) - 1)
    i = np.minimum(x.astype(int), len(_ANCHORS) - 2)
    f = (x - i)[..., None]
    rgb = _ANCHORS[i] * (1 - f) + _ANCHORS[i + 1] * f
    return np.round(rgb * 255).astype(np.uint8)


def value_range(values, mask):
    """A legend range for false colour: 0 .. the 99.5th percentile of the covered pixels, so that a
    few hot pixels do not wash out the scale (the maximum is still reported in the numbers)."""
    v = values[mask & np.isfinite(values)]
    if not v.size:
        return 0.0, 1.0
    lo = 0.0 if v.min() >= 0 else float(np.percentile(v, 0.5))
    hi = float(np.percentile(v, 99.5))
    return lo, hi if hi > lo else lo + 1.0


def nice_ticks(lo, hi, count=6):
    """Round tick values covering lo..hi (1, 2, 5 x 10^k steps)."""
    span = max(hi - lo, 1e-12)
    mag = 10 ** np.floor(np.log10(span / max(count - 1, 1)))
    # the finest round step that gives at most about `count` ticks
    step = next(m * mag for m in (1, 2, 5, 10) if span / (m * mag) <= count - 0.5)
    first = np.ceil(lo / step) * step
    return [float(t) for t in np.arange(first, hi + 0.5 * step, step) if lo <= t <= hi + 1e-9]


def coverage(ch):
    return ch["patch.id"] >= 0


def scalar(ch, name):
    """The scalar a channel choice shows (for read-out and false colour), or None."""
    if name == "Radiance":
        return (ch["R"] + ch["G"] + ch["B"]) / 3.0
    if name in ("Diffuse", "Specular"):
        p = name.lower()
        return (ch[p + ".R"] + ch[p + ".G"] + ch[p + ".B"]) / 3.0
    if name == "Illuminance":
        return ch["illuminance.Y"]
    if name == "Depth":
        return ch["depth.Z"]
    return None


def picture(ch, name, ev=0.0, value_limits=None):
    """(uint8 (H, W, 3), legend) of a channel choice. ev: the exposure of the radiance channels
    (EV at ISO 100, cylinderlight.pictures.tone_map, the PNG's tone map); legend: (lo, hi, unit)
    for the false-colour channels, else None. value_limits fixes the false-colour range (compare
    views)."""
    from cylinderlight.pictures import BACKGROUND, radiance_picture
    mask = coverage(ch)
    if name in ("Radiance", "Diffuse", "Specular"):
        keys = "RGB" if name == "Radiance" else [name.lower() + "." + c for c in "RGB"]
        return radiance_picture(ch, ev, keys), None
    elif name in FALSE_COLOUR:
        v = scalar(ch, name)
        lo, hi = value_limits or value_range(v, mask)
        img = colour_scale((v - lo) / (hi - lo))
        legend = (lo, hi, UNITS[name])
    elif name == "Normal":
        n = np.stack([ch["normal." + c] for c in "XYZ"], axis=-1)
        img = np.round((n * 0.5 + 0.5).clip(0, 1) * 255).astype(np.uint8)
        legend = None
    elif name == "Patch id":
        img = patch_colours(ch["patch.id"])
        legend = None
    elif name == "Stripes":  # the reflection map stripe.S as a zebra (docs/seams.md); a render
        from cylinderlight.reflection import zebra  # made before the channel existed: all grey
        S = ch.get("stripe.S", np.full(ch["patch.id"].shape, np.nan))
        img = np.repeat(zebra(S)[..., None], 3, axis=2)
        legend = None
    else:
        raise ValueError(f"unknown channel {name!r}; choose one of {', '.join(CHANNELS)}")
    img = np.where(mask[..., None], img, np.array(BACKGROUND, np.uint8))
    return np.ascontiguousarray(img), legend


def patch_colours(pid):
    """A distinct, stable colour per patch id (a multiplicative hash into hue-like RGB)."""
    p = np.where(pid >= 0, pid, 0).astype(np.uint64)
    h = (p * np.uint64(2654435761)) & np.uint64(0xFFFFFF)
    rgb = np.stack([(h >> np.uint64(s)) & np.uint64(0xFF) for s in (16, 8, 0)], axis=-1)
    return (80 + (rgb.astype(np.float64) * 175 / 255)).astype(np.uint8)


def patch_boundaries(ch):
    """Pixels where the visible patch changes to a neighbour's (the patch edges of Fig. 9a)."""
    pid = ch["patch.id"]
    m = np.zeros(pid.shape, bool)
    dx = pid[:, 1:] != pid[:, :-1]
    dy = pid[1:, :] != pid[:-1, :]
    m[:, 1:] |= dx
    m[1:, :] |= dy
    return m & coverage(ch)


def iso_parameter_lines(ch, spacing=12, finest=8):
    """Pixels where u or v crosses k/n on the same patch (the patch's parameter net), n per
    patch and direction the largest of 1, 2, 4 .. finest that keeps the lines about `spacing`
    pixels apart where the patch is seen (a small or distant patch gets none inside: its edges
    are the patch boundaries), so the net never floods a patch."""
    pid = ch["patch.id"].astype(np.int64)  # float32 in an EXR
    return (_crossings(ch["uv.U"] * _line_counts(ch["uv.U"], pid, spacing, finest)[pid], ch) |
            _crossings(ch["uv.V"] * _line_counts(ch["uv.V"], pid, spacing, finest)[pid], ch))


def _line_counts(t, pid, spacing, finest):
    """Per patch id (indexable by pid, -1 included), the number n of parameter steps 1/n whose
    lines lie `spacing` pixels apart: n = 2^floor(log2(1 / (spacing * mean |step of t| per
    pixel))), 0 when even n = 1 would be closer (no interior line), at most `finest`."""
    size = int(pid.max()) + 2 if pid.size else 1
    step = np.zeros(pid.shape)
    for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                 ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        same = (pid[a] == pid[b]) & (pid[a] >= 0)
        step[a] = np.maximum(step[a], np.where(same, np.abs(t[a] - t[b]), 0.0))
    on = pid >= 0
    total = np.bincount(pid[on] + 1, weights=step[on], minlength=size)
    count = np.bincount(pid[on] + 1, minlength=size)
    mean = total / np.maximum(count, 1)
    with np.errstate(divide="ignore"):
        n = np.where(mean > 0, np.floor(np.log2(1.0 / (spacing * np.maximum(mean, 1e-300)))),
                     np.log2(finest))
    n = np.where(n < 0, 0.0, 2.0 ** np.minimum(n, np.log2(finest)))
    return np.roll(n, -1)  # index 0 held pid -1: rolled to the end, where pid -1 reads it


def contoured(name):
    """(overlay name, what it contours, scalar channel) of the contour overlay on a channel:
    iso-lux lines on illuminance, depth contours on depth, else isophotes of the diffuse shading
    (lines of equal diffuse radiance, which follow the body's curvature; the radiance's own
    contours would trace the stripes)."""
    if name == "Illuminance":
        return ("Iso-lux lines", "Lines of equal illuminance (lx), 10 levels over the legend's "
                "range", name)
    if name == "Depth":
        return "Depth contours", "Lines of equal distance from the eye (mm)", name
    return ("Isophotes", "Isophotes of the diffuse shading: lines of equal diffuse radiance "
            "(the paper's Fig. 9a contour lines), which follow the body's curvature", "Diffuse")


def contours(values, ch, levels):
    """Pixels where `values` crosses one of `levels` between neighbours on a surface (isophotes of
    the diffuse radiance, iso-lux lines of the illuminance: Fig. 9a's contour lines)."""
    v = np.nan_to_num(values, nan=-1e30)
    idx = np.searchsorted(np.asarray(levels, dtype=np.float64), v)
    return _crossings(idx, ch, quantised=True)


def _crossings(x, ch, quantised=False):
    band = x if quantised else np.floor(x)
    pid = ch["patch.id"]
    m = np.zeros(band.shape, bool)
    for sl_a, sl_b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                       ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        cross = (band[sl_a] != band[sl_b]) & (pid[sl_a] == pid[sl_b]) & (pid[sl_a] >= 0)
        m[sl_a] |= cross
    return m


def overlay(img, mask, colour):
    out = img.copy()
    out[mask] = colour
    return out


def difference_picture(rel, mask, scale=0.2):
    """Signed change in false colour: blue darker, red brighter, white unchanged (saturating at
    +-scale of the white level)."""
    t = np.clip(rel / scale, -1, 1)[..., None]
    white = np.array([245.0, 245.0, 245.0])
    blue, red = np.array([40.0, 90.0, 230.0]), np.array([225.0, 40.0, 30.0])
    rgb = np.where(t < 0, white + (blue - white) * -t, white + (red - white) * t)
    img = np.round(rgb).astype(np.uint8)
    return np.where(mask[..., None], img, np.array([38, 41, 46], np.uint8))
