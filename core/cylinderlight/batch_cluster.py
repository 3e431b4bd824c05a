"""Running a batch's jobs on dask.distributed: one job per task, each retried once, none able to
stop the batch.

No scheduler address: a LocalCluster of worker processes on this machine, on loopback only
(127.0.0.1). An address (``tcp://host:8786``): an existing cluster (``dask scheduler``,
``dask worker``; the workers need the project installed). A job that raises, or whose worker
dies (a segfault, out of memory: the scheduler marks the task KilledWorker at the first death,
``distributed.scheduler.allowed-failures`` = 0, and the nanny starts a new worker; no more tasks
are out than the cluster has threads, so a death fails no job queued behind), is resubmitted
once; its second failure is recorded with its message. Progress goes to stderr: done, failed,
left and the time left.
"""
import os
import sys
import time

from .batch import completed_row, run_job
from .batch_compare import add_changes
from .batch_summary import write_summary
from .progress import time_left


def _message(exc):
    """One line: the exception's type and first line (a dead worker's in plain words)."""
    if type(exc).__name__ == "KilledWorker":
        return ("KilledWorker: the worker process died while running the job (a crash, "
                "os._exit or out of memory)")
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _failed_row(job, messages):
    return {"part": job["part"], "view": job["view_name"], "status": "failed",
            "message": messages[-1], "time_s": None, "outputs": {}, "coverage": None,
            "attempts": len(messages), "messages": messages}


class Progress:
    """`batch: N done, F failed, L left, about T s left` on stderr after each job."""

    def __init__(self, total, stream=sys.stderr, clock=time.monotonic):
        self.total, self.stream, self.clock = total, stream, clock
        self.start = clock()
        self.done = self.failed = 0

    def __call__(self, row):
        self.done += row["status"] == "ok"
        self.failed += row["status"] == "failed"
        finished = self.done + self.failed
        left = time_left(self.clock() - self.start, finished / self.total) if self.total else 0
        eta = f", about {left:.0f} s left" if left is not None and finished < self.total else ""
        self.stream.write(f"batch: {self.done} done, {self.failed} failed, "
                          f"{self.total - finished} left{eta}  ({row['part']}/{row['view']}: "
                          f"{row['status']})\n")
        self.stream.flush()


def local_cluster(workers):
    """A LocalCluster of `workers` processes with one thread each, on 127.0.0.1 only, without
    the dashboard, its workers' logs silenced (their failures are in the summary); a worker's
    death fails its task at once (allowed-failures 0: the batch retries it itself)."""
    import logging

    import dask
    from distributed import LocalCluster
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                            host="127.0.0.1", dashboard_address=None, protocol="tcp",
                            # the scheduler's HTTP server (metrics) on a free loopback port, not
                            # on 8787, which another batch may hold
                            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                            silence_logs=logging.CRITICAL)  # failures: in the summary


def run_batch(jobs, out_dir, scheduler=None, workers=2, resume=False, run=run_job,
              stream=sys.stderr, title="CylinderLight batch"):
    """Run the jobs (batch.load_jobs) on Dask: scheduler None (a LocalCluster of `workers`
    processes, closed at the end), a scheduler's address, or a running LocalCluster (left
    running). Writes out_dir/summary.json and index.html, also when interrupted (Ctrl-C cancels
    the tasks left; the summary lists the jobs finished), and returns the summary. run(job) ->
    row is the task (tests and the benchmark swap in one that kills its worker)."""
    start = time.monotonic()
    rows, todo = {}, []
    for k, job in enumerate(jobs):
        done = completed_row(job) if resume else None
        if done is not None:
            rows[k] = dict(done, skipped=True, message="skipped (--resume): outputs complete")
        else:
            todo.append(k)
    try:
        if todo:
            _run_on_dask(jobs, todo, rows, scheduler, workers, run, Progress(len(todo), stream))
        add_changes(jobs, rows, out_dir)
    finally:
        summary = write_summary(out_dir, [rows[k] for k in sorted(rows)], len(jobs),
                                time.monotonic() - start, title)
    return summary


def _run_on_dask(jobs, todo, rows, scheduler, workers, run, progress):
    """Fill rows[k] for the jobs k of todo: a task each, a failed one resubmitted once. No more
    tasks are out than the cluster has threads, so that a worker holds only the job it runs and
    its death fails no job queued behind (Dask hands a worker every task it is given at once)."""
    from distributed import Client, as_completed

    cluster = None
    if not isinstance(scheduler, str):  # the workers share this machine's cores, and so do
        cluster = scheduler or local_cluster(workers)  # the threads of their renders
        share = max(1, (os.cpu_count() or 1) // len(cluster.workers))
        jobs = [dict(j, threads=j["threads"] or share) for j in jobs]
    try:
        client = Client(cluster or scheduler)
    except OSError as e:
        raise OSError(f"scheduler {scheduler}: {e}") from None
    futures, waiting, retries = {}, list(reversed(todo)), []
    messages = {k: [] for k in todo}
    pending = as_completed()

    def fill():
        """Submit retries first, then new jobs, while fewer are out than the live workers have
        threads (at least one: a dead worker's replacement may still be starting)."""
        slots = max(1, sum(client.nthreads().values()))
        while (retries or waiting) and pending.count() < slots:
            k = retries.pop() if retries else waiting.pop()
            fut = client.submit(run, jobs[k], key=f"job-{k}-{len(messages[k])}", pure=False)
            futures[fut] = k
            pending.add(fut)

    try:
        fill()
        for fut in pending:
            k = futures[fut]
            if fut.status == "finished":
                rows[k] = dict(fut.result(), attempts=len(messages[k]) + 1)
                if messages[k]:
                    rows[k]["messages"] = messages[k]
                progress(rows[k])
            else:
                exc = fut.exception() if fut.status == "error" else None
                messages[k].append(_message(exc) if exc is not None else f"task {fut.status}")
                if len(messages[k]) < 2:  # the one retry, on whichever worker is free
                    retries.append(k)
                else:
                    rows[k] = _failed_row(jobs[k], messages[k])
                    progress(rows[k])
            fill()
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        if cluster is not None and cluster is not scheduler:
            cluster.close()
