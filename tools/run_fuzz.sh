#!/usr/bin/env bash
# The hostile-input campaign, long (make fuzz): the property tests of the scene loader and the
# options with 20 times the examples, drawn anew on every run, and 20 times the Ctrl-C and SIGKILL
# repetitions, with the C library's AddressSanitizer + UndefinedBehaviorSanitizer build (an
# out-of-bounds access or undefined behaviour aborts the run that meets it, which then fails).
set -uo pipefail
cd "$(dirname "$0")/.."
make -s lib-sanitize || exit 1
export CYLINDERLIGHT_FUZZ=${CYLINDERLIGHT_FUZZ:-20}
export CYLINDERLIGHT_LIB=$PWD/core/cylinderlight/lib/libcylinderlight-sanitize.so
export LD_PRELOAD="$(cc -print-file-name=libasan.so) $(cc -print-file-name=libubsan.so)"
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
exec .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_properties.py \
    tests/test_cancel.py tests/test_hostile_input.py tests/test_output_paths.py "$@"
