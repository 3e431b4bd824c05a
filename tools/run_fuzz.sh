#!/usr/bin/env bash
# The hostile-input campaign, long (make fuzz):
#   1. the coverage-guided fuzzers (tests/fuzz/run.py --long): the C library's entry points under
#      libFuzzer with ASan/UBSan and the scene loader under atheris, FUZZ_SECONDS (600) each,
#      going on after each finding to count them; figures in build/bench/fuzz-<target>-long.json,
#      the findings in build/fuzz/crashes/<target>. FUZZ_MERGE=1 folds the new inputs into
#      tests/fuzz/corpus, minimised (then commit them);
#   2. the property tests of the scene loader and the options with 20 times the examples, drawn
#      anew on every run, and 20 times the Ctrl-C and SIGKILL repetitions, with the C library's
#      AddressSanitizer + UndefinedBehaviorSanitizer build (an out-of-bounds access or undefined
#      behaviour aborts the run that meets it, which then fails).
# `make test` runs both short (tests/cli/test_fuzz.py, and the same tests with fewer examples).
set -uo pipefail
cd "$(dirname "$0")/.."
make -s lib-sanitize fuzz-build || exit 1
status=0
merge=()
[ "${FUZZ_MERGE:-0}" = 1 ] && merge=(--merge)
.venv/bin/python tests/fuzz/run.py --long --seconds "${FUZZ_SECONDS:-600}" "${merge[@]}" || status=1
export CYLINDERLIGHT_FUZZ=${CYLINDERLIGHT_FUZZ:-20}
export CYLINDERLIGHT_LIB=$PWD/core/cylinderlight/lib/libcylinderlight-sanitize.so
export LD_PRELOAD="$(cc -print-file-name=libasan.so) $(cc -print-file-name=libubsan.so)"
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
.venv/bin/python -m pytest -q -p no:cacheprovider tests/cli/test_properties.py \
    tests/cli/test_cancel.py tests/cli/test_hostile_input.py tests/cli/test_output_paths.py "$@" \
    || status=1
exit $status
