"""The batch (cylinderlight batch): jobs on a Dask LocalCluster of 2 worker processes on loopback,
tiny renders (32 x 24, antialias 1, no shadows). A broken file, a job whose worker dies and a
second run with --resume must leave the batch standing and the summary telling what happened."""
import json
import os
import re

import numpy as np
import pytest

pytest.importorskip("distributed")

from _paths import SHARED  # noqa: E402
from cylinderlight import batch, imageio  # noqa: E402
from cylinderlight.batch_cluster import run_batch  # noqa: E402
from cylinderlight.cli import main  # noqa: E402
from cylinderlight.scene import SceneError  # noqa: E402

TEAPOT = os.path.join(SHARED, "data", "teaset", "teapot_freeglut.bpt")
TEACUP = os.path.join(SHARED, "data", "teaset", "teacup_freeglut.bpt")
SHELL = os.path.join(SHARED, "data", "occt", "shell1.brep")
TINY = {"width": 32, "height": 24, "antialias": 1, "shadows": False}


def write_jobs(tmp_path, parts, **defaults):
    path = tmp_path / "jobs.json"
    path.write_text(json.dumps({"defaults": dict(TINY, **defaults), "parts": parts}))
    return str(path)


def by_job(summary):
    return {(r["part"], r["view"]): r for r in summary["jobs"]}


def test_broken_file_is_one_recorded_failure_among_four(tmp_path):
    broken = tmp_path / "broken.step"
    broken.write_text("ISO-10303-21; this is not a STEP file\n")
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"file": TEAPOT, "units": "m", "views": ["iso", "front"]},
        {"file": SHELL, "views": ["iso"]},
        {"file": str(broken), "views": ["iso"]}]), str(tmp_path / "out"))
    assert len(jobs) == 4
    out = tmp_path / "out"
    summary = run_batch(jobs, str(out), workers=2)
    rows = by_job(summary)
    assert sorted(rows) == [("broken", "iso"), ("shell1", "iso"), ("teapot_freeglut", "front"),
                            ("teapot_freeglut", "iso")]
    assert (summary["ok"], summary["failed"], summary["total"]) == (3, 1, 4)
    failed = rows[("broken", "iso")]
    assert failed["status"] == "failed" and "broken.step" in failed["message"]
    assert failed["attempts"] == 2  # retried once
    assert not (out / "broken" / "iso" / "report.json").exists()
    for key, row in rows.items():
        if key[0] == "broken":
            continue
        assert row["status"] == "ok" and row["time_s"] > 0
        ch = imageio.read_exr(str(out / row["outputs"]["exr"]))
        assert ch["R"].shape == (24, 32)
        assert (ch["patch.id"] >= 0).any()  # the fitted camera sees the part
        assert imageio.read_png(str(out / row["outputs"]["png"])).shape[:2] == (24, 32)
        report = json.loads((out / row["outputs"]["report"]).read_text())
        assert report["settings"]["shadows"] is False and "fitted_lamps" in report
        assert 0 < row["coverage"] <= 1
    # the two views of one part are different pictures
    a, b = (imageio.read_exr(str(out / rows[("teapot_freeglut", v)]["outputs"]["exr"]))
            for v in ("iso", "front"))
    assert not np.array_equal(a["patch.id"], b["patch.id"])
    on_disk = json.loads((out / "summary.json").read_text())
    assert len(on_disk["jobs"]) == 4
    assert all({"part", "view", "status", "message", "time_s", "outputs"} <= set(r)
               for r in on_disk["jobs"])
    page = (out / "index.html").read_text()
    assert page.count("<tr class=") == 4 and page.count('<img src="') == 3


def test_resume_runs_nothing_the_second_time(tmp_path):
    out = tmp_path / "out"
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"file": TEAPOT, "units": "m", "views": ["iso"]},
        {"file": TEACUP, "units": "m", "views": ["top"]}]), str(out))
    first = run_batch(jobs, str(out), workers=2)
    assert first["ok"] == 2
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("render.*")}

    def must_not_run(job):
        raise AssertionError(f"{job['part']} ran again")

    again = run_batch(jobs, str(out), resume=True, run=must_not_run)
    assert again["ok"] == 2 and again["failed"] == 0
    assert all(r.get("skipped") for r in again["jobs"])
    assert {p: p.stat().st_mtime_ns for p in out.rglob("render.*")} == stamps
    # a job without its report is incomplete: resume runs that one only
    (out / "teacup_freeglut" / "top" / "report.json").unlink()
    ran = []

    def record(job):
        ran.append(job["part"])
        return batch.run_job(job)

    third = run_batch(jobs, str(out), resume=True, run=record, workers=1)
    assert third["ok"] == 2
    assert (out / "teacup_freeglut" / "top" / "report.json").exists()
    assert not by_job(third)[("teacup_freeglut", "top")].get("skipped")
    assert by_job(third)[("teapot_freeglut", "iso")].get("skipped")


def test_a_worker_killed_mid_job_is_survived_and_recorded(tmp_path):
    out = tmp_path / "out"
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"name": "victim", "file": TEACUP, "units": "m", "views": ["iso"]},
        {"file": TEAPOT, "units": "m", "views": ["iso", "top", "front", "back"]}]), str(out))

    def kill_for_victim(job):  # a local function: pickled by value into the workers
        import os as os_
        from cylinderlight import batch as batch_
        if job["part"] == "victim":
            os_._exit(3)  # the worker process dies as in a segfault
        return batch_.run_job(job)

    summary = run_batch(jobs, str(out), workers=2, run=kill_for_victim)
    rows = by_job(summary)
    assert len(rows) == 5 and summary["ok"] == 4 and summary["failed"] == 1
    victim = rows[("victim", "iso")]
    assert victim["status"] == "failed" and victim["attempts"] == 2
    assert "KilledWorker" in victim["message"]
    # the others ran once: the death failed no job queued behind the victim
    assert all(rows[("teapot_freeglut", v)]["status"] == "ok" and
               rows[("teapot_freeglut", v)]["attempts"] == 1
               for v in ("iso", "top", "front", "back"))


def test_a_part_is_read_once_per_process(tmp_path, monkeypatch):
    from cylinderlight import geometry
    calls = []
    real = geometry.read_bpt
    monkeypatch.setattr(geometry, "read_bpt", lambda p: calls.append(p) or real(p))
    monkeypatch.setattr(batch, "_PARTS", {})
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"file": TEAPOT, "units": "m", "views": ["iso", "front"]}]), str(tmp_path / "out"))
    rows = [batch.run_job(j) for j in jobs]
    assert [r["status"] for r in rows] == ["ok", "ok"] and calls == [TEAPOT]


def test_a_directory_of_cad_files_gets_the_defaults(tmp_path):
    for name in ("a.step", "b.brep", "notes.txt"):
        (tmp_path / name).write_text("x")
    jobs = batch.load_jobs(str(tmp_path), str(tmp_path / "out"))
    assert [(j["part"], j["view_name"]) for j in jobs] == [
        (p, v) for p in ("a", "b") for v in ("iso", "front", "top")]
    assert all(j["lighting"] == "tunnel" for j in jobs)


def test_overrides_apply_to_every_job(tmp_path):
    jobs = batch.load_jobs(write_jobs(tmp_path, [{"file": TEAPOT, "width": 64}]),
                           str(tmp_path / "out"), {"width": 20, "antialias": None})
    assert jobs[0]["width"] == 20 and jobs[0]["antialias"] == 1


@pytest.mark.parametrize("part, key", [
    ({"file": TEAPOT, "views": ["sideways"]}, "parts[0].views[0]"),
    ({"file": TEAPOT, "antialias": 0}, "parts[0].antialias"),
    ({"file": TEAPOT, "run": ["shade"]}, "parts[0].run"),
    ({"file": TEAPOT, "run": ["render", "grid"]}, "parts[0].run"),
    ({"file": "part.xyz"}, "parts[0].file"),
    ({"file": TEAPOT, "colour": 1}, "parts[0]"),
    ({"file": TEAPOT, "material": "Gold"}, "parts[0].material"),
    ({"file": TEAPOT, "threads": -1}, "parts[0].threads"),
])
def test_bad_jobs_file_names_the_file_and_key(tmp_path, part, key, capsys):
    path = write_jobs(tmp_path, [part])
    with pytest.raises(SceneError, match="^" + re.escape(f"jobs.json: {key}")):
        batch.load_jobs(path, str(tmp_path / "out"))
    assert main(["batch", path, "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cylinderlight: error: jobs.json: " + key)
    assert not (tmp_path / "out").exists()


def test_ctrl_c_cancels_cleanly(tmp_path):
    """SIGINT once two quick jobs are done, while two slow ones (tunnel shadows) run: status 130,
    a summary of the two finished, and no worker process left behind."""
    import signal
    import subprocess
    import sys
    import time

    psutil = pytest.importorskip("psutil")
    jobs = write_jobs(tmp_path, [
        {"file": TEAPOT, "units": "m", "views": ["iso", "front"]},
        {"name": "slow", "file": TEAPOT, "units": "m", "views": ["top", "back"], "shadows": True,
         "width": 200, "height": 150, "antialias": 2}])
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cylinderlight.cli", "batch", jobs, "-o",
                             str(out)], stderr=subprocess.PIPE, text=True)
    try:
        seen = ""
        while "2 done" not in seen:
            line = proc.stderr.readline()
            assert line, f"the batch ended before two jobs were done: {seen}"
            seen += line
        children = psutil.Process(proc.pid).children(recursive=True)
        assert children  # the LocalCluster's worker processes
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
        assert "cancelled" in proc.stderr.read()
    finally:
        proc.kill()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["total"] == 4 and summary["ok"] >= 2 and summary["not_run"] >= 1
    assert all(r["status"] == "ok" for r in summary["jobs"])
    deadline = time.monotonic() + 10
    while any(c.is_running() for c in children) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(c.is_running() and c.status() != psutil.STATUS_ZOMBIE for c in children)


def test_a_before_after_pair_gets_the_change(tmp_path):
    """The same part twice changes nothing; the same part in grey clay instead of black paint
    changes the picture."""
    out = tmp_path / "out"
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"name": "v1", "file": TEAPOT},
        {"name": "v1_again", "file": TEAPOT, "before": "v1"},
        {"name": "v2_clay", "file": TEAPOT, "before": "v1", "material": "Grey clay"}],
        units="m", views=["iso"]), str(out))
    rows = by_job(run_batch(jobs, str(out), workers=2))
    assert "change" not in rows[("v1", "iso")]
    same, clay = rows[("v1_again", "iso")]["change"], rows[("v2_clay", "iso")]["change"]
    assert same["before"] == "v1" and same["pixels_compared"] > 0
    assert same["rms_change"] == 0 and same["max_change"] == 0
    assert clay["rms_change"] > 0.01 and clay["pixels_changed_1pct"] > 0.1
    assert "RMS" in (out / "index.html").read_text()
    with pytest.raises(SceneError, match=r"parts\[0\]\.before"):
        batch.load_jobs(write_jobs(tmp_path, [{"file": TEAPOT, "before": "teapot_freeglut"}]),
                        str(out))


def test_a_scenes_lux_grid_matches_the_reference(tmp_path):
    """run: grid writes the scene's grids; the office's work plane agrees with the independent
    reference lux of ../shared/reference (within 1 % plus 1e-4 of the largest value)."""
    office = os.path.join(SHARED, "scenes", "office.json")
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"scene": office, "run": ["grid"], "tolerance": 1e-4}]), str(tmp_path / "out"))
    row = batch.run_job(jobs[0])
    got = json.loads((tmp_path / "out" / row["outputs"]["grid"]).read_text())["grids"][0]
    with open(os.path.join(SHARED, "reference", "office_grids.json")) as f:
        want = np.asarray(json.load(f)["grids"][0]["E_cylinder_lux"])
    lux = np.asarray(got["lux"])
    assert lux.shape == want.shape
    assert np.all(np.abs(lux - want) <= 0.01 * want + 1e-4 * want.max())
    assert row["grids"][0]["average"] == pytest.approx(lux.mean())
    assert set(row["outputs"]) == {"grid", "report"}  # no render asked for
    assert batch.completed_row(jobs[0])["grids"] == row["grids"]


def test_the_command_line_on_a_running_scheduler(tmp_path, capsys):
    """--scheduler ADDRESS: the jobs go to an existing cluster (here one worker on loopback),
    which the batch leaves running."""
    from cylinderlight.batch_cluster import local_cluster

    jobs = write_jobs(tmp_path, [{"file": TEAPOT, "units": "m", "views": ["iso", "top"]}])
    cluster = local_cluster(1)
    try:
        assert main(["batch", jobs, "-o", str(tmp_path / "out"), "--scheduler",
                     cluster.scheduler_address, "--width", "16"]) == 0
        assert len(cluster.workers) == 1  # still there
    finally:
        cluster.close()
    assert "2 ok, 0 failed of 2 jobs" in capsys.readouterr().out
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    for r in summary["jobs"]:
        assert imageio.read_png(str(tmp_path / "out" / r["outputs"]["png"])).shape[:2] == (24, 16)


@pytest.mark.parametrize("units", ["m", "mm"])
def test_a_rig_file_lights_the_part_where_it_says(tmp_path, units):
    """A scene file's lamps as the lighting: the rig stands where the file puts it (metres in
    the engine), whatever the part's units."""
    rigs = os.path.join(SHARED, "scenes", "teapot_rows.json")
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"file": TEAPOT, "units": units, "lighting": rigs, "views": ["iso"]}]),
        str(tmp_path / "out"))
    scene = batch._job_scene(jobs[0])
    assert not scene.tunnels and len(scene.rigs) == 1
    np.testing.assert_allclose(scene.rigs[0].origin, [-1.275, 0.825, 1.6], atol=1e-12)
    assert scene.rigs[0].nrows * scene.rigs[0].ntubes == 48


def test_run_seams_writes_the_seam_table_and_its_worst_by_class(tmp_path):
    """run: seams writes SEAMS.json for the job's view and lighting; the summary's row holds,
    per class, the count and the worst seam of that table; and the freeglut teapot's seams are
    classed as the independent analysis in ../shared/data/teaset says (its body's seams along v
    are curvature-continuous, those along u between rows of patches jump in curvature)."""
    jobs = batch.load_jobs(write_jobs(tmp_path, [
        {"file": TEAPOT, "units": "m", "views": ["iso"], "run": ["render", "seams"],
         "width": 96, "height": 72}]), str(tmp_path / "out"))
    row = batch.run_job(jobs[0])
    table = json.loads((tmp_path / "out" / row["outputs"]["seams"]).read_text())
    for cls, worst in row["seams"].items():
        edges = [e for e in table["edges"] if e["class"] == cls]
        assert worst["count"] == len(edges)
        assert worst["worst"] == max(e[worst["measure"]] for e in edges)
    # the analysis: per seam (patch i, patch j) the largest normal angle and curvature jump
    with open(os.path.join(SHARED, "data", "teaset", "ANALYSIS_teapot_freeglut_seams.txt")) as f:
        rows = [line.split() for line in f.readlines()[1:] if line.strip()]
    expected = {tuple(sorted((int(r[0]), int(r[2])))): "G1" if float(r[5]) > 1e-3 else "G2"
                for r in rows if float(r[4]) == 0.0}
    classes = {tuple(sorted(e["faces"])): e["class"] for e in table["edges"] if e["class"]}
    both = set(classes) & set(expected)
    assert len(both) >= 20 and {"G1", "G2"} <= {expected[k] for k in both}
    assert {k: classes[k] for k in both} == {k: expected[k] for k in both}
    from cylinderlight.batch_summary import index_html
    page = index_html({"jobs": [row], "total": 1, "ok": 1, "failed": 0, "not_run": 0,
                       "time_s": 1.0}, "seams")
    assert f'{row["seams"]["G1"]["count"]} G1 (worst' in page
