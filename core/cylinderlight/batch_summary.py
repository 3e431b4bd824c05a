"""A batch's summary: ``summary.json`` (a contract, docs/batch.md) and ``index.html``, a static
page with one row per job (thumbnail, status, time, coverage, lux, the change from a before part)
that a browser opens from disk."""
import html
import os

from . import imageio


def write_summary(out_dir, rows, total, elapsed_s, title="CylinderLight batch"):
    """Write out_dir/summary.json and out_dir/index.html (each whole or not at all); returns the
    summary dict."""
    summary = {"jobs": rows, "total": total,
               "ok": sum(r["status"] == "ok" for r in rows),
               "failed": sum(r["status"] == "failed" for r in rows),
               "not_run": total - len(rows), "time_s": elapsed_s}
    imageio.write_json(os.path.join(out_dir, "summary.json"), summary)
    path = os.path.join(out_dir, "index.html")
    with imageio.atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            f.write(index_html(summary, title))
    return summary


#: the unit of each class's worst measure in the page (SEAMS.json, docs/seams.md)
UNITS = {"g0_break": "pitch", "g1_kink_deg": "deg", "g2_jump": "(relative)"}


def _cell(value, fmt):
    return "" if value is None else fmt.format(value)


def index_html(summary, title):
    """The page: a header with the counts, then a table row per job."""
    esc = html.escape
    rows = []
    for r in summary["jobs"]:
        png = r.get("outputs", {}).get("png")
        thumb = (f'<a href="{esc(png)}"><img src="{esc(png)}" alt="{esc(r["part"])} '
                 f'{esc(r["view"])}"></a>') if png else ""
        cov = _cell(r.get("coverage"), "{:.1%}")
        lux = ([f'{r["mean_lux"]:.0f} lx mean'] if r.get("mean_lux") is not None else []) + [
            f'{esc(g["name"])}: {g["average"]:.0f} lx, U0 {g["uniformity"]:.2f}'
            for g in r.get("grids", ())]
        lux = "; ".join(lux)
        change = r.get("change")
        change = "" if not change else esc(f'from {change["before"]}: ' + (
            change["error"] if "error" in change else
            f'RMS {change["rms_change"]:.2%}, max {change["max_change"]:.1%}, '
            f'{change["pixels_changed_1pct"]:.1%} of pixels by > 1 %'))
        seams = "; ".join(f'{s["count"]} {cls} (worst {s["worst"]:.3g} {UNITS[s["measure"]]}'
                          f' at faces {s["faces"][0]}/{s["faces"][1]})'
                          for cls, s in (r.get("seams") or {}).items())
        rows.append(f'<tr class="{esc(r["status"])}"><td>{thumb}</td><td>{esc(r["part"])}</td>'
                    f'<td>{esc(r["view"])}</td><td>{esc(r["status"])}</td>'
                    f'<td>{_cell(r.get("time_s"), "{:.2f} s")}</td><td>{cov}</td>'
                    f'<td>{lux}</td><td>{esc(seams)}</td><td>{change}</td>'
                    f'<td>{esc(r.get("message") or "")}</td></tr>')
    head = (f'{summary["ok"]} ok, {summary["failed"]} failed, {summary["not_run"]} not run '
            f'of {summary["total"]} jobs in {summary["time_s"]:.1f} s')
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{esc(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 1em; }}
table {{ border-collapse: collapse; }}
td, th {{ border: 1px solid #ccc; padding: 4px 8px; text-align: left; vertical-align: middle; }}
img {{ max-width: 160px; max-height: 120px; }}
tr.failed td {{ background: #fdd; }}
</style></head>
<body><h1>{esc(title)}</h1><p>{esc(head)}</p>
<table><tr><th></th><th>part</th><th>view</th><th>status</th><th>time</th><th>coverage</th>
<th>lux</th><th>seams</th><th>change</th><th>message</th></tr>
{chr(10).join(rows)}
</table></body></html>
"""
