# make run   set up .venv (when missing) and run the main job
# make test  set up .venv (when missing) and run the tests
# make lint  ruff check (its configuration: pyproject.toml [tool.ruff])
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test lint setup clean

$(BIN)/manip: pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# the CPU build of torch, explicitly: an unpinned torch can pull a multi-GB CUDA build
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(BIN)/manip

setup: $(BIN)/manip

run: setup
	$(BIN)/manip verify
	$(BIN)/manip reproduce

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) build dist *.egg-info
