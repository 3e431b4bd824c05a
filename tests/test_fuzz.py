"""The coverage-guided fuzzers, short (tests/fuzz/run.py; `make fuzz` runs them long): the C
library's entry points under libFuzzer with ASan/UBSan, and the scene loader under atheris. Each
replays the corpus the repository keeps and its regressions (inputs that once crashed or hung),
then fuzzes afresh for CYLINDERLIGHT_FUZZ_SECONDS (10) seconds; any crash, sanitizer report,
uncaught exception or input slower than 10 s fails, its input in build/fuzz/crashes/<target>."""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SECONDS = os.environ.get("CYLINDERLIGHT_FUZZ_SECONDS", "10")


@pytest.mark.parametrize("target", ["clib", "scene"])
def test_fuzzer_finds_nothing(target):
    if target == "clib":  # clang and its fuzzer runtime: tools/setup.sh installs them
        subprocess.run(["make", "-s", "-C", ROOT, "fuzz-build"], check=True)
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "fuzz", "run.py"), target,
                        "--seconds", SECONDS], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    with open(os.path.join(ROOT, "build", "fuzz", f"{target}-short.json")) as f:
        figures = json.load(f)
    replay, fresh = figures["replay"], figures["fresh"]
    # every kept input ran, and the fresh run did fuzz (a target that fails to start runs nothing)
    kept = sum(len(os.listdir(os.path.join(ROOT, "tests", "fuzz", d, target)))
               for d in ("corpus", "regressions"))
    assert replay["inputs"] == kept and replay["edges"] > 0
    assert fresh["execs"] > 100 and fresh["edges"] >= replay["edges"] * 0.9, figures
    print(p.stdout)
