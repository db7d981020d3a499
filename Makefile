# The two user commands: `make validate` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: venv system-packages fmus validate test test-fast bench fuzz clean

venv: $(STAMP)

# pip's own lines show each package as it is fetched and installed (the first install
# takes a few minutes; docs/benchmarks.md)
$(STAMP): pyproject.toml
	@echo "== creating $(VENV) and installing flexlink-fmu with its dependencies (once)"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade --progress-bar on pip
	$(BIN)/pip install --progress-bar on -e '.[test]'
	touch $@

# Debian packages the tests need on a fresh machine: python3-venv (.venv), gcc and libc6-dev
# (the native FMUs and the C test host), cmake (fmpy compile from an FMU's sources; the cmake
# wheel fmpy pulls in is not on PATH), valgrind (memcheck of the C host) and libtbb12 (the
# ecos engine); for the platform tests (docs/native.md): wine and wine64 (the win64 host and
# DLLs), qemu-user and libc6-arm64-cross (aarch64 binaries and their glibc), llvm (llvm-nm and
# llvm-objdump read the Windows and Mach-O binaries) and file; gcc-mingw-w64-x86-64 compiles
# the win64 binaries (its C runtime comes prebuilt; zig builds its own on every cold cache,
# about 100 s of CPU, docs/benchmarks.md). The other cross compiler is the ziglang wheel from
# pyproject.toml. Only the missing ones are installed (needs root);
# dpkg-query's status, not `dpkg -s`, because a removed package whose config files remain
# still passes `dpkg -s`.
DEBIAN_PACKAGES := python3-venv gcc libc6-dev cmake valgrind libtbb12 \
	wine wine64 qemu-user libc6-arm64-cross llvm file gcc-mingw-w64-x86-64
system-packages:
	@missing=$$(for package in $(DEBIAN_PACKAGES); do \
		dpkg-query -W -f='$${db:Status-Status}' $$package 2>/dev/null | grep -qx installed || echo $$package; \
	done); \
	if [ -n "$$missing" ]; then \
		echo "installing $$missing"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	fi

# dist/ is rebuilt only when a file the FMUs are made of is newer than the last build
FMU_SOURCES := $(shell find src/flexlink native -name '*.py' -o -name '*.c' -o -name '*.h' -o -name '*.in')
DIST_STAMP := dist/.built-stamp
fmus: $(DIST_STAMP)
$(DIST_STAMP): $(STAMP) $(FMU_SOURCES)
	@echo "== building the FMUs into dist/ (a first build also compiles zig's runtimes for macOS and ARM Linux, once)"
	$(BIN)/flexlink build --out dist
	touch $@

validate: fmus
	$(BIN)/flexlink validate --dist dist --report report --junit report/junit.xml

# system-packages first: the venv itself needs python3-venv. `test` is the whole suite and
# lists its slowest tests; `test-fast` leaves out the tests marked slow (pyproject.toml), for
# the edit loop. Both run one pytest worker per core (pytest-xdist), a test file per worker,
# so a module's fixtures (a full validation run, a Dask cluster, the Wine prefix of
# test_platforms.py) are made once; the longest files first (tests/conftest.py).
PYTEST_PARALLEL := -n auto --dist loadfile --no-loadscope-reorder
test: system-packages $(STAMP)
	$(BIN)/pytest -q $(PYTEST_PARALLEL) --durations=15

test-fast: system-packages $(STAMP)
	$(BIN)/pytest -q $(PYTEST_PARALLEL) -m "not slow" --durations=10

bench: fmus
	$(BIN)/python bench/run.py

# A long fuzz campaign on every FMU (docs/fuzzing.md): FUZZ_SECONDS (default 3600) of random
# FMI call sequences; the summary goes to fuzz-report.json, reproducers to fuzz-findings/.
FUZZ_SECONDS ?= 3600
fuzz: system-packages $(STAMP)
	FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_REPORT=fuzz-report.json FUZZ_FINDINGS=fuzz-findings \
		$(BIN)/python dev/fuzz_campaign.py

clean:
	rm -rf dist report build
