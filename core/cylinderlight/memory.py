"""Memory and work budgets: a render or a grid is refused, before any work, when it would need
more memory than is available (the system would kill the process, FreeCAD with it) or more
(point, row) pairs than can be shaded in a sitting, naming the keys to lower."""
import numpy as np

from .scene import SceneError


# Memory per sample of a render: the visible-surface hits, the key, the combine's arrays, and per
# group of rows coherence's two channels (float32) and two flags. The peak resident size over the
# start's (`.venv/bin/python bench/bench_memory.py`) is 268-277 B per sample with 1 or 4 groups
# and 322-340 B with 12 (the three scenes at 1280 x 960, antialias 2): about 220 + 10 per group,
# 276 at least. The estimate is 12-25 % above that. A grid point (its position, normal, light and
# its number in the output) takes 93 B (office's workplane from 300 x 300 to 600 x 600, the same
# script; 93-95 B from 250 x 250 to 1000 x 1000 with and without its objects); taken as 150.
BYTES_PER_SAMPLE, BYTES_PER_GROUP, BYTES_PER_GRID_POINT = 300, 10, 150


def available_memory():
    """Bytes of memory available for new work (Linux's MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(need, what):
    """Refuse, before any work, what would need more memory (bytes) than is available: the
    system would kill the process, FreeCAD with it, instead of raising an error."""
    free = available_memory()
    if free is not None and need > free:
        raise SceneError(f"{what} needs about {need / 2 ** 30:.1f} GiB of memory, more than the "
                         f"{free / 2 ** 30:.1f} GiB available: lower them")


# The (point, row) pairs a render or a grid may shade exactly at the most: every point for every
# row of tubes. Coherence shades a tenth to a sixth of them on the shared scenes (README), at 12-60
# us of one core per pair (teapot 32 x 24: 80 k pairs/s on the 2 cores), so above this a run takes
# hours to days: refused before any work, naming the keys, rather than left to run.
MAX_ROW_PAIRS = 2 ** 32


def check_work(points, rigs, what):
    """Refuse `points` to shade under `rigs` beyond MAX_ROW_PAIRS (point, row) pairs."""
    rows = [r.nrows for r in rigs]
    if points * sum(rows) > MAX_ROW_PAIRS:
        most = int(np.argmax(rows))
        raise SceneError(f"{what} under {sum(rows)} rows of tubes (the most in lamps[{most}].rows"
                         f" or .row_offsets: {rows[most]}) are {points * sum(rows):.3g} (point, "
                         f"row) pairs to shade, more than {MAX_ROW_PAIRS:.3g}: lower them")
