# The two set-up commands of the README: `make run` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-all clean

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/python -m experiments.quickstart

# --dist loadgroup: the tests marked xdist_group("name") run on one worker, so an expensive
# module-scoped fixture they share (a training run, an MJX compile) is built once, not per worker.
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --durations=15 -m "not heavy"

# Everything, including the MJX tests marked `heavy` (tens of minutes of XLA compile on CPU).
test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --durations=30

clean:
	rm -rf $(VENV) runs/quickstart
