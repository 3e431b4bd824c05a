"""Before and after an edit: the signed radiance change between two renders of one size and the
numbers of how much changed (the workbench's Compare with previous, and a batch's before/after
pairs). Channels as the EXR names them (render.RenderResult.channels)."""
import numpy as np


def _radiance(ch):
    return (ch["R"] + ch["G"] + ch["B"]) / 3.0


def difference(before, after):
    """Signed radiance change (after - before) and the numbers of how much changed.

    Radiance is compared relative to the brighter image's 99th percentile (the tone mapper's white),
    so the percentages read as "of the stripe brightness". Both results must share a size."""
    if before["R"].shape != after["R"].shape:
        raise ValueError(f"the results differ in size: {before['R'].shape[::-1]} and "
                         f"{after['R'].shape[::-1]}; render both at the same resolution")
    la, lb = _radiance(before), _radiance(after)
    seen_a, seen_b = before["patch.id"] >= 0, after["patch.id"] >= 0
    both = seen_a & seen_b
    d = np.where(both, lb - la, 0.0)
    lit = np.concatenate([la[both], lb[both]])
    white = float(np.percentile(lit, 99.0)) if lit.size and lit.max() > 0 else 1.0
    rel = np.abs(d[both]) / white
    ea, eb = before["illuminance.Y"][both], after["illuminance.Y"][both]
    ok = np.isfinite(ea) & np.isfinite(eb)
    stats = {
        "pixels_compared": int(both.sum()),
        "coverage_changed_pixels": int((seen_a != seen_b).sum()),
        "patch_changed_pixels": int(((before["patch.id"] != after["patch.id"]) & both).sum()),
        "radiance_white": white,
        "mean_abs_change": float(rel.mean()) if rel.size else 0.0,
        "rms_change": float(np.sqrt((rel ** 2).mean())) if rel.size else 0.0,
        "max_change": float(rel.max()) if rel.size else 0.0,
        "pixels_changed_1pct": float((rel > 0.01).mean()) if rel.size else 0.0,
        "illuminance_mean_before": float(ea[ok].mean()) if ok.any() else 0.0,
        "illuminance_mean_after": float(eb[ok].mean()) if ok.any() else 0.0,
    }
    return d / white, stats
