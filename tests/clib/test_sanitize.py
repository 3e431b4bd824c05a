"""The C library under AddressSanitizer and UndefinedBehaviorSanitizer: every entry point, with good
and bad arguments, without an out-of-bounds access, a leak of control or undefined behaviour."""
import os
import subprocess
import sys

import pytest

from _paths import ROOT
SAN_LIB = os.path.join(ROOT, "core", "cylinderlight", "lib", "libcylinderlight-sanitize.so")
TSAN_LIB = os.path.join(ROOT, "core", "cylinderlight", "lib", "libcylinderlight-tsan.so")


def runtime(name):
    out = subprocess.run(["cc", f"-print-file-name={name}"], capture_output=True, text=True)
    return out.stdout.strip()


def test_c_library_is_clean_under_sanitizers():
    # make rebuilds it whenever a source or header changed (a stale build would not match the
    # header's structs and calls)
    subprocess.run(["make", "-s", "-C", ROOT, "lib-sanitize"], check=True)
    env = dict(os.environ)
    env["CYLINDERLIGHT_LIB"] = SAN_LIB
    env["LD_PRELOAD"] = " ".join([runtime("libasan.so"), runtime("libubsan.so")])
    env["ASAN_OPTIONS"] = "detect_leaks=0:abort_on_error=1"
    env["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "_sanitize_driver.py")],
                       capture_output=True, text=True, env=env, timeout=600)
    report = p.stdout + p.stderr
    assert "AddressSanitizer" not in report and "runtime error" not in report, report[-4000:]
    assert p.returncode == 0, report[-4000:]
    assert "all calls returned as documented" in p.stdout


def test_shared_worker_state_is_race_free_under_tsan():
    """cl_shade's workers record their first error in one place (a C11 atomic, first wins, with
    its message): ThreadSanitizer reports no data race (a volatile int written by every failing
    worker was one)."""
    subprocess.run(["make", "-s", "-C", ROOT, "lib-tsan"], check=True)
    env = dict(os.environ, CYLINDERLIGHT_LIB=TSAN_LIB, LD_PRELOAD=runtime("libtsan.so"),
               TSAN_OPTIONS="halt_on_error=1:report_signal_unsafe=0")
    p = subprocess.run([sys.executable, os.path.join(ROOT, "tests", "_tsan_driver.py")],
                       capture_output=True, text=True, env=env, timeout=600)
    report = p.stdout + p.stderr
    assert "ThreadSanitizer" not in report, report[-4000:]
    assert p.returncode == 0, report[-4000:]
    assert "all calls returned as documented" in p.stdout


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))
