# Quick start: `make demo` (the main job) and `make test` (the test suite).
# Each creates .venv if missing and installs the package into it, every package at the version
# pinned in requirements.lock (`make lock` refreshes the lock from pyproject.toml's ranges).
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
# The extras `make test` and `make demo` install (and `make lock` pins).
EXTRAS := test dev docs build mujoco tune franka
OUT ?= out/paper
# franka-sim (the simulated FCI the drive tests and bench_drive.py start) in a venv of its own:
# it pins numpy==1.26.4 and mujoco<3.3. `make lock-franka-sim` refreshes its lock.
SIM_VENV := .venv-franka-sim
SIM_LOCK := requirements-franka-sim.lock
SIM_STAMP := $(SIM_VENV)/.installed

.PHONY: demo test test-numerics lint docs bench clean chromium lock franka-sim lock-franka-sim

$(BIN)/python:
	$(PY) -m venv $(VENV)

# Exactly the locked set: every package, transitive ones and the build backend included, comes from
# the lock; the project itself is installed on top without resolving anything (--no-deps), built by
# the locked setuptools (--no-build-isolation: setup.py compiles smnn_pin/_kernels.cpp against the
# installed pin wheel, docs/figures.md says how long); pip check fails if the lock misses a requirement.
$(STAMP): pyproject.toml $(LOCK) setup.py smnn_pin/_kernels.cpp | $(BIN)/python
	$(BIN)/python -m pip install -q -r $(LOCK)
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e .
	$(BIN)/python -m pip check
	touch $(STAMP)

# Resolve pyproject.toml's ranges (dependencies + EXTRAS) for any platform. Pins already in the lock
# are kept where they still fit (new requirements get the newest release); UPGRADE=1 moves every pin.
lock: | $(BIN)/python
	$(BIN)/python -m pip install -q uv
	$(BIN)/uv pip compile pyproject.toml $(addprefix --extra ,$(EXTRAS)) --universal \
		--python-version 3.11 $(if $(UPGRADE),--upgrade) -q -o $(LOCK)

# franka-sim: exactly its lock, then pip check (as the project's venv).
$(SIM_STAMP): $(SIM_LOCK)
	$(PY) -m venv $(SIM_VENV)
	$(SIM_VENV)/bin/python -m pip install -q -r $(SIM_LOCK)
	$(SIM_VENV)/bin/python -m pip check
	touch $(SIM_STAMP)

franka-sim: $(SIM_STAMP)

lock-franka-sim: | $(BIN)/python
	$(BIN)/python -m pip install -q uv
	$(BIN)/uv pip compile requirements-franka-sim.in --universal --python-version 3.11 \
		$(if $(UPGRADE),--upgrade) -q -o $(SIM_LOCK)

demo: $(STAMP)
	$(BIN)/smnn-pin paper --out $(OUT)

# The animation tests drive Debian's headless Chromium (never `playwright install`).
chromium:
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)

# ruff (style, imports, docstrings), mypy, the layers contract (.importlinter: imports go down the
# layers, controllers know no plant, no cycle) and vulture (no dead code at 80 % confidence).
lint: $(STAMP)
	$(BIN)/ruff check smnn_pin tests experiments benchmarks setup.py
	$(BIN)/ruff format --check -q smnn_pin tests experiments benchmarks setup.py
	$(BIN)/mypy smnn_pin
	$(BIN)/lint-imports --no-cache
	$(BIN)/vulture smnn_pin --min-confidence 80

# The documentation site (mkdocs.yml, docs/) into site/; warnings are errors.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

test: $(STAMP) $(SIM_STAMP) chromium lint docs
	$(BIN)/python -m pytest -q -n 2 --dist loadscope --durations=15

# The whole suite under the numeric settings of the other machines we meet, one after the other, each
# set on its command line only (never in the tests or in .ci/run): OpenBLAS's Haswell kernels with
# numpy's AVX-512 dispatch off (an AVX2 machine), Sandybridge with AVX2 (X86_V3) off too, the numpy
# fallback of the compiled kernels, and one BLAS thread. About four suite runs, so not part of
# `make test`; run it before pushing a change to tests or numerics. The install tests (marker
# `install`: they build and install wheels) test packaging, not numerics, and run in `make test`.
NUMERIC_ENVS := "OPENBLAS_CORETYPE=Haswell NPY_DISABLE_CPU_FEATURES=@V4@" \
	"OPENBLAS_CORETYPE=Sandybridge NPY_DISABLE_CPU_FEATURES=@V3@" \
	"SMNN_PIN_KERNEL=numpy" "OPENBLAS_NUM_THREADS=1"
test-numerics: $(STAMP) $(SIM_STAMP)
	@dispatch=$$($(BIN)/python -c "from numpy._core._multiarray_umath import __cpu_dispatch__ as d; print(*d)"); \
	v4=$$(printf '%s\n' $$dispatch | grep -E '^(X86_V4|AVX512)' | paste -sd, -); \
	v3=$$(printf '%s\n' $$dispatch | grep -E '^(X86_V3|X86_V4|AVX512)' | paste -sd, -); \
	summary=""; failed=0; \
	for e in $(NUMERIC_ENVS); do \
		e=$${e//@V4@/$$v4}; e=$${e//@V3@/$$v3}; echo "== $$e"; \
		log=$$(mktemp); \
		env $$e $(BIN)/python -m pytest -q -n 2 --dist loadscope -m "not install" -p no:cacheprovider 2>&1 | tee $$log; \
		rc=$${PIPESTATUS[0]}; [ $$rc -eq 0 ] || failed=1; \
		summary+="$$e: $$(grep -E '[0-9]+ (passed|failed)' $$log | tail -1)"$$'\n'; rm -f $$log; \
	done; \
	printf '\n== test-numerics\n%s' "$$summary"; exit $$failed

bench: $(STAMP) $(SIM_STAMP)
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_latency.py
	$(BIN)/python benchmarks/bench_tune.py
	$(BIN)/python benchmarks/bench_plots.py
	$(BIN)/python benchmarks/bench_memory.py
	$(BIN)/python benchmarks/bench_drive.py

clean:
	rm -rf $(VENV) $(SIM_VENV) out site
