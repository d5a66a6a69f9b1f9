PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast lint clean bench bench-startup compare-docs browser c-header

# First use: create .venv and install milrig (editable, from this checkout) with its dependencies;
# pip shows what it collects and downloads as it goes (no --quiet: ~45 s must not be silent).
$(STAMP): pyproject.toml
	@echo "milrig: installing milrig and its dependencies into $(VENV) (about a minute, once)"
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install -e '.[dev,logs,cluster,fmu]'
	touch $(STAMP)
	@echo "milrig: installed; the command line is $(BIN)/milrig"

demo: $(STAMP)
	$(BIN)/milrig reproduce all --out out/

# The suite on every core (pytest-xdist): tests sharing a module's expensive fixture run on one
# worker, long groups first (tests/conftest.py; each test process with one BLAS thread, as the
# command). Measured 2026-12-24 (late) on 2 cores, otherwise idle, numba's on-disk cache warm:
# 5192 tests in 6.5-7.2 minutes of wall (12.6-13.7 CPU-minutes, user + sys) in five runs; 7.2
# (14.0) at best before one BLAS thread, 9.1-9.4 in two runs when the hypervisor took ~23 % of
# the machine (README). On a cold cache (a clean clone, as CI) the kernels most tests use are
# compiled first, once (tests/warm.py).
PYTEST_PARALLEL := -n logical --dist loadgroup --no-loadscope-reorder

# The suite writes Python's byte-code caches (.pyc, beside numba's in the gitignored
# __pycache__ folders) even where PYTHONDONTWRITEBYTECODE is set: each test worker otherwise
# compiles milrig and rewrites the tests' asserts anew (collecting took 11.8 s against 4.7 s per
# worker, measured 2026-12-24), and so does every command the tests start.
test test-fast: export PYTHONDONTWRITEBYTECODE :=

test: $(STAMP) browser
	$(BIN)/ruff check .
	$(BIN)/python -m pytest $(PYTEST_PARALLEL)

# The inner loop: every test but those marked slow (the long identification, reproduce and sweep
# modules, the hostile environments, the single tests of seconds; tests/conftest.py), 4564 of
# 5192 tests; measured 2026-12-24 (late) on 2 cores, cache warm: 30-31 s wall, 56 CPU-s.
# make test runs all.
test-fast: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest $(PYTEST_PARALLEL) -m "not slow"

# The HTML report's browser test (tests/test_browser.py) needs Debian's chromium and its driver:
# installed here when missing (as root, with apt-get), else the test says how and is skipped.
browser:
	@if command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1; then \
	  :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  echo "milrig: installing chromium and chromium-driver for the browser test (a minute, once)"; \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium chromium-driver; \
	else \
	  echo "milrig: chromium is missing and cannot be installed here (needs apt-get as root):" \
	       "tests/test_browser.py will be skipped"; \
	fi

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[dev,logs,cluster,fmu,bench]'
	$(BIN)/python benchmarks/bench.py

bench-startup: $(STAMP)
	$(BIN)/python benchmarks/bench_startup.py

# the compensator comparison in README.md and docs/compensator.md (about a minute on 2 cores)
compare-docs: $(STAMP)
	$(BIN)/milrig compare --out docs/compare
	$(BIN)/python -c "from milrig.comparison.compare import embed_docs; embed_docs()"

# the C library's structs and functions (src/milrig/csrc/milrig_kinds.h), generated from their
# description in src/milrig/export/cparams.py: after changing it (a test holds the two equal)
c-header: $(STAMP)
	$(BIN)/python -c "from milrig.export import cparams; print(cparams.write_header())"

clean:
	rm -rf $(VENV) out .pytest_cache
