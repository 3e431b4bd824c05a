#!/usr/bin/env bash
# The GUI smoke test: FreeCAD under Xvfb with an isolated HOME into which the workbench is
# installed (tools/install_freecad.py), running tests/gui/gui_smoke.py; exits with its status.
set -uo pipefail
cd "$(dirname "$0")/../.."
home="$(mktemp -d)"
trap 'rm -rf "$home"' EXIT
mkdir -p build/test-artefacts
HOME="$home" .venv/bin/python tools/install_freecad.py install >/dev/null || exit 1
# a private TMPDIR too: an unsaved document's results go under the temporary directory, which
# another checkout's smoke test running at the same time would share
mkdir -p "$home/tmp"
HOME="$home" TMPDIR="$home/tmp" QTWEBENGINE_DISABLE_SANDBOX=1 timeout 600 \
    xvfb-run -a -s "-screen 0 1280x1024x24" freecad tests/gui/gui_smoke.py \
    > build/test-artefacts/gui_smoke.log 2>&1
status=$?
grep '^gui_smoke:' build/test-artefacts/gui_smoke.log
exit $status
