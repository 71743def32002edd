# Quick start: `make demo` (the main job) and `make test` (the test suite).
# Each creates .venv if missing and installs the package into it, every package at the version
# pinned in requirements.lock (`make lock` refreshes the lock from pyproject.toml's ranges).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
# The extras `make test` and `make demo` install (and `make lock` pins).
EXTRAS := test dev docs build mujoco tune
OUT ?= out/paper

.PHONY: demo test lint docs bench clean chromium lock

$(BIN)/python:
	$(PY) -m venv $(VENV)

# Exactly the locked set: every package, transitive ones and the build backend included, comes from
# the lock; the project itself is installed on top without resolving anything (--no-deps), built by
# the locked setuptools (--no-build-isolation: setup.py compiles smnn_pin/_kernels.cpp against the
# installed pin wheel, about 3 minutes); pip check fails if the lock misses a requirement.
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

demo: $(STAMP)
	$(BIN)/smnn-pin paper --out $(OUT)

# The animation tests drive Debian's headless Chromium (never `playwright install`).
chromium:
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)

lint: $(STAMP)
	$(BIN)/ruff check smnn_pin tests experiments benchmarks
	$(BIN)/mypy smnn_pin

# The documentation site (mkdocs.yml, docs/) into site/; warnings are errors.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

test: $(STAMP) chromium lint docs
	$(BIN)/python -m pytest -q -n 2 --dist loadscope --durations=15

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py
	$(BIN)/python benchmarks/bench_batch.py

clean:
	rm -rf $(VENV) out site
