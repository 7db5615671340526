# crowdmocap developer commands. Every target creates .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
STAMP_TEST := $(VENV)/.installed-test

.PHONY: demo test lint bench fuzz clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(STAMP_TEST): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(STAMP)

demo: $(STAMP)
	$(BIN)/python scripts/demo.py

lint: $(STAMP_TEST)
	$(BIN)/ruff check src tests scripts
	$(BIN)/ruff format --check src tests scripts
	$(BIN)/mypy src

test: lint
	$(BIN)/pytest -q

bench: $(STAMP_TEST)
	$(BIN)/pytest tests/benchmarks -q -p no:cacheprovider --benchmark-json=docs/benchmarks.json

fuzz: $(STAMP_TEST)
	CROWDMOCAP_FUZZ_EXAMPLES=20000 CROWDMOCAP_FUZZ_SAVE=1 $(BIN)/pytest -q tests/unit/io/test_fuzz_c3d.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
