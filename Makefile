# Two commands on a fresh machine (Python 3.11 on PATH):
#   make demo   set up, then render the example headless with its error against the oracle and its time
#   make test   set up, then run the test suite (pytest through the bpy module)
# Three Blenders are tested: 4.5.18, the oldest LTS (Python 3.11, .venv/4.5,
# requirements-4.5.txt), 5.0.1 (Python 3.11, .venv, requirements.txt) and 5.2.3,
# the current LTS (Python 3.13, .venv/5.2, requirements-5.2.txt).
# Any target runs on each: `make test`, `make test BLENDER=4.5` (`make test-4.5`),
# `make test BLENDER=5.2` (`make test-5.2`).
# Python is found on PATH (python3.11, python3.13) or through pyenv; PYTHON=... overrides.
BLENDER ?= 5.0
PYTHON_VERSION_4.5 := 3.11
PYTHON_VERSION_5.0 := 3.11
PYTHON_VERSION_5.2 := 3.13
REQUIREMENTS_4.5 := requirements-4.5.txt
REQUIREMENTS_5.0 := requirements.txt
REQUIREMENTS_5.2 := requirements-5.2.txt
# The 4.5 and 5.2 environments live inside .venv, which git ignores and the extension's zip leaves out.
VENV_4.5 := .venv/4.5
VENV_5.0 := .venv
VENV_5.2 := .venv/5.2

PYTHON_VERSION ?= $(PYTHON_VERSION_$(BLENDER))
REQUIREMENTS ?= $(REQUIREMENTS_$(BLENDER))
VENV ?= $(VENV_$(BLENDER))
PYTHON ?= $(shell for pyenv in pyenv "$${PYENV_ROOT:-$$HOME/.pyenv}/bin/pyenv"; do \
              for p in python$(PYTHON_VERSION) "$$($$pyenv prefix $(PYTHON_VERSION) 2>/dev/null | head -n 1)/bin/python$(PYTHON_VERSION)"; do \
                "$$p" -c 'import sys; print(sys.executable)' 2>/dev/null && exit; done; done)
BIN := $(VENV)/bin

ifeq ($(REQUIREMENTS),)
$(error unknown BLENDER=$(BLENDER): 4.5, 5.0 or 5.2)
endif

.PHONY: setup demo test test-bpy-free test-slow bench bench-check zip manual manual-check setup-4.5 test-4.5 setup-5.2 test-5.2 lint

setup: $(VENV)/.installed

$(VENV)/.installed: $(REQUIREMENTS)
	@test -n "$(PYTHON)" || { echo "Blender $(BLENDER) needs Python $(PYTHON_VERSION): none on PATH or in pyenv (set PYTHON=...)" >&2; exit 1; }
	"$(PYTHON)" -c 'import sys; assert "%d.%d" % sys.version_info[:2] == "$(PYTHON_VERSION)", "Blender $(BLENDER) needs Python $(PYTHON_VERSION)"'
	"$(PYTHON)" -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -r $(REQUIREMENTS)
	touch $@

demo: setup
	$(BIN)/python examples/main_job.py --out out

test: setup
	$(BIN)/python -m pytest

# The tests that import no Blender (core/, oracle/, the layout): seconds,
# and nothing installed.  tests/test_layout.py runs them so and checks it.
BPY_FREE_TESTS := tests/test_plan.py tests/test_engine_core.py tests/test_navigation_core.py tests/test_layout.py
test-bpy-free: setup
	$(BIN)/python -m pytest -q -n 0 $(BPY_FREE_TESTS)

test-slow: setup
	$(BIN)/python -m pytest -m slow

bench: setup
	$(BIN)/python bench/run.py --out bench/results
	$(BIN)/python bench/engine.py --out bench/results

# The headline speed ratios again, briefly, through the shipped zip, against
# the committed ones (bench/results/check.json): fails beyond their margins.
bench-check: setup
	$(BIN)/python bench/check.py

# Linters (ruff on everything, mypy on the shipped code; pyproject.toml) and
# the manual's builder (MkDocs), pinned in requirements-dev.txt, in their own
# environment beside the bpy one.
LINT_VENV := .venv/lint
$(LINT_VENV)/.installed: requirements-dev.txt
	"$(or $(PYTHON),python3)" -m venv $(LINT_VENV)
	$(LINT_VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-dev.txt
	touch $@

lint: $(LINT_VENV)/.installed
	$(LINT_VENV)/bin/python devtools/lint.py

# The manual as HTML (docs/mkdocs.yml): docs/manual/*.md into manual/, which
# is committed and shipped in the zip, and which the add-on's help buttons
# and Online Manual entries open from where it is installed.
manual: $(LINT_VENV)/.installed
	$(LINT_VENV)/bin/python -m mkdocs build --quiet --config-file docs/mkdocs.yml

# CI: the committed HTML is what its sources build.
manual-check: manual
	@git diff --quiet -- manual && test -z "$$(git ls-files --others --exclude-standard -- manual)" \
	  || { git status --short -- manual; echo "manual/ is not what docs/manual/ builds: commit what make manual wrote" >&2; exit 1; }

zip: setup
	$(BIN)/python -c 'from devtools import harness; print(harness.build_zip(__import__("pathlib").Path("dist")))'

setup-5.2 test-5.2:
	$(MAKE) $(@:-5.2=) BLENDER=5.2

setup-4.5 test-4.5:
	$(MAKE) $(@:-4.5=) BLENDER=4.5
