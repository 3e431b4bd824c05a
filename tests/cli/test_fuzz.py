"""The coverage-guided fuzzers, short (tests/fuzz/run.py; `make fuzz` runs them long): the C
library's entry points under libFuzzer with ASan/UBSan, and the scene loader under atheris. Each
replays the corpus the repository keeps and its regressions (inputs that once crashed or hung),
then fuzzes afresh for CYLINDERLIGHT_FUZZ_SECONDS (10) seconds; any crash, sanitizer report,
uncaught exception or input slower than 60 s fails, its input in build/fuzz/crashes/<target>.
(`make fuzz` holds each input to 10 s: the slow inputs are its to find, tests/fuzz/open has the
one still open, 18 s, which a short run meets rarely but must not fail on.)"""
import json
import os
import subprocess
import sys

import pytest

from _paths import ROOT

SECONDS = os.environ.get("CYLINDERLIGHT_FUZZ_SECONDS", "10")


@pytest.mark.parametrize("target", ["clib", "scene"])
def test_fuzzer_finds_nothing(target):
    if target == "clib":  # clang and its fuzzer runtime: tools/setup.sh installs them
        subprocess.run(["make", "-s", "-C", ROOT, "fuzz-build"], check=True)
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "fuzz", "run.py"), target,
                        "--seconds", SECONDS, "--timeout", "60"], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    with open(os.path.join(ROOT, "build", "bench", f"fuzz-{target}-short.json")) as f:
        figures = json.load(f)
    corpus, fresh = figures["corpus"], figures["fresh"]
    # the kept inputs ran (a target that fails to start runs nothing), and the fresh run fuzzed
    assert figures["regressions"]["inputs"] == len(os.listdir(
        os.path.join(ROOT, "tests", "fuzz", "regressions", target)))
    assert corpus["edges"] > 0 and fresh["edges"] >= corpus["edges"], figures
    assert fresh["execs"] > corpus["inputs"] + 100, figures
    print(p.stdout)
