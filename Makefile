# Thin wrapper over CMake. `make test` and `make run` work on a fresh
# Debian machine: they install what is missing first (scripts/deps.sh).
BUILD   ?= build
JOBS    ?= $(shell nproc 2>/dev/null || echo 2)
CMAKE_FLAGS ?=
PREFIX  ?= /usr/local
FUZZ_SECONDS ?= 600

.PHONY: all build deps configure test run bench install clean asan valgrind fuzz python install-python

all: build

deps:
	@bash scripts/deps.sh

$(BUILD)/CMakeCache.txt: | deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX=$(PREFIX) $(CMAKE_FLAGS)

configure: $(BUILD)/CMakeCache.txt

build: deps configure
	cmake --build $(BUILD) -j $(JOBS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

run: build
	@bash scripts/run.sh $(BUILD)

bench: build
	@bash scripts/deps.sh --bench
	@bash scripts/bench.sh $(BUILD)
	@if ls $(BUILD)/python/fes.*.so >/dev/null 2>&1; then echo "== bench_python.py"; \
	  PYTHONPATH=$(BUILD)/python OMP_WAIT_POLICY=PASSIVE /usr/bin/python3 bench/bench_python.py $(BUILD); fi

install: build
	cmake --install $(BUILD)

# The Python module `fes` into $(BUILD)/python (docs/python.md); `make
# install` installs it too, install-python only it, where Debian's python3
# looks under PREFIX.
python: deps configure
	cmake --build $(BUILD) -j $(JOBS) --target fes_python

install-python: python
	cmake --install $(BUILD) --component python

# Unit and CLI tests under AddressSanitizer + UndefinedBehaviorSanitizer.
asan: deps
	cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DFES_SANITIZE=address,undefined -DFES_OPENMP=OFF $(CMAKE_FLAGS)
	cmake --build build-asan -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ctest --test-dir build-asan --output-on-failure -j $(JOBS)

# Unit and CLI tests under valgrind memcheck (no leak, no invalid access);
# scripts/valgrind.sh says how. Its own build: memcheck cannot follow the
# heap of the static fes command that the default build links.
valgrind: deps
	cmake -S . -B build-valgrind -DCMAKE_BUILD_TYPE=Release -DFES_STATIC_CLI=OFF $(CMAKE_FLAGS)
	cmake --build build-valgrind -j $(JOBS)
	bash scripts/valgrind.sh build-valgrind

# libFuzzer (clang, ASan + UBSan) on the SPEC, CSV and JSON readers, each
# target for FUZZ_SECONDS; see docs/fuzzing.md.
fuzz: deps
	FUZZ_SECONDS=$(FUZZ_SECONDS) JOBS=$(JOBS) CMAKE_FLAGS="$(CMAKE_FLAGS)" bash scripts/fuzz.sh

clean:
	rm -rf $(BUILD) build-asan build-fuzz build-valgrind
