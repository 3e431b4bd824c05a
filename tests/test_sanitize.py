"""The C library under AddressSanitizer and UndefinedBehaviorSanitizer: every entry point, with good
and bad arguments, without an out-of-bounds access, a leak of control or undefined behaviour."""
import os
import subprocess
import sys

import pytest

from _paths import ROOT
SAN_LIB = os.path.join(ROOT, "core", "cylinderlight", "lib", "libcylinderlight-sanitize.so")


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


if __name__ == "__main__":
    sys.exit(pytest.main([__file__]))
