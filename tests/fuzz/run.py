"""Run the coverage-guided fuzzers (tools/run_fuzz.sh; `make test` runs them short through
tests/cli/test_fuzz.py), and write their figures to build/bench/fuzz-<target>-<mode>.json.

Targets: `clib` (libFuzzer, the C library's entry points under ASan/UBSan, tests/fuzz/fuzz_clib.c)
and `scene` (atheris, the scene loader, tests/fuzz/fuzz_scene.py). For each:
  1. the regressions: every input of tests/fuzz/regressions/<target> (the inputs that once
     crashed or hung, kept as they were found) must pass;
  2. fresh: a bounded run from tests/fuzz/corpus/<target> (libFuzzer runs each of its inputs
     first: they must pass too, and give the corpus' coverage), its new inputs in
     build/fuzz/new/<target> (emptied first in a short run; the repository's corpus is read,
     never written; `--merge` folds the new inputs into it, minimised, keeping the hand-written
     seeds, seed-*). A crash, an uncaught exception, a sanitizer report or an input slower than
     --timeout fails the run and is written to build/fuzz/crashes/<target>/.

usage: run.py [--seconds N] [--timeout S] [--long] [--merge] [target ...]
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FUZZ = os.path.join(ROOT, "tests", "fuzz")
BUILD = os.path.join(ROOT, "build", "fuzz")
PYTHON = os.path.join(ROOT, ".venv", "bin", "python")
# libFuzzer's -merge runs the target again as its argv[0]: the scene target is an executable script
# (its `env python3` is the venv's, first on PATH)
TARGETS = {"clib": [os.path.join(BUILD, "fuzz_clib")],
           "scene": [os.path.join(FUZZ, "fuzz_scene.py")]}
# libFuzzer's status lines: "#39372	DONE   cov: 409 ft: 769 corp: 44/22Kb ...".
STATUS = re.compile(r"^#(\d+)\s+\w+\s+cov: (\d+) ft: (\d+) corp: (\d+)", re.M)
SANITIZERS = {"ASAN_OPTIONS": "abort_on_error=1:detect_leaks=1",
              "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1"}


TOTAL = re.compile(r"INFO: Loaded \d+ modules\s+\((\d+) inline 8-bit counters\)")


def status(log):
    """(execs, edges, features, corpus) of the last status line of a libFuzzer log."""
    found = STATUS.findall(log)
    return tuple(int(v) for v in found[-1]) if found else (0, 0, 0, 0)


def fuzz(target, args, log_name):
    """Run the target with libFuzzer's arguments; (exit status, log text, seconds)."""
    os.makedirs(BUILD, exist_ok=True)
    env = dict(os.environ, **SANITIZERS)
    env["PATH"] = os.path.dirname(PYTHON) + os.pathsep + env.get("PATH", "")
    t0 = time.monotonic()
    with open(os.path.join(BUILD, log_name), "w+") as log:
        rc = subprocess.run(TARGETS[target] + args, stdout=log, stderr=subprocess.STDOUT,
                            env=env, cwd=BUILD).returncode
        log.seek(0)
        text = log.read()
    return rc, text, time.monotonic() - t0


def inputs(folder):
    return sorted(os.listdir(folder)) if os.path.isdir(folder) else []


def run(target, seconds, timeout, long, merge):
    """Replay and fuzz one target; its figures (a dict, also written as JSON)."""
    corpus = os.path.join(FUZZ, "corpus", target)
    regressions = os.path.join(FUZZ, "regressions", target)
    work = os.path.join(BUILD, "new", target)
    crashes = os.path.join(BUILD, "crashes", target)
    os.makedirs(work, exist_ok=True)
    os.makedirs(crashes, exist_ok=True)
    common = [f"-timeout={timeout}", "-rss_limit_mb=3000", "-print_final_stats=1",
              f"-artifact_prefix={crashes}/"]
    figures = {"target": target, "mode": "long" if long else "short", "timeout_s": timeout}

    # the regressions apart (the fresh run below starts by running every input of the corpus)
    rc, log, secs = fuzz(target, common + ["-runs=0", regressions], f"{target}-replay.log")
    figures["regressions"] = {"inputs": len(inputs(regressions)), "seconds": round(secs, 1),
                              "passed": rc == 0}
    if rc != 0:
        return figures, f"{target}: a regression input fails (build/fuzz/{target}-replay.log)"
    if not long:  # a short run starts from the kept corpus alone: its time stays the same
        shutil.rmtree(work)
        os.makedirs(work)

    before = set(inputs(crashes))
    # Short: one run, stopped by the first finding. Long: runs restarted after each finding
    # until the time is used (libFuzzer's fork mode cannot restart atheris' script), to count them.
    deadline, execs, secs, rcs, logs = time.monotonic() + seconds, 0, 0.0, [], []
    while not rcs or (long and deadline - time.monotonic() > 5):
        left = max(1, int(deadline - time.monotonic()))
        rc, log, took = fuzz(target, common + [f"-max_total_time={left}", work, corpus],
                             f"{target}-{figures['mode']}-{len(rcs)}.log")
        rcs.append(rc)
        logs.append(log)
        execs += status(log)[0]
        secs += took
    _, edges, features, size = status(logs[-1])
    inited = re.search(r"^#\d+\s+INITED cov: (\d+) ft: (\d+)", logs[0], re.M)
    figures["corpus"] = {"inputs": len(inputs(corpus)),
                         "edges": int(inited.group(1)) if inited else 0,
                         "features": int(inited.group(2)) if inited else 0}
    total = TOTAL.search(logs[-1])
    found = sorted(set(inputs(crashes)) - before)
    figures["fresh"] = {"seconds": round(secs, 1), "runs": len(rcs), "execs": execs,
                        "execs_per_s": round(execs / secs, 1) if secs else 0, "edges": edges,
                        "edges_instrumented": int(total.group(1)) if total else None,
                        "features": features, "corpus": size,
                        "crashes": sum(f.startswith(("crash-", "leak-")) for f in found),
                        "hangs": sum(f.startswith("timeout-") for f in found),
                        "slow": sum(f.startswith("slow-unit-") for f in found),
                        "ooms": sum(f.startswith("oom-") for f in found), "found": found,
                        "passed": not any(rcs) and all(f.startswith("slow") for f in found)}
    if merge:
        merged = os.path.join(BUILD, "merged", target)
        shutil.rmtree(merged, ignore_errors=True)
        os.makedirs(merged)
        # the fewest inputs that keep every edge (not every hit count: a tenth of the files)
        fuzz(target, common + ["-merge=1", "-use_counters=0", merged, corpus, work],
             f"{target}-merge.log")
        for seed in inputs(corpus):  # the hand-written seeds stay, readable
            if seed.startswith("seed-"):
                shutil.copy(os.path.join(corpus, seed), merged)
        shutil.rmtree(corpus)
        shutil.copytree(merged, corpus)
        figures["merged_corpus"] = len(inputs(corpus))
    os.makedirs(os.path.join(ROOT, "build", "bench"), exist_ok=True)
    with open(os.path.join(ROOT, "build", "bench", f"fuzz-{target}-{figures['mode']}.json"),
              "w") as f:
        json.dump(figures, f, indent=1)
    if not figures["fresh"]["passed"]:
        return figures, (f"{target}: the fuzzer found {', '.join(found) or 'a failure'} in "
                         f"build/fuzz/crashes/{target} (logs build/fuzz/{target}-"
                         f"{figures['mode']}-*.log)")
    return figures, None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("targets", nargs="*", help=f"some of {', '.join(sorted(TARGETS))} (all)")
    ap.add_argument("--seconds", type=int, default=10, help="fresh fuzzing per target")
    ap.add_argument("--timeout", type=int, default=10, help="seconds one input may take")
    ap.add_argument("--long", action="store_true", help="go on after a finding, to count them")
    ap.add_argument("--merge", action="store_true",
                    help="fold the new inputs into tests/fuzz/corpus, minimised")
    a = ap.parse_args(argv)
    unknown = sorted(set(a.targets) - set(TARGETS))
    if unknown:
        ap.error(f"unknown target {unknown[0]} (the targets: {', '.join(sorted(TARGETS))})")
    failures = []
    for target in a.targets or sorted(TARGETS):
        figures, failure = run(target, a.seconds, a.timeout, a.long, a.merge)
        fresh = figures.get("fresh", {})
        corpus = figures.get("corpus", {})
        print(f"fuzz {target}: {figures['regressions']['inputs']} regressions; corpus "
              f"{corpus.get('inputs', 0)} inputs ({corpus.get('edges', 0)} edges); fresh "
              f"{fresh.get('seconds', 0)} s, "
              f"{fresh.get('execs', 0)} execs ({fresh.get('execs_per_s', 0)}/s), "
              f"{fresh.get('edges', 0)} edges, {fresh.get('crashes', 0)} crashes, "
              f"{fresh.get('hangs', 0)} hangs")
        if failure:
            failures.append(failure)
    for f in failures:
        print("FAILED " + f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
