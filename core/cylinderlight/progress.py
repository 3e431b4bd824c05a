"""Progress shown to the user: how much longer a stage will take."""


def time_left(elapsed, fraction):
    """Seconds a stage still needs if it goes on as it went, or None before a twentieth of it or
    two seconds (too early to say). It holds where the progress follows the work, as the shading
    stage's does (coherence.refine: the exact pairs shaded over those plus the pairs still open);
    there it errs low early on (the last, finest levels of the refinement do most of the
    work)."""
    if fraction < 0.05 or elapsed < 2.0 or fraction >= 1.0:
        return None
    return elapsed * (1.0 - fraction) / fraction
