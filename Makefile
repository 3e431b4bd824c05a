# CylinderLight: build, demo, tests, install into FreeCAD.
# The two commands of the README:   make demo   and   make test
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
CC ?= cc
# -fvisibility=hidden: the library exports only the CL_API functions of core/clib/cylinderlight.h
CFLAGS_COMMON := -std=c11 -D_GNU_SOURCE -fPIC -fvisibility=hidden -Wall -Wextra \
  -Wno-unused-parameter -pthread
# -O3: the shadow stage's loops unrolled and vectorised; the same IEEE operations in the same order
# (ISO C: no contraction into FMA), so the same images as -O2, in less time (bench_render --compare)
CFLAGS ?= -O3 -g
LIBDIR := core/cylinderlight/lib
SRC := $(wildcard core/clib/*.c)
HDR := $(wildcard core/clib/*.h)

.PHONY: all lib lib-sanitize lib-tsan setup demo test test-engine test-freecad test-gui test-sanitize fuzz fuzz-build bench install-freecad uninstall-freecad clean

all: lib

lib: $(LIBDIR)/libcylinderlight.so

$(LIBDIR)/libcylinderlight.so: $(SRC) $(HDR) Makefile
	@mkdir -p $(LIBDIR)
	$(CC) $(CFLAGS_COMMON) $(CFLAGS) -shared -o $@.tmp $(SRC) -lm -Wl,--no-undefined && mv $@.tmp $@

# AddressSanitizer + UndefinedBehaviorSanitizer build, loaded by tests/clib/test_sanitize.py.
lib-sanitize: $(LIBDIR)/libcylinderlight-sanitize.so

$(LIBDIR)/libcylinderlight-sanitize.so: $(SRC) $(HDR) Makefile
	@mkdir -p $(LIBDIR)
	$(CC) $(CFLAGS_COMMON) -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined \
	  -fno-sanitize-recover=undefined -shared -o $@.tmp $(SRC) -lm && mv $@.tmp $@

# The libFuzzer target of the C library's entry points, under ASan + UBSan (tests/fuzz/run.py).
FUZZ_CC ?= clang
fuzz-build: build/fuzz/fuzz_clib

build/fuzz/fuzz_clib: tests/fuzz/fuzz_clib.c $(SRC) $(HDR) Makefile
	@mkdir -p build/fuzz
	$(FUZZ_CC) $(CFLAGS_COMMON) -O1 -g -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined \
	  -fno-sanitize-recover=all -Icore/clib -o $@.tmp tests/fuzz/fuzz_clib.c $(SRC) -lm && mv $@.tmp $@

# ThreadSanitizer build, loaded by tests/clib/test_sanitize.py: the state the workers share.
lib-tsan: $(LIBDIR)/libcylinderlight-tsan.so

$(LIBDIR)/libcylinderlight-tsan.so: $(SRC) $(HDR) Makefile
	@mkdir -p $(LIBDIR)
	$(CC) $(CFLAGS_COMMON) -O1 -g -fsanitize=thread -shared -o $@.tmp $(SRC) -lm && mv $@.tmp $@

setup:
	@bash tools/setup.sh

# 1. The demo: set up, render the bundled example, print where the pictures are.
demo: setup
	@$(VENV)/bin/cylinderlight render examples/teapot/teapot.json -o build/demo/teapot.exr \
	  --png build/demo/teapot.png --report build/demo/teapot_report.json

# 2. All the tests: engine (pytest), FreeCAD headless, GUI smoke test under Xvfb.
test: setup
	@bash tools/run_tests.sh

# The hostile-input campaign, long: the coverage-guided fuzzers (tests/fuzz, 10 min each) and the
# property, Ctrl-C and output-path tests 20 times over against the sanitizer build. `make test`
# runs it short.
fuzz: setup
	@bash tools/run_fuzz.sh

bench: setup
	@bash tools/run_bench.sh

install-freecad: setup
	@$(PY) tools/install_freecad.py install

uninstall-freecad:
	@$(PY) tools/install_freecad.py uninstall

clean:
	rm -rf $(LIBDIR) build
