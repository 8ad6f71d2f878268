# dexplan: everything a new user or CI needs starts from plain python3.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test

.PHONY: demo test test-slow test-browser lint typecheck unit fuzz bench docs-figures docs-explorer clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[explore]'
	touch $@

$(TSTAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $@ $(STAMP)

demo: $(STAMP)
	$(BIN)/dexplan demo --out dexplan-demo

lint: $(TSTAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

typecheck: $(TSTAMP)
	$(BIN)/mypy

unit: $(TSTAMP)
	$(BIN)/python -m pytest -q -m "not slow" -n auto

# The longer MuJoCo brackets (CI runs them after make test).
test-slow: $(TSTAMP)
	$(BIN)/python -m pytest -q -m slow

test: lint typecheck unit

# The long fuzz run of the scene reader and the analysis (tests/test_fuzz.py; make unit runs
# it with its default of 200 inputs per test). FUZZ_EXAMPLES=N sets the inputs per test.
fuzz: $(TSTAMP)
	FUZZ_EXAMPLES=$${FUZZ_EXAMPLES:-20000} $(BIN)/python -m pytest -q -p no:cacheprovider tests/test_fuzz.py

# Real-browser tests of the explorer page (Debian's chromium, installed if absent).
test-browser: $(TSTAMP)
	bash tools/install-chromium.sh
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,explore,browser]'
	DEXPLAN_BROWSER=1 $(BIN)/python -m pytest -q -p no:cacheprovider tests/browser

bench: $(STAMP)
	$(BIN)/python bench/run.py

# The README figures under docs/ are the only generated files kept in git.
docs-figures: $(STAMP)
	$(BIN)/python -m dexplan.cli demo --out docs/demo --quiet
	cp docs/demo/labels.png docs/demo/valid_region.png docs/demo/mu_max.png docs/demo/draw_valid.png \
	   docs/demo/paths_mu_max.png docs/demo/comparison.png docs/demo/modes.png docs/
	rm -rf docs/demo

# The explorer screenshot in the README (needs Chromium: see test-browser).
docs-explorer: $(TSTAMP)
	bash tools/install-chromium.sh
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,explore,browser]'
	$(BIN)/python tools/explorer_screenshot.py docs/explorer.png

clean:
	rm -rf $(VENV) dexplan-demo .pytest_cache .mypy_cache .ruff_cache .hypothesis
