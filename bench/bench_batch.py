"""Throughput of the batch (core/cylinderlight/batch*.py) on 20 small jobs, in the same run:
- one after another in this process (batch.run_job in a loop: the baseline);
- on a LocalCluster of 2 worker processes (1 thread each, loopback) through run_batch, with the
  cluster's start timed apart;
- the scheduling overhead per job: 20 jobs that do nothing, through the same run_batch;
- a fault run: the same 20 jobs, one of which kills its worker process (os._exit, as a segfault
  would): the batch must finish, that job be recorded as failed and the others complete.
Jobs: the freeglut teapot, teacup and teaspoon (.bpt, 32, 26 and 16 patches) in 7 named views
(the first 20 of 21 part-views), the fitted light tunnel, black car paint, no shadows. Prints the
figures and writes build/bench/batch.json. Usage:
    .venv/bin/python bench/bench_batch.py [--width 320 --height 240 --antialias 2] [--workers 2]
"""
import argparse
import json
import os
import shutil
import tempfile
import time

import _bench  # first: puts this checkout's core/ and root on sys.path

from cylinderlight import batch
from cylinderlight.batch_cluster import local_cluster, run_batch

TEASET = os.path.join(_bench.SHARED, "data", "teaset")
PARTS = ("teapot_freeglut.bpt", "teacup_freeglut.bpt", "teaspoon_freeglut.bpt")
VIEWS = ["iso", "front", "top", "back", "left", "right", "bottom"]
VICTIM = ("teacup_freeglut", "top")


def nothing(job):
    """A job that does no work: what is left of its time is the batch's own."""
    return {"part": job["part"], "view": job["view_name"], "status": "ok", "message": "",
            "time_s": 0.0, "outputs": {}, "coverage": None}


def kill_victim(job):
    """The fault run's task: the victim's worker dies mid-job, the others render."""
    if (job["part"], job["view_name"]) == VICTIM:
        os._exit(3)
    return batch.run_job(job)


def jobs_in(work, out, args):
    path = os.path.join(work, "jobs.json")
    with open(path, "w") as f:
        json.dump({"defaults": {"width": args.width, "height": args.height,
                                "antialias": args.antialias, "shadows": False, "units": "m",
                                "views": VIEWS},
                   "parts": [{"file": os.path.join(TEASET, p)} for p in PARTS]}, f)
    return batch.load_jobs(path, out)[:20]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--antialias", type=int, default=2)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("-o", "--output", default=os.path.join(_bench.OUT_DIR, "batch.json"))
    args = p.parse_args()
    work = tempfile.mkdtemp(prefix="bench_batch-")
    try:
        load_before = os.getloadavg()[0]
        seq_jobs = jobs_in(work, os.path.join(work, "sequential"), args)
        n = len(seq_jobs)
        seq_rows, seq_s, seq_cpu = _bench.timed(lambda: [batch.run_job(j) for j in seq_jobs])
        print(f"one process: {n} jobs in {seq_s:.2f} s ({seq_s / n:.3f} s per job, "
              f"CPU {seq_cpu:.2f} s)")
        cluster, start_s, _ = _bench.timed(lambda: local_cluster(args.workers))
        try:
            def batch_run(name, run):
                jobs = jobs_in(work, os.path.join(work, name), args)
                t = time.perf_counter()
                s = run_batch(jobs, os.path.join(work, name), scheduler=cluster, run=run)
                return s, time.perf_counter() - t

            par, par_s = batch_run("cluster", batch.run_job)
            print(f"LocalCluster of {args.workers} (started in {start_s:.2f} s): {par['ok']} ok "
                  f"in {par_s:.2f} s ({par_s / n:.3f} s per job), speed-up "
                  f"{seq_s / par_s:.2f} x; the jobs' own times add up to "
                  f"{sum(r['time_s'] for r in par['jobs']):.2f} s in the workers, "
                  f"{sum(r['time_s'] for r in seq_rows):.2f} s in one process")
            idle, idle_s = batch_run("nothing", nothing)
            print(f"scheduling overhead: {n} empty jobs in {idle_s:.3f} s, "
                  f"{1000 * idle_s / n:.1f} ms per job")
            fault, fault_s = batch_run("fault", kill_victim)
            victim = [r for r in fault["jobs"] if (r["part"], r["view"]) == VICTIM][0]
            print(f"fault run: {fault['ok']} ok, {fault['failed']} failed of {fault['total']} "
                  f"in {fault_s:.2f} s; {VICTIM[0]}/{VICTIM[1]}: {victim['status']}, "
                  f"{victim.get('attempts')} attempts, {victim['message']!r}")
        finally:
            cluster.close()
        figures = {
            "jobs": n, "size": [args.width, args.height], "antialias": args.antialias,
            "shadows": False, "workers": args.workers, "threads_per_worker": 1,
            "load_average_before": load_before, "cpu_count": os.cpu_count(),
            "sequential_s": seq_s, "sequential_cpu_s": seq_cpu,
            "sequential_per_job_s": seq_s / n,
            "sequential_ok": sum(r["status"] == "ok" for r in seq_rows),
            "cluster_start_s": start_s, "cluster_s": par_s, "cluster_per_job_s": par_s / n,
            "cluster_ok": par["ok"], "speedup": seq_s / par_s,
            "sequential_job_s_sum": sum(r["time_s"] for r in seq_rows),
            "cluster_job_s_sum": sum(r["time_s"] for r in par["jobs"]),
            "render_s_in_workers": sum(r["render_s"] for r in par["jobs"]),
            "scheduling_overhead_per_job_s": idle_s / n,
            "fault": {"total": fault["total"], "ok": fault["ok"], "failed": fault["failed"],
                      "time_s": fault_s, "victim": "/".join(VICTIM),
                      "victim_status": victim["status"], "victim_attempts": victim.get("attempts"),
                      "victim_message": victim["message"]},
        }
        _bench.write_json(args.output, figures)
        print(f"wrote {args.output}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
