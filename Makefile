# Two commands on a fresh machine (Python 3.11 on PATH):
#   make demo   set up, then render the example headless with its error against the oracle and its time
#   make test   set up, then run the test suite (pytest through the bpy module)
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup demo test test-slow bench zip

setup: $(VENV)/.installed

$(VENV)/.installed: requirements.txt
	$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "bpy 5.0.1 needs Python 3.11"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -r requirements.txt
	touch $@

demo: setup
	$(BIN)/python examples/main_job.py --out out

test: setup
	$(BIN)/python -m pytest

test-slow: setup
	$(BIN)/python -m pytest -m slow

bench: setup
	$(BIN)/python bench/run.py --out bench

zip: setup
	$(BIN)/python -c 'from devtools import harness; print(harness.build_zip(__import__("pathlib").Path("dist")))'
