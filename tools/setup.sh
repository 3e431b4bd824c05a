#!/usr/bin/env bash
# Set up everything CylinderLight needs on Debian 12, from the project's own files; idempotent and
# fast when nothing is missing:
#   - FreeCAD, Xvfb, a C compiler, clang with its sanitizer and libFuzzer runtimes (the fuzzer of
#     the C library, tests/fuzz) (Debian packages, when missing; as root or with sudo);
#   - .venv from the system Python that FreeCAD uses, with --system-site-packages (FreeCAD, numpy);
#   - OpenEXR, the test tools (pytest, hypothesis, atheris) and dask.distributed (the batch's
#     extra, which its tests need) from PyPI, the project installed in editable mode;
#   - the C library (make lib).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
say() { echo "setup: $*" >&2; }

need=()
command -v freecadcmd >/dev/null 2>&1 || need+=(freecad)
command -v xvfb-run >/dev/null 2>&1 || need+=(xvfb xauth)
command -v cc >/dev/null 2>&1 || need+=(gcc libc6-dev)
command -v make >/dev/null 2>&1 || need+=(make)
# libclang-rt-14-dev (Debian 12's clang is 14) holds libFuzzer and ASan for clang: only recommended
# by clang, so named
command -v clang >/dev/null 2>&1 || need+=(clang)
[ -e "$(clang -print-resource-dir 2>/dev/null)/lib/linux/libclang_rt.fuzzer-$(uname -m).a" ] ||
    need+=(libclang-rt-14-dev)
/usr/bin/python3 -c "import venv, ensurepip" >/dev/null 2>&1 || need+=(python3-venv)
/usr/bin/python3 -c "import numpy" >/dev/null 2>&1 || need+=(python3-numpy)
if [ ${#need[@]} -gt 0 ]; then
    say "installing Debian packages: ${need[*]}"
    SUDO=""
    [ "$(id -u)" = 0 ] || SUDO=sudo
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${need[@]}"
fi

if [ ! -x .venv/bin/python ]; then
    say "creating .venv from /usr/bin/python3 (with system site packages)"
    /usr/bin/python3 -m venv --system-site-packages .venv
fi
# FreeCAD's modules (FreeCAD, Part) live outside sys.path: add them for the venv.
SITE=$(.venv/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")
[ -f "$SITE/freecad_path.pth" ] || echo "/usr/lib/freecad-python3/lib" > "$SITE/freecad_path.pth"

STAMP=.venv/.cylinderlight-installed
WANT=$(cat pyproject.toml | sha1sum | cut -d' ' -f1)
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ] || [ ! -x .venv/bin/cylinderlight ]; then
    say "installing Python packages (OpenEXR, pytest, atheris, dask.distributed) and the project"
    .venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test,batch]"
    echo "$WANT" > "$STAMP"
fi

make -s lib
say "ready ($ROOT/.venv/bin/cylinderlight)"
