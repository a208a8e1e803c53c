# Quick start on a fresh Debian 12 machine: `make demo` and `make test` (README.md).
JOBS ?= $(shell nproc)
BUILD ?= build
SAN_BUILD ?= build-sanitize
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 60
CMAKE_ARGS ?=

.PHONY: all deps build test check-sanitize fuzz fuzz-build demo bench clean format

all: build

deps:
	@bash scripts/install-deps.sh

# Configuration output goes to $(BUILD)/configure.log; smoe's own lines (whether the asset tests
# are registered) are shown, and the whole log when configuration fails.
build: deps
	@mkdir -p $(BUILD) && cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_ARGS) >$(BUILD)/configure.log \
	  || { cat $(BUILD)/configure.log; exit 1; }
	@grep '^-- smoe:' $(BUILD)/configure.log || true
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# The whole suite again under AddressSanitizer + UndefinedBehaviorSanitizer (-O1 keeps it quick).
check-sanitize: deps
	@mkdir -p $(SAN_BUILD) && cmake -S . -B $(SAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
	  -DSMOE_SANITIZE=ON -DSMOE_BUILD_BENCH=OFF $(CMAKE_ARGS) >$(SAN_BUILD)/configure.log \
	  || { cat $(SAN_BUILD)/configure.log; exit 1; }
	@grep '^-- smoe:' $(SAN_BUILD)/configure.log || true
	@cmake --build $(SAN_BUILD) -j $(JOBS)
	@# A failed test is run once more: LeakSanitizer's exit-time tracer itself sometimes crashes
	@# ("Tracer caught signal 11 ... LeakSanitizer has encountered a fatal error", no leak
	@# report; google/sanitizers#1353), seen in ~1 of 10 runs of the CLI tests on 2026-12-20. A real
	@# leak or error fails both runs.
	@ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir $(SAN_BUILD) --output-on-failure -j $(JOBS) --repeat until-pass:2

# Every reader's libFuzzer target (tests/fuzz/README.md) for FUZZ_SECONDS each under ASan + UBSan,
# built with clang; fails on any finding and writes $(FUZZ_BUILD)/fuzz-report.md.
fuzz: fuzz-build
	@bash scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

fuzz-build:
	@bash scripts/install-deps.sh fuzz
	@mkdir -p $(FUZZ_BUILD) && CXX=clang++ CC=clang cmake -S . -B $(FUZZ_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" -DSMOE_FUZZ=ON -DSMOE_BUILD_TESTS=OFF -DSMOE_BUILD_BENCH=OFF $(CMAKE_ARGS) \
	  >$(FUZZ_BUILD)/configure.log || { cat $(FUZZ_BUILD)/configure.log; exit 1; }
	@cmake --build $(FUZZ_BUILD) -j $(JOBS) --target smoe_fuzz_targets smoe_oiio

demo: build
	@$(BUILD)/smoe demo --out demo

bench: build
	@bash bench/run.sh $(BUILD)

format:
	@clang-format -i $$(git ls-files '*.h' '*.cpp')

clean:
	rm -rf $(BUILD) $(SAN_BUILD) $(FUZZ_BUILD)
