# Quick start: `make demo` (the main job) and `make test` (the test suite).
# Each creates .venv if missing and installs the package into it.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/paper

.PHONY: demo test lint docs bench clean chromium

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test,dev,docs]'
	touch $(STAMP)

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
