"""How a picture's error is measured against a tighter one (bench/error_vs_time.py and its test):
over the lit pixels, each pixel's error relative to its own value or to DIM times the brightest
pixel, whichever is larger, so that a deep shadow exactly dark at a loose tolerance does not count
as a 100 % error."""
import numpy as np

DIM = 1e-3  # pixel errors relative to at least this fraction of the brightest pixel


def lit_mask(rad, hit):
    """The pixels that see a surface (hit) and get light (above 1e-9 of the brightest)."""
    return hit & (rad > 1e-9 * max(float(rad.max()), 1e-300))


def image_rmse(res, hi):
    """Relative RMSE of res against hi (render results) over hi's lit pixels."""
    a = res.channels["R"].astype(float) + res.channels["G"] + res.channels["B"]
    b = hi.channels["R"].astype(float) + hi.channels["G"] + hi.channels["B"]
    lit = lit_mask(b, hi.channels["patch.id"] >= 0)
    if not lit.any():
        return 0.0
    scale = np.maximum(b[lit], DIM * float(b[lit].max()))
    return float(np.sqrt(np.mean(((a - b)[lit] / scale) ** 2)))
