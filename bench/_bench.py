"""What the bench scripts share: where the checkout and the shared data are, the import path, CPU
time, and writing the JSON figures whole or not at all.

Importing this module puts core/ (the `cylinderlight` package), the checkout root
(`freecad_cylinderlight`) and tests/ (the `reference` package the tests use too, and the tests'
helper modules) first on sys.path, so that a script run as `.venv/bin/python bench/X.py` from any
directory imports this checkout's code. Import it before any project module.
"""
import json
import os
import platform
import resource
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORE = os.path.join(ROOT, "core")
TESTS = os.path.join(ROOT, "tests")
SHARED = os.path.join(os.path.dirname(ROOT), "shared")  # ../shared beside the checkout
SCENES = os.path.join(SHARED, "scenes")
OUT_DIR = os.path.join(ROOT, "build", "bench")  # where the scripts write their figures by default


def on_sys_path(*dirs):
    """Put dirs at the front of sys.path in this order (moved there if already on it)."""
    for d in reversed(dirs):
        while d in sys.path:
            sys.path.remove(d)
        sys.path.insert(0, d)


on_sys_path(CORE, ROOT, TESTS)


def cpu_seconds():
    """User + system CPU seconds of this process, all threads (other users' load hardly counts)."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def timing_args(doc, repeat=5, threads=2):
    """(repeat, threads) from the command line (--repeat, at least 3; --threads) of a timing
    script described by its docstring doc."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=repeat)
    ap.add_argument("--threads", type=int, default=threads)
    args = ap.parse_args()
    return max(3, args.repeat), args.threads


def timed(fn):
    """(fn(), wall seconds, process CPU seconds) of one call."""
    w, c = time.perf_counter(), cpu_seconds()
    out = fn()
    return out, time.perf_counter() - w, cpu_seconds() - c


def machine():
    """The machine the figures were measured on, in a few words: CPU model, CPUs, system."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            model = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{model}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}"


def write_json(path, obj, indent=1):
    """Write obj as JSON to path, whole or not at all (cylinderlight.imageio.atomic_path: a
    temporary file beside it, renamed into place), creating its directory, with a "meta" entry:
    when, on what machine (load average included: the machine may be shared) and by which
    command the figures were measured (tools/performance_page.py shows them). NaN is written as
    such: a figure that could not be measured stays in the table."""
    from cylinderlight.imageio import atomic_path

    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": machine(),
            "load_average": [round(x, 2) for x in os.getloadavg()],
            "command": " ".join([os.path.relpath(sys.argv[0], ROOT)] + sys.argv[1:])}
    if isinstance(obj, dict):
        obj = dict(obj, meta=meta)
    with atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            json.dump(obj, f, indent=indent)
            f.write("\n")
