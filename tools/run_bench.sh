#!/usr/bin/env bash
# Every benchmark (bench/README.md): each prints its figures and writes them under build/bench/;
# then docs/performance.md and the README's summary table are written from them
# (tools/performance_page.py).
set -uo pipefail
cd "$(dirname "$0")/.."
mkdir -p build/bench
status=0
for b in bench/bench_*.py bench/error_vs_time.py; do
    [ -f "$b" ] || continue
    echo "== $b"
    if [ "$b" = bench/bench_instructions.py ] && ! command -v valgrind >/dev/null; then
        echo "not run: valgrind is not installed (it counts the instructions; a tool for this bench only)"
        continue
    fi
    .venv/bin/python "$b" || status=1
done
.venv/bin/python tools/performance_page.py || status=1
exit $status
