#!/usr/bin/env bash
# All the tests: the engine and FreeCAD headless tests (pytest, including the AddressSanitizer /
# UndefinedBehaviorSanitizer run of the C library) and the GUI smoke test under Xvfb.
# Exits non-zero on any failure.
set -uo pipefail
cd "$(dirname "$0")/.."
status=0
make -s lib lib-sanitize fuzz-build || exit 1
mkdir -p build/test-artefacts
.venv/bin/python -m pytest tests "$@" || status=1
if [ -f tests/gui/gui_smoke.py ]; then
    echo "== GUI smoke test (FreeCAD under Xvfb)"
    if bash tests/gui/run_gui_smoke.sh; then
        echo "GUI smoke test: 1 passed, 0 failed"
    else
        echo "GUI smoke test: 0 passed, 1 failed"
        status=1
    fi
fi
exit $status
