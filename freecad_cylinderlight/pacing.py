"""The size of live mode's next update from the last one's time: a render without shadows takes
time in proportion to its pixels (the shading of each sample dominates; bench/bench_live.py
measures it), so the pixels are scaled by the
target time over the time taken, at most doubled or halved at a time so that one slow update (a
busy machine) does not swing the size."""
import math

MAX_STEP = 2.0  # the most the pixel count changes from one update to the next


def next_width(width, seconds, target, smallest, largest):
    """The width of the next update, given the last one's width and time (s): its pixel count is
    scaled by target / seconds within [1 / MAX_STEP, MAX_STEP], the width by the square root of
    that (the aspect is kept), clamped to [smallest, largest]."""
    ratio = min(MAX_STEP, max(1.0 / MAX_STEP, target / max(seconds, 1e-3)))
    return int(min(largest, max(smallest, round(width * math.sqrt(ratio)))))
