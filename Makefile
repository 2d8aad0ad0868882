# EdgeVLN top-level commands. `make demo` and `make test` set up everything they need.
BUILD ?= build
ASAN_BUILD ?= build-asan
JOBS ?= $(shell nproc)
CTEST_ARGS ?=
LAUNCHER := $(if $(shell command -v ccache),-DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
CMAKE_ARGS ?=
PREFIX ?= /usr/local

.PHONY: deps build demo test asan microbench install format clean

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

# Our own code under ASan+UBSan (llama.cpp itself is built without them).
asan: deps
	cmake -S . -B $(ASAN_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DEDGEVLN_SANITIZE=ON \
	  -DEDGEVLN_BUILD_BENCH=OFF $(LAUNCHER) $(CMAKE_ARGS)
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j $(JOBS) -LE heavy \
	  && rm -rf test-tmp

microbench: build
	bench/microbenchmarks.sh $(BUILD)

# bin/edgevln, the library and its CMake/pkg-config package, the shipped data (docs/building.md).
install: build
	cmake --install $(BUILD) --prefix $(PREFIX)

format:
	clang-format -i $$(git ls-files '*.cpp' '*.h')

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)
