"""Before/after pairs of a batch: a part with ``"before": NAME`` gets, in each view both parts
were rendered in, the change from NAME's picture (the numbers of the workbench's Compare with
previous: RMS and largest radiance change relative to the stripes' brightness, the share of
pixels changed by more than 1 %, mean lux before and after)."""
import os

from .compare import difference
from .imageio import read_exr


def add_changes(jobs, rows, out_dir):
    """Set rows[k]["change"] for every job k whose part has a before part: the numbers, or
    {"before", "error"} when one of the two renders is missing or they cannot be compared."""
    where = {(r["part"], r["view"]): r for r in rows.values()}
    for k, job in enumerate(jobs):
        if not job.get("before") or k not in rows:
            continue
        row, base = rows[k], where.get((job["before"], job["view_name"]))
        change = {"before": job["before"]}
        if row["status"] != "ok" or base is None or base["status"] != "ok":
            change["error"] = "no pair of renders to compare"
        else:
            try:
                _, stats = difference(read_exr(os.path.join(out_dir, base["outputs"]["exr"])),
                                      read_exr(os.path.join(out_dir, row["outputs"]["exr"])))
                change.update(stats)
            except (OSError, ValueError) as e:
                change["error"] = str(e).splitlines()[0]
        row["change"] = change
