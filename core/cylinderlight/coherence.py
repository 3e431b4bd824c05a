"""Image-space coherence: shade a subset of the samples exactly and interpolate the rest, where an
error test says the interpolation is within the tolerance. The quadtree, its error test and its
interpolation are the C library's (core/clib/coherence.c, cl_coherence; the render calls it
through cl_shade_image with the C shading): this is its binding for a shading written in Python.
"""
import numpy as np

from . import _clib
from ._clib import Cancelled


def refine(key, shade, groups, channels, tol, cell, measure=None, on_progress=None,
           cancel_event=None, threads=0, with_known=False):
    """Values (H, W, groups, channels), float32, at every sample of the grid, shaded or
    interpolated.

    key: (H, W) int array, the surface each sample sees (-1: nothing to shade, the value is 0).
    shade(iy, ix, mask, on_progress) returns the exact values (n, groups, channels) at samples
    (iy, ix) for the groups where mask (n, groups) is set (the others are ignored);
    on_progress(done, total) is then called with the exact shading's progress (below). With
    with_known, shade(iy, ix, mask, on_progress, known) is also given the values (n, groups,
    channels) of the groups not asked for where they are known, shaded or interpolated (0 where
    not, and for the groups asked for): the rest of the light at each sample, which a shading
    held to a tolerance of that light may weigh its own tolerance against.
    measure = (index, matrices) gives the quantities the error test is applied to: at sample
    (y, x), the matrix matrices[index[y, x]] (k x channels, k <= 4) times each group's values
    (default: every channel). They are linear in the values, so that interpolating the values
    interpolates them. threads: the error test's (0: all cores).

    on_progress(done, total) (in this thread) counts the exact (sample, group) pairs shaded that
    were open over those plus the pairs still open, which bound the pairs left to shade (a node
    interpolated already, on an edge a neighbouring cell filled, is shaded again unseen): it
    follows the exact shading, where the time goes, is never ahead of it, rises monotonically and
    reaches the end only with the work. Setting cancel_event stops the work at the next pass (Cancelled).

    Returns (values, counts) with counts = {"samples_shaded" (with at least one group exact),
    "samples_interpolated" (every group interpolated), "group_share_shaded" (exact (sample,
    group) pairs over all), "cells" (accepted (cell, group) pairs), "pairs_by_level" (exact
    (sample, group) pairs shaded for the lattice and for each level of the refinement, named by
    the level's largest cell side in samples: where the exact shading goes)}.
    """
    key = np.asarray(key)
    H, W = key.shape
    G = int(groups)
    if measure is None:
        measure = (np.zeros((H, W), np.int32), np.eye(channels)[None])
    index, mats = _clib.i32(measure[0]), _clib.f64(measure[1])
    if index.shape != (H, W) or mats.ndim != 3 or mats.shape[2] != channels:
        raise ValueError(f"coherence: the measure's index is {index.shape} for a grid of "
                         f"{(H, W)}, its matrices {mats.shape} for {channels} channels")
    if key.size and not (-1 <= key.min() and key.max() < 2 ** 31):
        raise ValueError(f"coherence: surface ids {key.min()}..{key.max()} outside -1..2^31-1")

    def report(progress):
        if on_progress and progress.total > 0:  # a call of total 0 is not shown (cl_coherence)
            on_progress(int(progress.done), int(progress.total))

    def exact(ys, xs, mask, progress, known):
        if cancel_event is not None and cancel_event.is_set():
            raise Cancelled("cancelled")
        report(progress)
        base, pairs = int(progress.done), int(mask.sum())

        def part(d, t):
            progress.done = base + pairs * d // max(t, 1)
            report(progress)

        v = shade(ys, xs, mask, part if on_progress else None, *([known] if with_known else []))
        return np.asarray(v, np.float64).reshape(len(ys), G, channels)

    vals, counts = _clib.coherence(key, index, mats, G, channels, tol, max(1, int(cell)),
                                   threads, exact)
    if on_progress:
        on_progress(counts.pairs_shaded, counts.pairs_shaded)
    return vals, counts.as_dict()
