"""tools/performance_page.py: every bench's JSON has its rows; a missing or unreadable file says
which bench to run; the README's summary block is replaced and nothing else."""
import importlib.util
import json
import os

from _paths import ROOT


def _page_module():
    spec = importlib.util.spec_from_file_location(
        "performance_page", os.path.join(ROOT, "tools", "performance_page.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


PAGE = _page_module()


def test_every_source_is_a_bench_script():
    for name, _, command, _ in PAGE.SOURCES:
        script = command.split()[0]
        assert os.path.exists(os.path.join(ROOT, script)), (name, script)
        with open(os.path.join(ROOT, script)) as f:
            assert name[:-5] in f.read(), f"{script} does not write {name}"


def test_missing_and_unreadable_files_name_the_bench(tmp_path):
    with open(tmp_path / "render.json", "w") as f:
        json.dump({"renders": [{"scene": "x.json"}]}, f)  # a format the page does not know
    rows = PAGE.collect(str(tmp_path))
    by_source = {}
    for r in rows:
        by_source.setdefault(r["default"], []).append(r)
    assert len(by_source) == len({c for _, _, c, _ in PAGE.SOURCES})
    assert "not understood" in by_source["bench/bench_render.py"][0]["figure"]
    for command, rs in by_source.items():
        assert len(rs) == 1 and rs[0]["meta"] is None and "run the command" in rs[0]["value"]
    text = PAGE.page(rows)
    for _, _, command, _ in PAGE.SOURCES:
        assert f"`{command}`" in text


def test_figures_dates_and_the_readme_block(tmp_path):
    meta = {"date": "2030-01-02 03:04 UTC", "machine": "M, 2 CPUs", "load_average": [1, 1, 1],
            "command": "bench/bench_placement.py --repeat 3"}
    with open(tmp_path / "placement.json", "w") as f:
        json.dump({"scene": "teapot_rows.json", "width": 640, "height": 480,
                   "median_s": {"wall": 0.25}, "target_s": 0.5, "meta": meta}, f)
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{PAGE.SUMMARY_BEGIN}\nold\n{PAGE.SUMMARY_END}\nrest\n")
    saved = PAGE.README
    PAGE.README = str(readme)
    try:
        assert PAGE.main(["--bench-dir", str(tmp_path), "--output",
                          str(tmp_path / "performance.md")]) == 0
    finally:
        PAGE.README = saved
    text = (tmp_path / "performance.md").read_text()
    row = [ln for ln in text.splitlines() if "lamp placement" in ln]
    assert len(row) == 1 and "0.25 s" in row[0] and "0.5 s" in row[0]
    assert "2030-01-02 03:04 UTC" in row[0] and "on M, 2 CPUs" in text
    out = readme.read_text()
    assert out.startswith("intro\n") and out.endswith("rest\n") and "old" not in out
    assert "`.venv/bin/python bench/bench_placement.py --repeat 3`" in out


def test_the_coherence_error_rows():
    """render_exact.json's rows (bench_render.py --compare-exact) give the image's error against
    every sample shaded, held to the tolerance, and no timing."""
    r = {"scene": "teapot_rows.json", "width": 640, "height": 480, "antialias": 2,
         "tolerance": 1e-3, "median_s": {"total": 40.0}, "median_cpu_s": 80.0,
         "error_vs_exact": {"illuminance": {"max": 0.0021, "p99": 0.00031},
                            "radiance": {"max": 0.0019, "p99": 2e-4}}}
    (fig, value, target, summary), = PAGE.render_exact({"renders": [r]})
    assert fig.startswith("teapot_rows render, 640 x 480, aa 2, tol 0.001: image against")
    assert value == "0.0021 (0.00031) / 0.0019 (0.0002)" and target == "0.001" and not summary
    (fig, _, _, _), = PAGE.render_exact({"renders": [dict(r, shadows=False)]})
    assert fig.startswith("teapot_rows render without shadows, 640 x 480"), fig


def test_the_comparison_and_the_growth_rows():
    """render_compare.json's rows give this build's CPU over the other's (named a render without
    shadows where the comparison ran without them), shadows_growth.json's the cost per point in
    order of the counts (not of the JSON's keys)."""
    side = {"cpu_s": 30.0, "size": [400, 300]}
    d = {"renders": [{"scene": "linkrods_rows.json", "cpu_ratio": 0.75, "this": side,
                      "other": dict(side, cpu_s=40.0)}]}
    (fig, value, target, summary), = PAGE.render_compare(d)
    assert fig.startswith("linkrods_rows full render, 400 x 300") and target == ""
    assert value == "0.75x (30 s against 40 s)" and not summary
    (fig, _, _, _), = PAGE.render_compare(dict(d, shadows=False))  # --no-shadows
    assert fig.startswith("linkrods_rows render without shadows, 400 x 300"), fig
    g = {w: {n: {"us_per_point_all_rows": float(n)} for n in ("192", "12", "48")}
         for w in ("tubes", "patches")}
    rows = list(PAGE.shadows_growth(g))
    assert [r[1] for r in rows] == ["12 us -> 48 us -> 192 us"] * 2
    assert "12 to 192 tubes" in rows[0][0] and "12 to 192 patches" in rows[1][0]
