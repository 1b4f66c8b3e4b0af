# The two commands of the README:
#   make test   install dependencies, build, run every test
#   make demo   install dependencies, build, run the pipeline on the simulated rig
# Other targets: deps, build, bench, lint, asan, clean. Binary directory: out/ (build/ is a stage).
OUT ?= out
BUILD_TYPE ?= RelWithDebInfo
JOBS ?= $(shell nproc)

.PHONY: all deps configure build test test-fast demo bench lint asan clean

all: build

deps:
	@scripts/install-deps

configure: deps
	@mkdir -p $(OUT)
	@cmake -S . -B $(OUT) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_ARGS) > $(OUT)/configure.log 2>&1 \
	  || (cat $(OUT)/configure.log; exit 1)

build: configure
	@cmake --build $(OUT) -j $(JOBS)

test: build
	@cd $(OUT) && ctest --output-on-failure -j $(JOBS) --timeout 900

# Everything but the slow end-to-end tests.
test-fast: build
	@cd $(OUT) && ctest --output-on-failure -j $(JOBS) -LE e2e

demo: build
	@scripts/demo $(OUT)

bench: build
	@$(OUT)/bench/srf_micro_bench --benchmark_out=$(OUT)/bench-results.json --benchmark_out_format=json

lint: build
	@scripts/lint --changed

asan:
	@$(MAKE) test OUT=out-asan BUILD_TYPE=Debug CMAKE_ARGS="-DSRF_ASAN=ON -DSRF_UBSAN=ON"

clean:
	rm -rf $(OUT)
