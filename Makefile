# The two commands of the README: `make run` (main job) and `make test` (the tests).
# Both create .venv and install everything on a fresh machine with Python 3.11+.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test sweep bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	$(BIN)/python -m pip install --quiet --no-deps 'mavproxy==1.8.75'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/formation run scenarios/paper_arrow.toml --plant jsbsim --transport mavlink --out runs/paper_arrow

test: $(STAMP)
	$(BIN)/python -m pytest tests

sweep: $(STAMP)
	$(BIN)/formation sweep scenarios/paper_arrow.toml --seeds 20 --penalty smooth --penalty paper --out runs/paper_arrow_sweep

bench: $(STAMP)
	$(BIN)/formation bench scenarios/paper_arrow.toml --out runs/bench.json

clean:
	rm -rf $(VENV) runs
