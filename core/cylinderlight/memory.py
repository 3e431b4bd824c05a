"""Memory and work budgets: a render or a grid is refused, before any work, when it would need
more memory than is available (the system would kill the process, FreeCAD with it) or more
(point, row) pairs than can be shaded in a sitting, naming the keys to lower."""
import os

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


# The least time of one core a (point, row) pair takes over a whole render or grid (coherence
# interpolating what it can), in CPU time, below the cheapest scene measured: office (flat walls,
# most rows interpolated) at 320 x 200 and 640 x 400, about 0.4 us; teapot_rows about 12 us
# (build/bench/render.json: median_cpu_s over pairs); 100000 rows over the teapot at 32 x 24 about
# 6 us (every sample shaded exactly: the image is smaller than a coherence cell). The margin is
# for faster machines and a faster shading: tests/cli/test_hostile_input.py holds it below the
# office's time. So pairs x this / cores is a floor of the run time: a run whose floor is beyond
# render.max_work (seconds, default 60) is refused before any work, naming the keys and the
# estimate (docs/scene_format.md), instead of running for an hour.
US_PER_PAIR = 0.2


def check_work(points, rigs, what, settings):
    """Refuse `points` to shade under `rigs` when the estimate of the work exceeds the budget
    settings["max_work"] (on settings["threads"] cores, 0: all); the estimate in seconds."""
    rows = [r.nrows for r in rigs]
    pairs = points * sum(rows)
    cores = settings["threads"] or os.cpu_count() or 1
    estimate = pairs * US_PER_PAIR * 1e-6 / cores
    if estimate > settings["max_work"]:
        most = int(np.argmax(rows))
        raise SceneError(f"{what} under {sum(rows)} rows of tubes (the most in lamps[{most}].rows"
                         f" or .row_offsets: {rows[most]}) are {pairs:.3g} (point, row) pairs to "
                         f"shade: at least {estimate:.0f} s of work on {cores} cores, more than "
                         f"render.max_work = {settings['max_work']:g} s: lower them, or "
                         "raise render.max_work (--max-work; a study's MaxWork) to run anyway")
    return estimate

