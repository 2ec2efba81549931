# The two commands of the README: `make run` (main job) and `make test` (the tests).
# Both create .venv and install everything on a fresh machine with Python 3.11+.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast lint sweep bench clean

PACKAGES := mission mavlink native controller agent sim bridge formation
SOURCES := pyproject.toml $(shell find $(PACKAGES) -name '*.py' -o -name '*.toml' -o -name '*.xml')

# A regular (not editable) install, as users get it; it is redone when a packaged file changes.
$(STAMP): $(SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet '.[test]'
	$(BIN)/python -m pip install --quiet --no-deps 'mavproxy==1.8.75'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/formation run paper_arrow --plant jsbsim --transport mavlink --out runs/paper_arrow

test: lint
	$(BIN)/python -m pytest tests

# The tests not marked slow (each under ~1 s), under 30 s in all; the markers are in pyproject.toml.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow" tests

lint: $(STAMP)
	$(BIN)/ruff check .

sweep: $(STAMP)
	$(BIN)/formation sweep paper_arrow --seeds 100 --penalty safe --penalty smooth --penalty paper --out runs/paper_arrow_sweep

bench: $(STAMP)
	$(BIN)/formation bench paper_arrow --scale 5 10 20 50 --out runs/bench.json

clean:
	rm -rf $(VENV) runs
