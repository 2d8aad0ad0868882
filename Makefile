# EdgeVLN top-level commands. `make demo` and `make test` set up everything they need.
BUILD ?= build
ASAN_BUILD ?= build-asan
ARM_BUILD ?= build-arm
ARM_CHECK_ARGS ?=
GCC11_BUILD ?= build-gcc11
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 20
JOBS ?= $(shell nproc)
CTEST_ARGS ?=
LAUNCHER := $(if $(shell command -v ccache),-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
CMAKE_ARGS ?=
PREFIX ?= /usr/local

.PHONY: deps build demo test asan arm-check gcc11-check slurm-check fuzz microbench install format clean

deps:
	scripts/install-deps.sh

$(BUILD)/build.ninja:
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(LAUNCHER) $(CMAKE_ARGS)

build: deps $(BUILD)/build.ninja
	cmake --build $(BUILD) -j $(JOBS)

demo: build
	$(BUILD)/bin/edgevln demo

# A passing run removes its scratch files (about 2.5 GB of GGUFs); a failing one keeps them.
test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) -LE heavy $(CTEST_ARGS) && rm -rf test-tmp

# Our own code under ASan+UBSan (llama.cpp itself is built without them). The kill -9 trials
# (label faults) run in `make test` only: they check what the disk holds after a kill, which the
# sanitizers do not change, and they are the longest suite.
asan: deps
	cmake -S . -B $(ASAN_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DEDGEVLN_SANITIZE=ON \
	  -DEDGEVLN_BUILD_BENCH=OFF $(LAUNCHER) $(CMAKE_ARGS)
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j $(JOBS) -LE 'heavy|faults' \
	  && rm -rf test-tmp

# The Jetson's CPU, emulated: an aarch64 cross build (armv8.2-a+dotprod+fp16), the numeric
# suites under qemu-aarch64, and the shipped model's actions compared with this machine's
# (docs/building.md, "For a Jetson"). ARM_CHECK_ARGS=--quick is the bounded subset.
arm-check: build
	scripts/install-deps.sh --arm
	scripts/arm-check.sh $(ARM_CHECK_ARGS) $(BUILD) $(ARM_BUILD)

# JetPack 6's compiler: the whole project with g++-11 -std=c++17, warnings as errors in our code.
gcc11-check: deps
	scripts/install-deps.sh --gcc11
	cmake -S . -B $(GCC11_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=gcc-11 \
	  -DCMAKE_CXX_COMPILER=g++-11 -DEDGEVLN_WARNINGS_AS_ERRORS=ON $(LAUNCHER) $(CMAKE_ARGS)
	cmake --build $(GCC11_BUILD) -j $(JOBS)
	cd $(GCC11_BUILD) && ctest --output-on-failure -j $(JOBS) -R '^(model|vision|llm|driver)_tests$$'

# A split evaluation on a one-node Slurm cluster started on loopback (docs/evaluation.md,
# "On a Slurm cluster"): the array job and its merge against a single-process run.
slurm-check: build
	scripts/install-deps.sh --slurm
	cd $(BUILD) && ctest --output-on-failure -L slurm

# Every parser's libFuzzer target for FUZZ_SECONDS each under ASan+UBSan, built with clang
# (llama.cpp itself uninstrumented); fails on any crash (docs/building.md, "Fuzzing").
fuzz:
	scripts/install-deps.sh --fuzz
	cmake -S . -B $(FUZZ_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=clang \
	  -DCMAKE_CXX_COMPILER=clang++ -DEDGEVLN_FUZZ=ON -DEDGEVLN_BUILD_BENCH=OFF $(LAUNCHER) $(CMAKE_ARGS)
	cmake --build $(FUZZ_BUILD) -j $(JOBS) --target fuzz-targets
	scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

microbench: build
	bench/microbenchmarks.sh $(BUILD)

# bin/edgevln, the library and its CMake/pkg-config package, the shipped data (docs/building.md).
install: build
	cmake --install $(BUILD) --prefix $(PREFIX)

format:
	clang-format -i $$(git ls-files '*.cpp' '*.h')

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(ARM_BUILD) $(GCC11_BUILD)
